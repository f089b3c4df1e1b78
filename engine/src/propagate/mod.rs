//! Propagation: Runge–Kutta integrators with dense output and events, the 6- and 42-state
//! equations of motion, and stop conditions.

pub mod events;
pub mod integrator;
pub mod ode;
mod step;
pub mod tableau;

pub use integrator::{
    Crossing, DenseStep, EventFunction, EventOccurrence, IntegrationError, IntegrationStats, IntegratorOptions, Method,
    OdeSystem, Solution, integrate,
};
pub use ode::{StateOde, StmOde, TangentOde};

use crate::astro::forces::Dynamics;
use nalgebra::{Matrix6, SVector};

/// A recorded trajectory: the dense output of every accepted step, in integration order.
#[derive(Clone, Debug, Default)]
pub struct Trajectory<const N: usize> {
    pub steps: Vec<DenseStep<N>>,
}

impl<const N: usize> Trajectory<N> {
    /// State at `t` (None outside the recorded span).
    pub fn at(&self, t: f64) -> Option<SVector<f64, N>> {
        let step = self.steps.iter().find(|s| {
            let (a, b) = (s.t_start_s.min(s.t_end_s()), s.t_start_s.max(s.t_end_s()));
            t >= a && t <= b
        })?;
        Some(step.at(t))
    }
}

/// Propagates a 6-state under `dynamics` from t0 to t_final or a terminal event.
pub fn propagate_state(
    dynamics: &dyn Dynamics,
    t0_s: f64,
    state: &SVector<f64, 6>,
    t_final_s: f64,
    options: &IntegratorOptions,
    events: &mut [&mut dyn EventFunction],
) -> Result<Solution<6>, IntegrationError> {
    integrate(&mut StateOde { dynamics }, t0_s, state, t_final_s, options, events, None)
}

/// As [`propagate_state`], also recording the trajectory.
pub fn propagate_state_recorded(
    dynamics: &dyn Dynamics,
    t0_s: f64,
    state: &SVector<f64, 6>,
    t_final_s: f64,
    options: &IntegratorOptions,
    events: &mut [&mut dyn EventFunction],
) -> Result<(Solution<6>, Trajectory<6>), IntegrationError> {
    let mut traj = Trajectory::default();
    let mut record = |s: &DenseStep<6>| traj.steps.push(*s);
    let sol = integrate(&mut StateOde { dynamics }, t0_s, state, t_final_s, options, events, Some(&mut record))?;
    Ok((sol, traj))
}

/// Propagates a state with its state-transition matrix Φ(t, t0) (Φ(t0, t0) = I).
pub fn propagate_with_stm(
    dynamics: &dyn Dynamics,
    t0_s: f64,
    state: &SVector<f64, 6>,
    t_final_s: f64,
    options: &IntegratorOptions,
    events: &mut [&mut dyn EventFunction],
) -> Result<(Solution<42>, SVector<f64, 6>, Matrix6<f64>), IntegrationError> {
    let y0 = StmOde::pack(state, &Matrix6::identity());
    let sol = integrate(&mut StmOde { dynamics }, t0_s, &y0, t_final_s, options, events, None)?;
    let (x, phi) = StmOde::unpack(&sol.y);
    Ok((sol, x, phi))
}

/// Propagates a state with K = N/6 − 1 tangent vectors: returns the final state and Φ(t, t0)·d
/// for each direction d. With error control on the state only (`error_control_components =
/// Some(6)`) the steps are those of [`propagate_state`], so the tangents are exact derivatives
/// of what it computes.
pub fn propagate_with_tangents<const N: usize>(
    dynamics: &dyn Dynamics,
    t0_s: f64,
    state: &SVector<f64, 6>,
    directions: &[SVector<f64, 6>],
    t_final_s: f64,
    options: &IntegratorOptions,
    events: &mut [&mut dyn EventFunction],
) -> Result<(Solution<N>, SVector<f64, 6>, Vec<SVector<f64, 6>>), IntegrationError> {
    assert!(N % 6 == 0 && directions.len() == N / 6 - 1, "N = 6 (1 + number of directions)");
    let mut y0 = SVector::<f64, N>::zeros();
    y0.fixed_rows_mut::<6>(0).copy_from(state);
    for (k, d) in directions.iter().enumerate() {
        y0.fixed_rows_mut::<6>(6 * (k + 1)).copy_from(d);
    }
    let sol = integrate(&mut TangentOde { dynamics }, t0_s, &y0, t_final_s, options, events, None)?;
    let x = SVector::<f64, 6>::from_fn(|i, _| sol.y[i]);
    let tangents = (1..N / 6).map(|k| SVector::<f64, 6>::from_fn(|i, _| sol.y[6 * k + i])).collect();
    Ok((sol, x, tangents))
}

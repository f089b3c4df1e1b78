//! Impulse → finite conversion of an ephemeris LOI (seed-001 §6.2.1, after Whitley et al.):
//! each impulse at t_i becomes a constant-thrust, linearly steered arc from t_A = t_i − Δt_A
//! to t_B = t_i + Δt_B that meets the impulsive trajectory at both ends,
//!
//! ```text
//! c = x_f(t_A) − x_A = 0,   x_p = [α, β, α̇, β̇, √Δt_A, √Δt_B]        (Eqs. 6.31–6.34)
//! ```
//!
//! where x_f is the thrust arc flown *backward* from the post-burn side (the LOI chain is known
//! in mass at the LLO, m_f) and x_A the pre-burn trajectory at t_A. So the burns are converted
//! from LOI-3 back to LOI-0, each one's mass before becoming the mass after of the one before.
//! Start: α, β along the impulse, no rates, Δt of Eq. (6.30) split evenly about t_i.
//!
//! The arcs are flown Moon-centred in the LOI model's forces; the mass and the steering angles
//! are integrated in closed form (m(t) linear, α and β linear in t).

use super::{EphemerisLoi, EphemerisLoiModel};
use crate::astro::EpochTdb;
use crate::astro::forces::Centre;
use crate::astro::frames::Frame;
use crate::mission::burn::{Engine, FiniteBurn, Steering, ThrustArc};
use crate::mission::loi::LoiError;
use crate::mission::loi::optimize::problem::State;
use crate::propagate::{IntegratorOptions, Method, propagate_state};
use crate::solve::{CorrectorMethod, CorrectorOptions, EvaluationError, ResidualProblem, SolveControl, solve};
use nalgebra::DVector;
use serde::Serialize;

/// Scales of the conversion: steering rates in 10⁻⁵ rad/s, √Δt in √(10 s)·√10 (so that 100 s
/// is 1); the miss in m and mm/s.
const RATE_UNIT_RAD_S: f64 = 1.0e-5;
const ROOT_TIME_UNIT: f64 = 10.0;
const POSITION_UNIT_KM: f64 = 1.0e-3;
const VELOCITY_UNIT_KM_S: f64 = 1.0e-6;
/// The arcs meet to 1 cm and 10 µm/s.
const MISS_TOLERANCE: f64 = 1.0e-2;

/// One converted burn.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FiniteBurnConversion {
    pub burn: FiniteBurn,
    pub impulsive_dv_km_s: f64,
    /// The rocket equation's propellant for this burn's ΔV and mass after (App. E).
    pub rocket_equation_propellant_kg: f64,
    /// Δt_A and Δt_B: how long the burn runs before and after the impulse's epoch.
    pub before_impulse_s: f64,
    pub after_impulse_s: f64,
    /// Where the backward-flown arc meets the pre-burn trajectory at t_A.
    pub miss_km: f64,
    pub miss_km_s: f64,
    pub iterations: usize,
}

/// An ephemeris LOI flown with finite burns.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FiniteLoi {
    /// LOI-0 … LOI-3.
    pub burns: Vec<FiniteBurnConversion>,
    /// m_f: the mass in the LLO (seed: 20000 kg).
    pub delivered_mass_kg: f64,
    /// m₀ − m_f (Eqs. 6.24–6.27's cost).
    pub propellant_kg: f64,
    /// m_f (e^{ΣΔv/c} − 1) for the impulsive optimum's total.
    pub rocket_equation_propellant_kg: f64,
    /// (propellant − rocket equation) / rocket equation (the seed: 0 to 1.04 %, gravity losses).
    pub excess_over_rocket_equation_percent: f64,
}

/// Converts every impulse of `loi` (LOI-3 first) for `engine`, `delivered_mass_kg` in the LLO.
pub fn convert_to_finite_burns(
    model: &EphemerisLoiModel,
    loi: &EphemerisLoi,
    engine: Engine,
    delivered_mass_kg: f64,
    control: &mut SolveControl<'_>,
) -> Result<FiniteLoi, LoiError> {
    convert_burns(model, &loi.burns, loi.total_dv_km_s, engine, delivered_mass_kg, control)
}

/// A positive, finite thrust, Isp and delivered mass, or the field that is not.
pub(super) fn check_engine(engine: Engine, delivered_mass_kg: f64) -> Result<(), LoiError> {
    let bad = |field, reason: String| Err(LoiError::InvalidInput { field, reason });
    if !(engine.thrust_n.is_finite() && engine.thrust_n > 0.0) {
        return bad("engine.thrust_n", format!("{} N is not a positive thrust", engine.thrust_n));
    }
    if !(engine.specific_impulse_s.is_finite() && engine.specific_impulse_s > 0.0) {
        return bad("engine.specific_impulse_s", format!("{} s is not a positive Isp", engine.specific_impulse_s));
    }
    if !(delivered_mass_kg.is_finite() && delivered_mass_kg > 0.0) {
        return bad("delivered_mass_kg", format!("{delivered_mass_kg} kg is not a positive mass"));
    }
    Ok(())
}

/// Converts `impulses` (last first), `delivered_mass_kg` after the last; `total_dv_km_s` is
/// their Σ|Δv| for the rocket-equation comparison.
pub(super) fn convert_burns(
    model: &EphemerisLoiModel,
    impulses: &[super::EphemerisLoiBurn],
    total_dv_km_s: f64,
    engine: Engine,
    delivered_mass_kg: f64,
    control: &mut SolveControl<'_>,
) -> Result<FiniteLoi, LoiError> {
    check_engine(engine, delivered_mass_kg)?;
    let mut mass_after_kg = delivered_mass_kg;
    let mut burns = Vec::with_capacity(impulses.len());
    for b in impulses.iter().rev() {
        let converted = convert_one(model, b, engine, mass_after_kg, control)?;
        mass_after_kg = converted.burn.mass_before_kg;
        burns.push(converted);
    }
    burns.reverse();
    for pair in burns.windows(2) {
        let end = pair[0].burn.start_epoch.tdb_seconds() + pair[0].burn.duration_s;
        if end > pair[1].burn.start_epoch.tdb_seconds() {
            return Err(LoiError::Geometry(format!(
                "{} would still be burning when {} starts",
                pair[0].burn.label, pair[1].burn.label
            )));
        }
    }
    let propellant_kg = mass_after_kg - delivered_mass_kg;
    let rocket = engine.rocket_equation_propellant_kg(total_dv_km_s, delivered_mass_kg);
    Ok(FiniteLoi {
        burns,
        delivered_mass_kg,
        propellant_kg,
        rocket_equation_propellant_kg: rocket,
        excess_over_rocket_equation_percent: (propellant_kg - rocket) / rocket * 100.0,
    })
}

struct Conversion<'a> {
    model: &'a EphemerisLoiModel,
    engine: Engine,
    impulse_epoch_s: f64,
    before: State,
    after: State,
    mass_after_kg: f64,
}

impl Conversion<'_> {
    fn unpack(&self, x: &DVector<f64>) -> (Steering, f64, f64) {
        let steering = Steering::Linear {
            right_ascension_rad: x[0],
            declination_rad: x[1],
            right_ascension_rate_rad_s: x[2] * RATE_UNIT_RAD_S,
            declination_rate_rad_s: x[3] * RATE_UNIT_RAD_S,
        };
        ((steering), (x[4] * ROOT_TIME_UNIT).powi(2), (x[5] * ROOT_TIME_UNIT).powi(2))
    }

    /// x_f(t_A) − x_A in km and km/s.
    fn miss(&self, x: &DVector<f64>) -> Result<State, EvaluationError> {
        let (steering, before_s, after_s) = self.unpack(x);
        let (t_a, t_b) = (self.impulse_epoch_s - before_s, self.impulse_epoch_s + after_s);
        let gravity = &self.model.moon_centred;
        let x_b = fly(gravity, &self.after, self.impulse_epoch_s, t_b)?;
        let x_a = fly(gravity, &self.before, self.impulse_epoch_s, t_a)?;
        let arc = ThrustArc {
            gravity,
            engine: self.engine,
            steering,
            start_epoch_s: t_a,
            start_mass_kg: self.mass_after_kg + self.engine.mass_flow_kg_s() * (before_s + after_s),
        };
        let x_f = fly(&arc, &x_b, t_b, t_a)?;
        Ok(x_f - x_a)
    }
}

/// Steps per arc of the conversion. The arcs are minutes long; a fixed number of RK5 steps
/// makes the miss a smooth function of the burn's times (an adaptive integrator's step choices
/// put centimetre-level noise into it, enough to stall the corrector's differences at 0.5 m).
const STEPS_PER_ARC: f64 = 256.0;

pub(super) fn fly(
    dynamics: &dyn crate::astro::forces::Dynamics,
    from: &State,
    t0_s: f64,
    t1_s: f64,
) -> Result<State, EvaluationError> {
    fly_in_steps(dynamics, from, t0_s, t1_s, STEPS_PER_ARC)
}

/// From `t0_s` to `t1_s` in `steps` equal RK5 steps.
pub(super) fn fly_in_steps(
    dynamics: &dyn crate::astro::forces::Dynamics,
    from: &State,
    t0_s: f64,
    t1_s: f64,
    steps: f64,
) -> Result<State, EvaluationError> {
    let span = (t1_s - t0_s).abs();
    if span < 1e-9 {
        return Ok(*from);
    }
    let options = IntegratorOptions::fixed(Method::Rk5, span / steps);
    Ok(propagate_state(dynamics, t0_s, from, t1_s, &options, &mut [])
        .map_err(|e| EvaluationError::Infeasible(e.to_string()))?
        .y)
}

impl ResidualProblem for Conversion<'_> {
    fn n_variables(&self) -> usize {
        6
    }
    fn n_residuals(&self) -> usize {
        6
    }
    fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, EvaluationError> {
        let d = self.miss(x)?;
        Ok(DVector::from_fn(6, |i, _| d[i] / if i < 3 { POSITION_UNIT_KM } else { VELOCITY_UNIT_KM_S }))
    }
}

fn convert_one(
    model: &EphemerisLoiModel,
    burn: &super::EphemerisLoiBurn,
    engine: Engine,
    mass_after_kg: f64,
    control: &mut SolveControl<'_>,
) -> Result<FiniteBurnConversion, LoiError> {
    let dv = burn.dv_km_s.norm();
    let mut after = burn.state_before;
    for i in 0..3 {
        after[3 + i] += burn.dv_km_s[i];
    }
    let mut problem = Conversion {
        model,
        engine,
        impulse_epoch_s: burn.epoch_tdb_s,
        before: burn.state_before,
        after,
        mass_after_kg,
    };
    let Steering::Linear { right_ascension_rad, declination_rad, .. } = Steering::fixed_along(&burn.dv_km_s);
    let half_root = (engine.burn_time_s(dv, mass_after_kg) / 2.0).sqrt() / ROOT_TIME_UNIT;
    let x0 = DVector::from_vec(vec![right_ascension_rad, declination_rad, 0.0, 0.0, half_root, half_root]);
    let options = CorrectorOptions {
        method: CorrectorMethod::Dogleg,
        initial_trust_radius: 0.1,
        max_iterations: 50,
        max_evaluations: 600,
        ..CorrectorOptions::default()
    };
    let tolerances = DVector::from_element(6, MISS_TOLERANCE);
    let r = solve(&mut problem, &x0, &tolerances, &options, control)
        .map_err(|e| LoiError::Geometry(format!("{}: the finite burn could not be fitted: {e}", burn.label)))?;
    if !r.converged() {
        return Err(LoiError::Geometry(format!(
            "{}: the finite burn did not meet the impulsive trajectory: {:?} after {} iterations, miss {:.3e} (m, mm/s)",
            burn.label,
            r.termination,
            r.iterations,
            r.residuals.amax()
        )));
    }
    let (steering, before_s, after_s) = problem.unpack(&r.x);
    let miss = problem.miss(&r.x).map_err(|e| LoiError::Geometry(e.to_string()))?;
    let duration_s = before_s + after_s;
    let start_epoch = EpochTdb::from_tdb_seconds(burn.epoch_tdb_s - before_s)
        .map_err(|e| LoiError::Geometry(format!("{}: {e}", burn.label)))?;
    Ok(FiniteBurnConversion {
        burn: FiniteBurn {
            label: burn.label.to_string(),
            start_epoch,
            duration_s,
            engine,
            steering,
            frame: Frame::Icrf,
            centre: Centre::Moon,
            mass_before_kg: mass_after_kg + engine.mass_flow_kg_s() * duration_s,
            mass_after_kg,
        },
        impulsive_dv_km_s: dv,
        rocket_equation_propellant_kg: engine.rocket_equation_propellant_kg(dv, mass_after_kg),
        before_impulse_s: before_s,
        after_impulse_s: after_s,
        miss_km: miss.fixed_rows::<3>(0).norm(),
        miss_km_s: miss.fixed_rows::<3>(3).norm(),
        iterations: r.iterations,
    })
}

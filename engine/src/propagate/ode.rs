//! The equations of motion as first-order systems: the 6-state r' = v, v' = a(t, r, v), and
//! the 42-state with the state-transition matrix, Φ' = F Φ, F = [[0, I], [∂a/∂r, ∂a/∂v]]
//! (seed-001 Eqs. 2.10–2.17).

use super::integrator::OdeSystem;
use crate::astro::forces::{AccelerationJacobian, Dynamics, DynamicsError};
use nalgebra::{Matrix6, SVector, Vector3};

pub struct StateOde<'a> {
    pub dynamics: &'a dyn Dynamics,
}

impl OdeSystem<6> for StateOde<'_> {
    #[inline]
    fn derivative(&mut self, t: f64, y: &SVector<f64, 6>) -> Result<SVector<f64, 6>, DynamicsError> {
        let r = Vector3::new(y[0], y[1], y[2]);
        let v = Vector3::new(y[3], y[4], y[5]);
        let a = self.dynamics.acceleration(t, &r, &v)?;
        Ok(SVector::<f64, 6>::from([v.x, v.y, v.z, a.x, a.y, a.z]))
    }
}

/// Layout of the 42-state: [r, v, Φ column-major (36)].
pub struct StmOde<'a> {
    pub dynamics: &'a dyn Dynamics,
}

impl StmOde<'_> {
    pub fn pack(state: &SVector<f64, 6>, stm: &Matrix6<f64>) -> SVector<f64, 42> {
        let mut y = SVector::<f64, 42>::zeros();
        y.fixed_rows_mut::<6>(0).copy_from(state);
        for (i, x) in stm.iter().enumerate() {
            y[6 + i] = *x;
        }
        y
    }

    pub fn unpack(y: &SVector<f64, 42>) -> (SVector<f64, 6>, Matrix6<f64>) {
        let state = SVector::<f64, 6>::from_fn(|i, _| y[i]);
        let stm = Matrix6::from_column_slice(&y.as_slice()[6..42]);
        (state, stm)
    }
}

impl OdeSystem<42> for StmOde<'_> {
    fn derivative(&mut self, t: f64, y: &SVector<f64, 42>) -> Result<SVector<f64, 42>, DynamicsError> {
        let r = Vector3::new(y[0], y[1], y[2]);
        let v = Vector3::new(y[3], y[4], y[5]);
        let j = self.dynamics.acceleration_jacobian(t, &r, &v)?;
        let mut out = SVector::<f64, 42>::zeros();
        out[0] = v.x;
        out[1] = v.y;
        out[2] = v.z;
        out[3] = j.acceleration_km_s2.x;
        out[4] = j.acceleration_km_s2.y;
        out[5] = j.acceleration_km_s2.z;
        // Φ' = F Φ column by column.
        for base in (6..42).step_by(6) {
            variational(&j, &y.as_slice()[base..base + 6], &mut out.as_mut_slice()[base..base + 6]);
        }
        Ok(out)
    }
}

/// δx' = F δx for one 6-vector δx: the top rows are δx's velocity part, the bottom rows
/// G δr + H δv.
#[inline]
fn variational(j: &AccelerationJacobian, c: &[f64], out: &mut [f64]) {
    let (g, h) = (&j.d_accel_d_position, &j.d_accel_d_velocity);
    out[0] = c[3];
    out[1] = c[4];
    out[2] = c[5];
    for row in 0..3 {
        out[3 + row] = g[(row, 0)] * c[0]
            + g[(row, 1)] * c[1]
            + g[(row, 2)] * c[2]
            + h[(row, 0)] * c[3]
            + h[(row, 1)] * c[4]
            + h[(row, 2)] * c[5];
    }
}

/// The state with K = N/6 − 1 tangent vectors riding along, δx' = F δx: the directional
/// derivatives Φ·d of the flow, for a corrector that needs Φ times a few directions rather than
/// all of Φ (a free return needs one or two: 12 or 18 components instead of 42).
pub struct TangentOde<'a> {
    pub dynamics: &'a dyn Dynamics,
}

impl<const N: usize> OdeSystem<N> for TangentOde<'_> {
    fn derivative(&mut self, t: f64, y: &SVector<f64, N>) -> Result<SVector<f64, N>, DynamicsError> {
        debug_assert!(N % 6 == 0 && N >= 12);
        let r = Vector3::new(y[0], y[1], y[2]);
        let v = Vector3::new(y[3], y[4], y[5]);
        let j = self.dynamics.acceleration_jacobian(t, &r, &v)?;
        let mut out = SVector::<f64, N>::zeros();
        out[0] = v.x;
        out[1] = v.y;
        out[2] = v.z;
        out[3] = j.acceleration_km_s2.x;
        out[4] = j.acceleration_km_s2.y;
        out[5] = j.acceleration_km_s2.z;
        for base in (6..N).step_by(6) {
            variational(&j, &y.as_slice()[base..base + 6], &mut out.as_mut_slice()[base..base + 6]);
        }
        Ok(out)
    }
}

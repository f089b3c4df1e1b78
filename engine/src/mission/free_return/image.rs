//! The theorem of image trajectories (seed-001 §3.2, Eq. 3.11): with x* = Ax, y* = By,
//! z* = Cz, t* = Dt the CRTBP equations are unchanged when A = 1, B = D, C = ±1, D = ±1. The
//! two time-reversing images map a flyby→EEI arc onto a TLI→flyby arc:
//!
//! - K₁ = diag(1, −1, −1, −1, 1, 1): 180° rotation about x̂ (image 3), types 0 and 1;
//! - K₂ = diag(1, −1, 1, −1, 1, −1): reflection across x̂ẑ (image 2), type 2.
//!
//! If x₁ = φ_T(x₀) then φ_T(K x₁) = K x₀: the TLI state is K x_EEI, t_EEI before the flyby.

use super::Symmetry;
use super::flyby::State6;

pub const K1: [f64; 6] = [1.0, -1.0, -1.0, -1.0, 1.0, 1.0];
pub const K2: [f64; 6] = [1.0, -1.0, 1.0, -1.0, 1.0, -1.0];

/// The map whose symmetry a free return of this type has (type 0 has both; K₁ is used).
pub fn map_for(symmetry: Symmetry) -> &'static [f64; 6] {
    match symmetry {
        Symmetry::Planar | Symmetry::AxisRotation => &K1,
        Symmetry::VerticalPlane => &K2,
    }
}

pub fn apply(k: &[f64; 6], x: &State6) -> State6 {
    State6::from_fn(|i, _| k[i] * x[i])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::astro::forces::Crtbp;
    use crate::propagate::{IntegratorOptions, Method, propagate_state};

    /// oracle 8 (docs/seed-notes.md): for any x₀, φ_T(K x₁) = K x₀ with x₁ = φ_T(x₀), over 3 days. An independent
    /// reproduced 1.5e-7 km at rtol 1e-12; we require 1e-6 km.
    #[test]
    fn item_8_image_maps_reverse_the_flow() {
        let crtbp = Crtbp::default();
        let opts =
            IntegratorOptions { absolute_tolerance: 1e-10, ..IntegratorOptions::adaptive(Method::Dop853, 1e-12) };
        let x0 = State6::from([150_000.0, 20_000.0, 8_000.0, 0.4, 1.1, 0.2]);
        let t = 3.0 * 86_400.0;
        let x1 = propagate_state(&crtbp, 0.0, &x0, t, &opts, &mut []).unwrap().y;
        for k in [&K1, &K2] {
            let back = propagate_state(&crtbp, 0.0, &apply(k, &x1), t, &opts, &mut []).unwrap().y;
            let err = apply(k, &x0) - back;
            let dr = (err[0].powi(2) + err[1].powi(2) + err[2].powi(2)).sqrt();
            assert!(dr < 1e-6, "position error {dr} km");
        }
    }
}

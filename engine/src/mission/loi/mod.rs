//! Lunar-orbit insertion from a free return (seed-001 chapter 5): TLI → free return → LOI-0
//! (retargeting, cislunar) → LOI-1 (capture into an ellipse) → LOI-2 (plane change at apolune)
//! → LOI-3 (circularisation into the low lunar orbit, LLO).
//!
//! In the CRTBP: the target orbit ([`LunarOrbit`]), the two-body three-burn initial estimate of
//! §5.1 (Eqs. 5.1–5.64, [`two_body_estimate`]), a sequence flown as §5.2 shoots it ([`fly`]:
//! Table 5.2's mismatch) or forward from TLI ([`fly_forward`]), the first feasible sequence
//! ([`feasible_patch`]), the optimal sequence from a fixed, variable symmetric or general free
//! return or none ([`optimize_loi`], §5.2–5.4, multiple shooting), and the optimum over a grid
//! of LLO orientations ([`scan`]). In DE421 (§6.1, [`ephemeris`]): the optimum carried from the
//! CRTBP one, with J2 and SRP as options, and the impulse → finite-burn conversion of §6.2.1.
//!
//! Frames and times (seed-001 §5.1–5.2): vectors are in the CRTBP's rotating axes; positions and
//! velocities of the LOI arcs are Moon-centred and *inertial* (v_rot + ω × r_MP, reading A3 in
//! docs/seed-notes.md). Maneuver times t_i are measured from the LLO epoch, the spacecraft's
//! passage through the LLO's ascending node on the Earth–Moon plane (negative before it); t_R is
//! the time from TLI to LOI-0 in a [`LoiPlan`] (inside the NLP with a flyby it is from the flyby,
//! as Eq. 5.139 has it).

pub mod atlas;
pub mod ephemeris;
mod estimate;
mod optimize;
mod orbit;
pub mod scan;
mod sequence;

pub use estimate::{EstimateMap, LoiBurn, TwoBodyEstimate, estimate_map, sphere_of_influence_km, two_body_estimate};
pub use optimize::{
    FreeReturnLimits, InequalityReport, LoiFreeReturn, LoiLimits, LoiRecheck, LoiSolveOptions, LoiSolver, LoiWarmStart,
    OptimalFreeReturn, OptimalLoi, SymmetricLimits, SymmetricType, WarmFlyby, optimize_fixed_free_return, optimize_loi,
    optimize_loi_from, optimize_loi_from_plan, optimize_loi_from_start, periapsis_radius_gradient,
};
pub use orbit::{LunarOrbit, MIN_LLO_ALTITUDE_KM};
pub use sequence::{FeasibleLoi, Flown, ForwardFlight, LoiPlan, feasible_patch, fly, fly_forward, fly_from_tli};

use crate::propagate::IntegrationError;

/// Why an LOI problem has no answer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoiError {
    #[error("invalid input: {field}: {reason}")]
    InvalidInput { field: &'static str, reason: String },
    /// The geometry has no two-body LOI sequence (e.g. the incoming arc never meets the LLO
    /// plane before periapsis-side ±90°, or the capture ellipse would not close).
    #[error("no two-body LOI sequence: {0}")]
    Geometry(String),
    #[error("the free return does not reach the lunar sphere of influence ({radius_km:.1} km)")]
    NoSphereOfInfluence { radius_km: f64 },
    #[error(transparent)]
    Integration(#[from] IntegrationError),
    /// The ephemeris model could not be set up (e.g. the epoch is outside the kernels).
    #[error(transparent)]
    FreeReturn(#[from] crate::mission::free_return::FreeReturnError),
    /// The optimiser ended without an optimum: infeasible, a budget, an undefined point, or
    /// canceled (the variant says which). The message carries the solver's reason, so it is not
    /// also the error's source (an error chain would print it twice).
    #[error("the LOI optimisation ended without an optimum: {0}")]
    NotOptimal(crate::solve::nlp::NlpError),
    /// The steered finite-burn solve ended at a point that costs more than the conversion it
    /// started from (a stationary point of another family, not an optimum worth flying).
    #[error(
        "the steered finite burns ended above their start: {propellant_kg:.1} kg against the conversion's {start_propellant_kg:.1} kg"
    )]
    AboveStart { propellant_kg: f64, start_propellant_kg: f64 },
    /// No start of a single-LLO search reached an optimum ([`atlas::search_loi`]): each
    /// start's reason, in the order they were tried.
    #[error("no start reached an optimum: {reasons}")]
    NoStartConverged { reasons: String },
}

impl From<crate::solve::nlp::NlpError> for LoiError {
    fn from(e: crate::solve::nlp::NlpError) -> Self {
        LoiError::NotOptimal(e)
    }
}

/// The fixed free return of §5.2 for the tests: the minimum-time 0Ai, flyby 100 km, EEI 121 km
/// at −6° (oracle 14; reading A2: Table 5.1's start is this free return).
#[cfg(test)]
fn fixed_free_return() -> (crate::mission::free_return::CrtbpModel, crate::mission::free_return::FreeReturn) {
    use crate::mission::free_return::symmetric::{default_corrector, solve_symmetric};
    use crate::mission::free_return::{CrtbpModel, DAY_S, EntryTarget, FlybyGeometry, Passage};
    let m = CrtbpModel::default();
    let g = FlybyGeometry::planar(100.0, 270.0, Passage::Circumlunar);
    let fr = solve_symmetric(
        &m,
        "0Ai".parse().unwrap(),
        &g,
        &EntryTarget::APOLLO_EEI,
        2.5,
        2.8 * DAY_S,
        &default_corrector(),
        &mut crate::solve::SolveControl::default(),
    )
    .unwrap();
    (m, fr)
}

#[cfg(test)]
mod error_tests {
    use super::LoiError;
    use crate::solve::nlp::NlpError;

    /// The solver's reason is in the message once: an error chain (anyhow's `{:#}`, as the CLI
    /// prints) used to repeat it, because it was also the error's source.
    #[test]
    fn a_solver_stop_is_told_once() {
        let e = LoiError::from(NlpError::Canceled);
        assert!(std::error::Error::source(&e).is_none());
        assert_eq!(format!("{:#}", anyhow::Error::from(e)), "the LOI optimisation ended without an optimum: canceled");
    }
}

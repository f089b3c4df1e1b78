//! Translunar-injection targeting (seed-000).
//!
//! The [`Predictor`] propagates a post-TLI state to the lunar perilune (Eqs. 40–41) and reports
//! the perilune radius, latitude and inclination in the Moon ME frame (Eqs. 45–46). Every TLI
//! problem is one [`PeriluneShooting`] core over a [`Departure`] — how the variables become the
//! post-burn state — solved by the correctors of [`crate::solve`]:
//!
//! - [`SeedTliProblem`] (`coplanar`): seed-000's "Initial Conditions" (Eqs. 17–26) — a circular
//!   parking orbit of altitude A coplanar with the Moon's orbit at a fixed epoch; variables ΔV,
//!   phase γ and optionally flight-path angle φ;
//! - [`OnboardTliProblem`] (`onboard`): from a live nav state (any parking orbit); variables
//!   ignition delay, ΔV magnitude, in-plane and out-of-plane angles; any subset of the targets;
//! - [`MidcourseProblem`](crate::mission::midcourse::MidcourseProblem): the same core from a
//!   coast state, variables the ΔV vector.
//!
//! Module map: `predictor` (perilune prediction and its STM sensitivity), `targets` (perilune
//! targets, scaling, tolerances), `shooting` (the core, the evaluation cache, the solution),
//! `coplanar` (seed formulation and `solve_seed`), `onboard` (nav-state departure), `guess`
//! (automatic initial guesses and the reasons a target is unreachable).

mod coplanar;
mod guess;
mod onboard;
mod predictor;
mod shooting;
mod targets;

pub use crate::mission::burn::ImpulsiveBurn;
pub use coplanar::{
    CoplanarDeparture, CoplanarParkingOrbit, SeedSolveOptions, SeedTliProblem, SeedVariables, solve_seed,
};
pub use guess::onboard_initial_guess;
pub(crate) use onboard::check_start;
pub use onboard::{
    NavStateDeparture, OnboardTliProblem, PinnedIgnition, solve_onboard, solve_onboard_automatic, validate_nav_state,
};
pub use predictor::{FlybyBranch, PeriluneMethod, PerilunePrediction, Predictor};
pub use shooting::{Departed, Departure, PeriluneShooting, TliAlternative, TliSolution, TliVariables};
pub use targets::{PeriluneTargets, TargetScaling};

use crate::astro::ephemeris::EphemerisError;
use crate::astro::forces::DynamicsError;
use crate::propagate::IntegrationError;
use crate::solve::{EvaluationError, SolveError};

/// Why a TLI or mid-course problem has no answer. Causes are kept as sources: a guess whose
/// departure leaves the ephemeris is an [`Ephemeris`](TliError::Ephemeris) error, not
/// "unreachable".
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TliError {
    #[error("no perilune within {max_days:.1} days of TLI (the trajectory does not reach the Moon)")]
    NoPerilune { max_days: f64 },
    #[error(transparent)]
    Ephemeris(#[from] EphemerisError),
    #[error(transparent)]
    Integration(#[from] IntegrationError),
    #[error("invalid input: {field}: {reason}")]
    InvalidInput { field: &'static str, reason: String },
    /// The corrector could not run, or stopped on an evaluation it could not recover from.
    #[error("the corrector failed: {0}")]
    Solver(#[source] SolveError),
    /// The search ran and no trajectory meets the targets.
    #[error("no trajectory reaches the targets: {reason}")]
    Unreachable { reason: String },
    /// A corrector stepped outside the region the problem searches (e.g. a ΔV no TLI needs):
    /// the step is refused and shortened.
    #[error("outside the search region: {reason}")]
    OutsideSearch { reason: String },
    /// Solutions were found, none on the asked-for flyby branch.
    #[error("no {requested:?} solution found (found: {found:?}): {reason}")]
    BranchNotFound { requested: FlybyBranch, found: Vec<FlybyBranch>, reason: String },
}

impl From<DynamicsError> for TliError {
    fn from(e: DynamicsError) -> Self {
        TliError::Integration(IntegrationError::Dynamics(e))
    }
}

impl TliError {
    /// How a corrector should treat a failed evaluation.
    pub fn as_evaluation_error(&self) -> EvaluationError {
        match self {
            TliError::NoPerilune { .. } | TliError::OutsideSearch { .. } => {
                EvaluationError::Infeasible(self.to_string())
            }
            TliError::Integration(IntegrationError::StepSizeUnderflow { .. }) => {
                EvaluationError::Infeasible(self.to_string())
            }
            // Hitting the Earth's centre or a singular point is a property of this x, not fatal.
            TliError::Integration(IntegrationError::Dynamics(DynamicsError::Singular { .. })) => {
                EvaluationError::Infeasible(self.to_string())
            }
            _ => EvaluationError::Fatal(self.to_string()),
        }
    }

    pub(crate) fn invalid(field: &'static str, reason: impl Into<String>) -> Self {
        TliError::InvalidInput { field, reason: reason.into() }
    }
}

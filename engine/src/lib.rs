//! lunar-engine: the astrodynamics and targeting engine of lunar-targeting.
//!
//! The front door is [`Targeter`]: built once from an ephemeris, one method per targeting
//! problem. Seed-000's nominal TLI in three lines:
//!
//! ```
//! use lunar_engine::prelude::*;
//!
//! let targeter = Targeter::embedded_de421();
//! let tli = targeter.coplanar_tli(&CoplanarTli::seed000_nominal(), &mut SolveControl::default())?;
//!
//! assert!(tli.converged);
//! assert!((tli.perilune.radius_km - 2605.5).abs() < 1e-3); // 1 m, seed-000's tolerance
//! assert!((tli.variables.dv_km_s - 3.1034).abs() < 2e-3); // seed-000's nominal ΔV, 3.1034 km/s
//! # Ok::<(), lunar_engine::TliError>(())
//! ```
//!
//! Layout of the crate, from the ground up:
//! - [`astro`]: time (TDB), ephemerides (DE421 kernels, analytic and circular models), frames,
//!   conics, force models with their Jacobians;
//! - [`propagate`]: integrators (DOP853, DOPRI5, fixed-step RK), events, state-transition
//!   matrices and tangent vectors;
//! - [`solve`]: the correctors (Broyden, Gauss–Newton, Levenberg–Marquardt, dogleg, Powell's
//!   hybrid) behind one residual-problem trait, the NLP seam, and [`SolveControl`];
//! - [`mission`]: the targeting problems of the seeds (TLI, mid-course, free returns, LOI);
//! - `targeter`: the façade over `mission`, re-exported here;
//! - [`picture`]: trajectory pictures as SVG (drawing only: paths in, text out).
//!
//! This crate reads no clock, no environment and no network, and it depends on no transport,
//! async runtime, recording or wire format: its `Cargo.toml` is the proof. The daemon, the CLI
//! and the recording live in the `lunar-targeting` crate above it (ARCHITECTURE.md). The lower
//! layers stay public for users who build their own problems; a rig that only solves needs the
//! prelude.

pub mod astro;
pub mod mission;
pub mod picture;
pub mod propagate;
pub mod solve;
mod targeter;

pub use astro::{EpochTdb, StateVector};
pub use mission::burn::ImpulsiveBurn;
pub use mission::free_return::{EntryTarget, FlybyGeometry, FreeReturn, FreeReturnError, FreeReturnType};
pub use mission::loi::{LoiError, LoiFreeReturn, LunarOrbit, OptimalLoi, TwoBodyEstimate};
pub use mission::tli::{FlybyBranch, PerilunePrediction, PeriluneTargets, SeedVariables, TliError, TliSolution};
pub use solve::{CorrectorMethod, CorrectorOptions, IterationReport, SolveControl};
pub use targeter::{
    CoplanarTli, EphemerisFreeReturn, ForceModel, LoiOptions, Midcourse, OnboardTli, SearchedEphemerisLoi, Targeter,
};

/// What a program that solves (and does not build its own problems) needs.
pub mod prelude {
    pub use crate::astro::{EpochTdb, StateVector};
    pub use crate::mission::free_return::{EntryTarget, FlybyGeometry, FreeReturnType};
    pub use crate::mission::loi::LunarOrbit;
    pub use crate::mission::tli::{FlybyBranch, PeriluneTargets, SeedSolveOptions, SeedVariables};
    pub use crate::solve::{CorrectorMethod, CorrectorOptions, SolveControl};
    pub use crate::targeter::{CoplanarTli, ForceModel, LoiOptions, Midcourse, OnboardTli, Targeter};
}

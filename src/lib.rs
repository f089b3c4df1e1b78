//! lunar-targeting: translunar targeting for onboard use and in-the-loop rigs.
//!
//! Layout of the crate, from the ground up:
//! - [`astro`]: time (TDB), ephemerides (DE421 kernels, analytic and circular models), frames,
//!   force models with their Jacobians;
//! - [`propagate`]: integrators (DOP853, DOPRI5, fixed-step RK), events, state-transition
//!   matrices;
//! - [`solve`]: the correctors (Broyden, Gauss–Newton, Levenberg–Marquardt, dogleg, Powell's
//!   hybrid) behind one residual-problem trait;
//! - [`target`]: the targeting problems of the seeds (TLI, mid-course, free returns);
//! - [`service`]: what `lunar-targetd` does with its inputs (intake, workers, clock, shutdown),
//!   independent of the transport;
//! - [`bus`] (feature `bus`): the Zenoh transport of the daemon and the request client.
//!
//! The engine (`astro`, `propagate`, `solve`, `target`) reads no clock, no environment and no
//! network; see ARCHITECTURE.md for what each layer must not know.

pub mod astro;
#[cfg(feature = "bus")]
pub mod bus;
pub mod propagate;
pub mod record;
pub mod service;
pub mod solve;
pub mod target;

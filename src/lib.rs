//! lunar-targeting: translunar targeting for onboard use and in-the-loop rigs.
//!
//! This crate is the daemon and its tools, standing on the engine crate `lunar-engine`, which it
//! re-exports whole: `lunar_targeting::Targeter`, `lunar_targeting::prelude::*` and the engine's
//! modules (`astro`, `propagate`, `solve`, `mission`, `picture`) are the engine's own. Seed-000's
//! nominal TLI through this crate's door:
//!
//! ```
//! use lunar_targeting::prelude::*;
//!
//! let targeter = Targeter::embedded_de421();
//! let tli = targeter.coplanar_tli(&CoplanarTli::seed000_nominal(), &mut SolveControl::default())?;
//! assert!((tli.perilune.radius_km - 2605.5).abs() < 1e-3); // 1 m, seed-000's tolerance
//! # Ok::<(), lunar_targeting::TliError>(())
//! ```
//!
//! Layout of the crate:
//! - `service`: the daemon's decisions without a transport — intake, jobs, workers, the clock,
//!   shutdown, the answers journal, signing — publishing through an `Outbox`;
//! - `record`: the MCAP session recording, replay, recovery, summary, the Foxglove view and
//!   export;
//! - `bus` (feature `bus`): the Zenoh transport, the request client, the live view.
//!
//! Those three are public for the two binaries and the tests, which are separate crates; they
//! are not a library surface, so rustdoc leaves them out (ARCHITECTURE.md maps them).

pub use lunar_engine::*;

#[cfg(feature = "bus")]
#[doc(hidden)]
pub mod bus;
#[doc(hidden)]
pub mod record;
#[doc(hidden)]
pub mod service;

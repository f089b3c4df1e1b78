//! The targeting service: everything `lunar-targetd` does between bytes in and bytes out,
//! without knowing how the bytes travel.
//!
//! Layout:
//! - [`config`]: the daemon's TOML configuration and its defaults;
//! - [`clock`]: the active clock (wall, or sim time driven by ClockTick);
//! - [`outbox`]: where outputs go (Zenoh in the daemon, a vector in tests and replay);
//! - [`queue`]: the bounded job queue between intake and the workers;
//! - [`engine`]: one request → one engine solve (TLI, onboard TLI, mid-course);
//! - [`intake`]: decoding, validation, rejection codes, duplicates, cancel, nav-state table;
//! - [`workers`]: the pool of solver threads and what they publish;
//! - [`shutdown`]: the drain-or-cancel sequence.
//!
//! This module must not know Zenoh: it sees inputs as `(channel, key, bytes)` and publishes
//! through [`outbox::Outbox`]. That is what lets `replay` run the same logic from a recording.

pub mod clock;
pub mod config;
pub mod engine;
pub mod intake;
pub mod outbox;
pub mod queue;
pub mod shutdown;
pub mod workers;

pub use clock::{ActiveClock, ClockMode};
pub use config::{ConfigError, DaemonConfig};
pub use intake::{Input, InputChannel, Service, ServiceStats};
pub use outbox::{Delivery, Outbox, Output};

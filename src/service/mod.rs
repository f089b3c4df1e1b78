//! The targeting service: everything `lunar-targetd` does between bytes in and bytes out,
//! without knowing how the bytes travel.
//!
//! Layout:
//! - [`config`]: the daemon's TOML configuration and its defaults;
//! - [`clock`]: the active clock (wall, or sim time driven by ClockTick);
//! - [`outbox`]: where outputs go (Zenoh in the daemon, a vector in tests and replay);
//! - [`queue`]: the bounded job queue between intake and the workers;
//! - [`engine`]: one request → one engine solve (TLI, onboard TLI, mid-course, free return,
//!   LOI);
//! - [`loi`]: LOI requests, impulsive, converted to finite burns, or steered;
//! - [`plan`]: a solution's burns as the wire's burn plan;
//! - [`scan`]: a scan request's grid on several threads, its cells told in order;
//! - [`feasibility`]: a free-return feasibility map, its cells told as the sweep decides them;
//! - [`observation`]: the [`SessionLog`] trait a recorder implements, and the [`Observation`]s
//!   that make replay exact;
//! - [`job`]: a job's life — the request, its cancel flag and reason, live or replayed, how it
//!   ended;
//! - [`shared`]: what intake, workers, housekeeping and shutdown share (queue, job table,
//!   counters, lifecycle, events, idle waiting);
//! - [`intake`]: decoding, validation, rejection codes, duplicates, cancel, nav-state table;
//! - [`rejections`]: which rejections are logged, published and recorded in a flood;
//! - [`answers`]: the answered-request journal a restart reads back;
//! - [`signing`]: Ed25519 signatures of the burns published, and their check;
//! - [`workers`]: the pool of solver threads, their telemetry and stop rule, what they publish;
//! - [`shutdown`]: the drain-or-cancel sequence.
//!
//! Imports go one way: `config, clock, outbox, observation, queue, job, answers, rejections, signing` ←
//! `shared` ← `workers` ← `intake`, and `shutdown` on `shared` and `workers`. This module must not know Zenoh or
//! MCAP: it sees inputs as `(channel, key, bytes)`, publishes through [`Outbox`] and logs
//! through [`SessionLog`]. That is what lets `record::replay` run the same logic from a
//! recording.

pub mod answers;
pub mod clock;
pub mod config;
pub mod engine;
pub mod feasibility;
pub mod intake;
pub mod job;
pub mod loi;
pub mod observation;
pub mod outbox;
pub mod plan;
pub mod queue;
pub mod rejections;
pub mod scan;
pub mod shared;
pub mod shutdown;
pub mod signing;
pub mod workers;

pub use clock::{ActiveClock, ClockMode};
pub use config::{AnswersSection, ConfigError, DaemonConfig, NavSection, RecordSection};
pub use intake::{Input, InputChannel, IntakeContext, Service};
pub use job::{CancelFlag, CancelReason, Job, JobEnding, JobMode};
pub use observation::{Observation, SessionLog, TruncatedInput};
pub use outbox::{Delivery, Outbox, Output};
pub use shared::{ServiceStats, Shared};

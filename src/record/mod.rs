//! Session recording to MCAP, and what reads it back: replay, recovery, summary.
//!
//! - [`channels`]: one MCAP channel per kind of key (the request id or vehicle is in the
//!   payload); schemas named by type path, described in text a reader can use;
//! - [`recorder`]: the writer thread behind a bounded channel (drops counted, never silent),
//!   `.part` renamed on finish, periodic flush;
//! - [`replay`]: recorded inputs through the same service logic without Zenoh, every output
//!   byte compared;
//! - [`recover`]: a crashed session's `.part` rewritten as a valid file;
//! - [`summary`]: requests, results and burns as a table;
//! - [`foxglove_view`]: lunar-targetd messages drawn in Foxglove's well-known schemas (3D scene,
//!   plots, logs), one at a time: for [`export`] and the daemon's live view;
//! - [`export`]: a recording through that view into an MCAP file Foxglove opens.
//!
//! `record` depends on `service`'s public types only: the [`Recorder`] implements
//! `service::SessionLog`. What replay needs beyond the raw inputs is recorded too, as
//! [`Observation`]s on their own channel: the active-clock reading, queue length and lifecycle each input met at intake, and
//! when each job finished and whether (and after which telemetry message) it was canceled. With
//! them, decisions that depend on timing (BUSY, DUPLICATE of a running job, a cancel or
//! deadline mid-solve) replay exactly.

pub mod channels;
pub mod export;
pub mod foxglove_view;
pub mod recorder;
pub mod recover;
pub mod replay;
pub mod summary;

pub use crate::service::Observation;
pub use recorder::{Recorder, RecorderOptions, SessionInfo};

/// Topic of the observation channel (not a Zenoh key).
pub const OBSERVATION_TOPIC: &str = "_lunar-targetd/observations";
/// Attachment holding the effective configuration.
pub const CONFIG_ATTACHMENT: &str = "config.toml";
/// Name of the metadata record.
pub const METADATA_NAME: &str = "lunar-targetd";

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("mcap: {0}")]
    Mcap(String),
    #[error("{0}")]
    Invalid(String),
}

impl RecordError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        RecordError::Io { path: path.display().to_string(), source }
    }
}

impl From<mcap::McapError> for RecordError {
    fn from(e: mcap::McapError) -> Self {
        RecordError::Mcap(e.to_string())
    }
}

/// Schema and config hashes in the metadata use the wire's payload digest.
pub use lunar_proto::codec::fnv1a64;

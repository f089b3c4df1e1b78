//! What the service tells a session log: every input, every output, and the facts it decided
//! on that are not in the input bytes ([`Observation`]s). `record` implements [`SessionLog`]
//! with an MCAP writer; the service knows only this trait.

use lunar_proto as proto;
use serde::{Deserialize, Serialize};

use super::answers::StoredAnswer;

/// Facts intake and the workers saw that are not in the input bytes. With them, decisions that
/// depend on timing (BUSY, DUPLICATE of a running job, a cancel or deadline mid-solve) replay
/// exactly. The encoding (postcard) is part of the recording format.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Observation {
    /// What the input with log sequence `input_sequence` met at intake.
    Intake {
        input_sequence: u64,
        /// The active clock's reading (`None`: a sim clock before its first tick).
        clock_ns: Option<i64>,
        queue_len: u32,
        lifecycle: proto::Lifecycle,
        /// The key it arrived on, when the recording's channel does not say it (nav states of
        /// every vehicle share one channel).
        key: Option<String>,
        /// Set when only the first bytes of an oversize input were recorded.
        truncated: Option<TruncatedInput>,
    },
    /// A job reached its final state.
    JobFinished {
        request_id: String,
        /// Whether it reached a solver (false: canceled or expired while queued).
        started: bool,
        /// Raised cancel flag: reason code (1 request, 2 deadline, 3 shutdown) and how many
        /// telemetry messages had been published when the solver stopped.
        canceled: Option<(u8, u32)>,
        /// Active-clock readings when the solve started and ended (`None`: it never started,
        /// or the clock was unset). The result's solve time, and the clock the ignition was
        /// checked against.
        solve_clock_ns: Option<(i64, i64)>,
    },
    /// Answers remembered from earlier sessions (the answered-request journal), loaded at
    /// start-up before the first input.
    Restored { answers: Vec<StoredAnswer> },
}

/// An oversize input, recorded as its first [`TruncatedInput::PREFIX_BYTES`] bytes (enough
/// for intake to read a request id and give the same rejection again) plus these.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TruncatedInput {
    /// The full payload length.
    pub len: u64,
    /// FNV-1a 64 of the full payload: tells two floods apart (identity, not security).
    pub fnv1a64: u64,
}

impl TruncatedInput {
    pub const PREFIX_BYTES: usize = 256;
}

/// Where a session is logged. Calls never block the caller for long and never fail: a log
/// that cannot keep up drops records and counts them.
pub trait SessionLog: Send + Sync {
    /// An input as it arrived on `key`; returns its sequence number in the log.
    fn input(&self, key: &str, clock_ns: Option<i64>, payload: &[u8]) -> u64;
    /// An output as it was published on `key`.
    fn output(&self, key: &str, clock_ns: Option<i64>, payload: &[u8]);
    fn observation(&self, observation: &Observation, clock_ns: Option<i64>);
    /// Records dropped so far.
    fn dropped(&self) -> u64;
}

//! A job's life: the accepted request, its cancel flag and why it was raised, whether it runs
//! live or from a recording, and how it ended.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};

use lunar_proto as proto;

/// Why a job's cancel flag was raised. The code is what recordings store.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum CancelReason {
    None = 0,
    Requested = 1,
    Deadline = 2,
    Shutdown = 3,
}

impl CancelReason {
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The reason for a recorded code (unknown codes read as `None`).
    pub fn from_code(code: u8) -> Self {
        match code {
            1 => CancelReason::Requested,
            2 => CancelReason::Deadline,
            3 => CancelReason::Shutdown,
            _ => CancelReason::None,
        }
    }
}

/// The flag the engine polls between iterations, with the first reason it was raised for.
#[derive(Debug, Default)]
pub struct CancelFlag {
    pub flag: AtomicBool,
    reason: AtomicU8,
}

impl CancelFlag {
    /// The first reason wins.
    pub fn raise(&self, reason: CancelReason) {
        let _ = self.reason.compare_exchange(0, reason.code(), Ordering::AcqRel, Ordering::Acquire);
        self.flag.store(true, Ordering::Release);
    }
    pub fn reason(&self) -> CancelReason {
        CancelReason::from_code(self.reason.load(Ordering::Acquire))
    }
    pub fn is_raised(&self) -> bool {
        self.flag.load(Ordering::Acquire)
    }
}

/// An accepted request on its way to a worker.
#[derive(Debug)]
pub struct Job {
    /// The request id within its owner's key space (`proto::keys::exchange_id`): what the
    /// job table, the journal and every answer key use.
    pub exchange: String,
    pub request: proto::TargetRequest,
    pub nav: Option<proto::NavState>,
    pub cancel: Arc<CancelFlag>,
    /// Active-clock reading when the request arrived: the stamp of every output it causes.
    pub stamp_ns: i64,
    pub mode: JobMode,
}

/// Live jobs watch the clock and their cancel flag; replayed jobs are canceled where the
/// recording says they were, and never read the clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JobMode {
    Live,
    /// `canceled`: (reason, telemetry messages published before the solver stopped).
    Replay {
        started: bool,
        canceled: Option<(CancelReason, u32)>,
        /// The recorded active-clock readings around the solve.
        solve_clock_ns: Option<(i64, i64)>,
    },
}

/// How a job ended, as the recording keeps it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JobEnding {
    /// Whether it reached a solver (false: canceled or expired while queued).
    pub started: bool,
    /// The raised cancel flag and how many telemetry messages had been published then.
    pub canceled: Option<(CancelReason, u32)>,
    /// Active-clock readings when the solve started and ended.
    pub solve_clock_ns: Option<(i64, i64)>,
}

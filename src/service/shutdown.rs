//! The shutdown sequence, transport-independent: stop accepting, let queued and running jobs
//! finish within the drain timeout, cancel whatever is left (each still publishes a final
//! result), then stop the workers.
//!
//! The transport calls this after its signal arrives and before it closes its session.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::job::CancelReason;
use super::shared::Shared;
use super::workers::WorkerPool;

#[derive(Clone, Debug, PartialEq)]
pub struct ShutdownReport {
    /// All jobs finished on their own within the drain timeout.
    pub drained: bool,
    /// Jobs canceled when the drain timeout ran out.
    pub canceled: usize,
    pub elapsed: Duration,
}

/// Drains or cancels, then joins the workers. Every accepted request has its final result
/// published when this returns.
pub fn drain_or_cancel(shared: &Arc<Shared>, workers: WorkerPool, drain_timeout: Duration) -> ShutdownReport {
    let start = Instant::now();
    shared.begin_drain();
    let drained = shared.wait_idle(drain_timeout);
    let canceled = if drained { 0 } else { shared.cancel_all(CancelReason::Shutdown) };
    // Cancellation is cooperative and checked every iteration: workers return promptly.
    shared.queue.close();
    workers.join();
    shared.mark_stopped();
    shared.publish_housekeeping();
    ShutdownReport { drained, canceled, elapsed: start.elapsed() }
}

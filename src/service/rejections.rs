//! How much of the rejected traffic is logged and recorded.
//!
//! Every rejected input is answered (its sender's ack, when it names an id) and counted. A
//! flood of them must not fill the disk or the log: the first `rejected_burst`, then
//! `rejected_per_s`, are logged (one WARN line), published as events and recorded; the rest
//! are answered but only counted (`recorder_drops` in housekeeping), within a byte budget per
//! session. A rejected input changes no service state, so leaving it and its answers out of
//! the recording leaves replay exact.
//!
//! The bucket runs on the monotonic wall clock (`Instant`), not the active clock: it shapes
//! logging, which replay does not compare, and a sim clock may stand still.

use std::time::Instant;

use super::config::RecordSection;

/// Whether a rejection is logged and recorded, and when suppression starts or ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Admission {
    Logged,
    Suppressed,
}

/// A change of regime that deserves one event of its own.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Episode {
    /// Suppression began (rate, or the byte budget when `budget_spent`).
    Began { budget_spent: bool },
    /// Rejections are logged again; this many were suppressed meanwhile.
    Ended { suppressed: u64 },
}

#[derive(Debug)]
pub struct RejectionLimiter {
    per_s: f64,
    burst: f64,
    tokens: f64,
    refilled_at: Instant,
    budget_left_bytes: u64,
    suppressing: bool,
    suppressed_in_episode: u64,
}

impl RejectionLimiter {
    pub fn new(config: &RecordSection, now: Instant) -> Self {
        let burst = f64::from(config.rejected_burst);
        Self {
            per_s: config.rejected_per_s,
            burst,
            tokens: burst,
            refilled_at: now,
            budget_left_bytes: config.rejected_budget_bytes,
            suppressing: false,
            suppressed_in_episode: 0,
        }
    }

    /// Decides for one rejected input whose record would take `record_bytes`.
    pub fn admit(&mut self, record_bytes: u64, now: Instant) -> (Admission, Option<Episode>) {
        let elapsed_s = now.saturating_duration_since(self.refilled_at).as_secs_f64();
        self.tokens = (self.tokens + elapsed_s * self.per_s).min(self.burst);
        self.refilled_at = now;
        let budget_ok = record_bytes <= self.budget_left_bytes;
        if self.tokens >= 1.0 && budget_ok {
            self.tokens -= 1.0;
            self.budget_left_bytes -= record_bytes;
            let ended = self.suppressing.then(|| Episode::Ended { suppressed: self.suppressed_in_episode });
            self.suppressing = false;
            self.suppressed_in_episode = 0;
            return (Admission::Logged, ended);
        }
        let began = (!self.suppressing).then_some(Episode::Began { budget_spent: !budget_ok });
        self.suppressing = true;
        self.suppressed_in_episode += 1;
        (Admission::Suppressed, began)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn config(per_s: f64, burst: u32, budget: u64) -> RecordSection {
        RecordSection {
            rejected_per_s: per_s,
            rejected_burst: burst,
            rejected_budget_bytes: budget,
            ..Default::default()
        }
    }

    #[test]
    fn a_burst_is_logged_then_the_rate_then_suppression_is_announced_once() {
        let t0 = Instant::now();
        let mut l = RejectionLimiter::new(&config(10.0, 3, u64::MAX), t0);
        for _ in 0..3 {
            assert_eq!(l.admit(10, t0), (Admission::Logged, None));
        }
        assert_eq!(l.admit(10, t0), (Admission::Suppressed, Some(Episode::Began { budget_spent: false })));
        assert_eq!(l.admit(10, t0), (Admission::Suppressed, None));
        // 0.1 s at 10/s refills one token: logged again, and the episode's count is told.
        let t1 = t0 + Duration::from_millis(100);
        assert_eq!(l.admit(10, t1), (Admission::Logged, Some(Episode::Ended { suppressed: 2 })));
    }

    #[test]
    fn the_byte_budget_ends_recording_for_the_session() {
        let t0 = Instant::now();
        let mut l = RejectionLimiter::new(&config(1e9, 1000, 250), t0);
        assert_eq!(l.admit(200, t0).0, Admission::Logged);
        assert_eq!(l.admit(100, t0), (Admission::Suppressed, Some(Episode::Began { budget_spent: true })));
        // A smaller record still fits what is left.
        assert_eq!(l.admit(50, t0 + Duration::from_secs(1)).0, Admission::Logged);
        assert_eq!(l.admit(1, t0 + Duration::from_secs(2)).0, Admission::Suppressed);
    }
}

//! The active clock. Deadlines and stamps use it; the engine never does.
//!
//! - `wall`: nanoseconds since the Unix epoch, read from the system clock.
//! - `sim`: the latest ClockTick's `sim_time_ns` (TDB ns past J2000, as the rig says). Before
//!   the first tick the clock is unset: deadlines cannot have passed and stamps are 0.

use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicI64, Ordering};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClockMode {
    Wall,
    Sim,
}

impl ClockMode {
    /// An active-clock reading on the epochs' scale, TDB seconds past J2000: sim time is TDB
    /// already; wall time is Unix UTC, taken through hifitime's leap seconds and SPICE's ET
    /// model (as `EpochTdb::parse` takes a UTC epoch).
    pub fn reading_tdb_s(self, reading_ns: i64) -> f64 {
        match self {
            ClockMode::Sim => reading_ns as f64 * 1e-9,
            ClockMode::Wall => hifitime::Epoch::from_unix_seconds(reading_ns as f64 * 1e-9).to_et_seconds(),
        }
    }
}

/// Shared by intake (which advances sim time) and workers (which check deadlines).
#[derive(Debug)]
pub struct ActiveClock {
    mode: ClockMode,
    /// Sim time, or in replay the recorded reading; `i64::MIN` = unset.
    set_ns: AtomicI64,
    /// Replay pins the clock to recorded readings even in wall mode.
    pinned: bool,
}

const UNSET: i64 = i64::MIN;

impl ActiveClock {
    pub fn new(mode: ClockMode) -> Self {
        Self { mode, set_ns: AtomicI64::new(UNSET), pinned: false }
    }

    /// A clock that only moves when told to (replay): `now_ns` is the last `set_ns`.
    pub fn pinned(mode: ClockMode) -> Self {
        Self { mode, set_ns: AtomicI64::new(UNSET), pinned: true }
    }

    pub fn mode(&self) -> ClockMode {
        self.mode
    }

    /// The current time, `None` while a sim (or pinned) clock has not been set.
    pub fn now_ns(&self) -> Option<i64> {
        if self.mode == ClockMode::Wall && !self.pinned {
            return Some(wall_now_ns());
        }
        match self.set_ns.load(Ordering::Acquire) {
            UNSET => None,
            t => Some(t),
        }
    }

    /// Advances sim time (a ClockTick) or the pinned clock (replay). Time never runs
    /// backwards: an older tick is ignored and `false` returned.
    pub fn set_ns(&self, t_ns: i64) -> bool {
        let mut current = self.set_ns.load(Ordering::Acquire);
        loop {
            if current != UNSET && t_ns < current {
                return false;
            }
            match self.set_ns.compare_exchange(current, t_ns, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) => return true,
                Err(seen) => current = seen,
            }
        }
    }

    /// Whether a deadline has passed in the active clock.
    pub fn passed(&self, deadline_ns: i64) -> bool {
        self.now_ns().is_some_and(|now| now >= deadline_ns)
    }
}

/// Nanoseconds since the Unix epoch. The only wall-clock read that decides an answer (the
/// rejection limiter's monotonic `Instant` shapes logging only).
pub fn wall_now_ns() -> i64 {
    match std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
        Ok(d) => i64::try_from(d.as_nanos()).unwrap_or(i64::MAX),
        Err(_) => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_is_unset_until_the_first_tick_and_never_runs_backwards() {
        let c = ActiveClock::new(ClockMode::Sim);
        assert_eq!(c.now_ns(), None);
        assert!(!c.passed(i64::MIN + 1));
        assert!(c.set_ns(100));
        assert!(!c.set_ns(50));
        assert_eq!(c.now_ns(), Some(100));
        assert!(c.passed(100));
        assert!(!c.passed(101));
    }

    /// ET − UTC on 2000-01-01 is 32 leap seconds + 32.184 s (TT − TAI), to within the
    /// 1.7 ms periodic TDB − TT term; sim readings are TDB already.
    #[test]
    fn clock_readings_convert_to_tdb_seconds_past_j2000() {
        let j2000_utc_unix_ns = 946_728_000_000_000_000;
        let t = ClockMode::Wall.reading_tdb_s(j2000_utc_unix_ns);
        assert!((t - 64.184).abs() < 2e-3, "{t}");
        assert_eq!(ClockMode::Sim.reading_tdb_s(1_500_000_000), 1.5);
    }

    #[test]
    fn wall_clock_reads_the_system_time() {
        let c = ActiveClock::new(ClockMode::Wall);
        let t = c.now_ns().unwrap();
        // 2020-01-01 in Unix ns: the machine's clock is later than that.
        assert!(t > 1_577_836_800_000_000_000);
    }
}

//! Epochs. hifitime handles calendars and time scales at the edges; inside the engine an epoch is
//! one `f64` of TDB seconds past J2000 (2000-01-01T12:00:00 TDB), the independent variable of
//! SPICE kernels ("ephemeris time").

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Seconds in a Julian day.
pub const SECONDS_PER_DAY: f64 = 86_400.0;

#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum TimeError {
    #[error("cannot parse epoch {text:?}: {reason}")]
    Parse { text: String, reason: String },
    #[error("epoch is not finite")]
    NotFinite,
}

/// An instant as TDB seconds past J2000.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd, Serialize, Deserialize)]
pub struct EpochTdb(f64);

impl EpochTdb {
    pub const J2000: EpochTdb = EpochTdb(0.0);

    pub fn from_tdb_seconds(seconds_past_j2000: f64) -> Result<Self, TimeError> {
        if seconds_past_j2000.is_finite() { Ok(Self(seconds_past_j2000)) } else { Err(TimeError::NotFinite) }
    }

    pub fn tdb_seconds(self) -> f64 {
        self.0
    }

    pub fn plus_seconds(self, dt_s: f64) -> Self {
        Self(self.0 + dt_s)
    }

    /// Parses an ISO-8601 / Gregorian epoch with an optional time-scale suffix (`UTC`, `TT`,
    /// `TAI`, `TDB`, `ET`, `GPST`); no suffix means UTC (hifitime's rule).
    ///
    /// An epoch written in TDB or ET is taken exactly as written. Any other scale goes to TDB
    /// through hifitime's leap-second table and SPICE's ET model (the one the kernels use).
    pub fn parse(text: &str) -> Result<Self, TimeError> {
        let trimmed = text.trim();
        let epoch = hifitime::Epoch::from_str(trimmed)
            .map_err(|e| TimeError::Parse { text: text.to_string(), reason: e.to_string() })?;
        // Kernels are indexed by SPICE's ET, so other scales go through SPICE's TDB model
        // (hifitime's `to_et_seconds`); an epoch written in TDB or ET is taken as written.
        let seconds = match epoch.time_scale {
            hifitime::TimeScale::TDB => epoch.to_tdb_seconds(),
            _ => epoch.to_et_seconds(),
        };
        Self::from_tdb_seconds(seconds)
    }

    pub fn to_hifitime(self) -> hifitime::Epoch {
        hifitime::Epoch::from_tdb_seconds(self.0)
    }

    /// ISO-8601 in TDB with a trailing ` TDB`, to the nanosecond.
    pub fn iso_tdb(self) -> String {
        format!("{}", self.to_hifitime().to_time_scale(hifitime::TimeScale::TDB))
    }

    /// ISO-8601 in UTC with a trailing ` UTC` (through SPICE's ET model, as `parse`).
    pub fn iso_utc(self) -> String {
        format!("{}", hifitime::Epoch::from_et_seconds(self.0).to_time_scale(hifitime::TimeScale::UTC))
    }

    /// Julian centuries of TDB past J2000 (the argument of the analytic series).
    pub fn julian_centuries(self) -> f64 {
        self.0 / (36_525.0 * SECONDS_PER_DAY)
    }
}

impl fmt::Display for EpochTdb {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.iso_tdb())
    }
}

impl FromStr for EpochTdb {
    type Err = TimeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tdb_label_is_taken_exactly() {
        let t = EpochTdb::parse("2000-01-11T12:00:00 TDB").unwrap();
        assert_eq!(t.tdb_seconds(), 10.0 * SECONDS_PER_DAY);
        assert_eq!(EpochTdb::parse("2000-01-01T12:00:00 TDB").unwrap(), EpochTdb::J2000);
    }

    /// Leap-second example: at 2000-01-19T23:00:00 UTC, TT−UTC = 64.184 s (32 leap seconds plus
    /// 32.184 s). A value of ≈ 0.000402 s is sometimes quoted for TDB−TT there; we do not reproduce it.
    /// SPICE's ET model (naif0012.tls: K = 1.657e-3 s, EB = 1.671e-2, M0 = 6.239996 rad,
    /// M1 = 1.99096871e-7 rad/s; TDB−TT = K sin(M + EB sin M)) gives 0.000456 s, and so does
    /// hifitime; the six-term Fairhead–Bretagnon series gives 0.000431 s. We follow SPICE,
    /// because the ephemeris kernels are indexed by SPICE's ET, and check against its formula
    /// (hifitime's own TDB model differs from it by 3e-7 s here).
    #[test]
    fn utc_tt_tdb_offsets_at_lunar_perigee_2000_01_19() {
        let utc = hifitime::Epoch::from_str("2000-01-19T23:00:00 UTC").unwrap();
        assert_eq!(utc.leap_seconds(true).unwrap(), 32.0);
        let tt = utc.to_tt_since_j2k().to_seconds();
        let utc_past_j2000_s = 18.0 * SECONDS_PER_DAY + 11.0 * 3600.0;
        assert!((tt - utc_past_j2000_s - 64.184).abs() < 1e-6, "TT-UTC = {}", tt - utc_past_j2000_s);
        let tdb = EpochTdb::parse("2000-01-19T23:00:00 UTC").unwrap().tdb_seconds();
        let m = 6.239996 + 1.99096871e-7 * tt;
        let spice_tdb_minus_tt = 1.657e-3 * (m + 1.671e-2 * m.sin()).sin();
        assert!((spice_tdb_minus_tt - 0.000456).abs() < 1e-6);
        assert!((tdb - tt - spice_tdb_minus_tt).abs() < 1e-7, "TDB-TT = {}", tdb - tt);
    }

    #[test]
    fn garbage_is_a_named_error() {
        assert!(matches!(EpochTdb::parse("yesterday"), Err(TimeError::Parse { .. })));
        assert_eq!(EpochTdb::from_tdb_seconds(f64::NAN), Err(TimeError::NotFinite));
    }
}

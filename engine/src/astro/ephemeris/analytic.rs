//! Low-precision analytic Moon and Sun: the truncated series of Montenbruck & Gill, *Satellite
//! Orbits* (2000) §3.3.2, Eqs. (3.43)–(3.49), mean ecliptic and equinox of J2000 rotated to the
//! equator. Seed-000 asks for fast "curve fits" instead of a full ephemeris; this is the
//! classic one. Its error against DE421 over 2000–2050 is measured by `lunar-target
//! ephem-accuracy` and bounded in the tests (README "Ephemerides" gives the numbers).
//!
//! Velocities are exact derivatives of the series (forward-mode dual numbers in time).

use super::{Coverage, Ephemeris, EphemerisError};
use crate::astro::constants::de421::{GM_EARTH_KM3_S2, GM_MOON_KM3_S2};
use crate::astro::dual::Dual;
use crate::astro::time::SECONDS_PER_DAY;
use crate::astro::{Body, EpochTdb, StateVector};
use nalgebra::Vector3;

type D1 = Dual<1>;

const DEG: f64 = std::f64::consts::PI / 180.0;
const ARCSEC: f64 = DEG / 3600.0;
/// Obliquity used by the series (23.43929111°).
const OBLIQUITY_RAD: f64 = 23.439_291_11 * DEG;
const SECONDS_PER_CENTURY: f64 = 36_525.0 * SECONDS_PER_DAY;

/// The analytic model. Coverage 1900–2100: the series are fitted to the present era and we do
/// not claim them beyond it.
#[derive(Clone, Debug, Default)]
pub struct AnalyticMoonSun;

impl AnalyticMoonSun {
    pub const COVERAGE: Coverage = Coverage { start_s: -36_525.0 * SECONDS_PER_DAY, end_s: 36_525.0 * SECONDS_PER_DAY };

    fn angle(deg0: f64, deg_per_century: f64, t: D1) -> D1 {
        (t * (deg_per_century * DEG)) + deg0 * DEG
    }

    /// Geocentric Moon, ICRF-aligned equatorial axes (km), with its time derivative.
    fn moon(t_s: f64) -> [D1; 3] {
        let t = D1::variable(t_s / SECONDS_PER_CENTURY, 0).scale(1.0);
        let l0 = Self::angle(218.316_17, 481_267.880_88 - 1.3972, t);
        let l = Self::angle(134.962_92, 477_198.867_53, t);
        let lp = Self::angle(357.525_43, 35_999.049_44, t);
        let f = Self::angle(93.272_83, 483_202.018_73, t);
        let d = Self::angle(297.850_27, 445_267.111_35, t);
        let s = |x: D1, arcsec: f64| x.sin() * (arcsec * ARCSEC);
        let c = |x: D1, km: f64| x.cos() * km;
        let two = |x: D1| x * D1::constant(2.0);
        let lon = l0
            + s(l, 22_640.0)
            + s(two(l), 769.0)
            + s(l - two(d), -4_586.0)
            + s(two(d), 2_370.0)
            + s(lp, -668.0)
            + s(two(f), -412.0)
            + s(two(l) - two(d), -212.0)
            + s(l + lp - two(d), -206.0)
            + s(l + two(d), 192.0)
            + s(lp - two(d), -165.0)
            + s(l - lp, 148.0)
            + s(d, -125.0)
            + s(l + lp, -110.0)
            + s(two(f) - two(d), -55.0);
        let lat = s(f + lon - l0 + s(two(f), 412.0) + s(lp, 541.0), 18_520.0)
            + s(f - two(d), -526.0)
            + s(l + f - two(d), 44.0)
            + s(-l + f - two(d), -31.0)
            + s(-two(l) + f, -25.0)
            + s(lp + f - two(d), -23.0)
            + s(-l + f, 21.0)
            + s(-lp + f - two(d), 11.0);
        let r = c(l, -20_905.0)
            + c(two(d) - l, -3_699.0)
            + c(two(d), -2_956.0)
            + c(two(l), -570.0)
            + c(two(l) - two(d), 246.0)
            + c(lp - two(d), -205.0)
            + c(l + two(d), -171.0)
            + c(l + lp - two(d), -152.0)
            + 385_000.0;
        // The time variable above is in centuries; rescale derivatives to per second.
        let per_s = |x: D1| D1 { value: x.value, partials: [x.partials[0] / SECONDS_PER_CENTURY] };
        ecliptic_to_equator(per_s(r), per_s(lon), per_s(lat))
    }

    /// Geocentric Sun, ICRF-aligned equatorial axes (km), with its time derivative.
    fn sun(t_s: f64) -> [D1; 3] {
        let t = D1::variable(t_s / SECONDS_PER_CENTURY, 0);
        let m = Self::angle(357.525_6, 35_999.049, t);
        let two_m = m * D1::constant(2.0);
        // Longitude of the Sun's perigee referred to the J2000 equinox, 282.94° + 0.3233° T.
        // Montenbruck & Gill hold it constant; over 2000–2050 that drifts 0.16° (measured
        // against DE421), so we keep the secular term (Simon et al. 1994: ϖ = 102.937° +
        // 0.3233° T heliocentric, J2000 frame).
        let perigee = Self::angle(282.94, 0.3233, t);
        let lon = m + perigee + m.sin() * (6_892.0 * ARCSEC) + two_m.sin() * (72.0 * ARCSEC);
        let r = (m.cos() * -2.499 + two_m.cos() * -0.021 + 149.619) * 1.0e6;
        let per_s = |x: D1| D1 { value: x.value, partials: [x.partials[0] / SECONDS_PER_CENTURY] };
        ecliptic_to_equator(per_s(r), per_s(lon), D1::constant(0.0))
    }

    fn check(&self, t: EpochTdb) -> Result<f64, EphemerisError> {
        let ts = t.tdb_seconds();
        if !ts.is_finite() {
            return Err(EphemerisError::NonFiniteEpoch);
        }
        if ts < Self::COVERAGE.start_s || ts > Self::COVERAGE.end_s {
            return Err(EphemerisError::OutOfCoverage {
                model: self.name().to_string(),
                body: "moon/sun".into(),
                tdb_s: ts,
                epoch: t.iso_tdb(),
                start_s: Self::COVERAGE.start_s,
                end_s: Self::COVERAGE.end_s,
            });
        }
        Ok(ts)
    }

    fn geocentric(&self, body: Body, ts: f64) -> Result<StateVector, EphemerisError> {
        let to_state = |x: [D1; 3]| {
            StateVector::new(
                Vector3::new(x[0].value, x[1].value, x[2].value),
                Vector3::new(x[0].partials[0], x[1].partials[0], x[2].partials[0]),
            )
        };
        match body {
            Body::Earth => Ok(StateVector::new(Vector3::zeros(), Vector3::zeros())),
            Body::Moon => Ok(to_state(Self::moon(ts))),
            Body::Sun => Ok(to_state(Self::sun(ts))),
            Body::EarthMoonBarycenter => {
                let m = to_state(Self::moon(ts));
                let k = GM_MOON_KM3_S2 / (GM_EARTH_KM3_S2 + GM_MOON_KM3_S2);
                Ok(StateVector::new(m.position_km * k, m.velocity_km_s * k))
            }
            Body::SolarSystemBarycenter => {
                Err(EphemerisError::BodyNotInModel { model: self.name().to_string(), body: body.to_string() })
            }
        }
    }
}

fn ecliptic_to_equator(r: D1, lon: D1, lat: D1) -> [D1; 3] {
    let x = r * lon.cos() * lat.cos();
    let y = r * lon.sin() * lat.cos();
    let z = r * lat.sin();
    let (se, ce) = OBLIQUITY_RAD.sin_cos();
    [x, y * ce - z * se, y * se + z * ce]
}

impl Ephemeris for AnalyticMoonSun {
    fn name(&self) -> &str {
        "analytic Moon/Sun (Montenbruck & Gill 3.3.2)"
    }

    fn coverage(&self) -> Coverage {
        Self::COVERAGE
    }

    fn state(&self, target: Body, center: Body, t: EpochTdb) -> Result<StateVector, EphemerisError> {
        let ts = self.check(t)?;
        Ok(self.geocentric(target, ts)? - self.geocentric(center, ts)?)
    }

    fn geocentric_moon_sun(&self, t: EpochTdb) -> Result<(Vector3<f64>, Vector3<f64>), EphemerisError> {
        let ts = self.check(t)?;
        let m = Self::moon(ts);
        let s = Self::sun(ts);
        Ok((Vector3::new(m[0].value, m[1].value, m[2].value), Vector3::new(s[0].value, s[1].value, s[2].value)))
    }
}

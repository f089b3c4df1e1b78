//! The circular Earth–Moon model of the CRTBP (seed-001 §2.1): the Moon moves on a circle of
//! radius r_EM about the Earth at the constant rate ω = √((μ_E+μ_M)/r_EM³) (Eq. 2.2), in the
//! ICRF x–y plane, with the Moon on +x at the model epoch. There is no Sun.

use super::{Coverage, Ephemeris, EphemerisError};
use crate::astro::constants::crtbp;
use crate::astro::{Body, EpochTdb, StateVector};
use nalgebra::Vector3;

#[derive(Clone, Debug)]
pub struct CircularEarthMoon {
    pub earth_moon_distance_km: f64,
    pub gm_earth_km3_s2: f64,
    pub gm_moon_km3_s2: f64,
    /// Epoch at which the Moon lies on +x.
    pub epoch: EpochTdb,
}

impl Default for CircularEarthMoon {
    fn default() -> Self {
        Self {
            earth_moon_distance_km: crtbp::EARTH_MOON_DISTANCE_KM,
            gm_earth_km3_s2: crtbp::GM_EARTH_KM3_S2,
            gm_moon_km3_s2: crtbp::GM_MOON_KM3_S2,
            epoch: EpochTdb::J2000,
        }
    }
}

impl CircularEarthMoon {
    /// Mean motion ω of Eq. (2.2), rad/s.
    pub fn mean_motion_rad_s(&self) -> f64 {
        ((self.gm_earth_km3_s2 + self.gm_moon_km3_s2) / self.earth_moon_distance_km.powi(3)).sqrt()
    }

    /// Mass ratio μ* = μ_M / (μ_E + μ_M).
    pub fn mass_ratio(&self) -> f64 {
        self.gm_moon_km3_s2 / (self.gm_earth_km3_s2 + self.gm_moon_km3_s2)
    }

    fn geocentric(&self, body: Body, t: EpochTdb) -> Result<StateVector, EphemerisError> {
        let w = self.mean_motion_rad_s();
        let th = w * (t.tdb_seconds() - self.epoch.tdb_seconds());
        let (s, c) = th.sin_cos();
        let r = self.earth_moon_distance_km;
        let moon = StateVector::new(Vector3::new(r * c, r * s, 0.0), Vector3::new(-r * w * s, r * w * c, 0.0));
        match body {
            Body::Earth => Ok(StateVector::new(Vector3::zeros(), Vector3::zeros())),
            Body::Moon => Ok(moon),
            Body::EarthMoonBarycenter => {
                let k = self.mass_ratio();
                Ok(StateVector::new(moon.position_km * k, moon.velocity_km_s * k))
            }
            Body::Sun | Body::SolarSystemBarycenter => {
                Err(EphemerisError::BodyNotInModel { model: self.name().to_string(), body: body.to_string() })
            }
        }
    }
}

impl Ephemeris for CircularEarthMoon {
    fn name(&self) -> &str {
        "circular Earth-Moon (CRTBP)"
    }

    fn coverage(&self) -> Coverage {
        Coverage { start_s: f64::MIN, end_s: f64::MAX }
    }

    fn state(&self, target: Body, center: Body, t: EpochTdb) -> Result<StateVector, EphemerisError> {
        if !t.tdb_seconds().is_finite() {
            return Err(EphemerisError::NonFiniteEpoch);
        }
        Ok(self.geocentric(target, t)? - self.geocentric(center, t)?)
    }
}

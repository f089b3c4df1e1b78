//! Stop conditions as event functions.

use super::integrator::{Crossing, EventFunction};
use crate::astro::EpochTdb;
use crate::astro::ephemeris::{Ephemeris, EphemerisError};
use crate::astro::forces::{Centre, DynamicsError};
use nalgebra::{SVector, Vector3};

/// Where the Moon is, seen from the integration centre.
pub enum MoonLocation<'a> {
    /// Moon-centred integration: the Moon is the origin.
    Origin,
    /// Earth-centred ICRF integration with an ephemeris for the Moon.
    Ephemeris(&'a dyn Ephemeris),
    /// A fixed point with zero velocity (the CRTBP rotating frame).
    Fixed(Vector3<f64>),
}

impl MoonLocation<'_> {
    pub fn for_centre(centre: Centre, ephemeris: &dyn Ephemeris) -> MoonLocation<'_> {
        match centre {
            Centre::Moon => MoonLocation::Origin,
            Centre::Earth => MoonLocation::Ephemeris(ephemeris),
        }
    }

    /// Spacecraft position and velocity relative to the Moon.
    pub fn relative(&self, t: f64, s: &SVector<f64, 6>) -> Result<(Vector3<f64>, Vector3<f64>), DynamicsError> {
        let r = Vector3::new(s[0], s[1], s[2]);
        let v = Vector3::new(s[3], s[4], s[5]);
        Ok(match self {
            MoonLocation::Origin => (r, v),
            MoonLocation::Fixed(p) => (r - p, v),
            MoonLocation::Ephemeris(e) => {
                let epoch = EpochTdb::from_tdb_seconds(t).map_err(|_| EphemerisError::NonFiniteEpoch)?;
                let m = e.geocentric_moon_state(epoch)?;
                (r - m.position_km, v - m.velocity_km_s)
            }
        })
    }
}

/// Perilune: d(|r − r_M|²)/dt = 2 (r − r_M)·(v − v_M) crossing from − to + (seed-000 Eqs. 40–41).
pub struct Perilune<'a> {
    pub moon: MoonLocation<'a>,
    pub terminal: bool,
}

/// A perilune that only counts when the spacecraft is farther than `min_origin_distance_km`
/// from the integration origin: near a departure orbit the Moon distance oscillates with the
/// orbit, and those minima are not lunar flybys.
pub struct GuardedPerilune<'a> {
    pub perilune: Perilune<'a>,
    pub min_origin_distance_km: f64,
}

impl EventFunction for GuardedPerilune<'_> {
    fn name(&self) -> &str {
        "perilune"
    }
    fn value(&mut self, t: f64, s: &SVector<f64, 6>) -> Result<f64, DynamicsError> {
        self.perilune.value(t, s)
    }
    fn direction(&self) -> Crossing {
        Crossing::Rising
    }
    fn terminal(&self) -> bool {
        self.perilune.terminal
    }
    fn accept(&mut self, _t: f64, s: &SVector<f64, 6>) -> Result<bool, DynamicsError> {
        Ok(Vector3::new(s[0], s[1], s[2]).norm() > self.min_origin_distance_km)
    }
}

impl EventFunction for Perilune<'_> {
    fn name(&self) -> &str {
        "perilune"
    }
    fn value(&mut self, t: f64, s: &SVector<f64, 6>) -> Result<f64, DynamicsError> {
        let (dr, dv) = self.moon.relative(t, s)?;
        Ok(2.0 * dr.dot(&dv))
    }
    fn direction(&self) -> Crossing {
        Crossing::Rising
    }
    fn terminal(&self) -> bool {
        self.terminal
    }
}

/// Distance from the Moon crossing a radius (altitude = radius − R_M; sphere of influence).
pub struct MoonDistance<'a> {
    pub moon: MoonLocation<'a>,
    pub radius_km: f64,
    pub direction: Crossing,
    pub terminal: bool,
    pub label: String,
}

impl EventFunction for MoonDistance<'_> {
    fn name(&self) -> &str {
        &self.label
    }
    fn value(&mut self, t: f64, s: &SVector<f64, 6>) -> Result<f64, DynamicsError> {
        let (dr, _) = self.moon.relative(t, s)?;
        Ok(dr.norm() - self.radius_km)
    }
    fn direction(&self) -> Crossing {
        self.direction
    }
    fn terminal(&self) -> bool {
        self.terminal
    }
}

/// Distance from the integration origin crossing a radius (e.g. Earth altitude when Earth-centred,
/// or the CRTBP Earth at `centre_km`).
pub struct OriginDistance {
    pub centre_km: Vector3<f64>,
    pub radius_km: f64,
    pub direction: Crossing,
    pub terminal: bool,
    pub label: String,
}

impl EventFunction for OriginDistance {
    fn name(&self) -> &str {
        &self.label
    }
    fn value(&mut self, _t: f64, s: &SVector<f64, 6>) -> Result<f64, DynamicsError> {
        Ok((Vector3::new(s[0], s[1], s[2]) - self.centre_km).norm() - self.radius_km)
    }
    fn direction(&self) -> Crossing {
        self.direction
    }
    fn terminal(&self) -> bool {
        self.terminal
    }
}

/// Crossing of the plane n·(r − p) = 0; with n = ŷ in the CRTBP rotating frame this is the
/// x-axis crossing of seed-001 §3.5.
pub struct PlaneCrossing {
    pub normal: Vector3<f64>,
    pub point_km: Vector3<f64>,
    pub direction: Crossing,
    pub terminal: bool,
    pub label: String,
}

impl EventFunction for PlaneCrossing {
    fn name(&self) -> &str {
        &self.label
    }
    fn value(&mut self, _t: f64, s: &SVector<f64, 6>) -> Result<f64, DynamicsError> {
        Ok(self.normal.dot(&(Vector3::new(s[0], s[1], s[2]) - self.point_km)))
    }
    fn direction(&self) -> Crossing {
        self.direction
    }
    fn terminal(&self) -> bool {
        self.terminal
    }
}

//! The target low lunar orbit: circular, of altitude h, oriented by (Ω, i) in the Earth–Moon
//! rotating frame (seed-001 Eqs. 5.38–5.41).

use super::LoiError;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The lowest LLO the seed allows (h_MIN of §5.1 and the perilune constraint of §5.2).
pub const MIN_LLO_ALTITUDE_KM: f64 = 100.0;

/// A circular LLO. Ω is the longitude of the ascending node in the Earth–Moon plane and i the
/// inclination to it (retrograde LLOs have i > 90°).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LunarOrbit {
    pub altitude_km: f64,
    pub node_longitude_deg: f64,
    pub inclination_deg: f64,
}

impl LunarOrbit {
    /// The seed's example orbit: 100 km, (Ω, i) = (225°, 120°).
    pub const SEED_EXAMPLE: LunarOrbit =
        LunarOrbit { altitude_km: MIN_LLO_ALTITUDE_KM, node_longitude_deg: 225.0, inclination_deg: 120.0 };

    pub fn validate(&self) -> Result<(), LoiError> {
        let bad = |field, reason: String| Err(LoiError::InvalidInput { field, reason });
        if !(self.altitude_km.is_finite() && self.altitude_km >= MIN_LLO_ALTITUDE_KM) {
            return bad(
                "llo.altitude_km",
                format!("{} km: the LLO must be at least {MIN_LLO_ALTITUDE_KM} km up", self.altitude_km),
            );
        }
        if !(self.node_longitude_deg.is_finite() && (0.0..360.0).contains(&self.node_longitude_deg)) {
            return bad("llo.node_longitude_deg", format!("{} is not in [0°, 360°)", self.node_longitude_deg));
        }
        if !(self.inclination_deg.is_finite() && (0.0..=180.0).contains(&self.inclination_deg)) {
            return bad("llo.inclination_deg", format!("{} is not in [0°, 180°]", self.inclination_deg));
        }
        Ok(())
    }

    pub fn radius_km(&self, moon_radius_km: f64) -> f64 {
        moon_radius_km + self.altitude_km
    }

    /// ĥ = ẑ'' = (−sin Ω sin i, cos Ω sin i, cos i), Eq. (5.41), read literally (reading A4).
    pub fn normal(&self) -> Vector3<f64> {
        let (o, i) = (self.node_longitude_deg.to_radians(), self.inclination_deg.to_radians());
        Vector3::new(-o.sin() * i.sin(), o.cos() * i.sin(), i.cos())
    }

    /// The ascending-node direction ẑ × ĥ / |ẑ × ĥ| = (−cos Ω, −sin Ω, 0): Ω is effectively
    /// measured from the Moon→Earth line (reading A4).
    pub fn ascending_node(&self) -> Vector3<f64> {
        let o = self.node_longitude_deg.to_radians();
        Vector3::new(-o.cos(), -o.sin(), 0.0)
    }

    /// Circular speed √(μ_M / r) and period 2π √(r³/μ_M) (oracle 10: 1.632771 km/s, 7072.94 s
    /// at 100 km with μ_M = 4900 km³/s² and R_M = 1738 km).
    pub fn circular_speed_km_s(&self, gm_moon_km3_s2: f64, moon_radius_km: f64) -> f64 {
        (gm_moon_km3_s2 / self.radius_km(moon_radius_km)).sqrt()
    }

    pub fn period_s(&self, gm_moon_km3_s2: f64, moon_radius_km: f64) -> f64 {
        2.0 * std::f64::consts::PI * (self.radius_km(moon_radius_km).powi(3) / gm_moon_km3_s2).sqrt()
    }
}

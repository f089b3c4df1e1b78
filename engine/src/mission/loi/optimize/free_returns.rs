//! The free returns an LOI can leave from, as the NLP sees them: the ranges of a general free
//! return (§5.4) and the symmetric types of §5.3 with their largest out-of-plane angle.

use super::problem::DAY_S;
use nalgebra::Vector3;

/// Altitude and flight-path-angle ranges at TLI and EEI (Eqs. 5.143–5.146, Apollo data), and
/// the round-trip limit T_MAX.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FreeReturnLimits {
    pub tli_altitude_km: (f64, f64),
    pub tli_flight_path_deg: (f64, f64),
    pub eei_altitude_km: (f64, f64),
    pub eei_flight_path_deg: (f64, f64),
    pub max_round_trip_s: f64,
    /// TLI to the LLO epoch, when limited (the seed sets none; see docs/loi.md on the
    /// no-free-return case).
    pub max_tli_to_llo_s: Option<f64>,
}

impl Default for FreeReturnLimits {
    fn default() -> Self {
        Self {
            tli_altitude_km: (300.0, 400.0),
            tli_flight_path_deg: (7.0, 9.0),
            eei_altitude_km: (120.0, 125.0),
            eei_flight_path_deg: (-7.0, -6.0),
            max_round_trip_s: 10.0 * DAY_S,
            max_tli_to_llo_s: None,
        }
    }
}

/// Which symmetric free return (§5.3): type 1 leaves the plane by the flyby azimuth, type 2 by
/// the flyby latitude.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum SymmetricType {
    /// Axis-rotation symmetry (image K₁); φ is the flyby azimuth, north from west.
    Type1,
    /// Vertical-plane symmetry (image K₂); φ is the flyby latitude.
    Type2,
}

impl SymmetricType {
    /// φ_MAX(h) of Eq. (5.108) in degrees and its derivative per km (Eq. 5.138).
    pub fn max_angle_deg(self, altitude_km: f64) -> (f64, f64) {
        let (a, b, c, d) = match self {
            SymmetricType::Type1 => (1.951, -2.13e-5, 188.553, -1.19e-7),
            SymmetricType::Type2 if altitude_km > 19_450.0 => return (90.0, 0.0),
            SymmetricType::Type2 => (193.3, 1.276e-5, 4.463e-5, 6.743e-4),
        };
        let (eb, ed) = ((b * altitude_km).exp(), (d * altitude_km).exp());
        ((a * eb + c * ed - 180.0).min(90.0), a * b * eb + c * d * ed)
    }

    pub(super) fn image(self) -> &'static [f64; 6] {
        match self {
            SymmetricType::Type1 => &crate::mission::free_return::image::K1,
            SymmetricType::Type2 => &crate::mission::free_return::image::K2,
        }
    }
}

/// The symmetric free return's targets and limit (Eqs. 5.106–5.107).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SymmetricLimits {
    pub kind: SymmetricType,
    /// h_T and γ_T at EEI: the seed prints 121 km and 0° (reading A2: Table 5.7's start
    /// reproduces only with γ = 0°).
    pub eei_altitude_km: f64,
    pub eei_flight_path_deg: f64,
    pub max_round_trip_s: f64,
}

impl SymmetricLimits {
    pub fn seed(kind: SymmetricType) -> Self {
        Self { kind, eei_altitude_km: 121.0, eei_flight_path_deg: 0.0, max_round_trip_s: 10.0 * DAY_S }
    }
}

/// The symmetric flyby velocity, perpendicular to the x̂ẑ plane's radius: type 1 (0, −v cos φ,
/// v sin φ) with φ the azimuth north of west; type 2 (0, −v, 0) (0Ai's flyby at φ = 0).
pub(super) fn symmetric_velocity(kind: SymmetricType, angle_rad: f64, speed_km_s: f64) -> Vector3<f64> {
    match kind {
        SymmetricType::Type1 => Vector3::new(0.0, -speed_km_s * angle_rad.cos(), speed_km_s * angle_rad.sin()),
        SymmetricType::Type2 => Vector3::new(0.0, -speed_km_s, 0.0),
    }
}

//! Earth–Moon–Earth free returns (seed-001 chapter 3; seed-001 chapter 3, and §6.1 for the ephemeris
//! model).
//!
//! - [`flyby`]: the lunar flyby parameterisation (h, φ, θ, γ), Eqs. (3.12)–(3.14), and the
//!   model-independent pieces: entry conditions, the segment shooter with its STM Jacobian.
//! - [`image`]: the theorem of image trajectories (Eq. 3.11) and its maps K₁, K₂.
//! - [`seed`]: the two-body initial estimate (Eqs. 3.15–3.17) and the base free return from
//!   an orthogonal crossing of the Earth–Moon line.
//! - [`symmetric`]: symmetric free returns in the CRTBP, Eqs. (3.18)–(3.20), continuation,
//!   families and the largest out-of-plane angle.
//! - [`general`]: asymmetric free returns, the 4 × 4 system of Eqs. (3.21)–(3.22), in the
//!   CRTBP or the ephemeris model.
//! - [`ephemeris`]: the DE421 Earth+Moon+Sun model with the flyby pinned at a free-return epoch
//!   (§6.1.2–6.1.3) and the dilated CRTBP initial estimate (§2.1.1).
//!
//! Conventions (docs/seed-notes.md lists the readings of the seed's ambiguities; each choice is stated where made):
//! EEI and TLI flight-path angles use the velocity of the integration frame (rotating in the
//! CRTBP, Earth-centred inertial in the ephemeris model; A3: ≈ 0.01°); the "TLI impulse from a
//! circular orbit at the same altitude" is the speed difference in that same frame (the reading
//! that reproduces chapter 3's trends, docs/seed-notes.md, pitfalls).

pub mod continuation;
pub mod ephemeris;
pub mod flyby;
pub mod general;
pub mod image;
pub(crate) mod residual;
pub mod scan;
pub mod seed;
pub mod symmetric;

use crate::astro::constants;
use crate::astro::ephemeris::EphemerisError;
use crate::astro::forces::{Crtbp, DynamicsError};
use crate::propagate::{IntegrationError, IntegratorOptions, Method};
use crate::solve::{EvaluationError, SolveError};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

pub use flyby::{EntryTarget, FlybyGeometry, FreeReturn};

/// Table 3.1, symmetry: 0 = in the Earth–Moon plane, 1 = symmetric under a 180° rotation about
/// the x̂ axis, 2 = symmetric under reflection across the x̂ẑ (vertical) plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Symmetry {
    Planar,
    AxisRotation,
    VerticalPlane,
}

/// Table 3.1, lunar passage: A = circumlunar (far side), B = cislunar (near side).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Passage {
    Circumlunar,
    Cislunar,
}

impl Passage {
    /// +1 on the far side of the Moon, −1 on the near side (along x̂).
    pub fn side(self) -> f64 {
        match self {
            Passage::Circumlunar => 1.0,
            Passage::Cislunar => -1.0,
        }
    }
}

/// Table 3.1, Earth departure: i = posigrade (h(t_TLI)·ẑ ≥ 0), ii = retrograde.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Departure {
    Posigrade,
    Retrograde,
}

impl Departure {
    pub fn of_angular_momentum_z(h_z: f64) -> Departure {
        if h_z >= 0.0 { Departure::Posigrade } else { Departure::Retrograde }
    }
}

/// A Table 3.1 label such as "0Ai" or "2Bii".
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct FreeReturnType {
    pub symmetry: Symmetry,
    pub passage: Passage,
    pub departure: Departure,
}

impl FreeReturnType {
    pub const fn new(symmetry: Symmetry, passage: Passage, departure: Departure) -> Self {
        Self { symmetry, passage, departure }
    }

    /// Every type of Table 3.1, in the table's order.
    pub fn all() -> Vec<FreeReturnType> {
        let mut v = Vec::new();
        for s in [Symmetry::Planar, Symmetry::AxisRotation, Symmetry::VerticalPlane] {
            for p in [Passage::Circumlunar, Passage::Cislunar] {
                for d in [Departure::Posigrade, Departure::Retrograde] {
                    v.push(FreeReturnType::new(s, p, d));
                }
            }
        }
        v
    }

    /// The planar (type 0) free return with the same passage and departure.
    pub fn planar(self) -> FreeReturnType {
        FreeReturnType { symmetry: Symmetry::Planar, ..self }
    }
}

impl fmt::Display for FreeReturnType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self.symmetry {
            Symmetry::Planar => '0',
            Symmetry::AxisRotation => '1',
            Symmetry::VerticalPlane => '2',
        };
        let p = match self.passage {
            Passage::Circumlunar => 'A',
            Passage::Cislunar => 'B',
        };
        let d = match self.departure {
            Departure::Posigrade => "i",
            Departure::Retrograde => "ii",
        };
        write!(f, "{s}{p}{d}")
    }
}

impl FromStr for FreeReturnType {
    type Err = FreeReturnError;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let bad = || FreeReturnError::InvalidInput {
            field: "type",
            reason: format!("{text:?} is not a Table 3.1 label (0Ai, 0Aii, 0Bi, 0Bii, 1Ai, …, 2Bii)"),
        };
        let mut chars = text.trim().chars();
        let symmetry = match chars.next() {
            Some('0') => Symmetry::Planar,
            Some('1') => Symmetry::AxisRotation,
            Some('2') => Symmetry::VerticalPlane,
            _ => return Err(bad()),
        };
        let passage = match chars.next().map(|c| c.to_ascii_uppercase()) {
            Some('A') => Passage::Circumlunar,
            Some('B') => Passage::Cislunar,
            _ => return Err(bad()),
        };
        let departure = match chars.as_str().to_ascii_lowercase().as_str() {
            "i" => Departure::Posigrade,
            "ii" => Departure::Retrograde,
            _ => return Err(bad()),
        };
        Ok(FreeReturnType { symmetry, passage, departure })
    }
}

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FreeReturnError {
    #[error("invalid input: {field}: {reason}")]
    InvalidInput { field: &'static str, reason: String },
    /// No free return of this kind exists at the flyby (or none was reachable by continuation).
    #[error(
        "infeasible at h = {altitude_km} km, φ = {latitude_deg}°, θ = {azimuth_deg}°: {reason} (last solved: h = {reached_altitude_km:.3} km, φ = {reached_latitude_deg:.4}°, θ = {reached_azimuth_deg:.4}°)"
    )]
    Infeasible {
        altitude_km: f64,
        latitude_deg: f64,
        azimuth_deg: f64,
        reached_altitude_km: f64,
        reached_latitude_deg: f64,
        reached_azimuth_deg: f64,
        reason: String,
    },
    #[error("the corrector did not converge: {0}")]
    NotConverged(String),
    #[error("no base free return from the two-body estimate: {0}")]
    NoBaseFreeReturn(String),
    #[error(transparent)]
    Integration(#[from] IntegrationError),
    #[error(transparent)]
    Ephemeris(#[from] EphemerisError),
    #[error(transparent)]
    Solve(#[from] SolveError),
}

impl FreeReturnError {
    /// No free return at `wanted`; `reached` is the last one a continuation solved.
    /// A corrector that stopped short of ‖c‖'s tolerance.
    pub fn not_converged(r: &crate::solve::CorrectorResult) -> Self {
        FreeReturnError::NotConverged(format!(
            "{:?} after {} iterations, ‖c‖ = {:.3e}",
            r.termination,
            r.iterations,
            r.residuals.norm()
        ))
    }

    pub fn infeasible(wanted: &FlybyGeometry, reached: &flyby::FreeReturn, reason: String) -> Self {
        FreeReturnError::Infeasible {
            altitude_km: wanted.altitude_km,
            latitude_deg: wanted.latitude_deg,
            azimuth_deg: wanted.azimuth_deg,
            reached_altitude_km: reached.geometry.altitude_km,
            reached_latitude_deg: reached.geometry.latitude_deg,
            reached_azimuth_deg: reached.geometry.azimuth_deg,
            reason,
        }
    }
}

impl From<DynamicsError> for FreeReturnError {
    fn from(e: DynamicsError) -> Self {
        FreeReturnError::Integration(IntegrationError::Dynamics(e))
    }
}

/// A failed propagation inside a residual is a property of that x (a corrector may step back),
/// unless the ephemeris ran out.
pub(crate) fn evaluation_error(e: IntegrationError) -> EvaluationError {
    match e {
        IntegrationError::Dynamics(DynamicsError::Ephemeris(inner)) => EvaluationError::Fatal(inner.to_string()),
        other => EvaluationError::Infeasible(other.to_string()),
    }
}

/// The CRTBP of seed-001 §2.1 with the radii that go with it, and how it is integrated.
#[derive(Clone, Debug, PartialEq)]
pub struct CrtbpModel {
    pub crtbp: Crtbp,
    /// R_E = 6378 km (§2.1; reading A11 in docs/seed-notes.md: the value that reproduces the tables).
    pub earth_radius_km: f64,
    /// R_M = 1738 km.
    pub moon_radius_km: f64,
    pub integrator: IntegratorOptions,
}

impl Default for CrtbpModel {
    fn default() -> Self {
        Self {
            crtbp: Crtbp::default(),
            earth_radius_km: constants::crtbp::EARTH_RADIUS_KM,
            moon_radius_km: constants::crtbp::MOON_RADIUS_KM,
            integrator: free_return_integrator(),
        }
    }
}

/// DOP853 at 1e-12 relative and 1e-12 absolute (km, km/s), error control on the state only (the
/// STM rides along): independent reproductions used DOP853 at 1e-11–1e-12. The absolute
/// tolerance was 1e-9: on velocities of about 1 km/s that let each step lose 1e-9 km/s, and over
/// the 27-day cislunar 0Bi the printed TLI state, flown forward, missed its own EEI by 4.26 km
/// (2Bii, 29.9 d: 15.5 km). At 1e-12: 0.018 km and 0.17 km (0Ai: 2e-4 km), for about 10–30 %
/// more steps.
pub(crate) fn free_return_integrator() -> IntegratorOptions {
    IntegratorOptions {
        method: Method::Dop853,
        relative_tolerance: 1e-12,
        absolute_tolerance: 1e-12,
        error_control_components: Some(6),
        ..IntegratorOptions::default()
    }
}

/// Seed-001 Eq. (3.20): converged when (Σ cᵢ²)^½ < 1e-8 in scaled units. Altitude residuals are
/// in units of [`ALTITUDE_SCALE_KM`] and angles in radians, so 1e-8 is 1 cm and 1e-8 rad.
pub const CONVERGENCE_NORM: f64 = 1e-8;

/// Altitude residuals are divided by this (km) so that they are of order one.
pub const ALTITUDE_SCALE_KM: f64 = 1000.0;

/// Times are solved for in days.
pub const DAY_S: f64 = 86_400.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_3_1_labels_round_trip() {
        let labels: Vec<String> = FreeReturnType::all().iter().map(|t| t.to_string()).collect();
        assert_eq!(labels, ["0Ai", "0Aii", "0Bi", "0Bii", "1Ai", "1Aii", "1Bi", "1Bii", "2Ai", "2Aii", "2Bi", "2Bii"]);
        for l in &labels {
            assert_eq!(&l.parse::<FreeReturnType>().unwrap().to_string(), l);
        }
        assert!(matches!("3Ai".parse::<FreeReturnType>(), Err(FreeReturnError::InvalidInput { field: "type", .. })));
        assert!("0Aiii".parse::<FreeReturnType>().is_err());
    }
}

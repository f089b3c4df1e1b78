//! Perilune targets, their scaling and tolerances (seed-000: r_p / R_M, angles in degrees;
//! 1 m and 0.001°).

use super::TliError;
use super::predictor::PerilunePrediction;
use crate::astro::constants::{SEED000_MOON_RADIUS_KM, de421};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Targets at perilune; any subset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriluneTargets {
    pub radius_km: Option<f64>,
    pub latitude_deg: Option<f64>,
    pub inclination_deg: Option<f64>,
}

/// Scales and tolerances: seed-000 divides r_p by the Moon's radius and latitude by 1°, and
/// stops at 1 m and 0.001°.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetScaling {
    pub moon_radius_km: f64,
    pub radius_tolerance_km: f64,
    pub angle_tolerance_deg: f64,
}

impl Default for TargetScaling {
    fn default() -> Self {
        Self { moon_radius_km: SEED000_MOON_RADIUS_KM, radius_tolerance_km: 1e-3, angle_tolerance_deg: 1e-3 }
    }
}

impl PeriluneTargets {
    pub fn validate(&self) -> Result<(), TliError> {
        if self.radius_km.is_none() && self.latitude_deg.is_none() && self.inclination_deg.is_none() {
            return Err(TliError::invalid("targets", "at least one of perilune radius, latitude, inclination"));
        }
        if let Some(r) = self.radius_km {
            if !r.is_finite() {
                return Err(TliError::invalid("perilune_radius_km", "not finite"));
            }
            if r <= de421::MOON_MEAN_RADIUS_KM {
                return Err(TliError::invalid(
                    "perilune_radius_km",
                    format!("{r} km is below the lunar surface ({} km)", de421::MOON_MEAN_RADIUS_KM),
                ));
            }
            if r > 66_000.0 {
                return Err(TliError::invalid(
                    "perilune_radius_km",
                    format!("{r} km is outside the lunar sphere of influence (66000 km)"),
                ));
            }
        }
        if let Some(l) = self.latitude_deg
            && !(l.is_finite() && l.abs() <= 90.0)
        {
            return Err(TliError::invalid("perilune_latitude_deg", format!("{l} is not a latitude in [-90, 90]")));
        }
        if let Some(i) = self.inclination_deg
            && !(i.is_finite() && (0.0..=180.0).contains(&i))
        {
            return Err(TliError::invalid(
                "perilune_inclination_deg",
                format!("{i} is not an inclination in [0, 180]"),
            ));
        }
        Ok(())
    }

    pub fn count(&self) -> usize {
        [self.radius_km.is_some(), self.latitude_deg.is_some(), self.inclination_deg.is_some()]
            .iter()
            .filter(|b| **b)
            .count()
    }

    /// Scaled residuals of a prediction.
    pub fn residuals(&self, p: &PerilunePrediction, s: &TargetScaling) -> DVector<f64> {
        let mut out = Vec::with_capacity(3);
        if let Some(r) = self.radius_km {
            out.push((p.radius_km - r) / s.moon_radius_km);
        }
        if let Some(l) = self.latitude_deg {
            out.push(p.latitude_deg - l);
        }
        if let Some(i) = self.inclination_deg {
            out.push(p.inclination_deg - i);
        }
        DVector::from_vec(out)
    }

    /// Scaled tolerances matching [`residuals`](Self::residuals).
    pub fn tolerances(&self, s: &TargetScaling) -> DVector<f64> {
        let mut out = Vec::with_capacity(3);
        if self.radius_km.is_some() {
            out.push(s.radius_tolerance_km / s.moon_radius_km);
        }
        if self.latitude_deg.is_some() {
            out.push(s.angle_tolerance_deg);
        }
        if self.inclination_deg.is_some() {
            out.push(s.angle_tolerance_deg);
        }
        DVector::from_vec(out)
    }

    /// Rows of a (r_p, latitude, inclination) Jacobian for the chosen targets, scaled like
    /// [`residuals`](Self::residuals).
    pub fn scaled_jacobian(&self, jac: &DMatrix<f64>, s: &TargetScaling) -> DMatrix<f64> {
        let mut rows = Vec::new();
        if self.radius_km.is_some() {
            rows.push(jac.row(0) / s.moon_radius_km);
        }
        if self.latitude_deg.is_some() {
            rows.push(jac.row(1).into_owned());
        }
        if self.inclination_deg.is_some() {
            rows.push(jac.row(2).into_owned());
        }
        DMatrix::from_rows(&rows)
    }
}

//! Translunar-injection targeting (seed-000).
//!
//! The predictor propagates a post-TLI state to the lunar perilune (Eqs. 40–41) and reports
//! the perilune radius, latitude and inclination in the Moon ME frame (Eqs. 45–46). Two problem
//! formulations feed the correctors of [`crate::solve`]:
//!
//! - [`SeedTliProblem`]: seed-000's "Initial Conditions" (Eqs. 17–26) — a circular parking orbit
//!   of altitude A coplanar with the Moon's orbit at a fixed epoch; variables ΔV, phase γ and
//!   optionally flight-path angle φ.
//! - [`OnboardTliProblem`]: from a live nav state (any parking orbit); variables ignition delay,
//!   ΔV magnitude, in-plane and out-of-plane angles; targets any subset of the three.

use crate::astro::constants::{EARTH_EQUATORIAL_RADIUS_KM, SEED000_MOON_RADIUS_KM, de421};
use crate::astro::ephemeris::text_kernel::frame_rotation;
use crate::astro::ephemeris::{Ephemeris, EphemerisError};
use crate::astro::forces::{DynamicsError, EphemerisGravity};
use crate::astro::frames::{self, LunarOrientationSource};
use crate::astro::{Body, EpochTdb, StateVector};
use crate::propagate::events::{GuardedPerilune, MoonDistance, MoonLocation, Perilune};
use crate::propagate::{
    Crossing, EventFunction, IntegrationError, IntegrationStats, IntegratorOptions, propagate_state,
};
use crate::solve::{EvaluationError, ResidualProblem};
use nalgebra::{DVector, Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::cell::Cell;

#[derive(Debug, thiserror::Error)]
pub enum TliError {
    #[error("no perilune within {max_days:.1} days of TLI (the trajectory does not reach the Moon)")]
    NoPerilune { max_days: f64 },
    #[error(transparent)]
    Ephemeris(#[from] EphemerisError),
    #[error(transparent)]
    Integration(#[from] IntegrationError),
    #[error("invalid input: {field}: {reason}")]
    InvalidInput { field: &'static str, reason: String },
    #[error("no trajectory reaches the targets: {0}")]
    Unreachable(String),
}

impl From<DynamicsError> for TliError {
    fn from(e: DynamicsError) -> Self {
        TliError::Integration(IntegrationError::Dynamics(e))
    }
}

impl TliError {
    /// How a corrector should treat a failed evaluation.
    pub fn as_evaluation_error(&self) -> EvaluationError {
        match self {
            TliError::NoPerilune { .. } => EvaluationError::Infeasible(self.to_string()),
            TliError::Integration(IntegrationError::StepSizeUnderflow { .. }) => {
                EvaluationError::Infeasible(self.to_string())
            }
            // Hitting the Earth's centre or a singular point is a property of this x, not fatal.
            TliError::Integration(IntegrationError::Dynamics(DynamicsError::Singular { .. })) => {
                EvaluationError::Infeasible(self.to_string())
            }
            _ => EvaluationError::Fatal(self.to_string()),
        }
    }
}

/// Perilune conditions of a predicted trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PerilunePrediction {
    pub epoch: EpochTdb,
    pub time_of_flight_s: f64,
    pub radius_km: f64,
    /// Eq. (45), Moon ME frame.
    pub latitude_deg: f64,
    /// Eq. (46), Moon ME frame.
    pub inclination_deg: f64,
    /// Moon-relative position and velocity, ME axes (velocity rotated, not transported: the
    /// seed's "non-rotating ME frame").
    pub position_me_km: Vector3<f64>,
    pub velocity_me_km_s: Vector3<f64>,
    pub lunar_orientation: LunarOrientationSource,
    pub integration: IntegrationStats,
}

impl PerilunePrediction {
    /// Front-side flybys pass the Moon's near side retrograde (inclination ≈ 173° in seed-000
    /// Fig. 12), back-side flybys prograde (≈ 7°).
    pub fn branch(&self) -> FlybyBranch {
        if self.inclination_deg > 90.0 { FlybyBranch::FrontSide } else { FlybyBranch::BackSide }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlybyBranch {
    FrontSide,
    BackSide,
}

/// How perilune is found.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PeriluneMethod {
    /// Integrate to the perilune event (Eqs. 40–41).
    Integrate,
    /// Integrate to a sphere of this radius about the Moon, then take the osculating conic's
    /// periapsis (Eqs. 42–44).
    SphereOfInfluence { radius_km: f64 },
}

/// Seed-000's predictor.
#[derive(Clone)]
pub struct Predictor {
    pub dynamics: EphemerisGravity,
    pub integrator: IntegratorOptions,
    pub max_time_of_flight_s: f64,
    /// Perilunes closer than this to the Earth are oscillations of a departure orbit, not flybys.
    pub min_earth_distance_km: f64,
    pub method: PeriluneMethod,
}

impl Predictor {
    pub fn new(dynamics: EphemerisGravity) -> Self {
        Self {
            dynamics,
            integrator: IntegratorOptions::default(),
            max_time_of_flight_s: 10.0 * 86_400.0,
            min_earth_distance_km: 100_000.0,
            method: PeriluneMethod::Integrate,
        }
    }

    pub fn ephemeris(&self) -> &dyn Ephemeris {
        self.dynamics.ephemeris.as_ref()
    }

    /// Propagates an Earth-centred ICRF state from `t0` to perilune.
    pub fn predict(&self, t0: EpochTdb, state: &StateVector) -> Result<PerilunePrediction, TliError> {
        let y0 = state.to_vector6();
        let tf = t0.tdb_seconds() + self.max_time_of_flight_s;
        let eph = self.ephemeris();
        let (t_p, rho, vel, stats) = match self.method {
            PeriluneMethod::Integrate => {
                let mut peri = GuardedPerilune {
                    perilune: Perilune { moon: MoonLocation::Ephemeris(eph), terminal: true },
                    min_origin_distance_km: self.min_earth_distance_km,
                };
                let mut evs: [&mut dyn EventFunction; 1] = [&mut peri];
                let sol = propagate_state(&self.dynamics, t0.tdb_seconds(), &y0, tf, &self.integrator, &mut evs)?;
                if sol.stopped_by_event.is_none() {
                    return Err(TliError::NoPerilune { max_days: self.max_time_of_flight_s / 86_400.0 });
                }
                let (rho, vel) = MoonLocation::Ephemeris(eph).relative(sol.t_s, &sol.y)?;
                (sol.t_s, rho, vel, sol.stats)
            }
            PeriluneMethod::SphereOfInfluence { radius_km } => {
                let mut soi = MoonDistance {
                    moon: MoonLocation::Ephemeris(eph),
                    radius_km,
                    direction: Crossing::Falling,
                    terminal: true,
                    label: "sphere of influence".into(),
                };
                let mut evs: [&mut dyn EventFunction; 1] = [&mut soi];
                let sol = propagate_state(&self.dynamics, t0.tdb_seconds(), &y0, tf, &self.integrator, &mut evs)?;
                if sol.stopped_by_event.is_none() {
                    return Err(TliError::NoPerilune { max_days: self.max_time_of_flight_s / 86_400.0 });
                }
                let (r, v) = MoonLocation::Ephemeris(eph).relative(sol.t_s, &sol.y)?;
                let conic = KeplerPeriapsis::from_state(self.dynamics.gm_moon_km3_s2, &r, &v);
                (sol.t_s + conic.time_to_periapsis_s, conic.position_km, conic.velocity_km_s, sol.stats)
            }
        };
        let t_p_epoch = EpochTdb::from_tdb_seconds(t_p).map_err(|_| EphemerisError::NonFiniteEpoch)?;
        let (to_me, source) = frames::icrf_to_moon_me_or_iau(t_p_epoch, eph)?;
        let r_me = to_me * rho;
        let v_me = to_me * vel;
        let h_me = r_me.cross(&v_me);
        Ok(PerilunePrediction {
            epoch: t_p_epoch,
            time_of_flight_s: t_p - t0.tdb_seconds(),
            radius_km: r_me.norm(),
            latitude_deg: (r_me.z / r_me.norm()).asin().to_degrees(),
            inclination_deg: (h_me.z / h_me.norm()).clamp(-1.0, 1.0).acos().to_degrees(),
            position_me_km: r_me,
            velocity_me_km_s: v_me,
            lunar_orientation: source,
            integration: stats,
        })
    }
}

impl Predictor {
    /// As [`predict`](Self::predict), with the derivatives of (r_p km, latitude deg,
    /// inclination deg) with respect to variables x, given dy0/dx (6 × n) of the initial state.
    ///
    /// From the state-transition matrix: δy_p = Φ(t_p, t0) δy0, plus the shift of the perilune
    /// time, δt_p = −(∂g/∂y · δy_p)/ġ with g = ρ·ρ̇ (ρ the Moon-relative position), ġ = |ρ̇|² +
    /// ρ·(a − a_M); the ME rotation's rate enters through δt_p. (The integrated perilune only;
    /// the SOI shortcut has no sensitivity here.)
    pub fn predict_with_sensitivity(
        &self,
        t0: EpochTdb,
        state: &StateVector,
        dy0_dx: &nalgebra::DMatrix<f64>,
    ) -> Result<(PerilunePrediction, nalgebra::DMatrix<f64>), TliError> {
        use crate::propagate::propagate_with_stm;
        let eph = self.ephemeris();
        let mut peri = GuardedPerilune {
            perilune: Perilune { moon: MoonLocation::Ephemeris(eph), terminal: true },
            min_origin_distance_km: self.min_earth_distance_km,
        };
        let mut evs: [&mut dyn EventFunction; 1] = [&mut peri];
        let tf = t0.tdb_seconds() + self.max_time_of_flight_s;
        // Step control on the state alone: the STM rides along at the state's accuracy (checked
        // against differences in the tests) with fewer steps.
        let stm_options = IntegratorOptions { error_control_components: Some(6), ..self.integrator };
        let (sol, y_p, phi) =
            propagate_with_stm(&self.dynamics, t0.tdb_seconds(), &state.to_vector6(), tf, &stm_options, &mut evs)?;
        if sol.stopped_by_event.is_none() {
            return Err(TliError::NoPerilune { max_days: self.max_time_of_flight_s / 86_400.0 });
        }
        let t_p = sol.t_s;
        let epoch_p = EpochTdb::from_tdb_seconds(t_p).map_err(|_| EphemerisError::NonFiniteEpoch)?;
        let (rho, rho_dot) = MoonLocation::Ephemeris(eph).relative(t_p, &y_p)?;
        let r = Vector3::new(y_p[0], y_p[1], y_p[2]);
        let v = Vector3::new(y_p[3], y_p[4], y_p[5]);
        let a_sc = crate::astro::forces::Dynamics::acceleration(&self.dynamics, t_p, &r, &v)?;
        // The Moon's geocentric acceleration by central differences of its ephemeris velocity.
        let h = 30.0;
        let vm = |dt: f64| -> Result<Vector3<f64>, TliError> {
            Ok(eph.geocentric_moon_state(epoch_p.plus_seconds(dt))?.velocity_km_s)
        };
        let a_moon = (vm(h)? - vm(-h)?) / (2.0 * h);
        let a_rel = a_sc - a_moon;
        let g_dot = rho_dot.norm_squared() + rho.dot(&a_rel);
        let s = phi * dy0_dx; // 6 × n, at fixed time
        let n = dy0_dx.ncols();
        let (to_me, source) = frames::icrf_to_moon_me_or_iau(epoch_p, eph)?;
        let rot = |dt: f64| -> Result<Matrix3<f64>, TliError> {
            Ok(frames::icrf_to_moon_me_or_iau(epoch_p.plus_seconds(dt), eph)?.0)
        };
        let hr = 10.0;
        let to_me_dot = (rot(hr)? - rot(-hr)?) / (2.0 * hr);
        let rm = to_me * rho;
        let vme = to_me * rho_dot;
        let hm = rm.cross(&vme);
        let (rn, hn) = (rm.norm(), hm.norm());
        let lat = (rm.z / rn).asin();
        let inc = (hm.z / hn).clamp(-1.0, 1.0).acos();
        let mut jac = nalgebra::DMatrix::zeros(3, n);
        for k in 0..n {
            let dr = Vector3::new(s[(0, k)], s[(1, k)], s[(2, k)]);
            let dv = Vector3::new(s[(3, k)], s[(4, k)], s[(5, k)]);
            let dt = -(rho_dot.dot(&dr) + rho.dot(&dv)) / g_dot;
            let d_rho = dr + rho_dot * dt;
            let d_rho_dot = dv + a_rel * dt;
            let d_rm = to_me * d_rho + to_me_dot * rho * dt;
            let d_vme = to_me * d_rho_dot + to_me_dot * rho_dot * dt;
            let d_rn = rm.dot(&d_rm) / rn;
            let d_lat = (d_rm.z / rn - rm.z * d_rn / (rn * rn)) / lat.cos();
            let d_h = d_rm.cross(&vme) + rm.cross(&d_vme);
            let d_cos_i = d_h.z / hn - hm.z * hm.dot(&d_h) / (hn * hn * hn);
            let d_inc = -d_cos_i / inc.sin().max(1e-12);
            jac[(0, k)] = d_rn;
            jac[(1, k)] = d_lat.to_degrees();
            jac[(2, k)] = d_inc.to_degrees();
        }
        let prediction = PerilunePrediction {
            epoch: epoch_p,
            time_of_flight_s: t_p - t0.tdb_seconds(),
            radius_km: rn,
            latitude_deg: lat.to_degrees(),
            inclination_deg: inc.to_degrees(),
            position_me_km: rm,
            velocity_me_km_s: vme,
            lunar_orientation: source,
            integration: sol.stats,
        };
        Ok((prediction, jac))
    }
}

impl PeriluneTargets {
    /// Rows of a (r_p, latitude, inclination) Jacobian for the chosen targets, scaled like
    /// [`residuals`](Self::residuals).
    pub fn scaled_jacobian(&self, jac: &nalgebra::DMatrix<f64>, s: &TargetScaling) -> nalgebra::DMatrix<f64> {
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
        nalgebra::DMatrix::from_rows(&rows)
    }
}

/// Periapsis of the osculating two-body conic, seed-000 Eqs. (42)–(44), with the time to reach
/// it (hyperbolic or elliptic Kepler equation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeplerPeriapsis {
    pub radius_km: f64,
    pub eccentricity: f64,
    pub time_to_periapsis_s: f64,
    pub position_km: Vector3<f64>,
    pub velocity_km_s: Vector3<f64>,
}

impl KeplerPeriapsis {
    pub fn from_state(mu: f64, r: &Vector3<f64>, v: &Vector3<f64>) -> Self {
        let h_vec = r.cross(v);
        let h = h_vec.norm(); // Eq. (43)
        let e_vec = v.cross(&h_vec) / mu - r / r.norm(); // Eq. (44)
        let e = e_vec.norm();
        let rp = h * h / (mu * (1.0 + e)); // Eq. (42)
        let energy = 0.5 * v.norm_squared() - mu / r.norm();
        let a = -mu / (2.0 * energy);
        let rn = r.norm();
        let cos_nu = (e_vec.dot(r) / (e * rn)).clamp(-1.0, 1.0);
        let mut nu = cos_nu.acos();
        if r.dot(v) < 0.0 {
            nu = -nu;
        }
        // Time from the current true anomaly to periapsis (ν = 0).
        let time_to_periapsis_s = if e > 1.0 {
            let f = 2.0 * (((e - 1.0) / (e + 1.0)).sqrt() * (nu / 2.0).tan()).atanh();
            let n = (mu / (-a).powi(3)).sqrt();
            -(e * f.sinh() - f) / n
        } else {
            let ecc_anomaly = 2.0 * (((1.0 - e) / (1.0 + e)).sqrt() * (nu / 2.0).tan()).atan();
            let n = (mu / a.powi(3)).sqrt();
            -(ecc_anomaly - e * ecc_anomaly.sin()) / n
        };
        let p_hat = e_vec / e;
        let q_hat = h_vec.cross(&p_hat) / h;
        let vp = h / rp;
        Self { radius_km: rp, eccentricity: e, time_to_periapsis_s, position_km: p_hat * rp, velocity_km_s: q_hat * vp }
    }
}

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
        let invalid = |field, reason: String| Err(TliError::InvalidInput { field, reason });
        if self.radius_km.is_none() && self.latitude_deg.is_none() && self.inclination_deg.is_none() {
            return invalid("targets", "at least one of perilune radius, latitude, inclination".into());
        }
        if let Some(r) = self.radius_km {
            if !r.is_finite() {
                return invalid("perilune_radius_km", "not finite".into());
            }
            if r <= de421::MOON_MEAN_RADIUS_KM {
                return invalid(
                    "perilune_radius_km",
                    format!("{r} km is below the lunar surface ({} km)", de421::MOON_MEAN_RADIUS_KM),
                );
            }
            if r > 66_000.0 {
                return invalid(
                    "perilune_radius_km",
                    format!("{r} km is outside the lunar sphere of influence (66000 km)"),
                );
            }
        }
        if let Some(l) = self.latitude_deg {
            if !(l.is_finite() && l.abs() <= 90.0) {
                return invalid("perilune_latitude_deg", format!("{l} is not a latitude in [-90, 90]"));
            }
        }
        if let Some(i) = self.inclination_deg {
            if !(i.is_finite() && (0.0..=180.0).contains(&i)) {
                return invalid("perilune_inclination_deg", format!("{i} is not an inclination in [0, 180]"));
            }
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
}

/// Seed-000's circular coplanar parking orbit at a fixed epoch (Eqs. 17–19).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoplanarParkingOrbit {
    pub epoch: EpochTdb,
    pub altitude_km: f64,
    pub earth_radius_km: f64,
    pub gm_earth_km3_s2: f64,
    /// The Moon's geocentric state at the epoch, ICRF.
    pub moon: StateVector,
}

impl CoplanarParkingOrbit {
    pub fn new(epoch: EpochTdb, altitude_km: f64, ephemeris: &dyn Ephemeris) -> Result<Self, TliError> {
        if !(altitude_km.is_finite() && altitude_km > 0.0) {
            return Err(TliError::InvalidInput {
                field: "parking_altitude_km",
                reason: format!("{altitude_km} km: must be positive"),
            });
        }
        if altitude_km > 50_000.0 {
            return Err(TliError::InvalidInput {
                field: "parking_altitude_km",
                reason: format!("{altitude_km} km is not a parking orbit"),
            });
        }
        let moon = ephemeris.state(Body::Moon, Body::Earth, epoch)?;
        Ok(Self {
            epoch,
            altitude_km,
            earth_radius_km: EARTH_EQUATORIAL_RADIUS_KM,
            gm_earth_km3_s2: de421::GM_EARTH_KM3_S2,
            moon,
        })
    }

    pub fn radius_km(&self) -> f64 {
        self.earth_radius_km + self.altitude_km
    }

    /// Eq. (18).
    pub fn circular_speed_km_s(&self) -> f64 {
        (self.gm_earth_km3_s2 / self.radius_km()).sqrt()
    }

    /// Eqs. (17) and (19): the craft on the Earth–Moon line, circular, prograde in the Moon's plane.
    pub fn reference_state(&self) -> (Vector3<f64>, Vector3<f64>) {
        let rm = self.moon.position_km;
        let hm = rm.cross(&self.moon.velocity_km_s);
        let rc = rm / rm.norm() * self.radius_km();
        let vc = -(rc.cross(&hm)) / (rc.norm() * hm.norm()) * self.circular_speed_km_s();
        (rc, vc)
    }

    /// Eq. (23): R = (R₂R₁)ᵀ R₃ᵀ R₂R₁, with R₁ = [Ω]₃ (Eq. 20), R₂ = [i]₁ (Eq. 21) for the Moon's
    /// orbit plane and R₃ = [−angle]₃ (Eq. 22). It turns a vector by −angle about the orbit normal.
    pub fn phase_rotation(&self, angle_rad: f64) -> Matrix3<f64> {
        let h = self.moon.position_km.cross(&self.moon.velocity_km_s);
        let node = h.z / h.norm();
        let inclination = node.clamp(-1.0, 1.0).acos();
        let raan = h.x.atan2(-h.y);
        let r21 = frame_rotation(1, inclination) * frame_rotation(3, raan);
        r21.transpose() * frame_rotation(3, -angle_rad).transpose() * r21
    }

    /// Post-TLI state for phase γ, flight-path angle φ and ΔV (Eqs. 24–26).
    pub fn departure_state(&self, dv_km_s: f64, gamma_rad: f64, phi_rad: f64) -> Result<StateVector, TliError> {
        let (rc, vc) = self.reference_state();
        let vcn = self.circular_speed_km_s();
        let r_ic = self.phase_rotation(gamma_rad) * rc; // Eq. (24)
        let v_ic = if phi_rad == 0.0 {
            let rv = self.phase_rotation(gamma_rad) * vc;
            rv + rv / vcn * dv_km_s // Eq. (25)
        } else {
            let disc = dv_km_s * dv_km_s - vcn * vcn * phi_rad.sin().powi(2);
            if disc < 0.0 {
                return Err(TliError::InvalidInput {
                    field: "flight_path_angle_deg",
                    reason: format!("ΔV = {dv_km_s} km/s cannot reach flight-path angle {:.3}°", phi_rad.to_degrees()),
                });
            }
            self.phase_rotation(gamma_rad + phi_rad) * vc * (phi_rad.cos() + disc.sqrt() / vcn) // Eq. (26)
        };
        Ok(StateVector::new(r_ic, v_ic))
    }

    /// The pre-burn (circular) state at phase γ.
    pub fn parking_state(&self, gamma_rad: f64) -> StateVector {
        let (rc, vc) = self.reference_state();
        let r = self.phase_rotation(gamma_rad);
        StateVector::new(r * rc, r * vc)
    }

    /// Eq. (47), the Hohmann estimate of ΔV to the Moon's distance. Seed-000 prints its first
    /// term as −Gm_E/(R_E + A); dimensionally it is the circular speed −√(Gm_E/(R_E + A)).
    pub fn hohmann_dv_km_s(&self) -> f64 {
        let r0 = self.radius_km();
        let rem = self.moon.position_km.norm();
        -self.circular_speed_km_s() + (2.0 * self.gm_earth_km3_s2 * (1.0 / r0 - 1.0 / (r0 + rem))).sqrt()
    }
}

/// Which of seed-000's state variables are free.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SeedVariables {
    /// x = [ΔV (km/s), γ (rad)], φ = 0.
    DvGamma,
    /// x = [ΔV (km/s), γ (rad), φ (rad)].
    DvGammaPhi,
}

/// Seed-000's TLI problem as a residual function of the scaled variables.
pub struct SeedTliProblem<'a> {
    pub predictor: &'a Predictor,
    pub orbit: CoplanarParkingOrbit,
    pub targets: PeriluneTargets,
    pub scaling: TargetScaling,
    pub variables: SeedVariables,
    pub propagations: Cell<usize>,
}

impl<'a> SeedTliProblem<'a> {
    pub fn new(
        predictor: &'a Predictor,
        orbit: CoplanarParkingOrbit,
        targets: PeriluneTargets,
        variables: SeedVariables,
    ) -> Result<Self, TliError> {
        targets.validate()?;
        Ok(Self { predictor, orbit, targets, scaling: TargetScaling::default(), variables, propagations: Cell::new(0) })
    }

    fn unpack(&self, x: &DVector<f64>) -> (f64, f64, f64) {
        match self.variables {
            SeedVariables::DvGamma => (x[0], x[1], 0.0),
            SeedVariables::DvGammaPhi => (x[0], x[1], x[2]),
        }
    }

    /// Prediction for the scaled variables.
    pub fn predict(&self, x: &DVector<f64>) -> Result<PerilunePrediction, TliError> {
        let (dv, gamma, phi) = self.unpack(x);
        if !(dv.is_finite() && gamma.is_finite() && phi.is_finite()) {
            return Err(TliError::InvalidInput { field: "variables", reason: "not finite".into() });
        }
        let s = self.orbit.departure_state(dv, gamma, phi)?;
        self.propagations.set(self.propagations.get() + 1);
        self.predictor.predict(self.orbit.epoch, &s)
    }
}

impl ResidualProblem for SeedTliProblem<'_> {
    fn n_variables(&self) -> usize {
        match self.variables {
            SeedVariables::DvGamma => 2,
            SeedVariables::DvGammaPhi => 3,
        }
    }
    fn n_residuals(&self) -> usize {
        self.targets.count()
    }
    fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, EvaluationError> {
        match self.predict(x) {
            Ok(p) => Ok(self.targets.residuals(&p, &self.scaling)),
            Err(e) => Err(e.as_evaluation_error()),
        }
    }

    /// Residuals and the STM Jacobian. dy0/dx of the closed-form departure state (Eqs. 24–26)
    /// by central differences (no propagation involved).
    fn residuals_and_jacobian(
        &mut self,
        x: &DVector<f64>,
    ) -> Option<Result<(DVector<f64>, nalgebra::DMatrix<f64>), EvaluationError>> {
        let run = || -> Result<(DVector<f64>, nalgebra::DMatrix<f64>), TliError> {
            let (dv, gamma, phi) = self.unpack(x);
            let y0 = self.orbit.departure_state(dv, gamma, phi)?;
            let n = self.n_variables();
            let mut dy0 = nalgebra::DMatrix::zeros(6, n);
            for k in 0..n {
                let h = 1e-6;
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[k] += h;
                xm[k] -= h;
                let (a, b, c) = self.unpack(&xp);
                let (d, e, f) = self.unpack(&xm);
                let col = (self.orbit.departure_state(a, b, c)?.to_vector6()
                    - self.orbit.departure_state(d, e, f)?.to_vector6())
                    / (2.0 * h);
                dy0.set_column(k, &col);
            }
            scaled_sensitivity(
                self.predictor,
                &self.targets,
                &self.scaling,
                &self.propagations,
                self.orbit.epoch,
                &y0,
                &dy0,
            )
        };
        Some(run().map_err(|e| e.as_evaluation_error()))
    }
}

/// Scaled residuals and Jacobian of the targets from one STM propagation (counted).
fn scaled_sensitivity(
    predictor: &Predictor,
    targets: &PeriluneTargets,
    scaling: &TargetScaling,
    propagations: &Cell<usize>,
    t0: EpochTdb,
    y0: &StateVector,
    dy0_dx: &nalgebra::DMatrix<f64>,
) -> Result<(DVector<f64>, nalgebra::DMatrix<f64>), TliError> {
    propagations.set(propagations.get() + 1);
    let (p, jac) = predictor.predict_with_sensitivity(t0, y0, dy0_dx)?;
    Ok((targets.residuals(&p, scaling), targets.scaled_jacobian(&jac, scaling)))
}

/// Velocity / normal / co-normal axes of a state (V̂ along v, N̂ along r×v, Ĉ = V̂×N̂), as the
/// rows of the ICRF → VNC rotation.
pub fn icrf_to_vnc(state: &StateVector) -> Matrix3<f64> {
    let v = state.velocity_km_s.normalize();
    let n = state.position_km.cross(&state.velocity_km_s).normalize();
    let c = v.cross(&n);
    Matrix3::from_rows(&[v.transpose(), n.transpose(), c.transpose()])
}

/// The onboard formulation: the parking orbit is a live nav state (any orbit); the burn is
/// `ignition_delay_s` later, of magnitude ΔV, turned by `pitch` toward −Ĉ (radially outward for a
/// circular orbit) in the orbit plane and by `yaw` toward N̂ out of it.
pub struct OnboardTliProblem<'a> {
    pub predictor: &'a Predictor,
    pub nav_epoch: EpochTdb,
    pub nav_state: StateVector,
    pub targets: PeriluneTargets,
    pub scaling: TargetScaling,
    /// Ignition delay scale: x[0] · this = seconds after the nav epoch.
    pub delay_scale_s: f64,
    pub propagations: Cell<usize>,
}

/// A burn: ignition epoch and the impulsive ΔV.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImpulsiveBurn {
    pub ignition_epoch: EpochTdb,
    pub pre_burn_state: StateVector,
    pub dv_icrf_km_s: Vector3<f64>,
    /// [V, N, C] components.
    pub dv_vnc_km_s: Vector3<f64>,
}

impl ImpulsiveBurn {
    pub fn post_burn_state(&self) -> StateVector {
        StateVector::new(self.pre_burn_state.position_km, self.pre_burn_state.velocity_km_s + self.dv_icrf_km_s)
    }
    pub fn from_icrf(ignition_epoch: EpochTdb, pre_burn_state: StateVector, dv_icrf_km_s: Vector3<f64>) -> Self {
        let dv_vnc_km_s = icrf_to_vnc(&pre_burn_state) * dv_icrf_km_s;
        Self { ignition_epoch, pre_burn_state, dv_icrf_km_s, dv_vnc_km_s }
    }
}

impl<'a> OnboardTliProblem<'a> {
    pub fn new(
        predictor: &'a Predictor,
        nav_epoch: EpochTdb,
        nav_state: StateVector,
        targets: PeriluneTargets,
    ) -> Result<Self, TliError> {
        validate_nav_state(&nav_state, predictor.dynamics.gm_earth_km3_s2, true)?;
        targets.validate()?;
        predictor.ephemeris().state(Body::Moon, Body::Earth, nav_epoch)?;
        Ok(Self {
            predictor,
            nav_epoch,
            nav_state,
            targets,
            scaling: TargetScaling::default(),
            delay_scale_s: 1000.0,
            propagations: Cell::new(0),
        })
    }

    /// x = [ignition delay / delay_scale, ΔV km/s, pitch rad, yaw rad] → the burn.
    pub fn burn(&self, x: &DVector<f64>) -> Result<ImpulsiveBurn, TliError> {
        if x.iter().any(|v| !v.is_finite()) {
            return Err(TliError::InvalidInput { field: "variables", reason: "not finite".into() });
        }
        let delay = x[0] * self.delay_scale_s;
        let pre = if delay == 0.0 {
            self.nav_state
        } else {
            let sol = propagate_state(
                &self.predictor.dynamics,
                self.nav_epoch.tdb_seconds(),
                &self.nav_state.to_vector6(),
                self.nav_epoch.tdb_seconds() + delay,
                &self.predictor.integrator,
                &mut [],
            )?;
            StateVector::from_slice(sol.y.as_slice())
        };
        let (dv, pitch, yaw) = (x[1], x[2], x[3]);
        let dir_vnc = Vector3::new(yaw.cos() * pitch.cos(), yaw.sin(), -yaw.cos() * pitch.sin());
        let dv_icrf = icrf_to_vnc(&pre).transpose() * dir_vnc * dv;
        Ok(ImpulsiveBurn::from_icrf(self.nav_epoch.plus_seconds(delay), pre, dv_icrf))
    }

    pub fn predict(&self, x: &DVector<f64>) -> Result<(ImpulsiveBurn, PerilunePrediction), TliError> {
        let burn = self.burn(x)?;
        self.propagations.set(self.propagations.get() + 1);
        let p = self.predictor.predict(burn.ignition_epoch, &burn.post_burn_state())?;
        Ok((burn, p))
    }
}

impl ResidualProblem for OnboardTliProblem<'_> {
    fn n_variables(&self) -> usize {
        4
    }
    fn n_residuals(&self) -> usize {
        self.targets.count()
    }
    fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, EvaluationError> {
        match self.predict(x) {
            Ok((_, p)) => Ok(self.targets.residuals(&p, &self.scaling)),
            Err(e) => Err(e.as_evaluation_error()),
        }
    }
}

/// Mid-course correction: the ΔV vector at a coast state that restores the perilune targets.
/// x = ΔV in ICRF, m/s (scaled so a step of 1 is 1 m/s). With fewer targets than three the
/// least-squares correctors take the minimum-norm step, i.e. the smallest correction.
pub struct MidcourseProblem<'a> {
    pub predictor: &'a Predictor,
    pub epoch: EpochTdb,
    pub state: StateVector,
    pub targets: PeriluneTargets,
    pub scaling: TargetScaling,
    pub propagations: Cell<usize>,
}

impl<'a> MidcourseProblem<'a> {
    pub fn new(
        predictor: &'a Predictor,
        epoch: EpochTdb,
        state: StateVector,
        targets: PeriluneTargets,
    ) -> Result<Self, TliError> {
        validate_nav_state(&state, predictor.dynamics.gm_earth_km3_s2, false)?;
        targets.validate()?;
        predictor.ephemeris().state(Body::Moon, Body::Earth, epoch)?;
        Ok(Self { predictor, epoch, state, targets, scaling: TargetScaling::default(), propagations: Cell::new(0) })
    }

    pub fn predict(&self, x: &DVector<f64>) -> Result<PerilunePrediction, TliError> {
        if x.iter().any(|v| !v.is_finite()) {
            return Err(TliError::InvalidInput { field: "variables", reason: "not finite".into() });
        }
        let dv = Vector3::new(x[0], x[1], x[2]) * 1e-3;
        self.propagations.set(self.propagations.get() + 1);
        self.predictor.predict(self.epoch, &StateVector::new(self.state.position_km, self.state.velocity_km_s + dv))
    }
}

impl ResidualProblem for MidcourseProblem<'_> {
    fn n_variables(&self) -> usize {
        3
    }
    fn n_residuals(&self) -> usize {
        self.targets.count()
    }
    fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, EvaluationError> {
        match self.predict(x) {
            Ok(p) => Ok(self.targets.residuals(&p, &self.scaling)),
            Err(e) => Err(e.as_evaluation_error()),
        }
    }

    /// Residuals and the STM Jacobian: dy0/dx = [0; 10⁻³ I] (x in m/s).
    fn residuals_and_jacobian(
        &mut self,
        x: &DVector<f64>,
    ) -> Option<Result<(DVector<f64>, nalgebra::DMatrix<f64>), EvaluationError>> {
        let run = || -> Result<(DVector<f64>, nalgebra::DMatrix<f64>), TliError> {
            let dv = Vector3::new(x[0], x[1], x[2]) * 1e-3;
            let y0 = StateVector::new(self.state.position_km, self.state.velocity_km_s + dv);
            let mut dy0 = nalgebra::DMatrix::zeros(6, 3);
            for k in 0..3 {
                dy0[(3 + k, k)] = 1e-3;
            }
            scaled_sensitivity(self.predictor, &self.targets, &self.scaling, &self.propagations, self.epoch, &y0, &dy0)
        };
        Some(run().map_err(|e| e.as_evaluation_error()))
    }
}

/// Rejects states no targeting can start from: non-finite, inside the Earth, and (for a
/// parking orbit) hyperbolic.
pub fn validate_nav_state(s: &StateVector, gm_earth: f64, parking_orbit: bool) -> Result<(), TliError> {
    if !s.is_finite() {
        return Err(TliError::InvalidInput { field: "nav_state", reason: "position or velocity is not finite".into() });
    }
    let r = s.position_km.norm();
    if r <= de421::EARTH_MEAN_RADIUS_KM {
        return Err(TliError::InvalidInput {
            field: "nav_state.position_km",
            reason: format!("|r| = {r:.3} km is inside the Earth ({} km)", de421::EARTH_MEAN_RADIUS_KM),
        });
    }
    if parking_orbit {
        let energy = 0.5 * s.velocity_km_s.norm_squared() - gm_earth / r;
        if energy >= 0.0 {
            return Err(TliError::InvalidInput {
                field: "nav_state.velocity_km_s",
                reason: format!("specific energy {energy:.4} km²/s² ≥ 0: the parking orbit is hyperbolic"),
            });
        }
    }
    Ok(())
}

/// A converged (or best-effort) TLI answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TliSolution {
    pub converged: bool,
    pub termination: crate::solve::Termination,
    pub method: crate::solve::CorrectorMethod,
    pub iterations: usize,
    pub function_evaluations: usize,
    pub jacobian_evaluations: usize,
    /// Trajectory propagations, including those of the automatic initial guess.
    pub propagations: usize,
    /// The solution variables, physical units.
    pub variables: TliVariables,
    pub burn: ImpulsiveBurn,
    pub perilune: PerilunePrediction,
    pub branch: FlybyBranch,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TliVariables {
    pub dv_km_s: f64,
    /// Seed formulation only.
    pub phase_angle_deg: Option<f64>,
    pub flight_path_angle_deg: Option<f64>,
    /// Onboard formulation only.
    pub ignition_delay_s: Option<f64>,
    pub pitch_deg: Option<f64>,
    pub yaw_deg: Option<f64>,
}

impl TliSolution {
    /// Assembles a solution from a corrector result and what it led to.
    fn from_result(
        r: &crate::solve::CorrectorResult,
        method: crate::solve::CorrectorMethod,
        propagations: usize,
        variables: TliVariables,
        burn: ImpulsiveBurn,
        perilune: PerilunePrediction,
    ) -> Self {
        TliSolution {
            converged: r.converged(),
            termination: r.termination,
            method,
            iterations: r.iterations,
            function_evaluations: r.function_evaluations,
            jacobian_evaluations: r.jacobian_evaluations,
            propagations,
            variables,
            branch: perilune.branch(),
            burn,
            perilune,
        }
    }
}

/// Options of the seed-formulation solve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedSolveOptions {
    pub corrector: crate::solve::CorrectorOptions,
    /// x0 = [ΔV km/s, γ deg(, φ deg)]; `None` = automatic (Hohmann estimate + scan).
    pub initial_guess: Option<Vec<f64>>,
    /// Preferred flyby branch when the automatic guess finds several solutions.
    pub branch: Option<FlybyBranch>,
    /// The automatic guess keeps direct transfers only: starts and solutions whose first
    /// perilune comes later than this are dropped (long loops past apogee also meet the targets
    /// but are not what a TLI targeter is asked for).
    pub max_direct_time_of_flight_s: f64,
}

impl Default for SeedSolveOptions {
    fn default() -> Self {
        Self {
            corrector: crate::solve::CorrectorOptions::default(),
            initial_guess: None,
            branch: None,
            max_direct_time_of_flight_s: 6.0 * 86_400.0,
        }
    }
}

/// Solves seed-000's problem: from the given guess, or from an automatic one.
///
/// The automatic guess: ΔV from the Hohmann estimate (Eq. 47), a scan of γ over 70°–200° in 2°
/// steps at that ΔV (seed-000 Figs. 10–13 range), the local minima of the scaled residual as
/// starts (best first), each solved with the trust-region dogleg until one converges on the
/// asked-for branch (front- or back-side flyby; any when none is asked). If none does, starts
/// where the latitude along the r_p = target contour crosses the target latitude; if still
/// none, the error names the latitude bands the contour reaches.
pub fn solve_seed(
    predictor: &Predictor,
    orbit: &CoplanarParkingOrbit,
    targets: &PeriluneTargets,
    variables: SeedVariables,
    options: &SeedSolveOptions,
    cancel: Option<&std::sync::atomic::AtomicBool>,
    report: &mut dyn FnMut(&crate::solve::IterationReport),
) -> Result<TliSolution, TliError> {
    use crate::solve::{SolveError, solve};
    let mut problem = SeedTliProblem::new(predictor, orbit.clone(), targets.clone(), variables)?;
    let tol = targets.tolerances(&problem.scaling);
    let n = problem.n_variables();
    let to_x = |g: &[f64]| -> Result<DVector<f64>, TliError> {
        if g.len() != n || g.iter().any(|v| !v.is_finite()) {
            return Err(TliError::InvalidInput {
                field: "initial_guess",
                reason: format!("need {n} finite values [ΔV km/s, γ deg(, φ deg)]"),
            });
        }
        let mut x = DVector::from_column_slice(g);
        for k in 1..n {
            x[k] = x[k].to_radians();
        }
        Ok(x)
    };
    let starts: Vec<DVector<f64>> = match &options.initial_guess {
        Some(g) => vec![to_x(g)?],
        None => automatic_starts(&problem, orbit.hohmann_dv_km_s(), options.max_direct_time_of_flight_s)?,
    };
    let mut best: Option<(crate::solve::CorrectorResult, PerilunePrediction)> = None;
    let mut found: Vec<(crate::solve::CorrectorResult, PerilunePrediction)> = Vec::new();
    let multi = options.initial_guess.is_none();
    let mut contour = None;
    for phase in 0..2 {
        let phase_starts = if phase == 0 {
            starts.clone()
        } else {
            // Phase 2 of the automatic guess: follow the r_p contour to the target latitude.
            if !multi || !found.is_empty() || r_is_canceled(&best) {
                break;
            }
            let (Some(rp), Some(lat)) = (targets.radius_km, targets.latitude_deg) else { break };
            let c = radius_contour(&problem, rp, options.max_direct_time_of_flight_s);
            let s = contour_starts(&problem, &c, lat);
            contour = Some(c);
            s
        };
        for x0 in &phase_starts {
            // Automatic starts lie up to a scan step (2°) away: a wider first trust region
            // reaches them in fewer iterations.
            let corrector = if multi {
                crate::solve::CorrectorOptions {
                    method: crate::solve::CorrectorMethod::Dogleg,
                    initial_trust_radius: 0.1,
                    ..options.corrector.clone()
                }
            } else {
                options.corrector.clone()
            };
            let r = match solve(&mut problem, x0, &tol, &corrector, cancel, report) {
                Ok(r) => r,
                Err(SolveError::Evaluation(e)) | Err(SolveError::InitialGuess(e))
                    if multi && matches!(e, EvaluationError::Infeasible(_)) =>
                {
                    continue;
                }
                Err(SolveError::Evaluation(EvaluationError::Fatal(m)))
                | Err(SolveError::InitialGuess(EvaluationError::Fatal(m))) => {
                    return Err(TliError::Unreachable(m));
                }
                Err(e) => return Err(TliError::Unreachable(e.to_string())),
            };
            let p = problem.predict(&r.x)?;
            if multi && p.time_of_flight_s > options.max_direct_time_of_flight_s {
                continue;
            }
            if r.converged() && !found.iter().any(|(f, _)| (&f.x - &r.x).norm() < 1e-6) {
                found.push((r.clone(), p.clone()));
            }
            // The first solution of the asked-for branch (or any, when none was asked) ends the
            // search: the starts are ordered best first.
            if multi && r.converged() && options.branch.is_none_or(|b| p.branch() == b) {
                best = Some((r, p));
                break;
            }
            if best.as_ref().is_none_or(|(b, _)| r.residuals.norm() < b.residuals.norm()) {
                best = Some((r, p));
            }
            if r_is_canceled(&best) {
                break;
            }
        }
    }
    let chosen = if found.is_empty() {
        match best {
            Some(b) if options.initial_guess.is_some() => b,
            _ => {
                let contour = match contour {
                    Some(c) => c,
                    None => targets
                        .radius_km
                        .map(|rp| radius_contour(&problem, rp, options.max_direct_time_of_flight_s))
                        .unwrap_or_default(),
                };
                return Err(TliError::Unreachable(unreachable_reason(&contour, targets)));
            }
        }
    } else {
        found.sort_by(|a, b| a.0.x[0].total_cmp(&b.0.x[0]));
        let pick = options.branch.and_then(|br| found.iter().position(|(_, p)| p.branch() == br)).unwrap_or(0);
        found.swap_remove(pick)
    };
    let (r, perilune) = chosen;
    let (dv, gamma, phi) = problem.unpack(&r.x);
    let pre = orbit.parking_state(gamma);
    let post = orbit.departure_state(dv, gamma, phi)?;
    let burn = ImpulsiveBurn::from_icrf(orbit.epoch, pre, post.velocity_km_s - pre.velocity_km_s);
    let method = if multi { crate::solve::CorrectorMethod::Dogleg } else { options.corrector.method };
    let variables = TliVariables {
        dv_km_s: dv,
        phase_angle_deg: Some(gamma.to_degrees()),
        flight_path_angle_deg: Some(phi.to_degrees()),
        ignition_delay_s: None,
        pitch_deg: None,
        yaw_deg: None,
    };
    Ok(TliSolution::from_result(&r, method, problem.propagations.get(), variables, burn, perilune))
}

fn r_is_canceled(best: &Option<(crate::solve::CorrectorResult, PerilunePrediction)>) -> bool {
    best.as_ref().is_some_and(|(r, _)| r.termination == crate::solve::Termination::Canceled)
}

/// Starts for the automatic guess: local minima of ‖F‖ along a γ scan at the Hohmann ΔV.
fn automatic_starts(
    problem: &SeedTliProblem<'_>,
    dv_hohmann: f64,
    max_tof_s: f64,
) -> Result<Vec<DVector<f64>>, TliError> {
    let n = problem.n_variables();
    let mut scan: Vec<(f64, f64)> = Vec::new();
    let mut gamma_deg = 70.0;
    while gamma_deg <= 200.0 + 1e-9 {
        let mut x = DVector::zeros(n);
        x[0] = dv_hohmann;
        x[1] = f64::to_radians(gamma_deg);
        match problem.predict(&x) {
            Ok(p) if p.time_of_flight_s <= max_tof_s => {
                scan.push((gamma_deg, problem.targets.residuals(&p, &problem.scaling).norm()))
            }
            Ok(_) => scan.push((gamma_deg, f64::INFINITY)),
            Err(TliError::NoPerilune { .. }) => scan.push((gamma_deg, f64::INFINITY)),
            Err(e @ TliError::Ephemeris(_)) => return Err(e),
            Err(_) => scan.push((gamma_deg, f64::INFINITY)),
        }
        gamma_deg += 2.0;
    }
    let mut minima: Vec<(f64, f64)> = (0..scan.len())
        .filter(|&i| {
            let f = scan[i].1;
            f.is_finite() && (i == 0 || f <= scan[i - 1].1) && (i + 1 == scan.len() || f <= scan[i + 1].1)
        })
        .map(|i| scan[i])
        .collect();
    minima.sort_by(|a, b| a.1.total_cmp(&b.1));
    Ok(minima
        .into_iter()
        .take(4)
        .map(|(g, _)| {
            let mut x = DVector::zeros(n);
            x[0] = dv_hohmann;
            x[1] = g.to_radians();
            x
        })
        .collect())
}

/// Points (γ deg, ΔV, latitude deg, inclination deg) on the r_p = target contour, direct
/// transfers only: for each γ of a 1° scan over 70°–200°, ΔV by secant from just below and just
/// above the Hohmann estimate (the contour has a root on each side of the impact line).
fn radius_contour(problem: &SeedTliProblem<'_>, rp_target: f64, max_tof_s: f64) -> Vec<(f64, f64, f64, f64)> {
    let dv0 = problem.orbit.hohmann_dv_km_s();
    let n = problem.n_variables();
    let rp_at = |dv: f64, gamma_deg: f64| -> Option<(f64, f64, f64)> {
        let mut x = DVector::zeros(n);
        x[0] = dv;
        x[1] = gamma_deg.to_radians();
        problem
            .predict(&x)
            .ok()
            .filter(|p| p.time_of_flight_s <= max_tof_s)
            .map(|p| (p.radius_km - rp_target, p.latitude_deg, p.inclination_deg))
    };
    let mut out = Vec::new();
    for gamma in (70..=200).map(f64::from) {
        for (a0, b0) in [(dv0 - 0.02, dv0 - 0.005), (dv0 + 0.005, dv0 + 0.02)] {
            let (mut a, mut b) = (a0, b0);
            let (Some(mut fa), Some(mut fb)) = (rp_at(a, gamma), rp_at(b, gamma)) else { continue };
            for _ in 0..12 {
                if fb.0.abs() < 1.0 || fb.0 == fa.0 {
                    break;
                }
                let c = b - fb.0 * (b - a) / (fb.0 - fa.0);
                if !c.is_finite() || (c - dv0).abs() > 0.2 {
                    break;
                }
                let Some(fc) = rp_at(c, gamma) else { break };
                (a, fa, b, fb) = (b, fb, c, fc);
            }
            if fb.0.abs() < 1.0 && !out.iter().any(|o: &(f64, f64, f64, f64)| o.0 == gamma && (o.1 - b).abs() < 1e-5) {
                out.push((gamma, b, fb.1, fb.2));
            }
        }
    }
    out
}

/// Starts where the latitude along the r_p contour crosses the target latitude.
fn contour_starts(
    problem: &SeedTliProblem<'_>,
    contour: &[(f64, f64, f64, f64)],
    lat_target: f64,
) -> Vec<DVector<f64>> {
    let n = problem.n_variables();
    let mut out = Vec::new();
    for (i, a) in contour.iter().enumerate() {
        // The neighbour one degree on, on the same side of the impact line (closest ΔV).
        let Some(b) = contour[i + 1..]
            .iter()
            .filter(|b| (b.0 - a.0 - 1.0).abs() < 1e-9 && (b.3 > 90.0) == (a.3 > 90.0))
            .min_by(|x, y| (x.1 - a.1).abs().total_cmp(&(y.1 - a.1).abs()))
        else {
            continue;
        };
        if (a.2 - lat_target) * (b.2 - lat_target) <= 0.0 {
            let t = (lat_target - a.2) / (b.2 - a.2);
            let mut x = DVector::zeros(n);
            x[0] = a.1 + t * (b.1 - a.1);
            x[1] = (a.0 + t * (b.0 - a.0)).to_radians();
            out.push(x);
        }
    }
    out
}

/// Why no coplanar trajectory meets the targets, from the latitude band along the contour.
fn unreachable_reason(contour: &[(f64, f64, f64, f64)], targets: &PeriluneTargets) -> String {
    let advice = "free the out-of-plane angle (onboard formulation)";
    let (Some(rp_target), Some(lat_target)) = (targets.radius_km, targets.latitude_deg) else {
        return format!("the correctors found no coplanar (ΔV, γ) meeting the targets; {advice}");
    };
    if contour.is_empty() {
        return format!("no coplanar direct transfer reaches a perilune radius of {rp_target} km; {advice}");
    }
    let band = |front: bool| {
        let lats = contour.iter().filter(|c| (c.3 > 90.0) == front).map(|c| c.2);
        let lo = lats.clone().fold(f64::INFINITY, f64::min);
        let hi = lats.fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let describe =
        |(lo, hi): (f64, f64)| if lo.is_finite() { format!("{lo:.3}° .. {hi:.3}°") } else { "none".to_string() };
    let (back, front) = (band(false), band(true));
    let inside = |(lo, hi): (f64, f64)| lat_target >= lo && lat_target <= hi;
    if !inside(back) && !inside(front) {
        format!(
            "latitude {lat_target}° is outside the bands a coplanar departure reaches along the r_p = {rp_target} km contour (back-side flybys {}, front-side {}); {advice}",
            describe(back),
            describe(front)
        )
    } else {
        format!(
            "the r_p = {rp_target} km contour reaches latitude {lat_target}° (back-side {}, front-side {}), but no coplanar (ΔV, γ) started from there converged; {advice}",
            describe(back),
            describe(front)
        )
    }
}

/// Solves the onboard problem from x0 = [delay s, ΔV km/s, pitch deg, yaw deg].
pub fn solve_onboard(
    problem: &mut OnboardTliProblem<'_>,
    x0_physical: [f64; 4],
    options: &crate::solve::CorrectorOptions,
    cancel: Option<&std::sync::atomic::AtomicBool>,
    report: &mut dyn FnMut(&crate::solve::IterationReport),
) -> Result<TliSolution, TliError> {
    if options.method == crate::solve::CorrectorMethod::Broyden {
        return Err(TliError::InvalidInput {
            field: "method",
            reason: "the onboard problem has 4 variables; Broyden needs a square system".into(),
        });
    }
    let x0 = DVector::from_vec(vec![
        x0_physical[0] / problem.delay_scale_s,
        x0_physical[1],
        x0_physical[2].to_radians(),
        x0_physical[3].to_radians(),
    ]);
    let tol = problem.targets.tolerances(&problem.scaling);
    let r = crate::solve::solve(problem, &x0, &tol, options, cancel, report)
        .map_err(|e| TliError::Unreachable(e.to_string()))?;
    let (burn, perilune) = problem.predict(&r.x)?;
    let variables = TliVariables {
        dv_km_s: r.x[1],
        phase_angle_deg: None,
        flight_path_angle_deg: None,
        ignition_delay_s: Some(r.x[0] * problem.delay_scale_s),
        pitch_deg: Some(r.x[2].to_degrees()),
        yaw_deg: Some(r.x[3].to_degrees()),
    };
    Ok(TliSolution::from_result(&r, options.method, problem.propagations.get(), variables, burn, perilune))
}

/// Solves a mid-course correction from zero ΔV.
pub fn solve_midcourse(
    problem: &mut MidcourseProblem<'_>,
    options: &crate::solve::CorrectorOptions,
    cancel: Option<&std::sync::atomic::AtomicBool>,
    report: &mut dyn FnMut(&crate::solve::IterationReport),
) -> Result<TliSolution, TliError> {
    if options.method == crate::solve::CorrectorMethod::Broyden && problem.targets.count() != 3 {
        return Err(TliError::InvalidInput {
            field: "method",
            reason: "Broyden needs three targets for the three ΔV components".into(),
        });
    }
    let tol = problem.targets.tolerances(&problem.scaling);
    let r = crate::solve::solve(problem, &DVector::zeros(3), &tol, options, cancel, report)
        .map_err(|e| TliError::Unreachable(e.to_string()))?;
    let perilune = problem.predict(&r.x)?;
    let dv = Vector3::new(r.x[0], r.x[1], r.x[2]) * 1e-3;
    let burn = ImpulsiveBurn::from_icrf(problem.epoch, problem.state, dv);
    let variables = TliVariables {
        dv_km_s: dv.norm(),
        phase_angle_deg: None,
        flight_path_angle_deg: None,
        ignition_delay_s: None,
        pitch_deg: None,
        yaw_deg: None,
    };
    Ok(TliSolution::from_result(&r, options.method, problem.propagations.get(), variables, burn, perilune))
}

/// Initial guess for the onboard problem: pitch = yaw = 0, ΔV to raise apogee to the Moon's
/// distance from the current radius, and the ignition delay (over one parking-orbit period, in
/// 24 steps) with the smallest scaled residual.
pub fn onboard_initial_guess(problem: &OnboardTliProblem<'_>) -> Result<[f64; 4], TliError> {
    let mu = problem.predictor.dynamics.gm_earth_km3_s2;
    let s = &problem.nav_state;
    let r = s.position_km.norm();
    let energy = 0.5 * s.velocity_km_s.norm_squared() - mu / r;
    let a = -mu / (2.0 * energy);
    let period = 2.0 * std::f64::consts::PI * (a.powi(3) / mu).sqrt();
    let r_moon = problem.predictor.ephemeris().state(Body::Moon, Body::Earth, problem.nav_epoch)?.position_km.norm();
    let dv = (2.0 * mu * (1.0 / r - 1.0 / (r + r_moon))).sqrt() - s.velocity_km_s.norm();
    let mut best = (f64::INFINITY, [0.0, dv, 0.0, 0.0]);
    for k in 0..24 {
        let delay = period * k as f64 / 24.0;
        for ddv in [0.0, 0.01] {
            let x = DVector::from_vec(vec![delay / problem.delay_scale_s, dv + ddv, 0.0, 0.0]);
            if let Ok((_, p)) = problem.predict(&x) {
                let f = problem.targets.residuals(&p, &problem.scaling).norm();
                if f < best.0 {
                    best = (f, [delay, dv + ddv, 0.0, 0.0]);
                }
            }
        }
    }
    if !best.0.is_finite() {
        return Err(TliError::Unreachable(
            "no ignition time in one parking-orbit period reaches a lunar perilune".into(),
        ));
    }
    Ok(best.1)
}

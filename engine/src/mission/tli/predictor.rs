//! Seed-000's predictor: a post-TLI state to the lunar perilune (Eqs. 40–44), the perilune
//! conditions in Moon ME (Eqs. 45–46), and their STM sensitivities.

use super::TliError;
use crate::astro::conic::KeplerPeriapsis;
use crate::astro::ephemeris::{Ephemeris, EphemerisError};
use crate::astro::forces::EphemerisGravity;
use crate::astro::frames::{self, LunarOrientationSource};
use crate::astro::{EpochTdb, StateVector};
use crate::propagate::events::{GuardedPerilune, MoonDistance, MoonLocation, Perilune};
use crate::propagate::{Crossing, EventFunction, IntegrationStats, IntegratorOptions, propagate_state};
use nalgebra::{DMatrix, Matrix3, SVector, Vector3};
use serde::{Deserialize, Serialize};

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
    /// The integrator tolerance of the early iterations (see [`coarse`](Self::coarse)); `None`
    /// integrates every iteration at `integrator`'s own.
    pub early_iteration_tolerance: Option<f64>,
}

/// The automatic guesses' scans: they rank trajectories by their residual (at 1e-7 the
/// nominal perilune radius is 10 m off), for 35 % of the force evaluations of 1e-12.
pub const SCAN_TOLERANCE: f64 = 1e-7;

/// The early iterations' tolerance. At 1e-9 the nominal perilune radius is 0.4 m from its
/// 1e-13 value and the latitude 3e-7° (1e-12: 1 mm): inside the 1 m / 0.001° targets, for
/// 55 % of the force evaluations.
pub const EARLY_ITERATION_TOLERANCE: f64 = 1e-9;

impl Predictor {
    pub fn new(dynamics: EphemerisGravity) -> Self {
        Self {
            dynamics,
            integrator: IntegratorOptions::default(),
            max_time_of_flight_s: 10.0 * 86_400.0,
            min_earth_distance_km: 100_000.0,
            method: PeriluneMethod::Integrate,
            early_iteration_tolerance: Some(EARLY_ITERATION_TOLERANCE),
        }
    }

    /// The predictor a scan over starts uses: [`SCAN_TOLERANCE`] (when looser than the
    /// integrator's own) and no flight past `max_time_of_flight_s`, since a scan counts a
    /// perilune beyond its window as none.
    pub fn for_scan(&self, max_time_of_flight_s: f64) -> Predictor {
        let o = &self.integrator;
        let loosen = Self::adaptive(o) && SCAN_TOLERANCE > o.relative_tolerance.max(o.absolute_tolerance);
        let integrator = if loosen {
            IntegratorOptions { relative_tolerance: SCAN_TOLERANCE, absolute_tolerance: SCAN_TOLERANCE, ..*o }
        } else {
            *o
        };
        Predictor {
            integrator,
            max_time_of_flight_s: self.max_time_of_flight_s.min(max_time_of_flight_s),
            early_iteration_tolerance: None,
            ..self.clone()
        }
    }

    fn adaptive(o: &IntegratorOptions) -> bool {
        matches!(o.method, crate::propagate::Method::Dop853 | crate::propagate::Method::Dopri5)
    }

    /// The same predictor at the early iterations' looser tolerance, for the iterations far
    /// from the answer and for the automatic guess's scans; `None` when it would not be looser
    /// (or the integrator has a fixed step). The answer is always re-evaluated at full accuracy.
    pub fn coarse(&self) -> Option<Predictor> {
        let tol = self.early_iteration_tolerance?;
        let o = &self.integrator;
        if !Self::adaptive(o) || !(tol > o.relative_tolerance.max(o.absolute_tolerance)) {
            return None;
        }
        let integrator = IntegratorOptions { relative_tolerance: tol, absolute_tolerance: tol, ..*o };
        Some(Predictor { integrator, early_iteration_tolerance: None, ..self.clone() })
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
        dy0_dx: &DMatrix<f64>,
    ) -> Result<(PerilunePrediction, DMatrix<f64>), TliError> {
        let eph = self.ephemeris();
        let (t_p, y_p, s, stats) = self.propagate_tangents(t0, state, dy0_dx)?;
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
        let mut jac = DMatrix::zeros(3, n);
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
            integration: stats,
        };
        Ok((prediction, jac))
    }

    /// The state at perilune and the sensitivity Φ(t_p, t0)·dy0/dx (6 × n) at fixed time.
    ///
    /// The columns of dy0/dx ride along as tangent vectors (6 + 6n states) rather than the whole
    /// 36-entry Φ: for the 2–4 variables of a TLI problem that is 18–30 states instead of 42.
    /// Step control is on the state alone, so the steps are those of [`predict`](Self::predict)
    /// and the tangents are the exact derivatives of what it computes.
    fn propagate_tangents(
        &self,
        t0: EpochTdb,
        state: &StateVector,
        dy0_dx: &DMatrix<f64>,
    ) -> Result<(f64, SVector<f64, 6>, DMatrix<f64>, IntegrationStats), TliError> {
        use crate::propagate::{propagate_with_stm, propagate_with_tangents};
        let eph = self.ephemeris();
        let mut peri = GuardedPerilune {
            perilune: Perilune { moon: MoonLocation::Ephemeris(eph), terminal: true },
            min_origin_distance_km: self.min_earth_distance_km,
        };
        let mut evs: [&mut dyn EventFunction; 1] = [&mut peri];
        let (t0_s, y0) = (t0.tdb_seconds(), state.to_vector6());
        let tf = t0_s + self.max_time_of_flight_s;
        let options = IntegratorOptions { error_control_components: Some(6), ..self.integrator };
        let directions: Vec<SVector<f64, 6>> =
            (0..dy0_dx.ncols()).map(|k| SVector::<f64, 6>::from_fn(|i, _| dy0_dx[(i, k)])).collect();
        let dy = &self.dynamics;
        macro_rules! tangents {
            ($n:literal) => {{
                let (sol, y, d) = propagate_with_tangents::<$n>(dy, t0_s, &y0, &directions, tf, &options, &mut evs)?;
                (sol.t_s, y, d, sol.stats, sol.stopped_by_event.is_some())
            }};
        }
        let (t_p, y_p, columns, stats, stopped) = match directions.len() {
            1 => tangents!(12),
            2 => tangents!(18),
            3 => tangents!(24),
            4 => tangents!(30),
            _ => {
                let (sol, y, phi) = propagate_with_stm(dy, t0_s, &y0, tf, &options, &mut evs)?;
                let d = directions.iter().map(|d| phi * d).collect();
                (sol.t_s, y, d, sol.stats, sol.stopped_by_event.is_some())
            }
        };
        if !stopped {
            return Err(TliError::NoPerilune { max_days: self.max_time_of_flight_s / 86_400.0 });
        }
        let s = DMatrix::from_fn(6, columns.len(), |i, k| columns[k][i]);
        Ok((t_p, y_p, s, stats))
    }
}

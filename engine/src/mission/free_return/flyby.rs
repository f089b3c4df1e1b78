//! The lunar flyby parameterisation (seed-001 §3.3, Appendix B) and what every free-return
//! model shares: end conditions at the Earth with their gradients, one shooting segment with
//! its state-transition matrix, and the solved free return.

use super::{CrtbpModel, Departure, FreeReturnError, Passage};
use crate::astro::StateVector;
use crate::astro::forces::Dynamics;
use crate::propagate::{
    IntegrationError, IntegrationStats, IntegratorOptions, propagate_state, propagate_state_recorded,
    propagate_with_stm, propagate_with_tangents,
};
use nalgebra::{Matrix3, RowSVector, SVector, Vector3};
use serde::{Deserialize, Serialize};

pub type State6 = SVector<f64, 6>;

/// Highest flyby altitude accepted (km).
pub const MAX_FLYBY_ALTITUDE_KM: f64 = 100_000.0;
pub type Row6 = RowSVector<f64, 6>;

/// Where and how the spacecraft passes the Moon: altitude h, latitude φ above the Earth–Moon
/// plane, velocity azimuth θ east of north, flight-path angle γ (seed-001 §3.3). The flyby
/// meridian is the x̂ẑ (vertical) plane, on the far side for circumlunar passages and the near
/// side for cislunar ones.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlybyGeometry {
    pub altitude_km: f64,
    pub latitude_deg: f64,
    pub azimuth_deg: f64,
    pub flight_path_deg: f64,
    pub passage: Passage,
}

impl FlybyGeometry {
    /// A planar flyby at altitude h (φ = γ = 0) with azimuth θ.
    pub fn planar(altitude_km: f64, azimuth_deg: f64, passage: Passage) -> Self {
        Self { altitude_km, latitude_deg: 0.0, azimuth_deg, flight_path_deg: 0.0, passage }
    }

    /// Rejects what no flyby can be: below the surface, not a number, |φ| > 90°, |γ| ≥ 90°.
    pub fn validate(&self) -> Result<(), FreeReturnError> {
        let bad = |field: &'static str, reason: String| Err(FreeReturnError::InvalidInput { field, reason });
        if !self.altitude_km.is_finite() {
            return bad("altitude_km", format!("{} is not a finite number", self.altitude_km));
        }
        if self.altitude_km < 0.0 {
            return bad("altitude_km", format!("{} km is below the lunar surface", self.altitude_km));
        }
        // Table 5.3 goes to 90000 km; beyond ~100000 km the "flyby" is no longer near the Moon.
        if self.altitude_km > MAX_FLYBY_ALTITUDE_KM {
            return bad(
                "altitude_km",
                format!("{} km is above the {MAX_FLYBY_ALTITUDE_KM} km limit of a lunar flyby", self.altitude_km),
            );
        }
        if !self.latitude_deg.is_finite() || self.latitude_deg.abs() > 90.0 {
            return bad("latitude_deg", format!("{} must lie in [−90°, 90°]", self.latitude_deg));
        }
        if !self.azimuth_deg.is_finite() {
            return bad("azimuth_deg", format!("{} is not a finite number", self.azimuth_deg));
        }
        if !self.flight_path_deg.is_finite() || self.flight_path_deg.abs() >= 90.0 {
            return bad("flight_path_deg", format!("{} must lie in (−90°, 90°)", self.flight_path_deg));
        }
        Ok(())
    }

    /// Moon→spacecraft position in the Earth–Moon axes (the Moon-relative part of Eq. 3.13).
    pub fn moon_relative_position_km(&self, moon_radius_km: f64) -> Vector3<f64> {
        let rho = moon_radius_km + self.altitude_km;
        let phi = self.latitude_deg.to_radians();
        Vector3::new(self.passage.side() * rho * phi.cos(), 0.0, rho * phi.sin())
    }

    /// Flyby velocity direction (Eq. 3.14 on either side of the Moon) and its derivative with
    /// respect to γ (per radian).
    pub fn velocity_direction(&self, moon_radius_km: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (up, east, north) = local_axes(&self.moon_relative_position_km(moon_radius_km), self.passage);
        let (st, ct) = self.azimuth_deg.to_radians().sin_cos();
        let (sg, cg) = self.flight_path_deg.to_radians().sin_cos();
        let horizontal = east * st + north * ct;
        (up * sg + horizontal * cg, up * cg - horizontal * sg)
    }
}

/// Eq. (3.12): local up, east ê = ẑ×r/|ẑ×r| and north n̂ = r×ê/|r×ê| at a Moon-relative
/// position. At the poles of the flyby meridian ê is the limit along the meridian (±ŷ).
pub(crate) fn local_axes(r_mp: &Vector3<f64>, passage: Passage) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let up = r_mp.normalize();
    let z = Vector3::z();
    let e = z.cross(r_mp);
    let east = if e.norm() > 1e-12 * r_mp.norm() { e.normalize() } else { Vector3::y() * passage.side() };
    let north = up.cross(&east).normalize();
    (up, east, north)
}

/// What is asked of the Earth end of a free return: altitude and flight-path angle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EntryTarget {
    pub altitude_km: f64,
    pub flight_path_deg: f64,
}

impl EntryTarget {
    /// Seed-001 §3.6: EEI at 121 km and −6°, "similar to the Apollo entry conditions".
    pub const APOLLO_EEI: EntryTarget = EntryTarget { altitude_km: 121.0, flight_path_deg: -6.0 };
    /// Seed-001 §3.7: TLI at 350 km and 0°.
    pub const SEED_TLI: EntryTarget = EntryTarget { altitude_km: 350.0, flight_path_deg: 0.0 };

    pub fn validate(&self, field: &'static str) -> Result<(), FreeReturnError> {
        if !self.altitude_km.is_finite() || !(0.0..=100_000.0).contains(&self.altitude_km) {
            return Err(FreeReturnError::InvalidInput {
                field,
                reason: format!("altitude {} km must lie in [0, 100000] km", self.altitude_km),
            });
        }
        if !self.flight_path_deg.is_finite() || self.flight_path_deg.abs() >= 90.0 {
            return Err(FreeReturnError::InvalidInput {
                field,
                reason: format!("flight-path angle {}° must lie in (−90°, 90°)", self.flight_path_deg),
            });
        }
        Ok(())
    }
}

/// A free-return dynamical model: where the flyby state is, how to integrate, where the Earth is.
pub trait FreeReturnModel: Sync {
    fn dynamics(&self) -> &dyn Dynamics;
    fn integrator(&self) -> &IntegratorOptions;
    /// Radius for TLI/EEI altitudes.
    fn earth_radius_km(&self) -> f64;
    fn moon_radius_km(&self) -> f64;
    fn earth_gm_km3_s2(&self) -> f64;
    /// Integration time of the flyby (0 in the CRTBP; the free-return epoch, TDB s, otherwise).
    fn flyby_time_s(&self) -> f64;
    /// Flyby state in the integration frame for this geometry and speed, with its derivatives
    /// with respect to the speed (per km/s) and the flight-path angle (per radian).
    fn flyby_state(
        &self,
        geometry: &FlybyGeometry,
        speed_km_s: f64,
    ) -> Result<(State6, State6, State6), FreeReturnError>;
    /// Earth→spacecraft position in the integration frame (the velocity of the frame is used
    /// as is for flight-path angles; its Jacobian with respect to the state is the identity).
    fn earth_offset_km(&self, t_s: f64) -> Result<Vector3<f64>, FreeReturnError>;
    /// The spacecraft's Earth-relative inertial velocity (for reporting and departure sense).
    fn inertial_velocity_km_s(&self, t_s: f64, state: &State6) -> Result<Vector3<f64>, FreeReturnError>;
    /// The Moon's orbit normal, for the departure sense of Table 3.1 (ẑ in the CRTBP).
    fn orbit_normal(&self) -> Vector3<f64>;
    /// ‖c‖ at which a solve has converged (Eq. 3.20's 1e-8 unless the model's residuals are
    /// noisier than that).
    fn convergence_norm(&self) -> f64 {
        super::CONVERGENCE_NORM
    }
}

impl FreeReturnModel for CrtbpModel {
    fn dynamics(&self) -> &dyn Dynamics {
        &self.crtbp
    }
    fn integrator(&self) -> &IntegratorOptions {
        &self.integrator
    }
    fn earth_radius_km(&self) -> f64 {
        self.earth_radius_km
    }
    fn moon_radius_km(&self) -> f64 {
        self.moon_radius_km
    }
    fn earth_gm_km3_s2(&self) -> f64 {
        self.crtbp.gm_earth_km3_s2
    }
    fn flyby_time_s(&self) -> f64 {
        0.0
    }
    /// Eqs. (3.13)–(3.14): r = x_M x̂ + r_MP, v in the rotating frame.
    fn flyby_state(&self, g: &FlybyGeometry, speed_km_s: f64) -> Result<(State6, State6, State6), FreeReturnError> {
        let r = self.crtbp.moon_position_km() + g.moon_relative_position_km(self.moon_radius_km);
        let (dir, d_dir) = g.velocity_direction(self.moon_radius_km);
        Ok((
            stack(&r, &(dir * speed_km_s)),
            stack(&Vector3::zeros(), &dir),
            stack(&Vector3::zeros(), &(d_dir * speed_km_s)),
        ))
    }
    fn earth_offset_km(&self, _t_s: f64) -> Result<Vector3<f64>, FreeReturnError> {
        Ok(self.crtbp.earth_position_km())
    }
    fn inertial_velocity_km_s(&self, _t_s: f64, state: &State6) -> Result<Vector3<f64>, FreeReturnError> {
        let (r, v) = split(state);
        let omega = Vector3::new(0.0, 0.0, self.crtbp.omega_rad_s());
        Ok(v + omega.cross(&(r - self.crtbp.earth_position_km())))
    }
    fn orbit_normal(&self) -> Vector3<f64> {
        Vector3::z()
    }
}

pub(crate) fn stack(r: &Vector3<f64>, v: &Vector3<f64>) -> State6 {
    State6::from([r.x, r.y, r.z, v.x, v.y, v.z])
}

pub fn split(y: &State6) -> (Vector3<f64>, Vector3<f64>) {
    (Vector3::new(y[0], y[1], y[2]), Vector3::new(y[3], y[4], y[5]))
}

/// Altitude and flight-path angle at one end, with their gradients with respect to the state.
#[derive(Clone, Copy, Debug)]
pub struct EndConditions {
    pub altitude_km: f64,
    /// Eq. (5.120): γ = asin(v·r/(v r)).
    pub flight_path_rad: f64,
    pub d_altitude: Row6,
    pub d_flight_path: Row6,
}

/// Altitude |r_EP| − R_E and γ (seed-001 Eqs. 5.119–5.120) with ∂h/∂x = [r̂ᵀ 0] and
/// ∂γ/∂r = v̂ᵀ(I − r̂r̂ᵀ)/(r cosγ), ∂γ/∂v = r̂ᵀ(I − v̂v̂ᵀ)/(v cosγ) (from Eqs. 3.12–3.14).
pub(crate) fn end_conditions(r_ep: &Vector3<f64>, v: &Vector3<f64>, earth_radius_km: f64) -> EndConditions {
    let (r, s) = (r_ep.norm(), v.norm());
    let (rh, vh) = (r_ep / r, v / s);
    let sin_g = rh.dot(&vh).clamp(-1.0, 1.0);
    let gamma = sin_g.asin();
    let cg = gamma.cos().max(1e-12);
    let i = Matrix3::identity();
    let dg_dr = vh.transpose() * (i - rh * rh.transpose()) / (r * cg);
    let dg_dv = rh.transpose() * (i - vh * vh.transpose()) / (s * cg);
    let mut d_alt = Row6::zeros();
    let mut d_fpa = Row6::zeros();
    for k in 0..3 {
        d_alt[k] = rh[k];
        d_fpa[k] = dg_dr[k];
        d_fpa[k + 3] = dg_dv[k];
    }
    EndConditions { altitude_km: r - earth_radius_km, flight_path_rad: gamma, d_altitude: d_alt, d_flight_path: d_fpa }
}

/// The end of one shooting segment from the flyby.
#[derive(Clone, Debug)]
pub struct SegmentEnd {
    pub t_s: f64,
    pub state: State6,
    /// Φ(t, t_flyby)·d for each direction d asked for.
    pub tangents: Vec<State6>,
    /// ẋ at the end: how the end state moves with the segment's duration.
    pub derivative: State6,
    pub stats: IntegrationStats,
}

/// Propagates `x0` from the flyby time for `duration_s` (negative: backward), carrying the
/// variational equations along up to two `directions` (the derivatives of x0 with respect to the
/// unknowns): one or two tangent vectors cost far less than the full 6 × 6 STM.
pub fn shoot(
    model: &dyn FreeReturnModel,
    x0: &State6,
    duration_s: f64,
    directions: &[State6],
) -> Result<SegmentEnd, IntegrationError> {
    let t0 = model.flyby_time_s();
    let (dy, opts, tf) = (model.dynamics(), model.integrator(), t0 + duration_s);
    let (t, state, tangents, stats) = match directions.len() {
        0 => {
            let sol = propagate_state(dy, t0, x0, tf, opts, &mut [])?;
            (sol.t_s, sol.y, Vec::new(), sol.stats)
        }
        1 => {
            let (sol, x, d) = propagate_with_tangents::<12>(dy, t0, x0, directions, tf, opts, &mut [])?;
            (sol.t_s, x, d, sol.stats)
        }
        2 => {
            let (sol, x, d) = propagate_with_tangents::<18>(dy, t0, x0, directions, tf, opts, &mut [])?;
            (sol.t_s, x, d, sol.stats)
        }
        _ => {
            let (sol, x, phi) = propagate_with_stm(dy, t0, x0, tf, opts, &mut [])?;
            (sol.t_s, x, directions.iter().map(|d| phi * d).collect(), sol.stats)
        }
    };
    let (r, v) = split(&state);
    let a = model.dynamics().acceleration(t, &r, &v)?;
    Ok(SegmentEnd { t_s: t, state, tangents, derivative: stack(&v, &a), stats })
}

/// One end of a solved free return (TLI or EEI).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Endpoint {
    /// Signed time from the flyby (negative at TLI).
    pub time_from_flyby_s: f64,
    /// Integration time: TDB seconds past J2000 in the ephemeris model, seconds from the flyby
    /// in the CRTBP.
    pub time_s: f64,
    /// In the model's integration frame (CRTBP: barycentric rotating; ephemeris: Earth-centred
    /// ICRF).
    pub state: StateVector,
    pub altitude_km: f64,
    pub flight_path_deg: f64,
    /// Speed in the integration frame.
    pub speed_km_s: f64,
    /// Earth-relative inertial speed.
    pub inertial_speed_km_s: f64,
    /// Earth-relative inertial angular momentum along the Moon's orbit normal (km²/s): the
    /// departure sense of Table 3.1.
    pub angular_momentum_z_km2_s: f64,
}

impl Endpoint {
    pub fn at(
        model: &dyn FreeReturnModel,
        time_from_flyby_s: f64,
        time_s: f64,
        state: &State6,
    ) -> Result<Self, FreeReturnError> {
        let (r, v) = split(state);
        let r_ep = r - model.earth_offset_km(time_s)?;
        let c = end_conditions(&r_ep, &v, model.earth_radius_km());
        let v_in = model.inertial_velocity_km_s(time_s, state)?;
        Ok(Endpoint {
            time_from_flyby_s,
            time_s,
            state: StateVector::new(r, v),
            altitude_km: c.altitude_km,
            flight_path_deg: c.flight_path_rad.to_degrees(),
            speed_km_s: v.norm(),
            inertial_speed_km_s: v_in.norm(),
            angular_momentum_z_km2_s: r_ep.cross(&v_in).dot(&model.orbit_normal()),
        })
    }
}

/// A solved free return, in any model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FreeReturn {
    /// Table 3.1 label, when the free return is one of the symmetric kinds.
    pub label: Option<String>,
    pub geometry: FlybyGeometry,
    pub flyby_speed_km_s: f64,
    pub flyby_time_s: f64,
    pub flyby_state: StateVector,
    pub tli: Endpoint,
    pub eei: Endpoint,
    pub iterations: usize,
    pub function_evaluations: usize,
    pub jacobian_evaluations: usize,
    /// Segment propagations, the final report's included (each carries the tangents of the
    /// Jacobian, so an accepted step's Jacobian costs none).
    pub propagations: usize,
    /// ‖c‖ of Eq. (3.20) at the solution, scaled.
    pub residual_norm: f64,
    /// The work of every corrector call that led here (the counts above are the last call's).
    pub totals: SolveTotals,
}

/// Work over the corrector calls that led to a free return: its own, and those of the accepted
/// members of the continuations it was reached by (failed trial steps are not counted).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SolveTotals {
    pub corrector_calls: usize,
    pub iterations: usize,
    pub propagations: usize,
}

impl SolveTotals {
    /// One corrector call.
    pub fn one(iterations: usize, propagations: usize) -> Self {
        Self { corrector_calls: 1, iterations, propagations }
    }
}

impl std::ops::Add for SolveTotals {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            corrector_calls: self.corrector_calls + o.corrector_calls,
            iterations: self.iterations + o.iterations,
            propagations: self.propagations + o.propagations,
        }
    }
}

impl FreeReturn {
    /// TLI to EEI.
    pub fn round_trip_s(&self) -> f64 {
        self.eei.time_from_flyby_s - self.tli.time_from_flyby_s
    }

    pub fn departure(&self) -> Departure {
        Departure::of_angular_momentum_z(self.tli.angular_momentum_z_km2_s)
    }

    /// "The impulse required to transfer from a circular Earth orbit at the same altitude"
    /// (§3.6): TLI speed in the integration frame minus the circular speed at the TLI radius.
    pub fn tli_impulse_km_s(&self, model: &dyn FreeReturnModel) -> f64 {
        let r = model.earth_radius_km() + self.tli.altitude_km;
        self.tli.speed_km_s - (model.earth_gm_km3_s2() / r).sqrt()
    }

    /// The whole Earth–Moon–Earth path, TLI to EEI, sampled every `interval_s` from the
    /// integrator's dense output (and at the TLI, the flyby and the EEI), in the model's
    /// integration frame: (time from flyby, state). Steps near the Earth are minutes, far out
    /// hours: sampling at the steps alone misses the extremes between them.
    pub fn sampled_trajectory(
        &self,
        model: &dyn FreeReturnModel,
        interval_s: f64,
    ) -> Result<Vec<(f64, StateVector)>, FreeReturnError> {
        if !(interval_s.is_finite() && interval_s > 0.0) {
            return Err(FreeReturnError::InvalidInput {
                field: "interval_s",
                reason: format!("{interval_s} is not a positive number of seconds"),
            });
        }
        self.path(model, |traj, t0, duration| {
            let n = (duration.abs() / interval_s).ceil() as usize;
            (0..n)
                .filter_map(|i| {
                    let dt = (i as f64 * interval_s).copysign(duration);
                    traj.at(t0 + dt).map(|y| (dt, StateVector::from_slice(y.as_slice())))
                })
                .collect()
        })
    }

    /// The whole Earth–Moon–Earth path, TLI to EEI, sampled at every integration step (and the
    /// flyby), in the model's integration frame: (time from flyby, state).
    pub fn trajectory(&self, model: &dyn FreeReturnModel) -> Result<Vec<(f64, StateVector)>, FreeReturnError> {
        self.path(model, |traj, t0, _| {
            traj.steps
                .iter()
                .map(|s| (s.t_start_s - t0, StateVector::from_slice(s.at(s.t_start_s).as_slice())))
                .collect()
        })
    }

    /// Both legs from the flyby (back to TLI, on to EEI), each propagated with its dense output
    /// and sampled by `sample(trajectory, flyby time, leg duration)` from the flyby outwards; the
    /// leg's end is added, and the whole returned TLI first.
    fn path(
        &self,
        model: &dyn FreeReturnModel,
        sample: impl Fn(&crate::propagate::Trajectory<6>, f64, f64) -> Vec<(f64, StateVector)>,
    ) -> Result<Vec<(f64, StateVector)>, FreeReturnError> {
        let t0 = model.flyby_time_s();
        let x0 = self.flyby_state.to_vector6();
        let mut out = Vec::new();
        for (duration, reverse) in [(self.tli.time_from_flyby_s, true), (self.eei.time_from_flyby_s, false)] {
            let (sol, traj) =
                propagate_state_recorded(model.dynamics(), t0, &x0, t0 + duration, model.integrator(), &mut [])?;
            let mut pts = sample(&traj, t0, duration);
            pts.push((sol.t_s - t0, StateVector::from_slice(sol.y.as_slice())));
            if reverse {
                pts.reverse();
                pts.pop(); // the flyby comes again at the start of the EEI leg
            }
            out.extend(pts);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// oracle 7 (docs/seed-notes.md): φ = γ = 0, θ = 270° gives v = (0, −v, 0), with ê = +ŷ and n̂ = +ẑ at a
    /// far-side point (Eq. 3.12).
    #[test]
    fn item_7_flyby_velocity_basis() {
        let g = FlybyGeometry::planar(100.0, 270.0, Passage::Circumlunar);
        let r = g.moon_relative_position_km(1738.0);
        let (up, east, north) = local_axes(&r, Passage::Circumlunar);
        assert!((up - Vector3::x()).norm() < 1e-15);
        assert!((east - Vector3::y()).norm() < 1e-15);
        assert!((north - Vector3::z()).norm() < 1e-15);
        let (dir, _) = g.velocity_direction(1738.0);
        assert!((dir - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-15);
    }

    /// Eq. (3.14) printed form against the local-axes construction, over a grid of angles.
    #[test]
    fn eq_3_14_matches_the_local_axes() {
        for phi in [-60.0f64, -13.0, 0.0, 20.0, 50.0, 89.0] {
            for theta in [0.0f64, 90.0, 200.0, 270.0, 280.0] {
                for gamma in [-6.78f64, 0.0, 10.0] {
                    let g = FlybyGeometry {
                        altitude_km: 15_000.0,
                        latitude_deg: phi,
                        azimuth_deg: theta,
                        flight_path_deg: gamma,
                        passage: Passage::Circumlunar,
                    };
                    let (dir, d_dir) = g.velocity_direction(1738.0);
                    let (p, t, c) = (phi.to_radians(), theta.to_radians(), gamma.to_radians());
                    let printed = Vector3::new(
                        p.cos() * c.sin() - p.sin() * t.cos() * c.cos(),
                        t.sin() * c.cos(),
                        p.sin() * c.sin() + p.cos() * t.cos() * c.cos(),
                    );
                    assert!((dir - printed).norm() < 1e-14, "φ {phi} θ {theta} γ {gamma}");
                    let h: f64 = 1e-6;
                    let gp = FlybyGeometry { flight_path_deg: gamma + h.to_degrees(), ..g };
                    let fd = (gp.velocity_direction(1738.0).0 - dir) / h;
                    assert!((fd - d_dir).norm() < 1e-6);
                }
            }
        }
    }

    #[test]
    fn end_condition_gradients_match_finite_differences() {
        let r = Vector3::new(-5000.0, 3000.0, 1200.0);
        let v = Vector3::new(4.0, 9.5, -1.0);
        let c = end_conditions(&r, &v, 6378.0);
        let y = stack(&r, &v);
        for k in 0..6 {
            let h = if k < 3 { 1e-3 } else { 1e-6 };
            let (mut yp, mut ym) = (y, y);
            yp[k] += h;
            ym[k] -= h;
            let (rp, vp) = split(&yp);
            let (rm, vm) = split(&ym);
            let (cp, cm) = (end_conditions(&rp, &vp, 6378.0), end_conditions(&rm, &vm, 6378.0));
            let fd_a = (cp.altitude_km - cm.altitude_km) / (2.0 * h);
            let fd_g = (cp.flight_path_rad - cm.flight_path_rad) / (2.0 * h);
            assert!((fd_a - c.d_altitude[k]).abs() < 1e-7, "alt {k}");
            assert!(
                (fd_g - c.d_flight_path[k]).abs() < 1e-7 * (1.0 + fd_g.abs()),
                "fpa {k}: {fd_g} vs {}",
                c.d_flight_path[k]
            );
        }
    }

    #[test]
    fn bad_flyby_inputs_name_their_field() {
        let ok = FlybyGeometry::planar(100.0, 270.0, Passage::Circumlunar);
        assert!(ok.validate().is_ok());
        let cases = [
            (FlybyGeometry { altitude_km: -1.0, ..ok }, "altitude_km"),
            (FlybyGeometry { altitude_km: f64::NAN, ..ok }, "altitude_km"),
            (FlybyGeometry { latitude_deg: 90.5, ..ok }, "latitude_deg"),
            (FlybyGeometry { azimuth_deg: f64::INFINITY, ..ok }, "azimuth_deg"),
            (FlybyGeometry { flight_path_deg: 90.0, ..ok }, "flight_path_deg"),
        ];
        for (g, field) in cases {
            match g.validate() {
                Err(FreeReturnError::InvalidInput { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{g:?}: {other:?}"),
            }
        }
    }
}

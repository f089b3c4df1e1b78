//! Free returns in the DE421 Earth+Moon+Sun model (seed-001 §2.2, §6.1.2–6.1.3).
//!
//! The flyby is pinned at the free-return epoch (FRE) on the vertical plane span(r̂, n̂) of the
//! rtn axes (Eqs. 2.31–2.34; 6.5): Moon-relative position (R_M + h)(±cos φ, 0, sin φ) in rtn
//! components, velocity of Eq. (3.14) in those axes. The TLI segment is propagated backward and
//! the EEI segment forward in the Earth-centred ICRF ("J2000") frame, and the 4 × 4 system of
//! [`super::general`] is solved there.
//!
//! Choices the seed leaves open (readings in docs/seed-notes.md):
//! - A10: the FRE is read in TDB (2024-12-31 06:00 TDB = 788896800 s past J2000).
//! - A11: altitudes use the Table 2.1 mean radii (Earth 6371.01 km, Moon 1737.4 km).
//! - A16: the flyby velocity is the velocity seen in the rotating rtn axes (their angular
//!   velocity from the ephemeris, exactly), so h, φ, θ and γ mean what they mean in the CRTBP and
//!   the dilated CRTBP solution is directly the initial estimate. The pulsation of the axes
//!   (ṙ_EM/r_EM·r_MP, a few mm/s at these radii) is not part of the parameterisation.
//! - Flight-path angles at TLI and EEI use the Earth-centred inertial velocity.
//! - The departure sense of Table 3.1 is taken about n̂, the Moon's orbit normal at the FRE.

use super::flyby::{EntryTarget, FlybyGeometry, FreeReturn, FreeReturnModel, State6, stack};
use super::general::{GeneralSteps, general_free_return, solve_general, unknowns};
use super::{CrtbpModel, DAY_S, FreeReturnError, free_return_integrator};
use crate::astro::constants::de421;
use crate::astro::ephemeris::Ephemeris;
use crate::astro::forces::{Dynamics, EphemerisGravity};
use crate::astro::frames::{rtn_angular_velocity, rtn_to_icrf};
use crate::astro::{EpochTdb, StateVector};
use crate::propagate::IntegratorOptions;
use crate::solve::{CorrectorOptions, SolveControl};
use nalgebra::{DVector, Matrix3, Vector3};
use std::sync::Arc;

/// Seed-001 §6.1.3: "6:00 AM, Dec. 31, 2024", read as TDB (reading A10 in docs/seed-notes.md).
pub const DEFAULT_FREE_RETURN_EPOCH_TDB_S: f64 = 788_896_800.0;

/// Half-width of the central difference that gives the Moon's acceleration (the seed
/// finite-differences the ephemeris velocity too, §6.1.4).
const MOON_ACCELERATION_STEP_S: f64 = 60.0;

/// The ephemeris model with the flyby pinned at an epoch.
#[derive(Clone)]
pub struct EphemerisModel {
    pub dynamics: EphemerisGravity,
    pub integrator: IntegratorOptions,
    pub earth_radius_km: f64,
    pub moon_radius_km: f64,
    pub free_return_epoch: EpochTdb,
    /// Geocentric Moon at the FRE, ICRF.
    pub moon: StateVector,
    /// rtn → ICRF at the FRE.
    pub rtn_to_icrf: Matrix3<f64>,
    /// Angular velocity of the rtn axes at the FRE (ICRF components, rad/s).
    pub rtn_rate_rad_s: Vector3<f64>,
}

impl EphemerisModel {
    /// Earth + Moon + Sun point masses (Table 2.1) from `ephemeris`, flyby at `epoch`.
    pub fn new(ephemeris: Arc<dyn Ephemeris>, epoch: EpochTdb) -> Result<Self, FreeReturnError> {
        let moon = ephemeris.geocentric_moon_state(epoch)?;
        let before = ephemeris.geocentric_moon_state(epoch.plus_seconds(-MOON_ACCELERATION_STEP_S))?;
        let after = ephemeris.geocentric_moon_state(epoch.plus_seconds(MOON_ACCELERATION_STEP_S))?;
        let accel = (after.velocity_km_s - before.velocity_km_s) / (2.0 * MOON_ACCELERATION_STEP_S);
        Ok(Self {
            dynamics: EphemerisGravity::earth_moon_sun(ephemeris),
            integrator: free_return_integrator(),
            earth_radius_km: de421::EARTH_MEAN_RADIUS_KM,
            moon_radius_km: de421::MOON_MEAN_RADIUS_KM,
            free_return_epoch: epoch,
            moon,
            rtn_to_icrf: rtn_to_icrf(&moon),
            rtn_rate_rad_s: rtn_angular_velocity(&moon, &accel),
        })
    }

    pub fn earth_moon_distance_km(&self) -> f64 {
        self.moon.position_km.norm()
    }

    /// §2.1.1: the CRTBP length ratio r_EM(FRE)/r_EM(CRTBP) (Eq. 2.3); times scale by its 3/2
    /// power (2.6) and speeds by its −1/2 power (2.9).
    pub fn dilation(&self, crtbp: &CrtbpModel) -> f64 {
        self.earth_moon_distance_km() / crtbp.crtbp.distance_km
    }
}

impl FreeReturnModel for EphemerisModel {
    fn dynamics(&self) -> &dyn Dynamics {
        &self.dynamics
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
        self.dynamics.gm_earth_km3_s2
    }
    fn flyby_time_s(&self) -> f64 {
        self.free_return_epoch.tdb_seconds()
    }
    /// r = r_M + R r_MP, v = v_M + R v_rtn + ω × (R r_MP).
    fn flyby_state(&self, g: &FlybyGeometry, speed_km_s: f64) -> Result<(State6, State6, State6), FreeReturnError> {
        let r_mp = self.rtn_to_icrf * g.moon_relative_position_km(self.moon_radius_km);
        let (dir, d_dir) = g.velocity_direction(self.moon_radius_km);
        let (dir, d_dir) = (self.rtn_to_icrf * dir, self.rtn_to_icrf * d_dir);
        let r = self.moon.position_km + r_mp;
        let v = self.moon.velocity_km_s + dir * speed_km_s + self.rtn_rate_rad_s.cross(&r_mp);
        Ok((stack(&r, &v), stack(&Vector3::zeros(), &dir), stack(&Vector3::zeros(), &(d_dir * speed_km_s))))
    }
    fn earth_offset_km(&self, _t_s: f64) -> Result<Vector3<f64>, FreeReturnError> {
        Ok(Vector3::zeros())
    }
    fn inertial_velocity_km_s(&self, _t_s: f64, state: &State6) -> Result<Vector3<f64>, FreeReturnError> {
        Ok(Vector3::new(state[3], state[4], state[5]))
    }
    fn orbit_normal(&self) -> Vector3<f64> {
        self.rtn_to_icrf.column(2).into_owned()
    }
    /// The residuals of this model have a noise floor near 1e-8 (scaled) whatever the
    /// integration tolerance (measured: 1.3e-8 at rtol 1e-12, 6.5e-9 at 1e-13), so Eq. (3.20)'s
    /// 1e-8 would stall; 1e-7 is 10 cm in altitude and 1e-7 rad in γ.
    fn convergence_norm(&self) -> f64 {
        EPHEMERIS_CONVERGENCE_NORM
    }
}

/// See [`EphemerisModel::convergence_norm`].
pub const EPHEMERIS_CONVERGENCE_NORM: f64 = 1e-7;

/// Eqs. (2.3), (2.6), (2.9): for a length ratio k = DU₂/DU₁, the ratios of the time and velocity
/// units, (k, k^{3/2}, k^{−1/2}).
pub fn dilation_ratios(k: f64) -> (f64, f64, f64) {
    (k, k.powf(1.5), 1.0 / k.sqrt())
}

/// The CRTBP solution that seeds an ephemeris free return, and the dilated unknowns.
#[derive(Clone, Debug)]
pub struct DilatedEstimate {
    pub crtbp: FreeReturn,
    /// k = r_EM(FRE)/384400 km.
    pub dilation: f64,
    /// (v, t_EEI d, t_TLI d, γ rad) for the ephemeris problem.
    pub unknowns: DVector<f64>,
}

/// §6.1.2 with §2.1.1: the CRTBP general free return whose dilation puts the flyby at the
/// requested distance from the Moon — h_CRTBP = (R_M,eph + h)/k − R_M,CRTBP — with speeds × k^−½
/// and times × k^{3/2}.
pub fn dilated_estimate(
    model: &EphemerisModel,
    crtbp: &CrtbpModel,
    geometry: &FlybyGeometry,
    tli_target: &EntryTarget,
    eei_target: &EntryTarget,
    steps: GeneralSteps,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<DilatedEstimate, FreeReturnError> {
    geometry.validate()?;
    let k = model.dilation(crtbp);
    let h_crtbp = (model.moon_radius_km + geometry.altitude_km) / k - crtbp.moon_radius_km;
    let g = FlybyGeometry { altitude_km: h_crtbp.max(0.0), ..*geometry };
    let fr = general_free_return(crtbp, &g, tli_target, eei_target, steps, corrector, control)?;
    let x = unknowns(&fr);
    let (_, t_scale, v_scale) = dilation_ratios(k);
    let unknowns = DVector::from_vec(vec![x[0] * v_scale, x[1] * t_scale, x[2] * t_scale, x[3]]);
    Ok(DilatedEstimate { crtbp: fr, dilation: k, unknowns })
}

/// Solves the ephemeris-model free return at the model's epoch from a dilated CRTBP estimate.
pub fn solve_from_estimate(
    model: &EphemerisModel,
    estimate: &DilatedEstimate,
    geometry: &FlybyGeometry,
    tli_target: &EntryTarget,
    eei_target: &EntryTarget,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<FreeReturn, FreeReturnError> {
    solve_general(model, geometry, tli_target, eei_target, &estimate.unknowns, corrector, control)
}

/// How an ephemeris free return was reached.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatePath {
    /// Converged from the dilated CRTBP solution at the requested flyby.
    Dilated,
    /// The dilated estimate at the requested flyby did not converge (long or high free returns,
    /// where the Sun and the lunar eccentricity matter most), so the planar 100 km free return was
    /// solved from its dilated estimate and continued in the ephemeris model, altitude, then
    /// latitude, then azimuth, as in the CRTBP.
    ContinuedInEphemerisModel,
}

/// An ephemeris-model free return, with the estimate it came from and how it was reached.
pub fn ephemeris_free_return(
    model: &EphemerisModel,
    crtbp: &CrtbpModel,
    geometry: &FlybyGeometry,
    tli_target: &EntryTarget,
    eei_target: &EntryTarget,
    steps: GeneralSteps,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<(FreeReturn, DilatedEstimate, EstimatePath), FreeReturnError> {
    let estimate = dilated_estimate(model, crtbp, geometry, tli_target, eei_target, steps, corrector, control)?;
    if let Ok(fr) = solve_from_estimate(model, &estimate, geometry, tli_target, eei_target, corrector, control) {
        return Ok((fr, estimate, EstimatePath::Dilated));
    }
    let planar = FlybyGeometry::planar(100.0, super::general::PLANAR_AZIMUTH_DEG, super::Passage::Circumlunar);
    let start_estimate = dilated_estimate(model, crtbp, &planar, tli_target, eei_target, steps, corrector, control)?;
    let start = solve_from_estimate(model, &start_estimate, &planar, tli_target, eei_target, corrector, control)?;
    let fr = super::general::continue_general_to(
        model, &start, geometry, tli_target, eei_target, steps, corrector, control,
    )?;
    Ok((fr, estimate, EstimatePath::ContinuedInEphemerisModel))
}

/// Re-propagates a solved free return from its TLI state alone, forward to the EEI time, and
/// returns the position and velocity miss there (km, km/s): how well the printed TLI state
/// stands for the whole trajectory (any model).
pub fn closure_at_eei(model: &dyn FreeReturnModel, fr: &FreeReturn) -> Result<(f64, f64), FreeReturnError> {
    let sol = crate::propagate::propagate_state(
        model.dynamics(),
        fr.tli.time_s,
        &fr.tli.state.to_vector6(),
        fr.eei.time_s,
        model.integrator(),
        &mut [],
    )?;
    let end = StateVector::from_slice(sol.y.as_slice());
    Ok(((end.position_km - fr.eei.state.position_km).norm(), (end.velocity_km_s - fr.eei.state.velocity_km_s).norm()))
}

/// The TLI of an ephemeris free return as a burn: from the circular parking orbit at the TLI
/// altitude through the TLI point (same position; circular speed along the local horizontal in
/// the plane of the TLI state, the "impulse from a circular Earth orbit at the same altitude" of
/// §3.6) to the TLI state, at the TLI epoch, Earth-centred ICRF. With the seed's 0° TLI
/// flight-path angle the ΔV is purely along the velocity and its size is
/// [`FreeReturn::tli_impulse_km_s`].
pub fn tli_burn(
    model: &EphemerisModel,
    fr: &FreeReturn,
) -> Result<crate::mission::burn::ImpulsiveBurn, FreeReturnError> {
    let post = fr.tli.state;
    let r = post.position_km;
    let h = r.cross(&post.velocity_km_s);
    let horizontal = h.cross(&r).normalize();
    let circular_km_s = (model.earth_gm_km3_s2() / r.norm()).sqrt();
    let pre = StateVector::new(r, horizontal * circular_km_s);
    let epoch = EpochTdb::from_tdb_seconds(fr.tli.time_s)
        .map_err(|e| FreeReturnError::InvalidInput { field: "tli.time_s", reason: e.to_string() })?;
    Ok(crate::mission::burn::ImpulsiveBurn::from_icrf(epoch, pre, post.velocity_km_s - pre.velocity_km_s))
}

/// Days, for reports.
pub fn days(seconds: f64) -> f64 {
    seconds / DAY_S
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::astro::ephemeris::kernels::KernelSet;
    use crate::mission::free_return::Passage;
    use crate::mission::free_return::symmetric::default_corrector;

    fn model() -> EphemerisModel {
        let eph: Arc<dyn Ephemeris> = KernelSet::embedded_de421();
        EphemerisModel::new(eph, EpochTdb::from_tdb_seconds(DEFAULT_FREE_RETURN_EPOCH_TDB_S).unwrap()).unwrap()
    }

    /// oracle 3 (docs/seed-notes.md): r_EM(t2)/r_EM(t1) = 1.05 gives a TU ratio of 1.0759 and a VU ratio of
    /// 0.97590 (Eqs. 2.3–2.9).
    #[test]
    fn item_3_dilation_ratios() {
        let (du, tu, vu) = dilation_ratios(1.05);
        assert_eq!(du, 1.05);
        assert!((tu - 1.0759).abs() < 5e-5 && (vu - 0.97590).abs() < 5e-6, "{tu} {vu}");
        // DU/TU = VU: the three are consistent.
        assert!((du / tu - vu).abs() < 1e-15);
    }

    /// The rtn axes at the FRE are orthonormal, the Moon sits on r̂, and the flyby state's
    /// Moon-relative velocity in rotating axes is the requested speed.
    #[test]
    fn flyby_state_in_rtn_axes() {
        let m = model();
        let r = m.rtn_to_icrf;
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
        assert!(
            (r.transpose() * m.moon.position_km - Vector3::new(m.earth_moon_distance_km(), 0.0, 0.0)).norm() < 1e-6
        );
        let g = FlybyGeometry::planar(100.0, 270.0, Passage::Circumlunar);
        let (x, _, _) = m.flyby_state(&g, 2.5).unwrap();
        let r_mp = Vector3::new(x[0], x[1], x[2]) - m.moon.position_km;
        let v_rel = Vector3::new(x[3], x[4], x[5]) - m.moon.velocity_km_s - m.rtn_rate_rad_s.cross(&r_mp);
        assert!((r_mp.norm() - 1837.4).abs() < 1e-9);
        assert!((v_rel.norm() - 2.5).abs() < 1e-12);
        assert!((r.transpose() * v_rel - Vector3::new(0.0, -2.5, 0.0)).norm() < 1e-12);
    }

    /// The ephemeris closure check: the converged free return, re-propagated forward from its TLI
    /// state alone in the same model, reaches its EEI state within 1 km, and meets both targets.
    #[test]
    fn ephemeris_free_return_closes_from_tli() {
        let m = model();
        let crtbp = CrtbpModel::default();
        let c = default_corrector();
        let g = FlybyGeometry::planar(100.0, 270.0, Passage::Circumlunar);
        let (tli, eei) = (EntryTarget::SEED_TLI, EntryTarget::APOLLO_EEI);
        let (fr, est, path) = ephemeris_free_return(
            &m,
            &crtbp,
            &g,
            &tli,
            &eei,
            GeneralSteps::default(),
            &c,
            &mut SolveControl::default(),
        )
        .unwrap();
        assert_eq!(path, EstimatePath::Dilated);
        assert!((fr.tli.altitude_km - 350.0).abs() < 1e-3 && fr.tli.flight_path_deg.abs() < 1e-5);
        assert!((fr.eei.altitude_km - 121.0).abs() < 1e-3 && (fr.eei.flight_path_deg + 6.0).abs() < 1e-5);
        let (dr, dv) = closure_at_eei(&m, &fr).unwrap();
        assert!(dr < 1.0, "closure {dr} km, {dv} km/s");
        // Near the mean distance (§6.1.3), the ephemeris answer stays near the dilated CRTBP one.
        assert!((days(fr.round_trip_s()) - days(est.crtbp.round_trip_s()) * est.dilation.powf(1.5)).abs() < 0.5);

        // Its TLI as a burn: from the circular orbit through the TLI point to the TLI state,
        // at the TLI epoch; with the 0° TLI the ΔV is along the velocity, of §3.6's size.
        let burn = tli_burn(&m, &fr).unwrap();
        assert_eq!(burn.ignition_epoch.tdb_seconds(), fr.tli.time_s);
        let post = burn.post_burn_state();
        assert!((post.position_km - fr.tli.state.position_km).norm() == 0.0);
        assert!((post.velocity_km_s - fr.tli.state.velocity_km_s).norm() < 1e-12);
        let pre = burn.pre_burn_state;
        let circular = (m.earth_gm_km3_s2() / pre.position_km.norm()).sqrt();
        assert!((pre.velocity_km_s.norm() - circular).abs() < 1e-12);
        assert!(pre.position_km.dot(&pre.velocity_km_s).abs() < 1e-9 * pre.position_km.norm(), "circular: r ⊥ v");
        assert!((burn.dv_icrf_km_s.norm() - fr.tli_impulse_km_s(&m)).abs() < 1e-9, "{burn:?}");
        assert!((burn.dv_vnc_km_s.x - burn.dv_icrf_km_s.norm()).abs() < 1e-9, "along V: {:?}", burn.dv_vnc_km_s);
    }
}

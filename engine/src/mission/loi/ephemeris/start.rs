//! Where an ephemeris LOI starts (seed-001 §6.1.2): an optimum — the CRTBP's, or another
//! ephemeris one — in the rtn axes of its epochs, carried into the model (dilated, turned by
//! R(t)), and then repaired: the free return solved on its own, the LOI arcs closed.

use super::problem::{EphemerisLoiProblem, Parameters};
use super::{EphemerisLoi, EphemerisLoiModel, evaluation};
use crate::mission::free_return::CrtbpModel;
use crate::mission::free_return::ephemeris::dilation_ratios;
use crate::mission::loi::optimize::problem::{
    EEI_ALTITUDE_ROW, EEI_FLIGHT_PATH_ROW, INEQUALITY_ROW, State, TLI_ALTITUDE_ROW, TLI_FLIGHT_PATH_ROW,
};
use crate::mission::loi::optimize::restore_rows;
use crate::mission::loi::{FreeReturnLimits, LoiError, OptimalLoi};
use crate::solve::SolveControl;
use nalgebra::Vector3;

/// An optimum in the rtn axes of its own epochs (the CRTBP's rotating axes are every epoch's):
/// what §6.1.2 carries into the ephemeris model, or to another epoch or LLO.
pub(super) struct InRtnAxes {
    /// r_EM where it was solved (the dilation's reference, §2.1.1).
    earth_moon_distance_km: f64,
    moon_radius_km: f64,
    loi0_from_flyby_s: f64,
    times_from_llo_s: [f64; 4],
    dv_km_s: [Vector3<f64>; 4],
    /// Moon-centred, the inertial velocity, rtn axes.
    nodes: [State; 2],
    flyby_altitude_km: f64,
    flyby_latitude_rad: f64,
    flyby_velocity_km_s: Vector3<f64>,
    tli_from_flyby_s: f64,
    eei_from_flyby_s: f64,
    /// h_TLI, γ_TLI, h_EEI, γ_EEI (km, deg): held while the carried start is closed.
    pub ends: [f64; 4],
    pub crtbp_total_dv_km_s: f64,
}

/// §6.1.2: a CRTBP optimum from a general free return.
pub(super) fn from_crtbp(crtbp: &CrtbpModel, optimum: &OptimalLoi) -> Result<InRtnAxes, LoiError> {
    let bad = |reason: &str| Err(LoiError::InvalidInput { field: "crtbp_optimum", reason: reason.into() });
    let Some(f) = &optimum.free_return else {
        return bad("the ephemeris LOI starts from a CRTBP optimum whose free return was optimised too");
    };
    let (Some(eei_from_flyby_s), Some(h_eei), Some(g_eei)) =
        (f.eei_from_flyby_s, f.eei_altitude_km, f.eei_flight_path_deg)
    else {
        return bad("it has no return leg");
    };
    let moon = crtbp.crtbp.moon_position_km();
    let omega = Vector3::new(0.0, 0.0, crtbp.crtbp.omega_rad_s());
    let nodes = optimum.nodes.map(|node| {
        let r = Vector3::new(node[0], node[1], node[2]) - moon;
        let v = Vector3::new(node[3], node[4], node[5]) + omega.cross(&r);
        State::new(r.x, r.y, r.z, v.x, v.y, v.z)
    });
    let b = &optimum.plan.burns;
    Ok(InRtnAxes {
        earth_moon_distance_km: crtbp.crtbp.distance_km,
        moon_radius_km: crtbp.moon_radius_km,
        loi0_from_flyby_s: optimum.plan.tli_to_loi0_s + f.tli_from_flyby_s,
        times_from_llo_s: std::array::from_fn(|k| b[k].time_from_llo_epoch_s),
        dv_km_s: std::array::from_fn(|k| b[k].dv_km_s),
        nodes,
        flyby_altitude_km: f.flyby_altitude_km,
        flyby_latitude_rad: f.flyby_latitude_deg.to_radians(),
        flyby_velocity_km_s: f.flyby_velocity_km_s,
        tli_from_flyby_s: f.tli_from_flyby_s,
        eei_from_flyby_s,
        ends: [f.tli_altitude_km, f.tli_flight_path_deg, h_eei, g_eei],
        crtbp_total_dv_km_s: optimum.total_dv_km_s,
    })
}

/// An ephemeris optimum, each burn and node turned into the rtn axes of its epoch.
pub(super) fn from_ephemeris(model: &EphemerisLoiModel, e: &EphemerisLoi) -> Result<InRtnAxes, LoiError> {
    let axes = |t: f64| model.moon_at(t).map(|m| m.rtn_to_icrf.transpose()).map_err(evaluation);
    let mut dv_km_s = [Vector3::zeros(); 4];
    for (k, b) in e.burns.iter().enumerate() {
        dv_km_s[k] = axes(b.epoch_tdb_s)? * b.dv_km_s;
    }
    let mut nodes = [State::zeros(); 2];
    for (j, node) in e.nodes.iter().enumerate() {
        let rot = axes(e.burns[j + 1].epoch_tdb_s)?;
        let (r, v) = (rot * node.fixed_rows::<3>(0), rot * node.fixed_rows::<3>(3));
        nodes[j] = State::new(r.x, r.y, r.z, v.x, v.y, v.z);
    }
    let fre = e.free_return_epoch_tdb_s;
    Ok(InRtnAxes {
        earth_moon_distance_km: model.free_return.earth_moon_distance_km(),
        moon_radius_km: model.free_return.moon_radius_km,
        loi0_from_flyby_s: e.burns[0].epoch_tdb_s - fre,
        times_from_llo_s: std::array::from_fn(|k| e.burns[k].time_from_llo_epoch_s),
        dv_km_s,
        nodes,
        flyby_altitude_km: e.flyby_altitude_km,
        flyby_latitude_rad: e.flyby_latitude_deg.to_radians(),
        flyby_velocity_km_s: e.flyby_velocity_rtn_km_s,
        tli_from_flyby_s: e.tli.epoch_tdb_s - fre,
        eei_from_flyby_s: e.eei.epoch_tdb_s - fre,
        ends: [e.tli.altitude_km, e.tli.flight_path_deg, e.eei.altitude_km, e.eei.flight_path_deg],
        crtbp_total_dv_km_s: e.crtbp_total_dv_km_s,
    })
}

/// The parameters in `model`: the free-return parts dilated by k = r_EM(FRE)/r_EM(source)
/// (times × k^{3/2}, speeds × k^{−1/2}, the flyby radius × k; §2.1.1), the LOI-1…3 parts not
/// (§6.1.6.1), each burn and node turned by R(t) at its own epoch.
pub(super) fn carry(model: &EphemerisLoiModel, src: &InRtnAxes) -> Result<Parameters, LoiError> {
    let (k, time_ratio, speed_ratio) =
        dilation_ratios(model.free_return.earth_moon_distance_km() / src.earth_moon_distance_km);
    let t = &src.times_from_llo_s;
    let times_from_llo_s = [t[1] + (t[0] - t[1]) * time_ratio, t[1], t[2], t[3]];
    let loi0_from_fre_s = src.loi0_from_flyby_s * time_ratio;
    let llo_from_fre_s = loi0_from_fre_s - times_from_llo_s[0];
    let fre = model.free_return_epoch_s();
    let axes = |k: usize| model.moon_at(fre + llo_from_fre_s + times_from_llo_s[k]).map(|m| m.rtn_to_icrf);
    let mut dv_km_s = [Vector3::zeros(); 4];
    for (j, dv) in src.dv_km_s.iter().enumerate() {
        let scale = if j == 0 { speed_ratio } else { 1.0 };
        dv_km_s[j] = axes(j).map_err(evaluation)? * dv * scale;
    }
    let mut nodes = [State::zeros(); 2];
    for (j, node) in src.nodes.iter().enumerate() {
        let rot = axes(j + 1).map_err(evaluation)?;
        let (r, v) = (rot * node.fixed_rows::<3>(0), rot * node.fixed_rows::<3>(3));
        nodes[j] = State::new(r.x, r.y, r.z, v.x, v.y, v.z);
    }
    Ok(Parameters {
        loi0_from_fre_s,
        times_from_llo_s,
        dv_km_s,
        nodes,
        flyby_altitude_km: (src.moon_radius_km + src.flyby_altitude_km) * k - model.free_return.moon_radius_km,
        flyby_latitude_rad: src.flyby_latitude_rad,
        flyby_velocity_rtn_km_s: src.flyby_velocity_km_s * speed_ratio,
        tli_from_fre_s: src.tli_from_flyby_s * time_ratio,
        eei_from_fre_s: src.eei_from_flyby_s * time_ratio,
    })
}

/// The carried start's free return solved on its own first (Eqs. 3.21–3.22 in the ephemeris
/// model, as the DE421 free returns are): at the carried flyby (h, φ) and azimuth, the speed,
/// flight-path angle and the TLI and EEI times that put TLI and EEI at the source's altitudes
/// and flight-path angles. Flown 6–7 days in the real Sun and Moon, the carried free return
/// misses its Earth ends by up to 10⁵ km; closing that together with the LOI arcs let the
/// least-change step land in a short-free-return family at some epochs (1300 m/s against 950).
/// When the free return does not converge the carried start is kept.
pub(super) fn with_free_return_solved(
    model: &EphemerisLoiModel,
    mut start: Parameters,
    [h_tli, g_tli, h_eei, g_eei]: &[f64; 4],
    limits: FreeReturnLimits,
    control: &mut SolveControl<'_>,
) -> Parameters {
    use crate::mission::free_return::flyby::{EntryTarget, local_axes};
    use crate::mission::free_return::{DAY_S, FlybyGeometry, Passage};
    let m = &model.free_return;
    let rho = m.moon_radius_km + start.flyby_altitude_km;
    let (s, c) = start.flyby_latitude_rad.sin_cos();
    let (up, east, north) = local_axes(&Vector3::new(rho * c, 0.0, rho * s), Passage::Circumlunar);
    let v = start.flyby_velocity_rtn_km_s;
    let speed = v.norm();
    let geometry = FlybyGeometry {
        altitude_km: start.flyby_altitude_km,
        latitude_deg: start.flyby_latitude_rad.to_degrees(),
        azimuth_deg: v.dot(&east).atan2(v.dot(&north)).to_degrees(),
        flight_path_deg: (v.dot(&up) / speed).clamp(-1.0, 1.0).asin().to_degrees(),
        passage: Passage::Circumlunar,
    };
    let target = |h: f64, g: f64, (h_lo, h_hi): (f64, f64), (g_lo, g_hi): (f64, f64)| EntryTarget {
        altitude_km: h.clamp(h_lo, h_hi),
        flight_path_deg: g.clamp(g_lo, g_hi),
    };
    let tli = target(*h_tli, *g_tli, limits.tli_altitude_km, limits.tli_flight_path_deg);
    let eei = target(*h_eei, *g_eei, limits.eei_altitude_km, limits.eei_flight_path_deg);
    let guess = nalgebra::DVector::from_vec(vec![
        speed,
        start.eei_from_fre_s / DAY_S,
        start.tli_from_fre_s / DAY_S,
        geometry.flight_path_deg.to_radians(),
    ]);
    let corrector = crate::mission::free_return::symmetric::default_corrector();
    let Ok(fr) =
        crate::mission::free_return::general::solve_general(m, &geometry, &tli, &eei, &guess, &corrector, control)
    else {
        return start;
    };
    let (direction, _) = fr.geometry.velocity_direction(m.moon_radius_km);
    start.flyby_velocity_rtn_km_s = direction * fr.flyby_speed_km_s;
    start.tli_from_fre_s = fr.tli.time_from_flyby_s;
    start.eei_from_fre_s = fr.eei.time_from_flyby_s;
    start
}

/// The carried-over CRTBP optimum misses at the patch points (hundreds of km) and, flown 6–7
/// days from the flyby, at TLI and EEI (10⁴–10⁵ km): the least-change point that closes
/// E₁–E₃ and puts TLI and EEI back at the CRTBP optimum's altitudes and flight-path angles
/// (clamped into their ranges), so that the SQP starts feasible on the rows that were active.
pub(super) fn close_the_start(
    problem: &mut EphemerisLoiProblem<'_>,
    start: &Parameters,
    [h_tli, g_tli, h_eei, g_eei]: &[f64; 4],
    control: &mut SolveControl<'_>,
) -> Result<Parameters, LoiError> {
    let l = problem.free_return;
    let clamp = |v: f64, (lo, hi): (f64, f64)| v.clamp(lo, hi);
    let deg = std::f64::consts::PI / 180.0;
    let mut rows: Vec<(usize, f64)> = (0..INEQUALITY_ROW).map(|i| (i, 0.0)).collect();
    rows.extend([
        (TLI_ALTITUDE_ROW, clamp(*h_tli, l.tli_altitude_km) / problem.row_scale(TLI_ALTITUDE_ROW)),
        (TLI_FLIGHT_PATH_ROW, clamp(*g_tli, l.tli_flight_path_deg) * deg),
        (EEI_ALTITUDE_ROW, clamp(*h_eei, l.eei_altitude_km) / problem.row_scale(EEI_ALTITUDE_ROW)),
        (EEI_FLIGHT_PATH_ROW, clamp(*g_eei, l.eei_flight_path_deg) * deg),
    ]);
    let x = restore_rows(problem, problem.pack(start), &rows, control)?;
    Ok(problem.unpack(&x))
}

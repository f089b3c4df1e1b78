//! The optimal impulsive LOI from a free return in the DE421 model (seed-001 §6.1): Earth,
//! Moon and Sun point masses (Eq. 2.18), optionally Earth J2 (Eq. 2.24) and solar radiation
//! pressure (Eq. 2.25); the LOI arcs Moon-centred and the free return Earth-centred, ICRF
//! ("J2000") axes; the flyby pinned to the far side of the vertical plane at the free-return
//! epoch (FRE); the LLO fixed in the rtn axes of its epoch t₄, which is free.
//!
//! The start is a CRTBP optimum from a general free return (§6.1.2) carried through the rtn
//! axes: the free-return parts dilated by r_EM(FRE)/r_EM(CRTBP) (§2.1.1), the LOI-1…3 parts
//! not (§6.1.6.1), each burn and node turned by R(t) at its own epoch. The NLP is
//! [`problem`]'s multiple shooting with the solver and retries of the CRTBP LOI
//! ([`super::LoiSolveOptions`]). Every optimum is re-flown forward from TLI through all four
//! burns to the LLO epoch, and from TLI to EEI, in the same model.
//!
//! Readings (docs/seed-notes.md): epochs are TDB (A10), radii the Table 2.1 means (A11), the
//! flyby velocity is the one seen in the rotating rtn axes (A16), the LLO's velocity is
//! rotated into rtn without a transport term (§6.1.4, Eqs. 6.9–6.13), flight-path angles use
//! the Earth-centred inertial velocity.

mod epochs;
mod finite;
mod problem;
mod start;
mod steered;
#[cfg(test)]
mod tests;

use super::optimize::problem::{
    EEI_ALTITUDE_ROW, EEI_FLIGHT_PATH_ROW, INEQUALITY_ROW, PERILUNE_ROW, ROUND_TRIP_ROW, SPEED_UNIT_KM_S, State,
    TLI_ALTITUDE_ROW, TLI_FLIGHT_PATH_ROW, with_burn,
};
use super::optimize::{LOI_INEQUALITIES, loi_row_slack, run_nlp, with_retries};
use super::{FreeReturnLimits, InequalityReport, LoiError, LoiLimits, LoiSolveOptions, LunarOrbit, OptimalLoi};
use crate::astro::EpochTdb;
use crate::astro::ephemeris::Ephemeris;
use crate::astro::forces::{Centre, EphemerisGravity, SolarRadiationPressure, ZonalHarmonics};
use crate::astro::frames::{rtn_angular_velocity, rtn_to_icrf};
use crate::mission::free_return::CrtbpModel;
use crate::mission::free_return::ephemeris::EphemerisModel;
use crate::propagate::propagate_state;
use crate::solve::EvaluationError;
use crate::solve::SolveControl;
use crate::solve::nlp::{NlpSolution, NlpTermination};
pub use epochs::{SweptEpoch, epoch_sweep};
pub use finite::{FiniteBurnConversion, FiniteLoi, convert_to_finite_burns};
use nalgebra::Vector3;
pub use problem::LoiObjective;
use problem::{EphemerisLoiProblem, FLYBY_PERIAPSIS_ROW, MoonAt, Parameters};
use serde::Serialize;
use start::{InRtnAxes, carry, close_the_start, from_crtbp, from_ephemeris, with_free_return_solved};
use std::sync::Arc;
pub use steered::{LunarBurns, SteeredLoi, optimize_finite_burns};

/// Half-width of the central difference of the ephemeris velocity that gives the Moon's
/// acceleration (the seed does the same, §6.1.4).
const MOON_ACCELERATION_STEP_S: f64 = 60.0;

/// The forces beyond the three point masses (§6.1.6.2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ExtraForces {
    /// Earth J2 = 0.001082636 (Eq. 2.24).
    pub earth_j2: bool,
    /// Constant-pressure SRP, no shadow (Eq. 2.25).
    pub srp: Option<SolarRadiationPressure>,
}

impl ExtraForces {
    /// The seed's §6.1.6.2 case: J2 and SRP with A = 80 m², c_R = 0.9, m = 20000 kg.
    pub fn seed_j2_and_srp() -> Self {
        Self { earth_j2: true, srp: Some(SolarRadiationPressure::seed001_example()) }
    }
}

/// The ephemeris model of the LOI: the free return's (Earth-centred, flyby at the FRE) and the
/// same forces Moon-centred.
#[derive(Clone)]
pub struct EphemerisLoiModel {
    pub free_return: EphemerisModel,
    pub moon_centred: EphemerisGravity,
    pub forces: ExtraForces,
}

impl EphemerisLoiModel {
    pub fn new(
        ephemeris: Arc<dyn Ephemeris>,
        free_return_epoch: EpochTdb,
        forces: ExtraForces,
    ) -> Result<Self, LoiError> {
        let mut free_return = EphemerisModel::new(ephemeris, free_return_epoch)?;
        let mut earth = free_return.dynamics.clone();
        if forces.earth_j2 {
            earth = earth.with_earth_zonal(ZonalHarmonics::earth_j2_seed001());
        }
        if let Some(srp) = forces.srp {
            earth = earth.with_srp(srp);
        }
        free_return.dynamics = earth.clone();
        Ok(Self { free_return, moon_centred: earth.with_centre(Centre::Moon), forces })
    }

    pub fn free_return_epoch_s(&self) -> f64 {
        self.free_return.free_return_epoch.tdb_seconds()
    }

    fn ephemeris(&self) -> &dyn Ephemeris {
        self.moon_centred.ephemeris.as_ref()
    }

    /// The geocentric Moon and the rtn axes at `t_s` (TDB seconds past J2000).
    fn moon_at(&self, t_s: f64) -> Result<MoonAt, EvaluationError> {
        let at = |t: f64| {
            let epoch = EpochTdb::from_tdb_seconds(t).map_err(|e| EvaluationError::Fatal(e.to_string()))?;
            self.ephemeris().geocentric_moon_state(epoch).map_err(|e| EvaluationError::Fatal(e.to_string()))
        };
        let moon = at(t_s)?;
        let (before, after) = (at(t_s - MOON_ACCELERATION_STEP_S)?, at(t_s + MOON_ACCELERATION_STEP_S)?);
        let accel = (after.velocity_km_s - before.velocity_km_s) / (2.0 * MOON_ACCELERATION_STEP_S);
        let v = moon.velocity_km_s;
        Ok(MoonAt {
            state: moon.to_vector6(),
            rate: State::new(v.x, v.y, v.z, accel.x, accel.y, accel.z),
            rtn_to_icrf: rtn_to_icrf(&moon),
            omega_rad_s: rtn_angular_velocity(&moon, &accel),
        })
    }
}

/// What an ephemeris LOI is held to and what it minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EphemerisGoal {
    /// Eq. 6.4's LOI rows (t_MIN, t_MAX, h_MIN).
    pub limits: LoiLimits,
    /// Eq. 6.4's free-return rows (TLI and EEI ranges, T_MAX).
    pub free_return: FreeReturnLimits,
    pub objective: LoiObjective,
}

/// One burn of an ephemeris LOI.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EphemerisLoiBurn {
    pub label: &'static str,
    /// TDB seconds past J2000.
    pub epoch_tdb_s: f64,
    pub time_from_llo_epoch_s: f64,
    /// ICRF.
    pub dv_km_s: Vector3<f64>,
    /// Moon-centred ICRF position at the burn.
    pub position_km: Vector3<f64>,
    /// Moon-centred ICRF state just before the burn.
    pub state_before: State,
}

/// An Earth end of the free return (TLI or EEI), Earth-centred ICRF.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EarthEnd {
    pub epoch_tdb_s: f64,
    pub state: State,
    pub altitude_km: f64,
    pub flight_path_deg: f64,
}

/// The checks of one forward flight in the same model: TLI → LOI-0 … LOI-3 → LLO epoch, and
/// TLI → EEI with no burn.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EphemerisRecheck {
    pub forward_llo_miss_km: f64,
    pub forward_llo_miss_km_s: f64,
    pub forward_llo_altitude_km: f64,
    /// To the Earth–Moon plane (the rtn axes at the LLO epoch).
    pub forward_llo_inclination_deg: f64,
    pub forward_eei_altitude_km: f64,
    pub forward_eei_flight_path_deg: f64,
}

/// The optimal ephemeris LOI and how it was found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EphemerisLoi {
    pub llo: LunarOrbit,
    pub forces: ExtraForces,
    pub objective: LoiObjective,
    pub free_return_epoch_tdb_s: f64,
    /// t₄: the LLO's ascending-node passage.
    pub llo_epoch_tdb_s: f64,
    pub burns: [EphemerisLoiBurn; 4],
    /// Σ|Δvᵢ| (Eq. 6.1).
    pub total_dv_km_s: f64,
    /// The CRTBP optimum it started from, directly or through the warm starts before it
    /// (§6.1.5 compares the two: 1.56 m/s apart on average).
    pub crtbp_total_dv_km_s: f64,
    pub tli_to_llo_epoch_s: f64,
    pub incoming_perilune_altitude_km: f64,
    pub flyby_altitude_km: f64,
    /// Out of the Earth–Moon plane, on the vertical plane at the FRE.
    pub flyby_latitude_deg: f64,
    /// Seen in the rtn axes.
    pub flyby_velocity_rtn_km_s: Vector3<f64>,
    /// h_FR: the flyby's osculating lunar periapsis altitude.
    pub flyby_periapsis_altitude_km: f64,
    pub tli: EarthEnd,
    pub eei: EarthEnd,
    pub inequalities: Vec<InequalityReport>,
    /// Largest continuity defect at the start (the CRTBP optimum carried over; §6.1.2's
    /// patch-point error, Fig. 6.1) and at the optimum.
    pub start_defect_km: f64,
    pub continuity_defect_km: f64,
    pub continuity_defect_km_s: f64,
    pub recheck: EphemerisRecheck,
    /// The multiple-shooting nodes x₁⁻, x₂⁻ (Moon-centred ICRF).
    pub nodes: [State; 2],
    pub termination: NlpTermination,
    pub stationarity: f64,
    pub iterations: usize,
    pub function_evaluations: usize,
    pub derivative_evaluations: usize,
}

/// x₄^rtn: the LLO at its ascending node, Moon-centred, rtn axes, its circular speed inertial.
fn llo_rtn_state(model: &EphemerisLoiModel, llo: &LunarOrbit) -> State {
    let (mu, radius) = (model.moon_centred.gm_moon_km3_s2, model.free_return.moon_radius_km);
    let r = llo.radius_km(radius) * llo.ascending_node();
    let v = llo.circular_speed_km_s(mu, radius) * llo.normal().cross(&llo.ascending_node());
    State::new(r.x, r.y, r.z, v.x, v.y, v.z)
}

fn evaluation(e: EvaluationError) -> LoiError {
    LoiError::Geometry(e.to_string())
}

/// The optimal impulsive LOI into `crtbp_optimum`'s LLO in the ephemeris model, started from
/// that CRTBP optimum (which must come from a general free return).
pub fn optimize_ephemeris_loi(
    model: &EphemerisLoiModel,
    crtbp: &CrtbpModel,
    crtbp_optimum: &OptimalLoi,
    goal: EphemerisGoal,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<EphemerisLoi, LoiError> {
    let source = from_crtbp(crtbp, crtbp_optimum)?;
    solve_from(model, &source, &crtbp_optimum.plan.llo, goal, options, control)
}

/// [`optimize_ephemeris_loi`] into `llo` in `model`, started from an ephemeris optimum solved
/// in `previous_model` (another free-return epoch, other forces, a neighbouring LLO): the
/// warm start of epoch continuation and of scans.
#[allow(clippy::too_many_arguments)]
pub fn optimize_ephemeris_loi_from(
    model: &EphemerisLoiModel,
    previous_model: &EphemerisLoiModel,
    previous: &EphemerisLoi,
    llo: &LunarOrbit,
    goal: EphemerisGoal,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<EphemerisLoi, LoiError> {
    let source = from_ephemeris(previous_model, previous)?;
    solve_from(model, &source, llo, goal, options, control)
}

fn solve_from(
    model: &EphemerisLoiModel,
    source: &InRtnAxes,
    llo: &LunarOrbit,
    goal: EphemerisGoal,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<EphemerisLoi, LoiError> {
    llo.validate()?;
    let llo = *llo;
    let start = with_free_return_solved(model, carry(model, source)?, &source.ends, goal.free_return, control);
    let mut problem = EphemerisLoiProblem {
        model,
        objective: goal.objective,
        llo_rtn: llo_rtn_state(model, &llo),
        limits: goal.limits,
        free_return: goal.free_return,
        flight: None,
    };
    let start_defect_km = continuity_defect(&mut problem, &start, false)?;
    let start = match close_the_start(&mut problem, &start, &source.ends, control) {
        Ok(closed) => closed,
        // The solver starts from the unclosed point instead (slower: measured 357 iterations
        // at the seed's case against none from the closed one).
        Err(_) if !control.is_canceled() => start,
        Err(e) => return Err(e),
    };
    let report = (start_defect_km, source.crtbp_total_dv_km_s);
    with_retries(start, options, control, |p, o, c| {
        let x0 = problem.pack(&p);
        let bounds = problem.bounds();
        match run_nlp(&mut problem, x0, &bounds, o, c) {
            Ok(solution) => finish(&mut problem, llo, report, solution).map_err(|e| (e, None)),
            Err((e, near)) => Err((e, near.map(|x| problem.unpack(&x)))),
        }
    })
}

/// The largest position (or velocity) continuity defect at `p`.
fn continuity_defect(problem: &mut EphemerisLoiProblem<'_>, p: &Parameters, velocity: bool) -> Result<f64, LoiError> {
    use crate::solve::nlp::NlpProblem;
    let x = problem.pack(p);
    let mut c = vec![0.0; problem.m()];
    problem.evaluate(&x, &mut c).map_err(evaluation)?;
    Ok((0..INEQUALITY_ROW)
        .filter(|i| (i % 6 >= 3) == velocity)
        .map(|i| (c[i] * problem.row_scale(i)).abs())
        .fold(0.0, f64::max))
}

/// A forward flight: the Moon-centred ICRF state at the LLO epoch and, when asked for, the
/// path sampled (epoch TDB s, Earth-centred ICRF state, leg: "free return", "LOI-0 → LOI-1", …,
/// "LOI-3 → LLO epoch").
pub struct EphemerisFlight {
    pub llo_epoch_state: State,
    pub samples: Vec<(f64, State, &'static str)>,
}

/// Flies TLI → LOI-0 (Earth-centred), then the four burns and arcs to the LLO epoch
/// (Moon-centred). `burns` are (epoch, ΔV ICRF).
pub fn fly_forward_ephemeris(
    model: &EphemerisLoiModel,
    tli: &EarthEnd,
    burns: &[(f64, Vector3<f64>); 4],
    llo_epoch_tdb_s: f64,
    sample_step_s: Option<f64>,
) -> Result<EphemerisFlight, LoiError> {
    const LEGS: [&str; 5] = ["free return", "LOI-0 → LOI-1", "LOI-1 → LOI-2", "LOI-2 → LOI-3", "LOI-3 → LLO epoch"];
    let options = &model.free_return.integrator;
    let mut samples = Vec::new();
    let mut leg = |dynamics: &dyn crate::astro::forces::Dynamics,
                   from: &State,
                   t0: f64,
                   t1: f64,
                   name: &'static str,
                   moon_centred: bool|
     -> Result<State, LoiError> {
        let Some(step) = sample_step_s.filter(|s| *s > 0.0) else {
            return Ok(propagate_state(dynamics, t0, from, t1, options, &mut [])?.y);
        };
        let (sol, trajectory) = crate::propagate::propagate_state_recorded(dynamics, t0, from, t1, options, &mut [])?;
        let n = ((t1 - t0) / step).ceil() as usize;
        for i in 0..=n {
            let t = (t0 + i as f64 * step).min(t1);
            let Some(x) = trajectory.at(t) else { continue };
            let offset = if moon_centred { model.moon_at(t).map_err(evaluation)?.state } else { State::zeros() };
            samples.push((t, x + offset, name));
        }
        Ok(sol.y)
    };
    let at_loi0 = leg(&model.free_return.dynamics, &tli.state, tli.epoch_tdb_s, burns[0].0, LEGS[0], false)?;
    let moon = model.moon_at(burns[0].0).map_err(evaluation)?;
    let mut y = at_loi0 - moon.state;
    for k in 0..4 {
        y = with_burn(&y, &burns[k].1);
        let end = if k < 3 { burns[k + 1].0 } else { llo_epoch_tdb_s };
        y = leg(&model.moon_centred, &y, burns[k].0, end, LEGS[k + 1], true)?;
    }
    Ok(EphemerisFlight { llo_epoch_state: y, samples })
}

fn finish(
    problem: &mut EphemerisLoiProblem<'_>,
    llo: LunarOrbit,
    (start_defect_km, crtbp_total_dv_km_s): (f64, f64),
    s: NlpSolution,
) -> Result<EphemerisLoi, LoiError> {
    use crate::solve::nlp::NlpProblem;
    let model = problem.model;
    let p = problem.unpack(&s.x);
    let mut c = vec![0.0; problem.m()];
    problem.evaluate(&s.x, &mut c).map_err(|e| LoiError::Geometry(format!("the optimum cannot be re-flown: {e}")))?;
    let physical: Vec<f64> = c.iter().enumerate().map(|(i, v)| v * problem.row_scale(i)).collect();
    let bounds = problem.bounds();
    let Some(flight) = problem.flight.as_ref() else { unreachable!("evaluated above") };
    let fre = model.free_return_epoch_s();
    let labels = ["LOI-0", "LOI-1", "LOI-2", "LOI-3"];
    let burns: [EphemerisLoiBurn; 4] = std::array::from_fn(|k| {
        let start = flight.loi[k].start;
        let mut state_before = start;
        for i in 0..3 {
            state_before[3 + i] -= p.dv_km_s[k][i];
        }
        EphemerisLoiBurn {
            state_before,
            label: labels[k],
            epoch_tdb_s: fre + p.burn_from_fre_s(k),
            time_from_llo_epoch_s: p.times_from_llo_s[k],
            dv_km_s: p.dv_km_s[k],
            position_km: Vector3::new(start[0], start[1], start[2]),
        }
    });
    // Each row's report: its value, the bound it is held to, and the multiplier in km/s of cost
    // per unit of the row (≥ 0 at a KKT point for a "≥" row; for a range, positive at the
    // lower bound and negative at the upper one).
    let report = |name: &'static str, unit: &'static str, row: usize, value: f64, upper_form: bool| {
        let per_unit = if unit == "deg" { std::f64::consts::PI / 180.0 } else { 1.0 };
        let mu = s.constraint_multipliers.get(row).copied().unwrap_or(0.0) * SPEED_UNIT_KM_S / problem.row_scale(row)
            * per_unit;
        let scale = problem.row_scale(row);
        let (lo, hi) = (bounds.constraint_lower[row] * scale, bounds.constraint_upper[row] * scale);
        let at_bound = (physical[row] - lo).abs().min((hi - physical[row]).abs()) <= 1e-4 * scale;
        InequalityReport {
            name,
            value,
            unit,
            active: at_bound && mu != 0.0,
            multiplier: if upper_form { -mu } else { mu },
        }
    };
    let l = problem.limits;
    let mut inequalities: Vec<InequalityReport> = LOI_INEQUALITIES
        .iter()
        .enumerate()
        .map(|(k, &(name, unit))| {
            let row = INEQUALITY_ROW + k;
            let value = loi_row_slack(k, physical[row], &l);
            report(name, unit, row, value, k == 5)
        })
        .collect();
    let (tli, eei) = (problem.earth_end(&flight.tli.end), problem.earth_end(&flight.eei.end));
    let round_trip_slack = problem.free_return.max_round_trip_s - physical[ROUND_TRIP_ROW];
    let periapsis = physical[FLYBY_PERIAPSIS_ROW];
    inequalities.extend([
        report("T_MAX − (t_EEI − t_TLI) ≥ 0", "s", ROUND_TRIP_ROW, round_trip_slack, true),
        report("h_FR − h_MIN ≥ 0", "km", FLYBY_PERIAPSIS_ROW, periapsis - l.min_perilune_altitude_km, false),
        report("h_TLI range", "km", TLI_ALTITUDE_ROW, tli.altitude_km, false),
        report("γ_TLI range", "deg", TLI_FLIGHT_PATH_ROW, tli.flight_path_rad.to_degrees(), false),
        report("h_EEI range", "km", EEI_ALTITUDE_ROW, eei.altitude_km, false),
        report("γ_EEI range", "deg", EEI_FLIGHT_PATH_ROW, eei.flight_path_rad.to_degrees(), false),
    ]);
    let end = |arc_end: &State, epoch_tdb_s: f64, e: crate::mission::free_return::flyby::EndConditions| EarthEnd {
        epoch_tdb_s,
        state: *arc_end,
        altitude_km: e.altitude_km,
        flight_path_deg: e.flight_path_rad.to_degrees(),
    };
    let tli_end = end(&flight.tli.end, fre + p.tli_from_fre_s, tli);
    let eei_end = end(&flight.eei.end, fre + p.eei_from_fre_s, eei);
    let llo_epoch_tdb_s = fre + p.llo_from_fre_s();
    let (llo_state, nodes) = (flight.llo, p.nodes);
    let recheck = recheck(model, &tli_end, &eei_end, &burns, llo_epoch_tdb_s, &llo_state)?;
    let defect =
        |velocity: bool| (0..18).filter(|i| (i % 6 >= 3) == velocity).map(|i| physical[i].abs()).fold(0.0, f64::max);
    Ok(EphemerisLoi {
        llo,
        forces: model.forces,
        objective: problem.objective,
        free_return_epoch_tdb_s: fre,
        llo_epoch_tdb_s,
        total_dv_km_s: p.dv_km_s.iter().map(|v| v.norm()).sum(),
        crtbp_total_dv_km_s,
        tli_to_llo_epoch_s: physical[super::optimize::problem::TLI_TO_LLO_ROW],
        incoming_perilune_altitude_km: physical[PERILUNE_ROW],
        burns,
        flyby_altitude_km: p.flyby_altitude_km,
        flyby_latitude_deg: p.flyby_latitude_rad.to_degrees(),
        flyby_velocity_rtn_km_s: p.flyby_velocity_rtn_km_s,
        flyby_periapsis_altitude_km: periapsis,
        tli: tli_end,
        eei: eei_end,
        inequalities,
        start_defect_km,
        continuity_defect_km: defect(false),
        continuity_defect_km_s: defect(true),
        recheck,
        nodes,
        termination: s.termination,
        stationarity: s.stationarity,
        iterations: s.iterations,
        function_evaluations: s.function_evaluations,
        derivative_evaluations: s.derivative_evaluations,
    })
}

fn recheck(
    model: &EphemerisLoiModel,
    tli: &EarthEnd,
    eei: &EarthEnd,
    burns: &[EphemerisLoiBurn; 4],
    llo_epoch_tdb_s: f64,
    llo_state: &State,
) -> Result<EphemerisRecheck, LoiError> {
    let plan: [(f64, Vector3<f64>); 4] = std::array::from_fn(|k| (burns[k].epoch_tdb_s, burns[k].dv_km_s));
    let arrived = fly_forward_ephemeris(model, tli, &plan, llo_epoch_tdb_s, None)?.llo_epoch_state;
    arrival_recheck(model, tli, eei, llo_epoch_tdb_s, llo_state, &arrived)
}

/// The re-check of a forward flight that `arrived` at the LLO epoch, and of TLI → EEI.
fn arrival_recheck(
    model: &EphemerisLoiModel,
    tli: &EarthEnd,
    eei: &EarthEnd,
    llo_epoch_tdb_s: f64,
    llo_state: &State,
    arrived: &State,
) -> Result<EphemerisRecheck, LoiError> {
    let miss = arrived - llo_state;
    let axes = model.moon_at(llo_epoch_tdb_s).map_err(evaluation)?.rtn_to_icrf;
    let (r, v) = (Vector3::new(arrived[0], arrived[1], arrived[2]), Vector3::new(arrived[3], arrived[4], arrived[5]));
    let normal_rtn = axes.transpose() * r.cross(&v).normalize();
    let returned = propagate_state(
        &model.free_return.dynamics,
        tli.epoch_tdb_s,
        &tli.state,
        eei.epoch_tdb_s,
        &model.free_return.integrator,
        &mut [],
    )?;
    let e = crate::mission::free_return::flyby::end_conditions(
        &Vector3::new(returned.y[0], returned.y[1], returned.y[2]),
        &Vector3::new(returned.y[3], returned.y[4], returned.y[5]),
        model.free_return.earth_radius_km,
    );
    Ok(EphemerisRecheck {
        forward_llo_miss_km: miss.fixed_rows::<3>(0).norm(),
        forward_llo_miss_km_s: miss.fixed_rows::<3>(3).norm(),
        forward_llo_altitude_km: r.norm() - model.free_return.moon_radius_km,
        forward_llo_inclination_deg: normal_rtn.z.clamp(-1.0, 1.0).acos().to_degrees(),
        forward_eei_altitude_km: e.altitude_km,
        forward_eei_flight_path_deg: e.flight_path_rad.to_degrees(),
    })
}

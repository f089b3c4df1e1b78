//! The optimal linearly steered finite-burn LOI in the ephemeris model (seed-001 §6.2.2–6.2.5):
//! minimum propellant m₀ − m_f with constant-thrust burns whose direction turns at constant
//! rates in right ascension and declination (Eqs. 6.35–6.37), into the same LLO with the same
//! free-return and timing constraints as the impulsive optimum (Eq. 6.4, h_LOI before the first
//! lunar burn).
//!
//! It starts from an impulsive optimum converted to finite burns (§6.2.1, [`super::finite`]).
//! [`LunarBurns::One`] is §6.2.5's one-burn insertion: the optimiser can shorten a burn to
//! nothing but not remove one, so a three-burn run that tends to a single insertion stops in a
//! local minimum (the seed: 7111 kg against 7047 kg with LOI-1 and LOI-2 removed). Here the
//! lunar impulses are summed into one at the largest of them before the conversion.
//!
//! Every optimum is re-flown forward from TLI through all burns, without the nodes, to the LLO
//! epoch, and from TLI to EEI.

mod derivatives;
mod problem;
#[cfg(test)]
mod tests;

use super::finite::{check_engine, convert_burns};
use super::{EarthEnd, EphemerisGoal, EphemerisLoi, EphemerisLoiBurn, EphemerisLoiModel, EphemerisRecheck};
use super::{evaluation, llo_rtn_state};
use crate::astro::EpochTdb;
use crate::astro::forces::Centre;
use crate::astro::frames::Frame;
use crate::mission::burn::{Engine, FiniteBurn};
use crate::mission::loi::optimize::problem::State;
use crate::mission::loi::optimize::{restore_rows, run_nlp};
use crate::mission::loi::{LoiError, LoiSolveOptions};
use crate::propagate::propagate_state;
use crate::solve::SolveControl;
use crate::solve::nlp::{NlpError, NlpSolution, NlpTermination};
use problem::{BurnVariables, SteeredParameters, SteeredProblem};
use serde::Serialize;

/// The solver's feasibility, in the problem's units (10³ km, 0.1 km/s): 1 m and 0.1 mm/s. The
/// adaptive coasts' step choices put centimetre-level noise into a flight, and the SQP's line
/// search stalls at violations of 5 × 10⁻⁷ (three lunar burns) with stationarity 1.7 × 10⁻⁴
/// (one): the impulsive problem's 10⁻⁷ and 10⁻⁴ are not reached (measured 2026-12-17).
const FEASIBILITY_TOLERANCE: f64 = 1.0e-6;
/// Stationarity accepted where the line search can go no further (the impulsive: 10⁻⁴).
const ACCEPTABLE_STATIONARITY: f64 = 1.0e-2;

/// Which lunar burns the finite LOI flies after LOI-0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LunarBurns {
    /// LOI-1, LOI-2 and LOI-3 (§6.2.2).
    #[default]
    Three,
    /// LOI-3 alone (§6.2.5).
    One,
}

impl LunarBurns {
    /// How many lunar burns follow LOI-0.
    pub fn count(self) -> usize {
        match self {
            LunarBurns::Three => 3,
            LunarBurns::One => 1,
        }
    }
}

/// The optimal steered LOI and how it was found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SteeredLoi {
    pub lunar_burns: LunarBurns,
    /// LOI-0, then the lunar burns, Moon-centred, steering in ICRF axes.
    pub burns: Vec<FiniteBurn>,
    /// The trajectory at each burn's start, Moon-centred ICRF (km, km/s), as the optimum flies
    /// it (LOI-0's on the free return; a lunar burn's where its node is met).
    pub burn_start_states: Vec<State>,
    pub delivered_mass_kg: f64,
    /// m₀ − m_f: the cost.
    pub propellant_kg: f64,
    /// The §6.2.1 conversion it started from.
    pub converted_propellant_kg: f64,
    /// m_f (e^{ΣΔv/c} − 1) for the impulsive optimum's Σ|Δv|.
    pub rocket_equation_propellant_kg: f64,
    /// (propellant − rocket equation) / rocket equation (the seed: 0 to 1.04 %).
    pub excess_over_rocket_equation_percent: f64,
    pub impulsive_total_dv_km_s: f64,
    /// t₄, the LLO's ascending-node passage.
    pub llo_epoch_tdb_s: f64,
    /// h_LOI: the osculating perilune altitude at the first lunar burn's start.
    pub incoming_perilune_altitude_km: f64,
    pub tli: EarthEnd,
    pub eei: EarthEnd,
    pub tli_to_llo_epoch_s: f64,
    /// t_R − t_TLI.
    pub on_free_return_s: f64,
    pub flyby_altitude_km: f64,
    pub flyby_latitude_deg: f64,
    pub continuity_defect_km: f64,
    pub continuity_defect_km_s: f64,
    pub recheck: EphemerisRecheck,
    pub termination: NlpTermination,
    pub stationarity: f64,
    /// Of the last SQP run.
    pub iterations: usize,
    /// SQP runs: the first, its restarts from where it stopped near feasibility, the careful
    /// retry's.
    pub solver_runs: usize,
    /// Every flight and Jacobian of the problem, all runs and the restoration included.
    pub function_evaluations: usize,
    pub derivative_evaluations: usize,
}

impl SteeredLoi {
    pub fn longest_burn_s(&self) -> f64 {
        self.burns.iter().map(|b| b.duration_s).fold(0.0, f64::max)
    }
}

/// The impulses the conversion starts from: all four, or LOI-0 and one lunar burn at the
/// largest lunar impulse's epoch carrying their sum.
fn impulses(impulsive: &EphemerisLoi, lunar: LunarBurns) -> Vec<EphemerisLoiBurn> {
    match lunar {
        LunarBurns::Three => impulsive.burns.to_vec(),
        LunarBurns::One => {
            let lunar = &impulsive.burns[1..];
            let mut largest = lunar[0].clone();
            for b in lunar {
                if b.dv_km_s.norm() > largest.dv_km_s.norm() {
                    largest = b.clone();
                }
            }
            largest.dv_km_s = lunar.iter().map(|b| b.dv_km_s).sum();
            largest.label = "LOI-3";
            vec![impulsive.burns[0].clone(), largest]
        }
    }
}

/// The optimal steered LOI into `impulsive`'s LLO, started from `impulsive` (an ephemeris
/// optimum in `model`) converted to finite burns of `engine` with `delivered_mass_kg` in the LLO.
#[allow(clippy::too_many_arguments)]
pub fn optimize_finite_burns(
    model: &EphemerisLoiModel,
    impulsive: &EphemerisLoi,
    lunar: LunarBurns,
    engine: Engine,
    delivered_mass_kg: f64,
    goal: EphemerisGoal,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<SteeredLoi, LoiError> {
    let (mut problem, x0, converted_propellant_kg) =
        set_up(model, impulsive, lunar, engine, delivered_mass_kg, goal, control)?;
    let solution = solve(&mut problem, x0, options, control)?;
    finish(&mut problem, lunar, impulsive, converted_propellant_kg, solution)
}

/// Restarts from where the SQP stopped, with a fresh Hessian, while it stops this close to
/// feasible and below the start (the quasi-Newton Hessian of a problem whose cost is linear goes bad; the point
/// has not). Measured at (225°, 120°) from the library tests' start: "Hessian not positive
/// definite" at violations of 1.5–1.7 × 10⁻³.
const RESTART_VIOLATION: f64 = 1.0e-2;
const RESTARTS: usize = 10;

/// The SQP from `x0`, restarted as above; then, if `options` say so, the careful way from
/// `x0` (continuity closed first, a shorter first step and a violation limit). The start is
/// feasible to a centimetre (the conversion's fit), so a run that ends above it is refused
/// ([`LoiError::AboveStart`]; measured in a 90° scan at (270°, 180°): 13107.9 kg against the
/// conversion's 6352.0 kg).
fn solve(
    problem: &mut SteeredProblem<'_>,
    x0: Vec<f64>,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<NlpSolution, LoiError> {
    let bounds = problem.bounds();
    let start_kg = problem.propellant_kg(&problem.unpack(&x0));
    let tolerances = |mut o: LoiSolveOptions| {
        o.restore_continuity_first = false;
        o.nlp.feasibility_tolerance = FEASIBILITY_TOLERANCE;
        o.nlp.acceptable_optimality_tolerance = ACCEPTABLE_STATIONARITY;
        o
    };
    // A run that ends above the start is a stationary point of something else, and a point
    // above it is no place to restart from.
    let above = |problem: &SteeredProblem<'_>, x: &[f64]| problem.propellant_kg(&problem.unpack(x)) > start_kg;
    let restarted =
        |problem: &mut SteeredProblem<'_>, mut x: Vec<f64>, o: &LoiSolveOptions, control: &mut SolveControl<'_>| {
            for _ in 0..=RESTARTS {
                problem.solver_runs += 1;
                match run_nlp(problem, x, &bounds, o, control) {
                    Err((LoiError::NotOptimal(NlpError::Stopped { last_point: Some(last), max_violation, .. }), _))
                        if max_violation <= RESTART_VIOLATION && !control.is_canceled() && !above(problem, &last) =>
                    {
                        x = last;
                    }
                    Ok(s) if above(problem, &s.x) => {
                        let propellant_kg = problem.propellant_kg(&problem.unpack(&s.x));
                        return Err(LoiError::AboveStart { propellant_kg, start_propellant_kg: start_kg });
                    }
                    done => return done.map_err(|(e, _)| e),
                }
            }
            Err(LoiError::NotOptimal(NlpError::Stopped {
                reason: format!("{RESTARTS} restarts from near-feasible points did not converge"),
                last_point: None,
                max_violation: f64::NAN,
            }))
        };
    match restarted(problem, x0.clone(), &tolerances(options.clone()), control) {
        Ok(s) => Ok(s),
        Err(e) if matches!(e, LoiError::NotOptimal(NlpError::Canceled)) || !options.retry_carefully => Err(e),
        Err(_) if control.is_canceled() => Err(LoiError::NotOptimal(NlpError::Canceled)),
        Err(_) => {
            let rows: Vec<(usize, f64)> = (0..problem.inequality_row()).map(|i| (i, 0.0)).collect();
            // Restoration to 10⁻⁷ can stall at the flights' noise floor; the careful solve then
            // starts where it was.
            let closed = match restore_rows(problem, x0.clone(), &rows, control) {
                Ok(closed) => closed,
                Err(_) if !control.is_canceled() => x0,
                Err(e) => return Err(e),
            };
            restarted(problem, closed, &tolerances(options.careful()), control)
        }
    }
}

/// The problem and its start: `impulsive` converted (§6.2.1), with the propellant of the
/// conversion.
fn set_up<'a>(
    model: &'a EphemerisLoiModel,
    impulsive: &EphemerisLoi,
    lunar: LunarBurns,
    engine: Engine,
    delivered_mass_kg: f64,
    goal: EphemerisGoal,
    control: &mut SolveControl<'_>,
) -> Result<(SteeredProblem<'a>, Vec<f64>, f64), LoiError> {
    check_engine(engine, delivered_mass_kg)?;
    let impulses = impulses(impulsive, lunar);
    let converted = convert_burns(model, &impulses, impulsive.total_dv_km_s, engine, delivered_mass_kg, control)?;
    let fre = model.free_return_epoch_s();
    let llo_epoch = impulsive.llo_epoch_tdb_s;
    // A node is the pre-burn trajectory at its burn's start, where the conversion met it.
    let mut nodes = Vec::new();
    for (b, c) in impulses.iter().zip(&converted.burns).skip(1) {
        let start_s = c.burn.start_epoch.tdb_seconds();
        nodes.push(
            super::finite::fly(&model.moon_centred, &b.state_before, b.epoch_tdb_s, start_s).map_err(evaluation)?,
        );
    }
    let start = SteeredParameters {
        loi0_from_fre_s: converted.burns[0].burn.start_epoch.tdb_seconds() - fre,
        burns: converted
            .burns
            .iter()
            .map(|c| BurnVariables {
                start_from_llo_s: c.burn.start_epoch.tdb_seconds() - llo_epoch,
                duration_s: c.burn.duration_s,
                steering: c.burn.steering,
            })
            .collect(),
        nodes,
        flyby_altitude_km: impulsive.flyby_altitude_km,
        flyby_latitude_rad: impulsive.flyby_latitude_deg.to_radians(),
        flyby_velocity_rtn_km_s: impulsive.flyby_velocity_rtn_km_s,
        tli_from_fre_s: impulsive.tli.epoch_tdb_s - fre,
        eei_from_fre_s: impulsive.eei.epoch_tdb_s - fre,
    };
    let problem = SteeredProblem {
        model,
        engine,
        delivered_mass_kg,
        llo_rtn: llo_rtn_state(model, &impulsive.llo),
        limits: goal.limits,
        free_return: goal.free_return,
        lunar_burns: lunar.count(),
        evaluations: 0,
        derivative_evaluations: 0,
        solver_runs: 0,
    };
    let x0 = problem.pack(&start);
    Ok((problem, x0, converted.propellant_kg))
}

fn finish(
    problem: &mut SteeredProblem<'_>,
    lunar: LunarBurns,
    impulsive: &EphemerisLoi,
    converted_propellant_kg: f64,
    s: NlpSolution,
) -> Result<SteeredLoi, LoiError> {
    let model = problem.model;
    let p = problem.unpack(&s.x);
    let (earth, chain) =
        problem.flights(&s.x).map_err(|e| LoiError::Geometry(format!("the optimum cannot be re-flown: {e}")))?;
    let rows = problem.physical_rows(&p, &earth, &chain);
    let fre = model.free_return_epoch_s();
    let llo_epoch_tdb_s = fre + p.llo_from_fre_s();
    let labels: &[&str] = match lunar {
        LunarBurns::Three => &["LOI-0", "LOI-1", "LOI-2", "LOI-3"],
        LunarBurns::One => &["LOI-0", "LOI-3"],
    };
    let mut burns = Vec::with_capacity(p.burns.len());
    for (k, b) in p.burns.iter().enumerate() {
        let mass_before_kg = problem.mass_before_kg(&p, k);
        burns.push(FiniteBurn {
            label: labels[k].to_string(),
            start_epoch: EpochTdb::from_tdb_seconds(llo_epoch_tdb_s + b.start_from_llo_s)
                .map_err(|e| LoiError::Geometry(format!("{}: {e}", labels[k])))?,
            duration_s: b.duration_s,
            engine: problem.engine,
            steering: b.steering,
            frame: Frame::Icrf,
            centre: Centre::Moon,
            mass_before_kg,
            mass_after_kg: mass_before_kg - problem.engine.mass_flow_kg_s() * b.duration_s,
        });
    }
    let end = |state: &State, epoch_tdb_s: f64| {
        let e = problem.earth_end(state);
        EarthEnd {
            epoch_tdb_s,
            state: *state,
            altitude_km: e.altitude_km,
            flight_path_deg: e.flight_path_rad.to_degrees(),
        }
    };
    let (tli, eei) = (end(&earth.tli, fre + p.tli_from_fre_s), end(&earth.eei, fre + p.eei_from_fre_s));
    let recheck = recheck(problem, &p, &tli, &eei, llo_epoch_tdb_s, &chain.llo)?;
    let defect = |velocity: bool| {
        (0..6 * (lunar.count() + 1)).filter(|i| (i % 6 >= 3) == velocity).map(|i| rows[i].abs()).fold(0.0, f64::max)
    };
    let propellant_kg = problem.propellant_kg(&p);
    let rocket = problem.engine.rocket_equation_propellant_kg(impulsive.total_dv_km_s, problem.delivered_mass_kg);
    let perilune_row = 6 * (lunar.count() + 1) + 2 + p.burns.len();
    Ok(SteeredLoi {
        lunar_burns: lunar,
        burns,
        burn_start_states: chain.at_burn_start.clone(),
        delivered_mass_kg: problem.delivered_mass_kg,
        propellant_kg,
        converted_propellant_kg,
        rocket_equation_propellant_kg: rocket,
        excess_over_rocket_equation_percent: (propellant_kg - rocket) / rocket * 100.0,
        impulsive_total_dv_km_s: impulsive.total_dv_km_s,
        llo_epoch_tdb_s,
        incoming_perilune_altitude_km: rows[perilune_row],
        tli,
        eei,
        tli_to_llo_epoch_s: llo_epoch_tdb_s - (fre + p.tli_from_fre_s),
        on_free_return_s: p.loi0_from_fre_s - p.tli_from_fre_s,
        flyby_altitude_km: p.flyby_altitude_km,
        flyby_latitude_deg: p.flyby_latitude_rad.to_degrees(),
        continuity_defect_km: defect(false),
        continuity_defect_km_s: defect(true),
        recheck,
        termination: s.termination,
        stationarity: s.stationarity,
        iterations: s.iterations,
        solver_runs: problem.solver_runs,
        function_evaluations: problem.evaluations,
        derivative_evaluations: problem.derivative_evaluations,
    })
}

/// TLI → t_R Earth-centred, then every burn and coast Moon-centred with no node, to the LLO
/// epoch; and TLI → EEI.
fn recheck(
    problem: &SteeredProblem<'_>,
    p: &SteeredParameters,
    tli: &EarthEnd,
    eei: &EarthEnd,
    llo_epoch_tdb_s: f64,
    llo_state: &State,
) -> Result<EphemerisRecheck, LoiError> {
    let model = problem.model;
    let fr = &model.free_return;
    let t_r = model.free_return_epoch_s() + p.loi0_from_fre_s;
    let at_loi0 = propagate_state(&fr.dynamics, tli.epoch_tdb_s, &tli.state, t_r, &fr.integrator, &mut [])?.y;
    let x_a = at_loi0 - model.moon_at(t_r).map_err(evaluation)?.state;
    let arrived = problem.fly_chain(p, &x_a, false).map_err(evaluation)?.at_llo_epoch;
    super::arrival_recheck(model, tli, eei, llo_epoch_tdb_s, llo_state, &arrived)
}

//! The optimal LOI sequence from a free return (seed-001 §5.2 and §5.4), by multiple shooting.
//!
//! The seed's 17 parameters (Eq. 5.66) flown as one backward shot from the LLO are badly
//! conditioned (the digest's addendum: ∂r(LOI-0)/∂Δv₃ has singular values near 10⁷ km per
//! km/s, and an SQP started there lost feasibility). Here the states just before LOI-1 and
//! LOI-2 are parameters too, and the arcs between them are flown forward and joined by
//! continuity equalities:
//!
//! ```text
//! x_A  = the free return at t_R (before LOI-0)
//! E₁:  φ(x_A + CΔv₀,  t₁ − t₀) − x₁⁻  = 0
//! E₂:  φ(x₁⁻ + CΔv₁,  t₂ − t₁) − x₂⁻  = 0
//! E₃:  φ(φ(x₂⁻ + CΔv₂, t₃ − t₂) + CΔv₃, −t₃) − x_LLO = 0
//! ```
//!
//! with the inequalities of Eq. 5.68 and the cost J = Σ|Δvᵢ| (Eq. 5.65). The CRTBP is
//! autonomous, so only arc durations matter. The free return is either fixed (§5.2: the
//! minimum-time 0Ai, recorded once from TLI) or general (§5.4: a free return through a flyby
//! state (h, φ, v) on the far-side meridian, flown backward to TLI and forward to EEI, with
//! Eq. 5.141's altitude and flight-path ranges as row bounds); without the EEI rows it is the
//! no-free-return outbound of §5.4. Gradients are the STM forms of §4.2.2 (Eqs. 4.26–4.30,
//! 5.71–5.104, 5.147–5.153), checked against central differences with the metric of Eq. 4.31.
//!
//! Units seen by the solver: 10⁴ s, 10³ km and 0.1 km/s (radians for φ and γ), so every
//! parameter is of order 1–10 (the role of the §4.2.3 scaling). Every optimum is re-checked in
//! the seed's single-shooting form ([`super::fly_from_tli`]: continuity at LOI-0, Eq. 5.67) and
//! by one forward flight from TLI through all four burns to the LLO.

mod free_returns;
mod layout;
pub(in crate::mission::loi) mod problem;
mod solve;

pub(in crate::mission::loi) use solve::{restore_rows, run_nlp, with_retries};

pub use problem::{FreeReturnLimits, SymmetricLimits, SymmetricType, periapsis_radius_gradient};

use super::sequence::fly_forward;
use super::sequence::llo_epoch_state;
use super::{LoiError, LoiPlan, TwoBodyEstimate, fly, fly_from_tli};
use crate::astro::conic::KeplerPeriapsis;
use crate::mission::free_return::{CrtbpModel, FreeReturn};
use crate::propagate::propagate_state_recorded;
use crate::solve::SolveControl;
use crate::solve::nlp::{NlpOptions, NlpProblem, NlpSolution, NlpTermination};
use nalgebra::Vector3;
use problem::{
    EEI_ALTITUDE_ROW, EEI_FLIGHT_PATH_ROW, FlybyParameters, INEQUALITY_ROW, LoiProblem, Outbound, Parameters,
    ROUND_TRIP_ROW, SPEED_UNIT_KM_S, State, TLI_ALTITUDE_ROW, TLI_FLIGHT_PATH_ROW,
};
use serde::Serialize;

/// The limits of Eq. (5.68).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LoiLimits {
    /// t_MIN: time on the free return before LOI-0 (seed: 1 day).
    pub min_free_return_s: f64,
    /// t_MAX: LOI-1 to LOI-3 (seed: 1 day; without it LOI-2 drifts to infinite radius).
    pub max_loi1_to_loi3_s: f64,
    /// h_MIN: the osculating perilune altitude of the arc arriving at LOI-1 (and the lowest
    /// flyby of a general free return).
    pub min_perilune_altitude_km: f64,
}

impl Default for LoiLimits {
    fn default() -> Self {
        Self { min_free_return_s: 86_400.0, max_loi1_to_loi3_s: 86_400.0, min_perilune_altitude_km: 100.0 }
    }
}

/// Which free return the LOI leaves from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum LoiFreeReturn {
    /// The given free return, unchanged (§5.2).
    Fixed,
    /// Any free return through a far-side flyby within the TLI/EEI ranges (§5.4).
    General(FreeReturnLimits),
    /// No return leg: only the TLI ranges (§5.4's non-free-return outbound).
    None(FreeReturnLimits),
    /// A symmetric free return of type 1 or 2, its flyby free (§5.3).
    Symmetric(SymmetricLimits),
}

/// One inequality at the optimum.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InequalityReport {
    /// As Tables 5.2 and 5.8 write it, e.g. "t_R − t_MIN ≥ 0"; a range reads "lo ≤ x ≤ hi".
    pub name: &'static str,
    /// The constraint's own value (s, km or deg).
    pub value: f64,
    pub unit: &'static str,
    /// Active: on a bound with a nonzero multiplier.
    pub active: bool,
    /// The solver's multiplier in km/s of cost per unit of the constraint, signed so that it is
    /// ≥ 0 at a KKT point for a "≥" constraint; for a range, positive at the lower bound and
    /// negative at the upper one.
    pub multiplier: f64,
}

/// The optimum checked two ways.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoiRecheck {
    /// The seed's single-shooting form (Eq. 5.67): LOI arcs flown backward from the LLO against
    /// the free return flown forward from TLI for t_R.
    pub single_shooting_mismatch_km: f64,
    pub single_shooting_mismatch_km_s: f64,
    /// One forward flight from TLI through all four burns to the LLO epoch, against the LLO.
    pub forward_llo_miss_km: f64,
    pub forward_llo_miss_km_s: f64,
}

/// The free return an optimum leaves from, when it was a free parameter (§5.4, Table 5.7).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OptimalFreeReturn {
    pub flyby_altitude_km: f64,
    pub flyby_latitude_deg: f64,
    /// A symmetric free return's φ (§5.3): type 1 the flyby azimuth north of west, type 2 the
    /// latitude.
    pub symmetric_angle_deg: Option<f64>,
    /// Rotating axes.
    pub flyby_velocity_km_s: Vector3<f64>,
    pub tli_from_flyby_s: f64,
    /// None without a return leg.
    pub eei_from_flyby_s: Option<f64>,
    /// TLI state, barycentric rotating.
    pub tli_state: State,
    pub tli_altitude_km: f64,
    pub tli_flight_path_deg: f64,
    pub eei_altitude_km: Option<f64>,
    pub eei_flight_path_deg: Option<f64>,
}

/// The optimal sequence and how it was found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OptimalLoi {
    /// t_R from TLI, whichever free return.
    pub plan: LoiPlan,
    /// Σ|Δvᵢ| (Eq. 5.65).
    pub total_dv_km_s: f64,
    /// TLI to the LLO epoch (the fixed case in the seed: 94.7 h).
    pub tli_to_llo_epoch_s: f64,
    pub incoming_perilune_altitude_km: f64,
    /// The free return, when it was optimised too.
    pub free_return: Option<OptimalFreeReturn>,
    /// Where the flight starts: TLI, barycentric rotating (the fixed free return's, or the
    /// optimised one's).
    pub tli_state: State,
    /// The states just before LOI-1 and LOI-2 (the multiple-shooting nodes), barycentric
    /// rotating: with the plan, a warm start for a neighbouring LLO.
    pub nodes: [State; 2],
    pub inequalities: Vec<InequalityReport>,
    /// Largest continuity defect of the multiple-shooting equalities at the optimum.
    pub continuity_defect_km: f64,
    pub continuity_defect_km_s: f64,
    pub recheck: LoiRecheck,
    /// Converged, or accepted where the solver could go no further (with its reason).
    pub termination: NlpTermination,
    /// The solver's ‖∇f − Jᵀλ − z‖∞, in its units (0.1 km/s of cost per unit of a scaled
    /// parameter).
    pub stationarity: f64,
    pub iterations: usize,
    pub function_evaluations: usize,
    pub derivative_evaluations: usize,
}

/// Budgets and tolerances of the solve.
#[derive(Clone, Debug, PartialEq)]
pub struct LoiSolveOptions {
    pub nlp: NlpOptions,
    /// Close the continuity equalities first (the minimum-norm dogleg of [`crate::solve`] on
    /// E₁–E₃ with the STM Jacobian), then optimise from that feasible point. §5.1: "the
    /// optimizer made better progress from this starting point"; here it is what lets a warm
    /// start from a neighbouring LLO converge.
    pub restore_continuity_first: bool,
    /// When the solve fails, try again the careful way ([`LoiSolveOptions::careful`]); if that
    /// stops within 10⁻³ of feasible, restart once from where it stopped with a fresh Hessian.
    pub retry_carefully: bool,
    pub solver: LoiSolver,
}

/// Which NLP solver (ARCHITECTURE.md, "The NLP solver").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LoiSolver {
    /// `sqp-craft`'s SQP with its active-set QP.
    #[default]
    SqpCraft,
    /// IPOPT (feature `ipopt`).
    #[cfg(feature = "ipopt")]
    Ipopt,
}

impl Default for LoiSolveOptions {
    fn default() -> Self {
        Self {
            nlp: NlpOptions { max_iterations: 1_000, max_evaluations: 10_000, ..NlpOptions::default() },
            restore_continuity_first: false,
            retry_carefully: true,
            solver: LoiSolver::SqpCraft,
        }
    }
}

impl LoiSolveOptions {
    /// Continuity restored first, a Hessian that starts at 3 I and a violation limit of 10:
    /// measured on LLOs where the plain solve stopped (docs/loi.md, "Robustness"), slower where
    /// the plain solve works (the seed's fixed case: 359 iterations instead of 231).
    pub fn careful(&self) -> Self {
        Self {
            nlp: NlpOptions { initial_hessian_scale: 3.0, violation_limit: Some(10.0), ..self.nlp.clone() },
            restore_continuity_first: true,
            retry_carefully: false,
            solver: self.solver,
        }
    }
}

/// The optimal LOI from `free_return` into the estimate's LLO, started from the two-body
/// estimate (§5.1). The multiple-shooting nodes x₁⁻ and x₂⁻ start as the estimate's burns
/// flown backward from the LLO ([`fly`]), so E₂ and E₃ start satisfied and E₁ carries the
/// estimate's mismatch. For a general free return (or none) the flyby state starts as
/// `free_return`'s (Table 5.7's initial column).
pub fn optimize_loi(
    model: &CrtbpModel,
    free_return: &FreeReturn,
    estimate: &TwoBodyEstimate,
    kind: LoiFreeReturn,
    limits: LoiLimits,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<OptimalLoi, LoiError> {
    optimize_loi_from_plan(model, free_return, &LoiPlan::from_estimate(estimate), kind, limits, options, control)
}

/// [`optimize_loi`] from any plan on `free_return` (e.g. the feasible sequence of
/// [`super::feasible_patch`], which §5.2 found the better start in some geometries).
pub fn optimize_loi_from_plan(
    model: &CrtbpModel,
    free_return: &FreeReturn,
    start: &LoiPlan,
    kind: LoiFreeReturn,
    limits: LoiLimits,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<OptimalLoi, LoiError> {
    start.llo.validate()?;
    let start = start.clone();
    let flown = fly(model, free_return, &start)?;
    let flyby = (kind != LoiFreeReturn::Fixed).then(|| {
        let r = free_return.flyby_state.position_km - model.crtbp.moon_position_km();
        FlybyParameters {
            altitude_km: r.norm() - model.moon_radius_km,
            latitude_rad: (r.z / r.norm()).asin(),
            velocity_km_s: free_return.flyby_state.velocity_km_s,
            tli_from_flyby_s: free_return.tli.time_from_flyby_s,
            eei_from_flyby_s: free_return.eei.time_from_flyby_s,
        }
    });
    let parameters = Parameters::from_plan(&start, [flown.states_before_burn[1], flown.states_before_burn[2]], flyby);
    Problem { model, free_return, start: &start, kind, limits }.solve(parameters, options, control)
}

/// What a warm start needs of an optimum: its burn times and impulses, t_R, its two
/// multiple-shooting nodes and (for a flyby outbound) its flyby. An [`OptimalLoi`] gives one
/// ([`LoiWarmStart::from_optimum`]); a [`super::atlas::LoiAtlas`] stores one per solved cell.
#[derive(Clone, Debug, PartialEq)]
pub struct LoiWarmStart {
    /// The LLO the start was solved for.
    pub llo: super::LunarOrbit,
    /// t_R from TLI (as in [`LoiPlan`]).
    pub tli_to_loi0_s: f64,
    pub times_from_llo_epoch_s: [f64; 4],
    /// Rotating axes.
    pub dv_km_s: [Vector3<f64>; 4],
    /// Barycentric rotating states just before LOI-1 and LOI-2.
    pub nodes: [nalgebra::SVector<f64, 6>; 2],
    pub flyby: Option<WarmFlyby>,
}

/// The flyby of a warm start (§5.3–5.4's free-return parameters).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WarmFlyby {
    pub altitude_km: f64,
    /// The latitude; for a symmetric free return its φ (type 1: the azimuth north of west).
    pub angle_deg: f64,
    /// Rotating axes.
    pub velocity_km_s: Vector3<f64>,
    pub tli_from_flyby_s: f64,
    /// None without a return leg: the free return's own is used.
    pub eei_from_flyby_s: Option<f64>,
}

impl LoiWarmStart {
    pub fn from_optimum(o: &OptimalLoi) -> Self {
        Self {
            llo: o.plan.llo,
            tli_to_loi0_s: o.plan.tli_to_loi0_s,
            times_from_llo_epoch_s: std::array::from_fn(|k| o.plan.burns[k].time_from_llo_epoch_s),
            dv_km_s: std::array::from_fn(|k| o.plan.burns[k].dv_km_s),
            nodes: o.nodes,
            flyby: o.free_return.as_ref().map(|f| WarmFlyby {
                altitude_km: f.flyby_altitude_km,
                angle_deg: f.symmetric_angle_deg.unwrap_or(f.flyby_latitude_deg),
                velocity_km_s: f.flyby_velocity_km_s,
                tli_from_flyby_s: f.tli_from_flyby_s,
                eei_from_flyby_s: f.eei_from_flyby_s,
            }),
        }
    }
}

/// [`optimize_loi`] into `llo`, started from an optimum for another (a neighbouring) LLO: its
/// burns, times, nodes and free return. Only E₃ (the arrival in the LLO) starts violated.
#[allow(clippy::too_many_arguments)]
pub fn optimize_loi_from(
    model: &CrtbpModel,
    free_return: &FreeReturn,
    llo: &super::LunarOrbit,
    previous: &OptimalLoi,
    kind: LoiFreeReturn,
    limits: LoiLimits,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<OptimalLoi, LoiError> {
    let start = LoiWarmStart::from_optimum(previous);
    optimize_loi_from_start(model, free_return, llo, &start, kind, limits, options, control)
}

/// [`optimize_loi_from`] from a stored warm start.
#[allow(clippy::too_many_arguments)]
pub fn optimize_loi_from_start(
    model: &CrtbpModel,
    free_return: &FreeReturn,
    llo: &super::LunarOrbit,
    warm: &LoiWarmStart,
    kind: LoiFreeReturn,
    limits: LoiLimits,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<OptimalLoi, LoiError> {
    llo.validate()?;
    let labels = ["LOI-0", "LOI-1", "LOI-2", "LOI-3"];
    let start = LoiPlan {
        llo: *llo,
        tli_to_loi0_s: warm.tli_to_loi0_s,
        // The burns' positions are recomputed from the optimum when it is reported.
        burns: std::array::from_fn(|k| super::LoiBurn {
            label: labels[k],
            time_from_llo_epoch_s: warm.times_from_llo_epoch_s[k],
            position_km: Vector3::zeros(),
            dv_km_s: warm.dv_km_s[k],
        }),
    };
    let flyby = match (kind, &warm.flyby) {
        (LoiFreeReturn::Fixed, _) => None,
        (_, Some(f)) => Some(FlybyParameters {
            altitude_km: f.altitude_km,
            latitude_rad: f.angle_deg.to_radians(),
            velocity_km_s: f.velocity_km_s,
            tli_from_flyby_s: f.tli_from_flyby_s,
            eei_from_flyby_s: f.eei_from_flyby_s.unwrap_or(free_return.eei.time_from_flyby_s),
        }),
        (_, None) => {
            return Err(LoiError::InvalidInput {
                field: "previous",
                reason: "a fixed-free-return optimum cannot start a general one".into(),
            });
        }
    };
    let parameters = Parameters::from_plan(&start, warm.nodes, flyby);
    Problem { model, free_return, start: &start, kind, limits }.solve(parameters, options, control)
}

/// One LOI problem: what stays the same across its attempts.
struct Problem<'a> {
    model: &'a CrtbpModel,
    free_return: &'a FreeReturn,
    start: &'a LoiPlan,
    kind: LoiFreeReturn,
    limits: LoiLimits,
}

impl Problem<'_> {
    fn solve(
        &self,
        parameters: Parameters,
        options: &LoiSolveOptions,
        control: &mut SolveControl<'_>,
    ) -> Result<OptimalLoi, LoiError> {
        with_retries(parameters, options, control, |p, o, c| self.once(p, o, c))
    }

    fn once(
        &self,
        parameters: Parameters,
        options: &LoiSolveOptions,
        control: &mut SolveControl<'_>,
    ) -> Result<OptimalLoi, (LoiError, Option<Parameters>)> {
        let Problem { model, free_return, start, kind, limits } = *self;
        let plain = |e: LoiError| (e, None);
        let outbound = match kind {
            LoiFreeReturn::Fixed => {
                let span_s = free_return.flyby_time_s - free_return.tli.time_s;
                let tli = free_return.tli.state.to_vector6();
                let (_, trajectory) =
                    propagate_state_recorded(&model.crtbp, 0.0, &tli, span_s, &model.integrator, &mut [])
                        .map_err(|e| plain(e.into()))?;
                Outbound::Fixed { trajectory, span_s }
            }
            LoiFreeReturn::General(limits) => Outbound::Flyby { limits, free_return: true },
            LoiFreeReturn::None(limits) => Outbound::Flyby { limits, free_return: false },
            LoiFreeReturn::Symmetric(limits) => Outbound::Symmetric(limits),
        };
        let mut problem =
            LoiProblem { model, outbound, llo_state: llo_epoch_state(model, &start.llo), limits, flight: None };
        let x0 = problem.pack(&parameters);
        let bounds = problem.bounds(&x0);
        match run_nlp(&mut problem, x0, &bounds, options, control) {
            Ok(solution) => finish(model, &mut problem, start, &bounds, solution).map_err(plain),
            Err((e, near)) => Err((e, near.map(|x| problem.unpack(&x)))),
        }
    }
}

/// [`optimize_loi`] from the fixed free return (§5.2).
pub fn optimize_fixed_free_return(
    model: &CrtbpModel,
    free_return: &FreeReturn,
    estimate: &TwoBodyEstimate,
    limits: LoiLimits,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<OptimalLoi, LoiError> {
    optimize_loi(model, free_return, estimate, LoiFreeReturn::Fixed, limits, options, control)
}

/// Row k of [`LOI_INEQUALITIES`] as its table writes it (≥ 0 when met), from the row's value.
pub(in crate::mission::loi) fn loi_row_slack(k: usize, row_value: f64, l: &LoiLimits) -> f64 {
    match k {
        0 => row_value - l.min_free_return_s,
        5 => l.max_loi1_to_loi3_s - row_value,
        6 => row_value - l.min_perilune_altitude_km,
        _ => row_value,
    }
}

pub(in crate::mission::loi) const LOI_INEQUALITIES: [(&str, &str); 7] = [
    ("t_R − t_MIN ≥ 0", "s"),
    ("t₁ − t₀ ≥ 0", "s"),
    ("t₂ − t₁ ≥ 0", "s"),
    ("t₃ − t₂ ≥ 0", "s"),
    ("−t₃ ≥ 0", "s"),
    ("t_MAX − (t₃ − t₁) ≥ 0", "s"),
    ("h_P − h_P,MIN ≥ 0", "km"),
];

fn finish(
    model: &CrtbpModel,
    problem: &mut LoiProblem<'_>,
    start: &LoiPlan,
    bounds: &crate::solve::nlp::NlpBounds,
    s: NlpSolution,
) -> Result<OptimalLoi, LoiError> {
    let p = problem.unpack(&s.x);
    let mut c = vec![0.0; problem.m()];
    problem.evaluate(&s.x, &mut c).map_err(|e| LoiError::Geometry(format!("the optimum cannot be re-flown: {e}")))?;
    let physical: Vec<f64> = c.iter().enumerate().map(|(i, v)| v * problem.row_scale(i)).collect();
    let multiplier = |row: usize| {
        // Cost units (0.1 km/s) per row unit → km/s per s, km or radian.
        s.constraint_multipliers.get(row).copied().unwrap_or(0.0) * SPEED_UNIT_KM_S / problem.row_scale(row)
    };
    let tolerance = |row: usize| 1e3 * 1e-7 * problem.row_scale(row).max(bounds.constraint_lower[row].abs() * 1e-9);
    let l = problem.limits;
    let mut inequalities: Vec<InequalityReport> = LOI_INEQUALITIES
        .iter()
        .enumerate()
        .map(|(k, &(name, unit))| {
            let row = INEQUALITY_ROW + k;
            let value = loi_row_slack(k, physical[row], &l);
            // The t_MAX row is an upper bound on t₃ − t₁ (negative multiplier); written as
            // t_MAX − (t₃ − t₁) ≥ 0 its multiplier is the opposite.
            let sign = if k == 5 { -1.0 } else { 1.0 };
            let mu = sign * multiplier(row);
            InequalityReport { name, value, unit, active: value.abs() <= tolerance(row) && mu != 0.0, multiplier: mu }
        })
        .collect();
    let mut free_return_report = None;
    let mut tli_state = None;
    if let (Some(fb), Some(fr)) = (p.flyby, problem.flight.as_ref().and_then(|f| f.free_return.as_ref())) {
        let tli = problem.earth_end(&fr.tli);
        let eei = fr.eei.map(|e| problem.earth_end(&e));
        let slack_report = |name: &'static str, row: usize, slack: f64, sign: f64| {
            let mu = sign * multiplier(row);
            InequalityReport {
                name,
                value: slack,
                unit: "s",
                active: slack.abs() <= tolerance(row) && mu != 0.0,
                multiplier: mu,
            }
        };
        let trip = fb.eei_from_flyby_s - fb.tli_from_flyby_s;
        let mut ranges = Vec::new();
        let mut with_return = true;
        match problem.outbound {
            Outbound::Flyby { limits: fl, free_return } => {
                with_return = free_return;
                ranges.push(("h_TLI range", TLI_ALTITUDE_ROW, "km", tli.altitude_km, fl.tli_altitude_km));
                ranges.push((
                    "γ_TLI range",
                    TLI_FLIGHT_PATH_ROW,
                    "deg",
                    tli.flight_path_rad.to_degrees(),
                    fl.tli_flight_path_deg,
                ));
                if let (true, Some(e)) = (free_return, eei) {
                    ranges.push(("h_EEI range", EEI_ALTITUDE_ROW, "km", e.altitude_km, fl.eei_altitude_km));
                    ranges.push((
                        "γ_EEI range",
                        EEI_FLIGHT_PATH_ROW,
                        "deg",
                        e.flight_path_rad.to_degrees(),
                        fl.eei_flight_path_deg,
                    ));
                    inequalities.push(slack_report(
                        "T_MAX − (t_EEI − t_TLI) ≥ 0",
                        ROUND_TRIP_ROW,
                        fl.max_round_trip_s - trip,
                        -1.0,
                    ));
                }
            }
            Outbound::Symmetric(l) => {
                inequalities.push(slack_report(
                    "T_MAX/2 − t_EEI ≥ 0",
                    ROUND_TRIP_ROW,
                    (l.max_round_trip_s - trip) / 2.0,
                    -2.0,
                ));
                let max_deg = l.kind.max_angle_deg(fb.altitude_km).0;
                let row = if fb.latitude_rad >= 0.0 { TLI_ALTITUDE_ROW } else { TLI_FLIGHT_PATH_ROW };
                let slack = max_deg - fb.latitude_rad.to_degrees().abs();
                let mu = multiplier(row) * std::f64::consts::PI / 180.0;
                inequalities.push(InequalityReport {
                    name: "φ_MAX − |φ| ≥ 0",
                    value: slack,
                    unit: "deg",
                    active: slack.to_radians().abs() <= tolerance(row) && mu != 0.0,
                    multiplier: mu,
                });
            }
            Outbound::Fixed { .. } => unreachable!("flyby parameters come with a flyby outbound"),
        }
        for (name, row, unit, value, (lo, hi)) in ranges {
            let unit_per_row = if unit == "deg" { std::f64::consts::PI / 180.0 } else { 1.0 };
            let at_bound = (value - lo).abs().min((hi - value).abs()) * unit_per_row <= tolerance(row);
            let mu = multiplier(row) * unit_per_row;
            inequalities.push(InequalityReport { name, value, unit, active: at_bound && mu != 0.0, multiplier: mu });
        }
        tli_state = Some(fr.tli);
        free_return_report = Some(OptimalFreeReturn {
            flyby_altitude_km: fb.altitude_km,
            flyby_latitude_deg: if matches!(
                problem.outbound,
                Outbound::Symmetric(SymmetricLimits { kind: SymmetricType::Type1, .. })
            ) {
                0.0
            } else {
                fb.latitude_rad.to_degrees()
            },
            symmetric_angle_deg: matches!(problem.outbound, Outbound::Symmetric(_))
                .then(|| fb.latitude_rad.to_degrees()),
            flyby_velocity_km_s: fb.velocity_km_s,
            tli_from_flyby_s: fb.tli_from_flyby_s,
            eei_from_flyby_s: with_return.then_some(fb.eei_from_flyby_s),
            tli_state: fr.tli,
            tli_altitude_km: tli.altitude_km,
            tli_flight_path_deg: tli.flight_path_rad.to_degrees(),
            eei_altitude_km: eei.map(|e| e.altitude_km),
            eei_flight_path_deg: eei.map(|e| e.flight_path_rad.to_degrees()),
        });
    }
    let mut plan = start.clone();
    plan.tli_to_loi0_s = p.tli_to_loi0_s - p.flyby.map_or(0.0, |f| f.tli_from_flyby_s);
    for (k, b) in plan.burns.iter_mut().enumerate() {
        b.time_from_llo_epoch_s = p.times_s[k];
        b.dv_km_s = p.dv_km_s[k];
    }
    let tli = match (tli_state, &problem.outbound) {
        (Some(t), _) => t,
        (None, Outbound::Fixed { trajectory, .. }) => {
            trajectory.at(0.0).ok_or_else(|| LoiError::Geometry("no TLI state".into()))?
        }
        (None, Outbound::Flyby { .. } | Outbound::Symmetric(_)) => unreachable!("a flyby outbound has a TLI state"),
    };
    // The seed's single-shooting form (Eq. 5.67), flown as the seed flies it.
    let single = fly_from_tli(model, &tli, &plan)?;
    for (b, r) in plan.burns.iter_mut().zip(single.burn_positions_km) {
        b.position_km = r;
    }
    let forward = fly_forward(model, &tli, &plan, None)?.llo_epoch_state - problem.llo_state;
    let defect =
        |velocity: bool| (0..18).filter(|i| (i % 6 >= 3) == velocity).map(|i| physical[i].abs()).fold(0.0, f64::max);
    let (r1, v1) = problem.moon_inertial(&p.node1);
    Ok(OptimalLoi {
        total_dv_km_s: plan.total_dv_km_s(),
        tli_to_llo_epoch_s: plan.tli_to_loi0_s - p.times_s[0],
        incoming_perilune_altitude_km: KeplerPeriapsis::from_state(model.crtbp.gm_moon_km3_s2, &r1, &v1).radius_km
            - model.moon_radius_km,
        free_return: free_return_report,
        tli_state: tli,
        nodes: [p.node1, p.node2],
        inequalities,
        continuity_defect_km: defect(false),
        continuity_defect_km_s: defect(true),
        recheck: LoiRecheck {
            single_shooting_mismatch_km: single.mismatch_position_km.norm(),
            single_shooting_mismatch_km_s: single.mismatch_velocity_km_s.norm(),
            forward_llo_miss_km: forward.fixed_rows::<3>(0).norm(),
            forward_llo_miss_km_s: forward.fixed_rows::<3>(3).norm(),
        },
        termination: s.termination,
        stationarity: s.stationarity,
        iterations: s.iterations,
        function_evaluations: s.function_evaluations,
        derivative_evaluations: s.derivative_evaluations,
        plan,
    })
}

#[cfg(test)]
pub(in crate::mission::loi) mod tests;

//! The optimal LOI sequence from the fixed free return (seed-001 §5.2, Eqs. 5.65–5.68), by
//! multiple shooting.
//!
//! The seed's 17 parameters (Eq. 5.66) flown as one backward shot from the LLO are badly
//! conditioned (the digest's addendum: ∂r(LOI-0)/∂Δv₃ has singular values near 10⁷ km per
//! km/s, and an SQP started there lost feasibility). Here the states just before LOI-1 and
//! LOI-2 are parameters too, and the arcs between them are flown forward and joined by
//! continuity equalities:
//!
//! ```text
//! x_A  = free return at t_R                     (fixed TLI state, recorded once)
//! E₁:  φ(x_A + CΔv₀,  t₁ − t₀) − x₁⁻  = 0
//! E₂:  φ(x₁⁻ + CΔv₁,  t₂ − t₁) − x₂⁻  = 0
//! E₃:  φ(φ(x₂⁻ + CΔv₂, t₃ − t₂) + CΔv₃, −t₃) − x_LLO = 0
//! ```
//!
//! with the seven inequalities of Eq. 5.68 and the cost J = Σ|Δvᵢ| (Eq. 5.65). The CRTBP is
//! autonomous, so only arc durations matter and t_R need not equal t₀ + (TLI → LLO epoch).
//! Gradients are the STM forms of §4.2.2 (Eqs. 4.26–4.30, 5.71–5.104), checked against central
//! differences with the metric of Eq. 4.31 in the tests.
//!
//! Units seen by the solver: 10⁴ s, 10³ km and 0.1 km/s, so every parameter is of order 1–10
//! (the role of the §4.2.3 scaling). Every optimum is re-checked in the seed's 17-parameter form
//! ([`super::fly`]) and by one forward flight from TLI through all four burns.

use super::sequence::llo_epoch_state;
use super::{LoiBurn, LoiError, LoiPlan, LunarOrbit, TwoBodyEstimate, fly};
use crate::astro::conic::KeplerPeriapsis;
use crate::astro::forces::Dynamics;
use crate::mission::free_return::{CrtbpModel, FreeReturn};
use crate::propagate::{Trajectory, propagate_state, propagate_state_recorded, propagate_with_stm};
use crate::solve::nlp::{NlpBounds, NlpOptions, NlpProblem, NlpSolver, SqpCraft};
use crate::solve::{EvaluationError, SolveControl};
use nalgebra::{Matrix3, Matrix6, RowVector3, SVector, Vector3};
use serde::Serialize;

type State = SVector<f64, 6>;

/// The limits of Eq. (5.68).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LoiLimits {
    /// t_MIN: time on the free return before LOI-0 (seed: 1 day).
    pub min_free_return_s: f64,
    /// t_MAX: LOI-1 to LOI-3 (seed: 1 day; without it LOI-2 drifts to infinite radius).
    pub max_loi1_to_loi3_s: f64,
    /// h_MIN: the osculating perilune altitude of the arc arriving at LOI-1.
    pub min_perilune_altitude_km: f64,
}

impl Default for LoiLimits {
    fn default() -> Self {
        Self { min_free_return_s: 86_400.0, max_loi1_to_loi3_s: 86_400.0, min_perilune_altitude_km: 100.0 }
    }
}

/// One inequality of Eq. (5.68) at the optimum.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InequalityReport {
    /// As Table 5.2 writes it, e.g. "t_R − t_MIN ≥ 0".
    pub name: &'static str,
    /// Its value (s or km), Table 5.2's optimal column.
    pub value: f64,
    pub unit: &'static str,
    /// Active: on its bound (within the solver's tolerance) with a nonzero multiplier.
    pub active: bool,
    /// The solver's multiplier, in km/s of cost per unit of the constraint (s or km).
    pub multiplier: f64,
}

/// The optimum checked two ways.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoiRecheck {
    /// The 17-parameter form (Eq. 5.67): LOI arcs flown backward from the LLO against the free
    /// return at t_R.
    pub single_shooting_mismatch_km: f64,
    pub single_shooting_mismatch_km_s: f64,
    /// One forward flight from TLI through all four burns to the LLO epoch, against the LLO.
    pub forward_llo_miss_km: f64,
    pub forward_llo_miss_km_s: f64,
}

/// The optimal sequence and how it was found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OptimalLoi {
    pub plan: LoiPlan,
    /// Σ|Δvᵢ| (Eq. 5.65).
    pub total_dv_km_s: f64,
    /// TLI to the LLO epoch: t_R − t₀ (the seed: 94.7 h).
    pub tli_to_llo_epoch_s: f64,
    pub incoming_perilune_altitude_km: f64,
    pub inequalities: Vec<InequalityReport>,
    /// Largest continuity defect of the multiple-shooting equalities at the optimum.
    pub continuity_defect_km: f64,
    pub continuity_defect_km_s: f64,
    pub recheck: LoiRecheck,
    pub iterations: usize,
    pub function_evaluations: usize,
    pub derivative_evaluations: usize,
}

// The solver's units (10⁴ s, 10³ km, 0.1 km/s): one unit of velocity is one of length per unit
// of time, so the equations keep their form.
const TIME_UNIT_S: f64 = 1.0e4;
const LENGTH_UNIT_KM: f64 = 1.0e3;
const SPEED_UNIT_KM_S: f64 = LENGTH_UNIT_KM / TIME_UNIT_S;
/// |Δv| is smoothed as √(|Δv|² + ε²) so that the cost has a gradient at a zero burn (LOI-0
/// starts at zero); ε = 1 mm/s moves the cost by at most 4 mm/s.
const DV_SMOOTHING_KM_S: f64 = 1.0e-6;

/// Variable layout: t_R, t₀…t₃, Δv₀…Δv₃, x₁⁻ (Moon-centred position, velocity), x₂⁻.
const N: usize = 29;
const T_R: usize = 0;
const fn t_index(k: usize) -> usize {
    1 + k
}
const fn dv_index(k: usize) -> usize {
    5 + 3 * k
}
const NODE1: usize = 17;
const NODE2: usize = 23;
/// Rows: E₁, E₂, E₃ (6 each), then the inequalities of Eq. 5.68 in Table 5.2's order.
const M: usize = 25;
const INEQUALITY_ROW: usize = 18;
const PERILUNE_ROW: usize = 24;

const INEQUALITY_NAMES: [(&str, &str); 7] = [
    ("t_R − t_MIN ≥ 0", "s"),
    ("t₁ − t₀ ≥ 0", "s"),
    ("t₂ − t₁ ≥ 0", "s"),
    ("t₃ − t₂ ≥ 0", "s"),
    ("−t₃ ≥ 0", "s"),
    ("t_MAX − (t₃ − t₁) ≥ 0", "s"),
    ("h_P − h_P,MIN ≥ 0", "km"),
];

fn variable_scale(j: usize) -> f64 {
    match j {
        0..=4 => TIME_UNIT_S,
        5..=16 => SPEED_UNIT_KM_S,
        _ if (j - NODE1) % 6 < 3 => LENGTH_UNIT_KM,
        _ => SPEED_UNIT_KM_S,
    }
}

fn row_scale(i: usize) -> f64 {
    match i {
        0..=17 if i % 6 < 3 => LENGTH_UNIT_KM,
        0..=17 => SPEED_UNIT_KM_S,
        PERILUNE_ROW => LENGTH_UNIT_KM,
        _ => TIME_UNIT_S,
    }
}

/// The parameters in physical units.
#[derive(Clone, Copy, Debug)]
struct Parameters {
    tli_to_loi0_s: f64,
    times_s: [f64; 4],
    dv_km_s: [Vector3<f64>; 4],
    /// Barycentric rotating states just before LOI-1 and LOI-2.
    node1: State,
    node2: State,
}

/// Everything `derivatives` needs from the last `evaluate`.
struct Flight {
    at_x: Vec<f64>,
    x_a: State,
    end1: State,
    end2: State,
    mid3: State,
    end3: State,
    phi1: Matrix6<f64>,
    phi2: Matrix6<f64>,
    phi3a: Matrix6<f64>,
    phi3b: Matrix6<f64>,
}

/// C Δv: a burn changes the velocity only.
fn with_burn(x: &State, dv: &Vector3<f64>) -> State {
    let mut y = *x;
    for i in 0..3 {
        y[3 + i] += dv[i];
    }
    y
}

struct FixedFreeReturnLoi<'a> {
    model: &'a CrtbpModel,
    /// The free return from TLI (time 0 here) to the flyby, dense.
    free_return: Trajectory<6>,
    free_return_span_s: f64,
    llo_state: State,
    limits: LoiLimits,
    flight: Option<Flight>,
}

impl FixedFreeReturnLoi<'_> {
    fn moon(&self) -> State {
        let m = self.model.crtbp.moon_position_km();
        State::new(m.x, m.y, m.z, 0.0, 0.0, 0.0)
    }

    fn unpack(&self, x: &[f64]) -> Parameters {
        let v = |j: usize| x[j] * variable_scale(j);
        let node = |base: usize| State::from_fn(|i, _| v(base + i)) + self.moon();
        Parameters {
            tli_to_loi0_s: v(T_R),
            times_s: std::array::from_fn(|k| v(t_index(k))),
            dv_km_s: std::array::from_fn(|k| Vector3::new(v(dv_index(k)), v(dv_index(k) + 1), v(dv_index(k) + 2))),
            node1: node(NODE1),
            node2: node(NODE2),
        }
    }

    fn pack(&self, p: &Parameters) -> Vec<f64> {
        let mut x = vec![0.0; N];
        x[T_R] = p.tli_to_loi0_s;
        for k in 0..4 {
            x[t_index(k)] = p.times_s[k];
            for i in 0..3 {
                x[dv_index(k) + i] = p.dv_km_s[k][i];
            }
        }
        let (n1, n2) = (p.node1 - self.moon(), p.node2 - self.moon());
        for i in 0..6 {
            x[NODE1 + i] = n1[i];
            x[NODE2 + i] = n2[i];
        }
        x.iter().enumerate().map(|(j, v)| v / variable_scale(j)).collect()
    }

    /// ẋ = f(x) of the CRTBP (Eq. 2.1).
    fn rate(&self, x: &State) -> Result<State, EvaluationError> {
        let (r, v) = (Vector3::new(x[0], x[1], x[2]), Vector3::new(x[3], x[4], x[5]));
        let a = self.model.crtbp.acceleration(0.0, &r, &v).map_err(|e| EvaluationError::Infeasible(e.to_string()))?;
        Ok(State::new(v.x, v.y, v.z, a.x, a.y, a.z))
    }

    fn arc(&self, from: &State, t0_s: f64, t1_s: f64) -> Result<(State, Matrix6<f64>), EvaluationError> {
        let (_, x, phi) = propagate_with_stm(&self.model.crtbp, t0_s, from, t1_s, &self.model.integrator, &mut [])
            .map_err(|e| EvaluationError::Infeasible(format!("an LOI arc could not be flown: {e}")))?;
        Ok((x, phi))
    }

    fn free_return_at(&self, t_s: f64) -> Result<State, EvaluationError> {
        self.free_return.at(t_s).ok_or_else(|| {
            EvaluationError::Infeasible(format!("t_R = {t_s:.1} s is outside the recorded free return"))
        })
    }

    fn fly(&self, x: &[f64]) -> Result<Flight, EvaluationError> {
        let p = self.unpack(x);
        let [t0, t1, t2, t3] = p.times_s;
        let x_a = self.free_return_at(p.tli_to_loi0_s)?;
        let (end1, phi1) = self.arc(&with_burn(&x_a, &p.dv_km_s[0]), t0, t1)?;
        let (end2, phi2) = self.arc(&with_burn(&p.node1, &p.dv_km_s[1]), t1, t2)?;
        let (mid3, phi3a) = self.arc(&with_burn(&p.node2, &p.dv_km_s[2]), t2, t3)?;
        let (end3, phi3b) = self.arc(&with_burn(&mid3, &p.dv_km_s[3]), t3, 0.0)?;
        Ok(Flight { at_x: x.to_vec(), x_a, end1, end2, mid3, end3, phi1, phi2, phi3a, phi3b })
    }

    /// The Moon-centred position and Moon-relative inertial velocity of a rotating state.
    fn moon_inertial(&self, x: &State) -> (Vector3<f64>, Vector3<f64>) {
        let r = Vector3::new(x[0], x[1], x[2]) - self.model.crtbp.moon_position_km();
        let omega = Vector3::new(0.0, 0.0, self.model.crtbp.omega_rad_s());
        (r, Vector3::new(x[3], x[4], x[5]) + omega.cross(&r))
    }
}

/// ∂r_p/∂r and ∂r_p/∂v of the osculating periapsis radius (seed-001 Eqs. 5.94 and 5.97), with
/// h = r × v and e the eccentricity: ∂r_p/∂r = −r_p²/(e r³) rᵀ + (v × h)ᵀ/(μe),
/// ∂r_p/∂v = −r_p²/(μe) vᵀ + (h × r)ᵀ/(μe).
pub fn periapsis_radius_gradient(mu: f64, r: &Vector3<f64>, v: &Vector3<f64>) -> (RowVector3<f64>, RowVector3<f64>) {
    let h = r.cross(v);
    let e = KeplerPeriapsis::from_state(mu, r, v);
    let (rp, ecc) = (e.radius_km, ((v.cross(&h)) / mu - r / r.norm()).norm());
    let d_r = -rp * rp / (ecc * r.norm().powi(3)) * r.transpose() + (v.cross(&h)).transpose() / (mu * ecc);
    let d_v = -rp * rp / (mu * ecc) * v.transpose() + (h.cross(r)).transpose() / (mu * ecc);
    (d_r, d_v)
}

impl NlpProblem for FixedFreeReturnLoi<'_> {
    fn n_variables(&self) -> usize {
        N
    }
    fn n_constraints(&self) -> usize {
        M
    }

    fn evaluate(&mut self, x: &[f64], c: &mut [f64]) -> Result<f64, EvaluationError> {
        let p = self.unpack(x);
        let f = self.fly(x)?;
        let [t0, t1, t2, t3] = p.times_s;
        let defects = [f.end1 - p.node1, f.end2 - p.node2, f.end3 - self.llo_state];
        for (k, d) in defects.iter().enumerate() {
            for i in 0..6 {
                c[6 * k + i] = d[i];
            }
        }
        let (r1, v1) = self.moon_inertial(&p.node1);
        let perilune_km = KeplerPeriapsis::from_state(self.model.crtbp.gm_moon_km3_s2, &r1, &v1).radius_km;
        let rows = [p.tli_to_loi0_s, t1 - t0, t2 - t1, t3 - t2, -t3, t3 - t1, perilune_km - self.model.moon_radius_km];
        c[INEQUALITY_ROW..].copy_from_slice(&rows);
        for (i, v) in c.iter_mut().enumerate() {
            *v /= row_scale(i);
        }
        self.flight = Some(f);
        let cost: f64 = p.dv_km_s.iter().map(|dv| (dv.norm_squared() + DV_SMOOTHING_KM_S.powi(2)).sqrt()).sum();
        Ok(cost / SPEED_UNIT_KM_S)
    }

    fn derivatives(&mut self, x: &[f64], g: &mut [f64], jac: &mut [f64]) -> Result<(), EvaluationError> {
        if self.flight.as_ref().is_none_or(|f| f.at_x != x) {
            self.flight = Some(self.fly(x)?);
        }
        let Some(f) = self.flight.as_ref() else { unreachable!("flown above") };
        let p = self.unpack(x);
        let mut d = nalgebra::DMatrix::<f64>::zeros(M, N);
        let velocity_columns = |phi: &Matrix6<f64>| phi.fixed_columns::<3>(3).into_owned();
        let mut put = |row: usize, col: usize, block: &nalgebra::DMatrix<f64>| {
            d.view_mut((row, col), block.shape()).copy_from(block);
        };
        let dyn6 = |m: &Matrix6<f64>| nalgebra::DMatrix::from_column_slice(6, 6, m.as_slice());
        let col = |v: &State| nalgebra::DMatrix::from_column_slice(6, 1, v.as_slice());
        let dv_cols = |m: &nalgebra::Matrix6x3<f64>| nalgebra::DMatrix::from_column_slice(6, 3, m.as_slice());
        let minus_identity = -nalgebra::DMatrix::<f64>::identity(6, 6);
        let (t1, t2, t3) = (t_index(1), t_index(2), t_index(3));
        // E₁ = φ(x_A(t_R) + CΔv₀, t₁ − t₀) − x₁⁻  (Eqs. 4.26–4.27; ∂x_A/∂t_R = ẋ_A).
        let (f_end1, f_end2, f_mid3, f_end3) = (self.rate(&f.end1)?, self.rate(&f.end2)?, self.rate(&f.mid3)?, self.rate(&f.end3)?);
        put(0, T_R, &col(&(f.phi1 * self.rate(&f.x_a)?)));
        put(0, t_index(0), &col(&-f_end1));
        put(0, t1, &col(&f_end1));
        put(0, dv_index(0), &dv_cols(&velocity_columns(&f.phi1)));
        put(0, NODE1, &minus_identity);
        // E₂ = φ(x₁⁻ + CΔv₁, t₂ − t₁) − x₂⁻.
        put(6, NODE1, &dyn6(&f.phi2));
        put(6, dv_index(1), &dv_cols(&velocity_columns(&f.phi2)));
        put(6, t1, &col(&-f_end2));
        put(6, t2, &col(&f_end2));
        put(6, NODE2, &minus_identity);
        // E₃ = φ(φ(x₂⁻ + CΔv₂, t₃ − t₂) + CΔv₃, −t₃) − x_LLO: ∂/∂t₃ = Φ(0,t₃)ẋ₃⁻ − ẋ(0)
        // = −Φ(0,t₃)Δẋ₃ (Eq. 4.27; the flow carries ẋ₃⁺ to ẋ(0)).
        let phi3 = f.phi3b * f.phi3a;
        put(12, NODE2, &dyn6(&phi3));
        put(12, dv_index(2), &dv_cols(&velocity_columns(&phi3)));
        put(12, dv_index(3), &dv_cols(&velocity_columns(&f.phi3b)));
        put(12, t2, &col(&-(f.phi3b * f_mid3)));
        put(12, t3, &col(&(f.phi3b * f_mid3 - f_end3)));
        // The time rows of Eq. 5.68 (linear).
        let r = INEQUALITY_ROW;
        d[(r, T_R)] = 1.0;
        for (k, (a, b)) in [(t_index(0), t1), (t1, t2), (t2, t3)].into_iter().enumerate() {
            d[(r + 1 + k, a)] = -1.0;
            d[(r + 1 + k, b)] = 1.0;
        }
        d[(r + 4, t3)] = -1.0;
        d[(r + 5, t1)] = -1.0;
        d[(r + 5, t3)] = 1.0;
        // h_P: Eqs. 5.94/5.97 at x₁⁻, through v_inertial = v_rot + ω × r.
        let (r1, v1) = self.moon_inertial(&p.node1);
        let (dr, dv) = periapsis_radius_gradient(self.model.crtbp.gm_moon_km3_s2, &r1, &v1);
        let w = self.model.crtbp.omega_rad_s();
        let omega_cross = Matrix3::new(0.0, -w, 0.0, w, 0.0, 0.0, 0.0, 0.0, 0.0);
        let dr_rot = dr + dv * omega_cross;
        for i in 0..3 {
            d[(PERILUNE_ROW, NODE1 + i)] = dr_rot[i];
            d[(PERILUNE_ROW, NODE1 + 3 + i)] = dv[i];
        }
        for i in 0..M {
            for j in 0..N {
                jac[i * N + j] = d[(i, j)] * variable_scale(j) / row_scale(i);
            }
        }
        g.fill(0.0);
        for k in 0..4 {
            let dv = p.dv_km_s[k];
            let norm = (dv.norm_squared() + DV_SMOOTHING_KM_S.powi(2)).sqrt();
            for i in 0..3 {
                g[dv_index(k) + i] = dv[i] / norm * variable_scale(dv_index(k) + i) / SPEED_UNIT_KM_S;
            }
        }
        Ok(())
    }
}

/// What the solver is given: budgets, and which solver.
pub struct LoiSolveOptions {
    pub nlp: NlpOptions,
}

impl Default for LoiSolveOptions {
    fn default() -> Self {
        Self { nlp: NlpOptions { max_iterations: 300, max_evaluations: 3_000, ..NlpOptions::default() } }
    }
}

fn build<'a>(
    model: &'a CrtbpModel,
    free_return: &FreeReturn,
    llo: &LunarOrbit,
    limits: LoiLimits,
) -> Result<FixedFreeReturnLoi<'a>, LoiError> {
    llo.validate()?;
    let span_s = free_return.flyby_time_s - free_return.tli.time_s;
    let (_, free_return_trajectory) =
        propagate_state_recorded(&model.crtbp, 0.0, &free_return.tli.state.to_vector6(), span_s, &model.integrator, &mut [])?;
    Ok(FixedFreeReturnLoi {
        model,
        free_return: free_return_trajectory,
        free_return_span_s: span_s,
        llo_state: llo_epoch_state(model, llo),
        limits,
        flight: None,
    })
}

fn bounds(problem: &FixedFreeReturnLoi<'_>) -> NlpBounds {
    let inf = f64::INFINITY;
    let mut variable_lower = vec![-inf; N];
    let mut variable_upper = vec![inf; N];
    variable_lower[T_R] = 0.0;
    variable_upper[T_R] = problem.free_return_span_s / TIME_UNIT_S;
    for k in 0..4 {
        // Ten days before the LLO epoch at most: a box that keeps every arc finite.
        variable_lower[t_index(k)] = -10.0 * 86_400.0 / TIME_UNIT_S;
        variable_upper[t_index(k)] = 0.0;
    }
    let l = problem.limits;
    let mut constraint_lower = vec![0.0; M];
    let mut constraint_upper = vec![0.0; M];
    let r = INEQUALITY_ROW;
    constraint_lower[r] = l.min_free_return_s / TIME_UNIT_S;
    for i in r..M {
        constraint_upper[i] = inf;
    }
    constraint_lower[r + 5] = -inf;
    constraint_upper[r + 5] = l.max_loi1_to_loi3_s / TIME_UNIT_S;
    constraint_lower[PERILUNE_ROW] = l.min_perilune_altitude_km / LENGTH_UNIT_KM;
    NlpBounds { variable_lower, variable_upper, constraint_lower, constraint_upper, linear_rows: (r..r + 6).collect() }
}

/// The optimal LOI sequence from the fixed free return (§5.2), started from the two-body
/// estimate: the multiple-shooting nodes x₁⁻ and x₂⁻ are the estimate's burns flown backward
/// from the LLO ([`fly`]), so E₂ and E₃ start satisfied and E₁ carries the estimate's mismatch.
pub fn optimize_fixed_free_return(
    model: &CrtbpModel,
    free_return: &FreeReturn,
    estimate: &TwoBodyEstimate,
    limits: LoiLimits,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<OptimalLoi, LoiError> {
    let start = LoiPlan::from_estimate(estimate);
    let flown = fly(model, free_return, &start)?;
    let mut problem = build(model, free_return, &estimate.llo, limits)?;
    let x0 = problem.pack(&Parameters {
        tli_to_loi0_s: start.tli_to_loi0_s,
        times_s: std::array::from_fn(|k| start.burns[k].time_from_llo_epoch_s),
        dv_km_s: std::array::from_fn(|k| start.burns[k].dv_km_s),
        node1: flown.states_before_burn[1],
        node2: flown.states_before_burn[2],
    });
    let bounds = bounds(&problem);
    let solution = SqpCraft.minimise(&mut problem, &bounds, &x0, &options.nlp, control)?;
    finish(model, free_return, &mut problem, &start, &bounds, solution)
}

fn finish(
    model: &CrtbpModel,
    free_return: &FreeReturn,
    problem: &mut FixedFreeReturnLoi<'_>,
    start: &LoiPlan,
    bounds: &NlpBounds,
    s: crate::solve::nlp::NlpSolution,
) -> Result<OptimalLoi, LoiError> {
    let p = problem.unpack(&s.x);
    let mut plan = start.clone();
    plan.tli_to_loi0_s = p.tli_to_loi0_s;
    for (k, b) in plan.burns.iter_mut().enumerate() {
        b.time_from_llo_epoch_s = p.times_s[k];
        b.dv_km_s = p.dv_km_s[k];
    }
    // The 17-parameter form (Eq. 5.67), flown as the seed flies it.
    let single = fly(model, free_return, &plan)?;
    for (b, r) in plan.burns.iter_mut().zip(single.burn_positions_km) {
        b.position_km = r;
    }
    let forward = forward_flight(model, free_return, &plan, &problem.llo_state)?;
    let mut c = vec![0.0; M];
    problem.evaluate(&s.x, &mut c).map_err(|e| LoiError::Geometry(format!("the optimum cannot be re-flown: {e}")))?;
    let physical: Vec<f64> = c.iter().enumerate().map(|(i, v)| v * row_scale(i)).collect();
    let continuity_defect_km = (0..18).filter(|i| i % 6 < 3).map(|i| physical[i].abs()).fold(0.0, f64::max);
    let continuity_defect_km_s = (0..18).filter(|i| i % 6 >= 3).map(|i| physical[i].abs()).fold(0.0, f64::max);
    let l = problem.limits;
    let values = [
        physical[INEQUALITY_ROW] - l.min_free_return_s,
        physical[INEQUALITY_ROW + 1],
        physical[INEQUALITY_ROW + 2],
        physical[INEQUALITY_ROW + 3],
        physical[INEQUALITY_ROW + 4],
        l.max_loi1_to_loi3_s - physical[INEQUALITY_ROW + 5],
        physical[PERILUNE_ROW] - l.min_perilune_altitude_km,
    ];
    let inequalities = INEQUALITY_NAMES
        .iter()
        .zip(values)
        .enumerate()
        .map(|(k, (&(name, unit), value))| {
            let row = INEQUALITY_ROW + k;
            let scale = row_scale(row);
            // Multipliers are in cost units (0.1 km/s) per row unit; this is km/s per s or km.
            // The t_MAX row is an upper bound on t₃ − t₁ (negative multiplier); as Table 5.2
            // writes it, t_MAX − (t₃ − t₁) ≥ 0, its multiplier is the opposite, so every
            // reported multiplier is ≥ 0 at a KKT point: the cost saved per unit of slack.
            let sign = if k == 5 { -1.0 } else { 1.0 };
            let multiplier = sign * s.constraint_multipliers.get(row).copied().unwrap_or(0.0) * SPEED_UNIT_KM_S / scale;
            let on_bound = (value / scale).abs() <= 1e3 * 1e-7_f64.max(bounds.constraint_lower[row].abs() * 1e-12);
            InequalityReport { name, value, unit, active: on_bound && multiplier != 0.0, multiplier }
        })
        .collect();
    let (r1, v1) = problem.moon_inertial(&p.node1);
    let incoming_perilune_altitude_km =
        KeplerPeriapsis::from_state(model.crtbp.gm_moon_km3_s2, &r1, &v1).radius_km - model.moon_radius_km;
    Ok(OptimalLoi {
        total_dv_km_s: plan.total_dv_km_s(),
        tli_to_llo_epoch_s: p.tli_to_loi0_s - p.times_s[0],
        incoming_perilune_altitude_km,
        inequalities,
        continuity_defect_km,
        continuity_defect_km_s,
        recheck: LoiRecheck {
            single_shooting_mismatch_km: single.mismatch_position_km.norm(),
            single_shooting_mismatch_km_s: single.mismatch_velocity_km_s.norm(),
            forward_llo_miss_km: forward.0,
            forward_llo_miss_km_s: forward.1,
        },
        iterations: s.iterations,
        function_evaluations: s.function_evaluations,
        derivative_evaluations: s.derivative_evaluations,
        plan,
    })
}

/// One forward flight from TLI: t_R on the free return, then each burn and the arc to the
/// next, ending at the LLO epoch; the miss (position km, velocity km/s) from the LLO state.
fn forward_flight(model: &CrtbpModel, free_return: &FreeReturn, plan: &LoiPlan, llo: &State) -> Result<(f64, f64), LoiError> {
    let mut y = propagate_state(
        &model.crtbp,
        0.0,
        &free_return.tli.state.to_vector6(),
        plan.tli_to_loi0_s,
        &model.integrator,
        &mut [],
    )?
    .y;
    let burns: &[LoiBurn; 4] = &plan.burns;
    for (k, b) in burns.iter().enumerate() {
        y = with_burn(&y, &b.dv_km_s);
        let next = burns.get(k + 1).map_or(0.0, |n| n.time_from_llo_epoch_s);
        y = propagate_state(&model.crtbp, b.time_from_llo_epoch_s, &y, next, &model.integrator, &mut [])?.y;
    }
    let d = y - llo;
    Ok((d.fixed_rows::<3>(0).norm(), d.fixed_rows::<3>(3).norm()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::loi::{fixed_free_return, two_body_estimate};

    /// Eq. (4.31): d = 100 sign(αβ) |α − β| / (1 + |β|); "there is usually an error if d > 2",
    /// and d < 0 is a sign error.
    fn gradient_metric(analytic: f64, numeric: f64) -> f64 {
        100.0 * (analytic * numeric).signum() * (analytic - numeric).abs() / (1.0 + numeric.abs())
    }

    #[test]
    fn eqs_5_94_and_5_97_match_central_differences() {
        let mu = 4900.0;
        let (r, v) = (Vector3::new(1800.0, -900.0, 400.0), Vector3::new(0.4, 1.9, -0.3));
        let (dr, dv) = periapsis_radius_gradient(mu, &r, &v);
        let rp = |r: &Vector3<f64>, v: &Vector3<f64>| KeplerPeriapsis::from_state(mu, r, v).radius_km;
        for i in 0..3 {
            let (hr, hv) = (1e-3, 1e-7);
            let mut e = Vector3::zeros();
            e[i] = hr;
            let fd_r = (rp(&(r + e), &v) - rp(&(r - e), &v)) / (2.0 * hr);
            e[i] = hv;
            let fd_v = (rp(&r, &(v + e)) - rp(&r, &(v - e))) / (2.0 * hv);
            assert!((dr[i] - fd_r).abs() < 1e-6 * (1.0 + fd_r.abs()), "∂r_p/∂r_{i}: {} vs {fd_r}", dr[i]);
            assert!((dv[i] - fd_v).abs() < 1e-5 * (1.0 + fd_v.abs()), "∂r_p/∂v_{i}: {} vs {fd_v}", dv[i]);
        }
    }

    /// §4.2.2.1: every entry of the analytic Jacobian (STMs, Eqs. 4.26–4.30, 5.94–5.97) against
    /// central differences, with the metric of Eq. 4.31 below 2 (and never negative where both
    /// are clearly nonzero), at the two-body start of the fixed-free-return problem.
    #[test]
    fn section_4_2_2_1_analytic_jacobian_passes_the_eq_4_31_check() {
        let (m, fr) = fixed_free_return();
        let e = two_body_estimate(&m, &fr, &LunarOrbit::SEED_EXAMPLE, 10_000.0).unwrap();
        let start = LoiPlan::from_estimate(&e);
        let flown = fly(&m, &fr, &start).unwrap();
        let mut problem = build(&m, &fr, &e.llo, LoiLimits::default()).unwrap();
        let x0 = problem.pack(&Parameters {
            tli_to_loi0_s: start.tli_to_loi0_s,
            times_s: std::array::from_fn(|k| start.burns[k].time_from_llo_epoch_s),
            // A nonzero LOI-0 so that its cost gradient is exercised too.
            dv_km_s: std::array::from_fn(|k| start.burns[k].dv_km_s + Vector3::new(0.01, -0.02, 0.005)),
            node1: flown.states_before_burn[1],
            node2: flown.states_before_burn[2],
        });
        let mut c = vec![0.0; M];
        problem.evaluate(&x0, &mut c).unwrap();
        let (mut g, mut jac) = (vec![0.0; N], vec![0.0; M * N]);
        problem.derivatives(&x0, &mut g, &mut jac).unwrap();
        let mut worst = (0.0_f64, 0, 0);
        for j in 0..N {
            let h = 1e-6;
            let (mut xp, mut xm) = (x0.clone(), x0.clone());
            xp[j] += h;
            xm[j] -= h;
            let (mut cp, mut cm) = (vec![0.0; M], vec![0.0; M]);
            let fp = problem.evaluate(&xp, &mut cp).unwrap();
            let fm = problem.evaluate(&xm, &mut cm).unwrap();
            let dg = gradient_metric(g[j], (fp - fm) / (2.0 * h));
            assert!(dg.abs() < 2.0, "∂J/∂x_{j}: d = {dg}");
            for i in 0..M {
                let numeric = (cp[i] - cm[i]) / (2.0 * h);
                let d = gradient_metric(jac[i * N + j], numeric);
                if d.abs() > worst.0.abs() {
                    worst = (d, i, j);
                }
                assert!(d.abs() < 2.0, "∂c_{i}/∂x_{j}: analytic {} numeric {numeric}, d = {d}", jac[i * N + j]);
            }
        }
        eprintln!("worst Eq. 4.31 metric {:.3e} at ∂c_{}/∂x_{}", worst.0, worst.1, worst.2);
    }

    /// Oracle 26 (§5.2.4, Table 5.1's optimal column and Table 5.2): from the two-body
    /// estimate, the optimum is 1206 m/s ± 3 with t_R = 1 day, t₃ − t₁ = 1 day and h_LOI =
    /// 100 km active, TLI → LLO epoch 94.7 h ± 0.5, times ± 200 s and ΔV components ± 0.005
    /// km/s. Ours: 1206.17 m/s (the addendum's independent multiple-shooting run: 1206.17).
    #[test]
    fn oracle_26_fixed_free_return_optimum_matches_table_5_1() {
        let (m, fr) = fixed_free_return();
        let e = two_body_estimate(&m, &fr, &LunarOrbit::SEED_EXAMPLE, 10_000.0).unwrap();
        let mut costs = Vec::new();
        let mut report = |r: &crate::solve::IterationReport| costs.push(r.objective.unwrap());
        let o = optimize_fixed_free_return(
            &m,
            &fr,
            &e,
            LoiLimits::default(),
            &LoiSolveOptions::default(),
            &mut SolveControl::reporting(&mut report),
        )
        .unwrap();
        assert!((o.total_dv_km_s * 1e3 - 1206.0).abs() < 3.0, "{} m/s", o.total_dv_km_s * 1e3);
        assert!((o.tli_to_llo_epoch_s / 3600.0 - 94.7).abs() < 0.5, "{} h", o.tli_to_llo_epoch_s / 3600.0);
        let times = [-254_660.0, -91_981.0, -62_563.0, -5_581.0];
        let dvs = [[-0.016, -0.004, 0.023], [0.005, 0.235, 0.273], [0.232, 0.011, -0.086], [0.300, 0.478, -0.086]];
        for (k, b) in o.plan.burns.iter().enumerate() {
            assert!((b.time_from_llo_epoch_s - times[k]).abs() < 200.0, "t_{k} = {}", b.time_from_llo_epoch_s);
            for i in 0..3 {
                assert!((b.dv_km_s[i] - dvs[k][i]).abs() < 0.005, "Δv_{k} = {:?}", b.dv_km_s);
            }
        }
        assert!((o.plan.tli_to_loi0_s - 86_400.0).abs() < 1e-3, "t_R = {}", o.plan.tli_to_loi0_s);
        let active: Vec<&str> = o.inequalities.iter().filter(|c| c.active).map(|c| c.name).collect();
        assert_eq!(active, ["t_R − t_MIN ≥ 0", "t_MAX − (t₃ − t₁) ≥ 0", "h_P − h_P,MIN ≥ 0"]);
        assert!(o.inequalities.iter().all(|c| c.multiplier >= 0.0), "{:?}", o.inequalities);
        assert!((o.incoming_perilune_altitude_km - 100.0).abs() < 1e-3);
        // Feasible in all three forms: the multiple-shooting defects, the seed's 17-parameter
        // continuity at LOI-0 (Eq. 5.67; Table 5.2's optimal column: 1e-4 km, 1e-9 km/s) and
        // one forward flight from TLI to the LLO.
        assert!(o.continuity_defect_km < 1e-3 && o.continuity_defect_km_s < 1e-8, "{o:?}");
        assert!(o.recheck.single_shooting_mismatch_km < 1e-3, "{:?}", o.recheck);
        assert!(o.recheck.single_shooting_mismatch_km_s < 1e-8, "{:?}", o.recheck);
        assert!(o.recheck.forward_llo_miss_km < 1e-3 && o.recheck.forward_llo_miss_km_s < 1e-8, "{:?}", o.recheck);
        // Telemetry: one report per iteration, the cost falling from the estimate's 1735 m/s.
        assert!(costs.len() > o.iterations / 2, "{} reports for {} iterations", costs.len(), o.iterations);
        assert!(costs[0] > 17.0 && *costs.last().unwrap() < 12.1, "{:?}", (costs[0], costs.last()));
    }
}

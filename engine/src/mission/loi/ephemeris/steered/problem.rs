//! The NLP of the linearly steered finite-burn LOI (seed-001 §6.2.2, Eqs. 6.28–6.29): its
//! variables, rows and their derivatives. `super` builds the start, solves and reports.
//!
//! Multiple shooting like the impulsive problem, with each impulse replaced by a burn:
//!
//! ```text
//! t_R              LOI-0 start − FRE
//! per burn k       τ_k = start − LLO epoch, d_k duration, α_k, β_k, α̇_k, β̇_k (ICRF axes)
//! x₁ … x_L        Moon-centred ICRF states at the start of every lunar burn
//! h, φ, v, t_TLI, t_EEI   the free return, as in the impulsive problem
//! ```
//!
//! The mass is known at the LLO (m_f) and each burn's mass before is m_f + ṁ Σ_{j ≥ k} d_j, so
//! the cost m₀ − m_f = ṁ Σ d_k is linear in the durations. The chain is flown forward from the
//! free return at t_R: LOI-0, coast to the first lunar burn's start (a node's defect there),
//! from the node: burn, coast to the next node, …, the last burn, coast to the LLO epoch,
//! where it must meet the LLO. A node at every lunar burn keeps the two-day coast from LOI-0
//! out of the insertion's arc: the one-burn problem flown in one piece from LOI-0 to the LLO
//! (single shooting) stalled in its first line searches.
//!
//! Derivatives are central differences of whole flights (forward differences left the SQP's
//! line searches failing in its first iterations). The burns' arcs are flown with a fixed
//! number of steps per duration, so they are smooth functions of their variables; the
//! Earth-centred free-return arcs are flown again only for the variables that move them.

use super::super::EphemerisLoiModel;
use super::super::finite::fly_in_steps;
use super::super::problem::flyby_state;
use crate::astro::conic::KeplerPeriapsis;
use crate::mission::burn::{Engine, Steering, ThrustArc};
use crate::mission::free_return::flyby::{EndConditions, end_conditions};
use crate::mission::loi::LoiLimits;
use crate::mission::loi::optimize::FreeReturnLimits;
use crate::mission::loi::optimize::problem::{LENGTH_UNIT_KM, SPEED_UNIT_KM_S, State, TIME_UNIT_S};
use crate::propagate::propagate_state;
use crate::solve::EvaluationError;
use crate::solve::nlp::{NlpBounds, NlpProblem};
use nalgebra::Vector3;

/// Units of the scaled variables beyond the impulsive layout's: durations in 100 s, steering
/// rates in 10⁻⁵ rad/s (the seed's largest is 2×10⁻⁴ deg/s), the cost in 1000 kg.
const DURATION_UNIT_S: f64 = 100.0;
const RATE_UNIT_RAD_S: f64 = 1.0e-5;
const COST_UNIT_KG: f64 = 1.0e3;
/// Burn arcs: one fixed RK5 step per this many seconds of burn, at least [`MIN_BURN_STEPS`].
const BURN_STEP_S: f64 = 2.5;
const MIN_BURN_STEPS: f64 = 8.0;
pub(super) const VARIABLES_PER_BURN: usize = 6;

/// The variables of one burn, physical units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(in crate::mission::loi::ephemeris) struct BurnVariables {
    pub start_from_llo_s: f64,
    pub duration_s: f64,
    pub steering: Steering,
}

/// All variables, physical units.
#[derive(Clone, Debug, PartialEq)]
pub(in crate::mission::loi::ephemeris) struct SteeredParameters {
    pub loi0_from_fre_s: f64,
    /// LOI-0, then the lunar burns.
    pub burns: Vec<BurnVariables>,
    /// At the start of every lunar burn.
    pub nodes: Vec<State>,
    pub flyby_altitude_km: f64,
    pub flyby_latitude_rad: f64,
    pub flyby_velocity_rtn_km_s: Vector3<f64>,
    pub tli_from_fre_s: f64,
    pub eei_from_fre_s: f64,
}

impl SteeredParameters {
    pub fn llo_from_fre_s(&self) -> f64 {
        self.loi0_from_fre_s - self.burns[0].start_from_llo_s
    }
}

/// The free-return arcs, Earth-centred: flyby → t_R, → TLI, → EEI.
#[derive(Clone, Debug)]
pub(in crate::mission::loi::ephemeris) struct EarthArcs {
    pub flyby: State,
    pub at_loi0: State,
    pub tli: State,
    pub eei: State,
}

/// The LOI chain, Moon-centred ICRF.
#[derive(Clone, Debug)]
pub(in crate::mission::loi::ephemeris) struct Chain {
    /// The state at each burn's start, as flown (for a burn with a node: the arc's end, which
    /// the defect compares with the node).
    pub at_burn_start: Vec<State>,
    /// At the LLO epoch, and the LLO's state there.
    pub at_llo_epoch: State,
    pub llo: State,
}

pub(in crate::mission::loi::ephemeris) struct SteeredProblem<'a> {
    pub model: &'a EphemerisLoiModel,
    pub engine: Engine,
    pub delivered_mass_kg: f64,
    /// x₄^rtn, as in the impulsive problem.
    pub llo_rtn: State,
    pub limits: LoiLimits,
    pub free_return: FreeReturnLimits,
    /// Lunar burns (1 or 3).
    pub lunar_burns: usize,
    /// Calls of `evaluate` and `derivatives`, and SQP runs (counted by the caller).
    pub evaluations: usize,
    pub derivative_evaluations: usize,
    pub solver_runs: usize,
}

impl SteeredProblem<'_> {
    pub(super) fn burns(&self) -> usize {
        self.lunar_burns + 1
    }
    pub(super) fn node_base(&self) -> usize {
        1 + VARIABLES_PER_BURN * self.burns()
    }
    pub(super) fn flyby_base(&self) -> usize {
        self.node_base() + 6 * self.lunar_burns
    }
    pub fn n(&self) -> usize {
        self.flyby_base() + 7
    }
    pub(super) fn inequality_row(&self) -> usize {
        6 * (self.lunar_burns + 1)
    }
    /// h_P ≥ h_MIN, then the free-return rows.
    pub(super) fn perilune_row(&self) -> usize {
        self.inequality_row() + 2 + self.burns()
    }
    pub fn m(&self) -> usize {
        self.perilune_row() + 8
    }

    pub(super) fn variable_scale(&self, j: usize) -> f64 {
        let (nodes, flyby) = (self.node_base(), self.flyby_base());
        match j {
            0 => TIME_UNIT_S,
            j if j < nodes => match (j - 1) % VARIABLES_PER_BURN {
                0 => TIME_UNIT_S,
                1 => DURATION_UNIT_S,
                2 | 3 => 1.0,
                _ => RATE_UNIT_RAD_S,
            },
            j if j < flyby => {
                if (j - nodes) % 6 < 3 {
                    LENGTH_UNIT_KM
                } else {
                    SPEED_UNIT_KM_S
                }
            }
            j => match j - flyby {
                0 => LENGTH_UNIT_KM,
                1 => 1.0,
                2..=4 => SPEED_UNIT_KM_S,
                _ => TIME_UNIT_S,
            },
        }
    }

    pub(super) fn row_scale(&self, i: usize) -> f64 {
        let p = self.perilune_row();
        match i {
            i if i < self.inequality_row() => {
                if i % 6 < 3 {
                    LENGTH_UNIT_KM
                } else {
                    SPEED_UNIT_KM_S
                }
            }
            i if i < p => TIME_UNIT_S,
            i if i == p || i == p + 1 || i == p + 4 || i == p + 7 => LENGTH_UNIT_KM,
            i if i == p + 2 || i == p + 5 => 1.0,
            _ => TIME_UNIT_S,
        }
    }

    pub fn unpack(&self, x: &[f64]) -> SteeredParameters {
        let v = |j: usize| x[j] * self.variable_scale(j);
        let burns = (0..self.burns())
            .map(|k| {
                let b = 1 + VARIABLES_PER_BURN * k;
                BurnVariables {
                    start_from_llo_s: v(b),
                    duration_s: v(b + 1),
                    steering: Steering::linear([v(b + 2), v(b + 3), v(b + 4), v(b + 5)]),
                }
            })
            .collect();
        let nodes = (0..self.lunar_burns).map(|k| State::from_fn(|i, _| v(self.node_base() + 6 * k + i))).collect();
        let f = self.flyby_base();
        SteeredParameters {
            loi0_from_fre_s: v(0),
            burns,
            nodes,
            flyby_altitude_km: v(f),
            flyby_latitude_rad: v(f + 1),
            flyby_velocity_rtn_km_s: Vector3::new(v(f + 2), v(f + 3), v(f + 4)),
            tli_from_fre_s: v(f + 5),
            eei_from_fre_s: v(f + 6),
        }
    }

    pub fn pack(&self, p: &SteeredParameters) -> Vec<f64> {
        let mut x = vec![0.0; self.n()];
        x[0] = p.loi0_from_fre_s;
        for (k, b) in p.burns.iter().enumerate() {
            let base = 1 + VARIABLES_PER_BURN * k;
            x[base] = b.start_from_llo_s;
            x[base + 1] = b.duration_s;
            x[base + 2..base + VARIABLES_PER_BURN].copy_from_slice(&b.steering.linear_parameters());
        }
        for (k, node) in p.nodes.iter().enumerate() {
            let base = self.node_base() + 6 * k;
            x[base..base + 6].copy_from_slice(node.as_slice());
        }
        let f = self.flyby_base();
        x[f] = p.flyby_altitude_km;
        x[f + 1] = p.flyby_latitude_rad;
        x[f + 2..f + 5].copy_from_slice(p.flyby_velocity_rtn_km_s.as_slice());
        x[f + 5] = p.tli_from_fre_s;
        x[f + 6] = p.eei_from_fre_s;
        x.iter().enumerate().map(|(j, v)| v / self.variable_scale(j)).collect()
    }

    /// Burn k's mass before it: m_f + ṁ Σ_{j ≥ k} d_j.
    pub fn mass_before_kg(&self, p: &SteeredParameters, k: usize) -> f64 {
        self.delivered_mass_kg + self.engine.mass_flow_kg_s() * p.burns[k..].iter().map(|b| b.duration_s).sum::<f64>()
    }

    pub(super) fn earth_arc(&self, from: &State, t0_s: f64, t1_s: f64) -> Result<State, EvaluationError> {
        let fr = &self.model.free_return;
        Ok(propagate_state(&fr.dynamics, t0_s, from, t1_s, &fr.integrator, &mut [])
            .map_err(|e| EvaluationError::Infeasible(format!("a free-return arc could not be flown: {e}")))?
            .y)
    }

    /// The free-return arcs.
    fn fly_earth(&self, p: &SteeredParameters) -> Result<EarthArcs, EvaluationError> {
        let fre = self.model.free_return_epoch_s();
        let flyby = flyby_state(self.model, p.flyby_altitude_km, p.flyby_latitude_rad, &p.flyby_velocity_rtn_km_s).0;
        Ok(EarthArcs {
            flyby,
            at_loi0: self.earth_arc(&flyby, fre, fre + p.loi0_from_fre_s)?,
            tli: self.earth_arc(&flyby, fre, fre + p.tli_from_fre_s)?,
            eei: self.earth_arc(&flyby, fre, fre + p.eei_from_fre_s)?,
        })
    }

    /// Burn k's start epoch (TDB s): the LLO epoch + τ_k.
    pub fn burn_start_s(&self, p: &SteeredParameters, k: usize) -> f64 {
        self.model.free_return_epoch_s() + p.llo_from_fre_s() + p.burns[k].start_from_llo_s
    }

    /// One burn flown from `from` at its start.
    pub fn burn_arc(&self, p: &SteeredParameters, k: usize, from: &State) -> Result<State, EvaluationError> {
        let b = &p.burns[k];
        let arc = self.thrust_arc(b.steering, self.burn_start_s(p, k), self.mass_before_kg(p, k));
        fly_in_steps(&arc, from, arc.start_epoch_s, arc.start_epoch_s + b.duration_s, burn_steps(b.duration_s))
    }

    pub(super) fn thrust_arc(&self, steering: Steering, start_epoch_s: f64, start_mass_kg: f64) -> ThrustArc<'_> {
        ThrustArc { gravity: &self.model.moon_centred, engine: self.engine, steering, start_epoch_s, start_mass_kg }
    }

    pub(super) fn coast(&self, from: &State, t0_s: f64, t1_s: f64) -> Result<State, EvaluationError> {
        let options = &self.model.free_return.integrator;
        Ok(propagate_state(&self.model.moon_centred, t0_s, from, t1_s, options, &mut [])
            .map_err(|e| EvaluationError::Infeasible(format!("an LOI arc could not be flown: {e}")))?
            .y)
    }

    /// The chain from `x_a`, the free return at t_R seen from the Moon; `with_nodes` false
    /// flies straight through (the forward re-check).
    pub fn fly_chain(&self, p: &SteeredParameters, x_a: &State, with_nodes: bool) -> Result<Chain, EvaluationError> {
        let fre = self.model.free_return_epoch_s();
        let llo_epoch = fre + p.llo_from_fre_s();
        let start = |k: usize| llo_epoch + p.burns[k].start_from_llo_s;
        let mut at_burn_start = Vec::new();
        let mut x = *x_a;
        for k in 0..self.burns() {
            at_burn_start.push(x);
            if with_nodes && k >= 1 {
                x = p.nodes[k - 1];
            }
            x = self.burn_arc(p, k, &x)?;
            let end_s = if k + 1 < self.burns() { start(k + 1) } else { llo_epoch };
            x = self.coast(&x, start(k) + p.burns[k].duration_s, end_s)?;
        }
        let (llo, _) = self.model.moon_at(llo_epoch)?.rtn_state(&self.llo_rtn);
        Ok(Chain { at_burn_start, at_llo_epoch: x, llo })
    }

    pub(super) fn x_a(&self, p: &SteeredParameters, earth: &EarthArcs) -> Result<State, EvaluationError> {
        let t_r = self.model.free_return_epoch_s() + p.loi0_from_fre_s;
        Ok(earth.at_loi0 - self.model.moon_at(t_r)?.state)
    }

    /// Altitude and flight-path angle at an Earth end.
    pub fn earth_end(&self, x: &State) -> EndConditions {
        end_conditions(
            &Vector3::new(x[0], x[1], x[2]),
            &Vector3::new(x[3], x[4], x[5]),
            self.model.free_return.earth_radius_km,
        )
    }

    /// The rows, physical units.
    pub fn physical_rows(&self, p: &SteeredParameters, earth: &EarthArcs, chain: &Chain) -> Vec<f64> {
        let mut c = vec![0.0; self.m()];
        let mut defects: Vec<State> = (1..=self.lunar_burns).map(|k| chain.at_burn_start[k] - p.nodes[k - 1]).collect();
        defects.push(chain.at_llo_epoch - chain.llo);
        for (k, d) in defects.iter().enumerate() {
            c[6 * k..6 * k + 6].copy_from_slice(d.as_slice());
        }
        let r = self.inequality_row();
        c[r] = p.loi0_from_fre_s - p.tli_from_fre_s;
        let end_from_llo = |k: usize| p.burns[k].start_from_llo_s + p.burns[k].duration_s;
        for k in 0..self.burns() {
            let next = p.burns.get(k + 1).map_or(0.0, |b| b.start_from_llo_s);
            c[r + 1 + k] = next - end_from_llo(k);
        }
        c[r + 1 + self.burns()] = end_from_llo(self.burns() - 1) - p.burns[1].start_from_llo_s;
        let mu_moon = self.model.moon_centred.gm_moon_km3_s2;
        let moon_radius_km = self.model.free_return.moon_radius_km;
        let periapsis_altitude = |x: &State| {
            let (r, v) = (Vector3::new(x[0], x[1], x[2]), Vector3::new(x[3], x[4], x[5]));
            KeplerPeriapsis::from_state(mu_moon, &r, &v).radius_km - moon_radius_km
        };
        let row = self.perilune_row();
        c[row] = periapsis_altitude(&p.nodes[0]);
        let (tli, eei) = (self.earth_end(&earth.tli), self.earth_end(&earth.eei));
        c[row + 1] = tli.altitude_km;
        c[row + 2] = tli.flight_path_rad;
        c[row + 3] = p.eei_from_fre_s - p.tli_from_fre_s;
        c[row + 4] = eei.altitude_km;
        c[row + 5] = eei.flight_path_rad;
        c[row + 6] = p.llo_from_fre_s() - p.tli_from_fre_s;
        let m = &self.model.free_return.moon;
        let flyby = earth.flyby;
        let relative = State::from_fn(|i, _| flyby[i] - if i < 3 { m.position_km[i] } else { m.velocity_km_s[i - 3] });
        c[row + 7] = periapsis_altitude(&relative);
        c
    }

    /// m₀ − m_f = ṁ Σ d_k (kg).
    pub fn propellant_kg(&self, p: &SteeredParameters) -> f64 {
        self.mass_before_kg(p, 0) - self.delivered_mass_kg
    }

    fn scaled_rows(&self, p: &SteeredParameters, earth: &EarthArcs, chain: &Chain) -> Vec<f64> {
        let mut c = self.physical_rows(p, earth, chain);
        for (i, v) in c.iter_mut().enumerate() {
            *v /= self.row_scale(i);
        }
        c
    }

    pub(super) fn flights(&self, x: &[f64]) -> Result<(EarthArcs, Chain), EvaluationError> {
        let p = self.unpack(x);
        let earth = self.fly_earth(&p)?;
        let chain = self.fly_chain(&p, &self.x_a(&p, &earth)?, true)?;
        Ok((earth, chain))
    }

    pub fn bounds(&self) -> NlpBounds {
        let inf = f64::INFINITY;
        let (n, m) = (self.n(), self.m());
        let (mut variable_lower, mut variable_upper) = (vec![-inf; n], vec![inf; n]);
        let ten_days = 10.0 * crate::mission::loi::optimize::problem::DAY_S / TIME_UNIT_S;
        for k in 0..self.burns() {
            let b = 1 + VARIABLES_PER_BURN * k;
            (variable_lower[b], variable_upper[b]) = (-ten_days, 0.0);
            variable_lower[b + 1] = 0.0;
        }
        variable_lower[0] = -ten_days;
        variable_upper[0] = ten_days;
        let f = self.flyby_base();
        variable_lower[f] = 0.0;
        (variable_lower[f + 1], variable_upper[f + 1]) = (-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
        (variable_lower[f + 5], variable_upper[f + 5]) = (-ten_days, 0.0);
        (variable_lower[f + 6], variable_upper[f + 6]) = (0.0, ten_days);
        let (mut lower, mut upper) = (vec![0.0; m], vec![0.0; m]);
        let r = self.inequality_row();
        upper[r..].fill(inf);
        let (l, fr) = (self.limits, self.free_return);
        let deg = std::f64::consts::PI / 180.0;
        let mut set = |row: usize, (a, b): (f64, f64)| {
            lower[row] = a / self.row_scale(row);
            upper[row] = b / self.row_scale(row);
        };
        set(r, (l.min_free_return_s, inf));
        set(r + 1 + self.burns(), (-inf, l.max_loi1_to_loi3_s));
        let row = self.perilune_row();
        set(row, (l.min_perilune_altitude_km, inf));
        set(row + 1, fr.tli_altitude_km);
        set(row + 2, (fr.tli_flight_path_deg.0 * deg, fr.tli_flight_path_deg.1 * deg));
        set(row + 3, (-inf, fr.max_round_trip_s));
        set(row + 4, fr.eei_altitude_km);
        set(row + 5, (fr.eei_flight_path_deg.0 * deg, fr.eei_flight_path_deg.1 * deg));
        set(row + 6, (-inf, fr.max_tli_to_llo_s.unwrap_or(inf)));
        set(row + 7, (l.min_perilune_altitude_km, inf));
        let mut linear_rows: Vec<usize> = (r..row).collect();
        linear_rows.extend([row + 3, row + 6]);
        NlpBounds { variable_lower, variable_upper, constraint_lower: lower, constraint_upper: upper, linear_rows }
    }

    /// The time rows are linear: their Jacobian is written exactly (the solver checks that a
    /// declared linear row does not change, and a difference quotient would).
    fn linear_rows_exactly(&self, jac: &mut [f64]) {
        let n = self.n();
        let (r, row, f) = (self.inequality_row(), self.perilune_row(), self.flyby_base());
        let start = |k: usize| 1 + VARIABLES_PER_BURN * k;
        let (t_r, t_tli, t_eei) = (0, f + 5, f + 6);
        let last = self.burns() - 1;
        let mut rows: Vec<(usize, Vec<(usize, f64)>)> = vec![(r, vec![(t_r, 1.0), (t_tli, -1.0)])];
        for k in 0..self.burns() {
            let mut terms = vec![(start(k), -1.0), (start(k) + 1, -1.0)];
            if k < last {
                terms.push((start(k + 1), 1.0));
            }
            rows.push((r + 1 + k, terms));
        }
        rows.push((r + 1 + self.burns(), vec![(start(last), 1.0), (start(last) + 1, 1.0), (start(1), -1.0)]));
        rows.push((row + 3, vec![(t_eei, 1.0), (t_tli, -1.0)]));
        rows.push((row + 6, vec![(t_r, 1.0), (start(0), -1.0), (t_tli, -1.0)]));
        for (i, terms) in rows {
            jac[i * n..(i + 1) * n].fill(0.0);
            for (j, d) in terms {
                jac[i * n + j] += d * self.variable_scale(j) / self.row_scale(i);
            }
        }
    }

    fn cost(&self, p: &SteeredParameters) -> f64 {
        self.propellant_kg(p) / COST_UNIT_KG
    }
}

impl NlpProblem for SteeredProblem<'_> {
    fn n_variables(&self) -> usize {
        self.n()
    }
    fn n_constraints(&self) -> usize {
        self.m()
    }

    fn evaluate(&mut self, x: &[f64], c: &mut [f64]) -> Result<f64, EvaluationError> {
        let p = self.unpack(x);
        self.evaluations += 1;
        let (earth, chain) = self.flights(x)?;
        c.copy_from_slice(&self.scaled_rows(&p, &earth, &chain));
        Ok(self.cost(&p))
    }

    fn derivatives(&mut self, x: &[f64], g: &mut [f64], jac: &mut [f64]) -> Result<(), EvaluationError> {
        self.derivative_evaluations += 1;
        let d = self.physical_jacobian(x)?;
        let n = self.n();
        for i in 0..self.m() {
            for j in 0..n {
                jac[i * n + j] = d[(i, j)] * self.variable_scale(j) / self.row_scale(i);
            }
        }
        self.linear_rows_exactly(jac);
        g.fill(0.0);
        let per_second = self.engine.mass_flow_kg_s() / COST_UNIT_KG;
        for k in 0..self.burns() {
            let j = 2 + VARIABLES_PER_BURN * k;
            g[j] = per_second * self.variable_scale(j);
        }
        Ok(())
    }
}

/// Fixed RK5 steps for a burn of `duration_s`: one per [`BURN_STEP_S`], at least
/// [`MIN_BURN_STEPS`].
pub(super) fn burn_steps(duration_s: f64) -> f64 {
    (duration_s / BURN_STEP_S).ceil().max(MIN_BURN_STEPS)
}

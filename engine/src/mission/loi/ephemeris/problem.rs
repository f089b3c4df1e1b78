//! The multiple-shooting NLP of the ephemeris LOI (seed-001 §6.1, Eqs. 6.1–6.4): its variables,
//! rows and their STM derivatives. `super` builds it, solves it and reports.
//!
//! The layout is the CRTBP general problem's (36 variables), read in the ephemeris model:
//!
//! ```text
//! t_R          LOI-0 epoch − FRE          (the seed's t_R = t₀: time continuity is built in)
//! τ₀ … τ₃      burn epochs − LLO epoch    (the LLO epoch t₄ = FRE + t_R − τ₀)
//! Δv₀ … Δv₃    ICRF
//! x₁⁻, x₂⁻     Moon-centred ICRF states before LOI-1 and LOI-2
//! h, φ, v      the flyby on the far side of the vertical plane at the FRE, v in rtn axes
//! t_TLI, t_EEI epochs − FRE
//! ```
//!
//! The free return is flown Earth-centred (ICRF axes) from the flyby: backward to LOI-0 and on
//! to TLI, forward to EEI. The LOI arcs are flown Moon-centred: from LOI-0 to LOI-1 and from each
//! node to the next, the last one to the LLO epoch, where the LLO's state is fixed in rtn axes
//! (x₄ = K x₄^rtn, Eqs. 6.9–6.10). The model is not autonomous, so an arc depends on its two
//! epochs, not on their difference: ∂φ/∂t_a = −Φ f(x_a, t_a), ∂φ/∂t_b = f(x_b, t_b).

use super::EphemerisLoiModel;
use crate::astro::conic::KeplerPeriapsis;
use crate::astro::forces::Dynamics;
use crate::mission::free_return::flyby::end_conditions;
use crate::mission::loi::LoiLimits;
use crate::mission::loi::optimize::FreeReturnLimits;
use crate::mission::loi::optimize::periapsis_radius_gradient;
/// h_FR ≥ h_MIN (Eq. 6.4): the osculating lunar periapsis of the flyby state.
pub(super) use crate::mission::loi::optimize::problem::FLYBY_PERIAPSIS_ROW;
use crate::mission::loi::optimize::problem::{
    DAY_S, EEI_ALTITUDE_ROW, EEI_FLIGHT_PATH_ROW, FLYBY_VARIABLES, H, INEQUALITY_ROW, LENGTH_UNIT_KM, NODE1, NODE2,
    PERILUNE_ROW, PHI, ROUND_TRIP_ROW, SPEED_UNIT_KM_S, State, T_EEI, T_R, T_TLI, TIME_UNIT_S, TLI_ALTITUDE_ROW,
    TLI_FLIGHT_PATH_ROW, TLI_TO_LLO_ROW, V_FLYBY, dv_index, layout_row_scale, layout_variable_scale, pack_loi_block,
    scaled_derivatives, smoothed_cost, t_index, with_burn,
};
use crate::propagate::propagate_with_stm;
use crate::solve::EvaluationError;
use crate::solve::nlp::{NlpBounds, NlpProblem};
use nalgebra::{DMatrix, Matrix3, Matrix6, Matrix6x5, SMatrix, Vector3};

/// What the LOI minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LoiObjective {
    /// Σ|Δvᵢ| (Eq. 6.1).
    #[default]
    MinimumDv,
    /// Eq. (6.23): Σ|Δvᵢ| + t_MIN/(t_R − t_TLI) (km/s, t_MIN = 1 day): one over the days spent on
    /// the free return before LOI-0 is worth 1 km/s.
    DvAndFreeReturnTime,
}

impl LoiObjective {
    /// The time term (km/s) for `on_free_return_s` = t_R − t_TLI.
    pub fn time_term_km_s(self, on_free_return_s: f64) -> f64 {
        match self {
            LoiObjective::MinimumDv => 0.0,
            LoiObjective::DvAndFreeReturnTime => DAY_S / on_free_return_s,
        }
    }

    /// Its derivative with respect to t_R − t_TLI (km/s per s).
    fn time_term_slope(self, on_free_return_s: f64) -> f64 {
        match self {
            LoiObjective::MinimumDv => 0.0,
            LoiObjective::DvAndFreeReturnTime => -DAY_S / (on_free_return_s * on_free_return_s),
        }
    }
}

const ROWS: usize = FLYBY_PERIAPSIS_ROW + 1;

/// Rows of ∂(epoch)/∂(t_R, τ₀, τ₁, τ₂, τ₃).
type EpochGradient = SMatrix<f64, 1, 5>;
/// ∂(state)/∂(t_R, τ₀, τ₁, τ₂, τ₃).
type TimeColumns = SMatrix<f64, 6, 5>;

/// The parameters in physical units (times from the FRE or the LLO epoch, as in the layout).
#[derive(Clone, Copy, Debug)]
pub(super) struct Parameters {
    pub loi0_from_fre_s: f64,
    pub times_from_llo_s: [f64; 4],
    pub dv_km_s: [Vector3<f64>; 4],
    /// Moon-centred ICRF.
    pub nodes: [State; 2],
    pub flyby_altitude_km: f64,
    pub flyby_latitude_rad: f64,
    /// rtn axes, the velocity seen in them (as the ephemeris free returns define it).
    pub flyby_velocity_rtn_km_s: Vector3<f64>,
    pub tli_from_fre_s: f64,
    pub eei_from_fre_s: f64,
}

impl Parameters {
    /// The LLO epoch t₄ − FRE.
    pub fn llo_from_fre_s(&self) -> f64 {
        self.loi0_from_fre_s - self.times_from_llo_s[0]
    }

    /// Burn k's epoch − FRE.
    pub fn burn_from_fre_s(&self, k: usize) -> f64 {
        self.llo_from_fre_s() + self.times_from_llo_s[k]
    }
}

/// One arc: where it starts and ends (absolute TDB seconds), its end state and Φ.
pub(super) struct Arc {
    pub start: State,
    start_epoch_s: f64,
    pub end: State,
    end_epoch_s: f64,
    phi: Matrix6<f64>,
}

/// Everything `derivatives` needs from the last `evaluate`.
pub(super) struct Flight {
    at_x: Vec<f64>,
    /// Earth-centred flyby state and ∂x_F/∂(h, φ, v).
    flyby: State,
    d_flyby: Matrix6x5<f64>,
    /// Earth-centred: the free return at LOI-0, at TLI, at EEI.
    to_loi0: Arc,
    pub tli: Arc,
    pub eei: Arc,
    /// The geocentric Moon's state rate at LOI-0 (v, a).
    moon_rate_at_loi0: State,
    /// Moon-centred LOI arcs: LOI-0 → LOI-1, LOI-1 → LOI-2, LOI-2 → LOI-3, LOI-3 → LLO epoch.
    pub loi: [Arc; 4],
    /// The LLO state at t₄ and its rate dK/dt x₄^rtn (Eq. 6.13).
    pub llo: State,
    llo_rate: State,
}

pub(super) struct EphemerisLoiProblem<'a> {
    pub model: &'a EphemerisLoiModel,
    pub objective: LoiObjective,
    /// x₄^rtn: the LLO at its ascending node, Moon-centred, rtn axes (inertial velocity).
    pub llo_rtn: State,
    pub limits: LoiLimits,
    pub free_return: FreeReturnLimits,
    pub flight: Option<Flight>,
}

impl EphemerisLoiProblem<'_> {
    pub fn n(&self) -> usize {
        FLYBY_VARIABLES
    }

    pub fn m(&self) -> usize {
        ROWS
    }

    pub fn variable_scale(&self, j: usize) -> f64 {
        layout_variable_scale(j)
    }

    pub fn row_scale(&self, i: usize) -> f64 {
        layout_row_scale(i)
    }

    pub fn unpack(&self, x: &[f64]) -> Parameters {
        let v = |j: usize| x[j] * self.variable_scale(j);
        let node = |base: usize| State::from_fn(|i, _| v(base + i));
        Parameters {
            loi0_from_fre_s: v(T_R),
            times_from_llo_s: std::array::from_fn(|k| v(t_index(k))),
            dv_km_s: std::array::from_fn(|k| Vector3::new(v(dv_index(k)), v(dv_index(k) + 1), v(dv_index(k) + 2))),
            nodes: [node(NODE1), node(NODE2)],
            flyby_altitude_km: v(H),
            flyby_latitude_rad: v(PHI),
            flyby_velocity_rtn_km_s: Vector3::new(v(V_FLYBY), v(V_FLYBY + 1), v(V_FLYBY + 2)),
            tli_from_fre_s: v(T_TLI),
            eei_from_fre_s: v(T_EEI),
        }
    }

    pub fn pack(&self, p: &Parameters) -> Vec<f64> {
        let mut x = vec![0.0; self.n()];
        pack_loi_block(&mut x, p.loi0_from_fre_s, &p.times_from_llo_s, &p.dv_km_s, [&p.nodes[0], &p.nodes[1]]);
        x[H] = p.flyby_altitude_km;
        x[PHI] = p.flyby_latitude_rad;
        for i in 0..3 {
            x[V_FLYBY + i] = p.flyby_velocity_rtn_km_s[i];
        }
        x[T_TLI] = p.tli_from_fre_s;
        x[T_EEI] = p.eei_from_fre_s;
        x.iter().enumerate().map(|(j, v)| v / self.variable_scale(j)).collect()
    }

    /// The Earth-centred flyby state and ∂x_F/∂(h, φ, v) ([`flyby_state`]).
    pub fn flyby_state(&self, p: &Parameters) -> (State, Matrix6x5<f64>) {
        flyby_state(self.model, p.flyby_altitude_km, p.flyby_latitude_rad, &p.flyby_velocity_rtn_km_s)
    }

    /// ẋ = f(x, t) Earth-centred or Moon-centred.
    fn rate(dynamics: &dyn Dynamics, t_s: f64, x: &State) -> Result<State, EvaluationError> {
        let (r, v) = (Vector3::new(x[0], x[1], x[2]), Vector3::new(x[3], x[4], x[5]));
        let a = dynamics.acceleration(t_s, &r, &v).map_err(|e| EvaluationError::Infeasible(e.to_string()))?;
        Ok(State::new(v.x, v.y, v.z, a.x, a.y, a.z))
    }

    fn arc(&self, dynamics: &dyn Dynamics, from: &State, a_s: f64, b_s: f64) -> Result<Arc, EvaluationError> {
        let (_, end, phi) = propagate_with_stm(dynamics, a_s, from, b_s, &self.model.free_return.integrator, &mut [])
            .map_err(|e| EvaluationError::Infeasible(format!("an arc could not be flown: {e}")))?;
        Ok(Arc { start: *from, start_epoch_s: a_s, end, end_epoch_s: b_s, phi })
    }

    fn fly(&self, x: &[f64]) -> Result<Flight, EvaluationError> {
        let p = self.unpack(x);
        let fre = self.model.free_return_epoch_s();
        let (earth, moon) = (&self.model.free_return.dynamics, &self.model.moon_centred);
        let (flyby, d_flyby) = self.flyby_state(&p);
        let loi0_epoch = fre + p.loi0_from_fre_s;
        let to_loi0 = self.arc(earth, &flyby, fre, loi0_epoch)?;
        let tli = self.arc(earth, &to_loi0.end, loi0_epoch, fre + p.tli_from_fre_s)?;
        let eei = self.arc(earth, &flyby, fre, fre + p.eei_from_fre_s)?;
        let moon_at_loi0 = self.model.moon_at(loi0_epoch)?;
        let x_a = to_loi0.end - moon_at_loi0.state;
        let epoch = |k: usize| fre + p.burn_from_fre_s(k);
        let llo_epoch = fre + p.llo_from_fre_s();
        let arc1 = self.arc(moon, &with_burn(&x_a, &p.dv_km_s[0]), loi0_epoch, epoch(1))?;
        let arc2 = self.arc(moon, &with_burn(&p.nodes[0], &p.dv_km_s[1]), epoch(1), epoch(2))?;
        let arc3 = self.arc(moon, &with_burn(&p.nodes[1], &p.dv_km_s[2]), epoch(2), epoch(3))?;
        let arc4 = self.arc(moon, &with_burn(&arc3.end, &p.dv_km_s[3]), epoch(3), llo_epoch)?;
        let at_llo = self.model.moon_at(llo_epoch)?;
        let (llo, llo_rate) = at_llo.rtn_state(&self.llo_rtn);
        Ok(Flight {
            at_x: x.to_vec(),
            flyby,
            d_flyby,
            to_loi0,
            tli,
            eei,
            moon_rate_at_loi0: moon_at_loi0.rate,
            loi: [arc1, arc2, arc3, arc4],
            llo,
            llo_rate,
        })
    }

    /// Altitude and flight-path angle at an Earth end (Earth-centred, inertial velocity).
    pub fn earth_end(&self, x: &State) -> crate::mission::free_return::flyby::EndConditions {
        end_conditions(
            &Vector3::new(x[0], x[1], x[2]),
            &Vector3::new(x[3], x[4], x[5]),
            self.model.free_return.earth_radius_km,
        )
    }

    /// The flyby's Moon-relative position and velocity (ICRF).
    pub fn flyby_moon_relative(&self, flyby: &State) -> (Vector3<f64>, Vector3<f64>) {
        let m = &self.model.free_return.moon;
        (
            Vector3::new(flyby[0], flyby[1], flyby[2]) - m.position_km,
            Vector3::new(flyby[3], flyby[4], flyby[5]) - m.velocity_km_s,
        )
    }

    pub fn bounds(&self) -> NlpBounds {
        let inf = f64::INFINITY;
        let (n, m) = (self.n(), self.m());
        let (mut variable_lower, mut variable_upper) = (vec![-inf; n], vec![inf; n]);
        let ten_days = 10.0 * DAY_S / TIME_UNIT_S;
        for k in 0..4 {
            (variable_lower[t_index(k)], variable_upper[t_index(k)]) = (-ten_days, 0.0);
        }
        // t_FR − t_TLI ≥ 0 and t_EEI − t_FR ≥ 0 (Eq. 6.4) as the signs of t_TLI and t_EEI. LOI-0
        // may come after the flyby epoch (Eq. 6.4 does not order t_R and t_FR; the
        // multi-objective cost of Eq. 6.23 wants it late).
        (variable_lower[T_R], variable_upper[T_R]) = (-ten_days, ten_days);
        (variable_lower[T_TLI], variable_upper[T_TLI]) = (-ten_days, 0.0);
        (variable_lower[T_EEI], variable_upper[T_EEI]) = (0.0, ten_days);
        variable_lower[H] = 0.0;
        (variable_lower[PHI], variable_upper[PHI]) = (-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
        let (l, f) = (self.limits, self.free_return);
        let (mut constraint_lower, mut constraint_upper) = (vec![0.0; m], vec![0.0; m]);
        let r = INEQUALITY_ROW;
        constraint_upper[r..].fill(inf);
        let deg = std::f64::consts::PI / 180.0;
        let mut set = |row: usize, (a, b): (f64, f64)| {
            constraint_lower[row] = a;
            constraint_upper[row] = b;
        };
        set(r, (l.min_free_return_s / TIME_UNIT_S, inf));
        set(r + 5, (-inf, l.max_loi1_to_loi3_s / TIME_UNIT_S));
        set(PERILUNE_ROW, (l.min_perilune_altitude_km / LENGTH_UNIT_KM, inf));
        set(FLYBY_PERIAPSIS_ROW, (l.min_perilune_altitude_km / LENGTH_UNIT_KM, inf));
        let km = |(a, b): (f64, f64)| (a / LENGTH_UNIT_KM, b / LENGTH_UNIT_KM);
        set(TLI_ALTITUDE_ROW, km(f.tli_altitude_km));
        set(TLI_FLIGHT_PATH_ROW, (f.tli_flight_path_deg.0 * deg, f.tli_flight_path_deg.1 * deg));
        set(ROUND_TRIP_ROW, (-inf, f.max_round_trip_s / TIME_UNIT_S));
        set(EEI_ALTITUDE_ROW, km(f.eei_altitude_km));
        set(EEI_FLIGHT_PATH_ROW, (f.eei_flight_path_deg.0 * deg, f.eei_flight_path_deg.1 * deg));
        set(TLI_TO_LLO_ROW, (-inf, f.max_tli_to_llo_s.map_or(inf, |t| t / TIME_UNIT_S)));
        let mut linear_rows: Vec<usize> = (r..r + 6).collect();
        linear_rows.extend([ROUND_TRIP_ROW, TLI_TO_LLO_ROW]);
        NlpBounds { variable_lower, variable_upper, constraint_lower, constraint_upper, linear_rows }
    }
}

/// The Earth-centred flyby state x_F = x_M + [R r_MP; R v + ω × R r_MP], r_MP = (R_M + h)
/// (cos φ, 0, sin φ) in rtn axes at the FRE (§6.1.3), and ∂x_F/∂(h, φ, v).
pub(super) fn flyby_state(
    model: &EphemerisLoiModel,
    altitude_km: f64,
    latitude_rad: f64,
    velocity_rtn_km_s: &Vector3<f64>,
) -> (State, Matrix6x5<f64>) {
    let fr = &model.free_return;
    let (rot, omega) = (fr.rtn_to_icrf, fr.rtn_rate_rad_s);
    let rho = fr.moon_radius_km + altitude_km;
    let (s, c) = latitude_rad.sin_cos();
    let r_mp = rot * Vector3::new(rho * c, 0.0, rho * s);
    let v_mp = rot * velocity_rtn_km_s + omega.cross(&r_mp);
    let d_r = [rot * Vector3::new(c, 0.0, s), rot * Vector3::new(-rho * s, 0.0, rho * c)];
    let mut d = Matrix6x5::zeros();
    for (k, dr) in d_r.iter().enumerate() {
        let dv = omega.cross(dr);
        for i in 0..3 {
            d[(i, k)] = dr[i];
            d[(3 + i, k)] = dv[i];
        }
    }
    for k in 0..3 {
        for i in 0..3 {
            d[(3 + i, 2 + k)] = rot[(i, k)];
        }
    }
    let (m_r, m_v) = (fr.moon.position_km, fr.moon.velocity_km_s);
    let r = m_r + r_mp;
    let v = m_v + v_mp;
    (State::new(r.x, r.y, r.z, v.x, v.y, v.z), d)
}

/// ∂(epoch)/∂(t_R, τ₀ … τ₃): LOI-0 at FRE + t_R; burn k ≥ 1 at FRE + t_R − τ₀ + τ_k; the LLO
/// epoch at FRE + t_R − τ₀ (`k` = 4).
fn epoch_gradient(k: usize) -> EpochGradient {
    let mut g = EpochGradient::zeros();
    g[0] = 1.0;
    if k > 0 {
        g[1] = -1.0;
        if k < 4 {
            g[1 + k] += 1.0;
        }
    }
    g
}

impl NlpProblem for EphemerisLoiProblem<'_> {
    fn n_variables(&self) -> usize {
        self.n()
    }
    fn n_constraints(&self) -> usize {
        self.m()
    }

    fn evaluate(&mut self, x: &[f64], c: &mut [f64]) -> Result<f64, EvaluationError> {
        let p = self.unpack(x);
        let f = self.fly(x)?;
        let [t0, t1, t2, t3] = p.times_from_llo_s;
        let defects = [f.loi[0].end - p.nodes[0], f.loi[1].end - p.nodes[1], f.loi[3].end - f.llo];
        for (k, d) in defects.iter().enumerate() {
            for i in 0..6 {
                c[6 * k + i] = d[i];
            }
        }
        let n1 = p.nodes[0];
        let mu_moon = self.model.moon_centred.gm_moon_km3_s2;
        let perilune_km = KeplerPeriapsis::from_state(
            mu_moon,
            &Vector3::new(n1[0], n1[1], n1[2]),
            &Vector3::new(n1[3], n1[4], n1[5]),
        )
        .radius_km;
        let moon_radius_km = self.model.free_return.moon_radius_km;
        let on_free_return = p.loi0_from_fre_s - p.tli_from_fre_s;
        let rows = [on_free_return, t1 - t0, t2 - t1, t3 - t2, -t3, t3 - t1, perilune_km - moon_radius_km];
        c[INEQUALITY_ROW..=PERILUNE_ROW].copy_from_slice(&rows);
        let (tli, eei) = (self.earth_end(&f.tli.end), self.earth_end(&f.eei.end));
        c[TLI_ALTITUDE_ROW] = tli.altitude_km;
        c[TLI_FLIGHT_PATH_ROW] = tli.flight_path_rad;
        c[ROUND_TRIP_ROW] = p.eei_from_fre_s - p.tli_from_fre_s;
        c[EEI_ALTITUDE_ROW] = eei.altitude_km;
        c[EEI_FLIGHT_PATH_ROW] = eei.flight_path_rad;
        c[TLI_TO_LLO_ROW] = p.llo_from_fre_s() - p.tli_from_fre_s;
        let (r_mp, v_mp) = self.flyby_moon_relative(&f.flyby);
        c[FLYBY_PERIAPSIS_ROW] = KeplerPeriapsis::from_state(mu_moon, &r_mp, &v_mp).radius_km - moon_radius_km;
        for (i, v) in c.iter_mut().enumerate() {
            *v /= self.row_scale(i);
        }
        self.flight = Some(f);
        Ok(smoothed_cost(&p.dv_km_s) + self.objective.time_term_km_s(on_free_return) / SPEED_UNIT_KM_S)
    }

    fn derivatives(&mut self, x: &[f64], g: &mut [f64], jac: &mut [f64]) -> Result<(), EvaluationError> {
        if self.flight.as_ref().is_none_or(|f| f.at_x != x) {
            self.flight = Some(self.fly(x)?);
        }
        let Some(f) = self.flight.as_ref() else { unreachable!("flown above") };
        let p = self.unpack(x);
        let (n, m) = (self.n(), self.m());
        let (earth, moon) = (&self.model.free_return.dynamics, &self.model.moon_centred);
        let mut d = DMatrix::<f64>::zeros(m, n);
        fn put<const R: usize, const C: usize>(d: &mut DMatrix<f64>, row: usize, col: usize, b: &SMatrix<f64, R, C>) {
            d.view_mut((row, col), (R, C)).copy_from(b);
        }
        let velocity_columns = |m: &Matrix6<f64>| m.fixed_columns::<3>(3).into_owned();
        let identity = Matrix6::<f64>::identity();
        // An arc's end moves with its epochs: ∂x_b = Φ ∂x_a + f(x_b, t_b) ∂t_b − Φ f(x_a, t_a) ∂t_a.
        let carry = |arc: &Arc, d_start: &TimeColumns, a: usize, b: usize| -> Result<TimeColumns, EvaluationError> {
            let f_b = Self::rate(moon, arc.end_epoch_s, &arc.end)?;
            let f_a = Self::rate(moon, arc.start_epoch_s, &arc.start)?;
            Ok(arc.phi * d_start + f_b * epoch_gradient(b) - arc.phi * f_a * epoch_gradient(a))
        };
        // x_A = x_FR(t_R) − x_M(t_R): ∂x_A/∂t_R = f_E(x_FR, t_R) − ẋ_M(t_R).
        let d_x_a =
            (Self::rate(earth, f.to_loi0.end_epoch_s, &f.to_loi0.end)? - f.moon_rate_at_loi0) * epoch_gradient(0);
        let [a1, a2, a3, a4] = &f.loi;
        let d_end1 = carry(a1, &d_x_a, 0, 1)?;
        let d_end2 = carry(a2, &TimeColumns::zeros(), 1, 2)?;
        let d_mid3 = carry(a3, &TimeColumns::zeros(), 2, 3)?;
        let d_end3 = carry(a4, &d_mid3, 3, 4)? - f.llo_rate * epoch_gradient(4);
        // E₁ = φ(x_A + Δv₀) − x₁⁻.
        put(&mut d, 0, T_R, &d_end1);
        put(&mut d, 0, dv_index(0), &velocity_columns(&a1.phi));
        put(&mut d, 0, NODE1, &-identity);
        put(&mut d, 0, H, &(a1.phi * f.to_loi0.phi * f.d_flyby));
        // E₂ = φ(x₁⁻ + Δv₁) − x₂⁻.
        put(&mut d, 6, T_R, &d_end2);
        put(&mut d, 6, NODE1, &a2.phi);
        put(&mut d, 6, dv_index(1), &velocity_columns(&a2.phi));
        put(&mut d, 6, NODE2, &-identity);
        // E₃ = φ(φ(x₂⁻ + Δv₂) + Δv₃) − K(t₄) x₄^rtn (Eqs. 6.6–6.21).
        let phi3 = a4.phi * a3.phi;
        put(&mut d, 12, T_R, &d_end3);
        put(&mut d, 12, NODE2, &phi3);
        put(&mut d, 12, dv_index(2), &velocity_columns(&phi3));
        put(&mut d, 12, dv_index(3), &velocity_columns(&a4.phi));
        // The time rows of Eq. 6.4 (linear).
        let r = INEQUALITY_ROW;
        d[(r, T_R)] = 1.0;
        d[(r, T_TLI)] = -1.0;
        let (t1, t3) = (t_index(1), t_index(3));
        for k in 0..3 {
            d[(r + 1 + k, t_index(k))] = -1.0;
            d[(r + 1 + k, t_index(k + 1))] = 1.0;
        }
        d[(r + 4, t3)] = -1.0;
        d[(r + 5, t1)] = -1.0;
        d[(r + 5, t3)] = 1.0;
        // h_P at x₁⁻ (Eqs. 5.94/5.97; the node is already Moon-centred inertial).
        let n1 = p.nodes[0];
        let mu_moon = moon.gm_moon_km3_s2;
        let (dr, dv) =
            periapsis_radius_gradient(mu_moon, &Vector3::new(n1[0], n1[1], n1[2]), &Vector3::new(n1[3], n1[4], n1[5]));
        for i in 0..3 {
            d[(PERILUNE_ROW, NODE1 + i)] = dr[i];
            d[(PERILUNE_ROW, NODE1 + 3 + i)] = dv[i];
        }
        // TLI and EEI ends: x_TLI = φ(x_F, t_TLI) does not depend on t_R.
        let ends = [
            (&f.tli, f.tli.phi * f.to_loi0.phi, T_TLI, TLI_ALTITUDE_ROW, TLI_FLIGHT_PATH_ROW),
            (&f.eei, f.eei.phi, T_EEI, EEI_ALTITUDE_ROW, EEI_FLIGHT_PATH_ROW),
        ];
        for (arc, phi, time_column, altitude_row, flight_path_row) in ends {
            let end = self.earth_end(&arc.end);
            let rate = Self::rate(earth, arc.end_epoch_s, &arc.end)?;
            for (row, grad) in [(altitude_row, end.d_altitude), (flight_path_row, end.d_flight_path)] {
                put(&mut d, row, H, &(grad * phi * f.d_flyby));
                d[(row, time_column)] = (grad * rate)[0];
            }
        }
        d[(ROUND_TRIP_ROW, T_EEI)] = 1.0;
        d[(ROUND_TRIP_ROW, T_TLI)] = -1.0;
        d[(TLI_TO_LLO_ROW, T_R)] = 1.0;
        d[(TLI_TO_LLO_ROW, t_index(0))] = -1.0;
        d[(TLI_TO_LLO_ROW, T_TLI)] = -1.0;
        let (r_mp, v_mp) = self.flyby_moon_relative(&f.flyby);
        let (dr, dv) = periapsis_radius_gradient(mu_moon, &r_mp, &v_mp);
        let mut grad = SMatrix::<f64, 1, 6>::zeros();
        for i in 0..3 {
            grad[i] = dr[i];
            grad[3 + i] = dv[i];
        }
        put(&mut d, FLYBY_PERIAPSIS_ROW, H, &(grad * f.d_flyby));
        scaled_derivatives(&p.dv_km_s, &d, |j| self.variable_scale(j), |i| self.row_scale(i), g, jac);
        let slope = self.objective.time_term_slope(p.loi0_from_fre_s - p.tli_from_fre_s) / SPEED_UNIT_KM_S;
        g[T_R] += slope * self.variable_scale(T_R);
        g[T_TLI] -= slope * self.variable_scale(T_TLI);
        Ok(())
    }
}

/// The rtn axes at an epoch (Eqs. 2.31–2.34, 6.5): R, and the state rate of the geocentric Moon.
pub(super) struct MoonAt {
    /// Geocentric Moon, ICRF.
    pub state: State,
    /// (v, a), a from central differences of the ephemeris velocity (§6.1.4).
    pub rate: State,
    pub rtn_to_icrf: Matrix3<f64>,
    /// Angular velocity of the rtn axes (ICRF components).
    pub omega_rad_s: Vector3<f64>,
}

impl MoonAt {
    /// K x^rtn (Eq. 6.9) and its time derivative K̇ x^rtn = ω × (K x^rtn) per half (Eq. 6.13).
    pub fn rtn_state(&self, x_rtn: &State) -> (State, State) {
        let r = self.rtn_to_icrf * Vector3::new(x_rtn[0], x_rtn[1], x_rtn[2]);
        let v = self.rtn_to_icrf * Vector3::new(x_rtn[3], x_rtn[4], x_rtn[5]);
        let (dr, dv) = (self.omega_rad_s.cross(&r), self.omega_rad_s.cross(&v));
        (State::new(r.x, r.y, r.z, v.x, v.y, v.z), State::new(dr.x, dr.y, dr.z, dv.x, dv.y, dv.z))
    }
}

//! The multiple-shooting NLP of the LOI optimisation: its variables, rows, units, and their
//! values and STM derivatives. `super` builds it, solves it and reports.

use super::LoiLimits;
use crate::astro::conic::KeplerPeriapsis;
use crate::astro::forces::Dynamics;
use crate::mission::free_return::CrtbpModel;
use crate::mission::free_return::flyby::end_conditions;
use crate::propagate::{Trajectory, propagate_with_stm};
use crate::solve::EvaluationError;
use crate::solve::nlp::{NlpBounds, NlpProblem};
use nalgebra::{DMatrix, Matrix3, Matrix6, RowVector3, Vector3};

use super::free_returns::symmetric_velocity;
pub use super::free_returns::{FreeReturnLimits, SymmetricLimits, SymmetricType};

// The 36-variable layout, its rows and units, shared with the DE421 problem.
pub(in crate::mission::loi) use super::layout::*;

/// Where the LOI's outbound arc comes from.
pub(super) enum Outbound {
    /// The fixed free return (§5.2), recorded once from TLI (time 0); t_R is from TLI.
    Fixed { trajectory: Trajectory<6>, span_s: f64 },
    /// A free return through the flyby state (h, φ, v) on the far-side meridian (§5.4), t_R
    /// from the flyby; `free_return` false drops the EEI rows (the no-free-return case, §5.4's
    /// 943 m/s).
    Flyby { limits: FreeReturnLimits, free_return: bool },
    /// A symmetric free return (§5.3) through the flyby (h, φ, v) perpendicular to the x̂ẑ
    /// plane: EEI flown forward from the flyby, TLI its image K·x_EEI (the TLI → flyby leg is
    /// never integrated); t_R from the flyby, as in the general case. The variables v_y, v_z and
    /// t_TLI of the layout are fixed (v_x holds the speed; t_TLI = −t_EEI).
    Symmetric(SymmetricLimits),
}

/// The parameters in physical units.
#[derive(Clone, Copy, Debug)]
pub(super) struct Parameters {
    pub tli_to_loi0_s: f64,
    pub times_s: [f64; 4],
    pub dv_km_s: [Vector3<f64>; 4],
    /// Barycentric rotating states just before LOI-1 and LOI-2.
    pub node1: State,
    pub node2: State,
    pub flyby: Option<FlybyParameters>,
}

impl Parameters {
    /// A plan's times and burns with the given nodes; t_R from the flyby when the flyby is a
    /// parameter (Eq. 5.139).
    pub fn from_plan(plan: &super::LoiPlan, nodes: [State; 2], flyby: Option<FlybyParameters>) -> Self {
        Self {
            tli_to_loi0_s: plan.tli_to_loi0_s + flyby.map_or(0.0, |f| f.tli_from_flyby_s),
            times_s: std::array::from_fn(|k| plan.burns[k].time_from_llo_epoch_s),
            dv_km_s: std::array::from_fn(|k| plan.burns[k].dv_km_s),
            node1: nodes[0],
            node2: nodes[1],
            flyby,
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub(super) struct FlybyParameters {
    pub altitude_km: f64,
    /// The latitude; for a symmetric type 1, the azimuth north of west.
    pub latitude_rad: f64,
    pub velocity_km_s: Vector3<f64>,
    pub tli_from_flyby_s: f64,
    pub eei_from_flyby_s: f64,
}

/// The free-return arcs of a flyby outbound.
pub(super) struct FreeReturnFlight {
    pub tli: State,
    pub eei: Option<State>,
    /// Φ(t_R, 0), Φ(t_TLI, 0), Φ(t_EEI, 0) from the flyby; ∂x_F/∂(h, φ, v).
    phi_a: Matrix6<f64>,
    phi_tli: Matrix6<f64>,
    phi_eei: Matrix6<f64>,
    d_flyby: nalgebra::Matrix6x5<f64>,
    /// Symmetric: Φ(t_R, t_TLI) from the image state, and the image.
    image: Option<(Matrix6<f64>, &'static [f64; 6])>,
}

/// Everything `derivatives` needs from the last `evaluate`.
pub(super) struct Flight {
    at_x: Vec<f64>,
    pub x_a: State,
    end1: State,
    end2: State,
    mid3: State,
    end3: State,
    phi1: Matrix6<f64>,
    phi2: Matrix6<f64>,
    phi3a: Matrix6<f64>,
    phi3b: Matrix6<f64>,
    pub free_return: Option<FreeReturnFlight>,
}

/// C Δv: a burn changes the velocity only.
pub(in crate::mission::loi) fn with_burn(x: &State, dv: &Vector3<f64>) -> State {
    let mut y = *x;
    for i in 0..3 {
        y[3 + i] += dv[i];
    }
    y
}

pub(super) struct LoiProblem<'a> {
    pub model: &'a CrtbpModel,
    pub outbound: Outbound,
    pub llo_state: State,
    pub limits: LoiLimits,
    pub flight: Option<Flight>,
}

impl LoiProblem<'_> {
    pub fn n(&self) -> usize {
        match self.outbound {
            Outbound::Fixed { .. } => LOI_VARIABLES,
            Outbound::Flyby { .. } | Outbound::Symmetric(_) => FLYBY_VARIABLES,
        }
    }

    pub fn m(&self) -> usize {
        match self.outbound {
            Outbound::Fixed { .. } => LOI_ROWS,
            Outbound::Flyby { .. } | Outbound::Symmetric(_) => FLYBY_ROWS,
        }
    }

    pub fn variable_scale(&self, j: usize) -> f64 {
        layout_variable_scale(j)
    }

    pub fn row_scale(&self, i: usize) -> f64 {
        layout_row_scale(i)
    }

    fn moon(&self) -> State {
        let m = self.model.crtbp.moon_position_km();
        State::new(m.x, m.y, m.z, 0.0, 0.0, 0.0)
    }

    pub fn unpack(&self, x: &[f64]) -> Parameters {
        let v = |j: usize| x[j] * self.variable_scale(j);
        let node = |base: usize| State::from_fn(|i, _| v(base + i)) + self.moon();
        Parameters {
            tli_to_loi0_s: v(T_R),
            times_s: std::array::from_fn(|k| v(t_index(k))),
            dv_km_s: std::array::from_fn(|k| Vector3::new(v(dv_index(k)), v(dv_index(k) + 1), v(dv_index(k) + 2))),
            node1: node(NODE1),
            node2: node(NODE2),
            flyby: (x.len() == FLYBY_VARIABLES).then(|| match self.outbound {
                Outbound::Symmetric(l) => FlybyParameters {
                    altitude_km: v(H),
                    latitude_rad: v(PHI),
                    velocity_km_s: symmetric_velocity(l.kind, v(PHI), v(V_FLYBY)),
                    tli_from_flyby_s: -v(T_EEI),
                    eei_from_flyby_s: v(T_EEI),
                },
                _ => FlybyParameters {
                    altitude_km: v(H),
                    latitude_rad: v(PHI),
                    velocity_km_s: Vector3::new(v(V_FLYBY), v(V_FLYBY + 1), v(V_FLYBY + 2)),
                    tli_from_flyby_s: v(T_TLI),
                    eei_from_flyby_s: v(T_EEI),
                },
            }),
        }
    }

    pub fn pack(&self, p: &Parameters) -> Vec<f64> {
        let mut x = vec![0.0; self.n()];
        let (n1, n2) = (p.node1 - self.moon(), p.node2 - self.moon());
        pack_loi_block(&mut x, p.tli_to_loi0_s, &p.times_s, &p.dv_km_s, [&n1, &n2]);
        if let (Some(f), true) = (p.flyby, x.len() == FLYBY_VARIABLES) {
            x[H] = f.altitude_km;
            x[PHI] = f.latitude_rad;
            if matches!(self.outbound, Outbound::Symmetric(_)) {
                x[V_FLYBY] = f.velocity_km_s.norm();
            } else {
                for i in 0..3 {
                    x[V_FLYBY + i] = f.velocity_km_s[i];
                }
            }
            x[T_TLI] = f.tli_from_flyby_s;
            x[T_EEI] = f.eei_from_flyby_s;
        }
        x.iter().enumerate().map(|(j, v)| v / self.variable_scale(j)).collect()
    }

    /// The flyby state x_F = [r_M + (R_M + h)(cos φ, 0, sin φ); v] (the far-side meridian,
    /// §5.4) and its derivatives with respect to (h, φ, v).
    pub fn flyby_state(&self, f: &FlybyParameters) -> (State, nalgebra::Matrix6x5<f64>) {
        let rho = self.model.moon_radius_km + f.altitude_km;
        let (s, c) = f.latitude_rad.sin_cos();
        let r = self.model.crtbp.moon_position_km() + Vector3::new(rho * c, 0.0, rho * s);
        let v = f.velocity_km_s;
        let mut d = nalgebra::Matrix6x5::zeros();
        d[(0, 0)] = c;
        d[(2, 0)] = s;
        d[(0, 1)] = -rho * s;
        d[(2, 1)] = rho * c;
        for i in 0..3 {
            d[(3 + i, 2 + i)] = 1.0;
        }
        (State::new(r.x, r.y, r.z, v.x, v.y, v.z), d)
    }

    /// The symmetric flyby state and its derivatives with respect to (h, φ, v) (§5.3's
    /// ∂x_FR1/∂h = e₁, ∂x_FR2/∂h = [cos φ, 0, sin φ, 0, 0, 0], ∂x_FR1/∂φ = [0, 0, 0, 0, v sin φ,
    /// v cos φ], ∂x_FR2/∂φ = [−(R_M + h) sin φ, 0, (R_M + h) cos φ, 0, 0, 0], ∂x/∂v = [0; v̂]).
    pub fn symmetric_flyby_state(
        &self,
        kind: SymmetricType,
        altitude_km: f64,
        angle_rad: f64,
        speed_km_s: f64,
    ) -> (State, nalgebra::Matrix6x5<f64>) {
        let rho = self.model.moon_radius_km + altitude_km;
        let (s, c) = angle_rad.sin_cos();
        let mut d = nalgebra::Matrix6x5::zeros();
        let r_mp = match kind {
            SymmetricType::Type1 => {
                d[(0, 0)] = 1.0;
                d[(4, 1)] = speed_km_s * s;
                d[(5, 1)] = speed_km_s * c;
                Vector3::new(rho, 0.0, 0.0)
            }
            SymmetricType::Type2 => {
                d[(0, 0)] = c;
                d[(2, 0)] = s;
                d[(0, 1)] = -rho * s;
                d[(2, 1)] = rho * c;
                Vector3::new(rho * c, 0.0, rho * s)
            }
        };
        let v = symmetric_velocity(kind, angle_rad, speed_km_s);
        for i in 0..3 {
            d[(3 + i, 2)] = v[i] / speed_km_s;
        }
        let r = self.model.crtbp.moon_position_km() + r_mp;
        (State::new(r.x, r.y, r.z, v.x, v.y, v.z), d)
    }

    /// ẋ = f(x) of the CRTBP (Eq. 2.1).
    pub fn rate(&self, x: &State) -> Result<State, EvaluationError> {
        let (r, v) = (Vector3::new(x[0], x[1], x[2]), Vector3::new(x[3], x[4], x[5]));
        let a = self.model.crtbp.acceleration(0.0, &r, &v).map_err(|e| EvaluationError::Infeasible(e.to_string()))?;
        Ok(State::new(v.x, v.y, v.z, a.x, a.y, a.z))
    }

    fn arc(&self, from: &State, t0_s: f64, t1_s: f64) -> Result<(State, Matrix6<f64>), EvaluationError> {
        let (_, x, phi) = propagate_with_stm(&self.model.crtbp, t0_s, from, t1_s, &self.model.integrator, &mut [])
            .map_err(|e| EvaluationError::Infeasible(format!("an arc could not be flown: {e}")))?;
        Ok((x, phi))
    }

    /// The state where LOI-0 is made (before it), and the free-return arcs behind it.
    fn outbound(&self, p: &Parameters) -> Result<(State, Option<FreeReturnFlight>), EvaluationError> {
        match (&self.outbound, p.flyby) {
            (Outbound::Fixed { trajectory, .. }, _) => {
                let x = trajectory.at(p.tli_to_loi0_s).ok_or_else(|| {
                    EvaluationError::Infeasible(format!("t_R = {:.1} s is outside the free return", p.tli_to_loi0_s))
                })?;
                Ok((x, None))
            }
            (Outbound::Flyby { free_return, .. }, Some(f)) => {
                let (x_f, d_flyby) = self.flyby_state(&f);
                let (x_a, phi_a) = self.arc(&x_f, 0.0, p.tli_to_loi0_s)?;
                // TLI is on the same backward flight, beyond LOI-0: Φ(t_TLI, 0) = Φ(t_TLI, t_R) Φ(t_R, 0).
                let (tli, phi_ta) = self.arc(&x_a, p.tli_to_loi0_s, f.tli_from_flyby_s)?;
                let (eei, phi_eei) = if *free_return {
                    let (e, phi) = self.arc(&x_f, 0.0, f.eei_from_flyby_s)?;
                    (Some(e), phi)
                } else {
                    (None, Matrix6::zeros())
                };
                Ok((
                    x_a,
                    Some(FreeReturnFlight { tli, eei, phi_a, phi_tli: phi_ta * phi_a, phi_eei, d_flyby, image: None }),
                ))
            }
            (Outbound::Symmetric(l), Some(f)) => {
                let (x_f, d_flyby) =
                    self.symmetric_flyby_state(l.kind, f.altitude_km, f.latitude_rad, f.velocity_km_s.norm());
                let (eei, phi_eei) = self.arc(&x_f, 0.0, f.eei_from_flyby_s)?;
                let k = l.kind.image();
                let tli = crate::mission::free_return::image::apply(k, &eei);
                let (x_a, phi_ta) = self.arc(&tli, f.tli_from_flyby_s, p.tli_to_loi0_s)?;
                let flight = FreeReturnFlight {
                    tli,
                    eei: Some(eei),
                    phi_a: Matrix6::zeros(),
                    phi_tli: Matrix6::zeros(),
                    phi_eei,
                    d_flyby,
                    image: Some((phi_ta, k)),
                };
                Ok((x_a, Some(flight)))
            }
            (Outbound::Flyby { .. } | Outbound::Symmetric(_), None) => {
                unreachable!("a flyby problem has flyby parameters")
            }
        }
    }

    fn fly(&self, x: &[f64]) -> Result<Flight, EvaluationError> {
        let p = self.unpack(x);
        let [t0, t1, t2, t3] = p.times_s;
        let (x_a, free_return) = self.outbound(&p)?;
        let (end1, phi1) = self.arc(&with_burn(&x_a, &p.dv_km_s[0]), t0, t1)?;
        let (end2, phi2) = self.arc(&with_burn(&p.node1, &p.dv_km_s[1]), t1, t2)?;
        let (mid3, phi3a) = self.arc(&with_burn(&p.node2, &p.dv_km_s[2]), t2, t3)?;
        let (end3, phi3b) = self.arc(&with_burn(&mid3, &p.dv_km_s[3]), t3, 0.0)?;
        Ok(Flight { at_x: x.to_vec(), x_a, end1, end2, mid3, end3, phi1, phi2, phi3a, phi3b, free_return })
    }

    /// The Moon-centred position and Moon-relative inertial velocity of a rotating state.
    pub fn moon_inertial(&self, x: &State) -> (Vector3<f64>, Vector3<f64>) {
        let r = Vector3::new(x[0], x[1], x[2]) - self.model.crtbp.moon_position_km();
        let omega = Vector3::new(0.0, 0.0, self.model.crtbp.omega_rad_s());
        (r, Vector3::new(x[3], x[4], x[5]) + omega.cross(&r))
    }

    /// Altitude and flight-path angle at an Earth end, the rotating velocity (as the chapter-3
    /// free returns measure them).
    pub fn earth_end(&self, x: &State) -> crate::mission::free_return::flyby::EndConditions {
        let r_ep = Vector3::new(x[0], x[1], x[2]) - self.model.crtbp.earth_position_km();
        end_conditions(&r_ep, &Vector3::new(x[3], x[4], x[5]), self.model.earth_radius_km)
    }

    pub fn bounds(&self, x0: &[f64]) -> NlpBounds {
        let inf = f64::INFINITY;
        let (n, m) = (self.n(), self.m());
        let (mut variable_lower, mut variable_upper) = (vec![-inf; n], vec![inf; n]);
        // Ten days at most on any arc: a box that keeps every propagation finite.
        let ten_days = 10.0 * DAY_S / TIME_UNIT_S;
        for k in 0..4 {
            variable_lower[t_index(k)] = -ten_days;
            variable_upper[t_index(k)] = 0.0;
        }
        let l = self.limits;
        let (mut constraint_lower, mut constraint_upper) = (vec![0.0; m], vec![0.0; m]);
        let r = INEQUALITY_ROW;
        constraint_lower[r] = l.min_free_return_s / TIME_UNIT_S;
        constraint_upper[r..].fill(inf);
        constraint_lower[r + 5] = -inf;
        constraint_upper[r + 5] = l.max_loi1_to_loi3_s / TIME_UNIT_S;
        constraint_lower[PERILUNE_ROW] = l.min_perilune_altitude_km / LENGTH_UNIT_KM;
        let mut linear_rows: Vec<usize> = (r..r + 6).collect();
        match &self.outbound {
            Outbound::Fixed { span_s, .. } => {
                variable_lower[T_R] = 0.0;
                variable_upper[T_R] = span_s / TIME_UNIT_S;
            }
            Outbound::Symmetric(l) => {
                (variable_lower[T_R], variable_upper[T_R]) = (-ten_days, 0.0);
                variable_lower[H] = self.limits.min_perilune_altitude_km / LENGTH_UNIT_KM;
                (variable_lower[PHI], variable_upper[PHI]) =
                    (-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
                (variable_lower[V_FLYBY], variable_upper[V_FLYBY]) = (0.1 / SPEED_UNIT_KM_S, 5.0 / SPEED_UNIT_KM_S);
                for j in [V_FLYBY + 1, V_FLYBY + 2, T_TLI] {
                    (variable_lower[j], variable_upper[j]) = (x0[j], x0[j]);
                }
                (variable_lower[T_EEI], variable_upper[T_EEI]) = (0.0, ten_days);
                let deg = std::f64::consts::PI / 180.0;
                let mut set = |row: usize, (a, b): (f64, f64)| {
                    constraint_lower[row] = a;
                    constraint_upper[row] = b;
                };
                set(TLI_ALTITUDE_ROW, (0.0, inf));
                set(TLI_FLIGHT_PATH_ROW, (0.0, inf));
                set(ROUND_TRIP_ROW, (-inf, l.max_round_trip_s / TIME_UNIT_S));
                let h = l.eei_altitude_km / LENGTH_UNIT_KM;
                set(EEI_ALTITUDE_ROW, (h, h));
                set(EEI_FLIGHT_PATH_ROW, (l.eei_flight_path_deg * deg, l.eei_flight_path_deg * deg));
                set(TLI_TO_LLO_ROW, (-inf, inf));
                linear_rows.extend([ROUND_TRIP_ROW, TLI_TO_LLO_ROW]);
            }
            Outbound::Flyby { limits: f, free_return } => {
                (variable_lower[T_R], variable_upper[T_R]) = (-ten_days, 0.0);
                variable_lower[H] = l.min_perilune_altitude_km / LENGTH_UNIT_KM;
                (variable_lower[PHI], variable_upper[PHI]) =
                    (-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
                (variable_lower[T_TLI], variable_upper[T_TLI]) = (-ten_days, 0.0);
                (variable_lower[T_EEI], variable_upper[T_EEI]) = (0.0, ten_days);
                let range = |(a, b): (f64, f64), s: f64| (a / s, b / s);
                let deg = std::f64::consts::PI / 180.0;
                let mut set = |row: usize, (a, b): (f64, f64)| {
                    constraint_lower[row] = a;
                    constraint_upper[row] = b;
                };
                set(TLI_ALTITUDE_ROW, range(f.tli_altitude_km, LENGTH_UNIT_KM));
                set(TLI_FLIGHT_PATH_ROW, (f.tli_flight_path_deg.0 * deg, f.tli_flight_path_deg.1 * deg));
                set(TLI_TO_LLO_ROW, (-inf, f.max_tli_to_llo_s.map_or(inf, |t| t / TIME_UNIT_S)));
                linear_rows.push(TLI_TO_LLO_ROW);
                if *free_return {
                    set(ROUND_TRIP_ROW, (-inf, f.max_round_trip_s / TIME_UNIT_S));
                    set(EEI_ALTITUDE_ROW, range(f.eei_altitude_km, LENGTH_UNIT_KM));
                    set(EEI_FLIGHT_PATH_ROW, (f.eei_flight_path_deg.0 * deg, f.eei_flight_path_deg.1 * deg));
                    linear_rows.push(ROUND_TRIP_ROW);
                } else {
                    // No return leg: t_EEI stays where it started and its rows are free.
                    (variable_lower[T_EEI], variable_upper[T_EEI]) = (x0[T_EEI], x0[T_EEI]);
                    for row in [ROUND_TRIP_ROW, EEI_ALTITUDE_ROW, EEI_FLIGHT_PATH_ROW] {
                        set(row, (-inf, inf));
                    }
                }
            }
        }
        NlpBounds { variable_lower, variable_upper, constraint_lower, constraint_upper, linear_rows }
    }
}

/// ∂r_p/∂r and ∂r_p/∂v of the osculating periapsis radius (seed-001 Eqs. 5.94 and 5.97), with
/// h = r × v and e the eccentricity: ∂r_p/∂r = −r_p²/(e r³) rᵀ + (v × h)ᵀ/(μe),
/// ∂r_p/∂v = −r_p²/(μe) vᵀ + (h × r)ᵀ/(μe).
pub fn periapsis_radius_gradient(mu: f64, r: &Vector3<f64>, v: &Vector3<f64>) -> (RowVector3<f64>, RowVector3<f64>) {
    let h = r.cross(v);
    let rp = KeplerPeriapsis::from_state(mu, r, v).radius_km;
    let ecc = (v.cross(&h) / mu - r / r.norm()).norm();
    let d_r = -rp * rp / (ecc * r.norm().powi(3)) * r.transpose() + v.cross(&h).transpose() / (mu * ecc);
    let d_v = -rp * rp / (mu * ecc) * v.transpose() + h.cross(r).transpose() / (mu * ecc);
    (d_r, d_v)
}

impl NlpProblem for LoiProblem<'_> {
    fn n_variables(&self) -> usize {
        self.n()
    }
    fn n_constraints(&self) -> usize {
        self.m()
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
        let on_free_return = p.flyby.map_or(p.tli_to_loi0_s, |fb| p.tli_to_loi0_s - fb.tli_from_flyby_s);
        let rows = [on_free_return, t1 - t0, t2 - t1, t3 - t2, -t3, t3 - t1, perilune_km - self.model.moon_radius_km];
        c[INEQUALITY_ROW..LOI_ROWS].copy_from_slice(&rows);
        if let (Some(fr), Some(fb)) = (&f.free_return, p.flyby) {
            if let Outbound::Symmetric(l) = self.outbound {
                let max_rad = l.kind.max_angle_deg(fb.altitude_km).0.to_radians();
                c[TLI_ALTITUDE_ROW] = max_rad - fb.latitude_rad;
                c[TLI_FLIGHT_PATH_ROW] = max_rad + fb.latitude_rad;
            } else {
                let tli = self.earth_end(&fr.tli);
                c[TLI_ALTITUDE_ROW] = tli.altitude_km;
                c[TLI_FLIGHT_PATH_ROW] = tli.flight_path_rad;
            }
            let eei = fr.eei.map(|e| self.earth_end(&e));
            c[ROUND_TRIP_ROW] = eei.map_or(0.0, |_| fb.eei_from_flyby_s - fb.tli_from_flyby_s);
            c[TLI_TO_LLO_ROW] = p.tli_to_loi0_s - fb.tli_from_flyby_s - t0;
            c[EEI_ALTITUDE_ROW] = eei.map_or(0.0, |e| e.altitude_km);
            c[EEI_FLIGHT_PATH_ROW] = eei.map_or(0.0, |e| e.flight_path_rad);
        }
        for (i, v) in c.iter_mut().enumerate() {
            *v /= self.row_scale(i);
        }
        self.flight = Some(f);
        Ok(smoothed_cost(&p.dv_km_s))
    }

    fn derivatives(&mut self, x: &[f64], g: &mut [f64], jac: &mut [f64]) -> Result<(), EvaluationError> {
        if self.flight.as_ref().is_none_or(|f| f.at_x != x) {
            self.flight = Some(self.fly(x)?);
        }
        let Some(f) = self.flight.as_ref() else { unreachable!("flown above") };
        let p = self.unpack(x);
        let (n, m) = (self.n(), self.m());
        let mut d = DMatrix::<f64>::zeros(m, n);
        fn put(d: &mut DMatrix<f64>, row: usize, col: usize, block: DMatrix<f64>) {
            d.view_mut((row, col), block.shape()).copy_from(&block);
        }
        let full = |m: &Matrix6<f64>| DMatrix::from_column_slice(6, 6, m.as_slice());
        let col = |v: &State| DMatrix::from_column_slice(6, 1, v.as_slice());
        let velocity_columns = |m: &Matrix6<f64>| DMatrix::from_column_slice(6, 3, &m.as_slice()[18..]);
        let minus_identity = || -DMatrix::<f64>::identity(6, 6);
        let (t1, t2, t3) = (t_index(1), t_index(2), t_index(3));
        let (f_end1, f_end2, f_mid3, f_end3) =
            (self.rate(&f.end1)?, self.rate(&f.end2)?, self.rate(&f.mid3)?, self.rate(&f.end3)?);
        // E₁ = φ(x_A + CΔv₀, t₁ − t₀) − x₁⁻ (Eqs. 4.26–4.27; ∂x_A/∂t_R = ẋ_A either way).
        put(&mut d, 0, T_R, col(&(f.phi1 * self.rate(&f.x_a)?)));
        put(&mut d, 0, t_index(0), col(&-f_end1));
        put(&mut d, 0, t1, col(&f_end1));
        put(&mut d, 0, dv_index(0), velocity_columns(&f.phi1));
        put(&mut d, 0, NODE1, minus_identity());
        // E₂ = φ(x₁⁻ + CΔv₁, t₂ − t₁) − x₂⁻.
        put(&mut d, 6, NODE1, full(&f.phi2));
        put(&mut d, 6, dv_index(1), velocity_columns(&f.phi2));
        put(&mut d, 6, t1, col(&-f_end2));
        put(&mut d, 6, t2, col(&f_end2));
        put(&mut d, 6, NODE2, minus_identity());
        // E₃ = φ(φ(x₂⁻ + CΔv₂, t₃ − t₂) + CΔv₃, −t₃) − x_LLO: ∂/∂t₃ = Φ(0,t₃)ẋ₃⁻ − ẋ(0)
        // = −Φ(0,t₃)Δẋ₃ (Eq. 4.27; the flow carries ẋ₃⁺ to ẋ(0)).
        let phi3 = f.phi3b * f.phi3a;
        put(&mut d, 12, NODE2, full(&phi3));
        put(&mut d, 12, dv_index(2), velocity_columns(&phi3));
        put(&mut d, 12, dv_index(3), velocity_columns(&f.phi3b));
        put(&mut d, 12, t2, col(&-(f.phi3b * f_mid3)));
        put(&mut d, 12, t3, col(&(f.phi3b * f_mid3 - f_end3)));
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
        if let Some(fr) = &f.free_return {
            // t_TLI's column and sign in −t_TLI: a variable (general), or t_EEI (symmetric).
            let (tli_column, tli_sign) = match (fr.image, &self.outbound, p.flyby) {
                (Some((phi_ta, k)), Outbound::Symmetric(l), Some(fb)) => {
                    // x_A = φ(K x_EEI, t_R − t_TLI) with t_TLI = −t_EEI and x_EEI = φ(x_F, t_EEI):
                    // ∂x_A/∂p = Φ_A K Φ_E ∂x_F/∂p, ∂x_A/∂t_EEI = ẋ_A + Φ_A K ẋ_EEI (§5.3's
                    // Φ_TLI K_i Φ_FR pattern).
                    let kd = Matrix6::from_diagonal(&State::from_column_slice(k));
                    let eei = fr.eei.unwrap_or_else(State::zeros);
                    let e1 = f.phi1 * phi_ta * kd * fr.phi_eei * fr.d_flyby;
                    put(&mut d, 0, H, DMatrix::from_column_slice(6, 5, e1.as_slice()));
                    let dt = f.phi1 * (self.rate(&f.x_a)? + phi_ta * kd * self.rate(&eei)?);
                    put(&mut d, 0, T_EEI, col(&dt));
                    // φ_MAX(h) ∓ φ ≥ 0 (Eq. 5.107's φ_MAX − |φ|, split so that it is smooth).
                    let (_, slope) = l.kind.max_angle_deg(fb.altitude_km);
                    for (row, sign) in [(TLI_ALTITUDE_ROW, -1.0), (TLI_FLIGHT_PATH_ROW, 1.0)] {
                        d[(row, H)] = slope.to_radians();
                        d[(row, PHI)] = sign;
                    }
                    (T_EEI, 1.0)
                }
                _ => {
                    // x_A = φ(x_F(h, φ, v), t_R): E₁ sees the flyby through Φ₁ Φ(t_R, 0)
                    // (Eq. 5.147's pattern); x_TLI = φ(x_F, t_TLI) does not depend on t_R.
                    let e1 = f.phi1 * fr.phi_a * fr.d_flyby;
                    put(&mut d, 0, H, DMatrix::from_column_slice(6, 5, e1.as_slice()));
                    let tli = self.earth_end(&fr.tli);
                    let d_tli = fr.phi_tli * fr.d_flyby;
                    let f_tli = self.rate(&fr.tli)?;
                    for (row, grad) in [(TLI_ALTITUDE_ROW, tli.d_altitude), (TLI_FLIGHT_PATH_ROW, tli.d_flight_path)] {
                        let dp = grad * d_tli;
                        for k in 0..5 {
                            d[(row, H + k)] = dp[k];
                        }
                        d[(row, T_TLI)] = (grad * f_tli)[0];
                    }
                    (T_TLI, -1.0)
                }
            };
            d[(r, tli_column)] += tli_sign;
            d[(TLI_TO_LLO_ROW, T_R)] = 1.0;
            d[(TLI_TO_LLO_ROW, tli_column)] += tli_sign;
            d[(TLI_TO_LLO_ROW, t_index(0))] = -1.0;
            if let Some(eei_state) = fr.eei {
                d[(ROUND_TRIP_ROW, T_EEI)] += 1.0;
                d[(ROUND_TRIP_ROW, tli_column)] += tli_sign;
                let eei = self.earth_end(&eei_state);
                let d_eei = fr.phi_eei * fr.d_flyby;
                let f_eei = self.rate(&eei_state)?;
                for (row, grad) in [(EEI_ALTITUDE_ROW, eei.d_altitude), (EEI_FLIGHT_PATH_ROW, eei.d_flight_path)] {
                    let dp = grad * d_eei;
                    for k in 0..5 {
                        d[(row, H + k)] = dp[k];
                    }
                    d[(row, T_EEI)] = (grad * f_eei)[0];
                }
            }
        }
        scaled_derivatives(&p.dv_km_s, &d, |j| self.variable_scale(j), |i| self.row_scale(i), g, jac);
        Ok(())
    }
}

//! ∂c/∂x of the steered LOI in physical units.
//!
//! Segment j of the chain starts from s_j (the free return at t_R seen from the Moon for
//! LOI-0, node j otherwise) at its burn's start e_j, burns for d_j with steering q_j and mass
//! m_j, and coasts to the next burn's start (or the LLO epoch t₄). Its end is
//!
//! ```text
//! E_j = C(B(s_j, e_j, d_j, q_j, m_j), e_j + d_j, e_{j+1})
//! dE_j = Φ_C [B_s ds_j + (B_e − f_a) de_j + (B_d − f_a) dd_j + B_q dq_j + B_m dm_j] + f_b de_{j+1}
//! ```
//!
//! with Φ_C the coast's STM, f_a and f_b the force at its ends (the model is not autonomous:
//! ∂C/∂t_a = −Φ_C f_a, ∂C/∂t_b = f_b), B_s the burn's STM, and B_e, B_d, B_q, B_m central
//! differences of the short burn arc alone (it is flown in a fixed number of RK5 steps, so they
//! are smooth). The epochs are e₀ = FRE + t_R, e_k = FRE + t_R − τ₀ + τ_k, t₄ = FRE + t_R − τ₀;
//! the masses m_j = m_f + ṁ Σ_{i ≥ j} d_i. The free-return rows are the impulsive problem's:
//! STMs from the flyby and ∂x_F/∂(h, φ, v).

use super::problem::{SteeredParameters, SteeredProblem, VARIABLES_PER_BURN, burn_steps};
use crate::astro::forces::Dynamics;
use crate::mission::burn::Steering;
use crate::mission::loi::ephemeris::finite::fly_in_steps;
use crate::mission::loi::ephemeris::problem::flyby_state;
use crate::mission::loi::optimize::periapsis_radius_gradient;
use crate::mission::loi::optimize::problem::State;
use crate::propagate::{IntegratorOptions, Method, propagate_with_stm};
use crate::solve::EvaluationError;
use nalgebra::{DMatrix, Matrix6, SMatrix, Vector3};

/// Central-difference steps of the burn arc: start epoch and duration (s), angles (rad),
/// rates (rad/s), mass (kg).
const EPOCH_STEP_S: f64 = 1.0e-2;
const ANGLE_STEP_RAD: f64 = 1.0e-6;
const RATE_STEP_RAD_S: f64 = 1.0e-9;
const MASS_STEP_KG: f64 = 1.0e-2;

fn rate(dynamics: &dyn Dynamics, t_s: f64, x: &State) -> Result<State, EvaluationError> {
    let (r, v) = (Vector3::new(x[0], x[1], x[2]), Vector3::new(x[3], x[4], x[5]));
    let a = dynamics.acceleration(t_s, &r, &v).map_err(|e| EvaluationError::Infeasible(e.to_string()))?;
    Ok(State::new(v.x, v.y, v.z, a.x, a.y, a.z))
}

fn with_stm(
    dynamics: &dyn Dynamics,
    from: &State,
    t0_s: f64,
    t1_s: f64,
    options: &IntegratorOptions,
) -> Result<(State, Matrix6<f64>), EvaluationError> {
    if (t1_s - t0_s).abs() < 1e-9 {
        return Ok((*from, Matrix6::identity()));
    }
    let (_, end, phi) = propagate_with_stm(dynamics, t0_s, from, t1_s, options, &mut [])
        .map_err(|e| EvaluationError::Infeasible(format!("an arc could not be flown: {e}")))?;
    Ok((end, phi))
}

/// A burn's end and its sensitivities: B_s (6 × 6) and the columns for e, d, α, β, α̇, β̇, m.
struct BurnSensitivity {
    end: State,
    phi: Matrix6<f64>,
    others: SMatrix<f64, 6, 7>,
}

impl SteeredProblem<'_> {
    fn burn_sensitivity(
        &self,
        p: &SteeredParameters,
        k: usize,
        from: &State,
    ) -> Result<BurnSensitivity, EvaluationError> {
        let b = &p.burns[k];
        let (start_s, mass_kg) = (self.burn_start_s(p, k), self.mass_before_kg(p, k));
        // The step count stays the base duration's while differencing.
        let steps = burn_steps(b.duration_s);
        let fly = |steering: Steering, start_s: f64, duration_s: f64, mass_kg: f64| {
            let arc = self.thrust_arc(steering, start_s, mass_kg);
            fly_in_steps(&arc, from, start_s, start_s + duration_s, steps)
        };
        let options = IntegratorOptions::fixed(Method::Rk5, (b.duration_s / steps).max(1e-9));
        let (end, phi) =
            with_stm(&self.thrust_arc(b.steering, start_s, mass_kg), from, start_s, start_s + b.duration_s, &options)?;
        let q = b.steering.linear_parameters();
        let steering = |i: usize, h: f64| {
            let mut v = q;
            v[i] += h;
            Steering::linear(v)
        };
        let mut others = SMatrix::<f64, 6, 7>::zeros();
        for c in 0..7 {
            let h = match c {
                0 | 1 => EPOCH_STEP_S,
                2 | 3 => ANGLE_STEP_RAD,
                4 | 5 => RATE_STEP_RAD_S,
                _ => MASS_STEP_KG,
            };
            let at = |sign: f64| {
                let dh = sign * h;
                match c {
                    0 => fly(b.steering, start_s + dh, b.duration_s, mass_kg),
                    1 => fly(b.steering, start_s, b.duration_s + dh, mass_kg),
                    2..=5 => fly(steering(c - 2, dh), start_s, b.duration_s, mass_kg),
                    _ => fly(b.steering, start_s, b.duration_s, mass_kg + dh),
                }
            };
            let column = (at(1.0)? - at(-1.0)?) / (2.0 * h);
            others.set_column(c, &column);
        }
        Ok(BurnSensitivity { end, phi, others })
    }

    /// ∂c/∂x, physical units; the linear rows are written by the caller.
    pub(super) fn physical_jacobian(&self, x: &[f64]) -> Result<DMatrix<f64>, EvaluationError> {
        let p = self.unpack(x);
        let (n, m, burns, lunar) = (self.n(), self.m(), self.burns(), self.lunar_burns);
        let mut d = DMatrix::<f64>::zeros(m, n);
        let model = self.model;
        let fr = &model.free_return;
        let (earth, moon) = (&fr.dynamics, &model.moon_centred);
        let fre = model.free_return_epoch_s();
        let (flyby, d_flyby) =
            flyby_state(model, p.flyby_altitude_km, p.flyby_latitude_rad, &p.flyby_velocity_rtn_km_s);
        let f = self.flyby_base();
        let tau = |k: usize| 1 + VARIABLES_PER_BURN * k;
        let node = |k: usize| self.node_base() + 6 * k;
        // ∂(epoch)/∂x as (column, coefficient); k = burns means t₄.
        let epoch_terms = |k: usize| -> Vec<(usize, f64)> {
            match k {
                0 => vec![(0, 1.0)],
                k if k < burns => vec![(0, 1.0), (tau(0), -1.0), (tau(k), 1.0)],
                _ => vec![(0, 1.0), (tau(0), -1.0)],
            }
        };
        let llo_epoch = fre + p.llo_from_fre_s();
        let epoch = |k: usize| if k < burns { self.burn_start_s(&p, k) } else { llo_epoch };
        // The free return at t_R, seen from the Moon, and its derivatives.
        let t_r = fre + p.loi0_from_fre_s;
        let (at_loi0, phi_loi0) = with_stm(earth, &flyby, fre, t_r, &fr.integrator)?;
        let moon_at_r = model.moon_at(t_r)?;
        let x_a = at_loi0 - moon_at_r.state;
        let d_xa_d_tr = rate(earth, t_r, &at_loi0)? - moon_at_r.rate;
        let d_xa_d_flyby = phi_loi0 * d_flyby;
        let add = |d: &mut DMatrix<f64>, row: usize, col: usize, v: &State| {
            for i in 0..6 {
                d[(row + i, col)] += v[i];
            }
        };
        for j in 0..burns {
            let row = 6 * j;
            let start = if j == 0 { x_a } else { p.nodes[j - 1] };
            let burn = self.burn_sensitivity(&p, j, &start)?;
            let coast_from_s = epoch(j) + p.burns[j].duration_s;
            let coast_to_s = epoch(j + 1);
            let (coast_end, phi_c) = with_stm(moon, &burn.end, coast_from_s, coast_to_s, &fr.integrator)?;
            let f_a = rate(moon, coast_from_s, &burn.end)?;
            let f_b = rate(moon, coast_to_s, &coast_end)?;
            let phi_cb = phi_c * burn.phi;
            if j == 0 {
                add(&mut d, row, 0, &(phi_cb * d_xa_d_tr));
                d.view_mut((row, f), (6, 5)).copy_from(&(phi_cb * d_xa_d_flyby));
            } else {
                d.view_mut((row, node(j - 1)), (6, 6)).copy_from(&phi_cb);
            }
            let by_epoch = phi_c * (burn.others.column(0) - f_a);
            for (col, coefficient) in epoch_terms(j) {
                add(&mut d, row, col, &(by_epoch * coefficient));
            }
            add(&mut d, row, tau(j) + 1, &(phi_c * (burn.others.column(1) - f_a)));
            for c in 0..4 {
                add(&mut d, row, tau(j) + 2 + c, &(phi_c * burn.others.column(2 + c)));
            }
            let by_mass = phi_c * burn.others.column(6) * self.engine.mass_flow_kg_s();
            for i in j..burns {
                add(&mut d, row, tau(i) + 1, &by_mass);
            }
            for (col, coefficient) in epoch_terms(j + 1) {
                add(&mut d, row, col, &(f_b * coefficient));
            }
            if j < lunar {
                d.view_mut((row, node(j)), (6, 6)).copy_from(&-Matrix6::<f64>::identity());
            } else {
                let (_, llo_rate) = model.moon_at(llo_epoch)?.rtn_state(&self.llo_rtn);
                for (col, coefficient) in epoch_terms(burns) {
                    add(&mut d, row, col, &(-llo_rate * coefficient));
                }
            }
        }
        let mu_moon = moon.gm_moon_km3_s2;
        let perilune = self.perilune_row();
        let n1 = p.nodes[0];
        let (dr, dv) =
            periapsis_radius_gradient(mu_moon, &Vector3::new(n1[0], n1[1], n1[2]), &Vector3::new(n1[3], n1[4], n1[5]));
        for i in 0..3 {
            d[(perilune, node(0) + i)] = dr[i];
            d[(perilune, node(0) + 3 + i)] = dv[i];
        }
        let ends = [(p.tli_from_fre_s, f + 5, perilune + 1), (p.eei_from_fre_s, f + 6, perilune + 4)];
        for (from_fre_s, time_column, altitude_row) in ends {
            let (end, phi) = with_stm(earth, &flyby, fre, fre + from_fre_s, &fr.integrator)?;
            let e = self.earth_end(&end);
            let end_rate = rate(earth, fre + from_fre_s, &end)?;
            for (row, grad) in [(altitude_row, e.d_altitude), (altitude_row + 1, e.d_flight_path)] {
                d.view_mut((row, f), (1, 5)).copy_from(&(grad * phi * d_flyby));
                d[(row, time_column)] = (grad * end_rate)[0];
            }
        }
        let moon_state = &fr.moon;
        let (r_mp, v_mp) = (
            Vector3::new(flyby[0], flyby[1], flyby[2]) - moon_state.position_km,
            Vector3::new(flyby[3], flyby[4], flyby[5]) - moon_state.velocity_km_s,
        );
        let (dr, dv) = periapsis_radius_gradient(mu_moon, &r_mp, &v_mp);
        let mut grad = SMatrix::<f64, 1, 6>::zeros();
        for i in 0..3 {
            grad[i] = dr[i];
            grad[3 + i] = dv[i];
        }
        d.view_mut((perilune + 7, f), (1, 5)).copy_from(&(grad * d_flyby));
        Ok(d)
    }
}

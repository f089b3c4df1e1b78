//! The onboard formulation: the parking orbit is a live nav state (any orbit).

use super::predictor::Predictor;
use super::shooting::{Departed, Departure, PeriluneShooting, TliAlternative, TliSolution, TliVariables};
use super::targets::PeriluneTargets;
use super::{ImpulsiveBurn, TliError};
use crate::astro::constants::de421;
use crate::astro::forces::Dynamics;
use crate::astro::frames::icrf_to_vnc;
use crate::astro::{Body, EpochTdb, StateVector};
use crate::propagate::propagate_state;
use crate::solve::{CorrectorMethod, CorrectorOptions, SolveControl};
use nalgebra::{DMatrix, DVector, Vector3};

/// The burn `ignition_delay_s` after the nav epoch, of magnitude ΔV, turned by `pitch` toward
/// −Ĉ (radially outward for a circular orbit) in the orbit plane and by `yaw` toward N̂ out of
/// it: x = [ignition delay / delay_scale_s, ΔV km/s, pitch rad, yaw rad].
#[derive(Clone, Debug, PartialEq)]
pub struct NavStateDeparture {
    pub nav_epoch: EpochTdb,
    pub nav_state: StateVector,
    /// Ignition delay scale: `x[0]` · this = seconds after the nav epoch.
    pub delay_scale_s: f64,
    /// The earliest ignition, seconds after the nav epoch: a targeter working from a live nav
    /// state must not command a burn in the past (default 0).
    pub min_lead_s: f64,
    /// The longest flight from ignition to perilune the automatic guess keeps (default 6 days,
    /// as the seed formulation's direct transfers): longer ones loop past apogee.
    pub max_time_of_flight_s: f64,
}

impl NavStateDeparture {
    /// The osculating period of the nav state's orbit about the Earth (an elliptic parking
    /// orbit: `validate_nav_state` refuses hyperbolic ones).
    pub fn parking_period_s(&self, gm_earth_km3_s2: f64) -> f64 {
        let s = &self.nav_state;
        let energy = 0.5 * s.velocity_km_s.norm_squared() - gm_earth_km3_s2 / s.position_km.norm();
        let a = -gm_earth_km3_s2 / (2.0 * energy);
        2.0 * std::f64::consts::PI * (a.powi(3) / gm_earth_km3_s2).sqrt()
    }
}

impl Departure for NavStateDeparture {
    fn n_variables(&self) -> usize {
        4
    }

    fn depart(&self, predictor: &Predictor, x: &DVector<f64>) -> Result<Departed, TliError> {
        let delay = x[0] * self.delay_scale_s;
        let pre = if delay == 0.0 {
            self.nav_state
        } else {
            let sol = propagate_state(
                &predictor.dynamics,
                self.nav_epoch.tdb_seconds(),
                &self.nav_state.to_vector6(),
                self.nav_epoch.tdb_seconds() + delay,
                &predictor.integrator,
                &mut [],
            )?;
            StateVector::from_slice(sol.y.as_slice())
        };
        let dv_icrf = burn_icrf(&pre, x[1], x[2], x[3]);
        let burn = ImpulsiveBurn::from_icrf(self.nav_epoch.plus_seconds(delay), pre, dv_icrf);
        Ok(Departed { post_burn_state: burn.post_burn_state(), burn })
    }

    /// dy₀/dx without a propagation: the coast to ignition is already flown, and its end moves
    /// with the delay along ṡ = (v, a). The start of the prediction moves too, so the delay's
    /// column is dy₀/dτ − f(t_ig, y₀) = (−ΔV, a(v₋) − a(v₊) + dΔV/dτ) · delay scale, with
    /// dΔV/dτ (the VNC axes turning along the orbit) by central differences of the closed form.
    fn post_burn_sensitivity(
        &self,
        predictor: &Predictor,
        x: &DVector<f64>,
        departed: &Departed,
    ) -> Option<Result<DMatrix<f64>, TliError>> {
        let run = || -> Result<DMatrix<f64>, TliError> {
            let pre = &departed.burn.pre_burn_state;
            let post = &departed.post_burn_state;
            let t_ig = departed.burn.ignition_epoch.tdb_seconds();
            let accel = |v: &Vector3<f64>| Dynamics::acceleration(&predictor.dynamics, t_ig, &pre.position_km, v);
            let (a_pre, a_post) = (accel(&pre.velocity_km_s)?, accel(&post.velocity_km_s)?);
            let (dv, pitch, yaw) = (x[1], x[2], x[3]);
            let moved =
                |h: f64| StateVector::new(pre.position_km + pre.velocity_km_s * h, pre.velocity_km_s + a_pre * h);
            let h = 1.0;
            let d_dv_dt = (burn_icrf(&moved(h), dv, pitch, yaw) - burn_icrf(&moved(-h), dv, pitch, yaw)) / (2.0 * h);
            let dv_icrf = departed.burn.dv_icrf_km_s;
            let to_icrf = icrf_to_vnc(pre).transpose();
            let (sp, cp, sy, cy) = (pitch.sin(), pitch.cos(), yaw.sin(), yaw.cos());
            let d_pitch = to_icrf * Vector3::new(-cy * sp, 0.0, -cy * cp) * dv;
            let d_yaw = to_icrf * Vector3::new(-sy * cp, cy, sy * sp) * dv;
            let d_mag = to_icrf * Vector3::new(cy * cp, sy, -cy * sp);
            let delay_velocity = (a_pre - a_post + d_dv_dt) * self.delay_scale_s;
            let mut dy0 = DMatrix::zeros(6, 4);
            for i in 0..3 {
                dy0[(i, 0)] = -dv_icrf[i] * self.delay_scale_s;
                dy0[(3 + i, 0)] = delay_velocity[i];
                dy0[(3 + i, 1)] = d_mag[i];
                dy0[(3 + i, 2)] = d_pitch[i];
                dy0[(3 + i, 3)] = d_yaw[i];
            }
            Ok(dy0)
        };
        Some(run())
    }

    fn variables(&self, x: &DVector<f64>, _burn: &ImpulsiveBurn) -> TliVariables {
        TliVariables {
            dv_km_s: x[1],
            ignition_delay_s: Some(x[0] * self.delay_scale_s),
            pitch_deg: Some(x[2].to_degrees()),
            yaw_deg: Some(x[3].to_degrees()),
            ..TliVariables::default()
        }
    }
}

/// The ΔV of magnitude `dv` turned by `pitch` toward −Ĉ and by `yaw` toward N̂, in ICRF at `pre`.
fn burn_icrf(pre: &StateVector, dv: f64, pitch: f64, yaw: f64) -> Vector3<f64> {
    let dir_vnc = Vector3::new(yaw.cos() * pitch.cos(), yaw.sin(), -yaw.cos() * pitch.sin());
    icrf_to_vnc(pre).transpose() * dir_vnc * dv
}

/// TLI from a live nav state.
pub type OnboardTliProblem<'a> = PeriluneShooting<'a, NavStateDeparture>;

impl<'a> PeriluneShooting<'a, NavStateDeparture> {
    pub fn new(
        predictor: &'a Predictor,
        nav_epoch: EpochTdb,
        nav_state: StateVector,
        targets: PeriluneTargets,
    ) -> Result<Self, TliError> {
        check_start(predictor, nav_epoch, &nav_state, true, &targets)?;
        Self::with_departure(
            predictor,
            NavStateDeparture {
                nav_epoch,
                nav_state,
                delay_scale_s: 1000.0,
                min_lead_s: 0.0,
                max_time_of_flight_s: 6.0 * 86_400.0,
            },
            targets,
        )
    }

    /// The burn for scaled variables (propagates the coast to ignition, not the transfer).
    pub fn burn(&self, x: &DVector<f64>) -> Result<ImpulsiveBurn, TliError> {
        if x.iter().any(|v| !v.is_finite()) {
            return Err(TliError::invalid("variables", "not finite"));
        }
        Ok(self.departure.depart(self.predictor, x)?.burn)
    }
}

/// The nav-state departure with the ignition pinned at `delay_s`: x = [ΔV km/s, pitch rad,
/// yaw rad].
#[derive(Clone, Debug, PartialEq)]
pub struct PinnedIgnition {
    pub nav: NavStateDeparture,
    pub delay_s: f64,
}

impl PinnedIgnition {
    fn full(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_vec(vec![self.delay_s / self.nav.delay_scale_s, x[0], x[1], x[2]])
    }
}

impl Departure for PinnedIgnition {
    fn n_variables(&self) -> usize {
        3
    }
    fn depart(&self, predictor: &Predictor, x: &DVector<f64>) -> Result<Departed, TliError> {
        self.nav.depart(predictor, &self.full(x))
    }
    /// The nav departure's columns for ΔV, pitch and yaw.
    fn post_burn_sensitivity(
        &self,
        predictor: &Predictor,
        x: &DVector<f64>,
        departed: &Departed,
    ) -> Option<Result<DMatrix<f64>, TliError>> {
        let full = self.nav.post_burn_sensitivity(predictor, &self.full(x), departed)?;
        Some(full.map(|m| m.columns(1, 3).into_owned()))
    }
    fn variables(&self, x: &DVector<f64>, burn: &ImpulsiveBurn) -> TliVariables {
        self.nav.variables(&self.full(x), burn)
    }
}

/// Solves the onboard problem from x0 = [delay s, ΔV km/s, pitch deg, yaw deg], with the
/// ignition never before `min_lead_s` after the nav epoch.
///
/// With fewer targets than variables the corrector takes the least-change solution, and that
/// can lie a few seconds before the nav epoch (a burn in the past). Then the ignition is pinned
/// at the earliest allowed time and the other three variables solved again; if no solution is
/// found there, the next opportunity (one parking-orbit period later) is solved. Either way the
/// solution's `notes` say so.
pub fn solve_onboard(
    problem: &mut OnboardTliProblem<'_>,
    x0_physical: [f64; 4],
    options: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<TliSolution, TliError> {
    if options.method == CorrectorMethod::Broyden {
        return Err(TliError::invalid("method", "the onboard problem has 4 variables; Broyden needs a square system"));
    }
    let lead = problem.departure.min_lead_s;
    if !(lead.is_finite() && lead >= 0.0) {
        return Err(TliError::invalid("min_lead_s", format!("{lead} s: must be finite and not negative")));
    }
    let scale = problem.departure.delay_scale_s;
    let to_x = |p: [f64; 4]| DVector::from_vec(vec![p[0] / scale, p[1], p[2].to_radians(), p[3].to_radians()]);
    let r = problem.solve_from(
        &to_x([x0_physical[0].max(lead), x0_physical[1], x0_physical[2], x0_physical[3]]),
        options,
        control,
    )?;
    let first = problem.solution(&r, options.method)?;
    let delay = first.variables.ignition_delay_s.unwrap_or(lead);
    if !first.converged || delay >= lead {
        return Ok(first);
    }
    // Pinned at the earliest ignition.
    let mut pinned = PeriluneShooting::with_departure(
        problem.predictor,
        PinnedIgnition { nav: problem.departure.clone(), delay_s: lead },
        problem.targets.clone(),
    )?;
    let x_pinned = DVector::from_vec(vec![r.x[1], r.x[2], r.x[3]]);
    let early = format!(
        "the least-change solution ignites {:.3} s after the nav epoch, before the earliest allowed {lead} s",
        delay
    );
    let pinned_result = pinned.solve_from(&x_pinned, options, control);
    // The pinned problem's work counts as the onboard problem's.
    problem.absorb_work(&pinned);
    if let Ok(rp) = pinned_result
        && rp.converged()
    {
        let mut s = pinned.solution(&rp, options.method)?;
        problem.stamp_work(&mut s);
        s.notes.push(format!("{early}; ignition pinned at {lead} s and re-solved"));
        return Ok(s);
    }
    // The next opportunity, one parking-orbit period later.
    let period = problem.departure.parking_period_s(problem.predictor.dynamics.gm_earth_km3_s2);
    let next = [delay + period, r.x[1], r.x[2].to_degrees(), r.x[3].to_degrees()];
    let rn = problem.solve_from(&to_x(next), options, control)?;
    let mut s = problem.solution(&rn, options.method)?;
    let d = s.variables.ignition_delay_s.unwrap_or(f64::NAN);
    if s.converged && d >= lead {
        s.notes.push(format!("{early}, and none was found with the ignition there; next opportunity taken, {d:.3} s"));
        Ok(s)
    } else {
        Err(TliError::Unreachable {
            reason: format!("{early}; no solution with the ignition at {lead} s or one parking orbit later"),
        })
    }
}

/// The checks every problem that starts from a state makes, in this order: the state, the
/// targets, the epoch inside the ephemeris.
pub(crate) fn check_start(
    predictor: &Predictor,
    epoch: EpochTdb,
    state: &StateVector,
    parking_orbit: bool,
    targets: &PeriluneTargets,
) -> Result<(), TliError> {
    validate_nav_state(state, predictor.dynamics.gm_earth_km3_s2, parking_orbit)?;
    targets.validate()?;
    predictor.ephemeris().state(Body::Moon, Body::Earth, epoch)?;
    Ok(())
}

/// Solves the onboard problem with no guess: from each start of the automatic guess (local
/// minima of the residual over one parking orbit, direct transfers only), and of the converged
/// solutions within the time-of-flight window, takes the earliest ignition, then the shortest
/// flight; the others are the solution's `alternatives`.
pub fn solve_onboard_automatic(
    problem: &mut OnboardTliProblem<'_>,
    options: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<TliSolution, TliError> {
    let starts = super::guess::onboard_starts(problem)?;
    let max_tof = problem.departure.max_time_of_flight_s;
    let mut solutions: Vec<TliSolution> = Vec::new();
    let mut last_error = None;
    for (_, start) in &starts {
        match solve_onboard(problem, *start, options, control) {
            Ok(s) if s.converged && s.perilune.time_of_flight_s <= max_tof => {
                // Members of one family of solutions (fewer targets than variables) a few
                // seconds apart are one transfer, not alternatives.
                let same = |o: &TliSolution| {
                    (o.burn.ignition_epoch.tdb_seconds() - s.burn.ignition_epoch.tdb_seconds()).abs() < 120.0
                        && (o.perilune.time_of_flight_s - s.perilune.time_of_flight_s).abs() < 3600.0
                };
                match solutions.iter().position(same) {
                    // Of one transfer found twice, keep the earlier ignition.
                    Some(i) if s.burn.ignition_epoch.tdb_seconds() < solutions[i].burn.ignition_epoch.tdb_seconds() => {
                        solutions[i] = s;
                    }
                    Some(_) => {}
                    None => solutions.push(s),
                }
            }
            Ok(s) if s.termination == crate::solve::Termination::Canceled => return Ok(s),
            Ok(_) => {}
            Err(e) => last_error = Some(e),
        }
    }
    let key = |s: &TliSolution| (s.burn.ignition_epoch.tdb_seconds(), s.perilune.time_of_flight_s);
    solutions.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap_or(std::cmp::Ordering::Equal));
    if solutions.is_empty() {
        return Err(last_error.unwrap_or(TliError::Unreachable {
            reason: format!(
                "no start of the automatic guess converged to a transfer within {:.1} days",
                max_tof / 86_400.0
            ),
        }));
    }
    let mut chosen = solutions.remove(0);
    problem.stamp_work(&mut chosen);
    chosen.alternatives = solutions
        .iter()
        .map(|s| TliAlternative {
            ignition_delay_s: s.variables.ignition_delay_s.unwrap_or(f64::NAN),
            time_of_flight_s: s.perilune.time_of_flight_s,
            dv_km_s: s.variables.dv_km_s,
            branch: s.branch,
        })
        .collect();
    Ok(chosen)
}

/// Rejects states no targeting can start from: non-finite, inside the Earth, and (for a
/// parking orbit) hyperbolic.
pub fn validate_nav_state(s: &StateVector, gm_earth: f64, parking_orbit: bool) -> Result<(), TliError> {
    if !s.is_finite() {
        return Err(TliError::invalid("nav_state", "position or velocity is not finite"));
    }
    let r = s.position_km.norm();
    if r <= de421::EARTH_MEAN_RADIUS_KM {
        return Err(TliError::invalid(
            "nav_state.position_km",
            format!("|r| = {r:.3} km is inside the Earth ({} km)", de421::EARTH_MEAN_RADIUS_KM),
        ));
    }
    if parking_orbit {
        let energy = 0.5 * s.velocity_km_s.norm_squared() - gm_earth / r;
        if energy >= 0.0 {
            return Err(TliError::invalid(
                "nav_state.velocity_km_s",
                format!("specific energy {energy:.4} km²/s² ≥ 0: the parking orbit is hyperbolic"),
            ));
        }
    }
    Ok(())
}

//! Seed-000's formulation: a circular parking orbit coplanar with the Moon's orbit at a fixed
//! epoch (Eqs. 17–26), the burn in its plane, and `solve_seed` with its automatic guess.

use super::guess::{automatic_starts, contour_starts, radius_contour, unreachable_on, unreachable_reason};
use super::predictor::{FlybyBranch, PerilunePrediction, Predictor};
use super::shooting::{Departed, Departure, PeriluneShooting, TliSolution, TliVariables};
use super::targets::PeriluneTargets;
use super::{ImpulsiveBurn, TliError};
use crate::astro::constants::{EARTH_EQUATORIAL_RADIUS_KM, de421};
use crate::astro::ephemeris::Ephemeris;
use crate::astro::ephemeris::text_kernel::frame_rotation;
use crate::astro::{Body, EpochTdb, StateVector};
use crate::solve::{
    CorrectorMethod, CorrectorOptions, CorrectorResult, EvaluationError, ResidualProblem, SolveControl, SolveError,
    Termination,
};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Seed-000's circular coplanar parking orbit at a fixed epoch (Eqs. 17–19).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoplanarParkingOrbit {
    pub epoch: EpochTdb,
    pub altitude_km: f64,
    pub earth_radius_km: f64,
    pub gm_earth_km3_s2: f64,
    /// The Moon's geocentric state at the epoch, ICRF.
    pub moon: StateVector,
}

impl CoplanarParkingOrbit {
    pub fn new(epoch: EpochTdb, altitude_km: f64, ephemeris: &dyn Ephemeris) -> Result<Self, TliError> {
        if !(altitude_km.is_finite() && altitude_km > 0.0) {
            return Err(TliError::InvalidInput {
                field: "parking_altitude_km",
                reason: format!("{altitude_km} km: must be positive"),
            });
        }
        if altitude_km > 50_000.0 {
            return Err(TliError::InvalidInput {
                field: "parking_altitude_km",
                reason: format!("{altitude_km} km is not a parking orbit"),
            });
        }
        let moon = ephemeris.state(Body::Moon, Body::Earth, epoch)?;
        Ok(Self {
            epoch,
            altitude_km,
            earth_radius_km: EARTH_EQUATORIAL_RADIUS_KM,
            gm_earth_km3_s2: de421::GM_EARTH_KM3_S2,
            moon,
        })
    }

    pub fn radius_km(&self) -> f64 {
        self.earth_radius_km + self.altitude_km
    }

    /// Eq. (18).
    pub fn circular_speed_km_s(&self) -> f64 {
        (self.gm_earth_km3_s2 / self.radius_km()).sqrt()
    }

    /// Eqs. (17) and (19): the craft on the Earth–Moon line, circular, prograde in the Moon's plane.
    pub fn reference_state(&self) -> (Vector3<f64>, Vector3<f64>) {
        let rm = self.moon.position_km;
        let hm = rm.cross(&self.moon.velocity_km_s);
        let rc = rm / rm.norm() * self.radius_km();
        let vc = -(rc.cross(&hm)) / (rc.norm() * hm.norm()) * self.circular_speed_km_s();
        (rc, vc)
    }

    /// Eq. (23): R = (R₂R₁)ᵀ R₃ᵀ R₂R₁, with R₁ = `[Ω]₃` (Eq. 20), R₂ = `[i]₁` (Eq. 21) for the Moon's
    /// orbit plane and R₃ = [−angle]₃ (Eq. 22). It turns a vector by −angle about the orbit normal.
    pub fn phase_rotation(&self, angle_rad: f64) -> Matrix3<f64> {
        let h = self.moon.position_km.cross(&self.moon.velocity_km_s);
        let node = h.z / h.norm();
        let inclination = node.clamp(-1.0, 1.0).acos();
        let raan = h.x.atan2(-h.y);
        let r21 = frame_rotation(1, inclination) * frame_rotation(3, raan);
        r21.transpose() * frame_rotation(3, -angle_rad).transpose() * r21
    }

    /// Post-TLI state for phase γ, flight-path angle φ and ΔV (Eqs. 24–26).
    pub fn departure_state(&self, dv_km_s: f64, gamma_rad: f64, phi_rad: f64) -> Result<StateVector, TliError> {
        let (rc, vc) = self.reference_state();
        let vcn = self.circular_speed_km_s();
        let r_ic = self.phase_rotation(gamma_rad) * rc; // Eq. (24)
        let v_ic = if phi_rad == 0.0 {
            let rv = self.phase_rotation(gamma_rad) * vc;
            rv + rv / vcn * dv_km_s // Eq. (25)
        } else {
            let disc = dv_km_s * dv_km_s - vcn * vcn * phi_rad.sin().powi(2);
            if disc < 0.0 {
                return Err(TliError::InvalidInput {
                    field: "flight_path_angle_deg",
                    reason: format!("ΔV = {dv_km_s} km/s cannot reach flight-path angle {:.3}°", phi_rad.to_degrees()),
                });
            }
            self.phase_rotation(gamma_rad + phi_rad) * vc * (phi_rad.cos() + disc.sqrt() / vcn) // Eq. (26)
        };
        Ok(StateVector::new(r_ic, v_ic))
    }

    /// The pre-burn (circular) state at phase γ.
    pub fn parking_state(&self, gamma_rad: f64) -> StateVector {
        let (rc, vc) = self.reference_state();
        let r = self.phase_rotation(gamma_rad);
        StateVector::new(r * rc, r * vc)
    }

    /// Eq. (47), the Hohmann estimate of ΔV to the Moon's distance. Seed-000 prints its first
    /// term as −Gm_E/(R_E + A); dimensionally it is the circular speed −√(Gm_E/(R_E + A)).
    pub fn hohmann_dv_km_s(&self) -> f64 {
        let r0 = self.radius_km();
        let rem = self.moon.position_km.norm();
        -self.circular_speed_km_s() + (2.0 * self.gm_earth_km3_s2 * (1.0 / r0 - 1.0 / (r0 + rem))).sqrt()
    }
}

/// Which of seed-000's state variables are free.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SeedVariables {
    /// x = [ΔV (km/s), γ (rad)], φ = 0.
    DvGamma,
    /// x = [ΔV (km/s), γ (rad), φ (rad)].
    DvGammaPhi,
}

impl SeedVariables {
    pub fn count(self) -> usize {
        match self {
            SeedVariables::DvGamma => 2,
            SeedVariables::DvGammaPhi => 3,
        }
    }
}

/// The burn from the coplanar parking orbit: x = [ΔV km/s, γ rad(, φ rad)].
#[derive(Clone, Debug, PartialEq)]
pub struct CoplanarDeparture {
    pub orbit: CoplanarParkingOrbit,
    pub variables: SeedVariables,
}

impl CoplanarDeparture {
    /// (ΔV km/s, γ rad, φ rad) of scaled variables.
    pub fn unpack(&self, x: &DVector<f64>) -> (f64, f64, f64) {
        match self.variables {
            SeedVariables::DvGamma => (x[0], x[1], 0.0),
            SeedVariables::DvGammaPhi => (x[0], x[1], x[2]),
        }
    }

    fn post_burn_state(&self, x: &DVector<f64>) -> Result<StateVector, TliError> {
        let (dv, gamma, phi) = self.unpack(x);
        self.orbit.departure_state(dv, gamma, phi)
    }
}

impl Departure for CoplanarDeparture {
    fn n_variables(&self) -> usize {
        self.variables.count()
    }

    fn depart(&self, _predictor: &Predictor, x: &DVector<f64>) -> Result<Departed, TliError> {
        let (dv, gamma, _) = self.unpack(x);
        if !(dv > 0.0 && dv <= MAX_TLI_DV_KM_S) {
            return Err(TliError::OutsideSearch {
                reason: format!("ΔV {dv} km/s is outside (0, {MAX_TLI_DV_KM_S}] km/s"),
            });
        }
        let post_burn_state = self.post_burn_state(x)?;
        let pre = self.orbit.parking_state(gamma);
        let dv = post_burn_state.velocity_km_s - pre.velocity_km_s;
        Ok(Departed { burn: ImpulsiveBurn::from_icrf(self.orbit.epoch, pre, dv), post_burn_state })
    }

    /// Central differences of the closed-form departure (Eqs. 24–26): no propagation involved.
    fn post_burn_sensitivity(
        &self,
        _predictor: &Predictor,
        x: &DVector<f64>,
        _departed: &Departed,
    ) -> Option<Result<DMatrix<f64>, TliError>> {
        let n = self.n_variables();
        let run = || -> Result<DMatrix<f64>, TliError> {
            let mut dy0 = DMatrix::zeros(6, n);
            for k in 0..n {
                let h = 1e-6;
                let mut xp = x.clone();
                let mut xm = x.clone();
                xp[k] += h;
                xm[k] -= h;
                let col =
                    (self.post_burn_state(&xp)?.to_vector6() - self.post_burn_state(&xm)?.to_vector6()) / (2.0 * h);
                dy0.set_column(k, &col);
            }
            Ok(dy0)
        };
        Some(run())
    }

    fn variables(&self, x: &DVector<f64>, _burn: &ImpulsiveBurn) -> TliVariables {
        let (dv, gamma, phi) = self.unpack(x);
        TliVariables {
            dv_km_s: dv,
            phase_angle_deg: Some(gamma.to_degrees()),
            flight_path_angle_deg: Some(phi.to_degrees()),
            ..TliVariables::default()
        }
    }
}

/// The largest ΔV the coplanar search considers (escape from LEO takes ≈ 3.2 km/s): beyond it a
/// corrector is wandering, and the evaluation says so instead of flying a 60 km/s departure.
pub const MAX_TLI_DV_KM_S: f64 = 10.0;

/// Seed-000's TLI problem as a residual function of the scaled variables.
pub type SeedTliProblem<'a> = PeriluneShooting<'a, CoplanarDeparture>;

impl<'a> PeriluneShooting<'a, CoplanarDeparture> {
    pub fn new(
        predictor: &'a Predictor,
        orbit: CoplanarParkingOrbit,
        targets: PeriluneTargets,
        variables: SeedVariables,
    ) -> Result<Self, TliError> {
        Self::with_departure(predictor, CoplanarDeparture { orbit, variables }, targets)
    }

    pub fn orbit(&self) -> &CoplanarParkingOrbit {
        &self.departure.orbit
    }
}

/// Options of the seed-formulation solve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedSolveOptions {
    pub corrector: CorrectorOptions,
    /// x0 = [ΔV km/s, γ deg(, φ deg)]; `None` = automatic (Hohmann estimate + scan).
    pub initial_guess: Option<Vec<f64>>,
    /// Preferred flyby branch when the automatic guess finds several solutions.
    pub branch: Option<FlybyBranch>,
    /// The automatic guess keeps direct transfers only: starts and solutions whose first
    /// perilune comes later than this are dropped (long loops past apogee also meet the targets
    /// but are not what a TLI targeter is asked for).
    pub max_direct_time_of_flight_s: f64,
}

impl Default for SeedSolveOptions {
    fn default() -> Self {
        Self {
            corrector: CorrectorOptions::default(),
            initial_guess: None,
            branch: None,
            max_direct_time_of_flight_s: 6.0 * 86_400.0,
        }
    }
}

/// A corrector answer with the burn and perilune evaluated there.
type Attempt = (CorrectorResult, Departed, PerilunePrediction);

/// Solves seed-000's problem: from the given guess, or from an automatic one.
///
/// The automatic guess: ΔV from the Hohmann estimate (Eq. 47), a scan of γ over 70°–200° in 2°
/// steps at that ΔV (seed-000 Figs. 10–13 range), the local minima of the scaled residual as
/// starts (best first), each solved with the trust-region dogleg until one converges on the
/// asked-for branch (front- or back-side flyby; any when none is asked). If none does, starts
/// where the latitude along the r_p = target contour crosses the target latitude; if still
/// none, the error names the latitude bands the contour reaches.
pub fn solve_seed(
    predictor: &Predictor,
    orbit: &CoplanarParkingOrbit,
    targets: &PeriluneTargets,
    variables: SeedVariables,
    options: &SeedSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<TliSolution, TliError> {
    let mut problem = SeedTliProblem::new(predictor, orbit.clone(), targets.clone(), variables)?;
    let tol = targets.tolerances(&problem.scaling);
    let n = problem.n_variables();
    let to_x = |g: &[f64]| -> Result<DVector<f64>, TliError> {
        if g.len() != n || g.iter().any(|v| !v.is_finite()) {
            return Err(TliError::invalid(
                "initial_guess",
                format!("need {n} finite values [ΔV km/s, γ deg(, φ deg)]"),
            ));
        }
        if !(g[0] > 0.0 && g[0] <= MAX_TLI_DV_KM_S) {
            return Err(TliError::invalid(
                "initial_guess",
                format!("ΔV {} km/s is not a TLI from a parking orbit (0 < ΔV ≤ {MAX_TLI_DV_KM_S} km/s)", g[0]),
            ));
        }
        let mut x = DVector::from_column_slice(g);
        for k in 1..n {
            x[k] = x[k].to_radians();
        }
        Ok(x)
    };
    let starts: Vec<DVector<f64>> = match &options.initial_guess {
        Some(g) => vec![to_x(g)?],
        None => automatic_starts(&problem, orbit.hohmann_dv_km_s(), options.max_direct_time_of_flight_s)?,
    };
    let mut best: Option<Attempt> = None;
    let mut found: Vec<Attempt> = Vec::new();
    let multi = options.initial_guess.is_none();
    let mut contour = None;
    for phase in 0..3 {
        let on_branch = |p: &PerilunePrediction| options.branch.is_none_or(|b| p.branch() == b);
        if phase > 0 && (!multi || found.iter().any(|(.., p)| on_branch(p)) || is_canceled(&best)) {
            break;
        }
        let phase_starts = if phase == 0 {
            starts.clone()
        } else if phase == 1 {
            // Phase 1b: the same γ scan 50 m/s above the Hohmann estimate, where seed-000's
            // second solution family lies (3.1158 km/s at 136.9°; ours 3.150989 km/s at
            // 137.171°). The Hohmann row's starts can all stall in a local minimum of ‖F‖ when
            // the target latitude is only reached on that family (Earth J2–J4 at 5°), and this
            // costs 66 scan propagations where the contour below costs about a thousand.
            automatic_starts(&problem, orbit.hohmann_dv_km_s() + 0.05, options.max_direct_time_of_flight_s)?
        } else {
            // Phase 2 of the automatic guess: follow the r_p contour to the target latitude, when
            // nothing (or nothing on the asked-for branch) was found.
            let (Some(rp), Some(lat)) = (targets.radius_km, targets.latitude_deg) else { break };
            let c = radius_contour(&problem, rp, options.max_direct_time_of_flight_s);
            let s = contour_starts(&problem, &c, lat, options.branch);
            contour = Some(c);
            s
        };
        for x0 in &phase_starts {
            // Automatic starts lie up to a scan step (2°) away: a wider first trust region
            // reaches them in fewer iterations.
            let corrector = if multi {
                CorrectorOptions {
                    method: CorrectorMethod::Dogleg,
                    initial_trust_radius: 0.1,
                    ..options.corrector.clone()
                }
            } else {
                options.corrector.clone()
            };
            let x0 = &match (multi, variables) {
                (true, SeedVariables::DvGammaPhi) => coplanar_first(&problem, x0, &corrector, control),
                _ => x0.clone(),
            };
            let r = match problem.solve(x0, &tol, &corrector, control) {
                Ok(r) => r,
                Err(SolveError::Evaluation(e)) | Err(SolveError::InitialGuess(e))
                    if multi && matches!(e, EvaluationError::Infeasible(_)) =>
                {
                    continue;
                }
                Err(e) => return Err(problem.solver_error(e)),
            };
            let (d, p) = match problem.evaluated_at(&r.x) {
                Ok(flown) => flown,
                // A start whose corrector stopped where the flight cannot be flown at full
                // accuracy (it grazes a singularity: a step-size underflow) failed as a start that
                // met an infeasible evaluation inside the corrector does; the search goes on, and
                // ends with the contour's reason when nothing reaches the targets.
                Err(e) if multi && matches!(e.as_evaluation_error(), EvaluationError::Infeasible(_)) => continue,
                Err(e) => return Err(e),
            };
            if multi && p.time_of_flight_s > options.max_direct_time_of_flight_s {
                continue;
            }
            if r.converged() && !found.iter().any(|(f, ..)| (&f.x - &r.x).norm() < 1e-6) {
                found.push((r.clone(), d.clone(), p.clone()));
            }
            // The first solution of the asked-for branch (or any, when none was asked) ends the
            // search: the starts are ordered best first.
            if multi && r.converged() && options.branch.is_none_or(|b| p.branch() == b) {
                best = Some((r, d, p));
                break;
            }
            if best.as_ref().is_none_or(|(b, ..)| r.residuals.norm() < b.residuals.norm()) {
                best = Some((r, d, p));
            }
            if is_canceled(&best) {
                break;
            }
        }
    }
    // The r_p contour the answer's reason describes: the search's own when it ran phase 2.
    let contour_now = || {
        targets
            .radius_km
            .map(|rp| radius_contour(&problem, rp, options.max_direct_time_of_flight_s))
            .unwrap_or_default()
    };
    let (r, departed, perilune) = if found.is_empty() {
        match best {
            Some(b) if options.initial_guess.is_some() => b,
            _ => {
                let contour = contour.unwrap_or_else(contour_now);
                return Err(TliError::Unreachable { reason: unreachable_reason(&contour, targets) });
            }
        }
    } else {
        found.sort_by(|a, b| a.0.x[0].total_cmp(&b.0.x[0]));
        match options.branch {
            None => found.swap_remove(0),
            Some(br) => match found.iter().position(|(.., p)| p.branch() == br) {
                Some(pick) => found.swap_remove(pick),
                // Never the other branch in its place: a front-side flyby is not a back-side one.
                None => {
                    let contour = contour.unwrap_or_else(contour_now);
                    return Err(TliError::BranchNotFound {
                        requested: br,
                        found: found.iter().map(|(.., p)| p.branch()).collect(),
                        reason: unreachable_on(&contour, targets, Some(br)),
                    });
                }
            },
        }
    };
    let method = if multi { CorrectorMethod::Dogleg } else { options.corrector.method };
    let mut solution = problem.assemble(&r, method, departed, perilune);
    if method != options.corrector.method {
        solution.notes.push(format!(
            "the automatic guess solves its starts with the dogleg; the {} corrector asked for runs from an explicit guess",
            options.corrector.method.name()
        ));
    }
    Ok(solution)
}

/// A start for the three-variable problem: the two-variable one (φ = 0, radius and latitude
/// only) solved from it first, when there are three targets. With φ free the 3 × 3 Jacobian is
/// nearly singular (φ, γ and ΔV all act in the Moon's orbit plane, so latitude and inclination
/// move almost together): from the scan's start the dogleg wanders in the flat valley, while
/// from the coplanar solution only the small inclination mismatch is left (none at all for the
/// nominal's own 6.9806°). Falls back to the start itself when the coplanar solve fails.
fn coplanar_first(
    problem: &SeedTliProblem<'_>,
    x0: &DVector<f64>,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> DVector<f64> {
    let targets = &problem.targets;
    if targets.count() < 3 || x0.len() != 3 {
        return x0.clone();
    }
    let two = PeriluneTargets { inclination_deg: None, ..targets.clone() };
    let orbit = problem.orbit().clone();
    let Ok(mut coplanar) = SeedTliProblem::new(problem.predictor, orbit, two, SeedVariables::DvGamma) else {
        return x0.clone();
    };
    let tol = coplanar.targets.tolerances(&coplanar.scaling);
    let solved = coplanar.solve(&DVector::from_vec(vec![x0[0], x0[1]]), &tol, corrector, control);
    problem.absorb_work(&coplanar);
    match solved {
        Ok(r) if r.converged() => DVector::from_vec(vec![r.x[0], r.x[1], 0.0]),
        _ => x0.clone(),
    }
}

fn is_canceled(best: &Option<Attempt>) -> bool {
    best.as_ref().is_some_and(|(r, ..)| r.termination == Termination::Canceled)
}

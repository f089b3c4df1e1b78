//! Symmetric free returns in the CRTBP (seed-001 §3.5–3.6).
//!
//! Only the flyby→EEI leg is integrated (shooting from the Moon into the Earth's well, where the
//! sensitivity is lower). Unknowns x_p = [v, t_EEI] (Eq. 3.18), constraints
//! c = [h_EEI − h_T, γ_EEI − γ_T] (Eq. 3.19), converged at ‖c‖ < 1e-8 scaled (Eq. 3.20). The TLI
//! half is the image K·x_EEI (Eq. 3.11), so the round trip is 2 t_EEI.

use super::continuation::follow_free_return;
use super::flyby::{
    Endpoint, EntryTarget, FlybyGeometry, FreeReturn, FreeReturnModel, State6, end_conditions, shoot, split,
};
use super::residual::{Evaluated, TangentProblem};
use super::{
    ALTITUDE_SCALE_KM, CONVERGENCE_NORM, CrtbpModel, DAY_S, Departure, FreeReturnError, FreeReturnType, Symmetry,
};
use super::{evaluation_error, image, seed};
use crate::solve::{CorrectorMethod, CorrectorOptions, EvaluationError, JacobianSource, SolveControl, solve};
use nalgebra::{DMatrix, DVector};

/// The 2 × 2 problem of Eqs. (3.18)–(3.19). Variables: v (km/s), t_EEI (days).
pub(crate) struct SymmetricProblem<'a> {
    pub model: &'a CrtbpModel,
    pub geometry: FlybyGeometry,
    pub target: EntryTarget,
    /// The EEI (hence TLI) angular momentum must keep this sense: "care must be exercised at
    /// Earth to ensure the trajectory returns in the proper orientation" (§3.5). `None` follows
    /// a family through the polar TLI orbit where the sense changes.
    pub departure: Option<Departure>,
    /// The last evaluation (see [`super::residual`]); its ends are the state at EEI.
    pub last: Option<Evaluated<State6>>,
    /// Propagations done (each with its tangent).
    pub propagations: std::cell::Cell<usize>,
}

impl TangentProblem for SymmetricProblem<'_> {
    type Ends = State6;

    fn size(&self) -> usize {
        2
    }

    fn last(&mut self) -> &mut Option<Evaluated<State6>> {
        &mut self.last
    }

    fn evaluate(&self, x: &DVector<f64>) -> Result<Evaluated<State6>, EvaluationError> {
        let (v, t_days) = (x[0], x[1]);
        if !(v > 0.0) || !(t_days > 0.0) {
            return Err(EvaluationError::Infeasible("flyby speed and flight time must be positive".into()));
        }
        let (x0, dx0_dv, _) =
            self.model.flyby_state(&self.geometry, v).map_err(|e| EvaluationError::Fatal(e.to_string()))?;
        self.propagations.set(self.propagations.get() + 1);
        let end = shoot(self.model, &x0, t_days * DAY_S, &[dx0_dv]).map_err(evaluation_error)?;
        let (r, vel) = split(&end.state);
        let r_ep = r - self.model.crtbp.earth_position_km();
        let omega = self.model.crtbp.omega_rad_s();
        let h_z = r_ep.x * (vel.y + omega * r_ep.x) - r_ep.y * (vel.x - omega * r_ep.y);
        if self.departure.is_some_and(|d| Departure::of_angular_momentum_z(h_z) != d) {
            return Err(EvaluationError::Infeasible("the return reaches the Earth in the other sense".into()));
        }
        let c = end_conditions(&r_ep, &vel, self.model.earth_radius_km);
        let f = DVector::from_vec(vec![
            (c.altitude_km - self.target.altitude_km) / ALTITUDE_SCALE_KM,
            c.flight_path_rad - self.target.flight_path_deg.to_radians(),
        ]);
        let (d_dv, d_dt) = (end.tangents[0], end.derivative * DAY_S);
        let j = DMatrix::from_row_slice(
            2,
            2,
            &[
                c.d_altitude.dot(&d_dv.transpose()) / ALTITUDE_SCALE_KM,
                c.d_altitude.dot(&d_dt.transpose()) / ALTITUDE_SCALE_KM,
                c.d_flight_path.dot(&d_dv.transpose()),
                c.d_flight_path.dot(&d_dt.transpose()),
            ],
        );
        Ok(Evaluated { x: x.clone(), f, j, ends: end.state })
    }
}

/// How the 2 × 2 (and 4 × 4) systems are solved: Powell's dogleg with Jacobians from the
/// variational equations (one or two tangent vectors, not the whole STM).
///
/// Powell's hybrid method (`CorrectorMethod::Hybrid`: the same dogleg on a Broyden-updated
/// Jacobian, the family of the seed's NS11) is selectable but slower here: the EEI altitude
/// moves by ~4000 km per 5 m/s of flyby speed, so the Broyden updates lag the curvature and a
/// 1 % guess takes 24 iterations instead of 8 (4.0 vs 3.1 ms, measured).
pub fn default_corrector() -> CorrectorOptions {
    CorrectorOptions {
        method: CorrectorMethod::Dogleg,
        jacobian: JacobianSource::Analytic,
        initial_trust_radius: 0.05,
        max_iterations: 40,
        max_evaluations: 200,
        ..CorrectorOptions::default()
    }
}

/// Checks that a flyby geometry has the symmetry of the type (§3.5.1: symmetric free returns
/// vary only the azimuth (type 1) or only the latitude (type 2); γ = 0 always).
pub(crate) fn check_symmetric_geometry(fr_type: FreeReturnType, g: &FlybyGeometry) -> Result<(), FreeReturnError> {
    g.validate()?;
    let planar_azimuth = {
        let a = g.azimuth_deg.rem_euclid(360.0);
        (a - 90.0).abs() < 1e-9 || (a - 270.0).abs() < 1e-9
    };
    let bad = |field: &'static str, reason: &str| {
        Err(FreeReturnError::InvalidInput { field, reason: format!("type {fr_type}: {reason}") })
    };
    if g.passage != fr_type.passage {
        return bad("passage", "the flyby is on the wrong side of the Moon for this type");
    }
    if g.flight_path_deg != 0.0 {
        return bad("flight_path_deg", "a symmetric free return crosses its symmetry plane with γ = 0");
    }
    match fr_type.symmetry {
        Symmetry::Planar if g.latitude_deg != 0.0 => bad("latitude_deg", "a planar free return has φ = 0"),
        Symmetry::Planar if !planar_azimuth => bad("azimuth_deg", "a planar free return has θ = 90° or 270°"),
        Symmetry::AxisRotation if g.latitude_deg != 0.0 => bad("latitude_deg", "type 1 crosses the x̂ axis (φ = 0)"),
        Symmetry::VerticalPlane if !planar_azimuth => {
            bad("azimuth_deg", "type 2 crosses the vertical plane perpendicularly (θ = 90° or 270°)")
        }
        _ => Ok(()),
    }
}

/// Solves Eqs. (3.18)–(3.20) at one flyby geometry from a guess (v km/s, t_EEI s), keeping the
/// type's departure sense.
pub fn solve_symmetric(
    model: &CrtbpModel,
    fr_type: FreeReturnType,
    geometry: &FlybyGeometry,
    target: &EntryTarget,
    guess_speed_km_s: f64,
    guess_flight_time_s: f64,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<FreeReturn, FreeReturnError> {
    solve_symmetric_with(
        model,
        fr_type,
        geometry,
        target,
        (guess_speed_km_s, guess_flight_time_s),
        Some(fr_type.departure),
        corrector,
        control,
    )
}

fn solve_symmetric_with(
    model: &CrtbpModel,
    fr_type: FreeReturnType,
    geometry: &FlybyGeometry,
    target: &EntryTarget,
    (guess_speed_km_s, guess_flight_time_s): (f64, f64),
    departure: Option<Departure>,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<FreeReturn, FreeReturnError> {
    check_symmetric_geometry(fr_type, geometry)?;
    target.validate("eei_target")?;
    let mut problem = SymmetricProblem {
        model,
        geometry: *geometry,
        target: *target,
        departure,
        last: None,
        propagations: Default::default(),
    };
    let x0 = DVector::from_vec(vec![guess_speed_km_s, guess_flight_time_s / DAY_S]);
    let tol = DVector::from_element(2, CONVERGENCE_NORM / 2f64.sqrt());
    let r = solve(&mut problem, &x0, &tol, corrector, control)?;
    if !r.converged() {
        return Err(FreeReturnError::not_converged(&r));
    }
    let (v, t_eei) = (r.x[0], r.x[1] * DAY_S);
    let (x0, _, _) = model.flyby_state(geometry, v)?;
    // The corrector's last evaluation is normally the converged point.
    let eei_state = problem.at(&r.x).map_err(|e| FreeReturnError::NotConverged(e.to_string()))?.ends;
    let k = image::map_for(fr_type.symmetry);
    let tli_state = image::apply(k, &eei_state);
    let eei = Endpoint::at(model, t_eei, t_eei, &eei_state)?;
    let tli = Endpoint::at(model, -t_eei, -t_eei, &tli_state)?;
    Ok(FreeReturn {
        label: Some(fr_type.to_string()),
        geometry: *geometry,
        flyby_speed_km_s: v,
        flyby_time_s: 0.0,
        flyby_state: crate::astro::StateVector::from_slice(x0.as_slice()),
        tli,
        eei,
        iterations: r.iterations,
        function_evaluations: r.function_evaluations,
        jacobian_evaluations: r.jacobian_evaluations,
        propagations: problem.propagations.get(),
        residual_norm: r.residuals.norm(),
        totals: super::flyby::SolveTotals::one(r.iterations, problem.propagations.get()),
    })
}

/// Continuation steps of §3.5.1: Δh = 25 km for retrograde cislunar free returns, 100 km for
/// the others; angles in 1° steps.
pub(crate) fn altitude_step_km(fr_type: FreeReturnType) -> f64 {
    match (fr_type.passage, fr_type.departure) {
        (super::Passage::Cislunar, Departure::Retrograde) => 25.0,
        _ => 100.0,
    }
}

pub const ANGLE_STEP_DEG: f64 = 1.0;

/// The flyby azimuth for an out-of-plane angle α of a type 1 free return whose planar member has
/// azimuth θ₀: chapter 5's ϕ is "positive north from west", so θ = 270° + α for a westward
/// flyby and 90° − α for an eastward one.
pub(crate) fn type1_azimuth_deg(planar_azimuth_deg: f64, angle_deg: f64) -> f64 {
    if (planar_azimuth_deg.rem_euclid(360.0) - 270.0).abs() < 1e-9 { 270.0 + angle_deg } else { 90.0 - angle_deg }
}

/// A solved member and the unknowns the continuation carries.
fn unknowns(fr: &FreeReturn) -> DVector<f64> {
    DVector::from_vec(vec![fr.flyby_speed_km_s, fr.eei.time_from_flyby_s / DAY_S])
}

fn jump_bounds() -> DVector<f64> {
    // km/s and days: a branch jump moves v by ~0.1 km/s and the flight time by days (addendum).
    DVector::from_vec(vec![0.05, 0.3])
}

/// Continues a symmetric free return from `start` along λ ↦ (geometry, target), λ from 0 to 1,
/// in `steps` equal steps; `node` sees every accepted member.
pub(crate) fn continue_symmetric(
    model: &CrtbpModel,
    fr_type: FreeReturnType,
    start: &FreeReturn,
    path: impl Fn(f64) -> (FlybyGeometry, EntryTarget),
    steps: usize,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
    node: impl FnMut(&FreeReturn),
) -> Result<FreeReturn, FreeReturnError> {
    follow_free_return(
        start,
        &path(1.0).0,
        steps,
        unknowns,
        jump_bounds(),
        |lam, guess| {
            let (g, t) = path(lam);
            solve_symmetric(model, fr_type, &g, &t, guess[0], guess[1] * DAY_S, corrector, control)
        },
        node,
    )
}

/// A symmetric free return of any Table 3.1 type, from nothing but the request (§3.4–3.5.1):
/// the two-body estimate and its base free return, then continuation of the EEI target, the
/// flyby altitude and finally the out-of-plane angle (the azimuth offset for type 1, the latitude
/// for type 2; ignored for type 0).
pub fn symmetric_free_return(
    model: &CrtbpModel,
    fr_type: FreeReturnType,
    altitude_km: f64,
    out_of_plane_deg: f64,
    target: &EntryTarget,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<FreeReturn, FreeReturnError> {
    let planar = planar_free_return(model, fr_type, altitude_km, target, corrector, control, |_| {})?;
    continue_out_of_plane(model, fr_type, &planar, out_of_plane_deg, target, corrector, control, |_| {})
}

/// The planar (type 0) member at `altitude_km`; `node` sees every member on the way.
pub fn planar_free_return(
    model: &CrtbpModel,
    fr_type: FreeReturnType,
    altitude_km: f64,
    target: &EntryTarget,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
    mut node: impl FnMut(&FreeReturn),
) -> Result<FreeReturn, FreeReturnError> {
    let planar_type = fr_type.planar();
    FlybyGeometry::planar(altitude_km, 270.0, fr_type.passage).validate()?;
    target.validate("eei_target")?;
    let base = seed::base_free_return(model, fr_type.passage, fr_type.departure, corrector, control)?;
    // EEI target first, at the base altitude (the base returns at the seed's 121 km and 0°).
    let g0 = base.geometry;
    let t0 = EntryTarget { altitude_km: base.eei.altitude_km, flight_path_deg: 0.0 };
    let target_steps = ((target.flight_path_deg - t0.flight_path_deg).abs() / ANGLE_STEP_DEG)
        .max((target.altitude_km - t0.altitude_km).abs() / 100.0)
        .ceil() as usize;
    let at_target = continue_symmetric(
        model,
        planar_type,
        &base,
        |lam| {
            (
                g0,
                EntryTarget {
                    altitude_km: t0.altitude_km + lam * (target.altitude_km - t0.altitude_km),
                    flight_path_deg: t0.flight_path_deg + lam * (target.flight_path_deg - t0.flight_path_deg),
                },
            )
        },
        target_steps,
        corrector,
        control,
        |_| {},
    )?;
    let dh = altitude_step_km(fr_type);
    let steps = ((altitude_km - g0.altitude_km).abs() / dh).ceil() as usize;
    continue_symmetric(
        model,
        planar_type,
        &at_target,
        |lam| (FlybyGeometry { altitude_km: g0.altitude_km + lam * (altitude_km - g0.altitude_km), ..g0 }, *target),
        steps,
        corrector,
        control,
        &mut node,
    )
}

/// A family on an altitude grid (§3.6, Figs. 3.11–3.12): one member per altitude, each continued
/// from the previous one (with step halving inside a grid interval). Stops at the first altitude
/// that cannot be reached and returns what was solved with the reason.
pub fn altitude_family(
    model: &CrtbpModel,
    fr_type: FreeReturnType,
    first: &FreeReturn,
    altitudes_km: &[f64],
    target: &EntryTarget,
    corrector: &CorrectorOptions,
    mut progress: impl FnMut(usize, &FreeReturn),
) -> (Vec<FreeReturn>, Option<FreeReturnError>) {
    let mut members: Vec<FreeReturn> = Vec::with_capacity(altitudes_km.len());
    for (i, &h) in altitudes_km.iter().enumerate() {
        let from = members.last().unwrap_or(first);
        let g0 = from.geometry;
        let geometry = FlybyGeometry { altitude_km: h, ..g0 };
        // The secant through the last two members predicts this one; accept it if the corrector
        // lands near the prediction, else fall back to a continuation with step halving.
        let direct = match members.as_slice() {
            [.., a, b] if (b.geometry.altitude_km - a.geometry.altitude_km).abs() > 0.0 => {
                let s = (h - b.geometry.altitude_km) / (b.geometry.altitude_km - a.geometry.altitude_km);
                let guess = unknowns(b) + (unknowns(b) - unknowns(a)) * s;
                solve_symmetric(
                    model,
                    fr_type,
                    &geometry,
                    target,
                    guess[0],
                    guess[1] * DAY_S,
                    corrector,
                    &mut SolveControl::default(),
                )
                .ok()
                .filter(|fr| (unknowns(fr) - &guess).abs().iter().zip(jump_bounds().iter()).all(|(j, m)| j <= m))
            }
            _ => None,
        };
        let next = match direct {
            Some(fr) => Ok(fr),
            None => continue_symmetric(
                model,
                fr_type,
                from,
                |l| (FlybyGeometry { altitude_km: g0.altitude_km + l * (h - g0.altitude_km), ..g0 }, *target),
                1,
                corrector,
                &mut SolveControl::default(),
                |_| {},
            ),
        };
        match next {
            Ok(fr) => {
                progress(i, &fr);
                members.push(fr);
            }
            Err(e) => return (members, Some(e)),
        }
    }
    (members, None)
}

/// The geometry of a symmetric member at out-of-plane angle α from its planar member.
pub(crate) fn out_of_plane_geometry(fr_type: FreeReturnType, planar: &FlybyGeometry, angle_deg: f64) -> FlybyGeometry {
    match fr_type.symmetry {
        Symmetry::Planar => *planar,
        Symmetry::AxisRotation => {
            FlybyGeometry { azimuth_deg: type1_azimuth_deg(planar.azimuth_deg, angle_deg), ..*planar }
        }
        Symmetry::VerticalPlane => FlybyGeometry { latitude_deg: angle_deg, ..*planar },
    }
}

/// Continues a planar member out of the plane to angle α in 1° steps.
pub fn continue_out_of_plane(
    model: &CrtbpModel,
    fr_type: FreeReturnType,
    planar: &FreeReturn,
    angle_deg: f64,
    target: &EntryTarget,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
    node: impl FnMut(&FreeReturn),
) -> Result<FreeReturn, FreeReturnError> {
    if fr_type.symmetry == Symmetry::Planar || angle_deg == 0.0 {
        return Ok(FreeReturn { label: Some(fr_type.to_string()), ..planar.clone() });
    }
    out_of_plane_geometry(fr_type, &planar.geometry, angle_deg).validate()?;
    let steps = (angle_deg.abs() / ANGLE_STEP_DEG).ceil() as usize;
    let start = FreeReturn { label: Some(fr_type.to_string()), ..planar.clone() };
    continue_symmetric(
        model,
        fr_type,
        &start,
        |lam| (out_of_plane_geometry(fr_type, &planar.geometry, lam * angle_deg), *target),
        steps,
        corrector,
        control,
        node,
    )
}

/// The largest out-of-plane angle with a symmetric free return at this flyby altitude (the
/// "Max Azimuth" of Table 5.3 for type 1, "Max Latitude" of Table 5.4 for type 2): continued in
/// 1° steps until the corrector fails, then in halved steps down to `resolution_deg` (the seed
/// stepped 0.01° until its solver failed).
///
/// The family is followed through the polar TLI orbit: near its fold the departure sense
/// changes (h_z(TLI) → 0 about 0.1° before the fold at 10000 km), and the seed's tables follow
/// the family to the fold, not to the change of sense. The returned member may therefore be
/// just retrograde.
pub fn max_out_of_plane_angle(
    model: &CrtbpModel,
    fr_type: FreeReturnType,
    planar: &FreeReturn,
    target: &EntryTarget,
    resolution_deg: f64,
    corrector: &CorrectorOptions,
) -> Result<(f64, FreeReturn), FreeReturnError> {
    if fr_type.symmetry == Symmetry::Planar {
        return Err(FreeReturnError::InvalidInput {
            field: "type",
            reason: "a planar free return has no out-of-plane angle".into(),
        });
    }
    let limit = match fr_type.symmetry {
        Symmetry::VerticalPlane => 90.0,
        _ => 89.0,
    };
    let start = FreeReturn { label: Some(fr_type.to_string()), ..planar.clone() };
    let geometry = |a: f64| out_of_plane_geometry(fr_type, &planar.geometry, a);
    let (mut good, mut good_fr) = (0.0, start.clone());
    let mut history: Vec<(f64, DVector<f64>)> = vec![(0.0, unknowns(&start))];
    let predict = |hist: &[(f64, DVector<f64>)], a: f64| -> DVector<f64> {
        match hist {
            [.., (a0, x0), (a1, x1)] => x1 + (x1 - x0) * ((a - a1) / (a1 - a0)),
            [.., (_, x1)] => x1.clone(),
            [] => unreachable!(),
        }
    };
    let try_at = |a: f64, hist: &[(f64, DVector<f64>)]| -> Option<FreeReturn> {
        let guess = predict(hist, a);
        let fr = solve_symmetric_with(
            model,
            fr_type,
            &geometry(a),
            target,
            (guess[0], guess[1] * DAY_S),
            None,
            corrector,
            &mut SolveControl::default(),
        )
        .ok()?;
        let jump = (unknowns(&fr) - &guess).abs();
        jump.iter().zip(jump_bounds().iter()).all(|(j, m)| j <= m).then_some(fr)
    };
    // Step-halving, not bisection: a step can fail because it is too long for the corrector
    // (at 90000 km a 1° step from 4° does) as well as because it crosses the fold, so after a
    // success the search goes on from there.
    // Halved down to `resolution_deg` itself (not to the power-of-two fraction of a degree
    // above it): the answer is the largest angle solved, and one `resolution_deg` beyond it
    // failed.
    if !(resolution_deg.is_finite() && resolution_deg > 0.0) {
        return Err(FreeReturnError::InvalidInput {
            field: "resolution_deg",
            reason: format!("{resolution_deg} is not a positive angle"),
        });
    }
    let mut step = ANGLE_STEP_DEG.max(resolution_deg);
    loop {
        let a = (good + step).min(limit);
        match try_at(a, &history) {
            Some(fr) => {
                history.push((a, unknowns(&fr)));
                (good, good_fr) = (a, fr);
                if a >= limit {
                    break;
                }
            }
            None if step <= resolution_deg => break,
            None => step = (step / 2.0).max(resolution_deg),
        }
    }
    Ok((good, good_fr))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagate::events::{MoonDistance, MoonLocation};
    use crate::propagate::{Crossing, EventFunction, propagate_state};

    const SOI_KM: f64 = 66_167.8;

    fn min_time_0ai(target: EntryTarget) -> (CrtbpModel, FreeReturn) {
        let m = CrtbpModel::default();
        let g = FlybyGeometry::planar(100.0, 270.0, super::super::Passage::Circumlunar);
        let fr = solve_symmetric(
            &m,
            "0Ai".parse().unwrap(),
            &g,
            &target,
            2.5,
            2.8 * DAY_S,
            &default_corrector(),
            &mut SolveControl::default(),
        )
        .unwrap();
        (m, fr)
    }

    /// Time from `state` to the sphere of influence (km), crossing in `direction`.
    fn time_to_soi(m: &CrtbpModel, state: &crate::astro::StateVector, direction: Crossing) -> f64 {
        let mut ev = MoonDistance {
            moon: MoonLocation::Fixed(m.crtbp.moon_position_km()),
            radius_km: SOI_KM,
            direction,
            terminal: true,
            label: "soi".into(),
        };
        let mut evs: [&mut dyn EventFunction; 1] = [&mut ev];
        let sol = propagate_state(&m.crtbp, 0.0, &state.to_vector6(), 10.0 * DAY_S, &m.integrator, &mut evs).unwrap();
        assert!(sol.stopped_by_event.is_some());
        sol.t_s
    }

    /// Digest §9 item 14: minimum-time 0Ai, flyby 100 km, EEI 121 km at −6°: v = 2.56296 km/s
    /// (±0.5 m/s), t_EEI = 246845 s (±50 s), round trip 5.714 d (the text's "5.6 days", A1),
    /// v_EEI = 10.99225 km/s rotating and 11.00948 km/s inertial.
    #[test]
    fn item_14_minimum_time_0ai() {
        let (m, fr) = min_time_0ai(EntryTarget::APOLLO_EEI);
        assert!((fr.flyby_speed_km_s - 2.56296).abs() < 0.5e-3, "v = {}", fr.flyby_speed_km_s);
        assert!((fr.eei.time_from_flyby_s - 246_845.0).abs() < 50.0, "t = {}", fr.eei.time_from_flyby_s);
        assert!((fr.round_trip_s() / DAY_S - 5.714).abs() < 1e-3);
        assert!((fr.eei.speed_km_s - 10.99225).abs() < 1e-5, "{}", fr.eei.speed_km_s);
        assert!((fr.eei.inertial_speed_km_s - 11.00948).abs() < 1e-5, "{}", fr.eei.inertial_speed_km_s);
        assert!(fr.residual_norm < CONVERGENCE_NORM);
        assert!((fr.eei.altitude_km - 121.0).abs() < 1e-4 && (fr.eei.flight_path_deg + 6.0).abs() < 1e-6);
        // The image: TLI at the EEI altitude with γ = +6°, departing posigrade.
        assert!((fr.tli.altitude_km - 121.0).abs() < 1e-4 && (fr.tli.flight_path_deg - 6.0).abs() < 1e-6);
        assert_eq!(fr.departure(), Departure::Posigrade);
        let _ = m;
    }

    /// Every corrector that can reach the item-14 root from a 1 % guess lands on the same one:
    /// Powell's hybrid (Broyden-updated) and the dogleg, with tangent Jacobians.
    #[test]
    fn hybrid_and_dogleg_agree_on_the_minimum_time_0ai() {
        let (m, exact) = min_time_0ai(EntryTarget::APOLLO_EEI);
        let g = exact.geometry;
        let (v, t) = (exact.flyby_speed_km_s * 1.01, exact.eei.time_from_flyby_s * 1.01);
        for method in [CorrectorMethod::Dogleg, CorrectorMethod::Hybrid] {
            let c = CorrectorOptions { method, ..default_corrector() };
            let fr = solve_symmetric(
                &m,
                "0Ai".parse().unwrap(),
                &g,
                &EntryTarget::APOLLO_EEI,
                v,
                t,
                &c,
                &mut SolveControl::default(),
            )
            .unwrap();
            assert!((fr.flyby_speed_km_s - exact.flyby_speed_km_s).abs() < 1e-9, "{method:?}");
            assert!((fr.eei.time_from_flyby_s - exact.eei.time_from_flyby_s).abs() < 1e-4, "{method:?}");
        }
    }

    /// Items 15 and 17: TLI→SOI entry 194976 s (Table 5.1's initial t_R, ±30 s) and flyby→SOI
    /// exit 51869 s, each by its own propagation (the first from the image TLI state).
    #[test]
    fn items_15_17_sphere_of_influence_times() {
        let (m, fr) = min_time_0ai(EntryTarget::APOLLO_EEI);
        let tli_to_soi = time_to_soi(&m, &fr.tli.state, Crossing::Falling);
        assert!((tli_to_soi - 194_976.0).abs() < 30.0, "TLI→SOI {tli_to_soi}");
        let flyby_to_soi = time_to_soi(&m, &fr.flyby_state, Crossing::Rising);
        assert!((flyby_to_soi - 51_869.0).abs() < 5.0, "flyby→SOI {flyby_to_soi}");
        // Symmetry: the two add up to t_EEI to the integrator's event accuracy.
        assert!((tli_to_soi + flyby_to_soi - fr.eei.time_from_flyby_s).abs() < 1e-3);
    }

    /// Item 16: EEI at 121 km and γ = 0° (the chapter-5 start, A2): v = 2.562562 km/s,
    /// t_EEI = 247043.7 s against Table 5.7's ±247044 s (±30 s).
    #[test]
    fn item_16_eei_flight_path_zero() {
        let (_, fr) = min_time_0ai(EntryTarget { altitude_km: 121.0, flight_path_deg: 0.0 });
        assert!((fr.flyby_speed_km_s - 2.562562).abs() < 0.5e-3, "v = {}", fr.flyby_speed_km_s);
        assert!((fr.eei.time_from_flyby_s - 247_044.0).abs() < 30.0, "t = {}", fr.eei.time_from_flyby_s);
    }

    /// The whole path: the TLI half of a symmetric free return is the image of the EEI half.
    #[test]
    fn the_trajectory_is_its_own_image() {
        let (m, fr) = min_time_0ai(EntryTarget::APOLLO_EEI);
        let path = fr.trajectory(&m).unwrap();
        let (t_first, first) = path.first().unwrap();
        let (t_last, last) = path.last().unwrap();
        assert!((t_first + fr.eei.time_from_flyby_s).abs() < 1e-6 && (t_last - fr.eei.time_from_flyby_s).abs() < 1e-6);
        assert!(
            (first.position_km - fr.tli.state.position_km).norm() < 1e-3,
            "{:?}",
            first.position_km - fr.tli.state.position_km
        );
        assert!((last.position_km - fr.eei.state.position_km).norm() < 1e-9);
        assert!(path.windows(2).all(|w| w[1].0 > w[0].0));

        // Sampled every 10 minutes from the dense output: the same ends, steps of 600 s (but
        // the last ones), and each sample on the step-sampled path's own curve.
        let sampled = fr.sampled_trajectory(&m, 600.0).unwrap();
        assert!((sampled[0].1.position_km - first.position_km).norm() < 1e-9);
        assert!((sampled.last().unwrap().1.position_km - last.position_km).norm() < 1e-9);
        assert!(sampled.windows(2).all(|w| w[1].0 > w[0].0 && w[1].0 - w[0].0 <= 600.0 + 1e-9));
        let n = (2.0 * fr.eei.time_from_flyby_s / 600.0).ceil() as usize;
        assert!(sampled.len() == n + 1 || sampled.len() == n + 2, "{} samples for {n} intervals", sampled.len());
        assert!(matches!(
            fr.sampled_trajectory(&m, 0.0),
            Err(FreeReturnError::InvalidInput { field: "interval_s", .. })
        ));
    }

    /// §3.4–3.5.1 end to end: from the two-body seed alone, the base free return continued to
    /// h = 100 km and EEI −6° is the item-14 solution; each planar type keeps its passage and
    /// departure sense.
    #[test]
    fn every_planar_type_from_the_two_body_seed() {
        let m = CrtbpModel::default();
        let c = default_corrector();
        let (_, direct) = min_time_0ai(EntryTarget::APOLLO_EEI);
        for label in ["0Ai", "0Aii", "0Bi", "0Bii"] {
            let ty: FreeReturnType = label.parse().unwrap();
            let fr =
                planar_free_return(&m, ty, 100.0, &EntryTarget::APOLLO_EEI, &c, &mut SolveControl::default(), |_| {})
                    .unwrap();
            assert_eq!(fr.departure(), ty.departure, "{label}");
            let flyby_x = fr.flyby_state.position_km.x - m.crtbp.moon_position_km().x;
            assert_eq!(flyby_x.signum(), ty.passage.side(), "{label}");
            assert!((fr.geometry.altitude_km - 100.0).abs() < 1e-9);
            assert!((fr.eei.flight_path_deg + 6.0).abs() < 1e-6 && (fr.eei.altitude_km - 121.0).abs() < 1e-4);
            if label == "0Ai" {
                assert!((fr.flyby_speed_km_s - direct.flyby_speed_km_s).abs() < 1e-7);
                assert!((fr.eei.time_from_flyby_s - direct.eei.time_from_flyby_s).abs() < 1e-3);
            }
        }
    }
}

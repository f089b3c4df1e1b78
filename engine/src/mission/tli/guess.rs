//! Automatic initial guesses (no guess given) and the reasons a target cannot be reached.

use super::TliError;
use super::coplanar::SeedTliProblem;
use super::onboard::OnboardTliProblem;
use super::predictor::FlybyBranch;
use super::targets::PeriluneTargets;
use crate::astro::Body;
use crate::solve::ResidualProblem;
use nalgebra::DVector;

/// Starts for the automatic guess: local minima of ‖F‖ along a γ scan at the Hohmann ΔV.
pub(super) fn automatic_starts(
    problem: &SeedTliProblem<'_>,
    dv_hohmann: f64,
    max_tof_s: f64,
) -> Result<Vec<DVector<f64>>, TliError> {
    let n = problem.n_variables();
    let predictor = problem.predictor.for_scan(max_tof_s);
    let mut scan: Vec<(f64, f64)> = Vec::new();
    let mut gamma_deg = 70.0;
    while gamma_deg <= 200.0 + 1e-9 {
        let mut x = DVector::zeros(n);
        x[0] = dv_hohmann;
        x[1] = f64::to_radians(gamma_deg);
        match problem.predict_scan(&predictor, &x) {
            Ok(p) if p.time_of_flight_s <= max_tof_s => {
                scan.push((gamma_deg, problem.targets.residuals(&p, &problem.scaling).norm()))
            }
            Ok(_) => scan.push((gamma_deg, f64::INFINITY)),
            Err(TliError::NoPerilune { .. }) => scan.push((gamma_deg, f64::INFINITY)),
            Err(e @ TliError::Ephemeris(_)) => return Err(e),
            Err(_) => scan.push((gamma_deg, f64::INFINITY)),
        }
        gamma_deg += 2.0;
    }
    let mut minima: Vec<(f64, f64)> = (0..scan.len())
        .filter(|&i| {
            let f = scan[i].1;
            f.is_finite() && (i == 0 || f <= scan[i - 1].1) && (i + 1 == scan.len() || f <= scan[i + 1].1)
        })
        .map(|i| scan[i])
        .collect();
    minima.sort_by(|a, b| a.1.total_cmp(&b.1));
    Ok(minima
        .into_iter()
        .take(4)
        .map(|(g, _)| {
            let mut x = DVector::zeros(n);
            x[0] = dv_hohmann;
            x[1] = g.to_radians();
            x
        })
        .collect())
}

/// Points (γ deg, ΔV, latitude deg, inclination deg) on the r_p = target contour, direct
/// transfers only: for each γ of a 1° scan over 70°–200°, ΔV by secant from just below and just
/// above the Hohmann estimate (the contour has a root on each side of the impact line).
pub(super) fn radius_contour(
    problem: &SeedTliProblem<'_>,
    rp_target: f64,
    max_tof_s: f64,
) -> Vec<(f64, f64, f64, f64)> {
    let dv0 = problem.orbit().hohmann_dv_km_s();
    let n = problem.n_variables();
    // Points on the contour are starts and band limits, found to 1 km.
    let predictor = problem.predictor.for_scan(max_tof_s);
    let rp_at = |dv: f64, gamma_deg: f64| -> Option<(f64, f64, f64)> {
        let mut x = DVector::zeros(n);
        x[0] = dv;
        x[1] = gamma_deg.to_radians();
        problem
            .predict_scan(&predictor, &x)
            .ok()
            .filter(|p| p.time_of_flight_s <= max_tof_s)
            .map(|p| (p.radius_km - rp_target, p.latitude_deg, p.inclination_deg))
    };
    let mut out = Vec::new();
    for gamma in (70..=200).map(f64::from) {
        for (a0, b0) in [(dv0 - 0.02, dv0 - 0.005), (dv0 + 0.005, dv0 + 0.02)] {
            let (mut a, mut b) = (a0, b0);
            let (Some(mut fa), Some(mut fb)) = (rp_at(a, gamma), rp_at(b, gamma)) else { continue };
            for _ in 0..12 {
                if fb.0.abs() < 1.0 || fb.0 == fa.0 {
                    break;
                }
                let c = b - fb.0 * (b - a) / (fb.0 - fa.0);
                if !c.is_finite() || (c - dv0).abs() > 0.2 {
                    break;
                }
                let Some(fc) = rp_at(c, gamma) else { break };
                (a, fa, b, fb) = (b, fb, c, fc);
            }
            if fb.0.abs() < 1.0 && !out.iter().any(|o: &(f64, f64, f64, f64)| o.0 == gamma && (o.1 - b).abs() < 1e-5) {
                out.push((gamma, b, fb.1, fb.2));
            }
        }
    }
    out
}

/// Starts where the latitude along the r_p contour crosses the target latitude.
/// With `branch`, only on that side of the impact line (front-side flybys are retrograde,
/// inclination > 90°).
pub(super) fn contour_starts(
    problem: &SeedTliProblem<'_>,
    contour: &[(f64, f64, f64, f64)],
    lat_target: f64,
    branch: Option<FlybyBranch>,
) -> Vec<DVector<f64>> {
    let n = problem.n_variables();
    let mut out = Vec::new();
    let on_branch = |c: &(f64, f64, f64, f64)| branch.is_none_or(|b| (c.3 > 90.0) == (b == FlybyBranch::FrontSide));
    for (i, a) in contour.iter().enumerate().filter(|(_, a)| on_branch(a)) {
        // The neighbour one degree on, on the same side of the impact line (closest ΔV).
        let Some(b) = contour[i + 1..]
            .iter()
            .filter(|b| (b.0 - a.0 - 1.0).abs() < 1e-9 && (b.3 > 90.0) == (a.3 > 90.0))
            .min_by(|x, y| (x.1 - a.1).abs().total_cmp(&(y.1 - a.1).abs()))
        else {
            continue;
        };
        if (a.2 - lat_target) * (b.2 - lat_target) <= 0.0 {
            let t = (lat_target - a.2) / (b.2 - a.2);
            let mut x = DVector::zeros(n);
            x[0] = a.1 + t * (b.1 - a.1);
            x[1] = (a.0 + t * (b.0 - a.0)).to_radians();
            out.push(x);
        }
    }
    out
}

/// Why no coplanar trajectory meets the targets, from the latitude band along the contour.
pub(super) fn unreachable_reason(contour: &[(f64, f64, f64, f64)], targets: &PeriluneTargets) -> String {
    unreachable_on(contour, targets, None)
}

/// As [`unreachable_reason`], for one flyby branch (or both).
pub(super) fn unreachable_on(
    contour: &[(f64, f64, f64, f64)],
    targets: &PeriluneTargets,
    branch: Option<FlybyBranch>,
) -> String {
    let advice = "free the out-of-plane angle (onboard formulation)";
    let (Some(rp_target), Some(lat_target)) = (targets.radius_km, targets.latitude_deg) else {
        return format!("the correctors found no coplanar (ΔV, γ) meeting the targets; {advice}");
    };
    if contour.is_empty() {
        return format!("no coplanar direct transfer reaches a perilune radius of {rp_target} km; {advice}");
    }
    let band = |front: bool| {
        let lats = contour.iter().filter(|c| (c.3 > 90.0) == front).map(|c| c.2);
        let lo = lats.clone().fold(f64::INFINITY, f64::min);
        let hi = lats.fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let describe =
        |(lo, hi): (f64, f64)| if lo.is_finite() { format!("{lo:.3}° .. {hi:.3}°") } else { "none".to_string() };
    let (back, front) = (band(false), band(true));
    let inside = |(lo, hi): (f64, f64)| lat_target >= lo && lat_target <= hi;
    if let Some(b) = branch {
        let (name, b) = match b {
            FlybyBranch::FrontSide => ("front-side", front),
            FlybyBranch::BackSide => ("back-side", back),
        };
        return if inside(b) {
            format!(
                "the r_p = {rp_target} km contour reaches latitude {lat_target}° on {name} flybys ({}), but no coplanar (ΔV, γ) started from there converged; {advice}",
                describe(b)
            )
        } else {
            format!(
                "latitude {lat_target}° is outside the band coplanar {name} flybys reach along the r_p = {rp_target} km contour ({}); {advice}",
                describe(b)
            )
        };
    }
    if !inside(back) && !inside(front) {
        format!(
            "latitude {lat_target}° is outside the bands a coplanar departure reaches along the r_p = {rp_target} km contour (back-side flybys {}, front-side {}); {advice}",
            describe(back),
            describe(front)
        )
    } else {
        format!(
            "the r_p = {rp_target} km contour reaches latitude {lat_target}° (back-side {}, front-side {}), but no coplanar (ΔV, γ) started from there converged; {advice}",
            describe(back),
            describe(front)
        )
    }
}

/// Initial guess for the onboard problem: pitch = yaw = 0, ΔV to raise apogee to the Moon's
/// distance from the current radius, and the ignition delay (over one parking-orbit period, in
/// 24 steps) with the smallest scaled residual.
pub fn onboard_initial_guess(problem: &OnboardTliProblem<'_>) -> Result<[f64; 4], TliError> {
    let starts = onboard_starts(problem)?;
    let best = starts.iter().min_by(|a, b| a.0.total_cmp(&b.0)).map(|s| s.1);
    best.ok_or_else(|| TliError::Unreachable {
        reason:
            "no ignition time in one parking-orbit period reaches a lunar perilune within the time-of-flight window"
                .into(),
    })
}

/// Starts for the onboard problem, (scaled residual, [delay s, ΔV km/s, pitch, yaw]): over one
/// parking-orbit period in 24 ignition delays and two ΔV, the local minima of the residual along
/// the delay whose first perilune comes within the time-of-flight window (direct transfers,
/// not loops past apogee), best first, at most four.
pub(super) fn onboard_starts(problem: &OnboardTliProblem<'_>) -> Result<Vec<(f64, [f64; 4])>, TliError> {
    let mu = problem.predictor.dynamics.gm_earth_km3_s2;
    let s = &problem.departure.nav_state;
    let r = s.position_km.norm();
    let period = problem.departure.parking_period_s(mu);
    let r_moon =
        problem.predictor.ephemeris().state(Body::Moon, Body::Earth, problem.departure.nav_epoch)?.position_km.norm();
    let dv = (2.0 * mu * (1.0 / r - 1.0 / (r + r_moon))).sqrt() - s.velocity_km_s.norm();
    let lead = problem.departure.min_lead_s.max(0.0);
    let max_tof = problem.departure.max_time_of_flight_s;
    let predictor = problem.predictor.for_scan(max_tof);
    let mut minima = Vec::new();
    for ddv in [0.0, 0.01] {
        let scan: Vec<(f64, f64)> = (0..24)
            .map(|k| {
                let delay = lead + period * k as f64 / 24.0;
                let x = DVector::from_vec(vec![delay / problem.departure.delay_scale_s, dv + ddv, 0.0, 0.0]);
                let f = match problem.predict_scan(&predictor, &x) {
                    Ok(p) if p.time_of_flight_s <= max_tof => problem.targets.residuals(&p, &problem.scaling).norm(),
                    _ => f64::INFINITY,
                };
                (delay, f)
            })
            .collect();
        // Local minima around the period (the scan is periodic in the delay).
        for i in 0..scan.len() {
            let (prev, next) = (scan[(i + scan.len() - 1) % scan.len()].1, scan[(i + 1) % scan.len()].1);
            if scan[i].1.is_finite() && scan[i].1 <= prev && scan[i].1 <= next {
                minima.push((scan[i].1, [scan[i].0, dv + ddv, 0.0, 0.0]));
            }
        }
    }
    minima.sort_by(|a, b| a.0.total_cmp(&b.0));
    minima.truncate(4);
    Ok(minima)
}

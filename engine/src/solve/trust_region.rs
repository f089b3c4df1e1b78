//! Trust-region correctors: Powell's dogleg (seed-000) and Powell's hybrid method (a dogleg on
//! a Broyden-updated Jacobian, MINPACK hybrj), one loop for both.

use super::newton::newton_step;
use super::{CorrectorResult, Eval, JacobianSource, ResidualProblem, Run, SolveError, Termination};
use nalgebra::{DMatrix, DVector};

/// The dogleg step in a trust region of radius Δ: the Gauss–Newton step if it fits, else the
/// Cauchy point, else the dogleg path to the boundary.
fn dogleg_step(j: &DMatrix<f64>, f: &DVector<f64>, delta: f64) -> DVector<f64> {
    let g = j.transpose() * f;
    let jg = j * &g;
    let p_sd =
        if jg.norm_squared() > 0.0 { -&g * (g.norm_squared() / jg.norm_squared()) } else { DVector::zeros(g.len()) };
    let p_gn = newton_step(j, f).unwrap_or_else(|| p_sd.clone());
    if p_gn.norm() <= delta {
        p_gn
    } else if p_sd.norm() >= delta {
        &p_sd * (delta / p_sd.norm())
    } else {
        // p_sd + τ (p_gn − p_sd) with |p| = Δ.
        let d = &p_gn - &p_sd;
        let (a, b, c) = (d.norm_squared(), 2.0 * p_sd.dot(&d), p_sd.norm_squared() - delta * delta);
        let tau = (-b + (b * b - 4.0 * a * c).max(0.0).sqrt()) / (2.0 * a);
        &p_sd + d * tau
    }
}

/// How a trust-region corrector keeps its Jacobian.
#[derive(Clone, Copy, PartialEq, Eq)]
enum JacobianPolicy {
    /// Recomputed from the problem after every accepted step (Powell's dogleg).
    Fresh,
    /// Powell's hybrid method (MINPACK hybrj; Powell 1970): updated after every trial by
    /// Broyden's rank-1 formula B ← B + (Δf − B p) pᵀ / pᵀp, and recomputed from the problem
    /// only after two consecutive steps whose actual reduction is under a tenth of the predicted
    /// one. A close guess then costs one residual per iteration instead of a Jacobian as well.
    Broyden,
}

pub(super) fn hybrid<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, '_, P>,
    x: DVector<f64>,
    f: DVector<f64>,
) -> Result<CorrectorResult, SolveError> {
    trust_region(run, x, f, JacobianPolicy::Broyden)
}

/// Powell's dogleg in a trust region (as MATLAB's fsolve 'trust-region-dogleg'): the
/// Gauss–Newton step if it fits, else the Cauchy point, else the dogleg path to the boundary;
/// the radius follows the ratio of actual to predicted reduction.
pub(super) fn dogleg<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, '_, P>,
    x: DVector<f64>,
    f: DVector<f64>,
) -> Result<CorrectorResult, SolveError> {
    trust_region(run, x, f, JacobianPolicy::Fresh)
}

/// The trust-region loop of [`dogleg`] and [`hybrid`]; they differ only in `policy`.
fn trust_region<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, '_, P>,
    mut x: DVector<f64>,
    mut f: DVector<f64>,
    policy: JacobianPolicy,
) -> Result<CorrectorResult, SolveError> {
    let mut delta = run.options.initial_trust_radius;
    let mut j = match run.jacobian(&x, &f)? {
        Some(j) => j,
        None => return Ok(run.finish(x, f, Termination::Stalled, 0)),
    };
    let fused_jacobian = policy == JacobianPolicy::Fresh && run.options.jacobian != JacobianSource::FiniteDifference;
    let mut poor = 0;
    // MINPACK hybrd's "not making good progress" test (its info = 5): ten iterations in a row
    // that each take less than 0.1 % off ‖F‖ mean a local minimum of ‖F‖ that is not a root,
    // or a valley too flat to follow; the rest of the budget would be spent in it.
    let mut slow = 0;
    let mut iteration = 0;
    while iteration < run.options.max_iterations {
        iteration += 1;
        if let Some(t) = run.out_of_budget() {
            return Ok(run.finish(x, f, t, iteration - 1));
        }
        let p = dogleg_step(&j, &f, delta);
        let predicted = f.norm_squared() - (&f + &j * &p).norm_squared();
        // With variational Jacobians the dogleg takes J at the trial point from the same
        // propagation as F: one propagation per iteration instead of two.
        let (trial, trial_jacobian) =
            if fused_jacobian { run.f_and_jacobian(&(&x + &p))? } else { (run.f(&(&x + &p))?, None) };
        let (rho, f_new) = match trial {
            Eval::Value(fv) => ((f.norm_squared() - fv.norm_squared()) / predicted.max(1e-300), Some(fv)),
            Eval::Infeasible(_) => (-1.0, None),
        };
        if rho < 0.25 {
            delta = 0.25 * p.norm();
        } else if rho > 0.75 && (p.norm() - delta).abs() <= 1e-9 * delta.max(1e-300) * 1e3 {
            delta *= 2.0;
        }
        if policy == JacobianPolicy::Broyden {
            poor = if rho < 0.1 { poor + 1 } else { 0 };
            if let Some(fv) = &f_new {
                let pp = p.norm_squared();
                if pp > 0.0 {
                    j += (fv - &f - &j * &p) * p.transpose() / pp;
                }
            }
        }
        let accepted = rho > 1e-4 && f_new.is_some();
        if let (true, Some(fv)) = (accepted, f_new) {
            let reduction = 1.0 - fv.norm() / f.norm();
            slow = if reduction >= 1e-3 { 0 } else { slow + 1 };
            x += &p;
            f = fv;
            run.tell(iteration, &f, p.norm());
            if run.converged(&f) {
                return Ok(run.finish(x, f, Termination::Converged, iteration));
            }
        } else {
            slow += 1;
            run.tell(iteration, &f, 0.0);
            if delta < 1e-14 {
                return Ok(run.finish(x, f, Termination::Stalled, iteration));
            }
        }
        if slow >= 10 {
            return Ok(run.finish(x, f, Termination::Stalled, iteration));
        }
        let refresh = match policy {
            JacobianPolicy::Fresh => accepted,
            JacobianPolicy::Broyden => poor >= 2,
        };
        if refresh {
            if let Some(t) = run.out_of_budget() {
                return Ok(run.finish(x, f, t, iteration));
            }
            let fresh = match trial_jacobian {
                Some(j) if accepted => Some(j),
                _ => run.jacobian(&x, &f)?,
            };
            j = match fresh {
                Some(j) => j,
                None => return Ok(run.finish(x, f, Termination::Stalled, iteration)),
            };
            poor = 0;
        }
    }
    Ok(run.finish(x, f, Termination::IterationLimit, iteration))
}

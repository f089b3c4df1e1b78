//! Seed-000's Newton-type correctors: Broyden, Gauss–Newton with a line search,
//! Levenberg–Marquardt.

use super::{CorrectorResult, Eval, ResidualProblem, Run, SolveError, Termination};
use nalgebra::{DMatrix, DVector};

pub(super) fn newton_step(j: &DMatrix<f64>, f: &DVector<f64>) -> Option<DVector<f64>> {
    let svd = j.clone().svd(true, true);
    let p = svd.solve(&(-f), 1e-12 * svd.singular_values.max()).ok()?;
    p.iter().all(|v| v.is_finite()).then_some(p)
}

/// Broyden's "good" method on the inverse Jacobian, updated by Sherman–Morrison; the first
/// Jacobian by forward differences. Infeasible trial points halve the step (up to 5 times);
/// otherwise the full step is taken, as in seed-000. (A backtracking variant with Jacobian
/// refresh was tried and converged less often on the TLI problem: it cannot jump the ridge
/// next to the impact line.)
pub(super) fn broyden<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, '_, P>,
    mut x: DVector<f64>,
    mut f: DVector<f64>,
) -> Result<CorrectorResult, SolveError> {
    let Some(j) = run.jacobian(&x, &f)? else {
        return Ok(run.finish(x, f, Termination::Stalled, 0));
    };
    let Some(mut h) = j.try_inverse() else {
        return Ok(run.finish(x, f, Termination::Singular, 0));
    };
    for iteration in 1..=run.options.max_iterations {
        if let Some(t) = run.out_of_budget() {
            return Ok(run.finish(x, f, t, iteration - 1));
        }
        let mut s = -(&h * &f);
        let mut trial = None;
        for _ in 0..6 {
            match run.f(&(&x + &s))? {
                Eval::Value(fv) => {
                    trial = Some(fv);
                    break;
                }
                Eval::Infeasible(_) => s *= 0.5,
            }
        }
        let Some(f_new) = trial else {
            return Ok(run.finish(x, f, Termination::Stalled, iteration));
        };
        let y = &f_new - &f;
        let hy = &h * &y;
        let denom = s.dot(&hy);
        if denom.abs() < 1e-300 || !denom.is_finite() {
            return Ok(run.finish(x, f, Termination::Singular, iteration));
        }
        // H ← H + (s − H y) sᵀ H / (sᵀ H y)
        let st_h = s.transpose() * &h;
        h += (&s - hy) * st_h / denom;
        x += &s;
        f = f_new;
        run.tell(iteration, &f, s.norm());
        if run.converged(&f) {
            return Ok(run.finish(x, f, Termination::Converged, iteration));
        }
    }
    let it = run.options.max_iterations;
    Ok(run.finish(x, f, Termination::IterationLimit, it))
}

/// Gauss–Newton: a new Jacobian every iteration, the (least-squares) Newton step capped at
/// `max_step`, and a backtracking line search on ½‖F‖².
pub(super) fn gauss_newton<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, '_, P>,
    mut x: DVector<f64>,
    mut f: DVector<f64>,
) -> Result<CorrectorResult, SolveError> {
    for iteration in 1..=run.options.max_iterations {
        if let Some(t) = run.out_of_budget() {
            return Ok(run.finish(x, f, t, iteration - 1));
        }
        let Some(j) = run.jacobian(&x, &f)? else {
            return Ok(run.finish(x, f, Termination::Stalled, iteration));
        };
        let Some(mut p) = newton_step(&j, &f) else {
            return Ok(run.finish(x, f, Termination::Singular, iteration));
        };
        if p.norm() > run.options.max_step {
            p *= run.options.max_step / p.norm();
        }
        let phi0 = 0.5 * f.norm_squared();
        let slope = (j.transpose() * &f).dot(&p); // d/dα ½‖F(x+αp)‖² at 0
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..20 {
            if run.out_of_budget().is_some() {
                break;
            }
            if let Eval::Value(fv) = run.f(&(&x + &p * alpha))? {
                if 0.5 * fv.norm_squared() <= phi0 + 1e-4 * alpha * slope {
                    accepted = Some(fv);
                    break;
                }
            }
            alpha *= 0.5;
        }
        let Some(f_new) = accepted else {
            let t = run.out_of_budget().unwrap_or(Termination::Stalled);
            return Ok(run.finish(x, f, t, iteration));
        };
        x += &p * alpha;
        f = f_new;
        run.tell(iteration, &f, (p * alpha).norm());
        if run.converged(&f) {
            return Ok(run.finish(x, f, Termination::Converged, iteration));
        }
    }
    let it = run.options.max_iterations;
    Ok(run.finish(x, f, Termination::IterationLimit, it))
}

/// Levenberg–Marquardt with Marquardt's diagonal scaling: (JᵀJ + λ diag JᵀJ) p = −Jᵀf; λ falls
/// ×10 after a successful step and rises ×10 after a failed one (no new Jacobian then).
pub(super) fn levenberg_marquardt<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, '_, P>,
    mut x: DVector<f64>,
    mut f: DVector<f64>,
) -> Result<CorrectorResult, SolveError> {
    let mut lambda = 1e-2;
    let mut j = match run.jacobian(&x, &f)? {
        Some(j) => j,
        None => return Ok(run.finish(x, f, Termination::Stalled, 0)),
    };
    for iteration in 1..=run.options.max_iterations {
        let jt = j.transpose();
        let a = &jt * &j;
        let g = &jt * &f;
        let mut accepted = None;
        while accepted.is_none() {
            if let Some(t) = run.out_of_budget() {
                return Ok(run.finish(x, f, t, iteration - 1));
            }
            let mut m = a.clone();
            for i in 0..m.nrows() {
                m[(i, i)] += lambda * a[(i, i)].max(1e-12);
            }
            let Some(p) = m.lu().solve(&(-&g)) else {
                return Ok(run.finish(x, f, Termination::Singular, iteration));
            };
            match run.f(&(&x + &p))? {
                Eval::Value(fv) if fv.norm() < f.norm() => {
                    accepted = Some((p, fv));
                    lambda = (lambda / 10.0).max(1e-12);
                }
                _ => {
                    lambda *= 10.0;
                    if lambda > 1e12 {
                        return Ok(run.finish(x, f, Termination::Stalled, iteration));
                    }
                }
            }
        }
        let (p, f_new) = accepted.expect("loop exits with a step");
        x += &p;
        f = f_new;
        run.tell(iteration, &f, p.norm());
        if run.converged(&f) {
            return Ok(run.finish(x, f, Termination::Converged, iteration));
        }
        if let Some(t) = run.out_of_budget() {
            return Ok(run.finish(x, f, t, iteration));
        }
        j = match run.jacobian(&x, &f)? {
            Some(j) => j,
            None => return Ok(run.finish(x, f, Termination::Stalled, iteration)),
        };
    }
    let it = run.options.max_iterations;
    Ok(run.finish(x, f, Termination::IterationLimit, it))
}

//! How an LOI NLP is solved, for the CRTBP and the DE421 problems alike: the solver behind the
//! seam, the careful retry and the restart, and the least-change restoration of chosen rows.

use super::{LoiSolveOptions, LoiSolver};
use crate::mission::loi::LoiError;
use crate::mission::loi::optimize::problem::INEQUALITY_ROW;
use crate::solve::nlp::{NlpError, NlpProblem, NlpSolution, NlpSolver, SqpCraft};
use crate::solve::{
    CorrectorMethod, CorrectorOptions, EvaluationError, JacobianSource, ResidualProblem, SolveControl, solve,
};
use nalgebra::{DMatrix, DVector};

/// One solve, and when it fails (and `options` allow), a careful retry; when that stops within
/// 10⁻³ of feasible, one restart from where it stopped with a fresh Hessian. `once` returns,
/// with its error, the point it stopped near when there is one.
pub(in crate::mission::loi) fn with_retries<S, T>(
    start: S,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
    mut once: impl FnMut(S, &LoiSolveOptions, &mut SolveControl<'_>) -> Result<T, (LoiError, Option<S>)>,
) -> Result<T, LoiError>
where
    S: Clone,
{
    let first = once(start.clone(), options, control);
    let Err((first_error, _)) = first else { return first.map_err(|(e, _)| e) };
    if matches!(first_error, LoiError::NotOptimal(NlpError::Canceled))
        || !options.retry_carefully
        || control.is_canceled()
    {
        return Err(first_error);
    }
    let careful = options.careful();
    match once(start, &careful, control) {
        Ok(o) => Ok(o),
        // Stopped near feasibility: the quasi-Newton Hessian has gone bad, the point has not;
        // one restart from there with a fresh Hessian (no restoration: it is nearly feasible).
        Err((_, Some(near))) if !control.is_canceled() => {
            let restart = LoiSolveOptions { restore_continuity_first: false, ..careful };
            once(near, &restart, control).map_err(|(e, _)| e)
        }
        // The retry's reason is the one reported: it is the last word.
        Err((e, _)) => Err(e),
    }
}

/// The NLP solved from `x0` (continuity restored first when the options say so). A stop
/// within 10⁻³ of feasible (the solver's units) comes back with the point it stopped at.
pub(in crate::mission::loi) fn run_nlp<P: NlpProblem>(
    problem: &mut P,
    mut x0: Vec<f64>,
    bounds: &crate::solve::nlp::NlpBounds,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Result<NlpSolution, (LoiError, Option<Vec<f64>>)> {
    if options.restore_continuity_first {
        x0 = restore_continuity(problem, x0, control).map_err(|e| (e, None))?;
        // The corrector knows no box; what it moved outside goes back onto it (the SQP
        // restores the small defect that leaves).
        for (j, v) in x0.iter_mut().enumerate() {
            *v = v.clamp(bounds.variable_lower[j], bounds.variable_upper[j]);
        }
    }
    let solved = match options.solver {
        LoiSolver::SqpCraft => SqpCraft.minimise(problem, bounds, &x0, &options.nlp, control),
        #[cfg(feature = "ipopt")]
        LoiSolver::Ipopt => crate::solve::nlp_ipopt::Ipopt.minimise(problem, bounds, &x0, &options.nlp, control),
    };
    match solved {
        Ok(solution) => Ok(solution),
        Err(NlpError::Stopped { reason, last_point: Some(x), max_violation }) if max_violation <= 1e-3 => {
            let near = x.clone();
            Err((LoiError::NotOptimal(NlpError::Stopped { reason, last_point: Some(x), max_violation }), Some(near)))
        }
        Err(e) => Err((e.into(), None)),
    }
}

/// Some constraint rows held to targets (E₁–E₃ to zero, and whatever else the caller names) as
/// a residual problem for the correctors, with the STM Jacobian.
struct Restoration<'a, P: NlpProblem> {
    problem: &'a mut P,
    rows: &'a [(usize, f64)],
}

impl<P: NlpProblem> Restoration<'_, P> {
    fn pick(&self, c: &[f64]) -> DVector<f64> {
        DVector::from_iterator(self.rows.len(), self.rows.iter().map(|&(row, target)| c[row] - target))
    }
}

impl<P: NlpProblem> ResidualProblem for Restoration<'_, P> {
    fn n_variables(&self) -> usize {
        self.problem.n_variables()
    }
    fn n_residuals(&self) -> usize {
        self.rows.len()
    }
    fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, EvaluationError> {
        let mut c = vec![0.0; self.problem.n_constraints()];
        self.problem.evaluate(x.as_slice(), &mut c)?;
        Ok(self.pick(&c))
    }
    fn residuals_and_jacobian(
        &mut self,
        x: &DVector<f64>,
    ) -> Option<Result<(DVector<f64>, DMatrix<f64>), EvaluationError>> {
        let (n, m) = (self.problem.n_variables(), self.problem.n_constraints());
        let mut run = || -> Result<(DVector<f64>, DMatrix<f64>), EvaluationError> {
            let mut c = vec![0.0; m];
            self.problem.evaluate(x.as_slice(), &mut c)?;
            let (mut g, mut jac) = (vec![0.0; n], vec![0.0; m * n]);
            self.problem.derivatives(x.as_slice(), &mut g, &mut jac)?;
            let j = DMatrix::from_fn(self.rows.len(), n, |i, k| jac[self.rows[i].0 * n + k]);
            Ok((self.pick(&c), j))
        };
        Some(run())
    }
}

/// The least-change point near `x0` where E₁–E₃ (the 18 continuity rows, in 10³ km and
/// 0.1 km/s) hold to 10⁻⁴ km and 10⁻⁸ km/s.
pub(in crate::mission::loi) fn restore_continuity<P: NlpProblem>(
    problem: &mut P,
    x0: Vec<f64>,
    control: &mut SolveControl<'_>,
) -> Result<Vec<f64>, LoiError> {
    let rows: Vec<(usize, f64)> = (0..INEQUALITY_ROW).map(|i| (i, 0.0)).collect();
    restore_rows(problem, x0, &rows, control)
}

/// The least-change point near `x0` where each named row equals its target, to 10⁻⁷ in the
/// solver's units (the minimum-norm dogleg of [`crate::solve`] with the STM Jacobian).
pub(in crate::mission::loi) fn restore_rows<P: NlpProblem>(
    problem: &mut P,
    x0: Vec<f64>,
    rows: &[(usize, f64)],
    control: &mut SolveControl<'_>,
) -> Result<Vec<f64>, LoiError> {
    let tolerances = DVector::from_element(rows.len(), 1e-7);
    let options = CorrectorOptions {
        method: CorrectorMethod::Dogleg,
        jacobian: JacobianSource::Analytic,
        initial_trust_radius: 1.0,
        max_iterations: 50,
        max_evaluations: 500,
        ..CorrectorOptions::default()
    };
    let r = solve(&mut Restoration { problem, rows }, &DVector::from_vec(x0), &tolerances, &options, control)
        .map_err(|e| LoiError::Geometry(format!("continuity could not be restored: {e}")))?;
    if !r.converged() {
        return Err(LoiError::Geometry(format!(
            "continuity could not be restored: {:?} after {} iterations, defect {:.3e}",
            r.termination,
            r.iterations,
            r.residuals.amax()
        )));
    }
    Ok(r.x.as_slice().to_vec())
}

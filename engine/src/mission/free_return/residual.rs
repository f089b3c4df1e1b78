//! The residual problems of free-return targeting share one shape: every evaluation propagates
//! the flyby state with the tangent vectors riding along, so F, its Jacobian and the end states
//! come together. Keeping the last evaluation makes the Jacobian the corrector asks for at an
//! accepted point, and the end states of the converged point, free.

use crate::solve::{EvaluationError, ResidualProblem};
use nalgebra::{DMatrix, DVector};

/// One evaluation at x: the scaled residuals, their Jacobian, and what the problem keeps of the
/// propagation (`E`: the end states).
#[derive(Clone, Debug)]
pub struct Evaluated<E> {
    pub x: DVector<f64>,
    pub f: DVector<f64>,
    pub j: DMatrix<f64>,
    pub ends: E,
}

/// A free-return residual evaluated with its Jacobian. Implementors are residual problems.
pub trait TangentProblem {
    type Ends: Clone;
    /// Number of unknowns, equal to the number of residuals.
    fn size(&self) -> usize;
    fn evaluate(&self, x: &DVector<f64>) -> Result<Evaluated<Self::Ends>, EvaluationError>;
    /// Where the last evaluation is kept.
    fn last(&mut self) -> &mut Option<Evaluated<Self::Ends>>;

    /// The evaluation at x: the kept one if it is at x, else a new one (then kept).
    fn at(&mut self, x: &DVector<f64>) -> Result<&Evaluated<Self::Ends>, EvaluationError> {
        if self.last().as_ref().is_none_or(|e| &e.x != x) {
            let e = self.evaluate(x)?;
            *self.last() = Some(e);
        }
        Ok(self.last().as_ref().expect("just stored"))
    }
}

impl<P: TangentProblem> ResidualProblem for P {
    fn n_variables(&self) -> usize {
        self.size()
    }
    fn n_residuals(&self) -> usize {
        self.size()
    }
    fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, EvaluationError> {
        Ok(self.at(x)?.f.clone())
    }
    fn residuals_and_jacobian(
        &mut self,
        x: &DVector<f64>,
    ) -> Option<Result<(DVector<f64>, DMatrix<f64>), EvaluationError>> {
        Some(self.at(x).map(|e| (e.f.clone(), e.j.clone())))
    }
}

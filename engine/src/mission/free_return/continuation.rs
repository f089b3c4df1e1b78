//! Natural-parameter continuation with a secant predictor and step halving (seed-001 §3.5.1;
//! the branch-jump guard of docs/seed-notes.md).
//!
//! A family is followed in a scalar λ from `from` to `to`. Each node is solved from the
//! secant extrapolation of the previous two; a node is accepted only if the corrector converged
//! and every unknown stayed within `max_jump` of the prediction (a jump means another branch).
//! Otherwise the step is halved, down to `min_step`: then the family has ended (a fold) or the
//! branch cannot be held, and the last accepted node is reported.

use super::FreeReturnError;
use super::flyby::{FlybyGeometry, FreeReturn, SolveTotals};
use nalgebra::DVector;

#[derive(Clone, Debug, PartialEq)]
pub struct ContinuationOptions {
    pub step: f64,
    pub min_step: f64,
    /// Largest accepted |x − x_predicted| per unknown.
    pub max_jump: DVector<f64>,
}

/// Why a continuation stopped short.
#[derive(Debug)]
pub struct Stopped<S, E> {
    /// Last λ solved.
    pub reached: f64,
    pub last: S,
    /// What went wrong at the smallest step.
    pub error: E,
}

/// Follows the family; `solve(λ, guess)` returns the unknowns and the solution, `node` sees every
/// accepted node (λ, solution) after the start.
pub fn follow<S: Clone, E>(
    from: f64,
    to: f64,
    start: (DVector<f64>, S),
    options: &ContinuationOptions,
    mut solve: impl FnMut(f64, &DVector<f64>) -> Result<(DVector<f64>, S), E>,
    mut node: impl FnMut(f64, &S),
    mut jumped: impl FnMut(f64, &DVector<f64>, &DVector<f64>) -> E,
) -> Result<(DVector<f64>, S), Stopped<S, E>> {
    let dir = if to >= from { 1.0 } else { -1.0 };
    let (mut lam, (mut x, mut sol)) = (from, start);
    let mut prev: Option<(f64, DVector<f64>)> = None;
    let mut step = options.step.abs();
    while (to - lam) * dir > 1e-12 * (1.0 + to.abs()) {
        let next = if (to - lam).abs() <= step * (1.0 + 1e-9) { to } else { lam + dir * step };
        let guess = match &prev {
            Some((l0, x0)) if (lam - l0).abs() > 0.0 => &x + (&x - x0) * ((next - lam) / (lam - l0)),
            _ => x.clone(),
        };
        let outcome = match solve(next, &guess) {
            Ok((xn, sn)) => {
                let jump = (&xn - &guess).abs();
                if jump.iter().zip(options.max_jump.iter()).all(|(j, m)| j <= m) {
                    Ok((xn, sn))
                } else {
                    Err(jumped(next, &guess, &xn))
                }
            }
            Err(e) => Err(e),
        };
        match outcome {
            Ok((xn, sn)) => {
                prev = Some((lam, x));
                lam = next;
                x = xn;
                sol = sn;
                node(lam, &sol);
                step = (step * 2.0).min(options.step.abs());
            }
            Err(e) => {
                if step / 2.0 < options.min_step.abs() {
                    return Err(Stopped { reached: lam, last: sol, error: e });
                }
                step /= 2.0;
            }
        }
    }
    Ok((x, sol))
}

/// A free-return family from `start` (λ = 0) to λ = 1 in `steps` equal steps, halved down to
/// 1/64 of a step; each member is solved by `solve(λ, guess)` from the secant prediction of its
/// `unknowns`. A family that cannot reach λ = 1 is [`FreeReturnError::Infeasible`] at
/// `destination`, naming the last member solved; invalid input stays an input error.
pub(crate) fn follow_free_return(
    start: &FreeReturn,
    destination: &FlybyGeometry,
    steps: usize,
    unknowns: fn(&FreeReturn) -> DVector<f64>,
    max_jump: DVector<f64>,
    mut solve: impl FnMut(f64, &DVector<f64>) -> Result<FreeReturn, FreeReturnError>,
    mut node: impl FnMut(&FreeReturn),
) -> Result<FreeReturn, FreeReturnError> {
    let steps = steps.max(1) as f64;
    let options = ContinuationOptions { step: 1.0 / steps, min_step: 1.0 / (steps * 64.0), max_jump };
    let mut totals = start.totals;
    let result = follow(
        0.0,
        1.0,
        (unknowns(start), start.clone()),
        &options,
        |lam, guess| {
            let fr = solve(lam, guess)?;
            Ok((unknowns(&fr), fr))
        },
        |_, fr: &FreeReturn| {
            totals = totals + SolveTotals::one(fr.iterations, fr.propagations);
            node(fr)
        },
        |lam, guess, x| {
            FreeReturnError::NotConverged(format!(
                "λ = {lam:.4}: the unknowns jumped from the predicted {:?} to {:?} (another branch)",
                guess.as_slice(),
                x.as_slice()
            ))
        },
    );
    match result {
        Ok((_, fr)) => Ok(FreeReturn { totals, ..fr }),
        Err(Stopped { error: error @ FreeReturnError::InvalidInput { .. }, .. }) => Err(error),
        Err(Stopped { last, error, .. }) => Err(FreeReturnError::infeasible(destination, &last, error.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x² = 1 − λ: the branch x = √(1−λ) folds at λ = 1. Continuation follows it to the fold and
    /// stops there; a target beyond the fold is reported with how far it got.
    #[test]
    fn follows_a_branch_to_its_fold() {
        let solve = |lam: f64, g: &DVector<f64>| -> Result<(DVector<f64>, f64), String> {
            if lam > 1.0 {
                return Err("no root".into());
            }
            let mut x = g[0].max(1e-3);
            for _ in 0..60 {
                x -= (x * x - (1.0 - lam)) / (2.0 * x);
            }
            if (x * x - (1.0 - lam)).abs() < 1e-12 {
                Ok((DVector::from_element(1, x), x))
            } else {
                Err("stalled".into())
            }
        };
        let opts = ContinuationOptions { step: 0.1, min_step: 1e-4, max_jump: DVector::from_element(1, 0.5) };
        let mut nodes = 0;
        let ok = follow(
            0.0,
            0.9,
            (DVector::from_element(1, 1.0), 1.0),
            &opts,
            solve,
            |_, _| nodes += 1,
            |_, _, _| "jump".to_string(),
        )
        .unwrap();
        assert!((ok.1 - 0.1f64.sqrt()).abs() < 1e-12);
        assert_eq!(nodes, 9);
        let stopped =
            follow(0.0, 1.5, (DVector::from_element(1, 1.0), 1.0), &opts, solve, |_, _| {}, |_, _, _| "jump".into())
                .unwrap_err();
        assert!(stopped.reached <= 1.0 && stopped.reached > 0.99, "{}", stopped.reached);
    }
}

//! Correctors for square and least-squares residual problems F(x) = 0: Broyden (Sherman–Morrison
//! inverse update), Gauss–Newton with a backtracking line search, Levenberg–Marquardt, and
//! Powell's trust-region dogleg — seed-000's four, behind one problem interface.
//!
//! Variables and residuals are expected to be scaled to order one by the problem (seed-000:
//! r_p / R_M, latitude in degrees, ΔV in km/s, γ in radians). Convergence is per component:
//! |F_i(x)| ≤ tol_i. Every iteration is reported to a callback, which may cancel; budgets on
//! iterations and evaluations are honoured.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};

mod newton;
pub mod nlp;
#[cfg(feature = "ipopt")]
pub mod nlp_ipopt;
mod trust_region;

/// Why a residual evaluation has no value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EvaluationError {
    /// This x has no answer (e.g. the trajectory never reaches a perilune): a corrector may
    /// step back and try a shorter step.
    #[error("{0}")]
    Infeasible(String),
    /// Nothing more can be done (e.g. the epoch left the ephemeris).
    #[error("{0}")]
    Fatal(String),
}

/// F: ℝⁿ → ℝᵐ, scaled.
pub trait ResidualProblem {
    fn n_variables(&self) -> usize;
    fn n_residuals(&self) -> usize;
    fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, EvaluationError>;
    /// F and its Jacobian from a variational method, when the problem has one.
    fn residuals_and_jacobian(
        &mut self,
        _x: &DVector<f64>,
    ) -> Option<Result<(DVector<f64>, DMatrix<f64>), EvaluationError>> {
        None
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "snake_case")]
pub enum CorrectorMethod {
    Broyden,
    GaussNewton,
    LevenbergMarquardt,
    Dogleg,
    /// Powell's hybrid method (MINPACK hybrj, the family of HSL's NS11 that seed-001 used):
    /// dogleg steps on a Jacobian kept current by Broyden rank-1 updates, recomputed only after
    /// two poor steps in a row.
    Hybrid,
}

impl CorrectorMethod {
    pub const ALL: [CorrectorMethod; 4] = [
        CorrectorMethod::Broyden,
        CorrectorMethod::GaussNewton,
        CorrectorMethod::LevenbergMarquardt,
        CorrectorMethod::Dogleg,
    ];
    pub fn name(self) -> &'static str {
        match self {
            CorrectorMethod::Broyden => "broyden",
            CorrectorMethod::GaussNewton => "gauss-newton",
            CorrectorMethod::LevenbergMarquardt => "levenberg-marquardt",
            CorrectorMethod::Dogleg => "dogleg",
            CorrectorMethod::Hybrid => "hybrid",
        }
    }
}

impl std::str::FromStr for CorrectorMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s.to_ascii_lowercase().replace('_', "-").as_str() {
            "broyden" => CorrectorMethod::Broyden,
            "gauss-newton" | "gn" => CorrectorMethod::GaussNewton,
            "levenberg-marquardt" | "lm" => CorrectorMethod::LevenbergMarquardt,
            "dogleg" | "trust-region" | "trust-region-dogleg" => CorrectorMethod::Dogleg,
            "hybrid" | "powell-hybrid" | "hybrj" => CorrectorMethod::Hybrid,
            other => {
                return Err(format!(
                    "unknown corrector {other:?} (broyden, gauss-newton, levenberg-marquardt, dogleg, hybrid)"
                ));
            }
        })
    }
}

/// Where Jacobians come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JacobianSource {
    /// Forward differences with `CorrectorOptions::fd_step` in scaled variables.
    FiniteDifference,
    /// The problem's variational (STM) Jacobian.
    Analytic,
    /// The variational Jacobian where the problem has one, forward differences where it has
    /// not (a TLI from a live nav state, whose departure needs a propagation).
    Auto,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CorrectorOptions {
    pub method: CorrectorMethod,
    pub jacobian: JacobianSource,
    /// Forward-difference step in scaled variables (seed-000 Table 1: 0.01, 0.001, 0.0001).
    pub fd_step: f64,
    pub max_iterations: usize,
    pub max_evaluations: usize,
    /// Initial trust radius (dogleg), scaled units.
    pub initial_trust_radius: f64,
    /// Longest step Gauss–Newton takes, scaled units (the line search starts there).
    pub max_step: f64,
}

impl Default for CorrectorOptions {
    fn default() -> Self {
        Self {
            method: CorrectorMethod::Dogleg,
            jacobian: JacobianSource::Auto,
            fd_step: 1e-6,
            max_iterations: 50,
            max_evaluations: 500,
            initial_trust_radius: 0.01,
            max_step: f64::INFINITY,
        }
    }
}

/// One line of convergence telemetry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationReport {
    pub iteration: usize,
    /// ‖F‖₂ after the iteration, scaled.
    pub residual_norm: f64,
    /// max_i |F_i| / tol_i: below 1 means converged.
    pub tolerance_ratio: f64,
    pub step_norm: f64,
    pub function_evaluations: usize,
    pub jacobian_evaluations: usize,
    /// The cost of an optimisation ([`nlp`]); `None` for a corrector, which has none. With an
    /// objective, `residual_norm` is the largest constraint violation.
    #[serde(default)]
    pub objective: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    Converged,
    IterationLimit,
    EvaluationLimit,
    /// No step reduces the residual (a local minimum of ‖F‖ that is not a root).
    Stalled,
    Canceled,
    Singular,
}

#[derive(Clone, Debug, PartialEq)]
pub struct CorrectorResult {
    pub x: DVector<f64>,
    pub residuals: DVector<f64>,
    pub termination: Termination,
    pub iterations: usize,
    pub function_evaluations: usize,
    pub jacobian_evaluations: usize,
}

impl CorrectorResult {
    pub fn converged(&self) -> bool {
        self.termination == Termination::Converged
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    #[error("the initial guess cannot be evaluated: {0}")]
    InitialGuess(EvaluationError),
    #[error("{0}")]
    Evaluation(EvaluationError),
    #[error("Broyden's method needs a square system (got {n} variables, {m} residuals)")]
    NotSquare { n: usize, m: usize },
    #[error("problem has no analytic Jacobian")]
    NoAnalyticJacobian,
    #[error("invalid corrector input: {0}")]
    Invalid(String),
}

/// What a caller gives a solve besides the problem: a flag that stops it between iterations,
/// and a callback that sees every iteration. `SolveControl::default()` is neither.
#[derive(Default)]
pub struct SolveControl<'a> {
    pub cancel: Option<&'a AtomicBool>,
    pub report: Option<&'a mut dyn FnMut(&IterationReport)>,
}

impl<'a> SolveControl<'a> {
    pub fn new(cancel: Option<&'a AtomicBool>, report: &'a mut dyn FnMut(&IterationReport)) -> Self {
        Self { cancel, report: Some(report) }
    }

    /// Reports only.
    pub fn reporting(report: &'a mut dyn FnMut(&IterationReport)) -> Self {
        Self { cancel: None, report: Some(report) }
    }

    pub fn is_canceled(&self) -> bool {
        self.cancel.is_some_and(|c| c.load(Ordering::Relaxed))
    }

    pub fn report(&mut self, iteration: &IterationReport) {
        if let Some(report) = self.report.as_mut() {
            report(iteration);
        }
    }
}

/// Shared bookkeeping: counts, budgets, cancel, telemetry.
struct Run<'a, 'c, P: ResidualProblem + ?Sized> {
    problem: &'a mut P,
    options: &'a CorrectorOptions,
    tolerances: &'a DVector<f64>,
    evaluations: usize,
    jacobians: usize,
    control: &'a mut SolveControl<'c>,
}

enum Eval {
    Value(DVector<f64>),
    /// No value at this x; the reason, for an initial guess that has none.
    Infeasible(String),
}

impl<P: ResidualProblem + ?Sized> Run<'_, '_, P> {
    fn f(&mut self, x: &DVector<f64>) -> Result<Eval, SolveError> {
        self.evaluations += 1;
        match self.problem.residuals(x) {
            Ok(f) if f.iter().all(|v| v.is_finite()) => Ok(Eval::Value(f)),
            Ok(_) => Ok(Eval::Infeasible("a residual is not finite".into())),
            Err(EvaluationError::Infeasible(reason)) => Ok(Eval::Infeasible(reason)),
            Err(e) => Err(SolveError::Evaluation(e)),
        }
    }

    /// F at a trial point together with its variational Jacobian, from one propagation: a
    /// corrector that recomputes J after every accepted step then needs no second propagation
    /// there. The Jacobian is `None` when the trial has no value.
    fn f_and_jacobian(&mut self, x: &DVector<f64>) -> Result<(Eval, Option<DMatrix<f64>>), SolveError> {
        let Some(both) = self.problem.residuals_and_jacobian(x) else {
            return match self.options.jacobian {
                JacobianSource::Analytic => Err(SolveError::NoAnalyticJacobian),
                _ => Ok((self.f(x)?, None)),
            };
        };
        self.evaluations += 1;
        self.jacobians += 1;
        match both {
            Ok((f, j)) if f.iter().chain(j.iter()).all(|v| v.is_finite()) => Ok((Eval::Value(f), Some(j))),
            Ok(_) => Ok((Eval::Infeasible("a residual or its derivative is not finite".into()), None)),
            Err(EvaluationError::Infeasible(reason)) => Ok((Eval::Infeasible(reason), None)),
            Err(e) => Err(SolveError::Evaluation(e)),
        }
    }

    fn jacobian(&mut self, x: &DVector<f64>, f: &DVector<f64>) -> Result<Option<DMatrix<f64>>, SolveError> {
        self.jacobians += 1;
        let variational = match self.options.jacobian {
            JacobianSource::FiniteDifference => None,
            JacobianSource::Analytic => {
                Some(self.problem.residuals_and_jacobian(x).ok_or(SolveError::NoAnalyticJacobian)?)
            }
            JacobianSource::Auto => self.problem.residuals_and_jacobian(x),
        };
        match variational {
            Some(result) => {
                self.evaluations += 1;
                match result {
                    Ok((_, j)) => Ok(Some(j)),
                    Err(EvaluationError::Infeasible(_)) => Ok(None),
                    Err(e) => Err(SolveError::Evaluation(e)),
                }
            }
            None => {
                let n = x.len();
                let mut j = DMatrix::zeros(f.len(), n);
                for k in 0..n {
                    let mut xp = x.clone();
                    xp[k] += self.options.fd_step;
                    match self.f(&xp)? {
                        Eval::Value(fp) => j.set_column(k, &((fp - f) / self.options.fd_step)),
                        Eval::Infeasible(_) => return Ok(None),
                    }
                }
                Ok(Some(j))
            }
        }
    }

    fn ratio(&self, f: &DVector<f64>) -> f64 {
        f.iter().zip(self.tolerances.iter()).map(|(fi, ti)| fi.abs() / ti).fold(0.0, f64::max)
    }

    fn converged(&self, f: &DVector<f64>) -> bool {
        self.ratio(f) <= 1.0
    }

    fn out_of_budget(&self) -> Option<Termination> {
        if self.control.is_canceled() {
            return Some(Termination::Canceled);
        }
        if self.evaluations >= self.options.max_evaluations {
            return Some(Termination::EvaluationLimit);
        }
        None
    }

    fn tell(&mut self, iteration: usize, f: &DVector<f64>, step: f64) {
        let r = IterationReport {
            iteration,
            residual_norm: f.norm(),
            tolerance_ratio: self.ratio(f),
            step_norm: step,
            function_evaluations: self.evaluations,
            jacobian_evaluations: self.jacobians,
            objective: None,
        };
        self.control.report(&r);
    }

    fn finish(&self, x: DVector<f64>, f: DVector<f64>, termination: Termination, iterations: usize) -> CorrectorResult {
        CorrectorResult {
            x,
            residuals: f,
            termination,
            iterations,
            function_evaluations: self.evaluations,
            jacobian_evaluations: self.jacobians,
        }
    }
}

/// Solves F(x) = 0 (or min ‖F‖ when m > n) from `x0`.
pub fn solve<P: ResidualProblem + ?Sized>(
    problem: &mut P,
    x0: &DVector<f64>,
    tolerances: &DVector<f64>,
    options: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<CorrectorResult, SolveError> {
    let (n, m) = (problem.n_variables(), problem.n_residuals());
    if x0.len() != n || tolerances.len() != m {
        return Err(SolveError::Invalid(format!(
            "x0 has {} entries and tolerances {}, expected {n} and {m}",
            x0.len(),
            tolerances.len()
        )));
    }
    if x0.iter().any(|v| !v.is_finite()) || tolerances.iter().any(|t| !(*t > 0.0)) {
        return Err(SolveError::Invalid("x0 must be finite and tolerances positive".into()));
    }
    if !(options.fd_step > 0.0) || options.max_iterations == 0 {
        return Err(SolveError::Invalid("fd_step must be positive and max_iterations at least 1".into()));
    }
    if options.method == CorrectorMethod::Broyden && n != m {
        return Err(SolveError::NotSquare { n, m });
    }
    let mut run = Run { problem, options, tolerances, evaluations: 0, jacobians: 0, control };
    let f0 = match run.f(x0)? {
        Eval::Value(f) => f,
        Eval::Infeasible(reason) => return Err(SolveError::InitialGuess(EvaluationError::Infeasible(reason))),
    };
    if run.converged(&f0) {
        return Ok(run.finish(x0.clone(), f0, Termination::Converged, 0));
    }
    match options.method {
        CorrectorMethod::Broyden => newton::broyden(&mut run, x0.clone(), f0),
        CorrectorMethod::GaussNewton => newton::gauss_newton(&mut run, x0.clone(), f0),
        CorrectorMethod::LevenbergMarquardt => newton::levenberg_marquardt(&mut run, x0.clone(), f0),
        CorrectorMethod::Dogleg => trust_region::dogleg(&mut run, x0.clone(), f0),
        CorrectorMethod::Hybrid => trust_region::hybrid(&mut run, x0.clone(), f0),
    }
}

/// Least-squares (or exact, when square and regular) solution of J p = −f.

#[cfg(test)]
mod tests;

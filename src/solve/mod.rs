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

/// Why a residual evaluation has no value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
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
            jacobian: JacobianSource::FiniteDifference,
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

/// Shared bookkeeping: counts, budgets, cancel, telemetry.
struct Run<'a, P: ResidualProblem + ?Sized> {
    problem: &'a mut P,
    options: &'a CorrectorOptions,
    tolerances: &'a DVector<f64>,
    evaluations: usize,
    jacobians: usize,
    cancel: Option<&'a AtomicBool>,
    report: &'a mut dyn FnMut(&IterationReport),
}

enum Eval {
    Value(DVector<f64>),
    Infeasible,
}

impl<P: ResidualProblem + ?Sized> Run<'_, P> {
    fn f(&mut self, x: &DVector<f64>) -> Result<Eval, SolveError> {
        self.evaluations += 1;
        match self.problem.residuals(x) {
            Ok(f) if f.iter().all(|v| v.is_finite()) => Ok(Eval::Value(f)),
            Ok(_) => Ok(Eval::Infeasible),
            Err(EvaluationError::Infeasible(_)) => Ok(Eval::Infeasible),
            Err(e) => Err(SolveError::Evaluation(e)),
        }
    }

    fn jacobian(&mut self, x: &DVector<f64>, f: &DVector<f64>) -> Result<Option<DMatrix<f64>>, SolveError> {
        self.jacobians += 1;
        match self.options.jacobian {
            JacobianSource::Analytic => {
                self.evaluations += 1;
                match self.problem.residuals_and_jacobian(x) {
                    None => Err(SolveError::NoAnalyticJacobian),
                    Some(Ok((_, j))) => Ok(Some(j)),
                    Some(Err(EvaluationError::Infeasible(_))) => Ok(None),
                    Some(Err(e)) => Err(SolveError::Evaluation(e)),
                }
            }
            JacobianSource::FiniteDifference => {
                let n = x.len();
                let mut j = DMatrix::zeros(f.len(), n);
                for k in 0..n {
                    let mut xp = x.clone();
                    xp[k] += self.options.fd_step;
                    match self.f(&xp)? {
                        Eval::Value(fp) => j.set_column(k, &((fp - f) / self.options.fd_step)),
                        Eval::Infeasible => return Ok(None),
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
        if self.cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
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
        };
        (self.report)(&r);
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
    cancel: Option<&AtomicBool>,
    report: &mut dyn FnMut(&IterationReport),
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
    let mut run = Run { problem, options, tolerances, evaluations: 0, jacobians: 0, cancel, report };
    let f0 = match run.f(x0)? {
        Eval::Value(f) => f,
        Eval::Infeasible => {
            return Err(SolveError::InitialGuess(EvaluationError::Infeasible("no value at the initial guess".into())));
        }
    };
    if run.converged(&f0) {
        return Ok(run.finish(x0.clone(), f0, Termination::Converged, 0));
    }
    match options.method {
        CorrectorMethod::Broyden => broyden(&mut run, x0.clone(), f0),
        CorrectorMethod::GaussNewton => gauss_newton(&mut run, x0.clone(), f0),
        CorrectorMethod::LevenbergMarquardt => levenberg_marquardt(&mut run, x0.clone(), f0),
        CorrectorMethod::Dogleg => dogleg(&mut run, x0.clone(), f0),
        CorrectorMethod::Hybrid => hybrid(&mut run, x0.clone(), f0),
    }
}

/// Least-squares (or exact, when square and regular) solution of J p = −f.
fn newton_step(j: &DMatrix<f64>, f: &DVector<f64>) -> Option<DVector<f64>> {
    let svd = j.clone().svd(true, true);
    let p = svd.solve(&(-f), 1e-12 * svd.singular_values.max()).ok()?;
    p.iter().all(|v| v.is_finite()).then_some(p)
}

/// Broyden's "good" method on the inverse Jacobian, updated by Sherman–Morrison; the first
/// Jacobian by forward differences. Infeasible trial points halve the step (up to 5 times);
/// otherwise the full step is taken, as in seed-000. (A backtracking variant with Jacobian
/// refresh was tried and converged less often on the TLI problem: it cannot jump the ridge
/// next to the impact line.)
fn broyden<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, P>,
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
                Eval::Infeasible => s *= 0.5,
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
fn gauss_newton<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, P>,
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
fn levenberg_marquardt<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, P>,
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

fn hybrid<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, P>,
    x: DVector<f64>,
    f: DVector<f64>,
) -> Result<CorrectorResult, SolveError> {
    trust_region(run, x, f, JacobianPolicy::Broyden)
}

/// Powell's dogleg in a trust region (as MATLAB's fsolve 'trust-region-dogleg'): the
/// Gauss–Newton step if it fits, else the Cauchy point, else the dogleg path to the boundary;
/// the radius follows the ratio of actual to predicted reduction.
fn dogleg<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, P>,
    x: DVector<f64>,
    f: DVector<f64>,
) -> Result<CorrectorResult, SolveError> {
    trust_region(run, x, f, JacobianPolicy::Fresh)
}

/// The trust-region loop of [`dogleg`] and [`hybrid`]; they differ only in `policy`.
fn trust_region<P: ResidualProblem + ?Sized>(
    run: &mut Run<'_, P>,
    mut x: DVector<f64>,
    mut f: DVector<f64>,
    policy: JacobianPolicy,
) -> Result<CorrectorResult, SolveError> {
    let mut delta = run.options.initial_trust_radius;
    let mut j = match run.jacobian(&x, &f)? {
        Some(j) => j,
        None => return Ok(run.finish(x, f, Termination::Stalled, 0)),
    };
    let mut poor = 0;
    let mut iteration = 0;
    while iteration < run.options.max_iterations {
        iteration += 1;
        if let Some(t) = run.out_of_budget() {
            return Ok(run.finish(x, f, t, iteration - 1));
        }
        let p = dogleg_step(&j, &f, delta);
        let predicted = f.norm_squared() - (&f + &j * &p).norm_squared();
        let trial = run.f(&(&x + &p))?;
        let (rho, f_new) = match trial {
            Eval::Value(fv) => ((f.norm_squared() - fv.norm_squared()) / predicted.max(1e-300), Some(fv)),
            Eval::Infeasible => (-1.0, None),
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
            x += &p;
            f = fv;
            run.tell(iteration, &f, p.norm());
            if run.converged(&f) {
                return Ok(run.finish(x, f, Termination::Converged, iteration));
            }
        } else {
            run.tell(iteration, &f, 0.0);
            if delta < 1e-14 {
                return Ok(run.finish(x, f, Termination::Stalled, iteration));
            }
        }
        let refresh = match policy {
            JacobianPolicy::Fresh => accepted,
            JacobianPolicy::Broyden => poor >= 2,
        };
        if refresh {
            if let Some(t) = run.out_of_budget() {
                return Ok(run.finish(x, f, t, iteration));
            }
            j = match run.jacobian(&x, &f)? {
                Some(j) => j,
                None => return Ok(run.finish(x, f, Termination::Stalled, iteration)),
            };
            poor = 0;
        }
    }
    Ok(run.finish(x, f, Termination::IterationLimit, iteration))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock-like square system with a root at (1, 1), and a 3×2 consistent least-squares one.
    struct Square;
    impl ResidualProblem for Square {
        fn n_variables(&self) -> usize {
            2
        }
        fn n_residuals(&self) -> usize {
            2
        }
        fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, EvaluationError> {
            Ok(DVector::from_vec(vec![10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]]))
        }
    }

    struct Overdetermined;
    impl ResidualProblem for Overdetermined {
        fn n_variables(&self) -> usize {
            2
        }
        fn n_residuals(&self) -> usize {
            3
        }
        fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, EvaluationError> {
            Ok(DVector::from_vec(vec![x[0] - 2.0, x[1] + 1.0, (x[0] - 2.0) * (x[1] + 1.0) + x[0] * x[0] - 4.0]))
        }
    }

    #[test]
    fn every_corrector_solves_a_square_system() {
        for method in CorrectorMethod::ALL {
            let opts = CorrectorOptions { method, fd_step: 1e-7, ..Default::default() };
            let tol = DVector::from_element(2, 1e-10);
            let x0 = DVector::from_vec(vec![0.8, 0.7]);
            let r = solve(&mut Square, &x0, &tol, &opts, None, &mut |_| {}).unwrap();
            assert!(r.converged(), "{}: {:?}", method.name(), r.termination);
            assert!((r.x[0] - 1.0).abs() < 1e-8 && (r.x[1] - 1.0).abs() < 1e-8, "{}: {:?}", method.name(), r.x);
        }
    }

    /// Powell's hybrid converges on the square system with fewer Jacobians than the dogleg (the
    /// point of the Broyden updates), and solves it from far (Rosenbrock's valley).
    #[test]
    fn hybrid_solves_with_fewer_jacobians_than_the_dogleg() {
        let tol = DVector::from_element(2, 1e-10);
        let run = |method, x0: [f64; 2]| {
            let opts = CorrectorOptions { method, fd_step: 1e-7, initial_trust_radius: 0.5, ..Default::default() };
            solve(&mut Square, &DVector::from_vec(x0.to_vec()), &tol, &opts, None, &mut |_| {}).unwrap()
        };
        let (h, d) = (run(CorrectorMethod::Hybrid, [0.8, 0.7]), run(CorrectorMethod::Dogleg, [0.8, 0.7]));
        assert!(h.converged() && d.converged());
        assert!((h.x[0] - 1.0).abs() < 1e-8 && (h.x[1] - 1.0).abs() < 1e-8, "{:?}", h.x);
        assert!(
            h.jacobian_evaluations < d.jacobian_evaluations,
            "{} vs {}",
            h.jacobian_evaluations,
            d.jacobian_evaluations
        );
        let far = run(CorrectorMethod::Hybrid, [-1.2, 1.0]);
        assert!(far.converged(), "{:?}", far.termination);
        assert_eq!("hybrid".parse::<CorrectorMethod>().unwrap(), CorrectorMethod::Hybrid);
    }

    #[test]
    fn least_squares_correctors_solve_an_overdetermined_system_and_broyden_refuses_it() {
        for method in [CorrectorMethod::GaussNewton, CorrectorMethod::LevenbergMarquardt, CorrectorMethod::Dogleg] {
            let opts = CorrectorOptions { method, fd_step: 1e-7, ..Default::default() };
            let r = solve(
                &mut Overdetermined,
                &DVector::from_vec(vec![1.5, 0.0]),
                &DVector::from_element(3, 1e-9),
                &opts,
                None,
                &mut |_| {},
            )
            .unwrap();
            assert!(r.converged(), "{}: {:?}", method.name(), r.termination);
        }
        let opts = CorrectorOptions { method: CorrectorMethod::Broyden, ..Default::default() };
        assert!(matches!(
            solve(
                &mut Overdetermined,
                &DVector::from_vec(vec![1.5, 0.0]),
                &DVector::from_element(3, 1e-9),
                &opts,
                None,
                &mut |_| {}
            ),
            Err(SolveError::NotSquare { .. })
        ));
    }

    #[test]
    fn cancel_and_budgets_are_honoured_and_reported() {
        let cancel = AtomicBool::new(true);
        let opts = CorrectorOptions::default();
        let tol = DVector::from_element(2, 1e-12);
        let x0 = DVector::from_vec(vec![-1.2, 1.0]);
        let r = solve(&mut Square, &x0, &tol, &opts, Some(&cancel), &mut |_| {}).unwrap();
        assert_eq!(r.termination, Termination::Canceled);
        let opts = CorrectorOptions { max_evaluations: 4, ..Default::default() };
        let r = solve(&mut Square, &x0, &tol, &opts, None, &mut |_| {}).unwrap();
        assert_eq!(r.termination, Termination::EvaluationLimit);
        let mut seen = Vec::new();
        let r =
            solve(&mut Square, &x0, &tol, &CorrectorOptions::default(), None, &mut |it| seen.push(it.clone())).unwrap();
        assert!(r.converged());
        assert_eq!(seen.last().unwrap().iteration, r.iterations);
        assert!(seen.last().unwrap().tolerance_ratio <= 1.0);
    }
}

//! Constrained minimisation, seed-001 §4.2 (Eqs. 4.1–4.15): min f(x) subject to
//! c_lower ≤ c(x) ≤ c_upper and x_lower ≤ x ≤ x_upper (an equality has c_lower = c_upper).
//!
//! This is our seam: problems implement [`NlpProblem`]; a solver implements [`NlpSolver`].
//! Today's solver is [`SqpCraft`], the dense SQP of the `sqp-craft` crates (damped BFGS, ℓ1
//! merit line search, feasibility restoration) with its dual active-set QP; ARCHITECTURE.md
//! records why it was chosen and what it was measured against. Nothing outside this file knows
//! `sqp-craft`.
//!
//! Scaling is the problem's job (seed-001 §4.2.3): the solver sees the variables, objective
//! and constraints the problem gives it, and its tolerances are absolute in those units.

use super::{EvaluationError, IterationReport, SolveControl};
use serde::Serialize;
use sqp_craft::{
    Bounds, CancellationToken, Control, CsrPattern, Error as CraftError, Observer, Options, ProblemSpec, Progress,
    SqpSolver, Status,
};
use sqp_craft_activeset::ActiveSetQp;
use sqp_craft_solver::{HessianUpdate, Merit, NativeSqp, SqpOptions};

/// f: ℝⁿ → ℝ and c: ℝⁿ → ℝᵐ with first derivatives.
pub trait NlpProblem {
    fn n_variables(&self) -> usize;
    fn n_constraints(&self) -> usize;
    /// f(x), and c(x) written into `constraints`. A point where the model has no value (a
    /// propagation failed) is [`EvaluationError::Infeasible`]: the solver treats it as
    /// undefined and shortens its step. It is never reported as NaN.
    fn evaluate(&mut self, x: &[f64], constraints: &mut [f64]) -> Result<f64, EvaluationError>;
    /// ∇f and the dense m × n Jacobian of c, row-major, at the x of the preceding `evaluate`.
    fn derivatives(&mut self, x: &[f64], gradient: &mut [f64], jacobian: &mut [f64]) -> Result<(), EvaluationError>;
}

/// The box on x and the bounds on c. `linear_rows` names rows whose Jacobian is constant (the
/// solver may keep them satisfied at every iterate).
#[derive(Clone, Debug, PartialEq)]
pub struct NlpBounds {
    pub variable_lower: Vec<f64>,
    pub variable_upper: Vec<f64>,
    pub constraint_lower: Vec<f64>,
    pub constraint_upper: Vec<f64>,
    pub linear_rows: Vec<usize>,
}

/// Budgets and tolerances, in the problem's (scaled) units.
#[derive(Clone, Debug, PartialEq)]
pub struct NlpOptions {
    pub max_iterations: usize,
    /// Calls of `evaluate` plus `derivatives`, including rejected trial points.
    pub max_evaluations: usize,
    /// Largest bound violation of a constraint or variable at a solution.
    pub feasibility_tolerance: f64,
    /// ‖∇f − Jᵀλ − z‖∞ and the complementarity at a solution.
    pub optimality_tolerance: f64,
    /// When the solver can make no more progress (its step is below the QP's accuracy, or no
    /// step length is acceptable) at a feasible point whose stationarity is within this, the
    /// point is accepted as [`NlpTermination::Acceptable`] (IPOPT's "acceptable" level).
    pub acceptable_optimality_tolerance: f64,
    /// The quasi-Newton Hessian starts as this times I: larger means shorter first steps.
    pub initial_hessian_scale: f64,
    /// SNOPT's violation limit τ_V ≥ 1: a trial point whose violation of some row exceeds
    /// τ_V · max(1, that row's violation at the start) is rejected before its derivatives are
    /// taken. Like VF13's step bounds (seed-001 §4.2.1) it keeps a line search out of regions
    /// where the shooting arcs stop meaning anything. None: no limit.
    pub violation_limit: Option<f64>,
}

impl Default for NlpOptions {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            max_evaluations: 2_000,
            feasibility_tolerance: 1e-7,
            optimality_tolerance: 1e-6,
            acceptable_optimality_tolerance: 1e-4,
            initial_hessian_scale: 1.0,
            violation_limit: None,
        }
    }
}

/// How a solution was reached.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NlpTermination {
    /// Every KKT residual within `optimality_tolerance`.
    Converged,
    /// Feasible and stationary within `acceptable_optimality_tolerance`, where the solver
    /// could go no further (the reason is the solver's).
    Acceptable { reason: String },
}

/// A first-order KKT point.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NlpSolution {
    pub termination: NlpTermination,
    /// ‖∇f − Jᵀλ − z‖∞ at x.
    pub stationarity: f64,
    pub x: Vec<f64>,
    pub objective: f64,
    pub constraints: Vec<f64>,
    /// One per constraint row; nonzero only on an active row. Sign convention: ∇f = Jᵀλ + z,
    /// positive at an active lower bound, negative at an active upper bound.
    pub constraint_multipliers: Vec<f64>,
    /// One per variable (z above).
    pub variable_multipliers: Vec<f64>,
    pub iterations: usize,
    pub function_evaluations: usize,
    pub derivative_evaluations: usize,
    /// Largest bound violation at x.
    pub max_violation: f64,
}

/// Why a minimisation ended without a solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum NlpError {
    #[error("invalid problem: {0}")]
    Invalid(String),
    #[error("canceled")]
    Canceled,
    #[error("iteration limit ({iterations} iterations), constraint violation {max_violation:.3e}")]
    IterationLimit { iterations: usize, max_violation: f64 },
    #[error("evaluation limit ({evaluations} evaluations), constraint violation {max_violation:.3e}")]
    EvaluationLimit { evaluations: usize, max_violation: f64 },
    /// The solver stopped at a point where the constraints cannot be met (restoration failed
    /// or the linearisation is inconsistent). Not a proof that the problem has no solution.
    #[error("infeasible: {reason} (constraint violation {max_violation:.3e})")]
    Infeasible { reason: String, max_violation: f64 },
    /// The model has no value at the start, or at every point the solver tried.
    #[error("undefined point: {0}")]
    UndefinedPoint(String),
    #[error("the model failed: {0}")]
    Evaluation(String),
    /// The solver stopped for a reason of its own (stalled, no descent, numerical failure);
    /// `last_point` is where, when it had evaluated one, with its largest bound violation (a
    /// caller may restart from it with a fresh Hessian).
    #[error("the solver stopped: {reason}")]
    Stopped { reason: String, last_point: Option<Vec<f64>>, max_violation: f64 },
}

/// A constrained minimiser.
pub trait NlpSolver {
    fn minimise(
        &mut self,
        problem: &mut dyn NlpProblem,
        bounds: &NlpBounds,
        x0: &[f64],
        options: &NlpOptions,
        control: &mut SolveControl<'_>,
    ) -> Result<NlpSolution, NlpError>;
}

/// (n, m), once x0 and the bounds are seen to fit the problem.
pub(crate) fn check_sizes(
    problem: &dyn NlpProblem,
    bounds: &NlpBounds,
    x0: &[f64],
) -> Result<(usize, usize), NlpError> {
    let (n, m) = (problem.n_variables(), problem.n_constraints());
    let fits = x0.len() == n
        && bounds.variable_lower.len() == n
        && bounds.variable_upper.len() == n
        && bounds.constraint_lower.len() == m
        && bounds.constraint_upper.len() == m;
    if !fits {
        return Err(NlpError::Invalid(format!(
            "x0 has {} entries and the bounds {}/{} and {}/{}; the problem has {n} variables and {m} constraints",
            x0.len(),
            bounds.variable_lower.len(),
            bounds.variable_upper.len(),
            bounds.constraint_lower.len(),
            bounds.constraint_upper.len()
        )));
    }
    Ok((n, m))
}

/// `sqp-craft`'s native SQP with the dense dual active-set QP (Goldfarb–Idnani).
#[derive(Clone, Debug, Default)]
pub struct SqpCraft;

/// Adapts our problem to `sqp-craft`'s callback contract, counts calls, turns the cancel flag
/// into an aborted evaluation and keeps the last two accepted points for the step length.
struct Adapter<'p> {
    problem: &'p mut dyn NlpProblem,
    canceled: bool,
    cancel: Option<&'p std::sync::atomic::AtomicBool>,
    accepted: Vec<Vec<f64>>,
    functions: usize,
    derivatives: usize,
}

fn craft_error(e: EvaluationError) -> CraftError {
    match e {
        EvaluationError::Infeasible(m) => CraftError::UndefinedPoint(m),
        EvaluationError::Fatal(m) => CraftError::Evaluation(m),
    }
}

impl sqp_craft::NlpProblem for Adapter<'_> {
    fn functions(&mut self, x: &[f64], c: &mut [f64]) -> sqp_craft::Result<f64> {
        if self.cancel.is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed)) {
            self.canceled = true;
            return Err(CraftError::Evaluation("canceled".into()));
        }
        self.functions += 1;
        self.problem.evaluate(x, c).map_err(craft_error)
    }

    fn derivatives(&mut self, x: &[f64], g: &mut [f64], jac: &mut [f64]) -> sqp_craft::Result<()> {
        self.derivatives += 1;
        if self.accepted.len() == 2 {
            self.accepted.remove(0);
        }
        self.accepted.push(x.to_vec());
        self.problem.derivatives(x, g, jac).map_err(craft_error)
    }
}

/// Reports every iteration through the caller's callback and stops on cancel.
struct Reporter<'c, 'r> {
    control: &'r mut SolveControl<'c>,
    feasibility_tolerance: f64,
    step: &'r dyn Fn() -> (f64, usize, usize),
}

impl Observer for Reporter<'_, '_> {
    fn observe(&mut self, p: &Progress) -> sqp_craft::Result<Control> {
        if self.control.is_canceled() {
            return Ok(Control::Stop);
        }
        let (step_norm, function_evaluations, jacobian_evaluations) = (self.step)();
        self.control.report(&IterationReport {
            iteration: p.iteration as usize,
            residual_norm: p.primal_violation,
            tolerance_ratio: p.primal_violation / self.feasibility_tolerance,
            step_norm,
            function_evaluations,
            jacobian_evaluations,
            objective: Some(p.objective),
        });
        Ok(Control::Continue)
    }
}

impl NlpSolver for SqpCraft {
    fn minimise(
        &mut self,
        problem: &mut dyn NlpProblem,
        bounds: &NlpBounds,
        x0: &[f64],
        options: &NlpOptions,
        control: &mut SolveControl<'_>,
    ) -> Result<NlpSolution, NlpError> {
        let (n, m) = check_sizes(problem, bounds, x0)?;
        let invalid = |e: CraftError| NlpError::Invalid(e.message().to_string());
        let spec = ProblemSpec::new(
            Bounds::new(bounds.variable_lower.clone(), bounds.variable_upper.clone()),
            Bounds::new(bounds.constraint_lower.clone(), bounds.constraint_upper.clone()),
            CsrPattern::dense(m, n),
        )
        .and_then(|s| s.with_linear_rows(&bounds.linear_rows))
        .map_err(invalid)?;
        let settings = SqpOptions {
            max_iterations: options.max_iterations as u64,
            max_callback_calls: options.max_evaluations as u64,
            stationarity_tolerance: options.optimality_tolerance,
            complementarity_tolerance: options.optimality_tolerance,
            // Measured on the fixed-free-return LOI (ARCHITECTURE.md, "The NLP solver"): with
            // the default ℓ1 merit and damped BFGS the SQP crawled (300 iterations, still 6 km
            // infeasible); SNOPT's augmented-Lagrangian merit with its BFGS repair converged.
            merit: Merit::AugmentedLagrangian,
            hessian_update: HessianUpdate::Augmented,
            // The default 3 ended the general-free-return LOI with "numerical failure" at 990 m/s;
            // 10 let it reach its optimum (951 m/s).
            max_hessian_resets: 10,
            initial_hessian_scale: options.initial_hessian_scale,
            violation_limit: options.violation_limit,
            ..SqpOptions::default()
        };
        let mut solver = NativeSqp { qp: ActiveSetQp::default(), settings };
        let craft_options = Options { feasibility_tolerance: options.feasibility_tolerance, threads: 1 };
        let cancel_flag = control.cancel;
        let adapter = std::cell::RefCell::new(Adapter {
            problem,
            canceled: false,
            cancel: cancel_flag,
            accepted: Vec::with_capacity(2),
            functions: 0,
            derivatives: 0,
        });
        let step = || {
            let a = adapter.borrow();
            let s = match a.accepted.as_slice() {
                [p, q] => p.iter().zip(q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max),
                _ => 0.0,
            };
            (s, a.functions, a.derivatives)
        };
        let mut reporter = Reporter { control, feasibility_tolerance: options.feasibility_tolerance, step: &step };
        // The solver holds the problem mutably for the whole solve while the observer reads the
        // counts between calls; the RefCell is what lets both see the adapter.
        struct Shared<'a, 'p>(&'a std::cell::RefCell<Adapter<'p>>);
        impl sqp_craft::NlpProblem for Shared<'_, '_> {
            fn functions(&mut self, x: &[f64], c: &mut [f64]) -> sqp_craft::Result<f64> {
                self.0.borrow_mut().functions(x, c)
            }
            fn derivatives(&mut self, x: &[f64], g: &mut [f64], jac: &mut [f64]) -> sqp_craft::Result<()> {
                self.0.borrow_mut().derivatives(x, g, jac)
            }
        }
        let outcome = solver.solve(
            &spec,
            &mut Shared(&adapter),
            x0,
            &craft_options,
            &CancellationToken::default(),
            Some(&mut reporter),
        );
        let a = adapter.into_inner();
        if a.canceled {
            return Err(NlpError::Canceled);
        }
        let result = match outcome {
            Ok(r) => r,
            Err(CraftError::UndefinedPoint(m)) => return Err(NlpError::UndefinedPoint(m)),
            Err(CraftError::Evaluation(m)) => return Err(NlpError::Evaluation(m)),
            Err(e) => {
                return Err(NlpError::Stopped {
                    reason: e.to_string(),
                    last_point: None,
                    max_violation: f64::INFINITY,
                });
            }
        };
        let violation = result.evaluation.as_ref().map_or(f64::INFINITY, |e| e.primal_violation);
        let feasible = result.evaluation.as_ref().is_some_and(|e| e.feasible_candidate);
        let stationarity = result.stationarity.unwrap_or(f64::INFINITY);
        let iterations = result.iterations as usize;
        let termination = match result.status {
            Status::Converged => NlpTermination::Converged,
            Status::Stalled | Status::LineSearchFailure | Status::NoDescent
                if feasible && stationarity <= options.acceptable_optimality_tolerance =>
            {
                NlpTermination::Acceptable { reason: format!("{}: {}", result.status.as_str(), result.message) }
            }
            Status::Cancelled => return Err(NlpError::Canceled),
            Status::IterationLimit => return Err(NlpError::IterationLimit { iterations, max_violation: violation }),
            Status::EvaluationLimit => {
                return Err(NlpError::EvaluationLimit {
                    evaluations: (result.counts.functions + result.counts.derivatives) as usize,
                    max_violation: violation,
                });
            }
            Status::LinearizationInfeasible
            | Status::RestorationFailed
            | Status::RestorationLimit
            | Status::LocallyInfeasible
            | Status::LinearInfeasible => {
                return Err(NlpError::Infeasible { reason: result.message, max_violation: violation });
            }
            s => {
                return Err(NlpError::Stopped {
                    reason: format!(
                        "{}: {} (constraint violation {violation:.3e}, stationarity {stationarity:.3e})",
                        s.as_str(),
                        result.message
                    ),
                    last_point: result.candidate,
                    max_violation: violation,
                });
            }
        };
        let (Some(x), Some(evaluation)) = (result.candidate, result.evaluation) else {
            return Err(NlpError::Stopped {
                reason: "converged without a candidate".into(),
                last_point: None,
                max_violation: f64::INFINITY,
            });
        };
        let multipliers = result.multipliers.unwrap_or_default();
        Ok(NlpSolution {
            termination,
            stationarity,
            x,
            objective: evaluation.objective,
            constraints: evaluation.constraints,
            constraint_multipliers: multipliers.constraints,
            variable_multipliers: multipliers.variables,
            iterations,
            function_evaluations: result.counts.functions as usize,
            derivative_evaluations: result.counts.derivatives as usize,
            max_violation: evaluation.primal_violation,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hock–Schittkowski problem 71 (a standard NLP test): min x₁x₄(x₁+x₂+x₃) + x₃ subject to
    /// x₁x₂x₃x₄ ≥ 25, Σxᵢ² = 40, 1 ≤ xᵢ ≤ 5; f* = 17.0140173 at (1, 4.7430, 3.8211, 1.3794).
    struct Hs71;
    impl NlpProblem for Hs71 {
        fn n_variables(&self) -> usize {
            4
        }
        fn n_constraints(&self) -> usize {
            2
        }
        fn evaluate(&mut self, x: &[f64], c: &mut [f64]) -> Result<f64, EvaluationError> {
            c[0] = x[0] * x[1] * x[2] * x[3];
            c[1] = x.iter().map(|v| v * v).sum();
            Ok(x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
        }
        fn derivatives(&mut self, x: &[f64], g: &mut [f64], j: &mut [f64]) -> Result<(), EvaluationError> {
            g[0] = x[3] * (2.0 * x[0] + x[1] + x[2]);
            g[1] = x[0] * x[3];
            g[2] = x[0] * x[3] + 1.0;
            g[3] = x[0] * (x[0] + x[1] + x[2]);
            j[..4].copy_from_slice(&[x[1] * x[2] * x[3], x[0] * x[2] * x[3], x[0] * x[1] * x[3], x[0] * x[1] * x[2]]);
            for i in 0..4 {
                j[4 + i] = 2.0 * x[i];
            }
            Ok(())
        }
    }

    fn hs71_bounds() -> NlpBounds {
        NlpBounds {
            variable_lower: vec![1.0; 4],
            variable_upper: vec![5.0; 4],
            constraint_lower: vec![25.0, 40.0],
            constraint_upper: vec![f64::INFINITY, 40.0],
            linear_rows: vec![],
        }
    }

    #[test]
    fn hs71_reaches_the_published_optimum_with_its_active_set() {
        let mut seen = Vec::new();
        let mut report = |r: &IterationReport| seen.push(r.clone());
        let s = SqpCraft
            .minimise(
                &mut Hs71,
                &hs71_bounds(),
                &[1.0, 5.0, 5.0, 1.0],
                &NlpOptions::default(),
                &mut SolveControl::reporting(&mut report),
            )
            .unwrap();
        assert!((s.objective - 17.014_017_3).abs() < 1e-6, "f = {}", s.objective);
        for (got, want) in s.x.iter().zip([1.0, 4.743, 3.8211, 1.3794]) {
            assert!((got - want).abs() < 1e-3, "x = {:?}", s.x);
        }
        // Both constraints active; x₁ at its lower bound.
        assert!(s.constraint_multipliers.iter().all(|l| l.abs() > 1e-3), "{:?}", s.constraint_multipliers);
        assert!(s.variable_multipliers[0] > 0.0, "{:?}", s.variable_multipliers);
        assert!(!seen.is_empty() && seen.iter().all(|r| r.objective.is_some()));
    }

    #[test]
    fn a_model_undefined_at_the_start_is_named() {
        struct Nowhere;
        impl NlpProblem for Nowhere {
            fn n_variables(&self) -> usize {
                4
            }
            fn n_constraints(&self) -> usize {
                2
            }
            fn evaluate(&mut self, _: &[f64], _: &mut [f64]) -> Result<f64, EvaluationError> {
                Err(EvaluationError::Infeasible("the trajectory hit the Moon".into()))
            }
            fn derivatives(&mut self, _: &[f64], _: &mut [f64], _: &mut [f64]) -> Result<(), EvaluationError> {
                unreachable!()
            }
        }
        let e = SqpCraft
            .minimise(
                &mut Nowhere,
                &hs71_bounds(),
                &[1.0, 5.0, 5.0, 1.0],
                &NlpOptions::default(),
                &mut SolveControl::default(),
            )
            .unwrap_err();
        assert!(matches!(&e, NlpError::UndefinedPoint(m) if m.contains("hit the Moon")), "{e}");
    }

    #[test]
    fn a_set_cancel_flag_stops_the_solve() {
        let flag = std::sync::atomic::AtomicBool::new(true);
        let mut report = |_: &IterationReport| {};
        let e = SqpCraft
            .minimise(
                &mut Hs71,
                &hs71_bounds(),
                &[1.0, 5.0, 5.0, 1.0],
                &NlpOptions::default(),
                &mut SolveControl::new(Some(&flag), &mut report),
            )
            .unwrap_err();
        assert_eq!(e, NlpError::Canceled);
    }

    #[test]
    fn the_iteration_budget_is_honoured() {
        let options = NlpOptions { max_iterations: 2, ..NlpOptions::default() };
        let e = SqpCraft
            .minimise(&mut Hs71, &hs71_bounds(), &[1.0, 5.0, 5.0, 1.0], &options, &mut SolveControl::default())
            .unwrap_err();
        assert!(matches!(e, NlpError::IterationLimit { iterations: 2, .. }), "{e}");
    }
}

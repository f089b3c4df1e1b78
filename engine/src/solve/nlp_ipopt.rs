//! IPOPT behind [`NlpSolver`] (feature `ipopt`): the interior-point solver the LOI SQP is
//! measured against (ARCHITECTURE.md, "The NLP solver"). It links the system's libipopt (Debian
//! `coinor-libipopt-dev`) through IPOPT's own C interface (IpStdCInterface.h), with the
//! limited-memory Hessian, so a problem needs no second derivatives.
//!
//! Not in the default build and not in CI: the comparison is a measurement, and the default
//! solver needs no system library.

use super::nlp::{NlpBounds, NlpError, NlpOptions, NlpProblem, NlpSolution, NlpSolver, NlpTermination};
use super::{EvaluationError, IterationReport, SolveControl};
use std::ffi::{CString, c_char, c_int, c_void};

type Index = c_int;
type Number = f64;
type Bool = c_int;
type Problem = *mut c_void;

type EvalF = extern "C" fn(Index, *mut Number, Bool, *mut Number, *mut c_void) -> Bool;
type EvalGradF = extern "C" fn(Index, *mut Number, Bool, *mut Number, *mut c_void) -> Bool;
type EvalG = extern "C" fn(Index, *mut Number, Bool, Index, *mut Number, *mut c_void) -> Bool;
type EvalJacG =
    extern "C" fn(Index, *mut Number, Bool, Index, Index, *mut Index, *mut Index, *mut Number, *mut c_void) -> Bool;
type EvalH = extern "C" fn(
    Index,
    *mut Number,
    Bool,
    Number,
    Index,
    *mut Number,
    Bool,
    Index,
    *mut Index,
    *mut Index,
    *mut Number,
    *mut c_void,
) -> Bool;
type Intermediate = extern "C" fn(
    Index,
    Index,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Index,
    *mut c_void,
) -> Bool;

#[link(name = "ipopt")]
unsafe extern "C" {
    fn CreateIpoptProblem(
        n: Index,
        x_l: *mut Number,
        x_u: *mut Number,
        m: Index,
        g_l: *mut Number,
        g_u: *mut Number,
        nele_jac: Index,
        nele_hess: Index,
        index_style: Index,
        eval_f: EvalF,
        eval_g: EvalG,
        eval_grad_f: EvalGradF,
        eval_jac_g: EvalJacG,
        eval_h: EvalH,
    ) -> Problem;
    fn FreeIpoptProblem(p: Problem);
    fn AddIpoptStrOption(p: Problem, keyword: *const c_char, val: *const c_char) -> Bool;
    fn AddIpoptNumOption(p: Problem, keyword: *const c_char, val: Number) -> Bool;
    fn AddIpoptIntOption(p: Problem, keyword: *const c_char, val: Index) -> Bool;
    fn SetIntermediateCallback(p: Problem, cb: Intermediate) -> Bool;
    fn IpoptSolve(
        p: Problem,
        x: *mut Number,
        g: *mut Number,
        obj_val: *mut Number,
        mult_g: *mut Number,
        mult_x_l: *mut Number,
        mult_x_u: *mut Number,
        user_data: *mut c_void,
    ) -> c_int;
}

/// IPOPT 3.11 with the limited-memory (L-BFGS) Hessian and MUMPS.
#[derive(Clone, Debug, Default)]
pub struct Ipopt;

/// What the callbacks share: the problem, the last point evaluated and the counts.
struct Session<'p, 'c, 'r> {
    problem: &'p mut dyn NlpProblem,
    control: &'r mut SolveControl<'c>,
    x: Vec<f64>,
    f: f64,
    c: Vec<f64>,
    evaluated: bool,
    derivatives_at: Option<Vec<f64>>,
    gradient: Vec<f64>,
    jacobian: Vec<f64>,
    functions: usize,
    derivative_calls: usize,
    failure: Option<EvaluationError>,
    feasibility_tolerance: f64,
    iterations: usize,
}

impl Session<'_, '_, '_> {
    fn at(&mut self, x: &[f64]) -> bool {
        if self.evaluated && self.x == x {
            return true;
        }
        self.x.copy_from_slice(x);
        self.evaluated = false;
        self.functions += 1;
        match self.problem.evaluate(x, &mut self.c) {
            Ok(f) => {
                self.f = f;
                self.evaluated = true;
                true
            }
            // An undefined point: IPOPT backtracks.
            Err(EvaluationError::Infeasible(_)) => false,
            Err(e) => {
                self.failure = Some(e);
                false
            }
        }
    }

    fn derivatives(&mut self, x: &[f64]) -> bool {
        if self.derivatives_at.as_deref() == Some(x) {
            return true;
        }
        if !self.at(x) {
            return false;
        }
        self.derivative_calls += 1;
        match self.problem.derivatives(x, &mut self.gradient, &mut self.jacobian) {
            Ok(()) => {
                self.derivatives_at = Some(x.to_vec());
                true
            }
            Err(EvaluationError::Infeasible(_)) => false,
            Err(e) => {
                self.failure = Some(e);
                false
            }
        }
    }
}

/// # Safety (of every callback below)
/// IPOPT passes back the `user_data` given to `IpoptSolve` (a live `Session`) and arrays of the
/// lengths the problem was created with; nothing else calls these.
unsafe fn session<'a>(user: *mut c_void) -> &'a mut Session<'a, 'a, 'a> {
    unsafe { &mut *(user as *mut Session<'a, 'a, 'a>) }
}

extern "C" fn eval_f(n: Index, x: *mut Number, _new: Bool, obj: *mut Number, user: *mut c_void) -> Bool {
    let s = unsafe { session(user) };
    let x = unsafe { std::slice::from_raw_parts(x, n as usize) };
    if !s.at(x) {
        return 0;
    }
    unsafe { *obj = s.f };
    1
}

extern "C" fn eval_grad_f(n: Index, x: *mut Number, _new: Bool, g: *mut Number, user: *mut c_void) -> Bool {
    let s = unsafe { session(user) };
    let x = unsafe { std::slice::from_raw_parts(x, n as usize) };
    if !s.derivatives(x) {
        return 0;
    }
    unsafe { std::slice::from_raw_parts_mut(g, n as usize) }.copy_from_slice(&s.gradient);
    1
}

extern "C" fn eval_g(n: Index, x: *mut Number, _new: Bool, m: Index, g: *mut Number, user: *mut c_void) -> Bool {
    let s = unsafe { session(user) };
    let x = unsafe { std::slice::from_raw_parts(x, n as usize) };
    if !s.at(x) {
        return 0;
    }
    unsafe { std::slice::from_raw_parts_mut(g, m as usize) }.copy_from_slice(&s.c);
    1
}

extern "C" fn eval_jac_g(
    n: Index,
    x: *mut Number,
    _new: Bool,
    m: Index,
    nele: Index,
    rows: *mut Index,
    cols: *mut Index,
    values: *mut Number,
    user: *mut c_void,
) -> Bool {
    let (n_, m_) = (n as usize, m as usize);
    if values.is_null() {
        // The structure: dense, row-major.
        let (r, c) = unsafe {
            (std::slice::from_raw_parts_mut(rows, nele as usize), std::slice::from_raw_parts_mut(cols, nele as usize))
        };
        for i in 0..m_ {
            for j in 0..n_ {
                r[i * n_ + j] = i as Index;
                c[i * n_ + j] = j as Index;
            }
        }
        return 1;
    }
    let s = unsafe { session(user) };
    let x = unsafe { std::slice::from_raw_parts(x, n_) };
    if !s.derivatives(x) {
        return 0;
    }
    unsafe { std::slice::from_raw_parts_mut(values, nele as usize) }.copy_from_slice(&s.jacobian);
    1
}

extern "C" fn eval_h(
    _n: Index,
    _x: *mut Number,
    _new: Bool,
    _obj_factor: Number,
    _m: Index,
    _lambda: *mut Number,
    _new_lambda: Bool,
    _nele: Index,
    _rows: *mut Index,
    _cols: *mut Index,
    _values: *mut Number,
    _user: *mut c_void,
) -> Bool {
    0 // never called with the limited-memory Hessian
}

extern "C" fn intermediate(
    _mode: Index,
    iteration: Index,
    objective: Number,
    primal_infeasibility: Number,
    _dual_infeasibility: Number,
    _mu: Number,
    step_norm: Number,
    _regularization: Number,
    _alpha_du: Number,
    _alpha_pr: Number,
    _ls_trials: Index,
    user: *mut c_void,
) -> Bool {
    let s = unsafe { session(user) };
    s.iterations = iteration as usize;
    if s.control.is_canceled() {
        return 0;
    }
    let report = IterationReport {
        iteration: iteration as usize,
        residual_norm: primal_infeasibility,
        tolerance_ratio: primal_infeasibility / s.feasibility_tolerance,
        step_norm,
        function_evaluations: s.functions,
        jacobian_evaluations: s.derivative_calls,
        objective: Some(objective),
    };
    s.control.report(&report);
    1
}

impl NlpSolver for Ipopt {
    fn minimise(
        &mut self,
        problem: &mut dyn NlpProblem,
        bounds: &NlpBounds,
        x0: &[f64],
        options: &NlpOptions,
        control: &mut SolveControl<'_>,
    ) -> Result<NlpSolution, NlpError> {
        let (n, m) = super::nlp::check_sizes(problem, bounds, x0)?;
        let big = |v: f64| if v.is_finite() { v } else { v.signum() * 1e20 };
        let mut xl: Vec<f64> = bounds.variable_lower.iter().map(|v| big(*v)).collect();
        let mut xu: Vec<f64> = bounds.variable_upper.iter().map(|v| big(*v)).collect();
        let mut gl: Vec<f64> = bounds.constraint_lower.iter().map(|v| big(*v)).collect();
        let mut gu: Vec<f64> = bounds.constraint_upper.iter().map(|v| big(*v)).collect();
        let p = unsafe {
            CreateIpoptProblem(
                n as Index,
                xl.as_mut_ptr(),
                xu.as_mut_ptr(),
                m as Index,
                gl.as_mut_ptr(),
                gu.as_mut_ptr(),
                (n * m) as Index,
                0,
                0,
                eval_f,
                eval_g,
                eval_grad_f,
                eval_jac_g,
                eval_h,
            )
        };
        if p.is_null() {
            return Err(NlpError::Invalid("IPOPT refused the problem".into()));
        }
        let key = |k: &str| CString::new(k).unwrap_or_default();
        unsafe {
            AddIpoptStrOption(p, key("hessian_approximation").as_ptr(), key("limited-memory").as_ptr());
            AddIpoptIntOption(p, key("print_level").as_ptr(), 0);
            AddIpoptStrOption(p, key("sb").as_ptr(), key("yes").as_ptr());
            AddIpoptIntOption(p, key("max_iter").as_ptr(), options.max_iterations as Index);
            AddIpoptNumOption(p, key("tol").as_ptr(), options.optimality_tolerance);
            AddIpoptNumOption(p, key("constr_viol_tol").as_ptr(), options.feasibility_tolerance);
            AddIpoptNumOption(p, key("acceptable_tol").as_ptr(), options.acceptable_optimality_tolerance);
            // The problem arrives scaled (its units are chosen); IPOPT's gradient scaling off.
            AddIpoptStrOption(p, key("nlp_scaling_method").as_ptr(), key("none").as_ptr());
            SetIntermediateCallback(p, intermediate);
        }
        let mut session = Session {
            problem,
            control,
            x: vec![f64::NAN; n],
            f: f64::NAN,
            c: vec![0.0; m],
            evaluated: false,
            derivatives_at: None,
            gradient: vec![0.0; n],
            jacobian: vec![0.0; n * m],
            functions: 0,
            derivative_calls: 0,
            failure: None,
            feasibility_tolerance: options.feasibility_tolerance,
            iterations: 0,
        };
        let mut x = x0.to_vec();
        let (mut g, mut obj) = (vec![0.0; m], 0.0);
        let (mut mult_g, mut mult_xl, mut mult_xu) = (vec![0.0; m], vec![0.0; n], vec![0.0; n]);
        let status = unsafe {
            let s = IpoptSolve(
                p,
                x.as_mut_ptr(),
                g.as_mut_ptr(),
                &mut obj,
                mult_g.as_mut_ptr(),
                mult_xl.as_mut_ptr(),
                mult_xu.as_mut_ptr(),
                &mut session as *mut Session as *mut c_void,
            );
            FreeIpoptProblem(p);
            s
        };
        if let Some(e) = session.failure.take() {
            return Err(NlpError::Evaluation(e.to_string()));
        }
        let violation = g
            .iter()
            .enumerate()
            .map(|(i, v)| (bounds.constraint_lower[i] - v).max(v - bounds.constraint_upper[i]).max(0.0))
            .fold(0.0, f64::max);
        let termination = match status {
            0 => NlpTermination::Converged,
            1 => NlpTermination::Acceptable { reason: "IPOPT: solved to acceptable level".into() },
            5 if session.control.is_canceled() => return Err(NlpError::Canceled),
            -1 => {
                return Err(NlpError::IterationLimit { iterations: options.max_iterations, max_violation: violation });
            }
            2 | -2 => {
                return Err(NlpError::Infeasible {
                    reason: format!("IPOPT status {status}"),
                    max_violation: violation,
                });
            }
            s => {
                return Err(NlpError::Stopped {
                    reason: format!("IPOPT status {s}"),
                    last_point: Some(x),
                    max_violation: violation,
                });
            }
        };
        // Ours: ∇f = Jᵀλ + z; IPOPT's: ∇f + Jᵀλ_I − z_L + z_U = 0.
        Ok(NlpSolution {
            termination,
            stationarity: f64::NAN,
            objective: obj,
            constraints: g,
            constraint_multipliers: mult_g.iter().map(|l| -l).collect(),
            variable_multipliers: mult_xl.iter().zip(&mult_xu).map(|(l, u)| l - u).collect(),
            iterations: session.iterations,
            function_evaluations: session.functions,
            derivative_evaluations: session.derivative_calls,
            max_violation: violation,
            x,
        })
    }
}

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
        let r = solve(&mut Square, &x0, &tol, &opts, &mut SolveControl::default()).unwrap();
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
        solve(&mut Square, &DVector::from_vec(x0.to_vec()), &tol, &opts, &mut SolveControl::default()).unwrap()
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
            &mut SolveControl::default(),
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
            &mut SolveControl::default()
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
    let r = solve(&mut Square, &x0, &tol, &opts, &mut SolveControl { cancel: Some(&cancel), report: None }).unwrap();
    assert_eq!(r.termination, Termination::Canceled);
    let opts = CorrectorOptions { max_evaluations: 4, ..Default::default() };
    let r = solve(&mut Square, &x0, &tol, &opts, &mut SolveControl::default()).unwrap();
    assert_eq!(r.termination, Termination::EvaluationLimit);
    let mut seen = Vec::new();
    let r = solve(
        &mut Square,
        &x0,
        &tol,
        &CorrectorOptions::default(),
        &mut SolveControl::reporting(&mut |it| seen.push(it.clone())),
    )
    .unwrap();
    assert!(r.converged());
    assert_eq!(seen.last().unwrap().iteration, r.iterations);
    assert!(seen.last().unwrap().tolerance_ratio <= 1.0);
}

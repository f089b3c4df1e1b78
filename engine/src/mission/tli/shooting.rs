//! The perilune-shooting core every TLI-type problem shares: variables → departure burn →
//! predicted perilune → scaled residuals against the targets.
//!
//! A [`Departure`] says how the variables become a burn (coplanar seed orbit, live nav state,
//! coast state for a mid-course). [`PeriluneShooting`] does the rest once: counting
//! propagations, STM Jacobians when the departure is closed-form, keeping the causes of failed
//! evaluations, and remembering its last evaluations so that the converged point's burn and
//! perilune are the ones the corrector saw, not a re-propagation.

use super::predictor::{FlybyBranch, PerilunePrediction, Predictor};
use super::targets::{PeriluneTargets, TargetScaling};
use super::{ImpulsiveBurn, TliError};
use crate::astro::StateVector;
use crate::solve::{
    CorrectorMethod, CorrectorOptions, CorrectorResult, EvaluationError, IterationReport, ResidualProblem,
    SolveControl, SolveError, Termination,
};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::cell::{Cell, RefCell};
use std::collections::VecDeque;

/// A departure burn for given variables.
#[derive(Clone, Debug, PartialEq)]
pub struct Departed {
    pub burn: ImpulsiveBurn,
    /// The state the predictor starts from. Closed-form departures compute it directly (it is
    /// then not bit-for-bit `burn.post_burn_state()`, which adds ΔV to the pre-burn velocity).
    pub post_burn_state: StateVector,
}

/// How a problem's scaled variables become the departure burn.
pub trait Departure {
    fn n_variables(&self) -> usize;
    /// The burn for scaled variables `x` (finite: checked by the caller).
    fn depart(&self, predictor: &Predictor, x: &DVector<f64>) -> Result<Departed, TliError>;
    /// d(post-burn state)/dx (6 × n) at `departed` (the departure of `x`), for STM Jacobians;
    /// `None` when the departure has none (the correctors then take finite differences). The
    /// prediction starts at the ignition epoch, so a variable that moves the ignition enters as
    /// dy₀/dτ − f(t_ig, y₀): the flow's own shift of the start is taken out.
    fn post_burn_sensitivity(
        &self,
        _predictor: &Predictor,
        _x: &DVector<f64>,
        _departed: &Departed,
    ) -> Option<Result<DMatrix<f64>, TliError>> {
        None
    }
    /// The solution variables in physical units.
    fn variables(&self, x: &DVector<f64>, burn: &ImpulsiveBurn) -> TliVariables;
}

/// One evaluated point, kept so the converged point need not be propagated again.
#[derive(Clone, Debug)]
struct Evaluated {
    x: DVector<f64>,
    departed: Departed,
    perilune: PerilunePrediction,
}

/// Perilune targeting over a departure: the residual problem the correctors solve.
pub struct PeriluneShooting<'a, D> {
    pub predictor: &'a Predictor,
    pub departure: D,
    pub targets: PeriluneTargets,
    pub scaling: TargetScaling,
    /// The predictor at the early iterations' tolerance (`Predictor::coarse`).
    coarse: Option<Predictor>,
    accuracy: Cell<Accuracy>,
    propagations: Cell<usize>,
    coarse_propagations: Cell<usize>,
    force_evaluations: Cell<u64>,
    recent: RefCell<VecDeque<Evaluated>>,
    /// The cause of the last evaluation that failed fatally: the corrector only sees a string.
    fatal: RefCell<Option<TliError>>,
}

impl<'a, D: Departure> PeriluneShooting<'a, D> {
    pub fn with_departure(predictor: &'a Predictor, departure: D, targets: PeriluneTargets) -> Result<Self, TliError> {
        targets.validate()?;
        // More targets than variables has no solution in general: a corrector would stop at a
        // least-squares compromise that meets none of them. Refused by name instead.
        let (m, n) = (targets.count(), departure.n_variables());
        if m > n {
            return Err(TliError::invalid(
                "targets",
                format!(
                    "{m} targets over-determine the {n} variables of this formulation: drop a target, or free another \
                     variable (the seed formulation's flight-path angle, --free-flight-path-angle)"
                ),
            ));
        }
        Ok(Self {
            predictor,
            departure,
            targets,
            scaling: TargetScaling::default(),
            coarse: predictor.coarse(),
            accuracy: Cell::new(Accuracy::Fine),
            propagations: Cell::new(0),
            coarse_propagations: Cell::new(0),
            force_evaluations: Cell::new(0),
            recent: RefCell::new(VecDeque::new()),
            fatal: RefCell::new(None),
        })
    }

    /// Trajectory propagations so far (each prediction, with or without STM, counts one).
    pub fn propagations(&self) -> usize {
        self.propagations.get()
    }

    /// Of [`propagations`](Self::propagations), those at the early iterations' tolerance.
    pub fn coarse_propagations(&self) -> usize {
        self.coarse_propagations.get()
    }

    /// Force-model evaluations over every propagation so far: the work, whatever the tolerance.
    pub fn force_evaluations(&self) -> u64 {
        self.force_evaluations.get()
    }

    /// Adds another problem's work to this one's (a sub-problem solved on its behalf).
    pub fn absorb_work<E>(&self, other: &PeriluneShooting<'_, E>) {
        self.propagations.set(self.propagations.get() + other.propagations.get());
        self.coarse_propagations.set(self.coarse_propagations.get() + other.coarse_propagations.get());
        self.force_evaluations.set(self.force_evaluations.get() + other.force_evaluations.get());
    }

    /// Sets an answer's work to this problem's totals so far.
    pub fn stamp_work(&self, s: &mut TliSolution) {
        s.propagations = self.propagations();
        s.coarse_propagations = self.coarse_propagations();
        s.force_evaluations = self.force_evaluations();
    }

    fn count_propagation(&self, coarse: bool, p: Option<&PerilunePrediction>) {
        self.propagations.set(self.propagations.get() + 1);
        if coarse {
            self.coarse_propagations.set(self.coarse_propagations.get() + 1);
        }
        if let Some(p) = p {
            self.force_evaluations.set(self.force_evaluations.get() + p.integration.function_evaluations);
        }
    }

    fn active_accuracy(&self) -> Accuracy {
        if self.coarse.is_some() { self.accuracy.get() } else { Accuracy::Fine }
    }

    /// The predictor evaluations use now.
    fn active(&self) -> &Predictor {
        match (self.accuracy.get(), &self.coarse) {
            (Accuracy::Coarse, Some(c)) => c,
            _ => self.predictor,
        }
    }

    fn depart_checked(&self, x: &DVector<f64>) -> Result<Departed, TliError> {
        if x.iter().any(|v| !v.is_finite()) {
            return Err(TliError::invalid("variables", "not finite"));
        }
        self.departure.depart(self.predictor, x)
    }

    /// The departure burn and the predicted perilune for scaled variables `x` (counted).
    pub fn shoot(&self, x: &DVector<f64>) -> Result<(Departed, PerilunePrediction), TliError> {
        self.shoot_with(self.active(), self.active_accuracy() == Accuracy::Coarse, x)
    }

    fn shoot_with(
        &self,
        predictor: &Predictor,
        coarse: bool,
        x: &DVector<f64>,
    ) -> Result<(Departed, PerilunePrediction), TliError> {
        let departed = self.depart_checked(x)?;
        let perilune = predictor.predict(departed.burn.ignition_epoch, &departed.post_burn_state);
        self.count_propagation(coarse, perilune.as_ref().ok());
        Ok((departed, perilune?))
    }

    /// The perilune for `x` by a scan's predictor ([`Predictor::for_scan`]), counted as a
    /// coarse propagation: for the automatic guesses, which only rank trajectories.
    pub fn predict_scan(&self, scan: &Predictor, x: &DVector<f64>) -> Result<PerilunePrediction, TliError> {
        self.shoot_with(scan, true, x).map(|(_, p)| p)
    }

    /// The predicted perilune for scaled variables `x` (counted).
    pub fn predict(&self, x: &DVector<f64>) -> Result<PerilunePrediction, TliError> {
        self.shoot(x).map(|(_, p)| p)
    }

    fn remember(&self, x: &DVector<f64>, departed: Departed, perilune: PerilunePrediction) {
        // Only full-accuracy evaluations may become an answer.
        if self.active_accuracy() == Accuracy::Coarse {
            return;
        }
        let mut recent = self.recent.borrow_mut();
        // A finite-difference Jacobian evaluates n points after the one that may be the answer.
        if recent.len() > self.departure.n_variables() + 1 {
            recent.pop_front();
        }
        recent.push_back(Evaluated { x: x.clone(), departed, perilune });
    }

    fn failed(&self, e: TliError) -> EvaluationError {
        let as_eval = e.as_evaluation_error();
        if matches!(as_eval, EvaluationError::Fatal(_)) {
            *self.fatal.borrow_mut() = Some(e);
        }
        as_eval
    }

    /// A corrector failure as a TLI error, with the original cause of a fatal evaluation.
    pub fn solver_error(&self, e: SolveError) -> TliError {
        match e {
            SolveError::Evaluation(EvaluationError::Fatal(_)) | SolveError::InitialGuess(EvaluationError::Fatal(_)) => {
                self.fatal.borrow_mut().take().unwrap_or(TliError::Solver(e))
            }
            other => TliError::Solver(other),
        }
    }

    /// Solves from `x0` (scaled) with the targets' tolerances.
    pub fn solve_from(
        &mut self,
        x0: &DVector<f64>,
        options: &CorrectorOptions,
        control: &mut SolveControl<'_>,
    ) -> Result<CorrectorResult, TliError> {
        let tol = self.targets.tolerances(&self.scaling);
        self.solve(x0, &tol, options, control).map_err(|e| self.solver_error(e))
    }

    /// The corrector from `x0`, in two stages when the predictor has a coarse twin: first
    /// every iteration at the early iterations' tolerance, then on from that answer at full
    /// accuracy, where it usually converges at once (one propagation). A coarse stage that
    /// stops short but near a root (tolerance ratio ≤ [`NEAR_ROOT_RATIO`]) goes on at full
    /// accuracy from where it stopped; one that stops far from any root is the answer: the
    /// coarse tolerance moves the residuals by under one tolerance unit (see
    /// `EARLY_ITERATION_TOLERANCE`), so full accuracy cannot turn such a point into a root,
    /// and the caller re-evaluates the point it keeps. Iterations, evaluations, their budgets
    /// and telemetry run on across the stages.
    pub fn solve(
        &mut self,
        x0: &DVector<f64>,
        tol: &DVector<f64>,
        options: &CorrectorOptions,
        control: &mut SolveControl<'_>,
    ) -> Result<CorrectorResult, SolveError> {
        if self.coarse.is_none() {
            return crate::solve::solve(self, x0, tol, options, control);
        }
        let outer = self.accuracy.replace(Accuracy::Coarse);
        let early = staged(control, None, |c| crate::solve::solve(self, x0, tol, options, c));
        self.accuracy.set(outer);
        let early = match early {
            Ok(r) => r,
            Err(SolveError::Evaluation(EvaluationError::Fatal(m))) => {
                return Err(SolveError::Evaluation(EvaluationError::Fatal(m)));
            }
            // An initial guess with no coarse value has none at full accuracy either, in all
            // but knife-edge cases: those are left to the full-accuracy start below.
            Err(_) => return crate::solve::solve(self, x0, tol, options, control),
        };
        let near_root = early.residuals.iter().zip(tol.iter()).all(|(f, t)| f.abs() <= NEAR_ROOT_RATIO * t);
        if early.termination == Termination::Canceled || !near_root {
            return Ok(early);
        }
        let from = early.x.clone();
        // One budget for both stages: the late stage gets what the early one left (and always
        // its one full-accuracy evaluation, the check of the answer).
        let remaining = CorrectorOptions {
            max_iterations: options.max_iterations.saturating_sub(early.iterations).max(1),
            max_evaluations: options.max_evaluations.saturating_sub(early.function_evaluations).max(1),
            ..options.clone()
        };
        let late = staged(control, Some(&early), |c| crate::solve::solve(self, &from, tol, &remaining, c))?;
        Ok(CorrectorResult {
            iterations: early.iterations + late.iterations,
            function_evaluations: early.function_evaluations + late.function_evaluations,
            jacobian_evaluations: early.jacobian_evaluations + late.jacobian_evaluations,
            ..late
        })
    }

    /// The burn and perilune at the corrector's answer: from the evaluation the corrector made
    /// there, or (when that is no longer at hand) by one more propagation.
    pub fn evaluated_at(&self, x: &DVector<f64>) -> Result<(Departed, PerilunePrediction), TliError> {
        let hit =
            self.recent.borrow().iter().rev().find(|e| &e.x == x).map(|e| (e.departed.clone(), e.perilune.clone()));
        match hit {
            Some(found) => Ok(found),
            None => self.shoot(x),
        }
    }

    /// The solution at the corrector's answer.
    pub fn solution(&self, r: &CorrectorResult, method: CorrectorMethod) -> Result<TliSolution, TliError> {
        let (departed, perilune) = self.evaluated_at(&r.x)?;
        Ok(self.assemble(r, method, departed, perilune))
    }

    /// The solution from a corrector answer and what was evaluated at it.
    pub fn assemble(
        &self,
        r: &CorrectorResult,
        method: CorrectorMethod,
        departed: Departed,
        perilune: PerilunePrediction,
    ) -> TliSolution {
        let variables = self.departure.variables(&r.x, &departed.burn);
        TliSolution {
            converged: r.converged(),
            termination: r.termination,
            method,
            iterations: r.iterations,
            function_evaluations: r.function_evaluations,
            jacobian_evaluations: r.jacobian_evaluations,
            propagations: self.propagations(),
            coarse_propagations: self.coarse_propagations(),
            force_evaluations: self.force_evaluations(),
            variables,
            branch: perilune.branch(),
            burn: departed.burn,
            perilune,
            notes: Vec::new(),
            alternatives: Vec::new(),
        }
    }
}

impl<D: Departure> ResidualProblem for PeriluneShooting<'_, D> {
    fn n_variables(&self) -> usize {
        self.departure.n_variables()
    }
    fn n_residuals(&self) -> usize {
        self.targets.count()
    }
    fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, EvaluationError> {
        match self.shoot(x) {
            Ok((departed, p)) => {
                let f = self.targets.residuals(&p, &self.scaling);
                self.remember(x, departed, p);
                Ok(f)
            }
            Err(e) => Err(self.failed(e)),
        }
    }

    /// Residuals and the STM Jacobian, from one propagation with the state-transition matrix:
    /// d(perilune)/dx = d(perilune)/dy₀ · dy₀/dx with dy₀/dx from the departure.
    fn residuals_and_jacobian(
        &mut self,
        x: &DVector<f64>,
    ) -> Option<Result<(DVector<f64>, DMatrix<f64>), EvaluationError>> {
        let departed = match self.depart_checked(x) {
            Ok(d) => d,
            Err(e) => return Some(Err(self.failed(e))),
        };
        let dy0_dx = self.departure.post_burn_sensitivity(self.active(), x, &departed)?;
        let run = || -> Result<(DVector<f64>, DMatrix<f64>), TliError> {
            let dy0_dx = dy0_dx?;
            let predicted = self.active().predict_with_sensitivity(
                departed.burn.ignition_epoch,
                &departed.post_burn_state,
                &dy0_dx,
            );
            self.count_propagation(self.active_accuracy() == Accuracy::Coarse, predicted.as_ref().ok().map(|(p, _)| p));
            let (p, jac) = predicted?;
            let f = self.targets.residuals(&p, &self.scaling);
            let j = self.targets.scaled_jacobian(&jac, &self.scaling);
            self.remember(x, departed, p);
            Ok((f, j))
        };
        Some(run().map_err(|e| self.failed(e)))
    }
}

/// How far from the targets, in tolerance units, a coarse stage that stopped short may be and
/// still go on at full accuracy.
pub const NEAR_ROOT_RATIO: f64 = 100.0;

/// Which tolerance evaluations integrate at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Accuracy {
    Coarse,
    Fine,
}

/// Runs one stage of a staged solve with the caller's cancel flag, its reports numbered on
/// from the earlier stage's counts.
fn staged<R>(
    control: &mut SolveControl<'_>,
    after: Option<&CorrectorResult>,
    stage: impl FnOnce(&mut SolveControl<'_>) -> R,
) -> R {
    let (iterations, evaluations, jacobians) =
        after.map_or((0, 0, 0), |r| (r.iterations, r.function_evaluations, r.jacobian_evaluations));
    let cancel = control.cancel;
    let mut shifted = |r: &IterationReport| {
        control.report(&IterationReport {
            iteration: r.iteration + iterations,
            function_evaluations: r.function_evaluations + evaluations,
            jacobian_evaluations: r.jacobian_evaluations + jacobians,
            ..r.clone()
        })
    };
    stage(&mut SolveControl { cancel, report: Some(&mut shifted) })
}

/// A converged (or best-effort) TLI answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct TliSolution {
    pub converged: bool,
    pub termination: Termination,
    pub method: CorrectorMethod,
    pub iterations: usize,
    pub function_evaluations: usize,
    pub jacobian_evaluations: usize,
    /// Trajectory propagations, including those of the automatic initial guess.
    pub propagations: usize,
    /// Of `propagations`, those at the early iterations' looser tolerance
    /// (`Predictor::early_iteration_tolerance`).
    #[serde(default)]
    pub coarse_propagations: usize,
    /// Force-model evaluations over all propagations: the solve's work whatever the tolerance.
    #[serde(default)]
    pub force_evaluations: u64,
    /// The solution variables, physical units.
    pub variables: TliVariables,
    pub burn: ImpulsiveBurn,
    pub perilune: PerilunePrediction,
    pub branch: FlybyBranch,
    /// What the solver decided that a user should know (e.g. an ignition moved later).
    pub notes: Vec<String>,
    /// Other solutions the automatic guess found and did not choose.
    pub alternatives: Vec<TliAlternative>,
}

/// A solution found and not chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TliAlternative {
    pub ignition_delay_s: f64,
    pub time_of_flight_s: f64,
    pub dv_km_s: f64,
    pub branch: FlybyBranch,
}

/// The solution variables of whichever formulation solved it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TliVariables {
    pub dv_km_s: f64,
    /// Seed formulation only.
    pub phase_angle_deg: Option<f64>,
    pub flight_path_angle_deg: Option<f64>,
    /// Onboard formulation only.
    pub ignition_delay_s: Option<f64>,
    pub pitch_deg: Option<f64>,
    pub yaw_deg: Option<f64>,
}

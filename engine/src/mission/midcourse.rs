//! Mid-course correction (seed-000's predictor from a coast state): the ΔV vector that restores
//! the perilune targets. x = ΔV in ICRF, km/s (scaled as the TLI's ΔV). With fewer targets than
//! three the least-squares correctors take the minimum-norm step, i.e. the smallest correction.

use crate::astro::{EpochTdb, StateVector};
use crate::mission::burn::ImpulsiveBurn;
use crate::mission::tli::{
    Departed, Departure, PeriluneShooting, PeriluneTargets, Predictor, TliError, TliSolution, TliVariables, check_start,
};
use crate::solve::{CorrectorMethod, CorrectorOptions, SolveControl};
use nalgebra::{DMatrix, DVector, Vector3};

/// The correction at a coast state.
#[derive(Clone, Debug, PartialEq)]
pub struct MidcourseDeparture {
    pub epoch: EpochTdb,
    pub state: StateVector,
}

impl MidcourseDeparture {
    /// x is the ΔV in km/s, scaled as the TLI's ΔV is: the corrector's first trust region
    /// (0.01) is then 10 m/s, the size of a mid-course correction. (In m/s, as it was, the
    /// dogleg spent ten iterations doubling its way up from 1 cm/s to an 18 m/s correction.)
    fn dv_km_s(x: &DVector<f64>) -> Vector3<f64> {
        Vector3::new(x[0], x[1], x[2])
    }
}

impl Departure for MidcourseDeparture {
    fn n_variables(&self) -> usize {
        3
    }

    fn depart(&self, _predictor: &Predictor, x: &DVector<f64>) -> Result<Departed, TliError> {
        let dv = Self::dv_km_s(x);
        let post_burn_state = StateVector::new(self.state.position_km, self.state.velocity_km_s + dv);
        Ok(Departed { burn: ImpulsiveBurn::from_icrf(self.epoch, self.state, dv), post_burn_state })
    }

    /// dy₀/dx = [0; I] (x in km/s).
    fn post_burn_sensitivity(
        &self,
        _predictor: &Predictor,
        _x: &DVector<f64>,
        _departed: &Departed,
    ) -> Option<Result<DMatrix<f64>, TliError>> {
        let mut dy0 = DMatrix::zeros(6, 3);
        for k in 0..3 {
            dy0[(3 + k, k)] = 1.0;
        }
        Some(Ok(dy0))
    }

    fn variables(&self, _x: &DVector<f64>, burn: &ImpulsiveBurn) -> TliVariables {
        TliVariables { dv_km_s: burn.dv_icrf_km_s.norm(), ..TliVariables::default() }
    }
}

/// A mid-course correction problem.
pub type MidcourseProblem<'a> = PeriluneShooting<'a, MidcourseDeparture>;

impl<'a> PeriluneShooting<'a, MidcourseDeparture> {
    pub fn new(
        predictor: &'a Predictor,
        epoch: EpochTdb,
        state: StateVector,
        targets: PeriluneTargets,
    ) -> Result<Self, TliError> {
        check_start(predictor, epoch, &state, false, &targets)?;
        Self::with_departure(predictor, MidcourseDeparture { epoch, state }, targets)
    }
}

/// Solves a mid-course correction from zero ΔV.
pub fn solve_midcourse(
    problem: &mut MidcourseProblem<'_>,
    options: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<TliSolution, TliError> {
    if options.method == CorrectorMethod::Broyden && problem.targets.count() != 3 {
        return Err(TliError::InvalidInput {
            field: "method",
            reason: "Broyden needs three targets for the three ΔV components".into(),
        });
    }
    let r = problem.solve_from(&DVector::zeros(3), options, control)?;
    problem.solution(&r, options.method)
}

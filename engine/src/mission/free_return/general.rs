//! General (asymmetric) free returns (seed-001 §3.7): two segments from the flyby, backward to
//! TLI and forward to EEI, in any [`FreeReturnModel`].
//!
//! Unknowns x_p = [v, t_EEI, t_TLI, γ] (Eq. 3.22: flyby speed, flyby→EEI time, flyby→TLI time
//! (negative), flyby flight-path angle); constraints
//! c = [h_TLI − h_T1, γ_TLI − γ_T1, h_EEI − h_T2, γ_EEI − γ_T2] (Eq. 3.21). Only posigrade
//! circumlunar free returns are targeted, as in the seed. The TLI location and orientation are
//! free, so the pre-TLI orbit is the circular orbit in the free return's plane at TLI.

use super::continuation::follow_free_return;
use super::evaluation_error;
use super::flyby::{
    Endpoint, EntryTarget, FlybyGeometry, FreeReturn, FreeReturnModel, State6, end_conditions, shoot, split,
};
use super::residual::{Evaluated, TangentProblem};
use super::symmetric::planar_free_return;
use super::{ALTITUDE_SCALE_KM, CrtbpModel, DAY_S, Departure, FreeReturnError, FreeReturnType, Passage};
use crate::solve::{CorrectorOptions, EvaluationError, SolveControl, solve};
use nalgebra::{DMatrix, DVector};

/// The 4 × 4 problem. Variables: v (km/s), t_EEI (days), t_TLI (days, negative), γ (rad).
pub(crate) struct GeneralProblem<'a, M: FreeReturnModel> {
    pub model: &'a M,
    pub geometry: FlybyGeometry,
    pub tli_target: EntryTarget,
    pub eei_target: EntryTarget,
    /// The last evaluation (see [`super::residual`]).
    pub last: Option<Evaluated<GeneralEnds>>,
    /// Segment propagations done (each with its two tangents).
    pub propagations: std::cell::Cell<usize>,
}

/// What an evaluation of the 4 × 4 problem keeps: (integration time, state) at TLI and at EEI.
#[derive(Clone, Debug)]
pub(crate) struct GeneralEnds {
    pub tli: (f64, State6),
    pub eei: (f64, State6),
}

impl<M: FreeReturnModel> TangentProblem for GeneralProblem<'_, M> {
    type Ends = GeneralEnds;

    fn size(&self) -> usize {
        4
    }

    fn last(&mut self) -> &mut Option<Evaluated<GeneralEnds>> {
        &mut self.last
    }

    fn evaluate(&self, x: &DVector<f64>) -> Result<Evaluated<GeneralEnds>, EvaluationError> {
        let (v, t_eei, t_tli, gamma) = (x[0], x[1], x[2], x[3]);
        if !(v > 0.0) || !(t_eei > 0.0) || !(t_tli < 0.0) || !(gamma.abs() < 1.5) {
            return Err(EvaluationError::Infeasible("v > 0, t_EEI > 0, t_TLI < 0 and |γ| < 86° are required".into()));
        }
        let g = FlybyGeometry { flight_path_deg: gamma.to_degrees(), ..self.geometry };
        let (x0, dx_dv, dx_dg) = self.model.flyby_state(&g, v).map_err(|e| EvaluationError::Fatal(e.to_string()))?;
        self.propagations.set(self.propagations.get() + 2);
        let fwd = shoot(self.model, &x0, t_eei * DAY_S, &[dx_dv, dx_dg]).map_err(evaluation_error)?;
        let bwd = shoot(self.model, &x0, t_tli * DAY_S, &[dx_dv, dx_dg]).map_err(evaluation_error)?;
        let mut f = DVector::zeros(4);
        let mut j = DMatrix::zeros(4, 4);
        for (row, end, target, time_col) in [(0, &bwd, &self.tli_target, 2), (2, &fwd, &self.eei_target, 1)] {
            let (r, vel) = split(&end.state);
            let r_ep = r - self.model.earth_offset_km(end.t_s).map_err(|e| EvaluationError::Fatal(e.to_string()))?;
            let v_in = self
                .model
                .inertial_velocity_km_s(end.t_s, &end.state)
                .map_err(|e| EvaluationError::Fatal(e.to_string()))?;
            // The addendum's guard: a free return that reaches the Earth in the other sense at
            // either end is another family.
            if Departure::of_angular_momentum_z(r_ep.cross(&v_in).dot(&self.model.orbit_normal()))
                != Departure::Posigrade
            {
                return Err(EvaluationError::Infeasible("an end of the free return is retrograde".into()));
            }
            let c = end_conditions(&r_ep, &vel, self.model.earth_radius_km());
            f[row] = (c.altitude_km - target.altitude_km) / ALTITUDE_SCALE_KM;
            f[row + 1] = c.flight_path_rad - target.flight_path_deg.to_radians();
            let cols = [(0, end.tangents[0]), (3, end.tangents[1]), (time_col, end.derivative * DAY_S)];
            for (col, d) in cols {
                j[(row, col)] = c.d_altitude.dot(&d.transpose()) / ALTITUDE_SCALE_KM;
                j[(row + 1, col)] = c.d_flight_path.dot(&d.transpose());
            }
        }
        Ok(Evaluated { x: x.clone(), f, j, ends: GeneralEnds { tli: (bwd.t_s, bwd.state), eei: (fwd.t_s, fwd.state) } })
    }
}

/// The unknowns of a solved general free return, as the problem scales them.
pub fn unknowns(fr: &FreeReturn) -> DVector<f64> {
    DVector::from_vec(vec![
        fr.flyby_speed_km_s,
        fr.eei.time_from_flyby_s / DAY_S,
        fr.tli.time_from_flyby_s / DAY_S,
        fr.geometry.flight_path_deg.to_radians(),
    ])
}

/// Solves Eqs. (3.21)–(3.22) at one flyby (h, φ, θ) from a guess in the problem's units
/// ([`unknowns`]).
pub(crate) fn solve_general<M: FreeReturnModel>(
    model: &M,
    geometry: &FlybyGeometry,
    tli_target: &EntryTarget,
    eei_target: &EntryTarget,
    guess: &DVector<f64>,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<FreeReturn, FreeReturnError> {
    geometry.validate()?;
    if geometry.passage != Passage::Circumlunar {
        return Err(FreeReturnError::InvalidInput {
            field: "passage",
            reason: "general free returns are circumlunar (§3.7)".into(),
        });
    }
    tli_target.validate("tli_target")?;
    eei_target.validate("eei_target")?;
    let mut problem = GeneralProblem {
        model,
        geometry: *geometry,
        tli_target: *tli_target,
        eei_target: *eei_target,
        last: None,
        propagations: Default::default(),
    };
    let tol = DVector::from_element(4, model.convergence_norm() / 2.0);
    let r = solve(&mut problem, guess, &tol, corrector, control)?;
    if !r.converged() {
        return Err(FreeReturnError::not_converged(&r));
    }
    let (v, t_eei, t_tli) = (r.x[0], r.x[1] * DAY_S, r.x[2] * DAY_S);
    let g = FlybyGeometry { flight_path_deg: r.x[3].to_degrees(), ..*geometry };
    let (x0, _, _) = model.flyby_state(&g, v)?;
    // The corrector's last evaluation is normally the converged point.
    let last = problem.at(&r.x).map_err(|e| FreeReturnError::NotConverged(e.to_string()))?;
    let (tli, eei) = (last.ends.tli, last.ends.eei);
    let t0 = model.flyby_time_s();
    Ok(FreeReturn {
        label: None,
        geometry: g,
        flyby_speed_km_s: v,
        flyby_time_s: t0,
        flyby_state: crate::astro::StateVector::from_slice(x0.as_slice()),
        tli: Endpoint::at(model, t_tli, tli.0, &tli.1)?,
        eei: Endpoint::at(model, t_eei, eei.0, &eei.1)?,
        iterations: r.iterations,
        function_evaluations: r.function_evaluations,
        jacobian_evaluations: r.jacobian_evaluations,
        propagations: problem.propagations.get(),
        residual_norm: r.residuals.norm(),
        totals: super::flyby::SolveTotals::one(r.iterations, problem.propagations.get()),
    })
}

/// Branch-jump bounds on (v km/s, t_EEI d, t_TLI d, γ rad) against the secant prediction.
fn jump_bounds() -> DVector<f64> {
    DVector::from_vec(vec![0.05, 0.5, 0.5, 2f64.to_radians()])
}

/// Continues a general free return along λ ↦ geometry (λ from 0 to 1 in `steps` steps).
pub(crate) fn continue_general<M: FreeReturnModel>(
    model: &M,
    start: &FreeReturn,
    path: impl Fn(f64) -> FlybyGeometry,
    steps: usize,
    tli_target: &EntryTarget,
    eei_target: &EntryTarget,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
    node: impl FnMut(&FreeReturn),
) -> Result<FreeReturn, FreeReturnError> {
    follow_free_return(
        start,
        &path(1.0),
        steps,
        unknowns,
        jump_bounds(),
        |lam, guess| solve_general(model, &path(lam), tli_target, eei_target, guess, corrector, control),
        node,
    )
}

/// Azimuth of the planar posigrade circumlunar flyby (due west).
pub const PLANAR_AZIMUTH_DEG: f64 = 270.0;

/// The general free return at h = 100 km, φ = 0, θ = 270° from the minimum-time 0Ai (§3.7's
/// start; oracle 19, docs/seed-notes.md).
pub fn general_start(
    model: &CrtbpModel,
    tli_target: &EntryTarget,
    eei_target: &EntryTarget,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<FreeReturn, FreeReturnError> {
    let fr_type: FreeReturnType =
        FreeReturnType::new(super::Symmetry::Planar, Passage::Circumlunar, Departure::Posigrade);
    let sym = planar_free_return(model, fr_type, 100.0, eei_target, corrector, control, |_| {})?;
    let guess = DVector::from_vec(vec![
        sym.flyby_speed_km_s,
        sym.eei.time_from_flyby_s / DAY_S,
        -sym.eei.time_from_flyby_s / DAY_S,
        0.0,
    ]);
    let g = FlybyGeometry::planar(100.0, PLANAR_AZIMUTH_DEG, Passage::Circumlunar);
    solve_general(model, &g, tli_target, eei_target, &guess, corrector, control)
}

/// Steps of the general continuation: altitude, then latitude, then azimuth (§3.5.1, §3.7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeneralSteps {
    pub altitude_km: f64,
    pub angle_deg: f64,
}

impl Default for GeneralSteps {
    fn default() -> Self {
        Self { altitude_km: 100.0, angle_deg: 1.0 }
    }
}

/// A general free return at (h, φ, θ) from the request alone: the 0Ai start at 100 km, then
/// altitude, latitude and azimuth continuation (the shorter way round to θ). An unreachable
/// flyby is [`FreeReturnError::Infeasible`] with the last solved member.
pub fn general_free_return(
    model: &CrtbpModel,
    geometry: &FlybyGeometry,
    tli_target: &EntryTarget,
    eei_target: &EntryTarget,
    steps: GeneralSteps,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<FreeReturn, FreeReturnError> {
    geometry.validate()?;
    let start = general_start(model, tli_target, eei_target, corrector, control)?;
    continue_general_to(model, &start, geometry, tli_target, eei_target, steps, corrector, control)
}

/// From a solved general free return to another flyby (h, φ, θ): altitude, latitude, azimuth.
pub fn continue_general_to<M: FreeReturnModel>(
    model: &M,
    start: &FreeReturn,
    geometry: &FlybyGeometry,
    tli_target: &EntryTarget,
    eei_target: &EntryTarget,
    steps: GeneralSteps,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<FreeReturn, FreeReturnError> {
    geometry.validate()?;
    let n = |d: f64, s: f64| (d.abs() / s).ceil() as usize;
    let mut leg = |from: &FreeReturn, path: &dyn Fn(f64) -> FlybyGeometry, steps: usize| {
        continue_general(model, from, path, steps, tli_target, eei_target, corrector, &mut *control, |_| {})
    };
    // A leg that stops is reported at the flyby asked for, not at its own end (which has the
    // other angles still at their start), with the leg named.
    let named = |what: &str, e: FreeReturnError| match e {
        FreeReturnError::Infeasible {
            reached_altitude_km, reached_latitude_deg, reached_azimuth_deg, reason, ..
        } => FreeReturnError::Infeasible {
            altitude_km: geometry.altitude_km,
            latitude_deg: geometry.latitude_deg,
            azimuth_deg: geometry.azimuth_deg,
            reached_altitude_km,
            reached_latitude_deg,
            reached_azimuth_deg,
            reason: format!("the {what} continuation stopped: {reason}"),
        },
        other => other,
    };
    let g0 = start.geometry;
    let dh = geometry.altitude_km - g0.altitude_km;
    let at_h = leg(start, &|l| FlybyGeometry { altitude_km: g0.altitude_km + l * dh, ..g0 }, n(dh, steps.altitude_km))
        .map_err(|e| named("altitude", e))?;
    let g1 = at_h.geometry;
    let dphi = geometry.latitude_deg - g1.latitude_deg;
    let at_phi =
        leg(&at_h, &|l| FlybyGeometry { latitude_deg: g1.latitude_deg + l * dphi, ..g1 }, n(dphi, steps.angle_deg))
            .map_err(|e| named("latitude", e))?;
    let g2 = at_phi.geometry;
    // The shorter way round to θ.
    let dtheta = (geometry.azimuth_deg - g2.azimuth_deg + 180.0).rem_euclid(360.0) - 180.0;
    leg(&at_phi, &|l| FlybyGeometry { azimuth_deg: g2.azimuth_deg + l * dtheta, ..g2 }, n(dtheta, steps.angle_deg))
        .map_err(|e| named("azimuth", e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::free_return::symmetric::default_corrector;

    /// oracle 19 (docs/seed-notes.md) (computed, not printed in the seed): h = 100 km, φ = 0,
    /// θ = 270°, TLI 350 km / 0°, EEI 121 km / −6°: round trip 5.719 d, flyby γ = +0.0966°,
    /// v = 2.56213 km/s.
    #[test]
    fn item_19_general_planar_start() {
        let m = CrtbpModel::default();
        let fr = general_start(
            &m,
            &EntryTarget::SEED_TLI,
            &EntryTarget::APOLLO_EEI,
            &default_corrector(),
            &mut SolveControl::default(),
        )
        .unwrap();
        assert!((fr.round_trip_s() / DAY_S - 5.719).abs() < 1e-3, "{}", fr.round_trip_s() / DAY_S);
        assert!((fr.geometry.flight_path_deg - 0.0966).abs() < 1e-3, "{}", fr.geometry.flight_path_deg);
        assert!((fr.flyby_speed_km_s - 2.56213).abs() < 1e-5, "{}", fr.flyby_speed_km_s);
        assert!((fr.tli.altitude_km - 350.0).abs() < 1e-4 && fr.tli.flight_path_deg.abs() < 1e-6);
        assert!((fr.eei.altitude_km - 121.0).abs() < 1e-4 && (fr.eei.flight_path_deg + 6.0).abs() < 1e-6);
    }

    /// Item 18 (Sec. 3.7, Fig. 3.15): h = 15000 km, φ = 50°, θ = 280° gives a round trip of
    /// 9.45 d (±0.01 d) and flyby γ = −6.78° (±0.01°); an independent solve has v = 1.29172 km/s,
    /// t_EEI = 3.8198 d, t_TLI = −5.6282 d.
    #[test]
    fn item_18_general_example() {
        let m = CrtbpModel::default();
        let g = FlybyGeometry {
            altitude_km: 15_000.0,
            latitude_deg: 50.0,
            azimuth_deg: 280.0,
            flight_path_deg: 0.0,
            passage: Passage::Circumlunar,
        };
        let fr = general_free_return(
            &m,
            &g,
            &EntryTarget::SEED_TLI,
            &EntryTarget::APOLLO_EEI,
            GeneralSteps::default(),
            &default_corrector(),
            &mut SolveControl::default(),
        )
        .unwrap();
        assert!((fr.round_trip_s() / DAY_S - 9.45).abs() < 0.01, "{}", fr.round_trip_s() / DAY_S);
        assert!((fr.geometry.flight_path_deg + 6.78).abs() < 0.01, "{}", fr.geometry.flight_path_deg);
        assert!((fr.flyby_speed_km_s - 1.29172).abs() < 1e-4, "{}", fr.flyby_speed_km_s);
        assert!((fr.eei.time_from_flyby_s / DAY_S - 3.8198).abs() < 1e-3);
        assert!((fr.tli.time_from_flyby_s / DAY_S + 5.6282).abs() < 1e-3);
    }
}

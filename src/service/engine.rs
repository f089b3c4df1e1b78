//! One request → one engine solve. Maps the wire types onto `target::tli` and back.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use lunar_proto as proto;

use crate::astro::ephemeris::{Ephemeris, KernelSet};
use crate::astro::forces::{EphemerisGravity, ZonalHarmonics};
use crate::astro::{Body, EpochTdb, StateVector};
use crate::solve::{CorrectorMethod, CorrectorOptions, IterationReport};
use crate::target::tli::{
    self, CoplanarParkingOrbit, MidcourseProblem, OnboardTliProblem, Predictor, SeedSolveOptions, SeedVariables,
    TliError, TliSolution,
};

use super::config::EngineSection;

/// Why a job did not produce a solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JobError {
    /// The request or its nav state cannot be solved as given (VALIDATION_ERROR).
    #[error("{field}: {reason}")]
    Invalid { field: String, reason: String },
    /// The engine ran and found no answer (EXECUTION_ERROR).
    #[error("{0}")]
    Execution(String),
}

impl From<TliError> for JobError {
    fn from(e: TliError) -> Self {
        match e {
            TliError::InvalidInput { field, reason } => JobError::Invalid { field: field.to_string(), reason },
            other => JobError::Execution(other.to_string()),
        }
    }
}

/// The predictors a worker needs, built once.
pub struct Engine {
    point_mass: Predictor,
    point_mass_j2j4: Predictor,
    corrector_limits: EngineSection,
}

impl Engine {
    pub fn new(ephemeris: Arc<dyn Ephemeris>, limits: &EngineSection) -> Self {
        let g = EphemerisGravity::earth_moon_sun(ephemeris);
        Self {
            point_mass: Predictor::new(g.clone()),
            point_mass_j2j4: Predictor::new(g.with_earth_zonal(ZonalHarmonics::earth_egm96())),
            corrector_limits: limits.clone(),
        }
    }

    /// The ephemeris the config asks for: the embedded DE421 subset unless an SPK is named.
    pub fn load_ephemeris(limits: &EngineSection) -> Result<Arc<dyn Ephemeris>, String> {
        match &limits.spk {
            None => Ok(KernelSet::embedded_de421()),
            Some(spk) => KernelSet::load(spk, limits.pck.as_deref(), limits.frame_kernel.as_deref())
                .map(|k| Arc::new(k) as Arc<dyn Ephemeris>)
                .map_err(|e| format!("{}: {e}", spk.display())),
        }
    }

    fn predictor(&self, model: proto::GravityModel) -> &Predictor {
        match model {
            proto::GravityModel::PointMass => &self.point_mass,
            proto::GravityModel::PointMassJ2J4 => &self.point_mass_j2j4,
        }
    }

    fn corrector(&self, c: proto::Corrector) -> CorrectorOptions {
        CorrectorOptions {
            method: match c {
                proto::Corrector::Broyden => CorrectorMethod::Broyden,
                proto::Corrector::GaussNewton => CorrectorMethod::GaussNewton,
                proto::Corrector::LevenbergMarquardt => CorrectorMethod::LevenbergMarquardt,
                proto::Corrector::Dogleg => CorrectorMethod::Dogleg,
            },
            max_iterations: self.corrector_limits.max_iterations,
            max_evaluations: self.corrector_limits.max_evaluations,
            ..CorrectorOptions::default()
        }
    }

    /// Solves one request. `nav` is the vehicle's latest nav state when the spec needs one.
    pub fn solve(
        &self,
        request: &proto::TargetRequest,
        nav: Option<&proto::NavState>,
        cancel: &AtomicBool,
        report: &mut dyn FnMut(&IterationReport),
    ) -> Result<TliSolution, JobError> {
        match &request.spec {
            proto::TargetSpec::Tli(spec) => {
                let predictor = self.predictor(spec.model);
                let targets = targets(&spec.targets);
                match &spec.departure {
                    proto::TliDeparture::Coplanar { epoch_tdb_s, parking_altitude_km } => {
                        let epoch = epoch(*epoch_tdb_s, "spec.departure.epoch_tdb_s")?;
                        let orbit = CoplanarParkingOrbit::new(epoch, *parking_altitude_km, predictor.ephemeris())?;
                        let options = SeedSolveOptions {
                            corrector: self.corrector(spec.corrector),
                            branch: spec.branch.map(branch),
                            ..SeedSolveOptions::default()
                        };
                        Ok(tli::solve_seed(
                            predictor,
                            &orbit,
                            &targets,
                            SeedVariables::DvGamma,
                            &options,
                            Some(cancel),
                            report,
                        )?)
                    }
                    proto::TliDeparture::FromNavState => {
                        let (t0, state) = earth_centred(nav, predictor.ephemeris())?;
                        let mut problem = OnboardTliProblem::new(predictor, t0, state, targets)?;
                        let guess = tli::onboard_initial_guess(&problem)?;
                        Ok(tli::solve_onboard(
                            &mut problem,
                            guess,
                            &self.corrector(spec.corrector),
                            Some(cancel),
                            report,
                        )?)
                    }
                }
            }
            proto::TargetSpec::Midcourse(spec) => {
                let predictor = self.predictor(spec.model);
                let (t0, state) = earth_centred(nav, predictor.ephemeris())?;
                let mut problem = MidcourseProblem::new(predictor, t0, state, targets(&spec.targets))?;
                Ok(tli::solve_midcourse(&mut problem, &self.corrector(spec.corrector), Some(cancel), report)?)
            }
        }
    }
}

fn targets(t: &proto::PeriluneTargets) -> tli::PeriluneTargets {
    tli::PeriluneTargets { radius_km: t.radius_km, latitude_deg: t.latitude_deg, inclination_deg: t.inclination_deg }
}

fn branch(b: proto::FlybyBranch) -> tli::FlybyBranch {
    match b {
        proto::FlybyBranch::FrontSide => tli::FlybyBranch::FrontSide,
        proto::FlybyBranch::BackSide => tli::FlybyBranch::BackSide,
    }
}

fn epoch(seconds: f64, field: &str) -> Result<EpochTdb, JobError> {
    EpochTdb::from_tdb_seconds(seconds).map_err(|e| JobError::Invalid { field: field.into(), reason: e.to_string() })
}

/// The nav state as the engine takes it: Earth-centred ICRF.
fn earth_centred(nav: Option<&proto::NavState>, eph: &dyn Ephemeris) -> Result<(EpochTdb, StateVector), JobError> {
    let nav = nav.ok_or_else(|| JobError::Invalid {
        field: "vehicle".into(),
        reason: "no nav state has been received for this vehicle".into(),
    })?;
    let t = epoch(nav.epoch_tdb_s, "nav_state.epoch_tdb_s")?;
    let s = StateVector::new(nav.position_km.into(), nav.velocity_km_s.into());
    match nav.frame {
        proto::StateFrame::IcrfEarth => Ok((t, s)),
        proto::StateFrame::IcrfMoon => {
            let moon = eph.state(Body::Moon, Body::Earth, t).map_err(|e| JobError::Execution(e.to_string()))?;
            Ok((t, StateVector::new(s.position_km + moon.position_km, s.velocity_km_s + moon.velocity_km_s)))
        }
    }
}

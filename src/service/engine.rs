//! One request → one engine solve: the wire types converted into the [`Targeter`]'s problems.

use std::sync::Arc;

use lunar_proto as proto;

use crate::astro::ephemeris::{Ephemeris, KernelSet};
use crate::astro::{Body, EpochTdb, StateVector};
use crate::mission::burn::ImpulsiveBurn;
use crate::mission::free_return::ephemeris::tli_burn;
use crate::mission::free_return::{EntryTarget, FlybyGeometry, FreeReturnError, FreeReturnType, Passage};
use crate::mission::tli::PerilunePrediction;
use crate::mission::tli::{
    CoplanarParkingOrbit, FlybyBranch, PeriluneTargets, SeedSolveOptions, SeedVariables, TliError, TliSolution,
};
use crate::solve::{CorrectorMethod, CorrectorOptions, SolveControl, Termination};
use crate::{CoplanarTli, ForceModel, Midcourse, OnboardTli, Targeter};

use super::config::EngineSection;
use super::plan;
use crate::mission::loi::LoiError;

/// Why a job did not produce a solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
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

/// What a solve answers with, whatever its kind: the worker publishes it as a result and a burn.
#[derive(Clone, Debug)]
pub struct Answer {
    pub converged: bool,
    pub termination: Termination,
    pub iterations: usize,
    pub propagations: usize,
    /// What the solver decided that a user should know.
    pub notes: Vec<String>,
    /// The predicted perilune, when the solve targeted one (TLI, mid-course).
    pub perilune: Option<PerilunePrediction>,
    /// The one impulse a v1 `BurnCommand` carries (TLI, mid-course, DE421 free return); `None`
    /// for a plan of several burns (LOI) or without a calendar (a CRTBP free return), which go
    /// out as the plan only, and for a scan.
    pub command: Option<ImpulsiveBurn>,
    /// Every burn, in order (the `BurnPlan`; the index of each is set when it is published).
    pub plan: Vec<proto::PlannedBurn>,
    /// A scan's grid (published as a `ScanGrid`, also when the scan was canceled).
    pub grid: Option<super::scan::GridAnswer>,
    /// A feasibility map's cells (published as a `FeasibilityGrid`, also when canceled).
    pub map: Option<super::feasibility::MapAnswer>,
}

impl Answer {
    /// A converged plan that goes out as the plan only (an LOI, a CRTBP free return's TLI): no
    /// single command, no perilune.
    /// `work` is (iterations, propagations).
    pub(super) fn plan(work: (usize, usize), note: String, plan: Vec<proto::PlannedBurn>) -> Self {
        Self {
            converged: true,
            termination: Termination::Converged,
            iterations: work.0,
            propagations: work.1,
            notes: vec![note],
            perilune: None,
            command: None,
            plan,
            grid: None,
            map: None,
        }
    }

    /// A TLI or mid-course solution: its burn, as the one command and the one-burn plan.
    fn impulse(s: TliSolution, label: &str, time_from_tli_s: Option<f64>) -> Self {
        Self {
            converged: s.converged,
            termination: s.termination,
            iterations: s.iterations,
            propagations: s.propagations,
            notes: s.notes,
            perilune: Some(s.perilune),
            plan: vec![plan::earth_impulse(label, &s.burn, time_from_tli_s)],
            command: Some(s.burn),
            grid: None,
            map: None,
        }
    }
}

impl From<FreeReturnError> for JobError {
    fn from(e: FreeReturnError) -> Self {
        match e {
            FreeReturnError::InvalidInput { field, reason } => {
                JobError::Invalid { field: format!("spec.{field}"), reason }
            }
            other => JobError::Execution(other.to_string()),
        }
    }
}

/// The engine as the workers use it: one [`Targeter`] and the corrector limits of the config.
pub struct Engine {
    targeter: Targeter,
    corrector_limits: EngineSection,
    /// Seed-001 §5.2's 0Ai free return, which every LOI and scan starts from: solved at the
    /// first such request (a tenth of a second), the same value every time after.
    fixed_free_return: std::sync::OnceLock<crate::mission::free_return::FreeReturn>,
}

impl Engine {
    pub fn new(ephemeris: Arc<dyn Ephemeris>, limits: &EngineSection) -> Self {
        Self {
            targeter: Targeter::new(ephemeris),
            corrector_limits: limits.clone(),
            fixed_free_return: std::sync::OnceLock::new(),
        }
    }

    pub(super) fn targeter(&self) -> &Targeter {
        &self.targeter
    }

    /// [`Targeter::fixed_free_return`], solved once.
    pub(super) fn fixed_free_return(&self) -> Result<&crate::mission::free_return::FreeReturn, JobError> {
        if let Some(fr) = self.fixed_free_return.get() {
            return Ok(fr);
        }
        let fr = self.targeter.fixed_free_return()?;
        Ok(self.fixed_free_return.get_or_init(|| fr))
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

    fn corrector(&self, c: proto::Corrector) -> CorrectorOptions {
        CorrectorOptions {
            method: method(c),
            max_iterations: self.corrector_limits.max_iterations,
            max_evaluations: self.corrector_limits.max_evaluations,
            ..CorrectorOptions::default()
        }
    }

    /// The checks a request's solve would make at its start and that need nothing but the
    /// request: a parking orbit that is one, a departure epoch whose whole direct-transfer window
    /// lies inside the ephemeris. Intake runs them, so such a request is rejected with
    /// VALIDATION_ERROR naming the field instead of being accepted and then aborted.
    pub fn check(&self, request: &proto::TargetRequest) -> Result<(), JobError> {
        match &request.spec {
            proto::TargetSpec::FreeReturn(f) => {
                return self.check_flyby_window("spec.flyby_epoch_tdb_s", f.flyby_epoch_tdb_s);
            }
            proto::TargetSpec::Loi(proto::LoiSpec {
                model: proto::LoiModel::De421 { free_return_epoch_tdb_s, .. },
                ..
            }) => return self.check_flyby_window("spec.model.free_return_epoch_tdb_s", *free_return_epoch_tdb_s),
            proto::TargetSpec::De421Scan(s) => {
                return self.check_flyby_window("spec.free_return_epoch_tdb_s", s.free_return_epoch_tdb_s);
            }
            proto::TargetSpec::SteeredLoi(s) => {
                return self.check_flyby_window("spec.free_return_epoch_tdb_s", s.free_return_epoch_tdb_s);
            }
            _ => {}
        }
        let proto::TargetSpec::Tli(spec) = &request.spec else { return Ok(()) };
        let proto::TliDeparture::Coplanar { epoch_tdb_s, parking_altitude_km } = &spec.departure else {
            return Ok(());
        };
        // The wire's coplanar formulation frees (ΔV, γ): at most two perilune targets.
        let targets = perilune_targets(&spec.targets).count();
        if targets > 2 {
            return Err(JobError::Invalid {
                field: "spec.targets".into(),
                reason: format!(
                    "{targets} targets over-determine the coplanar formulation's 2 variables (ΔV, γ): drop one, or \
                     solve from a nav state (4 variables)"
                ),
            });
        }
        const EPOCH_FIELD: &str = "spec.departure.epoch_tdb_s";
        let departure = epoch(*epoch_tdb_s, EPOCH_FIELD)?;
        let eph = self.targeter.ephemeris().as_ref();
        let window_s = SeedSolveOptions::default().max_direct_time_of_flight_s;
        for t in [departure, departure.plus_seconds(window_s)] {
            if let Err(e) = eph.state(Body::Moon, Body::Earth, t) {
                return Err(JobError::Invalid {
                    field: EPOCH_FIELD.into(),
                    reason: format!(
                        "the ephemeris must cover the departure and its {:.0}-day transfer window: {e}",
                        window_s / 86_400.0
                    ),
                });
            }
        }
        match CoplanarParkingOrbit::new(departure, *parking_altitude_km, eph) {
            Ok(_) => Ok(()),
            Err(TliError::InvalidInput { field, reason }) => {
                Err(JobError::Invalid { field: format!("spec.departure.{field}"), reason })
            }
            Err(e) => Err(JobError::Invalid { field: EPOCH_FIELD.into(), reason: e.to_string() }),
        }
    }

    /// A free return's flyby epoch (a DE421 LOI's too) with its whole TLI-to-EEI window (±10
    /// days, seed-001's longest round trips) inside the ephemeris.
    fn check_flyby_window(&self, field: &str, flyby_epoch_tdb_s: f64) -> Result<(), JobError> {
        const WINDOW_S: f64 = 10.0 * 86_400.0;
        let flyby = epoch(flyby_epoch_tdb_s, field)?;
        let eph = self.targeter.ephemeris().as_ref();
        for t in [flyby.plus_seconds(-WINDOW_S), flyby.plus_seconds(WINDOW_S)] {
            if let Err(e) = eph.state(Body::Moon, Body::Earth, t) {
                let reason = format!("the ephemeris must cover the flyby and 10 days either side: {e}");
                return Err(JobError::Invalid { field: field.into(), reason });
            }
        }
        Ok(())
    }

    /// A nav state the engine could start from: its epoch inside the ephemeris, with the
    /// Moon's state there (a Moon-centred state needs it, every solve from it propagates
    /// on from it).
    pub fn check_nav_state(&self, nav: &proto::NavState) -> Result<(), JobError> {
        const FIELD: &str = "epoch_tdb_s";
        let t = epoch(nav.epoch_tdb_s, FIELD)?;
        self.targeter
            .ephemeris()
            .state(Body::Moon, Body::Earth, t)
            .map(|_| ())
            .map_err(|e| JobError::Invalid { field: FIELD.into(), reason: format!("outside the ephemeris: {e}") })
    }

    /// Solves one request. `nav` is the vehicle's latest nav state when the spec needs one.
    pub fn solve(
        &self,
        request: &proto::TargetRequest,
        nav: Option<&proto::NavState>,
        control: &mut SolveControl<'_>,
    ) -> Result<Answer, JobError> {
        let eph = self.targeter.ephemeris().as_ref();
        let tli = match &request.spec {
            proto::TargetSpec::FreeReturn(spec) => return self.free_return(spec, control),
            proto::TargetSpec::Loi(spec) => return self.loi(spec, control),
            proto::TargetSpec::SteeredLoi(spec) => return self.steered_loi(spec, control),
            proto::TargetSpec::CrtbpFreeReturn(spec) => return self.crtbp_free_return(spec, control),
            // A scan reports per cell, not per iteration: the workers call `Engine::scan`.
            proto::TargetSpec::Scan(_) | proto::TargetSpec::De421Scan(_) => {
                return Err(JobError::Execution("a scan is solved by Engine::scan, not Engine::solve".into()));
            }
            proto::TargetSpec::FeasibilityMap(_) => {
                return Err(JobError::Execution(
                    "a map is solved by Engine::feasibility_map, not Engine::solve".into(),
                ));
            }
            proto::TargetSpec::Tli(spec) => match &spec.departure {
                proto::TliDeparture::Coplanar { epoch_tdb_s, parking_altitude_km } => {
                    let problem = CoplanarTli {
                        model: force_model(spec.model),
                        epoch: epoch(*epoch_tdb_s, "spec.departure.epoch_tdb_s")?,
                        parking_altitude_km: *parking_altitude_km,
                        targets: perilune_targets(&spec.targets),
                        variables: SeedVariables::DvGamma,
                        options: SeedSolveOptions {
                            corrector: self.corrector(spec.corrector),
                            branch: spec.branch.map(flyby_branch),
                            ..SeedSolveOptions::default()
                        },
                    };
                    Ok(self.targeter.coplanar_tli(&problem, control)?)
                }
                proto::TliDeparture::FromNavState => {
                    let (nav_epoch, nav_state) = earth_centred(nav, eph)?;
                    let problem = OnboardTli {
                        model: force_model(spec.model),
                        nav_epoch,
                        nav_state,
                        targets: perilune_targets(&spec.targets),
                        corrector: self.corrector(spec.corrector),
                        initial_guess: None,
                    };
                    Ok(self.targeter.onboard_tli(&problem, control)?)
                }
            },
            proto::TargetSpec::Midcourse(spec) => {
                let (epoch, state) = earth_centred(nav, eph)?;
                let problem = Midcourse {
                    model: force_model(spec.model),
                    epoch,
                    state,
                    targets: perilune_targets(&spec.targets),
                    corrector: self.corrector(spec.corrector),
                };
                return Ok(Answer::impulse(self.targeter.midcourse(&problem, control)?, "TCM", None));
            }
        };
        tli.map(|s| Answer::impulse(s, "TLI", Some(0.0)))
    }

    /// A DE421 general free return and its TLI burn. The flyby point is where the geometry is
    /// imposed, not the closest approach: the answer's perilune is the closest approach flown
    /// from the burn, and its note gives both. Every corrector call of its estimate and
    /// continuation reports (telemetry) and honours the cancel flag (cancel, deadline).
    fn free_return(&self, spec: &proto::FreeReturnSpec, control: &mut SolveControl<'_>) -> Result<Answer, JobError> {
        let flyby_epoch = epoch(spec.flyby_epoch_tdb_s, "spec.flyby_epoch_tdb_s")?;
        let geometry = FlybyGeometry {
            altitude_km: spec.flyby.altitude_km,
            latitude_deg: spec.flyby.latitude_deg,
            azimuth_deg: spec.flyby.azimuth_deg,
            flight_path_deg: 0.0,
            passage: Passage::Circumlunar,
        };
        let entry =
            |e: &proto::EntrySpec| EntryTarget { altitude_km: e.altitude_km, flight_path_deg: e.flight_path_angle_deg };
        let (tli, eei) = (entry(&spec.tli), entry(&spec.eei));
        let solved = self.targeter.ephemeris_free_return(flyby_epoch, &geometry, &tli, &eei, control)?;
        let fr = &solved.free_return;
        let burn = tli_burn(&solved.model, fr)?;
        // The closest approach, flown from the burn in the TLI targeter's own DE421 Earth + Moon
        // + Sun model: what a TLI solve from the parking orbit would target.
        let perilune =
            self.targeter.predictor(ForceModel::PointMass).predict(burn.ignition_epoch, &burn.post_burn_state())?;
        let note = format!(
            "DE421 free return: flyby point h {:.3} km, latitude {:.4}°, azimuth {:.4}°, flight-path angle {:.4}° (solved) at \
             {:.3} s TDB (Earth–Moon frame; the closest approach is the perilune: r_p {:.3} km, Moon-ME latitude {:.4}°); \
             TLI {:.3} km at {:.3} s TDB, EEI {:.3} km at {:.3} s TDB, round trip {:.4} d",
            fr.geometry.altitude_km,
            fr.geometry.latitude_deg,
            fr.geometry.azimuth_deg,
            fr.geometry.flight_path_deg,
            spec.flyby_epoch_tdb_s,
            perilune.radius_km,
            perilune.latitude_deg,
            fr.tli.altitude_km,
            fr.tli.time_s,
            fr.eei.altitude_km,
            fr.eei.time_s,
            fr.round_trip_s() / 86_400.0
        );
        Ok(Answer {
            converged: true,
            termination: Termination::Converged,
            iterations: fr.iterations,
            propagations: fr.propagations,
            notes: vec![note],
            perilune: Some(perilune),
            plan: vec![plan::earth_impulse("TLI", &burn, Some(0.0))],
            command: Some(burn),
            grid: None,
            map: None,
        })
    }

    /// A CRTBP free return, symmetric or general, answered with its TLI as a one-burn plan (no
    /// calendar: no epoch, no `BurnCommand`) and no perilune. Every corrector call of its
    /// estimate and continuations is telemetry and honours the cancel flag.
    fn crtbp_free_return(
        &self,
        spec: &proto::CrtbpFreeReturnSpec,
        control: &mut SolveControl<'_>,
    ) -> Result<Answer, JobError> {
        let entry =
            |e: &proto::EntrySpec| EntryTarget { altitude_km: e.altitude_km, flight_path_deg: e.flight_path_angle_deg };
        let eei = entry(&spec.eei);
        let fr = match &spec.flyby {
            proto::CrtbpFlyby::Symmetric { free_return_type, altitude_km, out_of_plane_deg } => {
                let fr_type: FreeReturnType = free_return_type.parse().map_err(|e: FreeReturnError| {
                    JobError::Invalid { field: "spec.flyby.free_return_type".into(), reason: e.to_string() }
                })?;
                self.targeter.symmetric_free_return(fr_type, *altitude_km, *out_of_plane_deg, &eei, control)?
            }
            proto::CrtbpFlyby::General { flyby, tli } => {
                let geometry = FlybyGeometry {
                    altitude_km: flyby.altitude_km,
                    latitude_deg: flyby.latitude_deg,
                    azimuth_deg: flyby.azimuth_deg,
                    flight_path_deg: 0.0,
                    passage: Passage::Circumlunar,
                };
                self.targeter.general_free_return(&geometry, &entry(tli), &eei, control)?
            }
        };
        let model = self.targeter.crtbp();
        let burn = plan::crtbp_tli(model, &fr);
        let totals = fr.totals;
        let note = format!(
            "CRTBP free return{}: flyby h {:.3} km, latitude {:.4}°, azimuth {:.4}°, flight-path angle {:.4}°; TLI {:.3} km \
             at {:.4}°, {:.4} d before the flyby; EEI {:.3} km at {:.4}°, {:.4} d after; round trip {:.4} d; TLI \
             impulse {:.6} km/s (rotating-frame reading; times from TLI, Earth-centred rotating axes: the CRTBP has no \
             calendar); {} corrector calls",
            fr.label.as_deref().map(|l| format!(" {l}")).unwrap_or_default(),
            fr.geometry.altitude_km,
            fr.geometry.latitude_deg,
            fr.geometry.azimuth_deg,
            fr.geometry.flight_path_deg,
            fr.tli.altitude_km,
            fr.tli.flight_path_deg,
            -fr.tli.time_from_flyby_s / 86_400.0,
            fr.eei.altitude_km,
            fr.eei.flight_path_deg,
            fr.eei.time_from_flyby_s / 86_400.0,
            fr.round_trip_s() / 86_400.0,
            fr.tli_impulse_km_s(model),
            totals.corrector_calls,
        );
        Ok(Answer::plan((totals.iterations, totals.propagations), note, vec![burn]))
    }
}

impl From<LoiError> for JobError {
    fn from(e: LoiError) -> Self {
        match e {
            LoiError::InvalidInput { field, reason } => JobError::Invalid { field: format!("spec.{field}"), reason },
            other => JobError::Execution(other.to_string()),
        }
    }
}

// The wire's types into the engine's. Plain functions, not `From`: both sides are other crates'
// types (lunar-proto's and lunar-engine's), so the orphan rule leaves the conversion here.

fn force_model(m: proto::GravityModel) -> ForceModel {
    match m {
        proto::GravityModel::PointMass => ForceModel::PointMass,
        proto::GravityModel::PointMassJ2J4 => ForceModel::PointMassJ2J4,
    }
}

fn perilune_targets(t: &proto::PeriluneTargets) -> PeriluneTargets {
    PeriluneTargets { radius_km: t.radius_km, latitude_deg: t.latitude_deg, inclination_deg: t.inclination_deg }
}

fn flyby_branch(b: proto::FlybyBranch) -> FlybyBranch {
    match b {
        proto::FlybyBranch::FrontSide => FlybyBranch::FrontSide,
        proto::FlybyBranch::BackSide => FlybyBranch::BackSide,
    }
}

fn method(c: proto::Corrector) -> CorrectorMethod {
    match c {
        proto::Corrector::Broyden => CorrectorMethod::Broyden,
        proto::Corrector::GaussNewton => CorrectorMethod::GaussNewton,
        proto::Corrector::LevenbergMarquardt => CorrectorMethod::LevenbergMarquardt,
        proto::Corrector::Dogleg => CorrectorMethod::Dogleg,
    }
}

pub(super) fn epoch(seconds: f64, field: &str) -> Result<EpochTdb, JobError> {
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

#[cfg(test)]
mod tests {
    use crate::astro::constants::de421;

    /// The wire's Table 3.1 names are the engine's, in the engine's order.
    #[test]
    fn protocol_free_return_types_are_the_engines() {
        let engine: Vec<String> =
            crate::mission::free_return::FreeReturnType::all().iter().map(|t| t.to_string()).collect();
        assert_eq!(engine, lunar_proto::FREE_RETURN_TYPES);
    }

    /// The wire's lowest LLO is the engine's.
    #[test]
    fn protocol_llo_floor_is_the_engines() {
        assert_eq!(lunar_proto::validate::MIN_LLO_ALTITUDE_KM, crate::mission::loi::MIN_LLO_ALTITUDE_KM);
    }

    /// The wire's perilune-radius floor is the engine's lunar radius: one number, two crates.
    #[test]
    fn protocol_perilune_floor_is_the_engine_lunar_radius() {
        assert_eq!(lunar_proto::validate::MIN_PERILUNE_RADIUS_KM, de421::MOON_MEAN_RADIUS_KM);
    }
}

//! The front door of the engine: a [`Targeter`] built once from an ephemeris, with one method per
//! targeting problem. The CLI and the daemon go through it; so can a rig that embeds the engine.
//!
//! Every method takes a [`SolveControl`] (a cancel flag and a per-iteration report; `Default`
//! is neither) and returns a typed solution or a typed error. Nothing here reads a clock.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::astro::ephemeris::{Ephemeris, KernelSet};
use crate::astro::forces::{EphemerisGravity, ZonalHarmonics};
use crate::astro::{EpochTdb, StateVector};
use crate::mission::burn::Engine;
use crate::mission::free_return::ephemeris::{DilatedEstimate, EphemerisModel, EstimatePath, ephemeris_free_return};
use crate::mission::free_return::general::{GeneralSteps, general_free_return};
use crate::mission::free_return::symmetric::{default_corrector, symmetric_free_return};
use crate::mission::free_return::{
    CrtbpModel, EntryTarget, FlybyGeometry, FreeReturn, FreeReturnError, FreeReturnType,
};
use crate::mission::loi::atlas::{AtlasKind, DEFAULT_ATLAS_STARTS, LoiAtlas, SearchedLoi, search_loi};
use crate::mission::loi::ephemeris::{
    EphemerisGoal, EphemerisLoi, EphemerisLoiModel, ExtraForces, FiniteLoi, LunarBurns, SteeredLoi,
    convert_to_finite_burns, optimize_ephemeris_loi, optimize_finite_burns,
};
use crate::mission::loi::scan::ScanSetup;
use crate::mission::loi::{
    FreeReturnLimits, LoiError, LoiFreeReturn, LoiLimits, LoiSolveOptions, LunarOrbit, OptimalLoi, TwoBodyEstimate,
    two_body_estimate,
};
use crate::mission::midcourse::{MidcourseProblem, solve_midcourse};
use crate::mission::tli::{
    CoplanarParkingOrbit, OnboardTliProblem, PeriluneTargets, Predictor, SeedSolveOptions, SeedVariables, TliError,
    TliSolution, solve_onboard, solve_onboard_automatic, solve_seed,
};
use crate::solve::{CorrectorOptions, SolveControl};

/// The force model of TLI and mid-course targeting: Earth, Moon and Sun point masses from the
/// ephemeris, optionally with the Earth's J2–J4 (EGM96).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum ForceModel {
    #[default]
    PointMass,
    PointMassJ2J4,
}

/// Seed-000's coplanar TLI: a circular parking orbit in the Moon's plane at a fixed epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoplanarTli {
    pub model: ForceModel,
    pub epoch: EpochTdb,
    pub parking_altitude_km: f64,
    pub targets: PeriluneTargets,
    pub variables: SeedVariables,
    pub options: SeedSolveOptions,
}

impl CoplanarTli {
    /// Seed-000's nominal case: 2000-01-11 12:00 TDB, a 300 km parking orbit, perilune radius
    /// 2605.5 km (1.5 lunar radii) at latitude 3°, variables (ΔV, γ), automatic guess.
    pub fn seed000_nominal() -> Self {
        Self {
            model: ForceModel::PointMass,
            // 2000-01-11 12:00:00 TDB is exactly 10 days past J2000.
            epoch: EpochTdb::J2000.plus_seconds(10.0 * 86_400.0),
            parking_altitude_km: 300.0,
            targets: PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: None },
            variables: SeedVariables::DvGamma,
            options: SeedSolveOptions::default(),
        }
    }
}

/// TLI from a live nav state (any parking orbit, Earth-centred ICRF).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OnboardTli {
    pub model: ForceModel,
    pub nav_epoch: EpochTdb,
    pub nav_state: StateVector,
    pub targets: PeriluneTargets,
    pub corrector: CorrectorOptions,
    /// [ignition delay s, ΔV km/s, pitch deg, yaw deg]; `None` = automatic.
    pub initial_guess: Option<[f64; 4]>,
}

/// A mid-course correction at a coast state (Earth-centred ICRF).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Midcourse {
    pub model: ForceModel,
    pub epoch: EpochTdb,
    pub state: StateVector,
    pub targets: PeriluneTargets,
    pub corrector: CorrectorOptions,
}

/// A DE421 free return and how it was reached.
#[derive(Clone)]
pub struct EphemerisFreeReturn {
    pub free_return: FreeReturn,
    pub estimate: DilatedEstimate,
    pub path: EstimatePath,
    pub model: EphemerisModel,
}

/// A DE421 optimum ([`Targeter::search_ephemeris_loi`]) and the CRTBP optimum it started from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SearchedEphemerisLoi {
    pub optimum: EphemerisLoi,
    pub crtbp: SearchedLoi,
}

/// How [`Targeter::search_loi`] solves one LLO's optimal LOI (seed-001 §5.1–5.4).
#[derive(Clone, Debug, PartialEq)]
pub struct LoiOptions {
    /// The two-body estimate's capture ellipse: its apolune radius (the seed: 10000 km).
    pub capture_apolune_radius_km: f64,
    /// Eq. 5.68's limits (the seed's by default). An atlas holds for the default limits only.
    pub limits: LoiLimits,
    pub solve: LoiSolveOptions,
    /// Start from the embedded atlas where it serves the problem; false: from the two-body
    /// estimate alone, as the seed does.
    pub use_atlas: bool,
    /// How many of the atlas's solved cells nearest the LLO to start from (the cheapest
    /// optimum is kept): 4, the corners of the 10° grid cell around it.
    pub atlas_starts: usize,
}

impl Default for LoiOptions {
    fn default() -> Self {
        Self {
            capture_apolune_radius_km: 10_000.0,
            limits: LoiLimits::default(),
            solve: LoiSolveOptions::default(),
            use_atlas: true,
            atlas_starts: DEFAULT_ATLAS_STARTS,
        }
    }
}

/// The engine, built once: the predictors of each force model over one ephemeris.
pub struct Targeter {
    ephemeris: Arc<dyn Ephemeris>,
    point_mass: Predictor,
    point_mass_j2j4: Predictor,
    crtbp: CrtbpModel,
}

impl Targeter {
    pub fn new(ephemeris: Arc<dyn Ephemeris>) -> Self {
        let gravity = EphemerisGravity::earth_moon_sun(ephemeris.clone());
        Self {
            point_mass: Predictor::new(gravity.clone()),
            point_mass_j2j4: Predictor::new(gravity.with_earth_zonal(ZonalHarmonics::earth_egm96())),
            ephemeris,
            crtbp: CrtbpModel::default(),
        }
    }

    /// Over the DE421 2000–2050 subset compiled into the library.
    pub fn embedded_de421() -> Self {
        Self::new(KernelSet::embedded_de421())
    }

    pub fn ephemeris(&self) -> &Arc<dyn Ephemeris> {
        &self.ephemeris
    }

    /// The perilune predictor of a force model (for problems built by hand).
    pub fn predictor(&self, model: ForceModel) -> &Predictor {
        match model {
            ForceModel::PointMass => &self.point_mass,
            ForceModel::PointMassJ2J4 => &self.point_mass_j2j4,
        }
    }

    /// The CRTBP of seed-001 §2.1 that the free returns use.
    pub fn crtbp(&self) -> &CrtbpModel {
        &self.crtbp
    }

    /// Seed-000's coplanar TLI (Eqs. 17–26).
    pub fn coplanar_tli(&self, p: &CoplanarTli, control: &mut SolveControl<'_>) -> Result<TliSolution, TliError> {
        let predictor = self.predictor(p.model);
        let orbit = CoplanarParkingOrbit::new(p.epoch, p.parking_altitude_km, predictor.ephemeris())?;
        solve_seed(predictor, &orbit, &p.targets, p.variables, &p.options, control)
    }

    /// TLI from a nav state: the automatic guess unless one is given, then the corrector.
    pub fn onboard_tli(&self, p: &OnboardTli, control: &mut SolveControl<'_>) -> Result<TliSolution, TliError> {
        let predictor = self.predictor(p.model);
        let mut problem = OnboardTliProblem::new(predictor, p.nav_epoch, p.nav_state, p.targets.clone())?;
        match p.initial_guess {
            Some(guess) => solve_onboard(&mut problem, guess, &p.corrector, control),
            None => solve_onboard_automatic(&mut problem, &p.corrector, control),
        }
    }

    /// A mid-course correction from zero ΔV.
    pub fn midcourse(&self, p: &Midcourse, control: &mut SolveControl<'_>) -> Result<TliSolution, TliError> {
        let predictor = self.predictor(p.model);
        let mut problem = MidcourseProblem::new(predictor, p.epoch, p.state, p.targets.clone())?;
        solve_midcourse(&mut problem, &p.corrector, control)
    }

    /// A symmetric free return in the CRTBP (seed-001 §3.5, Eqs. 3.18–3.20): the type's planar
    /// member at `altitude_km`, continued to `out_of_plane_deg`. Every corrector call of its
    /// estimate and continuations reports through `control` and stops at its cancel flag.
    pub fn symmetric_free_return(
        &self,
        fr_type: FreeReturnType,
        altitude_km: f64,
        out_of_plane_deg: f64,
        eei: &EntryTarget,
        control: &mut SolveControl<'_>,
    ) -> Result<FreeReturn, FreeReturnError> {
        symmetric_free_return(&self.crtbp, fr_type, altitude_km, out_of_plane_deg, eei, &default_corrector(), control)
    }

    /// A general free return in the CRTBP (§3.7, Eqs. 3.21–3.22) by continuation from the 0Ai.
    pub fn general_free_return(
        &self,
        geometry: &FlybyGeometry,
        tli: &EntryTarget,
        eei: &EntryTarget,
        control: &mut SolveControl<'_>,
    ) -> Result<FreeReturn, FreeReturnError> {
        general_free_return(&self.crtbp, geometry, tli, eei, GeneralSteps::default(), &default_corrector(), control)
    }

    /// A general free return in DE421 Earth + Moon + Sun with the flyby at `flyby_epoch`, from the
    /// dilated CRTBP estimate (§2.1.1), continued in the ephemeris model when that fails. Every
    /// corrector call reports through `control` and stops at its cancel flag (a canceled
    /// continuation ends as infeasible: the caller knows why from its flag).
    pub fn ephemeris_free_return(
        &self,
        flyby_epoch: EpochTdb,
        geometry: &FlybyGeometry,
        tli: &EntryTarget,
        eei: &EntryTarget,
        control: &mut SolveControl<'_>,
    ) -> Result<EphemerisFreeReturn, FreeReturnError> {
        let model = EphemerisModel::new(self.ephemeris.clone(), flyby_epoch)?;
        let (free_return, estimate, path) = ephemeris_free_return(
            &model,
            &self.crtbp,
            geometry,
            tli,
            eei,
            GeneralSteps::default(),
            &default_corrector(),
            control,
        )?;
        Ok(EphemerisFreeReturn { free_return, estimate, path, model })
    }

    /// The fixed free return of seed-001 §5.2: the minimum-time type 0Ai, flyby 100 km, EEI
    /// 121 km at −6° (round trip 5.714 d; reading A1).
    pub fn fixed_free_return(&self) -> Result<FreeReturn, FreeReturnError> {
        let fr_type: FreeReturnType = "0Ai".parse()?;
        self.symmetric_free_return(fr_type, 100.0, 0.0, &EntryTarget::APOLLO_EEI, &mut SolveControl::default())
    }

    /// The two-body three-burn LOI estimate of seed-001 §5.1 (Eqs. 5.1–5.64) from a CRTBP free
    /// return into `llo`, capturing into an ellipse of apolune radius `capture_apolune_radius_km`
    /// (the seed: 10000 km).
    pub fn loi_two_body_estimate(
        &self,
        free_return: &FreeReturn,
        llo: &LunarOrbit,
        capture_apolune_radius_km: f64,
    ) -> Result<TwoBodyEstimate, LoiError> {
        two_body_estimate(&self.crtbp, free_return, llo, capture_apolune_radius_km)
    }

    /// The minimum-ΔV LOI sequence (seed-001 §5.2–5.4) from `free_return` into `llo` with the
    /// seed's limits (1 day on the free return, LOI-1 → LOI-3 within 1 day, perilune ≥ 100 km):
    /// [`Targeter::search_loi`] with [`LoiOptions::default`]. `kind` says whether the free return
    /// stays fixed, is optimised too, or is dropped.
    pub fn optimal_loi(
        &self,
        free_return: &FreeReturn,
        llo: &LunarOrbit,
        kind: LoiFreeReturn,
        control: &mut SolveControl<'_>,
    ) -> Result<OptimalLoi, LoiError> {
        self.search_loi(free_return, llo, kind, &LoiOptions::default(), control).map(|s| s.optimum)
    }

    /// The minimum-ΔV LOI sequence into `llo`, with how it was found and the work of every
    /// attempt: started from the embedded atlas's solved cells near `llo` where an atlas serves
    /// the problem (the fixed or general free return of [`Targeter::fixed_free_return`] with the
    /// default limits), else from the two-body estimate of §5.1 (`options.use_atlas = false`:
    /// always, the seed's own method).
    pub fn search_loi(
        &self,
        free_return: &FreeReturn,
        llo: &LunarOrbit,
        kind: LoiFreeReturn,
        options: &LoiOptions,
        control: &mut SolveControl<'_>,
    ) -> Result<SearchedLoi, LoiError> {
        let setup = ScanSetup {
            model: &self.crtbp,
            free_return,
            altitude_km: llo.altitude_km,
            capture_apolune_radius_km: options.capture_apolune_radius_km,
            kind,
            limits: options.limits,
            options: options.solve.clone(),
        };
        let atlas = AtlasKind::of(kind).and_then(LoiAtlas::embedded).filter(|_| options.use_atlas);
        search_loi(&setup, llo, atlas.map(|a| (a, options.atlas_starts)), control)
    }

    /// The minimum-ΔV impulsive LOI in the DE421 model (seed-001 §6.1) into `llo`, the flyby
    /// pinned at `free_return_epoch` (§6.1.3; the seed's is 2024-12-31 06:00): the CRTBP optimum
    /// from a general free return (§5.4) first, then that optimum carried through the rtn axes
    /// and optimised in the ephemeris model with `forces` beyond the three point masses.
    /// [`Targeter::search_ephemeris_loi`] with the seed's goal and [`LoiOptions::default`].
    pub fn ephemeris_loi(
        &self,
        llo: &LunarOrbit,
        free_return_epoch: EpochTdb,
        forces: ExtraForces,
        control: &mut SolveControl<'_>,
    ) -> Result<EphemerisLoi, LoiError> {
        let (goal, options) = (EphemerisGoal::default(), LoiOptions::default());
        let free_return = self.fixed_free_return()?;
        self.search_ephemeris_loi(&free_return, llo, free_return_epoch, forces, goal, &options, control)
            .map(|s| s.optimum)
    }

    /// [`Targeter::ephemeris_loi`] from `free_return` (the CRTBP free return the general one is
    /// continued from: [`Targeter::fixed_free_return`], which a caller solving many LLOs solves
    /// once), with its goal and options, and the CRTBP start it used.
    ///
    /// The CRTBP start is the seed's (§6.1: the optimum from the two-body estimate) first, and
    /// the atlas's ([`Targeter::search_loi`]) when that CRTBP solve or its DE421 solve fails. Not
    /// the atlas's first: at a coplanar LLO (i = 180°) the CRTBP optimum is a flat valley (LOI-0
    /// and LOI-2 vanish), and the atlas's point in it gives the same impulsive DE421 cost
    /// (857.702 against 857.700 m/s at (0°, 180°)) but other burn times, whose steered finite
    /// burns cost 23 kg more (Fig. 6.18's test); and at (130°, 90°) the DE421 solve from the
    /// atlas's CRTBP optimum stops at a line-search failure (stationarity 1.2e-3).
    #[allow(clippy::too_many_arguments)]
    pub fn search_ephemeris_loi(
        &self,
        free_return: &FreeReturn,
        llo: &LunarOrbit,
        free_return_epoch: EpochTdb,
        forces: ExtraForces,
        goal: EphemerisGoal,
        options: &LoiOptions,
        control: &mut SolveControl<'_>,
    ) -> Result<SearchedEphemerisLoi, LoiError> {
        let model = EphemerisLoiModel::new(self.ephemeris.clone(), free_return_epoch, forces)?;
        let general = LoiFreeReturn::General(FreeReturnLimits::default());
        let from = |options: &LoiOptions, control: &mut SolveControl<'_>| {
            let crtbp = self.search_loi(free_return, llo, general, options, control)?;
            let optimum = optimize_ephemeris_loi(&model, &self.crtbp, &crtbp.optimum, goal, &options.solve, control)?;
            Ok::<_, LoiError>(SearchedEphemerisLoi { optimum, crtbp })
        };
        let seeds = LoiOptions { use_atlas: false, ..options.clone() };
        match from(&seeds, control) {
            Ok(found) => Ok(found),
            Err(e) if !options.use_atlas || control.is_canceled() => Err(e),
            Err(from_estimate) => from(options, control).map_err(|from_atlas| LoiError::NoStartConverged {
                reasons: format!(
                    "from the estimate's CRTBP optimum: {from_estimate}; from the atlas's CRTBP optimum: {from_atlas}"
                ),
            }),
        }
    }

    /// The second half of [`Targeter::ephemeris_loi`]: a CRTBP optimum (from a general free
    /// return, [`Targeter::optimal_loi`]) carried to `free_return_epoch` and optimised in DE421.
    pub fn ephemeris_loi_from_crtbp(
        &self,
        crtbp: &OptimalLoi,
        free_return_epoch: EpochTdb,
        forces: ExtraForces,
        control: &mut SolveControl<'_>,
    ) -> Result<EphemerisLoi, LoiError> {
        let model = EphemerisLoiModel::new(self.ephemeris.clone(), free_return_epoch, forces)?;
        optimize_ephemeris_loi(
            &model,
            &self.crtbp,
            crtbp,
            EphemerisGoal::default(),
            &LoiSolveOptions::default(),
            control,
        )
    }

    /// Each impulse of an ephemeris LOI replaced by a linearly steered finite burn of `engine`
    /// (seed-001 §6.2.1, LOI-3 first), `delivered_mass_kg` left in the LLO, in the model `loi`
    /// was solved in.
    pub fn finite_loi(
        &self,
        loi: &EphemerisLoi,
        engine: Engine,
        delivered_mass_kg: f64,
        control: &mut SolveControl<'_>,
    ) -> Result<FiniteLoi, LoiError> {
        let epoch = EpochTdb::from_tdb_seconds(loi.free_return_epoch_tdb_s)
            .map_err(|e| LoiError::InvalidInput { field: "free_return_epoch_tdb_s", reason: e.to_string() })?;
        let model = EphemerisLoiModel::new(self.ephemeris.clone(), epoch, loi.forces)?;
        convert_to_finite_burns(&model, loi, engine, delivered_mass_kg, control)
    }

    /// The least-propellant linearly steered finite burns into `loi`'s LLO (seed-001 §6.2.2;
    /// [`LunarBurns::One`] is §6.2.5's one-burn insertion), started from `loi` converted as in
    /// [`Targeter::finite_loi`], in the model `loi` was solved in, under Eq. 6.4's default limits.
    pub fn steered_loi(
        &self,
        loi: &EphemerisLoi,
        lunar_burns: LunarBurns,
        engine: Engine,
        delivered_mass_kg: f64,
        control: &mut SolveControl<'_>,
    ) -> Result<SteeredLoi, LoiError> {
        let epoch = EpochTdb::from_tdb_seconds(loi.free_return_epoch_tdb_s)
            .map_err(|e| LoiError::InvalidInput { field: "free_return_epoch_tdb_s", reason: e.to_string() })?;
        let model = EphemerisLoiModel::new(self.ephemeris.clone(), epoch, loi.forces)?;
        let (goal, options) = (EphemerisGoal::default(), LoiSolveOptions::default());
        optimize_finite_burns(&model, loi, lunar_burns, engine, delivered_mass_kg, goal, &options, control)
    }
}

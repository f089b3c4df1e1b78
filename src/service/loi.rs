//! LOI requests (`TargetSpec::Loi`, `TargetSpec::SteeredLoi`): the CRTBP optimum from a general
//! free return, carried into DE421 when asked, its impulses converted to finite burns or its
//! finite burns optimised, answered with the burn plan LOI-0 … LOI-3.

use lunar_proto as proto;

use super::engine::{Answer, Engine, JobError, epoch};
use super::plan;
use crate::LoiOptions;
use crate::astro::forces::SolarRadiationPressure;
use crate::mission::burn::Engine as BurnEngine;
use crate::mission::loi::ephemeris::{EphemerisGoal, EphemerisLoi, ExtraForces, LunarBurns};
use crate::mission::loi::{FreeReturnLimits, LoiFreeReturn, LunarOrbit, OptimalLoi};
use crate::solve::SolveControl;
use crate::solve::nlp::NlpTermination;

/// (iterations, function + derivative evaluations) of one solve.
type Work = (usize, usize);

fn llo(spec: &proto::LloSpec) -> LunarOrbit {
    LunarOrbit {
        altitude_km: spec.altitude_km,
        node_longitude_deg: spec.node_longitude_deg,
        inclination_deg: spec.inclination_deg,
    }
}

fn orbit_text(llo: &LunarOrbit) -> String {
    format!("into ({:.3}°, {:.3}°) at {:.1} km", llo.node_longitude_deg, llo.inclination_deg, llo.altitude_km)
}

fn burn_engine(f: &proto::FiniteBurnSpec) -> BurnEngine {
    BurnEngine { thrust_n: f.thrust_n, specific_impulse_s: f.specific_impulse_s }
}

impl Engine {
    /// The CRTBP optimum into `llo` from a general free return (seed-001 §5.4), from the
    /// atlas's solved cells near `llo` (the estimate where none reaches one), with the work of
    /// every attempt.
    fn crtbp_loi(&self, llo: &LunarOrbit, control: &mut SolveControl<'_>) -> Result<(OptimalLoi, Work), JobError> {
        let free_return = self.fixed_free_return()?;
        let general = LoiFreeReturn::General(FreeReturnLimits::default());
        let s = self.targeter().search_loi(free_return, llo, general, &LoiOptions::default(), control)?;
        let work = (s.work.iterations, s.work.function_evaluations + s.work.derivative_evaluations);
        Ok((s.optimum, work))
    }

    /// The DE421 optimum into `llo` (seed-001 §6.1) with the flyby at `free_return_epoch_tdb_s`
    /// (read from `field`), from the CRTBP optimum [`crate::Targeter::search_ephemeris_loi`]
    /// picks, and the CRTBP optimum with the work of both searches.
    fn de421_loi(
        &self,
        llo: &LunarOrbit,
        (free_return_epoch_tdb_s, field): (f64, &str),
        earth_j2: bool,
        srp: bool,
        control: &mut SolveControl<'_>,
    ) -> Result<(EphemerisLoi, OptimalLoi, Work), JobError> {
        let epoch = epoch(free_return_epoch_tdb_s, field)?;
        let forces = ExtraForces { earth_j2, srp: srp.then(SolarRadiationPressure::seed001_example) };
        let (goal, options) = (EphemerisGoal::default(), LoiOptions::default());
        let free_return = self.fixed_free_return()?;
        let s = self.targeter().search_ephemeris_loi(free_return, llo, epoch, forces, goal, &options, control)?;
        let (o, crtbp) = (s.optimum, s.crtbp);
        let work = (
            crtbp.work.iterations + o.iterations,
            crtbp.work.function_evaluations
                + crtbp.work.derivative_evaluations
                + o.function_evaluations
                + o.derivative_evaluations,
        );
        Ok((o, crtbp.optimum, work))
    }

    /// The minimum-ΔV LOI sequence into the requested LLO (seed-001 §5.4 in the CRTBP, §6.1 in
    /// DE421), answered with the plan LOI-0 … LOI-3 and no perilune. Every NLP iteration (the
    /// CRTBP optimum first, for DE421 then the ephemeris one) is one telemetry message, and the
    /// result's counts are the totals of both solves.
    pub(super) fn loi(&self, spec: &proto::LoiSpec, control: &mut SolveControl<'_>) -> Result<Answer, JobError> {
        let llo = llo(&spec.llo);
        let orbit = orbit_text(&llo);
        let (de421_epoch_s, earth_j2, srp) = match &spec.model {
            proto::LoiModel::Crtbp => {
                let (crtbp, crtbp_work) = self.crtbp_loi(&llo, control)?;
                let note = format!(
                    "CRTBP LOI {orbit}: Σ|ΔV| {:.3} m/s, TLI to LLO epoch {:.4} d, incoming perilune {:.3} km, {}; \
                     times from TLI, Moon-centred rotating axes (the CRTBP has no calendar)",
                    crtbp.total_dv_km_s * 1e3,
                    crtbp.tli_to_llo_epoch_s / 86_400.0,
                    crtbp.incoming_perilune_altitude_km,
                    termination(&crtbp.termination),
                );
                let plan = plan::crtbp_loi(self.targeter().crtbp(), &crtbp)?;
                return Ok(Answer::plan(crtbp_work, note, plan));
            }
            proto::LoiModel::De421 { free_return_epoch_tdb_s, earth_j2, solar_radiation_pressure } => {
                (*free_return_epoch_tdb_s, *earth_j2, *solar_radiation_pressure)
            }
        };
        let field = "spec.model.free_return_epoch_tdb_s";
        let (o, crtbp, work) = self.de421_loi(&llo, (de421_epoch_s, field), earth_j2, srp, control)?;
        let finite = match &spec.finite_burns {
            Some(f) => Some(self.targeter().finite_loi(&o, burn_engine(f), f.delivered_mass_kg, control)?),
            None => None,
        };
        let mut note = format!(
            "DE421 LOI {orbit}: Σ|ΔV| {:.3} m/s (CRTBP start {:.3}), LLO epoch {:.3} s TDB, TLI {:.3} s TDB, flyby \
             {:.3} km, re-flown LLO miss {:.3} km, {}; CRTBP {} + DE421 {} iterations",
            o.total_dv_km_s * 1e3,
            o.crtbp_total_dv_km_s * 1e3,
            o.llo_epoch_tdb_s,
            o.tli.epoch_tdb_s,
            o.flyby_altitude_km,
            o.recheck.forward_llo_miss_km,
            termination(&o.termination),
            crtbp.iterations,
            o.iterations,
        );
        if let Some(f) = &finite {
            note.push_str(&format!(
                "; finite burns: propellant {:.1} kg for {:.1} kg delivered ({:+.3} % over the rocket equation)",
                f.propellant_kg, f.delivered_mass_kg, f.excess_over_rocket_equation_percent
            ));
        }
        Ok(Answer::plan(work, note, plan::ephemeris_loi(&o, finite.as_ref())))
    }

    /// The least-propellant linearly steered LOI (seed-001 §6.2.2–6.2.5): the DE421 optimum as
    /// [`Engine::loi`] finds it, converted to finite burns and optimised, answered with the
    /// plan of finite burns. Telemetry: the CRTBP, DE421 and steered NLPs' iterations in turn;
    /// the result's counts are the totals.
    pub(super) fn steered_loi(
        &self,
        spec: &proto::SteeredLoiSpec,
        control: &mut SolveControl<'_>,
    ) -> Result<Answer, JobError> {
        let llo = llo(&spec.llo);
        let epoch_field = (spec.free_return_epoch_tdb_s, "spec.free_return_epoch_tdb_s");
        let (o, _, (de421_iterations, de421_evaluations)) =
            self.de421_loi(&llo, epoch_field, spec.earth_j2, spec.solar_radiation_pressure, control)?;
        let lunar_burns = match spec.lunar_burns {
            proto::LunarBurnCount::Three => LunarBurns::Three,
            proto::LunarBurnCount::One => LunarBurns::One,
        };
        let (engine, mass_kg) = (burn_engine(&spec.engine), spec.engine.delivered_mass_kg);
        let s = self.targeter().steered_loi(&o, lunar_burns, engine, mass_kg, control)?;
        let note = format!(
            "DE421 steered LOI {} ({} lunar burn{}): propellant {:.1} kg for {:.1} kg delivered (conversion {:.1} kg, \
             rocket equation {:.1} kg for the impulsive {:.3} m/s: {:+.3} %), longest burn {:.1} s, LLO epoch {:.3} \
             s TDB, re-flown LLO miss {:.3} km, {} after {} SQP run{}; ΔV of each burn is its thrust's ∫ T/m û dt",
            orbit_text(&llo),
            lunar_burns.count(),
            if lunar_burns.count() == 1 { "" } else { "s" },
            s.propellant_kg,
            s.delivered_mass_kg,
            s.converted_propellant_kg,
            s.rocket_equation_propellant_kg,
            s.impulsive_total_dv_km_s * 1e3,
            s.excess_over_rocket_equation_percent,
            s.longest_burn_s(),
            s.llo_epoch_tdb_s,
            s.recheck.forward_llo_miss_km,
            termination(&s.termination),
            s.solver_runs,
            if s.solver_runs == 1 { "" } else { "s" },
        );
        let work =
            (de421_iterations + s.iterations, de421_evaluations + s.function_evaluations + s.derivative_evaluations);
        Ok(Answer::plan(work, note, plan::steered_loi(&s)))
    }
}

/// An NLP's ending in a few words: converged, or accepted and why.
fn termination(t: &NlpTermination) -> String {
    match t {
        NlpTermination::Converged => "optimality tolerance met".into(),
        NlpTermination::Acceptable { reason } => {
            format!("acceptable tolerance met where the solver stalled ({reason})")
        }
    }
}

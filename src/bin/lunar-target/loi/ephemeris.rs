//! `loi optimize --model de421`: the CRTBP optimum from a general free return (§5.4), carried
//! into the DE421 model and optimised there (§6.1).

use super::optimize::ProblemArgs;
use anyhow::{Context, Result};
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::forces::SolarRadiationPressure;
use lunar_targeting::mission::loi::ephemeris::{EphemerisLoi, EphemerisLoiModel, ExtraForces, optimize_ephemeris_loi};
use lunar_targeting::mission::loi::{FreeReturnLimits, LoiFreeReturn, LoiSolveOptions, optimize_loi};
use lunar_targeting::solve::nlp::NlpTermination;
use lunar_targeting::{IterationReport, LunarOrbit, SolveControl, Targeter};

pub fn run_optimize(problem: &ProblemArgs, llo: &LunarOrbit, json: bool, progress: bool) -> Result<()> {
    let epoch = EpochTdb::parse(&problem.free_return_epoch).context("--free-return-epoch")?;
    let forces = ExtraForces { earth_j2: problem.j2, srp: problem.srp.then(SolarRadiationPressure::seed001_example) };
    let targeter = Targeter::embedded_de421();
    let model = EphemerisLoiModel::new(targeter.ephemeris().clone(), epoch, forces)?;
    let limits = problem.limits()?;
    let mut report = move |r: &IterationReport| {
        if progress {
            eprintln!(
                "  iteration {:>4}  cost {:>9.3} m/s  violation {:.3e}  step {:.3e}  evaluations {}",
                r.iteration,
                r.objective.unwrap_or(f64::NAN) * 100.0,
                r.residual_norm,
                r.step_norm,
                r.function_evaluations
            );
        }
    };
    let started = std::time::Instant::now();
    let free_return = targeter.fixed_free_return()?;
    let estimate = targeter.loi_two_body_estimate(&free_return, llo, problem.apolune_radius_km)?;
    let options = LoiSolveOptions::default();
    let crtbp = optimize_loi(
        targeter.crtbp(),
        &free_return,
        &estimate,
        LoiFreeReturn::General(FreeReturnLimits::default()),
        limits,
        &options,
        &mut SolveControl::reporting(&mut report),
    )
    .context("the CRTBP optimum the DE421 one starts from")?;
    let crtbp_time_s = started.elapsed().as_secs_f64();
    let o = optimize_ephemeris_loi(
        &model,
        targeter.crtbp(),
        &crtbp,
        limits,
        FreeReturnLimits::default(),
        &options,
        &mut SolveControl::reporting(&mut report),
    )?;
    let ephemeris_time_s = started.elapsed().as_secs_f64() - crtbp_time_s;
    if json {
        let mut v = serde_json::to_value(&o)?;
        v["model"] = "de421".into();
        v["free_return_epoch_iso_tdb"] = epoch.iso_tdb().into();
        v["crtbp_solve_time_s"] = crtbp_time_s.into();
        v["solve_time_s"] = ephemeris_time_s.into();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    print_optimum(&o, epoch, crtbp_time_s, ephemeris_time_s);
    Ok(())
}

fn iso(tdb_s: f64) -> String {
    EpochTdb::from_tdb_seconds(tdb_s).map_or_else(|e| e.to_string(), |t| t.iso_tdb())
}

fn print_optimum(o: &EphemerisLoi, epoch: EpochTdb, crtbp_time_s: f64, ephemeris_time_s: f64) {
    let forces = match (o.forces.earth_j2, o.forces.srp.is_some()) {
        (false, false) => "Earth, Moon, Sun",
        (true, false) => "Earth, Moon, Sun, J2",
        (false, true) => "Earth, Moon, Sun, SRP",
        (true, true) => "Earth, Moon, Sun, J2, SRP",
    };
    println!(
        "optimal LOI, DE421 ({forces}), general free return, flyby at {} → LLO {} km, Ω {}°, i {}°",
        epoch.iso_tdb(),
        o.llo.altitude_km,
        o.llo.node_longitude_deg,
        o.llo.inclination_deg
    );
    println!(
        "  {} after {} iterations ({} evaluations, {} derivative evaluations) in {:.3} s (the CRTBP start: {:.3} s); stationarity {:.1e}",
        match &o.termination {
            NlpTermination::Converged => "converged".to_string(),
            NlpTermination::Acceptable { reason } => format!("accepted ({reason})"),
        },
        o.iterations,
        o.function_evaluations,
        o.derivative_evaluations,
        ephemeris_time_s,
        crtbp_time_s,
        o.stationarity
    );
    println!(
        "  burn   epoch (TDB)                      t from LLO epoch s   ΔV ICRF km/s                      |ΔV| m/s"
    );
    for b in &o.burns {
        println!(
            "  {}  {:<32} {:>14.1}   {:>9.6} {:>9.6} {:>9.6}   {:>9.3}",
            b.label,
            iso(b.epoch_tdb_s),
            b.time_from_llo_epoch_s,
            b.dv_km_s.x,
            b.dv_km_s.y,
            b.dv_km_s.z,
            b.dv_km_s.norm() * 1e3
        );
    }
    println!(
        "  total {:.3} m/s (CRTBP start {:.3} m/s); TLI → LLO epoch {:.2} h; LLO epoch {}; perilune before LOI-1 {:.3} km",
        o.total_dv_km_s * 1e3,
        o.crtbp_total_dv_km_s * 1e3,
        o.tli_to_llo_epoch_s / 3600.0,
        iso(o.llo_epoch_tdb_s),
        o.incoming_perilune_altitude_km
    );
    println!(
        "  free return: flyby h {:.1} km (osculating periapsis {:.1} km), latitude {:.3}°, v ({:.4}, {:.4}, {:.4}) km/s rtn",
        o.flyby_altitude_km,
        o.flyby_periapsis_altitude_km,
        o.flyby_latitude_deg,
        o.flyby_velocity_rtn_km_s.x,
        o.flyby_velocity_rtn_km_s.y,
        o.flyby_velocity_rtn_km_s.z
    );
    for (name, e) in [("TLI", &o.tli), ("EEI", &o.eei)] {
        println!(
            "  {name} {} (h {:.3} km, γ {:.4}°), {:.3} d from the flyby",
            iso(e.epoch_tdb_s),
            e.altitude_km,
            e.flight_path_deg,
            (e.epoch_tdb_s - o.free_return_epoch_tdb_s) / 86_400.0
        );
    }
    println!("  constraint                         value            active  multiplier (km/s per unit)");
    for c in &o.inequalities {
        println!(
            "  {:<32} {:>14.6} {:<3} {:<6}  {:>11.3e}",
            c.name,
            c.value,
            c.unit,
            if c.active { "yes" } else { "" },
            c.multiplier
        );
    }
    let r = &o.recheck;
    println!(
        "  re-checked: start defect {:.1} km; multiple-shooting defect {:.1e} km, {:.1e} km/s; forward from TLI: LLO missed by {:.1e} km, {:.1e} km/s (h {:.4} km, i {:.5}°), EEI h {:.4} km, γ {:.5}°",
        o.start_defect_km,
        o.continuity_defect_km,
        o.continuity_defect_km_s,
        r.forward_llo_miss_km,
        r.forward_llo_miss_km_s,
        r.forward_llo_altitude_km,
        r.forward_llo_inclination_deg,
        r.forward_eei_altitude_km,
        r.forward_eei_flight_path_deg
    );
}

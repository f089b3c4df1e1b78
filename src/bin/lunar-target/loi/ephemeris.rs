//! `loi optimize --model de421`: the CRTBP optimum from a general free return (§5.4), carried
//! into the DE421 model and optimised there (§6.1).

use super::optimize::ProblemArgs;
use anyhow::{Context, Result};
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::forces::SolarRadiationPressure;
use lunar_targeting::mission::burn::FiniteBurn;
use lunar_targeting::mission::burn::{Engine, Steering};
use lunar_targeting::mission::loi::ephemeris::{
    EphemerisGoal, EphemerisLoi, EphemerisLoiModel, ExtraForces, LoiObjective, LunarBurns, SteeredLoi,
    convert_to_finite_burns, fly_forward_ephemeris, optimize_finite_burns,
};
use lunar_targeting::mission::loi::{FreeReturnLimits, LoiFreeReturn, LoiSolveOptions};
use lunar_targeting::solve::nlp::NlpTermination;
use lunar_targeting::{LunarOrbit, SolveControl, Targeter};

pub fn run_optimize(
    problem: &ProblemArgs,
    llo: &LunarOrbit,
    json: bool,
    progress: bool,
    plot_stem: Option<&std::path::Path>,
    steered_burns: Option<LunarBurns>,
) -> Result<()> {
    let epoch = EpochTdb::parse(&problem.free_return_epoch).context("--free-return-epoch")?;
    let forces = ExtraForces { earth_j2: problem.j2, srp: problem.srp.then(SolarRadiationPressure::seed001_example) };
    let targeter = Targeter::embedded_de421();
    let model = EphemerisLoiModel::new(targeter.ephemeris().clone(), epoch, forces)?;
    let limits = problem.limits()?;
    let mut report = super::optimize::iteration_printer(progress);
    let started = std::time::Instant::now();
    let options = LoiSolveOptions::default();
    let found = targeter.search_ephemeris_loi(
        &targeter.fixed_free_return()?,
        llo,
        epoch,
        forces,
        problem.goal(limits),
        &problem.loi_options()?,
        &mut SolveControl::reporting(&mut report),
    )?;
    let solve_time_s = started.elapsed().as_secs_f64();
    let (o, searched) = (found.optimum, found.crtbp);
    let finite = if problem.finite_burns {
        let f = convert_to_finite_burns(&model, &o, Engine::SEED001, 20_000.0, &mut SolveControl::default())?;
        Some(f)
    } else {
        None
    };
    let steered_started = std::time::Instant::now();
    let steered = match steered_burns {
        Some(lunar) => Some(optimize_finite_burns(
            &model,
            &o,
            lunar,
            Engine::SEED001,
            20_000.0,
            problem.goal(limits),
            &options,
            &mut SolveControl::reporting(&mut report),
        )?),
        None => None,
    };
    let steered_time_s = steered_started.elapsed().as_secs_f64();
    if let Some(stem) = plot_stem {
        plot(&model, &o, stem)?;
    }
    if json {
        let mut v = serde_json::to_value(&o)?;
        v["finite_burns"] = serde_json::to_value(&finite)?;
        v["steered_burns"] = serde_json::to_value(&steered)?;
        if steered.is_some() {
            v["steered_solve_time_s"] = steered_time_s.into();
        }
        v["model"] = "de421".into();
        v["free_return_epoch_iso_tdb"] = epoch.iso_tdb().into();
        v["crtbp_start"] = serde_json::to_value(searched.start)?;
        v["crtbp_search"] = serde_json::to_value(searched.work)?;
        // The CRTBP start and the DE421 solve together.
        v["solve_time_s"] = solve_time_s.into();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    print_optimum(&o, epoch, solve_time_s);
    println!("  its CRTBP start {}", super::optimize::describe_search(&searched));
    if let Some(f) = finite {
        println!("  finite burns (35 kN, Isp 320 s, {} kg in the LLO), linear steering, ICRF:", f.delivered_mass_kg);
        println!(
            "  burn   start (TDB)                      duration s  before impulse s  α deg     β deg     α̇ deg/s     β̇ deg/s     mass before → after kg"
        );
        for c in &f.burns {
            print_finite_burn(&c.burn, Some(c.before_impulse_s));
        }
        println!(
            "  propellant {:.1} kg; the rocket equation for {:.3} m/s: {:.1} kg ({:+.3} %)",
            f.propellant_kg,
            o.total_dv_km_s * 1e3,
            f.rocket_equation_propellant_kg,
            f.excess_over_rocket_equation_percent
        );
    }
    if let Some(s) = steered {
        print_steered(&s, steered_time_s);
    }
    Ok(())
}

/// One row of a finite-burn table (`before_impulse_s` for a converted burn).
fn print_finite_burn(b: &FiniteBurn, before_impulse_s: Option<f64>) {
    let Steering::Linear { right_ascension_rad, declination_rad, right_ascension_rate_rad_s, declination_rate_rad_s } =
        b.steering;
    let before = before_impulse_s.map_or(String::new(), |s| format!("{s:>16.3}  "));
    println!(
        "  {}  {:<32} {:>10.3}  {before}{:>8.3}  {:>8.3}  {:>10.3e}  {:>10.3e}  {:.1} → {:.1}",
        b.label,
        b.start_epoch.iso_tdb(),
        b.duration_s,
        right_ascension_rad.to_degrees(),
        declination_rad.to_degrees(),
        right_ascension_rate_rad_s.to_degrees(),
        declination_rate_rad_s.to_degrees(),
        b.mass_before_kg,
        b.mass_after_kg
    );
}

fn print_steered(s: &SteeredLoi, solve_time_s: f64) {
    let which = match s.lunar_burns {
        LunarBurns::Three => "LOI-0 … LOI-3",
        LunarBurns::One => "LOI-0 and one lunar burn (§6.2.5)",
    };
    println!(
        "  optimal steered finite burns ({which}, §6.2.2): {} after {} iterations of the last of {} SQP runs ({} evaluations, {} derivative evaluations in all) in {solve_time_s:.3} s; stationarity {:.1e}",
        match &s.termination {
            NlpTermination::Converged => "converged".to_string(),
            NlpTermination::Acceptable { reason } => format!("accepted ({reason})"),
        },
        s.iterations,
        s.solver_runs,
        s.function_evaluations,
        s.derivative_evaluations,
        s.stationarity
    );
    println!(
        "  burn   start (TDB)                      duration s  α deg     β deg     α̇ deg/s     β̇ deg/s     mass before → after kg"
    );
    for b in &s.burns {
        print_finite_burn(b, None);
    }
    println!(
        "  propellant {:.1} kg (converted {:.1} kg); the rocket equation for the impulsive {:.3} m/s: {:.1} kg ({:+.3} %); longest burn {:.1} s",
        s.propellant_kg,
        s.converted_propellant_kg,
        s.impulsive_total_dv_km_s * 1e3,
        s.rocket_equation_propellant_kg,
        s.excess_over_rocket_equation_percent,
        s.longest_burn_s()
    );
    println!(
        "  perilune before the first lunar burn {:.3} km; on the free return {:.3} d; defect {:.1e} km, {:.1e} km/s; {}",
        s.incoming_perilune_altitude_km,
        s.on_free_return_s / 86_400.0,
        s.continuity_defect_km,
        s.continuity_defect_km_s,
        forward_text(&s.recheck)
    );
}

/// The forward re-flight's reading: "forward from TLI: LLO missed by …, EEI …".
fn forward_text(r: &lunar_targeting::mission::loi::ephemeris::EphemerisRecheck) -> String {
    format!(
        "forward from TLI: LLO missed by {:.1e} km, {:.1e} km/s (h {:.4} km, i {:.5}°), EEI h {:.4} km, γ {:.5}°",
        r.forward_llo_miss_km,
        r.forward_llo_miss_km_s,
        r.forward_llo_altitude_km,
        r.forward_llo_inclination_deg,
        r.forward_eei_altitude_km,
        r.forward_eei_flight_path_deg
    )
}

/// The flight in the rtn axes of each instant: STEM.svg Earth-centred (with the free return's
/// way home), STEM-moon.svg Moon-centred from LOI-0 on.
fn plot(model: &EphemerisLoiModel, o: &EphemerisLoi, stem: &std::path::Path) -> Result<()> {
    use crate::svg::{Series, line_chart};
    use lunar_targeting::astro::frames::rtn_to_icrf;
    use lunar_targeting::picture::Event;
    use lunar_targeting::picture::ephemeris::ephemeris_panels;
    let burns: [(f64, nalgebra::Vector3<f64>); 4] =
        std::array::from_fn(|k| (o.burns[k].epoch_tdb_s, o.burns[k].dv_km_s));
    let step_s = 600.0;
    let flight = fly_forward_ephemeris(model, &o.tli, &burns, o.llo_epoch_tdb_s, Some(step_s))?;
    let ephemeris = model.moon_centred.ephemeris.clone();
    // (Earth-centred, Moon-centred) positions in the rtn axes of the sample's epoch.
    let rotated = |t: f64, x: &nalgebra::Vector3<f64>| -> Result<(nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)> {
        let moon = ephemeris.geocentric_moon_state(EpochTdb::from_tdb_seconds(t)?)?;
        let r = rtn_to_icrf(&moon).transpose();
        Ok((r * x, r * (x - moon.position_km)))
    };
    let (mut earth_view, mut moon_view): (Vec<Series>, Vec<Series>) = (Vec::new(), Vec::new());
    for (t, x, leg) in &flight.samples {
        let (e, m) = rotated(*t, &x.fixed_rows::<3>(0).into_owned())?;
        if earth_view.last().is_none_or(|l| l.label != *leg) {
            earth_view.push(Series { label: (*leg).to_string(), points: Vec::new() });
            if *leg != "free return" {
                moon_view.push(Series { label: (*leg).to_string(), points: Vec::new() });
            }
        }
        if let Some(l) = earth_view.last_mut() {
            l.points.push((e.x, e.y));
        }
        if *leg != "free return" {
            if let Some(l) = moon_view.last_mut() {
                l.points.push((m.x, m.y));
            }
        }
    }
    // The free return home, TLI → EEI with no burn.
    let (_, home) = lunar_targeting::propagate::propagate_state_recorded(
        &model.free_return.dynamics,
        o.tli.epoch_tdb_s,
        &o.tli.state,
        o.eei.epoch_tdb_s,
        &model.free_return.integrator,
        &mut [],
    )?;
    let mut points = Vec::new();
    let mut t = o.tli.epoch_tdb_s;
    while t <= o.eei.epoch_tdb_s {
        if let Some(x) = home.at(t) {
            points.push(rotated(t, &x.fixed_rows::<3>(0).into_owned())?.0);
        }
        t += step_s;
    }
    let points = points.iter().map(|p: &nalgebra::Vector3<f64>| (p.x, p.y)).collect();
    earth_view.insert(0, Series { label: "free return (no LOI)".into(), points });
    let views = [
        (
            super::optimize::with_suffix(stem, ".svg"),
            format!("TLI → LOI in DE421, Earth-centred rtn axes x–y ({:.2} m/s)", o.total_dv_km_s * 1e3),
            earth_view,
        ),
        (
            super::optimize::with_suffix(stem, "-moon.svg"),
            format!("LOI-0 → LLO epoch in DE421, Moon-centred rtn axes x–y ({:.2} m/s)", o.total_dv_km_s * 1e3),
            moon_view,
        ),
    ];
    for (path, title, series) in views {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(&path, line_chart(&title, "x (km)", "y (km)", &series))?;
        eprintln!("wrote {}", path.display());
    }
    // The trajectory panels: TLI to the LLO epoch against the ephemeris Moon, TLI
    // and each burn marked, the zoom around the Moon at LOI-1.
    let samples: Vec<(f64, nalgebra::Vector3<f64>)> =
        flight.samples.iter().map(|(t, x, _)| (*t, x.fixed_rows::<3>(0).into_owned())).collect();
    let mut events = vec![Event { label: "TLI".into(), index: 0, above: false }];
    for (k, b) in o.burns.iter().enumerate() {
        // The first sample at or after the burn.
        let index = samples.iter().position(|(t, _)| *t >= b.epoch_tdb_s).unwrap_or(samples.len() - 1);
        events.push(Event {
            label: format!("{} ({:.1} m/s)", b.label, b.dv_km_s.norm() * 1e3),
            index,
            above: k % 2 == 1,
        });
    }
    let title = format!(
        "LOI from a general free return (DE421), Σ|ΔV| {:.2} m/s, TLI → LLO {:.2} d",
        o.total_dv_km_s * 1e3,
        o.tli_to_llo_epoch_s / 86400.0
    );
    let llo_radius_km = lunar_targeting::astro::constants::de421::MOON_MEAN_RADIUS_KM + o.llo.altitude_km;
    let svg = ephemeris_panels(ephemeris.as_ref(), &title, &samples, &events, 2, llo_radius_km)?;
    let path = super::optimize::with_suffix(stem, "-panels.svg");
    std::fs::write(&path, svg)?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

fn iso(tdb_s: f64) -> String {
    EpochTdb::from_tdb_seconds(tdb_s).map_or_else(|e| e.to_string(), |t| t.iso_tdb())
}

fn print_optimum(o: &EphemerisLoi, epoch: EpochTdb, solve_time_s: f64) {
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
        "  {} after {} iterations ({} evaluations, {} derivative evaluations); {:.3} s with its CRTBP start; stationarity {:.1e}",
        match &o.termination {
            NlpTermination::Converged => "converged".to_string(),
            NlpTermination::Acceptable { reason } => format!("accepted ({reason})"),
        },
        o.iterations,
        o.function_evaluations,
        o.derivative_evaluations,
        solve_time_s,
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
    if o.objective == LoiObjective::DvAndFreeReturnTime {
        let days = (o.burns[0].epoch_tdb_s - o.tli.epoch_tdb_s) / 86_400.0;
        println!(
            "  minimised Eq. 6.23: Σ|Δv| + 1/(days on the free return) = {:.3} + {:.3} = {:.3} km/s ({days:.3} days before LOI-0)",
            o.total_dv_km_s,
            1.0 / days,
            o.total_dv_km_s + 1.0 / days
        );
    }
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
    super::optimize::print_inequalities(&o.inequalities);
    println!(
        "  re-checked: start defect {:.1} km; multiple-shooting defect {:.1e} km, {:.1e} km/s; {}",
        o.start_defect_km,
        o.continuity_defect_km,
        o.continuity_defect_km_s,
        forward_text(&o.recheck)
    );
}

#[derive(clap::Args)]
pub struct EpochsArgs {
    /// First free-return epoch (ISO; a scale suffix, no suffix = UTC).
    #[arg(long, default_value = "2020-01-01T00:00:00 TDB")]
    from: String,
    /// Last free-return epoch.
    #[arg(long, default_value = "2030-01-01T00:00:00 TDB")]
    to: String,
    /// Days between epochs.
    #[arg(long, default_value_t = 5.0)]
    step_days: f64,
    /// LLO longitude of the ascending node Ω (deg).
    #[arg(long, default_value_t = 225.0, allow_negative_numbers = true)]
    node_deg: f64,
    /// LLO inclination i (deg).
    #[arg(long, default_value_t = 120.0, allow_negative_numbers = true)]
    inclination_deg: f64,
    /// Add Earth J2 (Eq. 2.24).
    #[arg(long)]
    j2: bool,
    /// Add solar radiation pressure (Eq. 2.25, the seed's spacecraft).
    #[arg(long)]
    srp: bool,
    /// Output stem: STEM.csv and STEM.svg.
    #[arg(long, default_value = "loi_epochs")]
    out: std::path::PathBuf,
}

pub fn run_epochs(a: EpochsArgs) -> Result<()> {
    let (from, to) = (EpochTdb::parse(&a.from).context("--from")?, EpochTdb::parse(&a.to).context("--to")?);
    anyhow::ensure!(a.step_days.is_finite() && a.step_days > 0.0, "--step-days must be positive");
    anyhow::ensure!(to.tdb_seconds() >= from.tdb_seconds(), "--to is before --from");
    let llo = LunarOrbit { altitude_km: 100.0, node_longitude_deg: a.node_deg, inclination_deg: a.inclination_deg };
    llo.validate()?;
    let targeter = Targeter::embedded_de421();
    let free_return = targeter.fixed_free_return()?;
    let crtbp = targeter.optimal_loi(
        &free_return,
        &llo,
        LoiFreeReturn::General(FreeReturnLimits::default()),
        &mut SolveControl::default(),
    )?;
    let step_s = a.step_days * 86_400.0;
    let count = ((to.tdb_seconds() - from.tdb_seconds()) / step_s).floor() as usize + 1;
    let epochs: Vec<EpochTdb> = (0..count).map(|k| from.plus_seconds(k as f64 * step_s)).collect();
    let forces = ExtraForces { earth_j2: a.j2, srp: a.srp.then(SolarRadiationPressure::seed001_example) };
    let started = std::time::Instant::now();
    let swept = lunar_targeting::mission::loi::ephemeris::epoch_sweep(
        targeter.ephemeris().clone(),
        forces,
        targeter.crtbp(),
        &crtbp,
        &epochs,
        EphemerisGoal::default(),
        &LoiSolveOptions::default(),
        &mut SolveControl::default(),
    );
    let wall_s = started.elapsed().as_secs_f64();
    let mut csv = String::from(
        "free_return_epoch_tdb,total_dv_m_s,earth_moon_distance_km,from_previous_epoch,iterations,failure\n",
    );
    let mut points = Vec::new();
    let mut costs = Vec::new();
    for s in &swept {
        let epoch = EpochTdb::from_tdb_seconds(s.free_return_epoch_tdb_s)?;
        let distance = targeter.ephemeris().geocentric_moon(epoch).map(|r| r.norm()).unwrap_or(f64::NAN);
        match &s.outcome {
            Ok(o) => {
                let dv = o.total_dv_km_s * 1e3;
                costs.push((dv, epoch));
                points.push(((s.free_return_epoch_tdb_s - from.tdb_seconds()) / 86_400.0, dv));
                csv +=
                    &format!("{},{dv:.3},{distance:.1},{},{},\n", epoch.iso_tdb(), s.from_previous_epoch, o.iterations);
            }
            Err(e) => csv += &format!("{},,{distance:.1},,,\"{}\"\n", epoch.iso_tdb(), e.replace('"', "'")),
        }
    }
    let svg = crate::svg::line_chart(
        &format!(
            "optimal LOI ΔV in DE421 against the free-return epoch, LLO ({}°, {}°)",
            a.node_deg, a.inclination_deg
        ),
        &format!("days after {}", from.iso_tdb()),
        "ΔV (m/s)",
        &[crate::svg::Series { label: "DE421 optimum".into(), points }],
    );
    let (csv_path, svg_path) =
        (super::optimize::with_suffix(&a.out, ".csv"), super::optimize::with_suffix(&a.out, ".svg"));
    if let Some(dir) = csv_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&csv_path, csv)?;
    std::fs::write(&svg_path, svg)?;
    println!("{} of {} epochs optimised in {wall_s:.1} s", costs.len(), swept.len());
    if let (Some(lo), Some(hi)) =
        (costs.iter().min_by(|a, b| a.0.total_cmp(&b.0)), costs.iter().max_by(|a, b| a.0.total_cmp(&b.0)))
    {
        let mean = costs.iter().map(|c| c.0).sum::<f64>() / costs.len() as f64;
        println!(
            "  min {:.2} m/s ({}), max {:.2} m/s ({}), mean {mean:.2} m/s",
            lo.0,
            lo.1.iso_tdb(),
            hi.0,
            hi.1.iso_tdb()
        );
    }
    println!("wrote {}\nwrote {}", csv_path.display(), svg_path.display());
    Ok(())
}

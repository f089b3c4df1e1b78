//! `loi optimize` and `loi scan`: the minimum-ΔV LOI sequence (seed-001 §5.2–5.4) for one LLO
//! and over a grid of LLO orientations.

use crate::common::{SteeredBurnsArg, vec_json};
use crate::svg::{Series, heat_map, line_chart};
use anyhow::Result;
use clap::{Args, ValueEnum};
use lunar_targeting::mission::free_return::{CrtbpModel, FreeReturn};
use lunar_targeting::mission::loi::atlas::{LoiAtlas, LoiStart, SearchedLoi};
use lunar_targeting::mission::loi::scan::{ScanSetup, ScanStart, scan};
use lunar_targeting::mission::loi::{
    FreeReturnLimits, LoiFreeReturn, LoiLimits, LoiSolveOptions, OptimalLoi, SymmetricLimits, SymmetricType,
    fly_forward,
};
use lunar_targeting::{IterationReport, LoiOptions, LunarOrbit, SolveControl, Targeter};
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Model {
    /// The circular restricted three-body problem (seed-001 chapter 5).
    Crtbp,
    /// DE421 Earth, Moon and Sun, optionally J2 and SRP (chapter 6.1): starts from the CRTBP
    /// optimum from a general free return.
    De421,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub enum FreeReturnKind {
    /// The minimum-time 0Ai free return, unchanged (§5.2).
    Fixed,
    /// A symmetric type 1 free return (flyby azimuth), flyby free, EEI 121 km at 0° (§5.3).
    #[value(name = "symmetric-1")]
    Symmetric1,
    /// A symmetric type 2 free return (flyby latitude), flyby free (§5.3).
    #[value(name = "symmetric-2")]
    Symmetric2,
    /// Any free return through a far-side flyby within the Apollo TLI/EEI ranges (§5.4).
    General,
    /// No return leg: only the TLI ranges (§5.4's non-free-return comparison).
    None,
}

impl FreeReturnKind {
    pub fn kind(self) -> LoiFreeReturn {
        match self {
            FreeReturnKind::Fixed => LoiFreeReturn::Fixed,
            FreeReturnKind::Symmetric1 => LoiFreeReturn::Symmetric(SymmetricLimits::seed(SymmetricType::Type1)),
            FreeReturnKind::Symmetric2 => LoiFreeReturn::Symmetric(SymmetricLimits::seed(SymmetricType::Type2)),
            FreeReturnKind::General => LoiFreeReturn::General(FreeReturnLimits::default()),
            FreeReturnKind::None => LoiFreeReturn::None(FreeReturnLimits::default()),
        }
    }
    pub fn describe(self) -> &'static str {
        match self {
            FreeReturnKind::Fixed => "fixed free return (0Ai, 100 km)",
            FreeReturnKind::Symmetric1 => "variable symmetric free return, type 1",
            FreeReturnKind::Symmetric2 => "variable symmetric free return, type 2",
            FreeReturnKind::General => "general free return",
            FreeReturnKind::None => "no free return",
        }
    }
}

/// What both commands share.
#[derive(Args)]
pub struct ProblemArgs {
    #[arg(long, value_enum, default_value = "crtbp")]
    model: Model,
    #[arg(long, value_enum, default_value = "fixed")]
    free_return: FreeReturnKind,
    /// LLO altitude (km, at least 100).
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    altitude_km: f64,
    /// Apolune radius of the two-body estimate's capture ellipse (km; §5.1: 10000).
    #[arg(long, default_value_t = 10_000.0, allow_negative_numbers = true)]
    pub apolune_radius_km: f64,
    /// t_MIN: hours on the free return before LOI-0 (§5.2: 24).
    #[arg(long, default_value_t = 24.0, allow_negative_numbers = true)]
    min_free_return_h: f64,
    /// t_MAX: hours from LOI-1 to LOI-3 (§5.2: 24).
    #[arg(long, default_value_t = 24.0, allow_negative_numbers = true)]
    max_loi_span_h: f64,
    /// DE421: the free-return epoch, when the flyby crosses the vertical plane (§6.1.3; ISO,
    /// a scale suffix, no suffix = UTC).
    #[arg(long, default_value = "2024-12-31T06:00:00 TDB")]
    pub free_return_epoch: String,
    /// DE421: add Earth J2 (Eq. 2.24).
    #[arg(long)]
    pub j2: bool,
    /// DE421: add solar radiation pressure, A = 80 m², c_R = 0.9, m = 20000 kg (Eq. 2.25).
    #[arg(long)]
    pub srp: bool,
    /// DE421: the cost; `dv-and-free-return-time` adds one over the days on the free return
    /// before LOI-0 (Eq. 6.23).
    #[arg(long, value_enum, default_value = "dv")]
    pub objective: ObjectiveArg,
    /// DE421: also convert the impulses to finite burns (§6.2.1: 35 kN, Isp 320 s, 20000 kg in
    /// the LLO).
    #[arg(long)]
    pub finite_burns: bool,
    /// Where the CRTBP optimisation starts: the embedded atlas's solved cells near the LLO
    /// (falling back to the estimate), or the two-body estimate alone (§5.1, the seed's way).
    #[arg(long, value_enum, default_value = "atlas")]
    pub start: StartArg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum StartArg {
    Atlas,
    Estimate,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ObjectiveArg {
    /// Σ|Δv| (Eq. 6.1).
    Dv,
    /// Σ|Δv| + t_MIN/(t_R − t_TLI) (Eq. 6.23).
    DvAndFreeReturnTime,
}

impl ProblemArgs {
    /// The DE421 problem's limits and cost.
    pub fn goal(&self, limits: LoiLimits) -> lunar_targeting::mission::loi::ephemeris::EphemerisGoal {
        use lunar_targeting::mission::loi::ephemeris::{EphemerisGoal, LoiObjective};
        let objective = match self.objective {
            ObjectiveArg::Dv => LoiObjective::MinimumDv,
            ObjectiveArg::DvAndFreeReturnTime => LoiObjective::DvAndFreeReturnTime,
        };
        EphemerisGoal { limits, free_return: FreeReturnLimits::default(), objective }
    }

    /// The façade's options for the CRTBP optimum of one LLO.
    pub fn loi_options(&self) -> Result<LoiOptions> {
        Ok(LoiOptions {
            capture_apolune_radius_km: self.apolune_radius_km,
            limits: self.limits()?,
            solve: LoiSolveOptions::default(),
            use_atlas: self.start == StartArg::Atlas,
            ..LoiOptions::default()
        })
    }

    pub fn limits(&self) -> Result<LoiLimits> {
        for (name, v) in [("--min-free-return-h", self.min_free_return_h), ("--max-loi-span-h", self.max_loi_span_h)] {
            anyhow::ensure!(v.is_finite() && v > 0.0, "{name} must be a positive number of hours, got {v}");
        }
        Ok(LoiLimits {
            min_free_return_s: self.min_free_return_h * 3600.0,
            max_loi1_to_loi3_s: self.max_loi_span_h * 3600.0,
            ..LoiLimits::default()
        })
    }
}

#[derive(Args)]
pub struct OptimizeArgs {
    #[command(flatten)]
    problem: ProblemArgs,
    /// LLO longitude of the ascending node Ω (deg, Earth–Moon plane; Eq. 5.41).
    #[arg(long, default_value_t = 225.0, allow_negative_numbers = true)]
    node_deg: f64,
    /// LLO inclination i to the Earth–Moon plane (deg; retrograde above 90).
    #[arg(long, default_value_t = 120.0, allow_negative_numbers = true)]
    inclination_deg: f64,
    #[arg(long)]
    json: bool,
    /// Write the flight as STEM.svg (Earth–Moon view) and STEM-moon.svg (Moon-centred view).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Print each iteration (cost, constraint violation, step) to stderr.
    #[arg(long)]
    progress: bool,
    /// DE421: then optimise linearly steered finite burns for the least propellant (§6.2.2),
    /// starting from the conversion of --finite-burns; `one` removes LOI-1 and LOI-2 (§6.2.5).
    #[arg(long, value_enum)]
    steered_burns: Option<SteeredBurnsArg>,
}

pub fn run_optimize(a: OptimizeArgs) -> Result<()> {
    let llo = LunarOrbit {
        altitude_km: a.problem.altitude_km,
        node_longitude_deg: a.node_deg,
        inclination_deg: a.inclination_deg,
    };
    llo.validate()?;
    if let Model::De421 = a.problem.model {
        anyhow::ensure!(
            a.problem.free_return == FreeReturnKind::General,
            "the DE421 LOI optimises the free return too (§6.1): use --free-return general"
        );
        let steered = a.steered_burns.map(SteeredBurnsArg::lunar_burns);
        return super::ephemeris::run_optimize(&a.problem, &llo, a.json, a.progress, a.plot.as_deref(), steered);
    }
    anyhow::ensure!(a.steered_burns.is_none(), "--steered-burns is a DE421 option (§6.2): add --model de421");
    let targeter = Targeter::embedded_de421();
    let free_return = targeter.fixed_free_return()?;
    let mut report = iteration_printer(a.progress);
    let started = std::time::Instant::now();
    let searched = targeter.search_loi(
        &free_return,
        &llo,
        a.problem.free_return.kind(),
        &a.problem.loi_options()?,
        &mut SolveControl::reporting(&mut report),
    )?;
    let o = &searched.optimum;
    let solve_time_s = started.elapsed().as_secs_f64();
    let omega = targeter.crtbp().crtbp.omega_rad_s();
    if let Some(stem) = &a.plot {
        plot(targeter.crtbp(), &free_return, o, stem)?;
    }
    if a.json {
        let mut v = optimum_json(o, omega, a.problem.free_return, solve_time_s);
        v["start"] = serde_json::to_value(searched.start)?;
        v["search"] = serde_json::to_value(searched.work)?;
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "optimal LOI, CRTBP, {} → LLO {} km, Ω {}°, i {}°",
        a.problem.free_return.describe(),
        llo.altitude_km,
        llo.node_longitude_deg,
        llo.inclination_deg
    );
    println!(
        "  {} after {} iterations ({} evaluations, {} derivative evaluations) in {:.3} s; stationarity {:.1e}",
        match &o.termination {
            lunar_targeting::solve::nlp::NlpTermination::Converged => "converged".to_string(),
            lunar_targeting::solve::nlp::NlpTermination::Acceptable { reason } => format!("accepted ({reason})"),
        },
        o.iterations,
        o.function_evaluations,
        o.derivative_evaluations,
        solve_time_s,
        o.stationarity
    );
    println!("  started {}", describe_search(&searched));
    println!(
        "  burn   t from LLO epoch s   ΔV rotating axes km/s             ΔV inertial axes km/s (at LLO epoch)   |ΔV| m/s"
    );
    for b in &o.plan.burns {
        let i = b.dv_inertial_km_s(omega);
        println!(
            "  {}  {:>14.1}   {:>9.6} {:>9.6} {:>9.6}   {:>9.6} {:>9.6} {:>9.6}   {:>9.2}",
            b.label,
            b.time_from_llo_epoch_s,
            b.dv_km_s.x,
            b.dv_km_s.y,
            b.dv_km_s.z,
            i.x,
            i.y,
            i.z,
            b.dv_km_s.norm() * 1e3
        );
    }
    println!(
        "  total {:.2} m/s; TLI → LOI-0 {:.2} h; TLI → LLO epoch {:.2} h; perilune before LOI-1 {:.3} km",
        o.total_dv_km_s * 1e3,
        o.plan.tli_to_loi0_s / 3600.0,
        o.tli_to_llo_epoch_s / 3600.0,
        o.incoming_perilune_altitude_km
    );
    if let Some(f) = &o.free_return {
        if let Some(phi) = f.symmetric_angle_deg {
            println!("  symmetric free return: φ (type 1 azimuth north of west, type 2 latitude) {phi:.3}°");
        }
        println!(
            "  free return: flyby h {:.1} km, latitude {:.3}°, v ({:.4}, {:.4}, {:.4}) km/s rotating; TLI {:.1} s from flyby (h {:.3} km, γ {:.4}°){}",
            f.flyby_altitude_km,
            f.flyby_latitude_deg,
            f.flyby_velocity_km_s.x,
            f.flyby_velocity_km_s.y,
            f.flyby_velocity_km_s.z,
            f.tli_from_flyby_s,
            f.tli_altitude_km,
            f.tli_flight_path_deg,
            match (f.eei_from_flyby_s, f.eei_altitude_km, f.eei_flight_path_deg) {
                (Some(t), Some(h), Some(g)) => format!("; EEI {t:.1} s (h {h:.3} km, γ {g:.4}°)"),
                _ => String::new(),
            }
        );
    }
    print_inequalities(&o.inequalities);
    println!(
        "  re-checked: multiple-shooting defect {:.1e} km, {:.1e} km/s; single shooting (Eq. 5.67) {:.1e} km, {:.1e} km/s; forward from TLI misses the LLO by {:.1e} km, {:.1e} km/s",
        o.continuity_defect_km,
        o.continuity_defect_km_s,
        o.recheck.single_shooting_mismatch_km,
        o.recheck.single_shooting_mismatch_km_s,
        o.recheck.forward_llo_miss_km,
        o.recheck.forward_llo_miss_km_s
    );
    if let Some(stem) = &a.plot {
        println!("wrote {} and {}", with_suffix(stem, ".svg").display(), with_suffix(stem, "-moon.svg").display());
    }
    Ok(())
}

fn optimum_json(o: &OptimalLoi, omega: f64, kind: FreeReturnKind, solve_time_s: f64) -> serde_json::Value {
    let burns: Vec<_> = o
        .plan
        .burns
        .iter()
        .map(|b| {
            json!({
                "label": b.label,
                "time_from_llo_epoch_s": b.time_from_llo_epoch_s,
                "position_moon_km": vec_json(&b.position_km),
                "dv_rotating_km_s": vec_json(&b.dv_km_s),
                "dv_inertial_at_llo_epoch_km_s": vec_json(&b.dv_inertial_km_s(omega)),
                "dv_magnitude_km_s": b.dv_km_s.norm(),
            })
        })
        .collect();
    json!({
        "model": "crtbp",
        "free_return_kind": kind.to_possible_value().map(|v| v.get_name().to_string()),
        "llo": o.plan.llo,
        "burns": burns,
        "total_dv_km_s": o.total_dv_km_s,
        "tli_to_loi0_s": o.plan.tli_to_loi0_s,
        "tli_to_llo_epoch_s": o.tli_to_llo_epoch_s,
        "incoming_perilune_altitude_km": o.incoming_perilune_altitude_km,
        "free_return": o.free_return,
        "inequalities": o.inequalities,
        "continuity_defect_km": o.continuity_defect_km,
        "continuity_defect_km_s": o.continuity_defect_km_s,
        "recheck": o.recheck,
        "termination": o.termination,
        "stationarity": o.stationarity,
        "iterations": o.iterations,
        "function_evaluations": o.function_evaluations,
        "derivative_evaluations": o.derivative_evaluations,
        "solve_time_s": solve_time_s,
    })
}

/// Where a single-LLO optimum started, and the work of every attempt: "from …; search: …".
pub fn describe_search(s: &SearchedLoi) -> String {
    let start = match s.start {
        LoiStart::Atlas { node_longitude_deg, inclination_deg } => {
            format!("from the atlas's optimum at ({node_longitude_deg}°, {inclination_deg}°)")
        }
        LoiStart::Estimate => "from the two-body estimate".to_string(),
    };
    format!(
        "{start}; search: {} solve{}, {} iterations, {} evaluations, {} derivative evaluations in all",
        s.work.attempts,
        if s.work.attempts == 1 { "" } else { "s" },
        s.work.iterations,
        s.work.function_evaluations,
        s.work.derivative_evaluations
    )
}

/// The constraint table of an optimum.
pub fn print_inequalities(inequalities: &[lunar_targeting::mission::loi::InequalityReport]) {
    println!("  constraint                         value            active  multiplier (km/s per unit)");
    for c in inequalities {
        println!(
            "  {:<32} {:>14.6} {:<3} {:<6}  {:>11.3e}",
            c.name,
            c.value,
            c.unit,
            if c.active { "yes" } else { "" },
            c.multiplier
        );
    }
}

/// `--progress`: each SQP iteration on stderr (the cost is in the solver's 0.1 km/s units).
pub fn iteration_printer(progress: bool) -> impl FnMut(&IterationReport) {
    move |r: &IterationReport| {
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
    }
}

pub fn with_suffix(stem: &Path, suffix: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// The flight from TLI to the LLO epoch in the trajectory panels: rotating frame,
/// inertial axes (the rotating ones at LOI-1), and around the Moon; TLI and each burn marked.
fn plot_panels(model: &CrtbpModel, o: &OptimalLoi, path: &Path) -> Result<()> {
    use lunar_targeting::picture::{EarthMoonPath, Event, earth_moon_panels};
    let flight = fly_forward(model, &o.tli_state, &o.plan, Some(60.0))?;
    let c = &model.crtbp;
    let d = c.distance_km;
    let mu = c.gm_moon_km3_s2 / (c.gm_earth_km3_s2 + c.gm_moon_km3_s2);
    let rotating: Vec<[f64; 2]> =
        flight.samples.iter().map(|(_, s, _)| [s.position_km.x + mu * d, s.position_km.y]).collect();
    // A leg's first sample is just after its burn.
    let starts: Vec<usize> =
        (1..flight.samples.len()).filter(|&i| flight.samples[i].2 != flight.samples[i - 1].2).collect();
    anyhow::ensure!(starts.len() == 4, "the flight has {} burns, not LOI-0 … LOI-3", starts.len());
    let t_loi1 = flight.samples[starts[1]].0;
    let inertial: Vec<[f64; 2]> = flight
        .samples
        .iter()
        .zip(&rotating)
        .map(|((t, _, _), r)| {
            let (sin, cos) = (c.omega_rad_s() * (t - t_loi1)).sin_cos();
            [r[0] * cos - r[1] * sin, r[0] * sin + r[1] * cos]
        })
        .collect();
    let mut events = vec![Event { label: "TLI".into(), index: 0, above: false }];
    for (k, &i) in starts.iter().enumerate() {
        let b = &o.plan.burns[k];
        events.push(Event {
            label: format!("{} ({:.1} m/s)", b.label, b.dv_km_s.norm() * 1e3),
            index: i,
            above: k % 2 == 1,
        });
    }
    let title = format!(
        "LOI from the free return (CRTBP), Σ|ΔV| {:.2} m/s, TLI → LLO {:.2} d",
        o.total_dv_km_s * 1e3,
        flight.samples.last().map_or(0.0, |s| s.0) / 86400.0
    );
    let picture = EarthMoonPath {
        // The CRTBP Moon stands still in the rotating frame: Moon-centred is Earth-centred.
        moon_centred: rotating.clone(),
        rotating,
        inertial,
        inertial_title: "Earth-centred inertial (rotating axes at LOI-1)",
        moon_distance_km: d,
        earth_radius_km: model.earth_radius_km,
        moon_radius_km: model.moon_radius_km,
    };
    let llo_radius_km = model.moon_radius_km + o.plan.llo.altitude_km;
    std::fs::write(path, earth_moon_panels(&title, picture, &events, 2, llo_radius_km))?;
    Ok(())
}

/// The flight in the rotating frame: x–y, Earth–Moon view and Moon-centred view, and the
/// trajectory panels (STEM-panels.svg).
fn plot(model: &CrtbpModel, free_return: &FreeReturn, o: &OptimalLoi, stem: &Path) -> Result<()> {
    let flight = fly_forward(model, &o.tli_state, &o.plan, Some(600.0))?;
    let moon = model.crtbp.moon_position_km();
    let mut legs: Vec<Series> = Vec::new();
    for (_, s, leg) in &flight.samples {
        if legs.last().is_none_or(|l| l.label != *leg) {
            legs.push(Series { label: (*leg).to_string(), points: Vec::new() });
        }
        if let Some(l) = legs.last_mut() {
            l.points.push((s.position_km.x, s.position_km.y));
        }
    }
    // The free return the LOI left (the fixed one, or the optimised one from its TLI state).
    let round_trip_s = match &o.free_return {
        Some(f) => f.eei_from_flyby_s.map(|e| e - f.tli_from_flyby_s),
        None => Some(free_return.round_trip_s()),
    };
    let mut views = vec![(
        with_suffix(stem, ".svg"),
        legs.iter().map(|l| Series { label: l.label.clone(), points: l.points.clone() }).collect::<Vec<_>>(),
        false,
    )];
    if let Some(t) = round_trip_s {
        let (_, traj) = lunar_targeting::propagate::propagate_state_recorded(
            &model.crtbp,
            0.0,
            &o.tli_state,
            t,
            &model.integrator,
            &mut [],
        )?;
        let points =
            (0..=(t / 600.0) as usize).filter_map(|k| traj.at(k as f64 * 600.0)).map(|y| (y[0], y[1])).collect();
        views[0].1.insert(0, Series { label: "free return".into(), points });
    }
    let near_moon: Vec<Series> = legs
        .iter()
        .skip(1)
        .map(|l| Series {
            label: l.label.clone(),
            points: l.points.iter().map(|(x, y)| (x - moon.x, y - moon.y)).collect(),
        })
        .collect();
    views.push((with_suffix(stem, "-moon.svg"), near_moon, true));
    for (path, series, moon_view) in views {
        let title = if moon_view {
            format!("LOI from LOI-0 to the LLO epoch, Moon-centred, rotating x–y ({:.2} m/s)", o.total_dv_km_s * 1e3)
        } else {
            format!("TLI → LOI in the CRTBP, barycentric rotating x–y ({:.2} m/s)", o.total_dv_km_s * 1e3)
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(&path, line_chart(&title, "x (km)", "y (km)", &series))?;
    }
    plot_panels(model, o, &with_suffix(stem, "-panels.svg"))
}

#[derive(Args)]
pub struct ScanArgs {
    #[command(flatten)]
    problem: ProblemArgs,
    /// Grid step in Ω and i (deg).
    #[arg(long, default_value_t = 10.0)]
    step_deg: f64,
    /// Lowest inclination (deg); the seed's grid is 90–180 (retrograde LLOs).
    #[arg(long, default_value_t = 90.0)]
    inclination_min_deg: f64,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    workers: Option<usize>,
    /// Output stem: STEM.csv and STEM.svg.
    #[arg(long, default_value = "loi_scan")]
    out: PathBuf,
    /// No progress bar on stderr.
    #[arg(long)]
    quiet: bool,
    /// DE421: optimise linearly steered finite burns (LOI-0 … LOI-3, §6.2.2) from each cell's
    /// optimum, on the workers: STEM-steered.svg maps the propellant (Fig. 6.18).
    #[arg(long)]
    steered_burns: bool,
    /// CRTBP: also write every solved cell's optimum as a warm start to FILE, the atlas single
    /// LLO requests start from (engine/data/loi_atlas_<kind>.csv is this file for the 10° grid).
    #[arg(long, value_name = "FILE")]
    atlas: Option<PathBuf>,
}

pub fn run_scan(a: ScanArgs) -> Result<()> {
    let de421 = matches!(a.problem.model, Model::De421);
    anyhow::ensure!(!a.steered_burns || de421, "--steered-burns is a DE421 option (§6.2): add --model de421");
    anyhow::ensure!(
        !de421 || a.problem.free_return == FreeReturnKind::General,
        "the DE421 scan starts from CRTBP optima from a general free return (§6.1): use --free-return general"
    );
    anyhow::ensure!(a.step_deg > 0.0 && a.step_deg <= 90.0, "--step-deg must be in (0, 90]");
    anyhow::ensure!((0.0..=180.0).contains(&a.inclination_min_deg), "--inclination-min-deg must be in [0, 180]");
    let targeter = Targeter::embedded_de421();
    let free_return = targeter.fixed_free_return()?;
    // Ω over [0°, 360°], as the seed's 370-case grid (360° repeats 0°: a check of the scan).
    let nodes: Vec<f64> = (0..)
        .map(|k| k as f64 * a.step_deg)
        .take_while(|o| *o <= 360.0 + 1e-9)
        .map(|o: f64| o.min(359.999_999))
        .collect();
    let inclinations: Vec<f64> =
        (0..).map(|k| a.inclination_min_deg + k as f64 * a.step_deg).take_while(|i| *i <= 180.0 + 1e-9).collect();
    let setup = ScanSetup {
        model: targeter.crtbp(),
        free_return: &free_return,
        altitude_km: a.problem.altitude_km,
        capture_apolune_radius_km: a.problem.apolune_radius_km,
        kind: a.problem.free_return.kind(),
        limits: a.problem.limits()?,
        options: LoiSolveOptions::default(),
    };
    LunarOrbit { altitude_km: a.problem.altitude_km, node_longitude_deg: 0.0, inclination_deg: 90.0 }.validate()?;
    let workers = a.workers.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let started = std::time::Instant::now();
    let quiet = a.quiet;
    let progress = move |done: usize, total: usize| {
        if !quiet {
            let width = 40;
            let filled = done * width / total.max(1);
            eprint!("\r  [{}{}] {done}/{total} LLOs", "#".repeat(filled), " ".repeat(width - filled));
            if done == total {
                eprintln!();
            }
        }
    };
    anyhow::ensure!(a.atlas.is_none() || !de421, "--atlas writes CRTBP optima: drop --model de421");
    let result = scan(&setup, &nodes, &inclinations, workers, None, &progress);
    let wall_s = started.elapsed().as_secs_f64();
    if let Some(path) = &a.atlas {
        let atlas = LoiAtlas::from_scan(&setup, &result)?;
        std::fs::write(path, atlas.to_text())?;
        println!("wrote {} ({} solved cells as warm starts)", path.display(), atlas.cells.len());
    }
    if de421 {
        let out = super::ephemeris_scan::ScanOutput {
            stem: &a.out,
            workers,
            quiet,
            crtbp_wall_s: wall_s,
            steered_burns: a.steered_burns,
        };
        return super::ephemeris_scan::run_scan(&a.problem, &result, out, &progress);
    }
    let mut csv = String::from("node_longitude_deg,inclination_deg,total_dv_m_s,start,iterations,failure\n");
    let mut grid: Vec<Vec<Option<f64>>> = vec![vec![None; nodes.len()]; inclinations.len()];
    let (mut solved, mut from_column, mut from_row) = (0, 0, 0);
    for (k, column) in result.cells.iter().enumerate() {
        for (j, cell) in column.iter().enumerate() {
            let (o, i) = (cell.llo.node_longitude_deg, cell.llo.inclination_deg);
            match &cell.outcome {
                Ok((opt, start)) => {
                    solved += 1;
                    from_column += usize::from(matches!(start, ScanStart::Neighbour | ScanStart::InclinationNeighbour));
                    from_row += usize::from(*start == ScanStart::NodeNeighbour);
                    grid[j][k] = Some(opt.total_dv_km_s * 1e3);
                    csv += &format!("{o},{i},{:.3},{start:?},{},\n", opt.total_dv_km_s * 1e3, opt.iterations);
                }
                Err(e) => csv += &format!("{o},{i},,,,\"{}\"\n", e.replace('"', "'")),
            }
        }
    }
    let svg = heat_map(
        &format!("optimal LOI ΔV (m/s), CRTBP, {}, LLO {} km", a.problem.free_return.describe(), a.problem.altitude_km),
        "LLO node longitude Ω (deg)",
        "LLO inclination i (deg)",
        &nodes,
        &inclinations,
        &grid,
        false,
    );
    let (csv_path, svg_path) = (with_suffix(&a.out, ".csv"), with_suffix(&a.out, ".svg"));
    if let Some(dir) = csv_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&csv_path, csv)?;
    std::fs::write(&svg_path, svg)?;
    let cells = nodes.len() * inclinations.len();
    println!(
        "{solved} of {cells} LLOs optimised ({from_column} best from a neighbouring inclination's optimum, {from_row} from a neighbouring Ω's) in {wall_s:.1} s on {workers} workers"
    );
    if let Some(((lo, min), (hi, max))) = result.extremes() {
        println!(
            "  min {:.1} m/s at (Ω, i) = ({}°, {}°); max {:.1} m/s at ({}°, {}°)",
            min * 1e3,
            lo.node_longitude_deg.round(),
            lo.inclination_deg,
            max * 1e3,
            hi.node_longitude_deg.round(),
            hi.inclination_deg
        );
    }
    println!("wrote {}\nwrote {}", csv_path.display(), svg_path.display());
    Ok(())
}

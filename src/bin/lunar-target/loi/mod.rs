//! `loi`: lunar-orbit insertion from a free return (seed-001 chapter 5): the two-body
//! three-burn estimate of §5.1 and its patch mismatch in the CRTBP (`estimate`, `map`), and the
//! optimal sequence from a fixed, general or no free return (`optimize`, `scan`).

mod ephemeris;
mod ephemeris_scan;
mod optimize;
mod robustness;

use crate::common::vec_json;
use crate::svg::heat_map;
use anyhow::Result;
use clap::{Args, Subcommand};
use lunar_targeting::SolveControl;
use lunar_targeting::mission::loi::{LoiBurn, LoiPlan, estimate_map, feasible_patch, fly};
use lunar_targeting::{LunarOrbit, Targeter};
use serde_json::json;

#[derive(Args)]
pub struct LoiArgs {
    #[command(subcommand)]
    command: LoiCommand,
}

#[derive(Subcommand)]
enum LoiCommand {
    /// The two-body three-burn LOI estimate (§5.1, Eqs. 5.1–5.64) from the fixed free return
    /// (the minimum-time 0Ai) in the CRTBP, and its patch mismatch when flown (Table 5.2).
    Estimate(EstimateArgs),
    /// The two-body estimate's cost over a grid of LLO orientations (Ω, i), CSV + SVG heat map
    /// (Fig. 5.4).
    Map(MapArgs),
    /// The minimum-ΔV LOI sequence (§5.2–5.4, multiple shooting) into one LLO.
    Optimize(optimize::OptimizeArgs),
    /// The optimal LOI over a grid of LLO orientations (Ω, i) on a worker pool, CSV + SVG
    /// (Figs. 5.9, 5.18).
    Scan(optimize::ScanArgs),
    /// The DE421 optimum over a range of free-return epochs (§6.1.6.1), each epoch started from
    /// the CRTBP optimum and from the previous epoch's; CSV + SVG.
    Epochs(ephemeris::EpochsArgs),
    /// Single cold requests at LLOs drawn at random (a stated seed): how many are solved, their
    /// cost and time, from the atlas and (--compare) from the estimate alone.
    Robustness(robustness::RobustnessArgs),
}

#[derive(Args)]
struct MapArgs {
    /// Grid step in Ω and i (deg).
    #[arg(long, default_value_t = 5.0)]
    step_deg: f64,
    /// Lowest inclination (deg); the seed's grid is 90–180 (retrograde LLOs).
    #[arg(long, default_value_t = 90.0)]
    inclination_min_deg: f64,
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    altitude_km: f64,
    #[arg(long, default_value_t = 10_000.0, allow_negative_numbers = true)]
    apolune_radius_km: f64,
    /// Output stem: STEM.csv and STEM.svg.
    #[arg(long, default_value = "loi_estimate_map")]
    out: std::path::PathBuf,
}

#[derive(Args)]
struct EstimateArgs {
    /// LLO longitude of the ascending node Ω (deg, Earth–Moon plane; Eq. 5.41).
    #[arg(long, default_value_t = 225.0, allow_negative_numbers = true)]
    node_deg: f64,
    /// LLO inclination i to the Earth–Moon plane (deg; retrograde above 90).
    #[arg(long, default_value_t = 120.0, allow_negative_numbers = true)]
    inclination_deg: f64,
    /// LLO altitude (km, at least 100).
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    altitude_km: f64,
    /// Apolune radius of the capture ellipse (km from the Moon's centre; §5.1: 10000).
    #[arg(long, default_value_t = 10_000.0, allow_negative_numbers = true)]
    apolune_radius_km: f64,
    /// Also solve the continuity at LOI-0 (Eq. 5.67) for the first feasible sequence (§5.1).
    #[arg(long)]
    feasible: bool,
    #[arg(long)]
    json: bool,
}

pub fn run(a: LoiArgs) -> Result<()> {
    match a.command {
        LoiCommand::Estimate(a) => run_estimate(a),
        LoiCommand::Map(a) => run_map(a),
        LoiCommand::Optimize(a) => optimize::run_optimize(a),
        LoiCommand::Scan(a) => optimize::run_scan(a),
        LoiCommand::Epochs(a) => ephemeris::run_epochs(a),
        LoiCommand::Robustness(a) => robustness::run(a),
    }
}

fn run_map(a: MapArgs) -> Result<()> {
    anyhow::ensure!(a.step_deg > 0.0 && a.step_deg <= 90.0, "--step-deg must be in (0, 90]");
    anyhow::ensure!((0.0..=180.0).contains(&a.inclination_min_deg), "--inclination-min-deg must be in [0, 180]");
    let targeter = Targeter::embedded_de421();
    let free_return = targeter.fixed_free_return()?;
    let nodes: Vec<f64> = (0..).map(|k| k as f64 * a.step_deg).take_while(|o| *o < 360.0).collect();
    let inclinations: Vec<f64> =
        (0..).map(|k| a.inclination_min_deg + k as f64 * a.step_deg).take_while(|i| *i <= 180.0 + 1e-9).collect();
    let map = estimate_map(targeter.crtbp(), &free_return, a.altitude_km, &nodes, &inclinations, a.apolune_radius_km);
    let mut csv = String::from("node_longitude_deg,inclination_deg,total_dv_m_s\n");
    for (i, row) in inclinations.iter().zip(&map.total_dv_km_s) {
        for (o, c) in nodes.iter().zip(row) {
            csv += &format!("{o},{i},{}\n", c.map_or(String::new(), |dv| format!("{:.3}", dv * 1e3)));
        }
    }
    let m_s: Vec<Vec<Option<f64>>> =
        map.total_dv_km_s.iter().map(|row| row.iter().map(|c| c.map(|dv| dv * 1e3)).collect()).collect();
    let svg = heat_map(
        &format!("two-body LOI estimate ΔV (m/s), fixed free return, LLO {} km", a.altitude_km),
        "LLO node longitude Ω (deg)",
        "LLO inclination i (deg)",
        &nodes,
        &inclinations,
        &m_s,
        false,
    );
    let mut stem = a.out.into_os_string();
    let csv_path = {
        let mut p = stem.clone();
        p.push(".csv");
        std::path::PathBuf::from(p)
    };
    stem.push(".svg");
    let svg_path = std::path::PathBuf::from(stem);
    if let Some(dir) = csv_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&csv_path, csv)?;
    std::fs::write(&svg_path, svg)?;
    let cells = nodes.len() * inclinations.len();
    let solved = map.total_dv_km_s.iter().flatten().filter(|c| c.is_some()).count();
    println!("{solved} of {cells} orientations have an estimate");
    if let Some(((o_max, i_max, max), (o_min, i_min, min))) = map.extremes() {
        println!(
            "  max {:.1} m/s at (Ω, i) = ({o_max}°, {i_max}°); min {:.1} m/s at ({o_min}°, {i_min}°)",
            max * 1e3,
            min * 1e3
        );
    }
    println!("wrote {}\nwrote {}", csv_path.display(), svg_path.display());
    Ok(())
}

fn run_estimate(a: EstimateArgs) -> Result<()> {
    let targeter = Targeter::embedded_de421();
    let llo =
        LunarOrbit { altitude_km: a.altitude_km, node_longitude_deg: a.node_deg, inclination_deg: a.inclination_deg };
    llo.validate()?;
    let free_return = targeter.fixed_free_return()?;
    let e = targeter.loi_two_body_estimate(&free_return, &llo, a.apolune_radius_km)?;
    let d = fly(targeter.crtbp(), &free_return, &LoiPlan::from_estimate(&e))?;
    let feasible = if a.feasible {
        Some(feasible_patch(targeter.crtbp(), &free_return, &e, &mut SolveControl::default())?)
    } else {
        None
    };
    if a.json {
        let burns: Vec<_> = e.burns.iter().map(burn_json).collect();
        let out = json!({
            "model": "crtbp",
            "frame": "earth_moon_rotating_axes_moon_centred",
            "llo": llo,
            "capture_apolune_radius_km": e.capture_apolune_radius_km,
            "tli_to_loi0_s": e.tli_to_loi0_s,
            "incoming_eccentricity": e.incoming_eccentricity,
            "loi1_true_anomaly_deg": e.loi1_true_anomaly_deg,
            "burns": burns,
            "total_dv_km_s": e.total_dv_km_s,
            "patch_mismatch": { "position_km": vec_json(&d.mismatch_position_km), "velocity_km_s": vec_json(&d.mismatch_velocity_km_s) },
            "flown_loi1_altitude_km": d.loi1_altitude_km,
            "flown_incoming_perilune_altitude_km": d.incoming_perilune_altitude_km,
            "feasible": feasible.as_ref().map(|f| json!({
                "tli_to_loi0_s": f.plan.tli_to_loi0_s,
                "burns": f.plan.burns.iter().map(burn_json).collect::<Vec<_>>(),
                "total_dv_km_s": f.total_dv_km_s,
                "mismatch": { "position_km": vec_json(&f.flown.mismatch_position_km), "velocity_km_s": vec_json(&f.flown.mismatch_velocity_km_s) },
                "loi1_altitude_km": f.flown.loi1_altitude_km,
                "incoming_perilune_altitude_km": f.flown.incoming_perilune_altitude_km,
                "iterations": f.iterations,
                "function_evaluations": f.function_evaluations,
            })),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "two-body LOI estimate, CRTBP, fixed free return (0Ai, 100 km): LLO {} km, Ω {}°, i {}°, capture apolune {} km",
        llo.altitude_km, llo.node_longitude_deg, llo.inclination_deg, e.capture_apolune_radius_km
    );
    println!(
        "  t_R (TLI → LOI-0 at the sphere of influence) {:.1} s; incoming e {:.4}, LOI-1 at true anomaly {:.3}°",
        e.tli_to_loi0_s, e.incoming_eccentricity, e.loi1_true_anomaly_deg
    );
    print_burns(&e.burns);
    println!("  total {:.2} m/s", e.total_dv_km_s * 1e3);
    println!(
        "  flown in the CRTBP, the LOI arcs miss the free return at LOI-0 by |Δr| {:.1} km ({:.3}, {:.3}, {:.3}), |Δv| {:.4} km/s",
        d.mismatch_position_km.norm(),
        d.mismatch_position_km.x,
        d.mismatch_position_km.y,
        d.mismatch_position_km.z,
        d.mismatch_velocity_km_s.norm()
    );
    println!("  perilune of the flown incoming arc (h_P) {:.3} km", d.incoming_perilune_altitude_km);
    if let Some(f) = feasible {
        println!(
            "feasible sequence (continuity at LOI-0 solved, {} iterations, {} evaluations): t_R {:.1} s, h_P {:.1} km",
            f.iterations, f.function_evaluations, f.plan.tli_to_loi0_s, f.flown.incoming_perilune_altitude_km
        );
        print_burns(&f.plan.burns);
        println!(
            "  total {:.2} m/s; mismatch {:.1e} km, {:.1e} km/s",
            f.total_dv_km_s * 1e3,
            f.flown.mismatch_position_km.amax(),
            f.flown.mismatch_velocity_km_s.amax()
        );
    }
    Ok(())
}

fn burn_json(b: &LoiBurn) -> serde_json::Value {
    json!({
        "label": b.label,
        "time_from_llo_epoch_s": b.time_from_llo_epoch_s,
        "position_moon_km": vec_json(&b.position_km),
        "dv_rotating_km_s": vec_json(&b.dv_km_s),
        "dv_magnitude_km_s": b.dv_km_s.norm(),
    })
}

fn print_burns(burns: &[LoiBurn]) {
    println!("  burn   t from LLO epoch s   ΔV rotating axes km/s               |ΔV| m/s");
    for b in burns {
        println!(
            "  {}  {:>14.1}   {:>9.6} {:>9.6} {:>9.6}   {:>9.2}",
            b.label,
            b.time_from_llo_epoch_s,
            b.dv_km_s.x,
            b.dv_km_s.y,
            b.dv_km_s.z,
            b.dv_km_s.norm() * 1e3
        );
    }
}

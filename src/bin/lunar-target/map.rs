//! `tli-map`: perilune radius, latitude and inclination over a (ΔV, γ) grid — seed-000
//! Figs. 10–14 as data (CSV) and heat maps (SVG). And `tli-soi-error`: the error of the
//! sphere-of-influence shortcut against full integration (Fig. 9).

use crate::common::{EphemerisArgs, parse_epoch};
use anyhow::Result;
use clap::Args;
use lunar_targeting::astro::forces::EphemerisGravity;
use lunar_targeting::mission::tli::{
    CoplanarParkingOrbit, PeriluneMethod, PeriluneTargets, Predictor, SeedTliProblem, SeedVariables,
};
use lunar_targeting::{CoplanarTli, SolveControl, Targeter};
use nalgebra::DVector;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args)]
pub struct MapArgs {
    /// Departure epoch (seed Figs. 10–13: lunar perigee, 2000-01-19T23:00:00 UTC; Fig. 14:
    /// apogee, 2000-02-01T01:00:00 UTC).
    #[arg(long, default_value = "2000-01-19T23:00:00 UTC")]
    epoch: String,
    #[arg(long, default_value_t = 300.0)]
    altitude_km: f64,
    #[arg(long, default_value_t = 3.0)]
    dv_min: f64,
    #[arg(long, default_value_t = 3.5)]
    dv_max: f64,
    #[arg(long, default_value_t = 51)]
    dv_steps: usize,
    #[arg(long, default_value_t = 70.0)]
    gamma_min_deg: f64,
    #[arg(long, default_value_t = 200.0)]
    gamma_max_deg: f64,
    #[arg(long, default_value_t = 131)]
    gamma_steps: usize,
    #[command(flatten)]
    eph: EphemerisArgs,
    /// Output stem: writes STEM.csv and STEM_{radius,latitude,inclination}.svg.
    #[arg(long, default_value = "docs/figures/tli_map")]
    out: PathBuf,
}

pub fn run_map(a: MapArgs) -> Result<()> {
    anyhow::ensure!(a.dv_steps >= 2 && a.gamma_steps >= 2, "need at least 2 steps per axis");
    let eph = a.eph.load()?;
    let predictor = Predictor::new(EphemerisGravity::earth_moon_sun(eph.clone()));
    let orbit = CoplanarParkingOrbit::new(parse_epoch(&a.epoch)?, a.altitude_km, eph.as_ref())?;
    let targets = PeriluneTargets { radius_km: Some(2605.5), latitude_deg: None, inclination_deg: None };
    let problem = SeedTliProblem::new(&predictor, orbit, targets, SeedVariables::DvGamma)?;
    let dvs: Vec<f64> =
        (0..a.dv_steps).map(|i| a.dv_min + (a.dv_max - a.dv_min) * i as f64 / (a.dv_steps - 1) as f64).collect();
    let gammas: Vec<f64> = (0..a.gamma_steps)
        .map(|i| a.gamma_min_deg + (a.gamma_max_deg - a.gamma_min_deg) * i as f64 / (a.gamma_steps - 1) as f64)
        .collect();
    let mut grid: Vec<Vec<Option<(f64, f64, f64, f64)>>> = Vec::new();
    let mut csv = String::from("dv_km_s,gamma_deg,perilune_radius_km,latitude_deg,inclination_deg,time_of_flight_d\n");
    let total = dvs.len() * gammas.len();
    for (i, dv) in dvs.iter().enumerate() {
        let mut row = Vec::new();
        for g in &gammas {
            let p = problem.predict(&DVector::from_vec(vec![*dv, g.to_radians()])).ok();
            let cell = p.map(|p| (p.radius_km, p.latitude_deg, p.inclination_deg, p.time_of_flight_s / 86400.0));
            match cell {
                Some((r, l, inc, t)) => writeln!(csv, "{dv},{g},{r},{l},{inc},{t}")?,
                None => writeln!(csv, "{dv},{g},,,,")?,
            }
            row.push(cell);
        }
        grid.push(row);
        eprint!("\r  {} / {total} trajectories", (i + 1) * gammas.len());
    }
    eprintln!();
    if let Some(parent) = a.out.parent() {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::write(a.out.with_extension("csv"), csv)?;
    let title = |q: &str| format!("{q}, A = {} km, departure {}", a.altitude_km, a.epoch);
    for (name, label, pick, log) in [
        ("radius", "perilune radius (km, log scale)", 0usize, true),
        ("latitude", "perilune latitude (deg)", 1, false),
        ("inclination", "inclination (deg)", 2, false),
    ] {
        let values: Vec<Vec<Option<f64>>> =
            grid.iter().map(|r| r.iter().map(|c| c.map(|c| [c.0, c.1, c.2][pick])).collect()).collect();
        let svg = crate::svg::heat_map(
            &title(label),
            "departure phase angle γ (deg)",
            "ΔV (km/s)",
            &gammas,
            &dvs,
            &values,
            log,
        );
        let path = PathBuf::from(format!("{}_{name}.svg", a.out.display()));
        std::fs::write(&path, svg)?;
    }
    println!(
        "wrote {}.csv and {}_{{radius,latitude,inclination}}.svg ({total} trajectories)",
        a.out.display(),
        a.out.display()
    );
    Ok(())
}

#[derive(Args)]
pub struct SoiErrorArgs {
    /// Target perilune radius of the trajectory examined (seed Fig. 9: ≈ 12000 km).
    #[arg(long, default_value_t = 12_000.0)]
    rp_km: f64,
    /// Its perilune latitude (must lie in the reachable band for that radius).
    #[arg(long, default_value_t = 5.5)]
    lat_deg: f64,
    #[arg(long, default_value = "docs/figures/tli_soi_error.csv")]
    out: PathBuf,
}

pub fn run_soi_error(a: SoiErrorArgs) -> Result<()> {
    let targeter = Targeter::embedded_de421();
    let problem = CoplanarTli {
        targets: PeriluneTargets { radius_km: Some(a.rp_km), latitude_deg: Some(a.lat_deg), inclination_deg: None },
        ..CoplanarTli::seed000_nominal()
    };
    let sol = targeter.coplanar_tli(&problem, &mut SolveControl::default())?;
    let predictor = targeter.predictor(problem.model);
    let truth = sol.perilune.radius_km;
    let mut csv =
        String::from("sphere_radius_km,kepler_perilune_radius_km,true_perilune_radius_km,error_km,error_pct\n");
    println!(
        "trajectory with r_p = {truth:.1} km (ΔV {:.5} km/s, γ {:.3}°)",
        sol.variables.dv_km_s,
        sol.variables.phase_angle_deg.unwrap_or_default()
    );
    for radius in [100_000.0, 80_000.0, 66_000.0, 50_000.0, 40_000.0, 30_000.0, 25_000.0, 20_000.0, 15_000.0] {
        if radius <= truth {
            continue;
        }
        let mut p = predictor.clone();
        p.method = PeriluneMethod::SphereOfInfluence { radius_km: radius };
        let est = p.predict(sol.burn.ignition_epoch, &sol.burn.post_burn_state())?;
        let err = est.radius_km - truth;
        writeln!(csv, "{radius},{},{truth},{err},{}", est.radius_km, 100.0 * err / truth)?;
        println!(
            "  sphere {radius:>7.0} km: Kepler r_p {:>9.1} km, error {err:>+9.1} km ({:+.2} %)",
            est.radius_km,
            100.0 * err / truth
        );
    }
    if let Some(parent) = a.out.parent() {
        std::fs::create_dir_all(parent)?;
    }
    std::fs::write(&a.out, csv)?;
    Ok(())
}

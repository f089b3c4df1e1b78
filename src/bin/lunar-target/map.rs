//! `tli-map`: perilune radius, latitude and inclination over a (ΔV, γ) grid — seed-000
//! Figs. 10–14 as data (CSV) and heat maps (SVG). And `tli-soi-error`: the error of the
//! sphere-of-influence shortcut against full integration (Fig. 9).

use crate::common::{EphemerisArgs, parse_epoch};
use anyhow::Result;
use clap::Args;
use lunar_targeting::astro::forces::EphemerisGravity;
use lunar_targeting::target::tli::{
    CoplanarParkingOrbit, PeriluneMethod, PeriluneTargets, Predictor, SeedSolveOptions, SeedTliProblem, SeedVariables,
    solve_seed,
};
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
        let svg = heat_map(&title(label), &dvs, &gammas, &values, log);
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

/// A heat map with γ on x and ΔV on y, viridis-like colours, a colour bar.
fn heat_map(title: &str, dvs: &[f64], gammas: &[f64], v: &[Vec<Option<f64>>], log: bool) -> String {
    let (w, h, left, top, right, bottom) = (900.0, 560.0, 80.0, 50.0, 120.0, 60.0);
    let f = |x: f64| if log { x.max(1.0).log10() } else { x };
    let vals: Vec<f64> = v.iter().flatten().flatten().map(|x| f(*x)).collect();
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let cw = (w - left - right) / gammas.len() as f64;
    let ch = (h - top - bottom) / dvs.len() as f64;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{}\" y=\"28\" text-anchor=\"middle\" font-size=\"15\">{title}</text>\n",
        w / 2.0
    );
    for (i, row) in v.iter().enumerate() {
        for (j, c) in row.iter().enumerate() {
            let x = left + j as f64 * cw;
            let y = h - bottom - (i + 1) as f64 * ch;
            let fill = match c {
                Some(val) if hi > lo => colour((f(*val) - lo) / (hi - lo)),
                Some(_) => colour(0.5),
                None => "#dddddd".to_string(),
            };
            let _ = writeln!(
                s,
                "<rect x=\"{x:.2}\" y=\"{y:.2}\" width=\"{:.2}\" height=\"{:.2}\" fill=\"{fill}\"/>",
                cw + 0.3,
                ch + 0.3
            );
        }
    }
    for k in 0..=6 {
        let g = gammas[0] + (gammas[gammas.len() - 1] - gammas[0]) * k as f64 / 6.0;
        let x = left + (w - left - right) * k as f64 / 6.0;
        let _ = writeln!(s, "<text x=\"{x}\" y=\"{}\" text-anchor=\"middle\">{g:.0}</text>", h - bottom + 16.0);
        let d = dvs[0] + (dvs[dvs.len() - 1] - dvs[0]) * k as f64 / 6.0;
        let y = h - bottom - (h - top - bottom) * k as f64 / 6.0;
        let _ = writeln!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{d:.3}</text>", left - 6.0, y + 4.0);
    }
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">departure phase angle γ (deg)</text>",
        (left + w - right) / 2.0,
        h - 20.0
    );
    let _ = writeln!(
        s,
        "<text x=\"18\" y=\"{0}\" text-anchor=\"middle\" transform=\"rotate(-90 18 {0})\">ΔV (km/s)</text>",
        (top + h - bottom) / 2.0
    );
    for k in 0..=50 {
        let t = k as f64 / 50.0;
        let y = h - bottom - (h - top - bottom) * t;
        let _ = writeln!(
            s,
            "<rect x=\"{}\" y=\"{:.2}\" width=\"20\" height=\"{:.2}\" fill=\"{}\"/>",
            w - right + 20.0,
            y - (h - top - bottom) / 50.0,
            (h - top - bottom) / 50.0 + 0.5,
            colour(t)
        );
    }
    for k in 0..=4 {
        let t = k as f64 / 4.0;
        let val = lo + (hi - lo) * t;
        let label = if log { format!("{:.0}", 10f64.powf(val)) } else { format!("{val:.1}") };
        let y = h - bottom - (h - top - bottom) * t;
        let _ = writeln!(s, "<text x=\"{}\" y=\"{}\">{label}</text>", w - right + 44.0, y + 4.0);
    }
    s += "</svg>\n";
    s
}

/// A perceptually ordered blue → green → yellow ramp.
fn colour(t: f64) -> String {
    let t = t.clamp(0.0, 1.0);
    let stops =
        [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    let x = t * (stops.len() - 1) as f64;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let u = x - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    format!("rgb({:.0},{:.0},{:.0})", a.0 + (b.0 - a.0) * u, a.1 + (b.1 - a.1) * u, a.2 + (b.2 - a.2) * u)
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
    let eph = lunar_targeting::astro::ephemeris::KernelSet::embedded_de421();
    let predictor = Predictor::new(EphemerisGravity::earth_moon_sun(eph.clone()));
    let orbit = CoplanarParkingOrbit::new(parse_epoch("2000-01-11T12:00:00 TDB")?, 300.0, eph.as_ref())?;
    let targets = PeriluneTargets { radius_km: Some(a.rp_km), latitude_deg: Some(a.lat_deg), inclination_deg: None };
    let sol = solve_seed(
        &predictor,
        &orbit,
        &targets,
        SeedVariables::DvGamma,
        &SeedSolveOptions::default(),
        None,
        &mut |_| {},
    )?;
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

//! `tli-tables`: seed-000 Tables 1–4 — iterations and function evaluations of each corrector
//! over a grid of initial-guess deviations in ΔV and γ about the nominal solution.

use anyhow::Result;
use clap::Args;
use lunar_targeting::mission::tli::{CoplanarParkingOrbit, SeedTliProblem, SeedVariables};
use lunar_targeting::solve::{CorrectorMethod, CorrectorOptions, JacobianSource, SolveControl, solve};
use lunar_targeting::{CoplanarTli, Targeter};
use nalgebra::DVector;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args)]
pub struct TablesArgs {
    /// Cells per axis (seed: 11 for ±0.1 %, 25 for ±1 %).
    #[arg(long, default_value_t = 11)]
    grid: usize,
    /// Largest deviation, percent (seed: 0.1, 1, 10).
    #[arg(long, default_value_t = 0.1)]
    span_pct: f64,
    /// Methods to run (comma list of broyden-0.01, broyden-0.001, broyden-0.0001, broyden,
    /// gauss-newton, levenberg-marquardt, dogleg).
    #[arg(long, default_value = "broyden-0.01,broyden-0.001,broyden-0.0001,gauss-newton,levenberg-marquardt,dogleg")]
    methods: String,
    /// Output directory for CSV and markdown.
    #[arg(long, default_value = "docs/tables")]
    out_dir: PathBuf,
}

struct Cell {
    ddv_pct: f64,
    dgamma_pct: f64,
    converged: bool,
    solution: &'static str,
    termination: String,
    iterations: usize,
    evaluations: usize,
}

pub fn run(a: TablesArgs) -> Result<()> {
    anyhow::ensure!(a.grid >= 2, "--grid needs at least 2 cells per axis");
    let targeter = Targeter::embedded_de421();
    let spec = CoplanarTli::seed000_nominal();
    let predictor = targeter.predictor(spec.model);
    let orbit = CoplanarParkingOrbit::new(spec.epoch, spec.parking_altitude_km, predictor.ephemeris())?;
    let targets = spec.targets.clone();
    // The grid is centred on our nominal solution, as the seed's is on its own.
    let nominal = targeter.coplanar_tli(&spec, &mut SolveControl::default())?;
    let (dv0, g0) = (nominal.variables.dv_km_s, nominal.variables.phase_angle_deg.unwrap_or_default().to_radians());
    let mut problem = SeedTliProblem::new(predictor, orbit, targets.clone(), SeedVariables::DvGamma)?;
    let tol = targets.tolerances(&problem.scaling);
    std::fs::create_dir_all(&a.out_dir)?;
    let devs: Vec<f64> = (0..a.grid).map(|i| -a.span_pct + 2.0 * a.span_pct * i as f64 / (a.grid - 1) as f64).collect();
    let mut csv = String::from(
        "method,fd_step,dv_deviation_pct,gamma_deviation_pct,converged,solution,termination,iterations,function_evaluations\n",
    );
    let mut md = format!(
        "# seed-000 Tables 1–4 reproduced\n\nNominal: ΔV = {dv0:.6} km/s, γ = {:.4}°; grid {}×{} over ±{}%. Rows: ΔV deviation (%), columns: γ deviation (%). NC = not converged within 50 iterations / 500 evaluations; * = converged to another solution.\n\n",
        g0.to_degrees(),
        a.grid,
        a.grid,
        a.span_pct
    );
    for spec in a.methods.split(',') {
        let (method, fd_step) = match spec.trim() {
            s if s.starts_with("broyden-") => (CorrectorMethod::Broyden, s["broyden-".len()..].parse::<f64>()?),
            s => (s.parse::<CorrectorMethod>().map_err(anyhow::Error::msg)?, 1e-6),
        };
        // Seed-000's correctors took their Jacobians by forward differences (Table 1's steps).
        let opts = CorrectorOptions {
            method,
            fd_step,
            jacobian: JacobianSource::FiniteDifference,
            ..CorrectorOptions::default()
        };
        let mut cells = Vec::new();
        for &ddv in &devs {
            for &dg in &devs {
                let x0 = DVector::from_vec(vec![dv0 * (1.0 + ddv / 100.0), g0 * (1.0 + dg / 100.0)]);
                let (converged, solution, termination, iterations, evaluations) =
                    match solve(&mut problem, &x0, &tol, &opts, &mut SolveControl::default()) {
                        Ok(r) => {
                            let nominal_hit = (r.x[0] - dv0).abs() < 1e-5 && (r.x[1] - g0).abs() < 1e-5;
                            let sol = if !r.converged() {
                                "none"
                            } else if nominal_hit {
                                "nominal"
                            } else {
                                "other"
                            };
                            (r.converged(), sol, format!("{:?}", r.termination), r.iterations, r.function_evaluations)
                        }
                        Err(e) => (false, "none", format!("error: {e}"), 0, 0),
                    };
                cells.push(Cell {
                    ddv_pct: ddv,
                    dgamma_pct: dg,
                    converged,
                    solution,
                    termination,
                    iterations,
                    evaluations,
                });
            }
        }
        let n_conv = cells.iter().filter(|c| c.converged).count();
        let n_nom = cells.iter().filter(|c| c.solution == "nominal").count();
        let mean_evals =
            cells.iter().filter(|c| c.converged).map(|c| c.evaluations as f64).sum::<f64>() / n_conv.max(1) as f64;
        println!(
            "{:<22} fd {:<7} converged {n_conv:>4}/{} ({n_nom} to the nominal solution), mean {:.1} evaluations",
            method.name(),
            fd_step,
            cells.len(),
            mean_evals
        );
        for c in &cells {
            writeln!(
                csv,
                "{},{},{},{},{},{},{:?},{},{}",
                method.name(),
                fd_step,
                c.ddv_pct,
                c.dgamma_pct,
                c.converged,
                c.solution,
                c.termination,
                c.iterations,
                c.evaluations
            )?;
        }
        if a.grid <= 25 {
            for (what, pick) in [("iterations", true), ("function evaluations", false)] {
                let _ = writeln!(
                    md,
                    "## {} (FD step {fd_step}): {what}\n\nconverged {n_conv}/{} ({n_nom} to the nominal solution)\n",
                    method.name(),
                    cells.len()
                );
                md += "| ΔV \\ γ |";
                for d in &devs {
                    let _ = write!(md, " {d:+.3} |");
                }
                md += "\n|---|";
                md += &"---|".repeat(devs.len());
                md += "\n";
                for (i, ddv) in devs.iter().enumerate() {
                    let _ = write!(md, "| {ddv:+.3} |");
                    for c in &cells[i * devs.len()..(i + 1) * devs.len()] {
                        let v = if pick { c.iterations } else { c.evaluations };
                        let mark = if c.solution == "other" { "*" } else { "" };
                        if c.converged {
                            let _ = write!(md, " {v}{mark} |");
                        } else {
                            md += " NC |";
                        }
                    }
                    md += "\n";
                }
                md += "\n";
            }
        }
    }
    let stem = format!("tli_tables_{}x{}_{}pct", a.grid, a.grid, a.span_pct);
    std::fs::write(a.out_dir.join(format!("{stem}.csv")), csv)?;
    std::fs::write(a.out_dir.join(format!("{stem}.md")), md)?;
    println!("wrote {}/{stem}.csv and .md", a.out_dir.display());
    Ok(())
}

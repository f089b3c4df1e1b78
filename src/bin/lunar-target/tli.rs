//! `tli` and `midcourse`.

use crate::common::{BranchArg, EphemerisArgs, ForceModelArg, epoch_json, parse_epoch, parse_vec3, vec_json};
use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use lunar_targeting::astro::StateVector;
use lunar_targeting::mission::tli::{PeriluneTargets, SeedSolveOptions, SeedVariables, TliSolution};
use lunar_targeting::solve::{CorrectorMethod, CorrectorOptions, IterationReport, JacobianSource, SolveControl};
use lunar_targeting::{CoplanarTli, Midcourse, OnboardTli, Targeter};
use serde_json::json;
use std::io::Write;

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum JacobianArg {
    /// The state-transition matrix where the formulation has one, differences elsewhere.
    Auto,
    Fd,
    Stm,
}

#[derive(Args, Clone)]
pub struct TargetArgs {
    /// Target perilune radius, km (seed-000 nominal: 2605.5 = 1.5 lunar radii).
    #[arg(long, allow_negative_numbers = true)]
    pub rp_km: Option<f64>,
    /// Target perilune latitude, deg (Moon ME frame).
    #[arg(long, allow_hyphen_values = true)]
    pub lat_deg: Option<f64>,
    /// Target perilune inclination, deg (Moon ME frame).
    #[arg(long, allow_negative_numbers = true)]
    pub inc_deg: Option<f64>,
    #[arg(long, value_enum, default_value_t = ForceModelArg::PointMass)]
    pub model: ForceModelArg,
    /// The corrector (seed-000's four, and Powell's hybrid).
    #[arg(long, default_value = "dogleg", value_parser = method_parser())]
    pub method: CorrectorMethod,
    /// Forward-difference step of the Jacobian, scaled variables.
    #[arg(long, default_value_t = 1e-6, allow_negative_numbers = true)]
    pub fd_step: f64,
    /// Jacobians from finite differences or the state-transition matrix (seed formulation and
    /// mid-course; the onboard formulation uses differences). `auto`: the STM where there is one.
    #[arg(long, value_enum, default_value_t = JacobianArg::Auto)]
    pub jacobian: JacobianArg,
    #[arg(long, default_value_t = 50)]
    pub max_iterations: usize,
    #[command(flatten)]
    pub eph: EphemerisArgs,
    #[arg(long)]
    pub json: bool,
    /// Print one line per corrector iteration on stderr.
    #[arg(long)]
    pub progress: bool,
    /// Draw the coast from the burn to perilune as SVG (rotating frame, inertial, around the Moon).
    #[arg(long)]
    pub plot: Option<std::path::PathBuf>,
}

impl TargetArgs {
    pub fn targets(&self) -> PeriluneTargets {
        PeriluneTargets { radius_km: self.rp_km, latitude_deg: self.lat_deg, inclination_deg: self.inc_deg }
    }
    pub fn targeter(&self) -> Result<Targeter> {
        Ok(Targeter::new(self.eph.load()?))
    }
    pub fn corrector(&self) -> CorrectorOptions {
        let jacobian = match self.jacobian {
            JacobianArg::Auto => JacobianSource::Auto,
            JacobianArg::Fd => JacobianSource::FiniteDifference,
            JacobianArg::Stm => JacobianSource::Analytic,
        };
        CorrectorOptions {
            method: self.method,
            fd_step: self.fd_step,
            max_iterations: self.max_iterations,
            jacobian,
            ..CorrectorOptions::default()
        }
    }
}

#[derive(Args)]
pub struct TliArgs {
    /// Departure epoch (seed formulation) or nav-state epoch (onboard formulation): a date with
    /// its time scale ("2000-01-11T12:00:00 TDB") or TDB seconds past J2000 ("864000").
    #[arg(long)]
    epoch: String,
    /// Seed formulation: circular parking-orbit altitude, km.
    #[arg(long, allow_negative_numbers = true)]
    altitude_km: Option<f64>,
    /// Seed formulation: also free the flight-path angle φ.
    #[arg(long)]
    free_flight_path_angle: bool,
    /// Initial guess: seed "ΔV,γ" or "ΔV,γ,φ" (km/s, deg) or onboard "delay_s,ΔV,pitch_deg,yaw_deg".
    #[arg(long, allow_hyphen_values = true)]
    guess: Option<String>,
    /// Preferred flyby branch for the automatic guess.
    #[arg(long, value_enum)]
    branch: Option<BranchArg>,
    /// Onboard formulation: nav position "x,y,z" km, ICRF, Earth-centred.
    #[arg(long, allow_hyphen_values = true)]
    nav_position: Option<String>,
    /// Onboard formulation: nav velocity "vx,vy,vz" km/s.
    #[arg(long, allow_hyphen_values = true)]
    nav_velocity: Option<String>,
    #[command(flatten)]
    t: TargetArgs,
}

/// `--method` with its values listed in `--help`.
fn method_parser() -> impl clap::builder::TypedValueParser<Value = CorrectorMethod> {
    use clap::builder::TypedValueParser;
    let names: Vec<&'static str> =
        CorrectorMethod::ALL.iter().chain([&CorrectorMethod::Hybrid]).map(|m| m.name()).collect();
    clap::builder::PossibleValuesParser::new(names)
        .map(|s: String| s.parse::<CorrectorMethod>().expect("a listed corrector name parses"))
}

fn progress_printer(enabled: bool) -> impl FnMut(&IterationReport) {
    move |it: &IterationReport| {
        if enabled {
            let _ = writeln!(
                std::io::stderr(),
                "  iteration {:>3}: |F| = {:.3e} (tolerance ratio {:.2e}), step {:.2e}, {} evaluations",
                it.iteration,
                it.residual_norm,
                it.tolerance_ratio,
                it.step_norm,
                it.function_evaluations
            );
        }
    }
}

fn parse_list(text: &str, what: &str) -> Result<Vec<f64>> {
    text.split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|_| anyhow::anyhow!("{what}: {p:?} is not a number")))
        .collect()
}

pub fn run_tli(a: TliArgs) -> Result<()> {
    let targeter = a.t.targeter()?;
    let epoch = parse_epoch(&a.epoch)?;
    let targets = a.t.targets();
    let mut progress = progress_printer(a.t.progress);
    let mut control = SolveControl::reporting(&mut progress);
    // The solve alone, wall time of this process (the CLI's measure, not the engine's: the
    // engine never reads a clock), progress printing included.
    let started = std::time::Instant::now();
    let sol = match (a.altitude_km, &a.nav_position, &a.nav_velocity) {
        (Some(parking_altitude_km), None, None) => {
            let problem = CoplanarTli {
                model: a.t.model.into(),
                epoch,
                parking_altitude_km,
                targets,
                variables: if a.free_flight_path_angle { SeedVariables::DvGammaPhi } else { SeedVariables::DvGamma },
                options: SeedSolveOptions {
                    corrector: a.t.corrector(),
                    initial_guess: a.guess.as_deref().map(|g| parse_list(g, "--guess")).transpose()?,
                    branch: a.branch.map(Into::into),
                    ..SeedSolveOptions::default()
                },
            };
            targeter.coplanar_tli(&problem, &mut control)?
        }
        (None, Some(p), Some(v)) => {
            if a.t.jacobian == JacobianArg::Stm {
                bail!("--jacobian stm is not available for the onboard formulation yet; use fd");
            }
            let initial_guess = match &a.guess {
                Some(g) => {
                    let v = parse_list(g, "--guess")?;
                    if v.len() != 4 {
                        bail!("--guess for the onboard formulation is delay_s,ΔV,pitch_deg,yaw_deg");
                    }
                    Some([v[0], v[1], v[2], v[3]])
                }
                None => None,
            };
            let problem = OnboardTli {
                model: a.t.model.into(),
                nav_epoch: epoch,
                nav_state: StateVector::new(parse_vec3(p, "--nav-position")?, parse_vec3(v, "--nav-velocity")?),
                targets,
                corrector: a.t.corrector(),
                initial_guess,
            };
            targeter.onboard_tli(&problem, &mut control)?
        }
        _ => bail!("give --altitude-km (seed formulation) or --nav-position and --nav-velocity (onboard formulation)"),
    };
    print_solution(&sol, a.t.json, started.elapsed().as_secs_f64())?;
    if !sol.converged {
        bail!("did not converge: {:?}", sol.termination);
    }
    if let Some(path) = &a.t.plot {
        crate::tli_picture::write_picture(path, targeter.predictor(a.t.model.into()), &sol, "TLI")?;
    }
    Ok(())
}

#[derive(Args)]
pub struct MidcourseArgs {
    /// Epoch of the coast state.
    #[arg(long)]
    epoch: String,
    /// Coast position "x,y,z", km, ICRF, Earth-centred.
    #[arg(long, allow_hyphen_values = true)]
    position: String,
    /// Coast velocity "vx,vy,vz", km/s.
    #[arg(long, allow_hyphen_values = true)]
    velocity: String,
    #[command(flatten)]
    t: TargetArgs,
}

pub fn run_midcourse(a: MidcourseArgs) -> Result<()> {
    let targeter = a.t.targeter()?;
    let epoch = parse_epoch(&a.epoch)?;
    let state = StateVector::new(parse_vec3(&a.position, "--position")?, parse_vec3(&a.velocity, "--velocity")?);
    let mut corrector = a.t.corrector();
    if corrector.method == CorrectorMethod::Broyden {
        corrector.method = CorrectorMethod::Dogleg;
    }
    let problem = Midcourse { model: a.t.model.into(), epoch, state, targets: a.t.targets(), corrector };
    let mut progress = progress_printer(a.t.progress);
    let started = std::time::Instant::now();
    let sol = targeter.midcourse(&problem, &mut SolveControl::reporting(&mut progress))?;
    print_solution(&sol, a.t.json, started.elapsed().as_secs_f64())?;
    if !sol.converged {
        bail!("did not converge: {:?}", sol.termination);
    }
    if let Some(path) = &a.t.plot {
        crate::tli_picture::write_picture(path, targeter.predictor(a.t.model.into()), &sol, "mid-course correction")?;
    }
    Ok(())
}

fn print_solution(s: &TliSolution, as_json: bool, solve_time_s: f64) -> Result<()> {
    let post = s.burn.post_burn_state();
    let p = &s.perilune;
    if as_json {
        let out = json!({
            "converged": s.converged,
            "termination": s.termination,
            "solve_time_s": solve_time_s,
            "method": s.method.name(),
            "iterations": s.iterations,
            "function_evaluations": s.function_evaluations,
            "propagations": s.propagations,
            "coarse_propagations": s.coarse_propagations,
            "force_evaluations": s.force_evaluations,
            "variables": s.variables,
            "notes": s.notes,
            "alternatives": s.alternatives,
            "burn": {
                "ignition_epoch": epoch_json(s.burn.ignition_epoch),
                "dv_icrf_km_s": vec_json(&s.burn.dv_icrf_km_s),
                "dv_vnc_km_s": vec_json(&s.burn.dv_vnc_km_s),
                "dv_magnitude_km_s": s.burn.dv_icrf_km_s.norm(),
            },
            "post_burn_state": {
                "frame": "icrf", "centre": "earth",
                "position_km": vec_json(&post.position_km),
                "velocity_km_s": vec_json(&post.velocity_km_s),
            },
            "perilune": {
                "epoch": epoch_json(p.epoch),
                "time_of_flight_s": p.time_of_flight_s,
                "radius_km": p.radius_km,
                "latitude_deg": p.latitude_deg,
                "inclination_deg": p.inclination_deg,
                "position_me_km": vec_json(&p.position_me_km),
                "velocity_me_km_s": vec_json(&p.velocity_me_km_s),
                "lunar_orientation": p.lunar_orientation,
                "branch": s.branch,
            },
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "{} ({:?}) with {}: {} iterations, {} evaluations, {} propagations ({} at the early iterations' tolerance)",
        if s.converged { "converged" } else { "NOT converged" },
        s.termination,
        s.method.name(),
        s.iterations,
        s.function_evaluations,
        s.propagations,
        s.coarse_propagations
    );
    let v = &s.variables;
    let mut vars = format!("  ΔV {:.6} km/s", v.dv_km_s);
    if let Some(g) = v.phase_angle_deg {
        vars += &format!(", γ {g:.4}°");
    }
    if let Some(f) = v.flight_path_angle_deg {
        vars += &format!(", φ {f:.4}°");
    }
    if let Some(d) = v.ignition_delay_s {
        vars += &format!(", ignition {d:+.3} s");
    }
    if let (Some(pi), Some(y)) = (v.pitch_deg, v.yaw_deg) {
        vars += &format!(", pitch {pi:.4}°, yaw {y:.4}°");
    }
    println!("{vars}");
    for note in &s.notes {
        println!("  note: {note}");
    }
    println!("  ignition      {}  (TDB s {:.3})", s.burn.ignition_epoch.iso_tdb(), s.burn.ignition_epoch.tdb_seconds());
    let d = &s.burn.dv_icrf_km_s;
    let n = &s.burn.dv_vnc_km_s;
    println!("  ΔV ICRF km/s  {:>13.9} {:>13.9} {:>13.9}", d.x, d.y, d.z);
    println!("  ΔV VNC  km/s  {:>13.9} {:>13.9} {:>13.9}", n.x, n.y, n.z);
    println!(
        "  post-burn r   {:>15.6} {:>15.6} {:>15.6} km",
        post.position_km.x, post.position_km.y, post.position_km.z
    );
    println!(
        "  post-burn v   {:>15.9} {:>15.9} {:>15.9} km/s",
        post.velocity_km_s.x, post.velocity_km_s.y, post.velocity_km_s.z
    );
    println!(
        "  perilune      {} after {:.4} d: r {:.4} km, latitude {:.5}°, inclination {:.4}° ({:?})",
        p.epoch.iso_tdb(),
        p.time_of_flight_s / 86400.0,
        p.radius_km,
        p.latitude_deg,
        p.inclination_deg,
        s.branch
    );
    Ok(())
}

//! `loi scan --model de421`: every solved CRTBP cell carried into DE421 (§6.1, Fig. 6.2), with
//! the §6.2.1 conversion (`--finite-burns`) or the §6.2.2 steered finite burns
//! (`--steered-burns`, Fig. 6.18) of each optimum.

use super::optimize::ProblemArgs;
use anyhow::{Context, Result};
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::forces::SolarRadiationPressure;
use lunar_targeting::mission::burn::Engine;
use lunar_targeting::mission::loi::LoiSolveOptions;
use lunar_targeting::mission::loi::ephemeris::{EphemerisLoiModel, ExtraForces, convert_to_finite_burns};
use lunar_targeting::mission::loi::scan::steered_pass;
use lunar_targeting::{SolveControl, Targeter};

/// Where `loi scan --model de421` writes, and how the CRTBP scan before it went.
pub struct ScanOutput<'a> {
    pub stem: &'a std::path::Path,
    pub workers: usize,
    pub quiet: bool,
    pub crtbp_wall_s: f64,
    /// Also the §6.2.2 steered finite burns of every solved cell.
    pub steered_burns: bool,
}

/// The DE421 pass over a CRTBP scan (Fig. 6.2): CSV and SVG heat map, and a summary against the
/// seed's (max ≈ 1190 m/s at (0°, 90°), min ≈ 858 m/s at i = 180°, 1.56 m/s from the CRTBP on
/// average).
pub fn run_scan(
    problem: &ProblemArgs,
    crtbp: &lunar_targeting::mission::loi::scan::LoiScan,
    out: ScanOutput<'_>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<()> {
    let epoch = EpochTdb::parse(&problem.free_return_epoch).context("--free-return-epoch")?;
    let forces = ExtraForces { earth_j2: problem.j2, srp: problem.srp.then(SolarRadiationPressure::seed001_example) };
    let targeter = Targeter::embedded_de421();
    let model = EphemerisLoiModel::new(targeter.ephemeris().clone(), epoch, forces)?;
    let started = std::time::Instant::now();
    if !out.quiet {
        eprintln!("  DE421 pass:");
    }
    let cells = lunar_targeting::mission::loi::scan::ephemeris_pass(
        &model,
        targeter.crtbp(),
        crtbp,
        problem.goal(problem.limits()?),
        &LoiSolveOptions::default(),
        out.workers,
        None,
        &|c| progress(c.done, c.total),
    );
    let wall_s = started.elapsed().as_secs_f64();
    let steered_started = std::time::Instant::now();
    let steered = if out.steered_burns {
        if !out.quiet {
            eprintln!("  steered finite burns:");
        }
        let goal = problem.goal(problem.limits()?);
        let options = LoiSolveOptions::default();
        let engine = Engine::SEED001;
        steered_pass(&model, &cells, engine, 20_000.0, goal, &options, out.workers, None, progress)
    } else {
        Vec::new()
    };
    let steered_wall_s = steered_started.elapsed().as_secs_f64();
    let mut csv = String::from(
        "node_longitude_deg,inclination_deg,crtbp_dv_m_s,de421_dv_m_s,loi0_m_s,tli_to_llo_d,free_return_d,iterations,from_neighbour,finite_propellant_kg,rocket_equation_kg,longest_burn_s,reflown_llo_altitude_km,reflown_llo_inclination_deg,failure,steered_propellant_kg,steered_over_rocket_equation_percent,steered_longest_burn_s,steered_failure\n",
    );
    // The re-flight check: from TLI through all burns, the LLO within 1 km and 0.01°.
    let mut reflown_ok = 0;
    let mut propellant: Vec<(f64, f64, f64)> = Vec::new();
    let (nodes, inclinations) = (&crtbp.node_longitudes_deg, &crtbp.inclinations_deg);
    let mut grid: Vec<Vec<Option<f64>>> = vec![vec![None; nodes.len()]; inclinations.len()];
    let mut steered_grid = grid.clone();
    // (kg, Ω, i) of every steered optimum.
    let mut steered_masses: Vec<(f64, f64, f64)> = Vec::new();
    let (mut solved, mut repaired, mut differences) = (0, 0, Vec::new());
    // (Ω, i, m/s) of the cheapest and the dearest cell.
    type Cell = (f64, f64, f64);
    let mut extremes: Option<(Cell, Cell)> = None;
    for (k, column) in cells.iter().enumerate() {
        for (j, cell) in column.iter().enumerate() {
            let (o, i) = (nodes[k], inclinations[j]);
            let crtbp_dv = crtbp.cells[k][j].outcome.as_ref().ok().map(|(c, _)| c.total_dv_km_s * 1e3);
            let crtbp_text = crtbp_dv.map_or(String::new(), |v| format!("{v:.3}"));
            repaired += usize::from(cell.from_neighbour);
            match &cell.outcome {
                Ok(e) => {
                    solved += 1;
                    let dv = e.total_dv_km_s * 1e3;
                    grid[j][k] = Some(dv);
                    if let Some(c) = crtbp_dv {
                        differences.push((dv - c).abs());
                    }
                    let here = (o, i, dv);
                    extremes = Some(match extremes {
                        None => (here, here),
                        Some((lo, hi)) => (if dv < lo.2 { here } else { lo }, if dv > hi.2 { here } else { hi }),
                    });
                    // §6.2.1's conversion of this optimum (Fig. 6.18 maps the optimised finite burns;
                    // this is the converted, not re-optimised, propellant).
                    let finite = if problem.finite_burns {
                        match convert_to_finite_burns(
                            &model,
                            e,
                            Engine::SEED001,
                            20_000.0,
                            &mut SolveControl::default(),
                        ) {
                            Ok(f) => {
                                let longest = f.burns.iter().map(|b| b.burn.duration_s).fold(0.0, f64::max);
                                propellant.push((f.propellant_kg, o, i));
                                format!("{:.1},{:.1},{longest:.1}", f.propellant_kg, f.rocket_equation_propellant_kg)
                            }
                            Err(_) => ",,".into(),
                        }
                    } else {
                        ",,".into()
                    };
                    let r = &e.recheck;
                    reflown_ok += usize::from(
                        (r.forward_llo_altitude_km - e.llo.altitude_km).abs() < 1.0
                            && (r.forward_llo_inclination_deg - e.llo.inclination_deg).abs() < 0.01,
                    );
                    csv += &format!(
                        "{o},{i},{crtbp_text},{dv:.3},{:.3},{:.4},{:.4},{},{},{finite},{:.4},{:.5},,",
                        e.burns[0].dv_km_s.norm() * 1e3,
                        e.tli_to_llo_epoch_s / 86_400.0,
                        (e.burns[0].epoch_tdb_s - e.tli.epoch_tdb_s) / 86_400.0,
                        e.iterations,
                        cell.from_neighbour,
                        r.forward_llo_altitude_km,
                        r.forward_llo_inclination_deg
                    );
                }
                Err(reason) => csv += &format!("{o},{i},{crtbp_text},,,,,,,,,,,,\"{}\",", reason.replace('"', "'")),
            }
            csv += &match steered.get(k).and_then(|column| column[j].as_ref()) {
                Some(Ok(s)) => {
                    steered_grid[j][k] = Some(s.propellant_kg);
                    steered_masses.push((s.propellant_kg, o, i));
                    format!(
                        "{:.1},{:.4},{:.1},\n",
                        s.propellant_kg,
                        s.excess_over_rocket_equation_percent,
                        s.longest_burn_s()
                    )
                }
                Some(Err(reason)) => format!(",,,\"{}\"\n", reason.replace('"', "'")),
                None => ",,,\n".into(),
            };
        }
    }
    let svg = crate::svg::heat_map(
        &format!("optimal LOI ΔV (m/s), DE421, general free return, flyby {}", epoch.iso_tdb()),
        "LLO node longitude Ω (deg)",
        "LLO inclination i (deg)",
        nodes,
        inclinations,
        &grid,
        false,
    );
    let (csv_path, svg_path) =
        (super::optimize::with_suffix(out.stem, ".csv"), super::optimize::with_suffix(out.stem, ".svg"));
    if let Some(dir) = csv_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&csv_path, csv)?;
    std::fs::write(&svg_path, svg)?;
    let steered_svg_path = super::optimize::with_suffix(out.stem, "-steered.svg");
    if out.steered_burns {
        let svg = crate::svg::heat_map(
            &format!(
                "steered finite-burn LOI propellant (kg), DE421, 35 kN, 20000 kg in the LLO, flyby {}",
                epoch.iso_tdb()
            ),
            "LLO node longitude Ω (deg)",
            "LLO inclination i (deg)",
            nodes,
            inclinations,
            &steered_grid,
            false,
        );
        std::fs::write(&steered_svg_path, svg)?;
    }
    let total = nodes.len() * inclinations.len();
    println!(
        "{solved} of {total} LLOs optimised in DE421 ({repaired} best from a neighbour's DE421 optimum) in {wall_s:.1} s after the CRTBP scan's {:.1} s, on {} workers",
        out.crtbp_wall_s, out.workers
    );
    println!("  re-flown from TLI: {reflown_ok} of {solved} reach the LLO within 1 km and 0.01°");
    if let Some((lo, hi)) = extremes {
        println!(
            "  min {:.1} m/s at (Ω, i) = ({}°, {}°); max {:.1} m/s at ({}°, {}°)",
            lo.2,
            lo.0.round(),
            lo.1,
            hi.2,
            hi.0.round(),
            hi.1
        );
    }
    if !differences.is_empty() {
        let mean = differences.iter().sum::<f64>() / differences.len() as f64;
        differences.sort_by(f64::total_cmp);
        let median = differences[differences.len() / 2];
        println!("  |DE421 − CRTBP| mean {mean:.2} m/s, median {median:.2} m/s over {} cells", differences.len());
    }
    if let Some(extremes) = mass_extremes(&propellant) {
        println!("  finite burns (converted): propellant {extremes}");
    }
    if out.steered_burns {
        if let Some(extremes) = mass_extremes(&steered_masses) {
            println!(
                "  steered finite burns: {} of {solved} optimised in {steered_wall_s:.1} s; propellant {extremes}",
                steered_masses.len()
            );
        }
        println!("wrote {}", steered_svg_path.display());
    }
    println!("wrote {}\nwrote {}", csv_path.display(), svg_path.display());
    Ok(())
}

/// "min … kg at (Ω°, i°), max … kg at (Ω°, i°)" over (kg, Ω, i).
fn mass_extremes(masses: &[(f64, f64, f64)]) -> Option<String> {
    let by_mass = |a: &&(f64, f64, f64), b: &&(f64, f64, f64)| a.0.total_cmp(&b.0);
    let (lo, hi) = (masses.iter().min_by(by_mass)?, masses.iter().max_by(by_mass)?);
    Some(format!(
        "min {:.1} kg at ({}°, {}°), max {:.1} kg at ({}°, {}°)",
        lo.0,
        lo.1.round(),
        lo.2,
        hi.0,
        hi.1.round(),
        hi.2
    ))
}

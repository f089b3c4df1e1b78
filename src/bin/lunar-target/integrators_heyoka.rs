//! `integrators --problem crtbp-free-return | translunar-coast`: error against time of our
//! adaptive integrators on the two problems `benches/heyoka_compare.py` compares with heyoka's Taylor integrator.
//!
//! - `crtbp-free-return`: the CRTBP 0Ai free return, TLI to EEI (5.71 d; seed-001 §3.6).
//! - `translunar-coast`: seed-000's nominal coast, TLI to perilune (~3.5 d), Earth-centred ICRF,
//!   Earth, Moon and Sun point masses with the Moon and Sun from DE421 (our engine's own model).
//!
//! `--json` carries the problem (constants, start, span; for the coast, DE421's geocentric Moon
//! and Sun sampled over the span, which `benches/heyoka_compare.py` fits with Chebyshev series so that
//! heyoka flies the same model) and the reference end state, so the script measures both
//! integrators at equal accuracy in one run.

use crate::integrators::Problem;
use anyhow::Result;
use lunar_targeting::mission::tli::SeedSolveOptions;
use lunar_targeting::propagate::{IntegratorOptions, Method, Solution, propagate_state};
use lunar_targeting::{CoplanarTli, EpochTdb, SolveControl, Targeter};
use serde_json::{Value, json};
use std::time::Instant;

/// The reference: DOP853 at 1e-15 (its distance from the 2e-15 run is printed as its own
/// uncertainty).
const REFERENCE_TOLERANCE: f64 = 1e-15;

/// Samples of the coast's ephemeris, evenly spaced over the span, ends included.
const EPHEMERIS_SAMPLES: usize = 401;

/// `problem` is one of the two heyoka comparisons (not `two-body`).
pub fn run(problem: Problem, repeats: usize, as_json: bool) -> Result<()> {
    let targeter = Targeter::embedded_de421();
    let out = match problem {
        Problem::TranslunarCoast => translunar_coast(&targeter, repeats)?,
        Problem::CrtbpFreeReturn | Problem::TwoBody => crtbp_free_return(&targeter, repeats)?,
    };
    if as_json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print_table(&out);
    }
    Ok(())
}

fn crtbp_free_return(targeter: &Targeter, repeats: usize) -> Result<Value> {
    let fr = targeter.fixed_free_return()?;
    let crtbp = targeter.crtbp().crtbp;
    let (t0, tf, y0) = (fr.tli.time_s, fr.eei.time_s, fr.tli.state.to_vector6());
    let fly = |o: &IntegratorOptions| -> Result<Solution<6>> {
        Ok(propagate_state(&crtbp, t0, &y0, tf, &IntegratorOptions { max_steps: usize::MAX, ..*o }, &mut [])?)
    };
    let (reference, rows) = sweep(&fly, 14, repeats)?;
    Ok(json!({
        "problem": {
            "name": "crtbp-free-return",
            "description": format!(
                "CRTBP 0Ai free return (seed-001 §3.6), TLI to EEI ({:.4} d), dimensional barycentric rotating frame",
                (tf - t0) / 86_400.0
            ),
            "gm_earth_km3_s2": crtbp.gm_earth_km3_s2,
            "gm_moon_km3_s2": crtbp.gm_moon_km3_s2,
            "omega_rad_s": crtbp.omega_rad_s(),
            "earth_position_km": crtbp.earth_position_km().as_slice(),
            "moon_position_km": crtbp.moon_position_km().as_slice(),
            "t0_s": t0,
            "tf_s": tf,
            "state0": y0.as_slice(),
        },
        "reference": reference,
        "rows": rows,
    }))
}

fn translunar_coast(targeter: &Targeter, repeats: usize) -> Result<Value> {
    let nominal = CoplanarTli::seed000_nominal();
    let from_seed_guess = CoplanarTli {
        options: SeedSolveOptions { initial_guess: Some(vec![3.1034, 124.4]), ..nominal.options.clone() },
        ..nominal.clone()
    };
    let solution = targeter.coplanar_tli(&from_seed_guess, &mut SolveControl::default())?;
    let dynamics = targeter.predictor(nominal.model).dynamics.clone();
    let t0 = solution.burn.ignition_epoch.tdb_seconds();
    let tf = solution.perilune.epoch.tdb_seconds();
    let y0 = solution.burn.post_burn_state().to_vector6();
    let fly = |o: &IntegratorOptions| -> Result<Solution<6>> {
        Ok(propagate_state(&dynamics, t0, &y0, tf, &IntegratorOptions { max_steps: usize::MAX, ..*o }, &mut [])?)
    };
    // 1e-14 is not measured: its error (6e-8 km) is within 2× the reference's own uncertainty.
    let (reference, rows) = sweep(&fly, 13, repeats)?;
    let mut times = Vec::with_capacity(EPHEMERIS_SAMPLES);
    let (mut moon, mut sun) = (Vec::new(), Vec::new());
    for k in 0..EPHEMERIS_SAMPLES {
        let t = t0 + (tf - t0) * k as f64 / (EPHEMERIS_SAMPLES - 1) as f64;
        let (m, s) = dynamics.ephemeris.geocentric_moon_sun(EpochTdb::from_tdb_seconds(t)?)?;
        times.push(t);
        moon.push([m.x, m.y, m.z]);
        sun.push([s.x, s.y, s.z]);
    }
    Ok(json!({
        "problem": {
            "name": "translunar-coast",
            "description": format!(
                "seed-000 nominal coast, TLI to perilune ({:.4} d), Earth-centred ICRF, Earth + Moon + Sun point masses, \
                 Moon and Sun from DE421",
                (tf - t0) / 86_400.0
            ),
            "gm_earth_km3_s2": dynamics.gm_earth_km3_s2,
            "gm_moon_km3_s2": dynamics.gm_moon_km3_s2,
            "gm_sun_km3_s2": dynamics.gm_sun_km3_s2,
            "t0_s": t0,
            "tf_s": tf,
            "state0": y0.as_slice(),
            "ephemeris_samples": { "t_s": times, "moon_km": moon, "sun_km": sun },
        },
        "reference": reference,
        "rows": rows,
    }))
}

/// The reference, then DOP853 and DOPRI5 at 1e-8 … 10^-`tightest`, each the median of
/// `repeats` runs.
fn sweep(
    fly: &dyn Fn(&IntegratorOptions) -> Result<Solution<6>>,
    tightest: i32,
    repeats: usize,
) -> Result<(Value, Vec<Value>)> {
    let reference = fly(&IntegratorOptions::adaptive(Method::Dop853, REFERENCE_TOLERANCE))?;
    let check = fly(&IntegratorOptions::adaptive(Method::Dop853, 2.0 * REFERENCE_TOLERANCE))?;
    let position_error = |s: &Solution<6>| (s.y.fixed_rows::<3>(0) - reference.y.fixed_rows::<3>(0)).norm();
    let mut rows = Vec::new();
    for method in [Method::Dop853, Method::Dopri5] {
        for k in 8..=tightest {
            let tol = 10f64.powi(-k);
            let options = IntegratorOptions::adaptive(method, tol);
            let mut times = Vec::new();
            let mut last = None;
            for _ in 0..repeats.max(1) {
                let start = Instant::now();
                let sol = fly(&options)?;
                times.push(start.elapsed().as_secs_f64());
                last = Some(sol);
            }
            times.sort_by(f64::total_cmp);
            let sol = last.expect("at least one run");
            rows.push(json!({
                "method": method.name(),
                "tolerance": tol,
                "accepted_steps": sol.stats.accepted_steps,
                "function_evaluations": sol.stats.function_evaluations,
                "median_time_s": times[times.len() / 2],
                "position_error_km": position_error(&sol),
            }));
        }
    }
    let reference = json!({
        "method": "dop853",
        "tolerance": REFERENCE_TOLERANCE,
        "state": reference.y.as_slice(),
        "uncertainty_km": position_error(&check),
    });
    Ok((reference, rows))
}

fn print_table(out: &Value) {
    let (p, reference) = (&out["problem"], &out["reference"]);
    println!(
        "{}; reference DOP853 at {REFERENCE_TOLERANCE:e} (±{:.1e} km)",
        p["description"].as_str().unwrap_or(""),
        reference["uncertainty_km"].as_f64().unwrap_or(f64::NAN)
    );
    println!(
        "{:<7} {:>9} {:>7} {:>11} {:>13} {:>16}",
        "method", "tolerance", "steps", "evaluations", "median time", "position error"
    );
    for r in out["rows"].as_array().into_iter().flatten() {
        println!(
            "{:<7} {:>9.0e} {:>7} {:>11} {:>10.1} µs {:>13.2e} km",
            r["method"].as_str().unwrap_or(""),
            r["tolerance"].as_f64().unwrap_or(f64::NAN),
            r["accepted_steps"].as_u64().unwrap_or(0),
            r["function_evaluations"].as_u64().unwrap_or(0),
            r["median_time_s"].as_f64().unwrap_or(f64::NAN) * 1e6,
            r["position_error_km"].as_f64().unwrap_or(f64::NAN)
        );
    }
}

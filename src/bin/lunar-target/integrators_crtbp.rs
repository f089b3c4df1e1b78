//! `integrators --problem crtbp-free-return`: error against time of our adaptive integrators on
//! the CRTBP 0Ai free return, TLI to EEI (5.71 d; seed-001 §3.6), the problem issue 17 compares
//! with heyoka's Taylor integrator. `--json` carries the problem (constants, start, span) and
//! the reference end state, so `benches/heyoka_crtbp.py` flies the same problem in heyoka and
//! measures both at equal accuracy in one run.

use anyhow::Result;
use lunar_targeting::Targeter;
use lunar_targeting::propagate::{IntegratorOptions, Method, Solution, propagate_state};
use serde_json::json;
use std::time::Instant;

/// The reference: DOP853 at 1e-15 (its distance from the 2e-15 run is printed as its own
/// uncertainty).
const REFERENCE_TOLERANCE: f64 = 1e-15;

pub fn run(repeats: usize, as_json: bool) -> Result<()> {
    let targeter = Targeter::embedded_de421();
    let fr = targeter.fixed_free_return()?;
    let crtbp = targeter.crtbp().crtbp;
    let (t0, tf, y0) = (fr.tli.time_s, fr.eei.time_s, fr.tli.state.to_vector6());
    let fly = |o: &IntegratorOptions| -> Result<Solution<6>> {
        Ok(propagate_state(&crtbp, t0, &y0, tf, &IntegratorOptions { max_steps: usize::MAX, ..*o }, &mut [])?)
    };
    let reference = fly(&IntegratorOptions::adaptive(Method::Dop853, REFERENCE_TOLERANCE))?;
    let check = fly(&IntegratorOptions::adaptive(Method::Dop853, 2.0 * REFERENCE_TOLERANCE))?;
    let position_error = |s: &Solution<6>| (s.y.fixed_rows::<3>(0) - reference.y.fixed_rows::<3>(0)).norm();
    let mut rows = Vec::new();
    for method in [Method::Dop853, Method::Dopri5] {
        for k in 8..=14 {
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
    let out = json!({
        "problem": {
            "name": "crtbp-free-return",
            "description": "CRTBP 0Ai free return (seed-001 §3.6), TLI to EEI, dimensional barycentric rotating frame",
            "gm_earth_km3_s2": crtbp.gm_earth_km3_s2,
            "gm_moon_km3_s2": crtbp.gm_moon_km3_s2,
            "omega_rad_s": crtbp.omega_rad_s(),
            "earth_position_km": crtbp.earth_position_km().as_slice(),
            "moon_position_km": crtbp.moon_position_km().as_slice(),
            "t0_s": t0,
            "tf_s": tf,
            "state0": y0.as_slice(),
        },
        "reference": {
            "method": "dop853",
            "tolerance": REFERENCE_TOLERANCE,
            "state": reference.y.as_slice(),
            "uncertainty_km": position_error(&check),
        },
        "rows": rows,
    });
    if as_json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "CRTBP 0Ai free return, TLI to EEI ({:.4} d); reference DOP853 at {REFERENCE_TOLERANCE:e} (±{:.1e} km)",
        (tf - t0) / 86_400.0,
        position_error(&check)
    );
    println!(
        "{:<7} {:>9} {:>7} {:>11} {:>13} {:>16}",
        "method", "tolerance", "steps", "evaluations", "median time", "position error"
    );
    for r in &rows {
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
    Ok(())
}

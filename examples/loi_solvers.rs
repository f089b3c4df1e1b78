//! The NLP-solver comparison of ARCHITECTURE.md ("The NLP solver"): sqp-craft's SQP against
//! IPOPT on the real LOI problems, from the two-body estimate, without the careful retry, over
//! the seed's LLO and a 30°/30° grid of LLOs. Needs the system's libipopt:
//!
//! ```text
//! apt-get install coinor-libipopt-dev
//! cargo run --release --features ipopt --example loi_solvers
//! ```

use lunar_targeting::mission::loi::{
    FreeReturnLimits, LoiFreeReturn, LoiLimits, LoiSolveOptions, LoiSolver, optimize_loi, two_body_estimate,
};
use lunar_targeting::{LunarOrbit, SolveControl, Targeter};
use std::time::Instant;

fn main() {
    let targeter = Targeter::embedded_de421();
    let (m, fr) = (targeter.crtbp(), targeter.fixed_free_return().expect("the fixed free return"));
    let mut llos = vec![LunarOrbit::SEED_EXAMPLE];
    for node in (0..360).step_by(30) {
        for inclination in [90.0, 120.0, 150.0, 180.0] {
            llos.push(LunarOrbit {
                node_longitude_deg: node as f64,
                inclination_deg: inclination,
                ..LunarOrbit::SEED_EXAMPLE
            });
        }
    }
    for (name, kind) in
        [("fixed", LoiFreeReturn::Fixed), ("general", LoiFreeReturn::General(FreeReturnLimits::default()))]
    {
        for (solver_name, solver) in [("sqp-craft", LoiSolver::SqpCraft), ("ipopt", LoiSolver::Ipopt)] {
            for careful in [false, true] {
                let mut options = LoiSolveOptions { solver, retry_carefully: false, ..LoiSolveOptions::default() };
                if careful {
                    options = options.careful();
                }
                let (mut converged, mut iterations, mut evaluations, mut seconds) =
                    (0, Vec::new(), Vec::new(), Vec::new());
                let mut seed_case = String::new();
                for (k, llo) in llos.iter().enumerate() {
                    let e = two_body_estimate(m, &fr, llo, 10_000.0).expect("an estimate");
                    let t = Instant::now();
                    let r =
                        optimize_loi(m, &fr, &e, kind, LoiLimits::default(), &options, &mut SolveControl::default());
                    let dt = t.elapsed().as_secs_f64();
                    match &r {
                        Ok(o) => {
                            converged += 1;
                            iterations.push(o.iterations as f64);
                            evaluations.push((o.function_evaluations + o.derivative_evaluations) as f64);
                            seconds.push(dt);
                            if k == 0 {
                                seed_case = format!(
                                    "{:.2} m/s, {} iterations, {} + {} evaluations, {:.3} s",
                                    o.total_dv_km_s * 1e3,
                                    o.iterations,
                                    o.function_evaluations,
                                    o.derivative_evaluations,
                                    dt
                                );
                            }
                        }
                        Err(e) if k == 0 => seed_case = format!("failed: {e}"),
                        Err(_) => {}
                    }
                }
                let median = |v: &mut Vec<f64>| {
                    v.sort_by(f64::total_cmp);
                    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
                };
                println!(
                    "{name:<8} {solver_name:<10} {:<8} converged {converged:>2}/{}  median iterations {:>5.0}  evaluations {:>5.0}  time {:.3} s  | seed LLO: {seed_case}",
                    if careful { "careful" } else { "plain" },
                    llos.len(),
                    median(&mut iterations),
                    median(&mut evaluations),
                    median(&mut seconds),
                );
            }
        }
    }
}

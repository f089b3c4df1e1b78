//! `integrators`: error versus work on the Earth–Moon two-body problem, as seed-000 Figs. 4–8.
//!
//! The Moon's DE421 geocentric state at 2010-01-01 00:00 TDB starts a Kepler orbit under
//! μ = μ_E + μ_M (Eq. 33); after one period (Eq. 37) the exact solution returns to the start,
//! so the errors are Eqs. (38)–(39) and the angular-momentum error Eqs. (35)–(36).

use crate::svg::{Series, log_log_chart};
use anyhow::Result;
use clap::{Args, ValueEnum};
use lunar_targeting::astro::constants::de421::{GM_EARTH_KM3_S2, GM_MOON_KM3_S2};
use lunar_targeting::astro::ephemeris::{Ephemeris, KernelSet};
use lunar_targeting::astro::forces::TwoBody;
use lunar_targeting::astro::{Body, EpochTdb};
use lunar_targeting::propagate::integrator::IntegrationStats;
use lunar_targeting::propagate::{IntegratorOptions, Method, propagate_state};
use nalgebra::{SVector, Vector3};
use std::path::PathBuf;
use std::time::Instant;

/// Which problem `integrators` measures.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Problem {
    /// The Earth–Moon two-body orbit over one period (seed-000 Figs. 4–8): CSV + SVG.
    TwoBody,
    /// The CRTBP 0Ai free return, TLI to EEI (compared with heyoka in `benches/heyoka_compare.py`): a table, or
    /// `--json` for `benches/heyoka_compare.py`.
    CrtbpFreeReturn,
    /// Seed-000's nominal coast, TLI to perilune, Earth + Moon + Sun point masses from DE421
    /// (the second comparison with heyoka): a table, or `--json` for `benches/heyoka_compare.py`.
    TranslunarCoast,
}

#[derive(Args)]
pub struct IntegratorsArgs {
    #[arg(long, value_enum, default_value_t = Problem::TwoBody)]
    problem: Problem,
    /// JSON instead of the table (`--problem crtbp-free-return | translunar-coast`).
    #[arg(long)]
    json: bool,
    /// CSV output.
    #[arg(long, default_value = "integrators.csv")]
    csv: PathBuf,
    /// SVG chart of position error against computation time.
    #[arg(long, default_value = "integrators.svg")]
    svg: PathBuf,
    /// Timing repetitions per point (the median is reported).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
}

/// Seed-000 Eq. (37): T = 2π μ [2μ/r − v²]^(-3/2).
pub fn kepler_period_s(mu: f64, r: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
    2.0 * std::f64::consts::PI * mu * (2.0 * mu / r.norm() - v.norm_squared()).powf(-1.5)
}

pub struct Row {
    pub method: Method,
    pub setting: f64,
    pub stats: IntegrationStats,
    pub median_time_s: f64,
    pub position_error_km: f64,
    pub velocity_error_km_s: f64,
    pub angular_momentum_error_km2_s: f64,
}

pub fn run(a: IntegratorsArgs) -> Result<()> {
    if a.problem != Problem::TwoBody {
        return crate::integrators_heyoka::run(a.problem, a.repeats, a.json);
    }
    anyhow::ensure!(!a.json, "--json is for --problem crtbp-free-return or translunar-coast");
    let de = KernelSet::embedded_de421();
    let t0 = EpochTdb::parse("2010-01-01T00:00:00 TDB")?;
    let s0 = de.state(Body::Moon, Body::Earth, t0)?;
    let mu = GM_EARTH_KM3_S2 + GM_MOON_KM3_S2;
    let period = kepler_period_s(mu, &s0.position_km, &s0.velocity_km_s);
    let dynamics = TwoBody { gm_km3_s2: mu };
    let y0 = s0.to_vector6();
    let h0 = s0.position_km.cross(&s0.velocity_km_s);
    let mut rows = Vec::new();
    let fixed = [
        (Method::Rk1, 2.0, 6.5),
        (Method::Rk2, 2.0, 5.5),
        (Method::Rk3, 2.0, 5.0),
        (Method::Rk4, 1.5, 4.5),
        (Method::Rk5, 1.5, 4.0),
    ];
    let mut jobs: Vec<(Method, IntegratorOptions, f64)> = Vec::new();
    for (m, lo, hi) in fixed {
        let mut e = lo;
        while e <= hi + 1e-9 {
            let steps = 10f64.powf(e).round();
            let opts = IntegratorOptions { max_steps: usize::MAX, ..IntegratorOptions::fixed(m, period / steps) };
            jobs.push((m, opts, steps));
            e += 0.25;
        }
    }
    for m in [Method::Dopri5, Method::Dop853] {
        for k in 3..=13 {
            let tol = 10f64.powi(-k);
            jobs.push((m, IntegratorOptions::adaptive(m, tol), tol));
        }
    }
    for (m, opt, setting) in jobs {
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..a.repeats.max(1) {
            let start = Instant::now();
            let sol = propagate_state(&dynamics, 0.0, &y0, period, &opt, &mut [])?;
            times.push(start.elapsed().as_secs_f64());
            last = Some(sol);
        }
        times.sort_by(f64::total_cmp);
        let sol = last.expect("at least one run");
        let y: SVector<f64, 6> = sol.y;
        let r = Vector3::new(y[0], y[1], y[2]);
        let v = Vector3::new(y[3], y[4], y[5]);
        rows.push(Row {
            method: m,
            setting,
            stats: sol.stats,
            median_time_s: times[times.len() / 2],
            position_error_km: (r - s0.position_km).norm(),
            velocity_error_km_s: (v - s0.velocity_km_s).norm(),
            angular_momentum_error_km2_s: (r.cross(&v) - h0).norm(),
        });
    }
    let mut csv = String::from(
        "method,steps_or_tolerance,accepted_steps,rejected_steps,function_evaluations,median_time_s,position_error_km,velocity_error_km_s,angular_momentum_error_km2_s\n",
    );
    for r in &rows {
        csv += &format!(
            "{},{:e},{},{},{},{:e},{:e},{:e},{:e}\n",
            r.method.name(),
            r.setting,
            r.stats.accepted_steps,
            r.stats.rejected_steps,
            r.stats.function_evaluations,
            r.median_time_s,
            r.position_error_km,
            r.velocity_error_km_s,
            r.angular_momentum_error_km2_s
        );
    }
    std::fs::write(&a.csv, csv)?;
    let methods = [Method::Rk1, Method::Rk2, Method::Rk3, Method::Rk4, Method::Rk5, Method::Dopri5, Method::Dop853];
    let series: Vec<Series> = methods
        .iter()
        .map(|m| Series {
            label: m.name().to_string(),
            points: rows
                .iter()
                .filter(|r| r.method == *m)
                .map(|r| (r.median_time_s, r.position_error_km * 1000.0))
                .collect(),
        })
        .collect();
    std::fs::write(
        &a.svg,
        log_log_chart(
            "Position error after one period vs computation time (seed-000 Figs. 4-8)",
            "median computation time (s)",
            "position error (m)",
            &series,
        ),
    )?;
    println!(
        "period {:.6} d; {} runs; wrote {} and {}",
        period / 86400.0,
        rows.len(),
        a.csv.display(),
        a.svg.display()
    );
    for m in methods {
        if let Some(best) =
            rows.iter().filter(|r| r.method == m).min_by(|x, y| x.position_error_km.total_cmp(&y.position_error_km))
        {
            println!(
                "  {:<7} best position error {:.3e} m with {} evaluations in {:.3e} s",
                m.name(),
                best.position_error_km * 1000.0,
                best.stats.function_evaluations,
                best.median_time_s
            );
        }
    }
    Ok(())
}

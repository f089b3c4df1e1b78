//! `loi robustness`: single cold LOI requests at LLOs drawn at random, the way a rig asks, and
//! how many reach an optimum, at what cost and in what time — from the atlas (the default start)
//! and, with `--compare`, from the two-body estimate alone in the same run (the baseline).

use super::optimize::FreeReturnKind;
use anyhow::Result;
use clap::Args;
use lunar_targeting::mission::loi::atlas::{LoiStart, SearchedLoi};
use lunar_targeting::{LoiError, LoiOptions, LunarOrbit, SolveControl, Targeter};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

#[derive(Args)]
pub struct RobustnessArgs {
    #[arg(long, value_enum, default_value = "general")]
    free_return: FreeReturnKind,
    /// LLOs to draw: Ω uniform in [0°, 360°), i uniform in [90°, 180°], at 100 km.
    #[arg(long, default_value_t = 200)]
    count: usize,
    /// Seed of the draw (SplitMix64).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Also solve every LLO from the two-body estimate alone (the seed's start), in this run.
    #[arg(long)]
    compare: bool,
    /// Solver threads (default: the machine's cores); each request is one solve on one thread.
    #[arg(long)]
    workers: Option<usize>,
    /// Atlas cells each request starts from (the nearest; the façade's default is 4).
    #[arg(long, default_value_t = lunar_targeting::mission::loi::atlas::DEFAULT_ATLAS_STARTS)]
    atlas_starts: usize,
    /// Write one CSV line per LLO and start here.
    #[arg(long)]
    csv: Option<PathBuf>,
}

/// SplitMix64 (Steele, Lea and Flood 2014): the draw is the same on every machine.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// One request's outcome and its wall time.
struct Outcome {
    result: Result<SearchedLoi, LoiError>,
    seconds: f64,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((p / 100.0) * (sorted.len() - 1) as f64).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

fn summary(name: &str, outcomes: &[Outcome]) -> String {
    let solved: Vec<&SearchedLoi> = outcomes.iter().filter_map(|o| o.result.as_ref().ok()).collect();
    let mut times: Vec<f64> = outcomes.iter().map(|o| o.seconds).collect();
    times.sort_by(f64::total_cmp);
    let mut iterations: Vec<f64> = solved.iter().map(|s| s.work.iterations as f64).collect();
    iterations.sort_by(f64::total_cmp);
    let from_atlas = solved.iter().filter(|s| matches!(s.start, LoiStart::Atlas { .. })).count();
    let miss_km = solved.iter().map(|s| s.optimum.recheck.forward_llo_miss_km).fold(0.0, f64::max);
    format!(
        "{name:<9} solved {}/{} ({:.1} %); time median {:.3} s, p90 {:.3} s, p99 {:.3} s, max {:.3} s; \
         iterations (all attempts) median {:.0}, p90 {:.0}; started from the atlas {from_atlas}, the estimate {}; \
         largest LLO miss re-flown from TLI {miss_km:.2e} km",
        solved.len(),
        outcomes.len(),
        100.0 * solved.len() as f64 / outcomes.len().max(1) as f64,
        percentile(&times, 50.0),
        percentile(&times, 90.0),
        percentile(&times, 99.0),
        times.last().copied().unwrap_or(f64::NAN),
        percentile(&iterations, 50.0),
        percentile(&iterations, 90.0),
        solved.len() - from_atlas,
    )
}

pub fn run(a: RobustnessArgs) -> Result<()> {
    anyhow::ensure!(a.count > 0, "--count must be at least 1");
    let mut rng = SplitMix64(a.seed);
    let llos: Vec<LunarOrbit> = (0..a.count)
        .map(|_| LunarOrbit {
            altitude_km: 100.0,
            node_longitude_deg: rng.uniform(0.0, 360.0),
            inclination_deg: rng.uniform(90.0, 180.0),
        })
        .collect();
    let targeter = Targeter::embedded_de421();
    let free_return = targeter.fixed_free_return()?;
    let kind = a.free_return.kind();
    let workers = a.workers.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let mut starts = vec![("atlas", true)];
    if a.compare {
        starts.push(("estimate", false));
    }
    println!(
        "{} LLOs at 100 km drawn with seed {} (Ω uniform in [0°, 360°), i uniform in [90°, 180°]), {}, one cold \
         request each on {workers} threads",
        a.count,
        a.seed,
        a.free_return.describe()
    );
    let mut all: Vec<Vec<Outcome>> = Vec::new();
    for &(_, use_atlas) in &starts {
        let options = LoiOptions { use_atlas, atlas_starts: a.atlas_starts, ..LoiOptions::default() };
        let next = AtomicUsize::new(0);
        let outcomes: Mutex<Vec<Option<Outcome>>> = Mutex::new((0..llos.len()).map(|_| None).collect());
        std::thread::scope(|s| {
            for _ in 0..workers {
                s.spawn(|| {
                    loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(llo) = llos.get(k) else { break };
                        let started = Instant::now();
                        let result =
                            targeter.search_loi(&free_return, llo, kind, &options, &mut SolveControl::default());
                        let outcome = Outcome { result, seconds: started.elapsed().as_secs_f64() };
                        if let Ok(mut o) = outcomes.lock() {
                            o[k] = Some(outcome);
                        }
                    }
                });
            }
        });
        let outcomes = outcomes.into_inner().unwrap_or_else(|e| e.into_inner());
        all.push(outcomes.into_iter().map(|o| o.expect("every LLO solved or failed")).collect());
    }
    for ((name, _), outcomes) in starts.iter().zip(&all) {
        println!("{}", summary(name, outcomes));
        for (llo, o) in llos.iter().zip(outcomes) {
            if let Err(e) = &o.result {
                println!("  {name} failed at ({:.3}°, {:.3}°): {e}", llo.node_longitude_deg, llo.inclination_deg);
            }
        }
    }
    if let [atlas, estimate] = &all[..] {
        let (mut cheaper, mut dearer, mut most_cheaper, mut most_dearer) = (0, 0, 0.0f64, 0.0f64);
        for (a, e) in atlas.iter().zip(estimate) {
            if let (Ok(a), Ok(e)) = (&a.result, &e.result) {
                let d = (a.optimum.total_dv_km_s - e.optimum.total_dv_km_s) * 1e3;
                if d < -0.1 {
                    cheaper += 1;
                    most_cheaper = most_cheaper.max(-d);
                } else if d > 0.1 {
                    dearer += 1;
                    most_dearer = most_dearer.max(d);
                }
            }
        }
        println!(
            "both solved: the atlas start cheaper by more than 0.1 m/s at {cheaper} LLOs (by up to {most_cheaper:.1} m/s), \
             dearer at {dearer} (by up to {most_dearer:.1} m/s)"
        );
    }
    if let Some(path) = &a.csv {
        let mut csv = String::from(
            "start,node_longitude_deg,inclination_deg,total_dv_m_s,from,attempts,iterations,seconds,failure\n",
        );
        for ((name, _), outcomes) in starts.iter().zip(&all) {
            for (llo, o) in llos.iter().zip(outcomes) {
                let (node, inc) = (llo.node_longitude_deg, llo.inclination_deg);
                match &o.result {
                    Ok(s) => {
                        let from = match s.start {
                            LoiStart::Atlas { node_longitude_deg, inclination_deg } => {
                                format!("atlas ({node_longitude_deg} {inclination_deg})")
                            }
                            LoiStart::Estimate => "estimate".into(),
                        };
                        let _ = writeln!(
                            csv,
                            "{name},{node},{inc},{:.3},{from},{},{},{:.4},",
                            s.optimum.total_dv_km_s * 1e3,
                            s.work.attempts,
                            s.work.iterations,
                            o.seconds
                        );
                    }
                    Err(e) => {
                        let _ = writeln!(
                            csv,
                            "{name},{node},{inc},,,,,{:.4},\"{}\"",
                            o.seconds,
                            e.to_string().replace('"', "'")
                        );
                    }
                }
            }
        }
        std::fs::write(path, csv)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

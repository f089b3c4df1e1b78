//! The optimal LOI over a grid of LLO orientations (Ω, i) (seed-001 Figs. 5.9, 5.15–5.16,
//! 5.18), fanned out over worker threads.
//!
//! Each worker takes one node longitude Ω at a time and walks its inclinations in order. Every
//! cell is started from its own two-body estimate and, when the previous inclination of the
//! column was solved, also from that optimum (a warm start); the cheaper of the two optima is
//! kept and the start that found it is reported. Repair passes then sweep every row (along Ω)
//! and then every column (along i), forward and back, solving each cell that failed or costs
//! more than its neighbour again from that neighbour, through halfway LLOs where the direct
//! warm start fails. The two-body estimate is poor near Ω ≈ 100° and 280° (Fig. 5.4's ridges),
//! and at i = 90° it lands on a dearer family for some Ω that only a neighbour's optimum leaves.
//! Each pass reads only what the one before it wrote, so the result does not depend on the
//! number of workers or their timing.

use super::ephemeris::{
    EphemerisGoal, EphemerisLoi, EphemerisLoiModel, LunarBurns, SteeredLoi, optimize_ephemeris_loi,
    optimize_ephemeris_loi_from, optimize_finite_burns,
};
use super::{
    LoiError, LoiFreeReturn, LoiLimits, LoiSolveOptions, LoiWarmStart, LunarOrbit, OptimalLoi, optimize_loi,
    optimize_loi_from, optimize_loi_from_start, two_body_estimate,
};
use crate::mission::burn::Engine;
use crate::mission::free_return::{CrtbpModel, FreeReturn};
use crate::solve::SolveControl;
use serde::Serialize;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Which start led to a cell's optimum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ScanStart {
    /// The cell's own two-body estimate (§5.1).
    Estimate,
    /// The optimum of the previous inclination in the same column.
    Neighbour,
    /// The optimum of a neighbouring node longitude, in the row repair.
    NodeNeighbour,
    /// The optimum of a neighbouring inclination, in the column repair (either direction).
    InclinationNeighbour,
}

/// One cell of the grid.
#[derive(Debug)]
pub struct ScanCell {
    pub llo: LunarOrbit,
    /// The optimum and the start that found it, or why neither start reached one.
    pub outcome: Result<(OptimalLoi, ScanStart), String>,
}

/// The grid, `cells[node][inclination]`.
#[derive(Debug)]
pub struct LoiScan {
    pub node_longitudes_deg: Vec<f64>,
    pub inclinations_deg: Vec<f64>,
    pub cells: Vec<Vec<ScanCell>>,
}

impl LoiScan {
    /// The cheapest and the dearest solved cells.
    pub fn extremes(&self) -> Option<((LunarOrbit, f64), (LunarOrbit, f64))> {
        let solved =
            self.cells.iter().flatten().filter_map(|c| c.outcome.as_ref().ok().map(|(o, _)| (c.llo, o.total_dv_km_s)));
        let mut min: Option<(LunarOrbit, f64)> = None;
        let mut max: Option<(LunarOrbit, f64)> = None;
        for (llo, dv) in solved {
            if min.is_none_or(|(_, m)| dv < m) {
                min = Some((llo, dv));
            }
            if max.is_none_or(|(_, m)| dv > m) {
                max = Some((llo, dv));
            }
        }
        Some((min?, max?))
    }
}

/// What a scan needs besides the grid.
pub struct ScanSetup<'a> {
    pub model: &'a CrtbpModel,
    pub free_return: &'a FreeReturn,
    pub altitude_km: f64,
    pub capture_apolune_radius_km: f64,
    pub kind: LoiFreeReturn,
    pub limits: LoiLimits,
    pub options: LoiSolveOptions,
}

/// Solves every (Ω, i) on `workers` threads. `progress(done, total)` is called after each cell
/// (from the worker that solved it); a set `cancel` flag ends every running solve and leaves
/// the unsolved cells with a "canceled" outcome.
pub fn scan(
    setup: &ScanSetup<'_>,
    node_longitudes_deg: &[f64],
    inclinations_deg: &[f64],
    workers: usize,
    cancel: Option<&AtomicBool>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> LoiScan {
    scan_cells(setup, node_longitudes_deg, inclinations_deg, workers, cancel, &|c: &CellDone<'_>| {
        progress(c.done, c.total)
    })
}

/// A cell of the first pass, as soon as its worker has solved it.
pub struct CellDone<'a> {
    /// Cells finished so far, this one included, and the grid's size.
    pub done: usize,
    pub total: usize,
    pub node_index: usize,
    pub inclination_index: usize,
    pub cell: &'a ScanCell,
}

/// [`scan`], telling `on_cell` each first-pass cell (from the worker that solved it, in the
/// order the workers finish them: a caller that needs a fixed order sorts by index).
pub fn scan_cells(
    setup: &ScanSetup<'_>,
    node_longitudes_deg: &[f64],
    inclinations_deg: &[f64],
    workers: usize,
    cancel: Option<&AtomicBool>,
    on_cell: &(dyn Fn(&CellDone<'_>) + Sync),
) -> LoiScan {
    let total = node_longitudes_deg.len() * inclinations_deg.len();
    let next_column = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let columns: Mutex<Vec<Option<Vec<ScanCell>>>> = Mutex::new((0..node_longitudes_deg.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| {
                loop {
                    let k = next_column.fetch_add(1, Ordering::Relaxed);
                    let Some(&node) = node_longitudes_deg.get(k) else { break };
                    let column = solve_column(setup, node, inclinations_deg, cancel, &|j, cell| {
                        let done = done.fetch_add(1, Ordering::Relaxed) + 1;
                        on_cell(&CellDone { done, total, node_index: k, inclination_index: j, cell })
                    });
                    if let Ok(mut c) = columns.lock() {
                        c[k] = Some(column);
                    }
                }
            });
        }
    });
    let mut cells: Vec<Vec<ScanCell>> =
        columns.into_inner().unwrap_or_default().into_iter().map(Option::unwrap_or_default).collect();
    repair(setup, &mut cells, workers, cancel);
    LoiScan { node_longitudes_deg: node_longitudes_deg.to_vec(), inclinations_deg: inclinations_deg.to_vec(), cells }
}

/// A cell of the DE421 pass.
#[derive(Clone, Debug)]
pub struct EphemerisCell {
    pub outcome: Result<EphemerisLoi, String>,
    /// True when a neighbouring cell's DE421 optimum was the better start (the repair).
    pub from_neighbour: bool,
}

/// A cell of the DE421 pass's first pass, as soon as its worker has solved it.
pub struct EphemerisCellDone<'a> {
    /// Cells finished so far, this one included, and the grid's size.
    pub done: usize,
    pub total: usize,
    pub node_index: usize,
    pub inclination_index: usize,
    pub outcome: &'a Result<EphemerisLoi, String>,
}

/// A DE421 optimum more than this above its CRTBP start is taken for another family and
/// solved again from its neighbours (the seed: 1.56 m/s apart on average).
const REPAIR_EXCESS_KM_S: f64 = 5e-3;

/// The DE421 pass (seed-001 §6.1.5, Fig. 6.2): every solved cell of a CRTBP scan from a general
/// free return, carried into the ephemeris model and optimised there, on `workers` threads;
/// then each cell that failed or costs more than 5 m/s above its CRTBP start is solved again
/// from each grid neighbour's first-pass optimum (those within 5 m/s of theirs), the cheapest
/// kept. Each pass reads only what the one before wrote, so the result does not depend on the
/// number of workers. `on_cell` sees each first-pass cell from the worker that solved it, in
/// the order the workers finish them. `result[node][inclination]`.
pub fn ephemeris_pass(
    model: &EphemerisLoiModel,
    crtbp: &CrtbpModel,
    crtbp_scan: &LoiScan,
    goal: EphemerisGoal,
    options: &LoiSolveOptions,
    workers: usize,
    cancel: Option<&AtomicBool>,
    on_cell: &(dyn Fn(&EphemerisCellDone<'_>) + Sync),
) -> Vec<Vec<EphemerisCell>> {
    let (columns, rows) = (crtbp_scan.cells.len(), crtbp_scan.cells.first().map_or(0, Vec::len));
    let crtbp_cost = |k: usize, j: usize| crtbp_scan.cells[k][j].outcome.as_ref().ok().map(|(o, _)| o.total_dv_km_s);
    let done = AtomicUsize::new(0);
    let first = in_parallel(columns * rows, workers, &|n| {
        let (k, j) = (n / rows, n % rows);
        let outcome = match &crtbp_scan.cells[k][j].outcome {
            Ok((start, _)) => {
                let mut report = |_: &crate::solve::IterationReport| {};
                let mut control = SolveControl::new(cancel, &mut report);
                optimize_ephemeris_loi(model, crtbp, start, goal, options, &mut control).map_err(|e| e.to_string())
            }
            Err(e) => Err(format!("no CRTBP optimum to start from: {e}")),
        };
        let done = done.fetch_add(1, Ordering::Relaxed) + 1;
        on_cell(&EphemerisCellDone {
            done,
            total: columns * rows,
            node_index: k,
            inclination_index: j,
            outcome: &outcome,
        });
        outcome
    });
    let good = |k: usize, j: usize| -> Option<&EphemerisLoi> {
        let o = first[k * rows + j].as_ref().ok()?;
        (o.total_dv_km_s <= crtbp_cost(k, j)? + REPAIR_EXCESS_KM_S).then_some(o)
    };
    let repaired = in_parallel(columns * rows, workers, &|n| {
        let (k, j) = (n / rows, n % rows);
        if good(k, j).is_some() || cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return None;
        }
        let llo = crtbp_scan.cells[k][j].llo;
        let neighbours = [(k.wrapping_sub(1), j), (k + 1, j), (k, j.wrapping_sub(1)), (k, j + 1)];
        let mut best: Option<EphemerisLoi> = None;
        for (kk, jj) in neighbours.into_iter().filter(|&(kk, jj)| kk < columns && jj < rows) {
            let Some(start) = good(kk, jj) else { continue };
            let mut report = |_: &crate::solve::IterationReport| {};
            let mut control = SolveControl::new(cancel, &mut report);
            let careful = options.careful();
            if let Ok(o) = optimize_ephemeris_loi_from(model, model, start, &llo, goal, &careful, &mut control) {
                if best.as_ref().is_none_or(|b| o.total_dv_km_s < b.total_dv_km_s) {
                    best = Some(o);
                }
            }
        }
        best
    });
    let mut first = first.into_iter();
    let mut repaired = repaired.into_iter();
    (0..columns)
        .map(|_| {
            (0..rows)
                .map(|_| {
                    let here = first.next().unwrap_or_else(|| Err("not solved".into()));
                    match (repaired.next().flatten(), here) {
                        (Some(r), Ok(h)) if r.total_dv_km_s < h.total_dv_km_s => {
                            EphemerisCell { outcome: Ok(r), from_neighbour: true }
                        }
                        (Some(r), Err(_)) => EphemerisCell { outcome: Ok(r), from_neighbour: true },
                        (_, h) => EphemerisCell { outcome: h, from_neighbour: false },
                    }
                })
                .collect()
        })
        .collect()
}

/// §6.2.2's linearly steered finite burns (three lunar burns, `engine`, `delivered_mass_kg` in
/// the LLO) for every solved cell of an ephemeris pass, on `workers` threads: the optimised
/// propellant map of Fig. 6.18. `on_cell(done, total)` after each cell; `result[node][inclination]`,
/// `None` where the cell had no impulsive optimum or the scan was canceled.
#[allow(clippy::too_many_arguments)]
pub fn steered_pass(
    model: &EphemerisLoiModel,
    cells: &[Vec<EphemerisCell>],
    engine: Engine,
    delivered_mass_kg: f64,
    goal: EphemerisGoal,
    options: &LoiSolveOptions,
    workers: usize,
    cancel: Option<&AtomicBool>,
    on_cell: &(dyn Fn(usize, usize) + Sync),
) -> Vec<Vec<Option<Result<SteeredLoi, String>>>> {
    let rows = cells.first().map_or(0, Vec::len);
    let total = cells.len() * rows;
    let done = AtomicUsize::new(0);
    let canceled = || cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let solved = in_parallel(total, workers, &|n| {
        let impulsive = cells[n / rows][n % rows].outcome.as_ref().ok().filter(|_| !canceled());
        let steered = impulsive.map(|impulsive| {
            let mut report = |_: &crate::solve::IterationReport| {};
            let mut control = SolveControl::new(cancel, &mut report);
            let lunar = LunarBurns::Three;
            optimize_finite_burns(model, impulsive, lunar, engine, delivered_mass_kg, goal, options, &mut control)
                .map_err(|e| e.to_string())
        });
        on_cell(done.fetch_add(1, Ordering::Relaxed) + 1, total);
        steered
    });
    let mut solved = solved.into_iter();
    cells.iter().map(|column| column.iter().map(|_| solved.next().flatten()).collect()).collect()
}

/// `solve(n)` for every n < `count` on `workers` threads, the results in order of n.
fn in_parallel<T: Send>(count: usize, workers: usize, solve: &(dyn Fn(usize) -> T + Sync)) -> Vec<T> {
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..count).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| {
                loop {
                    let n = next.fetch_add(1, Ordering::Relaxed);
                    if n >= count {
                        break;
                    }
                    let r = solve(n);
                    if let Ok(mut all) = results.lock() {
                        all[n] = Some(r);
                    }
                }
            });
        }
    });
    let all = results.into_inner().unwrap_or_else(|e| e.into_inner());
    all.into_iter().map(|r| r.expect("every index is solved once")).collect()
}

/// The repair passes: every inclination row, every node column, and every row again, one
/// line per worker. Each line is swept forward and back; a cell that failed or costs more than 1 m/s
/// above the cell just visited is solved again from that cell's optimum ([`continue_to`]), and
/// a cheaper optimum replaces it, so a good optimum travels along the line. A pass reads only
/// what the pass before it wrote, and a line is one worker's, so the result does not depend on
/// the number of workers.
fn repair(setup: &ScanSetup<'_>, cells: &mut [Vec<ScanCell>], workers: usize, cancel: Option<&AtomicBool>) {
    let (columns, rows) = (cells.len(), cells.first().map_or(0, Vec::len));
    let by_row: Vec<Vec<(usize, usize)>> = (0..rows).map(|j| (0..columns).map(|k| (k, j)).collect()).collect();
    let by_column: Vec<Vec<(usize, usize)>> = (0..columns).map(|k| (0..rows).map(|j| (k, j)).collect()).collect();
    sweep_lines(setup, cells, &by_row, ScanStart::NodeNeighbour, workers, cancel);
    sweep_lines(setup, cells, &by_column, ScanStart::InclinationNeighbour, workers, cancel);
    // Once more along Ω: what the columns found travels on along the rows.
    sweep_lines(setup, cells, &by_row, ScanStart::NodeNeighbour, workers, cancel);
}

/// One repair pass over disjoint `lines` of the grid (each a list of `(node, inclination)`
/// indices in order), each line swept forward and back by one worker.
fn sweep_lines(
    setup: &ScanSetup<'_>,
    cells: &mut [Vec<ScanCell>],
    lines: &[Vec<(usize, usize)>],
    start_kind: ScanStart,
    workers: usize,
    cancel: Option<&AtomicBool>,
) {
    let copy = |c: &ScanCell| ScanCell { llo: c.llo, outcome: c.outcome.clone() };
    // Copies of each line, so that each worker owns its line.
    let owned: Vec<Mutex<Vec<ScanCell>>> =
        lines.iter().map(|line| Mutex::new(line.iter().map(|&(k, j)| copy(&cells[k][j])).collect())).collect();
    let next = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| {
                loop {
                    let Some(line) = owned.get(next.fetch_add(1, Ordering::Relaxed)) else { break };
                    let Ok(mut line) = line.lock() else { break };
                    let n = line.len();
                    let order = (1..n).map(|k| (k - 1, k)).chain((0..n.saturating_sub(1)).rev().map(|k| (k + 1, k)));
                    for (from, to) in order {
                        let cost = |c: &ScanCell| c.outcome.as_ref().ok().map(|(o, _)| o.total_dv_km_s);
                        let (Some(there), here) = (cost(&line[from]), cost(&line[to])) else { continue };
                        if here.is_some_and(|h| h <= there + 1e-3) {
                            continue;
                        }
                        let Ok((start, _)) = &line[from].outcome else { continue };
                        let llo = line[to].llo;
                        if let Ok(o) = continue_to(setup, start, llo, CONTINUATION_HALVINGS, cancel) {
                            if here.is_none_or(|h| o.total_dv_km_s < h) {
                                line[to].outcome = Ok((o, start_kind));
                            }
                        }
                    }
                }
            });
        }
    });
    for (line, solved) in lines.iter().zip(owned) {
        let solved = solved.into_inner().unwrap_or_else(|e| e.into_inner());
        for (&(k, j), cell) in line.iter().zip(solved) {
            cells[k][j] = cell;
        }
    }
}

/// How many times a failed warm start in the repair is split in half: a 10° step becomes
/// steps of 1.25° at the finest. Measured on the general scan's (210°, 90°): the warm start
/// from (220°, 90°) fails at once (a line-search failure at 0.13 violation), while 1° steps
/// follow the cheaper family.
const CONTINUATION_HALVINGS: u32 = 3;

/// A halfway LLO's solve gets this share of the iteration and evaluation budgets: a short step
/// that needs more is not the way through.
const HALFWAY_BUDGET_SHARE: f64 = 0.3;

/// The optimum for `llo` warm-started from `from`, an optimum for a neighbouring LLO; when
/// that fails, continued through the LLO halfway between (the same split again, up to
/// `halvings` times, each halfway solve on a reduced budget). The error is the direct
/// attempt's.
fn continue_to(
    setup: &ScanSetup<'_>,
    from: &OptimalLoi,
    llo: LunarOrbit,
    halvings: u32,
    cancel: Option<&AtomicBool>,
) -> Result<OptimalLoi, LoiError> {
    let mut report = |_: &crate::solve::IterationReport| {};
    let mut control = SolveControl::new(cancel, &mut report);
    let from = LoiWarmStart::from_optimum(from);
    solve_halfway(setup, &from, llo, halvings, 1.0, &mut control, &mut 0)
}

/// [`continue_to`] from a warm start, on `budget_share` of the careful budgets, counting the
/// solves it starts in `attempts`.
pub(super) fn solve_halfway(
    setup: &ScanSetup<'_>,
    from: &LoiWarmStart,
    llo: LunarOrbit,
    halvings: u32,
    budget_share: f64,
    control: &mut SolveControl<'_>,
    attempts: &mut usize,
) -> Result<OptimalLoi, LoiError> {
    let mut careful = setup.options.careful();
    let share = |n: usize| ((n as f64 * budget_share).ceil() as usize).max(1);
    careful.nlp.max_iterations = share(careful.nlp.max_iterations);
    careful.nlp.max_evaluations = share(careful.nlp.max_evaluations);
    *attempts += 1;
    let direct = optimize_loi_from_start(
        setup.model,
        setup.free_return,
        &llo,
        from,
        setup.kind,
        setup.limits,
        &careful,
        control,
    );
    match direct {
        Err(e) if halvings > 0 && !control.is_canceled() => {
            let a = from.llo;
            // Halfway the short way round: 350° and 0° meet at 355°, not 175°.
            let node_step_deg = (llo.node_longitude_deg - a.node_longitude_deg + 180.0).rem_euclid(360.0) - 180.0;
            let halfway = LunarOrbit {
                altitude_km: llo.altitude_km,
                node_longitude_deg: (a.node_longitude_deg + 0.5 * node_step_deg).rem_euclid(360.0),
                inclination_deg: 0.5 * (a.inclination_deg + llo.inclination_deg),
            };
            let share = HALFWAY_BUDGET_SHARE;
            solve_halfway(setup, from, halfway, halvings - 1, share, control, attempts)
                .and_then(|h| {
                    let h = LoiWarmStart::from_optimum(&h);
                    solve_halfway(setup, &h, llo, halvings - 1, share, control, attempts)
                })
                .map_err(|_| e)
        }
        r => r,
    }
}

fn solve_column(
    setup: &ScanSetup<'_>,
    node_deg: f64,
    inclinations_deg: &[f64],
    cancel: Option<&AtomicBool>,
    tick: &dyn Fn(usize, &ScanCell),
) -> Vec<ScanCell> {
    let mut previous: Option<OptimalLoi> = None;
    let mut cells = Vec::with_capacity(inclinations_deg.len());
    for (j, &inclination_deg) in inclinations_deg.iter().enumerate() {
        let llo = LunarOrbit { altitude_km: setup.altitude_km, node_longitude_deg: node_deg, inclination_deg };
        let mut report = |_: &crate::solve::IterationReport| {};
        let mut control = SolveControl::new(cancel, &mut report);
        let from_estimate = two_body_estimate(setup.model, setup.free_return, &llo, setup.capture_apolune_radius_km)
            .and_then(|e| {
                optimize_loi(setup.model, setup.free_return, &e, setup.kind, setup.limits, &setup.options, &mut control)
            });
        let from_neighbour = previous.as_ref().map(|p| {
            optimize_loi_from(
                setup.model,
                setup.free_return,
                &llo,
                p,
                setup.kind,
                setup.limits,
                &setup.options.careful(),
                &mut control,
            )
        });
        let outcome = best(from_estimate, from_neighbour);
        previous = outcome.as_ref().ok().map(|(o, _)| o.clone());
        cells.push(ScanCell { llo, outcome });
        if let Some(cell) = cells.last() {
            tick(j, cell);
        }
    }
    cells
}

fn best(
    estimate: Result<OptimalLoi, LoiError>,
    neighbour: Option<Result<OptimalLoi, LoiError>>,
) -> Result<(OptimalLoi, ScanStart), String> {
    match (estimate, neighbour) {
        (Ok(a), Some(Ok(b))) if b.total_dv_km_s < a.total_dv_km_s => Ok((b, ScanStart::Neighbour)),
        (Ok(a), _) => Ok((a, ScanStart::Estimate)),
        (Err(_), Some(Ok(b))) => Ok((b, ScanStart::Neighbour)),
        (Err(a), None) => Err(a.to_string()),
        (Err(a), Some(Err(b))) => Err(format!("from the estimate: {a}; from the neighbour: {b}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::loi::fixed_free_return;

    /// A 2 × 2 corner of the seed's grid around its LLO: every cell solved, the seed's cell at
    /// oracle 26's 1206 m/s, progress reported once per cell, and the same bytes from one worker
    /// as from two (columns share nothing).
    #[test]
    fn a_small_scan_is_solved_and_does_not_depend_on_the_worker_count() {
        let (m, fr) = fixed_free_return();
        let setup = ScanSetup {
            model: &m,
            free_return: &fr,
            altitude_km: 100.0,
            capture_apolune_radius_km: 10_000.0,
            kind: LoiFreeReturn::Fixed,
            limits: LoiLimits::default(),
            options: LoiSolveOptions::default(),
        };
        let ticks = AtomicUsize::new(0);
        let progress = |_: usize, total: usize| {
            assert_eq!(total, 4);
            ticks.fetch_add(1, Ordering::Relaxed);
        };
        let costs = |workers: usize| {
            let s = scan(&setup, &[215.0, 225.0], &[110.0, 120.0], workers, None, &progress);
            s.cells
                .iter()
                .flatten()
                .map(|c| c.outcome.as_ref().map(|(o, _)| o.total_dv_km_s.to_bits()).map_err(Clone::clone))
                .collect::<Vec<_>>()
        };
        let (one, two) = (costs(1), costs(2));
        assert_eq!(one, two);
        assert_eq!(ticks.load(Ordering::Relaxed), 8);
        let seed_cell = f64::from_bits(*one[3].as_ref().unwrap());
        assert!((seed_cell * 1e3 - 1206.17).abs() < 0.05, "{seed_cell}");
        assert!(one.iter().all(Result::is_ok), "{one:?}");
    }

    /// The repair's continuation: from the general free return's optimum at (220°, 90°), a
    /// direct warm start into (217.5°, 90°) fails at once (a line-search failure at 0.13
    /// violation), and so does one halving (through 218.75°); the scan's three halvings reach
    /// the cheap family there, the optimum the cell's own estimate finds (1015.77 m/s).
    #[test]
    fn a_failed_warm_start_is_continued_through_the_llo_halfway() {
        // The CLI's model and free return (the knife's edge is in their bits).
        let targeter = crate::Targeter::embedded_de421();
        let fr = targeter.fixed_free_return().unwrap();
        let m = targeter.crtbp();
        let setup = ScanSetup {
            model: m,
            free_return: &fr,
            altitude_km: 100.0,
            capture_apolune_radius_km: 10_000.0,
            kind: LoiFreeReturn::General(crate::mission::loi::FreeReturnLimits::default()),
            limits: LoiLimits::default(),
            options: LoiSolveOptions::default(),
        };
        let llo = |node_longitude_deg| LunarOrbit { altitude_km: 100.0, node_longitude_deg, inclination_deg: 90.0 };
        let mut control = SolveControl::default();
        let estimate = two_body_estimate(m, &fr, &llo(220.0), 10_000.0).unwrap();
        let from = optimize_loi(m, &fr, &estimate, setup.kind, setup.limits, &setup.options, &mut control).unwrap();
        assert!((from.total_dv_km_s * 1e3 - 1003.8).abs() < 0.5, "{}", from.total_dv_km_s);
        assert!(continue_to(&setup, &from, llo(217.5), 0, None).is_err());
        let through = continue_to(&setup, &from, llo(217.5), CONTINUATION_HALVINGS, None).unwrap();
        assert!((through.total_dv_km_s * 1e3 - 1015.77).abs() < 0.5, "{}", through.total_dv_km_s);
        assert_eq!(through.plan.llo, llo(217.5));
    }
}

//! A scan request: the CRTBP LOI over an (Ω, i) grid, its columns solved on `workers` threads,
//! each finished cell told to the job's worker **in cell order** (so the progress stream, the
//! cancel point and the grid are the same in replay whatever the threads' timing).
//!
//! Cancel: the worker's stop rule raises the engine flag after a progress message; the cells
//! told before it are kept (first-pass outcomes), every other cell is `Canceled`, and the
//! repair pass does not run. A scan whose every cell was told has finished its first pass: its
//! repair runs to the end (a cancel then no longer changes the answer), so the grid does not
//! depend on when a late cancel arrived.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use lunar_proto as proto;

use super::engine::{Answer, Engine, JobError};
use crate::mission::loi::scan::{CellDone, ScanCell, ScanSetup, scan_cells};
use crate::mission::loi::{FreeReturnLimits, LoiFreeReturn, LoiLimits, LoiSolveOptions};
use crate::solve::Termination;

/// A finished first-pass cell as the progress stream tells it.
#[derive(Clone, Debug, PartialEq)]
pub struct CellReport {
    pub cell_index: usize,
    pub cell_count: usize,
    pub node_longitude_deg: f64,
    pub inclination_deg: f64,
    /// Σ|ΔV| of the optimum, or why there is none.
    pub outcome: Result<f64, String>,
    /// The optimum's NLP iterations and evaluations (0 without one).
    pub work: (usize, usize),
}

/// A scan's grid as the worker publishes it (without header and id).
#[derive(Clone, Debug, PartialEq)]
pub struct GridAnswer {
    pub node_longitudes: proto::GridAxis,
    pub inclinations: proto::GridAxis,
    pub cells: Vec<proto::CellOutcome>,
    pub reasons: Vec<String>,
}

impl GridAnswer {
    fn new(spec: &proto::ScanSpec) -> Self {
        Self {
            node_longitudes: spec.node_longitudes.clone(),
            inclinations: spec.inclinations.clone(),
            cells: Vec::new(),
            reasons: Vec::new(),
        }
    }

    /// A scan that never started: every cell Canceled.
    pub fn canceled(spec: &proto::ScanSpec) -> Self {
        let cells = (spec.node_longitudes.count as usize) * (spec.inclinations.count as usize);
        Self { cells: vec![proto::CellOutcome::Canceled; cells], ..Self::new(spec) }
    }

    /// Appends a cell; a failure's reason is stored once, the grid's last reason slot taking
    /// every reason beyond [`proto::MAX_SCAN_REASONS`].
    fn push(&mut self, outcome: &Result<f64, String>) {
        let cell = match outcome {
            Ok(dv) => proto::CellOutcome::Solved { total_dv_km_s: *dv },
            Err(reason) => {
                let reason = truncated(reason);
                let index = match self.reasons.iter().position(|r| *r == reason) {
                    Some(i) => i,
                    None if self.reasons.len() < proto::MAX_SCAN_REASONS => {
                        self.reasons.push(reason);
                        self.reasons.len() - 1
                    }
                    None => {
                        let last = proto::MAX_SCAN_REASONS - 1;
                        self.reasons[last] = "(more distinct reasons than a grid carries)".into();
                        last
                    }
                };
                proto::CellOutcome::Failed { reason_index: u32::try_from(index).unwrap_or(u32::MAX) }
            }
        };
        self.cells.push(cell);
    }
}

/// A reason cut to what a progress message or grid carries, at a character boundary.
pub fn truncated(reason: &str) -> String {
    let mut end = reason.len().min(proto::MAX_SCAN_REASON_BYTES);
    while !reason.is_char_boundary(end) {
        end -= 1;
    }
    reason[..end].to_string()
}

/// How often the releasing thread looks at the cancel flag while no cell finishes.
const CANCEL_POLL: std::time::Duration = std::time::Duration::from_millis(20);

fn summary(c: &ScanCell) -> Result<f64, String> {
    c.outcome.as_ref().map(|(o, _)| o.total_dv_km_s).map_err(Clone::clone)
}

fn work(c: &ScanCell) -> (usize, usize) {
    c.outcome.as_ref().map_or((0, 0), |(o, _)| (o.iterations, o.function_evaluations + o.derivative_evaluations))
}

impl Engine {
    /// Solves a scan on `workers` threads. `on_cell` sees each first-pass cell in cell order,
    /// on the calling thread, until `cancel` is raised (it may raise it itself).
    pub fn scan(
        &self,
        spec: &proto::ScanSpec,
        workers: usize,
        cancel: &AtomicBool,
        on_cell: &mut dyn FnMut(&CellReport),
    ) -> Result<Answer, JobError> {
        let nodes = spec.node_longitudes.values_deg();
        let inclinations = spec.inclinations.values_deg();
        let total = nodes.len() * inclinations.len();
        let free_return = self.fixed_free_return()?;
        let kind = match spec.free_return {
            proto::ScanFreeReturn::Fixed => LoiFreeReturn::Fixed,
            proto::ScanFreeReturn::General => LoiFreeReturn::General(FreeReturnLimits::default()),
        };
        let setup = ScanSetup {
            model: self.targeter().crtbp(),
            free_return,
            altitude_km: spec.llo_altitude_km,
            capture_apolune_radius_km: 10_000.0,
            kind,
            limits: LoiLimits::default(),
            options: LoiSolveOptions::default(),
        };
        // The solving threads stop on this one, raised only while cells are still untold.
        let stop_first_pass = AtomicBool::new(false);
        let mut told = Vec::with_capacity(total);
        let grid = std::thread::scope(|s| {
            let (tx, rx) = std::sync::mpsc::channel::<(usize, CellReport)>();
            let solver = s.spawn(|| {
                let tx = tx;
                let send = |c: &CellDone<'_>| {
                    let index = c.node_index * inclinations.len() + c.inclination_index;
                    let report = CellReport {
                        cell_index: index,
                        cell_count: total,
                        node_longitude_deg: c.cell.llo.node_longitude_deg,
                        inclination_deg: c.cell.llo.inclination_deg,
                        outcome: summary(c.cell),
                        work: work(c.cell),
                    };
                    let _ = tx.send((index, report));
                };
                scan_cells(&setup, &nodes, &inclinations, workers, Some(&stop_first_pass), &send)
            });
            let mut waiting: BTreeMap<usize, CellReport> = BTreeMap::new();
            loop {
                // A short wait, so that a cancel stops the solving threads without waiting for
                // the next cell to finish.
                match rx.recv_timeout(CANCEL_POLL) {
                    Ok((index, report)) => {
                        waiting.insert(index, report);
                    }
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                }
                while told.len() < total && !cancel.load(Ordering::Acquire) {
                    let Some(next) = waiting.remove(&told.len()) else { break };
                    on_cell(&next);
                    told.push((next.outcome, next.work));
                }
                if told.len() < total && cancel.load(Ordering::Acquire) {
                    stop_first_pass.store(true, Ordering::Release);
                }
            }
            solver.join()
        });
        let scan = grid.map_err(|_| JobError::Execution("a scan thread panicked".into()))?;
        let mut answer = GridAnswer::new(spec);
        let finished = told.len() == total;
        // The work of the optima kept in the grid.
        let mut kept_work = (0, 0);
        let mut keep = |outcome: &Result<f64, String>, w: (usize, usize)| {
            answer.push(outcome);
            kept_work = (kept_work.0 + w.0, kept_work.1 + w.1);
        };
        if finished {
            for cell in scan.cells.iter().flatten() {
                keep(&summary(cell), work(cell));
            }
        } else {
            for (outcome, w) in &told {
                keep(outcome, *w);
            }
            answer.cells.resize(total, proto::CellOutcome::Canceled);
        }
        let solved = answer.cells.iter().filter(|c| matches!(c, proto::CellOutcome::Solved { .. })).count();
        let failed = answer.cells.iter().filter(|c| matches!(c, proto::CellOutcome::Failed { .. })).count();
        let note = format!(
            "CRTBP LOI scan {} × {} at {:.1} km ({:?} free return): {solved} solved, {failed} failed, {} not run{}; \
             iterations and propagations are those of the optima kept",
            nodes.len(),
            inclinations.len(),
            spec.llo_altitude_km,
            spec.free_return,
            total - solved - failed,
            extremes(&answer),
        );
        Ok(Answer {
            converged: finished,
            termination: if finished { Termination::Converged } else { Termination::Canceled },
            iterations: kept_work.0,
            propagations: kept_work.1,
            notes: vec![note],
            perilune: None,
            command: None,
            plan: Vec::new(),
            grid: Some(answer),
        })
    }
}

/// "; min … at (Ω, i), max … at (Ω, i)" over the solved cells.
fn extremes(g: &GridAnswer) -> String {
    let (nodes, incs) = (g.node_longitudes.values_deg(), g.inclinations.values_deg());
    let solved = g.cells.iter().enumerate().filter_map(|(k, c)| match c {
        proto::CellOutcome::Solved { total_dv_km_s } => Some((k, *total_dv_km_s)),
        _ => None,
    });
    let (mut min, mut max): (Option<(usize, f64)>, Option<(usize, f64)>) = (None, None);
    for (k, dv) in solved {
        if min.is_none_or(|(_, m)| dv < m) {
            min = Some((k, dv));
        }
        if max.is_none_or(|(_, m)| dv > m) {
            max = Some((k, dv));
        }
    }
    let at = |k: usize| (nodes[k / incs.len()], incs[k % incs.len()]);
    match (min, max) {
        (Some((a, lo)), Some((b, hi))) => format!(
            "; min {:.3} m/s at ({}°, {}°), max {:.3} m/s at ({}°, {}°)",
            lo * 1e3,
            at(a).0,
            at(a).1,
            hi * 1e3,
            at(b).0,
            at(b).1
        ),
        _ => String::new(),
    }
}

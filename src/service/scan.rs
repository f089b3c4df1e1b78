//! A scan request: the LOI over an (Ω, i) grid, the CRTBP's (`TargetSpec::Scan`) or DE421's
//! (`TargetSpec::De421Scan`: the CRTBP scan from a general free return, then each solved cell
//! carried into DE421), solved on `workers` threads, each finished first-pass cell told to the
//! job's worker **in cell order** (so the progress stream, the cancel point and the grid are the
//! same in replay whatever the threads' timing). A DE421 scan tells the cells of its DE421 pass;
//! its CRTBP pass runs first, untold.
//!
//! Cancel: the worker's stop rule raises the engine flag after a progress message; the cells
//! told before it are kept (first-pass outcomes), every other cell is `Canceled`, and the
//! repair pass does not run. A scan whose every cell was told has finished its first pass: its
//! repair runs to the end (a cancel then no longer changes the answer), so the grid does not
//! depend on when a late cancel arrived.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use lunar_proto as proto;

use super::engine::{Answer, Engine, JobError, epoch};
use crate::astro::forces::SolarRadiationPressure;
use crate::mission::loi::ephemeris::{EphemerisGoal, EphemerisLoi, EphemerisLoiModel, ExtraForces};
use crate::mission::loi::scan::{CellDone, EphemerisCellDone, ScanCell, ScanSetup, ephemeris_pass, scan_cells};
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
    fn new(node_longitudes: &proto::GridAxis, inclinations: &proto::GridAxis) -> Self {
        Self {
            node_longitudes: node_longitudes.clone(),
            inclinations: inclinations.clone(),
            cells: Vec::new(),
            reasons: Vec::new(),
        }
    }

    /// A scan that never started: every cell Canceled.
    pub fn canceled(node_longitudes: &proto::GridAxis, inclinations: &proto::GridAxis) -> Self {
        let cells = (node_longitudes.count as usize) * (inclinations.count as usize);
        Self { cells: vec![proto::CellOutcome::Canceled; cells], ..Self::new(node_longitudes, inclinations) }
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

fn ephemeris_summary(o: &Result<EphemerisLoi, String>) -> Result<f64, String> {
    o.as_ref().map(|o| o.total_dv_km_s).map_err(Clone::clone)
}

fn ephemeris_work(o: &Result<EphemerisLoi, String>) -> (usize, usize) {
    o.as_ref().map_or((0, 0), |o| (o.iterations, o.function_evaluations + o.derivative_evaluations))
}

/// A finished cell, told by a solving thread: its index in the grid and its report.
type Tell<'a> = dyn Fn(usize, CellReport) + Sync + 'a;

/// Tells cell (node index, inclination index) of the grid `axes` (node-major).
fn tell_cell(
    tell: &Tell<'_>,
    axes: (&[f64], &[f64]),
    (k, j): (usize, usize),
    outcome: Result<f64, String>,
    work: (usize, usize),
) {
    let index = k * axes.1.len() + j;
    let report = CellReport {
        cell_index: index,
        cell_count: axes.0.len() * axes.1.len(),
        node_longitude_deg: axes.0[k],
        inclination_deg: axes.1[j],
        outcome,
        work,
    };
    tell(index, report);
}

/// What a scan's solving threads hand back: every cell's final outcome and work (after the
/// repair), node-major.
type FinalCells = Vec<(Result<f64, String>, (usize, usize))>;

/// Runs `solve` on a scoped thread and tells its first-pass cells to `on_cell` in cell order on
/// this thread until `cancel` is raised; `solve` gets the sender and a flag raised (only while
/// cells are still untold) to stop its first pass. Then builds the grid: the final cells when
/// every cell was told, else the told ones and the rest `Canceled`.
fn in_cell_order(
    axes: (&proto::GridAxis, &proto::GridAxis),
    cancel: &AtomicBool,
    on_cell: &mut dyn FnMut(&CellReport),
    solve: &(dyn Fn(&Tell<'_>, &AtomicBool) -> FinalCells + Sync),
) -> Result<(GridAnswer, bool, (usize, usize)), JobError> {
    let total = (axes.0.count as usize) * (axes.1.count as usize);
    let stop_first_pass = AtomicBool::new(false);
    let mut told = Vec::with_capacity(total);
    let finals = std::thread::scope(|s| {
        let (tx, rx) = std::sync::mpsc::channel::<(usize, CellReport)>();
        let solver = s.spawn(|| {
            let tx = tx;
            let send = |index: usize, report: CellReport| {
                let _ = tx.send((index, report));
            };
            solve(&send, &stop_first_pass)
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
    let finals = finals.map_err(|_| JobError::Execution("a scan thread panicked".into()))?;
    let mut answer = GridAnswer::new(axes.0, axes.1);
    let finished = told.len() == total;
    // The work of the optima kept in the grid.
    let mut kept_work = (0, 0);
    for (outcome, w) in if finished { &finals } else { &told } {
        answer.push(outcome);
        kept_work = (kept_work.0 + w.0, kept_work.1 + w.1);
    }
    answer.cells.resize(total, proto::CellOutcome::Canceled);
    Ok((answer, finished, kept_work))
}

/// The answer of a scan: its grid and a note of what was solved.
fn scan_answer(title: String, answer: GridAnswer, finished: bool, kept_work: (usize, usize)) -> Answer {
    let total = answer.cells.len();
    let solved = answer.cells.iter().filter(|c| matches!(c, proto::CellOutcome::Solved { .. })).count();
    let failed = answer.cells.iter().filter(|c| matches!(c, proto::CellOutcome::Failed { .. })).count();
    let note = format!(
        "{title}: {solved} solved, {failed} failed, {} not run{}; iterations and propagations are those of the \
         optima kept",
        total - solved - failed,
        extremes(&answer),
    );
    Answer {
        converged: finished,
        termination: if finished { Termination::Converged } else { Termination::Canceled },
        iterations: kept_work.0,
        propagations: kept_work.1,
        notes: vec![note],
        perilune: None,
        command: None,
        plan: Vec::new(),
        grid: Some(answer),
        map: None,
    }
}

impl Engine {
    /// Solves a scan (`TargetSpec::Scan` or `TargetSpec::De421Scan`) on `workers` threads.
    /// `on_cell` sees each first-pass cell in cell order, on the calling thread, until `cancel`
    /// is raised (it may raise it itself).
    pub fn scan(
        &self,
        spec: &proto::TargetSpec,
        workers: usize,
        cancel: &AtomicBool,
        on_cell: &mut dyn FnMut(&CellReport),
    ) -> Result<Answer, JobError> {
        match spec {
            proto::TargetSpec::Scan(s) => self.crtbp_scan(s, workers, cancel, on_cell),
            proto::TargetSpec::De421Scan(s) => self.de421_scan(s, workers, cancel, on_cell),
            _ => Err(JobError::Execution("not a scan: solved by Engine::solve".into())),
        }
    }

    fn scan_setup(&self, altitude_km: f64, kind: LoiFreeReturn) -> Result<ScanSetup<'_>, JobError> {
        Ok(ScanSetup {
            model: self.targeter().crtbp(),
            free_return: self.fixed_free_return()?,
            altitude_km,
            capture_apolune_radius_km: 10_000.0,
            kind,
            limits: LoiLimits::default(),
            options: LoiSolveOptions::default(),
        })
    }

    fn crtbp_scan(
        &self,
        spec: &proto::ScanSpec,
        workers: usize,
        cancel: &AtomicBool,
        on_cell: &mut dyn FnMut(&CellReport),
    ) -> Result<Answer, JobError> {
        let nodes = spec.node_longitudes.values_deg();
        let inclinations = spec.inclinations.values_deg();
        let kind = match spec.free_return {
            proto::ScanFreeReturn::Fixed => LoiFreeReturn::Fixed,
            proto::ScanFreeReturn::General => LoiFreeReturn::General(FreeReturnLimits::default()),
        };
        let setup = self.scan_setup(spec.llo_altitude_km, kind)?;
        let solve = |tell: &Tell<'_>, stop: &AtomicBool| -> FinalCells {
            let send = |c: &CellDone<'_>| {
                let at = (c.node_index, c.inclination_index);
                tell_cell(tell, (&nodes, &inclinations), at, summary(c.cell), work(c.cell));
            };
            let scan = scan_cells(&setup, &nodes, &inclinations, workers, Some(stop), &send);
            scan.cells.iter().flatten().map(|c| (summary(c), work(c))).collect()
        };
        let (grid, finished, kept) =
            in_cell_order((&spec.node_longitudes, &spec.inclinations), cancel, on_cell, &solve)?;
        let title = format!(
            "CRTBP LOI scan {} × {} at {:.1} km ({:?} free return)",
            nodes.len(),
            inclinations.len(),
            spec.llo_altitude_km,
            spec.free_return
        );
        Ok(scan_answer(title, grid, finished, kept))
    }

    /// The CRTBP scan from a general free return (untold), then its DE421 pass (told), as the
    /// CLI's `loi scan --model de421`.
    fn de421_scan(
        &self,
        spec: &proto::De421ScanSpec,
        workers: usize,
        cancel: &AtomicBool,
        on_cell: &mut dyn FnMut(&CellReport),
    ) -> Result<Answer, JobError> {
        let nodes = spec.node_longitudes.values_deg();
        let inclinations = spec.inclinations.values_deg();
        let setup = self.scan_setup(spec.llo_altitude_km, LoiFreeReturn::General(FreeReturnLimits::default()))?;
        let flyby_epoch = epoch(spec.free_return_epoch_tdb_s, "spec.free_return_epoch_tdb_s")?;
        let forces = ExtraForces {
            earth_j2: spec.earth_j2,
            srp: spec.solar_radiation_pressure.then(SolarRadiationPressure::seed001_example),
        };
        let model = EphemerisLoiModel::new(self.targeter().ephemeris().clone(), flyby_epoch, forces)?;
        let solve = |tell: &Tell<'_>, stop: &AtomicBool| -> FinalCells {
            let crtbp = scan_cells(&setup, &nodes, &inclinations, workers, Some(stop), &|_| {});
            let send = |c: &EphemerisCellDone<'_>| {
                let at = (c.node_index, c.inclination_index);
                tell_cell(tell, (&nodes, &inclinations), at, ephemeris_summary(c.outcome), ephemeris_work(c.outcome));
            };
            let cells = ephemeris_pass(
                &model,
                self.targeter().crtbp(),
                &crtbp,
                EphemerisGoal::default(),
                &LoiSolveOptions::default(),
                workers,
                Some(stop),
                &send,
            );
            cells.iter().flatten().map(|c| (ephemeris_summary(&c.outcome), ephemeris_work(&c.outcome))).collect()
        };
        let (grid, finished, kept) =
            in_cell_order((&spec.node_longitudes, &spec.inclinations), cancel, on_cell, &solve)?;
        let title = format!(
            "DE421 LOI scan {} × {} at {:.1} km (flyby epoch {:.3} s TDB{}{})",
            nodes.len(),
            inclinations.len(),
            spec.llo_altitude_km,
            spec.free_return_epoch_tdb_s,
            if spec.earth_j2 { ", Earth J2" } else { "" },
            if spec.solar_radiation_pressure { ", SRP" } else { "" },
        );
        Ok(scan_answer(title, grid, finished, kept))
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

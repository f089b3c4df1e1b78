//! The solver threads. Each takes a job, publishes one telemetry message per corrector
//! iteration (droppable: a slow link never slows a solver), then the result and, on success,
//! the burn command. After every iteration the worker's `StopRule` decides whether to raise
//! the job's cancel flag (a passed deadline live, the recorded cancel point in replay); the
//! engine polls that flag.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;

use lunar_proto as proto;

use super::engine::{Answer, Engine, JobError};
use super::feasibility::{MapAnswer, MapCellReport};
use super::job::{CancelReason, Job, JobEnding, JobMode};
use super::outbox::{Delivery, Output};
use super::scan::{CellReport, GridAnswer, truncated};
use super::shared::Shared;
use super::signing::BurnSigner;
use crate::solve::{IterationReport, SolveControl, Termination};

pub struct WorkerPool {
    handles: Vec<JoinHandle<()>>,
}

impl WorkerPool {
    /// Starts `shared.config.workers` threads sharing one engine.
    pub fn start(shared: Arc<Shared>, engine: Arc<Engine>) -> std::io::Result<Self> {
        let mut handles = Vec::with_capacity(shared.config.workers);
        for i in 0..shared.config.workers {
            let (shared, engine) = (shared.clone(), engine.clone());
            handles.push(
                std::thread::Builder::new().name(format!("solver-{i}")).spawn(move || worker_loop(&shared, &engine))?,
            );
        }
        Ok(Self { handles })
    }

    /// Waits for every worker to return (after the queue is closed and drained).
    pub fn join(self) {
        for h in self.handles {
            if h.join().is_err() {
                tracing::error!("a solver thread panicked");
            }
        }
    }
}

fn worker_loop(shared: &Shared, engine: &Engine) {
    while let Some(job) = shared.queue.pop() {
        shared.stats.jobs_active.fetch_add(1, Ordering::AcqRel);
        run_job(shared, engine, &job);
        shared.stats.jobs_active.fetch_sub(1, Ordering::AcqRel);
        shared.notify_if_idle();
    }
}

/// Runs one job to its final state and publishes what it produced.
pub fn run_job(shared: &Shared, engine: &Engine, job: &Job) {
    // What the engine polls. Live, the job's own flag (a cancel input, a deadline, a shutdown).
    // In replay, a flag only the recorded stop point raises: replay handles a recorded cancel
    // input before it runs the job (at the job's finish), and that input's raise of the job's
    // flag must not stop the replayed solve before the point the live one reached.
    let replay_stop = std::sync::atomic::AtomicBool::new(false);
    let engine_flag = match job.mode {
        JobMode::Live => &job.cancel.flag,
        JobMode::Replay { .. } => &replay_stop,
    };
    let never_started = match job.mode {
        JobMode::Live => {
            if !job.cancel.is_raised()
                && let Some(deadline) = job.request.deadline_ns
                && shared.clock.passed(deadline)
            {
                job.cancel.raise(CancelReason::Deadline);
            }
            job.cancel.is_raised()
        }
        JobMode::Replay { started: false, canceled, .. } => {
            job.cancel.raise(canceled.map_or(CancelReason::Requested, |c| c.0));
            true
        }
        JobMode::Replay { started: true, canceled: Some((reason, 0)), .. } => {
            job.cancel.raise(reason);
            replay_stop.store(true, std::sync::atomic::Ordering::Release);
            false
        }
        JobMode::Replay { .. } => false,
    };
    if never_started {
        let canceled = Some((job.cancel.reason(), 0));
        let ending = JobEnding { started: false, canceled, solve_clock_ns: None };
        return shared.finish_job(&job.exchange, ending, unrun_answers(shared, job));
    }
    let solve_started_ns = match job.mode {
        JobMode::Live => shared.clock.now_ns(),
        JobMode::Replay { solve_clock_ns, .. } => solve_clock_ns.map(|(start, _)| start),
    };
    let mut telemetry =
        Telemetry { shared, job, key: shared.keys.feedback(&job.exchange), next_sequence: 1, last_iteration: 0 };
    let stop = StopRule::of(job);
    let stop_after = |published: u64| {
        if let Some(reason) = stop.after_telemetry(shared, published) {
            job.cancel.raise(reason);
            replay_stop.store(true, std::sync::atomic::Ordering::Release);
        }
    };
    let outcome = match &job.request.spec {
        // A scan streams a progress message per cell on the telemetry's sequence, with the
        // same stop rule, and solves its columns on as many threads as workers not busy with
        // other jobs when it starts (at least one; its grid does not depend on the count).
        spec @ (proto::TargetSpec::Scan(_) | proto::TargetSpec::De421Scan(_)) => {
            let busy = usize::try_from(shared.stats.jobs_active.load(Ordering::Acquire)).unwrap_or(usize::MAX);
            let threads = shared.config.workers.saturating_sub(busy.saturating_sub(1)).max(1);
            let mut on_cell = |c: &CellReport| stop_after(telemetry.publish_progress(c));
            engine.scan(spec, threads, engine_flag, &mut on_cell)
        }
        // A feasibility map likewise, its cells told as its one-thread sweep decides them.
        proto::TargetSpec::FeasibilityMap(spec) => {
            let mut on_cell = |c: &MapCellReport| stop_after(telemetry.publish_map_cell(c));
            engine.feasibility_map(spec, engine_flag, &mut on_cell)
        }
        _ => {
            let mut report = |it: &IterationReport| stop_after(telemetry.publish(it));
            engine.solve(&job.request, job.nav.as_ref(), &mut SolveControl::new(Some(engine_flag), &mut report))
        }
    };
    let (sequence, last_iteration) = (telemetry.next_sequence, telemetry.last_iteration);
    let telemetry_published = saturate((sequence - 1) as usize);
    let solve_clock_ns = match job.mode {
        JobMode::Live => solve_started_ns.zip(shared.clock.now_ns()),
        JobMode::Replay { solve_clock_ns, .. } => solve_clock_ns,
    };
    let ignition_refused =
        outcome.as_ref().ok().filter(|s| s.converged).and_then(|s| ignition_allowed(shared, s, solve_clock_ns).err());
    let (state, message, solution) = match outcome {
        Ok(sol) if ignition_refused.is_some() => {
            (proto::GoalState::Aborted, ignition_refused.unwrap_or_default(), Some(sol))
        }
        Ok(sol) if sol.converged => {
            let message = std::iter::once("converged".to_string())
                .chain(sol.notes.iter().cloned())
                .collect::<Vec<_>>()
                .join("; ");
            (proto::GoalState::Succeeded, message, Some(sol))
        }
        Ok(sol) if sol.termination == Termination::Canceled => {
            let (state, message) = canceled_state(job.cancel.reason(), last_iteration);
            (state, message, Some(sol))
        }
        Ok(sol) => (
            proto::GoalState::Aborted,
            format!("EXECUTION_ERROR: did not converge ({:?} after {} iterations)", sol.termination, sol.iterations),
            Some(sol),
        ),
        Err(_) if job.cancel.is_raised() => {
            let (state, message) = canceled_state(job.cancel.reason(), last_iteration);
            (state, message, None)
        }
        Err(JobError::Invalid { field, reason }) => {
            (proto::GoalState::Aborted, format!("VALIDATION_ERROR: {field}: {reason}"), None)
        }
        Err(JobError::Execution(m)) => (proto::GoalState::Aborted, format!("EXECUTION_ERROR: {m}"), None),
    };
    let canceled = job.cancel.is_raised().then(|| (job.cancel.reason(), telemetry_published));
    let ending = JobEnding { started: true, canceled, solve_clock_ns };
    let timed = Timed { message: with_solve_time(message, job, solve_clock_ns), solve_clock_ns };
    shared.finish_job(&job.exchange, ending, final_answers(shared, job, sequence, state, timed, solution.as_ref()));
}

/// A final answer's text and the active-clock readings around its solve.
struct Timed {
    message: String,
    solve_clock_ns: Option<(i64, i64)>,
}

/// Where a request's latency went, on the active clock: the queue (arrival to solve start) and
/// the solve. The result's and burn's `stamp_ns` are the solve's end, the ack's the arrival.
fn with_solve_time(message: String, job: &Job, solve_clock_ns: Option<(i64, i64)>) -> String {
    match solve_clock_ns {
        Some((start, end)) => format!(
            "{message}; solve {:.3} ms after {:.3} ms queued (active clock)",
            (end - start) as f64 * 1e-6,
            (start - job.stamp_ns) as f64 * 1e-6
        ),
        None => message,
    }
}

/// No burn is commanded for an ignition before the active clock's reading at the end of the
/// solve plus `nav.min_ignition_lead_s` (the reading is recorded, so replay decides alike): the
/// plan's first burn with an epoch is checked (a CRTBP plan has none: nothing to check).
/// An unset clock (sim, before its first tick) gives nothing to check against.
fn ignition_allowed(shared: &Shared, solution: &Answer, solve_clock_ns: Option<(i64, i64)>) -> Result<(), String> {
    let Some((_, end_ns)) = solve_clock_ns else { return Ok(()) };
    let Some(ignition_tdb_s) = solution.plan.iter().filter_map(|b| b.epoch_tdb_s).reduce(f64::min) else {
        return Ok(());
    };
    let now_tdb_s = shared.clock.mode().reading_tdb_s(end_ns);
    let lead_s = shared.config.nav.min_ignition_lead_s;
    if ignition_tdb_s >= now_tdb_s + lead_s {
        return Ok(());
    }
    Err(format!(
        "EXECUTION_ERROR: ignition_epoch_tdb_s: the solved ignition {ignition_tdb_s:.3} s TDB is {:.3} s before the \
         active clock's now ({now_tdb_s:.3} s TDB) plus nav.min_ignition_lead_s = {lead_s} s: no burn is commanded",
        now_tdb_s + lead_s - ignition_tdb_s
    ))
}

/// One telemetry message per corrector iteration, numbered on from the ack (sequence 0).
struct Telemetry<'a> {
    shared: &'a Shared,
    job: &'a Job,
    key: String,
    next_sequence: u64,
    last_iteration: usize,
}

impl Telemetry<'_> {
    /// Publishes one iteration (droppable); returns its sequence number.
    fn publish(&mut self, it: &IterationReport) -> u64 {
        self.last_iteration = it.iteration;
        let msg = proto::ConvergenceTelemetryMsg::V1(proto::ConvergenceTelemetry {
            header: self.shared.header(self.next_sequence, self.job.stamp_ns),
            request_id: self.job.request.request_id.clone(),
            iteration: saturate(it.iteration),
            residual_norm: it.residual_norm,
            tolerance_ratio: it.tolerance_ratio,
            step_norm: it.step_norm,
            function_evaluations: saturate(it.function_evaluations),
            jacobian_evaluations: saturate(it.jacobian_evaluations),
        });
        self.shared.publish_encoded(self.key.clone(), &msg, Delivery::Droppable);
        self.next_sequence += 1;
        self.next_sequence - 1
    }

    /// Publishes one finished scan cell (droppable, like telemetry: the grid has every cell);
    /// returns its sequence number.
    fn publish_progress(&mut self, c: &CellReport) -> u64 {
        self.last_iteration = c.cell_index + 1;
        let msg = proto::ScanProgressMsg::V1(proto::ScanProgress {
            header: self.shared.header(self.next_sequence, self.job.stamp_ns),
            request_id: self.job.request.request_id.clone(),
            cell_index: saturate(c.cell_index),
            cell_count: saturate(c.cell_count),
            node_longitude_deg: c.node_longitude_deg,
            inclination_deg: c.inclination_deg,
            total_dv_km_s: c.outcome.as_ref().ok().copied(),
            failure: c.outcome.as_ref().err().map(|r| truncated(r)),
        });
        let key = self.shared.keys.progress(&self.job.exchange);
        self.shared.publish_encoded(key, &msg, Delivery::Droppable);
        self.next_sequence += 1;
        self.next_sequence - 1
    }
}

impl Telemetry<'_> {
    /// Publishes one decided feasibility-map cell (droppable: the grid has every cell); returns
    /// its sequence number.
    fn publish_map_cell(&mut self, c: &MapCellReport) -> u64 {
        self.last_iteration += 1;
        let msg = proto::MapProgressMsg::V1(proto::MapProgress {
            header: self.shared.header(self.next_sequence, self.job.stamp_ns),
            request_id: self.job.request.request_id.clone(),
            cell_index: saturate(c.cell_index),
            cell_count: saturate(c.cell_count),
            latitude_deg: c.latitude_deg,
            azimuth_deg: c.azimuth_deg,
            cell: c.cell.clone(),
        });
        let key = self.shared.keys.map_progress(&self.job.exchange);
        self.shared.publish_encoded(key, &msg, Delivery::Droppable);
        self.next_sequence += 1;
        self.next_sequence - 1
    }
}

/// When a running job is stopped from outside the engine.
enum StopRule {
    /// Live: at the first iteration after the request's deadline on the active clock.
    Deadline(Option<i64>),
    /// Replay: after the telemetry message the recording says the solver stopped at.
    Recorded(Option<(CancelReason, u32)>),
}

impl StopRule {
    fn of(job: &Job) -> Self {
        match job.mode {
            JobMode::Live => StopRule::Deadline(job.request.deadline_ns),
            JobMode::Replay { canceled, .. } => StopRule::Recorded(canceled),
        }
    }

    /// Whether (and why) to stop after the telemetry message `published_sequence`.
    fn after_telemetry(&self, shared: &Shared, published_sequence: u64) -> Option<CancelReason> {
        match *self {
            StopRule::Deadline(Some(deadline)) if shared.clock.passed(deadline) => Some(CancelReason::Deadline),
            StopRule::Recorded(Some((reason, after))) if u64::from(after) == published_sequence => Some(reason),
            StopRule::Deadline(_) | StopRule::Recorded(_) => None,
        }
    }
}

fn canceled_state(reason: CancelReason, iteration: usize) -> (proto::GoalState, String) {
    match reason {
        CancelReason::Deadline => (
            proto::GoalState::Aborted,
            format!("EXECUTION_ERROR: deadline passed (stopped after iteration {iteration})"),
        ),
        CancelReason::Shutdown => {
            (proto::GoalState::Canceled, format!("canceled: the daemon is shutting down (after iteration {iteration})"))
        }
        CancelReason::Requested | CancelReason::None => {
            (proto::GoalState::Canceled, format!("canceled on request (after iteration {iteration})"))
        }
    }
}

/// Final answer of a job that never reached the engine (canceled or expired while queued, or
/// caught by shutdown), for `finish_job` to publish.
pub fn unrun_answers(shared: &Shared, job: &Job) -> Vec<Output> {
    let (state, message) = match job.cancel.reason() {
        CancelReason::Deadline => {
            (proto::GoalState::Aborted, "EXECUTION_ERROR: deadline passed while the request was queued".to_string())
        }
        CancelReason::Shutdown => (proto::GoalState::Canceled, "canceled: the daemon is shutting down".to_string()),
        CancelReason::Requested | CancelReason::None => {
            (proto::GoalState::Canceled, "canceled on request before it started".to_string())
        }
    };
    final_answers(shared, job, 1, state, Timed { message, solve_clock_ns: None }, None)
}

/// The result and, on success, the burn command (single-impulse kinds) and the burn plan
/// (every kind), encoded; `finish_job` publishes them.
fn final_answers(
    shared: &Shared,
    job: &Job,
    sequence: u64,
    state: proto::GoalState,
    timed: Timed,
    solution: Option<&Answer>,
) -> Vec<Output> {
    let rid = &job.request.request_id;
    let succeeded = state == proto::GoalState::Succeeded;
    let stamp_ns = timed.solve_clock_ns.map_or(job.stamp_ns, |(_, end)| end);
    let message = timed.message;
    let result = proto::TargetingResultMsg::V1(proto::TargetingResult {
        header: shared.header(sequence, stamp_ns),
        request_id: rid.clone(),
        state,
        message,
        iterations: solution.map_or(0, |s| saturate(s.iterations)),
        propagations: solution.map_or(0, |s| saturate(s.propagations)),
        perilune: solution.filter(|_| succeeded).and_then(|s| s.perilune.as_ref()).map(|p| proto::Perilune {
            epoch_tdb_s: p.epoch.tdb_seconds(),
            radius_km: p.radius_km,
            latitude_deg: p.latitude_deg,
            inclination_deg: p.inclination_deg,
            position_me_km: p.position_me_km.into(),
        }),
    });
    let mut published: Vec<Output> = Vec::with_capacity(3);
    published.extend(shared.encode_output(shared.keys.result(&job.exchange), &result, Delivery::Reliable));
    if let Some(s) = solution.filter(|s| succeeded && s.grid.is_none() && s.map.is_none()) {
        let mut next_sequence = sequence + 1;
        if let Some(burn) = &s.command {
            let command = proto::BurnCommandMsg::V1(proto::BurnCommand {
                header: shared.header(next_sequence, stamp_ns),
                request_id: rid.clone(),
                vehicle: job.request.vehicle.clone(),
                ignition_epoch_tdb_s: burn.ignition_epoch.tdb_seconds(),
                dv_icrf_km_s: burn.dv_icrf_km_s.into(),
                dv_vnc_km_s: burn.dv_vnc_km_s.into(),
            });
            let key = shared.keys.burn(&job.request.vehicle);
            published.extend(shared.encode_output(key, &command, Delivery::Reliable));
            next_sequence += 1;
        }
        let burns: Vec<proto::PlannedBurn> =
            s.plan.iter().zip(0u32..).map(|(b, index)| proto::PlannedBurn { index, ..b.clone() }).collect();
        let plan = proto::BurnPlanMsg::V1(proto::BurnPlan {
            header: shared.header(next_sequence, stamp_ns),
            request_id: rid.clone(),
            vehicle: job.request.vehicle.clone(),
            burn_count: saturate(burns.len()),
            burns,
        });
        published.extend(shared.encode_output(shared.keys.plan(&job.request.vehicle), &plan, Delivery::Reliable));
        next_sequence += 1;
        if let Some(signer) = shared.signer() {
            let signatures = signatures(shared, signer, job, &published, next_sequence, stamp_ns);
            published.extend(signatures);
        }
    }
    // A scan's grid, finished or as far as it got before a cancel (every cell Canceled when it
    // never started): a scan that ends SUCCEEDED or CANCELED always has one.
    if let Some((nodes, inclinations)) = job.request.spec.scan_axes()
        && state != proto::GoalState::Aborted
    {
        let grid = match solution.and_then(|s| s.grid.as_ref()) {
            Some(g) => g.clone(),
            None => GridAnswer::canceled(nodes, inclinations),
        };
        let msg = proto::ScanGridMsg::V1(proto::ScanGrid {
            header: shared.header(sequence + 1, stamp_ns),
            request_id: rid.clone(),
            node_longitudes: grid.node_longitudes,
            inclinations: grid.inclinations,
            cells: grid.cells,
            reasons: grid.reasons,
        });
        published.extend(shared.encode_output(shared.keys.grid(&job.exchange), &msg, Delivery::Reliable));
    }
    // A feasibility map's cells likewise.
    if let proto::TargetSpec::FeasibilityMap(spec) = &job.request.spec
        && state != proto::GoalState::Aborted
    {
        let map = match solution.and_then(|s| s.map.as_ref()) {
            Some(m) => m.clone(),
            None => MapAnswer::canceled(spec),
        };
        let msg = proto::FeasibilityGridMsg::V1(proto::FeasibilityGrid {
            header: shared.header(sequence + 1, stamp_ns),
            request_id: rid.clone(),
            flyby_altitude_km: map.flyby_altitude_km,
            latitudes: map.latitudes,
            azimuths: map.azimuths,
            cells: map.cells,
        });
        published.extend(shared.encode_output(shared.keys.map(&job.exchange), &msg, Delivery::Reliable));
    }
    if state == proto::GoalState::Aborted {
        shared.stats.jobs_failed.fetch_add(1, Ordering::AcqRel);
    }
    shared.stats.jobs_done.fetch_add(1, Ordering::AcqRel);
    published
}

/// The signatures of the burn command and plan among `outputs` (`service::signing`), numbered
/// on from `first_sequence`.
fn signatures(
    shared: &Shared,
    signer: &BurnSigner,
    job: &Job,
    outputs: &[Output],
    first_sequence: u64,
    stamp_ns: i64,
) -> Vec<Output> {
    let signed = [shared.keys.burn(&job.request.vehicle), shared.keys.plan(&job.request.vehicle)];
    let mut out = Vec::new();
    for (o, sequence) in outputs.iter().filter(|o| signed.contains(&o.key)).zip(first_sequence..) {
        let msg = proto::BurnSignatureMsg::V1(proto::BurnSignature {
            header: shared.header(sequence, stamp_ns),
            request_id: job.request.request_id.clone(),
            vehicle: job.request.vehicle.clone(),
            signed_key: o.key.clone(),
            public_key: signer.public_key().to_vec(),
            signature: signer.sign(&o.payload).to_vec(),
        });
        out.extend(shared.encode_output(shared.keys.signature(&job.request.vehicle), &msg, Delivery::Reliable));
    }
    out
}

fn saturate(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

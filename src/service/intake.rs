//! Intake: every input passes here, in arrival order, on one thread.
//!
//! Each input is decoded, validated and answered (ack, event) before the next; accepted
//! requests go to the job queue. Nothing is dropped without a trace: a rejected input is
//! counted in housekeeping, raised as an event and, when it names a request id, answered on
//! that id's ack key. Outputs that answer an input carry the active-clock reading taken when
//! that input arrived, so the same inputs at the same clock readings give the same bytes.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use lunar_proto::{self as proto, Validate, keys::Keys};
use serde::Deserialize;

use super::clock::{ActiveClock, ClockMode};
use super::config::DaemonConfig;
use super::outbox::{Delivery, Outbox, Output};
use super::queue::JobQueue;
use crate::record::{OBSERVATION_TOPIC, Observation, Recorder};

/// Which subscription an input came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum InputChannel {
    NavState,
    Clock,
    Request,
    Cancel,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Input {
    pub channel: InputChannel,
    pub key: String,
    pub payload: Vec<u8>,
}

/// Housekeeping counters (design §5).
#[derive(Debug, Default)]
pub struct ServiceStats {
    pub commands_accepted: AtomicU64,
    pub commands_rejected: AtomicU64,
    pub jobs_active: AtomicU64,
    pub jobs_done: AtomicU64,
    pub jobs_failed: AtomicU64,
    pub recorder_drops: AtomicU64,
    pub nav_states_accepted: AtomicU64,
    pub clock_ticks_accepted: AtomicU64,
}

impl ServiceStats {
    /// Inputs intake has dealt with: every input lands in exactly one of these counters.
    pub fn inputs_accounted(&self) -> u64 {
        [&self.commands_accepted, &self.commands_rejected, &self.nav_states_accepted, &self.clock_ticks_accepted]
            .iter()
            .map(|c| c.load(Ordering::Acquire))
            .sum()
    }
}

/// Why a job's cancel flag was raised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum CancelReason {
    None = 0,
    Requested = 1,
    Deadline = 2,
    Shutdown = 3,
}

#[derive(Debug, Default)]
pub struct CancelFlag {
    pub flag: AtomicBool,
    reason: AtomicU8,
}

impl CancelFlag {
    /// The first reason wins.
    pub fn raise(&self, reason: CancelReason) {
        let _ = self.reason.compare_exchange(0, reason as u8, Ordering::AcqRel, Ordering::Acquire);
        self.flag.store(true, Ordering::Release);
    }
    pub fn reason(&self) -> CancelReason {
        match self.reason.load(Ordering::Acquire) {
            1 => CancelReason::Requested,
            2 => CancelReason::Deadline,
            3 => CancelReason::Shutdown,
            _ => CancelReason::None,
        }
    }
    pub fn is_raised(&self) -> bool {
        self.flag.load(Ordering::Acquire)
    }
}

/// An accepted request on its way to a worker.
#[derive(Debug)]
pub struct Job {
    pub request: proto::TargetRequest,
    pub nav: Option<proto::NavState>,
    pub cancel: Arc<CancelFlag>,
    /// Active-clock reading when the request arrived: the stamp of every output it causes.
    pub stamp_ns: i64,
    pub mode: JobMode,
}

/// Live jobs watch the clock and their cancel flag; replayed jobs are canceled where the
/// recording says they were, and never read the clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JobMode {
    Live,
    /// `canceled`: (reason, telemetry messages published before the solver stopped).
    Replay {
        started: bool,
        canceled: Option<(CancelReason, u32)>,
    },
}

/// How a job ended, as the recording keeps it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JobEnding {
    pub started: bool,
    pub canceled: Option<(u8, u32)>,
}

impl CancelReason {
    pub fn from_code(code: u8) -> Self {
        match code {
            1 => CancelReason::Requested,
            2 => CancelReason::Deadline,
            3 => CancelReason::Shutdown,
            _ => CancelReason::None,
        }
    }
}

#[derive(Debug)]
struct JobEntry {
    cancel: Arc<CancelFlag>,
    /// The result and burns as published, once finished.
    finished: Option<Vec<Output>>,
}

#[derive(Debug, Default)]
struct JobTable {
    entries: HashMap<String, JobEntry>,
    finished_order: VecDeque<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
enum LifecycleCode {
    Starting = 0,
    Running = 1,
    Draining = 2,
    Stopped = 3,
}

/// What intake, the workers, housekeeping and shutdown share.
pub struct Shared {
    pub config: DaemonConfig,
    pub keys: Keys,
    pub clock: Arc<ActiveClock>,
    outbox: Arc<dyn Outbox>,
    /// The session recording, if any: every input, output and observation goes through here.
    recorder: Option<Arc<Recorder>>,
    /// Held by intake for a whole input and by a worker while it marks a job finished: the
    /// recorded order of inputs and job completions is the order intake saw them in.
    order: Mutex<()>,
    reported_drops: AtomicU64,
    pub queue: JobQueue<Job>,
    pub stats: ServiceStats,
    jobs: Mutex<JobTable>,
    lifecycle: AtomicU8,
    hk_sequence: AtomicU64,
    event_sequence: AtomicU64,
    idle: Condvar,
    idle_lock: Mutex<()>,
}

impl Shared {
    pub fn new(
        config: DaemonConfig,
        clock: Arc<ActiveClock>,
        outbox: Arc<dyn Outbox>,
        recorder: Option<Arc<Recorder>>,
    ) -> Arc<Self> {
        Arc::new(Self {
            keys: config.keys(),
            queue: JobQueue::new(config.queue_capacity),
            config,
            clock,
            outbox,
            recorder,
            order: Mutex::new(()),
            reported_drops: AtomicU64::new(0),
            stats: ServiceStats::default(),
            jobs: Mutex::new(JobTable::default()),
            lifecycle: AtomicU8::new(LifecycleCode::Starting as u8),
            hk_sequence: AtomicU64::new(0),
            event_sequence: AtomicU64::new(0),
            idle: Condvar::new(),
            idle_lock: Mutex::new(()),
        })
    }

    fn order(&self) -> std::sync::MutexGuard<'_, ()> {
        self.order.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn recorder(&self) -> Option<&Arc<Recorder>> {
        self.recorder.as_ref()
    }

    /// Records (if recording) and publishes one output.
    pub fn emit(&self, output: Output) {
        if let Some(r) = &self.recorder {
            r.record(&output.key, self.clock.now_ns(), &output.payload);
        }
        self.outbox.publish(output);
    }

    fn observe(&self, observation: &Observation, clock_ns: Option<i64>) {
        if let Some(r) = &self.recorder {
            match postcard::to_stdvec(observation) {
                Ok(bytes) => {
                    r.record(OBSERVATION_TOPIC, clock_ns, &bytes);
                }
                Err(e) => tracing::error!("cannot encode an observation: {e}"),
            }
        }
    }

    fn jobs(&self) -> std::sync::MutexGuard<'_, JobTable> {
        self.jobs.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn header(&self, sequence: u64, stamp_ns: i64) -> proto::Header {
        proto::Header { proto_version: proto::PROTO_VERSION, sequence, stamp_ns, source: self.config.instance.clone() }
    }

    pub fn now_or_zero(&self) -> i64 {
        self.clock.now_ns().unwrap_or(0)
    }

    pub fn lifecycle(&self) -> proto::Lifecycle {
        match self.lifecycle.load(Ordering::Acquire) {
            0 => proto::Lifecycle::Starting,
            1 => proto::Lifecycle::Running,
            2 => proto::Lifecycle::Draining,
            _ => proto::Lifecycle::Stopped,
        }
    }

    fn set_lifecycle(&self, l: LifecycleCode) {
        self.lifecycle.store(l as u8, Ordering::Release);
    }

    pub fn mark_running(&self) {
        self.set_lifecycle(LifecycleCode::Running);
        self.event(proto::Severity::Info, "STARTED", format!("{} accepting requests", self.config.instance));
    }

    /// Stop accepting: new requests are answered BUSY from now on.
    pub fn begin_drain(&self) {
        self.set_lifecycle(LifecycleCode::Draining);
        self.event(proto::Severity::Info, "DRAINING", "shutdown requested: no new requests".into());
    }

    pub fn mark_stopped(&self) {
        self.set_lifecycle(LifecycleCode::Stopped);
        self.event(proto::Severity::Info, "STOPPED", format!("{} stopped", self.config.instance));
    }

    /// Publishes an event (and logs it).
    pub fn event(&self, severity: proto::Severity, code: &str, message: String) {
        match severity {
            proto::Severity::Info => tracing::info!(code, "{message}"),
            proto::Severity::Warning => tracing::warn!(code, "{message}"),
            proto::Severity::Error => tracing::error!(code, "{message}"),
        }
        let sequence = self.event_sequence.fetch_add(1, Ordering::AcqRel);
        let msg = proto::EventMsg::V1(proto::Event {
            header: self.header(sequence, self.now_or_zero()),
            severity,
            code: code.to_string(),
            message: truncate(message, 1024),
        });
        self.publish_encoded(self.keys.event(&self.config.instance), &msg, Delivery::Reliable);
    }

    pub fn housekeeping(&self) -> proto::Housekeeping {
        let load = |c: &AtomicU64| c.load(Ordering::Acquire);
        proto::Housekeeping {
            header: self.header(self.hk_sequence.fetch_add(1, Ordering::AcqRel), self.now_or_zero()),
            lifecycle: self.lifecycle(),
            commands_accepted: load(&self.stats.commands_accepted),
            commands_rejected: load(&self.stats.commands_rejected),
            jobs_queued: u32::try_from(self.queue.len()).unwrap_or(u32::MAX),
            jobs_active: u32::try_from(load(&self.stats.jobs_active)).unwrap_or(u32::MAX),
            jobs_done: load(&self.stats.jobs_done),
            jobs_failed: load(&self.stats.jobs_failed),
            recorder_drops: self.recorder.as_ref().map_or(0, |r| r.dropped()),
        }
    }

    /// Housekeeping, and an event when the recorder has dropped records since the last one.
    pub fn publish_housekeeping(&self) {
        if let Some(r) = &self.recorder {
            let dropped = r.dropped();
            let before = self.reported_drops.swap(dropped, Ordering::AcqRel);
            if dropped > before {
                let message = format!("the recorder dropped {} records ({dropped} in this session)", dropped - before);
                self.event(proto::Severity::Warning, "RECORDER_DROPS", message);
            }
        }
        let hk = proto::HousekeepingMsg::V1(self.housekeeping());
        self.publish_encoded(self.keys.housekeeping(&self.config.instance), &hk, Delivery::Droppable);
    }

    /// Encodes and publishes. Our own messages are bounded well below the size limit; should
    /// one ever fail to encode, that is a bug worth an event, not a panic.
    pub fn publish_encoded<T: serde::Serialize>(&self, key: String, msg: &T, delivery: Delivery) -> Option<Output> {
        match proto::encode(msg) {
            Ok(payload) => {
                let out = Output { key, payload, delivery };
                self.emit(out.clone());
                Some(out)
            }
            Err(e) => {
                tracing::error!("cannot encode an output for {key}: {e}");
                None
            }
        }
    }

    /// Worker side: a job has reached its final state; `published` are its result and burns.
    pub fn finish_job(&self, request_id: &str, published: Vec<Output>, ending: JobEnding) {
        let _order = self.order();
        self.finish_job_ordered(request_id, published, ending);
    }

    /// `finish_job` for a caller that already holds the order lock (intake).
    fn finish_job_ordered(&self, request_id: &str, published: Vec<Output>, ending: JobEnding) {
        self.observe(
            &Observation::JobFinished {
                request_id: request_id.to_string(),
                started: ending.started,
                canceled: ending.canceled,
            },
            self.clock.now_ns(),
        );
        let mut t = self.jobs();
        if let Some(e) = t.entries.get_mut(request_id) {
            e.finished = Some(published);
        }
        t.finished_order.push_back(request_id.to_string());
        while t.finished_order.len() > self.config.result_cache {
            if let Some(old) = t.finished_order.pop_front() {
                t.entries.remove(&old);
            }
        }
        drop(t);
        self.notify_if_idle();
    }

    pub fn notify_if_idle(&self) {
        let _g = self.idle_lock.lock().unwrap_or_else(|p| p.into_inner());
        self.idle.notify_all();
    }

    pub fn is_idle(&self) -> bool {
        self.queue.is_empty() && self.stats.jobs_active.load(Ordering::Acquire) == 0
    }

    /// Waits until no job is queued or running, at most `timeout`. True when idle.
    pub fn wait_idle(&self, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        let mut g = self.idle_lock.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            if self.is_idle() {
                return true;
            }
            let now = Instant::now();
            if now >= end {
                return false;
            }
            // Bounded waits: a notification between the check and the wait is caught next round.
            let step = (end - now).min(Duration::from_millis(50));
            g = self.idle.wait_timeout(g, step).unwrap_or_else(|p| p.into_inner()).0;
        }
    }

    /// Raises the cancel flag of every unfinished job; returns how many.
    pub fn cancel_all(&self, reason: CancelReason) -> usize {
        let t = self.jobs();
        let mut n = 0;
        for e in t.entries.values().filter(|e| e.finished.is_none()) {
            e.cancel.raise(reason);
            n += 1;
        }
        n
    }
}

fn truncate(mut s: String, max: usize) -> String {
    if s.len() > max {
        let mut cut = max;
        while !s.is_char_boundary(cut) {
            cut -= 1;
        }
        s.truncate(cut);
    }
    s
}

/// The front of a request or cancel: envelope tag, header, request id. postcard writes fields
/// in order, so this decodes from any payload whose front is intact, even when the rest is
/// not, and lets a FORMAT_ERROR be answered on the sender's own ack key.
#[derive(Deserialize)]
struct RequestFront {
    version: u32,
    _header: proto::Header,
    request_id: String,
}

fn peek_request_id(payload: &[u8]) -> Option<(u32, String)> {
    let (front, _) = postcard::take_from_bytes::<RequestFront>(payload).ok()?;
    proto::validate::identifier("request_id", &front.request_id).ok()?;
    Some((front.version, front.request_id))
}

/// Rejection codes of design §5 as the ack carries them.
fn code_name(status: proto::AckStatus) -> &'static str {
    match status {
        proto::AckStatus::Accepted => "ACCEPTED",
        proto::AckStatus::FormatError => "FORMAT_ERROR",
        proto::AckStatus::ValidationError => "VALIDATION_ERROR",
        proto::AckStatus::Busy => "BUSY",
        proto::AckStatus::Duplicate => "DUPLICATE",
        proto::AckStatus::ExecutionError => "EXECUTION_ERROR",
    }
}

/// What an input met at intake besides its bytes (recorded, so replay can give it back).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IntakeContext {
    pub clock_ns: Option<i64>,
    pub queue_len: u32,
    pub lifecycle: proto::Lifecycle,
}

/// Intake's own state: lives on the intake thread only.
pub struct Service {
    shared: Arc<Shared>,
    nav: HashMap<String, proto::NavState>,
}

impl Service {
    pub fn new(shared: Arc<Shared>) -> Self {
        Self { shared, nav: HashMap::new() }
    }

    pub fn shared(&self) -> &Arc<Shared> {
        &self.shared
    }

    /// Handles one input completely (decode, validate, answer, enqueue), recording it with
    /// what it met at intake.
    pub fn handle(&mut self, input: &Input) {
        let shared = self.shared.clone();
        let _order = shared.order();
        let clock_ns = shared.clock.now_ns();
        let context = IntakeContext {
            clock_ns,
            queue_len: u32::try_from(shared.queue.len()).unwrap_or(u32::MAX),
            lifecycle: shared.lifecycle(),
        };
        if let Some(r) = &shared.recorder {
            let input_sequence = r.record(&input.key, clock_ns, &input.payload);
            shared.observe(
                &Observation::Intake {
                    input_sequence,
                    clock_ns,
                    queue_len: context.queue_len,
                    lifecycle: context.lifecycle.into(),
                },
                clock_ns,
            );
        }
        self.dispatch(input, &context);
    }

    /// Replay: handles a recorded input with the clock, queue length and lifecycle it met.
    pub fn handle_observed(&mut self, input: &Input, context: &IntakeContext) {
        if let Some(t) = context.clock_ns {
            self.shared.clock.set_ns(t);
        }
        self.dispatch(input, context);
    }

    fn dispatch(&mut self, input: &Input, context: &IntakeContext) {
        let now = context.clock_ns.unwrap_or(0);
        match input.channel {
            InputChannel::Request => self.on_request(&input.payload, now, context),
            InputChannel::Cancel => self.on_cancel(&input.payload, now),
            InputChannel::NavState => self.on_nav_state(&input.key, &input.payload),
            InputChannel::Clock => self.on_clock(&input.payload),
        }
    }

    fn reject_input(&self, code: &str, what: &str, message: String) {
        self.shared.stats.commands_rejected.fetch_add(1, Ordering::AcqRel);
        self.shared.event(proto::Severity::Warning, code, format!("{what} rejected: {message}"));
    }

    /// Answers a request id on its ack key (sequence 0 of that id's exchange).
    fn ack(&self, request_id: &str, status: proto::AckStatus, field: Option<String>, message: String, now: i64) {
        let msg = proto::RequestAckMsg::V1(proto::RequestAck {
            header: self.shared.header(0, now),
            request_id: request_id.to_string(),
            status,
            field,
            message: truncate(message, 1024),
        });
        self.shared.publish_encoded(self.shared.keys.ack(request_id), &msg, Delivery::Reliable);
    }

    fn reject_request(
        &self,
        request_id: Option<&str>,
        status: proto::AckStatus,
        field: Option<String>,
        message: String,
        now: i64,
    ) {
        let code = code_name(status);
        let described = match &field {
            Some(f) => format!("{f}: {message}"),
            None => message.clone(),
        };
        match request_id {
            Some(rid) => {
                self.reject_input(code, &format!("request {rid}"), described);
                self.ack(rid, status, field, message, now);
            }
            None => self.reject_input(code, "request (no readable request_id)", described),
        }
    }

    fn on_request(&mut self, payload: &[u8], now: i64, context: &IntakeContext) {
        let request = match proto::decode::<proto::TargetRequestMsg>(payload) {
            Ok(proto::TargetRequestMsg::V1(r)) => r,
            Err(e) => {
                let front = peek_request_id(payload);
                let message = match &front {
                    Some((v, _)) if *v != 0 => format!("envelope version tag {v} is not supported (v1 = 0)"),
                    _ => e.to_string(),
                };
                self.reject_request(
                    front.as_ref().map(|f| f.1.as_str()),
                    proto::AckStatus::FormatError,
                    None,
                    message,
                    now,
                );
                return;
            }
        };
        if let Err(v) = request.validate() {
            // An invalid request_id cannot be a key chunk: then the event is the only answer.
            let rid = proto::validate::identifier("request_id", &request.request_id)
                .ok()
                .map(|_| request.request_id.as_str());
            self.reject_request(rid, proto::AckStatus::ValidationError, Some(v.field), v.reason, now);
            return;
        }
        let rid = request.request_id.as_str();
        if self.answer_duplicate(rid, now) {
            return;
        }
        if context.lifecycle != proto::Lifecycle::Running {
            self.reject_request(Some(rid), proto::AckStatus::Busy, None, "the daemon is shutting down".into(), now);
            return;
        }
        if let Some(deadline) = request.deadline_ns
            && context.clock_ns.is_some_and(|t| t >= deadline)
        {
            let message = format!("deadline {deadline} ns has passed (active clock reads {now} ns)");
            self.reject_request(Some(rid), proto::AckStatus::ExecutionError, Some("deadline_ns".into()), message, now);
            return;
        }
        let needs_nav = matches!(
            &request.spec,
            proto::TargetSpec::Midcourse(_)
                | proto::TargetSpec::Tli(proto::TliSpec { departure: proto::TliDeparture::FromNavState, .. })
        );
        let nav = if needs_nav {
            match self.nav.get(&request.vehicle) {
                Some(n) => Some(n.clone()),
                None => {
                    let message = format!("no nav state has been received for vehicle {:?}", request.vehicle);
                    self.reject_request(
                        Some(rid),
                        proto::AckStatus::ValidationError,
                        Some("vehicle".into()),
                        message,
                        now,
                    );
                    return;
                }
            }
        } else {
            None
        };
        if context.queue_len as usize >= self.shared.queue.capacity() {
            let message = format!("the job queue is full ({} waiting)", self.shared.queue.capacity());
            self.reject_request(Some(rid), proto::AckStatus::Busy, None, message, now);
            return;
        }
        // Ack before the job can start, so the ack precedes its telemetry on the wire.
        let cancel = Arc::new(CancelFlag::default());
        self.shared.jobs().entries.insert(rid.to_string(), JobEntry { cancel: cancel.clone(), finished: None });
        self.shared.stats.commands_accepted.fetch_add(1, Ordering::AcqRel);
        self.ack(rid, proto::AckStatus::Accepted, None, "accepted".into(), now);
        let job = Job { request, nav, cancel, stamp_ns: now, mode: JobMode::Live };
        if let Err(job) = self.shared.queue.try_push(job) {
            // Only intake pushes and it checked for room: the queue was closed by a shutdown
            // that overtook this input. The job still gets its final result.
            job.cancel.raise(CancelReason::Shutdown);
            let published = super::workers::publish_unrun(&self.shared, &job);
            self.shared.finish_job_ordered(
                &job.request.request_id,
                published,
                JobEnding { started: false, canceled: Some((CancelReason::Shutdown as u8, 0)) },
            );
        }
    }

    /// True when `rid` is known: the sender gets DUPLICATE and, if finished, the stored
    /// result and burns again (byte for byte); nothing is re-run.
    fn answer_duplicate(&self, rid: &str, now: i64) -> bool {
        let stored = {
            let t = self.shared.jobs();
            match t.entries.get(rid) {
                None => return false,
                Some(e) => e.finished.clone(),
            }
        };
        let message = match &stored {
            Some(_) => "request id already answered: the stored result follows",
            None => "request id already accepted and still running: its result will follow",
        };
        self.reject_request(Some(rid), proto::AckStatus::Duplicate, Some("request_id".into()), message.into(), now);
        for out in stored.into_iter().flatten() {
            self.shared.emit(out);
        }
        true
    }

    fn on_cancel(&mut self, payload: &[u8], now: i64) {
        let cancel = match proto::decode::<proto::CancelRequestMsg>(payload) {
            Ok(proto::CancelRequestMsg::V1(c)) => c,
            Err(e) => {
                let rid = peek_request_id(payload).map(|f| f.1);
                self.reject_input("FORMAT_ERROR", &format!("cancel {}", rid.as_deref().unwrap_or("?")), e.to_string());
                return;
            }
        };
        if let Err(v) = cancel.validate() {
            self.reject_input("VALIDATION_ERROR", "cancel", v.to_string());
            return;
        }
        let rid = cancel.request_id.as_str();
        let flag = {
            let t = self.shared.jobs();
            t.entries.get(rid).map(|e| (e.cancel.clone(), e.finished.is_some()))
        };
        match flag {
            None => {
                let message = format!("no request with id {rid:?} is known");
                self.reject_input("VALIDATION_ERROR", &format!("cancel {rid}"), format!("request_id: {message}"));
                self.ack(
                    rid,
                    proto::AckStatus::ValidationError,
                    Some("request_id".into()),
                    format!("cancel: {message}"),
                    now,
                );
            }
            Some((_, true)) => {
                self.shared.stats.commands_accepted.fetch_add(1, Ordering::AcqRel);
                self.shared.event(proto::Severity::Info, "CANCEL", format!("cancel {rid}: already finished"));
            }
            Some((flag, false)) => {
                self.shared.stats.commands_accepted.fetch_add(1, Ordering::AcqRel);
                flag.raise(CancelReason::Requested);
                self.shared.event(proto::Severity::Info, "CANCEL", format!("cancel {rid}: requested"));
            }
        }
    }

    fn on_nav_state(&mut self, key: &str, payload: &[u8]) {
        let nav = match proto::decode::<proto::NavStateMsg>(payload) {
            Ok(proto::NavStateMsg::V1(n)) => n,
            Err(e) => return self.reject_input("FORMAT_ERROR", &format!("nav state on {key}"), e.to_string()),
        };
        if let Err(v) = nav.validate() {
            return self.reject_input("VALIDATION_ERROR", &format!("nav state of {:?}", nav.vehicle), v.to_string());
        }
        if key != self.shared.keys.nav_state(&nav.vehicle) {
            let message = format!("vehicle: {:?} does not match the key {key}", nav.vehicle);
            return self.reject_input("VALIDATION_ERROR", "nav state", message);
        }
        let (body, radius_km) = match nav.frame {
            proto::StateFrame::IcrfEarth => ("Earth", crate::astro::constants::de421::EARTH_MEAN_RADIUS_KM),
            proto::StateFrame::IcrfMoon => ("Moon", crate::astro::constants::de421::MOON_MEAN_RADIUS_KM),
        };
        let r = nav.position_km.iter().map(|x| x * x).sum::<f64>().sqrt();
        if r < radius_km {
            let message = format!("position_km: |r| = {r:.3} km is inside the {body} ({radius_km} km)");
            return self.reject_input("VALIDATION_ERROR", &format!("nav state of {:?}", nav.vehicle), message);
        }
        self.shared.stats.nav_states_accepted.fetch_add(1, Ordering::AcqRel);
        self.nav.insert(nav.vehicle.clone(), nav);
    }

    fn on_clock(&mut self, payload: &[u8]) {
        let tick = match proto::decode::<proto::ClockTickMsg>(payload) {
            Ok(proto::ClockTickMsg::V1(t)) => t,
            Err(e) => return self.reject_input("FORMAT_ERROR", "clock tick", e.to_string()),
        };
        if let Err(v) = tick.validate() {
            return self.reject_input("VALIDATION_ERROR", "clock tick", v.to_string());
        }
        self.shared.stats.clock_ticks_accepted.fetch_add(1, Ordering::AcqRel);
        if self.shared.clock.mode() == ClockMode::Sim && !self.shared.clock.set_ns(tick.sim_time_ns) {
            tracing::debug!("clock tick {} ns is older than the clock; ignored", tick.sim_time_ns);
        }
    }
}

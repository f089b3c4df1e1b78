//! What intake, the workers, housekeeping and shutdown share: configuration, clock, outbox and
//! session log, the job queue and table, counters, lifecycle, events, and idle waiting.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use lunar_proto::{self as proto, keys::Keys};

use super::answers::{AnswerJournal, StoredAnswer};
use super::clock::ActiveClock;
use super::config::DaemonConfig;
use super::job::{CancelFlag, CancelReason, Job, JobEnding};
use super::observation::{Observation, SessionLog};
use super::outbox::{Delivery, Outbox, Output};
use super::queue::JobQueue;
use super::signing::BurnSigner;

/// The `tracing` target of the daemon's events (one log line per published event).
pub const EVENT_LOG_TARGET: &str = "lunar_targetd::event";

/// Housekeeping counters (the `Housekeeping` message of proto/README.md).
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
    /// Records the service chose not to hand to the session log (rejections beyond the rate
    /// or budget, and their answers): reported with the recorder's own drops.
    pub records_withheld: AtomicU64,
    /// Rejections answered but not logged or published as events (the limiter's flood
    /// regime, `service::rejections`).
    pub rejections_suppressed: AtomicU64,
    /// Nav states older than (or as old as) the one held for their vehicle.
    pub nav_states_stale: AtomicU64,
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

#[derive(Debug)]
pub(super) struct JobEntry {
    pub(super) cancel: Arc<CancelFlag>,
    /// The result and burns as published, once finished.
    pub(super) finished: Option<Vec<Output>>,
}

#[derive(Debug, Default)]
pub(super) struct JobTable {
    pub(super) entries: HashMap<String, JobEntry>,
    finished_order: VecDeque<String>,
}

/// A log write intake holds back until it knows whether its input is recorded.
pub(super) enum HeldRecord {
    Output { key: String, clock_ns: Option<i64>, payload: Vec<u8> },
    Observation { observation: Observation, clock_ns: Option<i64> },
}

thread_local! {
    /// Intake's log writes while it handles one input (this thread only: workers publishing
    /// meanwhile log as usual).
    static HELD: std::cell::RefCell<Option<Vec<HeldRecord>>> = const { std::cell::RefCell::new(None) };
}

/// Whether this thread is holding its log writes (intake, inside `holding_log_writes`).
fn holding() -> bool {
    HELD.with(|h| h.borrow().is_some())
}

/// Holds `record` if this thread is holding its log writes; gives it back otherwise.
fn hold(record: HeldRecord) -> Option<HeldRecord> {
    HELD.with(|h| match h.borrow_mut().as_mut() {
        Some(held) => {
            held.push(record);
            None
        }
        None => Some(record),
    })
}

/// What intake, the workers, housekeeping and shutdown share.
pub struct Shared {
    pub config: DaemonConfig,
    pub keys: Keys,
    pub clock: Arc<ActiveClock>,
    outbox: Arc<dyn Outbox>,
    /// The session log, if any: every input, output and observation goes through here.
    log: Option<Arc<dyn SessionLog>>,
    /// Held by intake for a whole input and by a worker while it marks a job finished: the
    /// recorded order of inputs and job completions is the order intake saw them in.
    order: Mutex<()>,
    reported_drops: AtomicU64,
    pub queue: JobQueue<Job>,
    pub stats: ServiceStats,
    jobs: Mutex<JobTable>,
    /// Final answers are written here before they are published (none in tests and replay).
    journal: Mutex<Option<AnswerJournal>>,
    lifecycle: AtomicU8,
    hk_sequence: AtomicU64,
    event_sequence: AtomicU64,
    idle: Condvar,
    idle_lock: Mutex<()>,
    /// Signs published burns when the daemon has a key (never in replay: the key is not recorded).
    signer: std::sync::OnceLock<BurnSigner>,
}

impl Shared {
    pub fn new(
        config: DaemonConfig,
        clock: Arc<ActiveClock>,
        outbox: Arc<dyn Outbox>,
        log: Option<Arc<dyn SessionLog>>,
    ) -> Arc<Self> {
        Arc::new(Self {
            keys: config.keys(),
            queue: JobQueue::new(config.queue_capacity),
            config,
            clock,
            outbox,
            log,
            order: Mutex::new(()),
            reported_drops: AtomicU64::new(0),
            stats: ServiceStats::default(),
            jobs: Mutex::new(JobTable::default()),
            journal: Mutex::new(None),
            lifecycle: AtomicU8::new(lifecycle_code(proto::Lifecycle::Starting)),
            hk_sequence: AtomicU64::new(0),
            event_sequence: AtomicU64::new(0),
            idle: Condvar::new(),
            idle_lock: Mutex::new(()),
            signer: std::sync::OnceLock::new(),
        })
    }

    /// From now on every burn command and plan is followed by its signature. Set once, before
    /// the first input.
    pub fn set_signer(&self, signer: BurnSigner) {
        let _ = self.signer.set(signer);
    }

    pub fn signer(&self) -> Option<&BurnSigner> {
        self.signer.get()
    }

    pub(super) fn order(&self) -> std::sync::MutexGuard<'_, ()> {
        self.order.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn session_log(&self) -> Option<&Arc<dyn SessionLog>> {
        self.log.as_ref()
    }

    /// Logs (if logging) and publishes one output.
    pub fn emit(&self, output: Output) {
        if let Some(log) = &self.log {
            let clock_ns = self.clock.now_ns();
            if holding() {
                hold(HeldRecord::Output { key: output.key.clone(), clock_ns, payload: output.payload.clone() });
            } else {
                log.output(&output.key, clock_ns, &output.payload);
            }
        }
        self.outbox.publish(output);
    }

    pub(super) fn observe(&self, observation: &Observation, clock_ns: Option<i64>) {
        if let Some(log) = &self.log
            && let Some(HeldRecord::Observation { observation, clock_ns }) =
                hold(HeldRecord::Observation { observation: observation.clone(), clock_ns })
        {
            log.observation(&observation, clock_ns);
        }
    }

    /// Runs `f` with this thread's log writes held back instead of logged, and returns them in
    /// order: intake decides after handling an input whether it and its answers are recorded.
    pub(super) fn holding_log_writes<R>(&self, f: impl FnOnce() -> R) -> (R, Vec<HeldRecord>) {
        if self.log.is_none() {
            return (f(), Vec::new());
        }
        HELD.with(|h| *h.borrow_mut() = Some(Vec::new()));
        let r = f();
        let held = HELD.with(|h| h.borrow_mut().take()).unwrap_or_default();
        (r, held)
    }

    /// Logs held writes (intake: the input is recorded, its answers follow it).
    pub(super) fn log_held(&self, held: Vec<HeldRecord>) {
        let Some(log) = &self.log else { return };
        for record in held {
            match record {
                HeldRecord::Output { key, clock_ns, payload } => log.output(&key, clock_ns, &payload),
                HeldRecord::Observation { observation, clock_ns } => log.observation(&observation, clock_ns),
            }
        }
    }

    /// Records the log never got, whichever side left them out.
    pub fn recorder_drops(&self) -> u64 {
        self.log.as_ref().map_or(0, |r| r.dropped()) + self.stats.records_withheld.load(Ordering::Acquire)
    }

    pub(super) fn jobs(&self) -> std::sync::MutexGuard<'_, JobTable> {
        self.jobs.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn header(&self, sequence: u64, stamp_ns: i64) -> proto::Header {
        proto::Header { proto_version: proto::PROTO_VERSION, sequence, stamp_ns, source: self.config.instance.clone() }
    }

    pub fn now_or_zero(&self) -> i64 {
        self.clock.now_ns().unwrap_or(0)
    }

    pub fn lifecycle(&self) -> proto::Lifecycle {
        lifecycle_of_code(self.lifecycle.load(Ordering::Acquire))
    }

    fn set_lifecycle(&self, l: proto::Lifecycle) {
        self.lifecycle.store(lifecycle_code(l), Ordering::Release);
    }

    pub fn mark_running(&self) {
        self.set_lifecycle(proto::Lifecycle::Running);
        self.event(proto::Severity::Info, "STARTED", format!("{} accepting requests", self.config.instance));
    }

    /// Stop accepting: new requests are answered BUSY from now on.
    pub fn begin_drain(&self) {
        self.set_lifecycle(proto::Lifecycle::Draining);
        self.event(proto::Severity::Info, "DRAINING", "shutdown requested: no new requests".into());
    }

    pub fn mark_stopped(&self) {
        self.set_lifecycle(proto::Lifecycle::Stopped);
        self.event(proto::Severity::Info, "STOPPED", format!("{} stopped", self.config.instance));
    }

    /// Publishes an event (and logs it).
    pub fn event(&self, severity: proto::Severity, code: &str, message: String) {
        match severity {
            proto::Severity::Info => tracing::info!(target: EVENT_LOG_TARGET, code, "{message}"),
            proto::Severity::Warning => tracing::warn!(target: EVENT_LOG_TARGET, code, "{message}"),
            proto::Severity::Error => tracing::error!(target: EVENT_LOG_TARGET, code, "{message}"),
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
            recorder_drops: self.recorder_drops(),
        }
    }

    /// Housekeeping, and an event when the recorder has dropped records since the last one.
    pub fn publish_housekeeping(&self) {
        if self.log.is_some() {
            let dropped = self.recorder_drops();
            let before = self.reported_drops.swap(dropped, Ordering::AcqRel);
            if dropped > before {
                let message = format!(
                    "{} records were not recorded ({dropped} in this session: recorder backlog, byte budget, or \
                     rejected inputs beyond the rate limit)",
                    dropped - before
                );
                self.event(proto::Severity::Warning, "RECORDER_DROPS", message);
            }
        }
        let hk = proto::HousekeepingMsg::V1(self.housekeeping());
        self.publish_encoded(self.keys.housekeeping(&self.config.instance), &hk, Delivery::Droppable);
    }

    /// Encodes one output without publishing it (a final answer, published by `finish_job`).
    pub fn encode_output<T: serde::Serialize>(&self, key: String, msg: &T, delivery: Delivery) -> Option<Output> {
        match proto::encode(msg) {
            Ok(payload) => Some(Output { key, payload, delivery }),
            Err(e) => {
                tracing::error!("cannot encode an output for {key}: {e}");
                None
            }
        }
    }

    /// Encodes and publishes. Our own messages are bounded well below the size limit; should
    /// one ever fail to encode, that is a bug worth an event, not a panic.
    pub fn publish_encoded<T: serde::Serialize>(&self, key: String, msg: &T, delivery: Delivery) -> Option<Output> {
        let out = self.encode_output(key, msg, delivery)?;
        self.emit(out.clone());
        Some(out)
    }

    /// Start-up: remembers answers of earlier sessions (as finished jobs, for DUPLICATE
    /// answers) and, live, keeps the journal they came from for this session's answers. The
    /// restored answers are recorded, so replay starts from the same table.
    /// Answers journalled under other keys (another namespace or root: another bus) are not
    /// this daemon's to repeat, and are left out.
    pub fn restore(&self, journal: Option<AnswerJournal>, answers: Vec<StoredAnswer>) {
        let answers: Vec<StoredAnswer> = answers
            .into_iter()
            .filter(|a| a.outputs.iter().any(|(key, _)| *key == self.keys.result(&a.request_id)))
            .collect();
        if !answers.is_empty() {
            self.observe(&Observation::Restored { answers: answers.clone() }, self.clock.now_ns());
        }
        {
            let mut t = self.jobs();
            for a in answers {
                let outputs = a
                    .outputs
                    .into_iter()
                    .map(|(key, payload)| Output { key, payload, delivery: Delivery::Reliable })
                    .collect();
                let entry = JobEntry { cancel: Arc::new(CancelFlag::default()), finished: Some(outputs) };
                if t.entries.insert(a.request_id.clone(), entry).is_none() {
                    t.finished_order.push_back(a.request_id);
                }
            }
            self.forget_oldest(&mut t);
        }
        *self.journal.lock().unwrap_or_else(|p| p.into_inner()) = journal;
    }

    /// Worker side: a job has reached its final state with these answers (result, burns),
    /// not yet published. Under the order lock, as one step: the answers are journalled (synced
    /// to disk), published, and the job marked finished. An input handled meanwhile (a
    /// DUPLICATE of this id) finds the job either still running with its result to come, or
    /// finished with the stored result to send again, never in between.
    pub fn finish_job(&self, exchange: &str, ending: JobEnding, answers: Vec<Output>) {
        let _order = self.order();
        self.finish_job_ordered(exchange, answers, ending);
    }

    /// `finish_job` for a caller that already holds the order lock (intake).
    pub(super) fn finish_job_ordered(&self, exchange: &str, answers: Vec<Output>, ending: JobEnding) {
        if let Some(journal) = self.journal.lock().unwrap_or_else(|p| p.into_inner()).as_mut() {
            let stored = StoredAnswer {
                request_id: exchange.to_string(),
                outputs: answers.iter().map(|o| (o.key.clone(), o.payload.clone())).collect(),
            };
            if let Err(e) = journal.append(stored) {
                // The answer still goes out: a restart may then solve this id again.
                self.event(proto::Severity::Error, "JOURNAL_ERROR", format!("request {exchange}: {e}"));
            }
        }
        for out in &answers {
            self.emit(out.clone());
        }
        self.observe(
            &Observation::JobFinished {
                request_id: exchange.to_string(),
                started: ending.started,
                canceled: ending.canceled.map(|(reason, n)| (reason.code(), n)),
                solve_clock_ns: ending.solve_clock_ns,
            },
            self.clock.now_ns(),
        );
        let mut t = self.jobs();
        if let Some(e) = t.entries.get_mut(exchange) {
            e.finished = Some(answers);
        }
        t.finished_order.push_back(exchange.to_string());
        self.forget_oldest(&mut t);
        drop(t);
        self.notify_if_idle();
    }

    fn forget_oldest(&self, t: &mut JobTable) {
        while t.finished_order.len() > self.config.result_cache {
            if let Some(old) = t.finished_order.pop_front() {
                t.entries.remove(&old);
            }
        }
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

pub(super) fn truncate(mut s: String, max: usize) -> String {
    if s.len() > max {
        let mut cut = max;
        while !s.is_char_boundary(cut) {
            cut -= 1;
        }
        s.truncate(cut);
    }
    s
}

fn lifecycle_code(l: proto::Lifecycle) -> u8 {
    match l {
        proto::Lifecycle::Starting => 0,
        proto::Lifecycle::Running => 1,
        proto::Lifecycle::Draining => 2,
        proto::Lifecycle::Stopped => 3,
    }
}

fn lifecycle_of_code(code: u8) -> proto::Lifecycle {
    match code {
        0 => proto::Lifecycle::Starting,
        1 => proto::Lifecycle::Running,
        2 => proto::Lifecycle::Draining,
        _ => proto::Lifecycle::Stopped,
    }
}

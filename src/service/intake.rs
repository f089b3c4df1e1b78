//! Intake: every input passes here, in arrival order, on one thread.
//!
//! Each input is decoded, validated and answered (ack, event) before the next; accepted
//! requests go to the job queue. Nothing is dropped without a trace: a rejected input is
//! counted in housekeeping, raised as an event and, when it names a request id, answered on
//! that id's ack key. Outputs that answer an input carry the active-clock reading taken when
//! that input arrived, so the same inputs at the same clock readings give the same bytes.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use lunar_proto::{self as proto, Validate};
use serde::Deserialize;

use super::clock::ClockMode;
use super::engine::{Engine, JobError};
use super::job::{CancelFlag, CancelReason, Job, JobEnding, JobMode};
use super::observation::{Observation, TruncatedInput};
use super::outbox::Delivery;
use super::rejections::{Admission, Episode, RejectionLimiter};
use super::shared::{JobEntry, Shared, truncate};

/// Farther than this from its centre body, a nav state is not of a lunar mission (Earth's Hill
/// sphere is about 1.5e6 km): a rig's unit or frame error, not a state to solve from.
pub const MAX_NAV_RADIUS_KM: f64 = 2.0e6;
/// Faster than this relative to its centre body (escape speed at the Earth's surface is
/// 11.2 km/s), likewise.
pub const MAX_NAV_SPEED_KM_S: f64 = 30.0;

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

/// Rejection codes as the ack carries them (proto/README.md, `RequestAck`).
fn code_name(status: proto::AckStatus) -> &'static str {
    match status {
        proto::AckStatus::Accepted => "ACCEPTED",
        proto::AckStatus::FormatError => "FORMAT_ERROR",
        proto::AckStatus::ValidationError => "VALIDATION_ERROR",
        proto::AckStatus::Busy => "BUSY",
        proto::AckStatus::Duplicate => "DUPLICATE",
        proto::AckStatus::ExecutionError => "EXECUTION_ERROR",
        proto::AckStatus::NotOwner => "NOT_OWNER",
    }
}

/// What an input met at intake besides its bytes (recorded, so replay can give it back).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IntakeContext {
    pub clock_ns: Option<i64>,
    pub queue_len: u32,
    pub lifecycle: proto::Lifecycle,
    /// The payload's full length and digest (a replayed oversize input has only its
    /// recorded prefix).
    pub payload_len: u64,
    pub payload_fnv1a64: u64,
}

/// Intake's own state: lives on the intake thread only.
pub struct Service {
    shared: Arc<Shared>,
    nav: HashMap<String, proto::NavState>,
    /// The engine's start-of-solve checks, run at intake (none in transport-only tests).
    engine: Option<Arc<Engine>>,
    /// Live only: which rejections are logged and recorded (replay re-derives none of that).
    limiter: Option<RejectionLimiter>,
    /// The input being handled: its record's size, and the limiter's word if it was rejected.
    record_bytes: u64,
    input_len: u64,
    input_fnv1a64: u64,
    admission: Option<(Admission, Option<Episode>)>,
    /// The owner named by the key of the request or cancel being handled (`None`: anonymous).
    owner: Option<String>,
}

impl Service {
    /// Intake without the engine's checks (transport and accounting tests).
    pub fn new(shared: Arc<Shared>) -> Self {
        Self::build(shared, None)
    }

    /// Intake that also runs the engine's start-of-solve checks ([`Engine::check`]), as the
    /// daemon and replay do.
    pub fn with_engine(shared: Arc<Shared>, engine: Arc<Engine>) -> Self {
        Self::build(shared, Some(engine))
    }

    fn build(shared: Arc<Shared>, engine: Option<Arc<Engine>>) -> Self {
        let limiter = Some(RejectionLimiter::new(&shared.config.record, std::time::Instant::now()));
        Self {
            shared,
            nav: HashMap::new(),
            engine,
            limiter,
            record_bytes: 0,
            input_len: 0,
            input_fnv1a64: 0,
            admission: None,
            owner: None,
        }
    }

    pub fn shared(&self) -> &Arc<Shared> {
        &self.shared
    }

    /// Handles one input completely (decode, validate, answer, enqueue), then records it with
    /// what it met at intake and the answers it got. A rejection beyond the limiter's rate or
    /// budget is answered but neither logged nor recorded (only counted); an oversize input
    /// is recorded as its first bytes, its length and digest.
    pub fn handle(&mut self, input: &Input) {
        let shared = self.shared.clone();
        let _order = shared.order();
        let clock_ns = shared.clock.now_ns();
        let context = IntakeContext {
            clock_ns,
            queue_len: u32::try_from(shared.queue.len()).unwrap_or(u32::MAX),
            lifecycle: shared.lifecycle(),
            payload_len: input.payload.len() as u64,
            payload_fnv1a64: proto::codec::fnv1a64(&input.payload),
        };
        let (recorded, truncated) = if input.payload.len() > proto::MAX_MESSAGE_BYTES {
            let truncated = TruncatedInput { len: context.payload_len, fnv1a64: context.payload_fnv1a64 };
            (&input.payload[..TruncatedInput::PREFIX_BYTES], Some(truncated))
        } else {
            (&input.payload[..], None)
        };
        self.record_bytes = recorded.len() as u64;
        self.admission = None;
        let ((), held) = shared.holding_log_writes(|| self.dispatch(input, &context));
        let (admission, episode) = self.admission.take().unwrap_or((Admission::Logged, None));
        if admission == Admission::Suppressed {
            if shared.session_log().is_some() {
                let withheld = 1 + held.len() as u64;
                shared.stats.records_withheld.fetch_add(withheld, Ordering::AcqRel);
            }
        } else if let Some(log) = shared.session_log() {
            let input_sequence = log.input(&input.key, clock_ns, recorded);
            shared.observe(
                &Observation::Intake {
                    input_sequence,
                    clock_ns,
                    queue_len: context.queue_len,
                    lifecycle: context.lifecycle,
                    key: recorded_key(&shared, input),
                    truncated,
                },
                clock_ns,
            );
            shared.log_held(held);
        }
        if let Some(e) = episode {
            announce(&shared, e);
        }
    }

    /// Replay: handles a recorded input with the clock, queue length and lifecycle it met.
    pub fn handle_observed(&mut self, input: &Input, context: &IntakeContext) {
        if let Some(t) = context.clock_ns {
            self.shared.clock.set_ns(t);
        }
        self.limiter = None;
        self.dispatch(input, context);
    }

    /// Decodes an input, or says why not; an oversize input is refused by its full length
    /// (so its recorded prefix gives the same answer in replay).
    fn decode<T: serde::Serialize + serde::de::DeserializeOwned>(
        payload: &[u8],
        context: &IntakeContext,
    ) -> Result<T, proto::DecodeError> {
        if context.payload_len > proto::MAX_MESSAGE_BYTES as u64 {
            return Err(proto::DecodeError::TooLarge {
                bytes: usize::try_from(context.payload_len).unwrap_or(usize::MAX),
            });
        }
        proto::decode::<T>(payload)
    }

    fn dispatch(&mut self, input: &Input, context: &IntakeContext) {
        (self.input_len, self.input_fnv1a64) = (context.payload_len, context.payload_fnv1a64);
        let now = context.clock_ns.unwrap_or(0);
        match input.channel {
            InputChannel::Request | InputChannel::Cancel => {
                self.owner = None;
                self.owner = match self.shared.keys.owner_of(&input.key) {
                    Ok(owner) => owner.map(str::to_string),
                    Err(e) => {
                        // No ack: a key outside the owner layout has no answer key to use.
                        let what = if input.channel == InputChannel::Request { "request" } else { "cancel" };
                        return self.reject_input(
                            "VALIDATION_ERROR",
                            &format!("{what} on {}", input.key),
                            e.to_string(),
                        );
                    }
                };
                if input.channel == InputChannel::Request {
                    self.on_request(&input.payload, now, context)
                } else {
                    self.on_cancel(&input.payload, now, context)
                }
            }
            InputChannel::NavState => self.on_nav_state(&input.key, &input.payload, context),
            InputChannel::Clock => self.on_clock(&input.payload, context),
        }
    }

    /// Counts a rejected input and, unless the limiter says the flood is too heavy, logs it
    /// and publishes its event. The sender's ack (if any) goes out regardless.
    fn reject_input(&mut self, code: &str, what: &str, message: String) {
        self.shared.stats.commands_rejected.fetch_add(1, Ordering::AcqRel);
        let verdict = match self.limiter.as_mut() {
            Some(l) => l.admit(self.record_bytes, std::time::Instant::now()),
            None => (Admission::Logged, None),
        };
        self.admission = Some(verdict.clone());
        match verdict.0 {
            Admission::Logged => {
                self.shared.event(proto::Severity::Warning, code, format!("{what} rejected: {message}"))
            }
            Admission::Suppressed => {
                self.shared.stats.rejections_suppressed.fetch_add(1, Ordering::AcqRel);
            }
        }
    }

    /// The exchange a request id names in the input being handled: its owner's, or anonymous.
    fn exchange(&self, request_id: &str) -> String {
        proto::keys::exchange_id(self.owner.as_deref(), request_id)
    }

    /// Answers a request id on its owner's ack key (sequence 0 of that exchange).
    fn ack(&self, request_id: &str, status: proto::AckStatus, field: Option<String>, message: String, now: i64) {
        let msg = proto::RequestAckMsg::V1(proto::RequestAck {
            header: self.shared.header(0, now),
            request_id: request_id.to_string(),
            status,
            field,
            message: truncate(message, 1024),
        });
        self.shared.publish_encoded(self.shared.keys.ack(&self.exchange(request_id)), &msg, Delivery::Reliable);
    }

    fn reject_request(
        &mut self,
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
                self.reject_input(code, &format!("request {}", self.exchange(rid)), described);
                self.ack(rid, status, field, message, now);
            }
            // Nobody can be answered by id: the event names the bytes, so that their sender
            // (which knows its own payload) can tell the rejection is its own.
            None => {
                let what = format!(
                    "request (no readable request_id; payload {} bytes, fnv1a64 {:016x})",
                    self.input_len, self.input_fnv1a64
                );
                self.reject_input(code, &what, described)
            }
        }
    }

    fn on_request(&mut self, payload: &[u8], now: i64, context: &IntakeContext) {
        let request = match Self::decode::<proto::TargetRequestMsg>(payload, context) {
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
        if let Err((field, reason)) = self.shared.config.access.check(self.owner.as_deref(), &request.vehicle) {
            self.reject_request(Some(rid), proto::AckStatus::NotOwner, Some(field.into()), reason, now);
            return;
        }
        if let Some(engine) = &self.engine
            && let Err(JobError::Invalid { field, reason }) = engine.check(&request)
        {
            self.reject_request(Some(rid), proto::AckStatus::ValidationError, Some(field), reason, now);
            return;
        }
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
        if let (Some(n), Some(now_ns)) = (&nav, context.clock_ns) {
            let age_s = self.shared.clock.mode().reading_tdb_s(now_ns) - n.epoch_tdb_s;
            let max_age_s = self.shared.config.nav.max_age_s;
            if age_s > max_age_s {
                let message = format!(
                    "the nav state of {:?} (epoch {} s TDB) is {age_s:.3} s old on the active clock: more than \
                     nav.max_age_s = {max_age_s} s",
                    request.vehicle, n.epoch_tdb_s
                );
                self.reject_request(Some(rid), proto::AckStatus::ExecutionError, Some("vehicle".into()), message, now);
                return;
            }
        }
        if context.queue_len as usize >= self.shared.queue.capacity() {
            let message = format!("the job queue is full ({} waiting)", self.shared.queue.capacity());
            self.reject_request(Some(rid), proto::AckStatus::Busy, None, message, now);
            return;
        }
        // Ack before the job can start, so the ack precedes its telemetry on the wire.
        let cancel = Arc::new(CancelFlag::default());
        let exchange = self.exchange(rid);
        self.shared.jobs().entries.insert(exchange.clone(), JobEntry { cancel: cancel.clone(), finished: None });
        self.shared.stats.commands_accepted.fetch_add(1, Ordering::AcqRel);
        self.ack(rid, proto::AckStatus::Accepted, None, "accepted".into(), now);
        let job = Job { exchange, request, nav, cancel, stamp_ns: now, mode: JobMode::Live };
        if let Err(job) = self.shared.queue.try_push(job) {
            // Only intake pushes and it checked for room: the queue was closed by a shutdown
            // that overtook this input. The job still gets its final result.
            job.cancel.raise(CancelReason::Shutdown);
            let answers = super::workers::unrun_answers(&self.shared, &job);
            self.shared.finish_job_ordered(
                &job.exchange,
                answers,
                JobEnding { started: false, canceled: Some((CancelReason::Shutdown, 0)), solve_clock_ns: None },
            );
        }
    }

    /// True when `rid` is known: the sender gets DUPLICATE and, if finished, the stored result
    /// again on its result key (byte for byte); nothing is re-run. The burn command is never
    /// published again: a guidance consumer on the vehicle's burn key would take a second copy
    /// for a second burn. A burn goes out once per request id.
    fn answer_duplicate(&mut self, rid: &str, now: i64) -> bool {
        let exchange = self.exchange(rid);
        let stored = {
            let t = self.shared.jobs();
            match t.entries.get(&exchange) {
                None => return false,
                Some(e) => e.finished.clone(),
            }
        };
        let message = match &stored {
            Some(_) => "request id already answered: the stored result follows (its burn command went out once)",
            None => "request id already accepted and still running: its result will follow",
        };
        self.reject_request(Some(rid), proto::AckStatus::Duplicate, Some("request_id".into()), message.into(), now);
        let result_key = self.shared.keys.result(&exchange);
        for out in stored.into_iter().flatten().filter(|o| o.key == result_key) {
            self.shared.emit(out);
        }
        true
    }

    fn on_cancel(&mut self, payload: &[u8], now: i64, context: &IntakeContext) {
        let cancel = match Self::decode::<proto::CancelRequestMsg>(payload, context) {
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
        let exchange = self.exchange(rid);
        let (flag, owned_by_another) = {
            let t = self.shared.jobs();
            let flag = t.entries.get(&exchange).map(|e| (e.cancel.clone(), e.finished.is_some()));
            let another = flag.is_none() && t.entries.keys().any(|x| x.rsplit('/').next() == Some(rid));
            (flag, another)
        };
        match flag {
            // The id is known under another identity: refused on the sender's own ack key,
            // and the owner's request runs on undisturbed.
            None if owned_by_another => {
                let message = format!("request {rid:?} belongs to another identity");
                self.reject_input("NOT_OWNER", &format!("cancel {exchange}"), format!("request_id: {message}"));
                self.ack(rid, proto::AckStatus::NotOwner, Some("request_id".into()), format!("cancel: {message}"), now);
            }
            None => {
                let message = format!("no request with id {rid:?} is known");
                self.reject_input("VALIDATION_ERROR", &format!("cancel {exchange}"), format!("request_id: {message}"));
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
                self.shared.event(proto::Severity::Info, "CANCEL", format!("cancel {exchange}: already finished"));
            }
            Some((flag, false)) => {
                self.shared.stats.commands_accepted.fetch_add(1, Ordering::AcqRel);
                flag.raise(CancelReason::Requested);
                self.shared.event(proto::Severity::Info, "CANCEL", format!("cancel {exchange}: requested"));
            }
        }
    }

    /// Keeps the newest good nav state per vehicle. Rejected with a named event: undecodable,
    /// invalid, on another vehicle's key, inside or far beyond its centre body, too fast,
    /// outside the ephemeris, older than (or as old as) the one held, or one vehicle too many.
    fn on_nav_state(&mut self, key: &str, payload: &[u8], context: &IntakeContext) {
        let nav = match Self::decode::<proto::NavStateMsg>(payload, context) {
            Ok(proto::NavStateMsg::V1(n)) => n,
            Err(e) => return self.reject_input("FORMAT_ERROR", &format!("nav state on {key}"), e.to_string()),
        };
        let what = format!("nav state of {:?}", nav.vehicle);
        if let Err(v) = nav.validate() {
            return self.reject_input("VALIDATION_ERROR", &what, v.to_string());
        }
        if key != self.shared.keys.nav_state(&nav.vehicle) {
            let message = format!("vehicle: {:?} does not match the key {key}", nav.vehicle);
            return self.reject_input("VALIDATION_ERROR", "nav state", message);
        }
        if let Err(message) = plausible_nav_state(&nav) {
            return self.reject_input("VALIDATION_ERROR", &what, message);
        }
        if let Some(engine) = &self.engine
            && let Err(JobError::Invalid { field, reason }) = engine.check_nav_state(&nav)
        {
            return self.reject_input("VALIDATION_ERROR", &what, format!("{field}: {reason}"));
        }
        match self.nav.get(&nav.vehicle) {
            Some(held) if held.epoch_tdb_s >= nav.epoch_tdb_s => {
                self.shared.stats.nav_states_stale.fetch_add(1, Ordering::AcqRel);
                let message = format!(
                    "epoch_tdb_s: {} is not after the held nav state's {}: the newest is kept",
                    nav.epoch_tdb_s, held.epoch_tdb_s
                );
                return self.reject_input("NAV_STATE_STALE", &what, message);
            }
            None if self.nav.len() >= self.shared.config.nav.max_vehicles => {
                let message =
                    format!("vehicle: nav states of {} vehicles are held already (nav.max_vehicles)", self.nav.len());
                return self.reject_input("VALIDATION_ERROR", &what, message);
            }
            _ => {}
        }
        self.shared.stats.nav_states_accepted.fetch_add(1, Ordering::AcqRel);
        self.nav.insert(nav.vehicle.clone(), nav);
    }

    fn on_clock(&mut self, payload: &[u8], context: &IntakeContext) {
        let tick = match Self::decode::<proto::ClockTickMsg>(payload, context) {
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

/// One event when flood suppression begins, and one (with the count) when it ends.
/// The key an input's observation must carry for replay to give it back: a nav state's (its
/// vehicle), and an owned request's or cancel's (its owner: the recording keeps such inputs on
/// one channel per kind, `…/targeting/request/*`, so that senders cannot grow its channel table).
fn recorded_key(shared: &Shared, input: &Input) -> Option<String> {
    let anonymous = match input.channel {
        InputChannel::NavState => return Some(input.key.clone()),
        InputChannel::Clock => return None,
        InputChannel::Request => shared.keys.request(),
        InputChannel::Cancel => shared.keys.cancel(),
    };
    (input.key != anonymous).then(|| input.key.clone())
}

fn announce(shared: &Shared, episode: Episode) {
    let record = &shared.config.record;
    match episode {
        Episode::Began { budget_spent } => {
            let why = if budget_spent {
                format!("the session's budget of {} bytes for rejected inputs is spent", record.rejected_budget_bytes)
            } else {
                format!(
                    "more than {} rejected inputs per second (burst {})",
                    record.rejected_per_s, record.rejected_burst
                )
            };
            let message = format!(
                "{why}: further rejections are answered but not logged, published as events or recorded (counted in \
                 housekeeping recorder_drops)"
            );
            shared.event(proto::Severity::Warning, "REJECTIONS_SUPPRESSED", message);
        }
        Episode::Ended { suppressed } => {
            let message = format!("{suppressed} rejected inputs were answered without a log line, event or record");
            shared.event(proto::Severity::Info, "REJECTIONS_RESUMED", message);
        }
    }
}

/// A state a lunar mission can be in: outside its centre body, within
/// [`MAX_NAV_RADIUS_KM`] of it, slower than [`MAX_NAV_SPEED_KM_S`]. The reason names the field.
fn plausible_nav_state(nav: &proto::NavState) -> Result<(), String> {
    let (body, radius_km) = match nav.frame {
        proto::StateFrame::IcrfEarth => ("Earth", crate::astro::constants::de421::EARTH_MEAN_RADIUS_KM),
        proto::StateFrame::IcrfMoon => ("Moon", crate::astro::constants::de421::MOON_MEAN_RADIUS_KM),
    };
    let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (r, v) = (norm(&nav.position_km), norm(&nav.velocity_km_s));
    if r < radius_km {
        return Err(format!("position_km: |r| = {r:.3} km is inside the {body} ({radius_km} km)"));
    }
    if r > MAX_NAV_RADIUS_KM {
        return Err(format!("position_km: |r| = {r:.6e} km is beyond {MAX_NAV_RADIUS_KM:.1e} km of the {body}"));
    }
    if v > MAX_NAV_SPEED_KM_S {
        return Err(format!("velocity_km_s: |v| = {v:.3} km/s is above {MAX_NAV_SPEED_KM_S} km/s"));
    }
    Ok(())
}

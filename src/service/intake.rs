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
use super::observation::Observation;
use super::outbox::Delivery;
use super::shared::{JobEntry, Shared, truncate};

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
    /// The engine's start-of-solve checks, run at intake (none in transport-only tests).
    engine: Option<Arc<Engine>>,
}

impl Service {
    /// Intake without the engine's checks (transport and accounting tests).
    pub fn new(shared: Arc<Shared>) -> Self {
        Self { shared, nav: HashMap::new(), engine: None }
    }

    /// Intake that also runs the engine's start-of-solve checks ([`Engine::check`]), as the
    /// daemon and replay do.
    pub fn with_engine(shared: Arc<Shared>, engine: Arc<Engine>) -> Self {
        Self { shared, nav: HashMap::new(), engine: Some(engine) }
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
        if let Some(log) = shared.session_log() {
            let input_sequence = log.input(&input.key, clock_ns, &input.payload);
            shared.observe(
                &Observation::Intake {
                    input_sequence,
                    clock_ns,
                    queue_len: context.queue_len,
                    lifecycle: context.lifecycle,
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
                JobEnding { started: false, canceled: Some((CancelReason::Shutdown, 0)) },
            );
        }
    }

    /// True when `rid` is known: the sender gets DUPLICATE and, if finished, the stored result
    /// again on its result key (byte for byte); nothing is re-run. The burn command is never
    /// published again: a guidance consumer on the vehicle's burn key would take a second copy
    /// for a second burn. A burn goes out once per request id.
    fn answer_duplicate(&self, rid: &str, now: i64) -> bool {
        let stored = {
            let t = self.shared.jobs();
            match t.entries.get(rid) {
                None => return false,
                Some(e) => e.finished.clone(),
            }
        };
        let message = match &stored {
            Some(_) => "request id already answered: the stored result follows (its burn command went out once)",
            None => "request id already accepted and still running: its result will follow",
        };
        self.reject_request(Some(rid), proto::AckStatus::Duplicate, Some("request_id".into()), message.into(), now);
        let result_key = self.shared.keys.result(rid);
        for out in stored.into_iter().flatten().filter(|o| o.key == result_key) {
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

//! Offline replay: a recording's inputs, in recorded order, with the recorded clock and
//! intake observations, through the same intake and worker code (no Zenoh, no threads), every
//! request-answering output compared byte for byte with the recording.
//!
//! Compared: acks, telemetry, results, burns, plans, scan progress and grids, grouped by (topic, request id) and in order
//! within a group. Not compared: housekeeping and events, which follow the wall-clock timer and
//! intake's event counter rather than the inputs (they are counted in the report).

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use lunar_proto as proto;
use serde_json::Value;

use super::{CONFIG_ATTACHMENT, OBSERVATION_TOPIC, Observation, RecordError, channels};
use crate::service::engine::Engine;
use crate::service::outbox::CollectingOutbox;
use crate::service::{
    ActiveClock, CancelReason, DaemonConfig, Input, InputChannel, IntakeContext, Job, JobMode, Service, Shared,
};

/// One message as recorded.
#[derive(Clone, Debug)]
pub struct RecordedMessage {
    /// The MCAP channel's topic: a key, or a kind of key with `*` for its id.
    pub topic: String,
    /// The key it was published on, as far as the payload tells ([`channels::concrete_key`]);
    /// the topic itself when it does not decode.
    pub key: String,
    pub sequence: u32,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// A session file, read back.
pub struct Recording {
    pub messages: Vec<RecordedMessage>,
    pub metadata: BTreeMap<String, String>,
    pub config_toml: Option<String>,
}

impl Recording {
    pub fn read(bytes: &[u8]) -> Result<Self, RecordError> {
        let mut messages = Vec::new();
        for m in mcap::MessageStream::new(bytes)? {
            let m = m?;
            let data = m.data.into_owned();
            messages.push(RecordedMessage {
                key: channels::concrete_key(&m.channel.topic, &data).unwrap_or_else(|| m.channel.topic.clone()),
                topic: m.channel.topic.clone(),
                sequence: m.sequence,
                log_time: m.log_time,
                data,
            });
        }
        messages.sort_by_key(|m| m.sequence);
        let (mut metadata, mut config_toml) = (BTreeMap::new(), None);
        for record in mcap::read::LinearReader::new(bytes)? {
            match record? {
                mcap::records::Record::Metadata(m) if m.name == super::METADATA_NAME => metadata = m.metadata,
                mcap::records::Record::Attachment { header, data, .. } if header.name == CONFIG_ATTACHMENT => {
                    config_toml = Some(String::from_utf8_lossy(&data).into_owned());
                }
                _ => {}
            }
        }
        Ok(Self { messages, metadata, config_toml })
    }
}

/// Where replay and recording first disagree.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    pub topic: String,
    pub request_id: String,
    /// Position within the (topic, request id) group.
    pub index: usize,
    /// MCAP sequence of the recorded message (None: the recording has fewer).
    pub recorded_sequence: Option<u32>,
    /// The first differing field of the decoded messages (a JSON path), or why they differ.
    pub field: String,
    pub recorded: String,
    pub replayed: String,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let seq = self.recorded_sequence.map_or("-".into(), |s| s.to_string());
        write!(
            f,
            "{} (request {}, message {} of its group, recorded sequence {seq}): {}: recorded {} / replayed {}",
            self.topic, self.request_id, self.index, self.field, self.recorded, self.replayed
        )
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct ReplayReport {
    pub inputs: usize,
    pub jobs_run: usize,
    pub outputs_compared: usize,
    pub outputs_not_compared: usize,
    /// Requests whose job had not finished when the recording ends (a recovered crash).
    pub unfinished_jobs: usize,
    pub divergences: usize,
    pub first_divergence: Option<Divergence>,
}

fn is_compared(topic: &str) -> bool {
    let s = channels::schema_for_topic(topic);
    [
        channels::REQUEST_ACK,
        channels::TELEMETRY,
        channels::RESULT,
        channels::BURN,
        channels::PLAN,
        channels::PROGRESS,
        channels::GRID,
    ]
    .contains(&s)
}

/// Checks a recorded `BurnSignature` against the replayed payload on its signed key for its
/// request; `Err` says why it does not hold.
fn verify_recorded_signature(data: &[u8], replayed: &[crate::service::Output]) -> Result<(), String> {
    let proto::BurnSignatureMsg::V1(sig) =
        proto::decode::<proto::BurnSignatureMsg>(data).map_err(|e| format!("undecodable signature: {e}"))?;
    let signed = replayed
        .iter()
        .find(|o| o.key == sig.signed_key && request_id_of(&o.key, &o.payload) == sig.request_id)
        .ok_or_else(|| format!("no replayed message on {} for {}", sig.signed_key, sig.request_id))?;
    crate::service::signing::verify(&sig.public_key, &signed.payload, &sig.signature)
        .map_err(|e| format!("{}: {e}", sig.signed_key))
}

/// The request id an output answers (decoded), for grouping.
fn request_id_of(topic: &str, data: &[u8]) -> String {
    let s = channels::schema_for_topic(topic);
    let rid = if s == channels::REQUEST_ACK {
        proto::decode::<proto::RequestAckMsg>(data).ok().map(|proto::RequestAckMsg::V1(m)| m.request_id)
    } else if s == channels::TELEMETRY {
        proto::decode::<proto::ConvergenceTelemetryMsg>(data)
            .ok()
            .map(|proto::ConvergenceTelemetryMsg::V1(m)| m.request_id)
    } else if s == channels::RESULT {
        proto::decode::<proto::TargetingResultMsg>(data).ok().map(|proto::TargetingResultMsg::V1(m)| m.request_id)
    } else if s == channels::BURN {
        proto::decode::<proto::BurnCommandMsg>(data).ok().map(|proto::BurnCommandMsg::V1(m)| m.request_id)
    } else if s == channels::PLAN {
        proto::decode::<proto::BurnPlanMsg>(data).ok().map(|proto::BurnPlanMsg::V1(m)| m.request_id)
    } else if s == channels::SIGNATURE {
        proto::decode::<proto::BurnSignatureMsg>(data).ok().map(|proto::BurnSignatureMsg::V1(m)| m.request_id)
    } else if s == channels::PROGRESS {
        proto::decode::<proto::ScanProgressMsg>(data).ok().map(|proto::ScanProgressMsg::V1(m)| m.request_id)
    } else if s == channels::GRID {
        proto::decode::<proto::ScanGridMsg>(data).ok().map(|proto::ScanGridMsg::V1(m)| m.request_id)
    } else if s == channels::MAP_PROGRESS {
        proto::decode::<proto::MapProgressMsg>(data).ok().map(|proto::MapProgressMsg::V1(m)| m.request_id)
    } else if s == channels::MAP {
        proto::decode::<proto::FeasibilityGridMsg>(data).ok().map(|proto::FeasibilityGridMsg::V1(m)| m.request_id)
    } else {
        None
    };
    rid.unwrap_or_else(|| "?".into())
}

/// A decoded output as JSON, for naming the field that differs.
pub fn decode_to_json(topic: &str, data: &[u8]) -> Option<Value> {
    let s = channels::schema_for_topic(topic);
    macro_rules! j {
        ($t:ty) => {
            proto::decode::<$t>(data).ok().and_then(|m| serde_json::to_value(m).ok())
        };
    }
    if s == channels::REQUEST_ACK {
        j!(proto::RequestAckMsg)
    } else if s == channels::TELEMETRY {
        j!(proto::ConvergenceTelemetryMsg)
    } else if s == channels::RESULT {
        j!(proto::TargetingResultMsg)
    } else if s == channels::BURN {
        j!(proto::BurnCommandMsg)
    } else if s == channels::PLAN {
        j!(proto::BurnPlanMsg)
    } else if s == channels::PROGRESS {
        j!(proto::ScanProgressMsg)
    } else if s == channels::GRID {
        j!(proto::ScanGridMsg)
    } else if s == channels::MAP_PROGRESS {
        j!(proto::MapProgressMsg)
    } else if s == channels::MAP {
        j!(proto::FeasibilityGridMsg)
    } else if s == channels::TARGET_REQUEST {
        j!(proto::TargetRequestMsg)
    } else if s == channels::HOUSEKEEPING {
        j!(proto::HousekeepingMsg)
    } else if s == channels::EVENT {
        j!(proto::EventMsg)
    } else if s == channels::NAV_STATE {
        j!(proto::NavStateMsg)
    } else {
        None
    }
}

fn first_json_difference(a: &Value, b: &Value, path: &str) -> Option<(String, String, String)> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = first_json_difference(va, vb, &p) {
                            return Some(d);
                        }
                    }
                    None => return Some((p, va.to_string(), "(absent)".into())),
                }
            }
            None
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            x.iter().zip(y).enumerate().find_map(|(i, (va, vb))| first_json_difference(va, vb, &format!("{path}[{i}]")))
        }
        _ if a == b => None,
        _ => Some((if path.is_empty() { "(message)".into() } else { path.to_string() }, a.to_string(), b.to_string())),
    }
}

fn describe(topic: &str, recorded: &[u8], replayed: &[u8]) -> (String, String, String) {
    match (decode_to_json(topic, recorded), decode_to_json(topic, replayed)) {
        (Some(a), Some(b)) => first_json_difference(&a, &b, "").unwrap_or_else(|| {
            ("(bytes)".into(), format!("{} bytes", recorded.len()), format!("{} bytes", replayed.len()))
        }),
        (None, _) => ("(undecodable recorded message)".into(), format!("{recorded:02x?}"), format!("{replayed:02x?}")),
        (_, None) => ("(undecodable replayed message)".into(), format!("{recorded:02x?}"), format!("{replayed:02x?}")),
    }
}

fn input_channel(keys: &lunar_proto::keys::Keys, topic: &str) -> Option<InputChannel> {
    let under = |base: String| topic == base || topic.strip_prefix(&base).is_some_and(|rest| rest.starts_with('/'));
    if under(keys.request()) {
        Some(InputChannel::Request)
    } else if under(keys.cancel()) {
        Some(InputChannel::Cancel)
    } else if topic == keys.clock() {
        Some(InputChannel::Clock)
    } else if channels::schema_for_topic(topic) == channels::NAV_STATE {
        Some(InputChannel::NavState)
    } else {
        None
    }
}

/// Replays a recording and compares. `engine` must be built like the recording daemon's.
pub fn replay(recording: &Recording) -> Result<ReplayReport, RecordError> {
    let config_toml = recording
        .config_toml
        .as_deref()
        .ok_or_else(|| RecordError::Invalid(format!("no {CONFIG_ATTACHMENT} attachment")))?;
    let config = DaemonConfig::from_toml(config_toml).map_err(|e| RecordError::Invalid(e.to_string()))?;
    let ephemeris = Engine::load_ephemeris(&config.engine).map_err(RecordError::Invalid)?;
    let engine = Arc::new(Engine::new(ephemeris, &config.engine));
    let keys = config.keys();
    let outbox = Arc::new(CollectingOutbox::default());
    let clock = Arc::new(ActiveClock::pinned(config.clock));
    let shared = Shared::new(config, clock, outbox.clone(), None);
    let mut service = Service::with_engine(shared.clone(), engine.clone());

    let by_sequence: HashMap<u64, &RecordedMessage> =
        recording.messages.iter().map(|m| (u64::from(m.sequence), m)).collect();
    let mut pending: HashMap<String, Job> = HashMap::new();
    let (mut inputs, mut jobs_run) = (0usize, 0usize);
    for m in recording.messages.iter().filter(|m| m.topic == OBSERVATION_TOPIC) {
        let observation: Observation = postcard::from_bytes(&m.data)
            .map_err(|e| RecordError::Invalid(format!("observation {}: {e}", m.sequence)))?;
        match observation {
            Observation::Intake { input_sequence, clock_ns, queue_len, lifecycle, key, truncated } => {
                let Some(input) = by_sequence.get(&input_sequence) else {
                    // A recovered file may end between an input and its observation's partner.
                    continue;
                };
                let Some(channel) = input_channel(&keys, &input.topic) else {
                    return Err(RecordError::Invalid(format!("input on unknown topic {}", input.topic)));
                };
                let (payload_len, payload_fnv1a64) = match truncated {
                    Some(t) => (t.len, t.fnv1a64),
                    None => (input.data.len() as u64, proto::codec::fnv1a64(&input.data)),
                };
                let context = IntakeContext { clock_ns, queue_len, lifecycle, payload_len, payload_fnv1a64 };
                let key = key.unwrap_or_else(|| input.topic.clone());
                service.handle_observed(&Input { channel, key, payload: input.data.clone() }, &context);
                inputs += 1;
                while let Some(job) = shared.queue.try_pop() {
                    pending.insert(job.exchange.clone(), job);
                }
            }
            Observation::Restored { answers } => shared.restore(None, answers),
            Observation::JobFinished { request_id, started, canceled, solve_clock_ns } => {
                let Some(mut job) = pending.remove(&request_id) else {
                    return Err(RecordError::Invalid(format!("job {request_id} finished but was never accepted")));
                };
                let canceled = canceled.map(|(r, n)| (CancelReason::from_code(r), n));
                job.mode = JobMode::Replay { started, canceled, solve_clock_ns };
                crate::service::workers::run_job(&shared, &engine, &job);
                jobs_run += 1;
            }
        }
    }

    // Compare per (topic, request id), in order.
    type Groups = BTreeMap<(String, String), Vec<(Option<u32>, Vec<u8>)>>;
    let mut recorded: Groups = BTreeMap::new();
    let mut outputs_not_compared = 0usize;
    let input_topics = |t: &str| input_channel(&keys, t).is_some() || t == OBSERVATION_TOPIC;
    for m in recording.messages.iter().filter(|m| !input_topics(&m.topic)) {
        if is_compared(&m.topic) {
            let rid = request_id_of(&m.topic, &m.data);
            // Files from before per-kind channels have a channel per concrete key.
            recorded
                .entry((channels::channel_topic(&m.topic).into_owned(), rid))
                .or_default()
                .push((Some(m.sequence), m.data.clone()));
        } else {
            outputs_not_compared += 1;
        }
    }
    let mut replayed: Groups = BTreeMap::new();
    let outputs = outbox.take();
    for o in outputs.iter().filter(|o| is_compared(&o.key)).cloned() {
        let rid = request_id_of(&o.key, &o.payload);
        // Grouped by channel, as the recording is (one channel per kind of per-id key).
        let topic = channels::channel_topic(&o.key).into_owned();
        replayed.entry((topic, rid)).or_default().push((None, o.payload));
    }
    let unfinished: std::collections::HashSet<&String> = pending.keys().collect();
    let (mut compared, mut divergences, mut first) = (0usize, 0usize, None);
    let all_keys: std::collections::BTreeSet<_> = recorded.keys().chain(replayed.keys()).cloned().collect();
    for key in all_keys {
        let empty = Vec::new();
        let rec = recorded.get(&key).unwrap_or(&empty);
        let rep = replayed.get(&key).unwrap_or(&empty);
        // A job cut off by a crash: its telemetry is in the recording, its rerun is not.
        let n = if unfinished.contains(&key.1) { rec.len().min(rep.len()) } else { rec.len().max(rep.len()) };
        for i in 0..n {
            compared += 1;
            let (r, p) = (rec.get(i), rep.get(i));
            let same = matches!((r, p), (Some(a), Some(b)) if a.1 == b.1);
            if !same {
                divergences += 1;
                if first.is_none() {
                    let (field, recorded_value, replayed_value) = match (r, p) {
                        (Some(a), Some(b)) => describe(&key.0, &a.1, &b.1),
                        (Some(_), None) => ("(message)".into(), "present".into(), "(not produced)".into()),
                        _ => ("(message)".into(), "(absent)".into(), "produced".into()),
                    };
                    first = Some(Divergence {
                        topic: key.0.clone(),
                        request_id: key.1.clone(),
                        index: i,
                        recorded_sequence: r.and_then(|x| x.0),
                        field,
                        recorded: recorded_value,
                        replayed: replayed_value,
                    });
                }
            }
        }
    }
    // Signatures cannot be made again (the key is not recorded): each recorded one must verify
    // against the replayed bytes it signs, which holds exactly when they are bit-identical.
    for m in recording.messages.iter().filter(|m| channels::schema_for_topic(&m.topic) == channels::SIGNATURE) {
        compared += 1;
        outputs_not_compared = outputs_not_compared.saturating_sub(1);
        let Err(reason) = verify_recorded_signature(&m.data, &outputs) else { continue };
        divergences += 1;
        if first.is_none() {
            first = Some(Divergence {
                topic: m.topic.clone(),
                request_id: request_id_of(&m.topic, &m.data),
                index: 0,
                recorded_sequence: Some(m.sequence),
                field: "signature".into(),
                recorded: "a signature".into(),
                replayed: reason,
            });
        }
    }
    Ok(ReplayReport {
        inputs,
        jobs_run,
        outputs_compared: compared,
        outputs_not_compared,
        unfinished_jobs: pending.len(),
        divergences,
        first_divergence: first,
    })
}

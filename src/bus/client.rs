//! A client of `lunar-targetd`: publishes nav states and requests and follows one request's
//! exchange (ack → telemetry → result → burn command and burn plan). Used by `lunar-target request` and the tests.

use std::time::Duration;

use lunar_proto::{self as proto, keys::Keys};
use tokio::time::{Instant, timeout_at};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::query::Reply;
use zenoh::sample::Sample;

use super::BusError;
use super::zconfig::connect_only;

pub struct Client {
    pub session: zenoh::Session,
    pub keys: Keys,
    /// The identity this client sends as: its requests and cancels go to
    /// `…/targeting/{request,cancel}/<owner>` and its answers come under `…/<kind>/<owner>/<rid>`
    /// (proto/README.md, "Owners"). `None`: the anonymous keys.
    pub owner: Option<String>,
    /// The daemon's Ed25519 public key: when set, a success waits for the signatures of its
    /// burns and checks them ([`Exchange::verified`]).
    pub verify_key: Option<[u8; 32]>,
}

/// What one request produced, in arrival order per key.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Exchange {
    pub ack: Option<proto::RequestAck>,
    pub telemetry: Vec<proto::ConvergenceTelemetry>,
    pub result: Option<proto::TargetingResult>,
    pub burn: Option<proto::BurnCommand>,
    pub plan: Option<proto::BurnPlan>,
    /// A scan's cells as they finish, and its grid.
    pub progress: Vec<proto::ScanProgress>,
    pub grid: Option<proto::ScanGrid>,
    /// A feasibility map's cells as decided, and its grid.
    pub map_progress: Vec<proto::MapProgress>,
    pub map: Option<proto::FeasibilityGrid>,
    /// The daemon's signatures of this request's burn command and plan, when it signs.
    pub signatures: Vec<proto::BurnSignature>,
    /// With [`Client::verify_key`] set and burns received: how many verified, or why not.
    pub verified: Option<Result<usize, String>>,
    /// The daemon's event for these bytes when it could not read a request id from them
    /// (nothing else answers such a request): matched by the payload's FNV-1a digest.
    pub unread_rejection: Option<proto::Event>,
}

impl Exchange {
    pub fn accepted(&self) -> bool {
        self.ack.as_ref().is_some_and(|a| matches!(a.status, proto::AckStatus::Accepted | proto::AckStatus::Duplicate))
    }
    pub fn succeeded(&self) -> bool {
        self.result.as_ref().is_some_and(|r| r.state == proto::GoalState::Succeeded)
    }

    /// Checks that the burn command and the plan received are the ones the holder of
    /// `public_key` signed (`service::signing`): each must have a signature on its key that
    /// verifies over its exact bytes (re-encoded: postcard has one encoding per value and the
    /// decoder refuses any other). Returns how many messages were checked.
    pub fn verify_signatures(&self, keys: &Keys, public_key: &[u8; 32]) -> Result<usize, String> {
        let bytes = |r: Result<Vec<u8>, proto::EncodeError>| r.map_err(|e| e.to_string());
        let mut signed: Vec<(String, Vec<u8>, &str)> = Vec::new();
        if let Some(b) = &self.burn {
            let payload = bytes(proto::encode(&proto::BurnCommandMsg::V1(b.clone())))?;
            signed.push((keys.burn(&b.vehicle), payload, b.request_id.as_str()));
        }
        if let Some(p) = &self.plan {
            let payload = bytes(proto::encode(&proto::BurnPlanMsg::V1(p.clone())))?;
            signed.push((keys.plan(&p.vehicle), payload, p.request_id.as_str()));
        }
        if signed.is_empty() {
            return Err("nothing to verify: no burn command or plan was received".into());
        }
        for (key, bytes, request_id) in &signed {
            let sig = self
                .signatures
                .iter()
                .find(|s| s.signed_key == *key && s.request_id == *request_id)
                .ok_or_else(|| format!("{key}: no signature was received for {request_id}"))?;
            crate::service::signing::verify(public_key, bytes, &sig.signature).map_err(|e| format!("{key}: {e}"))?;
        }
        Ok(signed.len())
    }
}

/// What arrives while an exchange runs: a solver iteration, or a scan's finished cell.
#[derive(Clone, Copy, Debug)]
pub enum Update<'a> {
    Telemetry(&'a proto::ConvergenceTelemetry),
    Cell(&'a proto::ScanProgress),
    MapCell(&'a proto::MapProgress),
}

fn timeout_error(what: &str, t: Duration) -> BusError {
    BusError::Timeout { what: what.into(), seconds: t.as_secs_f64() }
}

fn decode_sample<T: serde::Serialize + serde::de::DeserializeOwned>(s: &Sample, what: &str) -> Result<T, BusError> {
    proto::decode::<T>(&s.payload().to_bytes())
        .map_err(|e| BusError::Zenoh(format!("undecodable {what} on {}: {e}", s.key_expr())))
}

impl Client {
    /// Opens a peer session that only connects (no listener, no scouting).
    pub async fn connect(endpoints: &[String], keys: Keys) -> Result<Self, BusError> {
        let session = zenoh::open(connect_only(endpoints)?).await.map_err(BusError::zenoh)?;
        Ok(Self { session, keys, owner: None, verify_key: None })
    }

    /// The same client, sending as `owner`.
    pub fn owned_by(mut self, owner: Option<String>) -> Self {
        self.owner = owner;
        self
    }

    fn exchange(&self, request_id: &str) -> String {
        proto::keys::exchange_id(self.owner.as_deref(), request_id)
    }

    /// Waits until a daemon's liveliness token is visible (`instance = None`: any daemon).
    pub async fn wait_for_daemon(&self, instance: Option<&str>, within: Duration) -> Result<String, BusError> {
        let key = self.keys.alive(instance.unwrap_or("*"));
        let sub = self.session.liveliness().declare_subscriber(&key).history(true).await.map_err(BusError::zenoh)?;
        let deadline = Instant::now() + within;
        loop {
            let sample = timeout_at(deadline, sub.recv_async())
                .await
                .map_err(|_| timeout_error(&format!("a daemon on {key}"), within))?
                .map_err(BusError::zenoh)?;
            if sample.kind() == zenoh::sample::SampleKind::Put {
                return Ok(sample.key_expr().as_str().to_string());
            }
        }
    }

    /// Publishes raw bytes on a key once a subscriber matches it.
    pub async fn put_when_matched(&self, key: &str, payload: Vec<u8>, within: Duration) -> Result<(), BusError> {
        let publisher = self.session.declare_publisher(key.to_string()).await.map_err(BusError::zenoh)?;
        let deadline = Instant::now() + within;
        if !publisher.matching_status().await.map_err(BusError::zenoh)?.matching() {
            let listener = publisher.matching_listener().await.map_err(BusError::zenoh)?;
            loop {
                let status = timeout_at(deadline, listener.recv_async())
                    .await
                    .map_err(|_| timeout_error(&format!("a subscriber of {key}"), within))?
                    .map_err(BusError::zenoh)?;
                if status.matching() {
                    break;
                }
            }
        }
        publisher.put(payload).await.map_err(BusError::zenoh)
    }

    pub async fn publish_nav(&self, nav: proto::NavState, within: Duration) -> Result<(), BusError> {
        let key = self.keys.nav_state(&nav.vehicle);
        let bytes = proto::encode(&proto::NavStateMsg::V1(nav)).map_err(|e| BusError::Setup(e.to_string()))?;
        self.put_when_matched(&key, bytes, within).await
    }

    pub async fn publish_cancel(&self, cancel: proto::CancelRequest, within: Duration) -> Result<(), BusError> {
        let bytes = proto::encode(&proto::CancelRequestMsg::V1(cancel)).map_err(|e| BusError::Setup(e.to_string()))?;
        self.put_when_matched(&self.keys.cancel_of(self.owner.as_deref()), bytes, within).await
    }

    /// Subscribes to the exchange of `request_id` and asks the daemon for the ack of the next
    /// send of it (before anything is sent: see `bus::lookup`).
    pub async fn follow(&self, request_id: &str, vehicle: &str) -> Result<Follower, BusError> {
        let sub = |key: String| async move { self.session.declare_subscriber(key).await.map_err(BusError::zenoh) };
        let x = self.exchange(request_id);
        let ack_query =
            self.session.get(self.keys.ack(&x)).timeout(ANSWER_QUERY_TIMEOUT).await.map_err(BusError::zenoh)?;
        Ok(Follower {
            request_id: request_id.to_string(),
            session: self.session.clone(),
            result_key: self.keys.result(&x),
            ack: sub(self.keys.ack(&x)).await?,
            feedback: sub(self.keys.feedback(&x)).await?,
            result: sub(self.keys.result(&x)).await?,
            burn: sub(self.keys.burn(vehicle)).await?,
            plan: sub(self.keys.plan(vehicle)).await?,
            signature: sub(self.keys.signature(vehicle)).await?,
            progress: sub(self.keys.progress(&x)).await?,
            grid: sub(self.keys.grid(&x)).await?,
            map_progress: sub(self.keys.map_progress(&x)).await?,
            map: sub(self.keys.map(&x)).await?,
            expects_burn_command: true,
            expects_grid: false,
            expects_map: false,
            expects_signatures: false,
            events: sub(self.keys.event("*")).await?,
            payload_digest: None,
            ack_query,
        })
    }

    /// Sends a request and follows it to its end (or until `within` runs out). `progress` sees
    /// each telemetry message and scan cell as it arrives. Sent once: the ack and the result also come by
    /// query, so an answer published before a subscription reached the daemon is not lost.
    pub async fn request(
        &self,
        request: &proto::TargetRequest,
        within: Duration,
        progress: &mut dyn FnMut(Update<'_>),
    ) -> Result<Exchange, BusError> {
        let mut follower = self.follow(&request.request_id, &request.vehicle).await?;
        follower.expects_burn_command = request.spec.answers_with_burn_command();
        follower.expects_grid = request.spec.answers_with_grid();
        follower.expects_map = request.spec.answers_with_map();
        follower.expects_signatures = self.verify_key.is_some() && !follower.expects_grid && !follower.expects_map;
        let bytes =
            proto::encode(&proto::TargetRequestMsg::V1(request.clone())).map_err(|e| BusError::Setup(e.to_string()))?;
        follower.expect_payload(&bytes);
        let deadline = Instant::now() + within;
        self.put_when_matched(&self.keys.request_of(self.owner.as_deref()), bytes, within).await?;
        let mut ex = follower.collect(deadline.saturating_duration_since(Instant::now()), progress).await?;
        if let Some(key) = &self.verify_key
            && (ex.burn.is_some() || ex.plan.is_some())
        {
            ex.verified = Some(ex.verify_signatures(&self.keys, key));
        }
        Ok(ex)
    }
}

/// How long the daemon may hold an ack or result query (it is replied as soon as the answer
/// is published; the exchange's own deadline ends the wait sooner).
const ANSWER_QUERY_TIMEOUT: Duration = Duration::from_secs(600);
/// After a result query ends without a reply (evicted, or no daemon), the next one goes after
/// this pause.
const REQUERY_AFTER: Duration = Duration::from_millis(200);
/// How long a verifying client waits for the signatures after the burns: the daemon publishes
/// them right behind the burns, so a daemon that has not signed by then does not sign.
const SIGNATURE_GRACE: Duration = Duration::from_secs(2);

/// Subscriptions to one request's keys, and its ack query.
pub struct Follower {
    request_id: String,
    session: zenoh::Session,
    result_key: String,
    ack: Subscriber<FifoChannelHandler<Sample>>,
    feedback: Subscriber<FifoChannelHandler<Sample>>,
    result: Subscriber<FifoChannelHandler<Sample>>,
    burn: Subscriber<FifoChannelHandler<Sample>>,
    plan: Subscriber<FifoChannelHandler<Sample>>,
    signature: Subscriber<FifoChannelHandler<Sample>>,
    progress: Subscriber<FifoChannelHandler<Sample>>,
    grid: Subscriber<FifoChannelHandler<Sample>>,
    map_progress: Subscriber<FifoChannelHandler<Sample>>,
    map: Subscriber<FifoChannelHandler<Sample>>,
    /// Whether a success ends with a `BurnCommand` as well as the plan (every kind but LOI
    /// and scans).
    pub expects_burn_command: bool,
    /// Whether a success ends with a `ScanGrid` instead of burns (a scan).
    pub expects_grid: bool,
    /// Whether a success ends with a `FeasibilityGrid` instead of burns (a feasibility map).
    pub expects_map: bool,
    /// Whether a success waits for the daemon's signatures of its burns too (a daemon with a
    /// signing key, and a client that verifies).
    pub expects_signatures: bool,
    /// The daemons' events, for a rejection of bytes without a readable id.
    events: Subscriber<FifoChannelHandler<Sample>>,
    /// How the daemon names the request's bytes in such an event (`fnv1a64 <16 hex>`).
    payload_digest: Option<String>,
    ack_query: FifoChannelHandler<Reply>,
}

/// The next sample a query replies with; `None` once it has ended (an error reply counts as
/// no reply).
async fn next_reply(query: Option<&FifoChannelHandler<Reply>>) -> Option<Sample> {
    let Some(q) = query else { return std::future::pending().await };
    loop {
        match q.recv_async().await {
            Ok(reply) => match reply.into_result() {
                Ok(sample) => return Some(sample),
                Err(e) => tracing::debug!("query error reply: {:?}", e.payload().try_to_string()),
            },
            Err(_) => return None,
        }
    }
}

impl Follower {
    /// The bytes about to be sent: a rejection event that names them ends the exchange.
    pub fn expect_payload(&mut self, payload: &[u8]) {
        self.payload_digest = Some(format!("fnv1a64 {:016x}", proto::codec::fnv1a64(payload)));
    }

    /// Gathers ack, telemetry, result, burn command and plan until the exchange is complete: a
    /// rejection ends it at the ack; a success ends it when its plan (and, for a single-impulse
    /// kind, its burn command) has come; any other result ends it there. A DUPLICATE ends at the
    /// stored result (its burns went out once, to the first send).
    pub async fn collect(&self, within: Duration, progress: &mut dyn FnMut(Update<'_>)) -> Result<Exchange, BusError> {
        let deadline = Instant::now() + within;
        let mut ex = Exchange::default();
        let mut ack_query = Some(&self.ack_query);
        let mut result_query = None;
        let mut requery_at = Instant::now();
        // When the last of the burns came: signatures are published right after it, so after
        // SIGNATURE_GRACE without them the daemon is not signing (the exchange ends, unverified).
        let mut burns_done_at: Option<Instant> = None;
        loop {
            // The ack is always awaited: a known id's stored result can come (by query) first.
            let done = match (&ex.ack, &ex.result) {
                _ if ex.unread_rejection.is_some() => true,
                (Some(a), _) if !matches!(a.status, proto::AckStatus::Accepted | proto::AckStatus::Duplicate) => true,
                // A scan's grid follows a SUCCEEDED or CANCELED result.
                (Some(a), Some(r)) if self.expects_grid && a.status != proto::AckStatus::Duplicate => {
                    ex.grid.is_some() || r.state == proto::GoalState::Aborted
                }
                (Some(a), Some(r)) if self.expects_map && a.status != proto::AckStatus::Duplicate => {
                    ex.map.is_some() || r.state == proto::GoalState::Aborted
                }
                (Some(a), Some(r)) => {
                    let burns = ex.plan.is_some() && (ex.burn.is_some() || !self.expects_burn_command);
                    if burns && burns_done_at.is_none() {
                        burns_done_at = Some(Instant::now());
                    }
                    let gave_up = burns_done_at.is_some_and(|t| t.elapsed() >= SIGNATURE_GRACE);
                    let signed = |n: usize| !self.expects_signatures || ex.signatures.len() >= n || gave_up;
                    r.state != proto::GoalState::Succeeded
                        || (burns && signed(1 + usize::from(self.expects_burn_command)))
                        || a.status == proto::AckStatus::Duplicate
                }
                _ => false,
            };
            if done {
                // Telemetry published before the result may still be in the channel.
                while let Ok(Some(s)) = self.feedback.try_recv() {
                    let proto::ConvergenceTelemetryMsg::V1(t) = decode_sample(&s, "telemetry")?;
                    progress(Update::Telemetry(&t));
                    ex.telemetry.push(t);
                }
                while let Ok(Some(s)) = self.progress.try_recv() {
                    let proto::ScanProgressMsg::V1(p) = decode_sample(&s, "scan progress")?;
                    progress(Update::Cell(&p));
                    ex.progress.push(p);
                }
                while let Ok(Some(s)) = self.map_progress.try_recv() {
                    let proto::MapProgressMsg::V1(p) = decode_sample(&s, "map progress")?;
                    progress(Update::MapCell(&p));
                    ex.map_progress.push(p);
                }
                ex.progress.sort_by_key(|p| p.header.sequence);
                ex.map_progress.sort_by_key(|p| p.header.sequence);
                return Ok(ex);
            }
            if ex.result.is_none() && result_query.is_none() && Instant::now() >= requery_at {
                let left = deadline.saturating_duration_since(Instant::now()).max(Duration::from_millis(1));
                result_query = Some(self.session.get(&self.result_key).timeout(left).await.map_err(BusError::zenoh)?);
            }
            let what = if ex.ack.is_none() { "the ack" } else { "the result" };
            let waiting_for_result = ex.result.is_none();
            let waiting_for_signatures = self.expects_signatures && burns_done_at.is_some();
            let signatures_due = burns_done_at.map_or(requery_at, |t| t + SIGNATURE_GRACE);
            // Biased, in publication order: when several are already queued (a late reader),
            // the ack is taken before the telemetry, the telemetry before the result.
            let step = async {
                let z = BusError::zenoh;
                Ok::<Got, BusError>(tokio::select! {
                    biased;
                    s = self.ack.recv_async() => Got::Ack(s.map_err(z)?),
                    s = next_reply(ack_query), if ack_query.is_some() => s.map_or(Got::AckQueryEnded, Got::Ack),
                    s = self.feedback.recv_async() => Got::Telemetry(s.map_err(z)?),
                    s = self.result.recv_async() => Got::Result(s.map_err(z)?),
                    s = next_reply(result_query.as_ref()), if result_query.is_some() => {
                        s.map_or(Got::ResultQueryEnded, Got::Result)
                    }
                    s = self.burn.recv_async() => Got::Burn(s.map_err(z)?),
                    s = self.plan.recv_async() => Got::Plan(s.map_err(z)?),
                    s = self.signature.recv_async() => Got::Signature(s.map_err(z)?),
                    s = self.progress.recv_async() => Got::Progress(s.map_err(z)?),
                    s = self.grid.recv_async() => Got::Grid(s.map_err(z)?),
                    s = self.map_progress.recv_async() => Got::MapProgress(s.map_err(z)?),
                    s = self.map.recv_async() => Got::Map(s.map_err(z)?),
                    s = self.events.recv_async(), if self.payload_digest.is_some() => Got::Event(s.map_err(z)?),
                    _ = tokio::time::sleep_until(requery_at), if result_query.is_none() && waiting_for_result => {
                        Got::Requery
                    }
                    _ = tokio::time::sleep_until(signatures_due), if waiting_for_signatures => Got::SignaturesDue,
                })
            };
            let got = match timeout_at(deadline, step).await {
                Ok(r) => r?,
                Err(_) => return Err(timeout_error(what, within)),
            };
            match got {
                Got::Ack(sample) => {
                    let proto::RequestAckMsg::V1(a) = decode_sample(&sample, "ack")?;
                    // A cancel's rejection also lands on this key; the request's ack comes first.
                    if ex.ack.is_none() {
                        ex.ack = Some(a);
                    }
                }
                Got::Telemetry(sample) => {
                    let proto::ConvergenceTelemetryMsg::V1(t) = decode_sample(&sample, "telemetry")?;
                    progress(Update::Telemetry(&t));
                    ex.telemetry.push(t);
                }
                Got::Result(sample) => {
                    let proto::TargetingResultMsg::V1(r) = decode_sample(&sample, "result")?;
                    ex.result = Some(r);
                }
                Got::Burn(sample) => {
                    let proto::BurnCommandMsg::V1(b) = decode_sample(&sample, "burn")?;
                    if b.request_id == self.request_id {
                        ex.burn = Some(b);
                    }
                }
                Got::Plan(sample) => {
                    let proto::BurnPlanMsg::V1(p) = decode_sample(&sample, "plan")?;
                    if p.request_id == self.request_id {
                        ex.plan = Some(p);
                    }
                }
                Got::Signature(sample) => {
                    let proto::BurnSignatureMsg::V1(s) = decode_sample(&sample, "burn signature")?;
                    if s.request_id == self.request_id {
                        ex.signatures.push(s);
                    }
                }
                Got::Progress(sample) => {
                    let proto::ScanProgressMsg::V1(p) = decode_sample(&sample, "scan progress")?;
                    progress(Update::Cell(&p));
                    ex.progress.push(p);
                }
                Got::Grid(sample) => {
                    let proto::ScanGridMsg::V1(g) = decode_sample(&sample, "scan grid")?;
                    ex.grid = Some(g);
                }
                Got::MapProgress(sample) => {
                    let proto::MapProgressMsg::V1(p) = decode_sample(&sample, "map progress")?;
                    progress(Update::MapCell(&p));
                    ex.map_progress.push(p);
                }
                Got::Map(sample) => {
                    let proto::FeasibilityGridMsg::V1(m) = decode_sample(&sample, "feasibility grid")?;
                    ex.map = Some(m);
                }
                Got::Event(sample) => {
                    let proto::EventMsg::V1(e) = decode_sample(&sample, "event")?;
                    if self.payload_digest.as_ref().is_some_and(|d| e.message.contains(d.as_str())) {
                        ex.unread_rejection = Some(e);
                    }
                }
                // The subscription still carries the ack.
                Got::AckQueryEnded => ack_query = None,
                Got::ResultQueryEnded => {
                    result_query = None;
                    requery_at = Instant::now() + REQUERY_AFTER;
                }
                Got::Requery | Got::SignaturesDue => {}
            }
        }
    }
}

/// What one wait of `collect` brought.
enum Got {
    Ack(Sample),
    Telemetry(Sample),
    Result(Sample),
    Burn(Sample),
    Plan(Sample),
    Signature(Sample),
    Progress(Sample),
    Grid(Sample),
    MapProgress(Sample),
    Map(Sample),
    Event(Sample),
    AckQueryEnded,
    ResultQueryEnded,
    Requery,
    SignaturesDue,
}

//! A client of `lunar-targetd`: publishes nav states and requests and follows one request's
//! exchange (ack → telemetry → result → burn). Used by `lunar-target request` and the tests.

use std::time::Duration;

use lunar_proto::{self as proto, keys::Keys};
use tokio::time::{Instant, timeout_at};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

use super::BusError;
use super::zconfig::connect_only;

/// How long an instant answer may take before the request is sent again (see `request`):
/// long enough that a loaded machine does not resend (a resend is a second, visible DUPLICATE).
const RESEND_AFTER: Duration = Duration::from_secs(10);

pub struct Client {
    pub session: zenoh::Session,
    pub keys: Keys,
}

/// What one request produced, in arrival order per key.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Exchange {
    pub ack: Option<proto::RequestAck>,
    pub telemetry: Vec<proto::ConvergenceTelemetry>,
    pub result: Option<proto::TargetingResult>,
    pub burn: Option<proto::BurnCommand>,
}

impl Exchange {
    pub fn accepted(&self) -> bool {
        self.ack.as_ref().is_some_and(|a| matches!(a.status, proto::AckStatus::Accepted | proto::AckStatus::Duplicate))
    }
    pub fn succeeded(&self) -> bool {
        self.result.as_ref().is_some_and(|r| r.state == proto::GoalState::Succeeded)
    }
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
        Ok(Self { session, keys })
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
        self.put_when_matched(&self.keys.cancel(), bytes, within).await
    }

    /// Subscribes to the exchange of `request_id` (before anything is sent).
    pub async fn follow(&self, request_id: &str, vehicle: &str) -> Result<Follower, BusError> {
        let sub = |key: String| async move { self.session.declare_subscriber(key).await.map_err(BusError::zenoh) };
        Ok(Follower {
            request_id: request_id.to_string(),
            ack: sub(self.keys.ack(request_id)).await?,
            feedback: sub(self.keys.feedback(request_id)).await?,
            result: sub(self.keys.result(request_id)).await?,
            burn: sub(self.keys.burn(vehicle)).await?,
        })
    }

    /// Sends a request and follows it to its end (or until `within` runs out). `progress` sees
    /// each telemetry message as it arrives.
    pub async fn request(
        &self,
        request: &proto::TargetRequest,
        within: Duration,
        progress: &mut dyn FnMut(&proto::ConvergenceTelemetry),
    ) -> Result<Exchange, BusError> {
        let follower = self.follow(&request.request_id, &request.vehicle).await?;
        let bytes =
            proto::encode(&proto::TargetRequestMsg::V1(request.clone())).map_err(|e| BusError::Setup(e.to_string()))?;
        let deadline = Instant::now() + within;
        self.put_when_matched(&self.keys.request(), bytes.clone(), within).await?;
        // A subscription declared just before the request may not have reached the daemon when
        // an instant answer (a rejection, or a DUPLICATE's stored result) is published. Requests
        // are idempotent by id, so a stalled exchange is simply asked again.
        let mut ex = Exchange::default();
        for _ in 0..3 {
            let left = deadline.saturating_duration_since(Instant::now());
            let (got, stalled) = follower.collect_inner(left, progress, Some(RESEND_AFTER), ex).await?;
            ex = got;
            if !stalled {
                return Ok(ex);
            }
            self.put_when_matched(&self.keys.request(), bytes.clone(), left).await?;
        }
        let left = deadline.saturating_duration_since(Instant::now());
        Ok(follower.collect_inner(left, progress, None, ex).await?.0)
    }
}

/// Subscriptions to one request's keys.
pub struct Follower {
    request_id: String,
    ack: Subscriber<FifoChannelHandler<Sample>>,
    feedback: Subscriber<FifoChannelHandler<Sample>>,
    result: Subscriber<FifoChannelHandler<Sample>>,
    burn: Subscriber<FifoChannelHandler<Sample>>,
}

impl Follower {
    /// Gathers ack, telemetry, result and burn until the exchange is complete: a rejection
    /// ends it at the ack; a success ends it at the burn; any other result ends it there.
    pub async fn collect(
        &self,
        within: Duration,
        progress: &mut dyn FnMut(&proto::ConvergenceTelemetry),
    ) -> Result<Exchange, BusError> {
        Ok(self.collect_inner(within, progress, None, Exchange::default()).await?.0)
    }

    /// As `collect`, continuing `ex`; with `stall`, returns `(ex, true)` when nothing has arrived
    /// for that long while the ack is missing or is a DUPLICATE still waiting for its result.
    async fn collect_inner(
        &self,
        within: Duration,
        progress: &mut dyn FnMut(&proto::ConvergenceTelemetry),
        stall: Option<Duration>,
        mut ex: Exchange,
    ) -> Result<(Exchange, bool), BusError> {
        let deadline = Instant::now() + within;
        loop {
            let done = match (&ex.ack, &ex.result) {
                (Some(a), _) if !matches!(a.status, proto::AckStatus::Accepted | proto::AckStatus::Duplicate) => true,
                // A DUPLICATE gets the stored result only: its burn went out once, to the first.
                (a, Some(r)) => {
                    r.state != proto::GoalState::Succeeded
                        || ex.burn.is_some()
                        || a.as_ref().is_some_and(|a| a.status == proto::AckStatus::Duplicate)
                }
                _ => false,
            };
            if done {
                // Telemetry published before the result may still be in the channel.
                while let Ok(Some(s)) = self.feedback.try_recv() {
                    let proto::ConvergenceTelemetryMsg::V1(t) = decode_sample(&s, "telemetry")?;
                    progress(&t);
                    ex.telemetry.push(t);
                }
                return Ok((ex, false));
            }
            let what = if ex.ack.is_none() { "the ack" } else { "the result" };
            // Biased, in publication order: when several are already queued (a late reader),
            // the ack is taken before the telemetry, the telemetry before the result.
            let step = async {
                tokio::select! {
                    biased;
                    s = self.ack.recv_async() => Ok::<_, BusError>((0, s.map_err(BusError::zenoh)?)),
                    s = self.feedback.recv_async() => Ok((1, s.map_err(BusError::zenoh)?)),
                    s = self.result.recv_async() => Ok((2, s.map_err(BusError::zenoh)?)),
                    s = self.burn.recv_async() => Ok((3, s.map_err(BusError::zenoh)?)),
                }
            };
            let waiting_on_instant_answer = match &ex.ack {
                None => true,
                Some(a) => a.status == proto::AckStatus::Duplicate && ex.result.is_none(),
            };
            let step_deadline = match stall {
                Some(s) if waiting_on_instant_answer => deadline.min(Instant::now() + s),
                _ => deadline,
            };
            let (which, sample) = match timeout_at(step_deadline, step).await {
                Ok(r) => r?,
                Err(_) if step_deadline < deadline => return Ok((ex, true)),
                Err(_) => return Err(timeout_error(what, within)),
            };
            match which {
                0 => {
                    let proto::RequestAckMsg::V1(a) = decode_sample(&sample, "ack")?;
                    // A cancel's rejection also lands on this key; the request's ack comes first.
                    if ex.ack.is_none() {
                        ex.ack = Some(a);
                    }
                }
                1 => {
                    let proto::ConvergenceTelemetryMsg::V1(t) = decode_sample(&sample, "telemetry")?;
                    progress(&t);
                    ex.telemetry.push(t);
                }
                2 => {
                    let proto::TargetingResultMsg::V1(r) = decode_sample(&sample, "result")?;
                    ex.result = Some(r);
                }
                _ => {
                    let proto::BurnCommandMsg::V1(b) = decode_sample(&sample, "burn")?;
                    if b.request_id == self.request_id {
                        ex.burn = Some(b);
                    }
                }
            }
        }
    }
}

//! `lunar-targetd` on Zenoh.
//!
//! Threads: Zenoh's own runtime delivers samples to subscriber callbacks, which only copy the
//! bytes into the intake channel (never blocking Zenoh's receive path); one intake thread runs
//! [`Service::handle`] in arrival order; `workers` solver threads; one publisher thread; one
//! housekeeping thread. The async side only opens and closes the session and waits for the
//! shutdown signal. With `[live_view]`, the subscribers and the outbox also offer what they
//! carry to the live view (`live_view`), which never blocks them.

use std::future::Future;
use std::sync::Arc;
use std::sync::mpsc;
use std::time::Duration;

use super::BusError;
use super::live_view::{LiveView, LiveViewOutbox};
use super::lookup::AnswerLookup;
use super::publisher::ZenohOutbox;
use super::zconfig::zenoh_config;
use crate::record::{Recorder, RecorderOptions, SessionInfo};
use crate::service::answers::AnswerJournal;
use crate::service::engine::Engine;
use crate::service::shutdown::{ShutdownReport, drain_or_cancel};
use crate::service::signing::{BurnSigner, hex};
use crate::service::workers::WorkerPool;
use crate::service::{ActiveClock, DaemonConfig, Input, InputChannel, Outbox, Service};
use crate::service::{SessionLog, Shared};

/// Outputs waiting for the publisher thread.
const OUTBOX_CAPACITY: usize = 4096;
/// Unanswered ack/result queries held for their answer (`lookup`).
const HELD_QUERIES: usize = 4096;
/// Inputs larger than this are not offered to the live view (a request is a few hundred bytes;
/// a flood of large payloads must not be copied twice).
const LIVE_VIEW_MAX_INPUT_BYTES: usize = 64 * 1024;

/// Runs the daemon until `shutdown` resolves, then drains or cancels, publishes the final
/// results and closes the session. Returns what the shutdown did.
pub async fn run(config: DaemonConfig, shutdown: impl Future<Output = ()>) -> Result<ShutdownReport, BusError> {
    let ephemeris = Engine::load_ephemeris(&config.engine).map_err(BusError::Setup)?;
    let live_view = if config.live_view.enabled {
        Some(LiveView::start(&config.live_view, ephemeris.clone()).await?)
    } else {
        None
    };
    let engine = Arc::new(Engine::new(ephemeris, &config.engine));
    let signer = match &config.signing.key_file {
        Some(path) => Some(BurnSigner::load(path).map_err(|e| BusError::Config(e.to_string()))?),
        None => None,
    };
    let zconf = zenoh_config(&config.zenoh)?;
    let session = zenoh::open(zconf).await.map_err(BusError::zenoh)?;
    tracing::info!(zid = %session.zid(), instance = %config.instance, "zenoh session open");

    let lookup = Arc::new(AnswerLookup::new(&config.keys(), config.result_cache, HELD_QUERIES));
    let outbox = ZenohOutbox::start(session.clone(), OUTBOX_CAPACITY, Some(lookup.clone()))
        .map_err(|e| BusError::Setup(e.to_string()))?;
    let clock = Arc::new(ActiveClock::new(config.clock));
    let drain_timeout = Duration::from_millis(config.drain_timeout_ms);
    let close_timeout = Duration::from_millis(config.close_timeout_ms);
    let hk_period = Duration::from_millis(config.housekeeping_period_ms);
    let recorder = if config.record.enabled {
        let options = RecorderOptions {
            dir: config.record.dir.clone(),
            flush_interval: Duration::from_millis(config.record.flush_interval_ms),
            channel_capacity: config.record.channel_capacity,
            chunk_size_bytes: config.record.chunk_size_bytes,
            max_session_bytes: config.record.max_session_bytes,
        };
        let info = SessionInfo {
            session_id: format!("{}-{}", config.instance, std::process::id()),
            clock_mode: format!("{:?}", config.clock).to_lowercase(),
            config_toml: config.to_toml(),
            started_unix_ns: crate::service::clock::wall_now_ns(),
        };
        let r = Recorder::start(&options, &info).map_err(|e| BusError::Setup(format!("recorder: {e}")))?;
        tracing::info!(path = %r.part_path().display(), "recording");
        Some(r)
    } else {
        None
    };
    let published: Arc<dyn Outbox> = match &live_view {
        Some(view) => Arc::new(LiveViewOutbox { inner: outbox.clone(), view: view.clone() }),
        None => outbox.clone(),
    };
    let shared = Shared::new(config, clock, published, recorder.clone().map(|r| r as Arc<dyn SessionLog>));
    let keys = shared.keys.clone();
    if let Some(signer) = signer {
        tracing::info!(public_key = %hex(&signer.public_key()), "burns are signed (Ed25519)");
        shared.set_signer(signer);
    }
    if shared.config.answers.journal {
        let path = &shared.config.answers.path;
        let (journal, restored) =
            AnswerJournal::open(path, shared.config.result_cache).map_err(|e| BusError::Setup(e.to_string()))?;
        tracing::info!(path = %path.display(), restored = restored.len(), "answered-request journal");
        shared.restore(Some(journal), restored);
    }

    let workers = WorkerPool::start(shared.clone(), engine.clone()).map_err(|e| BusError::Setup(e.to_string()))?;
    let (input_tx, input_rx) = mpsc::channel::<Input>();
    let intake = {
        let mut service = Service::with_engine(shared.clone(), engine);
        std::thread::Builder::new()
            .name("intake".into())
            .spawn(move || {
                while let Ok(input) = input_rx.recv() {
                    service.handle(&input);
                }
            })
            .map_err(|e| BusError::Setup(e.to_string()))?
    };

    let mut subscribers = Vec::new();
    for (channel, key) in [
        (InputChannel::NavState, keys.nav_state_all()),
        (InputChannel::Clock, keys.clock()),
        (InputChannel::Request, keys.request_all()),
        (InputChannel::Cancel, keys.cancel_all()),
    ] {
        let tx = input_tx.clone();
        // The view draws arcs from nav states and requests; it has no use for the rest.
        let view = live_view.clone().filter(|_| matches!(channel, InputChannel::NavState | InputChannel::Request));
        let sub = session
            .declare_subscriber(&key)
            .callback(move |sample: zenoh::sample::Sample| {
                let input = Input {
                    channel,
                    key: sample.key_expr().as_str().to_string(),
                    payload: sample.payload().to_bytes().into_owned(),
                };
                if let Some(view) = &view
                    && input.payload.len() <= LIVE_VIEW_MAX_INPUT_BYTES
                {
                    view.offer(&input.key, &input.payload);
                }
                // Fails only once intake has stopped, during shutdown.
                let _ = tx.send(input);
            })
            .await
            .map_err(BusError::zenoh)?;
        subscribers.push(sub);
    }
    drop(input_tx);
    let mut queryables = Vec::new();
    for key in lookup.key_exprs() {
        let lookup = lookup.clone();
        let q = session
            .declare_queryable(&key)
            .callback(move |query| lookup.on_query(query))
            .await
            .map_err(BusError::zenoh)?;
        queryables.push(q);
    }

    let (hk_stop_tx, hk_stop_rx) = mpsc::channel::<()>();
    let housekeeping = {
        let shared = shared.clone();
        let outbox = outbox.clone();
        let view = live_view.clone();
        std::thread::Builder::new()
            .name("housekeeping".into())
            .spawn(move || {
                shared.publish_housekeeping();
                let mut view_drops_reported = 0;
                while let Err(mpsc::RecvTimeoutError::Timeout) = hk_stop_rx.recv_timeout(hk_period) {
                    if outbox.dropped() > 0 {
                        tracing::debug!(dropped = outbox.dropped(), "droppable outputs dropped by the publisher");
                    }
                    // Logged, not published: nothing of the live view reaches the bus's
                    // recorded outputs (the view shows the count on its /housekeeping).
                    if let Some(view) = &view
                        && view.dropped() > view_drops_reported
                    {
                        view_drops_reported = view.dropped();
                        tracing::warn!(
                            dropped = view_drops_reported,
                            "live view: messages dropped (the view thread was behind)"
                        );
                    }
                    shared.publish_housekeeping();
                }
            })
            .map_err(|e| BusError::Setup(e.to_string()))?
    };

    // Readiness: the token appears only once every subscriber is declared and intake accepts
    // requests (running first: a client that sees the token and sends at once must not meet a
    // daemon still "starting", which answers BUSY).
    shared.mark_running();
    let token =
        session.liveliness().declare_token(keys.alive(&shared.config.instance)).await.map_err(BusError::zenoh)?;

    shutdown.await;
    tracing::info!("shutdown: draining");

    // Intake stays subscribed while draining so late requests are answered BUSY, not lost.
    let report = {
        let shared = shared.clone();
        tokio::task::spawn_blocking(move || drain_or_cancel(&shared, workers, drain_timeout))
            .await
            .map_err(|e| BusError::Setup(format!("shutdown task: {e}")))?
    };
    for sub in subscribers {
        if let Err(e) = sub.undeclare().await {
            tracing::warn!("undeclaring a subscriber: {e}");
        }
    }
    for q in queryables {
        if let Err(e) = q.undeclare().await {
            tracing::warn!("undeclaring a queryable: {e}");
        }
    }
    let _ = hk_stop_tx.send(());
    let _ = tokio::task::spawn_blocking(move || {
        let _ = intake.join();
        let _ = housekeeping.join();
    })
    .await;
    if let Err(e) = token.undeclare().await {
        tracing::warn!("undeclaring the liveliness token: {e}");
    }
    {
        let outbox = outbox.clone();
        let _ = tokio::task::spawn_blocking(move || outbox.flush_and_stop()).await;
    }
    if let Some(view) = &live_view {
        view.stop(close_timeout).await;
    }
    if let Some(r) = recorder {
        match tokio::task::spawn_blocking(move || r.finish()).await {
            Ok(Ok(path)) => tracing::info!(path = %path.display(), "recording finished"),
            Ok(Err(e)) => tracing::error!("finishing the recording: {e}"),
            Err(e) => tracing::error!("finishing the recording: {e}"),
        }
    }
    match tokio::time::timeout(close_timeout, session.close()).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => tracing::warn!("closing the session: {e}"),
        Err(_) => tracing::warn!("closing the session took longer than {close_timeout:?}"),
    }
    tracing::info!(drained = report.drained, canceled = report.canceled, "stopped");
    Ok(report)
}

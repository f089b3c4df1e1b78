//! The live view: the session drawn in Foxglove's schemas ([`FoxgloveView`], the channels of
//! `lunar-targetd export`) and served over Foxglove's WebSocket protocol by the `foxglove`
//! crate's server, while it happens.
//!
//! It must never slow a solver or change what is recorded, so it taps the daemon's edges, not
//! the service: the subscriber callbacks offer it each nav state and request, and the outbox
//! ([`LiveViewOutbox`]) each output, by a non-blocking `try_send` into a bounded queue (a full
//! queue drops the message and counts it). One thread at nice 19 drains the queue,
//! re-propagates arcs and logs to the Foxglove channels; the server keeps a bounded backlog per viewer and drops a slow
//! viewer's oldest messages. The session log and the recorder never see any of it, so a
//! session with the live view on records and replays exactly as one without.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{WebSocketServer, WebSocketServerHandle};

use super::BusError;
use crate::astro::ephemeris::Ephemeris;
use crate::record::foxglove_view::FoxgloveView;
use crate::service::config::LiveViewSection;
use crate::service::{Outbox, Output};

/// One message as the daemon saw it, stamped with the wall clock when it was offered (a live
/// viewer's timeline is the wall clock, whatever the active clock).
struct Seen {
    key: String,
    wall_ns: u64,
    payload: Vec<u8>,
}

pub struct LiveView {
    queue: Mutex<Option<SyncSender<Seen>>>,
    dropped: Arc<AtomicU64>,
    address: SocketAddr,
    server: Mutex<Option<WebSocketServerHandle>>,
    thread: Mutex<Option<JoinHandle<()>>>,
}

/// Asks the view thread to draw the scene again when a viewer subscribes to it: SceneUpdates
/// are deltas, and a late viewer would otherwise see only arcs solved after it came.
struct RedrawOnSubscribe(Arc<AtomicBool>);

impl ServerListener for RedrawOnSubscribe {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        if channel.topic() == "/scene" {
            self.0.store(true, Ordering::Release);
        }
    }
}

impl LiveView {
    /// Starts the WebSocket server on `options.address` and the view thread. Call from within
    /// the daemon's tokio runtime (the server runs on it).
    pub async fn start(options: &LiveViewSection, ephemeris: Arc<dyn Ephemeris>) -> Result<Arc<LiveView>, BusError> {
        let setup = |what: &str, e: &dyn std::fmt::Display| BusError::Setup(format!("live view: {what}: {e}"));
        let address: SocketAddr = options.address.parse().map_err(|e| setup("live_view.address", &e))?;
        let ctx = foxglove::Context::new();
        let mut view = FoxgloveView::new(&ctx, ephemeris).map_err(|e| setup("channels", &e))?;
        view.set_live_view_drops(0);
        let redraw = Arc::new(AtomicBool::new(false));
        let server = WebSocketServer::new()
            .name("lunar-targetd")
            .bind(address.ip().to_string(), address.port())
            .context(&ctx)
            .message_backlog_size(options.viewer_backlog)
            .listener(Arc::new(RedrawOnSubscribe(redraw.clone())))
            .start()
            .await
            .map_err(|e| setup(&format!("listening on {address}"), &e))?;
        let address = SocketAddr::new(address.ip(), server.port());
        let (tx, rx) = mpsc::sync_channel::<Seen>(options.queue_capacity);
        let dropped = Arc::new(AtomicU64::new(0));
        let thread = {
            let dropped = dropped.clone();
            std::thread::Builder::new()
                .name("live-view".into())
                .spawn(move || {
                    low_priority();
                    // The context (and its channels) lives as long as this thread.
                    let _ctx = ctx;
                    loop {
                        match rx.recv_timeout(Duration::from_millis(200)) {
                            Ok(seen) => {
                                view.set_live_view_drops(dropped.load(Ordering::Acquire));
                                view.observe(&seen.key, seen.wall_ns, &seen.payload);
                            }
                            Err(RecvTimeoutError::Timeout) => {}
                            Err(RecvTimeoutError::Disconnected) => break,
                        }
                        if redraw.swap(false, Ordering::AcqRel) {
                            view.redraw_scene(wall_ns());
                        }
                    }
                })
                .map_err(|e| setup("thread", &e))?
        };
        tracing::info!(%address, "live view: Foxglove WebSocket server (open ws://{address} in Foxglove)");
        Ok(Arc::new(LiveView {
            queue: Mutex::new(Some(tx)),
            dropped,
            address,
            server: Mutex::new(Some(server)),
            thread: Mutex::new(Some(thread)),
        }))
    }

    /// The address viewers connect to (with the port chosen when 0 was configured).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Hands one message to the view without ever waiting: a full queue drops it (counted).
    pub fn offer(&self, key: &str, payload: &[u8]) {
        let seen = Seen { key: key.to_string(), wall_ns: wall_ns(), payload: payload.to_vec() };
        let guard = self.queue.lock().unwrap_or_else(|p| p.into_inner());
        let Some(tx) = guard.as_ref() else { return };
        if let Err(TrySendError::Full(_)) = tx.try_send(seen) {
            self.dropped.fetch_add(1, Ordering::AcqRel);
        }
    }

    /// Messages dropped because the view thread was behind.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Acquire)
    }

    /// Stops the view thread (after it has drawn what is queued) and the server, waiting at
    /// most `timeout` for the server's tasks.
    pub async fn stop(&self, timeout: Duration) {
        drop(self.queue.lock().unwrap_or_else(|p| p.into_inner()).take());
        let thread = self.thread.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(t) = thread {
            let _ = tokio::task::spawn_blocking(move || t.join()).await;
        }
        let server = self.server.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(s) = server
            && tokio::time::timeout(timeout, s.stop().wait()).await.is_err()
        {
            tracing::warn!("live view: the WebSocket server took longer than {timeout:?} to stop");
        }
    }
}

/// Gives the calling thread the lowest CPU share (nice 19: weight 15 against a solver's 1024
/// on Linux's fair scheduler), so that redrawing arcs takes no core a solver wants, yet the
/// view still moves when the solvers keep both cores busy (SCHED_IDLE would freeze it then).
/// If the kernel refuses, the view runs at normal priority and says so.
fn low_priority() {
    // SAFETY: gettid has no preconditions; setpriority on a thread id changes only that thread.
    let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, 19) };
    if rc != 0 {
        tracing::warn!("live view: nice 19 refused ({}); drawing at normal priority", std::io::Error::last_os_error());
    }
}

fn wall_ns() -> u64 {
    crate::service::clock::wall_now_ns().max(0) as u64
}

/// The daemon's outbox with the live view on: every output is offered to the view, then
/// published as before.
pub struct LiveViewOutbox {
    pub inner: Arc<dyn Outbox>,
    pub view: Arc<LiveView>,
}

impl Outbox for LiveViewOutbox {
    fn publish(&self, output: Output) {
        self.view.offer(&output.key, &output.payload);
        self.inner.publish(output);
    }
}

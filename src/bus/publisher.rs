//! The outbox thread. Solvers and intake hand outputs to a bounded channel; one thread puts
//! them on Zenoh in that order. A droppable output (telemetry, housekeeping) that finds the
//! channel full is dropped and counted rather than slowing a solver; a reliable one waits.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use zenoh::Wait;
use zenoh::qos::CongestionControl;

use super::lookup::AnswerLookup;
use crate::service::{Delivery, Outbox, Output};

enum Item {
    Out(Output),
    Stop,
}

pub struct ZenohOutbox {
    tx: SyncSender<Item>,
    dropped: Arc<AtomicU64>,
    thread: Mutex<Option<JoinHandle<()>>>,
}

impl ZenohOutbox {
    /// `lookup`, if given, learns every answer as it goes out (and replies to queries held
    /// for it).
    pub fn start(
        session: zenoh::Session,
        capacity: usize,
        lookup: Option<Arc<AnswerLookup>>,
    ) -> std::io::Result<Arc<Self>> {
        let (tx, rx) = sync_channel(capacity);
        let thread = std::thread::Builder::new()
            .name("publisher".into())
            .spawn(move || publish_loop(&session, &rx, lookup.as_deref()))?;
        Ok(Arc::new(Self { tx, dropped: Arc::new(AtomicU64::new(0)), thread: Mutex::new(Some(thread)) }))
    }

    /// Droppable outputs dropped because the channel was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Acquire)
    }

    /// Publishes everything already handed over, then ends the thread.
    pub fn flush_and_stop(&self) {
        let _ = self.tx.send(Item::Stop);
        let handle = self.thread.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(h) = handle
            && h.join().is_err()
        {
            tracing::error!("the publisher thread panicked");
        }
    }
}

impl Outbox for ZenohOutbox {
    fn publish(&self, output: Output) {
        match output.delivery {
            Delivery::Reliable => {
                if self.tx.send(Item::Out(output)).is_err() {
                    tracing::error!("publisher stopped: a reliable output was not sent");
                }
            }
            Delivery::Droppable => match self.tx.try_send(Item::Out(output)) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                    self.dropped.fetch_add(1, Ordering::AcqRel);
                }
            },
        }
    }
}

fn publish_loop(session: &zenoh::Session, rx: &Receiver<Item>, lookup: Option<&AnswerLookup>) {
    while let Ok(Item::Out(out)) = rx.recv() {
        if let Some(l) = lookup {
            l.on_published(&out.key, &out.payload);
        }
        let congestion = match out.delivery {
            Delivery::Reliable => CongestionControl::Block,
            Delivery::Droppable => CongestionControl::Drop,
        };
        if let Err(e) = session.put(&out.key, out.payload).congestion_control(congestion).wait() {
            tracing::warn!("put on {} failed: {e}", out.key);
        }
    }
}

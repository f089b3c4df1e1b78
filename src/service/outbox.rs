//! Where the service's outputs go. The daemon's outbox puts them on Zenoh (and, with the
//! recorder, into the session file); tests and replay collect them.

use std::sync::Mutex;

/// How hard the transport should try.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Delivery {
    /// Acks, results, burns, events: must arrive, may wait for the link.
    Reliable,
    /// Convergence telemetry and housekeeping: dropped rather than slowing a solver.
    Droppable,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Output {
    pub key: String,
    pub payload: Vec<u8>,
    pub delivery: Delivery,
}

/// Must not block a solver for long: implementations queue or drop droppable outputs.
pub trait Outbox: Send + Sync {
    fn publish(&self, output: Output);
}

/// Collects outputs in publication order.
#[derive(Debug, Default)]
pub struct CollectingOutbox {
    outputs: Mutex<Vec<Output>>,
}

impl CollectingOutbox {
    pub fn take(&self) -> Vec<Output> {
        std::mem::take(&mut *self.outputs.lock().unwrap_or_else(|p| p.into_inner()))
    }
    pub fn snapshot(&self) -> Vec<Output> {
        self.outputs.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

impl Outbox for CollectingOutbox {
    fn publish(&self, output: Output) {
        self.outputs.lock().unwrap_or_else(|p| p.into_inner()).push(output);
    }
}

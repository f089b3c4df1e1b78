//! The Zenoh side (feature `bus`): the daemon's transport and the request client.
//!
//! - [`zconfig`]: a `zenoh::Config` from the daemon's `[zenoh]` section (loopback, no scouting);
//! - [`publisher`]: the outbox thread that puts outputs on Zenoh in publication order;
//! - [`lookup`]: the queryables that serve each request's latest ack and result (a long poll:
//!   no answer is lost to a subscription that reached the daemon late);
//! - [`daemon`]: subscribers → intake thread → workers → publisher; housekeeping; liveliness;
//!   the shutdown sequence;
//! - [`client`]: `lunar-target request` and `lunar-target nav`;
//! - [`play`]: a recording's inputs republished onto Zenoh with their recorded timing;
//! - [`live_view`]: the session served to Foxglove over its WebSocket protocol as it happens
//!   (not Zenoh, but the same edge: it taps the subscribers and the outbox, never the service).
//!
//! Everything here is plumbing. Decisions (what to accept, what to answer) are in
//! [`crate::service`], which never sees a Zenoh type.

pub mod client;
pub mod daemon;
pub mod live_view;
pub mod lookup;
pub mod play;
pub mod publisher;
pub mod zconfig;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BusError {
    #[error("zenoh config: {0}")]
    Config(String),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("{0}")]
    Setup(String),
    #[error("timed out after {seconds} s waiting for {what}")]
    Timeout { what: String, seconds: f64 },
}

impl BusError {
    pub(crate) fn zenoh(e: impl std::fmt::Display) -> Self {
        BusError::Zenoh(e.to_string())
    }
}

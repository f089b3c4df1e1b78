//! Every integration test that talks Zenoh, in one binary: the daemon in this process and as its
//! own binary, the recordings it writes, the deployment's router and ACL, signed burns and the
//! live view. Each test opens its own Unix socket and namespace (`support::unique`), so they
//! share the process without sharing a bus. Built only with the `bus` feature (the default).
#![cfg(feature = "bus")]

#[path = "../support/pki.rs"]
mod pki;
#[path = "../support/mod.rs"]
mod support;

mod daemon;
mod daemon_loi;
mod daemon_map;
mod daemon_process;
mod deploy;
mod live_view;
mod recording;
mod security;
mod signing;

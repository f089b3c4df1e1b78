//! `lunar-proto`: the wire between `lunar-targetd` and its clients.
//!
//! The message set of `shared/design.md` §5 lands here with the daemon. This crate depends on
//! serde and postcard only, so that any rig can link it without pulling the engine or Zenoh.

/// Wire protocol major version carried in every message header.
pub const PROTO_VERSION: u16 = 1;

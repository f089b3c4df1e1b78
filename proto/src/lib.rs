//! `lunar-proto`: the wire between `lunar-targetd` and its clients.
//!
//! Layout of the crate:
//! - [`messages`]: every message of `shared/design.md` §5, each behind a versioned envelope so
//!   that v1 stays decodable when v2 arrives;
//! - [`codec`]: postcard encoding, the size bound, and decoding that rejects trailing bytes;
//! - [`validate`]: checks of decoded values (finite numbers, ranges, identifiers), each failure
//!   naming its field;
//! - [`keys`]: the Zenoh key expressions, built from a root and an optional namespace.
//!
//! This crate depends on serde and postcard only, so any rig can link it without the engine or
//! Zenoh. `proto/README.md` specifies the bytes for clients in other languages.

pub mod codec;
pub mod keys;
pub mod messages;
pub mod validate;

pub use codec::EncodeError;
pub use codec::{DecodeError, MAX_MESSAGE_BYTES, decode, encode};
pub use messages::*;
pub use validate::{Validate, ValidationError};

/// Wire protocol major version carried in every message header.
pub const PROTO_VERSION: u16 = 1;

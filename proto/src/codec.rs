//! postcard encoding with a size bound; decoding rejects oversize payloads and trailing bytes.

use serde::{Serialize, de::DeserializeOwned};

/// Largest payload either side accepts.
pub const MAX_MESSAGE_BYTES: usize = 16 * 1024;

#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum DecodeError {
    /// More bytes than [`MAX_MESSAGE_BYTES`].
    TooLarge { bytes: usize },
    /// Not a valid postcard encoding of the expected type (includes an unknown version tag).
    Malformed(String),
    /// A valid message followed by more bytes.
    TrailingBytes { trailing: usize },
    /// Decodes, but not from the one encoding of its value (an overlong varint): each message
    /// has exactly one byte string on the wire.
    NonCanonical,
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DecodeError::TooLarge { bytes } => write!(f, "payload of {bytes} bytes exceeds {MAX_MESSAGE_BYTES}"),
            DecodeError::Malformed(m) => write!(f, "undecodable payload: {m}"),
            DecodeError::TrailingBytes { trailing } => write!(f, "{trailing} trailing bytes after the message"),
            DecodeError::NonCanonical => write!(f, "non-canonical encoding (an overlong varint)"),
        }
    }
}

impl std::error::Error for DecodeError {}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EncodeError(pub String);

impl std::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot encode: {}", self.0)
    }
}

impl std::error::Error for EncodeError {}

/// FNV-1a, 64 bits: the digest by which the daemon names a payload it could not read (an
/// event for a request without a readable id quotes it, so its sender can recognise its own
/// bytes), and by which recordings name schemas, configs and truncated inputs. Identity, not
/// security: anyone can forge a collision.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3))
}

pub fn encode<T: Serialize>(message: &T) -> Result<Vec<u8>, EncodeError> {
    let bytes = postcard::to_stdvec(message).map_err(|e| EncodeError(e.to_string()))?;
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(EncodeError(format!("{} bytes exceeds {MAX_MESSAGE_BYTES}", bytes.len())));
    }
    Ok(bytes)
}

/// Decodes one message that fills `bytes` exactly, in its canonical encoding.
///
/// postcard itself accepts overlong varints (`0x81 0x00` for 1); found by the fuzzer
/// (`proto/fuzz`). Re-encoding and comparing rejects them, so that a message and its bytes are
/// one-to-one: what is recorded, hashed or compared in replay has no second spelling.
pub fn decode<T: Serialize + DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(DecodeError::TooLarge { bytes: bytes.len() });
    }
    let (value, rest) = postcard::take_from_bytes::<T>(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes { trailing: rest.len() });
    }
    match postcard::to_stdvec(&value) {
        Ok(again) if again == bytes => Ok(value),
        _ => Err(DecodeError::NonCanonical),
    }
}

#[cfg(test)]
mod tests {
    /// The published FNV-1a 64 test vectors (Fowler–Noll–Vo reference `test_fnv.c`).
    #[test]
    fn fnv1a64_matches_the_reference_vectors() {
        assert_eq!(super::fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(super::fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(super::fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }
}

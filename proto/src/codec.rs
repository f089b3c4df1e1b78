//! postcard encoding with a size bound; decoding rejects oversize payloads and trailing bytes.

use serde::{Serialize, de::DeserializeOwned};

/// Largest payload either side accepts.
pub const MAX_MESSAGE_BYTES: usize = 16 * 1024;

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// More bytes than [`MAX_MESSAGE_BYTES`].
    TooLarge { bytes: usize },
    /// Not a valid postcard encoding of the expected type (includes an unknown version tag).
    Malformed(String),
    /// A valid message followed by more bytes.
    TrailingBytes { trailing: usize },
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DecodeError::TooLarge { bytes } => write!(f, "payload of {bytes} bytes exceeds {MAX_MESSAGE_BYTES}"),
            DecodeError::Malformed(m) => write!(f, "undecodable payload: {m}"),
            DecodeError::TrailingBytes { trailing } => write!(f, "{trailing} trailing bytes after the message"),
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

pub fn encode<T: Serialize>(message: &T) -> Result<Vec<u8>, EncodeError> {
    let bytes = postcard::to_stdvec(message).map_err(|e| EncodeError(e.to_string()))?;
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(EncodeError(format!("{} bytes exceeds {MAX_MESSAGE_BYTES}", bytes.len())));
    }
    Ok(bytes)
}

pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(DecodeError::TooLarge { bytes: bytes.len() });
    }
    let (value, rest) = postcard::take_from_bytes::<T>(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes { trailing: rest.len() });
    }
    Ok(value)
}

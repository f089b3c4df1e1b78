//! Burn authenticity end to end: the daemon signs the exact bytes of every
//! `BurnCommand` and `BurnPlan` it publishes with Ed25519, and publishes the signature as a
//! `BurnSignature` on `guidance/signature/<vehicle>`, right after the signed message.
//!
//! Why a message and not a transport feature: a consumer behind a bridge or reading a recording
//! no longer has the bus's ACL to vouch for the sender, but it still has the bytes. Ed25519 is
//! deterministic (RFC 8032), so the same key and burn give the same signature; the private key
//! is never recorded (the config records only its path), so replay cannot sign again. It
//! verifies instead: each recorded signature must verify against the *replayed* burn bytes
//! under the recorded public key, which holds exactly when those bytes are bit-identical.
//!
//! The private key is a file holding the 32-byte seed as 64 hex digits on one line, readable
//! by its owner only (`lunar-targetd keygen` writes one).

use std::path::Path;

use ed25519_dalek::{Signature, Signer, SigningKey, VerifyingKey};

use super::config::read_private_file;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SigningError {
    #[error("signing.key_file: {0}")]
    KeyFile(String),
    #[error("{field}: {reason}")]
    Malformed { field: &'static str, reason: String },
    #[error("the signature does not verify against these bytes under this public key")]
    BadSignature,
}

pub struct BurnSigner {
    key: SigningKey,
}

impl std::fmt::Debug for BurnSigner {
    // Never the seed, not even in a debug print.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BurnSigner").field("public_key", &hex(&self.public_key())).finish_non_exhaustive()
    }
}

impl BurnSigner {
    pub fn from_seed(seed: [u8; 32]) -> Self {
        Self { key: SigningKey::from_bytes(&seed) }
    }

    /// Reads a key file (64 hex digits, mode 600 or stricter).
    pub fn load(path: &Path) -> Result<Self, SigningError> {
        let text = read_private_file(path, "signing.key_file").map_err(SigningError::KeyFile)?;
        let seed = unhex::<32>(text.trim())
            .map_err(|reason| SigningError::KeyFile(format!("{}: {reason}", path.display())))?;
        Ok(Self::from_seed(seed))
    }

    pub fn public_key(&self) -> [u8; 32] {
        self.key.verifying_key().to_bytes()
    }

    pub fn sign(&self, payload: &[u8]) -> [u8; 64] {
        self.key.sign(payload).to_bytes()
    }
}

/// Checks `signature` over `payload` under `public_key` (strict: rejects malleable and
/// small-order forms).
pub fn verify(public_key: &[u8], payload: &[u8], signature: &[u8]) -> Result<(), SigningError> {
    let key: [u8; 32] = public_key.try_into().map_err(|_| SigningError::Malformed {
        field: "public_key",
        reason: format!("{} bytes, not 32", public_key.len()),
    })?;
    let sig: [u8; 64] = signature.try_into().map_err(|_| SigningError::Malformed {
        field: "signature",
        reason: format!("{} bytes, not 64", signature.len()),
    })?;
    let key = VerifyingKey::from_bytes(&key)
        .map_err(|e| SigningError::Malformed { field: "public_key", reason: e.to_string() })?;
    key.verify_strict(payload, &Signature::from_bytes(&sig)).map_err(|_| SigningError::BadSignature)
}

pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// `N` bytes from `2N` hex digits.
pub fn unhex<const N: usize>(text: &str) -> Result<[u8; N], String> {
    if text.len() != 2 * N || !text.is_ascii() {
        return Err(format!("expected {} hex digits, found {} characters", 2 * N, text.len()));
    }
    let mut out = [0u8; N];
    for (i, byte) in out.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).map_err(|e| format!("digit pair {i}: {e}"))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RFC 8032 §7.1, TEST 2: the implementation is the standard's, byte for byte.
    #[test]
    fn rfc_8032_test_vector_2() {
        let seed = unhex::<32>("4ccd089b28ff96da9db6c346ec114e0f5b8a319f35aba624da8cf6ed4fb8a6fb").unwrap();
        let signer = BurnSigner::from_seed(seed);
        assert_eq!(hex(&signer.public_key()), "3d4017c3e843895a92b70aa74d1b7ebc9c982ccf2ec4968cc0cd55f12af4660c");
        let sig = signer.sign(&[0x72]);
        assert_eq!(
            hex(&sig),
            "92a009a9f0d4cab8720e820b5f642540a2b27b5416503f8fb3762223ebdb69da085ac1e43e15996e458f3613d0f11d8c387b2eaeb4302aeeb00d291612bb0c00"
        );
        verify(&signer.public_key(), &[0x72], &sig).unwrap();
        let mut altered = sig;
        altered[0] ^= 1;
        assert!(matches!(verify(&signer.public_key(), &[0x72], &altered), Err(SigningError::BadSignature)));
        assert!(matches!(verify(&signer.public_key(), &[0x73], &sig), Err(SigningError::BadSignature)));
        assert!(matches!(verify(&signer.public_key()[..31], &[0x72], &sig), Err(SigningError::Malformed { .. })));
    }
}

//! Encoding of control messages (handshake, membership, placement) as frame payloads.
//!
//! Control messages are small and rare, so they go through `bincode` 2 with its serde bridge
//! and the standard configuration (little-endian, variable-length integers), capped at
//! [`MAX_CONTROL_BYTES`]. The cap bounds every length the decoder reads, so a hostile
//! payload cannot make it allocate more than that, and decoding arbitrary bytes returns an
//! error, never a panic. Bulk data (halos, snapshots) does not come through here.

use serde::{de::DeserializeOwned, Serialize};

/// Largest encoded control message, in bytes (1 MiB).
pub const MAX_CONTROL_BYTES: usize = 1 << 20;

/// Why a control message could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The message could not be encoded (or exceeds the size limit).
    #[error("cannot encode control message: {0}")]
    Encode(#[from] bincode::error::EncodeError),
    /// The bytes are not a valid message of the expected type.
    #[error("cannot decode control message: {0}")]
    Decode(#[from] bincode::error::DecodeError),
    /// The bytes decode but leave trailing data, so they are not one message.
    #[error("cannot decode control message: {0} trailing bytes")]
    Trailing(usize),
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_CONTROL_BYTES>()
}

/// Encodes a control message.
pub fn encode<T: Serialize>(message: &T) -> Result<Vec<u8>, ControlError> {
    let bytes = bincode::serde::encode_to_vec(message, config())?;
    if bytes.len() > MAX_CONTROL_BYTES {
        return Err(ControlError::Encode(bincode::error::EncodeError::Other(
            "control message exceeds the size limit",
        )));
    }
    Ok(bytes)
}

/// Decodes a control message; malformed bytes give an error, never a panic.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ControlError> {
    let (message, read) = bincode::serde::decode_from_slice(bytes, config())?;
    if read != bytes.len() {
        return Err(ControlError::Trailing(bytes.len() - read));
    }
    Ok(message)
}

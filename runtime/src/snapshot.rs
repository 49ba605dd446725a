//! Packing and unpacking whole actor states for migration and checkpoints.
//!
//! States go through `bincode` 2 with its serde bridge and the standard configuration
//! (little-endian, variable-length integers). Unpacking untrusted bytes never panics: every
//! length is bounds-checked by the decoder and a size limit caps allocations.

use serde::{de::DeserializeOwned, Serialize};

/// Largest snapshot accepted by [`unpack`], in bytes (1 GiB).
pub const MAX_SNAPSHOT_BYTES: usize = 1 << 30;

/// Why a snapshot could not be packed or unpacked.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// The state could not be encoded.
    #[error("cannot pack actor state: {0}")]
    Encode(#[from] bincode::error::EncodeError),
    /// The bytes are not a valid snapshot of this actor type.
    #[error("cannot unpack actor state: {0}")]
    Decode(#[from] bincode::error::DecodeError),
    /// The bytes decode but leave trailing data, so they are not one snapshot.
    #[error("cannot unpack actor state: {0} trailing bytes after the snapshot")]
    Trailing(usize),
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_SNAPSHOT_BYTES>()
}

/// Packs a value (an actor's whole state) into bytes.
pub fn pack<T: Serialize>(value: &T) -> Result<Vec<u8>, SnapshotError> {
    Ok(bincode::serde::encode_to_vec(value, config())?)
}

/// Restores a value packed by [`pack`]; malformed bytes give an error, never a panic.
pub fn unpack<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, SnapshotError> {
    let (value, read) = bincode::serde::decode_from_slice(bytes, config())?;
    if read != bytes.len() {
        return Err(SnapshotError::Trailing(bytes.len() - read));
    }
    Ok(value)
}

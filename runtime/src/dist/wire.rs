//! How actor messages cross the network: the [`WireMessage`] trait and the sans-IO layout
//! of a halo frame's payload.
//!
//! All the messages one worker sends another for one step travel in *one* halo frame
//! (`FrameKind::Halo`), whose payload is
//!
//! ```text
//! step: u64 LE, then for each message: from: u32 LE, to: u32 LE, len: u32 LE, bytes[len]
//! ```
//!
//! with entries in ascending `(from, to)` order. [`HaloWriter`] builds such a payload and
//! [`parse_halo`] cuts one up; parsing never panics and never allocates on the strength of a
//! length field (the entries borrow from the payload), so a hostile frame costs nothing but
//! its own bytes. What the entries *mean* (are these actors neighbours, is this step live) is
//! checked by the receiving worker.

/// Why bytes could not be decoded: the frame or message that carried them is malformed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The bytes end before the value they announce.
    #[error("truncated: {needed} bytes needed at offset {offset}, {available} available")]
    Truncated {
        /// Where the missing bytes start.
        offset: usize,
        /// How many were needed.
        needed: usize,
        /// How many were left.
        available: usize,
    },
    /// The bytes do not describe a valid value; the text says what is wrong.
    #[error("invalid: {0}")]
    Invalid(String),
}

/// An actor message that can be sent to another worker.
///
/// The halo path is the hot one, so it does not go through a general serialiser: an
/// implementation writes its fields as contiguous little-endian arrays and reads them back.
/// `decode` receives bytes from the network: it must check every length against
/// `bytes.len()` and return an error, never panic or allocate more than the input justifies,
/// on any input. `decode(encode(m))` must give a message equal to `m` bit for bit, since
/// results must not depend on where actors run.
pub trait WireMessage: Sized + Send + 'static {
    /// Appends the message's bytes to `out`.
    fn encode(&self, out: &mut Vec<u8>);
    /// Reads a message from exactly `bytes` (what one `encode` appended).
    fn decode(bytes: &[u8]) -> Result<Self, WireError>;
}

/// Bytes before the first entry of a halo payload (the step).
pub const HALO_HEADER_BYTES: usize = 8;
/// Bytes of an entry's header (from, to, len).
pub const ENTRY_HEADER_BYTES: usize = 12;

/// One message of a halo payload, borrowing its bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HaloEntry<'a> {
    /// The sending actor.
    pub from: u32,
    /// The receiving actor.
    pub to: u32,
    /// The message as its [`WireMessage::encode`] wrote it.
    pub bytes: &'a [u8],
}

/// Builds a halo payload: the step, then entries appended in the order given.
#[derive(Debug)]
pub struct HaloWriter {
    out: Vec<u8>,
}

impl HaloWriter {
    /// A payload for messages of `step`.
    pub fn new(step: u64) -> Self {
        let mut out = Vec::with_capacity(256);
        out.extend_from_slice(&step.to_le_bytes());
        Self { out }
    }

    /// Appends one message, already encoded. Fails if it exceeds `u32::MAX` bytes.
    pub fn push(&mut self, from: u32, to: u32, bytes: &[u8]) -> Result<(), WireError> {
        let at = self.out.len();
        put_entry_header(&mut self.out, from, to);
        self.out.extend_from_slice(bytes);
        // On failure nothing of the entry stays.
        set_entry_len(&mut self.out, at).inspect_err(|_| self.out.truncate(at))
    }

    /// The payload.
    pub fn finish(self) -> Vec<u8> {
        self.out
    }
}

/// One halo entry, header and message, in its own buffer: the piece of a halo payload that
/// [`HaloWriter::push`] would append, for payloads sent as pieces without being laid out in
/// one buffer (see `FrameWriter::send_pieces`). Fails if the message exceeds `u32::MAX`
/// bytes.
pub fn encode_entry<M: WireMessage>(from: u32, to: u32, message: &M) -> Result<Vec<u8>, WireError> {
    let mut out = Vec::new();
    put_entry_header(&mut out, from, to);
    message.encode(&mut out);
    set_entry_len(&mut out, 0)?;
    Ok(out)
}

/// Appends an entry header for `from` → `to` with its length left at 0 (see
/// [`set_entry_len`]).
fn put_entry_header(out: &mut Vec<u8>, from: u32, to: u32) {
    out.extend_from_slice(&from.to_le_bytes());
    out.extend_from_slice(&to.to_le_bytes());
    out.extend_from_slice(&[0; 4]);
}

/// Fills in the length of the entry whose header starts at `at` in `out`: everything after
/// the header. Fails if that exceeds `u32::MAX` bytes.
fn set_entry_len(out: &mut [u8], at: usize) -> Result<(), WireError> {
    let len = out.len() - at - ENTRY_HEADER_BYTES;
    let len = u32::try_from(len)
        .map_err(|_| WireError::Invalid(format!("message of {len} bytes is too long")))?;
    out[at + 8..at + ENTRY_HEADER_BYTES].copy_from_slice(&len.to_le_bytes());
    Ok(())
}

/// Reads `N` bytes at `*at`, advancing it.
fn take<'a, const N: usize>(bytes: &'a [u8], at: &mut usize) -> Result<[u8; N], WireError> {
    let truncated = WireError::Truncated {
        offset: *at,
        needed: N,
        available: bytes.len().saturating_sub(*at),
    };
    let end = at.checked_add(N).ok_or(truncated.clone())?;
    let slice: &'a [u8] = bytes.get(*at..end).ok_or(truncated.clone())?;
    let array = <[u8; N]>::try_from(slice).map_err(|_| truncated)?;
    *at = end;
    Ok(array)
}

/// Cuts a halo payload into its step and entries; any inconsistency is an error.
pub fn parse_halo(payload: &[u8]) -> Result<(u64, Vec<HaloEntry<'_>>), WireError> {
    let mut at = 0;
    let step = u64::from_le_bytes(take::<8>(payload, &mut at)?);
    // Every entry takes at least its header, so this bounds the allocation by the input.
    let mut entries = Vec::with_capacity((payload.len() - at) / ENTRY_HEADER_BYTES);
    while at < payload.len() {
        let from = u32::from_le_bytes(take::<4>(payload, &mut at)?);
        let to = u32::from_le_bytes(take::<4>(payload, &mut at)?);
        let len = u32::from_le_bytes(take::<4>(payload, &mut at)?) as usize;
        let truncated = WireError::Truncated {
            offset: at,
            needed: len,
            available: payload.len() - at,
        };
        let end = at.checked_add(len).ok_or(truncated.clone())?;
        let bytes = payload.get(at..end).ok_or(truncated)?;
        at = end;
        entries.push(HaloEntry { from, to, bytes });
    }
    Ok((step, entries))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A message that is its bytes.
    struct Raw(Vec<u8>);

    impl WireMessage for Raw {
        fn encode(&self, out: &mut Vec<u8>) {
            out.extend_from_slice(&self.0);
        }
        fn decode(bytes: &[u8]) -> Result<Self, WireError> {
            Ok(Raw(bytes.to_vec()))
        }
    }

    proptest! {
        #[test]
        fn round_trip(
            step in any::<u64>(),
            entries in proptest::collection::vec(
                (any::<u32>(), any::<u32>(), proptest::collection::vec(any::<u8>(), 0..64)),
                0..20,
            ),
        ) {
            let mut w = HaloWriter::new(step);
            for (from, to, bytes) in &entries {
                w.push(*from, *to, bytes).unwrap();
            }
            let payload = w.finish();
            let (got_step, got) = parse_halo(&payload).unwrap();
            prop_assert_eq!(got_step, step);
            let got: Vec<(u32, u32, Vec<u8>)> =
                got.iter().map(|e| (e.from, e.to, e.bytes.to_vec())).collect();
            prop_assert_eq!(got, entries);
        }

        #[test]
        fn entries_encoded_apart_lay_out_as_the_writer_does(
            step in any::<u64>(),
            entries in proptest::collection::vec(
                (any::<u32>(), any::<u32>(), proptest::collection::vec(any::<u8>(), 0..64)),
                0..20,
            ),
        ) {
            let mut w = HaloWriter::new(step);
            let mut pieces = step.to_le_bytes().to_vec();
            for (from, to, bytes) in &entries {
                w.push(*from, *to, bytes).unwrap();
                pieces.extend(encode_entry(*from, *to, &Raw(bytes.clone())).unwrap());
            }
            prop_assert_eq!(pieces, w.finish());
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            if let Ok((_, entries)) = parse_halo(&bytes) {
                let used: usize = entries.iter().map(|e| ENTRY_HEADER_BYTES + e.bytes.len()).sum();
                prop_assert_eq!(used + HALO_HEADER_BYTES, bytes.len());
            }
        }
    }

    #[test]
    fn lengths_past_the_end_are_errors() {
        let mut w = HaloWriter::new(3);
        w.push(1, 2, &[9; 10]).unwrap();
        let mut payload = w.finish();
        payload.truncate(payload.len() - 1);
        assert!(matches!(
            parse_halo(&payload),
            Err(WireError::Truncated {
                needed: 10,
                available: 9,
                ..
            })
        ));
        let mut huge = 7u64.to_le_bytes().to_vec();
        huge.extend_from_slice(&[1, 0, 0, 0, 2, 0, 0, 0, 0xff, 0xff, 0xff, 0xff]);
        assert!(parse_halo(&huge).is_err());
        assert!(parse_halo(&[1, 2, 3]).is_err());
        assert_eq!(parse_halo(&5u64.to_le_bytes()), Ok((5, Vec::new())));
    }
}

//! Sans-IO framing: how messages are cut out of a byte stream.
//!
//! A frame on the wire is a `u32` little-endian length of the *body*, then the body: one byte
//! of [`FrameKind`] followed by the payload. The length counts the kind byte, so an empty
//! payload has length 1 and a length of 0 is malformed.
//!
//! [`FrameDecoder`] is fed arbitrary chunks of bytes (as they come off a QUIC stream, split
//! anywhere) and yields whole [`Frame`]s. It does no I/O, has no clock and never panics on any
//! input: the length prefix is checked against the decoder's limit *before* anything is
//! buffered for the body, so a hostile prefix cannot make it allocate, and the decoder only
//! ever holds bytes that were actually received. After an error the decoder stays failed and
//! keeps returning that error: the stream can no longer be trusted and should be closed.

use bytes::{Bytes, BytesMut};

/// Default largest body (kind byte + payload) accepted by a [`FrameDecoder`]: 256 MiB.
///
/// Large enough for an actor snapshot of a big block, small enough that one frame cannot
/// exhaust a node's memory.
pub const DEFAULT_MAX_FRAME_BYTES: usize = 256 << 20;

/// Size of the length prefix, in bytes.
pub const LENGTH_BYTES: usize = 4;

/// What a frame carries; the first byte of every body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum FrameKind {
    /// A node introducing itself (first frame of a connection, client to server).
    Hello = 1,
    /// The server accepting a [`FrameKind::Hello`], with its own introduction.
    HelloAck = 2,
    /// The server refusing a [`FrameKind::Hello`]; the payload says why.
    Refuse = 3,
    /// A control message (membership, placement, migration, checkpoints).
    Control = 4,
    /// Halo data exchanged between neighbouring actors.
    Halo = 5,
    /// A packed actor state (migration, checkpoint).
    Snapshot = 6,
    /// An orderly goodbye: the sender sends nothing more on this stream.
    Close = 7,
}

impl FrameKind {
    /// Every kind, in wire-byte order.
    pub const ALL: [FrameKind; 7] = [
        FrameKind::Hello,
        FrameKind::HelloAck,
        FrameKind::Refuse,
        FrameKind::Control,
        FrameKind::Halo,
        FrameKind::Snapshot,
        FrameKind::Close,
    ];

    /// The kind whose wire byte is `byte`, if any.
    pub fn from_byte(byte: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|kind| *kind as u8 == byte)
    }
}

/// One decoded frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// What the payload is.
    pub kind: FrameKind,
    /// The body after the kind byte (a view into the decoder's buffer: no copy).
    pub payload: Bytes,
}

/// Why bytes could not be framed; every variant means the stream is unusable.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The length prefix announces a body larger than the limit.
    #[error("frame of {len} bytes exceeds the limit of {max} bytes")]
    Oversized {
        /// The announced body length, in bytes.
        len: u64,
        /// The limit in force, in bytes.
        max: usize,
    },
    /// The length prefix is zero, so there is no kind byte.
    #[error("frame of length 0 has no kind byte")]
    Empty,
    /// The kind byte is not one of [`FrameKind`].
    #[error("unknown frame kind {0:#04x}")]
    UnknownKind(u8),
    /// The stream ended in the middle of a frame.
    #[error("stream ended inside a frame: {have} of {need} bytes received")]
    Truncated {
        /// Bytes of the frame (prefix included) that were received.
        have: usize,
        /// Bytes the frame needed (prefix included), as far as known.
        need: usize,
    },
}

/// Appends one frame (length prefix, kind byte, payload) to `out`.
///
/// Fails only if the body does not fit the `u32` length prefix; the *receiver's* limit is
/// not known here, so callers that want to fail early check it themselves.
pub fn encode_frame(kind: FrameKind, payload: &[u8], out: &mut Vec<u8>) -> Result<(), FrameError> {
    let header = frame_header(kind, payload.len(), u32::MAX as usize)?;
    out.reserve(header.len() + payload.len());
    out.extend_from_slice(&header);
    out.extend_from_slice(payload);
    Ok(())
}

/// The 5 bytes that precede `payload_len` bytes of payload of a frame of `kind`, or
/// [`FrameError::Oversized`] if the body would exceed `max` bytes (or the `u32` prefix).
pub fn frame_header(
    kind: FrameKind,
    payload_len: usize,
    max: usize,
) -> Result<[u8; LENGTH_BYTES + 1], FrameError> {
    let body = payload_len as u64 + 1;
    let limit = max.min(u32::MAX as usize);
    if body > limit as u64 {
        return Err(FrameError::Oversized {
            len: body,
            max: limit,
        });
    }
    let len = (body as u32).to_le_bytes();
    Ok([len[0], len[1], len[2], len[3], kind as u8])
}

/// The most a [`FrameDecoder`] reserves ahead on the strength of the last frame's size:
/// halo frames fit, while one large snapshot does not make every later read reserve as much.
const MAX_HINT: usize = 16 << 20;

/// Cuts frames out of a byte stream fed in arbitrary chunks.
#[derive(Debug)]
pub struct FrameDecoder {
    /// Received bytes not yet returned as frames. A decoded frame is split off the front
    /// without copying; what follows it stays.
    buf: BytesMut,
    /// Size of the last frame decoded, up to [`MAX_HINT`]: room reserved for the next one,
    /// so that a stream of similar frames does not regrow the buffer (by doubling, with
    /// copies) for each. Learnt from received bytes only, never from a length prefix.
    hint: usize,
    /// Largest accepted body, in bytes.
    max: usize,
    /// The error this decoder failed with, returned again on every later call.
    failed: Option<FrameError>,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    /// A decoder accepting bodies up to [`DEFAULT_MAX_FRAME_BYTES`].
    pub fn new() -> Self {
        Self::with_max_frame_bytes(DEFAULT_MAX_FRAME_BYTES)
    }

    /// A decoder accepting bodies (kind byte + payload) up to `max` bytes.
    pub fn with_max_frame_bytes(max: usize) -> Self {
        Self {
            buf: BytesMut::new(),
            hint: 0,
            max,
            failed: None,
        }
    }

    /// The largest body accepted, in bytes.
    pub fn max_frame_bytes(&self) -> usize {
        self.max
    }

    /// Changes the limit for frames not yet decoded (e.g. small during a handshake, large
    /// afterwards).
    pub fn set_max_frame_bytes(&mut self, max: usize) {
        self.max = max;
    }

    /// Bytes received but not yet returned as frames.
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    /// Bytes of memory currently reserved for buffering (to check that nothing is allocated
    /// on the strength of a length prefix alone).
    pub fn capacity(&self) -> usize {
        self.buf.capacity()
    }

    /// Appends received bytes. Nothing is decoded until [`FrameDecoder::next_frame`].
    pub fn push(&mut self, bytes: &[u8]) {
        if self.failed.is_some() {
            return;
        }
        if self.buf.capacity() - self.buf.len() < bytes.len() {
            // Reclaims the old allocation once the frames cut from it are dropped.
            self.buf
                .reserve(bytes.len().max(self.hint.saturating_sub(self.buf.len())));
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next whole frame, `Ok(None)` if more bytes are needed, or the error that makes
    /// the stream unusable (also returned by every later call).
    pub fn next_frame(&mut self) -> Result<Option<Frame>, FrameError> {
        if let Some(err) = &self.failed {
            return Err(err.clone());
        }
        match self.decode() {
            Err(err) => {
                self.fail(err.clone());
                Err(err)
            }
            ok => ok,
        }
    }

    /// Declares the end of the stream: `Ok(())` if it ended between frames, otherwise
    /// [`FrameError::Truncated`] (or the error the decoder already failed with).
    pub fn finish(&mut self) -> Result<(), FrameError> {
        if let Some(err) = &self.failed {
            return Err(err.clone());
        }
        let have = self.buffered();
        if have == 0 {
            return Ok(());
        }
        let need = match self.peek_len() {
            Some(len) => LENGTH_BYTES + len as usize,
            None => LENGTH_BYTES,
        };
        let err = FrameError::Truncated { have, need };
        self.fail(err.clone());
        Err(err)
    }

    fn fail(&mut self, err: FrameError) {
        self.failed = Some(err);
        self.buf = BytesMut::new();
    }

    /// The announced body length, if the prefix is complete.
    fn peek_len(&self) -> Option<u32> {
        let prefix: [u8; LENGTH_BYTES] = self.buf.get(..LENGTH_BYTES)?.try_into().ok()?;
        Some(u32::from_le_bytes(prefix))
    }

    fn decode(&mut self) -> Result<Option<Frame>, FrameError> {
        let Some(len) = self.peek_len() else {
            return Ok(None);
        };
        if len as u64 > self.max as u64 {
            return Err(FrameError::Oversized {
                len: len.into(),
                max: self.max,
            });
        }
        if len == 0 {
            return Err(FrameError::Empty);
        }
        let rest = &self.buf[LENGTH_BYTES..];
        let Some(&kind_byte) = rest.first() else {
            return Ok(None);
        };
        let kind = FrameKind::from_byte(kind_byte).ok_or(FrameError::UnknownKind(kind_byte))?;
        let body = len as usize;
        if rest.len() < body {
            return Ok(None);
        }
        self.hint = (LENGTH_BYTES + body).min(MAX_HINT);
        let mut whole = self.buf.split_to(LENGTH_BYTES + body).freeze();
        let payload = whole.split_off(LENGTH_BYTES + 1);
        Ok(Some(Frame { kind, payload }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn kind() -> impl Strategy<Value = FrameKind> {
        proptest::sample::select(FrameKind::ALL.to_vec())
    }

    fn frames() -> impl Strategy<Value = Vec<(FrameKind, Vec<u8>)>> {
        proptest::collection::vec(
            (kind(), proptest::collection::vec(any::<u8>(), 0..300)),
            0..20,
        )
    }

    /// Feeds `bytes` cut at `cuts` (taken modulo the length) and collects every frame.
    fn decode_chunked(
        decoder: &mut FrameDecoder,
        bytes: &[u8],
        cuts: &[usize],
    ) -> Result<Vec<Frame>, FrameError> {
        let mut points: Vec<usize> = cuts.iter().map(|c| c % (bytes.len() + 1)).collect();
        points.push(0);
        points.push(bytes.len());
        points.sort_unstable();
        let mut out = Vec::new();
        for pair in points.windows(2) {
            decoder.push(&bytes[pair[0]..pair[1]]);
            while let Some(frame) = decoder.next_frame()? {
                out.push(frame);
            }
        }
        decoder.finish()?;
        Ok(out)
    }

    proptest! {
        #[test]
        fn round_trip_split_anywhere(
            input in frames(),
            cuts in proptest::collection::vec(any::<usize>(), 0..40),
        ) {
            let mut bytes = Vec::new();
            for (kind, payload) in &input {
                encode_frame(*kind, payload, &mut bytes).unwrap();
            }
            let mut decoder = FrameDecoder::new();
            let decoded = decode_chunked(&mut decoder, &bytes, &cuts).unwrap();
            let expected: Vec<Frame> = input
                .into_iter()
                .map(|(kind, payload)| Frame { kind, payload: payload.into() })
                .collect();
            prop_assert_eq!(decoded, expected);
            prop_assert_eq!(decoder.buffered(), 0);
        }

        #[test]
        fn arbitrary_bytes_never_panic(
            bytes in proptest::collection::vec(any::<u8>(), 0..2000),
            cuts in proptest::collection::vec(any::<usize>(), 0..20),
            max in 0usize..4096,
        ) {
            let mut decoder = FrameDecoder::with_max_frame_bytes(max);
            let result = decode_chunked(&mut decoder, &bytes, &cuts);
            if let Err(err) = result {
                // A failed decoder stays failed and holds nothing.
                prop_assert_eq!(decoder.next_frame(), Err(err));
                prop_assert_eq!(decoder.buffered(), 0);
            }
        }

        #[test]
        fn oversized_prefix_errors_before_allocating(
            excess in 1u64..=(u32::MAX as u64 - 1024),
            trailing in proptest::collection::vec(any::<u8>(), 0..8),
        ) {
            let max = 1024usize;
            let len = max as u64 + excess;
            let mut decoder = FrameDecoder::with_max_frame_bytes(max);
            decoder.push(&(len as u32).to_le_bytes());
            decoder.push(&trailing);
            prop_assert!(decoder.capacity() < 64, "capacity {}", decoder.capacity());
            prop_assert_eq!(
                decoder.next_frame(),
                Err(FrameError::Oversized { len, max })
            );
            prop_assert_eq!(decoder.capacity(), 0);
        }
    }

    #[test]
    fn malformed_inputs_name_their_fault() {
        let mut d = FrameDecoder::new();
        d.push(&[0, 0, 0, 0]);
        assert_eq!(d.next_frame(), Err(FrameError::Empty));

        let mut d = FrameDecoder::new();
        d.push(&[1, 0, 0, 0, 0xee]);
        assert_eq!(d.next_frame(), Err(FrameError::UnknownKind(0xee)));

        let mut d = FrameDecoder::new();
        d.push(&[10, 0, 0, 0, FrameKind::Halo as u8, 1, 2]);
        assert_eq!(d.next_frame(), Ok(None));
        assert_eq!(d.finish(), Err(FrameError::Truncated { have: 7, need: 14 }));

        let mut d = FrameDecoder::new();
        d.push(&[10, 0]);
        assert_eq!(d.finish(), Err(FrameError::Truncated { have: 2, need: 4 }));
    }

    #[test]
    fn header_respects_limit() {
        assert_eq!(
            frame_header(FrameKind::Halo, 10, 10),
            Err(FrameError::Oversized { len: 11, max: 10 })
        );
        assert_eq!(
            frame_header(FrameKind::Halo, 9, 10),
            Ok([10, 0, 0, 0, FrameKind::Halo as u8])
        );
    }
}

//! Frames over QUIC streams: the async shell around [`FrameDecoder`].
//!
//! [`FramedStream`] wraps one bidirectional QUIC stream; [`FramedStream::into_split`] gives a
//! [`FrameWriter`] and a [`FrameReader`] that can live in different tasks. The shell moves
//! bytes and decides nothing: framing rules live in [`super::frame`].
//!
//! Flow control is QUIC's: [`FrameWriter::send`] completes once the frame is in quinn's send
//! buffer, which only accepts what the peer has granted credit for, so a peer that stops
//! reading makes `send` wait (backpressure) instead of letting memory grow.
//!
//! A malformed or oversized frame makes [`FrameReader::recv`] return [`NetError::Frame`];
//! the stream is then unusable and the caller ends the connection with [`close_with`] and
//! the error's [`NetError::close_code`]. Nothing here panics on peer input.

use bytes::Bytes;
use quinn::{Connection, RecvStream, SendStream};
use tracing::{error, info};

use super::error::{CloseCode, NetError};
use super::frame::{frame_header, Frame, FrameDecoder, FrameKind, DEFAULT_MAX_FRAME_BYTES};

/// Closes `conn` with an application `code` and a `reason` the peer receives, logging it
/// (as an error unless the code is [`CloseCode::Done`]).
pub fn close_with(conn: &Connection, code: CloseCode, reason: &str) {
    let peer = conn.remote_address();
    if code == CloseCode::Done {
        info!(%peer, "closing connection: {reason}");
    } else {
        error!(%peer, ?code, "closing connection: {reason}");
    }
    conn.close(code.to_varint(), reason.as_bytes());
}

/// Path figures of a connection, for the logs: what a slow or lossy link looks like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkStats {
    /// Smoothed round-trip time.
    pub rtt: std::time::Duration,
    /// UDP datagrams sent.
    pub sent_packets: u64,
    /// Packets declared lost (each resent a round trip or more later).
    pub lost_packets: u64,
    /// Congestion-window cuts.
    pub congestion_events: u64,
    /// The congestion window, in bytes.
    pub cwnd: u64,
    /// The largest UDP payload path-MTU discovery settled on.
    pub mtu: u16,
}

/// The path figures of `conn` so far.
pub fn link_stats(conn: &Connection) -> LinkStats {
    let path = conn.stats().path;
    LinkStats {
        rtt: path.rtt,
        sent_packets: path.sent_packets,
        lost_packets: path.lost_packets,
        congestion_events: path.congestion_events,
        cwnd: path.cwnd,
        mtu: path.current_mtu,
    }
}

/// The sending half of a framed stream.
#[derive(Debug)]
pub struct FrameWriter {
    send: SendStream,
    max: usize,
}

impl FrameWriter {
    /// Frames written to `send`, refusing bodies over [`DEFAULT_MAX_FRAME_BYTES`].
    pub fn new(send: SendStream) -> Self {
        Self {
            send,
            max: DEFAULT_MAX_FRAME_BYTES,
        }
    }

    /// Sets the largest body this writer sends (match the peer's decoder limit).
    pub fn set_max_frame_bytes(&mut self, max: usize) {
        self.max = max;
    }

    /// Sends one frame, waiting while the peer's flow-control window is full.
    ///
    /// Not cancel-safe: dropping the future mid-way may leave a partial frame on the stream,
    /// after which the stream must be abandoned.
    pub async fn send(&mut self, kind: FrameKind, payload: &[u8]) -> Result<(), NetError> {
        let header = frame_header(kind, payload.len(), self.max).map_err(NetError::TooLarge)?;
        self.send.write_all(&header).await?;
        self.send.write_all(payload).await?;
        Ok(())
    }

    /// Sends one frame whose payload is `pieces` laid end to end, handing the pieces to
    /// quinn without copying them (the hot path: a step's halo frame is hundreds of kB).
    ///
    /// Not cancel-safe, like [`FrameWriter::send`].
    pub async fn send_pieces(
        &mut self,
        kind: FrameKind,
        pieces: Vec<Vec<u8>>,
    ) -> Result<(), NetError> {
        let len = pieces.iter().map(Vec::len).sum();
        let header = frame_header(kind, len, self.max).map_err(NetError::TooLarge)?;
        let mut chunks: Vec<Bytes> = std::iter::once(Bytes::copy_from_slice(&header))
            .chain(pieces.into_iter().map(Bytes::from))
            .collect();
        self.send.write_all_chunks(&mut chunks).await?;
        Ok(())
    }

    /// Ends the stream in this direction: the peer's reader sees a clean end after the last
    /// frame.
    pub fn finish(&mut self) -> Result<(), NetError> {
        Ok(self.send.finish()?)
    }

    /// The underlying quinn stream.
    pub fn stream(&mut self) -> &mut SendStream {
        &mut self.send
    }
}

/// The receiving half of a framed stream.
#[derive(Debug)]
pub struct FrameReader {
    recv: RecvStream,
    decoder: FrameDecoder,
    ended: bool,
}

impl FrameReader {
    /// Frames read from `recv`, accepting bodies up to [`DEFAULT_MAX_FRAME_BYTES`].
    pub fn new(recv: RecvStream) -> Self {
        Self {
            recv,
            decoder: FrameDecoder::new(),
            ended: false,
        }
    }

    /// Sets the largest body accepted from now on.
    pub fn set_max_frame_bytes(&mut self, max: usize) {
        self.decoder.set_max_frame_bytes(max);
    }

    /// The next frame; `Ok(None)` when the peer finished the stream cleanly between frames.
    ///
    /// Errors: [`NetError::Frame`] for malformed bytes or a stream ending inside a frame
    /// (close the connection with [`close_with`]), [`NetError::Read`] if the stream or the
    /// connection failed. Cancel-safe: bytes already read stay buffered.
    pub async fn recv(&mut self) -> Result<Option<Frame>, NetError> {
        loop {
            if let Some(frame) = self.decoder.next_frame()? {
                return Ok(Some(frame));
            }
            if self.ended {
                self.decoder.finish()?;
                return Ok(None);
            }
            // quinn's own buffers, without a copy into ours first.
            match self.recv.read_chunk(usize::MAX, true).await? {
                Some(chunk) => self.decoder.push(&chunk.bytes),
                None => self.ended = true,
            }
        }
    }

    /// The underlying quinn stream.
    pub fn stream(&mut self) -> &mut RecvStream {
        &mut self.recv
    }
}

/// Frames in both directions over one bidirectional QUIC stream.
#[derive(Debug)]
pub struct FramedStream {
    writer: FrameWriter,
    reader: FrameReader,
}

impl FramedStream {
    /// Frames over an existing send/receive pair.
    pub fn new(send: SendStream, recv: RecvStream) -> Self {
        Self {
            writer: FrameWriter::new(send),
            reader: FrameReader::new(recv),
        }
    }

    /// Opens a new bidirectional stream on `conn`. The peer only learns of it when the first
    /// frame is sent.
    pub async fn open(conn: &Connection) -> Result<Self, NetError> {
        let (send, recv) = conn
            .open_bi()
            .await
            .map_err(|source| NetError::Connection {
                addr: conn.remote_address(),
                source,
            })?;
        Ok(Self::new(send, recv))
    }

    /// Waits for the peer to open a bidirectional stream on `conn`.
    pub async fn accept(conn: &Connection) -> Result<Self, NetError> {
        let (send, recv) = conn
            .accept_bi()
            .await
            .map_err(|source| NetError::Connection {
                addr: conn.remote_address(),
                source,
            })?;
        Ok(Self::new(send, recv))
    }

    /// Sets the largest body sent and accepted from now on.
    pub fn set_max_frame_bytes(&mut self, max: usize) {
        self.writer.set_max_frame_bytes(max);
        self.reader.set_max_frame_bytes(max);
    }

    /// See [`FrameWriter::send`].
    pub async fn send(&mut self, kind: FrameKind, payload: &[u8]) -> Result<(), NetError> {
        self.writer.send(kind, payload).await
    }

    /// See [`FrameReader::recv`].
    pub async fn recv(&mut self) -> Result<Option<Frame>, NetError> {
        self.reader.recv().await
    }

    /// See [`FrameWriter::finish`].
    pub fn finish(&mut self) -> Result<(), NetError> {
        self.writer.finish()
    }

    /// The two halves, to send and receive from different tasks.
    pub fn into_split(self) -> (FrameWriter, FrameReader) {
        (self.writer, self.reader)
    }
}

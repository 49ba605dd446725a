//! Transport errors and the application close codes that go with them.

use std::net::SocketAddr;

use super::frame::FrameError;
use super::tls::TlsError;

/// Application error codes sent in QUIC `CONNECTION_CLOSE` frames, so the peer learns why.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum CloseCode {
    /// Orderly end of a connection.
    Done = 0,
    /// The peer sent bytes that are not valid frames or messages.
    Malformed = 1,
    /// The handshake was refused (protocol version or scene mismatch).
    Refused = 2,
    /// The peer did not complete a step of the protocol in time.
    Timeout = 3,
    /// The peer sent a valid frame that makes no sense at this point of the protocol.
    Protocol = 4,
    /// This node failed for a reason of its own.
    Internal = 5,
}

impl CloseCode {
    /// Every code, in numeric order.
    pub const ALL: [CloseCode; 6] = [
        CloseCode::Done,
        CloseCode::Malformed,
        CloseCode::Refused,
        CloseCode::Timeout,
        CloseCode::Protocol,
        CloseCode::Internal,
    ];

    /// The code as sent on the wire.
    pub fn to_varint(self) -> quinn::VarInt {
        quinn::VarInt::from_u32(self as u32)
    }

    /// The code a peer sent, if it is one of ours.
    pub fn from_varint(code: quinn::VarInt) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|c| u64::from(c.to_varint()) == u64::from(code))
    }
}

/// Why a transport operation failed.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// Certificates or TLS settings are unusable.
    #[error(transparent)]
    Tls(#[from] TlsError),
    /// The UDP socket of an endpoint could not be bound.
    #[error("cannot bind a QUIC endpoint on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A connection attempt could not even start (bad address or server name).
    #[error("cannot connect to {addr} as {server_name:?}: {source}")]
    Connect {
        /// The server's address.
        addr: SocketAddr,
        /// The name its certificate must carry.
        server_name: String,
        /// quinn's reason.
        #[source]
        source: quinn::ConnectError,
    },
    /// The connection failed or was closed (TLS refusal, timeout, peer's close).
    #[error("connection with {addr} failed: {source}")]
    Connection {
        /// The peer's address.
        addr: SocketAddr,
        /// quinn's reason, including the peer's close code and reason if it closed.
        #[source]
        source: quinn::ConnectionError,
    },
    /// Writing to a stream failed.
    #[error("cannot write to the stream: {0}")]
    Write(#[from] quinn::WriteError),
    /// Reading from a stream failed.
    #[error("cannot read from the stream: {0}")]
    Read(#[from] quinn::ReadError),
    /// The stream's sending side was already finished or reset.
    #[error("stream already closed: {0}")]
    ClosedStream(#[from] quinn::ClosedStream),
    /// The peer sent bytes that are not valid frames.
    #[error("malformed frame: {0}")]
    Frame(#[from] FrameError),
    /// A frame to send is larger than the limit.
    #[error("frame to send too large: {0}")]
    TooLarge(FrameError),
}

impl NetError {
    /// The close code to send when this error ends a connection.
    pub fn close_code(&self) -> CloseCode {
        match self {
            NetError::Frame(_) => CloseCode::Malformed,
            _ => CloseCode::Internal,
        }
    }

    /// If the peer closed the connection with one of our codes, that code and its reason.
    pub fn peer_close(&self) -> Option<(CloseCode, String)> {
        self.connection_lost().and_then(peer_close)
    }

    /// Why the connection ended, if this error is the connection's end (a read or write
    /// error says only "connection lost"; this says whether it timed out, was reset, or
    /// was closed and how).
    pub fn connection_lost(&self) -> Option<&quinn::ConnectionError> {
        match self {
            NetError::Connection { source, .. } => Some(source),
            NetError::Read(quinn::ReadError::ConnectionLost(source))
            | NetError::Write(quinn::WriteError::ConnectionLost(source)) => Some(source),
            _ => None,
        }
    }
}

/// The code and reason of a peer's application close, if `err` is one with one of our codes.
pub fn peer_close(err: &quinn::ConnectionError) -> Option<(CloseCode, String)> {
    match err {
        quinn::ConnectionError::ApplicationClosed(close) => {
            let code = CloseCode::from_varint(close.error_code)?;
            Some((code, String::from_utf8_lossy(&close.reason).into_owned()))
        }
        _ => None,
    }
}

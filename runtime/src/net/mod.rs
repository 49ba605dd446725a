//! The network transport: QUIC with mutual TLS 1.3 between the nodes of a cluster.
//!
//! Layers, bottom up, each in its own module:
//! - [`frame`]: sans-IO framing (`u32` length, kind byte, payload) with [`FrameDecoder`],
//!   fed arbitrary chunks, bounded and panic-free on any input;
//! - [`tls`]: the cluster CA ([`ClusterCa`]), node credentials ([`NodeCredential`]) and the
//!   rustls configurations that make every connection mutually authenticated;
//! - [`endpoint`]: quinn endpoints and the transport limits (keep-alive, idle timeout, flow
//!   control windows) that detect dead peers and bound memory;
//! - [`conn`]: [`FramedStream`], frames over a QUIC stream with QUIC's backpressure, and
//!   [`close_with`] to end a connection with a [`CloseCode`] and reason;
//! - [`control`]: bincode encoding of control messages with a size limit;
//! - [`handshake`]: the versioned [`Hello`] exchange that refuses peers of another protocol
//!   version or scene;
//! - `error`: [`NetError`] and [`CloseCode`].
//!
//! A connection's life: [`endpoint::connect`] (or [`endpoint::accept`] on the server), then
//! [`handshake::client_handshake`] / [`handshake::server_handshake`], which return the
//! control stream; further streams are opened with [`FramedStream::open`]. Any malformed
//! input ends *that* connection with an error; nothing here panics on peer data, so one bad
//! peer cannot bring a node down.
//!
//! This is the only module of the crate that uses quinn and tokio: the protocols above it
//! (membership, placement, migration) are sans-IO state machines fed by this shell.

pub mod conn;
pub mod control;
pub mod endpoint;
mod error;
pub mod frame;
pub mod handshake;
pub mod tls;

pub use conn::{close_with, link_stats, FrameReader, FrameWriter, FramedStream, LinkStats};
pub use endpoint::{
    bind_server, client, connect, NodeEndpoint, PathKind, TransportLimits, MAX_UDP_PAYLOAD,
    NETWORK_UDP_PAYLOAD,
};
pub use error::{peer_close, CloseCode, NetError};
pub use frame::{
    encode_frame, Frame, FrameDecoder, FrameError, FrameKind, DEFAULT_MAX_FRAME_BYTES,
};
pub use handshake::{client_handshake, server_handshake, HandshakeError, Hello, Role, ANY_SCENE};
pub use tls::{CaCertificate, ClusterCa, NodeCredential, TlsError};

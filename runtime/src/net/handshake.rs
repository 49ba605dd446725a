//! The versioned handshake that opens every connection, after TLS.
//!
//! TLS proves that the peer holds a cluster credential; the handshake proves that it runs
//! the same protocol on the same scene. The client opens the connection's first stream and
//! sends a [`Hello`] (protocol version, scene hash, node id, role); the server checks it
//! against its own and answers with its own `Hello` in a [`FrameKind::HelloAck`] frame, or
//! with a [`FrameKind::Refuse`] frame whose reason names both versions or both hashes and the
//! node ids. The client checks the server's `Hello` the same way. Both sides log a refusal
//! (`error!`) with that message; an accepted handshake is logged with `info!`.
//!
//! The first stream then stays open as the connection's control stream; it is returned by
//! [`client_handshake`] and [`server_handshake`]. On any failure those functions close the
//! connection themselves with the matching [`CloseCode`] and reason, so callers only drop it.
//! Hello frames are limited to [`MAX_HELLO_BYTES`] and each side gives the other
//! [`HANDSHAKE_TIMEOUT`], so a client that connects and says nothing holds nothing.
//!
//! [`Hello::check_peer`] is the sans-IO decision; the rest moves frames.

use std::time::Duration;

use quinn::Connection;
use serde::{Deserialize, Serialize};
use tracing::{error, info};

use super::conn::{close_with, FramedStream};
use super::control::{self, ControlError};
use super::error::{CloseCode, NetError};
use super::frame::{Frame, FrameKind, DEFAULT_MAX_FRAME_BYTES};

/// Version of the wire protocol; peers must speak the same one. It covers the messages the
/// runtime carries for the application too (2: ghost updates carry no positions; 3: a
/// worker's final report gives its network thread's CPU time; 4: checkpoints of distributed
/// runs, and runs resumed from one; 5: the final report gives its compute threads' time off
/// the CPU; 6: the job names the old VTK pieces each worker removes, and wall faces may be
/// cylinders and turn; 7: wall faces may be removed at a time, and be mesh triangles that
/// turn; 8: statistics reports carry the sums of the scene's regions; 9: scenes have sinks,
/// and statistics reports what they removed; 10: scenes have inlets, and statistics reports
/// what they let in; 11: materials have a cohesion energy density, the contact model a
/// cohesion slot, and the adaptive step's contact modes an attraction).
pub const PROTOCOL_VERSION: u32 = 11;

/// Time each side gives the other to complete its part of the handshake.
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

/// Largest hello or refusal frame body, in bytes.
pub const MAX_HELLO_BYTES: usize = 4096;

/// How long a refusing server waits for the client to read the refusal and close.
const REFUSAL_LINGER: Duration = Duration::from_secs(2);

/// What a node does in the cluster.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Role {
    /// Runs actors and exchanges halos with other workers.
    Worker,
    /// Handles membership, placement, balancing, checkpoints and failures.
    Coordinator,
}

/// How a node introduces itself.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Hello {
    /// The wire protocol version the node speaks ([`PROTOCOL_VERSION`]).
    pub protocol_version: u32,
    /// A hash of the cluster's run (for grainflow, of the scene): nodes of different runs
    /// must not be mixed.
    pub scene_hash: [u8; 32],
    /// The node's id in the cluster.
    pub node_id: u32,
    /// The node's role.
    pub role: Role,
}

/// The payload of a [`FrameKind::Refuse`] frame.
#[derive(Debug, Serialize, Deserialize)]
struct Refusal {
    reason: String,
}

/// Why a handshake failed.
#[derive(Debug, thiserror::Error)]
pub enum HandshakeError {
    /// The transport failed (TLS refusal, lost connection, malformed frame).
    #[error(transparent)]
    Net(#[from] NetError),
    /// The peer did not complete its part in time.
    #[error("handshake timed out after {} s", HANDSHAKE_TIMEOUT.as_secs())]
    Timeout,
    /// The peer sent a frame of the wrong kind, or ended the stream (`got` is `None`).
    #[error("expected a {expected:?} frame, got {}", got.map_or("the end of the stream".to_string(), |k| format!("a {k:?} frame")))]
    Unexpected {
        /// The kind the protocol calls for.
        expected: FrameKind,
        /// The kind received, if any.
        got: Option<FrameKind>,
    },
    /// A hello or refusal payload does not decode.
    #[error("malformed handshake message: {0}")]
    Codec(#[from] ControlError),
    /// The two nodes speak different protocol versions.
    #[error(
        "protocol version mismatch: node {peer_node} speaks version {peer_version}, \
         node {local_node} speaks version {local_version}"
    )]
    VersionMismatch {
        /// This node's id.
        local_node: u32,
        /// This node's protocol version.
        local_version: u32,
        /// The peer's id.
        peer_node: u32,
        /// The peer's protocol version.
        peer_version: u32,
    },
    /// The two nodes run different scenes.
    #[error(
        "scene hash mismatch: node {peer_node} has scene {}, node {local_node} has scene {}",
        hex(peer_hash),
        hex(local_hash)
    )]
    SceneMismatch {
        /// This node's id.
        local_node: u32,
        /// This node's scene hash.
        local_hash: [u8; 32],
        /// The peer's id.
        peer_node: u32,
        /// The peer's scene hash.
        peer_hash: [u8; 32],
    },
    /// The server refused this node; the reason is the server's message.
    #[error("refused by the server: {reason}")]
    Refused {
        /// The server's reason.
        reason: String,
    },
}

impl HandshakeError {
    /// The close code to send when this error ends a connection.
    pub fn close_code(&self) -> CloseCode {
        match self {
            HandshakeError::Net(err) => err.close_code(),
            HandshakeError::Timeout => CloseCode::Timeout,
            HandshakeError::Unexpected { .. } => CloseCode::Protocol,
            HandshakeError::Codec(_) => CloseCode::Malformed,
            HandshakeError::VersionMismatch { .. }
            | HandshakeError::SceneMismatch { .. }
            | HandshakeError::Refused { .. } => CloseCode::Refused,
        }
    }
}

/// Lower-case hexadecimal of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The scene hash of a node that does not know the scene yet (a cluster worker started
/// with only the coordinator's address): it matches any scene, and the node adopts the
/// coordinator's hash when it joins. A node that does know the scene is still checked.
pub const ANY_SCENE: [u8; 32] = [0; 32];

impl Hello {
    /// A hello for the current [`PROTOCOL_VERSION`].
    pub fn new(scene_hash: [u8; 32], node_id: u32, role: Role) -> Self {
        Self {
            protocol_version: PROTOCOL_VERSION,
            scene_hash,
            node_id,
            role,
        }
    }

    /// Whether a node that said `peer` may talk to this one: same protocol version, then
    /// same scene hash (unless either side says [`ANY_SCENE`]).
    pub fn check_peer(&self, peer: &Hello) -> Result<(), HandshakeError> {
        if peer.protocol_version != self.protocol_version {
            return Err(HandshakeError::VersionMismatch {
                local_node: self.node_id,
                local_version: self.protocol_version,
                peer_node: peer.node_id,
                peer_version: peer.protocol_version,
            });
        }
        let any = peer.scene_hash == ANY_SCENE || self.scene_hash == ANY_SCENE;
        if !any && peer.scene_hash != self.scene_hash {
            return Err(HandshakeError::SceneMismatch {
                local_node: self.node_id,
                local_hash: self.scene_hash,
                peer_node: peer.node_id,
                peer_hash: peer.scene_hash,
            });
        }
        Ok(())
    }
}

/// Logs `err`, closes `conn` with its code and message, and returns it.
fn fail<T>(conn: &Connection, err: HandshakeError) -> Result<T, HandshakeError> {
    close_with(conn, err.close_code(), &format!("handshake failed: {err}"));
    Err(err)
}

async fn within<T>(
    fut: impl std::future::Future<Output = Result<T, HandshakeError>>,
) -> Result<T, HandshakeError> {
    tokio::time::timeout(HANDSHAKE_TIMEOUT, fut)
        .await
        .unwrap_or(Err(HandshakeError::Timeout))
}

/// Receives the next frame, which must be of kind `expected` (or, for the client, a refusal).
async fn expect(stream: &mut FramedStream, expected: FrameKind) -> Result<Frame, HandshakeError> {
    let frame = match stream.recv().await {
        Ok(frame) => frame,
        Err(err) => {
            if let Some((CloseCode::Refused, reason)) = err.peer_close() {
                return Err(HandshakeError::Refused { reason });
            }
            return Err(err.into());
        }
    };
    match frame {
        Some(frame) if frame.kind == expected => Ok(frame),
        Some(frame) if frame.kind == FrameKind::Refuse && expected == FrameKind::HelloAck => {
            let refusal: Refusal = control::decode(&frame.payload)?;
            Err(HandshakeError::Refused {
                reason: refusal.reason,
            })
        }
        other => Err(HandshakeError::Unexpected {
            expected,
            got: other.map(|f| f.kind),
        }),
    }
}

/// The client's side: opens the control stream, sends `local`, and returns the stream and
/// the server's hello once both sides accepted.
pub async fn client_handshake(
    conn: &Connection,
    local: &Hello,
) -> Result<(FramedStream, Hello), HandshakeError> {
    let exchange = async {
        let mut stream = FramedStream::open(conn).await?;
        stream.set_max_frame_bytes(MAX_HELLO_BYTES);
        stream
            .send(FrameKind::Hello, &control::encode(local)?)
            .await?;
        let ack = expect(&mut stream, FrameKind::HelloAck).await?;
        let server: Hello = control::decode(&ack.payload)?;
        Ok((stream, server))
    };
    let (mut stream, server) = match within(exchange).await {
        Ok(done) => done,
        Err(err) => return fail(conn, err),
    };
    if let Err(err) = local.check_peer(&server) {
        return fail(conn, err);
    }
    stream.set_max_frame_bytes(DEFAULT_MAX_FRAME_BYTES);
    info!(
        peer = %conn.remote_address(),
        "handshake accepted by node {} ({:?}), protocol version {}",
        server.node_id, server.role, server.protocol_version
    );
    Ok((stream, server))
}

/// The server's side: accepts the control stream, checks the client's hello against
/// `local`, answers, and returns the stream and the client's hello if it was accepted.
pub async fn server_handshake(
    conn: &Connection,
    local: &Hello,
) -> Result<(FramedStream, Hello), HandshakeError> {
    let receive = async {
        let mut stream = FramedStream::accept(conn).await?;
        stream.set_max_frame_bytes(MAX_HELLO_BYTES);
        let frame = expect(&mut stream, FrameKind::Hello).await?;
        let client: Hello = control::decode(&frame.payload)?;
        Ok((stream, client))
    };
    let (mut stream, client) = match within(receive).await {
        Ok(done) => done,
        Err(err) => return fail(conn, err),
    };
    if let Err(err) = local.check_peer(&client) {
        let reason = err.to_string();
        error!(peer = %conn.remote_address(), "refusing node {}: {reason}", client.node_id);
        let sent = within(async {
            let refusal = control::encode(&Refusal { reason })?;
            Ok(stream.send(FrameKind::Refuse, &refusal).await?)
        })
        .await;
        if sent.is_ok() && stream.finish().is_ok() {
            // Let the client read the refusal and close first: closing now could discard it.
            let _ = tokio::time::timeout(REFUSAL_LINGER, conn.closed()).await;
        }
        return fail(conn, err);
    }
    let answer = async {
        let ack = control::encode(local)?;
        Ok(stream.send(FrameKind::HelloAck, &ack).await?)
    };
    if let Err(err) = within(answer).await {
        return fail(conn, err);
    }
    stream.set_max_frame_bytes(DEFAULT_MAX_FRAME_BYTES);
    info!(
        peer = %conn.remote_address(),
        "accepted node {} ({:?}), protocol version {}",
        client.node_id, client.role, client.protocol_version
    );
    Ok((stream, client))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn role() -> impl Strategy<Value = Role> {
        prop_oneof![Just(Role::Worker), Just(Role::Coordinator)]
    }

    proptest! {
        #[test]
        fn hello_round_trips(
            version in any::<u32>(),
            hash in any::<[u8; 32]>(),
            id in any::<u32>(),
            role in role(),
        ) {
            let hello = Hello { protocol_version: version, scene_hash: hash, node_id: id, role };
            let bytes = control::encode(&hello).unwrap();
            prop_assert!(bytes.len() <= MAX_HELLO_BYTES);
            prop_assert_eq!(control::decode::<Hello>(&bytes).unwrap(), hello);
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = control::decode::<Hello>(&bytes);
            let _ = control::decode::<Refusal>(&bytes);
        }
    }

    #[test]
    fn refusal_with_huge_length_prefix_is_an_error() {
        // A string length of 2^40 must be refused by the limit, not allocated.
        let mut bytes = vec![253u8];
        bytes.extend_from_slice(&(1u64 << 40).to_le_bytes());
        assert!(control::decode::<Refusal>(&bytes).is_err());
    }

    #[test]
    fn mismatches_name_both_sides() {
        let local = Hello::new([0xaa; 32], 1, Role::Coordinator);
        let mut peer = Hello::new([0xbb; 32], 7, Role::Worker);
        let msg = local.check_peer(&peer).unwrap_err().to_string();
        assert!(
            msg.contains(&"bb".repeat(32)) && msg.contains(&"aa".repeat(32)),
            "{msg}"
        );
        assert!(msg.contains("node 7") && msg.contains("node 1"), "{msg}");
        peer.protocol_version = PROTOCOL_VERSION + 1;
        let msg = local.check_peer(&peer).unwrap_err().to_string();
        let theirs = format!("version {}", PROTOCOL_VERSION + 1);
        assert!(
            msg.contains(&theirs) && msg.contains(&format!("version {PROTOCOL_VERSION}")),
            "{msg}"
        );
        peer = Hello::new([0xaa; 32], 7, Role::Worker);
        assert!(local.check_peer(&peer).is_ok());
    }
}

//! Pieces shared by the coordinator's and the workers' network shells.
//!
//! A shell is the async part of a node: it runs on its own tokio runtime (one thread, named
//! `grainflow-net`), moves frames between QUIC streams and channels, keeps time for
//! heartbeats and silence, and decides nothing the sans-IO parts can decide. Compute never
//! runs here. Connections are only ever touched through [`crate::net`]: a connection is
//! kept as a [`Closer`] (what ending it takes) next to its framed stream.

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::mpsc::UnboundedReceiver;

use crate::net::{CloseCode, FrameKind, FrameWriter, NetError};

use super::protocol::CodecError;

/// Ends one connection with a close code and a reason the peer receives.
pub(crate) type Closer = Arc<dyn Fn(CloseCode, &str) + Send + Sync>;

/// A [`Closer`] for a connection (any value `crate::net::close_with` accepts).
macro_rules! closer {
    ($conn:expr) => {{
        let conn = $conn;
        let closer: $crate::dist::shell::Closer = std::sync::Arc::new(move |code, reason: &str| {
            $crate::net::close_with(&conn, code, reason)
        });
        closer
    }};
}
pub(crate) use closer;

/// Encodes a control-stream message into a frame kind and payload.
pub(crate) type Encoder<T> = fn(&T) -> Result<(FrameKind, Vec<u8>), CodecError>;

/// How long a node waits, when it ends a run, for its last frames to reach the peers.
pub(crate) const LINGER: Duration = Duration::from_secs(2);

/// The runtime of a node's network shell: one worker thread, timers and I/O. (One thread:
/// a worker reads the network thread's CPU time from a task spawned on it.)
pub(crate) fn runtime() -> Result<tokio::runtime::Runtime, std::io::Error> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("grainflow-net")
        .enable_all()
        .build()
}

/// Heartbeat interval for a failure timeout: a quarter of it, so that a few lost beats are
/// tolerated, but at least 10 ms.
pub(crate) fn heartbeat_for(failure_timeout: Duration) -> Duration {
    (failure_timeout / 4).max(Duration::from_millis(10))
}

/// What a failed connection or stream operation tells about the peer, in words.
pub(crate) fn describe(err: &NetError) -> String {
    match err.peer_close() {
        Some((code, reason)) => format!("connection closed by the peer ({code:?}): {reason}"),
        None => match err {
            // Read and write errors say only "connection lost": say how.
            NetError::Read(_) | NetError::Write(_) => match err.connection_lost() {
                Some(how) => format!("{err} ({how})"),
                None => err.to_string(),
            },
            _ => err.to_string(),
        },
    }
}

/// Whether a failure is the peer's orderly goodbye.
pub(crate) fn closed_orderly(err: &NetError) -> bool {
    matches!(err.peer_close(), Some((CloseCode::Done, _)))
}

/// Writes the messages of `rx` to a control stream, a copy of `beat` after every
/// `heartbeat()` of silence, until `rx` closes (then finishes the stream) or the stream
/// fails. While `frozen()` holds, it sends nothing at all (fault injection: a hung node).
pub(crate) async fn control_writer<T: Clone>(
    mut writer: FrameWriter,
    mut rx: UnboundedReceiver<T>,
    encode: Encoder<T>,
    beat: T,
    heartbeat: impl Fn() -> Duration,
    frozen: impl Fn() -> bool,
) -> Result<(), String> {
    loop {
        let next = tokio::select! {
            next = rx.recv() => next,
            () = tokio::time::sleep(heartbeat()) => Some(beat.clone()),
        };
        if frozen() {
            std::future::pending::<()>().await;
        }
        let Some(message) = next else {
            // Every sender is gone: nothing more to say.
            return writer.finish().map_err(|e| e.to_string());
        };
        let (kind, payload) = encode(&message).map_err(|e| e.to_string())?;
        writer
            .send(kind, &payload)
            .await
            .map_err(|e| describe(&e))?;
    }
}

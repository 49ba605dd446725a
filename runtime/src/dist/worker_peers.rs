//! A worker's links with its peer workers, on the network thread: per peer, a writer that
//! sends the batcher's halo frames (awaiting flow control) and a reader that hands incoming
//! halo frames to the current segment's scheduler. Malformed input closes that connection
//! and fails the run; it never panics. A link lives for the whole run, across segments.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, PoisonError};
use std::time::Instant;

use tokio::sync::mpsc::Receiver;

use crate::net::{CloseCode, FrameKind, FrameReader, FrameWriter, FramedStream, LinkStats};

use super::error::DistError;
use super::halo::FramePieces;
use super::protocol::Failure;
use super::shell::{closed_orderly, describe, Closer};
use super::wire::parse_halo;
use super::worker_shell::WorkerNet;

/// Reads a link's path figures (see [`crate::net::link_stats`]).
pub(crate) type LinkProbe = Arc<dyn Fn() -> LinkStats + Send + Sync>;

/// Starts the writer and reader of an established link with `peer`.
pub(crate) fn link_peer(
    net: &Arc<WorkerNet>,
    peer: u32,
    frames: Receiver<FramePieces>,
    stream: FramedStream,
    close: Closer,
    probe: LinkProbe,
) {
    net.closers
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .push(close.clone());
    let (writer, reader) = stream.into_split();
    tokio::spawn(peer_writer(writer, frames, net.clone(), peer, probe));
    tokio::spawn(peer_reader(reader, net.clone(), peer, close));
}

/// Sends the frames of `frames` to `peer` until the queue closes (the run is over).
async fn peer_writer(
    mut writer: FrameWriter,
    mut frames: Receiver<FramePieces>,
    net: Arc<WorkerNet>,
    peer: u32,
    probe: LinkProbe,
) {
    while let Some(pieces) = frames.recv().await {
        if net.is_frozen() {
            std::future::pending::<()>().await;
        }
        let began = Instant::now();
        if let Err(err) = writer.send_pieces(FrameKind::Halo, pieces).await {
            if !closed_orderly(&err) {
                net.fail_peer(peer, describe(&err)).await;
            }
            return;
        }
        add_nanos(&net.nanos, began);
    }
    // The batcher is gone: this worker's run is over, nothing more goes to this peer.
    let _ = writer.finish();
    log_link(net.node(), peer, &probe());
}

/// Logs the figures of the link from `node` to `peer` at the end of a run, with a warning
/// when more than 1 % of its datagrams were lost: each loss stalls the halo it carried for a
/// round trip or more, and on a LAN the usual cause is a UDP receive buffer too small for
/// a step's burst.
fn log_link(node: u32, peer: u32, s: &LinkStats) {
    let rtt_us = s.rtt.as_micros() as u64;
    tracing::info!(
        worker = node,
        peer,
        rtt_us,
        sent = s.sent_packets,
        lost = s.lost_packets,
        congestion_events = s.congestion_events,
        cwnd = s.cwnd,
        mtu = s.mtu,
        "halo link"
    );
    if s.lost_packets * 100 > s.sent_packets {
        tracing::warn!(
            worker = node,
            peer,
            "{} of {} datagrams to worker {peer} were lost; if the network is not \
             congested, raise the UDP receive buffers (net.core.rmem_max)",
            s.lost_packets,
            s.sent_packets
        );
    }
}

/// Delivers the halo frames of `peer` to the current sink until the link ends.
async fn peer_reader(mut reader: FrameReader, net: Arc<WorkerNet>, peer: u32, close: Closer) {
    loop {
        let frame = match reader.recv().await {
            Ok(Some(frame)) => frame,
            // The peer's run is over.
            Ok(None) => return,
            Err(err) => {
                if !closed_orderly(&err) {
                    net.fail_peer(peer, describe(&err)).await;
                }
                return;
            }
        };
        let began = Instant::now();
        let delivered = if frame.kind != FrameKind::Halo {
            Err(format!("a {:?} frame on a halo stream", frame.kind))
        } else {
            match (parse_halo(&frame.payload), net.sink()) {
                (Err(err), _) => Err(format!("malformed halo frame: {err}")),
                (Ok(_), None) => Err("halo frame before the run started".to_string()),
                (Ok((step, entries)), Some(sink)) => sink.deliver(peer, step, &entries),
            }
        };
        add_nanos(&net.nanos, began);
        if let Err(detail) = delivered {
            let detail = format!(
                "worker {} refused data from worker {peer}: {detail}",
                net.node()
            );
            close(CloseCode::Malformed, &detail);
            let err = DistError::Protocol {
                peer: format!("worker {peer}"),
                detail: detail.clone(),
            };
            return net.fail(err, Some(Failure::Protocol { peer, detail }));
        }
    }
}

/// Adds the time since `since` to `total`, in nanoseconds.
pub(crate) fn add_nanos(total: &AtomicU64, since: Instant) {
    let spent = u64::try_from(since.elapsed().as_nanos()).unwrap_or(u64::MAX);
    total.fetch_add(spent, Ordering::Relaxed);
}

//! A worker's network shell: its connection to the coordinator and to its peer workers.
//!
//! Runs on the worker's network thread. Tasks:
//! - the coordinator's control stream: a writer (messages from the driver, heartbeats) and a
//!   reader that hands the job, actors, epochs and migrants to the driver, applies
//!   horizons, dials the higher-id peers it was not linked to yet on each `Start`, and
//!   declares the coordinator lost after `failure_timeout` of silence;
//! - an accept loop for the lower-id peers, which connect to this worker (one QUIC
//!   connection per worker pair, mutual TLS, handshake with the scene hash and their id);
//! - per peer, a writer and a reader of halo frames (see `worker_peers`).
//!
//! The halo sink (the current segment's scheduler) is swapped by the driver at each segment
//! boundary; connections to peers stay up for the whole run, and new ones are made when a
//! new placement links this worker to a peer for the first time.
//!
//! Any failure goes through [`WorkerNet::fail`]: the first one halts compute, is reported to
//! the coordinator when this worker is the one that noticed it, and wakes the driver.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex, PoisonError};
use std::time::Duration;

use tokio::sync::mpsc::{Receiver, UnboundedSender};
use tokio::sync::Notify;

use crate::net::handshake::{HandshakeError, HANDSHAKE_TIMEOUT};
use crate::net::{CloseCode, FrameReader};

use super::error::DistError;
use super::halo::{FramePieces, HaloSink};
use super::protocol::{
    decode_to_worker, Assignment, EpochTable, Failure, Migrant, ToCoordinator, ToWorker,
};
use super::shell::{closed_orderly, describe, Closer};
use super::worker_peers::{link_peer, LinkProbe};

/// What the network thread tells the worker's driver.
#[derive(Debug)]
pub(crate) enum NetEvent {
    /// The worker's share of the run.
    Assigned(Assignment),
    /// The job description.
    Job(Vec<u8>),
    /// One packed actor.
    Actor(Vec<u8>),
    /// Every worker is ready: run (the next segment).
    Start,
    /// The location table of the next segment.
    Epoch(EpochTable),
    /// An actor that comes to this worker.
    Migrant(Migrant),
    /// The run is over everywhere.
    Finish,
    /// The run failed (first failure only).
    Failed(DistError),
}

/// Opens the connection to a peer (id, address) and links it, from the accept side's
/// point of view the one with the lower id.
pub(crate) type Dialer = Arc<dyn Fn(u32, SocketAddr, Receiver<FramePieces>) + Send + Sync>;

/// The state the shell's tasks share.
pub(crate) struct WorkerNet {
    /// The run's scene hash ([`crate::net::ANY_SCENE`] until the coordinator's is known,
    /// if this worker was started without the scene).
    scene_hash: Mutex<[u8; 32]>,
    events: mpsc::Sender<NetEvent>,
    /// Messages to the coordinator, in order.
    pub(crate) ctl: UnboundedSender<ToCoordinator>,
    node: AtomicU32,
    heartbeat_ms: AtomicU64,
    timeout_ms: AtomicU64,
    /// Where halo frames go, once the driver has set up its (current segment's) scheduler.
    sink: Mutex<Option<Arc<dyn HaloSink>>>,
    /// The latest horizon from the coordinator (applied to each new sink).
    horizon: AtomicU64,
    /// Frame queues of peers not yet linked.
    peers: Mutex<HashMap<u32, Receiver<FramePieces>>>,
    listen: Mutex<Vec<SocketAddr>>,
    failed: AtomicBool,
    /// Set once `Finish` arrived: connections ending from now on are expected.
    pub(crate) finishing: AtomicBool,
    /// Fault injection: send nothing any more.
    pub(crate) frozen: AtomicBool,
    /// Woken when the coordinator says `Stop`.
    pub(crate) stopped: Notify,
    /// Woken when the coordinator says `Finish`.
    finished: Notify,
    /// Every connection, to close them at the end.
    pub(crate) closers: Mutex<Vec<Closer>>,
    /// Nanoseconds spent writing and decoding halo frames.
    pub(crate) nanos: AtomicU64,
}

/// How long a worker waits for the coordinator's `Finish` when a peer link ends without
/// the peer's orderly goodbye, before it calls that a failure (see [`WorkerNet::fail_peer`]).
const PEER_LOSS_GRACE: Duration = Duration::from_millis(500);

fn millis(d: Duration) -> u64 {
    u64::try_from(d.as_millis()).unwrap_or(u64::MAX)
}

impl WorkerNet {
    /// Shell state for a run on `scene_hash`.
    pub(crate) fn new(
        scene_hash: [u8; 32],
        events: mpsc::Sender<NetEvent>,
        ctl: UnboundedSender<ToCoordinator>,
    ) -> Self {
        Self {
            scene_hash: Mutex::new(scene_hash),
            events,
            ctl,
            node: AtomicU32::new(super::protocol::UNASSIGNED_NODE),
            heartbeat_ms: AtomicU64::new(1_000),
            timeout_ms: AtomicU64::new(millis(HANDSHAKE_TIMEOUT)),
            sink: Mutex::new(None),
            horizon: AtomicU64::new(0),
            peers: Mutex::new(HashMap::new()),
            listen: Mutex::new(Vec::new()),
            failed: AtomicBool::new(false),
            finishing: AtomicBool::new(false),
            frozen: AtomicBool::new(false),
            stopped: Notify::new(),
            finished: Notify::new(),
            closers: Mutex::new(Vec::new()),
            nanos: AtomicU64::new(0),
        }
    }

    /// The run's scene hash, as this worker knows it.
    pub(crate) fn scene_hash(&self) -> [u8; 32] {
        *self
            .scene_hash
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// This worker's id (the coordinator's placeholder before `Welcome`).
    pub(crate) fn node(&self) -> u32 {
        self.node.load(Ordering::Relaxed)
    }

    /// Interval between heartbeats to the coordinator.
    pub(crate) fn heartbeat(&self) -> Duration {
        Duration::from_millis(self.heartbeat_ms.load(Ordering::Relaxed))
    }

    /// Silence after which the coordinator is presumed lost.
    pub(crate) fn failure_timeout(&self) -> Duration {
        Duration::from_millis(self.timeout_ms.load(Ordering::Relaxed))
    }

    /// Whether sending is suspended (fault injection).
    pub(crate) fn is_frozen(&self) -> bool {
        self.frozen.load(Ordering::Relaxed)
    }

    fn finishing(&self) -> bool {
        self.finishing.load(Ordering::Relaxed)
    }

    /// The current halo sink, if one is installed.
    pub(crate) fn sink(&self) -> Option<Arc<dyn HaloSink>> {
        self.sink
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// The latest horizon the coordinator allowed.
    pub(crate) fn horizon(&self) -> u64 {
        self.horizon.load(Ordering::SeqCst)
    }

    /// Replaces the halo sink (a new segment) and applies the latest horizon to it; halts
    /// it at once if the run already failed.
    fn install(&self, sink: Arc<dyn HaloSink>) {
        sink.advance_horizon(self.horizon());
        *self.sink.lock().unwrap_or_else(PoisonError::into_inner) = Some(sink);
        if self.failed.load(Ordering::SeqCst) {
            self.halt();
        }
    }

    /// Registers the frame queues of the peers, before any of them may connect.
    pub(crate) fn set_peers(&self, peers: Vec<(u32, Receiver<FramePieces>)>) {
        let mut map = self.peers.lock().unwrap_or_else(PoisonError::into_inner);
        map.extend(peers);
    }

    /// Takes the frame queue of `peer` (once: a second connection is refused).
    pub(crate) fn take_peer(&self, peer: u32) -> Option<Receiver<FramePieces>> {
        let mut map = self.peers.lock().unwrap_or_else(PoisonError::into_inner);
        map.remove(&peer)
    }

    /// Records the first failure: halts compute, reports `report` to the coordinator if
    /// given, and hands `err` to the driver. Later failures (and any after `Finish`) are
    /// only logged.
    pub(crate) fn fail(&self, err: DistError, report: Option<Failure>) {
        if !self.first_failure() {
            tracing::debug!("later failure ignored: {err}");
            return;
        }
        match &err {
            // The failure is elsewhere (the coordinator logs it); this worker only obeys.
            DistError::Stopped { .. } => {
                tracing::warn!(worker = self.node(), "{err}")
            }
            _ => tracing::error!(worker = self.node(), "run failed: {err}"),
        }
        if let Some(failure) = report {
            let _ = self.ctl.send(ToCoordinator::Failed(failure));
        }
        let _ = self.events.send(NetEvent::Failed(err));
    }

    /// Reports a failure the driver found (an actor's) to the coordinator, unless a
    /// failure was already recorded.
    pub(crate) fn report(&self, failure: Failure) {
        if self.first_failure() {
            let _ = self.ctl.send(ToCoordinator::Failed(failure));
        }
    }

    /// Whether this is the run's first failure (then compute is halted); false after
    /// `Finish` too.
    fn first_failure(&self) -> bool {
        if self.finishing() || self.failed.swap(true, Ordering::SeqCst) {
            return false;
        }
        self.halt();
        true
    }

    /// Stops compute, if it was set up.
    fn halt(&self) {
        if let Some(sink) = self.sink() {
            sink.halt();
        }
    }

    /// A peer link failed for a reason other than an orderly close: a failure, unless the
    /// coordinator's `Finish` arrives within [`PEER_LOSS_GRACE`].
    ///
    /// The peer may have ended on its own `Finish`, which travels on another connection
    /// than this worker's, so in no particular order with it; and a close during the link's
    /// handshake (a run of one step may end before its links are up) reaches this side as
    /// a transport error without the peer's close code.
    pub(crate) async fn fail_peer(&self, peer: u32, reason: String) {
        let finished = self.finished.notified();
        tokio::pin!(finished);
        finished.as_mut().enable();
        if !self.finishing() && !self.failed.load(Ordering::SeqCst) {
            let _ = tokio::time::timeout(PEER_LOSS_GRACE, finished).await;
        }
        if self.finishing() {
            tracing::debug!(peer, %reason, "peer link ended as the run finished");
            return;
        }
        let err = DistError::WorkerLost {
            worker: peer,
            step: 0,
            reason: format!("worker {} lost its link: {reason}", self.node()),
        };
        self.fail(err, Some(Failure::PeerLost { peer, reason }));
    }

    /// The coordinator said `Finish`: connections ending from now on are expected.
    fn finish(&self) {
        self.finishing.store(true, Ordering::SeqCst);
        self.finished.notify_waiters();
        self.tell(NetEvent::Finish);
    }

    /// Sends an event to the driver.
    fn tell(&self, event: NetEvent) {
        let _ = self.events.send(event);
    }
}

/// Reads the coordinator's control stream until it ends or fails.
pub(crate) async fn coordinator_reader(
    mut reader: FrameReader,
    net: Arc<WorkerNet>,
    coordinator: Closer,
    dial: Dialer,
) {
    loop {
        let timeout = net.failure_timeout();
        let lost = |reason: String| DistError::CoordinatorLost { reason };
        let frame = match tokio::time::timeout(timeout, reader.recv()).await {
            Err(_) => {
                let reason = format!("silent for {:.1} s", timeout.as_secs_f64());
                return net.fail(lost(reason), None);
            }
            Ok(Err(err)) => return net.fail(lost(describe(&err)), None),
            Ok(Ok(None)) => return net.fail(lost("it ended the control stream".into()), None),
            Ok(Ok(Some(frame))) => frame,
        };
        let message = match decode_to_worker(&frame) {
            Ok(message) => message,
            Err(err) => {
                let detail = format!("worker {}: {err}", net.node());
                coordinator(CloseCode::Malformed, &detail);
                let peer = "the coordinator".to_string();
                return net.fail(DistError::Protocol { peer, detail }, None);
            }
        };
        match message {
            ToWorker::Welcome {
                node,
                heartbeat,
                failure_timeout,
            } => {
                net.node.store(node, Ordering::Relaxed);
                net.heartbeat_ms.store(millis(heartbeat), Ordering::Relaxed);
                net.timeout_ms
                    .store(millis(failure_timeout).max(1), Ordering::Relaxed);
            }
            ToWorker::Assign(assignment) => {
                *net.listen.lock().unwrap_or_else(PoisonError::into_inner) =
                    assignment.listen.clone();
                net.horizon.fetch_max(assignment.horizon, Ordering::SeqCst);
                net.tell(NetEvent::Assigned(assignment));
            }
            ToWorker::Job(job) => net.tell(NetEvent::Job(job)),
            ToWorker::Actor(actor) => net.tell(NetEvent::Actor(actor)),
            ToWorker::Epoch(table) => net.tell(NetEvent::Epoch(table)),
            ToWorker::Migrant(migrant) => net.tell(NetEvent::Migrant(migrant)),
            ToWorker::Start => {
                net.tell(NetEvent::Start);
                let me = net.node();
                let listen = net
                    .listen
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .clone();
                for (peer, addr) in listen.iter().enumerate().skip(me as usize + 1) {
                    let peer = peer as u32;
                    if let Some(frames) = net.take_peer(peer) {
                        dial(peer, *addr, frames);
                    }
                }
            }
            ToWorker::Horizon(horizon) => {
                net.horizon.fetch_max(horizon, Ordering::SeqCst);
                if let Some(sink) = net.sink() {
                    sink.advance_horizon(horizon);
                }
            }
            ToWorker::Stop { reason } => {
                net.stopped.notify_one();
                net.fail(DistError::Stopped { reason }, None);
            }
            ToWorker::Finish => {
                net.finish();
                return;
            }
            ToWorker::Heartbeat => {}
        }
    }
}

/// What the driver asks of the network thread.
pub(crate) enum ShellCmd {
    /// A segment's scheduler is set up: deliver halos to `sink` from now on, accept and
    /// dial `peers` (those not linked before), then tell the coordinator `report` (`Ready`
    /// or `Installed`).
    Install {
        /// Where halo frames go.
        sink: Arc<dyn HaloSink>,
        /// The frame queue of every peer worker this worker was not linked to yet.
        peers: Vec<(u32, Receiver<FramePieces>)>,
        /// What to tell the coordinator once installed.
        report: ToCoordinator,
    },
    /// Fault injection: close the endpoint at once, as a crash would.
    Crash,
    /// Fault injection: send nothing more (heartbeats included), as a hung node would.
    Freeze,
    /// Close every connection and the endpoint, then signal `done`. With `linger`, first
    /// wait (a little) for the coordinator to acknowledge with `Stop`, so that a failure
    /// report just queued reaches it.
    Shutdown {
        /// Wait for the coordinator's `Stop` first.
        linger: bool,
        /// Signalled when done.
        done: mpsc::Sender<()>,
    },
}

/// Where and as whom a worker's shell connects.
pub(crate) struct ShellConfig<'a> {
    /// The coordinator's address.
    pub(crate) join: SocketAddr,
    /// Where to accept peers.
    pub(crate) listen: SocketAddr,
    /// This node's credential.
    pub(crate) credential: &'a crate::net::NodeCredential,
    /// The cluster CA.
    pub(crate) ca: &'a crate::net::CaCertificate,
}

/// Binds the worker's endpoint and starts its shell on `rt`: connects to the coordinator,
/// joins, then serves the control stream, the peers and the driver's commands.
pub(crate) fn spawn_shell(
    rt: &tokio::runtime::Runtime,
    cfg: ShellConfig<'_>,
    net: Arc<WorkerNet>,
    ctl: tokio::sync::mpsc::UnboundedReceiver<ToCoordinator>,
    mut cmds: tokio::sync::mpsc::UnboundedReceiver<ShellCmd>,
) -> Result<(), DistError> {
    use super::protocol::{encode_to_coordinator, UNASSIGNED_NODE};
    use super::shell::{closer, control_writer, LINGER};
    use crate::net::{self as transport, endpoint, Hello, Role};

    let ep = {
        let _runtime = rt.enter();
        transport::bind_server(cfg.listen, cfg.credential, cfg.ca)?
    };
    let listen = ep.local_addr().map_err(|source| {
        DistError::Net(transport::NetError::Bind {
            addr: cfg.listen,
            source,
        })
    })?;
    let join = cfg.join;
    rt.spawn(async move {
        let local = Hello::new(net.scene_hash(), UNASSIGNED_NODE, Role::Worker);
        let conn = match transport::connect(&ep, join, &join.ip().to_string()).await {
            Ok(conn) => conn,
            Err(err) => return net.fail(err.into(), None),
        };
        let (stream, hello) = match transport::client_handshake(&conn, &local).await {
            Ok(done) => done,
            Err(err) => return net.fail(err.into(), None),
        };
        let coordinator = closer!(conn.clone());
        {
            // A worker started without the scene takes the coordinator's; peers then check
            // each other against it.
            let mut known = net
                .scene_hash
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            if *known == crate::net::ANY_SCENE {
                *known = hello.scene_hash;
            }
        }
        if hello.role != Role::Coordinator {
            let detail = format!("node {} at {join} is a {:?}", hello.node_id, hello.role);
            coordinator(CloseCode::Refused, &detail);
            let peer = "the coordinator".into();
            return net.fail(DistError::Protocol { peer, detail }, None);
        }
        net.closers
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push(coordinator.clone());
        let _ = net.ctl.send(ToCoordinator::Join { listen });
        let (writer, reader) = stream.into_split();
        let writing = net.clone();
        tokio::spawn(async move {
            let state = writing.clone();
            let heartbeat = move || state.heartbeat();
            let state = writing.clone();
            let frozen = move || state.is_frozen();
            let beat = ToCoordinator::Heartbeat;
            let wrote = control_writer(writer, ctl, encode_to_coordinator, beat, heartbeat, frozen);
            if let Err(reason) = wrote.await {
                writing.fail(DistError::CoordinatorLost { reason }, None);
            }
        });

        let dial: Dialer = {
            let (ep, net) = (ep.clone(), net.clone());
            Arc::new(move |peer, addr: SocketAddr, frames| {
                let (ep, net) = (ep.clone(), net.clone());
                tokio::spawn(async move {
                    let local = Hello::new(net.scene_hash(), net.node(), Role::Worker);
                    // An error is (whether the peer closed orderly, in words).
                    let failed = |e: transport::NetError| (closed_orderly(&e), describe(&e));
                    let linked = async {
                        let name = addr.ip().to_string();
                        let conn = transport::connect(&ep, addr, &name).await.map_err(failed)?;
                        let (stream, hello) = transport::client_handshake(&conn, &local)
                            .await
                            .map_err(|e| match e {
                                HandshakeError::Net(e) => failed(e),
                                other => (false, other.to_string()),
                            })?;
                        let close = closer!(conn.clone());
                        let probe: LinkProbe = Arc::new(move || transport::link_stats(&conn));
                        if hello.node_id != peer || hello.role != Role::Worker {
                            let why = format!(
                                "node {} ({:?}) answered at {addr}",
                                hello.node_id, hello.role
                            );
                            close(CloseCode::Protocol, &why);
                            return Err((false, why));
                        }
                        Ok((stream, close, probe))
                    };
                    match linked.await {
                        Ok((stream, close, probe)) => {
                            link_peer(&net, peer, frames, stream, close, probe)
                        }
                        // The peer's run ended while the link was being set up (a run of
                        // one step may end before it is up): the whole run is complete,
                        // since a worker ends only on the coordinator's `Finish`.
                        Err((true, reason)) => {
                            tracing::debug!(peer, %reason, "peer finished before the link was up");
                        }
                        Err((false, reason)) => net.fail_peer(peer, reason).await,
                    }
                });
            })
        };
        tokio::spawn(coordinator_reader(reader, net.clone(), coordinator, dial));

        let accepting = {
            let (ep, net) = (ep.clone(), net.clone());
            async move {
                while let Some(incoming) = ep.accept().await {
                    let net = net.clone();
                    tokio::spawn(async move {
                        // A refused TLS handshake or hello is logged by the transport.
                        let Ok(conn) = endpoint::accept(incoming).await else {
                            return;
                        };
                        let me = net.node();
                        let local = Hello::new(net.scene_hash(), me, Role::Worker);
                        let Ok((stream, hello)) = transport::server_handshake(&conn, &local).await
                        else {
                            return;
                        };
                        let close = closer!(conn.clone());
                        let probe: LinkProbe = Arc::new(move || transport::link_stats(&conn));
                        let peer = hello.node_id;
                        let frames = (hello.role == Role::Worker && peer < me)
                            .then(|| net.take_peer(peer))
                            .flatten();
                        match frames {
                            Some(frames) => link_peer(&net, peer, frames, stream, close, probe),
                            None => close(
                                CloseCode::Protocol,
                                &format!("worker {me} expects no connection from node {peer}"),
                            ),
                        }
                    });
                }
            }
        };
        tokio::spawn(accepting);

        while let Some(cmd) = cmds.recv().await {
            match cmd {
                ShellCmd::Install {
                    sink,
                    peers,
                    report,
                } => {
                    net.install(sink);
                    net.set_peers(peers);
                    let _ = net.ctl.send(report);
                }
                ShellCmd::Crash => {
                    ep.close(
                        CloseCode::Internal.to_varint(),
                        b"crashed (fault injection)",
                    );
                    let err = DistError::Shell("crashed by fault injection".into());
                    net.fail(err, None);
                }
                ShellCmd::Freeze => {
                    // Silent from now on; the driver waits for the coordinator's verdict.
                    net.frozen.store(true, Ordering::SeqCst);
                    net.halt();
                }
                ShellCmd::Shutdown { linger, done } => {
                    if linger {
                        let _ = tokio::time::timeout(LINGER, net.stopped.notified()).await;
                    }
                    let orderly = net.finishing.load(Ordering::SeqCst);
                    let (code, reason) = if orderly {
                        (CloseCode::Done, "run complete")
                    } else {
                        (CloseCode::Internal, "run failed")
                    };
                    let closers = std::mem::take(
                        &mut *net.closers.lock().unwrap_or_else(PoisonError::into_inner),
                    );
                    for close in closers {
                        close(code, reason);
                    }
                    ep.close(code.to_varint(), reason.as_bytes());
                    let _ = tokio::time::timeout(LINGER, ep.wait_idle()).await;
                    let _ = done.send(());
                    return;
                }
            }
        }
    });
    Ok(())
}

#[cfg(test)]
mod tests;

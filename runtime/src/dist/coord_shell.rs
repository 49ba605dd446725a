//! The coordinator's network shell: admission, control streams, liveness.
//!
//! Runs on the coordinator's network thread as one *hub* task plus small tasks per
//! connection. The hub admits workers (TLS with the cluster CA, then the handshake, which
//! checks protocol version and scene hash, then a `Join`), numbers them in join order,
//! refuses any beyond the configured count, and, once all have joined, sends each its
//! assignment, the job and its actors. It then relays the driver's commands (`Start`,
//! `Horizon`, epoch tables, migrants, `Stop`, `Finish`) to every worker or to one. Per worker, a writer sends its messages
//! and heartbeats, and a reader turns its frames into [`CoordEvent`]s for the driver,
//! reporting the worker lost when the connection fails or stays silent for the failure
//! timeout. The hub carries no halo traffic.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex, PoisonError};
use std::time::Duration;

use tokio::sync::mpsc::{UnboundedReceiver, UnboundedSender};
use tokio::task::JoinHandle;

use crate::net::{CaCertificate, CloseCode, FrameReader, FramedStream, NodeCredential};

use super::error::{DistError, Refusals};
use super::protocol::{
    decode_to_coordinator, encode_to_worker, Assignment, Failure, FinalReport, Migrant,
    SegmentDone, StepReport, ToCoordinator, ToWorker,
};
use super::shell::{describe, heartbeat_for, Closer, LINGER};

/// What the network thread tells the coordinator's driver.
#[derive(Debug)]
pub(crate) enum CoordEvent {
    /// Worker `worker` joined; its peers reach it at `listen`.
    Joined {
        /// Its id.
        worker: u32,
        /// Its peer address.
        listen: SocketAddr,
    },
    /// The join timeout passed with only `joined` workers.
    JoinTimeout {
        /// How many joined.
        joined: usize,
        /// The connections refused meanwhile.
        refused: Refusals,
    },
    /// A worker set up its actors.
    Ready(u32),
    /// A worker's actors all completed these steps (in order).
    Steps(u32, Vec<StepReport>),
    /// A worker's final report and its actors' final snapshots.
    Final(u32, FinalReport, Vec<Vec<u8>>),
    /// A worker's actors are frozen at the end of a segment.
    SegmentDone(u32, SegmentDone),
    /// A worker sent an actor that leaves it.
    Migrant(u32, Migrant),
    /// A worker sent a copy of one of its frozen actors (a checkpoint).
    Saved(u32, Migrant),
    /// A worker set up the next segment of an epoch.
    Installed(u32, u64),
    /// A worker reported a failure.
    Failed(u32, Failure),
    /// A worker's connection failed or went silent.
    Lost(u32, String),
    /// A worker sent data that breaks the protocol; its connection was closed.
    Malformed(u32, String),
}

/// What the driver asks of the network thread.
#[derive(Debug)]
pub(crate) enum CoordCmd {
    /// Admit workers and hand out this plan.
    Begin(Plan),
    /// Every worker is ready: tell them to run.
    Start,
    /// Steps below this may start.
    Horizon(u64),
    /// Send a message to every worker (an epoch table).
    Broadcast(ToWorker),
    /// Send a message to one worker (a migrant).
    Relay(u32, ToWorker),
    /// Tell every worker to stop with `reason`, close everything, then signal `done`.
    Stop {
        /// Why the run stopped.
        reason: String,
        /// Signalled when done.
        done: mpsc::Sender<()>,
    },
    /// Tell every worker the run is complete, close everything, then signal `done`.
    Finish {
        /// Signalled when done.
        done: mpsc::Sender<()>,
    },
}

/// What the hub hands out once every worker has joined.
#[derive(Debug)]
pub(crate) struct Plan {
    /// The job description.
    pub(crate) job: Vec<u8>,
    /// The actors' messages (`Actor`s, or `Migrant`s of a resumed run), per worker.
    pub(crate) actors: Vec<Vec<ToWorker>>,
    /// Every actor's worker, by ascending id.
    pub(crate) table: Vec<(crate::ActorId, u32)>,
    /// Steps of the run.
    pub(crate) steps: std::ops::Range<u64>,
    /// Initial horizon.
    pub(crate) horizon: u64,
    /// Steps per load-balancing window (0: none).
    pub(crate) segment: u64,
    /// Steps between checkpoints (0: none).
    pub(crate) checkpoint_every: u64,
    /// The actors resume from a checkpoint (they are `Migrant`s).
    pub(crate) resume: bool,
}

/// How the hub admits and watches workers.
pub(crate) struct HubConfig<'a> {
    /// Where to listen.
    pub(crate) listen: SocketAddr,
    /// The coordinator's credential.
    pub(crate) credential: &'a NodeCredential,
    /// The cluster CA.
    pub(crate) ca: &'a CaCertificate,
    /// The run's scene hash.
    pub(crate) scene_hash: [u8; 32],
    /// Workers to admit.
    pub(crate) workers: usize,
    /// How long to wait for them, from `Begin`.
    pub(crate) join_timeout: Duration,
    /// Silence after which a worker is lost.
    pub(crate) failure_timeout: Duration,
}

/// A joined worker, as the hub keeps it.
struct Member {
    tx: UnboundedSender<ToWorker>,
    close: Closer,
    reader: JoinHandle<()>,
    listen: SocketAddr,
}

/// A worker that completed its handshake and said `Join`.
struct Joiner {
    stream: FramedStream,
    close: Closer,
    listen: SocketAddr,
}

/// Binds the coordinator's endpoint and starts the hub on `rt`; returns the bound address.
pub(crate) fn spawn_hub(
    rt: &tokio::runtime::Runtime,
    cfg: HubConfig<'_>,
    events: mpsc::Sender<CoordEvent>,
    mut cmds: UnboundedReceiver<CoordCmd>,
) -> Result<SocketAddr, DistError> {
    use super::protocol::UNASSIGNED_NODE;
    use super::shell::closer;
    use crate::net::handshake::HANDSHAKE_TIMEOUT;
    use crate::net::{self as transport, endpoint, Hello, Role};

    let ep = {
        let _runtime = rt.enter();
        transport::bind_server(cfg.listen, cfg.credential, cfg.ca)?
    };
    let addr = ep.local_addr().map_err(|source| {
        DistError::Net(transport::NetError::Bind {
            addr: cfg.listen,
            source,
        })
    })?;
    let (scene, workers) = (cfg.scene_hash, cfg.workers);
    let (join_timeout, failure_timeout) = (cfg.join_timeout, cfg.failure_timeout);
    rt.spawn(async move {
        let plan = match cmds.recv().await {
            Some(CoordCmd::Begin(plan)) => plan,
            _ => return,
        };
        let (join_tx, mut joins) = tokio::sync::mpsc::unbounded_channel::<Joiner>();
        let admitting = ep.clone();
        let refusals = Arc::new(Mutex::new(Refusals::default()));
        let refused = refusals.clone();
        tokio::spawn(async move {
            while let Some(incoming) = admitting.accept().await {
                let join_tx = join_tx.clone();
                let refusals = refusals.clone();
                tokio::spawn(async move {
                    let from = incoming.remote_address();
                    let refuse = |why: String| {
                        refusals
                            .lock()
                            .unwrap_or_else(PoisonError::into_inner)
                            .record(format!("from {from}: {why}"));
                    };
                    // Refusals (TLS, hello) are logged and answered by the transport, and
                    // counted here for the join-timeout error.
                    let conn = match endpoint::accept(incoming).await {
                        Ok(conn) => conn,
                        // The address is already in `from`.
                        Err(transport::NetError::Connection { source, .. }) => {
                            return refuse(source.to_string())
                        }
                        Err(err) => return refuse(err.to_string()),
                    };
                    let local = Hello::new(scene, UNASSIGNED_NODE, Role::Coordinator);
                    let (mut stream, hello) = match transport::server_handshake(&conn, &local).await
                    {
                        Ok(done) => done,
                        Err(err) => return refuse(err.to_string()),
                    };
                    let close = closer!(conn.clone());
                    if hello.role != Role::Worker {
                        refuse("not a worker".into());
                        return close(CloseCode::Refused, "only workers join a run");
                    }
                    let first = tokio::time::timeout(HANDSHAKE_TIMEOUT, stream.recv()).await;
                    let joined = match first {
                        Ok(Ok(Some(frame))) => decode_to_coordinator(&frame).ok(),
                        _ => None,
                    };
                    let Some(ToCoordinator::Join { mut listen }) = joined else {
                        refuse("no join message".into());
                        return close(CloseCode::Protocol, "expected a join");
                    };
                    if listen.ip().is_unspecified() {
                        listen.set_ip(conn.remote_address().ip());
                    }
                    let _ = join_tx.send(Joiner {
                        stream,
                        close,
                        listen,
                    });
                });
            }
        });

        let finishing = Arc::new(AtomicBool::new(false));
        let mut members: Vec<Member> = Vec::with_capacity(workers);
        let deadline = tokio::time::Instant::now() + join_timeout;
        let mut timed_out = false;
        let mut plan = Some(plan);
        loop {
            let waiting = members.len() < workers && !timed_out;
            tokio::select! {
                Some(joiner) = joins.recv() => {
                    if members.len() >= workers || timed_out {
                        (joiner.close)(CloseCode::Refused, "the run has all its workers");
                        continue;
                    }
                    let worker = members.len() as u32;
                    let member = admit(worker, joiner, &events, &finishing, failure_timeout);
                    let _ = events.send(CoordEvent::Joined { worker, listen: member.listen });
                    members.push(member);
                    if members.len() == workers {
                        if let Some(plan) = plan.take() {
                            hand_out(&members, plan);
                        }
                    }
                }
                () = tokio::time::sleep_until(deadline), if waiting => {
                    timed_out = true;
                    let refused = refused.lock().unwrap_or_else(PoisonError::into_inner).clone();
                    let _ = events.send(CoordEvent::JoinTimeout { joined: members.len(), refused });
                }
                cmd = cmds.recv() => match cmd {
                    Some(CoordCmd::Start) => broadcast(&members, &ToWorker::Start),
                    Some(CoordCmd::Horizon(h)) => broadcast(&members, &ToWorker::Horizon(h)),
                    Some(CoordCmd::Broadcast(message)) => broadcast(&members, &message),
                    Some(CoordCmd::Relay(worker, message)) => {
                        if let Some(member) = members.get(worker as usize) {
                            let _ = member.tx.send(message);
                        }
                    }
                    Some(CoordCmd::Begin(_)) => {}
                    Some(CoordCmd::Stop { reason, done }) => {
                        finishing.store(true, Ordering::SeqCst);
                        broadcast(&members, &ToWorker::Stop { reason });
                        end(members, CloseCode::Internal, "run failed").await;
                        ep.close(CloseCode::Internal.to_varint(), b"run failed");
                        let _ = tokio::time::timeout(LINGER, ep.wait_idle()).await;
                        let _ = done.send(());
                        return;
                    }
                    Some(CoordCmd::Finish { done }) => {
                        finishing.store(true, Ordering::SeqCst);
                        broadcast(&members, &ToWorker::Finish);
                        end(members, CloseCode::Done, "run complete").await;
                        ep.close(CloseCode::Done.to_varint(), b"run complete");
                        let _ = tokio::time::timeout(LINGER, ep.wait_idle()).await;
                        let _ = done.send(());
                        return;
                    }
                    None => {
                        end(members, CloseCode::Internal, "coordinator gone").await;
                        ep.close(CloseCode::Internal.to_varint(), b"coordinator gone");
                        return;
                    }
                },
            }
        }
    });
    Ok(addr)
}

/// Starts the writer and reader of a new member and welcomes it.
fn admit(
    worker: u32,
    joiner: Joiner,
    events: &mpsc::Sender<CoordEvent>,
    finishing: &Arc<AtomicBool>,
    failure_timeout: Duration,
) -> Member {
    use super::shell::control_writer;

    let (writer, reader) = joiner.stream.into_split();
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    let heartbeat = heartbeat_for(failure_timeout);
    let _ = tx.send(ToWorker::Welcome {
        node: worker,
        heartbeat,
        failure_timeout,
    });
    let lost = events.clone();
    let ending = finishing.clone();
    tokio::spawn(async move {
        let beat = ToWorker::Heartbeat;
        let wrote = control_writer(writer, rx, encode_to_worker, beat, || heartbeat, || false);
        if let Err(reason) = wrote.await {
            if !ending.load(Ordering::SeqCst) {
                let _ = lost.send(CoordEvent::Lost(worker, reason));
            }
        }
    });
    let reader = tokio::spawn(worker_reader(
        reader,
        worker,
        events.clone(),
        failure_timeout,
        joiner.close.clone(),
        finishing.clone(),
    ));
    Member {
        tx,
        close: joiner.close,
        reader,
        listen: joiner.listen,
    }
}

/// Sends every member its assignment, the job and its actors.
fn hand_out(members: &[Member], plan: Plan) {
    let listen: Vec<SocketAddr> = members.iter().map(|m| m.listen).collect();
    for ((worker, member), actors) in members.iter().enumerate().zip(plan.actors) {
        let assignment = Assignment {
            node: worker as u32,
            steps: plan.steps.clone(),
            horizon: plan.horizon,
            epoch: 0,
            table: plan.table.clone(),
            listen: listen.clone(),
            actors: actors.len() as u32,
            segment: plan.segment,
            checkpoint_every: plan.checkpoint_every,
            resume: plan.resume,
        };
        let _ = member.tx.send(ToWorker::Assign(assignment));
        let _ = member.tx.send(ToWorker::Job(plan.job.clone()));
        for actor in actors {
            let _ = member.tx.send(actor);
        }
    }
}

fn broadcast(members: &[Member], message: &ToWorker) {
    for member in members {
        let _ = member.tx.send(message.clone());
    }
}

/// Lets the last messages go out (writers finish their streams once their channel
/// closes), waits a little for the workers to hang up, then closes every connection.
async fn end(members: Vec<Member>, code: CloseCode, reason: &str) {
    let mut closers = Vec::with_capacity(members.len());
    let mut readers = Vec::with_capacity(members.len());
    for member in members {
        drop(member.tx);
        closers.push(member.close);
        readers.push(member.reader);
    }
    let _ = tokio::time::timeout(LINGER, async {
        for reader in readers {
            let _ = reader.await;
        }
    })
    .await;
    for close in closers {
        close(code, reason);
    }
}

/// Turns one worker's frames into events until its connection ends.
async fn worker_reader(
    mut reader: FrameReader,
    worker: u32,
    events: mpsc::Sender<CoordEvent>,
    failure_timeout: Duration,
    close: Closer,
    finishing: Arc<AtomicBool>,
) {
    let ending = || finishing.load(Ordering::SeqCst);
    let mut last: Option<(FinalReport, Vec<Vec<u8>>)> = None;
    loop {
        let frame = match tokio::time::timeout(failure_timeout, reader.recv()).await {
            Ok(Ok(Some(frame))) => frame,
            Ok(Ok(None)) if ending() => return,
            Ok(Err(_)) if ending() => return,
            Ok(Ok(None)) => {
                let _ = events.send(CoordEvent::Lost(
                    worker,
                    "it ended its control stream".into(),
                ));
                return;
            }
            Ok(Err(err)) => {
                let _ = events.send(CoordEvent::Lost(worker, describe(&err)));
                return;
            }
            Err(_) if ending() => return,
            Err(_) => {
                let silent = format!("silent for {:.1} s", failure_timeout.as_secs_f64());
                let _ = events.send(CoordEvent::Lost(worker, silent));
                return;
            }
        };
        let message = match decode_to_coordinator(&frame) {
            Ok(message) => message,
            Err(err) => {
                let detail = err.to_string();
                close(CloseCode::Malformed, &detail);
                let _ = events.send(CoordEvent::Malformed(worker, detail));
                return;
            }
        };
        let event = match message {
            ToCoordinator::Heartbeat => continue,
            ToCoordinator::Ready => CoordEvent::Ready(worker),
            // One event per message, not per step: each event wakes the driver.
            ToCoordinator::Steps(reports) => CoordEvent::Steps(worker, reports),
            ToCoordinator::Failed(failure) => CoordEvent::Failed(worker, failure),
            ToCoordinator::SegmentDone(done) => CoordEvent::SegmentDone(worker, done),
            ToCoordinator::Migrant(migrant) => CoordEvent::Migrant(worker, migrant),
            ToCoordinator::Saved(copy) => CoordEvent::Saved(worker, copy),
            ToCoordinator::Installed(epoch) => CoordEvent::Installed(worker, epoch),
            ToCoordinator::Final(report) if last.is_none() => {
                if report.actors > 0 {
                    last = Some((report, Vec::new()));
                    continue;
                }
                CoordEvent::Final(worker, report, Vec::new())
            }
            ToCoordinator::Actor(bytes) if last.is_some() => {
                let Some((report, mut actors)) = last.take() else {
                    continue;
                };
                actors.push(bytes);
                if actors.len() < report.actors as usize {
                    last = Some((report, actors));
                    continue;
                }
                CoordEvent::Final(worker, report, actors)
            }
            other => {
                let detail = format!("unexpected message {}", kind_of(&other));
                close(CloseCode::Protocol, &detail);
                let _ = events.send(CoordEvent::Malformed(worker, detail));
                return;
            }
        };
        if events.send(event).is_err() {
            return;
        }
    }
}

/// The name of a message's variant, for error messages.
fn kind_of(message: &ToCoordinator) -> &'static str {
    match message {
        ToCoordinator::Join { .. } => "Join",
        ToCoordinator::Ready => "Ready",
        ToCoordinator::Steps(_) => "Steps",
        ToCoordinator::Final(_) => "Final",
        ToCoordinator::Actor(_) => "Actor",
        ToCoordinator::SegmentDone(_) => "SegmentDone",
        ToCoordinator::Migrant(_) => "Migrant",
        ToCoordinator::Saved(_) => "Saved",
        ToCoordinator::Installed(_) => "Installed",
        ToCoordinator::Failed(_) => "Failed",
        ToCoordinator::Heartbeat => "Heartbeat",
    }
}

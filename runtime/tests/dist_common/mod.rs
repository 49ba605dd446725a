//! Shared fixtures for the `dist_*` tests: a toy actor (a 2-D grid of cells diffusing an
//! `f64`, with uneven per-cell work and optional faults) whose message crosses the network
//! through `WireMessage`, and an in-process cluster: a coordinator and workers as threads,
//! each with its own endpoint and credential from an ephemeral CA, on 127.0.0.1.
#![allow(dead_code)] // Each test file uses a different part of this module.

use std::net::{Ipv4Addr, SocketAddr};
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

use grainflow_runtime::dist::{
    connect_worker, CoordFault, Coordinator, CoordinatorConfig, DistError, DistOutcome, Fault,
    Rebalance, Start, WireError, WireMessage, WorkerConfig,
};
use grainflow_runtime::exec::{Frozen, LocalExecutor};
use grainflow_runtime::net::{ClusterCa, NodeCredential};
use grainflow_runtime::{Actor, ActorId, Inbox, Outbox, StepOutput};
use serde::{Deserialize, Serialize};

/// Scene hash of the fixtures' run.
pub const SCENE: [u8; 32] = [0x5c; 32];
/// The job every worker receives.
pub const JOB: &[u8] = b"toy diffusion job";
/// Diffusion coefficient of the stencil.
pub const ALPHA: f64 = 0.2;

/// A failure injected into one cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum CellFault {
    /// `step` returns an error at this step.
    Error(u64),
    /// `step` panics at this step.
    Panic(u64),
    /// `step` ends the run at this step (`StepOutput::finished`).
    EndAt(u64),
}

/// The error of a cell.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cell {0} diverged at step {1}")]
pub struct Diverged(pub ActorId, pub u64);

/// One cell of the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub id: ActorId,
    pub neighbours: Vec<ActorId>,
    pub value: f64,
    /// Busy-loop iterations per step, to vary timings between cells.
    pub work: u32,
    pub fault: Option<CellFault>,
    pub steps_done: u64,
    /// Inbox anomalies seen (wrong step tag, wrong sender order).
    pub anomalies: u64,
    /// Sum of every value received, to make the state depend on every message.
    pub received: f64,
}

/// The message: the step it is for and the sender's value, plus a few derived values so
/// that messages have some length.
#[derive(Debug, Clone, PartialEq)]
pub struct Halo {
    pub step: u64,
    pub values: Vec<f64>,
}

impl WireMessage for Halo {
    fn encode(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.step.to_le_bytes());
        out.extend_from_slice(&(self.values.len() as u32).to_le_bytes());
        for v in &self.values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }

    fn decode(bytes: &[u8]) -> Result<Self, WireError> {
        let short = |needed| WireError::Truncated {
            offset: 0,
            needed,
            available: bytes.len(),
        };
        let (head, rest) = bytes.split_at_checked(12).ok_or(short(12))?;
        let step = u64::from_le_bytes(head[..8].try_into().map_err(|_| short(8))?);
        let n = u32::from_le_bytes(head[8..12].try_into().map_err(|_| short(12))?) as usize;
        if rest.len() != n.saturating_mul(8) {
            return Err(WireError::Invalid(format!(
                "{n} values announced, {} bytes follow",
                rest.len()
            )));
        }
        let values = rest
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect();
        Ok(Self { step, values })
    }
}

/// Report: the step, and the cell's value after it.
pub type Report = (u64, f64);

/// Id of the cell at `(x, y)`: sparse and not starting at 0, to catch index/id mix-ups.
pub fn gid(w: usize, x: usize, y: usize) -> ActorId {
    u32::try_from((y * w + x) * 3 + 1).expect("small grid")
}

/// Whether a cell reports at a step.
pub fn reports_at(id: ActorId, step: u64) -> bool {
    (u64::from(id) + step) % 3 == 0
}

/// A `w × h` grid of cells, in reverse id order (executors must sort).
pub fn grid(w: usize, h: usize) -> Vec<Cell> {
    let mut cells = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let mut neighbours = Vec::new();
            if y > 0 {
                neighbours.push(gid(w, x, y - 1));
            }
            if x > 0 {
                neighbours.push(gid(w, x - 1, y));
            }
            if x + 1 < w {
                neighbours.push(gid(w, x + 1, y));
            }
            if y + 1 < h {
                neighbours.push(gid(w, x, y + 1));
            }
            let value = ((x as f64) * 1.7 + (y as f64) * 0.37).sin() * 10.0 + (x * y) as f64 * 0.01;
            cells.push(Cell {
                id: gid(w, x, y),
                neighbours,
                value,
                work: ((x * 7 + y * 3) % 5) as u32 * 3_000,
                fault: None,
                steps_done: 0,
                anomalies: 0,
                received: 0.0,
            });
        }
    }
    cells.reverse();
    cells
}

fn spin(n: u32) -> u64 {
    let mut x = 0u64;
    for k in 0..n {
        x = std::hint::black_box(
            x.wrapping_mul(6364136223846793005)
                .wrapping_add(u64::from(k)),
        );
    }
    x
}

impl Cell {
    fn send(&self, step: u64) -> Outbox<Halo> {
        let values = vec![self.value, self.value * 0.5, -self.value, self.received];
        self.neighbours
            .iter()
            .map(|&n| {
                (
                    n,
                    Halo {
                        step,
                        values: values.clone(),
                    },
                )
            })
            .collect()
    }
}

impl Actor for Cell {
    type Message = Halo;
    type Report = Report;
    type Error = Diverged;

    fn id(&self) -> ActorId {
        self.id
    }

    fn neighbours(&self) -> &[ActorId] {
        &self.neighbours
    }

    fn start(&mut self) -> Result<Outbox<Halo>, Diverged> {
        Ok(self.send(self.steps_done))
    }

    fn step(
        &mut self,
        step: u64,
        inbox: Inbox<Halo>,
    ) -> Result<StepOutput<Halo, Report>, Diverged> {
        let senders: Vec<ActorId> = inbox.iter().map(|(id, _)| *id).collect();
        if senders != self.neighbours {
            self.anomalies += 1;
        }
        let mut acc = 0.0;
        for (_, m) in &inbox {
            if m.step != step || m.values.len() != 4 {
                self.anomalies += 1;
            }
            acc += m.values[0] - self.value;
            self.received += m.values[1] + m.values[3] * 1e-3;
        }
        self.value += ALPHA * acc;
        std::hint::black_box(spin(self.work));
        match self.fault {
            Some(CellFault::Error(s)) if s == step => return Err(Diverged(self.id, step)),
            Some(CellFault::Panic(s)) if s == step => {
                panic!("boom in cell {} at step {step}", self.id)
            }
            _ => {}
        }
        self.steps_done += 1;
        let report = reports_at(self.id, step).then_some((step, self.value));
        let mut out = StepOutput::new(self.send(step + 1), report);
        out.finished = self.fault == Some(CellFault::EndAt(step));
        Ok(out)
    }

    fn load(&self) -> f64 {
        f64::from(self.work)
    }
}

/// `127.0.0.1:0`.
pub fn loopback() -> SocketAddr {
    SocketAddr::from((Ipv4Addr::LOCALHOST, 0))
}

/// Per-step sums of the reports, added in the order handed over.
pub fn sum(reports: &[(ActorId, Report)]) -> f64 {
    reports.iter().fold(0.0, |acc, (_, (_, v))| acc + v)
}

/// The reference: the same cells through the local executor (4 threads).
pub fn local_reference(cells: Vec<Cell>, steps: std::ops::Range<u64>) -> (Vec<Cell>, Vec<f64>) {
    let mut sums = Vec::new();
    let out = LocalExecutor::new(4)
        .run(cells, steps, |_, reports: Vec<(ActorId, Report)>| {
            sums.push(sum(&reports));
            Ok(())
        })
        .expect("healthy local run");
    (out.actors, sums)
}

/// One reducer call: the step, the reporting ids in the order given, their sum.
pub type Reduced = (u64, Vec<ActorId>, f64);

/// How a test cluster runs.
pub struct Setup {
    pub workers: usize,
    pub threads: usize,
    pub placement: Vec<u32>,
    pub steps: std::ops::Range<u64>,
    pub failure_timeout: Duration,
    /// Faults, by worker id.
    pub faults: Vec<(u32, Fault)>,
    /// Steps per segment (0: one segment).
    pub segment: u64,
    /// The rebalance callback at segment boundaries.
    pub rebalance: Option<Rebalance>,
    /// Misbehaviours of the coordinator.
    pub coord_faults: Vec<CoordFault>,
    /// Steps between checkpoints (0: none).
    pub checkpoint_every: u64,
    /// Cells frozen at `steps.start` to resume from, instead of the fresh ones given.
    pub resume: Option<Vec<Frozen<Cell>>>,
}

impl Setup {
    /// `workers` workers of `threads` threads each, with `placement`, over `steps`.
    pub fn new(workers: usize, threads: usize, placement: Vec<u32>, steps: u64) -> Self {
        Self {
            workers,
            threads,
            placement,
            steps: 0..steps,
            failure_timeout: Duration::from_secs(3),
            faults: Vec::new(),
            segment: 0,
            rebalance: None,
            coord_faults: Vec::new(),
            checkpoint_every: 0,
            resume: None,
        }
    }
}

/// What a cluster run gave: the coordinator's result, every reducer call, and each
/// worker thread's result (in completion order, with its id when it got one).
pub struct Ran {
    pub outcome: Result<DistOutcome<Cell>, DistError>,
    pub reduced: Vec<Reduced>,
    pub workers: Vec<Result<u32, String>>,
    pub elapsed: Duration,
    /// What the checkpoint callback was given: the step and the frozen cells.
    pub checkpoints: Vec<(u64, Vec<Frozen<Cell>>)>,
    /// For each checkpoint, how many steps the reducer had reduced when it came.
    pub reduced_before_checkpoints: Vec<usize>,
}

/// A credential for `name` from `ca`.
pub fn credential(ca: &ClusterCa, name: &str) -> NodeCredential {
    ca.issue_ephemeral(name).expect("credential")
}

/// A coordinator config for `setup`, listening on 127.0.0.1:0.
pub fn coordinator_config(ca: &ClusterCa, setup: &Setup) -> CoordinatorConfig {
    CoordinatorConfig {
        listen: loopback(),
        workers: setup.workers,
        placement: setup.placement.clone(),
        steps: setup.steps.clone(),
        job: JOB.to_vec(),
        scene_hash: SCENE,
        credential: credential(ca, "coordinator"),
        ca: ca.certificate().clone(),
        join_timeout: Duration::from_secs(20),
        failure_timeout: setup.failure_timeout,
        segment: 0,
        checkpoint_every: 0,
        rebalance: None,
    }
}

/// A worker config joining `join`.
pub fn worker_config(ca: &ClusterCa, join: SocketAddr, threads: usize, k: usize) -> WorkerConfig {
    WorkerConfig {
        join,
        listen: loopback(),
        threads,
        credential: credential(ca, &format!("worker-{k}")),
        ca: ca.certificate().clone(),
        scene_hash: SCENE,
        slowdown: 1.0,
    }
}

/// Starts a worker thread; it sends its result (its id, or the error) on `done`.
pub fn spawn_worker(
    cfg: WorkerConfig,
    faults: Vec<(u32, Fault)>,
    done: mpsc::Sender<Result<u32, String>>,
) {
    thread::spawn(move || {
        let result = (|| {
            let (mut worker, job) = connect_worker(cfg).map_err(|e| e.to_string())?;
            assert_eq!(job, JOB, "the job arrives intact");
            let node = worker.node();
            for (_, fault) in faults.into_iter().filter(|(w, _)| *w == node) {
                worker.inject_fault(fault);
            }
            worker
                .run::<Cell>()
                .map_err(|e| format!("worker {node}: {e}"))?;
            Ok(node)
        })();
        let _ = done.send(result);
    });
}

/// Runs `cells` on a cluster as `setup` says, bounded to 60 s.
pub fn run_cluster(cells: Vec<Cell>, mut setup: Setup) -> Ran {
    within_timeout(move || {
        let ca = ClusterCa::ephemeral().expect("ca");
        let began = std::time::Instant::now();
        let mut cfg = coordinator_config(&ca, &setup);
        cfg.segment = setup.segment;
        cfg.rebalance = setup.rebalance.take();
        cfg.checkpoint_every = setup.checkpoint_every;
        let mut coordinator = Coordinator::bind(cfg).expect("bind");
        for fault in std::mem::take(&mut setup.coord_faults) {
            coordinator.inject_fault(fault);
        }
        let join = coordinator.local_addr();
        let (done, results) = mpsc::channel();
        for k in 0..setup.workers {
            let cfg = worker_config(&ca, join, setup.threads, k);
            spawn_worker(cfg, setup.faults.clone(), done.clone());
        }
        drop(done);
        let mut reduced = Vec::new();
        let mut checkpoints = Vec::new();
        let mut reduced_before_checkpoints = Vec::new();
        let reductions = std::cell::Cell::new(0usize);
        let mut save = |at, frozen| {
            checkpoints.push((at, frozen));
            reduced_before_checkpoints.push(reductions.get());
        };
        let start = match setup.resume.take() {
            Some(frozen) => Start::Resume(frozen),
            None => Start::Fresh(cells),
        };
        let reduce = |step, reports: Vec<(ActorId, Report)>| {
            reductions.set(reductions.get() + 1);
            let ids = reports.iter().map(|(id, _)| *id).collect();
            reduced.push((step, ids, sum(&reports)));
            Ok(())
        };
        let outcome = coordinator.run_from(start, reduce, Some(&mut save));
        let elapsed = began.elapsed();
        let workers = (0..setup.workers)
            .map(|_| {
                results
                    .recv_timeout(Duration::from_secs(20))
                    .unwrap_or_else(|_| Err("worker thread did not end within 20 s".into()))
            })
            .collect();
        Ran {
            outcome,
            reduced,
            workers,
            elapsed,
            checkpoints,
            reduced_before_checkpoints,
        }
    })
}

/// Runs `f` on its own thread and waits at most 60 s for it.
pub fn within_timeout<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(Duration::from_secs(60)) {
        Ok(v) => v,
        Err(mpsc::RecvTimeoutError::Timeout) => panic!("the run hung: no result within 60 s"),
        Err(mpsc::RecvTimeoutError::Disconnected) => panic!("the run panicked"),
    }
}

/// A deterministic pseudo-random generator (splitmix64).
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// Each cell's id and state bits.
pub fn bits(cells: &[Cell]) -> Vec<(ActorId, u64, u64, u64)> {
    cells
        .iter()
        .map(|c| (c.id, c.value.to_bits(), c.received.to_bits(), c.steps_done))
        .collect()
}

/// Runs a `w × h` grid on `setup` over `0..steps` and checks it against an uncut local
/// run, bit for bit (final states, every step reduced once in order, every reducer output).
pub fn assert_same_as_local(w: usize, h: usize, setup: Setup, steps: u64, what: &str) -> Ran {
    let (want_cells, want_sums) = local_reference(grid(w, h), 0..steps);
    let ran = run_cluster(grid(w, h), setup);
    let outcome = match &ran.outcome {
        Ok(outcome) => outcome,
        Err(err) => panic!("{what}: the run failed: {err}; workers: {:?}", ran.workers),
    };
    assert_eq!(
        bits(&outcome.actors),
        bits(&want_cells),
        "{what}: final states differ"
    );
    assert_eq!(outcome.actors, want_cells, "{what}: final states differ");
    assert!(
        outcome.actors.iter().all(|c| c.anomalies == 0),
        "{what}: inbox anomalies"
    );
    let steps_reduced: Vec<u64> = ran.reduced.iter().map(|(s, _, _)| *s).collect();
    assert_eq!(steps_reduced, (0..steps).collect::<Vec<_>>(), "{what}");
    let sums: Vec<u64> = ran.reduced.iter().map(|(_, _, s)| s.to_bits()).collect();
    let want: Vec<u64> = want_sums.iter().map(|s| s.to_bits()).collect();
    assert_eq!(sums, want, "{what}: reduced sums differ");
    for result in &ran.workers {
        assert!(result.is_ok(), "{what}: a worker failed: {result:?}");
    }
    ran
}

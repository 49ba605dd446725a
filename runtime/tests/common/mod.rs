//! A toy actor for executor tests: a cell of a 2-D grid diffusing an `f64` value to its four
//! neighbours, with optional injected faults and probes that record scheduling facts.
#![allow(dead_code)] // Each test file uses a different part of this module.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::thread;
use std::time::Duration;

use grainflow_runtime::{Actor, ActorId, Inbox, Outbox, StepOutput};
use serde::{Deserialize, Serialize};

/// Diffusion coefficient of the stencil.
pub const ALPHA: f64 = 0.2;

/// A failure injected into one cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Fault {
    /// `step` returns an error at this step.
    Error(u64),
    /// `step` panics at this step.
    Panic(u64),
    /// `step` at this step omits the message to its first neighbour.
    Missing(u64),
    /// `step` at this step adds a message to a non-neighbour.
    Stray(u64),
    /// `step` at this step sends twice to its first neighbour.
    Duplicate(u64),
    /// `step` at this step ends the run (`StepOutput::finished`).
    EndAt(u64),
    /// `start` omits the message to its first neighbour.
    StartMissing,
    /// `start` returns an error.
    StartError,
}

/// The error of a cell (or of a test reducer, with id `u32::MAX`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cell {0} diverged at step {1}")]
pub struct Diverged(pub ActorId, pub u64);

/// Scheduling facts shared by all cells of a run (not part of the state).
#[derive(Debug)]
pub struct Probe {
    /// Steps completed by each cell, indexed by id.
    pub completed: Vec<AtomicU64>,
    /// The first step the test reducer has not reduced yet.
    pub reduced_next: AtomicU64,
}

/// Probes compare by identity (they are not part of a cell's state).
impl PartialEq for Probe {
    fn eq(&self, other: &Self) -> bool {
        std::ptr::eq(self, other)
    }
}

impl Probe {
    pub fn new(max_id: ActorId, first_step: u64) -> Arc<Self> {
        Arc::new(Self {
            completed: (0..=max_id).map(|_| AtomicU64::new(0)).collect(),
            reduced_next: AtomicU64::new(first_step),
        })
    }
}

/// One cell of the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub id: ActorId,
    pub neighbours: Vec<ActorId>,
    pub value: f64,
    /// Busy-loop iterations per step, to vary timings between cells.
    pub work: u32,
    /// Microseconds slept at every step (time off the CPU inside the actor).
    pub nap_us: u64,
    pub fault: Option<Fault>,
    /// How often `start` ran.
    pub starts: u32,
    /// Steps completed.
    pub steps_done: u64,
    /// Inbox anomalies seen (wrong step tag, wrong sender order).
    pub anomalies: u64,
    /// Largest |steps completed by a neighbour - steps completed by self| seen at step start.
    pub max_gap: u64,
    /// Largest `step - reduced_next` seen at step start (how far ahead of the reducer).
    pub max_reducer_lead: u64,
    #[serde(skip)]
    pub probe: Option<Arc<Probe>>,
}

/// Message: the step it is for and the sender's value.
pub type Msg = (u64, f64);
/// Report: the step, and the cell's value after it.
pub type Report = (u64, f64);

/// Id of the cell at `(x, y)`: sparse and not starting at 0, to catch index/id mix-ups.
pub fn gid(w: usize, x: usize, y: usize) -> ActorId {
    u32::try_from((y * w + x) * 3 + 1).expect("small grid")
}

/// Initial value of cell `(x, y)`.
pub fn initial(x: usize, y: usize) -> f64 {
    ((x as f64) * 1.7 + (y as f64) * 0.37).sin() * 10.0 + (x * y) as f64 * 0.01
}

/// Whether a cell reports at a step.
pub fn reports_at(id: ActorId, step: u64) -> bool {
    (u64::from(id) + step) % 3 == 0
}

/// The neighbour ids of `(x, y)`, ascending.
pub fn grid_neighbours(w: usize, h: usize, x: usize, y: usize) -> Vec<ActorId> {
    let mut n = Vec::new();
    if y > 0 {
        n.push(gid(w, x, y - 1));
    }
    if x > 0 {
        n.push(gid(w, x - 1, y));
    }
    if x + 1 < w {
        n.push(gid(w, x + 1, y));
    }
    if y + 1 < h {
        n.push(gid(w, x, y + 1));
    }
    n
}

/// A `w × h` grid of cells, in reverse id order (the executor must sort).
pub fn grid(w: usize, h: usize) -> Vec<Cell> {
    let mut cells = Vec::new();
    for y in 0..h {
        for x in 0..w {
            cells.push(Cell {
                id: gid(w, x, y),
                neighbours: grid_neighbours(w, h, x, y),
                value: initial(x, y),
                work: ((x * 7 + y * 3) % 5) as u32 * 2_000,
                nap_us: 0,
                fault: None,
                starts: 0,
                steps_done: 0,
                anomalies: 0,
                max_gap: 0,
                max_reducer_lead: 0,
                probe: None,
            });
        }
    }
    cells.reverse();
    cells
}

/// The same diffusion computed sequentially: returns values (row-major) after `steps` steps
/// and, per step, the sum of the values the reporting cells report, added in id order.
pub fn reference(w: usize, h: usize, steps: u64) -> (Vec<f64>, Vec<f64>) {
    let mut v: Vec<f64> = (0..h)
        .flat_map(|y| (0..w).map(move |x| initial(x, y)))
        .collect();
    let mut sums = Vec::new();
    for step in 0..steps {
        let old = v.clone();
        let mut sum = 0.0;
        for y in 0..h {
            for x in 0..w {
                let me = old[y * w + x];
                let mut acc = 0.0;
                for nb in grid_neighbours(w, h, x, y) {
                    let k = ((nb - 1) / 3) as usize;
                    acc += old[k] - me;
                }
                v[y * w + x] = me + ALPHA * acc;
                if reports_at(gid(w, x, y), step) {
                    sum += v[y * w + x];
                }
            }
        }
        sums.push(sum);
    }
    (v, sums)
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
    fn send(&self, step: u64) -> Outbox<Msg> {
        self.neighbours
            .iter()
            .map(|&n| (n, (step, self.value)))
            .collect()
    }

    fn observe(&mut self, step: u64) {
        let Some(probe) = &self.probe else { return };
        let mine = self.steps_done;
        for &n in &self.neighbours {
            let theirs = probe.completed[n as usize].load(Ordering::SeqCst);
            self.max_gap = self.max_gap.max(theirs.abs_diff(mine));
        }
        let reduced = probe.reduced_next.load(Ordering::SeqCst);
        self.max_reducer_lead = self.max_reducer_lead.max(step.saturating_sub(reduced));
    }
}

impl Actor for Cell {
    type Message = Msg;
    type Report = Report;
    type Error = Diverged;

    fn id(&self) -> ActorId {
        self.id
    }

    fn neighbours(&self) -> &[ActorId] {
        &self.neighbours
    }

    fn start(&mut self) -> Result<Outbox<Msg>, Diverged> {
        self.starts += 1;
        // `start` produces messages for the step after those completed so far; tests that
        // resume start from `steps_done`.
        let mut out = self.send(self.steps_done);
        match self.fault {
            Some(Fault::StartError) => return Err(Diverged(self.id, self.steps_done)),
            Some(Fault::StartMissing) => {
                out.remove(0);
            }
            _ => {}
        }
        Ok(out)
    }

    fn step(&mut self, step: u64, inbox: Inbox<Msg>) -> Result<StepOutput<Msg, Report>, Diverged> {
        self.observe(step);
        let senders: Vec<ActorId> = inbox.iter().map(|(id, _)| *id).collect();
        if senders != self.neighbours {
            self.anomalies += 1;
        }
        let mut acc = 0.0;
        for (_, (tag, v)) in &inbox {
            if *tag != step {
                self.anomalies += 1;
            }
            acc += v - self.value;
        }
        self.value += ALPHA * acc;
        std::hint::black_box(spin(self.work));
        if self.nap_us > 0 {
            std::thread::sleep(std::time::Duration::from_micros(self.nap_us));
        }
        match self.fault {
            Some(Fault::Error(s)) if s == step => return Err(Diverged(self.id, step)),
            Some(Fault::Panic(s)) if s == step => panic!("boom in cell {} at step {step}", self.id),
            _ => {}
        }
        self.steps_done += 1;
        if let Some(probe) = &self.probe {
            probe.completed[self.id as usize].store(self.steps_done, Ordering::SeqCst);
        }
        let mut outbox = self.send(step + 1);
        match self.fault {
            Some(Fault::Missing(s)) if s == step => {
                outbox.remove(0);
            }
            Some(Fault::Stray(s)) if s == step => outbox.push((9_999, (step + 1, 0.0))),
            Some(Fault::Duplicate(s)) if s == step => {
                let first = outbox[0];
                outbox.push(first);
            }
            _ => {}
        }
        let report = reports_at(self.id, step).then_some((step, self.value));
        let mut out = StepOutput::new(outbox, report);
        out.finished = self.fault == Some(Fault::EndAt(step));
        Ok(out)
    }

    fn load(&self) -> f64 {
        f64::from(self.work)
    }
}

/// Runs `f` on its own thread and waits at most 60 s for it: a hung run fails the test
/// instead of hanging it.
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

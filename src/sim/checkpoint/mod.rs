//! Checkpoints: a run that writes its whole state every `output.checkpoint_every` steps, and
//! a run that resumes from such a file after a crash, a kill or a full disk.
//!
//! The in-process executor runs in segments that end at every checkpoint step. At the end
//! of a segment every block is frozen between two steps with the halo messages its
//! neighbours sent it for the next one ([`grainflow_runtime::exec::Frozen`]), the reducer has
//! reduced every earlier step, and both go to the checkpoint file ([`file`]); the blocks then
//! go on from where they were frozen. Freezing and resuming are bitwise neutral, so a run
//! with checkpoints, and a run resumed from one, end in the state of a run that went straight
//! through, and write the same statistics and VTK series.
//!
//! A finished run keeps the checkpoint of its last step (taken before that step, which
//! only completes the velocities): the state frozen at a step does not depend on where the
//! run was to end, so a run of the same scene with more `time.steps` resumes from it and
//! writes the files of a run that went straight to the new end.

mod file;

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use grainflow_runtime::exec::{Frozen, LocalExecutor, SegmentEnd};

use crate::block::Block;
use crate::physics::ContactLaw;
use crate::scene::{InitialParticles, Scene};

use super::reducer::Reducer;
use super::{exec_error, SimError, Timing};

pub(crate) use file::Header;
pub use file::{CheckpointError, FILE_NAME, VERSION};

/// What a run did with checkpoints, for its summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CheckpointLog {
    /// The time step the run resumed from, if it did.
    pub resumed_from: Option<u64>,
    /// Checkpoints written.
    pub written: u64,
    /// The time step of the last one written.
    pub last_step: Option<u64>,
    /// The size of the last one (bytes).
    pub bytes: u64,
    /// Time spent writing them (not in the run's stepping time).
    pub writing: Duration,
    /// Where they go.
    pub path: Option<PathBuf>,
    /// The last checkpoint that could not be written, and why.
    pub failed: Option<String>,
    /// The run finished and kept the checkpoint of its last step, from which a run with
    /// more `time.steps` continues it.
    pub kept: bool,
}

/// The SHA-256 that identifies what a run computes: the scene (given without its particles)
/// and its initial `particles`, leaving out what does not change the results (the scene
/// file's path, the output directory, the thread count, the checkpoint interval), so a run
/// may resume from another directory, with other threads or another interval; and leaving
/// out the duration (`time.steps`, `time.end`) but with adaptive steps, so that a run may
/// be continued past the end it was first given, and the output intervals, whose defaults
/// follow the duration (a resumed run keeps those of its checkpoint's run). The particles
/// are hashed as they are encoded, without a copy.
pub(crate) fn scene_identity(
    scene: &Scene,
    particles: &InitialParticles,
) -> Result<[u8; 32], SimError> {
    let mut s = scene.clone();
    s.source = PathBuf::new();
    s.output.dir = PathBuf::new();
    s.output.checkpoint_every = 0;
    s.run.threads = 0;
    if !is_adaptive(scene) {
        s.time.steps = None;
        s.time.end = None;
    }
    s.output.vtk_every = None;
    s.output.stats_every = None;
    let mut sink = file::Hashing::new(std::io::sink());
    let config = bincode::config::standard();
    let hashed = bincode::serde::encode_into_std_write(&s, &mut sink, config)
        .and_then(|_| bincode::serde::encode_into_std_write(particles, &mut sink, config));
    hashed.map_err(|e| SimError::Exec(format!("hashing the scene for checkpoints: {e}")))?;
    Ok(sink.finish().1)
}

/// Whether the scene's time steps are adaptive (its blocks plan their steps to its end).
fn is_adaptive(scene: &Scene) -> bool {
    matches!(scene.time.dt, crate::scene::TimeStepSpec::Adaptive { .. })
}

/// Before a fresh run of `scene` into an output directory: a checkpoint of an interrupted
/// run of this scene there, or one this build cannot read (another format version: it may
/// be an interrupted run's), is refused to be overwritten, with the way to continue it; a
/// finished run's, or one of another scene, is removed, since the run rewrites the
/// statistics and the series it would continue.
pub(crate) fn before_fresh_run(
    path: &Path,
    scene: &Scene,
    identity: [u8; 32],
) -> Result<(), SimError> {
    if !path.exists() {
        return Ok(());
    }
    match file::read_header(path) {
        Ok(header) if header.scene == identity && !header.finished() => {
            let extend = if is_adaptive(scene) {
                String::new()
            } else {
                format!(" (with any time.steps from {} on)", header.time_steps)
            };
            return Err(CheckpointError::Unfinished {
                path: path.to_path_buf(),
                step: header.time_steps,
                extend,
            }
            .into());
        }
        Err(e @ CheckpointError::Version { .. }) => return Err(e.into()),
        _ => {}
    }
    remove(path)
}

/// Removes the checkpoint at `path`, if any.
pub(crate) fn remove(path: &Path) -> Result<(), SimError> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(CheckpointError::Io {
            path: path.to_path_buf(),
            source: e,
        }
        .into()),
        _ => Ok(()),
    }
}

/// The decomposition of the checkpoint at `path`, if it is one (a damaged or missing file
/// is reported when the run loads it).
pub(crate) fn blocks_of(path: &Path) -> Option<[u32; 3]> {
    file::read_header(path).ok().map(|h| h.blocks)
}

/// Blocks frozen between two steps, as a checkpoint holds them.
pub(crate) type FrozenBlocks<L> = Vec<Frozen<Block<L>>>;

/// Where a run's blocks start from: built from the scene, or frozen at the run's first
/// step by a checkpoint (the runtime's type, which the distributed executor takes too).
pub(crate) type Start<L> = grainflow_runtime::exec::Start<Block<L>>;

/// Reads the checkpoint at `path` for a run of the scene `identity` with the law `model`
/// whose last actor step is `last_step` (at or past the checkpoint's; `substeps` actor
/// steps a time step; with adaptive steps, the budget's end). The blocks are made to end
/// there.
pub(crate) fn load<L: ContactLaw>(
    path: &Path,
    scene: &Scene,
    identity: [u8; 32],
    model: &str,
    last_step: u64,
    substeps: u64,
) -> Result<(Header, FrozenBlocks<L>), SimError> {
    let steps = last_step / substeps.max(1);
    let (header, mut frozen): (Header, FrozenBlocks<L>) = file::read(path, |h| {
        if h.model != model {
            return Err(CheckpointError::OtherRun {
                path: path.to_path_buf(),
                detail: format!("contact law {}, this scene's is {model}", h.model),
            });
        }
        if h.scene != identity {
            let detail = if is_adaptive(scene) {
                "its scene, particles or overrides differ from this run's; with adaptive time steps, time.end counts too: such a run cannot be continued to another end"
            } else {
                "its scene, particles or overrides differ from this run's (time.steps and time.end may differ)"
            };
            return Err(CheckpointError::OtherRun {
                path: path.to_path_buf(),
                detail: detail.into(),
            });
        }
        if h.time_steps > steps {
            return Err(CheckpointError::PastEnd {
                path: path.to_path_buf(),
                step: h.time_steps,
                steps,
            });
        }
        Ok(())
    })?;
    for f in &mut frozen {
        f.actor.set_last_step(last_step);
    }
    Ok((header, frozen))
}

/// How a run writes checkpoints.
pub(crate) struct Checkpoints {
    /// The file (`None`: the run writes none, as with `--no-output`).
    pub(crate) path: Option<PathBuf>,
    /// Actor steps between checkpoints (0: none).
    pub(crate) every: u64,
    /// Actor steps per time step.
    pub(crate) substeps: u64,
    /// The run's time steps (with adaptive steps, the budget's).
    pub(crate) run_steps: u64,
    /// The run's identity ([`scene_identity`]).
    pub(crate) identity: [u8; 32],
    /// The contact law's name.
    pub(crate) model: String,
    /// The decomposition.
    pub(crate) blocks: [u32; 3],
    /// What was written so far.
    pub(crate) log: CheckpointLog,
}

impl Checkpoints {
    /// Actor steps between the checkpoints this run writes (0: none, as without output).
    pub(crate) fn interval(&self) -> u64 {
        if self.path.is_some() {
            self.every
        } else {
            0
        }
    }

    /// The first checkpoint step after `at`, the run's last actor step `end - 1` (whose
    /// checkpoint a finished run keeps), or `end`. The rule is the distributed runtime's,
    /// so both cut a run at the same steps.
    fn next_cut(&self, at: u64, end: u64) -> u64 {
        grainflow_runtime::dist::next_checkpoint(at, self.interval(), end)
    }

    /// Writes the checkpoint of `frozen` at actor step `step`, once the statistics written
    /// so far are on disk. A failure is logged and kept for the summary; the run goes on
    /// (the previous checkpoint stays whole) and tries again at the next checkpoint. After
    /// an output error no checkpoint is written: it could not continue the broken files.
    pub(crate) fn write<L: ContactLaw>(
        &mut self,
        step: u64,
        frozen: &[Frozen<Block<L>>],
        r: &mut Reducer,
    ) {
        let Some(path) = &self.path else { return };
        if r.io_error.is_some() {
            return;
        }
        let began = Instant::now();
        if let Err(e) = r.sync_files() {
            r.io_error.get_or_insert(e);
            return;
        }
        let header = Header {
            writer: file::this_writer(),
            scene: self.identity,
            model: self.model.clone(),
            blocks: self.blocks,
            step,
            time_steps: step / self.substeps.max(1),
            run_steps: self.run_steps,
            reducer: r.state(),
        };
        match file::write(path, &header, frozen) {
            Ok(bytes) => {
                self.log.written += 1;
                self.log.last_step = Some(header.time_steps);
                self.log.bytes = bytes;
                self.log.path = Some(path.clone());
                tracing::info!(step = header.time_steps, bytes, "checkpoint written");
            }
            Err(e) => {
                tracing::error!("{e}");
                self.log.failed = Some(format!("at step {}: {e}", header.time_steps));
            }
        }
        self.log.writing += began.elapsed();
    }
}

/// Runs the blocks from `start` through `steps` on the in-process executor, writing a
/// checkpoint at every checkpoint step strictly inside the range. With adaptive steps the
/// blocks end the run themselves, at its end time, in whichever segment holds it.
pub(crate) fn run_local<L: ContactLaw>(
    start: Start<L>,
    steps: Range<u64>,
    threads: usize,
    checkpoints: &mut Checkpoints,
    reducer: &mut Reducer,
) -> Result<(Vec<Block<L>>, Timing), SimError> {
    let exec = LocalExecutor::new(threads);
    let mut timing = Timing::default();
    let mut next = match start {
        Start::Fresh(blocks) if steps.is_empty() => {
            let outcome = exec
                .run(blocks, steps, |s, r| reducer.reduce(s, r))
                .map_err(exec_error)?;
            timing.add(&outcome.stats);
            return Ok((outcome.actors, timing));
        }
        start => start,
    };
    let mut at = steps.start;
    while at < steps.end {
        let end = checkpoints.next_cut(at, steps.end);
        let seg = exec
            .run_segment(next, at..end, |s, r| reducer.reduce(s, r))
            .map_err(exec_error)?;
        let seg = match seg {
            SegmentEnd::Frozen(seg) => seg,
            SegmentEnd::Ended(outcome) => {
                timing.add(&outcome.stats);
                return Ok((outcome.actors, timing));
            }
        };
        timing.add(&seg.stats);
        if end < steps.end {
            checkpoints.write(end, &seg.frozen, reducer);
        }
        (next, at) = (Start::Resume(seg.frozen), end);
    }
    let Start::Resume(frozen) = next else {
        unreachable!("grainflow bug: a run with steps left no segment")
    };
    Ok((frozen.into_iter().map(|f| f.actor).collect(), timing))
}

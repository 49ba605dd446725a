//! The in-process executors a run uses: straight through ([`run_local`]), or cut into
//! frozen segments that are packed and unpacked at each cut ([`run_local_segments`], the
//! executor that tests that freezing loses nothing); and what a run's time went to.

use std::time::Duration;

use grainflow_runtime::exec::{ExecError, ExecStats, LocalExecutor};

use crate::block::{Block, BlockError, BlockReport};
use crate::physics::ContactLaw;

use super::{DistSummary, SimError};

/// Where the time of a run went, whichever executor ran it.
pub(crate) struct Timing {
    pub(crate) wall: Duration,
    pub(crate) compute: Duration,
    pub(crate) idle: Duration,
    /// The compute threads' time off the CPU (`None`: some run did not know it).
    pub(crate) off_cpu: Option<Duration>,
    pub(crate) distributed: Option<DistSummary>,
}

impl Default for Timing {
    /// Nothing accounted yet (the time off the CPU is known until a run does not know it).
    fn default() -> Self {
        Self {
            wall: Duration::ZERO,
            compute: Duration::ZERO,
            idle: Duration::ZERO,
            off_cpu: Some(Duration::ZERO),
            distributed: None,
        }
    }
}

impl Timing {
    /// Adds the time of one in-process run or segment.
    pub(crate) fn add(&mut self, stats: &ExecStats) {
        self.wall += stats.wall;
        self.compute += stats.compute;
        self.idle += stats.idle;
        self.off_cpu = self.off_cpu.zip(stats.off_cpu).map(|(a, b)| a + b);
    }
}

/// The run's error for an executor's.
pub(crate) fn exec_error(e: ExecError<BlockError>) -> SimError {
    match e {
        ExecError::Actor { source, .. } | ExecError::Reducer { source, .. } => {
            SimError::Block(source)
        }
        other => SimError::Exec(other.to_string()),
    }
}

/// Runs the blocks on the in-process executor in segments cut at `cuts`: at each cut every
/// block is frozen with its pending halos, packed to bytes, unpacked and resumed.
pub(crate) fn run_local_segments<L: ContactLaw>(
    blocks: Vec<Block<L>>,
    steps: std::ops::Range<u64>,
    cuts: &[u64],
    threads: usize,
    mut reduce: impl FnMut(u64, Vec<(u32, BlockReport)>) -> Result<(), BlockError>,
) -> Result<(Vec<Block<L>>, Timing), SimError> {
    let exec = LocalExecutor::new(threads);
    let mut bounds: Vec<u64> = cuts
        .iter()
        .copied()
        .filter(|c| steps.contains(c) && *c > steps.start)
        .collect();
    bounds.sort_unstable();
    bounds.dedup();
    bounds.push(steps.end);
    let mut timing = Timing::default();
    let first = exec
        .run_frozen(blocks, steps.start..bounds[0], &mut reduce)
        .map_err(exec_error)?;
    timing.add(&first.stats);
    let mut frozen = first.frozen;
    for w in bounds.windows(2) {
        let bytes = grainflow_runtime::pack(&frozen)
            .map_err(|e| SimError::Exec(format!("packing the blocks at step {}: {e}", w[0])))?;
        drop(frozen);
        let thawed = grainflow_runtime::unpack(&bytes)
            .map_err(|e| SimError::Exec(format!("unpacking the blocks at step {}: {e}", w[0])))?;
        let seg = exec
            .resume(thawed, w[0]..w[1], &mut reduce)
            .map_err(exec_error)?;
        timing.add(&seg.stats);
        frozen = seg.frozen;
    }
    let blocks = frozen.into_iter().map(|f| f.actor).collect();
    Ok((blocks, timing))
}

/// Runs the blocks on the in-process executor.
pub(crate) fn run_local<L: ContactLaw>(
    blocks: Vec<Block<L>>,
    steps: std::ops::Range<u64>,
    threads: usize,
    reduce: impl FnMut(u64, Vec<(u32, BlockReport)>) -> Result<(), BlockError>,
) -> Result<(Vec<Block<L>>, Timing), SimError> {
    let outcome = LocalExecutor::new(threads)
        .run(blocks, steps, reduce)
        .map_err(exec_error)?;
    let mut timing = Timing::default();
    timing.add(&outcome.stats);
    Ok((outcome.actors, timing))
}

//! Recovery of runs on workers: when a run that writes checkpoints loses a worker, the
//! coordinator's side starts it again from its last checkpoint, with new local worker
//! processes (`grainflow run --workers`) or with the workers that rejoin
//! (`grainflow coordinator --max-recoveries`, workers started with `--rejoin`).
//!
//! The determinism contract makes this exact: a run resumed from a checkpoint, on any
//! number of workers, ends bit for bit where the run that lost nothing would have.

use std::path::PathBuf;
use std::time::SystemTime;

use grainflow::scene::Scene;
use grainflow::sim::{self, SimError};
use grainflow_runtime::dist::DistError;

/// The recoveries of one run: whether it may recover, how often, and what happened.
pub(super) struct Recovery {
    /// The checkpoint the run writes.
    checkpoint: PathBuf,
    /// The run writes checkpoints (with output, `output.checkpoint_every > 0`).
    possible: bool,
    /// Recoveries allowed.
    max: u32,
    /// One line per recovery so far.
    log: Vec<String>,
    /// When the command began: only a checkpoint written since is this run's (one left
    /// in the output directory by an earlier run, when this one resumed from another
    /// file, is not).
    began: SystemTime,
}

impl Recovery {
    /// The recoveries of a run of `scene` (`writes_output`: not `--no-output`), at most
    /// `max` of them.
    pub(super) fn new(scene: &Scene, writes_output: bool, max: u32) -> Self {
        Self {
            checkpoint: scene.output.dir.join(sim::checkpoint::FILE_NAME),
            possible: writes_output && scene.output.checkpoint_every > 0,
            max,
            log: Vec::new(),
            began: SystemTime::now(),
        }
    }

    /// Whether this run wrote the checkpoint in its output directory.
    fn wrote_checkpoint(&self) -> bool {
        std::fs::metadata(&self.checkpoint)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t >= self.began)
    }

    /// After an attempt failed with `err`: whether to start again, and if so from where
    /// (`resume` becomes the last checkpoint; before the first one it stays where the
    /// attempt began). Only the loss of a worker is recovered: any other failure (an
    /// actor's error, a protocol violation) would recur or must not be papered over.
    /// `how` says what comes next, for the log ("new worker processes resume").
    pub(super) fn retry(
        &mut self,
        err: &SimError,
        resume: &mut Option<PathBuf>,
        how: &str,
    ) -> bool {
        let SimError::Distributed(DistError::WorkerLost {
            worker,
            step,
            reason,
        }) = err
        else {
            return false;
        };
        if !self.possible || self.log.len() >= self.max as usize {
            return false;
        }
        if self.wrote_checkpoint() {
            *resume = Some(self.checkpoint.clone());
        }
        let from = match resume.as_ref() {
            Some(file) => format!("from {}", file.display()),
            None => "from the start (no checkpoint yet)".to_string(),
        };
        let line = format!("worker {worker} lost at step {step} ({reason}); {how} {from}");
        tracing::warn!("{line}");
        self.log.push(line);
        true
    }

    /// Prints a line per recovery, after the summary.
    pub(super) fn report(&self) {
        for line in &self.log {
            println!("recovered: {line}");
        }
    }

    /// The error a run ends with, after the recoveries so far.
    pub(super) fn failed(&self, err: anyhow::Error) -> anyhow::Error {
        match self.log.len() {
            0 => err,
            n => err.context(format!(
                "after {n} recover{} ({})",
                if n == 1 { "y" } else { "ies" },
                self.log.join("; ")
            )),
        }
    }
}

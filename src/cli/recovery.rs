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
use grainflow::sim::{self, RunSummary, SimError};
use grainflow_runtime::dist::DistError;

use super::run::{load_scene, print_summary, OutputArgs};
use super::SceneArgs;

/// The attempts of one run on workers: whether it may recover, how often, and what
/// happened.
pub(super) struct Recovery<'a> {
    /// The scene as given on the command line (reloaded for each recovery).
    args: &'a SceneArgs,
    /// The output options of the run.
    output: &'a OutputArgs,
    /// What a recovery does, for the log ("new worker processes resume").
    how: &'static str,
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

impl<'a> Recovery<'a> {
    /// The attempts of a run of `scene` (loaded from `args` with `output`), with at most
    /// `max` recoveries, each of which does `how`.
    pub(super) fn new(
        args: &'a SceneArgs,
        output: &'a OutputArgs,
        scene: &Scene,
        max: u32,
        how: &'static str,
    ) -> Self {
        Self {
            args,
            output,
            how,
            checkpoint: scene.output.dir.join(sim::checkpoint::FILE_NAME),
            possible: output.writes_output() && scene.output.checkpoint_every > 0,
            max,
            log: Vec::new(),
            began: SystemTime::now(),
        }
    }

    /// Runs `attempt(scene, resume)` until it succeeds, then prints the summary and the
    /// recoveries and returns what the attempt holds (its worker processes); or until it
    /// fails for good. Each recovery resumes from the last checkpoint and loads the scene
    /// again rather than keep a copy of its particles. What an attempt holds is dropped
    /// before the next one starts.
    pub(super) fn run<T>(
        mut self,
        scene: Scene,
        mut resume: Option<PathBuf>,
        mut attempt: impl FnMut(
            Scene,
            Option<PathBuf>,
        ) -> anyhow::Result<(Result<RunSummary, SimError>, T)>,
    ) -> anyhow::Result<T> {
        let mut first = Some(scene);
        loop {
            let scene = match first.take() {
                Some(scene) => scene,
                None => load_scene(self.args, self.output)?,
            };
            let (result, held) = attempt(scene, resume.clone())?;
            match result {
                Ok(summary) => {
                    print_summary(self.args, &summary);
                    for line in &self.log {
                        println!("recovered: {line}");
                    }
                    return Ok(held);
                }
                Err(e) if self.retry(&e, &mut resume) => drop(held),
                Err(e) => {
                    let err = anyhow::anyhow!("{}: {e}", self.args.scene.display());
                    return Err(self.failed(err));
                }
            }
        }
    }

    /// After an attempt failed with `err`: whether to start again, and if so from where
    /// (`resume` becomes the last checkpoint; before the first one it stays where the
    /// attempt began). Only the loss of a worker is recovered: any other failure (an
    /// actor's error, a protocol violation) would recur or must not be papered over.
    fn retry(&mut self, err: &SimError, resume: &mut Option<PathBuf>) -> bool {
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
        let line = format!(
            "worker {worker} lost at step {step} ({reason}); {} {from}",
            self.how
        );
        tracing::warn!("{line}");
        self.log.push(line);
        true
    }

    /// Whether this run wrote the checkpoint in its output directory.
    fn wrote_checkpoint(&self) -> bool {
        std::fs::metadata(&self.checkpoint)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t >= self.began)
    }

    /// The error a run ends with, after the recoveries so far.
    fn failed(&self, err: anyhow::Error) -> anyhow::Error {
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

//! The run's reducer: runs on the calling thread, off the compute threads' critical path.
//! It combines block statistics in block-id order, writes statistics rows and VTK frames,
//! watches the kinetic energy for divergence and drives the progress bar.

use std::path::{Path, PathBuf};

use glam::DVec3;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::block::{BlockError, BlockReport};
use crate::output::{ColumnNames, SeriesEntry, StatsRow, StatsWriter, VtkSeries};
use crate::scene::Scene;
use crate::walls::WallSpec;

use super::{Plan, RunOptions, SimError};

/// What a checkpoint keeps of the reducer: enough for a resumed run to continue the
/// statistics file and the VTK series where the checkpoint left them, watch the energy
/// against the same budget and report the same figures at the end.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub(crate) struct ReducerState {
    /// Bytes of `stats.csv` at the checkpoint and their SHA-256 (`None`: the run wrote no
    /// statistics file).
    pub(crate) stats: Option<(u64, [u8; 32])>,
    /// The VTK series' name and pieces so far (`None`: the run wrote no series).
    pub(crate) series: Option<(String, Vec<SeriesEntry>)>,
    /// Initial kinetic + potential energy (J).
    pub(crate) energy_budget: f64,
    pub(crate) first_row: Option<StatsRow>,
    pub(crate) last_row: Option<StatsRow>,
    pub(crate) contact_rows: u64,
    pub(crate) peak_overlap_ratio: f64,
}

/// State of the reducer during a run.
#[derive(Debug)]
pub(crate) struct Reducer {
    /// Actor steps per time step (the integrator's substeps).
    pub(crate) substeps: u64,
    pub(crate) stats: Option<StatsWriter>,
    pub(crate) stats_path: PathBuf,
    pub(crate) vtk: Option<VtkSeries>,
    pub(crate) progress: Option<ProgressBar>,
    /// Kinetic energy bound: the run stops above it (J); infinite when unchecked.
    pub(crate) energy_limit: f64,
    /// Energy budget the limit was derived from (J), for the message.
    pub(crate) energy_budget: f64,
    pub(crate) energy_growth: f64,
    pub(crate) last_row: Option<StatsRow>,
    /// Statistics rows with at least one contact, and the largest overlap ratio of any row
    /// (with statistics every step: a contact's duration in steps and its depth).
    pub(crate) contact_rows: u64,
    pub(crate) peak_overlap_ratio: f64,
    pub(crate) first_row: Option<StatsRow>,
    pub(crate) io_error: Option<String>,
    /// The scene's walls, drawn with every frame, and the domain that bounds the drawing.
    walls: Vec<WallSpec>,
    domain: (DVec3, DVec3),
    /// Blocks in the run: the walls' part number in the series.
    block_count: u32,
}

impl Reducer {
    /// Sets up the reducer of a run: statistics file, VTK series, progress bar, energy
    /// watch against `budget` (J; none when `energy_enters`: moving walls or inlets). A run resumed from a
    /// checkpoint (`resumed`: its reducer's state and the time step) continues the files
    /// and figures the checkpoint's run left instead of starting new ones.
    pub(crate) fn for_run(
        scene: &Scene,
        opts: &RunOptions,
        plan: &Plan,
        budget: f64,
        energy_enters: bool,
        resumed: Option<(&ReducerState, u64)>,
    ) -> Result<Reducer, SimError> {
        let energy_limit = if energy_enters || budget <= 0.0 {
            f64::INFINITY
        } else {
            scene.divergence.energy_growth * budget
        };
        let out_dir = &scene.output.dir;
        let stats_path = out_dir.join("stats.csv");
        let io_err = |path: &Path| {
            let path = path.to_path_buf();
            move |source| SimError::Io { path, source }
        };
        let state = resumed.map(|r| r.0);
        fn names(boxes: &[crate::scene::RegionSpec]) -> Vec<&str> {
            boxes.iter().map(|r| r.name.as_str()).collect()
        }
        let (regions, sinks) = (names(&scene.output.regions), names(&scene.sinks));
        let inlets: Vec<&str> = scene.inlets.iter().map(|i| i.name.as_str()).collect();
        let columns = ColumnNames {
            regions: &regions,
            sinks: &sinks,
            inlets: &inlets,
        };
        let (stats, vtk) = if opts.write_output {
            std::fs::create_dir_all(out_dir).map_err(io_err(out_dir))?;
            let stats = match state.and_then(|s| s.stats) {
                Some((len, digest)) => StatsWriter::resume(&stats_path, len, &digest, columns).map_err(|e| SimError::Io {
                    path: stats_path.clone(),
                    source: std::io::Error::new(
                        e.kind(),
                        format!(
                            "cannot continue it ({e}): a resumed run continues the files of the output directory the checkpoint's run wrote (give that directory, or a whole copy of it, as --out)"
                        ),
                    ),
                })?,
                None => StatsWriter::create(&stats_path, columns).map_err(io_err(&stats_path))?,
            };
            let name = scene.source.file_stem().map_or_else(
                || "grainflow".to_string(),
                |s| s.to_string_lossy().into_owned(),
            );
            let vtk = match (resumed, state.and_then(|s| s.series.clone())) {
                // The name of the series being continued, whatever the scene file is called.
                (Some((_, step)), Some((name, entries))) => {
                    VtkSeries::resume(out_dir, &name, entries, step)
                }
                _ => VtkSeries::fresh(out_dir, &name),
            }
            .map_err(io_err(out_dir))?;
            (Some(stats), Some(vtk))
        } else {
            (None, None)
        };
        let progress = opts.progress.then(|| {
            let bar = Reducer::progress_bar(plan.steps);
            if let Some((_, step)) = resumed {
                bar.set_position(step);
            }
            bar
        });
        // A resumed run takes over the figures of the checkpoint's reducer.
        let fresh = ReducerState::default();
        let figures = state.unwrap_or(&fresh);
        Ok(Reducer {
            substeps: crate::block::clock::substeps(scene.time.integrator),
            stats,
            stats_path,
            vtk,
            progress,
            energy_limit,
            energy_budget: budget,
            energy_growth: scene.divergence.energy_growth,
            last_row: figures.last_row.clone(),
            contact_rows: figures.contact_rows,
            peak_overlap_ratio: figures.peak_overlap_ratio,
            first_row: figures.first_row.clone(),
            io_error: None,
            walls: scene.walls.clone(),
            domain: (scene.domain_min, scene.domain_max),
            block_count: plan.blocks.iter().product(),
        })
    }

    pub(crate) fn progress_bar(steps: u64) -> ProgressBar {
        let bar = ProgressBar::new(steps);
        bar.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] step {pos}/{len} {per_sec} eta {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar
    }

    /// The state a checkpoint keeps (every report so far reduced).
    pub(crate) fn state(&self) -> ReducerState {
        ReducerState {
            stats: self.stats.as_ref().map(|w| (w.len(), w.digest())),
            series: self
                .vtk
                .as_ref()
                .map(|v| (v.name().to_string(), v.entries().to_vec())),
            energy_budget: self.energy_budget,
            first_row: self.first_row.clone(),
            last_row: self.last_row.clone(),
            contact_rows: self.contact_rows,
            peak_overlap_ratio: self.peak_overlap_ratio,
        }
    }

    /// Makes the statistics written so far durable, before a checkpoint records them.
    pub(crate) fn sync_files(&mut self) -> Result<(), String> {
        match self.stats.as_mut().map(StatsWriter::sync) {
            Some(Err(e)) => Err(format!("{}: {e}", self.stats_path.display())),
            _ => Ok(()),
        }
    }

    /// Handles the reports of step `step`.
    pub(crate) fn reduce(
        &mut self,
        step: u64,
        reports: Vec<(u32, BlockReport)>,
    ) -> Result<(), BlockError> {
        if let Some(bar) = &self.progress {
            if step % 16 == 0 {
                bar.set_position(step / self.substeps);
            }
        }
        let Some((_, first)) = reports.first() else {
            return Ok(());
        };
        // Every block reports the same time step and time (the clock is global).
        let (step, time) = (first.time_step, first.time);
        if reports.iter().any(|(_, r)| r.stats.is_some()) {
            let row = StatsRow::combine(
                step,
                time,
                reports.iter().filter_map(|(_, r)| r.stats.as_ref()),
            );
            if let Some(w) = self.stats.as_mut() {
                if let Err(e) = w.write(&row) {
                    self.io_error = Some(format!("{}: {e}", self.stats_path.display()));
                    self.stats = None;
                }
            }
            if self.first_row.is_none() {
                self.first_row = Some(row.clone());
            }
            if row.totals.contacts + row.totals.wall_contacts > 0 {
                self.contact_rows += 1;
            }
            self.peak_overlap_ratio = self.peak_overlap_ratio.max(row.totals.max_overlap_ratio);
            if let Some(bar) = &self.progress {
                bar.set_message(format!(
                    "KE {:.3e} J, {} contacts",
                    row.kinetic(),
                    row.totals.contacts
                ));
            }
            let (kinetic, (particle, speed)) = (row.kinetic(), row.totals.fastest);
            self.last_row = Some(row);
            if kinetic > self.energy_limit {
                return Err(BlockError::Diverged {
                    step,
                    particle,
                    detail: format!(
                        "kinetic energy {:.3e} J exceeds {} × the initial energy budget {:.3e} J (fastest particle at {speed:.3e} m/s)",
                        kinetic,
                        self.energy_growth,
                        self.energy_budget
                    ),
                    cause: "energy is being created: the time step is too large for the \
                            contact stiffness (lower time.dt_fraction)"
                        .into(),
                });
            }
        }
        let pieces: Vec<u32> = reports
            .iter()
            .filter_map(|(b, r)| r.wrote_piece.then_some(*b))
            .collect();
        if !pieces.is_empty() {
            if let Some(v) = self.vtk.as_mut() {
                let walls = if self.walls.is_empty() {
                    Ok(())
                } else {
                    v.write_walls(step, time, self.block_count, &self.walls, self.domain)
                };
                if let Err(e) = walls.and_then(|()| v.record_frame(step, time, &pieces)) {
                    self.io_error = Some(format!("VTK output: {e}"));
                    self.vtk = None;
                }
            }
        }
        Ok(())
    }
}

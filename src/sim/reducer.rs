//! The run's reducer: runs on the calling thread, off the compute threads' critical path.
//! It combines block statistics in block-id order, writes statistics rows and VTK frames,
//! watches the kinetic energy for divergence and drives the progress bar.

use std::path::PathBuf;

use indicatif::{ProgressBar, ProgressStyle};

use crate::block::{BlockError, BlockReport};
use crate::output::{StatsRow, StatsWriter, VtkSeries};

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
}

impl Reducer {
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
            let row = StatsRow::combine(step, time, reports.iter().filter_map(|(_, r)| r.stats));
            if let Some(w) = self.stats.as_mut() {
                if let Err(e) = w.write(&row) {
                    self.io_error = Some(format!("{}: {e}", self.stats_path.display()));
                    self.stats = None;
                }
            }
            if self.first_row.is_none() {
                self.first_row = Some(row);
            }
            if row.totals.contacts + row.totals.wall_contacts > 0 {
                self.contact_rows += 1;
            }
            self.peak_overlap_ratio = self.peak_overlap_ratio.max(row.totals.max_overlap_ratio);
            self.last_row = Some(row);
            if let Some(bar) = &self.progress {
                bar.set_message(format!(
                    "KE {:.3e} J, {} contacts",
                    row.kinetic(),
                    row.totals.contacts
                ));
            }
            if row.kinetic() > self.energy_limit {
                let (particle, speed) = row.totals.fastest;
                return Err(BlockError::Diverged {
                    step,
                    particle,
                    detail: format!(
                        "kinetic energy {:.3e} J exceeds {} × the initial energy budget {:.3e} J (fastest particle at {speed:.3e} m/s)",
                        row.kinetic(),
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
                if let Err(e) = v.record_frame(step, time, &pieces) {
                    self.io_error = Some(format!("VTK output: {e}"));
                    self.vtk = None;
                }
            }
        }
        Ok(())
    }
}

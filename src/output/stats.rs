//! Statistics: per-block partial sums combined in block-id order into one CSV row per
//! statistics step; the energies exactly (see [`super::exact_sum`]), so a row has the same
//! bits whatever the decomposition.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::block::BlockStats;

/// One row of `stats.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StatsRow {
    /// Step.
    pub step: u64,
    /// Time (s).
    pub time: f64,
    /// Sums over all blocks.
    pub totals: BlockStats,
}

impl StatsRow {
    /// Combines block partial sums given in ascending block-id order.
    pub fn combine(step: u64, time: f64, parts: impl Iterator<Item = BlockStats>) -> Self {
        let mut t = BlockStats::default();
        for p in parts {
            t.particles += p.particles;
            t.energy.merge(&p.energy);
            t.contacts += p.contacts;
            t.wall_contacts += p.wall_contacts;
            t.max_overlap_ratio = t.max_overlap_ratio.max(p.max_overlap_ratio);
            t.note_speed(p.fastest.0, p.fastest.1);
        }
        t.settle_energies();
        StatsRow {
            step,
            time,
            totals: t,
        }
    }

    /// Total kinetic energy, translational plus rotational (J).
    pub fn kinetic(&self) -> f64 {
        self.totals.ke_translational + self.totals.ke_rotational
    }
}

/// Writer of `stats.csv`, flushed after every row so a crash loses nothing.
#[derive(Debug)]
pub struct StatsWriter {
    out: BufWriter<File>,
}

impl StatsWriter {
    /// Creates `path` and writes the header.
    pub fn create(path: &Path) -> io::Result<Self> {
        let mut out = BufWriter::new(File::create(path)?);
        writeln!(
            out,
            "step,time,particles,ke_translational,ke_rotational,potential,contacts,wall_contacts,max_overlap_ratio"
        )?;
        Ok(StatsWriter { out })
    }

    /// Appends a row.
    pub fn write(&mut self, r: &StatsRow) -> io::Result<()> {
        let t = &r.totals;
        writeln!(
            self.out,
            "{},{},{},{},{},{},{},{},{}",
            r.step,
            r.time,
            t.particles,
            t.ke_translational,
            t.ke_rotational,
            t.potential,
            t.contacts,
            t.wall_contacts,
            t.max_overlap_ratio
        )?;
        self.out.flush()
    }
}

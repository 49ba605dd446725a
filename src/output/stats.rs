//! Statistics: per-block partial sums combined in block-id order into one CSV row per
//! statistics step; the energies exactly (see [`super::exact_sum`]), so a row has the same
//! bits whatever the decomposition.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::block::{BlockStats, RegionSums};

/// One row of `stats.csv`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StatsRow {
    /// Step.
    pub step: u64,
    /// Time (s).
    pub time: f64,
    /// Sums over all blocks.
    pub totals: BlockStats,
}

/// Adds one block's per-box sums to the totals, box by box.
fn merge_sums(totals: &mut Vec<RegionSums>, part: &[RegionSums]) {
    if totals.len() < part.len() {
        totals.resize(part.len(), RegionSums::default());
    }
    for (sum, p) in totals.iter_mut().zip(part) {
        sum.merge(p);
    }
}

impl StatsRow {
    /// Combines block partial sums given in ascending block-id order.
    pub fn combine<'a>(step: u64, time: f64, parts: impl Iterator<Item = &'a BlockStats>) -> Self {
        let mut t = BlockStats::default();
        for p in parts {
            t.particles += p.particles;
            t.energy.merge(&p.energy);
            t.contacts += p.contacts;
            t.wall_contacts += p.wall_contacts;
            t.max_overlap_ratio = t.max_overlap_ratio.max(p.max_overlap_ratio);
            t.note_speed(p.fastest.0, p.fastest.1);
            merge_sums(&mut t.regions, &p.regions);
            merge_sums(&mut t.removed, &p.removed);
            merge_sums(&mut t.inserted, &p.inserted);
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

/// The first line of `stats.csv`, before the columns of the regions (`NAME_count,NAME_mass`
/// each, in the scene's order), then of the sinks (`NAME_removed,NAME_removed_mass`) and of
/// the inlets (`NAME_inserted,NAME_inserted_mass`).
const HEADER: &str = "step,time,particles,ke_translational,ke_rotational,potential,contacts,wall_contacts,max_overlap_ratio";

/// Writer of `stats.csv`, flushed after every row so a crash loses nothing.
pub struct StatsWriter {
    out: BufWriter<File>,
    /// Regions and sinks of the scene (each row writes a pair of columns per region, then
    /// per sink).
    columns: Columns,
    /// Bytes in the file so far (all flushed).
    len: u64,
    /// SHA-256 of those bytes so far (a checkpoint records it, to recognise the file).
    digest: ring::digest::Context,
}

impl std::fmt::Debug for StatsWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StatsWriter")
            .field("len", &self.len)
            .finish()
    }
}

fn sha256() -> ring::digest::Context {
    ring::digest::Context::new(&ring::digest::SHA256)
}

/// How many regions, sinks and inlets the rows of a `stats.csv` have columns for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Columns {
    regions: usize,
    sinks: usize,
    inlets: usize,
}

impl From<ColumnNames<'_>> for Columns {
    fn from(n: ColumnNames<'_>) -> Self {
        Columns {
            regions: n.regions.len(),
            sinks: n.sinks.len(),
            inlets: n.inlets.len(),
        }
    }
}

/// The suffixes of a statistics region's two columns (`NAME_count`, `NAME_mass`).
pub const REGION_COLUMNS: [&str; 2] = ["count", "mass"];
/// The suffixes of a sink's two columns (`NAME_removed`, `NAME_removed_mass`).
pub const SINK_COLUMNS: [&str; 2] = ["removed", "removed_mass"];
/// The suffixes of an inlet's two columns (`NAME_inserted`, `NAME_inserted_mass`).
pub const INLET_COLUMNS: [&str; 2] = ["inserted", "inserted_mass"];

/// The two `stats.csv` columns of the region, sink or inlet `name` (`suffixes`: one of
/// [`REGION_COLUMNS`], [`SINK_COLUMNS`], [`INLET_COLUMNS`]).
pub fn box_columns(name: &str, suffixes: [&str; 2]) -> [String; 2] {
    suffixes.map(|s| format!("{name}_{s}"))
}

/// The names of the regions, sinks and inlets whose columns a `stats.csv` has.
#[derive(Debug, Clone, Copy, Default)]
pub struct ColumnNames<'a> {
    /// Statistics regions.
    pub regions: &'a [&'a str],
    /// Sinks.
    pub sinks: &'a [&'a str],
    /// Inlets.
    pub inlets: &'a [&'a str],
}

impl StatsWriter {
    /// Creates `path` and writes the header, with the columns of the regions, sinks and
    /// inlets named in `names` (in that order).
    pub fn create(path: &Path, names: ColumnNames<'_>) -> io::Result<Self> {
        let mut w = StatsWriter {
            out: BufWriter::new(File::create(path)?),
            columns: names.into(),
            len: 0,
            digest: sha256(),
        };
        let boxes = |names: &[&str], suffixes| {
            let columns: Vec<String> = names
                .iter()
                .flat_map(|n| box_columns(n, suffixes))
                .collect();
            columns
        };
        let columns: String = [
            boxes(names.regions, REGION_COLUMNS),
            boxes(names.sinks, SINK_COLUMNS),
            boxes(names.inlets, INLET_COLUMNS),
        ]
        .concat()
        .iter()
        .map(|c| format!(",{c}"))
        .collect();
        w.line(format_args!("{HEADER}{columns}"))?;
        Ok(w)
    }

    /// Reopens the `path` a run wrote before it was interrupted, cut back to its first
    /// `len` bytes (the rows up to that run's checkpoint), to append the rows that follow.
    /// Fails if the file is shorter than that, or if those bytes are not the ones whose
    /// SHA-256 the checkpoint recorded (`digest`, see [`StatsWriter::digest`]). The scene
    /// is the one that wrote it, whose rows have the columns of `names`.
    pub fn resume(
        path: &Path,
        len: u64,
        digest: &[u8; 32],
        names: ColumnNames<'_>,
    ) -> io::Result<Self> {
        let mut file = OpenOptions::new().read(true).write(true).open(path)?;
        let on_disk = file.metadata()?.len();
        if on_disk < len {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{on_disk} bytes, shorter than the {len} the checkpoint recorded"),
            ));
        }
        let mut hash = sha256();
        let mut left = len;
        let mut buf = vec![0u8; 1 << 16];
        while left > 0 {
            let n = (buf.len() as u64).min(left) as usize;
            io::Read::read_exact(&mut file, &mut buf[..n])?;
            hash.update(&buf[..n]);
            left -= n as u64;
        }
        if hash.clone().finish().as_ref() != digest {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "not the statistics the checkpoint's run wrote (its rows up to the checkpoint differ)",
            ));
        }
        file.set_len(len)?;
        file.seek(SeekFrom::Start(len))?;
        Ok(StatsWriter {
            out: BufWriter::new(file),
            columns: names.into(),
            len,
            digest: hash,
        })
    }

    /// SHA-256 of everything written so far.
    pub fn digest(&self) -> [u8; 32] {
        let mut out = [0u8; 32];
        out.copy_from_slice(self.digest.clone().finish().as_ref());
        out
    }

    /// Makes the rows written so far durable (a checkpoint about to record their length
    /// must not outlive them in a power loss).
    pub fn sync(&mut self) -> io::Result<()> {
        self.out.flush()?;
        self.out.get_ref().sync_data()
    }

    /// Bytes written so far, every one of them flushed to the file.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether nothing was written (never: the header is written on creation).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Writes one line and flushes it.
    fn line(&mut self, args: std::fmt::Arguments<'_>) -> io::Result<()> {
        let text = format!("{args}\n");
        self.out.write_all(text.as_bytes())?;
        self.out.flush()?;
        self.len += text.len() as u64;
        self.digest.update(text.as_bytes());
        Ok(())
    }

    /// Appends a row.
    pub fn write(&mut self, r: &StatsRow) -> io::Result<()> {
        let t = &r.totals;
        let mut regions = String::new();
        let pairs = [
            (&t.regions, self.columns.regions),
            (&t.removed, self.columns.sinks),
            (&t.inserted, self.columns.inlets),
        ];
        for (of, n) in pairs {
            for k in 0..n {
                let sums = of.get(k).copied().unwrap_or_default();
                regions += &format!(",{},{}", sums.count, sums.mass.value());
            }
        }
        self.line(format_args!(
            "{},{},{},{},{},{},{},{},{}{regions}",
            r.step,
            r.time,
            t.particles,
            t.ke_translational,
            t.ke_rotational,
            t.potential,
            t.contacts,
            t.wall_contacts,
            t.max_overlap_ratio
        ))
    }
}

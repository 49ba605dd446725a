//! The coordinator's load-balancing record, as a JSON-lines file.
//!
//! Line 1 is a [`HistoryHeader`] (format name and version, the block grid, the number of
//! workers); every further line is one [`WindowRecord`]: the window's first step and length,
//! what was measured ([`WindowLoad`]), the placement that ran it, the moves applied right
//! after it and the seconds each of those migrations took. `grainflow lb-sim` replays such a
//! file ([`super::replay`]) and `grainflow plot lb` draws it.
//!
//! [`HistoryWriter`] writes one line per call (flush as you like); [`read_history`] and
//! [`parse_history`] check every line (JSON, sizes against the header, workers in range,
//! moves from where the block is, windows in step order) and return an error naming the
//! file and line, never panicking on bad input.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::grid::block_count;
use super::load::WindowLoad;
use super::strategy::Move;

/// The `format` field of the header line.
pub const HISTORY_FORMAT: &str = "grainflow-lb-history";

/// The format version this code writes and reads.
pub const HISTORY_VERSION: u32 = 1;

/// The first line of a history file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryHeader {
    /// Always [`HISTORY_FORMAT`].
    pub format: String,
    /// Format version ([`HISTORY_VERSION`]).
    pub version: u32,
    /// The block grid `[Bx, By, Bz]`.
    pub blocks: [u32; 3],
    /// Number of workers of the run.
    pub workers: u32,
}

impl HistoryHeader {
    /// The header of the current format for a run on `blocks` and `workers`.
    pub fn new(blocks: [u32; 3], workers: u32) -> Self {
        HistoryHeader {
            format: HISTORY_FORMAT.into(),
            version: HISTORY_VERSION,
            blocks,
            workers,
        }
    }

    /// Number of blocks of the grid.
    pub fn block_count(&self) -> usize {
        block_count(self.blocks)
    }
}

/// One window of a run, as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowRecord {
    /// The window's first step.
    pub first_step: u64,
    /// What was measured (its `steps` is the window's length).
    #[serde(flatten)]
    pub load: WindowLoad,
    /// The worker of each block during the window, by block id.
    pub placement: Vec<u32>,
    /// The moves applied at the end of the window.
    pub moves: Vec<Move>,
    /// Measured seconds of each of those migrations, in the order of `moves`.
    pub migration_seconds: Vec<f64>,
}

/// A whole history: the header and the windows in step order.
#[derive(Debug, Clone, PartialEq)]
pub struct History {
    /// The header line.
    pub header: HistoryHeader,
    /// The windows.
    pub windows: Vec<WindowRecord>,
}

impl History {
    /// The step after the last window (the run's length when it started at step 0).
    pub fn end_step(&self) -> u64 {
        self.windows
            .last()
            .map_or(0, |w| w.first_step + w.load.steps)
    }

    /// Mean measured seconds per migration, if any was recorded.
    pub fn mean_migration_seconds(&self) -> Option<f64> {
        let all: Vec<f64> = self
            .windows
            .iter()
            .flat_map(|w| w.migration_seconds.iter().copied())
            .collect();
        (!all.is_empty()).then(|| all.iter().sum::<f64>() / all.len() as f64)
    }
}

/// Why a history file cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum HistoryError {
    /// The file cannot be opened, read or written.
    #[error("{}: {context}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done.
        context: &'static str,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A line is malformed or inconsistent.
    #[error("{}:{line}: {message}", path.display())]
    Line {
        /// The file.
        path: PathBuf,
        /// The line number (1 is the header).
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// Writes a history file one line at a time.
#[derive(Debug)]
pub struct HistoryWriter<W: Write> {
    out: W,
}

impl<W: Write> HistoryWriter<W> {
    /// Writes the header line.
    pub fn new(mut out: W, header: &HistoryHeader) -> std::io::Result<Self> {
        write_line(&mut out, header)?;
        Ok(HistoryWriter { out })
    }

    /// Writes one window's line.
    pub fn window(&mut self, record: &WindowRecord) -> std::io::Result<()> {
        write_line(&mut self.out, record)
    }

    /// Flushes and returns the underlying writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

fn write_line<T: Serialize>(out: &mut impl Write, value: &T) -> std::io::Result<()> {
    serde_json::to_writer(&mut *out, value)?;
    out.write_all(b"\n")
}

/// Writes `history` to the file `path` (created or truncated).
pub fn write_history(path: &Path, history: &History) -> Result<(), HistoryError> {
    let io = |context| {
        move |source| HistoryError::Io {
            path: path.to_path_buf(),
            context,
            source,
        }
    };
    let file = std::fs::File::create(path).map_err(io("cannot create the history file"))?;
    let mut w = HistoryWriter::new(std::io::BufWriter::new(file), &history.header)
        .map_err(io("cannot write the history file"))?;
    for record in &history.windows {
        w.window(record)
            .map_err(io("cannot write the history file"))?;
    }
    w.finish().map_err(io("cannot write the history file"))?;
    Ok(())
}

/// Reads and checks the history file `path`.
pub fn read_history(path: &Path) -> Result<History, HistoryError> {
    let file = std::fs::File::open(path).map_err(|source| HistoryError::Io {
        path: path.to_path_buf(),
        context: "cannot open the history file",
        source,
    })?;
    parse_history(BufReader::new(file), path)
}

/// Reads and checks a history from `input`; `path` names it in errors. Blank lines are
/// skipped.
pub fn parse_history(input: impl BufRead, path: &Path) -> Result<History, HistoryError> {
    let err = |line, message: String| HistoryError::Line {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut header: Option<HistoryHeader> = None;
    let mut windows: Vec<WindowRecord> = Vec::new();
    for (i, text) in input.lines().enumerate() {
        let line = i + 1;
        let text = text.map_err(|source| HistoryError::Io {
            path: path.to_path_buf(),
            context: "cannot read the history file",
            source,
        })?;
        if text.trim().is_empty() {
            continue;
        }
        let Some(h) = &header else {
            let h: HistoryHeader = serde_json::from_str(&text).map_err(|e| {
                err(
                    line,
                    format!("expected the header line ({HISTORY_FORMAT}): {e}"),
                )
            })?;
            check_header(&h).map_err(|m| err(line, m))?;
            header = Some(h);
            continue;
        };
        let r: WindowRecord = serde_json::from_str(&text)
            .map_err(|e| err(line, format!("not a window record: {e}")))?;
        let previous_end = windows.last().map(|w| w.first_step + w.load.steps);
        check_window(h, &r, previous_end).map_err(|m| err(line, m))?;
        windows.push(r);
    }
    let header = header.ok_or_else(|| err(1, "empty file: expected the header line".into()))?;
    Ok(History { header, windows })
}

fn check_header(h: &HistoryHeader) -> Result<(), String> {
    if h.format != HISTORY_FORMAT {
        return Err(format!(
            "format is `{}`, expected `{HISTORY_FORMAT}`",
            h.format
        ));
    }
    if h.version != HISTORY_VERSION {
        return Err(format!(
            "format version {} is not supported (this build reads {HISTORY_VERSION})",
            h.version
        ));
    }
    let n = block_count(h.blocks);
    if n == 0 || n > u32::MAX as usize {
        return Err(format!(
            "blocks {:?}: the grid must have 1 to 2^32 - 1 blocks",
            h.blocks
        ));
    }
    if h.workers == 0 {
        return Err("workers is 0".into());
    }
    Ok(())
}

/// Checks a window against the header and the end step of the previous window.
fn check_window(
    h: &HistoryHeader,
    r: &WindowRecord,
    previous_end: Option<u64>,
) -> Result<(), String> {
    let (n, w) = (h.block_count(), h.workers);
    r.load.validate(n, w as usize)?;
    if r.placement.len() != n {
        return Err(format!(
            "placement has {} entries, expected one per block ({n})",
            r.placement.len()
        ));
    }
    if let Some(b) = r.placement.iter().position(|&x| x >= w) {
        return Err(format!(
            "placement puts block {b} on worker {}, but the run has {w}",
            r.placement[b]
        ));
    }
    if let Some(end) = previous_end {
        if r.first_step < end {
            return Err(format!(
                "window starts at step {}, before the previous one ends ({end})",
                r.first_step
            ));
        }
    }
    if r.migration_seconds.len() != r.moves.len() {
        return Err(format!(
            "{} migration times for {} moves",
            r.migration_seconds.len(),
            r.moves.len()
        ));
    }
    if let Some(t) = r
        .migration_seconds
        .iter()
        .find(|t| !t.is_finite() || **t < 0.0)
    {
        return Err(format!("migration time {t} is not a time"));
    }
    let mut moved = std::collections::HashSet::new();
    for m in &r.moves {
        let b = m.block as usize;
        if b >= n || m.to >= w {
            return Err(format!(
                "move of block {} to worker {}: no such block or worker",
                m.block, m.to
            ));
        }
        if m.from != r.placement[b] || !moved.insert(m.block) {
            return Err(format!(
                "move of block {} from worker {}: the block is on worker {} (or moves twice)",
                m.block, m.from, r.placement[b]
            ));
        }
    }
    Ok(())
}

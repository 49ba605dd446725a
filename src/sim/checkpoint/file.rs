//! The checkpoint file: every block frozen between two steps, with the halo messages its
//! neighbours sent it for the next one, and the reducer's state, under a header that says
//! which run it belongs to.
//!
//! Layout (integers little-endian):
//! - the magic line `GRAINFLOW CHECKPOINT\n` and the format version (u32);
//! - the header's length (u64) and the header ([`Header`], bincode);
//! - the block count (u32), then each block by ascending id: its length (u64) and its frozen
//!   state ([`grainflow_runtime::pack`]), so no single piece nears the unpacker's size limit
//!   however large the run;
//! - the SHA-256 of everything before it, so that a truncated or damaged file is refused
//!   instead of resumed.
//!
//! Writing is atomic: the file is written beside its final name, synced, and renamed over
//! the previous checkpoint, so a crash while writing leaves the previous checkpoint whole.

use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::sim::reducer::ReducerState;

/// The checkpoint's name in the output directory.
pub const FILE_NAME: &str = "checkpoint.gfc";

const MAGIC: &[u8] = b"GRAINFLOW CHECKPOINT\n";

/// The format version this build writes and reads (2: the header says where the run that
/// wrote it ends, and the scene's identity leaves out its duration; 3: wall faces may be
/// cylinders and turn; 4: wall faces may be removed at a time; 5: mesh triangles, which may
/// turn; 6: the blocks count and weigh the particles of the scene's regions; 7: scenes have
/// sinks, and the blocks count what they removed; 8: scenes have inlets, and the blocks
/// count what they let in and the next batch of each; 9: materials have a cohesion energy
/// density, laws a cohesion slot, and the adaptive step's contact modes an attraction).
pub const VERSION: u32 = 9;

/// What [`Header::writer`] says of this build.
pub(crate) fn this_writer() -> String {
    format!("grainflow {}", env!("CARGO_PKG_VERSION"))
}

/// Largest header accepted (the VTK series' entries are its bulk).
const MAX_HEADER_BYTES: u64 = 1 << 30;

/// What identifies the run a checkpoint belongs to, and where it stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct Header {
    /// The program that wrote it (`grainflow` and its version): a block layout of another
    /// build may not decode.
    pub writer: String,
    /// SHA-256 of the scene as run, its duration and output intervals aside (see
    /// [`super::scene_identity`]).
    pub scene: [u8; 32],
    /// The composed contact law's name (a second check that the block type matches).
    pub model: String,
    /// The block decomposition the blocks were cut with.
    pub blocks: [u32; 3],
    /// The actor step every block runs next.
    pub step: u64,
    /// Time steps done (`step` over the integrator's substeps).
    pub time_steps: u64,
    /// The time steps of the run that wrote it: a checkpoint at the last of them is a
    /// finished run's, which a longer run may continue (see [`Header::finished`]).
    pub run_steps: u64,
    /// The reducer's state after reducing every step before `step`.
    pub reducer: ReducerState,
}

impl Header {
    /// Whether the run that wrote it had run every step but its last (which completes the
    /// velocities): the checkpoint a finished run keeps.
    pub(crate) fn finished(&self) -> bool {
        self.time_steps == self.run_steps
    }
}

/// Why a checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be written or read.
    #[error("checkpoint {path}: {source}")]
    Io {
        /// The checkpoint file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// There is no checkpoint to resume.
    #[error("no checkpoint at {path}: a run writes one every output.checkpoint_every steps (0 = never, the default) into its output directory; give --resume FILE for one elsewhere")]
    Missing {
        /// Where it was looked for.
        path: PathBuf,
    },
    /// The file does not start like a checkpoint.
    #[error("{path} is not a grainflow checkpoint")]
    NotACheckpoint {
        /// The file.
        path: PathBuf,
    },
    /// Another format version.
    #[error("checkpoint {path} has format version {found}; this grainflow reads version {VERSION}: resume it with the grainflow that wrote it, or delete it to start afresh")]
    Version {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: u32,
    },
    /// The file is truncated or damaged.
    #[error("checkpoint {path} is damaged ({detail}): it cannot be resumed; an interrupted write leaves the previous checkpoint in place, so this file was cut or altered afterwards")]
    Damaged {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// The checkpoint belongs to another run.
    #[error("checkpoint {path} was written by a run of another scene ({detail}): resume with the scene file and the --set overrides of the run that wrote it")]
    OtherRun {
        /// The file.
        path: PathBuf,
        /// What differs.
        detail: String,
    },
    /// A fresh run would overwrite the checkpoint of an interrupted run of the same scene.
    #[error("{path} holds this scene's state at step {step} (the run was interrupted): continue it with --resume{extend}, or delete the file to start afresh")]
    Unfinished {
        /// The checkpoint.
        path: PathBuf,
        /// Its time step.
        step: u64,
        /// How its duration may be given (empty with adaptive steps, whose end is fixed).
        extend: String,
    },
    /// The checkpoint lies past the end of the run asked to continue it.
    #[error("checkpoint {path} is at step {step}, past this run's end at step {steps}: continue it with time.steps of {step} or more (--set time.steps=N)")]
    PastEnd {
        /// The checkpoint.
        path: PathBuf,
        /// Its time step.
        step: u64,
        /// This run's time steps.
        steps: u64,
    },
    /// The blocks do not decode: written by another build.
    #[error("checkpoint {path} was written by {writer}, whose block layout this {this} cannot read: resume it with the grainflow that wrote it")]
    OtherBuild {
        /// The file.
        path: PathBuf,
        /// Who wrote it.
        writer: String,
        /// This build.
        this: String,
    },
    /// The state could not be packed.
    #[error("checkpoint {path}: {detail}")]
    Pack {
        /// The file.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
}

/// A writer or reader that hashes (SHA-256) what goes through it.
pub(super) struct Hashing<T> {
    inner: T,
    digest: ring::digest::Context,
}

impl<T> Hashing<T> {
    pub(super) fn new(inner: T) -> Self {
        Self {
            inner,
            digest: ring::digest::Context::new(&ring::digest::SHA256),
        }
    }

    pub(super) fn finish(self) -> (T, [u8; 32]) {
        let mut out = [0u8; 32];
        out.copy_from_slice(self.digest.finish().as_ref());
        (self.inner, out)
    }
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.digest.update(&buf[..n]);
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

impl<R: Read> Read for Hashing<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.digest.update(&buf[..n]);
        Ok(n)
    }
}

/// Writes a checkpoint of `blocks` (frozen, by ascending id) to `path`, atomically.
/// Returns the file's size in bytes.
pub(super) fn write<T: Serialize>(
    path: &Path,
    header: &Header,
    blocks: &[T],
) -> Result<u64, CheckpointError> {
    let io_err = |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    };
    let pack_err = |detail: String| CheckpointError::Pack {
        path: path.to_path_buf(),
        detail,
    };
    let name = path
        .file_name()
        .map_or_else(|| FILE_NAME.into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let written = write_to(&tmp, header, blocks, io_err, pack_err).and_then(|size| {
        std::fs::rename(&tmp, path).map_err(io_err)?;
        Ok(size)
    });
    if written.is_err() {
        // A partial file (a full disk) is no checkpoint; the previous one is intact.
        let _ = std::fs::remove_file(&tmp);
    }
    let size = written?;
    // The rename itself is durable once the directory is synced (best effort: not every
    // system can open a directory).
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(size)
}

/// Writes the whole checkpoint to `tmp` and syncs it; returns its size.
fn write_to<T: Serialize>(
    tmp: &Path,
    header: &Header,
    blocks: &[T],
    io_err: impl Fn(io::Error) -> CheckpointError,
    pack_err: impl Fn(String) -> CheckpointError,
) -> Result<u64, CheckpointError> {
    let header_bytes =
        grainflow_runtime::pack(header).map_err(|e| pack_err(format!("the header: {e}")))?;
    let file = File::create(tmp).map_err(&io_err)?;
    let mut out = Hashing::new(BufWriter::with_capacity(1 << 20, file));
    let mut size = 0u64;
    let mut put = |out: &mut Hashing<BufWriter<File>>, bytes: &[u8]| {
        size += bytes.len() as u64;
        out.write_all(bytes)
    };
    put(&mut out, MAGIC).map_err(&io_err)?;
    put(&mut out, &VERSION.to_le_bytes()).map_err(&io_err)?;
    put(&mut out, &(header_bytes.len() as u64).to_le_bytes()).map_err(&io_err)?;
    put(&mut out, &header_bytes).map_err(&io_err)?;
    drop(header_bytes);
    let count = u32::try_from(blocks.len()).map_err(|_| pack_err("too many blocks".into()))?;
    put(&mut out, &count.to_le_bytes()).map_err(&io_err)?;
    for (k, block) in blocks.iter().enumerate() {
        let bytes =
            grainflow_runtime::pack(block).map_err(|e| pack_err(format!("block {k}: {e}")))?;
        put(&mut out, &(bytes.len() as u64).to_le_bytes()).map_err(&io_err)?;
        put(&mut out, &bytes).map_err(&io_err)?;
    }
    let (buffered, sum) = out.finish();
    let mut file = buffered.into_inner().map_err(|e| io_err(e.into_error()))?;
    file.write_all(&sum).map_err(&io_err)?;
    file.sync_all().map_err(&io_err)?;
    Ok(size + sum.len() as u64)
}

/// A checkpoint being read: the file, its size, how much was read, the running hash.
struct Input<'a> {
    path: &'a Path,
    total: u64,
    consumed: u64,
    input: Hashing<BufReader<File>>,
}

impl Input<'_> {
    fn damaged(&self, detail: String) -> CheckpointError {
        CheckpointError::Damaged {
            path: self.path.to_path_buf(),
            detail,
        }
    }

    /// The next `n` bytes, which must leave the 32 checksum bytes after them.
    fn take(&mut self, n: u64, what: &str) -> Result<Vec<u8>, CheckpointError> {
        if self.consumed.saturating_add(n).saturating_add(32) > self.total {
            return Err(self.damaged(format!("it ends inside {what}")));
        }
        let mut buf = vec![0u8; n as usize];
        self.input
            .read_exact(&mut buf)
            .map_err(|source| CheckpointError::Io {
                path: self.path.to_path_buf(),
                source,
            })?;
        self.consumed += n;
        Ok(buf)
    }
}

/// Opens the checkpoint at `path` and reads up to its header.
fn open_header(path: &Path) -> Result<(Input<'_>, Header), CheckpointError> {
    let io_err = |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = File::open(path).map_err(|e| match e.kind() {
        io::ErrorKind::NotFound => CheckpointError::Missing {
            path: path.to_path_buf(),
        },
        _ => io_err(e),
    })?;
    let total = file.metadata().map_err(io_err)?.len();
    let mut input = Input {
        path,
        total,
        consumed: 0,
        input: Hashing::new(BufReader::with_capacity(1 << 20, file)),
    };
    let not_one = || CheckpointError::NotACheckpoint {
        path: path.to_path_buf(),
    };
    let magic = input
        .take(MAGIC.len() as u64, "the magic line")
        .map_err(|_| not_one())?;
    if magic != MAGIC {
        return Err(not_one());
    }
    let version = u32_le(&input.take(4, "the version")?);
    if version != VERSION {
        return Err(CheckpointError::Version {
            path: path.to_path_buf(),
            found: version,
        });
    }
    let header_len = u64_le(&input.take(8, "the header's length")?);
    if header_len > MAX_HEADER_BYTES {
        return Err(input.damaged(format!("a header of {header_len} bytes")));
    }
    let header: Header = grainflow_runtime::unpack(&input.take(header_len, "the header")?)
        .map_err(|e| input.damaged(format!("the header: {e}")))?;
    if header.blocks.contains(&0) {
        return Err(input.damaged(format!("a decomposition {:?}", header.blocks)));
    }
    Ok((input, header))
}

/// Reads only the header of the checkpoint at `path` (its checksum unverified).
pub(super) fn read_header(path: &Path) -> Result<Header, CheckpointError> {
    open_header(path).map(|(_, header)| header)
}

/// Reads the checkpoint at `path`: its header, which `check` judges before any block is
/// read, then the blocks (by ascending id). Every malformed byte gives an error, never a
/// panic; the checksum is verified before anything is returned.
pub(super) fn read<T: DeserializeOwned>(
    path: &Path,
    check: impl FnOnce(&Header) -> Result<(), CheckpointError>,
) -> Result<(Header, Vec<T>), CheckpointError> {
    let (mut input, header) = open_header(path)?;
    check(&header)?;
    let count = u32_le(&input.take(4, "the block count")?);
    let expected = header
        .blocks
        .iter()
        .try_fold(1u64, |n, &b| n.checked_mul(u64::from(b)));
    if expected != Some(u64::from(count)) {
        return Err(input.damaged(format!(
            "{count} blocks for a decomposition {:?}",
            header.blocks
        )));
    }
    // Each block takes at least its 8-byte length: no more can fit in the file.
    let room = (input.total - input.consumed) / 8;
    let mut blocks = Vec::with_capacity((count as u64).min(room) as usize);
    for k in 0..count {
        let len = u64_le(&input.take(8, "a block's length")?);
        if len > grainflow_runtime::snapshot::MAX_SNAPSHOT_BYTES as u64 {
            return Err(input.damaged(format!("block {k} of {len} bytes")));
        }
        let bytes = input.take(len, "a block")?;
        match grainflow_runtime::unpack(&bytes) {
            Ok(block) => blocks.push(block),
            Err(_) if header.writer != this_writer() => {
                return Err(CheckpointError::OtherBuild {
                    path: path.to_path_buf(),
                    writer: header.writer.clone(),
                    this: this_writer(),
                })
            }
            Err(e) => return Err(input.damaged(format!("block {k}: {e}"))),
        }
    }
    let (total, consumed) = (input.total, input.consumed);
    let (mut rest, sum) = input.input.finish();
    if consumed + 32 != total {
        return Err(CheckpointError::Damaged {
            path: path.to_path_buf(),
            detail: format!("{} bytes after the last block", total - consumed - 32),
        });
    }
    let mut stored = [0u8; 32];
    rest.read_exact(&mut stored)
        .map_err(|source| CheckpointError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    if stored != sum {
        return Err(CheckpointError::Damaged {
            path: path.to_path_buf(),
            detail: "its checksum does not match its content".into(),
        });
    }
    Ok((header, blocks))
}

fn u32_le(b: &[u8]) -> u32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(&b[..4]);
    u32::from_le_bytes(a)
}

fn u64_le(b: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[..8]);
    u64::from_le_bytes(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> Header {
        Header {
            writer: this_writer(),
            scene: [7; 32],
            model: "hooke".into(),
            blocks: [1, 1, 3],
            step: 40,
            time_steps: 40,
            run_steps: 80,
            reducer: ReducerState::default(),
        }
    }

    fn blocks() -> Vec<Vec<f64>> {
        vec![vec![1.0, 2.5], vec![], vec![-3.0; 100]]
    }

    fn written(dir: &Path) -> PathBuf {
        let path = dir.join(FILE_NAME);
        write(&path, &header(), &blocks()).expect("write");
        path
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "grainflow-checkpoint-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch dir");
        dir
    }

    #[test]
    fn round_trips_and_replaces_the_previous_file() {
        let dir = scratch("round-trip");
        let path = written(&dir);
        let size = write(&path, &header(), &blocks()).expect("second write");
        assert_eq!(size, std::fs::metadata(&path).expect("size").len());
        let (h, b): (Header, Vec<Vec<f64>>) = read(&path, |_| Ok(())).expect("read");
        assert_eq!(h, header());
        assert_eq!(b, blocks());
        let names: Vec<_> = std::fs::read_dir(&dir).expect("list").collect();
        assert_eq!(names.len(), 1, "the temporary file was renamed away");
    }

    #[test]
    fn every_truncation_and_every_flipped_byte_is_refused() {
        let dir = scratch("damage");
        let path = written(&dir);
        let good = std::fs::read(&path).expect("bytes");
        let bad = dir.join("bad.gfc");
        for cut in 0..good.len() {
            std::fs::write(&bad, &good[..cut]).expect("write");
            let got = read::<Vec<f64>>(&bad, |_| Ok(()));
            assert!(got.is_err(), "a file cut at {cut} of {} bytes", good.len());
        }
        for at in 0..good.len() {
            let mut bytes = good.clone();
            bytes[at] ^= 0x5a;
            std::fs::write(&bad, &bytes).expect("write");
            let got = read::<Vec<f64>>(&bad, |_| Ok(()));
            assert!(got.is_err(), "byte {at} altered");
        }
        let mut longer = good.clone();
        longer.push(0);
        std::fs::write(&bad, &longer).expect("write");
        assert!(matches!(
            read::<Vec<f64>>(&bad, |_| Ok(())),
            Err(CheckpointError::Damaged { .. })
        ));
    }

    #[test]
    fn the_check_sees_the_header_and_its_error_is_returned() {
        let dir = scratch("check");
        let path = written(&dir);
        let got = read::<Vec<f64>>(&path, |h| {
            assert_eq!(h.step, 40);
            Err(CheckpointError::OtherRun {
                path: path.clone(),
                detail: "test".into(),
            })
        });
        assert!(matches!(got, Err(CheckpointError::OtherRun { .. })));
        std::fs::write(&path, b"step,time\n1,2\n").expect("write");
        assert!(matches!(
            read::<Vec<f64>>(&path, |_| Ok(())),
            Err(CheckpointError::NotACheckpoint { .. })
        ));
        let mut other = std::fs::read(written(&dir)).expect("bytes");
        // A version this build does not speak.
        other[MAGIC.len()] = 99;
        std::fs::write(&path, &other).expect("write");
        let err = read::<Vec<f64>>(&path, |_| Ok(())).expect_err("version 99");
        assert!(err.to_string().contains("version 99"), "{err}");
    }
}

//! VTK output that ParaView opens: one PolyData piece (`.vtp`, appended raw binary) per block
//! per frame, the walls' polygons per frame, and a `.pvd` collection listing every piece with
//! its time and block as `part` (the walls: the block count).
//!
//! The `.pvd` is rewritten after every frame, so an interrupted run still leaves a series that
//! opens.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use glam::DVec3;

use super::polydata::{self, Array, Cells, PolyData};
use crate::block::BlockFrame;
use crate::walls::WallSpec;

/// One dataset of the collection: a block's piece of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeriesEntry {
    time: f64,
    part: u32,
    file: String,
}

/// Writes frames and keeps the `.pvd` collection up to date.
#[derive(Debug)]
pub struct VtkSeries {
    dir: PathBuf,
    name: String,
    entries: Vec<SeriesEntry>,
    /// The first step whose pieces this series removed from `frames/` when it was set up
    /// (`None`: it removed none).
    cleared_from: Option<u64>,
}

impl VtkSeries {
    /// A series named `name` (`name.pvd`) in `dir`; pieces go to `dir/frames/`.
    pub fn new(dir: &Path, name: &str) -> io::Result<Self> {
        std::fs::create_dir_all(dir.join("frames"))?;
        Ok(VtkSeries {
            dir: dir.to_path_buf(),
            name: name.to_string(),
            entries: Vec::new(),
            cleared_from: None,
        })
    }

    /// The series of a fresh run: as [`VtkSeries::new`], and the pieces an earlier run left
    /// in `dir/frames/` are removed, so that the directory holds this run's alone (the
    /// `.pvd` and the statistics are rewritten anyway).
    pub fn fresh(dir: &Path, name: &str) -> io::Result<Self> {
        let mut series = Self::new(dir, name)?;
        remove_pieces(dir, 0)?;
        series.cleared_from = Some(0);
        Ok(series)
    }

    /// Writes one frame (`pieces` in block-id order) at step `step`, time `time` (s).
    pub fn write_frame(
        &mut self,
        step: u64,
        time: f64,
        pieces: &[(u32, &BlockFrame)],
    ) -> io::Result<()> {
        for (block, frame) in pieces {
            write_piece(&self.dir.join(piece_file(step, *block)), *block, frame)?;
        }
        let blocks: Vec<u32> = pieces.iter().map(|(b, _)| *b).collect();
        self.record_frame(step, time, &blocks)
    }

    /// Draws `walls` at step `step`, time `time` (s), planes and cylinders cut to the domain
    /// `[lo, hi]`, and lists the drawing as part `part` (the block count: after every
    /// block's) of the frame; the next [`VtkSeries::record_frame`] rewrites the `.pvd`.
    pub fn write_walls(
        &mut self,
        step: u64,
        time: f64,
        part: u32,
        walls: &[WallSpec],
        domain: (DVec3, DVec3),
    ) -> io::Result<()> {
        let file = walls_file(step);
        super::wall_mesh::write_walls(&self.dir.join(&file), walls, domain.0, domain.1, time)?;
        self.entries.push(SeriesEntry { time, part, file });
        Ok(())
    }

    /// Adds to the collection the pieces `blocks` (in block-id order) wrote at step `step`,
    /// time `time` (s), and rewrites the `.pvd`. Blocks write their own pieces (on whichever
    /// worker holds them) at [`piece_file`] inside this series' directory.
    pub fn record_frame(&mut self, step: u64, time: f64, blocks: &[u32]) -> io::Result<()> {
        for &block in blocks {
            self.entries.push(SeriesEntry {
                time,
                part: block,
                file: piece_file(step, block),
            });
        }
        self.write_collection()
    }

    /// The series a run had listed up to its checkpoint of time step `from`, to continue:
    /// the `.pvd` is rewritten at once with just `entries`, and the pieces of steps `from`
    /// and later are removed (the resumed run writes again those its intervals ask for;
    /// a finished run's last frame, which a longer run does not write, must not linger).
    pub fn resume(
        dir: &Path,
        name: &str,
        entries: Vec<SeriesEntry>,
        from: u64,
    ) -> io::Result<Self> {
        let mut series = Self::new(dir, name)?;
        series.entries = entries;
        series.write_collection()?;
        remove_pieces(dir, from)?;
        series.cleared_from = Some(from);
        Ok(series)
    }

    /// The series' name (its `.pvd` is `name.pvd`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The output directory (the `.pvd`'s; pieces go to its `frames/`).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The first step whose pieces were removed from `frames/` when this series was set up
    /// ([`VtkSeries::fresh`]: 0, [`VtkSeries::resume`]: its step; `None` for
    /// [`VtkSeries::new`]). Workers whose output directory is not this one (another host's
    /// disk) remove the same pieces from theirs.
    pub fn cleared_from(&self) -> Option<u64> {
        self.cleared_from
    }

    /// The pieces listed so far, in order.
    pub fn entries(&self) -> &[SeriesEntry] {
        &self.entries
    }

    /// Path of the `.pvd` file.
    pub fn collection_path(&self) -> PathBuf {
        self.dir.join(format!("{}.pvd", self.name))
    }

    fn write_collection(&self) -> io::Result<()> {
        let tmp = self.dir.join(format!(".{}.pvd.tmp", self.name));
        {
            let mut w = BufWriter::new(File::create(&tmp)?);
            writeln!(w, "<?xml version=\"1.0\"?>")?;
            writeln!(
                w,
                "<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">"
            )?;
            writeln!(w, "  <Collection>")?;
            for e in &self.entries {
                writeln!(
                    w,
                    "    <DataSet timestep=\"{}\" part=\"{}\" file=\"{}\"/>",
                    e.time, e.part, e.file
                )?;
            }
            writeln!(w, "  </Collection>")?;
            writeln!(w, "</VTKFile>")?;
            w.flush()?;
        }
        std::fs::rename(tmp, self.collection_path())
    }
}

/// Where block `block` writes its piece of step `step`, relative to the output directory.
pub fn piece_file(step: u64, block: u32) -> String {
    format!("frames/step{step:09}_block{block:05}.vtp")
}

/// Where the walls of step `step` are drawn, relative to the output directory.
pub fn walls_file(step: u64) -> String {
    format!("frames/step{step:09}_walls.vtp")
}

/// The time step of a piece's file name (`step{step:09}_block{block:05}.vtp`, or the walls'
/// `step{step:09}_walls.vtp`), if it is one.
fn piece_step(name: &str) -> Option<u64> {
    let rest = name.strip_prefix("step")?.strip_suffix(".vtp")?;
    let digits = |s: &str, n: usize| s.len() == n && s.bytes().all(|b| b.is_ascii_digit());
    let step = match rest.split_once("_block") {
        Some((step, block)) => (digits(step, 9) && digits(block, 5)).then_some(step)?,
        None => rest.strip_suffix("_walls").filter(|step| digits(step, 9))?,
    };
    step.parse().ok()
}

/// Removes the pieces of steps `from` and later from `out_dir/frames/` (no such directory:
/// nothing to do); other files stay.
pub fn remove_pieces(out_dir: &Path, from: u64) -> io::Result<()> {
    let frames = out_dir.join("frames");
    let entries = match std::fs::read_dir(&frames) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        entries => entries?,
    };
    for entry in entries {
        let entry = entry?;
        let name = entry.file_name();
        let later = name
            .to_str()
            .and_then(piece_step)
            .is_some_and(|step| step >= from);
        if later {
            std::fs::remove_file(entry.path())?;
        }
    }
    Ok(())
}

/// Writes one block's particles as a `.vtp` file.
pub fn write_piece(path: &Path, block: u32, frame: &BlockFrame) -> io::Result<()> {
    let n = frame.id.len();
    let piece = PolyData {
        points: Array::vec3s("Points", frame.x.iter().copied()),
        point_data: vec![
            Array::i64s("id", frame.id.iter().map(|&i| i as i64)),
            Array::f64s("radius", frame.radius.iter().copied()),
            Array::i32s("material", frame.material.iter().map(|&m| i32::from(m))),
            Array::vec3s("velocity", frame.v.iter().copied()),
            Array::vec3s("angular_velocity", frame.omega.iter().copied()),
            Array::vec3s("force", frame.force.iter().copied()),
            Array::i32s("block", std::iter::repeat_n(block as i32, n)),
        ],
        default_scalars: Some("radius"),
        default_vectors: Some("velocity"),
        cell_data: Vec::new(),
        cells: Cells::Verts(n),
    };
    polydata::write(path, &piece)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn earlier_pieces_are_removed_on_resume_and_fresh_runs() {
        assert_eq!(piece_step(&piece_file(1234, 7)[7..]), Some(1234));
        assert_eq!(piece_step("step000001234_block00007.vtp.tmp"), None);
        assert_eq!(piece_step("step1234_block00007.vtp"), None);
        assert_eq!(piece_step(&walls_file(20)[7..]), Some(20));
        assert_eq!(piece_step("step000000020_walls.vtp.tmp"), None);
        let dir = tempfile::tempdir().expect("temporary directory");
        let frames = dir.path().join("frames");
        std::fs::create_dir_all(&frames).expect("frames");
        for name in [
            piece_file(10, 0),
            piece_file(20, 1),
            piece_file(30, 0),
            walls_file(20),
        ] {
            std::fs::write(dir.path().join(name), b"x").expect("piece");
        }
        std::fs::write(frames.join("notes.txt"), b"x").expect("other");
        let left = || {
            let mut names: Vec<String> = std::fs::read_dir(&frames)
                .expect("list")
                .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
                .collect();
            names.sort();
            names
        };
        let series = VtkSeries::resume(dir.path(), "s", Vec::new(), 20).expect("resume");
        assert!(series.collection_path().exists());
        assert_eq!(left(), ["notes.txt", &piece_file(10, 0)[7..]]);
        VtkSeries::fresh(dir.path(), "s").expect("fresh");
        assert_eq!(left(), ["notes.txt"], "a fresh run keeps no earlier piece");
    }

    #[test]
    fn piece_declares_consistent_offsets_and_sizes() {
        let dir = tempfile::tempdir().unwrap();
        let frame = BlockFrame {
            id: vec![3, 9],
            x: vec![DVec3::new(1.0, 2.0, 3.0), DVec3::ZERO],
            v: vec![DVec3::X, DVec3::Y],
            omega: vec![DVec3::Z, DVec3::ZERO],
            radius: vec![0.5, 0.25],
            material: vec![0, 1],
            force: vec![DVec3::ZERO, DVec3::ONE],
        };
        let mut s = VtkSeries::new(dir.path(), "run").unwrap();
        s.write_frame(10, 0.5, &[(4, &frame)]).unwrap();
        let bytes = std::fs::read(dir.path().join("frames/step000000010_block00004.vtp")).unwrap();
        let start = bytes.windows(4).position(|w| w == b"   _").unwrap() + 4;
        let text = String::from_utf8_lossy(&bytes[..start]);
        // Walk the appended blocks: each declared offset must start a block whose length
        // prefix matches the declared type and count.
        let mut declared = 0;
        for line in text.lines().filter(|l| l.contains("format=\"appended\"")) {
            let off: usize = line
                .split("offset=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap()
                .parse()
                .unwrap();
            let comps: usize = line
                .split("NumberOfComponents=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap()
                .parse()
                .unwrap();
            let width = if line.contains("Int32") { 4 } else { 8 };
            let len = u64::from_le_bytes(bytes[start + off..start + off + 8].try_into().unwrap())
                as usize;
            assert_eq!(len, 2 * comps * width, "{line}");
            declared += 1;
        }
        assert_eq!(declared, 10);
        let pvd = std::fs::read_to_string(s.collection_path()).unwrap();
        assert!(pvd.contains("part=\"4\"") && pvd.contains("timestep=\"0.5\""));
    }
}

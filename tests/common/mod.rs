//! Helpers shared by the physics validation tests: scene text snippets, runs with output
//! off, and relative-error assertions that print what they measured.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Output};

use glam::DVec3;
use grainflow::output::FinalState;
use grainflow::scene::Scene;
use grainflow::sim::{self, RunOptions, RunSummary};

/// A vector as a TOML array with every digit kept.
pub fn v3(v: DVec3) -> String {
    format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z)
}

/// One sphere of radius `r` centred at `centre`, moving at `v`: a one-sphere lattice
/// source.
pub fn sphere(centre: DVec3, r: f64, v: DVec3) -> String {
    format!(
        "[[particles]]\ntype = \"lattice\"\nradius = {r:?}\nmin = {}\ncount = [1, 1, 1]\n\
         velocity = {}\n\n",
        v3(centre - DVec3::splat(r)),
        v3(v)
    )
}

/// |got − want| / |want|.
pub fn rel(got: f64, want: f64) -> f64 {
    (got - want).abs() / want.abs()
}

/// Asserts a relative error within `tol`, printing the figure (`--nocapture` shows them).
pub fn assert_rel(what: &str, got: f64, want: f64, tol: f64) {
    let e = rel(got, want);
    eprintln!("{what}: got {got:.9e}, want {want:.9e}, relative error {e:.3e} (tolerance {tol:e})");
    assert!(
        e <= tol,
        "{what}: got {got:e}, want {want:e}, relative error {e:.3e} > {tol:e}"
    );
}

/// One thread, no progress bar, output as asked.
pub fn opts(write_output: bool) -> RunOptions {
    RunOptions {
        threads: Some(1),
        progress: false,
        write_output,
        resume: None,
    }
}

/// What a run of scene text wrote: `stats.csv` and `final_state.csv` as text, and the
/// run's hand-offs.
pub struct RunFiles {
    /// `stats.csv`.
    pub stats: String,
    /// `final_state.csv`.
    pub final_state: String,
    /// Particles handed off between blocks.
    pub handoffs: u64,
}

/// Runs scene `text` on `threads` threads with its output in a temporary directory,
/// panicking with the error on failure.
pub fn run_text(text: &str, threads: usize) -> RunFiles {
    let dir = tempfile::tempdir().expect("temporary directory");
    let mut s = grainflow::scene::parse_str(text, &dir.path().join("scene.toml"), &[])
        .unwrap_or_else(|e| panic!("{e}"));
    s.output.dir = dir.path().join("out");
    let mut o = opts(true);
    o.threads = Some(threads);
    let run = sim::run(&s, &o).unwrap_or_else(|e| panic!("{e}"));
    let read = |f: &str| std::fs::read_to_string(dir.path().join("out").join(f)).expect(f);
    RunFiles {
        stats: read("stats.csv"),
        final_state: read("final_state.csv"),
        handoffs: run.handoffs,
    }
}

/// Asserts that two runs' files (`what`: which file) are the same text, naming the first
/// line that differs.
pub fn assert_same_lines(a: &str, b: &str, what: &str) {
    let first = a.lines().zip(b.lines()).position(|(x, y)| x != y);
    if let Some(k) = first {
        let (x, y) = (a.lines().nth(k), b.lines().nth(k));
        panic!(
            "{what} depends on the blocks: line {}: {x:?} against {y:?}",
            k + 1
        );
    }
    assert_eq!(a.lines().count(), b.lines().count(), "{what}: line counts");
    assert_eq!(a, b, "{what} depends on the blocks");
}

/// Runs a scene with output off, panicking with the error on failure.
pub fn run(scene: &Scene) -> RunSummary {
    sim::run(scene, &opts(false)).unwrap_or_else(|e| panic!("run failed: {e}"))
}

/// Runs `scene` on one block and one thread and on `blocks` and two threads, asserts that
/// spheres crossed block faces and that both final states are the same bit for bit (`what`
/// names the scene in the message), and returns the one-block run.
pub fn assert_same_bits_on_blocks(scene: &Scene, blocks: [u32; 3], what: &str) -> RunSummary {
    let on = |blocks: [u32; 3], threads: usize| {
        let mut s = scene.clone();
        s.run.blocks = grainflow::scene::BlocksSpec::Grid(blocks);
        let mut o = opts(false);
        o.threads = Some(threads);
        sim::run(&s, &o).unwrap_or_else(|e| panic!("{what}: run failed: {e}"))
    };
    let (a, b) = (on([1, 1, 1], 1), on(blocks, 2));
    assert!(b.handoffs > 0, "{what}: no sphere crossed a block face");
    assert!(
        bits(&a.final_state) == bits(&b.final_state),
        "{what}: the final state depends on the blocks: first difference at particle {:?}",
        first_difference(&a.final_state, &b.final_state)
    );
    eprintln!("{what}: {} hand-offs on {blocks:?} blocks", b.handoffs);
    a
}

/// The determinism scene: a loose polydisperse cloud of 600 spheres that falls, collides and piles up in a box: many contacts,
/// many hand-offs between blocks, friction history and rolling resistance carried across.
pub fn pour_scene(normal: &str, rolling: &str) -> String {
    format!(
        r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [0.012, 0.012, 0.016]

[materials.glass]
density = 2500.0
kn = 400.0
young = 5.0e6
poisson = 0.3
restitution = 0.6
friction = 0.4
rolling_friction = 0.05

[contact]
normal = "{normal}"
rolling = "{rolling}"

[[walls]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.012, 0.012, 0.016]
material = "glass"

[[particles]]
type = "random_box"
min = [0.0, 0.0, 0.002]
max = [0.012, 0.012, 0.016]
count = 600
material = "glass"
velocity = [0.05, -0.03, -0.1]
radius = {{ distribution = "uniform", min = 0.0004, max = 0.0006 }}

[time]
dt_fraction = 0.15
steps = 3000

[neighbour]
skin = 0.0001
check = false

[run]
seed = 11
"#
    )
}

/// Every bit of each particle's position, velocity and angular velocity, by id (for the
/// bitwise comparisons of the determinism contract).
pub fn bits(s: &FinalState) -> Vec<(u64, [u64; 9])> {
    (0..s.len())
        .map(|k| {
            let mut b = [0u64; 9];
            for (j, v) in [s.x[k], s.v[k], s.omega[k]].iter().enumerate() {
                for c in 0..3 {
                    b[3 * j + c] = v[c].to_bits();
                }
            }
            (s.id[k], b)
        })
        .collect()
}

/// Runs the `grainflow` binary with `args` in `cwd` (a temporary directory, so nothing can
/// land in the tree).
pub fn grainflow(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_grainflow"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("start grainflow")
}

/// The id of the first particle whose position, velocity or angular velocity bits differ
/// between `a` and `b` (`u64::MAX` if they do not hold the same number of particles); `None`
/// if they are bitwise equal.
pub fn first_difference(a: &FinalState, b: &FinalState) -> Option<u64> {
    let (a, b) = (bits(a), bits(b));
    if a.len() != b.len() {
        return Some(u64::MAX);
    }
    a.iter().zip(&b).find(|(x, y)| x != y).map(|(x, _)| x.0)
}

/// Waits for the coordinator's "listening on ADDR" line on its stderr; returns ADDR and
/// the reader (kept alive so the coordinator's stderr pipe stays open).
pub fn listening_addr(
    child: &mut std::process::Child,
) -> (String, BufReader<std::process::ChildStderr>) {
    let stderr = child.stderr.take().expect("stderr piped");
    let mut reader = BufReader::new(stderr);
    let mut line = String::new();
    loop {
        line.clear();
        let n = reader
            .read_line(&mut line)
            .expect("read coordinator stderr");
        assert!(n > 0, "coordinator exited before listening");
        if let Some(rest) = line.split("listening on ").nth(1) {
            let addr = rest.split_whitespace().next().expect("address").to_string();
            return (addr, reader);
        }
    }
}

/// Asserts that a child process succeeded, showing its output if not.
pub fn check(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Process ids of the children of `parent` (Linux: from /proc).
pub fn children_of(parent: u32) -> Vec<u32> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: comm may hold spaces, so split after the last ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(parent) {
            out.push(pid);
        }
    }
    out.sort_unstable();
    out
}

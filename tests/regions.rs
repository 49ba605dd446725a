//! `[[output.regions]]`: each statistics row of `stats.csv` counts and weighs the spheres
//! whose centres lie in each region. Checked against free fall, where every sphere's height
//! is known in closed form: a column of spheres released at rest, too far apart to touch,
//! passes down through a region one sphere at a time, at t_k = sqrt(2 (z_k − h) / g). The
//! rows are the same bytes on any blocks and threads (and, in `tests/distributed.rs`, on
//! any workers).

mod common;
use common::opts;

use grainflow::scene;
use grainflow::sim;

const G: f64 = 9.81;
/// Sphere radius and the column's spacing (m): 20 spheres, 2 mm apart, the lowest 35 mm up.
const R: f64 = 0.0005;
const SPACING: f64 = 0.002;
const Z0: f64 = 0.035;
const N: usize = 20;
/// The region: everything below this height (m), and a second one, the slab
/// [H_LOW, H) (a sphere passes through it).
const H: f64 = 0.0271;
const H_LOW: f64 = 0.0151;

fn scene_text(blocks: [u32; 3]) -> String {
    format!(
        r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [0.004, 0.004, 0.08]

[materials.glass]
density = 2500.0

[[particles]]
type = "lattice"
radius = {R:?}
spacing = {SPACING:?}
min = [0.0015, 0.0015, {:?}]
count = [1, 1, {N}]

[time]
dt = 1e-5
steps = 8000

[output]
vtk_every = 0
stats_every = 50

[[output.regions]]
name = "below"
min = [0.0, 0.0, 0.0]
max = [0.004, 0.004, {H:?}]

[[output.regions]]
name = "slab"
min = [0.0, 0.0, {H_LOW:?}]
max = [0.004, 0.004, {H:?}]

[run]
blocks = {blocks:?}
"#,
        Z0 - R
    )
}

/// `stats.csv` of the scene on `blocks` and `threads`, as text, and the run's hand-offs.
fn stats(blocks: [u32; 3], threads: usize) -> (String, u64) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let mut s = scene::parse_str(&scene_text(blocks), &dir.path().join("fall.toml"), &[])
        .unwrap_or_else(|e| panic!("{e}"));
    s.output.dir = dir.path().join("out");
    let mut o = opts(true);
    o.threads = Some(threads);
    let run = sim::run(&s, &o).unwrap_or_else(|e| panic!("{e}"));
    let text = std::fs::read_to_string(dir.path().join("out/stats.csv")).expect("stats.csv");
    (text, run.handoffs)
}

#[test]
fn regions_count_and_weigh_the_spheres_of_a_free_fall() {
    let (text, _) = stats([1, 1, 1], 1);
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    let (time, below, below_mass, slab, slab_mass) = (
        col("time"),
        col("below_count"),
        col("below_mass"),
        col("slab_count"),
        col("slab_mass"),
    );
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let (mut rows, mut changes, mut last) = (0, 0, 0);
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let num = |k: usize| -> f64 { f[k].parse().unwrap_or_else(|_| panic!("{line}")) };
        let t = num(time);
        // Centre heights in closed form; none is within 1 µm of a boundary at a row.
        let z = |k: usize| Z0 + SPACING * k as f64 - 0.5 * G * t * t;
        for k in 0..N {
            for h in [H, H_LOW] {
                assert!(
                    (z(k) - h).abs() > 1e-6,
                    "sphere {k} at {} on a boundary at t = {t}",
                    z(k)
                );
            }
        }
        let want_below = (0..N).filter(|&k| z(k) < H).count();
        let want_slab = (0..N).filter(|&k| z(k) < H && z(k) >= H_LOW).count();
        assert_eq!(num(below) as usize, want_below, "below at t = {t}: {line}");
        assert_eq!(num(slab) as usize, want_slab, "slab at t = {t}: {line}");
        for (mass, count) in [(below_mass, want_below), (slab_mass, want_slab)] {
            let want = count as f64 * m;
            assert!(
                (num(mass) - want).abs() <= 1e-14 * want,
                "mass {} against {want} at t = {t}",
                num(mass)
            );
        }
        changes += usize::from(want_below != last);
        last = want_below;
        rows += 1;
    }
    eprintln!("{rows} rows; the count below {H} m changed {changes} times, to {last}");
    assert!(
        rows > 50 && changes >= 5 && last >= 5,
        "the fall tested too little"
    );
}

#[test]
fn region_columns_are_the_same_bytes_on_any_blocks() {
    let (one, _) = stats([1, 1, 1], 1);
    let (many, handoffs) = stats([1, 1, 6], 2);
    assert!(
        handoffs >= 20,
        "{handoffs} hand-offs: the spheres crossed too few blocks"
    );
    assert!(one
        .lines()
        .next()
        .is_some_and(|h| h.ends_with("slab_count,slab_mass")));
    assert_eq!(one, many, "stats.csv depends on the blocks");
}

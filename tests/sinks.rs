//! `[[sinks]]`: a sphere whose centre enters a sink at the end of a step leaves the run, and
//! `stats.csv` counts and weighs what each sink removed. Checked against free fall, where
//! the step at which each sphere enters is known in closed form, and, with contacts and
//! tangential springs, by the determinism contract: a pile draining through a hole in its
//! floor ends in the same bytes on one block and on eight (and, in `tests/distributed.rs`,
//! on any workers).

mod common;
use common::{assert_same_lines, run_text};

const G: f64 = 9.81;
/// Sphere radius and the column's spacing (m): 20 spheres, 2 mm apart, the lowest 35 mm up.
const R: f64 = 0.0005;
const SPACING: f64 = 0.002;
const Z0: f64 = 0.035;
const N: usize = 20;
/// The sink: the slab [H_LOW, H) (a sphere enters it through its top and is removed there,
/// though in one step it falls at most 0.4 mm of the slab's 12 mm).
const H: f64 = 0.0271;
const H_LOW: f64 = 0.0151;
const DT: f64 = 1e-5;

fn fall_text(blocks: [u32; 3]) -> String {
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
dt = {DT:?}
steps = 8000

[output]
vtk_every = 0
stats_every = 50

[[sinks]]
name = "drain"
min = [-0.01, -0.01, {H_LOW:?}]
max = [0.01, 0.01, {H:?}]

[run]
blocks = {blocks:?}
"#,
        Z0 - R
    )
}

/// Runs scene `text` on `threads`, returning `stats.csv` and `final_state.csv` as text and
/// the run's hand-offs.
fn run(text: &str, threads: usize) -> (String, String, u64) {
    let f = run_text(text, threads);
    (f.stats, f.final_state, f.handoffs)
}

/// The columns of a `stats.csv` header.
fn columns(text: &str) -> Vec<String> {
    let header = text.lines().next().expect("header");
    header.split(',').map(str::to_string).collect()
}

#[test]
fn a_sink_removes_each_falling_sphere_at_the_step_it_enters() {
    let (stats, final_state, _) = run(&fall_text([1, 1, 1]), 1);
    let header = columns(&stats);
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    let (step, particles, removed, removed_mass) = (
        col("step"),
        col("particles"),
        col("drain_removed"),
        col("drain_removed_mass"),
    );
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    // Sphere k's centre at step n, in closed form (velocity Verlet is exact under a constant
    // force, up to rounding).
    let z = |k: usize, n: u64| {
        let t = n as f64 * DT;
        Z0 + SPACING * k as f64 - 0.5 * G * t * t
    };
    let (mut rows, mut changes, mut last) = (0, 0, 0);
    for line in stats.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |k: usize| -> f64 { f[k].parse().unwrap_or_else(|_| panic!("{line}")) };
        let n = num(step) as u64;
        // A row reports step n before its exchange: the spheres removed are those whose
        // centre reached the sink at some step up to n (it lies in the sink at step n, or
        // fell through it, which none does in one step).
        for k in 0..N {
            assert!(
                (z(k, n) - H).abs() > 1e-6,
                "sphere {k} on the sink's top at step {n}"
            );
        }
        let want = (0..N).filter(|&k| z(k, n) < H).count();
        assert_eq!(num(removed) as usize, want, "removed at step {n}: {line}");
        assert_eq!(
            num(particles) as usize,
            N - want,
            "particles left at step {n}: {line}"
        );
        let want_mass = want as f64 * m;
        assert!(
            (num(removed_mass) - want_mass).abs() <= 1e-14 * want_mass,
            "removed mass {} against {want_mass} at step {n}",
            num(removed_mass)
        );
        changes += usize::from(want != last);
        last = want;
        rows += 1;
    }
    eprintln!("{rows} rows; the removed count changed {changes} times, to {last}");
    assert!(
        rows > 50 && changes >= 5 && (5..N).contains(&last),
        "the fall tested too little"
    );
    // The final state holds the spheres left, none of them in the sink.
    let left: Vec<f64> = final_state
        .lines()
        .skip(1)
        .map(|l| {
            let z = l.split(',').nth(3).expect("a z column");
            z.parse().unwrap_or_else(|_| panic!("{l}"))
        })
        .collect();
    assert_eq!(left.len(), N - last, "final_state.csv: {final_state}");
    assert!(
        left.iter().all(|&z| z >= H),
        "a sphere in the sink at the end: {left:?}"
    );
}

#[test]
fn sink_columns_and_final_states_are_the_same_bytes_on_any_blocks() {
    let (stats_one, final_one, _) = run(&fall_text([1, 1, 1]), 1);
    let (stats_many, final_many, handoffs) = run(&fall_text([1, 1, 6]), 2);
    assert!(
        handoffs >= 20,
        "{handoffs} hand-offs: the spheres crossed too few blocks"
    );
    assert!(columns(&stats_one).ends_with(&["drain_removed".into(), "drain_removed_mass".into()]));
    assert_same_lines(&stats_one, &stats_many, "stats.csv");
    assert_same_lines(&final_one, &final_many, "final_state.csv");
}

/// 600 spheres poured into a box with friction (tangential springs) and rolling
/// resistance; a sink under the middle of the floor (a drain 8 mm across, on the corner of
/// four blocks) removes those that settle onto it, out of contact with the pile around.
fn drain_text(blocks: [u32; 3]) -> String {
    format!(
        r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [0.02, 0.02, 0.04]

[materials.glass]
density = 2500.0
young = 5e6
poisson = 0.3
restitution = 0.5
friction = 0.5
rolling_friction = 0.02

[contact]
rolling = "constant"

[[walls]]
name = "box"
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.02, 0.02, 0.04]

[[particles]]
type = "random_box"
min = [0.0, 0.0, 0.005]
max = [0.02, 0.02, 0.04]
count = 600
radius = {{ distribution = "uniform", min = 0.0006, max = 0.0009 }}

[time]
dt_fraction = 0.2
end = 0.1

[output]
vtk_every = 0
stats_every = 500

[[sinks]]
name = "drain"
min = [0.006, 0.006, -0.001]
max = [0.014, 0.014, 0.0012]

[run]
seed = 3
blocks = {blocks:?}
"#
    )
}

#[test]
fn a_pile_draining_through_its_floor_is_the_same_bytes_on_any_blocks() {
    let (stats_one, final_one, _) = run(&drain_text([1, 1, 1]), 1);
    let (stats_many, final_many, handoffs) = run(&drain_text([2, 2, 2]), 2);
    let header = columns(&stats_one);
    let removed = header
        .iter()
        .position(|h| h == "drain_removed")
        .expect("a drain_removed column");
    let last = stats_one.lines().last().expect("a row");
    let gone: usize = last
        .split(',')
        .nth(removed)
        .and_then(|v| v.parse().ok())
        .expect("a count");
    let left = final_one.lines().count() - 1;
    eprintln!("{gone} spheres removed, {left} left, {handoffs} hand-offs on 2×2×2 blocks");
    assert!(
        gone >= 10,
        "only {gone} spheres reached the drain: it tested too little"
    );
    assert_eq!(gone + left, 600, "removed and left do not add up");
    assert!(handoffs > 0, "no sphere crossed a block face");
    assert_same_lines(&stats_one, &stats_many, "stats.csv");
    assert_same_lines(&final_one, &final_many, "final_state.csv");
}

//! `[[inlets]]`: batches of new spheres entering during a run. Checked against free fall,
//! where the step each batch enters at and every sphere's velocity since are known in
//! closed form, and, where batches land on each other and a sink drains the box, by what
//! must hold whatever the randomness: spheres enter only where they touch nothing (the
//! overlaps stay those of contacts), fewer enter than are offered once the box fills, and
//! the new spheres' ids lie above the initial ones', and the run is the same bytes on one
//! block and on eight (and, in `tests/distributed.rs`, on
//! workers; in `tests/checkpoint.rs`, through kills and resumptions).

mod common;
use common::{assert_same_lines, run_text};

const G: f64 = 9.81;
const DT: f64 = 1e-5;
/// Spheres per batch, the time between batches (s, not a multiple of DT) and the first.
const COUNT: u64 = 8;
const EVERY: f64 = 0.001_234_5;
const START: f64 = 0.000_5;
const STEPS: u64 = 2000;
/// Entry velocity (m/s): downwards fast enough to leave the 2 mm box before the next batch.
const VZ: f64 = -2.0;

fn fall_text(blocks: [u32; 3]) -> String {
    format!(
        r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [0.01, 0.01, 0.1]

[materials.glass]
density = 2500.0

[[inlets]]
name = "feed"
min = [0.0, 0.0, 0.097]
max = [0.01, 0.01, 0.099]
radius = {{ distribution = "uniform", min = 0.0003, max = 0.0005 }}
count = {COUNT}
every = {EVERY:?}
start = {START:?}
velocity = [0.01, -0.02, {VZ:?}]

[time]
dt = {DT:?}
steps = {STEPS}

[output]
vtk_every = 0
stats_every = 1

[run]
blocks = {blocks:?}
"#
    )
}

/// Runs scene `text` on `threads`, returning `stats.csv` and `final_state.csv` as text.
fn run(text: &str, threads: usize) -> (String, String) {
    let f = run_text(text, threads);
    (f.stats, f.final_state)
}

/// The rows of a CSV text as numbers, by column name.
fn table(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// The first step whose time reaches batch b's.
fn due(b: u64) -> u64 {
    ((START + b as f64 * EVERY) / DT).ceil() as u64
}

#[test]
fn batches_enter_at_their_step_and_fall_freely() {
    let (stats, final_state) = run(&fall_text([1, 1, 1]), 1);
    let (h, rows) = table(&stats);
    let (step, particles, inserted) = (
        col(&h, "step"),
        col(&h, "particles"),
        col(&h, "feed_inserted"),
    );
    let batches_by = |n: u64| (0..).take_while(|&b| due(b) <= n).count() as u64;
    for r in &rows {
        let n = r[step] as u64;
        let want = COUNT * batches_by(n.min(STEPS - 1));
        assert_eq!(r[inserted] as u64, want, "inserted by step {n}");
        assert_eq!(r[particles] as u64, want, "particles at step {n}");
    }
    let batches = batches_by(STEPS - 1);
    assert!(
        batches >= 10,
        "{batches} batches: the test covers too little"
    );

    // Every sphere's velocity at the end in closed form from its batch's entry step
    // (id = b · COUNT + j, no initial spheres): it entered with v(n−½) = the inlet's, so
    // v(N) = v0 + g dt (N − n_b + ½).
    let (fh, spheres) = table(&final_state);
    let (id, vx, vy, vz, z) = (
        col(&fh, "id"),
        col(&fh, "vx"),
        col(&fh, "vy"),
        col(&fh, "vz"),
        col(&fh, "z"),
    );
    assert_eq!(spheres.len() as u64, COUNT * batches);
    for s in &spheres {
        let b = s[id] as u64 / COUNT;
        let k = (STEPS - due(b)) as f64 + 0.5;
        let want = VZ - G * DT * k;
        assert!(
            (s[vz] - want).abs() <= 1e-12 * want.abs(),
            "sphere {} of batch {b}: vz {} against {want}",
            s[id],
            s[vz]
        );
        assert_eq!((s[vx], s[vy]), (0.01, -0.02), "sphere {}", s[id]);
        // It entered with its centre in the box: z fell by the closed-form drop since.
        let kk = (STEPS - due(b)) as f64;
        let drop = -VZ * kk * DT + G * DT * DT * kk * (kk + 1.0) / 2.0;
        let z0 = s[z] + drop;
        assert!(
            (0.097 + 0.0003 - 1e-9..=0.099 - 0.0003 + 1e-9).contains(&z0),
            "sphere {} of batch {b} entered at z = {z0}",
            s[id]
        );
    }
}

fn parse(text: &str) -> grainflow::scene::Scene {
    grainflow::scene::parse_str(text, std::path::Path::new("inlet.toml"), &[])
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn batches_faster_than_the_steps_are_refused() {
    let text = fall_text([1, 1, 1]).replace(&format!("every = {EVERY:?}"), "every = 5e-6");
    let scene = parse(&text);
    let e = grainflow::sim::plan::plan(&scene, 1).expect_err("every < dt accepted");
    assert!(
        e.to_string().contains("inlets[0].every = 0.000005 s"),
        "{e}"
    );
}

#[test]
fn free_fall_from_an_inlet_is_the_same_bytes_on_any_blocks() {
    let one = run(&fall_text([1, 1, 1]), 1);
    let many = run(&fall_text([2, 2, 4]), 2);
    assert_same_lines(&one.0, &many.0, "stats.csv");
    assert_same_lines(&one.1, &many.1, "final_state.csv");
}

/// A feed by mass (`mass_rate` instead of `count`) in free fall, where every sphere offered
/// enters. Batch b holds round((b + 1) ν) − round(b ν) spheres, ν = `mass_rate × every`
/// over the mean sphere mass (here from E[r³] = (max⁴ − min⁴) / (4 (max − min)) of the
/// uniform radii), so the counts add up to the rate; with equal spheres the mass fed by
/// every batch's step is within half a sphere of `mass_rate` × its time. The bytes are the
/// same on 2×2×4 blocks.
#[test]
fn a_feed_by_mass_follows_its_rate() {
    let rate = 0.004;
    let target = rate * EVERY;
    let uniform = "radius = { distribution = \"uniform\", min = 0.0003, max = 0.0005 }";
    for equal in [false, true] {
        let text = |blocks| {
            let t = fall_text(blocks).replace(
                &format!("count = {COUNT}"),
                &format!("mass_rate = {rate:?}"),
            );
            if equal {
                t.replace(uniform, "radius = 0.0004")
            } else {
                t
            }
        };
        let (stats, final_state) = run(&text([1, 1, 1]), 1);
        let (h, rows) = table(&stats);
        let (step, inserted, mass) = (
            col(&h, "step"),
            col(&h, "feed_inserted"),
            col(&h, "feed_inserted_mass"),
        );
        let at = |n: u64, c: usize| {
            rows.iter()
                .find(|r| r[step] as u64 == n)
                .map(|r| r[c])
                .unwrap_or_else(|| panic!("no row at step {n}"))
        };
        let (lo, hi) = if equal {
            (0.0004f64, 0.0004f64)
        } else {
            (0.0003f64, 0.0005)
        };
        let mean_cube = if equal {
            lo.powi(3)
        } else {
            (hi.powi(4) - lo.powi(4)) / (4.0 * (hi - lo))
        };
        let sphere = |r3: f64| 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r3;
        let nu = target / sphere(mean_cube);
        let mut b = 0u64;
        while due(b) < STEPS - 1 {
            let n = due(b);
            let want = ((b + 1) as f64 * nu).round();
            assert_eq!(at(n, inserted), want, "spheres fed by batch {b}");
            if equal {
                let fed = at(n, mass);
                let wanted = (b + 1) as f64 * target;
                assert!(
                    (fed - wanted).abs() <= 0.5 * sphere(lo.powi(3)) * (1.0 + 1e-12),
                    "batch {b}: {fed:e} kg fed for {wanted:e} kg"
                );
            }
            b += 1;
        }
        assert!(b >= 10, "{b} batches");
        eprintln!("{b} batches of {nu:.4} spheres on average (equal radii: {equal})");
        let many = run(&text([2, 2, 4]), 2);
        assert_same_lines(&stats, &many.0, "stats.csv");
        assert_same_lines(&final_state, &many.1, "final_state.csv");
    }
}

/// A box holding 150 spheres at the start, fed from the top with batches of 60 spheres every
/// 10 ms, each batch landing on the last, and drained through a hole in the floor
/// (friction, tangential springs, rolling resistance).
fn feed_text(blocks: [u32; 3]) -> String {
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
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.02, 0.02, 0.04]

[[particles]]
type = "random_box"
min = [0.0, 0.0, 0.002]
max = [0.02, 0.02, 0.02]
count = 150
radius = {{ distribution = "uniform", min = 0.0006, max = 0.0009 }}

[[inlets]]
name = "feed"
min = [0.0, 0.0, 0.03]
max = [0.02, 0.02, 0.04]
radius = {{ distribution = "uniform", min = 0.0006, max = 0.0009 }}
count = 60
every = 0.01
velocity = [0.0, 0.0, -0.2]

[[sinks]]
name = "drain"
min = [0.006, 0.006, -0.001]
max = [0.014, 0.014, 0.0012]

[time]
dt_fraction = 0.2
end = 0.12

[output]
vtk_every = 0
stats_every = 500

[run]
seed = 3
blocks = {blocks:?}
"#
    )
}

#[test]
fn a_box_fed_and_drained_is_the_same_bytes_on_any_blocks() {
    let (stats, final_one) = run(&feed_text([1, 1, 1]), 1);
    let (stats_many, final_many) = run(&feed_text([2, 2, 2]), 2);
    let (h, rows) = table(&stats);
    let last = rows.last().expect("rows");
    let (inserted, removed, particles, overlap) = (
        last[col(&h, "feed_inserted")] as u64,
        last[col(&h, "drain_removed")] as u64,
        last[col(&h, "particles")] as u64,
        col(&h, "max_overlap_ratio"),
    );
    let offered = 60 * 12;
    eprintln!("{inserted} of {offered} spheres entered, {removed} drained, {particles} left");
    assert_eq!(
        150 + inserted - removed,
        particles,
        "the counts do not add up"
    );
    // The new spheres' ids lie above the initial ones', all distinct.
    let (fh, spheres) = table(&final_one);
    let ids: Vec<u64> = spheres.iter().map(|s| s[col(&fh, "id")] as u64).collect();
    let distinct: std::collections::BTreeSet<u64> = ids.iter().copied().collect();
    assert_eq!(distinct.len(), ids.len(), "repeated ids in final_state.csv");
    let new = ids.iter().filter(|&&i| i >= 150).count() as u64;
    assert!(
        new > 0 && new <= inserted,
        "{new} spheres with inserted ids"
    );
    assert!(removed > 0, "nothing drained");
    assert!(
        inserted < offered && inserted > offered / 2,
        "{inserted} of {offered} entered: the batches should land on each other"
    );
    // A sphere let in where it overlapped another would show as an overlap of tens of per
    // cent; contacts here stay near 1 %.
    let worst = rows.iter().map(|r| r[overlap]).fold(0.0, f64::max);
    assert!(
        worst < 0.05,
        "overlap {worst} of a radius: a sphere entered inside another"
    );
    assert_eq!(final_one.lines().count() as u64 - 1, particles);
    assert_eq!(stats, stats_many, "stats.csv depends on the blocks");
    assert_eq!(
        final_one, final_many,
        "final_state.csv depends on the blocks"
    );
}

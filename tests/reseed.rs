//! A run's `final_state.csv` seeds a new scene as a `type = "csv"` source: a settled
//! polydisperse pile of two materials is written, read back bit for bit (positions,
//! velocities, spins, radii, materials), refused without `max_overlap` (a settled pile's
//! spheres overlap), and, run on from the file, stays where it settled.
//!
//! Figures are printed (`cargo test --release --test reseed -- --nocapture`).

mod common;
use common::opts;

use grainflow::output::FinalState;
use grainflow::scene::{self, Scene};
use grainflow::sim;

/// 400 spheres of two materials and radii 0.4–0.6 mm dropped into a 6 mm × 6 mm × 40 mm box; `{}`
/// is the particle source.
const SCENE: &str = r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [0.006, 0.006, 0.04]

[materials.glass]
density = 2500.0
kn = 500.0
restitution = 0.3
friction = 0.5

[materials.steel]
density = 7800.0
kn = 500.0
restitution = 0.3
friction = 0.3

[[walls]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.006, 0.006, 0.04]
material = "glass"

{}

[time]
dt = 1e-5
steps = 30000

[output]
vtk_every = 0
stats_every = 0

[run]
blocks = [1, 1, 2]
"#;

const POUR: &str = r#"[[particles]]
type = "random_box"
material = "glass"
count = 300
radius = { distribution = "uniform", min = 0.0004, max = 0.0006 }
min = [0.0, 0.0, 0.0]
max = [0.006, 0.006, 0.04]

[[particles]]
type = "random_box"
material = "steel"
count = 100
radius = 0.0005
min = [0.0, 0.0, 0.0]
max = [0.006, 0.006, 0.04]"#;

fn scene_with(dir: &std::path::Path, source: &str) -> Result<Scene, scene::SceneError> {
    scene::parse_str(&SCENE.replace("{}", source), &dir.join("scene.toml"), &[])
}

#[test]
fn a_final_state_seeds_a_new_scene_and_stays_settled() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let mut pour = scene_with(dir.path(), POUR).unwrap_or_else(|e| panic!("{e}"));
    pour.output.dir = dir.path().join("settled");
    let settled = sim::run(&pour, &opts(true)).unwrap_or_else(|e| panic!("{e}"));
    let ke = settled.last_stats.map(|r| r.kinetic()).unwrap_or(f64::NAN);
    eprintln!("settled pile: kinetic energy {ke:e} J");

    let file = "settled/final_state.csv";
    let source = |extra: &str| format!("[[particles]]\ntype = \"csv\"\nfile = \"{file}\"\n{extra}");
    // The settled spheres overlap the walls and each other: refused as a new scene's
    // start unless allowed, and each message says how.
    let refusal = |extra: &str| {
        scene_with(dir.path(), &source(extra))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let walls = refusal("");
    assert!(walls.contains("max_wall_overlap"), "{walls:?}");
    let pairs = refusal("max_wall_overlap = 0.05\n");
    assert!(pairs.contains("max_overlap allows"), "{pairs:?}");
    let reseeded = scene_with(
        dir.path(),
        &source("max_overlap = 0.05\nmax_wall_overlap = 0.05\n"),
    )
    .unwrap_or_else(|e| panic!("{e}"));

    // What the file seeds is the final state, bit for bit.
    let s = &settled.final_state;
    let p = &reseeded.particles;
    assert_eq!(p.len(), s.len());
    assert_eq!(p.material, s.material);
    assert_eq!(s.material.iter().filter(|&&m| m == 1).count(), 100);
    let bits = |v: &[glam::DVec3]| -> Vec<[u64; 3]> {
        v.iter().map(|x| x.to_array().map(f64::to_bits)).collect()
    };
    assert_eq!(bits(&p.x), bits(&s.x));
    assert_eq!(bits(&p.v), bits(&s.v));
    assert_eq!(bits(&p.omega), bits(&s.omega));
    let radius_bits = |v: &[f64]| -> Vec<u64> { v.iter().map(|r| r.to_bits()).collect() };
    assert_eq!(radius_bits(&p.radius), radius_bits(&s.radius));
    // The library reads the file back the same.
    let names = ["glass", "steel"];
    let read =
        FinalState::read_csv(&dir.path().join(file), &names).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(&read, s);

    // Run on from the file. Its tangential springs start from zero (the file holds no
    // contact history), so where friction held a sphere, the pile settles a little further:
    // measured, a median sphere moves 0.3 µm and the farthest 54 µm in 0.05 s (on from the
    // same state with its springs, 1e-11 m and 7 µm). Bounds: the median under 0.2 % and
    // every sphere under 25 % of the smallest radius.
    let mut on = reseeded.clone();
    on.time.steps = Some(5000);
    let after = sim::run(&on, &opts(false)).unwrap_or_else(|e| panic!("{e}"));
    let mut moved: Vec<f64> = (0..s.len())
        .map(|k| (after.final_state.x[k] - s.x[k]).length())
        .collect();
    moved.sort_by(f64::total_cmp);
    let (median, max) = (moved[moved.len() / 2], moved[moved.len() - 1]);
    eprintln!("reseeded pile, 0.05 s on: spheres moved {median:e} m (median), {max:e} m (most)");
    let r_min = 0.0004;
    assert!(
        median < 0.002 * r_min,
        "the median sphere moved {median:e} m"
    );
    assert!(max < 0.25 * r_min, "a sphere moved {max:e} m");
}

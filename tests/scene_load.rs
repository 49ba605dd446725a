//! Loading valid scenes: the examples, defaults, `--set` overrides, and every particle
//! source (lattice positions, random fills, CSV round trip, size distributions).

use std::path::{Path, PathBuf};

use glam::DVec3;
use grainflow::physics::{NormalModel, RollingModel, TangentialModel};
use grainflow::scene::{self, BlocksSpec, Scene, SceneError, TimeStepSpec};
use grainflow::walls::WallShape;

fn parse(text: &str, sets: &[&str]) -> Result<Scene, SceneError> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scene::parse_str(text, Path::new("tests/t.toml"), &sets)
}

fn ok(text: &str) -> Scene {
    parse(text, &[]).unwrap_or_else(|e| panic!("{e}"))
}

const MINIMAL: &str = r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [0.01, 0.01, 0.01]

[materials.glass]
density = 2500

[[particles]]
type = "lattice"
radius = 0.0005
min = [0.0, 0.0, 0.0]
count = [2, 3, 4]

[time]
steps = 1000
"#;

fn examples() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples")
}

#[test]
fn examples_load() {
    let b =
        scene::load(&examples().join("block_settle.toml"), &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(b.particles.len(), 32_000);
    assert_eq!(b.time.steps, Some(2000));
    assert_eq!(b.time.dt, TimeStepSpec::Fixed(5e-6));
    assert_eq!(b.neighbour.skin, 0.0002);
    assert_eq!(b.model.normal, NormalModel::Hooke);
    assert_eq!(b.model.tangential, TangentialModel::History);
    assert_eq!(b.walls.len(), 1);
    assert_eq!(b.output.dir, Path::new("out/block_settle"));

    let p = scene::load(&examples().join("pour.toml"), &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.particles.len(), 2500);
    assert_eq!(p.model.normal, NormalModel::Hertz);
    assert!(p
        .particles
        .radius
        .iter()
        .all(|r| (0.0008..=0.0012).contains(r)));
    let work = p.particles.len() as u64 * p.time.steps.unwrap_or(0);
    assert!(work <= 150_000_000, "pour is {work} particle-steps");

    let t = scene::load(&examples().join("two_sphere_impact.toml"), &[])
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(t.particles.len(), 2);
    assert_eq!(t.particles.x[0], DVec3::new(-0.0015, 0.0, 0.0));
    assert_eq!(t.particles.v[1], DVec3::new(-1.0, 0.0, 0.0));
    assert_eq!(t.gravity, DVec3::ZERO);
    assert_eq!(t.time.steps, Some(20_000), "end / dt = 1e-3 / 5e-8");
    assert_eq!(t.model.tangential, TangentialModel::None);

    let d =
        scene::load(&examples().join("rotating_drum.toml"), &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(d.particles.len(), 2000);
    assert!(matches!(d.walls[0].shape, WallShape::Cylinder { radius, .. } if radius == 0.05));
    assert!(
        matches!(d.walls[0].motion, grainflow::walls::WallMotion::Rotate { omega, .. } if omega == 3.0)
    );

    let h = scene::load(&examples().join("hopper.toml"), &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(h.particles.len(), 3000);
    let WallShape::Cone {
        half_angle, from, ..
    } = h.walls[0].shape
    else {
        panic!("the hopper is not a cone: {:?}", h.walls[0].shape);
    };
    // Degrees in the file, radians in the scene; an outlet of radius 8 mm.
    assert!((half_angle - 30f64.to_radians()).abs() < 1e-15);
    assert!((from * half_angle.tan() - 0.008).abs() < 1e-6);
    assert_eq!(h.walls[1].until, Some(0.4), "the gate");

    // A mesh read relative to the scene file, in millimetres scaled to metres.
    let q =
        scene::load(&examples().join("square_hopper.toml"), &[]).unwrap_or_else(|e| panic!("{e}"));
    let WallShape::Mesh { triangles } = &q.walls[0].shape else {
        panic!("the hopper is not a mesh: {:?}", q.walls[0].shape);
    };
    assert_eq!(triangles.len(), 8);
    let top = triangles
        .iter()
        .flatten()
        .map(|c| c.z)
        .fold(f64::MIN, f64::max);
    let outlet = triangles
        .iter()
        .flatten()
        .map(|c| c.z)
        .fold(f64::MAX, f64::min);
    assert!(
        (top - 0.1).abs() < 1e-15 && (outlet - 0.05).abs() < 1e-15,
        "{outlet} {top}"
    );
    assert_eq!(q.sinks.len(), 1);

    // Empty at the start, fed by an inlet, drained by a sink.
    let f = scene::load(&examples().join("fed_hopper.toml"), &[]).unwrap_or_else(|e| panic!("{e}"));
    assert!(f.particles.is_empty());
    assert_eq!((f.inlets.len(), f.sinks.len()), (1, 1));
    let feed = &f.inlets[0];
    assert_eq!((feed.count, feed.every, feed.start), (80, 0.04, 0.0));
    assert_eq!(feed.until, f64::INFINITY);
    assert!(
        (f.max_radius() - 0.0018).abs() < 1e-15,
        "{}",
        f.max_radius()
    );
}

#[test]
fn defaults_are_filled() {
    let s = ok(MINIMAL);
    assert_eq!(s.gravity, DVec3::new(0.0, 0.0, -9.81));
    let m = &s.materials[0].props;
    assert_eq!(s.materials[0].name, "glass");
    assert_eq!((m.density, m.young, m.poisson), (2500.0, 1e7, 0.3));
    assert_eq!(
        (m.restitution, m.friction, m.rolling_friction),
        (0.9, 0.5, 0.0)
    );
    assert_eq!(
        (m.kn, m.kt, m.tangential_damping_ratio),
        (2000.0, 2000.0 * 2.0 / 7.0, 0.5)
    );
    assert_eq!(s.model.normal, NormalModel::Hooke);
    assert_eq!(s.model.tangential, TangentialModel::History);
    assert_eq!(s.model.rolling, RollingModel::None);
    assert_eq!(s.time.dt, TimeStepSpec::FractionOfCritical(0.2));
    assert_eq!(
        (s.time.steps, s.time.end, s.time.force),
        (Some(1000), None, false)
    );
    assert!((s.neighbour.skin - 0.4 * 0.0005).abs() < 1e-18);
    assert!(!s.neighbour.check);
    assert_eq!(s.output.dir, Path::new("out/t"));
    assert_eq!(
        (s.output.vtk_every, s.output.stats_every),
        (Some(20), Some(10))
    );
    assert!(s.output.final_state);
    assert_eq!(s.run.blocks, BlocksSpec::Auto);
    assert_eq!((s.run.threads, s.run.seed), (0, 0));
    assert_eq!(
        (s.divergence.max_overlap_ratio, s.divergence.energy_growth),
        (0.25, 10.0)
    );
    assert!(s.walls.is_empty());
    assert_eq!(s.particles.id, (0..24).collect::<Vec<u64>>());
}

#[test]
fn auto_models_follow_the_materials() {
    let s = ok(&MINIMAL.replace(
        "density = 2500",
        "density = 2500\nfriction = 0\nrolling_friction = 0.1",
    ));
    assert_eq!(s.model.tangential, TangentialModel::None);
    assert_eq!(s.model.rolling, RollingModel::ConstantTorque);
}

#[test]
fn end_with_fraction_is_resolved_by_the_engine() {
    let mut s = ok(&MINIMAL.replace("steps = 1000", "end = 0.01"));
    assert_eq!((s.time.steps, s.time.end), (None, Some(0.01)));
    assert_eq!(s.output.vtk_every, None);
    assert_eq!(s.resolve_steps(5e-6), 2000);
    assert_eq!(s.time.steps, Some(2000));
    assert_eq!(
        (s.output.vtk_every, s.output.stats_every),
        (Some(40), Some(20))
    );
    let s = ok(&MINIMAL.replace("steps = 1000", "end = 0.01\ndt = 3e-6"));
    assert_eq!(s.time.steps, Some(3334));
}

const TWO_MATERIALS: &str = r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [0.01, 0.01, 0.01]

[materials.glass]
density = 2500
[materials.steel]
density = 7800

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 2.0]
material = "glass"

[[walls]]
type = "cylinder"
point = [0.005, 0.005, 0.0]
axis = [0.0, 0.0, 1.0]
radius = 0.01
material = "glass"
rotate = { origin = [0.005, 0.005, 0.02], axis = [0.0, 0.0, -1.0], omega = 3.0 }

[[particles]]
type = "lattice"
material = "steel"
radius = 0.0005
min = [0.0, 0.0, 0.0]
count = [2, 2, 2]

[time]
dt_fraction = 0.2
steps = 100
"#;

#[test]
fn materials_and_walls() {
    let s = ok(TWO_MATERIALS);
    assert_eq!(
        s.materials
            .iter()
            .map(|m| m.name.as_str())
            .collect::<Vec<_>>(),
        ["glass", "steel"]
    );
    assert!(s.particles.material.iter().all(|&m| m == 1));
    assert_eq!(s.walls[0].name, "wall0");
    assert!(matches!(s.walls[0].shape, WallShape::Plane { normal, .. } if normal == DVec3::Z));
    assert!(
        matches!(s.walls[1].motion, grainflow::walls::WallMotion::Rotate { omega, .. } if omega == 3.0)
    );
    assert!(
        matches!(s.walls[1].shape, WallShape::Cylinder { axis, radius, .. } if axis == DVec3::Z && radius == 0.01)
    );
}

#[test]
fn overrides_change_the_right_values() {
    let s = parse(
        TWO_MATERIALS,
        &[
            "time.dt_fraction=0.1",
            "materials.glass.friction=0",
            "materials.steel.friction=0",
            "run.blocks=[2,2,2]",
            "contact.normal=hertz",
            "walls.0.material=steel",
            "walls[1].name=drum",
            "run.seed=7",
        ],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.time.dt, TimeStepSpec::FractionOfCritical(0.1));
    assert_eq!(s.materials[0].props.friction, 0.0);
    assert_eq!(s.model.tangential, TangentialModel::None);
    assert_eq!(s.run.blocks, BlocksSpec::Grid([2, 2, 2]));
    assert_eq!(s.model.normal, NormalModel::Hertz);
    assert_eq!(s.walls[0].material, 1);
    assert_eq!(s.walls[1].name, "drum");
    assert_eq!(s.run.seed, 7);
    // An exclusive key replaces its partner instead of conflicting with it.
    let s =
        parse(TWO_MATERIALS, &["time.dt=1e-6", "time.end=0.001"]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.time.dt, TimeStepSpec::Fixed(1e-6));
    assert_eq!(s.time.steps, Some(1000));
}

#[test]
fn bad_overrides_fail_with_the_argument_named() {
    let cases: &[(&str, &[&str])] = &[
        (
            "time.dtt=1",
            &[
                "from --set",
                "unknown key time.dtt",
                "did you mean time.dt?",
            ],
        ),
        (
            "walls.5.material=steel",
            &["--set walls.5.material=steel", "index 5 does not exist"],
        ),
        ("time.steps.x=3", &["--set time.steps.x=3", "not a table"]),
        (
            "materials.glass.restitution=1.3",
            &[
                "from --set",
                "materials.glass.restitution = 1.3",
                "must be in (0, 1]",
            ],
        ),
        (
            "contact.normal=hretz",
            &[
                "contact.normal = \"hretz\"",
                "\"hooke\", \"hertz\"",
                "did you mean \"hertz\"",
            ],
        ),
        ("noequals", &["--set noequals", "expected key=value"]),
        ("run.blocks=[2,2]", &["run.blocks = [2,2]"]),
        (
            "time.steps=ten",
            &["time.steps = \"ten\"", "expected an integer"],
        ),
    ];
    for (arg, wants) in cases {
        let e = parse(TWO_MATERIALS, &[arg]).expect_err(arg).to_string();
        assert!(e.starts_with("tests/t.toml: "), "{e}");
        for w in *wants {
            assert!(e.contains(w), "--set {arg}: {e:?} lacks {w:?}");
        }
    }
}

#[test]
fn errors_carry_line_numbers() {
    let text = MINIMAL.replace("density = 2500", "density = 2500\nrestitution = 1.3");
    let e = parse(&text, &[]).expect_err("restitution").to_string();
    assert_eq!(
        e,
        "tests/t.toml: line 8: materials.glass.restitution = 1.3: must be in (0, 1]"
    );
}

#[test]
fn lattice_positions_and_counts_are_exact() {
    let s = ok(&MINIMAL.replace(
        "count = [2, 3, 4]",
        "count = [2, 3, 4]\nspacing = 0.0015\nvelocity = [1, 2, 3]",
    ));
    let p = &s.particles;
    assert_eq!(p.len(), 24);
    let mut n = 0;
    for k in 0..4 {
        for j in 0..3 {
            for i in 0..2 {
                let want = DVec3::splat(0.0005) + 0.0015 * DVec3::new(i as f64, j as f64, k as f64);
                assert_eq!(p.x[n], want, "particle {n}");
                assert_eq!(p.radius[n], 0.0005);
                assert_eq!(p.v[n], DVec3::new(1.0, 2.0, 3.0));
                n += 1;
            }
        }
    }
}

#[test]
fn lattice_jitter_stays_in_the_gap_and_follows_the_seed() {
    let text = MINIMAL.replace(
        "count = [2, 3, 4]",
        "count = [4, 4, 4]\nspacing = 0.002\njitter = 0.9",
    );
    let a = ok(&text);
    let b = ok(&text);
    let c = parse(&text, &["run.seed=1"]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(a.particles, b.particles);
    assert_ne!(a.particles.x, c.particles.x);
    for (n, x) in a.particles.x.iter().enumerate() {
        let (i, j, k) = (n % 4, (n / 4) % 4, n / 16);
        let ideal = DVec3::splat(0.0005) + 0.002 * DVec3::new(i as f64, j as f64, k as f64);
        let d = *x - ideal;
        assert!(
            d.min_element() >= 0.0 && d.max_element() < 0.9 * 0.001,
            "particle {n} moved {d}"
        );
    }
}

const RANDOM: &str = r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [0.02, 0.02, 0.04]

[materials.glass]
density = 2500

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.001]
normal = [0.0, 0.0, 1.0]

[[particles]]
type = "lattice"
radius = 0.0005
min = [0.0, 0.0, 0.001]
count = [20, 20, 2]

[[particles]]
type = "random_box"
radius = { distribution = "uniform", min = 0.0004, max = 0.0008 }
min = [0.0, 0.0, 0.0]
max = [0.02, 0.02, 0.02]
count = 1500

[[particles]]
type = "random_cylinder"
radius = 0.0006
base = [0.01, 0.01, 0.02]
axis = "z"
radius_cyl = 0.008
height = 0.02
count = 800

[time]
steps = 10
"#;

fn assert_valid_packing(s: &Scene) {
    let p = &s.particles;
    for i in 0..p.len() {
        let (x, r) = (p.x[i], p.radius[i]);
        assert!(
            (x - s.domain_min).min_element() >= r && (s.domain_max - x).min_element() >= r,
            "{i} outside"
        );
        for j in 0..i {
            let d = (x - p.x[j]).length();
            assert!(d >= (r + p.radius[j]) * (1.0 - 1e-9), "{i} and {j} overlap");
        }
    }
}

#[test]
fn random_fills_are_deterministic_inside_and_non_overlapping() {
    let a = ok(RANDOM);
    let b = ok(RANDOM);
    let c = parse(RANDOM, &["run.seed=99"]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(a.particles.len(), 800 + 1500 + 800);
    assert_eq!(a.particles, b.particles);
    assert_ne!(a.particles.x[800..], c.particles.x[800..]);
    assert_eq!(
        a.particles.x[..800],
        c.particles.x[..800],
        "the lattice has no jitter"
    );
    assert_valid_packing(&a);
    assert_valid_packing(&c);
    for x in &a.particles.x[2300..] {
        let rho = ((x.x - 0.01).powi(2) + (x.y - 0.01).powi(2)).sqrt();
        assert!(rho <= 0.008 - 0.0006 + 1e-12 && x.z >= 0.0206 - 1e-12 && x.z <= 0.0394 + 1e-12);
    }
    // The plane wall at z = 1 mm keeps random particles above it.
    assert!(a.particles.x[800..2300]
        .iter()
        .zip(&a.particles.radius[800..2300])
        .all(|(x, r)| x.z - 0.001 >= *r));
}

#[test]
fn size_distributions_stay_in_bounds() {
    let base = RANDOM
        .split("[[particles]]\ntype = \"random_cylinder\"")
        .next()
        .unwrap_or(RANDOM)
        .to_string()
        + "[time]\nsteps = 10\n";
    let uniform = ok(&base
        .replace("count = 1500", "count = 4000")
        .replace("max = [0.02, 0.02, 0.04]", "max = [0.04, 0.04, 0.04]")
        .replace("max = [0.02, 0.02, 0.02]", "max = [0.04, 0.04, 0.04]"));
    let r = &uniform.particles.radius[800..];
    assert!(r.iter().all(|r| (0.0004..=0.0008).contains(r)));
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    assert!((mean - 0.0006).abs() < 0.02 * 0.0006, "uniform mean {mean}");

    let normal = ok(&base.replace(
        "{ distribution = \"uniform\", min = 0.0004, max = 0.0008 }",
        "{ distribution = \"normal\", mean = 0.0006, std = 0.0001, min = 0.0005, max = 0.00075 }",
    ));
    let r = &normal.particles.radius[800..];
    assert!(r.iter().all(|r| (0.0005..=0.00075).contains(r)));
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    assert!((mean - 0.0006).abs() < 0.05 * 0.0006, "normal mean {mean}");

    let discrete = ok(&base.replace(
        "{ distribution = \"uniform\", min = 0.0004, max = 0.0008 }",
        "{ distribution = \"discrete\", values = [0.0004, 0.0007], weights = [3, 1] }",
    ));
    let r = &discrete.particles.radius[800..];
    let big = r.iter().filter(|&&r| r == 0.0007).count();
    assert_eq!(big + r.iter().filter(|&&r| r == 0.0004).count(), r.len());
    assert!(
        (big as f64 / r.len() as f64 - 0.25).abs() < 0.04,
        "{big} of {}",
        r.len()
    );
    assert_valid_packing(&discrete);
}

#[test]
fn csv_round_trip() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let mut s = ok(RANDOM);
    for (i, v) in s.particles.v.iter_mut().enumerate() {
        *v = DVec3::new(i as f64 * 0.1, -1.0 / 3.0, 1e-300);
    }
    s.particles.omega[5] = DVec3::new(7.0, -0.0, std::f64::consts::PI);
    let mut file =
        std::fs::File::create(dir.path().join("state.csv")).unwrap_or_else(|e| panic!("{e}"));
    scene::write_csv(&s.particles, &s.materials, &mut file).unwrap_or_else(|e| panic!("{e}"));
    drop(file);
    let text = RANDOM
        .split("[[particles]]")
        .next()
        .unwrap_or("")
        .to_string()
        + "[[particles]]\ntype = \"csv\"\nfile = \"state.csv\"\n[time]\nsteps = 10\n";
    let back = scene::parse_str(&text, &dir.path().join("restart.toml"), &[])
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back.particles, s.particles);
}

#[test]
fn csv_optional_columns_take_the_source_defaults() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    std::fs::write(
        dir.path().join("p.csv"),
        "# two spheres\nx, y, z, radius, vz, material\n0.001,0.001,0.001,0.0005,-1,steel\n\n0.003,0.001,0.001,0.0005,2,glass\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let text = TWO_MATERIALS.split("[[particles]]").next().unwrap_or("").to_string()
        + "[[particles]]\ntype = \"csv\"\nfile = \"p.csv\"\nvelocity = [5, 0, 0]\n[time]\nsteps = 10\n";
    let s =
        scene::parse_str(&text, &dir.path().join("s.toml"), &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.particles.material, vec![1, 0]);
    assert_eq!(
        s.particles.v,
        vec![DVec3::new(5.0, 0.0, -1.0), DVec3::new(5.0, 0.0, 2.0)]
    );
    assert_eq!(s.particles.x[1], DVec3::new(0.003, 0.001, 0.001));
}

#[test]
fn explicit_blocks_that_fit_are_accepted() {
    // halo = 2 × 0.5 mm + 0.2 mm = 1.2 mm; the domain is 10 mm wide: 8 blocks fit.
    let s = parse(MINIMAL, &["run.blocks=[8,1,1]"]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.run.blocks, BlocksSpec::Grid([8, 1, 1]));
    let e = parse(MINIMAL, &["run.blocks=[9,1,1]"])
        .expect_err("too narrow")
        .to_string();
    assert!(e.contains("use at most 8 blocks along x"), "{e}");
    assert!(e.contains("narrower than the halo width 1.2 mm"), "{e}");
}

//! Triangle-mesh walls (STL files) against closed-form mechanics and against the analytic
//! plane they approximate:
//!
//! - a sphere resting on a triangulated floor carries its weight on one normal spring
//!   wherever it sits: over a triangle, next to an edge (where the neighbour's edge is in
//!   reach too), over an edge, over a corner six triangles share, on a pyramid's apex —
//!   each place is felt once;
//! - a sphere launched sliding across the triangulated floor rolls off at 5/7 of its launch
//!   speed (angular momentum about the contact point is kept) and stays at the plane's
//!   height as it crosses edges;
//! - a pour onto a triangulated V-shaped trough gives the same bits on one block and one
//!   thread as on eight blocks and two threads;
//! - a turning mesh: a square floor turning about its normal drags a sphere to 2/7 of the
//!   surface's speed as a plane turntable does; a turning blade strikes a sphere at rest
//!   and sends it off at (1 + e) times its own speed at the contact; a paddle stirring a bed
//!   misses no contact (every list checked against brute force) and gives the same bits on
//!   any blocks.
//!
//! Every figure is printed (`cargo test --release --test physics_mesh -- --nocapture`).

mod common;
use common::{assert_rel, opts, sphere};
use std::fmt::Write as _;
use std::path::Path;

use glam::DVec3;
use grainflow::scene::{self, Scene};
use grainflow::sim::{self, RunSummary};

const G: f64 = 9.81;

/// Material and contact sections (Hooke, kn = 1e4 N/m, restitution 0.3).
const BALL: &str = "[materials.ball]\ndensity = 2500.0\nkn = 1e4\nrestitution = 0.3\n\
                    friction = 0.5\n\n[contact]\nnormal = \"hooke\"\ntangential = \"history\"\n\n";

/// An ASCII STL file of `triangles`.
fn stl(triangles: &[[DVec3; 3]]) -> String {
    let mut s = String::from("solid test\n");
    for t in triangles {
        s.push_str("facet normal 0 0 0\nouter loop\n");
        for c in t {
            let _ = writeln!(s, "vertex {:?} {:?} {:?}", c.x, c.y, c.z);
        }
        s.push_str("endloop\nendfacet\n");
    }
    s + "endsolid test\n"
}

/// The square `[-l, l]²` at height `z`, cut into `n × n` cells of two triangles each, all
/// cut along the same diagonal (so an inside corner is shared by six triangles).
fn floor(l: f64, n: usize, z: f64) -> Vec<[DVec3; 3]> {
    let h = 2.0 * l / n as f64;
    let at = |i: usize, j: usize| DVec3::new(-l + h * i as f64, -l + h * j as f64, z);
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            out.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            out.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    out
}

/// The scene `text` read as if from a file beside `mesh.stl`, which holds `triangles`.
fn load_with_mesh(dir: &Path, text: &str, triangles: &[[DVec3; 3]]) -> Scene {
    std::fs::write(dir.join("mesh.stl"), stl(triangles)).expect("write the mesh");
    scene::parse_str(text, &dir.join("scene.toml"), &[])
        .unwrap_or_else(|e| panic!("test scene rejected: {e}\n{text}"))
}

fn run(scene: &Scene, threads: usize) -> RunSummary {
    let mut o = opts(false);
    o.threads = Some(threads);
    sim::run(scene, &o).unwrap_or_else(|e| panic!("run failed: {e}"))
}

/// A sphere (r = 5 mm, m = 1.31 g) released 1 nm above the mesh, left for 0.1 s (the damped
/// normal oscillation, period 2.3 ms, is gone): its overlap is m g / kn = 1.28 µm within
/// 1 % if one spring carries it (two would halve it, six sixth it), and it stays on its
/// vertical line (a neighbour's edge pushes sideways).
#[test]
fn a_sphere_resting_on_a_mesh_feels_each_place_once() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let r = 0.005f64;
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    // Cells of 5 mm; the corner (0, 0) is shared by six triangles, the edge x = 0 by two.
    let grid = floor(0.02, 8, 0.0);
    // A square pyramid, 4 mm high on a 10 mm base, its apex at the origin's top.
    let apex = DVec3::new(0.0, 0.0, 0.004);
    let base = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .map(|(x, y)| DVec3::new(0.005 * x, 0.005 * y, 0.0));
    let pyramid: Vec<[DVec3; 3]> = (0..4).map(|k| [base[k], base[(k + 1) % 4], apex]).collect();
    // Inside the square (1.25, 3.75) mm from the corner, the triangle below is inside; 50 µm
    // from the edge x = 5 mm, the neighbour's edge is within the sphere's reach too (closer
    // than √(2 r δ) = 113 µm).
    let places = [
        ("over a triangle", &grid, DVec3::new(0.00125, 0.00375, 0.0)),
        (
            "50 µm from an edge",
            &grid,
            DVec3::new(0.00495, 0.00375, 0.0),
        ),
        ("over an edge", &grid, DVec3::new(0.0, 0.0025, 0.0)),
        ("over a corner of six", &grid, DVec3::ZERO),
        ("on a pyramid's apex", &pyramid, apex),
    ];
    for (what, mesh, at) in places {
        let centre = at + DVec3::new(0.0, 0.0, r + 1e-9);
        let text = format!(
            "[domain]\nmin = [-0.02, -0.02, -0.01]\nmax = [0.02, 0.02, 0.03]\n\
             gravity = [0.0, 0.0, -9.81]\n\n{BALL}\
             [[walls]]\ntype = \"mesh\"\nfile = \"mesh.stl\"\n\n{}\
             [time]\ndt = 1e-5\nsteps = 10000\n",
            sphere(centre, r, DVec3::ZERO)
        );
        let s = run(&load_with_mesh(dir.path(), &text, mesh), 1);
        let x = s.final_state.x[0];
        assert_rel(what, at.z + r - x.z, m * G / 1e4, 0.01);
        let drift = (x - centre).truncate().length();
        assert!(
            drift < 1e-12,
            "{what}: the sphere moved sideways by {drift:e} m"
        );
    }
}

/// A sphere (r = 2 mm) set down sliding at V = 0.2 m/s along (1, 0.3) on a floor of 5 mm
/// cells, μ = 0.5: friction slows and spins it until it rolls at 5/7 V (angular momentum
/// about the contact point is kept whatever the friction does), after 2 V /(7 μ g) = 12 ms;
/// it then crosses a cell every 25 ms or so. At 0.15 s: speed 5/7 V and |ω| r = 5/7 V
/// within 1 %, and its height the same as on the analytic plane z = 0 within 1 nm (so
/// edges are no bumps).
#[test]
fn a_sphere_launched_on_a_mesh_rolls_off_at_five_sevenths_as_on_a_plane() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let r = 0.002f64;
    let v0 = DVec3::new(1.0, 0.3, 0.0).normalize() * 0.2;
    let centre = DVec3::new(-0.04, -0.012, r + 1e-9);
    let scene = |wall: &str| {
        format!(
            "[domain]\nmin = [-0.05, -0.05, -0.01]\nmax = [0.05, 0.05, 0.02]\n\
             gravity = [0.0, 0.0, -9.81]\n\n{BALL}{wall}\n{}\
             [time]\ndt = 1e-5\nsteps = 15000\n",
            sphere(centre, r, v0)
        )
    };
    let mesh_wall = "[[walls]]\ntype = \"mesh\"\nfile = \"mesh.stl\"\n";
    let plane_wall = "[[walls]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0, 0, 1]\n";
    let on_mesh = run(
        &load_with_mesh(dir.path(), &scene(mesh_wall), &floor(0.05, 20, 0.0)),
        1,
    );
    let on_plane = run(&load_with_mesh(dir.path(), &scene(plane_wall), &[]), 1);
    let (x, v, w) = (
        on_mesh.final_state.x[0],
        on_mesh.final_state.v[0],
        on_mesh.final_state.omega[0],
    );
    let crossed = (x - centre).truncate().length() / 0.005;
    eprintln!("mesh roll: {crossed:.1} cells crossed, at {x}, v {v}");
    assert!(crossed > 4.0, "the sphere crossed only {crossed:.1} cells");
    assert_rel("rolling speed on a mesh", v.length(), 5.0 / 7.0 * 0.2, 0.01);
    assert_rel("spin on a mesh", w.length() * r, 5.0 / 7.0 * 0.2, 0.01);
    let dz = (x.z - on_plane.final_state.x[0].z).abs();
    eprintln!("height against the plane's: {dz:e} m");
    assert!(dz < 1e-9, "height differs from the plane's by {dz:e} m");
}

/// 300 spheres poured into a V-shaped trough of 2 × 2 × 6 × 6 triangles (two 45° sides
/// meeting along y), closed by a box: the final state bit for bit the same on 1 block and
/// 1 thread as on 2×2×2 blocks and 2 threads, with spheres crossing blocks.
#[test]
fn a_pour_on_a_mesh_gives_the_same_bits_on_any_blocks() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let side = |sign: f64| {
        floor(0.01, 6, 0.0)
            .into_iter()
            .map(|t| {
                t.map(|c| {
                    // x in [0, 0.01] on each side of x = 0.01, rising at 45°.
                    let u = (c.x + 0.01) / 2.0;
                    DVec3::new(0.01 + sign * u, c.y + 0.01, 0.002 + u)
                })
            })
            .collect::<Vec<_>>()
    };
    let trough: Vec<[DVec3; 3]> = side(1.0).into_iter().chain(side(-1.0)).collect();
    let text = "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.02, 0.02, 0.03]\n\
                gravity = [0.0, 0.0, -9.81]\n\n\
                [materials.glass]\ndensity = 2500.0\nkn = 400.0\nrestitution = 0.6\n\
                friction = 0.5\n\n[contact]\nnormal = \"hooke\"\n\n\
                [[walls]]\nname = \"trough\"\ntype = \"mesh\"\nfile = \"mesh.stl\"\n\n\
                [[walls]]\ntype = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.02, 0.02, 0.03]\n\n\
                [[particles]]\ntype = \"random_box\"\nmin = [0.001, 0.001, 0.013]\n\
                max = [0.019, 0.019, 0.029]\ncount = 300\n\
                radius = { distribution = \"uniform\", min = 0.0004, max = 0.0006 }\n\n\
                [time]\ndt_fraction = 0.15\nsteps = 8000\n\n[run]\nseed = 3\n";
    let scene = load_with_mesh(dir.path(), text, &trough);
    let a = common::assert_same_bits_on_blocks(&scene, [2, 2, 2], "pour into a trough");
    // The trough holds them: nothing below its bottom line (z = 2 mm) but what slipped
    // between its sides and the box (none: the sides meet the box's walls).
    let lowest = a
        .final_state
        .x
        .iter()
        .map(|x| x.z)
        .fold(f64::INFINITY, f64::min);
    eprintln!("trough: lowest centre at z = {lowest:.5} m");
    assert!(
        lowest > 0.002,
        "a sphere fell through the trough (z = {lowest})"
    );
}

/// A square floor of 5 × 5 m (32 triangles) turning at ω = 0.02 rad/s about the vertical
/// axis through its centre, a sphere (r = 5 mm) set on it at rest 5 m from the axis
/// (V = 0.1 m/s under it): friction drags it to 2/7 V and spins it to |ω| r = 5/7 V, as on
/// a turning plane (see `physics_walls`), while the triangles under it turn by 1.2 mrad
/// (6 mm at the sphere); measured at 0.06 s, asserted within 1 %, and its height within
/// 1 nm of its resting height on the plane.
#[test]
fn a_turning_mesh_floor_drags_a_sphere_as_a_turntable_does() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let (r, omega, lever) = (0.005f64, 0.02, 5.0);
    let v_surface = omega * lever;
    let centre = DVec3::new(lever, 0.0, r + 1e-9);
    let text = format!(
        "[domain]\nmin = [4.9, -0.1, -0.01]\nmax = [5.1, 0.1, 0.03]\n\
         gravity = [0.0, 0.0, -9.81]\n\n{BALL}\
         [[walls]]\ntype = \"mesh\"\nfile = \"mesh.stl\"\n\
         rotate = {{ origin = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], omega = {omega:?} }}\n\n{}\
         [time]\ndt = 1e-5\nsteps = 6000\n",
        sphere(centre, r, DVec3::ZERO)
    );
    let s = run(&load_with_mesh(dir.path(), &text, &floor(6.0, 4, 0.0)), 1);
    let (x, v, w) = (
        s.final_state.x[0],
        s.final_state.v[0],
        s.final_state.omega[0],
    );
    eprintln!("mesh turntable: at {x}, v {v}, omega {w}");
    assert_rel(
        "speed on a turning mesh",
        v.length(),
        2.0 / 7.0 * v_surface,
        0.01,
    );
    assert!(
        v.y > 0.0 && v.x.abs() < 0.01 * v.y,
        "dragged along the surface: {v}"
    );
    assert_rel(
        "spin on a turning mesh",
        w.length() * r,
        5.0 / 7.0 * v_surface,
        0.01,
    );
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let sunk = r - x.z;
    assert!(
        (sunk - m * G / 1e4).abs() < 1e-9,
        "the sphere sank {sunk:e} m into a floor that turns in its own plane"
    );
}

/// A flat blade (the plane y = 0 from x = 10 to 90 mm, 2 triangles) turning at 1 rad/s
/// about the z axis, no gravity, no friction, restitution 0.5; a sphere (r = 2 mm) at rest
/// at (50, 10) mm, ahead of it. The blade reaches it at θ = φ − asin(r/R) = 0.158 rad,
/// its contact point R cos(φ − θ) = 51.0 mm from the axis moving at V = 51.0 mm/s, and
/// sends it off along the blade's normal at (1 + e) V (the contact lasts 0.3 ms, in which
/// the blade turns by 0.3 mrad): speed and direction asserted within 1 %, at 0.2 s. The
/// sphere at rest is listed with the blade anew only because the blade moves: without the
/// blade's travel in the lists' validity bound, it would pass through the sphere.
#[test]
fn a_turning_blade_strikes_a_sphere_at_its_own_speed_times_one_plus_e() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let r = 0.002f64;
    let centre = DVec3::new(0.05, 0.01, 0.0);
    let blade = [
        [
            DVec3::new(0.01, 0.0, -0.02),
            DVec3::new(0.09, 0.0, -0.02),
            DVec3::new(0.09, 0.0, 0.02),
        ],
        [
            DVec3::new(0.01, 0.0, -0.02),
            DVec3::new(0.09, 0.0, 0.02),
            DVec3::new(0.01, 0.0, 0.02),
        ],
    ];
    let text = format!(
        "[domain]\nmin = [-0.1, -0.1, -0.03]\nmax = [0.1, 0.1, 0.03]\n\
         gravity = [0.0, 0.0, 0.0]\n\n\
         [materials.ball]\ndensity = 2500.0\nkn = 1e4\nrestitution = 0.5\nfriction = 0.0\n\n\
         [contact]\nnormal = \"hooke\"\n\n\
         [[walls]]\ntype = \"mesh\"\nfile = \"mesh.stl\"\n\
         rotate = {{ origin = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], omega = 1.0 }}\n\n{}\
         [time]\ndt = 1e-6\nsteps = 200000\n",
        sphere(centre, r, DVec3::ZERO)
    );
    let s = run(&load_with_mesh(dir.path(), &text, &blade), 1);
    let v = s.final_state.v[0];
    let (big_r, phi) = (centre.truncate().length(), centre.y.atan2(centre.x));
    let theta = phi - (r / big_r).asin();
    let v_blade = big_r * (phi - theta).cos();
    let normal = DVec3::new(-theta.sin(), theta.cos(), 0.0);
    eprintln!("blade: hit at θ = {theta:.4} rad, blade speed {v_blade:.5} m/s, sphere v {v}");
    assert_rel("speed off a turning blade", v.length(), 1.5 * v_blade, 0.01);
    assert!(
        v.normalize().dot(normal) > 0.9999,
        "sent off along {v}, not the blade's normal {normal}"
    );
}

/// A two-bladed paddle (4 triangles, blades 14 mm long, 10 mm high) turning at 30 rad/s
/// (its tips at 0.42 m/s) in a bed of 250 spheres in a box, with every neighbour list
/// checked against brute force at every step (a missed contact stops the run): the same
/// bits on 1 block and 1 thread as on 2×2×1 blocks and 2 threads.
#[test]
fn a_turning_paddle_misses_no_contact_and_gives_the_same_bits_on_any_blocks() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let c = DVec3::new(0.015, 0.015, 0.0);
    let blade = |sign: f64| {
        let (a, b) = (c, c + DVec3::new(sign * 0.014, 0.0, 0.0));
        let up = DVec3::new(0.0, 0.0, 0.011);
        [
            [a + up * 0.1, b + up * 0.1, b + up],
            [a + up * 0.1, b + up, a + up],
        ]
    };
    let paddle: Vec<[DVec3; 3]> = blade(1.0).into_iter().chain(blade(-1.0)).collect();
    let text = "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.03, 0.03, 0.03]\n\
                gravity = [0.0, 0.0, -9.81]\n\n\
                [materials.glass]\ndensity = 2500.0\nkn = 400.0\nrestitution = 0.6\n\
                friction = 0.5\n\n[contact]\nnormal = \"hooke\"\n\n\
                [[walls]]\nname = \"paddle\"\ntype = \"mesh\"\nfile = \"mesh.stl\"\n\
                rotate = { origin = [0.015, 0.015, 0.0], axis = [0.0, 0.0, 1.0], omega = 30.0 }\n\n\
                [[walls]]\ntype = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.03, 0.03, 0.03]\n\n\
                [[particles]]\ntype = \"random_box\"\nmin = [0.001, 0.001, 0.013]\n\
                max = [0.029, 0.029, 0.029]\ncount = 250\n\
                radius = { distribution = \"uniform\", min = 0.0005, max = 0.0007 }\n\n\
                [time]\ndt_fraction = 0.15\nsteps = 6000\n\n[neighbour]\ncheck = true\n\n\
                [run]\nseed = 4\n";
    let scene = load_with_mesh(dir.path(), text, &paddle);
    let a = common::assert_same_bits_on_blocks(&scene, [2, 2, 1], "stirred bed");
    // The paddle did stir: the bed turns with it (positive angular momentum about its axis).
    let lz: f64 = a
        .final_state
        .x
        .iter()
        .zip(&a.final_state.v)
        .map(|(x, v)| (*x - c).truncate().perp_dot(v.truncate()))
        .sum();
    eprintln!("paddle: bed's L_z / m {lz:.3e} m²/s");
    assert!(lz > 0.0, "the bed does not turn with the paddle");
}

//! Cylinder and cone walls, and walls whose surface moves, against closed-form mechanics:
//!
//! - a sphere at rest at the bottom of a horizontal cylinder carries its weight on the
//!   normal spring (walls are flat to the contact law: R* = r);
//! - a sphere dropped onto a moving surface — a conveyor belt (a plane translating in its
//!   own plane), a turntable (a plane turning about its normal) and a drum (a cylinder
//!   turning about its axis) — is dragged by sliding friction until it rolls without
//!   slip, at 2/7 of the surface's speed;
//! - a sphere slides or rolls down the inside of a hopper's cone as down an incline;
//! - a sphere resting on a gate (a wall removed at a given time) falls freely from then on;
//! - a rotating drum of 300 spheres gives the same bits on one block and one thread as on
//!   eight blocks and two threads (the determinism contract with curved, turning walls).
//!
//! Every figure is printed (`cargo test --release --test physics_walls -- --nocapture`).

mod common;
use common::{assert_rel, opts, v3};
use std::path::Path;

use glam::DVec3;
use grainflow::scene::{self, Scene};
use grainflow::sim::{self, RunSummary};

const G: f64 = 9.81;

fn load(text: &str) -> Scene {
    scene::parse_str(text, Path::new("physics_walls.toml"), &[])
        .unwrap_or_else(|e| panic!("test scene rejected: {e}\n{text}"))
}

fn run(scene: &Scene, threads: usize) -> RunSummary {
    let mut o = opts(false);
    o.threads = Some(threads);
    sim::run(scene, &o).unwrap_or_else(|e| panic!("run failed: {e}"))
}

/// Material and contact sections: restitution 0.3 damps the normal and tangential springs'
/// oscillations within a few milliseconds; kn = 1e4 N/m (Hooke).
const BALL: &str = "[materials.ball]\ndensity = 2500.0\nkn = 1e4\nrestitution = 0.3\n\
                    friction = 0.5\n\n[contact]\nnormal = \"hooke\"\ntangential = \"history\"\n\n";

/// One sphere of radius `r` centred at `centre`, at rest.
fn sphere(centre: DVec3, r: f64) -> String {
    format!(
        "[[particles]]\ntype = \"lattice\"\nradius = {r:?}\nmin = {}\ncount = [1, 1, 1]\n\n",
        v3(centre - DVec3::splat(r))
    )
}

/// A sphere (r = 5 mm, m = 1.31 g) released 1 nm above the bottom of a fixed horizontal
/// cylinder of radius 20 mm settles where the normal spring carries its weight:
/// kn δ = m g, δ = 1.28e-6 m. Asserted within 1 % after 0.1 s (the damped normal
/// oscillation, period 2.3 ms, is gone); no drift along the axis or sideways.
#[test]
fn a_sphere_rests_in_a_cylinder_on_its_normal_spring() {
    let (r, radius) = (0.005f64, 0.02);
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let axis_point = DVec3::new(0.0, 0.0, radius);
    let text = format!(
        "[domain]\nmin = [-0.03, -0.01, 0.0]\nmax = [0.03, 0.01, 0.05]\n\
         gravity = [0.0, 0.0, -9.81]\n\n{BALL}\
         [[walls]]\ntype = \"cylinder\"\npoint = {}\naxis = [0.0, 1.0, 0.0]\nradius = {radius:?}\n\n{}\
         [time]\ndt = 1e-5\nsteps = 10000\n",
        v3(axis_point),
        sphere(DVec3::new(0.0, 0.0, r + 1e-9), r)
    );
    let s = run(&load(&text), 1);
    let x = s.final_state.x[0];
    let from_axis = DVec3::new(x.x, 0.0, x.z - axis_point.z).length();
    let overlap = r - (radius - from_axis);
    assert_rel("resting overlap in a cylinder", overlap, m * G / 1e4, 0.01);
    assert!(
        x.x.abs() < 1e-12 && x.y.abs() < 1e-12,
        "the sphere left the bottom line: {x}"
    );
}

/// A moving surface under a sphere (r = 5 mm) released at rest 1 nm above it: sliding
/// friction μ m g accelerates the centre at μ g and spins the sphere at 5 μ g /(2 r), so the
/// slip closes when the centre reaches 2/7 of the surface speed V (after
/// t* = 2 V /(7 μ g) = 5.8 ms for V = 0.1 m/s); from then on it rolls without slip and no
/// force acts along the surface: v = 2/7 V, |ω| r = 5/7 V. Measured at t = 0.06 s, once
/// the tangential spring's start-up oscillation has died out. The turntable and the drum
/// are 10 m across, so in 0.06 s the sphere moves 1.7 mm and the surface under it stays
/// within 2e-4 of V in speed and direction (the drum's bottom tilts by 1.7e-4 rad, whose
/// gravity changes the speed by under 0.3 %): asserted within 1 %.
#[test]
fn a_moving_surface_drags_a_sphere_to_two_sevenths_of_its_speed() {
    let (r, speed) = (0.005, 0.1);
    let (big, omega) = (10.0, speed / 10.0);
    let at = |x: f64| DVec3::new(x, 0.0, 0.0);
    // (name, wall, a point of the surface, the surface's velocity there)
    let cases = [
        (
            "belt",
            format!(
                "type = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n\
                 velocity = [{speed:?}, 0.0, 0.0]"
            ),
            at(0.0),
            DVec3::new(speed, 0.0, 0.0),
        ),
        (
            "turntable",
            format!(
                "type = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n\
                 rotate = {{ origin = [0.0, 0.0, -1.0], axis = [0.0, 0.0, 1.0], omega = {omega:?} }}"
            ),
            at(big),
            DVec3::new(0.0, speed, 0.0),
        ),
        (
            "drum",
            format!(
                "type = \"cylinder\"\npoint = [0.0, 0.0, {big:?}]\naxis = [0.0, 1.0, 0.0]\n\
                 radius = {big:?}\nrotate = {{ origin = [0.0, 3.0, {big:?}], axis = [0.0, 1.0, 0.0], omega = {omega:?} }}"
            ),
            at(0.0),
            // ω ŷ × (−R ẑ) at the bottom.
            DVec3::new(-speed, 0.0, 0.0),
        ),
    ];
    for (name, wall, foot, surface) in cases {
        let centre = foot + DVec3::new(0.0, 0.0, r + 1e-9);
        let lo = centre - DVec3::new(0.02, 0.02, r + 1e-9);
        let hi = centre + DVec3::new(0.02, 0.02, 0.02);
        let text = format!(
            "[domain]\nmin = {}\nmax = {}\ngravity = [0.0, 0.0, -9.81]\n\n{BALL}\
             [[walls]]\n{wall}\n\n{}[time]\ndt = 1e-5\nsteps = 6000\n",
            v3(lo),
            v3(hi),
            sphere(centre, r)
        );
        let s = run(&load(&text), 1);
        let (v, w) = (s.final_state.v[0], s.final_state.omega[0]);
        eprintln!("{name}: v = {v}, ω = {w}");
        let along = surface.normalize();
        assert_rel(
            &format!("{name}: speed along the surface"),
            v.dot(along),
            2.0 / 7.0 * speed,
            0.01,
        );
        assert!(
            (v - along * v.dot(along)).length() < 0.01 * v.length(),
            "{name}: the sphere does not follow the surface: v = {v}"
        );
        assert_rel(
            &format!("{name}: rolling |ω| r"),
            w.length() * r,
            5.0 / 7.0 * speed,
            0.01,
        );
    }
}

/// A sphere (r = 5 mm) released 1 nm from the inside of a 45° cone (a hopper: apex at the
/// origin, axis +z, the band from 0.01 to 0.2 m) at 0.1 m up a generatrix in the x–z plane
/// moves down that straight line, whose incline is 45°: frictionless it slides at
/// a = g cos α; with μ = 0.5 ≥ 2/7 tan 45° it rolls without slip at a = 5/7 g cos α. The
/// normal spring carries m g sin α (kn δ). Measured as Δv/Δt between t = 0.02 s (the
/// springs' start-up oscillations gone) and 0.06 s; asserted 1e-4 as on the flat incline
/// (uniform acceleration, which velocity Verlet integrates exactly), the overlap within
/// 1 %, and no motion out of the x–z plane.
#[test]
fn a_sphere_slides_or_rolls_down_a_hopper_cone_as_down_an_incline() {
    let (r, alpha) = (0.005f64, 45f64.to_radians());
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let up = DVec3::new(alpha.sin(), 0.0, alpha.cos());
    let inward = DVec3::new(-alpha.cos(), 0.0, alpha.sin());
    let centre = up * (0.1 / alpha.cos()) + inward * (r + 1e-9);
    for (friction, want) in [(0.0, G * alpha.cos()), (0.5, 5.0 / 7.0 * G * alpha.cos())] {
        let text = format!(
            "[domain]\nmin = [-0.25, -0.25, -0.05]\nmax = [0.25, 0.25, 0.25]\n\
             gravity = [0.0, 0.0, -9.81]\n\n{}\
             [[walls]]\ntype = \"cone\"\napex = [0.0, 0.0, 0.0]\naxis = [0.0, 0.0, 1.0]\n\
             half_angle = 45.0\nfrom = 0.01\nto = 0.2\n\n{}[time]\ndt = 1e-5\nsteps = 6000\n",
            BALL.replace("friction = 0.5", &format!("friction = {friction:?}")),
            sphere(centre, r)
        );
        let scene = load(&text);
        let at = |steps: u64| {
            let mut s = scene.clone();
            s.time.steps = Some(steps);
            run(&s, 1).final_state
        };
        let (a, b) = (at(2000), at(6000));
        let acc = -(b.v[0] - a.v[0]).dot(up) / 0.04;
        assert_rel(
            &format!("μ = {friction}: acceleration down the cone"),
            acc,
            want,
            1e-4,
        );
        assert!(
            b.x[0].y.abs() < 1e-12 && b.v[0].y.abs() < 1e-12,
            "μ = {friction}: left the x–z plane: {} {}",
            b.x[0],
            b.v[0]
        );
        // δ = r − (distance from the centre to the surface line).
        let overlap = r - b.x[0].dot(inward);
        assert_rel(
            &format!("μ = {friction}: resting overlap on the cone"),
            overlap,
            m * G * alpha.sin() / 1e4,
            0.01,
        );
    }
}

/// A turning drum (axis along y, closed by two planes) of 300 spheres: the final state
/// after 10 000 steps, bit for bit, is the same on 1 block and 1 thread as on 2×2×2 blocks
/// and 2 threads, with many spheres handed between blocks as the drum lifts them.
/// A sphere (r = 5 mm) released 1 nm above a gate, a plane 10 mm above the floor removed
/// at t₀ = 0.05 s: it rests on the gate until then (sunk by δ = m g / kn = 1.3 µm, the
/// oscillation damped), then falls freely, z₀ − z = g (t − t₀)² / 2 — 4.41 mm at
/// t = 0.08 s, clear of the floor. The wall acts on every step that starts before t₀ and
/// on none after: asserted within 1e-3 of the fall (a step's shift in the removal moves it
/// by g (t − t₀) dt = 3e-6 m, 7e-4 of it).
#[test]
fn a_sphere_on_a_gate_falls_freely_once_the_gate_is_removed() {
    let (r, gate, t0) = (0.005f64, 0.01, 0.05);
    let z0 = gate + r + 1e-9;
    let scene = |steps: u64| {
        format!(
            "[domain]\nmin = [-0.01, -0.01, 0.0]\nmax = [0.01, 0.01, 0.03]\n\
             gravity = [0.0, 0.0, -9.81]\n\n{BALL}\
             [[walls]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0, 0, 1]\n\n\
             [[walls]]\nname = \"gate\"\ntype = \"plane\"\npoint = [0.0, 0.0, {gate:?}]\n\
             normal = [0, 0, 1]\nuntil = {t0:?}\n\n{}\
             [time]\ndt = 1e-5\nsteps = {steps}\n",
            sphere(DVec3::new(0.0, 0.0, z0), r)
        )
    };
    let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    // Just before the gate goes: at rest on it.
    let before = run(&load(&scene(4_990)), 1).final_state;
    let sunk = gate + r - before.x[0].z;
    assert_rel("overlap on the gate", sunk, m * G / 1e4, 0.01);
    assert!(before.v[0].length() < 1e-6, "not at rest: {}", before.v[0]);
    // 30 ms after: falling.
    let after = run(&load(&scene(8_000)), 1).final_state;
    let fall = before.x[0].z - after.x[0].z;
    let tau: f64 = 0.08 - t0;
    eprintln!("gate: sunk {sunk:.3e} m, fell {fall:.6e} m in {tau} s");
    assert_rel("free fall after the gate", fall, G * tau * tau / 2.0, 1e-3);
    assert_rel("speed after the gate", -after.v[0].z, G * tau, 1e-3);
}

#[test]
fn a_rotating_drum_gives_the_same_bits_on_any_blocks() {
    let text = "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.02, 0.01, 0.02]\n\
                gravity = [0.0, 0.0, -9.81]\n\n\
                [materials.glass]\ndensity = 2500.0\nkn = 400.0\nrestitution = 0.6\n\
                friction = 0.5\n\n[contact]\nnormal = \"hooke\"\n\n\
                [[walls]]\nname = \"drum\"\ntype = \"cylinder\"\npoint = [0.01, 0.0, 0.01]\n\
                axis = [0.0, 1.0, 0.0]\nradius = 0.01\n\
                rotate = { origin = [0.01, 0.0, 0.01], axis = [0.0, 1.0, 0.0], omega = 20.0 }\n\n\
                [[walls]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n\n\
                [[walls]]\ntype = \"plane\"\npoint = [0.0, 0.01, 0.0]\nnormal = [0.0, -1.0, 0.0]\n\n\
                [[particles]]\ntype = \"random_cylinder\"\nbase = [0.01, 0.0, 0.01]\naxis = \"y\"\n\
                radius_cyl = 0.0095\nheight = 0.01\ncount = 300\n\
                radius = { distribution = \"uniform\", min = 0.0004, max = 0.0006 }\n\n\
                [time]\ndt_fraction = 0.15\nsteps = 10000\n\n[run]\nseed = 5\n";
    let scene = load(text);
    let a = common::assert_same_bits_on_blocks(&scene, [2, 2, 2], "turning drum");
    // The drum did lift the bed: its centre of mass moved against the rotation (ω > 0
    // about +y carries the bottom towards −x and up the −x side).
    let mean_x = a.final_state.x.iter().map(|x| x.x).sum::<f64>() / a.final_state.x.len() as f64;
    let start = &scene.particles.x;
    let start_x = start.iter().map(|x| x.x).sum::<f64>() / start.len() as f64;
    eprintln!("drum: bed's mean x {start_x:.5} → {mean_x:.5} m");
    assert!(
        mean_x < start_x - 1e-4,
        "the bed was not carried by the turning wall"
    );
}

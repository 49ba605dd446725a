//! Cohesion (simplified JKR, `cohesion_energy_density`) against closed-form statics, and the
//! determinism contract with cohesive contacts:
//!
//! - a sphere on a plane under gravity comes to rest where the Hertz spring carries its
//!   weight plus the attraction k·A of the plane's cut, A = π δ (2r − δ);
//! - two spheres of different radii meeting slowly in free space stick and settle where the Hertz
//!   spring balances k·A of their intersection circle, their centre of mass unmoved, the
//!   same bits whether the contact lies within a block or across two;
//! - a sphere hangs under a ceiling when its Bond number exceeds 1 and falls off below;
//! - a cohesive pile with friction and rolling resistance gives the same bits on one block
//!   and on eight.
//!
//! The rest points are solved here by bisection on the force balance, with the contact
//! area from plane geometry (not the law's code). Every figure is printed
//! (`cargo test --release --test cohesion -- --nocapture`).

mod common;
use common::{assert_rel, opts, sphere};
use std::f64::consts::PI;
use std::path::Path;

use glam::DVec3;
use grainflow::scene::{self, BlocksSpec, Scene};
use grainflow::sim::{self, RunSummary};

const G: f64 = 9.81;
const DENSITY: f64 = 2500.0;
const YOUNG: f64 = 1.0e7;
const POISSON: f64 = 0.3;
/// Cohesion energy density (J/m³): the rest overlap is about 13 times the dry one.
const K: f64 = 1.0e5;

fn load(text: &str) -> Scene {
    scene::parse_str(text, Path::new("cohesion.toml"), &[])
        .unwrap_or_else(|e| panic!("test scene rejected: {e}\n{text}"))
}

fn run(scene: &Scene) -> RunSummary {
    sim::run(scene, &opts(false)).unwrap_or_else(|e| panic!("run failed: {e}"))
}

/// The material (frictionless, restitution 0.3: the rest point is reached in a few ms) and
/// the contact section.
fn material(k: f64) -> String {
    format!(
        "[materials.wet]\ndensity = {DENSITY:?}\nyoung = {YOUNG:?}\npoisson = {POISSON:?}\n\
         restitution = 0.3\nfriction = 0.0\ncohesion_energy_density = {k:?}\n\n\
         [contact]\nnormal = \"hertz\"\n\n"
    )
}

/// E* of two bodies of the test material.
fn e_star() -> f64 {
    YOUNG / (2.0 * (1.0 - POISSON * POISSON))
}

fn mass(r: f64) -> f64 {
    DENSITY * 4.0 / 3.0 * PI * r.powi(3)
}

/// The root of `f` in (lo, hi), where f(lo) < 0 < f(hi), to the last bits.
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    assert!(f(lo) < 0.0 && f(hi) > 0.0, "no sign change");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

fn hertz(r_eff: f64, delta: f64) -> f64 {
    4.0 / 3.0 * e_star() * r_eff.sqrt() * delta.powf(1.5)
}

/// Rest overlap of a sphere of radius `r` on a plane: Hertz = m g + k π (r² − (r − δ)²).
fn plane_rest(r: f64, k: f64) -> f64 {
    let weight = mass(r) * G;
    bisect(
        |d| hertz(r, d) - weight - k * PI * (r * r - (r - d) * (r - d)),
        1e-12 * r,
        0.2 * r,
    )
}

/// Area of the circle where spheres of radii `ri`, `rj` at distance `d` cross: its plane
/// is h = (d² + ri² − rj²)/(2d) from i's centre.
fn lens_area(ri: f64, rj: f64, d: f64) -> f64 {
    let h = (d * d + ri * ri - rj * rj) / (2.0 * d);
    PI * (ri * ri - h * h)
}

/// A 1 mm sphere released at rest 1 nm above a floor, under gravity: it settles at the
/// overlap where the Hertz spring carries m g and the attraction (7.2 µm, 0.7 % of the
/// radius; 0.56 µm dry). Asserted within 1e-6 after 50 ms, the damped oscillation (period
/// about 1 ms) long gone; the dry case too, against Hertz alone.
#[test]
fn a_cohesive_sphere_rests_on_a_floor_where_hertz_carries_weight_and_attraction() {
    let r = 1e-3;
    for k in [K, 0.0] {
        let text = format!(
            "[domain]\nmin = [-0.003, -0.003, 0.0]\nmax = [0.003, 0.003, 0.004]\n\
             gravity = [0.0, 0.0, -9.81]\n\n{}\
             [[walls]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n\n{}\
             [time]\ndt = 1e-5\nsteps = 5000\n",
            material(k),
            sphere(DVec3::new(0.0, 0.0, r + 1e-9), r, DVec3::ZERO)
        );
        let s = run(&load(&text));
        let overlap = r - s.final_state.x[0].z;
        let what = if k > 0.0 { "cohesive" } else { "dry" };
        assert_rel(
            &format!("{what} rest overlap on a floor"),
            overlap,
            plane_rest(r, k),
            1e-6,
        );
        if k == 0.0 {
            // Hertz alone: m g = 4/3 E* sqrt(r) δ^{3/2}.
            let dry = (mass(r) * G / (4.0 / 3.0 * e_star() * r.sqrt())).powf(2.0 / 3.0);
            assert_rel("dry rest overlap, closed form", overlap, dry, 1e-6);
        } else {
            assert!(
                overlap > 10.0 * plane_rest(r, 0.0),
                "cohesion too weak to show"
            );
        }
    }
}

/// Two spheres (1 mm and 1.5 mm) in free space, 1 nm apart and meeting at 0.1 mm/s with no
/// net momentum, stick and pull together to
/// the overlap where the Hertz spring balances the attraction of their intersection circle
/// (within 1e-6 after 50 ms); the closed form δ* = 9π² k² R* / (4 E*²) of the small-overlap
/// area is within 1 %. Their centre of mass stays where it was (1e-14 m), and the run gives
/// the same bits with the contact inside one block and across the face of two.
#[test]
fn two_cohesive_spheres_settle_at_the_rest_overlap_of_their_contact_circle() {
    let (ri, rj) = (1e-3f64, 1.5e-3f64);
    let r_eff = ri * rj / (ri + rj);
    let xi = DVec3::new(-ri - 0.5e-9, 0.0, 0.0);
    let xj = DVec3::new(rj + 0.5e-9, 0.0, 0.0);
    let (mi, mj) = (mass(ri), mass(rj));
    let u = 1e-4;
    let (vi, vj) = (
        DVec3::X * (u * mj / (mi + mj)),
        DVec3::X * (-u * mi / (mi + mj)),
    );
    let text = format!(
        "[domain]\nmin = [-0.004, -0.004, -0.004]\nmax = [0.004, 0.004, 0.004]\n\
         gravity = [0.0, 0.0, 0.0]\n\n{}{}{}\
         [time]\ndt = 1e-5\nsteps = 5000\n\n[run]\nblocks = [1, 1, 1]\n",
        material(K),
        sphere(xi, ri, vi),
        sphere(xj, rj, vj)
    );
    let scene = load(&text);
    let one = run(&scene);
    let (a, b) = (one.final_state.x[0], one.final_state.x[1]);
    let d = (b - a).length();
    let overlap = ri + rj - d;
    let want = bisect(
        |delta| hertz(r_eff, delta) - K * lens_area(ri, rj, ri + rj - delta),
        1e-12 * r_eff,
        0.2 * r_eff,
    );
    assert_rel("rest overlap of two spheres", overlap, want, 1e-6);
    let closed = 9.0 * PI * PI * K * K * r_eff / (4.0 * e_star() * e_star());
    assert_rel("small-overlap closed form", overlap, closed, 0.01);
    let centre = (a * mi + b * mj) / (mi + mj);
    let centre0 = (xi * mi + xj * mj) / (mi + mj);
    assert!(
        (centre - centre0).length() < 1e-14,
        "the centre of mass moved: {centre} from {centre0}"
    );
    // The contact point is at x ≈ 0: on two blocks along x it lies on their shared face.
    let mut split = scene.clone();
    split.run.blocks = BlocksSpec::Grid([2, 1, 1]);
    let two = run(&split);
    assert_eq!(
        common::bits(&one.final_state),
        common::bits(&two.final_state),
        "the cohesive contact across a block face differs from the one within a block"
    );
}

/// A pile of 600 cohesive spheres with friction and rolling resistance, poured into a box:
/// the same bits on one block and one thread as on 2×2×2 blocks and two threads, and not
/// those of the same pour dry.
#[test]
fn a_cohesive_pour_gives_the_same_bits_on_any_blocks() {
    let mut text = common::pour_scene("hertz", "constant");
    text = text.replace(
        "[materials.glass]\n",
        "[materials.glass]\ncohesion_energy_density = 3e4\n",
    );
    let scene = load(&text);
    assert_eq!(
        scene.model.cohesion,
        grainflow::physics::CohesionModel::Sjkr,
        "auto picks sjkr for a cohesive material"
    );
    let wet = common::assert_same_bits_on_blocks(&scene, [2, 2, 2], "cohesive pour");
    // The attraction acted: the same pour dry ends elsewhere.
    let dry = run(&load(&common::pour_scene("hertz", "constant")));
    assert_ne!(
        common::bits(&wet.final_state),
        common::bits(&dry.final_state),
        "the cohesive pour ended as the dry one"
    );
}

/// The rest-overlap check covers the material pairs that can touch: a soft, very cohesive
/// material no sphere or wall uses does not refuse the scene; as a wall's, it does.
#[test]
fn only_touching_material_pairs_are_checked() {
    let scene = |wall_material: &str| {
        format!(
            "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.01, 0.01, 0.01]\n\n\
             [materials.wet]\ndensity = 2500.0\nyoung = 1e7\ncohesion_energy_density = 1e4\n\n\
             [materials.goo]\ndensity = 1000.0\nyoung = 1e5\ncohesion_energy_density = 1e5\n\n\
             [contact]\nnormal = \"hertz\"\n\n\
             [[walls]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n\
             material = \"{wall_material}\"\n\n\
             [[particles]]\ntype = \"lattice\"\nradius = 0.0005\nmin = [0.002, 0.002, 0.002]\n\
             count = [2, 2, 2]\nmaterial = \"wet\"\n\n[time]\nsteps = 10\n"
        )
    };
    load(&scene("wet"));
    let err = scene::parse_str(&scene("goo"), Path::new("cohesion.toml"), &[])
        .expect_err("a goo wall against wet spheres sinks too deep");
    assert!(err.to_string().contains("\"wet\" against \"goo\""), "{err}");
}

/// A 1 mm sphere stuck under a ceiling: with a cohesion whose Bond number on the wall (the
/// pull-off force `check` prints, (2/3) π³ k³ r² / E*², over the weight) is 1.2, it hangs
/// where the attraction less the Hertz spring carries its weight (the deeper root of the
/// balance, bisection; within 1e-6); at 0.8 no such point exists and it falls off, at g t
/// once free (within 5 %: it lets go within a few ms). Both start at rest at the weightless
/// rest overlap.
#[test]
fn a_sphere_hangs_under_a_ceiling_when_its_bond_number_exceeds_one() {
    let r = 1e-3f64;
    let ceiling = 0.004;
    let (m, e) = (mass(r), e_star());
    let area = |d: f64| PI * (r * r - (r - d) * (r - d));
    for bond in [1.2f64, 0.8] {
        // Pull-off = bond · m g, for the small-overlap area.
        let k = (bond * m * G * e * e / (2.0 / 3.0 * PI.powi(3) * r * r)).cbrt();
        let rest = 9.0 * PI * PI * k * k * r / (4.0 * e * e);
        let text = format!(
            "[domain]\nmin = [-0.003, -0.003, -0.2]\nmax = [0.003, 0.003, 0.0041]\n\
             gravity = [0.0, 0.0, -9.81]\n\n{}\
             [[walls]]\ntype = \"plane\"\npoint = [0.0, 0.0, {ceiling:?}]\nnormal = [0.0, 0.0, -1.0]\n\n\
             {}max_wall_overlap = 0.01\n\n\
             [time]\ndt = 1e-5\nsteps = 5000\n",
            material(k),
            sphere(DVec3::new(0.0, 0.0, ceiling - r + rest), r, DVec3::ZERO)
        );
        let s = run(&load(&text));
        let (z, vz) = (s.final_state.x[0].z, s.final_state.v[0].z);
        if bond > 1.0 {
            // Net attraction k A − Hertz = m g, decreasing past its peak near 4/9 of `rest`.
            let hang = bisect(
                |d| -(k * area(d) - hertz(r, d) - m * G),
                4.0 / 9.0 * rest,
                rest,
            );
            let overlap = r - (ceiling - z);
            assert_rel("hanging overlap under a ceiling", overlap, hang, 1e-6);
            assert!(vz.abs() < 1e-9, "still moving: {vz}");
        } else {
            // Free within a few ms of the start: fallen about g t²/2 = 12 mm, at g t.
            assert!(ceiling - z > 0.01, "it should have fallen: {z}");
            assert_rel("falling speed", -vz, G * 0.05, 0.05);
        }
    }
}

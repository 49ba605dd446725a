//! The whole engine (scene text → plan → blocks → executor → final state) against closed-form
//! mechanics, with nothing but the public API:
//!
//! - free fall under a constant (tilted) gravity: velocity Verlet is exact for a constant
//!   acceleration, so x(t) = x0 + v0 t + ½ g t² and v(t) = v0 + g t to rounding;
//! - conservation of the mechanical energy of elastic (e = 1), frictionless spheres
//!   bouncing in a box under gravity, at every step without contact;
//! - a sphere rolling without slip down an inclined plane, and along a floor under tilted
//!   gravity (a chute): a = 5/7 g sin θ;
//! - a sphere rolling on a floor against a constant rolling torque: a = −5/7 μr g.
//!
//! The chute also checks that the divergence watch measures the energy budget from the
//! domain corner lowest along gravity (tilted gravity must not trip it).
//!
//! Single impacts (Chung & Ooi 2011 tests 1–3) are in `physics_impact.rs`. Every figure is
//! printed (`cargo test --release --test physics_analytic -- --nocapture`).

mod common;
use common::{assert_rel, opts, rel, run, v3};
use std::path::Path;

use glam::DVec3;
use grainflow::scene::{self, Scene};
use grainflow::sim::{self, RunSummary};

const PI: f64 = std::f64::consts::PI;
const G: f64 = 9.81;

fn load(text: &str) -> Scene {
    scene::parse_str(text, Path::new("physics_analytic.toml"), &[])
        .unwrap_or_else(|e| panic!("test scene rejected: {e}\n{text}"))
}

/// `scene` stopped after `steps` steps (same trajectory as any longer run of it).
fn run_steps(scene: &Scene, steps: u64) -> RunSummary {
    let mut s = scene.clone();
    s.time.steps = Some(steps);
    s.time.end = None;
    s.output.stats_every = Some(steps);
    run(&s)
}

fn sphere_mass(r: f64, rho: f64) -> f64 {
    rho * 4.0 / 3.0 * PI * r * r * r
}

/// One sphere as a 1×1×1 lattice source (centre = min + radius).
fn sphere(centre: DVec3, r: f64, v: DVec3, w: DVec3) -> String {
    format!(
        "[[particles]]\ntype = \"lattice\"\nradius = {r:?}\nmin = {}\ncount = [1, 1, 1]\n\
         velocity = {}\nangular_velocity = {}\n\n",
        v3(centre - DVec3::splat(r)),
        v3(v),
        v3(w)
    )
}

/// One statistics row of `stats.csv`.
#[derive(Debug, Clone, Copy)]
struct Row {
    step: u64,
    energy: f64,
    contacts: u64,
}

/// Runs `scene` writing a statistics row every step to a temporary directory and returns
/// the summary and the rows.
fn run_with_stats(scene: &Scene) -> (RunSummary, Vec<Row>) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let mut s = scene.clone();
    s.output.dir = dir.path().to_path_buf();
    s.output.stats_every = Some(1);
    s.output.vtk_every = Some(0);
    s.output.final_state = false;
    let summary = sim::run(&s, &opts(true)).unwrap_or_else(|e| panic!("run failed: {e}"));
    let text = std::fs::read_to_string(dir.path().join("stats.csv")).expect("stats.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("stats header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("stats.csv has no column {name}"))
    };
    let (step, ket, ker, pot, con, wcon) = (
        col("step"),
        col("ke_translational"),
        col("ke_rotational"),
        col("potential"),
        col("contacts"),
        col("wall_contacts"),
    );
    let rows = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |k: usize| f[k].parse::<f64>().expect("stats number");
            let int = |k: usize| f[k].parse::<u64>().expect("stats integer");
            Row {
                step: int(step),
                energy: num(ket) + num(ker) + num(pot),
                contacts: int(con) + int(wcon),
            }
        })
        .collect();
    (summary, rows)
}

// ---------------------------------------------------------------------------------------
// Free fall
// ---------------------------------------------------------------------------------------

/// One sphere, no wall, gravity with components on all three axes, 500 steps of 1 ms across
/// a domain cut into several blocks (the sphere is handed off on the way). Velocity Verlet
/// integrates a constant acceleration exactly, so the only error is rounding: ~500 steps ×
/// 1e-16, asserted 1e-10 relative.
#[test]
fn free_fall_is_exact() {
    let (x0, v0, g) = (
        DVec3::new(-0.5, 0.3, 1.0),
        DVec3::new(1.0, -0.5, 2.0),
        DVec3::new(1.0, -2.0, -9.81),
    );
    let r = 0.01;
    let text = format!(
        "[domain]\nmin = [-2.0, -2.0, -2.0]\nmax = [2.0, 2.0, 2.0]\ngravity = {}\n\n\
         [materials.glass]\ndensity = 2500.0\n\n{}\
         [time]\ndt = 1e-3\nsteps = 500\n\n[run]\nblocks = [4, 4, 4]\n",
        v3(g),
        sphere(x0, r, v0, DVec3::ZERO)
    );
    let scene = load(&text);
    let x0 = scene.particles.x[0];
    let s = run(&scene);
    let t = 500.0 * 1e-3;
    let x_want = x0 + v0 * t + 0.5 * g * t * t;
    let v_want = v0 + g * t;
    let (x, v) = (s.final_state.x[0], s.final_state.v[0]);
    let ex = (x - x_want).length() / x_want.length();
    let ev = (v - v_want).length() / v_want.length();
    eprintln!("free fall: position error {ex:.3e}, velocity error {ev:.3e} (relative)");
    assert!(ex <= 1e-10, "position {x} vs {x_want}: {ex:e}");
    assert!(ev <= 1e-10, "velocity {v} vs {v_want}: {ev:e}");
    assert!(
        s.handoffs > 0,
        "the sphere should have crossed a block boundary"
    );
}

// ---------------------------------------------------------------------------------------
// Energy conservation
// ---------------------------------------------------------------------------------------

fn bouncing_spheres(normal: &str) -> String {
    let r = 0.001;
    let mut text = format!(
        "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.02, 0.02, 0.02]\n\n\
         [materials.glass]\ndensity = 2500.0\nkn = 2000.0\nyoung = 1e7\npoisson = 0.3\n\
         restitution = 1.0\nfriction = 0.0\n\n\
         [contact]\nnormal = \"{normal}\"\n\n\
         [[walls]]\ntype = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.02, 0.02, 0.02]\n\n\
         [time]\ndt_fraction = 0.02\nend = 0.1\n\n[run]\nblocks = [2, 2, 2]\n\n"
    );
    let starts = [
        ([0.004, 0.004, 0.010], [0.30, 0.10, -0.20]),
        ([0.016, 0.005, 0.012], [-0.25, 0.20, 0.10]),
        ([0.010, 0.015, 0.006], [0.05, -0.30, 0.25]),
        ([0.006, 0.012, 0.016], [0.20, 0.15, -0.30]),
        ([0.014, 0.014, 0.014], [-0.10, -0.20, -0.10]),
        ([0.010, 0.008, 0.003], [0.15, 0.25, 0.30]),
    ];
    for (x, v) in starts {
        text += &sphere(DVec3::from(x), r, 2.0 * DVec3::from(v), DVec3::ZERO);
    }
    text
}

/// Six elastic (e = 1), frictionless spheres of 1 mm at 0.5–0.85 m/s bouncing for 0.1 s in
/// a 20 mm box under gravity, at dt = 0.02 × the critical step: dozens of wall and pair
/// collisions. Between contacts velocity Verlet conserves KE + PE exactly (constant
/// acceleration), so every contact-free step must show the initial energy; the overlap energy is not in the
/// statistics, so steps with a contact are skipped. What remains is the energy error a
/// collision leaves behind: velocity Verlet is symplectic but the force's kink at δ = 0
/// (contact start and end fall between steps) costs O((ω dt)²) of the normal kinetic energy
/// per collision, with random sign (ω dt = 0.04 for a pair at this step). Measured worst
/// over all contact-free steps: 3.4e-5 (Hooke, 36 collisions), 3.0e-6 (Hertz, 38);
/// asserted 1e-4 relative.
#[test]
fn elastic_collisions_conserve_energy() {
    for normal in ["hooke", "hertz"] {
        let scene = load(&bouncing_spheres(normal));
        let (s, rows) = run_with_stats(&scene);
        assert_eq!(rows.len() as u64, s.plan.steps + 1, "one row per step");
        let e0 = rows[0].energy;
        let first = s.first_stats.expect("first stats row");
        assert_rel(
            "first_stats energy",
            first.kinetic() + first.totals.potential,
            e0,
            1e-15,
        );
        let free: Vec<&Row> = rows.iter().filter(|r| r.contacts == 0).collect();
        let collisions = rows
            .windows(2)
            .filter(|w| w[0].contacts < w[1].contacts)
            .count();
        let worst = free
            .iter()
            .map(|r| rel(r.energy, e0))
            .fold(0.0f64, f64::max);
        let last_free = free.last().expect("contact-free steps");
        eprintln!(
            "{normal}: {} steps, {collisions} collisions, {} contact-free steps, \
             worst relative energy error {worst:.3e}, at the last free step ({}) {:.3e}",
            s.plan.steps,
            free.len(),
            last_free.step,
            rel(last_free.energy, e0)
        );
        assert!(collisions >= 20, "{normal}: only {collisions} collisions");
        assert!(
            worst <= 1e-4,
            "{normal}: energy drifted by {worst:e} (relative) at a contact-free step"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Rolling
// ---------------------------------------------------------------------------------------

/// Material and contact sections for the rolling tests: restitution 0.3 damps the
/// start-up oscillation of the tangential spring within a few milliseconds.
fn rolling_material(normal: &str, rolling_friction: f64) -> String {
    format!(
        "[materials.ball]\ndensity = 2500.0\nkn = 1e4\nyoung = 1e8\npoisson = 0.3\n\
         restitution = 0.3\nfriction = 0.5\nrolling_friction = {rolling_friction:?}\n\n\
         [contact]\nnormal = \"{normal}\"\ntangential = \"history\"\nrolling = \"{}\"\n\n",
        if rolling_friction > 0.0 {
            "constant"
        } else {
            "none"
        }
    )
}

/// Overlap (m) at which the normal spring of a sphere of radius `r` on a wall of the same
/// material carries `force` (N): Hooke kn δ = F; Hertz 4/3 E* sqrt(r) δ^1.5 = F with
/// E* = E/(2(1 − ν²)) (same material both sides).
fn resting_overlap(normal: &str, r: f64, force: f64) -> f64 {
    match normal {
        "hooke" => force / 1e4,
        _ => {
            let e_star = 1e8 / (2.0 * (1.0 - 0.09));
            (3.0 * force / (4.0 * e_star * r.sqrt())).powf(2.0 / 3.0)
        }
    }
}

/// A sphere (r = 5 mm) released at rest on a plane tilted by θ = 20° (normal
/// (sin θ, 0, cos θ)), μ = 0.5 ≥ 2/7 tan θ = 0.104 so it rolls
/// without slipping. Newton for the centre and for the spin about the contact,
/// m a = m g sin θ − Ft and (2/5) m r² a/r = Ft r, give a = 5/7 g sin θ. Measured as
/// Δv/Δt between t = 0.02 s (the tangential spring's start-up oscillation, period 2.3 ms,
/// ζt ≈ 0.6, has died out) and t = 0.1 s from two runs, for Hooke/Cundall–Strack and
/// Hertz–Mindlin, on a domain cut in several blocks (one hand-off on the way, carrying
/// the tangential history). The brief's bound is 1 %; measured ~1e-12 (after the transient
/// the motion is a uniform acceleration, which velocity Verlet integrates exactly, and the
/// transient has decayed by e^−30), so 1e-4 is asserted. The no-slip condition
/// |ω| r = |v| and the resting overlap (kn δ or 4/3 E* sqrt(r) δ^1.5 = m g cos θ) within
/// 1 %, and no motion off the plane.
#[test]
fn sphere_rolls_down_incline_at_five_sevenths_g_sin_theta() {
    let theta = 20.0f64.to_radians();
    let n = DVec3::new(theta.sin(), 0.0, theta.cos());
    let down = DVec3::new(theta.cos(), 0.0, -theta.sin());
    let (r, rho) = (0.005, 2500.0);
    let m = sphere_mass(r, rho);
    let want = 5.0 / 7.0 * G * theta.sin();
    for normal in ["hooke", "hertz"] {
        // Released 1 nm above the plane (a scene may not start overlapping a wall): it
        // settles to the resting overlap within a few damped normal periods.
        let x0 = n * (r + 1e-9);
        let text = format!(
            "[domain]\nmin = [-0.01, -0.01, -0.01]\nmax = [0.03, 0.01, 0.02]\n\
             gravity = [0.0, 0.0, -9.81]\n\n{}\
             [[walls]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = {}\n\n{}\
             [time]\ndt = 1e-5\nsteps = 10000\n",
            rolling_material(normal, 0.0),
            v3(n),
            sphere(x0, r, DVec3::ZERO, DVec3::ZERO)
        );
        let scene = load(&text);
        let (t1, t2) = (0.02, 0.1);
        let a = run_steps(&scene, 2000);
        let b = run_steps(&scene, 10000);
        let (v1, v2) = (a.final_state.v[0], b.final_state.v[0]);
        let acc = (v2 - v1).dot(down) / (t2 - t1);
        assert_rel(&format!("{normal}: incline acceleration"), acc, want, 1e-4);
        let w = b.final_state.omega[0];
        assert_rel(
            &format!("{normal}: no slip |ω| r vs |v|"),
            w.length() * r,
            v2.length(),
            0.01,
        );
        let off_plane = v2.dot(n).abs() / v2.length();
        assert!(
            off_plane < 1e-3,
            "{normal}: velocity leaves the plane: {v2}"
        );
        // The normal spring carries m g cos θ at rest: δ = r − x·n.
        assert_rel(
            &format!("{normal}: resting overlap"),
            r - b.final_state.x[0].dot(n),
            resting_overlap(normal, r, m * G * theta.cos()),
            0.01,
        );
        let travelled = (b.final_state.x[0] - x0).dot(down);
        eprintln!(
            "{normal}: travelled {travelled:.4e} m, {} hand-offs",
            b.handoffs
        );
    }
}

/// A sphere (r = 5 mm) rolling without slip on a horizontal floor at v0 = 0.1 m/s,
/// ω0 = v0/r, with constant-torque rolling resistance μr = 0.05 (wall of the same
/// material: μr and R* = r unchanged) and μ = 0.5.
///
/// Derivation: the floor pushes with Fn = m g and a friction force F along x; the
/// resisting torque is M = μr R* |Fn| = μr r m g against ω. With ω along +y (v = ω r):
/// m dv/dt = F, I dω/dt = −F r − M (I = 2/5 m r²), and no slip dv/dt = r dω/dt give
/// I a/r = −m a r − M, so a = −M r/(I + m r²) = −(5/7) M/(m r) = −(5/7) μr g
/// (−0.3504 m/s²), constant until rest at t = v0/|a| = 0.285 s. Measured as Δv/Δt between
/// t = 0.02 s and 0.2 s; the friction needed, (5/7) μr m g, is far below μ m g, so no
/// slip. The brief's bound is a few %; measured ~1e-11 (uniform deceleration again, exact
/// in velocity Verlet), asserted 1e-4; |ω| r = v and the resting overlap within 1 %.
#[test]
fn constant_rolling_torque_decelerates_at_five_sevenths_mu_r_g() {
    let (r, rho, v0, mu_r) = (0.005, 2500.0, 0.1, 0.05);
    let m = sphere_mass(r, rho);
    let want = -5.0 / 7.0 * mu_r * G;
    for normal in ["hooke", "hertz"] {
        let text = format!(
            "[domain]\nmin = [-0.01, -0.01, -0.01]\nmax = [0.04, 0.01, 0.02]\n\
             gravity = [0.0, 0.0, -9.81]\n\n{}\
             [[walls]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n\n{}\
             [time]\ndt = 1e-5\nsteps = 20000\n",
            rolling_material(normal, mu_r),
            sphere(
                DVec3::new(0.0, 0.0, r + 1e-9),
                r,
                DVec3::new(v0, 0.0, 0.0),
                DVec3::new(0.0, v0 / r, 0.0)
            )
        );
        let scene = load(&text);
        let (t1, t2) = (0.02, 0.2);
        let a = run_steps(&scene, 2000);
        let b = run_steps(&scene, 20000);
        let (v1, v2) = (a.final_state.v[0].x, b.final_state.v[0].x);
        assert!(
            v2 > 0.0,
            "{normal}: the sphere stopped before t2 ({v2} m/s)"
        );
        assert_rel(
            &format!("{normal}: rolling-resistance deceleration"),
            (v2 - v1) / (t2 - t1),
            want,
            1e-4,
        );
        let w = b.final_state.omega[0];
        assert_rel(&format!("{normal}: no slip ω_y r vs v"), w.y * r, v2, 0.01);
        assert_rel(
            &format!("{normal}: resting overlap"),
            r - b.final_state.x[0].z,
            resting_overlap(normal, r, m * G),
            0.01,
        );
    }
}

/// A 0.4 m chute modelled the usual DEM way: a horizontal floor and gravity tilted by
/// θ = 20°, g = 9.81 (sin θ, 0, −cos θ); a sphere (r = 5 mm) starts at rest near the
/// upstream end and rolls 0.26 m in 0.47 s. Returns the scene text (Hooke, μ = 0.5).
fn chute(overrides: &str) -> String {
    let theta = 20.0f64.to_radians();
    let r = 0.005;
    format!(
        "[domain]\nmin = [0.0, -0.01, 0.0]\nmax = [0.4, 0.01, 0.02]\ngravity = {}\n\n{}\
         [[walls]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n\n{}\
         [time]\ndt = 2e-5\nsteps = 23500\n\n[run]\nblocks = [1, 1, 1]\n\n{overrides}",
        v3(G * DVec3::new(theta.sin(), 0.0, -theta.cos())),
        rolling_material("hooke", 0.0),
        sphere(DVec3::new(0.01, 0.0, r + 1e-9), r, DVec3::ZERO, DVec3::ZERO)
    )
}

/// The chute: a = 5/7 g sin θ from Δv/Δt between 0.02 s and 0.47 s, asserted 1e-4 (as on
/// the tilted plane).
#[test]
fn sphere_rolls_down_tilted_gravity_chute() {
    let want = 5.0 / 7.0 * G * 20.0f64.to_radians().sin();
    let scene = load(&chute(""));
    let a = run_steps(&scene, 1000);
    let b = run(&scene);
    let acc = (b.final_state.v[0].x - a.final_state.v[0].x) / (0.47 - 0.02);
    assert_rel("tilted-gravity chute acceleration", acc, want, 1e-4);
}

/// The chute with the default divergence check (kinetic energy ≤ 10 × the initial
/// mechanical energy). The sphere gains m g sin θ × 0.26 m = 1.2e-3 J, all of it from the
/// potential energy of its height along gravity inside the domain, so a budget measured
/// from the domain corner lowest along gravity ((max x, ·, min z) here: 1.8e-3 J) is never
/// exceeded, let alone 10 times. Measured from `domain.min` instead, the x part of the
/// potential counts as negative: a budget of 1.64e-5 J, exceeded ten-fold at step 8930 → a
/// false "diverged" error on a healthy run (a bug this test caught).
#[test]
fn tilted_gravity_does_not_trip_the_divergence_check() {
    let s = sim::run(&load(&chute("")), &opts(false));
    assert!(
        s.is_ok(),
        "{}",
        s.err().map_or(String::new(), |e| e.to_string())
    );
}

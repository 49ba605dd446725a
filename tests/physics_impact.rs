//! Single normal impacts through the whole engine (scene text → blocks → executor), against
//! closed forms: Chung & Ooi (2011, Granular Matter 13:643) test 1 (two identical spheres,
//! elastic Hertz) and test 2 (sphere on a plane wall), and test 3, the realised coefficient
//! of restitution for the Hooke and Hertz laws, sphere–sphere and sphere–wall.
//!
//! The physics unit tests check the same laws with a private two-body integrator; here the
//! contact goes through the neighbour lists, ghosts of a neighbouring block (the two
//! spheres of a pair sit in different blocks), the wall list, the ordered gather and the
//! integrator of the real run. Figures are printed with `-- --nocapture`.
//!
//! Measurements: the run writes a statistics row every step (to a temporary directory);
//! the maximum overlap is the largest `max_overlap_ratio` × r, the contact duration is the
//! number of steps with a contact × dt (±1 step), and the force at the peak is
//! m Δv/dt between runs stopped at the peak step and one step later (the final state holds
//! the synchronised v(N), and v(N+1) − v(N) = dt (a(N) + a(N+1))/2).

mod common;
use common::{assert_rel, opts, rel, run, v3};
use std::path::Path;

use glam::DVec3;
use grainflow::scene::{self, Scene};
use grainflow::sim::{self, RunSummary};

const PI: f64 = std::f64::consts::PI;

/// E* = 1/((1 − ν_a²)/E_a + (1 − ν_b²)/E_b) (Pa).
fn e_star(ea: f64, na: f64, eb: f64, nb: f64) -> f64 {
    1.0 / ((1.0 - na * na) / ea + (1.0 - nb * nb) / eb)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Law {
    Hooke,
    Hertz,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Partner {
    /// An identical sphere coming the other way.
    Sphere,
    /// A fixed plane wall at z = 0 of a material with this Young's modulus (the other
    /// properties are the sphere's).
    Wall { young: f64 },
}

/// One head-on impact at relative speed `speed`, without gravity or friction.
#[derive(Debug, Clone, Copy)]
struct Impact {
    law: Law,
    partner: Partner,
    radius: f64,
    density: f64,
    young: f64,
    poisson: f64,
    kn: f64,
    restitution: f64,
    speed: f64,
    dt: f64,
    /// Steps of free flight before the contact starts (its fraction sets the phase of the
    /// contact's start and end between steps).
    gap_steps: f64,
}

impl Impact {
    fn mass(&self) -> f64 {
        self.density * 4.0 / 3.0 * PI * self.radius.powi(3)
    }

    /// (m*, R*, E*): the wall convention is m* = m, R* = r.
    fn effective(&self) -> (f64, f64, f64) {
        let (m, r) = (self.mass(), self.radius);
        match self.partner {
            Partner::Sphere => (
                m / 2.0,
                r / 2.0,
                e_star(self.young, self.poisson, self.young, self.poisson),
            ),
            Partner::Wall { young } => {
                (m, r, e_star(self.young, self.poisson, young, self.poisson))
            }
        }
    }

    /// Elastic contact duration: Hertz 2.868 (m*²/(R* E*² v))^(1/5), Hooke π sqrt(m*/kn).
    fn elastic_duration(&self) -> f64 {
        let (m, r, e) = self.effective();
        match self.law {
            Law::Hertz => 2.868 * (m * m / (r * e * e * self.speed)).powf(0.2),
            Law::Hooke => PI * (m / self.kn).sqrt(),
        }
    }

    fn text(&self, steps: u64) -> String {
        let r = self.radius;
        let gap = self.speed * self.gap_steps * self.dt;
        let material = |name: &str, young: f64| {
            format!(
                "[materials.{name}]\ndensity = {:?}\nyoung = {young:?}\npoisson = {:?}\n\
                 kn = {:?}\nrestitution = {:?}\nfriction = 0.0\n\n",
                self.density, self.poisson, self.kn, self.restitution
            )
        };
        let sphere = |centre: DVec3, v: DVec3| {
            format!(
                "[[particles]]\ntype = \"lattice\"\nmaterial = \"ball\"\nradius = {r:?}\n\
                 min = {}\ncount = [1, 1, 1]\nvelocity = {}\n\n",
                v3(centre - DVec3::splat(r)),
                v3(v)
            )
        };
        let normal = match self.law {
            Law::Hooke => "hooke",
            Law::Hertz => "hertz",
        };
        let mut text = format!("[contact]\nnormal = \"{normal}\"\ntangential = \"none\"\n\n");
        text += &material("ball", self.young);
        match self.partner {
            Partner::Sphere => {
                // Blocks [2, 1, 1] split the domain at x = 0: each sphere in its own block.
                text += &format!(
                    "[domain]\nmin = {}\nmax = {}\ngravity = [0.0, 0.0, 0.0]\n\n\
                     [run]\nblocks = [2, 1, 1]\n\n",
                    v3(DVec3::new(-4.0 * r, -2.0 * r, -2.0 * r)),
                    v3(DVec3::new(4.0 * r, 2.0 * r, 2.0 * r))
                );
                let (c, v) = (DVec3::X * (r + 0.5 * gap), DVec3::X * (0.5 * self.speed));
                text += &sphere(-c, v);
                text += &sphere(c, -v);
            }
            Partner::Wall { young } => {
                text += &material("wall", young);
                text += &format!(
                    "[domain]\nmin = {}\nmax = {}\ngravity = [0.0, 0.0, 0.0]\n\n\
                     [[walls]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\n\
                     normal = [0.0, 0.0, 1.0]\nmaterial = \"wall\"\n\n",
                    v3(DVec3::new(-2.0 * r, -2.0 * r, -r)),
                    v3(DVec3::new(2.0 * r, 2.0 * r, 4.0 * r))
                );
                text += &sphere(DVec3::Z * (r + gap), -DVec3::Z * self.speed);
            }
        }
        text + &format!("[time]\ndt = {:?}\nsteps = {steps}\n", self.dt)
    }

    fn scene(&self, steps: u64) -> Scene {
        let text = self.text(steps);
        scene::parse_str(&text, Path::new("physics_impact.toml"), &[])
            .unwrap_or_else(|e| panic!("test scene rejected: {e}\n{text}"))
    }

    /// Enough steps for the approach, a contact of up to 2.5 elastic durations and a margin.
    fn steps(&self) -> u64 {
        (self.gap_steps + 2.5 * self.elastic_duration() / self.dt).ceil() as u64 + 50
    }

    /// Velocity of the moving body along the impact axis (sphere 1 along x for a pair,
    /// the sphere along z on a wall), and the relative approach speed it implies.
    fn axial(&self, v: &[DVec3]) -> f64 {
        match self.partner {
            Partner::Sphere => v[1].x,
            Partner::Wall { .. } => v[0].z,
        }
    }

    /// |relative normal velocity| after / before.
    fn restitution_of(&self, s: &RunSummary) -> f64 {
        let v = &s.final_state.v;
        let after = match self.partner {
            Partner::Sphere => v[1].x - v[0].x,
            Partner::Wall { .. } => v[0].z,
        };
        after.abs() / self.speed
    }
}

/// What one impact run measured.
#[derive(Debug)]
struct Measured {
    max_overlap: f64,
    max_force: f64,
    duration: f64,
    restitution: f64,
}

/// Runs `imp` with a statistics row per step, then twice more to the peak for the force.
fn measure(imp: &Impact) -> Measured {
    let scene = imp.scene(imp.steps());
    let dir = tempfile::tempdir().expect("temporary directory");
    let mut s = scene.clone();
    s.output.dir = dir.path().to_path_buf();
    s.output.stats_every = Some(1);
    s.output.vtk_every = Some(0);
    s.output.final_state = false;
    let summary = sim::run(&s, &opts(true)).unwrap_or_else(|e| panic!("run failed: {e}"));
    let last = summary.last_stats.clone().expect("last stats row");
    assert_eq!(
        last.totals.contacts + last.totals.wall_contacts,
        0,
        "the contact has not ended at the last step"
    );
    let text = std::fs::read_to_string(dir.path().join("stats.csv")).expect("stats.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("stats header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("stats.csv has no column {name}"))
    };
    let (c_step, c_pair, c_wall, c_ratio) = (
        col("step"),
        col("contacts"),
        col("wall_contacts"),
        col("max_overlap_ratio"),
    );
    let mut contact_steps = 0u64;
    let mut peak = (0u64, 0.0f64);
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let int = |k: usize| f[k].parse::<u64>().expect("stats integer");
        let ratio = f[c_ratio].parse::<f64>().expect("stats number");
        if int(c_pair) + int(c_wall) > 0 {
            contact_steps += 1;
        }
        if ratio > peak.1 {
            peak = (int(c_step), ratio);
        }
    }
    let at_peak = run(&imp.scene(peak.0));
    let after_peak = run(&imp.scene(peak.0 + 1));
    let dv = imp.axial(&after_peak.final_state.v) - imp.axial(&at_peak.final_state.v);
    Measured {
        max_overlap: peak.1 * imp.radius,
        max_force: imp.mass() * dv.abs() / imp.dt,
        duration: contact_steps as f64 * imp.dt,
        restitution: imp.restitution_of(&summary),
    }
}

/// Checks an elastic Hertz impact against δmax = (15 m* v²/(16 E* sqrt(R*)))^(2/5),
/// Fmax = 4/3 E* sqrt(R*) δmax^(3/2), tc = 2.868 (m*²/(R* E*² v))^(1/5) and e = 1.
fn check_hertz(name: &str, imp: &Impact) {
    let (m, r, e) = imp.effective();
    let v = imp.speed;
    let delta = (15.0 * m * v * v / (16.0 * e * r.sqrt())).powf(0.4);
    let force = 4.0 / 3.0 * e * r.sqrt() * delta.powf(1.5);
    let got = measure(imp);
    // Chung & Ooi's tolerance is 1 %. At dt = tc/1000 the discretisation errors are
    // O((dt/tc)²) for the peak values (measured 4.5e-7 for δmax, 3.0e-6 for Fmax), ±1 step
    // (1e-3) for the duration and ~3e-9 for e: the tighter bounds below keep the test sharp.
    assert_rel(&format!("{name}: δmax"), got.max_overlap, delta, 0.01);
    assert_rel(&format!("{name}: Fmax"), got.max_force, force, 0.01);
    assert_rel(
        &format!("{name}: tc"),
        got.duration,
        imp.elastic_duration(),
        0.01,
    );
    assert_rel(&format!("{name}: e"), got.restitution, 1.0, 0.01);
    assert!(rel(got.max_overlap, delta) < 1e-4 && rel(got.max_force, force) < 1e-4);
    assert!(rel(got.duration, imp.elastic_duration()) < 2e-3);
    assert!(rel(got.restitution, 1.0) < 1e-6);
}

fn hertz_impact(
    partner: Partner,
    young: f64,
    poisson: f64,
    density: f64,
    r: f64,
    v: f64,
) -> Impact {
    let mut imp = Impact {
        law: Law::Hertz,
        partner,
        radius: r,
        density,
        young,
        poisson,
        kn: 1.0,
        restitution: 1.0,
        speed: v,
        dt: 1.0,
        gap_steps: 20.0,
    };
    imp.dt = imp.elastic_duration() / 1000.0;
    imp
}

/// Chung & Ooi test 1: two identical elastic spheres (R = 10 mm) head-on at 20 m/s relative
/// speed (10 m/s each), alumina (E = 3.8e11 Pa, ν = 0.23, ρ = 4000 kg/m³) and cast iron
/// (E = 1.0e11 Pa, ν = 0.25, ρ = 7000 kg/m³); E* = E/(2(1 − ν²)), m* = m/2, R* = R/2;
/// dt = tc/1000.
#[test]
fn chung_ooi_1_two_identical_spheres() {
    for (name, young, poisson, density) in [
        ("alumina", 3.8e11, 0.23, 4000.0),
        ("cast iron", 1.0e11, 0.25, 7000.0),
    ] {
        let imp = hertz_impact(Partner::Sphere, young, poisson, density, 0.01, 20.0);
        check_hertz(&format!("test 1, {name}"), &imp);
    }
}

/// Chung & Ooi test 2: an elastic sphere (R = 0.1 m) onto a plane at 0.2 m/s: aluminium
/// alloy (E = 7.0e10 Pa, ν = 0.33, ρ = 2700 kg/m³) on a wall 10⁵ times stiffer (E* within
/// 1e-5 of the rigid-wall E/(1 − ν²)), and magnesium alloy (E = 4.0e10 Pa, ν = 0.35,
/// ρ = 1800 kg/m³) on a magnesium wall (E* = E/(2(1 − ν²))). Wall convention: m* = m,
/// R* = R; E* mixes both materials. dt = tc/1000.
#[test]
fn chung_ooi_2_sphere_on_plane_wall() {
    for (name, young, poisson, density, wall_young) in [
        ("aluminium on stiff wall", 7.0e10, 0.33, 2700.0, 7.0e15),
        ("magnesium on magnesium wall", 4.0e10, 0.35, 1800.0, 4.0e10),
    ] {
        let wall = Partner::Wall { young: wall_young };
        let imp = hertz_impact(wall, young, poisson, density, 0.1, 0.2);
        check_hertz(&format!("test 2, {name}"), &imp);
    }
}

/// Chung & Ooi test 3 through the engine: realised e = |v_rel after / v_rel before| for
/// e = 0.1 … 0.9, both laws, sphere–sphere (two blocks) and sphere–wall (wall of the same
/// material: the pair e and kn are the sphere's), each at four phases of the contact
/// relative to the steps (free flight of 20, 20.25, 20.5 and 20.75 steps); the worst is
/// kept.
///
/// - Hooke (kn = 1e4 N/m, r = 5 mm, ρ = 2500, 0.5 m/s), dt = tc/1000 with the undamped
///   tc = π sqrt(m*/kn): the viscous damping is exact for the linear oscillator; what
///   remains is O(dt) and depends on the phase: the unclipped force at the last contact
///   step is the attractive dashpot −c vn, applied for a whole or a partial step
///   (≈ 2ζω0 dt = 0.37 % of v at e = 0.1). Measured worst: −0.59 % (e = 0.1), −0.21 %
///   (0.3), ±0.07 % (0.5), ±0.06 % (0.7), ±0.01 % (0.9). Asserted 1 % (the brief).
/// - Hertz (aluminium alloy, R = 0.1 m, 0.2 m/s), dt = tc/2000 of the elastic tc: the
///   physics unit tests measured ≤ 0.11 % there with their integrator at one phase; the
///   engine's worst over the phases: −0.128 % (e = 0.1), −0.037 % (0.3), −0.014 % (0.5),
///   −0.004 % (0.7), −0.001 % (0.9). Asserted 0.3 %, as the unit tests do.
#[test]
fn realised_restitution_matches_input() {
    let mut failures = Vec::new();
    for law in [Law::Hooke, Law::Hertz] {
        for wall in [false, true] {
            for e in [0.1, 0.3, 0.5, 0.7, 0.9] {
                let mut imp = match law {
                    Law::Hooke => Impact {
                        law,
                        partner: Partner::Sphere,
                        radius: 0.005,
                        density: 2500.0,
                        young: 1e7,
                        poisson: 0.3,
                        kn: 1e4,
                        restitution: e,
                        speed: 0.5,
                        dt: 1.0,
                        gap_steps: 20.0,
                    },
                    Law::Hertz => Impact {
                        restitution: e,
                        ..hertz_impact(Partner::Sphere, 7.0e10, 0.33, 2700.0, 0.1, 0.2)
                    },
                };
                if wall {
                    imp.partner = Partner::Wall { young: imp.young };
                }
                let (per_tc, tol) = match law {
                    Law::Hooke => (1000.0, 0.01),
                    Law::Hertz => (2000.0, 0.003),
                };
                imp.dt = imp.elastic_duration() / per_tc;
                let mut worst = 0.0f64;
                for gap_steps in [20.0, 20.25, 20.5, 20.75] {
                    imp.gap_steps = gap_steps;
                    let s = run(&imp.scene(imp.steps()));
                    let last = s.last_stats.clone().expect("last stats row");
                    if last.totals.contacts + last.totals.wall_contacts != 0 {
                        failures.push(format!("{imp:?}: contact not over at the end"));
                    }
                    let err = (imp.restitution_of(&s) - e) / e;
                    if err.abs() > worst.abs() {
                        worst = err;
                    }
                }
                let what = format!("{law:?} {} e = {e}", if wall { "wall" } else { "pair" });
                eprintln!("{what}: worst relative error {:+.4} %", 100.0 * worst);
                if worst.abs() > tol {
                    failures.push(format!("{what}: relative error {worst:e} > {tol}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

//! Speed against accuracy: sweeps over the time step show each integrator's order of
//! convergence on a smooth problem, and `check --cost` names the law's terms.

mod common;

use grainflow::sweep::{self, Sweep};

/// The path of `examples/NAME`.
fn example(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(name)
}

/// Runs the sweep `vary` over `scene` with `base` overrides, on one thread, no output.
fn sweep_one_thread(scene: &std::path::Path, base: &[String], vary: &[sweep::Vary]) -> Sweep {
    sweep::run_sweep(scene, base, vary, &common::opts(false), |_, _, _| {}).expect("sweep")
}

/// One undamped, frictionless sphere of radius `r` on the plane z = 0 under gravity `g`,
/// its centre at height `z0` (overlapping the plane by r − z0), with the material keys and
/// normal law given: the scene of the smooth-problem tests below.
fn sphere_on_plane(material: &str, law: &str, r: f64, g: f64, z0: f64) -> String {
    // A one-sphere lattice: its centre is at min + r.
    let (m0, mz) = (-r, z0 - r);
    format!(
        r#"
[domain]
min = [-0.005, -0.005, -0.002]
max = [0.005, 0.005, 0.005]
gravity = [0.0, 0.0, -{g:?}]

[materials.ball]
{material}
restitution = 1.0
friction = 0.0

[contact]
normal = "{law}"

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]

[[particles]]
type = "lattice"
radius = {r:?}
min = [{m0:?}, {m0:?}, {mz:?}]
count = [1, 1, 1]
max_wall_overlap = 1e-3

[time]
steps = 100
force = true

[output]
vtk_every = 0
stats_every = 10
"#
    )
}

/// Steel-like sphere (R = 1 mm) resting on a plane under gravity, released from above its
/// equilibrium overlap but still in contact: without damping it oscillates in permanent Hertz
/// contact, a smooth problem (no contact starts or ends between steps).
struct Oscillator {
    /// Period of the small oscillations about equilibrium (s).
    period: f64,
    /// Scene text (steps and step set by each sweep).
    text: String,
}

fn oscillator() -> Oscillator {
    let (r, rho, young, nu, g) = (1e-3_f64, 7800.0, 2e11_f64, 0.3_f64, 9.81);
    let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    // Sphere against a plane of the same material: E* = E / (2 (1 − ν²)), R* = R.
    let e_star = young / (2.0 * (1.0 - nu * nu));
    let k_hertz = 4.0 / 3.0 * e_star * r.sqrt();
    let delta_eq = (m * g / k_hertz).powf(2.0 / 3.0);
    let stiffness = 1.5 * k_hertz * delta_eq.sqrt();
    let period = 2.0 * std::f64::consts::PI * (m / stiffness).sqrt();
    // Start at half the equilibrium overlap, at rest: the overlap swings between about
    // 0.5 and 1.4 δ_eq, never losing contact.
    let z0 = r - 0.5 * delta_eq;
    let material = format!("density = {rho:?}\nyoung = {young:?}\npoisson = {nu:?}");
    let text = sphere_on_plane(&material, "hertz", r, g, z0);
    Oscillator { period, text }
}

fn run_order_sweep(integrator: &str) -> (Sweep, Vec<f64>) {
    let osc = oscillator();
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("oscillator.toml");
    std::fs::write(&scene, &osc.text).expect("scene");
    // Three steps of 1/40, 1/80 and 1/160 of the period, and a reference 32× finer than the
    // finest, all over the same end time (5 periods).
    let end = 5.0 * osc.period;
    let fractions = [40.0, 80.0, 160.0, 5120.0];
    let dts: Vec<String> = fractions
        .iter()
        .map(|n| format!("{:?}", osc.period / n))
        .collect();
    let vary = [sweep::parse_vary(&format!("time.dt={}", dts.join(","))).expect("vary")];
    let base = vec![
        format!("time.end={end:?}"),
        format!("time.integrator=\"{integrator}\""),
    ];
    let s = sweep_one_thread(&scene, &base, &vary);
    let errors: Vec<f64> = s.points[..3]
        .iter()
        .map(|p| p.error.expect("error measured against the finest run"))
        .collect();
    (s, errors)
}

fn assert_order(integrator: &str, order: f64) {
    let (s, e) = run_order_sweep(integrator);
    assert_eq!(s.finest, Some(3), "the finest run is the reference");
    let slopes: Vec<f64> = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("{integrator}: errors {e:?} (in radii), observed orders {slopes:?}");
    for slope in &slopes {
        assert!(
            (slope - order).abs() <= 0.3,
            "{integrator}: observed order {slope:.2}, expected {order} ± 0.3 (errors {e:?})"
        );
    }
}

#[test]
fn velocity_verlet_converges_at_second_order() {
    assert_order("verlet", 2.0);
}

#[test]
fn symplectic_euler_converges_at_first_order() {
    assert_order("symplectic_euler", 1.0);
}

#[test]
fn forest_ruth_converges_at_fourth_order() {
    assert_order("forest_ruth", 4.0);
}

/// A glass sphere (R = 1 mm) on a plane under gravity with the linear law, undamped
/// (e = 1) and frictionless, starting at half its equilibrium overlap: an undamped linear
/// spring of stiffness kn on mass m, in permanent contact. Its stability limit for an
/// explicit symplectic scheme is 2·sqrt(m/kn).
fn linear_spring() -> (String, f64) {
    let (r, rho, kn, g) = (1e-3_f64, 2500.0, 2000.0_f64, 9.81);
    let m = rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let delta_eq = m * g / kn;
    let z0 = r - 0.5 * delta_eq;
    let text = sphere_on_plane(
        &format!("density = {rho:?}\nkn = {kn:?}"),
        "hooke",
        r,
        g,
        z0,
    );
    (text, 2.0 * (m / kn).sqrt())
}

#[test]
fn stability_search_finds_the_linear_spring_limit_and_reports_divergence() {
    let (text, theory) = linear_spring();
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("spring.toml");
    std::fs::write(&scene, text).expect("scene");
    let limits = grainflow::sweep::stability::search(
        &scene,
        &[],
        &[
            "verlet".to_string(),
            "symplectic_euler".to_string(),
            "forest_ruth".to_string(),
        ],
        &["hooke".to_string()],
        2000,
        0.01,
        |_, _| {},
    )
    .expect("stability search");
    for l in &limits {
        let stable = l.stable.expect("a stable step") * l.critical;
        let unstable = l.unstable.expect("an unstable step") * l.critical;
        eprintln!(
            "{}: stable up to {stable:.4e} s, diverges from {unstable:.4e} s; 2 sqrt(m/k) = {theory:.4e} s",
            l.integrator
        );
        if l.integrator == "verlet" {
            assert!(
                (stable - theory).abs() <= 0.1 * theory,
                "{}: limit {stable:e} s, theory {theory:e} s",
                l.integrator
            );
        } else if l.integrator == "forest_ruth" {
            // The composed map of the harmonic oscillator, V(w1 h) V(w0 h) V(w1 h), has
            // |trace| ≤ 2 up to hω = 1.5735 (computed from the 2×2 matrices): 0.787 of
            // Verlet's limit, for three force evaluations per step. Past it the
            // oscillation grows until the sphere just leaves the plane at each swing, and
            // there it stays, bounded, without the energy growth or overlap the detector
            // looks for, until about 1.4× the linear limit (1.3e-4 s: an overlap swinging
            // 0 to 2.2 δ_eq instead of 0.5 to 1.5 δ_eq, energy constant). So the detected
            // limit is asserted to lie between the linear one and 1.5× it.
            let want = 0.786_75 * theory;
            assert!(
                stable > 0.95 * want && stable < 1.5 * want,
                "{}: limit {stable:e} s, linear theory {want:e} s",
                l.integrator
            );
        } else {
            // Symplectic Euler's linear limit is the same, but just beyond it the sphere
            // soon leaves the plane and bounces, and its energy then grows slowly: over a
            // 2000-step probe the detected limit lies somewhat higher (1.15× here). Only
            // the order of magnitude is asserted.
            assert!(
                stable > 0.8 * theory && stable < 1.5 * theory,
                "{}: limit {stable:e} s, theory {theory:e} s",
                l.integrator
            );
        }
        // Beyond the limit the run is reported as diverged, with its cause.
        let beyond = l
            .probes
            .iter()
            .find(|p| Some(p.fraction) == l.unstable)
            .and_then(|p| p.diverged.clone())
            .expect("the unstable probe records its divergence");
        assert!(beyond.contains("diverged"), "{beyond}");
    }
}

/// The two-sphere impact converges irregularly: the contact starts and ends between steps,
/// so the error depends on where those instants fall in a step as much as on the
/// integrator's order. Reported (run with --nocapture), not asserted beyond being measured.
#[test]
fn two_sphere_impact_convergence_is_reported() {
    let scene = example("two_sphere_impact.toml");
    let vary = [sweep::parse_vary("time.dt=2e-7,1e-7,5e-8").expect("vary")];
    let s = sweep_one_thread(&scene, &[], &vary);
    let errors: Vec<f64> = s
        .points
        .iter()
        .map(|p| p.error.expect("restitution error measured"))
        .collect();
    let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!(
        "two-sphere impact (Hertz): restitution errors {errors:?}, observed orders {orders:?}"
    );
    assert!(errors
        .iter()
        .all(|e| e.is_finite() && *e >= 0.0 && *e < 0.1));
}

/// A sweep of the rolling sphere (`examples/incline_roll.toml`) is measured against the
/// analytic rolling motion, 5/7 g sin θ down the slope: the errors stay below 1e-3 radii,
/// where sliding without rolling (g sin θ) would be off by 0.96 radii after 0.1 s.
#[test]
fn the_incline_sweep_is_measured_against_rolling_without_slip() {
    let scene = example("incline_roll.toml");
    let vary = [sweep::parse_vary("time.dt=4e-5,2e-5,1e-5").expect("vary")];
    let s = sweep_one_thread(&scene, &[], &vary);
    assert!(
        matches!(s.reference, sweep::Reference::Incline { .. }),
        "{:?}",
        s.reference
    );
    // 0.1 s at 5/7 g sin 20° = 2.40 m/s²: 12.0 mm down the slope, 2.4 radii.
    for p in &s.points {
        let e = p.error.expect("measured against the analytic motion");
        eprintln!("{}: distance error {e:.3e} radii", p.label);
        assert!(e < 1e-3, "{}: {e:e} radii", p.label);
    }
}

/// An elastic binary impact is also measured by its contact duration and peak force
/// against theory (Hertz or linear): the duration within about one step (its resolution)
/// and the peak force within 1e-3, for both laws.
#[test]
fn elastic_impact_sweep_reports_duration_and_peak_force_against_theory() {
    let scene = example("two_sphere_impact.toml");
    let base = vec!["materials.steel.restitution=1.0".to_string()];
    let vary = [
        sweep::parse_vary("time.dt=2e-7,1e-7").expect("vary"),
        sweep::parse_vary("contact.normal=hooke,hertz").expect("vary"),
    ];
    let s = sweep_one_thread(&scene, &base, &vary);
    for p in &s.points {
        let mut sets = base.clone();
        sets.extend(p.sets.iter().map(|(k, v)| format!("{k}={v}")));
        let loaded = grainflow::scene::load(&scene, &sets).expect("scene");
        let theory = sweep::reference::ImpactTheory::for_scene(&loaded).expect("elastic");
        let (duration, force) = p.impact_errors.expect("measured");
        let dt = p.dt.expect("fixed step");
        eprintln!(
            "{}: contact {:.4e} s in theory, duration error {duration:.3e}, peak force error \
             {force:.3e}",
            p.label, theory.duration
        );
        assert!(
            duration <= 1.5 * dt / theory.duration,
            "{}: duration error {duration:e}",
            p.label
        );
        assert!(force < 1e-3, "{}: peak force error {force:e}", p.label);
    }
}

//! The cohesion slot in a composed law, driven by prescribed kinematics: the attraction
//! adds to the normal force and nothing else, and the Coulomb limit sees the repulsive
//! normal force only (a sticky contact keeps its friction). Round-off tolerances (1e-12):
//! these are identities of one call.

use glam::DVec3;

use super::{assert_rel, hertz_material};
use crate::physics::cohesion::{contact_area, Sjkr};
use crate::physics::damping::HertzViscous;
use crate::physics::normal::Hertz;
use crate::physics::rolling::NoRolling;
use crate::physics::tangential::Mindlin;
use crate::physics::{Composed, ContactKinematics, ContactLaw};

type Dry = Composed<Hertz, HertzViscous, Mindlin, NoRolling>;
type Wet = Composed<Hertz, HertzViscous, Mindlin, NoRolling, Sjkr>;

fn kin(overlap: f64, v_rel: DVec3, wall: bool) -> ContactKinematics {
    let r_eff = 5e-4;
    ContactKinematics {
        n: DVec3::Z,
        overlap,
        distance: if wall {
            r_eff - overlap
        } else {
            4.0 * r_eff - overlap
        },
        r_eff,
        m_eff: 1e-5,
        v_rel,
        w_lever: DVec3::ZERO,
        w_rel: DVec3::ZERO,
        wall,
    }
}

#[test]
fn the_attraction_adds_to_the_normal_force_only() {
    let k = 2e5;
    let mut wet_mat = hertz_material(1e7, 0.3, 2500.0, 0.5, 0.4);
    wet_mat.cohesion_energy_density = k;
    let dry_mat = hertz_material(1e7, 0.3, 2500.0, 0.5, 0.4);
    let (wet, dry) = (Wet::new(&[wet_mat]), Dry::new(&[dry_mat]));
    assert!(Wet::name().ends_with("+ sjkr"), "{}", Wet::name());
    assert!(!Dry::name().contains("sjkr"));
    let dt = 1e-6;
    for wall in [false, true] {
        let (mut hw, mut hd) = (Default::default(), Default::default());
        // Approaching, sliding sideways: damping and a tangential spring that slips.
        for step in 0..50 {
            let overlap = 1e-6 * (1.0 + step as f64);
            let k_in = kin(overlap, DVec3::new(0.3, 0.0, -0.01), wall);
            let (fw, fd) = (
                wet.force(0, 0, &k_in, &mut hw, dt),
                dry.force(0, 0, &k_in, &mut hd, dt),
            );
            let pull = k * contact_area(&k_in);
            assert!(pull > 0.0);
            assert_rel(
                fw.force.z,
                fd.force.z - pull,
                1e-12,
                "normal force less k A",
            );
            assert_eq!(fw.force.x, fd.force.x, "tangential force");
            assert_eq!(fw.lever, fd.lever, "lever");
            assert_eq!(
                fw.normal_magnitude, fd.normal_magnitude,
                "|Fn| of the limits"
            );
            assert_eq!(hw, hd, "history");
        }
    }
    // The wet material against itself is attractive at small overlaps at rest.
    let mut h = Default::default();
    let f = wet.force(0, 0, &kin(1e-7, DVec3::ZERO, false), &mut h, dt);
    assert!(f.force.z < 0.0, "{f:?}");
}

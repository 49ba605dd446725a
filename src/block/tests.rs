//! Block tests with small self-contained laws and a serial driver: the block machinery
//! (hand-offs, ghosts, history carry-over) must give the same bits for any decomposition.

use std::collections::BTreeMap;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::*;
use crate::particles::{ParticleState, Particles};
use crate::physics::{ContactForce, ContactKinematics};

/// A linear spring with a tangential spring history (no Coulomb limit): enough to make the
/// result depend on history continuity across hand-offs and rebuilds.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct TestLaw {
    kn: f64,
    kt: f64,
    damp: f64,
}

impl ContactLaw for TestLaw {
    type History = [f64; 3];
    const ROTATES: bool = true;
    const ROLLS: bool = false;
    const HAS_HISTORY: bool = true;

    fn force(
        &self,
        _mi: u16,
        _mj: u16,
        k: &ContactKinematics,
        h: &mut [f64; 3],
        dt: f64,
    ) -> ContactForce {
        let fnm = self.kn * k.overlap - self.damp * k.m_eff * k.vn();
        let slip = k.slip_velocity();
        let mut xi = DVec3::from_array(*h) + slip * dt;
        xi -= k.n * xi.dot(k.n);
        *h = xi.to_array();
        let ft = xi * -self.kt;
        ContactForce {
            force: k.n * fnm + ft,
            lever: k.n.cross(ft),
            rolling: DVec3::ZERO,
            normal_magnitude: fnm.abs(),
        }
    }

    fn describe(&self) -> String {
        "test".into()
    }
}

pub(super) fn params(dims: [u32; 3], last_step: u64) -> BlockParams {
    let grid = BlockGrid::new(DVec3::ZERO, DVec3::new(0.012, 0.012, 0.012), dims);
    BlockParams {
        grid,
        dt: 2.0e-5,
        dt_critical: 1.0e-4,
        gravity: DVec3::new(0.0, 0.0, -9.81),
        skin: 1.0e-4,
        max_radius: 5.0e-4,
        halo: 1.1e-3,
        last_step,
        stats_every: 0,
        frame_every: 0,
        step_rule: StepRule::Fixed,
        integrator: crate::scene::Integrator::VelocityVerlet,
        frame_dir: None,
        max_overlap_ratio: 0.5,
        check_lists: true,
        potential_origin: DVec3::ZERO,
        regions: Vec::new(),
        sinks: Vec::new(),
        inlets: Vec::new(),
        seed: 0,
        first_inserted_id: 0,
        inlet_id_stride: 0,
        wall_speed: 0.0,
        walls: crate::walls::faces(&[crate::walls::WallSpec {
            name: "box".into(),
            shape: crate::walls::WallShape::Box {
                min: DVec3::ZERO,
                max: DVec3::new(0.012, 0.012, 0.012),
            },
            material: 0,
            motion: crate::walls::WallMotion::Fixed,
            until: None,
        }])
        .unwrap(),
    }
}

/// A loose cloud with random-ish velocities, so particles cross block faces often.
fn cloud() -> Vec<ParticleState> {
    let rng = crate::rng::CounterRng::new(3, 0);
    let mut out = Vec::new();
    let mut id = 0;
    for iz in 0..8 {
        for iy in 0..8 {
            for ix in 0..8 {
                let j = |k: u64| (rng.f64_at(id * 6 + k) - 0.5) * 2.0e-4;
                let x = DVec3::new(
                    1.0e-3 + ix as f64 * 1.3e-3 + j(0),
                    1.0e-3 + iy as f64 * 1.3e-3 + j(1),
                    1.0e-3 + iz as f64 * 1.3e-3 + j(2),
                );
                let v = DVec3::new(j(3), j(4), j(5)) * 2000.0;
                let r = 4.0e-4 + 1.0e-4 * rng.f64_at(id * 6 + 100_000);
                let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
                out.push(ParticleState {
                    id,
                    x,
                    v,
                    omega: DVec3::ZERO,
                    radius: r,
                    inv_mass: 1.0 / m,
                    inv_inertia: 1.0 / (0.4 * m * r * r),
                    material: 0,
                    x_exch: x,
                });
                id += 1;
            }
        }
    }
    out
}

/// Messages waiting per receiving block.
type Mailboxes = BTreeMap<u32, Vec<(u32, HaloMsg<[f64; 3]>)>>;

/// Runs all blocks serially (the reference driver) and returns the final states by id.
fn run_serial(dims: [u32; 3], steps: u64) -> Vec<ParticleState> {
    run_serial_observed(dims, steps, |_, _, _| {})
}

/// Bits of (x, v, ω) of every owned particle by id, as the blocks left them after a step.
type OwnedBits = BTreeMap<u64, [u64; 9]>;

/// [`run_serial`], calling `observe(block, owners, updates)` after each block's step, with
/// `owners` the owned particles' bits as all blocks left them after the previous step (the
/// particles in flight to a new owner included) and `updates` the number of ghost updates
/// the step received.
fn run_serial_observed(
    dims: [u32; 3],
    steps: u64,
    mut observe: impl FnMut(&Block<TestLaw>, &OwnedBits, usize),
) -> Vec<ParticleState> {
    let p = params(dims, steps);
    let law = TestLaw {
        kn: 500.0,
        kt: 150.0,
        damp: 20.0,
    };
    let all = cloud();
    let mut blocks: Vec<Block<TestLaw>> = (0..p.grid.len() as u32)
        .map(|b| {
            let owned: Vec<ParticleState> = all
                .iter()
                .copied()
                .filter(|s| p.grid.owner_of(s.x) == b)
                .collect();
            Block::new(b, p.clone(), law.clone(), Particles::from_states(&owned))
        })
        .collect();
    let mut inbox: Mailboxes = BTreeMap::new();
    for b in blocks.iter_mut() {
        let from = b.id();
        for (to, m) in b.start().unwrap() {
            inbox.entry(to).or_default().push((from, m));
        }
    }
    let owned_bits = |blocks: &[Block<TestLaw>], inbox: &Mailboxes| -> OwnedBits {
        let in_flight = inbox
            .values()
            .flatten()
            .flat_map(|(_, m)| m.arrivals.clone());
        let states: Vec<ParticleState> = blocks
            .iter()
            .flat_map(|b| b.owned_states())
            .chain(in_flight)
            .collect();
        bits(&states).into_iter().collect()
    };
    let mut owners = owned_bits(&blocks, &inbox);
    for step in 0..=steps {
        let mut next: Mailboxes = BTreeMap::new();
        for b in blocks.iter_mut() {
            let mut msgs = inbox.remove(&b.id()).unwrap_or_default();
            msgs.sort_by_key(|m| m.0);
            let updates = msgs
                .iter()
                .filter(|(_, m)| matches!(m.ghosts, GhostPayload::Update { .. }))
                .count();
            let out = b.step(step, msgs).unwrap();
            observe(b, &owners, updates);
            for (to, m) in out.outbox {
                next.entry(to).or_default().push((b.id(), m));
            }
        }
        inbox = next;
        owners = owned_bits(&blocks, &inbox);
    }
    let mut states: Vec<ParticleState> = blocks.iter().flat_map(|b| b.owned_states()).collect();
    states.sort_by_key(|s| s.id);
    states
}

fn bits(states: &[ParticleState]) -> Vec<(u64, [u64; 9])> {
    states
        .iter()
        .map(|s| {
            let mut b = [0u64; 9];
            for (k, v) in [s.x, s.v, s.omega].iter().enumerate() {
                for c in 0..3 {
                    b[3 * k + c] = v[c].to_bits();
                }
            }
            (s.id, b)
        })
        .collect()
}

#[test]
fn any_decomposition_gives_the_same_bits() {
    let steps = 400;
    let reference = run_serial([1, 1, 1], steps);
    assert_eq!(reference.len(), 512);
    // The cloud must actually move and collide for the test to mean something.
    let start = cloud();
    let moved = reference
        .iter()
        .zip(&start)
        .filter(|(a, b)| (a.x - b.x).length() > 1.0e-4)
        .count();
    assert!(moved > 400, "only {moved} particles moved");
    for dims in [[2, 2, 2], [3, 2, 4], [4, 1, 1]] {
        let got = run_serial(dims, steps);
        assert_eq!(bits(&got), bits(&reference), "blocks {dims:?}");
    }
}

/// Ghost updates carry no positions: receivers drift them. Every ghost a block computed with
/// must hold its owner's position, velocity and angular velocity bit for bit.
#[test]
fn ghosts_hold_their_owners_bits() {
    let mut checked = 0usize;
    let mut updates = 0usize;
    run_serial_observed([3, 2, 2], 300, |b, owners, received| {
        let p = b.particles();
        updates += received;
        for i in p.n_owned..p.len() {
            let mut got = [0u64; 9];
            for (k, v) in [p.x[i], p.v[i], p.omega[i]].iter().enumerate() {
                for c in 0..3 {
                    got[3 * k + c] = v[c].to_bits();
                }
            }
            let want = owners
                .get(&p.id[i])
                .expect("a ghost of an existing particle");
            assert_eq!(&got, want, "block {} ghost {}", b.id(), p.id[i]);
            checked += 1;
        }
    });
    assert!(checked > 10_000, "only {checked} ghost states checked");
    assert!(updates > 1000, "only {updates} ghost updates received");
}

#[test]
fn block_round_trips_through_a_snapshot() {
    let p = params([2, 2, 2], 10);
    let law = TestLaw {
        kn: 500.0,
        kt: 150.0,
        damp: 20.0,
    };
    let owned: Vec<ParticleState> = cloud()
        .into_iter()
        .filter(|s| p.grid.owner_of(s.x) == 0)
        .collect();
    let b = Block::new(0, p, law, Particles::from_states(&owned));
    let bytes = grainflow_runtime::pack(&b).unwrap();
    let back: Block<TestLaw> = grainflow_runtime::unpack(&bytes).unwrap();
    assert_eq!(back.owned_states(), b.owned_states());
    assert!(grainflow_runtime::unpack::<Block<TestLaw>>(&bytes[..bytes.len() / 2]).is_err());
}

//! Messages between neighbouring blocks: ghosts (halo) and hand-offs.
//!
//! Every step a block sends each neighbour one [`HaloMsg`]. Between exchanges the ghost part
//! is an [`GhostPayload::Update`]: velocities and angular velocities only, as contiguous
//! arrays in the order of the last full set; the receiver drifts the ghosts' positions itself
//! (see [`GhostPayload::Update`]). After the sender's owned set changed
//! it is a [`GhostPayload::Full`] set (ids, radii, masses, materials too), and particles that
//! crossed into the receiver travel as hand-offs together with their contact history.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::clock::Probe;
use crate::particles::ParticleState;

/// Contact history of one particle pair, keyed by the ordered global ids (lower first).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairHistory<H> {
    /// Lower global id.
    pub lo: u64,
    /// Higher global id.
    pub hi: u64,
    /// The law's history.
    pub history: H,
}

/// Contact history of one particle–wall-face contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallHistory<H> {
    /// Particle global id.
    pub id: u64,
    /// Wall face index.
    pub face: u16,
    /// The law's history.
    pub history: H,
}

/// A full ghost set: everything the receiver needs to compute contacts with these particles.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GhostSet {
    /// Global ids.
    pub id: Vec<u64>,
    /// Radii (m).
    pub radius: Vec<f64>,
    /// 1 / mass (1/kg).
    pub inv_mass: Vec<f64>,
    /// Material indices.
    pub material: Vec<u16>,
    /// Positions (m).
    pub x: Vec<DVec3>,
    /// Velocities (m/s).
    pub v: Vec<DVec3>,
    /// Angular velocities (rad/s).
    pub omega: Vec<DVec3>,
}

/// The ghost part of a halo message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum GhostPayload {
    /// A new ghost set, replacing the previous one from this sender.
    Full(GhostSet),
    /// New kinematics for the previous set, same order and length.
    ///
    /// Positions are not sent: between two messages an owner changes a particle's position
    /// only by its drift, `x(n+1) = x(n) + v(n+½) dt(n)`, and every block knows `dt(n)` (the
    /// clocks agree, see [`super::clock`]) and holds the ghost's `x(n)` bit for bit, so the
    /// receiver repeats that one rounded addition on the same bits and gets the owner's
    /// `x(n+1)` exactly. A third of every step's halo bytes stay home.
    Update {
        /// Velocities (m/s), `v(n+½)`.
        v: Vec<DVec3>,
        /// Angular velocities (rad/s); empty when the scene has no rotation.
        omega: Vec<DVec3>,
    },
}

/// One step's message from a block to one neighbour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HaloMsg<H> {
    /// Particles that now belong to the receiver.
    pub arrivals: Vec<ParticleState>,
    /// Contact history of the arrivals' particle contacts.
    pub pair_history: Vec<PairHistory<H>>,
    /// Contact history of the arrivals' wall contacts.
    pub wall_history: Vec<WallHistory<H>>,
    /// Ghosts for the receiver.
    pub ghosts: GhostPayload,
    /// The sender's spreading state probe, for adaptive steps (see [`super::clock`]).
    pub probe: Probe,
}

impl<H> HaloMsg<H> {
    /// Whether this message changes the receiver's particle layout (arrivals or a new
    /// ghost set), which forces a neighbour-list rebuild there.
    pub fn is_structural(&self) -> bool {
        !self.arrivals.is_empty() || matches!(self.ghosts, GhostPayload::Full(_))
    }
}

/// Recycled buffers of ghost updates.
///
/// Between exchanges every block sends each neighbour the same number of velocities and
/// angular velocities every step, and each receiver drops the message once it
/// copied it in. Instead of a `malloc`/`free` pair per array, message and step, receivers give
/// the arrays back here and senders take them again. The pool is per thread (no locking); a
/// thread that receives more than it sends drops the excess (each size class and the whole
/// pool are bounded), one that sends more allocates. Reuse never changes any value sent.
pub(crate) mod buffers {
    use std::cell::RefCell;

    use glam::DVec3;

    /// Size classes: class `k` holds buffers whose capacity is in `2^k .. 2^(k+1)`.
    const CLASSES: usize = 28;
    /// At most this many buffers per class.
    const PER_CLASS: usize = 256;
    /// At most this many bytes pooled per thread.
    const MAX_BYTES: usize = 64 << 20;

    struct Pool {
        classes: [Vec<Vec<DVec3>>; CLASSES],
        bytes: usize,
    }

    thread_local! {
        static POOL: RefCell<Pool> = RefCell::new(Pool {
            classes: std::array::from_fn(|_| Vec::new()),
            bytes: 0,
        });
    }

    /// An empty buffer with room for at least `n` vectors.
    pub(crate) fn take(n: usize) -> Vec<DVec3> {
        if n == 0 {
            return Vec::new();
        }
        let want = n.next_power_of_two();
        // Every buffer of class log2(want) has room for `want >= n` vectors.
        let class = want.trailing_zeros() as usize;
        if class < CLASSES {
            let reused = POOL
                .try_with(|pool| {
                    let mut pool = pool.borrow_mut();
                    let v = pool.classes[class].pop()?;
                    pool.bytes -= v.capacity() * std::mem::size_of::<DVec3>();
                    Some(v)
                })
                .ok()
                .flatten();
            if let Some(v) = reused {
                debug_assert!(v.is_empty() && v.capacity() >= n);
                return v;
            }
        }
        Vec::with_capacity(want)
    }

    /// Gives a buffer back for reuse (or drops it if the pool is full).
    pub(crate) fn give(mut v: Vec<DVec3>) {
        let cap = v.capacity();
        if cap == 0 {
            return;
        }
        let class = cap.ilog2() as usize;
        let bytes = cap * std::mem::size_of::<DVec3>();
        if class >= CLASSES {
            return;
        }
        v.clear();
        let _ = POOL.try_with(|pool| {
            let mut pool = pool.borrow_mut();
            if pool.classes[class].len() < PER_CLASS && pool.bytes + bytes <= MAX_BYTES {
                pool.bytes += bytes;
                pool.classes[class].push(v);
            }
        });
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn buffers_are_reused_with_enough_room() {
            let mut a = take(100);
            assert!(a.capacity() >= 100);
            a.extend(std::iter::repeat_n(DVec3::ONE, 100));
            let p = a.as_ptr();
            give(a);
            let b = take(70);
            assert!(b.is_empty() && b.capacity() >= 70);
            assert_eq!(b.as_ptr(), p, "same size class: reused");
            give(b);
            let c = take(300);
            assert!(c.capacity() >= 300);
            // An exact-capacity buffer (e.g. decoded from the wire) only serves requests it
            // can hold.
            give(Vec::with_capacity(100));
            assert!(take(120).capacity() >= 120);
            assert!(take(64).capacity() >= 64);
        }
    }
}

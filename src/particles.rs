//! Particle storage as a struct of arrays.
//!
//! A block keeps one [`Particles`] whose first `n_owned` entries are the particles it owns
//! and whose remaining entries are ghosts (read-only copies of neighbours' particles). The
//! owned/ghost split is an index range, not a flag, so hot loops never test it per particle.
//!
//! Field roles (what travels where):
//!
//! | field        | halo (ghost) | hand-off | checkpoint |
//! |--------------|--------------|----------|------------|
//! | `id`         | full sets    | yes      | yes        |
//! | `x`, `v`, `omega` | every step | yes  | yes        |
//! | `radius`, `inv_mass`, `material` | full sets | yes | yes |
//! | `inv_inertia`, `x_exch` (owned only) | no | yes | yes |
//! | `x_list`     | no (local)   | no       | yes        |

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Struct-of-arrays particle store: owned particles first, then ghosts.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    /// Number of owned particles (the rest are ghosts).
    pub n_owned: usize,
    /// Global ids.
    pub id: Vec<u64>,
    /// Positions (m).
    pub x: Vec<DVec3>,
    /// Velocities (m/s): v(n−½) between steps, v(0) before the first step.
    pub v: Vec<DVec3>,
    /// Angular velocities (rad/s), same time level as `v`.
    pub omega: Vec<DVec3>,
    /// Radii (m).
    pub radius: Vec<f64>,
    /// 1 / mass (1/kg).
    pub inv_mass: Vec<f64>,
    /// Material index.
    pub material: Vec<u16>,
    /// Positions at the last neighbour-list build, owned and ghosts (m).
    pub x_list: Vec<DVec3>,
    /// 1 / moment of inertia (1/(kg·m²)), owned only.
    pub inv_inertia: Vec<f64>,
    /// Positions at the particle's last exchange (hand-off and ghost selection), owned
    /// only (m).
    pub x_exch: Vec<DVec3>,
}

/// One particle's full state, as handed off between blocks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParticleState {
    /// Global id.
    pub id: u64,
    /// Position (m).
    pub x: DVec3,
    /// Velocity (m/s).
    pub v: DVec3,
    /// Angular velocity (rad/s).
    pub omega: DVec3,
    /// Radius (m).
    pub radius: f64,
    /// 1 / mass (1/kg).
    pub inv_mass: f64,
    /// 1 / moment of inertia (1/(kg·m²)).
    pub inv_inertia: f64,
    /// Material index.
    pub material: u16,
    /// Position at its last exchange (m).
    pub x_exch: DVec3,
}

/// Mass (kg) of a sphere of radius `r` (m) and density `rho` (kg/m³).
pub fn sphere_mass(r: f64, rho: f64) -> f64 {
    rho * (4.0 / 3.0) * std::f64::consts::PI * r * r * r
}

impl ParticleState {
    /// A solid sphere of radius `r` (m) and density `rho` (kg/m³) at `x` moving at `v`
    /// and spinning at `omega`: its mass and moment of inertia (2/5 m r²) from them.
    pub fn sphere(
        id: u64,
        x: DVec3,
        v: DVec3,
        omega: DVec3,
        (r, rho): (f64, f64),
        material: u16,
    ) -> Self {
        let m = sphere_mass(r, rho);
        ParticleState {
            id,
            x,
            v,
            omega,
            radius: r,
            inv_mass: 1.0 / m,
            inv_inertia: 1.0 / (0.4 * m * r * r),
            material,
            x_exch: x,
        }
    }
}

impl Particles {
    /// Total number of particles, owned and ghosts.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether there are no particles at all.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// An empty store with room for `n` owned particles.
    pub fn with_capacity(n: usize) -> Self {
        Particles {
            n_owned: 0,
            id: Vec::with_capacity(n),
            x: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
            omega: Vec::with_capacity(n),
            radius: Vec::with_capacity(n),
            inv_mass: Vec::with_capacity(n),
            material: Vec::with_capacity(n),
            x_list: Vec::with_capacity(n),
            inv_inertia: Vec::with_capacity(n),
            x_exch: Vec::with_capacity(n),
        }
    }

    /// A store owning exactly `states`.
    pub fn from_states(states: &[ParticleState]) -> Self {
        let mut p = Particles::with_capacity(states.len());
        for s in states {
            p.push_owned(s);
        }
        p
    }

    /// Number of ghosts.
    pub fn n_ghosts(&self) -> usize {
        self.id.len() - self.n_owned
    }

    /// The full state of owned particle `i`.
    pub fn state(&self, i: usize) -> ParticleState {
        ParticleState {
            id: self.id[i],
            x: self.x[i],
            v: self.v[i],
            omega: self.omega[i],
            radius: self.radius[i],
            inv_mass: self.inv_mass[i],
            inv_inertia: self.inv_inertia[i],
            material: self.material[i],
            x_exch: self.x_exch[i],
        }
    }

    /// Drops every ghost, keeping the owned particles.
    pub fn clear_ghosts(&mut self) {
        let n = self.n_owned;
        self.id.truncate(n);
        self.x.truncate(n);
        self.v.truncate(n);
        self.omega.truncate(n);
        self.radius.truncate(n);
        self.inv_mass.truncate(n);
        self.material.truncate(n);
        self.x_list.truncate(n);
    }

    /// Appends an owned particle; there must be no ghosts.
    pub fn push_owned(&mut self, p: &ParticleState) {
        debug_assert_eq!(self.n_ghosts(), 0);
        self.id.push(p.id);
        self.x.push(p.x);
        self.v.push(p.v);
        self.omega.push(p.omega);
        self.radius.push(p.radius);
        self.inv_mass.push(p.inv_mass);
        self.material.push(p.material);
        self.x_list.push(p.x);
        self.inv_inertia.push(p.inv_inertia);
        self.x_exch.push(p.x_exch);
        self.n_owned += 1;
    }

    /// Appends owned particles after the owned ones, before the ghosts (whose order is
    /// kept, so ghost sections, which count from the first ghost, stay valid).
    pub fn push_owned_keep_ghosts(&mut self, new: &[ParticleState]) {
        let n = self.n_owned;
        fn insert<T: Copy>(v: &mut Vec<T>, at: usize, items: impl Iterator<Item = T>) {
            let tail = v.split_off(at.min(v.len()));
            v.extend(items);
            v.extend_from_slice(&tail);
        }
        insert(&mut self.id, n, new.iter().map(|p| p.id));
        insert(&mut self.x, n, new.iter().map(|p| p.x));
        insert(&mut self.v, n, new.iter().map(|p| p.v));
        insert(&mut self.omega, n, new.iter().map(|p| p.omega));
        insert(&mut self.radius, n, new.iter().map(|p| p.radius));
        insert(&mut self.inv_mass, n, new.iter().map(|p| p.inv_mass));
        insert(&mut self.material, n, new.iter().map(|p| p.material));
        insert(&mut self.x_list, n, new.iter().map(|p| p.x));
        insert(&mut self.inv_inertia, n, new.iter().map(|p| p.inv_inertia));
        insert(&mut self.x_exch, n, new.iter().map(|p| p.x_exch));
        self.n_owned += new.len();
    }

    /// Keeps only the owned particles listed in `order` (indices into the current owned
    /// particles), in that order; there must be no ghosts.
    pub fn reorder_owned(&mut self, order: &[u32]) {
        debug_assert_eq!(self.n_ghosts(), 0);
        fn take<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            let new: Vec<T> = order.iter().map(|&i| v[i as usize]).collect();
            *v = new;
        }
        take(&mut self.id, order);
        take(&mut self.x, order);
        take(&mut self.v, order);
        take(&mut self.omega, order);
        take(&mut self.radius, order);
        take(&mut self.inv_mass, order);
        take(&mut self.material, order);
        take(&mut self.x_list, order);
        take(&mut self.inv_inertia, order);
        take(&mut self.x_exch, order);
        self.n_owned = order.len();
    }

    /// Releases spare capacity (after a layout change) so memory tracks the particle count.
    pub fn shrink(&mut self) {
        self.id.shrink_to_fit();
        self.x.shrink_to_fit();
        self.v.shrink_to_fit();
        self.omega.shrink_to_fit();
        self.radius.shrink_to_fit();
        self.inv_mass.shrink_to_fit();
        self.material.shrink_to_fit();
        self.x_list.shrink_to_fit();
        self.inv_inertia.shrink_to_fit();
        self.x_exch.shrink_to_fit();
    }
}

impl Particles {
    /// Reorders (and filters) the owned particles by `order` (indices into the current owned
    /// particles) while keeping the ghosts, in their order, after them.
    pub fn reorder_owned_keep_ghosts(&mut self, order: &[u32]) {
        let n = self.n_owned;
        fn take<T: Copy>(v: &mut Vec<T>, order: &[u32], n: usize, has_ghosts: bool) {
            let mut new: Vec<T> = Vec::with_capacity(order.len() + v.len() - n.min(v.len()));
            new.extend(order.iter().map(|&i| v[i as usize]));
            if has_ghosts {
                new.extend_from_slice(&v[n..]);
            }
            *v = new;
        }
        take(&mut self.id, order, n, true);
        take(&mut self.x, order, n, true);
        take(&mut self.v, order, n, true);
        take(&mut self.omega, order, n, true);
        take(&mut self.radius, order, n, true);
        take(&mut self.inv_mass, order, n, true);
        take(&mut self.material, order, n, true);
        take(&mut self.x_list, order, n, true);
        take(&mut self.inv_inertia, order, n, false);
        take(&mut self.x_exch, order, n, false);
        self.n_owned = order.len();
    }
}

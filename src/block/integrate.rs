//! Integration of the owned particles: velocity Verlet (also the substeps of Forest–Ruth,
//! see [`super::clock`]) or symplectic Euler.
//!
//! Each particle's contact force was summed by [`super::contacts`] (pairs in ascending
//! partner-id order, then walls in face order); gravity is added here as an acceleration.
//! The half-kick that completes v(n) (over the previous step's size) is followed by the
//! half-kick and drift of step n+1 (as in LAMMPS, the forces of a step use the positions
//! x(n) and the velocities v(n−½)).

use glam::DVec3;

use super::clock::{Probe, StepRule};
use super::contacts::ContactSummary;
use super::report::Observation;
use super::{Block, BlockError, BlockFrame, BlockStats, RegionSums};
use crate::physics::ContactLaw;
use crate::scene::Integrator;

impl<L: ContactLaw> Block<L> {
    /// Gathers forces, integrates step `step` with the run's scheme and returns the report
    /// due at this step.
    #[inline(always)]
    pub(crate) fn integrate(
        &mut self,
        step: u64,
        contact: ContactSummary,
    ) -> Result<Option<Observation>, BlockError> {
        match self.params.integrator {
            Integrator::VelocityVerlet | Integrator::ForestRuth => {
                self.integrate_with::<true>(step, contact)
            }
            Integrator::SymplecticEuler => self.integrate_with::<false>(step, contact),
        }
    }

    /// The integration loop, for velocity Verlet (`VERLET`) or symplectic Euler. Forces
    /// `f(n)` are those at `x(n)`. Verlet: `v(n) = v(n−½) + a(n) dt/2` (reported), then
    /// `v(n+½) = v(n) + a(n) dt/2`, `x(n+1) = x(n) + v(n+½) dt`. Symplectic Euler: `v(n)`
    /// is reported, then `v(n+1) = v(n) + a(n) dt`, `x(n+1) = x(n) + v(n+1) dt`.
    #[inline(always)]
    fn integrate_with<const VERLET: bool>(
        &mut self,
        step: u64,
        contact: ContactSummary,
    ) -> Result<Option<Observation>, BlockError> {
        let params = &self.params;
        let clock = &self.clock;
        let last = clock.is_last(params, step);
        let whole = clock.whole_step(params, step);
        let want_stats = whole.is_some_and(|n| params.wants_stats(n, last));
        let want_frame = whole.is_some_and(|n| params.wants_frame(n, last));
        let time = clock.time(params, step);
        let adaptive = matches!(params.step_rule, StepRule::Adaptive(_));
        let first = self.first;
        let dt = clock.dt(params, step);
        let half_prev = 0.5 * clock.dt_prev();
        let half = 0.5 * dt;
        let g = params.gravity;
        let origin = params.potential_origin;
        let n_owned = self.p.n_owned;
        let mut stats = BlockStats {
            particles: n_owned as u64,
            contacts: contact.contacts,
            wall_contacts: contact.wall_contacts,
            max_overlap_ratio: contact.max_overlap_ratio,
            regions: if want_stats {
                vec![RegionSums::default(); params.regions.len()]
            } else {
                Vec::new()
            },
            removed: if want_stats {
                self.removed.clone()
            } else {
                Vec::new()
            },
            inserted: if want_stats {
                self.inserted.clone()
            } else {
                Vec::new()
            },
            ..BlockStats::default()
        };
        let mut frame = want_frame.then(|| BlockFrame {
            id: Vec::with_capacity(n_owned),
            x: Vec::with_capacity(n_owned),
            v: Vec::with_capacity(n_owned),
            omega: Vec::with_capacity(n_owned),
            radius: Vec::with_capacity(n_owned),
            material: Vec::with_capacity(n_owned),
            force: Vec::with_capacity(n_owned),
        });
        let s = &mut self.scratch;
        let p = &mut self.p;
        let mut bad: Option<usize> = None;
        let half_skin = 0.5 * params.skin;
        let limit = half_skin * half_skin;
        let mut moved_list = false;
        let mut moved_exch = false;
        let sinks = &params.sinks;
        let mut in_sink = false;
        let mut fastest2 = 0.0f64;
        for i in 0..n_owned {
            let f = s.force[i];
            let t = if L::ROTATES { s.torque[i] } else { DVec3::ZERO };
            // Cleared for the next step's forces (see `compute_forces`).
            s.force[i] = DVec3::ZERO;
            if L::ROTATES {
                s.torque[i] = DVec3::ZERO;
            }
            let ri = p.radius[i];
            let inv_m = p.inv_mass[i];
            let acc = f * inv_m + g;
            let mut v = p.v[i];
            if VERLET && !first {
                v += acc * half_prev;
            }
            let mut w = p.omega[i];
            let alpha = if L::ROTATES {
                t * p.inv_inertia[i]
            } else {
                DVec3::ZERO
            };
            if VERLET && L::ROTATES && !first {
                w += alpha * half_prev;
            }
            if want_stats {
                let m = 1.0 / inv_m;
                let e = &mut stats.energy;
                e.translational.add(0.5 * m * v.dot(v));
                if L::ROTATES {
                    e.rotational.add(0.5 * w.dot(w) / p.inv_inertia[i]);
                }
                e.potential.add(-(m * g.dot(p.x[i] - origin)));
                stats.note_speed(p.id[i], v.dot(v));
                for (sums, region) in stats.regions.iter_mut().zip(&params.regions) {
                    if region.contains(p.x[i]) {
                        sums.count += 1;
                        sums.mass.add(m);
                    }
                }
            }
            if let Some(fr) = frame.as_mut() {
                fr.id.push(p.id[i]);
                fr.x.push(p.x[i]);
                fr.v.push(v);
                fr.omega.push(w);
                fr.radius.push(ri);
                fr.material.push(p.material[i]);
                fr.force.push(f);
            }
            if !last {
                let kick = if VERLET { half } else { dt };
                v += acc * kick;
                if L::ROTATES {
                    w += alpha * kick;
                }
                if adaptive {
                    fastest2 = fastest2.max(v.dot(v));
                }
                let x = p.x[i] + v * dt;
                if !(x.x + x.y + x.z + v.x + v.y + v.z).is_finite() && bad.is_none() {
                    bad = Some(i);
                }
                moved_list |= (x - p.x_list[i]).length_squared() > limit;
                moved_exch |= (x - p.x_exch[i]).length_squared() > limit;
                if !sinks.is_empty() {
                    in_sink |= sinks.iter().any(|s| s.contains(x));
                }
                p.x[i] = x;
            }
            p.v[i] = v;
            p.omega[i] = w;
        }
        if let Some(i) = bad {
            return Err(BlockError::Diverged {
                step,
                particle: p.id[i],
                detail: "position or velocity is not finite".into(),
                cause: "the time step is too large for the contact stiffness, or a force \
                        law produced infinities (check time.dt and the materials)"
                    .into(),
            });
        }
        self.first = false;
        if adaptive {
            self.clock.observe(Probe {
                speed: fastest2.sqrt(),
                overlap_ratio: contact.max_overlap_ratio,
            });
        }
        self.clock.end_step(&self.params, step, dt);
        self.owned_moved_since_list |= moved_list;
        self.owned_moved_since_exchange |= moved_exch;
        self.owned_in_sink |= in_sink;
        stats.fastest.1 = stats.fastest.1.sqrt();
        stats.settle_energies();
        if !want_stats && frame.is_none() {
            return Ok(None);
        }
        Ok(Some(Observation {
            stats: want_stats.then_some(stats),
            frame,
            time_step: whole.unwrap_or(0),
            time,
        }))
    }
}

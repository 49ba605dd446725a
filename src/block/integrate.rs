//! The ordered gather and velocity-Verlet integration of the owned particles.
//!
//! Each particle's force is summed from its pair contacts in ascending partner-id order, then
//! its wall contacts in face order; gravity is added as an acceleration. The half-kick that
//! completes v(n) is followed by the half-kick and drift of step n+1 (as in LAMMPS, the
//! forces of a step use the positions x(n) and the velocities v(n−½)).

use glam::DVec3;

use super::contacts::{at, ContactSummary};
use super::{Block, BlockError, BlockFrame, BlockReport, BlockStats};
use crate::physics::ContactLaw;

impl<L: ContactLaw> Block<L> {
    /// Gathers forces, integrates step `step` and returns the report due at this step.
    pub(crate) fn integrate(
        &mut self,
        step: u64,
        contact: ContactSummary,
    ) -> Result<Option<BlockReport>, BlockError> {
        let params = &self.params;
        let want_stats = params.wants_stats(step);
        let want_frame = params.wants_frame(step);
        let last = step == params.last_step;
        let first = self.first;
        let dt = params.dt;
        let half = 0.5 * dt;
        let g = params.gravity;
        let origin = params.grid.min;
        let n_owned = self.p.n_owned;
        let mut stats = BlockStats {
            particles: n_owned as u64,
            contacts: contact.contacts,
            wall_contacts: contact.wall_contacts,
            max_overlap_ratio: contact.max_overlap_ratio,
            ..BlockStats::default()
        };
        let mut frame = want_frame.then(|| BlockFrame {
            id: Vec::with_capacity(n_owned),
            x: Vec::with_capacity(n_owned),
            v: Vec::with_capacity(n_owned),
            omega: Vec::with_capacity(n_owned),
            radius: Vec::with_capacity(n_owned),
            force: Vec::with_capacity(n_owned),
        });
        let s = &self.scratch;
        let gi = &self.gather;
        // The gather index and the scratch arrays were built together from one pair list
        // (checked in `compute_forces`), so every entry indexes them in bounds.
        debug_assert!(gi.entries.iter().all(|&e| ((e >> 1) as usize) < s.force.len()));
        let wl = &self.wall_list;
        let p = &mut self.p;
        let mut bad: Option<usize> = None;
        for i in 0..n_owned {
            let mut f = DVec3::ZERO;
            let mut t = DVec3::ZERO;
            let ri = p.radius[i];
            for &e in &gi.entries[gi.offsets[i] as usize..gi.offsets[i + 1] as usize] {
                let k = (e >> 1) as usize;
                if !at(&s.active, k) {
                    continue;
                }
                if e & 1 == 0 {
                    f += at(&s.force, k);
                    if L::ROTATES {
                        t += at(&s.lever, k) * -ri;
                    }
                    if L::ROLLS {
                        t += at(&s.rolling, k);
                    }
                } else {
                    f -= at(&s.force, k);
                    if L::ROTATES {
                        t += at(&s.lever, k) * -ri;
                    }
                    if L::ROLLS {
                        t -= at(&s.rolling, k);
                    }
                }
            }
            for k in wl.offsets[i] as usize..wl.offsets[i + 1] as usize {
                if !s.wall_active[k] {
                    continue;
                }
                f += s.wall_force[k];
                if L::ROTATES {
                    t += s.wall_lever[k] * -ri;
                }
                if L::ROLLS {
                    t += s.wall_rolling[k];
                }
            }
            let inv_m = p.inv_mass[i];
            let acc = f * inv_m + g;
            let mut v = p.v[i];
            if !first {
                v += acc * half;
            }
            let mut w = p.omega[i];
            let alpha = if L::ROTATES {
                t * p.inv_inertia[i]
            } else {
                DVec3::ZERO
            };
            if L::ROTATES && !first {
                w += alpha * half;
            }
            if want_stats {
                let m = 1.0 / inv_m;
                stats.ke_translational += 0.5 * m * v.dot(v);
                if L::ROTATES {
                    stats.ke_rotational += 0.5 * w.dot(w) / p.inv_inertia[i];
                }
                stats.potential -= m * g.dot(p.x[i] - origin);
                let speed2 = v.dot(v);
                if speed2 > stats.fastest.1 {
                    stats.fastest = (p.id[i], speed2);
                }
            }
            if let Some(fr) = frame.as_mut() {
                fr.id.push(p.id[i]);
                fr.x.push(p.x[i]);
                fr.v.push(v);
                fr.omega.push(w);
                fr.radius.push(ri);
                fr.force.push(f);
            }
            if !last {
                v += acc * half;
                if L::ROTATES {
                    w += alpha * half;
                }
                let x = p.x[i] + v * dt;
                if !(x.x + x.y + x.z + v.x + v.y + v.z).is_finite() && bad.is_none() {
                    bad = Some(i);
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
        stats.fastest.1 = stats.fastest.1.sqrt();
        if !want_stats && frame.is_none() {
            return Ok(None);
        }
        Ok(Some(BlockReport {
            stats: want_stats.then_some(stats),
            frame,
        }))
    }
}

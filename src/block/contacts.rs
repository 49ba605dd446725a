//! The force kernel: every candidate pair and wall contact evaluated once per step and added
//! into the particles' force and torque accumulators.
//!
//! Pairs are oriented canonically (lower id first), so a pair that straddles two blocks is
//! computed by both with identical inputs and identical bits; the pair list is sorted by ids,
//! so the additions into each particle happen in ascending partner-id order (see
//! [`crate::neighbour::verlet`]); wall forces follow, in face order. Only contacts add
//! anything (a non-touching pair adds not even +0.0, which could flip the sign of a zero).

use glam::DVec3;

use super::{Block, BlockError, WallList};
use crate::physics::{ContactKinematics, ContactLaw};
use crate::walls::{triangle, FaceShape, Region, WallFace};

/// What the force pass saw, for statistics and divergence checks.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactSummary {
    /// Pair contacts counted once (by the owner of the lower-id particle).
    pub contacts: u64,
    /// Wall contacts.
    pub wall_contacts: u64,
    /// Largest overlap / smaller radius.
    pub max_overlap_ratio: f64,
}

/// `s[i]` without a bounds check.
///
/// The hot loops index particle arrays by the pair list's local indices. Those are checked
/// once per step instead of per access: [`Block::compute_forces`] verifies that the lists
/// were built for the current particle count (every layout change forces a rebuild), and the
/// list builder only produces indices below that count.
#[inline(always)]
pub(crate) fn at<T: Copy>(s: &[T], i: usize) -> T {
    debug_assert!(i < s.len());
    // SAFETY: callers guarantee `i < s.len()` (see above).
    unsafe { *s.get_unchecked(i) }
}

/// The largest overlap ratio (overlap / smaller radius) of a set of pair contacts, and the
/// first pair (in list order) that has it.
///
/// Exact, so that it does not depend on which pairs a block holds or in what order: a pair
/// straddling two blocks is offered in both, and the run's figure is the maximum over the
/// blocks, which must be the same for every decomposition (the statistics file's
/// `max_overlap_ratio` column is part of the results). The division is only done for the
/// rare contacts that pass a filter which can never reject a larger ratio.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Worst {
    /// The largest ratio offered (0 if none).
    pub(crate) ratio: f64,
    /// The index of the first pair offered with it.
    pub(crate) pair: usize,
    /// `ratio` lowered by far more than a product's rounding: a contact with
    /// `overlap <= threshold * rmin` has a smaller ratio than `ratio`.
    threshold: f64,
}

impl Worst {
    /// Takes pair `k`'s contact (overlap ≥ 0, smaller radius > 0) into account.
    #[inline(always)]
    pub(crate) fn offer(&mut self, overlap: f64, rmin: f64, k: usize) {
        // If fl(overlap / rmin) > ratio then overlap > ratio·rmin exactly (rounding is
        // monotonic and ratio is a double), which exceeds fl(threshold·rmin) ≤
        // ratio·rmin·(1 − 1e-12)(1 + 2⁻⁵³)³ (the constant, threshold and the product each
        // rounded), short of underflow, which radii and overlaps of physical size never
        // approach.
        if overlap > self.threshold * rmin {
            let ratio = overlap / rmin;
            if ratio > self.ratio {
                *self = Worst {
                    ratio,
                    pair: k,
                    threshold: ratio * (1.0 - 1e-12),
                };
            }
        }
    }
}

impl<L: ContactLaw> Block<L> {
    /// Computes all contact forces of step `step` into the scratch arrays.
    #[inline(always)]
    pub(crate) fn compute_forces(&mut self, step: u64) -> Result<ContactSummary, BlockError> {
        let n_pairs = self.pairs.len();
        if self.lists_built_for != self.p.len() || self.pair_history.len() != n_pairs {
            return Err(BlockError::BadMessage {
                block: self.id,
                step,
                from: self.id,
                detail: "neighbour lists out of date (internal error)".into(),
            });
        }
        let n_local = self.p.len();
        let n_owned = self.p.n_owned;
        let s = &mut self.scratch;
        // No clearing pass per step: the integration leaves every owned accumulator at +0.0
        // as it reads it, and the ghosts' entries are never read (they accumulate whatever
        // since the last resize, which is harmless). The scratch only needs zeroing when it
        // is (re)sized, which every layout change implies (a rebuild frees it).
        if s.force.len() != n_local {
            s.force.clear();
            s.force.resize(n_local, DVec3::ZERO);
        }
        if L::ROTATES && s.torque.len() != n_local {
            s.torque.clear();
            s.torque.resize(n_local, DVec3::ZERO);
        }
        debug_assert!(
            s.force[..n_owned]
                .iter()
                .chain(&s.torque[..if L::ROTATES { n_owned } else { 0 }])
                .all(|f| f.to_array().iter().all(|c| c.to_bits() == 0)),
            "owned force accumulators not cleared by the last integration"
        );
        let (x, v, w) = (&self.p.x, &self.p.v, &self.p.omega);
        let (r, inv_m, mat, id) = (
            &self.p.radius,
            &self.p.inv_mass,
            &self.p.material,
            &self.p.id,
        );
        // Contact displacement increments span the step that led to x(n).
        let dt = self.clock.dt_prev();
        let law = &self.law;
        let mut summary = ContactSummary::default();
        let mut worst = Worst::default();
        let ab = &self.pairs.ab[..n_pairs];
        let hist = &mut self.pair_history[..n_pairs];
        let acc_f = &mut s.force[..n_local];
        let acc_t = &mut s.torque[..if L::ROTATES { n_local } else { 0 }];
        for k in 0..n_pairs {
            let (a, b) = (ab[k].0 as usize, ab[k].1 as usize);
            let d = at(x, a) - at(x, b);
            let dist2 = d.dot(d);
            let (ra, rb) = (at(r, a), at(r, b));
            let rsum = ra + rb;
            if dist2 >= rsum * rsum {
                if L::HAS_HISTORY {
                    hist[k] = L::History::default();
                }
                continue;
            }
            let dist = dist2.sqrt();
            if dist == 0.0 {
                return Err(BlockError::Diverged {
                    step,
                    particle: id[a],
                    detail: format!("at the same position as particle {}", id[b]),
                    cause: "overlapping initial positions or a diverged run".into(),
                });
            }
            let overlap = rsum - dist;
            worst.offer(overlap, ra.min(rb), k);
            if a < n_owned {
                summary.contacts += 1;
            }
            let inv_dist = 1.0 / dist;
            let kin = ContactKinematics {
                n: d * inv_dist,
                overlap,
                distance: dist,
                r_eff: ra * rb / rsum,
                m_eff: 1.0 / (at(inv_m, a) + at(inv_m, b)),
                v_rel: at(v, a) - at(v, b),
                w_lever: if L::ROTATES {
                    at(w, a) * ra + at(w, b) * rb
                } else {
                    DVec3::ZERO
                },
                w_rel: if L::ROLLS {
                    at(w, a) - at(w, b)
                } else {
                    DVec3::ZERO
                },
                wall: false,
            };
            let f = law.force(at(mat, a), at(mat, b), &kin, &mut hist[k], dt);
            // SAFETY (both): a, b < n_local, see `at`.
            unsafe {
                *acc_f.get_unchecked_mut(a) += f.force;
                *acc_f.get_unchecked_mut(b) -= f.force;
            }
            if L::ROTATES {
                let mut ta = f.lever * -ra;
                let mut tb = f.lever * -rb;
                if L::ROLLS {
                    ta += f.rolling;
                    tb -= f.rolling;
                }
                unsafe {
                    *acc_t.get_unchecked_mut(a) += ta;
                    *acc_t.get_unchecked_mut(b) += tb;
                }
            }
        }
        summary.max_overlap_ratio = worst.ratio;
        if worst.ratio > self.params.max_overlap_ratio {
            let (a, b) = self.pairs.ab[worst.pair];
            let (a, b) = (id[a as usize], id[b as usize]);
            return Err(self.overlap_error(step, a, Some(b), worst.ratio));
        }
        let wall = self.compute_wall_forces(step)?;
        summary.wall_contacts = wall.wall_contacts;
        summary.max_overlap_ratio = summary.max_overlap_ratio.max(wall.max_overlap_ratio);
        Ok(summary)
    }

    #[inline(always)]
    fn compute_wall_forces(&mut self, step: u64) -> Result<ContactSummary, BlockError> {
        let n = self.wall_list.particle.len();
        let s = &mut self.scratch;
        let t = self.clock.time(&self.params, step);
        let dt = self.clock.dt_prev();
        let mut summary = ContactSummary::default();
        let mut worst = (0.0f64, 0usize);
        for k in 0..n {
            let i = self.wall_list.particle[k] as usize;
            let face = &self.params.walls[self.wall_list.face[k] as usize];
            let xi = self.p.x[i];
            let ri = self.p.radius[i];
            let (dist, normal, region) = face.contact_region(xi, t);
            if dist >= ri
                || (region == Region::Boundary
                    && self.wall_list.felt_through_another(
                        &self.params.walls,
                        k,
                        (xi, ri),
                        xi - normal * dist,
                        t,
                    ))
            {
                if L::HAS_HISTORY {
                    self.wall_history[k] = L::History::default();
                }
                continue;
            }
            let overlap = ri - dist;
            let ratio = overlap / ri;
            if ratio > worst.0 {
                worst = (ratio, k);
            }
            summary.wall_contacts += 1;
            let wi = self.p.omega[i];
            let kin = ContactKinematics {
                n: normal,
                overlap,
                distance: dist,
                r_eff: ri,
                m_eff: 1.0 / self.p.inv_mass[i],
                // The wall's point of contact: the sphere's centre less its distance.
                v_rel: self.p.v[i] - face.surface_velocity(xi - normal * dist),
                w_lever: if L::ROTATES { wi * ri } else { DVec3::ZERO },
                w_rel: if L::ROLLS { wi } else { DVec3::ZERO },
                wall: true,
            };
            let f = self.law.force(
                self.p.material[i],
                face.material,
                &kin,
                &mut self.wall_history[k],
                dt,
            );
            s.force[i] += f.force;
            if L::ROTATES {
                let mut t = f.lever * -ri;
                if L::ROLLS {
                    t += f.rolling;
                }
                s.torque[i] += t;
            }
        }
        summary.max_overlap_ratio = worst.0;
        if worst.0 > self.params.max_overlap_ratio {
            let i = self.wall_list.particle[worst.1] as usize;
            return Err(self.overlap_error(step, self.p.id[i], None, worst.0));
        }
        Ok(summary)
    }

    fn overlap_error(&self, step: u64, a: u64, b: Option<u64>, ratio: f64) -> BlockError {
        let with = match b {
            Some(b) => format!("particle {b}"),
            None => "a wall".to_string(),
        };
        let p = &self.params;
        // The step in use (an adaptive run's current one).
        let dt = self.clock.step_size();
        let cause = if dt > 0.5 * p.dt_critical {
            format!(
                "the time step {:.3e} s is {:.2} × the critical step {:.3e} s: lower time.dt or time.dt_fraction",
                dt,
                dt / p.dt_critical,
                p.dt_critical
            )
        } else {
            "contacts too soft for the impact speeds (raise kn or young), or particles \
             created overlapping or moving too fast"
                .to_string()
        };
        BlockError::Diverged {
            step,
            particle: a,
            detail: format!(
                "overlap with {with} is {:.1} % of the radius (limit {:.1} %)",
                100.0 * ratio,
                100.0 * p.max_overlap_ratio
            ),
            cause,
        }
    }
}

impl WallList {
    /// Whether wall contact `k`, of the sphere `(centre, radius)` at `point` on the edge or
    /// corner of a mesh triangle, is the same place as another contact of that sphere with
    /// a triangle of the same mesh, which then counts it (see [`triangle::covered_by`]): so
    /// a sphere over a triangulated floor is pushed once, not by the neighbours' edges too.
    /// Only the sphere's own contacts are looked at, in list order: the same on every block.
    #[cold]
    fn felt_through_another(
        &self,
        walls: &[WallFace],
        k: usize,
        (centre, radius): (DVec3, f64),
        point: DVec3,
        t: f64,
    ) -> bool {
        let i = self.particle[k] as usize;
        let wall = walls[self.face[k] as usize].wall;
        let tol = 1e-9 * radius;
        (self.offsets[i] as usize..self.offsets[i + 1] as usize)
            .filter(|&j| j != k)
            .any(|j| {
                let other = &walls[self.face[j] as usize];
                let FaceShape::Triangle(tri) = other.shape else {
                    return false;
                };
                if other.wall != wall {
                    return false;
                }
                let (dist, _, region) = other.contact_region(centre, t);
                dist < radius
                    && triangle::covered_by(other.local(point, t), &tri, region, j < k, tol)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::Worst;
    use crate::rng::CounterRng;

    /// Overlaps whose ratios all lie within a few ulps of one value, over random radii:
    /// the near-ties where a filter `overlap > ratio * rmin` would drop a larger ratio.
    fn near_ties(n: usize, seed: u64) -> Vec<(f64, f64)> {
        let rng = CounterRng::new(seed, 0);
        (0..n as u64)
            .map(|k| {
                let rmin = 1e-4 + 1e-3 * rng.f64_at(2 * k);
                let q = 0.01 * (1.0 + (rng.f64_at(2 * k + 1) - 0.5) * 1e-15);
                (q * rmin, rmin)
            })
            .collect()
    }

    #[test]
    fn worst_overlap_is_the_exact_first_maximum() {
        // Seeds where the filter without a margin (the kernel's before) ends below the max.
        let mut naive_wrong = 0;
        for seed in 0..50 {
            let pairs = near_ties(400, seed);
            let ratios: Vec<f64> = pairs.iter().map(|&(o, r)| o / r).collect();
            let max = ratios.iter().copied().fold(0.0, f64::max);
            let first = ratios.iter().position(|&q| q == max).unwrap();
            let mut worst = Worst::default();
            let mut naive = 0.0f64;
            for (k, &(o, r)) in pairs.iter().enumerate() {
                worst.offer(o, r, k);
                if o > naive * r {
                    naive = o / r;
                }
            }
            naive_wrong += usize::from(naive.to_bits() != max.to_bits());
            assert_eq!(worst.ratio.to_bits(), max.to_bits(), "seed {seed}");
            assert_eq!(worst.pair, first, "seed {seed}");
            // Any order of the same pairs gives the same ratio.
            let mut reversed = Worst::default();
            for (k, &(o, r)) in pairs.iter().enumerate().rev() {
                reversed.offer(o, r, k);
            }
            assert_eq!(reversed.ratio.to_bits(), max.to_bits(), "seed {seed}");
        }
        // The data does hold the cases the filter's margin is for.
        assert!(
            naive_wrong > 0,
            "no near-tie defeats a filter without margin"
        );
    }
}

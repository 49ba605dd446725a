//! `type = "random_box"` and `type = "random_cylinder"`: random sequential placement without
//! overlap. Radii are drawn first (particle k from counter k of the source's radius stream),
//! then placed largest first (ties in draw order); attempt a for particle k uses counters
//! 3 (k × ATTEMPTS + a) + {0, 1, 2} of the placement stream, so the result depends only on the
//! seed and the scene. A candidate must lie inside the domain, on the particles' side of every
//! wall, and touch no particle placed before (of this or an earlier source), which a cell grid
//! checks in O(1); the fill is O(n) for loose clouds.

use glam::DVec3;

use super::radius::Radius;
use super::space::{box_clearance, CellGrid, WallClearance};
use super::{stream, Batch, Env, MAX_PARTICLES};
use crate::rng::CounterRng;
use crate::scene::errors::{fmt_len, fmt_num};
use crate::scene::model::InitialParticles;
use crate::scene::raw::Tab;
use crate::scene::validate::{axis_name, corners};
use crate::scene::SceneError;

/// Random attempts per particle before giving up.
const ATTEMPTS: u64 = 5000;

/// Solid fraction above which random sequential placement cannot succeed (it jams near
/// 0.38 for equal spheres), checked before trying.
const MAX_FRACTION: f64 = 0.45;

/// Where a random source puts its particles.
enum Region {
    Box {
        min: DVec3,
        max: DVec3,
    },
    Cylinder {
        base: DVec3,
        axis: usize,
        radius: f64,
        height: f64,
    },
}

impl Region {
    fn volume(&self) -> f64 {
        match self {
            Region::Box { min, max } => (*max - *min).element_product(),
            Region::Cylinder { radius, height, .. } => {
                std::f64::consts::PI * radius * radius * height
            }
        }
    }
}

/// Builds a random source `s` of type `ty`, avoiding the particles in `existing`.
pub(crate) fn build(
    t: &Tab<'_>,
    ty: &str,
    env: &Env<'_>,
    s: usize,
    existing: &InitialParticles,
) -> Result<Batch, SceneError> {
    let radius = Radius::parse(&t.req("radius", ": a number (m) or a size distribution table")?)?;
    let cf = t.req("count", ": the number of particles to place")?;
    let count = cf.u64()?;
    if count == 0 || count > MAX_PARTICLES {
        return Err(cf.invalid(format!("must be in 1..={MAX_PARTICLES}")));
    }
    let region = if ty == "random_box" {
        let (min, max) = corners(t, " of the region")?;
        Region::Box { min, max }
    } else {
        let base = t
            .req("base", ": centre [x, y, z] of the cylinder's base in m")?
            .vec3()?;
        let axis = match t
            .req("axis", ": \"x\", \"y\" or \"z\"")?
            .choice(&["x", "y", "z"])?
        {
            "x" => 0,
            "y" => 1,
            _ => 2,
        };
        let radius = t.num("radius_cyl", None, |v| v > 0.0, "must be > 0 (m)")?;
        let height = t.num("height", None, |v| v > 0.0, "must be > 0 (m)")?;
        Region::Cylinder {
            base,
            axis,
            radius,
            height,
        }
    };

    let too_full = |fraction: f64| {
        t.rule(format!(
            "cannot place {count} particles: they would fill {}% of the region, more than random placement reaches (about 35%): make the region larger or the count smaller",
            fmt_num(fraction * 100.0)
        ))
    };
    let ball = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    // A lower bound first, so that an absurd count fails before radii are drawn.
    let at_least = count as f64 * ball(radius.min()) / region.volume();
    if at_least > MAX_FRACTION {
        return Err(too_full(at_least));
    }
    let n = count as usize;
    let rr = CounterRng::new(env.seed, stream(s, 0));
    let radii: Vec<f64> = (0..count).map(|k| radius.draw(&rr, k)).collect();
    let fraction = radii.iter().map(|&r| ball(r)).sum::<f64>() / region.volume();
    if fraction > MAX_FRACTION {
        return Err(too_full(fraction));
    }

    let walls = WallClearance::new(env.faces, env.domain, radius.max());
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| radii[b].total_cmp(&radii[a]).then(a.cmp(&b)));

    let m = existing.len();
    let h = 2.0 * existing.max_radius().max(radius.max());
    let mut grid = CellGrid::new(h);
    for (i, &x) in existing.x.iter().enumerate() {
        grid.insert(i as u32, x);
    }
    let mut pos = vec![DVec3::ZERO; n];
    let pr = CounterRng::new(env.seed, stream(s, 1));
    let (dmin, dmax) = env.domain;
    for (placed, &k) in order.iter().enumerate() {
        let r = radii[k];
        let sampler = Sampler::new(&region, r, env.domain).map_err(|why| t.rule(why))?;
        let mut found = None;
        for a in 0..ATTEMPTS {
            let c = 3 * ((k as u64) * ATTEMPTS + a);
            let u = DVec3::new(pr.f64_at(c), pr.f64_at(c + 1), pr.f64_at(c + 2));
            let x = sampler.point(u);
            if box_clearance(dmin, dmax, x, r) < 0.0 || walls.touches(x, r) {
                continue;
            }
            let touches = grid.any_near(x, |j| {
                let j = j as usize;
                let (xj, rj) = if j < m {
                    (existing.x[j], existing.radius[j])
                } else {
                    (pos[j - m], radii[j - m])
                };
                (x - xj).length_squared() < (r + rj) * (r + rj)
            });
            if !touches {
                found = Some(x);
                break;
            }
        }
        let Some(x) = found else {
            return Err(t.rule(format!(
                "placed only {placed} of {count} particles: no free spot for the next one (radius {}) in {ATTEMPTS} random attempts: make the region larger or the count smaller, and check that the region lies inside the domain and the walls",
                fmt_len(r)
            )));
        };
        pos[k] = x;
        grid.insert((m + k) as u32, x);
    }
    let mut radii = radii;
    spatial_order(&mut pos, &mut radii, h);
    Ok(Batch {
        x: pos,
        r: radii,
        ..Batch::default()
    })
}

/// Reorders the placed spheres along a Morton (Z-order) curve of cells of size `cell`, so
/// that ids, which follow this order, are spatially coherent: particles near in space are
/// near in memory, which keeps the force loop's accesses local.
fn spatial_order(pos: &mut Vec<DVec3>, radii: &mut Vec<f64>, cell: f64) {
    fn spread(v: u64) -> u64 {
        // Interleave the low 21 bits with two zero bits each.
        let mut x = v & 0x1f_ffff;
        x = (x | (x << 32)) & 0x1f_0000_0000_ffff;
        x = (x | (x << 16)) & 0x1f_0000_ff00_00ff;
        x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
        x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
        (x | (x << 2)) & 0x1249_2492_4924_9249
    }
    let Some(lo) = pos.iter().copied().reduce(|a, b| a.min(b)) else {
        return;
    };
    let key = |p: DVec3| {
        let c = ((p - lo) / cell).max(DVec3::ZERO);
        spread(c.x as u64) | (spread(c.y as u64) << 1) | (spread(c.z as u64) << 2)
    };
    let mut order: Vec<usize> = (0..pos.len()).collect();
    order.sort_by_key(|&k| (key(pos[k]), k));
    *pos = order.iter().map(|&k| pos[k]).collect();
    *radii = order.iter().map(|&k| radii[k]).collect();
}

/// Uniform candidate centres for one radius.
enum Sampler {
    Box {
        lo: DVec3,
        span: DVec3,
    },
    Cylinder {
        base: DVec3,
        axis: usize,
        rho: f64,
        lo: f64,
        span: f64,
    },
}

impl Sampler {
    fn new(region: &Region, r: f64, domain: (DVec3, DVec3)) -> Result<Sampler, String> {
        match *region {
            Region::Box { min, max } => {
                let lo = min.max(domain.0) + DVec3::splat(r);
                let hi = max.min(domain.1) - DVec3::splat(r);
                if let Some(a) = (0..3).find(|&a| hi[a] < lo[a]) {
                    return Err(format!(
                        "the region (clipped to the domain) is {} wide along {}, narrower than a particle of diameter {}",
                        fmt_len((max.min(domain.1) - min.max(domain.0))[a].max(0.0)),
                        axis_name(a),
                        fmt_len(2.0 * r)
                    ));
                }
                Ok(Sampler::Box { lo, span: hi - lo })
            }
            Region::Cylinder {
                base,
                axis,
                radius,
                height,
            } => {
                if radius < r || height < 2.0 * r {
                    return Err(format!(
                        "the cylinder (radius {}, height {}) is too small for a particle of radius {}",
                        fmt_len(radius),
                        fmt_len(height),
                        fmt_len(r)
                    ));
                }
                Ok(Sampler::Cylinder {
                    base,
                    axis,
                    rho: radius - r,
                    lo: base[axis] + r,
                    span: height - 2.0 * r,
                })
            }
        }
    }

    fn point(&self, u: DVec3) -> DVec3 {
        match *self {
            Sampler::Box { lo, span } => lo + span * u,
            Sampler::Cylinder {
                base,
                axis,
                rho,
                lo,
                span,
            } => {
                let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                let d = rho * u.x.sqrt();
                let th = std::f64::consts::TAU * u.y;
                let mut x = base;
                x[b] += d * th.cos();
                x[c] += d * th.sin();
                x[axis] = lo + span * u.z;
                x
            }
        }
    }
}

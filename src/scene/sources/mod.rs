//! Particle sources (`[[particles]]`): each source produces a batch of spheres, ids are given
//! 0..n in source order, and the whole set is then checked: every sphere inside the domain,
//! on the particles' side of every wall, and no two overlapping (cell grid, O(n)), but by
//! what `max_wall_overlap` and a CSV source's `max_overlap` allow (a settled packing read
//! back from a run's `final_state.csv` is in contact with its walls and neighbours).
//!
//! Random draws use [`crate::rng::CounterRng`] keyed by the run seed and a stream per source
//! and purpose, so a source's particles do not change when another source is edited.

mod csv;
pub(crate) mod inlet;
mod lattice;
mod radius;
mod random;
pub(crate) mod space;

use std::path::Path;

use glam::DVec3;

pub use csv::write_csv;

use super::errors::fmt_len;
use super::model::{InitialParticles, Material};
use super::raw::Tab;
use super::validate::material_ref;
use super::SceneError;
use crate::walls::WallSpec;
use space::{box_clearance, fmt_vec, WallClearance};

/// At most this many particles in one scene: beyond, memory (not the format) is the limit
/// and a typo (`count = [2000, 2000, 2000]`) is likelier than intent.
pub(crate) const MAX_PARTICLES: u64 = 100_000_000;

/// Relative tolerance for touching spheres and walls (lattices with spacing = 2 r touch
/// exactly, up to rounding).
const TOUCH_TOL: f64 = 1e-9;

/// What a source needs to know about the rest of the scene.
pub(crate) struct Env<'a> {
    /// Domain corners (m).
    pub(crate) domain: (DVec3, DVec3),
    /// Walls, already validated.
    pub(crate) walls: &'a [WallSpec],
    /// Their faces at t = 0.
    pub(crate) faces: &'a [crate::walls::WallFace],
    /// Materials, already validated.
    pub(crate) mats: &'a [Material],
    /// Run seed.
    pub(crate) seed: u64,
    /// Directory of the scene file (CSV paths are relative to it).
    pub(crate) dir: &'a Path,
}

/// Random stream of source `s` for `purpose` (0 radii, 1 placement, 2 jitter).
pub(crate) fn stream(s: usize, purpose: u64) -> u64 {
    0x7363_656e_0000_0000 ^ ((s as u64) << 4) ^ purpose
}

/// One source's particles, all vectors of the same length.
#[derive(Default)]
pub(crate) struct Batch {
    pub(crate) x: Vec<DVec3>,
    pub(crate) r: Vec<f64>,
    pub(crate) v: Vec<DVec3>,
    pub(crate) w: Vec<DVec3>,
    pub(crate) mat: Vec<u16>,
}

/// The keys every source may have.
const COMMON: &[&str] = &[
    "type",
    "material",
    "velocity",
    "angular_velocity",
    "max_wall_overlap",
];
const LATTICE: &[&str] = &["radius", "min", "count", "spacing", "jitter"];
const RANDOM_BOX: &[&str] = &["radius", "min", "max", "count"];
const RANDOM_CYL: &[&str] = &["radius", "base", "axis", "radius_cyl", "height", "count"];
const CSV: &[&str] = &["file", "max_overlap"];

/// Reads every `[[particles]]` source, then checks the whole set.
pub(crate) fn particles(root: &Tab<'_>, env: &Env<'_>) -> Result<InitialParticles, SceneError> {
    let list = root
        .req(
            "particles",
            ": add at least one [[particles]] source (type = \"lattice\", \"random_box\", \"random_cylinder\" or \"csv\")",
        )?
        .array()?;
    let all_keys: Vec<&str> = [COMMON, LATTICE, RANDOM_BOX, RANDOM_CYL, CSV].concat();
    let mut out = InitialParticles::default();
    let mut sources: Vec<(usize, Tab<'_>)> = Vec::new(); // (end index, table)
    let mut tolerance = Vec::new(); // per source
    for (s, f) in list.iter().enumerate() {
        let t = f.table()?;
        t.check_keys(&all_keys)?;
        let ty = t
            .req(
                "type",
                ": \"lattice\", \"random_box\", \"random_cylinder\" or \"csv\"",
            )?
            .choice(&["lattice", "random_box", "random_cylinder", "csv"])?;
        let own = match ty {
            "lattice" => LATTICE,
            "random_box" => RANDOM_BOX,
            "random_cylinder" => RANDOM_CYL,
            _ => CSV,
        };
        for (k, kf) in t.fields() {
            if !COMMON.contains(&k) && !own.contains(&k) {
                return Err(kf.invalid(format!(
                    "not used by {ty} sources (they take {}, {})",
                    own.join(", "),
                    COMMON[1..].join(", ")
                )));
            }
        }
        let v0 = t
            .get("velocity")
            .map(|f| f.vec3())
            .transpose()?
            .unwrap_or(DVec3::ZERO);
        let w0 = t
            .get("angular_velocity")
            .map(|f| f.vec3())
            .transpose()?
            .unwrap_or(DVec3::ZERO);
        let batch = match ty {
            "csv" => {
                let mat = match t.get("material") {
                    Some(_) => Some(material_ref(&t, env.mats)?),
                    None if env.mats.len() == 1 => Some(0),
                    None => None,
                };
                csv::read(&t, env, mat, v0, w0)?
            }
            _ => {
                let mat = material_ref(&t, env.mats)?;
                let mut b = match ty {
                    "lattice" => lattice::build(&t, env, s)?,
                    _ => random::build(&t, ty, env, s, &out)?,
                };
                let n = b.x.len();
                b.v = vec![v0; n];
                b.w = vec![w0; n];
                b.mat = vec![mat; n];
                b
            }
        };
        let total = out.len() as u64 + batch.x.len() as u64;
        if total > MAX_PARTICLES {
            return Err(t.rule(format!(
                "brings the scene to {total} particles, more than the {MAX_PARTICLES} supported"
            )));
        }
        let fraction = |key: &str, what: &str| match t.get(key) {
            None => Ok(TOUCH_TOL),
            Some(f) => f
                .f64_where(|v| (0.0..=0.1).contains(&v), what)
                .map(|v| v.max(TOUCH_TOL)),
        };
        let allowed = Tolerance {
            wall: fraction(
                "max_wall_overlap",
                "must be in [0, 0.1] (fraction of the radius by which a sphere may start inside a wall)",
            )?,
            pair: fraction(
                "max_overlap",
                "must be in [0, 0.1] (fraction of the smaller radius by which two spheres may start overlapping)",
            )?,
        };
        append(&mut out, batch);
        sources.push((out.len(), t));
        tolerance.push(allowed);
    }
    if sources.is_empty() {
        return Err(root.rule("particles is empty: add at least one [[particles]] source"));
    }
    if out.is_empty() {
        return Err(root.rule("the particle sources produced no particle"));
    }
    check(&out, &sources, &tolerance, env)?;
    Ok(out)
}

/// The initial overlaps a source allows, as fractions (at least [`TOUCH_TOL`]).
#[derive(Clone, Copy)]
struct Tolerance {
    /// Of a sphere's radius, into a wall.
    wall: f64,
    /// Of the smaller radius, between two spheres (the smaller of their sources').
    pair: f64,
}

fn append(out: &mut InitialParticles, b: Batch) {
    let start = out.len() as u64;
    if out.is_empty() {
        // The first batch moves in whole: no copy, no second set of arrays at the peak.
        out.id = (0..b.x.len() as u64).collect();
        out.x = b.x;
        out.v = b.v;
        out.omega = b.w;
        out.radius = b.r;
        out.material = b.mat;
        return;
    }
    out.id.extend(start..start + b.x.len() as u64);
    out.x.extend(b.x);
    out.v.extend(b.v);
    out.omega.extend(b.w);
    out.radius.extend(b.r);
    out.material.extend(b.mat);
}

/// The index of the source that produced particle `i` (`sources`: each one's end index).
fn source_index(sources: &[(usize, Tab<'_>)], i: usize) -> usize {
    sources
        .partition_point(|(end, _)| *end <= i)
        .min(sources.len() - 1)
}

/// The source (table) that produced particle `i`.
fn source_of<'t, 'a>(sources: &'t [(usize, Tab<'a>)], i: usize) -> &'t Tab<'a> {
    &sources[source_index(sources, i)].1
}

/// Every sphere inside the domain and the walls; no two overlapping, but by what their
/// sources' `tolerance` allows.
fn check(
    p: &InitialParticles,
    sources: &[(usize, Tab<'_>)],
    tolerance: &[Tolerance],
    env: &Env<'_>,
) -> Result<(), SceneError> {
    let index = |i: usize| source_index(sources, i);
    let (dmin, dmax) = env.domain;
    let walls = WallClearance::new(env.faces, env.domain, p.max_radius());
    for i in 0..p.len() {
        let (x, r) = (p.x[i], p.radius[i]);
        let src = source_of(sources, i);
        // A wall may lie on the domain's boundary: a sphere allowed into it pokes out as far.
        let allowed = tolerance[index(i)].wall;
        if box_clearance(dmin, dmax, x, r) < -allowed * r {
            return Err(src.rule(format!(
                "particle {i} at {} (radius {}) is not inside the domain {}..{}: every sphere must lie entirely inside it (max_wall_overlap lets it poke out as far as into a wall)",
                fmt_vec(x),
                fmt_len(r),
                fmt_vec(dmin),
                fmt_vec(dmax)
            )));
        }
        if let Some((w, c)) = walls.first_overlapped(x, r, allowed) {
            return Err(src.rule(format!(
                "particle {i} at {} (radius {}) overlaps wall \"{}\" by {}: particles must start inside box and cylinder walls, clear of cone and mesh walls, and on the side a plane's normal points to (max_wall_overlap allows a small initial overlap)",
                fmt_vec(x),
                fmt_len(r),
                env.walls[w].name,
                fmt_len(-c)
            )));
        }
    }
    let r_max = p.max_radius();
    // Linked cells (counting sort, 8 bytes per particle): every pair closer than two radii
    // is in adjacent cells. Overlaps are reported against the lowest earlier id.
    let grid = crate::neighbour::CellGrid::build(&p.x, 2.0 * r_max, 8 * p.len() + 64);
    for i in 0..p.len() {
        let (x, r) = (p.x[i], p.radius[i]);
        let own = tolerance[index(i)].pair;
        let mut hit: Option<(u32, f64)> = None;
        grid.for_each_adjacent(grid.cell_of(i), |c| {
            for &j in grid.particles_in(c) {
                let ju = j as usize;
                if ju >= i {
                    continue;
                }
                let rj = p.radius[ju];
                let gap = (x - p.x[ju]).length() - (r + rj);
                let allowed =
                    (TOUCH_TOL * (r + rj)).max(own.min(tolerance[index(ju)].pair) * r.min(rj));
                if gap < -allowed && hit.is_none_or(|(h, _)| j < h) {
                    hit = Some((j, -gap));
                }
            }
        });
        if let Some((j, depth)) = hit {
            return Err(source_of(sources, i).rule(format!(
                "particles {j} ({}) and {i} ({}) overlap by {}: initial particles must not overlap (a csv source's max_overlap allows a small overlap, as in a settled packing)",
                source_of(sources, j as usize).path,
                source_of(sources, i).path,
                fmt_len(depth)
            )));
        }
    }
    Ok(())
}

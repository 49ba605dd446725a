//! `type = "lattice"`: a simple-cubic block of equal spheres. Sphere (i, j, k) is centred at
//! `min + radius + spacing × (i, j, k)`, ids running with i fastest, then j, then k. With
//! `jitter = f`, each centre moves by a random [0, f × gap) per axis (gap = spacing − 2 ×
//! radius), so each sphere stays in its own cubic cell of side `spacing`: still no overlap,
//! and the block keeps its bounding box `[min, min + count × spacing]`.

use glam::DVec3;

use super::radius::Radius;
use super::{stream, Batch, Env, MAX_PARTICLES};
use crate::rng::CounterRng;
use crate::scene::errors::fmt_len;
use crate::scene::raw::Tab;
use crate::scene::SceneError;

/// Builds the lattice of source `s`.
pub(crate) fn build(t: &Tab<'_>, env: &Env<'_>, s: usize) -> Result<Batch, SceneError> {
    let rf = t.req("radius", ": the sphere radius in m")?;
    if rf.is_table() {
        return Err(rf.invalid(
            "lattice sources take a constant radius (a number): use a random_box source for a size distribution",
        ));
    }
    let r = match Radius::parse(&rf)? {
        Radius::Const(r) => r,
        _ => return Err(rf.invalid("expected a number")),
    };
    let min = t
        .req(
            "min",
            ": lower corner [x, y, z] of the block in m (the first centre is min + radius)",
        )?
        .vec3()?;
    let cf = t.req("count", ": spheres along each axis [nx, ny, nz]")?;
    let n = cf.u64x3()?;
    if n.contains(&0) {
        return Err(cf.invalid("each count must be ≥ 1"));
    }
    let total = n[0]
        .checked_mul(n[1])
        .and_then(|v| v.checked_mul(n[2]))
        .filter(|&v| v <= MAX_PARTICLES)
        .ok_or_else(|| cf.invalid(format!("more than the {MAX_PARTICLES} particles supported")))?;
    let spacing = match t.get("spacing") {
        Some(f) => {
            let sp = f.f64_where(|v| v > 0.0, "must be > 0 (m)")?;
            if sp < 2.0 * r * (1.0 - 1e-12) {
                return Err(f.invalid(format!(
                    "overlapping lattice: spacing is the centre distance and must be ≥ 2 × radius = {}",
                    fmt_len(2.0 * r)
                )));
            }
            sp
        }
        None => 2.0 * r,
    };
    let jitter = t.num(
        "jitter",
        Some(0.0),
        |v| (0.0..=1.0).contains(&v),
        "must be in [0, 1] (fraction of the gap spacing − 2 × radius)",
    )?;
    let gap = (spacing - 2.0 * r).max(0.0);
    let amp = jitter * gap;
    let rng = CounterRng::new(env.seed, stream(s, 2));
    let count = total as usize;
    let mut b = Batch {
        x: Vec::with_capacity(count),
        r: vec![r; count],
        ..Batch::default()
    };
    let corner = min + DVec3::splat(r);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let mut x = corner + spacing * DVec3::new(i as f64, j as f64, k as f64);
                if amp > 0.0 {
                    // Each sphere moves by [0, amp) per axis: it stays inside its own cell
                    // [min + spacing × i, min + spacing × (i + 1)), so no two overlap and the
                    // block keeps its bounding box.
                    let idx = 3 * (b.x.len() as u64);
                    let d = DVec3::new(rng.f64_at(idx), rng.f64_at(idx + 1), rng.f64_at(idx + 2));
                    x += d * amp;
                }
                b.x.push(x);
            }
        }
    }
    Ok(b)
}

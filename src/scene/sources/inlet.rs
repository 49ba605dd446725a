//! `[[inlets]]`: boxes where batches of new spheres appear during a run, and the placement
//! of one batch. A batch is placed like a `random_box` source, by random sequential
//! placement without overlap among its own spheres, from counters of the run's seed keyed
//! by the inlet and the batch, so every block computes the same batch and keeps the spheres
//! whose centres it owns (see `crate::block::inlet`). Whether each sphere then enters
//! depends on what is around it at that time, which only the blocks know.

use glam::DVec3;

use super::radius::Radius;
use super::space::CellGrid;
use crate::output::stats::{box_columns, INLET_COLUMNS, REGION_COLUMNS, SINK_COLUMNS};
use crate::rng::CounterRng;
use crate::scene::errors::{fmt_len, fmt_num};
use crate::scene::model::{InletSpec, Material, RegionSpec};
use crate::scene::raw::Tab;
use crate::scene::settings::box_name;
use crate::scene::validate::{corners, material_ref};
use crate::scene::SceneError;

/// Random attempts per sphere before a batch gives up on it.
const ATTEMPTS: u64 = 5000;

/// Solid fraction of the box a batch may fill: below it random sequential placement always
/// finds room (it jams near 0.38), so no batch of a run can fail.
const MAX_FRACTION: f64 = 0.3;

/// Spheres in one batch, at most.
const MAX_BATCH: u64 = 1_000_000;

const KEYS: &[&str] = &[
    "name",
    "min",
    "max",
    "radius",
    "material",
    "velocity",
    "count",
    "mass_rate",
    "every",
    "start",
    "until",
];

/// Reads `[[inlets]]`; `domain` clips the boxes, `columns` are the statistics columns
/// the regions and sinks already take (an inlet's must differ).
pub(crate) fn inlets(
    root: &Tab<'_>,
    mats: &[Material],
    domain: (DVec3, DVec3),
    columns: &[String],
) -> Result<Vec<InletSpec>, SceneError> {
    let Some(list) = root.get("inlets") else {
        return Ok(Vec::new());
    };
    let mut out: Vec<InletSpec> = Vec::new();
    for f in list.array()? {
        let t = f.table()?;
        t.check_keys(KEYS)?;
        let name = box_name(&t, "inlet", INLET_COLUMNS, |n| {
            out.iter().any(|i| i.name == n)
        })?;
        if let Some(c) = box_columns(&name, INLET_COLUMNS)
            .iter()
            .find(|c| columns.contains(c))
        {
            return Err(t.req("name", "")?.invalid(format!(
                "its stats.csv column {c} is a region's or a sink's too: give it another name"
            )));
        }
        let (min, max) = corners(&t, " of the inlet's box")?;
        let radius =
            Radius::parse(&t.req("radius", ": a number (m) or a size distribution table")?)?;
        let material = material_ref(&t, mats)?;
        let velocity = t
            .get("velocity")
            .map(|f| f.vec3())
            .transpose()?
            .unwrap_or(DVec3::ZERO);
        let every = t.num(
            "every",
            None,
            |v| v > 0.0,
            "must be > 0 (s between batches)",
        )?;
        let density = mats[material as usize].props.density;
        // Spheres per batch (at most, with a mass rate) and, with a mass rate, how many
        // a batch holds on average.
        let (cf, count, batch_spheres) = match (t.get("count"), t.get("mass_rate")) {
            (Some(_), Some(m)) => {
                return Err(m.invalid("give count or mass_rate, not both"));
            }
            (None, None) => {
                return Err(t.missing(
                    "count",
                    ": the number of spheres in each batch (or mass_rate, kg/s)",
                ));
            }
            (Some(cf), None) => {
                let n = cf.u64()?;
                (cf, n, None)
            }
            (None, Some(mf)) => {
                let rate = mf.f64_where(|v| v > 0.0 && v.is_finite(), "must be > 0 (kg/s)")?;
                let mean_mass = density * 4.0 / 3.0 * std::f64::consts::PI * radius.mean_cube();
                let spheres = rate * every / mean_mass;
                if spheres > MAX_BATCH as f64 {
                    return Err(mf.invalid(format!(
                        "{} kg a batch (mass_rate × every) is {} spheres of the mean mass {} kg: at most {MAX_BATCH} a batch (make `every` shorter)",
                        fmt_num(rate * every),
                        fmt_num(spheres),
                        fmt_num(mean_mass)
                    )));
                }
                // round((b + 1) ν) − round(b ν) ≤ ⌊ν⌋ + 1.
                (mf, spheres.floor() as u64 + 1, Some(spheres))
            }
        };
        if count == 0 || count > MAX_BATCH {
            return Err(cf.invalid(format!(
                "must give 1..={MAX_BATCH} spheres a batch ({count} here)"
            )));
        }
        let start = t.num("start", Some(0.0), |v| v >= 0.0, "must be ≥ 0 (s)")?;
        let until = match t.get("until") {
            Some(f) => f.f64_where(|v| v > start, &format!("must exceed start = {start} (s)"))?,
            None => f64::INFINITY,
        };
        // The box the centres are drawn in: clipped to the domain, a largest sphere's
        // radius in from its faces.
        let (lo, hi) = (min.max(domain.0), max.min(domain.1));
        let r = radius.max();
        if let Some(a) = (0..3).find(|&a| hi[a] - lo[a] < 2.0 * r) {
            return Err(t.rule(format!(
                "the inlet's box, clipped to the domain, is {} wide along {}, narrower than its largest sphere ({} across)",
                fmt_len((hi[a] - lo[a]).max(0.0)),
                crate::scene::validate::axis_name(a),
                fmt_len(2.0 * r)
            )));
        }
        let ball = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        let fraction = count as f64 * ball(r) / (hi - lo).element_product();
        if fraction > MAX_FRACTION {
            let what = match batch_spheres {
                None => format!("{count} spheres of up to {}", fmt_len(r)),
                Some(_) => format!(
                    "up to {count} spheres (mass_rate × every) of up to {}",
                    fmt_len(r)
                ),
            };
            return Err(cf.invalid(format!(
                "{what} would fill {} % of the inlet's box, more than the {} % a batch may: make the box larger or the batches smaller (and `every` shorter for the same rate)",
                fmt_num(100.0 * fraction),
                fmt_num(100.0 * MAX_FRACTION)
            )));
        }
        out.push(InletSpec {
            name,
            min: lo,
            max: hi,
            radius,
            material,
            density,
            velocity,
            count: count as u32,
            batch_spheres,
            every,
            start,
            until,
        });
    }
    Ok(out)
}

/// The `stats.csv` columns of regions and sinks, which inlets' columns must not repeat.
pub(crate) fn taken_columns(regions: &[RegionSpec], sinks: &[RegionSpec]) -> Vec<String> {
    let regions = regions
        .iter()
        .flat_map(|r| box_columns(&r.name, REGION_COLUMNS));
    let sinks = sinks
        .iter()
        .flat_map(|s| box_columns(&s.name, SINK_COLUMNS));
    regions.chain(sinks).collect()
}

/// Random stream of inlet `i`'s batch `b` for `purpose` (0 radii, 1 placement): apart from
/// the sources' streams (see `super::stream`).
fn stream(i: usize, b: u64, purpose: u64) -> u64 {
    0x696e_6c65_0000_0000 ^ ((i as u64) << 48) ^ (b << 2) ^ purpose
}

impl InletSpec {
    /// Centres and radii of batch `b` of inlet `index` (the inlet's place in the scene),
    /// for the run's `seed`: the same on every block. Validation keeps the box's fill low
    /// enough that random sequential placement always succeeds; a sphere that still finds
    /// no room in [`ATTEMPTS`] tries is left out.
    pub fn batch(&self, seed: u64, index: usize, b: u64) -> Vec<(DVec3, f64)> {
        let rr = CounterRng::new(seed, stream(index, b, 0));
        let pr = CounterRng::new(seed, stream(index, b, 1));
        // With a mass rate, batch b holds round((b + 1) ν) − round(b ν) spheres: the count
        // the mean sphere mass gives, rounded so that the batches add up.
        let n = match self.batch_spheres {
            None => u64::from(self.count),
            Some(nu) => ((b + 1) as f64 * nu).round() as u64 - (b as f64 * nu).round() as u64,
        };
        let radii: Vec<f64> = (0..n).map(|k| self.radius.draw(&rr, k)).collect();
        let mut grid = CellGrid::new(2.0 * self.radius.max());
        let mut placed: Vec<(DVec3, f64)> = Vec::with_capacity(radii.len());
        for (k, &r) in radii.iter().enumerate() {
            let lo = self.min + DVec3::splat(r);
            let span = (self.max - self.min - DVec3::splat(2.0 * r)).max(DVec3::ZERO);
            for a in 0..ATTEMPTS {
                let c = 3 * ((k as u64) * ATTEMPTS + a);
                let u = DVec3::new(pr.f64_at(c), pr.f64_at(c + 1), pr.f64_at(c + 2));
                let x = lo + span * u;
                let touches = grid.any_near(x, |j| {
                    let (xj, rj) = placed[j as usize];
                    (x - xj).length_squared() < (r + rj) * (r + rj)
                });
                if !touches {
                    grid.insert(placed.len() as u32, x);
                    placed.push((x, r));
                    break;
                }
            }
        }
        placed
    }
}

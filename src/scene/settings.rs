//! Validation of the numerical and run sections of a scene: `[time]`, `[neighbour]`,
//! `[output]`, `[run]` (including the check that explicit blocks are wider than the halo)
//! and `[divergence]`.

use std::path::{Path, PathBuf};

use glam::DVec3;

use super::errors::fmt_len;
use super::model::{
    BlocksSpec, DivergenceSpec, Integrator, NeighbourSpec, OutputSpec, RegionSpec, RunSpec,
    TimeSpec, TimeStepSpec,
};
use super::raw::{Field, Tab, TIME_KEYS};
use super::validate::{axis_name, corners, section};
use super::SceneError;
use crate::output::stats::{box_columns, REGION_COLUMNS, SINK_COLUMNS};

/// `[time]`.
pub(crate) fn time(root: &Tab<'_>) -> Result<TimeSpec, SceneError> {
    let t = root
        .req(
            "time",
            ": add [time] with steps = N (or end = seconds); the step defaults to 0.2 of the critical step",
        )?
        .table()?;
    t.check_keys(TIME_KEYS)?;
    let fraction = |f: &Field<'_>| {
        f.f64_where(
            |v| v > 0.0 && v <= 1.0,
            "must be in (0, 1] (fraction of the critical step)",
        )
    };
    let adaptive = t
        .get("dt")
        .is_some_and(|f| matches!(f.str(), Ok(s) if s == "adaptive"));
    let dt = if adaptive {
        let every = match t.get("adapt_every") {
            None => 25,
            Some(f) => {
                let n = f.u64()?;
                if n == 0 {
                    return Err(f.invalid("must be ≥ 1 (time steps between step-size updates)"));
                }
                n
            }
        };
        TimeStepSpec::Adaptive {
            fraction: t.get("dt_fraction").map_or(Ok(0.2), |f| fraction(&f))?,
            every,
        }
    } else {
        if let Some(f) = t.get("adapt_every") {
            return Err(f.invalid("applies only with dt = \"adaptive\""));
        }
        match (t.get("dt"), t.get("dt_fraction")) {
            (Some(_), Some(_)) => {
                return Err(t.rule(
                    "give dt (seconds, or \"adaptive\") or dt_fraction (of the critical step), not both",
                ))
            }
            (Some(f), None) => {
                if f.str().is_ok() {
                    f.choice(&["adaptive"])?;
                }
                TimeStepSpec::Fixed(f.f64_where(|v| v > 0.0, "must be > 0 (s), or \"adaptive\"")?)
            }
            (None, Some(f)) => TimeStepSpec::FractionOfCritical(fraction(&f)?),
            (None, None) => TimeStepSpec::FractionOfCritical(0.2),
        }
    };
    let (steps, end) = match (t.get("steps"), t.get("end")) {
        (Some(_), Some(_)) => return Err(t.rule("give steps or end, not both")),
        (Some(f), None) if adaptive => {
            return Err(f.invalid(
                "an adaptive run's step count is not known in advance: give end (seconds)",
            ))
        }
        (Some(f), None) => {
            let n = f.u64()?;
            if n == 0 {
                return Err(f.invalid("must be > 0"));
            }
            (Some(n), None)
        }
        (None, Some(f)) => {
            let end = f.f64_where(|v| v > 0.0, "must be > 0 (s)")?;
            let steps = match dt {
                TimeStepSpec::Fixed(dt) => Some(TimeSpec::steps_for(end, dt)),
                TimeStepSpec::FractionOfCritical(_) | TimeStepSpec::Adaptive { .. } => None,
            };
            (steps, Some(end))
        }
        (None, None) => {
            return Err(t.missing(
                "steps",
                ": give the number of steps (steps = N) or the end time in seconds (end = T)",
            ))
        }
    };
    let integrator = match t.get("integrator") {
        None => Integrator::VelocityVerlet,
        Some(f) => match f.choice(&["verlet", "symplectic_euler", "forest_ruth"])? {
            "symplectic_euler" => Integrator::SymplecticEuler,
            "forest_ruth" => Integrator::ForestRuth,
            _ => Integrator::VelocityVerlet,
        },
    };
    Ok(TimeSpec {
        dt,
        steps,
        end,
        force: t.bool_or("force", false)?,
        integrator,
    })
}

/// `[neighbour]`; the skin defaults to 0.4 × the largest radius.
pub(crate) fn neighbour(root: &Tab<'_>, r_max: f64) -> Result<NeighbourSpec, SceneError> {
    let n = section(root, "neighbour")?;
    let Some(n) = n else {
        return Ok(NeighbourSpec {
            skin: 0.4 * r_max,
            check: false,
        });
    };
    n.check_keys(&["skin", "check"])?;
    Ok(NeighbourSpec {
        skin: n.num("skin", Some(0.4 * r_max), |v| v > 0.0, "must be > 0 (m)")?,
        check: n.bool_or("check", false)?,
    })
}

/// `[output]`; `steps` (when known) sets the default intervals; regions must meet the
/// `domain`.
pub(crate) fn output(
    root: &Tab<'_>,
    source: &Path,
    steps: Option<u64>,
    domain: (DVec3, DVec3),
) -> Result<OutputSpec, SceneError> {
    let o = section(root, "output")?;
    if let Some(o) = &o {
        o.check_keys(&[
            "dir",
            "vtk_every",
            "stats_every",
            "final_state",
            "checkpoint_every",
            "regions",
        ])?;
    }
    let get = |k: &str| o.as_ref().and_then(|o| o.get(k));
    let dir = match get("dir") {
        Some(d) => {
            let s = d.str()?;
            if s.is_empty() {
                return Err(d.invalid("must not be empty"));
            }
            PathBuf::from(s)
        }
        None => {
            let stem = source
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scene".into());
            PathBuf::from("out").join(stem)
        }
    };
    let every = |k: &str| get(k).map(|f| f.u64()).transpose();
    let mut out = OutputSpec {
        dir,
        vtk_every: every("vtk_every")?,
        stats_every: every("stats_every")?,
        final_state: match get("final_state") {
            Some(f) => f.bool()?,
            None => true,
        },
        checkpoint_every: every("checkpoint_every")?.unwrap_or(0),
        regions: match get("regions") {
            Some(f) => regions(&f, domain)?,
            None => Vec::new(),
        },
    };
    if let Some(steps) = steps {
        out.fill_defaults(steps);
    }
    Ok(out)
}

/// `[[output.regions]]`: named boxes, each a pair of `stats.csv` columns, each meeting the
/// domain (one outside it could never hold a sphere: a typo).
fn regions(list: &Field<'_>, (dmin, dmax): (DVec3, DVec3)) -> Result<Vec<RegionSpec>, SceneError> {
    let mut out: Vec<RegionSpec> = Vec::new();
    for f in list.array()? {
        let t = f.table()?;
        let region = named_box(&t, "region", REGION_COLUMNS, &out)?;
        if region.min.cmpge(dmax).any() || region.max.cmple(dmin).any() {
            return Err(t.rule(format!(
                "region \"{}\" lies outside the domain [{}, {}, {}]..[{}, {}, {}]: it could never hold a sphere",
                region.name, dmin.x, dmin.y, dmin.z, dmax.x, dmax.y, dmax.z
            )));
        }
        out.push(region);
    }
    Ok(out)
}

/// `[[sinks]]`: named boxes that remove the spheres entering them, each a pair of
/// `stats.csv` columns (`NAME_removed`, `NAME_removed_mass`) that must differ from the
/// `regions`' columns. A sink may lie partly or wholly outside the domain (spheres are
/// free to leave it, as through a hopper's outlet with no floor below).
pub(crate) fn sinks(root: &Tab<'_>, regions: &[RegionSpec]) -> Result<Vec<RegionSpec>, SceneError> {
    let Some(list) = root.get("sinks") else {
        return Ok(Vec::new());
    };
    let mut out: Vec<RegionSpec> = Vec::new();
    for f in list.array()? {
        let t = f.table()?;
        let sink = named_box(&t, "sink", SINK_COLUMNS, &out)?;
        let columns = box_columns(&sink.name, SINK_COLUMNS);
        let taken = regions.iter().find(|r| {
            let theirs = box_columns(&r.name, REGION_COLUMNS);
            columns.iter().any(|c| theirs.contains(c))
        });
        if let Some(r) = taken {
            return Err(t.req("name", "")?.invalid(format!(
                "its stats.csv columns {} and {} would clash with those of the region \"{}\": give it another name",
                columns[0], columns[1], r.name
            )));
        }
        out.push(sink);
    }
    Ok(out)
}

/// The name and corners of a named box (`what`: "region" or "sink"), whose `stats.csv`
/// columns are `NAME_` followed by each of `columns`; its name must differ from those of
/// the boxes `before` it.
fn named_box(
    t: &Tab<'_>,
    what: &str,
    columns: [&str; 2],
    before: &[RegionSpec],
) -> Result<RegionSpec, SceneError> {
    t.check_keys(&["name", "min", "max"])?;
    let name = box_name(t, what, columns, |n| before.iter().any(|r| r.name == n))?;
    let (min, max) = corners(t, &format!(" of the {what}"))?;
    Ok(RegionSpec { name, min, max })
}

/// The `name` of a region, sink or inlet (`what`) of table `t`: letters, digits and `_`
/// (it prefixes the `stats.csv` columns `NAME_` + each of `columns`), and not one that
/// `taken` says another of its kind has.
pub(crate) fn box_name(
    t: &Tab<'_>,
    what: &str,
    columns: [&str; 2],
    taken: impl Fn(&str) -> bool,
) -> Result<String, SceneError> {
    let [a, b] = columns;
    let nf = t.req(
        "name",
        &format!(": the prefix of its stats.csv columns NAME_{a} and NAME_{b}"),
    )?;
    let name = nf.str()?;
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(nf.invalid(format!(
            "must be letters, digits and _ (it names the columns NAME_{a} and NAME_{b})"
        )));
    }
    if taken(name) {
        return Err(nf.invalid(format!("names another {what} too: each needs its own name")));
    }
    Ok(name.to_string())
}

/// Particles per block below which more blocks cost more than they give: a block step has
/// a fixed cost (scheduling, messages to its neighbours, its ghosts' copies, which grow as
/// a block shrinks) that a few hundred particles no longer pay for. Measured on two
/// threads: 600 falling spheres ran 3.9 times slower on 16 blocks than on one, two
/// spheres 50–70 times; the 2 500-sphere pour runs a little faster on 4 than on 16 (8.6–9.7
/// s against 9.1–10.1 s, alternated) and than on one (11.9 s).
pub const DEFAULT_MIN_PARTICLES_PER_BLOCK: u64 = 500;

/// `[run]`.
pub(crate) fn run(root: &Tab<'_>) -> Result<RunSpec, SceneError> {
    let r = section(root, "run")?;
    let Some(r) = r else {
        return Ok(RunSpec {
            blocks: BlocksSpec::Auto,
            threads: 0,
            seed: 0,
            min_particles_per_block: DEFAULT_MIN_PARTICLES_PER_BLOCK,
        });
    };
    r.check_keys(&["blocks", "threads", "seed", "min_particles_per_block"])?;
    let blocks = match r.get("blocks") {
        None => BlocksSpec::Auto,
        Some(f) if f.str().is_ok() => {
            f.choice(&["auto"])?;
            BlocksSpec::Auto
        }
        Some(f) => {
            let b = f
                .u64x3()
                .map_err(|_| f.invalid("expected \"auto\" or [bx, by, bz] with each ≥ 1"))?;
            let mut g = [0u32; 3];
            for (o, v) in g.iter_mut().zip(b) {
                *o = u32::try_from(v)
                    .ok()
                    .filter(|&v| v >= 1)
                    .ok_or_else(|| f.invalid("expected \"auto\" or [bx, by, bz] with each ≥ 1"))?;
            }
            BlocksSpec::Grid(g)
        }
    };
    let threads = match r.get("threads") {
        Some(f) => usize::try_from(f.u64()?).map_err(|_| f.invalid("too large"))?,
        None => 0,
    };
    let seed = match r.get("seed") {
        Some(f) => f.u64()?,
        None => 0,
    };
    let min_particles_per_block = match r.get("min_particles_per_block") {
        Some(f) => Some(f.u64()?)
            .filter(|&n| n >= 1)
            .ok_or_else(|| f.invalid("must be ≥ 1"))?,
        None => DEFAULT_MIN_PARTICLES_PER_BLOCK,
    };
    Ok(RunSpec {
        blocks,
        threads,
        seed,
        min_particles_per_block,
    })
}

/// With explicit blocks, every block must be at least the halo width (2 × largest radius +
/// skin) wide along each axis, or a ghost could come from beyond the nearest neighbour.
pub(crate) fn check_blocks(
    root: &Tab<'_>,
    run: &RunSpec,
    domain: (DVec3, DVec3),
    r_max: f64,
    skin: f64,
) -> Result<(), SceneError> {
    let BlocksSpec::Grid(b) = run.blocks else {
        return Ok(());
    };
    let halo = 2.0 * r_max + skin;
    for (a, &count) in b.iter().enumerate() {
        let len = domain.1[a] - domain.0[a];
        let width = len / f64::from(count);
        if width < halo {
            let most = ((len / halo).floor() as u64).max(1);
            let reason = format!(
                "make blocks {} wide along {}, narrower than the halo width {} (2 × largest radius + skin): use at most {most} blocks along {}",
                fmt_len(width),
                axis_name(a),
                fmt_len(halo),
                axis_name(a),
            );
            let f = section(root, "run")?.and_then(|r| r.get("blocks"));
            return Err(match f {
                Some(f) => f.invalid(reason),
                None => root.rule(reason),
            });
        }
    }
    Ok(())
}

/// With explicit blocks and adaptive steps, the window must be at least the block grid's
/// diameter (see [`crate::block::clock`]). With `blocks = "auto"` the run checks it once it
/// has chosen the grid.
pub(crate) fn check_adaptive_window(
    root: &Tab<'_>,
    run: &RunSpec,
    time: &TimeSpec,
) -> Result<(), SceneError> {
    let (BlocksSpec::Grid(b), TimeStepSpec::Adaptive { every, .. }) = (run.blocks, time.dt) else {
        return Ok(());
    };
    let diameter = u64::from(b.iter().copied().max().unwrap_or(1)) - 1;
    if every >= diameter {
        return Ok(());
    }
    let reason = format!(
        "is shorter than the block grid's diameter {diameter} \
         (run.blocks = {b:?}): the state could not reach every block within a window; raise \
         time.adapt_every to at least {diameter} or use fewer blocks"
    );
    let f = section(root, "time")?.and_then(|t| t.get("adapt_every"));
    Err(match f {
        Some(f) => f.invalid(reason),
        None => root.rule(reason),
    })
}

/// `[divergence]`.
pub(crate) fn divergence(root: &Tab<'_>) -> Result<DivergenceSpec, SceneError> {
    let d = section(root, "divergence")?;
    let Some(d) = d else {
        return Ok(DivergenceSpec {
            max_overlap_ratio: 0.25,
            energy_growth: 10.0,
        });
    };
    d.check_keys(&["max_overlap_ratio", "energy_growth"])?;
    Ok(DivergenceSpec {
        max_overlap_ratio: d.num(
            "max_overlap_ratio",
            Some(0.25),
            |v| v > 0.0 && v < 1.0,
            "must be in (0, 1)",
        )?,
        energy_growth: d.num("energy_growth", Some(10.0), |v| v > 1.0, "must be > 1")?,
    })
}

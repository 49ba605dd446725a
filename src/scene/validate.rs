//! Validation of the physical sections of a scene: `[domain]`, `[materials.NAME]`,
//! `[contact]` and `[[walls]]`. Each function reads one section from the raw tree, checks
//! every value against its allowed range and fills the defaults.

use std::path::Path;

use glam::DVec3;

use super::errors::io_reason;
use super::model::Material;
use super::raw::{Field, Tab};
use super::SceneError;
use crate::physics::{
    CohesionModel, MaterialProps, ModelSpec, NormalModel, RollingModel, TangentialModel,
};
use crate::walls::{WallFace, WallMotion, WallShape, WallSpec};

/// Top-level sections.
pub(crate) const SECTIONS: &[&str] = &[
    "domain",
    "materials",
    "contact",
    "walls",
    "sinks",
    "inlets",
    "particles",
    "time",
    "neighbour",
    "output",
    "run",
    "divergence",
];

/// An optional sub-table (absent → `None`).
pub(crate) fn section<'a>(root: &Tab<'a>, key: &str) -> Result<Option<Tab<'a>>, SceneError> {
    root.get(key).map(|f| f.table()).transpose()
}

/// `[domain]`: lower corner, upper corner, gravity.
pub(crate) fn domain(root: &Tab<'_>) -> Result<(DVec3, DVec3, DVec3), SceneError> {
    let d = root
        .req(
            "domain",
            ": add [domain] with min = [x, y, z] and max = [x, y, z] in metres",
        )?
        .table()?;
    d.check_keys(&["min", "max", "gravity"])?;
    let min = d.req("min", ": lower corner [x, y, z] in m")?.vec3()?;
    let max_f = d.req("max", ": upper corner [x, y, z] in m")?;
    let max = max_f.vec3()?;
    if let Some(axis) = (0..3).find(|&i| max[i] <= min[i]) {
        return Err(max_f.invalid(format!(
            "must exceed domain.min = [{}, {}, {}] along {}",
            min.x,
            min.y,
            min.z,
            axis_name(axis)
        )));
    }
    let gravity = match d.get("gravity") {
        Some(g) => g.vec3()?,
        None => DVec3::new(0.0, 0.0, -9.81),
    };
    Ok((min, max, gravity))
}

/// The `min` and `max` corners (m) of the box the table `t` gives, `max` above `min` along
/// every axis; `of` says what the box is, for the hints (e.g. " of the region").
pub(crate) fn corners(t: &Tab<'_>, of: &str) -> Result<(DVec3, DVec3), SceneError> {
    let min = t
        .req("min", &format!(": lower corner [x, y, z]{of} in m"))?
        .vec3()?;
    let mf = t.req("max", &format!(": upper corner [x, y, z]{of} in m"))?;
    let max = mf.vec3()?;
    if let Some(a) = (0..3).find(|&a| max[a] <= min[a]) {
        return Err(mf.invalid(format!("must exceed {}.min along {}", t.path, axis_name(a))));
    }
    Ok((min, max))
}

/// `x`, `y` or `z`.
pub(crate) fn axis_name(i: usize) -> &'static str {
    ["x", "y", "z"].get(i).copied().unwrap_or("?")
}

const MATERIAL_KEYS: &[&str] = &[
    "density",
    "young",
    "poisson",
    "restitution",
    "friction",
    "rolling_friction",
    "kn",
    "kt",
    "tangential_damping_ratio",
    "cohesion_energy_density",
];

/// `[materials.NAME]`, in file order.
pub(crate) fn materials(root: &Tab<'_>) -> Result<Vec<Material>, SceneError> {
    let all = root
        .req(
            "materials",
            ": add at least one [materials.NAME] table with density = … (kg/m³)",
        )?
        .table()?;
    let mut out = Vec::new();
    for (name, f) in all.fields() {
        let t = f.table()?;
        // Names are written into CSV files (final_state.csv), which must read back.
        if name.is_empty()
            || name.trim() != name
            || name.contains([',', '"'])
            || name.chars().any(char::is_control)
        {
            return Err(t.rule(format!(
                "material name {name:?}: must be non-empty, without commas, quotes, control \
                 characters or surrounding spaces (it is written into CSV files)"
            )));
        }
        t.check_keys(MATERIAL_KEYS)?;
        let d = MaterialProps::default();
        let kn = t.num("kn", Some(d.kn), |v| v > 0.0, "must be > 0 (N/m)")?;
        let props = MaterialProps {
            density: t.num("density", None, |v| v > 0.0, "must be > 0 (kg/m³)")?,
            young: t.num("young", Some(d.young), |v| v > 0.0, "must be > 0 (Pa)")?,
            poisson: t.num(
                "poisson",
                Some(d.poisson),
                |v| v > -1.0 && v < 0.5,
                "must be in (-1, 0.5)",
            )?,
            restitution: t.num(
                "restitution",
                Some(d.restitution),
                |v| v > 0.0 && v <= 1.0,
                "must be in (0, 1]",
            )?,
            friction: t.num("friction", Some(d.friction), |v| v >= 0.0, "must be ≥ 0")?,
            rolling_friction: t.num(
                "rolling_friction",
                Some(d.rolling_friction),
                |v| v >= 0.0,
                "must be ≥ 0",
            )?,
            kn,
            kt: t.num("kt", Some(kn * 2.0 / 7.0), |v| v > 0.0, "must be > 0 (N/m)")?,
            tangential_damping_ratio: t.num(
                "tangential_damping_ratio",
                Some(d.tangential_damping_ratio),
                |v| (0.0..=1.0).contains(&v),
                "must be in [0, 1]",
            )?,
            cohesion_energy_density: t.num(
                "cohesion_energy_density",
                Some(d.cohesion_energy_density),
                |v| v >= 0.0 && v.is_finite(),
                "must be ≥ 0 (J/m³)",
            )?,
        };
        out.push(Material {
            name: name.to_string(),
            props,
        });
    }
    if out.is_empty() {
        return Err(all.rule("no material defined: add a [materials.NAME] table with density = …"));
    }
    if out.len() > usize::from(u16::MAX) {
        return Err(all.rule(format!(
            "{} materials: at most {} are supported",
            out.len(),
            u16::MAX
        )));
    }
    Ok(out)
}

/// Resolves a `material = "NAME"` key of `t`; absent is allowed only when there is exactly
/// one material.
pub(crate) fn material_ref(t: &Tab<'_>, mats: &[Material]) -> Result<u16, SceneError> {
    let names = || {
        mats.iter()
            .map(|m| format!("\"{}\"", m.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let Some(f) = t.get("material") else {
        if mats.len() == 1 {
            return Ok(0);
        }
        return Err(t.missing(
            "material",
            &format!(": the scene has several materials ({})", names()),
        ));
    };
    material_index(&f, mats).ok_or_else(|| {
        let hint = f
            .str()
            .ok()
            .and_then(|s| super::errors::closest(s, mats.iter().map(|m| m.name.as_str())))
            .map(|c| format!(" (did you mean \"{c}\"?)"))
            .unwrap_or_default();
        match f.str() {
            Ok(_) => f.invalid(format!("no such material; defined: {}{hint}", names())),
            Err(e) => e,
        }
    })
}

/// The index of the material named by `f`, if it is a string naming one.
pub(crate) fn material_index(f: &Field<'_>, mats: &[Material]) -> Option<u16> {
    let s = f.str().ok()?;
    mats.iter()
        .position(|m| m.name == s)
        .and_then(|i| u16::try_from(i).ok())
}

/// `[contact]`: the sub-model choice, resolving `auto`.
pub(crate) fn contact(root: &Tab<'_>, mats: &[Material]) -> Result<ModelSpec, SceneError> {
    let c = section(root, "contact")?;
    if let Some(c) = &c {
        c.check_keys(&["normal", "tangential", "rolling", "cohesion"])?;
    }
    let pick = |key: &str, allowed: &[&str]| -> Result<String, SceneError> {
        match c.as_ref().and_then(|c| c.get(key)) {
            Some(f) => f.choice(allowed).map(str::to_string),
            None => Ok(allowed[0].to_string()),
        }
    };
    let normal = match pick("normal", &["hooke", "hertz"])?.as_str() {
        "hertz" => NormalModel::Hertz,
        _ => NormalModel::Hooke,
    };
    let any_friction = mats.iter().any(|m| m.props.friction > 0.0);
    let tangential = match pick("tangential", &["auto", "history", "none"])?.as_str() {
        "history" => TangentialModel::History,
        "none" => TangentialModel::None,
        _ if any_friction => TangentialModel::History,
        _ => TangentialModel::None,
    };
    let any_rolling = mats.iter().any(|m| m.props.rolling_friction > 0.0);
    let rolling = match pick("rolling", &["auto", "none", "constant", "epsd"])?.as_str() {
        "constant" => RollingModel::ConstantTorque,
        "epsd" => RollingModel::ElasticPlastic,
        "none" => RollingModel::None,
        _ if any_rolling => RollingModel::ConstantTorque,
        _ => RollingModel::None,
    };
    let cohesive = mats.iter().find(|m| m.props.cohesion_energy_density > 0.0);
    let cohesion = match pick("cohesion", &["auto", "none", "sjkr"])?.as_str() {
        "sjkr" => CohesionModel::Sjkr,
        "none" => CohesionModel::None,
        _ if cohesive.is_some() => CohesionModel::Sjkr,
        _ => CohesionModel::None,
    };
    if cohesion == CohesionModel::Sjkr && normal == NormalModel::Hooke {
        let why = "cohesion needs contact.normal = \"hertz\": against a linear spring the \
                   attraction grows as fast as the repulsion, so a contact has no rest point";
        return Err(
            match (c.as_ref().and_then(|c| c.get("cohesion")), cohesive) {
                (Some(f), _) => f.invalid(why),
                (None, Some(m)) => materials_table(root, &m.name)?
                    .req("cohesion_energy_density", "")?
                    .invalid(why),
                (None, None) => root.rule(why),
            },
        );
    }
    Ok(ModelSpec {
        normal,
        tangential,
        rolling,
        cohesion,
    })
}

/// The `[materials.NAME]` table of material `name`.
fn materials_table<'a>(root: &Tab<'a>, name: &str) -> Result<Tab<'a>, SceneError> {
    root.req("materials", "")?.table()?.req(name, "")?.table()
}

/// Refuses a cohesion so strong against the Hertz spring that a contact at rest would sink
/// past half the divergence threshold (`max_overlap_ratio` of the smaller radius): the run
/// would stop as diverged, or its overlaps mean nothing physical. Only the material pairs
/// that can touch (`pairs`, see [`super::model::touching_material_pairs`]) count.
pub(crate) fn check_cohesion(
    root: &Tab<'_>,
    model: &ModelSpec,
    mats: &[Material],
    pairs: &[(usize, usize)],
    max_overlap_ratio: f64,
) -> Result<(), SceneError> {
    if model.cohesion != CohesionModel::Sjkr {
        return Ok(());
    }
    let limit = 0.5 * max_overlap_ratio;
    for &(ia, ib) in pairs {
        let (a, b) = (&mats[ia], &mats[ib]);
        let (pa, pb) = (&a.props, &b.props);
        let (k, e_star) = crate::physics::cohesion::pair_constants(pa, pb);
        // δ*/R*, and R* ≤ the smaller radius (a wall's R* is the sphere's radius).
        let ratio = crate::physics::cohesion::rest_overlap_ratio(k, e_star);
        if ratio <= limit {
            continue;
        }
        // The largest k the pair may have: the ratio scales as k².
        let most = k * (limit / ratio).sqrt();
        let named = if pa.cohesion_energy_density >= pb.cohesion_energy_density {
            a
        } else {
            b
        };
        let pair = if ia == ib {
            format!("\"{}\" on itself", a.name)
        } else {
            format!("\"{}\" against \"{}\"", a.name, b.name)
        };
        // Past the radius the small-overlap estimate means nothing but "far too deep".
        let depth = if ratio < 1.0 {
            format!("to {ratio:.3} of the effective radius")
        } else {
            "deeper than the effective radius".to_string()
        };
        return Err(materials_table(root, &named.name)?
            .req("cohesion_energy_density", "")?
            .invalid(format!(
                "{pair}: a contact at rest would sink {depth} (E* = {e_star:.3e} Pa, mixed \
                 k = {k:.3e} J/m³), past half of divergence.max_overlap_ratio = \
                 {max_overlap_ratio}: keep the pair's mixed cohesion below {most:.3e} J/m³ or \
                 raise young"
            )));
    }
    Ok(())
}

/// The keys every wall may have besides its type's geometry.
const WALL_KEYS: &[&str] = &["type", "name", "material", "velocity", "rotate", "until"];

/// The geometric keys of every wall type (each type takes its own; others are refused).
const WALL_GEOMETRY: &[&str] = &[
    "point",
    "normal",
    "min",
    "max",
    "axis",
    "radius",
    "apex",
    "half_angle",
    "from",
    "to",
    "file",
    "scale",
    "offset",
];

/// A mesh wall's triangles: its STL file (relative to `dir`) scaled by `scale`, then moved
/// by `offset`; triangles of zero area are left out.
fn mesh(t: &Tab<'_>, dir: &Path) -> Result<WallShape, SceneError> {
    let f = t.req("file", ": path of the STL file, relative to the scene file")?;
    let path = dir.join(f.str()?);
    let read = crate::walls::stl::read(&path).map_err(|e| match e {
        crate::walls::stl::StlError::Io { source, .. } => f.invalid(format!(
            "cannot read the mesh file {}: {}",
            path.display(),
            io_reason(&source)
        )),
        other => f.invalid(other.to_string()),
    })?;
    let scale = t.num(
        "scale",
        Some(1.0),
        |v| v > 0.0 && v.is_finite(),
        "must be > 0 (metres per unit of the file: 0.001 for millimetres)",
    )?;
    let offset = match t.get("offset") {
        Some(o) => o.vec3()?,
        None => DVec3::ZERO,
    };
    let triangles: Vec<[DVec3; 3]> = read
        .iter()
        .map(|corners| corners.map(|c| c * scale + offset))
        .filter(|&[a, b, c]| crate::walls::Triangle::new(a, b, c).is_some())
        .collect();
    if triangles.is_empty() {
        return Err(f.invalid(format!(
            "{} has no triangle of non-zero area ({} in the file)",
            path.display(),
            read.len()
        )));
    }
    Ok(WallShape::Mesh { triangles })
}

/// `[[walls]]`.
/// `[[walls]]`, and their faces; mesh files are read from `dir` (the scene file's
/// directory).
pub(crate) fn walls(
    root: &Tab<'_>,
    mats: &[Material],
    dir: &Path,
) -> Result<(Vec<WallSpec>, Vec<WallFace>), SceneError> {
    let Some(f) = root.get("walls") else {
        return Ok((Vec::new(), Vec::new()));
    };
    let mut out = Vec::new();
    for (i, w) in f.array()?.into_iter().enumerate() {
        let t = w.table()?;
        let keys: Vec<&str> = WALL_KEYS.iter().chain(WALL_GEOMETRY).copied().collect();
        t.check_keys(&keys)?;
        let ty = t
            .req(
                "type",
                ": \"plane\" (point, normal), \"box\" (min, max), \"cylinder\" (point, axis, radius), \"cone\" (apex, axis, half_angle, from, to) or \"mesh\" (file, scale, offset)",
            )?
            .choice(&["plane", "box", "cylinder", "cone", "mesh"])?;
        let (shape, own): (WallShape, &[&str]) = if ty == "mesh" {
            (mesh(&t, dir)?, &["file", "scale", "offset"])
        } else if ty == "cone" {
            let apex = t.req("apex", ": the cone's apex [x, y, z] in m")?.vec3()?;
            let axis = unit(&t.req(
                "axis",
                ": the axis' direction from the apex into the cone [x, y, z]",
            )?)?;
            let half_angle = t.num(
                "half_angle",
                None,
                |v| v > 0.0 && v < 90.0,
                "must be in (0, 90) (degrees between the axis and the surface)",
            )?;
            let from = t.num(
                "from",
                Some(0.0),
                |v| v >= 0.0,
                "must be ≥ 0 (m from the apex)",
            )?;
            let tf = t.req(
                "to",
                ": where the cone ends, in m from the apex along its axis",
            )?;
            let to = tf.f64_where(|v| v.is_finite(), "must be a number (m)")?;
            if to <= from {
                return Err(tf.invalid(format!("must exceed {}.from ({from} m)", t.path)));
            }
            let shape = WallShape::Cone {
                apex,
                axis,
                half_angle: half_angle.to_radians(),
                from,
                to,
            };
            (shape, &["apex", "axis", "half_angle", "from", "to"])
        } else if ty == "cylinder" {
            let point = t
                .req("point", ": a point on the cylinder's axis [x, y, z] in m")?
                .vec3()?;
            let axis = unit(&t.req("axis", ": the axis' direction [x, y, z]")?)?;
            let radius = t.num("radius", None, |v| v > 0.0, "must be > 0 (m)")?;
            let shape = WallShape::Cylinder {
                point,
                axis,
                radius,
            };
            (shape, &["point", "axis", "radius"])
        } else if ty == "plane" {
            let point = t
                .req("point", ": a point on the plane [x, y, z] in m")?
                .vec3()?;
            let nf = t.req(
                "normal",
                ": normal [x, y, z] pointing towards the particles",
            )?;
            let normal = unit(&nf)?;
            (WallShape::Plane { point, normal }, &["point", "normal"])
        } else {
            let (min, max) = corners(&t, "")?;
            (WallShape::Box { min, max }, &["min", "max"])
        };
        for &geometric in WALL_GEOMETRY {
            if !own.contains(&geometric) {
                if let Some(g) = t.get(geometric) {
                    return Err(g.invalid(format!(
                        "not used by {ty} walls (they take {})",
                        own.join(", ")
                    )));
                }
            }
        }
        let material = material_ref(&t, mats)?;
        let name = match t.get("name") {
            Some(n) => n.str()?.to_string(),
            None => format!("wall{i}"),
        };
        let motion = match (t.get("velocity"), t.get("rotate")) {
            (Some(_), Some(_)) => {
                return Err(t.rule("give velocity (translation) or rotate, not both"))
            }
            (Some(v), None) => WallMotion::Translate {
                velocity: v.vec3()?,
            },
            (None, Some(field)) => {
                let r = field.table()?;
                r.check_keys(&["origin", "axis", "omega"])?;
                let origin = r
                    .req("origin", ": a point on the axis [x, y, z] in m")?
                    .vec3()?;
                let axis = unit(&r.req("axis", ": axis direction [x, y, z]")?)?;
                // A mesh turns about any axis (its geometry with it: a mixer's blades).
                if ty != "mesh" && !shape.turns_onto_itself(origin, axis) {
                    return Err(field.invalid(match ty {
                        "cylinder" | "cone" => "a cylinder or cone wall turns about its own axis only, so that its geometry stays (rotate.axis along its axis, rotate.origin on it)",
                        "plane" => "a plane wall turns about its normal only, so that its geometry stays (rotate.axis along its normal: a turntable)",
                        _ => "a box wall cannot turn, its geometry would move (give velocity, or build it of planes)",
                    }));
                }
                WallMotion::Rotate {
                    origin,
                    axis,
                    omega: r.num("omega", None, f64::is_finite, "must be finite (rad/s)")?,
                }
            }
            (None, None) => WallMotion::Fixed,
        };
        let until = t
            .get("until")
            .map(|f| {
                let rule = "must be > 0 (s: the time the wall is removed at)";
                f.f64_where(|v| v > 0.0 && v.is_finite(), rule)
            })
            .transpose()?;
        out.push(WallSpec {
            name,
            shape,
            material,
            motion,
            until,
        });
    }
    // Too many faces (a mesh of more than 65 535 triangles) is refused here, by name.
    let faces = crate::walls::faces(&out).map_err(|e| f.invalid(e.to_string()))?;
    Ok((out, faces))
}

/// A direction, normalised; the zero vector is an error.
fn unit(f: &Field<'_>) -> Result<DVec3, SceneError> {
    let v = f.vec3()?;
    let m = v.abs().max_element();
    if m > 0.0 {
        let w = v / m;
        Ok(w / w.length())
    } else {
        Err(f.invalid("must be a non-zero vector (its direction is used)"))
    }
}

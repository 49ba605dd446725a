//! `type = "csv"`: particles read from a CSV file (path relative to the scene file's
//! directory). The first line that is neither blank nor a `#` comment is the header; columns
//! are found by name: `x, y, z, radius` required, `vx, vy, vz, wx, wy, wz` optional (default:
//! the source's `velocity` / `angular_velocity`), `material` optional (a material name;
//! default: the source's `material`), `id` accepted and ignored (ids follow file order).
//! [`write_csv`] writes this format, so a final state can seed a new scene.

use std::io::{self, Write};

use glam::DVec3;

use super::{Batch, Env, MAX_PARTICLES};
use crate::scene::errors::{closest, io_reason, At};
use crate::scene::model::{InitialParticles, Material};
use crate::scene::raw::Tab;
use crate::scene::SceneError;

const COLUMNS: &[&str] = &[
    "x", "y", "z", "radius", "vx", "vy", "vz", "wx", "wy", "wz", "material", "id",
];

/// Reads the CSV source `t`; `mat` is the material for rows without a `material` column,
/// `v0`/`w0` the velocities for absent velocity columns.
pub(crate) fn read(
    t: &Tab<'_>,
    env: &Env<'_>,
    mat: Option<u16>,
    v0: DVec3,
    w0: DVec3,
) -> Result<Batch, SceneError> {
    let f = t.req("file", ": path of the CSV file, relative to the scene file")?;
    let rel = f.str()?;
    let path = env.dir.join(rel);
    let csv = path.display().to_string();
    let err = |line: At, reason: String| SceneError::Csv {
        file: t.ctx.file.clone(),
        key: t.path.clone(),
        csv: csv.clone(),
        line,
        reason,
    };
    let text = std::fs::read_to_string(&path).map_err(|e| {
        err(
            At::File,
            format!("cannot read the particle file: {}", io_reason(&e)),
        )
    })?;

    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (hline, header) = rows.next().ok_or_else(|| {
        err(
            At::File,
            "no header line: expected e.g. x,y,z,radius[,vx,vy,vz,wx,wy,wz,material]".into(),
        )
    })?;
    let names: Vec<String> = header
        .split(',')
        .map(|c| unquote(c).to_ascii_lowercase())
        .collect();
    let mut col = [None; 12];
    for (i, n) in names.iter().enumerate() {
        let Some(c) = COLUMNS.iter().position(|k| k == n) else {
            let hint = closest(n, COLUMNS.iter().copied())
                .map(|c| format!(" (did you mean {c}?)"))
                .unwrap_or_else(|| format!(" (known: {})", COLUMNS.join(", ")));
            return Err(err(
                At::Line(hline),
                format!("unknown column \"{n}\"{hint}"),
            ));
        };
        if col[c].replace(i).is_some() {
            return Err(err(At::Line(hline), format!("column {n} appears twice")));
        }
    }
    for (c, name) in COLUMNS.iter().enumerate().take(4) {
        if col[c].is_none() {
            return Err(err(
                At::Line(hline),
                format!("missing required column {name}"),
            ));
        }
    }
    if col[10].is_none() && mat.is_none() {
        return Err(err(
            At::Line(hline),
            format!(
                "no material column and no material key in {}: the scene has several materials",
                t.path
            ),
        ));
    }

    let mut b = Batch::default();
    for (line, row) in rows {
        let cells: Vec<&str> = row.split(',').map(unquote).collect();
        if cells.len() != names.len() {
            return Err(err(
                At::Line(line),
                format!("{} fields, but the header has {}", cells.len(), names.len()),
            ));
        }
        let num = |c: usize| -> Result<Option<f64>, SceneError> {
            let Some(i) = col[c] else { return Ok(None) };
            let s = cells[i];
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(err(
                    At::Line(line),
                    format!("column {}: \"{s}\" is not a finite number", COLUMNS[c]),
                )),
            }
        };
        let v3 = |a: usize, default: DVec3| -> Result<DVec3, SceneError> {
            Ok(DVec3::new(
                num(a)?.unwrap_or(default.x),
                num(a + 1)?.unwrap_or(default.y),
                num(a + 2)?.unwrap_or(default.z),
            ))
        };
        let x = v3(0, DVec3::ZERO)?;
        let r = num(3)?.unwrap_or(0.0);
        if r <= 0.0 {
            return Err(err(
                At::Line(line),
                format!("column radius: {r} must be > 0 (m)"),
            ));
        }
        let m = match col[10] {
            Some(i) => {
                let name = cells[i];
                let found = env.mats.iter().position(|m| m.name == name);
                match found.and_then(|i| u16::try_from(i).ok()) {
                    Some(i) => i,
                    None => {
                        let known: Vec<&str> = env.mats.iter().map(|m| m.name.as_str()).collect();
                        return Err(err(
                            At::Line(line),
                            format!(
                                "column material: no material \"{name}\" (defined: {})",
                                known.join(", ")
                            ),
                        ));
                    }
                }
            }
            None => mat.unwrap_or(0),
        };
        if b.x.len() as u64 >= MAX_PARTICLES {
            return Err(err(
                At::Line(line),
                format!("more than {MAX_PARTICLES} particles"),
            ));
        }
        b.x.push(x);
        b.r.push(r);
        b.v.push(v3(4, v0)?);
        b.w.push(v3(7, w0)?);
        b.mat.push(m);
    }
    if b.x.is_empty() {
        return Err(err(At::File, "holds a header but no particle".into()));
    }
    Ok(b)
}

fn unquote(s: &str) -> &str {
    let s = s.trim();
    s.strip_prefix('"')
        .and_then(|s| s.strip_suffix('"'))
        .unwrap_or(s)
}

/// Writes `p` in the format the `csv` source reads (header `x,y,z,radius,vx,vy,vz,wx,wy,wz,
/// material`), every number with the shortest text that parses back to the same bits, so
/// reading the file back gives exactly `p` (ids are implicit in row order). Material names
/// must not contain commas.
pub fn write_csv(
    p: &InitialParticles,
    materials: &[Material],
    out: &mut impl Write,
) -> io::Result<()> {
    writeln!(out, "x,y,z,radius,vx,vy,vz,wx,wy,wz,material")?;
    for i in 0..p.len() {
        let name = materials
            .get(usize::from(p.material[i]))
            .map_or("", |m| m.name.as_str());
        let (x, v, w) = (p.x[i], p.v[i], p.omega[i]);
        let nums = [x.x, x.y, x.z, p.radius[i], v.x, v.y, v.z, w.x, w.y, w.z];
        for n in nums {
            // `{:e}` is the shortest round-trip form, compact for tiny and huge values.
            write!(out, "{n:e},")?;
        }
        writeln!(out, "{name}")?;
    }
    Ok(())
}

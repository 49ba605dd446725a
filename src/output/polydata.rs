//! The VTK XML PolyData writer behind every `.vtp` file: points, point and cell arrays, and
//! either vertices (particles) or polygons (walls), as appended raw binary with 64-bit
//! length prefixes, which ParaView reads without a conversion step.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use glam::DVec3;

/// One named data array, already encoded little-endian.
pub(super) struct Array<'a> {
    /// The array's name in ParaView.
    pub(super) name: &'a str,
    /// VTK type name (`Float64`, `Int64`, `Int32`).
    pub(super) ty: &'a str,
    /// Components per tuple.
    pub(super) components: usize,
    /// The encoded values.
    pub(super) bytes: Vec<u8>,
}

impl<'a> Array<'a> {
    /// An array of one component of VTK type `ty`, its values already encoded.
    fn scalars(name: &'a str, ty: &'a str, bytes: Vec<u8>) -> Self {
        Array {
            name,
            ty,
            components: 1,
            bytes,
        }
    }

    /// A `Float64` array of one component.
    pub(super) fn f64s(name: &'a str, values: impl Iterator<Item = f64>) -> Self {
        Self::scalars(name, "Float64", values.flat_map(f64::to_le_bytes).collect())
    }

    /// A `Float64` array of three components.
    pub(super) fn vec3s(name: &'a str, values: impl Iterator<Item = DVec3>) -> Self {
        Array {
            components: 3,
            ..Array::f64s(name, values.flat_map(|v| [v.x, v.y, v.z]))
        }
    }

    /// An `Int64` array of one component.
    pub(super) fn i64s(name: &'a str, values: impl Iterator<Item = i64>) -> Self {
        Self::scalars(name, "Int64", values.flat_map(i64::to_le_bytes).collect())
    }

    /// An `Int32` array of one component.
    pub(super) fn i32s(name: &'a str, values: impl Iterator<Item = i32>) -> Self {
        Self::scalars(name, "Int32", values.flat_map(i32::to_le_bytes).collect())
    }
}

/// The cells of a piece: one vertex per point, or polygons over point indices.
pub(super) enum Cells {
    /// `n` vertices, point `i` the `i`-th.
    Verts(usize),
    /// Polygons, each a list of point indices.
    Polys(Vec<Vec<i64>>),
}

/// One `.vtp` piece.
pub(super) struct PolyData<'a> {
    /// Point positions.
    pub(super) points: Array<'a>,
    /// Per-point arrays.
    pub(super) point_data: Vec<Array<'a>>,
    /// The point arrays ParaView colours by and draws as vectors by default.
    pub(super) default_scalars: Option<&'a str>,
    pub(super) default_vectors: Option<&'a str>,
    /// Per-cell arrays.
    pub(super) cell_data: Vec<Array<'a>>,
    /// The cells.
    pub(super) cells: Cells,
}

/// Writes `piece` to `path`.
pub(super) fn write(path: &Path, piece: &PolyData<'_>) -> io::Result<()> {
    let n_points = piece.points.bytes.len() / 24;
    let (kind, n_cells, connectivity, offsets) = match &piece.cells {
        Cells::Verts(n) => (
            "Verts",
            *n,
            Array::i64s("connectivity", 0..*n as i64),
            Array::i64s("offsets", 1..=*n as i64),
        ),
        Cells::Polys(polys) => {
            let ends = polys.iter().scan(0i64, |end, p| {
                *end += p.len() as i64;
                Some(*end)
            });
            (
                "Polys",
                polys.len(),
                Array::i64s("connectivity", polys.iter().flatten().copied()),
                Array::i64s("offsets", ends),
            )
        }
    };
    let count = |k: &str| if k == kind { n_cells } else { 0 };
    let mut w = BufWriter::new(File::create(path)?);
    let mut offset = 0usize;
    let mut decl = |w: &mut BufWriter<File>, a: &Array, indent: &str| -> io::Result<()> {
        writeln!(
            w,
            "{indent}<DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"appended\" offset=\"{offset}\"/>",
            a.ty, a.name, a.components
        )?;
        offset += 8 + a.bytes.len();
        Ok(())
    };
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(w, "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">")?;
    writeln!(w, "  <PolyData>")?;
    writeln!(
        w,
        "    <Piece NumberOfPoints=\"{n_points}\" NumberOfVerts=\"{}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{}\">",
        count("Verts"),
        count("Polys")
    )?;
    write!(w, "      <PointData")?;
    if let Some(s) = piece.default_scalars {
        write!(w, " Scalars=\"{s}\"")?;
    }
    if let Some(v) = piece.default_vectors {
        write!(w, " Vectors=\"{v}\"")?;
    }
    writeln!(w, ">")?;
    for a in &piece.point_data {
        decl(&mut w, a, "        ")?;
    }
    writeln!(w, "      </PointData>")?;
    if !piece.cell_data.is_empty() {
        writeln!(w, "      <CellData>")?;
        for a in &piece.cell_data {
            decl(&mut w, a, "        ")?;
        }
        writeln!(w, "      </CellData>")?;
    }
    writeln!(w, "      <Points>")?;
    decl(&mut w, &piece.points, "        ")?;
    writeln!(w, "      </Points>")?;
    writeln!(w, "      <{kind}>")?;
    decl(&mut w, &connectivity, "        ")?;
    decl(&mut w, &offsets, "        ")?;
    writeln!(w, "      </{kind}>")?;
    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </PolyData>")?;
    writeln!(w, "  <AppendedData encoding=\"raw\">")?;
    write!(w, "   _")?;
    let arrays = piece.point_data.iter().chain(&piece.cell_data);
    for a in arrays.chain([&piece.points, &connectivity, &offsets]) {
        w.write_all(&(a.bytes.len() as u64).to_le_bytes())?;
        w.write_all(&a.bytes)?;
    }
    writeln!(w)?;
    writeln!(w, "  </AppendedData>")?;
    writeln!(w, "</VTKFile>")?;
    w.flush()
}

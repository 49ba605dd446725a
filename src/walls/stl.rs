//! Reading STL files, the triangle meshes CAD programs export, binary or ASCII.
//!
//! A binary file is an 80-byte header, a triangle count (u32, little-endian) and 50 bytes a
//! triangle (a normal, three corners as f32, two attribute bytes); its length must match
//! the count. Anything else that starts with `solid` is read as ASCII: `facet … outer loop`,
//! three `vertex x y z`, `endloop`, `endfacet`. The normals in the file are not used (many
//! exporters write zeros); the corners are.

use std::path::{Path, PathBuf};

use glam::DVec3;

/// Why an STL file cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum StlError {
    /// The file could not be read at all.
    #[error("cannot read the mesh file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// An ASCII file with a line that is not STL.
    #[error("mesh file {path}, line {line}: {what}")]
    Ascii {
        /// The file.
        path: PathBuf,
        /// Line number (from 1).
        line: usize,
        /// What is wrong.
        what: String,
    },
    /// A binary file whose length does not match its triangle count, or a corner that is
    /// not a finite number.
    #[error("mesh file {path}: {what}")]
    Binary {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
}

/// The triangles of the STL file at `path`, each as its three corners (in the file's
/// units).
pub fn read(path: &Path) -> Result<Vec<[DVec3; 3]>, StlError> {
    let bytes = std::fs::read(path).map_err(|source| StlError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&bytes, path)
}

/// The triangles of STL `bytes` (read from `path`, for messages).
pub fn parse(bytes: &[u8], path: &Path) -> Result<Vec<[DVec3; 3]>, StlError> {
    if let Some(count) = binary_count(bytes) {
        return binary(bytes, count, path);
    }
    if bytes.trim_ascii_start().starts_with(b"solid") {
        return ascii(bytes, path);
    }
    let what = if bytes.len() < 84 {
        format!(
            "{} bytes: too short for binary STL (84 at least) and not ASCII STL (`solid …`)",
            bytes.len()
        )
    } else {
        let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]);
        format!(
            "{} bytes, but a binary STL file of {count} triangles has {} (and it is not \
             ASCII STL, which starts with `solid`)",
            bytes.len(),
            84 + 50 * u64::from(count)
        )
    };
    Err(StlError::Binary {
        path: path.to_path_buf(),
        what,
    })
}

/// The triangle count of a binary file, if its length matches it.
fn binary_count(bytes: &[u8]) -> Option<usize> {
    let count = u32::from_le_bytes(bytes.get(80..84)?.try_into().ok()?) as usize;
    (bytes.len() as u64 == 84 + 50 * count as u64).then_some(count)
}

fn binary(bytes: &[u8], count: usize, path: &Path) -> Result<Vec<[DVec3; 3]>, StlError> {
    let mut out = Vec::with_capacity(count);
    for (k, record) in bytes[84..].chunks_exact(50).enumerate() {
        let f = |at: usize| {
            f32::from_le_bytes([record[at], record[at + 1], record[at + 2], record[at + 3]])
        };
        let corner = |c: usize| {
            let at = 12 + 12 * c;
            DVec3::new(f(at).into(), f(at + 4).into(), f(at + 8).into())
        };
        let t = [corner(0), corner(1), corner(2)];
        if !t.iter().all(|c| c.is_finite()) {
            return Err(StlError::Binary {
                path: path.to_path_buf(),
                what: format!("triangle {k} has a corner that is not a finite number"),
            });
        }
        out.push(t);
    }
    Ok(out)
}

fn ascii(bytes: &[u8], path: &Path) -> Result<Vec<[DVec3; 3]>, StlError> {
    let text = String::from_utf8_lossy(bytes);
    let mut out = Vec::new();
    let mut corners: Vec<DVec3> = Vec::with_capacity(3);
    let mut in_facet = false;
    for (n, line) in text.lines().enumerate() {
        let err = |what: String| StlError::Ascii {
            path: path.to_path_buf(),
            line: n + 1,
            what,
        };
        let mut words = line.split_whitespace();
        match words.next() {
            Some("facet") => {
                if in_facet {
                    return Err(err("`facet` inside a facet (missing `endfacet`)".into()));
                }
                in_facet = true;
                corners.clear();
            }
            Some("vertex") => {
                if !in_facet {
                    return Err(err("`vertex` outside a facet".into()));
                }
                let mut xyz = [0.0; 3];
                for v in &mut xyz {
                    let word = words
                        .next()
                        .ok_or_else(|| err("`vertex` needs x y z".into()))?;
                    *v = word
                        .parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| err(format!("`{word}` is not a finite number")))?;
                }
                if corners.len() == 3 {
                    return Err(err("a facet has more than three vertices".into()));
                }
                corners.push(DVec3::from_array(xyz));
            }
            Some("endfacet") => {
                if !in_facet {
                    return Err(err("`endfacet` outside a facet".into()));
                }
                let [a, b, c] = corners[..] else {
                    let what = format!("a facet with {} vertices (three needed)", corners.len());
                    return Err(err(what));
                };
                out.push([a, b, c]);
                in_facet = false;
            }
            Some("solid" | "endsolid" | "outer" | "endloop") | None => {}
            Some(word) => return Err(err(format!("`{word}` is not an STL keyword"))),
        }
    }
    if in_facet {
        return Err(StlError::Ascii {
            path: path.to_path_buf(),
            line: text.lines().count(),
            what: "the file ends inside a facet".into(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SQUARE: &str = "solid square\n\
        facet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 1 0\n endloop\nendfacet\n\
        facet normal 0 0 0\n outer loop\n  vertex 1 0 0\n  vertex 1 1 0\n  vertex 0 1 0\n endloop\nendfacet\n\
        endsolid square\n";

    fn binary_of(triangles: &[[DVec3; 3]]) -> Vec<u8> {
        let mut b = vec![b' '; 80];
        b.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
        for t in triangles {
            b.extend_from_slice(&[0; 12]);
            for c in t {
                for v in c.to_array() {
                    b.extend_from_slice(&(v as f32).to_le_bytes());
                }
            }
            b.extend_from_slice(&[0, 0]);
        }
        b
    }

    #[test]
    fn ascii_and_binary_give_the_same_triangles() {
        let p = Path::new("square.stl");
        let a = parse(SQUARE.as_bytes(), p).expect("ASCII");
        assert_eq!(a.len(), 2);
        assert_eq!(a[1], [DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y]);
        // A binary file whose header starts with "solid", as some exporters write.
        let mut b = binary_of(&a);
        b[..5].copy_from_slice(b"solid");
        assert_eq!(parse(&b, p).expect("binary"), a);
    }

    #[test]
    fn malformed_files_are_refused_with_where() {
        let p = Path::new("bad.stl");
        let msg = |bytes: &[u8]| parse(bytes, p).expect_err("refused").to_string();
        let bad_number = SQUARE.replace("vertex 1 1 0", "vertex 1 one 0");
        assert_eq!(
            msg(bad_number.as_bytes()),
            "mesh file bad.stl, line 12: `one` is not a finite number"
        );
        let short = SQUARE.replace("  vertex 1 1 0\n", "");
        assert_eq!(
            msg(short.as_bytes()),
            "mesh file bad.stl, line 14: a facet with 2 vertices (three needed)"
        );
        let cut = &SQUARE[..SQUARE.find("endloop").expect("endloop")];
        assert!(msg(cut.as_bytes()).contains("ends inside a facet"));
        let mut truncated = binary_of(&[[DVec3::ZERO, DVec3::X, DVec3::Y]; 3]);
        truncated.truncate(84 + 50 * 2 + 7);
        assert_eq!(
            msg(&truncated),
            "mesh file bad.stl: 191 bytes, but a binary STL file of 3 triangles has 234 (and \
             it is not ASCII STL, which starts with `solid`)"
        );
        let mut nan = binary_of(&[[DVec3::ZERO, DVec3::X, DVec3::Y]]);
        nan[84 + 12..84 + 16].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(msg(&nan).contains("triangle 0 has a corner that is not a finite number"));
        assert!(msg(b"hello").contains("too short for binary STL"));
    }
}

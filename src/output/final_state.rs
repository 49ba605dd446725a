//! The final particle state: gathered from all blocks, sorted by id, written as CSV with
//! every float in its shortest exact form (it reads back to the same bits). The file is also
//! a `type = "csv"` particle source (its `radius` and `material` columns included), so a
//! settled packing can seed another scene.

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Write};
use std::path::Path;

use glam::DVec3;

/// The header of `final_state.csv`: the first ten columns as before radius and material
/// were added, so scripts that read columns by position keep working.
pub const HEADER: &str = "id,x,y,z,vx,vy,vz,wx,wy,wz,radius,material";

/// Particle states sorted by id (struct of arrays).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FinalState {
    /// Global ids, ascending.
    pub id: Vec<u64>,
    /// Positions (m).
    pub x: Vec<DVec3>,
    /// Velocities (m/s).
    pub v: Vec<DVec3>,
    /// Angular velocities (rad/s).
    pub omega: Vec<DVec3>,
    /// Radii (m).
    pub radius: Vec<f64>,
    /// Material indices (the scene's materials in file order).
    pub material: Vec<u16>,
}

/// One particle of a [`FinalState`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinalParticle {
    /// Global id.
    pub id: u64,
    /// Position (m).
    pub x: DVec3,
    /// Velocity (m/s).
    pub v: DVec3,
    /// Angular velocity (rad/s).
    pub omega: DVec3,
    /// Radius (m).
    pub radius: f64,
    /// Material index.
    pub material: u16,
}

impl FinalState {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether there is no particle.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Appends one particle (any order; call [`FinalState::sort_by_id`] after).
    pub fn push(&mut self, p: FinalParticle) {
        self.id.push(p.id);
        self.x.push(p.x);
        self.v.push(p.v);
        self.omega.push(p.omega);
        self.radius.push(p.radius);
        self.material.push(p.material);
    }

    /// Sorts by ascending id, one field at a time (low memory peak).
    pub fn sort_by_id(&mut self) {
        let mut order: Vec<u32> = (0..self.id.len() as u32).collect();
        order.sort_unstable_by_key(|&k| self.id[k as usize]);
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            let sorted: Vec<T> = order.iter().map(|&k| v[k as usize]).collect();
            *v = sorted;
        }
        apply(&mut self.id, &order);
        apply(&mut self.x, &order);
        apply(&mut self.v, &order);
        apply(&mut self.omega, &order);
        apply(&mut self.radius, &order);
        apply(&mut self.material, &order);
    }

    /// Writes [`HEADER`]'s columns, the material by name (`materials[index]`, as the scene
    /// names them).
    pub fn write_csv(&self, path: &Path, materials: &[&str]) -> io::Result<()> {
        let mut w = BufWriter::new(File::create(path)?);
        writeln!(w, "{HEADER}")?;
        for k in 0..self.len() {
            let (x, v, o) = (self.x[k], self.v[k], self.omega[k]);
            let name = materials
                .get(usize::from(self.material[k]))
                .copied()
                .unwrap_or("");
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{name}",
                self.id[k], x.x, x.y, x.z, v.x, v.y, v.z, o.x, o.y, o.z, self.radius[k]
            )?;
        }
        w.flush()
    }

    /// Reads a file written by [`FinalState::write_csv`] with the same `materials`.
    pub fn read_csv(path: &Path, materials: &[&str]) -> io::Result<Self> {
        let bad = |line: usize, what: &str| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{}: line {line}: {what}", path.display()),
            )
        };
        let mut s = FinalState::default();
        for (n, line) in BufReader::new(File::open(path)?).lines().enumerate() {
            let line = line?;
            if n == 0 {
                if line != HEADER {
                    return Err(bad(1, &format!("expected the header {HEADER}")));
                }
                continue;
            }
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 12 {
                return Err(bad(n + 1, "expected 12 columns"));
            }
            let id = f[0].parse().map_err(|_| bad(n + 1, "bad id"))?;
            let mut v = [0.0; 10];
            for (k, slot) in v.iter_mut().enumerate() {
                *slot = f[k + 1].parse().map_err(|_| bad(n + 1, "bad number"))?;
            }
            let material = materials
                .iter()
                .position(|m| *m == f[11])
                .and_then(|m| u16::try_from(m).ok())
                .ok_or_else(|| bad(n + 1, "unknown material"))?;
            s.push(FinalParticle {
                id,
                x: DVec3::new(v[0], v[1], v[2]),
                v: DVec3::new(v[3], v[4], v[5]),
                omega: DVec3::new(v[6], v[7], v[8]),
                radius: v[9],
                material,
            });
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_is_bit_exact() {
        let mut s = FinalState::default();
        for i in (0..50u64).rev() {
            let f = i as f64;
            s.push(FinalParticle {
                id: i,
                x: DVec3::new(f.sin() * 1e-3, 1.0 / (f + 3.0), -f * 1e-17),
                v: DVec3::new(f64::MIN_POSITIVE, 0.1 + 0.2, -0.0),
                omega: DVec3::new(1e300, -1e-300, std::f64::consts::PI),
                radius: 1e-3 / (f + 7.0),
                material: (i % 3) as u16,
            });
        }
        s.sort_by_id();
        assert!(s.id.windows(2).all(|w| w[0] < w[1]));
        assert!((0..s.len()).all(|k| s.material[k] == (s.id[k] % 3) as u16));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.csv");
        let names = ["glass", "steel", "sand"];
        s.write_csv(&p, &names).unwrap();
        let r = FinalState::read_csv(&p, &names).unwrap();
        assert_eq!(r.id, s.id);
        assert_eq!(r.material, s.material);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&r.radius), bits(&s.radius));
        for k in 0..s.len() {
            for (a, b) in [(r.x[k], s.x[k]), (r.v[k], s.v[k]), (r.omega[k], s.omega[k])] {
                assert_eq!(
                    a.to_array().map(f64::to_bits),
                    b.to_array().map(f64::to_bits)
                );
            }
        }
        // Another scene's materials do not name these.
        assert!(FinalState::read_csv(&p, &["glass"]).is_err());
    }
}

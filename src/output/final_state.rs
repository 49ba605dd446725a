//! The final particle state: gathered from all blocks, sorted by id, written as CSV with
//! every float in its shortest exact form (it reads back to the same bits).

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Write};
use std::path::Path;

use glam::DVec3;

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
    pub fn push(&mut self, id: u64, x: DVec3, v: DVec3, omega: DVec3) {
        self.id.push(id);
        self.x.push(x);
        self.v.push(v);
        self.omega.push(omega);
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
    }

    /// Builds the state from unsorted `(id, x, v, ω)` tuples.
    pub fn from_unsorted(mut rows: Vec<(u64, DVec3, DVec3, DVec3)>) -> Self {
        rows.sort_unstable_by_key(|r| r.0);
        let mut s = FinalState::default();
        for (id, x, v, w) in rows {
            s.id.push(id);
            s.x.push(x);
            s.v.push(v);
            s.omega.push(w);
        }
        s
    }

    /// Writes `id,x,y,z,vx,vy,vz,wx,wy,wz`.
    pub fn write_csv(&self, path: &Path) -> io::Result<()> {
        let mut w = BufWriter::new(File::create(path)?);
        writeln!(w, "id,x,y,z,vx,vy,vz,wx,wy,wz")?;
        for k in 0..self.len() {
            let (x, v, o) = (self.x[k], self.v[k], self.omega[k]);
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{}",
                self.id[k], x.x, x.y, x.z, v.x, v.y, v.z, o.x, o.y, o.z
            )?;
        }
        w.flush()
    }

    /// Reads a file written by [`FinalState::write_csv`].
    pub fn read_csv(path: &Path) -> io::Result<Self> {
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
                continue;
            }
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 10 {
                return Err(bad(n + 1, "expected 10 columns"));
            }
            let id = f[0].parse().map_err(|_| bad(n + 1, "bad id"))?;
            let mut v = [0.0; 9];
            for (k, slot) in v.iter_mut().enumerate() {
                *slot = f[k + 1].parse().map_err(|_| bad(n + 1, "bad number"))?;
            }
            s.id.push(id);
            s.x.push(DVec3::new(v[0], v[1], v[2]));
            s.v.push(DVec3::new(v[3], v[4], v[5]));
            s.omega.push(DVec3::new(v[6], v[7], v[8]));
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_is_bit_exact() {
        let rows = (0..50u64)
            .rev()
            .map(|i| {
                let f = i as f64;
                (
                    i,
                    DVec3::new(f.sin() * 1e-3, 1.0 / (f + 3.0), -f * 1e-17),
                    DVec3::new(f64::MIN_POSITIVE, 0.1 + 0.2, -0.0),
                    DVec3::new(1e300, -1e-300, std::f64::consts::PI),
                )
            })
            .collect();
        let s = FinalState::from_unsorted(rows);
        assert!(s.id.windows(2).all(|w| w[0] < w[1]));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.csv");
        s.write_csv(&p).unwrap();
        let r = FinalState::read_csv(&p).unwrap();
        assert_eq!(r.id, s.id);
        for k in 0..s.len() {
            for (a, b) in [(r.x[k], s.x[k]), (r.v[k], s.v[k]), (r.omega[k], s.omega[k])] {
                assert_eq!(
                    a.to_array().map(f64::to_bits),
                    b.to_array().map(f64::to_bits)
                );
            }
        }
    }
}

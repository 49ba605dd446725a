//! The walls as ParaView sees them: each wall as polygons at a frame's time — a box as its
//! six faces, a plane clipped to the domain, a cylinder as a tube of 64 facets along the
//! part of its axis inside the domain, a cone's band as 64 facets, a mesh as its triangles —
//! with the wall's index per polygon and the surface's velocity per point (a turning drum
//! shows its surface moving), written beside the particles' pieces of each frame (see
//! [`super::vtk::walls_file`]).

use std::io;
use std::path::Path;

use glam::{DQuat, DVec3};

use super::polydata::{self, Array, Cells, PolyData};
use crate::walls::{box_corners, WallMotion, WallShape, WallSpec};

/// Facets around a cylinder.
const FACETS: usize = 64;

/// The walls' polygons at one time.
#[derive(Debug, Default)]
struct WallMesh {
    points: Vec<DVec3>,
    polys: Vec<Vec<i64>>,
    /// Index of the wall of each polygon.
    wall: Vec<i32>,
    /// The wall surface's velocity at each point (m/s).
    velocity: Vec<DVec3>,
}

impl WallMesh {
    /// Adds the polygon through `corners` (in order) of wall `w` with motion `motion`.
    fn push(&mut self, w: usize, motion: WallMotion, corners: &[DVec3]) {
        let first = self.points.len() as i64;
        self.polys
            .push((0..corners.len() as i64).map(|k| first + k).collect());
        self.wall.push(w as i32);
        for &p in corners {
            self.points.push(p);
            self.velocity.push(surface_velocity(motion, p));
        }
    }
}

fn surface_velocity(motion: WallMotion, p: DVec3) -> DVec3 {
    match motion {
        WallMotion::Fixed => DVec3::ZERO,
        WallMotion::Translate { velocity } => velocity,
        WallMotion::Rotate {
            origin,
            axis,
            omega,
        } => (axis.normalize() * omega).cross(p - origin),
    }
}

/// Two unit vectors that make an orthonormal basis with the unit vector `n`.
fn basis(n: DVec3) -> (DVec3, DVec3) {
    let u = n.any_orthonormal_vector();
    (u, n.cross(u))
}

/// The polygon where the plane through `point` with unit normal `n` cuts the box
/// `[lo, hi]`, in order around it; empty if it misses the box.
fn plane_in_box(point: DVec3, n: DVec3, lo: DVec3, hi: DVec3) -> Vec<DVec3> {
    let c = box_corners(lo, hi);
    let side: Vec<f64> = c.iter().map(|&p| (p - point).dot(n)).collect();
    let mut cut = Vec::new();
    // The 12 edges join corners that differ in one bit.
    for a in 0..8 {
        for bit in [1, 2, 4] {
            let b = a | bit;
            if b == a {
                continue;
            }
            let (sa, sb) = (side[a], side[b]);
            if (sa <= 0.0) != (sb <= 0.0) || sa == 0.0 {
                let t = if sa == sb { 0.0 } else { sa / (sa - sb) };
                let p = c[a] + (c[b] - c[a]) * t;
                let scale = (hi - lo).length();
                if cut
                    .iter()
                    .all(|q: &DVec3| (*q - p).length() > 1e-12 * scale)
                {
                    cut.push(p);
                }
            }
        }
    }
    if cut.len() < 3 {
        return Vec::new();
    }
    let centre = cut.iter().copied().sum::<DVec3>() / cut.len() as f64;
    let (u, w) = basis(n);
    cut.sort_by(|p, q| {
        let angle = |x: &DVec3| (*x - centre).dot(w).atan2((*x - centre).dot(u));
        angle(p).total_cmp(&angle(q))
    });
    cut
}

/// The interval of `s` for which `point + s·axis` lies in the box `[lo, hi]`, if any.
fn line_in_box(point: DVec3, axis: DVec3, lo: DVec3, hi: DVec3) -> Option<(f64, f64)> {
    let (mut s0, mut s1) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        if axis[k].abs() < 1e-12 {
            if point[k] < lo[k] || point[k] > hi[k] {
                return None;
            }
        } else {
            let (a, b) = ((lo[k] - point[k]) / axis[k], (hi[k] - point[k]) / axis[k]);
            s0 = s0.max(a.min(b));
            s1 = s1.min(a.max(b));
        }
    }
    (s0 < s1).then_some((s0, s1))
}

/// The walls' polygons at time `t` (s), planes and cylinders cut to the domain `[lo, hi]`.
fn mesh(walls: &[WallSpec], lo: DVec3, hi: DVec3, t: f64) -> WallMesh {
    let mut m = WallMesh::default();
    for (w, spec) in walls.iter().enumerate() {
        if spec.until.is_some_and(|until| t >= until) {
            continue;
        }
        let shift = match spec.motion {
            WallMotion::Translate { velocity } => velocity * t,
            _ => DVec3::ZERO,
        };
        match spec.shape {
            WallShape::Mesh { ref triangles } => {
                // A turning mesh's geometry turns with it.
                let turn = match spec.motion {
                    WallMotion::Rotate {
                        origin,
                        axis,
                        omega,
                    } => Some((
                        origin,
                        DQuat::from_scaled_axis(axis.normalize() * omega * t),
                    )),
                    _ => None,
                };
                let place = |c: DVec3| match turn {
                    Some((origin, q)) => origin + q * (c - origin),
                    None => c + shift,
                };
                for corners in triangles {
                    m.push(w, spec.motion, &corners.map(place));
                }
            }
            WallShape::Plane { point, normal } => {
                let poly = plane_in_box(point + shift, normal.normalize(), lo, hi);
                if !poly.is_empty() {
                    m.push(w, spec.motion, &poly);
                }
            }
            WallShape::Box { min, max } => {
                let c = box_corners(min + shift, max + shift);
                for face in [
                    [0, 2, 6, 4],
                    [1, 5, 7, 3],
                    [0, 4, 5, 1],
                    [2, 3, 7, 6],
                    [0, 1, 3, 2],
                    [4, 6, 7, 5],
                ] {
                    m.push(w, spec.motion, &face.map(|k| c[k]));
                }
            }
            WallShape::Cylinder {
                point,
                axis,
                radius,
            } => {
                let axis = axis.normalize();
                let Some((s0, s1)) = line_in_box(point + shift, axis, lo, hi) else {
                    continue;
                };
                let (u, v) = basis(axis);
                let ring = |k: usize| {
                    let phi = std::f64::consts::TAU * k as f64 / FACETS as f64;
                    (u * phi.cos() + v * phi.sin()) * radius
                };
                let (a, b) = (point + shift + axis * s0, point + shift + axis * s1);
                for k in 0..FACETS {
                    let (p, q) = (ring(k), ring(k + 1));
                    m.push(w, spec.motion, &[a + p, b + p, b + q, a + q]);
                }
            }
            WallShape::Cone {
                apex,
                axis,
                half_angle,
                from,
                to,
            } => {
                let axis = axis.normalize();
                let (u, v) = basis(axis);
                let at = |h: f64, k: usize| {
                    let phi = std::f64::consts::TAU * k as f64 / FACETS as f64;
                    apex + shift + axis * h + (u * phi.cos() + v * phi.sin()) * h * half_angle.tan()
                };
                for k in 0..FACETS {
                    let quad = [at(from, k), at(to, k), at(to, k + 1), at(from, k + 1)];
                    m.push(w, spec.motion, &quad);
                }
            }
        }
    }
    m
}

/// Writes the walls at time `t` (s) as a `.vtp` file, planes and cylinders cut to the
/// domain `[lo, hi]`.
pub(crate) fn write_walls(
    path: &Path,
    walls: &[WallSpec],
    lo: DVec3,
    hi: DVec3,
    t: f64,
) -> io::Result<()> {
    let m = mesh(walls, lo, hi, t);
    let piece = PolyData {
        points: Array::vec3s("Points", m.points.iter().copied()),
        point_data: vec![Array::vec3s("velocity", m.velocity.iter().copied())],
        default_scalars: None,
        default_vectors: Some("velocity"),
        cell_data: vec![Array::i32s("wall", m.wall.iter().copied())],
        cells: Cells::Polys(m.polys),
    };
    polydata::write(path, &piece)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall(shape: WallShape, motion: WallMotion) -> WallSpec {
        WallSpec {
            name: "w".into(),
            shape,
            material: 0,
            motion,
            until: None,
        }
    }

    #[test]
    fn a_tilted_plane_is_cut_to_the_domain_in_order() {
        let (lo, hi) = (DVec3::ZERO, DVec3::ONE);
        // x + y = 1: a rectangle through the box's diagonal, √2 × 1.
        let poly = plane_in_box(
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0).normalize(),
            lo,
            hi,
        );
        assert_eq!(poly.len(), 4, "{poly:?}");
        let perimeter: f64 = (0..4).map(|k| (poly[(k + 1) % 4] - poly[k]).length()).sum();
        assert!(
            (perimeter - (2.0 * 2f64.sqrt() + 2.0)).abs() < 1e-12,
            "{poly:?}"
        );
        // A plane outside the domain draws nothing.
        assert!(plane_in_box(DVec3::splat(2.0), DVec3::Z, lo, hi).is_empty());
    }

    #[test]
    fn a_turning_drum_is_a_tube_along_the_domain_whose_surface_moves() {
        let drum = wall(
            WallShape::Cylinder {
                point: DVec3::new(0.5, 0.0, 0.5),
                axis: DVec3::Y,
                radius: 0.5,
            },
            WallMotion::Rotate {
                origin: DVec3::new(0.5, 0.0, 0.5),
                axis: DVec3::Y,
                omega: 2.0,
            },
        );
        let m = mesh(&[drum], DVec3::ZERO, DVec3::new(1.0, 0.2, 1.0), 0.0);
        assert_eq!(m.polys.len(), FACETS);
        for (p, v) in m.points.iter().zip(&m.velocity) {
            let radial = DVec3::new(p.x - 0.5, 0.0, p.z - 0.5);
            assert!((radial.length() - 0.5).abs() < 1e-12);
            assert!(p.y.abs() < 1e-12 || (p.y - 0.2).abs() < 1e-12, "{p}");
            // ω × r: tangential, of speed ω R.
            assert!((v.length() - 1.0).abs() < 1e-12 && v.dot(radial).abs() < 1e-12);
        }
    }

    #[test]
    fn a_hopper_is_drawn_from_its_outlet_to_its_top() {
        let hopper = wall(
            WallShape::Cone {
                apex: DVec3::ZERO,
                axis: DVec3::Z,
                half_angle: std::f64::consts::FRAC_PI_4,
                from: 1.0,
                to: 3.0,
            },
            WallMotion::Fixed,
        );
        let m = mesh(&[hopper], DVec3::splat(-9.0), DVec3::splat(9.0), 0.0);
        assert_eq!(m.polys.len(), FACETS);
        for p in &m.points {
            // On the surface r = z (45°), at the outlet or the top.
            assert!((p.truncate().length() - p.z).abs() < 1e-12, "{p}");
            assert!(
                (p.z - 1.0).abs() < 1e-12 || (p.z - 3.0).abs() < 1e-12,
                "{p}"
            );
        }
    }

    #[test]
    fn a_gate_is_drawn_until_it_is_removed() {
        let floor = wall(
            WallShape::Plane {
                point: DVec3::ZERO,
                normal: DVec3::Z,
            },
            WallMotion::Fixed,
        );
        let gate = WallSpec {
            until: Some(0.5),
            ..wall(
                WallShape::Plane {
                    point: DVec3::splat(0.5),
                    normal: DVec3::Z,
                },
                WallMotion::Fixed,
            )
        };
        let walls = [floor, gate];
        let drawn = |t: f64| mesh(&walls, DVec3::ZERO, DVec3::ONE, t).wall;
        assert_eq!(drawn(0.4), [0, 1]);
        // Removed: the floor keeps its index.
        assert_eq!(drawn(0.5), [0]);
    }

    #[test]
    fn a_box_moves_with_its_velocity_and_the_piece_is_written() {
        let lid = wall(
            WallShape::Box {
                min: DVec3::ZERO,
                max: DVec3::ONE,
            },
            WallMotion::Translate {
                velocity: DVec3::new(0.0, 0.0, 2.0),
            },
        );
        let m = mesh(std::slice::from_ref(&lid), DVec3::ZERO, DVec3::ONE, 0.5);
        assert_eq!(m.polys.len(), 6);
        let top = m.points.iter().map(|p| p.z).fold(f64::MIN, f64::max);
        assert_eq!(top, 2.0);
        let dir = tempfile::tempdir().expect("temporary directory");
        let path = dir.path().join("walls.vtp");
        write_walls(&path, &[lid], DVec3::ZERO, DVec3::ONE, 0.5).expect("write");
        let text = String::from_utf8_lossy(&std::fs::read(&path).expect("read")).into_owned();
        assert!(text.contains("NumberOfPoints=\"24\"") && text.contains("NumberOfPolys=\"6\""));
        assert!(text.contains("<CellData>") && text.contains("Name=\"wall\""));
    }
}

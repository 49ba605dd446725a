//! Wall faces: the pieces the contact kernel sees. A plane is one face; an axis-aligned box
//! is six inward-facing faces; a cylinder is one face, curved; a cone's band (a hopper) is
//! one face with its two rims. Each face has its own index,
//! so a particle in a box corner keeps one contact history per face it touches and nothing is
//! counted twice.
//!
//! A face moves in one of three ways: its geometry translates (`velocity`); its surface
//! turns about an axis that maps it onto itself (`spin`: a drum about its axis, a turntable
//! about its normal), so its geometry stays where it is and only the surface velocity that
//! friction feels is not zero; or, for a mesh's triangles, its geometry turns with the
//! surface (`turns`: a mixer's blades), and a point is compared with it in the mesh's own
//! frame, the one it has at t = 0.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::{Cone, Region, Triangle, WallMotion, WallShape, WallSpec};

/// The geometry of a face.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FaceShape {
    /// The half-space boundary `{(x − point(t))·normal = 0}`, particles on the side the
    /// normal points to.
    Plane {
        /// Unit normal towards the particles.
        normal: DVec3,
    },
    /// The inside of the cylinder of axis `point(t) + s·axis` and radius `radius`.
    Cylinder {
        /// Unit axis direction.
        axis: DVec3,
        /// Inner radius (m).
        radius: f64,
    },
    /// A band of the cone of apex `point(t)`, a thin sheet (see [`Cone`]).
    Cone(Cone),
    /// A triangle of a mesh with its first corner at `point(t)`, a thin sheet (see
    /// [`Triangle`]).
    Triangle(Triangle),
}

impl FaceShape {
    /// The signed distance (m) from `d` (relative to the face's point) to the face, positive
    /// on the particle side, and the unit normal there towards `d` (zero on a cylinder's
    /// axis, where no direction is nearer).
    #[inline]
    pub fn contact(&self, d: DVec3) -> (f64, DVec3) {
        match *self {
            FaceShape::Plane { normal } => (d.dot(normal), normal),
            FaceShape::Cylinder { axis, radius } => {
                let radial = d - axis * d.dot(axis);
                (radius - radial.length(), -radial.normalize_or_zero())
            }
            FaceShape::Cone(cone) => cone.contact(d),
            FaceShape::Triangle(tri) => tri.contact(d),
        }
    }
}

impl WallShape {
    /// Calls `f` with each face of the shape at t = 0: its point and geometry (a box's six
    /// inward planes, a mesh's triangles, one face otherwise).
    fn for_each_face(&self, mut f: impl FnMut(DVec3, FaceShape)) {
        match *self {
            WallShape::Mesh { ref triangles } => {
                for &[a, b, c] in triangles {
                    if let Some(tri) = Triangle::new(a, b, c) {
                        f(a, FaceShape::Triangle(tri));
                    }
                }
            }
            WallShape::Plane { point, normal } => f(
                point,
                FaceShape::Plane {
                    normal: normal.normalize(),
                },
            ),
            WallShape::Box { min, max } => {
                for axis in 0..3 {
                    let mut n = DVec3::ZERO;
                    n[axis] = 1.0;
                    f(min, FaceShape::Plane { normal: n });
                    f(max, FaceShape::Plane { normal: -n });
                }
            }
            WallShape::Cylinder {
                point,
                axis,
                radius,
            } => f(
                point,
                FaceShape::Cylinder {
                    axis: axis.normalize(),
                    radius,
                },
            ),
            WallShape::Cone {
                apex,
                axis,
                half_angle,
                from,
                to,
            } => f(apex, FaceShape::Cone(Cone::new(axis, half_angle, from, to))),
        }
    }
}

/// The 8 corners of the box `[lo, hi]`, corner `k` taking `hi` on the axes of `k`'s bits.
pub fn box_corners(lo: DVec3, hi: DVec3) -> [DVec3; 8] {
    std::array::from_fn(|k| {
        DVec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// A wall face.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallFace {
    /// A point on the face (a plane) or on its axis (a cylinder) at t = 0 (m).
    pub point: DVec3,
    /// Its geometry.
    pub shape: FaceShape,
    /// Translation velocity (m/s); zero for fixed faces.
    pub velocity: DVec3,
    /// Angular velocity of the surface (rad/s, right-hand rule) about the axis through
    /// `spin_origin`; zero unless the wall turns.
    pub spin: DVec3,
    /// A point on the axis the surface turns about (m).
    pub spin_origin: DVec3,
    /// Material index.
    pub material: u16,
    /// Index of the wall (in the scene's list) this face belongs to.
    pub wall: u16,
    /// The time (s) the face is removed at (infinite if never): from then on it is
    /// infinitely far from everything.
    pub until: f64,
    /// Whether the geometry turns with `spin` (a mesh's triangle), not only its surface.
    pub turns: bool,
    /// The farthest any point of the face is from the axis it turns about (m), if it
    /// `turns` (0 otherwise): its points move at most `|spin| · lever` m/s.
    pub lever: f64,
}

/// Where a face's frame at t = 0 is at some time: turned about the face's axis (a turning
/// mesh's triangle, by this rotation) or shifted (every other face, by this vector).
#[derive(Debug, Clone, Copy)]
enum Pose {
    Turned(DQuat),
    Shifted(DVec3),
}

impl Pose {
    /// A direction of the face's frame at t = 0, as it points now.
    #[inline]
    fn direction(self, v: DVec3) -> DVec3 {
        match self {
            Pose::Turned(q) => q * v,
            Pose::Shifted(_) => v,
        }
    }
}

/// Why a wall cannot be turned into faces.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WallError {
    /// The motion is not supported for this shape.
    #[error("wall '{name}': {what} is not supported")]
    Unsupported {
        /// Wall name.
        name: String,
        /// What is unsupported.
        what: String,
    },
    /// More faces than a contact can index.
    #[error("too many wall faces ({0}; at most 65535)")]
    TooMany(usize),
}

impl WallFace {
    /// Signed distance (m) from `x` to the face at time `t` (s), positive on the particle
    /// side.
    #[inline]
    pub fn distance(&self, x: DVec3, t: f64) -> f64 {
        self.contact(x, t).0
    }

    /// The signed distance (m) from `x` to the face at time `t` (s), positive on the
    /// particle side, and the face's unit normal there, pointing towards `x` (zero on a
    /// cylinder's axis, where no direction is nearer). Once the face is removed, infinitely
    /// far, with a zero normal.
    #[inline]
    pub fn contact(&self, x: DVec3, t: f64) -> (f64, DVec3) {
        if t >= self.until {
            return (f64::INFINITY, DVec3::ZERO);
        }
        let pose = self.pose(t);
        let (dist, normal) = self.shape.contact(self.in_own_frame(pose, x));
        (dist, pose.direction(normal))
    }

    /// How the face's frame at t = 0 lies at time `t` (s); computed once per evaluation,
    /// since a turning mesh's rotation costs a sine and a cosine.
    #[inline]
    fn pose(&self, t: f64) -> Pose {
        if self.turns {
            Pose::Turned(DQuat::from_scaled_axis(self.spin * t))
        } else {
            Pose::Shifted(self.velocity * t)
        }
    }

    /// `x` relative to the face's point, in the frame the face has at t = 0 (its geometry,
    /// `shape`, is given there), the face lying as `pose` says.
    #[inline]
    fn in_own_frame(&self, pose: Pose, x: DVec3) -> DVec3 {
        match pose {
            // The inverse rotation: the conjugate, the same bits as turning by −ω t.
            Pose::Turned(q) => {
                self.spin_origin + q.conjugate() * (x - self.spin_origin) - self.point
            }
            Pose::Shifted(shift) => x - (self.point + shift),
        }
    }

    /// `x` at time `t` (s) relative to the face's point, in the frame the face has at
    /// t = 0: the face's geometry (`shape`) is given there.
    #[inline]
    pub fn local(&self, x: DVec3, t: f64) -> DVec3 {
        self.in_own_frame(self.pose(t), x)
    }

    /// Where the point `p` of the face's frame at t = 0 is, the face lying as `pose` says.
    fn place(&self, pose: Pose, p: DVec3) -> DVec3 {
        match pose {
            Pose::Turned(q) => self.spin_origin + q * (p - self.spin_origin),
            Pose::Shifted(shift) => p + shift,
        }
    }

    /// [`Self::contact`], and where on the face the nearest point lies: on a triangle's
    /// edge or corner ([`Region::Boundary`]), which a neighbouring triangle may share, or
    /// inside (every other face's case).
    #[inline]
    pub fn contact_region(&self, x: DVec3, t: f64) -> (f64, DVec3, Region) {
        match self.shape {
            FaceShape::Triangle(tri) if t < self.until => {
                let pose = self.pose(t);
                let (dist, normal, region) = tri.contact_region(self.in_own_frame(pose, x));
                (dist, pose.direction(normal), region)
            }
            _ => {
                let (dist, normal) = self.contact(x, t);
                (dist, normal, Region::Inside)
            }
        }
    }

    /// The velocity (m/s) of the face's surface at its point `x`.
    #[inline]
    pub fn surface_velocity(&self, x: DVec3) -> DVec3 {
        if self.spin == DVec3::ZERO {
            self.velocity
        } else {
            self.velocity + self.spin.cross(x - self.spin_origin)
        }
    }

    /// The corners of the box that holds the face at time `t` (s), if it is bounded (a
    /// triangle): a sphere whose centre is farther than its reach from that box cannot
    /// touch it.
    #[inline]
    pub fn bounds(&self, t: f64) -> Option<(DVec3, DVec3)> {
        let FaceShape::Triangle(tri) = self.shape else {
            return None;
        };
        let pose = self.pose(t);
        let a = self.place(pose, self.point);
        let b = self.place(pose, self.point + tri.e1);
        let c = self.place(pose, self.point + tri.e2);
        Some((a.min(b).min(c), a.max(b).max(c)))
    }

    /// Whether the face moves at all (translates or turns): such walls can put energy in.
    pub fn moves(&self) -> bool {
        self.velocity != DVec3::ZERO || self.spin != DVec3::ZERO
    }

    /// The farthest any point of the face's geometry travels in `elapsed` s (m): how far
    /// a neighbour list built before can be out of date.
    #[inline]
    pub fn travel(&self, elapsed: f64) -> f64 {
        let turning = if self.turns {
            self.spin.length() * self.lever
        } else {
            0.0
        };
        (self.velocity.length() + turning) * elapsed
    }

    /// The largest speed (m/s) of the face's surface inside the box `[min, max]` (the
    /// domain): for a turning plane, at the corner farthest from its axis.
    pub fn max_surface_speed(&self, min: DVec3, max: DVec3) -> f64 {
        let lever = match self.shape {
            FaceShape::Cylinder { radius, .. } => radius,
            FaceShape::Cone(c) => c.to * c.sin / c.cos,
            FaceShape::Triangle(_) => self.lever,
            FaceShape::Plane { .. } => {
                let axis = self.spin.normalize_or_zero();
                box_corners(min, max)
                    .iter()
                    .map(|&corner| {
                        let d = corner - self.spin_origin;
                        (d - axis * d.dot(axis)).length()
                    })
                    .fold(0.0, f64::max)
            }
        };
        self.velocity.length() + self.spin.length() * lever
    }
}

/// Expands the scene's walls into faces.
pub fn faces(walls: &[WallSpec]) -> Result<Vec<WallFace>, WallError> {
    let mut out = Vec::new();
    for (w, spec) in walls.iter().enumerate() {
        // A mesh turns about any axis, its geometry with it; other shapes only onto
        // themselves.
        let turns = matches!(
            (&spec.shape, spec.motion),
            (WallShape::Mesh { .. }, WallMotion::Rotate { .. })
        );
        let (velocity, spin, spin_origin) = match spec.motion {
            WallMotion::Fixed => (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO),
            WallMotion::Translate { velocity } => (velocity, DVec3::ZERO, DVec3::ZERO),
            WallMotion::Rotate {
                origin,
                axis,
                omega,
            } => {
                if !turns && !spec.shape.turns_onto_itself(origin, axis) {
                    return Err(WallError::Unsupported {
                        name: spec.name.clone(),
                        what: "a rotation that moves the wall's geometry (a cylinder or a \
                               cone turns about its own axis, a plane about its normal, a mesh \
                               about any axis)"
                            .into(),
                    });
                }
                (DVec3::ZERO, axis.normalize() * omega, origin)
            }
        };
        let axis = spin.normalize_or_zero();
        let from_axis = |p: DVec3| {
            let d = p - spin_origin;
            (d - axis * d.dot(axis)).length()
        };
        spec.shape.for_each_face(|point, shape| {
            let lever = match shape {
                FaceShape::Triangle(tri) if turns => from_axis(point)
                    .max(from_axis(point + tri.e1))
                    .max(from_axis(point + tri.e2)),
                _ => 0.0,
            };
            out.push(WallFace {
                point,
                shape,
                velocity,
                spin,
                spin_origin,
                material: spec.material,
                wall: w as u16,
                until: spec.until.unwrap_or(f64::INFINITY),
                turns,
                lever,
            })
        });
    }
    if out.len() > u16::MAX as usize {
        return Err(WallError::TooMany(out.len()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_faces_point_inwards() {
        let spec = WallSpec {
            name: "box".into(),
            shape: WallShape::Box {
                min: DVec3::ZERO,
                max: DVec3::ONE,
            },
            material: 0,
            motion: WallMotion::Fixed,
            until: None,
        };
        let f = faces(&[spec]).unwrap();
        assert_eq!(f.len(), 6);
        let centre = DVec3::splat(0.5);
        for face in &f {
            assert!((face.distance(centre, 0.0) - 0.5).abs() < 1e-15);
        }
    }

    #[test]
    fn translating_plane_moves() {
        let spec = WallSpec {
            name: "piston".into(),
            shape: WallShape::Plane {
                point: DVec3::ZERO,
                normal: DVec3::new(0.0, 0.0, 2.0),
            },
            material: 0,
            motion: WallMotion::Translate {
                velocity: DVec3::new(0.0, 0.0, 1.0),
            },
            until: None,
        };
        let f = faces(&[spec]).unwrap();
        assert_eq!(f[0].distance(DVec3::new(0.0, 0.0, 1.0), 0.5), 0.5);
    }

    #[test]
    fn a_cylinder_face_is_its_inside_and_its_normal_points_to_the_axis() {
        let drum = WallSpec {
            name: "drum".into(),
            shape: WallShape::Cylinder {
                point: DVec3::new(1.0, 0.0, 1.0),
                axis: DVec3::new(0.0, 3.0, 0.0),
                radius: 0.5,
            },
            material: 0,
            motion: WallMotion::Rotate {
                origin: DVec3::new(1.0, 7.0, 1.0),
                axis: DVec3::Y,
                omega: 2.0,
            },
            until: None,
        };
        let f = faces(&[drum]).unwrap();
        assert_eq!(f.len(), 1);
        // 0.1 below the axis, anywhere along it: 0.4 from the wall, normal up.
        let (dist, n) = f[0].contact(DVec3::new(1.0, -4.0, 0.9), 0.0);
        assert!((dist - 0.4).abs() < 1e-15 && (n - DVec3::Z).length() < 1e-15);
        // The surface at the bottom moves along +x at omega × radius (ω along +y).
        let v = f[0].surface_velocity(DVec3::new(1.0, 0.0, 0.5));
        assert!((v - DVec3::new(-1.0, 0.0, 0.0)).length() < 1e-15, "{v}");
        assert!(f[0].moves());
        assert!((f[0].max_surface_speed(DVec3::ZERO, DVec3::splat(2.0)) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn a_turning_mesh_is_met_where_its_triangles_have_turned_to() {
        let blade = WallSpec {
            name: "blade".into(),
            shape: WallShape::Mesh {
                triangles: vec![[
                    DVec3::new(1.0, 0.0, -1.0),
                    DVec3::new(2.0, 0.0, -1.0),
                    DVec3::new(2.0, 0.0, 1.0),
                ]],
            },
            material: 0,
            motion: WallMotion::Rotate {
                origin: DVec3::ZERO,
                axis: DVec3::Z,
                omega: 1.0,
            },
            until: None,
        };
        let f = faces(&[blade]).unwrap();
        assert!(f[0].turns && (f[0].lever - 2.0).abs() < 1e-15);
        // A quarter turn later the triangle lies in the plane x = 0, y from 1 to 2.
        let t = std::f64::consts::FRAC_PI_2;
        let (d, n) = f[0].contact(DVec3::new(0.3, 1.8, -0.5), t);
        assert!(
            (d - 0.3).abs() < 1e-12 && (n - DVec3::X).length() < 1e-12,
            "{d} {n}"
        );
        let (lo, hi) = f[0].bounds(t).unwrap();
        assert!(lo.x.abs() < 1e-12 && hi.x.abs() < 1e-12, "{lo} {hi}");
        assert!(
            (lo.y - 1.0).abs() < 1e-12 && (hi.y - 2.0).abs() < 1e-12,
            "{lo} {hi}"
        );
        // At t = 0 the triangle is in the plane y = 0: 1.8 m away at least.
        assert!(f[0].contact(DVec3::new(0.3, 1.8, -0.5), 0.0).0 > 1.8);
        // Its points move at most ω × lever: 2 m in a second.
        assert!((f[0].travel(1.0) - 2.0).abs() < 1e-15);
    }

    #[test]
    fn only_rotations_that_keep_the_geometry_are_taken() {
        let spec = |shape, origin: DVec3, axis: DVec3| WallSpec {
            name: "w".into(),
            shape,
            material: 0,
            motion: WallMotion::Rotate {
                origin,
                axis: axis.normalize(),
                omega: 1.0,
            },
            until: None,
        };
        let plane = WallShape::Plane {
            point: DVec3::ZERO,
            normal: DVec3::Z,
        };
        let cylinder = WallShape::Cylinder {
            point: DVec3::ZERO,
            axis: DVec3::X,
            radius: 1.0,
        };
        let cube = WallShape::Box {
            min: DVec3::ZERO,
            max: DVec3::ONE,
        };
        // A turntable about any vertical axis; a drum about its own axis, from any point on it.
        assert!(faces(&[spec(plane.clone(), DVec3::new(3.0, 2.0, 0.0), DVec3::Z)]).is_ok());
        assert!(faces(&[spec(cylinder.clone(), DVec3::new(5.0, 0.0, 0.0), DVec3::X)]).is_ok());
        // Tilted, off the axis, or a box: the geometry would move.
        assert!(faces(&[spec(plane, DVec3::ZERO, DVec3::new(0.0, 0.1, 1.0))]).is_err());
        assert!(faces(&[spec(cylinder.clone(), DVec3::new(0.0, 0.1, 0.0), DVec3::X)]).is_err());
        assert!(faces(&[spec(cylinder, DVec3::ZERO, DVec3::Y)]).is_err());
        assert!(faces(&[spec(cube, DVec3::splat(0.5), DVec3::Z)]).is_err());
    }
}

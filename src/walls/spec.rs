//! Plain-data description of the walls of a scene.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Prescribed motion of a wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum WallMotion {
    /// The wall does not move.
    #[default]
    Fixed,
    /// Constant translation velocity (m/s).
    Translate {
        /// Velocity, m/s.
        velocity: DVec3,
    },
    /// Rotation at constant angular velocity about an axis through `origin`.
    Rotate {
        /// A point on the axis (m).
        origin: DVec3,
        /// Unit axis direction.
        axis: DVec3,
        /// Angular speed about `axis`, rad/s (right-hand rule).
        omega: f64,
    },
}

/// The shape of one wall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WallShape {
    /// Infinite plane through `point` with unit `normal` pointing into the region where the
    /// particles live; a particle touches it from the side the normal points to.
    Plane {
        /// A point on the plane (m).
        point: DVec3,
        /// Unit normal towards the particles.
        normal: DVec3,
    },
    /// Axis-aligned box with the particles inside: six inward-facing planes, clipped to the
    /// box faces.
    Box {
        /// Lower corner (m).
        min: DVec3,
        /// Upper corner (m).
        max: DVec3,
    },
    /// Infinite circular cylinder with the particles inside (a drum: close it with planes).
    Cylinder {
        /// A point on its axis (m).
        point: DVec3,
        /// Unit axis direction.
        axis: DVec3,
        /// Inner radius (m).
        radius: f64,
    },
    /// A band of a circular cone, a thin sheet: the points at axial distance `from` to `to`
    /// from the apex along `axis` — a hopper whose outlet, of radius
    /// `from · tan(half_angle)`, is open (its rims are walls too).
    Cone {
        /// The apex (m).
        apex: DVec3,
        /// Unit axis direction, from the apex into the cone.
        axis: DVec3,
        /// Angle between the axis and the surface (rad), in (0, π/2).
        half_angle: f64,
        /// Where the band starts along the axis, from the apex (m; 0 ≤ from < to).
        from: f64,
        /// Where it ends (m).
        to: f64,
    },
    /// A triangle mesh (an STL file), each triangle a thin sheet that keeps spheres off
    /// both its sides, its edges and corners included.
    Mesh {
        /// Each triangle's corners (m), none degenerate.
        triangles: Vec<[DVec3; 3]>,
    },
}

impl WallShape {
    /// The shape's name in scene files (`type = "…"`).
    pub fn kind(&self) -> &'static str {
        match self {
            WallShape::Plane { .. } => "plane",
            WallShape::Box { .. } => "box",
            WallShape::Cylinder { .. } => "cylinder",
            WallShape::Cone { .. } => "cone",
            WallShape::Mesh { .. } => "mesh",
        }
    }

    /// Whether turning about the axis through `origin` along the direction `axis` maps
    /// this shape onto itself, so that the wall's surface moves but its geometry stays: a
    /// cylinder or a cone about its own axis, a plane about its normal (a mesh, never).
    /// Directions and positions are compared to within 1e-9 (relative; of the radius for a
    /// cylinder's axis).
    pub fn turns_onto_itself(&self, origin: DVec3, axis: DVec3) -> bool {
        const TOL: f64 = 1e-9;
        match *self {
            WallShape::Plane { normal, .. } => {
                normal.normalize().cross(axis.normalize()).length() <= TOL
            }
            WallShape::Cylinder {
                point,
                axis: own,
                radius,
            } => {
                let (own, axis) = (own.normalize(), axis.normalize());
                let off = origin - point;
                let off_axis = (off - own * off.dot(own)).length();
                own.cross(axis).length() <= TOL && off_axis <= TOL * radius
            }
            WallShape::Cone {
                apex, axis: own, ..
            } => {
                let (own, axis) = (own.normalize(), axis.normalize());
                let off = origin - apex;
                let scale = off.length().max(f64::MIN_POSITIVE);
                own.cross(axis).length() <= TOL
                    && (off - own * off.dot(own)).length() <= TOL * scale
            }
            WallShape::Box { .. } | WallShape::Mesh { .. } => false,
        }
    }
}

/// One wall of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WallSpec {
    /// Name given in the scene (or `wall<N>`), used in messages.
    pub name: String,
    /// Geometry.
    pub shape: WallShape,
    /// Index of its material in the scene's material list.
    pub material: u16,
    /// Prescribed motion.
    pub motion: WallMotion,
    /// The time (s) the wall is removed at, if it is (a hopper's gate): it acts on the
    /// steps that start before it, none after.
    pub until: Option<f64>,
}

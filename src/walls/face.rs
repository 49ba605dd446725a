//! Wall faces: the flat pieces the contact kernel sees. A plane is one face; an
//! axis-aligned box is six inward-facing faces. Each face has its own index, so a particle in
//! a box corner keeps one contact history per face it touches and nothing is counted twice.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::{WallMotion, WallShape, WallSpec};

/// A flat wall face: the half-space boundary `{(x − point(t))·normal = 0}`, particles on the
/// side the normal points to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallFace {
    /// A point on the face at t = 0 (m).
    pub point: DVec3,
    /// Unit normal towards the particles.
    pub normal: DVec3,
    /// Translation velocity (m/s); zero for fixed faces.
    pub velocity: DVec3,
    /// Material index.
    pub material: u16,
    /// Index of the wall (in the scene's list) this face belongs to.
    pub wall: u16,
}

/// Why a wall cannot be turned into faces.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WallError {
    /// The motion is not supported for this shape yet.
    #[error("wall '{name}': {what} is not supported yet")]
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
        (x - (self.point + self.velocity * t)).dot(self.normal)
    }
}

/// Expands the scene's walls into faces.
pub fn faces(walls: &[WallSpec]) -> Result<Vec<WallFace>, WallError> {
    let mut out = Vec::new();
    for (w, spec) in walls.iter().enumerate() {
        let velocity = match spec.motion {
            WallMotion::Fixed => DVec3::ZERO,
            WallMotion::Translate { velocity } => velocity,
            WallMotion::Rotate { .. } => {
                return Err(WallError::Unsupported {
                    name: spec.name.clone(),
                    what: "rotation of a plane or box".into(),
                })
            }
        };
        let wall = w as u16;
        match spec.shape {
            WallShape::Plane { point, normal } => out.push(WallFace {
                point,
                normal: normal.normalize(),
                velocity,
                material: spec.material,
                wall,
            }),
            WallShape::Box { min, max } => {
                for axis in 0..3 {
                    let mut n = DVec3::ZERO;
                    n[axis] = 1.0;
                    out.push(WallFace {
                        point: min,
                        normal: n,
                        velocity,
                        material: spec.material,
                        wall,
                    });
                    out.push(WallFace {
                        point: max,
                        normal: -n,
                        velocity,
                        material: spec.material,
                        wall,
                    });
                }
            }
        }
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
        };
        let f = faces(&[spec]).unwrap();
        assert_eq!(f[0].distance(DVec3::new(0.0, 0.0, 1.0), 0.5), 0.5);
    }
}

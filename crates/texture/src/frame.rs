//! The texture frame: where a pattern sits relative to the part.

use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_range};

/// Placement of a texture in space. The pattern is evaluated at the point's coordinates in the
/// frame: `q = Rᵀ · (p − origin)` with `R = rot(X, α) · rot(Y, β) · rot(Z, γ)`, the rotation that
/// carries the frame's axes onto world axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    /// Origin of the frame in world coordinates (mm). Default `[0, 0, 0]`.
    #[serde(default)]
    #[schemars(inner(range(min = -1000000, max = 1000000)))]
    pub origin: [f64; 3],
    /// Rotation `[α, β, γ]` in degrees about X, Y and Z, composed as
    /// `rot(X, α) · rot(Y, β) · rot(Z, γ)`. Default `[0, 0, 0]`.
    #[serde(default)]
    #[schemars(inner(range(min = -360, max = 360)))]
    pub rotation: [f64; 3],
}

impl Validate for Frame {
    fn validate(&self) -> Result<(), InvalidParam> {
        for a in 0..3 {
            check_range(&format!("origin[{a}]"), self.origin[a], -1e6, 1e6, "mm")?;
            check_range(
                &format!("rotation[{a}]"),
                self.rotation[a],
                -360.0,
                360.0,
                "degrees",
            )?;
        }
        Ok(())
    }
}

/// `rot(X, α) · rot(Y, β) · rot(Z, γ)` for angles in degrees.
pub fn rotation_xyz(deg: [f64; 3]) -> DMat3 {
    DMat3::from_rotation_x(deg[0].to_radians())
        * DMat3::from_rotation_y(deg[1].to_radians())
        * DMat3::from_rotation_z(deg[2].to_radians())
}

/// A frame compiled for evaluation.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrameXform {
    origin: DVec3,
    inverse: DMat3,
    identity: bool,
}

impl FrameXform {
    pub fn new(frame: Option<&Frame>) -> Self {
        match frame {
            None => FrameXform {
                origin: DVec3::ZERO,
                inverse: DMat3::IDENTITY,
                identity: true,
            },
            Some(f) => FrameXform {
                origin: DVec3::from(f.origin),
                inverse: rotation_xyz(f.rotation).transpose(),
                identity: f.origin == [0.0; 3] && f.rotation == [0.0; 3],
            },
        }
    }

    /// World point → frame coordinates.
    #[inline]
    pub fn apply(&self, p: DVec3) -> DVec3 {
        if self.identity {
            p
        } else {
            self.inverse * (p - self.origin)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_maps_its_axes_to_unit_vectors() {
        let f = Frame {
            origin: [1.0, 2.0, 3.0],
            rotation: [0.0, 0.0, 90.0],
        };
        let x = FrameXform::new(Some(&f));
        // Frame X axis = world +Y after a 90° turn about Z.
        let q = x.apply(DVec3::new(1.0, 3.0, 3.0));
        assert!((q - DVec3::X).length() < 1e-12, "{q}");
        assert_eq!(FrameXform::new(None).apply(DVec3::ONE), DVec3::ONE);
    }

    #[test]
    fn composition_order_is_x_then_y_then_z_matrices() {
        // rot(X,90)·rot(Y,90) applied to Z: rot(Y,90)·Z = X; rot(X,90)·X = X.
        let r = rotation_xyz([90.0, 90.0, 0.0]);
        assert!((r * DVec3::Z - DVec3::X).length() < 1e-12);
    }
}

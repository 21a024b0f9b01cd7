//! `rotate`: turn the part about the coordinate axes.
//!
//! Order: about the fixed X axis first, then the fixed Y axis, then the fixed Z axis (extrinsic
//! X-Y-Z), so `p' = Rz·Ry·Rx·(p − c) + c` with `c` the pivot. Positive angles turn
//! counter-clockwise when looking from the positive end of the axis towards the origin
//! (right-hand rule). Multiples of 90° use exact sines and cosines, so a quarter turn about the
//! origin maps every `f32` coordinate onto one without rounding noise; about the centre the
//! turned coordinate (`c_x + c_y − y` for a quarter turn about Z, exact in `f64`) is rounded to
//! `f32`, which moves a vertex by up to half an ulp where it is not an `f32` (audit18).

use glam::{DMat3, DVec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_range};
use solidtex_mesh::{Mesh, Progress};

use super::{Pivot, bbox_size, map_box, map_positions};
use crate::estimate::MeshEstimate;
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

/// Parameters of the `rotate` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RotateParams {
    /// Angles `[x, y, z]` in degrees, each within ±360, applied about the fixed X axis first,
    /// then Y, then Z (right-hand rule). Required.
    #[schemars(inner(range(min = -360, max = 360)))]
    pub degrees: [f64; 3],
    /// Fixed point of the rotation: `"origin"` (default) or `"center"` (of the bounding box).
    #[serde(default)]
    pub pivot: Pivot,
}

/// What `rotate` did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RotateReport {
    /// Bounding-box size after the rotation, mm.
    pub size: [f64; 3],
}

impl Validate for RotateParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        for (a, &v) in self.degrees.iter().enumerate() {
            check_range(&format!("degrees[{a}]"), v, -360.0, 360.0, "degrees")?;
        }
        Ok(())
    }
}

impl RotateParams {
    /// The rotation matrix `Rz·Ry·Rx`.
    pub fn matrix(&self) -> DMat3 {
        let [x, y, z] = self.degrees.map(sin_cos_degrees);
        let rx = DMat3::from_cols(
            DVec3::X,
            DVec3::new(0.0, x.1, x.0),
            DVec3::new(0.0, -x.0, x.1),
        );
        let ry = DMat3::from_cols(
            DVec3::new(y.1, 0.0, -y.0),
            DVec3::Y,
            DVec3::new(y.0, 0.0, y.1),
        );
        let rz = DMat3::from_cols(
            DVec3::new(z.1, z.0, 0.0),
            DVec3::new(-z.0, z.1, 0.0),
            DVec3::Z,
        );
        rz * ry * rx
    }
}

/// `(sin, cos)` of an angle in degrees, exact at multiples of 90°.
fn sin_cos_degrees(deg: f64) -> (f64, f64) {
    if deg % 90.0 == 0.0 {
        match (deg / 90.0).rem_euclid(4.0) as u8 {
            0 => (0.0, 1.0),
            1 => (1.0, 0.0),
            2 => (0.0, -1.0),
            _ => (-1.0, 0.0),
        }
    } else {
        deg.to_radians().sin_cos()
    }
}

/// Rotates `mesh` about the pivot. A rotation keeps orientation, so triangles are unchanged.
pub fn rotate(mesh: &mut Mesh, params: &RotateParams) -> RotateReport {
    let (c, r) = (params.pivot.point(mesh), params.matrix());
    map_positions(mesh, |p| c + r * (p - c));
    RotateReport {
        size: bbox_size(mesh),
    }
}

impl StageOp for RotateParams {
    fn role(&self) -> StageRole {
        StageRole::Placement
    }

    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        let c = match self.pivot {
            Pivot::Origin => DVec3::ZERO,
            Pivot::Center => {
                (DVec3::from_array(before.bbox_min) + DVec3::from_array(before.bbox_max)) * 0.5
            }
        };
        let r = self.matrix();
        let (bbox_min, bbox_max) = map_box(before.bbox_min, before.bbox_max, |p| c + r * (p - c));
        MeshEstimate {
            bbox_min,
            bbox_max,
            ..*before
        }
    }

    fn run(&self, mut mesh: Mesh, _progress: &dyn Progress) -> Result<StageOutput, StageError> {
        let report = rotate(&mut mesh, self);
        Ok(StageOutput::new(mesh, &report))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::Vec3;

    fn rot(degrees: [f64; 3]) -> RotateParams {
        RotateParams {
            degrees,
            pivot: Pivot::Origin,
        }
    }

    #[test]
    fn quarter_turns_are_exact_and_follow_the_right_hand_rule() {
        let mut m = Mesh::new(vec![Vec3::new(1.0, 2.0, 3.0)], vec![]);
        rotate(&mut m, &rot([0.0, 0.0, 90.0]));
        assert_eq!(m.positions[0], Vec3::new(-2.0, 1.0, 3.0));
        rotate(&mut m, &rot([90.0, 0.0, 0.0]));
        assert_eq!(m.positions[0], Vec3::new(-2.0, -3.0, 1.0));
        rotate(&mut m, &rot([0.0, 90.0, 0.0]));
        assert_eq!(m.positions[0], Vec3::new(1.0, -3.0, 2.0));
    }

    /// Exact about the origin for any `f32` coordinates; about the centre of a 20 mm box the
    /// quarter turn gives `20 − y`, rounded once to `f32` (what the docs say).
    #[test]
    fn quarter_turns_round_only_about_the_centre() {
        let odd = Vec3::new(0.1, 0.3, 7.77);
        let points = vec![Vec3::ZERO, Vec3::splat(20.0), odd];
        let mut m = Mesh::new(points.clone(), vec![]);
        rotate(&mut m, &rot([0.0, 0.0, 90.0]));
        assert_eq!(m.positions[2], Vec3::new(-odd.y, odd.x, odd.z));
        let mut m = Mesh::new(points, vec![]);
        rotate(
            &mut m,
            &RotateParams {
                degrees: [0.0, 0.0, 90.0],
                pivot: Pivot::Center,
            },
        );
        let exact_x = 20.0 - odd.y as f64;
        let got = m.positions[2];
        assert_eq!(got.x, exact_x as f32);
        assert_ne!(got.x as f64, exact_x, "20 - 0.3f32 is not an f32");
        assert!((got.x as f64 - exact_x).abs() <= 0.5 * f32::EPSILON as f64 * 16.0);
        assert_eq!((got.y, got.z), (odd.x, odd.z));
    }

    #[test]
    fn x_is_applied_before_z() {
        // X then Z: (0,1,0) -x90-> (0,0,1) -z90-> (0,0,1). Z then X would give (-1,0,0)->(-1,0,0)…
        let r = rot([90.0, 0.0, 90.0]).matrix();
        assert!((r * DVec3::Y - DVec3::Z).length() < 1e-15);
        assert!((r * DVec3::X - DVec3::Y).length() < 1e-15);
    }

    #[test]
    fn rotation_keeps_area_volume_and_centre_pivot() {
        let base = solidtex_mesh::primitives::box_mesh(Vec3::ONE, Vec3::new(3.0, 5.0, 9.0), 3);
        let mut m = base.clone();
        rotate(
            &mut m,
            &RotateParams {
                degrees: [17.0, -33.0, 71.0],
                pivot: Pivot::Center,
            },
        );
        assert!((m.area() - base.area()).abs() < 1e-4);
        assert!((m.signed_volume() - base.signed_volume()).abs() < 1e-4);
        let r = RotateParams {
            degrees: [17.0, -33.0, 71.0],
            pivot: Pivot::Center,
        }
        .matrix();
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert!((r.transpose() * r - DMat3::IDENTITY).abs_diff_eq(DMat3::ZERO, 1e-12));
        let e = rot([0.0, 400.0, 0.0]).validate().unwrap_err();
        assert_eq!(e.field, "degrees[1]");
    }
}

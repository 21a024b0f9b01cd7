//! `scale`: resize the part by a factor or to a target size.

use glam::DVec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_positive};
use solidtex_mesh::{Mesh, Progress};

use super::{Pivot, bbox_size, map_box, map_positions, positive_items};
use crate::estimate::MeshEstimate;
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

/// Largest accepted scale factor.
pub const MAX_FACTOR: f64 = 1000.0;
/// Largest accepted target size, mm.
pub const MAX_SIZE_MM: f64 = 10_000.0;

/// Parameters of the `scale` stage. Give exactly one of `factor`, `size` and `longest_side`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(transform = exactly_one_target)]
pub struct ScaleParams {
    /// Uniform scale factor, dimensionless, greater than 0 and at most 1000 (e.g. 25.4 turns a
    /// model drawn in inches into millimetres).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("exclusiveMinimum" = 0), range(max = MAX_FACTOR))]
    pub factor: Option<f64>,
    /// Target bounding-box size `[x, y, z]`, mm, each greater than 0 and at most 10 000. Each axis
    /// is scaled on its own, so a part whose proportions differ is stretched.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(inner(range(max = MAX_SIZE_MM)), transform = positive_items)]
    pub size: Option<[f64; 3]>,
    /// Target length of the longest bounding-box side, mm, greater than 0 and at most 10 000;
    /// uniform scaling.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(extend("exclusiveMinimum" = 0), range(max = MAX_SIZE_MM))]
    pub longest_side: Option<f64>,
    /// Fixed point of the scaling: `"origin"` (default) or `"center"` (of the bounding box).
    #[serde(default)]
    pub pivot: Pivot,
}

/// The targets of [`ScaleParams`], of which [`Validate`] wants exactly one.
const TARGETS: [&str; 3] = ["factor", "size", "longest_side"];

/// The "exactly one target" rule in the schema (audit18: the schema accepted none or two, the
/// parser refused them): one `oneOf` branch per target, each requiring it with a value other
/// than `null`, since serde reads `"factor": null` as no factor.
fn exactly_one_target(schema: &mut schemars::Schema) {
    let branches = TARGETS
        .iter()
        .map(|t| {
            serde_json::json!({
                "required": [t],
                "properties": {*t: {"not": {"type": "null"}}}
            })
        })
        .collect();
    schema.insert("oneOf".into(), serde_json::Value::Array(branches));
}

/// What `scale` did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScaleReport {
    /// Factor applied along x, y and z.
    pub factors: [f64; 3],
    /// Bounding-box size after scaling, mm.
    pub size: [f64; 3],
}

/// Why a mesh cannot be scaled as asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScaleError {
    /// A target size was asked for an axis along which the mesh is flat (or the mesh is empty).
    #[error("cannot scale to a target size: the mesh has no extent along {axis}")]
    NoExtent {
        /// `x`, `y` or `z`.
        axis: char,
    },
}

impl Validate for ScaleParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        let given = [
            self.factor.is_some(),
            self.size.is_some(),
            self.longest_side.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() != 1 {
            return Err(InvalidParam::new(
                "",
                "give exactly one of `factor`, `size` and `longest_side`",
            ));
        }
        if let Some(f) = self.factor {
            check_positive("factor", f, MAX_FACTOR, "")?;
        }
        if let Some(s) = self.size {
            for (a, &v) in s.iter().enumerate() {
                check_positive(&format!("size[{a}]"), v, MAX_SIZE_MM, "mm")?;
            }
        }
        if let Some(l) = self.longest_side {
            check_positive("longest_side", l, MAX_SIZE_MM, "mm")?;
        }
        Ok(())
    }
}

impl ScaleParams {
    /// The per-axis factors for a mesh whose bounding box has size `size`.
    pub fn factors_for(&self, size: [f64; 3]) -> Result<[f64; 3], ScaleError> {
        const AXES: [char; 3] = ['x', 'y', 'z'];
        if let Some(f) = self.factor {
            return Ok([f; 3]);
        }
        if let Some(target) = self.size {
            let mut f = [0.0; 3];
            for a in 0..3 {
                if size[a] <= 0.0 {
                    return Err(ScaleError::NoExtent { axis: AXES[a] });
                }
                f[a] = target[a] / size[a];
            }
            return Ok(f);
        }
        let longest = size.iter().copied().fold(0.0, f64::max);
        if longest <= 0.0 {
            return Err(ScaleError::NoExtent { axis: 'x' });
        }
        Ok([self.longest_side.unwrap_or(longest) / longest; 3])
    }
}

/// Scales `mesh` about the pivot.
pub fn scale(mesh: &mut Mesh, params: &ScaleParams) -> Result<ScaleReport, ScaleError> {
    let factors = params.factors_for(bbox_size(mesh))?;
    let (c, f) = (params.pivot.point(mesh), DVec3::from_array(factors));
    map_positions(mesh, |p| c + (p - c) * f);
    Ok(ScaleReport {
        factors,
        size: bbox_size(mesh),
    })
}

impl StageOp for ScaleParams {
    fn role(&self) -> StageRole {
        StageRole::Placement
    }

    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        let Ok(f) = self.factors_for(before.size()) else {
            return *before;
        };
        let c = match self.pivot {
            Pivot::Origin => DVec3::ZERO,
            Pivot::Center => {
                (DVec3::from_array(before.bbox_min) + DVec3::from_array(before.bbox_max)) * 0.5
            }
        };
        let fv = DVec3::from_array(f);
        let (bbox_min, bbox_max) = map_box(before.bbox_min, before.bbox_max, |p| c + (p - c) * fv);
        // Area scales by the product of two factors; the largest pair bounds it from above.
        let area_factor = (f[0] * f[1]).max(f[1] * f[2]).max(f[0] * f[2]);
        let max_f = f.iter().copied().fold(0.0, f64::max);
        // Unequal factors keep flat faces flat but change the angles between them, so a crease
        // may fall under a remesh's feature angle: not known any more.
        let uniform = f.iter().all(|&x| x == f[0]);
        MeshEstimate {
            area_mm2: before.area_mm2 * area_factor,
            edge_length: before.edge_length * max_f,
            bbox_min,
            bbox_max,
            planar_crease_deg: before.planar_crease_deg.filter(|_| uniform),
            sizes: before
                .sizes
                .filter(|_| uniform)
                .map(|s| s.map(|x| x * f[0].abs())),
            ..*before
        }
    }

    fn run(&self, mut mesh: Mesh, _progress: &dyn Progress) -> Result<StageOutput, StageError> {
        let report = scale(&mut mesh, self).map_err(|e| StageError::Failed(e.into()))?;
        Ok(StageOutput::new(mesh, &report))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::Vec3;

    fn params(factor: Option<f64>, size: Option<[f64; 3]>, longest: Option<f64>) -> ScaleParams {
        ScaleParams {
            factor,
            size,
            longest_side: longest,
            pivot: Pivot::Origin,
        }
    }

    #[test]
    fn factor_scales_area_and_volume() {
        let mut m = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0), 2);
        let r = scale(&mut m, &params(Some(2.0), None, None)).unwrap();
        assert_eq!(r.factors, [2.0; 3]);
        assert!((m.area() - 4.0 * 22.0).abs() < 1e-9);
        assert!((m.signed_volume() - 8.0 * 6.0).abs() < 1e-9);
    }

    #[test]
    fn size_and_longest_side_reach_their_targets() {
        let base = solidtex_mesh::primitives::box_mesh(Vec3::ONE, Vec3::new(3.0, 5.0, 9.0), 2);
        let mut m = base.clone();
        let r = scale(&mut m, &params(None, Some([10.0, 10.0, 4.0]), None)).unwrap();
        assert_eq!(r.size, [10.0, 10.0, 4.0]);
        let mut m = base.clone();
        let r = scale(
            &mut m,
            &ScaleParams {
                pivot: Pivot::Center,
                ..params(None, None, Some(16.0))
            },
        )
        .unwrap();
        assert_eq!(r.factors, [2.0; 3]);
        assert_eq!(r.size, [4.0, 8.0, 16.0]);
        // The centre stays where it was.
        assert_eq!(m.bounding_box().center(), base.bounding_box().center());
    }

    #[test]
    fn validation_wants_exactly_one_positive_target() {
        assert!(params(None, None, None).validate().is_err());
        assert!(params(Some(1.0), None, Some(2.0)).validate().is_err());
        assert_eq!(
            params(Some(-1.0), None, None).validate().unwrap_err().field,
            "factor"
        );
        assert_eq!(
            params(None, Some([1.0, 0.0, 1.0]), None)
                .validate()
                .unwrap_err()
                .field,
            "size[1]"
        );
        assert!(params(Some(25.4), None, None).validate().is_ok());
    }

    #[test]
    fn flat_mesh_cannot_be_scaled_to_a_size() {
        let mut plate = solidtex_mesh::primitives::grid_plate(10.0, 2);
        let e = scale(&mut plate, &params(None, Some([1.0; 3]), None)).unwrap_err();
        assert_eq!(e, ScaleError::NoExtent { axis: 'z' });
    }
}

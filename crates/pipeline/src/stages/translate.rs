//! `translate`: move the part by a fixed offset.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_range};
use solidtex_mesh::{Mesh, Progress};

use super::map_positions;
use crate::estimate::MeshEstimate;
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

/// Largest accepted coordinate offset, mm (100 m: beyond any printer).
pub const MAX_OFFSET_MM: f64 = 100_000.0;

/// Parameters of the `translate` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TranslateParams {
    /// Offset `[x, y, z]` added to every vertex, mm. Required. Each component within ±100 000 mm.
    #[schemars(inner(range(min = -MAX_OFFSET_MM, max = MAX_OFFSET_MM)))]
    pub offset: [f64; 3],
}

/// What `translate` did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TranslateReport {
    /// The offset applied, mm.
    pub offset: [f64; 3],
}

impl Validate for TranslateParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        for (a, &v) in self.offset.iter().enumerate() {
            check_range(
                &format!("offset[{a}]"),
                v,
                -MAX_OFFSET_MM,
                MAX_OFFSET_MM,
                "mm",
            )?;
        }
        Ok(())
    }
}

/// Adds `params.offset` to every vertex.
pub fn translate(mesh: &mut Mesh, params: &TranslateParams) -> TranslateReport {
    let d = glam::DVec3::from_array(params.offset);
    map_positions(mesh, |p| p + d);
    TranslateReport {
        offset: params.offset,
    }
}

impl StageOp for TranslateParams {
    fn role(&self) -> StageRole {
        StageRole::Placement
    }

    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        let shift = |b: [f64; 3]| std::array::from_fn(|a| b[a] + self.offset[a]);
        MeshEstimate {
            bbox_min: shift(before.bbox_min),
            bbox_max: shift(before.bbox_max),
            ..*before
        }
    }

    fn run(&self, mut mesh: Mesh, _progress: &dyn Progress) -> Result<StageOutput, StageError> {
        let report = translate(&mut mesh, self);
        Ok(StageOutput::new(mesh, &report))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::Vec3;

    #[test]
    fn moves_every_vertex_and_rejects_huge_offsets() {
        let mut m = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::ONE, 2);
        let before = m.clone();
        translate(
            &mut m,
            &TranslateParams {
                offset: [1.0, -2.0, 0.5],
            },
        );
        for (p, q) in before.positions.iter().zip(&m.positions) {
            assert_eq!(*q - *p, Vec3::new(1.0, -2.0, 0.5));
        }
        assert_eq!(m.triangles, before.triangles);
        let e = TranslateParams {
            offset: [0.0, 1e6, 0.0],
        }
        .validate()
        .unwrap_err();
        assert_eq!(e.field, "offset[1]");
    }
}

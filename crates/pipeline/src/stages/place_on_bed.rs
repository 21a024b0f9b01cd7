//! `place_on_bed`: put the part's lowest point on the bed plane `z = 0`, centred in x and y.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use solidtex_mesh::params::{InvalidParam, Validate, check_range};
use solidtex_mesh::{Mesh, Progress};

use super::map_positions;
use super::translate::MAX_OFFSET_MM;
use crate::estimate::MeshEstimate;
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

/// Parameters of the `place_on_bed` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PlaceOnBedParams {
    /// Whether to centre the bounding box in x and y on `bed_center` (default true). When false,
    /// only z moves.
    #[serde(default = "default_true")]
    pub center: bool,
    /// Point `[x, y]` of the bed the part is centred on, mm (default `[0, 0]`; each within
    /// ±100 000 mm).
    #[serde(default)]
    #[schemars(inner(range(min = -MAX_OFFSET_MM, max = MAX_OFFSET_MM)))]
    pub bed_center: [f64; 2],
}

fn default_true() -> bool {
    true
}

impl Default for PlaceOnBedParams {
    fn default() -> Self {
        PlaceOnBedParams {
            center: true,
            bed_center: [0.0; 2],
        }
    }
}

/// What `place_on_bed` did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlaceOnBedReport {
    /// The offset applied, mm.
    pub offset: [f64; 3],
}

impl Validate for PlaceOnBedParams {
    fn validate(&self) -> Result<(), InvalidParam> {
        for (a, &v) in self.bed_center.iter().enumerate() {
            check_range(
                &format!("bed_center[{a}]"),
                v,
                -MAX_OFFSET_MM,
                MAX_OFFSET_MM,
                "mm",
            )?;
        }
        Ok(())
    }
}

impl PlaceOnBedParams {
    /// The offset that places a box `[min, max]` on the bed.
    pub fn offset_for(&self, min: [f64; 3], max: [f64; 3]) -> [f64; 3] {
        let centre = |a: usize| {
            if self.center {
                self.bed_center[a] - 0.5 * (min[a] + max[a])
            } else {
                0.0
            }
        };
        // `0.0 - z` rather than `-z`: a part already on the bed gets +0, not -0.
        [centre(0), centre(1), 0.0 - min[2]]
    }
}

/// Moves `mesh` so that its minimum z is exactly 0 (and centres it, see
/// [`PlaceOnBedParams::center`]). An empty mesh is left as it is.
pub fn place_on_bed(mesh: &mut Mesh, params: &PlaceOnBedParams) -> PlaceOnBedReport {
    let bb = mesh.bounding_box();
    if bb.is_empty() {
        return PlaceOnBedReport { offset: [0.0; 3] };
    }
    let offset = params.offset_for(bb.min.as_dvec3().to_array(), bb.max.as_dvec3().to_array());
    let d = glam::DVec3::from_array(offset);
    // The lowest vertex gets `min_z - min_z`, exactly 0 in f64, exactly 0 in f32.
    map_positions(mesh, |p| p + d);
    PlaceOnBedReport { offset }
}

impl StageOp for PlaceOnBedParams {
    fn role(&self) -> StageRole {
        StageRole::Placement
    }

    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        let d = self.offset_for(before.bbox_min, before.bbox_max);
        let shift = |b: [f64; 3]| std::array::from_fn(|a| b[a] + d[a]);
        MeshEstimate {
            bbox_min: shift(before.bbox_min),
            bbox_max: shift(before.bbox_max),
            ..*before
        }
    }

    fn run(&self, mut mesh: Mesh, _progress: &dyn Progress) -> Result<StageOutput, StageError> {
        let report = place_on_bed(&mut mesh, self);
        Ok(StageOutput::new(mesh, &report))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::Vec3;

    #[test]
    fn lowest_point_lands_on_zero_and_box_is_centred() {
        let mut m = solidtex_mesh::primitives::uv_sphere(Vec3::new(13.3, -7.1, 42.7), 5.0, 17, 9);
        place_on_bed(&mut m, &PlaceOnBedParams::default());
        let bb = m.bounding_box();
        assert_eq!(bb.min.z, 0.0);
        assert!(
            bb.center().x.abs() < 1e-5 && bb.center().y.abs() < 1e-5,
            "{bb:?}"
        );
        let mut m = solidtex_mesh::primitives::box_mesh(Vec3::splat(2.0), Vec3::splat(4.0), 1);
        let r = place_on_bed(
            &mut m,
            &PlaceOnBedParams {
                center: false,
                bed_center: [0.0; 2],
            },
        );
        assert_eq!(r.offset, [0.0, 0.0, -2.0]);
        assert_eq!(m.bounding_box().min, Vec3::new(2.0, 2.0, 0.0));
    }
}

//! `decimate`: glue to [`solidtex_decimate::decimate`].

use solidtex_mesh::{Mesh, Progress};

use crate::estimate::MeshEstimate;
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

pub use solidtex_decimate::DecimateParams;

/// Working memory of the decimator per input triangle: quadrics, edge heap, BVH of the input,
/// error samples. Calibrated: decimating the cube remeshed at 0.1 mm (530 k triangles) peaked at
/// 247 MB resident (release build), ≈ 465 B per triangle in all.
const DECIMATE_BYTES_PER_TRIANGLE: f64 = 430.0;

impl StageOp for DecimateParams {
    fn role(&self) -> StageRole {
        StageRole::Decimate
    }

    /// How far the tolerance lets the mesh shrink is not known in advance: the estimate is the
    /// input's count (an upper bound, the safe side for the budget).
    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        MeshEstimate {
            // Collapses within the tolerance need not keep a face's vertices on its plane.
            planar_crease_deg: None,
            ..before.with_triangles(before.triangles, DECIMATE_BYTES_PER_TRIANGLE)
        }
    }

    fn run(&self, mesh: Mesh, progress: &dyn Progress) -> Result<StageOutput, StageError> {
        let (out, report) = solidtex_decimate::decimate(&mesh, self, progress)
            .map_err(|e| StageError::Failed(e.into()))?;
        Ok(StageOutput::new(out, &report))
    }
}

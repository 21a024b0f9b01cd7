//! `remesh`: glue to [`solidtex_remesh::remesh`].

use solidtex_mesh::{Mesh, Progress};

use crate::estimate::{MeshEstimate, triangles_for_edge_length};
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

pub use solidtex_remesh::RemeshParams;

/// Working memory of the remesher per output triangle. Calibrated: remesh + check of the 20 mm
/// cube at 0.1 mm (530 k triangles) peaked at 222 MB resident (release build), ≈ 420 B per
/// triangle in all, of which 36 B are the two meshes.
const REMESH_BYTES_PER_TRIANGLE: f64 = 350.0;

impl StageOp for RemeshParams {
    fn role(&self) -> StageRole {
        StageRole::Remesh
    }

    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        let l = self.edge_length as f64;
        let triangles = triangles_for_edge_length(before.area_mm2, l);
        MeshEstimate {
            edge_length: l,
            ..before.with_triangles(triangles, REMESH_BYTES_PER_TRIANGLE)
        }
    }

    fn triangle_limit(&self) -> Option<u64> {
        self.max_triangles
    }

    fn run(&self, mesh: Mesh, progress: &dyn Progress) -> Result<StageOutput, StageError> {
        let (out, report) = solidtex_remesh::remesh(&mesh, self, progress)
            .map_err(|e| StageError::Failed(e.into()))?;
        Ok(StageOutput::new(out, &report))
    }
}

//! `repair`: glue to [`solidtex_repair::repair`].

use solidtex_mesh::{Mesh, Progress};

use crate::estimate::MeshEstimate;
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

pub use solidtex_repair::RepairParams;

/// Working memory of the repair per triangle: edge table, fans, BVH (a generous figure).
const REPAIR_BYTES_PER_TRIANGLE: f64 = 150.0;

impl StageOp for RepairParams {
    fn role(&self) -> StageRole {
        StageRole::Repair
    }

    /// Repairs remove a few triangles and fill small holes: the count stays about the same.
    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        before.with_triangles(before.triangles, REPAIR_BYTES_PER_TRIANGLE)
    }

    fn run(&self, mesh: Mesh, progress: &dyn Progress) -> Result<StageOutput, StageError> {
        let (out, report) = solidtex_repair::repair(&mesh, self, progress)
            .map_err(|e| StageError::Failed(e.into()))?;
        Ok(StageOutput::new(out, &report))
    }
}

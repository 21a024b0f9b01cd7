//! `check`: the foundation's print-readiness check as a stage. A failed check stops the pipeline.

use solidtex_mesh::{Mesh, Progress};

use crate::estimate::MeshEstimate;
use crate::stage::{StageError, StageOp, StageOutput, StageRole, metrics_of};

pub use solidtex_mesh::check::CheckParams;

/// Working memory of the check per triangle: edge table and BVH.
const CHECK_BYTES_PER_TRIANGLE: f64 = 150.0;

impl StageOp for CheckParams {
    fn role(&self) -> StageRole {
        StageRole::Check
    }

    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        let mut e = before.with_triangles(before.triangles, CHECK_BYTES_PER_TRIANGLE);
        // The check keeps one mesh, not an input and an output.
        e.peak_bytes -= crate::estimate::mesh_bytes(before.triangles);
        e
    }

    fn run(&self, mesh: Mesh, progress: &dyn Progress) -> Result<StageOutput, StageError> {
        progress.phase("check", None);
        let report = solidtex_mesh::check::check(&mesh, self);
        if report.print_ready {
            Ok(StageOutput::new(mesh, &report))
        } else {
            Err(StageError::CheckFailed {
                reasons: report.reasons.clone(),
                metrics: metrics_of(&report),
            })
        }
    }
}

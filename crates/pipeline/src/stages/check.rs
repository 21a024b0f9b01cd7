//! `check`: the foundation's print-readiness check as a stage. A failed check stops the pipeline.

use solidtex_mesh::{Mesh, Progress};

use crate::estimate::MeshEstimate;
use crate::stage::{StageError, StageOp, StageOutput, StageRole, metrics_of};

pub use solidtex_mesh::check::CheckParams;

/// Working memory of the check per triangle: edge table and BVH.
const CHECK_BYTES_PER_TRIANGLE: f64 = 150.0;

/// The warning of a check run with `"self_intersections": false` that passed.
pub const UNTESTED_WARNING: &str = "self-intersections not tested (\"self_intersections\": \
     false): print_ready covers the topology and orientation only; a full check runs before \
     the result is written unless \"final_check\" is false";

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
            let mut output = StageOutput::new(mesh, &report);
            if !self.self_intersections {
                // The verdict is topological only: say so where a script reads `print_ready`
                // (audit17 E11: a self-crossing mesh reported print_ready true, no warning).
                output
                    .metrics
                    .insert("self_intersections_tested".into(), false.into());
                output
                    .metrics
                    .insert("warnings".into(), vec![UNTESTED_WARNING.to_owned()].into());
            }
            Ok(output)
        } else {
            Err(StageError::CheckFailed {
                reasons: report.reasons.clone(),
                metrics: metrics_of(&report),
            })
        }
    }
}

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
        let mut output = StageOutput::new(out, &report);
        if let Some(w) = deviation_warning(report.max_deviation, self.edge_length as f64) {
            output.metrics.insert("warnings".into(), vec![w].into());
        }
        Ok(output)
    }
}

/// The share of the edge length above which the remesh's deviation is worth a word. Chords of
/// length `L` on a radius `r` stand off by about `L²/8r`, a quarter of `L` at `r = L/2`: beyond
/// it a rounded edge or a small detail was cut, not followed, and a user reading a later
/// stage's tolerance (decimate within 0.01 mm) would believe the shape kept to that.
const WARN_DEVIATION_PER_EDGE: f64 = 0.25;

/// The warning for a remesh whose surface lies `max_deviation` mm from the input at target
/// edge length `edge_length` mm, if that is more than [`WARN_DEVIATION_PER_EDGE`] of it.
fn deviation_warning(max_deviation: f64, edge_length: f64) -> Option<String> {
    (max_deviation > WARN_DEVIATION_PER_EDGE * edge_length).then(|| {
        format!(
            "the remeshed surface lies up to {max_deviation:.3} mm from the input ({:.2} of the \
             edge length {edge_length:.3} mm): rounded edges or details finer than the edge length \
             are cut by chords, not followed; a smaller edge_length keeps closer to them \
             (docs/remesh.md, \"Known limits\")",
            max_deviation / edge_length
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives::{box_mesh, uv_sphere};
    use solidtex_mesh::{NoProgress, Vec3};

    #[test]
    fn a_deviation_above_a_quarter_of_the_edge_is_warned() {
        assert_eq!(deviation_warning(0.049, 0.2), None);
        let w = deviation_warning(0.133, 0.2).expect("warned");
        assert!(
            w.contains("0.133 mm") && w.contains("0.67 of the edge length 0.200 mm"),
            "{w}"
        );
    }

    /// Through the stage: a box's faces are followed exactly (no warning); a sphere of radius
    /// 1 mm at edge length 1.6 mm is cut by chords (sagitta ≈ L²/8r = 0.32 mm = 0.2 L at the
    /// edge length, more where the remesher's edges are longer), a small one at 0.4 mm is not.
    #[test]
    fn the_stage_warns_where_chords_cut_a_curve() {
        let warned = |mesh: Mesh, l: f32| {
            let params = RemeshParams::new(l);
            let out = params.run(mesh, &NoProgress).expect("remeshed");
            let dev = out.metrics["max_deviation"].as_f64().unwrap();
            (out.metrics.contains_key("warnings"), dev)
        };
        let (w, dev) = warned(box_mesh(Vec3::ZERO, Vec3::splat(4.0), 4), 0.5);
        assert!(!w, "box: deviation {dev}");
        let sphere = || uv_sphere(Vec3::ZERO, 1.0, 48, 24);
        let (w, dev) = warned(sphere(), 0.2);
        assert!(!w && dev < 0.05, "sphere at 0.2: deviation {dev}");
        let (w, dev) = warned(sphere(), 1.6);
        assert_eq!(w, dev > 0.4, "sphere at 1.6: deviation {dev}");
        assert!(w, "sphere at 1.6: deviation {dev}");
    }
}

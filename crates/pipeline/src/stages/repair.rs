//! `repair`: glue to [`solidtex_repair::repair`].

use solidtex_mesh::{Mesh, Progress};

use crate::estimate::MeshEstimate;
use crate::stage::{StageError, StageOp, StageOutput, StageRole};

pub use solidtex_repair::RepairParams;

/// Working memory of the repair per triangle: edge table, fans, the boundary weld's edge sort,
/// BVH. Measured (a lone `run repair`, `/usr/bin/time`): 641 MB peak on a 1.98 M-triangle
/// curved vase, 1 017 MB on a 3.46 M-triangle remeshed cube, where 150 B gave 368 and 643 MB
/// (audit19 F10); 320 B gives 704 and 1 231 MB (1.10×, 1.21×).
const REPAIR_BYTES_PER_TRIANGLE: f64 = 320.0;

impl StageOp for RepairParams {
    fn role(&self) -> StageRole {
        StageRole::Repair
    }

    /// Repairs remove a few triangles and fill small holes: the count stays about the same.
    fn estimate(&self, before: &MeshEstimate) -> MeshEstimate {
        before.with_triangles(before.triangles, REPAIR_BYTES_PER_TRIANGLE)
    }

    fn run(&self, mesh: Mesh, progress: &dyn Progress) -> Result<StageOutput, StageError> {
        let (out, mut report) = solidtex_repair::repair(&mesh, self, progress)
            .map_err(|e| StageError::Failed(e.into()))?;
        if let Some(w) = degenerate_share_warning(&report) {
            report.warnings.push(w);
        }
        Ok(StageOutput::new(out, &report))
    }
}

/// Share of the input's triangles above which their removal as degenerate is worth a word: a
/// few slivers are an exporter's rounding, a tenth of the file is a damaged file or one
/// exported far too coarsely (e.g. in metres with few digits), whose part may miss detail.
pub const WARN_DEGENERATE_SHARE: f64 = 0.10;

/// The warning for a repair that removed more than [`WARN_DEGENERATE_SHARE`] of the input's
/// triangles as degenerate (zero area or a repeated vertex), with the counts.
fn degenerate_share_warning(report: &solidtex_repair::RepairReport) -> Option<String> {
    let removed = report.degenerate_removed;
    let share = removed as f64 / report.triangles_in.max(1) as f64;
    (share > WARN_DEGENERATE_SHARE).then(|| {
        format!(
            "{removed} of the input's {} triangles ({:.1} %) were removed as degenerate ({} of \
             zero area, {} with a repeated vertex): they cover no surface, but so many suggest \
             a damaged file or one exported at too low a precision; compare the output with \
             the part",
            report.triangles_in,
            100.0 * share,
            report.zero_area_triangles,
            report.repeated_vertex_triangles,
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives::box_mesh;
    use solidtex_mesh::{NoProgress, Vec3};

    /// A 10 mm box of 0.5 mm cells exported on a `q` mm grid (coordinates rounded): cells
    /// narrower than the grid collapse into triangles without area.
    fn quantized_box(q: f32) -> Mesh {
        let mut m = box_mesh(Vec3::ZERO, Vec3::splat(10.0), 20);
        for p in &mut m.positions {
            *p = (*p / q).round() * q;
        }
        m
    }

    fn warnings(m: Mesh) -> Vec<String> {
        let out = RepairParams::default().run(m, &NoProgress).unwrap();
        out.metrics["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w.as_str().unwrap().to_owned())
            .collect()
    }

    /// On 1 mm, the box's 4 800 triangles keep 1 200: 3 600 (75 %) lose their area by a
    /// repeated vertex, which is warned with the counts; on 0.25 mm (finer than the cells)
    /// nothing is removed and nothing warned.
    #[test]
    fn dropping_a_large_share_as_degenerate_is_warned() {
        let w = warnings(quantized_box(1.0));
        let found: Vec<_> = w.iter().filter(|w| w.contains("degenerate")).collect();
        assert_eq!(found.len(), 1, "{w:?}");
        assert!(
            found[0].starts_with(
                "3600 of the input's 4800 triangles (75.0 %) were removed as degenerate \
                 (0 of zero area, 3600 with a repeated vertex)"
            ),
            "{}",
            found[0]
        );
        let w = warnings(quantized_box(0.25));
        assert!(!w.iter().any(|w| w.contains("degenerate")), "{w:?}");
    }

    /// The threshold is a share of the input: 10 % exactly is not warned, above it is, and
    /// zero-area triangles count like the others.
    #[test]
    fn the_degenerate_warning_starts_above_a_tenth() {
        let report = |removed: usize| solidtex_repair::RepairReport {
            triangles_in: 1000,
            degenerate_removed: removed,
            zero_area_triangles: removed,
            ..Default::default()
        };
        assert_eq!(degenerate_share_warning(&report(100)), None);
        let w = degenerate_share_warning(&report(101)).unwrap();
        assert!(
            w.starts_with("101 of the input's 1000 triangles (10.1 %)"),
            "{w}"
        );
        assert!(
            w.contains("(101 of zero area, 0 with a repeated vertex)"),
            "{w}"
        );
        assert_eq!(
            degenerate_share_warning(&solidtex_repair::RepairReport::default()),
            None
        );
    }
}

//! Fast mode: meshoptimizer's simplifier, trusted only after this crate's own checks.
//!
//! meshoptimizer's reported error was measured here 3–4× below the real Hausdorff distance and
//! it can create non-manifold edges at strong reductions, so its result is measured with the BVH
//! and checked (watertight, manifold, no self-intersections); on a miss the error target is
//! halved and the simplifier run again, and after a few misses the caller falls back to the
//! quadric decimator.

use meshopt::{SimplifyOptions, VertexDataAdapter, simplify, typed_to_bytes};
use solidtex_mesh::intersect::count_self_intersections;
use solidtex_mesh::topology::analyze;
use solidtex_mesh::{Mesh, Progress};

use crate::{DecimateReport, Mode, Rejected, Verifier, reduction};

/// Error targets tried, as fractions of the tolerance.
const TRIES: [f64; 4] = [0.5, 0.25, 0.125, 0.0625];

/// A failed try whose measured distance is not below this share of the best before it ends the
/// mode: a tighter error target no longer brings meshopt closer (its `f32` floor), and each
/// further try costs a full measure.
const STALL: f64 = 0.8;

/// Why no meshopt result was used.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FastMiss {
    /// Simplifier runs made (each measured and checked).
    pub tries: u32,
    /// The smallest measured distance among them (mm; infinite if none was measured).
    pub best: f64,
    /// Why the last one failed.
    pub why: &'static str,
}

impl FastMiss {
    /// The warning for the report of the quadric decimator that ran instead.
    pub(crate) fn warning(&self, tolerance: f64) -> String {
        format!(
            "fast: meshoptimizer's result failed verification in {} tries (best measured \
             distance {:.4} mm against the tolerance {} mm; last: {}), so the certified \
             quadric decimator ran instead; leave `fast` off for such meshes",
            self.tries, self.best, tolerance as f32, self.why
        )
    }
}

/// The verified meshopt result, or why there is none.
pub(crate) fn run(
    mesh: &Mesh,
    target: usize,
    verify: &Verifier<'_>,
    watertight_in: bool,
    progress: &dyn Progress,
) -> Result<(Mesh, DecimateReport), FastMiss> {
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    let mut miss = FastMiss {
        tries: 0,
        best: f64::INFINITY,
        why: "no usable vertex data",
    };
    let Ok(adapter) = VertexDataAdapter::new(typed_to_bytes(&mesh.positions), 12, 0) else {
        return Err(miss);
    };
    for (attempt, f) in TRIES.iter().enumerate() {
        progress.phase("decimate: meshopt", None);
        let err = (f * verify.tol) as f32;
        let opts = SimplifyOptions::LockBorder | SimplifyOptions::ErrorAbsolute;
        let out_idx = simplify(&indices, &adapter, target * 3, err, opts, None);
        let out = compact(mesh, &out_idx);
        let m = verify.measure(&out);
        let topo = analyze(&out);
        let sound =
            topo.edge_manifold && topo.vertex_manifold && (!watertight_in || topo.watertight);
        let previous = miss.best;
        miss.tries += 1;
        miss.best = miss.best.min(m.report.max);
        miss.why = if m.report.max > verify.tol {
            "distance above the tolerance"
        } else if !sound {
            "non-manifold or open output"
        } else if count_self_intersections(&out, &m.bvh, Some(1)) > 0 {
            "self-intersections"
        } else {
            ""
        };
        if !miss.why.is_empty() {
            // No closer result from a tighter target: the next will not help either.
            // (The slack of a thousandth of the tolerance: distances at rounding level, e.g.
            // exact faces failing on topology, count as not closer.)
            if m.report.max + 1e-3 * verify.tol >= STALL * previous {
                break;
            }
            continue;
        }
        let report = DecimateReport {
            triangles_in: mesh.triangles.len(),
            triangles_out: out.triangles.len(),
            reduction: reduction(mesh.triangles.len(), out.triangles.len()),
            tolerance: verify.tol,
            max_deviation: m.report.max,
            rms_deviation: m.report.rms,
            deviation_input_to_output: m.report.b_to_a,
            deviation_output_to_input: m.report.a_to_b,
            bound: m.report.max,
            collapses: 0,
            rejected: Rejected::default(),
            mode: Mode::Meshopt,
            attempts: attempt as u32 + 1,
            watertight: topo.watertight,
            self_intersections: 0,
            warnings: Vec::new(),
        };
        return Ok((out, report));
    }
    Err(miss)
}

/// The triangles of `idx` with only the vertices they reference.
pub(crate) fn compact(mesh: &Mesh, idx: &[u32]) -> Mesh {
    let mut remap = vec![u32::MAX; mesh.positions.len()];
    let mut out = Mesh::default();
    for tri in idx.chunks_exact(3) {
        let t = [0, 1, 2].map(|k| {
            let v = tri[k] as usize;
            if remap[v] == u32::MAX {
                remap[v] = out.positions.len() as u32;
                out.positions.push(mesh.positions[v]);
            }
            remap[v]
        });
        out.triangles.push(t);
    }
    out
}

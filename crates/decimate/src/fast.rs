//! Fast mode: meshoptimizer's simplifier, trusted only after this crate's own checks.
//!
//! meshoptimizer's reported error was measured here 3–4× below the real Hausdorff distance and
//! it can create non-manifold edges at strong reductions, so its result is measured with the BVH
//! and checked (watertight, manifold, no self-intersections); on a miss the error target is
//! halved and the simplifier run again, and after a few misses the caller falls back to the
//! quadric decimator. Each try is first screened at its cheap samples (both meshes' vertices,
//! the output's centroids and edge midpoints) by searches bounded by the tolerance that stop at
//! the first sample beyond it: a failing try, the usual case, then costs a small part of the
//! full measure, which only a try that passes the screen pays.

use glam::Vec3;
use meshopt::{SimplifyOptions, VertexDataAdapter, simplify, typed_to_bytes};
use rayon::prelude::*;
use solidtex_mesh::intersect::count_self_intersections;
use solidtex_mesh::topology::analyze;
use solidtex_mesh::{Mesh, Progress, TriangleBvh};

use crate::{DecimateReport, Mode, Rejected, Verifier, reduction};

/// Error targets tried, as fractions of the tolerance.
const TRIES: [f64; 4] = [0.5, 0.25, 0.125, 0.0625];

/// Why no meshopt result was used.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FastMiss {
    /// Simplifier runs made (each screened, and measured and checked if the screen passed).
    pub tries: u32,
    /// The smallest distance above the tolerance found in a try, over the tries that failed on
    /// distance (mm; a lower bound of that try's Hausdorff distance; infinite if none did).
    pub nearest_miss: f64,
    /// Why the last one failed.
    pub why: &'static str,
}

impl FastMiss {
    /// The warning for the report of the quadric decimator that ran instead.
    pub(crate) fn warning(&self, tolerance: f64) -> String {
        let distance = if self.nearest_miss.is_finite() {
            format!(
                "; in the closest try a sample lay {:.4} mm or more from the other surface, \
                 against the tolerance {} mm",
                self.nearest_miss, tolerance as f32
            )
        } else {
            String::new()
        };
        format!(
            "fast: meshoptimizer's result failed verification in {} tries (last: {}{distance}), \
             so the certified quadric decimator ran instead; leave `fast` off for such meshes",
            self.tries, self.why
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
        nearest_miss: f64::INFINITY,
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
        miss.tries += 1;
        let bvh = TriangleBvh::build(&out);
        if let Some(d) = first_miss(&out, &bvh, verify) {
            miss.nearest_miss = miss.nearest_miss.min(d);
            miss.why = "distance above the tolerance";
            continue;
        }
        let m = verify.measure_with(&out, bvh);
        let topo = analyze(&out);
        let sound =
            topo.edge_manifold && topo.vertex_manifold && (!watertight_in || topo.watertight);
        miss.why = if m.report.max > verify.tol {
            miss.nearest_miss = miss.nearest_miss.min(m.report.max);
            "distance above the tolerance"
        } else if !sound {
            "non-manifold or open output"
        } else if count_self_intersections(&out, &m.bvh, Some(1)) > 0 {
            "self-intersections"
        } else {
            ""
        };
        if !miss.why.is_empty() {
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

/// The distance at the first of the cheap samples (the output's vertices, centroids and edge
/// midpoints against the input, then the input's vertices against the output) that lies
/// farther than the tolerance from the other mesh, or `None` if none does. Each is a point of
/// its mesh, so `Some` proves the two-sided distance above the tolerance, whatever the full
/// measure's samples. The first in that order, not any, so the figure in the warning is the
/// same on every run.
fn first_miss(out: &Mesh, out_bvh: &TriangleBvh, verify: &Verifier<'_>) -> Option<f64> {
    let tol = verify.tol as f32;
    // Built before the parallel loops (`lazy_bvh`): the fast mode builds it up front.
    let input_bvh = verify.input_bvh.get();
    let beyond = |to: &TriangleBvh, p: Vec3| -> Option<f64> {
        match to.closest_point_within(p, tol) {
            Some(_) => None,
            None => to.closest_point(p).map(|c| c.distance as f64),
        }
    };
    let corners = |m: &Mesh, t: usize| m.triangles[t].map(|v| m.positions[v as usize]);
    let out_samples = (0..out.triangles.len())
        .into_par_iter()
        .find_map_first(|t| {
            let [a, b, c] = corners(out, t);
            [
                a,
                (a + b + c) / 3.0,
                (a + b) * 0.5,
                (b + c) * 0.5,
                (c + a) * 0.5,
            ]
            .into_iter()
            .find_map(|p| beyond(input_bvh, p))
        });
    out_samples.or_else(|| {
        (0..verify.input.triangles.len())
            .into_par_iter()
            .find_map_first(|t| {
                corners(verify.input, t)
                    .into_iter()
                    .find_map(|p| beyond(out_bvh, p))
            })
    })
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lazy_bvh::LazyBvh;
    use solidtex_mesh::primitives::box_mesh;

    fn verifier<'a>(input: &'a Mesh, bvh: &'a LazyBvh<'a>, tol: f64) -> Verifier<'a> {
        Verifier {
            input,
            input_bvh: bvh,
            spacing: 0.05,
            tol,
        }
    }

    /// The vertex of `m` nearest to `p`.
    fn nearest(m: &Mesh, p: Vec3) -> usize {
        (0..m.positions.len())
            .min_by(|&a, &b| {
                let (da, db) = (m.positions[a].distance(p), m.positions[b].distance(p));
                da.total_cmp(&db)
            })
            .unwrap()
    }

    #[test]
    fn the_screen_passes_a_copy_and_finds_a_bump_on_either_side() {
        let tol = 0.01;
        let input = box_mesh(Vec3::ZERO, Vec3::splat(4.0), 8);
        let in_bvh = LazyBvh::built(&input, TriangleBvh::build(&input));
        let v = verifier(&input, &in_bvh, tol);
        // The same surface: nothing beyond the tolerance.
        assert_eq!(first_miss(&input, &TriangleBvh::build(&input), &v), None);
        // A vertex in the middle of the top face raised by 3 tolerances: the output is that far
        // from the input there (the output → input direction).
        let top = nearest(&input, Vec3::new(2.0, 2.0, 4.0));
        let mut bump = input.clone();
        bump.positions[top].z += 3.0 * tol as f32;
        // (The first sample beyond the tolerance in the screen's order, e.g. a centroid beside
        // the raised vertex: beyond the tolerance, not beyond the bump.)
        let beyond = |d: f64| d > tol && d <= 3.0 * tol + 1e-6;
        let d = first_miss(&bump, &TriangleBvh::build(&bump), &v).expect("a miss");
        assert!(beyond(d), "{d}");
        // Pressed in by half a tolerance: within it both ways.
        let mut dent = input.clone();
        dent.positions[top].z -= 0.5 * tol as f32;
        assert_eq!(first_miss(&dent, &TriangleBvh::build(&dent), &v), None);
        // The input has a second small shell the output lacks: every output sample lies on the
        // input, only the input → output direction finds the miss.
        let mut two = input.clone();
        let shell = box_mesh(Vec3::splat(6.0), Vec3::splat(6.5), 2);
        let base = two.positions.len() as u32;
        two.positions.extend(&shell.positions);
        two.triangles
            .extend(shell.triangles.iter().map(|t| t.map(|i| i + base)));
        let two_bvh = LazyBvh::built(&two, TriangleBvh::build(&two));
        let v = verifier(&two, &two_bvh, tol);
        let d = first_miss(&input, &TriangleBvh::build(&input), &v).expect("a miss");
        assert!(d > 3.0, "{d}");
    }
}

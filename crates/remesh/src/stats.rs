//! The report: what the remesh achieved, measured on the output.

use rayon::prelude::*;
use serde::Serialize;
use solidtex_mesh::Mesh;
use solidtex_mesh::bvh::TriangleBvh;
use solidtex_mesh::hausdorff::hausdorff_with;

use crate::surface::NONE;
use crate::table::Table;

/// Edge-length statistics over unique edges, mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EdgeLengthStats {
    /// Mean edge length.
    pub mean: f64,
    /// Standard deviation.
    pub std: f64,
    /// Shortest edge.
    pub min: f64,
    /// Longest edge.
    pub max: f64,
}

/// What [`remesh`](crate::remesh) achieved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RemeshReport {
    /// Triangles of the input mesh (as given).
    pub triangles_in: usize,
    /// Triangles of the output mesh.
    pub triangles_out: usize,
    /// Output edge lengths, mm.
    pub edge_length: EdgeLengthStats,
    /// Smallest angle of any output triangle, degrees.
    pub min_angle_deg: f64,
    /// 1st percentile of the per-triangle minimum angles, degrees.
    pub angle_p01_deg: f64,
    /// Edges whose two triangles are folded onto each other: their unit normals' dot product
    /// is below −0.9 (turned back by more than about 154°). A fold is a sliver pair a few µm
    /// deep where the surface has no defined normal; texturing grows them into fins. Counted
    /// on the output; the input's own folds may survive where removing them would leave it.
    pub folded_edges: usize,
    /// Two-sided distance between the output and the input surface, mm, measured with the BVH
    /// (not the projection's own bookkeeping) at samples: the output's vertices, edge midpoints
    /// and centroids against the input and the input's against the output. On the planar
    /// paths every output triangle lies in one input face's plane, inside it, so the vertices'
    /// distances are the measure (see docs/remesh.md).
    pub max_deviation: f64,
    /// Iterations run.
    pub iterations: u32,
    /// Sharp feature edges (and boundary edges) in the output.
    pub feature_edges: usize,
    /// Fixed feature corners.
    pub feature_corners: usize,
    /// Input triangles dropped because two corners were the same vertex after an exact weld.
    pub degenerate_dropped: usize,
    /// Self-intersecting triangle pairs of the input as given (exact count; the remesher is not
    /// to blame for these). This and the `untangle` fields below are `None` (left out of the
    /// JSON) on the planar paths, which neither count nor run the pass.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub input_self_intersecting_pairs: Option<usize>,
    /// Self-intersecting pairs the iterations left before the final `untangle` pass.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub untangle_pairs_before: Option<usize>,
    /// Self-intersecting triangle pairs of the output (exact count after `untangle`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub self_intersecting_pairs: Option<usize>,
    /// Distinct vertices the `untangle` pass moved.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub untangled_vertices: Option<usize>,
    /// Edges the `untangle` pass split (where moves alone left pairs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub untangle_splits: Option<usize>,
    /// Edges the `untangle` pass collapsed or flipped (where moves and splits left pairs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub untangle_changes: Option<usize>,
    /// What the user should know: self-intersecting pairs the remesh made and could not remove
    /// (count, where, what to try). Empty (and left out of the JSON) when there is nothing.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// Half-edges per part of [`edge_stats`]' sums: fixed, so the parts and their order (and so
/// the `f64` sums) are the same on any number of threads.
const STATS_CHUNK: u32 = 1 << 16;

/// Edge lengths (each edge once) of the table.
pub(crate) fn edge_stats(t: &Table) -> (EdgeLengthStats, usize) {
    let nh = t.vert.len() as u32;
    type Sums = (usize, f64, f64, f64, f64, usize);
    let empty: Sums = (0, 0.0, 0.0, f64::INFINITY, 0.0, 0);
    // Each part summed in order, the parts then in order: a reduce in rayon's stealing order
    // changed the mean's last digits from run to run (audit20 F1).
    let parts: Vec<Sums> = (0..nh.div_ceil(STATS_CHUNK))
        .into_par_iter()
        .map(|c| {
            let (lo, hi) = (
                c * STATS_CHUNK,
                (c * STATS_CHUNK).saturating_add(STATS_CHUNK).min(nh),
            );
            let mut a = empty;
            for h in lo..hi {
                let (v, o) = (t.vert[h as usize], t.opp[h as usize]);
                if v == NONE || (o != NONE && o < h) {
                    continue;
                }
                let l = t.len2(h).sqrt();
                a = (
                    a.0 + 1,
                    a.1 + l,
                    a.2 + l * l,
                    a.3.min(l),
                    a.4.max(l),
                    a.5 + (t.eline[h as usize] != NONE) as usize,
                );
            }
            a
        })
        .collect();
    let (n, sum, sum2, min, max, features) = parts.into_iter().fold(empty, |a, b| {
        (
            a.0 + b.0,
            a.1 + b.1,
            a.2 + b.2,
            a.3.min(b.3),
            a.4.max(b.4),
            a.5 + b.5,
        )
    });
    let mean = sum / n.max(1) as f64;
    let std = (sum2 / n.max(1) as f64 - mean * mean).max(0.0).sqrt();
    (
        EdgeLengthStats {
            mean,
            std,
            min,
            max,
        },
        features,
    )
}

/// (minimum angle, 1st percentile of per-triangle minimum angles), degrees.
pub(crate) fn angle_stats(m: &Mesh) -> (f64, f64) {
    let mut mins: Vec<f32> = (0..m.triangle_count())
        .into_par_iter()
        .map(|t| {
            let [a, b, c] = m.corners_f64(t);
            // The cosine `angle_between` takes the arc cosine of; the smallest angle has the
            // largest, so one `acos` per triangle instead of three (session 5: the three were
            // ~20 % of the planar path at 7 M triangles). NaN (a zero-length edge) is skipped
            // by `max` as it was by `min`.
            let cos = |p: glam::DVec3, q: glam::DVec3, r: glam::DVec3| {
                let (u, v) = (q - p, r - p);
                u.dot(v) / (u.length_squared() * v.length_squared()).sqrt()
            };
            let x = cos(a, b, c).max(cos(b, c, a)).max(cos(c, a, b));
            x.clamp(-1.0, 1.0).acos().to_degrees() as f32
        })
        .collect();
    if mins.is_empty() {
        return (0.0, 0.0);
    }
    let k = (mins.len() - 1) / 100;
    let (_, p01, _) = mins.select_nth_unstable_by(k, f32::total_cmp);
    let p01 = *p01 as f64;
    let min = mins.par_iter().copied().reduce(|| f32::INFINITY, f32::min) as f64;
    (min, p01)
}

/// Two-sided distance between the output and the input surface, mm, measured at samples
/// with the BVHs: the output's vertices (as stored, `f32`), edge midpoints and centroids
/// against the input, and the input's vertices, edge midpoints and centroids and points every
/// `input_spacing` mm along each input edge against the output. The output's vertices lie on
/// the input by construction; a chord across a fillet or a cut-off corner shows only at the
/// other samples. The points along the input's edges are for coarse CAD input, whose long
/// edges (a soft chamfer edge the output cuts across) are barely sampled by their midpoints
/// (audit18 F1: the Voron cube at 0.22 mm reported 0.039 mm, a chamfer point is 0.047 mm from
/// the output); a lattice over the input's faces as well found no more there and cost 12-18 %
/// more CPU on the gear. `near` (mm) bounds the first query of each sample, which prunes the
/// walk; farther samples get an unbounded one.
pub(crate) fn surface_deviation(
    out: &Mesh,
    input: &Mesh,
    input_bvh: &TriangleBvh,
    input_spacing: f32,
    near: f32,
) -> f64 {
    // Only the input's samples query the output: the cheaper Morton build.
    let out_bvh = TriangleBvh::build_morton(out);
    let inf = f32::INFINITY;
    let at_samples = hausdorff_with(out, &out_bvh, inf, input, input_bvh, inf, near).max;
    at_samples.max(along_edges(input, &out_bvh, input_spacing, near))
}

/// The largest distance from points every `spacing` mm along each edge of `from` (its ends
/// excluded: they are vertices, measured as such) to the surface of `to`. Each undirected edge
/// of a closed mesh is visited once, from the triangle where it runs from the lower index to
/// the higher; an open edge only when it runs that way in its triangle (the boundary's other
/// edges are sampled by the midpoints).
fn along_edges(from: &Mesh, to: &TriangleBvh, spacing: f32, near: f32) -> f64 {
    from.triangles
        .par_iter()
        .map(|tri| {
            let mut m = 0.0f64;
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                if a >= b {
                    continue;
                }
                let (pa, pb) = (from.positions[a as usize], from.positions[b as usize]);
                let len = pa.distance(pb);
                let n = (len / spacing).ceil() as u32;
                let step = len / n.max(1) as f32;
                // Consecutive points are close: the distance is 1-Lipschitz, so the previous
                // point's distance plus the step bounds the next search (a miss falls back to
                // the unbounded one, the result is exact at every point).
                let mut prev: Option<f32> = None;
                for i in 1..n {
                    let p = pa.lerp(pb, i as f32 / n as f32);
                    let limit = prev.map_or(near, |d| ((d + step) * (1.0 + 1e-5) + 1e-6).min(near));
                    let d = to
                        .closest_point_within(p, limit)
                        .or_else(|| to.closest_point(p))
                        .map_or(f32::INFINITY, |c| c.distance);
                    m = m.max(d as f64);
                    prev = Some(d);
                }
            }
            m
        })
        .reduce(|| 0.0, f64::max)
}

/// Unit normals of two faces sharing an edge with a dot product below this are a fold: the
/// surface turns back on itself by more than about 154° there (a sliver pair folded over).
pub(crate) const FOLD_DOT: f64 = -0.9;

/// Edges of `m` shared by exactly two triangles whose unit normals' dot is below
/// [`FOLD_DOT`]; zero-area triangles have no normal and count as not folded.
pub(crate) fn folded_edges_mesh(m: &Mesh) -> usize {
    let normal = |t: usize| {
        let [a, b, c] = m.corners_f64(t);
        (b - a).cross(c - a).try_normalize()
    };
    let mut edges: Vec<(u64, u32)> = Vec::with_capacity(3 * m.triangle_count());
    for (t, tri) in m.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let key = ((a.min(b) as u64) << 32) | a.max(b) as u64;
            edges.push((key, t as u32));
        }
    }
    edges.par_sort_unstable();
    edges
        .par_chunk_by(|x, y| x.0 == y.0)
        .filter(|run| {
            run.len() == 2
                && match (normal(run[0].1 as usize), normal(run[1].1 as usize)) {
                    (Some(x), Some(y)) => x.dot(y) < FOLD_DOT,
                    _ => false,
                }
        })
        .count()
}

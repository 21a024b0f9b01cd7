//! The report: what the remesh achieved, measured on the output.

use rayon::prelude::*;
use serde::Serialize;
use solidtex_mesh::Mesh;

use crate::project::closest_on_triangle;
use crate::surface::{Kind, NONE, Surface};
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
    /// Largest distance of an output vertex (as stored, f32) from the input surface, mm: the
    /// distance to the point of the input it was projected on, an upper bound of the true one.
    pub max_deviation: f64,
    /// Iterations run.
    pub iterations: u32,
    /// Sharp feature edges (and boundary edges) in the output.
    pub feature_edges: usize,
    /// Fixed feature corners.
    pub feature_corners: usize,
    /// Input triangles dropped because two corners were the same vertex after an exact weld.
    pub degenerate_dropped: usize,
}

/// Edge lengths (each edge once) of the table.
pub(crate) fn edge_stats(t: &Table) -> (EdgeLengthStats, usize) {
    let nh = t.vert.len() as u32;
    let (n, sum, sum2, min, max, features) = (0..nh)
        .into_par_iter()
        .filter(|&h| t.vert[h as usize] != NONE && (t.opp[h as usize] == NONE || t.opp[h as usize] > h))
        .map(|h| {
            let l = t.len2(h).sqrt();
            (1usize, l, l * l, l, l, (t.eline[h as usize] != NONE) as usize)
        })
        .reduce(
            || (0, 0.0, 0.0, f64::INFINITY, 0.0, 0),
            |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3.min(b.3), a.4.max(b.4), a.5 + b.5),
        );
    let mean = sum / n.max(1) as f64;
    let std = (sum2 / n.max(1) as f64 - mean * mean).max(0.0).sqrt();
    (EdgeLengthStats { mean, std, min, max }, features)
}

/// (minimum angle, 1st percentile of per-triangle minimum angles), degrees.
pub(crate) fn angle_stats(m: &Mesh) -> (f64, f64) {
    let mut mins: Vec<f32> = (0..m.triangle_count())
        .into_par_iter()
        .map(|t| {
            let [a, b, c] = m.corners_f64(t);
            let ang = |p: glam::DVec3, q: glam::DVec3, r: glam::DVec3| (q - p).angle_between(r - p);
            ang(a, b, c).min(ang(b, c, a)).min(ang(c, a, b)).to_degrees() as f32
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

/// Largest distance of any live vertex, rounded to f32, from the input point it projects to.
pub(crate) fn max_deviation(t: &Table, s: &Surface) -> f64 {
    (0..t.pos.len())
        .into_par_iter()
        .map(|v| {
            let p = t.pos[v].as_vec3().as_dvec3();
            let home = t.home[v];
            match t.kind[v] {
                Kind::Dead => 0.0,
                Kind::Corner => (p - s.pos[home as usize]).length(),
                Kind::Line => {
                    let l = t.tag[v];
                    let line = s.lines[l as usize];
                    let pts = s.line_points(l);
                    let (a, b) = if line.straight {
                        (pts[0], pts[pts.len() - 1])
                    } else {
                        (pts[home as usize], pts[((home + 1) % line.len) as usize])
                    };
                    let ab = b - a;
                    let u = ((p - a).dot(ab) / ab.length_squared().max(1e-300)).clamp(0.0, 1.0);
                    (p - (a + ab * u)).length()
                }
                Kind::Smooth => {
                    let patch = t.fpatch[(t.vout[v] / 3) as usize];
                    if let Some((n, d)) = s.patch_plane[patch as usize] {
                        return (n.dot(p) - d).abs();
                    }
                    let [a, b, c] = s.tri_pos(home);
                    (closest_on_triangle(p, a, b, c).0 - p).length()
                }
            }
        })
        .reduce(|| 0.0, f64::max)
}

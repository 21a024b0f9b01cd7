//! Edge-length and angle statistics, computed in `f64`.
//!
//! Both ignore triangles with a repeated vertex index (their edges and angles are undefined);
//! zero-area triangles with distinct vertices are included (angles 0° and 180°).

use rayon::prelude::*;
use serde::Serialize;

use crate::Mesh;
use crate::adjacency::{EdgeTable, has_repeated_vertex};

/// Statistics of the lengths of the unique (undirected) edges, in mm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EdgeStats {
    /// Number of unique edges.
    pub count: usize,
    /// Shortest edge.
    pub min: f64,
    /// Longest edge.
    pub max: f64,
    /// Mean length.
    pub mean: f64,
    /// Population standard deviation of the lengths.
    pub std: f64,
}

/// Statistics of triangle angles, in degrees.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct AngleStats {
    /// Number of triangles measured.
    pub triangles: usize,
    /// Smallest angle of any triangle.
    pub min: f64,
    /// 1st percentile of the per-triangle minimum angles (nearest rank: the value at sorted
    /// position `round(0.01·(n − 1))`).
    pub p01_min: f64,
    /// Mean of the per-triangle minimum angles.
    pub mean_min: f64,
    /// Largest angle of any triangle.
    pub max: f64,
}

/// Length statistics of the unique edges of `mesh` (all zero for a mesh without edges).
pub fn edge_length_stats(mesh: &Mesh) -> EdgeStats {
    edge_length_stats_with(mesh, &EdgeTable::build(mesh))
}

/// [`edge_length_stats`] with an already built edge table of `mesh`.
pub fn edge_length_stats_with(mesh: &Mesh, edges: &EdgeTable) -> EdgeStats {
    let n = edges.len();
    if n == 0 {
        return EdgeStats::default();
    }
    let (sum, sum2, min, max) = edges
        .edges
        .par_iter()
        .map(|e| {
            let [a, b] = e.vertices.map(|v| mesh.positions[v as usize].as_dvec3());
            let l = (b - a).length();
            (l, l * l, l, l)
        })
        .reduce(
            || (0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY),
            |x, y| (x.0 + y.0, x.1 + y.1, x.2.min(y.2), x.3.max(y.3)),
        );
    let mean = sum / n as f64;
    let var = (sum2 / n as f64 - mean * mean).max(0.0);
    EdgeStats {
        count: n,
        min,
        max,
        mean,
        std: var.sqrt(),
    }
}

/// The three angles of triangle `t` in degrees (robust `atan2` form, exact 0° / 180° for
/// collinear corners).
pub fn triangle_angles(mesh: &Mesh, t: usize) -> [f64; 3] {
    let p = mesh.corners_f64(t);
    std::array::from_fn(|k| {
        let (u, v) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
        u.cross(v).length().atan2(u.dot(v)).to_degrees()
    })
}

/// Angle statistics of `mesh` (all zero for a mesh without proper triangles).
pub fn angle_stats(mesh: &Mesh) -> AngleStats {
    let per: Vec<(f64, f64)> = (0..mesh.triangles.len())
        .into_par_iter()
        .filter(|&t| !has_repeated_vertex(&mesh.triangles[t]))
        .map(|t| {
            let a = triangle_angles(mesh, t);
            (a[0].min(a[1]).min(a[2]), a[0].max(a[1]).max(a[2]))
        })
        .collect();
    if per.is_empty() {
        return AngleStats::default();
    }
    let mut mins: Vec<f64> = per.iter().map(|x| x.0).collect();
    let max = per.iter().map(|x| x.1).fold(f64::NEG_INFINITY, f64::max);
    let min = mins.iter().copied().fold(f64::INFINITY, f64::min);
    let mean_min = mins.iter().sum::<f64>() / mins.len() as f64;
    let rank = (0.01 * (mins.len() - 1) as f64).round() as usize;
    let (_, p01, _) = mins.select_nth_unstable_by(rank, f64::total_cmp);
    AngleStats {
        triangles: per.len(),
        min,
        p01_min: *p01,
        mean_min,
        max,
    }
}

//! Displacement directions that stay smooth near sharp edges.
//!
//! Plain vertex normals turn by up to 90° between neighbouring vertices at a sharp edge; moving
//! the two sides by a displacement `d` along them folds the surface there whenever `|d|` is
//! larger than the edge length. Near sharp edges the direction is therefore replaced by the
//! average of the face normals over a ball of radius `R > max |d|` around the vertex, which
//! turns the direction over a band of width `~2R` instead of one edge.
//!
//! The feature vertices come from the normal pass (`normals::vertex_pass`). Then:
//! 1. **band** (`band::find`): one grid probe per vertex marks the candidates (possibly within
//!    `2R` of a feature vertex) and the corners of faces their balls can reach; then each
//!    candidate's distance `δ` to the nearest feature vertex (a plain loop over the feature
//!    vertices within `2R` of its band cell, gathered once per cell). The **active** cells,
//!    those with a candidate at `δ < 2R`, are the only ones whose candidates get a ball
//!    average, and they read surfels from their 27 neighbouring cells only, so the band is
//!    narrowed to those (`Band::narrow`);
//! 2. **surfels**: the faces with a centroid in a kept cell, small ones aggregated per cell of
//!    `R/4` into a surfel (area-weighted centroid, sum of unit normal × area); faces wider than
//!    `R/2` (only in meshes far coarser than the radius) are kept whole for a BVH
//!    closest-point query;
//! 3. **average**, active cell by active cell: the surfels within `R` of the cell are gathered
//!    once into flat arrays, then for each candidate at `δ < 2R` the ball average
//!    `Σ N_s·(1 − ρ²/R²)²` (ρ: distance to the surfel centroid) is a plain loop over them. The
//!    direction is blended with the vertex normal by a smoothstep in `δ`: the full average
//!    within `R`, the plain vertex normal from `2R` on. Everywhere else the direction is the
//!    vertex normal unchanged — on a flat face exactly the face normal.
//! 4. **in front**: a direction that points behind the vertex's tangent plane (`d·n_v < 0`) is
//!    mirrored at that plane ([`in_front`]). The ball is Euclidean, not on the surface: across a
//!    wall thinner than `R` it takes in the far side's faces, whose normals point the other way,
//!    and the average can turn "outward" into the part (audit14 B5: a V-groove's apex line
//!    0.45 mm in front of a channel got +y, straight into the wall, so a raised texture cut the
//!    wall). Leaving those surfels out instead (`N_s·n_v < 0`) also drops the other face of
//!    every edge whose normals are more than 90° apart (a knife edge, a V-groove's floor): the
//!    vertices beside such an edge keep their own normal while the edge's own get the bisector,
//!    a turn the smoothing exists to avoid (the guard's 23° wedge then came out 0.1 mm thin
//!    against its 0.8 mm `min_wall`). The mirror changes only the directions that point into
//!    the part; edges up to 180° keep their average (it lies between the faces' normals).
//!
//! Every sum runs over arrays in a fixed order (faces by id within a surfel, surfels by cell and
//! position), so the result is identical for any thread count.

mod features;
mod surfels;
#[cfg(test)]
mod tests;

use glam::Vec3;
use rayon::prelude::*;
use solidtex_mesh::{Mesh, Progress};

use crate::band::{self, Band, CellGrid};
use crate::blocks::TriangleBlocks;
use crate::lanes;
use features::{CandidateCells, FeatureGrid, feature_distances2};
use surfels::{Faces, Surfels, ball_sum, gather_surfels};

/// Surfel cells per band cell and axis: small faces are aggregated in cells of `R / 4`.
const SUB: f32 = 4.0;

/// Replaces `normals` near the sharp `features` by ball-averaged face normals of radius
/// `radius`; returns the number of vertices changed, and how many of them had a zero normal
/// (every new direction is non-zero).
pub(crate) fn smooth_near_features(
    mesh: &Mesh,
    normals: &mut [Vec3],
    features: &[u32],
    blocks: &TriangleBlocks,
    radius: f32,
    max_edge: f64,
    progress: &dyn Progress,
) -> (usize, usize) {
    let shortcuts = true;
    smooth(
        mesh, normals, features, blocks, radius, max_edge, progress, shortcuts,
    )
}

/// [`smooth_near_features`], with or without the `shortcuts`: the band narrowed to the cells
/// the averaging reads, and the short face test of [`tight_entries`] (the same result; the
/// tests compare both).
#[allow(clippy::too_many_arguments)]
fn smooth(
    mesh: &Mesh,
    normals: &mut [Vec3],
    features: &[u32],
    blocks: &TriangleBlocks,
    radius: f32,
    max_edge: f64,
    progress: &dyn Progress,
    shortcuts: bool,
) -> (usize, usize) {
    if features.is_empty() || radius.is_nan() || radius <= 0.0 {
        return (0, 0);
    }
    progress.phase("smoothing: band", Some(mesh.positions.len() as u64));
    let mut band = band::find(mesh, features, radius);
    let feature_grid = FeatureGrid::build(mesh, features, &band.grid);
    let cells = CandidateCells::find(&band);
    let dist2 = feature_distances2(mesh, &band, &feature_grid, radius);
    let limit2 = 4.0 * radius * radius;
    let active = cells.active(&dist2, limit2);
    if shortcuts {
        let active_cells: Vec<u32> = active.iter().map(|&w| cells.cell(w)).collect();
        band.narrow(&active_cells);
    }
    progress.phase("smoothing: surfels", None);
    let any_large = max_edge > 0.5 * radius as f64;
    let faces = Faces::build(mesh, &band, blocks, radius, any_large, shortcuts);
    progress.phase("smoothing: average", Some(band.candidates.len() as u64));
    let smoothed = average(
        mesh, normals, &band, &faces, &cells, &active, &dist2, radius,
    );
    let count = smoothed.len();
    let were_zero = write_directions(normals, &smoothed);
    progress.advance(band.candidates.len() as u64);
    (count, were_zero)
}

/// Writes the `(vertex, direction)` pairs (each vertex at most once) into `normals`; returns
/// how many of the replaced normals were zero. The vertices are split into one range per
/// thread, each writing its own slice from a scan of all pairs: the pairs come in cell order,
/// so a single writer was a sequential section of random writes.
fn write_directions(normals: &mut [Vec3], smoothed: &[(u32, Vec3)]) -> usize {
    let groups = rayon::current_num_threads()
        .min(smoothed.len() >> 15)
        .max(1);
    write_directions_in(normals, smoothed, groups)
}

/// [`write_directions`] with the vertices split into `groups` ranges.
fn write_directions_in(normals: &mut [Vec3], smoothed: &[(u32, Vec3)], groups: usize) -> usize {
    let step = normals.len().div_ceil(groups).max(1);
    normals
        .par_chunks_mut(step)
        .enumerate()
        .map(|(k, out)| {
            let base = k * step;
            let mut were_zero = 0;
            for &(v, dir) in smoothed {
                // Vertices below `base` wrap to huge offsets: one test for both ends.
                if let Some(n) = out.get_mut((v as usize).wrapping_sub(base)) {
                    were_zero += (*n == Vec3::ZERO) as usize;
                    *n = dir;
                }
            }
            were_zero
        })
        .sum()
}

/// Lanes of the averaging loops: independent partial sums, combined in a fixed order.
const LANES: usize = lanes::N;

/// Per-thread buffers of the averaging, reused from cell to cell.
#[derive(Default)]
struct Scratch {
    surfels: Surfels,
    hits: Vec<u32>,
}

/// Corners of band cell `lin`.
fn cell_box(grid: &CellGrid, lin: u32) -> (Vec3, Vec3) {
    let c = grid.coords(lin);
    let b = 1.0 / grid.inv;
    let lo = Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) * b;
    (lo, lo + Vec3::splat(b))
}

/// The new direction of every candidate that gets one (within `2R` of a feature, some face in
/// its ball), processed one `active` band cell at a time; `dist2`: the squared feature
/// distances of the candidates.
#[allow(clippy::too_many_arguments)]
fn average(
    mesh: &Mesh,
    normals: &[Vec3],
    band: &Band,
    faces: &Faces,
    cells: &CandidateCells,
    active: &[usize],
    dist2: &[f32],
    radius: f32,
) -> Vec<(u32, Vec3)> {
    let cand = &band.candidates;
    let grid = &band.grid;
    let b = 1.0 / grid.inv;
    // Slack for the rounding of the cell computation.
    let reach2 = (radius + 1e-3 * b).powi(2);
    let inv_r2 = 1.0 / (radius * radius);
    let limit2 = 4.0 * radius * radius;
    active
        .par_iter()
        .map_init(Scratch::default, |s, &w| {
            let lin = cells.cell(w);
            let bx = cell_box(grid, lin);
            gather_surfels(&mut s.surfels, faces, grid, grid.coords(lin), bx, reach2);
            let mut out = Vec::new();
            let range = cells.range(w);
            for i in range.clone() {
                let d2 = dist2[i];
                if d2 >= limit2 {
                    continue;
                }
                // Candidates come in cell order, scattered over the vertex arrays.
                if let Some(&ahead) = cand[..range.end].get(i + 8) {
                    prefetch(&mesh.positions[ahead as u32 as usize]);
                    prefetch(&normals[ahead as u32 as usize]);
                }
                let v = cand[i] as u32;
                let p = mesh.positions[v as usize];
                let sum =
                    ball_sum(&s.surfels, p, inv_r2) + faces.large_sum(mesh, p, radius, &mut s.hits);
                let avg = sum.normalize_or_zero();
                if avg == Vec3::ZERO {
                    continue;
                }
                let t = smoothstep(radius, 2.0 * radius, d2.sqrt());
                let own = normals[v as usize];
                let dir = in_front((own * t + avg * (1.0 - t)).normalize_or_zero(), own);
                if dir != Vec3::ZERO {
                    out.push((v, dir));
                }
            }
            out
        })
        .flatten_iter()
        .collect()
}

/// A hint to fetch the cache line of `x` (no effect on any result).
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: prefetching is only a hint, and the address is that of a live value.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
            (x as *const T).cast(),
        )
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// `dir` mirrored at the tangent plane of the vertex normal `own` when it points behind it
/// (`dir·own < 0`), unchanged otherwise: a direction never more than 90° from the vertex normal
/// (see the module docs). Continuous: at `dir·own = 0` both sides agree, and straight into the
/// part becomes `own` itself.
fn in_front(dir: Vec3, own: Vec3) -> Vec3 {
    let behind = dir.dot(own);
    if behind < 0.0 {
        (dir - own * (2.0 * behind)).normalize_or_zero()
    } else {
        dir
    }
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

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
//!    `2R` of a feature vertex) and the corners of faces their balls can reach;
//! 2. **surfels**: the reached faces, small ones aggregated per cell of `R/4` into a surfel
//!    (area-weighted centroid, sum of unit normal × area); faces wider than `R/2` (only in
//!    meshes far coarser than the radius) are kept whole for a BVH closest-point query;
//! 3. **average**, cell by cell of the band grid: the feature vertices within `2R` and the
//!    surfels within `R` of the cell are gathered once into flat arrays, then for each
//!    candidate the distance `δ` to the nearest feature vertex and the ball average
//!    `Σ N_s·(1 − ρ²/R²)²` (ρ: distance to the surfel centroid) are plain loops over them. The
//!    direction is blended with the vertex normal by a smoothstep in `δ`: the full average
//!    within `R`, the plain vertex normal from `2R` on. Everywhere else the direction is the
//!    vertex normal unchanged — on a flat face exactly the face normal.
//!
//! Every sum runs over arrays in a fixed order (faces by id within a surfel, surfels by cell and
//! position), so the result is identical for any thread count.

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use solidtex_mesh::bvh::closest_point_on_triangle;
use solidtex_mesh::{Aabb, Mesh, Progress, TriangleBvh};

use crate::band::{self, Band, CellGrid, OUTSIDE};
use crate::lanes::{self, F8};
use crate::normals::face_unit_normal;

/// Surfel cells per band cell and axis: small faces are aggregated in cells of `R / 4`.
const SUB: f32 = 4.0;

/// Replaces `normals` near the sharp `features` by ball-averaged face normals of radius
/// `radius`; returns the number of vertices changed, and how many of them had a zero normal
/// (every new direction is non-zero).
pub(crate) fn smooth_near_features(
    mesh: &Mesh,
    normals: &mut [Vec3],
    features: &[u32],
    radius: f32,
    max_edge: f64,
    progress: &dyn Progress,
) -> (usize, usize) {
    if features.is_empty() || radius.is_nan() || radius <= 0.0 {
        return (0, 0);
    }
    progress.phase("smoothing: band", Some(mesh.positions.len() as u64));
    let band = band::find(mesh, features, radius);
    progress.phase("smoothing: surfels", None);
    let any_large = max_edge > 0.5 * radius as f64;
    let faces = Faces::build(mesh, &band, radius, any_large);
    progress.phase("smoothing: average", Some(band.candidates.len() as u64));
    let feature_grid = FeatureGrid::build(mesh, features, &band.grid);
    let smoothed = average(mesh, normals, &band, &faces, &feature_grid, radius);
    let count = smoothed.len();
    let mut were_zero = 0;
    for (v, dir) in smoothed {
        let n = &mut normals[v as usize];
        were_zero += (*n == Vec3::ZERO) as usize;
        *n = dir;
    }
    progress.advance(band.candidates.len() as u64);
    (count, were_zero)
}

/// Faces as the ball averages see them.
struct Faces {
    /// Surfels in band-cell order, structure of arrays.
    surfels: Surfels,
    /// Band cell index → range of its surfels.
    ranges: FxHashMap<u32, (u32, u32)>,
    /// Faces wider than `R/2`, with their ids (only in meshes coarser than `R/2`).
    large: Option<(TriangleBvh, Vec<u32>)>,
}

/// Surfel centroids and weighted normals (sum of unit normal × area), one array per coordinate
/// so the averaging loops are plain, vectorisable arithmetic.
#[derive(Debug, Default, Clone)]
struct Surfels {
    c: [Vec<f32>; 3],
    n: [Vec<f32>; 3],
}

impl Surfels {
    fn len(&self) -> usize {
        self.c[0].len()
    }
    fn clear(&mut self) {
        self.c.iter_mut().chain(&mut self.n).for_each(Vec::clear);
    }
    fn push(&mut self, c: Vec3, n: Vec3) {
        for a in 0..3 {
            self.c[a].push(c[a]);
            self.n[a].push(n[a]);
        }
    }
    fn extend_from(&mut self, other: &Surfels, i: usize) {
        for a in 0..3 {
            self.c[a].push(other.c[a][i]);
            self.n[a].push(other.n[a][i]);
        }
    }
    /// Pads to a multiple of [`LANES`] with entries too far away to count.
    fn pad(&mut self) {
        while !self.len().is_multiple_of(LANES) {
            self.push(Vec3::splat(FAR), Vec3::ZERO);
        }
    }
}

/// A coordinate no query point comes near (its square stays finite in `f32`).
const FAR: f32 = 1e18;

impl Faces {
    /// Collects the faces with a corner in reach: small ones into surfels keyed by
    /// `(band cell, sub-cell)`, large ones (all of them when `any_large`, since they may reach
    /// a ball from far away) into a BVH.
    fn build(mesh: &Mesh, band: &Band, radius: f32, any_large: bool) -> Self {
        let grid = &band.grid;
        let sub_inv = grid.inv * SUB;
        let large_spread2 = 0.25 * radius * radius;
        // (key << 32 | face) for small faces, face | LARGE for large ones.
        const LARGE: u64 = 1 << 63;
        let mut entries: Vec<u64> = (0..mesh.triangles.len() as u32)
            .into_par_iter()
            .with_min_len(4096)
            .filter_map(|t| {
                let tri = mesh.triangles[t as usize];
                let reached = tri.iter().any(|&v| band.class[v as usize] != OUTSIDE);
                if !reached && !any_large {
                    return None;
                }
                let p = tri.map(|v| mesh.positions[v as usize]);
                let c = (p[0] + p[1] + p[2]) / 3.0;
                let spread = p
                    .iter()
                    .map(|&q| (q - c).length_squared())
                    .fold(0.0, f32::max);
                if spread > large_spread2 {
                    return Some(LARGE | t as u64);
                }
                if !reached {
                    return None;
                }
                let lin = grid
                    .index(grid.cell(c))
                    .filter(|&l| band.centroid_in_reach(l))?;
                let s = c * sub_inv;
                let sub = |a: usize| band::floor(s[a]).rem_euclid(SUB as i32) as u32;
                let key = (lin << 6) | (sub(2) << 4) | (sub(1) << 2) | sub(0);
                Some(((key as u64) << 32) | t as u64)
            })
            .collect();
        // Ascending in face id already: a stable sort by key gives (key, face) order, with the
        // large faces (top bit) last.
        band::sort_by_high_word(&mut entries, 32);
        let split = entries.partition_point(|&e| e & LARGE == 0);
        let large_ids: Vec<u32> = entries[split..].iter().map(|&e| e as u32).collect();
        let (surfels, ranges) = surfels(mesh, &entries[..split]);
        let large = (!large_ids.is_empty()).then(|| {
            let sub = Mesh::new(
                mesh.positions.clone(),
                large_ids
                    .iter()
                    .map(|&t| mesh.triangles[t as usize])
                    .collect(),
            );
            (TriangleBvh::build(&sub), large_ids)
        });
        Faces {
            surfels,
            ranges,
            large,
        }
    }

    /// Kernel-weighted sum over the large faces within `radius` of `p` (weight
    /// `min(area, πR²)·(1 − ρ²/R²)²`, ρ: distance to the closest point), in face-id order.
    fn large_sum(&self, mesh: &Mesh, p: Vec3, radius: f32, hits: &mut Vec<u32>) -> Vec3 {
        let Some((bvh, ids)) = &self.large else {
            return Vec3::ZERO;
        };
        let (pd, r2) = (p.as_dvec3(), (radius as f64).powi(2));
        let area_cap = std::f64::consts::PI * r2;
        hits.clear();
        let pr = Vec3::splat(radius);
        bvh.for_each_in_aabb(
            &Aabb {
                min: p - pr,
                max: p + pr,
            },
            |k| hits.push(ids[k as usize]),
        );
        hits.sort_unstable(); // summation order independent of the BVH layout
        let mut sum = DVec3::ZERO;
        for &t in hits.iter() {
            let [a, b, c] = mesh.corners_f64(t as usize);
            let q = (closest_point_on_triangle(pd, a, b, c).0 - pd).length_squared() / r2;
            let Some(n) = face_unit_normal(mesh, t as usize) else {
                continue;
            };
            if q < 1.0 {
                let area = 0.5 * (b - a).cross(c - a).length();
                sum += n * (area.min(area_cap) * (1.0 - q) * (1.0 - q));
            }
        }
        sum.as_vec3()
    }
}

/// Aggregates the sorted `(key << 32 | face)` entries into surfels (faces summed in id order, in
/// `f64`), and the range of surfels of every band cell (`key >> 6`).
fn surfels(mesh: &Mesh, entries: &[u64]) -> (Surfels, FxHashMap<u32, (u32, u32)>) {
    let key = |i: usize| (entries[i] >> 32) as u32;
    let mut starts: Vec<usize> = (0..entries.len())
        .into_par_iter()
        .with_min_len(4096)
        .filter(|&i| i == 0 || key(i) != key(i - 1))
        .collect();
    starts.push(entries.len());
    let built: Vec<(u32, Vec3, Vec3)> = starts
        .par_windows(2)
        .with_min_len(256)
        .filter_map(|w| {
            let (mut normal, mut centroid, mut area_sum) = (DVec3::ZERO, DVec3::ZERO, 0.0);
            for &e in &entries[w[0]..w[1]] {
                let t = e as u32 as usize;
                let corners = mesh.corners_f64(t);
                let n = mesh.triangle_normal_f64(t);
                let area = 0.5 * n.length();
                if !(area > 0.0 && area.is_finite()) {
                    continue;
                }
                normal += n * 0.5; // unit normal × area
                centroid += (corners[0] + corners[1] + corners[2]) * (area / 3.0);
                area_sum += area;
            }
            (area_sum > 0.0).then(|| {
                (
                    key(w[0]) >> 6,
                    (centroid / area_sum).as_vec3(),
                    normal.as_vec3(),
                )
            })
        })
        .collect();
    let mut out = Surfels::default();
    let mut ranges = FxHashMap::default();
    let mut start = 0usize;
    for (i, (cell, c, n)) in built.iter().enumerate() {
        out.push(*c, *n);
        if i + 1 == built.len() || built[i + 1].0 != *cell {
            ranges.insert(*cell, (start as u32, i as u32 + 1));
            start = i + 1;
        }
    }
    (out, ranges)
}

/// Feature vertices bucketed in cells of twice the band cell (`≥ 2R`): the features within
/// `2R` of a band cell lie in the 27 buckets around it.
struct FeatureGrid {
    cells: FxHashMap<[i32; 3], (u32, u32)>,
    points: Vec<Vec3>,
}

impl FeatureGrid {
    fn build(mesh: &Mesh, features: &[u32], grid: &CellGrid) -> Self {
        let mut keyed: Vec<([i32; 3], u32)> = features
            .par_iter()
            .map(|&v| {
                (
                    grid.cell(mesh.positions[v as usize])
                        .map(|c| c.div_euclid(2)),
                    v,
                )
            })
            .collect();
        keyed.par_sort_unstable();
        let mut cells = FxHashMap::default();
        let mut start = 0usize;
        for i in 0..keyed.len() {
            if i + 1 == keyed.len() || keyed[i + 1].0 != keyed[i].0 {
                cells.insert(keyed[i].0, (start as u32, i as u32 + 1));
                start = i + 1;
            }
        }
        let points = keyed
            .iter()
            .map(|&(_, v)| mesh.positions[v as usize])
            .collect();
        FeatureGrid { cells, points }
    }
}

/// Per-thread gather buffers, reused from cell to cell.
#[derive(Default)]
struct Scratch {
    features: [Vec<f32>; 3],
    surfels: Surfels,
    hits: Vec<u32>,
}

/// The new direction of every candidate that gets one (within `2R` of a feature, some face in
/// its ball), processed one band cell at a time.
fn average(
    mesh: &Mesh,
    normals: &[Vec3],
    band: &Band,
    faces: &Faces,
    feature_grid: &FeatureGrid,
    radius: f32,
) -> Vec<(u32, Vec3)> {
    let cand = &band.candidates;
    let cell_of = |i: usize| (cand[i] >> 32) as u32;
    let mut starts: Vec<usize> = (0..cand.len())
        .into_par_iter()
        .with_min_len(4096)
        .filter(|&i| i == 0 || cell_of(i) != cell_of(i - 1))
        .collect();
    starts.push(cand.len());
    let grid = &band.grid;
    let b = 1.0 / grid.inv;
    // Slack for the rounding of the cell computation.
    let slack = 1e-3 * b;
    let (reach2, feature_reach2) = ((radius + slack).powi(2), (2.0 * radius + slack).powi(2));
    let inv_r2 = 1.0 / (radius * radius);
    let limit2 = 4.0 * radius * radius;
    starts
        .par_windows(2)
        .map_init(Scratch::default, |s, w| {
            let c = grid.coords(cell_of(w[0]));
            let lo = Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) * b;
            let hi = lo + Vec3::splat(b);
            let box_dist2 = |p: Vec3| (lo - p).max(p - hi).max(Vec3::ZERO).length_squared();
            gather_features(s, feature_grid, c, |p| box_dist2(p) < feature_reach2);
            let mut out = Vec::new();
            if s.features[0].is_empty() {
                return out;
            }
            gather_surfels(s, faces, grid, c, |p| box_dist2(p) < reach2);
            for &e in &cand[w[0]..w[1]] {
                let v = e as u32;
                let p = mesh.positions[v as usize];
                let d2 = nearest2(&s.features, p);
                if d2 >= limit2 {
                    continue;
                }
                let sum =
                    ball_sum(&s.surfels, p, inv_r2) + faces.large_sum(mesh, p, radius, &mut s.hits);
                let avg = sum.normalize_or_zero();
                if avg == Vec3::ZERO {
                    continue;
                }
                let t = smoothstep(radius, 2.0 * radius, d2.sqrt());
                let dir = (normals[v as usize] * t + avg * (1.0 - t)).normalize_or_zero();
                if dir != Vec3::ZERO {
                    out.push((v, dir));
                }
            }
            out
        })
        .flatten_iter()
        .collect()
}

fn gather_features(s: &mut Scratch, g: &FeatureGrid, c: [i32; 3], keep: impl Fn(Vec3) -> bool) {
    s.features.iter_mut().for_each(Vec::clear);
    let h = c.map(|x| x.div_euclid(2));
    for dz in -1..=1 {
        for dy in -1..=1 {
            for dx in -1..=1 {
                let Some(&(a, b)) = g.cells.get(&[h[0] + dx, h[1] + dy, h[2] + dz]) else {
                    continue;
                };
                for &p in &g.points[a as usize..b as usize] {
                    if keep(p) {
                        for k in 0..3 {
                            s.features[k].push(p[k]);
                        }
                    }
                }
            }
        }
    }
    while !s.features[0].len().is_multiple_of(LANES) {
        s.features.iter_mut().for_each(|f| f.push(FAR));
    }
}

fn gather_surfels(
    s: &mut Scratch,
    faces: &Faces,
    grid: &CellGrid,
    c: [i32; 3],
    keep: impl Fn(Vec3) -> bool,
) {
    s.surfels.clear();
    for dz in -1..=1 {
        for dy in -1..=1 {
            for dx in -1..=1 {
                let Some(lin) = grid.index([c[0] + dx, c[1] + dy, c[2] + dz]) else {
                    continue;
                };
                let Some(&(a, b)) = faces.ranges.get(&lin) else {
                    continue;
                };
                let all = &faces.surfels;
                for i in a as usize..b as usize {
                    if keep(Vec3::new(all.c[0][i], all.c[1][i], all.c[2][i])) {
                        s.surfels.extend_from(all, i);
                    }
                }
            }
        }
    }
    s.surfels.pad();
}

/// Lanes of the averaging loops: independent partial sums, combined in a fixed order.
const LANES: usize = lanes::N;

/// Squared distance from `p` to the nearest of the (padded) points (the AVX2 copy when the CPU
/// has it: same bits, see [`lanes::avx2`]).
fn nearest2(pts: &[Vec<f32>; 3], p: Vec3) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if lanes::avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time just above).
        return unsafe { nearest2_avx2(pts, p) };
    }
    nearest2_generic(pts, p)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn nearest2_avx2(pts: &[Vec<f32>; 3], p: Vec3) -> f32 {
    nearest2_generic(pts, p)
}

#[inline(always)] // into both copies of `nearest2`
fn nearest2_generic(pts: &[Vec<f32>; 3], p: Vec3) -> f32 {
    let mut best = F8::splat(f32::INFINITY);
    for i in (0..pts[0].len()).step_by(LANES) {
        // Spelled out per axis: `[0, 1, 2].map(..)` does not fully inline into SIMD code.
        let (dx, dy, dz) = (
            F8::load(&pts[0], i) - p.x,
            F8::load(&pts[1], i) - p.y,
            F8::load(&pts[2], i) - p.z,
        );
        best = best.min(dx * dx + dy * dy + dz * dz);
    }
    best.0.iter().copied().fold(f32::INFINITY, f32::min)
}

/// `Σ N_s·(1 − ρ²/R²)²` over the (padded) surfels with `ρ < R` (the AVX2 copy when the CPU
/// has it: same bits, see [`lanes::avx2`]).
fn ball_sum(s: &Surfels, p: Vec3, inv_r2: f32) -> Vec3 {
    #[cfg(target_arch = "x86_64")]
    if lanes::avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time just above).
        return unsafe { ball_sum_avx2(s, p, inv_r2) };
    }
    ball_sum_generic(s, p, inv_r2)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn ball_sum_avx2(s: &Surfels, p: Vec3, inv_r2: f32) -> Vec3 {
    ball_sum_generic(s, p, inv_r2)
}

#[inline(always)] // into both copies of `ball_sum`
fn ball_sum_generic(s: &Surfels, p: Vec3, inv_r2: f32) -> Vec3 {
    let zero = F8::splat(0.0);
    let mut acc = [zero; 3];
    for i in (0..s.len()).step_by(LANES) {
        // Spelled out per axis: `[0, 1, 2].map(..)` does not fully inline into SIMD code.
        let (dx, dy, dz) = (
            F8::load(&s.c[0], i) - p.x,
            F8::load(&s.c[1], i) - p.y,
            F8::load(&s.c[2], i) - p.z,
        );
        let q = (dx * dx + dy * dy + dz * dz) * inv_r2;
        let u = F8::splat(1.0) - q;
        let w = q.lt(F8::splat(1.0)).select(u * u, zero);
        acc[0] = acc[0] + w * F8::load(&s.n[0], i);
        acc[1] = acc[1] + w * F8::load(&s.n[1], i);
        acc[2] = acc[2] + w * F8::load(&s.n[2], i);
    }
    Vec3::new(acc[0].sum(), acc[1].sum(), acc[2].sum())
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 copies of the averaging loops give exactly the generic copies' results.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_loops_are_bit_identical() {
        if !lanes::avx2() {
            return; // nothing to compare on this CPU
        }
        let mut s = Surfels::default();
        let mut pts: [Vec<f32>; 3] = Default::default();
        for i in 0..203u32 {
            let t = i as f32;
            let c = Vec3::new((t * 0.37).sin(), (t * 0.11).cos(), (t * 0.05).sin() * 0.4);
            s.push(c, Vec3::new(c.y, -c.x, 1.0 + 0.1 * t.sin()));
            for a in 0..3 {
                pts[a].push(c[a] * 1.7);
            }
        }
        s.pad();
        while !pts[0].len().is_multiple_of(LANES) {
            pts.iter_mut().for_each(|f| f.push(FAR));
        }
        for q in [
            Vec3::ZERO,
            Vec3::new(0.3, -0.2, 0.1),
            Vec3::new(-0.7, 0.5, -0.2),
        ] {
            // SAFETY: AVX2 is available (checked above).
            let (b, n) = unsafe { (ball_sum_avx2(&s, q, 1.9), nearest2_avx2(&pts, q)) };
            let a = ball_sum_generic(&s, q, 1.9);
            assert_eq!(
                a.to_array().map(f32::to_bits),
                b.to_array().map(f32::to_bits)
            );
            assert_ne!(a, Vec3::ZERO);
            assert_eq!(nearest2_generic(&pts, q).to_bits(), n.to_bits());
        }
    }
}

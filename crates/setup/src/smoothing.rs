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

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use solidtex_mesh::bvh::closest_point_on_triangle;
use solidtex_mesh::{Aabb, Mesh, Progress, TriangleBvh};

use crate::band::{self, Band, CellGrid, OUTSIDE};
use crate::blocks::TriangleBlocks;
use crate::lanes::{self, F8};
use crate::normals::face_unit_normal;
use crate::radix;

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

/// Faces as the ball averages see them.
struct Faces {
    /// Surfels in band-cell order.
    surfels: Vec<Surfel>,
    /// The same, one array per coordinate (the AVX2 gather reads eight at a time).
    soa: Surfels,
    /// Band cell index → range of its surfels.
    ranges: SurfelIndex,
    /// Faces wider than `R/2`, with their ids (only in meshes coarser than `R/2`).
    large: Option<(TriangleBvh, Vec<u32>)>,
}

/// A surfel as built: its band cell, the area-weighted centroid of its faces and their weighted
/// normal (sum of unit normal × area). One record per surfel, so a gather reads one cache line
/// where it would read six arrays.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Surfel {
    cell: u32,
    c: Vec3,
    n: Vec3,
}

/// Gathered surfel centroids and weighted normals, one array per coordinate so the averaging
/// loops are plain, vectorisable arithmetic.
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
    /// Appends the surfels of `src` whose centroid passes `keep`, in order (branch-free: every
    /// one is written, the kept ones advance the end).
    fn extend_kept(&mut self, src: &[Surfel], keep: impl Fn(Vec3) -> bool) {
        let start = self.len();
        let count = src.len();
        for v in self.c.iter_mut().chain(&mut self.n) {
            v.resize(start + count, 0.0);
        }
        // Six slices of exactly `count` entries: the loop below indexes them without bounds
        // checks (they were most of its instructions).
        let [dx, dy, dz] = self.c.each_mut().map(|v| &mut v[start..]);
        let [dnx, dny, dnz] = self.n.each_mut().map(|v| &mut v[start..]);
        let mut n = 0;
        for (i, s) in src.iter().enumerate() {
            // `n ≤ i < count`, so `min` changes nothing; it shows the compiler that `n < count`.
            let j = n.min(i).min(count - 1);
            dx[j] = s.c.x;
            dy[j] = s.c.y;
            dz[j] = s.c.z;
            dnx[j] = s.n.x;
            dny[j] = s.n.y;
            dnz[j] = s.n.z;
            n += keep(s.c) as usize;
        }
        for v in self.c.iter_mut().chain(&mut self.n) {
            v.truncate(start + n);
        }
    }
    /// The records' centroids and normals as arrays (filled in parallel).
    fn of(src: &[Surfel]) -> Self {
        let mut out = Surfels::default();
        for v in out.c.iter_mut().chain(&mut out.n) {
            v.resize(src.len(), 0.0);
        }
        const STEP: usize = 4096;
        let [cx, cy, cz] = out.c.each_mut().map(|v| v.par_chunks_mut(STEP));
        let [nx, ny, nz] = out.n.each_mut().map(|v| v.par_chunks_mut(STEP));
        (src.par_chunks(STEP), cx, cy, cz, nx, ny, nz)
            .into_par_iter()
            .for_each(|(src, cx, cy, cz, nx, ny, nz)| {
                for (i, s) in src.iter().enumerate() {
                    (cx[i], cy[i], cz[i]) = (s.c.x, s.c.y, s.c.z);
                    (nx[i], ny[i], nz[i]) = (s.n.x, s.n.y, s.n.z);
                }
            });
        out
    }

    /// [`Surfels::extend_kept`] of `src[range]` with `keep` = "the centroid is nearer than
    /// `√reach2` to the box `lo..hi`" ([`box_dist2`]), eight surfels at a time: the same
    /// comparisons on the same `f32` values, so the same surfels in the same order.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn extend_near_box_avx2(
        &mut self,
        src: &Surfels,
        range: std::ops::Range<usize>,
        (lo, hi): (Vec3, Vec3),
        reach2: f32,
    ) {
        use std::arch::x86_64::*;
        let start = self.len();
        let end = range.end;
        assert!(src.c.iter().chain(&src.n).all(|v| v.len() >= end));
        for v in self.c.iter_mut().chain(&mut self.n) {
            v.reserve(range.len() + LANES);
        }
        let (lov, hiv) = (
            [lo.x, lo.y, lo.z].map(|x| _mm256_set1_ps(x)),
            [hi.x, hi.y, hi.z].map(|x| _mm256_set1_ps(x)),
        );
        let (r2, zero) = (_mm256_set1_ps(reach2), _mm256_setzero_ps());
        let mut n = 0; // kept so far
        let mut i = range.start;
        while i + LANES <= end {
            // SAFETY: `i + 8 ≤ end ≤` every source array's length (asserted above).
            let load = |v: &Vec<f32>| unsafe { _mm256_loadu_ps(v.as_ptr().add(i)) };
            // `box_dist2`'s operations in its order: per axis `max(max(lo − p, p − hi), 0)`
            // (`maxps` keeps its first operand exactly where it is greater, as `Vec3::max`),
            // then `(dx² + dy²) + dz²`.
            let d = |a: usize| {
                let p = load(&src.c[a]);
                let m = _mm256_max_ps(_mm256_sub_ps(lov[a], p), _mm256_sub_ps(p, hiv[a]));
                _mm256_max_ps(m, zero)
            };
            let (dx, dy, dz) = (d(0), d(1), d(2));
            let d2 = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
                _mm256_mul_ps(dz, dz),
            );
            let m = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(d2, r2)) as usize;
            if m != 0 {
                // SAFETY: the table row holds eight `u32`.
                let idx = unsafe { _mm256_loadu_si256(COMPRESS[m].as_ptr().cast()) };
                for (dst, from) in self
                    .c
                    .iter_mut()
                    .chain(&mut self.n)
                    .zip(src.c.iter().chain(&src.n))
                {
                    let v = _mm256_permutevar8x32_ps(load(from), idx);
                    // SAFETY: `start + n + 8 ≤ start + range.len() + 8` is within the capacity
                    // reserved above (`n ≤ i − range.start`); only the first `n` written
                    // entries become part of the array.
                    unsafe { _mm256_storeu_ps(dst.as_mut_ptr().add(start + n), v) };
                }
                n += m.count_ones() as usize;
            }
            i += LANES;
        }
        // SAFETY: the entries below `start + n` are written (above) and `f32` has no drop.
        for v in self.c.iter_mut().chain(&mut self.n) {
            unsafe { v.set_len(start + n) };
        }
        for j in i..end {
            let c = Vec3::new(src.c[0][j], src.c[1][j], src.c[2][j]);
            if box_dist2(c, lo, hi) < reach2 {
                self.push(c, Vec3::new(src.n[0][j], src.n[1][j], src.n[2][j]));
            }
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

/// For each 8-bit mask, the indices of its set bits first (ascending): the lane permutation
/// that packs the kept lanes of a vector to its front.
#[cfg(target_arch = "x86_64")]
const COMPRESS: [[u32; 8]; 256] = {
    let mut t = [[0u32; 8]; 256];
    let mut m = 0;
    while m < 256 {
        let (mut k, mut b) = (0, 0);
        while b < 8 {
            if (m >> b) & 1 == 1 {
                t[m][k] = b as u32;
                k += 1;
            }
            b += 1;
        }
        m += 1;
    }
    t
};

/// Squared distance from `p` to the box `lo..hi` (zero inside).
#[inline(always)]
fn box_dist2(p: Vec3, lo: Vec3, hi: Vec3) -> f32 {
    (lo - p).max(p - hi).max(Vec3::ZERO).length_squared()
}

impl Faces {
    /// Collects the faces with a corner in reach: small ones with their centroid in a centroid
    /// cell of the band into surfels keyed by `(band cell, sub-cell)`, large ones (all of them
    /// when `any_large`, since they may reach a ball from far away) into a BVH. Without large
    /// faces, only the triangle blocks whose box may hold such a centroid are read.
    fn build(
        mesh: &Mesh,
        band: &Band,
        blocks: &TriangleBlocks,
        radius: f32,
        any_large: bool,
        shortcuts: bool,
    ) -> Self {
        let grid = &band.grid;
        let sub_inv = grid.inv * SUB;
        let large_spread2 = 0.25 * radius * radius;
        // (key << 32 | face) for small faces, face | LARGE for large ones.
        const LARGE: u64 = 1 << 63;
        let boxes = blocks.boxes();
        let triangles = mesh.triangles.len();
        // Without long edges, a block inside `|x| ≤ 10⁴·R` holds no large face: every corner is
        // within `R/3` of its face's exact centroid, and the `f32` rounding of the centroid and
        // of the spread stays below `10⁻²·R` there, so the spread stays below `(R/2)²`. Such a
        // block is read only when the centroid of one of its faces can be in a kept centroid
        // cell; others (and every block when there are long edges) whenever a corner may be in
        // reach.
        let tight_limit = 1.0e4 * radius;
        let tight = |b: &Aabb| {
            shortcuts && !any_large && b.min.abs().max(b.max.abs()).max_element() <= tight_limit
        };
        let near = |b: &Aabb, tight: bool| {
            if any_large {
                true
            } else if tight {
                band.box_may_hold_kept_centroids(b)
            } else {
                band.box_may_reach(b)
            }
        };
        assert_eq!(boxes.len(), triangles.div_ceil(TriangleBlocks::SIZE));
        let entry = |t: u32| {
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
        };
        // Blocks in order and faces in order within them: the entries come ascending in face id.
        // Kept in parts of 64 blocks: the sort reads them (no serial concatenation).
        let block_ids: Vec<usize> = (0..boxes.len()).collect();
        let parts: Vec<Vec<u64>> = block_ids
            .par_chunks(64)
            .map(|bs| {
                let mut out = Vec::new();
                for &b in bs {
                    let is_tight = tight(&boxes[b]);
                    if !near(&boxes[b], is_tight) {
                        continue;
                    }
                    out.reserve(TriangleBlocks::SIZE);
                    let faces = blocks.triangles(b, triangles);
                    if is_tight {
                        tight_entries(mesh, band, sub_inv, faces, &mut out);
                        debug_assert!(blocks.triangles(b, triangles).all(|t| {
                            let p = mesh.corners(t);
                            let c = (p[0] + p[1] + p[2]) / 3.0;
                            p.iter().all(|&q| (q - c).length_squared() <= large_spread2)
                        }));
                    } else {
                        out.extend(faces.filter_map(|t| entry(t as u32)));
                    }
                }
                out
            })
            .collect();
        // Ascending in face id already: a stable sort by key gives (key, face) order, with the
        // large faces (top bit) last. Small-face keys are below `cells << 6`, so without large
        // faces fewer key bits (radix passes) suffice.
        let key_bits = if any_large {
            32
        } else {
            32 - ((grid.cells() << 6) as u32 - 1).leading_zeros()
        };
        let entries = radix::sort_parts_by_high_word(&parts, key_bits);
        drop(parts);
        let split = entries.partition_point(|&e| e & LARGE == 0);
        let large_ids: Vec<u32> = entries[split..].iter().map(|&e| e as u32).collect();
        let (surfels, ranges) = surfels(mesh, &entries[..split], grid);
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
        let soa = Surfels::of(&surfels);
        Faces {
            surfels,
            soa,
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

/// The `(key << 32 | face)` entries of the small faces `faces` (a block without large faces,
/// inside `|x| ≤ 10⁴·R`) with a corner in reach and their centroid in a kept centroid cell, in
/// face order: the entries [`Faces::build`]'s general test gives there, in fewer steps. The
/// band cell is the sub-cell index shifted by two bits: `c · (4·inv)` is `4·(c · inv)` exactly
/// (a power-of-two scaling), and `⌊⌊4y⌋ / 4⌋ = ⌊y⌋`, with `|4y| < 2³¹` this close to the
/// origin (`inv ≤ 1/R`).
fn tight_entries(
    mesh: &Mesh,
    band: &Band,
    sub_inv: f32,
    faces: std::ops::Range<usize>,
    out: &mut Vec<u64>,
) {
    let grid = &band.grid;
    let (positions, class) = (&mesh.positions[..], &band.class[..]);
    for (t, tri) in mesh.triangles[faces.clone()].iter().enumerate() {
        let t = faces.start + t;
        let p = tri.map(|v| positions[v as usize]);
        let c = (p[0] + p[1] + p[2]) / 3.0;
        let s = c * sub_inv;
        let f = [floor_small(s.x), floor_small(s.y), floor_small(s.z)];
        let Some(lin) = grid.index(f.map(|x| x >> 2)) else {
            continue;
        };
        if !band.centroid_in_reach(lin) {
            continue;
        }
        if tri.iter().all(|&v| class[v as usize] == OUTSIDE) {
            continue;
        }
        let sub = f.map(|x| (x & 3) as u32);
        let key = (lin << 6) | (sub[2] << 4) | (sub[1] << 2) | sub[0];
        out.push(((key as u64) << 32) | t as u64);
    }
}

/// [`band::floor`] of an `x` with `|x| < 2³⁰` (the sub-cell coordinates of a tight block,
/// `|x| ≤ 4·10⁴`): the conversion needs no saturation.
#[inline(always)]
fn floor_small(x: f32) -> i32 {
    debug_assert!(x.abs() < 1.0e9, "{x}");
    // SAFETY: `x` is finite and far inside the `i32` range (see above).
    let t: i32 = unsafe { x.to_int_unchecked() };
    t - ((t as f32) > x) as i32
}

/// The surfels of any run of consecutive band cells (by linear index) as one range of the
/// cell-ordered surfel arrays: a bitmap of the cells that have surfels, its rank per 64-bit word,
/// and the first surfel of each such cell. A gather reads the three cells `x − 1 ..= x + 1` of a
/// grid row with two rank queries instead of three hash lookups; the surfels come out in the
/// same order (cell by cell, each cell's in array order).
struct SurfelIndex {
    /// Bit per grid cell: the cell has surfels.
    bits: Vec<u64>,
    /// Set bits in the words before each word.
    word_rank: Vec<u32>,
    /// Index of the first surfel of the `r`-th cell with surfels; one more entry, the total.
    starts: Vec<u32>,
}

impl SurfelIndex {
    /// From the (ascending) band cell of every surfel.
    fn build(cells: impl Iterator<Item = u32>, grid_cells: usize) -> Self {
        let mut bits = vec![0u64; grid_cells.div_ceil(64) + 1];
        let mut starts = Vec::new();
        let mut prev = None;
        let mut total = 0u32;
        for cell in cells {
            if prev != Some(cell) {
                bits[(cell >> 6) as usize] |= 1 << (cell & 63);
                starts.push(total);
                prev = Some(cell);
            }
            total += 1;
        }
        starts.push(total);
        let mut word_rank = Vec::with_capacity(bits.len());
        let mut rank = 0u32;
        for w in &bits {
            word_rank.push(rank);
            rank += w.count_ones();
        }
        SurfelIndex {
            bits,
            word_rank,
            starts,
        }
    }

    /// Number of cells with surfels below cell `lin` (`lin ≤` the grid's cell count).
    #[inline]
    fn rank(&self, lin: u32) -> usize {
        let w = (lin >> 6) as usize;
        let below = self.bits[w] & ((1u64 << (lin & 63)) - 1);
        (self.word_rank[w] + below.count_ones()) as usize
    }

    /// The surfels of cells `lo ..= hi`, as an index range.
    #[inline]
    fn range(&self, lo: u32, hi: u32) -> std::ops::Range<usize> {
        self.starts[self.rank(lo)] as usize..self.starts[self.rank(hi + 1)] as usize
    }
}

/// Aggregates the sorted `(key << 32 | face)` entries into surfels (faces summed in id order, in
/// `f64`), and the index of the surfels of every band cell (`key >> 6`).
fn surfels(mesh: &Mesh, entries: &[u64], grid: &CellGrid) -> (Vec<Surfel>, SurfelIndex) {
    let key = |i: usize| (entries[i] >> 32) as u32;
    // Per chunk, then joined: a parallel `filter` collect costs more than the scan itself.
    let mut starts: Vec<usize> = (0..entries.len())
        .step_by(1 << 14)
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|lo| {
            let hi = (lo + (1 << 14)).min(entries.len());
            (lo..hi)
                .filter(|&i| i == 0 || key(i) != key(i - 1))
                .collect::<Vec<usize>>()
        })
        .collect::<Vec<_>>()
        .concat();
    starts.push(entries.len());
    // Indexed (one record per key, written in place by every thread); keys whose faces all
    // have zero area are marked and removed after (a `filter_map` collect appends the threads'
    // pieces on one thread).
    const EMPTY: u32 = u32::MAX;
    let mut built: Vec<Surfel> = starts
        .par_windows(2)
        .with_min_len(256)
        .map(|w| {
            let (mut normal, mut centroid, mut area_sum) = (DVec3::ZERO, DVec3::ZERO, 0.0);
            for i in w[0]..w[1] {
                // The faces come in cell order, scattered over the mesh.
                prefetch_face(mesh, entries, i);
                let t = entries[i] as u32 as usize;
                // `Mesh::corners_f64` and `Mesh::triangle_normal_f64`, with the corners read
                // once.
                let [a, b, c] = mesh.triangles[t].map(|v| mesh.positions[v as usize].as_dvec3());
                let n = (b - a).cross(c - a);
                let area = 0.5 * n.length();
                if !(area > 0.0 && area.is_finite()) {
                    continue;
                }
                normal += n * 0.5; // unit normal × area
                centroid += (a + b + c) * (area / 3.0);
                area_sum += area;
            }
            let cell = if area_sum > 0.0 {
                key(w[0]) >> 6
            } else {
                EMPTY
            };
            Surfel {
                cell,
                c: (centroid / area_sum).as_vec3(),
                n: normal.as_vec3(),
            }
        })
        .collect();
    if built.par_iter().any(|s| s.cell == EMPTY) {
        built.retain(|s| s.cell != EMPTY);
    }
    let index = SurfelIndex::build(built.iter().map(|s| s.cell), grid.cells());
    (built, index)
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

/// Prefetch hints for the aggregation's face accesses: the triangle of the face eight entries
/// ahead, the corners of the one four ahead.
#[inline(always)]
fn prefetch_face(mesh: &Mesh, entries: &[u64], i: usize) {
    if let Some(&e) = entries.get(i + 8) {
        prefetch(&mesh.triangles[e as u32 as usize]);
    }
    if let Some(&e) = entries.get(i + 4) {
        for &v in &mesh.triangles[e as u32 as usize] {
            prefetch(&mesh.positions[v as usize]);
        }
    }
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
    /// The band cell the features below were gathered for.
    cell: Option<u32>,
    features: [Vec<f32>; 3],
    /// The feature bucket the pool below was gathered around, and the features of its 27
    /// neighbouring buckets in gather order, unfiltered: consecutive band cells mostly share
    /// the bucket, so the hash lookups are done once per bucket.
    feature_bucket: Option<[i32; 3]>,
    feature_pool: Vec<Vec3>,
    surfels: Surfels,
    hits: Vec<u32>,
}

/// The candidates grouped by band cell: `starts[w] .. starts[w + 1]` are the candidates of
/// the `w`-th cell that has any, `cells[w]` its linear index.
struct CandidateCells {
    starts: Vec<usize>,
    cells: Vec<u32>,
}

impl CandidateCells {
    fn find(band: &Band) -> Self {
        let cand = &band.candidates[..];
        let cell_of = |i: usize| (cand[i] >> 32) as u32;
        let mut starts: Vec<usize> = (0..cand.len())
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| i == 0 || cell_of(i) != cell_of(i - 1))
            .collect();
        let cells = starts.iter().map(|&i| cell_of(i)).collect();
        starts.push(cand.len());
        CandidateCells { starts, cells }
    }

    /// Linear index of the `w`-th cell.
    fn cell(&self, w: usize) -> u32 {
        self.cells[w]
    }

    /// The candidate index range of the `w`-th cell.
    fn range(&self, w: usize) -> std::ops::Range<usize> {
        self.starts[w]..self.starts[w + 1]
    }

    /// The cells (ascending `w`) with a candidate whose squared feature distance is below
    /// `limit2`.
    fn active(&self, dist2: &[f32], limit2: f32) -> Vec<usize> {
        (0..self.cells.len())
            .into_par_iter()
            .with_min_len(64)
            .filter(|&w| dist2[self.range(w)].iter().any(|&d2| d2 < limit2))
            .collect()
    }
}

/// Every candidate's squared distance to the nearest feature vertex within `2R` of its band
/// cell (infinity when there is none; `4R²` or more means "none within `2R`"), in candidate
/// order. Only the distances are kept: keeping the positions too (a 4× larger fresh array, so
/// `average` reads them in sequence) measured slower than reading them again there.
fn feature_distances2(
    mesh: &Mesh,
    band: &Band,
    feature_grid: &FeatureGrid,
    radius: f32,
) -> Vec<f32> {
    let grid = &band.grid;
    let b = 1.0 / grid.inv;
    // Slack for the rounding of the cell computation.
    let feature_reach2 = (2.0 * radius + 1e-3 * b).powi(2);
    let cand = &band.candidates;
    cand.par_iter()
        .enumerate()
        .with_min_len(1024)
        .map_init(Scratch::default, |s, (i, &e)| {
            let lin = (e >> 32) as u32;
            if s.cell != Some(lin) {
                let (lo, hi) = cell_box(grid, lin);
                let box_dist2 = |p: Vec3| (lo - p).max(p - hi).max(Vec3::ZERO).length_squared();
                gather_features(s, feature_grid, grid.coords(lin), |p| {
                    box_dist2(p) < feature_reach2
                });
                s.cell = Some(lin);
            }
            // Candidates come in cell order, scattered over the vertex array.
            if let Some(&ahead) = cand.get(i + 8) {
                prefetch(&mesh.positions[ahead as u32 as usize]);
            }
            if s.features[0].is_empty() {
                return f32::INFINITY;
            }
            nearest2(&s.features, mesh.positions[e as u32 as usize])
        })
        .collect()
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
            gather_surfels(s, faces, grid, grid.coords(lin), bx, reach2);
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

fn gather_features(s: &mut Scratch, g: &FeatureGrid, c: [i32; 3], keep: impl Fn(Vec3) -> bool) {
    let h = c.map(|x| x.div_euclid(2));
    if s.feature_bucket != Some(h) {
        s.feature_pool.clear();
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(&(a, b)) = g.cells.get(&[h[0] + dx, h[1] + dy, h[2] + dz]) {
                        s.feature_pool
                            .extend_from_slice(&g.points[a as usize..b as usize]);
                    }
                }
            }
        }
        s.feature_bucket = Some(h);
    }
    s.features.iter_mut().for_each(Vec::clear);
    for &p in &s.feature_pool {
        if keep(p) {
            for k in 0..3 {
                s.features[k].push(p[k]);
            }
        }
    }
    while !s.features[0].len().is_multiple_of(LANES) {
        s.features.iter_mut().for_each(|f| f.push(FAR));
    }
}

/// Gathers into `s.surfels` the surfels of the 27 cells around cell `c` whose centroid is
/// nearer than `√reach2` to the box `bx` (cell by cell, each in array order), padded.
fn gather_surfels(
    s: &mut Scratch,
    faces: &Faces,
    grid: &CellGrid,
    c: [i32; 3],
    bx: (Vec3, Vec3),
    reach2: f32,
) {
    let avx2 = lanes::avx2();
    s.surfels.clear();
    // The cells x − 1 ..= x + 1 inside the grid: consecutive linear indices in every row.
    let x0 = (c[0] - 1).max(grid.origin[0]);
    let x1 = (c[0] + 1).min(grid.origin[0] + grid.dims[0] - 1);
    for dz in -1..=1 {
        for dy in -1..=1 {
            let (Some(lo), Some(hi)) = (
                grid.index([x0, c[1] + dy, c[2] + dz]),
                grid.index([x1, c[1] + dy, c[2] + dz]),
            ) else {
                continue;
            };
            let range = faces.ranges.range(lo, hi);
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: the CPU supports AVX2 (checked above).
                unsafe {
                    s.surfels
                        .extend_near_box_avx2(&faces.soa, range, bx, reach2)
                };
                continue;
            }
            let _ = avx2;
            s.surfels
                .extend_kept(&faces.surfels[range], |p| box_dist2(p, bx.0, bx.1) < reach2);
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
    use std::arch::x86_64::*;
    let len = pts[0].len();
    assert!(len.is_multiple_of(LANES) && pts[1].len() == len && pts[2].len() == len);
    let (px, py, pz) = (
        _mm256_set1_ps(p.x),
        _mm256_set1_ps(p.y),
        _mm256_set1_ps(p.z),
    );
    let mut best = _mm256_set1_ps(f32::INFINITY);
    for i in (0..len).step_by(LANES) {
        // SAFETY: `i + 8 ≤ len` for all three arrays (asserted above).
        let (x, y, z) = unsafe {
            (
                _mm256_loadu_ps(pts[0].as_ptr().add(i)),
                _mm256_loadu_ps(pts[1].as_ptr().add(i)),
                _mm256_loadu_ps(pts[2].as_ptr().add(i)),
            )
        };
        let (dx, dy, dz) = (
            _mm256_sub_ps(x, px),
            _mm256_sub_ps(y, py),
            _mm256_sub_ps(z, pz),
        );
        let d2 = _mm256_add_ps(
            _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
            _mm256_mul_ps(dz, dz),
        );
        // `F8::min(best, d2)`: `best` where `best < d2`, else `d2`, as `minps` does.
        best = _mm256_min_ps(best, d2);
    }
    let mut lanes = [0.0f32; LANES];
    // SAFETY: `lanes` holds eight `f32`.
    unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), best) };
    lanes.iter().copied().fold(f32::INFINITY, f32::min)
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
    use std::arch::x86_64::*;
    let len = s.len();
    assert!(len.is_multiple_of(LANES) && s.c.iter().chain(&s.n).all(|v| v.len() == len));
    let (px, py, pz) = (
        _mm256_set1_ps(p.x),
        _mm256_set1_ps(p.y),
        _mm256_set1_ps(p.z),
    );
    let (inv, one) = (_mm256_set1_ps(inv_r2), _mm256_set1_ps(1.0));
    let mut acc = [_mm256_setzero_ps(); 3];
    for i in (0..len).step_by(LANES) {
        // SAFETY: `i + 8 ≤ len` for all six arrays (asserted above).
        let load = |v: &Vec<f32>| unsafe { _mm256_loadu_ps(v.as_ptr().add(i)) };
        let (dx, dy, dz) = (
            _mm256_sub_ps(load(&s.c[0]), px),
            _mm256_sub_ps(load(&s.c[1]), py),
            _mm256_sub_ps(load(&s.c[2]), pz),
        );
        // The generic copy's operations in its order: ((dx² + dy²) + dz²)·inv_r2, (1 − q)²
        // where q < 1 (a bit mask, as `M8::select` with zero), w·n added per axis.
        let q = _mm256_mul_ps(
            _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
                _mm256_mul_ps(dz, dz),
            ),
            inv,
        );
        let u = _mm256_sub_ps(one, q);
        let w = _mm256_and_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(q, one), _mm256_mul_ps(u, u));
        for (a, n) in acc.iter_mut().zip(&s.n) {
            *a = _mm256_add_ps(*a, _mm256_mul_ps(w, load(n)));
        }
    }
    let sum = |v: __m256| {
        let mut lanes = F8::splat(0.0);
        // SAFETY: `lanes.0` holds eight `f32`.
        unsafe { _mm256_storeu_ps(lanes.0.as_mut_ptr(), v) };
        lanes.sum()
    };
    Vec3::new(sum(acc[0]), sum(acc[1]), sum(acc[2]))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Split over any number of vertex ranges (more than vertices too), the directions land
    /// where one writer puts them, and the zero normals they replace are counted once.
    #[test]
    fn directions_are_written_the_same_for_any_split() {
        let n = 1000;
        let normals: Vec<Vec3> = (0..n)
            .map(|i| {
                if i % 7 == 0 {
                    Vec3::ZERO
                } else {
                    Vec3::new(i as f32, 1.0, 0.0)
                }
            })
            .collect();
        // Every third vertex, in a scrambled order (as cell order scrambles them).
        let smoothed: Vec<(u32, Vec3)> = (0..n as u32)
            .map(|i| (i * 389) % n as u32)
            .filter(|v| v % 3 == 0)
            .map(|v| (v, Vec3::new(0.0, 0.0, v as f32 + 0.5)))
            .collect();
        let mut expected = normals.clone();
        let mut zeros = 0;
        for &(v, d) in &smoothed {
            zeros += (expected[v as usize] == Vec3::ZERO) as usize;
            expected[v as usize] = d;
        }
        assert!(zeros > 0);
        for groups in [1, 2, 3, 7, 2000] {
            let mut out = normals.clone();
            assert_eq!(
                write_directions_in(&mut out, &smoothed, groups),
                zeros,
                "{groups}"
            );
            assert_eq!(out, expected, "{groups} groups");
        }
    }

    /// `extend_kept` appends exactly the kept surfels of the range, in order, after what the
    /// array held: none, some, all of a range kept.
    #[test]
    fn extend_kept_appends_the_kept_surfels_in_order() {
        let src: Vec<Surfel> = (0..50u32)
            .map(|i| {
                let t = i as f32;
                Surfel {
                    cell: i / 4,
                    c: Vec3::new(t, -t, 0.5 * t),
                    n: Vec3::new(1.0, t * t, -t),
                }
            })
            .collect();
        let mut out = Surfels::default();
        out.push(Vec3::splat(7.0), Vec3::ONE);
        let mut expected: Vec<(Vec3, Vec3)> = vec![(Vec3::splat(7.0), Vec3::ONE)];
        type Keep = fn(Vec3) -> bool;
        let keeps: [(std::ops::Range<usize>, Keep); 4] = [
            (3..40, |c| (c.x as u32) % 3 != 1),
            (10..20, |_| false),
            (0..50, |_| true),
            (45..45, |_| true),
        ];
        for (range, keep) in keeps {
            out.extend_kept(&src[range.clone()], keep);
            for s in &src[range] {
                if keep(s.c) {
                    expected.push((s.c, s.n));
                }
            }
            let got: Vec<(Vec3, Vec3)> = (0..out.len())
                .map(|i| {
                    (
                        Vec3::new(out.c[0][i], out.c[1][i], out.c[2][i]),
                        Vec3::new(out.n[0][i], out.n[1][i], out.n[2][i]),
                    )
                })
                .collect();
            assert_eq!(got, expected);
        }
        assert_eq!(out.len(), 1 + 25 + 50);
    }

    /// The shortcuts (the band narrowed to the cells the averaging reads, the short face test
    /// of [`tight_entries`]) change no bit of the directions: on a cube with and without long
    /// edges (all blocks read), its triangles shuffled between blocks, rotated off the axes,
    /// and next to a far-away smooth ball (coordinates beyond the bound of the tight block
    /// test).
    #[test]
    fn shortcuts_give_the_same_directions() {
        use solidtex_mesh::primitives::box_mesh;
        let fine = box_mesh(Vec3::ZERO, Vec3::splat(6.0), 60);
        let mut shuffled = fine.clone();
        shuffled.triangles.rotate_left(777);
        shuffled.triangles.swap(5, 9000);
        let mut rotated = fine.clone();
        let q = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, -0.5, 0.7);
        rotated.positions.iter_mut().for_each(|p| *p = q * *p);
        let mut far = fine.clone();
        let ball = solidtex_mesh::primitives::uv_sphere(Vec3::splat(1.0e4), 1.0, 64, 32);
        let offset = far.positions.len() as u32;
        far.positions.extend(&ball.positions);
        far.triangles
            .extend(ball.triangles.iter().map(|t| t.map(|v| v + offset)));
        let mut mixed = fine.clone();
        let coarse = box_mesh(Vec3::splat(7.0), Vec3::splat(9.0), 2);
        let offset = mixed.positions.len() as u32;
        mixed.positions.extend(&coarse.positions);
        mixed
            .triangles
            .extend(coarse.triangles.iter().map(|t| t.map(|v| v + offset)));
        for (name, m) in [
            ("fine", &fine),
            ("shuffled", &shuffled),
            ("rotated", &rotated),
            ("far", &far),
            ("mixed", &mixed),
        ] {
            let pass = crate::normals::vertex_pass(m, Some(15f64.to_radians().cos()));
            for radius in [0.25f32, 0.4] {
                let run = |shortcuts: bool| {
                    let mut n = pass.normals.clone();
                    let counts = smooth(
                        m,
                        &mut n,
                        &pass.features,
                        &pass.blocks,
                        radius,
                        pass.max_edge,
                        &solidtex_mesh::NoProgress,
                        shortcuts,
                    );
                    (counts, n)
                };
                let (full, short) = (run(false), run(true));
                assert!(full.0.0 > 1000, "{name}: {:?}", full.0);
                assert_eq!(full.0, short.0, "{name} R {radius}");
                let bits = |n: &[Vec3]| -> Vec<[u32; 3]> {
                    n.iter().map(|v| v.to_array().map(f32::to_bits)).collect()
                };
                assert!(bits(&full.1) == bits(&short.1), "{name} R {radius}");
            }
        }
    }

    /// The AVX2 gather keeps exactly the surfels the generic one keeps, in order, for ranges of
    /// any length and offset and boxes that keep none, some or all of them (centroids on the
    /// box faces and at the reach distance included).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_gather_keeps_the_same_surfels() {
        if !lanes::avx2() {
            return; // nothing to compare on this CPU
        }
        let records: Vec<Surfel> = (0..300u32)
            .map(|i| {
                let t = i as f32;
                let c = match i % 23 {
                    0 => Vec3::new(1.0, 0.5, 0.25), // on the faces of the first box
                    1 => Vec3::new(1.5, 0.5, 0.5),  // at the reach of the first box
                    _ => Vec3::new((t * 0.37).sin(), (t * 0.11).cos(), (t * 0.05).sin()) * 1.6,
                };
                Surfel {
                    cell: i / 5,
                    c,
                    n: Vec3::new(t, -t, 1.0),
                }
            })
            .collect();
        let soa = Surfels::of(&records);
        let boxes = [
            (Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 1.0), 0.25),
            (Vec3::new(-0.5, -0.2, 0.0), Vec3::new(0.5, 0.3, 0.4), 0.6),
            (Vec3::splat(5.0), Vec3::splat(6.0), 0.1),
            (Vec3::splat(-9.0), Vec3::splat(9.0), 1.0),
        ];
        let mut kept = [0usize; 2];
        for (lo, hi, reach2) in boxes {
            for range in [0..300, 0..7, 3..11, 5..300, 17..18, 40..40, 100..233] {
                let (mut a, mut b) = (Surfels::default(), Surfels::default());
                a.push(Vec3::ONE, Vec3::ONE);
                b.push(Vec3::ONE, Vec3::ONE);
                a.extend_kept(&records[range.clone()], |p| box_dist2(p, lo, hi) < reach2);
                // SAFETY: AVX2 is available (checked above).
                unsafe { b.extend_near_box_avx2(&soa, range.clone(), (lo, hi), reach2) };
                assert_eq!(a.c, b.c, "{range:?}");
                assert_eq!(a.n, b.n, "{range:?}");
                kept[(a.len() - 1 == range.len()) as usize] += (a.len() > 1) as usize;
            }
        }
        assert!(kept[0] > 0 && kept[1] > 0, "{kept:?}"); // some ranges partly, some fully kept
    }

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

    /// The smoothed directions (and the normal pass) are the same for 1, 2, 3 and 5 threads, on a
    /// cube in grid order and with its triangle order rotated.
    #[test]
    fn directions_are_the_same_for_any_thread_count() {
        use solidtex_mesh::primitives::box_mesh;
        let fine = box_mesh(Vec3::ZERO, Vec3::splat(6.0), 60);
        let mut shuffled = fine.clone();
        shuffled.triangles.rotate_left(777);
        shuffled.triangles.swap(5, 9000);
        for m in [&fine, &shuffled] {
            let pass = crate::normals::vertex_pass(m, Some(15f64.to_radians().cos()));
            let run = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                pool.install(|| {
                    let mut n = pass.normals.clone();
                    let c = smooth(
                        m,
                        &mut n,
                        &pass.features,
                        &pass.blocks,
                        0.4,
                        pass.max_edge,
                        &solidtex_mesh::NoProgress,
                        true,
                    );
                    (
                        c,
                        n.iter()
                            .map(|v| v.to_array().map(f32::to_bits))
                            .collect::<Vec<_>>(),
                    )
                })
            };
            let one = run(1);
            assert!(one.0.0 > 1000);
            for k in [2, 3, 5] {
                assert!(run(k) == one, "{k} threads");
            }
            // The normal pass too.
            let p1 = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap()
                .install(|| crate::normals::vertex_pass(m, Some(15f64.to_radians().cos())));
            let b = |v: &[Vec3]| {
                v.iter()
                    .map(|v| v.to_array().map(f32::to_bits))
                    .collect::<Vec<_>>()
            };
            assert!(b(&p1.normals) == b(&pass.normals));
        }
    }
}

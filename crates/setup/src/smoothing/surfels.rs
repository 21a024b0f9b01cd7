//! The face side of the smoothing: the faces in reach aggregated into surfels per band
//! sub-cell (long faces kept whole in a BVH), gathered around a cell and summed over a ball.

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use solidtex_mesh::bvh::closest_point_on_triangle;
use solidtex_mesh::{Aabb, Mesh, TriangleBvh};

use super::{LANES, SUB, prefetch};
use crate::band::{self, Band, CellGrid, OUTSIDE};
use crate::blocks::TriangleBlocks;
use crate::lanes::{self, F8};
use crate::normals::face_unit_normal;
use crate::radix;

/// Faces as the ball averages see them.
pub(super) struct Faces {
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
pub(super) struct Surfel {
    cell: u32,
    c: Vec3,
    n: Vec3,
}

/// Gathered surfel centroids and weighted normals, one array per coordinate so the averaging
/// loops are plain, vectorisable arithmetic.
#[derive(Debug, Default, Clone)]
pub(super) struct Surfels {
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
pub(super) const FAR: f32 = 1e18;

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
    pub(super) fn build(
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
    pub(super) fn large_sum(&self, mesh: &Mesh, p: Vec3, radius: f32, hits: &mut Vec<u32>) -> Vec3 {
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

/// Gathers into `out` the surfels of the 27 cells around cell `c` whose centroid is
/// nearer than `√reach2` to the box `bx` (cell by cell, each in array order), padded.
pub(super) fn gather_surfels(
    out: &mut Surfels,
    faces: &Faces,
    grid: &CellGrid,
    c: [i32; 3],
    bx: (Vec3, Vec3),
    reach2: f32,
) {
    let avx2 = lanes::avx2();
    out.clear();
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
                unsafe { out.extend_near_box_avx2(&faces.soa, range, bx, reach2) };
                continue;
            }
            let _ = avx2;
            out.extend_kept(&faces.surfels[range], |p| box_dist2(p, bx.0, bx.1) < reach2);
        }
    }
    out.pad();
}

/// `Σ N_s·(1 − ρ²/R²)²` over the (padded) surfels with `ρ < R` (the AVX2 copy when the CPU
/// has it: same bits, see [`lanes::avx2`]).
pub(super) fn ball_sum(s: &Surfels, p: Vec3, inv_r2: f32) -> Vec3 {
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

#[cfg(test)]
mod tests {
    use super::*;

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

    /// The AVX2 copy of the ball sum gives exactly the generic copy's result.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_ball_sum_is_bit_identical() {
        if !lanes::avx2() {
            return; // nothing to compare on this CPU
        }
        let mut s = Surfels::default();
        for i in 0..203u32 {
            let t = i as f32;
            let c = Vec3::new((t * 0.37).sin(), (t * 0.11).cos(), (t * 0.05).sin() * 0.4);
            s.push(c, Vec3::new(c.y, -c.x, 1.0 + 0.1 * t.sin()));
        }
        s.pad();
        for q in [
            Vec3::ZERO,
            Vec3::new(0.3, -0.2, 0.1),
            Vec3::new(-0.7, 0.5, -0.2),
        ] {
            // SAFETY: AVX2 is available (checked above).
            let b = unsafe { ball_sum_avx2(&s, q, 1.9) };
            let a = ball_sum_generic(&s, q, 1.9);
            assert_eq!(
                a.to_array().map(f32::to_bits),
                b.to_array().map(f32::to_bits)
            );
            assert_ne!(a, Vec3::ZERO);
        }
    }
}

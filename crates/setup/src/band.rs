//! The band around sharp features: which vertices may need a smoothed direction, which faces
//! their balls can reach, and a dense cell grid to find both with one probe per vertex.
//!
//! Cells have size `b` (the smoothing radius `R`, larger only when the features span so much
//! space that the grid would exceed [`MAX_CELLS`]). The grid covers the features' bounding box
//! plus a margin, so everything far from every feature is rejected by a bounds test. Two
//! bitmaps mark the cells within `⌈2R/b⌉` cells (Chebyshev) of a feature cell — they hold every
//! vertex within `2R` of a feature vertex, the **candidates** — and within `⌈3.5R/b⌉` cells —
//! they hold every corner of a small face (spread `≤ R/2`) whose centroid lies within `R` of a
//! candidate, the **reach**.

use glam::{IVec3, Vec3};
use rayon::prelude::*;
use solidtex_mesh::{Aabb, Mesh};

use crate::radix;

/// Largest number of cells of the dense grid (bits per bitmap; 4 MiB each). Cell indices stay
/// below 2^25, which leaves room for the surfel keys (`cell << 6 | sub-cell` in 31 bits).
const MAX_CELLS: u64 = 1 << 25;

/// [`CellGrid::indices`] of a point outside the grid (no cell has this index: cells < 2^25).
pub(crate) const NO_CELL: u32 = u32::MAX;

/// Per-vertex classification.
pub(crate) const OUTSIDE: u8 = 0;
/// Corner of a face a candidate's ball may reach.
pub(crate) const REACH: u8 = 1;
/// Within `2R` of a feature cell: its direction is computed.
pub(crate) const CANDIDATE: u8 = 2;

/// A dense grid of cubic cells of size `1 / inv`, aligned with the world origin.
#[derive(Debug, Clone)]
pub(crate) struct CellGrid {
    /// Inverse cell size (1/mm).
    pub inv: f32,
    /// Absolute coordinates of cell (0, 0, 0) of the grid.
    pub origin: [i32; 3],
    /// Cells per axis.
    pub dims: [i32; 3],
}

impl CellGrid {
    /// Absolute cell coordinates of `p`.
    #[inline]
    pub fn cell(&self, p: Vec3) -> [i32; 3] {
        let q = p * self.inv;
        [floor(q.x), floor(q.y), floor(q.z)]
    }

    /// Linear index of absolute cell `c`, if inside the grid.
    #[inline]
    pub fn index(&self, c: [i32; 3]) -> Option<u32> {
        // Offsets from the origin as `u32`: a cell below the origin wraps to a huge value, so
        // one unsigned comparison per axis tests both ends (dims < 2^25, see `MAX_CELLS`).
        let r = [0, 1, 2].map(|a| c[a].wrapping_sub(self.origin[a]) as u32);
        let d = self.dims.map(|x| x as u32);
        let inside = (r[0] < d[0]) & (r[1] < d[1]) & (r[2] < d[2]);
        inside.then(|| (r[2] * d[1] + r[1]) * d[0] + r[0])
    }

    /// `index(cell(p))` of every point, [`NO_CELL`] outside the grid (the AVX2 copy when the
    /// CPU has it: the same cells).
    pub fn indices(&self, ps: &[Vec3], out: &mut [u32]) {
        assert_eq!(ps.len(), out.len());
        #[cfg(target_arch = "x86_64")]
        if crate::lanes::avx2() {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { self.indices_avx2(ps, out) };
            return;
        }
        for (o, &p) in out.iter_mut().zip(ps) {
            *o = self.index(self.cell(p)).unwrap_or(NO_CELL);
        }
    }

    /// [`CellGrid::indices`] eight points at a time: `floor` by `vroundps` equals [`floor`]
    /// for `|x| < 2^31`; blocks with a coordinate beyond (or NaN), where the scalar conversion
    /// saturates, take the scalar path.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn indices_avx2(&self, ps: &[Vec3], out: &mut [u32]) {
        use std::arch::x86_64::*;
        let inv = _mm256_set1_ps(self.inv);
        let limit = _mm256_set1_ps(2_147_483_520.0); // the largest f32 below 2^31
        let sign = _mm256_set1_ps(-0.0);
        let origin = self.origin.map(|x| _mm256_set1_epi32(x));
        let d = self.dims.map(|x| _mm256_set1_epi32(x));
        let last = self.dims.map(|x| _mm256_set1_epi32(x - 1));
        let mut blocks = ps.chunks_exact(8);
        let mut outs = out.chunks_exact_mut(8);
        for (p8, o8) in (&mut blocks).zip(&mut outs) {
            // A lane-by-lane copy: three `vpgatherdd` of the 24 floats cut this loop's
            // instructions by a third but measured slower (gathers are slow on the test CPU).
            let axis = |a: usize| {
                let v: [f32; 8] = std::array::from_fn(|l| p8[l][a]);
                // SAFETY: `v` holds eight `f32`.
                _mm256_mul_ps(unsafe { _mm256_loadu_ps(v.as_ptr()) }, inv)
            };
            let q = [axis(0), axis(1), axis(2)];
            let small = |x: __m256| _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_andnot_ps(sign, x), limit);
            let ok = _mm256_and_ps(_mm256_and_ps(small(q[0]), small(q[1])), small(q[2]));
            if _mm256_movemask_ps(ok) != 0xff {
                for (o, &p) in o8.iter_mut().zip(p8) {
                    *o = self.index(self.cell(p)).unwrap_or(NO_CELL);
                }
                continue;
            }
            // r = cell − origin (wrapping, as `index`); inside iff r ≤ dims − 1 unsigned.
            let r = [0, 1, 2].map(|a| {
                let c = _mm256_cvttps_epi32(_mm256_floor_ps(q[a]));
                _mm256_sub_epi32(c, origin[a])
            });
            let inside =
                [0, 1, 2].map(|a| _mm256_cmpeq_epi32(_mm256_min_epu32(r[a], last[a]), r[a]));
            let inside = _mm256_and_si256(_mm256_and_si256(inside[0], inside[1]), inside[2]);
            let lin = _mm256_add_epi32(
                _mm256_mullo_epi32(_mm256_add_epi32(_mm256_mullo_epi32(r[2], d[1]), r[1]), d[0]),
                r[0],
            );
            let lin = _mm256_or_si256(lin, _mm256_andnot_si256(inside, _mm256_set1_epi32(-1)));
            // SAFETY: `o8` holds eight `u32`.
            unsafe { _mm256_storeu_si256(o8.as_mut_ptr().cast(), lin) };
        }
        for (o, &p) in outs.into_remainder().iter_mut().zip(blocks.remainder()) {
            *o = self.index(self.cell(p)).unwrap_or(NO_CELL);
        }
    }

    /// Absolute cell coordinates of linear index `lin`.
    #[inline]
    pub fn coords(&self, lin: u32) -> [i32; 3] {
        let lin = lin as i32;
        let x = lin % self.dims[0];
        let y = (lin / self.dims[0]) % self.dims[1];
        let z = lin / (self.dims[0] * self.dims[1]);
        [x + self.origin[0], y + self.origin[1], z + self.origin[2]]
    }

    pub fn cells(&self) -> usize {
        self.dims.iter().map(|&d| d as usize).product()
    }
}

/// The band: grid, bitmaps, per-vertex classes and the candidates sorted by cell.
#[derive(Debug)]
pub(crate) struct Band {
    pub grid: CellGrid,
    /// [`OUTSIDE`], [`REACH`] or [`CANDIDATE`] per vertex.
    pub class: Vec<u8>,
    /// `(cell index << 32) | vertex` of every candidate, ascending.
    pub candidates: Vec<u64>,
    /// Cells within `⌈3R/b⌉` of a feature cell: they hold every centroid within `R` of a
    /// candidate that is within `2R` of a feature vertex. [`Band::narrow`] cuts them down to
    /// the cells the averaging reads.
    centroid_cells: Vec<u64>,
    /// Cells within `⌈3.5R/b⌉` of a feature cell: every vertex not [`OUTSIDE`] lies in one.
    reach: Vec<u64>,
    /// Whether [`Band::narrow`] ran.
    narrowed: bool,
}

/// Box tests give up (answer "maybe") beyond this many cells, or coordinates beyond this many
/// cell sizes (where `floor` would no longer be exact in `i32`).
const BOX_TEST_CELLS: i64 = 4096;
const BOX_TEST_FAR: f32 = 1.0e9;

impl Band {
    /// Whether a face with its centroid in cell `lin` can be in a candidate's ball.
    #[inline]
    pub fn centroid_in_reach(&self, lin: u32) -> bool {
        bit(&self.centroid_cells, lin)
    }

    /// Keeps only the centroid cells within one cell (Chebyshev) of an `active` cell (linear
    /// indices): the cells with a candidate within `2R` of a feature vertex, the only ones whose
    /// candidates get a ball average. Their gather reads the surfels of the 3 × 3 × 3 cells
    /// around them and nothing else, so every surfel it reads is still built, from the same
    /// faces. On a cube at `b = R` the candidates of the third cell from an edge are all `2R` or
    /// more away: a quarter of the centroid cells go.
    pub fn narrow(&mut self, active: &[u32]) {
        let near = dilated_cells(&self.grid, active, 1);
        for (c, n) in self.centroid_cells.iter_mut().zip(near) {
            *c &= n;
        }
        self.narrowed = true;
    }

    /// Whether a face with its corners inside box `b` can have its centroid in a centroid cell
    /// (after [`Band::narrow`]; before, [`Band::box_may_reach`]). The centroid lies in the box
    /// but for the `f32` rounding of `(a + b + c) / 3` (below `2⁻²¹` of the largest coordinate),
    /// so the box is widened by `10⁻⁵` of its largest coordinate before the cell test.
    pub fn box_may_hold_kept_centroids(&self, b: &Aabb) -> bool {
        if !self.narrowed {
            return self.box_may_reach(b);
        }
        let m = Vec3::splat(1e-5 * b.min.abs().max(b.max.abs()).max_element());
        let wide = Aabb {
            min: b.min - m,
            max: b.max + m,
        };
        self.box_overlaps(&self.centroid_cells, &wide)
    }

    /// Whether a vertex inside box `b` can be anything but [`OUTSIDE`]: `false` only when no
    /// reach cell overlaps the box. The vertex probe computes `floor(p · inv)` per axis, which
    /// is monotonic in `p`, so a vertex in the box lies in a cell between those of the box's
    /// corners.
    pub fn box_may_reach(&self, b: &Aabb) -> bool {
        self.box_overlaps(&self.reach, b)
    }

    /// Whether box `b` overlaps a cell set in `bits` ("maybe" for non-finite or huge boxes).
    fn box_overlaps(&self, bits: &[u64], b: &Aabb) -> bool {
        let g = &self.grid;
        let (lo, hi) = (b.min * g.inv, b.max * g.inv);
        // Also true for non-finite boxes (NaN compares false).
        if !(lo.abs().max_element() < BOX_TEST_FAR && hi.abs().max_element() < BOX_TEST_FAR) {
            return true;
        }
        let mut c0 = [0i32; 3];
        let mut c1 = [0i32; 3];
        let mut cells = 1i64;
        for a in 0..3 {
            c0[a] = floor(lo[a]).max(g.origin[a]);
            c1[a] = floor(hi[a]).min(g.origin[a] + g.dims[a] - 1);
            if c0[a] > c1[a] {
                return false; // the box misses the grid: every vertex in it is outside
            }
            cells *= (c1[a] - c0[a] + 1) as i64;
        }
        if cells > BOX_TEST_CELLS {
            return true;
        }
        let row = (c1[0] - c0[0] + 1) as u32;
        for z in c0[2]..=c1[2] {
            for y in c0[1]..=c1[1] {
                let start = g.index([c0[0], y, z]).expect("clamped to the grid");
                if any_in_run(bits, start, row) {
                    return true;
                }
            }
        }
        false
    }
}

/// Finds the band around `features` (vertex ids) for smoothing radius `radius`.
pub(crate) fn find(mesh: &Mesh, features: &[u32], radius: f32) -> Band {
    let grid = grid_for(mesh, features, radius);
    let b = 1.0 / grid.inv;
    // Cells (Chebyshev) a point within 2R (3.5R) of a feature vertex can be away from its cell.
    let d_cand = (2.0 * radius / b + 1e-3).ceil() as i32;
    let d_reach = (3.5 * radius / b + 1e-3).ceil() as i32;
    let d_centroid = (3.0 * radius / b + 1e-3).ceil() as i32;
    let seeds = feature_cells(&grid, mesh, features);
    // Three sequential dilations side by side; the widest (reach) alone against the other two
    // balances two threads (work grows with the square of the dilation).
    let (reach, (cand, centroid_cells)) = rayon::join(
        || dilated_cells(&grid, &seeds, d_reach),
        || {
            rayon::join(
                || dilated_cells(&grid, &seeds, d_cand),
                || dilated_cells(&grid, &seeds, d_centroid),
            )
        },
    );
    let mut class = vec![OUTSIDE; mesh.positions.len()];
    const CHUNK: usize = 1 << 13;
    let parts: Vec<Vec<u64>> = class
        .par_chunks_mut(CHUNK)
        .enumerate()
        // One cell buffer per rayon job, not a fresh zeroed one per chunk.
        .map_init(
            || vec![0u32; CHUNK],
            |lins, (c, out)| {
                let mut found = Vec::new();
                let base = c * CHUNK;
                let lins = &mut lins[..out.len()];
                grid.indices(&mesh.positions[base..base + out.len()], lins);
                classify(lins, &cand, &reach, base as u32, out, &mut found);
                found
            },
        )
        .collect();
    // Each part is ascending in vertex order, and the parts are in order: a stable sort by
    // cell gives (cell, vertex) order.
    let candidates =
        radix::sort_parts_by_high_word(&parts, 32 - (grid.cells() as u32).leading_zeros());
    Band {
        grid,
        class,
        candidates,
        centroid_cells,
        reach,
        narrowed: false,
    }
}

/// Sets `out[i]` to [`CANDIDATE`] when cell `lins[i]` is in `cand`, else to [`REACH`] when it
/// is in `reach` (cells [`NO_CELL`] and the rest left as they are), and appends
/// `(cell << 32) | (base + i)` of every candidate to `found`, ascending in `i` (the AVX2 copy
/// when the CPU has it: the same classes and entries).
fn classify(
    lins: &[u32],
    cand: &[u64],
    reach: &[u64],
    base: u32,
    out: &mut [u8],
    found: &mut Vec<u64>,
) {
    assert_eq!(lins.len(), out.len());
    #[cfg(target_arch = "x86_64")]
    if crate::lanes::avx2() {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { classify_avx2(lins, cand, reach, base, out, found) };
        return;
    }
    classify_scalar(lins, cand, reach, base, out, found);
}

fn classify_scalar(
    lins: &[u32],
    cand: &[u64],
    reach: &[u64],
    base: u32,
    out: &mut [u8],
    found: &mut Vec<u64>,
) {
    for (i, (o, &lin)) in out.iter_mut().zip(lins).enumerate() {
        if lin == NO_CELL {
            continue;
        }
        if bit(cand, lin) {
            *o = CANDIDATE;
            found.push(((lin as u64) << 32) | (base + i as u32) as u64);
        } else if bit(reach, lin) {
            *o = REACH;
        }
    }
}

/// [`classify_scalar`] eight cells at a time: the bits come from masked 32-bit gathers (bit
/// `lin` of a `u64` bitmap is bit `lin & 31` of its `u32` word `lin >> 5` on little-endian
/// x86), and a block whose cells are all outside `reach` is skipped after one gather — most
/// vertices are far from every feature. `cand ⊆ reach` is not assumed: the class is
/// `max(2·cand, reach)`, which is the scalar choice.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn classify_avx2(
    lins: &[u32],
    cand: &[u64],
    reach: &[u64],
    base: u32,
    out: &mut [u8],
    found: &mut Vec<u64>,
) {
    use std::arch::x86_64::*;
    // Word indices `lin >> 5` of cells inside the grid are below 2^20 (cells < 2^25), so they
    // are valid positive i32 gather offsets; NO_CELL lanes are masked off and read nothing.
    let words = |bits: &[u64]| bits.as_ptr().cast::<i32>();
    let (cand_w, reach_w) = (words(cand), words(reach));
    let none = _mm256_set1_epi32(-1);
    let one = _mm256_set1_epi32(1);
    let thirty_one = _mm256_set1_epi32(31);
    // Byte 0 of each 32-bit lane to bytes 0..4 of its 128-bit half.
    let pick = _mm256_setr_epi8(
        0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, 0, 4, 8, 12, -1, -1, -1, -1,
        -1, -1, -1, -1, -1, -1, -1, -1,
    );
    let mut blocks = lins.chunks_exact(8);
    let mut outs = out.chunks_exact_mut(8);
    let mut i0 = 0u32;
    for (l8, o8) in (&mut blocks).zip(&mut outs) {
        // SAFETY: `l8` holds eight `u32`.
        let lin = unsafe { _mm256_loadu_si256(l8.as_ptr().cast()) };
        let inside = _mm256_xor_si256(_mm256_cmpeq_epi32(lin, none), none);
        let w = _mm256_srli_epi32::<5>(lin);
        let sh = _mm256_and_si256(lin, thirty_one);
        let zero = _mm256_setzero_si256();
        // SAFETY: every unmasked offset is a word of the bitmap (see above).
        let r = unsafe { _mm256_mask_i32gather_epi32::<4>(zero, reach_w, w, inside) };
        let r = _mm256_and_si256(_mm256_srlv_epi32(r, sh), one);
        if _mm256_testz_si256(r, r) == 0 {
            // SAFETY: as above.
            let c = unsafe { _mm256_mask_i32gather_epi32::<4>(zero, cand_w, w, inside) };
            let c = _mm256_and_si256(_mm256_srlv_epi32(c, sh), one);
            let class = _mm256_max_epu32(_mm256_slli_epi32::<1>(c), r);
            // `class` is 0 exactly where the scalar loop leaves the byte: keep those bytes.
            let bytes = _mm256_shuffle_epi8(class, pick);
            let lo = _mm256_extract_epi32::<0>(bytes) as u32 as u64;
            let hi = _mm256_extract_epi32::<4>(bytes) as u32 as u64;
            let new = lo | hi << 32;
            let old = u64::from_le_bytes(o8.try_into().expect("eight bytes"));
            let keep = !(new | new >> 1) & 0x0101_0101_0101_0101;
            let keep = keep * 0xff;
            o8.copy_from_slice(&((old & keep) | new).to_le_bytes());
            let mut m = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_slli_epi32::<31>(c))) as u32;
            while m != 0 {
                let l = m.trailing_zeros() as usize;
                m &= m - 1;
                found.push(((l8[l] as u64) << 32) | (base + i0 + l as u32) as u64);
            }
        }
        i0 += 8;
    }
    let rest = blocks.remainder();
    classify_scalar(rest, cand, reach, base + i0, outs.into_remainder(), found);
}

/// The grid over the features' bounding box plus the reach margin, with cells of size `R`
/// unless that exceeds [`MAX_CELLS`].
fn grid_for(mesh: &Mesh, features: &[u32], radius: f32) -> CellGrid {
    let (lo, hi) = features
        .par_iter()
        .map(|&v| {
            let p = mesh.positions[v as usize];
            (p, p)
        })
        .reduce(
            || (Vec3::INFINITY, Vec3::NEG_INFINITY),
            |a, b| (a.0.min(b.0), a.1.max(b.1)),
        );
    let mut b = radius;
    loop {
        // Margin: the reach dilation plus one cell for centroids and rounding.
        let margin = (3.5 * radius / b + 1e-3).ceil() as i32 + 2;
        let inv = 1.0 / b;
        // The cell count first in `f64`, from coordinates that cannot saturate: a tiny radius
        // (a relief of 1e-9 mm, whose default radius is twice it) gave cell coordinates past
        // `i32`, dimensions that wrapped, and an allocation of 2^61 bytes (audit26 F2).
        let span = |a: usize| {
            let (l, h) = (f64::from(lo[a] * inv), f64::from(hi[a] * inv));
            (
                l.abs().max(h.abs()),
                h.floor() - l.floor() + 1.0 + 2.0 * f64::from(margin),
            )
        };
        let spans = [span(0), span(1), span(2)];
        let cells = spans.iter().map(|s| s.1.max(1.0)).product::<f64>();
        let fits = spans.iter().all(|s| s.0 < MAX_COORDINATE);
        if cells <= MAX_CELLS as f64 && fits {
            let cell = |p: Vec3| IVec3::new(floor(p.x * inv), floor(p.y * inv), floor(p.z * inv));
            let (c0, c1) = (cell(lo) - margin, cell(hi) + margin);
            return CellGrid {
                inv,
                origin: c0.to_array(),
                dims: (c1 - c0 + 1).to_array(),
            };
        }
        b *= (cells / MAX_CELLS as f64)
            .cbrt()
            .max(if fits { 1.01 } else { 2.0 }) as f32;
    }
}

/// Cell coordinates stay below this in magnitude, so that their `i32` arithmetic (the margins,
/// the dimensions, the dilations' offsets) cannot overflow.
const MAX_COORDINATE: f64 = (1u32 << 30) as f64;

/// `x.floor() as i32` without the library call `floorf` is on targets without SSE4.1. Like
/// `as i32` it saturates, except below `i32::MIN`, where the step down wraps to `i32::MAX` as
/// the AVX2 lanes do (either is far outside any grid, which callers test by wrapping too).
#[inline(always)]
pub(crate) fn floor(x: f32) -> i32 {
    let t = x as i32;
    t.wrapping_sub(((t as f32) > x) as i32)
}

#[inline]
fn bit(bits: &[u64], lin: u32) -> bool {
    bits[(lin >> 6) as usize] >> (lin & 63) & 1 != 0
}

/// The cells holding a feature vertex (linear indices, ascending, each once).
fn feature_cells(grid: &CellGrid, mesh: &Mesh, features: &[u32]) -> Vec<u32> {
    let mut seeds: Vec<u32> = features
        .par_iter()
        .filter_map(|&v| grid.index(grid.cell(mesh.positions[v as usize])))
        .collect();
    seeds.par_sort_unstable();
    seeds.dedup();
    seeds
}

/// Bitmap of the cells within `d` cells (Chebyshev) of one of `seeds` (linear indices,
/// ascending): rows of `2d + 1` bits set per seed. Seeds that follow each other along x (a run
/// of consecutive indices in one grid row, as along an x-parallel edge) set their rows once,
/// over the union of their x ranges: the same bits.
fn dilated_cells(grid: &CellGrid, seeds: &[u32], d: i32) -> Vec<u64> {
    let mut bits = vec![0u64; grid.cells().div_ceil(64)];
    let mut i = 0;
    while i < seeds.len() {
        let c = grid.coords(seeds[i]);
        let mut j = i + 1;
        while j < seeds.len() && seeds[j] == seeds[j - 1] + 1 && grid.coords(seeds[j])[0] > c[0] {
            j += 1;
        }
        let last_x = c[0] + (j - 1 - i) as i32;
        i = j;
        let x0 = (c[0] - d).max(grid.origin[0]);
        let x1 = (last_x + d).min(grid.origin[0] + grid.dims[0] - 1);
        for dz in -d..=d {
            for dy in -d..=d {
                let Some(start) = grid.index([x0, c[1] + dy, c[2] + dz]) else {
                    continue;
                };
                set_run(&mut bits, start, (x1 - x0 + 1) as u32);
            }
        }
    }
    bits
}

/// The word index and mask of each word of the run of `len` bits from `start`.
fn run_words(start: u32, len: u32) -> impl Iterator<Item = (usize, u64)> {
    let end = start + len;
    let mut i = start;
    std::iter::from_fn(move || {
        if i >= end {
            return None;
        }
        let word = (i >> 6) as usize;
        let lo = i & 63;
        let n = (64 - lo).min(end - i);
        let mask = if n == 64 {
            u64::MAX
        } else {
            ((1u64 << n) - 1) << lo
        };
        i += n;
        Some((word, mask))
    })
}

/// Whether any of `len` consecutive bits from `start` is set.
fn any_in_run(bits: &[u64], start: u32, len: u32) -> bool {
    // Runs within one word (most of the box tests' rows) without the word iterator.
    let (w, lo) = ((start >> 6) as usize, start & 63);
    if lo + len <= 64 {
        let m = if len == 64 {
            u64::MAX
        } else {
            ((1u64 << len) - 1) << lo
        };
        return bits[w] & m != 0;
    }
    run_words(start, len).any(|(w, m)| bits[w] & m != 0)
}

/// Sets `len` consecutive bits from `start`.
fn set_run(bits: &mut [u64], start: u32, len: u32) {
    for (w, m) in run_words(start, len) {
        bits[w] |= m;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A radius far below the part's size (a relief of 1e-9 mm, whose default radius is twice
    /// it), also off the origin: the grid is coarsened to at most `MAX_CELLS` cells of sane
    /// coordinates, and every feature vertex lies in it. The first version wrapped `i32`
    /// dimensions and asked for 2^61 bytes (audit26 F2).
    #[test]
    fn tiny_radii_get_a_bounded_grid() {
        for off in [0.0f32, 5000.0] {
            let mut m = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 4);
            for p in &mut m.positions {
                *p += Vec3::new(off, -off, 0.5 * off);
            }
            let features: Vec<u32> = (0..m.positions.len() as u32).collect();
            for radius in [2e-9f32, 1e-30, 1e-3, 0.5] {
                let grid = grid_for(&m, &features, radius);
                assert!(grid.dims.iter().all(|&d| d > 0), "{:?}", grid.dims);
                assert!(
                    grid.cells() as u64 <= MAX_CELLS,
                    "{radius}: {:?}",
                    grid.dims
                );
                for &v in &features {
                    let p = m.positions[v as usize];
                    assert!(grid.index(grid.cell(p)).is_some(), "{radius}: {p}");
                }
            }
            // And the band itself: every vertex of the box is a feature vertex or not, no abort.
            let band = find(&m, &features, 2e-9);
            drop(band);
        }
    }

    /// A block the box test rejects has no corner the band reaches (so skipping it in the
    /// surfel collection changes nothing), and the test does reject blocks.
    #[test]
    fn rejected_blocks_hold_no_reached_vertex() {
        let mut m = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 100);
        m.triangles.rotate_left(1000);
        let pass = crate::normals::vertex_pass(&m, Some(15f64.to_radians().cos()));
        let band = find(&m, &pass.features, 0.3);
        let boxes = pass.blocks.boxes();
        let mut rejected = 0;
        for (b, bx) in boxes.iter().enumerate() {
            if band.box_may_reach(bx) {
                continue;
            }
            rejected += 1;
            for t in pass.blocks.triangles(b, m.triangles.len()) {
                for &v in &m.triangles[t] {
                    assert_eq!(band.class[v as usize], OUTSIDE, "block {b}");
                }
            }
        }
        assert!(
            rejected > boxes.len() / 4 && rejected < boxes.len(),
            "{rejected}"
        );
        assert!(band.box_may_reach(&crate::TriangleBlocks::UNBOUNDED));
        let far = Aabb {
            min: Vec3::splat(1e6),
            max: Vec3::splat(1e6 + 1.0),
        };
        assert!(!band.box_may_reach(&far));
    }

    /// The indices of the set bits, ascending.
    fn set_bits(bits: &[u64]) -> impl Iterator<Item = u32> + '_ {
        bits.iter().enumerate().flat_map(|(w, &word)| {
            let mut rest = word;
            std::iter::from_fn(move || {
                (rest != 0).then(|| {
                    let i = rest.trailing_zeros();
                    rest &= rest - 1;
                    (w as u32) << 6 | i
                })
            })
        })
    }

    /// `narrow` keeps exactly the centroid cells within one cell of an active cell, and the
    /// tight block test then rejects more blocks than the reach test, none of them holding a
    /// face whose centroid is in a kept cell.
    #[test]
    fn narrowing_keeps_the_cells_next_to_active_cells() {
        let mut m = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(12.0), 120);
        m.triangles.rotate_left(1000);
        let radius = 0.3;
        let pass = crate::normals::vertex_pass(&m, Some(15f64.to_radians().cos()));
        let mut band = find(&m, &pass.features, radius);
        let before = band.centroid_cells.clone();
        let mut cells: Vec<u32> = band.candidates.iter().map(|&e| (e >> 32) as u32).collect();
        cells.dedup();
        // Every other cell of the band around the upper edges: the lower ones lose all theirs.
        let g = band.grid.clone();
        let upper = |&lin: &u32| g.coords(lin)[2] as f32 > 6.0 * g.inv;
        let active: Vec<u32> = cells.iter().copied().filter(upper).step_by(2).collect();
        band.narrow(&active);
        let active_coords: std::collections::HashSet<[i32; 3]> =
            active.iter().map(|&a| g.coords(a)).collect();
        let mut kept = 0;
        for lin in 0..g.cells() as u32 {
            let c = g.coords(lin);
            let next_to_active = (0..27).any(|k| {
                let d = [k % 3 - 1, k / 3 % 3 - 1, k / 9 - 1];
                active_coords.contains(&[c[0] + d[0], c[1] + d[1], c[2] + d[2]])
            });
            let want = bit(&before, lin) && next_to_active;
            assert_eq!(band.centroid_in_reach(lin), want, "cell {c:?}");
            kept += want as usize;
        }
        let all = set_bits(&before).count();
        assert!(kept > 0 && kept < all, "{kept} of {all}");
        let boxes = pass.blocks.boxes();
        let (mut rejected, mut rejected_before) = (0, 0);
        for (b, bx) in boxes.iter().enumerate() {
            rejected_before += !band.box_may_reach(bx) as usize;
            if band.box_may_hold_kept_centroids(bx) {
                continue;
            }
            rejected += 1;
            for t in pass.blocks.triangles(b, m.triangles.len()) {
                let p = m.corners(t);
                let c = (p[0] + p[1] + p[2]) / 3.0;
                let lin = g.index(g.cell(c));
                assert!(!lin.is_some_and(|l| band.centroid_in_reach(l)), "face {t}");
            }
        }
        assert!(rejected > rejected_before, "{rejected} {rejected_before}");
        // A box that ends exactly where a kept cell starts touches it (closed test; the
        // rounding of centroids across a cell face is the next test's).
        let c = g.coords(set_bits(&band.centroid_cells).next().unwrap());
        let lo = Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) / g.inv;
        let touching = Aabb {
            min: lo - Vec3::splat(0.5 / g.inv),
            max: lo,
        };
        assert!(band.box_may_hold_kept_centroids(&touching));
    }

    /// A face whose corners lie just below a kept cell (in `z`) can have its `f32` centroid
    /// rounded up into that cell, so the block test must answer "maybe" for a box that ends in
    /// the cell below: the test fails without the widening of `box_may_hold_kept_centroids`.
    #[test]
    fn a_centroid_rounded_into_a_kept_cell_keeps_its_block() {
        let m = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::splat(12.0), 120);
        let pass = crate::normals::vertex_pass(&m, Some(15f64.to_radians().cos()));
        let mut band = find(&m, &pass.features, 0.3);
        let mut cells: Vec<u32> = band.candidates.iter().map(|&e| (e >> 32) as u32).collect();
        cells.dedup();
        band.narrow(&cells);
        let g = band.grid.clone();
        let kept = |c: [i32; 3]| g.index(c).is_some_and(|l| band.centroid_in_reach(l));
        let mut found = 0;
        for lin in set_bits(&band.centroid_cells) {
            let c = g.coords(lin);
            let below = [c[0], c[1], c[2] - 1];
            if kept(below) || c[2] <= 0 {
                continue;
            }
            let (x, y) = ((c[0] as f32 + 0.5) / g.inv, (c[1] as f32 + 0.5) / g.inv);
            // The largest z whose cell is the one below, and a few ulps under it.
            let mut z = c[2] as f32 / g.inv;
            while g.cell(Vec3::new(x, y, z))[2] >= c[2] {
                z = f32::from_bits(z.to_bits() - 1);
            }
            for _ in 0..4 {
                let p = Vec3::new(x, y, z);
                let centroid = (p + p + p) / 3.0;
                if g.cell(p) == below && g.cell(centroid) == c {
                    found += 1;
                    let bx = Aabb { min: p, max: p };
                    assert!(
                        band.box_may_hold_kept_centroids(&bx),
                        "cell {c:?} at z = {z}"
                    );
                }
                z = f32::from_bits(z.to_bits() - 1);
            }
        }
        assert!(found > 0, "no centroid rounds into a kept cell");
    }

    /// The AVX2 classification gives the scalar classes and candidate entries, bit for bit:
    /// cells in both bitmaps, in `reach` only, in `cand` only (not a subset here), in neither,
    /// [`NO_CELL`], cells at word ends, every length mod 8 and bytes set before the call.
    #[test]
    fn batched_classes_match_scalar() {
        let cells = 64 * 40 + 17;
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let bitmap = |next: &mut dyn FnMut() -> u64, dense: bool| -> Vec<u64> {
            (0..(cells as usize).div_ceil(64))
                .map(|_| {
                    if dense {
                        next()
                    } else {
                        next() & next() & next()
                    }
                })
                .collect()
        };
        let (cand, reach) = (bitmap(&mut next, false), bitmap(&mut next, true));
        let lins: Vec<u32> = (0..1003u32)
            .map(|i| match next() % 11 {
                0 => NO_CELL,
                1 => (i % 41) * 64 + 63,
                2 => (i % 41) * 64,
                _ => (next() % cells as u64) as u32,
            })
            .collect();
        let (mut hit_both, mut hit_reach) = (0, 0);
        for len in [0usize, 1, 7, 8, 9, 64, 1003] {
            for start in [0usize, 3] {
                let l = &lins[start..(start + len).min(lins.len())];
                let before: Vec<u8> = (0..l.len()).map(|i| (i % 5 == 0) as u8 * 7).collect();
                let (mut want, mut got) = (before.clone(), before.clone());
                let (mut fw, mut fg) = (vec![1u64], vec![1u64]);
                classify_scalar(l, &cand, &reach, 5000, &mut want, &mut fw);
                classify(l, &cand, &reach, 5000, &mut got, &mut fg);
                assert_eq!(got, want, "{start} {len}");
                assert_eq!(fg, fw, "{start} {len}");
                hit_both += want.iter().filter(|&&c| c == CANDIDATE).count();
                hit_reach += want.iter().filter(|&&c| c == REACH).count();
            }
        }
        assert!(hit_both > 100 && hit_reach > 100, "{hit_both} {hit_reach}");
        // Some candidate cells are outside `reach`, and some lanes see neither bitmap.
        assert!(
            lins.iter()
                .any(|&l| l != NO_CELL && bit(&cand, l) && !bit(&reach, l))
        );
        assert!(
            lins.iter()
                .any(|&l| l != NO_CELL && !bit(&cand, l) && !bit(&reach, l))
        );
    }

    /// The dilation with merged x runs sets the same bits as one seed at a time, on seeds
    /// with runs along x, runs broken by a row end, single seeds and grid borders.
    #[test]
    fn merged_dilation_matches_per_seed_dilation() {
        let g = CellGrid {
            inv: 1.0,
            origin: [-4, 2, -3],
            dims: [23, 11, 9],
        };
        let mut seeds: Vec<u32> = Vec::new();
        let mut state = 0x853c_49e6_748f_ea9bu64;
        for _ in 0..60 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let start = (state % g.cells() as u64) as u32;
            let len = (state >> 40) as u32 % 9;
            seeds.extend((start..start + len).filter(|&s| (s as usize) < g.cells()));
        }
        seeds.extend([0, 22, 23, 24, 45, 46, g.cells() as u32 - 1]);
        seeds.sort_unstable();
        seeds.dedup();
        for d in [0, 1, 2, 4] {
            let mut want = vec![0u64; g.cells().div_ceil(64)];
            for &s in &seeds {
                let one = dilated_cells(&g, &[s], d);
                for (w, o) in want.iter_mut().zip(one) {
                    *w |= o;
                }
            }
            assert_eq!(dilated_cells(&g, &seeds, d), want, "d = {d}");
        }
    }

    #[test]
    fn batched_indices_match_scalar() {
        let g = CellGrid {
            inv: 2.5,
            origin: [-7, 3, -2],
            dims: [40, 9, 17],
        };
        let mut ps = Vec::new();
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for i in 0..1003 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let u = |k: u32| ((state >> (k * 16)) & 0xffff) as f32 / 65535.0;
            let p = Vec3::new(u(0) * 24.0 - 6.0, u(1) * 8.0 - 1.0, u(2) * 10.0 - 3.0);
            ps.push(match i % 97 {
                5 => Vec3::new(1e12, p.y, p.z),
                6 => Vec3::new(p.x, -3e10, p.z),
                7 => Vec3::new(p.x, p.y, f32::NAN),
                8 => Vec3::new(-2.8, 1.2, -0.8), // exactly on cell corners
                _ => p,
            });
        }
        let mut out = vec![0u32; ps.len()];
        g.indices(&ps, &mut out);
        for (p, &o) in ps.iter().zip(&out) {
            assert_eq!(o, g.index(g.cell(*p)).unwrap_or(NO_CELL), "{p}");
        }
        assert!(out.contains(&NO_CELL) && out.iter().any(|&o| o != NO_CELL));
    }

    #[test]
    fn runs_and_indices_round_trip() {
        let g = CellGrid {
            inv: 2.0,
            origin: [-3, 4, -7],
            dims: [70, 5, 9],
        };
        for lin in [0u32, 1, 69, 70, 349, 3149] {
            assert_eq!(g.index(g.coords(lin)), Some(lin));
        }
        assert_eq!(g.index([-4, 4, -7]), None);
        for x in [-2.5f32, -2.0, -0.1, 0.0, 0.9, 3.0, 1e6, -1e6] {
            assert_eq!(floor(x), x.floor() as i32, "{x}");
        }
        let mut bits = vec![0u64; 4];
        set_run(&mut bits, 60, 70);
        let ones: Vec<u32> = (0..256).filter(|&i| bit(&bits, i)).collect();
        assert_eq!(ones, (60..130).collect::<Vec<_>>());
        for (start, len, any) in [
            (0, 60, false),
            (0, 61, true),
            (129, 3, true),
            (130, 126, false),
        ] {
            assert_eq!(any_in_run(&bits, start, len), any, "{start} {len}");
        }
        // Every run within, across and ending at word boundaries, against bit-by-bit tests.
        let mut sparse = vec![0u64; 4];
        for i in [3u32, 63, 64, 130, 191, 200] {
            sparse[(i >> 6) as usize] |= 1 << (i & 63);
        }
        for b in [&bits, &sparse] {
            for start in 0..256u32 {
                for len in 0..=(256 - start).min(140) {
                    let want = (start..start + len).any(|i| bit(b, i));
                    assert_eq!(any_in_run(b, start, len), want, "{start} {len}");
                }
            }
        }
    }
}

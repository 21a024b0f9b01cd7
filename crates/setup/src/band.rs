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
use solidtex_mesh::Mesh;

/// Largest number of cells of the dense grid (bits per bitmap; 4 MiB each). Cell indices stay
/// below 2^25, which leaves room for the surfel keys (`cell << 6 | sub-cell` in 31 bits).
const MAX_CELLS: u64 = 1 << 25;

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
        let mut lin = 0i64;
        for a in (0..3).rev() {
            let r = c[a] - self.origin[a];
            if r < 0 || r >= self.dims[a] {
                return None;
            }
            lin = lin * self.dims[a] as i64 + r as i64;
        }
        Some(lin as u32)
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

    fn cells(&self) -> usize {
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
    /// candidate that is within `2R` of a feature vertex.
    centroid_cells: Vec<u64>,
}

impl Band {
    /// Whether a face with its centroid in cell `lin` can be in a candidate's ball.
    #[inline]
    pub fn centroid_in_reach(&self, lin: u32) -> bool {
        bit(&self.centroid_cells, lin)
    }
}

/// Finds the band around `features` (vertex ids) for smoothing radius `radius`.
pub(crate) fn find(mesh: &Mesh, features: &[u32], radius: f32) -> Band {
    let grid = grid_for(mesh, features, radius);
    let b = 1.0 / grid.inv;
    // Cells (Chebyshev) a point within 2R (3.5R) of a feature vertex can be away from its cell.
    let d_cand = (2.0 * radius / b + 1e-3).ceil() as i32;
    let d_reach = (3.5 * radius / b + 1e-3).ceil() as i32;
    let cand = dilated_bitmap(&grid, mesh, features, d_cand);
    let reach = dilated_bitmap(&grid, mesh, features, d_reach);
    let d_centroid = (3.0 * radius / b + 1e-3).ceil() as i32;
    let centroid_cells = dilated_bitmap(&grid, mesh, features, d_centroid);
    let mut class = vec![OUTSIDE; mesh.positions.len()];
    const CHUNK: usize = 1 << 13;
    let parts: Vec<Vec<u64>> = class
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(c, out)| {
            let mut found = Vec::new();
            for (i, o) in out.iter_mut().enumerate() {
                let v = c * CHUNK + i;
                let Some(lin) = grid.index(grid.cell(mesh.positions[v])) else {
                    continue;
                };
                if bit(&cand, lin) {
                    *o = CANDIDATE;
                    found.push(((lin as u64) << 32) | v as u64);
                } else if bit(&reach, lin) {
                    *o = REACH;
                }
            }
            found
        })
        .collect();
    let mut candidates = parts.concat();
    // Already ascending in vertex order: a stable sort by cell gives (cell, vertex) order.
    sort_by_high_word(&mut candidates, 32 - (grid.cells() as u32).leading_zeros());
    Band {
        grid,
        class,
        candidates,
        centroid_cells,
    }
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
        let cell = |p: Vec3| IVec3::new(floor(p.x * inv), floor(p.y * inv), floor(p.z * inv));
        let (c0, c1) = (cell(lo) - margin, cell(hi) + margin);
        let dims = (c1 - c0 + 1).to_array();
        let cells: u64 = dims.iter().map(|&d| d.max(1) as u64).product();
        if cells <= MAX_CELLS {
            return CellGrid {
                inv,
                origin: c0.to_array(),
                dims,
            };
        }
        b *= (cells as f64 / MAX_CELLS as f64).cbrt().max(1.01) as f32;
    }
}

/// Stable sort of `v` by the low `bits` bits of each entry's high 32-bit word: a
/// least-significant-digit radix sort with 11-bit digits, linear in `v.len()`. Entries that come
/// ascending in their low word end up ascending in the whole `u64`.
pub(crate) fn sort_by_high_word(v: &mut Vec<u64>, bits: u32) {
    const DIGIT: u32 = 11;
    let mut tmp = vec![0u64; v.len()];
    let mut shift = 32;
    while shift < 32 + bits {
        let digit = |x: u64| ((x >> shift) & ((1 << DIGIT) - 1)) as usize;
        let mut offsets = vec![0usize; 1 << DIGIT];
        for &x in v.iter() {
            offsets[digit(x)] += 1;
        }
        let mut sum = 0;
        for o in &mut offsets {
            (*o, sum) = (sum, sum + *o);
        }
        for &x in v.iter() {
            let d = digit(x);
            tmp[offsets[d]] = x;
            offsets[d] += 1;
        }
        std::mem::swap(v, &mut tmp);
        shift += DIGIT;
    }
}

/// `x.floor() as i32` without the library call `floorf` is on
/// targets without SSE4.1
/// (saturating like `as i32`).
#[inline(always)]
pub(crate) fn floor(x: f32) -> i32 {
    let t = x as i32;
    t - ((t as f32) > x) as i32
}

#[inline]
fn bit(bits: &[u64], lin: u32) -> bool {
    bits[(lin >> 6) as usize] >> (lin & 63) & 1 != 0
}

/// Bitmap of the cells within `d` cells (Chebyshev) of a cell holding a feature vertex: rows of
/// `2d + 1` bits set per distinct feature cell.
fn dilated_bitmap(grid: &CellGrid, mesh: &Mesh, features: &[u32], d: i32) -> Vec<u64> {
    let mut seeds: Vec<u32> = features
        .par_iter()
        .filter_map(|&v| grid.index(grid.cell(mesh.positions[v as usize])))
        .collect();
    seeds.par_sort_unstable();
    seeds.dedup();
    let mut bits = vec![0u64; grid.cells().div_ceil(64)];
    for &s in &seeds {
        let c = grid.coords(s);
        let x0 = (c[0] - d).max(grid.origin[0]);
        let x1 = (c[0] + d).min(grid.origin[0] + grid.dims[0] - 1);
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

/// Sets `len` consecutive bits from `start`.
fn set_run(bits: &mut [u64], start: u32, len: u32) {
    let (mut i, end) = (start, start + len);
    while i < end {
        let word = (i >> 6) as usize;
        let lo = i & 63;
        let n = (64 - lo).min(end - i);
        let mask = if n == 64 {
            u64::MAX
        } else {
            ((1u64 << n) - 1) << lo
        };
        bits[word] |= mask;
        i += n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radix_sort_is_a_stable_sort_by_the_high_word() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut v: Vec<u64> = (0..5000u64)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                ((state % 300_000) << 32) | i
            })
            .collect();
        let mut expected = v.clone();
        expected.sort_unstable();
        sort_by_high_word(&mut v, 19);
        assert_eq!(v, expected);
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
    }
}

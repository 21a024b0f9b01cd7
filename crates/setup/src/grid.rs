//! A uniform hash grid over 3-D cells, built once per query pass (also used by the texture
//! stage's mask falloff).
//!
//! Entries are sorted by (cell, item), so the items of a cell come out in ascending order and
//! every sum over them is independent of thread count. Lookups are one hash probe per cell; no
//! allocation happens per query.

use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::{FxHashMap, FxHashSet};

/// Integer cell coordinates.
pub type Cell = [i32; 3];

/// Packs a cell into a hash key (21 bits per axis: unique over ±10⁶ cells, i.e. kilometres at
/// the sub-millimetre cell sizes used here).
#[inline]
pub fn key(c: Cell) -> u64 {
    const M: u64 = (1 << 21) - 1;
    ((c[0] as u64 & M) << 42) | ((c[1] as u64 & M) << 21) | (c[2] as u64 & M)
}

/// The cell of `p` for cells of size `1 / inv`.
#[inline]
pub fn cell_of(p: DVec3, inv: f64) -> Cell {
    // `as i32` saturates (NaN to 0), as after the library `floor`.
    [
        floor(p.x * inv) as i32,
        floor(p.y * inv) as i32,
        floor(p.z * inv) as i32,
    ]
}

/// `x.floor()` without the `floor` library call it is on x86-64 targets without SSE4.1 (the
/// default): truncate, then step down for negative non-integers. Exact for `|x| < 2^63`;
/// beyond that (or NaN) it saturates like `as i64`, far outside any part. The library call was
/// 59 M instructions, 2.5 M calls, of the 2 M-triangle bench cube's mask phase in `cell_of`
/// (session 26); the texture's lattices use this one too (`solidtex_texture::lattice`).
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// Items bucketed by cell.
#[derive(Debug)]
pub struct HashGrid<T = u32> {
    /// Inverse cell size.
    pub inv: f64,
    ranges: FxHashMap<u64, (u32, u32)>,
    items: Vec<T>,
}

impl HashGrid<u32> {
    /// Builds the grid from `(cell key, item)` pairs (any order).
    pub fn build(inv: f64, entries: Vec<(u64, u32)>) -> Self {
        Self::build_with(inv, entries, |id| id)
    }
}

impl<T: Send> HashGrid<T> {
    /// Builds the grid from `(cell key, id)` pairs (any order), storing `item(id)` per entry:
    /// the items of a cell are contiguous and in ascending id order.
    pub fn build_with(
        inv: f64,
        mut entries: Vec<(u64, u32)>,
        item: impl Fn(u32) -> T + Sync,
    ) -> Self {
        entries.par_sort_unstable();
        let mut ranges = FxHashMap::default();
        let mut start = 0usize;
        for i in 1..=entries.len() {
            if i == entries.len() || entries[i].0 != entries[start].0 {
                ranges.insert(entries[start].0, (start as u32, i as u32));
                start = i;
            }
        }
        let items = entries.par_iter().map(|&(_, id)| item(id)).collect();
        HashGrid { inv, ranges, items }
    }

    /// Items in cell `c`, ascending.
    #[inline]
    pub fn get(&self, c: Cell) -> &[T] {
        match self.ranges.get(&key(c)) {
            Some(&(a, b)) => &self.items[a as usize..b as usize],
            None => &[],
        }
    }

    /// Items in the 27 cells around `c` (itself included), cell by cell in a fixed order: with
    /// cells as large as the query radius, every item within it of a point of `c`.
    pub fn around(&self, c: Cell) -> impl Iterator<Item = &T> {
        (-1..=1).flat_map(move |dx| {
            (-1..=1).flat_map(move |dy| {
                (-1..=1).flat_map(move |dz| self.get([c[0] + dx, c[1] + dy, c[2] + dz]))
            })
        })
    }
}

/// The set of cells within `dilate` cells (Chebyshev) of any cell in `seeds`.
pub fn dilated_cells(seeds: &[Cell], dilate: i32) -> FxHashSet<u64> {
    let mut set = FxHashSet::default();
    for c in seeds {
        for dx in -dilate..=dilate {
            for dy in -dilate..=dilate {
                for dz in -dilate..=dilate {
                    set.insert(key([c[0] + dx, c[1] + dy, c[2] + dz]));
                }
            }
        }
    }
    set
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `cell_of`'s `floor(x) as i32` is the library's `x.floor() as i32`, for integers,
    /// halves, values next to them, signed zeros, subnormals, saturating magnitudes and NaN.
    #[test]
    fn cells_are_the_library_floors() {
        let mut xs = vec![
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            1e-310,
            -1e-310,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            f64::MIN,
            2147483647.0,
            2147483647.5,
            2147483648.0,
            -2147483648.0,
            -2147483648.5,
            -2147483649.0,
            9.3e18,
            -9.3e18,
            1e300,
            -1e300,
        ];
        for k in -2000..=2000 {
            let x = k as f64 * 0.25;
            xs.extend([x, x.next_up(), x.next_down()]);
        }
        let mut seed = 0x853c_49e6_748f_ea9bu64;
        for _ in 0..20_000 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let x = f64::from_bits(seed);
            xs.push(x);
            xs.push((seed >> 11) as f64 / (1u64 << 40) as f64 - 4096.0);
        }
        for x in xs {
            assert_eq!(floor(x) as i32, x.floor() as i32, "{x:e}");
        }
    }
}

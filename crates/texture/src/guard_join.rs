//! The guard's pair enumeration: every pair of the flagged triangles whose boxes overlap, by a
//! sparse uniform grid instead of a BVH self-join (see [`box_pairs`]).
//!
//! The flagged triangles are a band of similar, small triangles (along the sharp edges of a
//! box-like part); there a grid with cells a couple of triangle boxes wide finds the ≈ 7
//! overlapping boxes per triangle with a sort and a few box tests per cell, where the BVH
//! self-join walked node pairs and paid a BVH build first. Where the boxes are too uneven for
//! one cell size (a triangle would be registered in too many cells), it falls back to that
//! self-join: same pairs.

use rayon::prelude::*;
use solidtex_mesh::{Mesh, TriangleBvh, Vec3};

/// Cell edge in units of the mean largest box extent (on the 2 M-triangle scales cube 2 and 3
/// cost the same, 1 about a quarter more: more registrations per triangle).
const CELL_PER_EXTENT: f32 = 2.0;
/// Most cell registrations per triangle, on average, before the BVH self-join is used instead.
const MAX_CELLS_PER_TRIANGLE: usize = 12;
/// Bits per axis of a packed cell key (the grid is kept below 2²¹ cells per axis).
const AXIS_BITS: u32 = 21;

/// Every unordered pair of distinct triangles of `tris` (indices into `out`, each at most
/// once) whose exact boxes overlap, touching included, exactly the pairs of
/// [`TriangleBvh::overlapping_pairs`] on a BVH of `tris` (in another order), as
/// `f(i, j, corners_i, corners_j)`; collects what `f` returns.
///
/// Why each pair is reported once: the cell coordinate `cell(p)` is monotone in each coordinate,
/// so a triangle registered in the cells from `cell(lo)` to `cell(hi)` of its box is in the cell
/// of every point of its box. For two overlapping boxes the corner `m = max(lo_i, lo_j)` of their
/// intersection lies in both, so both are registered in `cell(m)`: the pair is reported there and
/// only there (the *owner* cell), and every cell holds each triangle once.
pub(crate) fn box_pairs<T: Send>(
    out: &Mesh,
    tris: &[u32],
    f: impl Fn(u32, u32, &[Vec3; 3], &[Vec3; 3]) -> Option<T> + Sync,
) -> Vec<T> {
    let corners: Vec<[Vec3; 3]> = tris.par_iter().map(|&t| out.corners(t as usize)).collect();
    let boxes: Vec<(Vec3, Vec3)> = corners
        .par_iter()
        .map(|c| (c[0].min(c[1]).min(c[2]), c[0].max(c[1]).max(c[2])))
        .collect();
    let Some(grid) = CellGrid::new(&boxes) else {
        return TriangleBvh::build_subset(out, tris).overlapping_pairs(f);
    };
    // Per triangle, the cells of its box's corners and how many cells it is registered in.
    let ranges: Vec<([u32; 3], [u32; 3])> = boxes
        .par_iter()
        .map(|&(lo, hi)| (grid.cell(lo), grid.cell(hi)))
        .collect();
    // Saturating: a huge triangle may span up to 2⁶³ cells (it then takes the fallback).
    let count = |(a, b): ([u32; 3], [u32; 3])| {
        (0..3).fold(1usize, |n, k| n.saturating_mul((b[k] - a[k] + 1) as usize))
    };
    let counts: Vec<usize> = ranges.par_iter().map(|&r| count(r)).collect();
    let total = counts
        .par_iter()
        .copied()
        .reduce(|| 0, usize::saturating_add);
    if total > MAX_CELLS_PER_TRIANGLE.saturating_mul(tris.len()) {
        return TriangleBvh::build_subset(out, tris).overlapping_pairs(f);
    }
    // Registrations: (cell key, position in `tris`), sorted by cell; filled per block of
    // triangles into its own slice.
    const BLOCK: usize = 2048;
    let mut entries = vec![(0u64, 0u32); total];
    let mut slices = Vec::with_capacity(tris.len().div_ceil(BLOCK));
    let mut rest: &mut [(u64, u32)] = &mut entries;
    for block in counts.chunks(BLOCK) {
        let (head, tail) = rest.split_at_mut(block.iter().sum());
        slices.push(head);
        rest = tail;
    }
    slices.into_par_iter().enumerate().for_each(|(n, slice)| {
        let mut e = 0;
        for (k, &(a, b)) in ranges.iter().enumerate().skip(n * BLOCK).take(BLOCK) {
            for z in a[2]..=b[2] {
                for y in a[1]..=b[1] {
                    for x in a[0]..=b[0] {
                        slice[e] = (pack([x, y, z]), k as u32);
                        e += 1;
                    }
                }
            }
        }
    });
    drop(counts);
    entries.par_sort_unstable();
    let starts: Vec<usize> = (0..entries.len())
        .into_par_iter()
        .with_min_len(4096)
        .filter(|&e| e == 0 || entries[e].0 != entries[e - 1].0)
        .collect();
    starts
        .par_iter()
        .enumerate()
        .with_min_len(64)
        .fold(Vec::new, |mut acc, (r, &s)| {
            let end = starts.get(r + 1).copied().unwrap_or(entries.len());
            let run = &entries[s..end];
            let key = run[0].0;
            for (n, &(_, a)) in run.iter().enumerate() {
                let (lo0, hi0) = boxes[a as usize];
                let c0 = ranges[a as usize].0;
                for &(_, b) in &run[n + 1..] {
                    let (lo1, hi1) = boxes[b as usize];
                    if !(lo1.cmple(hi0).all() && hi1.cmpge(lo0).all()) {
                        continue;
                    }
                    // Report the pair in its owner cell only (module docs): `cell` is monotone,
                    // so `cell(max(lo0, lo1))` is the per-axis max of the two corner cells.
                    let c1 = ranges[b as usize].0;
                    if pack([0, 1, 2].map(|k| c0[k].max(c1[k]))) != key {
                        continue;
                    }
                    let (a, b) = if tris[a as usize] < tris[b as usize] {
                        (a, b)
                    } else {
                        (b, a)
                    };
                    let (i, j) = (a as usize, b as usize);
                    acc.extend(f(tris[i], tris[j], &corners[i], &corners[j]));
                }
            }
            acc
        })
        .reduce(Vec::new, |mut a, mut b| {
            a.append(&mut b);
            a
        })
}

/// A uniform grid over the boxes' extent: `cell(p) = ⌊(p − origin)·inv⌋` per axis, clamped.
struct CellGrid {
    origin: Vec3,
    inv: f32,
    /// Largest cell coordinate per axis (below 2²¹).
    last: f32,
}

impl CellGrid {
    /// `None` when the boxes are not finite or all empty points (the self-join handles those).
    fn new(boxes: &[(Vec3, Vec3)]) -> Option<CellGrid> {
        if boxes.len() < 2 {
            return None;
        }
        let (lo, hi, extent) = boxes
            .par_iter()
            .map(|&(l, h)| (l, h, (h - l).max_element() as f64))
            .reduce(
                || (Vec3::INFINITY, Vec3::NEG_INFINITY, 0.0),
                |a, b| (a.0.min(b.0), a.1.max(b.1), a.2 + b.2),
            );
        let size = (hi - lo).max_element();
        if !lo.is_finite() || !hi.is_finite() || !size.is_finite() {
            return None;
        }
        let last = ((1u32 << AXIS_BITS) - 2) as f32;
        let mean = (extent / boxes.len() as f64) as f32;
        // Coarse enough that the largest coordinate stays below `last` (with rounding slack).
        let s = (mean * CELL_PER_EXTENT).max(size / (last * 0.5));
        if !(s > 0.0 && s.is_finite()) {
            return None;
        }
        Some(CellGrid {
            origin: lo,
            inv: 1.0 / s,
            last,
        })
    }

    /// Cell coordinates of `p` (a box corner, so `p ≥ origin`): monotone in each coordinate.
    #[inline]
    fn cell(&self, p: Vec3) -> [u32; 3] {
        let q = ((p - self.origin) * self.inv).clamp(Vec3::ZERO, Vec3::splat(self.last));
        [q.x as u32, q.y as u32, q.z as u32]
    }
}

#[inline]
fn pack(c: [u32; 3]) -> u64 {
    c[0] as u64 | (c[1] as u64) << AXIS_BITS | (c[2] as u64) << (2 * AXIS_BITS)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::guard_sep::tests::xorshift;

    /// The bounding box of each of the triangles `tris`.
    fn boxes_of(mesh: &Mesh, tris: &[u32]) -> Vec<(Vec3, Vec3)> {
        tris.iter()
            .map(|&t| {
                let c = mesh.corners(t as usize);
                (c[0].min(c[1]).min(c[2]), c[0].max(c[1]).max(c[2]))
            })
            .collect()
    }

    /// All overlapping box pairs by brute force, as sorted `[i, j]`, `i < j`.
    fn brute(out: &Mesh, tris: &[u32]) -> Vec<[u32; 2]> {
        let b = |t: u32| {
            let c = out.corners(t as usize);
            (c[0].min(c[1]).min(c[2]), c[0].max(c[1]).max(c[2]))
        };
        let mut v = Vec::new();
        for (n, &i) in tris.iter().enumerate() {
            for &j in &tris[n + 1..] {
                let ((l0, h0), (l1, h1)) = (b(i), b(j));
                if l1.cmple(h0).all() && h1.cmpge(l0).all() {
                    v.push([i.min(j), i.max(j)]);
                }
            }
        }
        v.sort_unstable();
        v
    }

    fn pairs(out: &Mesh, tris: &[u32]) -> Vec<[u32; 2]> {
        let mut v = box_pairs(out, tris, |i, j, ci, cj| {
            assert_eq!(*ci, out.corners(i as usize));
            assert_eq!(*cj, out.corners(j as usize));
            Some([i.min(j), i.max(j)])
        });
        v.sort_unstable();
        v
    }

    /// Random soups on a coarse lattice (many boxes touching exactly at a face, an edge or a
    /// corner, flat and degenerate triangles, shared corners), small and huge triangles mixed
    /// (the fallback), and random subsets: the grid reports exactly the brute-force pairs, each
    /// once, and the same as the BVH self-join.
    #[test]
    fn grid_pairs_match_brute_force_and_the_self_join() {
        let mut rnd = xorshift(0x1234_5678);
        let mut grid_used = 0;
        for case in 0..300u32 {
            let n = 2 + rnd(120);
            // Lattice spacing: boxes far apart, touching, or all overlapping.
            let scale = [0.25f32, 1.0, 7.5][case as usize % 3];
            let huge = case % 5 == 0;
            let mut positions = Vec::new();
            let mut triangles = Vec::new();
            for t in 0..n {
                let mut lattice = || (rnd(9) as f32 - 4.0) * scale;
                let p = Vec3::new(lattice(), lattice(), lattice());
                let corners = if huge && t % 7 == 0 {
                    // Spanning much of the soup: registered in many cells.
                    let mut far = || (rnd(9) as f32 - 4.0) * 7.5;
                    [
                        p,
                        Vec3::new(far(), far(), far()),
                        Vec3::new(far(), far(), far()),
                    ]
                } else {
                    // Small, on a quarter lattice: exact touching, flat and degenerate ones.
                    let mut d = || (rnd(5) as f32 - 2.0) * 0.25;
                    [
                        p,
                        p + Vec3::new(d(), d(), d()),
                        p + Vec3::new(d(), d(), d()),
                    ]
                };
                let k = positions.len() as u32;
                positions.extend(corners);
                // Some triangles share a corner with the previous one.
                let first = if t > 0 && rnd(3) == 0 { k - 1 } else { k };
                triangles.push([first, k + 1, k + 2]);
            }
            let mesh = Mesh::new(positions, triangles);
            let tris: Vec<u32> = (0..n).filter(|_| rnd(4) != 0).collect();
            let want = brute(&mesh, &tris);
            let got = pairs(&mesh, &tris);
            assert_eq!(got, want, "case {case}");
            let mut bvh = TriangleBvh::build_subset(&mesh, &tris)
                .overlapping_pairs(|i, j, _, _| Some([i.min(j), i.max(j)]));
            bvh.sort_unstable();
            assert_eq!(got, bvh, "case {case}");
            let boxes = boxes_of(&mesh, &tris);
            grid_used += CellGrid::new(&boxes).is_some() as usize;
        }
        assert!(grid_used > 200, "{grid_used}");
    }

    /// A displaced grid of small triangles (the band the grid is for): the grid path is taken
    /// (not the fallback) and matches brute force.
    #[test]
    fn grid_pairs_on_a_bumpy_sheet() {
        let k = 24u32;
        let id = |i: u32, j: u32| i * (k + 1) + j;
        let positions: Vec<Vec3> = (0..=k)
            .flat_map(|i| {
                (0..=k).map(move |j| {
                    let (x, y) = (i as f32 * 0.1, j as f32 * 0.1);
                    Vec3::new(x, y, 0.3 * (9.0 * x).sin() * (7.0 * y).cos())
                })
            })
            .collect();
        let triangles: Vec<[u32; 3]> = (0..k)
            .flat_map(|i| {
                (0..k).flat_map(move |j| {
                    [
                        [id(i, j), id(i + 1, j), id(i + 1, j + 1)],
                        [id(i, j), id(i + 1, j + 1), id(i, j + 1)],
                    ]
                })
            })
            .collect();
        let mesh = Mesh::new(positions, triangles);
        let tris: Vec<u32> = (0..mesh.triangles.len() as u32).collect();
        let boxes = boxes_of(&mesh, &tris);
        let grid = CellGrid::new(&boxes).expect("grid");
        let cells: usize = boxes
            .iter()
            .map(|&(lo, hi)| {
                let (a, b) = (grid.cell(lo), grid.cell(hi));
                (0..3)
                    .map(|i| (b[i] - a[i] + 1) as usize)
                    .product::<usize>()
            })
            .sum();
        assert!(cells <= MAX_CELLS_PER_TRIANGLE * tris.len(), "{cells}");
        assert_eq!(pairs(&mesh, &tris), brute(&mesh, &tris));
    }
}

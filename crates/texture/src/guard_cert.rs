//! The guard's flat-patch certificate: which vertices' rays and which triangles' pair tests
//! provably find nothing, so that the exact queries run only on the rest (see [`certify`]).
//!
//! # The argument
//! A *flat patch* is a set of triangles whose displaced copies cannot intersect each other. Two
//! kinds, told apart by their key (docs/textures.md, "The flat-patch certificate"):
//! - *constant direction*: corners exactly in one plane `n·x = c`, all moving along that same
//!   unit `n` (bitwise equal; `|n·normal| > ½`): the key of `guard_scan`. Moving along `n` keeps
//!   each point's projection on the plane, so the displaced patch is a graph over it;
//! - *axis plane* ([`axis_plane_key`]): corners sharing one coordinate bit for bit, directions
//!   crossing that plane, and a lateral-displacement gradient of norm `< 1` on every triangle, so
//!   that `x ↦ x + L(x)` is injective along covered segments: again a graph over the plane.
//!
//! No triangle with a corner the bed clamp may move is in a patch. Let `R` bound both the longest
//! wall/gap ray and twice the largest displacement `D` (a displaced triangle stays within `D` of
//! the original, so two displaced triangles can only meet if the originals are within `2D`).
//!
//! Space is cut into cubic cells of edge `s` and every triangle is registered in the cells its
//! (slightly padded) box overlaps; a cell is *pure* when all its triangles share one patch key.
//! With `k = ⌈R/s⌉`, a point within `R` of a point of cell `c` lies in a cell within `k` of `c`
//! (per axis). A cell is *certified* when every cell within `k` of it is pure with the same key
//! (or empty). Then:
//! - a vertex `v` in a certified cell: every triangle its ray (length `≤ R`) can reach lies in
//!   `v`'s patch, in one plane through `v` that the ray crosses, so it leaves the plane at once
//!   (`t > 0`): no hit, exactly what the ray cast would return;
//! - a triangle `T` whose cells are all certified: every triangle within `2D ≤ R` of it is in
//!   `T`'s patch `P` (for a closed manifold surface, a gap in `P` within reach would put another
//!   patch's triangle there). The displaced `P` is a graph over `P`'s own (non-overlapping)
//!   triangulation, so two of its triangles meet only where the originals do (a shared vertex or
//!   edge): no intersection. Up to the `f32` rounding of the displaced coordinates, far below
//!   the angular separation of any non-degenerate triangulation; the pipeline's `check` stage
//!   still runs the exact full test on the output.
//!
//! The pair part needs only the reach `2D ≤ R`: with `kp = ⌈2D/s⌉ ≤ k`, a triangle is
//! *flagged* when one of its cells is not *pair-certified* (pure with one key within `kp`), and
//! only flagged triangles' pairs are tested. Their partners overlap a cell within `kp` of a
//! pair-uncertified one: the *pair support*, the BVH of the pair tests. Everything an
//! uncertified vertex's ray can reach overlaps a cell within `k` of an uncertified cell: the
//! (ray) *support*, the BVH of the rays. `D` is measured on the displaced corners exactly as the
//! guard measures the applied displacement, which must not exceed it. On a box-like part the
//! flagged region is the band within about `R` of the sharp edges, where two planes meet; on a
//! curved part nothing is flat and everything is flagged (the certificate then only costs its
//! grid).

use std::sync::atomic::{AtomicU32, Ordering};

use rayon::prelude::*;
use solidtex_mesh::intersect::triangles_intersect;
use solidtex_mesh::{Mesh, Progress, TriangleBvh, Vec3};

use crate::stage::{Field, displaced_position};

/// Cell state: no triangle yet.
const EMPTY: u32 = u32::MAX;
/// Cell state: triangles of more than one patch, or a triangle of none.
const MIXED: u32 = u32::MAX - 1;
/// Most cells of the grid (4 bytes each, plus two flag copies); coarser cells stay correct.
const MAX_CELLS: usize = 1 << 23;
/// Target cells per `R`: finer cells hug the flagged band more tightly but cost more passes.
const CELLS_PER_REACH: f32 = 4.0;
/// Cell class bits of [`certify`].
const FLAGGED: u8 = 4;
/// See [`FLAGGED`].
const PAIR_SUPPORT: u8 = 2;
/// See [`FLAGGED`].
const RAY_SUPPORT: u8 = 1;
/// No patch: the key of a triangle that is not flat or not moved along its plane normal.
const NO_KEY: [u32; 5] = [u32::MAX; 5];

/// What the certificate leaves for the exact queries.
pub(crate) struct Certificate {
    /// Per vertex: its ray may hit something (cast it).
    pub ray_needed: Vec<bool>,
    /// Triangles whose pairs must be tested.
    pub flagged: Vec<u32>,
    /// Triangles the rays of the uncertified vertices can reach.
    pub support: Vec<u32>,
    /// Triangles the pair tests of the flagged ones can reach (flagged included).
    pub pair_support: Vec<u32>,
    /// The reach `R` the certificate holds for (mm).
    pub reach: f32,
    /// The pair reach `2D` the pair part holds for (mm): the displaced mesh's largest vertex
    /// displacement must not exceed half of it.
    pub pair_reach: f32,
}

/// The uniform grid over the mesh's box.
struct Grid {
    origin: Vec3,
    inv: f32,
    dims: [usize; 3],
    /// A few ulps of the largest coordinate: points are registered over `p ± pad`, so rounding
    /// in the cell coordinates never drops a cell an exact point touches.
    pad: f32,
}

impl Grid {
    fn new(mesh: &Mesh, reach: f32) -> Grid {
        let bb = mesh.bounding_box();
        let size = bb.size().max(Vec3::splat(1e-6));
        let pad = bb.min.abs().max(bb.max.abs()).max_element() * 8.0 * f32::EPSILON;
        // Slightly over R / CELLS_PER_REACH, so that `radius(reach)` is exactly CELLS_PER_REACH.
        let reach = reach + 4.0 * pad;
        let mut s = (reach * 1.002 / CELLS_PER_REACH).max(1e-6 * size.max_element());
        loop {
            let dims = (size / s).ceil().as_uvec3().max(glam::UVec3::ONE) + 1;
            let cells = dims.x as usize * dims.y as usize * dims.z as usize;
            if cells <= MAX_CELLS {
                return Grid {
                    origin: bb.min,
                    inv: 1.0 / s,
                    dims: [dims.x as usize, dims.y as usize, dims.z as usize],
                    pad,
                };
            }
            s *= 1.25;
        }
    }
    fn cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
    /// Cell coordinates of `p`, clamped to the grid (monotone in each coordinate).
    fn coord(&self, p: Vec3) -> [usize; 3] {
        let q = ((p - self.origin) * self.inv).floor();
        [0, 1, 2].map(|a| (q[a].max(0.0) as usize).min(self.dims[a] - 1))
    }
    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }
    /// Neighbourhood radius in cells that covers the distance `r`, with slack for the rounding
    /// of a vertex's own (unpadded) cell coordinate: a few `pad`, and 0.1 %.
    fn radius(&self, r: f32) -> usize {
        ((r + 4.0 * self.pad) * 1.001 * self.inv).ceil() as usize
    }
    /// Per vertex, the cell ranges of `p ± pad`. A triangle's (padded) box covers exactly the
    /// cells between its corners' smallest and largest ones (`coord` is monotone).
    fn vertex_cells(&self, mesh: &Mesh) -> Vec<[[u32; 3]; 2]> {
        let pad = Vec3::splat(self.pad);
        mesh.positions
            .par_iter()
            .map(|&p| [p - pad, p + pad].map(|q| self.coord(q).map(|c| c as u32)))
            .collect()
    }
    /// The cell range of triangle `t`'s padded box, from [`Self::vertex_cells`].
    fn range(cells: &[[[u32; 3]; 2]], tri: [u32; 3]) -> ([usize; 3], [usize; 3]) {
        let [a, b, c] = tri.map(|v| cells[v as usize]);
        let lo = [0, 1, 2].map(|i| a[0][i].min(b[0][i]).min(c[0][i]) as usize);
        let hi = [0, 1, 2].map(|i| a[1][i].max(b[1][i]).max(c[1][i]) as usize);
        (lo, hi)
    }
}

/// Patch key of triangle `t` ([`NO_KEY`] when it belongs to no flat patch): direction bits and
/// plane offset bits, as in `guard_scan`. (The caller excludes corners the bed clamp may move.)
fn key(mesh: &Mesh, field: &Field, t: usize) -> [u32; 5] {
    let [a, b, c] = mesh.triangles[t].map(|v| v as usize);
    let n = field.directions[a];
    if n == Vec3::ZERO || field.directions[b] != n || field.directions[c] != n {
        return NO_KEY;
    }
    let nd = n.as_dvec3();
    let off = mesh.positions[a].as_dvec3().dot(nd);
    if mesh.positions[b].as_dvec3().dot(nd) != off || mesh.positions[c].as_dvec3().dot(nd) != off {
        return NO_KEY;
    }
    let normal = mesh.triangle_normal_f64(t);
    let len = normal.length();
    // Also rejects zero-area (and NaN) triangles: the comparison is false for them.
    if normal.dot(nd).abs().partial_cmp(&(0.5 * len)) != Some(std::cmp::Ordering::Greater) {
        return NO_KEY;
    }
    let o = off.to_bits();
    [
        n.x.to_bits(),
        n.y.to_bits(),
        n.z.to_bits(),
        (o >> 32) as u32,
        o as u32,
    ]
}

/// Largest allowed Frobenius norm of a triangle's lateral-displacement gradient (below 1, with
/// room for the `f64` rounding of its computation).
const MAX_LATERAL_GRADIENT: f64 = 0.99;

/// Key of an *axis-plane patch*: triangle `t` lies exactly in a plane `x_axis = c` (its three
/// corners share that coordinate bit for bit), every corner's direction crosses the plane
/// (`|n_axis| > ½`), and its lateral displacement `L` (the displaced corners `moved` minus the
/// originals, in the plane's two coordinates) has a gradient of Frobenius norm below 1. Within
/// such a patch `x ↦ x + L(x)` is a contraction-perturbed identity, hence injective along any
/// segment the patch covers: the displaced patch is a graph over its plane (module docs).
fn axis_plane_key(mesh: &Mesh, field: &Field, moved: &[Vec3], t: usize) -> Option<[u32; 5]> {
    let tri = mesh.triangles[t].map(|v| v as usize);
    let [pa, pb, pc] = tri.map(|v| mesh.positions[v]);
    let axis = (0..3).find(|&i| pa[i] == pb[i] && pa[i] == pc[i])?;
    if !tri.iter().all(|&v| field.directions[v][axis].abs() > 0.5) {
        return None;
    }
    let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
    let d = |v: usize, i: usize| moved[v][i] as f64 - mesh.positions[v][i] as f64;
    let e = |x: Vec3, i: usize| x[i] as f64 - pa[i] as f64;
    // Edge matrix E = [b − a, c − a] and lateral differences F = [L_b − L_a, L_c − L_a].
    let (e00, e01, e10, e11) = (e(pb, u), e(pc, u), e(pb, w), e(pc, w));
    let det = e00 * e11 - e01 * e10;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let [a, b, c] = tri;
    let (f00, f01) = (d(b, u) - d(a, u), d(c, u) - d(a, u));
    let (f10, f11) = (d(b, w) - d(a, w), d(c, w) - d(a, w));
    // G = F · E⁻¹, E⁻¹ = [[e11, −e01], [−e10, e00]] / det.
    let g = [
        (f00 * e11 - f01 * e10) / det,
        (-f00 * e01 + f01 * e00) / det,
        (f10 * e11 - f11 * e10) / det,
        (-f10 * e01 + f11 * e00) / det,
    ];
    let frobenius2: f64 = g.iter().map(|x| x * x).sum();
    // NaN (a non-finite displacement) fails too.
    let limit = MAX_LATERAL_GRADIENT * MAX_LATERAL_GRADIENT;
    if frobenius2.partial_cmp(&limit) != Some(std::cmp::Ordering::Less) {
        return None;
    }
    // The first word is a NaN pattern, which no finite direction's bits (flat keys) can be.
    Some([u32::MAX - 2 - axis as u32, pa[axis].to_bits(), 0, 0, 0])
}

/// Runs the certificate for reach `reach` (mm) on the field's current weights (which the guard
/// only lowers afterwards: a smaller displacement along the same `n` keeps every argument).
pub(crate) fn certify(
    mesh: &Mesh,
    field: &Field,
    reach: f32,
    progress: &dyn Progress,
) -> Certificate {
    progress.phase("guard: certificate: patch keys", None);
    let grid = Grid::new(mesh, reach);
    let k = grid.radius(reach);
    // A vertex may end up clamped for some lowered weight if it is clamped now or starts below
    // the bed (the clamp is monotone in the weight otherwise).
    let (moved, maybe_clamped): (Vec<Vec3>, Vec<bool>) = (0..mesh.positions.len())
        .into_par_iter()
        .map(|v| {
            let (q, clamped) = displaced_position(mesh, field, v);
            let maybe = field.bed_z.is_some_and(|z| {
                field.weights[v] * field.heights[v] != 0.0 && (mesh.positions[v].z < z || clamped)
            });
            (q, maybe)
        })
        .unzip();
    let keys: Vec<[u32; 5]> = (0..mesh.triangles.len())
        .into_par_iter()
        .map(|t| {
            if mesh.triangles[t].iter().any(|&v| maybe_clamped[v as usize]) {
                return NO_KEY;
            }
            axis_plane_key(mesh, field, &moved, t).unwrap_or_else(|| key(mesh, field, t))
        })
        .collect();
    // Two displaced triangles can only meet if the originals are within 2D (D: the largest
    // displacement, measured exactly as the guard later measures the applied one), which is
    // usually far below R: the pair part gets its own, smaller neighbourhood radius.
    let largest = mesh
        .positions
        .par_iter()
        .zip(&moved)
        .map(|(p, q)| q.distance(*p))
        .reduce(|| 0.0, f32::max);
    let (pair_reach, kp) = match grid.radius(2.0 * largest) {
        kp if kp <= k => (2.0 * largest, kp),
        _ => (reach, k),
    };
    drop(moved);
    progress.phase("guard: certificate: grid", None);
    let vcells = grid.vertex_cells(mesh);
    let state = patch_ids(register(mesh, &grid, &vcells, &keys), &keys);
    drop(keys);
    progress.phase("guard: certificate: dilate", None);
    // Cells whose ray neighbourhood (k) is not certified; cells whose pair neighbourhood (kp)
    // is not: a subset, since a larger window is mixed whenever a smaller one is.
    // Box windows compose (radius kp, then k − kp, is radius k) and the combination is
    // associative: the k-window states come from the kp-window ones at the cost of k − kp.
    let pair_states = dilate_states(&grid, state, kp);
    let pair_open: Vec<bool> = pair_states.par_iter().map(|&s| s == MIXED).collect();
    let open: Vec<bool> = dilate_states(&grid, pair_states, k - kp)
        .par_iter()
        .map(|&s| s == MIXED)
        .collect();
    // Cell class bits: FLAGGED (pair-open), PAIR_SUPPORT (within kp of a pair-open cell: every
    // partner of a flagged triangle touches one) and RAY_SUPPORT (within k of a ray-open cell:
    // everything an uncertified vertex's ray can reach).
    let near_open = dilate_flags(&grid, open.clone(), k);
    let near_pair = dilate_flags(&grid, pair_open.clone(), kp);
    let class: Vec<u8> = (0..grid.cells())
        .into_par_iter()
        .map(|c| {
            (pair_open[c] as u8 * FLAGGED)
                | (near_pair[c] as u8 * PAIR_SUPPORT)
                | (near_open[c] as u8 * RAY_SUPPORT)
        })
        .collect();
    drop((near_open, near_pair, pair_open));
    progress.phase("guard: certificate: select", None);
    let triangle_class: Vec<u8> = (0..mesh.triangles.len())
        .into_par_iter()
        .with_min_len(4096)
        .map(|t| {
            let (lo, hi) = Grid::range(&vcells, mesh.triangles[t]);
            let mut c = 0;
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        c |= class[grid.index([x, y, z])];
                    }
                }
            }
            c
        })
        .collect();
    let with_class = |bit: u8| -> Vec<u32> {
        (0..mesh.triangles.len() as u32)
            .into_par_iter()
            .filter(|&t| triangle_class[t as usize] & bit != 0)
            .collect()
    };
    let flagged = with_class(FLAGGED);
    let (support, pair_support) = (with_class(RAY_SUPPORT), with_class(PAIR_SUPPORT));
    let ray_needed = mesh
        .positions
        .par_iter()
        .map(|&p| open[grid.index(grid.coord(p))])
        .collect();
    // (A vertex's own cell, not its padded range: its ray argument needs only the cells within
    // k of one cell holding it, and `coord(p)` is one.)
    Certificate {
        ray_needed,
        flagged,
        support,
        pair_support,
        reach,
        pair_reach,
    }
}

/// Registers every triangle in the cells its box overlaps; returns the cell states (EMPTY,
/// MIXED, or a triangle whose key all of the cell's triangles share).
fn register(mesh: &Mesh, grid: &Grid, vcells: &[[[u32; 3]; 2]], keys: &[[u32; 5]]) -> Vec<u32> {
    let cells: Vec<AtomicU32> = (0..grid.cells())
        .into_par_iter()
        .map(|_| AtomicU32::new(EMPTY))
        .collect();
    let add = |c: usize, t: u32| {
        let cell = &cells[c];
        if keys[t as usize] == NO_KEY {
            cell.store(MIXED, Ordering::Relaxed);
            return;
        }
        loop {
            let cur = cell.load(Ordering::Relaxed);
            if cur == MIXED || (cur != EMPTY && keys[cur as usize] == keys[t as usize]) {
                return;
            }
            if cur != EMPTY {
                cell.store(MIXED, Ordering::Relaxed);
                return;
            }
            if cell
                .compare_exchange(EMPTY, t, Ordering::Relaxed, Ordering::Relaxed)
                .is_ok()
            {
                return;
            }
        }
    };
    // Consecutive triangles mostly share cell and patch: skip the atomics then (the cell already
    // holds that patch, or is mixed, which adding an equal key does not change).
    let triangles: Vec<u32> = (0..mesh.triangles.len() as u32).collect();
    triangles.par_chunks(4096).for_each(|chunk| {
        let mut last = (usize::MAX, NO_KEY);
        for &t in chunk {
            let (lo, hi) = Grid::range(vcells, mesh.triangles[t as usize]);
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        let c = grid.index([x, y, z]);
                        let k = keys[t as usize];
                        if (c, k) != last || k == NO_KEY {
                            add(c, t);
                            last = (c, k);
                        }
                    }
                }
            }
        }
    });
    cells.into_iter().map(AtomicU32::into_inner).collect()
}

/// Replaces each pure cell's representative triangle by a dense id of its patch key, so that
/// equal patches compare as equal integers.
fn patch_ids(mut state: Vec<u32>, keys: &[[u32; 5]]) -> Vec<u32> {
    let mut distinct: Vec<[u32; 5]> = state
        .par_iter()
        .filter(|&&s| s < MIXED)
        .map(|&s| keys[s as usize])
        .collect();
    distinct.par_sort_unstable();
    distinct.dedup();
    state.par_iter_mut().filter(|s| **s < MIXED).for_each(|s| {
        *s = distinct.partition_point(|k| *k < keys[*s as usize]) as u32;
    });
    state
}

/// Per cell, the combined state of all cells within `k` (Chebyshev): EMPTY, one patch id, or
/// MIXED. The combination is associative, so three 1D passes do it.
fn dilate_states(grid: &Grid, state: Vec<u32>, k: usize) -> Vec<u32> {
    let combine = |a: u32, b: u32| match (a, b) {
        (EMPTY, x) | (x, EMPTY) => x,
        (MIXED, _) | (_, MIXED) => MIXED,
        (a, b) if a == b => a,
        _ => MIXED,
    };
    dilate(grid, state, k, EMPTY, combine)
}

/// Per cell, whether any cell within `k` is set.
fn dilate_flags(grid: &Grid, flags: Vec<bool>, k: usize) -> Vec<bool> {
    dilate(grid, flags, k, false, |a, b| a || b)
}

/// Separable box filter of radius `k` with an associative, commutative `combine` whose
/// identity is `none`: along x within rows, along y within z-slabs, along z across slabs (the
/// inner loops always run over contiguous x).
fn dilate<T: Copy + Send + Sync>(
    grid: &Grid,
    v: Vec<T>,
    k: usize,
    none: T,
    combine: impl Fn(T, T) -> T + Sync,
) -> Vec<T> {
    let [nx, ny, nz] = grid.dims;
    let slab = nx * ny;
    let window = |i: usize, n: usize| i.saturating_sub(k)..=(i + k).min(n - 1);
    let accumulate = |out: &mut [T], src: &[T]| {
        out.iter_mut()
            .zip(src)
            .for_each(|(o, &x)| *o = combine(*o, x));
    };
    let mut x = vec![none; v.len()];
    x.par_chunks_mut(nx)
        .zip(v.par_chunks(nx))
        .for_each(|(out, row)| {
            for (i, o) in out.iter_mut().enumerate() {
                *o = row[window(i, nx)].iter().fold(none, |a, &b| combine(a, b));
            }
        });
    drop(v);
    let mut y = vec![none; x.len()];
    y.par_chunks_mut(slab)
        .zip(x.par_chunks(slab))
        .for_each(|(out, src)| {
            for (j, row) in out.chunks_mut(nx).enumerate() {
                for j2 in window(j, ny) {
                    accumulate(row, &src[j2 * nx..(j2 + 1) * nx]);
                }
            }
        });
    let mut z = x;
    z.fill(none);
    z.par_chunks_mut(slab).enumerate().for_each(|(l, out)| {
        for l2 in window(l, nz) {
            accumulate(out, &y[l2 * slab..(l2 + 1) * slab]);
        }
    });
    z
}

/// The intersecting pairs `[i, j]` (`i < j`, sorted) of the displaced mesh `out` that involve a
/// flagged triangle; `bvh` is a BVH of the pair support over `out`. By the certificate these are
/// all of `out`'s intersecting pairs except, possibly, overlaps already present in the input
/// inside one flat patch.
pub(crate) fn flagged_pairs(out: &Mesh, bvh: &TriangleBvh, cert: &Certificate) -> Vec<[u32; 2]> {
    let mut flag = vec![false; out.triangles.len()];
    cert.flagged.iter().for_each(|&t| flag[t as usize] = true);
    let tri = &out.triangles;
    let mut pairs = bvh.overlapping_pairs(|i, j, ci, cj| {
        let hit = (flag[i as usize] || flag[j as usize])
            && triangles_intersect(*ci, tri[i as usize], *cj, tri[j as usize]);
        hit.then_some([i.min(j), i.max(j)])
    });
    pairs.par_sort_unstable();
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The separable dilation equals the brute-force combination over each Chebyshev window.
    #[test]
    fn dilation_matches_brute_force() {
        let grid = Grid {
            origin: Vec3::ZERO,
            inv: 1.0,
            dims: [7, 5, 6],
            pad: 0.0,
        };
        let mut seed = 7u32;
        let state: Vec<u32> = (0..grid.cells())
            .map(|_| {
                seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                match seed >> 28 {
                    0..=9 => EMPTY,
                    10 => MIXED,
                    x => x % 3,
                }
            })
            .collect();
        // Composed windows (how `certify` gets the ray windows from the pair ones) equal the
        // direct one, itself checked against brute force below.
        for k1 in 0..3 {
            for k2 in 0..3 {
                let composed = dilate_states(&grid, dilate_states(&grid, state.clone(), k1), k2);
                assert_eq!(composed, dilate_states(&grid, state.clone(), k1 + k2));
            }
        }
        for k in 0..5 {
            let got = dilate_states(&grid, state.clone(), k);
            let flags: Vec<bool> = state.iter().map(|&s| s == MIXED).collect();
            let got_flags = dilate_flags(&grid, flags.clone(), k);
            let [nx, ny, nz] = grid.dims.map(|d| d as i64);
            for z in 0..nz {
                for y in 0..ny {
                    for x in 0..nx {
                        let mut want = EMPTY;
                        let mut any = false;
                        let k = k as i64;
                        for dz in -k..=k {
                            for dy in -k..=k {
                                for dx in -k..=k {
                                    let (a, b, c) = (x + dx, y + dy, z + dz);
                                    if a < 0 || b < 0 || c < 0 || a >= nx || b >= ny || c >= nz {
                                        continue;
                                    }
                                    let s = state[grid.index([a, b, c].map(|v| v as usize))];
                                    any |= s == MIXED;
                                    want = match (want, s) {
                                        (EMPTY, s) => s,
                                        (w, EMPTY) => w,
                                        (w, s) if w == s => w,
                                        _ => MIXED,
                                    };
                                }
                            }
                        }
                        let i = grid.index([x, y, z].map(|v| v as usize));
                        assert_eq!(got[i], want, "k {k} at {x} {y} {z}");
                        assert_eq!(got_flags[i], any, "k {k} at {x} {y} {z}");
                    }
                }
            }
        }
    }
}

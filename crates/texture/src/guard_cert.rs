//! The guard's flat-patch certificate: which vertices' rays and which triangles' pair tests
//! provably find nothing, so that the exact queries run only on the rest (see [`certify`]).
//!
//! # The argument
//! A *flat patch* is a set of triangles whose displaced copies cannot intersect each other. Two
//! kinds, told apart by their key (docs/textures.md, "The flat-patch certificate"):
//! - *constant direction*: corners exactly in one plane `n·x = c`, all moving along that same
//!   unit `n` (bitwise equal; `n·normal > ½`, out of the face): the key of `guard_scan`, which
//!   also takes `n·normal < −½`. Moving along `n` keeps
//!   each point's projection on the plane, so the displaced patch is a graph over it;
//! - *axis plane* ([`axis_plane_key`]): corners sharing one coordinate bit for bit, directions
//!   crossing that plane out of the face (one key per orientation), and a lateral-displacement gradient `G` with `uᵀ·G·u > −1` for every
//!   unit `u` on every triangle (no direction compressed to nothing or folded back), so
//!   that `x ↦ x + L(x)` is injective along covered segments: again a graph over the plane.
//!
//! No triangle with a corner the bed clamp may move is in a patch. Let `D` be the largest
//! displacement (a displaced triangle stays within `D` of the original, so two displaced
//! triangles can only meet if the originals are within `2D`) and `R ≥ 2D` also bound the longest
//! wall/gap ray; `R` sets the cell size.
//!
//! Which triangles have a triangle of another key (or none) within `2D`, and which rays can
//! meet one, is decided on runs of consecutive triangles (`guard_runs`, exact box distances, a
//! coarse grid of the runs as a shortcut):
//! - **Pairs**: a triangle is *flagged* when a run of another key (or none) has its box within
//!   `2D` of the triangle's box on every axis. An unflagged triangle `T` has only triangles of
//!   its own patch `P` within `2D`; the displaced `P` is a graph over `P`'s own
//!   (non-overlapping) triangulation, so two of its triangles meet only where the originals do
//!   (a shared vertex or edge): `T` intersects nothing. So only pairs of two flagged triangles
//!   are tested ([`flagged_pairs`], a grid of the flagged ones; most candidates share a vertex
//!   with an embedded star or are separated in a coordinate projection, `guard_sep`, which needs
//!   no premise, and skip the exact test). For the axis-plane kind the graph argument needs the
//!   segment between two points of `P` to stay on `P`: where it would leave it, the boundary
//!   edge has a second triangle of another key within `2D`, which flags `T` — on a surface where
//!   every edge has a second triangle. That premise is checked locally ([`open_vertices`]):
//!   triangles at a vertex with unmatched half-edges get no axis-plane key. The constant-
//!   direction kind needs no premise (projections are kept pair by pair). A flagged triangle
//!   of an axis-plane patch whose foreign runs all lie in one other axis plane is cleared
//!   after all when a plane through the crease separates its displaced corners from theirs
//!   (`guard_crease`, the crease rule).
//! - **Rays**: a ray can only hit triangles whose boxes meet its segment's box; if all of those
//!   have the key of one of the vertex's own triangles, they lie in the plane through the vertex,
//!   which the ray crosses at `t = 0`: no hit, exactly what the ray cast would return. The rays'
//!   BVH holds the triangles the remaining rays' segment boxes meet. No premise on the mesh.
//!
//! Up to the `f32` rounding of the displaced coordinates, far below the angular separation of
//! any non-degenerate triangulation; the pipeline's `check` stage still runs the exact full test
//! on the output. `D` is measured on the displaced corners exactly as the guard measures the
//! applied displacement, which must not exceed it. On a box-like part the flagged region is the
//! band within about `2D` of the boxes of other keys' runs along the sharp edges, where two
//! planes meet; on a curved part nothing
//! is flat and everything is flagged (the certificate then only costs its runs).

use glam::Vec4;
use rayon::prelude::*;
use solidtex_mesh::intersect::triangles_intersect;
use solidtex_mesh::{Aabb, Mesh, Progress, Vec3};

use crate::guard::Rays;
use crate::guard_crease::Crease;
use crate::guard_fold::{axis_turned, is_candidate};
use crate::guard_join::box_pairs;
use crate::guard_runs::{Classes, RUN_CHUNK, RUN_LEN, Run, classify, runs};
#[cfg(doc)]
use crate::guard_sep::embedded_stars;
use crate::guard_sep::projected_apart;
use crate::stage::{Field, Tally, displaced_point};

/// The certificate's displacement pass in AVX2 lanes.
#[cfg(target_arch = "x86_64")]
mod lanes;

/// Most cells of the run grid (8 bytes each, plus two copies); coarser cells stay correct.
const MAX_CELLS: usize = 1 << 21;
/// No patch: the key of a triangle that is not flat or not moved along its plane normal.
pub(crate) const NO_KEY: u64 = u64::MAX;
/// Tag bits of an axis-plane key (`(tag | axis << 32 | coordinate bits)`: exact, one word).
pub(crate) const AXIS_TAG: u64 = 1 << 62;
/// Tag bits of a constant-direction key (`tag | dense id` of its exact 160-bit plane key).
const FLAT_TAG: u64 = 2 << 62;
/// A constant-direction triangle whose dense id is not assigned yet.
const FLAT_PENDING: u64 = u64::MAX - 1;
/// Vertex code bit of [`certify`]: the bed clamp may move the vertex.
const CLAMPED: u8 = 0x80;
/// Vertex code bit of [`certify`]: the vertex has unmatched half-edges ([`open_vertices`]).
const OPEN: u8 = 0x40;
/// Vertex code bit of [`certify`]: its direction is exactly along `−e_axis` (with `1 + axis` in
/// the low two bits).
const NEGATIVE: u8 = 0x08;

/// What the certificate leaves for the exact queries.
pub(crate) struct Certificate {
    /// Per vertex: its ray may hit something (cast it). Empty when certified without rays.
    pub ray_needed: Vec<bool>,
    /// Vertices whose inward ray hits nothing on the input but must be cast again on the
    /// displaced surface (pass 1b), ascending (`guard_runs`).
    pub recheck: Vec<u32>,
    /// Vertices with `ray_needed` whose inward ray pass 1b need not cast again (`guard_runs`:
    /// its exit rule can accept no hit there), ascending.
    pub quiet: Vec<u32>,
    /// Every vertex displaced by the weights certified (taken by the guard as its output).
    pub moved: Vec<Vec3>,
    /// Vertices the bed clamp moved in `moved` (the stage reports it).
    pub clamped: usize,
    /// The stage's tally of `moved` on the weights certified (the stage reports it when
    /// `moved` is its output).
    pub tally: Tally,
    /// The largest vertex displacement in `moved` (mm), `max |moved − p|`.
    pub largest: f32,
    /// Triangles whose pairs must be tested.
    pub flagged: Vec<u32>,
    /// Triangles the rays of the uncertified vertices can reach.
    pub support: Vec<u32>,
    /// The reach `R` the certificate holds for (mm).
    pub reach: f32,
    /// The pair reach `2D` the pair part holds for (mm): the displaced mesh's largest vertex
    /// displacement must not exceed half of it.
    pub pair_reach: f32,
    /// The runs of triangles (`guard_runs`, in triangle order, covering every triangle once)
    /// with the boxes of their *original* corners: pass 1b finds the triangles near its rays
    /// run by run (`guard_wall::thicken_walls`), for any weights.
    pub runs: Vec<Run>,
    /// The fold rule's candidates on `moved` (`guard_fold::fold_candidates`' set), ascending.
    pub fold_candidates: Vec<u32>,
    /// Every vertex position of the mesh is finite (`true` only then), so each run's box holds
    /// its corners (a NaN corner drops out of `min`/`max`): pass 1b may find the 1-rings run by
    /// run.
    pub finite: bool,
}

/// A uniform grid over the mesh's box.
pub(crate) struct Grid {
    origin: Vec3,
    inv: f32,
    pub dims: [usize; 3],
    /// The last cell's coordinate per axis, `dims − 1` as `f32` (exact: [`MAX_CELLS`] is far
    /// below 2²⁴).
    top: [f32; 3],
    /// A few ulps of the largest coordinate: points are registered over `p ± pad`, so rounding
    /// in the cell coordinates never drops a cell an exact point touches.
    pub pad: f32,
}

impl Grid {
    /// [`Grid::over`] the mesh's box.
    #[cfg(test)]
    pub(crate) fn new(mesh: &Mesh, reach: f32, cells_per_reach: f32) -> Grid {
        Grid::over(mesh.bounding_box(), reach, cells_per_reach)
    }

    /// Cells of about `reach / cells_per_reach` over the box `bb` of a mesh's positions
    /// (`radius(reach)` is then `cells_per_reach`, rounded up), coarser when there would be
    /// more than [`MAX_CELLS`].
    pub(crate) fn over(bb: Aabb, reach: f32, cells_per_reach: f32) -> Grid {
        let size = bb.size().max(Vec3::splat(1e-6));
        let pad = bb.min.abs().max(bb.max.abs()).max_element() * 8.0 * f32::EPSILON;
        // Slightly over R / cells_per_reach, so that `radius(reach)` is exactly CELLS_PER_REACH.
        let reach = reach + 4.0 * pad;
        let mut s = (reach * 1.002 / cells_per_reach).max(1e-6 * size.max_element());
        loop {
            let dims = (size / s).ceil().as_uvec3().max(glam::UVec3::ONE) + 1;
            let cells = dims.x as usize * dims.y as usize * dims.z as usize;
            if cells <= MAX_CELLS {
                let dims = [dims.x as usize, dims.y as usize, dims.z as usize];
                return Grid {
                    origin: bb.min,
                    inv: 1.0 / s,
                    dims,
                    top: dims.map(|n| (n - 1) as f32),
                    pad,
                };
            }
            s *= 1.25;
        }
    }
    pub(crate) fn cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
    /// Cell coordinates of `p`, clamped to the grid (monotone in each coordinate).
    #[inline]
    pub(crate) fn coord(&self, p: Vec3) -> [usize; 3] {
        // For `q ≥ 0` truncation is `floor`; negatives and NaN go to 0 either way (`max`), so this
        // is `floor(q).max(0)` without the (non-inlined, without SSE 4.1) `floorf` calls. Clamped
        // to the last cell before the conversion (the same cell: truncation is monotone and
        // `top` is an integer), so that it is the short `f32 → i32` one (x86 has no unsigned
        // `f32 → u64` instruction: the `usize` one took about twice the instructions).
        let q = (p - self.origin) * self.inv;
        let c = |x: f32, top: f32| x.max(0.0).min(top) as i32 as usize;
        [
            c(q.x, self.top[0]),
            c(q.y, self.top[1]),
            c(q.z, self.top[2]),
        ]
    }
    pub(crate) fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }
    /// Neighbourhood radius in cells that covers the distance `r`, with slack for the rounding
    /// of a vertex's own (unpadded) cell coordinate: a few `pad`, and 0.1 %.
    pub(crate) fn radius(&self, r: f32) -> usize {
        ((r + 4.0 * self.pad) * 1.001 * self.inv).ceil() as usize
    }
}

/// Constant-direction key of triangle `t` (`None` when it is not flat or not moved along its
/// plane normal, towards its outer side): direction bits and plane offset bits, as in
/// `guard_scan`. (The caller excludes corners the bed clamp may move.) The outer side: all
/// triangles of a key then share one orientation, and a vertex's direction points out of its
/// own faces, which pass 1b's exit rule needs to reject them as a wall's other side
/// (`guard_runs`, the re-checked rays).
fn flat_key(mesh: &Mesh, field: &Field, t: usize) -> Option<[u32; 5]> {
    let [a, b, c] = mesh.triangles[t].map(|v| v as usize);
    let n = field.directions[a];
    if n == Vec3::ZERO || field.directions[b] != n || field.directions[c] != n {
        return None;
    }
    let nd = n.as_dvec3();
    let off = mesh.positions[a].as_dvec3().dot(nd);
    if mesh.positions[b].as_dvec3().dot(nd) != off || mesh.positions[c].as_dvec3().dot(nd) != off {
        return None;
    }
    let normal = mesh.triangle_normal_f64(t);
    let len = normal.length();
    // Also rejects zero-area (and NaN) triangles: the comparison is false for them.
    if normal.dot(nd).partial_cmp(&(0.5 * len)) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let o = off.to_bits();
    Some([
        n.x.to_bits(),
        n.y.to_bits(),
        n.z.to_bits(),
        (o >> 32) as u32,
        o as u32,
    ])
}

/// The local premise of the axis-plane patches: per vertex, whether its half-edges may be
/// unmatched. A corner `a` of triangle `(a, b, c)` has the out-neighbour `b` and the
/// in-neighbour `c`; `a`'s residue is `Σ h(out) − Σ h(in)` (wrapping, `h` a 64-bit mix of the
/// index). Around a vertex of a closed, consistently oriented surface the fan telescopes to 0
/// (each `a → w` is matched by a `w → a`). A vertex on a boundary (an open fan `w₀ … w_k`) has
/// the residue `h(w₀) − h(w_k) ≠ 0`, always (`h` is a bijection); several open fans, a
/// non-manifold or inconsistently oriented edge leave a non-zero sum unless the mixed hashes
/// cancel exactly (probability about 2⁻⁶⁴ per vertex). Such a vertex is *open*: no triangle
/// touching it gets an axis-plane key, so every boundary edge lies on a triangle of another key
/// (or none), which flags the patch triangles within `2D` of it — which is what the coverage
/// argument of the axis-plane patches needs (docs/textures.md, "The flat-patch certificate").
/// The residues are summed in the certificate's sweep over the triangles ([`keyed_runs`], one
/// plain array per part of the triangles, [`add_residues`]); this adds the parts up per vertex,
/// sets [`OPEN`] in the open vertices' `code` (one per vertex) and says whether there is any.
fn open_vertices(parts: &[&[u64]], code: &mut [u8]) -> bool {
    const CHUNK: usize = 1 << 13;
    let nv = code.len();
    // Vertex `v`'s sum over the parts (wrapping adds).
    let sum = |v: usize| {
        parts[1..]
            .iter()
            .fold(parts[0][v], |s, p| s.wrapping_add(p[v]))
    };
    // Per chunk, whether any sum is not 0 (an `or` of the sums as they are added, with no
    // array of sums: a closed mesh reads the parts once and writes nothing), then the bits of
    // a chunk where one is.
    code.par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(k, code)| {
            let range = k * CHUNK..(k * CHUNK + CHUNK).min(nv);
            let any = match parts {
                [p] => p[range.clone()].iter().fold(0u64, |a, &s| a | s),
                [p, q] => p[range.clone()]
                    .iter()
                    .zip(&q[range.clone()])
                    .fold(0u64, |a, (&s, &r)| a | s.wrapping_add(r)),
                _ => range.clone().fold(0u64, |a, v| a | sum(v)),
            };
            if any == 0 {
                return false;
            }
            for (c, v) in code.iter_mut().zip(range) {
                *c |= (sum(v) != 0) as u8 * OPEN;
            }
            true
        })
        .reduce(|| false, |a, b| a | b)
}

/// The premise's hash `h` of vertex `v`: splitmix64's finaliser, a bijection on `u64`, so
/// distinct indices never share a hash.
#[inline(always)]
fn residue_hash(v: u32) -> u64 {
    let mut z = (v as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Adds triangle `(a, b, c)`'s terms to the residues ([`open_vertices`]): `h(out) − h(in)` at
/// each corner (wrapping; the order of the additions does not matter).
#[cfg(test)]
fn add_residues(residue: &mut [u64], tri: [u32; 3]) {
    add_hashed_residues(residue, tri, tri.map(residue_hash));
}

/// [`add_residues`] with the corners' hashes given.
#[inline(always)]
fn add_hashed_residues(residue: &mut [u64], [a, b, c]: [u32; 3], [ha, hb, hc]: [u64; 3]) {
    for (v, d) in [
        (a, hb.wrapping_sub(hc)),
        (b, hc.wrapping_sub(ha)),
        (c, ha.wrapping_sub(hb)),
    ] {
        let r = &mut residue[v as usize];
        *r = r.wrapping_add(d);
    }
}

/// The axis-plane key of the plane `x_axis = c` (`c` as bits), for the triangles whose normal
/// points along `−e_axis` (`negative`) or `+e_axis`: one orientation per key, so that a vertex
/// whose direction points out of its faces (which the key requires) points out of every
/// triangle of its key (pass 1b's exit rule then rejects them, `guard_runs`).
#[inline]
pub(crate) fn axis_key(axis: usize, c: u32, negative: bool) -> u64 {
    AXIS_TAG | (negative as u64) << 34 | (axis as u64) << 32 | c as u64
}

/// The unit normal `±e_axis` of the triangles of an [`axis_key`] (the sign of its
/// orientation); `None` for a constant-direction key or none. A key's triangle has corners
/// with one coordinate equal bit for bit, so its `f32` face normal (`guard_wall`) has exactly
/// zero components off the axis, and its sign is the orientation `det` the key was given by
/// (exact in `f64`) unless the triangle is degenerate to `f32` rounding (as pass 1b's exit
/// rule already assumes for same-key triangles).
pub(crate) fn axis_key_normal(key: u64) -> Option<Vec3> {
    if key == NO_KEY || key & (3 << 62) != AXIS_TAG {
        return None;
    }
    let mut n = Vec3::ZERO;
    n[((key >> 32) & 3) as usize] = if (key >> 34) & 1 == 1 { -1.0 } else { 1.0 };
    Some(n)
}

/// Largest allowed compression of a triangle's lateral displacement: every unit `u` of its
/// plane must have `uᵀ·G·u > −MAX_LATERAL_COMPRESSION` (`G` the gradient of `L`; below 1, with
/// room for the `f64` rounding of its computation).
const MAX_LATERAL_COMPRESSION: f64 = 0.99;

/// Key of an *axis-plane patch*: triangle `t` lies exactly in a plane `x_axis = c` (its three
/// corners share that coordinate bit for bit), every corner's direction crosses the plane
/// towards the triangle's outer side (`n_axis > ½` along its normal; one key per orientation,
/// [`axis_key`]), and its lateral displacement `L` (the displaced corners `moved` minus the
/// originals, in the plane's two coordinates) has a gradient `G` with `uᵀ·G·u > −1` for every
/// unit `u` (the smallest eigenvalue of its symmetric part above −1). Within such a patch
/// `x ↦ x + L(x)` is injective along any segment the patch covers: for `x ≠ y` on it,
/// `φ(s) = (x − y)·(z + L(z))` at `z = y + s·(x − y)` has the derivative
/// `|x − y|²·(1 + ûᵀ·G·û) > 0` on every triangle the segment crosses (`L` is continuous and
/// linear on each), so `φ(1) > φ(0)` and `x + L(x) ≠ y + L(y)`: the displaced patch is a graph
/// over its plane (module docs). (Until session 11 the test was a Frobenius norm `‖G‖ < 1`,
/// which implies this one: `|uᵀ·G·u| ≤ ‖G‖`; steep patterns along rotating directions often
/// have `‖G‖ ≥ 1` from a shear that never folds.)
fn axis_plane_key(mesh: &Mesh, field: &Field, moved: &[Vec3], t: usize) -> Option<u64> {
    let tri = mesh.triangles[t].map(|v| v as usize);
    let [pa, pb, pc] = tri.map(|v| mesh.positions[v]);
    // One copy per axis, as `axis_fast_key`: constant coordinate indices (a run-time index goes
    // through `Vec3`'s checked `Index`).
    match (0..3).find(|&i| pa[i] == pb[i] && pa[i] == pc[i])? {
        0 => axis_plane_key_on::<0>(mesh, field, moved, tri),
        1 => axis_plane_key_on::<1>(mesh, field, moved, tri),
        _ => axis_plane_key_on::<2>(mesh, field, moved, tri),
    }
}

/// [`axis_plane_key`] for a triangle whose corners share coordinate `A`.
#[inline(always)]
fn axis_plane_key_on<const A: usize>(
    mesh: &Mesh,
    field: &Field,
    moved: &[Vec3],
    tri: [usize; 3],
) -> Option<u64> {
    let (u, w) = ((A + 1) % 3, (A + 2) % 3);
    let [pa, pb, pc] = tri.map(|v| mesh.positions[v].to_array());
    let e = |x: [f32; 3], i: usize| x[i] as f64 - pa[i] as f64;
    // Edge matrix E = [b − a, c − a] (exact differences and products: `det` is 0 exactly for a
    // degenerate triangle, which belongs to no patch). `det` is the normal's `A` component
    // (`u, w` cyclic after `A`): its sign is the orientation.
    let (e00, e01, e10, e11) = (e(pb, u), e(pc, u), e(pb, w), e(pc, w));
    let det = e00 * e11 - e01 * e10;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let negative = det < 0.0;
    let dirs = tri.map(|v| field.directions[v].to_array());
    let out = |n: [f32; 3]| if negative { -n[A] } else { n[A] };
    if !dirs.iter().all(|&n| out(n) > 0.5) {
        return None;
    }
    let key = axis_key(A, pa[A].to_bits(), negative);
    // Directions along the axis exactly (the interior of an axis-aligned face): the displaced
    // in-plane coordinates are the original ones bit for bit (`p + 0·d` rounds to `p`), so the
    // lateral displacement and its gradient are 0 (a non-finite displacement is left to the
    // general test below, which rejects it).
    if tri.iter().zip(&dirs).all(|(&v, n)| {
        n[u] == 0.0 && n[w] == 0.0 && (field.weights[v] * field.heights[v]).is_finite()
    }) {
        return Some(key);
    }
    // Lateral differences F = [L_b − L_a, L_c − L_a].
    let q = tri.map(|v| moved[v].to_array());
    let p = [pa, pb, pc];
    let d = |k: usize, i: usize| q[k][i] as f64 - p[k][i] as f64;
    // The margin of MAX_LATERAL_COMPRESSION covers the f64 rounding of G only while the
    // triangle is not tiny against its coordinates: each rounding of `moved − p` and of the
    // products F·adj(E) is at most about `ε·X·|E|` (`X` the largest coordinate magnitude),
    // which `1/det` turns into an error of G of order `ε·X·e_max/|det|` (a loose constant:
    // a few thousand), ≤ 1e-3 here whatever ‖G‖ (review11b).
    let x_max = (0..3).flat_map(|k| [q[k], p[k]]).fold(0.0f32, |m, x| {
        m.max(Vec3::from_array(x).abs().max_element())
    }) as f64;
    let e_max = e00.abs().max(e01.abs()).max(e10.abs()).max(e11.abs());
    let tiny = 1e-9 * x_max * e_max;
    if det.abs().is_nan() || tiny.is_nan() || det.abs() <= tiny {
        return None;
    }
    let (f00, f01) = (d(1, u) - d(0, u), d(2, u) - d(0, u));
    let (f10, f11) = (d(1, w) - d(0, w), d(2, w) - d(0, w));
    // G = F · E⁻¹, E⁻¹ = [[e11, −e01], [−e10, e00]] / det.
    let g = [
        (f00 * e11 - f01 * e10) / det,
        (-f00 * e01 + f01 * e00) / det,
        (f10 * e11 - f11 * e10) / det,
        (-f10 * e01 + f11 * e00) / det,
    ];
    // Smallest eigenvalue of the symmetric part `m − r` (`m` the mean of the diagonal,
    // `r = √(((g₀₀ − g₁₁)/2)² + ((g₀₁ + g₁₀)/2)²)`) above `−MAX_LATERAL_COMPRESSION`, i.e.
    // `a = m + MAX_LATERAL_COMPRESSION > r`, without the square root. NaN (a non-finite
    // displacement) fails both comparisons.
    let (m, h, o) = (
        0.5 * (g[0] + g[3]),
        0.5 * (g[0] - g[3]),
        0.5 * (g[1] + g[2]),
    );
    let a = m + MAX_LATERAL_COMPRESSION;
    // The margin below −1 must cover the `f64` rounding of `G`, about 2ε·κ(E)·‖G‖ for a
    // triangle of aspect ratio κ: with ‖G‖ under 10⁶ (no remeshed part comes near) it does for
    // κ < 10⁷ (review11b).
    let bounded = m.abs() < 1e6 && h * h + o * o < 1e12;
    if !(bounded && a > 0.0 && a * a > h * h + o * o) {
        return None;
    }
    Some(key)
}

/// [`axis_plane_key`] for a triangle whose three corners all move exactly along `axis`, towards
/// `−e_axis` when `negative` (checked per vertex by the caller, with finite displacements): the
/// same key when its corners share that coordinate, it is not degenerate and its normal points
/// the same way, `None` (try the general test) otherwise. A non-degenerate triangle shares at
/// most one coordinate, so `axis` is the axis the general test would find, its direction test
/// passes and its lateral displacement is 0. With the key, whether the fold rule must look at
/// the triangle on `moved` (`guard_fold::axis_turned`: its corners keep their in-plane
/// coordinates, so only their `axis` coordinates are read).
#[inline]
fn axis_fast_key(
    mesh: &Mesh,
    moved: &[Vec3],
    tri: [u32; 3],
    axis: usize,
    negative: bool,
) -> Option<(u64, bool)> {
    // One copy per axis: with constant coordinate indices the corners' components are plain
    // loads (a run-time index goes through `Vec3`'s checked `Index`, most of this pass's cost).
    match axis {
        0 => axis_fast_key_on::<0>(mesh, moved, tri, negative),
        1 => axis_fast_key_on::<1>(mesh, moved, tri, negative),
        _ => axis_fast_key_on::<2>(mesh, moved, tri, negative),
    }
}

/// [`axis_fast_key`] for `axis = A`.
#[inline(always)]
fn axis_fast_key_on<const A: usize>(
    mesh: &Mesh,
    moved: &[Vec3],
    tri: [u32; 3],
    negative: bool,
) -> Option<(u64, bool)> {
    let p = tri.map(|v| mesh.positions[v as usize].to_array());
    fast_key_of::<A>(p, || tri.map(|v| moved[v as usize].to_array()[A]), negative)
}

/// [`axis_fast_key_on`] from the corners `p` and, read only once the key is certain to be
/// taken, their displaced coordinates along `A` (`heights`).
#[inline(always)]
fn fast_key_of<const A: usize>(
    [pa, pb, pc]: [[f32; 3]; 3],
    heights: impl FnOnce() -> [f32; 3],
    negative: bool,
) -> Option<(u64, bool)> {
    if pa[A] != pb[A] || pa[A] != pc[A] {
        return None;
    }
    let (u, w) = ((A + 1) % 3, (A + 2) % 3);
    let e = |x: [f32; 3], i: usize| x[i] as f64 - pa[i] as f64;
    let det = e(pb, u) * e(pc, w) - e(pc, u) * e(pb, w);
    // Non-degenerate, finite, and the normal's sign the direction's: `det` with the sign of the
    // direction flipped in (one xor) is finite and positive (`0 < s < ∞`: its bits lie in
    // `1..=f64::MAX.to_bits()`, which excludes zeros, negatives, infinities and NaN; one
    // unsigned comparison).
    let s = det.to_bits() ^ ((negative as u64) << 63);
    if s.wrapping_sub(1) >= f64::MAX.to_bits() {
        return None;
    }
    let [ha, hb, hc] = heights().map(|h| h as f64);
    let lateral = [e(pb, u), e(pb, w), e(pc, u), e(pc, w)];
    let turned = axis_turned(lateral, [hb - ha, hc - ha], det);
    Some((axis_key(A, pa[A].to_bits(), negative), turned))
}

/// Runs the certificate for reach `reach` (mm) on the field's current weights, and, with
/// `rays`, decides which vertices' rays must be cast. A certificate holds for the weights it was
/// computed on only: the crease rule's separations are of the displaced corners, which lowering
/// weights moves, so after any attenuation certify again (as the guard does).
pub(crate) fn certify(
    mesh: &Mesh,
    field: &Field,
    reach: f32,
    rays: Option<&Rays>,
    progress: &dyn Progress,
) -> Certificate {
    certify_with(mesh, field, reach, rays, true, progress)
}

/// [`certify`] with `rays`, for the reach those rays need: the largest [`Rays::reach`] over the
/// vertices, taken in the certificate's displacement pass (which reads each vertex's weight,
/// height and direction anyway) instead of a sweep of its own.
pub(crate) fn certify_rays(
    mesh: &Mesh,
    field: &Field,
    rays: &Rays,
    progress: &dyn Progress,
) -> Certificate {
    certify_inner(mesh, field, None, Some(rays), true, progress)
}

/// [`certify`], with the crease rule (`guard_crease`) on or off (the tests compare both).
pub(crate) fn certify_with(
    mesh: &Mesh,
    field: &Field,
    reach: f32,
    rays: Option<&Rays>,
    with_crease: bool,
    progress: &dyn Progress,
) -> Certificate {
    certify_inner(mesh, field, Some(reach), rays, with_crease, progress)
}

/// [`certify_with`] for the given `reach`, or (`None`) for the one `rays` need
/// ([`certify_rays`]).
fn certify_inner(
    mesh: &Mesh,
    field: &Field,
    reach: Option<f32>,
    rays: Option<&Rays>,
    with_crease: bool,
    progress: &dyn Progress,
) -> Certificate {
    progress.phase("guard: certificate: displace", None);
    let measure = rays.filter(|_| reach.is_none());
    let (moved, mut code, corners, m) = displace_and_code(mesh, field, measure);
    let (clamped, largest, finite, tally) = (m.clamped, m.largest, m.finite, m.tally);
    let reach = reach.unwrap_or(m.reach);
    // The mesh's box from the same pass; where a coordinate is not finite (or a sum
    // overflowed), `Mesh::bounding_box` as before (its minima and maxima then depend on the
    // order).
    let bb = if finite { m.bb } else { mesh.bounding_box() };
    // Two displaced triangles can only meet if the originals are within 2D (D: the largest
    // displacement, measured exactly as the guard later measures the applied one, in the
    // displacement pass above), which is usually far below R: the pair part gets its own,
    // smaller neighbourhood radius.
    let pair_reach = 2.0 * largest;
    // The premise, the patch keys, the fold rule's candidates and the runs in one sweep over
    // the triangles (`keyed_runs`).
    progress.phase("guard: certificate: keys and runs", None);
    let (runs, fold_candidates) = keyed_runs(mesh, field, &moved, &corners, &mut code, 0.5 * reach);
    drop(corners);
    progress.phase("guard: certificate: classify", None);
    let crease = with_crease
        .then(|| Crease::new(mesh, &moved, largest, bb))
        .flatten();
    let classes = classify(
        mesh,
        bb,
        finite,
        field,
        &runs,
        pair_reach,
        reach,
        rays,
        crease.as_ref(),
        progress,
    );
    let Classes {
        flagged,
        ray_needed,
        recheck,
        quiet,
        support,
    } = classes;
    Certificate {
        ray_needed,
        recheck,
        quiet,
        moved,
        clamped,
        tally,
        largest,
        flagged,
        support,
        reach,
        pair_reach,
        runs,
        fold_candidates,
        finite,
    }
}

/// Per vertex, what the triangle sweep ([`keyed_runs`]) reads of each corner, side by side: one
/// bounds check and one cache line per corner instead of one per array. The position, the
/// displaced coordinate along the axis of its code (`lift`; 0 without one), the premise's hash
/// ([`residue_hash`]) and the code of the displacement pass (no [`OPEN`] bit).
#[derive(Clone, Copy, Default)]
#[repr(C)]
pub(crate) struct Corner {
    p: [f32; 3],
    lift: f32,
    hash: u64,
    code: u8,
}

impl Corner {
    /// The position in the lanes `x, y, z` (and `lift` in `w`, which no box reads): one
    /// 16-byte load (`repr(C)`: `p` and `lift` side by side), so that the sweep's boxes take
    /// four-lane `min`/`max`. glam's `Vec4` and `Vec3` both compute `min` as
    /// `if a < b { a } else { b }` per lane (SSE `minps` is that too, NaN and signed zeros
    /// included; `max` likewise), so the boxes are those of `Vec3` bit for bit.
    #[inline(always)]
    fn lanes(&self) -> Vec4 {
        Vec4::new(self.p[0], self.p[1], self.p[2], self.lift)
    }
}

/// The certificate's pass over the vertices: every vertex displaced by the current weights,
/// its code byte, what the triangle sweep reads of it ([`Corner`]), and the [`Measures`] (with
/// `measure`, the largest [`Rays::reach`] too).
fn displace_and_code(
    mesh: &Mesh,
    field: &Field,
    measure: Option<&Rays>,
) -> (Vec<Vec3>, Vec<u8>, Vec<Corner>, Measures) {
    // Per vertex, a code byte: CLAMPED (may be moved by the bed clamp), OPEN (set by the
    // premise), and in the low bits `1 + axis` (plus NEGATIVE towards `−e_axis`) when its
    // direction is exactly along that axis with a finite displacement (the axis-plane fast
    // path of `axis_plane_key`, decided once per vertex). One pass writes the arrays in place
    // and takes every measure (each a sweep of its own before sessions 15 and 18).
    const CHUNK: usize = 1 << 13;
    let nv = mesh.positions.len();
    let (mut moved, mut code) = (vec![Vec3::ZERO; nv], vec![0u8; nv]);
    let mut corners = vec![Corner::default(); nv];
    #[cfg(target_arch = "x86_64")]
    let avx2 = std::is_x86_feature_detected!("avx2");
    let m = moved
        .par_chunks_mut(CHUNK)
        .zip(code.par_chunks_mut(CHUNK))
        .zip(corners.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(k, ((moved, code), corners))| {
            let mut m = Measures::default();
            let range = k * CHUNK..k * CHUNK + moved.len();
            let input = VertexSlices {
                base: k * CHUNK,
                p: &mesh.positions[range.clone()],
                w: &field.weights[range.clone()],
                h: &field.heights[range.clone()],
                n: &field.directions[range],
            };
            let mut done = 0;
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: the CPU supports AVX2 (checked above).
                done = unsafe {
                    lanes::vertices_avx2(&input, field.bed_z, measure, moved, code, corners, &mut m)
                };
            }
            // The chunk's slices, zipped: no index check per array and vertex.
            let rest = input.p[done..]
                .iter()
                .zip(&input.w[done..])
                .zip(&input.h[done..])
                .zip(&input.n[done..]);
            let outputs = moved[done..]
                .iter_mut()
                .zip(&mut code[done..])
                .zip(&mut corners[done..]);
            for (v, (((q_out, c_out), corner), (((&p, &w), &h), &n))) in
                (input.base + done..).zip(outputs.zip(rest))
            {
                (*q_out, *c_out, *corner) =
                    vertex_step(v as u32, p, w, h, n, field.bed_z, measure, &mut m);
            }
            m
        })
        .reduce(Measures::default, Measures::join);
    (moved, code, corners, m)
}

/// One chunk of the field's arrays, from vertex `base` on.
struct VertexSlices<'a> {
    base: usize,
    p: &'a [Vec3],
    w: &'a [f32],
    h: &'a [f32],
    n: &'a [Vec3],
}

/// [`displace_and_code`] for vertex `v` at `p` with weight `w`, height `h` and direction `n`:
/// its displaced position, code and [`Corner`], its measures added to `m`. (The AVX2 lanes,
/// `lanes::vertices_avx2`, do the same operations four vertices at a time.)
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn vertex_step(
    v: u32,
    p: Vec3,
    w: f32,
    h: f32,
    n: Vec3,
    bed_z: Option<f32>,
    measure: Option<&Rays>,
    m: &mut Measures,
) -> (Vec3, u8, Corner) {
    let (q, clamped) = displaced_point(p, w, h, n, bed_z);
    let d = w * h;
    // A vertex may end up clamped for some lowered weight if it is clamped now or starts below
    // the bed (the clamp is monotone in the weight otherwise).
    let maybe = bed_z.is_some_and(|z| d != 0.0 && (p.z < z || clamped));
    // The one axis (if any) the direction is exactly along (`|n_a| > ½`, the other two
    // components 0), with a finite displacement, and which way.
    let axis = if !d.is_finite() {
        0
    } else if n.y == 0.0 && n.z == 0.0 && n.x.abs() > 0.5 {
        1 | ((n.x < 0.0) as u8 * NEGATIVE)
    } else if n.z == 0.0 && n.x == 0.0 && n.y.abs() > 0.5 {
        2 | ((n.y < 0.0) as u8 * NEGATIVE)
    } else if n.x == 0.0 && n.y == 0.0 && n.z.abs() > 0.5 {
        3 | ((n.z < 0.0) as u8 * NEGATIVE)
    } else {
        0
    };
    let code = (maybe as u8 * CLAMPED) | axis;
    let corner = Corner {
        p: p.to_array(),
        lift: match axis & 3 {
            0 => 0.0,
            a => q.to_array()[(a - 1) as usize],
        },
        hash: residue_hash(v),
        code,
    };
    m.clamped += clamped as usize;
    m.bb.grow(p);
    let t = &mut m.tally;
    t.displaced += (q != p) as usize;
    t.masked += (w == 0.0) as usize;
    t.blended += (w > 0.0 && w < 1.0) as usize;
    t.min_d = t.min_d.min(d);
    t.max_d = t.max_d.max(d);
    m.largest = m.largest.max(q.distance(p));
    if let Some(rays) = measure {
        m.reach = m.reach.max(rays.reach(d, n));
    }
    // Branch-free: a NaN or infinite coordinate makes the sum non-finite (an overflowing sum
    // of finite ones only gives up the shortcut it gates).
    m.finite &= (p.x + p.y + p.z).is_finite();
    (q, code, corner)
}

/// Patch key of triangle `t` and whether it is a fold candidate on `moved` (`guard_fold`'s
/// set), from the vertex codes of the displacement pass: [`NO_KEY`] at a corner the bed clamp
/// may move; an axis-plane key (the fast path of [`axis_fast_key`] where all three corners move
/// exactly along one axis, else [`axis_plane_key`]) unless a corner is [`OPEN`]; else a
/// constant-direction one ([`FLAT_PENDING`], with its 160-bit key) or none. Before the premise
/// has set any [`OPEN`] bit, the key the triangle has on a closed mesh. The fast path decides
/// the candidate from the corners' heights alone (`axis_turned`), without reading directions.
#[inline(always)]
fn triangle_key(
    mesh: &Mesh,
    field: &Field,
    moved: &[Vec3],
    code: &[u8],
    t: usize,
) -> (u64, Option<[u32; 5]>, bool) {
    let tri = mesh.triangles[t];
    let c = tri.map(|v| code[v as usize]);
    if (c[0] | c[1] | c[2]) & CLAMPED != 0 {
        return (NO_KEY, None, is_candidate(moved, &field.directions, tri));
    }
    let closed = (c[0] | c[1] | c[2]) & OPEN == 0;
    if closed
        && c[0] != 0
        && c[0] == c[1]
        && c[1] == c[2]
        && let Some((k, turned)) = axis_fast_key(
            mesh,
            moved,
            tri,
            ((c[0] & 3) - 1) as usize,
            c[0] & NEGATIVE != 0,
        )
    {
        return (k, None, turned);
    }
    let candidate = is_candidate(moved, &field.directions, tri);
    if let Some(k) = closed
        .then(|| axis_plane_key(mesh, field, moved, t))
        .flatten()
    {
        return (k, None, candidate);
    }
    match flat_key(mesh, field, t) {
        Some(f) => (FLAT_PENDING, Some(f), candidate),
        None => (NO_KEY, None, candidate),
    }
}

/// `Vec3::max_element` of the lanes `x, y, z` of `d` (the same order of comparisons, so the
/// same value for NaN lanes too): the width of a run's box ([`keyed_runs`]).
#[inline(always)]
fn extent(d: Vec4) -> f32 {
    let max = |a, b| if a > b { a } else { b };
    max(max(d.x, d.y), d.z)
}

/// Most parts of the triangles [`keyed_runs`] sums residues for, one `u64` per vertex each.
const MAX_PARTS: usize = 4;

/// The runs of the patch keys (`guard_runs::runs`: the same runs, in the same order, with the
/// same keys) and the fold rule's candidates on `moved` (ascending), from one sweep over the
/// triangles, which also sums the premise's residues ([`open_vertices`]) and sets the [`OPEN`]
/// bits in `code`. Each triangle's corners are read once for all of it (session 18: the
/// premise, the keys and the runs were three sweeps). The keys are taken before the premise
/// is known, i.e. as on a closed mesh; when some vertex is open, they are taken again with its
/// bits, by the separate passes ([`keyed_runs_by_passes`], the reference). A constant-direction
/// key gets its dense id (the rank of its 160-bit key among the distinct ones, as there) once
/// all are known; until then runs compare the 160-bit keys themselves.
pub(crate) fn keyed_runs(
    mesh: &Mesh,
    field: &Field,
    moved: &[Vec3],
    corners: &[Corner],
    code: &mut [u8],
    max_extent: f32,
) -> (Vec<Run>, Vec<u32>) {
    /// One part's output: its runs, constant-direction triangles with their keys, fold
    /// candidates, and residues.
    struct Part {
        runs: Vec<Run>,
        flat: Vec<(u32, [u32; 5])>,
        candidates: Vec<u32>,
        residue: Vec<u64>,
    }
    let (nv, nt) = (mesh.positions.len(), mesh.triangles.len());
    // Contiguous parts of whole run chunks (a run never crosses a chunk's start).
    let n_parts = rayon::current_num_threads().clamp(1, MAX_PARTS);
    let per = nt.div_ceil(n_parts).div_ceil(RUN_CHUNK).max(1) * RUN_CHUNK;
    let code_now: &[u8] = code;
    let parts: Vec<Part> = (0..n_parts)
        .into_par_iter()
        .map(|p| {
            let range = (p * per).min(nt)..((p + 1) * per).min(nt);
            let mut part = Part {
                runs: Vec::with_capacity(range.len() / RUN_LEN + 8),
                flat: Vec::new(),
                candidates: Vec::new(),
                residue: vec![0u64; nv],
            };
            // As long as `corners` (one per vertex): a corner's index check then covers its
            // residue's too.
            let residue = &mut part.residue[..corners.len()];
            for start in range.clone().step_by(RUN_CHUNK) {
                // The current run, its constant-direction key, and its box in four lanes
                // (`Corner::lanes`; `Run`'s box is written when the run ends).
                let mut cur: Option<(Run, Option<[u32; 5]>, Vec4, Vec4)> = None;
                let close = |(mut r, _, lo, hi): (Run, Option<[u32; 5]>, Vec4, Vec4)| {
                    (r.lo, r.hi) = (lo.truncate(), hi.truncate());
                    r
                };
                let end = (start + RUN_CHUNK).min(range.end);
                for (t, &tri) in (start..end).zip(&mesh.triangles[start..end]) {
                    let c = tri.map(|v| corners[v as usize]);
                    add_hashed_residues(residue, tri, c.map(|c| c.hash));
                    let [a, b, d] = c.map(|c| c.lanes());
                    let (lo, hi) = (a.min(b).min(d), a.max(b).max(d));
                    // `triangle_key`'s fast path on the corners' copies (no OPEN bit yet); the
                    // other triangles, and a fast path that fails, take the general one.
                    let code0 = c[0].code;
                    let fast = (code0 & CLAMPED == 0
                        && code0 != 0
                        && code0 == c[1].code
                        && code0 == c[2].code)
                        .then(|| {
                            let (p, negative) = (c.map(|c| c.p), code0 & NEGATIVE != 0);
                            let lifts = || c.map(|c| c.lift);
                            match code0 & 3 {
                                1 => fast_key_of::<0>(p, lifts, negative),
                                2 => fast_key_of::<1>(p, lifts, negative),
                                _ => fast_key_of::<2>(p, lifts, negative),
                            }
                        })
                        .flatten();
                    let (key, flat, candidate) = match fast {
                        Some((key, turned)) => (key, None, turned),
                        None => triangle_key(mesh, field, moved, code_now, t),
                    };
                    let t = t as u32;
                    if candidate {
                        part.candidates.push(t);
                    }
                    if let Some(f) = flat {
                        part.flat.push((t, f));
                    }
                    match &mut cur {
                        Some((r, f, r_lo, r_hi))
                            if r.key == key
                                && (key != FLAT_PENDING || *f == flat)
                                && (t - r.start) < RUN_LEN as u32
                                && extent(r_hi.max(hi) - r_lo.min(lo)) <= max_extent =>
                        {
                            *r_lo = r_lo.min(lo);
                            *r_hi = r_hi.max(hi);
                            r.end = t + 1;
                        }
                        _ => {
                            part.runs.extend(cur.take().map(close));
                            let run = Run {
                                lo: Vec3::ZERO,
                                hi: Vec3::ZERO,
                                key,
                                start: t,
                                end: t + 1,
                            };
                            cur = Some((run, flat, lo, hi));
                        }
                    }
                }
                part.runs.extend(cur.map(close));
            }
            part
        })
        .collect();
    let residues: Vec<&[u64]> = parts.iter().map(|p| p.residue.as_slice()).collect();
    if open_vertices(&residues, code) {
        drop(residues);
        drop(parts);
        return keyed_runs_by_passes(mesh, field, moved, code, max_extent);
    }
    drop(residues);
    let mut runs = Vec::with_capacity(parts.iter().map(|p| p.runs.len()).sum());
    let (mut flat, mut candidates) = (Vec::new(), Vec::new());
    for p in parts {
        runs.extend(p.runs);
        flat.extend(p.flat);
        candidates.extend(p.candidates);
    }
    if !flat.is_empty() {
        let id = flat_ids(flat.iter().map(|f| f.1).collect());
        for r in runs.iter_mut().filter(|r| r.key == FLAT_PENDING) {
            let i = flat
                .binary_search_by_key(&r.start, |f| f.0)
                .expect("a constant-direction run starts at a listed triangle");
            r.key = FLAT_TAG | id[i] as u64;
        }
    }
    (runs, candidates)
}

/// Dense ids of constant-direction keys: per key, the rank of its value among the distinct
/// ones (exact comparisons of all 160 bits).
fn flat_ids(keys: Vec<[u32; 5]>) -> Vec<u32> {
    let mut order: Vec<([u32; 5], u32)> = keys
        .into_iter()
        .enumerate()
        .map(|(i, k)| (k, i as u32))
        .collect();
    order.par_sort_unstable();
    let mut id = vec![0u32; order.len()];
    let mut next = 0u32;
    for (i, &(k, at)) in order.iter().enumerate() {
        if i > 0 && order[i - 1].0 != k {
            next += 1;
        }
        id[at as usize] = next;
    }
    id
}

/// Constant-direction triangles with their 160-bit keys, ascending.
type FlatKeys = Vec<(u32, [u32; 5])>;

/// [`keyed_runs`] by separate passes on the final vertex codes ([`OPEN`] bits set): the keys
/// of every triangle (and the candidates), their dense ids, then the runs
/// (`guard_runs::runs`). Where some vertex is open, and the reference the tests compare the
/// sweep with.
fn keyed_runs_by_passes(
    mesh: &Mesh,
    field: &Field,
    moved: &[Vec3],
    code: &[u8],
    max_extent: f32,
) -> (Vec<Run>, Vec<u32>) {
    const KEY_CHUNK: usize = 1 << 13;
    let mut keys = vec![0u64; mesh.triangles.len()];
    let (candidates, flat): (Vec<Vec<u32>>, Vec<FlatKeys>) = keys
        .par_chunks_mut(KEY_CHUNK)
        .enumerate()
        .map(|(k, out)| {
            let (mut found, mut flat) = (Vec::new(), Vec::new());
            for (i, o) in out.iter_mut().enumerate() {
                let t = k * KEY_CHUNK + i;
                let (key, f, candidate) = triangle_key(mesh, field, moved, code, t);
                *o = key;
                if candidate {
                    found.push(t as u32);
                }
                if let Some(f) = f {
                    flat.push((t as u32, f));
                }
            }
            (found, flat)
        })
        .unzip();
    let flat = flat.concat();
    let id = flat_ids(flat.iter().map(|f| f.1).collect());
    for (&(t, _), id) in flat.iter().zip(id) {
        keys[t as usize] = FLAT_TAG | id as u64;
    }
    (runs(mesh, &keys, max_extent), candidates.concat())
}

/// What the certificate's displacement pass measures besides the positions (per chunk, then
/// joined).
#[derive(Clone, Copy)]
struct Measures {
    /// Vertices the bed clamp moved.
    clamped: usize,
    /// The box of the original positions (`Mesh::bounding_box`'s for finite ones: the same
    /// minima and maxima, up to the sign of a zero, which neither of its users can see).
    bb: Aabb,
    /// The stage's tally of the displaced positions (`stage::tally`'s figures).
    tally: Tally,
    /// `max |q − p|` (`q` displaced, `p` original).
    largest: f32,
    /// The largest [`Rays::reach`] (when the certificate measures its reach).
    reach: f32,
    /// Every `p` finite (`false` may also be an overflowing coordinate sum).
    finite: bool,
}

impl Default for Measures {
    fn default() -> Self {
        Measures {
            clamped: 0,
            bb: Aabb::EMPTY,
            tally: Tally::EMPTY,
            largest: 0.0,
            reach: 0.0,
            finite: true,
        }
    }
}

impl Measures {
    fn join(a: Measures, b: Measures) -> Measures {
        Measures {
            clamped: a.clamped + b.clamped,
            bb: Aabb {
                min: a.bb.min.min(b.bb.min),
                max: a.bb.max.max(b.bb.max),
            },
            tally: a.tally.merge(b.tally),
            largest: a.largest.max(b.largest),
            reach: a.reach.max(b.reach),
            finite: a.finite & b.finite,
        }
    }
}

/// Separable box filter of radius `k` with an associative, commutative `combine` whose
/// identity is `none`: along x within rows, along y within z-slabs, along z across slabs (the
/// inner loops always run over contiguous x).
pub(crate) fn dilate<T: Copy + Send + Sync>(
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

/// The intersecting pairs `[i, j]` (`i < j`, sorted) of the displaced mesh `out` among the
/// `flagged` triangles (the pairs with overlapping boxes from [`box_pairs`]). A certified (not
/// flagged) triangle has only same-patch triangles within reach and intersects none of them, so
/// these are all of `out`'s intersecting pairs except, possibly, overlaps already present in the
/// input inside one flat patch. Pairs whose projections onto a coordinate plane are separated
/// ([`projected_apart`], a test on the pair alone, no premise) skip the exact test, and so do
/// pairs sharing a vertex whose star of flagged triangles is embedded (`stars`, from
/// [`embedded_stars`] over the same flagged triangles of `out`).
pub(crate) fn flagged_pairs(out: &Mesh, flagged: &[u32], stars: &[bool]) -> Vec<[u32; 2]> {
    let tri = &out.triangles;
    let mut pairs = box_pairs(out, flagged, |i, j, ci, cj| {
        let (ti, tj) = (tri[i as usize], tri[j as usize]);
        // Shared corner first (no memory access), then its star.
        if ti.iter().any(|&v| tj.contains(&v) && stars[v as usize]) {
            return None;
        }
        let hit = !projected_apart(ci, ti, cj, tj) && triangles_intersect(*ci, ti, *cj, tj);
        hit.then_some([i.min(j), i.max(j)])
    });
    pairs.par_sort_unstable();
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::NoProgress;

    /// Cell states of the dilation test: no triangle, more than one patch (else a patch id).
    const EMPTY: u32 = u32::MAX;
    const MIXED: u32 = u32::MAX - 1;

    /// Per cell, the combined state of all cells within `k` (Chebyshev): EMPTY, one patch id,
    /// or MIXED, the combination the run windows use.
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

    /// One triangle in the plane `z = 1` (legs 0.1 mm) whose corners move by `0.1·e_z` plus the
    /// lateral displacement with gradient `g` (rows: `L_x`, `L_y`; columns: `∂x`, `∂y`), along
    /// tilted directions (so the exact-axis shortcut does not apply): its axis-plane key.
    fn key_with_gradient(g: [[f32; 2]; 2]) -> Option<u64> {
        let positions = vec![
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(0.1, 0.0, 1.0),
            Vec3::new(0.0, 0.1, 1.0),
        ];
        let mesh = Mesh::new(positions.clone(), vec![[0, 1, 2]]);
        let moved: Vec<Vec3> = positions
            .iter()
            .map(|&p| {
                let (x, y) = (p.x, p.y);
                let l = Vec3::new(g[0][0] * x + g[0][1] * y, g[1][0] * x + g[1][1] * y, 0.1);
                p + l
            })
            .collect();
        let field = Field {
            directions: vec![Vec3::new(0.3, 0.2, 0.9).normalize(); 3],
            heights: vec![0.1; 3],
            weights: vec![1.0; 3],
            bed_z: None,
        };
        axis_plane_key(&mesh, &field, &moved, 0)
    }

    /// The lateral condition: a shear or rotation with `‖G‖ > 1` that folds nothing keeps its
    /// key; compressing one direction to (nearly) nothing, or folding it back, loses it, with
    /// the margin of `MAX_LATERAL_COMPRESSION`. Fails if the bound is weakened past −0.995.
    #[test]
    fn lateral_key_rejects_compression_to_a_fold() {
        // Kept: a shear (‖G‖ = 1.5), a rotation by 80° (`I + G`, ‖G‖ = 1.8), a stretch, −0.985.
        let c = 80f32.to_radians().cos();
        let sn = 80f32.to_radians().sin();
        for g in [
            [[0.0, 1.5], [0.0, 0.0]],
            [[c - 1.0, -sn], [sn, c - 1.0]],
            [[2.0, 0.0], [0.0, 3.0]],
            [[-0.985, 0.0], [0.0, 0.0]],
        ] {
            assert!(key_with_gradient(g).is_some(), "{g:?} must keep its key");
        }
        // Lost: −0.995 along x (inside the margin), exactly −1 (collapses), −1.5 (folds back),
        // a rotation by 100° (uᵀGu < −1 along x), and a shear plus compression whose symmetric
        // part has its smallest eigenvalue below −1 although each entry is above −1.
        let c = 100f32.to_radians().cos();
        let sn = 100f32.to_radians().sin();
        for g in [
            [[-0.995, 0.0], [0.0, 0.0]],
            [[-1.0, 0.0], [0.0, 0.5]],
            [[-1.5, 0.0], [0.0, 0.0]],
            [[c - 1.0, -sn], [sn, c - 1.0]],
            [[-0.8, 0.9], [0.9, -0.8]],
        ] {
            assert!(key_with_gradient(g).is_none(), "{g:?} must lose its key");
        }
    }

    /// A fold inside one face: the top of a 14 × 16 × 8 mm box moves along directions tilted
    /// in x that turn from +x to −x across a 1 mm band (`uᵀGu` down to −1.65 there), by
    /// heights growing away from the band, so that the parts on both sides of it cross above
    /// it. The band loses its key, which flags the crossing triangles (more than `2D` from every
    /// other face): every triangle of an intersecting pair (independent exact count) must be
    /// flagged. Fails if the band keeps its key (the lateral condition dropped or weakened).
    #[test]
    fn the_certificates_fold_candidates_find_the_folds() {
        use crate::guard_fold::{fold_candidates, new_folds, new_folds_among};
        let size = Vec3::new(4.0, 3.0, 2.0);
        let mesh = solidtex_mesh::primitives::box_mesh_cells(Vec3::ZERO, size, [20, 15, 10]);
        // Out of the box: exactly along an axis inside a face (the axis-plane fast path), the
        // normalised sum at edges and corners.
        let directions: Vec<Vec3> = mesh
            .positions
            .iter()
            .map(|&p| {
                let side = |i: usize| (p[i] == size[i]) as i32 as f32 - (p[i] == 0.0) as i32 as f32;
                Vec3::new(side(0), side(1), side(2)).normalize_or_zero()
            })
            .collect();
        // Steep spikes (up to 10 cells high), so that faces fold inside the faces too.
        let heights: Vec<f32> = (0..mesh.positions.len() as u32)
            .map(|v| 2.0 * ((v.wrapping_mul(40_503) ^ 7) % 7) as f32 / 7.0 - 1.0)
            .collect();
        let field = Field {
            directions,
            heights,
            weights: vec![1.0; mesh.positions.len()],
            bed_z: None,
        };
        let cert = certify_with(&mesh, &field, 2.0, None, true, &NoProgress);
        let out = Mesh::new(cert.moved.clone(), mesh.triangles.clone());
        let dirs = &field.directions;
        assert_eq!(cert.fold_candidates, fold_candidates(&out, dirs));
        let folds = new_folds(&mesh, &out, dirs);
        assert_eq!(
            new_folds_among(&mesh, &out, dirs, &cert.fold_candidates),
            folds
        );
        // Folds between two face-interior triangles (all corners along one axis) are among them.
        let axis = |t: u32| {
            mesh.triangles[t as usize]
                .iter()
                .all(|&v| dirs[v as usize].abs().max_element() == 1.0)
        };
        assert!(
            folds.iter().any(|f| f.iter().all(|&t| axis(t))),
            "the test needs folds inside the faces ({} folds)",
            folds.len()
        );
    }

    #[test]
    fn a_fold_inside_a_face_is_flagged() {
        let mesh = solidtex_mesh::primitives::box_mesh_cells(
            Vec3::ZERO,
            Vec3::new(14.0, 16.0, 8.0),
            [70, 80, 40],
        );
        let top = |p: Vec3| p.z == 8.0;
        let field = Field {
            directions: mesh
                .positions
                .iter()
                .map(|&p| {
                    if !top(p) {
                        return Vec3::Z;
                    }
                    let s = (-1.2 * (p.x - 7.0)).clamp(-0.6, 0.6);
                    Vec3::new(s, 0.0, (1.0 - s * s).sqrt())
                })
                .collect(),
            heights: mesh
                .positions
                .iter()
                .map(|&p| {
                    if top(p) {
                        1.0 + 0.5 * ((p.x - 7.0) * (p.x - 7.0)).min(1.44)
                    } else {
                        0.0
                    }
                })
                .collect(),
            weights: vec![1.0; mesh.positions.len()],
            bed_z: None,
        };
        let cert = certify_with(&mesh, &field, 4.0, None, true, &NoProgress);
        let out = Mesh::new(cert.moved.clone(), mesh.triangles.clone());
        let pairs = solidtex_mesh::intersect::self_intersections(&out);
        let flagged: std::collections::HashSet<u32> = cert.flagged.iter().copied().collect();
        // The crossing is far from the other faces (y in the middle): only the band flags it.
        let far = |t: u32| {
            let [a, b, c] = mesh.corners(t as usize);
            let y = (a.y + b.y + c.y) / 3.0;
            top(a) && top(b) && top(c) && (5.0..11.0).contains(&y)
        };
        assert!(
            pairs.iter().flatten().any(|&t| far(t)),
            "the top face must fold far from the other faces"
        );
        for p in &pairs {
            for t in p {
                assert!(
                    flagged.contains(t),
                    "triangle {t} of pair {p:?} not flagged"
                );
            }
        }
    }

    /// The separable dilation equals the brute-force combination over each Chebyshev window.
    #[test]
    fn dilation_matches_brute_force() {
        let grid = Grid {
            origin: Vec3::ZERO,
            inv: 1.0,
            dims: [7, 5, 6],
            top: [6.0, 4.0, 5.0],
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

    /// review11b: random fields on non-convex voxel parts (an L, a plate with a square through
    /// hole, a U), with lateral waves strong enough that many kept axis-plane triangles have
    /// `‖G‖_F ≥ 0.99` (the regime the session-11 lateral rule newly certifies): every triangle
    /// of an intersecting pair of the displaced mesh (independent exact count) must be flagged,
    /// with and without the crease rule.
    #[test]
    fn random_shear_fields_on_nonconvex_parts_flag_every_intersection() {
        type Shape = fn(i32, i32, i32) -> bool;
        let shapes: [(&str, [u32; 3], Shape); 3] = [
            ("L", [40, 40, 6], |i, j, _| !(i >= 20 && j >= 20)),
            ("hole", [40, 40, 6], |i, j, _| {
                !((14..26).contains(&i) && (14..26).contains(&j))
            }),
            ("U", [40, 30, 12], |i, _, k| {
                !((14..26).contains(&i) && k >= 4)
            }),
        ];
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let (mut pairs_total, mut pairs_keyed, mut wide_kept) = (0usize, 0usize, 0usize);
        for case in 0..24 {
            let (name, dims, filled) = shapes[case % 3];
            let mesh = solidtex_mesh::primitives::voxel_boundary(dims, 0.1, filled);
            // Per vertex: the sum of its faces' normals (tilted along the creases) plus a
            // lateral wave, normalised; heights around `h0` with a wave of amplitude `h1`.
            let mut normal = vec![Vec3::ZERO; mesh.positions.len()];
            for &[a, b, c] in &mesh.triangles {
                let [pa, pb, pc] = [a, b, c].map(|v| mesh.positions[v as usize]);
                let n = (pb - pa).cross(pc - pa).normalize();
                for v in [a, b, c] {
                    normal[v as usize] += n;
                }
            }
            let amp = 0.2 + 0.35 * rnd();
            let k = 8.0 + 17.0 * rnd();
            let ph = [rnd(), rnd(), rnd(), rnd()].map(|x| std::f32::consts::TAU * x);
            let h0 = 0.2 * (2.0 * rnd() - 1.0);
            let h1 = 0.1 * rnd();
            let k2 = 2.0 + 13.0 * rnd();
            let directions: Vec<Vec3> = mesh
                .positions
                .iter()
                .zip(&normal)
                .map(|(p, n)| {
                    let wave = Vec3::new(
                        (k * p.y + ph[0]).sin(),
                        (k * p.z + ph[1]).sin(),
                        (k * p.x + ph[2]).sin(),
                    );
                    (n.normalize() + amp * wave).normalize()
                })
                .collect();
            let heights: Vec<f32> = mesh
                .positions
                .iter()
                .map(|p| h0 + h1 * (k2 * (p.x - 0.7 * p.y + 0.3 * p.z) + ph[3]).sin())
                .collect();
            let field = Field {
                weights: vec![1.0; mesh.positions.len()],
                directions,
                heights,
                bed_z: None,
            };
            let d = field.heights.iter().fold(0.0f32, |m, h| m.max(h.abs()));
            let reach = 2.0 * d + 0.9;
            for with_crease in [true, false] {
                let cert = certify_with(&mesh, &field, reach, None, with_crease, &NoProgress);
                let out = Mesh::new(cert.moved.clone(), mesh.triangles.clone());
                let flagged: std::collections::HashSet<u32> =
                    cert.flagged.iter().copied().collect();
                let keyed = |t: u32| axis_plane_key(&mesh, &field, &cert.moved, t as usize);
                let pairs = solidtex_mesh::intersect::self_intersections(&out);
                for p in &pairs {
                    pairs_total += 1;
                    pairs_keyed += p.iter().any(|&t| keyed(t).is_some()) as usize;
                    for t in p {
                        assert!(
                            flagged.contains(t),
                            "case {case} ({name}, crease {with_crease}): triangle {t} of \
                             intersecting pair {p:?} not flagged"
                        );
                    }
                }
                if with_crease {
                    // Kept triangles whose gradient the old rule (Frobenius < 0.99) rejected.
                    for t in 0..mesh.triangles.len() {
                        if keyed(t as u32).is_none() {
                            continue;
                        }
                        let tri = mesh.triangles[t].map(|v| v as usize);
                        let [pa, pb, pc] = tri.map(|v| mesh.positions[v]);
                        let axis = (0..3).find(|&i| pa[i] == pb[i] && pa[i] == pc[i]).unwrap();
                        let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
                        let e = |x: Vec3, i: usize| x[i] as f64 - pa[i] as f64;
                        let (e00, e01, e10, e11) = (e(pb, u), e(pc, u), e(pb, w), e(pc, w));
                        let det = e00 * e11 - e01 * e10;
                        let dd = |v: usize, i: usize| {
                            cert.moved[v][i] as f64 - mesh.positions[v][i] as f64
                        };
                        let [a, b, c] = tri;
                        let (f00, f01) = (dd(b, u) - dd(a, u), dd(c, u) - dd(a, u));
                        let (f10, f11) = (dd(b, w) - dd(a, w), dd(c, w) - dd(a, w));
                        let g = [
                            (f00 * e11 - f01 * e10) / det,
                            (-f00 * e01 + f01 * e00) / det,
                            (f10 * e11 - f11 * e10) / det,
                            (-f10 * e01 + f11 * e00) / det,
                        ];
                        wide_kept += (g.iter().map(|x| x * x).sum::<f64>() >= 0.99 * 0.99) as usize;
                    }
                }
            }
        }
        assert!(
            pairs_total > 0 && pairs_keyed > 0 && wide_kept > 0,
            "pairs {pairs_total}, with a keyed triangle {pairs_keyed}, wide kept {wide_kept}"
        );
    }

    /// review11b: a triangle smaller than the `f64` rounding of its displaced coordinates
    /// (2⁻⁶⁰ mm legs at the origin, all three corners moved to one point 0.1 mm away: `L = −x`
    /// up to a constant, `G = −I`, the triangle collapses). `moved − p` rounds `p` away, so the
    /// computed `G` is 0: the key must still be refused (today it is kept, by the old rule too).
    #[test]
    fn a_collapsed_micro_triangle_gets_no_axis_key() {
        let s = 2f32.powi(-60);
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(s, 0.0, 0.0),
            Vec3::new(0.0, s, 0.0),
        ];
        let mesh = Mesh::new(positions, vec![[0, 1, 2]]);
        let moved = vec![Vec3::new(0.03, 0.02, 0.09); 3];
        let field = Field {
            directions: vec![Vec3::new(0.3, 0.2, 0.9).normalize(); 3],
            heights: vec![0.1; 3],
            weights: vec![1.0; 3],
            bed_z: None,
        };
        assert!(axis_plane_key(&mesh, &field, &moved, 0).is_none());
    }

    /// A closed box sheared so that four of its faces are tilted planes (`x' = x + z`,
    /// `y' = y + z/2`, exact on a grid of quarters): each face's interior moves along its unit
    /// normal (constant-direction keys on the tilted faces, four distinct ones; axis-plane keys
    /// on the top and bottom), edges and corners along the normalised sum of their faces' (no
    /// key, or the general test), by heights steep enough for fold candidates, over a bed that
    /// clamps part of the bottom. The field, its displacement pass and the residues of the
    /// premise summed over all triangles (the reference's vertex codes).
    fn sheared_box(cells: [u32; 3]) -> (Mesh, Field, Vec<Vec3>, Vec<Corner>, Vec<u8>, Vec<u8>) {
        let size = Vec3::new(8.0, 8.0, 10.0);
        let mut mesh = solidtex_mesh::primitives::box_mesh_cells(Vec3::ZERO, size, cells);
        let normals = |p: Vec3| {
            let mut n = Vec3::ZERO;
            for (a, face) in [
                (0, Vec3::new(-1.0, 0.0, 1.0)),
                (1, Vec3::new(0.0, -1.0, 0.5)),
                (2, Vec3::new(0.0, 0.0, -1.0)),
            ] {
                if p[a] == 0.0 {
                    n += face.normalize();
                }
                if p[a] == size[a] {
                    n -= face.normalize();
                }
            }
            n.normalize_or_zero()
        };
        let directions: Vec<Vec3> = mesh.positions.iter().map(|&p| normals(p)).collect();
        for p in &mut mesh.positions {
            *p = Vec3::new(p.x + p.z, p.y + 0.5 * p.z, p.z);
        }
        let nv = mesh.positions.len();
        let heights: Vec<f32> = (0..nv as u32)
            .map(|v| ((v.wrapping_mul(2_654_435_761) >> 7) % 9) as f32 * 0.1 - 0.3)
            .collect();
        let field = Field {
            directions,
            heights,
            weights: vec![1.0; nv],
            bed_z: Some(0.0),
        };
        let (moved, code, corners, _) = displace_and_code(&mesh, &field, None);
        let mut residue = vec![0u64; nv];
        for &tri in &mesh.triangles {
            add_residues(&mut residue, tri);
        }
        let mut with_premise = code.clone();
        open_vertices(&[residue.as_slice()], &mut with_premise);
        (mesh, field, moved, corners, code, with_premise)
    }

    /// A run as a comparable tuple: box, key, range.
    type RunTuple = ([f32; 3], [f32; 3], u64, u32, u32);

    /// The runs as comparable tuples.
    fn run_list(runs: &[Run]) -> Vec<RunTuple> {
        runs.iter()
            .map(|r| (r.lo.to_array(), r.hi.to_array(), r.key, r.start, r.end))
            .collect()
    }

    /// The one sweep over the triangles (`keyed_runs`) gives exactly the runs (boxes, keys,
    /// ranges) and fold candidates of the separate passes on the final vertex codes
    /// (`keyed_runs_by_passes`) and the same codes: on the sheared box (constant-direction,
    /// axis-plane and no keys, clamped corners, candidates), with its triangle order shuffled
    /// and corners rotated (runs of every kind next to each other), narrow and very wide runs,
    /// 1, 2 and 3 threads (parts of the sweep), and with triangles removed (open vertices: the
    /// fallback). Fails if the sweep merges two constant-direction keys, splits the triangles
    /// off run chunks, or ignores open vertices.
    #[test]
    fn keyed_runs_match_the_separate_passes() {
        let (mesh, field, moved, corners, code, with_premise) = sheared_box([32, 32, 40]);
        let mut shuffled = mesh.clone();
        let n = shuffled.triangles.len();
        for i in (1..n).rev() {
            let j = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) as usize % (i + 1);
            shuffled.triangles.swap(i, j);
        }
        for (i, t) in shuffled.triangles.iter_mut().enumerate() {
            t.rotate_left(i % 3);
        }
        let mut open = mesh.clone();
        // Holes in a tilted face (constant-direction keys, which need no premise) and in the
        // top face (axis-plane keys, which the open vertices take away).
        open.triangles.drain(13_000..13_003);
        open.triangles.drain(100..103);
        let mut checked = 0;
        for m in [&mesh, &shuffled, &open] {
            let mut residue = vec![0u64; m.positions.len()];
            for &tri in &m.triangles {
                add_residues(&mut residue, tri);
            }
            let mut want_code = code.clone();
            let any_open = open_vertices(&[residue.as_slice()], &mut want_code);
            assert_eq!(any_open, std::ptr::eq(m, &open));
            for extent in [1.0, 100.0] {
                let (want_runs, want_candidates) =
                    keyed_runs_by_passes(m, &field, &moved, &want_code, extent);
                let keys: Vec<u64> = want_runs.iter().map(|r| r.key).collect();
                let flat: std::collections::BTreeSet<u64> = keys
                    .iter()
                    .copied()
                    .filter(|&k| k != NO_KEY && k & (3 << 62) == FLAT_TAG)
                    .collect();
                // Four tilted faces; the open copy's top face falls back to its plane's key.
                assert!(flat.len() >= 4, "{flat:?}");
                assert!(keys.iter().any(|&k| k & (3 << 62) == AXIS_TAG));
                assert!(keys.contains(&NO_KEY));
                assert!(!want_candidates.is_empty());
                for threads in [1, 2, 3] {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .unwrap();
                    let mut got_code = code.clone();
                    let (got_runs, got_candidates) = pool
                        .install(|| keyed_runs(m, &field, &moved, &corners, &mut got_code, extent));
                    assert_eq!(got_code, want_code, "{threads} threads, extent {extent}");
                    assert_eq!(got_candidates, want_candidates);
                    assert_eq!(run_list(&got_runs), run_list(&want_runs));
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 18);
        // The premise's codes are those of the whole sweep on the closed box.
        let mut got = code.clone();
        keyed_runs(&mesh, &field, &moved, &corners, &mut got, 1.0);
        assert_eq!(got, with_premise);
        // The clamp reached the bottom.
        assert!(code.iter().any(|&c| c & CLAMPED != 0));
    }

    /// The AVX2 lanes of the displacement pass give the scalar step's bits: positions, codes,
    /// corners and every measure (the minima and maxima up to the sign of a zero), on random
    /// vertices with zero, negative, tiny, huge, infinite and NaN weights and heights,
    /// directions along an axis (either sign, `-0.0` components), tilted or zero, below and
    /// above a bed, with and without the reach, and chunks whose length is no multiple of 4.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn vertex_lanes_match_the_scalar_step() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let specials = [
            0.0,
            -0.0,
            1.0,
            0.5,
            -0.3,
            1e-30,
            3e38,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        let rays = Rays {
            max_abs: 0.4,
            min_wall: 0.8,
            min_gap: 0.05,
        };
        let mut compared = 0;
        for round in 0..400 {
            let len = 1 + (next() % 23) as usize;
            let pick = |r: u64, scale: f32| {
                if r.is_multiple_of(5) {
                    specials[(r >> 8) as usize % specials.len()]
                } else {
                    scale * ((r >> 11) as f32 / (1u64 << 53) as f32 * 2.0 - 1.0)
                }
            };
            let mut p = Vec::new();
            let (mut w, mut h, mut n) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..len {
                let finite_p = round % 3 != 0;
                let c = |x: f32| if finite_p && !x.is_finite() { 0.25 } else { x };
                p.push(Vec3::new(
                    c(pick(next(), 5.0)),
                    c(pick(next(), 5.0)),
                    c(pick(next(), 1.0)),
                ));
                w.push(pick(next(), 1.0).abs().min(1.0));
                h.push(pick(next(), 0.5));
                let kind = next() % 4;
                let s = if next() % 2 == 0 { 1.0 } else { -1.0 };
                n.push(match kind {
                    0 => {
                        let mut v = [if next() % 2 == 0 { 0.0 } else { -0.0 }; 3];
                        v[(next() % 3) as usize] = s * 1.0;
                        Vec3::from_array(v)
                    }
                    1 => Vec3::new(0.3, -0.4, 0.866).normalize() * s,
                    2 => Vec3::ZERO,
                    _ => Vec3::new(pick(next(), 1.0), pick(next(), 1.0), pick(next(), 1.0)),
                });
            }
            let bed_z = (round % 2 == 0).then_some(0.1);
            let measure = (round % 4 < 2).then_some(&rays);
            let input = VertexSlices {
                base: 1000 * round,
                p: &p,
                w: &w,
                h: &h,
                n: &n,
            };
            let mut lanes_m = Measures::default();
            let (mut q, mut code, mut corners) = (
                vec![Vec3::ZERO; len],
                vec![0u8; len],
                vec![Corner::default(); len],
            );
            // SAFETY: AVX2 is there (checked above).
            let done = unsafe {
                lanes::vertices_avx2(
                    &input,
                    bed_z,
                    measure,
                    &mut q,
                    &mut code,
                    &mut corners,
                    &mut lanes_m,
                )
            };
            assert_eq!(done, len / 4 * 4);
            let mut scalar_m = Measures::default();
            for i in 0..done {
                let v = (input.base + i) as u32;
                let (sq, sc, scorner) =
                    vertex_step(v, p[i], w[i], h[i], n[i], bed_z, measure, &mut scalar_m);
                let bits = |x: Vec3| x.to_array().map(f32::to_bits);
                assert_eq!(
                    bits(q[i]),
                    bits(sq),
                    "{round}/{i}: {:?} {} {} {:?}",
                    p[i],
                    w[i],
                    h[i],
                    n[i]
                );
                assert_eq!(code[i], sc, "{round}/{i}");
                assert_eq!(
                    (corners[i].p.map(f32::to_bits), corners[i].lift.to_bits()),
                    (scorner.p.map(f32::to_bits), scorner.lift.to_bits())
                );
                assert_eq!(
                    (corners[i].hash, corners[i].code),
                    (scorner.hash, scorner.code)
                );
                compared += 1;
            }
            let z = |x: f32| (x + 0.0).to_bits();
            let (a, b) = (&lanes_m, &scalar_m);
            assert_eq!(a.clamped, b.clamped, "{round}");
            assert_eq!(
                (a.tally.displaced, a.tally.masked, a.tally.blended),
                (b.tally.displaced, b.tally.masked, b.tally.blended),
                "{round}"
            );
            assert_eq!(z(a.tally.min_d), z(b.tally.min_d), "{round}");
            assert_eq!(z(a.tally.max_d), z(b.tally.max_d), "{round}");
            assert_eq!(z(a.largest), z(b.largest), "{round}");
            assert_eq!(z(a.reach), z(b.reach), "{round}");
            assert_eq!(a.finite, b.finite, "{round}");
            if b.finite {
                let zb = |v: Vec3| v.to_array().map(z);
                assert_eq!(zb(a.bb.min), zb(b.bb.min), "{round}");
                assert_eq!(zb(a.bb.max), zb(b.bb.max), "{round}");
            }
        }
        assert!(compared > 3000, "{compared}");
    }

    /// A small generator of `f32` values for the exactness tests below: ordinary values and,
    /// one in three, a special one (signed zeros, infinities, NaN, a subnormal, the extremes).
    fn value_source(seed: u64) -> impl FnMut() -> f32 {
        const SPECIAL: [f32; 9] = [
            0.0,
            -0.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            1e-40,
            f32::MAX,
            f32::MIN,
            2.5,
        ];
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let r = (state >> 33) as u32;
            if r.is_multiple_of(3) {
                SPECIAL[(r / 3) as usize % SPECIAL.len()]
            } else {
                (r % 2001) as f32 * 0.01 - 10.0
            }
        }
    }

    /// The sweep's boxes in four lanes (`Corner::lanes`, `Vec4` min/max, `extent`) are the
    /// `Vec3` boxes and widths of `guard_runs::runs` bit for bit, for every mix of signed zeros,
    /// infinities and NaN among the corners and the run's box, whatever the `w` lane holds.
    #[test]
    fn lane_boxes_are_the_vec3_boxes() {
        let mut next = value_source(11);
        let bits = |v: Vec3| v.to_array().map(f32::to_bits);
        let (mut nan_widths, mut compared) = (0, 0);
        for _ in 0..20_000 {
            let corners: [Corner; 3] = std::array::from_fn(|_| Corner {
                p: [next(), next(), next()],
                lift: next(),
                hash: 0,
                code: 0,
            });
            let [a, b, d] = corners.map(|c| Vec3::from_array(c.p));
            let (lo, hi) = (a.min(b).min(d), a.max(b).max(d));
            let [a4, b4, d4] = corners.map(|c| c.lanes());
            let (lo4, hi4) = (a4.min(b4).min(d4), a4.max(b4).max(d4));
            assert_eq!(bits(lo4.truncate()), bits(lo));
            assert_eq!(bits(hi4.truncate()), bits(hi));
            // Joined with a run's box (its `w` lane arbitrary).
            let (r_lo, r_hi) = (
                Vec3::new(next(), next(), next()),
                Vec3::new(next(), next(), next()),
            );
            let (r_lo4, r_hi4) = (r_lo.extend(next()), r_hi.extend(next()));
            let width = (r_hi.max(hi) - r_lo.min(lo)).max_element();
            let width4 = extent(r_hi4.max(hi4) - r_lo4.min(lo4));
            assert_eq!(width4.to_bits(), width.to_bits(), "{r_lo} {r_hi} {lo} {hi}");
            assert_eq!(bits(r_lo4.min(lo4).truncate()), bits(r_lo.min(lo)));
            assert_eq!(bits(r_hi4.max(hi4).truncate()), bits(r_hi.max(hi)));
            nan_widths += (r_hi.max(hi) - r_lo.min(lo)).is_nan_mask().any() as usize;
            compared += 1;
        }
        assert_eq!(compared, 20_000);
        assert!(nan_widths > 2_000, "{nan_widths}");
    }

    /// `Grid::coord` is `floor(q)` clamped to the grid per axis (`q` the point's cell
    /// coordinate), 0 for NaN: the formula before session 21, `(q.max(0) as usize).min(n − 1)`,
    /// on points inside, on cell boundaries, outside, far outside and not finite.
    #[test]
    fn grid_coord_is_the_clamped_floor() {
        let bb = Aabb {
            min: Vec3::new(-3.0, 0.5, 1e4),
            max: Vec3::new(5.0, 2.5, 1e4 + 40.0),
        };
        let grid = Grid::over(bb, 0.5, 2.0);
        let old = |p: Vec3| {
            let q = (p - grid.origin) * grid.inv;
            let c = |x: f32, n: usize| (x.max(0.0) as usize).min(n - 1);
            [
                c(q.x, grid.dims[0]),
                c(q.y, grid.dims[1]),
                c(q.z, grid.dims[2]),
            ]
        };
        let mut next = value_source(5);
        let (mut inside, mut clamped) = (0, 0);
        for i in 0..30_000 {
            let t = Vec3::new(next(), next(), next());
            // Points spread over the box and twice its size around it, exact cell boundaries,
            // and the generator's raw values (specials, far outside).
            let p = match i % 3 {
                0 => bb.min + (t * 0.05 + 0.5) * (bb.max - bb.min),
                1 => grid.origin + (t * 3.0).round() / grid.inv,
                _ => t * 1e3,
            };
            let got = grid.coord(p);
            assert_eq!(got, old(p), "{p}");
            let interior = (0..3).all(|a| got[a] > 0 && got[a] + 1 < grid.dims[a]);
            inside += interior as usize;
            clamped += (0..3).any(|a| got[a] + 1 == grid.dims[a]) as usize;
        }
        assert!(inside > 1_000 && clamped > 1_000, "{inside} {clamped}");
    }

    /// `open_vertices` sets [`OPEN`] exactly where the parts' wrapping sum is not 0, keeps the
    /// other bits, and says whether it set any, for one to [`MAX_PARTS`] parts over several
    /// chunks (one chunk with no open vertex).
    #[test]
    fn open_vertices_marks_exactly_the_nonzero_sums() {
        const CHUNK: usize = 1 << 13;
        let nv = 3 * CHUNK + 77;
        let mut state = 3u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            state
        };
        for n_parts in 1..=MAX_PARTS {
            for any in [true, false] {
                let mut parts = vec![vec![0u64; nv]; n_parts];
                let mut want = Vec::with_capacity(nv);
                for v in 0..nv {
                    let open = any && v % 997 == 5 && !(CHUNK..2 * CHUNK).contains(&v);
                    // Random terms that cancel, but at an open vertex.
                    let mut sum = 0u64;
                    for part in parts.iter_mut().take(n_parts - 1) {
                        part[v] = rnd();
                        sum = sum.wrapping_add(part[v]);
                    }
                    let rest = if open { rnd() | 1 } else { 0 };
                    parts[n_parts - 1][v] = rest.wrapping_sub(sum);
                    let c = (v % 7) as u8 | if v % 5 == 0 { CLAMPED } else { 0 };
                    want.push(c | if open { OPEN } else { 0 });
                }
                let mut code: Vec<u8> = want.iter().map(|&c| c & !OPEN).collect();
                let slices: Vec<&[u64]> = parts.iter().map(|p| p.as_slice()).collect();
                assert_eq!(open_vertices(&slices, &mut code), any, "{n_parts} parts");
                assert_eq!(code, want, "{n_parts} parts, any {any}");
            }
        }
    }
}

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

use rayon::prelude::*;
use solidtex_mesh::intersect::triangles_intersect;
use solidtex_mesh::{Mesh, Progress, Vec3};

use crate::guard::Rays;
use crate::guard_crease::Crease;
use crate::guard_fold::{axis_turned, is_candidate};
use crate::guard_join::box_pairs;
use crate::guard_runs::{Classes, Run, classify, runs};
#[cfg(doc)]
use crate::guard_sep::embedded_stars;
use crate::guard_sep::projected_apart;
use crate::stage::{Field, displaced_point};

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
    /// A few ulps of the largest coordinate: points are registered over `p ± pad`, so rounding
    /// in the cell coordinates never drops a cell an exact point touches.
    pub pad: f32,
}

impl Grid {
    /// Cells of about `reach / cells_per_reach` (`radius(reach)` is then `cells_per_reach`,
    /// rounded up), coarser when there would be more than [`MAX_CELLS`].
    pub(crate) fn new(mesh: &Mesh, reach: f32, cells_per_reach: f32) -> Grid {
        let bb = mesh.bounding_box();
        let size = bb.size().max(Vec3::splat(1e-6));
        let pad = bb.min.abs().max(bb.max.abs()).max_element() * 8.0 * f32::EPSILON;
        // Slightly over R / cells_per_reach, so that `radius(reach)` is exactly CELLS_PER_REACH.
        let reach = reach + 4.0 * pad;
        let mut s = (reach * 1.002 / cells_per_reach).max(1e-6 * size.max_element());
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
    pub(crate) fn cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
    /// Cell coordinates of `p`, clamped to the grid (monotone in each coordinate).
    #[inline]
    pub(crate) fn coord(&self, p: Vec3) -> [usize; 3] {
        // For `q ≥ 0` truncation is `floor`; negatives and NaN go to 0 either way (`max`), so this
        // is `floor(q).max(0)` without the (non-inlined, without SSE 4.1) `floorf` calls.
        let q = (p - self.origin) * self.inv;
        let c = |x: f32, n: usize| (x.max(0.0) as usize).min(n - 1);
        [
            c(q.x, self.dims[0]),
            c(q.y, self.dims[1]),
            c(q.z, self.dims[2]),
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
/// Sets [`OPEN`] in the open vertices' `code` (one per vertex), in the pass that sums the
/// residues (no array of its own).
fn open_vertices(mesh: &Mesh, code: &mut [u8]) {
    // splitmix64's finaliser: a bijection on u64, so distinct indices never share a hash.
    let h = |v: u32| {
        let mut z = (v as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    // One plain array per part of the triangles (a part per thread, at most MAX_PARTS: 8 bytes
    // per vertex each), summed per vertex at the end: the sums wrap, so the order does not
    // matter, and plain adds cost about half of the atomic ones (a locked add per corner).
    const MAX_PARTS: usize = 4;
    let nv = mesh.positions.len();
    let n_parts = rayon::current_num_threads().clamp(1, MAX_PARTS);
    let per = mesh.triangles.len().div_ceil(n_parts).max(1);
    let parts: Vec<Vec<u64>> = mesh
        .triangles
        .par_chunks(per)
        .map(|part| {
            let mut residue = vec![0u64; nv];
            for &[a, b, c] in part {
                for (v, out, inn) in [(a, b, c), (b, c, a), (c, a, b)] {
                    let r = &mut residue[v as usize];
                    *r = r.wrapping_add(h(out).wrapping_sub(h(inn)));
                }
            }
            residue
        })
        .collect();
    const CHUNK: usize = 1 << 13;
    code.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(k, code)| {
            for (i, c) in code.iter_mut().enumerate() {
                let v = k * CHUNK + i;
                let open = parts.iter().fold(0u64, |s, p| s.wrapping_add(p[v])) != 0;
                *c |= open as u8 * OPEN;
            }
        });
}

/// The axis-plane key of the plane `x_axis = c` (`c` as bits), for the triangles whose normal
/// points along `−e_axis` (`negative`) or `+e_axis`: one orientation per key, so that a vertex
/// whose direction points out of its faces (which the key requires) points out of every
/// triangle of its key (pass 1b's exit rule then rejects them, `guard_runs`).
#[inline]
fn axis_key(axis: usize, c: u32, negative: bool) -> u64 {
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
    let axis = (0..3).find(|&i| pa[i] == pb[i] && pa[i] == pc[i])?;
    let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
    let e = |x: Vec3, i: usize| x[i] as f64 - pa[i] as f64;
    // Edge matrix E = [b − a, c − a] (exact differences and products: `det` is 0 exactly for a
    // degenerate triangle, which belongs to no patch). `det` is the normal's `axis` component
    // (`u, w` cyclic after `axis`): its sign is the orientation.
    let (e00, e01, e10, e11) = (e(pb, u), e(pc, u), e(pb, w), e(pc, w));
    let det = e00 * e11 - e01 * e10;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let negative = det < 0.0;
    let out = |v: usize| {
        let n = field.directions[v][axis];
        if negative { -n } else { n }
    };
    if !tri.iter().all(|&v| out(v) > 0.5) {
        return None;
    }
    let key = axis_key(axis, pa[axis].to_bits(), negative);
    // Directions along the axis exactly (the interior of an axis-aligned face): the displaced
    // in-plane coordinates are the original ones bit for bit (`p + 0·d` rounds to `p`), so the
    // lateral displacement and its gradient are 0 (a non-finite displacement is left to the
    // general test below, which rejects it).
    if tri.iter().all(|&v| {
        let n = field.directions[v];
        n[u] == 0.0 && n[w] == 0.0 && (field.weights[v] * field.heights[v]).is_finite()
    }) {
        return Some(key);
    }
    // Lateral differences F = [L_b − L_a, L_c − L_a].
    let d = |v: usize, i: usize| moved[v][i] as f64 - mesh.positions[v][i] as f64;
    let [a, b, c] = tri;
    // The margin of MAX_LATERAL_COMPRESSION covers the f64 rounding of G only while the
    // triangle is not tiny against its coordinates: each rounding of `moved − p` and of the
    // products F·adj(E) is at most about `ε·X·|E|` (`X` the largest coordinate magnitude),
    // which `1/det` turns into an error of G of order `ε·X·e_max/|det|` (a loose constant:
    // a few thousand), ≤ 1e-3 here whatever ‖G‖ (review11b).
    let x_max = tri
        .iter()
        .flat_map(|&v| [moved[v], mesh.positions[v]])
        .fold(0.0f32, |m, q| m.max(q.abs().max_element())) as f64;
    let e_max = e00.abs().max(e01.abs()).max(e10.abs()).max(e11.abs());
    let tiny = 1e-9 * x_max * e_max;
    if det.abs().is_nan() || tiny.is_nan() || det.abs() <= tiny {
        return None;
    }
    let (f00, f01) = (d(b, u) - d(a, u), d(c, u) - d(a, u));
    let (f10, f11) = (d(b, w) - d(a, w), d(c, w) - d(a, w));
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
    let [pa, pb, pc] = tri.map(|v| mesh.positions[v as usize].to_array());
    if pa[A] != pb[A] || pa[A] != pc[A] {
        return None;
    }
    let (u, w) = ((A + 1) % 3, (A + 2) % 3);
    let e = |x: [f32; 3], i: usize| x[i] as f64 - pa[i] as f64;
    let det = e(pb, u) * e(pc, w) - e(pc, u) * e(pb, w);
    // Non-degenerate, finite, and the normal's sign the direction's: `det` with the sign of the
    // direction flipped in (one xor) is finite and positive (NaN fails both comparisons).
    let s = f64::from_bits(det.to_bits() ^ ((negative as u64) << 63));
    if !(s > 0.0 && s < f64::INFINITY) {
        return None;
    }
    let [ha, hb, hc] = tri.map(|v| moved[v as usize].to_array()[A] as f64);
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
    // A vertex may end up clamped for some lowered weight if it is clamped now or starts below
    // the bed (the clamp is monotone in the weight otherwise).
    // Per vertex, a code byte: CLAMPED (may be moved by the bed clamp), OPEN (set below), and
    // in the low bits `1 + axis` (plus NEGATIVE towards `−e_axis`) when its direction is
    // exactly along that axis with a finite displacement (the axis-plane fast path of
    // `axis_plane_key`, decided once per vertex).
    // One pass writes both arrays in place and also counts the clamped vertices and takes the
    // largest displacement `max |moved − p|` (each a sweep of its own before).
    const CHUNK: usize = 1 << 13;
    let nv = mesh.positions.len();
    let (mut moved, mut code) = (vec![Vec3::ZERO; nv], vec![0u8; nv]);
    let measure = rays.filter(|_| reach.is_none());
    let m = moved
        .par_chunks_mut(CHUNK)
        .zip(code.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(k, (moved, code))| {
            let mut m = Measures::default();
            // The chunk's slices of the field, zipped: no index check per array and vertex.
            let range = k * CHUNK..k * CHUNK + moved.len();
            let input = mesh.positions[range.clone()]
                .iter()
                .zip(&field.weights[range.clone()])
                .zip(&field.heights[range.clone()])
                .zip(&field.directions[range]);
            for ((q_out, c_out), (((&p, &w), &h), &n)) in
                moved.iter_mut().zip(code.iter_mut()).zip(input)
            {
                let (q, clamped) = displaced_point(p, w, h, n, field.bed_z);
                let d = w * h;
                let maybe = field
                    .bed_z
                    .is_some_and(|z| d != 0.0 && (p.z < z || clamped));
                // The one axis (if any) the direction is exactly along (`|n_a| > ½`, the other
                // two components 0), with a finite displacement, and which way.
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
                *q_out = q;
                *c_out = (maybe as u8 * CLAMPED) | axis;
                m.clamped += clamped as usize;
                m.largest = m.largest.max(q.distance(p));
                if let Some(rays) = measure {
                    m.reach = m.reach.max(rays.reach(d, n));
                }
                // Branch-free: a NaN or infinite coordinate makes the sum non-finite (an
                // overflowing sum of finite ones only gives up the shortcut it gates).
                m.finite &= (p.x + p.y + p.z).is_finite();
            }
            m
        })
        .reduce(Measures::default, Measures::join);
    let (clamped, largest, finite) = (m.clamped, m.largest, m.finite);
    let reach = reach.unwrap_or(m.reach);
    // The axis-plane argument needs every edge of the patch to have a second triangle (see
    // `open_vertices`): a corner with unmatched edges falls back to the constant-direction key,
    // which needs no such premise.
    progress.phase("guard: certificate: premise", None);
    open_vertices(mesh, &mut code);
    progress.phase("guard: certificate: patch keys", None);
    // The same sweep finds the fold rule's candidates on `moved` (`guard_fold`), which the
    // guard takes with the positions: the corners are read here once instead of in a sweep of
    // their own, and the axis-plane fast path (most triangles of a flat face) decides it from
    // the corners' heights alone, without reading directions (the rule then only looks at the
    // few candidates).
    let key = |t: usize| {
        let tri = mesh.triangles[t];
        let c = tri.map(|v| code[v as usize]);
        if (c[0] | c[1] | c[2]) & CLAMPED != 0 {
            return (NO_KEY, is_candidate(&moved, &field.directions, tri));
        }
        let closed = (c[0] | c[1] | c[2]) & OPEN == 0;
        if closed
            && c[0] != 0
            && c[0] == c[1]
            && c[1] == c[2]
            && let Some(k) = axis_fast_key(
                mesh,
                &moved,
                tri,
                ((c[0] & 3) - 1) as usize,
                c[0] & NEGATIVE != 0,
            )
        {
            return k;
        }
        let k = closed
            .then(|| axis_plane_key(mesh, field, &moved, t))
            .flatten()
            .unwrap_or_else(|| match flat_key(mesh, field, t) {
                Some(_) => FLAT_PENDING,
                None => NO_KEY,
            });
        (k, is_candidate(&moved, &field.directions, tri))
    };
    const KEY_CHUNK: usize = 1 << 13;
    let mut keys = vec![0u64; mesh.triangles.len()];
    let fold_candidates = keys
        .par_chunks_mut(KEY_CHUNK)
        .enumerate()
        .map(|(k, out)| {
            let mut found = Vec::new();
            for (i, o) in out.iter_mut().enumerate() {
                let t = k * KEY_CHUNK + i;
                let (key, candidate) = key(t);
                *o = key;
                if candidate {
                    found.push(t as u32);
                }
            }
            found
        })
        .collect::<Vec<Vec<u32>>>()
        .concat();
    // Constant-direction keys are 160 bits: give each distinct one a dense id (exact compare).
    let mut flat: Vec<([u32; 5], u32)> = keys
        .par_iter()
        .enumerate()
        .filter(|(_, k)| **k == FLAT_PENDING)
        .filter_map(|(t, _)| flat_key(mesh, field, t).map(|k| (k, t as u32)))
        .collect();
    flat.par_sort_unstable();
    let mut id = 0u64;
    for (i, &(k, t)) in flat.iter().enumerate() {
        if i > 0 && flat[i - 1].0 != k {
            id += 1;
        }
        keys[t as usize] = FLAT_TAG | id;
    }
    drop(flat);
    // Two displaced triangles can only meet if the originals are within 2D (D: the largest
    // displacement, measured exactly as the guard later measures the applied one, in the
    // displacement pass above), which is usually far below R: the pair part gets its own,
    // smaller neighbourhood radius.
    let pair_reach = 2.0 * largest;
    progress.phase("guard: certificate: runs", None);
    let runs = runs(mesh, &keys, 0.5 * reach);
    drop(keys);
    progress.phase("guard: certificate: classify", None);
    let crease = with_crease
        .then(|| Crease::new(mesh, &moved, largest))
        .flatten();
    let classes = classify(
        mesh,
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

/// What the certificate's displacement pass measures besides the positions (per chunk, then
/// joined).
#[derive(Clone, Copy)]
struct Measures {
    /// Vertices the bed clamp moved.
    clamped: usize,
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
}

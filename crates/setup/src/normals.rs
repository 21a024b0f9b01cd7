//! Angle-weighted vertex normals in linear time.
//!
//! Weighting: each triangle adds its unit normal times its interior angle at the vertex
//! (Thürmer & Wüthrich 1998). Unlike area weighting, the result does not change when a face is
//! split into more triangles, so it depends on the surface, not on how the remesher tiled it.
//!
//! Determinism: the per-corner contributions are accumulated as 32-bit fixed-point integers.
//! Integer addition is associative, so the sum — and therefore every output bit — is the same
//! for any thread count, any chunking of the triangle list, and whichever chunk's window or
//! spill list (see `reduce.rs`) held a contribution.

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use solidtex_mesh::{Aabb, Mesh};

use crate::blocks::{self, TriangleBlocks};
use crate::lanes::{self, F8};
use crate::reduce::{self, Sum, Window};

/// Fixed-point scale of the accumulator: 2^22 units per radian·unit-normal component. A vertex
/// would need an angle sum of 512 rad (80 full turns) to overflow the `i32`; the quantisation
/// step (2.4e-7) is at the `f32` precision of the result.
const FIXED_SCALE: f32 = 4_194_304.0;

/// Triangles per accumulation chunk at least, so small meshes stay single-threaded.
const MIN_CHUNK: usize = 1 << 16;

/// The unit normal of triangle `t` (computed in `f64`), or `None` when it has no area.
#[inline]
pub(crate) fn face_unit_normal(mesh: &Mesh, t: usize) -> Option<DVec3> {
    let n = mesh.triangle_normal_f64(t);
    let len = n.length();
    (len > 0.0 && len.is_finite()).then(|| n / len)
}

/// `atan2(y, x)` for `y ≥ 0` (result in `[0, π]`), absolute error below 1e-6 rad: `atan(a)` on
/// `[0, 1]` as `a·P(a²)` with a degree-6 polynomial fitted for minimum maximum error
/// (2.5e-7 rad before `f32` rounding). Several times faster than `f32::atan2`.
///
/// The scalar reference of [`crate::lanes::atan2_upper`], which the accumulation uses.
#[cfg(test)]
pub(crate) fn fast_atan2_upper(y: f32, x: f32) -> f32 {
    let ax = x.abs();
    let (mn, mx) = (y.min(ax), y.max(ax));
    // mx = 0 only for y = x = 0: then mn = 0 and the result is 0.
    let a = mn / mx.max(f32::MIN_POSITIVE);
    let s = a * a;
    let poly = ((((((0.006_811_796 * s - 0.033_604_212) * s + 0.079_623_64) * s - 0.132_333_38)
        * s
        + 0.198_078_14)
        * s
        - 0.333_173_7)
        * s
        + 0.999_996_1)
        * a;
    let r = if y > ax {
        std::f32::consts::FRAC_PI_2 - poly
    } else {
        poly
    };
    if x < 0.0 { std::f32::consts::PI - r } else { r }
}

/// Angle-weighted vertex normals, one unit vector per vertex.
///
/// Zero-area triangles contribute nothing. A vertex with no contributing triangle (isolated,
/// or only degenerate neighbours), or whose contributions cancel, gets `Vec3::ZERO`: a texture
/// applied along it leaves the vertex where it is. The result never contains NaN.
///
/// Linear time and memory: one fixed-point accumulator per vertex that a chunk of triangles
/// reaches (about one per vertex when the vertex numbering follows the triangle order, as in
/// remeshed, loaded or generated meshes; one per vertex and chunk at worst).
pub fn vertex_normals(mesh: &Mesh) -> Vec<Vec3> {
    vertex_pass(mesh, None).normals
}

/// What one pass over the triangles gives: normals, feature vertices, edge statistics.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct VertexPass {
    /// Angle-weighted unit normals (zero where undefined).
    pub normals: Vec<Vec3>,
    /// Vertices on a sharp feature, ascending (empty when no feature angle was given).
    pub features: Vec<u32>,
    /// Vertices whose normal is zero (no contributing triangle, or cancelling contributions).
    pub zero_normals: usize,
    /// Mean edge length (mm), each edge counted once per incident triangle.
    pub mean_edge: f64,
    /// Longest edge (mm).
    pub max_edge: f64,
    /// Bounding boxes of the triangle blocks.
    pub blocks: TriangleBlocks,
}

/// Normals, features and edge statistics in one pass over the triangles and one over the
/// vertices.
///
/// Feature test (`cos_half = cos(feature angle / 2)`): a vertex is on a sharp feature when the
/// angle-weighted mean of its unit face normals is shorter than `cos_half`, i.e.
/// `|Σ θ·n| < cos_half · Σ θ`. On a straight dihedral edge of angle `φ` each side spans exactly
/// `π` of corner angle, so the mean has length `cos(φ/2)` whatever the tessellation: the vertex
/// is a feature exactly when `φ` exceeds the feature angle. The sums come out of the normal
/// accumulation for free (no second pass over the faces).
pub(crate) fn vertex_pass(mesh: &Mesh, cos_half: Option<f64>) -> VertexPass {
    let n = mesh.positions.len();
    let (mut windows, edges, blocks) = accumulate_fixed(mesh);
    let mut spills: Vec<(u32, Sum)> = windows
        .iter_mut()
        .flat_map(|w| std::mem::take(&mut w.spills))
        .collect();
    spills.sort_unstable_by_key(|s| s.0);
    let views: Vec<(&[Sum], usize)> = windows.iter().map(Window::slots).collect();
    // Written once, by the reduction (no zeroing first).
    let mut normals: Vec<Vec3> = Vec::with_capacity(n);
    let chunks: Vec<(Vec<u32>, usize)> = normals.spare_capacity_mut()[..n]
        .par_chunks_mut(REDUCE_CHUNK)
        .enumerate()
        .map(|(c, out)| reduce::reduce_chunk(&views, &spills, c * REDUCE_CHUNK, out, cos_half))
        .collect();
    // SAFETY: `reduce_chunk` wrote every element of its chunk, and the chunks cover `..n`.
    unsafe { normals.set_len(n) };
    drop(views);
    drop(windows);
    let zero_normals = chunks.iter().map(|c| c.1).sum();
    let features = chunks.into_iter().flat_map(|c| c.0).collect();
    let t = mesh.triangles.len();
    VertexPass {
        normals,
        features,
        zero_normals,
        mean_edge: if t == 0 {
            0.0
        } else {
            edges.sum as f64 / EDGE_SCALE / (3 * t) as f64
        },
        max_edge: edges.max as f64,
        blocks,
    }
}

/// Vertices per chunk of the reduction pass.
const REDUCE_CHUNK: usize = 1 << 14;

/// Fixed-point scale of the edge-length sums of the blocks (units per mm). Integer sums are
/// associative, so the mean is the same for any chunking; a `u128` cannot overflow.
const EDGE_SCALE: f64 = 4_294_967_296.0;

/// Edge-length sum (fixed point) and maximum of a run of triangles.
#[derive(Debug, Default, Clone, Copy)]
struct EdgeStats {
    sum: u128,
    max: f32,
}

/// Sums `[angle · unit normal, angle]` per vertex in fixed point, one window per chunk of
/// triangles (the caller reduces them), the edge statistics and the blocks' boxes.
fn accumulate_fixed(mesh: &Mesh) -> (Vec<Window>, EdgeStats, TriangleBlocks) {
    let n = mesh.positions.len();
    let threads = rayon::current_num_threads().max(1);
    // Chunks are whole blocks, so every block (and its edge sum) is the same for any chunking.
    let chunk = mesh
        .triangles
        .len()
        .div_ceil(threads)
        .max(MIN_CHUNK)
        .next_multiple_of(BLOCK);
    let parts: Vec<(Window, EdgeStats, Vec<Aabb>)> = mesh
        .triangles
        .par_chunks(chunk)
        .map(|tris| {
            let mut acc = Window::new(n, tris.len());
            let mut stats = EdgeStats::default();
            let mut boxes = Vec::with_capacity(tris.len().div_ceil(BLOCK));
            add_run(&mesh.positions, tris, &mut acc, &mut stats, &mut boxes);
            (acc, stats, boxes)
        })
        .collect();
    let mut edges = EdgeStats::default();
    for (_, s, _) in &parts {
        edges.sum += s.sum;
        edges.max = edges.max.max(s.max);
    }
    let mut boxes = Vec::with_capacity(mesh.triangles.len().div_ceil(BLOCK));
    let mut sums = Vec::with_capacity(parts.len());
    for (acc, _, b) in parts {
        boxes.extend(b);
        sums.push(acc);
    }
    (sums, edges, TriangleBlocks::from_boxes(boxes))
}

/// Triangles per block of the vectorised accumulation (one bounding box each).
const BLOCK: usize = TriangleBlocks::SIZE;

/// Adds a run of triangles block by block, with the AVX2 copy of the loop when the CPU has it
/// (same bits, see [`lanes::avx2`]).
#[inline(never)] // its own symbol in profiles
fn add_run(
    positions: &[Vec3],
    tris: &[[u32; 3]],
    acc: &mut Window,
    stats: &mut EdgeStats,
    boxes: &mut Vec<Aabb>,
) {
    #[cfg(target_arch = "x86_64")]
    if lanes::avx2() {
        // SAFETY: the CPU supports AVX2 (checked at run time just above).
        unsafe { add_run_avx2(positions, tris, acc, stats, boxes) };
        return;
    }
    add_run_generic::<false>(positions, tris, acc, stats, boxes);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)] // its own symbol in profiles
fn add_run_avx2(
    positions: &[Vec3],
    tris: &[[u32; 3]],
    acc: &mut Window,
    stats: &mut EdgeStats,
    boxes: &mut Vec<Aabb>,
) {
    add_run_generic::<true>(positions, tris, acc, stats, boxes);
}

/// With `AVX2` (only in the copy compiled with it), full blocks whose corners all have a next
/// vertex move their lanes through registers ([`lanes::avx2_lanes`]); the arithmetic is the
/// same code either way.
#[inline(always)] // into `add_run` and `add_run_avx2`
fn add_run_generic<const AVX2: bool>(
    positions: &[Vec3],
    tris: &[[u32; 3]],
    acc: &mut Window,
    stats: &mut EdgeStats,
    boxes: &mut Vec<Aabb>,
) {
    for block in tris.chunks(BLOCK) {
        let (min, max) = block
            .as_flattened()
            .iter()
            .fold((u32::MAX, 0), |(a, b), &v| (a.min(v), b.max(v)));
        // The register loads read one float past the last corner.
        let fast = AVX2 && block.len() == BLOCK && (max as usize) + 1 < positions.len();
        let b = if acc.cover(min as usize, max as usize) {
            let (slots, lo, _) = acc.parts_mut();
            // SAFETY: the sink gets the corners of `block`, which lie in `[min, max]`.
            let sink = &mut unsafe { Inside::new(slots, lo, min, max) };
            if fast {
                add_block::<true>(positions, block, sink, stats)
            } else {
                add_block::<false>(positions, block, sink, stats)
            }
        } else {
            let (slots, lo, spills) = acc.parts_mut();
            add_block::<false>(positions, block, &mut Mixed { slots, lo, spills }, stats)
        };
        boxes.push(b);
    }
}

/// Where the corner sums of a block go.
trait Sink {
    fn add(&mut self, v: u32, w: Sum);
}

/// Into a window that holds every corner of the block: checked once per block, so the adds
/// index without a bounds check (a quarter of the scatter's instructions).
struct Inside<'a> {
    /// Where vertex 0's slot would be (out of the window unless `lo = 0`; only ever offset by
    /// a corner inside the window before it is dereferenced).
    origin: *mut Sum,
    /// The block's lowest and highest corner.
    min: u32,
    max: u32,
    slots: std::marker::PhantomData<&'a mut [Sum]>,
}

impl<'a> Inside<'a> {
    /// The sink for a block whose corners lie in `[min, max]`, which must lie in the window
    /// `slots` of first vertex `lo` (asserted).
    ///
    /// # Safety
    /// Only corners `v ∈ [min, max]` may be added.
    unsafe fn new(slots: &'a mut [Sum], lo: usize, min: u32, max: u32) -> Self {
        assert!(lo <= min as usize && (max as usize) < lo + slots.len());
        Inside {
            origin: slots.as_mut_ptr().wrapping_sub(lo),
            min,
            max,
            slots: std::marker::PhantomData,
        }
    }
}

impl Sink for Inside<'_> {
    #[inline(always)]
    fn add(&mut self, v: u32, w: Sum) {
        debug_assert!((self.min..=self.max).contains(&v));
        // SAFETY: `lo ≤ min ≤ v ≤ max < lo + slots.len()` (`new`'s assertion and contract), so
        // the slot is in `slots`, which this sink borrows mutably.
        reduce::add(unsafe { &mut *self.origin.wrapping_add(v as usize) }, &w);
    }
}

/// Into a window, or its spill list for the corners outside.
struct Mixed<'a> {
    slots: &'a mut [Sum],
    lo: usize,
    spills: &'a mut Vec<(u32, Sum)>,
}

impl Sink for Mixed<'_> {
    #[inline(always)]
    fn add(&mut self, v: u32, w: Sum) {
        match self.slots.get_mut((v as usize).wrapping_sub(self.lo)) {
            Some(s) => reduce::add(s, &w),
            None => self.spills.push((v, w)),
        }
    }
}

/// Adds `[angle_k · unit normal, angle_k]` of up to [`BLOCK`] triangles to their corners and
/// their edge lengths to `stats`, eight triangles at a time; returns the block's bounding box.
#[inline(always)] // into both copies of `add_run`
///
/// `FAST`: the lanes move through AVX2 registers (see [`add_group`]).
fn add_block<const FAST: bool>(
    positions: &[Vec3],
    tris: &[[u32; 3]],
    acc: &mut impl Sink,
    stats: &mut EdgeStats,
) -> Aabb {
    let mut lengths = F8::splat(0.0);
    let mut longest = F8::splat(0.0);
    // Per group, the lanes' corner ranges, reduced once per block (accumulators kept live
    // across the groups would crowd the registers the group needs).
    let mut ranges = [[F8::splat(0.0); 6]; BLOCK / lanes::N];
    let mut full = 0;
    let mut partial = Aabb::EMPTY;
    let mut partial_finite = true;
    for group in tris.chunks(lanes::N) {
        let g = add_group::<FAST>(positions, group, acc);
        lengths = lengths + g.lengths;
        longest = longest.max(g.longest);
        if group.len() == lanes::N {
            ranges[full] = g.range;
            full += 1;
        } else {
            // The unused lanes hold zeros: the short last group is boxed per triangle.
            for tri in group {
                partial_finite &=
                    blocks::grow_triangle(&mut partial, tri.map(|v| positions[v as usize]));
            }
        }
    }
    // The block's sum in a fixed order, then in fixed point: associative across blocks.
    let sum: f64 = lengths.0.iter().map(|&x| x as f64).sum();
    stats.sum += (sum * EDGE_SCALE) as u128;
    stats.max = longest.0.iter().copied().fold(stats.max, f32::max);
    // A NaN coordinate may be lost in the ranges, but it makes two edge lengths NaN: the
    // block's length sum tells.
    let mut r = [F8::splat(f32::INFINITY); 6];
    for g in &ranges[..full] {
        for a in 0..6 {
            r[a] = g[a].min(r[a]);
        }
    }
    let lane_min = |v: F8| v.0.iter().copied().fold(f32::INFINITY, f32::min);
    let mut b = Aabb {
        min: Vec3::new(lane_min(r[0]), lane_min(r[1]), lane_min(r[2])),
        max: -Vec3::new(lane_min(r[3]), lane_min(r[4]), lane_min(r[5])),
    };
    if !partial.is_empty() {
        b.grow(partial.min);
        b.grow(partial.max);
    }
    let finite = partial_finite
        && b.min.is_finite()
        && b.max.is_finite()
        && !lengths.0.iter().any(|x| x.is_nan());
    if finite { b } else { TriangleBlocks::UNBOUNDED }
}

/// What [`add_group`] hands back to its block.
struct Group {
    /// Per lane, the sum and the maximum of the triangle's three edge lengths.
    lengths: F8,
    longest: F8,
    /// Per lane, the lowest corner coordinate per axis, then the negated highest (unused lanes
    /// zero).
    range: [F8; 6],
}

/// One group of up to eight triangles, in three steps so the arithmetic runs on whole lanes:
/// gather the corners (unused lanes stay zero: zero area, no contribution), compute every weight
/// branch-free, scatter. Returns the lanes' edge-length sums and maxima, and corner ranges.
///
/// The corner angle is `atan2(|e₁ × e₂|, e₁ · e₂)`, where `|e₁ × e₂|` is the same for all three
/// corners (twice the area): one square root per triangle. Computed in `f32`: the differences
/// of `f32` positions are exact to one rounding, so the relative error stays ~1e-7 however far
/// from the origin.
///
/// `FAST` (only from the copy compiled with AVX2, for a full group whose corners `v` all have
/// `v + 1 < positions.len()`): the lanes move through registers ([`lanes::avx2_lanes`]) instead
/// of the stack. The arithmetic is the same code.
#[inline(always)]
fn add_group<const FAST: bool>(
    positions: &[Vec3],
    tris: &[[u32; 3]],
    acc: &mut impl Sink,
) -> Group {
    let zero = F8::splat(0.0);
    #[cfg(target_arch = "x86_64")]
    if FAST {
        let tris: &[[u32; 3]; lanes::N] = tris.try_into().expect("a full group");
        // SAFETY: `FAST` comes from the AVX2 copy, for corners with a next vertex (above).
        let p = unsafe { lanes::avx2_lanes::corners(positions, tris) };
        let (w, g) = group_weights(&p);
        for k in 0..3 {
            // SAFETY: as above.
            let rows = unsafe { lanes::avx2_lanes::rows(&w[k]) };
            for (l, tri) in tris.iter().enumerate() {
                acc.add(tri[k], rows[l]);
            }
        }
        return g;
    }
    // p[corner][axis]
    let mut p = [[zero; 3]; 3];
    for (l, tri) in tris.iter().enumerate() {
        for k in 0..3 {
            let q = positions[tri[k] as usize];
            p[k][0].0[l] = q.x;
            p[k][1].0[l] = q.y;
            p[k][2].0[l] = q.z;
        }
    }
    let (w, g) = group_weights(&p);
    for (l, tri) in tris.iter().enumerate() {
        for k in 0..3 {
            acc.add(tri[k], [w[k][0][l], w[k][1][l], w[k][2][l], w[k][3][l]]);
        }
    }
    g
}

/// The fixed-point corner sums `w[corner][component]` of a group from its corners
/// `p[corner][axis]`, and its lengths and ranges (see [`add_group`]).
#[inline(always)]
fn group_weights(p: &[[F8; 3]; 3]) -> ([[[i32; lanes::N]; 4]; 3], Group) {
    let zero = F8::splat(0.0);
    #[inline(always)]
    fn sub(a: &[F8; 3], b: &[F8; 3]) -> [F8; 3] {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }
    #[inline(always)]
    fn dot(a: &[F8; 3], b: &[F8; 3]) -> F8 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }
    let e = [sub(&p[1], &p[0]), sub(&p[2], &p[1]), sub(&p[0], &p[2])];
    let len = [
        dot(&e[0], &e[0]).sqrt(),
        dot(&e[1], &e[1]).sqrt(),
        dot(&e[2], &e[2]).sqrt(),
    ];
    // n = e0 × (p2 − p0)
    let (a, b) = (&e[0], &sub(&p[2], &p[0]));
    let nrm = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let twice_area = dot(&nrm, &nrm).sqrt();
    let valid = twice_area
        .gt(zero)
        .and(twice_area.lt(F8::splat(f32::INFINITY)));
    let scale = valid.select(F8::splat(FIXED_SCALE) / twice_area, zero);
    let unit = [
        valid.select(nrm[0] * scale, zero),
        valid.select(nrm[1] * scale, zero),
        valid.select(nrm[2] * scale, zero),
    ];
    // w[corner][component]; corner k lies between edge e[k] (outgoing) and e[k+2] reversed.
    let mut w = [[[0i32; lanes::N]; 4]; 3];
    for k in 0..3 {
        let cos_dot = -dot(&e[k], &e[(k + 2) % 3]);
        let angle = valid.select(lanes::atan2_upper(twice_area, cos_dot), zero);
        // Finite and below π·2^22 < 2^31 in magnitude (unit vectors of length 2^22).
        for c in 0..3 {
            w[k][c] = (unit[c] * angle).to_i32_in_range();
        }
        w[k][3] = (angle * FIXED_SCALE).to_i32_in_range();
    }
    let g = Group {
        lengths: len[0] + len[1] + len[2],
        longest: len[0].max(len[1]).max(len[2]),
        range: [
            p[0][0].min(p[1][0]).min(p[2][0]),
            p[0][1].min(p[1][1]).min(p[2][1]),
            p[0][2].min(p[1][2]).min(p[2][2]),
            -(p[0][0].max(p[1][0]).max(p[2][0])),
            -(p[0][1].max(p[1][1]).max(p[2][1])),
            -(p[0][2].max(p[1][2]).max(p[2][2])),
        ],
    };
    (w, g)
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives;

    /// The AVX2 copy of the accumulation gives exactly the generic copy's sums (every lane the
    /// same IEEE operations), so the output does not depend on the CPU.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_accumulation_is_bit_identical() {
        if !lanes::avx2() {
            return; // nothing to compare on this CPU
        }
        let m = primitives::uv_sphere(Vec3::new(3.0, -1.0, 2.5), 6.0, 97, 61);
        let n = m.positions.len();
        // A run that is not a whole number of blocks or groups exercises the partial lanes.
        let tris = &m.triangles[..m.triangles.len() - 5];
        let t = tris.len();
        let (mut a, mut sa, mut ba) = (Window::new(n, t), EdgeStats::default(), Vec::new());
        let (mut b, mut sb, mut bb) = (Window::new(n, t), EdgeStats::default(), Vec::new());
        add_run_generic::<false>(&m.positions, tris, &mut a, &mut sa, &mut ba);
        // SAFETY: AVX2 is available (checked above).
        unsafe { add_run_avx2(&m.positions, tris, &mut b, &mut sb, &mut bb) };
        let (a, b) = (a.dense(), b.dense());
        assert_eq!(a, b);
        assert_eq!((sa.sum, sa.max.to_bits()), (sb.sum, sb.max.to_bits()));
        assert_eq!(ba, bb);
        assert!(a.iter().any(|s| s[3] != 0));
    }

    /// The windows and spills of a multi-chunk pass add up to the sums of one full-size array
    /// over all triangles: on a cube, whose later chunks spill the edges they share with faces
    /// listed long before, and on a sphere numbered so that the first chunk jumps between both
    /// ends of the vertex array, which makes its window give up spilling and take every corner.
    #[test]
    fn windows_and_spills_sum_as_one_full_array() {
        let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 200);
        let sphere = primitives::uv_sphere(Vec3::new(1.0, -2.0, 0.5), 5.0, 400, 200);
        let n = sphere.positions.len();
        let new_id = |v: u32| {
            if v.is_multiple_of(2) {
                v / 2
            } else {
                n as u32 - 1 - v / 2
            }
        };
        let mut positions = vec![Vec3::ZERO; n];
        for (v, &p) in sphere.positions.iter().enumerate() {
            positions[new_id(v as u32) as usize] = p;
        }
        let triangles = sphere.triangles.iter().map(|t| t.map(new_id)).collect();
        let shuffled = Mesh::new(positions, triangles);
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        for (m, far) in [(&cube, false), (&shuffled, true)] {
            let n = m.positions.len();
            let mut full = Window::full(n);
            let (mut stats, mut boxes) = (EdgeStats::default(), Vec::new());
            add_run_generic::<false>(
                &m.positions,
                &m.triangles,
                &mut full,
                &mut stats,
                &mut boxes,
            );
            let (windows, _, _) = three.install(|| accumulate_fixed(m));
            assert!(windows.len() >= 3);
            let mut sum = vec![[0i32; 4]; n];
            for w in &windows {
                for (s, d) in sum.iter_mut().zip(w.dense()) {
                    reduce::add(s, &d);
                }
            }
            assert_eq!(sum, full.dense());
            // The cube's later chunks spill the edges of the first faces.
            assert!(far || windows[1..].iter().all(|w| !w.spills.is_empty()));
            assert_eq!(windows.iter().any(Window::takes_all), far);
        }
    }

    /// The boxes the normal pass computes on the way are those of `TriangleBlocks::of`, for a
    /// triangle count that leaves a short last group and any chunking.
    #[test]
    fn pass_blocks_equal_the_standalone_blocks() {
        let mut m = primitives::uv_sphere(Vec3::new(-2.0, 0.5, 7.0), 3.0, 300, 150);
        m.triangles.truncate(m.triangles.len() - 13);
        m.triangles.swap(5, 70_000); // one block with a far triangle
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let expected = TriangleBlocks::of(&m);
        assert_eq!(vertex_pass(&m, None).blocks, expected);
        assert_eq!(three.install(|| vertex_pass(&m, None).blocks), expected);
    }

    #[test]
    fn fast_atan2_matches_std() {
        for i in 0..=2000 {
            let phi = std::f64::consts::PI * i as f64 / 2000.0;
            for r in [1e-3, 1.0, 250.0] {
                let (y, x) = ((r * phi.sin()).max(0.0) as f32, (r * phi.cos()) as f32);
                let e = (y as f64).atan2(x as f64);
                assert!(
                    (fast_atan2_upper(y, x) as f64 - e).abs() < 1e-6,
                    "phi = {phi}"
                );
            }
        }
    }

    #[test]
    fn cube_corner_and_edge_normals_are_symmetric() {
        let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(2.0), 2);
        let n = vertex_normals(&m);
        for (p, n) in m.positions.iter().zip(&n) {
            assert!((n.length() - 1.0).abs() < 1e-6);
            // Expected: the normalised sum of the outward axes of the faces the vertex lies on
            // (angle weighting is symmetric on a cube whatever the diagonal directions).
            let mut e = Vec3::ZERO;
            for a in 0..3 {
                if p[a] == 0.0 {
                    e[a] = -1.0;
                } else if p[a] == 2.0 {
                    e[a] = 1.0;
                }
            }
            assert!((*n - e.normalize()).length() < 1e-6, "{p} {n}");
        }
    }

    #[test]
    fn angle_weighting_ignores_tessellation() {
        // A vertex on a 90° edge, one side split into 4 fan triangles of unequal area and the
        // other into 2: each side spans 180° around the vertex, so the angle-weighted normal is
        // the exact bisector whatever the split.
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0), // apex on the edge (x axis)
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0), // top side (z = 0 plane, normal +z)
            Vec3::new(0.7, 0.7, 0.0),
            Vec3::new(-0.7, 0.7, 0.0),
            Vec3::new(0.0, 0.0, -1.0), // front side (y = 0 plane, normal -y)
        ];
        let triangles = vec![
            [0, 1, 4],
            [0, 4, 3],
            [0, 3, 5],
            [0, 5, 2],
            [0, 6, 1],
            [0, 2, 6],
        ];
        let m = Mesh::new(positions, triangles);
        let n = vertex_normals(&m)[0];
        let e = Vec3::new(0.0, -1.0, 1.0).normalize();
        assert!((n - e).length() < 1e-6, "{n}");
    }

    #[test]
    fn degenerate_and_isolated_vertices_are_zero_not_nan() {
        let positions = vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::Y,
            Vec3::splat(5.0),
            Vec3::new(2.0, 0.0, 0.0),
        ];
        // Triangle 1 is degenerate (collinear); vertex 3 is isolated.
        let m = Mesh::new(positions, vec![[0, 1, 2], [0, 1, 4]]);
        let n = vertex_normals(&m);
        assert_eq!(n[3], Vec3::ZERO);
        assert_eq!(n[4], Vec3::ZERO);
        assert!((n[0] - Vec3::Z).length() < 1e-7);
        assert!(n.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn independent_of_thread_count() {
        let m = primitives::uv_sphere(Vec3::new(3.0, 1.0, 2.0), 7.0, 400, 200);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let a = one.install(|| vertex_normals(&m));
        // 160 k triangles: three accumulation chunks in the 3-thread pool, one in the other.
        let b = three.install(|| vertex_normals(&m));
        assert_eq!(a, b);
        // And against an order-reversed triangle list (same sums, different addition order).
        let mut r = m.clone();
        r.triangles.reverse();
        assert_eq!(a, vertex_normals(&r));
    }

    #[test]
    fn vertex_numbering_does_not_change_the_normals() {
        // An interleaving renumbering of the vertices moves every partial sum to another
        // slot and chunk boundary; the normals must follow the vertices exactly.
        let m = primitives::uv_sphere(Vec3::new(1.0, -2.0, 0.5), 5.0, 400, 200);
        let n = m.positions.len();
        let new_id = |v: usize| {
            if v.is_multiple_of(2) {
                v / 2
            } else {
                n - 1 - v / 2
            }
        };
        let mut positions = vec![Vec3::ZERO; n];
        for (v, &p) in m.positions.iter().enumerate() {
            positions[new_id(v)] = p;
        }
        let triangles = m
            .triangles
            .iter()
            .map(|t| t.map(|v| new_id(v as usize) as u32))
            .collect();
        let permuted = Mesh::new(positions, triangles);
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let (a, b) = three.install(|| (vertex_normals(&m), vertex_normals(&permuted)));
        for v in 0..n {
            assert_eq!(a[v], b[new_id(v)], "vertex {v}");
        }
    }
}

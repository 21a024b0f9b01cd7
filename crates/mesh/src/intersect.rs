//! Exact triangle–triangle intersection and the mesh self-intersection query.
//!
//! # Semantics
//! Triangles are closed point sets (boundary included). Corners are identified by vertex index:
//! corners with the same index are the same vertex. Two triangles **intersect** when their point
//! sets share anything beyond what their shared vertices force:
//! - no shared vertex: any common point, touching included (two separate vertices at the same
//!   position, an edge resting on a face, coplanar overlap);
//! - one shared vertex `v`: any common point other than `v` (an edge of one piercing or touching
//!   the other, coplanar wedges that overlap, an edge running along the other's edge);
//! - a shared edge `uv`: any common point off the segment `uv`. Two non-coplanar planes meet only
//!   on the line `uv`, so this happens exactly when the triangles are coplanar and lie on the
//!   same side of `uv`: a fold flattened onto its neighbour. A fold with a non-zero dihedral angle,
//!   however sharp, is *not* an intersection (the surfaces touch only along `uv`); the neighbours
//!   of such a fold usually do intersect and are reported;
//! - three shared vertices (a duplicate triangle): always intersecting.
//!
//! Triangles with zero area (collinear corners, exactly) have no interior and are never reported;
//! the topology analysis counts them as degenerate instead.
//!
//! Every decision uses exact orientation predicates ([`crate::predicates`]) on the stored `f32`
//! coordinates, so the answer is the true answer for the mesh as stored, without tolerance.
//! This is stricter than MeshLab's test used by `validate.py`, which does not detect coplanar folds
//! across a shared edge.
//!
//! # The mesh query
//! [`self_intersections`] enumerates candidate pairs with a BVH self-join (simultaneous
//! traversal of node pairs, split into independent tasks run in parallel with rayon), keeps the
//! pairs whose exact triangle boxes overlap, and tests each once. Triangles of one *flat patch*
//! (edge-connected, exactly coplanar: [`flat_patches`]) are
//! tested in the patch's 2D projection with their orientations precomputed, which makes flat
//! CAD faces as cheap as curved regions. Pairs that share a *star* vertex (its triangles form
//! one fan that winds once around it in a coordinate projection, all with the same orientation
//! there: `intersect_star.rs`) cannot intersect and are skipped without a test: on a clean mesh
//! those are most of the pairs whose boxes overlap. The result is exactly the set of pairs
//! `(i, j)` for which [`triangles_intersect`] holds (tested against the O(n²) brute force).

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use glam::{Vec3, Vec3A};
use obvhs::aabb::Aabb as BAabb;
use rayon::prelude::*;

use crate::Mesh;
use crate::adjacency::{EdgeTable, NONE, degeneracy, flat_patches};
use crate::bvh::{TriangleBvh, triangle_aabb};
use crate::predicates::{Projection, collinear, orient3d, projection_of};

#[path = "intersect_star.rs"]
mod star;

/// Whether triangles `t0` (vertex ids `ids0`) and `t1` (ids `ids1`) intersect, exactly, in the
/// sense of the [module docs](self): sharing vertices or an edge is not an intersection, anything
/// more is. Corners with equal ids must have equal positions. Without meaningful ids, pass
/// distinct ones (e.g. `[0, 1, 2]` and `[3, 4, 5]`): then any contact counts.
pub fn triangles_intersect(t0: [Vec3; 3], ids0: [u32; 3], t1: [Vec3; 3], ids1: [u32; 3]) -> bool {
    if collinear(t0[0], t0[1], t0[2]) || collinear(t1[0], t1[1], t1[2]) {
        return false;
    }
    intersect_nondegenerate(&t0, ids0, &t1, ids1, false)
}

/// [`triangles_intersect`] for triangles `i` and `j` of `mesh`.
pub fn mesh_triangles_intersect(mesh: &Mesh, i: u32, j: u32) -> bool {
    let (i, j) = (i as usize, j as usize);
    triangles_intersect(
        mesh.corners(i),
        mesh.triangles[i],
        mesh.corners(j),
        mesh.triangles[j],
    )
}

/// The intersection test for two triangles known to have non-zero area; `coplanar` may be set
/// when the two are already known to lie in one plane (it skips the 3D predicates).
pub(crate) fn intersect_nondegenerate(
    t0: &[Vec3; 3],
    ids0: [u32; 3],
    t1: &[Vec3; 3],
    ids1: [u32; 3],
    coplanar: bool,
) -> bool {
    // Which corner of t1 (if any) is each corner of t0.
    let mut matched = [usize::MAX; 3];
    let mut shared = 0;
    for (m, id) in matched.iter_mut().zip(ids0) {
        if let Some(k1) = ids1.iter().position(|&j| j == id) {
            *m = k1;
            shared += 1;
        }
    }
    match shared {
        0 => disjoint_pair_intersects(t0, t1, coplanar),
        1 => {
            let k0 = matched.iter().position(|&m| m != usize::MAX).unwrap_or(0);
            let k1 = matched[k0];
            let r0 = rotate(t0, k0);
            let r1 = rotate(t1, k1);
            vertex_pair_intersects(&r0, &r1, coplanar)
        }
        2 => {
            // Rotate so the unshared corners come last: t0 = (u, v, a), t1 ∋ u, v, b.
            let a0 = matched.iter().position(|&m| m == usize::MAX).unwrap_or(0);
            let b1 = (0..3).find(|k| !matched.contains(k)).unwrap_or(0);
            let r0 = rotate(t0, (a0 + 1) % 3);
            edge_pair_intersects(&r0, t1[b1], coplanar)
        }
        _ => true,
    }
}

#[inline(always)]
fn rotate(t: &[Vec3; 3], k: usize) -> [Vec3; 3] {
    [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
}

/// Shared edge: `t0 = (u, v, a)`, the other triangle is `(u, v, b)` in some order.
fn edge_pair_intersects(t0: &[Vec3; 3], b: Vec3, coplanar: bool) -> bool {
    let [u, v, a] = *t0;
    if !coplanar && orient3d(u, v, a, b) != 0 {
        return false;
    }
    // Coplanar: overlapping iff a and b are on the same side of the line uv.
    projection_of(u, v, a).is_some_and(|p| p.orient2d(u, v, a) == p.orient2d(u, v, b))
}

/// Shared vertex: `t0 = (v, a, b)`, `t1 = (v, c, d)`. Not coplanar: they meet beyond `v` iff the
/// opposite edge of one meets the other triangle (the intersection is a segment from `v` on the
/// planes' common line; its far end lies on an opposite edge). Coplanar: iff the two wedges at
/// `v` overlap.
fn vertex_pair_intersects(t0: &[Vec3; 3], t1: &[Vec3; 3], coplanar: bool) -> bool {
    if coplanar {
        return coplanar_wedges_overlap(t0, t1);
    }
    let sa = orient3d(t1[0], t1[1], t1[2], t0[1]);
    let sb = orient3d(t1[0], t1[1], t1[2], t0[2]);
    if sa == sb && sa != 0 {
        return false; // t0 touches t1's plane only at v
    }
    if sa == 0 && sb == 0 {
        return coplanar_wedges_overlap(t0, t1); // t0 is proper, so its plane is t1's
    }
    let sc = orient3d(t0[0], t0[1], t0[2], t1[1]);
    let sd = orient3d(t0[0], t0[1], t0[2], t1[2]);
    if sc == sd && sc != 0 {
        return false;
    }
    segment_meets_triangle(t0[1], t0[2], sa, sb, t1)
        || segment_meets_triangle(t1[1], t1[2], sc, sd, t0)
}

/// Coplanar triangles `(v, a, b)` and `(v, c, d)` meet beyond `v` iff their wedges at `v` (closed
/// angular sectors under 180°) share a direction, i.e. iff an edge direction of one lies in the
/// other's closed wedge.
fn coplanar_wedges_overlap(t0: &[Vec3; 3], t1: &[Vec3; 3]) -> bool {
    let Some(p) = projection_of(t0[0], t0[1], t0[2]) else {
        return false;
    };
    let v = t0[0];
    // Counter-clockwise wedges in this projection.
    let (a, b) = if p.orient2d(v, t0[1], t0[2]) > 0 {
        (t0[1], t0[2])
    } else {
        (t0[2], t0[1])
    };
    let (c, d) = if p.orient2d(v, t1[1], t1[2]) > 0 {
        (t1[1], t1[2])
    } else {
        (t1[2], t1[1])
    };
    let inside =
        |lo: Vec3, hi: Vec3, x: Vec3| p.orient2d(v, lo, x) >= 0 && p.orient2d(v, x, hi) >= 0;
    inside(a, b, c) || inside(a, b, d) || inside(c, d, a) || inside(c, d, b)
}

/// No shared vertex: any common point.
fn disjoint_pair_intersects(t0: &[Vec3; 3], t1: &[Vec3; 3], coplanar: bool) -> bool {
    if coplanar {
        return projection_of(t0[0], t0[1], t0[2])
            .is_some_and(|p| coplanar_triangles_meet(p, t0, t1));
    }
    let d = t1.map(|q| orient3d(t0[0], t0[1], t0[2], q));
    if same_strict_sign(d) {
        return false;
    }
    if d == [0, 0, 0] {
        return match projection_of(t0[0], t0[1], t0[2]) {
            Some(p) => coplanar_triangles_meet(p, t0, t1),
            None => false,
        };
    }
    let e = t0.map(|q| orient3d(t1[0], t1[1], t1[2], q));
    if same_strict_sign(e) {
        return false;
    }
    // Non-empty intersection has an end point on an edge of one triangle inside the other.
    (0..3).any(|k| segment_meets_triangle(t0[k], t0[(k + 1) % 3], e[k], e[(k + 1) % 3], t1))
        || (0..3).any(|k| segment_meets_triangle(t1[k], t1[(k + 1) % 3], d[k], d[(k + 1) % 3], t0))
}

#[inline(always)]
fn same_strict_sign(s: [i8; 3]) -> bool {
    (s[0] > 0 && s[1] > 0 && s[2] > 0) || (s[0] < 0 && s[1] < 0 && s[2] < 0)
}

/// Whether the closed segment `pq` meets the closed non-degenerate triangle `t`; `sp`, `sq` are
/// the orientations of `p`, `q` relative to `t`'s plane.
fn segment_meets_triangle(p: Vec3, q: Vec3, sp: i8, sq: i8, t: &[Vec3; 3]) -> bool {
    if sp == sq && sp != 0 {
        return false;
    }
    if sp == 0 && sq == 0 {
        return match projection_of(t[0], t[1], t[2]) {
            Some(proj) => coplanar_segment_meets_triangle(proj, p, q, t),
            None => false,
        };
    }
    // The segment reaches the plane at one point; it is in the triangle iff the line pq passes
    // the three edges on the same side (zero = through an edge or vertex).
    let s = [
        orient3d(p, q, t[0], t[1]),
        orient3d(p, q, t[1], t[2]),
        orient3d(p, q, t[2], t[0]),
    ];
    s.iter().all(|&x| x >= 0) || s.iter().all(|&x| x <= 0)
}

/// Separating-axis test in the plane: a segment and a triangle are disjoint iff one of the
/// triangle's edge lines or the segment's line strictly separates them.
fn coplanar_segment_meets_triangle(proj: Projection, p: Vec3, q: Vec3, t: &[Vec3; 3]) -> bool {
    let w = proj.orient2d(t[0], t[1], t[2]);
    for k in 0..3 {
        let (e0, e1) = (t[k], t[(k + 1) % 3]);
        if proj.orient2d(e0, e1, p) * w < 0 && proj.orient2d(e0, e1, q) * w < 0 {
            return false;
        }
    }
    let s = t.map(|c| proj.orient2d(p, q, c));
    !same_strict_sign(s)
}

/// Separating-axis test for two coplanar triangles (closed): disjoint iff some edge line of one
/// has the whole other triangle strictly outside.
fn coplanar_triangles_meet(proj: Projection, t0: &[Vec3; 3], t1: &[Vec3; 3]) -> bool {
    for (a, b) in [(t0, t1), (t1, t0)] {
        let w = proj.orient2d(a[0], a[1], a[2]);
        for k in 0..3 {
            let (e0, e1) = (a[k], a[(k + 1) % 3]);
            if b.iter().all(|&c| proj.orient2d(e0, e1, c) * w < 0) {
                return false;
            }
        }
    }
    true
}

/// All intersecting triangle pairs `[i, j]` (`i < j`, original indices) of `mesh`, sorted. Builds
/// a BVH ([`pair_scan_bvh`]); use [`self_intersections_with`] to reuse one.
pub fn self_intersections(mesh: &Mesh) -> Vec<[u32; 2]> {
    self_intersections_with(mesh, &pair_scan_bvh(mesh))
}

/// The BVH a pair scan needs: a Morton-order BVH over the proper triangles only. The scan skips
/// zero-area and repeated-vertex triangles anyway, but in the tree they still cost: a pile of
/// them at one point (what the weld makes of an STL whose tail is zero bytes, an interrupted
/// download) shares one box, so every pair of their leaves overlaps and the self-join visits
/// all of them, quadratic in the pile (audit13: 100 000 such triangles took 8.9 s, now none of
/// them is visited). Any BVH over a superset of the proper triangles gives the same pairs.
pub fn pair_scan_bvh(mesh: &Mesh) -> TriangleBvh {
    let proper: Vec<u32> = (0..mesh.triangles.len() as u32)
        .into_par_iter()
        .filter(|&t| degeneracy(mesh, t as usize).is_none())
        .collect();
    TriangleBvh::build_subset(mesh, &proper)
}

/// [`self_intersections`] with a BVH built from (or refitted to) this same mesh.
pub fn self_intersections_with(mesh: &Mesh, bvh: &TriangleBvh) -> Vec<[u32; 2]> {
    self_intersections_with_edges(mesh, bvh, &EdgeTable::build(mesh))
}

/// [`self_intersections_with`] reusing the mesh's [`EdgeTable`] (it finds the flat patches whose
/// pairs skip the 3D predicates).
pub fn self_intersections_with_edges(
    mesh: &Mesh,
    bvh: &TriangleBvh,
    edges: &EdgeTable,
) -> Vec<[u32; 2]> {
    let (mut pairs, _) = scan(
        mesh,
        bvh,
        edges,
        usize::MAX,
        Vec::new,
        |out: &mut Vec<[u32; 2]>, pair| out.push(pair),
        |mut a, mut b| {
            a.append(&mut b);
            a
        },
    );
    pairs.par_sort_unstable();
    pairs
}

/// Number of intersecting pairs, stopping early once `limit` pairs are found (then the result is
/// at least `limit`, not an exact count). `None` counts all.
pub fn count_self_intersections(mesh: &Mesh, bvh: &TriangleBvh, limit: Option<usize>) -> usize {
    let no_state = || ();
    scan(
        mesh,
        bvh,
        &EdgeTable::build(mesh),
        limit.unwrap_or(usize::MAX),
        no_state,
        |_, _| {},
        |_, _| {},
    )
    .1
}

/// What [`self_intersection_summary`] found: counts instead of the pairs, so its memory is
/// linear in the mesh whatever the number of pairs (a triangle soup has millions).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SelfIntersectionSummary {
    /// Intersecting pairs; exactly `limit` when `capped` (there are at least that many).
    pub pairs: usize,
    /// The scan stopped at the limit: `pairs` is a lower bound and `triangles` is unknown.
    pub capped: bool,
    /// Distinct triangles in intersecting pairs (`None` when `capped`: which pairs a stopped
    /// parallel scan saw depends on the thread timing, so no count of it is reproducible).
    pub triangles: Option<usize>,
    /// The smallest intersecting pair `[i, j]` (`i < j`, lexicographic), the first of
    /// [`self_intersections`]; found by a separate ordered search when `capped`.
    pub first: Option<[u32; 2]>,
}

/// Counts the intersecting pairs (the pairs of [`self_intersections_with_edges`]), the triangles
/// in them and the smallest pair, without storing the pairs; stops once `limit` pairs are found.
/// Every reported number is the same on every run (see [`SelfIntersectionSummary`]).
pub fn self_intersection_summary(
    mesh: &Mesh,
    bvh: &TriangleBvh,
    edges: &EdgeTable,
    limit: usize,
) -> SelfIntersectionSummary {
    // One bit per triangle, set from any thread.
    let bits: Vec<AtomicU64> = (0..mesh.triangles.len().div_ceil(64))
        .map(|_| AtomicU64::new(0))
        .collect();
    let mark = |t: u32| {
        bits[t as usize / 64].fetch_or(1 << (t % 64), Ordering::Relaxed);
    };
    let min_pair = |a: Option<[u32; 2]>, b: Option<[u32; 2]>| match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };
    let (first, found) = scan(
        mesh,
        bvh,
        edges,
        limit,
        || None,
        |first: &mut Option<[u32; 2]>, pair| {
            mark(pair[0]);
            mark(pair[1]);
            *first = min_pair(*first, Some(pair));
        },
        min_pair,
    );
    if found >= limit {
        return SelfIntersectionSummary {
            pairs: limit,
            capped: true,
            triangles: None,
            first: first_self_intersection(mesh, bvh),
        };
    }
    let triangles = bits
        .iter()
        .map(|w| w.load(Ordering::Relaxed).count_ones() as usize)
        .sum();
    SelfIntersectionSummary {
        pairs: found,
        capped: false,
        triangles: Some(triangles),
        first,
    }
}

/// The smallest intersecting pair `[i, j]` (`i < j`): the first triangle `i` that intersects
/// anything, with its smallest partner. Each triangle's search stops at its first partner, so
/// the cost is that of the triangles before `i` plus one full search, however many pairs follow.
pub fn first_self_intersection(mesh: &Mesh, bvh: &TriangleBvh) -> Option<[u32; 2]> {
    let n = mesh.triangles.len() as u32;
    // A partner u < i of i would itself intersect something, so the partners of i are after it.
    let i = (0..n)
        .into_par_iter()
        .find_first(|&t| partner(mesh, bvh, t, true).is_some())?;
    partner(mesh, bvh, i, false).map(|j| [i, j])
}

/// A triangle index that intersects triangle `t`: any one when `any` (stops at the first),
/// else the smallest.
fn partner(mesh: &Mesh, bvh: &TriangleBvh, t: u32, any: bool) -> Option<u32> {
    let c0 = mesh.corners(t as usize);
    if collinear(c0[0], c0[1], c0[2]) {
        return None;
    }
    let ids0 = mesh.triangles[t as usize];
    let (lo, hi) = triangle_aabb(&c0);
    let q = BAabb::new(Vec3A::from(lo), Vec3A::from(hi));
    let mut best: Option<u32> = None;
    bvh.for_each_leaf_overlapping(&q, |first, count| {
        for s in first..first + count {
            let u = bvh.triangle_of_slot(s);
            if u == t || best.is_some_and(|b| any || b <= u) {
                continue;
            }
            let c1 = bvh.slot_corners(s);
            let (lo1, hi1) = triangle_aabb(c1);
            if !(lo1.cmple(hi).all() && hi1.cmpge(lo).all()) || collinear(c1[0], c1[1], c1[2]) {
                continue;
            }
            if intersect_nondegenerate(&c0, ids0, c1, mesh.triangles[u as usize], false) {
                best = Some(u);
            }
        }
    });
    best
}

/// The intersecting pairs `[i, j]` (`i < j`, sorted, each once) that involve at least one of
/// `triangles` — for re-checking after a local change. `bvh` must describe the current mesh.
pub fn self_intersections_among(
    mesh: &Mesh,
    bvh: &TriangleBvh,
    triangles: &[u32],
) -> Vec<[u32; 2]> {
    let mut pairs: Vec<[u32; 2]> = triangles
        .par_iter()
        .fold(Vec::new, |mut out, &t| {
            let c0 = mesh.corners(t as usize);
            if collinear(c0[0], c0[1], c0[2]) {
                return out;
            }
            let ids0 = mesh.triangles[t as usize];
            let (lo, hi) = triangle_aabb(&c0);
            let q = BAabb::new(Vec3A::from(lo), Vec3A::from(hi));
            bvh.for_each_leaf_overlapping(&q, |first, count| {
                for s in first..first + count {
                    let u = bvh.triangle_of_slot(s);
                    if u == t {
                        continue;
                    }
                    let c1 = bvh.slot_corners(s);
                    let (lo1, hi1) = triangle_aabb(c1);
                    if !(lo1.cmple(hi).all() && hi1.cmpge(lo).all())
                        || collinear(c1[0], c1[1], c1[2])
                    {
                        continue;
                    }
                    if intersect_nondegenerate(&c0, ids0, c1, mesh.triangles[u as usize], false) {
                        out.push([t.min(u), t.max(u)]);
                    }
                }
            });
            out
        })
        .reduce(Vec::new, |mut a, mut b| {
            a.append(&mut b);
            a
        });
    pairs.par_sort_unstable();
    pairs.dedup();
    pairs
}

/// What the pair scan needs of each BVH slot.
#[derive(Clone, Copy)]
struct SlotInfo {
    ids: [u32; 3],
    patch: u32,
    proj: u8,
    orient: i8,
    /// Bit `k` set: corner `k` is a star vertex (`intersect_star`), so no triangle sharing it
    /// intersects this one.
    star: u8,
}

impl SlotInfo {
    /// Whether the two triangles share a star corner (then they do not intersect).
    #[inline(always)]
    fn share_a_star(&self, other: &SlotInfo) -> bool {
        (0..3).any(|k| self.star & (1 << k) != 0 && other.ids.contains(&self.ids[k]))
    }
}

/// The intersection test for two proper triangles of one flat patch, given the patch's
/// projection and each triangle's orientation sign in it (no 3D predicate needed).
fn flat_pair_intersects(
    p: Projection,
    t0: &[Vec3; 3],
    ids0: [u32; 3],
    o0: i8,
    t1: &[Vec3; 3],
    ids1: [u32; 3],
    o1: i8,
) -> bool {
    let k1_of = |k0: usize| (0..3).find(|&k1| ids1[k1] == ids0[k0]);
    let m = [k1_of(0), k1_of(1), k1_of(2)];
    match m.iter().filter(|x| x.is_some()).count() {
        0 => {
            for (a, b, w) in [(t0, t1, o0), (t1, t0, o1)] {
                for k in 0..3 {
                    let (e0, e1) = (a[k], a[(k + 1) % 3]);
                    if b.iter().all(|&c| p.orient2d(e0, e1, c) * w < 0) {
                        return false;
                    }
                }
            }
            true
        }
        1 => {
            let k0 = m.iter().position(|x| x.is_some()).unwrap_or(0);
            let k1 = m[k0].unwrap_or(0);
            let v = t0[k0];
            // Counter-clockwise wedges at v from the known orientations.
            let (a, b) = if o0 > 0 {
                (t0[(k0 + 1) % 3], t0[(k0 + 2) % 3])
            } else {
                (t0[(k0 + 2) % 3], t0[(k0 + 1) % 3])
            };
            let (c, d) = if o1 > 0 {
                (t1[(k1 + 1) % 3], t1[(k1 + 2) % 3])
            } else {
                (t1[(k1 + 2) % 3], t1[(k1 + 1) % 3])
            };
            let inside = |lo: Vec3, hi: Vec3, x: Vec3| {
                p.orient2d(v, lo, x) >= 0 && p.orient2d(v, x, hi) >= 0
            };
            inside(a, b, c) || inside(a, b, d) || inside(c, d, a) || inside(c, d, b)
        }
        2 => {
            // Shared edge t0[k] -> t0[k + 1] (k: the shared corner followed by a shared corner).
            // The third corners are on the same side iff the two triangles, written from that
            // directed edge, have the same orientation: t1 runs the edge the same way (then its
            // own orientation is the side) or the opposite way (then the side is reversed).
            let k = (0..3)
                .find(|&k| m[k].is_some() && m[(k + 1) % 3].is_some())
                .unwrap_or(0);
            let (j, jn) = (m[k].unwrap_or(0), m[(k + 1) % 3].unwrap_or(0));
            let same_direction = jn == (j + 1) % 3;
            o0 == if same_direction { o1 } else { -o1 }
        }
        _ => true,
    }
}

/// The pair scan over BVH leaves: each leaf queries the tree with its box and tests its
/// triangles against those of overlapping leaves at or after it in slot order, so every pair is
/// seen once. Each intersecting pair `[i, j]` (`i < j`, original indices) goes to `hit` on a
/// per-task state (made by `init`, combined by `merge`). Returns the combined state and the
/// number of pairs; stops early once `limit` pairs are found (the count is then at least
/// `limit`, and which pairs were seen depends on the thread timing).
fn scan<S: Send>(
    mesh: &Mesh,
    bvh: &TriangleBvh,
    edges: &EdgeTable,
    limit: usize,
    init: impl Fn() -> S + Sync + Send,
    hit: impl Fn(&mut S, [u32; 2]) + Sync + Send,
    merge: impl Fn(S, S) -> S + Sync + Send,
) -> (S, usize) {
    let slots = bvh.slot_triangles();
    let patch = flat_patches(mesh, edges);
    // Most pairs with overlapping boxes are neighbours; those sharing a star vertex need no test.
    let star = star::star_vertices(mesh);
    // Per-slot data in slot order: vertex ids (u32::MAX marks zero-area triangles, skipped), the
    // flat patch, the patch's projection with the triangle's orientation in it, the star corners.
    let ids: Vec<SlotInfo> = slots
        .par_iter()
        .map(|&t| {
            let p = patch[t as usize];
            if p == NONE {
                return SlotInfo {
                    ids: [u32::MAX; 3],
                    patch: NONE,
                    proj: 0,
                    orient: 0,
                    star: 0,
                };
            }
            let root = mesh.corners(p as usize);
            let proj = projection_of(root[0], root[1], root[2]).unwrap_or(Projection::ALL[0]);
            let c = mesh.corners(t as usize);
            let orient = proj.orient2d(c[0], c[1], c[2]);
            let tri = mesh.triangles[t as usize];
            let star = (0..3).fold(0u8, |m, k| m | (u8::from(star[tri[k] as usize]) << k));
            SlotInfo {
                ids: tri,
                patch: p,
                proj: proj.index(),
                orient,
                star,
            }
        })
        .collect();
    drop(patch);
    drop(star);
    let boxes: Vec<(Vec3, Vec3)> = (0..slots.len() as u32)
        .into_par_iter()
        .map(|s| triangle_aabb(bvh.slot_corners(s)))
        .collect();
    let total = AtomicUsize::new(0);
    let tasks = bvh.self_join_tasks(4 * 64 * rayon::current_num_threads());
    let state = tasks
        .par_iter()
        .fold(&init, |mut state, &(a, b)| {
            let stop = || total.load(Ordering::Relaxed) >= limit;
            bvh.self_join(a, b, stop, |first0, count0, first1, count1| {
                // Hits are added per leaf pair (not per task) so that `stop` sees them soon.
                let mut n = 0;
                for s0 in first0..first0 + count0 {
                    let i0 = ids[s0 as usize];
                    if i0.ids[0] == u32::MAX {
                        continue;
                    }
                    let (lo0, hi0) = boxes[s0 as usize];
                    let start = if first1 == first0 { s0 + 1 } else { first1 };
                    for s1 in start..first1 + count1 {
                        let i1 = ids[s1 as usize];
                        let (lo1, hi1) = boxes[s1 as usize];
                        if i1.ids[0] == u32::MAX
                            || !(lo1.cmple(hi0).all() && hi1.cmpge(lo0).all())
                            || i0.share_a_star(&i1)
                        {
                            continue;
                        }
                        let (c0, c1) = (bvh.slot_corners(s0), bvh.slot_corners(s1));
                        let is_hit = if i0.patch == i1.patch {
                            let proj = Projection::ALL[i0.proj as usize];
                            flat_pair_intersects(proj, c0, i0.ids, i0.orient, c1, i1.ids, i1.orient)
                        } else {
                            intersect_nondegenerate(c0, i0.ids, c1, i1.ids, false)
                        };
                        if is_hit {
                            let (a, b) = (slots[s0 as usize], slots[s1 as usize]);
                            n += 1;
                            hit(&mut state, [a.min(b), a.max(b)]);
                        }
                    }
                }
                if n > 0 {
                    total.fetch_add(n, Ordering::Relaxed);
                }
            });
            state
        })
        .reduce(&init, &merge);
    (state, total.into_inner())
}

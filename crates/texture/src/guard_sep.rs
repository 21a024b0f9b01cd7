//! A premise-free pre-filter for the guard's pair tests: two triangles whose projections onto a
//! coordinate plane are separated by a line cannot intersect (see [`projected_apart`]).
//!
//! In the flagged bands along sharp edges most candidate pairs are two nearby triangles of one
//! face: after displacement both are still nearly parallel to that face's coordinate plane, and
//! their projections there are disjoint (or touch only at the shared corners). Deciding that with
//! a few exact 2D orientations is cheaper than the exact 3D test, and it needs nothing about the
//! rest of the mesh (no patch, no closedness, no grid): it is a separating-plane argument on the
//! pair alone.
//!
//! Most of those pairs share a corner. [`embedded_stars`] settles them per vertex instead of per
//! pair: where the projected triangles around a vertex tile a disk exactly once, no two of them
//! meet beyond their shared corner or edge.

use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;
use solidtex_mesh::predicates::Projection;
use solidtex_mesh::{Mesh, Vec3};

/// Whether the (displaced) triangles `t0`, `t1` with vertex ids `ids0`, `ids1` provably do not
/// intersect in the sense of `solidtex_mesh::intersect::triangles_intersect` (shared corners and
/// a shared edge do not count): `true` only if a line in one coordinate projection separates
/// them, strictly except at their shared corners. `false` means "not proven", never "they meet".
///
/// Why it is sound: each triangle's projection is non-degenerate (exact non-zero orientation), so
/// the projection is injective on it. With no shared corner, a strictly separating line makes the
/// projections disjoint, hence the triangles. With a shared corner `v`, a line through `v` along
/// an edge of one triangle that has the other's two far corners strictly on the opposite side
/// leaves only `π(v)` common to the projections, whose only preimage in each triangle is `v`.
/// With a shared edge `uv`, the far corners strictly on opposite sides of `π(uv)` leave only the
/// segment `π(uv)`, whose preimage in each triangle is the edge itself.
#[inline]
pub(crate) fn projected_apart(
    t0: &[Vec3; 3],
    ids0: [u32; 3],
    t1: &[Vec3; 3],
    ids1: [u32; 3],
) -> bool {
    let p = projection_for(t0, t1);
    // Which corner of t1 (if any) is each corner of t0.
    let mut matched = [usize::MAX; 3];
    let mut shared = 0;
    for (m, id) in matched.iter_mut().zip(ids0) {
        if let Some(k) = ids1.iter().position(|&j| j == id) {
            *m = k;
            shared += 1;
        }
    }
    match shared {
        0 => {
            let w0 = p.orient2d(t0[0], t0[1], t0[2]);
            let w1 = p.orient2d(t1[0], t1[1], t1[2]);
            w0 != 0 && w1 != 0 && (edge_separates(p, t0, w0, t1) || edge_separates(p, t1, w1, t0))
        }
        1 => {
            let k0 = matched.iter().position(|&m| m != usize::MAX).unwrap_or(0);
            let k1 = matched[k0];
            let r0 = rotate(t0, k0);
            let r1 = rotate(t1, k1);
            wedges_apart(p, &r0, &r1)
        }
        2 => {
            // t0 = (u, v, a) after rotation; b is t1's corner that is not shared.
            let a0 = matched.iter().position(|&m| m == usize::MAX).unwrap_or(0);
            let b1 = (0..3).find(|k| !matched.contains(k)).unwrap_or(0);
            let [u, v, a] = rotate(t0, (a0 + 1) % 3);
            // Both non-zero, so both projections are non-degenerate.
            p.orient2d(u, v, a) * p.orient2d(u, v, t1[b1]) < 0
        }
        _ => false,
    }
}

/// The coordinate projection in which both triangles look largest (the axis where the smaller of
/// their two normalised normal components is largest). Only a heuristic: soundness rests on the
/// exact orientations alone.
#[inline]
fn projection_for(t0: &[Vec3; 3], t1: &[Vec3; 3]) -> Projection {
    let normal = |t: &[Vec3; 3]| {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).abs();
        n / (n.x + n.y + n.z).max(f32::MIN_POSITIVE)
    };
    dropping_largest(normal(t0).min(normal(t1)))
}

/// The coordinate projection dropping the largest component of `n` (non-negative components):
/// dropping x keeps (y, z), dropping y keeps (z, x), dropping z keeps (x, y).
#[inline]
fn dropping_largest(n: Vec3) -> Projection {
    if n.x >= n.y && n.x >= n.z {
        Projection { u: 1, v: 2 }
    } else if n.y >= n.z {
        Projection { u: 2, v: 0 }
    } else {
        Projection { u: 0, v: 1 }
    }
}

#[inline(always)]
fn rotate(t: &[Vec3; 3], k: usize) -> [Vec3; 3] {
    [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
}

/// Whether an edge line of `a` (orientation `wa` in `p`) has all of `b` strictly outside `a`.
#[inline]
fn edge_separates(p: Projection, a: &[Vec3; 3], wa: i8, b: &[Vec3; 3]) -> bool {
    (0..3).any(|k| {
        let (e0, e1) = (a[k], a[(k + 1) % 3]);
        b.iter().all(|&c| p.orient2d(e0, e1, c) * wa < 0)
    })
}

/// Shared corner first in both: `x = (v, x1, x2)`, `y = (v, y1, y2)`. Whether their projected
/// wedges at `v` (closed angular sectors under 180°, which contain the projected triangles) share
/// only `v`: two such wedges share a direction iff an edge direction of one lies in the other's
/// closed wedge (a boundary ray of their common cone is a boundary ray of one of them).
#[inline]
fn wedges_apart(p: Projection, x: &[Vec3; 3], y: &[Vec3; 3]) -> bool {
    let v = x[0];
    // Counter-clockwise order; a zero orientation is a degenerate projection: not proven.
    let ccw = |t: &[Vec3; 3]| match p.orient2d(v, t[1], t[2]) {
        0 => None,
        s if s > 0 => Some((t[1], t[2])),
        _ => Some((t[2], t[1])),
    };
    let (Some((a, b)), Some((c, d))) = (ccw(x), ccw(y)) else {
        return false;
    };
    let inside =
        |lo: Vec3, hi: Vec3, q: Vec3| p.orient2d(v, lo, q) >= 0 && p.orient2d(v, q, hi) >= 0;
    !(inside(a, b, c) || inside(a, b, d) || inside(c, d, a) || inside(c, d, b))
}

/// The coordinate projection a vertex's star is checked in: the one dropping the largest
/// component of its displacement direction (any fixed choice per vertex is sound).
#[inline]
fn vertex_projection(n: Vec3) -> Projection {
    dropping_largest(n.abs())
}

/// Per vertex: whether the triangles of `triangles` (indices into `out`, the displaced mesh)
/// around it form an *embedded star* in the coordinate projection chosen by its direction in
/// `directions`: then no two of them intersect beyond their shared corner or edge, and the pair
/// tests may skip every pair sharing that vertex.
///
/// The check, for the corners at `v` (triangle `(v, a, b)`: a wedge from `a` to `b`):
/// 1. every wedge has a non-zero orientation, all of one sign `s` (exact);
/// 2. the wedges form closed cycles: each link vertex is as often a wedge's start as a wedge's
///    end (the residue `Σ h(a) − h(b)` is 0, `h` a 64-bit bijective mix: a cancellation among
///    unmatched ones has probability about 2⁻⁶⁴, as in `guard_cert`'s premise check);
/// 3. exactly one wedge contains the reference direction `+u` (half-open wedges, exact
///    comparisons of coordinates).
///
/// Consecutive wedges of a cycle share an edge, so a cycle of same-sign wedges sweeps the circle
/// a whole number `k ≥ 1` of times and contains `+u` exactly `k` times. A count of 1 over all
/// wedges means one cycle sweeping once: the wedges tile the circle, their interiors are
/// disjoint, and two projected triangles meet only on a common edge ray (their shared edge) or at
/// `π(v)`. Each triangle's projection is non-degenerate, hence injective on it, so in 3D they
/// meet only in their shared edge or corner. A triangle missing from `triangles` breaks its cycle
/// (step 2), unless a whole cycle is missing, which then has no pair to test.
pub(crate) fn embedded_stars(out: &Mesh, directions: &[Vec3], triangles: &[u32]) -> Vec<bool> {
    let n = out.positions.len();
    let residue: Vec<AtomicU64> = (0..n).into_par_iter().map(|_| AtomicU64::new(0)).collect();
    // Per vertex, four 16-bit counters: wedges containing +u, positive, negative, zero wedges.
    let tally: Vec<AtomicU64> = (0..n).into_par_iter().map(|_| AtomicU64::new(0)).collect();
    const CONTAINS: u64 = 1;
    const POSITIVE: u64 = 1 << 16;
    const NEGATIVE: u64 = 1 << 32;
    const ZERO: u64 = 1 << 48;
    triangles.par_iter().with_min_len(1024).for_each(|&t| {
        let [i, j, k] = out.triangles[t as usize];
        for (v, a, b) in [(i, j, k), (j, k, i), (k, i, j)] {
            let p = vertex_projection(directions[v as usize]);
            let [pv, pa, pb] = [v, a, b].map(|x| out.positions[x as usize]);
            // Signs of the coordinates of A = a − v and B = b − v: exact comparisons.
            let cmp =
                |x: Vec3, axis: usize| (x[axis] > pv[axis]) as i8 - (x[axis] < pv[axis]) as i8;
            let (au, av, bv) = (cmp(pa, p.u), cmp(pa, p.v), cmp(pb, p.v));
            // With cross(A, +u) = −A_v and cross(+u, B) = B_v, for wedges under 180°:
            let (sign, contains) = match p.orient2d(pv, pa, pb) {
                // Counter-clockwise wedge [A, B): +u at or after A (same direction), before B.
                1 => (POSITIVE, (av < 0 || (av == 0 && au > 0)) && bv > 0),
                // Clockwise wedge from A to B, i.e. counter-clockwise (B, A]: the half-open side
                // flips with the sweep, so consecutive wedges still count a shared ray once.
                -1 => (NEGATIVE, bv < 0 && (av > 0 || (av == 0 && au > 0))),
                _ => (ZERO, false),
            };
            let add = sign + if contains { CONTAINS } else { 0 };
            tally[v as usize].fetch_add(add, Ordering::Relaxed);
            residue[v as usize].fetch_add(mix(a).wrapping_sub(mix(b)), Ordering::Relaxed);
        }
    });
    residue
        .into_par_iter()
        .zip(tally)
        .map(|(r, t)| {
            let t = t.into_inner();
            let count = |shift: u32| (t >> shift) & 0xFFFF;
            let one_sign = (count(16) == 0) != (count(32) == 0) && count(48) == 0;
            r.into_inner() == 0 && one_sign && count(0) == 1
        })
        .collect()
}

/// splitmix64's finaliser: a bijection on `u64`, so distinct vertex ids never share a value.
#[inline]
fn mix(v: u32) -> u64 {
    let mut z = (v as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use solidtex_mesh::intersect::triangles_intersect;

    /// A seeded xorshift generator of integers below `n` (reproducible random cases).
    pub(crate) fn xorshift(mut x: u32) -> impl FnMut(u32) -> u32 {
        move |n| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x % n
        }
    }

    /// Never "apart" for a pair that intersects, on random pairs from a small integer lattice
    /// (many touching, coplanar and shared-corner configurations), and "apart" for most pairs
    /// that do not (the filter is useful, not just sound).
    #[test]
    fn never_clears_an_intersecting_pair() {
        let mut rnd = xorshift(0x9e37_79b9);
        let (mut apart, mut disjoint, mut meeting) = (0, 0, 0);
        for i in 0..200_000u32 {
            // Corners on a 5³ lattice, some flattened onto z = 0 (coplanar pairs).
            let flat = i % 4 == 0;
            let mut corner = || {
                let z = if flat { 0 } else { rnd(5) };
                Vec3::new(rnd(5) as f32, rnd(5) as f32, z as f32) * 0.25
            };
            let t0 = [corner(), corner(), corner()];
            let mut t1 = [corner(), corner(), corner()];
            let ids0 = [0, 1, 2];
            // Share none, one or two corners (same id, same position).
            let mut ids1 = [3, 4, 5];
            let shared = (i / 4) % 3;
            for k in 0..shared as usize {
                let j = ((i as usize / 12) + k) % 3;
                t1[k] = t0[j];
                ids1[k] = ids0[j];
            }
            let hit = triangles_intersect(t0, ids0, t1, ids1);
            let sep = projected_apart(&t0, ids0, &t1, ids1);
            assert!(
                !(hit && sep),
                "cleared an intersecting pair: {t0:?} {ids0:?} {t1:?} {ids1:?}"
            );
            // Symmetric in the order of the pair.
            assert_eq!(sep, projected_apart(&t1, ids1, &t0, ids0));
            apart += sep as usize;
            disjoint += !hit as usize;
            meeting += hit as usize;
        }
        assert!(meeting > 10_000, "{meeting}");
        assert!(apart > disjoint / 5, "{apart} of {disjoint}");
    }

    /// Nearby triangles of a displaced face (a bumpy graph over z = 0), the pairs the filter is
    /// for: all pairs with a shared corner or edge, and near neighbours, are cleared.
    #[test]
    fn clears_neighbours_on_a_bumpy_face() {
        let h = |x: f32, y: f32| 0.05 * (7.0 * x).sin() * (5.0 * y).cos();
        let p = |i: u32, j: u32| {
            let (x, y) = (i as f32 * 0.1, j as f32 * 0.1);
            Vec3::new(x, y, h(x, y))
        };
        let id = |i: u32, j: u32| i * 16 + j;
        let tri = |i: u32, j: u32, up: bool| {
            let c = if up {
                [(i, j), (i + 1, j), (i + 1, j + 1)]
            } else {
                [(i, j), (i + 1, j + 1), (i, j + 1)]
            };
            (c.map(|(a, b)| p(a, b)), c.map(|(a, b)| id(a, b)))
        };
        let all: Vec<_> = (0..6)
            .flat_map(|i| (0..6).flat_map(move |j| [tri(i, j, true), tri(i, j, false)]))
            .collect();
        for (a, (ta, ia)) in all.iter().enumerate() {
            for (tb, ib) in &all[a + 1..] {
                assert!(!triangles_intersect(*ta, *ia, *tb, *ib));
                assert!(projected_apart(ta, *ia, tb, *ib), "{ia:?} {ib:?}");
            }
        }
    }

    /// Random fans around vertex 0 (link vertices at random angles and heights; in order, in
    /// random order, sweeping twice, with a triangle dropped, duplicated or flipped): whenever
    /// the star is reported embedded, no two of its triangles intersect (exact test), and the
    /// ordered fans are mostly reported embedded.
    #[test]
    fn embedded_stars_have_no_intersecting_pair() {
        let mut rnd = xorshift(0x2545_f491);
        let (mut embedded, mut ordered, mut intersecting) = (0, 0, 0);
        for case in 0..8_000u32 {
            let k = 3 + rnd(6) as usize;
            let kind = case % 6;
            // Angles: increasing once around (0, 1), twice around (2), random (3), ordered with a
            // defect (4: drop, 5: duplicate or flip).
            let sweeps = if kind == 2 { 2.0 } else { 1.0 };
            let mut angles: Vec<f32> = (0..k)
                .map(|i| {
                    let jitter = rnd(1000) as f32 / 1000.0 - 0.5;
                    (i as f32 + 0.45 * jitter) / k as f32 * sweeps * std::f32::consts::TAU
                })
                .collect();
            if kind == 3 {
                angles
                    .iter_mut()
                    .for_each(|a| *a = rnd(6283) as f32 / 1000.0);
            }
            let mut positions = vec![Vec3::ZERO];
            for a in &angles {
                let r = 0.5 + rnd(100) as f32 / 100.0;
                let z = (rnd(200) as f32 - 100.0) / 100.0;
                positions.push(Vec3::new(r * a.cos(), r * a.sin(), z));
            }
            let mut triangles: Vec<[u32; 3]> = (0..k as u32)
                .map(|i| [0, 1 + i, 1 + (i + 1) % k as u32])
                .collect();
            match kind {
                4 => {
                    triangles.remove(rnd(k as u32) as usize);
                }
                5 if rnd(2) == 0 => triangles.push(triangles[rnd(k as u32) as usize]),
                5 => {
                    let t = &mut triangles[rnd(k as u32) as usize];
                    t.swap(1, 2);
                }
                _ => {}
            }
            let n = positions.len();
            let mut directions = vec![Vec3::Z; n];
            if case % 7 == 0 {
                directions[0] = Vec3::new(0.3, -0.2, 0.9);
            }
            let mesh = Mesh::new(positions, triangles);
            let all: Vec<u32> = (0..mesh.triangles.len() as u32).collect();
            let star = embedded_stars(&mesh, &directions, &all)[0];
            let mut any = false;
            for i in 0..mesh.triangles.len() {
                for j in i + 1..mesh.triangles.len() {
                    let (ci, cj) = (mesh.corners(i), mesh.corners(j));
                    any |= triangles_intersect(ci, mesh.triangles[i], cj, mesh.triangles[j]);
                }
            }
            assert!(
                !(star && any),
                "case {case}: {:?} {:?}",
                mesh.positions,
                mesh.triangles
            );
            intersecting += any as usize;
            embedded += star as usize;
            ordered += (kind < 2) as usize;
        }
        assert!(intersecting > 400, "{intersecting}");
        assert!(embedded > ordered / 2, "{embedded} of {ordered}");
    }
}

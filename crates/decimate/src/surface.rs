//! A triangle surface for local distance queries: greedy walks over edge neighbours.
//!
//! The collapse checks locate points on the input by walking from a nearby triangle instead of
//! searching a BVH from its root, and the final measure seeds its searches the same way. Each
//! triangle's corners and edge twins are stored together in one cache line rather than behind
//! an index triple and in a twin array, because every step of a walk or march reads both for
//! the triangle it is on (and little else): one miss per triangle instead of two or three on a
//! large mesh. The distances are computed relative to a corner in `f32` lanes.

use glam::{DVec3, Vec3A};
use rayon::prelude::*;
use solidtex_mesh::Mesh;

use crate::geom::point_triangle_dist2_rel;
use crate::prefetch::prefetch;
use crate::table::{NONE, next, prev};

/// Greedy walks give up after this many steps.
pub(crate) const MAX_WALK: usize = 512;
/// A march across the input under one segment gives up after this many triangles.
const MAX_MARCH: usize = 256;
/// How far below the true distance the `f32` kernels ([`Surface::dist2`] and the march's edge
/// distances) may fall, in units of `f32::EPSILON · (S + d)`, `S` the triangle's largest edge
/// and `d` the distance. The stored edges `b − a`, `c − a` and the query relative to `a` are
/// each rounded once (under `0.87·ε` of their length), the nearest point's arithmetic adds a
/// few roundings of terms below `S + d`: about 6 in all; the randomised test
/// `kernels_stay_within_their_error_bound` (slivers and corners 60 mm from the origin included)
/// sees at most 1.1.
pub(crate) const KERNEL_ERROR: f64 = 8.0;

/// Corners and edge twins of a triangle mesh.
pub(crate) struct Surface {
    tri: Vec<Tri>,
}

/// One triangle of a [`Surface`], in one cache line.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Tri {
    /// Its first corner and the edges from it to the other two.
    corners: [Vec3A; 3],
    /// Twin half-edge of each of its half-edges `3·t + k` (from corner `k` to `k + 1`), `NONE`
    /// on boundary and non-manifold edges.
    opp: [u32; 3],
}

impl Surface {
    /// The surface of `mesh` with the twins `opp` of its corner table.
    pub(crate) fn new(mesh: &Mesh, opp: &[u32]) -> Surface {
        let mut s = Surface::empty();
        s.rebuild(mesh, opp);
        s
    }

    /// A surface of no triangles (a placeholder that allocates nothing).
    pub(crate) fn empty() -> Surface {
        Surface { tri: Vec::new() }
    }

    /// Makes this the surface of `mesh` with the twins `opp`, in the memory it already has
    /// where that is large enough: a chunk's surface reuses the previous chunk's pages on the
    /// same thread instead of faulting in fresh ones (docs/decimate.md, session 18).
    pub(crate) fn rebuild(&mut self, mesh: &Mesh, opp: &[u32]) {
        debug_assert_eq!(opp.len(), 3 * mesh.triangles.len());
        self.tri.clear();
        self.tri
            .par_extend((0..mesh.triangles.len()).into_par_iter().map(|t| {
                let [a, b, c] = mesh.corners(t).map(Vec3A::from);
                Tri {
                    corners: [a, b - a, c - a],
                    opp: [opp[3 * t], opp[3 * t + 1], opp[3 * t + 2]],
                }
            }));
    }

    /// The largest edge length of its triangles (0 without any): with [`KERNEL_ERROR`], what
    /// bounds the kernels' rounding anywhere on the surface.
    pub(crate) fn max_edge(&self) -> f64 {
        self.tri
            .par_iter()
            .with_min_len(4096)
            .map(|t| {
                let [_, ab, ac] = t.corners;
                ab.length_squared()
                    .max(ac.length_squared())
                    .max((ac - ab).length_squared())
            })
            .reduce(|| 0.0, f32::max)
            .sqrt() as f64
    }

    /// The edge neighbours of triangle `t` (`NONE` where an edge has no twin).
    pub(crate) fn neighbours(&self, t: u32) -> [u32; 3] {
        self.tri[t as usize]
            .opp
            .map(|o| if o == NONE { NONE } else { o / 3 })
    }

    /// Twin of half-edge `h` (`NONE` if it has none).
    #[inline]
    fn opp(&self, h: u32) -> u32 {
        self.tri[(h / 3) as usize].opp[(h % 3) as usize]
    }

    /// Squared distance from `s` to triangle `t` (see [`point_triangle_dist2_rel`]).
    #[inline]
    pub(crate) fn dist2(&self, t: u32, s: DVec3) -> f64 {
        let [a, ab, ac] = self.tri[t as usize].corners;
        let ap = (s - a.as_dvec3()).as_vec3a();
        point_triangle_dist2_rel(ap, ab, ac) as f64
    }

    /// Greedy walk from `t` towards `s`, stopping at the first triangle within `sqrt(tol2)` of
    /// `s`: an upper bound of the distance from `s` to the surface. Steps go to the nearest edge
    /// neighbour, or, where the nearest point is a shared vertex and every edge neighbour ties,
    /// to the nearest triangle around the triangle's corners. `None` if the walk gets stuck.
    pub(crate) fn walk(&self, t: u32, s: DVec3, tol2: f64) -> Option<(u32, f64)> {
        self.walk_from(t, self.dist2(t, s), s, tol2)
    }

    /// [`Surface::walk`] with the squared distance `d2` from `s` to the start triangle known.
    pub(crate) fn walk_from(
        &self,
        mut t: u32,
        mut d2: f64,
        s: DVec3,
        tol2: f64,
    ) -> Option<(u32, f64)> {
        // The triangle the walk came from is farther than the current one: never a step.
        let mut from = NONE;
        for _ in 0..MAX_WALK {
            if d2 <= tol2 {
                return Some((t, d2));
            }
            let mut best = (NONE, d2);
            for k in 0..3 {
                let o = self.tri[t as usize].opp[k];
                if o != NONE && o / 3 != from {
                    let dn = self.dist2(o / 3, s);
                    if dn <= tol2 {
                        return Some((o / 3, dn));
                    }
                    if dn < best.1 {
                        best = (o / 3, dn);
                    }
                }
            }
            if best.0 == NONE {
                for k in 0..3 {
                    self.fan_best(3 * t + k, s, &mut best);
                }
            }
            if best.0 == NONE {
                return None;
            }
            from = t;
            (t, d2) = best;
        }
        None
    }

    /// [`Surface::march_noting`] without the noted triangle (for tests).
    #[cfg(test)]
    pub(crate) fn march(&self, t: u32, d2a: f64, a: DVec3, b: DVec3, tol2: f64) -> Option<f64> {
        self.march_noting(t, d2a, a, b, tol2, 0.0).map(|(d2, _)| d2)
    }

    /// Certifies the whole segment from `a` to `b` by marching across the triangles under it,
    /// starting on `t` (near `a`): returns the largest squared distance of the certificate and
    /// the triangle under the point at parameter `at` (`a + (b − a)·at`, `at` in `[0, 1]`; a
    /// start for walks to points near it), or `None` if it exceeds `tol2` or the march cannot
    /// go on (a boundary, too many steps). A degenerate triangle (no plane to project onto)
    /// ends the march: it covers the rest of the segment, by the same convexity.
    ///
    /// The segment is cut where its projection onto the current triangle's plane leaves the
    /// triangle; the piece before the cut is covered by that triangle. The distance to one
    /// triangle is convex along a segment, so on the piece it is at most the larger of its
    /// values at the piece's ends, and each must be within `tol2`. At a cut both the piece
    /// before and the piece after are bounded by the distance to the edge crossed there, which
    /// belongs to both triangles (and is where the nearer one's nearest point is, up to
    /// rounding). Where the cuts fall only decides how tight the bound is, never whether it
    /// holds. `d2a` is the squared distance from `a` to `t`.
    pub(crate) fn march_noting(
        &self,
        mut t: u32,
        d2a: f64,
        a: DVec3,
        b: DVec3,
        tol2: f64,
        at: f64,
    ) -> Option<(f64, u32)> {
        let mut worst = d2a;
        if worst > tol2 {
            return None;
        }
        let dir = b - a;
        let dir32 = dir.as_vec3a();
        let mut s = 0.0f64;
        let mut noted = None;
        // Local index of the edge the march came in by (never the way out).
        let mut entry = 3usize;
        for _ in 0..MAX_MARCH {
            let Tri {
                corners: [c0, ab, ac],
                opp,
            } = self.tri[t as usize];
            // The next triangle is behind one of the two edges the march did not come in by:
            // both are asked for now, so the wait for the one taken overlaps this step's exit
            // test (the load of the next triangle held about half of the march's time).
            for (k, &o) in opp.iter().enumerate() {
                if k != entry && o != NONE {
                    prefetch(&self.tri, (o / 3) as usize);
                }
            }
            let q = (a - c0.as_dvec3()).as_vec3a();
            let (cut, k) = exit_parameter(ab, ac, q, dir32, entry);
            let cut = (cut as f64).max(s);
            if k == 3 || cut >= 1.0 {
                let d2 = self.dist2(t, b);
                return (d2 <= tol2).then_some((worst.max(d2), noted.unwrap_or(t)));
            }
            if noted.is_none() && cut >= at {
                noted = Some(t);
            }
            let o = opp[k];
            if o == NONE {
                return None;
            }
            // The cut point in `f64`, then relative to the corner: its rounding scales with the
            // triangle, not with the segment (`q + dir·cut` in `f32` strays off the segment by
            // ~1e-7 of its length, which a long segment would make a gap in the certificate).
            let x = a + dir * cut;
            let d2 = edge_dist2(ab, ac, k, (x - c0.as_dvec3()).as_vec3a()) as f64;
            if d2 > tol2 {
                return None;
            }
            worst = worst.max(d2);
            (t, s, entry) = (o / 3, cut, (o % 3) as usize);
        }
        None
    }

    /// Greedy descent from `t` over edge neighbours to a locally nearest triangle to `s`, with
    /// its squared distance (an upper bound of the squared distance to the surface).
    pub(crate) fn descend(&self, t: u32, s: DVec3) -> (u32, f64) {
        // Stopping within 0 never stops early: no neighbour is nearer than a distance of 0.
        self.locate(t, s, 0.0, f64::INFINITY)
    }

    /// Greedy descent from `t` towards `s` over edge neighbours, stopping early at the first
    /// triangle within `sqrt(stop2)` of `s`. Where no edge neighbour is nearer and the distance
    /// is still above `sqrt(far2)`, the descent goes on around the corners, so a long walk
    /// across a flat region does not stop beside a vertex (nearer local minima are left as
    /// they are: they are almost always the nearest triangle, and the fans cost a dozen
    /// distances). The distance returned is the distance to one triangle: an upper bound.
    pub(crate) fn locate(&self, mut t: u32, s: DVec3, stop2: f64, far2: f64) -> (u32, f64) {
        let mut d2 = self.dist2(t, s);
        // The triangle the descent came from is farther than the current one: never a step.
        let mut from = NONE;
        for _ in 0..MAX_WALK {
            if d2 <= stop2 {
                break;
            }
            let mut best = (NONE, d2);
            for k in 0..3 {
                let o = self.tri[t as usize].opp[k];
                if o != NONE && o / 3 != from {
                    let dn = self.dist2(o / 3, s);
                    if dn <= stop2 {
                        return (o / 3, dn);
                    }
                    if dn < best.1 {
                        best = (o / 3, dn);
                    }
                }
            }
            if best.0 == NONE && d2 > far2 {
                for k in 0..3 {
                    self.fan_best(3 * t + k, s, &mut best);
                }
            }
            if best.0 == NONE {
                break;
            }
            from = t;
            (t, d2) = best;
        }
        (t, d2)
    }

    /// Improves `best` with the triangles around the vertex of corner `c`.
    fn fan_best(&self, c: u32, s: DVec3, best: &mut (u32, f64)) {
        let mut consider = |h: u32| {
            let d = self.dist2(h / 3, s);
            if d < best.1 {
                *best = (h / 3, d);
            }
        };
        let mut h = c;
        for _ in 0..64 {
            let o = self.opp(prev(h));
            if o == NONE || o == c {
                break;
            }
            h = o;
            consider(h);
        }
        let mut h = c;
        for _ in 0..64 {
            let o = self.opp(h);
            if o == NONE || next(o) == c {
                break;
            }
            h = next(o);
            consider(h);
        }
    }

    /// The half-edges `h` that stand for their undirected edge: boundary ones and the lower of
    /// each twin pair.
    pub(crate) fn is_edge_representative(&self, h: u32) -> bool {
        let o = self.opp(h);
        o == NONE || h < o
    }
}

/// Squared distance from `q` (relative to a triangle's first corner) to the triangle's edge `k`
/// (from corner `k` to `k + 1`; corners `0`, `ab`, `ac`).
#[inline]
fn edge_dist2(ab: Vec3A, ac: Vec3A, k: usize, q: Vec3A) -> f32 {
    let (e0, e1) = match k {
        0 => (Vec3A::ZERO, ab),
        1 => (ab, ac),
        _ => (ac, Vec3A::ZERO),
    };
    let d = e1 - e0;
    let dd = d.dot(d);
    let s = if dd > 0.0 {
        ((q - e0).dot(d) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (q - e0 - d * s).length_squared()
}

/// Where the segment `q + s·d` (relative to a triangle's first corner; `s ∈ [0, 1]` over the
/// whole segment) leaves the triangle with edges `ab`, `ac`, projected onto its plane: the
/// smallest `s` at which a barycentric coordinate falls to zero, and the local index of the edge
/// crossed there (`k` runs from corner `k` to `k + 1`). Edge `skip` is never the way out. Index
/// 3 when the projection never leaves (the direction is along the normal) or the triangle is
/// degenerate (then `s` is infinite, and the caller's end test decides).
#[inline]
fn exit_parameter(ab: Vec3A, ac: Vec3A, q: Vec3A, d: Vec3A, skip: usize) -> (f32, usize) {
    let n = ab.cross(ac);
    let nn = n.dot(n);
    // Degenerate (or NaN): no plane to project onto.
    if nn.is_nan() || nn <= 0.0 {
        return (f32::INFINITY, 3);
    }
    // Coordinates along ab and ac of the projection: u = ((q × ac)·n)/|n|² = (q·(ac × n))/|n|²,
    // v = ((ab × q)·n)/|n|² = (q·(n × ab))/|n|²: two cross products shared by q and d.
    let (gu, gv) = (ac.cross(n), n.cross(ab));
    let (u0, v0) = (q.dot(gu), q.dot(gv));
    let (du, dv) = (d.dot(gu), d.dot(gv));
    let mut best = (f32::INFINITY, 3);
    // Edge 0 (corner 0 → 1) is v = 0, edge 1 is u + v = 1, edge 2 is u = 0.
    let lanes = [(v0, dv), (nn - u0 - v0, -(du + dv)), (u0, du)];
    for (k, (c0, dc)) in lanes.into_iter().enumerate() {
        if k != skip && dc < 0.0 {
            let s = -c0 / dc;
            if s < best.0 {
                best = (s, k);
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::Table;

    /// The one-line records hold each triangle's corners and the table's twin of each of its
    /// half-edges, boundary edges included (an open plate).
    #[test]
    fn records_hold_the_corners_and_the_twins() {
        let m = solidtex_mesh::primitives::grid_plate(3.0, 7);
        let table = Table::build(&m);
        let s = Surface::new(&m, &table.opp);
        assert!(table.opp.contains(&NONE) && table.opp.iter().any(|&o| o != NONE));
        for h in 0..table.opp.len() as u32 {
            assert_eq!(s.opp(h), table.opp[h as usize], "half-edge {h}");
        }
        for t in 0..m.triangles.len() {
            let [a, b, c] = m.corners(t).map(Vec3A::from);
            assert_eq!(s.tri[t].corners, [a, b - a, c - a], "triangle {t}");
        }
        assert_eq!(std::mem::size_of::<Tri>(), 64);
    }
    use solidtex_mesh::primitives::uv_sphere;

    /// Walks and descents never under-estimate (every distance they return is the distance to
    /// one triangle), and on a sphere a descent seeded near the point (as the measure seeds
    /// them) ends at the nearest triangle for almost every point. From far away a greedy descent
    /// often stops early beside a vertex (16 of these 40 from the pole reach the nearest), above
    /// the truth, never below.
    #[test]
    fn descent_is_an_upper_bound_and_mostly_exact() {
        let m = uv_sphere(glam::Vec3::ZERO, 2.0, 48, 24);
        let s = Surface::new(&m, &Table::build(&m).opp);
        let brute = |p: DVec3| {
            (0..m.triangles.len() as u32)
                .map(|t| (s.dist2(t, p), t))
                .fold((f64::INFINITY, NONE), |a, b| if b.0 < a.0 { b } else { a })
        };
        let mut exact_hits = 0;
        for i in 0..40 {
            let a = i as f64 * 0.7;
            let p = DVec3::new(a.cos() * 2.05, a.sin() * 2.05, (a * 0.3).sin());
            let (exact, _) = brute(p);
            // Seed: the nearest triangle to a point 0.1 mm away.
            let (_, seed) = brute(p + DVec3::new(0.1 * a.sin(), -0.1 * a.cos(), 0.0));
            let (_, far) = s.descend(0, p);
            assert!(far >= exact, "{p}: descent {far} < nearest {exact}");
            let (_, d2) = s.descend(seed, p);
            assert!(d2 >= exact, "{p}: descent {d2} < nearest {exact}");
            if d2 <= exact + 1e-12 {
                exact_hits += 1;
            }
            // Every point is within 0.3 mm of the sphere: the walk stops at the first triangle
            // that near.
            let (_, w2) = s.walk(0, p, 0.09).expect("walk");
            assert!(
                w2 >= exact && w2 <= 0.09,
                "{p}: walk {w2} vs nearest {exact}"
            );
            assert!(
                s.walk(0, p, exact * 0.99).is_none(),
                "{p}: walk below the distance"
            );
        }
        assert!(
            exact_hits >= 36,
            "only {exact_hits} of 40 descents reached the nearest"
        );
    }

    /// The march's bound is never below the largest distance along the segment (checked by a
    /// brute-force scan of 400 points per segment), on a sphere it is close to it (it succeeds
    /// within 1.25 × the true largest distance for almost all segments), and it refuses a
    /// segment that leaves the surface. Segments run across a sphere and across the sharp edges
    /// of a box.
    #[test]
    fn march_bounds_the_whole_segment() {
        use solidtex_mesh::primitives::box_mesh;
        let meshes = [
            uv_sphere(glam::Vec3::ZERO, 2.0, 48, 24),
            box_mesh(glam::Vec3::splat(-1.5), glam::Vec3::splat(1.5), 12),
        ];
        for (smooth, m) in [true, false].into_iter().zip(&meshes) {
            let s = Surface::new(m, &Table::build(m).opp);
            let nearest = |p: DVec3| {
                (0..m.triangles.len() as u32)
                    .map(|t| (s.dist2(t, p), t))
                    .fold((f64::INFINITY, NONE), |a, b| if b.0 < a.0 { b } else { a })
            };
            let (mut tight, mut total) = (0, 0);
            for i in 0..60 {
                let x = i as f64 * 0.37;
                // Two points near the surface about 0.2–0.9 mm apart, slightly off it.
                let dir = DVec3::new(x.cos(), x.sin(), (1.7 * x).sin()).normalize();
                let side = dir.cross(DVec3::new(0.3, -0.5, 0.8)).normalize();
                let a0 = dir * 1.95;
                let b0 = (dir + side * (0.1 + 0.35 * (x * 2.3).sin().abs())).normalize() * 2.0;
                let (a, b) = (
                    nearest_point(m, a0, 0.01 * x.sin()),
                    nearest_point(m, b0, -0.015),
                );
                let worst = (0..=400)
                    .map(|j| nearest(a + (b - a) * (j as f64 / 400.0)).0)
                    .fold(0.0, f64::max);
                let start = nearest(a).1;
                total += 1;
                if let Some(bound) = s.march(start, s.dist2(start, a), a, b, 1.0) {
                    assert!(
                        bound >= worst * (1.0 - 1e-5) - 1e-12,
                        "{a} → {b}: {bound} < {worst}"
                    );
                }
                if s.march(start, s.dist2(start, a), a, b, worst * 1.5625 + 1e-10)
                    .is_some()
                {
                    tight += 1;
                }
            }
            // Under a convex crease (a chord across the box's edge runs inside it) the projection
            // never leaves the first face and the bound is loose: the collapse check then falls
            // back to samples along the edge.
            if smooth {
                assert!(
                    tight >= total * 9 / 10,
                    "only {tight} of {total} certified at 1.25×"
                );
            }
            // A segment ending 0.5 mm off the surface is refused at a budget of 0.1 mm.
            let a = nearest_point(m, DVec3::new(0.0, 0.0, 2.0), 0.0);
            assert!(
                s.march(nearest(a).1, nearest(a).0, a, a * 1.3, 0.01)
                    .is_none()
            );
        }
    }

    /// The point of `m` nearest to `p`, moved `off` mm along the normal of its triangle.
    fn nearest_point(m: &Mesh, p: DVec3, off: f64) -> DVec3 {
        let mut best = (f64::INFINITY, DVec3::ZERO);
        for t in 0..m.triangles.len() {
            let [a, b, c] = m.corners(t).map(|v| v.as_dvec3());
            let q = closest_on_triangle(p, a, b, c);
            let d = q.distance_squared(p);
            if d < best.0 {
                best = (d, q + (b - a).cross(c - a).normalize() * off);
            }
        }
        best.1
    }

    /// Closest point of a triangle by dense barycentric search refined in the plane (tests only).
    fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
        let n = (b - a).cross(c - a);
        let q = p - n * ((p - a).dot(n) / n.length_squared());
        let inside = [(a, b), (b, c), (c, a)]
            .iter()
            .all(|&(x, y)| (y - x).cross(q - x).dot(n) >= 0.0);
        if inside {
            return q;
        }
        [(a, b), (b, c), (c, a)]
            .iter()
            .map(|&(x, y)| {
                let t = ((p - x).dot(y - x) / (y - x).length_squared()).clamp(0.0, 1.0);
                x + (y - x) * t
            })
            .min_by(|u, v| u.distance_squared(p).total_cmp(&v.distance_squared(p)))
            .unwrap()
    }

    /// The `f32` kernels fall below the exact `f64` distance to the triangle by less than
    /// `KERNEL_ERROR · ε · (S + d)`: random triangles of 0.01–40 mm, a third of them slivers
    /// (the third corner 1e-4 of the size off the first edge), 0–60 mm from the origin, points
    /// around them. The worst seen is about 1.1 (a factor of 1 fails the test).
    #[test]
    fn kernels_stay_within_their_error_bound() {
        use solidtex_mesh::triangle::closest_point_on_triangle;
        let mut seed = 987_654_321u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let eps = f32::EPSILON as f64;
        let mut worst = 0.0f64;
        for i in 0..100_000 {
            let size = [0.01, 0.1, 1.0, 10.0, 40.0][i % 5];
            let off = [0.0, 1.0, 20.0, 60.0][(i / 5) % 4];
            let mut v = || DVec3::new(rnd(), rnd(), rnd());
            let o = v() * 2.0 * off;
            let (a, b) = (o, o + v() * size);
            let (a, b) = (a.as_vec3().as_dvec3(), b.as_vec3().as_dvec3());
            let c = if i % 3 == 0 {
                let aspect = [1e-4, 1e-5][(i / 3) % 2];
                a + (b - a) * (v().x + 0.5) + v() * size * aspect
            } else {
                o + v() * size
            };
            let c = c.as_vec3().as_dvec3();
            // Every fourth query lies just off the triangle's plane (1e-7 to 1e-3 of its size
            // above a point of it), where the nearest point is inside and its distance is all
            // rounding: the regime a review found the random queries sampled little.
            let p = if i % 4 == 1 {
                let (u, w) = (v().x + 0.5, v().y + 0.5);
                let (u, w) = if u + w > 1.0 {
                    (1.0 - u, 1.0 - w)
                } else {
                    (u, w)
                };
                let n = (b - a).cross(c - a).normalize_or_zero();
                let above = size * 10f64.powi(-3 - (i / 4 % 5) as i32);
                a + (b - a) * u + (c - a) * w + n * above
            } else {
                a + v() * size * 1.5 + v() * 0.02
            };
            // The surface's record of the triangle, as `Surface::rebuild` stores it.
            let [a3, b3, c3] = [a, b, c].map(|x| Vec3A::from(x.as_vec3()));
            let (ab, ac) = (b3 - a3, c3 - a3);
            let q = (p - a3.as_dvec3()).as_vec3a();
            let s = ab.length().max(ac.length()).max((ac - ab).length()) as f64;
            let exact = (closest_point_on_triangle(p, a, b, c).0 - p).length();
            let kernel = (point_triangle_dist2_rel(q, ab, ac) as f64).sqrt();
            worst = worst.max((exact - kernel) / (eps * (s + exact)));
            for (k, (x, y)) in [(a, b), (b, c), (c, a)].into_iter().enumerate() {
                let d = y - x;
                let t = ((p - x).dot(d) / d.length_squared()).clamp(0.0, 1.0);
                let exact = (p - (x + d * t)).length();
                let kernel = (edge_dist2(ab, ac, k, q) as f64).sqrt();
                worst = worst.max((exact - kernel) / (eps * (s + exact)));
            }
        }
        assert!(
            worst < KERNEL_ERROR,
            "a kernel fell {worst} ε·(S + d) short"
        );
        assert!(
            worst > 0.5,
            "the rounding was never seen ({worst}): the test tests nothing"
        );
    }

    /// `max_edge` is the longest edge of the surface's triangles.
    #[test]
    fn max_edge_is_the_longest_edge() {
        let m = uv_sphere(glam::Vec3::ZERO, 2.0, 12, 6);
        let s = Surface::new(&m, &Table::build(&m).opp);
        let longest = (0..m.triangles.len())
            .flat_map(|t| {
                let [a, b, c] = m.corners(t);
                [a.distance(b), b.distance(c), c.distance(a)]
            })
            .fold(0.0f32, f32::max) as f64;
        assert!(
            (s.max_edge() - longest).abs() <= 1e-6 * longest,
            "{} vs {longest}",
            s.max_edge()
        );
        assert_eq!(Surface::empty().max_edge(), 0.0);
    }
}

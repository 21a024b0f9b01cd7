//! A triangle surface for local distance queries: greedy walks over edge neighbours.
//!
//! The collapse checks locate points on the input by walking from a nearby triangle instead of
//! searching a BVH from its root, and the final measure seeds its searches the same way. Each
//! triangle's corners are stored together (36 bytes, one cache line at most two) rather than
//! behind an index triple, because the walks read many triangles and little else; the
//! distances are computed relative to a corner in `f32` lanes.

use glam::{DVec3, Vec3A};
use rayon::prelude::*;
use solidtex_mesh::Mesh;

use crate::geom::point_triangle_dist2_rel;
use crate::table::{NONE, next, prev};

/// Greedy walks give up after this many steps.
pub(crate) const MAX_WALK: usize = 512;

/// Corners and edge twins of a triangle mesh.
pub(crate) struct Surface {
    /// Per triangle: its first corner and the edges from it to the other two.
    corners: Vec<[Vec3A; 3]>,
    /// Twin half-edge of each half-edge `3·t + k` (from corner `k` to `k + 1`), `NONE` on
    /// boundary and non-manifold edges.
    opp: Vec<u32>,
}

impl Surface {
    /// The surface of `mesh` with the twins `opp` of its corner table.
    pub(crate) fn new(mesh: &Mesh, opp: Vec<u32>) -> Surface {
        debug_assert_eq!(opp.len(), 3 * mesh.triangles.len());
        let corners = (0..mesh.triangles.len())
            .into_par_iter()
            .map(|t| {
                let [a, b, c] = mesh.corners(t).map(Vec3A::from);
                [a, b - a, c - a]
            })
            .collect();
        Surface { corners, opp }
    }

    /// Squared distance from `s` to triangle `t` (see [`point_triangle_dist2_rel`]).
    #[inline]
    pub(crate) fn dist2(&self, t: u32, s: DVec3) -> f64 {
        let [a, ab, ac] = self.corners[t as usize];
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
                let o = self.opp[3 * t as usize + k];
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
        for _ in 0..MAX_WALK {
            if d2 <= stop2 {
                break;
            }
            let mut best = (NONE, d2);
            for k in 0..3 {
                let o = self.opp[3 * t as usize + k];
                if o != NONE {
                    let dn = self.dist2(o / 3, s);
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
            let o = self.opp[prev(h) as usize];
            if o == NONE || o == c {
                break;
            }
            h = o;
            consider(h);
        }
        let mut h = c;
        for _ in 0..64 {
            let o = self.opp[h as usize];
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
        let o = self.opp[h as usize];
        o == NONE || h < o
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::Table;
    use solidtex_mesh::primitives::uv_sphere;

    /// Walks and descents never under-estimate (every distance they return is the distance to
    /// one triangle), and on a sphere a descent seeded near the point (as the measure seeds
    /// them) ends at the nearest triangle for almost every point. From far away a greedy descent
    /// often stops early beside a vertex (16 of these 40 from the pole reach the nearest), above
    /// the truth, never below.
    #[test]
    fn descent_is_an_upper_bound_and_mostly_exact() {
        let m = uv_sphere(glam::Vec3::ZERO, 2.0, 48, 24);
        let s = Surface::new(&m, Table::build(&m).opp);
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
}

//! Vertices whose triangles cannot intersect each other: the pair scan's shortcut for pairs
//! that share a vertex.
//!
//! On a clean mesh most pairs whose boxes overlap are neighbours sharing a vertex (about nine
//! pairs per vertex share only it, six an edge), and those are the pair scan's dearest exact
//! tests (up to ten orientation predicates for a shared vertex). A *star* vertex settles all of
//! them at once, with a few 2D predicates per vertex:
//!
//! `v` is a star when its triangles (every triangle with `v` as a corner) form one closed,
//! consistently wound fan `(v, w₀, w₁), (v, w₁, w₂), …, (v, wₙ₋₁, w₀)`, all with the same exact,
//! non-zero orientation in one coordinate projection, and the projected fan winds once around
//! `v`. Then the projected wedges at `v` have disjoint interiors and distinct boundary rays (each
//! direction is swept once), and projecting is a bijection on each triangle's plane (non-zero
//! projected area). So two of its triangles `T`, `U` meet, in 3D, only at points whose
//! projection is on both wedges: `v` itself, or, for consecutive triangles, the ray to their
//! common `wᵢ`, where the points of `T` and of `U` are their common edge `v wᵢ`. Sharing `v`
//! (or that edge) is not an intersection ([`crate::intersect`]'s rules), so no pair of
//! triangles with a star corner in common intersects, and the scan skips them without a test.
//! Duplicate triangles, folds onto a neighbour, a fan that winds twice, a zero-area triangle or
//! a non-manifold vertex all fail the test (the chain or an orientation breaks), and their
//! pairs are tested as before.
//!
//! Every decision is an exact orientation sign (a floating-point filter, then
//! [`Projection::orient2d`] where it cannot tell), so the shortcut changes no answer of the
//! scan (tests: the pairs against the brute force on fans that fail each condition and on
//! random fans). On the decimated 0.1 mm bench cube it halves the scan's exact work
//! (docs/decimate.md, session 17).

use rayon::prelude::*;

use crate::Mesh;
use crate::adjacency::vertex_triangles;
use crate::predicates::Projection;

/// Most triangles around one vertex that the test looks at; a vertex with more is no star (its
/// pairs are tested).
const MAX_FAN: usize = 32;

/// Whether each vertex of `mesh` is a star (see the module docs).
pub(crate) fn star_vertices(mesh: &Mesh) -> Vec<bool> {
    let nv = mesh.positions.len();
    let (start, around) = vertex_triangles(nv, &mesh.triangles);
    (0..nv)
        .into_par_iter()
        .with_min_len(1024)
        .map(|v| {
            let fan = &around[start[v] as usize..start[v + 1] as usize];
            is_star(mesh, v as u32, fan)
        })
        .collect()
}

/// The test of the module docs for vertex `v` with the triangles `fan` that use it.
fn is_star(mesh: &Mesh, v: u32, fan: &[u32]) -> bool {
    let n = fan.len();
    if !(3..=MAX_FAN).contains(&n) {
        return false;
    }
    // Each triangle as (v, a, b) in its own winding; a repeated corner is no part of a fan.
    let mut ab = [[0u32; 2]; MAX_FAN];
    for (slot, &t) in ab.iter_mut().zip(fan) {
        let tri = mesh.triangles[t as usize];
        let Some(k) = tri.iter().position(|&x| x == v) else {
            return false;
        };
        let (a, b) = (tri[(k + 1) % 3], tri[(k + 2) % 3]);
        if a == v || b == v || a == b {
            return false;
        }
        *slot = [a, b];
    }
    let ab = &ab[..n];
    // The fan in order: the successor of (v, a, b) is the one triangle (v, b, c). Following
    // successors from the first must visit all n before it comes back. `rim[i]` is the a of
    // the i-th triangle in that order, so the i-th triangle is (v, rim[i], rim[i + 1]).
    let mut rim = [0u32; MAX_FAN];
    let mut i = 0usize;
    for (step, slot) in rim[..n].iter_mut().enumerate() {
        *slot = ab[i][0];
        let b = ab[i][1];
        let mut next = None;
        for (j, x) in ab.iter().enumerate() {
            if x[0] == b {
                if next.is_some() {
                    return false;
                }
                next = Some(j);
            }
        }
        let Some(j) = next else {
            return false;
        };
        if (j == 0) != (step == n - 1) {
            return false;
        }
        i = j;
    }
    let rim = &rim[..n];
    // Project along the axis where the fan's normals add up most (any axis would do for the
    // proof; this one is the likeliest to give every triangle the same orientation).
    let p = |x: u32| mesh.positions[x as usize];
    let pv = p(v);
    let mut normal = glam::Vec3::ZERO;
    for (k, &a) in rim.iter().enumerate() {
        normal += (p(a) - pv).cross(p(rim[(k + 1) % n]) - pv);
    }
    let axis = normal.abs().max_position();
    // Right-handed kept axes (`Projection::ALL` drops z, x, y): counter-clockwise there is a
    // positive normal component along the dropped axis.
    let proj = match axis {
        2 => Projection::ALL[0],
        0 => Projection::ALL[1],
        _ => Projection::ALL[2],
    };
    let sigma = if normal[axis] >= 0.0 { 1 } else { -1 };
    // The projected rim relative to v in f64 (the filter below bounds the rounding of these
    // differences and of the products, as Shewchuk's orient2d filter does).
    let (pu, pw) = (pv[proj.u] as f64, pv[proj.v] as f64);
    let mut xy = [(0f64, 0f64); MAX_FAN];
    for (c, &a) in xy.iter_mut().zip(rim) {
        let q = p(a);
        *c = (q[proj.u] as f64 - pu, q[proj.v] as f64 - pw);
    }
    // Orientation of (v, rim[i], rim[j]), made counter-clockwise for the fan's winding: the
    // filtered sign, or the exact predicate where the filter cannot tell.
    let o = |i: usize, j: usize| {
        let ((ax, ay), (bx, by)) = (xy[i], xy[j]);
        let (l, r) = (ax * by, ay * bx);
        let det = l - r;
        let bound = 3.000_000_000_000_01e0 * f64::EPSILON / 2.0 * (l.abs() + r.abs());
        let s = if det > bound {
            1
        } else if -det > bound {
            -1
        } else {
            proj.orient2d(p(rim[i]), p(rim[j]), pv)
        };
        sigma * s
    };
    if (0..n).any(|k| o(k, (k + 1) % n) <= 0) {
        return false;
    }
    // Winding once: sweeping the wedges [rim[k], rim[k + 1]) in fan order from r = rim[0],
    // that direction must not come again (it would, in a later wedge, for every extra turn).
    // r is in the half-open wedge k iff o(rim[k], r) ≥ 0 and o(r, rim[k + 1]) > 0, the latter
    // being −o(rim[k + 1], r) (with o(rim[k], rim[k + 1]) > 0 this also rules out r opposite
    // to rim[k]). So one sign per rim vertex, `side[k] = o(rim[k], r)`, settles every wedge;
    // the last one ends at r itself, which it does not contain.
    let mut side = [0i8; MAX_FAN];
    for (k, s) in side[1..n].iter_mut().enumerate() {
        *s = o(k + 1, 0);
    }
    (1..n).all(|k| !(side[k] >= 0 && k + 1 < n && side[k + 1] < 0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// A closed fan around the origin (vertex 0) through the `rim` vertices in order.
    fn fan(rim: &[Vec3]) -> Mesh {
        let mut positions = vec![Vec3::ZERO];
        positions.extend_from_slice(rim);
        let n = rim.len() as u32;
        let triangles = (0..n).map(|i| [0, 1 + i, 1 + (i + 1) % n]).collect();
        Mesh {
            positions,
            triangles,
        }
    }

    fn ring(n: usize, turns: f32, z: impl Fn(usize) -> f32) -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let a = turns * std::f32::consts::TAU * i as f32 / n as f32;
                Vec3::new(a.cos(), a.sin(), z(i))
            })
            .collect()
    }

    #[test]
    fn a_bumpy_closed_fan_is_a_star() {
        let m = fan(&ring(7, 1.0, |i| 0.3 * (i as f32 * 1.7).sin()));
        assert!(star_vertices(&m)[0]);
        // Upside down (wound the other way round the axis): still one turn.
        let mut flipped = m.clone();
        for t in &mut flipped.triangles {
            t.swap(1, 2);
        }
        assert!(star_vertices(&flipped)[0]);
    }

    /// Each condition of the test fails it: a fan that winds twice, a triangle folded over its
    /// neighbour (opposite orientation), a duplicate triangle, an open fan, a zero-area
    /// triangle, a vertex where two fans touch.
    #[test]
    fn broken_fans_are_not_stars() {
        let twice = fan(&ring(9, 2.0, |_| 0.0));
        assert!(!star_vertices(&twice)[0], "two turns");
        let mut rim = ring(6, 1.0, |_| 0.0);
        rim[2] = Vec3::new(0.9, 0.3, 0.1); // turns triangle (0, 2, 3) over (0, 1, 2)
        let folded = fan(&rim);
        assert!(!star_vertices(&folded)[0], "folded");
        let mut dup = fan(&ring(6, 1.0, |_| 0.0));
        dup.triangles.push(dup.triangles[2]);
        assert!(!star_vertices(&dup)[0], "duplicate");
        let mut open = fan(&ring(6, 1.0, |_| 0.0));
        open.triangles.pop();
        assert!(!star_vertices(&open)[0], "open");
        let mut flat = ring(6, 1.0, |_| 0.0);
        flat[3] = flat[2] * 2.0; // triangle (0, 3, 4) has no area
        assert!(!star_vertices(&fan(&flat))[0], "zero area");
        let mut bowtie = fan(&ring(5, 1.0, |_| 0.0));
        let k = bowtie.positions.len() as u32;
        bowtie
            .positions
            .extend(ring(5, 1.0, |_| 2.0).iter().map(|p| *p + Vec3::Z));
        for i in 0..5 {
            bowtie.triangles.push([0, k + i, k + (i + 1) % 5]);
        }
        assert!(!star_vertices(&bowtie)[0], "two fans");
    }

    /// Random closed fans (3 to 12 triangles, angular steps that may go backwards, rims up and
    /// down, some winding twice, some flat): the scan always finds the brute force's pairs,
    /// and both stars and non-stars occur.
    #[test]
    fn random_fans_match_the_brute_force() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut unit = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f32 / (1u64 << 53) as f32
        };
        let (mut stars, mut others) = (0, 0);
        for case in 0..400 {
            let n = 3 + (unit() * 10.0) as usize;
            let turns = if case % 5 == 0 { 2.0 } else { 1.0 };
            let mut a = 0.0f32;
            let rim: Vec<Vec3> = (0..n)
                .map(|_| {
                    let step = turns * std::f32::consts::TAU / n as f32;
                    a += step * (0.2 + 1.6 * unit()) - if unit() < 0.1 { 1.5 * step } else { 0.0 };
                    let z = if case % 7 == 0 {
                        0.0
                    } else {
                        2.0 * unit() - 1.0
                    };
                    Vec3::new(a.cos(), a.sin(), z) * (0.5 + unit())
                })
                .collect();
            let m = fan(&rim);
            if star_vertices(&m)[0] {
                stars += 1;
            } else {
                others += 1;
            }
            assert_eq!(
                crate::intersect::self_intersections(&m),
                brute_force(&m),
                "case {case}"
            );
        }
        assert!(stars > 40 && others > 40, "{stars} stars, {others} others");
    }

    fn brute_force(m: &Mesh) -> Vec<[u32; 2]> {
        let n = m.triangles.len() as u32;
        (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| [i, j]))
            .filter(|&[i, j]| crate::intersect::mesh_triangles_intersect(m, i, j))
            .collect()
    }

    /// The scan with the shortcut finds exactly the brute force's pairs, on fans that fail the
    /// test (their pairs intersect and must still be found: the one winding twice overlaps
    /// itself, the folded one lies over its neighbour, the duplicate on its twin) and on a
    /// closed bumpy sphere, where nearly every vertex is a star and nothing intersects.
    #[test]
    fn the_scan_with_stars_matches_the_brute_force() {
        let twice = fan(&ring(9, 2.0, |_| 0.0));
        let mut rim = ring(6, 1.0, |_| 0.0);
        rim[2] = Vec3::new(0.9, 0.3, 0.0);
        let folded = fan(&rim);
        let mut dup = fan(&ring(6, 1.0, |i| 0.1 * i as f32));
        dup.triangles.push(dup.triangles[2]);
        for (name, m) in [("twice", &twice), ("folded", &folded), ("duplicate", &dup)] {
            let pairs = crate::intersect::self_intersections(m);
            assert!(!pairs.is_empty(), "{name}: no pair");
            assert_eq!(pairs, brute_force(m), "{name}");
        }
        let mut sphere = crate::primitives::uv_sphere(Vec3::ZERO, 2.0, 24, 12);
        sphere.transform_positions(|p| p * (1.0 + 0.05 * (5.0 * p.x).sin() * (3.0 * p.y).cos()));
        let stars = star_vertices(&sphere).iter().filter(|&&s| s).count();
        assert!(
            stars >= sphere.positions.len() * 9 / 10,
            "{stars} of {} stars",
            sphere.positions.len()
        );
        assert_eq!(
            crate::intersect::self_intersections(&sphere),
            brute_force(&sphere)
        );
        assert!(brute_force(&sphere).is_empty());
    }
}

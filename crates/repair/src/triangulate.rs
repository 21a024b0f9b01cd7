//! Triangulation of one hole loop.
//!
//! First choice: project the loop onto its best-fit plane (Newell normal through the centroid);
//! if the projected polygon is simple (checked with exact orientation predicates), triangulate
//! it with spade's constrained Delaunay triangulation and refine it inside, without splitting
//! the boundary, towards the mean boundary edge length; the interior vertices are lifted off the
//! plane by a harmonic height function (a membrane spanning the loop). Fallback when the
//! projection overlaps itself: the minimum-area triangulation of the 3D loop by dynamic
//! programming (Barequet & Sharir; Liepa 2003, "Filling holes in meshes").

use crate::refine::refine_patch;
use glam::DVec3;
use robust::{Coord, orient2d};
use spade::{
    AngleLimit, ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation,
};

/// A triangulated hole: triangles over local indices (`< n`: loop vertices in the given order,
/// `>= n`: `new_points[i - n]`), oriented like the loop (right-hand rule over its order).
#[derive(Debug, Clone)]
pub(crate) struct Patch {
    pub triangles: Vec<[u32; 3]>,
    pub new_points: Vec<DVec3>,
    pub method: &'static str,
}

/// Largest loop the cubic minimum-area fallback is run on.
const MAX_DP_LOOP: usize = 400;

/// Triangulates the loop `pts`. `forbidden(i, j)` tells whether the chord between loop vertices
/// `i` and `j` is already an edge of the mesh (using it would make that edge non-manifold).
pub(crate) fn triangulate_loop(
    pts: &[DVec3],
    forbidden: &dyn Fn(usize, usize) -> bool,
    refine: bool,
) -> Option<Patch> {
    planar_cdt(pts, forbidden, refine).or_else(|| {
        let patch = min_area(pts, forbidden)?;
        if !refine {
            return Some(patch);
        }
        let n = pts.len();
        let mean_edge = (0..n)
            .map(|i| pts[i].distance(pts[(i + 1) % n]))
            .sum::<f64>()
            / n as f64;
        let mut all = pts.to_vec();
        let triangles = refine_patch(&mut all, patch.triangles, n, mean_edge, forbidden);
        Some(Patch {
            triangles,
            new_points: all.split_off(n),
            method: patch.method,
        })
    })
}

/// Best-fit plane of a loop: centroid, unit Newell normal and an in-plane basis.
fn best_fit_plane(pts: &[DVec3]) -> Option<(DVec3, DVec3, DVec3, DVec3)> {
    let c = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
    let n: DVec3 = (0..pts.len())
        .map(|i| (pts[i] - c).cross(pts[(i + 1) % pts.len()] - c))
        .sum();
    let n = n.try_normalize()?;
    let e1 = n.any_orthonormal_vector();
    Some((c, n, e1, n.cross(e1)))
}

fn coord(p: [f64; 2]) -> Coord<f64> {
    Coord { x: p[0], y: p[1] }
}

fn sign(p: [f64; 2], q: [f64; 2], r: [f64; 2]) -> i8 {
    let v = orient2d(coord(p), coord(q), coord(r));
    (v > 0.0) as i8 - (v < 0.0) as i8
}

/// Whether `r` (collinear with `p`, `q`) lies within the segment's bounding box.
fn on_segment(p: [f64; 2], q: [f64; 2], r: [f64; 2]) -> bool {
    r[0] >= p[0].min(q[0])
        && r[0] <= p[0].max(q[0])
        && r[1] >= p[1].min(q[1])
        && r[1] <= p[1].max(q[1])
}

fn segments_touch(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (o1, o2, o3, o4) = (sign(a, b, c), sign(a, b, d), sign(c, d, a), sign(c, d, b));
    if o1 * o2 < 0 && o3 * o4 < 0 {
        return true;
    }
    (o1 == 0 && on_segment(a, b, c))
        || (o2 == 0 && on_segment(a, b, d))
        || (o3 == 0 && on_segment(c, d, a))
        || (o4 == 0 && on_segment(c, d, b))
}

/// Exact test that a closed polygon is simple and counter-clockwise: no repeated point, no
/// edge touching a non-adjacent edge, no adjacent edges folding back onto each other.
pub(crate) fn is_simple_ccw(q: &[[f64; 2]]) -> bool {
    let n = q.len();
    if n < 3 {
        return false;
    }
    let area2: f64 = (0..n)
        .map(|i| q[i][0] * q[(i + 1) % n][1] - q[(i + 1) % n][0] * q[i][1])
        .sum();
    if area2.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return false;
    }
    for i in 0..n {
        let (a, b, c) = (q[i], q[(i + 1) % n], q[(i + 2) % n]);
        if a == b {
            return false;
        }
        // Adjacent edges a→b, b→c overlap when c is collinear and goes back towards a.
        if sign(a, b, c) == 0 && (c[0] - b[0]) * (a[0] - b[0]) + (c[1] - b[1]) * (a[1] - b[1]) > 0.0
        {
            return false;
        }
        for j in i + 2..n {
            if (j + 1) % n == i {
                continue; // adjacent through the wrap-around
            }
            if segments_touch(a, b, q[j], q[(j + 1) % n]) {
                return false;
            }
        }
    }
    true
}

fn planar_cdt(
    pts: &[DVec3],
    forbidden: &dyn Fn(usize, usize) -> bool,
    refine: bool,
) -> Option<Patch> {
    let n = pts.len();
    let (c, normal, e1, e2) = best_fit_plane(pts)?;
    let q: Vec<[f64; 2]> = pts
        .iter()
        .map(|&p| [(p - c).dot(e1), (p - c).dot(e2)])
        .collect();
    if !is_simple_ccw(&q) {
        return None;
    }
    let mean_edge = (0..n)
        .map(|i| pts[i].distance(pts[(i + 1) % n]))
        .sum::<f64>()
        / n as f64;
    let attempts: &[bool] = if refine { &[true, false] } else { &[false] };
    for &with_refinement in attempts {
        let vertices: Vec<Point2<f64>> = q.iter().map(|p| Point2::new(p[0], p[1])).collect();
        let edges: Vec<[usize; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
        let mut cdt =
            ConstrainedDelaunayTriangulation::<Point2<f64>>::bulk_load_cdt(vertices, edges).ok()?;
        if cdt.num_vertices() != n {
            return None;
        }
        let target_area = 3f64.sqrt() / 4.0 * mean_edge * mean_edge;
        let polygon_area = 0.5
            * (0..n)
                .map(|i| q[i][0] * q[(i + 1) % n][1] - q[(i + 1) % n][0] * q[i][1])
                .sum::<f64>();
        let extra = if with_refinement {
            (4.0 * polygon_area / target_area) as usize + 8
        } else {
            0
        };
        let params = RefinementParameters::<f64>::new()
            .exclude_outer_faces(true)
            .keep_constraint_edges()
            .with_max_allowed_area(target_area)
            .with_min_required_area(0.2 * target_area)
            .with_angle_limit(AngleLimit::from_deg(if with_refinement {
                20.0
            } else {
                0.0
            }))
            .with_max_additional_vertices(extra);
        let result = cdt.refine(params);
        let excluded: std::collections::HashSet<_> = result.excluded_faces.into_iter().collect();
        let mut local = vec![u32::MAX; cdt.num_vertices()];
        let mut flat = Vec::new();
        let mut triangles = Vec::new();
        for face in cdt.inner_faces() {
            if excluded.contains(&face.fix()) {
                continue;
            }
            let vs = face.vertices().map(|v| v.fix().index());
            let mut tri = [0u32; 3];
            for (k, &vi) in vs.iter().enumerate() {
                if vi < n {
                    tri[k] = vi as u32;
                } else {
                    if local[vi] == u32::MAX {
                        local[vi] = (n + flat.len()) as u32;
                        let p = face.vertices()[k].position();
                        flat.push([p.x, p.y]);
                    }
                    tri[k] = local[vi];
                }
            }
            triangles.push(tri);
        }
        // A disk with n boundary and s interior vertices has n - 2 + 2s triangles; anything else
        // means the refinement put a vertex on the boundary.
        if triangles.len() != n - 2 + 2 * flat.len() {
            continue;
        }
        let pos2 = |i: u32| {
            if (i as usize) < n {
                q[i as usize]
            } else {
                flat[i as usize - n]
            }
        };
        let mut bad_chord = false;
        for tri in triangles.iter_mut() {
            if sign(pos2(tri[0]), pos2(tri[1]), pos2(tri[2])) < 0 {
                tri.swap(1, 2);
            }
            for k in 0..3 {
                let (i, j) = (tri[k] as usize, tri[(k + 1) % 3] as usize);
                let adjacent = (i + 1) % n == j || (j + 1) % n == i;
                if i < n && j < n && !adjacent && forbidden(i, j) {
                    bad_chord = true;
                }
            }
        }
        if bad_chord {
            return None;
        }
        let heights = harmonic_heights(
            n,
            &triangles,
            pts.iter().map(|&p| (p - c).dot(normal)),
            flat.len(),
        );
        let new_points = flat
            .iter()
            .zip(&heights)
            .map(|(p, &h)| c + e1 * p[0] + e2 * p[1] + normal * h)
            .collect();
        return Some(Patch {
            triangles,
            new_points,
            method: "cdt",
        });
    }
    None
}

/// Heights of the interior vertices solving the uniform-weight Laplace equation with the loop's
/// heights as boundary values (Gauss–Seidel; the patches are small).
fn harmonic_heights(
    n: usize,
    triangles: &[[u32; 3]],
    boundary: impl Iterator<Item = f64>,
    interior: usize,
) -> Vec<f64> {
    let mut h: Vec<f64> = boundary.collect();
    let mean = h.iter().sum::<f64>() / n as f64;
    h.resize(n + interior, mean);
    if interior == 0 {
        return Vec::new();
    }
    let mut nbrs: Vec<Vec<u32>> = vec![Vec::new(); interior];
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
            if a >= n {
                nbrs[a - n].push(b as u32);
            }
            if b >= n {
                nbrs[b - n].push(a as u32);
            }
        }
    }
    for _ in 0..200 {
        let mut change = 0f64;
        for (i, nb) in nbrs.iter().enumerate() {
            let avg = nb.iter().map(|&j| h[j as usize]).sum::<f64>() / nb.len().max(1) as f64;
            change = change.max((avg - h[n + i]).abs());
            h[n + i] = avg;
        }
        if change < 1e-9 {
            break;
        }
    }
    h.split_off(n)
}

/// Minimum-area triangulation of the 3D loop, avoiding forbidden chords.
fn min_area(pts: &[DVec3], forbidden: &dyn Fn(usize, usize) -> bool) -> Option<Patch> {
    let n = pts.len();
    if !(3..=MAX_DP_LOOP).contains(&n) {
        return None;
    }
    let area =
        |i: usize, k: usize, j: usize| 0.5 * (pts[k] - pts[i]).cross(pts[j] - pts[i]).length();
    // cost[i][j]: best triangulation of the sub-polygon i..=j (j > i); split[i][j]: its apex.
    let mut cost = vec![f64::INFINITY; n * n];
    let mut split = vec![u32::MAX; n * n];
    for i in 0..n - 1 {
        cost[i * n + i + 1] = 0.0;
    }
    for span in 2..n {
        for i in 0..n - span {
            let j = i + span;
            // The chord i–j is a loop edge only for (0, n-1).
            if !(i == 0 && j == n - 1) && forbidden(i, j) {
                continue;
            }
            for k in i + 1..j {
                let c = cost[i * n + k] + cost[k * n + j] + area(i, k, j);
                if c < cost[i * n + j] {
                    cost[i * n + j] = c;
                    split[i * n + j] = k as u32;
                }
            }
        }
    }
    if !cost[n - 1].is_finite() {
        return None;
    }
    let mut triangles = Vec::with_capacity(n - 2);
    let mut stack = vec![(0usize, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let k = split[i * n + j] as usize;
        triangles.push([i as u32, k as u32, j as u32]);
        stack.push((i, k));
        stack.push((k, j));
    }
    Some(Patch {
        triangles,
        new_points: Vec::new(),
        method: "min_area",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(n_side: usize) -> Vec<DVec3> {
        // A square loop with n_side points per side, counter-clockwise in z = 0.
        let mut pts = Vec::new();
        for s in 0..4 {
            for i in 0..n_side {
                let t = i as f64 / n_side as f64;
                let (x, y) = match s {
                    0 => (t, 0.0),
                    1 => (1.0, t),
                    2 => (1.0 - t, 1.0),
                    _ => (0.0, 1.0 - t),
                };
                pts.push(DVec3::new(10.0 * x, 10.0 * y, 0.0));
            }
        }
        pts
    }

    fn area(p: &Patch, pts: &[DVec3]) -> (f64, DVec3) {
        let at = |i: u32| {
            if (i as usize) < pts.len() {
                pts[i as usize]
            } else {
                p.new_points[i as usize - pts.len()]
            }
        };
        let mut a = 0.0;
        let mut n = DVec3::ZERO;
        for t in &p.triangles {
            let c = (at(t[1]) - at(t[0])).cross(at(t[2]) - at(t[0]));
            a += 0.5 * c.length();
            n += c;
        }
        (a, n)
    }

    #[test]
    fn square_cdt_is_refined_covers_the_square_and_faces_up() {
        let pts = square(5);
        let p = triangulate_loop(&pts, &|_, _| false, true).unwrap();
        assert_eq!(p.method, "cdt");
        assert!(
            !p.new_points.is_empty(),
            "a 10 mm square with 2 mm edges needs interior vertices"
        );
        let (a, n) = area(&p, &pts);
        assert!((a - 100.0).abs() < 1e-9, "area {a}");
        assert!(n.z > 0.0 && n.x.abs() < 1e-9 && n.y.abs() < 1e-9);
        assert!(p.new_points.iter().all(|q| q.z.abs() < 1e-12));
    }

    #[test]
    fn overlapping_projection_falls_back_to_min_area() {
        // A zig-zag loop visited in a self-overlapping order: no simple projection.
        let pts: Vec<DVec3> = (0..8)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 8.0;
                DVec3::new(
                    10.0 * a.cos(),
                    10.0 * a.sin(),
                    if i % 2 == 0 { 1.0 } else { -1.0 },
                )
            })
            .collect();
        let mut q = pts.clone();
        q.swap(1, 5); // self-overlapping order
        let p = min_area(&q, &|_, _| false).unwrap();
        assert_eq!(p.triangles.len(), 6);
        // Refined: a disk again (Euler count), every loop edge used once, smaller triangles.
        let r = triangulate_loop(&q, &|_, _| false, true).unwrap();
        assert_eq!(r.method, "min_area");
        let s = r.new_points.len();
        assert!(s > 0);
        assert_eq!(r.triangles.len(), q.len() - 2 + 2 * s);
        let mut edges = std::collections::HashMap::new();
        for t in &r.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        for i in 0..q.len() as u32 {
            let j = (i + 1) % q.len() as u32;
            assert_eq!(edges[&(i.min(j), i.max(j))], 1, "loop edge {i}-{j}");
        }
        assert!(
            edges
                .iter()
                .all(|(&(a, b), &c)| c == 2 || (b == a + 1 || (a == 0 && b == q.len() as u32 - 1)))
        );
        let (a_min, _) = area(&p, &q);
        let (a_ref, _) = area(&r, &q);
        assert!(
            a_ref < 1.2 * a_min,
            "smoothing keeps the membrane small: {a_ref} vs {a_min}"
        );
    }

    #[test]
    fn existing_edges_are_never_used_as_chords() {
        let pts = square(1); // 4 corners
        for forbidden in [(0, 2), (1, 3)] {
            let p =
                triangulate_loop(&pts, &|i, j| (i.min(j), i.max(j)) == forbidden, false).unwrap();
            assert_eq!(p.triangles.len(), 2);
            for t in &p.triangles {
                let mut s = t.map(|v| v as usize);
                s.sort_unstable();
                assert!(
                    !(s.contains(&forbidden.0) && s.contains(&forbidden.1)),
                    "{forbidden:?} used: {t:?}"
                );
            }
        }
        // Both diagonals taken: no triangulation of a quad is possible.
        assert!(triangulate_loop(&pts, &|i, j| (i + j) % 2 == 0, false).is_none());
    }

    #[test]
    fn simple_polygon_test_is_exact() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(is_simple_ccw(&sq));
        let mut cw = sq;
        cw.reverse();
        assert!(!is_simple_ccw(&cw));
        let bowtie = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(!is_simple_ccw(&bowtie));
        // A vertex touching a non-adjacent edge.
        let touch = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.0, 0.0], [0.0, 2.0]];
        assert!(!is_simple_ccw(&touch));
    }
}

//! Signed distance of points from a closed mesh, the colour of `--color displacement`.
//!
//! The magnitude is the exact distance to the closest point of the surface (the BVH's closest
//! point query). The sign comes from the angle-weighted pseudo-normal of the closest *feature*
//! (Bærentzen & Aanæs, "Signed distance computation using the angle weighted pseudonormal",
//! IEEE TVCG 11(3), 2005): the face normal when the closest point is inside a triangle, the sum
//! of the two face normals when it is on an edge, and the sum of the incident face normals
//! weighted by their corner angles when it is a vertex. For a closed, consistently oriented
//! mesh `(p − c)·n ≥ 0` exactly when `p` is outside. Signing by the plane of whichever triangle
//! the query returned is wrong at edges and corners: there the closest point is shared by several
//! triangles, and a point outside can lie behind the plane of one of them (any edge sharper than
//! 90°, any saddle vertex), so it was drawn as deep inside.

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use solidtex_mesh::Mesh;
use solidtex_mesh::bvh::TriangleBvh;

/// Signed distance (mm) of every point from the surface of `base`: positive outside (the side
/// its triangles face), negative inside; 0 for an empty `base` or a non-finite point.
pub fn signed_distances(points: &[Vec3], base: &Mesh) -> Vec<f32> {
    let bvh = TriangleBvh::build(base);
    let normals = PseudoNormals::new(base);
    points
        .par_iter()
        .map(|&p| {
            if !p.is_finite() {
                return 0.0;
            }
            match bvh.closest_point(p) {
                Some(c) => {
                    let n = normals.at(c.triangle as usize, c.barycentric);
                    let side = (p.as_dvec3() - c.point.as_dvec3()).dot(n);
                    if side < 0.0 { -c.distance } else { c.distance }
                }
                None => 0.0,
            }
        })
        .collect()
}

/// Pseudo-normals of the faces and vertices of a mesh, and the vertex → triangle incidence the
/// edge pseudo-normals are found from (edges are rare closest features, so they are computed per
/// query instead of stored).
struct PseudoNormals<'a> {
    mesh: &'a Mesh,
    /// Unit normal of every triangle (zero if degenerate).
    faces: Vec<DVec3>,
    /// Angle-weighted sum of the incident unit face normals, per vertex.
    vertices: Vec<DVec3>,
    /// Triangles around vertex `v`: `incident[start[v]..start[v + 1]]`.
    start: Vec<u32>,
    incident: Vec<u32>,
}

impl<'a> PseudoNormals<'a> {
    fn new(mesh: &'a Mesh) -> Self {
        let faces: Vec<DVec3> = (0..mesh.triangles.len())
            .into_par_iter()
            .map(|t| mesh.triangle_normal_f64(t).normalize_or_zero())
            .collect();
        // Scattered in triangle order, so the sums do not depend on the thread count.
        let n = mesh.positions.len();
        let mut vertices = vec![DVec3::ZERO; n];
        let mut start = vec![0u32; n + 1];
        for (t, tri) in mesh.triangles.iter().enumerate() {
            let p = mesh.corners_f64(t);
            for k in 0..3 {
                let (u, v) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
                let angle = u.cross(v).length().atan2(u.dot(v));
                vertices[tri[k] as usize] += faces[t] * angle;
                start[tri[k] as usize + 1] += 1;
            }
        }
        for v in 0..n {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut incident = vec![0u32; start[n] as usize];
        for (t, tri) in mesh.triangles.iter().enumerate() {
            for &v in tri {
                incident[fill[v as usize] as usize] = t as u32;
                fill[v as usize] += 1;
            }
        }
        PseudoNormals {
            mesh,
            faces,
            vertices,
            start,
            incident,
        }
    }

    /// The pseudo-normal at the point with barycentric coordinates `b` on triangle `t`: the
    /// closest point queries return exact zeros for the coordinates of the corners it is not
    /// near, so their count tells the feature. Falls back to the face normal where a feature's
    /// normals cancel (a non-manifold or folded spot).
    fn at(&self, t: usize, b: [f32; 3]) -> DVec3 {
        let tri = self.mesh.triangles[t];
        let on = b.map(|x| x != 0.0);
        let n = match on {
            [true, false, false] => self.vertices[tri[0] as usize],
            [false, true, false] => self.vertices[tri[1] as usize],
            [false, false, true] => self.vertices[tri[2] as usize],
            [true, true, false] => self.edge(tri[0], tri[1]),
            [false, true, true] => self.edge(tri[1], tri[2]),
            [true, false, true] => self.edge(tri[2], tri[0]),
            _ => self.faces[t],
        };
        if n.length_squared() > 0.0 {
            n
        } else {
            self.faces[t]
        }
    }

    /// Sum of the unit normals of the triangles having both `a` and `b` as corners.
    fn edge(&self, a: u32, b: u32) -> DVec3 {
        let around =
            &self.incident[self.start[a as usize] as usize..self.start[a as usize + 1] as usize];
        around
            .iter()
            .filter(|&&t| self.mesh.triangles[t as usize].contains(&b))
            .map(|&t| self.faces[t as usize])
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Axis-aligned box `[0, s]³`, 12 triangles facing out.
    fn cube(s: f32) -> Mesh {
        let positions = (0..8)
            .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32) * s)
            .collect();
        let quads = [
            [0, 2, 3, 1], // z = 0
            [4, 5, 7, 6], // z = s
            [0, 1, 5, 4], // y = 0
            [2, 6, 7, 3], // y = s
            [0, 4, 6, 2], // x = 0
            [1, 3, 7, 5], // x = s
        ];
        let triangles = quads
            .iter()
            .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
            .collect();
        Mesh {
            positions,
            triangles,
        }
    }

    /// A prism along x (length 10) over the triangle (y, z) = (0, 0), (4, 0), (2, h): its top
    /// edge is sharper than 90° for h > 2.
    fn wedge(h: f32) -> Mesh {
        let mut positions = Vec::new();
        for x in [0.0, 10.0] {
            positions.extend([
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x, 4.0, 0.0),
                Vec3::new(x, 2.0, h),
            ]);
        }
        let triangles = vec![
            [0, 2, 1],
            [3, 4, 5],
            [0, 1, 4],
            [0, 4, 3],
            [1, 2, 5],
            [1, 5, 4],
            [2, 0, 3],
            [2, 3, 5],
        ];
        Mesh {
            positions,
            triangles,
        }
    }

    /// Sign of `p` by the plane of every triangle that attains the closest distance: the rule
    /// this module replaced could return any of them.
    fn plane_signs(mesh: &Mesh, p: Vec3) -> Vec<f64> {
        let d = |t: usize| {
            let [a, b, c] = mesh.corners_f64(t);
            let (q, _) = solidtex_mesh::bvh::closest_point_on_triangle(p.as_dvec3(), a, b, c);
            (q, (p.as_dvec3() - q).length())
        };
        let best = (0..mesh.triangles.len())
            .map(|t| d(t).1)
            .fold(f64::INFINITY, f64::min);
        (0..mesh.triangles.len())
            .filter(|&t| d(t).1 <= best + 1e-9)
            .map(|t| (p.as_dvec3() - d(t).0).dot(mesh.triangle_normal_f64(t)))
            .collect()
    }

    #[test]
    fn points_outside_a_cube_near_its_edges_and_corners_are_positive() {
        let m = cube(10.0);
        let outside = [
            Vec3::new(10.3, 10.2, 5.0),   // beside the edge x = y = 10
            Vec3::new(10.4, 5.0, -0.1),   // beside the edge x = 10, z = 0
            Vec3::new(10.4, 10.0, 5.0),   // on the edge region's boundary
            Vec3::new(10.2, 10.3, 10.1),  // beside the corner (10, 10, 10)
            Vec3::new(-0.3, -0.01, -0.2), // beside the corner at the origin
        ];
        let inside = [Vec3::new(9.8, 9.9, 5.0), Vec3::new(9.9, 9.9, 9.9)];
        let d = signed_distances(&outside, &m);
        for (p, d) in outside.iter().zip(&d) {
            let truth = (*p - p.clamp(Vec3::ZERO, Vec3::splat(10.0))).length();
            assert!(
                *d > 0.0 && (d - truth).abs() < 1e-5,
                "{p}: {d} (true +{truth})"
            );
        }
        let d = signed_distances(&inside, &m);
        for (p, d) in inside.iter().zip(&d) {
            let truth = (Vec3::splat(10.0) - *p).min_element().min(p.min_element());
            assert!(
                *d < 0.0 && (d + truth).abs() < 1e-5,
                "{p}: {d} (true −{truth})"
            );
        }
    }

    #[test]
    fn points_outside_a_sharp_edge_and_its_corner_are_positive() {
        // Top edge of the wedge at (y, z) = (2, 6): its faces' outward normals are 143° apart.
        let m = wedge(6.0);
        let outside = [
            Vec3::new(5.0, 2.3, 6.4),   // above the edge, off to the +y side
            Vec3::new(5.0, 1.7, 6.2),   // above the edge, off to the −y side
            Vec3::new(10.2, 2.25, 6.3), // beyond the corner at x = 10
            Vec3::new(-0.1, 1.8, 6.1),  // beyond the corner at x = 0
        ];
        // The rule signing by the returned triangle's plane fails on each of them, for at least
        // one of the triangles it may get: so this test would catch it.
        for p in outside {
            let signs = plane_signs(&m, p);
            assert!(signs.iter().any(|&s| s < 0.0), "{p}: {signs:?}");
        }
        for (p, d) in outside.iter().zip(signed_distances(&outside, &m)) {
            assert!(d > 0.0, "{p}: {d}");
        }
        let inside = [Vec3::new(5.0, 2.0, 5.9), Vec3::new(9.95, 2.0, 5.8)];
        for (p, d) in inside.iter().zip(signed_distances(&inside, &m)) {
            assert!(d < 0.0, "{p}: {d}");
        }
    }

    #[test]
    fn an_empty_base_or_a_non_finite_point_gives_zero() {
        let empty = Mesh {
            positions: vec![],
            triangles: vec![],
        };
        assert_eq!(signed_distances(&[Vec3::ONE], &empty), vec![0.0]);
        assert_eq!(signed_distances(&[Vec3::NAN], &cube(1.0)), vec![0.0]);
    }
}

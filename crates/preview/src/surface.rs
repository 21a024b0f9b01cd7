//! Surface quantities for shading: crease-aware corner normals, smooth vertex normals and a
//! mean-curvature estimate.

use glam::Vec3;
use rayon::prelude::*;
use solidtex_mesh::Mesh;

/// Area-weighted average of the incident triangles' normals, normalised (zero for a vertex
/// with no non-degenerate incident triangle).
///
/// Face normals are computed in parallel and scattered in triangle order, so the result does
/// not depend on the thread count.
pub(crate) fn vertex_normals(mesh: &Mesh) -> Vec<Vec3> {
    let face: Vec<Vec3> = (0..mesh.triangles.len())
        .into_par_iter()
        .map(|t| {
            let [a, b, c] = mesh.corners(t);
            let n = (b - a).cross(c - a);
            if n.is_finite() { n } else { Vec3::ZERO }
        })
        .collect();
    let mut normals = vec![Vec3::ZERO; mesh.positions.len()];
    for (t, n) in mesh.triangles.iter().zip(&face) {
        for &v in t {
            normals[v as usize] += *n;
        }
    }
    normals
        .par_iter_mut()
        .for_each(|n| *n = n.normalize_or_zero());
    normals
}

/// Unit normal of every triangle (zero if degenerate or non-finite).
pub(crate) fn face_normals(mesh: &Mesh) -> Vec<Vec3> {
    (0..mesh.triangles.len())
        .into_par_iter()
        .map(|t| {
            let [a, b, c] = mesh.corners(t);
            let n = (b - a).cross(c - a).normalize_or_zero();
            if n.is_finite() { n } else { Vec3::ZERO }
        })
        .collect()
}

/// Crease-aware shading normals.
///
/// The normal of a triangle corner is the area-weighted average of the normals of the triangles
/// around the corner's vertex that lie within the crease angle of this triangle
/// (`dot ≥ crease_cos`): smooth surfaces shade smoothly, while the faces meeting at a sharp edge
/// (a box edge, a chamfer) each keep their own flat normal.
///
/// Stored compactly: at a *smooth* vertex, whose incident faces all lie within half the crease
/// angle of the vertex normal (hence within the crease angle of each other), every corner's
/// normal is the vertex normal exactly; only corners at the other, *sharp* vertices (few on a
/// textured surface) are stored, sorted by corner id `3·triangle + k`.
#[derive(Debug)]
pub(crate) struct CornerNormals {
    vertex: Vec<Vec3>,
    sharp: Vec<bool>,
    overrides: Vec<(u32, Vec3)>,
}

impl CornerNormals {
    pub fn new(mesh: &Mesh, faces: &[Vec3], crease_cos: f32) -> CornerNormals {
        let vertex = vertex_normals(mesh);
        let sharp = classify_sharp(mesh, faces, &vertex, crease_cos);
        let overrides = sharp_corner_normals(mesh, faces, &sharp, crease_cos);
        CornerNormals {
            vertex,
            sharp,
            overrides,
        }
    }

    /// The smooth (area-weighted, unit) vertex normals.
    pub fn vertex_normals(&self) -> &[Vec3] {
        &self.vertex
    }

    /// Normal of corner `k` (vertex `v`) of triangle `t`.
    #[inline]
    pub fn get(&self, t: usize, k: usize, v: u32) -> Vec3 {
        if !self.sharp[v as usize] {
            return self.vertex[v as usize];
        }
        let id = (3 * t + k) as u32;
        match self.overrides.binary_search_by_key(&id, |o| o.0) {
            Ok(i) => self.overrides[i].1,
            Err(_) => self.vertex[v as usize],
        }
    }
}

/// Marks the vertices with an incident face more than half the crease angle from the vertex
/// normal (degenerate faces are ignored).
fn classify_sharp(mesh: &Mesh, faces: &[Vec3], vertex: &[Vec3], crease_cos: f32) -> Vec<bool> {
    let half_cos = ((1.0 + crease_cos) / 2.0).sqrt(); // cos(θ/2)
    let mut sharp = vec![false; mesh.positions.len()];
    for (tri, n) in mesh.triangles.iter().zip(faces) {
        if *n != Vec3::ZERO {
            for &v in tri {
                sharp[v as usize] |= n.dot(vertex[v as usize]) < half_cos;
            }
        }
    }
    sharp
}

/// Corner normals at sharp vertices, as `(corner id, normal)` sorted by id.
fn sharp_corner_normals(
    mesh: &Mesh,
    faces: &[Vec3],
    sharp: &[bool],
    crease_cos: f32,
) -> Vec<(u32, Vec3)> {
    // Sharp vertex → incident corner ids, as a compressed row table (filled in triangle order,
    // so the sums below do not depend on the thread count).
    let mut slot = vec![u32::MAX; mesh.positions.len()];
    let mut start = vec![0u32];
    for (v, &s) in sharp.iter().enumerate() {
        if s {
            slot[v] = start.len() as u32 - 1;
            start.push(0);
        }
    }
    if start.len() == 1 {
        return Vec::new();
    }
    for tri in &mesh.triangles {
        for &v in tri {
            if slot[v as usize] != u32::MAX {
                start[slot[v as usize] as usize + 1] += 1;
            }
        }
    }
    for i in 1..start.len() {
        start[i] += start[i - 1];
    }
    let mut fill = start.clone();
    let mut corners = vec![0u32; *start.last().unwrap_or(&0) as usize];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for (k, &v) in tri.iter().enumerate() {
            let s = slot[v as usize];
            if s != u32::MAX {
                corners[fill[s as usize] as usize] = (3 * t + k) as u32;
                fill[s as usize] += 1;
            }
        }
    }
    let weighted = |t: usize| {
        let [a, b, c] = mesh.corners(t);
        let n = (b - a).cross(c - a);
        if n.is_finite() { n } else { Vec3::ZERO }
    };
    let mut out: Vec<(u32, Vec3)> = (0..start.len() - 1)
        .into_par_iter()
        .flat_map_iter(|s| {
            let around = &corners[start[s] as usize..start[s + 1] as usize];
            around.iter().map(move |&c| {
                let own = faces[c as usize / 3];
                let sum: Vec3 = around
                    .iter()
                    .map(|&g| g as usize / 3)
                    .filter(|&g| faces[g].dot(own) >= crease_cos)
                    .map(weighted)
                    .sum();
                (c, sum.normalize_or(own))
            })
        })
        .collect();
    out.par_sort_unstable_by_key(|o| o.0);
    out
}

/// Mean curvature per vertex in 1/mm, positive where the surface is convex (outward normals).
///
/// Averages the normal curvature along each incident edge, `κ = 2 n·(q − p) / |q − p|²` (the
/// curvature of the circle through `p` and `q` tangent to the surface at `p`), with the sign
/// flipped so a sphere of radius R gives +1/R. Edges are counted once per incident triangle,
/// which weighs all edges of a closed mesh equally.
pub(crate) fn mean_curvature(mesh: &Mesh, normals: &[Vec3]) -> Vec<f32> {
    let mut sum = vec![0.0f32; mesh.positions.len()];
    let mut count = vec![0u32; mesh.positions.len()];
    let p = &mesh.positions;
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
            let d = p[b] - p[a];
            let len2 = d.length_squared();
            if !(len2 > 0.0 && len2.is_finite()) {
                continue;
            }
            sum[a] -= 2.0 * normals[a].dot(d) / len2;
            sum[b] += 2.0 * normals[b].dot(d) / len2;
            count[a] += 1;
            count[b] += 1;
        }
    }
    sum.par_iter_mut()
        .zip(&count)
        .for_each(|(s, &c)| *s = if c > 0 { *s / c as f32 } else { 0.0 });
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::primitives;

    #[test]
    fn sphere_normals_are_radial_and_curvature_is_one_over_radius() {
        let r = 12.5f32;
        let centre = Vec3::new(3.0, -2.0, 7.0);
        let m = primitives::uv_sphere(centre, r, 96, 48);
        let n = vertex_normals(&m);
        for (p, n) in m.positions.iter().zip(&n) {
            assert!(n.dot((*p - centre).normalize()) > 0.999);
        }
        let h = mean_curvature(&m, &n);
        // Away from the poles, where the UV sphere's triangles are fine and not too skewed.
        let mut checked = 0;
        for (p, h) in m.positions.iter().zip(&h) {
            if ((p.z - centre.z) / r).abs() < 0.8 {
                assert!((h * r - 1.0).abs() < 0.05, "H·R = {}", h * r);
                checked += 1;
            }
        }
        assert!(checked > 1000);
    }

    #[test]
    fn corner_normals_keep_box_faces_flat_and_spheres_smooth() {
        let b = primitives::box_mesh(Vec3::ZERO, Vec3::splat(3.0), 3);
        let faces = face_normals(&b);
        let corners = CornerNormals::new(&b, &faces, 0.82);
        for (t, tri) in b.triangles.iter().enumerate() {
            for (k, &v) in tri.iter().enumerate() {
                assert!(
                    (corners.get(t, k, v) - faces[t]).length() < 1e-6,
                    "triangle {t}"
                );
            }
        }
        // The compact storage: the sharp vertices are exactly those on the box edges and corners
        // (all but the 2 × 2 face-interior vertices of each of the 6 faces).
        let interior = 6 * 2 * 2;
        assert_eq!(corners.sharp.iter().filter(|&&s| !s).count(), interior);
        let s = primitives::uv_sphere(Vec3::ZERO, 4.0, 64, 32);
        let corners = CornerNormals::new(&s, &face_normals(&s), 0.82);
        assert!(corners.overrides.is_empty());
        for (t, tri) in s.triangles.iter().enumerate() {
            for (k, &v) in tri.iter().enumerate() {
                // Away from the poles the corner normal is the radial direction.
                let p = s.positions[v as usize];
                if p.z.abs() < 3.5 {
                    assert!(corners.get(t, k, v).dot(p.normalize()) > 0.999);
                }
            }
        }
    }

    #[test]
    fn plane_has_zero_curvature_and_inverted_sphere_is_negative() {
        let plate = primitives::grid_plate(10.0, 8);
        let h = mean_curvature(&plate, &vertex_normals(&plate));
        assert!(h.iter().all(|h| h.abs() < 1e-5));
        let mut m = primitives::uv_sphere(Vec3::ZERO, 5.0, 48, 24);
        m.triangles.iter_mut().for_each(|t| t.swap(1, 2));
        let h = mean_curvature(&m, &vertex_normals(&m));
        let z = |i: usize| m.positions[i].z.abs();
        assert!(
            (0..h.len())
                .filter(|&i| z(i) < 3.0)
                .all(|i| (h[i] * 5.0 + 1.0).abs() < 0.05)
        );
    }
}

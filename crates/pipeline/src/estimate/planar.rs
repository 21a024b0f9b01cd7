//! Whether an input is piecewise planar, as the remesher's planar fast path sees it, for the
//! remesh memory estimate: that path meshes each flat face directly and needs about an eighth
//! of the memory per triangle of the iterations (`docs/pipelines.md`, "Size estimate").
//!
//! The test follows the fast path's own analysis closely enough to be one-sided: faces joined
//! across nearly flat edges form patches, every patch must lie on its plane within the
//! remesher's tolerance, and every other edge is a crease whose smallest angle is returned. A
//! remesh whose feature angle is below that angle then sees the same patches, all planar. A
//! finely tessellated curve (every dihedral angle small, the patch not flat) is not planar;
//! an open or non-manifold edge or a degenerate triangle is not proven so.

use rayon::prelude::*;
use solidtex_mesh::adjacency::{EdgeTable, NONE};
use solidtex_mesh::{DVec3, Mesh};

/// Angle between face normals (radians) under which an edge joins two faces of one patch:
/// `f32` noise on a CAD facet is about 1e-6. A 1 000-segment cylinder turns by 6.3e-3 per
/// edge, a crease under any feature angle; at 2 000 segments (3.1e-3) its side is one patch,
/// which the plane test rejects.
const FLAT_ANGLE: f64 = 0.0035;

/// The smallest crease angle (degrees, 180 when there is none) of a piecewise planar `mesh`,
/// `None` when it is not one (see the module docs).
pub fn planar_crease_deg(mesh: &Mesh) -> Option<f64> {
    if mesh.triangles.is_empty() {
        return None;
    }
    let normals: Vec<DVec3> = (0..mesh.triangles.len())
        .into_par_iter()
        .map(|t| mesh.triangle_normal_f64(t))
        .collect();
    let units: Option<Vec<DVec3>> = normals.par_iter().map(|n| n.try_normalize()).collect();
    let units = units?;
    let edges = EdgeTable::build(mesh);
    // A repeated-vertex triangle has no edges in the table; with non-zero normals there is none.
    debug_assert!(!edges.edge_of_halfedge.contains(&NONE));
    // Per edge: its dihedral angle; `None` for an open or non-manifold edge.
    let angles: Option<Vec<f64>> = (0..edges.len() as u32)
        .into_par_iter()
        .map(|e| match *edges.halfedges_of(e) {
            [h0, h1] => {
                let (a, b) = (units[h0 as usize / 3], units[h1 as usize / 3]);
                Some(a.dot(b).clamp(-1.0, 1.0).acos())
            }
            _ => None,
        })
        .collect();
    let angles = angles?;
    let patch = patches(mesh, &edges, &angles);
    if !patches_are_planar(mesh, &normals, &patch) {
        return None;
    }
    let crease = angles
        .par_iter()
        .copied()
        .filter(|&a| a >= FLAT_ANGLE)
        .reduce(|| std::f64::consts::PI, f64::min);
    Some(crease.to_degrees())
}

/// The patch of every triangle: flood fill across the edges flatter than [`FLAT_ANGLE`].
fn patches(mesh: &Mesh, edges: &EdgeTable, angles: &[f64]) -> Vec<u32> {
    const UNSEEN: u32 = u32::MAX;
    let mut patch = vec![UNSEEN; mesh.triangles.len()];
    let mut stack = Vec::new();
    let mut next = 0;
    for seed in 0..patch.len() {
        if patch[seed] != UNSEEN {
            continue;
        }
        patch[seed] = next;
        stack.push(seed as u32);
        while let Some(t) = stack.pop() {
            for k in 0..3 {
                let e = edges.edge_of_halfedge[3 * t as usize + k];
                if angles[e as usize] >= FLAT_ANGLE {
                    continue;
                }
                for &h in edges.halfedges_of(e) {
                    let o = h as usize / 3;
                    if patch[o] == UNSEEN {
                        patch[o] = next;
                        stack.push(o as u32);
                    }
                }
            }
        }
        next += 1;
    }
    patch
}

/// Whether every patch's corners lie on its plane (area-weighted normal, mean offset of the
/// corners) within the remesher's tolerance: `1e-7` of the box diagonal, at least four `f32`
/// steps of the largest coordinate.
fn patches_are_planar(mesh: &Mesh, normals: &[DVec3], patch: &[u32]) -> bool {
    let count = patch.iter().max().map_or(0, |&p| p as usize + 1);
    let bb = mesh.bounding_box();
    let (lo, hi) = (bb.min.as_dvec3(), bb.max.as_dvec3());
    let big = lo.abs().max(hi.abs()).max_element();
    let tol = (1e-7 * (hi - lo).length()).max(4.0 * f64::from(f32::EPSILON) * big);
    let corners = |t: usize| mesh.triangles[t].map(|v| mesh.positions[v as usize].as_dvec3());
    let mut normal = vec![DVec3::ZERO; count];
    for (t, &p) in patch.iter().enumerate() {
        normal[p as usize] += normals[t];
    }
    let Some(normal) = normal
        .into_iter()
        .map(|n| n.try_normalize())
        .collect::<Option<Vec<DVec3>>>()
    else {
        return false;
    };
    let mut offset = vec![0.0; count];
    let mut corners_of = vec![0usize; count];
    for (t, &p) in patch.iter().enumerate() {
        let n = normal[p as usize];
        offset[p as usize] += corners(t).iter().map(|c| n.dot(*c)).sum::<f64>();
        corners_of[p as usize] += 3;
    }
    for (d, k) in offset.iter_mut().zip(&corners_of) {
        *d /= *k as f64;
    }
    patch.par_iter().enumerate().all(|(t, &p)| {
        let (n, d) = (normal[p as usize], offset[p as usize]);
        corners(t).iter().all(|c| (n.dot(*c) - d).abs() <= tol)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use solidtex_mesh::Vec3;
    use solidtex_mesh::primitives::{box_mesh, cylinder, uv_sphere};

    /// A box (tilted and moved too, in `f32`) is planar with 90° creases, a 64-segment
    /// cylinder (a prism) with its 5.6° turn between side faces, under the remesher's default
    /// feature angle; under the default feature angle (45°) a UV sphere is not, nor a 2 000-segment
    /// cylinder (0.18° per edge, under the flat angle, but its side is no plane); an open box
    /// is not proven planar.
    #[test]
    fn planar_parts_are_told_from_curved_ones() {
        let cube = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11);
        let c = planar_crease_deg(&cube).expect("planar");
        assert!((c - 90.0).abs() < 1e-6, "{c}");
        let mut tilted = cube.clone();
        let r = glam::Mat3::from_rotation_x(0.3) * glam::Mat3::from_rotation_z(0.7);
        for p in &mut tilted.positions {
            *p = r * *p + Vec3::splat(100.0);
        }
        let c = planar_crease_deg(&tilted).expect("tilted box planar");
        assert!((c - 90.0).abs() < 1e-3, "{c}");
        let prism = planar_crease_deg(&cylinder(10.0, 30.0, 64, 1)).expect("prism");
        assert!((prism - 5.625).abs() < 1e-3, "{prism}");
        // In `f32` some of its edges turn by more than the flat angle, so short runs of its
        // side faces are patches that pass the plane test; their creases (about 0.5°) are far
        // under any useful feature angle, so no remesh takes it for planar.
        let fine = planar_crease_deg(&cylinder(10.0, 30.0, 2000, 1));
        assert!(fine.is_none_or(|c| c < 1.0), "{fine:?}");
        // Its quads are plane trapezoids: piecewise planar, but with creases of at most 7.5°
        // between them (0.5° where f32 splits a thin quad at a pole).
        let sphere = planar_crease_deg(&uv_sphere(Vec3::ZERO, 10.0, 48, 24));
        assert!(sphere.is_none_or(|c| c < 8.0), "{sphere:?}");
        let mut open = cube.clone();
        open.triangles.pop();
        assert_eq!(planar_crease_deg(&open), None);
    }
}

//! Flat patches up to the `f32` rounding of the coordinates: edge-connected triangles that lie in
//! one plane to within a few float steps of the mesh's largest coordinate.
//!
//! The self-intersection removal re-triangulates a folded planar fan as a whole (`untangle`'s
//! flat disks). `solidtex_mesh::adjacency::flat_patches` joins only *exactly* coplanar
//! triangles, which a CAD face is only while it is axis-aligned: the shared vase turned 5° about
//! x (audit21 F15) or 33° (F14) had its top disc, a fan of 158 slivers folded over a non-convex
//! outline, cut into exactly coplanar fragments by the rounding of the turned file. The removal
//! then cut out only the fragments at the crossing pairs: on the 5° turn it left the rest of the
//! fold (two sheets a rounding apart, which the remesh then made cross: 89–139 pairs at the rim,
//! upright 0), on the 33° turn it cut a region whose re-fill moved the surface 1.3 mm (refused;
//! upright 0.11 mm). Joining at the rounding's scale gives every orientation the upright patch.

use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use solidtex_mesh::Mesh;
use solidtex_mesh::adjacency::{EdgeTable, degeneracy, flat_patches, patches_joined};

use crate::table::NONE;

/// Tolerance in float steps: a plane through corners rounded to `f32` leaves each corner within
/// about half a step of it; 4 steps leaves room for the plane's own error (the 4th point of a
/// pair is measured against the largest of its 4 triangles, so its barycentric coordinates are
/// within [−1, 1] and the error is at most a few corner errors).
const STEPS: f32 = 4.0;

/// Cosine of the largest angle between a fold's two normals and exactly opposite ones (8.1°).
const FOLD_COS: f64 = 0.99;

/// Largest distance (mm) from a common plane at which triangles still count as coplanar:
/// [`STEPS`] float steps (`f32::EPSILON` relative) of the largest coordinate magnitude of a
/// triangle's corner (unreferenced positions, which repair drops only at its end, would widen
/// it: a stray vertex far away made every near-flat edge a fold; session 24's review).
pub(crate) fn tolerance(mesh: &Mesh) -> f64 {
    let largest = mesh
        .triangles
        .iter()
        .flatten()
        .map(|&v| mesh.positions[v as usize].abs().max_element())
        .fold(0.0f32, f32::max);
    f64::from(STEPS * f32::EPSILON * largest)
}

/// Patch label per triangle (a triangle index of its patch; [`NONE`] for zero-area and
/// repeated-vertex triangles). Two proper triangles on a manifold edge are joined when their
/// four corners lie within `tol` of one plane; a patch so joined is kept only if all its
/// vertices lie within `tol` of its least-squares plane (a gently curved surface of small
/// triangles could otherwise chain into one "flat" patch), else its triangles fall back to the
/// exact patches. Exactly coplanar triangles are always joined, so the upright result is a
/// coarsening of `flat_patches`' at most, and unchanged where no face is off its axes.
pub(crate) fn near_flat_patches(mesh: &Mesh, edges: &EdgeTable, tol: f64) -> Vec<u32> {
    let mut label = patches_joined(mesh, edges, |t, opposite| {
        let [a, b, c] = mesh.corners_f64(t as usize);
        coplanar_within([a, b, c, mesh.positions[opposite as usize].as_dvec3()], tol)
    });
    let members = members(&label);
    let mut failed: Vec<&Vec<u32>> = members
        .values()
        .filter(|m| m.len() > 1 && !is_flat(mesh, m, tol))
        .collect();
    if failed.is_empty() {
        return label;
    }
    failed.sort_unstable();
    // Exact patches are subsets of the joined ones (their joins pass any positive `tol`), and
    // both label by a member triangle, so the labels cannot collide.
    let exact = flat_patches(mesh, edges);
    for m in failed {
        for &t in m {
            label[t as usize] = exact[t as usize];
        }
    }
    label
}

/// The triangles of each patch label (`NONE` left out).
pub(crate) fn members(label: &[u32]) -> FxHashMap<u32, Vec<u32>> {
    let mut members: FxHashMap<u32, Vec<u32>> = FxHashMap::default();
    for (t, &p) in label.iter().enumerate() {
        if p != NONE {
            members.entry(p).or_default().push(t as u32);
        }
    }
    members
}

/// [`folds`] of `mesh` at its own [`tolerance`].
pub(crate) fn folds_of(mesh: &Mesh) -> Vec<[u32; 2]> {
    folds(mesh, &EdgeTable::build(mesh), tolerance(mesh))
}

/// Folds of flat faces: the pairs of proper triangles across a manifold edge whose four corners
/// lie within `tol` of one plane and whose normals point opposite ways. On a consistently
/// oriented surface two such triangles lie on the same side of their edge, one over the other:
/// a zero-thickness overlap. Upright (exactly coplanar) the exact intersection test counts it;
/// on a turned part the rounding puts one a fraction of a float step above or below the other,
/// and the test sees nothing (the folded prism of the tests turned 33° has no intersecting pair
/// left), yet a remesh of the fold crosses itself. Sorted, each pair `[lo, hi]`.
pub(crate) fn folds(mesh: &Mesh, edges: &EdgeTable, tol: f64) -> Vec<[u32; 2]> {
    let tris = &mesh.triangles;
    let mut out: Vec<[u32; 2]> = edges
        .manifold_pairs()
        .filter_map(|(h1, h2)| {
            let (t1, t2) = (h1 / 3, h2 / 3);
            let (n1, n2) = (
                mesh.triangle_normal_f64(t1 as usize),
                mesh.triangle_normal_f64(t2 as usize),
            );
            // Cheap filter first: most edges are far from folded. Nearly opposite normals, not
            // just opposite-ish: four corners within `tol` of one plane make two triangles'
            // normals parallel only to within about `tol / height`, and a needle whose height
            // is near `tol` may point anywhere (session 24's audit: 334 needles of the spur
            // gear, upright, at 15°–105° to their neighbours, were taken for folds).
            if n1.dot(n2) > -FOLD_COS * n1.length() * n2.length()
                || degeneracy(mesh, t1 as usize).is_some()
                || degeneracy(mesh, t2 as usize).is_some()
            {
                return None;
            }
            let [a, b, c] = mesh.corners_f64(t1 as usize);
            let d =
                mesh.positions[tris[t2 as usize][((h2 % 3 + 2) % 3) as usize] as usize].as_dvec3();
            coplanar_within([a, b, c, d], tol).then_some([t1.min(t2), t1.max(t2)])
        })
        .collect();
    out.sort_unstable();
    out
}

/// Whether the four points lie within `tol` of one plane: the plane of the largest of the four
/// triangles they span, which keeps the fourth point's barycentric coordinates within [−1, 1]
/// (so a sliver's ill-defined plane is never the reference).
fn coplanar_within(p: [DVec3; 4], tol: f64) -> bool {
    let (mut best, mut normal, mut rest) = (0.0, DVec3::ZERO, 0);
    for skip in 0..4 {
        // The other three corners, in order (called once per edge of the mesh: no allocation).
        let [q0, q1, q2] = [1, 2, 3].map(|k| p[(skip + k) % 4]);
        let n = (q1 - q0).cross(q2 - q0);
        if n.length_squared() > best {
            (best, normal, rest) = (n.length_squared(), n, skip);
        }
    }
    if best == 0.0 {
        return true;
    }
    let base = p[if rest == 0 { 1 } else { 0 }];
    (p[rest] - base).dot(normal).abs() <= tol * best.sqrt()
}

/// Whether every vertex of the triangles `patch` lies within `tol` of their least-squares plane
/// (fitted as a height over the plane of the patch's largest triangle).
fn is_flat(mesh: &Mesh, patch: &[u32], tol: f64) -> bool {
    let mut vertices: Vec<u32> = patch
        .iter()
        .flat_map(|&t| mesh.triangles[t as usize])
        .collect();
    vertices.sort_unstable();
    vertices.dedup();
    let pts: Vec<DVec3> = vertices
        .iter()
        .map(|&v| mesh.positions[v as usize].as_dvec3())
        .collect();
    let n0 = patch
        .iter()
        .map(|&t| mesh.triangle_normal_f64(t as usize))
        .max_by(|a, b| a.length_squared().total_cmp(&b.length_squared()))
        .map_or(DVec3::Z, |n| n.normalize());
    let (e1, e2) = n0.any_orthonormal_pair();
    let c = pts.iter().sum::<DVec3>() / pts.len() as f64;
    let local: Vec<DVec3> = pts
        .iter()
        .map(|p| {
            let d = *p - c;
            DVec3::new(d.dot(e1), d.dot(e2), d.dot(n0))
        })
        .collect();
    // Normal equations of w = a·u + b·v + k (centred, so k is small but kept).
    let (mut m, mut r) = ([[0.0f64; 3]; 3], [0.0f64; 3]);
    for q in &local {
        let row = [q.x, q.y, 1.0];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += row[i] * row[j];
            }
            r[i] += row[i] * q.z;
        }
    }
    let mat = glam::DMat3::from_cols_array_2d(&m);
    if mat.determinant() == 0.0 {
        return false;
    }
    let [a, b, k] = (mat.inverse() * DVec3::from(r)).to_array();
    let scale = (1.0 + a * a + b * b).sqrt();
    local
        .iter()
        .all(|q| (q.z - (a * q.x + b * q.y + k)).abs() <= tol * scale)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn four_points_off_a_sliver_plane_are_judged_on_the_largest_triangle() {
        // A sliver (0, 1, 2) 100 mm long and 1e-3 mm high, and a point 50 mm to the side:
        // in the plane z = 0 up to 1e-7, while the sliver's own plane is tilted by 1e-4 and
        // passes 5e-3 mm from the fourth point.
        let p = [
            DVec3::ZERO,
            DVec3::new(100.0, 0.0, 0.0),
            DVec3::new(50.0, 1e-3, 1e-7),
            DVec3::new(50.0, 50.0, 0.0),
        ];
        assert!(coplanar_within(p, 1e-6));
        let mut q = p;
        q[2].z = 1e-5;
        assert!(!coplanar_within(q, 1e-6));
    }

    #[test]
    fn a_fold_within_the_rounding_is_found_and_a_ridge_is_not() {
        // Two triangles on the edge (0, 1): (0, 1, 2) faces +z; (1, 0, 3) with its apex on the
        // same side faces −z (folded onto it) when 3 lies in the plane up to `dz`.
        let fold = |dz: f32| {
            let m = Mesh::new(
                vec![
                    Vec3::ZERO,
                    Vec3::new(10.0, 0.0, 0.0),
                    Vec3::new(5.0, 5.0, 0.0),
                    Vec3::new(4.0, 3.0, dz),
                ],
                vec![[0, 1, 2], [1, 0, 3]],
            );
            folds(&m, &EdgeTable::build(&m), 1e-5)
        };
        assert_eq!(fold(0.0), vec![[0, 1]]);
        assert_eq!(fold(5e-6), vec![[0, 1]]);
        assert!(fold(1e-3).is_empty(), "a sharp fin, not a flat fold");
        // Apex on the other side: a flat continuation, not a fold.
        let m = Mesh::new(
            vec![
                Vec3::ZERO,
                Vec3::new(10.0, 0.0, 0.0),
                Vec3::new(5.0, 5.0, 0.0),
                Vec3::new(4.0, -3.0, 0.0),
            ],
            vec![[0, 1, 2], [1, 0, 3]],
        );
        assert!(folds(&m, &EdgeTable::build(&m), 1e-5).is_empty());
    }

    /// Session 24's audit: the upright spur gear's needles (heights near the tolerance) next to
    /// proper triangles, their four corners within `tol` of one plane and their normals 15°–105°
    /// off opposite, were taken for 334 folds and warned about. A needle folded back over the
    /// edge (0, 1), its apex 1e-5 from the edge in the plane and 6e-6 off it (within `tol` =
    /// 1e-5): normals 31° off opposite, not a fold; the apex 1e-7 off the plane: 0.6°, a fold;
    /// and 10° and 5° off, either side of the bound.
    #[test]
    fn a_needle_within_the_rounding_is_not_a_fold_unless_it_faces_back() {
        let pair = |apex: Vec3| {
            let m = Mesh::new(
                vec![
                    Vec3::ZERO,
                    Vec3::new(10.0, 0.0, 0.0),
                    Vec3::new(5.0, 5.0, 0.0),
                    apex,
                ],
                vec![[0, 1, 2], [1, 0, 3]],
            );
            let normal = |t: usize| m.triangle_normal_f64(t).normalize();
            (
                folds(&m, &EdgeTable::build(&m), 1e-5),
                normal(0).dot(normal(1)),
            )
        };
        let (found, cos) = pair(Vec3::new(4.0, 1e-5, 6e-6));
        assert!(found.is_empty() && cos > -0.9, "{found:?} {cos}");
        let (found, cos) = pair(Vec3::new(4.0, 1e-5, 1e-7));
        assert!(found == vec![[0, 1]] && cos < -0.99, "{found:?} {cos}");
        // Either side of the 8.1° bound: 10° off is not a fold, 5° off is.
        let (found, cos) = pair(Vec3::new(4.0, 1e-5, 1.76e-6));
        assert!(
            found.is_empty() && (-0.99..-0.98).contains(&cos),
            "{found:?} {cos}"
        );
        let (found, cos) = pair(Vec3::new(4.0, 1e-5, 8.7e-7));
        assert!(found == vec![[0, 1]] && cos < -0.995, "{found:?} {cos}");
    }

    /// The tolerance is the triangles' corners' (repair drops unreferenced positions only at its
    /// end): a stray vertex 1e5 mm away must not widen it.
    #[test]
    fn the_tolerance_ignores_unreferenced_vertices() {
        let mut m = Mesh::new(
            vec![Vec3::ZERO, Vec3::X * 10.0, Vec3::Y * 10.0],
            vec![[0, 1, 2]],
        );
        let tol = tolerance(&m);
        assert!(tol > 0.0 && tol < 1e-5, "{tol}");
        m.positions.push(Vec3::splat(1e5));
        assert_eq!(tolerance(&m), tol);
    }

    #[test]
    fn a_gently_curved_strip_is_not_one_flat_patch() {
        // A strip of 200 triangles, 0.1 mm wide and 10 mm long, along a circle of radius
        // 1000 mm: every edge pair is coplanar within 1e-5 mm, the strip is 0.0125 mm deep.
        let r = 1000.0f64;
        let mut positions = Vec::new();
        for i in 0..=100 {
            let a = i as f64 * 0.1 / r;
            for y in [0.0, 0.1] {
                positions.push(Vec3::new(
                    (r * a.sin()) as f32,
                    y,
                    (r * (1.0 - a.cos())) as f32,
                ));
            }
        }
        let mut tris = Vec::new();
        for i in 0..100u32 {
            let (a, b, c, d) = (2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3);
            tris.push([a, c, b]);
            tris.push([b, c, d]);
        }
        let mesh = Mesh::new(positions, tris);
        let edges = EdgeTable::build(&mesh);
        let label = near_flat_patches(&mesh, &edges, 1e-4);
        let largest = (0..mesh.triangle_count())
            .map(|t| label.iter().filter(|&&l| l == label[t]).count())
            .max()
            .unwrap();
        assert!(largest < 20, "a patch of {largest} triangles");
        // Flat, the same strip is one patch.
        let flat = Mesh::new(
            mesh.positions
                .iter()
                .map(|p| Vec3::new(p.x, p.y, 0.0))
                .collect(),
            mesh.triangles.clone(),
        );
        let label = near_flat_patches(&flat, &EdgeTable::build(&flat), 1e-4);
        assert!(label.iter().all(|&l| l == label[0]));
    }
}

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
use solidtex_mesh::adjacency::{EdgeTable, NONE, UnionFind};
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
    let cos_flat = FLAT_ANGLE.cos();
    // Per edge: the clamped dot product of its faces' unit normals; `None` for an open or
    // non-manifold edge.
    let dot = |e: u32| match *edges.halfedges_of(e) {
        [h0, h1] => Some(
            units[h0 as usize / 3]
                .dot(units[h1 as usize / 3])
                .clamp(-1.0, 1.0),
        ),
        _ => None,
    };
    let crease: Option<Vec<bool>> = (0..edges.len() as u32)
        .into_par_iter()
        .map(|e| dot(e).map(|d| is_crease(d, cos_flat)))
        .collect();
    let crease = crease?;
    let patch = patches(mesh, &edges, &crease);
    if !patches_are_planar(mesh, &normals, &patch) {
        return None;
    }
    // The smallest crease angle. `acos` decreases with a slope of at least 1 in magnitude, so
    // it is the angle of the largest crease dot, and a dot more than `DOT_BAND` under that one
    // has an angle larger by more than `acos`'s rounding: taking the `acos` of the dots within
    // the band only gives the minimum of every crease's `acos` exactly (one `acos` per edge
    // was ~13 M calls at 8.86 M triangles).
    let crease_dots = || {
        (0..edges.len() as u32)
            .into_par_iter()
            .filter(|&e| crease[e as usize])
            .filter_map(dot)
    };
    let top = crease_dots().reduce(|| f64::NEG_INFINITY, f64::max);
    let smallest = crease_dots()
        .filter(|&d| d >= top - DOT_BAND)
        .map(f64::acos)
        .reduce(|| std::f64::consts::PI, f64::min);
    Some(smallest.to_degrees())
}

/// Dot products of unit normals this close to `cos(FLAT_ANGLE)` (or to the largest crease dot)
/// get their `acos` taken: farther off, the comparison of the dots decides as the angles would
/// (`|d acos(x) / dx| ≥ 1`, and `acos` and `cos` round to well under 1e-15).
const DOT_BAND: f64 = 1e-12;

/// Whether an edge whose faces' unit normals have dot product `dot` (in `[-1, 1]`) turns by at
/// least [`FLAT_ANGLE`], as `dot.acos() >= FLAT_ANGLE` decides, with one comparison away from
/// the limit (`cos_flat` is `FLAT_ANGLE.cos()`).
fn is_crease(dot: f64, cos_flat: f64) -> bool {
    if (dot - cos_flat).abs() > DOT_BAND {
        dot < cos_flat
    } else {
        dot.acos() >= FLAT_ANGLE
    }
}

/// The patch of every triangle: the components of the triangles joined across the edges that
/// are not creases (flatter than [`FLAT_ANGLE`]), numbered in the order of their first triangle.
/// Union–find over the edges in order (each root the component's first triangle) rather than a
/// flood fill from each seed: the edges are read in memory order, and the flood's random reads
/// of the edge table were most of this test's time at 8.86 M triangles. Every edge is manifold
/// here (two half-edges).
fn patches(mesh: &Mesh, edges: &EdgeTable, crease: &[bool]) -> Vec<u32> {
    let n = mesh.triangles.len();
    let mut sets = UnionFind::new(n);
    for (e, _) in crease.iter().enumerate().filter(|(_, c)| !**c) {
        if let [h0, h1] = *edges.halfedges_of(e as u32) {
            sets.union(h0 / 3, h1 / 3);
        }
    }
    let mut patch = vec![0u32; n];
    let mut next = 0;
    for t in 0..n as u32 {
        let r = sets.find(t);
        patch[t as usize] = if r == t {
            next += 1;
            next - 1
        } else {
            patch[r as usize]
        };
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

    /// The test as it was before session 20, one `acos` per edge: the oracle.
    fn one_acos_per_edge(mesh: &Mesh) -> Option<f64> {
        let normals: Vec<DVec3> = (0..mesh.triangles.len())
            .map(|t| mesh.triangle_normal_f64(t))
            .collect();
        let units: Vec<DVec3> = normals
            .iter()
            .map(|n| n.try_normalize())
            .collect::<Option<_>>()?;
        let edges = EdgeTable::build(mesh);
        let angles: Vec<f64> = (0..edges.len() as u32)
            .map(|e| match *edges.halfedges_of(e) {
                [h0, h1] => Some(
                    units[h0 as usize / 3]
                        .dot(units[h1 as usize / 3])
                        .clamp(-1.0, 1.0)
                        .acos(),
                ),
                _ => None,
            })
            .collect::<Option<_>>()?;
        let patch = flood_fill(mesh, &edges, &angles);
        assert_eq!(
            patch,
            patches(
                mesh,
                &edges,
                &angles.iter().map(|&a| a >= FLAT_ANGLE).collect::<Vec<_>>()
            )
        );
        if !patches_are_planar(mesh, &normals, &patch) {
            return None;
        }
        let smallest = angles
            .iter()
            .copied()
            .filter(|&a| a >= FLAT_ANGLE)
            .fold(std::f64::consts::PI, f64::min);
        Some(smallest.to_degrees())
    }

    /// The patches as they were found before session 20: a flood fill from every unseen
    /// triangle in order across the edges flatter than the flat angle.
    fn flood_fill(mesh: &Mesh, edges: &EdgeTable, angles: &[f64]) -> Vec<u32> {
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

    /// A closed 20 × 10 × 10 block whose top is two planes meeting along a ridge at x = 10
    /// under the dihedral angle `ridge` (radians).
    fn tent(ridge: f64) -> Mesh {
        let z = (10.0 + 10.0 * (ridge / 2.0).tan()) as f32;
        let positions = [
            [0.0, 0.0, 0.0],
            [20.0, 0.0, 0.0],
            [20.0, 10.0, 0.0],
            [0.0, 10.0, 0.0],
            [0.0, 0.0, 10.0],
            [20.0, 0.0, 10.0],
            [20.0, 10.0, 10.0],
            [0.0, 10.0, 10.0],
            [10.0, 0.0, z],
            [10.0, 10.0, z],
        ]
        .map(Vec3::from_array)
        .to_vec();
        let triangles = vec![
            [0, 3, 2],
            [0, 2, 1],
            [4, 8, 9],
            [4, 9, 7],
            [8, 5, 6],
            [8, 6, 9],
            [0, 1, 5],
            [0, 5, 8],
            [0, 8, 4],
            [3, 7, 9],
            [3, 9, 6],
            [3, 6, 2],
            [0, 4, 7],
            [0, 7, 3],
            [1, 2, 6],
            [1, 6, 5],
        ];
        Mesh::new(positions, triangles)
    }

    /// Bit for bit the answers of one `acos` per edge: on the parts above, and on a ridge just
    /// over the flat angle (a crease between two planar patches: its angle is the answer) and
    /// just under it (one patch across the ridge, not plane: not planar).
    #[test]
    fn the_answers_are_those_of_one_acos_per_edge() {
        let over = tent(FLAT_ANGLE * 1.001);
        let got = planar_crease_deg(&over).expect("ridge over the flat angle");
        assert!(
            (got - (FLAT_ANGLE * 1.001).to_degrees()).abs() < 1e-4,
            "{got}"
        );
        assert_eq!(planar_crease_deg(&tent(FLAT_ANGLE * 0.999)), None);
        let mut open = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 3);
        open.triangles.pop();
        let mut tilted = box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11);
        let r = glam::Mat3::from_rotation_x(0.3) * glam::Mat3::from_rotation_z(0.7);
        for p in &mut tilted.positions {
            *p = r * *p + Vec3::splat(100.0);
        }
        let meshes = [
            over,
            tent(FLAT_ANGLE * 0.999),
            tent(0.3),
            box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11),
            tilted,
            cylinder(10.0, 30.0, 64, 1),
            cylinder(10.0, 30.0, 2000, 1),
            uv_sphere(Vec3::ZERO, 10.0, 48, 24),
            open,
        ];
        for (i, m) in meshes.iter().enumerate() {
            let (got, want) = (planar_crease_deg(m), one_acos_per_edge(m));
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "mesh {i}");
        }
    }

    /// The crease rule is `acos(dot) >= FLAT_ANGLE` on every dot around the limit, ulp by ulp
    /// across the band where `acos` decides and beyond it.
    #[test]
    fn the_crease_rule_is_the_angle_rule() {
        let cos_flat = FLAT_ANGLE.cos();
        let step = |x: f64, k: i64| f64::from_bits((x.to_bits() as i64 + k) as u64);
        let band_ulps = (DOT_BAND / (step(cos_flat, 1) - cos_flat)) as i64;
        let near = (-3000..=3000).map(|k| step(cos_flat, k));
        let edges = [-1, 0, 1]
            .into_iter()
            .flat_map(|j| [-band_ulps, band_ulps].map(|b| step(cos_flat, b + j)));
        let far = [-1.0, -0.5, 0.0, 0.5, 0.9999, 1.0];
        let (mut creases, mut flats) = (0, 0);
        for d in near.chain(edges).chain(far) {
            let want = d.acos() >= FLAT_ANGLE;
            assert_eq!(is_crease(d, cos_flat), want, "{d:e}");
            if want {
                creases += 1;
            } else {
                flats += 1;
            }
        }
        assert!(creases > 3000 && flats > 3000, "{creases} {flats}");
    }
}

//! Hole filling: small holes are filled (closed, oriented, the expected volume, patches refined
//! towards the loop's edge length), large ones refused naming their size and a vertex.

mod common;

use common::*;
use solidtex_mesh::{Mesh, NoProgress, Vec3, primitives};
use solidtex_repair::{RepairError, RepairParams, repair};

/// One missing facet (a 3-edge hole, or a plane 4-edge one) has one filling, the facet: it is
/// filled whatever its size (here 7.07 mm across, beyond the 5 mm default diameter), flat, with
/// exactly the missing volume back. A loop of five edges that size is still refused.
#[test]
fn a_missing_facet_is_filled_whatever_its_size() {
    let mut m = cube();
    m.triangles.remove(7);
    assert_eq!(open_edges(&m), 3);
    let (out, r) = run(&m).unwrap();
    assert!(closed_and_consistent(&out));
    assert_eq!(r.holes_filled.len(), 1);
    assert_eq!(r.holes_filled[0].edges, 3);
    assert!(r.holes_filled[0].diameter > 7.0);
    assert!(
        rel(out.signed_volume(), 8000.0) < 1e-6,
        "volume {}",
        out.signed_volume()
    );
    assert_eq!(out.triangle_count(), cube().triangle_count());
    // Both triangles of one grid cell: a plane quadrilateral.
    let shares_edge = |a: &[u32; 3], b: &[u32; 3]| a.iter().filter(|v| b.contains(v)).count() == 2;
    let full = cube();
    let t = full.triangles[7];
    let (_, &pair) = (full.triangles.iter().enumerate())
        .find(|&(u, x)| u != 7 && shares_edge(x, &t))
        .unwrap();
    let mut quad = full.clone();
    quad.triangles.retain(|x| *x != t && *x != pair);
    assert_eq!(open_edges(&quad), 4);
    let (out, r) = run(&quad).unwrap();
    assert!(closed_and_consistent(&out));
    assert_eq!(r.holes_filled[0].edges, 4);
    assert!(rel(out.signed_volume(), 8000.0) < 1e-6);
    // One more triangle beside the hole: a 5-edge loop over 7 mm across is beyond the limit.
    let mut five = quad.clone();
    let u = (0..five.triangles.len())
        .find(|&u| shares_edge(&five.triangles[u], &t) || shares_edge(&five.triangles[u], &pair))
        .unwrap();
    five.triangles.remove(u);
    assert_eq!(open_edges(&five), 5);
    assert!(matches!(
        run(&five),
        Err(RepairError::HoleTooLarge { edges: 5, .. })
    ));
}

/// A lone facet, or a flat sheet (one face of the cube, open), is a surface, not a solid: its
/// outline would pass as a missing facet or a small hole, and filling it would back the sheet
/// with a reversed copy (zero volume, every triangle against its twin). Refused as a flat sheet,
/// naming its size; a bent sheet (two faces of the cube) is not flat and gets the hole rule.
#[test]
fn an_open_flat_sheet_is_refused_as_a_surface_not_filled() {
    let facet = Mesh::new(
        vec![
            Vec3::ZERO,
            Vec3::new(10.0, 0.0, 0.0),
            Vec3::new(0.0, 10.0, 0.0),
        ],
        vec![[0, 1, 2]],
    );
    let err = run(&facet).unwrap_err();
    assert!(
        matches!(
            err,
            RepairError::FlatSheet {
                triangles: 1,
                edges: 3,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("open flat sheet"), "{err}");
    assert!(err.to_string().contains("not a solid"), "{err}");
    // The cube's z = 0 face alone (its triangles with every corner at z = 0): refused as a
    // sheet before the hole limits, which its 28 mm outline would exceed.
    let full = cube();
    let on_face = |t: &[u32; 3], axis: usize, at: f32| {
        t.iter().all(|&v| full.positions[v as usize][axis] == at)
    };
    let mut sheet = full.clone();
    sheet.triangles.retain(|t| on_face(t, 2, 0.0));
    let face_triangles = sheet.triangle_count();
    assert!(face_triangles > 2);
    assert!(matches!(
        run(&sheet),
        Err(RepairError::FlatSheet { triangles, .. }) if triangles == face_triangles
    ));
    // Two faces meeting at an edge: not in one plane, so the hole rule applies instead.
    let mut bent = full.clone();
    bent.triangles
        .retain(|t| on_face(t, 2, 0.0) || on_face(t, 0, 0.0));
    assert!(matches!(run(&bent), Err(RepairError::HoleTooLarge { .. })));
}

/// A UV sphere whose north-pole fan (`segments` triangles) is removed: a planar loop.
fn sphere_with_pole_hole(segments: u32) -> (Mesh, f64) {
    let full = primitives::uv_sphere(Vec3::ZERO, 15.0, segments, 16);
    let mut m = full.clone();
    m.triangles.retain(|t| !t.contains(&0));
    // The removed fan is a pyramid over the planar ring polygon: the flat fill loses exactly it.
    let ring: Vec<_> = (1..=segments)
        .map(|i| full.positions[i as usize].as_dvec3())
        .collect();
    let apex = full.positions[0].as_dvec3();
    let c = ring.iter().copied().sum::<glam::DVec3>() / ring.len() as f64;
    let pyramid: f64 = (0..ring.len())
        .map(|i| {
            (ring[i] - apex)
                .dot((ring[(i + 1) % ring.len()] - apex).cross(c - apex))
                .abs()
                / 6.0
        })
        .sum();
    (m, full.signed_volume() - pyramid)
}

#[test]
fn sphere_with_20_edge_hole_is_filled_refined_and_closed() {
    let (m, expected) = sphere_with_pole_hole(20);
    let params = RepairParams {
        max_hole_diameter: 10.0,
        ..RepairParams::default()
    };
    let (out, r) = repair(&m, &params, &NoProgress).unwrap();
    assert!(closed_and_consistent(&out));
    assert_eq!(degenerate_count(&out), 0);
    let h = &r.holes_filled[0];
    assert_eq!((r.holes_filled.len(), h.edges, h.method), (1, 20, "cdt"));
    assert!(h.vertices_added > 5, "refined patch expected, got {h:?}");
    assert!(
        rel(out.signed_volume(), expected) < 1e-5,
        "{} vs {expected}",
        out.signed_volume()
    );
    // Patch edges approach the loop's mean edge length: no fan of slivers.
    let patch_tris: Vec<[u32; 3]> = out
        .triangles
        .iter()
        .copied()
        .filter(|t| t.iter().all(|&v| out.positions[v as usize].z > 14.0))
        .collect();
    assert_eq!(patch_tris.len(), h.triangles);
    let (mut sum, mut cnt, mut min_angle) = (0.0f64, 0usize, 180.0f64);
    for t in &patch_tris {
        let p = t.map(|v| out.positions[v as usize].as_dvec3());
        for k in 0..3 {
            let (a, b, c) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
            sum += a.distance(b);
            cnt += 1;
            min_angle = min_angle.min((b - a).angle_between(c - a).to_degrees());
        }
    }
    let mean = sum / cnt as f64;
    assert!(
        mean > 0.6 * h.mean_edge as f64 && mean < 1.5 * h.mean_edge as f64,
        "mean {mean} vs {}",
        h.mean_edge
    );
    assert!(min_angle > 15.0, "min angle {min_angle}");
}

#[test]
fn non_planar_hole_on_the_side_of_a_sphere_is_filled() {
    let full = primitives::uv_sphere(Vec3::ZERO, 15.0, 32, 16);
    let mut m = full.clone();
    // Remove the triangles whose centroid lies within ~12° of +x: a curved, non-planar hole.
    m.triangles.retain(|t| {
        let c = t.iter().map(|&v| m.positions[v as usize]).sum::<Vec3>() / 3.0;
        c.normalize().x < 0.978
    });
    let removed = full.triangle_count() - m.triangle_count();
    assert!(removed >= 4);
    let params = RepairParams {
        max_hole_diameter: 12.0,
        ..RepairParams::default()
    };
    let (out, r) = repair(&m, &params, &NoProgress).unwrap();
    assert!(closed_and_consistent(&out));
    assert_eq!(degenerate_count(&out), 0);
    assert_eq!(r.holes_filled.len(), 1);
    // The membrane lies inside the sphere but outside the hole's chord planes: volume between.
    let v = out.signed_volume();
    assert!(
        v <= full.signed_volume() && v > 0.995 * full.signed_volume(),
        "{v}"
    );
}

#[test]
fn huge_hole_is_refused_naming_its_size_and_a_vertex() {
    let mut m = cube();
    // Remove the whole z = 20 face: a 16-edge loop 28 mm across.
    m.triangles
        .retain(|t| !t.iter().all(|&v| m.positions[v as usize].z == 20.0));
    let err = run(&m).unwrap_err();
    let msg = err.to_string();
    match err {
        RepairError::HoleTooLarge {
            edges,
            diameter,
            position,
            ..
        } => {
            assert_eq!(edges, 16);
            assert!((diameter - 20.0 * 2f32.sqrt()).abs() < 1e-3);
            assert_eq!(position.z, 20.0);
        }
        other => panic!("{other:?}"),
    }
    assert!(
        msg.contains("16 boundary edges")
            && msg.contains("`max_hole_edges` = 64")
            && msg.contains("`max_hole_diameter` = 5 mm")
            && msg.contains("20]"),
        "{msg}"
    );
    // With larger limits it is filled (flat, exactly the missing volume back).
    let p = RepairParams {
        max_hole_diameter: 30.0,
        ..RepairParams::default()
    };
    let (out, _) = repair(&m, &p, &NoProgress).unwrap();
    assert!(closed_and_consistent(&out));
    assert!(rel(out.signed_volume(), 8000.0) < 1e-6);
}

#[test]
fn holes_are_left_open_when_filling_is_off() {
    let mut m = cube();
    m.triangles.remove(7);
    let p = RepairParams {
        fill_holes: false,
        ..RepairParams::default()
    };
    let (out, r) = repair(&m, &p, &NoProgress).unwrap();
    assert_eq!(open_edges(&out), 3);
    assert!(r.holes_filled.is_empty());
}

#[test]
fn cap_on_the_rim_of_a_hole_is_removed_after_the_fill() {
    // The cap's long edge a–b borders a hole (its neighbour is missing): no flip is possible
    // until the hole's patch is there to flip against.
    let mut m = cap_at(0.5);
    let [a, b, _] = cube().triangles[0];
    let neighbour = m
        .triangles
        .iter()
        .position(|t| {
            t.contains(&a)
                && t.contains(&b)
                && t.len() == 3
                && !t.contains(&(m.positions.len() as u32 - 1))
        })
        .unwrap();
    m.triangles.remove(neighbour);
    let p = RepairParams {
        max_hole_diameter: 10.0,
        ..RepairParams::default()
    };
    let (out, r) = repair(&m, &p, &NoProgress).unwrap();
    assert_eq!(r.holes_filled.len(), 1);
    assert_eq!(degenerate_count(&out), 0);
    assert!(closed_and_consistent(&out));
    assert!(rel(out.signed_volume(), 8000.0) < 1e-6);
    // With filling off the cap cannot be removed, and that is said.
    let p = RepairParams {
        fill_holes: false,
        ..RepairParams::default()
    };
    let err = repair(&m, &p, &NoProgress).unwrap_err();
    assert!(
        matches!(err, RepairError::DegenerateUnresolved { remaining: 1, .. }),
        "{err}"
    );
    // The refusal names the triangle's area and the parameter that makes it degenerate
    // (audit21 F11).
    let RepairError::DegenerateUnresolved { area, .. } = err else {
        unreachable!()
    };
    assert!(area < 1e-9 * 8000.0, "{area}");
    assert!(
        err.to_string().contains(&format!(
            "(area {area:.3e} mm², degenerate when at most `degenerate_area_ratio`"
        )),
        "{err}"
    );
}

#[test]
fn hole_wrapping_round_a_cylinder_uses_the_3d_fallback_and_closes() {
    // 270° of the side of a cylinder, one stack tall: the loop does not project simply onto
    // any plane.
    let full = primitives::cylinder(5.0, 10.0, 24, 5);
    let mut m = full.clone();
    m.triangles.retain(|t| {
        let c = t.iter().map(|&v| m.positions[v as usize]).sum::<Vec3>() / 3.0;
        let on_side = (c.x * c.x + c.y * c.y).sqrt() > 4.5;
        let phi = c.y.atan2(c.x).rem_euclid(std::f32::consts::TAU);
        !(on_side && c.z > 4.0 && c.z < 6.0 && phi < 1.5 * std::f32::consts::PI)
    });
    let p = RepairParams {
        max_hole_diameter: 20.0,
        ..RepairParams::default()
    };
    let (out, r) = repair(&m, &p, &NoProgress).unwrap();
    assert_eq!(r.holes_filled.len(), 1);
    let h = &r.holes_filled[0];
    assert_eq!(h.method, "min_area", "{h:?}");
    assert!(closed_and_consistent(&out));
    assert_eq!(degenerate_count(&out), 0);
    assert_eq!(r.self_intersecting_pairs, Some(0));
    let v = out.signed_volume();
    assert!(
        v > 0.5 * full.signed_volume() && v < 1.0001 * full.signed_volume(),
        "{v}"
    );
}

/// A UV sphere without two triangles that share only their vertex `v`: two holes touching at
/// a corner, so `v` joins two fans (audit15 C1: refused as a "non-manifold vertex" before).
fn sphere_with_pinched_holes() -> (Mesh, Mesh, Vec3) {
    let full = primitives::uv_sphere(Vec3::ZERO, 15.0, 24, 12);
    let v = full.triangles[100][0];
    let fan: Vec<usize> = (0..full.triangles.len())
        .filter(|&t| full.triangles[t].contains(&v))
        .collect();
    let (a, b) = (fan.iter())
        .flat_map(|&a| fan.iter().map(move |&b| (a, b)))
        .find(|&(a, b)| a < b && shared_vertices(&full, a, b) == 1)
        .expect("two fan triangles that share only v");
    let mut m = full.clone();
    m.triangles = (0..full.triangles.len())
        .filter(|&t| t != a && t != b)
        .map(|t| full.triangles[t])
        .collect();
    let at = full.positions[v as usize];
    (full, m, at)
}

#[test]
fn holes_touching_at_a_corner_are_filled() {
    let (full, m, at) = sphere_with_pinched_holes();
    assert_eq!(open_edges(&m), 6);
    let (out, r) = run(&m).unwrap();
    assert!(closed_and_consistent(&out));
    assert_eq!(r.holes_filled.len(), 2, "{:?}", r.holes_filled);
    assert!(r.holes_filled.iter().all(|h| h.edges == 3));
    assert_eq!(out.triangle_count(), full.triangle_count());
    assert!(rel(out.signed_volume(), full.signed_volume()) < 1e-6);

    // Three holes round a facet that they leave joined to the rest by its corners only.
    let (t, around): (usize, Vec<usize>) = (100..full.triangles.len())
        .map(|t| {
            let edge_neighbours = (0..full.triangles.len())
                .filter(|&u| u != t && shared_vertices(&full, t, u) == 2)
                .collect::<Vec<_>>();
            (t, edge_neighbours)
        })
        .find(|(_, n)| n.len() == 3)
        .unwrap();
    assert!((0..3).all(|i| shared_vertices(&full, around[i], around[(i + 1) % 3]) == 1));
    let mut island = full.clone();
    island.triangles = (0..full.triangles.len())
        .filter(|u| !around.contains(u))
        .map(|u| full.triangles[u])
        .collect();
    assert_eq!(open_edges(&island), 9, "round triangle {t}");
    let (out, r) = run(&island).unwrap();
    assert!(closed_and_consistent(&out));
    assert_eq!(r.holes_filled.len(), 3, "{:?}", r.holes_filled);
    assert_eq!(out.triangle_count(), full.triangle_count());
    assert!(rel(out.signed_volume(), full.signed_volume()) < 1e-6);

    // Filling off: refused, and the message says the open edges meet there.
    let off = RepairParams {
        fill_holes: false,
        ..RepairParams::default()
    };
    let err = repair(&m, &off, &NoProgress).unwrap_err();
    assert!(
        matches!(err, RepairError::NonManifoldVertex { fans: 2, open_edges: 4, position, .. } if position == at),
        "{err}"
    );
    assert!(err.to_string().contains("4 open edges meet there"), "{err}");
}

fn shared_vertices(m: &Mesh, a: usize, b: usize) -> usize {
    (m.triangles[a].iter())
        .filter(|x| m.triangles[b].contains(x))
        .count()
}

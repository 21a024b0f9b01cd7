//! Topology analysis and the print-readiness verdict: the defect cases of
//! `make_fixtures.py --bad`, good primitives, and random meshes against a HashMap brute force.

mod common;

use std::collections::{HashMap, HashSet};

use proptest::prelude::*;
use solidtex_mesh::adjacency::{EdgeTable, components, vertex_fans};
use solidtex_mesh::stats::{angle_stats, edge_length_stats};
use solidtex_mesh::topology::analyze;
use solidtex_mesh::{CheckParams, Mesh, TriangleBvh, Vec3, check, primitives};

#[test]
fn good_primitives_are_print_ready() {
    for (name, m) in [
        (
            "cube20_grid",
            primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11),
        ),
        (
            "cube20_12",
            primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1),
        ),
        ("sphere", primitives::uv_sphere(Vec3::ZERO, 15.0, 32, 16)),
        ("cylinder", primitives::cylinder(10.0, 30.0, 64, 1)),
    ] {
        let r = check(&m, &CheckParams::default());
        assert!(r.print_ready, "{name}: {:?}", r.reasons);
        assert_eq!(r.self_intersecting_pairs, Some(0));
        let t = analyze(&m);
        assert_eq!(t.components, 1);
        assert_eq!(t.euler_characteristic, 2, "{name}");
        assert_eq!(t.component_info[0].genus, Some(0));
        assert!(t.component_info[0].closed);
        assert!(
            (t.component_info[0].signed_volume - m.signed_volume()).abs()
                < 1e-6 * m.signed_volume()
        );
    }
}

#[test]
fn open_plate_is_not_print_ready() {
    let m = primitives::grid_plate(10.0, 4);
    let r = check(&m, &CheckParams::default());
    assert!(!r.print_ready);
    assert_eq!(r.open_edges, 16);
    assert!(
        r.reasons[0].starts_with("16 open edges (first at vertex 0 (0.0000, 0.0000, 0.0000))"),
        "{:?}",
        r.reasons
    );
    let t = analyze(&m);
    assert_eq!(t.euler_characteristic, 1); // a disc
    assert_eq!(t.component_info[0].genus, None);
    assert!(t.vertex_manifold && t.consistently_oriented);
}

#[test]
fn defect_fixtures_fail_for_the_right_reason() {
    for (name, m) in common::bad_fixtures() {
        let r = check(&m, &CheckParams::default());
        assert!(!r.print_ready, "{name} must fail");
        let (flag, word) = match name {
            "open" => (!r.watertight && r.open_edges > 0, "open edges"),
            "flipped_face" => (
                !r.consistently_oriented && r.inconsistent_edges == 3,
                "inconsistent winding",
            ),
            "inside_out" => (!r.outward && r.volume < 0.0, "inside-out"),
            "bowtie_vertex" => (
                r.watertight && r.non_manifold_vertices == 1 && r.non_manifold_edges == 0,
                "non-manifold vertices",
            ),
            "shared_edge" => (r.non_manifold_edges == 2, "non-manifold edges"),
            "overlap" => (
                r.self_intersecting_pairs.unwrap() > 0 && r.watertight,
                "self-intersecting",
            ),
            "degenerate" => (
                r.degenerate == 1 && r.watertight && r.consistently_oriented,
                "degenerate",
            ),
            _ => unreachable!(),
        };
        assert!(flag, "{name}: {r:#?}");
        assert!(
            r.reasons.iter().any(|s| s.contains(word)),
            "{name}: {:?}",
            r.reasons
        );
        // Only the intended defect, with two known companions: the 4-face edge also splits its
        // end vertices' fans; the sliver's midpoint sits on a cube edge, so the two halves of
        // the split triangle touch the neighbouring face along half its edge (a T-junction),
        // which is contact beyond shared vertices. The bowtie cubes touch only at their shared
        // vertex, the shared-edge cubes only along their shared edge.
        let expected_reasons = if name == "shared_edge" || name == "degenerate" {
            2
        } else {
            1
        };
        assert_eq!(r.reasons.len(), expected_reasons, "{name}: {:?}", r.reasons);
    }
}

#[test]
fn self_intersection_test_can_be_disabled() {
    let (_, m) = common::bad_fixtures()
        .into_iter()
        .find(|(n, _)| *n == "overlap")
        .unwrap();
    let r = check(
        &m,
        &CheckParams {
            self_intersections: false,
        },
    );
    assert!(r.print_ready && r.self_intersecting_pairs.is_none());
    let p: CheckParams = serde_json::from_str("{}").unwrap();
    assert!(p.self_intersections);
    assert!(serde_json::from_str::<CheckParams>(r#"{"self_intersection": true}"#).is_err());
}

#[test]
fn bad_input_is_reported_not_panicking() {
    let r = check(&Mesh::default(), &CheckParams::default());
    assert!(!r.print_ready && r.reasons[0].contains("no triangles"));
    let mut m = primitives::box_mesh(Vec3::ZERO, Vec3::ONE, 1);
    m.triangles[0][1] = 99;
    assert!(check(&m, &CheckParams::default()).reasons[0].contains("index past"));
    let mut m = primitives::box_mesh(Vec3::ZERO, Vec3::ONE, 1);
    m.positions[3].x = f32::NAN;
    assert!(check(&m, &CheckParams::default()).reasons[0].contains("non-finite"));
}

#[test]
fn genus_of_a_torus_and_duplicates() {
    // A square torus: a 4×4 grid with wrap-around in both directions, embedded in 3D.
    let n = 8u32;
    let mut pos = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (u, v) = (
                i as f32 / n as f32 * std::f32::consts::TAU,
                j as f32 / n as f32 * std::f32::consts::TAU,
            );
            pos.push(Vec3::new(
                (3.0 + v.cos()) * u.cos(),
                (3.0 + v.cos()) * u.sin(),
                v.sin(),
            ));
        }
    }
    let id = |i: u32, j: u32| (i % n) * n + (j % n);
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let mut m = Mesh::new(pos, tris);
    let t = analyze(&m);
    assert!(t.watertight && t.vertex_manifold && t.consistently_oriented);
    assert_eq!(t.euler_characteristic, 0);
    assert_eq!(t.component_info[0].genus, Some(1));
    assert!(check(&m, &CheckParams::default()).print_ready);
    // A duplicated triangle (reversed) is a duplicate, makes 3 non-manifold edges, intersects.
    let d = m.triangles[5];
    m.triangles.push([d[0], d[2], d[1]]);
    let r = check(&m, &CheckParams::default());
    assert_eq!(r.duplicate, 1);
    assert_eq!(r.non_manifold_edges, 3);
    assert_eq!(r.first_self_intersection, Some([5, 128]));
}

#[test]
fn stats_of_a_unit_cube() {
    let m = primitives::box_mesh(Vec3::ZERO, Vec3::ONE, 1);
    let e = edge_length_stats(&m);
    assert_eq!(e.count, 18);
    assert!((e.min - 1.0).abs() < 1e-12 && (e.max - 2f64.sqrt()).abs() < 1e-12);
    let mean = (12.0 + 6.0 * 2f64.sqrt()) / 18.0;
    assert!((e.mean - mean).abs() < 1e-12);
    let var = (12.0 * (1.0 - mean).powi(2) + 6.0 * (2f64.sqrt() - mean).powi(2)) / 18.0;
    assert!((e.std - var.sqrt()).abs() < 1e-9);
    let a = angle_stats(&m);
    assert!(
        (a.min - 45.0).abs() < 1e-9
            && (a.p01_min - 45.0).abs() < 1e-9
            && (a.max - 90.0).abs() < 1e-9
    );
}

/// HashMap brute force of the edge counts, winding and components.
struct Brute {
    open: usize,
    manifold: usize,
    non_manifold: usize,
    inconsistent: usize,
    components: usize,
    duplicates: usize,
}

fn brute(m: &Mesh) -> Brute {
    let good: Vec<[u32; 3]> = m
        .triangles
        .iter()
        .copied()
        .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .collect();
    let mut dir: HashMap<(u32, u32), Vec<(u32, u32)>> = HashMap::new();
    for t in &good {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            dir.entry((a.min(b), a.max(b))).or_default().push((a, b));
        }
    }
    let count = |c: usize| dir.values().filter(|v| v.len() == c).count();
    let inconsistent = dir
        .values()
        .filter(|v| v.len() == 2 && v[0] == v[1])
        .count();
    // Components by repeated relaxation of labels (simple, slow, independent).
    let mut label: HashMap<u32, u32> = good.iter().flatten().map(|&v| (v, v)).collect();
    loop {
        let mut changed = false;
        for t in &good {
            let l = t.iter().map(|v| label[v]).min().unwrap();
            for v in t {
                if label[v] != l {
                    label.insert(*v, l);
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    let components = label.values().collect::<HashSet<_>>().len();
    let mut seen = HashSet::new();
    let duplicates = good
        .iter()
        .filter(|t| {
            let mut s = **t;
            s.sort();
            !seen.insert(s)
        })
        .count();
    Brute {
        open: count(1),
        manifold: count(2),
        non_manifold: dir.values().filter(|v| v.len() > 2).count(),
        inconsistent,
        components,
        duplicates,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn random_meshes_match_brute_force(
        nv in 3u32..16,
        tris in prop::collection::vec((0u32..16, 0u32..16, 0u32..16), 1..30),
    ) {
        let pos: Vec<Vec3> = (0..nv).map(|i| Vec3::new(i as f32, (i * i % 7) as f32, (i % 3) as f32)).collect();
        let triangles: Vec<[u32; 3]> = tris.iter().map(|&(a, b, c)| [a % nv, b % nv, c % nv]).collect();
        let m = Mesh::new(pos, triangles);
        let t = analyze(&m);
        let b = brute(&m);
        prop_assert_eq!(t.open_edges, b.open);
        prop_assert_eq!(t.manifold_edges, b.manifold);
        prop_assert_eq!(t.non_manifold_edges, b.non_manifold);
        prop_assert_eq!(t.inconsistent_edges, b.inconsistent);
        prop_assert_eq!(t.components, b.components);
        prop_assert_eq!(t.duplicate_triangles, b.duplicates);
        // Edge table: every half-edge of a proper triangle is on the edge with its endpoints.
        let e = EdgeTable::build(&m);
        for (h, &ei) in e.edge_of_halfedge.iter().enumerate() {
            let tri = m.triangles[h / 3];
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                continue;
            }
            let (a, c) = (tri[h % 3], tri[(h % 3 + 1) % 3]);
            prop_assert_eq!(e.edges[ei as usize].vertices, [a.min(c), a.max(c)]);
            prop_assert!(e.halfedges_of(ei).contains(&(h as u32)));
        }
        // Fans: a vertex in a single closed or open fan has one; the total number of fans is at
        // least the number of used vertices.
        let fans = vertex_fans(&m, &e);
        let comps = components(&m);
        for (v, &f) in fans.iter().enumerate() {
            prop_assert_eq!(f > 0, comps.vertex_label[v] != u32::MAX);
        }
    }
}

/// The union of meshes as one mesh (vertices renumbered), each optionally inside-out.
fn union(parts: &[(Mesh, bool)]) -> Mesh {
    let mut out = Mesh::default();
    for (m, inverted) in parts {
        let base = out.positions.len() as u32;
        out.positions.extend(&m.positions);
        out.triangles.extend(m.triangles.iter().map(|&[a, b, c]| {
            let t = [a + base, b + base, c + base];
            if *inverted { [t[0], t[2], t[1]] } else { t }
        }));
    }
    out
}

/// Shell orientation follows nesting, as repair orients: a body facing inwards beside another
/// (equal sizes, so the total volume is zero but for rounding; or smaller, so the total is
/// positive) and one facing inwards inside a cavity are not print-ready, and the message names
/// the shell; a hollow part (its cavity inside-out by design) and a solid inside that cavity
/// are.
#[test]
fn a_shell_facing_inwards_is_refused_unless_it_is_a_cavity() {
    let cube = |lo: f32, hi: f32| primitives::box_mesh(Vec3::splat(lo), Vec3::splat(hi), 2);
    let moved = |m: Mesh, dx: f32| {
        let mut m = m;
        m.transform_positions(|p| p + Vec3::new(dx, 0.0, 0.0));
        m
    };
    let params = CheckParams::default();
    let equal = union(&[
        (cube(0.0, 20.0), false),
        (moved(cube(0.0, 20.0), 30.0), true),
    ]);
    let smaller = union(&[
        (cube(0.0, 20.0), false),
        (moved(cube(0.0, 5.0), 30.0), true),
    ]);
    let hollow = union(&[(cube(0.0, 30.0), false), (cube(5.0, 25.0), true)]);
    let solid_in_cavity = union(&[
        (cube(0.0, 30.0), false),
        (cube(5.0, 25.0), true),
        (cube(10.0, 20.0), false),
    ]);
    let inverted_in_cavity = union(&[
        (cube(0.0, 30.0), false),
        (cube(5.0, 25.0), true),
        (cube(10.0, 20.0), true),
    ]);
    for (name, m) in [("equal", &equal), ("smaller", &smaller)] {
        let r = check(m, &params);
        assert!(!r.print_ready && !r.outward, "{name}: {:?}", r.reasons);
        assert!(
            r.reasons
                .iter()
                .any(|s| s.contains("shell 2 of 2") && s.contains("no other shell contains it")),
            "{name}: {:?}",
            r.reasons
        );
    }
    for (name, m) in [("hollow", &hollow), ("solid in cavity", &solid_in_cavity)] {
        let r = check(m, &params);
        assert!(r.print_ready, "{name}: {:?}", r.reasons);
    }
    let r = check(&inverted_in_cavity, &params);
    assert!(!r.print_ready, "{:?}", r.reasons);
    assert!(
        r.reasons
            .iter()
            .any(|s| s.contains("inside a cavity (2 shells contain it)")),
        "{:?}",
        r.reasons
    );
}

/// One corrupt vertex at 1e30 (a broken exporter): the check names it and keeps the volume's
/// sign (from an origin among the vertices, not the centre of the 1e30 box: there the terms of
/// 1e61 cancelled to "-0.000000 mm³ ... inside-out"). The same cube scaled by 1e28 is called
/// too large for any printer.
#[test]
fn a_corrupt_far_vertex_is_named_not_called_inside_out() {
    let mut m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
    let v = m
        .positions
        .iter()
        .position(|&p| p == Vec3::splat(20.0))
        .unwrap();
    m.positions[v] = Vec3::splat(1e30);
    let r = check(&m, &CheckParams::default());
    assert!(!r.print_ready && r.implausible_extent);
    assert!(r.outward && r.volume > 1e31, "{} {:?}", r.volume, r.reasons);
    assert_eq!(r.reasons.len(), 1, "{:?}", r.reasons);
    assert!(
        r.reasons[0].starts_with(&format!(
            "vertex {v} at (1.000e30, 1.000e30, 1.000e30) lies 1.000e30 mm from the rest of the part"
        )),
        "{:?}",
        r.reasons
    );
    let v = m.signed_volume_bounded();
    assert!(v.volume > v.zero_band() && v.volume == m.signed_volume());

    let mut scaled = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
    scaled.transform_positions(|p| p * 5e28);
    let r = check(&scaled, &CheckParams::default());
    assert!(!r.print_ready && r.outward, "{:?}", r.reasons);
    assert_eq!(r.reasons.len(), 1, "{:?}", r.reasons);
    assert!(
        r.reasons[0].starts_with("the part is 1.000e30 mm across, larger than any printer"),
        "{:?}",
        r.reasons
    );
    // 50 m is large but plausible.
    scaled = primitives::box_mesh(Vec3::ZERO, Vec3::splat(50_000.0), 1);
    assert!(check(&scaled, &CheckParams::default()).print_ready);
}

/// Two equal cubes, one inside-out: the total is zero within rounding and said so (not
/// "inside-out", which would send the user to flip the whole mesh).
#[test]
fn a_volume_zero_within_rounding_is_called_zero() {
    let a = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 2);
    let mut b = a.clone();
    b.transform_positions(|p| p + Vec3::new(30.0, 0.0, 0.0));
    let r = check(&union(&[(a, false), (b, true)]), &CheckParams::default());
    assert!(!r.outward && r.volume.abs() < 1e-6, "{}", r.volume);
    assert!(
        r.reasons
            .iter()
            .any(|s| s.contains("is zero within rounding")),
        "{:?}",
        r.reasons
    );
}

/// A soup of 700 000 random small triangles has more than a million intersecting pairs: the
/// count stops at the cap, said as "at least", with no triangle count (it would differ from run
/// to run) and the same first pair as the full list.
#[test]
fn a_triangle_soup_is_counted_up_to_the_cap() {
    use solidtex_mesh::check::MAX_COUNTED_PAIRS;
    // Triangles of ~1 mm in a 6 mm box: about 3 pairs per triangle pair-candidate cell.
    let mut seed = 7u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let n = 60_000u32;
    let mut positions = Vec::new();
    for _ in 0..n {
        let c = Vec3::new(next(), next(), next()) * 6.0;
        for _ in 0..3 {
            positions.push(c + Vec3::new(next(), next(), next()) * 1.5);
        }
    }
    let triangles = (0..n).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
    let m = Mesh::new(positions, triangles);
    let r = check(&m, &CheckParams::default());
    assert_eq!(r.self_intersecting_pairs, Some(MAX_COUNTED_PAIRS));
    assert!(r.self_intersecting_pairs_capped && r.self_intersecting_triangles.is_none());
    let first = solidtex_mesh::intersect::first_self_intersection(&m, &TriangleBvh::build(&m));
    assert_eq!(r.first_self_intersection, first);
    let [i, j] = first.unwrap();
    assert!(
        r.reasons.iter().any(|s| s.starts_with(&format!(
            "at least {MAX_COUNTED_PAIRS} self-intersecting triangle pairs (counting stopped \
             there; first: triangles {i} and {j} near"
        ))),
        "{:?}",
        r.reasons
    );
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["self_intersecting_pairs_capped"], true);
    assert!(json["self_intersecting_triangles"].is_null());
}

/// An unreferenced vertex far away (a 3MF vertex list may carry one; repair drops it) is no
/// part of the part: its extent is that of the triangles. Fails until the extent ignores
/// unreferenced vertices (review12b).
#[test]
fn an_unreferenced_far_vertex_is_not_an_implausible_extent() {
    let mut m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
    m.positions.push(Vec3::new(0.0, 0.0, 2e5));
    let r = check(&m, &CheckParams::default());
    assert!(!r.implausible_extent, "{:?}", r.reasons);
    assert!(r.print_ready, "{:?}", r.reasons);
}

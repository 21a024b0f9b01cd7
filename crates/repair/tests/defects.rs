//! Procedural defect cases: each is repaired (checked by brute force) or refused with a message
//! that names the defect and where it is.

mod common;

use common::*;
use solidtex_mesh::{Mesh, NoProgress, Vec3, primitives};
use solidtex_repair::{RepairError, RepairParams, repair};

#[test]
fn clean_mesh_is_unchanged() {
    let m = cube();
    let (out, r) = run(&m).unwrap();
    assert_eq!(out, m);
    assert_eq!(r.triangles_in, r.triangles_out);
    assert_eq!(
        (
            r.degenerate_removed,
            r.duplicates_removed,
            r.flipped_faces,
            r.shells_reoriented
        ),
        (0, 0, 0, 0)
    );
    assert!(r.holes_filled.is_empty());
    assert_eq!(r.shells, 1);
}

#[test]
fn one_flipped_face_is_turned_back() {
    let mut m = cube();
    m.triangles[5].swap(1, 2);
    let (out, r) = run(&m).unwrap();
    assert_eq!(r.flipped_faces, 1);
    assert_eq!(r.shells_reoriented, 0);
    assert!(closed_and_consistent(&out));
    assert!(rel(out.signed_volume(), 8000.0) < 1e-9);
}

#[test]
fn inside_out_cube_is_turned_outward() {
    let mut m = cube();
    for t in &mut m.triangles {
        t.swap(1, 2);
    }
    assert!(m.signed_volume() < 0.0);
    let (out, r) = run(&m).unwrap();
    assert_eq!((r.flipped_faces, r.shells_reoriented), (0, 1));
    assert!(rel(out.signed_volume(), 8000.0) < 1e-9);
}

/// `check` accepts a solid inside another, both facing outwards (slicers print the union), so
/// repair keeps it: it must not turn the inner body into a sealed cavity (audit16 D2). A cavity
/// facing inwards stays one. An inside-out part is turned outwards with its inner shells, so
/// its cavity stays a cavity (said, since the file alone cannot tell).
#[test]
fn nested_shells_keep_their_meaning_and_follow_an_inside_out_container() {
    let outer = cube();
    let inner = primitives::box_mesh(Vec3::splat(5.0), Vec3::splat(15.0), 2);
    let nest = |outer: &Mesh, inner: &Mesh| {
        let mut m = outer.clone();
        let base = m.positions.len() as u32;
        m.positions.extend(&inner.positions);
        m.triangles
            .extend(inner.triangles.iter().map(|t| t.map(|v| v + base)));
        m
    };
    let reversed = |m: &Mesh| {
        let mut r = m.clone();
        for t in &mut r.triangles {
            t.swap(1, 2);
        }
        r
    };
    // Solid in solid: nothing reversed, nothing said, volume 8000 + 1000.
    let (out, r) = run(&nest(&outer, &inner)).unwrap();
    assert_eq!((r.shells, r.shells_reoriented), (2, 0));
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert!(
        rel(out.signed_volume(), 9000.0) < 1e-9,
        "{}",
        out.signed_volume()
    );
    // A cavity (inner shell inwards): nothing reversed, nothing said.
    let (out, r) = run(&nest(&outer, &reversed(&inner))).unwrap();
    assert_eq!(r.shells_reoriented, 0);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert!(rel(out.signed_volume(), 7000.0) < 1e-9);
    // The hollow part inside out (outer inwards, cavity outwards): both reversed, the cavity
    // kept, and the one positive shell made a cavity is said, with its volume.
    let (out, r) = run(&reversed(&nest(&outer, &reversed(&inner)))).unwrap();
    assert_eq!(r.shells_reoriented, 2);
    assert!(
        rel(out.signed_volume(), 7000.0) < 1e-9,
        "{}",
        out.signed_volume()
    );
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    assert!(r.warnings[0].contains("cavity"), "{}", r.warnings[0]);
    assert!(r.warnings[0].contains("1000.000 mm³"), "{}", r.warnings[0]);
    // Both bodies inside out: both turned outwards, a solid in a solid again, nothing said.
    let (out, r) = run(&reversed(&nest(&outer, &inner))).unwrap();
    assert_eq!(r.shells_reoriented, 2);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert!(rel(out.signed_volume(), 9000.0) < 1e-9);
    // An inside-out part reversed to face outwards is no cavity: no warning.
    assert!(run(&reversed(&cube())).unwrap().1.warnings.is_empty());
}

#[test]
fn duplicate_triangles_and_fins_are_removed() {
    let mut m = cube();
    let t = m.triangles[3];
    m.triangles.push(t); // same orientation copy
    let fin = [0, 5, 9];
    m.triangles.push(fin); // a fin: both orientations of a new triangle
    m.triangles.push([0, 9, 5]);
    let (out, r) = run(&m).unwrap();
    assert_eq!(r.duplicates_removed, 3);
    assert_eq!(duplicate_count(&out), 0);
    assert_eq!(out.triangle_count(), cube().triangle_count());
    assert!(closed_and_consistent(&out));
}

#[test]
fn zero_area_cap_is_flipped_away() {
    let m = cap_at(0.5);
    assert!(closed_and_consistent(&m));
    assert_eq!(degenerate_count(&m), 1);
    let (out, r) = run(&m).unwrap();
    assert_eq!(
        (r.zero_area_triangles, r.edges_flipped, r.edges_collapsed),
        (1, 1, 0)
    );
    assert_eq!(degenerate_count(&out), 0);
    assert!(closed_and_consistent(&out));
    assert!(rel(out.signed_volume(), 8000.0) < 1e-9);
    assert_eq!(out.triangle_count(), m.triangle_count());
}

#[test]
fn zero_area_needle_is_collapsed() {
    // m is 2 µm from a on a 5 mm edge: the short edge collapses.
    let m = cap_at(0.0004);
    assert_eq!(degenerate_count(&m), 1);
    let (out, r) = run(&m).unwrap();
    assert_eq!((r.edges_collapsed, r.edges_flipped), (1, 0));
    assert!(r.max_collapse_length < 0.003);
    assert_eq!(degenerate_count(&out), 0);
    assert!(closed_and_consistent(&out));
    assert_eq!(out.triangle_count(), cube().triangle_count());
    assert!(rel(out.signed_volume(), 8000.0) < 1e-9);
}

#[test]
fn repeated_vertex_triangles_are_deleted() {
    let mut m = cube();
    m.triangles.push([3, 3, 7]);
    m.triangles.push([4, 9, 4]);
    let (out, r) = run(&m).unwrap();
    assert_eq!((r.repeated_vertex_triangles, r.degenerate_removed), (2, 2));
    assert_eq!(out, cube());
}

#[test]
fn unwelded_copies_are_welded_and_unreferenced_vertices_dropped() {
    let mut m = cube();
    let n = m.positions.len() as u32;
    // Give triangle 0 its own copies of its corners, and add one stray vertex.
    let t0 = m.triangles[0];
    m.positions.extend(t0.map(|v| m.positions[v as usize]));
    m.triangles[0] = [n, n + 1, n + 2];
    m.positions.push(Vec3::splat(99.0));
    let (out, r) = run(&m).unwrap();
    assert_eq!(r.vertices_welded, 3);
    assert_eq!(r.unreferenced_vertices_removed, 4);
    assert!(all_vertices_referenced(&out));
    assert_eq!(out, cube());
}

/// Two copies of `cube()`, the second moved by `offset`.
fn two_cubes(offset: Vec3) -> Mesh {
    let a = cube();
    let mut m = a.clone();
    let base = m.positions.len() as u32;
    m.positions.extend(a.positions.iter().map(|&p| p + offset));
    m.triangles
        .extend(a.triangles.iter().map(|t| t.map(|v| v + base)));
    m
}

#[test]
fn edge_shared_by_four_faces_is_refused() {
    let err = run(&two_cubes(Vec3::new(20.0, 20.0, 0.0))).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, RepairError::NonManifoldEdge { faces: 4, pa, pb, .. } if pa.x == 20.0 && pb.x == 20.0 && pa.y == 20.0),
        "{msg}"
    );
    assert!(msg.contains("used by 4 triangles"), "{msg}");
}

#[test]
fn bowtie_vertex_is_refused() {
    let err = run(&two_cubes(Vec3::splat(20.0))).unwrap_err();
    assert!(
        matches!(err, RepairError::NonManifoldVertex { fans: 2, position, .. } if position == Vec3::splat(20.0)),
        "{err}"
    );
    assert!(err.to_string().contains("[20, 20, 20]"), "{err}");
    // Closed fans on both sides: two bodies touch there, which the message suggests.
    assert!(err.to_string().contains("two bodies touching"), "{err}");
}

/// One corner of the 20 mm cube at 1e30 (a corrupt coordinate): refused with the vertex named,
/// not "degenerate triangle ... [0, 0, 20]" (the tolerance relative to the 1e30 box called the
/// 20 mm triangles degenerate).
#[test]
fn a_corrupt_far_vertex_is_refused_with_its_name() {
    let mut m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
    let v = m
        .positions
        .iter()
        .position(|&p| p == Vec3::splat(20.0))
        .unwrap();
    m.positions[v] = Vec3::splat(1e30);
    let err = run(&m).unwrap_err();
    assert!(
        matches!(err, RepairError::ImplausibleExtent(e) if e.vertex as usize == v && e.is_outlier()),
        "{err}"
    );
    let text = err.to_string();
    assert!(
        text.starts_with(&format!(
            "vertex {v} at (1.000e30, 1.000e30, 1.000e30) lies"
        )),
        "{text}"
    );
    assert!(text.contains("is a coordinate corrupt"), "{text}");
}

#[test]
fn invalid_input_and_params_are_refused() {
    let mut m = cube();
    m.triangles[2][1] = 10_000;
    assert!(matches!(
        run(&m),
        Err(RepairError::IndexOutOfRange {
            triangle: 2,
            index: 10_000,
            ..
        })
    ));
    let p = RepairParams {
        collapse_length: -1.0,
        ..RepairParams::default()
    };
    assert!(matches!(
        repair(&cube(), &p, &NoProgress),
        Err(RepairError::InvalidParams(_))
    ));
}

#[test]
fn overlapping_shells_are_refused_as_self_intersecting() {
    // Cutting and re-filling cannot separate two solids (a union would): refused before
    // anything changes, naming the cause.
    let err = run(&two_cubes(Vec3::splat(7.0))).unwrap_err();
    assert!(
        matches!(err, RepairError::SelfIntersectingShells { pairs, between_shells, .. }
            if pairs > 0 && between_shells == pairs),
        "{err}"
    );
    assert!(err.to_string().contains("union"), "{err}");
    let off = RepairParams {
        remove_self_intersections: false,
        ..RepairParams::default()
    };
    let err = repair(&two_cubes(Vec3::splat(7.0)), &off, &NoProgress).unwrap_err();
    assert!(
        matches!(err, RepairError::SelfIntersecting { pairs, .. } if pairs > 0),
        "{err}"
    );
    // Allowed, the pairs are counted and nothing else changes.
    let p = RepairParams {
        refuse_self_intersections: false,
        ..RepairParams::default()
    };
    let (out, r) = repair(&two_cubes(Vec3::splat(7.0)), &p, &NoProgress).unwrap();
    assert!(r.self_intersecting_pairs.unwrap() > 0);
    assert!(out == two_cubes(Vec3::splat(7.0)), "changed");
}

#[test]
fn mobius_strip_is_refused_as_non_orientable() {
    let n = 24;
    let mut positions = Vec::new();
    for i in 0..n {
        let a = std::f32::consts::TAU * i as f32 / n as f32;
        let (c, s) = (a.cos(), a.sin());
        for w in [-1.0f32, 1.0] {
            let (r, z) = (10.0 + w * (a / 2.0).cos(), w * (a / 2.0).sin());
            positions.push(Vec3::new(r * c, r * s, z));
        }
    }
    let mut triangles = Vec::new();
    for i in 0..n {
        let (a, b) = (2 * i as u32, 2 * i as u32 + 1);
        // The last quad joins back with the sides swapped: the half twist.
        let (c, d) = if i + 1 < n { (a + 2, b + 2) } else { (1, 0) };
        triangles.push([a, c, d]);
        triangles.push([a, d, b]);
    }
    let err = run(&Mesh::new(positions, triangles)).unwrap_err();
    assert!(matches!(err, RepairError::NonOrientable { .. }), "{err}");
    assert!(err.to_string().contains("non-orientable"), "{err}");
}

#[test]
fn with_orient_off_inconsistent_winding_is_refused_not_changed() {
    let mut m = cube();
    m.triangles[5].swap(1, 2);
    let p = RepairParams {
        orient: false,
        ..RepairParams::default()
    };
    let err = repair(&m, &p, &NoProgress).unwrap_err();
    assert!(
        matches!(err, RepairError::InconsistentOrientation { .. }),
        "{err}"
    );
    // A consistent but inside-out cube is returned as it is.
    let mut m = cube();
    for t in &mut m.triangles {
        t.swap(1, 2);
    }
    let (out, r) = repair(&m, &p, &NoProgress).unwrap();
    assert_eq!((out, r.shells_reoriented), (m, 0));
}

#[test]
fn caps_on_every_edge_of_every_triangle_are_removed() {
    let clean = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 2);
    for t in 0..clean.triangles.len() {
        for rot in 0..3 {
            let mut m = clean.clone();
            let mut tri = m.triangles[t];
            tri.rotate_left(rot);
            let [a, b, c] = tri;
            let mid = m.positions.len() as u32;
            let (pa, pb) = (m.positions[a as usize], m.positions[b as usize]);
            m.positions.push((pa + pb) * 0.5);
            m.triangles[t] = [a, mid, c];
            m.triangles.extend([[mid, b, c], [mid, a, b]]);
            let (out, r) = run(&m).unwrap_or_else(|e| panic!("triangle {t} rotation {rot}: {e}"));
            assert_eq!((r.edges_flipped, degenerate_count(&out)), (1, 0));
            assert!(closed_and_consistent(&out));
            assert!(rel(out.signed_volume(), 8000.0) < 1e-9);
        }
    }
}

#[test]
fn empty_mesh_passes_through() {
    let (out, r) = run(&Mesh::default()).unwrap();
    assert_eq!((out.triangle_count(), r.shells), (0, 0));
}

/// audit17 E7: a cube with needles (an axis-parallel edge split 0.1 % from its end, plus the
/// cap that keeps it closed), zero-length edges (the split exactly at the end: welded into
/// repeated-vertex triangles, or with the weld off a distinct vertex at the same place), a
/// duplicate and a missing triangle. The report's counts add up to the output's triangle
/// count, the collapses' share included (two triangles per collapsed edge; without it the sum
/// is off by that much).
#[test]
fn needles_and_zero_length_edges_are_counted_in_the_triangle_balance() {
    let clean = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 8);
    let mut m = clean.clone();
    for (k, f) in [
        (30, 1e-3f32),
        (71, 0.0),
        (113, 1e-3),
        (150, 0.0),
        (201, 1e-3),
    ] {
        // Start the triangle at an axis-parallel edge, so the split point is exactly on it.
        let t = m.triangles[k];
        let p = t.map(|v| m.positions[v as usize]);
        let along = |i: usize| {
            let d = p[(i + 1) % 3] - p[i];
            (d.x != 0.0) as u8 + (d.y != 0.0) as u8 + (d.z != 0.0) as u8 == 1
        };
        let i = (0..3).find(|&i| along(i)).unwrap();
        let [a, b, c] = [t[i], t[(i + 1) % 3], t[(i + 2) % 3]];
        let (pa, pb) = (m.positions[a as usize], m.positions[b as usize]);
        let mid = m.positions.len() as u32;
        m.positions.push(pa + (pb - pa) * f);
        m.triangles[k] = [a, mid, c];
        m.triangles.extend([[mid, b, c], [mid, a, b]]);
    }
    let t = m.triangles[260];
    m.triangles.push(t);
    m.triangles.remove(300);
    for weld in [true, false] {
        let params = RepairParams {
            weld,
            ..RepairParams::default()
        };
        let (out, r) = repair(&m, &params, &NoProgress).unwrap();
        assert!(closed_and_consistent(&out), "weld {weld}");
        assert_eq!(degenerate_count(&out), 0, "weld {weld}");
        assert_eq!(r.triangles_out, out.triangle_count());
        assert_eq!(r.duplicates_removed, 1);
        assert_eq!(r.holes_filled.len(), 1);
        // Welded, the two exact splits repeat a vertex (2 triangles each) and the three
        // needles collapse; unwelded, all five short edges collapse.
        let (repeated, collapses) = if weld { (4, 3) } else { (0, 5) };
        assert_eq!(
            (r.repeated_vertex_triangles, r.edges_collapsed),
            (repeated, collapses),
            "weld {weld}: {r:?}"
        );
        assert_eq!(r.triangles_removed_by_collapses, 2 * collapses);
        assert_eq!(
            accounted_triangles(&r),
            out.triangle_count() as i64,
            "weld {weld}: {r:?}"
        );
        // What was added comes back out: the sphere's count again, the hole's patch aside.
        let patch = r.holes_filled[0].triangles as i64;
        assert_eq!(
            out.triangle_count() as i64,
            clean.triangle_count() as i64 - 1 + patch
        );
    }
}

/// A file of nothing but degenerate triangles (repeated vertices, or every one of zero area) is
/// refused by the repair itself, naming the count (audit25 F7: it went through and only the
/// check refused the empty mesh); one degenerate triangle among good ones is just removed.
#[test]
fn a_mesh_of_only_degenerate_triangles_is_refused() {
    let repeated = Mesh::new(
        vec![Vec3::ZERO, Vec3::X, Vec3::Y],
        vec![[0, 0, 1], [1, 2, 2], [2, 0, 2]],
    );
    let e = run(&repeated).unwrap_err();
    assert_eq!(e, RepairError::NothingLeft { triangles: 3 });
    assert!(
        e.to_string()
            .starts_with("all 3 triangles of the input are degenerate"),
        "{e}"
    );
    // Collinear corners: zero area, no repeated vertex.
    let flat = Mesh::new(
        vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0, Vec3::X * 3.0],
        vec![[0, 1, 2], [1, 2, 3], [0, 2, 3]],
    );
    assert_eq!(
        run(&flat).unwrap_err(),
        RepairError::NothingLeft { triangles: 3 }
    );
    let mut cube = cube();
    cube.triangles.push([0, 0, 1]);
    assert!(run(&cube).is_ok());
}

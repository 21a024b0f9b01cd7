//! Real-world damage that must be repaired, not refused (audit19): a facet that also comes
//! reversed (F1), and copies of a vertex a float step apart that leave slits (F4).

mod common;

use common::*;
use solidtex_mesh::{Mesh, NoProgress, Vec3};
use solidtex_repair::{RepairError, RepairParams, repair};

/// The oriented triangles with each rotated to start at its smallest vertex, sorted: equal for
/// the same surface whatever the order of the triangles.
fn oriented_set(m: &Mesh) -> Vec<[[u32; 3]; 3]> {
    let mut s: Vec<[[u32; 3]; 3]> = m
        .triangles
        .iter()
        .map(|t| {
            let r = (0..3)
                .min_by_key(|&k| m.positions[t[k] as usize].to_array().map(f32::to_bits))
                .unwrap_or(0);
            [0, 1, 2].map(|k| {
                m.positions[t[(r + k) % 3] as usize]
                    .to_array()
                    .map(f32::to_bits)
            })
        })
        .collect();
    s.sort_unstable();
    s
}

/// `cube()` with a reversed copy of each triangle in `which`, placed before the original so
/// that keeping the first copy would be the wrong choice.
fn with_reversed_copies(which: &[usize]) -> Mesh {
    let mut m = cube();
    let copies: Vec<[u32; 3]> = which
        .iter()
        .map(|&t| {
            let [a, b, c] = m.triangles[t];
            [a, c, b]
        })
        .collect();
    m.triangles.splice(0..0, copies);
    m
}

/// Two triangles of `cube()` that share an edge at a crease (different normals).
fn across_a_crease(m: &Mesh) -> (usize, usize) {
    let n = |t: [u32; 3]| {
        let [a, b, c] = t.map(|v| m.positions[v as usize]);
        (b - a).cross(c - a).normalize()
    };
    for i in 0..m.triangles.len() {
        for j in i + 1..m.triangles.len() {
            let (ti, tj) = (m.triangles[i], m.triangles[j]);
            let shared = ti.iter().filter(|v| tj.contains(v)).count();
            if shared == 2 && n(ti).dot(n(tj)).abs() < 1e-6 {
                return (i, j);
            }
        }
    }
    unreachable!("a cube has creases")
}

#[test]
fn a_facet_with_a_reversed_copy_keeps_one_copy_facing_like_its_neighbours() {
    let clean = cube();
    let (i, j) = across_a_crease(&clean);
    let every_fifth: Vec<usize> = (0..clean.triangles.len()).step_by(5).collect();
    // One copy, two adjacent across a crease (audit19's cube_dupflip2: refused as a 34.6 mm
    // hole), two adjacent in a face, and many (some of them adjacent).
    for which in [vec![7], vec![i, j], vec![0, 1], every_fifth] {
        let m = with_reversed_copies(&which);
        let (out, r) = run(&m).unwrap_or_else(|e| panic!("{which:?}: {e}"));
        assert_eq!(oriented_set(&out), oriented_set(&clean), "{which:?}");
        assert_eq!(
            (
                r.duplicates_removed,
                r.opposite_duplicates_kept,
                r.flipped_faces,
                r.holes_filled.len()
            ),
            (which.len(), which.len(), 0, 0),
            "{which:?}: {r:?}"
        );
        assert_eq!(accounted_triangles(&r), r.triangles_out as i64);
    }
}

#[test]
fn a_whole_shell_given_both_ways_round_keeps_one() {
    let all: Vec<usize> = (0..cube().triangles.len()).collect();
    let (out, r) = run(&with_reversed_copies(&all)).unwrap();
    assert!(closed_and_consistent(&out));
    assert!(rel(out.signed_volume(), 8000.0) < 1e-9);
    assert_eq!(r.opposite_duplicates_kept, all.len());
}

/// What p = q got right before stays as it was: a flap on an edge of the surface, a free
/// double-sided sheet, and the wall two solids share.
#[test]
fn fins_sheets_and_shared_walls_are_still_deleted() {
    let clean = cube();
    let mut m = clean.clone();
    let [a, b, _] = m.triangles[0];
    let n = m.positions.len() as u32;
    m.positions.extend([
        Vec3::new(10.0, 10.0, 40.0),
        Vec3::new(50.0, 0.0, 0.0),
        Vec3::new(60.0, 0.0, 0.0),
        Vec3::new(60.0, 10.0, 0.0),
        Vec3::new(50.0, 10.0, 0.0),
    ]);
    // The flap, hinged on a cube edge, both ways round.
    m.triangles.extend([[a, b, n], [b, a, n]]);
    // A two-triangle sheet away from the cube, both ways round.
    let q = [n + 1, n + 2, n + 3, n + 4];
    m.triangles.extend([
        [q[0], q[1], q[2]],
        [q[0], q[2], q[3]],
        [q[2], q[1], q[0]],
        [q[3], q[2], q[0]],
    ]);
    let (out, r) = run(&m).unwrap();
    assert_eq!(oriented_set(&out), oriented_set(&clean));
    assert_eq!((r.duplicates_removed, r.opposite_duplicates_kept), (6, 0));

    // Two cubes sharing a face: the shared face's triangles come once each way; deleting them
    // all leaves the union box.
    let mut two = clean.clone();
    let base = two.positions.len() as u32;
    two.positions.extend(
        clean
            .positions
            .iter()
            .map(|&p| p + Vec3::new(20.0, 0.0, 0.0)),
    );
    two.triangles
        .extend(clean.triangles.iter().map(|t| t.map(|v| v + base)));
    let (out, r) = run(&two).unwrap();
    assert!(closed_and_consistent(&out));
    assert!(rel(out.signed_volume(), 16_000.0) < 1e-9);
    assert_eq!(r.opposite_duplicates_kept, 0);
    assert!(
        r.duplicates_removed > 0 && r.holes_filled.is_empty(),
        "{r:?}"
    );
}

/// The next float up in every axis: audit19's `np.nextafter` perturbation.
fn one_ulp_up(p: Vec3) -> Vec3 {
    Vec3::from_array(p.to_array().map(f32::next_up))
}

/// `cube()` with corner `k` of each triangle `t` in `which` moved one float step, in that
/// triangle only: a slit along its two edges at that corner.
fn with_unwelded_corners(which: &[(usize, usize)]) -> Mesh {
    let mut m = cube();
    for &(t, k) in which {
        let v = m.triangles[t][k];
        m.triangles[t][k] = m.positions.len() as u32;
        let p = one_ulp_up(m.positions[v as usize]);
        m.positions.push(p);
    }
    m
}

#[test]
fn copies_a_float_step_apart_are_welded_on_the_boundary_only() {
    let clean = cube();
    // One slit (diameter 7.07 mm, beyond the 5 mm hole limit), and several.
    for which in [
        vec![(3, 1)],
        vec![(0, 0), (5, 2), (40, 1), (41, 0), (100, 2)],
    ] {
        let m = with_unwelded_corners(&which);
        let (out, r) = run(&m).unwrap_or_else(|e| panic!("{which:?}: {e}"));
        assert_eq!(oriented_set(&out), oriented_set(&clean), "{which:?}");
        assert_eq!(r.boundary_vertices_welded, which.len(), "{r:?}");
        assert!(r.holes_filled.is_empty(), "{r:?}");
        assert!(r.max_boundary_weld_distance > 0.0 && r.max_boundary_weld_distance < 1e-5);
    }
    // A closed mesh is not touched, however close its vertices: a 1e-6 mm thin box.
    let thin = solidtex_mesh::primitives::box_mesh(Vec3::ZERO, Vec3::new(20.0, 20.0, 1e-6), 1);
    let (out, r) = run(&thin).unwrap();
    assert_eq!((r.boundary_vertices_welded, out.triangle_count()), (0, 12));
}

#[test]
fn a_crack_the_weld_leaves_is_refused_as_a_crack_with_its_width() {
    // 1.7e-3 mm apart: beyond the default tolerance (1e-5 of the 34.6 mm diagonal), and 1e-3 mm
    // off the face's plane, so the slit is no plane 4-edge loop (a missing facet, filled at any
    // size).
    let mut m = cube();
    let v = m.triangles[3][1];
    m.triangles[3][1] = m.positions.len() as u32;
    let p = m.positions[v as usize] + Vec3::splat(1e-3);
    m.positions.push(p);
    let err = run(&m).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, RepairError::Crack { width, .. } if (width - 1.732e-3).abs() < 1e-5),
        "{msg}"
    );
    assert!(msg.contains("crack of width 1.73e-3 mm"), "{msg}");
    assert!(
        msg.contains("merges only vertices closer than that"),
        "{msg}"
    );
    assert!(!msg.contains("close the part in CAD;"), "{msg}");
    // Raising the tolerance zips it.
    let wide = RepairParams {
        weld_boundary_tolerance: 1e-4,
        ..RepairParams::default()
    };
    let (out, r) = repair(&m, &wide, &NoProgress).unwrap();
    assert_eq!(r.boundary_vertices_welded, 1);
    assert!(closed_and_consistent(&out));
    // With the weld off, the message says so.
    let off = RepairParams {
        weld_boundary_tolerance: 0.0,
        ..RepairParams::default()
    };
    let msg = repair(&m, &off, &NoProgress).unwrap_err().to_string();
    assert!(
        msg.starts_with("crack of width") && msg.contains("is off"),
        "{msg}"
    );
}

/// audit19 F4 on a shared model: 20 corners of the GT2 pulley moved one float step.
#[test]
fn the_pulley_with_twenty_unwelded_corners_comes_out_as_the_original() {
    let clean = read_stl(&shared_model("gt2_pulley_20t.stl"));
    let mut m = clean.clone();
    let mut seed = 19u64;
    let mut pick = |n: usize| {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        (seed >> 33) as usize % n
    };
    let mut used = Vec::new();
    while used.len() < 20 {
        let (t, k) = (pick(m.triangles.len()), pick(3));
        let v = m.triangles[t][k];
        // One copy per vertex: two copies of one vertex would be bit-identical, welded by pass 1.
        if used.contains(&v) {
            continue;
        }
        used.push(v);
        m.triangles[t][k] = m.positions.len() as u32;
        let p = one_ulp_up(m.positions[v as usize]);
        m.positions.push(p);
    }
    let (base, _) = run(&clean).unwrap();
    let (out, r) = run(&m).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.boundary_vertices_welded, 20, "{r:?}");
    assert!(r.holes_filled.is_empty());
    assert_eq!(oriented_set(&out), oriented_set(&base));
}

//! The planar fast path: when it applies (every patch planar), what it must deliver, measured
//! independently (tests/common: brute-force topology, angles, edge lengths, distances), and
//! that anything else still goes through the iterations.

mod common;

use common::*;
use glam::{DVec3, Quat};
use solidtex_mesh::{Mesh, NoProgress, Vec3, primitives};
use solidtex_remesh::{PlanarMode, RemeshParams, RemeshReport, remesh};

fn run(m: &Mesh, l: f32) -> (Mesh, RemeshReport) {
    remesh(m, &RemeshParams::new(l), &NoProgress).expect("remesh")
}

/// The fast path reports no iterations run.
fn took_fast_path(r: &RemeshReport) -> bool {
    r.iterations == 0
}

fn check_quality(out: &Mesh, l: f64, min_deg: f64, p01_deg: f64) {
    let (mean, std, _, _) = edge_lengths(out);
    assert!((mean / l - 1.0).abs() <= 0.05, "mean edge {mean} vs L {l}");
    assert!(std / mean <= 0.15, "std/mean {}", std / mean);
    let angles = min_angles(out);
    let min = angles.iter().copied().fold(180.0, f64::min);
    assert!(min >= min_deg, "min angle {min}");
    let p01 = percentile(angles, 0.01);
    assert!(p01 >= p01_deg, "1st percentile angle {p01}");
}

/// A square ring (outer `[0, 10]²`, hole `[3, 7]²`, height 2): planar faces, one with a hole
/// (the top and bottom), genus 1.
fn square_ring() -> Mesh {
    let outer = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)];
    let inner = [(3.0, 3.0), (7.0, 3.0), (7.0, 7.0), (3.0, 7.0)];
    let mut pos = Vec::new();
    for z in [0.0f32, 2.0] {
        for &(x, y) in outer.iter().chain(&inner) {
            pos.push(Vec3::new(x, y, z));
        }
    }
    // Vertex ids: bottom outer 0..4, bottom inner 4..8, top outer 8..12, top inner 12..16.
    let (bo, bi, to, ti) = (0u32, 4u32, 8u32, 12u32);
    let mut tris = Vec::new();
    for i in 0..4 {
        let j = (i + 1) % 4;
        // Top, facing +z.
        tris.push([to + i, to + j, ti + j]);
        tris.push([to + i, ti + j, ti + i]);
        // Bottom, facing -z.
        tris.push([bo + i, bi + j, bo + j]);
        tris.push([bo + i, bi + i, bi + j]);
        // Outer wall, facing away from the centre.
        tris.push([bo + i, bo + j, to + j]);
        tris.push([bo + i, to + j, to + i]);
        // Hole wall, facing the centre.
        tris.push([bi + j, bi + i, ti + i]);
        tris.push([bi + j, ti + i, ti + j]);
    }
    Mesh::new(pos, tris)
}

/// Distance from `p` to the surface of the square ring (brute force over its triangles).
fn ring_distance(ring: &Mesh, p: DVec3) -> f64 {
    (0..ring.triangle_count())
        .map(|t| {
            let [a, b, c] = ring.corners_f64(t);
            point_triangle_distance(p, a, b, c)
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn study_cube_takes_the_fast_path_and_meets_the_targets() {
    let s = 20.0;
    let input = primitives::box_mesh(Vec3::ZERO, Vec3::splat(s as f32), 11);
    let (out, report) = run(&input, 0.25);
    assert!(took_fast_path(&report), "{report:?}");
    // The aims (not only its targets): ≥ 30° minimum, ≥ 40° 1st percentile.
    check_quality(&out, 0.25, 30.0, 40.0);
    assert_eq!(
        topology(&out),
        Topology {
            components: 1,
            euler: 2,
            boundary_edges: 0,
            defects: 0
        }
    );
    // On the surface: every vertex has a coordinate exactly on a face plane.
    for p in &out.positions {
        let p = p.as_dvec3();
        assert!(
            (0..3).any(|a| p[a] == 0.0 || p[a] == s),
            "{p} off the faces"
        );
        assert!(
            p.min_element() >= 0.0 && p.max_element() <= s,
            "{p} outside"
        );
    }
    for c in 0..8 {
        let corner =
            Vec3::new((c & 1) as f32, ((c >> 1) & 1) as f32, ((c >> 2) & 1) as f32) * s as f32;
        assert!(out.positions.contains(&corner), "corner {corner} missing");
    }
    // Straight edges: output vertices on two faces lie exactly on a cube edge, evenly spaced
    // (80 segments of 0.25 mm per edge: 79 inner points on each of the 12 edges, plus corners).
    let on_edge = out
        .positions
        .iter()
        .filter(|p| (0..3).filter(|&a| p[a] == 0.0 || p[a] == s as f32).count() >= 2)
        .count();
    assert_eq!(on_edge, 12 * 79 + 8);
    // Outward orientation kept: positive volume of a 20³ box.
    assert!((input.signed_volume() - out.signed_volume()).abs() < 1e-6 * s * s * s);
    // The report agrees with independent measurements.
    let (mean, ..) = edge_lengths(&out);
    assert!((report.edge_length.mean - mean).abs() < 1e-9);
    assert_eq!(report.triangles_out, out.triangle_count());
    assert_eq!(report.feature_corners, 8);
    assert!(report.max_deviation <= 1e-9);
    let p01 = percentile(min_angles(&out), 0.01);
    assert!((report.angle_p01_deg - p01).abs() < 1e-3);
}

#[test]
fn tilted_cube_stays_on_its_planes() {
    // A cube rotated off every axis: planes in general position, f32 rounding in the input.
    let q = Quat::from_euler(glam::EulerRot::XYZ, 0.3, 0.7, 1.1);
    let mut input = primitives::box_mesh(Vec3::splat(-5.0), Vec3::splat(5.0), 3);
    input.transform_positions(|p| q * p);
    let (out, report) = run(&input, 0.4);
    assert!(took_fast_path(&report), "{report:?}");
    check_quality(&out, 0.4, 30.0, 35.0);
    assert_eq!(topology(&out).euler, 2);
    assert_eq!(topology(&out).defects, 0);
    assert_eq!(topology(&out).boundary_edges, 0);
    let dev = max_vertex_deviation(&input, &out);
    assert!(dev <= 1e-5, "deviation {dev}");
    assert_eq!(flipped_or_degenerate(&input, &out), 0);
    for c in 0..8 {
        let corner = q * Vec3::new(
            if c & 1 == 0 { -5.0 } else { 5.0 },
            if c & 2 == 0 { -5.0 } else { 5.0 },
            if c & 4 == 0 { -5.0 } else { 5.0 },
        );
        assert!(out.positions.contains(&corner), "corner {corner} missing");
    }
}

#[test]
fn face_with_a_hole_is_meshed_around_it() {
    let ring = square_ring();
    assert_eq!(topology(&ring).euler, 0);
    let (out, report) = run(&ring, 0.25);
    assert!(took_fast_path(&report), "{report:?}");
    assert_eq!(
        topology(&out),
        Topology {
            components: 1,
            euler: 0,
            boundary_edges: 0,
            defects: 0
        }
    );
    check_quality(&out, 0.25, 30.0, 35.0);
    // Nothing inside the hole, everything on the ring's surface, same area and volume.
    for p in &out.positions {
        let p = p.as_dvec3();
        assert!(ring_distance(&ring, p) <= 1e-6, "{p} off the surface");
    }
    for t in 0..out.triangle_count() {
        let [a, b, c] = out.corners_f64(t);
        let m = (a + b + c) / 3.0;
        assert!(
            !(m.x > 3.0 && m.x < 7.0 && m.y > 3.0 && m.y < 7.0 && (m.z == 0.0 || m.z == 2.0)),
            "triangle {t} covers the hole"
        );
    }
    assert!((out.area() - ring.area()).abs() < 1e-6 * ring.area());
    assert!(solidtex_mesh::intersect::self_intersections(&out).is_empty());
    assert!((out.signed_volume() - ring.signed_volume()).abs() < 1e-6 * ring.signed_volume());
}

#[test]
fn open_plate_keeps_its_boundary_exactly() {
    let input = primitives::grid_plate(10.0, 4);
    let (out, report) = run(&input, 0.5);
    assert!(took_fast_path(&report), "{report:?}");
    let topo = topology(&out);
    assert_eq!((topo.components, topo.euler, topo.defects), (1, 1, 0));
    // 20 boundary edges of 0.5 mm per side.
    assert_eq!(topo.boundary_edges, 80);
    check_quality(&out, 0.5, 30.0, 35.0);
    assert!(out.positions.iter().all(|p| p.z == 0.0));
    assert!((out.area() - 100.0).abs() < 1e-4);
}

#[test]
fn curved_input_and_off_mode_take_the_iterations() {
    let sphere = primitives::uv_sphere(Vec3::ZERO, 5.0, 24, 12);
    let (_, report) = run(&sphere, 1.0);
    assert_eq!(report.iterations, 10, "a sphere is not planar");
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 2);
    let params = RemeshParams {
        planar: PlanarMode::Off,
        ..RemeshParams::new(1.0)
    };
    let (out, report) = remesh(&cube, &params, &NoProgress).expect("remesh");
    assert_eq!(report.iterations, 10);
    assert_eq!(topology(&out).euler, 2);
}

/// The default mode declines curved inputs after analysing them, and the iterations make their
/// surface from that analysis (`Surface::rebuild_at`): the output is exactly that of
/// `planar: "off"`, also on both sides of the iterations' clean-up limit (an edge at L/50 ± 0.5 %,
/// merged only by the iterations' clean-up) and on a mixed planar/curved input.
#[test]
fn declined_inputs_mesh_exactly_as_with_the_fast_path_off() {
    let l = 1.0f32;
    let sphere = || primitives::uv_sphere(Vec3::ZERO, 5.0, 24, 12);
    let with_edge = |d: f64| {
        let mut m = sphere();
        let (v, w) = (121, 122); // neighbours on the equator
        let (pv, pw) = (m.positions[v].as_dvec3(), m.positions[w].as_dvec3());
        m.positions[v] = (pw + (pv - pw).normalize() * d).as_vec3();
        m
    };
    let inputs = [
        ("sphere", sphere()),
        ("edge under L/50", with_edge(0.0199 * l as f64)),
        ("edge over L/50", with_edge(0.0201 * l as f64)),
        ("cylinder", primitives::cylinder(5.0, 6.0, 32, 4)),
    ];
    for (what, m) in inputs {
        let params = |planar| RemeshParams {
            planar,
            ..RemeshParams::new(l)
        };
        let (auto, auto_report) = remesh(&m, &params(PlanarMode::Auto), &NoProgress).expect(what);
        let (off, off_report) = remesh(&m, &params(PlanarMode::Off), &NoProgress).expect(what);
        assert_eq!(auto_report.iterations, 10, "{what}");
        assert_eq!(auto.triangles, off.triangles, "{what}");
        assert_eq!(auto.positions, off.positions, "{what}");
        assert_eq!(
            format!("{auto_report:?}"),
            format!("{off_report:?}"),
            "{what}"
        );
    }
}

#[test]
fn fast_path_respects_the_budget_guard() {
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 2);
    let params = RemeshParams {
        max_triangles: Some(1000),
        ..RemeshParams::new(0.1)
    };
    assert!(matches!(
        remesh(&cube, &params, &NoProgress),
        Err(solidtex_remesh::RemeshError::TooManyTriangles { .. })
    ));
}

#[test]
fn mixed_mode_meshes_planar_caps_around_the_iterated_side() {
    // Planar caps, a curved side (32 segments: 11.25° between facets, below the feature angle).
    let (r, h) = (5.0, 6.0);
    let input = primitives::cylinder(r, h, 32, 4);
    let l = 0.5;
    let params = |planar| RemeshParams {
        planar,
        ..RemeshParams::new(l)
    };
    let (out, report) = remesh(&input, &params(PlanarMode::Mixed), &NoProgress).expect("remesh");
    let (iterated, _) = remesh(&input, &params(PlanarMode::Off), &NoProgress).expect("remesh");
    // Auto does not split mixed inputs.
    let (_, auto) = remesh(&input, &params(PlanarMode::Auto), &NoProgress).expect("remesh");
    assert_eq!(auto.iterations, 10);
    assert_eq!(report.iterations, 10);
    assert_ne!(
        out.triangles, iterated.triangles,
        "mixed mode fell back to the iterations"
    );
    assert_eq!(
        topology(&out),
        Topology {
            components: 1,
            euler: 2,
            boundary_edges: 0,
            defects: 0
        }
    );
    assert_eq!(flipped_or_degenerate(&input, &out), 0);
    assert!(solidtex_mesh::intersect::self_intersections(&out).is_empty());
    let dev = max_vertex_deviation(&input, &out);
    assert!(dev <= 0.1 * l as f64, "deviation {dev}");
    // The caps: every vertex at z = 0 or h inside the radius, and a lattice there.
    let caps: Vec<usize> = (0..out.triangle_count())
        .filter(|&t| {
            out.corners(t).iter().all(|p| p.z == 0.0) || out.corners(t).iter().all(|p| p.z == h)
        })
        .collect();
    assert!(!caps.is_empty());
    let cap_mesh = Mesh::new(
        out.positions.clone(),
        caps.iter().map(|&t| out.triangles[t]).collect(),
    );
    let p01 = percentile(min_angles(&cap_mesh), 0.01);
    assert!(p01 >= 30.0, "caps 1st percentile angle {p01}");
    assert!((out.signed_volume() - input.signed_volume()).abs() < 0.01 * input.signed_volume());
}

/// The fast path's triangles come in a spatial order: consecutive triangles are neighbours,
/// which the later stages' passes over stretches of triangles rely on (the texture guard's
/// runs, session 25). On the study cube at 0.25 mm the steps from one triangle's centroid to the
/// next average 1.75 L and 1.15 % of them exceed 10 L (a lattice row's end jumps back); with
/// spade's own order, which the band triangles had before, 10.9 L and 15.7 %.
#[test]
fn fast_path_triangles_come_in_spatial_order() {
    let input = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11);
    let l = 0.25;
    let (out, report) = run(&input, l);
    assert!(took_fast_path(&report), "{report:?}");
    let centre = |t: usize| {
        let [a, b, c] = out.corners(t);
        (a + b + c).as_dvec3() / 3.0
    };
    let steps: Vec<f64> = (1..out.triangles.len())
        .map(|t| centre(t).distance(centre(t - 1)) / l as f64)
        .collect();
    let mean = steps.iter().sum::<f64>() / steps.len() as f64;
    let big = steps.iter().filter(|&&s| s > 10.0).count() as f64 / steps.len() as f64;
    assert!(
        mean < 3.0 && big < 0.03,
        "mean step {mean} L, {} % over 10 L",
        100.0 * big
    );
}

//! Remeshing tests: every property is measured here by independent means (brute force or
//! analytic), not by the crate's own report.

mod common;

use common::*;
use glam::DVec3;
use solidtex_mesh::params::Validate;
use solidtex_mesh::{Mesh, NoProgress, Vec3, primitives};
use solidtex_remesh::{RemeshError, RemeshParams, estimate_triangles, remesh};

fn run(m: &Mesh, l: f32) -> (Mesh, solidtex_remesh::RemeshReport) {
    remesh(m, &RemeshParams::new(l), &NoProgress).expect("remesh")
}

/// Distance from p to the surface of the box [0, s]³ (p inside or on it).
fn box_distance(p: DVec3, s: f64) -> f64 {
    let inside = [p.x, p.y, p.z]
        .iter()
        .map(|&c| c.min(s - c))
        .fold(f64::INFINITY, f64::min);
    let outside = (p - p.clamp(DVec3::ZERO, DVec3::splat(s))).length();
    if outside > 0.0 { outside } else { inside.abs() }
}

/// Outward normal of the cube face a point (on the surface) belongs to, if it is on exactly one.
fn cube_face_normal(p: DVec3, s: f64) -> DVec3 {
    let mut n = DVec3::ZERO;
    for a in 0..3 {
        if p[a].abs() < 1e-4 {
            n[a] = -1.0;
        } else if (p[a] - s).abs() < 1e-4 {
            n[a] = 1.0;
        }
    }
    n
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

fn check_cube(input: &Mesh, out: &Mesh, s: f64) {
    let topo = topology(out);
    assert_eq!(
        topo,
        Topology {
            components: 1,
            euler: 2,
            boundary_edges: 0,
            defects: 0
        }
    );
    // Every vertex on the surface.
    let dev = out
        .positions
        .iter()
        .map(|p| box_distance(p.as_dvec3(), s))
        .fold(0.0, f64::max);
    assert!(dev <= 1e-4, "deviation {dev}");
    // The 8 corners, bit for bit.
    for c in 0..8 {
        let corner =
            Vec3::new((c & 1) as f32, ((c >> 1) & 1) as f32, ((c >> 2) & 1) as f32) * s as f32;
        assert!(out.positions.contains(&corner), "corner {corner} missing");
    }
    // The 12 edges straight and complete: output edges lying on a cube edge add up to 12·s.
    let on_edge = |p: DVec3| (0..3).filter(|&a| p[a] == 0.0 || p[a] == s).count() >= 2;
    let mut seen = std::collections::HashSet::new();
    let mut length = 0.0;
    for t in &out.triangles {
        for k in 0..3 {
            let (a, b) = (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]));
            let (pa, pb) = (
                out.positions[a as usize].as_dvec3(),
                out.positions[b as usize].as_dvec3(),
            );
            let same_line = (0..3)
                .filter(|&ax| pa[ax] == pb[ax] && (pa[ax] == 0.0 || pa[ax] == s))
                .count()
                >= 2;
            if on_edge(pa) && on_edge(pb) && same_line && seen.insert((a, b)) {
                length += (pa - pb).length();
            }
        }
    }
    assert!(
        (length - 12.0 * s).abs() < 1e-3,
        "cube edges covered by {length} mm of output edges"
    );
    // No flipped or degenerate triangle: normal along its face's outward axis.
    for t in 0..out.triangle_count() {
        let [a, b, c] = out.corners_f64(t);
        let n = (b - a).cross(c - a);
        let face = cube_face_normal((a + b + c) / 3.0, s);
        assert!(
            n.length() > 0.0 && n.normalize().dot(face) > 0.99,
            "triangle {t} flipped or off-face"
        );
    }
    let _ = input;
}

#[test]
fn study_cube_at_half_millimetre() {
    let input = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11);
    let (out, report) = run(&input, 0.5);
    check_cube(&input, &out, 20.0);
    check_quality(&out, 0.5, 25.0, 35.0);
    let (mean, ..) = edge_lengths(&out);
    assert!((report.edge_length.mean - mean).abs() < 1e-6);
    assert_eq!(report.triangles_out, out.triangle_count());
    assert_eq!(report.feature_corners, 8);
    assert!(report.max_deviation <= 1e-4);
}

#[test]
fn twelve_triangle_cube_becomes_fine_and_uniform() {
    let input = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
    assert_eq!(input.triangle_count(), 12);
    let (out, _) = run(&input, 1.0);
    check_cube(&input, &out, 20.0);
    check_quality(&out, 1.0, 25.0, 35.0);
    let estimate = estimate_triangles(2400.0, 1.0) as f64;
    let ratio = out.triangle_count() as f64 / estimate;
    assert!(
        (0.85..1.2).contains(&ratio),
        "{} triangles for an estimate of {estimate}",
        out.triangle_count()
    );
}

#[test]
fn small_box_with_unequal_sides() {
    let input = primitives::box_mesh_cells(Vec3::ZERO, Vec3::new(5.0, 3.0, 2.0), [3, 2, 1]);
    let (out, _) = run(&input, 0.25);
    let topo = topology(&out);
    assert_eq!(
        topo,
        Topology {
            components: 1,
            euler: 2,
            boundary_edges: 0,
            defects: 0
        }
    );
    let dev = max_vertex_deviation(&input, &out);
    assert!(dev <= 1e-4, "deviation {dev}");
    // Faces only 8 edges across: the rows beside the 12 feature lines are a large share of the
    // triangles, so the 1st percentile is a little below the study cube's.
    check_quality(&out, 0.25, 25.0, 33.0);
}

#[test]
fn open_plate_keeps_its_boundary() {
    let input = primitives::grid_plate(10.0, 4);
    let (out, _) = run(&input, 0.5);
    let topo = topology(&out);
    assert_eq!(topo.components, 1);
    assert_eq!(topo.euler, 1, "still a disk");
    assert_eq!(topo.defects, 0);
    assert!(out.positions.iter().all(|p| p.z == 0.0));
    // The boundary is the square: every boundary vertex on it, its length 40 mm.
    let mut directed = std::collections::HashSet::new();
    for t in &out.triangles {
        for k in 0..3 {
            directed.insert((t[k], t[(k + 1) % 3]));
        }
    }
    let on_square = |p: Vec3| p.x == 0.0 || p.x == 10.0 || p.y == 0.0 || p.y == 10.0;
    let mut perimeter = 0.0;
    for &(a, b) in &directed {
        if !directed.contains(&(b, a)) {
            let (pa, pb) = (out.positions[a as usize], out.positions[b as usize]);
            assert!(
                on_square(pa) && on_square(pb),
                "boundary left the square at {pa} {pb}"
            );
            perimeter += (pa.as_dvec3() - pb.as_dvec3()).length();
        }
    }
    assert!((perimeter - 40.0).abs() < 1e-4, "perimeter {perimeter}");
    for corner in [
        Vec3::ZERO,
        Vec3::new(10.0, 0.0, 0.0),
        Vec3::new(0.0, 10.0, 0.0),
        Vec3::new(10.0, 10.0, 0.0),
    ] {
        assert!(out.positions.contains(&corner));
    }
    assert!(out.triangles.iter().all(|t| {
        let [a, b, c] = t.map(|v| out.positions[v as usize].as_dvec3());
        (b - a).cross(c - a).z > 0.0
    }));
    check_quality(&out, 0.5, 25.0, 35.0);
}

#[test]
fn cylinder_keeps_rims_and_surface() {
    let input = primitives::cylinder(10.0, 30.0, 48, 3);
    let (out, report) = run(&input, 1.0);
    let topo = topology(&out);
    assert_eq!(
        topo,
        Topology {
            components: 1,
            euler: 2,
            boundary_edges: 0,
            defects: 0
        }
    );
    let dev = max_vertex_deviation(&input, &out);
    assert!(dev <= 1e-4, "deviation {dev}");
    assert_eq!(flipped_or_degenerate(&input, &out), 0);
    // Both rims are closed feature loops: vertices on a cap's plane and on the side wall (the
    // first 48·3·2 input triangles), spaced about L apart.
    let side = Mesh::new(
        input.positions.clone(),
        input.triangles[..48 * 3 * 2].to_vec(),
    );
    let rim = out
        .positions
        .iter()
        .filter(|p| {
            (p.z == 0.0 || p.z == 30.0)
                && max_vertex_deviation(&side, &Mesh::new(vec![**p], vec![])) <= 1e-5
        })
        .count();
    let expected = 2.0 * std::f64::consts::TAU * 10.0 / 1.0;
    assert!(
        (rim as f64 - expected).abs() < 0.1 * expected,
        "{rim} rim vertices"
    );
    assert_eq!(report.feature_corners, 0);
    check_quality(&out, 1.0, 25.0, 35.0);
}

#[test]
fn sphere_stays_on_its_surface() {
    let input = primitives::uv_sphere(Vec3::ZERO, 15.0, 32, 16);
    let (out, _) = run(&input, 1.0);
    let topo = topology(&out);
    assert_eq!(
        topo,
        Topology {
            components: 1,
            euler: 2,
            boundary_edges: 0,
            defects: 0
        }
    );
    let dev = max_vertex_deviation(&input, &out);
    assert!(dev <= 1e-4, "deviation {dev}");
    assert_eq!(flipped_or_degenerate(&input, &out), 0);
    assert!((out.signed_volume() / input.signed_volume() - 1.0).abs() < 0.01);
    check_quality(&out, 1.0, 25.0, 35.0);
}

#[test]
fn degenerate_triangles_are_dropped_and_reported() {
    let mut input = primitives::box_mesh(Vec3::ZERO, Vec3::splat(4.0), 2);
    let [a, b, _] = input.triangles[0];
    input.triangles.push([a, a, b]);
    // An exact duplicate vertex is welded too.
    input.positions.push(input.positions[0]);
    let (out, report) = run(&input, 0.5);
    assert_eq!(report.degenerate_dropped, 1);
    let topo = topology(&out);
    assert_eq!(
        topo,
        Topology {
            components: 1,
            euler: 2,
            boundary_edges: 0,
            defects: 0
        }
    );
}

#[test]
fn two_components_stay_two() {
    let mut input = primitives::box_mesh(Vec3::ZERO, Vec3::splat(3.0), 2);
    let other = primitives::box_mesh(Vec3::splat(5.0), Vec3::splat(7.0), 1);
    let base = input.positions.len() as u32;
    input.positions.extend(&other.positions);
    input
        .triangles
        .extend(other.triangles.iter().map(|t| t.map(|v| v + base)));
    let (out, _) = run(&input, 0.3);
    let topo = topology(&out);
    assert_eq!(
        topo,
        Topology {
            components: 2,
            euler: 4,
            boundary_edges: 0,
            defects: 0
        }
    );
}

#[test]
fn non_manifold_input_is_refused() {
    // Three triangles on one edge.
    let m = Mesh::new(
        vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::Y,
            Vec3::Z,
            Vec3::new(1.0, 1.0, 1.0),
        ],
        vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]],
    );
    let e = remesh(&m, &RemeshParams::new(0.5), &NoProgress).unwrap_err();
    assert!(matches!(e, RemeshError::NonManifold { .. }), "{e:?}");
    // The message says what and where: an end of the shared edge (0, 0, 0)–(1, 0, 0).
    let text = e.to_string();
    assert!(text.contains("more than two triangles"), "{text}");
    assert!(
        text.contains("(0.0000, 0.0000, 0.0000) mm")
            || text.contains("(1.0000, 0.0000, 0.0000) mm"),
        "{text}"
    );
    assert!(text.contains("repair stage"), "{text}");
    // A bow-tie: two tetrahedra sharing only vertex 0, located there.
    let tet = |o: Vec3| -> Vec<Vec3> { vec![o, o + Vec3::X, o + Vec3::Y, o + Vec3::Z] };
    let mut ps = tet(Vec3::ZERO);
    ps.extend(tet(Vec3::ZERO).into_iter().skip(1).map(|p| -p));
    let faces = |a: u32, b: u32, c: u32, d: u32| [[a, c, b], [a, b, d], [a, d, c], [b, c, d]];
    let mut ts = faces(0, 1, 2, 3).to_vec();
    ts.extend(faces(0, 4, 5, 6));
    let e = remesh(&Mesh::new(ps, ts), &RemeshParams::new(0.5), &NoProgress).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("bow-tie"), "{text}");
    assert!(text.contains("(0.0000, 0.0000, 0.0000) mm"), "{text}");
    assert!(matches!(
        remesh(&Mesh::default(), &RemeshParams::new(0.5), &NoProgress),
        Err(RemeshError::EmptyMesh)
    ));
}

#[test]
fn params_are_validated_and_budget_is_guarded() {
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 1);
    let err = remesh(&cube, &RemeshParams::new(-1.0), &NoProgress).unwrap_err();
    assert!(matches!(err, RemeshError::Invalid(ref e) if e.field == "edge_length"));
    let mut p = RemeshParams::new(0.01);
    p.max_triangles = Some(1_000_000);
    match remesh(&cube, &p, &NoProgress) {
        Err(RemeshError::TooManyTriangles { estimate, .. }) => {
            assert_eq!(estimate, estimate_triangles(2400.0, 0.01));
        }
        other => panic!("expected the budget guard, got {other:?}"),
    }
    assert!(RemeshParams::new(0.1).validate().is_ok());
    // Equilateral tiling: area / (√3/4·L²).
    let e = estimate_triangles(2400.0, 0.1) as f64;
    assert!((e - 2400.0 / (3f64.sqrt() / 4.0 * 0.01)).abs() <= 1.0);
}

/// A real CAD export (`../shared/models/voron_design_cube_v7.stl`: text engraved in the faces,
/// holes, chamfers, slivers in the input) at a coarse L: closed, manifold, print-ready by the
/// mesh crate's exact check, every vertex within L/10 of the input by the BVH.
#[test]
fn voron_design_cube_is_print_ready_and_on_the_surface() {
    let input = read_model("voron_design_cube_v7");
    let l = 1.0;
    let (out, _) = run(&input, l);
    let check = solidtex_mesh::check::check(&out, &solidtex_mesh::check::CheckParams::default());
    assert!(check.print_ready, "{:?}", check.reasons);
    assert_eq!(check.self_intersecting_pairs, Some(0));
    let topo = topology(&out);
    assert_eq!((topo.boundary_edges, topo.defects), (0, 0));
    assert_eq!(topo.components, topology(&input).components);
    assert_eq!(topo.euler, topology(&input).euler);
    let bvh = solidtex_mesh::bvh::TriangleBvh::build(&input);
    let dev = out
        .positions
        .iter()
        .map(|&p| bvh.closest_point(p).expect("closest").distance)
        .fold(0.0f32, f32::max);
    assert!(dev <= l / 10.0, "deviation {dev}");
    // The input has features closer together than L (text, chamfers): honest bound, measured
    // 1.26°; 1st percentile 19.6°.
    let angles = min_angles(&out);
    let min = angles.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(min >= 1.0, "min angle {min}");
}

/// The iterative remesher alone (these inputs are all-planar, which the planar fast path would
/// otherwise take).
fn run_iterative(m: &Mesh, l: f32) -> (Mesh, solidtex_remesh::RemeshReport) {
    let mut params = RemeshParams::new(l);
    params.planar = solidtex_remesh::PlanarMode::Off;
    remesh(m, &params, &NoProgress).expect("remesh")
}

/// Print-ready by the mesh crate's exact check (closed, manifold, no degenerate triangle, no
/// self-intersection), same topology as the input, every vertex within `tol` of it.
fn check_clean(input: &Mesh, out: &Mesh, tol: f64) {
    let check = solidtex_mesh::check::check(out, &solidtex_mesh::check::CheckParams::default());
    assert!(check.print_ready, "{:?}", check.reasons);
    assert_eq!(check.self_intersecting_pairs, Some(0));
    let (ti, to) = (topology(input), topology(out));
    assert_eq!((to.boundary_edges, to.defects), (0, 0));
    assert_eq!((to.components, to.euler), (ti.components, ti.euler));
    let dev = max_vertex_deviation(input, out);
    assert!(dev <= tol, "deviation {dev}");
    assert_eq!(flipped_or_degenerate(input, out), 0);
}

/// A triangular prism whose 60° corner is cut by a facet of width `w`: two vertical feature
/// lines `w` apart (each turns 60°), the situation of the spur gear's flanks.
fn cut_corner_prism(w: f64) -> Mesh {
    let (s, h) = (10.0, 3f64.sqrt() / 2.0);
    prism(
        &[
            [0.0, 0.0],
            [s - w, 0.0],
            [s - w / 2.0, w * h],
            [s / 2.0, s * h],
        ],
        5.0,
    )
}

/// Feature lines far closer than L/2: below L/50 the input clean-up merges them; at L/10 the
/// remesher has to live with two lines one tenth of an edge apart. Before the clean-up and the
/// chord and cap handling (this session) such inputs gave 0° triangles and folds.
#[test]
fn feature_lines_closer_than_the_edge_length() {
    let l = 0.5;
    for w in [0.004, 0.05] {
        let input = cut_corner_prism(w);
        let (out, _) = run_iterative(&input, l as f32);
        // A merged facet is replaced by one sharp edge: the surface moves by up to its width.
        let tol = if w < 0.02 * l { w } else { 1e-3 };
        check_clean(&input, &out, tol);
        // A facet kept as a strip of width w between two lines spaced L along it cannot have
        // angles above atan(w / L) (5.7° for w = L/10); a merged one has no such bound.
        let bound = if w < 0.02 * l {
            20.0
        } else {
            0.75 * (w / l).atan().to_degrees()
        };
        let min = min_angle(&out);
        assert!(min >= bound, "w = {w}: min angle {min}");
        // Everything else is well shaped: thin triangles only at the cut corner (x, y) ≈ (10, 0).
        let angles = min_angles(&out);
        let stray = (0..out.triangle_count())
            .filter(|&t| angles[t] < 20.0)
            .filter(|&t| {
                let [a, b, c] = out.corners_f64(t);
                let g = (a + b + c) / 3.0;
                (g.x - 10.0).hypot(g.y) > l
            })
            .count();
        assert_eq!(stray, 0, "w = {w}: thin triangles away from the cut corner");
    }
}

/// A cylinder of 120 facets with fan-triangulated caps: every cap triangle has a chord, and the
/// rim line is resampled under them (the chord triangles flattened to 0° before).
#[test]
fn fan_caps_with_chords_stay_clean() {
    let poly: Vec<[f64; 2]> = (0..120)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 120.0;
            [4.0 * a.cos(), 4.0 * a.sin()]
        })
        .collect();
    let input = prism(&poly, 3.0);
    let (out, _) = run_iterative(&input, 0.4);
    check_clean(&input, &out, 1e-3);
    let min = min_angle(&out);
    assert!(min >= 20.0, "min angle {min}");
}

/// Input vertices a few f32 ulps apart (a CAD export's duplicate points, the spur gear's 184
/// zero-area triangles): a tiny edge and a zero-height cap in a face are cleaned up, not kept.
#[test]
fn near_duplicate_input_vertices_are_merged() {
    // A square plate (open) whose bottom edge has a point 1e-5 mm from a corner and another
    // exactly on the edge (a cap).
    let p = |x: f32, y: f32| Vec3::new(x, y, 0.0);
    let positions = vec![
        p(0.0, 0.0),
        p(1e-5, 0.0),
        p(2.0, 0.0),
        p(4.0, 0.0),
        p(4.0, 4.0),
        p(0.0, 4.0),
    ];
    let triangles = vec![[0, 1, 5], [1, 2, 5], [2, 4, 5], [2, 3, 4]];
    let input = Mesh::new(positions, triangles);
    let (out, report) = run_iterative(&input, 0.5);
    let topo = topology(&out);
    assert_eq!((topo.components, topo.euler, topo.defects), (1, 1, 0));
    assert_eq!(flipped_or_degenerate(&input, &out), 0);
    assert!(max_vertex_deviation(&input, &out) <= 1e-6);
    // The tiny edge is gone: nothing near 1e-5 mm is left.
    assert!(report.edge_length.min > 0.1, "{:?}", report.edge_length);
    let min = min_angle(&out);
    assert!(min >= 25.0, "min angle {min}");
}

/// One of the shared real models (`../shared/models`).
fn read_model(name: &str) -> Mesh {
    let path = format!(
        "{}/../../../shared/models/{name}.stl",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut f = std::fs::File::open(&path).expect("open the model");
    let stl = stl_io::read_stl(&mut f).expect("read STL");
    Mesh::new(
        stl.vertices
            .iter()
            .map(|v| Vec3::new(v[0], v[1], v[2]))
            .collect(),
        stl.faces
            .iter()
            .map(|f| f.vertices.map(|i| i as u32))
            .collect(),
    )
}

/// The Voron drive frame has a 45° chamfer beside its bottom face, exactly at the feature
/// angle, so that crease is smooth, and both faces are fans of 15 mm triangles. The quality
/// flips before the refinement used to flip across it; the new diagonal ran through the solid,
/// refinement midpoints on it were far inside, and some were never projected back: one vertex
/// 0.469 mm off the surface at L = 0.4 (0.625 mm at 0.3). Those flips may now move the
/// surface by L/50 at most.
#[test]
fn drive_frame_chamfer_beside_long_fans_stays_on_the_surface() {
    let input = read_model("voron2_a_drive_frame_upper");
    let l = 0.4;
    let (out, _) = run(&input, l);
    let check = solidtex_mesh::check::check(&out, &solidtex_mesh::check::CheckParams::default());
    assert!(check.print_ready, "{:?}", check.reasons);
    let bvh = solidtex_mesh::bvh::TriangleBvh::build(&input);
    let dev = out
        .positions
        .iter()
        .map(|&p| bvh.closest_point(p).expect("closest").distance)
        .fold(0.0f32, f32::max);
    assert!(dev <= l / 10.0, "deviation {dev}");
}

/// The report's `max_deviation` is the surface's, not only the vertices': on a finely faceted
/// sphere remeshed coarsely, the vertices lie on the input but the chords between them sag
/// below it by about L²/(8r). Measured independently against the analytic sphere at every
/// output centroid and edge midpoint (the input's own facets are within r·(1 − cos(π/64)) of
/// it), the report agrees within that faceting error and is far above the vertices' distance.
#[test]
fn max_deviation_measures_the_chords_not_only_the_vertices() {
    let r = 2.0;
    let input = primitives::uv_sphere(Vec3::ZERO, r as f32, 128, 64);
    let (out, report) = run(&input, 0.5);
    let depth = |p: DVec3| r - p.length();
    let mut sag = 0f64;
    for t in 0..out.triangle_count() {
        let [a, b, c] = out.corners_f64(t);
        for p in [
            (a + b + c) / 3.0,
            (a + b) / 2.0,
            (b + c) / 2.0,
            (c + a) / 2.0,
        ] {
            sag = sag.max(depth(p));
        }
    }
    let facets = r * (1.0 - (std::f64::consts::PI / 64.0).cos());
    assert!(sag > 0.01, "chords sag by only {sag} mm");
    assert!(
        (report.max_deviation - sag).abs() <= facets + 1e-4,
        "report {} mm, chords {sag} mm (facets {facets} mm)",
        report.max_deviation
    );
}

/// The report's deviation on a coarse CAD input (the Voron cube: long chamfer edges, large
/// faces) is the two-sided distance at samples, and the input side needs a lattice along its
/// edges and faces, not only their midpoints and centroids (audit18 F1: 22 % low at 0.22 mm;
/// at 0.5 mm 83 % of a four times denser measure with those alone, 93 % with the lattice).
#[test]
fn coarse_cad_deviation_samples_the_input_edges() {
    let input = read_model("voron_design_cube_v7");
    let l = 0.5;
    let (out, report) = run(&input, l);
    let dense = solidtex_mesh::hausdorff::hausdorff(&input, &out, l / 4.0).max;
    let ratio = report.max_deviation / dense;
    assert!(
        (0.9..=1.01).contains(&ratio),
        "reported {} against {dense} measured densely",
        report.max_deviation
    );
}

/// The report is the same bits on any number of threads, its sums included (audit20 F1: the
/// mean and spread of the edge lengths were a float reduce in rayon's stealing order). The
/// sphere's 46 k triangles give over 65 536 half-edges, several parts of the sums.
#[test]
fn the_report_does_not_depend_on_the_thread_count() {
    let sphere = primitives::uv_sphere(Vec3::ZERO, 8.0, 48, 24);
    let params = RemeshParams::new(0.2);
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| remesh(&sphere, &params, &NoProgress))
            .unwrap()
    };
    let (one, one_report) = on(1);
    assert!(
        3 * one.triangles.len() > 2 * 65_536,
        "{}",
        one.triangles.len()
    );
    for threads in [2, 3, 4] {
        let (other, report) = on(threads);
        assert_eq!(other, one, "{threads} threads");
        assert_eq!(
            format!("{report:?}"),
            format!("{one_report:?}"),
            "{threads} threads"
        );
    }
}

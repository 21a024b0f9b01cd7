//! Tests of the direction field on procedural meshes.

use super::*;
use solidtex_mesh::NoProgress;
use solidtex_mesh::primitives;

fn directions(mesh: &Mesh, radius: f32) -> (Vec<Vec3>, SetupReport) {
    let params = SetupParams {
        smoothing_radius: Some(radius),
        ..SetupParams::default()
    };
    displacement_directions(mesh, &params, &NoProgress)
}

/// Outward normal of the cube face(s) a point lies on (exact analytic reference).
fn cube_face_axes(p: Vec3, size: f32) -> Vec3 {
    let mut e = Vec3::ZERO;
    for a in 0..3 {
        if p[a] == 0.0 {
            e[a] = -1.0;
        } else if p[a] == size {
            e[a] = 1.0;
        }
    }
    e
}

#[test]
fn far_from_edges_direction_is_the_face_normal_exactly() {
    let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 50); // 0.2 mm
    let r = 0.4;
    let (d, rep) = directions(&m, r);
    assert!(rep.feature_vertices > 0 && rep.smoothed_vertices > 0);
    for (p, n) in m.positions.iter().zip(&d) {
        // distance to the nearest cube edge line within its face
        let inner = (0..3)
            .filter(|&a| p[a] != 0.0 && p[a] != 10.0)
            .map(|a| p[a].min(10.0 - p[a]))
            .fold(f32::INFINITY, f32::min);
        let inner = if inner.is_finite() { inner } else { 0.0 }; // cube corner
        let e = cube_face_axes(*p, 10.0);
        let on_one_face = e.abs().element_sum() == 1.0;
        if on_one_face && inner > 2.0 * r + 1e-3 {
            assert_eq!(*n, e, "at {p}");
        }
        assert!((n.length() - 1.0).abs() < 1e-5);
    }
}

#[test]
fn directions_turn_smoothly_across_a_cube_edge() {
    // Along a path across the top/front edge (vertex spacing h = 0.1 mm). An inward
    // displacement |d| along a direction field turning at rate φ' (rad/mm) over a convex edge
    // folds when |d|·φ' ≥ 1; the texture stage uses R = 2·max|d|, so require φ'·R/2 < 0.8.
    let h = 0.1f32;
    let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(6.0), 60);
    let r = 0.35;
    let (d, _) = directions(&m, r);
    let mut path: Vec<(f32, Vec3)> = m
        .positions
        .iter()
        .zip(&d)
        .filter(|(p, _)| (p.x - 3.0).abs() < 1e-4 && (p.z == 6.0 || p.y == 0.0))
        .map(|(p, n)| (if p.z == 6.0 { p.y } else { -(6.0 - p.z) }, *n))
        .filter(|(s, _)| s.abs() < 1.5)
        .collect();
    path.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(path.len() > 20);
    let max_step = path
        .windows(2)
        .map(|w| w[0].1.angle_between(w[1].1))
        .fold(0.0f32, f32::max);
    let rate = max_step / h;
    assert!(rate * r / 2.0 < 0.8, "max turn rate {rate} rad/mm");
    // Plain normals jump 45° in one step: rate 7.85 rad/mm, which folds for |d| > 0.13 mm.
    // It still turns the full 90° from -Y to +Z across the band.
    assert!(path.first().unwrap().1.dot(-Vec3::Y) > 0.999);
    assert!(path.last().unwrap().1.dot(Vec3::Z) > 0.999);
}

#[test]
fn zero_radius_gives_plain_vertex_normals() {
    let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(2.0), 4);
    let (d, rep) = directions(&m, 0.0);
    assert_eq!(d, vertex_normals(&m));
    assert_eq!(rep.smoothed_vertices, 0);
}

#[test]
fn smooth_sphere_has_no_features_and_radial_directions() {
    let m = primitives::uv_sphere(Vec3::ZERO, 10.0, 128, 64);
    let (d, rep) = directions(&m, 0.5);
    assert_eq!(rep.feature_vertices, 0);
    for (p, n) in m.positions.iter().zip(&d) {
        assert!(n.dot(p.normalize()) > 0.999, "{p}");
    }
}

#[test]
fn deterministic_across_thread_counts() {
    // 145 200 triangles: one chunk of the fixed-point sums on one thread, three on four
    // (`MIN_CHUNK` is 65 536), so the chunks' reduction is what is compared (audit20 F13: at
    // 19 200 triangles every thread count made one chunk).
    let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(5.0), 110);
    assert!(m.triangles.len() > 2 * 65_536);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let four = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    let a = one.install(|| directions(&m, 0.3));
    let b = four.install(|| directions(&m, 0.3));
    assert_eq!(a, b);
}

#[test]
fn degenerate_input_never_gives_nan() {
    let mut m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(1.0), 3);
    m.positions.push(Vec3::splat(7.0)); // isolated
    let a = m.triangles[0][0];
    m.triangles.push([a, a, a]); // zero-area
    let (d, rep) = directions(&m, 0.3);
    assert!(d.iter().all(|v| v.is_finite()));
    assert_eq!(*d.last().unwrap(), Vec3::ZERO);
    assert_eq!(rep.zero_direction_vertices, 1);
}

#[test]
fn params_validate_and_parse() {
    let p: SetupParams = serde_json::from_str(r#"{"smoothing_radius": 0.4}"#).unwrap();
    assert_eq!(p.feature_angle_deg, 30.0);
    assert!(p.validate().is_ok());
    let bad = SetupParams {
        smoothing_radius: Some(-1.0),
        ..p
    };
    assert_eq!(bad.validate().unwrap_err().field, "smoothing_radius");
    assert!(serde_json::from_str::<SetupParams>(r#"{"radius": 1}"#).is_err());
}

#[test]
fn mean_edge_length_of_a_grid() {
    let m = primitives::grid_plate(1.0, 10);
    // Each cell: two edges of 0.1 and one diagonal of 0.1·√2 per triangle.
    let e = (0.2 + 0.1 * 2f64.sqrt()) / 3.0;
    assert!((mean_edge_length(&m) - e).abs() < 1e-7);
}

#[test]
fn coarse_mesh_uses_closest_points_of_large_faces() {
    // 5 mm faces, 1 mm radius: every face is "large". Edge midpoints must still get a direction
    // between their two faces, and face centres (5 mm from any edge) the exact face normal.
    let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 2);
    let (d, rep) = directions(&m, 1.0);
    assert!(rep.smoothed_vertices > 0);
    for (p, n) in m.positions.iter().zip(&d) {
        assert!((n.length() - 1.0).abs() < 1e-5);
        let e = cube_face_axes(*p, 10.0);
        if e.abs().element_sum() == 1.0 {
            assert_eq!(*n, e, "{p}");
        } else {
            assert!(n.dot(e.normalize()) > 0.9, "{p}: {n}");
        }
    }
}

/// The smoothed field against its definition computed by brute force, face by face: within
/// `2R` of a feature vertex, the plain vertex normal blended by the smoothstep in `δ` with the
/// ball average `Σ n_f·A_f·(1 − ρ²/R²)²` over every face whose centroid is within `R`
/// (`ρ`: distance to the centroid); elsewhere the plain normal exactly. The stage aggregates
/// faces into surfels of `R/4` (here about 1.5 faces across), so directions agree to a small
/// angle, not bit for bit: 3.3° at most, next to the cube's corners where one surfel cell holds
/// faces of three sides. Losing surfels turns them by far more (dropping the surfels of every
/// other band cell: 35°).
#[test]
fn smoothed_directions_match_a_brute_force_ball_average() {
    let (size, r) = (4.0f32, 0.6f32);
    let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(size), 40); // 0.1 mm
    let (got, rep) = directions(&m, r);
    let plain = vertex_normals(&m);
    assert!(rep.smoothed_vertices > 0);
    // The cube's feature vertices: those on two or three faces (its edges and corners).
    let features: Vec<Vec3> = m
        .positions
        .iter()
        .copied()
        .filter(|&p| cube_face_axes(p, size).abs().element_sum() >= 2.0)
        .collect();
    let faces: Vec<(Vec3, Vec3)> = (0..m.triangles.len())
        .map(|t| {
            let [a, b, c] = m.corners(t);
            let cross = (b - a).cross(c - a);
            ((a + b + c) / 3.0, cross * 0.5) // centroid, unit normal × area
        })
        .collect();
    let smoothstep = |x: f32| {
        let t = ((x - r) / r).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    let mut worst = 0.0f32;
    let mut compared = 0;
    for (v, &p) in m.positions.iter().enumerate().step_by(3) {
        let delta = features
            .iter()
            .map(|f| f.distance(p))
            .fold(f32::INFINITY, f32::min);
        if delta >= 2.0 * r {
            assert_eq!(got[v], plain[v], "at {p}, {delta} mm from the edges");
            continue;
        }
        let sum: Vec3 = faces
            .iter()
            .filter_map(|&(c, n)| {
                let q = c.distance_squared(p) / (r * r);
                (q < 1.0).then(|| n * (1.0 - q) * (1.0 - q))
            })
            .sum();
        let t = smoothstep(delta);
        let want = (plain[v] * t + sum.normalize() * (1.0 - t)).normalize();
        let angle = want.dot(got[v]).clamp(-1.0, 1.0).acos().to_degrees();
        worst = worst.max(angle);
        compared += 1;
        assert!(angle < 4.0, "at {p}: {} against {want}, {angle}°", got[v]);
    }
    assert!(
        compared > 1000 && worst > 0.0,
        "{compared} compared, worst {worst}°"
    );
}

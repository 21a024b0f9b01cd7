//! BVH queries against brute force over all triangles.

use glam::DVec3;
use proptest::prelude::*;
use solidtex_mesh::bvh::closest_point_on_triangle;
use solidtex_mesh::{Aabb, Mesh, TriangleBvh, Vec3, primitives};

fn brute_closest(m: &Mesh, p: Vec3, filter: impl Fn(u32) -> bool) -> Option<(u32, f64)> {
    (0..m.triangles.len())
        .filter(|&t| filter(t as u32))
        .map(|t| {
            let [a, b, c] = m.corners_f64(t);
            let (q, _) = closest_point_on_triangle(p.as_dvec3(), a, b, c);
            (t as u32, (q - p.as_dvec3()).length())
        })
        .min_by(|x, y| x.1.total_cmp(&y.1))
}

/// Ray–triangle reference: the plane hit, then an inside test by barycentric coordinates, f64.
fn brute_ray(m: &Mesh, o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Option<(u32, f64)> {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    (0..m.triangles.len())
        .filter_map(|t| {
            let [a, b, c] = m.corners_f64(t);
            let n = (b - a).cross(c - a);
            let den = n.dot(d);
            if den == 0.0 {
                return None;
            }
            let s = n.dot(a - o) / den;
            let x = o + d * s;
            let w = [
                (c - b).cross(x - b),
                (a - c).cross(x - c),
                (b - a).cross(x - a),
            ]
            .map(|v| v.dot(n));
            let inside = w.iter().all(|&v| v >= -1e-9 * n.length_squared());
            (inside && s > t_min as f64 && s <= t_max as f64).then_some((t as u32, s))
        })
        .min_by(|x, y| x.1.total_cmp(&y.1))
}

/// Both builders: every query must give the same answers on either tree.
fn builds(m: &Mesh) -> Vec<TriangleBvh> {
    vec![TriangleBvh::build(m), TriangleBvh::build_morton(m)]
}

fn test_meshes() -> Vec<Mesh> {
    vec![
        primitives::uv_sphere(Vec3::new(1.0, 2.0, 3.0), 10.0, 20, 10),
        primitives::box_mesh(Vec3::ZERO, Vec3::new(20.0, 10.0, 5.0), 4),
        primitives::grid_plate(10.0, 6),
    ]
}

#[test]
fn closest_point_on_triangle_regions() {
    let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
    let cases = [
        (DVec3::new(0.2, 0.2, 1.0), DVec3::new(0.2, 0.2, 0.0)),
        (DVec3::new(-1.0, -1.0, 0.0), a),
        (DVec3::new(2.0, -0.1, 0.0), b),
        (DVec3::new(0.5, -2.0, 3.0), DVec3::new(0.5, 0.0, 0.0)),
        (DVec3::new(1.0, 1.0, 0.0), DVec3::new(0.5, 0.5, 0.0)),
        (DVec3::new(-0.5, 0.5, 0.0), DVec3::new(0.0, 0.5, 0.0)),
    ];
    for (p, want) in cases {
        let (q, w) = closest_point_on_triangle(p, a, b, c);
        assert!((q - want).length() < 1e-12, "{p} -> {q}, want {want}");
        assert!((a * w[0] + b * w[1] + c * w[2] - q).length() < 1e-12);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12 && w.iter().all(|&x| x >= 0.0));
    }
    // Degenerate triangles fall back to their edges.
    let (q, _) = closest_point_on_triangle(DVec3::new(0.5, 1.0, 0.0), a, b, b * 0.5);
    assert!((q - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn closest_point_on_triangle_beats_samples(
        p in prop::array::uniform3(-3.0f64..3.0),
        t in prop::array::uniform3(prop::array::uniform3(-2.0f64..2.0)),
    ) {
        let [a, b, c] = t.map(DVec3::from);
        let p = DVec3::from(p);
        let (q, w) = closest_point_on_triangle(p, a, b, c);
        let d = (q - p).length();
        prop_assert!((a * w[0] + b * w[1] + c * w[2] - q).length() < 1e-9);
        for i in 0..=20 {
            for j in 0..=20 - i {
                let (u, v) = (i as f64 / 20.0, j as f64 / 20.0);
                let s = a * (1.0 - u - v) + b * u + c * v;
                prop_assert!((s - p).length() >= d - 1e-9);
            }
        }
    }
}

#[test]
fn closest_point_matches_brute_force() {
    let mut rng = 12345u64;
    let mut next = || {
        rng = rng
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((rng >> 11) as f64 / (1u64 << 53) as f64) as f32
    };
    for (m, bvh) in test_meshes()
        .into_iter()
        .flat_map(|m| builds(&m).into_iter().map(move |b| (m.clone(), b)))
    {
        assert_eq!(bvh.triangle_count(), m.triangles.len());
        let bb = m.bounding_box();
        for _ in 0..300 {
            let p = bb.min - Vec3::splat(5.0)
                + Vec3::new(next(), next(), next()) * (bb.size() + Vec3::splat(10.0));
            let got = bvh.closest_point(p).unwrap();
            let (_, want) = brute_closest(&m, p, |_| true).unwrap();
            assert!(
                (got.distance as f64 - want).abs() < 1e-5,
                "{p}: {} vs {want}",
                got.distance
            );
            assert!(((got.point - p).length() as f64 - want).abs() < 1e-4);
            // The reported triangle and barycentric coordinates reproduce the point.
            let [a, b, c] = m.corners(got.triangle as usize);
            let w = got.barycentric;
            assert!((a * w[0] + b * w[1] + c * w[2] - got.point).length() < 1e-4);
            // Bounded queries: found iff within the bound.
            let r = want as f32;
            assert!(bvh.closest_point_within(p, r * 1.001 + 1e-6).is_some());
            assert!(bvh.closest_point_within(p, r * 0.999 - 1e-6).is_none());
            // Filtered: only even triangles.
            let got = bvh
                .closest_point_filtered(p, f32::INFINITY, |t| t % 2 == 0)
                .unwrap();
            let (_, want) = brute_closest(&m, p, |t| t % 2 == 0).unwrap();
            assert_eq!(got.triangle % 2, 0);
            assert!((got.distance as f64 - want).abs() < 1e-5);
        }
    }
    assert!(
        TriangleBvh::build(&Mesh::default())
            .closest_point(Vec3::ZERO)
            .is_none()
    );
}

#[test]
fn ray_cast_matches_brute_force() {
    let mut rng = 99u64;
    let mut next = || {
        rng = rng
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((rng >> 11) as f64 / (1u64 << 53) as f64) as f32 * 2.0 - 1.0
    };
    for (m, bvh) in test_meshes()
        .into_iter()
        .flat_map(|m| builds(&m).into_iter().map(move |b| (m.clone(), b)))
    {
        let c = m.bounding_box().center();
        let mut hits = 0;
        for _ in 0..300 {
            let o = c + Vec3::new(next(), next(), next()) * 30.0;
            let d = c + Vec3::new(next(), next(), next()) * 6.0 - o;
            let got = bvh.ray_cast(o, d, 0.0, 1e3);
            let want = brute_ray(&m, o, d, 0.0, 1e3);
            match (got, want) {
                (Some(g), Some((_, t))) => {
                    assert!((g.t as f64 - t).abs() < 1e-4 * t.max(1.0), "{} vs {t}", g.t);
                    hits += 1;
                }
                (None, None) => {}
                (g, w) => panic!("ray {o} {d}: {g:?} vs {w:?}"),
            }
        }
        assert!(hits > 30, "too few hits to be a test: {hits}");
    }
    // A ray along -z onto a unit plate: t_max is inclusive, t_min exclusive.
    let plate = primitives::grid_plate(1.0, 1);
    let bvh = TriangleBvh::build(&plate);
    let o = Vec3::new(0.3, 0.6, 2.0);
    assert_eq!(bvh.ray_cast(o, -Vec3::Z, 0.0, 2.0).map(|h| h.t), Some(2.0));
    assert!(bvh.ray_cast(o, -Vec3::Z, 0.0, 1.99).is_none());
    assert!(bvh.ray_cast(o, -Vec3::Z, 2.0, 5.0).is_none());
}

#[test]
fn aabb_query_matches_brute_force() {
    for (m, bvh) in test_meshes()
        .into_iter()
        .flat_map(|m| builds(&m).into_iter().map(move |b| (m.clone(), b)))
    {
        let bb = m.bounding_box();
        for k in 0..50 {
            let f = k as f32 / 50.0;
            let lo = bb.min + bb.size() * Vec3::new(f, 1.0 - f, 0.5 * f);
            let q = Aabb {
                min: lo,
                max: lo + bb.size() * 0.2,
            };
            let mut got = Vec::new();
            bvh.for_each_in_aabb(&q, |t| got.push(t));
            got.sort_unstable();
            let want: Vec<u32> = (0..m.triangles.len() as u32)
                .filter(|&t| {
                    let c = m.corners(t as usize);
                    let (l, h) = (c[0].min(c[1]).min(c[2]), c[0].max(c[1]).max(c[2]));
                    l.cmple(q.max).all() && h.cmpge(q.min).all()
                })
                .collect();
            assert_eq!(got, want);
        }
    }
}

#[test]
fn refit_follows_moved_vertices() {
    let m0 = primitives::uv_sphere(Vec3::ZERO, 5.0, 16, 8);
    for mut bvh in builds(&m0) {
        let mut m = m0.clone();
        m.transform_positions(|p| p * 1.5 + Vec3::X);
        bvh.refit(&m);
        for p in [
            Vec3::ZERO,
            Vec3::new(9.0, 0.0, 0.0),
            Vec3::new(0.0, -12.0, 3.0),
        ] {
            let got = bvh.closest_point(p).unwrap();
            let (_, want) = brute_closest(&m, p, |_| true).unwrap();
            assert!((got.distance as f64 - want).abs() < 1e-5);
        }
    }
}

#[test]
fn subset_bvh_sees_only_its_triangles() {
    let mut m = primitives::uv_sphere(Vec3::ZERO, 5.0, 24, 12);
    let keep = |t: u32| t % 3 != 1;
    let subset: Vec<u32> = (0..m.triangles.len() as u32).filter(|&t| keep(t)).collect();
    let mut bvh = TriangleBvh::build_subset(&m, &subset);
    assert_eq!(bvh.triangle_count(), subset.len());
    for round in 0..2 {
        for k in 0..60 {
            let f = k as f32 / 60.0 * std::f32::consts::TAU;
            let p = Vec3::new(f.cos() * 7.0, f.sin() * 3.0, 4.0 * (2.0 * f).sin());
            let got = bvh.closest_point(p).unwrap();
            let (t, want) = brute_closest(&m, p, keep).unwrap();
            assert!(
                keep(got.triangle),
                "{round} {p}: {} not in subset",
                got.triangle
            );
            assert!((got.distance as f64 - want).abs() < 1e-5, "{round} {p} {t}");
            let q = Aabb {
                min: p - Vec3::splat(2.0),
                max: p + Vec3::splat(2.0),
            };
            let mut seen = Vec::new();
            bvh.for_each_in_aabb(&q, |t| seen.push(t));
            seen.sort_unstable();
            let want: Vec<u32> = subset
                .iter()
                .copied()
                .filter(|&t| {
                    let c = m.corners(t as usize);
                    let (l, h) = (c[0].min(c[1]).min(c[2]), c[0].max(c[1]).max(c[2]));
                    l.cmple(q.max).all() && h.cmpge(q.min).all()
                })
                .collect();
            assert_eq!(seen, want);
        }
        // Refit takes the whole mesh and follows its moved vertices.
        m.transform_positions(|p| p * 0.7 - Vec3::Y);
        bvh.refit(&m);
    }
}

#[test]
fn morton_tree_finds_the_same_intersections() {
    use solidtex_mesh::intersect::{self_intersections_among, self_intersections_with};
    // Two overlapping spheres in one mesh: a ring of intersecting pairs.
    let mut m = primitives::uv_sphere(Vec3::ZERO, 5.0, 32, 16);
    let b = primitives::uv_sphere(Vec3::new(6.0, 1.0, 0.5), 4.0, 28, 14);
    let off = m.positions.len() as u32;
    m.positions.extend(&b.positions);
    m.triangles
        .extend(b.triangles.iter().map(|t| t.map(|v| v + off)));
    let want = self_intersections_with(&m, &TriangleBvh::build(&m));
    assert!(want.len() > 20, "{}", want.len());
    assert_eq!(
        self_intersections_with(&m, &TriangleBvh::build_morton(&m)),
        want
    );
    // A subset tree answers the pairs touching the subset, as long as it holds their partners.
    let all: Vec<u32> = (0..m.triangles.len() as u32).collect();
    let sub = TriangleBvh::build_subset(&m, &all);
    assert_eq!(self_intersections_among(&m, &sub, &all), want);
}

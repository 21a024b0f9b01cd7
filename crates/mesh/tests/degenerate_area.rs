//! `check`'s degenerate-triangle rule is relative: an area of at most `1e-12 · d²` (d the
//! bounding-box diagonal) counts as zero, the rule of `validate.py` and of `repair` (audit18 F3:
//! a cube with a 1e-9 mm² sliver passed `check` and was written, validate.py refused it).

use proptest::prelude::*;
use solidtex_mesh::predicates::collinear;
use solidtex_mesh::topology::{DEGENERATE_AREA_RATIO, analyze, degenerate_area_threshold};
use solidtex_mesh::{CheckParams, Mesh, Vec3, check, primitives};

/// A cube `[0, side]³` (12 triangles) whose bottom triangle on the edge from the origin to
/// `(side, 0, 0)` is split in three at `(side / 2, height, 0)`: one of the three lies along that
/// edge with area `side · height / 2`. Still closed, oriented and free of intersections. Returns
/// the mesh and the index of the thin triangle.
fn split_cube(side: f32, height: f32) -> (Mesh, u32) {
    let mut m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(side), 1);
    let (o, x) = (Vec3::ZERO, Vec3::new(side, 0.0, 0.0));
    let t = (0..m.triangles.len())
        .find(|&t| {
            let c = m.corners(t);
            c.iter().all(|p| p.z == 0.0) && c.contains(&o) && c.contains(&x)
        })
        .expect("a bottom triangle on the x edge");
    let p = m.positions.len() as u32;
    m.positions.push(Vec3::new(side / 2.0, height, 0.0));
    let [a, b, c] = m.triangles[t];
    m.triangles[t] = [a, b, p];
    m.triangles.push([b, c, p]);
    m.triangles.push([c, a, p]);
    let thin = [t, m.triangles.len() - 2, m.triangles.len() - 1]
        .into_iter()
        .find(|&u| {
            let c = m.corners(u);
            c.contains(&o) && c.contains(&x)
        })
        .expect("the thin triangle") as u32;
    (m, thin)
}

#[test]
fn a_sliver_of_1e_9_mm2_on_a_20_mm_cube_is_refused_and_named() {
    // d² = 3 · 20² = 1200 mm², so the threshold is 1.2e-9 mm²; the sliver is 20 · 1e-10 / 2.
    let (m, thin) = split_cube(20.0, 1e-10);
    let r = check(&m, &CheckParams::default());
    assert!(!r.print_ready);
    assert_eq!(r.degenerate, 1);
    assert!(r.watertight && r.consistently_oriented && r.outward);
    assert_eq!(r.self_intersecting_pairs, Some(0), "{:?}", r.reasons);
    assert_eq!(r.reasons.len(), 1, "{:?}", r.reasons);
    let reason = &r.reasons[0];
    let v = m.triangles[thin as usize][0];
    let expected = format!(
        "1 degenerate triangles (0 with a repeated vertex, 1 with zero area; first: triangle \
         {thin} at vertex {v} "
    );
    assert!(reason.starts_with(&expected), "{reason}");
    assert!(
        reason.contains(", area 1.00e-9 mm²; an area of at most 1.20e-9 mm² (1e-12 of the bounding-box diagonal squared) counts as zero)"),
        "{reason}"
    );
    let t = analyze(&m);
    assert_eq!((t.zero_area_triangles, t.repeated_vertex_triangles), (1, 0));
    let (first, area) = t.first.zero_area_triangle.expect("named");
    assert_eq!(first, thin);
    assert!((area - 1e-9).abs() < 1e-15, "{area}");
    assert!((t.degenerate_area_threshold - 1.2e-9).abs() < 1e-18);
    // Not flat in exact arithmetic: the relative rule is what refuses it.
    let [a, b, c] = m.corners(thin as usize);
    assert!(!collinear(a, b, c));
}

#[test]
fn a_thin_triangle_above_the_threshold_is_accepted() {
    // Twice the area of the refused sliver: 2e-9 mm² > 1.2e-9 mm².
    let (m, _) = split_cube(20.0, 2e-10);
    let r = check(&m, &CheckParams::default());
    assert!(r.print_ready, "{:?}", r.reasons);
    assert_eq!(r.degenerate, 0);
}

#[test]
fn the_rule_scales_with_the_part() {
    // A 0.02 mm cube: d² = 1.2e-3 mm², threshold 1.2e-15 mm². A triangle of 2e-15 mm² is far
    // below any absolute threshold a 20 mm part would use, but legit on this part; half of it is
    // not. The heights are exact in f32 near zero.
    let (tiny, _) = split_cube(0.02, 2e-13);
    let r = check(&tiny, &CheckParams::default());
    assert!(r.print_ready, "{:?}", r.reasons);
    let t = analyze(&tiny);
    assert!((t.degenerate_area_threshold / 1.2e-15 - 1.0).abs() < 1e-6);
    let (sliver, thin) = split_cube(0.02, 1e-13);
    let r = check(&sliver, &CheckParams::default());
    assert_eq!(r.degenerate, 1, "{:?}", r.reasons);
    assert_eq!(
        analyze(&sliver).first.zero_area_triangle.map(|(t, _)| t),
        Some(thin)
    );
    // A 20 m part: d² = 1.2e9 mm², threshold 1.2e-3 mm², so a triangle of 1e-3 mm² (0.1 µm
    // high on a 20 m edge) is degenerate there.
    let (huge, _) = split_cube(20_000.0, 1e-7);
    assert_eq!(analyze(&huge).zero_area_triangles, 1);
}

#[test]
fn the_threshold_uses_the_referenced_finite_vertices_only() {
    let m = primitives::box_mesh(Vec3::ZERO, Vec3::splat(1.0), 1);
    let mut positions = m.positions.clone();
    // An unreferenced far vertex and a non-finite one do not widen the box.
    positions.push(Vec3::splat(1e6));
    positions.push(Vec3::splat(f32::INFINITY));
    let d = degenerate_area_threshold(&positions, &m.triangles, DEGENERATE_AREA_RATIO);
    assert!((d - 3e-12).abs() < 1e-24, "{d}");
    let mut tris = m.triangles.clone();
    tris.push([0, 1, positions.len() as u32 - 1]);
    let d = degenerate_area_threshold(&positions, &tris, DEGENERATE_AREA_RATIO);
    assert!((d - 3e-12).abs() < 1e-24, "{d}");
    assert_eq!(degenerate_area_threshold(&positions, &[], 1e-12), 0.0);
    // A corrupt coordinate: the box is capped at a cube of the extent limit (100 000 mm), so
    // the extent is the reason, not every triangle of the part called flat.
    let mut corrupt = m.clone();
    corrupt.positions[6] = Vec3::splat(1e30);
    let t = analyze(&corrupt);
    assert!((t.degenerate_area_threshold - 3e-2).abs() < 1e-9, "{t:?}");
    assert_eq!(t.zero_area_triangles, 0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Every exactly collinear triangle is counted as zero-area (the area rule implies the
    /// exact test), and a counted one has an area at most the threshold. Corners on a coarse
    /// grid make collinear triples common; the offset and scale move them off small integers.
    #[test]
    fn exactly_flat_triangles_are_always_counted(
        corners in prop::collection::vec((0i32..4, 0i32..4, 0i32..3), 3..40),
        scale in prop::sample::select(vec![1e-3f32, 0.37, 1.0, 64.0, 3.0e4]),
        offset in prop::sample::select(vec![0.0f32, 1.0, -250.0, 1.0e4]),
    ) {
        let positions: Vec<Vec3> = corners
            .iter()
            .map(|&(x, y, z)| Vec3::new(x as f32, y as f32, z as f32) * scale + Vec3::splat(offset))
            .collect();
        let n = positions.len() as u32;
        let triangles: Vec<[u32; 3]> = (0..n)
            .flat_map(|a| (a + 1..n).map(move |b| [a, b, (a + b + 1) % n]))
            .filter(|t| t[2] != t[0] && t[2] != t[1])
            .collect();
        let m = Mesh::new(positions, triangles);
        let t = analyze(&m);
        let mut expected_at_least = 0;
        for u in 0..m.triangles.len() {
            let [a, b, c] = m.corners(u);
            expected_at_least += collinear(a, b, c) as usize;
        }
        prop_assert!(t.zero_area_triangles >= expected_at_least);
        if let Some((_, area)) = t.first.zero_area_triangle {
            prop_assert!(area <= t.degenerate_area_threshold);
        }
        // Exactly the triangles at or under the threshold (or flat) are counted.
        let counted = (0..m.triangles.len())
            .filter(|&u| {
                let [a, b, c] = m.corners_f64(u);
                0.5 * (b - a).cross(c - a).length() <= t.degenerate_area_threshold
            })
            .count();
        prop_assert_eq!(t.zero_area_triangles, counted);
    }
}

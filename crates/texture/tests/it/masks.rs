//! Masks leave vertices exactly unchanged; the bed stays flat and nothing sinks below it.

use solidtex_mesh::{Vec3, primitives};

use crate::common::{PATTERNS, params, run};

#[test]
fn bed_face_stays_flat_and_nothing_goes_below_it() {
    let cube = primitives::box_mesh(Vec3::new(0.0, 0.0, 1.0), Vec3::new(5.0, 5.0, 6.0), 50);
    for (name, json) in PATTERNS {
        let (out, rep) = run(&cube, &params(json, ""));
        assert_eq!(rep.bed_faces, 2 * 50 * 50, "{name}");
        for (a, b) in cube.positions.iter().zip(&out.positions) {
            assert!(b.z >= 1.0, "{name}: {a} went to {b}");
            if a.z == 1.0 {
                assert_eq!(a, b, "{name}: bed vertex moved");
            }
        }
    }
    // Without the bed mask the bottom face is textured like any other and vertices do go
    // below the bed plane.
    let (out, _) = run(&cube, &params(PATTERNS[5].1, r#""mask": {"bed": false}"#));
    assert!(out.positions.iter().any(|p| p.z < 1.0));
    // With it, side-face vertices next to the bottom edge (whose smoothed directions tilt
    // downwards) are clamped rather than pushed below the plane.
    // Dots 0.5 mm high centred on the bottom edge (a lattice layer at z = 1 via the frame).
    let dots = r#"{"kind": "dots", "diameter": 2.0, "height": 0.5, "spacing": 2.5, "frame": {"origin": [0, 0, 1]}}"#;
    // (Without the bed fade, which keeps the first rows above the bed low enough not to reach it.)
    let (out, rep) = run(&cube, &params(dots, r#""mask": {"bed_falloff": 0}"#));
    assert!(rep.clamped_vertices > 0);
    assert!(out.positions.iter().all(|p| p.z >= 1.0));
    let (out, _) = run(&cube, &params(dots, r#""mask": {"bed": false}"#));
    assert!(out.positions.iter().any(|p| p.z < 1.0));
}

#[test]
fn facing_and_region_masks_leave_vertices_exactly_unchanged() {
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(4.0), 40);
    let mask =
        r#""mask": {"bed": false, "facing": [0, 0, 1], "within_deg": 10, "z_range": [-1, 1]}"#;
    let (out, rep) = run(&cube, &params(PATTERNS[5].1, mask));
    let mut unchanged = 0;
    for (a, b) in cube.positions.iter().zip(&out.positions) {
        let top_interior = a.z == 4.0 && a.x > 0.0 && a.x < 4.0 && a.y > 0.0 && a.y < 4.0;
        if top_interior || a.z <= 1.0 {
            assert_eq!(a, b);
            unchanged += 1;
        }
    }
    assert_eq!(rep.masked_vertices, unchanged);
    assert!(rep.displaced_vertices > 1000);
}

#[test]
fn falloff_blends_between_masked_and_full_displacement() {
    let plate = primitives::grid_plate(4.0, 40);
    let mask = r#""mask": {"bed": false, "half_space": {"point": [2, 0, 0], "normal": [-1, 0, 0]}, "falloff": 1.0}"#;
    let p = params(PATTERNS[5].1, mask);
    let f = p.pattern.height_field();
    let (out, rep) = run(&plate, &p);
    assert!(rep.blended_vertices > 0);
    for (a, b) in plate.positions.iter().zip(&out.positions) {
        let t = (a.x - 2.0).clamp(0.0, 1.0);
        let m = if a.x <= 2.0 {
            0.0
        } else {
            t * t * (3.0 - 2.0 * t)
        };
        assert!(((b.z - a.z) - m * f.height(*a)).abs() < 1e-5, "{a}");
    }
}

/// `gap_below` keeps the walls of a 1 mm bore exactly where they are and textures the walls of
/// a 2–2.5 mm opening and the outside; rays are the selector's own business, so the expected
/// sets come from the block's construction.
#[test]
fn gap_below_keeps_a_narrow_bore_and_textures_a_wide_opening() {
    let h = 0.25;
    // 8 × 5 × 3 mm block; a 1 × 1 mm bore at x 1.5–2.5, y 2–3, and a 2.5 × 2 mm opening at
    // x 4.5–7, y 1.5–3.5, both through z.
    let block = primitives::voxel_boundary([32, 20, 12], h, |i, j, _| {
        let bore = (6..10).contains(&i) && (8..12).contains(&j);
        let opening = (18..28).contains(&i) && (6..14).contains(&j);
        !bore && !opening
    });
    let mask = r#""mask": {"bed": false, "gap_below": 1.5}"#;
    let (out, rep) = run(&block, &params(PATTERNS[5].1, mask));
    let strictly = |x: f32, lo: f32, hi: f32| x > lo + 1e-4 && x < hi - 1e-4;
    let (mut bore_walls, mut opening_walls, mut moved_opening) = (0, 0, 0);
    for (a, b) in block.positions.iter().zip(&out.positions) {
        let inner_z = strictly(a.z, 0.0, 3.0);
        let on_bore_x = (a.x == 1.5 || a.x == 2.5) && strictly(a.y, 2.0, 3.0);
        let on_bore_y = (a.y == 2.0 || a.y == 3.0) && strictly(a.x, 1.5, 2.5);
        if inner_z && (on_bore_x || on_bore_y) {
            assert_eq!(a, b, "bore wall vertex moved");
            bore_walls += 1;
        }
        let on_open_x = (a.x == 4.5 || a.x == 7.0) && strictly(a.y, 1.5, 3.5);
        let on_open_y = (a.y == 1.5 || a.y == 3.5) && strictly(a.x, 4.5, 7.0);
        if inner_z && (on_open_x || on_open_y) {
            opening_walls += 1;
            moved_opening += (a != b) as usize;
        }
    }
    assert_eq!(
        bore_walls,
        4 * 3 * 11,
        "the bore's wall vertices off its rims and corners"
    );
    assert!(opening_walls > 100);
    // Noise is zero at isolated points only: nearly every wall vertex of the wide opening moves.
    assert!(
        moved_opening * 10 > opening_walls * 9,
        "{moved_opening} of {opening_walls}"
    );
    // The outside is textured as without the mask.
    let (plain, _) = run(&block, &params(PATTERNS[5].1, r#""mask": {"bed": false}"#));
    for ((a, b), c) in block
        .positions
        .iter()
        .zip(&out.positions)
        .zip(&plain.positions)
    {
        let outside = a.x == 0.0 || a.x == 8.0 || a.y == 0.0 || a.y == 5.0;
        if outside {
            assert_eq!(b, c, "outer vertex {a} differs from the unmasked run");
        }
    }
    assert!(rep.masked_vertices >= bore_walls);
}

/// `gap_below` keeps a bore's mouth at its drawn size too (audit25 F1): the directions of its
/// rim and of the top face around it, smoothed across the rim's edge, lean into the bore, and a
/// raised texture there overhung the opening (the pulley's 5 mm bore with dots: Ø 4.98 mm at
/// mid-height, Ø 4.32 at the top). A block with a 2 × 2 mm bore through it, scales 1 / 1 mm:
/// no vertex ends up inside the bore's footprint, at any height (42 did before, over 100
/// without the mask); the turn makes no crossing for the guard to resolve, and without the
/// guard the output passes `check` (the first version turned inward-going rims too, which then
/// slid down the wall into the masked rows: 163 crossing pairs; review of session 25).
#[test]
fn gap_below_keeps_a_bores_mouth_clear() {
    use solidtex_mesh::check::{CheckParams, check};
    let h = 0.25;
    // 6 × 6 × 3 mm block; a 2 × 2 mm bore at x, y 2–4, through z.
    let block = primitives::voxel_boundary([24, 24, 12], h, |i, j, _| {
        !((8..16).contains(&i) && (8..16).contains(&j))
    });
    let scales = r#"{"kind": "scales", "size": 1.0, "height": 1.0}"#;
    let inside =
        |p: &Vec3| p.x > 2.0 + 1e-4 && p.x < 4.0 - 1e-4 && p.y > 2.0 + 1e-4 && p.y < 4.0 - 1e-4;
    let mask = r#""mask": {"bed": false, "gap_below": 3}"#;
    let (out, rep) = run(&block, &params(scales, mask));
    assert!(
        rep.masked_vertices > 0 && rep.displaced_vertices > 1000,
        "{rep:?}"
    );
    let intruding: Vec<&Vec3> = out.positions.iter().filter(|p| inside(p)).collect();
    assert!(
        intruding.is_empty(),
        "{} vertices inside the bore, e.g. {:?}",
        intruding.len(),
        intruding.first()
    );
    assert_eq!(rep.guard.intersecting_pairs_before, 0, "{:?}", rep.guard);
    // The top face around the bore is still textured right up to it.
    let near_rim_moved = block
        .positions
        .iter()
        .zip(&out.positions)
        .filter(|(a, b)| a.z == 3.0 && (a.x - 3.0).abs().max((a.y - 3.0).abs()) < 1.5 && a != b)
        .count();
    assert!(
        near_rim_moved > 20,
        "{near_rim_moved} top vertices near the rim moved"
    );
    let (plain, _) = run(&block, &params(scales, r#""mask": {"bed": false}"#));
    assert!(plain.positions.iter().filter(|p| inside(p)).count() > 100);
    // Without the guard, every pattern that goes in or out stays print-ready.
    for (name, json) in [PATTERNS[0], PATTERNS[2], PATTERNS[5]] {
        let (out, _) = run(
            &block,
            &params(json, &format!(r#"{mask}, "guard": {{"enabled": false}}"#)),
        );
        let c = check(&out, &CheckParams::default());
        assert!(c.print_ready, "{name}: {c:?}");
    }
}

/// A counterbore's wider wall faces the same way as the masked bore below it: it keeps its own
/// displacement (the first version turned 122 of its 560 vertices by more than 60° and zeroed
/// 14, having normalised what was left of a direction parallel to the masked wall's normal;
/// review of session 25): with the guard off in both runs, at least 90 % of its vertices bit for
/// bit as without the mask, the others (near the counterbore's corners, where the nearest masked
/// vertex is a corner of the hole with a diagonal normal) by as much, within 15° of it.
#[test]
fn gap_below_leaves_a_counterbores_wide_wall_alone() {
    let h = 0.25;
    // 8 × 8 × 4 mm block: a 2 mm hole (x, y 3–5) through it, a 5 mm counterbore (x, y 1.5–6.5)
    // from z = 2 up.
    let block = primitives::voxel_boundary([32, 32, 16], h, |i, j, k| {
        let hole = (12..20).contains(&i) && (12..20).contains(&j);
        let counterbore = k >= 8 && (6..26).contains(&i) && (6..26).contains(&j);
        !hole && !counterbore
    });
    let scales = r#"{"kind": "scales", "size": 1.0, "height": 1.0}"#;
    // Directions alone: the guard off in both runs (it may lower weights differently).
    let off = r#""guard": {"enabled": false}"#;
    let (masked, rep) = run(
        &block,
        &params(
            scales,
            &format!(r#""mask": {{"bed": false, "gap_below": 3}}, {off}"#),
        ),
    );
    assert!(rep.masked_vertices > 0);
    let (plain, _) = run(
        &block,
        &params(scales, &format!(r#""mask": {{"bed": false}}, {off}"#)),
    );
    let (mut wide_wall, mut same) = (0, 0);
    for ((a, b), c) in block
        .positions
        .iter()
        .zip(&masked.positions)
        .zip(&plain.positions)
    {
        let on_x = (a.x == 1.5 || a.x == 6.5) && a.y > 1.5 && a.y < 6.5;
        let on_y = (a.y == 1.5 || a.y == 6.5) && a.x > 1.5 && a.x < 6.5;
        if (on_x || on_y) && a.z > 2.25 && a.z < 3.75 {
            let (u, w) = (*b - *a, *c - *a);
            assert!(
                u.dot(w) >= 15f32.to_radians().cos() * u.length() * w.length()
                    && (u.length() - w.length()).abs() <= 1e-4 * w.length() + 1e-6,
                "wide wall vertex {a}: moved by {u}, without the mask {w}"
            );
            wide_wall += 1;
            same += usize::from(b == c);
        }
    }
    assert!(
        wide_wall > 200 && same * 10 >= wide_wall * 9,
        "{same} of {wide_wall} unchanged"
    );
}

/// Each of `bad` as the mask's `field` fails validation with an error naming the field.
fn assert_mask_field_refused(field: &str, bad: &[&str]) {
    for bad in bad {
        let json = format!(
            r#"{{"pattern": {}, "mask": {{"{field}": {bad}}}}}"#,
            PATTERNS[0].1
        );
        let p: solidtex_texture::TextureParams = serde_json::from_str(&json).unwrap();
        let err = solidtex_mesh::params::Validate::validate(&p)
            .unwrap_err()
            .to_string();
        assert!(err.contains(field), "{bad}: {err}");
    }
}

#[test]
fn gap_below_must_be_positive() {
    assert_mask_field_refused("gap_below", &["0", "-1", "2000"]);
}

/// A 100 mm box whose bottom is 0.01° off level (a CAD export's rounding: it rises 0.017 mm
/// across the part).
fn tilted_box() -> solidtex_mesh::Mesh {
    let mut m = primitives::box_mesh(Vec3::new(0.0, 0.0, 0.0), Vec3::new(100.0, 100.0, 10.0), 20);
    let (s, c) = 0.01f64.to_radians().sin_cos();
    for p in &mut m.positions {
        let (y, z) = (p.y as f64, p.z as f64);
        *p = Vec3::new(p.x, (c * y - s * z) as f32, (s * y + c * z) as f32);
    }
    m
}

/// The bed tolerance keeps the whole of a slightly tilted bottom flat (the 1e-3 mm of before
/// kept only its lowest strip), and a tolerance below the tilt does not.
#[test]
fn a_bed_slightly_off_level_stays_flat() {
    let part = tilted_box();
    let bottom: Vec<bool> = {
        // The bottom face's vertices: those of the unrotated box at z = 0.
        let flat = primitives::box_mesh(Vec3::ZERO, Vec3::new(100.0, 100.0, 10.0), 20);
        flat.positions.iter().map(|p| p.z == 0.0).collect()
    };
    // `force`: the 5 mm faces are coarse for the noise; the mask does not care.
    let (out, rep) = run(&part, &params(PATTERNS[5].1, r#""force": true"#));
    assert_eq!(rep.bed_faces, 2 * 20 * 20);
    for ((a, b), &on_bed) in part.positions.iter().zip(&out.positions).zip(&bottom) {
        if on_bed {
            assert_eq!(a, b, "bed vertex moved");
        }
    }
    let (_, tight) = run(
        &part,
        &params(
            PATTERNS[5].1,
            r#""force": true, "mask": {"bed_tolerance": 0.001}"#,
        ),
    );
    assert!(tight.bed_faces < 2 * 20 * 2, "{}", tight.bed_faces);
}

#[test]
fn bed_tolerance_is_range_checked() {
    assert_mask_field_refused("bed_tolerance", &["-0.1", "1.5", "1e9"]);
}

/// The texture fades in above the bed (audit14 B12): on the side faces of a textured cube the
/// displacement is `smoothstep(height / F)·|f|` with `F` three mean edge lengths by default, so
/// it grows monotonically with height over the fade and the first row above the bed no longer
/// gets the full relief; the bed face stays exactly flat. Wood rings about the Z axis make `f`
/// the same all the way up each column of a side face; the guard is off, so the weights are
/// the mask's alone.
#[test]
fn the_texture_fades_in_above_the_bed() {
    let cube = primitives::box_mesh(Vec3::new(0.0, 0.0, 1.0), Vec3::new(5.0, 5.0, 6.0), 50);
    let wood = r#"{"kind": "wood", "width": 1.6, "depth": 0.3, "spacing": 2.0}"#;
    // The mean edge length, from every triangle: grid edges 0.1 and diagonals 0.1·√2.
    let (sum, n) = cube.triangles.iter().fold((0.0, 0), |(sum, n), t| {
        let [a, b, c] = t.map(|v| cube.positions[v as usize].as_dvec3());
        (sum + a.distance(b) + b.distance(c) + c.distance(a), n + 3)
    });
    let auto = 3.0 * sum / n as f64;
    assert!((auto - 0.1 * (2.0 + 2f64.sqrt())).abs() < 1e-6, "{auto}");
    for (mask, fade) in [("", auto), (r#", "mask": {"bed_falloff": 0.5}"#, 0.5)] {
        let p = params(wood, &format!(r#""guard": {{"enabled": false}}{mask}"#));
        let mut f = vec![0.0; cube.positions.len()];
        p.pattern.height_field().heights(&cube.positions, &mut f);
        let (out, rep) = run(&cube, &p);
        assert_eq!(rep.bed_faces, 2 * 50 * 50);
        assert!(rep.blended_vertices > 0, "{mask}");
        // Columns of side-face vertices (x, y) with f ≠ 0: (height, |displacement|).
        let mut columns = std::collections::BTreeMap::<(u32, u32), Vec<(f64, f64)>>::new();
        for ((a, b), &f) in cube.positions.iter().zip(&out.positions).zip(&f) {
            if a.z == 1.0 {
                assert_eq!(a, b, "{mask}: bed vertex moved");
            }
            let side = a.x == 0.0 || a.x == 5.0 || a.y == 0.0 || a.y == 5.0;
            if !side || f == 0.0 || a.z >= 5.0 {
                continue;
            }
            let h = (a.z - 1.0) as f64;
            let moved = (*b - *a).length() as f64;
            let t = (h / fade).min(1.0);
            let expected = t * t * (3.0 - 2.0 * t) * f.abs() as f64;
            assert!(
                (moved - expected).abs() < 2e-5,
                "{mask}: {a}: {moved} vs {expected}"
            );
            columns
                .entry((a.x.to_bits(), a.y.to_bits()))
                .or_default()
                .push((h, moved));
        }
        assert!(columns.len() > 50, "{mask}");
        for column in columns.values_mut() {
            column.sort_by(|a, b| a.0.total_cmp(&b.0));
            // Strictly growing over the fade, from below the full relief at the first row.
            let within: Vec<f64> = column.iter().filter(|c| c.0 <= fade).map(|c| c.1).collect();
            assert!(within.len() >= 3, "{mask}: {column:?}");
            assert!(within.windows(2).all(|w| w[0] < w[1]), "{mask}: {column:?}");
            let full = column.last().unwrap().1;
            assert!(column[1].1 < 0.3 * full, "{mask}: {column:?}");
        }
    }
}

#[test]
fn bed_falloff_is_range_checked() {
    assert_mask_field_refused("bed_falloff", &["-0.1", "101", "1e9"]);
}

/// The coverage counts the faces the stage masks; a part on its flat base covers its
/// footprint (no warning), a sphere or a part tilted by 10° has no bed face (a warning naming
/// the tolerance).
#[test]
fn bed_coverage_warns_when_the_bed_is_small_or_missing() {
    use solidtex_texture::masks::{MaskParams, bed_coverage};
    let mask = MaskParams::default();
    let part = tilted_box();
    let (_, rep) = run(&part, &params(PATTERNS[5].1, r#""force": true"#));
    let cov = bed_coverage(&part, &mask).unwrap();
    assert_eq!(cov.bed_faces, rep.bed_faces);
    // Bottom 100 × 100 mm (cos 0.01° ≈ 1); the footprint adds the side faces' slivers.
    assert!((cov.bed_area - 1e4).abs() < 0.1, "{cov:?}");
    assert!(cov.share() > 0.99 && cov.share() <= 1.0, "{cov:?}");
    assert_eq!(cov.warning(mask.bed_tolerance), None);

    let sphere = primitives::uv_sphere(Vec3::ZERO, 10.0, 48, 24);
    let cov = bed_coverage(&sphere, &mask).unwrap();
    // π r² within the polygon's shortfall.
    assert!(
        (cov.footprint - std::f64::consts::PI * 100.0).abs() < 5.0,
        "{cov:?}"
    );
    assert!(cov.bed_area < 0.05 * cov.footprint, "{cov:?}");
    let w = cov.warning(0.05).expect("a warning for a sphere");
    assert!(w.contains("bed_tolerance") && w.contains("0.050 mm"), "{w}");
    // A share under 1 % is given with two decimals, not as "0 %" beside a count of bed faces
    // (audit25 F7): a 10.2 mm block on a 0.6 × 0.6 mm foot, 0.35 % of its footprint.
    let footed = primitives::voxel_boundary([34, 34, 34], 0.3, |i, j, k| {
        k >= 1 || ((16..18).contains(&i) && (16..18).contains(&j))
    });
    let cov = bed_coverage(&footed, &mask).unwrap();
    assert!(cov.bed_faces > 0 && cov.share() < 0.01, "{cov:?}");
    let w = cov.warning(0.05).expect("a warning for a small foot");
    let share = format!("cover only {:.2} %", 100.0 * cov.bed_area / cov.footprint);
    assert!(w.contains(&share) && share.contains("0.35"), "{w}");

    let mut tipped = primitives::box_mesh(Vec3::ZERO, Vec3::splat(10.0), 4);
    let (s, c) = 10f32.to_radians().sin_cos();
    for p in &mut tipped.positions {
        *p = Vec3::new(p.x, c * p.y - s * p.z, s * p.y + c * p.z);
    }
    let cov = bed_coverage(&tipped, &mask).unwrap();
    assert_eq!(cov.bed_faces, 0);
    let w = cov.warning(0.05).unwrap();
    assert!(w.starts_with("bed mask: no bed face found"), "{w}");
    let off = MaskParams {
        bed: false,
        ..MaskParams::default()
    };
    assert_eq!(bed_coverage(&tipped, &off), None);
}

/// A region that holds no vertex is named (audit25 F7: a `z_range` above the part was silent),
/// with the part's box; one on the part, or an inverted mask, is not.
#[test]
fn an_empty_mask_region_is_named() {
    let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(4.0), 8);
    let warned = |mask: &str| {
        let (_, rep) = run(&cube, &params(PATTERNS[1].1, mask));
        rep.warnings
            .iter()
            .find(|w| w.contains("no vertex of the part"))
            .cloned()
    };
    let w = warned(r#""mask": {"z_range": [100, 200]}"#).expect("a warning");
    assert!(
        w.starts_with(
            "the mask's `z_range` contains no vertex of the part, so it keeps nothing flat"
        ) && w.contains("[0, 0, 0] to [4, 4, 4] mm"),
        "{w}"
    );
    let w = warned(
        r#""mask": {"z_range": [100, 200], "box": {"min": [9, 9, 9], "max": [10, 10, 10]}}"#,
    )
    .expect("a warning");
    assert!(
        w.starts_with("the mask's `box` and `z_range` contain no vertex"),
        "{w}"
    );
    assert_eq!(warned(r#""mask": {"z_range": [1, 2]}"#), None);
    assert_eq!(
        warned(r#""mask": {"z_range": [100, 200], "invert": true}"#),
        None
    );
}

use super::*;
use solidtex_mesh::Vec3;
use solidtex_mesh::primitives::{box_mesh, box_mesh_cells};

/// Knurl of pitch 2: smallest feature exactly 1 mm, relief = `max |f|` = the depth.
fn knurl(depth: f64) -> Pattern {
    serde_json::from_value(serde_json::json!({"kind": "knurl", "pitch": 2.0, "depth": depth}))
        .unwrap()
}

fn cube_part(lo: f64, side: f64) -> Part {
    Part::of_box([lo; 3], [lo + side; 3])
}

/// Just below and just above a limit (by more than an `f32` rounding: `max |f|` is one).
fn around(limit: f64) -> (f64, f64) {
    (limit * (1.0 - 1e-6), limit * (1.0 + 1e-6))
}

#[test]
fn edges_over_four_times_the_smallest_feature_are_refused_shorter_ones_warned() {
    let p = knurl(0.4);
    let (below, above) = around(MAX_EDGE_PER_FEATURE);
    let v = check(&p, EdgeLength::Planned(above), None);
    assert_eq!(v.refusals.len(), 1, "{v:?}");
    let Refusal::UnderSampled {
        pattern,
        smallest_feature,
        edge_length,
        relief,
    } = v.refusals[0].clone()
    else {
        panic!("{v:?}")
    };
    assert_eq!(
        (pattern, smallest_feature, edge_length, relief),
        ("knurl", 1.0, above, 0.4)
    );
    // The refusal is not also a warning.
    assert!(v.warnings.is_empty(), "{v:?}");
    let msg = v.refusals[0].to_string();
    for part in [
        "`knurl`",
        "smallest feature is 1.000 mm",
        "4.000 mm long",
        "0.250 mm",
    ] {
        assert!(msg.contains(part), "{part}: {msg}");
    }
    // A measured mean within the slack over the limit is a remesh targeted at it (the plan let
    // it through): warned, not refused; past the slack it is refused.
    let (_, slack_above) = around(MAX_EDGE_PER_FEATURE * MEASURED_EDGE_SLACK);
    let v = check(&p, EdgeLength::Measured(above), None);
    assert!(v.refusals.is_empty(), "{v:?}");
    assert_eq!(v.warnings.len(), 1, "{v:?}");
    let v = check(
        &p,
        EdgeLength::Measured(around(MAX_EDGE_PER_FEATURE * MEASURED_EDGE_SLACK).0),
        None,
    );
    assert!(v.refusals.is_empty(), "{v:?}");
    assert_eq!(
        check(&p, EdgeLength::Measured(slack_above), None)
            .refusals
            .len(),
        1
    );
    // Just under the limit: a warning only, with the quarter to remesh to.
    let v = check(&p, EdgeLength::Planned(below), None);
    assert!(v.refusals.is_empty(), "{v:?}");
    assert_eq!(v.warnings.len(), 1, "{v:?}");
    assert!(
        v.warnings[0].to_string().starts_with("mesh too coarse"),
        "{v:?}"
    );
    assert!(
        v.warnings[0].to_string().contains("remesh to 0.250 mm"),
        "{v:?}"
    );
    // Measured on the mesh (the stage): the mean edge is named as such.
    let v = check(&p, EdgeLength::Measured(below), None);
    assert!(
        v.warnings[0]
            .to_string()
            .contains("mean edge length 4.000 mm"),
        "{v:?}"
    );
    // The resolution rule itself: a quarter of the feature is fine, a hair more is warned.
    let (fine, coarse) = around(EDGE_PER_FEATURE);
    assert_eq!(
        check(&p, EdgeLength::Planned(fine), None),
        Verdict::default()
    );
    assert_eq!(
        check(&p, EdgeLength::Planned(coarse), None).warnings.len(),
        1
    );
    // A measured mean a few % over the rule is a remesher that met it (audit14 B14: 0.201 mm
    // after a 0.2 mm remesh); past the slack it is warned like a planned one.
    let slack = EDGE_PER_FEATURE * MEASURED_EDGE_SLACK;
    assert_eq!(
        check(&p, EdgeLength::Measured(coarse), None),
        Verdict::default()
    );
    assert_eq!(
        check(&p, EdgeLength::Measured(around(slack).0), None),
        Verdict::default()
    );
    assert_eq!(
        check(&p, EdgeLength::Measured(around(slack).1), None)
            .warnings
            .len(),
        1
    );
    // Unknown edge length (0): nothing to say.
    assert_eq!(
        check(&p, EdgeLength::Planned(0.0), None),
        Verdict::default()
    );
}

#[test]
fn a_relief_far_above_the_feature_width_is_refused_a_steep_one_warned() {
    let (below, above) = around(MAX_RELIEF_PER_FEATURE);
    let v = check(&knurl(above), EdgeLength::Planned(0.2), None);
    assert!(
        matches!(v.refusals[..], [Refusal::Steep { relief, smallest_feature: 1.0, .. }] if relief == above),
        "{v:?}"
    );
    assert!(v.warnings.is_empty(), "{v:?}");
    let v = check(&knurl(below), EdgeLength::Planned(0.2), None);
    assert!(v.refusals.is_empty(), "{v:?}");
    assert!(
        v.warnings.len() == 1 && v.warnings[0].to_string().contains("steep flanks"),
        "{v:?}"
    );
    let (gentle, steep) = around(WARN_RELIEF_PER_FEATURE);
    assert_eq!(
        check(&knurl(gentle), EdgeLength::Planned(0.2), None),
        Verdict::default()
    );
    assert_eq!(
        check(&knurl(steep), EdgeLength::Planned(0.2), None)
            .warnings
            .len(),
        1
    );
}

#[test]
fn the_audits_needles_are_refused_for_both_reasons() {
    // Dots 0.05 mm wide, 5 mm high at the FFF floor of 0.2 mm (audit11 G4).
    let dots: Pattern = serde_json::from_value(serde_json::json!(
        {"kind": "dots", "diameter": 0.05, "height": 5.0, "spacing": 0.0625}
    ))
    .unwrap();
    let v = check(&dots, EdgeLength::Planned(0.2), Some(&cube_part(0.0, 20.0)));
    assert!(
        matches!(
            v.refusals[..],
            [Refusal::UnderSampled { .. }, Refusal::Steep { .. }]
        ),
        "{v:?}"
    );
    let err = v.clone().resolve(false).unwrap_err();
    assert_eq!(err, v.refusals[0]);
    assert!(
        err.to_string().contains("16.00× that, more than 4×"),
        "{err}"
    );
    // Forced: both refusals become warnings, the other warnings stay.
    let w = v.resolve(true).unwrap();
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(
        w.iter()
            .all(|w| w.to_string().starts_with("textured anyway (`force`)")),
        "{w:?}"
    );
}

#[test]
fn reliefs_against_the_part_size() {
    // max |f| over the middle side: a quarter is warned, a half refused.
    let part = cube_part(0.0, 20.0);
    let (below, above) = around(MAX_RELIEF_PER_PART * 20.0);
    // A wide knurl (pitch 10: smallest feature 5 mm, two periods on the part) isolates the
    // part rule.
    let wide = |depth: f64| -> Pattern {
        serde_json::from_value(serde_json::json!({"kind": "knurl", "pitch": 10.0, "depth": depth}))
            .unwrap()
    };
    let v = check(&wide(above), EdgeLength::Planned(0.0), Some(&part));
    assert!(
        matches!(v.refusals[..], [Refusal::ReliefOverPart { middle_side, .. }] if middle_side == 20.0),
        "{v:?}"
    );
    let v = check(&wide(below), EdgeLength::Planned(0.0), Some(&part));
    assert!(v.refusals.is_empty(), "{v:?}");
    assert!(
        v.warnings.len() == 1 && v.warnings[0].to_string().contains("a quarter"),
        "{v:?}"
    );
    // A feature larger than the part (pitch 50: 25 mm) still gets the refusal, beside the
    // warning about units (audit20 F2: the warning used to replace it).
    let huge: Pattern =
        serde_json::from_value(serde_json::json!({"kind": "knurl", "pitch": 50.0, "depth": above}))
            .unwrap();
    let v = check(&huge, EdgeLength::Planned(0.0), Some(&part));
    assert!(
        matches!(v.refusals[..], [Refusal::ReliefOverPart { middle_side, .. }] if middle_side == 20.0),
        "{v:?}"
    );
    assert!(
        v.warnings
            .iter()
            .any(|w| w.to_string().contains("smaller than one texture feature")),
        "{v:?}"
    );
    let (small, large) = around(WARN_RELIEF_PER_PART * 20.0);
    assert!(
        check(&wide(small), EdgeLength::Planned(0.0), Some(&part))
            .warnings
            .is_empty()
    );
    assert_eq!(
        check(&wide(large), EdgeLength::Planned(0.0), Some(&part))
            .warnings
            .len(),
        1
    );
}

/// `mesh` turned by `x_deg` about x, then by `z_deg` about z (in `f64`, rounded to `f32`).
fn turned(mut mesh: solidtex_mesh::Mesh, x_deg: f64, z_deg: f64) -> solidtex_mesh::Mesh {
    let r = glam::DMat3::from_rotation_z(z_deg.to_radians())
        * glam::DMat3::from_rotation_x(x_deg.to_radians());
    mesh.transform_positions(|p| (r * p.as_dvec3()).as_vec3());
    mesh
}

/// audit21 F13: a 100 × 4 × 4 mm rod under a ±2.5 mm relief (scales 6 mm, 5 mm high) is
/// refused however it lies, with the same figure: upright, and turned 45° about z (box
/// 73 × 73 × 4 mm: accepted when the box was the measure) or by odd angles about two axes.
#[test]
fn a_rods_verdict_does_not_depend_on_how_it_lies() {
    let rod = || box_mesh(Vec3::ZERO, Vec3::new(100.0, 4.0, 4.0), 10);
    let scales = pattern(serde_json::json!({"kind": "scales", "size": 6, "height": 5}));
    for (x, z) in [(0.0, 0.0), (0.0, 45.0), (33.0, 17.0), (-71.3, 128.9)] {
        let part = Part::of_mesh(&turned(rod(), x, z)).unwrap();
        let v = check(&scales, EdgeLength::Planned(0.5), Some(&part));
        let [Refusal::ReliefOverPart { middle_side, .. }] = v.refusals[..] else {
            panic!("turned {x}/{z}°: {v:?}");
        };
        assert!((middle_side - 4.0).abs() < 1e-4, "turned {x}/{z}°: {v:?}");
        // Upright the box says the same; turned, the message names both.
        let text = v.refusals[0].problem();
        let both = text.contains("(4.000 mm, its size whichever way it lies; its bounding box");
        assert_eq!(both, x != 0.0 || z != 0.0, "{text}");
        assert!((part.largest_size() - 100.0).abs() < 1e-3, "{part:?}");
    }
}

/// The sizes: an axis-aligned box's are its box's sides to the bit (the figures and verdicts
/// of before); a cube keeps its side turned (its covariance has no axes of its own, where an
/// extent along principal axes would be anything up to the diagonal); a sphere of diameter `d`
/// is `sqrt(3/5)·d` in every direction; a flat open square falls back to its box.
#[test]
fn the_sizes_are_the_boxs_upright_and_the_same_turned() {
    let plate = box_mesh(Vec3::new(-3.0, 10.0, 5.0), Vec3::new(97.0, 60.0, 7.0), 7);
    let part = Part::of_mesh(&plate).unwrap();
    assert_eq!(part.sizes, [2.0, 50.0, 100.0]);
    assert_eq!(part, Part::of_box(part.min, part.max));
    let cube = || box_mesh(Vec3::ZERO, Vec3::splat(20.0), 11);
    for (x, z) in [(45.0, 45.0), (33.0, 17.0), (10.0, 80.0)] {
        let p = Part::of_mesh(&turned(cube(), x, z)).unwrap();
        assert!(p.sizes.iter().all(|s| (s - 20.0).abs() < 1e-4), "{p:?}");
        assert!(p.max[0] - p.min[0] > 24.0, "a turned box: {p:?}");
    }
    let sphere = solidtex_mesh::primitives::uv_sphere(Vec3::ZERO, 15.0, 96, 48);
    let p = Part::of_mesh(&sphere).unwrap();
    let expected = (0.6f64).sqrt() * 30.0;
    assert!(
        p.sizes.iter().all(|s| (s / expected - 1.0).abs() < 5e-3),
        "{p:?} vs {expected}"
    );
    let square = box_mesh(Vec3::ZERO, Vec3::new(10.0, 10.0, 0.0), 2);
    let p = Part::of_mesh(&square).unwrap();
    assert_eq!(p.sizes, Part::of_box(p.min, p.max).sizes);
}

/// Over `MAX_MOMENT_TRIANGLES` the moments come from a sample of the triangles: a rod of
/// 494 400 triangles turned 45° still reads 4 × 4 × 100 mm within 2 %, upright and turned alike.
#[test]
fn a_large_mesh_is_sized_from_a_sample() {
    let rod = || box_mesh_cells(Vec3::ZERO, Vec3::new(100.0, 4.0, 4.0), [1000, 60, 60]);
    assert!(rod().triangles.len() > 3 * super::MAX_MOMENT_TRIANGLES);
    for (x, z) in [(0.0, 0.0), (0.0, 45.0), (33.0, 17.0)] {
        let p = Part::of_mesh(&turned(rod(), x, z)).unwrap();
        let want = [4.0, 4.0, 100.0];
        assert!(
            p.sizes
                .iter()
                .zip(want)
                .all(|(s, w)| (s / w - 1.0).abs() < 0.02),
            "turned {x}/{z}: {p:?}"
        );
    }
}

#[test]
fn mistakes_of_scale_are_warned_about() {
    let p = knurl(0.5);
    let w = |part: Part| check(&p, EdgeLength::Planned(0.0), Some(&part)).warnings;
    // The 20 mm cube with 0.5 mm of relief and 1 mm features: nothing to say.
    assert!(w(cube_part(0.0, 20.0)).is_empty());
    // Exported in inches: 0.79 mm across, smaller than a 1 mm feature.
    let inches = w(cube_part(0.0, 0.787));
    assert!(
        inches.len() == 1 && inches[0].to_string().contains("inches"),
        "{inches:?}"
    );
    // A 110 mm vase exported in inches (4.3 mm) under 5 mm dots: over the 1 mm feature, but
    // under two periods (audit15 C9); 10 mm across (two periods) is a small part, not a slip.
    let dots =
        pattern(serde_json::json!({"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}));
    let dw =
        |side: f64| check(&dots, EdgeLength::Planned(0.0), Some(&cube_part(0.0, side))).warnings;
    let vase = dw(4.3);
    assert!(
        vase.len() == 1
            && vase[0]
                .to_string()
                .contains("under 2 periods of pattern `dots` (5.000 mm)")
            && vase[0].to_string().contains("109 mm"),
        "{vase:?}"
    );
    assert!(dw(10.0).is_empty(), "{:?}", dw(10.0));
    // A 100 × 100 × 2 mm coaster with 0.5 mm of relief is a normal part.
    let coaster = Part::of_box([0.0; 3], [100.0, 100.0, 2.0]);
    assert!(w(coaster).is_empty());
    // 90 m from the origin: f32 steps of about 0.01 mm.
    let far = w(cube_part(90_000.0, 20.0));
    assert!(
        far.len() == 1 && far[0].to_string().contains("place_on_bed"),
        "{far:?}"
    );
    // 1 m away is fine (steps of 0.06 µm).
    assert!(w(cube_part(1_000.0, 20.0)).is_empty());
}

#[test]
fn the_sampled_mean_edge_is_the_mean_on_uniform_meshes() {
    // Every triangle of a box grid has legs h, h and diagonal h·√2, so any sample's mean is
    // the mean; 172 800 triangles are sampled at stride 3.
    for n in [4, 120] {
        let m = box_mesh(Vec3::ZERO, Vec3::splat(12.0), n);
        let h = 12.0 / f64::from(n);
        let exact = h * (2.0 + 2f64.sqrt()) / 3.0;
        let e = sampled_mean_edge(&m);
        assert!((e - exact).abs() < 1e-5 * exact, "n {n}: {e} vs {exact}");
    }
    assert_eq!(sampled_mean_edge(&solidtex_mesh::Mesh::default()), 0.0);
}

fn pattern(json: serde_json::Value) -> Pattern {
    serde_json::from_value(json).unwrap()
}

/// `faces::low_relief_faces` with every vertex unmasked.
fn low_relief(mesh: &solidtex_mesh::Mesh, p: &Pattern) -> Vec<String> {
    faces::low_relief_faces(mesh, p, &|_| 1.0, None)
}

/// Dots 5 mm apart: sites on the planes x = 2.5·i, y = 4.33·j, z = 4.33·k.
#[test]
fn a_large_face_between_lattice_layers_is_named_one_on_a_layer_is_not() {
    let dots = pattern(serde_json::json!(
        {"kind": "dots", "diameter": 4.0, "height": 0.5, "spacing": 5.0}
    ));
    let layer = 0.75f32.sqrt() * 5.0;
    let side = Vec3::new(20.0, 4.0 * layer, 4.0 * layer);
    // Every face on a layer of sites: full dots everywhere (0.5 mm edges, so a vertex lies
    // within 0.36 mm of every site on a face).
    let on = box_mesh_cells(Vec3::ZERO, side, [40, 35, 35]);
    assert_eq!(low_relief(&on, &dots), Vec::<String>::new());
    // Half a layer up: the two z faces are 2.17 mm from the nearest sites, beyond the 2 mm dot
    // radius, and get nothing; the other faces still lie on layers.
    let lift = Vec3::new(0.0, 0.0, 0.5 * layer);
    let off = box_mesh_cells(lift, side + lift, [40, 35, 35]);
    let w = low_relief(&off, &dots);
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(
        w[0].starts_with("the flat face with normal (0.000, 0.000, -1.000) at offset -2.165 mm"),
        "{w:?}"
    );
    assert!(
        w[1].starts_with("the flat face with normal (0.000, 0.000, 1.000) at offset 19.486 mm"),
        "{w:?}"
    );
    assert!(
        w[1].contains("gets 0.000 mm of the 0.500 mm relief of `dots` (0 %)")
            && w[1].contains(r#"`"frame": {"origin": [0, 0, 19.486]}` puts a layer on it"#)
            && w[1].contains("2.500 mm apart along frame X, 4.330 mm along Y and Z"),
        "{w:?}"
    );
    // A masked face (the bed) is not named.
    let bottom = |v: usize| if off.positions[v].z < 3.0 { 0.0 } else { 1.0 };
    let w = faces::low_relief_faces(&off, &dots, &bottom, None);
    assert!(
        w.len() == 1 && w[0].contains("(0.000, 0.000, 1.000)"),
        "{w:?}"
    );
    // Knurl is 2-D in the face: the rule does not apply.
    assert!(low_relief(&off, &knurl(0.5)).is_empty());
}

/// The facets of a faceted round part are named three at a time, the largest first, and the
/// rest counted (audit26 F7: a Ø 60 mm cylinder of 24 facets gave 24 warnings).
#[test]
fn many_facets_are_summed_up() {
    let dots = pattern(serde_json::json!(
        {"kind": "dots", "diameter": 4.0, "height": 0.5, "spacing": 5.0}
    ));
    let cyl = solidtex_mesh::primitives::cylinder(30.0, 30.0, 24, 10);
    let w = low_relief(&cyl, &dots);
    assert_eq!(w.len(), faces::MAX_NAMED_FACES + 1, "{w:#?}");
    for named in &w[..faces::MAX_NAMED_FACES] {
        assert!(named.starts_with("the flat face with normal"), "{named}");
    }
    let last = w.last().unwrap();
    assert!(last.contains("more flat faces ("), "{last}");
    assert!(last.contains("facets of a curved surface"), "{last}");
    // The count is the rest of the faces the rule names: at least 4 (24 facets, most of them
    // off the layers), and the largest come first.
    let more: usize = last.split(' ').next().unwrap().parse().unwrap();
    assert!(more >= 4, "{last}");
    let share = |w: &str| -> f64 {
        let i = w.find(" % of the area)").unwrap();
        w[..i].rsplit('(').next().unwrap().parse().unwrap()
    };
    assert!(
        share(&w[0]) >= share(&w[1]) && share(&w[1]) >= share(&w[2]),
        "{w:#?}"
    );
}

/// A face under 5 % of the area but many sites wide is named too (audit25 F2: the Voron drive
/// frame's boss tops, 3.9 % of its area, got none of the relief without a warning). A tall
/// 15 × 17.3 × 100 mm box whose top (260 mm², 3.7 %, over `LARGE_FACE_LAYERS` = 8 squared
/// spacings of 25 mm²) lies half-way between two layers of dots 5 mm apart; 56 k triangles, so
/// the area bound is scaled to the sampled share as well.
#[test]
fn a_face_many_sites_wide_is_named_under_five_per_cent() {
    let dots = pattern(serde_json::json!(
        {"kind": "dots", "diameter": 4.0, "height": 0.5, "spacing": 5.0}
    ));
    let layer = 0.75f32.sqrt() * 5.0;
    let top = 24.0 * layer + 0.5 * layer;
    let tall = box_mesh_cells(
        Vec3::new(0.0, 0.0, top - 100.0),
        Vec3::new(15.0, 4.0 * layer, top),
        [30, 35, 200],
    );
    assert!(
        tall.triangles.len() > faces::MAX_SAMPLED,
        "the test should sample"
    );
    let w = low_relief(&tall, &dots);
    let named: Vec<_> = w
        .iter()
        .filter(|w| w.contains("(0.000, 0.000, 1.000)"))
        .collect();
    assert_eq!(named.len(), 1, "{w:?}");
    assert!(
        named[0].contains("(4 % of the area)") && named[0].contains("(0 %)"),
        "{named:?}"
    );
}

/// audit12 H9: the vase's flat top at z = 117 lies half-way between two layers of scales 3 mm
/// (layers 5.196 mm apart: 117 / 5.196 = 22.52) and gets about 0.33 of the 0.6 mm.
#[test]
fn scales_on_a_top_between_layers_are_named() {
    let scales = pattern(serde_json::json!({"kind": "scales", "size": 3.0, "height": 0.6}));
    let top = box_mesh_cells(
        Vec3::new(-20.0, -20.0, 97.0),
        Vec3::new(20.0, 20.0, 117.0),
        [100, 100, 50],
    );
    let w = low_relief(&top, &scales);
    let named: Vec<_> = w
        .iter()
        .filter(|w| w.contains("(0.000, 0.000, 1.000) at offset 117.000 mm"))
        .collect();
    assert_eq!(named.len(), 1, "{w:?}");
    assert!(
        named[0].contains("gets 0.328 mm of the 0.600 mm relief of `scales` (55 %)"),
        "{w:?}"
    );
    // The origin it suggests gives the face the full relief.
    let moved = pattern(
        serde_json::json!({"kind": "scales", "size": 3.0, "height": 0.6,
        "frame": {"origin": [0, 0, 117]}}),
    );
    let w = low_relief(&top, &moved);
    assert!(
        !w.iter().any(|w| w.contains("at offset 117.000 mm")),
        "{w:?}"
    );
}

/// pipelines/study_small_dots.json's frame on the 40 × 20 × 30 part: the two 40 × 30 faces get
/// 0.419 of the 0.5 mm (84 %), the others the full dots; nothing to say.
#[test]
fn the_study_dots_frame_leaves_no_face_under_the_limit() {
    let dots = pattern(serde_json::json!(
        {"kind": "dots", "diameter": 4.0, "height": 0.5, "spacing": 5.0,
         "frame": {"origin": [0, 2.165, -0.311]}}
    ));
    let part = box_mesh_cells(
        Vec3::new(-20.0, -10.0, 0.0),
        Vec3::new(20.0, 10.0, 30.0),
        [134, 67, 100],
    );
    assert_eq!(low_relief(&part, &dots), Vec::<String>::new());
    // The same part without the frame: its 40 × 30 faces get less.
    let world = pattern(serde_json::json!(
        {"kind": "dots", "diameter": 4.0, "height": 0.5, "spacing": 5.0}
    ));
    let w = low_relief(&part, &world);
    assert!(!w.is_empty(), "{w:?}");
}

/// A mesh over `faces::MAX_SAMPLED` triangles is judged from a sample of them: the vase's top
/// (above) tessellated 3× finer (720 000 triangles, about every 22nd looked at) is named with
/// the same share of the area and the same relief within 0.01 mm as from all its triangles.
#[test]
fn a_large_mesh_is_judged_from_a_sample_of_its_triangles() {
    let scales = pattern(serde_json::json!({"kind": "scales", "size": 3.0, "height": 0.6}));
    let fine = box_mesh_cells(
        Vec3::new(-20.0, -20.0, 97.0),
        Vec3::new(20.0, 20.0, 117.0),
        [300, 300, 150],
    );
    assert!(fine.triangles.len() > 20 * faces::MAX_SAMPLED);
    let relief = |max_sampled: usize| -> (String, f64) {
        let w = faces::low_relief_faces_sampled(&fine, &scales, &|_| 1.0, None, max_sampled);
        let named: Vec<_> = w
            .iter()
            .filter(|w| w.contains("(0.000, 0.000, 1.000) at offset 117.000 mm"))
            .collect();
        assert_eq!(named.len(), 1, "{w:?}");
        let share = named[0]
            .split(" mm (")
            .nth(1)
            .unwrap()
            .split(')')
            .next()
            .unwrap();
        let got = named[0]
            .split("gets ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap();
        (share.to_owned(), got.parse().unwrap())
    };
    let (share, got) = relief(usize::MAX);
    let (sampled_share, sampled_got) = relief(faces::MAX_SAMPLED);
    assert_eq!(share, sampled_share);
    assert!((got - sampled_got).abs() <= 0.01, "{got} {sampled_got}");
}

/// audit21 F2: the same part turned by odd angles and moved away from the origin, its texture
/// frame turned and moved with it (so the texture is the same in part coordinates), gets the
/// same two warnings, each for 17 % of the area, wherever it sits. Keys from the world origin
/// scattered a face's offsets over rounding steps away from it: 1 m away the face was warned
/// twice, as fragments of 7 % and less, and 10 m away not at all (every fragment under 5 %).
#[test]
fn a_turned_face_is_named_once_wherever_the_part_sits() {
    let layer = 0.75f32.sqrt() * 5.0;
    let side = Vec3::new(20.0, 4.0 * layer, 4.0 * layer);
    let lift = Vec3::new(0.0, 0.0, 0.5 * layer);
    let part = box_mesh_cells(lift, side + lift, [40, 35, 35]);
    let degrees = [17.0, 33.0, 0.0];
    let turn = glam::DMat3::from_rotation_x(17f64.to_radians())
        * glam::DMat3::from_rotation_y(33f64.to_radians());
    let mut counts = Vec::new();
    for at in [
        [0.0, 0.0, 0.0],
        [300.0, -200.0, 40.0],
        [1000.0, 0.0, 40.0],
        [1e4, 0.0, 40.0],
    ] {
        let t = glam::DVec3::from_array(at);
        let mut placed = part.clone();
        for p in &mut placed.positions {
            *p = (turn * p.as_dvec3() + t).as_vec3();
        }
        let dots = pattern(serde_json::json!(
            {"kind": "dots", "diameter": 4.0, "height": 0.5, "spacing": 5.0,
             "frame": {"origin": at, "rotation": degrees}}
        ));
        let w = low_relief(&placed, &dots);
        counts.push(w.len());
        assert_eq!(w.len(), 2, "at {at:?}: {w:?}");
        for w in &w {
            assert!(
                w.contains("mm (17 % of the area)") && w.contains("(0 %)"),
                "at {at:?}: {w}"
            );
        }
    }
    assert_eq!(counts, [2; 4]);
}

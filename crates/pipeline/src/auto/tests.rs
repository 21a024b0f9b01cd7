use serde_json::json;

use super::*;
use crate::{Pipeline, Plan};

fn fff() -> AutoParams {
    AutoParams::new(Process::Fff.profile())
}

#[test]
fn edge_length_is_a_quarter_of_the_smallest_feature() {
    // Scales of size 3: the smallest feature is the sphere radius, 3 mm → L = 0.22 · 3.
    let (doc, c) =
        texture_pipeline(&json!({"kind": "scales", "size": 3, "height": 0.6}), &fff()).unwrap();
    assert_eq!(c.smallest_feature, 3.0);
    assert_eq!(c.edge_length, 0.66);
    assert_eq!(
        doc["stages"][1],
        json!({"stage": "remesh", "edge_length": 0.66})
    );
    // 2 % of 0.6 mm = 0.012 mm, below half a 0.2 mm layer.
    assert_eq!(c.tolerance, 0.012);
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
}

#[test]
fn the_document_is_a_valid_pipeline_in_the_expected_order() {
    let (doc, _) = texture_pipeline(
        &json!({"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}),
        &fff(),
    )
    .unwrap();
    let names: Vec<&str> = doc["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["repair", "remesh", "texture", "decimate", "check"]);
    let plan = Plan::new(Pipeline::from_value(doc).unwrap()).unwrap();
    assert!(plan.warnings().is_empty());
}

#[test]
fn the_process_bounds_edge_length_and_tolerance() {
    // Knurl of pitch 0.4: smallest feature 0.2 → wanted L = 0.044, but FFF prints no finer than
    // half a 0.4 mm nozzle.
    let knurl = json!({"kind": "knurl", "pitch": 0.4, "depth": 0.1});
    let (_, c) = texture_pipeline(&knurl, &fff()).unwrap();
    assert_eq!(c.edge_length, 0.2);
    assert_eq!(c.warnings.len(), 3, "{:?}", c.warnings);
    assert!(c.warnings[0].contains("finer than 2 nozzle widths"));
    assert!(c.warnings[1].contains("less than one layer"));
    assert!(
        c.warnings[2].starts_with("mesh too coarse"),
        "{}",
        c.warnings[2]
    );
    // In the flags of `solidtex texture`, not the stage's "remesh to 0.050 mm or finer".
    assert!(
        c.warnings[2].ends_with(
            "; --edge-length 0.05 resolves it (slow, and the process may not print it), or a \
             --size 4.0× larger (with any length set by a pattern flag or -p scaled alike)"
        ),
        "{}",
        c.warnings[2]
    );
    // The same on PolyJet: fine enough, no warnings.
    let (_, c) = texture_pipeline(&knurl, &AutoParams::new(Process::Polyjet.profile())).unwrap();
    assert_eq!(c.edge_length, 0.044);
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
    // A 2 mm relief on PolyJet: 2 % would be 0.04 mm, capped at half a 0.016 mm layer.
    let deep = json!({"kind": "scales", "size": 3, "height": 2.0});
    let (_, c) = texture_pipeline(&deep, &AutoParams::new(Process::Polyjet.profile())).unwrap();
    assert_eq!(c.tolerance, 0.008);
    // Large features: L capped at 1 mm.
    let big = json!({"kind": "scales", "size": 5, "height": 1});
    assert_eq!(texture_pipeline(&big, &fff()).unwrap().1.edge_length, 1.0);
}

#[test]
fn explicit_choices_win_and_are_checked() {
    let p = AutoParams {
        edge_length: Some(0.3),
        tolerance: Some(0.02),
        repair: false,
        ..fff()
    };
    let (doc, c) =
        texture_pipeline(&json!({"kind": "scales", "size": 3, "height": 0.6}), &p).unwrap();
    assert_eq!((c.edge_length, c.tolerance), (0.3, 0.02));
    assert_eq!(doc["stages"][0]["stage"], "remesh");
    let bad = AutoParams {
        edge_length: Some(-1.0),
        ..fff()
    };
    let e = texture_pipeline(&json!({"kind": "scales", "size": 3, "height": 0.6}), &bad);
    assert_eq!(e.unwrap_err().path(), Some("edge_length"));
}

#[test]
fn pattern_errors_name_the_field() {
    let e = texture_pipeline(&json!({"kind": "scales", "size": 3}), &fff()).unwrap_err();
    assert!(e.to_string().contains("height"), "{e}");
    let e = texture_pipeline(
        &json!({"kind": "scales", "size": -3, "height": 0.6}),
        &fff(),
    )
    .unwrap_err();
    assert_eq!(e.path(), Some("pattern.size"), "{e}");
    // Type errors inside the tagged pattern name their field too, as `run` does (audit15 C10).
    let e = texture_pipeline(
        &json!({"kind": "cells", "cell_size": 4, "depth": 0.4, "seed": -1}),
        &fff(),
    )
    .unwrap_err();
    assert_eq!(e.path(), Some("pattern.seed"), "{e}");
    let e = texture_pipeline(
        &json!({"kind": "dots", "diameter": 2, "height": 0.4, "spacing": 3, "frame": {"origin": [0, 0]}}),
        &fff(),
    )
    .unwrap_err();
    assert_eq!(e.path(), Some("pattern.frame.origin"), "{e}");
    let e = texture_pipeline(&json!({"kind": "paisley"}), &fff()).unwrap_err();
    assert!(e.to_string().contains("paisley"), "{e}");
    let bad_process = AutoParams::new(ProcessProfile {
        layer_height: 0.0,
        ..Process::Fff.profile()
    });
    let e = texture_pipeline(
        &json!({"kind": "scales", "size": 3, "height": 0.6}),
        &bad_process,
    )
    .unwrap_err();
    assert_eq!(e.path(), Some("layer_height"));
}

#[test]
fn rounding_keeps_two_significant_digits() {
    assert_eq!(round_down_2(0.4375), 0.43);
    assert_eq!(round_down_2(0.012), 0.012);
    assert_eq!(round_down_2(0.25), 0.25);
    assert_eq!(round_down_2(1.0), 1.0);
    assert_eq!(round_down_2(0.0999999), 0.099);
    assert_eq!("fff".parse::<Process>().unwrap(), Process::Fff);
    assert!("laser".parse::<Process>().is_err());
}

#[test]
fn small_lengths_in_messages_keep_their_digits() {
    assert_eq!(mm(3.0), "3.000");
    assert_eq!(mm(0.0125), "0.013");
    assert_eq!(mm(0.0025), "0.00250");
    assert_eq!(mm(0.00055), "0.000550");
    assert_eq!(mm(0.0), "0.000");
    // Dots 0.01 mm wide on FFF (forced: the floor of 0.2 mm is 40× the feature): the floor
    // branch names the feature and the product apart, and the forced refusal the quarter to
    // remesh to, each with its own digits.
    let tiny = json!({"kind": "dots", "diameter": 0.01, "height": 0.005, "spacing": 0.02});
    let forced = AutoParams {
        force: true,
        ..fff()
    };
    let (doc, c) = texture_pipeline(&tiny, &forced).unwrap();
    assert_eq!(doc["stages"][2]["force"], true);
    let s = c.smallest_feature;
    assert!(s < 0.01, "{s}");
    assert!(
        c.edge_length_rule
            .contains(&format!("({} mm) = {} mm", mm(s), mm(0.22 * s))),
        "{}",
        c.edge_length_rule
    );
    let under = c
        .warnings
        .iter()
        .find(|w| w.starts_with("textured anyway"))
        .unwrap();
    assert!(
        under.contains(&format!("smallest feature is {} mm", mm(s))),
        "{under}"
    );
}

#[test]
fn a_pattern_the_planned_mesh_cannot_carry_is_refused_before_the_mesh_is_read() {
    // audit11 G4: dots 0.05 mm wide and 5 mm high on FFF, planned at the 0.2 mm floor.
    let needles = json!({"kind": "dots", "diameter": 0.05, "height": 5, "spacing": 0.0625});
    let e = texture_pipeline(&needles, &fff()).unwrap_err();
    assert_eq!(e.path(), Some("pattern"), "{e}");
    assert!(
        matches!(
            &e,
            PipelineError::Refused {
                refusal: scale::Refusal::UnderSampled { .. },
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("0.200 mm long"), "{e}");
    // audit11 G8: knurl of pitch 0.01, 10 mm deep.
    let knurl = json!({"kind": "knurl", "pitch": 0.01, "depth": 10});
    assert!(texture_pipeline(&knurl, &fff()).is_err());
    // Both sides of the limit at the floor: features of 0.05 mm are carried (warned), 0.0495 not.
    let knurl = |pitch: f64| json!({"kind": "knurl", "pitch": pitch, "depth": 0.1});
    let (_, c) = texture_pipeline(&knurl(0.1), &fff()).unwrap();
    assert_eq!(c.edge_length, 0.2);
    assert!(c.warnings.iter().any(|w| w.starts_with("mesh too coarse")));
    let e = texture_pipeline(&knurl(0.099), &fff()).unwrap_err();
    assert!(e.to_string().contains("(4.04× that, more than 4×)"), "{e}");
    // A finer given edge length carries it.
    let fine = AutoParams {
        edge_length: Some(0.05),
        ..fff()
    };
    assert!(texture_pipeline(&knurl(0.099), &fine).is_ok());
}

#[test]
fn a_given_tolerance_above_half_the_relief_is_warned() {
    let dots = json!({"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5});
    let mut params = fff();
    params.tolerance = Some(50.0);
    let (_, c) = texture_pipeline(&dots, &params).unwrap();
    assert_eq!(c.tolerance, 50.0);
    assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
    assert!(
        c.warnings[0].contains("tolerance 50 mm is more than half the 0.500 mm relief"),
        "{}",
        c.warnings[0]
    );
    // Half the relief is still accepted silently.
    params.tolerance = Some(0.25);
    let (_, c) = texture_pipeline(&dots, &params).unwrap();
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
}

/// `gap_below` becomes the texture stage's mask (which the stage parses and validates), and a
/// bad value is refused at its own name.
#[test]
fn gap_below_becomes_the_texture_stage_mask() {
    let dots = json!({"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5});
    let p = AutoParams {
        gap_below: Some(6.0),
        ..fff()
    };
    let (doc, _) = texture_pipeline(&dots, &p).unwrap();
    assert_eq!(doc["stages"][2]["stage"], "texture");
    assert_eq!(doc["stages"][2]["mask"], json!({"gap_below": 6.0}));
    let pipeline = crate::Pipeline::from_value(doc).unwrap();
    let crate::model::Stage::Texture(t) = &pipeline.stages[2] else {
        panic!("stage 2 is not the texture");
    };
    assert_eq!(t.mask.gap_below, Some(6.0));
    assert!(t.mask.bed, "the bed mask stays on");
    let (plain, _) = texture_pipeline(&dots, &fff()).unwrap();
    assert!(plain["stages"][2].get("mask").is_none());
    for bad in [0.0, -1.0, 2000.0, f64::NAN] {
        let p = AutoParams {
            gap_below: Some(bad),
            ..fff()
        };
        let e = texture_pipeline(&dots, &p).unwrap_err();
        assert_eq!(e.path(), Some("gap_below"), "{bad}: {e}");
    }
}

/// audit14 B15: the repair may move the surface by up to the texture's relief, never by less
/// than the stage's own default.
#[test]
fn the_repair_may_move_the_surface_by_the_relief() {
    let allowed = |pattern: serde_json::Value| {
        let (doc, _) = texture_pipeline(&pattern, &fff()).unwrap();
        assert_eq!(doc["stages"][0]["stage"], "repair");
        doc["stages"][0]["max_self_intersection_deviation"]
            .as_f64()
            .unwrap()
    };
    let dots = allowed(json!({"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}));
    assert_eq!(dots, 0.5);
    let knurl = allowed(json!({"kind": "knurl", "pitch": 2, "depth": 0.1}));
    assert_eq!(knurl, 0.2);
    // The floor is the repair stage's own default.
    let default = solidtex_repair::RepairParams::default().max_self_intersection_deviation;
    assert_eq!(default, REPAIR_DEVIATION as f32);
}

/// audit21 F7: a part 100 km out has coordinates 0.0078 mm apart; the automatic tolerance is
/// then at least ten times that (0.004 mm failed after every pass), and says why; a given one
/// is kept (the plan warns about it).
#[test]
fn the_automatic_tolerance_holds_at_the_parts_coordinates() {
    let dots = json!({"kind": "dots", "diameter": 1, "height": 0.2, "spacing": 1.5});
    let near = texture_pipeline(&dots, &fff()).unwrap().1;
    let spacing = crate::estimate::f32_spacing(100_000.0);
    assert_eq!(spacing, 2f64.powi(16 - 23));
    let far = AutoParams {
        coordinate_spacing: spacing,
        ..fff()
    };
    let (doc, c) = texture_pipeline(&dots, &far).unwrap();
    assert!(near.tolerance < 10.0 * spacing, "{}", near.tolerance);
    assert_eq!(c.tolerance, 0.079);
    assert!(
        c.tolerance_rule
            .contains("spacing of the part's coordinates (7.81e-3 mm"),
        "{}",
        c.tolerance_rule
    );
    let decimate = doc["stages"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["stage"] == "decimate");
    assert_eq!(decimate.unwrap()["tolerance"], 0.079);
    let given = AutoParams {
        tolerance: Some(0.004),
        ..far
    };
    assert_eq!(texture_pipeline(&dots, &given).unwrap().1.tolerance, 0.004);
}

/// The one warning of `c` about the decimate tolerance.
fn tolerance_warning(c: &AutoChoice) -> &str {
    let w: Vec<&String> = c
        .warnings
        .iter()
        .filter(|w| w.contains("tolerance"))
        .collect();
    assert_eq!(w.len(), 1, "{:?}", c.warnings);
    w[0]
}

/// A tolerance over half the relief is warned about with advice that fits how it came: a given
/// one can be left out; the automatic one, at its floor on a tiny relief, cannot (audit26 F5:
/// "leave out the tolerance for 0.001 mm" when none was given).
#[test]
fn a_tolerance_over_half_the_relief_gets_advice_that_fits_its_origin() {
    let tiny = json!({"kind": "dots", "diameter": 4, "height": 0.0015, "spacing": 5});
    let (_, c) = texture_pipeline(&tiny, &fff()).unwrap();
    assert_eq!(c.tolerance, 0.001);
    let w = tolerance_warning(&c);
    assert!(w.contains("under twice the smallest automatic"), "{}", w);
    assert!(!w.contains("leave out"), "{}", w);
    assert!(w.contains("a smaller --tolerance keeps it"), "{}", w);
    // Far from the origin the floor is the coordinates': no smaller tolerance holds there.
    let far = AutoParams {
        coordinate_spacing: 4e-4,
        ..fff()
    };
    let (_, c) = texture_pipeline(&tiny, &far).unwrap();
    assert_eq!(c.tolerance, 0.004);
    let w = tolerance_warning(&c);
    assert!(w.contains("the coordinates' floor there"), "{}", w);
    assert!(w.contains("nearer the origin"), "{}", w);
    assert!(!w.contains("a smaller --tolerance"), "{}", w);
    let given = AutoParams {
        tolerance: Some(0.4),
        ..fff()
    };
    let dots = json!({"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5});
    let (_, c) = texture_pipeline(&dots, &given).unwrap();
    let w = tolerance_warning(&c);
    assert!(w.contains("leave out the tolerance for 0.01 mm"), "{}", w);
}

//! Warnings reach the user before the work and the report at its top level.

use serde_json::Value;

use crate::support::*;

fn report_json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_report_lists_every_stage_warning_at_the_top() {
    // A texture on the unremeshed cube: the plan warns (no remesh before it; the mesh too
    // coarse for the pattern, from its estimate), and the stage measures the coarse mesh again:
    // that one is in its record but neither printed nor listed at the top a second time
    // (audit17 E10/E12: one problem, two warnings).
    let (out, _dir, _, report) = run_inline(
        r#"{"stages": [{"stage": "texture", "pattern": {"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}}]}"#,
        CUBE,
        &[],
    );
    out.assert_ok();
    assert_eq!(
        out.stderr.matches("mesh too coarse").count(),
        1,
        "{}",
        out.stderr
    );
    let r = report_json(&report);
    let top: Vec<&str> = r["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    assert!(
        top[0].starts_with("stages[0]: `texture` with no remesh"),
        "{top:?}"
    );
    let stage = r["stages"][0]["warnings"][0].as_str().unwrap();
    assert!(stage.starts_with("mesh too coarse"), "{stage}");
    let coarse: Vec<&&str> = top
        .iter()
        .filter(|w| w.contains("mesh too coarse"))
        .collect();
    assert_eq!(coarse.len(), 1, "{top:?}");
    assert!(
        coarse[0].starts_with("stages[0]: `texture`: mesh too coarse"),
        "{top:?}"
    );
    // Every line printed is in the report, and nothing else.
    let printed: Vec<&str> = out
        .stderr
        .lines()
        .filter_map(|l| l.strip_prefix("warning: "))
        .map(|l| l.split_once(": ").map_or(l, |(_, rest)| rest))
        .collect();
    assert_eq!(printed.len(), top.len(), "{printed:?} vs {top:?}");
}

#[test]
fn a_part_far_from_the_origin_is_warned_before_the_stage_that_suffers() {
    // 90 km out, f32 coordinates are 0.0078 mm apart: a 0.01 mm tolerance cannot be held.
    let far = r#"{"stages": [{"stage": "translate", "offset": [90000, 90000, 0]},
        {"stage": "decimate", "tolerance": 0.01}]}"#;
    let (out, _dir, _, _) = run_inline(far, "fixtures/cube20_12.stl", &["--dry-run"]);
    out.assert_ok();
    let line = out
        .stderr
        .lines()
        .find(|l| l.starts_with("warning") && l.contains("from the origin"))
        .unwrap_or_else(|| panic!("no warning:\n{}", out.stderr));
    assert!(line.contains("stages[1]: `decimate`"), "{line}");
    assert!(line.contains("tolerance (0.01 mm)"), "{line}");
    let (out, _dir, _, report) = run_inline(far, "fixtures/cube20_12.stl", &[]);
    out.assert_ok();
    let top = report_json(&report)["warnings"].to_string();
    assert!(top.contains("from the origin"), "{top}");
    // Placed on the bed first: nothing to say.
    let placed = r#"{"stages": [{"stage": "translate", "offset": [90000, 90000, 0]},
        {"stage": "place_on_bed"}, {"stage": "decimate", "tolerance": 0.01}]}"#;
    let (out, _dir, _, _) = run_inline(placed, "fixtures/cube20_12.stl", &["--dry-run"]);
    out.assert_ok();
    assert!(!out.stderr.contains("from the origin"), "{}", out.stderr);
}

#[test]
fn a_tolerance_above_half_the_relief_is_warned() {
    let out = solidtex(&[
        "texture",
        "fixtures/cube20_12.stl",
        "--pattern",
        "dots",
        "--tolerance",
        "50",
        "--print-pipeline",
    ]);
    out.assert_ok();
    assert!(
        out.stderr.lines().any(|l| l.starts_with("warning")
            && l.contains("tolerance 50 mm is more than half the 0.500 mm relief")),
        "{}",
        out.stderr
    );
}

#[test]
fn a_tilted_part_gets_one_bed_mask_warning() {
    // Tilted by 10°, the cube has no face flat on the bed: one condition, one warning printed
    // and listed, the texture library's coverage warning "no bed face found" (audit17 E12; the
    // library's shorter "no down-facing face at the lowest z" is not added, audit18 F5).
    let tilted = r#"{"stages": [{"stage": "rotate", "degrees": [10, 0, 0]},
        {"stage": "remesh", "edge_length": 0.25},
        {"stage": "texture", "pattern": {"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5}}]}"#;
    let (out, _dir, _, report) = run_inline(tilted, CUBE, &[]);
    out.assert_ok();
    let printed: Vec<&str> = out
        .stderr
        .lines()
        .filter(|l| l.starts_with("warning") && l.contains("bed"))
        .collect();
    assert_eq!(printed.len(), 1, "{}", out.stderr);
    assert!(
        printed[0].contains("bed mask: no bed face found"),
        "{printed:?}"
    );
    let r = report_json(&report);
    let top: Vec<&str> = r["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    let listed: Vec<&&str> = top.iter().filter(|w| w.contains("bed")).collect();
    assert_eq!(listed.len(), 1, "{top:?}");
    let all_printed = out
        .stderr
        .lines()
        .filter(|l| l.starts_with("warning"))
        .count();
    assert_eq!(all_printed, top.len(), "{}\n{top:?}", out.stderr);
}

/// audit26 F6: a pattern field that does nothing with the others (a dots `rim` without the flat
/// profile) gave a byte-identical file and no word. `solidtex texture` says so in its own terms
/// (no stage path) and lists it in the report.
#[test]
fn texture_names_a_pattern_field_without_effect() {
    let dir = tempdir();
    let (o, report) = (dir.path().join("o.stl"), dir.path().join("r.json"));
    let out = solidtex(&[
        "texture",
        CUBE,
        "-o",
        o.to_str().unwrap(),
        "--pattern",
        "dots",
        "-p",
        "rim=1",
        "--edge-length",
        "0.5",
        "--report",
        report.to_str().unwrap(),
    ]);
    out.assert_ok();
    assert!(
        out.stderr
            .contains("warning: pattern field `rim` is the rim width of the `flat` profile"),
        "{}",
        out.stderr
    );
    let r = report_json(&report);
    let listed = r["warnings"].as_array().unwrap().iter().any(|w| {
        w.as_str()
            .unwrap()
            .contains(".pattern.rim: `rim` is the rim width")
    });
    assert!(listed, "{r:#}");
}

//! Crossings the INPUT already had: a pipeline without `repair` is refused before any work,
//! naming a crossing pair and the fix (audit16 D6; until then its final check failed after every
//! stage ran, with a hint: audit12 H5, `remesh_0.1` on the teapot).

use crate::support::*;

#[test]
fn a_failed_check_after_remesh_names_the_inputs_own_crossings_and_repair() {
    let input = repo("fixtures/defects/bad_overlap.stl"); // two interpenetrating cubes, 54 pairs
    // Without a repair stage nothing can remove the crossings: refused before any stage
    // (audit16 D6), naming a crossing pair and the fix.
    let (out, _dir, written, _report) = run_inline(
        r#"{"stages": [{"stage": "remesh", "edge_length": 1.0}, {"stage": "check"}]}"#,
        input.to_str().unwrap(),
        &[],
    );
    out.assert_fails(
        2,
        &[
            "the input crosses itself (e.g. triangles",
            "\"repair\"",
            "nothing run",
        ],
    );
    assert!(!out.stderr.contains("stages[0] (remesh)"), "{}", out.stderr);
    assert!(!written.exists());
    // A repair stage told to keep them (it reports them): the stages run, and the check refuses.
    let (out, _dir, written, _report) = run_inline(
        r#"{"stages": [{"stage": "repair", "refuse_self_intersections": false}, {"stage": "remesh", "edge_length": 1.0}, {"stage": "check"}]}"#,
        input.to_str().unwrap(),
        &[],
    );
    out.assert_fails(1, &["stages[2] (check)", "self-intersecting"]);
    assert!(!written.exists());
}

/// audit17 E4: a placement after the last check rounds every vertex to f32; 99 km from the
/// origin a 0.15 mm sphere's vertices merge. The plan checks again after it, so the broken mesh
/// is refused (exit 1, nothing written) where it used to be written with exit 0.
#[test]
fn a_placement_after_the_last_check_is_checked_again() {
    let input = repo("fixtures/sphere_r15.stl");
    let (out, _dir, written, report) = run_inline(
        r#"{"stages": [{"stage": "scale", "factor": 0.005}, {"stage": "check"},
            {"stage": "translate", "offset": [99000, 0, 0]}]}"#,
        input.to_str().unwrap(),
        &[],
    );
    out.assert_fails(
        1,
        &[
            "stages[3] (check)",
            "degenerate triangles",
            "stages[1] (check) passed and only placement stages ran after it",
        ],
    );
    assert!(!written.exists());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(report["stages"][3]["stage"], "check");
    // The same placement near the origin stays print-ready: checked twice, written.
    let (out, _dir, written, _report) = run_inline(
        r#"{"stages": [{"stage": "scale", "factor": 0.005}, {"stage": "check"},
            {"stage": "translate", "offset": [10, 0, 0]}]}"#,
        input.to_str().unwrap(),
        &[],
    );
    out.assert_ok();
    assert!(written.exists());
}

/// audit17 E11: a check without the self-intersection test passed a self-crossing mesh with
/// `print_ready: true`, no warning, and the mesh was written. Now it says what it did not
/// test, and a full check runs before the write.
#[test]
fn a_check_without_the_intersection_test_does_not_certify_the_write() {
    let input = repo("fixtures/defects/bad_overlap.stl"); // two interpenetrating cubes, 54 pairs
    let (out, _dir, written, report) = run_inline(
        r#"{"stages": [{"stage": "check", "self_intersections": false}]}"#,
        input.to_str().unwrap(),
        &[],
    );
    out.assert_fails(
        1,
        &[
            "stages[0] (check): self-intersections not tested",
            "stages[1] (check)",
            "54 self-intersecting triangle pairs",
        ],
    );
    assert!(!written.exists());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(report["stages"][0]["self_intersections_tested"], false);
    assert!(
        report["warnings"][0]
            .as_str()
            .unwrap()
            .contains("self-intersections not tested"),
        "{report}"
    );
    // Opting out of the final check writes it, with a plan warning that says what is missing.
    let (out, _dir, written, _report) = run_inline(
        r#"{"final_check": false, "stages": [{"stage": "check", "self_intersections": false}]}"#,
        input.to_str().unwrap(),
        &[],
    );
    out.assert_ok();
    assert!(written.exists());
    assert!(
        out.stderr
            .contains("written without a self-intersection test"),
        "{}",
        out.stderr
    );
}

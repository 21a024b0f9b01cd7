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

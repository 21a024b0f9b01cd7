//! A final check that fails on defects the INPUT already had says so and names the fix, instead
//! of leaving the user to blame the last stage (audit12 H5: `remesh_0.1` on the teapot).

use crate::support::*;

#[test]
fn a_failed_check_after_remesh_names_the_inputs_own_crossings_and_repair() {
    let input = repo("fixtures/defects/bad_overlap.stl"); // two interpenetrating cubes, 54 pairs
    let (out, _dir, written, _report) = run_inline(
        r#"{"stages": [{"stage": "remesh", "edge_length": 1.0}, {"stage": "check"}]}"#,
        input.to_str().unwrap(),
        &[],
    );
    out.assert_fails(1, &["self-intersecting", "the input already", "repair"]);
    assert!(!written.exists());
}

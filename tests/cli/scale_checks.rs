//! The texture stage's scale checks refuse, before any work, a pattern the mesh cannot carry
//! or a relief out of proportion (audit11 G4, G8): exit 2, a message with the figures and what
//! to change, no output; `--force` / `"force": true` textures anyway with a warning.

use crate::support::*;

/// A pipeline texturing the unremeshed grid cube (edges about 2 mm) with `pattern`.
fn on_the_cube(pattern: &str, extra: &str) -> String {
    format!(r#"{{"stages": [{{"stage": "texture", "pattern": {pattern}{extra}}}]}}"#)
}

const FINE_DOTS: &str = r#"{"kind": "dots", "diameter": 0.5, "height": 0.3, "spacing": 0.7}"#;

#[test]
fn texture_refuses_a_pattern_far_finer_than_its_edge_length() {
    // audit11 G4: dots 0.05 mm wide and 5 mm high at the FFF floor of 0.2 mm edges.
    let dir = tempdir();
    let out = dir.path().join("o.stl");
    let report = dir.path().join("r.json");
    let r = solidtex(&[
        "texture",
        CUBE,
        "-o",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--pattern",
        "dots",
        "--size",
        "0.05",
        "--height",
        "5",
    ]);
    r.assert_fails(
        2,
        &[
            "refusing to texture fixtures/cube20_grid.stl",
            "pattern `dots`",
            "smallest feature is 0.013 mm",
            "edges are 0.200 mm long (16.00× that, more than 4×)",
            "--size",
            "--edge-length (0.00313 mm",
            "--force",
            "nothing written",
        ],
    );
    // Refused before the mesh is read: not even the choices were printed.
    assert!(!r.stderr.contains("remesh edge length"), "{}", r.stderr);
    assert_only(dir.path(), &[]);
    // --print-pipeline refuses it too; with --force the stage JSON carries the override.
    let r = solidtex(&[
        "texture",
        CUBE,
        "--pattern",
        "dots",
        "--size",
        "0.05",
        "--height",
        "5",
        "--print-pipeline",
    ]);
    r.assert_fails(2, &["cannot carry pattern `dots`"]);
    let r = solidtex(&[
        "texture",
        CUBE,
        "--pattern",
        "dots",
        "--size",
        "0.05",
        "--height",
        "5",
        "--print-pipeline",
        "--force",
    ]);
    r.assert_ok();
    assert_eq!(r.json()["stages"][2]["force"], true);
    assert!(
        r.stderr.contains("warning: textured anyway"),
        "{}",
        r.stderr
    );
}

#[test]
fn texture_refuses_a_relief_many_times_the_feature_width() {
    // 6 mm high dots 2 mm wide (0.6 typed as 6): 12× the 0.5 mm gap between them.
    let dir = tempdir();
    let out = dir.path().join("o.stl");
    let r = solidtex(&[
        "texture",
        CUBE,
        "-o",
        out.to_str().unwrap(),
        "--pattern",
        "dots",
        "--size",
        "2",
        "--height",
        "6",
    ]);
    r.assert_fails(
        2,
        &[
            "relief of 6.000 mm over features 0.500 mm wide (12×",
            "--height (at most 1.500 mm; up to 5.000 mm is textured with a warning)",
            "--force",
        ],
    );
    assert_only(dir.path(), &[]);
}

#[test]
fn run_refuses_before_any_stage_and_names_the_override() {
    // Edges of about 2 mm for 0.2 mm features: refused at the plan, dry run included.
    let json = on_the_cube(FINE_DOTS, "");
    for extra in [&[][..], &["--dry-run"][..]] {
        let (r, dir, _, _) = run_inline(&json, CUBE, extra);
        r.assert_fails(
            2,
            &[
                "stages[0] (texture): the mesh cannot carry pattern `dots`",
                "remesh to 0.050 mm or finer",
                "`--set stages[0].force=true`",
                "nothing run",
            ],
        );
        assert!(!r.stderr.contains("dry run:"), "{}", r.stderr);
        assert_only(dir.path(), &["p.json"]);
    }
    // Forced: it runs, the refusal is the stage's first warning, in the report too.
    let (r, _dir, out, report) = run_inline(&json, CUBE, &["--set", "stages[0].force=true"]);
    r.assert_ok();
    assert!(out.exists());
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    let first = rep["stages"][0]["warnings"][0].as_str().unwrap();
    assert!(
        first.starts_with("textured anyway (`force`): the mesh cannot carry"),
        "{first}"
    );
}

#[test]
fn run_warns_about_a_steep_relief_before_the_stages() {
    // Knurl of pitch 4 (2 mm features), 7 mm deep: 3.5× its features, and more than a quarter
    // of the 20 mm cube; warned before the run (the warnings come ahead of the stage lines).
    let knurl = r#"{"kind": "knurl", "pitch": 4, "depth": 7}"#;
    let (r, _dir, _, _) = run_inline(&on_the_cube(knurl, ""), CUBE, &["--dry-run"]);
    r.assert_ok();
    for what in [
        "steep flanks",
        "more than a quarter of the part's middle size",
    ] {
        assert!(
            r.stderr
                .lines()
                .any(|l| l.starts_with("warning: pipeline") && l.contains(what)),
            "{what}: {}",
            r.stderr
        );
    }
}

#[test]
fn without_a_remesh_the_dry_run_refuses_what_the_run_refuses() {
    // The fixture cylinder is a CAD mesh of slivers: mean edge 13.66 mm, while its area per
    // triangle is that of 4.76 mm equilateral triangles. Knurl of pitch 4 is refused above 8 mm
    // edges: the plan used to pass it on the 4.76 mm figure and the stage refused after repair.
    let json = |pitch: &str| {
        format!(
            r#"{{"stages": [{{"stage": "repair"}},
            {{"stage": "texture", "pattern": {{"kind": "knurl", "pitch": {pitch}, "depth": 0.5}}}},
            {{"stage": "check"}}]}}"#
        )
    };
    let refusal = "stages[1] (texture): the mesh cannot carry pattern `knurl`: its smallest \
                   feature is 2.000 mm but the mesh's edges are 13.663 mm long";
    for extra in [&["--dry-run"][..], &[][..]] {
        let (r, dir, _, _) = run_inline(&json("4"), "fixtures/cyl_r10_h30.stl", extra);
        r.assert_fails(2, &[refusal, "nothing run"]);
        assert_only(dir.path(), &["p.json"]);
    }
    // Pitch 7.5 (refused above 15 mm): the dry run and the run both pass.
    for extra in [&["--dry-run"][..], &[][..]] {
        let (r, _dir, _, _) = run_inline(&json("7.5"), "fixtures/cyl_r10_h30.stl", extra);
        r.assert_ok();
    }
}

/// The stage's own refusal (after the plan passed) names the override in the plan's words. A
/// remesh's overshoot no longer makes one (audit26 F1: the measured mean gets 5 % over the
/// limit); a repair that removes the triangles which made the input's mean edge short still
/// does: the 12-triangle cube plus 200 degenerate triangles with 0.1 mm edges, whose mean the
/// plan carries through the repair, then the cube's own 22.761 mm edges.
#[test]
fn the_stages_own_refusal_names_the_override_too() {
    // Remesh target 0.99 mm, knurl of pitch 0.5 (refused above 1 mm): the remeshed mean edge is
    // 1.023 mm, within the slack: warned, textured.
    let json = r#"{"stages": [{"stage": "remesh", "edge_length": 0.99},
        {"stage": "texture", "pattern": {"kind": "knurl", "pitch": 0.5, "depth": 0.1}}]}"#;
    let (r, _dir, out, _) = run_inline(json, CUBE, &[]);
    r.assert_ok();
    assert!(out.exists());
    assert!(r.stderr.contains("mesh too coarse"), "{}", r.stderr);
    // The degenerate triangles: a repeated corner and a 0.1 mm edge each, on the top face.
    let dir = tempdir();
    let input = dir.path().join("cube_degenerate.stl");
    let mut mesh = read_mesh(&repo("fixtures/cube20_12.stl"));
    for i in 0..200 {
        let x = (0.05 * i as f32) % 19.0 + 0.5;
        let a = mesh.positions.len() as u32;
        mesh.positions.push(solidtex_mesh::Vec3::new(x, 0.5, 20.0));
        mesh.positions
            .push(solidtex_mesh::Vec3::new(x + 0.1, 0.5, 20.0));
        mesh.triangles.push([a, a, a + 1]);
    }
    solidtex_stl::write_stl(&input, &mesh, solidtex_stl::StlFormat::Binary).unwrap();
    let json = r#"{"stages": [{"stage": "repair"},
        {"stage": "texture", "pattern": {"kind": "knurl", "pitch": 8, "depth": 0.1}}]}"#;
    let (r, dir, _, report) = run_inline(json, input.to_str().unwrap(), &[]);
    r.assert_fails(
        2,
        &[
            "stages[1] (texture): the mesh cannot carry pattern `knurl`",
            "edges are 22.761 mm long",
            "(`--set stages[1].force=true` forces it); nothing written to",
        ],
    );
    assert!(!r.stderr.contains("nothing run"), "{}", r.stderr);
    assert_only(dir.path(), &["p.json", "report.json"]);
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    let error = rep["error"].as_str().unwrap();
    assert!(error.contains("`--set stages[1].force=true`"), "{error}");
}

#[test]
fn texture_names_its_flags_in_the_coarse_mesh_warning() {
    // Cells of size 1 on FFF: the 0.2 mm nozzle floor is coarser than a quarter of the 0.2 mm
    // wall; the warning names --edge-length, not the stage's remesh.
    let r = solidtex(&[
        "texture",
        CUBE,
        "--print-pipeline",
        "--pattern",
        "cells",
        "--size",
        "1",
    ]);
    r.assert_ok();
    let text = &r.stderr;
    assert!(
        text.contains("mesh too coarse for the pattern: edge length 0.200 mm exceeds a quarter")
            && text.contains("--edge-length 0.05 resolves it"),
        "{text}"
    );
    assert!(!text.contains("remesh to"), "{text}");
}

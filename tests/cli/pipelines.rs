//! The shipped pipelines: valid against `solidtex schema` (checked with the `jsonschema` crate,
//! an implementation independent of our parser), embedded as presets, and running end to end.
//! Placement results are checked on the written STL, read back with the library.

use serde_json::{Value, json};

use crate::support::*;

fn schema_validator() -> jsonschema::Validator {
    let out = solidtex(&["schema"]);
    out.assert_ok();
    jsonschema::validator_for(&out.json()).expect("the schema is a valid JSON Schema")
}

fn shipped() -> Vec<(String, Value)> {
    files("pipelines", "json")
        .into_iter()
        .map(|p| {
            let name = p.file_stem().unwrap().to_str().unwrap().to_owned();
            let v = serde_json::from_str(&std::fs::read_to_string(&p).unwrap())
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (name, v)
        })
        .collect()
}

#[test]
fn every_shipped_pipeline_validates_against_the_schema() {
    let validator = schema_validator();
    let pipelines = shipped();
    assert!(pipelines.len() >= 2);
    for (name, v) in &pipelines {
        let errors: Vec<String> = validator
            .iter_errors(v)
            .map(|e| format!("{e} at {}", e.instance_path()))
            .collect();
        assert!(errors.is_empty(), "pipelines/{name}.json: {errors:?}");
        assert!(
            v["description"].is_string(),
            "pipelines/{name}.json has no description"
        );
    }
}

#[test]
fn the_schema_rejects_what_the_parser_rejects() {
    // So that "validates against the schema" means something.
    let validator = schema_validator();
    let bad = [
        json!({"stages": [{"stage": "paint"}]}),
        json!({"stages": [{"stage": "scale", "factr": 2}]}),
        json!({"stages": [{"stage": "translate"}]}),
        json!({"stages": [{"stage": "translate", "offset": [0, 0]}]}),
        json!({"stages": [{"stage": "rotate", "degrees": [0, 0, "9"]}]}),
        json!({"stages": [{"stage": "check"}], "extra": true}),
        json!({"stages": [{"stage": "scale", "factor": 2, "pivot": "middle"}]}),
    ];
    for v in bad {
        assert!(!validator.is_valid(&v), "schema accepts {v}");
        let (out, _dir, _, _) = run_inline(&v.to_string(), CUBE, &[]);
        assert_eq!(out.code, 2, "parser accepts {v}");
    }
    let good = json!({"$schema": "x", "stages": [{"stage": "scale", "longest_side": 10, "pivot": "center"},
        {"stage": "rotate", "degrees": [90, 0, 0]}, {"stage": "translate", "offset": [1, 2, 3]},
        {"stage": "place_on_bed", "center": false}, {"stage": "check", "self_intersections": false}]});
    assert!(validator.is_valid(&good));
}

/// Scale's "exactly one of `factor`, `size` and `longest_side`" is in the schema too (audit18):
/// on each document the schema and the parser give the same verdict (`null` is no target, as
/// serde reads it).
#[test]
fn the_schema_and_the_parser_agree_on_scales_one_target() {
    let validator = schema_validator();
    let cases = [
        (json!({}), false),
        (json!({"factor": 2}), true),
        (json!({"size": [10, 10, 10]}), true),
        (json!({"longest_side": 10, "pivot": "center"}), true),
        (json!({"factor": 2, "longest_side": 10}), false),
        (
            json!({"factor": 2, "size": [10, 10, 10], "longest_side": 10}),
            false,
        ),
        (json!({"factor": null, "longest_side": 10}), true),
        (json!({"factor": null}), false),
    ];
    for (params, valid) in cases {
        let mut stage = params.clone();
        stage["stage"] = json!("scale");
        let doc = json!({"stages": [stage]});
        assert_eq!(validator.is_valid(&doc), valid, "schema on {doc}");
        let (out, _dir, _, _) = run_inline(&doc.to_string(), CUBE, &["--dry-run"]);
        assert_eq!(
            out.code,
            if valid { 0 } else { 2 },
            "parser on {doc}: {}",
            out.stderr
        );
        if !valid {
            assert!(
                out.stderr
                    .contains("give exactly one of `factor`, `size` and `longest_side`"),
                "{}",
                out.stderr
            );
        }
    }
}

#[test]
fn presets_are_exactly_the_shipped_files() {
    let out = solidtex(&["presets"]);
    out.assert_ok();
    let listed: Vec<&str> = out
        .stdout
        .lines()
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    let names: Vec<String> = shipped().into_iter().map(|(n, _)| n).collect();
    assert_eq!(listed, names);
    for (name, v) in shipped() {
        let printed = solidtex(&["presets", &name]);
        printed.assert_ok();
        assert_eq!(
            printed.json(),
            v,
            "preset {name} differs from pipelines/{name}.json"
        );
    }
}

/// `--set` overrides that keep a shipped pipeline fast enough for a debug-build test: remesh
/// edge lengths become 1 mm (the study's 0.1 mm gives 554 k triangles on the cube).
fn test_overrides(pipeline: &Value) -> Vec<String> {
    let mut sets = Vec::new();
    for (i, stage) in pipeline["stages"].as_array().unwrap().iter().enumerate() {
        if stage.get("edge_length").is_some() {
            sets.extend(["--set".to_owned(), format!("stages[{i}].edge_length=1.0")]);
        }
    }
    sets
}

#[test]
fn every_shipped_pipeline_runs_end_to_end_on_the_cube() {
    let input = read_mesh(&repo(CUBE));
    for (name, pipeline) in shipped() {
        let dir = tempdir();
        let run = |pipeline_arg: &str, out: &std::path::Path, report: Option<&std::path::Path>| {
            let mut args: Vec<String> = ["run", pipeline_arg, CUBE, "-o", out.to_str().unwrap()]
                .map(str::to_owned)
                .to_vec();
            if let Some(r) = report {
                args.extend(["--report".to_owned(), r.display().to_string()]);
            }
            args.extend(test_overrides(&pipeline));
            solidtex(&args)
        };
        let out_path = dir.path().join("out.stl");
        let report = dir.path().join("r.json");
        let out = run(&name, &out_path, Some(&report));
        out.assert_ok();
        // Not a terminal: no progress output, only warnings (a 1 mm test mesh is coarse for a
        // texture, and the texture stage says so).
        assert!(
            out.stderr.lines().all(|l| l.starts_with("warning: ")),
            "{name}: not a terminal, so nothing but warnings: {}",
            out.stderr
        );
        let mesh = read_mesh(&out_path);
        let r: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        assert_eq!(r["output"]["triangles"], mesh.triangle_count());
        // Independent of the report: the written file is print-ready and, unless textured, holds
        // the cube's volume.
        let textured = pipeline["stages"]
            .as_array()
            .unwrap()
            .iter()
            .any(|s| s["stage"] == "texture");
        if !textured {
            assert!(
                (mesh.signed_volume() - input.signed_volume()).abs() < 0.5,
                "{name}: {}",
                mesh.signed_volume()
            );
        } else {
            // Raised dots add volume; dimples and veins are depressions and remove some.
            let pattern = pipeline["stages"]
                .as_array()
                .unwrap()
                .iter()
                .find(|s| s["stage"] == "texture")
                .map(|s| s["pattern"].clone())
                .unwrap();
            let raised = pattern["kind"] == "dots" && pattern["height"].as_f64().unwrap() > 0.0;
            let change = mesh.signed_volume() - input.signed_volume();
            assert!(
                if raised { change > 1.0 } else { change < -1.0 },
                "{name}: volume change {change} mm³ for pattern {pattern}"
            );
        }
        solidtex(&["check", out_path.to_str().unwrap()]).assert_ok();
        // The same pipeline given as a file path gives the same bytes (and runs are deterministic).
        let out2 = dir.path().join("out2.stl");
        run(
            repo(&format!("pipelines/{name}.json")).to_str().unwrap(),
            &out2,
            None,
        )
        .assert_ok();
        assert_eq!(
            std::fs::read(&out_path).unwrap(),
            std::fs::read(&out2).unwrap(),
            "{name}: not reproducible"
        );
    }
}

#[test]
fn check_only_writes_the_input_geometry_unchanged() {
    let dir = tempdir();
    let out_path = dir.path().join("copy.stl");
    solidtex(&["run", "check_only", CUBE, "-o", out_path.to_str().unwrap()]).assert_ok();
    assert_eq!(read_mesh(&out_path), read_mesh(&repo(CUBE)));
}

#[test]
fn place_on_bed_puts_the_lowest_point_at_zero_centred() {
    let (out, _dir, out_path, _) = run_inline(
        r#"{"stages": [{"stage": "translate", "offset": [13.5, -40.25, 7.75]}, {"stage": "place_on_bed"}]}"#,
        CUBE,
        &[],
    );
    out.assert_ok();
    let bb = read_mesh(&out_path).bounding_box();
    assert_eq!(bb.min.z, 0.0);
    assert_eq!(bb.max.z, 20.0);
    assert!(
        (bb.min.x + 10.0).abs() < 1e-5 && (bb.max.y - 10.0).abs() < 1e-5,
        "{bb:?}"
    );
}

#[test]
fn scale_rotate_translate_move_the_written_mesh_as_documented() {
    let (out, _dir, out_path, report) = run_inline(
        r#"{"stages": [{"stage": "scale", "factor": 1.5},
                       {"stage": "rotate", "degrees": [0, 0, 90]},
                       {"stage": "translate", "offset": [100, 0, -5]},
                       {"stage": "check"}]}"#,
        CUBE,
        &["--ascii"],
    );
    out.assert_ok();
    assert!(
        std::fs::read_to_string(&out_path)
            .unwrap()
            .starts_with("solid"),
        "--ascii"
    );
    let m = read_mesh(&out_path);
    // [0,30]³ turned +90° about z: x ∈ [-30, 0], y ∈ [0, 30]; then moved.
    let bb = m.bounding_box();
    let near = |a: f32, b: f32| (a - b).abs() < 1e-4;
    assert!(near(bb.min.x, 70.0) && near(bb.max.x, 100.0), "{bb:?}");
    assert!(near(bb.min.y, 0.0) && near(bb.max.y, 30.0), "{bb:?}");
    assert!(near(bb.min.z, -5.0) && near(bb.max.z, 25.0), "{bb:?}");
    assert!((m.signed_volume() - 8000.0 * 3.375).abs() < 1e-2);
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["stages"][0]["factors"], json!([1.5, 1.5, 1.5]));
    for s in r["stages"].as_array().unwrap() {
        for k in [
            "stage",
            "seconds",
            "triangles_in",
            "triangles_out",
            "status",
        ] {
            assert!(s.get(k).is_some(), "stage entry lacks {k}: {s}");
        }
    }
    for k in ["input", "stages", "output", "pipeline"] {
        assert!(r.get(k).is_some(), "report lacks {k}");
    }
}

#[test]
fn overrides_change_the_run() {
    let dir = tempdir();
    let out_path = dir.path().join("out.stl");
    solidtex(&[
        "run",
        "place_on_bed",
        CUBE,
        "-o",
        out_path.to_str().unwrap(),
        "--set",
        "stages[0].bed_center=[125, 105]",
    ])
    .assert_ok();
    let c = read_mesh(&out_path).bounding_box().center();
    assert!(
        (c.x - 125.0).abs() < 1e-4 && (c.y - 105.0).abs() < 1e-4,
        "{c:?}"
    );
}

/// audit18 F7: a report of a run with `--set` names the overrides, in order, and holds the
/// document that ran, which `solidtex run` repeats byte for byte.
#[test]
fn the_report_records_the_overrides_and_the_document_that_ran() {
    let dir = tempdir();
    let out = dir.path().join("out.stl");
    let report = dir.path().join("r.json");
    let sets = ["stages[0].bed_center=[125, 105]", "final_check=false"];
    solidtex(&[
        "run",
        "place_on_bed",
        CUBE,
        "-o",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--set",
        sets[0],
        "--set",
        sets[1],
    ])
    .assert_ok();
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(rep["pipeline"], "preset place_on_bed");
    assert_eq!(rep["overrides"], serde_json::json!(sets));
    let doc = &rep["effective_pipeline"];
    assert_eq!(
        doc["stages"][0]["bed_center"],
        serde_json::json!([125, 105])
    );
    assert_eq!(doc["final_check"], false);
    let saved = write(dir.path(), "ran.json", &doc.to_string());
    let again = dir.path().join("again.stl");
    solidtex(&[
        "run",
        saved.to_str().unwrap(),
        CUBE,
        "-o",
        again.to_str().unwrap(),
    ])
    .assert_ok();
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&again).unwrap());
}

#[test]
fn verbose_prints_one_line_per_stage_and_quiet_nothing() {
    let dir = tempdir();
    let out_path = dir.path().join("out.stl");
    let o = out_path.to_str().unwrap();
    let v = solidtex(&["run", "place_on_bed", CUBE, "-o", o, "-v"]);
    v.assert_ok();
    assert!(
        v.stderr
            .lines()
            .any(|l| l.starts_with("[1/2] place_on_bed")),
        "{}",
        v.stderr
    );
    assert!(
        v.stderr
            .lines()
            .any(|l| l.starts_with("[2/2] check") && l.contains("print_ready=true")),
        "{}",
        v.stderr
    );
    // A warning (texture-free pipelines have none, so use a geometry stage after the check).
    let (q, _d, _, _) = run_inline(
        r#"{"stages": [{"stage": "check"}, {"stage": "scale", "factor": 2}]}"#,
        CUBE,
        &["-q"],
    );
    q.assert_ok();
    assert_eq!(q.stderr, "");
}

#[test]
fn the_final_mesh_is_checked_before_it_is_written_unless_the_pipeline_opts_out() {
    // A translation leaves the cube with the missing face open: with no check stage in the
    // pipeline, the appended final check must still refuse to write it.
    let open = "fixtures/defects/bad_open.stl";
    let unchecked = r#"{"stages": [{"stage": "translate", "offset": [1, 0, 0]}]}"#;
    let (out, dir, path, report) = run_inline(unchecked, open, &[]);
    out.assert_fails(1, &["open edges"]);
    assert!(!path.exists(), "an open mesh was written");
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(json["stages"][1]["stage"], "check", "{json}");
    drop(dir);

    let opted_out = r#"{"final_check": false,
        "stages": [{"stage": "translate", "offset": [1, 0, 0]}]}"#;
    let (out, _dir, path, _) = run_inline(opted_out, open, &[]);
    out.assert_ok();
    let written = read_mesh(&path);
    let input = read_mesh(&repo(open));
    assert_eq!(written.triangles.len(), input.triangles.len());
    assert!((written.positions[0].x - input.positions[0].x - 1.0).abs() < 1e-6);
}

/// A pipeline without `repair` on an open input is refused before any stage when a check
/// would fail after the work (a remesh here), with the open edge count and the fix; without a
/// check it is warned about; pipelines of checks or placements still run to the check, which
/// reports the defect (exit 1); with a repair it runs.
#[test]
fn an_open_input_without_repair_is_refused_before_any_stage() {
    let open = "fixtures/defects/bad_open.stl";
    let (out, _dir, output, report) = run_inline(
        r#"{"stages": [{"stage": "remesh", "edge_length": 2}, {"stage": "check"}]}"#,
        open,
        &["-v"],
    );
    out.assert_fails(
        2,
        &[
            "4 open edges",
            "no `repair` stage",
            "add {\"stage\": \"repair\"}",
        ],
    );
    assert!(!out.stderr.contains("[1/"), "a stage ran:\n{}", out.stderr);
    assert!(!output.exists() && !report.exists());
    let (out, _dir, _, _) = run_inline(
        r#"{"final_check": false, "stages": [{"stage": "decimate", "tolerance": 0.01}]}"#,
        open,
        &["--dry-run"],
    );
    out.assert_ok();
    assert!(
        out.stderr.contains("will not be print-ready"),
        "{}",
        out.stderr
    );
    for json in [
        r#"{"stages": [{"stage": "check"}]}"#,
        r#"{"stages": [{"stage": "translate", "offset": [1, 0, 0]}]}"#,
    ] {
        let (out, _dir, _, _) = run_inline(json, open, &[]);
        assert_eq!(out.code, 1, "{json}: {}", out.stderr);
    }
    let (out, _dir, _, _) = run_inline(
        r#"{"stages": [{"stage": "repair"}, {"stage": "remesh", "edge_length": 2}, {"stage": "check"}]}"#,
        open,
        &[],
    );
    out.assert_ok();
}

/// The plan's figures from a decimate stage on are bounds (the decimation's output is estimated
/// as its input), printed with ≤ rather than ~ (audit25 F7: "~554 257" for a stage that kept
/// 17 566).
#[test]
fn the_plan_bounds_the_figures_from_a_decimation_on() {
    let dir = tempdir();
    let o = dir.path().join("o.stl");
    let out = solidtex(&[
        "run",
        "texture_dots",
        "fixtures/cube20_grid.stl",
        "-o",
        o.to_str().unwrap(),
        "--dry-run",
        "-v",
    ]);
    out.assert_ok();
    let plan: Vec<&str> = out
        .stderr
        .lines()
        .filter(|l| l.starts_with("plan ["))
        .collect();
    assert_eq!(plan.len(), 4, "{}", out.stderr);
    assert!(
        plan[1].contains("texture") && plan[1].contains(" ~554257 triangles"),
        "{plan:?}"
    );
    assert!(
        plan[2].contains("decimate") && plan[2].contains(" ≤554257 triangles"),
        "{plan:?}"
    );
    assert!(
        plan[3].contains("check") && plan[3].contains(" ≤554257 triangles"),
        "{plan:?}"
    );
}

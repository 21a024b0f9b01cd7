//! One test per error class: message, exit code 2 (1 for a failed check), and no output file.

use crate::support::*;

/// Runs pipeline text `json` on the cube; asserts exit 2, the fragments, and no output.
#[track_caller]
fn refused(json: &str, fragments: &[&str]) {
    let (out, dir, _, _) = run_inline(json, CUBE, &[]);
    out.assert_fails(2, fragments);
    assert_only(dir.path(), &["p.json"]);
}

#[test]
fn unreadable_pipeline_file() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let missing = dir.path().join("missing.json");
    let out = solidtex(&[
        "run",
        missing.to_str().unwrap(),
        CUBE,
        "-o",
        output.to_str().unwrap(),
    ]);
    out.assert_fails(
        2,
        &[
            "cannot read pipeline file",
            "missing.json",
            "no such file",
            "check_only",
        ],
    );
    // A directory, and a file that is not UTF-8 text.
    let out = solidtex(&[
        "run",
        dir.path().to_str().unwrap(),
        CUBE,
        "-o",
        output.to_str().unwrap(),
    ]);
    out.assert_fails(2, &["is a directory"]);
    let binary = dir.path().join("binary.json");
    std::fs::write(&binary, [0xff, 0xfe, 0x00, 0x7b]).unwrap();
    let out = solidtex(&[
        "run",
        binary.to_str().unwrap(),
        CUBE,
        "-o",
        output.to_str().unwrap(),
    ]);
    out.assert_fails(2, &["cannot read pipeline file", "binary.json", "UTF-8"]);
    assert_only(dir.path(), &["binary.json"]);
}

#[test]
fn syntax_error_has_line_and_column() {
    refused(
        "{\n  \"stages\": [\n    {\"stage\": \"check\"},,\n  ]\n}",
        &["p.json", "JSON syntax error at line 3, column 24"],
    );
    refused("", &["JSON syntax error at line 1, column 0", "EOF"]);
}

#[test]
fn unknown_stage_lists_the_known_ones() {
    refused(
        r#"{"stages": [{"stage": "check"}, {"stage": "paint"}]}"#,
        &[
            "stages[1].stage",
            "unknown stage `paint`",
            "known stages: check, scale, translate, rotate, place_on_bed",
        ],
    );
    refused(
        r#"{"stages": [{"stage": "chek"}]}"#,
        &["stages[0].stage", "did you mean `check`?"],
    );
}

#[test]
fn unknown_field_names_its_path() {
    refused(
        r#"{"stages": [{"stage": "check"}, {"stage": "scale", "factr": 2}]}"#,
        &[
            "stages[1].factr",
            "unknown field `factr`",
            "expected one of `factor`",
        ],
    );
    refused(
        r#"{"stages": [{"stage": "check"}], "extra": 1}"#,
        &["extra: unknown field `extra`"],
    );
}

#[test]
fn wrong_type_names_its_path() {
    refused(
        r#"{"stages": [{"stage": "translate", "offset": [0, 0, "1"]}]}"#,
        &[
            "stages[0].offset[2]",
            "invalid type: string \"1\", expected a number",
        ],
    );
    refused(
        r#"{"stages": [{"stage": "place_on_bed", "center": "yes"}]}"#,
        &[
            "stages[0].center",
            "invalid type: string \"yes\", expected a boolean",
        ],
    );
}

#[test]
fn out_of_range_value_gives_the_range() {
    refused(
        r#"{"stages": [{"stage": "rotate", "degrees": [0, 0, 720]}]}"#,
        &[
            "stages[0].degrees[2]",
            "must be between -360 and 360 degrees, got 720",
        ],
    );
    refused(
        r#"{"stages": [{"stage": "scale", "factor": 0}]}"#,
        &[
            "stages[0].factor",
            "must be greater than 0 and at most 1000",
        ],
    );
    refused(
        r#"{"stages": [{"stage": "scale", "factor": 2, "longest_side": 10}]}"#,
        &[
            "stages[0]",
            "exactly one of `factor`, `size` and `longest_side`",
        ],
    );
}

#[test]
fn missing_required_value_is_named() {
    refused(
        r#"{"stages": [{"stage": "translate"}]}"#,
        &["stages[0]", "missing field `offset`"],
    );
    refused(
        r#"{"stages": [{"factor": 2}]}"#,
        &["stages[0]", "missing field `stage`"],
    );
    refused(
        r#"{"description": "no stages"}"#,
        &["missing field `stages`"],
    );
    refused(
        r#"{"stages": []}"#,
        &["stages: a pipeline needs at least one stage"],
    );
}

#[test]
fn unknown_preset_lists_the_known_ones() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let out = solidtex(&[
        "run",
        "remesh_everything",
        CUBE,
        "-o",
        output.to_str().unwrap(),
    ]);
    out.assert_fails(
        2,
        &[
            "unknown preset `remesh_everything`",
            "check_only",
            "place_on_bed",
        ],
    );
    let out = solidtex(&["presets", "nope"]);
    out.assert_fails(2, &["unknown preset `nope`", "known presets: check_only"]);
    assert!(!out.stderr.contains("did you mean"), "{}", out.stderr);
    // A near miss gets the name it was probably meant to be.
    let out = solidtex(&["run", "texture_dot", CUBE, "-o", output.to_str().unwrap()]);
    out.assert_fails(
        2,
        &["unknown preset `texture_dot` (did you mean `texture_dots`?)"],
    );
    assert_only(dir.path(), &[]);
}

/// What each bad-input fixture's message must say, beyond naming the file.
fn expected_stl_problem(name: &str) -> &'static str {
    match name {
        "empty.stl" => "empty",
        "too_short.stl" => "shorter than the 84-byte binary STL header",
        "directory.stl" => "is a directory",
        "nan_coordinate.stl" => "is NaN at byte offset",
        "inf_coordinate.stl" => "is inf at byte offset",
        "ascii_inf_coordinate.stl" => "is inf at line",
        n if n.contains("count") || n == "trailing_garbage.stl" => "header claims",
        n if n.starts_with("ascii_") => ": line ",
        _ => "",
    }
}

#[test]
fn stl_reader_errors_for_every_bad_fixture() {
    let mut bad: Vec<_> = std::fs::read_dir(repo("fixtures/bad"))
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "stl"))
        .collect();
    bad.sort();
    assert!(bad.len() >= 10, "fixtures/bad has only {} cases", bad.len());
    for path in bad {
        let name = path.file_name().unwrap().to_str().unwrap().to_owned();
        let rel = format!("fixtures/bad/{name}");
        let problem = expected_stl_problem(&name);
        for cmd in ["info", "check"] {
            solidtex(&[cmd, &rel]).assert_fails(2, &["error: ", &rel, problem]);
        }
        let dir = tempdir();
        let output = dir.path().join("out.stl");
        let out = solidtex(&["run", "check_only", &rel, "-o", output.to_str().unwrap()]);
        out.assert_fails(2, &[&rel, problem]);
        assert_only(dir.path(), &[]);
    }
}

#[test]
fn output_over_the_input_is_refused() {
    let dir = tempdir();
    let input = dir.path().join("in.stl");
    std::fs::copy(repo(CUBE), &input).unwrap();
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let original = std::fs::read(&input).unwrap();
    let same = [
        input.display().to_string(),
        dir.path().join("sub/../in.stl").display().to_string(),
        dir.path().join("./in.stl").display().to_string(),
    ];
    for output in &same {
        let out = solidtex(&["run", "place_on_bed", input.to_str().unwrap(), "-o", output]);
        out.assert_fails(2, &["refusing to write the output over the input file"]);
    }
    #[cfg(unix)]
    {
        let link = dir.path().join("link.stl");
        std::os::unix::fs::symlink(&input, &link).unwrap();
        let out = solidtex(&[
            "run",
            "place_on_bed",
            link.to_str().unwrap(),
            "-o",
            input.to_str().unwrap(),
        ]);
        out.assert_fails(2, &["refusing to write the output over the input file"]);
        let hard = dir.path().join("hard.stl");
        std::fs::hard_link(&input, &hard).unwrap();
        let out = solidtex(&[
            "run",
            "place_on_bed",
            input.to_str().unwrap(),
            "-o",
            hard.to_str().unwrap(),
        ]);
        out.assert_fails(2, &["refusing to write the output over the input file"]);
        std::fs::remove_file(link).unwrap();
        std::fs::remove_file(hard).unwrap();
    }
    assert_eq!(std::fs::read(&input).unwrap(), original, "input changed");
    assert_only(dir.path(), &["in.stl", "sub"]);
}

/// `-` reads standard input: when that is the output file itself (`< in.stl`), the file is the
/// input and must not be replaced (audit16 D1).
#[cfg(target_os = "linux")]
#[test]
fn output_over_the_file_on_standard_input_is_refused() {
    let dir = tempdir();
    let input = dir.path().join("in.stl");
    std::fs::copy(repo(CUBE), &input).unwrap();
    let original = std::fs::read(&input).unwrap();
    let target = input.to_str().unwrap();
    for args in [
        vec!["run", "place_on_bed", "-", "-o", target],
        vec!["texture", "-", "-o", target, "--pattern", "dots"],
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_solidtex"))
            .args(&args)
            .stdin(std::fs::File::open(&input).unwrap())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains("over the input file")
                && stderr.contains("in.stl (read as standard input, `-`)"),
            "{args:?}: {stderr}"
        );
        assert_eq!(std::fs::read(&input).unwrap(), original, "input changed");
    }
    // Another output from the same redirected input is still written.
    let other = dir.path().join("out.stl");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_solidtex"))
        .args(["run", "place_on_bed", "-", "-o", other.to_str().unwrap()])
        .stdin(std::fs::File::open(&input).unwrap())
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn budget_is_enforced_with_the_estimate_and_the_flag() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let out = solidtex(&[
        "run",
        "place_on_bed",
        CUBE,
        "-o",
        output.to_str().unwrap(),
        "--max-triangles",
        "1000",
    ]);
    out.assert_fails(
        2,
        &[
            "stages[0] (place_on_bed)",
            "estimated 1452 triangles",
            "budget of 1000",
            "--max-triangles 1500",
        ],
    );
    assert_only(dir.path(), &[]);
    // Raising the limit as the message says makes the plan pass.
    solidtex(&[
        "run",
        "place_on_bed",
        CUBE,
        "-o",
        output.to_str().unwrap(),
        "--max-triangles",
        "1500",
    ])
    .assert_ok();
}

#[test]
fn bad_overrides_and_output_formats() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let o = output.to_str().unwrap();
    solidtex(&[
        "run",
        "place_on_bed",
        CUBE,
        "-o",
        o,
        "--set",
        "stages[5].center=false",
    ])
    .assert_fails(
        2,
        &[
            "override `stages[5].center=false`",
            "index 5 out of range: `stages` has 2 entries",
        ],
    );
    solidtex(&[
        "run",
        "place_on_bed",
        CUBE,
        "-o",
        o,
        "--set",
        "stages[0].center=maybe",
    ])
    .assert_fails(2, &["stages[0].center", "invalid type: string \"maybe\""]);
    solidtex(&[
        "run",
        "place_on_bed",
        CUBE,
        "-o",
        o,
        "--set",
        "stages[0].bed_center",
    ])
    .assert_fails(2, &["expected PATH=VALUE"]);
    let obj = dir.path().join("out.obj");
    solidtex(&["run", "place_on_bed", CUBE, "-o", obj.to_str().unwrap()])
        .assert_fails(2, &["unsupported output format `.obj`"]);
    assert_only(dir.path(), &[]);
}

#[test]
fn failed_check_exits_1_writes_no_output_but_the_report() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let report = dir.path().join("report.json");
    let out = solidtex(&[
        "run",
        "place_on_bed",
        "fixtures/defects/bad_open.stl",
        "-o",
        output.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    out.assert_fails(
        1,
        &[
            "stages[1] (check)",
            "not print-ready",
            "open edges",
            "nothing written",
        ],
    );
    assert_only(dir.path(), &["report.json"]);
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["output"], serde_json::Value::Null);
    assert_eq!(r["stages"][0]["status"], "ok");
    assert_eq!(r["stages"][1]["status"], "failed");
    assert_eq!(r["stages"][1]["watertight"], false);
    assert!(r["error"].as_str().unwrap().contains("not print-ready"));
}

#[test]
fn missing_input_mesh() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    solidtex(&[
        "run",
        "check_only",
        "fixtures/nope.stl",
        "-o",
        output.to_str().unwrap(),
    ])
    .assert_fails(2, &["fixtures/nope.stl: cannot read"]);
    assert_only(dir.path(), &[]);
}

#[test]
fn remesh_beyond_the_default_budget_is_refused_before_any_work() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    // 2 400 mm² at 0.01 mm: 4·2400/(√3·0.0001) = 55 425 626 triangles > 50 M (the f32 edge
    // length 0.01 is a hair below 0.01, hence a few more).
    let out = solidtex(&[
        "run",
        "remesh_0.1",
        CUBE,
        "-o",
        output.to_str().unwrap(),
        "--set",
        "stages[0].edge_length=0.01",
    ]);
    // About 8.2 GB at the remesh's peak (the planar path's figure: the cube is plane-faced):
    // a higher limit is advised only where it can run.
    let advice = if machine_bytes().is_some_and(|b| b < 8.3e9) {
        "more than this machine has"
    } else {
        "--max-triangles 56000000"
    };
    out.assert_fails(
        2,
        &[
            "stages[0] (remesh): estimated 554256",
            "budget of 50000000",
            advice,
        ],
    );
    assert_only(dir.path(), &[]);
}

#[test]
fn report_over_the_input_or_output_is_refused() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let o = output.to_str().unwrap();
    solidtex(&["run", "check_only", CUBE, "-o", o, "--report", CUBE])
        .assert_fails(2, &["would overwrite the input file"]);
    solidtex(&["run", "check_only", CUBE, "-o", o, "--report", o])
        .assert_fails(2, &["would overwrite the output file"]);
    assert_only(dir.path(), &[]);
}

/// Session 24's audit: `--report other.stl` replaced an unrelated STL with the JSON report.
#[test]
fn a_report_with_a_mesh_or_picture_extension_is_refused() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let o = output.to_str().unwrap();
    for name in ["other.stl", "other.3MF", "other.png"] {
        let report = dir.path().join(name);
        solidtex(&[
            "run",
            "check_only",
            CUBE,
            "-o",
            o,
            "--report",
            report.to_str().unwrap(),
        ])
        .assert_fails(2, &["is written as JSON", "--report FILE.json"]);
    }
    assert_only(dir.path(), &[]);
}

#[test]
fn no_output_overwrites_the_pipeline_file() {
    // audit18 F6: `--report p.json` replaced the pipeline with the report, exit 0.
    let dir = tempdir();
    let pipeline = dir.path().join("p.json");
    let text = r#"{"stages": [{"stage": "check"}]}"#;
    std::fs::write(&pipeline, text).unwrap();
    let (p, o) = (pipeline.to_str().unwrap(), dir.path().join("out.stl"));
    let o = o.to_str().unwrap();
    solidtex(&["run", p, CUBE, "-o", o, "--report", p])
        .assert_fails(2, &["the report", "would overwrite the pipeline file"]);
    // A pipeline file with a mesh's extension (any existing file is read as a pipeline).
    let odd = dir.path().join("p.stl");
    std::fs::write(&odd, text).unwrap();
    let odd_name = odd.to_str().unwrap();
    solidtex(&["run", odd_name, CUBE, "-o", odd_name])
        .assert_fails(2, &["refusing to write the output over the pipeline file"]);
    assert_eq!(std::fs::read_to_string(&pipeline).unwrap(), text);
    assert_eq!(std::fs::read_to_string(&odd).unwrap(), text);
    assert_only(dir.path(), &["p.json", "p.stl"]);
}

#[test]
fn errors_inside_a_texture_pattern_name_the_full_path() {
    // The pattern is an internally tagged enum (by `kind`), whose inner paths serde loses; the
    // parser recovers them.
    refused(
        r#"{"stages": [{"stage": "check"}, {"stage": "texture",
            "pattern": {"kind": "dots", "diameter": 4, "height": "tall", "spacing": 5}}]}"#,
        &["stages[1].pattern.height: invalid type: string \"tall\", expected a number"],
    );
    refused(
        r#"{"stages": [{"stage": "texture", "pattern": {"kind": "dots", "diameter": 4, "height": 0.5,
            "spacing": 5, "hieght": 1}}]}"#,
        &["stages[0].pattern.hieght: unknown field `hieght`"],
    );
    refused(
        r#"{"stages": [{"stage": "texture", "pattern": {"kind": "dotz"}}]}"#,
        &["stages[0].pattern.kind", "unknown variant `dotz`", "`dots`"],
    );
    // A field's own enum: the path goes down to the field (audit18: it stopped at `.pattern`).
    refused(
        r#"{"stages": [{"stage": "texture", "pattern": {"kind": "dots", "diameter": 4, "height": 0.5,
            "spacing": 5, "profile": "round"}}]}"#,
        &["stages[0].pattern.profile: unknown variant `round`, expected `cap` or `flat`"],
    );
}

#[test]
fn an_override_with_a_number_beyond_f64_is_named_a_number() {
    // audit18: `1e400` was taken as the string "1e400" and refused as "invalid type: string".
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let out = solidtex(&[
        "run",
        "texture_dots",
        CUBE,
        "-o",
        output.to_str().unwrap(),
        "--set",
        "stages[0].edge_length=1e400",
    ]);
    out.assert_fails(
        2,
        &[
            "override `stages[0].edge_length=1e400`",
            "the number in `1e400` is out of range",
        ],
    );
    assert!(!out.stderr.contains("string"), "{}", out.stderr);
    assert_only(dir.path(), &[]);
}

#[test]
fn a_missing_input_names_the_reason_once() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let out = solidtex(&["info", "fixtures/nope.stl"]);
    out.assert_fails(2, &["fixtures/nope.stl: cannot read", "No such file"]);
    assert_eq!(
        out.stderr.matches("No such file").count(),
        1,
        "{}",
        out.stderr
    );
    let out = solidtex(&[
        "run",
        "check_only",
        "fixtures/nope.stl",
        "-o",
        output.to_str().unwrap(),
    ]);
    assert_eq!(
        out.stderr.matches("No such file").count(),
        1,
        "{}",
        out.stderr
    );
    assert_only(dir.path(), &[]);
}

#[test]
fn an_output_directory_that_does_not_exist_is_refused_before_the_input_is_read() {
    let dir = tempdir();
    let missing = dir.path().join("no_such_dir");
    // The input is broken too: the error about the output proves it came first.
    for (flag, path) in [
        ("-o", missing.join("out.stl")),
        ("--report", missing.join("r.json")),
        ("--preview", missing.join("p.png")),
    ] {
        let output = dir.path().join("out.stl");
        let mut args = vec![
            "run".to_owned(),
            "check_only".to_owned(),
            "fixtures/bad/empty.stl".to_owned(),
            "-o".to_owned(),
            output.to_str().unwrap().to_owned(),
        ];
        if flag == "-o" {
            args[4] = path.to_str().unwrap().to_owned();
        } else {
            args.extend([flag.to_owned(), path.to_str().unwrap().to_owned()]);
        }
        let what = match flag {
            "-o" => "output",
            "--report" => "report",
            _ => "preview",
        };
        let out = solidtex(&args);
        out.assert_fails(
            2,
            &[
                &format!("cannot write the {what}"),
                &format!("the directory {} does not exist", missing.display()),
            ],
        );
        assert!(!out.stderr.contains("file is empty"), "{}", out.stderr);
        assert_only(dir.path(), &[]);
    }
    // A file where the directory should be.
    let file = write(dir.path(), "plain.txt", "x");
    let out = solidtex(&[
        "run",
        "check_only",
        CUBE,
        "-o",
        file.join("out.stl").to_str().unwrap(),
    ]);
    out.assert_fails(2, &["cannot write the output", "is not a directory"]);
    assert_only(dir.path(), &["plain.txt"]);
    // A directory given as the output (audit15 C3: it was told to add an extension).
    let sub = dir.path().join("results");
    std::fs::create_dir(&sub).unwrap();
    let out = solidtex(&["run", "check_only", CUBE, "-o", sub.to_str().unwrap()]);
    out.assert_fails(2, &["it is a directory; give a file name such as"]);
    assert!(std::fs::read_dir(&sub).unwrap().next().is_none());
}

#[test]
fn a_stage_limit_is_refused_before_any_work_and_by_a_dry_run() {
    // The remesh stage's own `max_triangles` is compared with the plan's estimate (about 5 500
    // triangles for the 20 mm cube at 1 mm), so `--dry-run` refuses what the run would.
    let json = r#"{"stages": [{"stage": "remesh", "edge_length": 1, "max_triangles": 100}]}"#;
    for extra in [&[][..], &["--dry-run"][..]] {
        let (out, dir, _, _) = run_inline(json, "fixtures/cube20_12.stl", extra);
        out.assert_fails(
            2,
            &["stages[0] (remesh)", "exceeds its own max_triangles of 100"],
        );
        assert_only(dir.path(), &["p.json"]);
    }
    // A limit of 1 000 000 admits it.
    let json = r#"{"stages": [{"stage": "remesh", "edge_length": 1, "max_triangles": 1000000}]}"#;
    let (out, _dir, _, _) = run_inline(json, "fixtures/cube20_12.stl", &["--dry-run"]);
    out.assert_ok();
    // 0 would refuse everything: rejected as a parameter.
    let json = r#"{"stages": [{"stage": "remesh", "edge_length": 1, "max_triangles": 0}]}"#;
    refused(json, &["stages[0].max_triangles", "at least 1"]);
}

#[test]
fn a_file_in_another_format_is_named_for_what_it_is() {
    let dir = tempdir();
    let zip = dir.path().join("real3mf.stl");
    std::fs::write(
        &zip,
        b"PK\x03\x04\x14\x00\x00\x00\x08\x00 not an STL at all, 3MF inside",
    )
    .unwrap();
    let obj = write(
        dir.path(),
        "tri.stl",
        "# exported\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    );
    let stl_as_3mf = dir.path().join("cube.3mf");
    std::fs::copy(repo("fixtures/ascii/cube20_12_ascii.stl"), &stl_as_3mf).unwrap();
    let binary_as_3mf = dir.path().join("binary.3mf");
    std::fs::copy(repo("fixtures/cube20_12.stl"), &binary_as_3mf).unwrap();
    for (path, says) in [
        (&zip, "looks like a ZIP package (a 3MF file?)"),
        (&obj, "looks like an OBJ file"),
        (&stl_as_3mf, "looks like an STL file"),
        (
            &binary_as_3mf,
            "looks like a binary STL file: give it the .stl extension",
        ),
    ] {
        solidtex(&["info", path.to_str().unwrap()]).assert_fails(2, &[says]);
    }
    // A broken STL stays a broken STL: no guess added.
    let out = solidtex(&["info", "fixtures/bad/count_too_large.stl"]);
    out.assert_fails(2, &["count_too_large.stl"]);
    assert!(!out.stderr.contains("looks like"), "{}", out.stderr);
}

#[test]
fn a_field_given_twice_is_refused_with_its_place() {
    // JSON keeps the last of repeated keys; solidtex refuses them instead of guessing.
    refused(
        r#"{"stages": [{"stage": "check"}], "stages": []}"#,
        &["stages: duplicate field `stages` (line 1, column 41)"],
    );
    refused(
        "{\"stages\": [{\"stage\": \"check\"},\n  {\"stage\": \"remesh\", \"edge_length\": 1, \"edge_length\": 2}]}",
        &["stages[1].edge_length: duplicate field `edge_length` in stage `remesh` (line 2, column"],
    );
    refused(
        r#"{"stages": [{"stage": "texture", "pattern": {"kind": "dots", "diameter": 4, "height": 0.5, "height": 5, "spacing": 5}}]}"#,
        &["stages[0].pattern.height: duplicate field `height` in stage `texture`"],
    );
    // In a `--set` value too (audit25 F4).
    let dir = tempdir();
    let o = dir.path().join("o.stl");
    let out = solidtex(&[
        "run",
        "texture_dots",
        "fixtures/cube20_grid.stl",
        "-o",
        o.to_str().unwrap(),
        "--set",
        r#"stages[1].pattern={"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5, "diameter": 3}"#,
        "--dry-run",
    ]);
    out.assert_fails(2, &["duplicate field `diameter` in the value (column"]);
}

/// A pipeline saved as UTF-16 (Windows "Unicode") is named as such: with its byte-order mark
/// it failed as "stream did not contain valid UTF-8", without one as a JSON syntax error at
/// line 1. A UTF-8 byte-order mark is accepted.
#[test]
fn a_utf16_pipeline_names_its_encoding() {
    let dir = tempdir();
    let json = r#"{"stages": [{"stage": "check"}]}"#;
    let le: Vec<u8> = json.encode_utf16().flat_map(u16::to_le_bytes).collect();
    let be: Vec<u8> = json.encode_utf16().flat_map(u16::to_be_bytes).collect();
    let cases: [(&str, Vec<u8>, &str); 4] = [
        (
            "le_bom.json",
            [&[0xFF, 0xFE][..], &le].concat(),
            "UTF-16 little-endian (byte-order mark FF FE)",
        ),
        (
            "be_bom.json",
            [&[0xFE, 0xFF][..], &be].concat(),
            "UTF-16 big-endian (byte-order mark FE FF)",
        ),
        ("le.json", le, "UTF-16 little-endian (no byte-order mark)"),
        (
            "latin1.json",
            b"{\"description\": \"caf\xE9\", \"stages\": [{\"stage\": \"check\"}]}".to_vec(),
            "not UTF-8 (invalid byte 0xE9 at offset 20)",
        ),
    ];
    let input = repo("fixtures/cube20_12.stl");
    for (name, bytes, expected) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let out_path = dir.path().join("out.stl");
        let out = solidtex(&[
            "run",
            p.to_str().unwrap(),
            input.to_str().unwrap(),
            "-o",
            out_path.to_str().unwrap(),
        ]);
        out.assert_fails(2, &[expected, "save the pipeline as UTF-8"]);
        assert!(!out.stderr.contains("syntax error"), "{}", out.stderr);
        assert!(!out_path.exists());
    }
    let p = dir.path().join("utf8_bom.json");
    std::fs::write(&p, [&[0xEF, 0xBB, 0xBF][..], json.as_bytes()].concat()).unwrap();
    let out_path = dir.path().join("out.stl");
    solidtex(&[
        "run",
        p.to_str().unwrap(),
        input.to_str().unwrap(),
        "-o",
        out_path.to_str().unwrap(),
    ])
    .assert_ok();
}

/// All the memory this machine has (RAM and swap), bytes; `None` off Linux.
fn machine_bytes() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kb = |key: &str| -> Option<f64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        line[key.len()..]
            .trim()
            .trim_end_matches("kB")
            .trim()
            .parse()
            .ok()
    };
    Some((kb("MemTotal:")? + kb("SwapTotal:").unwrap_or(0.0)) * 1024.0)
}

/// audit D5: over the budget AND over the machine's memory, "--max-triangles N if the machine
/// can take it" was advice that cannot work. The message says how much memory the plan needs
/// and how much the machine has, and only what can work. The 20 mm cube at 0.002 mm: 1.39 G
/// triangles, about 1.1 TB at the remesh's peak.
#[test]
fn over_budget_beyond_the_machines_memory_does_not_advise_a_higher_limit() {
    if machine_bytes().is_none_or(|b| b > 1.0e12) {
        return; // no /proc/meminfo, or a machine that could hold it
    }
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let out = solidtex(&[
        "run",
        "remesh_0.1",
        CUBE,
        "-o",
        output.to_str().unwrap(),
        "--set",
        "stages[0].edge_length=0.002",
    ]);
    out.assert_fails(
        2,
        &[
            "stages[0] (remesh): estimated 1385640",
            "budget of 50000000",
            "needs about 205",
            "GB of memory, more than this machine has (",
            "a higher --max-triangles cannot run it either",
            "coarser edge length or a larger pattern",
        ],
    );
    assert!(
        !out.stderr.contains("if the machine can take it"),
        "{}",
        out.stderr
    );
    let out = solidtex(&[
        "texture",
        CUBE,
        "-o",
        output.to_str().unwrap(),
        "--pattern",
        "dots",
        "--edge-length",
        "0.002",
        "--force",
    ]);
    out.assert_fails(
        2,
        &[
            "refusing to texture",
            "GB of memory, more than this machine has (",
            "larger pattern (--size) or a coarser --edge-length",
        ],
    );
    assert!(
        !out.stderr.contains("if the machine can take it"),
        "{}",
        out.stderr
    );
    assert_only(dir.path(), &[]);
}

/// A mesh given where the pipeline goes (the arguments swapped) is named as such, with the
/// usage, not only as a pipeline file that is not UTF-8 (audit25 F7).
#[test]
fn a_mesh_in_the_pipelines_place_is_named_with_the_usage() {
    let dir = tempdir();
    let o = dir.path().join("o.stl");
    let out = solidtex(&[
        "run",
        "fixtures/cube20_12.stl",
        "fixtures/cube20_12.stl",
        "-o",
        o.to_str().unwrap(),
    ]);
    out.assert_fails(
        2,
        &["it looks like a mesh: the usage is `solidtex run PIPELINE INPUT -o OUTPUT`"],
    );
    assert!(!o.exists());
}

/// An STL of nothing but degenerate triangles is refused by the repair stage as invalid input
/// (exit 2, the count named), not by the final check as an empty mesh (exit 1; audit25 F7).
#[test]
fn a_file_of_only_degenerate_triangles_is_invalid_input() {
    let dir = tempdir();
    let input = dir.path().join("degenerate.stl");
    let mesh = solidtex_mesh::Mesh::new(
        vec![
            solidtex_mesh::Vec3::ZERO,
            solidtex_mesh::Vec3::X,
            solidtex_mesh::Vec3::Y,
        ],
        vec![[0, 0, 1], [1, 2, 2]],
    );
    solidtex_stl::write_stl(&input, &mesh, solidtex_stl::StlFormat::Binary).unwrap();
    let o = dir.path().join("o.stl");
    let out = solidtex(&[
        "run",
        "repair",
        input.to_str().unwrap(),
        "-o",
        o.to_str().unwrap(),
    ]);
    out.assert_fails(2, &["all 2 triangles of the input are degenerate"]);
    assert!(!o.exists());
}

/// audit26 F3: `texture` without `--edge-length` ran its trial remeshes before the plan's
/// memory check, which `run` and `texture --edge-length` apply first: a 300 mm part grew to
/// 6.3 GB in its first trial before the refusal. A sphere scaled until the plan needs three
/// times the machine's memory (within the triangle budget given) is refused before any trial.
/// Run under a 4 GB address-space limit, so that a regression fails instead of filling the
/// machine.
#[test]
fn texture_refuses_a_plan_beyond_the_machine_before_its_trial_remeshes() {
    let Some(machine) = machine_bytes().filter(|&b| b < 5.0e11) else {
        return; // no /proc/meminfo, or a machine the plan's triangle cap would not exceed
    };
    let dir = tempdir();
    let input = dir.path().join("big_sphere.stl");
    // About 1.35e5·k² triangles at the automatic 0.22 mm and ~1.2 kB each at the remesh's peak.
    let k = (3.0 * machine / 1200.0 / 1.35e5).sqrt() as f32;
    let mut mesh = read_mesh(&repo("fixtures/sphere_r15.stl"));
    for p in &mut mesh.positions {
        *p *= k;
    }
    solidtex_stl::write_stl(&input, &mesh, solidtex_stl::StlFormat::Binary).unwrap();
    let o = dir.path().join("o.stl");
    let command = format!(
        "ulimit -v 4000000; exec '{}' texture '{}' -o '{}' --pattern dots --max-triangles 2000000000",
        env!("CARGO_BIN_EXE_solidtex"),
        input.display(),
        o.display()
    );
    let out = std::process::Command::new("sh")
        .args(["-c", &command])
        .output()
        .expect("run sh");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("GB of memory at its peak, more than this machine has"),
        "{stderr}"
    );
    assert!(!stderr.contains("trial remesh"), "{stderr}");
    assert!(!o.exists());
}

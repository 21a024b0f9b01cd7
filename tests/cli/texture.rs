//! `solidtex texture`: the choices it prints, the pipeline it prints (which `solidtex run`
//! accepts and which gives the same bytes), process warnings, the budget refusal, and errors.
//! Coarse patterns on the 12-triangle cube keep each run well under a second of work.

use serde_json::Value;
use solidtex_mesh::check::{CheckParams, check};

use crate::support::*;
use crate::threemf::{prusa_info, prusa_slicer};

const CUBE12: &str = "fixtures/cube20_12.stl";
/// Scales 5 mm, 0.8 mm high: remeshed at 1 mm (the automatic cap), a few thousand triangles.
const SCALES: [&str; 6] = ["--pattern", "scales", "--size", "5", "--height", "0.8"];

fn texture(extra: &[&str]) -> Output {
    let mut args = vec!["texture", CUBE12];
    args.extend_from_slice(extra);
    solidtex(&args)
}

#[test]
fn prints_its_choices_and_writes_a_print_ready_textured_mesh() {
    let dir = tempdir();
    let out = dir.path().join("t.stl");
    let report = dir.path().join("r.json");
    let mut args = vec![
        "-o",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ];
    args.extend(SCALES);
    let r = texture(&args);
    r.assert_ok();
    let rep: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(rep["choices"]["edge_length"], 1.0);
    assert_eq!(rep["choices"]["process"]["process"], "fff");
    assert_eq!(rep["stages"].as_array().unwrap().len(), 5);
    for fragment in [
        "pattern scales: smallest feature 5.000 mm, relief 0.800 mm",
        "process fff: layer 0.2 mm, nozzle width 0.4 mm",
        "remesh edge length 1 mm",
        "decimate tolerance 0.016 mm (2 % of the relief",
    ] {
        assert!(
            r.stderr.contains(fragment),
            "lacks {fragment:?}:\n{}",
            r.stderr
        );
    }
    // Checked independently of the binary's own check: print-ready, and textured: the scales
    // reach about h/2 = 0.4 mm beyond the cube's side walls, the bed face stays at z = 0.
    let mesh = read_mesh(&out);
    assert!(check(&mesh, &CheckParams::default()).print_ready);
    let bb = mesh.bounding_box();
    assert_eq!(bb.min.z, 0.0);
    assert!(bb.max.x > 20.2 && bb.max.x < 20.45, "{bb:?}");
}

#[test]
fn the_printed_pipeline_runs_in_solidtex_run_and_gives_the_same_bytes() {
    let dir = tempdir();
    let mut args = vec!["--print-pipeline"];
    args.extend(SCALES);
    let printed = texture(&args);
    printed.assert_ok();
    let doc: Value = printed.json();
    let names: Vec<&str> = doc["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["repair", "remesh", "texture", "decimate", "check"]);
    assert_eq!(doc["stages"][1]["edge_length"], 1.0);
    assert_eq!(doc["stages"][3]["tolerance"], 0.016);
    let pipeline = write(dir.path(), "p.json", &printed.stdout);
    let via_run = dir.path().join("run.stl");
    solidtex(&[
        "run",
        pipeline.to_str().unwrap(),
        CUBE12,
        "-o",
        via_run.to_str().unwrap(),
    ])
    .assert_ok();
    let direct = dir.path().join("direct.stl");
    let report = dir.path().join("r.json");
    let mut args = vec![
        "-o",
        direct.to_str().unwrap(),
        "-q",
        "--report",
        report.to_str().unwrap(),
    ];
    args.extend(SCALES);
    texture(&args).assert_ok();
    assert_eq!(
        std::fs::read(&via_run).unwrap(),
        std::fs::read(&direct).unwrap()
    );
    // The report holds the same pipeline (audit18 F7), so the run can be repeated from it.
    let rep: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(rep["effective_pipeline"], doc);
    assert_eq!(rep["overrides"], serde_json::json!([]));
}

#[test]
fn process_profiles_warn_about_what_they_cannot_print() {
    let knurl = [
        "--pattern",
        "knurl",
        "--size",
        "0.4",
        "--depth",
        "0.1",
        "--print-pipeline",
    ];
    let r = texture(&knurl);
    r.assert_ok();
    assert!(
        r.stderr.contains("finer than 2 nozzle widths"),
        "{}",
        r.stderr
    );
    assert!(
        r.stderr.contains("less than one layer (0.2 mm)"),
        "{}",
        r.stderr
    );
    let mut poly = knurl.to_vec();
    poly.extend(["--process", "polyjet"]);
    let r = texture(&poly);
    r.assert_ok();
    assert!(!r.stderr.contains("warning"), "{}", r.stderr);
    assert_eq!(r.json()["stages"][1]["edge_length"], 0.044);
    // Explicit settings override the profile and show in the choices.
    let mut own = knurl.to_vec();
    own.extend(["--layer-height", "0.05", "--nozzle", "0.1"]);
    let r = texture(&own);
    assert!(
        r.stderr.contains("layer 0.05 mm, nozzle width 0.1 mm"),
        "{}",
        r.stderr
    );
    assert!(!r.stderr.contains("less than one layer"), "{}", r.stderr);
}

#[test]
fn refuses_plans_over_the_triangle_budget_and_writes_nothing() {
    let dir = tempdir();
    let out = dir.path().join("t.3mf");
    let mut args = vec!["-o", out.to_str().unwrap(), "--max-triangles", "1000"];
    args.extend(SCALES);
    texture(&args).assert_fails(
        2,
        &[
            "refusing to texture",
            "remeshing at 1 mm",
            "--max-triangles 1000",
            "nothing written",
        ],
    );
    assert_only(dir.path(), &[]);
    // An input already over the limit: said in its own terms, with the one remedy that applies
    // (audit14 B13: "the repair stage would hold ... 0 MB ... use a larger pattern").
    let r = solidtex(&[
        "texture",
        "fixtures/cube20_grid.stl",
        "-o",
        out.to_str().unwrap(),
        "--pattern",
        "dots",
        "--max-triangles",
        "100",
    ]);
    r.assert_fails(
        2,
        &[
            "the input itself has about",
            "under 1 MB as binary STL",
            "use --max-triangles",
        ],
    );
    assert!(!r.stderr.contains("larger pattern"), "{}", r.stderr);
    assert_only(dir.path(), &[]);
}

#[test]
fn bad_arguments_name_the_problem_and_write_nothing() {
    let dir = tempdir();
    let out = dir.path().join("t.stl");
    let o = out.to_str().unwrap();
    let cases: [(&[&str], &str); 12] = [
        (
            &["-o", o, "--pattern", "paisley"],
            "unknown pattern `paisley`",
        ),
        (
            &["-o", o, "--pattern", "scales", "--process", "laser"],
            "unknown process `laser`",
        ),
        (
            &["-o", o, "--pattern-json", "{kind: scales"],
            "--pattern-json: JSON syntax error at line 1, column 2",
        ),
        // Repeated keys and fields, as in pipeline files (audit25 F4: the last was kept).
        (
            &[
                "-o",
                o,
                "--pattern-json",
                r#"{"kind": "dots", "diameter": 4, "height": 0.5, "spacing": 5, "diameter": 3}"#,
            ],
            "--pattern-json: diameter: duplicate field `diameter`",
        ),
        (
            &[
                "-o",
                o,
                "--pattern",
                "noise",
                "-p",
                "seed=1",
                "-p",
                "seed=2",
            ],
            "-p seed=… is given twice",
        ),
        (
            &[
                "-o",
                o,
                "--pattern-json",
                r#"{"kind": "scales", "size": 3}"#,
            ],
            "height",
        ),
        (
            &["-o", o, "--pattern", "scales", "--size", "-1"],
            "--size must be a positive",
        ),
        (
            &["-o", o, "--pattern", "scales", "--spacing", "4"],
            "--spacing does not apply",
        ),
        (
            &["-o", o, "--pattern", "scales", "-p", "colour=3"],
            "colour",
        ),
        (
            &["-o", o, "--pattern", "dots", "-p", "spacing=1"],
            "pattern.spacing",
        ),
        (
            &["-o", o, "--pattern", "scales", "--layer-height", "0"],
            "--layer-height must be",
        ),
        (
            &["-o", CUBE12, "--pattern", "scales"],
            "over the input file",
        ),
    ];
    for (args, message) in cases {
        texture(args).assert_fails(2, &[message]);
    }
    // Usage errors (clap): no pattern at all, or both forms.
    assert_eq!(texture(&["-o", o]).code, 2);
    assert_eq!(
        texture(&["-o", o, "--pattern", "dots", "--pattern-json", "{}"]).code,
        2
    );
    assert_only(dir.path(), &[]);
}

#[test]
#[ignore = "needs prusa-slicer on the PATH (apt-get install prusa-slicer): cargo test -- --ignored"]
fn the_textured_3mf_opens_in_prusa_slicer() {
    let slicer = prusa_slicer();
    let dir = tempdir();
    let out = dir.path().join("t.3mf");
    let mut args = vec!["-o", out.to_str().unwrap()];
    args.extend(SCALES);
    texture(&args).assert_ok();
    let info = prusa_info(&slicer, &out);
    let mesh = solidtex_3mf::read_3mf(&out).unwrap();
    assert_eq!(
        info["number_of_facets"],
        mesh.triangle_count().to_string(),
        "{info:?}"
    );
    assert_eq!(info["manifold"], "yes", "{info:?}");
    let volume: f64 = info["volume"].parse().unwrap();
    assert!((volume - mesh.signed_volume()).abs() < 0.5, "{info:?}");
}

#[test]
fn a_field_set_by_a_flag_and_by_p_is_refused() {
    // Which of the two would win is a guess: say so instead.
    for (flag, value, field) in [
        ("--size", "5", "diameter"),
        ("--height", "0.4", "height"),
        ("--spacing", "6", "spacing"),
    ] {
        let p = format!("{field}=3");
        let out = solidtex(&[
            "texture",
            "fixtures/cube20_12.stl",
            "--pattern",
            "dots",
            flag,
            value,
            "-p",
            &p,
            "--print-pipeline",
        ]);
        out.assert_fails(2, &[&format!("-p {p} and {flag}"), &format!("`{field}`")]);
    }
    // Without the flag, -p sets it.
    let out = solidtex(&[
        "texture",
        "fixtures/cube20_12.stl",
        "--pattern",
        "dots",
        "-p",
        "diameter=3",
        "--print-pipeline",
    ]);
    out.assert_ok();
    assert_eq!(out.json()["stages"][2]["pattern"]["diameter"], 3);
}

#[test]
fn a_part_smaller_than_one_feature_is_refused_with_the_likely_unit() {
    // The 20 mm cube exported in metres (0.02 mm) and in inches (0.787 mm), textured with 4 mm
    // dots: nothing could be textured.
    let dir = tempdir();
    for (factor, unit, hint) in [(0.001, "metres", "1000"), (1.0 / 25.4, "inches", "25.4")] {
        let small = dir.path().join(format!("small_{unit}.stl"));
        let scale = format!(r#"{{"stages": [{{"stage": "scale", "factor": {factor}}}]}}"#);
        let p = write(dir.path(), "scale.json", &scale);
        let s = small.to_str().unwrap();
        solidtex(&[
            "run",
            p.to_str().unwrap(),
            "fixtures/cube20_12.stl",
            "-o",
            s,
        ])
        .assert_ok();
        let output = dir.path().join("t.stl");
        let out = solidtex(&[
            "texture",
            s,
            "-o",
            output.to_str().unwrap(),
            "--pattern",
            "dots",
        ]);
        out.assert_fails(
            2,
            &[
                "smaller than one feature of the pattern",
                &format!("exported in {unit}?"),
                &format!("\"factor\": {hint}"),
            ],
        );
        assert!(!output.exists());
        // The printed pipeline is refused alike (audit20 F9: it printed, and `run` textured it).
        let printed = solidtex(&["texture", s, "--pattern", "dots", "--print-pipeline"]);
        printed.assert_fails(2, &["smaller than one feature of the pattern"]);
        assert!(!printed.stdout.contains("\"stages\""), "{}", printed.stdout);
    }
}

#[test]
fn no_repair_on_a_broken_input_is_refused_before_any_stage() {
    let dir = tempdir();
    let output = dir.path().join("t.stl");
    for (file, says) in [
        ("fixtures/defects/bad_inside_out.stl", "inside-out"),
        ("fixtures/defects/bad_open.stl", "open edges"),
        ("fixtures/defects/bad_overlap.stl", "it crosses itself"),
    ] {
        let out = solidtex(&[
            "texture",
            file,
            "-o",
            output.to_str().unwrap(),
            "--pattern",
            "dots",
            "--no-repair",
            "-v",
        ]);
        out.assert_fails(2, &[says, "drop --no-repair"]);
        assert!(!out.stderr.contains("[1/"), "a stage ran:\n{}", out.stderr);
        assert_only(dir.path(), &[]);
        let printed = solidtex(&[
            "texture",
            file,
            "--pattern",
            "dots",
            "--no-repair",
            "--print-pipeline",
        ]);
        printed.assert_fails(2, &[says, "drop --no-repair"]);
    }
    // A clean input goes through.
    let out = solidtex(&[
        "texture",
        "fixtures/cube20_12.stl",
        "-o",
        output.to_str().unwrap(),
        "--pattern",
        "dots",
        "--size",
        "8",
        "--no-repair",
        "-q",
    ]);
    out.assert_ok();
}

/// `--print-pipeline` with `-o` and `--report`: the pipeline on stdout, nothing written, and
/// a note that says so (audit19 F7: the files were silently not written).
#[test]
fn print_pipeline_says_that_it_writes_nothing() {
    let dir = tempdir();
    let (out, report) = (dir.path().join("t.stl"), dir.path().join("r.json"));
    let run = texture(&[
        "--pattern",
        "dots",
        "--print-pipeline",
        "-o",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    run.assert_ok();
    assert!(run.json()["stages"].is_array(), "{}", run.stdout);
    let said = format!(
        "--print-pipeline prints the pipeline only: nothing written to {} or {}",
        out.display(),
        report.display()
    );
    assert!(run.stderr.contains(&said), "{}", run.stderr);
    assert_only(dir.path(), &[]);
}

/// A stage's own refusal advises on its parameters ("raise the repair stage's limits"), which
/// the one-command path has no flags for: the message says how to reach them (audit19 F9).
#[test]
fn a_stage_refusal_says_how_to_reach_the_stages_parameters() {
    let dir = tempdir();
    // The 20 mm grid cube with a 10 x 10 mm window cut in its top face: a hole far over
    // repair's 5 mm default.
    let mut cube = read_mesh(std::path::Path::new("fixtures/cube20_grid.stl"));
    let positions = cube.positions.clone();
    cube.triangles.retain(|t| {
        let c = t.map(|v| positions[v as usize]);
        let m = (c[0] + c[1] + c[2]) / 3.0;
        !(m.z > 19.99 && m.x > 5.0 && m.x < 15.0 && m.y > 5.0 && m.y < 15.0)
    });
    let input = dir.path().join("open.stl");
    solidtex_stl::write_stl(&input, &cube, solidtex_stl::StlFormat::Binary).unwrap();
    let output = dir.path().join("t.stl");
    let out = solidtex(&[
        "texture",
        input.to_str().unwrap(),
        "-o",
        output.to_str().unwrap(),
        "--pattern",
        "dots",
    ]);
    out.assert_fails(
        2,
        &[
            "hole too large to fill",
            "has no flags for stages[0]'s own parameters: save the pipeline with \
             --print-pipeline, change them there and run it with `solidtex run`",
        ],
    );
    assert_only(dir.path(), &["open.stl"]);
    // `run` names the stage's parameters itself: no such advice there.
    let out = solidtex(&[
        "run",
        "repair",
        input.to_str().unwrap(),
        "-o",
        output.to_str().unwrap(),
    ]);
    out.assert_fails(2, &["hole too large to fill"]);
    assert!(!out.stderr.contains("--print-pipeline"), "{}", out.stderr);
}

/// `--keep-holes MM` becomes the texture stage's `mask.gap_below` (the bed mask stays on by
/// default), shows in `--help`, and a value out of range is refused naming the flag.
#[test]
fn keep_holes_sets_the_texture_masks_gap_below() {
    let mut args = vec!["--print-pipeline", "--keep-holes", "6"];
    args.extend(SCALES);
    let r = texture(&args);
    r.assert_ok();
    let doc = r.json();
    assert_eq!(doc["stages"][2]["stage"], "texture");
    assert_eq!(
        doc["stages"][2]["mask"],
        serde_json::json!({"gap_below": 6.0})
    );
    let mut plain = vec!["--print-pipeline"];
    plain.extend(SCALES);
    assert!(texture(&plain).json()["stages"][2].get("mask").is_none());
    for bad in ["0", "-2", "5000", "nan"] {
        let mut args = vec!["--print-pipeline", "--keep-holes", bad];
        args.extend(SCALES);
        texture(&args).assert_fails(2, &["--keep-holes must be in (0, 1000] mm"]);
    }
    let help = solidtex(&["texture", "--help"]);
    help.assert_ok();
    assert!(help.stdout.contains("--keep-holes <MM>"), "{}", help.stdout);
    assert!(help.stdout.contains("mask.gap_below"), "{}", help.stdout);
}

/// A 3 mm high wheel of radius 5 mm with 24 rounded teeth 0.6 mm from root to tip (`r = 5 +
/// 0.3 sin 24θ`, 480 × 48 facets), written to `dir`: a curved part whose teeth the scales'
/// 0.66 mm edges cut (auto::tests_fit has the same wheel).
fn toothed_wheel(dir: &std::path::Path) -> std::path::PathBuf {
    let mut m = solidtex_mesh::primitives::cylinder(5.0, 3.0, 480, 48);
    for p in &mut m.positions {
        let r = (p.x * p.x + p.y * p.y).sqrt();
        if r > 1e-3 {
            let scale = (5.0 + 0.3 * (24.0 * p.y.atan2(p.x)).sin()) / r;
            p.x *= scale;
            p.y *= scale;
        }
    }
    let path = dir.join("wheel.stl");
    solidtex_stl::write_stl(&path, &m, solidtex_stl::StlFormat::Binary).unwrap();
    path
}

/// The fitted edge length as printed and reported, and one verdict on the remesh's deviation:
/// the fit's (the remesh stage's own warning, a quarter of the edge length, would contradict
/// it at the length the fit accepted).
#[test]
fn the_fitted_edge_length_is_printed_reported_and_the_only_verdict() {
    let dir = tempdir();
    let wheel = toothed_wheel(dir.path());
    let out = dir.path().join("t.stl");
    let report = dir.path().join("r.json");
    let r = solidtex(&[
        "texture",
        wheel.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--pattern",
        "scales",
        "--size",
        "3",
        "--height",
        "0.6",
        "-v",
    ]);
    r.assert_ok();
    let rep: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let c = &rep["choices"];
    let detail = &c["detail"];
    let trials = detail["trials"].as_array().unwrap();
    let l = c["edge_length"].as_f64().unwrap();
    assert_eq!(detail["kept"], true, "{detail}");
    assert_eq!(trials[0]["edge_length"], 0.66);
    assert!(trials.len() >= 2 && l < 0.66, "{detail}");
    assert_eq!(trials.last().unwrap()["edge_length"], l);
    // The limit the fit accepts is named as such, not like the measured values (audit17 E5).
    let allowed = detail["allowed_deviation"].as_f64().unwrap();
    assert!((allowed - 0.25 * 0.6).abs() < 1e-9, "{detail}");
    assert!(detail.get("max_deviation").is_none(), "{detail}");
    assert!(
        trials[0]["max_deviation"].as_f64().unwrap() > 0.25 * 0.6,
        "{detail}"
    );
    // The guard's gap from the process (audit15 C6), chosen and reported.
    assert_eq!(c["min_gap"], 0.4);
    // The remesh that ran is within the share.
    let remesh = &rep["stages"][1];
    assert_eq!(remesh["stage"], "remesh");
    let dev = remesh["max_deviation"].as_f64().unwrap();
    assert!(dev <= 0.25 * 0.6, "{remesh}");
    for fragment in [
        "checking that remeshing at 0.66 mm keeps the part's shape".to_owned(),
        "trial remesh at 0.66 mm:".to_owned(),
        format!(
            "remesh edge length {l} mm (fitted to the part's detail: 0.22 × the smallest feature"
        ),
        "within 25 %".to_owned(),
        "narrowest gap the texture leaves 0.4 mm (the nozzle width".to_owned(),
    ] {
        assert!(
            r.stderr.contains(&fragment),
            "lacks {fragment:?}:\n{}",
            r.stderr
        );
    }
    // The stage's own rule would have warned here (so this checks something), and did not.
    assert!(
        dev > 0.25 * l,
        "{dev} at {l}: the stage would not warn anyway"
    );
    assert!(remesh.get("warnings").is_none(), "{remesh}");
    assert!(!r.stderr.contains("remeshed surface lies"), "{}", r.stderr);
    let top = rep["warnings"].as_array().unwrap();
    assert!(
        !top.iter()
            .any(|w| w.as_str().unwrap().starts_with("stages[1]")),
        "{top:?}"
    );
    let mesh = read_mesh(&out);
    assert!(check(&mesh, &CheckParams::default()).print_ready);
}

/// A process whose floor (half its 1 mm line) still cuts the 0.6 mm teeth by more than a 0.15
/// mm relief: refused without --force (nothing written), textured with the warning under it.
#[test]
fn a_part_whose_best_length_loses_the_whole_relief_is_refused_unless_forced() {
    let dir = tempdir();
    let wheel = toothed_wheel(dir.path());
    let out = dir.path().join("t.stl");
    let args = |force: bool| {
        let mut a = vec![
            "texture",
            wheel.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--pattern",
            "scales",
            "--size",
            "3",
            "--height",
            "0.15",
            "--nozzle",
            "1",
        ];
        if force {
            a.push("--force");
        }
        a
    };
    let r = solidtex(&args(false));
    r.assert_fails(
        2,
        &[
            "refusing to texture",
            "wheel.stl: the part has details finer than the automatic edge length can follow: at 0.5 mm",
            "as much as the 0.150 mm relief",
            "--force to texture it anyway; nothing written",
        ],
    );
    assert!(!out.exists());
    let r = solidtex(&args(true));
    r.assert_ok();
    assert!(
        r.stderr.contains(
            "the part has details finer than the automatic edge length can follow: at 0.5 mm"
        ) && r
            .stderr
            .contains("under half the process's lateral resolution"),
        "{}",
        r.stderr
    );
    assert!(check(&read_mesh(&out), &CheckParams::default()).print_ready);
}

/// `--min-gap` replaces the process's gap in the guard of the printed pipeline; bad values are
/// refused with the flag's name and range.
#[test]
fn min_gap_sets_the_guards_gap_and_is_checked() {
    let mut args = vec!["--print-pipeline"];
    args.extend(SCALES);
    let r = texture(&args);
    r.assert_ok();
    assert_eq!(r.json()["stages"][2]["guard"]["min_gap"], 0.4);
    assert!(
        r.stderr
            .contains("narrowest gap the texture leaves 0.4 mm (the nozzle width"),
        "{}",
        r.stderr
    );
    args.extend(["--min-gap", "0.25"]);
    let r = texture(&args);
    r.assert_ok();
    assert_eq!(r.json()["stages"][2]["guard"]["min_gap"], 0.25);
    assert!(
        r.stderr
            .contains("narrowest gap the texture leaves 0.25 mm (given)"),
        "{}",
        r.stderr
    );
    for bad in ["-1", "101", "nan"] {
        let mut a = vec!["--print-pipeline", "--min-gap", bad];
        a.extend(SCALES);
        texture(&a).assert_fails(2, &["--min-gap must be in [0, 100] mm"]);
    }
}

/// audit17 E8/E10: the command's choice warnings were printed but missing from the report's
/// top-level `warnings`, and the texture stage repeated the command's "mesh too coarse" in its
/// own terms ("remesh to 0.100 mm or finer"). Now each problem is printed once, and the
/// top-level list holds exactly the warnings printed.
#[test]
fn each_warning_is_printed_once_and_listed_at_the_top() {
    let dir = tempdir();
    let out = dir.path().join("c.stl");
    let report = dir.path().join("r.json");
    let r = solidtex(&[
        "texture",
        CUBE12,
        "-o",
        out.to_str().unwrap(),
        "--pattern",
        "cells",
        "--size",
        "2",
        "--height",
        "0.4",
        "--report",
        report.to_str().unwrap(),
    ]);
    r.assert_ok();
    let printed: Vec<&str> = r
        .stderr
        .lines()
        .filter_map(|l| l.strip_prefix("warning: "))
        .map(|w| w.strip_prefix("pipeline texture: ").unwrap_or(w))
        .collect();
    let coarse = printed
        .iter()
        .filter(|w| w.contains("mesh too coarse"))
        .count();
    assert_eq!(coarse, 1, "{}", r.stderr);
    assert!(
        printed
            .iter()
            .any(|w| w.contains("--edge-length 0.1 resolves it")),
        "{}",
        r.stderr
    );
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let top: Vec<&str> = json["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    assert_eq!(top, printed, "report vs stderr");
    for w in json["choices"]["warnings"].as_array().unwrap() {
        assert!(
            top.contains(&w.as_str().unwrap()),
            "{w} missing from {top:?}"
        );
    }
}

/// The report's choices give an `f32` figure of the pattern as its shortest decimal (audit25
/// F7: dots 2.4 mm wide, spacing 3 mm leave a 0.6 mm gap, reported as 0.6000000238418579).
#[test]
fn the_reports_smallest_feature_is_the_written_decimal() {
    let dir = tempdir();
    let out = dir.path().join("t.stl");
    let report = dir.path().join("r.json");
    let r = texture(&[
        "-o",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--pattern",
        "dots",
        "--size",
        "2.4",
        "--height",
        "0.3",
        "--edge-length",
        "1",
        "--force",
    ]);
    r.assert_ok();
    let rep: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(
        rep["choices"]["smallest_feature"].as_f64(),
        Some(0.6),
        "{}",
        rep["choices"]
    );
}

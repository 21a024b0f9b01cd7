//! The study's three cases as presets on their shipped stand-in parts: each plans within the
//! default budget (`--dry-run`: validated, input read, estimate checked, nothing run or
//! written); the small dots case also runs end to end at a coarse edge length.

use serde_json::Value;

use crate::support::*;

const CASES: [(&str, &str); 3] = [
    ("study_large_dimples", "fixtures/part_170x85x30.stl"),
    ("study_small_dots", "fixtures/part_40x20x30.stl"),
    ("study_small_marble", "fixtures/part_40x20x30.stl"),
];

#[test]
fn each_study_preset_plans_on_its_part() {
    for (preset, part) in CASES {
        let dir = tempdir();
        let out = dir.path().join("out.3mf");
        let r = solidtex(&[
            "run",
            preset,
            part,
            "-o",
            out.to_str().unwrap(),
            "--dry-run",
            "-v",
        ]);
        r.assert_ok();
        assert!(r.stderr.contains("dry run"), "{}", r.stderr);
        // The remesh estimate: the part's area over an equilateral triangle of the preset's L.
        let line = r
            .stderr
            .lines()
            .find(|l| l.contains("remesh"))
            .unwrap_or_else(|| panic!("{preset}: no remesh estimate in {}", r.stderr));
        let estimated: f64 = line
            .split('~')
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("{line}"));
        let mesh = read_mesh(&repo(part));
        let preset_json: Value = solidtex(&["presets", preset]).json();
        let l = preset_json["stages"][1]["edge_length"].as_f64().unwrap();
        let expected = mesh.area() / (3f64.sqrt() / 4.0 * l * l);
        assert!(
            (estimated / expected - 1.0).abs() < 0.2,
            "{preset}: estimated {estimated} triangles, area/equilateral gives {expected}"
        );
        assert_only(dir.path(), &[]);
    }
}

#[test]
fn the_small_dots_case_runs_and_reduces_to_its_target() {
    let dir = tempdir();
    let out = dir.path().join("dots.stl");
    let report = dir.path().join("r.json");
    solidtex(&[
        "run",
        "study_small_dots",
        "fixtures/part_40x20x30.stl",
        "-o",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--set",
        "stages[1].edge_length=0.6",
    ])
    .assert_ok();
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let decimate = &r["stages"][3];
    assert_eq!(decimate["stage"], "decimate");
    let (before, after) = (
        decimate["triangles_in"].as_f64().unwrap(),
        decimate["triangles_out"].as_f64().unwrap(),
    );
    // target_ratio 0.2 is a floor: the decimator stops there or at the tolerance.
    assert!(after >= 0.2 * before - 1.0, "{after} of {before}");
    assert!(after < 0.9 * before, "hardly reduced: {after} of {before}");
    // Independent check of the written file.
    solidtex(&["check", out.to_str().unwrap()]).assert_ok();
    let bb = read_mesh(&out).bounding_box();
    assert_eq!(bb.min.z, 0.0, "bed face kept flat");
    assert!(bb.max.x > 20.3, "dots raise the side walls: {bb:?}");
}

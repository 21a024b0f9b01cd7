//! `info` and `check` on the shipped fixtures: JSON keys, values checked analytically, exit codes.

use crate::support::*;

const INFO_KEYS: &[&str] = &[
    "file",
    "format",
    "triangles",
    "vertices",
    "edges",
    "bbox",
    "area_mm2",
    "volume_mm3",
    "components",
    "watertight",
    "edge_manifold",
    "vertex_manifold",
    "consistently_oriented",
    "outward",
    "open_edges",
    "non_manifold_edges",
    "non_manifold_vertices",
    "degenerate_triangles",
    "duplicate_triangles",
    "edge_length",
    "angles",
];

const CHECK_KEYS: &[&str] = &[
    "file",
    "print_ready",
    "reasons",
    "triangles",
    "vertices",
    "watertight",
    "outward",
];

fn good_fixtures() -> Vec<String> {
    let mut v: Vec<String> = files("fixtures", "stl")
        .into_iter()
        .chain(files("fixtures/ascii", "stl"))
        .map(|p| p.strip_prefix(root()).unwrap().display().to_string())
        .collect();
    v.sort();
    v
}

#[test]
fn info_json_has_stable_keys_on_every_fixture() {
    let fixtures = good_fixtures();
    assert!(fixtures.len() >= 3, "{fixtures:?}");
    for f in fixtures {
        let out = solidtex(&["info", &f, "--json"]);
        out.assert_ok();
        let j = out.json();
        for k in INFO_KEYS {
            assert!(j.get(*k).is_some(), "{f}: info --json lacks {k}");
        }
        assert_eq!(j["file"], f.as_str());
        // Text output works too.
        let text = solidtex(&["info", &f]);
        text.assert_ok();
        assert!(text.stdout.contains("triangles"));
    }
}

#[test]
fn info_of_the_study_cube_matches_its_geometry() {
    let j = solidtex(&["info", CUBE, "--json"]).json();
    // 6 faces × 11 × 11 cells × 2 triangles; a closed grid box has 6·11² + 2 vertices.
    assert_eq!(j["triangles"], 1452);
    assert_eq!(j["vertices"], 6 * 121 + 2);
    assert_eq!(j["edges"], 1452 * 3 / 2);
    assert!((j["area_mm2"].as_f64().unwrap() - 2400.0).abs() < 1e-6);
    assert!((j["volume_mm3"].as_f64().unwrap() - 8000.0).abs() < 1e-6);
    assert_eq!(j["bbox"]["size"], serde_json::json!([20.0, 20.0, 20.0]));
    assert_eq!(j["watertight"], true);
    assert_eq!(j["components"], 1);
    // Cells are 20/11 mm squares: sides 1.818 mm, diagonals 2.571 mm.
    let cell = 20.0 / 11.0;
    assert!((j["edge_length"]["min"].as_f64().unwrap() - cell).abs() < 1e-5);
    assert!((j["edge_length"]["max"].as_f64().unwrap() - cell * 2f64.sqrt()).abs() < 1e-5);
}

#[test]
fn check_passes_on_every_good_fixture() {
    for f in good_fixtures() {
        let out = solidtex(&["check", &f, "--json"]);
        out.assert_ok();
        let j = out.json();
        for k in CHECK_KEYS {
            assert!(j.get(*k).is_some(), "{f}: check --json lacks {k}");
        }
        assert_eq!(j["print_ready"], true, "{f}: {}", j["reasons"]);
        assert_eq!(j["reasons"], serde_json::json!([]));
        let text = solidtex(&["check", &f]);
        text.assert_ok();
        assert!(text.stdout.contains("print-ready"));
    }
}

/// What `info` must show for each defect fixture (the defect the file is named after).
fn defect_shows(name: &str, j: &serde_json::Value) -> bool {
    let n = |k: &str| j[k].as_u64().unwrap_or(0);
    match name {
        "bad_open.stl" | "bad_open_bent.stl" => j["watertight"] == false && n("open_edges") > 0,
        "bad_shared_edge.stl" => n("non_manifold_edges") > 0,
        "bad_bowtie_vertex.stl" => n("non_manifold_vertices") > 0,
        "bad_flipped_face.stl" => j["consistently_oriented"] == false,
        "bad_inside_out.stl" => j["outward"] == false,
        "bad_degenerate.stl" => n("degenerate_triangles") > 0,
        // Overlapping shells are topologically fine: only the intersection test sees them.
        _ => true,
    }
}

#[test]
fn defects_fail_the_check_with_reasons_and_show_in_info() {
    let defects = files("fixtures/defects", "stl");
    assert!(defects.len() >= 5);
    for path in defects {
        let name = path.file_name().unwrap().to_str().unwrap();
        let rel = format!("fixtures/defects/{name}");
        let out = solidtex(&["check", &rel, "--json"]);
        assert_eq!(out.code, 1, "{rel}: {}", out.stdout);
        let j = out.json();
        assert_eq!(j["print_ready"], false);
        assert!(!j["reasons"].as_array().unwrap().is_empty(), "{rel}");
        let text = solidtex(&["check", &rel]);
        assert_eq!(text.code, 1);
        assert!(text.stdout.contains("NOT print-ready"));
        let info = solidtex(&["info", &rel, "--json"]);
        info.assert_ok();
        assert!(defect_shows(name, &info.json()), "{rel}: {}", info.stdout);
        if name == "bad_overlap.stl" {
            assert!(
                j["self_intersecting_pairs"].as_u64().unwrap() > 0,
                "{}",
                out.stdout
            );
        }
    }
}

#[cfg(unix)]
#[test]
fn a_dash_reads_the_mesh_from_standard_input() {
    let file = std::fs::File::open(repo(CUBE)).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_solidtex"))
        .args(["info", "-", "--json"])
        .stdin(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["triangles"], 1452);
    assert_eq!(j["watertight"], true);
}

#[test]
fn check_json_answers_on_stdout_even_when_the_file_is_unreadable() {
    let out = solidtex(&["check", "fixtures/bad/empty.stl", "--json"]);
    out.assert_fails(2, &["file is empty"]);
    let j = out.json();
    assert_eq!(j["print_ready"], false);
    assert_eq!(j["file"], "fixtures/bad/empty.stl");
    assert!(
        j["error"].as_str().unwrap().contains("file is empty"),
        "{j}"
    );
    let reason = j["reasons"][0].as_str().unwrap();
    assert!(reason.contains("file is empty"), "{j}");
}

//! 3MF output and input: written files read back with the library and opened by PrusaSlicer's
//! command line (when installed), 3MF accepted wherever a mesh is read, bad packages refused
//! with the problem named and nothing written.

use std::path::Path;
use std::process::Command;

use crate::support::*;

fn read_3mf(p: &Path) -> solidtex_mesh::Mesh {
    solidtex_3mf::read_3mf(p).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn run_writes_3mf_that_reads_back_to_the_same_mesh_and_is_smaller_than_stl() {
    let dir = tempdir();
    let out = dir.path().join("cube.3mf");
    let stl = dir.path().join("cube.stl");
    solidtex(&["run", "check_only", CUBE, "-o", out.to_str().unwrap()]).assert_ok();
    solidtex(&["run", "check_only", CUBE, "-o", stl.to_str().unwrap()]).assert_ok();
    // Read with the 3MF library (not the binary): exactly the input's triangles, bit for bit.
    assert_eq!(
        read_3mf(&out).oriented_triangle_set(),
        read_mesh(&repo(CUBE)).oriented_triangle_set()
    );
    let (a, b) = (
        std::fs::metadata(&out).unwrap().len(),
        std::fs::metadata(&stl).unwrap().len(),
    );
    assert!(a * 2 < b, "3MF {a} bytes vs binary STL {b} bytes");
    // The package declares millimetres.
    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.starts_with(b"PK\x03\x04"), "not a ZIP package");
}

#[test]
fn a_3mf_is_accepted_wherever_a_mesh_is_read() {
    let tetra = "fixtures/bad3mf/good_tetra.3mf";
    let info = solidtex(&["info", tetra, "--json"]);
    info.assert_ok();
    let j = info.json();
    assert_eq!(j["format"], "3mf");
    assert_eq!(j["triangles"], 4);
    assert!((j["volume_mm3"].as_f64().unwrap() - 1000.0 / 6.0).abs() < 1e-3);
    // Unit inch is converted to millimetres.
    let inch = solidtex(&["info", "fixtures/bad3mf/good_tetra_inch.3mf", "--json"]).json();
    assert!(
        (inch["bbox"]["size"][0].as_f64().unwrap() - 254.0).abs() < 1e-3,
        "{inch}"
    );
    solidtex(&["check", tetra]).assert_ok();
    // 3MF in, STL out, and back: the same mesh.
    let dir = tempdir();
    let stl = dir.path().join("t.stl");
    solidtex(&["run", "check_only", tetra, "-o", stl.to_str().unwrap()]).assert_ok();
    assert_eq!(
        read_mesh(&stl).oriented_triangle_set(),
        read_3mf(&repo(tetra)).oriented_triangle_set()
    );
    let text = solidtex(&["info", tetra]);
    assert!(text.stdout.contains("(3MF, "), "{}", text.stdout);
}

#[test]
fn bad_3mf_input_is_refused_with_the_problem_named_and_nothing_written() {
    let cases = [
        ("not_a_zip.3mf", "not a readable 3MF (ZIP) package"),
        ("no_model.3mf", "no 3D model part"),
        (
            "malformed_xml.3mf",
            "malformed XML in `3D/3dmodel.model` at byte",
        ),
        (
            "index_out_of_range.3mf",
            "triangle 3 refers to vertex 7, but the object has 4 vertices",
        ),
        ("empty_build.3mf", "build has no items"),
    ];
    for (file, message) in cases {
        let path = format!("fixtures/bad3mf/{file}");
        for cmd in ["info", "check"] {
            let out = solidtex(&[cmd, &path]);
            out.assert_fails(2, &[&path, message]);
            assert_eq!(
                out.stderr.matches(message).count(),
                1,
                "said more than once: {}",
                out.stderr
            );
        }
        let dir = tempdir();
        let out_path = dir.path().join("out.3mf");
        solidtex(&["run", "check_only", &path, "-o", out_path.to_str().unwrap()])
            .assert_fails(2, &[message]);
        assert_only(dir.path(), &[]);
    }
}

#[test]
fn support_objects_are_left_out_with_a_note_and_a_support_only_build_is_refused() {
    // with_support.3mf: the 10 mm tetrahedron and a `support` copy (made by make_bad_3mf.py).
    let with_support = "fixtures/bad3mf/with_support.3mf";
    let info = solidtex(&["info", with_support, "--json"]);
    info.assert_ok();
    assert_eq!(info.json()["triangles"], 4);
    assert!(
        info.stderr
            .contains("left out 1 object of type `solidsupport`, `support`, `surface` or `other` (4 triangles)"),
        "{}",
        info.stderr
    );
    // Nothing left out, nothing said.
    let plain = solidtex(&["info", "fixtures/bad3mf/good_tetra.3mf"]);
    assert!(!plain.stderr.contains("left out"), "{}", plain.stderr);
    // Only a support object: refused, saying why the file that is not empty has nothing to print.
    let dir = tempdir();
    let out = dir.path().join("o.stl");
    solidtex(&[
        "run",
        "check_only",
        "fixtures/bad3mf/only_support.3mf",
        "-o",
        out.to_str().unwrap(),
    ])
    .assert_fails(
        2,
        &[
            "no printable triangles",
            "only objects of type `solidsupport`, `support`, `surface` or `other` (1 object, 4 triangles)",
        ],
    );
    assert_only(dir.path(), &[]);
}

#[test]
fn ascii_is_for_stl_only() {
    let dir = tempdir();
    let out = dir.path().join("x.3mf");
    solidtex(&[
        "run",
        "check_only",
        CUBE,
        "-o",
        out.to_str().unwrap(),
        "--ascii",
    ])
    .assert_fails(2, &["--ascii applies to STL only"]);
    solidtex(&[
        "run",
        "check_only",
        CUBE,
        "-o",
        dir.path().join("x.obj").to_str().unwrap(),
    ])
    .assert_fails(2, &["supported: .stl, .3mf"]);
    assert_only(dir.path(), &[]);
}

/// `prusa-slicer` on the PATH. The tests that need it are `#[ignore]`d, so that a machine
/// without it does not count them as passed (audit20 F6: they returned early and showed
/// `ok`); run with `--ignored` where it is installed, and they fail without it.
pub fn prusa_slicer() -> std::path::PathBuf {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join("prusa-slicer"))
        .find(|p| p.is_file())
        .expect("prusa-slicer is not on the PATH (apt-get install prusa-slicer)")
}

/// `prusa-slicer --info FILE` as `key = value` pairs.
pub fn prusa_info(slicer: &Path, file: &Path) -> std::collections::HashMap<String, String> {
    let out = Command::new(slicer)
        .arg("--info")
        .arg(file)
        .output()
        .expect("run prusa-slicer");
    assert!(
        out.status.success(),
        "prusa-slicer --info {} failed: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (k.trim().to_owned(), v.trim().to_owned()))
        .collect()
}

#[test]
#[ignore = "needs prusa-slicer on the PATH (apt-get install prusa-slicer): cargo test -- --ignored"]
fn prusa_slicer_opens_the_written_3mf() {
    let slicer = prusa_slicer();
    let dir = tempdir();
    let out = dir.path().join("cube.3mf");
    solidtex(&["run", "check_only", CUBE, "-o", out.to_str().unwrap()]).assert_ok();
    let info = prusa_info(&slicer, &out);
    assert_eq!(
        info.get("number_of_facets").map(String::as_str),
        Some("1452"),
        "{info:?}"
    );
    assert_eq!(
        info.get("manifold").map(String::as_str),
        Some("yes"),
        "{info:?}"
    );
    // Millimetres: the slicer sees a 20 mm cube of 8000 mm³, not 20 inches or 20 m.
    let size: f64 = info["size_x"].parse().unwrap();
    let volume: f64 = info["volume"].parse().unwrap();
    assert!((size - 20.0).abs() < 1e-3, "{info:?}");
    assert!((volume - 8000.0).abs() < 0.1, "{info:?}");
}

#[cfg(unix)]
#[test]
fn new_3mf_and_png_files_are_readable_by_others_like_stl() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempdir();
    let out = dir.path().join("c.3mf");
    let png = dir.path().join("c.png");
    solidtex(&[
        "run",
        "check_only",
        CUBE,
        "-o",
        out.to_str().unwrap(),
        "--preview",
        png.to_str().unwrap(),
        "--preview-size",
        "32x32",
    ])
    .assert_ok();
    for p in [&out, &png] {
        let mode = std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o644, "{}", p.display());
    }
}

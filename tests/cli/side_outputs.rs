//! audit14 B6: the mesh, its `--preview` and its `--report` are replaced together or not at
//! all. A side output that cannot be written must leave the user's previous files as they were
//! (it used to delete the previous mesh, which the new one had replaced already) and no
//! temporary behind.
//!
//! The failing side output is a Unix socket of the given name: the argument checks accept it
//! (an existing non-directory in a writable directory), and only the write itself refuses it,
//! after the mesh has been written, which is the case the audit found with a full disk.

#![cfg(unix)]

use std::os::unix::net::UnixListener;
use std::path::Path;

use crate::support::{CUBE, assert_only, solidtex, tempdir, write};

/// A pipeline that only checks: fast, and its output differs from the "previous" files below.
const CHECK_ONLY: &str = r#"{"stages": [{"stage": "check"}]}"#;

fn run(dir: &Path, preview: &str, report: &str) -> crate::support::Output {
    let pipeline = dir.join("p.json");
    let arg = |name: &str| dir.join(name).display().to_string();
    solidtex(&[
        "run".to_owned(),
        pipeline.display().to_string(),
        CUBE.to_owned(),
        "-o".to_owned(),
        arg("keep.stl"),
        "--preview".to_owned(),
        arg(preview),
        "--report".to_owned(),
        arg(report),
    ])
}

#[test]
fn a_failed_report_changes_no_file() {
    let dir = tempdir();
    write(dir.path(), "p.json", CHECK_ONLY);
    write(dir.path(), "keep.stl", "precious old mesh\n");
    write(dir.path(), "p.png", "precious old picture\n");
    let _socket = UnixListener::bind(dir.path().join("r.json")).expect("bind a socket");
    let out = run(dir.path(), "p.png", "r.json");
    out.assert_fails(
        2,
        &[
            "cannot write the report",
            "r.json: it is a socket",
            "; no file was changed",
        ],
    );
    let read = |name: &str| std::fs::read(dir.path().join(name)).unwrap();
    assert_eq!(read("keep.stl"), b"precious old mesh\n");
    assert_eq!(read("p.png"), b"precious old picture\n");
    assert_only(dir.path(), &["p.json", "keep.stl", "p.png", "r.json"]);
}

#[test]
fn a_failed_preview_changes_no_file() {
    let dir = tempdir();
    write(dir.path(), "p.json", CHECK_ONLY);
    write(dir.path(), "keep.stl", "precious old mesh\n");
    write(dir.path(), "r.json", "{\"old\": true}\n");
    let _socket = UnixListener::bind(dir.path().join("s.png")).expect("bind a socket");
    let out = run(dir.path(), "s.png", "r.json");
    out.assert_fails(2, &["s.png: it is a socket", "; no file was changed"]);
    let read = |name: &str| std::fs::read(dir.path().join(name)).unwrap();
    assert_eq!(read("keep.stl"), b"precious old mesh\n");
    assert_eq!(read("r.json"), b"{\"old\": true}\n");
    assert_only(dir.path(), &["p.json", "keep.stl", "r.json", "s.png"]);
    // The same run with a writable picture replaces all three (the socket was the only
    // problem), so the assertions above did see the outputs this run would write.
    let out = run(dir.path(), "p.png", "r.json");
    out.assert_ok();
    let mesh = solidtex_stl::read_stl(&dir.path().join("keep.stl")).expect("new mesh");
    assert_eq!(mesh.triangles.len(), 1452);
    assert!(read("p.png").starts_with(b"\x89PNG"));
    let report: serde_json::Value = serde_json::from_slice(&read("r.json")).unwrap();
    assert!(
        report["output"]["file"]
            .as_str()
            .unwrap()
            .ends_with("keep.stl")
    );
    assert_only(
        dir.path(),
        &["p.json", "keep.stl", "r.json", "s.png", "p.png"],
    );
}

//! `-` for standard input (mesh and pipeline), output names that end in a path separator, and a
//! dry run that leaves the output directories untouched.

use std::time::{Duration, SystemTime};

use crate::support::*;

#[test]
fn a_mesh_on_standard_input_is_named_standard_input() {
    let cube = std::fs::read(repo(CUBE)).unwrap();
    let out = solidtex_with_stdin(&["check", "-"], &cube);
    out.assert_ok();
    assert!(
        out.stdout.starts_with("standard input: print-ready"),
        "{}",
        out.stdout
    );
    for (input, says) in [
        (&b""[..], "standard input is empty"),
        (
            &b"this is not a mesh but it is long enough to be more than a header"[..],
            "standard input:",
        ),
        (
            &b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"[..],
            "standard input looks like an OBJ file",
        ),
    ] {
        let out = solidtex_with_stdin(&["info", "-"], input);
        out.assert_fails(2, &[says]);
        assert!(!out.stderr.contains("/dev/stdin"), "{}", out.stderr);
    }
}

#[test]
fn a_3mf_package_on_standard_input_is_read_as_3mf() {
    // No extension to go by: the ZIP signature decides.
    let dir = tempdir();
    let package = dir.path().join("cube.3mf");
    solidtex(&["run", "check_only", CUBE, "-o", package.to_str().unwrap()]).assert_ok();
    let out = solidtex_with_stdin(&["info", "-", "--json"], &std::fs::read(&package).unwrap());
    out.assert_ok();
    let j = out.json();
    assert_eq!(j["format"], "3mf");
    assert_eq!(j["triangles"], 1452);
}

#[test]
fn a_pipeline_on_standard_input_runs_like_a_file() {
    let dir = tempdir();
    let output = dir.path().join("out.stl");
    let o = output.to_str().unwrap();
    let pipeline = br#"{"stages": [{"stage": "translate", "offset": [1, 2, 3]}]}"#;
    solidtex_with_stdin(&["run", "-", CUBE, "-o", o], pipeline).assert_ok();
    let bb = read_mesh(&output).bounding_box();
    assert_eq!(bb.min.to_array(), [1.0, 2.0, 3.0]);
    // Its errors name where it came from.
    let out = solidtex_with_stdin(
        &["run", "-", CUBE, "-o", o, "--dry-run"],
        br#"{"stages": [{"stage": "check"}], "stages": []}"#,
    );
    out.assert_fails(2, &["pipeline (standard input): stages: duplicate field"]);
    // One standard input cannot hold both.
    let out = solidtex_with_stdin(&["run", "-", "-", "-o", o], pipeline);
    out.assert_fails(2, &["cannot both come from standard input"]);
}

#[test]
fn a_name_ending_in_a_separator_is_refused_before_the_input_is_read() {
    let dir = tempdir();
    let d = dir.path().display();
    let output = format!("{d}/out.stl");
    // `Path` would see `nodir/` as the file `nodir`, write there... and fail at the end.
    for (flag, path, what) in [
        ("-o", format!("{d}/out.stl/"), "output"),
        ("--report", format!("{d}/nodir/"), "report"),
        ("--preview", format!("{d}/p.png/"), "preview"),
    ] {
        let mut args = vec!["run", "check_only", "fixtures/bad/empty.stl"];
        if flag == "-o" {
            args.extend(["-o", &path]);
        } else {
            args.extend(["-o", &output, flag, &path]);
        }
        let out = solidtex(&args);
        out.assert_fails(
            2,
            &[
                &format!("cannot write the {what} {path}"),
                "ends with a path separator",
            ],
        );
        assert!(!out.stderr.contains("file is empty"), "{}", out.stderr);
        assert_only(dir.path(), &[]);
    }
}

#[test]
fn a_dry_run_leaves_the_output_directory_untouched() {
    let dir = tempdir();
    let out_dir = dir.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    // An old time stamp: creating and removing a probe file would set it to now.
    let old = SystemTime::UNIX_EPOCH + Duration::from_secs(1_000_000_000);
    std::fs::File::open(&out_dir)
        .unwrap()
        .set_modified(old)
        .unwrap();
    let path = |name: &str| out_dir.join(name).to_str().unwrap().to_owned();
    let out = solidtex(&[
        "run",
        "check_only",
        CUBE,
        "-o",
        &path("out.stl"),
        "--report",
        &path("r.json"),
        "--preview",
        &path("p.png"),
        "--dry-run",
    ]);
    out.assert_ok();
    assert_only(&out_dir, &[]);
    let modified = std::fs::metadata(&out_dir).unwrap().modified().unwrap();
    assert_eq!(modified, old, "the dry run changed {}", out_dir.display());
}

#[cfg(unix)]
#[test]
fn a_dry_run_refuses_a_read_only_directory_by_its_permissions() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempdir();
    let ro = dir.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    let output = ro.join("out.stl");
    let out = solidtex(&[
        "run",
        "check_only",
        CUBE,
        "-o",
        output.to_str().unwrap(),
        "--dry-run",
    ]);
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
    out.assert_fails(2, &["cannot write the output", "is read-only"]);
}

#[test]
fn an_stl_without_triangles_is_refused_by_every_command() {
    let dir = tempdir();
    let mut binary = vec![0u8; 84];
    binary[..5].copy_from_slice(b"empty");
    let binary_path = dir.path().join("zero.stl");
    std::fs::write(&binary_path, &binary).unwrap();
    let ascii = write(dir.path(), "zero_ascii.stl", "solid t\nendsolid t\n");
    let png = dir.path().join("p.png");
    let out_stl = dir.path().join("o.stl");
    for file in [&binary_path, &ascii] {
        let f = file.to_str().unwrap();
        for args in [
            vec!["info", f],
            vec!["check", f],
            vec!["run", "check_only", f, "-o", out_stl.to_str().unwrap()],
            vec!["preview", f, "-o", png.to_str().unwrap()],
        ] {
            solidtex(&args).assert_fails(2, &[&format!("{f}: the STL file has no triangles")]);
        }
    }
    assert_only(dir.path(), &["zero.stl", "zero_ascii.stl"]);
}

/// A result that cannot be written to standard output (`> /dev/full`: no space left) is an
/// error: exit 2 and a message on stderr, for every command that prints a result; a closed
/// pipe stays quiet (the reader has what it wanted).
#[cfg(target_os = "linux")]
#[test]
fn a_failed_write_to_standard_output_is_an_error() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        return; // no /dev/full in this sandbox
    };
    let cases: [&[&str]; 4] = [
        &["check", CUBE, "--json"],
        &["check", CUBE],
        &["info", CUBE, "--json"],
        &["schema"],
    ];
    for args in cases {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_solidtex"))
            .args(args)
            .current_dir(root())
            .stdout(full.try_clone().unwrap())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains("cannot write the result to standard output")
                && stderr.contains("No space left on device"),
            "{args:?}: {stderr}"
        );
    }
    // A reader that has gone: no error (`solidtex schema | head -1`).
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_solidtex"))
        .arg("schema")
        .current_dir(root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// An output, report or preview name longer than a file system takes (255 bytes) is refused
/// before the input is read, in a dry run too, and nothing is created; 255 bytes are written.
#[test]
fn an_over_long_file_name_is_refused_before_any_work() {
    let dir = tempdir();
    let d = dir.path().display();
    let long = format!("{d}/{}.stl", "a".repeat(252)); // 256 bytes
    let output = format!("{d}/out.stl");
    let long_report = format!("{d}/{}.json", "r".repeat(251));
    let long_png = format!("{d}/{}.png", "p".repeat(252));
    let cases: [(Vec<&str>, &str); 4] = [
        (vec!["-o", &long], "output"),
        (vec!["-o", &long, "--dry-run"], "output"),
        (vec!["-o", &output, "--report", &long_report], "report"),
        (
            vec!["-o", &output, "--preview", &long_png, "--dry-run"],
            "preview",
        ),
    ];
    for (extra, what) in cases {
        // The empty STL would fail at reading: the refusal must come first.
        let mut args = vec!["run", "check_only", "fixtures/bad/empty.stl"];
        args.extend(&extra);
        let out = solidtex(&args);
        out.assert_fails(
            2,
            &[
                &format!("cannot write the {what}"),
                "file name is 256 bytes long, more than the 255",
            ],
        );
        assert!(!out.stderr.contains("empty"), "{}", out.stderr);
        assert_only(dir.path(), &[]);
    }
    let texture = solidtex(&[
        "texture",
        CUBE,
        "-o",
        &long,
        "--pattern",
        "scales",
        "--size",
        "5",
    ]);
    texture.assert_fails(2, &["file name is 256 bytes long"]);
    assert_only(dir.path(), &[]);
    // 255 bytes: written.
    let name = format!("{}.stl", "b".repeat(251));
    let fits = format!("{d}/{name}");
    solidtex(&["run", "check_only", CUBE, "-o", &fits, "-q"]).assert_ok();
    assert_only(dir.path(), &[&name]);
}

/// `-` as an output: `-o -` was an extension error ("give the output an .stl or .3mf
/// extension") and `--report -` wrote a file named `-`. Both are refused, saying stdout is not
/// supported, before anything runs; nothing reaches stdout and no file `-` appears.
#[test]
fn dash_outputs_are_refused_not_written_as_files() {
    let dir = tempdir();
    let input = repo("fixtures/cube20_12.stl");
    let input = input.to_str().unwrap();
    let out = dir.path().join("out.stl");
    let out = out.to_str().unwrap();
    let cases: [(Vec<&str>, &str); 4] = [
        (
            vec!["run", "check_only", input, "-o", "-"],
            "-o -: writing the mesh",
        ),
        (
            vec!["run", "check_only", input, "-o", out, "--report", "-"],
            "--report -: writing the report",
        ),
        (
            vec!["run", "check_only", input, "-o", out, "--preview", "-"],
            "--preview -: writing the preview",
        ),
        (
            vec!["texture", input, "-o", "-", "--pattern", "dots"],
            "-o -: writing the mesh",
        ),
    ];
    for (args, expected) in cases {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_solidtex"));
        let o = cmd.args(&args).current_dir(dir.path()).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(expected) && stderr.contains("standard output is not supported"),
            "{args:?}: {stderr}"
        );
        assert!(o.stdout.is_empty(), "{args:?}");
        assert!(!dir.path().join("-").exists(), "{args:?}");
        assert!(!std::path::Path::new(out).exists(), "{args:?}");
    }
}

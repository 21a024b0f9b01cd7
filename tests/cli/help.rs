//! `--help` for every command, and clap's usage errors exiting with 2.

use crate::support::*;

#[test]
fn every_command_has_help_with_an_example() {
    for cmd in [
        "info", "check", "run", "texture", "preview", "schema", "presets",
    ] {
        let out = solidtex(&[cmd, "--help"]);
        out.assert_ok();
        assert!(
            out.stdout.contains("Example"),
            "{cmd} --help has no example:\n{}",
            out.stdout
        );
        assert!(
            out.stdout.contains(&format!("solidtex {cmd}")),
            "{cmd} --help:\n{}",
            out.stdout
        );
    }
    let out = solidtex(&["--help"]);
    out.assert_ok();
    assert!(out.stdout.contains("Exit codes: 0"));
}

#[test]
fn usage_errors_exit_2() {
    let cases: [&[&str]; 5] = [
        &[],
        &["frobnicate"],
        &["run", "check_only", CUBE],
        &["info"],
        &["run", "check_only", CUBE, "-o", "x.stl", "-q", "-v"],
    ];
    for args in cases {
        let out = solidtex(args);
        assert_eq!(out.code, 2, "{args:?}: {}", out.stderr);
        assert!(
            out.stderr.to_lowercase().contains("usage"),
            "{args:?}: {}",
            out.stderr
        );
    }
    assert!(!repo("x.stl").exists());
}

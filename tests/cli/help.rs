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

#[test]
fn example_commands_are_not_wrapped() {
    // clap wraps long help lines when stdout is not a terminal; a wrapped example pasted into a
    // shell runs its tail as a second command. Every example line must start a command.
    // (The commands' own help has prose between its examples; the main help lists commands.)
    for args in [&["--help"][..]] {
        let out = solidtex(args);
        out.assert_ok();
        let examples = out.stdout.split_once("Examples:").map_or("", |(_, e)| e);
        let lines: Vec<&str> = examples.lines().filter(|l| !l.trim().is_empty()).collect();
        assert!(!lines.is_empty(), "{args:?}: no examples");
        for l in lines {
            let l = l.trim_start();
            assert!(
                l.starts_with("solidtex ") || l.starts_with("$ solidtex ") || l.starts_with('#'),
                "{args:?}: example line {l:?} does not start a command"
            );
        }
    }
}

/// No example in any command's help writes over a file it reads: the value of `-o` / `--output`
/// appears nowhere else on its line (the input, a pipeline or a report).
#[test]
fn no_help_example_writes_over_its_input() {
    let mut checked = 0;
    for cmd in [
        "info", "check", "run", "texture", "preview", "schema", "presets",
    ] {
        let out = solidtex(&[cmd, "--help"]);
        out.assert_ok();
        for line in out.stdout.lines() {
            let line = line.trim_start().trim_start_matches("$ ");
            if !line.starts_with("solidtex ") {
                continue;
            }
            let words: Vec<&str> = line.split_whitespace().collect();
            for (i, w) in words.iter().enumerate() {
                if (*w == "-o" || *w == "--output") && i + 1 < words.len() {
                    let target = words[i + 1];
                    let clash = words
                        .iter()
                        .enumerate()
                        .any(|(j, other)| j != i + 1 && *other == target);
                    assert!(!clash, "{cmd} --help: {line:?} writes over {target}");
                    checked += 1;
                }
            }
        }
    }
    // The texture, run and preview examples write files.
    assert!(checked >= 5, "only {checked} examples with -o found");
}

/// `solidtex help --help` and `solidtex help run --help` were clap usage errors (exit 2,
/// "unrecognized subcommand '--help'") where every command takes `--help`.
#[test]
fn help_takes_help_too() {
    let out = solidtex(&["help", "--help"]);
    out.assert_ok();
    assert!(
        out.stdout.contains("solidtex help [COMMAND]"),
        "{}",
        out.stdout
    );
    let out = solidtex(&["help", "run", "-h"]);
    out.assert_ok();
    assert_eq!(out.stdout, solidtex(&["run", "--help"]).stdout);
    // Help on every command, both ways, the same text.
    for cmd in [
        "info", "check", "run", "texture", "preview", "schema", "presets",
    ] {
        assert_eq!(
            solidtex(&["help", cmd]).stdout,
            solidtex(&[cmd, "--help"]).stdout,
            "{cmd}"
        );
    }
}

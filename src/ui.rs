//! The only place that prints: results to stdout, diagnostics to stderr.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use std::io::Write;

/// Prints a result line (or block) to stdout.
pub fn out(text: &str) {
    let mut stdout = std::io::stdout().lock();
    // A closed pipe (`solidtex info x.stl | head`) is not an error worth a panic.
    let _ = writeln!(stdout, "{text}");
}

/// Prints `error: …` to stderr.
pub fn error(text: &str) {
    eprintln!("error: {text}");
}

/// Prints `warning: …` to stderr.
pub fn warning(text: &str) {
    eprintln!("warning: {text}");
}

/// Prints a diagnostic line to stderr.
pub fn note(text: &str) {
    eprintln!("{text}");
}

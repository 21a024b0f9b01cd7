//! The only place that prints: results to stdout, diagnostics to stderr.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use std::io::Write;

/// Prints a result line (or block) to stdout. A failed write (a full disk, `> /dev/full`, an I/O
/// error) is an error: a script must not take a truncated or missing result for an answer. A
/// closed pipe (`solidtex info x.stl | head`) is not: the reader has what it wanted.
pub fn out(text: &str) -> anyhow::Result<()> {
    let mut stdout = std::io::stdout().lock();
    match writeln!(stdout, "{text}").and_then(|()| stdout.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::Error::new(e).context("cannot write the result to standard output"))
        }
        _ => Ok(()),
    }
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

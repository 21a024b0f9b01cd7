//! The `solidtex` command line: parse arguments (clap), run one command, map the outcome to an
//! exit code: 0 success / print-ready, 1 check failed, 2 invalid input or usage.

mod cli;
mod commands;
mod config;
mod memory;
mod mesh_io;
mod presets;
mod progress;
mod texture_cli;
mod ui;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    #[cfg(unix)]
    signals::install();
    // clap prints usage errors itself and exits with 2 (and 0 for --help / --version).
    let cli = cli::Cli::parse_from(help_args(std::env::args_os().collect()));
    match commands::dispatch(cli) {
        Ok(outcome) => outcome.exit_code(),
        Err(error) => {
            ui::error(&format!("{error:#}"));
            ExitCode::from(commands::EXIT_INVALID)
        }
    }
}

/// clap's `help` subcommand takes command names only: `solidtex help --help` and `solidtex help
/// run --help` were usage errors ("unrecognized subcommand '--help'", exit 2) where every other
/// command accepts `--help`. A `--help`/`-h` after `help` is dropped (`help --help` becomes
/// `help help`).
fn help_args(mut args: Vec<std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    if args.get(1).is_some_and(|a| a == "help") {
        let before = args.len();
        let mut i = 0;
        args.retain(|a| {
            i += 1;
            i <= 2 || (a != "--help" && a != "-h")
        });
        if args.len() < before && args.len() == 2 {
            args.push("help".into());
        }
    }
    args
}

/// Signals that end a run: the unfinished output files are deleted first (audit13 A1, A8).
#[cfg(unix)]
mod signals {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGXFSZ};
    use signal_hook::iterator::Signals;
    use signal_hook::low_level::{emulate_default_handler, signal_name};
    use solidtex_mesh::atomic_file::abandon_unfinished_writes;

    use crate::ui;

    /// On SIGINT, SIGTERM or SIGHUP a thread deletes the temporary files of the writes in
    /// progress, says so in one line and ends the process by the signal's default action, so
    /// the parent sees the signal (status 128 + its number in a shell, and a shell loop stops
    /// at Ctrl-C as it does for any command). SIGXFSZ (a file-size limit, `ulimit -f`) is caught
    /// and ignored: the write that passes the limit then fails with EFBIG, an ordinary write
    /// error (message, exit status 2, temporary deleted) instead of a kill without a word.
    pub fn install() {
        // Installing fails only if the process is out of file descriptors; the default
        // actions then stay, which is how solidtex behaved before.
        let Ok(mut signals) = Signals::new([SIGINT, SIGTERM, SIGHUP, SIGXFSZ]) else {
            return;
        };
        std::thread::spawn(move || {
            for signal in signals.forever() {
                if signal == SIGXFSZ {
                    continue;
                }
                let name = signal_name(signal).unwrap_or("a signal");
                let unfinished = abandon_unfinished_writes();
                if unfinished.is_empty() {
                    ui::note(&format!("stopped by {name}"));
                } else {
                    let names: Vec<String> =
                        unfinished.iter().map(|p| p.display().to_string()).collect();
                    ui::note(&format!(
                        "stopped by {name}: {} not written (the unfinished file was deleted)",
                        names.join(", ")
                    ));
                }
                let _ = emulate_default_handler(signal);
                // Not reached unless the default action could not be restored.
                std::process::exit(128 + signal);
            }
        });
    }
}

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
    // clap prints usage errors itself and exits with 2 (and 0 for --help / --version).
    let cli = cli::Cli::parse();
    match commands::dispatch(cli) {
        Ok(outcome) => outcome.exit_code(),
        Err(error) => {
            ui::error(&format!("{error:#}"));
            ExitCode::from(commands::EXIT_INVALID)
        }
    }
}

//! One module per command; each returns an [`Outcome`] or an error (exit 2).

mod check;
mod info;
mod presets;
mod preview;
mod run;
mod schema;
mod texture;

use std::process::ExitCode;

use crate::cli::{Cli, Command};

/// Exit code of a mesh that is not print-ready.
pub const EXIT_CHECK_FAILED: u8 = 1;
/// Exit code of invalid input or usage (also clap's own).
pub const EXIT_INVALID: u8 = 2;

/// How a command ended, when it did not fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Done (or print-ready).
    Success,
    /// A check found the mesh not print-ready.
    CheckFailed,
}

impl Outcome {
    /// The process exit code.
    pub fn exit_code(self) -> ExitCode {
        match self {
            Outcome::Success => ExitCode::SUCCESS,
            Outcome::CheckFailed => ExitCode::from(EXIT_CHECK_FAILED),
        }
    }
}

/// Runs the chosen command.
pub fn dispatch(cli: Cli) -> anyhow::Result<Outcome> {
    match cli.command {
        Command::Info(args) => info::run(&args),
        Command::Check(args) => check::run(&args),
        Command::Run(args) => run::run(args),
        Command::Preview(args) => preview::run(&args),
        Command::Texture(args) => texture::run(*args),
        Command::Schema(args) => schema::run(&args),
        Command::Presets(args) => presets::run(&args),
    }
}

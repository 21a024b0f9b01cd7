//! Step two of argument handling: raw [`RunArgs`](crate::cli::RunArgs) → a checked
//! [`RunConfig`]. Everything that can be refused without reading a mesh is refused here.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use solidtex_pipeline::Budget;
use solidtex_stl::StlFormat;

use crate::cli::RunArgs;
use crate::presets;

/// Where the pipeline comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PipelineSource {
    /// A JSON file.
    File(PathBuf),
    /// A preset embedded in the binary.
    Preset(&'static str),
}

impl PipelineSource {
    /// How to name the pipeline in messages and reports.
    pub fn label(&self) -> String {
        match self {
            PipelineSource::File(p) => p.display().to_string(),
            PipelineSource::Preset(name) => format!("preset {name}"),
        }
    }

    /// The pipeline's JSON text.
    pub fn text(&self) -> Result<String> {
        match self {
            PipelineSource::File(p) => std::fs::read_to_string(p)
                .with_context(|| format!("cannot read pipeline file {}", p.display())),
            PipelineSource::Preset(name) => Ok(presets::find(name).unwrap_or_default().to_owned()),
        }
    }
}

/// How much the run prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verbosity {
    /// Errors only.
    Quiet,
    /// Warnings, errors and progress bars on a terminal.
    Normal,
    /// Also one line per stage.
    Verbose,
}

/// A checked `solidtex run` configuration.
#[derive(Debug)]
pub struct RunConfig {
    pub pipeline: PipelineSource,
    pub input: PathBuf,
    pub output: PathBuf,
    pub format: StlFormat,
    pub report: Option<PathBuf>,
    pub overrides: Vec<String>,
    pub budget: Budget,
    pub verbosity: Verbosity,
}

impl RunConfig {
    /// Resolves the pipeline source, the output format and refuses overwriting the input.
    pub fn from_args(args: RunArgs) -> Result<RunConfig> {
        let pipeline = resolve_pipeline(&args.pipeline)?;
        let format = output_format(&args.output, args.ascii)?;
        if same_file(&args.input, &args.output) {
            bail!(
                "refusing to write the output over the input file {} (give another -o OUTPUT)",
                args.input.display()
            );
        }
        if let Some(report) = &args.report {
            for (what, other) in [("input", &args.input), ("output", &args.output)] {
                if same_file(other, report) {
                    bail!(
                        "the report {} would overwrite the {what} file",
                        report.display()
                    );
                }
            }
        }
        let verbosity = match (args.quiet, args.verbose) {
            (true, _) => Verbosity::Quiet,
            (false, true) => Verbosity::Verbose,
            (false, false) => Verbosity::Normal,
        };
        if args.max_triangles == 0 {
            bail!("--max-triangles must be at least 1");
        }
        Ok(RunConfig {
            pipeline,
            input: args.input,
            output: args.output,
            format,
            report: args.report,
            overrides: args.set,
            budget: Budget {
                max_triangles: args.max_triangles,
            },
            verbosity,
        })
    }
}

/// A path to an existing file, else a preset name, else an error listing the presets.
fn resolve_pipeline(arg: &str) -> Result<PipelineSource> {
    let path = Path::new(arg);
    if path.is_dir() {
        bail!("cannot read pipeline file {arg}: it is a directory");
    }
    // Any other existing path (a file, or a pipe such as /dev/stdin) is read as a file.
    if path.exists() {
        return Ok(PipelineSource::File(path.to_owned()));
    }
    if let Some((name, _)) = presets::PRESETS.iter().find(|(n, _)| *n == arg) {
        return Ok(PipelineSource::Preset(name));
    }
    let looks_like_path = arg.ends_with(".json") || arg.contains(['/', '\\']);
    if looks_like_path {
        bail!(
            "cannot read pipeline file {arg}: no such file (known presets: {})",
            presets::names()
        );
    }
    bail!(
        "unknown preset `{arg}` and no such file; known presets: {} (or give a path to a .json file)",
        presets::names()
    )
}

/// The STL encoding for `output`: `.stl` is binary unless `--ascii`.
fn output_format(output: &Path, ascii: bool) -> Result<StlFormat> {
    let ext = output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("stl") if ascii => Ok(StlFormat::Ascii),
        Some("stl") => Ok(StlFormat::Binary),
        Some(other) => bail!(
            "cannot write {}: unsupported output format `.{other}` (supported: .stl)",
            output.display()
        ),
        None => bail!(
            "cannot write {}: give the output an .stl extension",
            output.display()
        ),
    }
}

/// Whether `a` and `b` name the same file: same canonical path, or (on Unix) the same inode, so
/// symlinks, `./` prefixes and hard links are all caught. Neither need exist.
pub fn same_file(a: &Path, b: &Path) -> bool {
    if let (Some(ca), Some(cb)) = (canonical_target(a), canonical_target(b))
        && ca == cb
    {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return ma.dev() == mb.dev() && ma.ino() == mb.ino();
        }
    }
    false
}

/// The canonical path `p` would have: canonical parent + file name when `p` does not exist yet.
fn canonical_target(p: &Path) -> Option<PathBuf> {
    if let Ok(c) = p.canonicalize() {
        return Some(c);
    }
    let name = p.file_name()?;
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.canonicalize().ok()?,
        _ => std::env::current_dir().ok()?,
    };
    Some(parent.join(name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_formats_come_from_the_extension() {
        assert_eq!(
            output_format(Path::new("a.stl"), false).unwrap(),
            StlFormat::Binary
        );
        assert_eq!(
            output_format(Path::new("a.STL"), true).unwrap(),
            StlFormat::Ascii
        );
        assert!(
            output_format(Path::new("a.obj"), false)
                .unwrap_err()
                .to_string()
                .contains(".obj")
        );
        assert!(output_format(Path::new("a"), false).is_err());
    }

    #[test]
    fn same_file_sees_through_relative_paths() {
        let here = Path::new("Cargo.toml");
        assert!(same_file(here, Path::new("./Cargo.toml")));
        assert!(same_file(
            here,
            &std::env::current_dir().unwrap().join("src/../Cargo.toml")
        ));
        assert!(!same_file(here, Path::new("does-not-exist.stl")));
    }
}

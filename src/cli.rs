//! Raw command-line arguments (clap derive). Checked and resolved into a configuration by
//! [`crate::config`].

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use solidtex_pipeline::DEFAULT_MAX_TRIANGLES;

/// Put procedural macro-textures onto STL meshes for 3D printing, and write print-ready meshes.
#[derive(Debug, Parser)]
#[command(name = "solidtex", version, propagate_version = true, after_help = MAIN_EXAMPLES)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

const MAIN_EXAMPLES: &str = "\
Exit codes: 0 success (or print-ready), 1 check failed (not print-ready), 2 invalid input or usage.

Examples:
  solidtex info part.stl
  solidtex check part.stl --json
  solidtex run place_on_bed part.stl -o placed.stl --report report.json
  solidtex presets";

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Describe a mesh: counts, size, area, volume, topology, edge lengths.
    #[command(after_help = INFO_EXAMPLES)]
    Info(InfoArgs),
    /// Check that a mesh is print-ready (exit 0) or say why not (exit 1).
    #[command(after_help = CHECK_EXAMPLES)]
    Check(CheckArgs),
    /// Run a pipeline (a JSON file or a preset name) on a mesh and write the result.
    #[command(after_help = RUN_EXAMPLES)]
    Run(RunArgs),
    /// Print the JSON Schema of the pipeline format.
    #[command(after_help = SCHEMA_EXAMPLES)]
    Schema(SchemaArgs),
    /// List the pipelines shipped inside the binary, or print one.
    #[command(after_help = PRESETS_EXAMPLES)]
    Presets(PresetsArgs),
}

const INFO_EXAMPLES: &str = "\
Example:
  $ solidtex info fixtures/cube20_grid.stl
  prints triangles, vertices after weld, bounding box, area (mm²), volume (mm³), components,
  open / non-manifold edges, non-manifold vertices, degenerate and duplicate triangles, winding and
  edge-length statistics.
  $ solidtex info fixtures/cube20_grid.stl --json | jq .watertight
  true";

const CHECK_EXAMPLES: &str = "\
Print-ready means: watertight, edge- and vertex-manifold, consistently oriented, outward (positive
volume), no degenerate or duplicate triangles, no self-intersections.

Example:
  $ solidtex check fixtures/cube20_grid.stl
  fixtures/cube20_grid.stl: print-ready
  $ solidtex check fixtures/defects/bad_open.stl --json | jq .reasons
  exit code 1, and the reasons as a JSON array";

const RUN_EXAMPLES: &str = "\
PIPELINE is a path to a .json file or the name of a preset (see `solidtex presets`).
The output is written (atomically) only if every stage succeeded; a failed check stage exits 1
and writes nothing. The input file is never overwritten.

Example:
  $ solidtex run place_on_bed fixtures/cube20_grid.stl -o placed.stl --report report.json -v
  $ solidtex run my_pipeline.json part.stl -o out.stl --set 'stages[0].degrees=[90, 0, 0]'
  $ solidtex run pipelines/check_only.json part.stl -o copy.stl --ascii";

const SCHEMA_EXAMPLES: &str = "\
Example:
  $ solidtex schema > pipeline.schema.json
  then put \"$schema\": \"pipeline.schema.json\" in a pipeline file to get completion and
  validation in editors.";

const PRESETS_EXAMPLES: &str = "\
Example:
  $ solidtex presets
  $ solidtex presets place_on_bed > my_pipeline.json    # start your own from a preset";

/// `solidtex info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The STL file (binary or ASCII).
    pub file: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `solidtex check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The STL file (binary or ASCII).
    pub file: PathBuf,
    /// Print one JSON object (with "print_ready" and "reasons") instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `solidtex run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Pipeline: a .json file, or the name of a preset.
    pub pipeline: String,
    /// The input STL file.
    pub input: PathBuf,
    /// The output file (.stl; binary unless --ascii).
    #[arg(short, long, value_name = "OUTPUT")]
    pub output: PathBuf,
    /// Also write a JSON report: input summary, per-stage metrics and timing, output summary.
    #[arg(long, value_name = "REPORT.json")]
    pub report: Option<PathBuf>,
    /// Override one pipeline value, e.g. --set stages[1].pattern.height=0.8 (VALUE is JSON, or a
    /// plain string). Repeatable; validated like the file.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub set: Vec<String>,
    /// Write ASCII STL instead of binary.
    #[arg(long)]
    pub ascii: bool,
    /// Refuse plans whose estimated triangle count after any stage exceeds this.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_TRIANGLES)]
    pub max_triangles: u64,
    /// Print nothing but errors.
    #[arg(short, long)]
    pub quiet: bool,
    /// Print a one-line summary per stage.
    #[arg(short, long, conflicts_with = "quiet")]
    pub verbose: bool,
}

/// `solidtex schema`.
#[derive(Debug, Args)]
pub struct SchemaArgs {}

/// `solidtex presets`.
#[derive(Debug, Args)]
pub struct PresetsArgs {
    /// Print this preset's JSON instead of the list.
    pub name: Option<String>,
}

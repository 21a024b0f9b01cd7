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
  solidtex texture part.stl -o textured.3mf --pattern scales --preview look.png
  solidtex info part.3mf
  solidtex check part.stl --json
  solidtex run place_on_bed part.stl -o placed.stl --report report.json
  solidtex preview part.stl -o part.png --view front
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
    /// One command to a print-ready file: texture a mesh with automatically chosen parameters.
    #[command(after_help = crate::texture_cli::TEXTURE_EXAMPLES)]
    Texture(Box<crate::texture_cli::TextureArgs>),
    /// Run a pipeline (a JSON file or a preset name) on a mesh and write the result.
    #[command(after_help = RUN_EXAMPLES)]
    Run(RunArgs),
    /// Render a mesh to a PNG picture (shaded, curvature or displacement colour).
    #[command(after_help = PREVIEW_EXAMPLES)]
    Preview(PreviewCmdArgs),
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
PIPELINE is a path to a .json file, the name of a preset (see `solidtex presets`), or `-` to read
it from standard input (not together with an input mesh `-`).
The output is written (atomically) only if every stage succeeded; a failed check stage exits 1
and writes nothing. The input file is never overwritten.

Example:
  $ solidtex run place_on_bed fixtures/cube20_grid.stl -o placed.stl --report report.json -v
  $ solidtex run my_pipeline.json part.stl -o out.stl --set 'stages[0].bed_center=[125, 105]'
  $ solidtex run pipelines/check_only.json part.stl -o copy.stl --ascii
  $ solidtex run texture_dots fixtures/cube20_grid.stl -o cube_dots.3mf --preview cube_dots.png
  $ solidtex run study_large_dimples fixtures/part_170x85x30.stl -o big.3mf --dry-run -v

Input and output may be STL (binary or ASCII) or 3MF (by the extension .3mf; written with unit
millimetre).";

const PREVIEW_EXAMPLES: &str = "\
A software z-buffer rendering (orthographic, two lights), fitted to the mesh. Z is up.

Views: iso (default), front (from -Y), back, left (from -X), right, top (from +Z), bottom.
Colours: shade (default; uniform), curvature (mean curvature: blue concave, red convex),
displacement (signed distance to the --reference mesh, e.g. the untextured part).

Example:
  $ solidtex preview fixtures/cube20_grid.stl -o cube.png
  $ solidtex preview textured.3mf -o top.png --view top --size 600x450 --color curvature
  $ solidtex preview textured.stl -o relief.png --color displacement --reference part.stl";

const SCHEMA_EXAMPLES: &str = "\
Example:
  $ solidtex schema > pipeline.schema.json
  then put \"$schema\": \"pipeline.schema.json\" in a pipeline file to get completion and
  validation in editors.
The schema checks names, types, at least one stage and every parameter's range (a bound that
depends on another field at its widest); combinations of values are checked by solidtex itself:
`solidtex run PIPELINE IN -o OUT --dry-run` checks everything without running.";

const PRESETS_EXAMPLES: &str = "\
Example:
  $ solidtex presets
  $ solidtex presets place_on_bed > my_pipeline.json    # start your own from a preset";

/// `solidtex info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The mesh file: STL (binary or ASCII) or 3MF; `-` reads it from standard input.
    pub file: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `solidtex check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The mesh file: STL (binary or ASCII) or 3MF; `-` reads it from standard input.
    pub file: PathBuf,
    /// Print one JSON object (with "print_ready" and "reasons") instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `solidtex run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Pipeline: a .json file, the name of a preset, or `-` for standard input.
    pub pipeline: String,
    /// The input mesh: STL (binary or ASCII) or 3MF; `-` reads it from standard input.
    pub input: PathBuf,
    /// The output file: .stl (binary unless --ascii) or .3mf.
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
    /// Also render the result to a PNG picture.
    #[command(flatten)]
    pub preview: PreviewArgs,
    /// Refuse plans whose estimated triangle count after any stage exceeds this.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_TRIANGLES)]
    pub max_triangles: u64,
    /// Validate the pipeline, read the input and check the size estimate, then stop: run
    /// nothing, write nothing (the output directories are checked by their permissions only,
    /// without the probe file a real run creates). With -v, prints the estimate after each stage.
    #[arg(long)]
    pub dry_run: bool,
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

/// `--preview FILE.png` and how to render it (on `run` and `texture`).
#[derive(Debug, Args, Default)]
pub struct PreviewArgs {
    /// Also render the result to this PNG file (written only if the output is).
    #[arg(long, value_name = "FILE.png")]
    pub preview: Option<PathBuf>,
    /// View of the --preview picture: iso, front, back, left, right, top, bottom. Default iso.
    #[arg(long, value_name = "VIEW")]
    pub preview_view: Option<String>,
    /// Size of the --preview picture, WIDTHxHEIGHT pixels. Default 1200x900.
    #[arg(long, value_name = "WxH")]
    pub preview_size: Option<String>,
    /// Colour of the --preview picture: shade or curvature. Default shade.
    #[arg(long, value_name = "MODE")]
    pub preview_color: Option<String>,
}

/// `solidtex preview`.
#[derive(Debug, Args)]
pub struct PreviewCmdArgs {
    /// The mesh file: STL (binary or ASCII) or 3MF; `-` reads it from standard input.
    pub mesh: PathBuf,
    /// The PNG file to write.
    #[arg(short, long, value_name = "FILE.png")]
    pub output: PathBuf,
    /// iso, front, back, left, right, top or bottom. Default iso.
    #[arg(long)]
    pub view: Option<String>,
    /// Image size, WIDTHxHEIGHT pixels (16 to 8192 each). Default 1200x900.
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// shade, curvature or displacement (needs --reference). Default shade.
    #[arg(long, value_name = "MODE")]
    pub color: Option<String>,
    /// Reference mesh for `--color displacement`: colour is the signed distance from it (mm).
    #[arg(long, value_name = "MESH")]
    pub reference: Option<PathBuf>,
    /// Print nothing but errors (the "wrote …" line and the colour scale are left out).
    #[arg(short, long)]
    pub quiet: bool,
}

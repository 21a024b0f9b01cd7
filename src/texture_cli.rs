//! Raw arguments of `solidtex texture` and their translation into a pattern JSON document and
//! automatic-parameter inputs. The choices themselves are made by
//! [`solidtex_pipeline::auto`].

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde_json::{Map, Value, json};
use solidtex_mesh::params::InvalidParam;
use solidtex_pipeline::DEFAULT_MAX_TRIANGLES;
use solidtex_pipeline::auto::{AutoParams, Process};

use crate::cli::PreviewArgs;

pub const TEXTURE_EXAMPLES: &str = "\
Builds and runs the pipeline repair → remesh → texture → decimate → check, choosing
  - the remesh edge length: 0.22 × the pattern's smallest feature (just under the quarter the
    texture needs), never finer than half the process's lateral resolution, at most 1 mm; then
    fitted to the part: trial remeshes at smaller lengths while the remesh moves the surface by
    more than 25 % of the relief (fine teeth, a small knob), within --max-triangles; a part
    that no automatic length keeps is warned about with the --edge-length that would, and
    refused (without --force) when the loss is the whole relief. --edge-length skips all this;
  - the decimation tolerance: 2 % of the relief, at most half a layer height;
  - for wood, whose rings are circles about the frame's Z axis: that axis through the part's
    bounding-box centre (x, y), not the world origin; -p frame='{\"origin\": [X, Y, 0]}' puts
    it elsewhere (any pattern takes a frame; the others stay in the world frame);
prints what it chose, warns when the process cannot reproduce the texture (features finer than
2 nozzle widths / laser spots, relief below one layer), refuses before any work a pattern the
mesh cannot carry (smallest feature under a quarter of the edge length, relief over 10× the
smallest feature or over half the part; --force textures anyway), and writes OUTPUT (.stl or
.3mf) only if the result is print-ready. --print-pipeline prints the equivalent pipeline JSON
(fitted to the part, which it reads) and exits: save it and use `solidtex run` to go further.

Every face is textured except those on the print bed: bores, mating faces and threads get the
relief too (the pulley's 5 mm bore with 0.5 mm dots narrows to about 4 mm). --keep-holes MM
keeps every bore, slot, groove or thread narrower than MM plain, its mouth included (the
texture around the rim moves along the wall or away from it, never over the opening;
--keep-holes 6 for that bore; the texture stage's `mask.gap_below`). For other regions, save the pipeline with
--print-pipeline and add a `mask` to its texture stage (box, facing, half_space, z_range;
docs/textures.md, section Masks).

A raised texture stops --min-gap short of a facing part of the surface (a slot's other wall,
a second body): by default the process's lateral resolution (0.4 mm for fff; 0.1 × the
pattern's largest displacement if that is wider: max |f|, half the height of a pattern that
goes both in and out such as scales), as a narrower clearance fuses in the print. A gap
the part already has narrower than that stays as it is (the faces across it stay plain). Near
a slot's rim, floor and open ends the walls can still come closer (a 0.4 mm slot with 4 mm
dots: 0.15 mm) and the top face's texture overhangs its mouth: --keep-holes keeps its walls
plain and the texture around its rim from leaning over the opening.

Patterns, what --size and --height mean for each, and their defaults (mm):
  scales   size = sphere radius (3),     height (0.6)
  dots     size = diameter (4),          height (0.5),  spacing (1.25 × size)
  dimples  size = mean diameter (5),     depth (0.5),   spacing (1.4 × size), jitter (0.3 × size)
  wood     size = ring spacing (3),      depth (0.4),   width (0.4 × size)
  marble   size = vein spacing (4),      depth (0.5)
  noise    size = feature size (4),      height = 2 × amplitude (0.8)
  knurl    size = pitch (2),             depth (0.4)
  cells    size = cell size (4),         depth (0.4)
--height and --depth are the same thing (the relief). Any other field of the pattern (see
docs/textures.md or `solidtex schema`): -p FIELD=VALUE, or the whole pattern with --pattern-json.

Processes (layer height / lateral resolution, mm): fff 0.2 / 0.4 nozzle (default),
sls 0.1 / 0.3 laser spot, polyjet 0.016 / 0.042 voxel, sla 0.05 / 0.14 laser spot;
--layer-height and --nozzle override either value.

Examples:
  $ solidtex texture part.stl -o part_scales.3mf --pattern scales --size 3 --height 0.6
  $ solidtex texture part.stl -o part_dots.stl --pattern dots --size 4 --height 0.5 --process polyjet
  $ solidtex texture pulley.stl -o pulley_dots.stl --pattern dots --size 4 --height 0.5 --keep-holes 6
  $ solidtex texture part.3mf -o marble.3mf --pattern marble -p yaw=30 --preview marble.png
  $ solidtex texture part.stl -o out.stl --pattern-json '{\"kind\": \"cells\", \"cell_size\": 5,
        \"depth\": 0.5}'
  $ solidtex texture part.stl -o out.stl --pattern wood --print-pipeline > wood.json
  $ solidtex run wood.json part.stl -o out.stl";

/// `solidtex texture`.
#[derive(Debug, Args)]
#[command(group = clap::ArgGroup::new("what").required(true).args(["pattern", "pattern_json"]))]
pub struct TextureArgs {
    /// The input mesh: STL (binary or ASCII) or 3MF; `-` reads it from standard input.
    pub input: PathBuf,
    /// The output file: .stl (binary unless --ascii) or .3mf. Not needed with --print-pipeline.
    #[arg(
        short,
        long,
        value_name = "OUTPUT",
        required_unless_present = "print_pipeline"
    )]
    pub output: Option<PathBuf>,
    /// The pattern: scales, dots, dimples, wood, marble, noise, knurl or cells.
    #[arg(long, value_name = "KIND")]
    pub pattern: Option<String>,
    /// The whole pattern as JSON, e.g. '{"kind": "scales", "size": 2, "height": 0.5}'.
    #[arg(long, value_name = "JSON", conflicts_with_all = ["pattern", "size", "height", "depth", "spacing", "param"])]
    pub pattern_json: Option<String>,
    /// The pattern's main size in mm (see the table below).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub size: Option<f64>,
    /// The relief in mm: height of scales and dots, depth of grooves and dimples.
    #[arg(
        long,
        value_name = "MM",
        conflicts_with = "depth",
        allow_negative_numbers = true
    )]
    pub height: Option<f64>,
    /// Same as --height.
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub depth: Option<f64>,
    /// Centre distance of dots and dimples in mm; for wood and marble the same as --size.
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub spacing: Option<f64>,
    /// Any other pattern field, FIELD=VALUE (VALUE is JSON). Repeatable.
    #[arg(short = 'p', long = "param", value_name = "FIELD=VALUE")]
    pub param: Vec<String>,
    /// Print process: fff, sls, polyjet or sla.
    #[arg(long, value_name = "PROCESS", default_value = "fff")]
    pub process: String,
    /// Layer height in mm (overrides the process's).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub layer_height: Option<f64>,
    /// Nozzle width / lateral resolution in mm (overrides the process's).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub nozzle: Option<f64>,
    /// Remesh edge length in mm instead of the automatic choice (no trial remeshes).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub edge_length: Option<f64>,
    /// Decimation tolerance in mm instead of the automatic choice.
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub tolerance: Option<f64>,
    /// Leave out the repair stage (for inputs known to be clean: an open, non-manifold,
    /// inside-out or self-crossing input is then refused before any work).
    #[arg(long)]
    pub no_repair: bool,
    /// Texture even a pattern the scale checks refuse (features finer than a quarter of the
    /// mesh's edges, a relief over 10× the smallest feature or over half the part): the refusal
    /// becomes a warning and the texture stage gets `"force": true`. Also a part whose details
    /// every automatic edge length loses by the whole relief.
    #[arg(long)]
    pub force: bool,
    /// Keep bores, slots, grooves and threads narrower than MM untextured, so they keep their
    /// size (the texture stage's `mask.gap_below`): surfaces facing another part of the surface
    /// across less than MM of air stay plain.
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub keep_holes: Option<f64>,
    /// Narrowest gap in mm a raised texture may leave to a facing part of the surface (the
    /// texture guard's `min_gap`). Default: the process's lateral resolution (0.4 mm for fff),
    /// or 0.1 × the pattern's largest displacement (max |f|) if that is wider.
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub min_gap: Option<f64>,
    /// Print the pipeline JSON that would run (accepted by `solidtex run`) and exit.
    #[arg(long)]
    pub print_pipeline: bool,
    /// Also write a JSON report: the choices, per-stage metrics and timing.
    #[arg(long, value_name = "REPORT.json")]
    pub report: Option<PathBuf>,
    /// Write ASCII STL instead of binary.
    #[arg(long)]
    pub ascii: bool,
    /// Also render the result to a PNG picture.
    #[command(flatten)]
    pub preview: PreviewArgs,
    /// Refuse when the estimated triangle count after any stage exceeds this.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_TRIANGLES)]
    pub max_triangles: u64,
    /// Print nothing but errors.
    #[arg(short, long)]
    pub quiet: bool,
    /// Print a one-line summary per stage.
    #[arg(short, long, conflicts_with = "quiet")]
    pub verbose: bool,
}

impl TextureArgs {
    /// The pattern as JSON: `--pattern-json` as given, or `--pattern` with its flags and the
    /// defaults of the table in the help.
    pub fn pattern_json(&self) -> Result<Value> {
        if let Some(text) = &self.pattern_json {
            // With the pipeline files' reader: a repeated key is refused, not silently the last.
            let v: Value = solidtex_pipeline::parse_json(text).context("--pattern-json")?;
            if !v.is_object() {
                bail!("--pattern-json must be a JSON object with a \"kind\", got {v}");
            }
            return Ok(v);
        }
        let kind = self
            .pattern
            .as_deref()
            .unwrap_or_default()
            .trim()
            .to_ascii_lowercase();
        let relief = self.height.or(self.depth);
        // Wood's and marble's size *is* their spacing: `--spacing` is then `--size` (so the
        // values derived from the size, wood's width, follow it), and the two may not disagree.
        let spacing_is_size = size_field(&kind) == Some("spacing");
        let size = match (self.size, self.spacing) {
            (Some(a), Some(b)) if spacing_is_size => bail!(
                "--size {a} and --spacing {b} both set the {kind} pattern's `spacing`: give one of them"
            ),
            (None, Some(b)) if spacing_is_size => Some(b),
            (a, _) => a,
        };
        let mut obj = defaults(&kind, size, relief)?;
        if let Some(s) = self.spacing
            && !spacing_is_size
        {
            if !obj.contains_key("spacing") {
                bail!(
                    "--spacing does not apply to pattern `{kind}` (dots, dimples, wood and marble take it)"
                );
            }
            obj.insert("spacing".into(), json!(s));
        }
        let mut seen: Vec<&str> = Vec::new();
        for assignment in &self.param {
            let (key, value) = assignment.split_once('=').with_context(|| {
                format!("-p {assignment}: expected FIELD=VALUE, e.g. -p seed=3")
            })?;
            let key = key.trim();
            if key.is_empty() || key == "kind" {
                bail!("-p {assignment}: give a pattern field other than `kind` (use --pattern)");
            }
            // Which of two values was meant would be a guess (audit25 F4: the last was kept).
            if seen.contains(&key) {
                bail!("-p {key}=… is given twice: give each pattern field once");
            }
            seen.push(key);
            // A field a flag has set already: which one wins would be a guess.
            let flags = [
                ("--size", self.size, size_field(&kind)),
                ("--height / --depth", relief, relief_field(&kind)),
                ("--spacing", self.spacing, Some("spacing")),
            ];
            for (flag, given, field) in flags {
                if let Some(v) = given
                    && field == Some(key)
                {
                    bail!(
                        "-p {assignment} and {flag} {v} both set the {kind} pattern's `{key}`: give one of them"
                    );
                }
            }
            // A bare word is a string (`-p profile=flat`).
            let value = serde_json::from_str(value.trim())
                .unwrap_or_else(|_| Value::String(value.trim().to_owned()));
            obj.insert(key.to_owned(), value);
        }
        Ok(Value::Object(obj))
    }

    /// Process profile and overrides → inputs of the automatic choices.
    pub fn auto_params(&self) -> Result<AutoParams> {
        let process: Process = self
            .process
            .parse()
            .map_err(|e: InvalidParam| anyhow::anyhow!("--process: {}", e.message))?;
        let mut profile = process.profile();
        if let Some(l) = self.layer_height {
            profile.layer_height = l;
        }
        if let Some(n) = self.nozzle {
            profile.lateral_resolution = n;
        }
        let check = |flag: &str, v: f64, max: f64| -> Result<()> {
            if !(v.is_finite() && v > 0.0 && v <= max) {
                bail!("{flag} must be in (0, {max}] mm, got {v}");
            }
            Ok(())
        };
        check("--layer-height", profile.layer_height, 2.0)?;
        check("--nozzle", profile.lateral_resolution, 5.0)?;
        if let Some(l) = self.edge_length {
            check("--edge-length", l, 1000.0)?;
        }
        if let Some(t) = self.tolerance {
            check("--tolerance", t, 100.0)?;
        }
        if let Some(g) = self.keep_holes {
            check("--keep-holes", g, 1000.0)?;
        }
        // 0 is the guard's own floor: gaps may close to nothing but crossings.
        if let Some(g) = self.min_gap
            && !(g.is_finite() && (0.0..=100.0).contains(&g))
        {
            bail!("--min-gap must be in [0, 100] mm, got {g}");
        }
        Ok(AutoParams {
            process: profile,
            edge_length: self.edge_length,
            tolerance: self.tolerance,
            repair: !self.no_repair,
            force: self.force,
            gap_below: self.keep_holes,
            min_gap: self.min_gap,
            // Known once the part is read (`commands::texture::fitted`).
            coordinate_spacing: 0.0,
        })
    }
}

/// The field of pattern `kind` that `--size` sets.
fn size_field(kind: &str) -> Option<&'static str> {
    Some(match kind {
        "scales" => "size",
        "dots" | "dimples" => "diameter",
        "wood" | "marble" => "spacing",
        "noise" => "feature_size",
        "knurl" => "pitch",
        "cells" => "cell_size",
        _ => return None,
    })
}

/// The field of pattern `kind` that `--height` / `--depth` sets.
fn relief_field(kind: &str) -> Option<&'static str> {
    Some(match kind {
        "scales" | "dots" => "height",
        "noise" => "amplitude",
        "dimples" | "wood" | "marble" | "knurl" | "cells" => "depth",
        _ => return None,
    })
}

/// The pattern kinds, as `--pattern` takes them.
const KINDS: [&str; 8] = [
    "scales", "dots", "dimples", "wood", "marble", "noise", "knurl", "cells",
];

/// The pattern object of `kind` with its defaults, `size` and `relief` (mm) applied.
fn defaults(kind: &str, size: Option<f64>, relief: Option<f64>) -> Result<Map<String, Value>> {
    if let Some(v) = size
        && !(v.is_finite() && v > 0.0)
    {
        bail!("--size must be a positive number of mm, got {v}");
    }
    // Only dots can be sunk with a negative height (scales take `-p concave=true`).
    if let Some(v) = relief
        && !(v.is_finite() && (v > 0.0 || (kind == "dots" && v < 0.0)))
    {
        bail!(
            "--height / --depth must be a positive number of mm (negative only for dots), got {v}"
        );
    }
    // Derived values rounded to a micrometre, so the printed pipeline reads `7.0`, not
    // `7.000000000000001`.
    let s = |d: f64| (size.unwrap_or(d) * 1e6).round() / 1e6;
    let h = |d: f64| relief.unwrap_or(d);
    let r = |x: f64| (x * 1e6).round() / 1e6;
    let v = match kind {
        "scales" => json!({"size": s(3.0), "height": h(0.6)}),
        "dots" => json!({"diameter": s(4.0), "height": h(0.5), "spacing": r(1.25 * s(4.0))}),
        "dimples" => json!({
            "diameter": s(5.0), "diameter_jitter": r(0.3 * s(5.0)), "depth": h(0.5),
            "spacing": r(1.4 * s(5.0))
        }),
        "wood" => json!({"spacing": s(3.0), "width": r(0.4 * s(3.0)), "depth": h(0.4)}),
        "marble" => json!({"spacing": s(4.0), "depth": h(0.5)}),
        "noise" => json!({"feature_size": s(4.0), "amplitude": r(0.5 * h(0.8))}),
        "knurl" => json!({"pitch": s(2.0), "depth": h(0.4)}),
        "cells" => json!({"cell_size": s(4.0), "depth": h(0.4)}),
        other => {
            let hint = solidtex_pipeline::closest_name(other, &KINDS)
                .map(|k| format!(" (did you mean `{k}`?)"))
                .unwrap_or_default();
            bail!(
                "--pattern: unknown pattern `{other}`{hint}, expected one of {}",
                KINDS.join(", ")
            )
        }
    };
    let mut obj = Map::new();
    obj.insert("kind".into(), json!(kind));
    if let Value::Object(fields) = v {
        obj.extend(fields);
    }
    Ok(obj)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pattern_has_defaults_and_the_flags_land_in_its_fields() {
        for kind in KINDS {
            let obj = defaults(kind, None, None).unwrap();
            assert_eq!(obj["kind"], kind);
            // The fields the flags set exist in every pattern.
            assert!(obj.contains_key(size_field(kind).unwrap()), "{kind}");
            assert!(obj.contains_key(relief_field(kind).unwrap()), "{kind}");
        }
        let e = defaults("dot", None, None).unwrap_err().to_string();
        assert!(e.contains("did you mean `dots`?"), "{e}");
        let obj = defaults("dots", Some(2.0), Some(0.3)).unwrap();
        assert_eq!(obj["diameter"], 2.0);
        assert_eq!(obj["spacing"], 2.5);
        assert_eq!(obj["height"], 0.3);
        assert_eq!(
            defaults("noise", None, Some(1.0)).unwrap()["amplitude"],
            0.5
        );
        assert!(defaults("paisley", None, None).is_err());
        assert!(defaults("scales", Some(-1.0), None).is_err());
    }

    /// `--spacing` on wood is its `--size`: the width follows, and both flags together are refused.
    #[test]
    fn spacing_is_the_size_of_wood_and_marble() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            args: TextureArgs,
        }
        let json = |flags: &str| {
            let argv = format!("t in.stl -o out.stl {flags}");
            Cli::try_parse_from(argv.split_whitespace())
                .expect("parsed")
                .args
                .pattern_json()
        };
        let by_spacing = json("--pattern wood --spacing 7").unwrap();
        assert_eq!(by_spacing, json("--pattern wood --size 7").unwrap());
        assert_eq!(by_spacing["width"], 2.8);
        let e = json("--pattern wood --size 3 --spacing 7")
            .unwrap_err()
            .to_string();
        assert!(e.contains("both set"), "{e}");
        assert_eq!(
            json("--pattern marble --spacing 6").unwrap()["spacing"],
            6.0
        );
        let e = json("--pattern knurl --spacing 7").unwrap_err().to_string();
        assert!(e.contains("dots, dimples, wood and marble"), "{e}");
        assert_eq!(json("--pattern dots --spacing 6").unwrap()["spacing"], 6.0);
    }
}

//! Step two of argument handling: raw [`RunArgs`](crate::cli::RunArgs) → a checked
//! [`RunConfig`]. Everything that can be refused without reading a mesh is refused here.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use solidtex_mesh::params::{InvalidParam, Validate};
use solidtex_pipeline::Budget;
use solidtex_preview::{ColorMode, PreviewParams, parse_size};

use crate::cli::{PreviewArgs, RunArgs};
use crate::mesh_io::{MeshFormat, STDIN, output_format};
use crate::presets;

/// Where the pipeline comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PipelineSource {
    /// A JSON file.
    File(PathBuf),
    /// A preset embedded in the binary.
    Preset(&'static str),
    /// A pipeline built by `solidtex texture` (its JSON text).
    Generated(String),
    /// Standard input (`-`), e.g. `solidtex texture … --print-pipeline | solidtex run - …`.
    Stdin,
}

impl PipelineSource {
    /// How to name the pipeline in messages and reports.
    pub fn label(&self) -> String {
        match self {
            PipelineSource::File(p) => p.display().to_string(),
            PipelineSource::Preset(name) => format!("preset {name}"),
            PipelineSource::Generated(_) => "texture".to_owned(),
            PipelineSource::Stdin => "(standard input)".to_owned(),
        }
    }

    /// The pipeline's JSON text.
    pub fn text(&self) -> Result<String> {
        match self {
            PipelineSource::File(p) => {
                let bytes = std::fs::read(p)
                    .with_context(|| format!("cannot read pipeline file {}", p.display()))?;
                let mesh_like = crate::mesh_io::is_3mf(p)
                    || p.extension().is_some_and(|e| e.eq_ignore_ascii_case("stl"));
                pipeline_text(bytes).with_context(|| {
                    // A mesh where the pipeline goes: the arguments in the wrong order (audit25
                    // F7: `run part.stl part.stl` was told the text is not UTF-8).
                    let hint = if mesh_like {
                        " (it looks like a mesh: the usage is `solidtex run PIPELINE INPUT -o \
                         OUTPUT`, the pipeline a JSON file or a preset name first)"
                    } else {
                        ""
                    };
                    format!("cannot read pipeline file {}{hint}", p.display())
                })
            }
            PipelineSource::Preset(name) => Ok(presets::find(name).unwrap_or_default().to_owned()),
            PipelineSource::Generated(text) => Ok(text.clone()),
            PipelineSource::Stdin => {
                use std::io::{IsTerminal, Read};
                let mut stdin = std::io::stdin();
                if stdin.is_terminal() {
                    bail!(
                        "the pipeline `-` means standard input, which is a terminal: pipe the JSON in (e.g. `solidtex texture part.stl --pattern dots --print-pipeline | solidtex run - part.stl -o out.stl`) or give a file"
                    );
                }
                let mut bytes = Vec::new();
                stdin
                    .read_to_end(&mut bytes)
                    .context("cannot read the pipeline from standard input")?;
                pipeline_text(bytes).context("cannot read the pipeline from standard input")
            }
        }
    }
}

/// A pipeline file's bytes as text. JSON is UTF-8 (a leading byte-order mark is skipped by the
/// parser); a file saved as UTF-16 (Windows "Unicode") is named as such rather than failing as
/// invalid UTF-8 or, without a byte-order mark, as a JSON syntax error at its first NUL byte.
fn pipeline_text(bytes: Vec<u8>) -> Result<String> {
    let utf16 = match bytes.as_slice() {
        [0xFF, 0xFE, ..] => Some("UTF-16 little-endian (byte-order mark FF FE)"),
        [0xFE, 0xFF, ..] => Some("UTF-16 big-endian (byte-order mark FE FF)"),
        // ASCII JSON in UTF-16 without a mark: every other byte is zero.
        [a, 0, ..] if *a != 0 => Some("UTF-16 little-endian (no byte-order mark)"),
        [0, b, ..] if *b != 0 => Some("UTF-16 big-endian (no byte-order mark)"),
        _ => None,
    };
    if let Some(encoding) = utf16 {
        bail!("the text is {encoding}, not UTF-8: save the pipeline as UTF-8");
    }
    String::from_utf8(bytes).map_err(|e| {
        anyhow::anyhow!(
            "the text is not UTF-8 (invalid byte 0x{:02X} at offset {}): save the pipeline as \
             UTF-8",
            e.as_bytes()[e.utf8_error().valid_up_to()],
            e.utf8_error().valid_up_to()
        )
    })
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
    pub format: MeshFormat,
    pub report: Option<PathBuf>,
    pub preview: Option<PreviewTarget>,
    /// The `--set` assignments, in order, as given (written into the report).
    pub overrides: Vec<String>,
    /// The pipeline document that runs: the source's JSON with the overrides applied, before
    /// defaults are filled in (written into the report, so a run can be repeated from it).
    /// `Null` until the plan is loaded.
    pub document: serde_json::Value,
    pub budget: Budget,
    pub verbosity: Verbosity,
    /// Stop after the plan and its estimate.
    pub dry_run: bool,
    /// What `solidtex texture` chose (written into the report).
    pub choices: Option<serde_json::Value>,
}

impl RunConfig {
    /// Resolves the pipeline source, the output format and refuses overwriting the input.
    pub fn from_args(args: RunArgs) -> Result<RunConfig> {
        let pipeline = resolve_pipeline(&args.pipeline)?;
        if args.pipeline == STDIN && args.input == Path::new(STDIN) {
            bail!(
                "the pipeline and the input cannot both come from standard input (`-`): give one of them as a file"
            );
        }
        // A dry run writes nothing, not even the probe file that shows a directory takes files.
        let probe = if args.dry_run {
            Probe::Permissions
        } else {
            Probe::CreateFile
        };
        let pipeline_file = match &pipeline {
            PipelineSource::File(path) => Some(path.as_path()),
            _ => None,
        };
        let outputs = Outputs::check(
            &args.input,
            pipeline_file,
            &args.output,
            args.ascii,
            args.report.as_deref(),
            &args.preview,
            probe,
        )?;
        let verbosity = verbosity(args.quiet, args.verbose);
        if args.max_triangles == 0 {
            bail!("--max-triangles must be at least 1");
        }
        Ok(RunConfig {
            pipeline,
            input: args.input,
            output: args.output,
            format: outputs.format,
            report: args.report,
            preview: outputs.preview,
            overrides: args.set,
            document: serde_json::Value::Null,
            dry_run: args.dry_run,
            choices: None,
            budget: Budget {
                max_triangles: args.max_triangles,
            },
            verbosity,
        })
    }
}

/// `--preview FILE.png` of `run` and `texture`: where, and how to render.
#[derive(Debug, Clone)]
pub struct PreviewTarget {
    pub path: PathBuf,
    pub params: PreviewParams,
}

/// The preview options shared by `preview`, `run --preview` and `texture --preview`.
#[derive(Debug, Clone, Default)]
pub struct PreviewOptions {
    pub view: Option<String>,
    pub size: Option<String>,
    pub color: Option<String>,
}

impl PreviewOptions {
    /// Renderer parameters from the flags (defaults where absent), validated.
    /// `flag` is the flags' common prefix (`--` or `--preview-`), for messages.
    pub fn params(&self, flag: &str) -> Result<PreviewParams> {
        let mut params = PreviewParams::default();
        if let Some(v) = &self.view {
            params.view = v
                .parse()
                .map_err(|e: InvalidParam| anyhow::anyhow!("{flag}view: {}", e.message))?;
        }
        if let Some(s) = &self.size {
            let (w, h) = parse_size(s)
                .map_err(|e: InvalidParam| anyhow::anyhow!("{flag}size: {}", e.message))?;
            (params.width, params.height) = (w, h);
            // The CLI has no supersampling flag: large pictures get fewer samples per pixel
            // instead of a refusal naming a setting the user cannot change.
            while params.supersampling > 1
                && u64::from(w) * u64::from(h) * u64::from(params.supersampling).pow(2)
                    > solidtex_preview::MAX_SAMPLES
            {
                params.supersampling -= 1;
            }
        }
        if let Some(c) = &self.color {
            params.color = match c.trim().to_ascii_lowercase().as_str() {
                "shade" | "shaded" => ColorMode::Shaded,
                "curvature" => ColorMode::Curvature,
                "displacement" => ColorMode::Displacement,
                other => bail!(
                    "{flag}color: unknown colour mode `{other}`, expected shade, curvature or displacement"
                ),
            };
        }
        params
            .validate()
            .map_err(|e| anyhow::anyhow!("preview parameter {e}"))?;
        Ok(params)
    }
}

/// The files a `run` or `texture` command writes, checked before any work: known formats, and
/// no file written over the input or over another output.
#[derive(Debug)]
pub struct Outputs {
    pub format: MeshFormat,
    pub preview: Option<PreviewTarget>,
}

impl Outputs {
    /// `pipeline` is the pipeline's JSON file, if it comes from one: like the input, no output
    /// may overwrite it (audit18 F6: `--report p.json` replaced the pipeline with the report).
    pub fn check(
        input: &Path,
        pipeline: Option<&Path>,
        output: &Path,
        ascii: bool,
        report: Option<&Path>,
        preview: &PreviewArgs,
        probe: Probe,
    ) -> Result<Outputs> {
        // `-` reads standard input for the input and the pipeline; as an output it used to be
        // an extension error (`-o -`) or a file named `-` (`--report -`).
        let dash = |what: &str, flag: &str, path: Option<&Path>, example: &str| {
            if path == Some(Path::new(STDIN)) {
                bail!(
                    "{flag} -: writing the {what} to standard output is not supported (outputs \
                     are written to a temporary file and renamed into place); give a file name \
                     such as {example}"
                );
            }
            Ok(())
        };
        dash("mesh", "-o", Some(output), "out.stl or out.3mf")?;
        dash("report", "--report", report, "report.json")?;
        dash(
            "preview",
            "--preview",
            preview.preview.as_deref(),
            "preview.png",
        )?;
        let format = output_format(output, ascii)?;
        check_writable("output", output, probe)?;
        // What the run reads: no output may be written over it.
        let mut read: Vec<(&str, &Path)> = vec![("input", input)];
        read.extend(pipeline.map(|p| ("pipeline", p)));
        for &(what, other) in &read {
            if same_file(other, output) {
                let name = if what == "input" {
                    input_name(input)
                } else {
                    other.display().to_string()
                };
                bail!(
                    "refusing to write the output over the {what} file {name} (give another -o OUTPUT)"
                );
            }
        }
        if let Some(report) = report {
            check_writable("report", report, probe)?;
            for &(what, other) in read.iter().chain(&[("output", output)]) {
                if same_file(other, report) {
                    bail!(
                        "the report {} would overwrite the {what} file",
                        report.display()
                    );
                }
            }
            // The report is JSON: a mesh's or picture's extension is a slip of the command line
            // that would replace such a file with JSON (session 24's audit: an unrelated STL).
            if let Some(ext) = report
                .extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase)
                .filter(|e| ["stl", "3mf", "obj", "ply", "png"].contains(&e.as_str()))
            {
                bail!(
                    "the report {} is written as JSON, not .{ext}: give --report FILE.json",
                    report.display()
                );
            }
        }
        let preview = match &preview.preview {
            None => {
                if preview.preview_view.is_some()
                    || preview.preview_size.is_some()
                    || preview.preview_color.is_some()
                {
                    bail!(
                        "--preview-view, --preview-size and --preview-color shape the --preview picture: give --preview FILE.png too"
                    );
                }
                None
            }
            Some(path) => {
                check_png_path(path)?;
                check_writable("preview", path, probe)?;
                let mut others = read.clone();
                others.push(("output", output));
                if let Some(r) = report {
                    others.push(("report", r));
                }
                for (what, other) in others {
                    if same_file(other, path) {
                        bail!(
                            "the preview {} would overwrite the {what} file",
                            path.display()
                        );
                    }
                }
                let params = PreviewOptions {
                    view: preview.preview_view.clone(),
                    size: preview.preview_size.clone(),
                    color: preview.preview_color.clone(),
                }
                .params("--preview-")?;
                if params.color == ColorMode::Displacement {
                    bail!(
                        "--preview-color displacement is not available here (after decimation the pipeline's displacement has no per-vertex form): use shade or curvature, or `solidtex preview OUTPUT -o OUT.png --color displacement --reference INPUT` afterwards"
                    );
                }
                Some(PreviewTarget {
                    path: path.clone(),
                    params,
                })
            }
        };
        Ok(Outputs { format, preview })
    }
}

/// How [`check_writable`] finds out whether a directory takes new files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Probe {
    /// Create and remove an empty file: the only test that sees every reason (permissions,
    /// ACLs, read-only mounts).
    CreateFile,
    /// Look at the permission bits only, for a dry run that must leave the directory untouched.
    Permissions,
}

/// The longest file name (bytes) that ext4, XFS, Btrfs, tmpfs, APFS and NTFS (in UTF-16 units)
/// all take.
pub const MAX_FILE_NAME_BYTES: usize = 255;

/// Refuses, before any work, a file that could not be written at the end: a name ending in a
/// path separator or longer than [`MAX_FILE_NAME_BYTES`], a directory in its place, or a
/// directory that is missing, not a directory, or takes no new file (the writers create a
/// temporary file beside the target and rename it).
pub fn check_writable(what: &str, path: &Path, probe: Probe) -> Result<()> {
    let name = path.display();
    if path.is_dir() {
        bail!("cannot write the {what} {name}: it is a directory");
    }
    // `Path` drops a trailing `/` (`out/` has the file name `out`), so look at the text.
    if path
        .as_os_str()
        .to_string_lossy()
        .ends_with(std::path::is_separator)
    {
        let example = match what {
            "report" => "report.json",
            "preview" => "preview.png",
            _ => "out.stl",
        };
        bail!(
            "cannot write the {what} {name}: the name ends with a path separator, so it names a directory; give a file name, e.g. {name}{example}"
        );
    }
    // The probe below creates a file of another name, so a name the file system refuses
    // (ENAMETOOLONG) would show only at the final write, after the work; a dry run never
    // writes. Bytes, as the file systems count them.
    if let Some(file) = path.file_name() {
        let bytes = file.as_encoded_bytes().len();
        if bytes > MAX_FILE_NAME_BYTES {
            bail!(
                "cannot write the {what} {name}: its file name is {bytes} bytes long, more than \
                 the {MAX_FILE_NAME_BYTES} a file system takes; give a shorter name"
            );
        }
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let meta = match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => m,
        Ok(_) => bail!(
            "cannot write the {what} {name}: {} is not a directory",
            dir.display()
        ),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => bail!(
            "cannot write the {what} {name}: the directory {} does not exist",
            dir.display()
        ),
        Err(e) => bail!(
            "cannot write the {what} {name}: cannot open the directory {}: {e}",
            dir.display()
        ),
    };
    if probe == Probe::Permissions {
        if meta.permissions().readonly() {
            bail!(
                "cannot write the {what} {name}: the directory {} is read-only",
                dir.display()
            );
        }
        return Ok(());
    }
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let probe = dir.join(format!(".solidtex-probe-{}-{stamp}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(file) => {
            drop(file);
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => bail!(
            "cannot write the {what} {name}: cannot create a file in {}: {e}",
            dir.display()
        ),
    }
}

/// A preview file must end in `.png`.
pub fn check_png_path(path: &Path) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if ext.as_deref() != Some("png") {
        bail!(
            "cannot write the preview {}: give it a .png extension",
            path.display()
        );
    }
    if path.is_dir() {
        bail!(
            "cannot write the preview {}: it is a directory",
            path.display()
        );
    }
    Ok(())
}

/// `-q` / `-v` → a [`Verbosity`].
pub fn verbosity(quiet: bool, verbose: bool) -> Verbosity {
    match (quiet, verbose) {
        (true, _) => Verbosity::Quiet,
        (false, true) => Verbosity::Verbose,
        (false, false) => Verbosity::Normal,
    }
}

/// A path to an existing file, else a preset name, else an error listing the presets.
fn resolve_pipeline(arg: &str) -> Result<PipelineSource> {
    if arg == STDIN {
        return Ok(PipelineSource::Stdin);
    }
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
    let hint = presets::did_you_mean(arg);
    bail!(
        "unknown preset `{arg}`{hint} and no such file; known presets: {} (or give a path to a .json file)",
        presets::names()
    )
}

/// Whether `a` and `b` name the same file: same canonical path, or (on Unix) the same inode, so
/// symlinks, `./` prefixes and hard links are all caught. Neither need exist.
pub fn same_file(a: &Path, b: &Path) -> bool {
    let (a, b) = (comparable(a), comparable(b));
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

/// How the refusals name an input: standard input is named with the file redirected into it.
pub fn input_name(p: &Path) -> String {
    if p == Path::new(STDIN) {
        return match Path::new("/dev/stdin").canonicalize() {
            Ok(file) if file.is_file() => {
                format!("{} (read as standard input, `-`)", file.display())
            }
            _ => "standard input".to_owned(),
        };
    }
    p.display().to_string()
}

/// `-` (standard input) as the file it reads, so that `texture - -o part.stl < part.stl` is
/// caught as writing over the input: on Linux `/dev/stdin` resolves to the file behind
/// descriptor 0 (a pipe or a terminal never equals a regular output file).
fn comparable(p: &Path) -> &Path {
    if cfg!(target_os = "linux") && p == Path::new(STDIN) {
        Path::new("/dev/stdin")
    } else {
        p
    }
}

/// The canonical path of the file a write of `p` replaces: its links followed as the writer
/// follows them (a dangling link too, to the file it will create: audit19 F3, where a report
/// given as a dangling link to the preview's name was written over the preview), then the
/// canonical parent + file name when that file does not exist yet.
fn canonical_target(p: &Path) -> Option<PathBuf> {
    if let Ok(c) = p.canonicalize() {
        return Some(c);
    }
    let followed = solidtex_mesh::atomic_file::follow_links(p).ok()?;
    let p = followed.as_path();
    let name = p.file_name()?;
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.canonicalize().ok()?,
        _ => std::env::current_dir().ok()?,
    };
    Some(parent.join(name))
}

#[cfg(test)]
mod tests {

    #[test]
    fn large_previews_take_fewer_samples_instead_of_a_refusal() {
        let opts = |size: &str| PreviewOptions {
            size: Some(size.to_owned()),
            ..PreviewOptions::default()
        };
        let p = opts("1200x900").params("--").unwrap();
        assert_eq!(p.supersampling, 2);
        // 8192² pixels: only one sample each fits the renderer's bound.
        let p = opts("8192x8192").params("--").unwrap();
        assert_eq!((p.width, p.height, p.supersampling), (8192, 8192, 1));
        let p = opts("4097x4096").params("--preview-").unwrap();
        assert_eq!(p.supersampling, 1);
        assert!(opts("8193x100").params("--").is_err());
    }

    use super::*;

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

    /// audit19 F3: a dangling link is the file it will create, as the writer follows it, so
    /// two outputs given as the link and its target (directly or through a chain, relative to
    /// the link's directory) are one file; distinct names are not, and a loop is no match.
    #[cfg(unix)]
    #[test]
    fn same_file_follows_dangling_links_as_the_writer_does() {
        use std::os::unix::fs::symlink;
        let dir = tempfile::tempdir().unwrap();
        let at = |n: &str| dir.path().join(n);
        symlink("o.png", at("lp.png")).unwrap();
        symlink("lp.png", at("chain.json")).unwrap();
        std::fs::create_dir(at("sub")).unwrap();
        symlink("../o.png", at("sub/up.json")).unwrap();
        symlink("loop2", at("loop1")).unwrap();
        symlink("loop1", at("loop2")).unwrap();
        assert!(same_file(&at("lp.png"), &at("o.png")));
        assert!(same_file(&at("o.png"), &at("chain.json")));
        assert!(same_file(&at("sub/up.json"), &at("lp.png")));
        assert!(!same_file(&at("lp.png"), &at("other.png")));
        assert!(!same_file(&at("loop1"), &at("o.png")));
        // The writer creates what the link names: the check and the write agree.
        solidtex_mesh::atomic_file::write_atomically(
            &at("chain.json"),
            ".tmp",
            |e| e,
            |w| std::io::Write::write_all(w, b"x"),
        )
        .unwrap();
        assert_eq!(std::fs::read(at("o.png")).unwrap(), b"x");
        assert!(same_file(&at("lp.png"), &at("o.png")));
    }
}

//! Mesh files by extension: `.3mf` through `solidtex-3mf`, anything else as STL (binary or
//! ASCII, detected by `solidtex-stl`). The one place the CLI reads or writes a mesh.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::Serialize;
use solidtex_mesh::Mesh;
use solidtex_mesh::atomic_file::Prepared;
use solidtex_stl::{ReadOptions, StlFormat, read_stl_bytes_with, read_stl_with};

/// A mesh file format, as read or to be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MeshFormat {
    /// Binary STL.
    Binary,
    /// ASCII STL.
    Ascii,
    /// 3MF package (unit millimetre when written).
    #[serde(rename = "3mf")]
    ThreeMf,
}

impl MeshFormat {
    /// How to name the format in text output.
    pub fn label(self) -> &'static str {
        match self {
            MeshFormat::Binary => "binary STL",
            MeshFormat::Ascii => "ASCII STL",
            MeshFormat::ThreeMf => "3MF",
        }
    }
}

impl From<StlFormat> for MeshFormat {
    fn from(f: StlFormat) -> Self {
        match f {
            StlFormat::Binary => MeshFormat::Binary,
            StlFormat::Ascii => MeshFormat::Ascii,
        }
    }
}

/// Lower-case extension of `path`, if any.
fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

/// Whether `path` names a 3MF file (by its extension).
pub fn is_3mf(path: &Path) -> bool {
    extension(path).as_deref() == Some("3mf")
}

/// The usual name for standard input, as a mesh or pipeline argument.
pub const STDIN: &str = "-";

/// How messages name standard input.
const STDIN_NAME: &str = "standard input";

/// How to name a mesh argument in messages: its path, or "standard input" for `-`.
pub fn display_name(path: &Path) -> String {
    if path == Path::new(STDIN) {
        STDIN_NAME.to_owned()
    } else {
        path.display().to_string()
    }
}

/// Reads a mesh: 3MF for `.3mf`, STL otherwise. Returns the mesh, its format and the file size.
pub fn read_mesh_with_format(path: &Path) -> Result<(Mesh, MeshFormat, u64)> {
    if path == Path::new(STDIN) {
        return read_stdin();
    }
    if is_3mf(path) {
        if path.is_dir() {
            bail!("cannot read {}: it is a directory", path.display());
        }
        let (mesh, report) = solidtex_3mf::read_3mf_reported(path)
            .map_err(|e| with_sniffed_format(path, e.into()))?;
        let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        let name = path.display().to_string();
        refuse_empty_3mf(&mesh, &report, &name)?;
        note_left_out(&report, &name);
        return Ok((mesh, MeshFormat::ThreeMf, bytes));
    }
    let (mesh, read) = read_stl_with(path, &ReadOptions::default())
        .map_err(|e| with_sniffed_format(path, e.into()))?;
    refuse_empty(&mesh, &path.display().to_string())?;
    Ok((mesh, read.format.into(), read.bytes))
}

/// Reads a mesh piped into standard input: a 3MF package (it has no extension to go by, so by
/// its ZIP signature) or STL.
fn read_stdin() -> Result<(Mesh, MeshFormat, u64)> {
    use std::io::{IsTerminal, Read};
    let mut stdin = std::io::stdin();
    if stdin.is_terminal() {
        bail!(
            "the input `-` means standard input, which is a terminal: pipe a mesh in (e.g. `solidtex info - < part.stl`) or give a file name"
        );
    }
    let mut bytes = Vec::new();
    stdin
        .read_to_end(&mut bytes)
        .with_context(|| format!("cannot read {STDIN_NAME}"))?;
    if bytes.is_empty() {
        bail!("{STDIN_NAME} is empty: no mesh was piped in");
    }
    let size = bytes.len() as u64;
    if bytes.starts_with(ZIP_SIGNATURE) {
        let (mesh, report) = solidtex_3mf::read_3mf_from_reported(std::io::Cursor::new(bytes))
            .map_err(|mut e| {
                e.path = STDIN_NAME.into();
                e
            })?;
        refuse_empty_3mf(&mesh, &report, STDIN_NAME)?;
        note_left_out(&report, STDIN_NAME);
        return Ok((mesh, MeshFormat::ThreeMf, size));
    }
    let (mesh, read) =
        read_stl_bytes_with(&bytes, STDIN_NAME, &ReadOptions::default()).map_err(|e| {
            let error = anyhow::Error::from(e);
            match sniffed_format(&bytes[..bytes.len().min(512)]) {
                Some(l) if !l.starts_with("an STL") => {
                    error.context(format!("{STDIN_NAME} looks like {l}"))
                }
                _ => error,
            }
        })?;
    refuse_empty(&mesh, STDIN_NAME)?;
    Ok((mesh, read.format.into(), read.bytes))
}

/// A 3MF build with nothing printable is refused; when it held only support or other objects
/// the message says so, since the file is not empty to the eye.
fn refuse_empty_3mf(mesh: &Mesh, report: &solidtex_3mf::ReadReport, name: &str) -> Result<()> {
    if !mesh.triangles.is_empty() {
        return Ok(());
    }
    if report.left_out_objects > 0 {
        bail!(
            "{name}: the 3MF model has no printable triangles: its build holds only objects of type \
             `solidsupport`, `support`, `surface` or `other` ({}, {}), which are not the part; mark the \
             part `model` in the slicer or CAD export",
            plural(report.left_out_objects, "object"),
            plural(report.left_out_triangles, "triangle")
        );
    }
    bail!("{name}: the 3MF model has no triangles")
}

/// Tells the user that objects other than the part (supports, surfaces, other) were not read:
/// they would otherwise vanish from the textured file without a word.
fn note_left_out(report: &solidtex_3mf::ReadReport, name: &str) {
    if report.left_out_objects > 0 {
        crate::ui::note(&format!(
            "note: {name}: left out {} of type `solidsupport`, `support`, `surface` or `other` \
             ({}): only objects of type `model`, the part, are read (and written)",
            plural(report.left_out_objects, "object"),
            plural(report.left_out_triangles, "triangle")
        ));
    }
}

fn plural(n: u64, word: &str) -> String {
    format!("{n} {word}{}", if n == 1 { "" } else { "s" })
}

/// A well-formed STL without a triangle (`solid x` / `endsolid x`, or a binary count of 0) is
/// nothing to print or measure: refused like an empty 3MF model, by every command alike.
fn refuse_empty(mesh: &Mesh, name: &str) -> Result<()> {
    if mesh.triangles.is_empty() {
        bail!("{name}: the STL file has no triangles: nothing to print");
    }
    Ok(())
}

/// The first bytes of every ZIP archive, so of every 3MF package.
const ZIP_SIGNATURE: &[u8] = b"PK\x03\x04";

/// What the first bytes of a file say it is, when that is not what its extension claims.
fn sniffed_format(head: &[u8]) -> Option<&'static str> {
    if head.starts_with(ZIP_SIGNATURE) {
        return Some("a ZIP package (a 3MF file?): give it the .3mf extension");
    }
    // The 512 bytes may end inside a multi-byte character: keep the valid part.
    let text = match std::str::from_utf8(head) {
        Ok(t) => t,
        Err(e) => std::str::from_utf8(&head[..e.valid_up_to()]).ok()?,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let first = text
        .lines()
        .map(str::trim_start)
        .find(|l| !l.is_empty() && !l.starts_with('#'))?;
    let obj = ["v ", "vn ", "vt ", "f ", "o ", "g ", "mtllib"];
    if obj.iter().any(|k| first.starts_with(k)) {
        return Some("an OBJ file: solidtex reads STL and 3MF; export one of those");
    }
    if first.starts_with("ply") {
        return Some("a PLY file: solidtex reads STL and 3MF; export one of those");
    }
    if first.starts_with("solid") {
        return Some("an STL file: give it the .stl extension");
    }
    None
}

/// Whether a file of `len` bytes starting with `head` has a binary STL's layout: an 84-byte
/// header whose triangle count makes the length exactly `84 + 50·count` (audit25 F7: a binary
/// STL named `.3mf` got only the ZIP reader's "could not find EOCD").
fn looks_like_binary_stl(head: &[u8], len: u64) -> bool {
    head.len() >= 84 && {
        let count = u32::from_le_bytes([head[80], head[81], head[82], head[83]]);
        count > 0 && len == 84 + 50 * u64::from(count)
    }
}

/// Adds to a read error what the file looks like, if its first bytes show another format.
fn with_sniffed_format(path: &Path, error: anyhow::Error) -> anyhow::Error {
    let mut head = [0u8; 512];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    let looks = sniffed_format(&head[..n]).or_else(|| {
        let len = std::fs::metadata(path).map_or(0, |m| m.len());
        (is_3mf(path) && looks_like_binary_stl(&head[..n], len))
            .then_some("a binary STL file: give it the .stl extension")
    });
    // An STL read as STL, or a ZIP read as 3MF, is no news.
    let own = match looks {
        Some(l) if l.starts_with("an STL") => !is_3mf(path),
        Some(l) if l.starts_with("a ZIP") => is_3mf(path),
        _ => false,
    };
    match looks {
        Some(l) if !own => error.context(format!("{} looks like {l}", path.display())),
        _ => error,
    }
}

/// Reads a mesh: 3MF for `.3mf`, STL otherwise.
pub fn read_mesh(path: &Path) -> Result<Mesh> {
    read_mesh_with_format(path).map(|(mesh, _, _)| mesh)
}

/// The format to write `output` in: from its extension (`.stl`, `.3mf`), ASCII STL with
/// `ascii`. Refused before any work is done.
pub fn output_format(output: &Path, ascii: bool) -> Result<MeshFormat> {
    if output.is_dir() {
        bail!(
            "cannot write {}: it is a directory; give a file name such as {}",
            output.display(),
            output.join("out.stl").display()
        );
    }
    match extension(output).as_deref() {
        Some("stl") if ascii => Ok(MeshFormat::Ascii),
        Some("stl") => Ok(MeshFormat::Binary),
        Some("3mf") if ascii => bail!(
            "cannot write {}: --ascii applies to STL only, not to .3mf",
            output.display()
        ),
        Some("3mf") => Ok(MeshFormat::ThreeMf),
        Some(other) => bail!(
            "cannot write {}: unsupported output format `.{other}` (supported: .stl, .3mf)",
            output.display()
        ),
        None => bail!(
            "cannot write {}: give the output an .stl or .3mf extension",
            output.display()
        ),
    }
}

/// Writes `mesh` in `format` completely into a temporary beside `path`, which changes only when
/// the returned handle is committed (`solidtex_mesh::atomic_file`), so that it is replaced
/// together with the outputs that go with it, or not at all.
pub fn prepare_mesh(path: &Path, mesh: &Mesh, format: MeshFormat) -> Result<Prepared> {
    Ok(match format {
        MeshFormat::Binary => solidtex_stl::prepare_stl(path, mesh, StlFormat::Binary)?,
        MeshFormat::Ascii => solidtex_stl::prepare_stl(path, mesh, StlFormat::Ascii)?,
        MeshFormat::ThreeMf => {
            if path.is_dir() {
                bail!("cannot write {}: it is a directory", path.display());
            }
            // The writer orders the triangles for deflate itself (a pure permutation: the file
            // holds exactly the mesh that was checked).
            solidtex_3mf::prepare_3mf_with(path, mesh, &solidtex_3mf::WriteOptions::default())?
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn other_formats_are_recognised_by_their_first_bytes() {
        assert!(sniffed_format(b"PK\x03\x04rest").unwrap().contains(".3mf"));
        assert!(
            sniffed_format(b"# made by x\nv 0 0 0\nv 1 0 0\n")
                .unwrap()
                .contains("OBJ")
        );
        assert!(
            sniffed_format(b"ply\nformat ascii 1.0\n")
                .unwrap()
                .contains("PLY")
        );
        assert!(
            sniffed_format(b"solid cube\n facet")
                .unwrap()
                .contains(".stl")
        );
        // A binary STL header is nothing else.
        assert_eq!(sniffed_format(&[0u8; 84]), None);
        assert_eq!(sniffed_format(b"binary STL written by x\0\0"), None);
    }

    #[test]
    fn output_formats_come_from_the_extension() {
        let f = |p: &str, a| output_format(Path::new(p), a);
        assert_eq!(f("a.stl", false).unwrap(), MeshFormat::Binary);
        assert_eq!(f("a.STL", true).unwrap(), MeshFormat::Ascii);
        assert_eq!(f("a.3mf", false).unwrap(), MeshFormat::ThreeMf);
        assert_eq!(f("dir/a.3MF", false).unwrap(), MeshFormat::ThreeMf);
        assert!(
            f("a.3mf", true)
                .unwrap_err()
                .to_string()
                .contains("--ascii")
        );
        assert!(f("a.obj", false).unwrap_err().to_string().contains(".obj"));
        assert!(f("a", false).is_err());
    }
}

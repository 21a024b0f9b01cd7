//! Reading: format detection, parsing and welding.

use std::fs::{self, File};
use std::path::Path;

use memmap2::MmapOptions;
use solidtex_mesh::Mesh;

use crate::error::StlError;
use crate::weld::{WeldMethod, weld_corners, weld_with};
use crate::{StlFormat, ascii, binary};

/// How to read. `ReadOptions::default()` is what [`read_stl`] uses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// Weld algorithm (default [`WeldMethod::Hash`]); both give identical meshes.
    pub weld: WeldMethod,
}

/// What a read found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReadReport {
    /// Binary or ASCII, as detected.
    pub format: StlFormat,
    /// Triangles read (= triangles of the mesh: none are dropped).
    pub triangles: usize,
    /// Vertices after the exact weld.
    pub vertices_after_weld: usize,
    /// The binary header text (up to the first NUL, trimmed) or the ASCII name of the first
    /// solid.
    pub name: String,
    /// Size of the input in bytes.
    pub bytes: u64,
}

/// Reads an STL file (binary or ASCII, detected), memory-mapped, and welds it into a [`Mesh`].
pub fn read_stl(path: &Path) -> Result<Mesh, StlError> {
    read_stl_with(path, &ReadOptions::default()).map(|(mesh, _)| mesh)
}

/// [`read_stl`] with options, also returning a [`ReadReport`].
pub fn read_stl_with(path: &Path, opts: &ReadOptions) -> Result<(Mesh, ReadReport), StlError> {
    let file = path.display().to_string();
    let io = |source| StlError::Io {
        file: file.clone(),
        source,
    };
    let meta = fs::metadata(path).map_err(io)?;
    if meta.is_dir() {
        return Err(StlError::IsDirectory { file });
    }
    if !meta.is_file() {
        // Pipes and devices cannot be mapped; their length is unknown until read.
        let bytes = fs::read(path).map_err(io)?;
        return read_stl_bytes_with(&bytes, &file, opts);
    }
    if meta.len() == 0 {
        return Err(StlError::Empty { file });
    }
    let handle = File::open(path).map_err(io)?;
    // SAFETY: the map is read-only and dropped before returning. If another process truncates
    // the file while it is mapped, reading the lost pages raises SIGBUS: the usual caveat of
    // memory-mapped input, accepted for the speed (the file is never written through the map).
    let map = unsafe { MmapOptions::new().populate().map(&handle) }.map_err(io)?;
    read_stl_bytes_with(&map, &file, opts)
}

/// Reads STL from memory; `name` stands for the file in error messages.
pub fn read_stl_bytes(bytes: &[u8], name: &str) -> Result<Mesh, StlError> {
    read_stl_bytes_with(bytes, name, &ReadOptions::default()).map(|(mesh, _)| mesh)
}

/// [`read_stl_bytes`] with options, also returning a [`ReadReport`].
pub fn read_stl_bytes_with(
    bytes: &[u8],
    name: &str,
    opts: &ReadOptions,
) -> Result<(Mesh, ReadReport), StlError> {
    let (mesh, format, solid_name) = match detect(bytes, name)? {
        Detected::Binary(records) => {
            // Weld straight from the bytes; the weld also finds the first non-finite corner.
            let welded = weld_corners(&records, opts.weld);
            if let Some(i) = welded.first_non_finite {
                return Err(records.non_finite_error(i, name));
            }
            (welded.mesh, StlFormat::Binary, binary::header_text(bytes))
        }
        Detected::Ascii(parsed) => (
            weld_with(&parsed.corners, opts.weld),
            StlFormat::Ascii,
            parsed.name,
        ),
    };
    let report = ReadReport {
        format,
        triangles: mesh.triangles.len(),
        vertices_after_weld: mesh.positions.len(),
        name: solid_name,
        bytes: bytes.len() as u64,
    };
    Ok((mesh, report))
}

/// A file after format detection.
enum Detected<'a> {
    /// Size-checked binary records, still in the input bytes.
    Binary(binary::Records<'a>),
    /// Parsed ASCII facets (finite coordinates).
    Ascii(ascii::Parsed),
}

/// Detects the format and parses; see the crate docs for the rules.
fn detect<'a>(bytes: &'a [u8], file: &str) -> Result<Detected<'a>, StlError> {
    if bytes.is_empty() {
        return Err(StlError::Empty {
            file: file.to_owned(),
        });
    }
    // Rule 1: the size check decides, whatever the header says.
    let claimed = binary::claimed_count(bytes);
    if let Some(n) = claimed
        && binary::needed_len(n) == bytes.len() as u64
    {
        return Ok(Detected::Binary(binary::Records::new(bytes, file)?));
    }
    // Rule 2: ASCII if it begins with `solid` (after an optional UTF-8 byte-order mark).
    let text = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    if ascii::starts_with_solid(text) {
        let err = match ascii::parse(text, file) {
            Ok(parsed) => return Ok(Detected::Ascii(parsed)),
            Err(e) => e,
        };
        // A binary file with a `solid…` header and a wrong count: report the binary problem.
        // NUL bytes at the very end are padding, not binary data (audit25 F7: an ASCII file
        // with ten NULs appended was reported as a binary header claiming 170 929 712
        // triangles): such a file's ASCII error is the one to give.
        let unpadded = &bytes[..bytes.iter().rposition(|&b| b != 0).map_or(0, |i| i + 1)];
        return match claimed {
            Some(n) if !ascii::looks_like_text(unpadded) => Err(binary::size_mismatch(
                file,
                bytes,
                n,
                " (the header begins with `solid`, but the file is not ASCII STL either)",
            )),
            _ => Err(err),
        };
    }
    // Rule 3: neither; say why as binary.
    let note = if ascii::looks_like_text(bytes) {
        " (the file is text, but not ASCII STL either: it does not begin with `solid`)"
    } else {
        ""
    };
    match claimed {
        Some(n) => Err(binary::size_mismatch(file, bytes, n, note)),
        None => Err(StlError::TooShort {
            file: file.to_owned(),
            len: bytes.len() as u64,
        }),
    }
}

//! The one error type of the crate: every variant names the file, what is wrong and where.

use std::fmt;
use std::io;

/// Where in a file a problem was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// Byte offset from the start of the file (binary STL), counting from 0.
    Byte(u64),
    /// Line number (ASCII STL), counting from 1.
    Line(u64),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Byte(b) => write!(f, "byte offset {b}"),
            Location::Line(l) => write!(f, "line {l}"),
        }
    }
}

/// What is wrong in an ASCII STL file (the line is in [`StlError::Ascii`]).
#[derive(Debug, Clone, PartialEq)]
pub enum AsciiProblem {
    /// A keyword other than the one the grammar requires here.
    Expected {
        /// The keyword(s) the grammar allows here.
        expected: &'static str,
        /// What the file has instead (`end of file` at the end).
        found: String,
    },
    /// A token that should be a number but does not parse as one.
    MalformedNumber {
        /// The offending token.
        token: String,
        /// Which number it should have been, e.g. `y coordinate of vertex 1 of facet 0`.
        what: String,
    },
    /// A vertex coordinate written as a finite decimal (`1e40`) beyond the `f32` range.
    OutOfRange {
        /// The number as written.
        token: String,
        /// Which coordinate, e.g. `x coordinate of vertex 0 of facet 3`.
        what: String,
    },
    /// A facet whose `outer loop` holds other than three vertices.
    VertexCount {
        /// Facet index, counting from 0.
        facet: u64,
        /// How many `vertex` lines it has.
        count: u64,
    },
    /// The file ends inside a solid.
    MissingEndsolid {
        /// Line of the `solid` keyword that was never closed.
        opened: u64,
    },
    /// Something other than whitespace or another `solid` after `endsolid`.
    TrailingData {
        /// The first unexpected token.
        found: String,
    },
}

impl fmt::Display for AsciiProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AsciiProblem::Expected { expected, found } => {
                write!(f, "expected {expected}, found {found}")
            }
            AsciiProblem::MalformedNumber { token, what } => {
                write!(f, "malformed number `{token}` ({what})")
            }
            AsciiProblem::OutOfRange { token, what } => write!(
                f,
                "`{token}` ({what}) is out of the f32 range: STL stores 32-bit floats, whose \
                 magnitude is at most {:e}",
                f32::MAX
            ),
            AsciiProblem::VertexCount { facet, count } => write!(
                f,
                "facet {facet} (counting from 0) has {count} vertices; an STL facet has exactly 3"
            ),
            AsciiProblem::MissingEndsolid { opened } => write!(
                f,
                "file ends without `endsolid` (the `solid` on line {opened} is never closed); \
                 the file may be truncated"
            ),
            // NUL padding (some exporters and transfers append it) is named, not printed.
            AsciiProblem::TrailingData { found } if found.bytes().all(|b| b == 0) => write!(
                f,
                "{} NUL bytes after `endsolid` (padding: trailing data)",
                found.len()
            ),
            AsciiProblem::TrailingData { found } => {
                write!(f, "unexpected `{found}` after `endsolid` (trailing data)")
            }
        }
    }
}

/// Errors of STL reading and writing. Every variant carries the file name (`file`, as given by
/// the caller, `<bytes>`/`<stream>` for in-memory input and output) and says where the problem
/// is: a byte offset for binary STL, a line number for ASCII STL.
#[derive(Debug, thiserror::Error)]
pub enum StlError {
    /// The path cannot be opened, inspected or memory-mapped. The operating system's reason is
    /// the error's `source` (not repeated in the message: error-chain reporters such as
    /// anyhow's `{:#}` print it after the message).
    #[error("{file}: cannot read")]
    Io {
        /// The file.
        file: String,
        /// The operating-system error.
        #[source]
        source: io::Error,
    },
    /// The path is a directory.
    #[error("{file}: is a directory, not an STL file")]
    IsDirectory {
        /// The path.
        file: String,
    },
    /// The file has no bytes at all.
    #[error("{file}: file is empty (0 bytes), not an STL file")]
    Empty {
        /// The file.
        file: String,
    },
    /// Shorter than a binary header and not ASCII STL.
    #[error(
        "{file}: file is only {len} bytes: shorter than the 84-byte binary STL header \
         (80-byte header + 4-byte triangle count at byte offset 80), and not ASCII STL \
         (it does not begin with `solid`)"
    )]
    TooShort {
        /// The file.
        file: String,
        /// Its length in bytes.
        len: u64,
    },
    /// A binary STL whose triangle count (bytes 80..84) does not match the file length.
    #[error(
        "{file}: binary STL header claims {claimed} triangles at byte offset 80 (needs {needed} \
         bytes) but file has {actual} bytes: {detail}"
    )]
    SizeMismatch {
        /// The file.
        file: String,
        /// The triangle count stored at byte offset 80.
        claimed: u32,
        /// `84 + 50 · claimed`.
        needed: u64,
        /// The file length.
        actual: u64,
        /// What the mismatch looks like (truncation, trailing bytes, ...).
        detail: String,
    },
    /// A NaN or infinite vertex coordinate.
    #[error(
        "{file}: triangle {triangle} vertex {vertex} (counting from 0): {axis} coordinate is {value} \
         at {location}; STL coordinates must be finite"
    )]
    NonFinite {
        /// The file.
        file: String,
        /// Triangle index, counting from 0.
        triangle: u64,
        /// Corner 0, 1 or 2 of that triangle.
        vertex: u8,
        /// `x`, `y` or `z`.
        axis: char,
        /// The value read.
        value: f32,
        /// Byte offset of the coordinate (binary) or its line (ASCII).
        location: Location,
    },
    /// Malformed ASCII STL.
    #[error("{file}: line {line}: {problem}")]
    Ascii {
        /// The file.
        file: String,
        /// Line number, counting from 1.
        line: u64,
        /// What is wrong.
        problem: AsciiProblem,
    },
    /// More triangles than `u32` corner indices can address.
    #[error("{file}: {triangles} triangles is more than the supported maximum of {max}")]
    TooManyTriangles {
        /// The file.
        file: String,
        /// Triangles in the file or mesh.
        triangles: u64,
        /// The supported maximum.
        max: u64,
    },
    /// The mesh given to a writer cannot be written as STL.
    #[error("{file}: cannot write mesh: {problem}")]
    InvalidMesh {
        /// The target file.
        file: String,
        /// What is wrong with the mesh.
        problem: String,
    },
    /// Creating, writing or renaming the output failed; an existing file is untouched. The
    /// reason is the error's `source`, as for [`StlError::Io`].
    #[error("{file}: cannot write")]
    Write {
        /// The target file.
        file: String,
        /// The operating-system error.
        #[source]
        source: io::Error,
    },
}

impl StlError {
    /// The file the error is about.
    pub fn file(&self) -> &str {
        match self {
            StlError::Io { file, .. }
            | StlError::IsDirectory { file }
            | StlError::Empty { file }
            | StlError::TooShort { file, .. }
            | StlError::SizeMismatch { file, .. }
            | StlError::NonFinite { file, .. }
            | StlError::Ascii { file, .. }
            | StlError::TooManyTriangles { file, .. }
            | StlError::InvalidMesh { file, .. }
            | StlError::Write { file, .. } => file,
        }
    }
}

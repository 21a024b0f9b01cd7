//! The error type of 3MF reading and writing.

use std::fmt;
use std::path::PathBuf;

/// A 3MF file could not be read or written: the file, and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{}: {kind}", path.display())]
pub struct ThreeMfError {
    /// The 3MF file (or the name given for a reader or writer).
    pub path: PathBuf,
    /// What is wrong. Not a `source()`: the message already contains it, and error reporters
    /// that print the chain (`{:#}` of anyhow) would say it twice.
    pub kind: ErrorKind,
}

/// What is wrong with a 3MF file.
#[derive(Debug, thiserror::Error)]
pub enum ErrorKind {
    /// The file could not be opened, read, created, written or renamed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// Writing the package failed (creating, writing, syncing or renaming the file); an
    /// existing file is untouched.
    #[error("cannot write: {0}")]
    Write(std::io::Error),
    /// The file is not a ZIP archive (every 3MF file is one), or a part could not be unpacked.
    #[error("not a readable 3MF (ZIP) package: {0}")]
    Zip(#[from] zip::result::ZipError),
    /// The package has no 3D model part.
    #[error(
        "no 3D model part in the package (expected a 3dmodel relationship in _rels/.rels or a 3D/*.model part)"
    )]
    NoModelPart,
    /// A part that a relationship or a component points to is missing.
    #[error("part `{0}` is referenced but not in the package")]
    MissingPart(String),
    /// The XML of a part is not well-formed or not a 3MF model.
    #[error("malformed XML in `{part}` at byte {position}: {message}")]
    Xml {
        /// Part name inside the package, e.g. `3D/3dmodel.model`.
        part: String,
        /// Byte offset in the (uncompressed) part.
        position: u64,
        /// What the parser found.
        message: String,
    },
    /// A triangle refers to a vertex that the object does not have.
    #[error(
        "object {object} in `{part}`: triangle {triangle} refers to vertex {index}, but the object has {vertex_count} vertices"
    )]
    IndexOutOfRange {
        /// Part name.
        part: String,
        /// Object id.
        object: u64,
        /// Triangle number within the object.
        triangle: usize,
        /// The offending index.
        index: u64,
        /// Number of vertices of the object.
        vertex_count: usize,
    },
    /// A vertex coordinate or transform entry is NaN or infinite (or overflows `f32` after the
    /// build transform and unit conversion).
    #[error("object {object} in `{part}`: vertex {vertex} has a non-finite coordinate {value}")]
    NonFinite {
        /// Part name.
        part: String,
        /// Object id.
        object: u64,
        /// Vertex number within the object.
        vertex: usize,
        /// The value.
        value: f64,
    },
    /// A build item or component refers to an object id that is not defined.
    #[error("`{part}`: {referrer} refers to object {object}, which is not defined")]
    UnknownObject {
        /// Part name.
        part: String,
        /// `build item` or `component of object N`.
        referrer: String,
        /// The missing id.
        object: u64,
    },
    /// Two objects of one model part have the same id (the specification requires unique
    /// ids: which one a build item means would be arbitrary).
    #[error("`{part}`: two objects have the id {object}; ids must be unique within a part")]
    DuplicateObjectId {
        /// Part name.
        part: String,
        /// The repeated id.
        object: u64,
    },
    /// Components refer to each other in a cycle.
    #[error("`{part}`: object {object} contains itself through its components")]
    ComponentCycle {
        /// Part name.
        part: String,
        /// An object on the cycle.
        object: u64,
    },
    /// The build expands (components instantiate their objects once per reference, so nested
    /// components multiply) to more than the reader builds: refused before allocating it.
    #[error(
        "the build expands to {triangles} triangles and {vertices} vertices (components nested {depth} levels deep), more than can be processed (at most {max_triangles} triangles and {max_vertices} vertices)"
    )]
    TooLarge {
        /// Triangles of every instance (saturating at `u64::MAX`).
        triangles: u64,
        /// Vertices of every instance (saturating).
        vertices: u64,
        /// The deepest nesting of components: 0 for build items that are plain meshes.
        depth: u64,
        /// [`crate::MAX_TRIANGLES`].
        max_triangles: u64,
        /// [`crate::MAX_VERTICES`].
        max_vertices: u64,
    },
    /// Components nest deeper than the reader follows.
    #[error(
        "`{part}`: object {object}'s components nest more than {max} levels deep, which no assembly needs"
    )]
    TooDeep {
        /// Part name.
        part: String,
        /// The object at the deepest level reached.
        object: u64,
        /// [`crate::MAX_NESTING`].
        max: u64,
    },
    /// The model's unit is not one of 3MF's.
    #[error("unknown unit `{0}` (3MF allows micron, millimeter, centimeter, inch, foot, meter)")]
    UnknownUnit(String),
    /// The build has no items, so nothing would be printed.
    #[error("the model's build has no items (nothing to print)")]
    EmptyBuild,
    /// A mesh to write is not writable as 3MF.
    #[error("cannot write this mesh: {0}")]
    InvalidMesh(InvalidMesh),
    /// A deflate level outside what the writer supports.
    #[error("cannot write with deflate level {0}: the levels are 1 (fastest) to 9 (smallest)")]
    DeflateLevel(u8),
}

/// Why a mesh cannot be written.
#[derive(Debug, Clone, PartialEq)]
pub enum InvalidMesh {
    /// 3MF requires at least one triangle.
    Empty,
    /// A triangle index is not below the vertex count.
    IndexOutOfRange {
        /// Triangle number.
        triangle: usize,
        /// The offending index.
        index: u32,
        /// Number of vertices.
        vertex_count: usize,
    },
    /// A position is NaN or infinite.
    NonFinite {
        /// Vertex number.
        vertex: usize,
    },
}

impl fmt::Display for InvalidMesh {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InvalidMesh::Empty => f.write_str("it has no triangles (3MF requires at least one)"),
            InvalidMesh::IndexOutOfRange {
                triangle,
                index,
                vertex_count,
            } => {
                write!(
                    f,
                    "triangle {triangle} refers to vertex {index}, but the mesh has {vertex_count} vertices"
                )
            }
            InvalidMesh::NonFinite { vertex } => {
                write!(f, "vertex {vertex} has a non-finite coordinate")
            }
        }
    }
}

impl ThreeMfError {
    pub(crate) fn new(path: impl Into<PathBuf>, kind: impl Into<ErrorKind>) -> Self {
        ThreeMfError {
            path: path.into(),
            kind: kind.into(),
        }
    }
}

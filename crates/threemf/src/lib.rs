//! solidtex 3MF I/O: the format slicers open by default, about 4–7× smaller than binary STL
//! (measured by `examples/bench_3mf.rs`: 4.1× for a small decimated textured cube and 4.8–5.2×
//! for the 240 k-triangle decimated outputs of the study presets, whose coordinates carry up
//! to nine digits; 6.1× for the large-dimple preset; 7.0× for an undecimated 0.1 mm remesh;
//! 4.3–6.5× for real models).
//!
//! - [`write_3mf`] writes a [`Mesh`] as one mesh object in one build item, unit millimetre,
//!   streaming the XML through deflate; coordinates are written with the shortest decimal that
//!   reads back as the same `f32`. By default the vertices and triangles are reordered and each
//!   triangle's corners rotated for size ([`WriteOrder::Compact`]): reading the file back gives
//!   the same triangles with the same orientation, bit for bit, numbered differently;
//!   [`WriteOrder::AsGiven`] keeps the mesh index for index ([`write_3mf_with`]).
//! - [`read_3mf`] reads the package's root model (found through `_rels/.rels`), instantiates
//!   every build item — objects, nested components (also in other model parts, as the
//!   production extension allows) with their transforms composed, mirrored ones re-oriented —
//!   converts to millimetres and merges everything into one [`Mesh`]. Only objects of type
//!   `model` (the default) are the part: those of type `solidsupport`, `support`, `surface`
//!   and `other` are left out; [`read_3mf_reported`] says how many instances and triangles.
//!
//! Errors ([`ThreeMfError`]) name the file and say what is wrong: not a ZIP package, no model
//! part, malformed XML (with the part and byte offset), index out of range, non-finite values.
//!
//! Written with `zip` and `quick-xml` rather than the `threemf` crate: that crate builds the
//! whole XML document in memory through serde, writes `f32` coordinates widened to `f64` (17
//! digits instead of ≤ 9, bigger files), reads every `*.model` part instead of following the
//! relationships, applies no build transforms and reports errors without positions.

mod error;
mod parse;
mod read;
mod write;

pub use error::{ErrorKind, InvalidMesh, ThreeMfError};
pub use read::{ReadReport, read_3mf, read_3mf_from, read_3mf_from_reported, read_3mf_reported};
pub use solidtex_mesh::Mesh;
pub use write::{
    WriteOptions, WriteOrder, prepare_3mf_with, write_3mf, write_3mf_to, write_3mf_to_with,
    write_3mf_with,
};

/// Most triangles [`read_3mf`] builds, counted over every instance of every component before
/// anything is allocated: the pipeline's absolute limit (`solidtex_pipeline`'s
/// `MAX_RUNNABLE_TRIANGLES`), ~24 GB of triangles alone. Nested components multiply, so a
/// 1.4 kB file can describe 4·10¹⁰ triangles (audit13 A10); it is refused with
/// [`ErrorKind::TooLarge`] instead of taking all the machine's memory.
pub const MAX_TRIANGLES: u64 = 2_000_000_000;
/// Most vertices [`read_3mf`] builds: [`Mesh`] indices are `u32`.
pub const MAX_VERTICES: u64 = u32::MAX as u64;
/// Deepest nesting of components [`read_3mf`] follows ([`ErrorKind::TooDeep`] beyond):
/// instantiation recurses once per level, and real assemblies nest a handful of levels.
pub const MAX_NESTING: u64 = 1000;

/// XML namespace of the 3MF core specification.
pub(crate) const CORE_NAMESPACE: &str = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02";
/// Relationship type of the package's root 3D model part.
pub(crate) const MODEL_RELATIONSHIP_TYPE: &str =
    "http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel";
/// Name of the model part that [`write_3mf`] writes (the conventional one).
pub(crate) const MODEL_PART: &str = "3D/3dmodel.model";

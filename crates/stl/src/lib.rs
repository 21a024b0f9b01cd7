//! solidtex STL I/O: fast binary/ASCII STL reading with exact vertex welding, atomic writing.
//!
//! Main entry points: [`read_stl`] / [`read_stl_with`] (memory-mapped file → welded
//! [`Mesh`](solidtex_mesh::Mesh)), [`read_stl_bytes`] (the same from memory), [`write_stl`]
//! (atomic) and [`write_stl_to`], [`weld()`] for triangle soups from elsewhere, and [`StlError`],
//! whose every variant names the file, the problem and where it is.
//!
//! # Format detection
//! Many binary STL files begin with `solid` (exporters copy the name into the 80-byte header),
//! so the first bytes cannot decide. The rules, in order:
//! 1. **Binary** iff the file is at least 84 bytes and its length is exactly
//!    `84 + 50 · n`, where `n` is the `u32` at byte offset 80, whatever the header says. A real
//!    ASCII file cannot pass this by accident below several GB: text bytes at offsets 80..84
//!    make `n ≥ 0x0909_0909` (≈ 152 M triangles, a 7.5 GB file).
//! 2. Otherwise **ASCII** if it begins with `solid` (after optional whitespace or a UTF-8
//!    byte-order mark) and parses under this strict grammar (keywords case-insensitive, any
//!    whitespace between tokens; several solids may follow one another, nothing else may
//!    follow the last `endsolid`):
//!    ```text
//!    solid  := "solid" [name to end of line] facet* "endsolid" [name to end of line]
//!    facet  := "facet" "normal" f f f "outer" "loop" ("vertex" f f f){3} "endloop" "endfacet"
//!    ```
//! 3. Otherwise an error: for text that begins with `solid`, the ASCII problem with its line;
//!    for anything else (including a `solid…` header on binary data), the binary size mismatch,
//!    e.g. "header claims 5 triangles (needs 334 bytes) but file has 184 bytes", with what the
//!    data looks like (truncated, extra whole triangles, trailing bytes). The claimed count is
//!    only used in arithmetic, never to allocate, so a header claiming 4 G triangles costs
//!    nothing.
//!
//! Coordinates must be finite (NaN or ±inf is an error naming the triangle, the vertex and the
//! byte offset or line). Stored facet normals and the 2-byte attribute field are ignored: the
//! winding defines the normal. Nothing is dropped or repaired.
//!
//! # Weld
//! Corners with bit-identical `f32` coordinates become one vertex; `-0.0` counts as `+0.0` (its
//! bit pattern is normalised, and the vertex stores `+0.0`). No tolerance, triangle order kept,
//! vertices numbered by first occurrence, degenerate triangles kept. See [`weld`](mod@weld).
//!
//! # Writing
//! Binary STL gets an 80-byte header `solidtex <version> binary STL` (which does not begin with
//! `solid ` + space, so first-line probes such as `stl_io`'s still see binary) and facet normals
//! computed in `f64` from the corners and normalised (the zero vector for a degenerate
//! triangle). ASCII STL uses the shortest text that reads back to the same `f32`, so both
//! formats round-trip exactly. [`write_stl`] is atomic: temporary file in the target directory,
//! flushed and synced, then renamed over the target; on any error no partial file is left and an
//! existing file is untouched. The mesh is checked first (indices in range, referenced
//! coordinates finite). A symbolic link at the target is replaced by the new file, not followed.
//!
//! ```
//! use solidtex_mesh::{Vec3, primitives};
//! use solidtex_stl::{StlFormat, read_stl_bytes, write_stl_to};
//!
//! let cube = primitives::box_mesh(Vec3::ZERO, Vec3::splat(20.0), 2);
//! let mut bytes = Vec::new();
//! write_stl_to(&mut bytes, &cube, StlFormat::Binary)?;
//! assert_eq!(bytes.len(), 84 + 50 * cube.triangles.len());
//! let back = read_stl_bytes(&bytes, "cube.stl")?;
//! assert_eq!((back.triangles.len(), back.positions.len()), (48, 26));
//!
//! let err = read_stl_bytes(&bytes[..100], "cut.stl").unwrap_err();
//! assert!(err.to_string().starts_with("cut.stl: binary STL header claims 48 triangles"));
//! # Ok::<(), solidtex_stl::StlError>(())
//! ```

mod ascii;
mod binary;
mod error;
mod read;
pub mod weld;
mod write;

pub use error::{AsciiProblem, Location, StlError};
pub use read::{
    ReadOptions, ReadReport, read_stl, read_stl_bytes, read_stl_bytes_with, read_stl_with,
};
pub use weld::{WeldMethod, weld, weld_by_sort, weld_with};
pub use write::{prepare_stl, write_stl, write_stl_to};

/// The two STL encodings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StlFormat {
    /// 80-byte header, `u32` count, 50 bytes per triangle.
    Binary,
    /// `solid … endsolid` text.
    Ascii,
}

//! Exact-coordinate weld of a triangle soup into an indexed [`Mesh`].
//!
//! Semantics, shared by both methods:
//! - Two corners become one vertex iff their `f32` coordinates are bit-for-bit equal after
//!   normalising `-0.0` to `+0.0`. So `-0.0` and `+0.0` weld (they are the same point, and an
//!   exporter that writes `-0` next to `0` would otherwise leave invisible cracks); the welded
//!   vertex stores `+0.0`. This matches `admesh --exact` and the validator's numpy weld. No other
//!   tolerance is applied: nearby but different coordinates stay separate vertices.
//! - NaNs (which the STL readers reject before welding) weld only with the same bit pattern.
//! - Triangle order and corner order are kept: triangle `t` of the output is corner triple `t`
//!   of the input. Vertices are numbered in order of first occurrence, the same order `stl_io`
//!   produces, so results compare index for index.
//! - Nothing is removed: degenerate triangles (two corners welded together) stay, to be reported
//!   by topology analysis.
//!
//! [`weld`] (module `hash`) splits the triangles into one chunk of consecutive triangles per
//! worker thread and welds each chunk on its own, then merges: later chunks look their vertices
//! up in the earlier chunks' tables and number the rest next, which is exactly the global
//! first-occurrence order, so the result is independent of the thread count. Each chunk uses an
//! open-addressing table of 8-byte slots (32-bit hash tag + vertex id; keys are compared
//! against the vertex positions, so the table stays small: on the 2-core VM this was tuned on,
//! first-touching fresh memory costs ~0.8 ms per MB), with software prefetch of the slot a few
//! corners ahead. In front of each table sits a small direct-mapped cache of recent keys: STL
//! files list neighbouring triangles close together, so most repeats of a vertex are answered
//! from L2 (the table stays the authority; the cache only memoises its answers). [`weld_by_sort`]
//! (module `sort`) sorts `(key, corner)` pairs in parallel instead and numbers by a parallel
//! prefix sum; it needs no locality, but even on shuffled triangles it only draws level with
//! the hash weld, so it is kept as the measured alternative.
//! `examples/bench_read.rs` measures both, on the file's triangle order and on shuffled
//! triangles.

use glam::Vec3;
use solidtex_mesh::Mesh;

/// Which weld algorithm [`ReadOptions`](crate::ReadOptions) uses. Both give identical meshes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WeldMethod {
    /// Chunked hash tables ([`weld`]); the default, fastest on files with the usual locality.
    #[default]
    Hash,
    /// Parallel sort of `(key, corner)` pairs ([`weld_by_sort`]).
    Sort,
}

mod hash;
mod sort;
mod table;

/// Below this many corners the sequential weld is faster than spreading the work.
const PARALLEL_MIN_CORNERS: usize = 1 << 16;

/// Corner coordinates by index, as canonical bit patterns (`-0.0` → `+0.0`). Lets the binary
/// reader weld straight from the mapped file without materialising a soup.
pub(crate) trait Corners: Sync {
    /// Number of corners (a multiple of 3).
    fn len(&self) -> usize;
    /// Canonical key of corner `i`.
    fn key(&self, i: usize) -> [u32; 3];
}

/// A soup in memory.
struct Soup<'a>(&'a [Vec3]);

impl Corners for Soup<'_> {
    fn len(&self) -> usize {
        self.0.len()
    }
    #[inline]
    fn key(&self, i: usize) -> [u32; 3] {
        let p = self.0[i];
        [
            canonical_bits(p.x),
            canonical_bits(p.y),
            canonical_bits(p.z),
        ]
    }
}

/// A welded mesh and the first corner with a NaN or infinite coordinate, if any.
pub(crate) struct Welded {
    pub mesh: Mesh,
    pub first_non_finite: Option<usize>,
}

/// Welds with `method`.
pub fn weld_with(triangles: &[[Vec3; 3]], method: WeldMethod) -> Mesh {
    weld_corners(&Soup(corners_of(triangles)), method).mesh
}

/// Welds corners with bit-identical coordinates (`-0.0` = `+0.0`) into shared vertices, keeping
/// the triangle order; see the [module docs](self). Parallel (one chunk of triangles per
/// thread) for large inputs.
///
/// # Panics
/// If the soup has `u32::MAX` corners or more (the readers refuse such files first).
pub fn weld(triangles: &[[Vec3; 3]]) -> Mesh {
    weld_with(triangles, WeldMethod::Hash)
}

/// Same result as [`weld`], computed by a parallel sort of `(key, corner index)` pairs.
///
/// # Panics
/// If the soup has `u32::MAX` corners or more.
pub fn weld_by_sort(triangles: &[[Vec3; 3]]) -> Mesh {
    weld_with(triangles, WeldMethod::Sort)
}

fn corners_of(triangles: &[[Vec3; 3]]) -> &[Vec3] {
    let corners = triangles.as_flattened();
    assert!(
        corners.len() < u32::MAX as usize,
        "weld: too many corners for u32 indices"
    );
    corners
}

/// The weld behind every public entry point and the readers.
pub(crate) fn weld_corners(c: &impl Corners, method: WeldMethod) -> Welded {
    debug_assert!(c.len().is_multiple_of(3) && c.len() < u32::MAX as usize);
    match method {
        WeldMethod::Hash if c.len() < PARALLEL_MIN_CORNERS => hash::weld_chunked(c, 1),
        WeldMethod::Hash => hash::weld_chunked(c, rayon::current_num_threads()),
        WeldMethod::Sort => sort::weld_by_sort(c),
    }
}

/// Bit pattern of a coordinate with `-0.0` mapped to `+0.0`.
#[inline]
pub(crate) fn canonical_bits(x: f32) -> u32 {
    canonical(x.to_bits())
}

/// `-0.0`'s bit pattern mapped to `+0.0`'s.
#[inline]
pub(crate) fn canonical(bits: u32) -> u32 {
    if bits == 0x8000_0000 { 0 } else { bits }
}

#[inline]
pub(super) fn is_finite(k: [u32; 3]) -> bool {
    k.iter().all(|&b| b & 0x7f80_0000 != 0x7f80_0000)
}

#[inline]
pub(super) fn position(k: [u32; 3]) -> Vec3 {
    Vec3::new(
        f32::from_bits(k[0]),
        f32::from_bits(k[1]),
        f32::from_bits(k[2]),
    )
}

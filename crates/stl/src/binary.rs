//! Binary STL: layout, size check, in-place corner access for the weld, parallel encode.
//!
//! Layout (little endian): an 80-byte header, a `u32` triangle count at byte offset 80, then
//! 50 bytes per triangle: normal (3 × f32), three corners (9 × f32), a 2-byte attribute.

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use solidtex_mesh::Mesh;

use crate::error::{Location, StlError};
use crate::weld::{Corners, canonical};

/// Size of the header including the triangle count.
pub(crate) const HEADER_LEN: usize = 84;
/// Size of one triangle record.
pub(crate) const RECORD_LEN: usize = 50;
/// The most triangles a file may hold: every corner needs a `u32` index during the weld.
pub(crate) const MAX_TRIANGLES: u64 = u32::MAX as u64 / 3;

/// The triangle count stored in the header, if the data is long enough to hold one.
pub(crate) fn claimed_count(bytes: &[u8]) -> Option<u32> {
    let count = bytes.get(80..HEADER_LEN)?;
    Some(u32::from_le_bytes(count.try_into().ok()?))
}

/// `84 + 50 · n`, in `u64` so that no claimed count can overflow it.
pub(crate) fn needed_len(claimed: u32) -> u64 {
    HEADER_LEN as u64 + RECORD_LEN as u64 * u64::from(claimed)
}

/// The size-mismatch error for a binary file whose header count disagrees with its length.
/// Nothing is allocated from the claimed count: it is only used in arithmetic.
pub(crate) fn size_mismatch(file: &str, bytes: &[u8], claimed: u32, note: &str) -> StlError {
    let needed = needed_len(claimed);
    let actual = bytes.len() as u64;
    let data = actual - HEADER_LEN as u64;
    let (whole, rest) = (data / RECORD_LEN as u64, data % RECORD_LEN as u64);
    let mut detail = if actual < needed {
        format!(
            "{} bytes missing: the data after the header holds only {whole} whole triangles{} \
             (truncated file or wrong count)",
            needed - actual,
            if rest > 0 {
                format!(" and {rest} stray bytes")
            } else {
                String::new()
            }
        )
    } else if rest == 0 {
        format!(
            "the data after the header holds {whole} whole triangles, {} more than claimed \
             (wrong count or trailing data from byte offset {needed})",
            whole - u64::from(claimed)
        )
    } else {
        format!(
            "{} bytes of trailing data after the last triangle, from byte offset {needed}",
            actual - needed
        )
    };
    detail.push_str(note);
    StlError::SizeMismatch {
        file: file.to_owned(),
        claimed,
        needed,
        actual,
        detail,
    }
}

/// The 80-byte header as text, up to the first NUL, trimmed.
pub(crate) fn header_text(bytes: &[u8]) -> String {
    let header = &bytes[..80.min(bytes.len())];
    let end = header.iter().position(|&b| b == 0).unwrap_or(header.len());
    String::from_utf8_lossy(&header[..end]).trim().to_owned()
}

/// The corners of a binary STL whose length has been checked to be `84 + 50 · n`, read in
/// place from the (mapped) bytes. Stored normals and attribute bytes are skipped: normals follow
/// from the winding.
pub(crate) struct Records<'a> {
    data: &'a [u8],
}

impl<'a> Records<'a> {
    /// The records of `bytes`, or an error if there are more than [`MAX_TRIANGLES`].
    pub(crate) fn new(bytes: &'a [u8], file: &str) -> Result<Self, StlError> {
        let data = &bytes[HEADER_LEN..];
        debug_assert_eq!(data.len() % RECORD_LEN, 0);
        let n = (data.len() / RECORD_LEN) as u64;
        if n > MAX_TRIANGLES {
            return Err(StlError::TooManyTriangles {
                file: file.to_owned(),
                triangles: n,
                max: MAX_TRIANGLES,
            });
        }
        Ok(Records { data })
    }

    /// Byte offset in the data (after the header) of coordinate `axis` of corner `i`.
    #[inline]
    fn offset(i: usize, axis: usize) -> usize {
        RECORD_LEN * (i / 3) + 12 + 12 * (i % 3) + 4 * axis
    }

    /// The error for corner `i`, which has a non-finite coordinate.
    pub(crate) fn non_finite_error(&self, i: usize, file: &str) -> StlError {
        let axis = (0..3)
            .find(|&a| !read_f32(self.data, Self::offset(i, a)).is_finite())
            .unwrap_or(0);
        let at = Self::offset(i, axis);
        StlError::NonFinite {
            file: file.to_owned(),
            triangle: (i / 3) as u64,
            vertex: (i % 3) as u8,
            axis: ['x', 'y', 'z'][axis],
            value: read_f32(self.data, at),
            location: Location::Byte((HEADER_LEN + at) as u64),
        }
    }
}

impl Corners for Records<'_> {
    fn len(&self) -> usize {
        3 * (self.data.len() / RECORD_LEN)
    }

    #[inline]
    fn key(&self, i: usize) -> [u32; 3] {
        // Written out: `[0, 4, 8].map(..)` compiles to an out-of-line closure call per
        // coordinate, which doubled the cost of the weld's scan.
        let at = Self::offset(i, 0);
        let Some(b) = self.data.get(at..at + 12) else {
            return [0; 3];
        };
        let x = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let y = u32::from_le_bytes([b[4], b[5], b[6], b[7]]);
        let z = u32::from_le_bytes([b[8], b[9], b[10], b[11]]);
        [canonical(x), canonical(y), canonical(z)]
    }
}

#[inline]
fn read_f32(bytes: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}

/// Unit facet normal computed in `f64` from the corners (right-hand rule); the zero vector for
/// a degenerate triangle.
pub(crate) fn facet_normal(corners: [Vec3; 3]) -> Vec3 {
    let [a, b, c] = corners.map(|p| p.as_dvec3());
    let n = (b - a).cross(c - a);
    let len = n.length();
    if len > 0.0 && len.is_finite() {
        (n / len).as_vec3()
    } else {
        DVec3::ZERO.as_vec3()
    }
}

/// The 80-byte header naming the tool and version. It must not start with `solid` (readers that
/// sniff the format by that word would take the file for ASCII) and is padded with NUL bytes
/// (admesh, behind the shared validator, prints the header as a C string and runs past a
/// space-padded one).
pub(crate) fn header() -> [u8; 80] {
    let mut h = [0u8; 80];
    let text = format!(
        "binary STL written by solidtex {}",
        env!("CARGO_PKG_VERSION")
    );
    let len = text.len().min(80);
    h[..len].copy_from_slice(&text.as_bytes()[..len]);
    h
}

/// Encodes triangles `range` of `mesh` into `out` (exactly `50 · range.len()` bytes), in
/// parallel. Indices must have been checked.
pub(crate) fn encode(mesh: &Mesh, first: usize, out: &mut [u8]) {
    out.par_chunks_mut(RECORD_LEN * 1024)
        .enumerate()
        .for_each(|(chunk, bytes)| {
            for (k, rec) in bytes.chunks_exact_mut(RECORD_LEN).enumerate() {
                let corners = mesh.corners(first + chunk * 1024 + k);
                let n = facet_normal(corners);
                let values = [n, corners[0], corners[1], corners[2]];
                for (j, v) in values.iter().enumerate() {
                    for (a, x) in v.to_array().iter().enumerate() {
                        let at = 12 * j + 4 * a;
                        rec[at..at + 4].copy_from_slice(&x.to_le_bytes());
                    }
                }
                rec[48..50].copy_from_slice(&[0, 0]);
            }
        });
}

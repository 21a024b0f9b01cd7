//! Streaming 3MF writer: one mesh object, one build item, unit millimetre.
//!
//! The model XML is formatted into a reusable buffer and streamed through the deflate encoder,
//! never held whole in memory (a 7 M-triangle mesh is ~0.5 GB of XML). Coordinates use Rust's
//! shortest round-trip formatting of `f32`, so reading the file back gives the same bits, and a
//! coordinate costs no more digits than it needs.
//!
//! By default ([`WriteOrder::Compact`]) the triangles are written in an order that deflate
//! compresses well (`examples/order_study.rs`): a vertex-cache order, which walks the surface
//! from triangle to neighbouring triangle, vertices numbered by first use in it, and each
//! triangle's corners rotated (which keeps its orientation) so that its indices share the
//! longest leading digits with the previous triangle's. The file holds exactly the mesh's
//! triangles, corner positions and orientations, only numbered and listed differently.

use solidtex_mesh::atomic_file::{Prepared, prepare_atomically};
use std::io::{Seek, Write};
use std::path::Path;
use std::sync::mpsc;

use solidtex_mesh::{Mesh, Vec3};
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipWriter};

use crate::error::{ErrorKind, InvalidMesh, ThreeMfError};
use crate::{CORE_NAMESPACE, MODEL_PART, MODEL_RELATIONSHIP_TYPE};

/// Deflate level of the model part (zlib-rs) by default: [`SMALL_MESH_LEVEL`] up to
/// [`SMALL_MESH_TRIANGLES`] triangles, [`DEFLATE_LEVEL`] above. Measured by
/// `examples/bench_3mf.rs` (`LEVELS=1`) on the compact model XML of a 14 k-triangle decimated
/// dots cube (0.95 MB of XML), the 240 k-triangle `study_small_dots` output (17 MB) and a 0.1 mm
/// remeshed cube (553 k triangles, 37 MB), size and deflate CPU time relative to level 5:
/// level 3 +4 % / +8 % / +10 % for 0.5×; level 6 −0.2 % / −0.05 % / +0.1 % for 1.5–1.8×;
/// level 7 −5.8 % / −5.5 % / −5.4 % for 2.5–2.7×; level 8 −6 % / −6.4 % / −6.9 % for 7–10×;
/// level 9 larger than 8 for 3.5–6×. (Levels 1–3 are zlib's greedy matcher, 4 and up the lazy
/// one; 7 is the first with a longer lazy-match horizon.)
const DEFLATE_LEVEL: i64 = 5;
/// Level 7 costs 1.2–2 µs of CPU per triangle more than level 5 (same measurement): up to
/// [`SMALL_MESH_TRIANGLES`] that is at most ~0.2 s of a write, for files ~5.5 % smaller; above,
/// it would grow past a few hundred ms (~0.8 s more for 600 k triangles), which the end-to-end
/// budget of a large textured part does not have.
const SMALL_MESH_LEVEL: i64 = 7;
const SMALL_MESH_TRIANGLES: usize = 100_000;
/// Cache size of the FIFO vertex-cache order of [`WriteOrder::Compact`]: 16 was the best or
/// within 0.5 % of the best of 8, 12, 16, 20, 24 and 32 on every mesh measured.
const FIFO_CACHE: u32 = 16;
/// Model XML bytes buffered before they go to the compressor.
const CHUNK: usize = 1 << 16;
/// Above this estimated part size, write ZIP64 records (a part over 4 GiB needs them).
const ZIP64_THRESHOLD: u64 = 3 << 30;

const CONTENT_TYPES: &str = concat!(
    r#"<?xml version="1.0" encoding="UTF-8"?>"#,
    "\n",
    r#"<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">"#,
    r#"<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>"#,
    r#"<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>"#,
    "</Types>\n"
);

/// How [`write_3mf_with`] lists the mesh's vertices and triangles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WriteOrder {
    /// The default: reordered for size, 3–22 % smaller than the mesh in Morton order
    /// (`solidtex_mesh::order`) on the meshes measured (`examples/bench_3mf.rs`). Triangles in
    /// meshoptimizer's FIFO vertex-cache order (a walk from triangle to neighbouring triangle),
    /// vertices numbered by first use in it (unreferenced ones last), each triangle's corners
    /// rotated to share the most leading digits with the previous triangle's. Reading the file
    /// back gives the same triangles (the same `f32` corner positions, the same orientation)
    /// and the same vertex positions, numbered and listed differently.
    #[default]
    Compact,
    /// Vertices and triangles exactly as in the mesh (index for index, corner for corner).
    AsGiven,
}

/// Options of [`write_3mf_with`] and [`write_3mf_to_with`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// Default [`WriteOrder::Compact`].
    pub order: WriteOrder,
    /// Deflate level of the model part, 1 (fastest) to 9 (an error otherwise). Default `None`:
    /// 7 for meshes of up to 100 000 triangles, 5 for larger ones, where level 7 would add
    /// more than a few hundred ms to the write (~5.5 % smaller files for 2.5× the deflate time;
    /// measured by `examples/bench_3mf.rs`).
    pub deflate_level: Option<u8>,
}

/// Writes `mesh` as a 3MF file (unit millimetre) with the default [`WriteOptions`], atomically:
/// the package is written to a temporary file next to `path` and renamed over it only when
/// complete.
pub fn write_3mf(path: &Path, mesh: &Mesh) -> Result<(), ThreeMfError> {
    write_3mf_with(path, mesh, &WriteOptions::default())
}

/// [`write_3mf`] with options.
pub fn write_3mf_with(path: &Path, mesh: &Mesh, opts: &WriteOptions) -> Result<(), ThreeMfError> {
    prepare_3mf_with(path, mesh, opts)?
        .commit()
        .map_err(|e| ThreeMfError::new(path, ErrorKind::Write(e)))
}

/// The first phase of [`write_3mf_with`], for a mesh written together with other outputs: the
/// complete package is written and synced beside `path`, which changes only at the commit
/// ([`solidtex_mesh::atomic_file::commit_all`]); dropping the handle deletes the temporary.
pub fn prepare_3mf_with(
    path: &Path,
    mesh: &Mesh,
    opts: &WriteOptions,
) -> Result<Prepared, ThreeMfError> {
    let err = |kind: ErrorKind| ThreeMfError::new(path, kind);
    check(mesh, opts).map_err(err)?;
    prepare_atomically(
        path,
        ".3mf.tmp",
        |e| err(ErrorKind::Write(e)),
        |out| write_package(out, mesh, opts).map(drop).map_err(err),
    )
}

/// Writes `mesh` as a 3MF package into `writer` with the default [`WriteOptions`] and returns
/// the writer. Errors name the file as `<writer>`.
pub fn write_3mf_to<W: Write + Seek>(writer: W, mesh: &Mesh) -> Result<W, ThreeMfError> {
    write_3mf_to_with(writer, mesh, &WriteOptions::default())
}

/// [`write_3mf_to`] with options.
pub fn write_3mf_to_with<W: Write + Seek>(
    writer: W,
    mesh: &Mesh,
    opts: &WriteOptions,
) -> Result<W, ThreeMfError> {
    let err = |kind| ThreeMfError::new("<writer>", kind);
    check(mesh, opts).map_err(err)?;
    write_package(writer, mesh, opts).map_err(err)
}

/// Refuses what cannot be written before anything is.
fn check(mesh: &Mesh, opts: &WriteOptions) -> Result<(), ErrorKind> {
    check_mesh(mesh).map_err(ErrorKind::InvalidMesh)?;
    match opts.deflate_level {
        Some(level) if !(1..=9).contains(&level) => Err(ErrorKind::DeflateLevel(level)),
        _ => Ok(()),
    }
}

/// 3MF needs at least one triangle, indices in range and finite coordinates.
fn check_mesh(mesh: &Mesh) -> Result<(), InvalidMesh> {
    if mesh.triangles.is_empty() {
        return Err(InvalidMesh::Empty);
    }
    let n = mesh.positions.len();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if let Some(&index) = tri.iter().find(|&&i| i as usize >= n) {
            return Err(InvalidMesh::IndexOutOfRange {
                triangle: t,
                index,
                vertex_count: n,
            });
        }
    }
    if let Some(vertex) = mesh.positions.iter().position(|p| !p.is_finite()) {
        return Err(InvalidMesh::NonFinite { vertex });
    }
    Ok(())
}

fn write_package<W: Write + Seek>(
    writer: W,
    mesh: &Mesh,
    opts: &WriteOptions,
) -> Result<W, ErrorKind> {
    let mut zip = ZipWriter::new(QuietAfterError::new(writer).map_err(ErrorKind::Write)?);
    let gate =
        write_parts(&mut zip, mesh, opts).and_then(|()| zip.finish().map_err(write_error))?;
    gate.into_inner()
}

/// A write error of the package: the operating system's error as it is, a ZIP one in words.
fn write_error(e: zip::result::ZipError) -> ErrorKind {
    match e {
        zip::result::ZipError::Io(e) => ErrorKind::Write(e),
        other => ErrorKind::Write(std::io::Error::other(other.to_string())),
    }
}

fn write_parts<W: Write + Seek>(
    zip: &mut ZipWriter<W>,
    mesh: &Mesh,
    opts: &WriteOptions,
) -> Result<(), ErrorKind> {
    write_entries(zip, mesh, opts).map_err(|e| match e {
        ErrorKind::Io(e) => ErrorKind::Write(e),
        ErrorKind::Zip(e) => write_error(e),
        other => other,
    })
}

fn write_entries<W: Write + Seek>(
    zip: &mut ZipWriter<W>,
    mesh: &Mesh,
    opts: &WriteOptions,
) -> Result<(), ErrorKind> {
    let small = SimpleFileOptions::default().compression_method(CompressionMethod::Deflated);
    zip.start_file("[Content_Types].xml", small)?;
    zip.write_all(CONTENT_TYPES.as_bytes())?;
    zip.start_file("_rels/.rels", small)?;
    write!(
        zip,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <Relationships xmlns=\"http://schemas.openxmlformats.org/package/2006/relationships\">\
         <Relationship Target=\"/{MODEL_PART}\" Id=\"rel0\" Type=\"{MODEL_RELATIONSHIP_TYPE}\"/>\
         </Relationships>\n"
    )?;

    // ~60 bytes per vertex and per triangle line at most.
    let estimate = 60 * (mesh.positions.len() as u64 + mesh.triangles.len() as u64);
    let model = small
        .compression_level(Some(opts.deflate_level.map_or_else(
            || {
                if mesh.triangles.len() <= SMALL_MESH_TRIANGLES {
                    SMALL_MESH_LEVEL
                } else {
                    DEFLATE_LEVEL
                }
            },
            i64::from,
        )))
        .large_file(estimate > ZIP64_THRESHOLD);
    zip.start_file(MODEL_PART, model)?;
    match opts.order {
        WriteOrder::Compact => {
            let (positions, triangles) = compact_order(mesh);
            write_model(zip, &positions, &triangles, true)?;
        }
        WriteOrder::AsGiven => write_model(zip, &mesh.positions, &mesh.triangles, false)?,
    }
    Ok(())
}

/// The writer under the [`ZipWriter`]: passes everything through until the first error, then
/// accepts and discards everything. Why: `ZipWriter` finishes an unfinished archive in its
/// `Drop` and prints to stderr when that fails (`ZipWriter::drop: failed to finalize archive`,
/// audit13 A8), which on a full disk it always does. After an error the package is abandoned
/// (the temporary file is deleted), so its finishing writes can go nowhere, silently. Positions
/// are kept counting so the zip writer's offset arithmetic stays consistent.
struct QuietAfterError<W> {
    inner: W,
    /// The first error, kept to refuse a package whose writer saw one even if `zip` went on.
    failed: Option<std::io::Error>,
    position: u64,
    end: u64,
}

impl<W: Write + Seek> QuietAfterError<W> {
    fn new(mut inner: W) -> std::io::Result<Self> {
        let position = inner.stream_position()?;
        Ok(QuietAfterError {
            inner,
            failed: None,
            position,
            end: position,
        })
    }

    fn into_inner(self) -> Result<W, ErrorKind> {
        match self.failed {
            None => Ok(self.inner),
            Some(e) => Err(ErrorKind::Write(e)),
        }
    }

    /// Records the first error and passes it on; what follows is discarded.
    fn fail(&mut self, e: std::io::Error) -> std::io::Error {
        self.failed = Some(std::io::Error::new(e.kind(), e.to_string()));
        e
    }
}

impl<W: Write + Seek> Write for QuietAfterError<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = if self.failed.is_some() {
            buf.len()
        } else {
            self.inner.write(buf).map_err(|e| self.fail(e))?
        };
        self.position += n as u64;
        self.end = self.end.max(self.position);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.failed.is_some() {
            return Ok(());
        }
        self.inner.flush().map_err(|e| self.fail(e))
    }
}

impl<W: Write + Seek> Seek for QuietAfterError<W> {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        use std::io::SeekFrom;
        if self.failed.is_none() {
            self.position = self.inner.seek(to).map_err(|e| self.fail(e))?;
        } else {
            let from = |base: u64, delta: i64| base.saturating_add_signed(delta);
            self.position = match to {
                SeekFrom::Start(p) => p,
                SeekFrom::Current(d) => from(self.position, d),
                SeekFrom::End(d) => from(self.end, d),
            };
        }
        self.end = self.end.max(self.position);
        Ok(self.position)
    }
}

/// The model part. It is formatted on a helper thread while this one compresses: formatting
/// is about a third of the work and deflate the rest, so on two cores they overlap.
/// `rotate`: rotate each triangle's corners for size ([`rotate_for_prefix`]).
fn write_model(
    out: &mut impl Write,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    rotate: bool,
) -> std::io::Result<()> {
    let (full_tx, full_rx) = mpsc::sync_channel::<Vec<u8>>(4);
    let (free_tx, free_rx) = mpsc::channel::<Vec<u8>>();
    std::thread::scope(move |scope| {
        scope.spawn(move || {
            // Hands over a full buffer and takes back a recycled one; false once the receiver
            // has given up (a write error), which stops the formatting.
            let mut emit = |buf: &mut Vec<u8>| {
                let mut next = free_rx
                    .try_recv()
                    .unwrap_or_else(|_| Vec::with_capacity(CHUNK + 256));
                next.clear();
                full_tx.send(std::mem::replace(buf, next)).is_ok()
            };
            format_model(positions, triangles, rotate, &mut emit);
        });
        // Owned here so an early error return drops it, which unblocks the formatter.
        let chunks = full_rx;
        for chunk in chunks.iter() {
            out.write_all(&chunk)?;
            let _ = free_tx.send(chunk);
        }
        Ok(())
    })
}

/// Formats the model XML in chunks of about [`CHUNK`] bytes, passed to `emit`.
fn format_model(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    rotate: bool,
    emit: &mut impl FnMut(&mut Vec<u8>) -> bool,
) {
    let mut buf: Vec<u8> = Vec::with_capacity(CHUNK + 256);
    // Writing into a Vec cannot fail: the results below are ignored for that reason.
    let _ = write!(
        buf,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <model unit=\"millimeter\" xml:lang=\"en-US\" xmlns=\"{CORE_NAMESPACE}\">\n\
         <resources>\n<object id=\"1\" type=\"model\">\n<mesh>\n<vertices>\n"
    );
    for p in positions {
        // `{}` on f32 is the shortest decimal that parses back to the same f32, never exponent
        // notation (which xs:double would allow, but some readers do not).
        let _ = writeln!(buf, "<vertex x=\"{}\" y=\"{}\" z=\"{}\"/>", p.x, p.y, p.z);
        if buf.len() >= CHUNK && !emit(&mut buf) {
            return;
        }
    }
    buf.extend_from_slice(b"</vertices>\n<triangles>\n");
    let mut previous = [Decimal::default(); 3];
    for &t in triangles {
        let mut d = t.map(Decimal::of);
        if rotate {
            d = rotate_for_prefix(d, &previous);
            previous = d;
        }
        // Written from the digits the rotation needed anyway, without `fmt`.
        for (attribute, d) in [&b"<triangle v1=\""[..], b"\" v2=\"", b"\" v3=\""]
            .into_iter()
            .zip(&d)
        {
            buf.extend_from_slice(attribute);
            buf.extend_from_slice(d.as_bytes());
        }
        buf.extend_from_slice(b"\"/>\n");
        if buf.len() >= CHUNK && !emit(&mut buf) {
            return;
        }
    }
    buf.extend_from_slice(
        b"</triangles>\n</mesh>\n</object>\n</resources>\n<build>\n<item objectid=\"1\"/>\n</build>\n</model>\n",
    );
    emit(&mut buf);
}

/// The mesh's vertices and triangles in the order [`WriteOrder::Compact`] writes them (before
/// the corner rotation, which the formatter does): triangles in meshoptimizer's FIFO
/// vertex-cache order (Tipsify), which walks the surface in fans from triangle to neighbouring
/// triangle, so consecutive lines name the same few vertices; vertices numbered by first use in
/// that order, so the indices in a stretch of lines are close numbers with common leading
/// digits and consecutive vertices are neighbours on the surface (their coordinates share
/// leading digits too). Unreferenced vertices keep their relative order, at the end.
///
/// Measured in `examples/order_study.rs` against the Morton order (`solidtex_mesh::order`),
/// meshoptimizer's default and strip vertex-cache orders and FIFO caches of 8–32: within 1.5 %
/// of the best on every mesh tried (0.3–2 % behind the default order on decimated meshes,
/// 2 % ahead of it on a regular remesh) and 3× faster than the default order (0.04 s for
/// 550 k triangles). The input order hardly matters (within 0.5 % from Morton or file order).
fn compact_order(mesh: &Mesh) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut triangles = mesh.triangles.clone();
    meshopt::optimize_vertex_cache_fifo_in_place(
        triangles.as_flattened_mut(),
        mesh.vertex_count(),
        FIFO_CACHE,
    );
    const UNSEEN: u32 = u32::MAX;
    let mut new_id = vec![UNSEEN; mesh.vertex_count()];
    let mut positions = Vec::with_capacity(mesh.vertex_count());
    for v in triangles.as_flattened_mut() {
        let id = &mut new_id[*v as usize];
        if *id == UNSEEN {
            *id = positions.len() as u32;
            positions.push(mesh.positions[*v as usize]);
        }
        *v = *id;
    }
    for (v, id) in new_id.iter().enumerate() {
        if *id == UNSEEN {
            positions.push(mesh.positions[v]);
        }
    }
    (positions, triangles)
}

/// The decimal digits of an index, as written (ASCII).
#[derive(Clone, Copy, Default, PartialEq, Eq, Debug)]
struct Decimal {
    digits: [u8; 10],
    len: u8,
}

impl Decimal {
    fn of(mut v: u32) -> Self {
        let mut d = Decimal::default();
        // Filled from the right, then moved to the front.
        let mut start = d.digits.len();
        loop {
            start -= 1;
            d.digits[start] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        d.len = (d.digits.len() - start) as u8;
        d.digits.copy_within(start.., 0);
        d.digits[d.len as usize..].fill(0);
        d
    }

    fn as_bytes(&self) -> &[u8] {
        &self.digits[..self.len as usize]
    }

    /// Length of the common leading digits of `self` and `other`.
    fn common_prefix(&self, other: &Decimal) -> usize {
        self.as_bytes()
            .iter()
            .zip(other.as_bytes())
            .take_while(|(a, b)| a == b)
            .count()
    }
}

/// The rotation of a triangle's indices `d` (the same triangle, the same orientation) that
/// shares the most leading digits with `previous`, the indices of the triangle written before
/// it, attribute by attribute: deflate then finds a long match (`" v2="12345`) and spends
/// literals only on the digits that differ. Ties go to the rotation with the largest index
/// (usually the vertex the triangle introduces) last, then to the earliest rotation. Measured
/// (`examples/order_study.rs`): the triangles section 8–12 % smaller than unrotated on
/// textured meshes, and 1–2 % smaller than the smallest index first or the largest last.
fn rotate_for_prefix(d: [Decimal; 3], previous: &[Decimal; 3]) -> [Decimal; 3] {
    // shared[k][j]: leading digits index j has in common with the previous triangle's k-th.
    let shared = previous.map(|p| d.map(|x| x.common_prefix(&p)));
    let largest = |i: usize| {
        let last = d[(i + 2) % 3];
        // Decimal order is numeric order for equal lengths.
        d.iter()
            .all(|x| (x.len, x.digits) <= (last.len, last.digits))
    };
    let key = |i: usize| {
        (
            (0..3).map(|k| shared[k][(k + i) % 3]).sum::<usize>(),
            largest(i),
        )
    };
    let mut best = 0;
    for i in 1..3 {
        if key(i) > key(best) {
            best = i;
        }
    }
    [d[best], d[(best + 1) % 3], d[(best + 2) % 3]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compact_order_renumbers_by_a_permutation() {
        // Positions name their original index, so the renumbering can be traced back: every
        // written triangle must be an original triangle (same corners, same cycle), each used
        // once, and every original vertex must appear exactly once.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = |n: u32| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % n as u64) as u32
        };
        for round in 0..50 {
            let n = 1 + next(40);
            let positions = (0..n).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
            let triangles = (0..1 + next(90))
                .map(|_| [next(n), next(n), next(n)])
                .collect();
            let mesh = Mesh::new(positions, triangles);
            let (positions, triangles) = compact_order(&mesh);
            let original = |v: u32| positions[v as usize].x as u32;
            let mut seen: Vec<u32> = positions.iter().map(|p| p.x as u32).collect();
            seen.sort_unstable();
            assert_eq!(seen, (0..n).collect::<Vec<_>>(), "round {round}");
            let canonical = |t: [u32; 3]| {
                [t, [t[1], t[2], t[0]], [t[2], t[0], t[1]]]
                    .into_iter()
                    .min()
                    .unwrap()
            };
            let mut written: Vec<_> = triangles
                .iter()
                .map(|t| canonical(t.map(original)))
                .collect();
            let mut given: Vec<_> = mesh.triangles.iter().map(|&t| canonical(t)).collect();
            written.sort_unstable();
            given.sort_unstable();
            assert_eq!(written, given, "round {round}");
        }
    }

    #[test]
    fn decimals_are_the_display_digits() {
        for v in [0, 7, 10, 99, 100, 123_456, 1_000_000_000, u32::MAX] {
            assert_eq!(Decimal::of(v).as_bytes(), v.to_string().as_bytes());
        }
        assert_eq!(Decimal::of(12_345).common_prefix(&Decimal::of(12_399)), 3);
        assert_eq!(Decimal::of(1234).common_prefix(&Decimal::of(123)), 3);
    }

    #[test]
    fn the_rotation_follows_the_previous_triangle_and_keeps_the_cycle() {
        let rotate = |t: [u32; 3], prev: [u32; 3]| {
            rotate_for_prefix(t.map(Decimal::of), &prev.map(Decimal::of)).map(|d| {
                std::str::from_utf8(d.as_bytes())
                    .unwrap()
                    .parse::<u32>()
                    .unwrap()
            })
        };
        // 1201 lines up with 1200, 1235 with 1234: the rotation (1201, 1235, 1300).
        assert_eq!(
            rotate([1235, 1300, 1201], [1200, 1234, 1299]),
            [1201, 1235, 1300]
        );
        // Nothing shared: the largest index last.
        assert_eq!(rotate([9, 7, 8], [0, 0, 0]), [7, 8, 9]);
        assert_eq!(rotate([5, 6, 4], [0, 0, 0]), [4, 5, 6]);
    }
}

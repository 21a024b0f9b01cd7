//! Streaming 3MF writer: one mesh object, one build item, unit millimetre.
//!
//! The model XML is formatted into a reusable buffer and streamed through the deflate encoder,
//! never held whole in memory (a 7 M-triangle mesh is ~0.5 GB of XML). Coordinates use Rust's
//! shortest round-trip formatting of `f32`, so reading the file back gives the same bits, and a
//! coordinate costs no more digits than it needs.

use solidtex_mesh::atomic_file::write_atomically;
use std::io::{Seek, Write};
use std::path::Path;
use std::sync::mpsc;

use solidtex_mesh::Mesh;
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipWriter};

use crate::error::{ErrorKind, InvalidMesh, ThreeMfError};
use crate::{CORE_NAMESPACE, MODEL_PART, MODEL_RELATIONSHIP_TYPE};

/// Deflate level of the model part (zlib-rs). Measured by `examples/bench_3mf.rs` on the
/// spatially ordered model XML of three meshes (a decimated dots cube, 0.95 MB of XML; a
/// 0.1 mm remeshed cube, 37 MB; a 2 M-triangle displaced box, 149 MB), size relative to level 3
/// and deflate wall time (noisy shared machine) relative to level 3:
/// level 4 −2 % / −3 % / −1.5 % for 1.4–1.7×; level 5 −4 % / −8 % / −4 % for 1.5–1.9×;
/// level 6 no smaller than 5 for 3–4× its time; level 9 −8 % / −14 % / −8 % for 7–13×.
/// Level 5 is where the size stops paying for the time. (Levels 1–3 are zlib's greedy
/// matcher, 4 and up the lazy one.)
const DEFLATE_LEVEL: i64 = 5;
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

/// Writes `mesh` as a 3MF file (unit millimetre), atomically: the package is written to a
/// temporary file next to `path` and renamed over it only when complete.
pub fn write_3mf(path: &Path, mesh: &Mesh) -> Result<(), ThreeMfError> {
    let err = |kind: ErrorKind| ThreeMfError::new(path, kind);
    check_mesh(mesh).map_err(|e| err(ErrorKind::InvalidMesh(e)))?;
    write_atomically(
        path,
        ".3mf.tmp",
        |e| err(e.into()),
        |out| write_package(out, mesh).map(drop).map_err(err),
    )
}

/// Writes `mesh` as a 3MF package into `writer` and returns the writer. Errors name the file as
/// `<writer>`.
pub fn write_3mf_to<W: Write + Seek>(writer: W, mesh: &Mesh) -> Result<W, ThreeMfError> {
    let err = |kind| ThreeMfError::new("<writer>", kind);
    check_mesh(mesh).map_err(|e| err(ErrorKind::InvalidMesh(e)))?;
    write_package(writer, mesh).map_err(err)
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

fn write_package<W: Write + Seek>(writer: W, mesh: &Mesh) -> Result<W, ErrorKind> {
    let mut zip = ZipWriter::new(writer);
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
        .compression_level(Some(DEFLATE_LEVEL))
        .large_file(estimate > ZIP64_THRESHOLD);
    zip.start_file(MODEL_PART, model)?;
    write_model(&mut zip, mesh)?;
    Ok(zip.finish()?)
}

/// The model part. It is formatted on a helper thread while this one compresses: formatting
/// is about a third of the work and deflate the rest, so on two cores they overlap.
fn write_model(out: &mut impl Write, mesh: &Mesh) -> std::io::Result<()> {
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
            format_model(mesh, &mut emit);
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
fn format_model(mesh: &Mesh, emit: &mut impl FnMut(&mut Vec<u8>) -> bool) {
    let mut buf: Vec<u8> = Vec::with_capacity(CHUNK + 256);
    // Writing into a Vec cannot fail: the results below are ignored for that reason.
    let _ = write!(
        buf,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <model unit=\"millimeter\" xml:lang=\"en-US\" xmlns=\"{CORE_NAMESPACE}\">\n\
         <resources>\n<object id=\"1\" type=\"model\">\n<mesh>\n<vertices>\n"
    );
    for p in &mesh.positions {
        // `{}` on f32 is the shortest decimal that parses back to the same f32, never exponent
        // notation (which xs:double would allow, but some readers do not).
        let _ = writeln!(buf, "<vertex x=\"{}\" y=\"{}\" z=\"{}\"/>", p.x, p.y, p.z);
        if buf.len() >= CHUNK && !emit(&mut buf) {
            return;
        }
    }
    buf.extend_from_slice(b"</vertices>\n<triangles>\n");
    for t in &mesh.triangles {
        let _ = writeln!(
            buf,
            "<triangle v1=\"{}\" v2=\"{}\" v3=\"{}\"/>",
            t[0], t[1], t[2]
        );
        if buf.len() >= CHUNK && !emit(&mut buf) {
            return;
        }
    }
    buf.extend_from_slice(
        b"</triangles>\n</mesh>\n</object>\n</resources>\n<build>\n<item objectid=\"1\"/>\n</build>\n</model>\n",
    );
    emit(&mut buf);
}

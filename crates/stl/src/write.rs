//! Writing: mesh checks, binary/ASCII encoding, atomic replacement of the target file.

use std::io::Write;
use std::path::Path;

use rayon::prelude::*;
use solidtex_mesh::Mesh;
use solidtex_mesh::atomic_file::{Prepared, prepare_atomically};

use crate::error::StlError;
use crate::{StlFormat, ascii, binary};

/// Triangles encoded per batch: bounds the encode buffer (3.2 MB) for any mesh size.
const BATCH_TRIANGLES: usize = 64 * 1024;

/// Writes `mesh` to `path` atomically: the data goes to a temporary file in the target
/// directory, is flushed to disk, and is then renamed over `path`. On any error the temporary
/// file is removed and an existing `path` is untouched. A new file gets mode 0644 (Unix); a
/// replaced file keeps its permissions.
pub fn write_stl(path: &Path, mesh: &Mesh, format: StlFormat) -> Result<(), StlError> {
    prepare_stl(path, mesh, format)?
        .commit()
        .map_err(|source| StlError::Write {
            file: path.display().to_string(),
            source,
        })
}

/// The first phase of [`write_stl`], for a mesh written together with other outputs: the
/// complete file is written and synced beside `path`, which changes only at the commit
/// ([`solidtex_mesh::atomic_file::commit_all`]); dropping the handle deletes the temporary.
pub fn prepare_stl(path: &Path, mesh: &Mesh, format: StlFormat) -> Result<Prepared, StlError> {
    let file = path.display().to_string();
    check_mesh(mesh, format, &file)?;
    if path.is_dir() {
        return Err(StlError::IsDirectory { file });
    }
    let werr = |source| StlError::Write {
        file: file.clone(),
        source,
    };
    prepare_atomically(path, ".stl.tmp", werr, |w| {
        encode(w, mesh, format).map_err(werr)
    })
}

/// Writes `mesh` as STL to `writer` (not atomic: the writer sees the data as it is produced).
/// Errors name the target as `<stream>`.
pub fn write_stl_to(
    writer: &mut impl Write,
    mesh: &Mesh,
    format: StlFormat,
) -> Result<(), StlError> {
    let file = "<stream>";
    check_mesh(mesh, format, file)?;
    encode(writer, mesh, format).map_err(|source| StlError::Write {
        file: file.to_owned(),
        source,
    })
}

/// Every index in range, every referenced coordinate finite, the count fits the format.
fn check_mesh(mesh: &Mesh, format: StlFormat, file: &str) -> Result<(), StlError> {
    if format == StlFormat::Binary && mesh.triangles.len() as u64 > u64::from(u32::MAX) {
        return Err(StlError::TooManyTriangles {
            file: file.to_owned(),
            triangles: mesh.triangles.len() as u64,
            max: u64::from(u32::MAX),
        });
    }
    let nv = mesh.positions.len();
    let bad = mesh
        .triangles
        .par_iter()
        .enumerate()
        .find_first(|(_, tri)| {
            tri.iter()
                .any(|&v| (v as usize) >= nv || !mesh.positions[v as usize].is_finite())
        });
    let Some((t, tri)) = bad else { return Ok(()) };
    let (c, v) = tri
        .iter()
        .enumerate()
        .find(|&(_, &v)| (v as usize) >= nv || !mesh.positions[v as usize].is_finite())
        .map(|(c, &v)| (c, v as usize))
        .unwrap_or_default();
    let problem = if v >= nv {
        format!("triangle {t} corner {c} refers to vertex {v}, but the mesh has {nv} vertices")
    } else {
        format!(
            "triangle {t} corner {c}: vertex {v} has a non-finite coordinate {}",
            mesh.positions[v]
        )
    };
    Err(StlError::InvalidMesh {
        file: file.to_owned(),
        problem,
    })
}

/// Encodes a checked mesh.
fn encode(w: &mut impl Write, mesh: &Mesh, format: StlFormat) -> std::io::Result<()> {
    match format {
        StlFormat::Ascii => ascii::write(w, mesh, "solidtex"),
        StlFormat::Binary => {
            w.write_all(&binary::header())?;
            w.write_all(&(mesh.triangles.len() as u32).to_le_bytes())?;
            let mut buf = vec![0u8; binary::RECORD_LEN * BATCH_TRIANGLES.min(mesh.triangles.len())];
            for first in (0..mesh.triangles.len()).step_by(BATCH_TRIANGLES) {
                let count = BATCH_TRIANGLES.min(mesh.triangles.len() - first);
                let out = &mut buf[..binary::RECORD_LEN * count];
                binary::encode(mesh, first, out);
                w.write_all(out)?;
            }
            Ok(())
        }
    }
}

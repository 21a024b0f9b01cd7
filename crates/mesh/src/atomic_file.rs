//! Atomic replacement of an output file, shared by every writer (STL, 3MF, PNG).
//!
//! The data goes to a temporary file in the target directory (so the final rename stays on one
//! file system, atomic on POSIX), is flushed and synced, gets the permissions a user expects,
//! and is renamed over the target only when complete. On any error the temporary file is
//! deleted and an existing target is untouched: a reader never sees half a file.

use std::fs::{self, File, Permissions};
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Writes `path` atomically through `write`, which receives a buffered writer on the temporary
/// file. `suffix` ends the temporary name (e.g. `".stl.tmp"`); `io_error` turns the I/O errors
/// of creating, flushing, syncing and renaming into the caller's error type (they never name the
/// temporary file: the caller names `path`). A new file gets mode 0644 on Unix; a replaced file
/// keeps its permissions.
pub fn write_atomically<E>(
    path: &Path,
    suffix: &str,
    io_error: impl Fn(io::Error) -> E,
    write: impl FnOnce(&mut BufWriter<&File>) -> Result<(), E>,
) -> Result<(), E> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let tmp = tempfile::Builder::new()
        .prefix(".solidtex-")
        .suffix(suffix)
        .tempfile_in(dir)
        // Without tempfile's "at path <temporary name>": the caller's message names `path`,
        // this one the directory, which is what a user has to fix.
        .map_err(|e| io_error(io::Error::new(e.kind(), cannot_create_in(dir, e.kind()))))?;
    {
        let mut out = BufWriter::with_capacity(1 << 20, tmp.as_file());
        write(&mut out)?;
        out.flush().map_err(&io_error)?;
    }
    let permissions = final_permissions(path, tmp.as_file()).map_err(&io_error)?;
    tmp.as_file()
        .set_permissions(permissions)
        .map_err(&io_error)?;
    tmp.as_file().sync_all().map_err(&io_error)?;
    tmp.persist(path).map_err(|e| io_error(e.error))?;
    Ok(())
}

/// Why no file can be created in `dir`, in the words a user acts on.
fn cannot_create_in(dir: &Path, kind: io::ErrorKind) -> String {
    let dir = dir.display();
    match kind {
        io::ErrorKind::NotFound => format!("the directory {dir} does not exist"),
        io::ErrorKind::NotADirectory => format!("{dir} is not a directory"),
        io::ErrorKind::PermissionDenied => format!("no permission to create a file in {dir}"),
        io::ErrorKind::ReadOnlyFilesystem => format!("{dir} is on a read-only file system"),
        io::ErrorKind::StorageFull => format!("no space left in {dir}"),
        other => format!("cannot create a file in {dir}: {other}"),
    }
}

/// Permissions of the finished file: those of the file it replaces, else 0644 on Unix (the
/// temporary file is created 0600, which is not what a user expects of an output).
fn final_permissions(path: &Path, tmp: &File) -> io::Result<Permissions> {
    if let Ok(existing) = fs::metadata(path) {
        return Ok(existing.permissions());
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp;
        Ok(Permissions::from_mode(0o644))
    }
    #[cfg(not(unix))]
    {
        Ok(tmp.metadata()?.permissions())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        fs::write(&path, b"old").unwrap();
        let r: Result<(), io::Error> = write_atomically(
            &path,
            ".tmp",
            |e| e,
            |w| {
                w.write_all(b"partial")?;
                Err(io::Error::other("encoder failed"))
            },
        );
        assert_eq!(r.unwrap_err().to_string(), "encoder failed");
        assert_eq!(fs::read(&path).unwrap(), b"old");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_new_file_is_complete_and_readable_by_others() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("new.bin");
        write_atomically(&path, ".tmp", |e| e, |w| w.write_all(b"data")).unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"data");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = fs::metadata(&path).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o644);
        }
    }

    #[test]
    fn a_missing_directory_is_named_once() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("no_such_dir");
        let path = missing.join("out.bin");
        let e = write_atomically(&path, ".tmp", |e| e, |w| w.write_all(b"data")).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        let text = e.to_string();
        assert_eq!(
            text,
            format!("the directory {} does not exist", missing.display())
        );
        assert!(!path.exists());
    }
}

//! Atomic replacement of an output file, shared by every writer (STL, 3MF, PNG, the report).
//!
//! The data goes to a temporary file in the target directory (so the final rename stays on one
//! file system, atomic on POSIX), is flushed and synced, gets the permissions a user expects,
//! and is renamed over the target only when complete. On any error the temporary file is
//! deleted and an existing target is untouched: a reader never sees half a file.
//!
//! What the target is decides how it is written (audit13 A9, A14):
//! - a regular file, or nothing yet: the atomic replacement above;
//! - a symlink: followed (through every link, also a dangling one) to the file it names, and
//!   that file is replaced atomically, its temporary beside it, the link kept. Replacing the
//!   link would leave the target unwritten (`out.stl -> /mnt/printer/queue/out.stl`); `cp` and a
//!   shell redirection write through links too;
//! - a FIFO or a character device (`/dev/null`, `/dev/stdout`'s terminal): written into
//!   directly, no temporary and no rename. Renaming a file over it would replace the device for
//!   every process on the machine (as root, `--report /dev/null` left /dev/null a regular file);
//!   writing into it is what the user asked for, as with `cp` or `>`. Opening a FIFO waits for
//!   its reader, as a shell does;
//! - a block device, a directory or a socket: refused before anything is written. A block
//!   device holds a file system, so writing a report over its first bytes would destroy data
//!   and is never what was meant.
//!
//! Outputs that go together (a mesh, its preview, its report) are written in two phases, so a
//! failure of one replaces none (audit14 B6): [`prepare_atomically`] writes and syncs each into
//! its temporary, and [`commit_all`] renames them only once all were prepared.
//!
//! On Linux the temporary has no name while it is written (`O_TMPFILE`, audit19 F2): a process
//! killed outright (`kill -9`, the OOM killer, a power cut) leaves nothing behind, where a named
//! temporary stayed beside the output for good. Only the complete, synced file gets a name, at
//! the commit: the target's own when there is no target yet, else a hidden temporary name that
//! is renamed over the target at once (a kill between those two calls leaves that complete
//! file, `.solidtex-…`, beside the target). File systems without `O_TMPFILE` and other systems
//! get a named temporary (`.solidtex-…` + the caller's suffix) from the start.
//!
//! Temporaries being written are registered (with the target they will become) until they are
//! renamed or deleted (a prepared one until its commit), so that a signal handler can delete
//! the named ones before the process ends: [`abandon_unfinished_writes`]. A signal's default
//! action ends the process without running destructors, which is where [`tempfile`] deletes
//! them.

use std::fs::{self, File, OpenOptions, Permissions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

use tempfile::NamedTempFile;

/// Symlinks followed before giving up, as Linux's `MAXSYMLINKS`.
const MAX_LINKS: usize = 40;

/// Writes `path` through `write`, which receives a buffered writer on the file being written:
/// a temporary file renamed over `path` when complete, or `path` itself when it is a FIFO or a
/// character device (see the module documentation). `suffix` ends the temporary name (e.g.
/// `".stl.tmp"`); `io_error` turns the I/O errors of creating, flushing, syncing and renaming
/// into the caller's error type (they never name the temporary file: the caller names `path`).
/// A new file gets mode 0644 on Unix; a replaced file keeps its permissions.
pub fn write_atomically<E>(
    path: &Path,
    suffix: &str,
    io_error: impl Fn(io::Error) -> E,
    write: impl FnOnce(&mut BufWriter<&File>) -> Result<(), E>,
) -> Result<(), E> {
    prepare_atomically(path, suffix, &io_error, write)?
        .commit()
        .map_err(io_error)
}

/// The first phase of [`write_atomically`], for outputs that go together (a mesh, its preview
/// and its report: audit14 B6): the complete data is written, flushed and synced into a
/// temporary file beside the target, and the target is not touched until
/// [`Prepared::commit`] (or [`commit_all`]). Dropping the handle instead deletes the temporary.
/// The sync is done here, not at the commit, because it can fail too (a full disk on a file
/// system that allocates late, an I/O error): every failure but the rename itself comes before
/// anything is replaced. A FIFO or character device target is written into here, at once (it
/// cannot be taken back: [`Prepared::written_into`]); other kinds are refused here.
pub fn prepare_atomically<E>(
    path: &Path,
    suffix: &str,
    io_error: impl Fn(io::Error) -> E,
    write: impl FnOnce(&mut BufWriter<&File>) -> Result<(), E>,
) -> Result<Prepared, E> {
    let target = follow_links(path).map_err(&io_error)?;
    let done = |state| Prepared {
        path: path.to_owned(),
        state,
    };
    if let Ok(existing) = fs::symlink_metadata(&target) {
        match Kind::of(&existing.file_type()) {
            Kind::Regular => {}
            Kind::WriteInto => {
                return write_into(&target, io_error, write).map(|()| done(State::WrittenInto));
            }
            Kind::Refused(what) => {
                let it = if target == path {
                    "it".to_owned()
                } else {
                    format!("it links to {}, which", target.display())
                };
                return Err(io_error(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!("{it} is {what}: give a regular file"),
                )));
            }
        }
    }
    let dir = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let tmp = InFlight::create(dir, suffix, &target)
        // Without tempfile's "at path <temporary name>": the caller's message names `path`,
        // this one the directory, which is what a user has to fix.
        .map_err(|e| io_error(io::Error::new(e.kind(), cannot_create_in(dir, e.kind()))))?;
    {
        let mut out = BufWriter::with_capacity(1 << 20, tmp.file());
        write(&mut out)?;
        out.flush().map_err(&io_error)?;
    }
    let permissions = final_permissions(&target, tmp.file()).map_err(&io_error)?;
    tmp.file().set_permissions(permissions).map_err(&io_error)?;
    tmp.file().sync_all().map_err(&io_error)?;
    Ok(done(State::Pending { tmp, target }))
}

/// An output written completely but not yet in place; see [`prepare_atomically`]. Its
/// temporary stays registered for [`abandon_unfinished_writes`] until it is renamed or dropped.
#[derive(Debug)]
#[must_use = "dropping a prepared write deletes it: commit it"]
pub struct Prepared {
    /// The name the caller gave, for messages.
    path: PathBuf,
    state: State,
}

#[derive(Debug)]
enum State {
    /// A complete temporary, renamed over `target` (the links followed) by the commit.
    Pending { tmp: InFlight, target: PathBuf },
    /// A FIFO or character device, written into already: nothing to commit or delete.
    WrittenInto,
}

impl Prepared {
    /// The output's name as the caller gave it.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the output was a FIFO or a character device, written into at once: unlike a
    /// file, it has received its data whether or not the write is committed.
    pub fn written_into(&self) -> bool {
        matches!(self.state, State::WrittenInto)
    }

    /// Renames the temporary over the target. On failure the temporary is deleted and the
    /// target is as before.
    pub fn commit(self) -> io::Result<()> {
        match self.state {
            State::Pending { tmp, target } => tmp.persist(&target),
            State::WrittenInto => Ok(()),
        }
    }
}

/// Commits prepared writes in the order given, stopping at the first failure (the rest are
/// dropped: their temporaries deleted, their targets untouched). Only a rename can fail here,
/// which is rare (the temporary is in the target's directory); the error then says which
/// outputs were replaced already.
pub fn commit_all(prepared: Vec<Prepared>) -> Result<(), CommitError> {
    let mut replaced = Vec::new();
    let mut rest = prepared.into_iter();
    while let Some(p) = rest.next() {
        let path = p.path.clone();
        let was_written_into = p.written_into();
        if let Err(error) = p.commit() {
            return Err(CommitError {
                replaced,
                failed: path,
                error,
                unchanged: rest.map(|p| p.path.clone()).collect(),
            });
        }
        if !was_written_into {
            replaced.push(path);
        }
    }
    Ok(())
}

/// A rename of [`commit_all`] failed.
#[derive(Debug, thiserror::Error)]
#[error("{}", commit_message(self))]
pub struct CommitError {
    /// Outputs replaced (renamed into place) before the failure.
    pub replaced: Vec<PathBuf>,
    /// The output whose rename failed: unchanged.
    pub failed: PathBuf,
    /// Why.
    pub error: io::Error,
    /// Outputs after it, not committed: unchanged.
    pub unchanged: Vec<PathBuf>,
}

fn commit_message(e: &CommitError) -> String {
    let names = |list: &mut dyn Iterator<Item = &PathBuf>| {
        list.map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let unchanged = names(&mut std::iter::once(&e.failed).chain(&e.unchanged));
    let replaced = if e.replaced.is_empty() {
        "no file was replaced".to_owned()
    } else {
        format!("already replaced: {}", names(&mut e.replaced.iter()))
    };
    format!(
        "cannot put {} in place: {}; unchanged: {unchanged}; {replaced}",
        e.failed.display(),
        e.error
    )
}

/// Deletes every temporary file that a write has not finished, and returns the outputs they
/// were to become. For a signal handler's thread right before the process ends (it locks a
/// mutex and deletes files: not for an asynchronous signal handler itself). The registry stays
/// locked afterwards, so no write starts or completes a commit any more: a write still running
/// blocks until the process ends (an unnamed temporary vanishes with the process).
pub fn abandon_unfinished_writes() -> Vec<PathBuf> {
    let mut in_flight = registry();
    let targets = in_flight
        .drain(..)
        .map(|entry| {
            if let Some(name) = entry.name {
                let _ = fs::remove_file(name);
            }
            entry.target
        })
        .collect();
    std::mem::forget(in_flight);
    targets
}

/// A temporary being written: see [`abandon_unfinished_writes`].
#[derive(Debug)]
struct Entry {
    id: u64,
    /// Its name, if it has one (none for an unnamed temporary until its commit).
    name: Option<PathBuf>,
    target: PathBuf,
}

/// Temporaries being written and their targets; see [`abandon_unfinished_writes`].
static IN_FLIGHT: Mutex<Vec<Entry>> = Mutex::new(Vec::new());

/// Ids of [`Entry`], also part of the names unnamed temporaries get at their commit.
static NEXT_ID: AtomicU64 = AtomicU64::new(0);

fn registry() -> MutexGuard<'static, Vec<Entry>> {
    // A panic while the lock was held leaves the list as valid as before it.
    IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner())
}

/// A registered temporary file. Created, committed and deleted with the registry locked, so a
/// signal handler that locks it sees every named temporary that exists, and none that was
/// renamed.
#[derive(Debug)]
struct InFlight {
    id: u64,
    temp: Option<Temp>,
}

#[derive(Debug)]
enum Temp {
    /// Linux `O_TMPFILE`: a file in the target's directory with no name yet.
    #[cfg(target_os = "linux")]
    Unnamed {
        file: File,
        dir: PathBuf,
    },
    Named(NamedTempFile),
}

impl InFlight {
    fn create(dir: &Path, suffix: &str, target: &Path) -> io::Result<Self> {
        let mut in_flight = registry();
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        let temp = match unnamed::create(dir) {
            Some(file) => Temp::from_unnamed(file, dir),
            None => Temp::Named(
                tempfile::Builder::new()
                    .prefix(".solidtex-")
                    .suffix(suffix)
                    .tempfile_in(dir)?,
            ),
        };
        in_flight.push(Entry {
            id,
            name: match &temp {
                Temp::Named(t) => Some(t.path().to_owned()),
                #[cfg(target_os = "linux")]
                Temp::Unnamed { .. } => None,
            },
            target: target.to_owned(),
        });
        Ok(InFlight {
            id,
            temp: Some(temp),
        })
    }

    fn file(&self) -> &File {
        match self.temp.as_ref().expect("present until persisted") {
            Temp::Named(t) => t.as_file(),
            #[cfg(target_os = "linux")]
            Temp::Unnamed { file, .. } => file,
        }
    }

    fn persist(mut self, target: &Path) -> io::Result<()> {
        let mut in_flight = registry();
        let temp = self.temp.take().expect("present until persisted");
        in_flight.retain(|e| e.id != self.id);
        match temp {
            // On failure the temporary is dropped (deleted) here, still under the lock.
            Temp::Named(tmp) => tmp.persist(target).map(drop).map_err(|e| e.error),
            #[cfg(target_os = "linux")]
            Temp::Unnamed { file, dir } => unnamed::link(&file, &dir, target, self.id),
        }
    }
}

impl Temp {
    #[cfg(target_os = "linux")]
    fn from_unnamed(file: File, dir: &Path) -> Self {
        Temp::Unnamed {
            file,
            dir: dir.to_owned(),
        }
    }

    #[cfg(not(target_os = "linux"))]
    fn from_unnamed(file: std::convert::Infallible, _: &Path) -> Self {
        match file {}
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        if let Some(temp) = self.temp.take() {
            let mut in_flight = registry();
            in_flight.retain(|e| e.id != self.id);
            drop(temp);
        }
    }
}

/// Unnamed temporaries (Linux `O_TMPFILE`).
#[cfg(target_os = "linux")]
mod unnamed {
    use std::fs::File;
    use std::io;
    use std::path::Path;

    use rustix::fs::{AtFlags, CWD, Mode, OFlags};

    #[cfg(test)]
    thread_local! {
        /// Tests switch unnamed temporaries off (on their own thread) to exercise the named
        /// ones on Linux too.
        pub(super) static DISABLED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }

    /// An unnamed writable file in `dir`, or `None` where the file system (or the kernel) has
    /// no `O_TMPFILE` or `/proc` is not mounted (the commit links through `/proc/self/fd`):
    /// the caller then makes a named one, and reports its error if that fails too.
    pub(super) fn create(dir: &Path) -> Option<File> {
        #[cfg(test)]
        if DISABLED.get() {
            return None;
        }
        if !Path::new("/proc/self/fd").is_dir() {
            return None;
        }
        let flags = OFlags::WRONLY | OFlags::TMPFILE | OFlags::CLOEXEC;
        rustix::fs::openat(CWD, dir, flags, Mode::from_raw_mode(0o600))
            .ok()
            .map(File::from)
    }

    /// Gives the complete `file` the name `target`: linked there directly when `target` does
    /// not exist (no other name ever), else linked to a hidden name in `dir` and renamed over
    /// `target` (atomic; on failure that name is removed again).
    pub(super) fn link(file: &File, dir: &Path, target: &Path, id: u64) -> io::Result<()> {
        let fd = format!("/proc/self/fd/{}", std::os::fd::AsRawFd::as_raw_fd(file));
        let link_to = |name: &Path| {
            rustix::fs::linkat(CWD, fd.as_str(), CWD, name, AtFlags::SYMLINK_FOLLOW)
                .map_err(io::Error::from)
        };
        match link_to(target) {
            Ok(()) => return Ok(()),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e),
        }
        let pid = std::process::id();
        for attempt in 0u32.. {
            let name = dir.join(format!(".solidtex-{pid}-{id}-{attempt}.tmp"));
            match link_to(&name) {
                Ok(()) => {
                    return std::fs::rename(&name, target).inspect_err(|_| {
                        let _ = std::fs::remove_file(&name);
                    });
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists && attempt < 100 => {}
                Err(e) => return Err(e),
            }
        }
        unreachable!("the loop returns by its 100th attempt")
    }
}

/// Where unnamed temporaries do not exist, every temporary is named.
#[cfg(not(target_os = "linux"))]
mod unnamed {
    use std::path::Path;

    pub(super) fn create(_: &Path) -> Option<std::convert::Infallible> {
        None
    }
}

/// `path` with its symlinks followed to the name they end at, which need not exist yet (a
/// dangling link is written through, as a shell redirection does): the file a write of `path`
/// replaces, so callers that must tell whether two outputs are one file compare these.
pub fn follow_links(path: &Path) -> io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = fs::read_link(&p)?;
                // A relative link is relative to the link's directory; joining an absolute
                // one replaces the directory.
                p = match p.parent() {
                    Some(dir) => dir.join(to),
                    None => to,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(io::Error::other("too many levels of symbolic links"))
}

/// How an existing target (not a symlink) is written.
enum Kind {
    Regular,
    WriteInto,
    Refused(&'static str),
}

impl Kind {
    fn of(t: &fs::FileType) -> Kind {
        if t.is_file() {
            return Kind::Regular;
        }
        if t.is_dir() {
            return Kind::Refused("a directory");
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            if t.is_fifo() || t.is_char_device() {
                return Kind::WriteInto;
            }
            if t.is_block_device() {
                return Kind::Refused("a block device (a disk)");
            }
            if t.is_socket() {
                return Kind::Refused("a socket");
            }
        }
        Kind::Refused("not a regular file")
    }
}

/// Writes into an existing FIFO or character device: no temporary, no rename, no sync (fsync
/// of a pipe fails with EINVAL, and there is nothing to make durable).
fn write_into<E>(
    path: &Path,
    io_error: impl Fn(io::Error) -> E,
    write: impl FnOnce(&mut BufWriter<&File>) -> Result<(), E>,
) -> Result<(), E> {
    let file = OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(&io_error)?;
    let mut out = BufWriter::with_capacity(1 << 16, &file);
    write(&mut out)?;
    out.flush().map_err(&io_error)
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

    /// Whether a temporary file for `target` is registered (other tests write concurrently).
    fn registered(target: &Path) -> bool {
        registry().iter().any(|e| e.target == target)
    }

    /// The names in `dir`, sorted.
    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    /// Writes `new.bin` (no target yet) and replaces `old.bin` in a directory holding only
    /// `old.bin`; returns the names in the directory seen while each was being written.
    fn names_while_writing(dir: &Path) -> [Vec<String>; 2] {
        fs::write(dir.join("old.bin"), b"old").unwrap();
        let seen = ["new.bin", "old.bin"].map(|name| {
            let mut seen = Vec::new();
            write_atomically(
                &dir.join(name),
                ".tmp",
                |e| e,
                |w| {
                    w.write_all(b"new")?;
                    w.flush()?;
                    seen = names(dir);
                    Ok(())
                },
            )
            .unwrap();
            seen
        });
        assert_eq!(fs::read(dir.join("new.bin")).unwrap(), b"new");
        assert_eq!(fs::read(dir.join("old.bin")).unwrap(), b"new");
        assert_eq!(names(dir), ["new.bin", "old.bin"]);
        seen
    }

    /// audit19 F2: on Linux the file being written has no name, so a process killed during
    /// the write (no handler runs on SIGKILL) leaves nothing beside the output; the outputs
    /// come out complete, new or replacing.
    #[cfg(target_os = "linux")]
    #[test]
    fn an_unfinished_write_has_no_name() {
        let dir = tempfile::tempdir().unwrap();
        let old = || "old.bin".to_owned();
        let new = || "new.bin".to_owned();
        assert_eq!(
            names_while_writing(dir.path()),
            [vec![old()], vec![new(), old()]]
        );
    }

    /// Without unnamed temporaries (other systems, file systems without `O_TMPFILE`), the
    /// write goes through a hidden named temporary beside the target, gone after the commit.
    #[test]
    fn a_named_temporary_is_used_where_unnamed_ones_are_not() {
        #[cfg(target_os = "linux")]
        unnamed::DISABLED.set(true);
        let dir = tempfile::tempdir().unwrap();
        let seen = names_while_writing(dir.path());
        #[cfg(target_os = "linux")]
        unnamed::DISABLED.set(false);
        let hidden = |v: &[String]| {
            v.iter()
                .filter(|n| n.starts_with(".solidtex-") && n.ends_with(".tmp"))
                .count()
        };
        assert_eq!(
            seen.each_ref().map(|v| (hidden(v), v.len())),
            [(1, 2), (1, 3)]
        );
    }

    #[test]
    fn a_temporary_is_registered_exactly_while_it_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        let mut seen = false;
        write_atomically(
            &path,
            ".tmp",
            |e| e,
            |w| {
                seen = registered(&path);
                w.write_all(b"data")
            },
        )
        .unwrap();
        assert!(seen);
        assert!(!registered(&path));
        let r: io::Result<()> =
            write_atomically(&path, ".tmp", |e| e, |_| Err(io::Error::other("failed")));
        assert!(r.is_err());
        assert!(!registered(&path));
        assert_eq!(fs::read(&path).unwrap(), b"data");
    }

    /// Names in `dir` other than `keep`: temporaries left behind.
    fn others(dir: &Path, keep: &[&str]) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| !keep.contains(&n.as_str()))
            .collect()
    }

    /// audit14 B6: outputs that go together are all replaced or none. The second one fails
    /// while the first is prepared: dropping the first leaves both targets as they were.
    #[test]
    fn a_failed_second_write_leaves_both_targets_unchanged() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.bin"), dir.path().join("b.bin"));
        fs::write(&a, b"old a").unwrap();
        fs::write(&b, b"old b").unwrap();
        let first = prepare_atomically(&a, ".tmp", |e| e, |w| w.write_all(b"new a")).unwrap();
        // Complete and registered, but not in place yet (and with no name on Linux).
        assert!(registered(&a));
        assert_eq!(fs::read(&a).unwrap(), b"old a");
        let named = usize::from(!cfg!(target_os = "linux"));
        assert_eq!(others(dir.path(), &["a.bin", "b.bin"]).len(), named);
        let second: io::Result<Prepared> = prepare_atomically(
            &b,
            ".tmp",
            |e| e,
            |w| {
                w.write_all(b"half of b")?;
                Err(io::Error::other("no space"))
            },
        );
        assert_eq!(second.unwrap_err().to_string(), "no space");
        drop(first);
        assert!(!registered(&a) && !registered(&b));
        assert_eq!(fs::read(&a).unwrap(), b"old a");
        assert_eq!(fs::read(&b).unwrap(), b"old b");
        assert!(others(dir.path(), &["a.bin", "b.bin"]).is_empty());
        // Both prepared: both replaced by the commit.
        let both = vec![
            prepare_atomically(&a, ".tmp", |e| e, |w| w.write_all(b"new a")).unwrap(),
            prepare_atomically(&b, ".tmp", |e| e, |w| w.write_all(b"new b")).unwrap(),
        ];
        assert_eq!(fs::read(&b).unwrap(), b"old b");
        commit_all(both).unwrap();
        assert_eq!(fs::read(&a).unwrap(), b"new a");
        assert_eq!(fs::read(&b).unwrap(), b"new b");
        assert!(others(dir.path(), &["a.bin", "b.bin"]).is_empty());
    }

    /// A rename that fails after another succeeded: the error says which output was replaced
    /// and which were not, and no temporary is left.
    #[test]
    fn a_failed_rename_names_what_was_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let [a, b, c] = ["a.bin", "b.bin", "c.bin"].map(|n| dir.path().join(n));
        for p in [&a, &b, &c] {
            fs::write(p, b"old").unwrap();
        }
        let prepared: Vec<Prepared> = [&a, &b, &c]
            .into_iter()
            .map(|p| prepare_atomically(p, ".tmp", |e| e, |w| w.write_all(b"new")).unwrap())
            .collect();
        // b becomes a directory after its preparation: renaming a file over it fails.
        fs::remove_file(&b).unwrap();
        fs::create_dir(&b).unwrap();
        let e = commit_all(prepared).unwrap_err();
        assert_eq!(e.replaced, vec![a.clone()]);
        assert_eq!(e.failed, b);
        assert_eq!(e.unchanged, vec![c.clone()]);
        let text = e.to_string();
        assert!(
            text.starts_with(&format!("cannot put {} in place: ", b.display()))
                && text.ends_with(&format!(
                    "; unchanged: {}, {}; already replaced: {}",
                    b.display(),
                    c.display(),
                    a.display()
                )),
            "{text}"
        );
        assert_eq!(fs::read(&a).unwrap(), b"new");
        assert!(b.is_dir());
        assert_eq!(fs::read(&c).unwrap(), b"old");
        assert!(others(dir.path(), &["a.bin", "b.bin", "c.bin"]).is_empty());
        assert!(![&a, &b, &c].iter().any(|p| registered(p)));
    }

    /// audit13 A9: the link is kept and its target (in another directory) replaced, with the
    /// temporary beside the target and the target's permissions.
    #[cfg(unix)]
    #[test]
    fn a_symlink_is_followed_and_kept() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let queue = dir.path().join("queue");
        fs::create_dir(&queue).unwrap();
        let target = queue.join("part.bin");
        fs::write(&target, b"old").unwrap();
        fs::set_permissions(&target, Permissions::from_mode(0o600)).unwrap();
        let link = dir.path().join("link.bin");
        // Relative, so it is resolved against the link's directory, not the working one.
        std::os::unix::fs::symlink("queue/part.bin", &link).unwrap();
        // Named temporaries, to see where the temporary is (an unnamed one is made in the same
        // directory: `InFlight::create` gets one `dir` for both).
        #[cfg(target_os = "linux")]
        unnamed::DISABLED.set(true);
        let mut tmp_dir = None;
        write_atomically(
            &link,
            ".tmp",
            |e| e,
            |w| {
                tmp_dir = registry()
                    .iter()
                    .find(|e| e.target == target)
                    .and_then(|e| Some(e.name.as_ref()?.parent()?.to_owned()));
                w.write_all(b"new")
            },
        )
        .unwrap();
        #[cfg(target_os = "linux")]
        unnamed::DISABLED.set(false);
        assert_eq!(tmp_dir.as_deref(), Some(queue.as_path()));
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read(&target).unwrap(), b"new");
        let mode = fs::metadata(&target).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert_eq!(fs::read_dir(&queue).unwrap().count(), 1);
        // A dangling link is written through too: its target is created.
        let dangling = dir.path().join("dangling.bin");
        std::os::unix::fs::symlink(queue.join("new.bin"), &dangling).unwrap();
        write_atomically(&dangling, ".tmp", |e| e, |w| w.write_all(b"x")).unwrap();
        assert!(
            fs::symlink_metadata(&dangling)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read(queue.join("new.bin")).unwrap(), b"x");
        // A loop is an error, not a hang.
        let a = dir.path().join("a");
        std::os::unix::fs::symlink("b", &a).unwrap();
        std::os::unix::fs::symlink("a", dir.path().join("b")).unwrap();
        let e = write_atomically(&a, ".tmp", |e| e, |w| w.write_all(b"x")).unwrap_err();
        assert!(e.to_string().contains("symbolic links"), "{e}");
    }

    /// audit13 A14: a FIFO (standing for a device node, which needs root to make) is written
    /// into, not replaced by a renamed regular file.
    #[cfg(unix)]
    #[test]
    fn a_fifo_is_written_into_not_replaced() {
        use std::io::Read;
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe.json");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || {
                let mut data = Vec::new();
                File::open(fifo).unwrap().read_to_end(&mut data).unwrap();
                data
            })
        };
        write_atomically(&fifo, ".tmp", |e| e, |w| w.write_all(b"through")).unwrap();
        // Checked first: had the FIFO been replaced, its reader would wait for ever.
        assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
        assert_eq!(reader.join().unwrap(), b"through");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_directory_is_refused_before_writing() {
        let dir = tempfile::tempdir().unwrap();
        let mut called = false;
        let e = write_atomically(
            dir.path(),
            ".tmp",
            |e| e,
            |_| {
                called = true;
                Ok(())
            },
        )
        .unwrap_err();
        assert!(!called);
        assert_eq!(e.to_string(), "it is a directory: give a regular file");
    }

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

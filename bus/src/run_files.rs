//! The files a run makes for itself and shares between its processes: its root directory, the
//! state files in it (the Analyzer's configuration and snapshot, the planner's memory) and
//! the shared-memory pages in `/dev/shm` ([`crate::shm`]).
//!
//! Another local user must not be able to plant one of them in advance or redirect it with a
//! symbolic link: `/dev/shm` and the temp directory are writable by everyone, and the names
//! of a run are visible on its processes' command lines. So directories are made fresh with
//! mode 0700, files are created exclusively (`O_EXCL`) with mode 0600 or written to a new
//! temporary file renamed into place, links are never followed (`O_NOFOLLOW`), and whoever
//! opens an existing one checks that it is a plain file or directory of this user that
//! nobody else may open. A run's processes all run as one user, so none of this stands in
//! their way.

use std::fs::{File, Metadata, OpenOptions};
use std::io::{Read, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::Path;

/// The largest state file a run reads back (a snapshot, the planner's memory, the Analyzer's
/// configuration): far above what a run of the bus's largest swarm writes.
pub const MAX_STATE_BYTES: u64 = 256 << 20;

/// Why a file or directory of the run was refused or could not be used.
#[derive(Debug, thiserror::Error)]
pub enum RunFileError {
    /// The system call failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// A symbolic link is where the run's file or directory goes.
    #[error("it is a symbolic link (refused: it could redirect the run's files elsewhere)")]
    Symlink,
    /// Another user owns it.
    #[error(
        "it is owned by uid {owner}, not by this user (uid {me}): refused, another user may \
         have planted it"
    )]
    Foreign {
        /// Its owner.
        owner: u32,
        /// This process's effective user.
        me: u32,
    },
    /// Its permissions let other users in.
    #[error(
        "its mode {mode:04o} lets other users in (the run makes its files 0600 and its \
         directories 0700): refused"
    )]
    Open {
        /// Its permission bits.
        mode: u32,
    },
    /// It is not the kind of file expected.
    #[error("it is a {found}, not a {expected}")]
    Kind {
        /// What is there.
        found: &'static str,
        /// What the run needs.
        expected: &'static str,
    },
    /// A directory the run makes fresh is there already.
    #[error("it exists already (a run makes its directory fresh; refused: it may be planted)")]
    Exists,
    /// Larger than the run ever writes.
    #[error("it is larger than the limit of {cap} bytes ({size} bytes)")]
    TooLarge {
        /// Its size.
        size: u64,
        /// The limit.
        cap: u64,
    },
}

impl From<RunFileError> for std::io::Error {
    /// For callers that deal in `io::Error`: a refusal reads as permission denied, with the
    /// reason as its message.
    fn from(e: RunFileError) -> Self {
        match e {
            RunFileError::Io(e) => e,
            refused => std::io::Error::new(std::io::ErrorKind::PermissionDenied, refused),
        }
    }
}

/// This process's effective user id.
pub fn effective_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

fn kind_of(meta: &Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_symlink() {
        "symbolic link"
    } else if t.is_dir() {
        "directory"
    } else if t.is_file() {
        "regular file"
    } else {
        "special file"
    }
}

/// Checks that `meta` (of a file opened without following links, or of `lstat`) is a
/// `expected` ("regular file" or "directory") of user `uid` that no other user may open.
pub fn check_private(
    meta: &Metadata,
    expected: &'static str,
    uid: u32,
) -> Result<(), RunFileError> {
    let found = kind_of(meta);
    if found == "symbolic link" {
        return Err(RunFileError::Symlink);
    }
    if found != expected {
        return Err(RunFileError::Kind { found, expected });
    }
    if meta.uid() != uid {
        return Err(RunFileError::Foreign {
            owner: meta.uid(),
            me: uid,
        });
    }
    let mode = meta.mode() & 0o7777;
    if mode & 0o077 != 0 {
        return Err(RunFileError::Open { mode });
    }
    Ok(())
}

/// Makes the directory `dir` fresh with mode 0700 (its parent must exist). An existing one is
/// refused, whoever made it.
pub fn create_dir(dir: &Path) -> Result<(), RunFileError> {
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            return Err(RunFileError::Exists);
        }
        Err(e) => return Err(e.into()),
    }
    check_dir(dir)
}

/// Makes the directory `dir` with mode 0700 if it is not there, and checks that it is a
/// directory of this user that no other user may enter (not a link to one).
pub fn ensure_dir(dir: &Path) -> Result<(), RunFileError> {
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(e.into()),
    }
    check_dir(dir)
}

fn check_dir(dir: &Path) -> Result<(), RunFileError> {
    check_private(
        &std::fs::symlink_metadata(dir)?,
        "directory",
        effective_uid(),
    )
}

/// Opens the shared file at `path` read-write: created exclusively with mode 0600 if it is not
/// there, else opened without following a link and checked (a regular file of this user that
/// nobody else may open). Several processes of a run open the same page at once; whoever
/// comes first creates it.
pub fn open_shared(path: &Path) -> Result<File, RunFileError> {
    // A file removed between the two opens (its last user left) is simply created again.
    const ATTEMPTS: u32 = 100;
    let mut last = None;
    for _ in 0..ATTEMPTS {
        // O_CREAT | O_EXCL never follows a link: a link there is "exists".
        match OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(path)
        {
            Ok(file) => return Ok(file),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e.into()),
        }
        match open_existing(path, true) {
            Err(RunFileError::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => last = Some(e),
            other => return other,
        }
    }
    Err(last.map_or(RunFileError::Exists, RunFileError::Io))
}

/// Opens the existing file at `path` without following a link (non-blocking, so a FIFO
/// cannot hang the opener) and checks it.
fn open_existing(path: &Path, write: bool) -> Result<File, RunFileError> {
    let file = OpenOptions::new()
        .read(true)
        .write(write)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| {
            if e.raw_os_error() == Some(libc::ELOOP) {
                RunFileError::Symlink
            } else {
                e.into()
            }
        })?;
    check_private(&file.metadata()?, "regular file", effective_uid())?;
    Ok(file)
}

/// Reads the run's file at `path` (written by [`write`]), at most `cap` bytes; a link, a file
/// of another user or one that others may open is refused.
pub fn read(path: &Path, cap: u64) -> Result<Vec<u8>, RunFileError> {
    let file = open_existing(path, false)?;
    read_capped(file, cap)?.map_err(|size| RunFileError::TooLarge { size, cap })
}

/// All of `file` if it holds at most `cap` bytes, else `Err(size)`: its size is checked
/// first, and at most `cap + 1` bytes are ever read, so one that grows is refused too (its
/// size then reads `cap + 1`).
pub(crate) fn read_capped(file: File, cap: u64) -> std::io::Result<Result<Vec<u8>, u64>> {
    let size = file.metadata()?.len();
    if size > cap {
        return Ok(Err(size));
    }
    let mut bytes = Vec::new();
    file.take(cap.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Ok(Err(bytes.len() as u64));
    }
    Ok(Ok(bytes))
}

/// The directory `path` is in (`.` for a bare file name).
pub(crate) fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// [`read`] as UTF-8 text.
pub fn read_text(path: &Path, cap: u64) -> Result<String, RunFileError> {
    String::from_utf8(read(path, cap)?).map_err(|e| {
        RunFileError::Io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        ))
    })
}

/// Writes `bytes` to `path` atomically: a new temporary file of mode 0600 (created
/// exclusively) in the same directory, renamed over `path`. A reader sees the old content or
/// the new one, never half of it, and a link at `path` is replaced, not followed.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), RunFileError> {
    let mut tmp = tempfile::NamedTempFile::new_in(parent_dir(path))?;
    tmp.write_all(bytes)?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn files_are_written_private_and_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state");
        write(&path, b"one").unwrap();
        write(&path, b"two").unwrap();
        let meta = std::fs::metadata(&path).unwrap();
        assert_eq!(meta.permissions().mode() & 0o777, 0o600);
        assert_eq!(read(&path, 3).unwrap(), b"two");
        assert!(matches!(
            read(&path, 2),
            Err(RunFileError::TooLarge { size: 3, cap: 2 })
        ));
        // Only the file itself is left: the temporary one was renamed.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn links_foreign_and_open_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("target");
        std::fs::write(&target, b"secret").unwrap();
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o600)).unwrap();
        let link = dir.path().join("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        assert!(matches!(read(&link, 100), Err(RunFileError::Symlink)));
        assert!(matches!(open_shared(&link), Err(RunFileError::Symlink)));
        // Writing over a link replaces the link; the file it pointed to is untouched.
        write(&link, b"new").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"secret");
        assert!(!std::fs::symlink_metadata(&link).unwrap().is_symlink());

        let open = dir.path().join("open");
        std::fs::write(&open, b"x").unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o644)).unwrap();
        let e = read(&open, 100).unwrap_err();
        assert!(matches!(e, RunFileError::Open { mode: 0o644 }), "{e}");

        let meta = std::fs::metadata(&target).unwrap();
        let other = effective_uid().wrapping_add(1);
        assert!(matches!(
            check_private(&meta, "regular file", other),
            Err(RunFileError::Foreign { .. })
        ));
        assert!(matches!(
            check_private(&meta, "directory", effective_uid()),
            Err(RunFileError::Kind {
                found: "regular file",
                ..
            })
        ));
    }

    #[test]
    fn directories_are_made_fresh_and_private() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("root");
        create_dir(&root).unwrap();
        let mode = std::fs::metadata(&root).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o700);
        assert!(matches!(create_dir(&root), Err(RunFileError::Exists)));
        ensure_dir(&root).unwrap();
        ensure_dir(&root.join("sub")).unwrap();

        let wide = dir.path().join("wide");
        std::fs::create_dir(&wide).unwrap();
        std::fs::set_permissions(&wide, std::fs::Permissions::from_mode(0o777)).unwrap();
        assert!(matches!(ensure_dir(&wide), Err(RunFileError::Open { .. })));
        let link = dir.path().join("link");
        std::os::unix::fs::symlink(&root, &link).unwrap();
        assert!(matches!(ensure_dir(&link), Err(RunFileError::Symlink)));
    }

    #[test]
    fn a_shared_file_is_created_once_and_then_joined() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("page");
        let a = open_shared(&path).unwrap();
        a.set_len(8).unwrap();
        let b = open_shared(&path).unwrap();
        assert_eq!(b.metadata().unwrap().len(), 8);
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        let fifo = dir.path().join("fifo");
        let name = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo with a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(name.as_ptr(), 0o600) }, 0);
        assert!(matches!(
            open_shared(&fifo),
            Err(RunFileError::Kind {
                found: "special file",
                ..
            })
        ));
    }
}

//! The files a user names on a command line. Inputs (a scenario, a planner instance) are read
//! with a size cap, so that `/dev/zero`, a FIFO, a directory or a huge file is refused instead
//! of read until the memory runs out; outputs (a run's directory, a `--json` file) are checked
//! writable before the work starts, so that no result is lost at its end. Shared by the
//! orchestrator and the planner, which both take such files.

use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

/// Why an input file was not read.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// Opening, inspecting or reading it failed.
    #[error("cannot read: {0}")]
    Io(#[from] std::io::Error),
    /// Not a regular file (a directory, a FIFO, a device such as `/dev/zero`, a socket).
    #[error("not a regular file but a {0}")]
    NotAFile(&'static str),
    /// Larger than the cap.
    #[error("larger than the limit of {cap} bytes ({size} bytes)")]
    TooLarge {
        /// Its size, or `cap + 1` if it grew while being read.
        size: u64,
        /// The limit.
        cap: u64,
    },
    /// Not UTF-8 text.
    #[error("not UTF-8 text (invalid byte at offset {0})")]
    NotText(usize),
}

fn kind(file_type: std::fs::FileType) -> &'static str {
    if file_type.is_dir() {
        "directory"
    } else if file_type.is_fifo() {
        "FIFO"
    } else if file_type.is_char_device() {
        "character device"
    } else if file_type.is_block_device() {
        "block device"
    } else if file_type.is_socket() {
        "socket"
    } else {
        "special file"
    }
}

/// Reads the regular file at `path` (symlinks followed) as UTF-8 text of at most `cap` bytes.
pub fn read_text(path: &Path, cap: u64) -> Result<String, InputError> {
    let bytes = read_bytes(path, cap)?;
    String::from_utf8(bytes).map_err(|e| InputError::NotText(e.utf8_error().valid_up_to()))
}

/// Reads the regular file at `path` (symlinks followed), at most `cap` bytes of it.
/// Opened non-blocking, so a FIFO swapped in after the check cannot hang the reader; at most
/// `cap + 1` bytes are ever read, so a file that grows is refused too.
pub fn read_bytes(path: &Path, cap: u64) -> Result<Vec<u8>, InputError> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    let meta = file.metadata()?;
    if !meta.file_type().is_file() {
        return Err(InputError::NotAFile(kind(meta.file_type())));
    }
    crate::run_files::read_capped(file, cap)?.map_err(|size| InputError::TooLarge { size, cap })
}

/// Why an output directory or file cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A directory is needed where something else is.
    #[error("exists and is not a directory")]
    NotADirectory,
    /// A file is needed where a directory is.
    #[error("is a directory, not a file")]
    IsADirectory,
    /// The directory cannot be created.
    #[error("cannot create the directory: {0}")]
    Create(std::io::Error),
    /// Nothing can be written in it, or the file cannot be written.
    #[error("cannot write: {0}")]
    Write(std::io::Error),
}

/// Creates the output directory `dir` if needed and checks that files can be made in it.
pub fn prepare_dir(dir: &Path) -> Result<(), OutputError> {
    if let Ok(meta) = std::fs::metadata(dir)
        && !meta.is_dir()
    {
        return Err(OutputError::NotADirectory);
    }
    std::fs::create_dir_all(dir).map_err(OutputError::Create)?;
    // A file made and removed at once: the one honest test of writability (permissions,
    // read-only mounts, ACLs).
    let probe = dir.join(format!(".write-check-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(OutputError::Write)?;
    std::fs::remove_file(&probe).map_err(OutputError::Write)
}

/// Checks that the output file `file` can be written: not a directory, its directory created
/// and writable, the file itself writable if it exists (it is not changed).
pub fn prepare_file(file: &Path) -> Result<(), OutputError> {
    if file.is_dir() {
        return Err(OutputError::IsADirectory);
    }
    prepare_dir(crate::run_files::parent_dir(file))?;
    if file.exists() {
        std::fs::OpenOptions::new()
            .append(true)
            .open(file)
            .map_err(OutputError::Write)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn regular_files_within_the_cap_are_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.txt");
        std::fs::write(&path, "hello").unwrap();
        assert_eq!(read_text(&path, 5).unwrap(), "hello");
        assert!(matches!(
            read_text(&path, 4),
            Err(InputError::TooLarge { size: 5, cap: 4 })
        ));
        std::fs::write(&path, [b'a', 0xff]).unwrap();
        assert!(matches!(read_text(&path, 10), Err(InputError::NotText(1))));
    }

    #[test]
    fn outputs_are_made_and_checked_before_use() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("a").join("b");
        prepare_dir(&out).unwrap();
        assert!(out.is_dir());
        assert_eq!(
            std::fs::read_dir(&out).unwrap().count(),
            0,
            "the check left a file"
        );
        let file = dir.path().join("f");
        std::fs::write(&file, "x").unwrap();
        assert!(matches!(
            prepare_dir(&file),
            Err(OutputError::NotADirectory)
        ));
        assert!(matches!(
            prepare_dir(&file.join("sub")),
            Err(OutputError::Create(_))
        ));
        assert!(matches!(prepare_file(&out), Err(OutputError::IsADirectory)));
        prepare_file(&file).unwrap();
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
        prepare_file(&dir.path().join("new").join("r.json")).unwrap();
        assert!(dir.path().join("new").is_dir());
    }

    #[test]
    fn devices_directories_and_fifos_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_text(Path::new("/dev/zero"), 1 << 20).unwrap_err();
        assert_eq!(e.to_string(), "not a regular file but a character device");
        let e = read_text(dir.path(), 1 << 20).unwrap_err();
        assert_eq!(e.to_string(), "not a regular file but a directory");
        let fifo = dir.path().join("fifo");
        let name = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo with a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(name.as_ptr(), 0o600) }, 0);
        // Refused at once: no writer needed, nothing blocks.
        let e = read_text(&fifo, 1 << 20).unwrap_err();
        assert_eq!(e.to_string(), "not a regular file but a FIFO");
        assert!(matches!(
            read_text(&dir.path().join("missing"), 1),
            Err(InputError::Io(_))
        ));
    }
}

//! Shared-memory files mapped read-write by several processes: the doorbell pages of a run,
//! and any other page of atomics a tool needs (the bus benchmark's board).

use std::os::fd::AsRawFd;
use std::path::Path;
use std::ptr::NonNull;
use std::sync::atomic::AtomicU32;
use std::time::Duration;

use crate::futex::{self, Sharing};

const PAGE: usize = 4096;
/// Where every shared file of a run lives (iceoryx2's and the doorbells).
pub(crate) const SHM_DIR: &str = "/dev/shm";

/// Types that may live in a [`SharedFile`]: other processes write them at any time and a new
/// file is all zeros.
///
/// # Safety
/// Implement only for `#[repr(C)]` types made of atomics (and plain padding), for which the
/// all-zero pattern and every pattern another process may write are valid.
pub unsafe trait SharedWords {}

/// A file mapped read-write and shared; created (zero-filled) if it does not exist, and kept
/// if it does, so processes that open it at once need no handshake. Unmapped on drop; the
/// file itself stays until someone removes it. `/dev/shm` is writable by every user, so the
/// file is created exclusively, never through a link, and an existing one is used only if it
/// is a plain file of this user that nobody else may open ([`crate::run_files::open_shared`]).
pub struct SharedFile<T: SharedWords> {
    words: NonNull<T>,
    len: usize,
}

impl<T: SharedWords> std::fmt::Debug for SharedFile<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SharedFile")
            .field("len", &self.len)
            .finish()
    }
}

// SAFETY: `T` is atomics only (`SharedWords`); every access goes through them.
unsafe impl<T: SharedWords> Send for SharedFile<T> {}
// SAFETY: as above.
unsafe impl<T: SharedWords> Sync for SharedFile<T> {}

impl<T: SharedWords> SharedFile<T> {
    /// Opens or creates `path` (mode 0600), at least one `T` long in whole pages, and maps it.
    /// A link, a file of another user or one that others may open is refused (the error says
    /// which).
    pub fn open(path: &Path) -> std::io::Result<Self> {
        let len = std::mem::size_of::<T>().max(1).next_multiple_of(PAGE);
        let file = crate::run_files::open_shared(path)?;
        // Growing a new file zero-fills it; a file that exists keeps its words.
        if file.metadata()?.len() < len as u64 {
            file.set_len(len as u64)?;
        }
        // SAFETY: mapping `len` bytes of a file opened read-write and at least that long; the
        // result is checked. The mapping outlives the descriptor, closed when `file` drops.
        let ptr = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error());
        }
        let words = NonNull::new(ptr.cast::<T>())
            .ok_or_else(|| std::io::Error::other("mmap returned null"))?;
        Ok(Self { words, len })
    }

    /// The shared words.
    pub fn get(&self) -> &T {
        // SAFETY: mapped for the lifetime of `self`, page-aligned, at least one `T` long, and
        // every bit pattern of `T` is valid (`SharedWords`).
        unsafe { self.words.as_ref() }
    }
}

impl<T: SharedWords> Drop for SharedFile<T> {
    fn drop(&mut self) {
        // SAFETY: unmapping what `open` mapped; `get`'s borrows ended with `self`'s.
        unsafe { libc::munmap(self.words.as_ptr().cast(), self.len) };
    }
}

/// Wakes every process sleeping on `word` (in shared memory) in [`wait`].
pub fn wake(word: &AtomicU32) {
    futex::wake(word, Sharing::Processes);
}

/// Sleeps while `word` holds `expected`, at most `timeout`; returns early on [`wake`], on a
/// signal or spuriously, so callers re-check their condition.
pub fn wait(word: &AtomicU32, expected: u32, timeout: Duration) {
    futex::wait(word, expected, timeout);
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use std::sync::atomic::Ordering;

    #[repr(C)]
    struct Pair {
        a: AtomicU32,
        b: AtomicU32,
    }
    // SAFETY: atomics only.
    unsafe impl SharedWords for Pair {}

    /// Two mappings of one file see each other's writes; a new file starts at zero and an
    /// existing one keeps its words.
    #[test]
    fn two_mappings_share_the_words() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("pair");
        let one = SharedFile::<Pair>::open(&path).unwrap();
        assert_eq!(one.get().a.load(Ordering::SeqCst), 0);
        one.get().b.store(7, Ordering::SeqCst);
        let two = SharedFile::<Pair>::open(&path).unwrap();
        assert_eq!(two.get().b.load(Ordering::SeqCst), 7);
        two.get().a.store(3, Ordering::SeqCst);
        assert_eq!(one.get().a.load(Ordering::SeqCst), 3);
        drop(one);
        assert_eq!(two.get().a.load(Ordering::SeqCst), 3);
        assert_eq!(std::fs::metadata(&path).unwrap().len(), 4096);
    }
}

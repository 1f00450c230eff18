//! The bench's own coordination page, outside the transports being measured: peers announce
//! that they are ready, acknowledge fan-out rounds, write down when they had a sample and
//! what they lost. One shared-memory file named with the run's prefix, so purge removes it.

use std::fs::OpenOptions;
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::PathBuf;
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use bus::BusConfig;

use super::BenchError;

/// Most peers one board holds.
pub(crate) const MAX_PEERS: usize = 128;

#[repr(C)]
pub(crate) struct Head {
    /// Peers that have their endpoints up.
    pub ready: AtomicU32,
    /// Fan-out: peers that have this round's sample.
    pub acks: AtomicU32,
    /// Fan-in: set to 1 when the publishers may start.
    pub go: AtomicU32,
    /// Fan-in: set to 1 when the publishers may leave.
    pub stop: AtomicU32,
    /// Fan-in: CLOCK_MONOTONIC ns of the first send.
    pub start_ns: AtomicU64,
    _pad: [u64; 5],
}

/// One peer's line, a cache line each so that peers do not share one.
#[repr(C, align(64))]
pub(crate) struct Slot {
    /// When the peer had the current round's sample (payload read).
    pub recv_ns: AtomicU64,
    /// Samples the peer missed or found corrupt.
    pub lost: AtomicU64,
    /// Fan-in: messages the peer sent.
    pub sent: AtomicU64,
}

#[repr(C)]
struct Layout {
    head: Head,
    slots: [Slot; MAX_PEERS],
}

const SIZE: usize = std::mem::size_of::<Layout>().next_multiple_of(4096);

/// The mapped board.
pub(crate) struct Board {
    layout: NonNull<Layout>,
}

impl std::fmt::Debug for Board {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Board").finish_non_exhaustive()
    }
}

// SAFETY: the board holds only atomics in shared memory.
unsafe impl Send for Board {}

impl Board {
    /// Opens (creating) the board of the run of `config`.
    pub(crate) fn open(config: &BusConfig) -> Result<Self, BenchError> {
        let path = PathBuf::from("/dev/shm").join(format!("{}bench_board", config.prefix));
        let io = |source: std::io::Error| BenchError::Io {
            what: format!("open bench board {}", path.display()),
            source,
        };
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .open(&path)
            .map_err(io)?;
        if file.metadata().map_err(io)?.len() < SIZE as u64 {
            file.set_len(SIZE as u64).map_err(io)?;
        }
        // SAFETY: mapping a file opened read-write, of at least SIZE bytes; checked below.
        let ptr = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                SIZE,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            return Err(io(std::io::Error::last_os_error()));
        }
        let layout = NonNull::new(ptr.cast::<Layout>())
            .ok_or_else(|| io(std::io::Error::other("mmap returned null")))?;
        Ok(Self { layout })
    }

    fn layout(&self) -> &Layout {
        // SAFETY: mapped for the lifetime of self, page-aligned, atomics only (zero is valid).
        unsafe { self.layout.as_ref() }
    }

    pub(crate) fn head(&self) -> &Head {
        &self.layout().head
    }

    pub(crate) fn slot(&self, i: usize) -> &Slot {
        &self.layout().slots[i.min(MAX_PEERS - 1)]
    }

    /// Adds one to `word` and wakes its waiters.
    pub(crate) fn bump(word: &AtomicU32) {
        word.fetch_add(1, Ordering::SeqCst);
        futex_wake(word);
    }

    /// Sets `word` to `value` and wakes its waiters.
    pub(crate) fn set(word: &AtomicU32, value: u32) {
        word.store(value, Ordering::SeqCst);
        futex_wake(word);
    }

    /// Sleeps until `word >= target` or `timeout` passes; returns the last value seen.
    pub(crate) fn wait_at_least(word: &AtomicU32, target: u32, timeout: Duration) -> u32 {
        let deadline = Instant::now() + timeout;
        loop {
            let now = word.load(Ordering::SeqCst);
            let left = deadline.saturating_duration_since(Instant::now());
            if now >= target || left.is_zero() {
                return now;
            }
            futex_wait(word, now, left);
        }
    }
}

impl Drop for Board {
    fn drop(&mut self) {
        // SAFETY: unmapping what `open` mapped.
        unsafe { libc::munmap(self.layout.as_ptr().cast(), SIZE) };
    }
}

fn futex_wake(word: &AtomicU32) {
    // SAFETY: FUTEX_WAKE on the address of a live, aligned u32.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAKE,
            i32::MAX,
            std::ptr::null::<libc::timespec>(),
        );
    }
}

fn futex_wait(word: &AtomicU32, expected: u32, timeout: Duration) {
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: FUTEX_WAIT on a live, aligned u32 with a valid relative timeout.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT,
            expected,
            &ts as *const libc::timespec,
        );
    }
}

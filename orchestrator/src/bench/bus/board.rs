//! The bench's own coordination page, outside the transports being measured: peers announce
//! that they are ready, acknowledge fan-out rounds, write down when they had a sample and
//! what they lost. One shared-memory file named with the run's prefix, so purge removes it.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use bus::BusConfig;
use bus::shm::{SharedFile, SharedWords};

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

// SAFETY: atomics and plain padding only; all zeros is the fresh state.
unsafe impl SharedWords for Layout {}

/// The mapped board.
#[derive(Debug)]
pub(crate) struct Board {
    file: SharedFile<Layout>,
}

impl Board {
    /// Opens (creating) the board of the run of `config`.
    pub(crate) fn open(config: &BusConfig) -> Result<Self, BenchError> {
        let path = PathBuf::from("/dev/shm").join(format!("{}bench_board", config.prefix));
        let io = |source: std::io::Error| BenchError::Io {
            what: format!("open bench board {}", path.display()),
            source,
        };
        let file = SharedFile::open(&path).map_err(io)?;
        Ok(Self { file })
    }

    fn layout(&self) -> &Layout {
        self.file.get()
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
        bus::shm::wake(word);
    }

    /// Sets `word` to `value` and wakes its waiters.
    pub(crate) fn set(word: &AtomicU32, value: u32) {
        word.store(value, Ordering::SeqCst);
        bus::shm::wake(word);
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
            bus::shm::wait(word, now, left);
        }
    }
}

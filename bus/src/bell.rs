//! Doorbells: how a publisher wakes the processes that wait for its topic.
//!
//! iceoryx2 0.10 wakes a listener with one Unix datagram per listener per notify, and a waiting
//! process pays `epoll_wait` plus two `recvfrom` per wake-up. A doorbell is one 32-bit futex
//! word per topic in a one-page shared-memory file of the run (named with the run's prefix, so
//! [`crate::liveness::purge`] removes it). A publisher bumps the word after every send and, only
//! if somebody sleeps on it, wakes every sleeper with one `FUTEX_WAKE`: a fan-out of one system
//! call instead of one datagram per subscriber. iceoryx2's samples stay the data path.
//!
//! No wake-up is lost: a waiter announces itself (and the ring count it waits for) in the
//! page's `sleep` word before it re-reads the ring word, and sleeps only while the ring word
//! still holds the value it last saw (the kernel compares it atomically with going to sleep); a
//! publisher bumps the ring word before it reads `sleep`. Both sides use sequentially
//! consistent operations, so at least one of them sees the other.
//!
//! A waiter may ask for several rings at once (the lockstep orchestrator waits for a report
//! from every robot): publishers then wake it only when the count is reached, not on every
//! report. With several sleepers the page keeps the lowest target until the last one leaves,
//! so a target can only be met early (a spurious wake-up), never late.
//!
//! A waiter sleeps in `futex_waitv` (Linux 5.16) on the words of all its sources, the run's
//! alarm word (rung when dead peers were cleaned up, see [`announce_peer_death`]) and a
//! process-local word that the SIGTERM/SIGINT handler bumps, so a termination request that
//! arrives between the last check and the sleep still ends the sleep.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use crate::config::BusConfig;
use crate::error::BusError;
use crate::futex::{self, Sharing};
use crate::shm::{SHM_DIR, SharedFile, SharedWords};
use crate::spin::SpinSlot;

/// The words of one doorbell page. A fresh (all-zero) file is a valid state, so processes that
/// open the same bell at once need no initialisation handshake.
#[repr(C)]
struct Words {
    /// Bumped after every publish; wraps.
    ring: AtomicU32,
    _pad: u32,
    /// Sleepers (high 32 bits) and the lowest ring value one of them waits for (low 32 bits).
    sleep: AtomicU64,
    /// Run page only: processes spinning in a hybrid wait right now.
    spinners: AtomicU32,
    /// Ports that have the page open, plus [`RETIRED`] once the last one left: the last one
    /// removes the file, and nobody joins a retired page (they open a fresh file instead).
    users: AtomicU32,
}

// SAFETY: atomics and plain padding only; all zeros is the fresh state.
unsafe impl SharedWords for Words {}

const RETIRED: u32 = 1 << 31;
/// Attempts to join a page that is being retired before giving up; the retiring process
/// unlinks it a few instructions after marking it.
const JOIN_ATTEMPTS: u32 = 10_000;

/// Joins a page as one more user, unless its last user retired it.
fn join(words: &Words) -> bool {
    let users = &words.users;
    let mut now = users.load(Ordering::SeqCst);
    loop {
        if now & RETIRED != 0 {
            return false;
        }
        match users.compare_exchange_weak(now, now + 1, Ordering::SeqCst, Ordering::SeqCst) {
            Ok(_) => return true,
            Err(seen) => now = seen,
        }
    }
}

/// One mapped doorbell page.
#[derive(Debug)]
struct Page {
    file: SharedFile<Words>,
    path: PathBuf,
}

impl Page {
    fn open(path: PathBuf) -> Result<Self, BusError> {
        for _ in 0..JOIN_ATTEMPTS {
            let file = SharedFile::<Words>::open(&path).map_err(|e| BusError::Setup {
                what: format!("open doorbell `{}`", path.display()),
                detail: e.to_string(),
            })?;
            if join(file.get()) {
                return Ok(Self { file, path });
            }
            // Retired: unmap without leaving (we never joined) and open the fresh file.
            drop(file);
            std::thread::yield_now();
        }
        Err(BusError::Setup {
            what: format!("open doorbell `{}`", path.display()),
            detail: "the file stays retired (its last user died while removing it?)".into(),
        })
    }

    /// Leaves the page; true if this was the last user, who then removes the file.
    fn leave(&self) -> bool {
        let users = &self.words().users;
        let mut now = users.load(Ordering::SeqCst);
        loop {
            let next = if now & !RETIRED <= 1 {
                RETIRED
            } else {
                now - 1
            };
            match users.compare_exchange_weak(now, next, Ordering::SeqCst, Ordering::SeqCst) {
                Ok(_) => return next == RETIRED,
                Err(seen) => now = seen,
            }
        }
    }

    fn ring(&self) {
        let w = self.words();
        let now = w.ring.fetch_add(1, Ordering::SeqCst).wrapping_add(1);
        let sleep = w.sleep.load(Ordering::SeqCst);
        if (sleep >> 32) != 0 && reached(now, sleep as u32) {
            futex::wake(&w.ring, Sharing::Processes);
        }
    }

    fn register(&self, target: u32) {
        let sleep = &self.words().sleep;
        let mut now = sleep.load(Ordering::SeqCst);
        loop {
            let count = now >> 32;
            let lowest = if count == 0 || reached(now as u32, target) {
                target
            } else {
                now as u32
            };
            let next = ((count + 1) << 32) | lowest as u64;
            match sleep.compare_exchange_weak(now, next, Ordering::SeqCst, Ordering::SeqCst) {
                Ok(_) => return,
                Err(seen) => now = seen,
            }
        }
    }

    fn unregister(&self) {
        self.words().sleep.fetch_sub(1 << 32, Ordering::SeqCst);
    }

    fn words(&self) -> &Words {
        self.file.get()
    }
}

impl Drop for Page {
    fn drop(&mut self) {
        if self.leave() {
            // Nobody can have created another file at this path: the retired one was there
            // until now, so openers found it (and moved on) instead of creating one.
            let _ = std::fs::remove_file(&self.path);
        }
        // The mapping goes with `file`.
    }
}

/// True if `value` has reached `target` on the wrapping 32-bit ring.
pub(crate) fn reached(value: u32, target: u32) -> bool {
    (value.wrapping_sub(target) as i32) >= 0
}

fn bell_path(config: &BusConfig, what: &str) -> Result<PathBuf, BusError> {
    config.check()?;
    if what.is_empty()
        || !what
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(BusError::Config(format!(
            "doorbell name `{what}` must be non-empty ASCII letters, digits, `_` or `-`"
        )));
    }
    Ok(PathBuf::from(SHM_DIR).join(format!("{}bell.{what}", config.prefix)))
}

/// The futex word of one topic: publishers ring it, waiters sleep on it.
#[derive(Debug)]
pub struct Doorbell {
    page: Page,
}

impl Doorbell {
    /// Opens (creating if needed) the doorbell of `topic` in the run of `config`.
    pub fn open(config: &BusConfig, topic: &str) -> Result<Self, BusError> {
        if topic.is_empty() {
            return Err(BusError::Config("a doorbell needs a topic name".into()));
        }
        Ok(Self {
            page: Page::open(bell_path(config, &format!("topic_{topic}"))?)?,
        })
    }

    /// Tells every waiter that the topic has news. Costs one atomic increment, plus one
    /// `FUTEX_WAKE` if somebody sleeps on the bell.
    pub fn ring(&self) {
        self.page.ring();
    }

    /// The current value of the bell's word.
    pub fn value(&self) -> u32 {
        self.page.words().ring.load(Ordering::SeqCst)
    }

    /// The shared-memory file of this bell.
    pub fn path(&self) -> &std::path::Path {
        &self.page.path
    }

    pub(crate) fn word(&self) -> &AtomicU32 {
        &self.page.words().ring
    }

    /// Counts a sleeper that waits until the ring word reaches `target`.
    pub(crate) fn register(&self, target: u32) {
        self.page.register(target);
    }

    /// Removes a sleeper counted by [`Doorbell::register`].
    pub(crate) fn unregister(&self) {
        self.page.unregister();
    }
}

/// The run-wide page: the alarm word (rung after dead peers were cleaned up) and the count of
/// processes spinning, which bounds spinning to the cores there are.
#[derive(Debug)]
pub struct RunBell {
    page: Page,
}

impl RunBell {
    /// Opens (creating if needed) the run-wide page of the run of `config`.
    pub fn open(config: &BusConfig) -> Result<Self, BusError> {
        Ok(Self {
            page: Page::open(bell_path(config, "run")?)?,
        })
    }

    /// Wakes every waiter of the run so that it checks its sources for dead peers. Always one
    /// `FUTEX_WAKE`: waiters do not register on this page (see `Waiter::register`).
    pub fn ring(&self) {
        let w = self.page.words();
        w.ring.fetch_add(1, Ordering::SeqCst);
        futex::wake(&w.ring, Sharing::Processes);
    }

    pub(crate) fn word(&self) -> &AtomicU32 {
        &self.page.words().ring
    }

    /// Claims one of `slots` spinning slots of the run; `None` if all are taken.
    pub(crate) fn try_spin(&self, slots: u32) -> Option<SpinSlot<'_>> {
        SpinSlot::claim(&self.page.words().spinners, slots)
    }
}

/// Wakes every waiter of the run of `config` so that it drains its listeners and reports
/// dead peers (`Wake::Ready { peer_died: true, .. }`). Call it after
/// [`crate::liveness::sweep_dead_nodes`] removed somebody.
pub fn announce_peer_death(config: &BusConfig) -> Result<(), BusError> {
    RunBell::open(config)?.ring();
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use crate::clock::Deadline;
    use crate::futex::{Slept, WaitEntry, waitv};
    use crate::liveness::{self, RunGuard};
    use std::sync::Arc;
    use std::time::Duration;

    #[test]
    fn two_openers_share_one_word_and_purge_removes_it() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let a = Doorbell::open(&config, "frame").unwrap();
        let b = Doorbell::open(&config, "frame").unwrap();
        let other = Doorbell::open(&config, "report").unwrap();
        assert_eq!(a.value(), 0);
        a.ring();
        a.ring();
        assert_eq!(b.value(), 2);
        assert_eq!(other.value(), 0);
        let name = a.path().file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.starts_with(&config.prefix), "{name}");
        drop(a);
        assert!(a_path_exists(&config, &name));
        drop((b, other));
        // The last user removed the file; a new opener starts from a fresh one.
        assert!(!a_path_exists(&config, &name));
        let again = Doorbell::open(&config, "frame").unwrap();
        assert_eq!(again.value(), 0);
        // A process that dies holding a bell leaves its file to purge.
        std::mem::forget(again);
        let removed = liveness::purge(&config).unwrap();
        assert!(removed.shm_files.contains(&name), "{removed:?}");
        assert!(liveness::leftovers(&config).unwrap().is_empty());
    }

    fn a_path_exists(config: &BusConfig, name: &str) -> bool {
        liveness::leftovers(config)
            .unwrap()
            .shm_files
            .iter()
            .any(|f| f == name)
    }

    #[test]
    fn a_retired_page_is_not_joined() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let a = Doorbell::open(&config, "frame").unwrap();
        a.ring();
        // The interleaving where an opener maps the file just before its last user retires
        // it: the opener must not join the retired page.
        let late = SharedFile::<Words>::open(a.path()).unwrap();
        drop(a);
        assert!(!join(late.get()));
        drop(late);
        let fresh = Doorbell::open(&config, "frame").unwrap();
        assert_eq!(fresh.value(), 0);
    }

    #[test]
    fn bad_names_are_refused() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        assert!(Doorbell::open(&config, "a/b").is_err());
        assert!(Doorbell::open(&config, "").is_err());
    }

    #[test]
    fn a_stale_expected_value_does_not_sleep() {
        // The interleaving that loses wake-ups elsewhere: the ring happens after the waiter
        // read the word but before it sleeps. The kernel sees the changed word and returns.
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let bell = Doorbell::open(&config, "frame").unwrap();
        let seen = bell.value();
        bell.register(seen.wrapping_add(1));
        bell.ring();
        let entries = [WaitEntry::new(bell.word(), seen, Sharing::Processes)];
        // A deadline far away: if the wake-up were lost, the test would hang, not pass.
        let slept = waitv(
            &entries,
            Deadline::after(Duration::from_secs(600)).timespec(),
        )
        .unwrap();
        assert_eq!(slept, Slept::Woken);
        bell.unregister();
    }

    #[test]
    fn a_sleeper_waiting_for_many_rings_is_woken_only_when_they_are_reached() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let bell = Doorbell::open(&config, "report").unwrap();
        let seen = bell.value();
        let flag = |b: &Doorbell| b.page.words().sleep.load(Ordering::SeqCst);
        bell.register(seen.wrapping_add(3));
        // A second sleeper with a nearer target lowers the page's target; leaving keeps it.
        bell.register(seen.wrapping_add(1));
        assert_eq!(flag(&bell) as u32, seen.wrapping_add(1));
        bell.unregister();
        assert_eq!(flag(&bell) >> 32, 1);
        bell.unregister();
        // Alone again: the next sleeper sets its own target.
        bell.register(seen.wrapping_add(3));
        assert_eq!(flag(&bell) as u32, seen.wrapping_add(3));
        bell.unregister();
        assert!(reached(5, 5) && reached(6, 5) && !reached(4, 5));
        assert!(reached(2, u32::MAX - 1) && !reached(u32::MAX - 1, 2));
    }

    #[test]
    fn the_deadline_ends_a_sleep() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let bell = Doorbell::open(&config, "frame").unwrap();
        let entries = [WaitEntry::new(
            bell.word(),
            bell.value(),
            Sharing::Processes,
        )];
        let slept = waitv(
            &entries,
            Deadline::after(Duration::from_millis(1)).timespec(),
        )
        .unwrap();
        assert_eq!(slept, Slept::TimedOut);
    }

    #[test]
    fn a_ring_from_another_thread_wakes_a_sleeper() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let bell = Arc::new(Doorbell::open(&config, "frame").unwrap());
        let seen = bell.value();
        bell.register(seen.wrapping_add(1));
        let ringer = {
            let bell = Arc::clone(&bell);
            // The ring happens before or during the sleep; either way the sleep ends.
            std::thread::spawn(move || bell.ring())
        };
        let entries = [WaitEntry::new(bell.word(), seen, Sharing::Processes)];
        let slept = waitv(
            &entries,
            Deadline::after(Duration::from_secs(600)).timespec(),
        )
        .unwrap();
        assert_eq!(slept, Slept::Woken);
        ringer.join().unwrap();
        assert_ne!(bell.value(), seen);
    }

    #[test]
    fn spinning_slots_are_bounded() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let run_bell = RunBell::open(&config).unwrap();
        let a = run_bell.try_spin(1);
        assert!(a.is_some());
        assert!(run_bell.try_spin(1).is_none());
        drop(a);
        assert!(run_bell.try_spin(1).is_some());
    }
}

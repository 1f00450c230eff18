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
//! process-local word that the SIGTERM/SIGINT handler of this module bumps, so a termination
//! request that arrives between the last check and the sleep still ends the sleep.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use crate::shm::{SharedFile, SharedWords};
use crate::{BusConfig, BusError};

const SHM_DIR: &str = "/dev/shm";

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

/// One mapped doorbell page.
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
            futex_wake(&w.ring, Sharing::Processes);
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
        futex_wake(&w.ring, Sharing::Processes);
    }

    pub(crate) fn word(&self) -> &AtomicU32 {
        &self.page.words().ring
    }

    /// Claims one of `slots` spinning slots of the run; `None` if all are taken.
    pub(crate) fn try_spin(&self, slots: u32) -> Option<SpinSlot<'_>> {
        let spinners = &self.page.words().spinners;
        let mut now = spinners.load(Ordering::Relaxed);
        loop {
            if now >= slots {
                return None;
            }
            match spinners.compare_exchange_weak(now, now + 1, Ordering::AcqRel, Ordering::Relaxed)
            {
                Ok(_) => return Some(SpinSlot { spinners }),
                Err(seen) => now = seen,
            }
        }
    }
}

/// A claimed spinning slot; released on drop. A process killed while spinning leaks its slot
/// for the rest of the run, which only makes the others spin less.
pub(crate) struct SpinSlot<'a> {
    spinners: &'a AtomicU32,
}

impl Drop for SpinSlot<'_> {
    fn drop(&mut self) {
        self.spinners.fetch_sub(1, Ordering::AcqRel);
    }
}

/// Wakes every waiter of the run of `config` so that it drains its listeners and reports
/// dead peers (`Wake::Ready { peer_died: true, .. }`). Call it after
/// [`crate::liveness::sweep_dead_nodes`] removed somebody.
pub fn announce_peer_death(config: &BusConfig) -> Result<(), BusError> {
    RunBell::open(config)?.ring();
    Ok(())
}

/// Whether a futex word is shared between processes or private to this one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Sharing {
    Processes,
    Private,
}

/// `FUTEX_WAKE` of every sleeper on `word`.
pub(crate) fn futex_wake(word: &AtomicU32, sharing: Sharing) {
    let op = match sharing {
        Sharing::Processes => libc::FUTEX_WAKE,
        Sharing::Private => libc::FUTEX_WAKE | libc::FUTEX_PRIVATE_FLAG,
    };
    // SAFETY: FUTEX_WAKE reads nothing but the address of a live, aligned u32; it is
    // async-signal-safe, which the termination handler relies on.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            op,
            i32::MAX,
            std::ptr::null::<libc::timespec>(),
            std::ptr::null::<u32>(),
            0u32,
        );
    }
}

const FUTEX2_SIZE_U32: u32 = 0x02;
const FUTEX2_PRIVATE: u32 = 128;

/// One entry of a `futex_waitv` call (`struct futex_waitv` of the kernel ABI).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub(crate) struct WaitEntry {
    val: u64,
    uaddr: u64,
    flags: u32,
    reserved: u32,
}

impl WaitEntry {
    /// Sleep while `word` holds `expected`.
    pub(crate) fn new(word: &AtomicU32, expected: u32, sharing: Sharing) -> Self {
        let private = match sharing {
            Sharing::Processes => 0,
            Sharing::Private => FUTEX2_PRIVATE,
        };
        Self {
            val: expected as u64,
            uaddr: word.as_ptr() as u64,
            flags: FUTEX2_SIZE_U32 | private,
            reserved: 0,
        }
    }
}

/// How a `futex_waitv` sleep ended. Every outcome means "look again"; none is an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Slept {
    /// A word was woken (or changed before the sleep began).
    Woken,
    /// The deadline passed.
    TimedOut,
    /// A signal handler ran.
    Interrupted,
}

/// The most words one sleep can watch (kernel limit of `futex_waitv`).
pub(crate) const MAX_WAIT_ENTRIES: usize = 128;

/// Sleeps until one of `entries` is woken or no longer holds its expected value, a signal
/// handler runs, or `deadline` (CLOCK_MONOTONIC) passes. `None` sleeps without a deadline.
pub(crate) fn futex_waitv(
    entries: &[WaitEntry],
    deadline: Option<libc::timespec>,
) -> Result<Slept, BusError> {
    let timeout = deadline
        .as_ref()
        .map_or(std::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: `entries` is a valid array of `struct futex_waitv` of the given length whose
    // addresses point at live, aligned u32 words; `timeout` is null or a valid timespec.
    let rc = unsafe {
        libc::syscall(
            libc::SYS_futex_waitv,
            entries.as_ptr(),
            entries.len() as libc::c_uint,
            0u32,
            timeout,
            libc::CLOCK_MONOTONIC,
        )
    };
    if rc >= 0 {
        return Ok(Slept::Woken);
    }
    let err = std::io::Error::last_os_error();
    match err.raw_os_error() {
        Some(libc::EAGAIN) => Ok(Slept::Woken),
        Some(libc::ETIMEDOUT) => Ok(Slept::TimedOut),
        Some(libc::EINTR) => Ok(Slept::Interrupted),
        Some(libc::ENOSYS) => Err(BusError::Io {
            what: "futex_waitv",
            detail: "this kernel has no futex_waitv (Linux 5.16 or newer is needed)".into(),
        }),
        _ => Err(BusError::Io {
            what: "futex_waitv",
            detail: err.to_string(),
        }),
    }
}

/// Now plus `timeout` as an absolute CLOCK_MONOTONIC time; `None` if that is too far away to
/// be worth a deadline (centuries).
pub(crate) fn monotonic_deadline(timeout: std::time::Duration) -> Option<libc::timespec> {
    let now = crate::clock::monotonic_ns();
    let at = u64::try_from(timeout.as_nanos())
        .ok()
        .and_then(|t| now.checked_add(t))?;
    Some(libc::timespec {
        tv_sec: (at / 1_000_000_000) as libc::time_t,
        tv_nsec: (at % 1_000_000_000) as libc::c_long,
    })
}

/// Termination requests (SIGTERM, SIGINT) as a wake-up reason.
pub(crate) mod termination {
    use super::*;

    static REQUESTED: AtomicBool = AtomicBool::new(false);
    static WORD: AtomicU32 = AtomicU32::new(0);
    static INSTALLED: std::sync::Once = std::sync::Once::new();
    /// Handlers that were installed before ours, by signal (index 0: SIGTERM, 1: SIGINT);
    /// 0 means none to call.
    static PREVIOUS: [AtomicUsize; 2] = [AtomicUsize::new(0), AtomicUsize::new(0)];
    static PREVIOUS_SIGINFO: [AtomicBool; 2] = [AtomicBool::new(false), AtomicBool::new(false)];

    const SIGNALS: [libc::c_int; 2] = [libc::SIGTERM, libc::SIGINT];

    extern "C" fn on_signal(sig: libc::c_int, info: *mut libc::siginfo_t, ctx: *mut libc::c_void) {
        REQUESTED.store(true, Ordering::SeqCst);
        WORD.fetch_add(1, Ordering::SeqCst);
        futex_wake(&WORD, Sharing::Private);
        let Some(k) = SIGNALS.iter().position(|&s| s == sig) else {
            return;
        };
        let previous = PREVIOUS[k].load(Ordering::SeqCst);
        if previous == 0 {
            return;
        }
        // SAFETY: `previous` is the address of the handler that was installed for `sig` before
        // ours, called with the signature its SA_SIGINFO flag declared.
        unsafe {
            if PREVIOUS_SIGINFO[k].load(Ordering::SeqCst) {
                let f: extern "C" fn(libc::c_int, *mut libc::siginfo_t, *mut libc::c_void) =
                    std::mem::transmute(previous);
                f(sig, info, ctx);
            } else {
                let f: extern "C" fn(libc::c_int) = std::mem::transmute(previous);
                f(sig);
            }
        }
    }

    /// Installs the handlers once per process. iceoryx2 installs its own handler lazily, on
    /// its first termination check; that check is forced here first, so its handler is the
    /// one ours chains to (and iceoryx2's own waits keep seeing the signal) rather than one
    /// that would later replace ours.
    pub(crate) fn install() {
        INSTALLED.call_once(|| {
            use iceoryx2::prelude::*;
            use iceoryx2::waitset::WaitSetRunResult;
            if let Ok(probe) = WaitSetBuilder::new()
                .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
                .create::<ipc::Service>()
            {
                // An empty wait set fails right after the termination check; a request that
                // was pending there is kept.
                if let Ok(WaitSetRunResult::TerminationRequest) = probe
                    .wait_and_process_once_with_timeout(
                        |_| CallbackProgression::Continue,
                        std::time::Duration::ZERO,
                    )
                {
                    REQUESTED.store(true, Ordering::SeqCst);
                }
            }
            for (k, &sig) in SIGNALS.iter().enumerate() {
                // SAFETY: zeroed sigaction structs are valid; sigaction is given valid
                // pointers; the handler is async-signal-safe (atomics and a raw futex call).
                unsafe {
                    let mut new: libc::sigaction = std::mem::zeroed();
                    new.sa_sigaction = on_signal as *const () as usize;
                    // No SA_RESTART: a sleep that the signal interrupts returns EINTR.
                    new.sa_flags = libc::SA_SIGINFO;
                    libc::sigemptyset(&mut new.sa_mask);
                    let mut old: libc::sigaction = std::mem::zeroed();
                    if libc::sigaction(sig, &new, &mut old) != 0 {
                        continue;
                    }
                    let handler = old.sa_sigaction;
                    let ours = on_signal as *const () as usize;
                    if handler != libc::SIG_DFL && handler != libc::SIG_IGN && handler != ours {
                        PREVIOUS_SIGINFO[k]
                            .store(old.sa_flags & libc::SA_SIGINFO != 0, Ordering::SeqCst);
                        PREVIOUS[k].store(handler, Ordering::SeqCst);
                    }
                }
            }
        });
    }

    /// The word the handler bumps; read it before [`take`], sleep on the value read.
    pub(crate) fn word() -> &'static AtomicU32 {
        &WORD
    }

    /// True once per termination request (like iceoryx2's own check, it is consumed).
    pub(crate) fn take() -> bool {
        REQUESTED.swap(false, Ordering::SeqCst)
    }
}

/// Spinning budget of a hybrid wait, adapted to how long data took to come: it grows while
/// data keeps arriving within the spin and shrinks to nothing when waits end in sleep, so a
/// process whose peers take long (or share its core) stops spinning.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SpinBudget {
    ns: u64,
    /// Waits left before a budget of zero is tried again.
    retry_in: u32,
}

/// Longest spin of one wait: about two wake-ups' worth, far below a scheduler slice.
pub(crate) const MAX_SPIN_NS: u64 = 30_000;
const MIN_SPIN_NS: u64 = 1_000;
const RETRY_AFTER: u32 = 32;

impl Default for SpinBudget {
    fn default() -> Self {
        Self {
            ns: MAX_SPIN_NS / 4,
            retry_in: 0,
        }
    }
}

impl SpinBudget {
    /// How long this wait may spin.
    pub(crate) fn allowance(&mut self) -> u64 {
        if self.ns == 0 {
            if self.retry_in == 0 {
                self.retry_in = RETRY_AFTER;
                return MIN_SPIN_NS;
            }
            self.retry_in -= 1;
        }
        self.ns
    }

    /// Data arrived after spinning `spent` ns.
    pub(crate) fn hit(&mut self, spent: u64) {
        self.ns = (spent.max(MIN_SPIN_NS) * 2)
            .clamp(MIN_SPIN_NS, MAX_SPIN_NS)
            .max(self.ns);
    }

    /// The spinner was preempted: the cores are busy, so no spinning for a long while.
    pub(crate) fn preempted(&mut self) {
        self.ns = 0;
        self.retry_in = RETRY_AFTER * 32;
    }

    /// The spin ran out and the wait had to sleep.
    pub(crate) fn miss(&mut self) {
        self.ns /= 2;
        if self.ns < MIN_SPIN_NS {
            self.ns = 0;
        }
    }
}

/// How a spin ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Spun {
    /// The condition held after this many ns.
    Hit(u64),
    /// The budget ran out.
    Expired,
    /// The spinner lost its core in the middle (a gap far longer than one round of checks):
    /// something else wants this core, so spinning steals from it.
    Preempted,
}

/// A gap between two time checks of a spin that only a lost core explains (a round of checks
/// takes well under a microsecond).
const PREEMPTION_GAP_NS: u64 = 50_000;

/// Spins (with a CPU relax hint) until `changed` returns true or `budget_ns` has passed.
pub(crate) fn spin_until(budget_ns: u64, mut changed: impl FnMut() -> bool) -> Spun {
    let start = Instant::now();
    let mut last = 0u64;
    loop {
        for _ in 0..32 {
            if changed() {
                return Spun::Hit(start.elapsed().as_nanos() as u64);
            }
            std::hint::spin_loop();
        }
        let now = start.elapsed().as_nanos() as u64;
        if now - last > PREEMPTION_GAP_NS {
            return Spun::Preempted;
        }
        last = now;
        if now >= budget_ns {
            return Spun::Expired;
        }
    }
}

/// Spinning slots for this machine: one core is left to the processes being waited for.
pub(crate) fn spin_slots() -> u32 {
    static SLOTS: AtomicU32 = AtomicU32::new(u32::MAX);
    let cached = SLOTS.load(Ordering::Relaxed);
    if cached != u32::MAX {
        return cached;
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let slots = u32::try_from(cores.saturating_sub(1)).unwrap_or(u32::MAX - 1);
    SLOTS.store(slots, Ordering::Relaxed);
    slots
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use std::sync::Arc;
    use std::time::Duration;

    struct Files(BusConfig);
    impl Drop for Files {
        fn drop(&mut self) {
            let _ = crate::liveness::purge(&self.0);
        }
    }

    fn run() -> Files {
        Files(BusConfig::unique(&std::env::temp_dir(), 2).unwrap())
    }

    #[test]
    fn two_openers_share_one_word_and_purge_removes_it() {
        let files = run();
        let a = Doorbell::open(&files.0, "frame").unwrap();
        let b = Doorbell::open(&files.0, "frame").unwrap();
        let other = Doorbell::open(&files.0, "report").unwrap();
        assert_eq!(a.value(), 0);
        a.ring();
        a.ring();
        assert_eq!(b.value(), 2);
        assert_eq!(other.value(), 0);
        let name = a.path().file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.starts_with(&files.0.prefix), "{name}");
        drop(a);
        assert!(a_path_exists(&files.0, &name));
        drop((b, other));
        // The last user removed the file; a new opener starts from a fresh one.
        assert!(!a_path_exists(&files.0, &name));
        let again = Doorbell::open(&files.0, "frame").unwrap();
        assert_eq!(again.value(), 0);
        // A process that dies holding a bell leaves its file to purge.
        std::mem::forget(again);
        let removed = crate::liveness::purge(&files.0).unwrap();
        assert!(removed.shm_files.contains(&name), "{removed:?}");
        assert!(crate::liveness::leftovers(&files.0).unwrap().is_empty());
    }

    fn a_path_exists(config: &BusConfig, name: &str) -> bool {
        crate::liveness::leftovers(config)
            .unwrap()
            .shm_files
            .iter()
            .any(|f| f == name)
    }

    #[test]
    fn a_retired_page_is_not_joined() {
        let files = run();
        let a = Doorbell::open(&files.0, "frame").unwrap();
        a.ring();
        // The interleaving where an opener maps the file just before its last user retires
        // it: the opener must not join the retired page.
        let late = SharedFile::<Words>::open(a.path()).unwrap();
        drop(a);
        assert!(!join(late.get()));
        drop(late);
        let fresh = Doorbell::open(&files.0, "frame").unwrap();
        assert_eq!(fresh.value(), 0);
    }

    #[test]
    fn bad_names_are_refused() {
        let files = run();
        assert!(Doorbell::open(&files.0, "a/b").is_err());
        assert!(Doorbell::open(&files.0, "").is_err());
    }

    #[test]
    fn a_stale_expected_value_does_not_sleep() {
        // The interleaving that loses wake-ups elsewhere: the ring happens after the waiter
        // read the word but before it sleeps. The kernel sees the changed word and returns.
        let files = run();
        let bell = Doorbell::open(&files.0, "frame").unwrap();
        let seen = bell.value();
        bell.register(seen.wrapping_add(1));
        bell.ring();
        let entries = [WaitEntry::new(bell.word(), seen, Sharing::Processes)];
        // A deadline far away: if the wake-up were lost, the test would hang, not pass.
        let slept = futex_waitv(&entries, monotonic_deadline(Duration::from_secs(600))).unwrap();
        assert_eq!(slept, Slept::Woken);
        bell.unregister();
    }

    #[test]
    fn a_sleeper_waiting_for_many_rings_is_woken_only_when_they_are_reached() {
        let files = run();
        let bell = Doorbell::open(&files.0, "report").unwrap();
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
        let files = run();
        let bell = Doorbell::open(&files.0, "frame").unwrap();
        let entries = [WaitEntry::new(
            bell.word(),
            bell.value(),
            Sharing::Processes,
        )];
        let slept = futex_waitv(&entries, monotonic_deadline(Duration::from_millis(1))).unwrap();
        assert_eq!(slept, Slept::TimedOut);
    }

    #[test]
    fn a_ring_from_another_thread_wakes_a_sleeper() {
        let files = run();
        let bell = Arc::new(Doorbell::open(&files.0, "frame").unwrap());
        let seen = bell.value();
        bell.register(seen.wrapping_add(1));
        let ringer = {
            let bell = Arc::clone(&bell);
            // The ring happens before or during the sleep; either way the sleep ends.
            std::thread::spawn(move || bell.ring())
        };
        let entries = [WaitEntry::new(bell.word(), seen, Sharing::Processes)];
        let slept = futex_waitv(&entries, monotonic_deadline(Duration::from_secs(600))).unwrap();
        assert_eq!(slept, Slept::Woken);
        ringer.join().unwrap();
        assert_ne!(bell.value(), seen);
    }

    #[test]
    fn the_spin_budget_shrinks_to_nothing_and_retries() {
        let mut budget = SpinBudget::default();
        for _ in 0..20 {
            let _ = budget.allowance();
            budget.miss();
        }
        let zero_run = (0..RETRY_AFTER as usize + 1)
            .map(|_| budget.allowance())
            .collect::<Vec<_>>();
        assert!(zero_run.contains(&MIN_SPIN_NS));
        assert!(zero_run.iter().filter(|&&n| n == 0).count() >= RETRY_AFTER as usize - 1);
        budget.hit(5_000);
        assert_eq!(budget.allowance(), 10_000);
        budget.hit(1_000_000);
        assert_eq!(budget.allowance(), MAX_SPIN_NS);
    }

    #[test]
    fn spinning_slots_are_bounded() {
        let files = run();
        let run_bell = RunBell::open(&files.0).unwrap();
        let a = run_bell.try_spin(1);
        assert!(a.is_some());
        assert!(run_bell.try_spin(1).is_none());
        drop(a);
        assert!(run_bell.try_spin(1).is_some());
    }
}

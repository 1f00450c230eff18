//! Every futex system call of the bus: waking the sleepers of a word, sleeping on one word, and
//! sleeping on several at once (`futex_waitv`, Linux 5.16). The doorbells, the wait set, the
//! termination handler and the shared files all go through here.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::Duration;

use crate::error::BusError;

/// Whether a futex word is shared between processes or private to this one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Sharing {
    Processes,
    Private,
}

/// `FUTEX_WAKE` of every sleeper on `word`.
pub(crate) fn wake(word: &AtomicU32, sharing: Sharing) {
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

/// `FUTEX_WAIT` on a word shared between processes: sleeps while `word` holds `expected`, at
/// most `timeout`. Returns on a wake-up, a signal, a timeout or spuriously alike: callers
/// re-check their condition.
pub(crate) fn wait(word: &AtomicU32, expected: u32, timeout: Duration) {
    futex_wait(word.as_ptr(), expected, Sharing::Processes, timeout);
}

/// The `FUTEX_WAIT` system call on the u32 at `word`; the error number if it did not return
/// after a wake-up (`EAGAIN`: the word had moved, `ETIMEDOUT`, `EINTR`).
fn futex_wait(word: *const u32, expected: u32, sharing: Sharing, timeout: Duration) -> Option<i32> {
    let op = match sharing {
        Sharing::Processes => libc::FUTEX_WAIT,
        Sharing::Private => libc::FUTEX_WAIT | libc::FUTEX_PRIVATE_FLAG,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: callers pass the address of a live, aligned u32 (an atomic of theirs, or the
    // word of a `WaitEntry`); `ts` is a valid relative timeout. FUTEX_WAIT compares the
    // expected value before it sleeps.
    let rc = unsafe {
        libc::syscall(
            libc::SYS_futex,
            word,
            op,
            expected,
            &ts as *const libc::timespec,
        )
    };
    (rc != 0).then(|| std::io::Error::last_os_error().raw_os_error().unwrap_or(0))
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
pub(crate) fn waitv(
    entries: &[WaitEntry],
    deadline: Option<libc::timespec>,
) -> Result<Slept, BusError> {
    if NO_WAITV.load(Ordering::Relaxed) {
        return wait_first(entries, deadline);
    }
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
        Some(libc::ENOSYS) => {
            if !NO_WAITV.swap(true, Ordering::Relaxed) {
                tracing::warn!(
                    "no futex_waitv here (a kernel before 5.16, or valgrind): sleeps watch \
                     their first word and look at the others every {} ms",
                    WITHOUT_WAITV_SLICE.as_millis()
                );
            }
            wait_first(entries, deadline)
        }
        _ => Err(BusError::Io {
            what: "futex_waitv",
            detail: err.to_string(),
        }),
    }
}

/// Set once `futex_waitv` answered ENOSYS: from then on [`waitv`] sleeps on the first word.
static NO_WAITV: AtomicBool = AtomicBool::new(false);

/// How long a sleep without `futex_waitv` watches its first word only before the caller looks
/// at the others again: what a wake-up on any other word may be late by.
const WITHOUT_WAITV_SLICE: Duration = Duration::from_millis(1);

/// [`waitv`] where the kernel (or valgrind, which does not know system call 449) has no
/// `futex_waitv`: `FUTEX_WAIT` on the first entry for at most [`WITHOUT_WAITV_SLICE`] or until
/// `deadline`. Every outcome means "look again", so a sleep that ends early or on another word's
/// behalf loses nothing; the first word (a topic's bell) is still woken at once.
fn wait_first(entries: &[WaitEntry], deadline: Option<libc::timespec>) -> Result<Slept, BusError> {
    let Some(first) = entries.first() else {
        return Ok(Slept::Woken);
    };
    let now = crate::clock::monotonic_ns();
    let until = deadline.map_or(u64::MAX, |d| {
        (d.tv_sec as u64)
            .saturating_mul(1_000_000_000)
            .saturating_add(d.tv_nsec as u64)
    });
    if until <= now {
        return Ok(Slept::TimedOut);
    }
    let slice = (until - now).min(WITHOUT_WAITV_SLICE.as_nanos() as u64);
    let sharing = if first.flags & FUTEX2_PRIVATE != 0 {
        Sharing::Private
    } else {
        Sharing::Processes
    };
    let failed = futex_wait(
        first.uaddr as *const u32,
        first.val as u32,
        sharing,
        Duration::from_nanos(slice),
    );
    match failed {
        None => Ok(Slept::Woken),
        Some(libc::EINTR) => Ok(Slept::Interrupted),
        Some(libc::ETIMEDOUT) if until.saturating_sub(now) <= slice => Ok(Slept::TimedOut),
        // The slice ended, the word had changed already (EAGAIN), or a spurious return.
        Some(_) => Ok(Slept::Woken),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    fn far() -> Option<libc::timespec> {
        crate::clock::Deadline::after(Duration::from_secs(600)).timespec()
    }

    #[test]
    fn without_futex_waitv_a_sleep_ends_when_its_first_word_is_woken() {
        let first = AtomicU32::new(0);
        let other = AtomicU32::new(0);
        std::thread::scope(|s| {
            s.spawn(|| {
                first.store(1, Ordering::SeqCst);
                wake(&first, Sharing::Processes);
            });
            // Until the word moved: each return is "look again", none may be a timeout.
            while first.load(Ordering::SeqCst) == 0 {
                let entries = [
                    WaitEntry::new(&first, 0, Sharing::Processes),
                    WaitEntry::new(&other, 0, Sharing::Private),
                ];
                assert_eq!(wait_first(&entries, far()).unwrap(), Slept::Woken);
            }
        });
        // A first word that moved already: no sleep at all.
        let entries = [WaitEntry::new(&first, 0, Sharing::Processes)];
        assert_eq!(wait_first(&entries, far()).unwrap(), Slept::Woken);
    }

    #[test]
    fn without_futex_waitv_the_other_words_are_looked_at_again_after_a_slice() {
        let first = AtomicU32::new(0);
        let other = AtomicU32::new(5);
        // Nobody wakes the first word: the sleep still ends (well before the deadline) so that
        // the caller sees the other word.
        let entries = [
            WaitEntry::new(&first, 0, Sharing::Private),
            WaitEntry::new(&other, 4, Sharing::Private),
        ];
        assert_eq!(wait_first(&entries, far()).unwrap(), Slept::Woken);
    }

    #[test]
    fn without_futex_waitv_a_sleep_times_out_at_its_deadline() {
        let word = AtomicU32::new(0);
        let entries = [WaitEntry::new(&word, 0, Sharing::Private)];
        let deadline = crate::clock::Deadline::after(Duration::from_millis(5)).timespec();
        let mut slices = 0;
        loop {
            match wait_first(&entries, deadline).unwrap() {
                Slept::TimedOut => break,
                Slept::Woken => slices += 1,
                Slept::Interrupted => {}
            }
            assert!(slices < 10_000, "the deadline never came");
        }
        let past = crate::clock::Deadline::after(Duration::ZERO).timespec();
        assert_eq!(wait_first(&entries, past).unwrap(), Slept::TimedOut);
        assert_eq!(wait_first(&[], past).unwrap(), Slept::Woken);
    }
}

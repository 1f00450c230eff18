//! Every futex system call of the bus: waking the sleepers of a word, sleeping on one word, and
//! sleeping on several at once (`futex_waitv`, Linux 5.16). The doorbells, the wait set, the
//! termination handler and the shared files all go through here.

use std::sync::atomic::AtomicU32;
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
pub(crate) fn monotonic_deadline(timeout: Duration) -> Option<libc::timespec> {
    let now = crate::clock::monotonic_ns();
    let at = u64::try_from(timeout.as_nanos())
        .ok()
        .and_then(|t| now.checked_add(t))?;
    Some(libc::timespec {
        tv_sec: (at / 1_000_000_000) as libc::time_t,
        tv_nsec: (at % 1_000_000_000) as libc::c_long,
    })
}

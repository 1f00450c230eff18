//! A clock every process of a run reads the same way, for latencies measured across processes.

use std::time::Duration;

/// `CLOCK_MONOTONIC` in nanoseconds. It is system-wide, so a timestamp taken in one process and
/// compared in another measures real elapsed time.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// When process `pid` started, in clock ticks since boot (field 22 of `/proc/<pid>/stat`), or
/// `None` if there is no such process or its entry cannot be read. A pid and its start time
/// name one process for the whole uptime: a pid that is reused has another start time.
pub fn process_start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may itself hold spaces and `)`.
    let after_name = &stat[stat.rfind(')')? + 1..];
    // Fields from 3 (the state) on; the start time is field 22.
    after_name
        .split_ascii_whitespace()
        .nth(22 - 3)?
        .parse()
        .ok()
}

/// A moment on the [`monotonic_ns`] clock by which a wait must end; no moment when the timeout
/// reaches centuries. One clock read makes it, and it gives the futex's absolute timeout
/// without another (a robot's tick read the clock three times to sleep once).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Deadline(Option<u64>);

impl Deadline {
    pub(crate) fn after(timeout: Duration) -> Self {
        let now = monotonic_ns();
        Self(
            u64::try_from(timeout.as_nanos())
                .ok()
                .and_then(|t| now.checked_add(t)),
        )
    }

    /// Whether the moment has come (a clock read; none without a moment).
    pub(crate) fn passed(self) -> bool {
        self.0.is_some_and(|at| monotonic_ns() >= at)
    }

    /// Nanoseconds left, `u64::MAX` without a moment.
    pub(crate) fn left_ns(self) -> u64 {
        self.0
            .map_or(u64::MAX, |at| at.saturating_sub(monotonic_ns()))
    }

    /// The moment as the absolute `CLOCK_MONOTONIC` time a futex wait takes.
    pub(crate) fn timespec(self) -> Option<libc::timespec> {
        self.0.map(|at| libc::timespec {
            tv_sec: (at / 1_000_000_000) as libc::time_t,
            tv_nsec: (at % 1_000_000_000) as libc::c_long,
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    #[test]
    fn monotonic_never_goes_back() {
        let a = super::monotonic_ns();
        let b = super::monotonic_ns();
        assert!(a > 0 && b >= a);
    }

    #[test]
    fn a_process_has_one_start_time_and_a_missing_one_none() {
        let me = std::process::id();
        let start = super::process_start_time(me);
        assert!(start.is_some());
        assert_eq!(super::process_start_time(me), start);
        // Above any pid_max the kernel allows.
        assert_eq!(super::process_start_time(u32::MAX), None);
    }

    #[test]
    fn a_deadline_passes_at_its_moment_and_one_centuries_away_never() {
        use super::Deadline;
        use std::time::Duration;
        let now = Deadline::after(Duration::ZERO);
        assert!(now.passed());
        assert_eq!(now.left_ns(), 0);
        let soon = Deadline::after(Duration::from_secs(60));
        assert!(!soon.passed());
        assert!(soon.left_ns() > 59_000_000_000 && soon.left_ns() <= 60_000_000_000);
        let ts = soon.timespec().unwrap();
        let at = ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64;
        assert!(at > super::monotonic_ns() && ts.tv_nsec < 1_000_000_000);
        let never = Deadline::after(Duration::MAX);
        assert!(!never.passed());
        assert_eq!(never.left_ns(), u64::MAX);
        assert!(never.timespec().is_none());
    }
}

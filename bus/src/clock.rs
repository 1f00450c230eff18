//! A clock every process of a run reads the same way, for latencies measured across processes.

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

#[cfg(test)]
mod tests {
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
}

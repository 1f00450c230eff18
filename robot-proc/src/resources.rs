//! The robot process's own resource use: CPU time from `getrusage`, resident memory from
//! `/proc/self/statm`.
//!
//! A [`ResourceProbe`] keeps the procfs file open and re-reads it from offset 0 into a reused
//! buffer, so one sample is one `getrusage`, one `pread` and a parse, no allocation. CPU time
//! comes from `getrusage` rather than `/proc/self/stat`: microseconds instead of clock ticks,
//! and a fraction of the cost (procfs formats 52 fields; it was 3 % of a robot's CPU).

use std::fs::File;
use std::os::unix::fs::FileExt;

use thiserror::Error;

const STATM: &str = "/proc/self/statm";

/// CPU time and resident memory of this process at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcessResources {
    /// CPU time spent in user mode, microseconds.
    pub cpu_user_us: u64,
    /// CPU time spent in the kernel on this process's behalf, microseconds.
    pub cpu_system_us: u64,
    /// Resident set size, bytes.
    pub rss_bytes: u64,
}

impl ProcessResources {
    /// User plus system CPU time, microseconds.
    pub fn cpu_total_us(&self) -> u64 {
        self.cpu_user_us.saturating_add(self.cpu_system_us)
    }
}

/// Reading process resources failed.
#[derive(Debug, Error)]
pub enum ResourceError {
    /// `getrusage` failed.
    #[error("getrusage: {0}")]
    Rusage(#[source] std::io::Error),
    /// A procfs file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A procfs file did not have the expected layout.
    #[error("{path}: field `{field}`: {reason}")]
    Parse {
        /// The file.
        path: &'static str,
        /// The field, as named in proc(5).
        field: &'static str,
        /// What was wrong.
        reason: String,
    },
    /// `sysconf` did not report a usable value.
    #[error("sysconf({name}) returned {value}")]
    Sysconf {
        /// The sysconf name.
        name: &'static str,
        /// The value returned.
        value: i64,
    },
}

/// Reads this process's CPU time and RSS; cheap enough to call every few ticks.
#[derive(Debug)]
pub struct ResourceProbe {
    statm: File,
    page_size: u64,
    buf: Vec<u8>,
}

impl ResourceProbe {
    /// Opens `/proc/self/statm` and queries the page size.
    pub fn new() -> Result<Self, ResourceError> {
        Ok(Self {
            statm: File::open(STATM).map_err(|source| ResourceError::Io {
                path: STATM,
                source,
            })?,
            page_size: sysconf("_SC_PAGESIZE", libc::_SC_PAGESIZE)?,
            buf: vec![0; 1024],
        })
    }

    /// Takes one sample.
    pub fn sample(&mut self) -> Result<ProcessResources, ResourceError> {
        let (cpu_user_us, cpu_system_us) = cpu_times()?;
        let text = read_whole(&self.statm, STATM, &mut self.buf)?;
        let resident_pages = parse_statm(text)?;
        Ok(ProcessResources {
            cpu_user_us,
            cpu_system_us,
            rss_bytes: resident_pages.saturating_mul(self.page_size),
        })
    }
}

/// Maps this executable's code into the process only as it runs. The swarm's processes are all
/// one binary (about 22 MiB of code) and a robot runs a small part of it; on every page fault
/// the kernel also maps up to 16 neighbouring pages that are in the page cache (fault-around),
/// so a robot's RSS carried about 7 MiB of code it never ran (shared: its PSS was 2 MiB).
/// `MADV_RANDOM` turns fault-around off for the code mapping, and `MADV_DONTNEED` unmaps what
/// start-up mapped (clean, read-only file pages: they stay in the page cache and come back on
/// use). Returns the bytes of code mapping advised.
pub fn map_code_on_use() -> Result<u64, ResourceError> {
    const MAPS: &str = "/proc/self/maps";
    let exe = std::fs::read_link("/proc/self/exe").map_err(|source| ResourceError::Io {
        path: "/proc/self/exe",
        source,
    })?;
    let maps =
        std::fs::read_to_string(MAPS).map_err(|source| ResourceError::Io { path: MAPS, source })?;
    let mut advised = 0;
    for line in maps.lines() {
        // `start-end perms offset dev inode path`; only the executable's code (`r-xp`): it is
        // never written, so unmapping it loses nothing.
        let mut fields = line.split_ascii_whitespace();
        let (Some(range), Some(perms)) = (fields.next(), fields.next()) else {
            continue;
        };
        if perms != "r-xp" || fields.nth(3).map(std::path::Path::new) != Some(exe.as_path()) {
            continue;
        }
        let Some((start, end)) = range.split_once('-').and_then(|(a, b)| {
            Some((
                usize::from_str_radix(a, 16).ok()?,
                usize::from_str_radix(b, 16).ok()?,
            ))
        }) else {
            continue;
        };
        let len = end.saturating_sub(start);
        for advice in [libc::MADV_RANDOM, libc::MADV_DONTNEED] {
            // SAFETY: the range is one whole mapping of this process's own read-only code
            // (from /proc/self/maps); advice changes no content: the pages are refaulted
            // from the file on the next use.
            if unsafe { libc::madvise(start as *mut libc::c_void, len, advice) } != 0 {
                return Err(ResourceError::Io {
                    path: MAPS,
                    source: std::io::Error::last_os_error(),
                });
            }
        }
        advised += len as u64;
    }
    Ok(advised)
}

/// This process's user and system CPU time, microseconds.
fn cpu_times() -> Result<(u64, u64), ResourceError> {
    // SAFETY: all-zero is a valid `rusage` (plain integers); getrusage fills it.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `usage` is a valid, writable rusage for the call's duration.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) } != 0 {
        return Err(ResourceError::Rusage(std::io::Error::last_os_error()));
    }
    let us = |t: libc::timeval| {
        u64::try_from(t.tv_sec)
            .unwrap_or(0)
            .saturating_mul(1_000_000)
            .saturating_add(u64::try_from(t.tv_usec).unwrap_or(0))
    };
    Ok((us(usage.ru_utime), us(usage.ru_stime)))
}

fn sysconf(name: &'static str, key: libc::c_int) -> Result<u64, ResourceError> {
    // SAFETY: sysconf only reads a configuration value; any key is allowed.
    let value = unsafe { libc::sysconf(key) };
    u64::try_from(value)
        .ok()
        .filter(|&v| v > 0)
        .ok_or(ResourceError::Sysconf {
            name,
            value: value as i64,
        })
}

/// Reads a procfs file from offset 0 (procfs regenerates it), growing the buffer if needed.
fn read_whole<'b>(
    file: &File,
    path: &'static str,
    buf: &'b mut Vec<u8>,
) -> Result<&'b str, ResourceError> {
    loop {
        let n = file
            .read_at(buf, 0)
            .map_err(|source| ResourceError::Io { path, source })?;
        if n < buf.len() {
            return std::str::from_utf8(&buf[..n]).map_err(|e| ResourceError::Parse {
                path,
                field: "(file)",
                reason: e.to_string(),
            });
        }
        let grown = buf.len() * 2;
        buf.resize(grown, 0);
    }
}

/// `resident` (second field, pages).
fn parse_statm(text: &str) -> Result<u64, ResourceError> {
    let raw = text
        .split_ascii_whitespace()
        .nth(1)
        .ok_or(ResourceError::Parse {
            path: STATM,
            field: "resident",
            reason: "missing".into(),
        })?;
    raw.parse().map_err(|e| ResourceError::Parse {
        path: STATM,
        field: "resident",
        reason: format!("{raw:?}: {e}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_plausible_and_cpu_time_grows_with_work() {
        let mut probe = ResourceProbe::new().unwrap();
        let before = probe.sample().unwrap();
        // Burn CPU deterministically until the CPU clock moves.
        let mut acc = 0u64;
        let mut after = before;
        while after.cpu_total_us() <= before.cpu_total_us() {
            for i in 0..1_000_000u64 {
                acc = acc.wrapping_mul(6364136223846793005).wrapping_add(i);
            }
            std::hint::black_box(acc);
            after = probe.sample().unwrap();
        }
        assert!(after.cpu_total_us() > 0);
        assert!(after.rss_bytes >= 256 * 1024, "rss {} B", after.rss_bytes);
        assert!(after.rss_bytes < 64 << 30, "rss {} B", after.rss_bytes);
        // A test thread's page-touching shows up in RSS: touch 16 MiB and look again.
        let block = vec![1u8; 16 << 20];
        std::hint::black_box(&block);
        let touched = probe.sample().unwrap();
        assert!(
            touched.rss_bytes >= after.rss_bytes + (8 << 20),
            "{touched:?} vs {after:?}"
        );
    }

    #[test]
    fn code_mapped_on_use_still_runs() {
        let before = ResourceProbe::new().unwrap().sample().unwrap();
        let advised = map_code_on_use().unwrap();
        assert!(advised > 0, "the test binary's code mapping was not found");
        // The unmapped code comes back from the file as it runs: the probe works again.
        let after = ResourceProbe::new().unwrap().sample().unwrap();
        assert!(after.cpu_total_us() >= before.cpu_total_us());
        assert_eq!(
            map_code_on_use().unwrap(),
            advised,
            "the same mapping again"
        );
    }

    #[test]
    fn statm_parsing_takes_the_resident_field() {
        assert_eq!(parse_statm("1000 321 10 1 0 50 0\n").unwrap(), 321);
        assert!(parse_statm("1000").is_err());
    }
}

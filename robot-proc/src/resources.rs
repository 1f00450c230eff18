//! The robot process's own resource use: CPU time from `getrusage`, resident memory from
//! `/proc/self/statm`; the executable's code and read-only data mapped only as they are used.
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

/// This executable's code and read-only data, mapped into the process only as they are used.
/// The swarm's processes are all one binary (about 22 MiB of code) and a robot runs a small
/// part of it; on every page fault the kernel also maps up to 16 neighbouring pages that are in
/// the page cache (fault-around), so a robot's RSS carried about 7 MiB of code it never ran
/// (shared: its PSS was 2 MiB). `MADV_RANDOM` turns fault-around off for a mapping, and
/// `MADV_DONTNEED` unmaps what was mapped so far (clean file pages: they stay in the page cache
/// and come back on use). A robot does it at start and again once it is set up, so that what
/// setting up ran (iceoryx2's ports, the controller's grid) does not stay mapped for the run:
/// its RSS went from 10–11.5 to 6.5–6.7 MiB. Only mappings of the executable that are not
/// writable and hold no page of their own (`Anonymous: 0 kB` in `smaps`: never written, so
/// unmapping loses nothing; the relocated read-only data is not among them), found once.
#[derive(Debug)]
pub struct MappedOnUse {
    ranges: Vec<(usize, usize)>,
}

impl MappedOnUse {
    /// Finds the mappings and unmaps them a first time.
    pub fn start() -> Result<Self, ResourceError> {
        const SMAPS: &str = "/proc/self/smaps";
        let exe = std::fs::read_link("/proc/self/exe").map_err(|source| ResourceError::Io {
            path: "/proc/self/exe",
            source,
        })?;
        let smaps = std::fs::read_to_string(SMAPS).map_err(|source| ResourceError::Io {
            path: SMAPS,
            source,
        })?;
        let this = Self {
            ranges: clean_read_only_mappings(&smaps, &exe),
        };
        this.unmap()?;
        Ok(this)
    }

    /// Unmaps what was mapped since (no procfs read: the executable's mappings do not change).
    /// Returns the bytes advised.
    pub fn unmap(&self) -> Result<u64, ResourceError> {
        let mut advised = 0;
        for &(start, end) in &self.ranges {
            let len = end.saturating_sub(start);
            for advice in [libc::MADV_RANDOM, libc::MADV_DONTNEED] {
                // SAFETY: the range is one whole read-only mapping of this process's own
                // executable with no page of its own (from /proc/self/smaps): advice changes
                // no content, the pages are refaulted from the file on the next use.
                if unsafe { libc::madvise(start as *mut libc::c_void, len, advice) } != 0 {
                    return Err(ResourceError::Io {
                        path: "/proc/self/smaps",
                        source: std::io::Error::last_os_error(),
                    });
                }
            }
            advised += len as u64;
        }
        Ok(advised)
    }
}

/// The mappings of `exe` in `smaps` that are read-only (`r-xp`, `r--p`) and hold no anonymous
/// page, as `(start, end)`.
fn clean_read_only_mappings(smaps: &str, exe: &std::path::Path) -> Vec<(usize, usize)> {
    let mut found = Vec::new();
    // The mapping being read, if it is a read-only one of the executable.
    let mut current: Option<(usize, usize)> = None;
    for line in smaps.lines() {
        // A mapping's first line: `start-end perms offset dev inode path`; then `Key: value`.
        let mut fields = line.split_ascii_whitespace();
        let Some(first) = fields.next() else {
            continue;
        };
        if let Some((a, b)) = first.split_once('-')
            && let (Ok(start), Ok(end)) =
                (usize::from_str_radix(a, 16), usize::from_str_radix(b, 16))
        {
            let perms = fields.next();
            let path = fields.nth(3).map(std::path::Path::new);
            current = (matches!(perms, Some("r-xp" | "r--p")) && path == Some(exe))
                .then_some((start, end));
            continue;
        }
        if first == "Anonymous:"
            && let Some(range) = current.take()
            && fields.next() == Some("0")
        {
            found.push(range);
        }
    }
    found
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
        let mapped = MappedOnUse::start().unwrap();
        let advised = mapped.unmap().unwrap();
        assert!(advised > 0, "the test binary's code mapping was not found");
        // The unmapped code comes back from the file as it runs: the probe works again.
        let after = ResourceProbe::new().unwrap().sample().unwrap();
        assert!(after.cpu_total_us() >= before.cpu_total_us());
        assert_eq!(mapped.unmap().unwrap(), advised, "the same mappings again");
        // Found again, they are the same ones: what ran since wrote to none of them.
        assert_eq!(MappedOnUse::start().unwrap().ranges, mapped.ranges);
    }

    #[test]
    fn only_the_executables_clean_read_only_mappings_are_taken() {
        let smaps = "\
5600-5700 r--p 00000000 fe:00 42 /bin/robot
Rss:                  40 kB
Anonymous:             0 kB
5700-5900 r-xp 00100000 fe:00 42 /bin/robot
Anonymous:             0 kB
5900-5a00 r--p 00300000 fe:00 42 /bin/robot
Anonymous:             8 kB
5a00-5b00 rw-p 00400000 fe:00 42 /bin/robot
Anonymous:             4 kB
7f00-7f10 r-xp 00000000 fe:00 43 /lib/libc.so.6
Anonymous:             0 kB
7f10-7f20 r--p 00000000 00:00 0
Anonymous:             0 kB
";
        assert_eq!(
            clean_read_only_mappings(smaps, std::path::Path::new("/bin/robot")),
            vec![(0x5600, 0x5700), (0x5700, 0x5900)],
            "the relocated read-only data (with pages of its own), the writable data, another \
             file and anonymous memory are left alone"
        );
    }

    #[test]
    fn statm_parsing_takes_the_resident_field() {
        assert_eq!(parse_statm("1000 321 10 1 0 50 0\n").unwrap(), 321);
        assert!(parse_statm("1000").is_err());
    }
}

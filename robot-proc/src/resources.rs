//! The robot process's own resource use, read from `/proc/self`.
//!
//! A [`ResourceProbe`] keeps both procfs files open and re-reads them from offset 0 into a
//! reused buffer, so one sample is two `pread` calls and a parse, no allocation.

use std::fs::File;
use std::os::unix::fs::FileExt;

use thiserror::Error;

const STAT: &str = "/proc/self/stat";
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
    stat: File,
    statm: File,
    clock_ticks_per_s: u64,
    page_size: u64,
    buf: Vec<u8>,
}

impl ResourceProbe {
    /// Opens `/proc/self/stat` and `/proc/self/statm` and queries the clock tick and page size.
    pub fn new() -> Result<Self, ResourceError> {
        let open = |path: &'static str| {
            File::open(path).map_err(|source| ResourceError::Io { path, source })
        };
        Ok(Self {
            stat: open(STAT)?,
            statm: open(STATM)?,
            clock_ticks_per_s: sysconf("_SC_CLK_TCK", libc::_SC_CLK_TCK)?,
            page_size: sysconf("_SC_PAGESIZE", libc::_SC_PAGESIZE)?,
            buf: vec![0; 1024],
        })
    }

    /// Takes one sample.
    pub fn sample(&mut self) -> Result<ProcessResources, ResourceError> {
        let text = read_whole(&self.stat, STAT, &mut self.buf)?;
        let (utime, stime) = parse_stat(text)?;
        let to_us = |ticks: u64| ticks.saturating_mul(1_000_000) / self.clock_ticks_per_s;
        let (cpu_user_us, cpu_system_us) = (to_us(utime), to_us(stime));
        let text = read_whole(&self.statm, STATM, &mut self.buf)?;
        let resident_pages = parse_statm(text)?;
        Ok(ProcessResources {
            cpu_user_us,
            cpu_system_us,
            rss_bytes: resident_pages.saturating_mul(self.page_size),
        })
    }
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

/// `utime` and `stime` (fields 14 and 15, clock ticks). The command name (field 2) is in
/// parentheses and may contain spaces, so fields are counted after its closing parenthesis.
fn parse_stat(text: &str) -> Result<(u64, u64), ResourceError> {
    let after_comm = text
        .rfind(')')
        .map(|i| &text[i + 1..])
        .ok_or(ResourceError::Parse {
            path: STAT,
            field: "comm",
            reason: "no closing parenthesis".into(),
        })?;
    // Field 3 (state) is the first after the command name.
    let mut fields = after_comm.split_ascii_whitespace().skip(14 - 3);
    let mut next = |field: &'static str| -> Result<u64, ResourceError> {
        let raw = fields.next().ok_or(ResourceError::Parse {
            path: STAT,
            field,
            reason: "missing".into(),
        })?;
        raw.parse().map_err(|e| ResourceError::Parse {
            path: STAT,
            field,
            reason: format!("{raw:?}: {e}"),
        })
    };
    Ok((next("utime")?, next("stime")?))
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
        // Burn CPU deterministically until the clock-tick counter (10 ms granularity) moves.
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
    fn stat_parsing_handles_spaces_in_the_command_name() {
        let line = "4242 (my robot) S 1 2 3 4 5 6 7 8 9 10 250 37 0 0 20 0 1 0 100 0 0";
        assert_eq!(parse_stat(line).unwrap(), (250, 37));
        assert!(matches!(
            parse_stat("4242 my robot S"),
            Err(ResourceError::Parse { field: "comm", .. })
        ));
        assert!(matches!(
            parse_stat("1 (x) S 1 2"),
            Err(ResourceError::Parse { field: "utime", .. })
        ));
        assert_eq!(parse_statm("1000 321 10 1 0 50 0\n").unwrap(), 321);
        assert!(parse_statm("1000").is_err());
    }
}

//! `bench-cpus`: how much of each CPU a realtime loop actually gets on this machine.
//!
//! One thread per CPU, pinned to it, reads the monotonic clock in a tight loop for the whole
//! measurement; wherever two consecutive reads lie further apart than the loop itself takes,
//! the CPU was doing something else: an interrupt, another task of this machine (counted
//! apart: the thread's involuntary context switches) or, in a virtual machine, nothing at all
//! because the host did not run the virtual CPU. A realtime tick of period `dt` can only be
//! met if no such gap is longer than the slack the tick leaves, so the gaps over a few
//! milliseconds bound the deadline misses of `run --clock realtime` from below. Run it alone:
//! every other runnable task shows up as gaps too.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

/// Gaps at least this long are counted; shorter ones are the loop and the cache.
pub const MIN_GAP: Duration = Duration::from_micros(20);

/// The gap lengths the table counts, milliseconds.
pub const BANDS_MS: [f64; 4] = [0.1, 0.5, 2.0, 5.0];

/// What one CPU gave its pinned thread.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CpuGaps {
    /// The CPU's number.
    pub cpu: usize,
    /// Wall time the thread spun, seconds.
    pub seconds: f64,
    /// Gaps of at least each of [`BANDS_MS`].
    pub at_least: Vec<u64>,
    /// The longest gap, milliseconds.
    pub max_ms: f64,
    /// Time lost in gaps of [`MIN_GAP`] or more, as a fraction of `seconds`.
    pub lost_fraction: f64,
    /// Time lost in gaps of 2 ms or more, as a fraction of `seconds`.
    pub lost_fraction_over_2ms: f64,
    /// Times this machine's scheduler took the CPU from the thread (`ru_nivcsw`): gaps not
    /// explained by these were interrupts or the host.
    pub involuntary_switches: u64,
}

/// The whole measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CpusBench {
    /// `/proc/loadavg` before and after.
    pub load_before: String,
    /// See `load_before`.
    pub load_after: String,
    /// Steal time the kernel accounted over the measurement, seconds (all CPUs; `None` if
    /// `/proc/stat` could not be read). A host that preempts virtual CPUs without reporting
    /// it shows gaps here and no steal.
    pub steal_s: Option<f64>,
    /// One entry per CPU this process may run on.
    pub cpus: Vec<CpuGaps>,
}

/// Counts the gaps of one spin: `gaps` holds every gap of [`MIN_GAP`] or more, nanoseconds.
pub fn summarise(cpu: usize, spun: Duration, gaps: &[u64], involuntary_switches: u64) -> CpuGaps {
    let seconds = spun.as_secs_f64();
    let ms = |ns: u64| ns as f64 / 1e6;
    let lost: u64 = gaps.iter().sum();
    let lost_long: u64 = gaps.iter().filter(|&&g| ms(g) >= 2.0).sum();
    let fraction = |ns: u64| {
        if seconds > 0.0 {
            ns as f64 / 1e9 / seconds
        } else {
            0.0
        }
    };
    CpuGaps {
        cpu,
        seconds,
        at_least: BANDS_MS
            .iter()
            .map(|&band| gaps.iter().filter(|&&g| ms(g) >= band).count() as u64)
            .collect(),
        max_ms: gaps.iter().copied().max().map_or(0.0, ms),
        lost_fraction: fraction(lost),
        lost_fraction_over_2ms: fraction(lost_long),
        involuntary_switches,
    }
}

/// Spins one thread per CPU for `length` and counts what each CPU did not give it.
pub fn bench(length: Duration) -> std::io::Result<CpusBench> {
    let cpus = allowed_cpus()?;
    let load_before = benchkit::load_average();
    let steal_before = steal_ticks();
    let threads: Vec<_> = cpus
        .iter()
        .map(|&cpu| std::thread::spawn(move || spin_on(cpu, length)))
        .collect();
    let mut results = Vec::with_capacity(threads.len());
    for t in threads {
        let r = t
            .join()
            .map_err(|_| std::io::Error::other("a spinning thread panicked"))??;
        results.push(r);
    }
    let steal_s = match (steal_before, steal_ticks()) {
        (Some(a), Some(b)) => Some(b.saturating_sub(a) as f64 / clock_ticks_per_s()),
        _ => None,
    };
    Ok(CpusBench {
        load_before,
        load_after: benchkit::load_average(),
        steal_s,
        cpus: results,
    })
}

/// The table `bench-cpus` prints.
pub fn table(bench: &CpusBench) -> String {
    let mut out = String::from(
        "| CPU | seconds | gaps ≥ 0.1 ms | ≥ 0.5 ms | ≥ 2 ms | ≥ 5 ms | longest ms | time lost | in gaps ≥ 2 ms | involuntary switches |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for c in &bench.cpus {
        let n = |i: usize| c.at_least.get(i).copied().unwrap_or(0);
        out.push_str(&format!(
            "| {} | {:.1} | {} | {} | {} | {} | {:.2} | {:.3} % | {:.3} % | {} |\n",
            c.cpu,
            c.seconds,
            n(0),
            n(1),
            n(2),
            n(3),
            c.max_ms,
            100.0 * c.lost_fraction,
            100.0 * c.lost_fraction_over_2ms,
            c.involuntary_switches
        ));
    }
    let steal = bench
        .steal_s
        .map_or_else(|| "unknown".to_string(), |s| format!("{s:.3} s"));
    out.push_str(&format!(
        "\nsteal time accounted meanwhile: {steal}; load before {}, after {}\n",
        bench.load_before, bench.load_after
    ));
    out
}

fn spin_on(cpu: usize, length: Duration) -> std::io::Result<CpuGaps> {
    pin_to(cpu)?;
    let switches = involuntary_switches()?;
    let mut gaps = Vec::new();
    let start = Instant::now();
    let mut last = start;
    let min_gap = MIN_GAP.as_nanos() as u64;
    loop {
        let now = Instant::now();
        let gap = (now - last).as_nanos() as u64;
        if gap >= min_gap {
            gaps.push(gap);
        }
        last = now;
        if now - start >= length {
            break;
        }
    }
    let switched = involuntary_switches()?.saturating_sub(switches);
    Ok(summarise(cpu, last - start, &gaps, switched))
}

fn allowed_cpus() -> std::io::Result<Vec<usize>> {
    // SAFETY: a zeroed cpu_set_t is an empty set; sched_getaffinity fills it for this thread.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: `set` is a valid cpu_set_t of the size passed.
    if unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) } != 0
    {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: CPU_ISSET reads the set filled above, for indices below CPU_SETSIZE.
    Ok((0..libc::CPU_SETSIZE as usize)
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &set) })
        .collect())
}

fn pin_to(cpu: usize) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t is an empty set; CPU_SET adds one index below CPU_SETSIZE
    // (it came from `allowed_cpus`).
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    unsafe { libc::CPU_SET(cpu, &mut set) };
    // SAFETY: `set` is a valid cpu_set_t of the size passed; pid 0 is the calling thread.
    if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

fn involuntary_switches() -> std::io::Result<u64> {
    // SAFETY: a zeroed rusage is valid output space for getrusage.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: RUSAGE_THREAD with a valid rusage pointer.
    if unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut usage) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(u64::try_from(usage.ru_nivcsw).unwrap_or(0))
}

/// The `steal` column of `/proc/stat`'s `cpu` line, clock ticks.
fn steal_ticks() -> Option<u64> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    parse_steal(&stat)
}

fn parse_steal(stat: &str) -> Option<u64> {
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    // user nice system idle iowait irq softirq steal
    line.split_ascii_whitespace().nth(8)?.parse().ok()
}

fn clock_ticks_per_s() -> f64 {
    // SAFETY: sysconf has no preconditions.
    match unsafe { libc::sysconf(libc::_SC_CLK_TCK) } {
        t if t > 0 => t as f64,
        _ => 100.0,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn gaps_are_counted_by_band_and_by_time_lost() {
        let ms = |x: f64| (x * 1e6) as u64;
        let gaps = [ms(0.05), ms(0.2), ms(0.6), ms(3.0), ms(16.0)];
        let c = summarise(1, Duration::from_secs(2), &gaps, 4);
        assert_eq!(c.at_least, vec![4, 3, 2, 1]);
        assert!((c.max_ms - 16.0).abs() < 1e-9);
        let lost = 0.05 + 0.2 + 0.6 + 3.0 + 16.0;
        assert!((c.lost_fraction - lost / 2000.0).abs() < 1e-9);
        assert!((c.lost_fraction_over_2ms - 19.0 / 2000.0).abs() < 1e-9);
        assert_eq!(c.involuntary_switches, 4);
        let none = summarise(0, Duration::ZERO, &[], 0);
        assert_eq!(none.at_least, vec![0; 4]);
        assert_eq!((none.max_ms, none.lost_fraction), (0.0, 0.0));
    }

    #[test]
    fn steal_is_the_eighth_number_of_the_cpu_line() {
        let stat = "cpu  2932796 1925500 379374 1375652 14302 0 4006 15082 0 0\ncpu0 1 2 3 4 5 6 7 8 9 10\n";
        assert_eq!(parse_steal(stat), Some(15082));
        assert_eq!(parse_steal("intr 1 2 3\n"), None);
    }

    #[test]
    fn every_allowed_cpu_is_measured() {
        let bench = bench(Duration::from_millis(50)).unwrap();
        assert_eq!(bench.cpus.len(), allowed_cpus().unwrap().len());
        for c in &bench.cpus {
            assert!(c.seconds >= 0.05, "{c:?}");
            assert!((0.0..=1.0).contains(&c.lost_fraction), "{c:?}");
        }
        assert!(table(&bench).lines().count() >= 2 + bench.cpus.len());
    }
}

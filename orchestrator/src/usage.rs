//! What the run's processes cost, read from `/proc` by the orchestrator: CPU time (to the
//! nanosecond, from `schedstat`) and memory (RSS and PSS, from `smaps_rollup`).
//!
//! Read from outside, so that the figures cover the tick loop alone (a snapshot before the
//! first frame and one after the last tick) and cost the robots nothing. A robot's own report
//! only samples `/proc/self` every few ticks, at clock-tick (10 ms) resolution: too coarse for
//! the ~10 µs a robot spends per tick.

use std::path::Path;

use crate::swarm::{Role, Swarm};

/// CPU time of every thread of process `pid`, nanoseconds (`/proc/<pid>/task/*/schedstat`,
/// first field); `None` if the process is gone.
pub fn cpu_ns(pid: u32) -> Option<u64> {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).ok()?;
    let mut total = 0u64;
    let mut any = false;
    for task in tasks.flatten() {
        if let Some(ns) = schedstat_ns(&task.path().join("schedstat")) {
            total = total.saturating_add(ns);
            any = true;
        }
    }
    any.then_some(total)
}

/// CPU time of the calling thread, nanoseconds.
pub fn thread_cpu_ns() -> Option<u64> {
    schedstat_ns(Path::new("/proc/thread-self/schedstat"))
}

fn schedstat_ns(path: &Path) -> Option<u64> {
    std::fs::read_to_string(path)
        .ok()?
        .split_ascii_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Resident and proportional set size of one process, KiB.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Memory {
    /// Resident set size: every page mapped and present, shared ones in full.
    pub rss_kib: u64,
    /// Proportional set size: shared pages divided among the processes that map them.
    pub pss_kib: u64,
}

/// RSS and PSS of process `pid` (`/proc/<pid>/smaps_rollup`); `None` if the process is gone
/// or the file unreadable.
pub fn memory(pid: u32) -> Option<Memory> {
    parse_rollup(&std::fs::read_to_string(format!("/proc/{pid}/smaps_rollup")).ok()?)
}

fn parse_rollup(text: &str) -> Option<Memory> {
    let field = |name: &str| {
        text.lines().find_map(|l| {
            let rest = l.strip_prefix(name)?.strip_prefix(':')?;
            rest.split_ascii_whitespace().next()?.parse::<u64>().ok()
        })
    };
    Some(Memory {
        rss_kib: field("Rss")?,
        pss_kib: field("Pss")?,
    })
}

/// CPU time of the run's processes at one instant: the orchestrator's own thread and every
/// child still running, by role.
#[derive(Debug)]
pub(crate) struct CpuSnapshot {
    orchestrator_ns: Option<u64>,
    /// Role (a hosting process: its first robot), pid, robots hosted, CPU time.
    children: Vec<(Role, u32, u32, u64)>,
}

impl CpuSnapshot {
    /// Reads every running child of `swarm` and the calling thread.
    pub(crate) fn take(swarm: &Swarm) -> Self {
        Self {
            orchestrator_ns: thread_cpu_ns(),
            children: swarm
                .members()
                .iter()
                .filter(|m| m.exit().is_none())
                .filter_map(|m| Some((m.role, m.pid, m.robots, cpu_ns(m.pid)?)))
                .collect(),
        }
    }

    /// The CPU time spent since this snapshot, over `ticks` ticks. A process counts only if
    /// it ran at both instants (a robot killed or a process restarted in between does not).
    pub(crate) fn until_now(&self, swarm: &Swarm, ticks: u32) -> TickLoopCpu {
        let now = Self::take(swarm);
        let mut cpu = TickLoopCpu {
            ticks,
            orchestrator_ns: now
                .orchestrator_ns
                .zip(self.orchestrator_ns)
                .map(|(b, a)| b.saturating_sub(a)),
            ..TickLoopCpu::default()
        };
        for &(role, pid, hosted, before) in &self.children {
            let Some(&(_, _, _, after)) = now
                .children
                .iter()
                .find(|(r, p, _, _)| *r == role && *p == pid)
            else {
                continue;
            };
            let spent = after.saturating_sub(before);
            match role {
                Role::Robot(_) => {
                    cpu.robots_ns += spent;
                    cpu.robots += hosted;
                }
                Role::Analyzer => cpu.analyzer_ns = Some(spent),
                Role::Planner => cpu.planner_ns = Some(spent),
                Role::Orchestrator | Role::Recorder => {}
            }
        }
        cpu
    }
}

/// CPU time over the tick loop, nanoseconds, by role.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct TickLoopCpu {
    /// Ticks the loop ran.
    pub ticks: u32,
    /// Robots counted (those whose process ran from the first frame to the last tick).
    pub robots: u32,
    /// All of those robots together.
    pub robots_ns: u64,
    /// The orchestrator's tick thread.
    pub orchestrator_ns: Option<u64>,
    pub analyzer_ns: Option<u64>,
    pub planner_ns: Option<u64>,
}

/// Memory of every robot process still running.
pub(crate) fn robot_memory(swarm: &Swarm) -> Vec<Memory> {
    swarm
        .members()
        .iter()
        .filter(|m| m.exit().is_none() && matches!(m.role, Role::Robot(_)))
        .filter_map(|m| memory(m.pid))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rollup_fields_are_read_by_name() {
        let text = "55d0-7ffe ---p 00000000 00:00 0   [rollup]\nRss:   1760 kB\nPss:   198 kB\n\
                    Pss_Dirty:  112 kB\nPss_Anon: 112 kB\n";
        assert_eq!(
            parse_rollup(text),
            Some(Memory {
                rss_kib: 1760,
                pss_kib: 198
            })
        );
        assert_eq!(parse_rollup("Rss: 10 kB\n"), None);
    }

    #[test]
    fn this_process_has_cpu_time_and_memory() {
        let me = std::process::id();
        // Work until the scheduler has charged some time: the figure must grow.
        let before = cpu_ns(me).unwrap();
        let mut acc = 0u64;
        let mut after = before;
        while after == before {
            for i in 0..100_000u64 {
                acc = acc.wrapping_mul(6364136223846793005).wrapping_add(i);
            }
            std::hint::black_box(acc);
            after = cpu_ns(me).unwrap();
        }
        assert!(after > before);
        assert!(thread_cpu_ns().is_some());
        let m = memory(me).unwrap();
        assert!(
            m.rss_kib > 0 && m.pss_kib > 0 && m.pss_kib <= m.rss_kib,
            "{m:?}"
        );
        assert_eq!(cpu_ns(u32::MAX), None);
    }
}

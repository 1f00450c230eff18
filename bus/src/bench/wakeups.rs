//! The lockstep's wake-up protocol alone: what a swarm tick costs this machine before any
//! robot does any work.
//!
//! A leader wakes `members` sleepers with one `FUTEX_WAKE` per tick on a shared word (as the
//! frame's doorbell wakes the robots); each member writes one byte to each of `pages` pages of
//! its own memory (a robot's tick touches about a hundred), counts itself in and sleeps again;
//! the last one in wakes the leader (as the report bell's quorum wakes the orchestrator).
//! Members run under `SCHED_BATCH`, as the lockstep's robots do. They are either processes
//! (forked, each its own address space, like robot processes) or threads of one process (one
//! address space): side by side, the two give what switching address spaces costs here, and
//! the processes' figure is the floor that `bench-scale`'s robot CPU per tick stands on.

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::futex::{self, Sharing};

/// Ticks before the measured ones: members fault their pages in and settle.
pub const WARM_UP_TICKS: u32 = 50;
/// A tick that has not closed after this long means a member is gone: the measurement fails.
const TICK_BOUND: Duration = Duration::from_secs(10);
const PAGE: usize = 4096;

/// One configuration to measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WakeupCase {
    /// Sleepers woken every tick.
    pub members: usize,
    /// Processes (true) or threads of this process (false).
    pub processes: bool,
    /// Pages of its own memory each member writes to every tick.
    pub pages: usize,
    /// Measured ticks (after [`WARM_UP_TICKS`]).
    pub ticks: u32,
}

/// What one configuration gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WakeupResult {
    /// The configuration.
    pub case: WakeupCase,
    /// Measured ticks per second of wall time.
    pub ticks_per_s: f64,
    /// Tick (wake-up of all to the last answer) p50, milliseconds.
    pub tick_p50_ms: f64,
    /// Tick p99, milliseconds.
    pub tick_p99_ms: f64,
    /// CPU time of a member per tick (user and system, `RUSAGE_THREAD` over the measured
    /// ticks), mean over the members, microseconds.
    pub member_cpu_us_per_tick: f64,
    /// CPU time of the leader per tick, microseconds.
    pub leader_cpu_us_per_tick: f64,
}

/// The words all members share, each on its own cache line, then two CPU-time slots per
/// member. Lives in a `MAP_SHARED` mapping, so forked members share it too.
#[repr(C)]
struct Words {
    frame: AtomicU32,
    _pad0: [u8; 60],
    answered: AtomicU32,
    _pad1: [u8; 60],
    stop: AtomicU32,
    /// The frame from which members record their CPU time (the first measured one).
    measured_from: AtomicU32,
    _pad2: [u8; 56],
}

/// An anonymous mapping, unmapped on drop.
struct Mapping {
    at: *mut u8,
    len: usize,
}

impl Mapping {
    fn new(len: usize, shared: bool) -> std::io::Result<Self> {
        let flags = libc::MAP_ANONYMOUS
            | if shared {
                libc::MAP_SHARED
            } else {
                libc::MAP_PRIVATE
            };
        // SAFETY: a fresh anonymous mapping of `len.max(1)` bytes; nothing else refers to it.
        let at = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len.max(1),
                libc::PROT_READ | libc::PROT_WRITE,
                flags,
                -1,
                0,
            )
        };
        if at == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Self {
            at: at.cast(),
            len: len.max(1),
        })
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `new`, unmapped once.
        unsafe { libc::munmap(self.at.cast(), self.len) };
    }
}

/// The shared words and the members' CPU slots, in one shared mapping.
struct Board {
    map: Mapping,
    members: usize,
}

// SAFETY: everything members touch in the board is atomic.
unsafe impl Sync for Board {}
unsafe impl Send for Board {}

impl Board {
    fn new(members: usize) -> std::io::Result<Self> {
        let len = size_of::<Words>() + 2 * members * size_of::<AtomicU64>();
        Ok(Self {
            map: Mapping::new(len, true)?,
            members,
        })
    }

    fn words(&self) -> &Words {
        // SAFETY: the mapping starts page-aligned, is at least a `Words` long, zero-filled
        // (a valid state of atomics) and outlives `&self`.
        unsafe { &*self.map.at.cast::<Words>() }
    }

    /// Member `i`'s CPU time at the first measured tick (`end` false) or at the stop.
    fn cpu_slot(&self, i: usize, end: bool) -> &AtomicU64 {
        let k = 2 * i.min(self.members.saturating_sub(1)) + usize::from(end);
        // SAFETY: slot `k` lies within the mapping (2 per member after `Words`), 8-aligned,
        // zero-filled, and lives as long as `&self`.
        unsafe {
            &*self
                .map
                .at
                .add(size_of::<Words>())
                .cast::<AtomicU64>()
                .add(k)
        }
    }
}

/// This thread's CPU time (user + system), nanoseconds; a raw system call, so a forked child
/// of a threaded process may use it.
fn thread_cpu_ns() -> u64 {
    // SAFETY: a zeroed rusage is valid output space; RUSAGE_THREAD with a valid pointer.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: see above.
    unsafe { libc::syscall(libc::SYS_getrusage, libc::RUSAGE_THREAD, &mut usage) };
    let ns = |t: libc::timeval| t.tv_sec as u64 * 1_000_000_000 + t.tv_usec as u64 * 1000;
    ns(usage.ru_utime) + ns(usage.ru_stime)
}

/// A member's life: sleep on the frame word, touch its pages, count itself in, until stopped.
/// Only atomics and raw system calls: it also runs in a child forked from a threaded process.
fn member(board: &Board, i: usize, pages: *mut u8, n_pages: usize) {
    // SAFETY: sched_setscheduler on the calling thread with a valid param; failure leaves
    // the normal policy, which only makes the figure less like the lockstep's.
    unsafe {
        let param = libc::sched_param { sched_priority: 0 };
        libc::sched_setscheduler(0, libc::SCHED_BATCH, &param);
    }
    let w = board.words();
    let mut seen = 0u32;
    loop {
        let frame = w.frame.load(Ordering::SeqCst);
        if frame == seen {
            futex::wait(&w.frame, seen, Duration::from_secs(1));
            continue;
        }
        seen = frame;
        if w.stop.load(Ordering::SeqCst) != 0 {
            board
                .cpu_slot(i, true)
                .store(thread_cpu_ns(), Ordering::SeqCst);
            return;
        }
        if frame == w.measured_from.load(Ordering::SeqCst) {
            board
                .cpu_slot(i, false)
                .store(thread_cpu_ns(), Ordering::SeqCst);
        }
        for p in 0..n_pages {
            // SAFETY: page `p` of this member's own `n_pages` pages.
            unsafe {
                let byte = pages.add(p * PAGE);
                byte.write_volatile(byte.read_volatile().wrapping_add(1));
            }
        }
        if w.answered.fetch_add(1, Ordering::SeqCst) + 1 == board.members as u32 {
            futex::wake(&w.answered, Sharing::Processes);
        }
    }
}

/// Forked members: killed and reaped on drop, whatever happened.
struct Children(Vec<libc::pid_t>);

impl Drop for Children {
    fn drop(&mut self) {
        for &pid in &self.0 {
            // SAFETY: our own children, not yet reaped (reaping empties the list).
            unsafe {
                libc::kill(pid, libc::SIGKILL);
                libc::waitpid(pid, std::ptr::null_mut(), 0);
            }
        }
    }
}

impl Children {
    /// Waits for every child to end; true if all exited with status 0.
    fn reap(&mut self) -> bool {
        let mut clean = true;
        for pid in self.0.drain(..) {
            let mut status = 0;
            // SAFETY: waiting for our own child with a valid status pointer.
            let r = unsafe { libc::waitpid(pid, &mut status, 0) };
            clean &= r == pid && libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
        }
        clean
    }
}

/// Runs one configuration.
pub fn measure(case: WakeupCase) -> std::io::Result<WakeupResult> {
    if case.members == 0 || case.ticks == 0 {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "members and ticks must be at least 1",
        ));
    }
    let board = Board::new(case.members)?;
    let w = board.words();
    w.measured_from.store(WARM_UP_TICKS + 1, Ordering::SeqCst);
    // Processes: one range, private, which every child writes to its own copy of. Threads:
    // a range per member.
    let per_member = case.pages * PAGE;
    let pages = Mapping::new(
        if case.processes {
            per_member
        } else {
            per_member * case.members
        },
        false,
    )?;
    std::thread::scope(|scope| {
        let mut children = Children(Vec::new());
        let mut threads = Vec::new();
        for i in 0..case.members {
            if case.processes {
                // SAFETY: the child runs `member` (atomics and raw system calls only) and
                // leaves with `_exit`, never returning into the parent's code.
                match unsafe { libc::fork() } {
                    -1 => return Err(std::io::Error::last_os_error()),
                    0 => {
                        member(&board, i, pages.at, case.pages);
                        // SAFETY: ends the child without running the parent's destructors.
                        unsafe { libc::_exit(0) }
                    }
                    pid => children.0.push(pid),
                }
            } else {
                // SAFETY: thread `i`'s own range within `pages`, which outlives the scope.
                let mine = unsafe { pages.at.add(i * per_member) } as usize;
                let board = &board;
                threads.push(scope.spawn(move || member(board, i, mine as *mut u8, case.pages)));
            }
        }
        let led = lead(&board, case);
        // Everyone stops, also after a failure (the scope waits for the threads).
        w.stop.store(1, Ordering::SeqCst);
        w.frame.fetch_add(1, Ordering::SeqCst);
        futex::wake(&w.frame, Sharing::Processes);
        let joined = threads.into_iter().all(|t| t.join().is_ok());
        let reaped = children.reap();
        let (wall_s, mut ticks_ns, leader_ns) = led?;
        if !(joined && reaped) {
            return Err(std::io::Error::other("a member did not end cleanly"));
        }
        let member_ns = (0..case.members)
            .map(|i| {
                let from = board.cpu_slot(i, false).load(Ordering::SeqCst);
                board
                    .cpu_slot(i, true)
                    .load(Ordering::SeqCst)
                    .saturating_sub(from)
            })
            .sum();
        Ok(summarise(case, wall_s, &mut ticks_ns, leader_ns, member_ns))
    })
}

/// The leader's ticks: wall time of the measured ticks, each tick's length, and the leader's
/// CPU time over them.
fn lead(board: &Board, case: WakeupCase) -> std::io::Result<(f64, Vec<u64>, u64)> {
    let w = board.words();
    let members = case.members as u32;
    let mut ticks_ns = Vec::with_capacity(case.ticks as usize);
    let mut leader_from = 0;
    let mut started = Instant::now();
    for tick in 1..=WARM_UP_TICKS + case.ticks {
        if tick == WARM_UP_TICKS + 1 {
            leader_from = thread_cpu_ns();
            started = Instant::now();
        }
        let t0 = Instant::now();
        w.answered.store(0, Ordering::SeqCst);
        w.frame.fetch_add(1, Ordering::SeqCst);
        futex::wake(&w.frame, Sharing::Processes);
        loop {
            let answered = w.answered.load(Ordering::SeqCst);
            if answered >= members {
                break;
            }
            if t0.elapsed() > TICK_BOUND {
                return Err(std::io::Error::other(format!(
                    "tick {tick}: {answered} of {members} members answered within {TICK_BOUND:?}"
                )));
            }
            futex::wait(&w.answered, answered, Duration::from_millis(100));
        }
        if tick > WARM_UP_TICKS {
            ticks_ns.push(t0.elapsed().as_nanos() as u64);
        }
    }
    Ok((
        started.elapsed().as_secs_f64(),
        ticks_ns,
        thread_cpu_ns().saturating_sub(leader_from),
    ))
}

/// The result of one configuration from what was timed.
fn summarise(
    case: WakeupCase,
    wall_s: f64,
    ticks_ns: &mut [u64],
    leader_ns: u64,
    member_ns: u64,
) -> WakeupResult {
    ticks_ns.sort_unstable();
    let pct = |q: f64| {
        if ticks_ns.is_empty() {
            0.0
        } else {
            let k = ((ticks_ns.len() - 1) as f64 * q).round() as usize;
            ticks_ns[k] as f64 / 1e6
        }
    };
    let per_tick_us = |ns: u64| ns as f64 / 1e3 / f64::from(case.ticks.max(1));
    WakeupResult {
        case,
        ticks_per_s: if wall_s > 0.0 {
            f64::from(case.ticks) / wall_s
        } else {
            0.0
        },
        tick_p50_ms: pct(0.5),
        tick_p99_ms: pct(0.99),
        member_cpu_us_per_tick: per_tick_us(member_ns) / case.members.max(1) as f64,
        leader_cpu_us_per_tick: per_tick_us(leader_ns),
    }
}

/// The table `bench-wakeups` prints: each configuration, processes beside threads.
pub fn table(results: &[WakeupResult]) -> String {
    let mut out = String::from(
        "| members | as | pages each | ticks/s | tick p50 ms | tick p99 ms | member CPU µs/tick | leader CPU µs/tick |\n|---|---|---|---|---|---|---|---|\n",
    );
    for r in results {
        out.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.3} | {:.3} | {:.2} | {:.0} |\n",
            r.case.members,
            if r.case.processes {
                "processes"
            } else {
                "threads"
            },
            r.case.pages,
            r.ticks_per_s,
            r.tick_p50_ms,
            r.tick_p99_ms,
            r.member_cpu_us_per_tick,
            r.leader_cpu_us_per_tick
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn percentiles_and_per_tick_figures_come_from_what_was_timed() {
        let case = WakeupCase {
            members: 4,
            processes: true,
            pages: 1,
            ticks: 4,
        };
        let mut ticks = vec![4_000_000, 1_000_000, 3_000_000, 2_000_000];
        let r = summarise(case, 0.5, &mut ticks, 40_000, 160_000);
        assert_eq!(r.ticks_per_s, 8.0);
        assert_eq!((r.tick_p50_ms, r.tick_p99_ms), (3.0, 4.0));
        assert_eq!(r.leader_cpu_us_per_tick, 10.0);
        assert_eq!(r.member_cpu_us_per_tick, 10.0);
    }

    /// `measure` fails unless every member process exited cleanly (it reaps them all).
    #[test]
    fn members_as_processes_and_as_threads_answer_every_tick_and_leave() {
        for processes in [true, false] {
            let case = WakeupCase {
                members: 6,
                processes,
                pages: 3,
                ticks: 40,
            };
            let r = measure(case).unwrap();
            assert_eq!(r.case, case);
            assert!(r.ticks_per_s > 0.0, "{r:?}");
            assert!(
                r.tick_p50_ms > 0.0 && r.tick_p50_ms <= r.tick_p99_ms,
                "{r:?}"
            );
            // Every member slept and woke 40 times: it spent some CPU time doing so.
            assert!(r.member_cpu_us_per_tick > 0.0, "{r:?}");
            assert!(table(&[r]).lines().count() == 3);
        }
    }

    #[test]
    fn no_members_is_refused() {
        let case = WakeupCase {
            members: 0,
            processes: true,
            pages: 0,
            ticks: 1,
        };
        assert!(measure(case).is_err());
    }
}

//! Solvers: FIPS PSO (default), greedy, exact branch and bound, and the upper bound reported
//! with every solve.

pub mod bound;
pub mod copies;
pub mod exact;
pub mod fips;
pub mod greedy;
mod hybrid;
pub(crate) mod local;
pub(crate) mod lsap;
pub(crate) mod repair;
#[cfg(test)]
mod tests;

use crate::model::{Evaluator, Problem};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::time::{Duration, Instant};

/// Which solver to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Fully informed PSO with repair and local search (default).
    #[default]
    Fips,
    /// Budget-aware maximum marginal return.
    Greedy,
    /// Branch and bound; refuses instances whose search tree is too large.
    Exact,
}

impl fmt::Display for Algorithm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Fips => "fips",
            Self::Greedy => "greedy",
            Self::Exact => "exact",
        })
    }
}

/// Options of one solve. `Default` gives FIPS, seed 0, 1 s, 2000 iterations (the paper's run).
#[derive(Debug, Clone, PartialEq)]
pub struct SolveOptions {
    /// Solver to run.
    pub algorithm: Algorithm,
    /// Seed of the solver's ChaCha8 RNG: the same seed and iteration budget give the same answer
    /// as long as the time limit does not stop the run first.
    pub seed: u64,
    /// Wall-time limit of the search (the bound gets at most a fifth of it). `None` = no limit.
    pub time_limit: Option<Duration>,
    /// Maximum PSO iterations (exact: ignored; greedy: ignored).
    pub max_iterations: u64,
    /// Stop after this many PSO iterations without improvement. `None` = never.
    pub stall_iterations: Option<u64>,
    /// Particles (arranged on a torus for the von Neumann neighbourhood).
    pub swarm_size: usize,
    /// Polish with local search and iterated local search (off only for ablation).
    pub local_search: bool,
    /// Frank-Wolfe iterations of the upper bound (0 = only the closed-form bounds).
    pub bound_iterations: u32,
    /// Record the improvement trace in [`Solution::trace`].
    pub trace: bool,
    /// `time_limit` and the trace's times count this thread's CPU time instead of wall time
    /// (for benchmarks on a shared machine, where wall time depends on the other load).
    pub cpu_time: bool,
    /// What FIPS does on weapon–target problems whose robots come in copies (identical rows).
    /// Off here (the in-loop planner's problems have budgets, where it never applies);
    /// `planner-proc solve` defaults to [`CopySearch::Hybrid`].
    pub copies: CopySearch,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            algorithm: Algorithm::Fips,
            seed: 0,
            time_limit: Some(Duration::from_secs(1)),
            max_iterations: 2000,
            stall_iterations: None,
            swarm_size: 20,
            local_search: true,
            bound_iterations: 100,
            trace: false,
            cpu_time: false,
            copies: CopySearch::Off,
        }
    }
}

/// How FIPS treats a weapon–target problem with copies (robots of identical rows, the WTA
/// files with μ > 1 uses per weapon). Problems of any other form ignore it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CopySearch {
    /// FIPS on the robots; copies are not grouped.
    #[default]
    Off,
    /// The copy search ([`copies`]) alone.
    Alone,
    /// The copy search and FIPS on the robots one after the other ([`hybrid`]).
    Hybrid,
}

/// One improvement of the best objective during a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TracePoint {
    /// PSO iteration at which it was found (0 = initial swarm).
    pub iteration: u64,
    /// Time since the start of the solve.
    pub elapsed: Duration,
    /// Best objective so far.
    pub objective: f64,
}

/// The answer of one solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// Solver that produced it.
    pub algorithm: Algorithm,
    /// Goal index per robot (`None` = idle).
    pub assignment: Vec<Option<usize>>,
    /// Prevented damage `W`.
    pub objective: f64,
    /// `Σ w - W`.
    pub residual: f64,
    /// A proven upper bound on `W` over feasible assignments.
    pub upper_bound: f64,
    /// Total cost of the assignment.
    pub cost: f64,
    /// Eligibility, budget and capacities hold.
    pub feasible: bool,
    /// Proven optimal (exact search finished, or `W` reached the upper bound).
    pub proved_optimal: bool,
    /// PSO iterations, greedy picks, or branch-and-bound nodes.
    pub iterations: u64,
    /// Wall time of the whole solve, bound included.
    pub elapsed: Duration,
    /// Improvements of the best objective (empty unless [`SolveOptions::trace`]).
    pub trace: Vec<TracePoint>,
}

/// Why a solve could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// The exact search tree is too large.
    #[error(
        "instance too large for exact search: {size:.3e} assignments (limit {limit:.0e}); use fips"
    )]
    TooLargeForExact {
        /// Product over robots of (candidate goals + 1).
        size: f64,
        /// The refusal threshold.
        limit: f64,
    },
    /// The exact search hit the time limit before proving optimality.
    #[error(
        "exact search stopped by the time limit after {nodes} nodes without proving optimality"
    )]
    ExactTimeLimit {
        /// Nodes explored.
        nodes: u64,
    },
    /// Invalid options.
    #[error("invalid options: {0}")]
    Options(String),
}

/// A start the PSO should include (memorised solutions, Q-learning key bias).
#[derive(Debug, Clone, Default)]
pub struct WarmStart {
    /// Assignments to inject as particles (repaired before use).
    pub assignments: Vec<Vec<Option<usize>>>,
    /// Per robot, per goal, a preference in `[0, 1]` mixed into the random initial keys.
    pub key_bias: Option<Vec<Vec<f64>>>,
    /// Weight of `key_bias` in the initial keys (0 = none, 1 = only the bias).
    pub bias_weight: f64,
}

/// Solves `problem` with the options' algorithm. The upper bound is computed for every
/// algorithm.
pub fn solve(problem: &Problem, opts: &SolveOptions) -> Result<Solution, SolveError> {
    solve_warm(problem, opts, &WarmStart::default())
}

/// [`solve`] with a warm start (used by [`crate::memory::Memory`]; only FIPS uses it).
pub fn solve_warm(
    problem: &Problem,
    opts: &SolveOptions,
    warm: &WarmStart,
) -> Result<Solution, SolveError> {
    if opts.swarm_size < 2 {
        return Err(SolveError::Options("swarm_size must be at least 2".into()));
    }
    let start = Instant::now();
    let clock = if opts.cpu_time {
        Clock::cpu(start, opts.time_limit)
    } else {
        Clock::new(start, opts.time_limit)
    };
    let weapons = match opts.algorithm {
        Algorithm::Fips if opts.copies != CopySearch::Off => copies::weapons_if_applicable(problem),
        _ => None,
    };
    // With copies the convex relaxation of the copy search replaces the iterative bounds,
    // whose slot and concave relaxations are far weaker there.
    let bound_iterations = if weapons.is_some() {
        0
    } else {
        opts.bound_iterations
    };
    let ub = bound::upper_bound(problem, bound_iterations, clock.fraction(0.2));
    let mut run = match opts.algorithm {
        Algorithm::Greedy => {
            let (ev, picks) = greedy::best_greedy(problem);
            Run::finish_from(ev, picks)
        }
        Algorithm::Exact => exact::branch_and_bound(problem, &clock)?,
        Algorithm::Fips => match &weapons {
            Some(weapons) => match opts.copies {
                CopySearch::Hybrid => hybrid::run(problem, weapons, opts, warm, &clock, ub.value),
                _ => copies::run(problem, weapons, opts, warm, &clock, ub.value, true),
            },
            None => fips::run(problem, opts, warm, &clock, ub.value),
        },
    };
    let ub = run.upper_bound.map_or(ub.value, |b| b.min(ub.value));
    if run.trace.is_empty() || !opts.trace {
        run.trace.clear();
    }
    Ok(finish(problem, opts.algorithm, run, ub, start))
}

/// Raw result of a solver before the common bookkeeping.
#[derive(Debug)]
pub(crate) struct Run {
    pub assignment: Vec<Option<usize>>,
    pub iterations: u64,
    pub proved: bool,
    pub trace: Vec<TracePoint>,
    /// A bound on `W` the solver found itself (tighter than the common one), if any.
    pub upper_bound: Option<f64>,
}

impl Run {
    fn finish_from(ev: Evaluator<'_>, iterations: u64) -> Self {
        Self {
            assignment: ev.assignment(),
            iterations,
            proved: false,
            trace: Vec::new(),
            upper_bound: None,
        }
    }
}

fn finish(problem: &Problem, algorithm: Algorithm, run: Run, ub: f64, start: Instant) -> Solution {
    let objective = problem.objective(&run.assignment);
    let total = problem.total_weight();
    // The bound is computed with a relative slack; never report it below a found answer.
    let upper_bound = ub.max(objective);
    let proved = run.proved || objective >= upper_bound * (1.0 - 1e-12) - 1e-12;
    Solution {
        algorithm,
        cost: problem.assignment_cost(&run.assignment),
        feasible: problem.is_feasible(&run.assignment),
        assignment: run.assignment,
        objective,
        residual: (total - objective).max(0.0),
        upper_bound,
        proved_optimal: proved,
        iterations: run.iterations,
        elapsed: start.elapsed(),
        trace: run.trace,
    }
}

/// Deadline bookkeeping shared by the solvers: wall time, or this thread's CPU time.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Clock {
    pub start: Instant,
    pub deadline: Option<Instant>,
    /// CPU mode: the thread's CPU time at the start and the limit.
    cpu: Option<(Duration, Option<Duration>)>,
}

impl Clock {
    pub fn new(start: Instant, limit: Option<Duration>) -> Self {
        Self {
            start,
            deadline: limit.map(|l| start + l),
            cpu: None,
        }
    }
    /// A clock whose limit and elapsed time are this thread's CPU time.
    pub fn cpu(start: Instant, limit: Option<Duration>) -> Self {
        Self {
            start,
            deadline: None,
            cpu: Some((thread_cpu_time(), limit)),
        }
    }
    pub fn expired(&self) -> bool {
        match self.cpu {
            Some((_, limit)) => limit.is_some_and(|l| self.elapsed() >= l),
            None => self.deadline.is_some_and(|d| Instant::now() >= d),
        }
    }
    /// A wall deadline at `frac` of the remaining limit (CPU mode: of the remaining CPU time).
    pub fn fraction(&self, frac: f64) -> Option<Instant> {
        let now = Instant::now();
        let left = match self.cpu {
            Some((_, limit)) => limit.map(|l| l.saturating_sub(self.elapsed())),
            None => self.deadline.map(|d| d.saturating_duration_since(now)),
        };
        left.map(|l| now + l.mul_f64(frac))
    }
    /// The same clock with only `frac` of the remaining limit left.
    pub fn shortened(&self, frac: f64) -> Self {
        let mut c = *self;
        match &mut c.cpu {
            Some((_, limit)) => {
                let used = self.elapsed();
                *limit = limit.map(|l| used + l.saturating_sub(used).mul_f64(frac));
            }
            None => c.deadline = self.fraction(frac),
        }
        c
    }
    /// Time since the start: wall time, or in CPU mode this thread's CPU time.
    pub fn elapsed(&self) -> Duration {
        match self.cpu {
            Some((at, _)) => thread_cpu_time().saturating_sub(at),
            None => self.start.elapsed(),
        }
    }
}

/// CPU time of the calling thread: its own work, without the time the (shared) machine gave
/// to other processes. Zero if the clock cannot be read.
pub fn thread_cpu_time() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec we pass, which lives on this stack frame;
    // CLOCK_THREAD_CPUTIME_ID is supported by Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return Duration::ZERO;
    }
    Duration::new(
        ts.tv_sec.max(0) as u64,
        ts.tv_nsec.clamp(0, 999_999_999) as u32,
    )
}

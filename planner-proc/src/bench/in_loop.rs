//! The `in-loop` family: the solve the planner process makes in a lockstep run (FIPS with the
//! run's defaults: 12 iterations, stop after 6 without improvement, no time limit), on problems
//! of the default scenario's shape at 100, 1000 and 10 000 robots ([`generate::in_loop`]).
//! Prints milliseconds per solve, wall and this thread's CPU time; no target is asserted.

use super::{median, ms, with_cpu};
use crate::generate;
use crate::solver::{self, SolveOptions};
use serde::Serialize;
use std::fmt::Write as _;
use std::time::Instant;

/// PSO iterations per epoch: `orchestrator run --planner-iterations` by default.
const ITERATIONS: u64 = 12;

/// One size of the family.
#[derive(Debug, Clone, Serialize)]
pub struct InLoopRow {
    /// Robots of the problem (five goals).
    pub robots: usize,
    /// Solves measured (one problem and seed each).
    pub solves: usize,
    /// Wall time per solve, median and maximum, ms.
    pub wall_ms_p50: f64,
    /// See `wall_ms_p50`.
    pub wall_ms_max: f64,
    /// This thread's CPU time per solve, median and maximum, ms.
    pub cpu_ms_p50: f64,
    /// See `cpu_ms_p50`.
    pub cpu_ms_max: f64,
    /// PSO iterations run, median.
    pub iterations_p50: f64,
    /// Objective over the upper bound, median.
    pub w_over_bound_p50: f64,
}

/// Runs the family; `quick` measures fewer solves.
pub fn run(quick: bool, out: &mut String) -> anyhow::Result<Vec<InLoopRow>> {
    let _ = writeln!(
        out,
        "\nin-loop (the planner process's solve: {ITERATIONS} iterations, stall {}, no time limit; default scenario's shape, 5 goals)",
        ITERATIONS.div_ceil(2)
    );
    let _ = writeln!(
        out,
        "  {:>7} {:>6} {:>12} {:>12} {:>11} {:>11} {:>6} {:>8}",
        "robots",
        "solves",
        "wall ms p50",
        "wall ms max",
        "CPU ms p50",
        "CPU ms max",
        "iter",
        "W/UB"
    );
    let mut rows = Vec::new();
    for robots in [100usize, 1000, 10_000] {
        let solves = match (quick, robots) {
            (true, 10_000) => 2,
            (true, _) => 3,
            (false, 10_000) => 5,
            (false, _) => 10,
        };
        let (mut wall, mut cpu, mut iterations, mut ratio) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for k in 0..solves as u64 {
            let problem = generate::in_loop(robots, 7000 + k)?;
            let opts = SolveOptions {
                seed: 2013 + k,
                time_limit: None,
                max_iterations: ITERATIONS,
                stall_iterations: Some(ITERATIONS.div_ceil(2)),
                ..SolveOptions::default()
            };
            let start = Instant::now();
            let (solution, cpu_ms) = with_cpu(|| solver::solve(&problem, &opts));
            wall.push(ms(start.elapsed()));
            cpu.push(cpu_ms);
            let solution = solution?;
            iterations.push(solution.iterations as f64);
            ratio.push(solution.objective / solution.upper_bound.max(1e-300));
        }
        let max = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::max);
        let row = InLoopRow {
            robots,
            solves,
            wall_ms_max: max(&wall),
            wall_ms_p50: median(&mut wall),
            cpu_ms_max: max(&cpu),
            cpu_ms_p50: median(&mut cpu),
            iterations_p50: median(&mut iterations),
            w_over_bound_p50: median(&mut ratio),
        };
        let _ = writeln!(
            out,
            "  {:>7} {:>6} {:>12.1} {:>12.1} {:>11.1} {:>11.1} {:>6} {:>8.5}",
            row.robots,
            row.solves,
            row.wall_ms_p50,
            row.wall_ms_max,
            row.cpu_ms_p50,
            row.cpu_ms_max,
            row.iterations_p50,
            row.w_over_bound_p50
        );
        rows.push(row);
    }
    Ok(rows)
}

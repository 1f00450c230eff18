//! The weapon–target family with several uses per weapon (`bench --only wta-copies`): the public
//! files with μ = 2 and 3 against their best known surviving value, and seeded instances of
//! the same distribution at 150×300, 200×400 and 250×500 against the lowest value seen: these
//! runs, a longer run and earlier runs (their best known values are unknown: they are not the
//! authors' instances).
//! Time limits are this thread's CPU time (the machine is shared); the hybrid (the default of
//! `solve`), the copy search alone and FIPS on the robots side by side, each with seeds
//! 1..=`--seeds`; times to within 1 %, 0.5 % and 0.1 % come from the traces.

use super::{BenchConfig, ms};
use crate::generate::WtaInstance;
use crate::instance::{self, Format};
use crate::model::Problem;
use crate::solver::{self, CopySearch, Solution, SolveOptions};
use anyhow::Context;
use serde::Serialize;
use std::fmt::Write as _;
use std::time::Duration;

/// Best known surviving value of the public files with μ > 1 (`shared/bench/wta/README.md`).
const BEST_KNOWN: [(&str, f64); 4] = [
    ("50x100x2", 123.8384),
    ("50x100x3", 20.5899),
    ("100x200x2", 116.0572),
    ("100x200x3", 14.5791),
];

/// `--only` value that runs the copy search on the public files alone (about 46 s of CPU: the
/// whole family needs about 7 minutes, too long for a machine shared with other builds).
pub const PUBLIC_ONLY: &str = "wta-copies-public";

/// Generated sizes (weapons, targets); the seed is the number of weapons.
const GENERATED: [(usize, usize); 3] = [(150, 300), (200, 400), (250, 500)];

/// Lowest surviving value seen for each generated instance `(weapons, targets, uses)` in this
/// project's runs (2026-12-16, every solver and setting tried, up to 30 s; not proved optimal).
/// A bench's own runs alone made a weak reference: they often all missed the same basins.
const GENERATED_BEST_SEEN: [((usize, usize, usize), f64); 6] = [
    ((150, 300, 2), 107.0429),
    ((150, 300, 3), 11.4867),
    ((200, 400, 2), 109.1354),
    ((200, 400, 3), 12.8938),
    ((250, 500, 2), 124.6158),
    ((250, 500, 3), 12.9401),
];

/// [`GENERATED_BEST_SEEN`] of a generated instance; infinite for any other.
fn best_seen(weapons: usize, targets: usize, uses: usize) -> f64 {
    GENERATED_BEST_SEEN
        .iter()
        .find(|(k, _)| *k == (weapons, targets, uses))
        .map_or(f64::INFINITY, |(_, v)| *v)
}

/// Gaps (relative, on S) whose first time is reported.
const TOLERANCES: [f64; 3] = [0.01, 0.005, 0.001];

/// One run on one instance.
#[derive(Debug, Clone, Serialize)]
pub struct CopiesRun {
    /// `hybrid`, `copies` (the copy search alone) or `fips-robots` (FIPS on the robots).
    pub solver: String,
    /// RNG seed.
    pub seed: u64,
    /// CPU-time limit, ms.
    pub limit_ms: f64,
    /// Surviving value `S`.
    pub survival: f64,
    /// `(S - S_ref) / S_ref`, percent (negative: better than the reference).
    pub gap_pct: f64,
    /// First CPU time within 1 %, 0.5 % and 0.1 % of the reference, ms.
    pub time_to_pct_ms: [Option<f64>; 3],
    /// Thread CPU time of the whole solve, ms.
    pub cpu_ms: f64,
    /// Kicks (copy search) or PSO iterations.
    pub iterations: u64,
}

/// One instance.
#[derive(Debug, Clone, Serialize)]
pub struct CopiesInstance {
    /// `50x100x3`, `gen 150x300x3 seed 150`, ...
    pub name: String,
    /// Weapons.
    pub weapons: usize,
    /// Targets.
    pub targets: usize,
    /// Uses per weapon.
    pub uses: usize,
    /// `Σ V`.
    pub total_value: f64,
    /// Reference surviving value.
    pub reference: f64,
    /// What the reference is.
    pub reference_kind: String,
    /// Best lower bound on `S` of all runs (convex relaxation).
    pub lower_bound: f64,
    /// Runs.
    pub runs: Vec<CopiesRun>,
}

struct Case {
    name: String,
    problem: Problem,
    weapons: usize,
    uses: usize,
    best_known: Option<f64>,
}

fn cases(cfg: &BenchConfig) -> anyhow::Result<Vec<Case>> {
    let mut out = Vec::new();
    for (name, best) in BEST_KNOWN {
        if cfg.quick && !name.starts_with("50x") {
            continue;
        }
        let path = cfg.wta_dir.join(format!("wta_{name}.txt"));
        if !path.is_file() {
            continue;
        }
        let problem = instance::load(&path, Format::Wta)
            .with_context(|| format!("instance {}", path.display()))?;
        let uses = if name.ends_with('2') { 2 } else { 3 };
        out.push(Case {
            name: name.to_string(),
            weapons: problem.robots() / uses,
            problem,
            uses,
            best_known: Some(best),
        });
    }
    if !cfg.quick && !public_only(cfg) {
        for (weapons, targets) in GENERATED {
            for uses in [2, 3] {
                let seed = weapons as u64;
                let problem = WtaInstance::random(weapons, targets, uses, seed).problem()?;
                out.push(Case {
                    name: format!("gen {weapons}x{targets}x{uses} seed {seed}"),
                    problem,
                    weapons,
                    uses,
                    best_known: None,
                });
            }
        }
    }
    Ok(out)
}

fn public_only(cfg: &BenchConfig) -> bool {
    cfg.only.as_deref() == Some(PUBLIC_ONLY)
}

/// The solvers compared: label and mode.
const SOLVERS: [(&str, CopySearch); 3] = [
    ("hybrid", CopySearch::Hybrid),
    ("copies", CopySearch::Alone),
    ("fips-robots", CopySearch::Off),
];

fn options(limit: Duration, seed: u64, copies: CopySearch) -> SolveOptions {
    SolveOptions {
        seed,
        time_limit: Some(limit),
        max_iterations: u64::MAX,
        stall_iterations: None,
        trace: true,
        cpu_time: true,
        copies,
        ..SolveOptions::default()
    }
}

fn solve(pb: &Problem, opts: &SolveOptions) -> anyhow::Result<(Solution, f64)> {
    let start = solver::thread_cpu_time();
    let s = solver::solve(pb, opts)?;
    Ok((s, ms(solver::thread_cpu_time().saturating_sub(start))))
}

/// Runs the family, prints its table and adds the instances to the report.
pub fn run(cfg: &BenchConfig, out: &mut String) -> anyhow::Result<Vec<CopiesInstance>> {
    let long = Duration::from_millis(if cfg.quick { 1000 } else { 10_000 });
    let short = Duration::from_millis(if cfg.quick { 300 } else { 3000 });
    let reference_run = Duration::from_secs(30);
    let mut results = Vec::new();
    for case in cases(cfg)? {
        let pb = &case.problem;
        let total = pb.total_weight();
        let mut runs: Vec<(String, u64, Duration, Solution, f64)> = Vec::new();
        let mut limits = vec![long];
        if case.uses == 2 {
            limits.push(short);
        }
        for seed in 1..=cfg.seeds {
            for &limit in &limits {
                for (label, mode) in SOLVERS {
                    let (s, cpu) = solve(pb, &options(limit, seed, mode))?;
                    runs.push((label.to_string(), seed, limit, s, cpu));
                }
            }
        }
        let mut best_found = runs
            .iter()
            .map(|r| total - r.3.objective)
            .fold(f64::INFINITY, f64::min);
        let mut lower = runs
            .iter()
            .map(|r| total - r.3.upper_bound)
            .fold(0.0, f64::max);
        if case.best_known.is_none() {
            let (s, _) = solve(pb, &options(reference_run, 1001, CopySearch::Hybrid))?;
            best_found = best_found.min(total - s.objective);
            lower = lower.max(total - s.upper_bound);
        }
        let (reference, reference_kind) = match case.best_known {
            Some(b) => (b, "best known (CPLEX, Andersen et al. 2022)".to_string()),
            None => (
                best_found.min(best_seen(case.weapons, pb.goals(), case.uses)),
                format!(
                    "lowest of these runs, a {} s CPU run (seed 1001) and the lowest seen before",
                    reference_run.as_secs()
                ),
            ),
        };
        let runs = runs
            .into_iter()
            .map(|(solver, seed, limit, s, cpu)| {
                summarise(solver, seed, limit, &s, cpu, total, reference)
            })
            .collect();
        results.push(CopiesInstance {
            name: case.name,
            weapons: case.weapons,
            targets: pb.goals(),
            uses: case.uses,
            total_value: total,
            reference,
            reference_kind,
            lower_bound: lower,
            runs,
        });
    }
    print_table(&results, out);
    print_targets(&results, out);
    Ok(results)
}

/// The targets on the public files, per solver: within 0.5 % of the best known at the
/// 10 s limit, and μ = 2 within 0.1 % at 3 s.
fn print_targets(results: &[CopiesInstance], out: &mut String) {
    for (solver, _) in SOLVERS {
        let public = || results.iter().filter(|r| !r.name.starts_with("gen"));
        let runs = |limit: f64| {
            public()
                .flat_map(|r| r.runs.iter().map(move |x| (r.uses, x)))
                .filter(move |(_, x)| x.solver == solver && (x.limit_ms - limit).abs() < 1.0)
        };
        if runs(10_000.0).next().is_none() {
            continue;
        }
        let long = runs(10_000.0).all(|(_, x)| x.gap_pct <= 0.5);
        let short = runs(3000.0).all(|(u, x)| u != 2 || x.gap_pct <= 0.1);
        let _ = writeln!(
            out,
            "  target ({solver}, public files): within 0.5 % at 10 s -> {}; μ = 2 within 0.1 % at 3 s -> {}",
            if long { "MET" } else { "NOT MET" },
            if short { "MET" } else { "NOT MET" },
        );
    }
    // Every instance, generated ones included: the mean and worst gap per solver and limit.
    for (solver, _) in SOLVERS {
        for (uses, limit) in [(2, 3000.0), (2, 10_000.0), (3, 10_000.0)] {
            let gaps: Vec<f64> = results
                .iter()
                .filter(|r| r.uses == uses)
                .flat_map(|r| r.runs.iter())
                .filter(|x| x.solver == solver && (x.limit_ms - limit).abs() < 1.0)
                .map(|x| x.gap_pct)
                .collect();
            if gaps.is_empty() {
                continue;
            }
            let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
            let worst = gaps.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let _ = writeln!(
                out,
                "  {solver:<12} μ = {uses}, {:>4.1} s: gap mean {mean:.3} %, worst {worst:.3} % over {} runs",
                limit / 1e3,
                gaps.len()
            );
        }
    }
}

fn summarise(
    solver: String,
    seed: u64,
    limit: Duration,
    s: &Solution,
    cpu: f64,
    total: f64,
    reference: f64,
) -> CopiesRun {
    let survival = total - s.objective;
    let time_to = |tol: f64| {
        s.trace
            .iter()
            .find(|t| total - t.objective <= reference * (1.0 + tol))
            .map(|t| ms(t.elapsed))
    };
    CopiesRun {
        solver,
        seed,
        limit_ms: ms(limit),
        survival,
        gap_pct: 100.0 * (survival - reference) / reference,
        time_to_pct_ms: TOLERANCES.map(time_to),
        cpu_ms: cpu,
        iterations: s.iterations,
    }
}

fn print_table(results: &[CopiesInstance], out: &mut String) {
    let _ = writeln!(
        out,
        "\nwta-copies (μ = 2, 3; CPU-time limits; S = surviving value, gaps on S in %)"
    );
    let _ = writeln!(
        out,
        "  {:<26} {:>10} {:>10} {:>8} {:<16} {:>8} {:>10} {:>9} {:>9} {:>9} {:>9}",
        "instance",
        "ref S",
        "LB S",
        "LB gap%",
        "run",
        "limit s",
        "S",
        "gap %",
        "t->1% s",
        "t->.5% s",
        "t->.1% s"
    );
    let t = |v: Option<f64>| v.map_or("-".to_string(), |ms| format!("{:.2}", ms / 1e3));
    for r in results {
        for (k, run) in r.runs.iter().enumerate() {
            let (name, refs, lb, lbgap) = if k == 0 {
                (
                    r.name.clone(),
                    format!("{:.4}", r.reference),
                    format!("{:.3}", r.lower_bound),
                    format!("{:.1}", 100.0 * (r.reference - r.lower_bound) / r.reference),
                )
            } else {
                Default::default()
            };
            let _ = writeln!(
                out,
                "  {:<26} {:>10} {:>10} {:>8} {:<16} {:>8.1} {:>10.4} {:>9.4} {:>9} {:>9} {:>9}",
                name,
                refs,
                lb,
                lbgap,
                format!("{} s{}", run.solver, run.seed),
                run.limit_ms / 1e3,
                run.survival,
                run.gap_pct,
                t(run.time_to_pct_ms[0]),
                t(run.time_to_pct_ms[1]),
                t(run.time_to_pct_ms[2]),
            );
        }
    }
}

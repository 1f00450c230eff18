//! The weapon–target family with several uses per weapon (`bench --only wta-copies`): the public
//! files with μ = 2 and 3 against their best known surviving value, and seeded instances of
//! the same distribution at 150×300, 200×400 and 250×500 against the best of all runs here and
//! a longer run (their best known values are unknown: they are not the authors' instances).
//! Time limits are this thread's CPU time (the machine is shared), the copy search and FIPS on
//! the robots side by side; times to within 1 %, 0.5 % and 0.1 % come from the traces.

use super::{BenchConfig, ms};
use crate::generate::WtaInstance;
use crate::instance::{self, Format};
use crate::model::Problem;
use crate::solver::{self, Solution, SolveOptions};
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

/// Gaps (relative, on S) whose first time is reported.
const TOLERANCES: [f64; 3] = [0.01, 0.005, 0.001];

/// One run on one instance.
#[derive(Debug, Clone, Serialize)]
pub struct CopiesRun {
    /// `copies` (the copy search) or `fips-robots` (FIPS on the robots, copies off).
    pub solver: String,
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

fn options(limit: Duration, seed: u64, copies: bool) -> SolveOptions {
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
        let mut runs: Vec<(String, Duration, Solution, f64)> = Vec::new();
        let mut plan = vec![("copies", long, true), ("fips-robots", long, false)];
        if case.uses == 2 {
            plan.push(("copies", short, true));
            plan.push(("fips-robots", short, false));
        }
        if public_only(cfg) {
            plan.retain(|p| p.2);
        }
        for (label, limit, copies) in plan {
            let (s, cpu) = solve(pb, &options(limit, 1, copies))?;
            runs.push((label.to_string(), limit, s, cpu));
        }
        let mut best_found = runs
            .iter()
            .map(|r| total - r.2.objective)
            .fold(f64::INFINITY, f64::min);
        let mut lower = runs
            .iter()
            .map(|r| total - r.2.upper_bound)
            .fold(0.0, f64::max);
        if case.best_known.is_none() {
            let (s, _) = solve(pb, &options(reference_run, 1001, true))?;
            best_found = best_found.min(total - s.objective);
            lower = lower.max(total - s.upper_bound);
        }
        let (reference, reference_kind) = match case.best_known {
            Some(b) => (b, "best known (CPLEX, Andersen et al. 2022)".to_string()),
            None => (
                best_found,
                format!(
                    "best of these runs and a {} s CPU run (seed 1001)",
                    reference_run.as_secs()
                ),
            ),
        };
        let runs = runs
            .into_iter()
            .map(|(solver, limit, s, cpu)| summarise(solver, limit, &s, cpu, total, reference))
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
    for solver in ["copies", "fips-robots"] {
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
}

fn summarise(
    solver: String,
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
        "  {:<26} {:>10} {:>10} {:>8} {:<12} {:>8} {:>10} {:>9} {:>9} {:>9} {:>9}",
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
                "  {:<26} {:>10} {:>10} {:>8} {:<12} {:>8.1} {:>10.4} {:>9.4} {:>9} {:>9} {:>9}",
                name,
                refs,
                lb,
                lbgap,
                run.solver,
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

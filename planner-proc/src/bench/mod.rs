//! The benchmark behind `planner-proc bench`: FIPS, FIPS with memory and greedy side by side (and
//! exact where it applies) on the paper's 8x8, small instances with exact optima, 100x5 (the
//! paper's run size), the WTA files, the goal-only family and random 1000x100 against the upper
//! bound; then the Q-learning memory against the same PSO without it on recurring and drifting
//! sequences; then the planner process's in-loop solve at 100 to 10 000 robots. Prints a table
//! and writes everything as JSON.
//!
//! Gaps: on `W`, `(W_ref - W) / W_ref`; on the residual `R = Σw - W`, `(R - R_ref) / R_ref`
//! (negative = better than the reference). Times are the whole solve, bound included.

mod copies;
mod in_loop;

use crate::generate::{self, FieldConfig};
use crate::instance::{self, Format};
use crate::memory::{EpochContext, EpochOutcome, GoalReward, Memory, MemoryConfig};
use crate::model::{ObjectiveKind, Problem, ProblemSpec};
use crate::paper;
use crate::solver::{self, Algorithm, Solution, SolveOptions, bound, exact};
use anyhow::Context;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// Fewer instances and shorter limits (for CI).
    pub quick: bool,
    /// Where the JSON report goes.
    pub json: PathBuf,
    /// Directory with the WTA files (`wta_<m>x<n>x<mu>.txt`).
    pub wta_dir: PathBuf,
    /// Run only families whose name contains this.
    pub only: Option<String>,
    /// Seeds (1..=seeds) of the `wta-copies` runs.
    pub seeds: u64,
}

/// Best known surviving value of the WTA files (Andersen, Pavlikov & Toffolo 2022, as listed in
/// `docs/MODEL.md`).
pub const WTA_BEST_KNOWN: [(&str, f64); 6] = [
    ("50x100x1", 1734.3023),
    ("50x100x2", 123.8384),
    ("50x100x3", 20.5899),
    ("100x200x1", 2862.3026),
    ("100x200x2", 116.0572),
    ("100x200x3", 14.5791),
];

/// Iterations of the reference upper bound (Frank-Wolfe; the slot dual runs three times as
/// many). Offline, so it can afford many more than a solve does; `--quick` uses 300.
pub const REFERENCE_BOUND_ITERATIONS: u32 = 2000;

/// One solver's result on one instance.
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    /// `fips`, `fips+memory`, `greedy`, `exact`, ...
    pub solver: String,
    /// `W`.
    pub objective: f64,
    /// Gap on W to the reference, percent.
    pub gap_w_pct: f64,
    /// Gap on the residual to the reference, percent.
    pub gap_residual_pct: f64,
    /// Whole solve, milliseconds of wall time.
    pub elapsed_ms: f64,
    /// Whole solve, milliseconds of this thread's CPU time.
    pub cpu_ms: f64,
    /// Feasible answer.
    pub feasible: bool,
    /// Solver iterations.
    pub iterations: u64,
    /// First time the trace was within the family's target tolerance of the reference.
    pub time_to_target_ms: Option<f64>,
}

/// One instance with its reference and all runs.
#[derive(Debug, Clone, Serialize)]
pub struct InstanceResult {
    /// Family.
    pub family: String,
    /// Instance name.
    pub name: String,
    /// Robots.
    pub robots: usize,
    /// Goals.
    pub goals: usize,
    /// Reference `W`.
    pub reference: f64,
    /// What the reference is (exact, best known, upper bound, ...).
    pub reference_kind: String,
    /// `Σw`.
    pub total_weight: f64,
    /// Upper bound ([`REFERENCE_BOUND_ITERATIONS`], 300 with `--quick`).
    pub upper_bound: f64,
    /// Runs.
    pub runs: Vec<RunResult>,
}

/// Per solver summary of a family.
#[derive(Debug, Clone, Serialize)]
pub struct SolverSummary {
    /// Solver.
    pub solver: String,
    /// Median gap on W, percent.
    pub median_gap_w_pct: f64,
    /// Largest gap on W, percent.
    pub max_gap_w_pct: f64,
    /// Median gap on the residual, percent.
    pub median_gap_residual_pct: f64,
    /// Largest gap on the residual, percent.
    pub max_gap_residual_pct: f64,
    /// Median time, ms.
    pub median_ms: f64,
    /// Largest time, ms.
    pub max_ms: f64,
    /// Median CPU time, ms.
    pub median_cpu_ms: f64,
    /// Largest CPU time, ms.
    pub max_cpu_ms: f64,
    /// Infeasible answers.
    pub infeasible: usize,
    /// Median time to the target tolerance, ms (where measured).
    pub median_time_to_target_ms: Option<f64>,
}

/// Summary of one family.
#[derive(Debug, Clone, Serialize)]
pub struct FamilySummary {
    /// Family.
    pub family: String,
    /// Instances.
    pub instances: usize,
    /// Reference kind.
    pub reference_kind: String,
    /// Per solver.
    pub solvers: Vec<SolverSummary>,
    /// The target for this family, if any, and whether it is met.
    pub target: Option<TargetCheck>,
    /// How far the upper bound lies above the reference W.
    pub bound_above_reference: BoundLooseness,
}

/// Upper bound over the reference, percent of the reference.
#[derive(Debug, Clone, Serialize)]
pub struct BoundLooseness {
    /// Median over the family.
    pub median_pct: f64,
    /// Largest.
    pub max_pct: f64,
}

/// A target of the issue checked on measured figures.
#[derive(Debug, Clone, Serialize)]
pub struct TargetCheck {
    /// The target in words.
    pub description: String,
    /// Whether the measured figures meet it.
    pub met: bool,
}

/// Memory versus cold start on one sequence.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceResult {
    /// Sequence name.
    pub name: String,
    /// Epochs.
    pub epochs: usize,
    /// Iterations of each solve.
    pub iterations_per_solve: u64,
    /// Per variant (cold, memory, memory without Q bias).
    pub variants: Vec<SequenceVariant>,
}

/// One variant of a sequence run.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceVariant {
    /// `fips (cold)`, `fips+memory`, `fips+memory (recall only)`.
    pub solver: String,
    /// Median PSO iterations to reach 99.9 % of the cold run's final W.
    pub median_iterations_to_target: f64,
    /// Mean of the same.
    pub mean_iterations_to_target: f64,
    /// Epochs where the target was reached at iteration 0 (the initial swarm).
    pub at_start: usize,
    /// Epochs where the target was never reached.
    pub never: usize,
    /// Median time to target, ms.
    pub median_ms_to_target: f64,
    /// Median PSO iterations to reach the cold run's final W itself (relative 1e-9).
    pub median_iterations_to_cold_final: f64,
    /// Mean final W over the cold run's final W.
    pub mean_final_ratio: f64,
    /// Mean W over the cold W, both under the tight in-loop time limit.
    pub mean_tight_ratio: f64,
    /// Tight-limit epochs where this variant beat / lost to the cold one by > 1e-9 relative.
    pub tight_wins: usize,
    /// See `tight_wins`.
    pub tight_losses: usize,
}

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// `--quick` was given.
    pub quick: bool,
    /// Families.
    pub families: Vec<FamilySummary>,
    /// Every instance.
    pub instances: Vec<InstanceResult>,
    /// Memory sequences.
    pub sequences: Vec<SequenceResult>,
    /// Weapon–target instances with several uses per weapon (`wta-copies`).
    pub wta_copies: Vec<copies::CopiesInstance>,
    /// The planner process's solve at 100, 1000 and 10 000 robots (`in-loop`).
    pub in_loop: Vec<in_loop::InLoopRow>,
    /// Notes (skipped parts and why).
    pub notes: Vec<String>,
}

fn gap_w(reference: f64, w: f64) -> f64 {
    if reference.abs() < 1e-300 {
        0.0
    } else {
        100.0 * (reference - w) / reference
    }
}

fn gap_r(total: f64, reference: f64, w: f64) -> f64 {
    let r_ref = total - reference;
    let r = total - w;
    if r_ref.abs() < 1e-12 * total.max(1.0) {
        if (r - r_ref).abs() < 1e-12 * total.max(1.0) {
            0.0
        } else {
            f64::INFINITY
        }
    } else {
        100.0 * (r - r_ref) / r_ref
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let k = v.len() / 2;
    if v.len() % 2 == 1 {
        v[k]
    } else {
        0.5 * (v[k - 1] + v[k])
    }
}

/// Runs `f` and returns its result with the thread CPU time it took, in ms.
fn with_cpu<R>(f: impl FnOnce() -> R) -> (R, f64) {
    let start = solver::thread_cpu_time();
    let r = f();
    (r, ms(solver::thread_cpu_time().saturating_sub(start)))
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Time at which the trace first reached `target`.
fn time_to(s: &Solution, target: f64) -> Option<f64> {
    s.trace
        .iter()
        .find(|t| t.objective >= target)
        .map(|t| ms(t.elapsed))
}

fn iterations_to(s: &Solution, target: f64) -> Option<(u64, f64)> {
    s.trace
        .iter()
        .find(|t| t.objective >= target)
        .map(|t| (t.iteration, ms(t.elapsed)))
}

struct Case {
    name: String,
    problem: Problem,
    /// Exact reference known independently (goal-only optimum, WTA best known).
    known: Option<(f64, &'static str)>,
}

struct FamilySpec {
    name: &'static str,
    cases: Vec<Case>,
    fips: SolveOptions,
    /// Run exact and use it as the reference.
    exact: bool,
    /// Fallback reference: the upper bound (true) or the best W found (false).
    reference_is_bound: bool,
    /// Extra long FIPS run for the best-found reference.
    reference_run: Option<Duration>,
    /// Relative tolerance for time to target.
    target_tol: f64,
    /// The tolerance applies to the residual (WTA survival) instead of W.
    target_on_residual: bool,
}

fn run_options(base: &SolveOptions, algorithm: Algorithm) -> SolveOptions {
    SolveOptions {
        algorithm,
        trace: true,
        bound_iterations: if algorithm == Algorithm::Fips {
            base.bound_iterations
        } else {
            0
        },
        ..base.clone()
    }
}

/// The runs side by side on one instance: fips, fips+memory (the family's memory, fed the
/// instances in order), greedy, fips-no-LS and exact where the family has it.
fn solver_runs(
    spec: &FamilySpec,
    case: &Case,
    epoch: u64,
    memory: &mut Memory,
) -> anyhow::Result<Vec<(String, Solution, f64)>> {
    let pb = &case.problem;
    let fips_opts = run_options(&spec.fips, Algorithm::Fips);
    let mut runs: Vec<(String, Solution, f64)> = Vec::new();
    let (fips, cpu) = with_cpu(|| solver::solve(pb, &fips_opts));
    runs.push(("fips".into(), fips?, cpu));
    let (with_memory, cpu) = with_cpu(|| memory.solve(pb, &fips_opts, &EpochContext { epoch }));
    runs.push(("fips+memory".into(), with_memory?, cpu));
    let (greedy, cpu) = with_cpu(|| solver::solve(pb, &run_options(&spec.fips, Algorithm::Greedy)));
    runs.push(("greedy".into(), greedy?, cpu));
    // Ablation: the same PSO (greedy seed, repair) without descent and iterated local search.
    let no_ls = SolveOptions {
        local_search: false,
        ..fips_opts.clone()
    };
    let (pso_only, cpu) = with_cpu(|| solver::solve(pb, &no_ls));
    runs.push(("fips-no-LS".into(), pso_only?, cpu));
    if spec.exact {
        let exact_opts = SolveOptions {
            time_limit: Some(Duration::from_secs(120)),
            ..run_options(&spec.fips, Algorithm::Exact)
        };
        let (ex, cpu) = with_cpu(|| solver::solve(pb, &exact_opts));
        runs.push((
            "exact".into(),
            ex.with_context(|| format!("exact on {}", case.name))?,
            cpu,
        ));
    }
    Ok(runs)
}

/// The reference W of one instance and what it is: known, exact, the bound, or the best found
/// (with the family's extra long runs).
fn reference(
    spec: &FamilySpec,
    case: &Case,
    runs: &[(String, Solution, f64)],
    ub: f64,
    bound_iterations: u32,
) -> anyhow::Result<(f64, String)> {
    let best_found = runs
        .iter()
        .map(|(_, s, _)| s.objective)
        .fold(f64::NEG_INFINITY, f64::max);
    if let Some((v, kind)) = case.known {
        return Ok((v, kind.to_string()));
    }
    if spec.exact {
        let ex = runs
            .iter()
            .find(|(n, _, _)| n == "exact")
            .map(|(_, s, _)| s.objective);
        return Ok((
            ex.unwrap_or(best_found),
            "exact (branch and bound)".to_string(),
        ));
    }
    if spec.reference_is_bound {
        return Ok((ub, format!("upper bound ({bound_iterations} it.)")));
    }
    let mut best = best_found;
    if let Some(limit) = spec.reference_run {
        for seed in 1..=2u64 {
            let long = solver::solve(
                &case.problem,
                &SolveOptions {
                    seed: 1000 + seed,
                    time_limit: Some(limit),
                    max_iterations: u64::MAX,
                    stall_iterations: None,
                    ..spec.fips.clone()
                },
            )?;
            best = best.max(long.objective);
        }
    }
    Ok((best, "best found (all runs + 2 long FIPS runs)".to_string()))
}

/// One instance's runs against its reference.
fn instance_result(
    spec: &FamilySpec,
    case: &Case,
    runs: &[(String, Solution, f64)],
    (reference, reference_kind): (f64, String),
    ub: f64,
) -> InstanceResult {
    let pb = &case.problem;
    let total = pb.total_weight();
    let target = if spec.target_on_residual {
        reference - spec.target_tol * (total - reference).max(0.0)
    } else {
        reference * (1.0 - spec.target_tol)
    };
    InstanceResult {
        family: spec.name.to_string(),
        name: case.name.clone(),
        robots: pb.robots(),
        goals: pb.goals(),
        reference,
        reference_kind,
        total_weight: total,
        upper_bound: ub,
        runs: runs
            .iter()
            .map(|(name, s, cpu)| RunResult {
                solver: name.clone(),
                objective: s.objective,
                gap_w_pct: gap_w(reference, s.objective),
                gap_residual_pct: gap_r(total, reference, s.objective),
                elapsed_ms: ms(s.elapsed),
                cpu_ms: *cpu,
                feasible: s.feasible,
                iterations: s.iterations,
                time_to_target_ms: time_to(s, target),
            })
            .collect(),
    }
}

/// Per solver medians and maxima over a family's instances.
fn summarise(results: &[InstanceResult]) -> Vec<SolverSummary> {
    let solvers: Vec<String> = results
        .first()
        .map(|r| r.runs.iter().map(|x| x.solver.clone()).collect())
        .unwrap_or_default();
    solvers
        .iter()
        .map(|name| {
            let runs: Vec<&RunResult> = results
                .iter()
                .filter_map(|r| r.runs.iter().find(|x| &x.solver == name))
                .collect();
            let mut gw: Vec<f64> = runs.iter().map(|r| r.gap_w_pct).collect();
            let mut gr: Vec<f64> = runs.iter().map(|r| r.gap_residual_pct).collect();
            let mut t: Vec<f64> = runs.iter().map(|r| r.elapsed_ms).collect();
            let mut cpu: Vec<f64> = runs.iter().map(|r| r.cpu_ms).collect();
            let mut tt: Vec<f64> = runs.iter().filter_map(|r| r.time_to_target_ms).collect();
            SolverSummary {
                solver: name.clone(),
                median_gap_w_pct: median(&mut gw),
                max_gap_w_pct: gw.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                median_gap_residual_pct: median(&mut gr),
                max_gap_residual_pct: gr.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                median_ms: median(&mut t),
                max_ms: t.iter().copied().fold(0.0, f64::max),
                median_cpu_ms: median(&mut cpu),
                max_cpu_ms: cpu.iter().copied().fold(0.0, f64::max),
                infeasible: runs.iter().filter(|r| !r.feasible).count(),
                median_time_to_target_ms: (tt.len() == runs.len()).then(|| median(&mut tt)),
            }
        })
        .collect()
}

/// The fips row per instance (small families only).
fn print_instances(results: &[InstanceResult], out: &mut String) {
    if results.len() > 8 {
        return;
    }
    let _ = writeln!(
        out,
        "  {:<40} {:>13} {:>13} {:>9} {:>10} {:>12}",
        "instance", "reference W", "fips W", "gapR %", "t->tgt ms", "bound gap %"
    );
    for r in results {
        if let Some(f) = r.runs.iter().find(|x| x.solver == "fips") {
            let _ = writeln!(
                out,
                "  {:<40} {:>13.4} {:>13.4} {:>9.4} {:>10} {:>12.4}",
                r.name,
                r.reference,
                f.objective,
                f.gap_residual_pct,
                f.time_to_target_ms
                    .map_or("-".to_string(), |t| format!("{t:.1}")),
                gap_w(r.upper_bound, f.objective),
            );
        }
    }
}

fn run_family(
    spec: FamilySpec,
    bound_iterations: u32,
    report: &mut Report,
    out: &mut String,
) -> anyhow::Result<()> {
    let mut memory = Memory::new(MemoryConfig::default())?;
    let mut results = Vec::new();
    let mut kind = String::new();
    for (k, case) in spec.cases.iter().enumerate() {
        let ub = bound::upper_bound(&case.problem, bound_iterations, None).value;
        let runs = solver_runs(&spec, case, k as u64, &mut memory)?;
        let reference = reference(&spec, case, &runs, ub, bound_iterations)?;
        kind = reference.1.clone();
        results.push(instance_result(&spec, case, &runs, reference, ub));
    }
    let summaries = summarise(&results);
    let target = check_target(spec.name, &summaries, &results);
    let mut looseness: Vec<f64> = results
        .iter()
        .map(|r| gap_w(r.reference, r.reference) - gap_w(r.reference, r.upper_bound))
        .collect();
    let family = FamilySummary {
        bound_above_reference: BoundLooseness {
            median_pct: median(&mut looseness),
            max_pct: looseness.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        },
        family: spec.name.to_string(),
        instances: results.len(),
        reference_kind: kind,
        solvers: summaries,
        target,
    };
    print_family(&family, out);
    print_instances(&results, out);
    report.families.push(family);
    report.instances.extend(results);
    Ok(())
}

fn check_target(
    family: &str,
    s: &[SolverSummary],
    results: &[InstanceResult],
) -> Option<TargetCheck> {
    let fips = s.iter().find(|x| x.solver == "fips")?;
    let (description, met) = match family {
        f if f.starts_with("small") || f.starts_with("paper") => (
            "median gap on W <= 0.1 % to exact, never infeasible".to_string(),
            fips.median_gap_w_pct <= 0.1 && s.iter().all(|x| x.infeasible == 0),
        ),
        f if f.starts_with("p100x5") => (
            format!(
                "<= 5 ms a solve (judged on CPU time; wall max {:.2} ms on the shared machine), within 0.1 % of the best reference",
                fips.max_ms
            ),
            fips.max_cpu_ms <= 5.0 && fips.max_gap_w_pct <= 0.1,
        ),
        f if f.starts_with("wta") => {
            let ok = results.iter().all(|r| {
                !r.name.ends_with("x1")
                    || r.runs.iter().find(|x| x.solver == "fips").is_some_and(|x| {
                        x.gap_residual_pct <= 0.05
                            && x.time_to_target_ms.is_some_and(|t| t <= 10_000.0)
                    })
            });
            (
                "x1 files: survival within 0.05 % of the best known in <= 10 s".to_string(),
                ok,
            )
        }
        f if f.starts_with("rand1000") => (
            "within 1 % of the upper bound in <= 5 s".to_string(),
            fips.max_gap_w_pct <= 1.0 && fips.max_ms <= 5_000.0,
        ),
        f if f.starts_with("goal-only") => {
            let greedy = s.iter().find(|x| x.solver == "greedy")?;
            let never_worse = results.iter().all(|r| {
                let g = r
                    .runs
                    .iter()
                    .find(|x| x.solver == "greedy")
                    .map(|x| x.objective);
                let f = r
                    .runs
                    .iter()
                    .find(|x| x.solver == "fips")
                    .map(|x| x.objective);
                matches!((g, f), (Some(g), Some(f)) if f >= g - 1e-9 * g.abs().max(1.0))
            });
            (
                "greedy exactly optimal, fips never worse than greedy".to_string(),
                greedy.max_gap_w_pct.abs() <= 1e-9 && never_worse,
            )
        }
        _ => return None,
    };
    Some(TargetCheck { description, met })
}

fn print_family(f: &FamilySummary, out: &mut String) {
    let _ = writeln!(
        out,
        "\n{} ({} instances, reference: {})",
        f.family, f.instances, f.reference_kind
    );
    let _ = writeln!(
        out,
        "  {:<12} {:>11} {:>11} {:>11} {:>11} {:>10} {:>10} {:>10} {:>10} {:>10} {:>6}",
        "solver",
        "gapW med%",
        "gapW max%",
        "gapR med%",
        "gapR max%",
        "t med ms",
        "t max ms",
        "cpu med",
        "cpu max",
        "t->tgt ms",
        "infeas"
    );
    for s in &f.solvers {
        let _ = writeln!(
            out,
            "  {:<12} {:>11.5} {:>11.5} {:>11.4} {:>11.4} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>10} {:>6}",
            s.solver,
            s.median_gap_w_pct,
            s.max_gap_w_pct,
            s.median_gap_residual_pct,
            s.max_gap_residual_pct,
            s.median_ms,
            s.max_ms,
            s.median_cpu_ms,
            s.max_cpu_ms,
            s.median_time_to_target_ms
                .map_or("-".to_string(), |t| format!("{t:.2}")),
            s.infeasible
        );
    }
    let _ = writeln!(
        out,
        "  upper bound above the reference: median {:.4} %, max {:.4} %",
        f.bound_above_reference.median_pct, f.bound_above_reference.max_pct
    );
    if let Some(t) = &f.target {
        let _ = writeln!(
            out,
            "  target: {} -> {}",
            t.description,
            if t.met { "MET" } else { "NOT MET" }
        );
    }
}

fn paper_family(quick: bool) -> anyhow::Result<FamilySpec> {
    let mut cases = Vec::new();
    for budget in [Some(0.5), Some(1.0), Some(2.0), None] {
        for objective in [ObjectiveKind::Saturating, ObjectiveKind::Additive] {
            if quick && objective == ObjectiveKind::Additive {
                continue;
            }
            cases.push(Case {
                name: format!(
                    "paper8x8 {objective} budget {}",
                    budget.map_or("none".to_string(), |b| b.to_string())
                ),
                problem: paper::paper_8x8(budget, objective)?,
                known: None,
            });
        }
    }
    Ok(FamilySpec {
        name: "paper 8x8 (Table II)",
        cases,
        fips: SolveOptions {
            time_limit: Some(Duration::from_millis(100)),
            max_iterations: 300,
            stall_iterations: Some(100),
            bound_iterations: 20,
            ..SolveOptions::default()
        },
        exact: true,
        reference_is_bound: false,
        reference_run: None,
        target_tol: 0.001,
        target_on_residual: false,
    })
}

fn small_family(quick: bool) -> anyhow::Result<FamilySpec> {
    let mut cases = Vec::new();
    let seeds = if quick { 2 } else { 6 };
    for (n, m) in [(5, 3), (8, 4), (10, 4)] {
        for (label, budget, capacity) in [
            ("plain", None, None),
            ("budget", Some(0.4), None),
            ("capacity", None, Some(2)),
            ("budget+capacity", Some(0.5), Some(3)),
        ] {
            for seed in 0..seeds {
                let cfg = FieldConfig {
                    budget_fraction: budget,
                    capacity,
                    ineligible: 0.15,
                    objective: if seed % 3 == 2 {
                        ObjectiveKind::Additive
                    } else {
                        ObjectiveKind::Saturating
                    },
                };
                cases.push(Case {
                    name: format!("small {n}x{m} {label} seed {seed}"),
                    problem: generate::field(n, m, 100 + seed, &cfg)?,
                    known: None,
                });
            }
        }
    }
    Ok(FamilySpec {
        name: "small (<=10x4, exact)",
        cases,
        fips: SolveOptions {
            time_limit: Some(Duration::from_millis(100)),
            max_iterations: 300,
            stall_iterations: Some(100),
            bound_iterations: 20,
            ..SolveOptions::default()
        },
        exact: true,
        reference_is_bound: false,
        reference_run: None,
        target_tol: 0.001,
        target_on_residual: false,
    })
}

fn p100x5_family(quick: bool) -> anyhow::Result<FamilySpec> {
    let count = if quick { 3 } else { 10 };
    let cases = (0..count)
        .map(|seed| {
            let cfg = FieldConfig {
                budget_fraction: Some(0.25),
                capacity: if seed % 2 == 1 { Some(15) } else { None },
                ineligible: 0.1,
                objective: ObjectiveKind::Saturating,
            };
            Ok(Case {
                name: format!(
                    "100x5 budget 0.25{} seed {seed}",
                    if seed % 2 == 1 { " cap 15" } else { "" }
                ),
                problem: generate::field(100, 5, 500 + seed, &cfg)?,
                known: None,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(FamilySpec {
        name: "p100x5 (paper run size, 5 ms)",
        cases,
        fips: SolveOptions {
            time_limit: Some(Duration::from_millis(4)),
            max_iterations: u64::MAX,
            stall_iterations: None,
            bound_iterations: 10,
            ..SolveOptions::default()
        },
        exact: false,
        reference_is_bound: false,
        reference_run: Some(Duration::from_millis(if quick { 200 } else { 1000 })),
        target_tol: 0.001,
        target_on_residual: false,
    })
}

fn wta_family(cfg: &BenchConfig, notes: &mut Vec<String>) -> anyhow::Result<Option<FamilySpec>> {
    if !cfg.wta_dir.is_dir() {
        notes.push(format!(
            "WTA family skipped: directory {} not found",
            cfg.wta_dir.display()
        ));
        return Ok(None);
    }
    let mut cases = Vec::new();
    for (name, best) in WTA_BEST_KNOWN {
        if cfg.quick && name != "50x100x1" {
            continue;
        }
        let path = cfg.wta_dir.join(format!("wta_{name}.txt"));
        let problem = instance::load(&path, Format::Wta)
            .with_context(|| format!("instance {}", path.display()))?;
        let w = problem.total_weight() - best;
        cases.push(Case {
            name: format!("wta {name}"),
            problem,
            known: Some((w, "best known survival (CPLEX, Andersen et al. 2022)")),
        });
    }
    Ok(Some(FamilySpec {
        name: "wta (Andersen et al.)",
        cases,
        fips: SolveOptions {
            time_limit: Some(Duration::from_millis(if cfg.quick { 2000 } else { 10_000 })),
            max_iterations: u64::MAX,
            stall_iterations: None,
            bound_iterations: 20,
            ..SolveOptions::default()
        },
        exact: false,
        reference_is_bound: false,
        reference_run: None,
        target_tol: 0.0005,
        target_on_residual: true,
    }))
}

fn goal_only_family(quick: bool) -> anyhow::Result<FamilySpec> {
    let mut cases = Vec::new();
    let sizes: &[(usize, usize)] = if quick {
        &[(10, 5), (100, 20)]
    } else {
        &[(10, 5), (100, 20), (1000, 100)]
    };
    for &(n, m) in sizes {
        for (label, allowed, capacity) in [
            ("plain", None, None),
            ("budget n/3", Some(n / 3), None),
            ("capacity 3", None, Some(3)),
        ] {
            let problem = generate::goal_only(n, m, (n * 7 + m) as u64, allowed, capacity)?;
            let opt = generate::goal_only_optimum(&problem);
            cases.push(Case {
                name: format!("goal-only {n}x{m} {label}"),
                problem,
                known: Some((opt, "exact (sorted marginals)")),
            });
        }
    }
    Ok(FamilySpec {
        name: "goal-only (p depends on the goal)",
        cases,
        fips: SolveOptions {
            time_limit: Some(Duration::from_millis(if quick { 200 } else { 1000 })),
            max_iterations: 300,
            stall_iterations: Some(50),
            bound_iterations: 20,
            ..SolveOptions::default()
        },
        exact: false,
        reference_is_bound: false,
        reference_run: None,
        target_tol: 0.001,
        target_on_residual: false,
    })
}

fn rand1000_family(quick: bool) -> anyhow::Result<FamilySpec> {
    // A loose budget (about 3 robots a goal) and a tight one (about one robot for two goals).
    let budgets: &[f64] = if quick { &[0.05] } else { &[0.3, 0.05] };
    let cases = budgets
        .iter()
        .enumerate()
        .map(|(seed, &fraction)| {
            let seed = seed as u64;
            let cfg = FieldConfig {
                budget_fraction: Some(fraction),
                capacity: None,
                ineligible: 0.1,
                objective: ObjectiveKind::Saturating,
            };
            Ok(Case {
                name: format!("rand 1000x100 budget {fraction} seed {seed}"),
                problem: generate::field(1000, 100, 900 + seed, &cfg)?,
                known: None,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(FamilySpec {
        name: "rand1000x100 (vs upper bound)",
        cases,
        fips: SolveOptions {
            time_limit: Some(Duration::from_millis(if quick { 1000 } else { 4500 })),
            max_iterations: u64::MAX,
            stall_iterations: None,
            bound_iterations: 20,
            ..SolveOptions::default()
        },
        exact: false,
        reference_is_bound: true,
        reference_run: None,
        target_tol: 0.01,
        target_on_residual: false,
    })
}

/// A sequence of related problems: what changes between epochs.
#[derive(Debug, Clone, Copy)]
enum Dynamics {
    /// A few fixed problems recur in random order.
    Recurring,
    /// Probabilities and values drift; robots and goals are sometimes replaced.
    Drifting,
}

fn with_ids(pb: &Problem, robot_ids: Vec<u32>, goal_ids: Vec<u32>) -> anyhow::Result<Problem> {
    let (n, m) = (pb.robots(), pb.goals());
    Ok(Problem::new(ProblemSpec {
        objective: pb.objective_kind(),
        weights: pb.weights().to_vec(),
        p: (0..n)
            .map(|i| (0..m).map(|j| pb.e(i, j)).collect())
            .collect(),
        cost: Some(
            (0..n)
                .map(|i| {
                    (0..m)
                        .map(|j| Some(pb.cost(i, j)).filter(|c| c.is_finite()))
                        .collect()
                })
                .collect(),
        ),
        budget: pb.budget(),
        capacity: Some(
            (0..m)
                .map(|j| Some(pb.capacity(j)).filter(|&u| u != crate::model::UNLIMITED))
                .collect(),
        ),
        robot_ids: Some(robot_ids),
        goal_ids: Some(goal_ids),
    })?)
}

/// Builds the sequence of problems.
fn sequence(
    dynamics: Dynamics,
    n: usize,
    m: usize,
    epochs: usize,
    seed: u64,
) -> anyhow::Result<Vec<Problem>> {
    let cfg = FieldConfig {
        budget_fraction: Some(0.3),
        capacity: None,
        ineligible: 0.1,
        objective: ObjectiveKind::Saturating,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    match dynamics {
        Dynamics::Recurring => {
            let bases = (0..4u32)
                .map(|b| {
                    let pb = generate::field(n, m, seed * 10 + u64::from(b), &cfg)?;
                    with_ids(
                        &pb,
                        (0..n as u32).collect(),
                        (0..m as u32).map(|j| b * 1000 + j).collect(),
                    )
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            Ok((0..epochs)
                .map(|_| bases[rng.random_range(0..bases.len())].clone())
                .collect())
        }
        Dynamics::Drifting => {
            let base = generate::field(n, m, seed * 10, &cfg)?;
            let mut p: Vec<Vec<f64>> = (0..n)
                .map(|i| (0..m).map(|j| base.e(i, j)).collect())
                .collect();
            let mut cost: Vec<Vec<Option<f64>>> = (0..n)
                .map(|i| {
                    (0..m)
                        .map(|j| Some(base.cost(i, j)).filter(|c| c.is_finite()))
                        .collect()
                })
                .collect();
            let mut w = base.weights().to_vec();
            let mut rids: Vec<u32> = (0..n as u32).collect();
            let mut gids: Vec<u32> = (0..m as u32).collect();
            let (mut next_r, mut next_g) = (n as u32, m as u32);
            let mut out = Vec::with_capacity(epochs);
            for _ in 0..epochs {
                for row in p.iter_mut() {
                    for v in row.iter_mut() {
                        *v = (*v * (1.0 + rng.random_range(-0.05..0.05))).clamp(0.01, 0.99);
                    }
                }
                for v in w.iter_mut() {
                    *v *= 1.0 + rng.random_range(-0.05..0.05);
                }
                if rng.random_bool(0.2) {
                    // A robot leaves and a new one (new id) arrives in its row.
                    let i = rng.random_range(0..n);
                    rids[i] = next_r;
                    next_r += 1;
                    let q = rng.random_range(0.4..0.95);
                    for j in 0..m {
                        p[i][j] = q * rng.random_range(0.3..1.0);
                        cost[i][j] = Some(rng.random_range(0.1..1.5));
                    }
                }
                if rng.random_bool(0.1) {
                    // A goal is done and a new threat appears in its column.
                    let j = rng.random_range(0..m);
                    gids[j] = next_g;
                    next_g += 1;
                    w[j] = rng.random_range(0.1..1.0) * 2.0;
                    for row in p.iter_mut() {
                        row[j] = rng.random_range(0.1..0.9);
                    }
                }
                out.push(Problem::new(ProblemSpec {
                    objective: ObjectiveKind::Saturating,
                    weights: w.clone(),
                    p: p.clone(),
                    cost: Some(cost.clone()),
                    budget: base.budget(),
                    capacity: None,
                    robot_ids: Some(rids.clone()),
                    goal_ids: Some(gids.clone()),
                })?);
            }
            Ok(out)
        }
    }
}

/// A sampled outcome: each goal is removed with its model probability.
fn outcome(pb: &Problem, s: &Solution, epoch: u64, rng: &mut ChaCha8Rng) -> EpochOutcome {
    let m = pb.goals();
    let mut survive = vec![1.0; m];
    for (i, a) in s.assignment.iter().enumerate() {
        if let Some(j) = *a {
            survive[j] *= 1.0 - pb.e(i, j);
        }
    }
    let per_goal: Vec<GoalReward> = (0..m)
        .filter(|&j| survive[j] < 1.0)
        .map(|j| GoalReward {
            goal_id: pb.goal_ids()[j],
            prevented_damage: if rng.random_bool((1.0 - survive[j]).clamp(0.0, 1.0)) {
                pb.weights()[j]
            } else {
                0.0
            },
        })
        .collect();
    EpochOutcome {
        epoch,
        prevented_damage: per_goal.iter().map(|g| g.prevented_damage).sum(),
        per_goal,
    }
}

fn run_sequence(
    name: &str,
    problems: &[Problem],
    iterations: u64,
    tight: Duration,
    out: &mut String,
) -> anyhow::Result<SequenceResult> {
    let base = SolveOptions {
        time_limit: None,
        max_iterations: iterations,
        stall_iterations: None,
        bound_iterations: 0,
        trace: true,
        ..SolveOptions::default()
    };
    let tight_opts = SolveOptions {
        time_limit: Some(tight),
        max_iterations: u64::MAX,
        trace: false,
        ..base.clone()
    };
    let variants = [
        ("fips (cold)", None),
        ("fips+memory", Some(MemoryConfig::default())),
        (
            "fips+memory (recall only)",
            Some(MemoryConfig {
                bias_weight: 0.0,
                ..MemoryConfig::default()
            }),
        ),
    ];
    // Cold finals first: they define every variant's target.
    let mut cold_final = Vec::with_capacity(problems.len());
    let mut cold_tight = Vec::with_capacity(problems.len());
    let mut results = Vec::new();
    for (label, cfg) in variants {
        let mut memory = cfg.map(Memory::new).transpose()?;
        let mut tight_memory = memory.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut iters = Vec::new();
        let mut times = Vec::new();
        let mut to_final = Vec::new();
        let (mut at_start, mut never) = (0, 0);
        let mut ratios = Vec::new();
        let mut tight_ratios = Vec::new();
        let (mut wins, mut losses) = (0, 0);
        for (epoch, pb) in problems.iter().enumerate() {
            let opts = SolveOptions {
                seed: epoch as u64,
                ..base.clone()
            };
            let ctx = EpochContext {
                epoch: epoch as u64,
            };
            let s = match memory.as_mut() {
                None => solver::solve(pb, &opts)?,
                Some(mem) => mem.solve(pb, &opts, &ctx)?,
            };
            let ts = match tight_memory.as_mut() {
                None => solver::solve(
                    pb,
                    &SolveOptions {
                        seed: epoch as u64,
                        ..tight_opts.clone()
                    },
                )?,
                Some(mem) => mem.solve(
                    pb,
                    &SolveOptions {
                        seed: epoch as u64,
                        ..tight_opts.clone()
                    },
                    &ctx,
                )?,
            };
            if memory.is_none() {
                cold_final.push(s.objective);
                cold_tight.push(ts.objective);
            }
            let target = cold_final[epoch] * (1.0 - 0.001);
            match iterations_to(&s, target) {
                Some((it, t)) => {
                    if it == 0 {
                        at_start += 1;
                    }
                    iters.push(it as f64);
                    times.push(t);
                }
                None => {
                    never += 1;
                    iters.push(iterations as f64);
                }
            }
            to_final.push(
                iterations_to(&s, cold_final[epoch] * (1.0 - 1e-9))
                    .map_or(iterations as f64, |(it, _)| it as f64),
            );
            ratios.push(s.objective / cold_final[epoch].max(1e-300));
            let tr = ts.objective / cold_tight[epoch].max(1e-300);
            tight_ratios.push(tr);
            if tr > 1.0 + 1e-9 {
                wins += 1;
            } else if tr < 1.0 - 1e-9 {
                losses += 1;
            }
            let o = outcome(pb, &s, epoch as u64, &mut rng);
            if let Some(mem) = memory.as_mut() {
                mem.reward(&o)?;
            }
            let ot = outcome(pb, &ts, epoch as u64, &mut rng);
            if let Some(mem) = tight_memory.as_mut() {
                mem.reward(&ot)?;
            }
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        results.push(SequenceVariant {
            solver: label.to_string(),
            median_iterations_to_target: median(&mut iters.clone()),
            mean_iterations_to_target: mean(&iters),
            at_start,
            never,
            median_ms_to_target: median(&mut times),
            median_iterations_to_cold_final: median(&mut to_final),
            mean_final_ratio: mean(&ratios),
            mean_tight_ratio: mean(&tight_ratios),
            tight_wins: wins,
            tight_losses: losses,
        });
    }
    let seq = SequenceResult {
        name: name.to_string(),
        epochs: problems.len(),
        iterations_per_solve: iterations,
        variants: results,
    };
    let _ = writeln!(
        out,
        "\nmemory: {} ({} epochs, {} iterations a solve; tight limit {:.1} ms)",
        seq.name,
        seq.epochs,
        iterations,
        ms(tight)
    );
    let _ = writeln!(
        out,
        "  {:<26} {:>9} {:>9} {:>8} {:>6} {:>10} {:>10} {:>11} {:>11} {:>9}",
        "solver",
        "it->tgt md",
        "it mean",
        "at start",
        "never",
        "ms->tgt md",
        "it->cold md",
        "final W/cold",
        "tight W/cold",
        "win/loss"
    );
    for v in &seq.variants {
        let _ = writeln!(
            out,
            "  {:<26} {:>9.1} {:>9.2} {:>8} {:>6} {:>10.3} {:>10.1} {:>11.6} {:>11.6} {:>5}/{:<3}",
            v.solver,
            v.median_iterations_to_target,
            v.mean_iterations_to_target,
            v.at_start,
            v.never,
            v.median_ms_to_target,
            v.median_iterations_to_cold_final,
            v.mean_final_ratio,
            v.mean_tight_ratio,
            v.tight_wins,
            v.tight_losses
        );
    }
    Ok(seq)
}

/// Runs the benchmark, prints the table to stdout and writes the JSON report.
pub fn run(cfg: &BenchConfig) -> anyhow::Result<()> {
    let mut report = Report {
        quick: cfg.quick,
        families: Vec::new(),
        instances: Vec::new(),
        sequences: Vec::new(),
        wta_copies: Vec::new(),
        in_loop: Vec::new(),
        notes: Vec::new(),
    };
    let wanted = |name: &str| cfg.only.as_ref().is_none_or(|o| name.contains(o.as_str()));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "planner-proc bench{} (single-threaded; gaps in %, negative = better than reference)",
        if cfg.quick { " --quick" } else { "" }
    );
    print!("{out}");
    out.clear();
    report.notes.push(format!(
        "load average at the start: {}",
        benchkit::load_averages()
    ));
    let mut families = vec![
        paper_family(cfg.quick)?,
        small_family(cfg.quick)?,
        p100x5_family(cfg.quick)?,
    ];
    let mut notes = Vec::new();
    if let Some(w) = wta_family(cfg, &mut notes)? {
        families.push(w);
    }
    families.push(goal_only_family(cfg.quick)?);
    families.push(rand1000_family(cfg.quick)?);
    for spec in families {
        if !wanted(spec.name) {
            continue;
        }
        if spec.exact {
            for case in &spec.cases {
                let size = exact::tree_size(&case.problem);
                anyhow::ensure!(
                    size <= exact::EXACT_LIMIT,
                    "{} too large for exact",
                    case.name
                );
            }
        }
        let bound_iterations = if cfg.quick {
            300
        } else {
            REFERENCE_BOUND_ITERATIONS
        };
        run_family(spec, bound_iterations, &mut report, &mut out)?;
        print!("{out}");
        out.clear();
    }
    if wanted("wta-copies") || cfg.only.as_deref() == Some(copies::PUBLIC_ONLY) {
        report.wta_copies = copies::run(cfg, &mut out)?;
        print!("{out}");
        out.clear();
    }
    if wanted("in-loop") {
        report.in_loop = in_loop::run(cfg.quick, &mut out)?;
        print!("{out}");
        out.clear();
    }
    if wanted("memory") {
        let epochs = if cfg.quick { 12 } else { 40 };
        let iterations = if cfg.quick { 60 } else { 150 };
        let tight = Duration::from_millis(1);
        for (name, dynamics, n, m) in [
            ("recurring 60x10 (4 problems)", Dynamics::Recurring, 60, 10),
            ("drifting 60x10 (churn)", Dynamics::Drifting, 60, 10),
            ("drifting 100x5 (paper size)", Dynamics::Drifting, 100, 5),
        ] {
            let problems = sequence(dynamics, n, m, epochs, 42)?;
            let seq = run_sequence(name, &problems, iterations, tight, &mut out)?;
            print!("{out}");
            out.clear();
            report.sequences.push(seq);
        }
    }
    report.notes.extend(notes);
    report.notes.push(format!(
        "load average at the end: {}",
        benchkit::load_averages()
    ));
    for n in &report.notes {
        println!("note: {n}");
    }
    let json = serde_json::to_string_pretty(&report)?;
    if let Some(dir) = cfg.json.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    // Written aside and renamed, so that a failure never leaves half a report.
    let tmp = cfg.json.with_extension("json.partial");
    std::fs::write(&tmp, json).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &cfg.json)
        .with_context(|| format!("renaming {} to {}", tmp.display(), cfg.json.display()))?;
    println!("\nJSON report: {}", cfg.json.display());
    Ok(())
}

//! The `planner-proc` command line: `solve` (offline instances) and `bench`. The process mode on
//! the bus is [`crate::process`], started by the orchestrator as `orchestrator planner`.

use crate::instance::{self, Format};
use crate::solver::{self, Algorithm, CopySearch, Solution, SolveOptions};
use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// The planner: allocation of robots to goals (FIPS PSO, greedy, exact).
#[derive(Debug, Parser)]
#[command(name = "planner-proc", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Solve one instance file and print the answer.
    Solve(SolveArgs),
    /// Run the benchmark: print the table and write it as JSON.
    Bench(BenchArgs),
    /// Write a seeded weapon–target instance in the WTA text format (the public files'
    /// distribution: values 1..=100, p uniform in [0, 1)).
    GenerateWta(GenerateWtaArgs),
}

/// Arguments of `generate-wta`.
#[derive(Debug, clap::Args)]
pub struct GenerateWtaArgs {
    /// Weapons `m` (1 to 1000; with the targets at most 500 000 pairs, the largest public size,
    /// so that `solve` can read what this writes).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub weapons: u32,
    /// Targets `n` (1 to 1000).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub targets: u32,
    /// Uses per weapon `μ` (1 to 64).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub uses: u32,
    /// RNG seed (ChaCha8).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output file (default: stdout).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Solver choice on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AlgorithmArg {
    /// Fully informed PSO with repair and local search.
    Fips,
    /// Budget-aware maximum marginal return.
    Greedy,
    /// Branch and bound (small instances only).
    Exact,
}

impl From<AlgorithmArg> for Algorithm {
    fn from(a: AlgorithmArg) -> Self {
        match a {
            AlgorithmArg::Fips => Self::Fips,
            AlgorithmArg::Greedy => Self::Greedy,
            AlgorithmArg::Exact => Self::Exact,
        }
    }
}

/// Instance format on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// Detect from the content.
    Auto,
    /// JSON instance.
    Json,
    /// WTA text.
    Wta,
}

/// What `solve` does with weapon–target problems with copies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CopySearchArg {
    /// FIPS on the robots only.
    Off,
    /// The copy search only.
    Alone,
    /// The copy search and FIPS one after the other.
    Hybrid,
}

impl From<CopySearchArg> for CopySearch {
    fn from(a: CopySearchArg) -> Self {
        match a {
            CopySearchArg::Off => CopySearch::Off,
            CopySearchArg::Alone => CopySearch::Alone,
            CopySearchArg::Hybrid => CopySearch::Hybrid,
        }
    }
}

/// Arguments of `solve`.
#[derive(Debug, clap::Args)]
pub struct SolveArgs {
    /// Instance file (JSON or WTA text).
    #[arg(long)]
    pub instance: PathBuf,
    /// Solver.
    #[arg(long, value_enum, default_value_t = AlgorithmArg::Fips)]
    pub algorithm: AlgorithmArg,
    /// RNG seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Time limit of the search in milliseconds (at most a day, so that the deadline is an
    /// `Instant` the clock can hold).
    #[arg(long, default_value_t = 1000,
          value_parser = clap::value_parser!(u64).range(0..=86_400_000))]
    pub time_limit_ms: u64,
    /// Maximum PSO iterations.
    #[arg(long, default_value_t = u64::MAX)]
    pub max_iterations: u64,
    /// Stop after this many PSO iterations without improvement [default: never].
    #[arg(long)]
    pub stall_iterations: Option<u64>,
    /// No time limit (`--time-limit-ms` is ignored): the solve stops on its iterations only,
    /// as the in-loop planner's does in a lockstep run, so the answer does not depend on the
    /// machine's load.
    #[arg(long)]
    pub no_time_limit: bool,
    /// The time limit counts this thread's CPU time instead of wall time (for measurements on
    /// a shared machine).
    #[arg(long)]
    pub cpu_time: bool,
    /// Weapon–target problems with copies (robots of identical rows, the WTA files with
    /// μ > 1): `hybrid` runs the copy search and FIPS on the robots one after the other,
    /// `alone` the copy search only, `off` FIPS on the robots only. Other problems ignore it.
    #[arg(long, value_enum, default_value_t = CopySearchArg::Hybrid)]
    pub copy_search: CopySearchArg,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Instance format.
    #[arg(long, value_enum, default_value_t = FormatArg::Auto)]
    pub format: FormatArg,
}

/// Arguments of `bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Small time limits and a subset of the instances (for CI).
    #[arg(long)]
    pub quick: bool,
    /// Where to write the JSON report (its directory is created if missing).
    #[arg(long, default_value = "target/planner-bench.json")]
    pub json: PathBuf,
    /// Directory of the WTA instances.
    #[arg(long, default_value = "../shared/bench/wta")]
    pub wta_dir: PathBuf,
    /// Run only the families whose name contains this (e.g. `wta`, `small`, `memory`).
    #[arg(long)]
    pub only: Option<String>,
    /// Seeds (1..=N) of each run of the `wta-copies` family, whose answers move with the
    /// seed by several tenths of a percent.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=16))]
    pub seeds: u64,
}

/// Parses the process arguments and runs; errors go to stderr with a non-zero exit.
pub fn main() -> ExitCode {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .try_init();
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Runs a parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Solve(args) => solve_cmd(&args),
        Command::Bench(args) => {
            // Checked before the benchmark's minutes, not at their end.
            bus::user_files::prepare_file(&args.json)
                .with_context(|| format!("--json {}", args.json.display()))?;
            crate::bench::run(&crate::bench::BenchConfig {
                quick: args.quick,
                json: args.json,
                wta_dir: args.wta_dir,
                only: args.only,
                seeds: args.seeds,
            })
        }
        Command::GenerateWta(args) => generate_wta_cmd(&args),
    }
}

fn generate_wta_cmd(args: &GenerateWtaArgs) -> anyhow::Result<()> {
    const MAX_GENERATED_PAIRS: u32 = 500_000;
    if args.weapons * args.targets > MAX_GENERATED_PAIRS {
        anyhow::bail!(
            "--weapons {} --targets {}: {} pairs, at most {MAX_GENERATED_PAIRS} allowed",
            args.weapons,
            args.targets,
            args.weapons * args.targets
        );
    }
    let text = crate::generate::WtaInstance::random(
        args.weapons as usize,
        args.targets as usize,
        args.uses as usize,
        args.seed,
    )
    .to_text();
    match &args.out {
        Some(path) => {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?
        }
        None => std::io::stdout()
            .lock()
            .write_all(text.as_bytes())
            .context("writing the instance")?,
    }
    Ok(())
}

fn solve_cmd(args: &SolveArgs) -> anyhow::Result<()> {
    let format = match args.format {
        FormatArg::Auto => Format::Auto,
        FormatArg::Json => Format::Json,
        FormatArg::Wta => Format::Wta,
    };
    let problem = instance::load(&args.instance, format)
        .with_context(|| format!("instance {}", args.instance.display()))?;
    let opts = SolveOptions {
        algorithm: args.algorithm.into(),
        seed: args.seed,
        time_limit: (!args.no_time_limit).then(|| Duration::from_millis(args.time_limit_ms)),
        max_iterations: args.max_iterations,
        stall_iterations: args.stall_iterations.map(|s| s.max(1)),
        cpu_time: args.cpu_time,
        copies: args.copy_search.into(),
        ..SolveOptions::default()
    };
    let solution = solver::solve(&problem, &opts)
        .with_context(|| format!("solving {}", args.instance.display()))?;
    let text = if args.json {
        serde_json::to_string(&solution_json(&solution))? + "\n"
    } else {
        summary(&problem, &solution)
    };
    // One write, so that a failure leaves nothing half-printed.
    std::io::stdout()
        .lock()
        .write_all(text.as_bytes())
        .context("writing the result")?;
    Ok(())
}

/// The `--json` object of `solve`.
pub fn solution_json(s: &Solution) -> serde_json::Value {
    serde_json::json!({
        "algorithm": s.algorithm,
        "objective": s.objective,
        "residual": s.residual,
        "upper_bound": s.upper_bound,
        "assignment": s.assignment,
        "cost": s.cost,
        "feasible": s.feasible,
        "elapsed_ms": s.elapsed.as_secs_f64() * 1e3,
        "iterations": s.iterations,
    })
}

fn summary(problem: &crate::model::Problem, s: &Solution) -> String {
    let assigned = s.assignment.iter().filter(|a| a.is_some()).count();
    let gap = if s.upper_bound > 0.0 {
        100.0 * (s.upper_bound - s.objective) / s.upper_bound
    } else {
        0.0
    };
    let budget = problem
        .budget()
        .map_or("no budget".to_string(), |b| format!("budget {b}"));
    format!(
        "{alg}: W = {w:.6} (residual {r:.6} of {t:.6}), upper bound {ub:.6} (gap {gap:.4} %){proved}\n\
         {assigned} of {n} robots assigned to {m} goals, cost {c:.6} ({budget}), {feas}\n\
         {it} iterations in {ms:.1} ms\n",
        alg = s.algorithm,
        w = s.objective,
        r = s.residual,
        t = problem.total_weight(),
        ub = s.upper_bound,
        proved = if s.proved_optimal {
            ", proved optimal"
        } else {
            ""
        },
        n = problem.robots(),
        m = problem.goals(),
        c = s.cost,
        feas = if s.feasible { "feasible" } else { "INFEASIBLE" },
        it = s.iterations,
        ms = s.elapsed.as_secs_f64() * 1e3,
    )
}

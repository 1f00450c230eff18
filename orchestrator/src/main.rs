//! `orchestrator`: runs swarms. `orchestrator run` is the paper's experiment on the embedded
//! default scenario; the hidden `robot` subcommand is what every robot process runs.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};
use orchestrator::run::{ClockMode, PlannerChoice, RunConfig};
use orchestrator::scenario::Scenario;

#[derive(Parser)]
#[command(
    version,
    about = "Multi-process swarm runtime: robots, Analyzer and planner on iceoryx2"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a swarm: every robot its own process, the world simulated here.
    Run(RunArgs),
    /// One robot process (started by `run`; not meant to be called by hand).
    #[command(hide = true)]
    Robot(robot_proc::process::RobotArgs),
    /// The Analyzer process (started by `run`).
    #[command(hide = true)]
    Analyzer(analyzer_proc::process::AnalyzerArgs),
    /// The planner process (started by `run`).
    #[command(hide = true)]
    Planner(planner_proc::process::PlannerArgs),
    /// Bus latency between processes, side by side with raw iceoryx2, Unix sockets and TCP.
    BenchBus(orchestrator::bench_bus::BenchArgs),
    /// One peer process of `bench-bus` (started by it; not meant to be called by hand).
    #[command(hide = true)]
    BenchPeer(orchestrator::bench_bus::PeerArgs),
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (TOML); default: the paper's experiment, embedded.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Number of robots (overrides the scenario; types keep their shares).
    #[arg(long)]
    robots: Option<u32>,
    /// Number of ticks (overrides the scenario).
    #[arg(long)]
    ticks: Option<u32>,
    /// Seed (overrides the scenario).
    #[arg(long)]
    seed: Option<u64>,
    /// Output directory [default: runs/<scenario name>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// How the clock advances.
    #[arg(long, value_enum, default_value = "lockstep")]
    clock: ClockMode,
    /// Who allocates robots to fires: the planner process (fips = with Q-learning memory,
    /// fips-nomem, greedy) or nobody (nearest: each robot takes the nearest fire it saw).
    #[arg(long, value_enum, default_value = "fips")]
    planner: PlannerChoice,
    /// Lockstep: a robot that has not answered a tick within this bound is counted as missed.
    #[arg(long, default_value_t = 1000)]
    tick_timeout_ms: u64,
    /// How long the robots may take to start and connect.
    #[arg(long, default_value_t = 60)]
    startup_timeout_s: u64,
    /// Never draw a progress bar.
    #[arg(long)]
    quiet: bool,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => {
            bus::logging::init("info");
            run(args)
        }
        Command::BenchBus(args) => {
            bus::logging::init("warn");
            orchestrator::bench_bus::run(&args).context("bench-bus failed")?;
            Ok(())
        }
        Command::BenchPeer(args) => {
            bus::logging::init("warn");
            orchestrator::bench_bus::peer(&args)
                .with_context(|| format!("bench peer {}", args.index))
        }
        Command::Robot(args) => {
            bus::logging::init("warn");
            robot_proc::process::run(&args).with_context(|| format!("robot {}", args.id))
        }
        Command::Analyzer(args) => {
            bus::logging::init("warn");
            analyzer_proc::process::run(&args).context("analyzer")
        }
        Command::Planner(args) => {
            bus::logging::init("warn");
            planner_proc::process::run(&args).context("planner")
        }
    }
}

fn run(args: RunArgs) -> anyhow::Result<()> {
    let scenario = match &args.scenario {
        Some(path) => Scenario::from_path(path)?,
        None => Scenario::paper()?,
    };
    let scenario = scenario.with_overrides(args.robots, args.ticks, args.seed)?;
    scenario.validate_capacity(&orchestrator::run::bus_capacity())?;
    let out_dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(scenario.name()));
    if args.tick_timeout_ms == 0 {
        bail!("--tick-timeout-ms must be at least 1");
    }
    let config = RunConfig {
        scenario,
        out_dir: out_dir.clone(),
        clock: args.clock,
        planner: args.planner,
        tick_timeout: Duration::from_millis(args.tick_timeout_ms),
        startup_timeout: Duration::from_secs(args.startup_timeout_s),
        exe: std::env::current_exe().context("cannot find the orchestrator's own executable")?,
        progress: !args.quiet,
    };
    let report = orchestrator::run::run(&config).context("swarm run failed")?;
    println!(
        "{} — {} robots, {} ticks ({} clock, {} policy) in {:.2} s: {:.0} ticks/s, tick p50 {:.3} ms p99 {:.3} ms",
        report.scenario,
        report.robots,
        report.ticks,
        report.clock,
        report.policy,
        report.wall_s,
        report.ticks_per_s,
        report.tick_ms.p50,
        report.tick_ms.p99
    );
    println!(
        "damage {:.2} vs baseline {:.2}: prevented {:.1} %; fires removed {}/{}; missed robot-ticks {}; rejected {}, dropped {}",
        report.damage,
        report.baseline_damage,
        100.0 * report.prevented_fraction,
        report.fires_removed,
        report.threats.len(),
        report.bus.missed_ticks,
        report.bus.rejected,
        report.bus.dropped
    );
    println!(
        "leftovers: {} processes, {} shm files — results in {}",
        report.leftovers.processes,
        report.leftovers.shm_files,
        out_dir.display()
    );
    if report.interrupted {
        bail!("interrupted at tick {}", report.ticks);
    }
    Ok(())
}

//! `orchestrator`: runs swarms. `orchestrator run` is the paper's experiment on the embedded
//! default scenario; the hidden `robot` subcommand is what every robot process runs.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};
use orchestrator::bench::compare::{CompareConfig, Contender};
use orchestrator::config::{ClockMode, PlannerChoice, RunConfig};
use orchestrator::faults::{Corrupt, Fault, FaultPlan, Restart, RestartPolicy, Resume};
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
    /// Run fips, fips-nomem, greedy, nearest and no robots on the same seeds; print the table.
    Compare(CompareArgs),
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
    BenchBus(orchestrator::bench::bus::BenchArgs),
    /// One peer process of `bench-bus` (started by it; not meant to be called by hand).
    #[command(hide = true)]
    BenchPeer(orchestrator::bench::bus::PeerArgs),
    /// Faults: prevented damage with --chaos against the same seed without faults, and
    /// detection time per kind of fault; print the table.
    BenchFaults(BenchFaultsArgs),
}

/// Which scenario, with overrides.
#[derive(clap::Args)]
struct ScenarioArgs {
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
}

impl ScenarioArgs {
    fn load(&self) -> anyhow::Result<Scenario> {
        let scenario = match &self.scenario {
            Some(path) => Scenario::from_path(path)?,
            None => Scenario::paper()?,
        };
        let scenario = scenario.with_overrides(self.robots, self.ticks, self.seed)?;
        scenario.validate_capacity(&orchestrator::config::bus_capacity())?;
        Ok(scenario)
    }
}

/// How processes are run and waited for.
#[derive(clap::Args)]
struct ProcessArgs {
    /// Lockstep: a process that has not answered a tick within this bound is counted as missed.
    #[arg(long, default_value_t = 1000)]
    tick_timeout_ms: u64,
    /// How long the processes may take to start and connect.
    #[arg(long, default_value_t = 60)]
    startup_timeout_s: u64,
    /// PSO iterations per planning epoch (the planner stops on iterations, not on time, so
    /// that a run is deterministic).
    #[arg(long, default_value_t = 12)]
    planner_iterations: u64,
    /// When a dead Analyzer or planner is started again.
    #[arg(long, value_enum, default_value = "on-failure")]
    restart: RestartPolicy,
    /// Restarts allowed per process over a run.
    #[arg(long, default_value_t = 3)]
    max_restarts: u32,
    /// Wait before the first restart, milliseconds; doubled for each further one.
    #[arg(long, default_value_t = 20)]
    restart_backoff_ms: u64,
}

impl ProcessArgs {
    fn config(&self, scenario: Scenario, out_dir: PathBuf) -> anyhow::Result<RunConfig> {
        if self.tick_timeout_ms == 0 {
            bail!("--tick-timeout-ms must be at least 1");
        }
        Ok(RunConfig {
            scenario,
            out_dir,
            clock: ClockMode::Lockstep,
            planner: PlannerChoice::Fips,
            planner_iterations: self.planner_iterations.max(1),
            faults: FaultPlan::default(),
            restart: Restart {
                policy: self.restart,
                max_restarts: self.max_restarts,
                backoff: Duration::from_millis(self.restart_backoff_ms),
            },
            tick_timeout: Duration::from_millis(self.tick_timeout_ms),
            startup_timeout: Duration::from_secs(self.startup_timeout_s),
            exe: std::env::current_exe()
                .context("cannot find the orchestrator's own executable")?,
            progress: false,
        })
    }
}

#[derive(clap::Args)]
struct RunArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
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
    #[command(flatten)]
    process: ProcessArgs,
    /// Inject a fault: TARGET@TICK[:SIGNAL], TARGET = robot:<id> | analyzer | planner |
    /// orchestrator, SIGNAL = KILL (default) | TERM | STOP. Repeatable.
    #[arg(long = "kill", value_name = "TARGET@TICK[:SIGNAL]")]
    kills: Vec<Fault>,
    /// Send SIGCONT to a stopped process: TARGET@TICK. Repeatable.
    #[arg(long = "resume", value_name = "TARGET@TICK")]
    resumes: Vec<Resume>,
    /// Publish a malformed sample: KIND@TICK, KIND = problem | assignment | stale-assignment |
    /// report. Receivers must reject and count it and keep running. Repeatable.
    #[arg(long = "corrupt", value_name = "KIND@TICK")]
    corruptions: Vec<Corrupt>,
    /// Ticks `FROM..TO` in which `--chaos` kills [default: the middle 80 % of the run].
    #[arg(long, value_name = "FROM..TO")]
    chaos_window: Option<String>,
    /// SIGKILL this fraction of the robots at seeded random ticks.
    #[arg(long, value_name = "FRACTION")]
    chaos: Option<f64>,
    /// Never draw a progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(clap::Args)]
struct CompareArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Seeds per policy: the scenario's seed and the ones after it.
    #[arg(long, default_value_t = 5)]
    seeds: u32,
    /// Output directory [default: runs/<scenario name>-compare].
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    process: ProcessArgs,
}

#[derive(clap::Args)]
// The faults' runs wait out a hang for one tick timeout each: a shorter default keeps them short.
#[command(mut_arg("tick_timeout_ms", |a| a.default_value("300")))]
struct BenchFaultsArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Seeds: the scenario's seed and the ones after it [default: 3, 1 with --quick].
    #[arg(long)]
    seeds: Option<u32>,
    /// Output directory [default: runs/<scenario name>-bench-faults, with --quick
    /// runs/<scenario name>-bench-faults-quick].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Where the JSON goes [default: <out>/bench-faults.json].
    #[arg(long)]
    json: Option<PathBuf>,
    /// Fraction of the robots the chaos runs SIGKILL.
    #[arg(long, default_value_t = 0.3)]
    chaos: f64,
    /// Faults of each kind per fault run [default: 3, 2 with --quick].
    #[arg(long)]
    per_kind: Option<u32>,
    /// A short check: 20 robots, 600 ticks, 1 seed (unless given).
    #[arg(long)]
    quick: bool,
    #[command(flatten)]
    process: ProcessArgs,
}

/// A child process's ending as its exit status.
fn child_exit(ending: anyhow::Result<bus::Ending>) -> anyhow::Result<ExitCode> {
    Ok(ExitCode::from(ending?.exit_code()))
}

fn main() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => {
            bus::logging::init("info");
            run(args).map(|()| ExitCode::SUCCESS)
        }
        Command::Compare(args) => {
            bus::logging::init("warn");
            compare(args).map(|()| ExitCode::SUCCESS)
        }
        Command::BenchBus(args) => {
            bus::logging::init("warn");
            orchestrator::bench::bus::run(&args).context("bench-bus failed")?;
            Ok(ExitCode::SUCCESS)
        }
        Command::BenchFaults(args) => {
            bus::logging::init("warn");
            bench_faults(args).map(|()| ExitCode::SUCCESS)
        }
        Command::BenchPeer(args) => {
            bus::logging::init("warn");
            orchestrator::bench::bus::peer(&args)
                .with_context(|| format!("bench peer {}", args.index))
                .map(|()| ExitCode::SUCCESS)
        }
        Command::Robot(args) => {
            bus::logging::init(bus::logging::CHILD_DEFAULT);
            child_exit(
                robot_proc::process::run(&args).with_context(|| format!("robot {}", args.id)),
            )
        }
        Command::Analyzer(args) => {
            bus::logging::init(bus::logging::CHILD_DEFAULT);
            child_exit(analyzer_proc::process::run(&args).context("analyzer"))
        }
        Command::Planner(args) => {
            bus::logging::init(bus::logging::CHILD_DEFAULT);
            child_exit(planner_proc::process::run(&args).context("planner"))
        }
    }
}

fn run(args: RunArgs) -> anyhow::Result<()> {
    let scenario = args.scenario.load()?;
    let out_dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(scenario.name()));
    let mut faults = FaultPlan {
        faults: args.kills,
        resumes: args.resumes,
        corruptions: args.corruptions,
    };
    if let Some(fraction) = args.chaos {
        if !(0.0..=1.0).contains(&fraction) {
            bail!("--chaos must be a fraction in [0, 1], got {fraction}");
        }
        let window = match &args.chaos_window {
            Some(w) => parse_window(w, scenario.ticks())?,
            None => FaultPlan::chaos_window(scenario.ticks()),
        };
        faults = faults.with_chaos(fraction, scenario.fleet().count, window, scenario.seed());
    }
    faults
        .check(
            scenario.fleet().count,
            args.planner != PlannerChoice::Nearest,
        )
        .map_err(|e| anyhow::anyhow!("--kill/--resume: {e}"))?;
    let config = RunConfig {
        clock: args.clock,
        planner: args.planner,
        progress: !args.quiet,
        faults,
        ..args.process.config(scenario, out_dir.clone())?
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
    for f in &report.faults {
        println!(
            "fault {} {} at tick {} (pid {}): detected at {} ({}), recovered at {}",
            f.signal,
            f.target,
            f.tick,
            f.pid,
            f.detected_tick.map_or("-".into(), |t| t.to_string()),
            f.detect_ms.map_or("-".into(), |ms| format!("{ms:.1} ms")),
            f.recovered_tick.map_or("-".into(), |t| t.to_string()),
        );
    }
    if !report.faults.is_empty() {
        println!(
            "goals lost {}, restarts {}",
            report.goals_lost, report.restarts
        );
    }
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

fn compare(args: CompareArgs) -> anyhow::Result<()> {
    let scenario = args.scenario.load()?;
    if args.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let out_dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-compare", scenario.name())));
    let config = CompareConfig {
        base: args.process.config(scenario.clone(), out_dir.clone())?,
        scenario,
        seeds: args.seeds,
        contenders: Contender::all(),
        out_dir: out_dir.clone(),
    };
    let comparison = orchestrator::bench::compare::compare(&config, |policy, seed, report| {
        eprintln!(
            "{policy:>10} seed {seed}: prevented {:.3}, fires removed {}/{}, {:.1} s",
            report.prevented_fraction,
            report.fires_removed,
            report.threats.len(),
            report.wall_s
        );
    })
    .context("comparison failed")?;
    print!("{}", orchestrator::bench::compare::table(&comparison));
    println!("results in {}", out_dir.display());
    Ok(())
}

fn bench_faults(args: BenchFaultsArgs) -> anyhow::Result<()> {
    let mut scenario = args.scenario.load()?;
    if args.quick {
        let robots = args
            .scenario
            .robots
            .is_none()
            .then(|| scenario.fleet().count.min(20));
        let ticks = args
            .scenario
            .ticks
            .is_none()
            .then(|| scenario.ticks().min(600));
        scenario = scenario.with_overrides(robots, ticks, None)?;
    }
    let out_dir = args.out.unwrap_or_else(|| {
        let quick = if args.quick { "-quick" } else { "" };
        PathBuf::from("runs").join(format!("{}-bench-faults{quick}", scenario.name()))
    });
    let config = orchestrator::bench::faults::BenchFaultsConfig {
        base: args.process.config(scenario.clone(), out_dir.clone())?,
        seeds: args.seeds.unwrap_or(if args.quick { 1 } else { 3 }),
        per_kind: args.per_kind.unwrap_or(if args.quick { 2 } else { 3 }),
        chaos: args.chaos,
        json: args
            .json
            .unwrap_or_else(|| out_dir.join("bench-faults.json")),
        out_dir: out_dir.clone(),
        scenario,
    };
    let bench = orchestrator::bench::faults::bench(&config, |r| {
        eprintln!(
            "{:>6} seed {}: {} faults, {} detected, {} recovered, goals lost {}, restarts {}, prevented {:.3}, {:.1} s",
            r.run, r.seed, r.faults, r.detected, r.recovered, r.goals_lost, r.restarts, r.prevented, r.wall_s
        );
    })
    .context("bench-faults failed")?;
    print!("{}", orchestrator::bench::faults::table(&bench));
    println!(
        "results in {} and {}",
        out_dir.display(),
        config.json.display()
    );
    Ok(())
}

/// `FROM..TO` as a tick range inside a run of `ticks`.
fn parse_window(text: &str, ticks: u32) -> anyhow::Result<std::ops::Range<u32>> {
    let (from, to) = text
        .split_once("..")
        .ok_or_else(|| anyhow::anyhow!("--chaos-window `{text}`: expected FROM..TO"))?;
    let from: u32 = from
        .parse()
        .with_context(|| format!("--chaos-window `{text}`: FROM"))?;
    let to: u32 = to
        .parse()
        .with_context(|| format!("--chaos-window `{text}`: TO"))?;
    if from >= to || to > ticks {
        bail!("--chaos-window `{text}`: needs FROM < TO <= {ticks} (the run's ticks)");
    }
    Ok(from..to)
}

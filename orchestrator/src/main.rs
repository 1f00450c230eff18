//! `orchestrator`: runs swarms. `orchestrator run` is the paper's experiment on the embedded
//! default scenario; the hidden `robot` subcommand is what every robot process runs.

use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};
use orchestrator::bench::compare::{CompareConfig, Contender};
use orchestrator::config::{
    CbbaLearning, CbbaOptions, ClockMode, PlannerChoice, PlanningScheduling, RobotScheduling,
    RunConfig, limits,
};
use orchestrator::faults::{Corrupt, Fault, FaultPlan, Restart, RestartPolicy, Resume, RunShape};
use orchestrator::scenario::{MAX_TICKS, Scenario};

/// Input refused before anything is spawned or written: exit status 2, as for clap's own
/// usage errors.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct BadInput(String);

fn bad(reason: impl Display) -> anyhow::Error {
    BadInput(reason.to_string()).into()
}

/// A fraction in [0, 1] (`--chaos`).
fn fraction(text: &str) -> Result<f64, String> {
    let v: f64 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is not a fraction in [0, 1]"))
    }
}

/// A distance in (0, [`limits::COMM_RANGE_M`]] metres (`--comm-range`).
fn metres(text: &str) -> Result<f64, String> {
    let v: f64 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    CbbaOptions::check_comm_range(v)
}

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
    /// Run fips, fips-nomem, greedy, cbba, nearest and no robots on the same seeds; print the
    /// table.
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
    /// A host agent: joins a run's orchestrator over Zenoh and runs the robots it is given.
    Host(orchestrator::host::HostArgs),
    /// The recorder process (started by `run --record` or `--live`).
    #[command(hide = true)]
    Recorder(recorder_proc::RecorderArgs),
    /// Replay a recording (`run --record`): `--check` runs it again and compares message by
    /// message; `--planner P` replays its robot reports into a fresh Analyzer and planner P.
    Replay(ReplayArgs),
    /// Recording overhead: runs with and without `--record`, in turns; tick p50 and file size.
    BenchRecord(BenchRecordCli),
    /// Bus latency between processes, side by side with raw iceoryx2, Unix sockets and TCP.
    BenchBus(orchestrator::bench::bus::BenchArgs),
    /// One peer process of `bench-bus` (started by it; not meant to be called by hand).
    #[command(hide = true)]
    BenchPeer(orchestrator::bench::bus::PeerArgs),
    /// Faults: prevented damage with --chaos against the same seed without faults, and
    /// detection time per kind of fault; print the table.
    BenchFaults(BenchFaultsArgs),
    /// Swarm sizes side by side (100 and 1000 robots by default): ticks/s, tick p50/p99,
    /// start-up, robot RSS/PSS and CPU per tick; print the table.
    BenchScale(BenchScaleArgs),
    /// This binary against another (`--baseline`), their swarms started together in each
    /// round so that both see the same moments of the machine; print the table and the
    /// medians of the ratios.
    BenchAb(BenchAbArgs),
    /// What each CPU gives a realtime loop: one pinned thread per CPU reads the clock and
    /// counts the gaps (interrupts, other tasks, a host not running the virtual CPU); print
    /// the table. Run it alone.
    BenchCpus(BenchCpusArgs),
    /// The lockstep's wake-up protocol alone: one wake-up per tick for all members, each
    /// writing to its own pages and counting itself in, members as processes and as threads
    /// side by side; print the table. The floor under bench-scale's robot CPU per tick.
    BenchWakeups(BenchWakeupsArgs),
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
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_TICKS)))]
    ticks: Option<u32>,
    /// Seed (overrides the scenario).
    #[arg(long)]
    seed: Option<u64>,
}

impl ScenarioArgs {
    fn load(&self) -> anyhow::Result<Scenario> {
        let scenario = match &self.scenario {
            Some(path) => Scenario::from_path(path).map_err(bad)?,
            None => Scenario::paper()?,
        };
        let scenario = scenario
            .with_overrides(self.robots, self.ticks, self.seed)
            .map_err(bad)?;
        scenario
            .validate_capacity(&orchestrator::config::bus_capacity())
            .map_err(bad)?;
        Ok(scenario)
    }
}

/// How processes are run and waited for.
#[derive(clap::Args)]
struct ProcessArgs {
    /// Lockstep: a process that has not answered a tick within this bound is counted as missed.
    #[arg(long, default_value_t = 1000,
          value_parser = clap::value_parser!(u64).range(1..=limits::TICK_TIMEOUT_MS))]
    tick_timeout_ms: u64,
    /// How long the processes may take to start and connect.
    #[arg(long, default_value_t = 60,
          value_parser = clap::value_parser!(u64).range(1..=limits::STARTUP_TIMEOUT_S))]
    startup_timeout_s: u64,
    /// PSO iterations per planning epoch (the planner stops on iterations, not on time, so
    /// that a run is deterministic).
    #[arg(long, default_value_t = 12,
          value_parser = clap::value_parser!(u64).range(1..=limits::PLANNER_ITERATIONS))]
    planner_iterations: u64,
    /// When a dead Analyzer or planner is started again.
    #[arg(long, value_enum, default_value = "on-failure")]
    restart: RestartPolicy,
    /// Restarts allowed per process over a run.
    #[arg(long, default_value_t = 3,
          value_parser = clap::value_parser!(u32).range(0..=i64::from(limits::MAX_RESTARTS)))]
    max_restarts: u32,
    /// Wait before the first restart, milliseconds; doubled for each further one.
    #[arg(long, default_value_t = 20,
          value_parser = clap::value_parser!(u64).range(0..=limits::RESTART_BACKOFF_MS))]
    restart_backoff_ms: u64,
    /// How the robot processes are scheduled [default: batch under the lockstep clock, normal
    /// under the realtime clock, where a robot must answer within its period].
    #[arg(long, value_enum)]
    robot_scheduling: Option<RobotScheduling>,
    /// How the Analyzer and the planner are scheduled [default: normal under the lockstep
    /// clock, whose ticks wait for them; idle under the realtime clock, where robots must
    /// answer within their period and nobody waits for a plan].
    #[arg(long, value_enum)]
    planning_scheduling: Option<PlanningScheduling>,
    /// Robots hosted by one robot process: one wake-up and one set of bus ports for K
    /// controllers, each robot keeping its own controller, stream and report. For swarms
    /// beyond a machine's process budget (the bus holds 2048 robot processes); a fault on one
    /// robot takes its whole process.
    #[arg(long, value_name = "K", default_value_t = 1,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(orchestrator::config::MAX_ROBOTS_PER_PROCESS)))]
    robots_per_process: u32,
    /// CBBA: robots farther apart than this hear nothing from each other, metres [default:
    /// unlimited]. Consensus then runs over multi-hop neighbourhoods.
    #[arg(long, value_name = "METRES", value_parser = metres)]
    comm_range: Option<f64>,
    /// CBBA: whose suppression outcomes a robot learns its quality from: its own, or also
    /// those of the robots of its type it hears.
    #[arg(long, value_enum, default_value = "own")]
    cbba_learning: CbbaLearning,
}

impl ProcessArgs {
    fn config(&self, scenario: Scenario, out_dir: PathBuf) -> anyhow::Result<RunConfig> {
        Ok(RunConfig {
            scenario,
            out_dir,
            clock: ClockMode::Lockstep,
            planner: PlannerChoice::Fips,
            planner_iterations: self.planner_iterations,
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
            remote: None,
            robot_scheduling: self.robot_scheduling.unwrap_or(RobotScheduling::Batch),
            planning_scheduling: self
                .planning_scheduling
                .unwrap_or(PlanningScheduling::Normal),
            robots_per_process: self.robots_per_process,
            record: None,
            live: None,
            cbba: CbbaOptions {
                comm_range: self.comm_range,
                learning: self.cbba_learning,
            },
            planner_problems: None,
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
    /// fips-nomem, greedy), the robots among themselves (cbba: no Analyzer, no planner), or
    /// nobody (nearest: each robot takes the nearest fire it saw).
    #[arg(long, value_enum, default_value = "fips")]
    planner: PlannerChoice,
    #[command(flatten)]
    process: ProcessArgs,
    /// Inject a fault: TARGET@TICK[:SIGNAL], TARGET = robot:<id> | analyzer | planner |
    /// recorder | orchestrator, SIGNAL = KILL (default) | TERM | STOP. Repeatable.
    #[arg(long = "kill", value_name = "TARGET@TICK[:SIGNAL]")]
    kills: Vec<Fault>,
    /// Send SIGCONT to a stopped process: TARGET@TICK. Repeatable.
    #[arg(long = "resume", value_name = "TARGET@TICK")]
    resumes: Vec<Resume>,
    /// Publish a malformed sample: KIND@TICK, KIND = problem | assignment | stale-assignment |
    /// future-assignment | mismatched-assignment | future-problem | report. Receivers must reject and count it
    /// and keep running. Repeatable.
    #[arg(long = "corrupt", value_name = "KIND@TICK")]
    corruptions: Vec<Corrupt>,
    /// Ticks `FROM..TO` in which `--chaos` kills [default: the middle 80 % of the run].
    #[arg(long, value_name = "FROM..TO")]
    chaos_window: Option<String>,
    /// SIGKILL this fraction of the robots at seeded random ticks.
    #[arg(long, value_name = "FRACTION", value_parser = fraction)]
    chaos: Option<f64>,
    /// Never draw a progress bar.
    #[arg(long)]
    quiet: bool,
    /// Listen on this Zenoh endpoint (e.g. `tcp/0.0.0.0:7447`) for the hosts of `--remote`.
    #[arg(long, value_name = "ENDPOINT", requires_all = ["remote", "secret_file"])]
    listen: Option<String>,
    /// A host that runs robots: NAME:COUNT gives host NAME (its agent's `--name`) the last
    /// COUNT robot ids (several hosts take the last ids in the order given). Repeatable.
    #[arg(long = "remote", value_name = "NAME:COUNT", requires_all = ["listen", "secret_file"])]
    remote: Vec<orchestrator::remote::RemoteHost>,
    /// File whose first line is the run's secret; hosts must prove the same one.
    #[arg(long, value_name = "FILE", requires_all = ["listen", "remote"])]
    secret_file: Option<PathBuf>,
    /// Record every bus sample and the world of every tick into an MCAP file [default:
    /// <out>/run.mcap]; open it in Foxglove, Lichtblick or Rerun.
    #[arg(long, value_name = "FILE", num_args = 0..=1)]
    record: Option<Option<PathBuf>>,
    /// Serve the live view (Foxglove WebSocket protocol) while the run goes on [default:
    /// 127.0.0.1:8765; port 0: any free port].
    #[arg(long, value_name = "ADDR", num_args = 0..=1)]
    live: Option<Option<std::net::SocketAddr>>,
    /// The planner writes each problem it solves into DIR as a JSON instance
    /// (`epoch-NNNNNN.json`, solved with the scenario's seed + epoch), for replay and
    /// profiling with `planner-proc solve --instance`. The files are written after each answer
    /// is sent; at 10 000 robots they take a few MiB each.
    #[arg(long, value_name = "DIR")]
    planner_problems: Option<PathBuf>,
}

#[derive(clap::Args)]
struct BenchRecordCli {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    process: ProcessArgs,
    #[command(flatten)]
    bench: orchestrator::bench::record::BenchRecordArgs,
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("mode").required(true).args(["check", "planner"])))]
struct ReplayArgs {
    /// The recording (MCAP, from `run --record`).
    file: PathBuf,
    /// Run the recorded run again from its metadata and compare it message by message: exit 0
    /// if identical, 1 at the first difference.
    #[arg(long, conflicts_with = "planner")]
    check: bool,
    /// Open loop: the recorded robot reports into a fresh Analyzer and this planner.
    #[arg(long, value_enum)]
    planner: Option<planner_proc::process::Policy>,
    /// Where `--check`'s run and `--planner`'s replay.json go [default: next to FILE,
    /// <FILE stem>-replay].
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(clap::Args)]
struct CompareArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Seeds per policy: the scenario's seed and the ones after it.
    #[arg(long, default_value_t = 5,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(limits::SEEDS)))]
    seeds: u32,
    /// Output directory [default: runs/<scenario name>-compare].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Only these contenders, comma-separated (fips, fips-nomem, greedy, cbba, nearest,
    /// no-robots) [default: all].
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    policies: Vec<String>,
    /// SIGKILL this fraction of the robots in every run, at seeded random ticks (as `run
    /// --chaos`): every policy loses the same robots at the same ticks of a seed.
    #[arg(long, value_parser = fraction)]
    chaos: Option<f64>,
    /// Ticks FROM..TO the chaos kills fall in [default: the middle 80 % of the run].
    #[arg(long, value_name = "FROM..TO", requires = "chaos")]
    chaos_window: Option<String>,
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
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(limits::SEEDS)))]
    seeds: Option<u32>,
    /// Output directory [default: runs/<scenario name>-bench-faults, with --quick
    /// runs/<scenario name>-bench-faults-quick].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Where the JSON goes [default: <out>/bench-faults.json].
    #[arg(long)]
    json: Option<PathBuf>,
    /// Fraction of the robots the chaos runs SIGKILL.
    #[arg(long, default_value_t = 0.3, value_parser = fraction)]
    chaos: f64,
    /// Faults of each kind per fault run [default: 3, 2 with --quick].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(limits::PER_KIND)))]
    per_kind: Option<u32>,
    /// A short check: 20 robots, 600 ticks, 1 seed (unless given).
    #[arg(long)]
    quick: bool,
    #[command(flatten)]
    process: ProcessArgs,
}

/// The log filter of `run` and `host` when RUST_LOG is unset: ours at info, Zenoh's from
/// warnings up, except its note that gossip is off (on purpose: a run talks to the endpoint it
/// was given only).
const ZENOH_QUIET: &str = "info,zenoh=warn,zenoh::net::routing::hat::peer=error";

#[derive(clap::Args)]
struct BenchScaleArgs {
    /// Scenario file (TOML); default: the paper's experiment, embedded.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Swarm sizes, comma-separated, each `N` (robots, one per process) or `N/K` (K robots
    /// per process); the first is the one the others are compared with.
    #[arg(long, value_delimiter = ',', default_value = "100,1000")]
    sizes: Vec<orchestrator::bench::scale::SwarmShape>,
    /// Ticks per run.
    #[arg(long, default_value_t = 200,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_TICKS)))]
    ticks: u32,
    /// Seed (overrides the scenario).
    #[arg(long)]
    seed: Option<u64>,
    /// Runs per size (the sizes take turns).
    #[arg(long, default_value_t = 1,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(limits::ROUNDS)))]
    rounds: u32,
    /// Output directory [default: runs/<scenario name>-bench-scale]; the JSON goes to
    /// <out>/bench-scale.json.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    process: ProcessArgs,
}

#[derive(clap::Args)]
struct BenchAbArgs {
    /// The binary to compare with (an `orchestrator` built from another commit).
    #[arg(long)]
    baseline: PathBuf,
    /// Scenario file (TOML); default: the paper's experiment, embedded.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Robots of each of the two swarms (both run at once: 500 make 1000 robot processes).
    #[arg(long, default_value_t = 500)]
    robots: u32,
    /// Ticks per run.
    #[arg(long, default_value_t = 600,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_TICKS)))]
    ticks: u32,
    /// Seed (overrides the scenario).
    #[arg(long)]
    seed: Option<u64>,
    /// Rounds; each starts both swarms together, the first started alternating.
    #[arg(long, default_value_t = 4,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(limits::ROUNDS)))]
    rounds: u32,
    /// Output directory [default: runs/bench-ab]; the JSON goes to <out>/bench-ab.json.
    #[arg(long)]
    out: Option<PathBuf>,
    /// More `run` options for both sides, after `--` (e.g. `-- --robots-per-process 10`);
    /// both runs check them, and a refusal stops the bench with the run's message.
    #[arg(last = true)]
    run_args: Vec<std::ffi::OsString>,
}

#[derive(clap::Args)]
struct BenchCpusArgs {
    /// How long each CPU is watched, seconds.
    #[arg(long, default_value_t = 10,
          value_parser = clap::value_parser!(u64).range(1..=limits::BENCH_CPUS_S))]
    seconds: u64,
    /// Also write the results to this JSON file.
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(clap::Args)]
struct BenchWakeupsArgs {
    /// Members woken every tick, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "100,1000",
          value_parser = clap::value_parser!(u32).range(1..=i64::from(limits::WAKEUP_MEMBERS)))]
    members: Vec<u32>,
    /// Pages each member writes to every tick, comma-separated (a robot's tick touches
    /// about 100).
    #[arg(long, value_delimiter = ',', default_value = "0,100",
          value_parser = clap::value_parser!(u32).range(0..=i64::from(limits::WAKEUP_PAGES)))]
    pages: Vec<u32>,
    /// Measured ticks per configuration.
    #[arg(long, default_value_t = 1000,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_TICKS)))]
    ticks: u32,
    /// Also write the results to this JSON file.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// A child process's ending as its exit status.
fn child_exit(ending: anyhow::Result<bus::Ending>) -> anyhow::Result<ExitCode> {
    Ok(ExitCode::from(ending?.exit_code()))
}

fn main() -> ExitCode {
    match dispatch(Cli::parse()) {
        Ok(code) => code,
        Err(e) if e.chain().any(|c| c.is::<BadInput>()) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("Error: {e:?}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Run(args) => {
            bus::logging::init_with(ZENOH_QUIET, bridge::refusals::layer());
            run(args).map(|()| ExitCode::SUCCESS)
        }
        Command::Host(args) => {
            bus::logging::init_with(ZENOH_QUIET, bridge::refusals::layer());
            args.check()
                .map_err(|e| bad(format!("host agent `{}`: {e}", args.name)))?;
            let exe =
                std::env::current_exe().context("cannot find the orchestrator's own executable")?;
            orchestrator::host::serve(&args, exe)
                .with_context(|| format!("host agent `{}`", args.name))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Compare(args) => {
            bus::logging::init("warn");
            compare(args).map(|()| ExitCode::SUCCESS)
        }
        Command::BenchBus(args) => {
            bus::logging::init("warn");
            check_bench_bus(&args)?;
            if let Some(json) = &args.json {
                prepare_file(json, "--json")?;
            }
            orchestrator::bench::bus::run(&args).context("bench-bus failed")?;
            Ok(ExitCode::SUCCESS)
        }
        Command::BenchFaults(args) => {
            bus::logging::init("warn");
            bench_faults(args).map(|()| ExitCode::SUCCESS)
        }
        Command::BenchScale(args) => {
            bus::logging::init("warn");
            bench_scale(args).map(|()| ExitCode::SUCCESS)
        }
        Command::BenchAb(args) => {
            bus::logging::init("warn");
            bench_ab(args).map(|()| ExitCode::SUCCESS)
        }
        Command::BenchCpus(args) => {
            bus::logging::init("warn");
            bench_cpus(args).map(|()| ExitCode::SUCCESS)
        }
        Command::BenchWakeups(args) => {
            bus::logging::init("warn");
            bench_wakeups(args).map(|()| ExitCode::SUCCESS)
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
        Command::Recorder(args) => {
            bus::logging::init(bus::logging::CHILD_DEFAULT);
            child_exit(recorder_proc::process::run(&args).context("recorder"))
        }
        Command::Replay(args) => {
            bus::logging::init("warn");
            replay(args)
        }
        Command::BenchRecord(args) => {
            bus::logging::init("warn");
            let base = args
                .process
                .config(args.scenario.load()?, args.bench.out.clone())?;
            prepare_dir(&args.bench.out, "--out")?;
            prepare_file(&args.bench.json_path(), "--json")?;
            orchestrator::bench::record::run_cli(base, &args.bench)
                .context("bench-record failed")?;
            Ok(ExitCode::SUCCESS)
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
    match (args.chaos, &args.chaos_window) {
        (Some(fraction), window) => {
            let window = match window {
                Some(w) => parse_window(w, scenario.ticks())?,
                None => FaultPlan::chaos_window(scenario.ticks()),
            };
            faults = faults.with_chaos(fraction, scenario.fleet().count, window, scenario.seed());
        }
        (None, Some(w)) => {
            return Err(bad(format!(
                "--chaos-window {w}: without --chaos nothing is killed in it"
            )));
        }
        (None, None) => {}
    }
    faults
        .check_run(RunShape {
            ticks: scenario.ticks(),
            robots: scenario.fleet().count,
            has_planner: args.planner.has_planner(),
            has_analyzer: args.planner.has_analyzer(),
        })
        .map_err(bad)?;
    orchestrator::config::check_hosting(
        scenario.fleet().count,
        args.process.robots_per_process,
        args.planner,
        !args.remote.is_empty(),
    )
    .map_err(bad)?;
    let remote = match (args.listen, args.secret_file) {
        (Some(listen), Some(secret_file)) => Some(orchestrator::remote::RemoteConfig {
            listen,
            secret_file,
            hosts: args.remote,
        }),
        _ => None,
    };
    if let Some(r) = &remote {
        bridge::check_endpoint(&r.listen).map_err(|e| bad(format!("--listen: {e}")))?;
        bridge::Secret::read(&r.secret_file).map_err(|e| bad(format!("--secret-file: {e}")))?;
        let plan = r.plan(scenario.fleet().count).map_err(bad)?;
        // Faults are signals to local processes; a robot on another host is its agent's child.
        let remote_robot = |role: &orchestrator::swarm::Role| match role {
            orchestrator::swarm::Role::Robot(id) => plan.iter().find(|(_, ids)| ids.contains(id)),
            _ => None,
        };
        if args.chaos.is_some() {
            return Err(bad(
                "--chaos kills local robot processes only; it cannot be combined with --remote",
            ));
        }
        if args.planner == PlannerChoice::Cbba {
            return Err(bad(
                "--planner cbba runs on local robots only; it cannot be combined with --remote",
            ));
        }
        for target in config_targets(&faults) {
            if let Some((host, _)) = remote_robot(&target) {
                return Err(bad(format!(
                    "--kill/--resume {target}: that robot runs on host `{host}`, out of this process's reach"
                )));
            }
        }
    }
    let record = args
        .record
        .map(|file| file.unwrap_or_else(|| out_dir.join("run.mcap")));
    let live = args
        .live
        .map(|addr| addr.unwrap_or_else(|| std::net::SocketAddr::from(([127, 0, 0, 1], 8765))));
    if record.is_none()
        && live.is_none()
        && faults
            .faults
            .iter()
            .any(|f| f.target == orchestrator::swarm::Role::Recorder)
    {
        return Err(bad(
            "--kill recorder@…: the run has no recorder (add --record or --live)",
        ));
    }
    if let Some(file) = &record {
        prepare_file(file, "--record")?;
    }
    if let Some(addr) = live {
        // Refused here, before any process starts, rather than by the recorder at its start.
        std::net::TcpListener::bind(addr)
            .map_err(|e| bad(format!("--live {addr}: cannot listen there: {e}")))?;
    }
    let planner_problems = match args.planner_problems {
        Some(dir) => {
            prepare_dir(&dir, "--planner-problems")?;
            // The planner runs in its own directory: it gets the path whole.
            Some(
                std::path::absolute(&dir)
                    .with_context(|| format!("--planner-problems {}", dir.display()))?,
            )
        }
        None => None,
    };
    let config = RunConfig {
        clock: args.clock,
        robot_scheduling: args
            .process
            .robot_scheduling
            .unwrap_or(RobotScheduling::for_clock(args.clock)),
        planning_scheduling: args
            .process
            .planning_scheduling
            .unwrap_or(PlanningScheduling::for_clock(args.clock)),
        planner: args.planner,
        progress: !args.quiet,
        faults,
        remote,
        record,
        live,
        planner_problems,
        ..args.process.config(scenario, out_dir.clone())?
    };
    prepare_dir(&out_dir, "--out")?;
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
        "start-up {:.2} s; CPU per tick: robot {:.1} µs, orchestrator {}, Analyzer {}, planner {}; robot RSS p50 {:.1} MiB, PSS p50 {:.1} MiB",
        report.startup_s,
        report.robot_cpu_us_per_tick,
        us_or_dash(report.cpu_us_per_tick.orchestrator),
        us_or_dash(report.cpu_us_per_tick.analyzer),
        us_or_dash(report.cpu_us_per_tick.planner),
        report.robot_resources.rss_mib_p50,
        report.robot_resources.pss_mib_p50,
    );
    if report.clock == "realtime" {
        println!(
            "deadlines: {} of {} robot-ticks missed ({:.3} %), {} ticks late, start lag p50 {:.3} / p99 {:.3} / max {:.3} ms, {} slips",
            report.deadlines.robot_ticks_missed,
            report.deadlines.robot_ticks,
            100.0 * report.deadlines.missed_fraction,
            report.deadlines.late_ticks,
            report.deadlines.start_lag_ms.p50,
            report.deadlines.start_lag_ms.p99,
            report.deadlines.start_lag_ms.max,
            report.deadlines.slips
        );
    }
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
    if let Some(c) = &report.cbba {
        println!(
            "cbba: {} changes, rounds to agreement p50 {} p99 {}, {} unresolved; {:.2} messages per robot per tick ({:.0} B each), {:.1} heard; {} ticks ended with conflicts",
            c.changes,
            c.rounds_p50.map_or("-".into(), |r| r.to_string()),
            c.rounds_p99.map_or("-".into(), |r| r.to_string()),
            c.unresolved,
            c.messages_per_robot_tick,
            c.bytes_per_message,
            c.heard_per_robot_tick,
            c.ticks_with_conflicts
        );
    }
    if !report.faults.is_empty() {
        println!(
            "goals lost {}, restarts {}",
            report.goals_lost, report.restarts
        );
    }
    if let Some(r) = &report.recording {
        println!(
            "recording {}: {} messages, {:.1} MiB{}; dropped {}, missed ticks {}",
            r.file,
            r.messages,
            r.mib,
            if r.complete { "" } else { " (incomplete)" },
            r.dropped,
            r.missed_ticks
        );
    }
    if let Some(l) = &report.live {
        println!(
            "live view on port {}: {} clients, {} messages sent, {} dropped",
            l.port, l.clients, l.sent, l.dropped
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

/// Every process a fault plan signals.
fn config_targets(faults: &FaultPlan) -> Vec<orchestrator::swarm::Role> {
    faults
        .faults
        .iter()
        .map(|f| f.target)
        .chain(faults.resumes.iter().map(|r| r.target))
        .collect()
}

fn us_or_dash(us: Option<f64>) -> String {
    us.map_or_else(|| "-".into(), |us| format!("{us:.0} µs"))
}

fn bench_scale(args: BenchScaleArgs) -> anyhow::Result<()> {
    if args.sizes.is_empty() || args.sizes.len() > limits::SIZES {
        return Err(bad(format!(
            "--sizes: give 1 to {} swarm sizes, not {}",
            limits::SIZES,
            args.sizes.len()
        )));
    }
    let load = |robots: u32| {
        ScenarioArgs {
            scenario: args.scenario.clone(),
            robots: Some(robots),
            ticks: Some(args.ticks),
            seed: args.seed,
        }
        .load()
        .with_context(|| format!("--sizes {robots}"))
    };
    // Every size is checked against the scenario and the bus before the first run starts.
    for size in &args.sizes {
        load(size.robots)?;
        orchestrator::config::check_hosting(
            size.robots,
            size.per_process,
            PlannerChoice::Fips,
            false,
        )
        .map_err(|e| bad(format!("--sizes {size}: {e}")))?;
    }
    let scenario = load(args.sizes[0].robots)?;
    let out_dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-bench-scale", scenario.name())));
    prepare_dir(&out_dir, "--out")?;
    let config = orchestrator::bench::scale::ScaleConfig {
        base: args.process.config(scenario.clone(), out_dir.clone())?,
        scenario,
        sizes: args.sizes,
        rounds: args.rounds,
        out_dir: out_dir.clone(),
    };
    let bench = orchestrator::bench::scale::bench(&config, |size, round, report| {
        eprintln!(
            "{:>9} robots, round {round}: {:.1} ticks/s, tick p50 {:.3} ms, start-up {:.2} s",
            size.to_string(),
            report.ticks_per_s,
            report.tick_ms.p50,
            report.startup_s
        );
    })
    .context("bench-scale failed")?;
    print!("{}", orchestrator::bench::scale::table(&bench));
    println!("results in {}", out_dir.join("bench-scale.json").display());
    Ok(())
}

fn bench_ab(args: BenchAbArgs) -> anyhow::Result<()> {
    if !args.baseline.is_file() {
        return Err(bad(format!(
            "--baseline {}: not a file",
            args.baseline.display()
        )));
    }
    // The runs would refuse these too, but only after both had started.
    ScenarioArgs {
        scenario: args.scenario.clone(),
        robots: Some(args.robots),
        ticks: Some(args.ticks),
        seed: args.seed,
    }
    .load()
    .with_context(|| format!("--robots {}", args.robots))?;
    let mut run_args: Vec<std::ffi::OsString> = vec![
        "--robots".into(),
        args.robots.to_string().into(),
        "--ticks".into(),
        args.ticks.to_string().into(),
    ];
    if let Some(scenario) = &args.scenario {
        run_args.extend(["--scenario".into(), scenario.clone().into_os_string()]);
    }
    if let Some(seed) = args.seed {
        run_args.extend(["--seed".into(), seed.to_string().into()]);
    }
    // Each side's output directory is bench-ab's to give.
    if let Some(out) = args
        .run_args
        .iter()
        .find(|a| *a == "--out" || a.to_string_lossy().starts_with("--out="))
    {
        return Err(bad(format!(
            "bench-ab: `{}` after `--`: each run's directory is under bench-ab's own --out",
            out.to_string_lossy()
        )));
    }
    run_args.extend(args.run_args);
    let out_dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join("bench-ab"));
    prepare_dir(&out_dir, "--out")?;
    let config = orchestrator::bench::ab::AbConfig {
        ours: std::env::current_exe().context("this binary's path")?,
        baseline: args.baseline,
        run_args,
        rounds: args.rounds,
        out_dir: out_dir.clone(),
    };
    let bench = orchestrator::bench::ab::bench(&config, |round, r| {
        eprintln!(
            "round {round}: robot CPU {:.1} µs (ours) against {:.1} µs, {:.1} against {:.1} ticks/s",
            r.ours.robot_cpu_us_per_tick,
            r.baseline.robot_cpu_us_per_tick,
            r.ours.ticks_per_s,
            r.baseline.ticks_per_s
        );
    })
    .context("bench-ab failed")?;
    print!("{}", orchestrator::bench::ab::table(&bench));
    println!("results in {}", out_dir.join("bench-ab.json").display());
    Ok(())
}

fn bench_cpus(args: BenchCpusArgs) -> anyhow::Result<()> {
    if let Some(json) = &args.json {
        prepare_file(json, "--json")?;
    }
    let bench = orchestrator::bench::cpus::bench(Duration::from_secs(args.seconds))
        .context("bench-cpus failed")?;
    print!("{}", orchestrator::bench::cpus::table(&bench));
    if let Some(json) = &args.json {
        let text = serde_json::to_vec_pretty(&bench).context("bench-cpus: JSON")?;
        orchestrator::report::write_atomic(json, &text)
            .with_context(|| format!("--json {}", json.display()))?;
    }
    Ok(())
}

fn bench_wakeups(args: BenchWakeupsArgs) -> anyhow::Result<()> {
    use bus::bench::wakeups::{WakeupCase, measure, table};
    if let Some(json) = &args.json {
        prepare_file(json, "--json")?;
    }
    let load_before = benchkit::load_average();
    let mut results = Vec::new();
    for &members in &args.members {
        for &pages in &args.pages {
            for processes in [false, true] {
                let case = WakeupCase {
                    members: members as usize,
                    processes,
                    pages: pages as usize,
                    ticks: args.ticks,
                };
                results.push(measure(case).with_context(|| format!("bench-wakeups {case:?}"))?);
            }
        }
    }
    print!("{}", table(&results));
    if let Some(json) = &args.json {
        let doc = serde_json::json!({
            "load_before": load_before,
            "load_after": benchkit::load_average(),
            "results": results,
        });
        let text = serde_json::to_vec_pretty(&doc).context("bench-wakeups: JSON")?;
        orchestrator::report::write_atomic(json, &text)
            .with_context(|| format!("--json {}", json.display()))?;
    }
    Ok(())
}

fn compare(args: CompareArgs) -> anyhow::Result<()> {
    let scenario = args.scenario.load()?;
    let out_dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-compare", scenario.name())));
    let contenders =
        Contender::select(&args.policies).map_err(|e| bad(format!("--policies: {e}")))?;
    let chaos = match (args.chaos, &args.chaos_window) {
        (Some(fraction), Some(w)) => Some((fraction, parse_window(w, scenario.ticks())?)),
        (Some(fraction), None) => Some((fraction, FaultPlan::chaos_window(scenario.ticks()))),
        (None, _) => None,
    };
    prepare_dir(&out_dir, "--out")?;
    let config = CompareConfig {
        base: args.process.config(scenario.clone(), out_dir.clone())?,
        scenario,
        seeds: args.seeds,
        contenders,
        out_dir: out_dir.clone(),
        chaos,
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
        scenario = scenario.with_overrides(robots, ticks, None).map_err(bad)?;
    }
    let out_dir = args.out.unwrap_or_else(|| {
        let quick = if args.quick { "-quick" } else { "" };
        PathBuf::from("runs").join(format!("{}-bench-faults{quick}", scenario.name()))
    });
    let json = args
        .json
        .unwrap_or_else(|| out_dir.join("bench-faults.json"));
    prepare_file(&json, "--json")?;
    prepare_dir(&out_dir, "--out")?;
    let config = orchestrator::bench::faults::BenchFaultsConfig {
        base: args.process.config(scenario.clone(), out_dir.clone())?,
        seeds: args.seeds.unwrap_or(if args.quick { 1 } else { 3 }),
        per_kind: args.per_kind.unwrap_or(if args.quick { 2 } else { 3 }),
        chaos: args.chaos,
        json,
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

/// `replay FILE --check | --planner P`: exit 0 identical (or replayed), 1 a difference, 2 an
/// unusable file.
fn replay(args: ReplayArgs) -> anyhow::Result<ExitCode> {
    use orchestrator::replay::{self, Outcome, ReplayError};
    let out = args.out.unwrap_or_else(|| {
        let stem = args
            .file
            .file_stem()
            .map_or("recording".into(), |s| s.to_string_lossy().into_owned());
        args.file.with_file_name(format!("{stem}-replay"))
    });
    let recorded = match replay::open(&args.file) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("replay: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    prepare_dir(&out, "--out")?;
    let exe = std::env::current_exe().context("cannot find the orchestrator's own executable")?;
    let result = match (args.check, args.planner) {
        (true, _) => replay::check(&recorded, exe, &out),
        (false, Some(policy)) => replay::open_loop(&recorded, policy, &out),
        // clap's `mode` group already requires one of them.
        (false, None) => {
            return Err(bad(
                "replay: give --check or --planner fips|fips-nomem|greedy",
            ));
        }
    };
    match result {
        Ok(Outcome::Identical { messages }) => {
            println!("replay: identical ({messages} messages)");
            Ok(ExitCode::SUCCESS)
        }
        Ok(Outcome::Differs(d)) => {
            println!("replay: differs: {d}");
            Ok(ExitCode::from(1))
        }
        Ok(Outcome::Replayed(r)) => {
            print!("{}", replay::table(&r));
            println!("replay.json in {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Err(ReplayError::File(e)) => {
            eprintln!("replay: {e}");
            Ok(ExitCode::from(2))
        }
        Err(e) => Err(e).context("replay failed"),
    }
}

/// `FROM..TO` as a tick range inside a run of `ticks`.
fn parse_window(text: &str, ticks: u32) -> anyhow::Result<std::ops::Range<u32>> {
    let (from, to) = text
        .split_once("..")
        .ok_or_else(|| bad(format!("--chaos-window `{text}`: expected FROM..TO")))?;
    let tick = |part: &str, name: &str| {
        part.parse::<u32>().map_err(|e| {
            bad(format!(
                "--chaos-window `{text}`: {name} `{part}`: {e} (a tick in 0..={ticks})"
            ))
        })
    };
    let (from, to) = (tick(from, "FROM")?, tick(to, "TO")?);
    if from >= to || to > ticks {
        return Err(bad(format!(
            "--chaos-window `{text}`: needs FROM < TO <= {ticks} (the run's ticks)"
        )));
    }
    Ok(from..to)
}

/// `bench-bus`'s counts within what one machine and the probe messages carry (the benchmark
/// would otherwise start any number of peer processes, or cut a payload silently).
fn check_bench_bus(args: &orchestrator::bench::bus::BenchArgs) -> anyhow::Result<()> {
    if let Some(p) = args
        .peers
        .iter()
        .find(|&&p| p == 0 || p as usize > bus::MAX_ROBOT_PROCESSES)
    {
        return Err(bad(format!(
            "--peers {p}: must be in 1..={} (the bus's process limit)",
            bus::MAX_ROBOT_PROCESSES
        )));
    }
    let max_bytes = bus::bench::probe::MAX_PROBE_BYTES;
    if let Some(b) = args
        .payloads
        .iter()
        .find(|&&b| b == 0 || b % 8 != 0 || b > max_bytes)
    {
        return Err(bad(format!(
            "--payloads {b}: must be a multiple of 8 in 8..={max_bytes} bytes"
        )));
    }
    if let Some(n) = args
        .samples
        .filter(|n| !(1..=limits::BENCH_SAMPLES).contains(n))
    {
        return Err(bad(format!(
            "--samples {n}: must be in 1..={}",
            limits::BENCH_SAMPLES
        )));
    }
    Ok(())
}

/// Creates the output directory `dir` (given as `option`, or its default) and checks that
/// files can be made in it, before anything runs: results are never lost at the end of a run.
fn prepare_dir(dir: &Path, option: &str) -> anyhow::Result<()> {
    bus::user_files::prepare_dir(dir).map_err(|e| bad(format!("{option} {}: {e}", dir.display())))
}

/// Checks that the output file `file` (given as `option`, or its default) can be written.
fn prepare_file(file: &Path, option: &str) -> anyhow::Result<()> {
    bus::user_files::prepare_file(file)
        .map_err(|e| bad(format!("{option} {}: {e}", file.display())))
}

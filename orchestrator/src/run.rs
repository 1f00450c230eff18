//! One swarm run: set up the bus, spawn the processes, drive the clock, write the results.
//!
//! # The tick protocol (lockstep)
//!
//! 1. The orchestrator publishes frame `t`: one sensing entry per robot, in one shared-memory
//!    sample, and wakes every robot and the Analyzer.
//! 2. Each robot reads its own entry (and, first, any new assignment), decides, and publishes
//!    its report for `t`. The Analyzer takes the reports of `t − 1` (all in its queue: the
//!    orchestrator had them all before it sent frame `t`), closes that tick, publishes a
//!    problem if an epoch is due or its lists changed, and answers with its status for `t`.
//! 3. If a problem went out, the planner solves it and publishes the assignment.
//! 4. The orchestrator sleeps until every live robot has answered `t`, the Analyzer has
//!    answered `t`, and the assignment of a problem published at `t` is out, or until the tick
//!    bound passes (a process that has not answered by then is counted as missed for `t`; a
//!    robot stands still).
//! 5. The world steps with the commands; then frame `t + 1`, before which the new assignment
//!    is already in every robot's queue.
//!
//! Every process decides from what it received for the tick alone, so the same seed and
//! scenario give the same run.

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use analyzer_proc::config as analyzer_config;
use bus::topics::{
    AnalyzerStatusTopic, AssignmentTopic, FrameTopic, MapTopic, PresenceTopic, ReportTopic,
};
use bus::{
    AnalyzerStatus, Bus, BusConfig, BusError, FRAME_STOP, NONE, PRESENCE_HELLO, REPORT_BYE,
    REPORT_HELLO, REPORT_READY, REPORT_TICK, ROLE_ANALYZER, ROLE_PLANNER, RobotReport, RobotSense,
    SENDER_ORCHESTRATOR, WaitSet, Wake,
};

use crate::render;
use crate::report::{
    AnalyzerSummary, BusHealth, Latency, LeftoverCount, OutputError, PlannerSummary, Report,
    RobotResources, ThreatLine, TickPhases, TimelineRow, timeline_csv, write_atomic,
};
use crate::scenario::{Capacity, Objective, Scenario, ScenarioError};
use crate::swarm::{Program, Role, Swarm, SwarmError, children_of_self, describe_exit};
use crate::wire;
use crate::world::{RobotCommand, RobotStatus, World};

/// How the clock advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ClockMode {
    /// Tick `t + 1` starts when every live process has answered tick `t` (deterministic).
    Lockstep,
    /// Ticks start every `dt` of wall time; robots late for a tick keep their last command.
    Realtime,
}

impl ClockMode {
    fn name(self) -> &'static str {
        match self {
            ClockMode::Lockstep => "lockstep",
            ClockMode::Realtime => "realtime",
        }
    }
}

/// Who decides which robot works on which fire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlannerChoice {
    /// The planner process with FIPS PSO and the Q-learning memory (the paper's planner).
    Fips,
    /// The planner process with FIPS PSO, no memory.
    FipsNomem,
    /// The planner process with budget-aware greedy.
    Greedy,
    /// No planner: every robot takes the nearest fire it has detected itself.
    Nearest,
}

impl PlannerChoice {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            PlannerChoice::Fips => "fips",
            PlannerChoice::FipsNomem => "fips-nomem",
            PlannerChoice::Greedy => "greedy",
            PlannerChoice::Nearest => "nearest",
        }
    }

    fn has_planner(self) -> bool {
        self != PlannerChoice::Nearest
    }
}

/// What the bus can carry: scenarios beyond it are refused before anything starts.
pub fn bus_capacity() -> Capacity {
    Capacity {
        robots: bus::MAX_ROBOTS,
        obstacles: bus::MAX_OBSTACLES,
        robot_types: bus::MAX_ROBOT_TYPES,
        fire_types: bus::MAX_FIRE_TYPES,
    }
}

/// Everything a run needs.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// The validated scenario (overrides applied).
    pub scenario: Scenario,
    /// Output directory.
    pub out_dir: PathBuf,
    /// Clock mode.
    pub clock: ClockMode,
    /// Who allocates robots to fires.
    pub planner: PlannerChoice,
    /// PSO iterations per planning epoch (the planner stops on iterations, not on time, so that
    /// lockstep runs are deterministic).
    pub planner_iterations: u64,
    /// Lockstep: how long to wait for a process's answer before counting it missed.
    pub tick_timeout: Duration,
    /// How long the processes may take to start and connect.
    pub startup_timeout: Duration,
    /// The executable the children run (the orchestrator's own, normally).
    pub exe: PathBuf,
    /// Draw a progress bar on a terminal.
    pub progress: bool,
}

/// Errors of a run. Nothing is left running or on disk (besides outputs) when one is returned.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario does not fit the bus.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// A process could not be started.
    #[error(transparent)]
    Swarm(#[from] SwarmError),
    /// Processes did not come up.
    #[error("{missing} processes did not connect within {timeout:?}{detail}")]
    Startup {
        /// Processes missing.
        missing: usize,
        /// The bound.
        timeout: Duration,
        /// What is known about the missing ones.
        detail: String,
    },
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The scenario does not make a usable Analyzer configuration.
    #[error("analyzer configuration from the scenario: {0}")]
    AnalyzerConfig(String),
    /// A figure could not be rendered.
    #[error("cannot render {what}: {reason}")]
    Render {
        /// Which figure.
        what: &'static str,
        /// Why.
        reason: String,
    },
}

/// Removes a run's bus files when dropped: after every port of this process is gone and the
/// children have exited.
struct RunFiles(BusConfig);

impl Drop for RunFiles {
    fn drop(&mut self) {
        if let Err(e) = bus::liveness::purge(&self.0) {
            tracing::warn!(error = %e, "cannot remove the run's bus files");
        }
    }
}

/// What the tick loop measured.
#[derive(Debug, Default)]
struct Measured {
    wall: Duration,
    ticks_done: u32,
    tick: Latency,
    sense: Latency,
    frame: Latency,
    robots: Latency,
    world: Latency,
    missed_ticks: u64,
    analyzer_missed: u64,
    planner_missed: u64,
    rejected_here: u64,
    dropped_here: u64,
    last_report: Vec<Option<RobotReport>>,
    analyzer: Option<AnalyzerStatus>,
    epochs: u64,
    memory_hits: u64,
    solve: Latency,
    /// Per fire: the first control latency a robot reported (first detection → assignment).
    control: BTreeMap<u32, u64>,
    timeline: Vec<TimelineRow>,
    interrupted: bool,
}

/// Runs one swarm and writes `report.json`, `timeline.csv` and the figures into
/// `config.out_dir`. Returns the report.
pub fn run(config: &RunConfig) -> Result<Report, RunError> {
    let scenario = &config.scenario;
    scenario.validate_capacity(&bus_capacity())?;
    std::fs::create_dir_all(&config.out_dir).map_err(|source| OutputError {
        path: config.out_dir.clone(),
        source,
    })?;
    let robots = scenario.fleet().count;
    let mut world = World::new(scenario);
    write_figure(&config.out_dir, "initial", &world, "initial state")?;

    let (measured, robot_pids, leftovers) = if robots == 0 {
        // No robots at all: the world alone, the reference "nobody acts" of a comparison.
        (
            world_alone(config, &mut world),
            Vec::new(),
            LeftoverCount::default(),
        )
    } else {
        let bus_config = BusConfig::unique(&std::env::temp_dir(), robots)?;
        // Declared first, dropped last: the files go after the children and the ports.
        let files = RunFiles(bus_config.clone());
        let mut swarm = Swarm::new();
        let measured = drive(config, &bus_config, &mut swarm, &mut world)?;
        // Every port of this process is gone (drive returned); let the children leave, then
        // remove what the run left and count what remains.
        let killed = swarm.shut_down(Duration::from_secs(5));
        if !killed.is_empty() {
            tracing::warn!(
                count = killed.len(),
                "children had to be killed at the end of the run"
            );
        }
        let pids: Vec<u32> = (0..robots)
            .filter_map(|id| swarm.pid(Role::Robot(id)))
            .collect();
        for m in swarm.members() {
            if let Some(status) = m.exit().filter(|s| !s.success()) {
                tracing::warn!(role = %m.role, pid = m.pid, exit = describe_exit(status), "child ended badly");
            }
        }
        drop(swarm);
        drop(files);
        let left = bus::liveness::leftovers(&bus_config)?;
        let leftovers = LeftoverCount {
            processes: children_of_self(),
            shm_files: left.shm_files.len() + usize::from(left.root_exists),
        };
        (measured, pids, leftovers)
    };

    write_figure(&config.out_dir, "final", &world, "final state")?;
    let report = build_report(config, &world, &measured, robot_pids, leftovers);
    let json = serde_json::to_vec_pretty(&report).unwrap_or_default();
    write_atomic(&config.out_dir.join("report.json"), &json)?;
    write_atomic(
        &config.out_dir.join("timeline.csv"),
        timeline_csv(&measured.timeline).as_bytes(),
    )?;
    Ok(report)
}

fn write_figure(dir: &Path, stem: &str, world: &World, title: &str) -> Result<(), RunError> {
    let svg = render::svg(world, title);
    write_atomic(&dir.join(format!("{stem}.svg")), svg.as_bytes())?;
    let png = render::png(&svg).map_err(|e| RunError::Render {
        what: "png",
        reason: e.to_string(),
    })?;
    write_atomic(&dir.join(format!("{stem}.png")), &png)?;
    Ok(())
}

fn world_alone(config: &RunConfig, world: &mut World) -> Measured {
    let mut m = Measured::default();
    let started = Instant::now();
    for tick in 0..config.scenario.ticks() {
        let t0 = Instant::now();
        let step = world.step(&[]);
        m.world.record(t0.elapsed());
        m.tick.record(t0.elapsed());
        m.timeline.push(TimelineRow {
            tick,
            damage: step.damage,
            baseline_damage: step.baseline_damage,
            active_fires: world.burning_fires(),
            alive_robots: 0,
            answered: 0,
        });
        m.ticks_done = tick + 1;
    }
    m.wall = started.elapsed();
    m
}

/// The Analyzer's configuration for a scenario: what it is told (dangers, crews, the priors
/// and not the true qualities, the suppression model, the planning settings).
pub fn analyzer_config_for(
    scenario: &Scenario,
) -> Result<analyzer_config::AnalyzerConfig, RunError> {
    let planning = scenario.planning();
    let text = serde_json::json!({
        "epoch_ticks": planning.epoch_ticks,
        "budget": planning.budget,
        "objective": match planning.objective {
            Objective::Saturating => "saturating",
            Objective::Additive => "additive",
        },
        "fire_types": scenario.fire_types().iter().map(|f| serde_json::json!({
            "name": f.name, "danger": f.danger, "crews": f.crews, "growth": f.growth,
        })).collect::<Vec<_>>(),
        "robot_types": scenario.fleet().types.iter().map(|t| serde_json::json!({
            "name": t.name, "prior": t.prior,
        })).collect::<Vec<_>>(),
        "suppression": {
            "step": scenario.suppression().step,
            "out_below": scenario.suppression().out_below,
        },
    });
    // Defaults fill the Analyzer's own tuning; the configuration is validated like a file.
    let config: analyzer_config::AnalyzerConfig =
        serde_json::from_value(text).map_err(|e| RunError::AnalyzerConfig(e.to_string()))?;
    config
        .validate()
        .map_err(|e| RunError::AnalyzerConfig(e.to_string()))?;
    Ok(config)
}

/// Waits until every robot has sent a report of `kind` and `others` (asked after every
/// wake-up) says the other processes are there too. Fails when `deadline` passes, on a
/// termination signal, or when a child ends during start-up.
fn await_robots(
    waiter: &bus::Waiter<'_, '_>,
    reports: &bus::Subscriber<ReportTopic>,
    swarm: &mut Swarm,
    seen: &mut [bool],
    kind: u32,
    timeout: Duration,
    mut others: impl FnMut() -> Result<Option<&'static str>, RunError>,
) -> Result<(), RunError> {
    let deadline = Instant::now() + timeout;
    let mut waiting = seen.iter().filter(|s| !**s).count();
    let mut others_missing = others()?;
    loop {
        reports.drain(|r| {
            if r.kind == kind && !std::mem::replace(&mut seen[r.meta.sender as usize], true) {
                waiting -= 1;
            }
        })?;
        if let Some((role, pid, status)) = swarm.reap().first() {
            return Err(RunError::Startup {
                missing: waiting + usize::from(others_missing.is_some()),
                timeout,
                detail: format!(": {role} (pid {pid}) ended with {}", describe_exit(*status)),
            });
        }
        if waiting == 0 && others_missing.is_none() {
            return Ok(());
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() || waiter.wait(left.min(Duration::from_millis(200)))? == Wake::Terminate {
            let mut names: Vec<String> = seen
                .iter()
                .enumerate()
                .filter(|(_, s)| !**s)
                .take(5)
                .map(|(i, _)| format!("robot:{i}"))
                .collect();
            names.extend(others_missing.map(String::from));
            return Err(RunError::Startup {
                missing: waiting + usize::from(others_missing.is_some()),
                timeout,
                detail: format!(" ({} …)", names.join(", ")),
            });
        }
        others_missing = others()?;
    }
}

/// Which processes the lockstep waits for, and which have left.
#[derive(Debug)]
struct Members {
    robot_gone: Vec<bool>,
    analyzer: bool,
    planner: bool,
}

/// The part of a run that holds bus ports: spawn, handshake, ticks, stop.
fn drive(
    config: &RunConfig,
    bus_config: &BusConfig,
    swarm: &mut Swarm,
    world: &mut World,
) -> Result<Measured, RunError> {
    let scenario = &config.scenario;
    let robots = scenario.fleet().count;
    let n = robots as usize;
    let bus = Bus::join(bus_config, "orchestrator")?;
    let _services = bus.create_services()?;
    let mut map_out = bus.publisher::<MapTopic>(SENDER_ORCHESTRATOR)?;
    let mut frames = bus.slice_publisher::<FrameTopic>(SENDER_ORCHESTRATOR)?;
    let reports = bus.subscriber::<ReportTopic>()?;
    let status_in = bus.subscriber::<AnalyzerStatusTopic>()?;
    let assignments = bus.slice_subscriber::<AssignmentTopic>()?;
    let presence = bus.subscriber::<PresenceTopic>()?;
    let set = WaitSet::new()?;
    let waiter = set.attach(&[&reports, &status_in, &assignments, &presence])?;

    // The run's own files (the Analyzer's configuration) live in the bus root, which the
    // run removes as a whole.
    let run_dir = bus_config.root.join("run");
    std::fs::create_dir_all(&run_dir).map_err(|source| OutputError {
        path: run_dir.clone(),
        source,
    })?;
    let analyzer_file = run_dir.join("analyzer.json");
    let analyzer_json =
        serde_json::to_vec_pretty(&analyzer_config_for(scenario)?).unwrap_or_default();
    write_atomic(&analyzer_file, &analyzer_json)?;

    let program = Program {
        exe: config.exe.clone(),
        common_args: bus_config.to_args(),
    };
    let mut analyzer_args: Vec<OsString> = vec!["--config".into(), analyzer_file.into_os_string()];
    if !config.planner.has_planner() {
        analyzer_args.push("--no-planning".into());
    }
    swarm.spawn(Role::Analyzer, &program, "analyzer", &analyzer_args)?;
    if config.planner.has_planner() {
        let policy = match config.planner {
            PlannerChoice::FipsNomem => "fips-nomem",
            PlannerChoice::Greedy => "greedy",
            _ => "fips",
        };
        let args: Vec<OsString> = vec![
            "--policy".into(),
            policy.into(),
            "--seed".into(),
            scenario.seed().to_string().into(),
            "--iterations".into(),
            config.planner_iterations.to_string().into(),
            "--stall-iterations".into(),
            config
                .planner_iterations
                .div_ceil(2)
                .max(1)
                .to_string()
                .into(),
        ];
        swarm.spawn(Role::Planner, &program, "planner", &args)?;
    }
    let robot_policy = if config.planner.has_planner() {
        "planner"
    } else {
        "nearest"
    };
    for robot in world.robots() {
        let args: Vec<OsString> = vec![
            "--id".into(),
            robot.id.to_string().into(),
            "--kind".into(),
            robot.robot_type.to_string().into(),
            "--policy".into(),
            robot_policy.into(),
        ];
        swarm.spawn(Role::Robot(robot.id), &program, "robot", &args)?;
    }

    // Handshake: every process says hello once its ports are up; then the map goes out and
    // every robot builds its controller (occupancy grid) and says it is ready. Only then
    // frame 0: no process misses it, and the clock never waits for a grid being built.
    let mut hello = vec![false; n];
    let mut analyzer_up = false;
    let mut planner_up = !config.planner.has_planner();
    await_robots(
        &waiter,
        &reports,
        swarm,
        &mut hello,
        REPORT_HELLO,
        config.startup_timeout,
        || {
            presence.drain(|p| match (p.role, p.state) {
                (ROLE_ANALYZER, PRESENCE_HELLO) => analyzer_up = true,
                (ROLE_PLANNER, PRESENCE_HELLO) => planner_up = true,
                _ => {}
            })?;
            Ok(match (analyzer_up, planner_up) {
                (false, _) => Some("analyzer"),
                (_, false) => Some("planner"),
                _ => None,
            })
        },
    )?;
    map_out.send(wire::world_map(scenario))?;
    let mut ready = vec![false; n];
    await_robots(
        &waiter,
        &reports,
        swarm,
        &mut ready,
        REPORT_READY,
        config.startup_timeout,
        || Ok(None),
    )?;

    let types: Vec<usize> = world.robots().iter().map(|r| r.robot_type).collect();
    let mut entries = vec![RobotSense::default(); n];
    let mut m = Measured {
        last_report: vec![None; n],
        timeline: Vec::with_capacity(scenario.ticks() as usize),
        ..Default::default()
    };
    let mut members = Members {
        robot_gone: vec![false; n],
        analyzer: true,
        planner: config.planner.has_planner(),
    };
    let progress = progress_bar(config.progress, scenario.ticks());
    let mut answered = vec![u32::MAX; n];
    let mut commands: Vec<RobotCommand> = (0..robots).map(RobotCommand::idle).collect();
    let period = Duration::from_secs_f64(scenario.dt());
    let mut newest_epoch = 0u64;
    let started = Instant::now();

    for tick in 0..scenario.ticks() {
        let tick_start = Instant::now();
        for (i, slot) in entries.iter_mut().enumerate() {
            *slot = match world.sense(i as u32) {
                Some(s) => wire::sense_entry(types[i], &s),
                None => RobotSense {
                    robot: i as u32,
                    ..Default::default()
                },
            };
        }
        let sensed = Instant::now();
        frames.send_with(
            n,
            |h| {
                h.tick = tick as u64;
                h.robots = robots;
            },
            |i| entries[i],
        )?;
        let sent = Instant::now();

        // Collect this tick's answers.
        let expected = |id: usize, gone: &[bool]| {
            !gone[id]
                && world
                    .robot(id as u32)
                    .is_some_and(|r| r.status != RobotStatus::Lost)
        };
        let mut outstanding = (0..n).filter(|&i| expected(i, &members.robot_gone)).count();
        let mut analyzer_done = !members.analyzer;
        let mut awaited_epoch: Option<u64> = None;
        let deadline = match config.clock {
            ClockMode::Lockstep => sent + config.tick_timeout,
            ClockMode::Realtime => tick_start + period,
        };
        loop {
            reports.drain(|r| {
                let id = r.meta.sender as usize;
                match r.kind {
                    REPORT_TICK if r.tick == tick as u64 && answered[id] != tick => {
                        answered[id] = tick;
                        commands[id] = wire::command(&r);
                        if r.control_latency_us > 0 && r.latency_fire != NONE {
                            m.control
                                .entry(r.latency_fire)
                                .or_insert(r.control_latency_us);
                        }
                        m.last_report[id] = Some(r);
                        if !members.robot_gone[id] {
                            outstanding = outstanding.saturating_sub(1);
                        }
                    }
                    REPORT_BYE => {
                        if !members.robot_gone[id] && answered[id] != tick {
                            outstanding = outstanding.saturating_sub(1);
                        }
                        members.robot_gone[id] = true;
                    }
                    _ => {}
                }
            })?;
            status_in.drain(|s| {
                if s.tick == tick as u64 {
                    analyzer_done = true;
                    if s.published_epoch > 0 && members.planner {
                        awaited_epoch = Some(s.published_epoch);
                    }
                }
                m.analyzer = Some(s);
            })?;
            assignments.drain(|view| {
                let h = view.header();
                if h.epoch > newest_epoch {
                    newest_epoch = h.epoch;
                    m.epochs += 1;
                    m.memory_hits += u64::from(h.memory_hit != 0);
                    m.solve.record_us(h.solve_us);
                }
            })?;
            let planner_done = awaited_epoch.is_none_or(|e| newest_epoch >= e);
            let all_in = outstanding == 0 && analyzer_done && planner_done;
            let left = deadline.saturating_duration_since(Instant::now());
            if (config.clock == ClockMode::Lockstep && all_in) || left.is_zero() {
                if !analyzer_done {
                    m.analyzer_missed += 1;
                }
                if !planner_done {
                    m.planner_missed += 1;
                }
                break;
            }
            if waiter.wait(left)? == Wake::Terminate {
                m.interrupted = true;
                break;
            }
        }
        let collected = Instant::now();
        for (id, command) in commands.iter_mut().enumerate() {
            if answered[id] != tick && expected(id, &members.robot_gone) {
                m.missed_ticks += 1;
                if config.clock == ClockMode::Lockstep {
                    // A robot that did not answer stands still this tick.
                    *command = RobotCommand::idle(id as u32);
                }
            }
        }
        if m.interrupted {
            break;
        }

        let step = world.step(&commands);
        let stepped = Instant::now();
        m.timeline.push(TimelineRow {
            tick,
            damage: step.damage,
            baseline_damage: step.baseline_damage,
            active_fires: world.burning_fires(),
            alive_robots: world.active_robots(),
            answered: answered.iter().filter(|&&t| t == tick).count(),
        });

        // Processes that died: a robot's body stops; the lockstep stops waiting for it.
        if tick % 16 == 15 || collected - sent >= config.tick_timeout {
            for (role, pid, status) in swarm.reap() {
                tracing::warn!(%role, pid, exit = describe_exit(status), tick, "process ended");
                match role {
                    Role::Robot(id) => {
                        members.robot_gone[id as usize] = true;
                        world.mark_lost(id);
                    }
                    Role::Analyzer => members.analyzer = false,
                    Role::Planner => members.planner = false,
                }
            }
        }

        m.sense.record(sensed - tick_start);
        m.frame.record(sent - sensed);
        m.robots.record(collected - sent);
        m.world.record(stepped - collected);
        m.tick.record(stepped - tick_start);
        m.ticks_done = tick + 1;
        progress.inc(1);
        if config.clock == ClockMode::Realtime {
            let next = tick_start + period;
            let now = Instant::now();
            if next > now {
                // Realtime pacing: the clock itself, not synchronisation.
                std::thread::sleep(next - now);
            }
        }
    }
    m.wall = started.elapsed();
    progress.finish_and_clear();

    // Stop: one frame with the stop flag; every process leaves, robots say bye.
    frames.send_with(0, |h| h.flags = FRAME_STOP, |_| RobotSense::default())?;
    let deadline = Instant::now() + Duration::from_secs(2);
    let mut left_to_leave = members.robot_gone.iter().filter(|g| !**g).count();
    while left_to_leave > 0 {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() || waiter.wait(left)? == Wake::Terminate {
            break;
        }
        reports.drain(|r| {
            if r.kind == REPORT_BYE {
                if !std::mem::replace(&mut members.robot_gone[r.meta.sender as usize], true) {
                    left_to_leave -= 1;
                }
                m.last_report[r.meta.sender as usize] = Some(r);
            }
        })?;
        status_in.drain(|s| m.analyzer = Some(s))?;
        assignments.drain(|_| {})?;
        presence.drain(|_| {})?;
    }
    let ports = [
        reports.stats(),
        status_in.stats(),
        assignments.stats(),
        presence.stats(),
    ];
    m.rejected_here = ports.iter().map(|s| s.rejected()).sum();
    m.dropped_here = ports.iter().map(|s| s.dropped()).sum();
    Ok(m)
}

fn progress_bar(enabled: bool, ticks: u32) -> indicatif::ProgressBar {
    if !enabled || ticks < 200 {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(ticks as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} tick {pos}/{len} [{bar:40}] {per_sec} eta {eta}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// Mean absolute error of the Analyzer's QualityDegree against the true qualities, over every
/// (robot type, fire type).
fn quality_error(scenario: &Scenario, status: &AnalyzerStatus) -> Option<f64> {
    let mut sum = 0.0;
    let mut count = 0usize;
    for (t, ty) in scenario.fleet().types.iter().enumerate() {
        for (k, truth) in ty.quality.iter().enumerate() {
            let learned = *status.quality.get(t)?.get(k)? as f64;
            sum += (learned - truth).abs();
            count += 1;
        }
    }
    (count > 0).then(|| sum / count as f64)
}

fn build_report(
    config: &RunConfig,
    world: &World,
    m: &Measured,
    robot_pids: Vec<u32>,
    leftovers: LeftoverCount,
) -> Report {
    let scenario = &config.scenario;
    let threats: Vec<ThreatLine> = world
        .threats()
        .into_iter()
        .map(|t| ThreatLine {
            id: t.id,
            fire_type: scenario
                .fire_types()
                .get(t.fire_type)
                .map(|f| f.name.clone())
                .unwrap_or_default(),
            appeared_tick: t.appeared_tick,
            removed_tick: t.removed_tick,
            danger: t.danger,
        })
        .collect();
    let reports: Vec<&RobotReport> = m.last_report.iter().flatten().collect();
    let mut rss: Vec<f64> = reports.iter().map(|r| r.rss_kib as f64 / 1024.0).collect();
    rss.sort_by(f64::total_cmp);
    let robot_resources = RobotResources {
        cpu_s_total: reports.iter().map(|r| r.cpu_time_us as f64 / 1e6).sum(),
        rss_mib_p50: rss.get(rss.len() / 2).copied().unwrap_or(0.0),
        rss_mib_max: rss.last().copied().unwrap_or(0.0),
    };
    let mut control = Latency::new();
    for us in m.control.values() {
        control.record_us(*us);
    }
    let removed: Vec<f64> = threats
        .iter()
        .filter_map(|t| t.removed_tick.map(|r| (r - t.appeared_tick) as f64))
        .collect();
    let wall_s = m.wall.as_secs_f64();
    let analyzer = m.analyzer.as_ref();
    Report {
        scenario: scenario.name().to_string(),
        scenario_origin: scenario.origin().to_string(),
        seed: scenario.seed(),
        ticks: m.ticks_done,
        clock: config.clock.name().to_string(),
        policy: config.planner.name().to_string(),
        robots: scenario.fleet().count,
        robot_pids,
        wall_s,
        ticks_per_s: if wall_s > 0.0 {
            m.ticks_done as f64 / wall_s
        } else {
            0.0
        },
        tick_ms: m.tick.percentiles(),
        tick_phases_ms: TickPhases {
            sense: m.sense.percentiles(),
            frame: m.frame.percentiles(),
            robots: m.robots.percentiles(),
            world: m.world.percentiles(),
        },
        damage: world.damage(),
        baseline_damage: world.baseline_damage(),
        prevented_fraction: world.prevented_fraction(),
        fires_removed: removed.len(),
        mean_ticks_to_removal: (!removed.is_empty())
            .then(|| removed.iter().sum::<f64>() / removed.len() as f64),
        threats,
        planner: PlannerSummary {
            algorithm: config.planner.name().to_string(),
            epochs: m.epochs,
            solve_ms: m.solve.percentiles(),
            memory_hits: m.memory_hits,
            missed_ticks: m.planner_missed,
        },
        analyzer: AnalyzerSummary {
            goals_inserted: analyzer.map_or(0, |a| a.goals_inserted),
            goals_removed: analyzer.map_or(0, |a| a.goals_removed),
            quality_error: analyzer.and_then(|a| quality_error(scenario, a)),
            missed_ticks: m.analyzer_missed,
        },
        control_latency_ms: control.percentiles(),
        bus: BusHealth {
            rejected: m.rejected_here
                + reports.iter().map(|r| r.rejected).sum::<u64>()
                + analyzer.map_or(0, |a| a.rejected),
            dropped: m.dropped_here
                + reports.iter().map(|r| r.dropped).sum::<u64>()
                + analyzer.map_or(0, |a| a.dropped),
            missed_ticks: m.missed_ticks,
        },
        robot_resources,
        robots_alive: world.active_robots(),
        interrupted: m.interrupted,
        leftovers,
    }
}

//! One swarm run: set up the bus, spawn the robots, drive the clock, write the results.
//!
//! # The tick protocol (lockstep)
//!
//! 1. The orchestrator publishes frame `t`: one sensing entry per robot, in one shared-memory
//!    sample, and wakes every robot with one notify.
//! 2. Each robot reads its own entry, decides, and publishes its report for `t`.
//! 3. The orchestrator sleeps until every live robot has answered for `t`, or until the tick
//!    bound passes; a robot that has not answered by then is counted as missed for `t` and
//!    stands still.
//! 4. The world steps with the commands; then frame `t + 1`.
//!
//! Robots decide from their frame alone, so the same seed and scenario give the same run.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus::topics::{FrameTopic, MapTopic, ReportTopic};
use bus::{
    Bus, BusConfig, BusError, FRAME_STOP, REPORT_BYE, REPORT_HELLO, REPORT_TICK, RobotReport,
    RobotSense, SENDER_ORCHESTRATOR, WaitSet, Wake,
};

use crate::render;
use crate::report::{
    BusHealth, Latency, LeftoverCount, OutputError, Report, RobotResources, ThreatLine, TickPhases,
    TimelineRow, timeline_csv, write_atomic,
};
use crate::scenario::{Capacity, Scenario, ScenarioError};
use crate::swarm::{Program, Role, Swarm, SwarmError, children_of_self, describe_exit};
use crate::wire;
use crate::world::{RobotCommand, RobotStatus, World};

/// How the clock advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ClockMode {
    /// Tick `t + 1` starts when every live robot has answered tick `t` (deterministic).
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
    /// Lockstep: how long to wait for a robot's answer before counting it missed.
    pub tick_timeout: Duration,
    /// How long robots may take to start and connect.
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
    /// Robots did not come up.
    #[error("{missing} of {robots} robots did not connect within {timeout:?}{detail}")]
    Startup {
        /// Robots missing.
        missing: usize,
        /// Robots expected.
        robots: u32,
        /// The bound.
        timeout: Duration,
        /// What is known about the missing ones.
        detail: String,
    },
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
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
struct Measured {
    wall: Duration,
    ticks_done: u32,
    tick: Latency,
    sense: Latency,
    frame: Latency,
    robots: Latency,
    world: Latency,
    missed_ticks: u64,
    rejected_here: u64,
    dropped_here: u64,
    last_report: Vec<Option<RobotReport>>,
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
    let bus_config = BusConfig::unique(&std::env::temp_dir(), robots)?;
    // Declared first, dropped last: the files go after the children and the ports.
    let files = RunFiles(bus_config.clone());
    let mut swarm = Swarm::new();
    let mut world = World::new(scenario);

    write_figure(&config.out_dir, "initial", &world, "initial state")?;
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
    let robot_pids: Vec<u32> = (0..robots)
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

/// The part of a run that holds bus ports: spawn, handshake, ticks, stop.
fn drive(
    config: &RunConfig,
    bus_config: &BusConfig,
    swarm: &mut Swarm,
    world: &mut World,
) -> Result<Measured, RunError> {
    let scenario = &config.scenario;
    let robots = scenario.fleet().count;
    let bus = Bus::join(bus_config, "orchestrator")?;
    let _services = bus.create_services()?;
    let mut map_out = bus.publisher::<MapTopic>(SENDER_ORCHESTRATOR)?;
    let mut frames = bus.slice_publisher::<FrameTopic>(SENDER_ORCHESTRATOR)?;
    let reports = bus.subscriber::<ReportTopic>()?;
    let set = WaitSet::new()?;
    let waiter = set.attach(&[&reports])?;

    let program = Program {
        exe: config.exe.clone(),
        common_args: bus_config.to_args(),
    };
    for id in 0..robots {
        let args: Vec<OsString> = vec!["--id".into(), id.to_string().into()];
        swarm.spawn(Role::Robot(id), &program, "robot", &args)?;
    }

    // Handshake: every robot says hello once its ports are up; then the map goes out, before
    // frame 0, so every robot has it when the first frame arrives.
    let mut hello = vec![false; robots as usize];
    let mut waiting = robots as usize;
    let deadline = Instant::now() + config.startup_timeout;
    while waiting > 0 {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            break;
        }
        if waiter.wait(left.min(Duration::from_millis(200)))? == Wake::Terminate {
            break;
        }
        reports.drain(|r| {
            if r.kind == REPORT_HELLO
                && !std::mem::replace(&mut hello[r.meta.sender as usize], true)
            {
                waiting -= 1;
            }
        })?;
        let ended = swarm.reap();
        if let Some((role, pid, status)) = ended.first() {
            return Err(RunError::Startup {
                missing: waiting,
                robots,
                timeout: config.startup_timeout,
                detail: format!(": {role} (pid {pid}) ended with {}", describe_exit(*status)),
            });
        }
    }
    if waiting > 0 {
        let first: Vec<String> = hello
            .iter()
            .enumerate()
            .filter(|(_, h)| !**h)
            .take(5)
            .map(|(i, _)| i.to_string())
            .collect();
        return Err(RunError::Startup {
            missing: waiting,
            robots,
            timeout: config.startup_timeout,
            detail: format!(" (robots {} …)", first.join(", ")),
        });
    }
    map_out.send(wire::world_map(scenario))?;

    let types: Vec<usize> = world.robots().iter().map(|r| r.robot_type).collect();
    let mut entries = vec![RobotSense::default(); robots as usize];
    let mut m = Measured {
        wall: Duration::ZERO,
        ticks_done: 0,
        tick: Latency::new(),
        sense: Latency::new(),
        frame: Latency::new(),
        robots: Latency::new(),
        world: Latency::new(),
        missed_ticks: 0,
        rejected_here: 0,
        dropped_here: 0,
        last_report: vec![None; robots as usize],
        timeline: Vec::with_capacity(scenario.ticks() as usize),
        interrupted: false,
    };
    let progress = progress_bar(config.progress, scenario.ticks());
    let mut gone = vec![false; robots as usize];
    let mut answered = vec![u32::MAX; robots as usize];
    let mut commands: Vec<RobotCommand> = (0..robots).map(RobotCommand::idle).collect();
    let period = Duration::from_secs_f64(scenario.dt());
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
            robots as usize,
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
        let mut outstanding = (0..robots as usize).filter(|&i| expected(i, &gone)).count();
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
                        m.last_report[id] = Some(r);
                        if !gone[id] {
                            outstanding = outstanding.saturating_sub(1);
                        }
                    }
                    REPORT_BYE => {
                        if !gone[id] && answered[id] != tick {
                            outstanding = outstanding.saturating_sub(1);
                        }
                        gone[id] = true;
                    }
                    _ => {}
                }
            })?;
            let lockstep_done = config.clock == ClockMode::Lockstep && outstanding == 0;
            let left = deadline.saturating_duration_since(Instant::now());
            if lockstep_done || left.is_zero() {
                break;
            }
            if waiter.wait(left)? == Wake::Terminate {
                m.interrupted = true;
                break;
            }
        }
        let collected = Instant::now();
        for id in 0..robots as usize {
            if answered[id] != tick && expected(id, &gone) {
                m.missed_ticks += 1;
                if config.clock == ClockMode::Lockstep {
                    // A robot that did not answer stands still this tick.
                    commands[id] = RobotCommand::idle(id as u32);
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

        // Processes that died: their bodies stop; the lockstep stops waiting for them.
        if tick % 16 == 15 || collected - sent >= config.tick_timeout {
            for (role, pid, status) in swarm.reap() {
                if let Role::Robot(id) = role {
                    tracing::warn!(
                        robot = id,
                        pid,
                        exit = describe_exit(status),
                        tick,
                        "robot process ended"
                    );
                    gone[id as usize] = true;
                    world.mark_lost(id);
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

    // Stop: one frame with the stop flag; robots say bye and exit.
    frames.send_with(0, |h| h.flags = FRAME_STOP, |_| RobotSense::default())?;
    let deadline = Instant::now() + Duration::from_secs(2);
    let mut left_to_leave = (0..robots as usize).filter(|&i| !gone[i]).count();
    while left_to_leave > 0 {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() || waiter.wait(left)? == Wake::Terminate {
            break;
        }
        reports.drain(|r| {
            if r.kind == REPORT_BYE && !std::mem::replace(&mut gone[r.meta.sender as usize], true) {
                left_to_leave -= 1;
            }
            if r.kind == REPORT_BYE {
                m.last_report[r.meta.sender as usize] = Some(r);
            }
        })?;
    }
    m.rejected_here = reports.stats().rejected();
    m.dropped_here = reports.stats().dropped();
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
    let wall_s = m.wall.as_secs_f64();
    Report {
        scenario: scenario.name().to_string(),
        scenario_origin: scenario.origin().to_string(),
        seed: scenario.seed(),
        ticks: m.ticks_done,
        clock: config.clock.name().to_string(),
        policy: "nearest".to_string(),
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
        fires_removed: threats.iter().filter(|t| t.removed_tick.is_some()).count(),
        threats,
        bus: BusHealth {
            rejected: m.rejected_here + reports.iter().map(|r| r.rejected).sum::<u64>(),
            dropped: m.dropped_here + reports.iter().map(|r| r.dropped).sum::<u64>(),
            missed_ticks: m.missed_ticks,
        },
        robot_resources,
        robots_alive: world.active_robots(),
        interrupted: m.interrupted,
        leftovers,
    }
}

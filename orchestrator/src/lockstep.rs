//! The clock of a run and the supervision of its processes: spawn, handshake, the lockstep
//! ticks, fault injection, detection, restarts, stop. See `run.rs` for the tick protocol.

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use bus::topics::{
    AnalyzerStatusTopic, AssignmentTopic, FrameTopic, MapTopic, PresenceTopic, ProblemTopic,
    ReportTopic,
};
use bus::{
    AnalyzerStatus, Bus, BusConfig, FRAME_STOP, NONE, PRESENCE_HELLO, REPORT_BYE, REPORT_HELLO,
    REPORT_READY, REPORT_TICK, ROLE_ANALYZER, ROLE_PLANNER, RobotReport, RobotSense,
    SENDER_ORCHESTRATOR, WaitSet, Wake,
};

use crate::faults::{Corrupt, Corruption, FaultRecord, FaultSignal, Restart};
use crate::report::{Latency, OutputError, TimelineRow, write_atomic};
use crate::run::{ClockMode, PlannerChoice, RunConfig, RunError, analyzer_config_for};
use crate::swarm::{Program, Role, Swarm, describe_exit};
use crate::wire;
use crate::world::{RobotCommand, RobotStatus, World};

/// After this long into a tick without all answers, the orchestrator checks for dead
/// children between waits (a dead process never answers; waiting out the tick bound for it
/// would stall the swarm).
const REAP_SLICE: Duration = Duration::from_millis(5);

/// What the tick loop measured.
#[derive(Debug, Default)]
pub(crate) struct Measured {
    pub wall: Duration,
    pub ticks_done: u32,
    pub tick: Latency,
    pub sense: Latency,
    pub frame: Latency,
    pub robots: Latency,
    pub world: Latency,
    pub missed_ticks: u64,
    pub analyzer_missed: u64,
    pub planner_missed: u64,
    pub rejected_here: u64,
    pub dropped_here: u64,
    /// Dead nodes whose shared memory the sweeper removed.
    pub dead_nodes_swept: u64,
    pub last_report: Vec<Option<RobotReport>>,
    pub analyzer: Option<AnalyzerStatus>,
    pub epochs: u64,
    pub memory_hits: u64,
    pub solve: Latency,
    /// Per fire: the first control latency a robot reported (first detection → assignment).
    pub control: BTreeMap<u32, u64>,
    pub timeline: Vec<TimelineRow>,
    pub interrupted: bool,
    /// Wall time the lockstep waited for restarts, outside every tick.
    pub restart_wait: Duration,
    pub faults: Vec<FaultRecord>,
    pub restarts: u32,
    pub goals_lost: u32,
    pub planner_rejected: u64,
    pub planner_dropped: u64,
    pub corrupted: Vec<Corrupt>,
}

/// Whether a process takes part in the lockstep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Liveness {
    /// Answers every tick.
    Up,
    /// Missed a tick: not waited for until it answers again (it may come back).
    Hung,
    /// Its process ended.
    Down,
}

/// A fault in flight: its record, and what is still to be seen of it.
#[derive(Debug)]
struct Injected {
    record: FaultRecord,
    role: Role,
    sent: Instant,
}

/// A robot whose process died while it had a goal: the goal is orphaned until an assignment
/// gives its fire to a live robot, or the fire is out.
#[derive(Debug, Clone, Copy)]
struct Orphan {
    fire: u32,
    since: u32,
}

/// The processes of the run as the lockstep sees them.
struct Crew {
    robots: Vec<Liveness>,
    analyzer: Liveness,
    planner: Liveness,
    injected: Vec<Injected>,
    restarts: BTreeMap<Role, u32>,
    /// Restarts waiting for their backoff.
    due: Vec<(Role, Instant)>,
    /// Restarted processes that have not said hello yet.
    starting: Vec<Role>,
    /// Arguments each non-robot role was started with (a restart repeats them).
    args: BTreeMap<Role, (&'static str, Vec<OsString>)>,
    /// The fire each robot works on in the assignment in force.
    assigned: Vec<Option<u32>>,
    orphans: Vec<Orphan>,
}

impl Crew {
    /// A restart is waiting for its backoff or for the new process's hello.
    fn restarting(&self) -> bool {
        !self.due.is_empty() || !self.starting.is_empty()
    }

    /// Takes the hellos on `presence`: a restarted process is back, waited for from the next
    /// tick. True if one came back (it needs the map again).
    fn take_hellos(
        &mut self,
        presence: &bus::Subscriber<PresenceTopic>,
        tick: u32,
    ) -> Result<bool, bus::BusError> {
        let mut rejoined = false;
        presence.drain(|p| {
            let role = match p.role {
                ROLE_ANALYZER => Role::Analyzer,
                _ => Role::Planner,
            };
            if p.state == PRESENCE_HELLO
                && let Some(l) = self.liveness_mut(role)
                && *l == Liveness::Down
            {
                *l = Liveness::Up;
                self.starting.retain(|r| *r != role);
                self.recovered(role, tick);
                rejoined = true;
            }
        })?;
        Ok(rejoined)
    }

    fn liveness_mut(&mut self, role: Role) -> Option<&mut Liveness> {
        match role {
            Role::Robot(id) => self.robots.get_mut(id as usize),
            Role::Analyzer => Some(&mut self.analyzer),
            Role::Planner => Some(&mut self.planner),
            Role::Orchestrator => None,
        }
    }

    /// Marks the open fault on `role` detected at `tick` (the first detection counts).
    fn detected(&mut self, role: Role, tick: u32) {
        for f in self
            .injected
            .iter_mut()
            .filter(|f| f.role == role && f.record.detected_tick.is_none())
        {
            f.record.detected_tick = Some(tick);
            f.record.detect_ms = Some(f.sent.elapsed().as_secs_f64() * 1e3);
        }
    }

    /// Marks the detected faults on `role` recovered at `tick`.
    fn recovered(&mut self, role: Role, tick: u32) {
        for f in self.injected.iter_mut().filter(|f| {
            f.role == role && f.record.detected_tick.is_some() && f.record.recovered_tick.is_none()
        }) {
            f.record.recovered_tick = Some(tick);
        }
    }
}

/// The part of a run that holds bus ports: spawn, handshake, ticks, stop.
pub(crate) fn drive(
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
    let sweeper = bus::liveness::Sweeper::start(bus_config)?;
    let mut map_out = bus.publisher::<MapTopic>(SENDER_ORCHESTRATOR)?;
    let mut frames = bus.slice_publisher::<FrameTopic>(SENDER_ORCHESTRATOR)?;
    let reports = bus.subscriber::<ReportTopic>()?;
    let status_in = bus.subscriber::<AnalyzerStatusTopic>()?;
    let assignments = bus.slice_subscriber::<AssignmentTopic>()?;
    let presence = bus.subscriber::<PresenceTopic>()?;
    let set = WaitSet::new()?;
    let waiter = set.attach(&[&reports, &status_in, &assignments, &presence])?;
    let reports_set = WaitSet::new()?;
    let reports_waiter = reports_set.attach(&[&reports])?;
    let presence_set = WaitSet::new()?;
    let presence_waiter = presence_set.attach(&[&presence])?;
    let mut corrupter = if config.faults.corruptions.is_empty() {
        None
    } else {
        Some(Corrupter {
            problems: bus.slice_publisher::<ProblemTopic>(SENDER_ORCHESTRATOR)?,
            assignments: bus.slice_publisher::<AssignmentTopic>(SENDER_ORCHESTRATOR)?,
            reports: bus.publisher::<ReportTopic>(0)?,
        })
    };

    // The run's own files (the Analyzer's configuration, the snapshots a restarted Analyzer
    // or planner resumes from) live in the bus root, which the run removes as a whole.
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
    let mut crew = Crew {
        robots: vec![Liveness::Up; n],
        analyzer: Liveness::Up,
        planner: if config.planner.has_planner() {
            Liveness::Up
        } else {
            Liveness::Down
        },
        injected: Vec::new(),
        restarts: BTreeMap::new(),
        due: Vec::new(),
        starting: Vec::new(),
        args: BTreeMap::new(),
        assigned: vec![None; n],
        orphans: Vec::new(),
    };
    let mut analyzer_args: Vec<OsString> = vec![
        "--config".into(),
        analyzer_file.into_os_string(),
        "--snapshot-file".into(),
        path_arg(run_dir.join("analyzer.snapshot")),
    ];
    if !config.planner.has_planner() {
        analyzer_args.push("--no-planning".into());
    }
    crew.args
        .insert(Role::Analyzer, ("analyzer", analyzer_args));
    if config.planner.has_planner() {
        let policy = match config.planner {
            PlannerChoice::FipsNomem => "fips-nomem",
            PlannerChoice::Greedy => "greedy",
            _ => "fips",
        };
        let iterations = config.planner_iterations.max(1);
        let args: Vec<OsString> = vec![
            "--policy".into(),
            policy.into(),
            "--seed".into(),
            scenario.seed().to_string().into(),
            "--iterations".into(),
            iterations.to_string().into(),
            "--stall-iterations".into(),
            iterations.div_ceil(2).to_string().into(),
            "--memory-file".into(),
            path_arg(run_dir.join("planner-memory.json")),
        ];
        crew.args.insert(Role::Planner, ("planner", args));
    }
    for (role, (sub, args)) in &crew.args {
        swarm.spawn(*role, &program, sub, args)?;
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
    let progress = progress_bar(config.progress, scenario.ticks());
    let mut answered = vec![u32::MAX; n];
    let mut commands: Vec<RobotCommand> = (0..robots).map(RobotCommand::idle).collect();
    let period = Duration::from_secs_f64(scenario.dt());
    let mut newest_epoch = 0u64;
    let epoch_ticks = scenario.planning().epoch_ticks.max(1);
    let started = Instant::now();

    for tick in 0..scenario.ticks() {
        if config.clock == ClockMode::Lockstep && crew.restarting() {
            // The world waits for a supervised restart (backoff, start-up, hello). It takes
            // tens of milliseconds of wall time, far less than one tick of the scenario, but
            // hundreds of lockstep ticks would pass meanwhile: wall time must not leak into
            // simulated time. Bounded by the start-up timeout; then the run goes on without it.
            let since = Instant::now();
            while crew.restarting() {
                if since.elapsed() >= config.startup_timeout {
                    tracing::warn!(
                        tick,
                        "a restart did not come up in time; going on without it"
                    );
                    crew.starting.clear();
                    break;
                }
                if presence_waiter.wait(REAP_SLICE)? == Wake::Terminate {
                    m.interrupted = true;
                    break;
                }
                if swarm.child_event() {
                    reap(&sweeper, swarm, &mut crew, world, tick, &config.restart);
                }
                restart_due(swarm, &program, &mut crew, &mut m)?;
                if crew.take_hellos(&presence, tick)? {
                    map_out.send(wire::world_map(scenario))?;
                }
            }
            m.restart_wait += since.elapsed();
            if m.interrupted {
                break;
            }
        }
        let tick_start = Instant::now();
        inject(config, swarm, &mut crew, tick);
        if let Some(c) = corrupter.as_mut() {
            for corrupt in config.faults.corruptions.iter().filter(|c| c.tick == tick) {
                c.send(corrupt.kind, n, newest_epoch)?;
                m.corrupted.push(*corrupt);
                tracing::info!(kind = ?corrupt.kind, tick, "malformed sample published");
            }
        }
        if swarm.child_event() {
            reap(&sweeper, swarm, &mut crew, world, tick, &config.restart);
        }
        restart_due(swarm, &program, &mut crew, &mut m)?;

        for (i, slot) in entries.iter_mut().enumerate() {
            *slot = match world.sense(i as u32) {
                Some(s) => wire::sense_entry(types[i], &s),
                None => RobotSense {
                    robot: i as u32,
                    ..Default::default()
                },
            };
        }
        let lost = world
            .robots()
            .iter()
            .filter(|r| r.status == RobotStatus::Lost)
            .count() as u32;
        let sensed = Instant::now();
        frames.send_with(
            n,
            |h| {
                h.tick = tick as u64;
                h.robots = robots;
                h.lost = lost;
            },
            |i| entries[i],
        )?;
        let sent = Instant::now();

        // Collect this tick's answers.
        // A robot whose process is gone is Down (and its body lost) from the moment it is reaped.
        let waited_for = |id: usize, crew: &Crew| crew.robots[id] == Liveness::Up;
        let mut outstanding = (0..n).filter(|&i| waited_for(i, &crew)).count();
        let analyzer_awaited = crew.analyzer == Liveness::Up;
        let mut analyzer_done = !analyzer_awaited;
        let mut awaited_epoch: Option<u64> = None;
        let deadline = match config.clock {
            ClockMode::Lockstep => sent + config.tick_timeout,
            ClockMode::Realtime => tick_start + period,
        };
        let mut last_reap = sent;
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
                        if crew.robots[id] == Liveness::Up {
                            outstanding = outstanding.saturating_sub(1);
                        } else if crew.robots[id] == Liveness::Hung {
                            // Back from a hang: waited for again from the next tick.
                            crew.robots[id] = Liveness::Up;
                            crew.recovered(Role::Robot(id as u32), tick);
                        }
                    }
                    REPORT_BYE => {
                        if crew.robots[id] == Liveness::Up && answered[id] != tick {
                            outstanding = outstanding.saturating_sub(1);
                        }
                        // It leaves cleanly (SIGTERM): that is its fault's detection.
                        crew.robots[id] = Liveness::Down;
                        crew.detected(Role::Robot(id as u32), tick);
                    }
                    _ => {}
                }
            })?;
            status_in.drain(|s| {
                if s.tick == tick as u64 {
                    analyzer_done = true;
                    if s.published_epoch > 0 && crew.planner == Liveness::Up {
                        awaited_epoch = Some(s.published_epoch);
                    }
                }
                if crew.analyzer == Liveness::Hung {
                    crew.analyzer = Liveness::Up;
                    crew.recovered(Role::Analyzer, tick);
                }
                m.analyzer = Some(s);
            })?;
            assignments.drain(|view| {
                let h = *view.header();
                if h.epoch <= newest_epoch {
                    assignments.reject(bus::Rejection::Stale {
                        field: "assignment.epoch",
                    });
                    return;
                }
                // Only a whole, valid assignment moves the epoch on (a malformed one with a
                // far epoch must not hide the real ones that follow).
                let Ok(orders) = view.entries() else { return };
                newest_epoch = h.epoch;
                m.planner_rejected = m.planner_rejected.max(h.rejected);
                m.planner_dropped = m.planner_dropped.max(h.dropped);
                m.epochs += 1;
                m.memory_hits += u64::from(h.memory_hit != 0);
                m.solve.record_us(h.solve_us);
                take_assignment(&mut crew, &h, orders, tick);
                if crew.planner == Liveness::Hung {
                    crew.planner = Liveness::Up;
                    crew.recovered(Role::Planner, tick);
                }
            })?;
            if crew.take_hellos(&presence, tick)? {
                // The map again, for the newcomer (history reaches a late subscriber only
                // with the next send); the others already have it and ignore it.
                map_out.send(wire::world_map(scenario))?;
            }
            let planner_done = awaited_epoch.is_none_or(|e| newest_epoch >= e);
            let all_in = outstanding == 0 && analyzer_done && planner_done;
            let now = Instant::now();
            let left = deadline.saturating_duration_since(now);
            if (config.clock == ClockMode::Lockstep && all_in) || left.is_zero() {
                break;
            }
            if now - last_reap >= REAP_SLICE || swarm.child_event() {
                last_reap = now;
                if reap(&sweeper, swarm, &mut crew, world, tick, &config.restart) {
                    // The dead are no longer waited for.
                    outstanding = (0..n)
                        .filter(|&i| waited_for(i, &crew) && answered[i] != tick)
                        .count();
                    analyzer_done |= crew.analyzer != Liveness::Up;
                    if crew.planner != Liveness::Up {
                        awaited_epoch = None;
                    }
                    continue;
                }
            }
            // Wake at least every REAP_SLICE to look for dead children (a dead process never
            // answers). With only robot reports outstanding, sleep until all of them are in
            // (one wake-up instead of one per report).
            let slice = left.min(
                REAP_SLICE
                    .saturating_sub(now - last_reap)
                    .max(Duration::from_micros(100)),
            );
            let wake = if analyzer_done && planner_done {
                reports_waiter.wait_for(slice, outstanding.max(1) as u32)?
            } else {
                waiter.wait(slice)?
            };
            if wake == Wake::Terminate {
                m.interrupted = true;
                break;
            }
        }
        let collected = Instant::now();
        if analyzer_awaited && !analyzer_done {
            m.analyzer_missed += 1;
            if crew.analyzer == Liveness::Up {
                crew.analyzer = Liveness::Hung;
                crew.detected(Role::Analyzer, tick);
            }
        }
        if awaited_epoch.is_some_and(|e| newest_epoch < e) {
            m.planner_missed += 1;
            if crew.planner == Liveness::Up {
                crew.planner = Liveness::Hung;
                crew.detected(Role::Planner, tick);
            }
        }
        for (id, command) in commands.iter_mut().enumerate() {
            if answered[id] == tick {
                continue;
            }
            if waited_for(id, &crew) {
                m.missed_ticks += 1;
                // Hung until it answers again; the swarm does not wait for it meanwhile.
                crew.robots[id] = Liveness::Hung;
                crew.detected(Role::Robot(id as u32), tick);
            }
            if config.clock == ClockMode::Lockstep || crew.robots[id] != Liveness::Up {
                // A robot that did not answer stands still this tick.
                *command = RobotCommand::idle(id as u32);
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
        // Orphaned goals whose fire went out are no longer at stake.
        crew.orphans
            .retain(|o| world.fire(o.fire).is_some_and(|f| f.is_burning()));
        if swarm.child_event() {
            reap(&sweeper, swarm, &mut crew, world, tick, &config.restart);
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
    // A goal orphaned by a robot's death, never reassigned, whose fire still burned an epoch
    // after the death: lost.
    m.goals_lost = crew
        .orphans
        .iter()
        .filter(|o| o.since + epoch_ticks <= m.ticks_done)
        .count() as u32;

    // Stop: one frame with the stop flag; every process leaves, robots say bye. A stopped
    // (hung) process is continued so that it can leave too.
    for role in crew
        .injected
        .iter()
        .filter(|f| f.record.signal == FaultSignal::Stop)
        .map(|f| f.role)
    {
        swarm.signal(role, libc::SIGCONT);
    }
    frames.send_with(0, |h| h.flags = FRAME_STOP, |_| RobotSense::default())?;
    let deadline = Instant::now() + Duration::from_secs(2);
    let mut left_to_leave = crew.robots.iter().filter(|l| **l != Liveness::Down).count();
    while left_to_leave > 0 {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() || waiter.wait(left)? == Wake::Terminate {
            break;
        }
        reports.drain(|r| {
            if r.kind == REPORT_BYE {
                let id = r.meta.sender as usize;
                if std::mem::replace(&mut crew.robots[id], Liveness::Down) != Liveness::Down {
                    left_to_leave -= 1;
                }
                m.last_report[id] = Some(r);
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
    m.faults = crew.injected.into_iter().map(|f| f.record).collect();
    m.dead_nodes_swept = sweeper.finish();
    Ok(m)
}

fn path_arg(p: PathBuf) -> OsString {
    p.into_os_string()
}

/// Publishes malformed samples, as a buggy or hostile process would: every receiver must
/// reject them, count them and keep running on its last good state.
struct Corrupter {
    problems: bus::SlicePublisher<ProblemTopic>,
    assignments: bus::SlicePublisher<AssignmentTopic>,
    reports: bus::Publisher<ReportTopic>,
}

impl Corrupter {
    fn send(&mut self, kind: Corruption, robots: usize, newest_epoch: u64) -> Result<(), RunError> {
        let far_epoch = u64::MAX / 2;
        match kind {
            Corruption::Problem => self.problems.send_with(
                1,
                |h| {
                    h.epoch = far_epoch;
                    h.n_goals = 1;
                    h.n_robots = 1;
                    h.goals[0].weight = 1.0;
                },
                |_| bus::Candidate {
                    robot: 0,
                    goal: 0,
                    effect: f32::NAN,
                    cost: 0.0,
                },
            )?,
            Corruption::Assignment => self.assignments.send_with(
                robots,
                |h| {
                    h.epoch = far_epoch;
                    h.n_goals = 0;
                },
                |_| bus::RobotOrder {
                    goal: bus::MAX_GOALS as u32 + 7,
                },
            )?,
            Corruption::StaleAssignment => self.assignments.send_with(
                robots,
                |h| h.epoch = newest_epoch.saturating_sub(1).max(1),
                |_| bus::RobotOrder::default(),
            )?,
            Corruption::Report => {
                let mut r = RobotReport {
                    kind: REPORT_TICK,
                    ..Default::default()
                };
                r.velocity.x = f32::NAN;
                self.reports.send(r)?;
            }
        }
        Ok(())
    }
}

/// Sends this tick's faults and resumes.
fn inject(config: &RunConfig, swarm: &Swarm, crew: &mut Crew, tick: u32) {
    for fault in config.faults.faults.iter().filter(|f| f.tick == tick) {
        if fault.target == Role::Orchestrator {
            // The test of the children's orphan handling: die as a crash would.
            // SAFETY: kill(2) on this process's own pid.
            unsafe { libc::kill(libc::getpid(), libc::SIGKILL) };
        }
        let Some(pid) = swarm.pid(fault.target) else {
            continue;
        };
        if swarm.signal(fault.target, fault.signal.number()) {
            tracing::info!(target = %fault.target, pid, signal = %fault.signal, tick, "fault injected");
            crew.injected.push(Injected {
                record: FaultRecord {
                    target: fault.target.to_string(),
                    pid,
                    signal: fault.signal,
                    tick,
                    detected_tick: None,
                    detect_ms: None,
                    recovered_tick: None,
                },
                role: fault.target,
                sent: Instant::now(),
            });
        }
    }
    for resume in config.faults.resumes.iter().filter(|r| r.tick == tick) {
        if swarm.signal(resume.target, libc::SIGCONT) {
            tracing::info!(target = %resume.target, tick, "resumed");
        }
    }
}

/// Starts again the processes whose restart backoff has passed.
fn restart_due(
    swarm: &mut Swarm,
    program: &Program,
    crew: &mut Crew,
    m: &mut Measured,
) -> Result<(), RunError> {
    let now = Instant::now();
    let (due, later): (Vec<_>, Vec<_>) = crew.due.drain(..).partition(|(_, at)| *at <= now);
    crew.due = later;
    for (role, _) in due {
        let Some((sub, args)) = crew.args.get(&role) else {
            continue;
        };
        let pid = swarm.spawn(role, program, sub, args)?;
        crew.starting.push(role);
        *crew.restarts.entry(role).or_default() += 1;
        m.restarts += 1;
        tracing::info!(%role, pid, "restarted");
    }
    Ok(())
}

/// Collects children that ended and acts on them: a robot's body is lost and its goal
/// orphaned; a dead Analyzer or planner is restarted under the policy. Sweeps the dead nodes'
/// shared memory. Returns true if anything ended.
fn reap(
    sweeper: &bus::liveness::Sweeper,
    swarm: &mut Swarm,
    crew: &mut Crew,
    world: &mut World,
    tick: u32,
    restart: &Restart,
) -> bool {
    let ended = swarm.reap();
    if ended.is_empty() {
        return false;
    }
    for (role, pid, status) in &ended {
        tracing::warn!(%role, pid, exit = describe_exit(*status), tick, "process ended");
        crew.detected(*role, tick);
        if let Some(l) = crew.liveness_mut(*role) {
            *l = Liveness::Down;
        }
        match *role {
            Role::Robot(id) => {
                world.mark_lost(id);
                if let Some(fire) = crew.assigned.get_mut(id as usize).and_then(Option::take) {
                    crew.orphans.push(Orphan { fire, since: tick });
                }
            }
            Role::Analyzer | Role::Planner => {
                crew.starting.retain(|r| r != role);
                let done = crew.restarts.get(role).copied().unwrap_or(0);
                if let Some(wait) = restart.decide(status.success(), done) {
                    crew.due.push((*role, Instant::now() + wait));
                }
            }
            Role::Orchestrator => {}
        }
    }
    // Stale shared memory of the dead goes (and their peers hear of it) on the sweeper's
    // thread: a sweep takes tens of milliseconds and must not stall the tick.
    sweeper.request();
    true
}

/// Takes a new assignment as the one in force: which fire each robot works on. Orphaned goals
/// whose fire a live robot now has are reassigned; a robot's recovery from its loss is the
/// first assignment after it.
fn take_assignment(
    crew: &mut Crew,
    header: &bus::AssignmentHeader,
    orders: &[bus::RobotOrder],
    tick: u32,
) {
    let goals = header.goals();
    for (id, order) in orders.iter().enumerate() {
        if let Some(slot) = crew.assigned.get_mut(id) {
            *slot = goals.get(order.goal as usize).map(|g| g.fire);
        }
    }
    let covered: Vec<u32> = crew
        .assigned
        .iter()
        .zip(&crew.robots)
        .filter(|(_, l)| **l != Liveness::Down)
        .filter_map(|(f, _)| *f)
        .collect();
    crew.orphans.retain(|o| !covered.contains(&o.fire));
    let dead: Vec<Role> = crew
        .robots
        .iter()
        .enumerate()
        .filter(|(_, l)| **l == Liveness::Down)
        .map(|(i, _)| Role::Robot(i as u32))
        .collect();
    for role in dead {
        crew.recovered(role, tick);
    }
}

/// Waits until every robot has sent a report of `kind` and `others` (asked after every
/// wake-up) says the other processes are there too. Fails when the timeout passes, on a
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

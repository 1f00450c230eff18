//! The clock of a run and the supervision of its processes.
//!
//! `drive` opens the orchestrator's ports and takes a `Lockstep` through its phases: `spawn`
//! the processes (and the recorder, `record`), `handshake`, then per tick `hold_for_restarts`,
//! `inject` faults, `publish_truth` (observed runs), `publish_frame`, `collect_answers`,
//! `judge_missed`, `step` the world; at the end `stop`.
//! Whom a tick waits for and when it closes is the `gate`; who is up, hung or down, and what
//! became of each fault, is the `crew`.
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

mod bids;
mod collect;
mod crew;
mod gate;
mod pace;
mod ports;
mod record;
mod spawn;
mod supervise;

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::time::{Duration, Instant};

use bus::liveness::Sweeper;
use bus::{AnalyzerStatus, Bus, BusConfig, FrameFlags, ReportKind, RobotReport, RobotSense, Wake};
use indicatif::ProgressBar;

use crate::config::{ClockMode, PlannerChoice, PlanningScheduling, RobotScheduling, RunConfig};
use crate::consensus::ConsensusWatch;
use crate::error::RunError;
use crate::faults::{Corrupt, FaultRecord};
use crate::remote::{Hosts, Remote};
use crate::report::{Latency, TimelineRow};
use crate::scenario::Scenario;
use crate::swarm::{Program, Role, Swarm};
use crate::trace::Trace;
use crate::usage;
use crate::wire;
use crate::world::{RobotCommand, RobotStatus, World};
use crew::Crew;
use gate::Gate;
use pace::Pacer;
use ports::{Inbox, Outbox, Waiters};
pub use spawn::analyzer_config_for;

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
    pub goals_orphaned: u32,
    pub planner_rejected: u64,
    pub planner_dropped: u64,
    pub corrupted: Vec<Corrupt>,
    /// The hosts of a run with remote robots.
    pub hosts: Option<Hosts>,
    /// Each robot's host (`local` or the host's name); empty without remote robots.
    pub robot_hosts: Vec<String>,
    /// The recorder of an observed run.
    pub recorder: record::RecorderSeen,
    /// The run for `replay.html`.
    pub trace: Trace,
    /// From the first spawn until frame 0 could go out (every process up and ready).
    pub startup: Duration,
    /// Robot-ticks of robots whose process ran (what answers were due) and how many of them
    /// came late or not at all, whatever the clock.
    pub robot_ticks: u64,
    pub robot_ticks_late: u64,
    /// Realtime clock: its schedule, with how late ticks started and ended.
    pub pacer: Option<Pacer>,
    /// CPU time over the tick loop, per role.
    pub cpu: usage::TickLoopCpu,
    /// Each robot process's memory right after the last tick.
    pub robot_memory: Vec<usage::Memory>,
    /// CBBA runs: what the robots' bids showed.
    pub consensus: Option<ConsensusWatch>,
}

/// The part of a run that holds bus ports: spawn, handshake, ticks, stop.
pub(crate) fn drive(
    config: &RunConfig,
    bus_config: &BusConfig,
    swarm: &mut Swarm,
    world: &mut World,
    remote: Option<Remote>,
) -> Result<Measured, RunError> {
    // Fresh and private before anything of the run exists: no other user can plant files in it.
    bus_config.create_root()?;
    let bus = Bus::join(bus_config, "orchestrator")?;
    let _services = bus.create_services()?;
    let sweeper = Sweeper::start(bus_config)?;
    let cbba = config.planner == PlannerChoice::Cbba;
    let (outbox, inbox) = ports::open(&bus, &config.faults, config.observed(), cbba)?;
    let ports = Ports {
        inbox: &inbox,
        waiters: inbox.waiters()?,
        outbox,
        sweeper,
    };
    let program = Program {
        exe: config.exe.clone(),
        common_args: bus_config.to_args(),
        batch_robots: config.robot_scheduling == RobotScheduling::Batch,
        idle_planning: config.planning_scheduling == PlanningScheduling::Idle,
    };
    let mut lockstep = Lockstep::new(config, program, ports, swarm, world, remote);
    let spawned = Instant::now();
    // The recorder first: subscribed before any other process exists, it sees every hello.
    lockstep.spawn_recorder(bus_config)?;
    lockstep.spawn(bus_config)?;
    lockstep.handshake()?;
    let cpu = usage::CpuSnapshot::take(lockstep.swarm);
    lockstep.m.startup = spawned.elapsed();
    lockstep.ticks()?;
    lockstep.m.cpu = cpu.until_now(lockstep.swarm, lockstep.m.ticks_done);
    lockstep.m.robot_memory = usage::robot_memory(lockstep.swarm);
    lockstep.stop()
}

/// The lockstep's ends of the bus.
#[derive(Debug)]
struct Ports<'i> {
    inbox: &'i Inbox,
    waiters: Waiters<'i>,
    outbox: Outbox,
    /// Removes the dead's shared memory off the tick path.
    sweeper: Sweeper,
}

/// A run's clock: its ports, processes, world, and what it measured.
#[derive(Debug)]
pub(crate) struct Lockstep<'r> {
    config: &'r RunConfig,
    ports: Ports<'r>,
    swarm: &'r mut Swarm,
    world: &'r mut World,
    program: Program,
    /// The robots on other hosts and the link to them, if any.
    remote: Option<Remote>,
    /// What each non-robot role was started with (a restart repeats it).
    launch: BTreeMap<Role, (&'static str, Vec<OsString>)>,
    crew: Crew,
    gate: Gate,
    /// The newest assignment epoch taken.
    newest_epoch: u64,
    /// Each robot's command for the world's next step.
    commands: Vec<RobotCommand>,
    /// The frame being built.
    entries: Vec<RobotSense>,
    /// Each robot's type.
    types: Vec<usize>,
    m: Measured,
}

impl<'r> Lockstep<'r> {
    fn new(
        config: &'r RunConfig,
        program: Program,
        ports: Ports<'r>,
        swarm: &'r mut Swarm,
        world: &'r mut World,
        remote: Option<Remote>,
    ) -> Self {
        let scenario = &config.scenario;
        let robots = scenario.fleet().count;
        let n = robots as usize;
        let period = Duration::from_secs_f64(scenario.dt());
        Self {
            crew: Crew::new(
                n,
                config.planner.has_analyzer(),
                config.planner.has_planner(),
            ),
            gate: Gate::new(n, config.clock, config.tick_timeout, period),
            launch: BTreeMap::new(),
            newest_epoch: 0,
            commands: (0..robots).map(RobotCommand::idle).collect(),
            entries: vec![RobotSense::default(); n],
            types: world.robots().iter().map(|r| r.robot_type).collect(),
            m: Measured {
                last_report: vec![None; n],
                trace: Trace::new(world),
                timeline: Vec::with_capacity(scenario.ticks() as usize),
                consensus: (config.planner == PlannerChoice::Cbba)
                    .then(|| ConsensusWatch::new(config.cbba.comm_range)),
                ..Default::default()
            },
            config,
            ports,
            swarm,
            world,
            program,
            remote,
        }
    }

    fn scenario(&self) -> &'r Scenario {
        &self.config.scenario
    }

    fn robots(&self) -> usize {
        self.commands.len()
    }

    /// Every tick of the scenario, until the end or an interruption.
    fn ticks(&mut self) -> Result<(), RunError> {
        let ticks = self.scenario().ticks();
        let progress = progress_bar(self.config.progress, ticks);
        tracing::info!(
            robots = self.robots(),
            ticks,
            "every process is ready; the clock starts"
        );
        let started = Instant::now();
        if self.config.clock == ClockMode::Realtime {
            realtime_timer_slack();
            self.m.pacer = Some(Pacer::new(
                started,
                Duration::from_secs_f64(self.scenario().dt()),
            ));
        }
        for tick in 0..ticks {
            if !self.tick(tick, &progress)? {
                break;
            }
        }
        self.m.wall = started.elapsed();
        progress.finish_and_clear();
        let epoch_ticks = self.scenario().planning().epoch_ticks.max(1);
        self.m.goals_lost = self.crew.goals_lost(self.m.ticks_done, epoch_ticks);
        self.m.goals_orphaned = self.crew.goals_orphaned();
        Ok(())
    }

    /// One tick, phase by phase. False if the run was interrupted.
    fn tick(&mut self, tick: u32, progress: &ProgressBar) -> Result<bool, RunError> {
        if self.config.clock == ClockMode::Lockstep && self.crew.restarting() {
            self.hold_for_restarts(tick)?;
            if self.m.interrupted {
                return Ok(false);
            }
        }
        let started = Instant::now();
        // Under the realtime clock the tick's period counts from when it was due.
        let due = self.m.pacer.as_mut().map_or(started, |p| p.begin(started));
        self.inject(tick)?;
        self.supervise(tick)?;
        self.publish_truth(tick)?;
        let (sensed, sent) = self.publish_frame(tick)?;
        self.collect_answers(tick, due, sent)?;
        self.take_bids(tick, started)?;
        let collected = Instant::now();
        self.judge_missed(tick);
        self.judge_recorder(tick);
        if self.m.interrupted {
            return Ok(false);
        }
        let stepped = self.step(tick);

        self.m.sense.record(sensed - started);
        self.m.frame.record(sent - sensed);
        self.m.robots.record(collected - sent);
        self.m.world.record(stepped - collected);
        self.m.tick.record(stepped - started);
        self.m.ticks_done = tick + 1;
        progress.inc(1);
        if let Some(pacer) = &mut self.m.pacer {
            let next = pacer.end(stepped);
            let now = Instant::now();
            if next > now {
                // Realtime pacing: the clock itself, not synchronisation.
                std::thread::sleep(next - now);
            }
        }
        Ok(true)
    }

    /// Senses every robot and publishes frame `tick`. Returns when the sensing was done and
    /// when the frame went out.
    fn publish_frame(&mut self, tick: u32) -> Result<(Instant, Instant), RunError> {
        for (i, slot) in self.entries.iter_mut().enumerate() {
            *slot = match self.world.sense(i as u32) {
                Some(s) => wire::sense_entry(self.types[i], &s),
                None => RobotSense {
                    robot: i as u32,
                    ..Default::default()
                },
            };
        }
        let lost = self
            .world
            .robots()
            .iter()
            .filter(|r| r.status == RobotStatus::Lost)
            .count() as u32;
        let sensed = Instant::now();
        let entries = &self.entries;
        let robots = entries.len() as u32;
        let epoch = u32::try_from(self.newest_epoch).unwrap_or(u32::MAX);
        self.ports.outbox.frames.send_with(
            entries.len(),
            |h| {
                h.tick = tick as u64;
                h.robots = robots;
                h.lost = lost;
                h.epoch = epoch;
            },
            |i| entries[i],
        )?;
        Ok((sensed, Instant::now()))
    }

    /// Steps the world with the commands and records the tick. Returns when the step was done.
    fn step(&mut self, tick: u32) -> Instant {
        let step = self.world.step(&self.commands);
        let stepped = Instant::now();
        self.m.timeline.push(TimelineRow {
            tick,
            damage: step.damage,
            baseline_damage: step.baseline_damage,
            active_fires: self.world.burning_fires(),
            alive_robots: self.world.active_robots(),
            answered: self.gate.answered_count(),
        });
        let world = &*self.world;
        self.m.trace.record(world, self.crew.assigned());
        self.crew
            .forget_extinguished(|fire| world.fire(fire).is_some_and(|f| f.is_burning()));
        if self.swarm.child_event() {
            self.reap(tick);
        }
        stepped
    }

    /// One frame with the stop flag: every process leaves, robots say bye. A stopped (hung)
    /// process is continued so that it can leave too. Returns what the run measured.
    fn stop(mut self) -> Result<Measured, RunError> {
        for role in self.crew.stopped_by_faults() {
            self.swarm.signal(role, libc::SIGCONT);
        }
        self.ports.outbox.frames.send_with(
            0,
            |h| h.flags = FrameFlags::STOP,
            |_| RobotSense::default(),
        )?;
        let deadline = Instant::now() + Duration::from_secs(2);
        let inbox = self.ports.inbox;
        let mut left_to_leave = self.crew.robots_running();
        while left_to_leave > 0 {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() || self.ports.waiters.any.wait(left)? == Wake::Terminate {
                break;
            }
            let (crew, m) = (&mut self.crew, &mut self.m);
            inbox.reports.drain(|r| {
                if r.kind == ReportKind::BYE {
                    let id = r.meta.sender as usize;
                    if crew.stopped(id) {
                        left_to_leave -= 1;
                    }
                    m.last_report[id] = Some(r);
                }
            })?;
            inbox.status.drain(|s| m.analyzer = Some(s))?;
            inbox.assignments.drain(|_| {})?;
            inbox.presence.drain(|_| {})?;
            if let Some(bids) = &inbox.bids {
                bids.drain(|_| {})?;
            }
        }
        self.finish_recording()?;
        (self.m.rejected_here, self.m.dropped_here) = inbox.rejected_dropped();
        if let Some(remote) = self.remote.take() {
            self.m.robot_hosts = remote.robot_hosts();
            self.m.hosts = Some(remote.finish());
        }
        self.m.faults = self.crew.into_faults();
        self.m.dead_nodes_swept = self.ports.sweeper.finish();
        Ok(self.m)
    }
}

/// The realtime clock wakes on its due times within a few microseconds, not the default 50 µs
/// of timer slack (a tenth of a 500 Hz period added to every sleep).
fn realtime_timer_slack() {
    const SLACK_NS: libc::c_ulong = 1_000;
    // SAFETY: PR_SET_TIMERSLACK takes a value and touches no memory of ours.
    if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, SLACK_NS) } != 0 {
        tracing::debug!(
            error = %std::io::Error::last_os_error(),
            "timer slack unchanged"
        );
    }
}

fn progress_bar(enabled: bool, ticks: u32) -> ProgressBar {
    if !enabled || ticks < 200 {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(ticks as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} tick {pos}/{len} [{bar:40}] {per_sec} eta {eta}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

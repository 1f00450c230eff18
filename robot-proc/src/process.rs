//! One robot as an OS process on the bus: wait for a frame, decide, report.

use std::time::Duration;

use bus::topics::{AssignmentTopic, FrameTopic, IN_FORCE_WAIT, MapTopic, ReportTopic};
use bus::{
    BodyStatus, Bus, BusConfig, BusError, ControllerStatus, Ending, FrameFlags, GoalSpec,
    MAX_SEEN_FIRES, NONE, Rejection, ReportKind, RobotReport, RobotSense, Until, WaitSet, Wake,
    WorldMap,
};
use nav::{Map, Point, Segment};

use crate::consensus::{Consensus, ConsensusArgs, ConsensusError, peers};
use crate::controller::{
    Command, Controller, ControllerConfig, ControllerError, FireSeen, Order, RobotParams, Sensing,
    Status,
};
use crate::resources::{MappedOnUse, ResourceProbe};
use cbba::robot::Peer;

/// Which policy the robot follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Policy {
    /// No planner: the robot takes the nearest fire it has detected itself.
    Nearest,
    /// The planner's assignment: the robot works the goal it is given, explores without one.
    Planner,
    /// No Analyzer, no planner: the robots allocate among themselves with CBBA over the bus.
    Cbba,
}

/// Command line of a robot process.
#[derive(Debug, Clone, clap::Args)]
pub struct RobotArgs {
    /// This robot's id (its index in the run's frames); with several `--kind`s, the first of
    /// the consecutive ids this process hosts.
    #[arg(long)]
    pub id: u32,
    /// This robot's type (index into the map's robot kinds): what hardware it runs on. A list
    /// (`--kind 0,0,1`) hosts one robot per entry in this process, ids `id`, `id + 1`, …
    #[arg(long, value_delimiter = ',', num_args = 1.., required = true)]
    pub kind: Vec<u32>,
    /// Policy.
    #[arg(long, value_enum, default_value = "nearest")]
    pub policy: Policy,
    /// Read this process's CPU time and memory every N ticks.
    #[arg(long, default_value_t = 20)]
    pub resources_every: u64,
    /// Leave if no frame arrives for this long while the orchestrator is gone, seconds (only
    /// looked at when no signal at the parent's death was asked for: see `orphan_watch`).
    #[arg(long, default_value_t = 2.0)]
    pub orphan_check_s: f64,
    /// CBBA settings (with `--policy cbba`).
    #[command(flatten)]
    pub consensus: ConsensusArgs,
    /// The run's bus.
    #[command(flatten)]
    pub bus: BusConfig,
}

impl RobotArgs {
    /// The ids of the robots this process hosts.
    pub fn ids(&self) -> std::ops::Range<u32> {
        let count = u32::try_from(self.kind.len()).unwrap_or(u32::MAX);
        self.id..self.id.saturating_add(count)
    }
}

/// Why a robot process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The map does not make a usable controller.
    #[error("robot {robot}: {source}")]
    Controller {
        /// Robot id.
        robot: u32,
        /// Why.
        source: ControllerError,
    },
    /// The robot's id is outside the run.
    #[error("robot id {id} is outside the run's {robots} robots")]
    Id {
        /// The id.
        id: u32,
        /// Robots in the run.
        robots: u32,
    },
    /// The robots asked of this process do not fit it.
    #[error("--kind: {0}")]
    Hosting(String),
    /// The orchestrator died; the robot left.
    #[error("robot {0}: the orchestrator is gone")]
    Orphaned(u32),
    /// Its CBBA could not start or its bids ports failed.
    #[error("robot {robot}: {source}")]
    Consensus {
        /// Robot id.
        robot: u32,
        /// Why.
        source: ConsensusError,
    },
}

/// How a robot's controller status reads on the bus.
pub fn status_code(status: Status) -> ControllerStatus {
    match status {
        Status::Idle => ControllerStatus::IDLE,
        Status::Exploring => ControllerStatus::EXPLORING,
        Status::Travelling => ControllerStatus::TRAVELLING,
        Status::Suppressing => ControllerStatus::SUPPRESSING,
        Status::Unreachable => ControllerStatus::UNREACHABLE,
        Status::Depleted => ControllerStatus::DEPLETED,
    }
}

/// Checks what `args` asks this process to host: ids inside the run, and one robot only
/// under CBBA (each CBBA robot has bid ports of its own).
fn check_hosting(args: &RobotArgs) -> Result<(), RobotError> {
    let ids = args.ids();
    if args.kind.is_empty() {
        return Err(RobotError::Hosting("no robot to host".into()));
    }
    if ids.end > args.bus.robots || (ids.end - ids.start) as usize != args.kind.len() {
        return Err(RobotError::Id {
            id: ids.end.saturating_sub(1).max(args.id),
            robots: args.bus.robots,
        });
    }
    if args.policy == Policy::Cbba && args.kind.len() > 1 {
        return Err(RobotError::Hosting(format!(
            "{} robots asked of one process; a CBBA process hosts one",
            args.kind.len()
        )));
    }
    Ok(())
}

/// Runs the robots of this process until the stop frame, a termination signal, or the
/// orchestrator's death. Several robots share one node, one port per topic and one wake-up
/// per frame; each keeps its own controller, exploration stream and report stream (its id as
/// sender, its own sequence, on the process's one report port).
pub fn run(args: &RobotArgs) -> Result<Ending, RobotError> {
    check_hosting(args)?;
    let name = match args.kind.len() {
        1 => format!("robot-{}", args.id),
        k => format!("robots-{}+{k}", args.id),
    };
    name_process(&name);
    // Memory, not correctness: a robot that cannot advise keeps the code mapped as it was.
    let code = MappedOnUse::start()
        .inspect_err(|e| tracing::debug!(error = %e, "code stays mapped with fault-around"))
        .ok();
    let parent = std::os::unix::process::parent_id();
    // On the heap, 16 KiB of node and ports (iceoryx2's keep their configuration inline): on the
    // stack they spread what the loop uses over as many pages.
    let mut opened = open(args, &name, code)?;
    let opened = &mut *opened;
    let (map_in, frames, assignments) = (&opened.map_in, &opened.frames, &opened.assignments);
    let state = &mut opened.hosted;
    let set = WaitSet::new()?;
    // The map comes once; from then on a robot sleeps on the frame's bell alone (and learns
    // of dead peers at its next frame): fewer shared futex words per sleep, whose kernel
    // buckets every robot of the run shares.
    let waiter = set.attach(&[frames, map_in])?;
    let frame_waiter = set.attach_unalarmed(&[frames])?;
    let assignment_waiter = set.attach(&[assignments])?;
    for robot in &state.robots {
        let hello = RobotReport {
            kind: ReportKind::HELLO,
            ..Default::default()
        };
        state.out.send_as(robot.id, &hello)?;
    }

    let ports = Ports {
        map_in,
        frames,
        assignments,
        assignment_waiter: &assignment_waiter,
    };
    let mut ending = Ending::Stopped;
    let silence = orphan_watch(parent_death_signal(), args.orphan_check_s);
    loop {
        let wake = if state.robots[0].controller.is_none() {
            waiter.wait(silence)?
        } else {
            frame_waiter.wait(silence)?
        };
        match wake {
            Wake::Terminate => {
                ending = Ending::Terminated;
                break;
            }
            Wake::Timeout => {
                // Silence is normal while the orchestrator waits for others; silence with the
                // orchestrator gone is not.
                if std::os::unix::process::parent_id() != parent {
                    return Err(RobotError::Orphaned(args.id));
                }
                continue;
            }
            Wake::Ready { .. } => {}
        }
        match state.on_wake(&ports)? {
            Flow::Next => {}
            Flow::Stop => break,
            Flow::Terminate => {
                ending = Ending::Terminated;
                break;
            }
        }
    }
    let (rejected, mut dropped) = port_counts(frames, map_in, assignments, &state.consensus);
    dropped += state.missing_assignments;
    for (i, robot) in state.robots.iter_mut().enumerate() {
        let last_tick = robot.last_tick;
        let mut bye = robot.report(ReportKind::BYE, last_tick, &idle());
        bye.rejected = robot.bad_input;
        // The process's ports are counted once, on its first robot.
        if i == 0 {
            bye.rejected += rejected;
            bye.dropped = dropped;
        }
        state.out.send_as(robot.id, &bye)?;
    }
    Ok(ending)
}

/// A robot process's node, ports and robots, as [`open`] made them. The ports come before the
/// node: fields drop in order, and ports go before the node they were made on.
struct Opened {
    map_in: bus::Subscriber<MapTopic>,
    frames: bus::SliceSubscriber<FrameTopic>,
    assignments: bus::SliceSubscriber<AssignmentTopic>,
    hosted: Hosted,
    _bus: Bus,
}

/// Joins the run's bus and opens the process's ports. Not inlined into [`run`]: what setting
/// up needs on the stack (iceoryx2's builders, configurations, names) then goes with this
/// function's frame, and the tick loop runs on a shallow stack.
#[inline(never)]
fn open(
    args: &RobotArgs,
    name: &str,
    code: Option<MappedOnUse>,
) -> Result<Box<Opened>, RobotError> {
    let bus = Bus::join(&args.bus, name)?;
    let map_in = bus.subscriber::<MapTopic>()?;
    let frames = bus.slice_subscriber::<FrameTopic>()?;
    let assignments = bus.slice_subscriber::<AssignmentTopic>()?;
    let robots: Vec<Robot> = args
        .ids()
        .zip(&args.kind)
        .map(|(id, &kind)| Robot::new(args, id, kind))
        .collect();
    let out = bus.publisher_for::<ReportTopic>(args.id, robots.len() as u32)?;
    let consensus = match args.policy {
        Policy::Cbba => Some(
            Consensus::open(&bus, args.id, args.kind[0], &args.consensus)
                .map_err(consensus_err(args.id))?,
        ),
        _ => None,
    };
    let hosted = Hosted {
        policy: args.policy,
        // Reused at every tick: no allocation per tick.
        senses: Vec::with_capacity(robots.len()),
        reading: Vec::with_capacity(robots.len()),
        orders: Vec::with_capacity(robots.len()),
        robots,
        consensus,
        out,
        missing_assignments: 0,
        code,
    };
    Ok(Box::new(Opened {
        map_in,
        frames,
        assignments,
        hosted,
        _bus: bus,
    }))
}

/// The ports a robot process reads between wake-ups.
struct Ports<'p, 'w> {
    map_in: &'p bus::Subscriber<MapTopic>,
    frames: &'p bus::SliceSubscriber<FrameTopic>,
    assignments: &'p bus::SliceSubscriber<AssignmentTopic>,
    /// Sleeps on the assignments alone, for one that a frame put in force before it came.
    assignment_waiter: &'p bus::Waiter<'w, 'p>,
}

/// What a robot process keeps between wake-ups.
struct Hosted {
    policy: Policy,
    robots: Vec<Robot>,
    consensus: Option<Consensus>,
    out: bus::Publisher<ReportTopic>,
    /// Assignments a frame put in force that never arrived (counted as dropped samples).
    missing_assignments: u64,
    /// Frame entries of the newest good frame, one per hosted robot, and the entries of a
    /// frame being read; swapped, not copied, once all of a frame's entries are good.
    senses: Vec<RobotSense>,
    reading: Vec<RobotSense>,
    /// The orders of an assignment being read, one per hosted robot.
    orders: Vec<Option<GoalSpec>>,
    /// The executable's mappings, to be unmapped once more when the robots are set up.
    code: Option<MappedOnUse>,
}

/// What the process does after a wake-up.
enum Flow {
    Next,
    Stop,
    Terminate,
}

impl Hosted {
    /// One wake-up: the map if it came, new assignments, the frame and every hosted robot's
    /// answer to it. Not inlined into the loop: its locals then stay in a frame of their own,
    /// a few cache lines deep, instead of spread over the set-up's 25 KiB of stack, which a
    /// robot's tick touched on 8 pages.
    #[inline(never)]
    fn on_wake(&mut self, ports: &Ports<'_, '_>) -> Result<Flow, RobotError> {
        // The map comes once; a copy sent again for a restarted process is not read.
        if self.robots[0].controller.is_none()
            && let Some(map) = ports.map_in.latest()?
        {
            take_map(
                &map,
                &mut self.robots,
                &mut self.consensus,
                &mut self.out,
                self.code.take(),
            )?;
        }
        take_assignments(ports.assignments, &mut self.robots, &mut self.orders)?;
        let frame = read_frame(
            ports.frames,
            &self.robots,
            &mut self.senses,
            &mut self.reading,
            self.consensus.is_some(),
        )?;
        let (tick, in_force, others) = match frame {
            Frame::Stop => return Ok(Flow::Stop),
            Frame::None => return Ok(Flow::Next),
            Frame::Tick {
                tick,
                epoch,
                others,
            } => (tick, epoch, others),
        };
        if self.policy == Policy::Planner && self.robots[0].lacks(in_force) {
            let (robots, orders) = (&mut self.robots, &mut self.orders);
            let taken = ports.assignment_waiter.wait_until(IN_FORCE_WAIT, || {
                take_assignments(ports.assignments, robots, orders)?;
                Ok(!robots[0].lacks(in_force))
            })?;
            match taken {
                Until::Done => {}
                Until::TimedOut => {
                    tracing::warn!(
                        robot = self.robots[0].id,
                        epoch = in_force,
                        "the assignment in force never arrived; acting on the one before"
                    );
                    self.robots[0].orders.given_up = in_force;
                    self.missing_assignments += 1;
                }
                Until::Terminate => return Ok(Flow::Terminate),
            }
        }
        let mut counts = port_counts(
            ports.frames,
            ports.map_in,
            ports.assignments,
            &self.consensus,
        );
        counts.1 += self.missing_assignments;
        // A frame read is one with every hosted robot's entry (`read_frame`).
        for (i, (robot, sense)) in self.robots.iter_mut().zip(&self.senses).enumerate() {
            let report = robot.answer(
                tick,
                in_force,
                sense,
                &others,
                self.consensus.as_mut(),
                counts,
                i == 0,
            )?;
            self.out.send_as(robot.id, &report)?;
        }
        Ok(Flow::Next)
    }
}

fn consensus_err(robot: u32) -> impl Fn(ConsensusError) -> RobotError {
    move |source| RobotError::Consensus { robot, source }
}

/// Builds every hosted robot's controller from the map (before the first frame, so the clock
/// never waits for a grid), tells the orchestrator each is ready, and unmaps the code and data
/// that setting up ran (`code`). Once per process, so kept out of the tick's frame: inlined,
/// its locals made that frame 6.8 KiB.
#[cold]
#[inline(never)]
fn take_map(
    map: &WorldMap,
    robots: &mut [Robot],
    consensus: &mut Option<Consensus>,
    out: &mut bus::Publisher<ReportTopic>,
    code: Option<MappedOnUse>,
) -> Result<(), RobotError> {
    for robot in robots {
        let kind = map
            .kinds()
            .get(robot.kind as usize)
            .copied()
            .unwrap_or_default();
        let controller = robot.build(map, kind)?;
        if let Some(c) = consensus.as_mut() {
            c.start(map, controller.navigator().grid().clone())
                .map_err(consensus_err(robot.id))?;
        }
        robot.controller = Some(controller);
        let ready = robot.report(ReportKind::READY, 0, &idle());
        out.send_as(robot.id, &ready)?;
    }
    // Set up: the code and data that took need not stay mapped for the run.
    if let Some(Err(e)) = code.map(|c| c.unmap()) {
        tracing::debug!(error = %e, "set-up code stays mapped");
    }
    Ok(())
}

/// Takes the queued assignments as pending orders. An assignment is in force from the first
/// frame that names its epoch (the orchestrator names the newest it has taken): a robot
/// scheduled late may already hold a newer one, which waits here until a frame names it, so
/// that every robot acts on the same epoch at every tick. The robots of one process take the
/// same assignments, so the first one's state speaks for all.
fn take_assignments(
    assignments: &bus::SliceSubscriber<AssignmentTopic>,
    robots: &mut [Robot],
    orders: &mut Vec<Option<GoalSpec>>,
) -> Result<(), BusError> {
    // Looked for every tick, published every few: the queue is walked only after a ring. Each
    // robot reads the header's fixed fields, its own order and its goal, not all 128 goals.
    assignments.drain_orders_news(|view| {
        let h = view.summary();
        let first = &robots[0];
        if first.orders.is_stale(h.epoch, first.epoch) {
            assignments.reject(Rejection::Stale {
                field: "assignment.epoch",
            });
            return;
        }
        // Far ahead of the clock: taken, it would hide every real assignment after it.
        if let Err(why) = bus::check_not_ahead("assignment.epoch", h.epoch, first.last_tick)
            .and_then(|()| bus::check_not_ahead("assignment.tick", h.tick, first.last_tick))
        {
            assignments.reject(why);
            return;
        }
        // Every hosted robot's order is checked before any is taken: nothing half-applied.
        orders.clear();
        for robot in robots.iter() {
            let Ok(goal) = view
                .order(robot.id as usize)
                .and_then(|mine| view.goal(&mine))
            else {
                return;
            };
            orders.push(goal);
        }
        let epoch = h.epoch;
        for (robot, &goal) in robots.iter_mut().zip(orders.iter()) {
            robot.orders.push(Pending { epoch, goal });
        }
    })?;
    Ok(())
}

/// What the queued frames hold for this process.
enum Frame {
    /// The stop frame.
    Stop,
    /// No usable frame.
    None,
    /// The newest frame's tick and the assignment epoch it puts in force (each hosted robot's
    /// entry is in `senses`), and under CBBA the other robots' positions.
    Tick {
        tick: u64,
        epoch: u64,
        others: Vec<Peer>,
    },
}

/// Reads the newest frame: every hosted robot's entry, or none of them (`reading` holds a
/// frame's entries until all are known good).
fn read_frame(
    frames: &bus::SliceSubscriber<FrameTopic>,
    robots: &[Robot],
    senses: &mut Vec<RobotSense>,
    reading: &mut Vec<RobotSense>,
    with_peers: bool,
) -> Result<Frame, BusError> {
    let mut frame = Frame::None;
    frames.drain(|view| {
        if view.header().flags.contains(FrameFlags::STOP) {
            frame = Frame::Stop;
            return;
        }
        reading.clear();
        for robot in robots {
            match view.entry(robot.id as usize) {
                Ok(entry) => reading.push(entry),
                Err(_) => return,
            }
        }
        if !matches!(frame, Frame::Stop) {
            std::mem::swap(senses, reading);
            frame = Frame::Tick {
                tick: view.header().tick,
                epoch: u64::from(view.header().epoch),
                others: if with_peers { peers(view) } else { Vec::new() },
            };
        }
    })?;
    Ok(frame)
}

/// Samples the process's subscribers rejected and saw dropped so far.
fn port_counts(
    frames: &bus::SliceSubscriber<FrameTopic>,
    map_in: &bus::Subscriber<MapTopic>,
    assignments: &bus::SliceSubscriber<AssignmentTopic>,
    consensus: &Option<Consensus>,
) -> (u64, u64) {
    let (bids_rejected, bids_dropped) = consensus
        .as_ref()
        .map_or((0, 0), Consensus::rejected_dropped);
    (
        frames.stats().rejected()
            + map_in.stats().rejected()
            + assignments.stats().rejected()
            + bids_rejected,
        frames.stats().dropped()
            + map_in.stats().dropped()
            + assignments.stats().dropped()
            + bids_dropped,
    )
}

/// The robot's state between frames.
struct Robot {
    id: u32,
    kind: u32,
    policy: Policy,
    controller: Option<Controller>,
    capacity: f64,
    probe: Option<ResourceProbe>,
    resources_every: u64,
    cpu_time_us: u64,
    rss_kib: u64,
    heartbeat: u64,
    last_tick: u64,
    bad_input: u64,
    /// Epoch of the newest assignment taken (0: none yet).
    epoch: u64,
    /// The goal of that assignment: fire, where it was seen, when it was first detected.
    goal: Option<GoalSpec>,
    /// A new goal's control latency, reported once with the next report.
    latency: Option<(u32, u64)>,
    /// Assignments received and not yet in force.
    orders: Orders,
    /// Under CBBA: the fire its bundle holds and where it is, decided this tick.
    cbba_target: Option<(u32, Point)>,
    /// The fires of this tick's frame entry, kept between ticks so that a tick which sees
    /// fires does not allocate.
    seen: Vec<FireSeen>,
}

/// An assignment received for a later frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pending {
    epoch: u64,
    goal: Option<GoalSpec>,
}

/// Assignments received and not yet in force, oldest first, and the newest epoch a frame put
/// in force that never arrived (waited for once only).
#[derive(Debug, Default)]
struct Orders {
    waiting: Vec<Pending>,
    given_up: u64,
}

impl Orders {
    /// The newest epoch received, given the one `held` in force.
    fn newest(&self, held: u64) -> u64 {
        self.waiting.last().map_or(held, |p| p.epoch.max(held))
    }

    /// True if an assignment of `epoch` is no newer than one already received.
    fn is_stale(&self, epoch: u64, held: u64) -> bool {
        epoch <= self.newest(held)
    }

    fn push(&mut self, order: Pending) {
        if self.waiting.len() == MAX_PENDING {
            self.waiting.remove(0);
        }
        self.waiting.push(order);
    }

    /// True if a frame that puts `epoch` in force finds it not received (and not given up).
    fn lacks(&self, epoch: u64, held: u64) -> bool {
        epoch > self.newest(held) && epoch > self.given_up
    }

    /// The newest waiting assignment a frame naming epoch `named` puts in force; the older
    /// ones are superseded, the newer ones keep waiting.
    fn take_named(&mut self, named: u64) -> Option<Pending> {
        let k = self.waiting.iter().rposition(|p| p.epoch <= named)?;
        let order = self.waiting[k];
        self.waiting.drain(..=k);
        Some(order)
    }
}

/// Assignments a robot keeps while they wait for a frame to put them in force. Epochs come at
/// most one per tick and each is in force from the frame after it was built, so more than
/// two wait only if frames were lost; the oldest then go.
const MAX_PENDING: usize = 8;

impl Robot {
    fn new(args: &RobotArgs, id: u32, kind: u32) -> Self {
        Self {
            id,
            kind,
            policy: args.policy,
            controller: None,
            capacity: 1.0,
            // The process's figures, read by its first robot only.
            probe: (id == args.id)
                .then(ResourceProbe::new)
                .and_then(Result::ok),
            resources_every: args.resources_every.max(1),
            cpu_time_us: 0,
            rss_kib: 0,
            heartbeat: 0,
            last_tick: 0,
            bad_input: 0,
            epoch: 0,
            goal: None,
            latency: None,
            orders: Orders::default(),
            cbba_target: None,
            seen: Vec::new(),
        }
    }

    /// Builds the controller once both the map and the robot's kind (named in every frame
    /// entry) are known; both are fixed for the run.
    fn build(&mut self, map: &WorldMap, kind: bus::RobotKind) -> Result<Controller, RobotError> {
        let arena = Map {
            width: map.width as f64,
            height: map.height as f64,
            obstacles: map
                .walls()
                .iter()
                .map(|w| Segment::new(point(w.a), point(w.b)))
                .collect(),
        };
        let params = RobotParams {
            radius: kind.radius as f64,
            max_speed: kind.speed_limit as f64,
            sensor_range: kind.sensor_range as f64,
            suppression_range: kind.suppress_range as f64,
            dt: map.dt as f64,
        };
        self.capacity = (kind.battery_capacity as f64).max(f64::MIN_POSITIVE);
        Controller::new(
            arena,
            params,
            ControllerConfig::default(),
            self.id,
            map.seed,
        )
        .map_err(|source| RobotError::Controller {
            robot: self.id,
            source,
        })
    }

    /// Takes the order of assignment `epoch`. A goal on a fire the robot was not already
    /// assigned starts a control-latency measurement: first detection → this moment.
    fn take_order(&mut self, epoch: u64, goal: Option<GoalSpec>) {
        if let Some(g) = goal
            && self.goal.is_none_or(|old| old.fire != g.fire)
            && g.detected_ns > 0
        {
            let now = bus::clock::monotonic_ns();
            self.latency = Some((g.fire, now.saturating_sub(g.detected_ns) / 1000));
        }
        self.epoch = epoch;
        self.goal = goal;
    }

    fn order(&self) -> Order {
        match (self.policy, self.goal) {
            (Policy::Nearest, _) => Order::Nearest,
            (Policy::Planner, Some(g)) => Order::Goal {
                epoch: self.epoch,
                fire: g.fire,
                position: point(g.position),
            },
            (Policy::Planner, None) => Order::None { epoch: self.epoch },
            // A round per tick: each tick's decision is the newest order.
            (Policy::Cbba, _) => match self.cbba_target {
                Some((fire, position)) => Order::Goal {
                    epoch: self.last_tick + 1,
                    fire,
                    position,
                },
                None => Order::None {
                    epoch: self.last_tick + 1,
                },
            },
        }
    }

    /// True if a frame putting `epoch` in force finds the robot without it (and it was not
    /// given up on already).
    fn lacks(&self, epoch: u64) -> bool {
        self.orders.lacks(epoch, self.epoch)
    }

    fn decide(
        &mut self,
        tick: u64,
        in_force: u64,
        sense: &RobotSense,
    ) -> Result<RobotReport, RobotError> {
        self.last_tick = tick;
        if let Some(p) = self.orders.take_named(in_force) {
            self.take_order(p.epoch, p.goal);
        }
        if tick.is_multiple_of(self.resources_every)
            && let Some(r) = self.probe.as_mut().and_then(|p| p.sample().ok())
        {
            self.cpu_time_us = r.cpu_total_us();
            self.rss_kib = r.rss_bytes / 1024;
        }
        let order = self.order();
        if sense.kind != self.kind {
            // The world and this process disagree on the robot's hardware: do not act on it.
            self.bad_input += 1;
            tracing::warn!(
                robot = self.id,
                frame_kind = sense.kind,
                own_kind = self.kind,
                "frame names another robot type"
            );
        }
        let command = match (&mut self.controller, sense.status) {
            (Some(_), _) if sense.kind != self.kind => idle(),
            (Some(controller), BodyStatus::ACTIVE) => {
                let mut fires = std::mem::take(&mut self.seen);
                fires.clear();
                fires.extend(sense.fires().iter().map(|f| FireSeen {
                    id: f.id,
                    position: point(f.position),
                    intensity: f.intensity as f64,
                    radius: f.radius as f64,
                    fire_type: f.fire_type as u16,
                }));
                let sensing = Sensing {
                    tick,
                    position: point(sense.position),
                    heading: sense.heading as f64,
                    battery: sense.battery as f64 / self.capacity,
                    fires,
                };
                let command = controller.tick(&sensing, &order);
                self.seen = sensing.fires;
                match command {
                    Ok(c) => c,
                    Err(e) => {
                        self.bad_input += 1;
                        tracing::debug!(robot = self.id, error = %e, "frame entry not usable");
                        idle()
                    }
                }
            }
            // No map yet, or a body that cannot act.
            (None, _) | (Some(_), BodyStatus::DEPLETED | BodyStatus::LOST) => idle(),
            // The port's validation rejected and counted any other status.
            (Some(_), BodyStatus(_)) => idle(),
        };
        let mut report = self.report(ReportKind::TICK, tick, &command);
        report.rejected = self.bad_input;
        report.position = sense.position;
        report.robot_kind = sense.kind;
        report.assignment_epoch = self.epoch;
        if let Some((fire, us)) = self.latency.take() {
            report.latency_fire = fire;
            report.control_latency_us = us.max(1);
        }
        report.battery = sense.battery;
        report.last_attempt = sense.last_attempt;
        report.last_attempt_fire = sense.last_attempt_fire;
        report.last_attempt_tick = sense.last_attempt_tick;
        for (slot, fire) in report
            .detections
            .iter_mut()
            .zip(sense.fires().iter().take(MAX_SEEN_FIRES))
        {
            *slot = *fire;
            report.n_detections += 1;
        }
        Ok(report)
    }

    /// This robot's answer to frame `tick`, which puts assignment `in_force` in force: its
    /// CBBA round (with `consensus`), its decision and its report; `first` carries the
    /// process's port `counts` (rejected, dropped).
    #[allow(clippy::too_many_arguments)]
    fn answer(
        &mut self,
        tick: u64,
        in_force: u64,
        sense: &RobotSense,
        others: &[Peer],
        consensus: Option<&mut Consensus>,
        counts: (u64, u64),
        first: bool,
    ) -> Result<RobotReport, RobotError> {
        let consensus = match consensus {
            Some(c) => {
                self.cbba_target = c
                    .round(tick, sense, others)
                    .map_err(consensus_err(self.id))?;
                Some(c)
            }
            None => None,
        };
        let mut report = self.decide(tick, in_force, sense)?;
        // The process's ports are counted once, on its first robot (which alone reads the
        // process's CPU time and memory, too).
        if first {
            report.rejected += counts.0;
            report.dropped = counts.1;
        }
        // Bids before the report: the orchestrator's next frame then finds every robot's bids
        // of this round queued at every neighbour.
        if let Some(c) = consensus {
            c.send(tick).map_err(consensus_err(self.id))?;
        }
        Ok(report)
    }

    fn report(&mut self, kind: ReportKind, tick: u64, command: &Command) -> RobotReport {
        self.heartbeat += 1;
        RobotReport {
            tick,
            kind,
            heartbeat: self.heartbeat,
            cpu_time_us: self.cpu_time_us,
            rss_kib: self.rss_kib,
            status: status_code(command.status),
            velocity: bus::Point::new(command.velocity.x, command.velocity.y),
            suppress: command.suppress.unwrap_or(NONE),
            target: command.target.unwrap_or(NONE),
            latency_fire: NONE,
            ..Default::default()
        }
    }
}

/// A point of the bus (`f32`) in the controller's `f64`, exactly.
fn point(p: bus::Point) -> Point {
    Point::new(f64::from(p.x), f64::from(p.y))
}

/// Stand still, do nothing.
fn idle() -> Command {
    Command {
        velocity: Point::default(),
        suppress: None,
        target: None,
        status: Status::Idle,
    }
}

/// How long a robot sleeps before it looks whether its parent is still there. A robot whose
/// parent had the kernel promise a signal at its death (`PR_SET_PDEATHSIG`: the orchestrator
/// and the host agent start robots so) is woken by that signal and sleeps without a deadline:
/// a deadline arms and cancels a kernel timer at every tick, in the timer queue that every
/// robot asleep on that CPU is in. Started otherwise (by hand, under a tool), it looks every
/// `check_s`.
fn orphan_watch(death_signal: libc::c_int, check_s: f64) -> Duration {
    if death_signal != 0 {
        Duration::MAX
    } else {
        Duration::from_secs_f64(check_s.max(0.05))
    }
}

/// The signal this process gets when its parent dies (`PR_GET_PDEATHSIG`); 0 for none.
fn parent_death_signal() -> libc::c_int {
    let mut signal: libc::c_int = 0;
    // SAFETY: PR_GET_PDEATHSIG writes one int through the pointer, which points at `signal`.
    let rc = unsafe { libc::prctl(libc::PR_GET_PDEATHSIG, &mut signal as *mut libc::c_int) };
    if rc == 0 { signal } else { 0 }
}

/// Names the process (as `ps` and `top` show it) after its role.
fn name_process(name: &str) {
    let mut bytes = [0u8; 16];
    for (b, c) in bytes.iter_mut().zip(name.bytes().take(15)) {
        *b = c;
    }
    // SAFETY: PR_SET_NAME reads a NUL-terminated string of at most 16 bytes from the pointer.
    unsafe { libc::prctl(libc::PR_SET_NAME, bytes.as_ptr() as libc::c_ulong, 0, 0, 0) };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_told_of_its_parents_death_sleeps_without_a_deadline() {
        assert_eq!(orphan_watch(libc::SIGTERM, 2.0), Duration::MAX);
        assert_eq!(orphan_watch(0, 2.0), Duration::from_secs(2));
        assert_eq!(orphan_watch(0, 0.0), Duration::from_millis(50));
    }

    #[test]
    fn the_parent_death_signal_reads_back_as_set() {
        // A thread of its own: the setting is per thread and cleared again before it ends.
        std::thread::spawn(|| {
            // SAFETY: prctl with constant arguments, on this thread only.
            unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGUSR2) };
            assert_eq!(parent_death_signal(), libc::SIGUSR2);
            // SAFETY: as above.
            unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, 0) };
            assert_eq!(parent_death_signal(), 0);
        })
        .join()
        .unwrap();
    }

    fn order(epoch: u64) -> Pending {
        Pending { epoch, goal: None }
    }

    #[test]
    fn an_assignment_waits_for_the_frame_that_names_it() {
        let mut orders = Orders::default();
        orders.push(order(3));
        // Received before the frame that names it (a robot scheduled late sees both).
        orders.push(order(4));
        assert_eq!(orders.take_named(2), None, "frame names the epoch before");
        assert_eq!(
            orders.take_named(3),
            Some(order(3)),
            "4 must not overwrite 3"
        );
        assert_eq!(orders.take_named(3), None);
        assert_eq!(orders.take_named(4), Some(order(4)));
        // A frame naming a newer epoch than any received takes the newest one received.
        orders.push(order(5));
        orders.push(order(6));
        assert_eq!(orders.take_named(9), Some(order(6)));
        assert!(orders.waiting.is_empty());
    }

    #[test]
    fn a_frame_naming_an_epoch_not_yet_received_is_waited_for_once() {
        let mut orders = Orders::default();
        assert!(!orders.lacks(0, 0), "no assignment yet in force");
        assert!(orders.lacks(1, 0), "epoch 1 still on its way");
        orders.push(order(1));
        assert!(!orders.lacks(1, 0));
        assert!(!orders.lacks(1, 1), "held");
        assert!(orders.lacks(2, 1));
        orders.given_up = 2;
        assert!(!orders.lacks(2, 1), "given up on: not waited for again");
        assert!(orders.lacks(3, 1));
        assert!(orders.is_stale(1, 1) && orders.is_stale(0, 1));
        assert!(!orders.is_stale(2, 1));
    }

    #[test]
    fn waiting_assignments_are_bounded_and_the_oldest_go() {
        let mut orders = Orders::default();
        for epoch in 1..=(MAX_PENDING as u64 + 3) {
            orders.push(order(epoch));
        }
        assert_eq!(orders.waiting.len(), MAX_PENDING);
        assert_eq!(orders.waiting[0].epoch, 4);
        assert_eq!(orders.take_named(3), None);
    }
}

//! Every message that crosses the bus.
//!
//! All types are `#[repr(C)]`, `Copy` and [`ZeroCopySend`]: they live in shared memory as they are,
//! so nothing is serialised on the bus (the serde and JSON Schema derives are for recordings:
//! the recorder writes every sample as JSON). iceoryx2 matches payload types by name, which is
//! why they are defined once, here, and nowhere else. Geometry is in metres (`f32` on the wire:
//! the arena is at most a few kilometres across, so the precision is sub-millimetre and the
//! frames stay small).
//!
//! They are also [`Pod`] (checked at compile time: no padding, every bit pattern valid), so a
//! message crosses to another host as its own bytes and is read back without `unsafe`; a
//! received value is validated like one from shared memory.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::validate::{Limits, Rejection, Validate, check_finite, check_index, check_unit};
use crate::wire_enum::wire_enum;

/// Version of the wire layout; a sample with any other value is rejected.
pub const SCHEMA_VERSION: u32 = 1;
/// Marks "no fire", "no goal" or "no robot" in index fields.
pub const NONE: u32 = u32::MAX;
/// The most robots one run can have: the frame and assignment slices are sized from a run's
/// actual swarm size, and a robot's report port costs its process a few tens of KiB.
pub const MAX_ROBOTS: usize = 16384;
/// The most robot processes one run can have. Bounded by the per-service port limits (every
/// robot process has a subscriber on the frame, map and assignment services); more robots
/// than this share processes (`--robots-per-process`).
pub const MAX_ROBOT_PROCESSES: usize = 2048;
/// Fires one robot can see (and report) in one tick; the nearest ones are kept.
pub const MAX_SEEN_FIRES: usize = 8;
/// Obstacle segments in one arena.
pub const MAX_OBSTACLES: usize = 64;
/// Robot types in one scenario.
pub const MAX_ROBOT_TYPES: usize = 8;
/// Fire (threat) types in one scenario.
pub const MAX_FIRE_TYPES: usize = 8;
/// Goals in one planning problem.
pub const MAX_GOALS: usize = 128;

/// Stamped on every message by the sending port: who sent it, in which order, and when.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct Meta {
    /// [`SCHEMA_VERSION`] of the sender.
    pub schema: u32,
    /// Sender id: a robot id, or one of the `SENDER_*` constants.
    pub sender: u32,
    /// Per-sender sequence number, starting at 1; gaps are counted as dropped samples.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` nanoseconds at send time (system-wide, so comparable across processes).
    pub sent_ns: u64,
}

/// [`Meta::sender`] of the orchestrator.
pub const SENDER_ORCHESTRATOR: u32 = 0xFFFF_0001;
/// [`Meta::sender`] of the analyzer.
pub const SENDER_ANALYZER: u32 = 0xFFFF_0002;
/// [`Meta::sender`] of the planner.
pub const SENDER_PLANNER: u32 = 0xFFFF_0003;

/// A point or a vector in the arena, metres.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct Point {
    /// Metres from the arena's left edge.
    pub x: f32,
    /// Metres from the arena's bottom edge.
    pub y: f32,
}

impl Point {
    /// A point from f64 coordinates (the world computes in f64).
    pub fn new(x: f64, y: f64) -> Self {
        Self {
            x: x as f32,
            y: y as f32,
        }
    }
    fn check(&self, field: &'static str) -> Result<(), Rejection> {
        check_finite(field, self.x as f64)?;
        check_finite(field, self.y as f64)
    }
}

/// A fire as one robot perceives it.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct FireSeen {
    /// The fire's id, stable for its lifetime and never reused.
    pub id: u32,
    /// Index into the scenario's fire types.
    pub fire_type: u32,
    /// Observed centre.
    pub position: Point,
    /// Observed intensity in [0, 1].
    pub intensity: f32,
    /// Radius of the burning area, metres.
    pub radius: f32,
}

impl FireSeen {
    fn check(&self) -> Result<(), Rejection> {
        check_index("fire.fire_type", self.fire_type, MAX_FIRE_TYPES)?;
        self.position.check("fire.position")?;
        check_unit("fire.intensity", self.intensity as f64)?;
        check_finite("fire.radius", self.radius as f64)
    }
}

/// A wall: a line segment robots cannot cross and sensors cannot see through.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct Wall {
    /// One end.
    pub a: Point,
    /// The other end.
    pub b: Point,
}

/// What every robot of one type can do.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct RobotKind {
    /// Body radius, metres.
    pub radius: f32,
    /// Top speed, metres per second.
    pub speed_limit: f32,
    /// Sensing range, metres.
    pub sensor_range: f32,
    /// Range within which the robot can suppress a fire (from the fire's edge), metres.
    pub suppress_range: f32,
    /// Battery capacity, energy units.
    pub battery_capacity: f32,
    /// Energy per metre driven.
    pub drain_per_metre: f32,
    /// Energy per tick of suppression.
    pub drain_per_suppress: f32,
    /// Unused, keeps the layout 8-byte aligned.
    pub reserved: f32,
}

/// The static description of the run every process needs: arena, walls, robot kinds and clock.
/// Published once with history, so late joiners and restarted processes get it too.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable, Serialize, Deserialize, JsonSchema,
)]
pub struct WorldMap {
    /// Stamp.
    pub meta: Meta,
    /// Scenario seed (robots derive their exploration streams from it).
    pub seed: u64,
    /// Ticks the run will last.
    pub ticks: u64,
    /// Simulated seconds per tick.
    pub dt: f32,
    /// Arena width, metres.
    pub width: f32,
    /// Arena height, metres.
    pub height: f32,
    /// Robots in the run.
    pub robots: u32,
    /// Valid entries of [`WorldMap::walls`].
    pub n_walls: u32,
    /// Valid entries of [`WorldMap::kinds`].
    pub n_kinds: u32,
    /// Fire types in the scenario.
    pub n_fire_types: u32,
    /// Unused, keeps the layout 8-byte aligned.
    pub reserved: u32,
    /// The walls.
    #[serde(with = "serde_big_array::BigArray")]
    #[schemars(with = "Vec<Wall>")]
    pub walls: [Wall; MAX_OBSTACLES],
    /// The robot kinds.
    pub kinds: [RobotKind; MAX_ROBOT_TYPES],
}

impl Default for WorldMap {
    fn default() -> Self {
        Self {
            meta: Meta::default(),
            seed: 0,
            ticks: 0,
            dt: 0.0,
            width: 0.0,
            height: 0.0,
            robots: 0,
            n_walls: 0,
            n_kinds: 0,
            n_fire_types: 0,
            reserved: 0,
            walls: [Wall::default(); MAX_OBSTACLES],
            kinds: [RobotKind::default(); MAX_ROBOT_TYPES],
        }
    }
}

impl WorldMap {
    /// The valid walls.
    pub fn walls(&self) -> &[Wall] {
        &self.walls[..(self.n_walls as usize).min(MAX_OBSTACLES)]
    }
    /// The valid robot kinds.
    pub fn kinds(&self) -> &[RobotKind] {
        &self.kinds[..(self.n_kinds as usize).min(MAX_ROBOT_TYPES)]
    }
}

/// Header of one lockstep frame: the tick it opens and what the robots must do.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct FrameHeader {
    /// Stamp.
    pub meta: Meta,
    /// The tick this frame opens; robots answer with a report for this tick.
    pub tick: u64,
    /// Entries in the frame (one per robot slot, indexed by robot id).
    pub robots: u32,
    /// What the robots must do besides answering.
    pub flags: FrameFlags,
    /// Robots whose process was lost so far (their entries say [`BodyStatus::LOST`]); a change tells
    /// the Analyzer to look.
    pub lost: u32,
    /// The assignment epoch in force from this frame on: the newest the orchestrator has taken
    /// (0: none yet). Robots and the Analyzer act on exactly this one, and wait for it if it is
    /// still on its way to them: a publisher fills its subscribers' queues one after the
    /// other, so the orchestrator may hold an assignment that a robot's queue does not yet.
    /// (Epochs are at most one per tick, and ticks fit 32 bits.)
    pub epoch: u32,
}

/// [`FrameHeader::flags`]: a set of bits, each one of the constants; a receiver rejects a frame
/// with any other bit set.
#[repr(transparent)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    Hash,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
#[serde(transparent)]
pub struct FrameFlags(pub u32);

impl FrameFlags {
    /// The run is over, every process exits cleanly.
    pub const STOP: Self = Self(1);
    /// Every known bit.
    const KNOWN: u32 = Self::STOP.0;

    /// Whether every bit of `flag` is set.
    pub const fn contains(self, flag: Self) -> bool {
        self.0 & flag.0 == flag.0
    }
    /// Whether only known bits are set.
    pub const fn is_known(self) -> bool {
        self.0 & !Self::KNOWN == 0
    }
}

// SAFETY: a `#[repr(transparent)]` `u32`: no pointers, no padding, every bit pattern a value.
unsafe impl ZeroCopySend for FrameFlags {}

wire_enum! {
    /// [`RobotSense::status`]: the robot's body as the world has it.
    pub struct BodyStatus {
        /// The robot is alive and can move.
        ACTIVE = 0,
        /// The battery is empty; the robot cannot move or suppress.
        DEPLETED = 1,
        /// The robot's process was lost; the world keeps its body still.
        LOST = 2,
    }
}

/// One robot's sensing slice in a frame: its own body and the fires it can see.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct RobotSense {
    /// Robot id; equals the entry's index in the frame.
    pub robot: u32,
    /// Index into [`WorldMap::kinds`].
    pub kind: u32,
    /// The body's state.
    pub status: BodyStatus,
    /// Valid entries of [`RobotSense::fires`].
    pub n_fires: u32,
    /// Position, metres.
    pub position: Point,
    /// Heading, radians, counter-clockwise from +x.
    pub heading: f32,
    /// Remaining energy.
    pub battery: f32,
    /// Tick of the robot's last suppression attempt (meaningful if `last_attempt` is not
    /// [`AttemptOutcome::NONE`]).
    pub last_attempt_tick: u64,
    /// Fire of the last suppression attempt.
    pub last_attempt_fire: u32,
    /// What came of it, as the robot feels it (its extinguisher hit or not).
    pub last_attempt: AttemptOutcome,
    /// Fires within sensor range and line of sight, nearest first.
    pub fires: [FireSeen; MAX_SEEN_FIRES],
}

wire_enum! {
    /// [`RobotSense::last_attempt`] and [`RobotReport::last_attempt`]: the outcome of a robot's
    /// last suppression attempt.
    pub struct AttemptOutcome {
        /// No attempt yet.
        NONE = 0,
        /// The attempt knocked the fire down a step.
        SUCCESS = 1,
        /// The attempt was made and missed.
        FAILURE = 2,
        /// Too many robots on the fire: this one could not work it.
        CROWDED_OUT = 3,
        /// Not possible: fire out of reach, gone, or battery empty.
        REFUSED = 4,
    }
}

impl RobotSense {
    /// The valid fires.
    pub fn fires(&self) -> &[FireSeen] {
        &self.fires[..(self.n_fires as usize).min(MAX_SEEN_FIRES)]
    }
}

wire_enum! {
    /// [`RobotReport::kind`]: what a robot's report is.
    pub struct ReportKind {
        /// The robot's ports are up and it waits for frames.
        HELLO = 1,
        /// The answer to a frame.
        TICK = 2,
        /// The robot leaves (stop frame or termination signal).
        BYE = 3,
        /// The robot has the map and its controller is built; it can take frames.
        READY = 4,
    }
}

wire_enum! {
    /// [`RobotReport::status`]: what the robot's controller is doing (robot-proc's `Status`).
    pub struct ControllerStatus {
        /// Nothing to do and nowhere left to explore.
        IDLE = 0,
        /// Patrolling to discover fires.
        EXPLORING = 1,
        /// Driving toward its target fire.
        TRAVELLING = 2,
        /// Suppressing a fire in range.
        SUPPRESSING = 3,
        /// Its target cannot be reached; it holds position.
        UNREACHABLE = 4,
        /// Battery at or below the reserve; it has stopped.
        DEPLETED = 5,
    }
}

/// One robot's answer to a frame: its command, what it saw, and its own health.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct RobotReport {
    /// Stamp; `meta.sender` is the robot id.
    pub meta: Meta,
    /// The tick answered (for [`ReportKind::TICK`]).
    pub tick: u64,
    /// Epoch of the assignment the robot acted on (0 = none).
    pub assignment_epoch: u64,
    /// Heartbeat counter, +1 per report.
    pub heartbeat: u64,
    /// CPU time (user + system) of the robot process, microseconds (in a process hosting
    /// several robots, on its first robot only; 0 on the others).
    pub cpu_time_us: u64,
    /// Resident set size of the robot process, KiB (as `cpu_time_us`: on the first robot).
    pub rss_kib: u64,
    /// Samples this robot rejected so far.
    pub rejected: u64,
    /// Samples this robot saw missing (sequence gaps) so far.
    pub dropped: u64,
    /// Fire first detected → this robot got its assignment to it, microseconds; 0 = no new one.
    pub control_latency_us: u64,
    /// What the report is.
    pub kind: ReportKind,
    /// What the robot's controller is doing.
    pub status: ControllerStatus,
    /// Commanded velocity, metres per second.
    pub velocity: Point,
    /// Fire to suppress this tick, or [`NONE`].
    pub suppress: u32,
    /// Fire the robot is heading for, or [`NONE`].
    pub target: u32,
    /// Valid entries of [`RobotReport::detections`].
    pub n_detections: u32,
    /// Fire of the attempt reported in `last_attempt`.
    pub last_attempt_fire: u32,
    /// Tick of that attempt.
    pub last_attempt_tick: u64,
    /// Outcome of the robot's last suppression attempt, passed on from its frame.
    pub last_attempt: AttemptOutcome,
    /// Remaining energy.
    pub battery: f32,
    /// Position, metres.
    pub position: Point,
    /// The robot's type (index into [`WorldMap::kinds`]).
    pub robot_kind: u32,
    /// Fire of `control_latency_us` (the goal newly assigned), or [`NONE`].
    pub latency_fire: u32,
    /// Fires seen this tick.
    pub detections: [FireSeen; MAX_SEEN_FIRES],
}

impl RobotReport {
    /// The valid detections.
    pub fn detections(&self) -> &[FireSeen] {
        &self.detections[..(self.n_detections as usize).min(MAX_SEEN_FIRES)]
    }
}

/// [`GoalSpec::capacity`] and friends: no limit.
pub const UNLIMITED: u32 = 0;

wire_enum! {
    /// [`ProblemHeader::objective`]: how a problem's objective `W` sums the goals' values.
    pub struct ProblemObjective {
        /// `W = Σ w_j (1 − Π (1 − e_ij))`.
        SATURATING = 0,
        /// `W = Σ w_j min(1, Σ e_ij)`.
        ADDITIVE = 1,
    }
}

/// One goal of a planning problem: an action against one threat (several goals may share one).
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct GoalSpec {
    /// Stable goal id (never reused in a run).
    pub goal: u32,
    /// The fire (threat) the goal acts on.
    pub fire: u32,
    /// Value `w_j`.
    pub weight: f64,
    /// Robots that can usefully work the goal at once, or [`UNLIMITED`].
    pub capacity: u32,
    /// Fire type of the threat.
    pub fire_type: u32,
    /// Where the threat was last seen.
    pub position: Point,
    /// `CLOCK_MONOTONIC` ns when a robot first reported the threat (for control latency).
    pub detected_ns: u64,
}

/// Header of a planning problem: the goals and the constraints; the slice holds the eligible
/// (robot, goal) pairs. A robot without any pair is idle by necessity.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable, Serialize, Deserialize, JsonSchema,
)]
pub struct ProblemHeader {
    /// Stamp.
    pub meta: Meta,
    /// Planning epoch, increasing from 1.
    pub epoch: u64,
    /// Tick whose reports the problem was built from.
    pub tick: u64,
    /// Prevented damage the Analyzer attributes to the previous epoch's assignment (the
    /// planner's reinforcement).
    pub reward: f64,
    /// Budget `C_des` on the total cost (meaningful if `has_budget != 0`).
    pub budget: f64,
    /// 1 if `budget` applies.
    pub has_budget: u32,
    /// How the objective sums the goals.
    pub objective: ProblemObjective,
    /// Valid entries of [`ProblemHeader::goals`].
    pub n_goals: u32,
    /// Robots the Analyzer believes alive.
    pub n_robots: u32,
    /// The goals.
    #[serde(with = "serde_big_array::BigArray")]
    #[schemars(with = "Vec<GoalSpec>")]
    pub goals: [GoalSpec; MAX_GOALS],
}

impl Default for ProblemHeader {
    fn default() -> Self {
        Self {
            meta: Meta::default(),
            epoch: 0,
            tick: 0,
            reward: 0.0,
            budget: 0.0,
            has_budget: 0,
            objective: ProblemObjective::SATURATING,
            n_goals: 0,
            n_robots: 0,
            goals: [GoalSpec::default(); MAX_GOALS],
        }
    }
}

impl ProblemHeader {
    /// The valid goals.
    pub fn goals(&self) -> &[GoalSpec] {
        &self.goals[..(self.n_goals as usize).min(MAX_GOALS)]
    }
}

/// One eligible (robot, goal) pair of a problem.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct Candidate {
    /// Robot id.
    pub robot: u32,
    /// Index into [`ProblemHeader::goals`].
    pub goal: u32,
    /// Effective removal probability `e_ij` in [0, 1].
    pub effect: f32,
    /// Cost `c_ij` ≥ 0.
    pub cost: f32,
}

/// Header of an assignment: which goal each robot works on in this epoch. The slice has one
/// entry per robot, indexed by robot id.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable, Serialize, Deserialize, JsonSchema,
)]
pub struct AssignmentHeader {
    /// Stamp.
    pub meta: Meta,
    /// The problem's epoch.
    pub epoch: u64,
    /// The problem's tick.
    pub tick: u64,
    /// Objective `W` of the assignment.
    pub objective: f64,
    /// Upper bound on `W` for the problem.
    pub upper_bound: f64,
    /// Total cost of the assignment.
    pub cost: f64,
    /// Wall time of the solve, microseconds.
    pub solve_us: u64,
    /// Problems the planner rejected so far (malformed or stale).
    pub rejected: u64,
    /// Problems the planner saw missing so far (sequence gaps).
    pub dropped: u64,
    /// 1 if the planner's memory warm-started this solve.
    pub memory_hit: u32,
    /// Valid entries of [`AssignmentHeader::goals`].
    pub n_goals: u32,
    /// The goals, as in the problem.
    #[serde(with = "serde_big_array::BigArray")]
    #[schemars(with = "Vec<GoalSpec>")]
    pub goals: [GoalSpec; MAX_GOALS],
}

impl Default for AssignmentHeader {
    fn default() -> Self {
        Self {
            meta: Meta::default(),
            epoch: 0,
            tick: 0,
            objective: 0.0,
            upper_bound: 0.0,
            cost: 0.0,
            solve_us: 0,
            rejected: 0,
            dropped: 0,
            memory_hit: 0,
            n_goals: 0,
            goals: [GoalSpec::default(); MAX_GOALS],
        }
    }
}

impl AssignmentHeader {
    /// The valid goals.
    pub fn goals(&self) -> &[GoalSpec] {
        &self.goals[..(self.n_goals as usize).min(MAX_GOALS)]
    }

    /// The fixed fields a robot needs, copied without the goals.
    pub fn summary(&self) -> AssignmentSummary {
        AssignmentSummary {
            meta: self.meta,
            epoch: self.epoch,
            tick: self.tick,
            n_goals: self.n_goals,
        }
    }
}

/// The fields of an [`AssignmentHeader`] a robot reads besides its own order and goal (see
/// `bus::OrdersView`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssignmentSummary {
    /// Stamp.
    pub meta: Meta,
    /// [`AssignmentHeader::epoch`].
    pub epoch: u64,
    /// [`AssignmentHeader::tick`].
    pub tick: u64,
    /// [`AssignmentHeader::n_goals`].
    pub n_goals: u32,
}

impl AssignmentSummary {
    /// The checks of [`AssignmentHeader`]'s validation that concern these fields.
    pub fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        if self.epoch == 0 {
            return Err(Rejection::OutOfRange {
                field: "assignment.epoch",
            });
        }
        check_count("assignment.n_goals", self.n_goals, MAX_GOALS + 1)
    }
}

impl GoalSpec {
    /// Checks one goal as [`AssignmentHeader`]'s validation checks each of its goals.
    pub fn check(&self) -> Result<(), Rejection> {
        check_goal(self)
    }
}

/// One robot's order in an assignment.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct RobotOrder {
    /// Index into [`AssignmentHeader::goals`], or [`NONE`] (no goal: explore).
    pub goal: u32,
}

impl Default for RobotOrder {
    fn default() -> Self {
        Self { goal: NONE }
    }
}

/// What the Analyzer did with one tick's reports; the orchestrator's lockstep waits for it.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable, Serialize, Deserialize, JsonSchema,
)]
pub struct AnalyzerStatus {
    /// Stamp.
    pub meta: Meta,
    /// The tick whose frame the Analyzer answered.
    pub tick: u64,
    /// Epoch of the problem it published for this tick, or 0 if none.
    pub published_epoch: u64,
    /// Goals inserted into the GoalList so far.
    pub goals_inserted: u64,
    /// Goals removed from the GoalList so far.
    pub goals_removed: u64,
    /// Samples the Analyzer rejected so far.
    pub rejected: u64,
    /// Samples the Analyzer saw missing so far.
    pub dropped: u64,
    /// Goals in the GoalList now.
    pub goals: u32,
    /// Robots in the RobotList now.
    pub robots: u32,
    /// Robot types × fire types of [`AnalyzerStatus::quality`] in use.
    pub n_kinds: u32,
    /// Fire types in use.
    pub n_fire_types: u32,
    /// QualityDegree: estimated success probability per (robot type, fire type).
    pub quality: [[f32; MAX_FIRE_TYPES]; MAX_ROBOT_TYPES],
}

impl Default for AnalyzerStatus {
    fn default() -> Self {
        Self {
            meta: Meta::default(),
            tick: 0,
            published_epoch: 0,
            goals_inserted: 0,
            goals_removed: 0,
            rejected: 0,
            dropped: 0,
            goals: 0,
            robots: 0,
            n_kinds: 0,
            n_fire_types: 0,
            quality: [[0.0; MAX_FIRE_TYPES]; MAX_ROBOT_TYPES],
        }
    }
}

wire_enum! {
    /// [`Presence::role`]: which process announces itself.
    pub struct PresenceRole {
        /// The Analyzer.
        ANALYZER = 1,
        /// The planner.
        PLANNER = 2,
        /// The orchestrator (its bye: everything of the run has been said, the recorder may
        /// close its file).
        ORCHESTRATOR = 3,
    }
}

wire_enum! {
    /// [`Presence::state`]: what the process announces.
    pub struct PresenceState {
        /// The process's ports are up.
        HELLO = 1,
        /// The process leaves.
        BYE = 2,
    }
}

/// A process other than a robot announcing itself: the orchestrator starts the clock only when
/// every process is connected, or the first frame or problem could miss a subscriber.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct Presence {
    /// Stamp.
    pub meta: Meta,
    /// Which process.
    pub role: PresenceRole,
    /// What it announces.
    pub state: PresenceState,
    /// Process id.
    pub pid: u32,
    /// Unused, keeps the layout 8-byte aligned.
    pub reserved: u32,
}

impl Validate for Presence {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        if !self.role.is_known() {
            return Err(Rejection::OutOfRange {
                field: "presence.role",
            });
        }
        if !self.state.is_known() {
            return Err(Rejection::OutOfRange {
                field: "presence.state",
            });
        }
        Ok(())
    }
}

fn check_goal(goal: &GoalSpec) -> Result<(), Rejection> {
    check_finite("goal.weight", goal.weight)?;
    if goal.weight < 0.0 {
        return Err(Rejection::OutOfRange {
            field: "goal.weight",
        });
    }
    check_index("goal.fire_type", goal.fire_type, MAX_FIRE_TYPES)?;
    goal.position.check("goal.position")
}

impl Validate for ProblemHeader {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        if self.epoch == 0 {
            return Err(Rejection::OutOfRange {
                field: "problem.epoch",
            });
        }
        check_finite("problem.reward", self.reward)?;
        check_finite("problem.budget", self.budget)?;
        if self.has_budget > 1 || (self.has_budget == 1 && self.budget < 0.0) {
            return Err(Rejection::OutOfRange {
                field: "problem.budget",
            });
        }
        if !self.objective.is_known() {
            return Err(Rejection::OutOfRange {
                field: "problem.objective",
            });
        }
        check_count("problem.n_goals", self.n_goals, MAX_GOALS + 1)?;
        check_count(
            "problem.n_robots",
            self.n_robots,
            limits.robots as usize + 1,
        )?;
        self.goals().iter().try_for_each(check_goal)
    }
}

impl Validate for Candidate {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        check_index("candidate.robot", self.robot, limits.robots as usize)?;
        check_index("candidate.goal", self.goal, MAX_GOALS)?;
        check_unit("candidate.effect", self.effect as f64)?;
        check_finite("candidate.cost", self.cost as f64)?;
        if self.cost < 0.0 {
            return Err(Rejection::OutOfRange {
                field: "candidate.cost",
            });
        }
        Ok(())
    }
}

impl Validate for AssignmentHeader {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.summary().validate(limits)?;
        check_finite("assignment.objective", self.objective)?;
        check_finite("assignment.upper_bound", self.upper_bound)?;
        check_finite("assignment.cost", self.cost)?;
        self.goals().iter().try_for_each(check_goal)
    }
}

impl Validate for RobotOrder {
    fn validate(&self, _limits: &Limits) -> Result<(), Rejection> {
        if self.goal == NONE || (self.goal as usize) < MAX_GOALS {
            Ok(())
        } else {
            Err(Rejection::OutOfRange {
                field: "order.goal",
            })
        }
    }
}

impl Validate for AnalyzerStatus {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        check_count("analyzer.n_kinds", self.n_kinds, MAX_ROBOT_TYPES + 1)?;
        check_count(
            "analyzer.n_fire_types",
            self.n_fire_types,
            MAX_FIRE_TYPES + 1,
        )?;
        for row in &self.quality {
            for q in row {
                check_unit("analyzer.quality", *q as f64)?;
            }
        }
        Ok(())
    }
}

/// Fires one robot's bids can carry: its goal list (burning fires and fires known out).
pub const MAX_BID_FIRES: usize = 32;
/// Slot tasks per fire: a crew of at most this many robots is planned per fire.
pub const MAX_BID_SLOTS: usize = 16;
/// Slot tasks in one bids message.
pub const MAX_BID_TASKS: usize = MAX_BID_FIRES * MAX_BID_SLOTS;

/// [`BidFire::state`]: the fire burns.
pub const BID_FIRE_BURNING: u32 = 0;
/// [`BidFire::state`]: the fire was seen to be out.
pub const BID_FIRE_OUT: u32 = 1;

/// One fire of a robot's goal list as it passes it on: what was observed, and when.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Pod, Zeroable)]
pub struct BidFire {
    /// The world's fire id.
    pub id: u32,
    /// Index into the scenario's fire types.
    pub fire_type: u32,
    /// Observed centre.
    pub position: Point,
    /// Observed radius, metres.
    pub radius: f32,
    /// Observed intensity in [0, 1].
    pub intensity: f32,
    /// Tick of the observation (a newer one replaces an older one everywhere).
    pub seen_tick: u64,
    /// `BID_FIRE_*`.
    pub state: u32,
    /// Slot tasks of this fire in [`BidsHeader::tasks`] (0 for a fire that is out).
    pub slots: u32,
}

/// One slot task as the sender believes it: CBBA's winner `z` and winning bid `y`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Pod, Zeroable)]
pub struct BidTask {
    /// The fire.
    pub fire: u32,
    /// The slot in its crew, from 0.
    pub slot: u32,
    /// The winning robot, or [`NONE`].
    pub winner: u32,
    /// The winning bid (expected prevented damage), ≥ 0; 0 without a winner.
    pub bid: f32,
}

/// A robot's own suppression outcomes against one fire type, so far.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Pod, Zeroable)]
pub struct BidOutcomes {
    /// Attempts that knocked the fire down.
    pub successes: u32,
    /// Attempts that missed.
    pub failures: u32,
}

/// One robot's CBBA state after a consensus round, for its neighbours: its goal list and, per
/// slot task, the winner and bid it knows of. The slice holds its timestamps `s[k]`, one per
/// robot of the run. Tasks come grouped by fire in the order of `fires`, slots from 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
pub struct BidsHeader {
    /// Stamp; `meta.sender` is the robot id.
    pub meta: Meta,
    /// The tick of the round this is the result of.
    pub tick: u64,
    /// Valid entries of [`BidsHeader::fires`].
    pub n_fires: u32,
    /// Valid entries of [`BidsHeader::tasks`]: the sum of the fires' slots.
    pub n_tasks: u32,
    /// Neighbours' messages the sender used in this round.
    pub heard: u32,
    /// The sender's robot type (index into [`WorldMap::kinds`]).
    pub kind: u32,
    /// The sender's own suppression outcomes, per fire type.
    pub outcomes: [BidOutcomes; MAX_FIRE_TYPES],
    /// The goal list.
    pub fires: [BidFire; MAX_BID_FIRES],
    /// The slot tasks.
    pub tasks: [BidTask; MAX_BID_TASKS],
}

impl Default for BidsHeader {
    fn default() -> Self {
        Self {
            meta: Meta::default(),
            tick: 0,
            n_fires: 0,
            n_tasks: 0,
            heard: 0,
            kind: 0,
            outcomes: [BidOutcomes::default(); MAX_FIRE_TYPES],
            fires: [BidFire::default(); MAX_BID_FIRES],
            tasks: [BidTask::default(); MAX_BID_TASKS],
        }
    }
}

impl BidsHeader {
    /// The valid fires.
    pub fn fires(&self) -> &[BidFire] {
        &self.fires[..(self.n_fires as usize).min(MAX_BID_FIRES)]
    }
    /// The valid slot tasks.
    pub fn tasks(&self) -> &[BidTask] {
        &self.tasks[..(self.n_tasks as usize).min(MAX_BID_TASKS)]
    }
    /// Bytes of the header that carry something: all of it but the unused fire and task
    /// entries.
    pub fn valid_bytes(&self) -> usize {
        let unused_fires = MAX_BID_FIRES - self.fires().len();
        let unused_tasks = MAX_BID_TASKS - self.tasks().len();
        std::mem::size_of::<Self>()
            - unused_fires * std::mem::size_of::<BidFire>()
            - unused_tasks * std::mem::size_of::<BidTask>()
    }
}

/// `s[k]`: the time (a round number, 0 = never) of the newest information the sender has from
/// robot `k`, the entry's index.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Pod, Zeroable)]
pub struct BidStamp {
    /// The round.
    pub round: u64,
}

impl Validate for BidStamp {
    fn validate(&self, _limits: &Limits) -> Result<(), Rejection> {
        Ok(())
    }
}

impl Validate for BidsHeader {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        check_index("bids.sender", self.meta.sender, limits.robots as usize)?;
        check_count("bids.n_fires", self.n_fires, MAX_BID_FIRES + 1)?;
        check_count("bids.n_tasks", self.n_tasks, MAX_BID_TASKS + 1)?;
        check_count("bids.heard", self.heard, limits.robots as usize)?;
        check_index("bids.kind", self.kind, MAX_ROBOT_TYPES)?;
        let mut tasks = self.tasks().iter();
        let mut slots_total = 0usize;
        for fire in self.fires() {
            check_index("bids.fire.fire_type", fire.fire_type, MAX_FIRE_TYPES)?;
            fire.position.check("bids.fire.position")?;
            check_unit("bids.fire.intensity", fire.intensity as f64)?;
            check_finite("bids.fire.radius", fire.radius as f64)?;
            let out_of_range = |field| Err(Rejection::OutOfRange { field });
            if fire.radius < 0.0 {
                return out_of_range("bids.fire.radius");
            }
            if fire.state > BID_FIRE_OUT || (fire.state == BID_FIRE_OUT && fire.slots != 0) {
                return out_of_range("bids.fire.state");
            }
            check_count("bids.fire.slots", fire.slots, MAX_BID_SLOTS + 1)?;
            slots_total += fire.slots as usize;
            for slot in 0..fire.slots {
                let Some(task) = tasks.next() else {
                    return out_of_range("bids.n_tasks");
                };
                if task.fire != fire.id || task.slot != slot {
                    return out_of_range("bids.task.slot");
                }
                if task.winner != NONE {
                    check_index("bids.task.winner", task.winner, limits.robots as usize)?;
                }
                check_finite("bids.task.bid", task.bid as f64)?;
                if task.bid < 0.0 || (task.winner == NONE && task.bid != 0.0) {
                    return out_of_range("bids.task.bid");
                }
            }
        }
        if slots_total != self.n_tasks as usize {
            return Err(Rejection::OutOfRange {
                field: "bids.n_tasks",
            });
        }
        Ok(())
    }
}

impl Validate for Meta {
    fn validate(&self, _limits: &Limits) -> Result<(), Rejection> {
        if self.schema != SCHEMA_VERSION {
            return Err(Rejection::Schema { got: self.schema });
        }
        Ok(())
    }
}

impl Validate for WorldMap {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        check_finite("map.dt", self.dt as f64)?;
        check_finite("map.width", self.width as f64)?;
        check_finite("map.height", self.height as f64)?;
        if self.dt <= 0.0 || self.width <= 0.0 || self.height <= 0.0 {
            return Err(Rejection::OutOfRange { field: "map.size" });
        }
        check_count("map.robots", self.robots, limits.robots as usize + 1)?;
        check_count("map.n_walls", self.n_walls, MAX_OBSTACLES + 1)?;
        check_count("map.n_kinds", self.n_kinds, MAX_ROBOT_TYPES + 1)?;
        check_count("map.n_fire_types", self.n_fire_types, MAX_FIRE_TYPES + 1)?;
        for wall in self.walls() {
            wall.a.check("map.wall")?;
            wall.b.check("map.wall")?;
        }
        for kind in self.kinds() {
            for v in [
                kind.radius,
                kind.speed_limit,
                kind.sensor_range,
                kind.suppress_range,
                kind.battery_capacity,
                kind.drain_per_metre,
                kind.drain_per_suppress,
            ] {
                check_finite("map.kind", v as f64)?;
                if v < 0.0 {
                    return Err(Rejection::OutOfRange { field: "map.kind" });
                }
            }
        }
        Ok(())
    }
}

impl Validate for FrameHeader {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        check_count("frame.robots", self.robots, limits.robots as usize + 1)?;
        check_count("frame.lost", self.lost, limits.robots as usize + 1)?;
        if !self.flags.is_known() {
            return Err(Rejection::OutOfRange {
                field: "frame.flags",
            });
        }
        Ok(())
    }
}

impl Validate for RobotSense {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        check_index("sense.robot", self.robot, limits.robots as usize)?;
        check_index("sense.kind", self.kind, MAX_ROBOT_TYPES)?;
        if !self.status.is_known() {
            return Err(Rejection::OutOfRange {
                field: "sense.status",
            });
        }
        check_count("sense.n_fires", self.n_fires, MAX_SEEN_FIRES + 1)?;
        self.position.check("sense.position")?;
        check_finite("sense.heading", self.heading as f64)?;
        check_finite("sense.battery", self.battery as f64)?;
        if !self.last_attempt.is_known() {
            return Err(Rejection::OutOfRange {
                field: "sense.last_attempt",
            });
        }
        self.fires().iter().try_for_each(FireSeen::check)
    }
}

impl Validate for RobotReport {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        check_index("report.sender", self.meta.sender, limits.robots as usize)?;
        if !self.kind.is_known() {
            return Err(Rejection::OutOfRange {
                field: "report.kind",
            });
        }
        if !self.status.is_known() {
            return Err(Rejection::OutOfRange {
                field: "report.status",
            });
        }
        self.velocity.check("report.velocity")?;
        self.position.check("report.position")?;
        check_index("report.robot_kind", self.robot_kind, MAX_ROBOT_TYPES)?;
        check_finite("report.battery", self.battery as f64)?;
        if !self.last_attempt.is_known() {
            return Err(Rejection::OutOfRange {
                field: "report.last_attempt",
            });
        }
        check_count("report.n_detections", self.n_detections, MAX_SEEN_FIRES + 1)?;
        self.detections().iter().try_for_each(FireSeen::check)
    }
}

/// `value < bound`, for counts whose bound is inclusive of the maximum.
fn check_count(field: &'static str, value: u32, bound: usize) -> Result<(), Rejection> {
    check_index(field, value, bound)
}

/// The first `size_of::<T>()` bytes of `bytes` (zero-filled beyond its end) as a `T`: what a
/// receiver finds in shared memory another process wrote, for the fuzz target and the
/// property test of the validators.
pub fn from_bytes<T: Pod>(bytes: &[u8]) -> T {
    let mut value = T::zeroed();
    let n = bytes.len().min(size_of::<T>());
    bytemuck::bytes_of_mut(&mut value)[..n].copy_from_slice(&bytes[..n]);
    value
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> Limits {
        Limits { robots: 10 }
    }

    fn good_report() -> RobotReport {
        RobotReport {
            meta: Meta {
                schema: SCHEMA_VERSION,
                sender: 3,
                seq: 1,
                sent_ns: 1,
            },
            kind: ReportKind::TICK,
            n_detections: 1,
            ..Default::default()
        }
    }

    #[test]
    fn a_good_report_passes() {
        assert_eq!(good_report().validate(&limits()), Ok(()));
    }

    #[test]
    fn wrong_schema_is_rejected() {
        let mut r = good_report();
        r.meta.schema = 99;
        assert_eq!(r.validate(&limits()), Err(Rejection::Schema { got: 99 }));
    }

    #[test]
    fn robot_out_of_range_is_rejected() {
        let mut r = good_report();
        r.meta.sender = 10;
        assert!(matches!(
            r.validate(&limits()),
            Err(Rejection::OutOfRange {
                field: "report.sender"
            })
        ));
    }

    #[test]
    fn nan_is_rejected() {
        let mut r = good_report();
        r.velocity.x = f32::NAN;
        assert!(matches!(
            r.validate(&limits()),
            Err(Rejection::NonFinite {
                field: "report.velocity"
            })
        ));
        let mut r = good_report();
        r.detections[0].intensity = f32::INFINITY;
        assert!(r.validate(&limits()).is_err());
    }

    #[test]
    fn detection_count_beyond_the_array_is_rejected() {
        let mut r = good_report();
        r.n_detections = MAX_SEEN_FIRES as u32 + 1;
        assert!(r.validate(&limits()).is_err());
        r.n_detections = MAX_SEEN_FIRES as u32;
        assert_eq!(r.validate(&limits()), Ok(()));
    }

    fn good_bids() -> BidsHeader {
        let mut b = BidsHeader {
            meta: good_report().meta,
            tick: 4,
            n_fires: 2,
            n_tasks: 2,
            ..Default::default()
        };
        b.fires[0] = BidFire {
            id: 7,
            slots: 2,
            intensity: 0.4,
            ..Default::default()
        };
        b.fires[1] = BidFire {
            id: 9,
            state: BID_FIRE_OUT,
            ..Default::default()
        };
        b.tasks[0] = BidTask {
            fire: 7,
            slot: 0,
            winner: 3,
            bid: 0.25,
        };
        b.tasks[1] = BidTask {
            fire: 7,
            slot: 1,
            winner: NONE,
            bid: 0.0,
        };
        b
    }

    #[test]
    fn good_bids_pass() {
        assert_eq!(good_bids().validate(&limits()), Ok(()));
    }

    #[test]
    fn bids_with_a_bad_field_are_rejected() {
        type Edit = fn(&mut BidsHeader);
        let edits: [(&str, Edit); 11] = [
            ("bids.sender", |b| b.meta.sender = 10),
            ("bids.n_fires", |b| b.n_fires = MAX_BID_FIRES as u32 + 1),
            ("bids.n_tasks", |b| b.n_tasks = 1),
            ("bids.task.winner", |b| b.tasks[0].winner = 10),
            ("bids.task.bid", |b| b.tasks[0].bid = f32::NAN),
            ("bids.task.bid", |b| b.tasks[1].bid = 0.5),
            ("bids.task.bid", |b| b.tasks[0].bid = -1.0),
            ("bids.task.slot", |b| b.tasks[1].slot = 0),
            ("bids.fire.state", |b| b.fires[1].slots = 1),
            ("bids.fire.intensity", |b| b.fires[0].intensity = 2.0),
            ("bids.fire.slots", |b| {
                b.fires[0].slots = MAX_BID_SLOTS as u32 + 1;
            }),
        ];
        for (field, edit) in edits {
            let mut b = good_bids();
            edit(&mut b);
            let got = b.validate(&limits());
            assert!(
                matches!(got, Err(Rejection::OutOfRange { field: f } | Rejection::NonFinite { field: f }) if f == field),
                "{field}: {got:?}"
            );
        }
    }

    #[test]
    fn unknown_wire_codes_are_rejected_by_field() {
        let rejected = |field| Err(Rejection::OutOfRange { field });
        let mut r = good_report();
        r.kind = ReportKind(0);
        assert_eq!(r.validate(&limits()), rejected("report.kind"));
        let mut r = good_report();
        r.status = ControllerStatus(6);
        assert_eq!(r.validate(&limits()), rejected("report.status"));
        let mut r = good_report();
        r.last_attempt = AttemptOutcome(5);
        assert_eq!(r.validate(&limits()), rejected("report.last_attempt"));

        let s = RobotSense {
            status: BodyStatus(3),
            ..Default::default()
        };
        assert_eq!(s.validate(&limits()), rejected("sense.status"));
        let s = RobotSense {
            last_attempt: AttemptOutcome(u32::MAX),
            ..Default::default()
        };
        assert_eq!(s.validate(&limits()), rejected("sense.last_attempt"));

        let meta = good_report().meta;
        let frame = |flags| FrameHeader {
            meta,
            flags,
            ..Default::default()
        };
        assert_eq!(frame(FrameFlags::STOP).validate(&limits()), Ok(()));
        assert_eq!(
            frame(FrameFlags(2)).validate(&limits()),
            rejected("frame.flags")
        );

        let problem = ProblemHeader {
            meta,
            epoch: 1,
            objective: ProblemObjective(2),
            ..Default::default()
        };
        assert_eq!(problem.validate(&limits()), rejected("problem.objective"));

        let hello = Presence {
            meta,
            role: PresenceRole::PLANNER,
            state: PresenceState::HELLO,
            ..Default::default()
        };
        assert_eq!(hello.validate(&limits()), Ok(()));
        let stranger = Presence {
            role: PresenceRole(4), // 3 is the orchestrator (its bye ends a recording)
            ..hello
        };
        assert_eq!(stranger.validate(&limits()), rejected("presence.role"));
        let mumble = Presence {
            state: PresenceState(0),
            ..hello
        };
        assert_eq!(mumble.validate(&limits()), rejected("presence.state"));
    }

    #[test]
    fn a_wire_code_is_a_u32_that_prints_its_name() {
        assert_eq!(size_of::<ReportKind>(), size_of::<u32>());
        assert_eq!(align_of::<FrameFlags>(), align_of::<u32>());
        assert_eq!(format!("{:?}", ReportKind::READY), "ReportKind::READY");
        assert_eq!(format!("{:?}", AttemptOutcome(9)), "AttemptOutcome(9)");
        assert!(AttemptOutcome::REFUSED.is_known() && !AttemptOutcome(5).is_known());
        assert!(FrameFlags::STOP.contains(FrameFlags::STOP));
        assert!(!FrameFlags::default().contains(FrameFlags::STOP));
    }

    #[test]
    fn sense_checks_fire_type_and_intensity() {
        let mut s = RobotSense {
            robot: 2,
            n_fires: 1,
            ..Default::default()
        };
        assert_eq!(s.validate(&limits()), Ok(()));
        s.fires[0].fire_type = MAX_FIRE_TYPES as u32;
        assert!(s.validate(&limits()).is_err());
        s.fires[0].fire_type = 0;
        s.fires[0].intensity = 1.5;
        assert!(s.validate(&limits()).is_err());
    }

    /// Any bytes as a sample of any message type, against any run size: rejected or
    /// accepted, never a panic, and an accepted one reads within its bounds.
    fn check_any<T: Pod + Validate + std::fmt::Debug>(
        bytes: &[u8],
        robots: u32,
        read: impl Fn(&T) -> bool,
    ) {
        let value: T = from_bytes(bytes);
        if value.validate(&Limits { robots }).is_ok() {
            assert!(read(&value), "{value:?}");
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 256,
            rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0xb05),
            failure_persistence: None,
            ..proptest::prelude::ProptestConfig::default()
        })]

        #[test]
        fn any_bytes_are_rejected_or_accepted_never_a_panic(
            bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..6000),
            schema_ok in proptest::prelude::any::<bool>(),
            robots in 1u32..=MAX_ROBOTS as u32,
        ) {
            let mut bytes = bytes;
            // Half the samples carry the right schema, so the checks past it are reached.
            if schema_ok && bytes.len() >= 4 {
                bytes[..4].copy_from_slice(&SCHEMA_VERSION.to_ne_bytes());
            }
            check_any::<WorldMap>(&bytes, robots, |m| {
                m.walls().len() <= MAX_OBSTACLES && m.robots <= robots
            });
            check_any::<FrameHeader>(&bytes, robots, |h| h.robots <= robots);
            check_any::<RobotSense>(&bytes, robots, |s| s.robot < robots);
            check_any::<RobotReport>(&bytes, robots, |r| r.meta.sender < robots);
            check_any::<ProblemHeader>(&bytes, robots, |h| h.epoch > 0 && h.n_robots <= robots);
            check_any::<Candidate>(&bytes, robots, |c| c.robot < robots);
            check_any::<AssignmentHeader>(&bytes, robots, |h| h.goals().len() <= MAX_GOALS);
            check_any::<RobotOrder>(&bytes, robots, |o| o.goal == NONE || (o.goal as usize) < MAX_GOALS);
            check_any::<AnalyzerStatus>(&bytes, robots, |_| true);
            check_any::<Presence>(&bytes, robots, |p| p.role.is_known());
            check_any::<BidsHeader>(&bytes, robots, |h| {
                h.meta.sender < robots
                    && h.fires().iter().map(|f| f.slots as usize).sum::<usize>() == h.tasks().len()
            });
            check_any::<crate::observe::TruthHeader>(&bytes, robots, |h| h.active_robots <= robots);
            check_any::<crate::observe::FireTruth>(&bytes, robots, |f| f.intensity <= 1.0);
            check_any::<crate::observe::RecorderStatus>(&bytes, robots, |r| r.live_port <= 65535);
        }
    }
}

//! The Analyzer: its lists, what it learns from reports, and the planning problem it builds.

use std::collections::BTreeMap;
use std::sync::Arc;

use bus::{
    ATTEMPT_CROWDED_OUT, ATTEMPT_FAILURE, ATTEMPT_REFUSED, ATTEMPT_SUCCESS, AnalyzerStatus,
    AssignmentHeader, Candidate, GoalSpec, MAX_FIRE_TYPES, MAX_GOALS, MAX_ROBOT_TYPES,
    MAX_SEEN_FIRES, NONE, OBJECTIVE_ADDITIVE, OBJECTIVE_SATURATING, ProblemHeader, REPORT_BYE,
    REPORT_HELLO, REPORT_TICK, RobotOrder, RobotReport, SCHEMA_VERSION, SENDER_ANALYZER, UNLIMITED,
    WorldMap,
};
use robot_proc::nav::{
    DistanceField, GridSpec, Map, NavError, OccupancyGrid, Point, Segment, distance,
    segment_distance,
};
use serde::{Deserialize, Serialize};

use crate::config::{AnalyzerConfig, ConfigError, EffectModel, GoalValue, Objective};
use crate::estimate::{
    GrowthEstimate, Occurrence, QualityDegree, beta_mean, logistic_step, mean_logistic,
};

/// Why an Analyzer could not be built or restored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalyzerError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The world map is unusable or does not fit the configuration.
    #[error("world map field `{field}`: {reason}")]
    Map {
        /// The map field, like `n_kinds` or `kinds[2].speed_limit`.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The navigation grid could not be built.
    #[error("navigation grid: {0}")]
    Nav(#[from] NavError),
    /// A snapshot could not be read or does not fit the configuration.
    #[error("snapshot: {0}")]
    Snapshot(String),
}

/// Why a report was not used. The Analyzer's lists are unchanged by a rejected report.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReportError {
    /// The sender is not a robot of this run.
    #[error("report from robot {robot}: the run has {robots} robots")]
    UnknownRobot {
        /// The sender.
        robot: u32,
        /// Robots in the run.
        robots: u32,
    },
    /// A field is out of range or not finite.
    #[error("report from robot {robot}: field `{field}`: {reason}")]
    Field {
        /// The sender.
        robot: u32,
        /// Path of the field, like `detections[3].fire_type`.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The robot left (BYE) or was declared lost; it is not taken back.
    #[error("report from robot {robot}, which has left the run")]
    Retired {
        /// The sender.
        robot: u32,
    },
}

/// Why an assignment was not taken as the current one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AssignmentError {
    /// The epoch was never published by this Analyzer.
    #[error("assignment for epoch {epoch}, but the last problem published was epoch {published}")]
    UnknownEpoch {
        /// The assignment's epoch.
        epoch: u64,
        /// The newest epoch published.
        published: u64,
    },
    /// An assignment of a newer epoch is already current.
    #[error("assignment for epoch {epoch} is older than the current epoch {current}")]
    Stale {
        /// The assignment's epoch.
        epoch: u64,
        /// The current assignment's epoch.
        current: u64,
    },
    /// An order names a goal the header does not have.
    #[error("order of robot {robot}: goal index {goal} is beyond the {goals} goals")]
    GoalOutOfRange {
        /// The robot.
        robot: u32,
        /// The index.
        goal: u32,
        /// Goals in the header.
        goals: u32,
    },
}

/// Where a robot stands in the RobotList.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RobotState {
    /// Heard recently: in the RobotList.
    Active,
    /// Not heard for `missed_ticks` ticks: out of the list until heard again.
    Silent,
    /// Declared lost by the orchestrator: out for good.
    Lost,
    /// Said BYE: out for good.
    Left,
}

/// One robot as the Analyzer knows it (RobotList and ResourceList).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotEntry {
    /// Robot id.
    pub id: u32,
    /// Robot type (index into the map's kinds and the configured robot types).
    pub kind: u32,
    /// Position at the start of the last reported tick, metres.
    pub position: Point,
    /// Remaining energy (ResourceList).
    pub battery: f64,
    /// Controller status code (robot-proc's `status_code`).
    pub status: u32,
    /// Epoch of the assignment the robot acted on.
    pub assignment_epoch: u64,
    /// Heartbeat counter of the last report.
    pub heartbeat: u64,
    /// CPU time of the robot process, microseconds (ResourceList).
    pub cpu_time_us: u64,
    /// Resident set size of the robot process, KiB (ResourceList).
    pub rss_kib: u64,
    /// Tick of the last report.
    pub last_tick: u64,
    /// Last tick at whose end the robot had been heard.
    pub last_heard: Option<u64>,
    /// Where it stands in the list.
    pub state: RobotState,
    /// Attempt outcomes of this robot, per fire type (for the per-robot quality).
    pub successes: Vec<u64>,
    /// Failed attempts of this robot, per fire type.
    pub failures: Vec<u64>,
    /// Tick of the newest attempt already counted, so that a repeated report counts once.
    last_attempt_tick: Option<u64>,
    heard_this_tick: bool,
    was_available: bool,
}

/// One detected, still burning fire (a threat) of the GoalList.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Threat {
    /// The world's fire id.
    pub fire: u32,
    /// Fire type index.
    pub fire_type: u32,
    /// Observed centre, metres.
    pub position: Point,
    /// Latest observed radius, metres.
    pub radius: f64,
    /// Latest observed intensity.
    pub intensity: f64,
    /// Tick of the first detection.
    pub first_seen_tick: u64,
    /// `sent_ns` of the report with the first detection (for control latency).
    pub detected_ns: u64,
    /// Tick of the latest sighting.
    pub last_seen_tick: u64,
    /// Ids of its goals.
    pub goals: Vec<u32>,
    /// Newest tick at which a robot in range and in sight did not see it.
    absent_tick: Option<u64>,
    /// Successful attempts on it, by attempt tick (recent ticks only).
    successes: BTreeMap<u64, u32>,
    /// The newest sighting used for growth learning: (tick, intensity).
    last_observation: Option<(u64, f64)>,
}

/// One goal: an action against one threat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Goal {
    /// Stable goal id, never reused.
    pub id: u32,
    /// The fire it acts on.
    pub fire: u32,
    /// Robots that can usefully work it at once, or [`UNLIMITED`].
    pub capacity: u32,
    /// Goals its threat is split into (`G`).
    pub shares: u32,
}

/// Prevented damage of one goal in a reward window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoalReward {
    /// Goal id.
    pub goal: u32,
    /// Its share of its threat's prevented damage.
    pub prevented_damage: f64,
}

/// The prevented damage attributed to one epoch's assignment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochReward {
    /// The epoch whose assignment was in force.
    pub epoch: u64,
    /// The window: ticks `from_tick + 1 ..= to_tick`.
    pub from_tick: u64,
    /// Last tick of the window.
    pub to_tick: u64,
    /// Σ over goals.
    pub prevented_damage: f64,
    /// Per goal (threats split equally among their goals).
    pub per_goal: Vec<GoalReward>,
}

/// Why a (robot, goal) pair is left out of the problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ineligible {
    /// The robot is not in the RobotList.
    UnknownRobot,
    /// The fire is not in the GoalList.
    UnknownThreat,
    /// The robot's battery is at its reserve.
    Depleted,
    /// No path leads from the robot to the fire.
    Unreachable,
    /// The robot cannot arrive within the horizon.
    BeyondHorizon,
    /// The battery cannot pay for the trip plus the reserve and at least one tick of work.
    Battery,
    /// The estimated quality is 0.
    NoChance,
}

/// The model's numbers for one (robot, threat) pair; see the crate docs for the formulas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Assessment {
    /// Path length from the robot to the fire's centre, metres.
    pub path_m: f64,
    /// Distance to drive until the fire is within reach, metres.
    pub drive_m: f64,
    /// Ticks to get there.
    pub travel_ticks: f64,
    /// Ticks it can work the fire within the horizon (time and battery).
    pub work_ticks: f64,
    /// Normalised performance degree `x̄ = work_ticks / H`.
    pub performance: f64,
    /// Estimated quality `p̂`.
    pub quality: f64,
    /// Required successes per tick of one goal of the threat, `r_j`.
    pub required_rate: f64,
    /// `e_ij`.
    pub effect: f64,
    /// `c_ij`, energy.
    pub cost: f64,
}

/// What the Analyzer knows of a robot kind from the map, in f64.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Kind {
    speed: f64,
    sensor_range: f64,
    suppress_range: f64,
    capacity: f64,
    drain_per_metre: f64,
    drain_per_suppress: f64,
}

/// The current assignment and its reward window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Window {
    epoch: u64,
    opened_tick: u64,
    open: bool,
    /// Per fire: (danger, goal ids, unsuppressed intensity, prevented damage so far).
    threats: BTreeMap<u32, WindowThreat>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct WindowThreat {
    danger: f64,
    fire_type: u32,
    goals: Vec<u32>,
    unsuppressed: f64,
    prevented: f64,
}

/// Everything a snapshot keeps: the lists and the learning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct State {
    robots: BTreeMap<u32, RobotEntry>,
    threats: BTreeMap<u32, Threat>,
    goals: BTreeMap<u32, Goal>,
    /// Fire type of every fire ever seen (attempts may name fires already removed).
    fire_types: BTreeMap<u32, u32>,
    quality: QualityDegree,
    growth: Vec<GrowthEstimate>,
    occurrence: Occurrence,
    next_goal: u32,
    goals_inserted: u64,
    goals_removed: u64,
    /// Fires seen again after they were declared out.
    reappeared: u64,
    rejected: u64,
    /// Attempts that named a fire never seen (no fire type to learn about).
    unattributed_attempts: u64,
    epoch: u64,
    last_tick: Option<u64>,
    last_plan_tick: Option<u64>,
    last_built: Option<(u64, u64)>,
    plan_pending: bool,
    tick_changed: bool,
    assignment: BTreeMap<u32, u32>,
    window: Option<Window>,
    last_reward: Option<EpochReward>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Snapshot {
    version: u32,
    robot_types: usize,
    fire_types: usize,
    goals_per_threat: u32,
    state: State,
}

const SNAPSHOT_VERSION: u32 = 1;
/// Success counts are kept for this many ticks back (the growth learner needs the last one).
const SUCCESS_MEMORY_TICKS: u64 = 4;

/// The Analyzer of the paper's figure 1: from robot reports it keeps the GoalList, RobotList,
/// ResourceList and QualityDegree, learns growth rates and occurrence frequencies, and builds
/// the planning problem of each epoch. See the crate docs for the model.
#[derive(Debug, Clone)]
pub struct Analyzer {
    config: AnalyzerConfig,
    robots_in_run: u32,
    dt: f64,
    horizon: f64,
    walls: Vec<Segment>,
    kinds: Vec<Kind>,
    /// One grid for the largest radius, or one per distinct radius; `kind_grid[kind]` indexes
    /// it.
    grids: Vec<Arc<OccupancyGrid>>,
    kind_grid: Vec<usize>,
    /// Per fire, one distance field per grid (`None`: the fire lies in a wall).
    fields: BTreeMap<u32, Vec<Option<DistanceField>>>,
    state: State,
}

fn map_err(field: impl Into<String>, reason: impl Into<String>) -> AnalyzerError {
    AnalyzerError::Map {
        field: field.into(),
        reason: reason.into(),
    }
}

impl Analyzer {
    /// An Analyzer with empty lists and the priors, for the run described by `map`.
    ///
    /// The map must have as many kinds and fire types as the configuration has robot and fire
    /// types; its walls and arena build the occupancy grid for the largest robot radius (or one
    /// per radius with `grid.per_radius`), with the robots' own grid settings by default.
    pub fn new(config: AnalyzerConfig, map: &WorldMap) -> Result<Self, AnalyzerError> {
        config.validate()?;
        if map.n_kinds as usize != config.robot_types.len() {
            return Err(map_err(
                "n_kinds",
                format!(
                    "{} robot kinds, the configuration has {} robot types",
                    map.n_kinds,
                    config.robot_types.len()
                ),
            ));
        }
        if map.n_fire_types as usize != config.fire_types.len() {
            return Err(map_err(
                "n_fire_types",
                format!(
                    "{} fire types, the configuration has {}",
                    map.n_fire_types,
                    config.fire_types.len()
                ),
            ));
        }
        let dt = f64::from(map.dt);
        if !(dt.is_finite() && dt > 0.0) {
            return Err(map_err("dt", format!("{dt} is not a positive tick length")));
        }
        let mut kinds = Vec::new();
        for (k, kind) in map.kinds().iter().enumerate() {
            let values = [
                ("radius", kind.radius),
                ("speed_limit", kind.speed_limit),
                ("sensor_range", kind.sensor_range),
                ("suppress_range", kind.suppress_range),
                ("battery_capacity", kind.battery_capacity),
                ("drain_per_metre", kind.drain_per_metre),
                ("drain_per_suppress", kind.drain_per_suppress),
            ];
            for (name, v) in values {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(map_err(
                        format!("kinds[{k}].{name}"),
                        format!("{v} is not ≥ 0"),
                    ));
                }
            }
            kinds.push(Kind {
                speed: f64::from(kind.speed_limit),
                sensor_range: f64::from(kind.sensor_range),
                suppress_range: f64::from(kind.suppress_range),
                capacity: f64::from(kind.battery_capacity),
                drain_per_metre: f64::from(kind.drain_per_metre),
                drain_per_suppress: f64::from(kind.drain_per_suppress),
            });
        }
        let walls: Vec<Segment> = map
            .walls()
            .iter()
            .map(|w| Segment {
                a: (f64::from(w.a.x), f64::from(w.a.y)),
                b: (f64::from(w.b.x), f64::from(w.b.y)),
            })
            .collect();
        let arena = Map {
            width: f64::from(map.width),
            height: f64::from(map.height),
            obstacles: walls.clone(),
        };
        let g = config.grid;
        let mut radii: Vec<f32> = Vec::new();
        let mut kind_grid = Vec::new();
        if g.per_radius {
            for kind in map.kinds() {
                let i = match radii.iter().position(|&r| r == kind.radius) {
                    Some(i) => i,
                    None => {
                        radii.push(kind.radius);
                        radii.len() - 1
                    }
                };
                kind_grid.push(i);
            }
        } else {
            radii.push(map.kinds().iter().map(|k| k.radius).fold(0.0, f32::max));
            kind_grid = vec![0; map.kinds().len()];
        }
        let grids = radii
            .iter()
            .map(|&r| {
                OccupancyGrid::new(
                    arena.clone(),
                    GridSpec {
                        robot_radius: f64::from(r),
                        cell_size: g.cell_size,
                        margin: g.margin,
                        max_snap: g.max_snap,
                    },
                )
                .map(Arc::new)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let horizon = match config.horizon_ticks {
            Some(h) => h as f64,
            None => {
                let slowest = kinds
                    .iter()
                    .map(|k| k.speed)
                    .filter(|&s| s > 0.0)
                    .fold(f64::INFINITY, f64::min);
                if slowest.is_finite() {
                    (2.0 * (arena.width + arena.height) / (slowest * dt))
                        .ceil()
                        .max(1.0)
                } else {
                    1000.0
                }
            }
        };
        let n_fire = config.fire_types.len();
        let state = State {
            robots: BTreeMap::new(),
            threats: BTreeMap::new(),
            goals: BTreeMap::new(),
            fire_types: BTreeMap::new(),
            quality: QualityDegree::new(&config),
            growth: config
                .fire_types
                .iter()
                .map(|f| GrowthEstimate::new(f.growth, config.growth_prior_ticks))
                .collect(),
            occurrence: Occurrence::new(n_fire),
            next_goal: 0,
            goals_inserted: 0,
            goals_removed: 0,
            reappeared: 0,
            rejected: 0,
            unattributed_attempts: 0,
            epoch: 0,
            last_tick: None,
            last_plan_tick: None,
            last_built: None,
            plan_pending: false,
            tick_changed: false,
            assignment: BTreeMap::new(),
            window: None,
            last_reward: None,
        };
        Ok(Self {
            config,
            robots_in_run: map.robots,
            dt,
            horizon,
            walls,
            kinds,
            grids,
            kind_grid,
            fields: BTreeMap::new(),
            state,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &AnalyzerConfig {
        &self.config
    }

    /// The planning horizon `H`, ticks.
    pub fn horizon_ticks(&self) -> f64 {
        self.horizon
    }

    // -----------------------------------------------------------------------------------------
    // Reports

    /// Takes one robot report into the lists. Reports of one tick may come in any order; call
    /// [`end_of_tick`](Self::end_of_tick) once all of them are in.
    ///
    /// - HELLO: marks a known robot heard (a robot joins the RobotList with its first TICK
    ///   report, whose kind and position are real).
    /// - BYE: the robot leaves the RobotList for good.
    /// - TICK: updates the robot's status and resources, counts its newest suppression attempt
    ///   once (SUCCESS and FAILURE are evidence of quality; CROWDED_OUT and REFUSED are not),
    ///   inserts goals for fires seen for the first time, updates the seen fires, and records
    ///   evidence that a burning fire is out: the robot is within `sensor_range −
    ///   sensor_margin` of its centre, the sight line clears every wall by `sight_margin`, the
    ///   fire is not among its detections, and the detections were not truncated before it.
    ///
    /// A rejected report changes nothing and is counted.
    pub fn observe(&mut self, report: &RobotReport) -> Result<(), ReportError> {
        let checked = self.check_report(report);
        if let Err(e) = &checked {
            if !matches!(e, ReportError::Retired { .. }) {
                self.state.rejected += 1;
            }
            return checked;
        }
        let id = report.meta.sender;
        match report.kind {
            REPORT_HELLO => {
                if let Some(r) = self.state.robots.get_mut(&id) {
                    r.heard_this_tick = true;
                }
                Ok(())
            }
            REPORT_BYE => {
                if let Some(r) = self.state.robots.get_mut(&id) {
                    if r.state == RobotState::Active {
                        self.state.tick_changed = true;
                        self.state.plan_pending = true;
                    }
                    r.state = RobotState::Left;
                }
                self.state.assignment.remove(&id);
                Ok(())
            }
            _ => {
                self.observe_tick_report(report);
                Ok(())
            }
        }
    }

    fn check_report(&self, report: &RobotReport) -> Result<(), ReportError> {
        let robot = report.meta.sender;
        if robot >= self.robots_in_run {
            return Err(ReportError::UnknownRobot {
                robot,
                robots: self.robots_in_run,
            });
        }
        let field = |field: String, reason: String| ReportError::Field {
            robot,
            field,
            reason,
        };
        if !(REPORT_HELLO..=REPORT_BYE).contains(&report.kind) {
            return Err(field(
                "kind".into(),
                format!("unknown report kind {}", report.kind),
            ));
        }
        if let Some(r) = self.state.robots.get(&robot)
            && matches!(r.state, RobotState::Lost | RobotState::Left)
        {
            return Err(ReportError::Retired { robot });
        }
        if report.kind != REPORT_TICK {
            return Ok(());
        }
        if report.robot_kind as usize >= self.kinds.len() {
            return Err(field(
                "robot_kind".into(),
                format!(
                    "{} is not one of the {} kinds",
                    report.robot_kind,
                    self.kinds.len()
                ),
            ));
        }
        let finite = |name: &str, v: f32| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(field(name.into(), format!("{v} is not finite")))
            }
        };
        finite("position.x", report.position.x)?;
        finite("position.y", report.position.y)?;
        finite("battery", report.battery)?;
        if report.n_detections as usize > MAX_SEEN_FIRES {
            return Err(field(
                "n_detections".into(),
                format!("{} > {MAX_SEEN_FIRES}", report.n_detections),
            ));
        }
        for (i, d) in report.detections().iter().enumerate() {
            if d.fire_type as usize >= self.config.fire_types.len() {
                return Err(field(
                    format!("detections[{i}].fire_type"),
                    format!(
                        "{} is not one of the {} fire types",
                        d.fire_type,
                        self.config.fire_types.len()
                    ),
                ));
            }
            finite(&format!("detections[{i}].position.x"), d.position.x)?;
            finite(&format!("detections[{i}].position.y"), d.position.y)?;
            finite(&format!("detections[{i}].radius"), d.radius)?;
            if !(0.0..=1.0).contains(&d.intensity) {
                return Err(field(
                    format!("detections[{i}].intensity"),
                    format!("{} is not in [0, 1]", d.intensity),
                ));
            }
            if let Some(&known) = self.state.fire_types.get(&d.id)
                && known != d.fire_type
            {
                return Err(field(
                    format!("detections[{i}].fire_type"),
                    format!("fire {} was seen as type {known} before", d.id),
                ));
            }
        }
        if report.last_attempt > ATTEMPT_REFUSED {
            return Err(field(
                "last_attempt".into(),
                format!("unknown attempt code {}", report.last_attempt),
            ));
        }
        Ok(())
    }

    fn observe_tick_report(&mut self, report: &RobotReport) {
        let id = report.meta.sender;
        let n_fire = self.config.fire_types.len();
        let position = (f64::from(report.position.x), f64::from(report.position.y));
        let state = &mut self.state;
        // Sightings: insert new threats, refresh known ones.
        for d in report.detections() {
            let seen_position = (f64::from(d.position.x), f64::from(d.position.y));
            if let Some(threat) = state.threats.get_mut(&d.id) {
                threat.position = seen_position;
                threat.radius = f64::from(d.radius).max(0.0);
                threat.intensity = f64::from(d.intensity);
                threat.last_seen_tick = threat.last_seen_tick.max(report.tick);
                continue;
            }
            if state.fire_types.insert(d.id, d.fire_type).is_none() {
                state.occurrence.arrival(d.fire_type as usize);
            } else {
                // Declared out earlier, yet burning: that removal was wrong.
                state.reappeared += 1;
            }
            let goals = insert_goals(state, &self.config, d.id, d.fire_type);
            state.threats.insert(
                d.id,
                Threat {
                    fire: d.id,
                    fire_type: d.fire_type,
                    position: seen_position,
                    radius: f64::from(d.radius).max(0.0),
                    intensity: f64::from(d.intensity),
                    first_seen_tick: report.tick,
                    detected_ns: report.meta.sent_ns,
                    last_seen_tick: report.tick,
                    goals,
                    absent_tick: None,
                    successes: BTreeMap::new(),
                    last_observation: None,
                },
            );
            state.tick_changed = true;
            state.plan_pending = true;
        }

        let entry = state.robots.entry(id).or_insert_with(|| RobotEntry {
            id,
            kind: report.robot_kind,
            position,
            battery: 0.0,
            status: 0,
            assignment_epoch: 0,
            heartbeat: 0,
            cpu_time_us: 0,
            rss_kib: 0,
            last_tick: report.tick,
            last_heard: None,
            state: RobotState::Silent,
            successes: vec![0; n_fire],
            failures: vec![0; n_fire],
            last_attempt_tick: None,
            heard_this_tick: false,
            was_available: false,
        });
        if entry.state != RobotState::Active {
            entry.state = RobotState::Active;
            state.tick_changed = true;
            state.plan_pending = true;
        }
        entry.kind = report.robot_kind;
        entry.position = position;
        entry.battery = f64::from(report.battery);
        entry.status = report.status;
        entry.assignment_epoch = report.assignment_epoch;
        entry.heartbeat = report.heartbeat;
        entry.cpu_time_us = report.cpu_time_us;
        entry.rss_kib = report.rss_kib;
        entry.last_tick = entry.last_tick.max(report.tick);
        entry.heard_this_tick = true;

        // The newest suppression attempt, once (after the sightings, so that the fire it names
        // is known).
        let attempt = report.last_attempt;
        if matches!(
            attempt,
            ATTEMPT_SUCCESS | ATTEMPT_FAILURE | ATTEMPT_CROWDED_OUT | ATTEMPT_REFUSED
        ) && entry
            .last_attempt_tick
            .is_none_or(|t| report.last_attempt_tick > t)
        {
            entry.last_attempt_tick = Some(report.last_attempt_tick);
            if matches!(attempt, ATTEMPT_SUCCESS | ATTEMPT_FAILURE) {
                let success = attempt == ATTEMPT_SUCCESS;
                match state.fire_types.get(&report.last_attempt_fire) {
                    Some(&ft) => {
                        state
                            .quality
                            .record(entry.kind as usize, ft as usize, success);
                        let counts = if success {
                            &mut entry.successes
                        } else {
                            &mut entry.failures
                        };
                        if let Some(n) = counts.get_mut(ft as usize) {
                            *n += 1;
                        }
                        if success
                            && let Some(threat) = state.threats.get_mut(&report.last_attempt_fire)
                        {
                            *threat
                                .successes
                                .entry(report.last_attempt_tick)
                                .or_insert(0) += 1;
                        }
                    }
                    None => state.unattributed_attempts += 1,
                }
            }
        }

        // Evidence that fires are out.
        let Some(kind) = self.kinds.get(report.robot_kind as usize) else {
            return;
        };
        let detections = report.detections();
        let range = kind.sensor_range - self.config.sensor_margin;
        let truncated_beyond = (detections.len() >= MAX_SEEN_FIRES).then(|| {
            detections
                .iter()
                .map(|d| distance(position, (f64::from(d.position.x), f64::from(d.position.y))))
                .fold(0.0, f64::max)
        });
        let sight_margin = self.config.sight_margin;
        for threat in state.threats.values_mut() {
            if detections.iter().any(|d| d.id == threat.fire) {
                continue;
            }
            let d = distance(position, threat.position);
            let in_range = d <= range;
            let not_truncated = truncated_beyond.is_none_or(|far| d < far - 1e-3);
            let in_sight = self
                .walls
                .iter()
                .all(|w| segment_distance(position, threat.position, w.a, w.b) > sight_margin);
            if in_range && not_truncated && in_sight {
                threat.absent_tick = Some(
                    threat
                        .absent_tick
                        .map_or(report.tick, |t| t.max(report.tick)),
                );
            }
        }
    }

    /// The orchestrator says robot `id` died: it leaves the RobotList for good.
    pub fn robot_lost(&mut self, id: u32) {
        if let Some(r) = self.state.robots.get_mut(&id) {
            if r.state == RobotState::Active {
                self.state.tick_changed = true;
                self.state.plan_pending = true;
            }
            r.state = RobotState::Lost;
        }
        self.state.assignment.remove(&id);
    }

    /// Closes tick `tick` once all its reports are in: robots not heard for `missed_ticks`
    /// ticks leave the RobotList, fires with evidence of being out (newer than their last
    /// sighting) leave the GoalList, the growth rates learn from the fires seen in this and
    /// the previous tick, the reward window accumulates, and distance fields are built for new
    /// fires. Returns true if the GoalList or the RobotList (including which robots have
    /// battery left) changed during this tick.
    pub fn end_of_tick(&mut self, tick: u64) -> bool {
        let missed = self.config.missed_ticks;
        let reserve = self.config.battery_reserve;
        let state = &mut self.state;
        state.occurrence.observe_tick(tick);
        state.last_tick = Some(state.last_tick.map_or(tick, |t| t.max(tick)));
        for r in state.robots.values_mut() {
            if r.heard_this_tick {
                r.last_heard = Some(tick);
                r.heard_this_tick = false;
            }
            if r.state == RobotState::Active
                && r.last_heard
                    .is_none_or(|h| tick.saturating_sub(h) >= missed)
            {
                r.state = RobotState::Silent;
                state.assignment.remove(&r.id);
                state.tick_changed = true;
            }
            let capacity = self.kinds.get(r.kind as usize).map_or(0.0, |k| k.capacity);
            let available = r.state == RobotState::Active && r.battery > reserve * capacity;
            if available != r.was_available {
                r.was_available = available;
                state.tick_changed = true;
            }
        }

        let out: Vec<u32> = state
            .threats
            .values()
            .filter(|t| t.absent_tick.is_some_and(|a| a > t.last_seen_tick))
            .map(|t| t.fire)
            .collect();
        for fire in out {
            if let Some(threat) = state.threats.remove(&fire) {
                for g in &threat.goals {
                    state.goals.remove(g);
                    state.goals_removed += 1;
                }
                self.fields.remove(&fire);
                state.tick_changed = true;
            }
        }

        // Growth: transitions from the previous tick's sighting to this tick's.
        let step = self.config.suppression.step;
        let out_below = self.config.suppression.out_below;
        for threat in state.threats.values_mut() {
            threat
                .successes
                .retain(|&t, _| t + SUCCESS_MEMORY_TICKS >= tick);
            if threat.last_seen_tick != tick {
                continue;
            }
            if let Some((t0, i0)) = threat.last_observation
                && t0 + 1 == tick
            {
                let hits = threat.successes.get(&t0).copied().unwrap_or(0);
                let after = i0 - step * f64::from(hits);
                if after > out_below
                    && let Some(g) = state.growth.get_mut(threat.fire_type as usize)
                {
                    g.observe(after, threat.intensity);
                }
            }
            threat.last_observation = Some((tick, threat.intensity));
        }

        // Reward window: prevented damage against the unsuppressed extrapolation.
        if let Some(window) = state.window.as_mut().filter(|w| w.open) {
            for (fire, w) in &mut window.threats {
                let g = state
                    .growth
                    .get(w.fire_type as usize)
                    .map_or(0.0, GrowthEstimate::estimate);
                w.unsuppressed = logistic_step(w.unsuppressed, g);
                if w.unsuppressed <= out_below {
                    w.unsuppressed = 0.0;
                }
                let observed = state.threats.get(fire).map_or(0.0, |t| t.intensity);
                w.prevented += w.danger * (w.unsuppressed - observed);
            }
            // Threats first seen in the window start their twin now, at their intensity.
            for threat in state.threats.values() {
                window
                    .threats
                    .entry(threat.fire)
                    .or_insert_with(|| window_threat(&self.config, threat));
            }
        }

        let new: Vec<(u32, Point)> = state
            .threats
            .values()
            .filter(|t| !self.fields.contains_key(&t.fire))
            .map(|t| (t.fire, t.position))
            .collect();
        for (fire, at) in new {
            let fields = self
                .grids
                .iter()
                .map(|g| DistanceField::new(g.clone(), at).ok())
                .collect();
            self.fields.insert(fire, fields);
        }

        let changed = state.tick_changed;
        state.tick_changed = false;
        state.plan_pending |= changed;
        changed
    }

    /// True when a problem is due at `tick`: none was built yet, the lists changed since the
    /// last one, or `epoch_ticks` ticks have passed.
    pub fn should_plan(&self, tick: u64) -> bool {
        self.state.plan_pending
            || self
                .state
                .last_plan_tick
                .is_none_or(|t| tick >= t + self.config.epoch_ticks)
    }

    // -----------------------------------------------------------------------------------------
    // The problem

    /// The estimated quality `p̂` of robot `robot` on fire type `fire_type`: its type's
    /// Beta posterior mean, or with `per_robot_quality` its own counts shrunk toward it:
    /// `p̂_i = (s_r·p̂_type + S_i) / (s_r + S_i + F_i)`.
    pub fn robot_quality(&self, robot: u32, fire_type: u32) -> Option<f64> {
        let r = self.state.robots.get(&robot)?;
        let p_type = self
            .state
            .quality
            .estimate(r.kind as usize, fire_type as usize);
        if !self.config.per_robot_quality {
            return Some(p_type);
        }
        let s = r.successes.get(fire_type as usize).copied().unwrap_or(0);
        let f = r.failures.get(fire_type as usize).copied().unwrap_or(0);
        Some(beta_mean(p_type, self.config.robot_prior_strength, s, f))
    }

    /// Successes per tick a threat needs to be put out within the horizon:
    /// `r = (ĝ·m(I) + (I − I_out)⁺ / H) / step`, `m(I) = max_{I' ≤ I} I'(1 − I')`, i.e.
    /// `I(1 − I)` below ½ and ¼ above: on its way down from above ½ the fire passes ½, where it
    /// grows fastest, and a crew that only holds it at its current intensity would stall there
    /// (at the upper equilibrium of growth and knock-down).
    pub fn required_rate(&self, fire: u32) -> Option<f64> {
        let t = self.state.threats.get(&fire)?;
        let g = self.growth_rate(t.fire_type);
        let i = t.intensity;
        let s = self.config.suppression;
        let steepest = if i >= 0.5 { 0.25 } else { i * (1.0 - i) };
        let hold = (g * steepest).max(0.0);
        let finish = (i - s.out_below).max(0.0) / self.horizon;
        Some((hold + finish) / s.step)
    }

    /// The model's numbers for robot `robot` working fire `fire` (one of its goals), or why the
    /// pair is ineligible. The formulas are in the crate docs.
    pub fn assess(&self, robot: u32, fire: u32) -> Result<Assessment, Ineligible> {
        let r = self
            .state
            .robots
            .get(&robot)
            .filter(|r| r.state == RobotState::Active)
            .ok_or(Ineligible::UnknownRobot)?;
        let threat = self
            .state
            .threats
            .get(&fire)
            .ok_or(Ineligible::UnknownThreat)?;
        let kind = self
            .kinds
            .get(r.kind as usize)
            .ok_or(Ineligible::UnknownRobot)?;
        let reserve = self.config.battery_reserve * kind.capacity;
        if r.battery <= reserve {
            return Err(Ineligible::Depleted);
        }
        let field = self
            .kind_grid
            .get(r.kind as usize)
            .and_then(|&g| self.fields.get(&fire)?.get(g)?.as_ref())
            .ok_or(Ineligible::Unreachable)?;
        let path_m = field
            .distance_from(r.position)
            .map_err(|_| Ineligible::Unreachable)?;
        let drive_m = (path_m - threat.radius - kind.suppress_range).max(0.0);
        let travel_ticks = if drive_m <= 0.0 {
            0.0
        } else if kind.speed > 0.0 {
            drive_m / (kind.speed * self.dt)
        } else {
            return Err(Ineligible::BeyondHorizon);
        };
        if travel_ticks >= self.horizon {
            return Err(Ineligible::BeyondHorizon);
        }
        let trip = kind.drain_per_metre * drive_m;
        let spare = r.battery - reserve - (1.0 + self.config.trip_margin) * trip;
        if spare <= 0.0 {
            return Err(Ineligible::Battery);
        }
        let battery_ticks = if kind.drain_per_suppress > 0.0 {
            spare / kind.drain_per_suppress
        } else {
            f64::INFINITY
        };
        let work_ticks = (self.horizon - travel_ticks).min(battery_ticks);
        if work_ticks < 1.0 {
            return Err(Ineligible::Battery);
        }
        let performance = (work_ticks / self.horizon).clamp(0.0, 1.0);
        let quality = self.robot_quality(robot, threat.fire_type).unwrap_or(0.0);
        if quality <= 0.0 {
            return Err(Ineligible::NoChance);
        }
        let shares = f64::from(threat.goals.len().max(1) as u32);
        let required_rate = self.required_rate(fire).unwrap_or(0.0) / shares;
        let effect = match self.config.effect_model {
            EffectModel::RateShare => quality * performance / required_rate.max(1.0),
            EffectModel::Probability => quality * performance,
        }
        .clamp(0.0, 1.0);
        let cost = trip + kind.drain_per_suppress * work_ticks;
        Ok(Assessment {
            path_m,
            drive_m,
            travel_ticks,
            work_ticks,
            performance,
            quality,
            required_rate,
            effect,
            cost,
        })
    }

    /// The value `w_j` of one goal of fire `fire` (see the crate docs).
    pub fn goal_weight(&self, fire: u32) -> Option<f64> {
        let t = self.state.threats.get(&fire)?;
        let danger = self.config.fire_types.get(t.fire_type as usize)?.danger;
        let shares = t.goals.len().max(1) as f64;
        let value = match self.config.goal_value {
            GoalValue::Damage => {
                danger * mean_logistic(t.intensity, self.growth_rate(t.fire_type), self.horizon)
            }
            GoalValue::Paper => self.state.occurrence.probability(t.fire_type as usize) * danger,
        };
        Some(value / shares)
    }

    /// Builds the problem of the next epoch (epochs count from 1) from the lists as of `tick`,
    /// and closes the reward window of the assignment in force: its prevented damage goes into
    /// `header.reward` (0 if no assignment was received since the last problem).
    ///
    /// Goals are ordered by id; if there are more than `MAX_GOALS`, the ones with the largest
    /// `w_j` are kept. Candidates are the eligible pairs only, by robot id then goal index;
    /// a robot with more than `MAX_CANDIDATES_PER_ROBOT` eligible goals keeps those with the
    /// largest `e_ij`. The header's stamp is set to this schema and the Analyzer as sender;
    /// the publishing port restamps it.
    pub fn build_problem(&mut self, tick: u64) -> (ProblemHeader, Vec<Candidate>) {
        let reward = self.close_window(tick);
        self.state.epoch += 1;
        self.state.last_plan_tick = Some(tick);
        self.state.last_built = Some((self.state.epoch, tick));
        self.state.plan_pending = false;

        let mut goals: Vec<(Goal, f64)> = self
            .state
            .goals
            .values()
            .filter_map(|g| Some((*g, self.goal_weight(g.fire)?)))
            .collect();
        if goals.len() > MAX_GOALS {
            goals.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.id.cmp(&b.0.id)));
            goals.truncate(MAX_GOALS);
            goals.sort_by_key(|g| g.0.id);
        }
        let mut header = ProblemHeader {
            epoch: self.state.epoch,
            tick,
            reward: reward.as_ref().map_or(0.0, |r| r.prevented_damage),
            budget: self.config.budget.unwrap_or(0.0),
            has_budget: u32::from(self.config.budget.is_some()),
            objective: match self.config.objective {
                Objective::Saturating => OBJECTIVE_SATURATING,
                Objective::Additive => OBJECTIVE_ADDITIVE,
            },
            n_goals: goals.len() as u32,
            ..ProblemHeader::default()
        };
        header.meta.schema = SCHEMA_VERSION;
        header.meta.sender = SENDER_ANALYZER;
        for (slot, (goal, weight)) in header.goals.iter_mut().zip(&goals) {
            let Some(threat) = self.state.threats.get(&goal.fire) else {
                continue;
            };
            *slot = GoalSpec {
                goal: goal.id,
                fire: goal.fire,
                weight: *weight,
                capacity: goal.capacity,
                fire_type: threat.fire_type,
                position: bus::Point::new(threat.position.0, threat.position.1),
                detected_ns: threat.detected_ns,
            };
        }

        let active: Vec<u32> = self
            .state
            .robots
            .values()
            .filter(|r| r.state == RobotState::Active)
            .map(|r| r.id)
            .collect();
        header.n_robots = active.len() as u32;
        // One assessment per (robot, threat), shared by the threat's goals.
        let mut candidates = Vec::new();
        let mut row: Vec<Candidate> = Vec::new();
        let mut assessed: BTreeMap<u32, Option<Assessment>> = BTreeMap::new();
        for &robot in &active {
            row.clear();
            assessed.clear();
            for (j, (goal, _)) in goals.iter().enumerate() {
                let a = *assessed
                    .entry(goal.fire)
                    .or_insert_with(|| self.assess(robot, goal.fire).ok());
                let Some(a) = a else { continue };
                let effect = (a.effect as f32).clamp(0.0, 1.0);
                let cost = a.cost as f32;
                if effect > 0.0 && cost.is_finite() {
                    row.push(Candidate {
                        robot,
                        goal: j as u32,
                        effect,
                        cost: cost.max(0.0),
                    });
                }
            }
            let cap = bus::topics::MAX_CANDIDATES_PER_ROBOT.min(MAX_GOALS);
            if row.len() > cap {
                row.sort_by(|a, b| b.effect.total_cmp(&a.effect).then(a.goal.cmp(&b.goal)));
                row.truncate(cap);
                row.sort_by_key(|c| c.goal);
            }
            candidates.extend_from_slice(&row);
        }
        (header, candidates)
    }

    fn close_window(&mut self, tick: u64) -> Option<EpochReward> {
        let window = self.state.window.as_mut().filter(|w| w.open)?;
        window.open = false;
        let mut per_goal = Vec::new();
        let mut total = 0.0;
        for w in window.threats.values() {
            total += w.prevented;
            let share = w.prevented / w.goals.len().max(1) as f64;
            per_goal.extend(w.goals.iter().map(|&goal| GoalReward {
                goal,
                prevented_damage: share,
            }));
        }
        let reward = EpochReward {
            epoch: window.epoch,
            from_tick: window.opened_tick,
            to_tick: tick,
            prevented_damage: total,
            per_goal,
        };
        self.state.last_reward = Some(reward.clone());
        Some(reward)
    }

    /// The reward of the last closed window: the prevented damage attributed to the
    /// assignment that was in force until the last [`build_problem`](Self::build_problem).
    ///
    /// Estimator: over the ticks `t` of the window and every goal's threat,
    /// `Σ_t q_k · (Ĩ_k(t) − I_k(t))`, where `Ĩ_k` starts at the threat's intensity when the
    /// window opened (or when it was first seen, if later) and grows by the learned logistic
    /// rate `ĝ` without suppression, and `I_k(t)` is the latest observed intensity (0 once the
    /// fire is out). This is the world's own damage accounting (`Σ danger × intensity` against
    /// an unsuppressed twin) restricted to the window, with the mean growth for the twin.
    pub fn epoch_reward(&self) -> Option<&EpochReward> {
        self.state.last_reward.as_ref()
    }

    /// Takes the planner's assignment as the one in force and opens its reward window at the
    /// last closed tick (closing a window still open: its reward is then only in
    /// [`epoch_reward`](Self::epoch_reward), not in a problem header). Orders are indexed by robot id; `goal` indexes `header.goals`.
    /// An assignment for an epoch never published, or older than the current one, is refused
    /// and changes nothing; the same epoch again is accepted and keeps its window.
    pub fn on_assignment(
        &mut self,
        header: &AssignmentHeader,
        orders: &[RobotOrder],
    ) -> Result<(), AssignmentError> {
        if header.epoch == 0 || header.epoch > self.state.epoch {
            return Err(AssignmentError::UnknownEpoch {
                epoch: header.epoch,
                published: self.state.epoch,
            });
        }
        let current = self.state.window.as_ref().map_or(0, |w| w.epoch);
        if header.epoch < current {
            return Err(AssignmentError::Stale {
                epoch: header.epoch,
                current,
            });
        }
        let goals = header.goals();
        let mut assignment = BTreeMap::new();
        for (robot, order) in orders.iter().enumerate() {
            if order.goal == NONE {
                continue;
            }
            let spec = goals
                .get(order.goal as usize)
                .ok_or(AssignmentError::GoalOutOfRange {
                    robot: robot as u32,
                    goal: order.goal,
                    goals: header.n_goals,
                })?;
            assignment.insert(robot as u32, spec.goal);
        }
        self.state.assignment = assignment;
        if header.epoch == current {
            return Ok(());
        }
        let opened_tick = self.state.last_tick.unwrap_or(0);
        // A newer assignment ends the older one's window even before the next problem.
        self.close_window(opened_tick);
        let threats = self
            .state
            .threats
            .values()
            .map(|t| (t.fire, window_threat(&self.config, t)))
            .collect();
        self.state.window = Some(Window {
            epoch: header.epoch,
            opened_tick,
            open: true,
            threats,
        });
        Ok(())
    }

    // -----------------------------------------------------------------------------------------
    // Views

    /// The Analyzer's answer for tick `tick`. `published_epoch` is the epoch built at this
    /// tick (0 if none); `rejected` counts the reports this library refused (add the port's
    /// own counts); `dropped` is left 0 for the port's gap count.
    pub fn status(&self, tick: u64) -> AnalyzerStatus {
        let (n_kinds, n_fire) = self.state.quality.dimensions();
        let mut quality = [[0.0f32; MAX_FIRE_TYPES]; MAX_ROBOT_TYPES];
        for (t, row) in quality.iter_mut().enumerate().take(n_kinds) {
            for (k, q) in row.iter_mut().enumerate().take(n_fire) {
                *q = (self.state.quality.estimate(t, k) as f32).clamp(0.0, 1.0);
            }
        }
        let mut status = AnalyzerStatus {
            meta: bus::Meta::default(),
            tick,
            published_epoch: self
                .state
                .last_built
                .filter(|&(_, t)| t == tick)
                .map_or(0, |(e, _)| e),
            goals_inserted: self.state.goals_inserted,
            goals_removed: self.state.goals_removed,
            rejected: self.state.rejected,
            dropped: 0,
            goals: self.state.goals.len() as u32,
            robots: self.active_robots() as u32,
            n_kinds: n_kinds as u32,
            n_fire_types: n_fire as u32,
            quality,
        };
        status.meta.schema = SCHEMA_VERSION;
        status.meta.sender = SENDER_ANALYZER;
        status
    }

    /// Robots in the RobotList (active).
    pub fn active_robots(&self) -> usize {
        self.state
            .robots
            .values()
            .filter(|r| r.state == RobotState::Active)
            .count()
    }

    /// Every robot ever heard, by id, with its state.
    pub fn robots(&self) -> impl Iterator<Item = &RobotEntry> {
        self.state.robots.values()
    }

    /// Robot `id`.
    pub fn robot(&self, id: u32) -> Option<&RobotEntry> {
        self.state.robots.get(&id)
    }

    /// The threats of the GoalList, by fire id.
    pub fn threats(&self) -> impl Iterator<Item = &Threat> {
        self.state.threats.values()
    }

    /// Threat of fire `fire`.
    pub fn threat(&self, fire: u32) -> Option<&Threat> {
        self.state.threats.get(&fire)
    }

    /// The GoalList, by goal id.
    pub fn goals(&self) -> impl Iterator<Item = &Goal> {
        self.state.goals.values()
    }

    /// QualityDegree.
    pub fn quality(&self) -> &QualityDegree {
        &self.state.quality
    }

    /// Learned growth rate `ĝ` of fire type `fire_type` (0 for unknown types).
    pub fn growth_rate(&self, fire_type: u32) -> f64 {
        self.state
            .growth
            .get(fire_type as usize)
            .map_or(0.0, GrowthEstimate::estimate)
    }

    /// The growth estimator of fire type `fire_type`.
    pub fn growth(&self, fire_type: u32) -> Option<&GrowthEstimate> {
        self.state.growth.get(fire_type as usize)
    }

    /// Occurrence frequencies.
    pub fn occurrence(&self) -> &Occurrence {
        &self.state.occurrence
    }

    /// Goals inserted and removed so far, fires seen again after being declared out, reports
    /// refused, and attempts on fires never seen.
    pub fn counters(&self) -> Counters {
        Counters {
            goals_inserted: self.state.goals_inserted,
            goals_removed: self.state.goals_removed,
            reappeared: self.state.reappeared,
            rejected_reports: self.state.rejected,
            unattributed_attempts: self.state.unattributed_attempts,
        }
    }

    /// The assignment in force: its epoch and robot → goal id.
    pub fn assignment(&self) -> Option<(u64, &BTreeMap<u32, u32>)> {
        self.state
            .window
            .as_ref()
            .map(|w| (w.epoch, &self.state.assignment))
    }

    /// Epoch of the last problem built (0 before the first).
    pub fn epoch(&self) -> u64 {
        self.state.epoch
    }

    // -----------------------------------------------------------------------------------------
    // Persistence

    /// The lists and the learning, as postcard bytes (exact for every float). Distance fields
    /// are not stored: [`restore`](Self::restore) rebuilds them.
    pub fn snapshot(&self) -> Result<Vec<u8>, AnalyzerError> {
        let snapshot = Snapshot {
            version: SNAPSHOT_VERSION,
            robot_types: self.config.robot_types.len(),
            fire_types: self.config.fire_types.len(),
            goals_per_threat: self.config.goals_per_threat,
            state: self.state.clone(),
        };
        postcard::to_allocvec(&snapshot).map_err(|e| AnalyzerError::Snapshot(e.to_string()))
    }

    /// An Analyzer that resumes from `bytes` (made by [`snapshot`](Self::snapshot) under a
    /// configuration with the same robot types, fire types and goals per threat).
    pub fn restore(
        config: AnalyzerConfig,
        map: &WorldMap,
        bytes: &[u8],
    ) -> Result<Self, AnalyzerError> {
        let snapshot: Snapshot =
            postcard::from_bytes(bytes).map_err(|e| AnalyzerError::Snapshot(e.to_string()))?;
        if snapshot.version != SNAPSHOT_VERSION {
            return Err(AnalyzerError::Snapshot(format!(
                "version {}, this build reads {SNAPSHOT_VERSION}",
                snapshot.version
            )));
        }
        let fits = snapshot.robot_types == config.robot_types.len()
            && snapshot.fire_types == config.fire_types.len()
            && snapshot.goals_per_threat == config.goals_per_threat
            && snapshot.state.quality.dimensions()
                == (config.robot_types.len(), config.fire_types.len())
            && snapshot.state.growth.len() == config.fire_types.len();
        if !fits {
            return Err(AnalyzerError::Snapshot(format!(
                "made for {} robot types, {} fire types and {} goals per threat; the \
                 configuration has {}, {} and {}",
                snapshot.robot_types,
                snapshot.fire_types,
                snapshot.goals_per_threat,
                config.robot_types.len(),
                config.fire_types.len(),
                config.goals_per_threat
            )));
        }
        let mut analyzer = Self::new(config, map)?;
        analyzer.state = snapshot.state;
        let at: Vec<(u32, Point)> = analyzer
            .state
            .threats
            .values()
            .map(|t| (t.fire, t.position))
            .collect();
        for (fire, position) in at {
            let fields = analyzer
                .grids
                .iter()
                .map(|g| DistanceField::new(g.clone(), position).ok())
                .collect();
            analyzer.fields.insert(fire, fields);
        }
        Ok(analyzer)
    }
}

/// Running counts of the Analyzer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Counters {
    /// Goals inserted into the GoalList.
    pub goals_inserted: u64,
    /// Goals removed from it.
    pub goals_removed: u64,
    /// Fires seen again after they were declared out.
    pub reappeared: u64,
    /// Reports refused.
    pub rejected_reports: u64,
    /// SUCCESS/FAILURE attempts on fires never seen.
    pub unattributed_attempts: u64,
}

/// Inserts the goals of a new threat: `G' = min(G, crews)` goals sharing its crews (the first
/// ones get the remainder), all unlimited without crews.
fn insert_goals(state: &mut State, config: &AnalyzerConfig, fire: u32, fire_type: u32) -> Vec<u32> {
    let crews = config
        .fire_types
        .get(fire_type as usize)
        .and_then(|f| f.crews);
    let shares = match crews {
        Some(c) => config.goals_per_threat.min(c).max(1),
        None => config.goals_per_threat.max(1),
    };
    (0..shares)
        .map(|s| {
            let capacity = crews.map_or(UNLIMITED, |c| c / shares + u32::from(s < c % shares));
            let id = state.next_goal;
            state.next_goal = state.next_goal.wrapping_add(1);
            state.goals.insert(
                id,
                Goal {
                    id,
                    fire,
                    capacity,
                    shares,
                },
            );
            state.goals_inserted += 1;
            id
        })
        .collect()
}

/// A threat's entry in a reward window that opens now: its twin starts at its intensity.
fn window_threat(config: &AnalyzerConfig, threat: &Threat) -> WindowThreat {
    WindowThreat {
        danger: config
            .fire_types
            .get(threat.fire_type as usize)
            .map_or(0.0, |f| f.danger),
        fire_type: threat.fire_type,
        goals: threat.goals.clone(),
        unsuppressed: threat.intensity,
        prevented: 0.0,
    }
}

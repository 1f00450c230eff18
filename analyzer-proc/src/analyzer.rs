//! The Analyzer: it composes the paper's lists and estimators, takes the robots' reports into
//! them, closes each tick, and hands the planning problem out (module `problem`) and its state
//! over a restart (module `snapshot`).

mod problem;
mod snapshot;

use std::collections::BTreeMap;

use bus::{
    AnalyzerStatus, AssignmentHeader, AttemptOutcome, MAX_FIRE_TYPES, MAX_ROBOT_TYPES,
    MAX_SEEN_FIRES, ReportKind, RobotOrder, RobotReport, SCHEMA_VERSION, SENDER_ANALYZER, WorldMap,
};
use nav::{NavError, Point};

pub use problem::{Assessment, Ineligible};

use crate::arena::Arena;
use crate::config::{AnalyzerConfig, ConfigError};
use crate::estimate::{GrowthEstimate, GrowthRates, Occurrence, QualityDegree};
use crate::goals::{Goal, GoalList, Sighting, Threat};
use crate::model;
use crate::resources::{Battery, ResourceList};
use crate::reward::{AssignmentError, EpochReward, RewardWindow};
use crate::robots::{RobotEntry, RobotList};
use problem::Cadence;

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

/// The Analyzer of the paper's figure 1: from robot reports it keeps the GoalList, RobotList,
/// ResourceList and QualityDegree, learns growth rates and occurrence frequencies, and builds
/// the planning problem of each epoch. See the crate docs for the model.
#[derive(Debug, Clone)]
pub struct Analyzer {
    config: AnalyzerConfig,
    /// From the map: kinds, walls, grids, distance fields (rebuilt, not saved).
    arena: Arena,
    robots: RobotList,
    goals: GoalList,
    quality: QualityDegree,
    growth: GrowthRates,
    occurrence: Occurrence,
    /// When the next problem is due, and the epochs built.
    cadence: Cadence,
    /// The assignment in force and its reward window.
    reward: RewardWindow,
    /// Reports refused.
    rejected: u64,
    /// Attempts that named a fire never seen (no fire type to learn about).
    unattributed_attempts: u64,
}

impl Analyzer {
    /// An Analyzer with empty lists and the priors, for the run described by `map`.
    ///
    /// The map must have as many kinds and fire types as the configuration has robot and fire
    /// types; its walls and arena build the occupancy grid for the largest robot radius (or one
    /// per radius with `grid.per_radius`), with the robots' own grid settings by default.
    pub fn new(config: AnalyzerConfig, map: &WorldMap) -> Result<Self, AnalyzerError> {
        config.validate()?;
        let arena = Arena::new(&config, map)?;
        Ok(Self {
            arena,
            robots: RobotList::new(),
            goals: GoalList::new(),
            quality: QualityDegree::new(&config),
            growth: GrowthRates::new(&config),
            occurrence: Occurrence::new(config.fire_types.len()),
            cadence: Cadence::default(),
            reward: RewardWindow::default(),
            rejected: 0,
            unattributed_attempts: 0,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &AnalyzerConfig {
        &self.config
    }

    /// The planning horizon `H`, ticks.
    pub fn horizon_ticks(&self) -> f64 {
        self.arena.horizon
    }

    // -----------------------------------------------------------------------------------------
    // Reports

    /// Takes one robot report into the lists. Reports of one tick may come in any order; call
    /// [`end_of_tick`](Self::end_of_tick) once all of them are in.
    ///
    /// - HELLO: marks a known robot heard (a robot joins the RobotList with its first TICK
    ///   report, whose kind and position are real).
    /// - BYE: the robot leaves the RobotList for good.
    /// - TICK: inserts goals for fires seen for the first time and updates the seen fires,
    ///   updates the robot's status and resources, counts its newest suppression attempt once
    ///   (SUCCESS and FAILURE are evidence of quality; CROWDED_OUT and REFUSED are not), and
    ///   records evidence that a burning fire is out: the robot is within `sensor_range −
    ///   sensor_margin` of its centre, the sight line clears every wall by `sight_margin`, the
    ///   fire is not among its detections, and the detections were not truncated before it.
    ///
    /// A rejected report changes nothing and is counted.
    pub fn observe(&mut self, report: &RobotReport) -> Result<(), ReportError> {
        if let Err(e) = self.check_report(report) {
            if !matches!(e, ReportError::Retired { .. }) {
                self.rejected += 1;
            }
            return Err(e);
        }
        let id = report.meta.sender;
        match report.kind {
            ReportKind::HELLO => self.robots.heard(id),
            ReportKind::BYE => {
                if self.robots.leave(id) {
                    self.cadence.changed();
                }
                self.reward.release(id);
            }
            ReportKind::TICK => {
                self.insert_sighted_fires(report);
                // RobotList and ResourceList: the robot's status and resources.
                if self.robots.update(report, self.config.fire_types.len()) {
                    self.cadence.changed();
                }
                self.learn_quality(report);
                self.record_absences(report);
            }
            // `check_report` rejected (and counted) these.
            ReportKind::READY | ReportKind(_) => {}
        }
        Ok(())
    }

    fn check_report(&self, report: &RobotReport) -> Result<(), ReportError> {
        let robot = report.meta.sender;
        if robot >= self.arena.robots {
            return Err(ReportError::UnknownRobot {
                robot,
                robots: self.arena.robots,
            });
        }
        let field = |field: String, reason: String| ReportError::Field {
            robot,
            field,
            reason,
        };
        match report.kind {
            ReportKind::HELLO | ReportKind::TICK | ReportKind::BYE => {}
            // READY is for the orchestrator only (the process does not pass it on): here it is
            // as unknown as any other value.
            ReportKind::READY | ReportKind(_) => {
                return Err(field(
                    "kind".into(),
                    format!("unknown report kind {}", report.kind.0),
                ));
            }
        }
        if self.robots.is_retired(robot) {
            return Err(ReportError::Retired { robot });
        }
        if report.kind != ReportKind::TICK {
            return Ok(());
        }
        if report.robot_kind as usize >= self.arena.kinds() {
            return Err(field(
                "robot_kind".into(),
                format!(
                    "{} is not one of the {} kinds",
                    report.robot_kind,
                    self.arena.kinds()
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
            if let Some(known) = self.goals.fire_type(d.id)
                && known != d.fire_type
            {
                return Err(field(
                    format!("detections[{i}].fire_type"),
                    format!("fire {} was seen as type {known} before", d.id),
                ));
            }
        }
        if !report.last_attempt.is_known() {
            return Err(field(
                "last_attempt".into(),
                format!("unknown attempt code {}", report.last_attempt.0),
            ));
        }
        Ok(())
    }

    /// GoalList: a goal for every fire detected for the first time (counted as an arrival of
    /// its type), fresh figures for the known ones.
    fn insert_sighted_fires(&mut self, report: &RobotReport) {
        for seen in report.detections() {
            let sighting = self
                .goals
                .sighted(seen, report.tick, report.meta.sent_ns, &self.config);
            if sighting == Sighting::New {
                self.occurrence.arrival(seen.fire_type as usize);
            }
            if sighting != Sighting::Known {
                self.cadence.changed();
            }
        }
    }

    /// QualityDegree: the robot's newest SUCCESS or FAILURE, once, on the type of the fire it
    /// names (after the sightings, so that the fire is known).
    fn learn_quality(&mut self, report: &RobotReport) {
        let robot = report.meta.sender;
        let success = match report.last_attempt {
            AttemptOutcome::SUCCESS => Some(true),
            AttemptOutcome::FAILURE => Some(false),
            // An attempt, counted once, but it says nothing of the robot's quality.
            AttemptOutcome::CROWDED_OUT | AttemptOutcome::REFUSED => None,
            AttemptOutcome::NONE => return,
            // `check_report` rejected any other outcome.
            AttemptOutcome(_) => return,
        };
        if !self.robots.new_attempt(robot, report.last_attempt_tick) {
            return;
        }
        let Some(success) = success else { return };
        let Some(fire_type) = self.goals.fire_type(report.last_attempt_fire) else {
            self.unattributed_attempts += 1;
            return;
        };
        self.quality
            .record(report.robot_kind as usize, fire_type as usize, success);
        self.robots.record_outcome(robot, fire_type, success);
        if success {
            self.goals
                .record_success(report.last_attempt_fire, report.last_attempt_tick);
        }
    }

    /// GoalList: evidence that the threats the robot had a clear view of, and did not see, are
    /// out.
    fn record_absences(&mut self, report: &RobotReport) {
        let Some(kind) = self.arena.kind(report.robot_kind) else {
            return;
        };
        let position = Point::new(f64::from(report.position.x), f64::from(report.position.y));
        let detections = report.detections();
        let range = kind.sensor_range - self.config.sensor_margin;
        let truncated_beyond = model::truncated_beyond(
            position,
            detections
                .iter()
                .map(|d| Point::new(f64::from(d.position.x), f64::from(d.position.y))),
        );
        let (arena, margin) = (&self.arena, self.config.sight_margin);
        self.goals.not_seen(report.tick, detections, |threat| {
            model::looked_for(
                position,
                threat.position,
                range,
                truncated_beyond,
                arena.walls(),
                margin,
            )
        });
    }

    /// The orchestrator says robot `id` died: it leaves the RobotList for good.
    pub fn robot_lost(&mut self, id: u32) {
        if self.robots.lose(id) {
            self.cadence.changed();
        }
        self.reward.release(id);
    }

    /// Closes tick `tick` once all its reports are in: robots not heard for `missed_ticks`
    /// ticks leave the RobotList, fires with evidence of being out (newer than their last
    /// sighting) leave the GoalList, the growth rates learn from the fires seen in this and
    /// the previous tick, the reward window accumulates, and distance fields are built for new
    /// fires. Returns true if the GoalList or the RobotList (including which robots have
    /// battery left) changed during this tick.
    pub fn end_of_tick(&mut self, tick: u64) -> bool {
        self.occurrence.observe_tick(tick);

        // RobotList: who was heard, who fell silent, whose battery keeps it available.
        let battery = Battery::new(&self.arena, &self.config);
        let closed = self
            .robots
            .close_tick(tick, self.config.missed_ticks, |r| battery.available(r));
        for &robot in &closed.silenced {
            self.reward.release(robot);
        }
        if closed.changed {
            self.cadence.changed();
        }

        // GoalList: the threats seen out leave it with their goals.
        let out = self.goals.remove_out();
        for &fire in &out {
            self.arena.remove_fire(fire);
        }
        if !out.is_empty() {
            self.cadence.changed();
        }

        // Growth rates: from the transitions of the threats seen in this tick and the last.
        let growth = &mut self.growth;
        self.goals
            .growth_transitions(tick, self.config.suppression, |fire_type, after, next| {
                growth.observe(fire_type, after, next)
            });

        // Reward window: prevented damage against the unsuppressed twins.
        self.reward
            .accumulate(&self.goals, |t| self.growth.rate(t), &self.config);

        // Distance fields for the new threats (fires do not move).
        for threat in self.goals.threats() {
            self.arena.add_fire(threat.fire, threat.position);
        }

        self.cadence.close_tick(tick)
    }

    /// Takes the planner's assignment as the one in force and opens its reward window at the
    /// last closed tick (closing a window still open: its reward is then only in
    /// [`epoch_reward`](Self::epoch_reward), not in a problem header). Orders are indexed by
    /// robot id; `goal` indexes `header.goals`. An assignment for an epoch never published,
    /// or older than the current one, is refused and changes nothing; the same epoch again is
    /// accepted and keeps its window.
    pub fn on_assignment(
        &mut self,
        header: &AssignmentHeader,
        orders: &[RobotOrder],
    ) -> Result<(), AssignmentError> {
        self.reward.take(
            header,
            orders,
            self.cadence.epoch(),
            self.cadence.last_tick().unwrap_or(0),
            &self.goals,
            &self.config,
        )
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
        self.reward.last_reward()
    }

    // -----------------------------------------------------------------------------------------
    // Views

    /// The Analyzer's answer for tick `tick`. `published_epoch` is the epoch built at this
    /// tick (0 if none); `rejected` counts the reports this library refused (add the port's
    /// own counts); `dropped` is left 0 for the port's gap count.
    pub fn status(&self, tick: u64) -> AnalyzerStatus {
        let (n_kinds, n_fire) = self.quality.dimensions();
        let mut quality = [[0.0f32; MAX_FIRE_TYPES]; MAX_ROBOT_TYPES];
        for (t, row) in quality.iter_mut().enumerate().take(n_kinds) {
            for (k, q) in row.iter_mut().enumerate().take(n_fire) {
                *q = (self.quality.estimate(t, k) as f32).clamp(0.0, 1.0);
            }
        }
        let mut status = AnalyzerStatus {
            meta: bus::Meta::default(),
            tick,
            published_epoch: self.cadence.published_at(tick),
            goals_inserted: self.goals.inserted(),
            goals_removed: self.goals.removed(),
            rejected: self.rejected,
            dropped: 0,
            goals: self.goals.len() as u32,
            robots: self.active_robots() as u32,
            n_kinds: n_kinds as u32,
            n_fire_types: n_fire as u32,
            quality,
        };
        status.meta.schema = SCHEMA_VERSION;
        status.meta.sender = SENDER_ANALYZER;
        status
    }

    /// The RobotList.
    pub fn robot_list(&self) -> &RobotList {
        &self.robots
    }

    /// The GoalList.
    pub fn goal_list(&self) -> &GoalList {
        &self.goals
    }

    /// The ResourceList.
    pub fn resources(&self) -> ResourceList<'_> {
        ResourceList::new(&self.robots, Battery::new(&self.arena, &self.config))
    }

    /// Robots in the RobotList (active).
    pub fn active_robots(&self) -> usize {
        self.robots.active().count()
    }

    /// Every robot ever heard, by id, with its state.
    pub fn robots(&self) -> impl Iterator<Item = &RobotEntry> {
        self.robots.iter()
    }

    /// Robot `id`.
    pub fn robot(&self, id: u32) -> Option<&RobotEntry> {
        self.robots.get(id)
    }

    /// The threats of the GoalList, by fire id.
    pub fn threats(&self) -> impl Iterator<Item = &Threat> {
        self.goals.threats()
    }

    /// Threat of fire `fire`.
    pub fn threat(&self, fire: u32) -> Option<&Threat> {
        self.goals.threat(fire)
    }

    /// The GoalList's goals, by goal id.
    pub fn goals(&self) -> impl Iterator<Item = &Goal> {
        self.goals.goals()
    }

    /// QualityDegree.
    pub fn quality(&self) -> &QualityDegree {
        &self.quality
    }

    /// Learned growth rate `ĝ` of fire type `fire_type` (0 for unknown types).
    pub fn growth_rate(&self, fire_type: u32) -> f64 {
        self.growth.rate(fire_type)
    }

    /// The growth estimator of fire type `fire_type`.
    pub fn growth(&self, fire_type: u32) -> Option<&GrowthEstimate> {
        self.growth.get(fire_type)
    }

    /// Occurrence frequencies.
    pub fn occurrence(&self) -> &Occurrence {
        &self.occurrence
    }

    /// Goals inserted and removed so far, fires seen again after being declared out, reports
    /// refused, and attempts on fires never seen.
    pub fn counters(&self) -> Counters {
        Counters {
            goals_inserted: self.goals.inserted(),
            goals_removed: self.goals.removed(),
            reappeared: self.goals.reappeared(),
            rejected_reports: self.rejected,
            unattributed_attempts: self.unattributed_attempts,
        }
    }

    /// The assignment in force: its epoch and robot → goal id.
    pub fn assignment(&self) -> Option<(u64, &BTreeMap<u32, u32>)> {
        self.reward.assignment()
    }

    /// Epoch of the last problem built (0 before the first).
    pub fn epoch(&self) -> u64 {
        self.cadence.epoch()
    }
}

#[cfg(test)]
mod tests;

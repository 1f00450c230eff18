//! The RobotList: every robot the Analyzer has heard of, and which of them are in the list
//! (active) and so can be given goals.
//!
//! A robot enters with its first TICK report (whose kind and position are real; a HELLO only
//! marks a known robot heard). It leaves for good on a BYE or when the orchestrator declares
//! it lost, and for a while when it goes `missed_ticks` ticks unheard: it comes back when
//! heard again. The entry also carries the robot's resources (battery, CPU time, RSS), which
//! the same report brings; [`ResourceList`](crate::ResourceList) reads them against the
//! robot's kind.

use std::collections::BTreeMap;

use bus::{ControllerStatus, RobotReport};
use nav::Point;
use serde::{Deserialize, Serialize};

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

impl RobotState {
    /// Lost or left: out for good.
    pub fn is_retired(self) -> bool {
        matches!(self, Self::Lost | Self::Left)
    }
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
    /// What the robot's controller is doing, as it reported.
    pub status: ControllerStatus,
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

impl RobotEntry {
    fn new(id: u32, kind: u32, position: Point, tick: u64, fire_types: usize) -> Self {
        Self {
            id,
            kind,
            position,
            battery: 0.0,
            status: ControllerStatus::IDLE,
            assignment_epoch: 0,
            heartbeat: 0,
            cpu_time_us: 0,
            rss_kib: 0,
            last_tick: tick,
            last_heard: None,
            state: RobotState::Silent,
            successes: vec![0; fire_types],
            failures: vec![0; fire_types],
            last_attempt_tick: None,
            heard_this_tick: false,
            was_available: false,
        }
    }

    /// True, once per attempt, for an attempt at `tick` newer than the last one counted: a
    /// robot repeats its newest attempt in every report until it makes another.
    fn first_report_of_attempt(&mut self, tick: u64) -> bool {
        if self.last_attempt_tick.is_some_and(|t| tick <= t) {
            return false;
        }
        self.last_attempt_tick = Some(tick);
        true
    }
}

/// What closing a tick did to the RobotList.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct TickClosed {
    /// Robots that fell silent at this tick (they leave the assignment in force).
    pub(crate) silenced: Vec<u32>,
    /// A robot left the list, or a robot's availability changed.
    pub(crate) changed: bool,
}

/// The RobotList: every robot ever heard, by id, with where it stands.
///
/// Invariants: an entry's `id` is its key; a robot `Lost` or `Left` stays out for good (no
/// report or tick takes it back; one that left may still be declared lost when its process
/// ends); only `Active` robots count as in the list.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct RobotList {
    robots: BTreeMap<u32, RobotEntry>,
}

impl RobotList {
    /// No robot heard yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Robot `id`, in the list or not.
    pub fn get(&self, id: u32) -> Option<&RobotEntry> {
        self.robots.get(&id)
    }

    /// Every robot ever heard, by id.
    pub fn iter(&self) -> impl Iterator<Item = &RobotEntry> {
        self.robots.values()
    }

    /// The robots in the list (active), by id.
    pub fn active(&self) -> impl Iterator<Item = &RobotEntry> {
        self.iter().filter(|r| r.state == RobotState::Active)
    }

    /// Robot `id` if it is in the list.
    pub fn active_robot(&self, id: u32) -> Option<&RobotEntry> {
        self.get(id).filter(|r| r.state == RobotState::Active)
    }

    /// True if robot `id` left or was lost: it is not taken back.
    pub fn is_retired(&self, id: u32) -> bool {
        self.get(id).is_some_and(|r| r.state.is_retired())
    }

    /// A HELLO of robot `id`: heard this tick, if known (a HELLO places no robot).
    pub fn heard(&mut self, id: u32) {
        if let Some(r) = self.robots.get_mut(&id) {
            r.heard_this_tick = true;
        }
    }

    /// A BYE of robot `id`: it leaves for good. Returns true if it was in the list.
    pub fn leave(&mut self, id: u32) -> bool {
        self.retire(id, RobotState::Left)
    }

    /// The orchestrator declared robot `id` lost: it leaves for good. Returns true if it was
    /// in the list.
    pub fn lose(&mut self, id: u32) -> bool {
        self.retire(id, RobotState::Lost)
    }

    fn retire(&mut self, id: u32, state: RobotState) -> bool {
        let Some(r) = self.robots.get_mut(&id) else {
            return false;
        };
        let was_active = r.state == RobotState::Active;
        r.state = state;
        was_active
    }

    /// A TICK report: the robot is in the list (entering it with its first report) with the
    /// report's status and resources. Returns true if it (re)entered the list. A retired
    /// robot is not taken back: its report changes nothing.
    pub fn update(&mut self, report: &RobotReport, fire_types: usize) -> bool {
        let id = report.meta.sender;
        if self.is_retired(id) {
            return false;
        }
        let position = Point::new(f64::from(report.position.x), f64::from(report.position.y));
        let entry = self.robots.entry(id).or_insert_with(|| {
            RobotEntry::new(id, report.robot_kind, position, report.tick, fire_types)
        });
        let entered = entry.state != RobotState::Active;
        entry.state = RobotState::Active;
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
        entered
    }

    /// Robot `id` reports its newest suppression attempt, made at `tick`: true the first time
    /// (a robot repeats it in every report until it makes another), false after, and for an
    /// unknown robot.
    pub fn new_attempt(&mut self, id: u32, tick: u64) -> bool {
        self.robots
            .get_mut(&id)
            .is_some_and(|r| r.first_report_of_attempt(tick))
    }

    /// Counts one SUCCESS or FAILURE of robot `id` on a fire of type `fire_type` (for its own
    /// quality estimate).
    pub fn record_outcome(&mut self, id: u32, fire_type: u32, success: bool) {
        let Some(r) = self.robots.get_mut(&id) else {
            return;
        };
        let counts = if success {
            &mut r.successes
        } else {
            &mut r.failures
        };
        if let Some(n) = counts.get_mut(fire_type as usize) {
            *n += 1;
        }
    }

    /// Closes tick `tick`: robots heard in it were last heard at it, active robots unheard for
    /// `missed` ticks fall silent, and each robot's availability (`available`, read after the
    /// silence rule) is compared with the previous tick's.
    pub(crate) fn close_tick(
        &mut self,
        tick: u64,
        missed: u64,
        available: impl Fn(&RobotEntry) -> bool,
    ) -> TickClosed {
        let mut closed = TickClosed::default();
        for r in self.robots.values_mut() {
            if r.heard_this_tick {
                r.last_heard = Some(tick);
                r.heard_this_tick = false;
            }
            if r.state == RobotState::Active
                && r.last_heard
                    .is_none_or(|h| tick.saturating_sub(h) >= missed)
            {
                r.state = RobotState::Silent;
                closed.silenced.push(r.id);
                closed.changed = true;
            }
            let now = available(r);
            if now != r.was_available {
                r.was_available = now;
                closed.changed = true;
            }
        }
        closed
    }

    /// The entries break no invariant and fit `fire_types` fire types (a snapshot is checked
    /// with it before it is resumed).
    pub(crate) fn check(&self, fire_types: usize) -> Result<(), String> {
        for (&id, r) in &self.robots {
            if id != r.id {
                return Err(format!("RobotList entry {id} holds robot {}", r.id));
            }
            if r.successes.len() != fire_types || r.failures.len() != fire_types {
                return Err(format!(
                    "robot {id} counts successes on {} and failures on {} fire types, the run \
                     has {fire_types}",
                    r.successes.len(),
                    r.failures.len()
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;

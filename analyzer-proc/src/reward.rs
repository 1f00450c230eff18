//! The assignment in force and its reward window: the prevented damage attributed to it, for
//! the planner's memory.
//!
//! A window opens when the planner's assignment of a new epoch arrives, at the last closed
//! tick, and closes when the next problem is built (or a newer assignment arrives). Over its
//! ticks `t` and every threat `k` it sums `q_k · (Ĩ_k(t) − I_k(t))`: `Ĩ_k` is the unsuppressed
//! logistic twin of the threat, starting at its intensity when the window opened (or when it
//! was first seen, if later) and growing at the learned rate; `I_k(t)` is the latest observed
//! intensity (0 once the fire is out). Threats share their damage equally among their goals.

use std::collections::BTreeMap;

use bus::{AssignmentHeader, NONE, RobotOrder};
use serde::{Deserialize, Serialize};

use crate::config::AnalyzerConfig;
use crate::estimate::logistic_step;
use crate::goals::{GoalList, Threat};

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

/// One assignment's window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Window {
    epoch: u64,
    opened_tick: u64,
    open: bool,
    /// Per fire: its danger, goals, unsuppressed twin and prevented damage so far.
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

impl WindowThreat {
    /// A threat's entry in a window that opens now: its twin starts at its intensity.
    fn new(config: &AnalyzerConfig, threat: &Threat) -> Self {
        Self {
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
}

/// The assignment in force (robot → goal id), its window and the reward of the last closed
/// one.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct RewardWindow {
    assignment: BTreeMap<u32, u32>,
    window: Option<Window>,
    last_reward: Option<EpochReward>,
}

impl RewardWindow {
    /// The assignment in force: its epoch and robot → goal id.
    pub(crate) fn assignment(&self) -> Option<(u64, &BTreeMap<u32, u32>)> {
        self.window.as_ref().map(|w| (w.epoch, &self.assignment))
    }

    /// The reward of the last closed window.
    pub(crate) fn last_reward(&self) -> Option<&EpochReward> {
        self.last_reward.as_ref()
    }

    /// Robot `robot` left the RobotList: it works no goal of the assignment any more.
    pub(crate) fn release(&mut self, robot: u32) {
        self.assignment.remove(&robot);
    }

    /// Takes an assignment as the one in force; a new epoch's opens its window at
    /// `opened_tick` (closing one still open). `published` is the newest epoch built.
    pub(crate) fn take(
        &mut self,
        header: &AssignmentHeader,
        orders: &[RobotOrder],
        published: u64,
        opened_tick: u64,
        goals: &GoalList,
        config: &AnalyzerConfig,
    ) -> Result<(), AssignmentError> {
        if header.epoch == 0 || header.epoch > published {
            return Err(AssignmentError::UnknownEpoch {
                epoch: header.epoch,
                published,
            });
        }
        let current = self.window.as_ref().map_or(0, |w| w.epoch);
        if header.epoch < current {
            return Err(AssignmentError::Stale {
                epoch: header.epoch,
                current,
            });
        }
        let specs = header.goals();
        let mut assignment = BTreeMap::new();
        for (robot, order) in orders.iter().enumerate() {
            if order.goal == NONE {
                continue;
            }
            let spec = specs
                .get(order.goal as usize)
                .ok_or(AssignmentError::GoalOutOfRange {
                    robot: robot as u32,
                    goal: order.goal,
                    goals: header.n_goals,
                })?;
            assignment.insert(robot as u32, spec.goal);
        }
        self.assignment = assignment;
        if header.epoch == current {
            return Ok(());
        }
        // A newer assignment ends the older one's window even before the next problem.
        self.close(opened_tick);
        let threats = goals
            .threats()
            .map(|t| (t.fire, WindowThreat::new(config, t)))
            .collect();
        self.window = Some(Window {
            epoch: header.epoch,
            opened_tick,
            open: true,
            threats,
        });
        Ok(())
    }

    /// Tick closed: every threat's twin grows one tick at `growth_rate(fire_type)` (and is out
    /// below `out_below`), and the gap to the observed intensity counts; threats first seen
    /// in the window start their twin now.
    pub(crate) fn accumulate(
        &mut self,
        goals: &GoalList,
        growth_rate: impl Fn(u32) -> f64,
        config: &AnalyzerConfig,
    ) {
        let Some(window) = self.window.as_mut().filter(|w| w.open) else {
            return;
        };
        let out_below = config.suppression.out_below;
        for (&fire, w) in &mut window.threats {
            w.unsuppressed = logistic_step(w.unsuppressed, growth_rate(w.fire_type));
            if w.unsuppressed <= out_below {
                w.unsuppressed = 0.0;
            }
            let observed = goals.threat(fire).map_or(0.0, |t| t.intensity);
            w.prevented += w.danger * (w.unsuppressed - observed);
        }
        for threat in goals.threats() {
            window
                .threats
                .entry(threat.fire)
                .or_insert_with(|| WindowThreat::new(config, threat));
        }
    }

    /// Closes the open window at `tick`; its reward becomes the last one.
    pub(crate) fn close(&mut self, tick: u64) -> Option<EpochReward> {
        let window = self.window.as_mut().filter(|w| w.open)?;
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
        self.last_reward = Some(reward.clone());
        Some(reward)
    }
}

#[cfg(test)]
mod tests;

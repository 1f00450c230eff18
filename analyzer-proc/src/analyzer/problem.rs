//! The planning problem of an epoch: when it is due ([`Cadence`]), the model's numbers of each
//! (robot, threat) pair ([`Analyzer::assess`]), the value of each goal, and the problem
//! header with its candidates. The formulas are in the crate docs.

use std::collections::BTreeMap;

use bus::{
    Candidate, GoalSpec, MAX_GOALS, ProblemHeader, ProblemObjective, SCHEMA_VERSION,
    SENDER_ANALYZER,
};
use serde::{Deserialize, Serialize};

use super::Analyzer;
use crate::config::Objective;
use crate::estimate::beta_mean;
use crate::goals::Goal;
use crate::model::{self, Pair};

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

/// When the next problem is due: the epochs built, and whether the lists changed.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct Cadence {
    /// Epoch of the last problem built (0 before the first).
    epoch: u64,
    /// Newest tick closed.
    last_tick: Option<u64>,
    last_plan_tick: Option<u64>,
    /// (epoch, tick) of the last problem built.
    last_built: Option<(u64, u64)>,
    /// The lists changed since the last problem.
    plan_pending: bool,
    /// The lists changed during the tick being closed.
    tick_changed: bool,
}

impl Cadence {
    /// The GoalList or the RobotList changed: a problem is due.
    pub(crate) fn changed(&mut self) {
        self.tick_changed = true;
        self.plan_pending = true;
    }

    /// Tick `tick` is closed; true if the lists changed during it.
    pub(crate) fn close_tick(&mut self, tick: u64) -> bool {
        self.last_tick = Some(self.last_tick.map_or(tick, |t| t.max(tick)));
        let changed = self.tick_changed;
        self.tick_changed = false;
        self.plan_pending |= changed;
        changed
    }

    /// A problem is due at `tick`: none was built yet, the lists changed since the last one,
    /// or `epoch_ticks` ticks have passed.
    pub(crate) fn due(&self, tick: u64, epoch_ticks: u64) -> bool {
        self.plan_pending || self.last_plan_tick.is_none_or(|t| tick >= t + epoch_ticks)
    }

    /// A problem is built at `tick`: its epoch.
    pub(crate) fn next_epoch(&mut self, tick: u64) -> u64 {
        self.epoch += 1;
        self.last_plan_tick = Some(tick);
        self.last_built = Some((self.epoch, tick));
        self.plan_pending = false;
        self.epoch
    }

    /// Epoch of the last problem built (0 before the first).
    pub(crate) fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Newest tick closed.
    pub(crate) fn last_tick(&self) -> Option<u64> {
        self.last_tick
    }

    /// The epoch built at `tick`, or 0.
    pub(crate) fn published_at(&self, tick: u64) -> u64 {
        self.last_built
            .filter(|&(_, t)| t == tick)
            .map_or(0, |(e, _)| e)
    }
}

impl Analyzer {
    /// True when a problem is due at `tick`: none was built yet, the lists changed since the
    /// last one, or `epoch_ticks` ticks have passed.
    pub fn should_plan(&self, tick: u64) -> bool {
        self.cadence.due(tick, self.config.epoch_ticks)
    }

    /// The estimated quality `p̂` of robot `robot` on fire type `fire_type`: its type's
    /// Beta posterior mean, or with `per_robot_quality` its own counts shrunk toward it:
    /// `p̂_i = (s_r·p̂_type + S_i) / (s_r + S_i + F_i)`.
    pub fn robot_quality(&self, robot: u32, fire_type: u32) -> Option<f64> {
        let r = self.robots.get(robot)?;
        let p_type = self.quality.estimate(r.kind as usize, fire_type as usize);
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
        let t = self.goals.threat(fire)?;
        let g = self.growth_rate(t.fire_type);
        Some(model::required_rate(
            &self.config,
            self.arena.horizon,
            t.intensity,
            g,
        ))
    }

    /// The model's numbers for robot `robot` working fire `fire` (one of its goals), or why the
    /// pair is ineligible. The formulas are in the crate docs.
    pub fn assess(&self, robot: u32, fire: u32) -> Result<Assessment, Ineligible> {
        let r = self
            .robots
            .active_robot(robot)
            .ok_or(Ineligible::UnknownRobot)?;
        let threat = self.goals.threat(fire).ok_or(Ineligible::UnknownThreat)?;
        let kind = self.arena.kind(r.kind).ok_or(Ineligible::UnknownRobot)?;
        let shares = f64::from(threat.goals.len().max(1) as u32);
        let pair = Pair {
            battery: r.battery,
            path_m: self.arena.path_length(r.kind, fire, r.position),
            radius: threat.radius,
            quality: self.robot_quality(robot, threat.fire_type).unwrap_or(0.0),
            required_rate: self.required_rate(fire).unwrap_or(0.0) / shares,
        };
        model::assess(&self.config, kind, self.arena.horizon, self.arena.dt, &pair)
    }

    /// The value `w_j` of one goal of fire `fire` (see the crate docs).
    pub fn goal_weight(&self, fire: u32) -> Option<f64> {
        let t = self.goals.threat(fire)?;
        let danger = self.config.fire_types.get(t.fire_type as usize)?.danger;
        Some(model::goal_value(
            &self.config,
            self.arena.horizon,
            danger,
            t.intensity,
            self.growth_rate(t.fire_type),
            self.occurrence.probability(t.fire_type as usize),
            t.goals.len(),
        ))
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
        let reward = self.reward.close(tick);
        let epoch = self.cadence.next_epoch(tick);
        let goals = self.weighted_goals();
        let mut header = ProblemHeader {
            epoch,
            tick,
            reward: reward.as_ref().map_or(0.0, |r| r.prevented_damage),
            budget: self.config.budget.unwrap_or(0.0),
            has_budget: u32::from(self.config.budget.is_some()),
            objective: match self.config.objective {
                Objective::Saturating => ProblemObjective::SATURATING,
                Objective::Additive => ProblemObjective::ADDITIVE,
            },
            n_goals: goals.len() as u32,
            ..ProblemHeader::default()
        };
        header.meta.schema = SCHEMA_VERSION;
        header.meta.sender = SENDER_ANALYZER;
        for (slot, (goal, weight)) in header.goals.iter_mut().zip(&goals) {
            let Some(threat) = self.goals.threat(goal.fire) else {
                continue;
            };
            *slot = GoalSpec {
                goal: goal.id,
                fire: goal.fire,
                weight: *weight,
                capacity: goal.capacity,
                fire_type: threat.fire_type,
                position: bus::Point::new(threat.position.x, threat.position.y),
                detected_ns: threat.detected_ns,
            };
        }
        header.n_robots = self.robots.active().count() as u32;
        let candidates = self.candidates(&goals);
        (header, candidates)
    }

    /// The goals of the problem with their `w_j`, by id: at most `MAX_GOALS`, the most
    /// valuable ones.
    fn weighted_goals(&self) -> Vec<(Goal, f64)> {
        let mut goals: Vec<(Goal, f64)> = self
            .goals
            .goals()
            .filter_map(|g| Some((*g, self.goal_weight(g.fire)?)))
            .collect();
        if goals.len() > MAX_GOALS {
            goals.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.id.cmp(&b.0.id)));
            goals.truncate(MAX_GOALS);
            goals.sort_by_key(|g| g.0.id);
        }
        goals
    }

    /// The eligible (robot, goal index) pairs, by robot id then goal index; one assessment
    /// per (robot, threat), shared by the threat's goals.
    fn candidates(&self, goals: &[(Goal, f64)]) -> Vec<Candidate> {
        let cap = bus::topics::MAX_CANDIDATES_PER_ROBOT.min(MAX_GOALS);
        let mut candidates = Vec::new();
        let mut row: Vec<Candidate> = Vec::new();
        let mut assessed: BTreeMap<u32, Option<Assessment>> = BTreeMap::new();
        for robot in self.robots.active().map(|r| r.id) {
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
            if row.len() > cap {
                row.sort_by(|a, b| b.effect.total_cmp(&a.effect).then(a.goal.cmp(&b.goal)));
                row.truncate(cap);
                row.sort_by_key(|c| c.goal);
            }
            candidates.extend_from_slice(&row);
        }
        candidates
    }
}

#[cfg(test)]
mod tests;

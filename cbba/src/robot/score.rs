//! The robot's scores: the Analyzer's model (`analyzer_proc::model`) on what the robot knows
//! itself, turned into slot-task bids.

use std::collections::BTreeMap;

use analyzer_proc::model::{self, Kind, Pair};
use analyzer_proc::{AnalyzerConfig, QualityDegree};

use crate::{PathScore, Task};

use super::goals::KnownFire;

/// The numbers of one burning fire for this robot in this round.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FireScore {
    /// `w_j`: danger × mean intensity over the horizon.
    pub value: f64,
    /// `e_ij` of this robot, or `None` if it is ineligible.
    pub effect: Option<f64>,
}

/// What the robot knows of itself this round.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Myself<'a> {
    /// Robot type index.
    pub kind_index: usize,
    /// Its kind.
    pub kind: &'a Kind,
    /// Remaining energy.
    pub battery: f64,
    /// Its body can act (not depleted, not lost).
    pub active: bool,
}

/// The model's constants for the run.
#[derive(Debug, Clone, Copy)]
pub struct Model<'a> {
    /// The Analyzer's configuration: dangers, crews, growth priors, suppression, tuning.
    pub config: &'a AnalyzerConfig,
    /// `H`, ticks.
    pub horizon: f64,
    /// Tick length, seconds.
    pub dt: f64,
}

impl FireScore {
    /// The model for `fire`, with `path_m` the robot's grid path to it (`None`: no path).
    pub fn new(
        model: &Model<'_>,
        me: &Myself<'_>,
        quality: &QualityDegree,
        fire: &KnownFire,
        path_m: Option<f64>,
    ) -> Self {
        let config = model.config;
        let fire_type = config.fire_types.get(fire.fire_type as usize);
        let growth = fire_type.map_or(0.0, |f| f.growth);
        let danger = fire_type.map_or(0.0, |f| f.danger);
        // One goal per threat, and no occurrence weighting: a robot plans every fire it knows
        // as one goal (see docs/ARCHITECTURE.md).
        let value = model::goal_value(
            config,
            model.horizon,
            danger,
            fire.intensity,
            growth,
            1.0,
            1,
        );
        let effect = me.active.then(|| {
            let pair = Pair {
                battery: me.battery,
                path_m,
                radius: fire.radius,
                quality: quality.estimate(me.kind_index, fire.fire_type as usize),
                required_rate: model::required_rate(config, model.horizon, fire.intensity, growth),
            };
            model::assess(config, me.kind, model.horizon, model.dt, &pair)
                .ok()
                .map(|a| a.effect)
        });
        Self {
            value,
            effect: effect.flatten(),
        }
    }

    /// The bid for slot `slot` (from 0): the expected prevented damage of this robot as the
    /// `slot + 1`-th member of a crew of robots like itself under the saturating objective,
    /// `w_j e_ij (1 − e_ij)^slot`. It falls with the slot: diminishing marginal gain.
    pub fn slot_bid(&self, slot: u32) -> Option<f64> {
        let e = self.effect?;
        let bid = self.value * e * (1.0 - e).powi(slot as i32);
        (bid > 0.0).then_some(bid)
    }
}

/// `S_i(p)` for a robot that works one fire at a time (`L_t = 1`): the bid of the one slot
/// task; longer paths are not done.
#[derive(Debug, Clone, Default)]
pub struct SlotScore {
    /// Per fire.
    pub fires: BTreeMap<u32, FireScore>,
}

impl PathScore for SlotScore {
    fn score(&self, path: &[Task]) -> Option<f64> {
        match path {
            [] => Some(0.0),
            [t] => self.fires.get(&t.goal)?.slot_bid(t.slot),
            _ => None,
        }
    }
}

//! The GoalList: the detected, still burning fires (threats) and their goals.
//!
//! A threat is inserted on the first detection of its fire, with `G' = min(G, crews)` goals
//! that share its crews; it is removed, with its goals, when a robot in sensor range and clear
//! sight of its centre reported it absent after its latest sighting. A fire seen again after
//! its removal is inserted again (with new goals) and counted as reappeared: that removal was
//! wrong. The list also remembers the type of every fire ever seen, because attempts and
//! detections may name a fire already removed.

use std::collections::BTreeMap;

use bus::{FireSeen, UNLIMITED};
use nav::Point;
use serde::{Deserialize, Serialize};

use crate::config::{AnalyzerConfig, SuppressionConfig};

/// Success counts are kept for this many ticks back (the growth learner needs the last one).
const SUCCESS_MEMORY_TICKS: u64 = 4;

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

impl Threat {
    /// Seen absent after its latest sighting: the fire is out.
    fn is_out(&self) -> bool {
        self.absent_tick.is_some_and(|a| a > self.last_seen_tick)
    }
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

/// What one detection did to the GoalList.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sighting {
    /// The fire is a threat already: its position, radius and intensity are refreshed.
    Known,
    /// First detection of the fire: a new threat with its goals.
    New,
    /// A fire removed earlier, burning again: a new threat, counted as reappeared.
    Again,
}

/// The GoalList.
///
/// Invariants (checked before a snapshot is resumed): every goal of a threat is in the list,
/// acts on that threat and counts the threat's goals as its `shares`, and every goal belongs
/// to a threat that lists it; every threat's fire type is the one remembered for its fire;
/// goal ids are never reused; `inserted − removed` is the number of goals.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalList {
    threats: BTreeMap<u32, Threat>,
    goals: BTreeMap<u32, Goal>,
    /// Fire type of every fire ever seen.
    fire_types: BTreeMap<u32, u32>,
    next_goal: u32,
    inserted: u64,
    removed: u64,
    reappeared: u64,
}

impl GoalList {
    /// No fire seen yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The threats, by fire id.
    pub fn threats(&self) -> impl Iterator<Item = &Threat> {
        self.threats.values()
    }

    /// Threat of fire `fire`.
    pub fn threat(&self, fire: u32) -> Option<&Threat> {
        self.threats.get(&fire)
    }

    /// The goals, by goal id.
    pub fn goals(&self) -> impl Iterator<Item = &Goal> {
        self.goals.values()
    }

    /// Goals in the list.
    pub fn len(&self) -> usize {
        self.goals.len()
    }

    /// No goal in the list.
    pub fn is_empty(&self) -> bool {
        self.goals.is_empty()
    }

    /// The type of fire `fire` if it was ever seen, burning or not.
    pub fn fire_type(&self, fire: u32) -> Option<u32> {
        self.fire_types.get(&fire).copied()
    }

    /// Goals inserted so far.
    pub fn inserted(&self) -> u64 {
        self.inserted
    }

    /// Goals removed so far.
    pub fn removed(&self) -> u64 {
        self.removed
    }

    /// Fires seen again after they were removed.
    pub fn reappeared(&self) -> u64 {
        self.reappeared
    }

    /// One detection `seen`, made at `tick` and sent at `sent_ns`: refreshes its threat, or
    /// inserts it with its goals on its first detection. The caller has checked that the
    /// detection's type is the one remembered for the fire.
    pub fn sighted(
        &mut self,
        seen: &FireSeen,
        tick: u64,
        sent_ns: u64,
        config: &AnalyzerConfig,
    ) -> Sighting {
        let position = Point::new(f64::from(seen.position.x), f64::from(seen.position.y));
        let radius = f64::from(seen.radius).max(0.0);
        let intensity = f64::from(seen.intensity);
        if let Some(threat) = self.threats.get_mut(&seen.id) {
            threat.position = position;
            threat.radius = radius;
            threat.intensity = intensity;
            threat.last_seen_tick = threat.last_seen_tick.max(tick);
            return Sighting::Known;
        }
        let sighting = if self.fire_types.insert(seen.id, seen.fire_type).is_none() {
            Sighting::New
        } else {
            self.reappeared += 1;
            Sighting::Again
        };
        let goals = self.insert_goals(seen.id, seen.fire_type, config);
        self.threats.insert(
            seen.id,
            Threat {
                fire: seen.id,
                fire_type: seen.fire_type,
                position,
                radius,
                intensity,
                first_seen_tick: tick,
                detected_ns: sent_ns,
                last_seen_tick: tick,
                goals,
                absent_tick: None,
                successes: BTreeMap::new(),
                last_observation: None,
            },
        );
        sighting
    }

    /// Inserts the goals of a new threat: `G' = min(G, crews)` goals sharing its crews (the
    /// first ones get the remainder), all unlimited without crews.
    fn insert_goals(&mut self, fire: u32, fire_type: u32, config: &AnalyzerConfig) -> Vec<u32> {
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
                let id = self.next_goal;
                self.next_goal = self.next_goal.wrapping_add(1);
                self.goals.insert(
                    id,
                    Goal {
                        id,
                        fire,
                        capacity,
                        shares,
                    },
                );
                self.inserted += 1;
                id
            })
            .collect()
    }

    /// A report of `tick` whose `detections` do not include a threat, from a robot that had
    /// `clear_view` of it (in range, in sight, detections not cut before it): evidence that it
    /// is out.
    pub fn not_seen(
        &mut self,
        tick: u64,
        detections: &[FireSeen],
        clear_view: impl Fn(&Threat) -> bool,
    ) {
        for threat in self.threats.values_mut() {
            if detections.iter().any(|d| d.id == threat.fire) {
                continue;
            }
            if clear_view(threat) {
                threat.absent_tick = Some(threat.absent_tick.map_or(tick, |t| t.max(tick)));
            }
        }
    }

    /// A successful attempt on fire `fire` at `tick` (for the growth learner).
    pub fn record_success(&mut self, fire: u32, tick: u64) {
        if let Some(threat) = self.threats.get_mut(&fire) {
            *threat.successes.entry(tick).or_insert(0) += 1;
        }
    }

    /// The removal rule: every threat reported absent after its latest sighting leaves the
    /// list with its goals. Returns the fires removed.
    pub fn remove_out(&mut self) -> Vec<u32> {
        let out: Vec<u32> = self
            .threats
            .values()
            .filter(|t| t.is_out())
            .map(|t| t.fire)
            .collect();
        for fire in &out {
            if let Some(threat) = self.threats.remove(fire) {
                for g in &threat.goals {
                    self.goals.remove(g);
                    self.removed += 1;
                }
            }
        }
        out
    }

    /// Closes tick `tick` for the growth learner: for every threat seen at `tick` and at the
    /// tick before, `observe(fire_type, I', I)` with `I' = I_{t−1} − step · successes_{t−1}`
    /// (transitions that put it out are no evidence of growth). Old success counts are
    /// forgotten.
    pub fn growth_transitions(
        &mut self,
        tick: u64,
        suppression: SuppressionConfig,
        mut observe: impl FnMut(u32, f64, f64),
    ) {
        for threat in self.threats.values_mut() {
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
                let after = i0 - suppression.step * f64::from(hits);
                if after > suppression.out_below {
                    observe(threat.fire_type, after, threat.intensity);
                }
            }
            threat.last_observation = Some((tick, threat.intensity));
        }
    }

    /// The list breaks none of its invariants, and every fire type is below `fire_types` (a
    /// snapshot is checked with it before it is resumed).
    pub(crate) fn check(&self, fire_types: usize) -> Result<(), String> {
        for (&fire, t) in &self.threats {
            if t.fire != fire {
                return Err(format!("GoalList entry {fire} holds fire {}", t.fire));
            }
            if self.fire_type(fire) != Some(t.fire_type) {
                return Err(format!("fire {fire}: its type is not remembered"));
            }
            for g in &t.goals {
                let fits = self
                    .goals
                    .get(g)
                    .is_some_and(|goal| goal.fire == fire && goal.shares as usize == t.goals.len());
                if !fits {
                    return Err(format!("fire {fire}: goal {g} is not one of its goals"));
                }
            }
        }
        for (&id, g) in &self.goals {
            let listed = self
                .threats
                .get(&g.fire)
                .is_some_and(|t| t.goals.contains(&id));
            if g.id != id || !listed {
                return Err(format!("goal {id} belongs to no threat"));
            }
        }
        if let Some((fire, ft)) = self
            .fire_types
            .iter()
            .find(|(_, ft)| **ft as usize >= fire_types)
        {
            return Err(format!("fire {fire}: type {ft}, the run has {fire_types}"));
        }
        if self.inserted.checked_sub(self.removed) != Some(self.goals.len() as u64) {
            return Err(format!(
                "{} goals inserted and {} removed, but {} in the list",
                self.inserted,
                self.removed,
                self.goals.len()
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;

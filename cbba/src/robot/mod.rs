//! One robot's CBBA, from what it senses and what its neighbours tell it: its goal list, its
//! own quality estimates, its scores with the Analyzer's model, and one consensus round per
//! tick. No bus and no process: the robot process feeds it frames and bids and sends what it
//! returns.
//!
//! Per round (tick `t`, timestamps in rounds `t + 1`, 0 meaning never):
//!
//! 1. its own last suppression outcome goes into its QualityDegree (its priors, its outcomes);
//! 2. its own sightings, then its neighbours' goal lists, update the goal list (newest
//!    observation wins; a fire it looked for and did not see is out);
//! 3. every burning fire of type crews `c` is `min(c, MAX_BID_SLOTS)` slot tasks; tasks of
//!    fires out go;
//! 4. consensus with every neighbour's message of round `t − 1`, in sender order;
//! 5. neighbours in range whose body is lost, or silent for `silence_rounds`, are forgotten
//!    (their tasks released, stamped now so that the release spreads); claims of robots not
//!    heard of for `expiry_rounds` lapse;
//! 6. lost tasks are released; the held bid is refreshed to the current score; partial
//!    replanning releases it if a task of a fire new to the robot bids `1 + switch_margin`
//!    times more; the bundle is built (outbidding a holder takes `1 + bid_increment` times its
//!    bid).

mod goals;
mod score;
mod wire;

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use analyzer_proc::model::{self, Kind};
use analyzer_proc::{AnalyzerConfig, QualityDegree};
use bus::{AttemptOutcome, BodyStatus, MAX_BID_SLOTS, WorldMap};
use nav::{DistanceField, OccupancyGrid, Point, Segment, distance};

use crate::{Agent, AgentId, Task};
pub use goals::{GoalList, KnownFire, Sighting};
pub use score::{FireScore, Model, Myself, SlotScore};
pub use wire::{Heard, Outgoing};

/// How a robot runs CBBA; the defaults are the documented choices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// `L_t`: tasks per bundle. A robot works one fire at a time: 1 (CBAA).
    pub max_bundle: usize,
    /// Partial replanning releases the held task for a new fire's task that bids this much
    /// more (0.5: 50 %).
    pub switch_margin: f64,
    /// Outbidding a task's holder needs a bid this much higher (0.2: 20 %); see
    /// [`Agent::with_increment`].
    pub bid_increment: f64,
    /// A neighbour in range not heard for this many rounds is taken as gone.
    pub silence_rounds: u64,
    /// Claims of a robot nobody has heard of for this many rounds lapse.
    pub expiry_rounds: u64,
    /// Robots farther than this hear nothing from each other, metres; `None`: unlimited.
    pub comm_range: Option<f64>,
    /// Whose suppression outcomes a robot learns its quality from.
    pub learning: Learning,
}

/// Whose suppression outcomes a robot's quality estimate learns from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Learning {
    /// Its own only: `p̂ = (s·π + S_i) / (s + S_i + F_i)`.
    #[default]
    Own,
    /// Its own and those of every robot of its type it heard directly (each robot's own
    /// counts, the newest heard): the Analyzer's QualityDegree restricted to what reached it.
    Kind,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_bundle: 1,
            switch_margin: 0.5,
            bid_increment: 0.2,
            silence_rounds: 5,
            expiry_rounds: 50,
            comm_range: None,
            learning: Learning::Own,
        }
    }
}

/// Why a robot's CBBA cannot be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// The configuration is invalid or does not fit the map.
    #[error("CBBA model: {0}")]
    Model(String),
    /// The robot's kind is not on the map.
    #[error("robot kind {kind} is not one of the map's {kinds} kinds")]
    Kind {
        /// The kind.
        kind: u32,
        /// Kinds on the map.
        kinds: u32,
    },
}

/// Another robot as the frame shows it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peer {
    /// Robot id.
    pub id: u32,
    /// Position, metres.
    pub position: Point,
    /// Its body's status.
    pub status: BodyStatus,
}

/// The robot's own body this tick.
#[derive(Debug, Clone, Copy)]
pub struct Body<'a> {
    /// Position, metres.
    pub position: Point,
    /// Remaining energy.
    pub battery: f64,
    /// Its body's status.
    pub status: BodyStatus,
    /// Fires in view.
    pub fires: &'a [bus::FireSeen],
    /// The outcome of its last suppression attempt.
    pub last_attempt: AttemptOutcome,
    /// The fire of that attempt.
    pub last_attempt_fire: u32,
    /// The tick of that attempt.
    pub last_attempt_tick: u64,
}

/// What a round decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The fire to work now and where it is, or `None`: explore.
    pub target: Option<(u32, Point)>,
    /// Neighbours' messages used in this round.
    pub heard: u32,
}

/// One robot's CBBA. See the module docs for the round.
#[derive(Debug, Clone)]
pub struct RobotPlanner {
    id: u32,
    robots: u32,
    kind_index: usize,
    kind: Kind,
    config: AnalyzerConfig,
    horizon: f64,
    dt: f64,
    walls: Vec<Segment>,
    settings: Settings,
    agent: Agent,
    goals: GoalList,
    quality: QualityDegree,
    last_attempt_tick: Option<u64>,
    grid: Arc<OccupancyGrid>,
    /// Per fire: the distance field from it on the robot's grid (`None`: in a wall).
    fields: BTreeMap<u32, Option<DistanceField>>,
    /// Round each robot was last heard from directly.
    last_heard: Vec<u64>,
    /// Robots taken as gone, until heard again.
    forgotten: BTreeSet<u32>,
    /// The newest own outcomes heard from each robot of this robot's type.
    kin: BTreeMap<u32, Vec<(u64, u64)>>,
    round: u64,
}

impl RobotPlanner {
    /// Robot `id` of kind `kind` in the run of `map`, scoring with `config` (the Analyzer's,
    /// priors included) on `grid` (the robot's own occupancy grid).
    pub fn new(
        id: u32,
        kind: u32,
        map: &WorldMap,
        config: AnalyzerConfig,
        grid: Arc<OccupancyGrid>,
        settings: Settings,
    ) -> Result<Self, SetupError> {
        config
            .validate()
            .map_err(|e| SetupError::Model(e.to_string()))?;
        if config.robot_types.len() != map.n_kinds as usize
            || config.fire_types.len() != map.n_fire_types as usize
        {
            return Err(SetupError::Model(format!(
                "{} robot types and {} fire types; the map has {} and {}",
                config.robot_types.len(),
                config.fire_types.len(),
                map.n_kinds,
                map.n_fire_types
            )));
        }
        let kinds: Vec<Kind> = map.kinds().iter().map(Kind::from_map).collect();
        let own = *kinds.get(kind as usize).ok_or(SetupError::Kind {
            kind,
            kinds: map.n_kinds,
        })?;
        let dt = f64::from(map.dt);
        let horizon = model::horizon_ticks(
            &config,
            &kinds,
            f64::from(map.width),
            f64::from(map.height),
            dt,
        );
        let walls = analyzer_proc::wall_segments(map);
        let robots = map.robots;
        Ok(Self {
            id,
            robots,
            kind_index: kind as usize,
            kind: own,
            quality: QualityDegree::new(&config),
            config,
            horizon,
            dt,
            walls,
            settings,
            agent: Agent::new(id, robots as usize, settings.max_bundle)
                .with_increment(settings.bid_increment),
            goals: GoalList::default(),
            last_attempt_tick: None,
            grid,
            fields: BTreeMap::new(),
            last_heard: vec![0; robots as usize],
            forgotten: BTreeSet::new(),
            kin: BTreeMap::new(),
            round: 0,
        })
    }

    /// The CBBA state.
    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// The goal list.
    pub fn goals(&self) -> &GoalList {
        &self.goals
    }

    /// The robot's quality estimates (its priors and its own outcomes).
    pub fn quality(&self) -> &QualityDegree {
        &self.quality
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Round `tick`: `body` is the robot's own frame entry, `peers` the others' (for range
    /// and death), `heard` the messages received (any order). Of each sender in range and not
    /// lost, the newest message of an earlier round not used before is used: in lockstep its
    /// message of round `tick − 1`, which every robot has before the frame of `tick`.
    pub fn round(
        &mut self,
        tick: u64,
        body: &Body<'_>,
        peers: &[Peer],
        heard: &[Heard],
    ) -> Decision {
        let now = tick + 1;
        self.round = now;
        self.learn(body);
        self.goals.observe(&Sighting {
            tick,
            position: body.position,
            range: self.kind.sensor_range - self.config.sensor_margin,
            walls: &self.walls,
            sight_margin: self.config.sight_margin,
            fires: body.fires,
        });

        let audible: BTreeSet<u32> = peers
            .iter()
            .filter(|p| p.id != self.id && p.status != BodyStatus::LOST && self.in_range(body, p))
            .map(|p| p.id)
            .collect();
        // Each audible sender's newest message from an earlier round not used yet: in lockstep
        // exactly its message of round `tick − 1`.
        let mut newest: BTreeMap<u32, &Heard> = BTreeMap::new();
        for h in heard.iter().filter(|h| {
            h.tick < tick
                && audible.contains(&h.sender)
                && self
                    .last_heard
                    .get(h.sender as usize)
                    .is_some_and(|&last| h.tick + 1 > last)
        }) {
            let e = newest.entry(h.sender).or_insert(h);
            if h.tick > e.tick {
                *e = h;
            }
        }
        let used: Vec<&Heard> = newest.into_values().collect();
        for h in &used {
            for f in &h.fires {
                self.goals.merge(*f);
            }
        }
        let before: BTreeSet<Task> = self.agent.claims().keys().copied().collect();
        self.sync_tasks();
        for h in &used {
            // The sender's information is as of the round it sent.
            let sent = h.tick + 1;
            self.agent.receive(h.sender, &h.tasks, &h.stamps, sent);
            if let Some(slot) = self.last_heard.get_mut(h.sender as usize) {
                *slot = sent;
            }
            self.forgotten.remove(&h.sender);
            if h.kind as usize == self.kind_index {
                self.kin.insert(h.sender, h.outcomes.clone());
            }
        }
        self.forget_the_gone(body, peers, now);
        self.agent
            .expire_claims(now.saturating_sub(self.settings.expiry_rounds));

        // New fires trigger partial replanning: goals the robot did not know before this
        // round. (Tasks freed by deaths or releases need none: a robot without a task bids
        // for them, and a robot that works a fire keeps it.)
        let changed: BTreeSet<u32> = self
            .agent
            .claims()
            .keys()
            .filter(|t| !before.contains(t))
            .map(|t| t.goal)
            .collect();
        self.agent.release_lost();
        let scorer = self.scorer(body);
        self.agent.refresh(&scorer);
        self.agent
            .replan(&scorer, self.settings.switch_margin, &changed);
        self.agent.build_bundle(&scorer);
        self.agent.stamp_self(now);

        let target = self
            .agent
            .path()
            .first()
            .and_then(|t| self.goals.get(t.goal))
            .map(|f| (f.id, f.position));
        Decision {
            target,
            heard: used.len() as u32,
        }
    }

    fn in_range(&self, body: &Body<'_>, peer: &Peer) -> bool {
        self.settings
            .comm_range
            .is_none_or(|r| distance(body.position, peer.position) <= r)
    }

    /// Its own newest suppression outcome, once: evidence of its quality.
    fn learn(&mut self, body: &Body<'_>) {
        if !matches!(
            body.last_attempt,
            AttemptOutcome::SUCCESS | AttemptOutcome::FAILURE
        ) || self
            .last_attempt_tick
            .is_some_and(|t| body.last_attempt_tick <= t)
        {
            return;
        }
        self.last_attempt_tick = Some(body.last_attempt_tick);
        if let Some(f) = self.goals.get(body.last_attempt_fire) {
            self.quality.record(
                self.kind_index,
                f.fire_type as usize,
                body.last_attempt == AttemptOutcome::SUCCESS,
            );
        }
    }

    /// Slot tasks for the planned burning fires; tasks of the others go.
    fn sync_tasks(&mut self) {
        let mut wanted: BTreeSet<Task> = BTreeSet::new();
        for f in self.goals.planned() {
            for slot in 0..self.slots(f.fire_type) {
                wanted.insert(Task::new(f.id, slot));
            }
        }
        let stale: Vec<Task> = self
            .agent
            .claims()
            .keys()
            .filter(|t| !wanted.contains(t))
            .copied()
            .collect();
        for t in stale {
            self.agent.remove_task(t);
        }
        for t in wanted {
            self.agent.add_task(t);
        }
        let gone: Vec<u32> = self
            .fields
            .keys()
            .filter(|id| self.goals.get(**id).is_none_or(|f| f.out))
            .copied()
            .collect();
        for id in gone {
            self.fields.remove(&id);
        }
    }

    /// Slot tasks of a fire of type `fire_type`: its crews, at most `MAX_BID_SLOTS`.
    fn slots(&self, fire_type: u32) -> u32 {
        self.config
            .fire_types
            .get(fire_type as usize)
            .and_then(|f| f.crews)
            .unwrap_or(MAX_BID_SLOTS as u32)
            .min(MAX_BID_SLOTS as u32)
    }

    /// Neighbours in range whose body is lost, or that stayed silent, are forgotten once.
    fn forget_the_gone(&mut self, body: &Body<'_>, peers: &[Peer], now: u64) {
        let silence = self.settings.silence_rounds;
        for p in peers {
            if p.id == self.id || self.forgotten.contains(&p.id) || !self.in_range(body, p) {
                continue;
            }
            let heard = self.last_heard.get(p.id as usize).copied().unwrap_or(0);
            let silent = p.status != BodyStatus::LOST && heard > 0 && heard + silence < now;
            if p.status == BodyStatus::LOST || silent {
                self.agent.forget_agent(p.id, now);
                self.forgotten.insert(p.id);
            }
        }
    }

    /// This round's scores for every planned fire.
    fn scorer(&mut self, body: &Body<'_>) -> SlotScore {
        let me = Myself {
            kind_index: self.kind_index,
            kind: &self.kind,
            battery: body.battery,
            active: body.status == BodyStatus::ACTIVE,
        };
        let model = Model {
            config: &self.config,
            horizon: self.horizon,
            dt: self.dt,
        };
        let quality = self.estimates();
        let mut scores = SlotScore::default();
        for f in self.goals.planned() {
            let field = self
                .fields
                .entry(f.id)
                .or_insert_with(|| DistanceField::new(self.grid.clone(), f.position).ok());
            let path_m = field
                .as_ref()
                .and_then(|d| d.distance_from(body.position).ok());
            scores
                .fires
                .insert(f.id, FireScore::new(&model, &me, &quality, f, path_m));
        }
        scores
    }

    /// The estimates the scores use: its own QualityDegree, or with [`Learning::Kind`] one
    /// that also counts the outcomes heard from robots of its type.
    fn estimates(&self) -> QualityDegree {
        let mut q = self.quality.clone();
        if self.settings.learning == Learning::Kind {
            for outcomes in self.kin.values() {
                for (fire_type, &(s, f)) in outcomes.iter().enumerate() {
                    q.add_counts(self.kind_index, fire_type, s, f);
                }
            }
        }
        q
    }

    /// Its own (successes, failures) per fire type.
    fn own_outcomes(&self) -> Vec<(u64, u64)> {
        (0..self.config.fire_types.len())
            .map(|k| self.quality.counts(self.kind_index, k))
            .collect()
    }

    /// The message of the last round: goal list, slot tasks, timestamps.
    pub fn message(&self, tick: u64, heard: u32) -> Outgoing {
        Outgoing::new(
            tick,
            heard,
            self.kind_index as u32,
            &self.own_outcomes(),
            &self.goals,
            |f| self.slots(f),
            &self.agent,
            self.robots as usize,
        )
    }

    /// This robot's id.
    pub fn id(&self) -> AgentId {
        self.id
    }
}

#[cfg(test)]
mod tests;

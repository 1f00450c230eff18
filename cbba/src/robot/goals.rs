//! A robot's goal list: the fires it saw and the fires its neighbours told it about, each as
//! of its newest observation, burning or out.

use std::collections::BTreeMap;

use bus::{BID_FIRE_BURNING, BID_FIRE_OUT, BidFire, MAX_BID_FIRES};
use nav::{Point, Segment};

use analyzer_proc::model;

/// One fire of the goal list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnownFire {
    /// The world's fire id.
    pub id: u32,
    /// Fire type index.
    pub fire_type: u32,
    /// Observed centre, metres.
    pub position: Point,
    /// Observed radius, metres.
    pub radius: f64,
    /// Observed intensity.
    pub intensity: f64,
    /// Tick of the observation.
    pub seen_tick: u64,
    /// Seen to be out (by a robot that looked for it and did not find it).
    pub out: bool,
}

impl KnownFire {
    /// The record as a neighbour passed it on.
    pub fn from_wire(f: &BidFire) -> Self {
        Self {
            id: f.id,
            fire_type: f.fire_type,
            position: Point::new(f64::from(f.position.x), f64::from(f.position.y)),
            radius: f64::from(f.radius),
            intensity: f64::from(f.intensity),
            seen_tick: f.seen_tick,
            out: f.state == BID_FIRE_OUT,
        }
    }

    /// The record to pass on; `slots` slot tasks follow it in the message.
    pub fn to_wire(&self, slots: u32) -> BidFire {
        BidFire {
            id: self.id,
            fire_type: self.fire_type,
            position: bus::Point::new(self.position.x, self.position.y),
            radius: self.radius as f32,
            intensity: self.intensity as f32,
            seen_tick: self.seen_tick,
            state: if self.out {
                BID_FIRE_OUT
            } else {
                BID_FIRE_BURNING
            },
            slots: if self.out { 0 } else { slots },
        }
    }

    /// This record is newer than `other`: a later observation, or at the same tick an
    /// observation that the fire is out (a burning sighting and a miss in one tick come from
    /// robots that disagree; the miss is the safer to spread, and either converges).
    fn newer_than(&self, other: &KnownFire) -> bool {
        self.seen_tick > other.seen_tick
            || (self.seen_tick == other.seen_tick && self.out && !other.out)
    }
}

/// The fires a robot knows of, by id. Ordered, so every decision is deterministic.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GoalList {
    fires: BTreeMap<u32, KnownFire>,
}

/// What the robot itself saw this tick.
#[derive(Debug, Clone, Copy)]
pub struct Sighting<'a> {
    /// The tick.
    pub tick: u64,
    /// The robot's position.
    pub position: Point,
    /// Its sensor range less the Analyzer's `sensor_margin`: within it a fire not seen is out.
    pub range: f64,
    /// The walls.
    pub walls: &'a [Segment],
    /// Clear sight passes every wall by this much.
    pub sight_margin: f64,
    /// The fires in view.
    pub fires: &'a [bus::FireSeen],
}

impl GoalList {
    /// Every fire known, burning or out.
    pub fn all(&self) -> impl Iterator<Item = &KnownFire> {
        self.fires.values()
    }

    /// The burning fires.
    pub fn burning(&self) -> impl Iterator<Item = &KnownFire> {
        self.fires.values().filter(|f| !f.out)
    }

    /// Fire `id`.
    pub fn get(&self, id: u32) -> Option<&KnownFire> {
        self.fires.get(&id)
    }

    /// Takes the robot's own observations: fires in view are burning as seen; a burning fire
    /// it looked for and did not see is out (the Analyzer's rule, `model::looked_for`).
    /// Returns true if a fire appeared or went out.
    pub fn observe(&mut self, s: &Sighting<'_>) -> bool {
        let mut changed = false;
        for f in s.fires {
            let seen = KnownFire {
                id: f.id,
                fire_type: f.fire_type,
                position: Point::new(f64::from(f.position.x), f64::from(f.position.y)),
                radius: f64::from(f.radius).max(0.0),
                intensity: f64::from(f.intensity),
                seen_tick: s.tick,
                out: false,
            };
            changed |= self.fires.get(&f.id).is_none_or(|old| old.out);
            self.fires.insert(f.id, seen);
        }
        let truncated = model::truncated_beyond(
            s.position,
            s.fires
                .iter()
                .map(|f| Point::new(f64::from(f.position.x), f64::from(f.position.y))),
        );
        for fire in self.fires.values_mut().filter(|f| !f.out) {
            if s.fires.iter().any(|f| f.id == fire.id) {
                continue;
            }
            if model::looked_for(
                s.position,
                fire.position,
                s.range,
                truncated,
                s.walls,
                s.sight_margin,
            ) && s.tick >= fire.seen_tick
            {
                fire.out = true;
                fire.seen_tick = s.tick;
                changed = true;
            }
        }
        changed
    }

    /// Takes a neighbour's record if it is newer than what the robot knows. Returns true if a
    /// fire appeared or went out (or came back).
    pub fn merge(&mut self, record: KnownFire) -> bool {
        match self.fires.get(&record.id) {
            Some(old) if !record.newer_than(old) => false,
            old => {
                let changed = old.is_none_or(|o| o.out != record.out);
                self.fires.insert(record.id, record);
                changed
            }
        }
    }

    /// The records a message carries, at most `MAX_BID_FIRES`: the burning fires first (the
    /// lowest ids, the longest known, if there are more), then the fires out, newest first.
    pub fn for_message(&self) -> Vec<KnownFire> {
        let mut out: Vec<KnownFire> = self.fires.values().filter(|f| f.out).copied().collect();
        out.sort_by(|a, b| b.seen_tick.cmp(&a.seen_tick).then(a.id.cmp(&b.id)));
        self.burning()
            .copied()
            .chain(out)
            .take(MAX_BID_FIRES)
            .collect()
    }

    /// The burning fires the robot plans for: those that fit in a message.
    pub fn planned(&self) -> impl Iterator<Item = &KnownFire> {
        self.burning().take(MAX_BID_FIRES)
    }
}

//! What the robot remembers about fires between ticks.

use std::collections::{BTreeMap, BTreeSet};

use nav::{Map, Point, distance};

use super::Sensing;

/// A fire the robot has seen, as it was when last seen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RememberedFire {
    /// Position when last seen, metres.
    pub position: Point,
    /// Intensity when last seen.
    pub intensity: f64,
    /// Radius when last seen, metres.
    pub radius: f64,
    /// The world's fire type code.
    pub fire_type: u16,
    /// Tick of the last sighting.
    pub last_seen: u64,
}

/// Fires seen and fires confirmed gone. Ordered maps keep every decision deterministic.
#[derive(Debug, Clone, Default)]
pub(crate) struct FireMemory {
    fires: BTreeMap<u32, RememberedFire>,
    /// Fires the robot looked for at their place and did not find (extinguished).
    gone: BTreeSet<u32>,
}

impl FireMemory {
    /// Records this tick's sightings and forgets fires whose place is in clear view within
    /// `forget_range` but that were not seen. Returns true when the set of fires changed.
    pub(crate) fn update(&mut self, sensing: &Sensing, map: &Map, forget_range: f64) -> bool {
        let mut changed = false;
        for seen in &sensing.fires {
            let fire = RememberedFire {
                position: seen.position,
                intensity: seen.intensity,
                radius: seen.radius,
                fire_type: seen.fire_type,
                last_seen: sensing.tick,
            };
            changed |= self.fires.insert(seen.id, fire).is_none();
            self.gone.remove(&seen.id);
        }
        let here = sensing.position;
        let gone = &mut self.gone;
        self.fires.retain(|id, fire| {
            if sensing.fires.iter().any(|s| s.id == *id) {
                return true;
            }
            let vanished = distance(here, fire.position) <= forget_range
                && map.line_of_sight(here, fire.position);
            if vanished {
                gone.insert(*id);
                changed = true;
            }
            !vanished
        });
        changed
    }

    /// For a fire known only from an order: marks it gone if its place is in clear view within
    /// `forget_range` and it is not seen. Returns true when it is (now) known to be gone.
    pub(crate) fn confirm_gone(
        &mut self,
        id: u32,
        position: Point,
        sensing: &Sensing,
        map: &Map,
        forget_range: f64,
    ) -> bool {
        if self.gone.contains(&id) {
            return true;
        }
        let vanished = !sensing.fires.iter().any(|s| s.id == id)
            && distance(sensing.position, position) <= forget_range
            && map.line_of_sight(sensing.position, position);
        if vanished {
            self.gone.insert(id);
        }
        vanished
    }

    pub(crate) fn get(&self, id: u32) -> Option<&RememberedFire> {
        self.fires.get(&id)
    }

    pub(crate) fn is_gone(&self, id: u32) -> bool {
        self.gone.contains(&id)
    }

    pub(crate) fn iter(&self) -> impl Iterator<Item = (u32, &RememberedFire)> {
        self.fires.iter().map(|(&id, fire)| (id, fire))
    }
}

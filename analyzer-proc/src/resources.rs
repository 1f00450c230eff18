//! The ResourceList: each robot's battery, CPU time and resident memory, read against what its
//! kind needs (the battery reserve, the energy of a trip and of the work).
//!
//! The figures arrive in the report that also moves the robot in the RobotList, so they are
//! kept in its [`RobotEntry`]; the ResourceList is the view that reads them and owns the
//! availability rule: a robot is available while its battery is above its reserve. Whether the
//! battery pays for a goal's trip (with a margin) and at least one tick of work is
//! `model::work_ticks`, shared with the robots' CBBA.

use crate::arena::Arena;
use crate::config::AnalyzerConfig;
use crate::robots::{RobotEntry, RobotList, RobotState};

/// One robot's resources, as last reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resources {
    /// Remaining energy.
    pub battery: f64,
    /// CPU time of the robot process, microseconds.
    pub cpu_time_us: u64,
    /// Resident set size of the robot process, KiB.
    pub rss_kib: u64,
}

/// The battery rules of the configuration, for the kinds of the map.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Battery<'a> {
    arena: &'a Arena,
    /// Fraction of its capacity a robot must keep.
    reserve: f64,
}

impl<'a> Battery<'a> {
    pub(crate) fn new(arena: &'a Arena, config: &AnalyzerConfig) -> Self {
        Self {
            arena,
            reserve: config.battery_reserve,
        }
    }

    /// Energy robot `r` must keep.
    pub(crate) fn reserve(&self, r: &RobotEntry) -> f64 {
        self.arena.reserve(r.kind, self.reserve)
    }

    /// In the list, with battery above the reserve.
    pub(crate) fn available(&self, r: &RobotEntry) -> bool {
        r.state == RobotState::Active && r.battery > self.reserve(r)
    }
}

/// The ResourceList: every robot's resources and whether they keep it available.
#[derive(Debug, Clone, Copy)]
pub struct ResourceList<'a> {
    robots: &'a RobotList,
    battery: Battery<'a>,
}

impl<'a> ResourceList<'a> {
    pub(crate) fn new(robots: &'a RobotList, battery: Battery<'a>) -> Self {
        Self { robots, battery }
    }

    /// Robot `id`'s resources, as last reported.
    pub fn get(&self, id: u32) -> Option<Resources> {
        self.robots.get(id).map(resources)
    }

    /// Every robot ever heard, by id, with its resources.
    pub fn iter(&self) -> impl Iterator<Item = (u32, Resources)> + 'a {
        self.robots.iter().map(|r| (r.id, resources(r)))
    }

    /// Energy robot `id` must keep.
    pub fn reserve(&self, id: u32) -> Option<f64> {
        self.robots.get(id).map(|r| self.battery.reserve(r))
    }

    /// Robot `id` is in the RobotList with battery above its reserve.
    pub fn available(&self, id: u32) -> bool {
        self.robots
            .get(id)
            .is_some_and(|r| self.battery.available(r))
    }
}

fn resources(r: &RobotEntry) -> Resources {
    Resources {
        battery: r.battery,
        cpu_time_us: r.cpu_time_us,
        rss_kib: r.rss_kib,
    }
}

#[cfg(test)]
mod tests;

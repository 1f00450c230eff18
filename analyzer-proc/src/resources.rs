//! The ResourceList: each robot's battery, CPU time and resident memory, read against what its
//! kind needs (the battery reserve, the energy of a trip and of the work).
//!
//! The figures arrive in the report that also moves the robot in the RobotList, so they are
//! kept in its [`RobotEntry`]; the ResourceList is the view that reads them and owns the
//! battery rules: a robot is available while its battery is above its reserve, and it is
//! eligible for a goal only if the battery pays for the trip (with a margin) and at least one
//! tick of work.

use crate::Ineligible;
use crate::arena::{Arena, Kind};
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
    /// Safety factor on the trip energy.
    trip_margin: f64,
}

impl<'a> Battery<'a> {
    pub(crate) fn new(arena: &'a Arena, config: &AnalyzerConfig) -> Self {
        Self {
            arena,
            reserve: config.battery_reserve,
            trip_margin: config.trip_margin,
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

    /// Energy of driving `drive_m` metres for a robot of `kind`.
    pub(crate) fn trip(&self, kind: &Kind, drive_m: f64) -> f64 {
        kind.drain_per_metre * drive_m
    }

    /// Ticks of work the battery of `r` pays for after a trip of energy `trip` (with the
    /// margin) and the reserve; [`Ineligible::Battery`] if it does not pay for the trip.
    pub(crate) fn work_ticks(
        &self,
        r: &RobotEntry,
        kind: &Kind,
        trip: f64,
    ) -> Result<f64, Ineligible> {
        let spare = r.battery - self.reserve(r) - (1.0 + self.trip_margin) * trip;
        if spare <= 0.0 {
            return Err(Ineligible::Battery);
        }
        Ok(if kind.drain_per_suppress > 0.0 {
            spare / kind.drain_per_suppress
        } else {
            f64::INFINITY
        })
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

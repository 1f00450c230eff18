//! What a robot perceives: its own state and the fires it can see. A fire is seen when its
//! edge is within the robot's sensor range and the straight line between the robot's centre
//! and the fire's centre crosses no wall. Observations are exact (no sensor noise).

use nav::{Point, line_of_sight};

use super::World;
use super::robot::{LastSuppression, Robot, RobotStatus};

/// One seen fire.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FireObservation {
    /// The fire's id.
    pub fire: u32,
    /// Its centre.
    pub position: Point,
    /// Its current radius, metres.
    pub radius: f64,
    /// Its intensity in `[0, 1]`.
    pub intensity: f64,
    /// Its type index.
    pub fire_type: usize,
    /// Distance from the robot's centre to the fire's centre, metres.
    pub distance: f64,
}

/// A robot's sensing slice for one tick.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Sensing {
    /// The robot.
    pub robot: u32,
    /// The tick this describes (the state at its start).
    pub tick: u32,
    /// Own centre.
    pub position: Point,
    /// Own heading, radians.
    pub heading: f64,
    /// Energy left.
    pub battery: f64,
    /// Energy when full.
    pub battery_capacity: f64,
    /// Own status.
    pub status: RobotStatus,
    /// Its last suppression command and what came of it (a robot feels whether its
    /// extinguisher hit), for the Analyzer's learning.
    pub last_suppression: Option<LastSuppression>,
    /// Fires in range and in sight, by id.
    pub fires: Vec<FireObservation>,
}

pub(crate) fn sense(world: &World, robot: &Robot) -> Sensing {
    let range = world
        .scenario()
        .fleet()
        .types
        .get(robot.robot_type)
        .map_or(0.0, |t| t.sensor_range);
    let fires = world
        .fires()
        .iter()
        .filter(|f| f.is_burning())
        .filter_map(|f| {
            let distance = robot.position.distance(f.position);
            let seen = distance - f.radius <= range
                && line_of_sight(robot.position, f.position, world.scenario().obstacles());
            seen.then_some(FireObservation {
                fire: f.id,
                position: f.position,
                radius: f.radius,
                intensity: f.intensity,
                fire_type: f.fire_type,
                distance,
            })
        })
        .collect();
    Sensing {
        robot: robot.id,
        tick: world.tick(),
        position: robot.position,
        heading: robot.heading,
        battery: robot.battery,
        battery_capacity: robot.battery_capacity,
        status: robot.status,
        last_suppression: robot.last_suppression,
        fires,
    }
}

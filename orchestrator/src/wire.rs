//! Between the world and the bus: the world's state as messages, robots' reports as commands.

use bus::{
    AttemptOutcome, BodyStatus, FireSeen, FireTruth, MAX_OBSTACLES, MAX_ROBOT_TYPES, NONE, Point,
    RobotKind, RobotReport, RobotSense, Wall, WorldMap,
};

use crate::scenario::Scenario;
use crate::world::robot::AttemptResult;
use crate::world::{self, RobotCommand, RobotStatus, Sensing};

fn point(p: world::Point) -> Point {
    Point::new(p.x, p.y)
}

/// The map message of a scenario. Scenario validation guarantees the counts fit the message
/// (walls ≤ [`MAX_OBSTACLES`], robot types ≤ [`MAX_ROBOT_TYPES`]); extra entries would be cut.
pub fn world_map(scenario: &Scenario) -> WorldMap {
    let mut map = WorldMap {
        seed: scenario.seed(),
        ticks: scenario.ticks() as u64,
        dt: scenario.dt() as f32,
        width: scenario.arena().width as f32,
        height: scenario.arena().height as f32,
        robots: scenario.fleet().count,
        n_fire_types: scenario.fire_types().len() as u32,
        ..Default::default()
    };
    let walls = scenario.obstacles();
    map.n_walls = walls.len().min(MAX_OBSTACLES) as u32;
    for (slot, wall) in map.walls.iter_mut().zip(walls) {
        *slot = Wall {
            a: point(wall.a),
            b: point(wall.b),
        };
    }
    let kinds = &scenario.fleet().types;
    map.n_kinds = kinds.len().min(MAX_ROBOT_TYPES) as u32;
    for (slot, kind) in map.kinds.iter_mut().zip(kinds) {
        *slot = RobotKind {
            radius: kind.radius as f32,
            speed_limit: kind.speed as f32,
            sensor_range: kind.sensor_range as f32,
            suppress_range: kind.suppression_range as f32,
            battery_capacity: kind.battery as f32,
            drain_per_metre: kind.drain_per_metre as f32,
            drain_per_suppress: kind.drain_per_suppression as f32,
            reserved: 0.0,
        };
    }
    map
}

/// One robot's entry of a frame. The nearest [`MAX_SEEN_FIRES`] fires are kept.
pub fn sense_entry(robot_type: usize, sensing: &Sensing) -> RobotSense {
    let mut entry = RobotSense {
        robot: sensing.robot,
        kind: robot_type as u32,
        status: match sensing.status {
            RobotStatus::Active => BodyStatus::ACTIVE,
            RobotStatus::Depleted => BodyStatus::DEPLETED,
            RobotStatus::Lost => BodyStatus::LOST,
        },
        position: point(sensing.position),
        heading: sensing.heading as f32,
        battery: sensing.battery as f32,
        ..Default::default()
    };
    if let Some(last) = sensing.last_suppression {
        entry.last_attempt_tick = last.tick as u64;
        entry.last_attempt_fire = last.fire;
        entry.last_attempt = match last.result {
            AttemptResult::Success => AttemptOutcome::SUCCESS,
            AttemptResult::Failure => AttemptOutcome::FAILURE,
            AttemptResult::CrowdedOut => AttemptOutcome::CROWDED_OUT,
            AttemptResult::Refused => AttemptOutcome::REFUSED,
        };
    }
    let mut seen: Vec<_> = sensing.fires.iter().collect();
    seen.sort_by(|a, b| a.distance.total_cmp(&b.distance).then(a.fire.cmp(&b.fire)));
    for (slot, fire) in entry.fires.iter_mut().zip(seen) {
        *slot = FireSeen {
            id: fire.fire,
            fire_type: fire.fire_type as u32,
            position: point(fire.position),
            intensity: fire.intensity as f32,
            radius: fire.radius as f32,
        };
        entry.n_fires += 1;
    }
    entry
}

/// A fire as it is, for the observers' truth.
pub fn fire_truth(fire: &world::Fire) -> FireTruth {
    FireTruth {
        id: fire.id,
        fire_type: fire.fire_type as u32,
        position: point(fire.position),
        intensity: fire.intensity as f32,
        radius: fire.radius as f32,
    }
}

/// The command a robot's report asks for.
pub fn command(report: &RobotReport) -> RobotCommand {
    RobotCommand {
        robot: report.meta.sender,
        velocity: world::Point::new(report.velocity.x as f64, report.velocity.y as f64),
        suppress: (report.suppress != NONE).then_some(report.suppress),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{Limits, MAX_SEEN_FIRES, Validate};

    #[test]
    fn the_paper_map_and_frames_pass_the_bus_validation() {
        let scenario = Scenario::paper().unwrap();
        let map = world_map(&scenario);
        let limits = Limits {
            robots: scenario.fleet().count,
        };
        let mut stamped = map;
        stamped.meta.schema = bus::SCHEMA_VERSION;
        assert_eq!(stamped.validate(&limits), Ok(()));
        assert_eq!(map.n_walls as usize, scenario.obstacles().len());

        let world = world::World::new(&scenario);
        for robot in world.robots() {
            let sensing = world.sense(robot.id).unwrap();
            let entry = sense_entry(robot.robot_type, &sensing);
            assert_eq!(entry.validate(&limits), Ok(()));
            assert_eq!(
                entry.n_fires as usize,
                sensing.fires.len().min(MAX_SEEN_FIRES)
            );
        }
    }

    #[test]
    fn a_report_becomes_a_command() {
        let report = RobotReport {
            meta: bus::Meta {
                sender: 4,
                ..Default::default()
            },
            velocity: Point { x: 1.0, y: -0.5 },
            suppress: 9,
            ..Default::default()
        };
        let c = command(&report);
        assert_eq!((c.robot, c.suppress), (4, Some(9)));
        assert_eq!(c.velocity, world::Point::new(1.0, -0.5));
        let idle = RobotReport {
            suppress: NONE,
            ..report
        };
        assert_eq!(command(&idle).suppress, None);
    }
}

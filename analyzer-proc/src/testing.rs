//! Fixtures of the unit tests: the paper's arena, a two-type configuration, and reports.

use bus::{
    AssignmentHeader, AttemptOutcome, FireSeen, Meta, NONE, ReportKind, RobotKind, RobotOrder,
    RobotReport, SCHEMA_VERSION, Wall, WorldMap,
};

use crate::{Analyzer, AnalyzerConfig};

pub(crate) const ROBOTS: u32 = 20;

pub(crate) fn kinds() -> [RobotKind; 2] {
    [
        // "water": slow, short-sighted.
        RobotKind {
            radius: 0.4,
            speed_limit: 1.2,
            sensor_range: 25.0,
            suppress_range: 2.5,
            battery_capacity: 300.0,
            drain_per_metre: 1.0,
            drain_per_suppress: 0.3,
            reserved: 0.0,
        },
        // "scout": fast, long-sighted.
        RobotKind {
            radius: 0.3,
            speed_limit: 2.0,
            sensor_range: 65.0,
            suppress_range: 2.0,
            battery_capacity: 250.0,
            drain_per_metre: 0.5,
            drain_per_suppress: 0.3,
            reserved: 0.0,
        },
    ]
}

/// A wall from one end to the other.
pub(crate) type WallEnds = ((f32, f32), (f32, f32));

/// The paper's arena (100 m × 80 m) with the given walls.
pub(crate) fn world_map(walls: &[WallEnds]) -> WorldMap {
    let mut map = WorldMap {
        dt: 0.5,
        width: 100.0,
        height: 80.0,
        robots: ROBOTS,
        ticks: 2000,
        n_walls: walls.len() as u32,
        n_kinds: 2,
        n_fire_types: 2,
        ..WorldMap::default()
    };
    map.meta.schema = SCHEMA_VERSION;
    for (slot, &(a, b)) in map.walls.iter_mut().zip(walls) {
        *slot = Wall {
            a: bus::Point { x: a.0, y: a.1 },
            b: bus::Point { x: b.0, y: b.1 },
        };
    }
    map.kinds[..2].copy_from_slice(&kinds());
    map
}

/// The paper's wall across the middle.
pub(crate) fn paper_map() -> WorldMap {
    world_map(&[((50.0, 20.0), (50.0, 60.0))])
}

pub(crate) const CONFIG: &str = r#"{
    "epoch_ticks": 10,
    "fire_types": [
        { "name": "brush", "danger": 0.3, "crews": 12, "growth": 0.024 },
        { "name": "fuel", "danger": 0.7, "crews": 10, "growth": 0.02 }
    ],
    "robot_types": [
        { "name": "water", "prior": [0.7, 0.6] },
        { "name": "scout", "prior": [0.3, 0.3] }
    ],
    "suppression": { "step": 0.001, "out_below": 0.02 }
}"#;

pub(crate) fn config() -> AnalyzerConfig {
    AnalyzerConfig::from_json(CONFIG, "test.json").unwrap()
}

pub(crate) fn analyzer() -> Analyzer {
    Analyzer::new(config(), &paper_map()).unwrap()
}

pub(crate) fn report(robot: u32, tick: u64, kind: u32, at: (f32, f32)) -> RobotReport {
    RobotReport {
        meta: Meta {
            schema: SCHEMA_VERSION,
            sender: robot,
            seq: tick + 1,
            sent_ns: 1_000_000 * (tick + 1) + u64::from(robot),
        },
        tick,
        kind: ReportKind::TICK,
        robot_kind: kind,
        position: bus::Point { x: at.0, y: at.1 },
        battery: kinds()[kind as usize].battery_capacity,
        heartbeat: tick + 1,
        suppress: NONE,
        target: NONE,
        last_attempt_fire: NONE,
        ..RobotReport::default()
    }
}

pub(crate) fn seeing(
    mut r: RobotReport,
    fire: u32,
    fire_type: u32,
    at: (f32, f32),
    intensity: f32,
) -> RobotReport {
    let slot = r.n_detections as usize;
    r.detections[slot] = FireSeen {
        id: fire,
        fire_type,
        position: bus::Point { x: at.0, y: at.1 },
        intensity,
        radius: 6.0 * intensity.sqrt(),
    };
    r.n_detections += 1;
    r
}

pub(crate) fn attempt(
    mut r: RobotReport,
    fire: u32,
    tick: u64,
    outcome: AttemptOutcome,
) -> RobotReport {
    r.last_attempt = outcome;
    r.last_attempt_fire = fire;
    r.last_attempt_tick = tick;
    r
}

pub(crate) fn stamped(mut header: bus::ProblemHeader) -> bus::ProblemHeader {
    header.meta.schema = SCHEMA_VERSION;
    header
}

pub(crate) fn assignment_for(
    header: &bus::ProblemHeader,
    orders: &[(u32, u32)],
) -> (AssignmentHeader, Vec<RobotOrder>) {
    let mut a = AssignmentHeader {
        epoch: header.epoch,
        tick: header.tick,
        n_goals: header.n_goals,
        goals: header.goals,
        ..AssignmentHeader::default()
    };
    a.meta.schema = SCHEMA_VERSION;
    let mut slice = vec![RobotOrder::default(); ROBOTS as usize];
    for &(robot, goal) in orders {
        slice[robot as usize] = RobotOrder { goal };
    }
    (a, slice)
}

pub(crate) const FIRE: (f32, f32) = (40.0, 40.0);

/// Robots of type 0 at the given places, one threat of fuel at FIRE.
pub(crate) fn scene(robots: &[((f32, f32), f32)]) -> Analyzer {
    let mut a = analyzer();
    for (id, &(at, battery)) in robots.iter().enumerate() {
        let mut r = report(id as u32, 0, 0, at);
        r.battery = battery;
        if id == 0 {
            r = seeing(r, 7, 1, FIRE, 0.4);
        }
        a.observe(&r).unwrap();
    }
    a.end_of_tick(0);
    a
}

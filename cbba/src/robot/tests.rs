//! Robots' CBBA with the Analyzer's model, messages through the wire format and its
//! validation: specialists take the fires of their type within capacity, a dead robot's slot
//! is re-bid, fires spread hop by hop under a limited range, a fire seen out releases its crew.

use std::sync::Arc;

use bus::{
    AttemptOutcome, BodyStatus, FireSeen, Limits, RobotKind, SCHEMA_VERSION, Validate, WorldMap,
};
use nav::{GridSpec, Map, OccupancyGrid, Point};

use super::*;
use crate::audit;

const CONFIG: &str = r#"{
    "epoch_ticks": 10,
    "fire_types": [
        { "name": "brush", "danger": 0.3, "crews": 2, "growth": 0.02 },
        { "name": "fuel", "danger": 0.7, "crews": 2, "growth": 0.02 }
    ],
    "robot_types": [
        { "name": "water", "prior": [0.8, 0.2] },
        { "name": "foam", "prior": [0.2, 0.8] }
    ],
    "suppression": { "step": 0.001, "out_below": 0.02 }
}"#;

fn kind(sensor_range: f32) -> RobotKind {
    RobotKind {
        radius: 0.4,
        speed_limit: 1.0,
        sensor_range,
        suppress_range: 2.5,
        battery_capacity: 300.0,
        drain_per_metre: 1.0,
        drain_per_suppress: 0.3,
        reserved: 0.0,
    }
}

fn world_map(robots: u32, sensor_range: f32) -> WorldMap {
    let mut map = WorldMap {
        dt: 0.5,
        width: 100.0,
        height: 80.0,
        robots,
        ticks: 1000,
        n_kinds: 2,
        n_fire_types: 2,
        ..WorldMap::default()
    };
    map.meta.schema = SCHEMA_VERSION;
    map.kinds[0] = kind(sensor_range);
    map.kinds[1] = kind(sensor_range);
    map
}

fn fire(id: u32, fire_type: u32, at: Point) -> FireSeen {
    FireSeen {
        id,
        fire_type,
        position: bus::Point::new(at.x, at.y),
        intensity: 0.4,
        radius: 2.0,
    }
}

/// Robots on a map, exchanging their messages through the bus types every round.
struct Swarm {
    planners: Vec<RobotPlanner>,
    positions: Vec<Point>,
    status: Vec<BodyStatus>,
    fires: Vec<FireSeen>,
    sensor_range: f64,
    inbox: Vec<Heard>,
    tick: u64,
    decisions: Vec<Decision>,
}

impl Swarm {
    /// Robots at `positions` of kinds `kinds`, seeing fires within `sensor_range`.
    fn new(kinds: &[u32], positions: &[Point], sensor_range: f32, settings: Settings) -> Self {
        let n = kinds.len() as u32;
        let map = world_map(n, sensor_range);
        let config = analyzer_proc::AnalyzerConfig::from_json(CONFIG, "test.json").unwrap();
        let grid = Arc::new(
            OccupancyGrid::new(
                Map {
                    width: 100.0,
                    height: 80.0,
                    obstacles: Vec::new(),
                },
                GridSpec::for_radius(0.4),
            )
            .unwrap(),
        );
        let planners = kinds
            .iter()
            .enumerate()
            .map(|(i, &k)| {
                RobotPlanner::new(i as u32, k, &map, config.clone(), grid.clone(), settings)
                    .unwrap()
            })
            .collect();
        Self {
            planners,
            positions: positions.to_vec(),
            status: vec![BodyStatus::ACTIVE; kinds.len()],
            fires: Vec::new(),
            sensor_range: f64::from(sensor_range),
            inbox: Vec::new(),
            tick: 0,
            decisions: Vec::new(),
        }
    }

    fn round(&mut self) {
        let peers: Vec<Peer> = (0..self.planners.len())
            .map(|i| Peer {
                id: i as u32,
                position: self.positions[i],
                status: self.status[i],
            })
            .collect();
        let limits = Limits {
            robots: self.planners.len() as u32,
        };
        let mut outbox = Vec::new();
        self.decisions.clear();
        for (i, p) in self.planners.iter_mut().enumerate() {
            if self.status[i] == BodyStatus::LOST {
                continue;
            }
            let here = self.positions[i];
            let seen: Vec<FireSeen> = self
                .fires
                .iter()
                .filter(|f| {
                    let d =
                        (f64::from(f.position.x) - here.x).hypot(f64::from(f.position.y) - here.y);
                    d <= self.sensor_range
                })
                .copied()
                .collect();
            let body = Body {
                position: here,
                battery: 300.0,
                status: self.status[i],
                fires: &seen,
                last_attempt: AttemptOutcome::NONE,
                last_attempt_fire: 0,
                last_attempt_tick: 0,
            };
            let d = p.round(self.tick, &body, &peers, &self.inbox);
            self.decisions.push(d);
            let mut out = p.message(self.tick, d.heard);
            out.header.meta.schema = SCHEMA_VERSION;
            out.header.meta.sender = i as u32;
            assert_eq!(out.header.validate(&limits), Ok(()), "robot {i}'s message");
            outbox.push(Heard::from_wire(&out.header, &out.stamps));
        }
        self.inbox = outbox;
        self.tick += 1;
    }

    fn audit(&self) -> audit::Audit {
        audit(
            self.planners
                .iter()
                .zip(&self.status)
                .filter(|(_, s)| **s != BodyStatus::LOST)
                .map(|(p, _)| (p.id(), p.agent().claims().iter().map(|(t, c)| (*t, *c)))),
        )
    }

    /// The fire each robot works on.
    fn targets(&self) -> Vec<Option<u32>> {
        self.planners
            .iter()
            .map(|p| p.agent().path().first().map(|t| t.goal))
            .collect()
    }

    fn run_until_agreed(&mut self, limit: usize) -> usize {
        for r in 1..=limit {
            self.round();
            if self.audit().agreed {
                return r;
            }
        }
        panic!("no agreement in {limit} rounds");
    }
}

const BRUSH: u32 = 1;
const FUEL: u32 = 2;

fn two_fires() -> Vec<FireSeen> {
    vec![
        fire(BRUSH, 0, Point::new(20.0, 40.0)),
        fire(FUEL, 1, Point::new(80.0, 40.0)),
    ]
}

/// Three water robots (kind 0) and three foam robots (kind 1) in the middle.
fn six() -> (Vec<u32>, Vec<Point>) {
    let kinds = vec![0, 0, 0, 1, 1, 1];
    let positions = (0..6).map(|i| Point::new(45.0 + i as f64, 40.0)).collect();
    (kinds, positions)
}

#[test]
fn specialists_take_their_fires_within_capacity() {
    let (kinds, positions) = six();
    let mut swarm = Swarm::new(&kinds, &positions, 200.0, Settings::default());
    swarm.fires = two_fires();
    let rounds = swarm.run_until_agreed(20);
    // Four slot tasks and a complete graph: within N_t · D + 1 rounds.
    assert!(rounds <= 4 + 1, "{rounds} rounds");
    assert_eq!(swarm.audit().conflicts, 0);
    let targets = swarm.targets();
    let on = |fire| targets.iter().filter(|t| **t == Some(fire)).count();
    assert_eq!(on(BRUSH), 2, "{targets:?}");
    assert_eq!(on(FUEL), 2, "{targets:?}");
    for (i, t) in targets.iter().enumerate() {
        match t {
            Some(BRUSH) => assert_eq!(kinds[i], 0, "robot {i} is no water robot"),
            Some(FUEL) => assert_eq!(kinds[i], 1, "robot {i} is no foam robot"),
            _ => {}
        }
    }
    // The decision names the fire and where it is.
    let d = swarm.decisions[targets.iter().position(|t| *t == Some(FUEL)).unwrap()];
    assert_eq!(d.target, Some((FUEL, Point::new(80.0, 40.0))));
    assert_eq!(d.heard, 5);
}

#[test]
fn a_dead_robots_slot_is_rebid_by_a_spare() {
    let (kinds, positions) = six();
    let mut swarm = Swarm::new(&kinds, &positions, 200.0, Settings::default());
    swarm.fires = two_fires();
    swarm.run_until_agreed(20);
    let targets = swarm.targets();
    let dead = targets.iter().position(|t| *t == Some(FUEL)).unwrap();
    let spare = (3..6)
        .find(|&i| targets[i].is_none())
        .expect("an idle foam robot");
    swarm.status[dead] = BodyStatus::LOST;
    swarm.run_until_agreed(20);
    let after = swarm.targets();
    assert_eq!(after[spare], Some(FUEL), "{after:?}");
    for p in swarm.planners.iter().filter(|p| p.id() != dead as u32) {
        assert!(
            p.agent()
                .claims()
                .values()
                .all(|c| c.winner != Some(dead as u32)),
            "robot {} still believes the dead robot {dead} holds a slot",
            p.id()
        );
    }
}

#[test]
fn a_fire_spreads_hop_by_hop_under_a_limited_range() {
    // Eight robots 10 m apart on a line, radios reaching 12 m; only robot 0 sees the fire.
    let kinds = vec![0; 8];
    let positions: Vec<Point> = (0..8)
        .map(|i| Point::new(10.0 + 10.0 * i as f64, 40.0))
        .collect();
    let settings = Settings {
        comm_range: Some(12.0),
        ..Settings::default()
    };
    let mut swarm = Swarm::new(&kinds, &positions, 5.0, settings);
    swarm.fires = vec![fire(BRUSH, 0, Point::new(10.0, 44.0))];
    for hop in 0..8 {
        swarm.round();
        for (i, p) in swarm.planners.iter().enumerate() {
            assert_eq!(
                p.goals().get(BRUSH).is_some(),
                i <= hop,
                "round {hop}: robot {i}"
            );
        }
    }
    swarm.run_until_agreed(2 * 8 + 1);
    let targets = swarm.targets();
    assert_eq!(targets.iter().filter(|t| t.is_some()).count(), 2);
    // The two nearest to the fire get its two slots.
    assert_eq!(&targets[..2], &[Some(BRUSH), Some(BRUSH)]);
}

#[test]
fn a_fire_seen_out_releases_its_crew_everywhere() {
    let (kinds, positions) = six();
    let mut swarm = Swarm::new(&kinds, &positions, 200.0, Settings::default());
    swarm.fires = two_fires();
    swarm.run_until_agreed(20);
    swarm.fires.retain(|f| f.id != BRUSH);
    swarm.round();
    swarm.round();
    for p in &swarm.planners {
        assert!(p.goals().get(BRUSH).is_some_and(|f| f.out));
        assert!(p.agent().claims().keys().all(|t| t.goal != BRUSH));
    }
    assert!(swarm.targets().iter().all(|t| *t != Some(BRUSH)));
}

#[test]
fn a_robot_learns_its_quality_from_its_own_outcomes_once_per_attempt() {
    let (kinds, positions) = six();
    let mut swarm = Swarm::new(&kinds, &positions, 200.0, Settings::default());
    swarm.fires = two_fires();
    swarm.round();
    let p = &mut swarm.planners[0];
    let before = p.quality().estimate(0, 1);
    let seen = two_fires();
    let failed = |tick| Body {
        position: Point::new(45.0, 40.0),
        battery: 300.0,
        status: BodyStatus::ACTIVE,
        fires: &seen,
        last_attempt: AttemptOutcome::FAILURE,
        last_attempt_fire: FUEL,
        last_attempt_tick: tick,
    };
    p.round(1, &failed(0), &[], &[]);
    p.round(2, &failed(0), &[], &[]);
    p.round(3, &failed(2), &[], &[]);
    assert_eq!(p.quality().counts(0, 1), (0, 2));
    assert!(p.quality().estimate(0, 1) < before);
}

//! Closed-loop tests: a small world in the test integrates position += velocity · dt, senses
//! fires within range and line of sight, and shrinks fires under suppression.

use super::*;
use nav::Segment;

const DT: f64 = 0.1;

fn params() -> RobotParams {
    RobotParams {
        radius: 0.3,
        max_speed: 1.0,
        sensor_range: 8.0,
        suppression_range: 3.0,
        dt: DT,
    }
}

fn wall_map() -> Map {
    Map {
        width: 40.0,
        height: 40.0,
        obstacles: vec![Segment {
            a: Point::new(20.0, 5.0),
            b: Point::new(20.0, 35.0),
        }],
    }
}

fn open_map() -> Map {
    Map {
        width: 40.0,
        height: 40.0,
        obstacles: vec![],
    }
}

#[derive(Debug, Clone, Copy)]
struct Fire {
    id: u32,
    position: Point,
    intensity: f64,
    /// Burning area; suppression range counts from its edge, as in the real world.
    radius: f64,
}

/// The world of the test: one robot, some fires, exact motion.
struct World {
    map: Map,
    robot: Point,
    battery: f64,
    fires: Vec<Fire>,
    tick: u64,
    /// Intensity removed per second of suppression.
    suppression_rate: f64,
    closest_approach: f64,
    /// Round positions to f32, as the bus does.
    single_precision: bool,
}

impl World {
    fn new(map: Map, robot: Point, fires: &[(u32, Point)]) -> Self {
        let fires = fires
            .iter()
            .map(|&(id, position)| Fire {
                id,
                position,
                intensity: 1.0,
                radius: 0.0,
            })
            .collect();
        Self {
            map,
            robot,
            battery: 1.0,
            fires,
            tick: 0,
            suppression_rate: 0.5,
            closest_approach: f64::INFINITY,
            single_precision: false,
        }
    }

    fn sense(&self) -> Sensing {
        let range = params().sensor_range;
        let fires = self
            .fires
            .iter()
            .filter(|f| {
                distance(self.robot, f.position) <= range
                    && self.map.line_of_sight(self.robot, f.position)
            })
            .map(|f| FireSeen {
                id: f.id,
                position: f.position,
                intensity: f.intensity,
                radius: f.radius,
                fire_type: 1,
            })
            .collect();
        Sensing {
            tick: self.tick,
            position: self.robot,
            heading: 0.0,
            battery: self.battery,
            fires,
        }
    }

    /// Applies a command; the move must respect the speed limit and keep off every wall.
    fn apply(&mut self, command: &Command) {
        let Point { x: vx, y: vy } = command.velocity;
        let speed = vx.hypot(vy);
        assert!(
            speed <= params().max_speed + 1e-9,
            "speed {speed} at tick {}",
            self.tick
        );
        let next = Point::new(self.robot.x + vx * DT, self.robot.y + vy * DT);
        let step = Segment::new(self.robot, next);
        for s in &self.map.obstacles {
            assert!(!step.intersects(s), "crossed {s:?} at tick {}", self.tick);
            let d = step.distance_to_segment(s);
            assert!(
                d >= params().radius - 1e-9,
                "grazed {s:?} ({d} m) at tick {}",
                self.tick
            );
        }
        self.robot = if self.single_precision {
            Point::new(f64::from(next.x as f32), f64::from(next.y as f32))
        } else {
            next
        };
        if let Some(id) = command.suppress {
            let range = params().suppression_range;
            let fire = self
                .fires
                .iter_mut()
                .find(|f| f.id == id)
                .expect("suppressing a fire that exists");
            assert!(
                distance(self.robot, fire.position)
                    <= fire.radius + range + params().max_speed * DT
            );
            fire.intensity -= self.suppression_rate * DT;
        }
        for f in &self.fires {
            self.closest_approach = self.closest_approach.min(distance(self.robot, f.position));
        }
        self.fires.retain(|f| f.intensity > 0.0);
        self.tick += 1;
    }

    /// Runs until `done` or `ticks`; returns the commands issued.
    fn run(
        &mut self,
        c: &mut Controller,
        order: Order,
        ticks: usize,
        mut done: impl FnMut(&World) -> bool,
    ) -> Vec<Command> {
        let mut log = Vec::new();
        for _ in 0..ticks {
            if done(self) {
                break;
            }
            let command = c.tick(&self.sense(), &order).unwrap();
            self.apply(&command);
            log.push(command);
        }
        log
    }
}

fn controller(map: Map, robot_id: u32, seed: u64) -> Controller {
    Controller::new(map, params(), ControllerConfig::default(), robot_id, seed).unwrap()
}

#[test]
fn planner_goal_behind_a_wall_is_reached_and_extinguished() {
    let fire = (7, Point::new(30.0, 20.0));
    let mut world = World::new(wall_map(), Point::new(10.0, 20.0), &[fire]);
    let mut c = controller(wall_map(), 0, 1);
    let order = Order::Goal {
        epoch: 3,
        fire: 7,
        position: fire.1,
    };
    let log = world.run(&mut c, order, 2000, |w| w.fires.is_empty());
    assert!(
        world.fires.is_empty(),
        "fire still burning after {} ticks at {:?}",
        log.len(),
        world.robot
    );
    assert_eq!(log.first().map(|c| c.status), Some(Status::Travelling));
    assert!(
        log.iter()
            .any(|c| c.status == Status::Suppressing && c.suppress == Some(7))
    );
    assert!(log.iter().all(|c| c.target == Some(7)));
    // It stopped at the standoff distance instead of driving into the fire.
    let standoff = 0.7 * params().suppression_range;
    assert!(
        world.closest_approach >= standoff - 1e-9,
        "came within {} m",
        world.closest_approach
    );
    // One plan for the whole trip (the world never blocked it).
    assert_eq!(c.navigator().plans(), 1);
    // With the fire gone from view, it forgets the goal and explores.
    let next = c.tick(&world.sense(), &order).unwrap();
    assert_eq!(
        (next.status, next.target, next.suppress),
        (Status::Exploring, None, None)
    );
    assert_eq!(c.remembered_fires().count(), 0);
}

#[test]
fn a_wide_fire_is_worked_from_outside_its_edge() {
    let fire = (7, Point::new(30.0, 20.0));
    let mut world = World::new(open_map(), Point::new(5.0, 20.0), &[fire]);
    world.fires[0].radius = 4.0;
    let mut c = controller(open_map(), 0, 1);
    let order = Order::Nearest;
    let log = world.run(&mut c, order, 3000, |w| w.fires.is_empty());
    assert!(
        world.fires.is_empty(),
        "still burning after {} ticks",
        log.len()
    );
    // It stood outside the burning disc (standoff from the edge), never inside it.
    assert!(
        world.closest_approach >= 4.0 + 0.7 * params().suppression_range - 1e-9,
        "came within {} m of the centre",
        world.closest_approach
    );
    // And it suppressed from out there: the reach counts from the fire's edge.
    assert!(log.iter().any(|c| c.suppress == Some(7)));
}

#[test]
fn single_precision_positions_do_not_cause_replanning_churn() {
    let fire = (7, Point::new(30.0, 20.0));
    let mut world = World::new(wall_map(), Point::new(10.0, 20.0), &[fire]);
    world.single_precision = true;
    world.suppression_rate = 0.05; // a long suppression phase at the standoff ring
    let mut c = controller(wall_map(), 0, 1);
    let order = Order::Goal {
        epoch: 0,
        fire: 7,
        position: fire.1,
    };
    let log = world.run(&mut c, order, 3000, |w| w.fires.is_empty());
    assert!(world.fires.is_empty());
    let suppressing = log
        .iter()
        .filter(|c| c.status == Status::Suppressing)
        .count();
    assert!(suppressing > 150, "{suppressing}");
    assert!(
        c.navigator().plans() <= 2,
        "{} plans",
        c.navigator().plans()
    );
    let moving_while_suppressing = log
        .iter()
        .filter(|c| c.status == Status::Suppressing && c.velocity != Point::new(0.0, 0.0))
        .count();
    assert!(
        moving_while_suppressing <= 10,
        "{moving_while_suppressing} micro-moves"
    );
}

#[test]
fn nearest_policy_discovers_reaches_and_suppresses_fires() {
    let fires = [(1, Point::new(30.0, 30.0)), (2, Point::new(32.0, 8.0))];
    let mut world = World::new(wall_map(), Point::new(5.0, 5.0), &fires);
    let mut c = controller(wall_map(), 3, 42);
    let log = world.run(&mut c, Order::Nearest, 20_000, |w| w.fires.is_empty());
    assert!(
        world.fires.is_empty(),
        "fires left {:?} after {} ticks",
        world.fires,
        log.len()
    );
    assert!(log.iter().any(|c| c.status == Status::Exploring));
    for id in [1, 2] {
        assert!(
            log.iter()
                .any(|c| c.suppress == Some(id) && c.target == Some(id))
        );
    }
}

#[test]
fn nearest_means_nearest_by_path_not_through_walls() {
    let here = Point::new(18.0, 20.0);
    let behind_wall = Point::new(22.0, 20.0); // 4 m straight, ~30 m around the wall
    let in_the_open = Point::new(12.0, 20.0); // 6 m, clear
    let fires = vec![
        FireSeen {
            id: 1,
            position: behind_wall,
            intensity: 1.0,
            radius: 0.0,
            fire_type: 0,
        },
        FireSeen {
            id: 2,
            position: in_the_open,
            intensity: 1.0,
            radius: 0.0,
            fire_type: 0,
        },
    ];
    let sensing = Sensing {
        tick: 0,
        position: here,
        heading: 0.0,
        battery: 1.0,
        fires,
    };
    let mut c = controller(wall_map(), 0, 0);
    assert_eq!(c.tick(&sensing, &Order::Nearest).unwrap().target, Some(2));
    // With no wall, the straight-line nearest is also the nearest by path.
    let mut c = controller(open_map(), 0, 0);
    assert_eq!(c.tick(&sensing, &Order::Nearest).unwrap().target, Some(1));
}

#[test]
fn nearest_switches_to_a_newly_found_nearer_fire_but_not_while_suppressing() {
    let mut c = controller(open_map(), 0, 0);
    let far = FireSeen {
        id: 1,
        position: Point::new(30.0, 10.0),
        intensity: 1.0,
        radius: 0.0,
        fire_type: 0,
    };
    let near = FireSeen {
        id: 2,
        position: Point::new(12.0, 10.0),
        intensity: 1.0,
        radius: 0.0,
        fire_type: 0,
    };
    let at = |tick, position, fires: Vec<FireSeen>| Sensing {
        tick,
        position,
        heading: 0.0,
        battery: 1.0,
        fires,
    };
    // The far fire is in view of a long-range sensing (built by hand), then the near one appears.
    assert_eq!(
        c.tick(&at(0, Point::new(10.0, 10.0), vec![far]), &Order::Nearest)
            .unwrap()
            .target,
        Some(1)
    );
    assert_eq!(
        c.tick(&at(1, Point::new(10.1, 10.0), vec![near]), &Order::Nearest)
            .unwrap()
            .target,
        Some(2)
    );
    // Suppressing fire 2; a nearer-looking fire 3 appearing does not pull it away.
    let other = FireSeen {
        id: 3,
        position: Point::new(10.0, 12.5),
        intensity: 1.0,
        radius: 0.0,
        fire_type: 0,
    };
    let cmd = c
        .tick(&at(2, Point::new(10.5, 10.0), vec![near]), &Order::Nearest)
        .unwrap();
    assert_eq!(
        (cmd.target, cmd.suppress, cmd.status),
        (Some(2), Some(2), Status::Suppressing)
    );
    let cmd = c
        .tick(
            &at(3, Point::new(10.5, 10.0), vec![near, other]),
            &Order::Nearest,
        )
        .unwrap();
    assert_eq!(cmd.target, Some(2));
}

#[test]
fn memory_keeps_fires_out_of_view_and_drops_those_that_are_gone() {
    let mut c = controller(wall_map(), 0, 0);
    let fire = FireSeen {
        id: 9,
        position: Point::new(15.0, 10.0),
        intensity: 1.0,
        radius: 0.0,
        fire_type: 2,
    };
    let at = |tick, position, fires: Vec<FireSeen>| Sensing {
        tick,
        position,
        heading: 0.0,
        battery: 1.0,
        fires,
    };
    c.tick(&at(0, Point::new(10.0, 10.0), vec![fire]), &Order::Nearest)
        .unwrap();
    assert_eq!(
        c.remembered_fires()
            .map(|(id, f)| (id, f.fire_type))
            .collect::<Vec<_>>(),
        vec![(9, 2)]
    );
    // Out of sensor range: still remembered, still the target.
    let cmd = c
        .tick(&at(1, Point::new(3.0, 3.0), vec![]), &Order::Nearest)
        .unwrap();
    assert_eq!(cmd.target, Some(9));
    // Within range but behind the wall: cannot tell, keeps it.
    c.tick(&at(2, Point::new(22.0, 10.0), vec![]), &Order::Nearest)
        .unwrap();
    assert_eq!(c.remembered_fires().count(), 1);
    // In clear view within range and not seen: it is gone.
    let cmd = c
        .tick(&at(3, Point::new(12.0, 10.0), vec![]), &Order::Nearest)
        .unwrap();
    assert_eq!(c.remembered_fires().count(), 0);
    assert_eq!((cmd.target, cmd.status), (None, Status::Exploring));
    // A planner still ordering that fire is not followed blindly.
    let order = Order::Goal {
        epoch: 1,
        fire: 9,
        position: Point::new(15.0, 10.0),
    };
    let cmd = c
        .tick(&at(4, Point::new(12.0, 10.0), vec![]), &order)
        .unwrap();
    assert_eq!((cmd.target, cmd.status), (None, Status::Exploring));
}

fn patrol_trace(robot_id: u32, seed: u64, ticks: usize) -> Vec<Point> {
    let mut world = World::new(wall_map(), Point::new(5.0, 5.0), &[]);
    let mut c = controller(wall_map(), robot_id, seed);
    let mut trace = Vec::with_capacity(ticks);
    for _ in 0..ticks {
        let cmd = c.tick(&world.sense(), &Order::None { epoch: 0 }).unwrap();
        assert_eq!(cmd.status, Status::Exploring);
        world.apply(&cmd);
        trace.push(world.robot);
    }
    trace
}

#[test]
fn exploration_is_deterministic_per_seed_and_robot() {
    let a = patrol_trace(4, 99, 3000);
    assert_eq!(a, patrol_trace(4, 99, 3000));
    assert_ne!(a, patrol_trace(5, 99, 3000));
    assert_ne!(a, patrol_trace(4, 100, 3000));
}

#[test]
fn exploration_covers_the_arena() {
    // 40 m arena, 8 m sectors: 25 sectors. At 0.1 m per tick a sweep is a few thousand ticks.
    let trace = patrol_trace(0, 5, 12_000);
    let quadrant = |p: &Point| usize::from(p.x >= 20.0) + 2 * usize::from(p.y >= 20.0);
    let first_visit: Vec<Option<usize>> = (0..4)
        .map(|q| trace.iter().position(|p| quadrant(p) == q))
        .collect();
    assert!(
        first_visit.iter().all(Option::is_some),
        "quadrants reached at {first_visit:?}"
    );
    let mut seen = [[false; 5]; 5];
    for p in &trace {
        seen[((p.y / 8.0) as usize).min(4)][((p.x / 8.0) as usize).min(4)] = true;
    }
    let covered = seen.iter().flatten().filter(|&&s| s).count();
    assert!(covered >= 24, "only {covered} of 25 sectors visited");
}

#[test]
fn depleted_battery_stops_the_robot() {
    let mut world = World::new(
        open_map(),
        Point::new(10.0, 10.0),
        &[(1, Point::new(14.0, 10.0))],
    );
    world.battery = 0.01;
    let mut c = controller(open_map(), 0, 0);
    let cmd = c.tick(&world.sense(), &Order::Nearest).unwrap();
    assert_eq!(
        cmd,
        Command {
            velocity: Point::new(0.0, 0.0),
            suppress: None,
            target: None,
            status: Status::Depleted
        }
    );
    assert_eq!(c.status(), Status::Depleted);
}

#[test]
fn unreachable_goal_is_reported_and_the_robot_holds() {
    let mut map = open_map();
    map.obstacles.extend(Segment::rectangle(
        Point::new(25.0, 25.0),
        Point::new(35.0, 35.0),
    ));
    let mut world = World::new(
        map.clone(),
        Point::new(5.0, 5.0),
        &[(4, Point::new(30.0, 30.0))],
    );
    let mut c = controller(map, 0, 0);
    let order = Order::Goal {
        epoch: 0,
        fire: 4,
        position: Point::new(30.0, 30.0),
    };
    let log = world.run(&mut c, order, 5, |_| false);
    for cmd in log {
        assert_eq!(
            (cmd.status, cmd.target, cmd.velocity),
            (Status::Unreachable, Some(4), Point::new(0.0, 0.0))
        );
    }
    // Under the nearest policy the enclosed fire is skipped and the robot explores.
    let seen = Sensing {
        fires: vec![FireSeen {
            id: 4,
            position: Point::new(30.0, 30.0),
            intensity: 1.0,
            radius: 0.0,
            fire_type: 0,
        }],
        ..world.sense()
    };
    let cmd = c.tick(&seen, &Order::Nearest).unwrap();
    assert_eq!((cmd.status, cmd.target), (Status::Exploring, None));
}

#[test]
fn orders_from_older_epochs_are_ignored() {
    let mut c = controller(open_map(), 0, 0);
    let sensing = Sensing {
        tick: 0,
        position: Point::new(5.0, 5.0),
        heading: 0.0,
        battery: 1.0,
        fires: vec![],
    };
    let newer = Order::Goal {
        epoch: 5,
        fire: 1,
        position: Point::new(20.0, 20.0),
    };
    assert_eq!(c.tick(&sensing, &newer).unwrap().target, Some(1));
    let older = Order::Goal {
        epoch: 4,
        fire: 2,
        position: Point::new(30.0, 30.0),
    };
    assert_eq!(c.tick(&sensing, &older).unwrap().target, Some(1));
    assert_eq!(c.order(), newer);
    let cleared = Order::None { epoch: 6 };
    assert_eq!(c.tick(&sensing, &cleared).unwrap().target, None);
}

#[test]
fn malformed_inputs_name_the_field_and_leave_state_alone() {
    let mut c = controller(open_map(), 0, 0);
    let bad = Sensing {
        tick: 0,
        position: Point::new(5.0, 5.0),
        heading: 0.0,
        battery: 1.0,
        fires: vec![FireSeen {
            id: 1,
            position: Point::new(f64::NAN, 3.0),
            intensity: 1.0,
            radius: 0.0,
            fire_type: 0,
        }],
    };
    match c.tick(&bad, &Order::Nearest) {
        Err(TickError::Sensing { field, .. }) => assert_eq!(field, "fires[0].position.x"),
        other => panic!("{other:?}"),
    }
    assert_eq!(c.remembered_fires().count(), 0);
    let good = Sensing {
        fires: vec![],
        ..bad
    };
    let order = Order::Goal {
        epoch: 0,
        fire: 1,
        position: Point::new(1.0, f64::INFINITY),
    };
    assert!(matches!(
        c.tick(&good, &order),
        Err(TickError::Order { .. })
    ));
    let wrong = RobotParams {
        dt: 0.0,
        ..params()
    };
    assert!(matches!(
        Controller::new(open_map(), wrong, ControllerConfig::default(), 0, 0),
        Err(ControllerError::Setting { field: "dt", .. })
    ));
}

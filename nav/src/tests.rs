use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

const RADIUS: f64 = 0.3;
/// The paper's tick, seconds.
const DT: f64 = 0.5;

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

fn grid(map: Map) -> OccupancyGrid {
    OccupancyGrid::new(map, GridSpec::for_radius(RADIUS)).unwrap()
}

/// Every leg of the path, checked exactly against every wall: no crossing, no touching,
/// and at least the robot radius of clearance.
fn assert_path_is_safe(map: &Map, path: &Path) {
    for leg in path.waypoints.windows(2) {
        for (k, s) in map.obstacles.iter().enumerate() {
            assert!(
                !Segment::new(leg[0], leg[1]).intersects(s),
                "leg {:?}->{:?} crosses wall {k} {s:?}",
                leg[0],
                leg[1]
            );
            let d = Segment::new(leg[0], leg[1]).distance_to_segment(s);
            assert!(
                d >= RADIUS - 1e-9,
                "leg {leg:?} passes {d} m from wall {k} {s:?}"
            );
        }
    }
    for &Point { x, y } in &path.waypoints {
        assert!((0.0..=map.width).contains(&x) && (0.0..=map.height).contains(&y));
    }
    let length: f64 = path
        .waypoints
        .windows(2)
        .map(|w| distance(w[0], w[1]))
        .sum();
    assert!((length - path.length).abs() < 1e-9);
}

#[test]
fn astar_goes_around_a_wall_with_a_short_smooth_path() {
    let map = wall_map();
    let grid = grid(map.clone());
    let path = grid
        .plan(Point::new(10.0, 20.0), Point::new(30.0, 20.0))
        .unwrap();
    assert_path_is_safe(&map, &path);
    assert_eq!(path.waypoints.first(), Some(&Point::new(10.0, 20.0)));
    assert_eq!(path.waypoints.last(), Some(&Point::new(30.0, 20.0)));
    assert!(!path.start_snapped && !path.goal_snapped);
    // Around an end of the wall: no shorter than bending exactly `clearance` off the wall's tip,
    // and, once smoothed, no longer than bending at a cell centre next to that point (the grid
    // can only turn at cell centres, at most about a cell farther out).
    let (clearance, cell) = (grid.clearance(), grid.spec().cell_size);
    let via = |offset: f64| 2.0 * (10.0f64.powi(2) + (15.0 + offset).powi(2)).sqrt();
    let (lower, upper) = (via(clearance), via(clearance + cell));
    assert!(path.length >= lower - 1e-9, "{} < {lower}", path.length);
    assert!(
        path.length <= upper,
        "{} is not smooth (bound {upper})",
        path.length
    );
    assert!(path.waypoints.len() <= 8, "{:?}", path.waypoints);
    assert_eq!(
        grid.path_length(Point::new(10.0, 20.0), Point::new(30.0, 20.0))
            .unwrap(),
        path.length
    );
}

#[test]
fn random_maps_give_safe_paths() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut found = 0;
    for case in 0..150 {
        let mut obstacles = Vec::new();
        for _ in 0..rng.random_range(1..7) {
            let a = Point::new(rng.random_range(0.0..30.0), rng.random_range(0.0..30.0));
            let b = Point::new(rng.random_range(0.0..30.0), rng.random_range(0.0..30.0));
            obstacles.push(Segment { a, b });
        }
        let map = Map {
            width: 30.0,
            height: 30.0,
            obstacles,
        };
        let grid = grid(map.clone());
        let from = Point::new(rng.random_range(0.0..30.0), rng.random_range(0.0..30.0));
        let to = Point::new(rng.random_range(0.0..30.0), rng.random_range(0.0..30.0));
        match grid.plan(from, to) {
            Ok(path) => {
                found += 1;
                // Snapped legs leave an inflated wall, so they may start closer than the radius;
                // check them for crossings only.
                let first_safe = usize::from(path.start_snapped);
                let last_safe = path.waypoints.len() - usize::from(path.goal_snapped);
                let safe = Path {
                    waypoints: path.waypoints[first_safe..last_safe.max(first_safe)].to_vec(),
                    ..path.clone()
                };
                let trimmed_length = safe
                    .waypoints
                    .windows(2)
                    .map(|w| distance(w[0], w[1]))
                    .sum();
                assert_path_is_safe(
                    &map,
                    &Path {
                        length: trimmed_length,
                        ..safe
                    },
                );
                for leg in path.waypoints.windows(2) {
                    for s in &map.obstacles {
                        assert!(
                            !Segment::new(leg[0], leg[1]).intersects(s),
                            "case {case}: leg {leg:?} crosses {s:?}"
                        );
                    }
                }
                assert!(path.length >= distance(from, path.end()) - 1e-9);
            }
            Err(PlanError::Unreachable { .. } | PlanError::StartEnclosed { .. }) => {}
            Err(e) => panic!("case {case}: {e}"),
        }
    }
    assert!(found > 100, "only {found} of 150 random cases had a path");
}

#[test]
fn enclosed_goal_is_reported_unreachable() {
    let mut map = wall_map();
    map.obstacles.extend(Segment::rectangle(
        Point::new(25.0, 25.0),
        Point::new(35.0, 35.0),
    ));
    let grid = grid(map);
    let err = grid
        .plan(Point::new(5.0, 5.0), Point::new(30.0, 30.0))
        .unwrap_err();
    assert!(matches!(err, PlanError::Unreachable { .. }), "{err}");
    assert!(
        grid.path_length(Point::new(5.0, 5.0), Point::new(30.0, 30.0))
            .is_err()
    );
    // From inside the box, outside is unreachable too, but the box's inside is fine.
    assert!(
        grid.plan(Point::new(27.0, 27.0), Point::new(5.0, 5.0))
            .is_err()
    );
    assert!(
        grid.plan(Point::new(27.0, 27.0), Point::new(33.0, 33.0))
            .is_ok()
    );
}

#[test]
fn start_inside_inflated_wall_is_snapped_without_crossing() {
    let map = wall_map();
    let grid = grid(map.clone());
    let start = Point::new(19.9, 20.0); // 0.1 m from the wall, well inside its inflation
    assert!(!grid.is_free_at(start));
    let path = grid.plan(start, Point::new(5.0, 20.0)).unwrap();
    assert!(path.start_snapped);
    assert_eq!(path.waypoints[0], start);
    assert!(
        path.waypoints[1].x < 20.0,
        "snapped to the wrong side: {:?}",
        path.waypoints
    );
    for leg in path.waypoints.windows(2) {
        assert!(
            !Segment::new(leg[0], leg[1])
                .intersects(&Segment::new(Point::new(20.0, 5.0), Point::new(20.0, 35.0)))
        );
    }
    // Right on the wall's line, the robot still gets out on some side.
    assert!(
        grid.plan(Point::new(20.0, 20.0), Point::new(5.0, 20.0))
            .is_ok()
    );
}

#[test]
fn goal_inside_inflated_wall_ends_at_nearest_free_point_in_sight() {
    let map = wall_map();
    let grid = grid(map.clone());
    let goal = Point::new(20.2, 20.0); // a fire burning against the far side of the wall
    let path = grid.plan(Point::new(10.0, 20.0), goal).unwrap();
    assert!(path.goal_snapped);
    let end = path.end();
    assert!(end.x > 20.0, "ended on the wrong side of the wall: {end:?}");
    assert!(distance(end, goal) <= grid.clearance() + grid.spec().cell_size);
    assert!(map.line_of_sight(end, goal));
    assert_path_is_safe(&map, &path);
}

#[test]
fn grid_settings_that_could_graze_walls_are_rejected() {
    let spec = GridSpec {
        margin: 0.1,
        ..GridSpec::for_radius(RADIUS)
    };
    match OccupancyGrid::new(wall_map(), spec) {
        Err(NavError::Config {
            field: "margin", ..
        }) => {}
        other => panic!("{other:?}"),
    }
    let mut bad = wall_map();
    bad.obstacles[0].b.y = f64::INFINITY;
    match OccupancyGrid::new(bad, GridSpec::for_radius(RADIUS)) {
        Err(NavError::Map(e)) => assert_eq!(e.field, "obstacles[0].b.y"),
        other => panic!("{other:?}"),
    }
}

/// Drives a point robot along the navigator's advice at `step` metres per tick.
fn drive(
    nav: &mut Navigator,
    mut at: Point,
    goal: Point,
    step: f64,
    ticks: usize,
) -> (Point, bool) {
    for _ in 0..ticks {
        match nav.guide(at, goal) {
            Guidance::Toward(w) => {
                let d = distance(at, w);
                let k = (step / d).min(1.0);
                at = Point::new(at.x + (w.x - at.x) * k, at.y + (w.y - at.y) * k);
            }
            Guidance::Arrived => return (at, true),
            Guidance::Unreachable(e) => panic!("{e}"),
        }
    }
    (at, false)
}

#[test]
fn navigator_plans_once_per_goal_and_replans_when_it_moves_or_stalls() {
    let grid = Arc::new(grid(wall_map()));
    let mut nav = Navigator::new(grid, NavConfig::default(), DT).unwrap();
    let (at, arrived) = drive(
        &mut nav,
        Point::new(10.0, 20.0),
        Point::new(30.0, 20.0),
        0.1,
        1000,
    );
    assert!(arrived, "stopped at {at:?}");
    assert!(distance(at, Point::new(30.0, 20.0)) <= NavConfig::default().arrival_tolerance);
    assert_eq!(nav.plans(), 1, "a fixed goal needs one plan");

    // A goal moving less than the threshold keeps the route; more than it replans.
    nav.guide(at, Point::new(30.5, 20.0));
    assert_eq!(nav.plans(), 1);
    nav.guide(at, Point::new(32.0, 20.0));
    assert_eq!(nav.plans(), 2);

    // A robot that does not move is stuck after `stuck_s` and gets a fresh plan.
    let stuck_ticks = NavConfig::default().stuck_ticks(DT).unwrap();
    for _ in 0..stuck_ticks + 1 {
        nav.guide(Point::new(10.0, 20.0), Point::new(5.0, 5.0));
    }
    assert_eq!(
        nav.plans(),
        4,
        "one plan for the new goal, one after stalling"
    );
}

#[test]
fn navigator_reports_unreachable_and_retries_only_after_a_wait() {
    let mut map = wall_map();
    map.obstacles.extend(Segment::rectangle(
        Point::new(25.0, 25.0),
        Point::new(35.0, 35.0),
    ));
    let mut nav = Navigator::new(Arc::new(grid(map)), NavConfig::default(), DT).unwrap();
    for _ in 0..NavConfig::default().stuck_ticks(DT).unwrap() {
        assert!(matches!(
            nav.guide(Point::new(5.0, 5.0), Point::new(30.0, 30.0)),
            Guidance::Unreachable(_)
        ));
    }
    assert_eq!(nav.plans(), 1);
    nav.guide(Point::new(5.0, 5.0), Point::new(30.0, 30.0));
    assert_eq!(nav.plans(), 2);
}

#[test]
fn stuck_is_a_time_so_a_fast_tick_rate_does_not_make_moving_robots_replan() {
    let config = NavConfig::default();
    assert_eq!(config.stuck_ticks(DT).unwrap(), 20);
    assert_eq!(config.stuck_ticks(0.002).unwrap(), 5000);
    assert_eq!(config.stuck_ticks(3600.0).unwrap(), 1);
    assert!(config.stuck_ticks(0.0).is_err());
    assert!(config.stuck_ticks(f64::NAN).is_err());
    // 1 m/s at 500 Hz: 2 mm per tick, so 20 ticks are 4 cm, less than `stuck_progress`. Counted
    // in ticks, the robot replanned every 20 ticks (an A* each time) while it drove on.
    let grid = Arc::new(grid(wall_map()));
    let mut nav = Navigator::new(grid, config, 0.002).unwrap();
    let (_, arrived) = drive(
        &mut nav,
        Point::new(10.0, 20.0),
        Point::new(30.0, 20.0),
        0.002,
        2000,
    );
    assert!(!arrived, "4 m of a longer path in 2000 ticks");
    assert_eq!(nav.plans(), 1, "a robot that keeps moving never replans");
}

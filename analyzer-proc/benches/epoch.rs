//! What the Analyzer costs per tick and per epoch on the paper's arena (100 m × 80 m, one wall,
//! the paper scenario's four robot kinds), with 100 robots and 5, 10 and 15 fires:
//!
//! - building the occupancy grid (once per run) and one distance field (once per fire);
//! - the path lengths of all (robot, fire) pairs: one A* per pair against one field query per
//!   pair, side by side on the same pairs;
//! - one tick: 100 reports (`observe`) and `end_of_tick`;
//! - one epoch: `build_problem`.
//!
//! `cargo bench -p analyzer-proc [-- --quick] [-- --json PATH]` prints a table and writes JSON
//! (default: `analyzer-epoch.json` in cargo's target tmp dir).

use std::time::Instant;

use analyzer_proc::{Analyzer, AnalyzerConfig};
use bus::{
    FireSeen, MAX_SEEN_FIRES, Meta, NONE, ReportKind, RobotKind, RobotReport, SCHEMA_VERSION, Wall,
    WorldMap,
};
use nav::{DistanceField, GridSpec, Map, OccupancyGrid, Point, Segment};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const ROBOTS: u32 = 100;

fn kind(
    radius: f32,
    speed: f32,
    sensor: f32,
    reach: f32,
    battery: f32,
    per_metre: f32,
) -> RobotKind {
    RobotKind {
        radius,
        speed_limit: speed,
        sensor_range: sensor,
        suppress_range: reach,
        battery_capacity: battery,
        drain_per_metre: per_metre,
        drain_per_suppress: 0.3,
        reserved: 0.0,
    }
}

fn paper_map() -> WorldMap {
    let mut map = WorldMap {
        dt: 0.5,
        width: 100.0,
        height: 80.0,
        robots: ROBOTS,
        ticks: 2000,
        n_walls: 1,
        n_kinds: 4,
        n_fire_types: 3,
        ..WorldMap::default()
    };
    map.meta.schema = SCHEMA_VERSION;
    map.walls[0] = Wall {
        a: bus::Point { x: 50.0, y: 20.0 },
        b: bus::Point { x: 50.0, y: 60.0 },
    };
    map.kinds[0] = kind(0.4, 1.2, 25.0, 2.5, 300.0, 1.0);
    map.kinds[1] = kind(0.5, 0.9, 25.0, 3.0, 300.0, 1.0);
    map.kinds[2] = kind(0.5, 0.9, 25.0, 3.0, 300.0, 1.0);
    map.kinds[3] = kind(0.3, 2.0, 65.0, 2.0, 250.0, 0.5);
    map
}

const CONFIG: &str = r#"{
    "epoch_ticks": 10,
    "fire_types": [
        { "name": "brush", "danger": 0.3, "crews": 12, "growth": 0.024 },
        { "name": "fuel", "danger": 0.7, "crews": 10, "growth": 0.02 },
        { "name": "chemical", "danger": 0.9, "crews": 8, "growth": 0.017 }
    ],
    "robot_types": [
        { "name": "water", "prior": [0.7, 0.6, 0.2] },
        { "name": "foam", "prior": [0.5, 0.5, 0.3] },
        { "name": "powder", "prior": [0.3, 0.4, 0.5] },
        { "name": "scout", "prior": [0.3, 0.3, 0.3] }
    ],
    "suppression": { "step": 0.001, "out_below": 0.02 }
}"#;

/// The paper scenario's type shares: ids 0–29 water, 30–54 foam, 55–74 powder, 75–99 scouts.
fn kind_of(robot: u32) -> u32 {
    match robot {
        0..30 => 0,
        30..55 => 1,
        55..75 => 2,
        _ => 3,
    }
}

#[derive(Clone, Copy)]
struct Fire {
    id: u32,
    fire_type: u32,
    at: (f64, f64),
    intensity: f64,
}

impl Fire {
    fn radius(&self) -> f64 {
        [6.0, 4.5, 3.5][self.fire_type as usize] * self.intensity.sqrt()
    }
}

/// The report robot `robot` at `at` sends: the fires the world would let it see (edge within
/// range, centre in sight), nearest first, at most `MAX_SEEN_FIRES`.
fn report(
    map: &WorldMap,
    walls: &Map,
    robot: u32,
    tick: u64,
    at: (f64, f64),
    fires: &[Fire],
) -> RobotReport {
    let k = kind_of(robot);
    let range = f64::from(map.kinds[k as usize].sensor_range);
    let mut seen: Vec<(f64, &Fire)> = fires
        .iter()
        .map(|f| {
            (
                ((f.at.0 - at.0).powi(2) + (f.at.1 - at.1).powi(2)).sqrt(),
                f,
            )
        })
        .filter(|(d, f)| d - f.radius() <= range && walls.line_of_sight(pt(at), pt(f.at)))
        .collect();
    seen.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut r = RobotReport {
        meta: Meta {
            schema: SCHEMA_VERSION,
            sender: robot,
            seq: tick + 1,
            sent_ns: tick * 1_000_000,
        },
        tick,
        kind: ReportKind::TICK,
        robot_kind: k,
        position: bus::Point::new(at.0, at.1),
        battery: 250.0,
        suppress: NONE,
        target: NONE,
        last_attempt_fire: NONE,
        ..RobotReport::default()
    };
    for (slot, (_, f)) in r
        .detections
        .iter_mut()
        .zip(seen.iter().take(MAX_SEEN_FIRES))
    {
        *slot = FireSeen {
            id: f.id,
            fire_type: f.fire_type,
            position: bus::Point::new(f.at.0, f.at.1),
            intensity: f.intensity as f32,
            radius: f.radius() as f32,
        };
        r.n_detections += 1;
    }
    r
}

/// The bench's world keeps its points as tuples.
fn pt((x, y): (f64, f64)) -> Point {
    Point::new(x, y)
}

fn percentile(samples: &mut [f64], q: f64) -> f64 {
    samples.sort_by(f64::total_cmp);
    let i = ((samples.len() as f64 - 1.0) * q).round() as usize;
    samples.get(i).copied().unwrap_or(f64::NAN)
}

struct Row {
    fires: usize,
    field_build_ms_p50: f64,
    astar_all_pairs_ms: f64,
    field_all_pairs_ms: f64,
    tick_us_p50: f64,
    tick_us_p99: f64,
    epoch_us_p50: f64,
    epoch_us_p99: f64,
    candidates: usize,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let json_path = args
        .iter()
        .position(|a| a == "--json")
        .and_then(|i| args.get(i + 1).cloned())
        .unwrap_or_else(|| {
            format!(
                "{}/analyzer-epoch.json",
                option_env!("CARGO_TARGET_TMPDIR").unwrap_or(".")
            )
        });
    let iterations = if quick { 20 } else { 200 };
    let map = paper_map();
    let walls = Map {
        width: 100.0,
        height: 80.0,
        obstacles: vec![Segment {
            a: Point::new(50.0, 20.0),
            b: Point::new(50.0, 60.0),
        }],
    };
    let config = AnalyzerConfig::from_json(CONFIG, "bench").unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });

    let started = Instant::now();
    let grid_started = Instant::now();
    let probe = Analyzer::new(config.clone(), &map).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    let grids_ms = grid_started.elapsed().as_secs_f64() * 1e3;
    drop(probe);

    // One distance field, alone: p50 over 15 fire positions × 5 repetitions.
    let shared = std::sync::Arc::new(
        OccupancyGrid::new(walls.clone(), GridSpec::for_radius(0.5)).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2)
        }),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut field_ms = Vec::new();
    for _ in 0..15 {
        let at = Point::new(rng.random_range(8.0..92.0), rng.random_range(8.0..72.0));
        for _ in 0..5 {
            let t = Instant::now();
            let field = DistanceField::new(shared.clone(), at);
            field_ms.push(t.elapsed().as_secs_f64() * 1e3);
            drop(field);
        }
    }
    let field_ms_p50 = percentile(&mut field_ms, 0.5);
    let field_ms_p99 = percentile(&mut field_ms, 0.99);

    let mut rows = Vec::new();
    for n_fires in [5usize, 10, 15] {
        let mut rng = ChaCha8Rng::seed_from_u64(2013 + n_fires as u64);
        let fires: Vec<Fire> = (0..n_fires)
            .map(|k| Fire {
                id: k as u32,
                fire_type: (k % 3) as u32,
                at: (rng.random_range(8.0..92.0), rng.random_range(8.0..72.0)),
                intensity: 0.4,
            })
            .collect();
        let mut positions: Vec<(f64, f64)> = (0..ROBOTS)
            .map(|_| (rng.random_range(4.0..24.0), rng.random_range(8.0..72.0)))
            .collect();
        let mut analyzer = Analyzer::new(config.clone(), &map).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2)
        });
        // Tick 0: a scout sees every fire (detections limited to 8 per robot, so several
        // robots report them), fields are built in end_of_tick.
        for robot in 0..ROBOTS {
            let mut r = report(&map, &walls, robot, 0, positions[robot as usize], &fires);
            if robot >= 75 {
                let chunk = (robot as usize - 75) % n_fires.div_ceil(MAX_SEEN_FIRES);
                r.n_detections = 0;
                for (slot, f) in r.detections.iter_mut().zip(
                    fires
                        .iter()
                        .skip(chunk * MAX_SEEN_FIRES)
                        .take(MAX_SEEN_FIRES),
                ) {
                    *slot = FireSeen {
                        id: f.id,
                        fire_type: f.fire_type,
                        position: bus::Point::new(f.at.0, f.at.1),
                        intensity: f.intensity as f32,
                        radius: f.radius() as f32,
                    };
                    r.n_detections += 1;
                }
            }
            let _ = analyzer.observe(&r);
        }
        let t0 = Instant::now();
        analyzer.end_of_tick(0);
        let first_tick_ms = t0.elapsed().as_secs_f64() * 1e3;
        assert_eq!(
            analyzer.threats().count(),
            n_fires,
            "every fire is in the GoalList"
        );
        // The first end_of_tick built one field per fire (one grid, the largest radius).
        let field_build_ms_p50 = first_tick_ms / n_fires as f64;

        // All pairs, side by side: A* per pair vs one field query per pair.
        let t = Instant::now();
        let mut astar_sum = 0.0;
        for &p in &positions {
            for f in &fires {
                astar_sum += shared.path_length(pt(p), pt(f.at)).unwrap_or(0.0);
            }
        }
        let astar_all_pairs_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let mut field_sum = 0.0;
        for robot in 0..ROBOTS {
            for f in &fires {
                field_sum += analyzer.assess(robot, f.id).map_or(0.0, |a| a.path_m);
            }
        }
        let field_all_pairs_ms = t.elapsed().as_secs_f64() * 1e3;

        // Steady ticks and epochs: robots drift, reports carry what they see.
        let mut tick_us = Vec::new();
        let mut epoch_us = Vec::new();
        let mut candidates = 0;
        for tick in 1..=iterations as u64 {
            for p in &mut positions {
                p.0 = (p.0 + rng.random_range(-0.6..0.6)).clamp(1.0, 99.0);
                p.1 = (p.1 + rng.random_range(-0.6..0.6)).clamp(1.0, 79.0);
            }
            let reports: Vec<RobotReport> = (0..ROBOTS)
                .map(|robot| report(&map, &walls, robot, tick, positions[robot as usize], &fires))
                .collect();
            let t = Instant::now();
            for r in &reports {
                let _ = analyzer.observe(r);
            }
            analyzer.end_of_tick(tick);
            tick_us.push(t.elapsed().as_secs_f64() * 1e6);
            let t = Instant::now();
            let (_, c) = analyzer.build_problem(tick);
            epoch_us.push(t.elapsed().as_secs_f64() * 1e6);
            candidates = c.len();
        }
        assert_eq!(
            analyzer.threats().count(),
            n_fires,
            "no fire was declared out"
        );
        rows.push(Row {
            fires: n_fires,
            field_build_ms_p50,
            astar_all_pairs_ms,
            field_all_pairs_ms,
            tick_us_p50: percentile(&mut tick_us, 0.5),
            tick_us_p99: percentile(&mut tick_us, 0.99),
            epoch_us_p50: percentile(&mut epoch_us, 0.5),
            epoch_us_p99: percentile(&mut epoch_us, 0.99),
            candidates,
        });
        // Keep the sums alive so the work is not optimised away.
        if !(astar_sum + field_sum).is_finite() {
            eprintln!("non-finite path sum");
        }
    }

    println!(
        "analyzer-proc epoch bench: 100 robots, paper arena (one wall), {iterations} ticks per row"
    );
    println!("grid (largest radius, 1 m cells): {grids_ms:.2} ms once per run");
    println!("one distance field: p50 {field_ms_p50:.3} ms, p99 {field_ms_p99:.3} ms");
    println!(
        "{:>5} {:>14} {:>14} {:>14} {:>8} {:>10} {:>10} {:>10} {:>10} {:>6}",
        "fires",
        "1st tick ms/f",
        "A* pairs ms",
        "field pairs ms",
        "ratio",
        "tick p50",
        "tick p99",
        "epoch p50",
        "epoch p99",
        "cands"
    );
    let mut json_rows = Vec::new();
    for r in &rows {
        let ratio = r.astar_all_pairs_ms / r.field_all_pairs_ms.max(1e-9);
        println!(
            "{:>5} {:>14.3} {:>14.2} {:>14.3} {:>7.0}x {:>8.0}µs {:>8.0}µs {:>8.0}µs {:>8.0}µs {:>6}",
            r.fires,
            r.field_build_ms_p50,
            r.astar_all_pairs_ms,
            r.field_all_pairs_ms,
            ratio,
            r.tick_us_p50,
            r.tick_us_p99,
            r.epoch_us_p50,
            r.epoch_us_p99,
            r.candidates
        );
        json_rows.push(serde_json::json!({
            "fires": r.fires,
            "robots": ROBOTS,
            "first_tick_ms_per_fire": r.field_build_ms_p50,
            "astar_all_pairs_ms": r.astar_all_pairs_ms,
            "field_all_pairs_ms": r.field_all_pairs_ms,
            "astar_over_field": ratio,
            "tick_us": { "p50": r.tick_us_p50, "p99": r.tick_us_p99 },
            "build_problem_us": { "p50": r.epoch_us_p50, "p99": r.epoch_us_p99 },
            "candidates": r.candidates,
        }));
    }
    let doc = serde_json::json!({
        "bench": "analyzer-proc epoch",
        "iterations": iterations,
        "grids_ms": grids_ms,
        "field_ms": { "p50": field_ms_p50, "p99": field_ms_p99 },
        "loadavg": benchkit::load_average(),
        "wall_s": started.elapsed().as_secs_f64(),
        "rows": json_rows,
    });
    match std::fs::write(&json_path, format!("{doc:#}\n")) {
        Ok(()) => println!("wrote {json_path}"),
        Err(e) => eprintln!("cannot write {json_path}: {e}"),
    }
}

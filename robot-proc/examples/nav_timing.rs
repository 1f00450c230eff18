//! Times the robot's navigation and control on the paper's arena (100 × 100 m, one wall):
//! grid build, A* plans, a controller tick between plans, and a resource sample.
//!
//! `cargo run --release -p robot-proc --example nav_timing [-- --reps 200 --json out.json]`

use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use nav::{GridSpec, Map, OccupancyGrid, Point, Segment};
use robot_proc::{
    Controller, ControllerConfig, Order, ResourceProbe, RobotParams, Sensing, Status,
};

#[derive(Debug, Parser)]
struct Args {
    /// Repetitions per measured operation.
    #[arg(long, default_value_t = 200)]
    reps: usize,
    /// Also write the table as JSON to this file.
    #[arg(long)]
    json: Option<std::path::PathBuf>,
}

/// Nanosecond samples of one operation.
struct Row {
    name: String,
    ns: Vec<u64>,
}

impl Row {
    fn quantile(&self, q: f64) -> u64 {
        let mut v = self.ns.clone();
        v.sort_unstable();
        v[((v.len() - 1) as f64 * q).round() as usize]
    }
}

fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> Vec<u64> {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_nanos() as u64
        })
        .collect()
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let map = Map {
        width: 100.0,
        height: 100.0,
        obstacles: vec![Segment {
            a: Point::new(50.0, 20.0),
            b: Point::new(50.0, 80.0),
        }],
    };
    let params = RobotParams {
        radius: 0.5,
        max_speed: 1.0,
        sensor_range: 10.0,
        suppression_range: 3.0,
        dt: 0.1,
    };
    let mut rows = Vec::new();
    for (cell_size, margin) in [(0.5, 0.4), (1.0, 0.75)] {
        measure(&args, &map, params, cell_size, margin, &mut rows)?;
    }
    let mut probe = ResourceProbe::new()?;
    rows.push(Row {
        name: "resource sample".into(),
        ns: time(args.reps, || probe.sample()),
    });

    println!(
        "{:<62} {:>10} {:>10} {:>10}",
        "operation", "p50 µs", "p99 µs", "max µs"
    );
    for row in &rows {
        let us = |q| row.quantile(q) as f64 / 1000.0;
        println!(
            "{:<62} {:>10.2} {:>10.2} {:>10.2}",
            row.name,
            us(0.5),
            us(0.99),
            us(1.0)
        );
    }
    if let Some(path) = args.json {
        let body: Vec<String> = rows
            .iter()
            .map(|r| {
                format!(
                    concat!(
                        "  {{\"operation\": {:?}, \"p50_ns\": {}, \"p99_ns\": {}, ",
                        "\"max_ns\": {}, \"n\": {}}}"
                    ),
                    r.name,
                    r.quantile(0.5),
                    r.quantile(0.99),
                    r.quantile(1.0),
                    r.ns.len()
                )
            })
            .collect();
        std::fs::write(&path, format!("[\n{}\n]\n", body.join(",\n")))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn measure(
    args: &Args,
    map: &Map,
    params: RobotParams,
    cell_size: f64,
    margin: f64,
    rows: &mut Vec<Row>,
) -> anyhow::Result<()> {
    let spec = GridSpec {
        cell_size,
        margin,
        ..GridSpec::for_radius(params.radius)
    };
    let (cols, rows_n) = OccupancyGrid::new(map.clone(), spec)?.dimensions();
    let tag = format!("[{cell_size} m cells]");

    rows.push(Row {
        name: format!("{tag} grid build ({cols}x{rows_n} cells)"),
        ns: time(args.reps.min(50), || OccupancyGrid::new(map.clone(), spec)),
    });
    let grid = std::sync::Arc::new(OccupancyGrid::new(map.clone(), spec)?);
    let config = ControllerConfig {
        cell_size,
        margin,
        ..ControllerConfig::default()
    };
    rows.push(Row {
        name: format!("{tag} controller build on a built grid"),
        ns: time(args.reps.min(50), || {
            Controller::with_grid(grid.clone(), params, config, 7, 1)
        }),
    });
    let pairs = [
        (
            "A* open field, 30 m",
            Point::new(10.0, 10.0),
            Point::new(40.0, 10.0),
        ),
        (
            "A* across the wall, 80 m apart",
            Point::new(10.0, 50.0),
            Point::new(90.0, 50.0),
        ),
        (
            "A* across the wall, 10 m apart",
            Point::new(45.0, 50.0),
            Point::new(55.0, 50.0),
        ),
        (
            "A* corner to corner",
            Point::new(2.0, 2.0),
            Point::new(98.0, 98.0),
        ),
    ];
    for (name, from, to) in pairs {
        let path = grid.plan(from, to).with_context(|| name.to_owned())?;
        rows.push(Row {
            name: format!(
                "{tag} {name} ({:.1} m, {} wpts)",
                path.length,
                path.waypoints.len()
            ),
            ns: time(args.reps, || grid.plan(from, to)),
        });
    }

    // Controller ticks in closed loop toward a fire behind the wall; ticks that planned are
    // counted apart, so the row shows the cost between plans.
    let mut controller = Controller::with_grid(grid.clone(), params, config, 7, 1)?;
    let fire = Point::new(60.0, 50.0);
    let order = Order::Goal {
        epoch: 0,
        fire: 1,
        position: fire,
    };
    let mut at = Point::new(10.0, 50.0);
    let (mut steady, mut planning) = (Vec::new(), Vec::new());
    for tick in 0..20_000u64 {
        let seen =
            nav::distance(at, fire) <= params.sensor_range && grid.map().line_of_sight(at, fire);
        let sensing = Sensing {
            tick,
            position: at,
            heading: 0.0,
            battery: 1.0,
            fires: if seen {
                vec![robot_proc::FireSeen {
                    id: 1,
                    position: fire,
                    intensity: 1.0,
                    radius: 0.0,
                    fire_type: 0,
                }]
            } else {
                vec![]
            },
        };
        let plans = controller.navigator().plans();
        let t = Instant::now();
        let command = controller.tick(&sensing, &order)?;
        let ns = t.elapsed().as_nanos() as u64;
        if controller.navigator().plans() == plans {
            steady.push(ns)
        } else {
            planning.push(ns)
        }
        at = Point::new(
            at.x + command.velocity.x * params.dt,
            at.y + command.velocity.y * params.dt,
        );
        if command.status == Status::Suppressing && steady.len() > 2000 {
            break;
        }
    }
    rows.push(Row {
        name: format!("{tag} goal: tick, no plan (n={})", steady.len()),
        ns: steady,
    });
    rows.push(Row {
        name: format!("{tag} goal: tick that planned (n={})", planning.len()),
        ns: planning,
    });

    // Exploring with nothing to find: patrol waypoints are chosen and planned as it goes.
    let mut controller = Controller::with_grid(grid.clone(), params, config, 7, 1)?;
    let mut at = Point::new(10.0, 50.0);
    let (mut steady, mut planning) = (Vec::new(), Vec::new());
    for tick in 0..20_000u64 {
        let sensing = Sensing {
            tick,
            position: at,
            heading: 0.0,
            battery: 1.0,
            fires: vec![],
        };
        let plans = controller.navigator().plans();
        let t = Instant::now();
        let command = controller.tick(&sensing, &Order::None { epoch: 0 })?;
        let ns = t.elapsed().as_nanos() as u64;
        if controller.navigator().plans() == plans {
            steady.push(ns)
        } else {
            planning.push(ns)
        }
        at = Point::new(
            at.x + command.velocity.x * params.dt,
            at.y + command.velocity.y * params.dt,
        );
    }
    rows.push(Row {
        name: format!("{tag} explore: tick, no plan (n={})", steady.len()),
        ns: steady,
    });
    rows.push(Row {
        name: format!("{tag} explore: tick that planned (n={})", planning.len()),
        ns: planning,
    });

    Ok(())
}

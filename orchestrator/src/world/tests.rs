//! Unit tests of the world: motion, collision, battery, fire growth and suppression, damage
//! accounting, arrivals and sensing.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

/// One robot of one type at (10, 20) exactly (degenerate spawn region), a wall at x = 25,
/// one fire of one type at (12, 20) that does not grow.
pub(crate) const UNIT: &str = r#"
name = "unit"
seed = 7
ticks = 100
dt = 0.5

[arena]
width = 50.0
height = 40.0

[[obstacles]]
from = [25.0, 5.0]
to = [25.0, 35.0]

[robots]
count = 1
spawn = { min = [10.0, 20.0], max = [10.0, 20.0] }

[[robots.types]]
name = "r"
count = 1
radius = 0.5
speed = 1.0
sensor_range = 40.0
suppression_range = 2.0
battery = 100.0
drain_per_metre = 1.0
drain_per_suppression = 0.5
quality = { f = 1.0 }
prior = { f = 0.5 }

[[fire_types]]
name = "f"
danger = 0.5
radius = 2.0
growth = 0.0
growth_noise = 0.0
arrival_rate = 0.0
initial_intensity = [0.3, 0.5]

[[fires]]
at = [12.0, 20.0]
type = "f"
intensity = 0.35

[suppression]
step = 0.1
out_below = 0.02

[planning]
epoch_ticks = 10
objective = "saturating"
"#;

fn world_from(text: &str) -> World {
    let scenario = Scenario::from_toml(text, "unit.toml").unwrap();
    World::new(&scenario)
}

fn unit_with(replacements: &[(&str, &str)]) -> World {
    let mut text = UNIT.to_owned();
    for (from, to) in replacements {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    world_from(&text)
}

fn go(robot: u32, vx: f64, vy: f64) -> RobotCommand {
    RobotCommand {
        robot,
        velocity: Point::new(vx, vy),
        suppress: None,
    }
}

fn hit(robot: u32, fire: u32) -> RobotCommand {
    RobotCommand {
        robot,
        velocity: Point::default(),
        suppress: Some(fire),
    }
}

#[test]
fn spawn_is_where_the_region_says() {
    let w = world_from(UNIT);
    assert_eq!(w.robots().len(), 1);
    assert_eq!(w.robots()[0].position, Point::new(10.0, 20.0));
    assert_eq!(w.robots()[0].status, RobotStatus::Active);
    assert_eq!(w.tick(), 0);
    assert_eq!(w.fires().len(), 1);
    assert_eq!(w.fires()[0].appeared_tick, 0);
}

#[test]
fn velocity_is_clamped_to_the_speed_limit() {
    let mut w = world_from(UNIT);
    // 10 m/s asked, 1 m/s allowed, dt 0.5 s: 0.5 m along the asked direction.
    w.step(&[go(0, 6.0, 8.0)]);
    let r = &w.robots()[0];
    assert!((r.position.x - 10.3).abs() < 1e-12, "{:?}", r.position);
    assert!((r.position.y - 20.4).abs() < 1e-12, "{:?}", r.position);
    assert!((r.heading - 8.0f64.atan2(6.0)).abs() < 1e-12);
    assert!((r.travelled - 0.5).abs() < 1e-12);
    // Slower than the limit: exact.
    w.step(&[go(0, -0.2, 0.0)]);
    assert!((w.robots()[0].position.x - 10.2).abs() < 1e-12);
}

#[test]
fn robots_without_a_command_stand_still() {
    let mut w = world_from(UNIT);
    let before = w.robots()[0].clone();
    let report = w.step(&[]);
    assert_eq!(w.robots()[0], before);
    assert_eq!(report.ignored_commands, 0);
}

#[test]
fn bad_commands_are_counted_not_obeyed() {
    let mut w = world_from(UNIT);
    let report = w.step(&[
        go(0, 1.0, 0.0),
        go(0, -1.0, 0.0), // second command for robot 0
        go(99, 1.0, 0.0), // no such robot
    ]);
    assert_eq!(report.ignored_commands, 2);
    assert!((w.robots()[0].position.x - 10.5).abs() < 1e-12);
    let report = w.step(&[go(0, f64::NAN, 0.0)]);
    assert_eq!(report.invalid_velocities, 1);
    assert!((w.robots()[0].position.x - 10.5).abs() < 1e-12);
    let report = w.step(&[hit(0, 42)]);
    assert_eq!(report.refused_suppressions, 1);
    assert!(report.attempts.is_empty());
}

#[test]
fn a_robot_driven_into_a_wall_stops_at_it() {
    let mut w = unit_with(&[("speed = 1.0", "speed = 3.0")]);
    for _ in 0..40 {
        w.step(&[go(0, 3.0, 0.0)]);
        assert!(
            w.robots()[0].position.x <= 25.0 - 0.5,
            "{:?}",
            w.robots()[0]
        );
    }
    let x = w.robots()[0].position.x;
    assert!((x - 24.5).abs() < 1e-4, "stopped at {x}");
    // Driving diagonally into it slides along it.
    let y0 = w.robots()[0].position.y;
    w.step(&[go(0, 2.0, 2.0)]);
    let r = &w.robots()[0];
    assert!(r.position.x <= 24.5);
    assert!(r.position.y > y0 + 0.9, "slid {:?}", r.position);
}

#[test]
fn no_robot_ever_crosses_a_wall_or_leaves_the_arena() {
    // 40 robots driving at random for 600 ticks among a wall and a V of two walls.
    let text = UNIT
        .replacen("count = 1\nspawn", "count = 40\nspawn", 1)
        .replacen("count = 1\nradius", "count = 40\nradius", 1)
        .replace(
            "spawn = { min = [10.0, 20.0], max = [10.0, 20.0] }",
            "spawn = { min = [1.0, 1.0], max = [49.0, 39.0] }",
        )
        .replace("speed = 1.0", "speed = 4.0")
        .replace("battery = 100.0", "battery = 100000.0")
        .replace(
            "[robots]",
            "[[obstacles]]\nfrom = [35.0, 10.0]\nto = [42.0, 30.0]\n\n[[obstacles]]\nfrom = [42.0, 30.0]\nto = [48.0, 12.0]\n\n[robots]",
        );
    let mut w = world_from(&text);
    let walls: Vec<Segment> = w.scenario().obstacles().to_vec();
    let arena = w.scenario().arena();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut heading: Vec<f64> = (0..40)
        .map(|_| rng.random_range(0.0..std::f64::consts::TAU))
        .collect();
    let mut blocked_moves = 0;
    for _ in 0..600 {
        let before: Vec<Point> = w.robots().iter().map(|r| r.position).collect();
        let commands: Vec<RobotCommand> = (0..40u32)
            .map(|i| {
                let h = &mut heading[i as usize];
                if rng.random_bool(0.05) {
                    *h = rng.random_range(0.0..std::f64::consts::TAU);
                }
                go(i, 4.0 * h.cos(), 4.0 * h.sin())
            })
            .collect();
        w.step(&commands);
        for (r, p0) in w.robots().iter().zip(&before) {
            let path = Segment::new(*p0, r.position);
            if (r.position - *p0).norm() < 2.0 * 0.5 - 1e-9 {
                blocked_moves += 1;
            }
            for wall in &walls {
                assert!(
                    !wall.intersects(&path),
                    "robot {} crossed {wall:?}: {path:?}",
                    r.id
                );
                assert!(wall.distance_to(r.position) >= r.radius - 1e-9);
            }
            assert!(
                r.position.x >= r.radius - 1e-9 && r.position.x <= arena.width - r.radius + 1e-9
            );
            assert!(
                r.position.y >= r.radius - 1e-9 && r.position.y <= arena.height - r.radius + 1e-9
            );
        }
    }
    // The test means something only if walls were actually hit often.
    assert!(blocked_moves > 1000, "only {blocked_moves} blocked moves");
}

#[test]
fn battery_drains_per_metre_and_per_suppression() {
    let mut w = world_from(UNIT);
    for _ in 0..10 {
        w.step(&[go(0, 0.0, 1.0)]);
    }
    // 10 ticks × 0.5 m × 1 energy/m.
    assert!((w.robots()[0].battery - 95.0).abs() < 1e-9);
    // Back to the fire, then suppress: 0.5 per attempt.
    for _ in 0..10 {
        w.step(&[go(0, 0.0, -1.0)]);
    }
    let b = w.robots()[0].battery;
    let report = w.step(&[hit(0, 0)]);
    assert_eq!(report.attempts.len(), 1);
    assert!((w.robots()[0].battery - (b - 0.5)).abs() < 1e-9);
}

#[test]
fn an_empty_battery_stops_the_robot() {
    let mut w = unit_with(&[("battery = 100.0", "battery = 1.2")]);
    let mut depleted_at = None;
    for t in 0..10 {
        let report = w.step(&[go(0, 0.0, 1.0)]);
        if !report.depleted.is_empty() {
            assert_eq!(report.depleted, vec![0]);
            depleted_at = Some(t);
        }
    }
    // 0.5 m per tick: 0.5, 1.0, then only 0.2 m left in the battery.
    assert_eq!(depleted_at, Some(2));
    let r = &w.robots()[0];
    assert_eq!(r.status, RobotStatus::Depleted);
    assert!((r.position.y - 21.2).abs() < 1e-9, "{:?}", r.position);
    assert_eq!(r.battery, 0.0);
    let report = w.step(&[go(0, 0.0, 1.0)]);
    assert_eq!(report.ignored_commands, 1);
    assert!((w.robots()[0].position.y - 21.2).abs() < 1e-9);
    assert_eq!(w.active_robots(), 0);
}

#[test]
fn a_lost_robot_does_nothing() {
    let mut w = world_from(UNIT);
    assert!(w.mark_lost(0));
    assert!(!w.mark_lost(5));
    let report = w.step(&[go(0, 1.0, 0.0)]);
    assert_eq!(report.ignored_commands, 1);
    assert_eq!(w.robots()[0].position, Point::new(10.0, 20.0));
    assert_eq!(w.robots()[0].status, RobotStatus::Lost);
}

#[test]
fn suppression_knocks_down_and_puts_out() {
    let mut w = world_from(UNIT);
    // Quality 1, step 0.1, no growth: 0.35 → 0.25 → 0.15 → 0.05 → out.
    let expected = [0.25, 0.15, 0.05];
    for (t, want) in expected.iter().enumerate() {
        let report = w.step(&[hit(0, 0)]);
        assert_eq!(
            report.attempts,
            vec![SuppressionOutcome {
                robot: 0,
                robot_type: 0,
                fire: 0,
                fire_type: 0,
                success: true
            }]
        );
        assert!((w.fires()[0].intensity - want).abs() < 1e-12, "tick {t}");
        assert!((w.fires()[0].radius - 2.0 * want.sqrt()).abs() < 1e-12);
        assert!(report.removed.is_empty());
    }
    let report = w.step(&[hit(0, 0)]);
    assert_eq!(report.removed, vec![0]);
    let fire = &w.fires()[0];
    assert!(!fire.is_burning());
    assert_eq!(fire.removed_tick, Some(4));
    assert_eq!(fire.intensity, 0.0);
    assert_eq!(w.burning_fires(), 0);
    // An extinguished fire cannot be suppressed again, and is not seen.
    let report = w.step(&[hit(0, 0)]);
    assert!(report.attempts.is_empty());
    assert_eq!(report.refused_suppressions, 1);
    assert!(w.sense(0).unwrap().fires.is_empty());
    // The baseline fire burns on.
    assert_eq!(w.baseline_intensity(0), Some(0.35));
    let threats = w.threats();
    assert_eq!(threats.len(), 1);
    assert_eq!(threats[0].removed_tick, Some(4));
    assert_eq!(threats[0].baseline_removed_tick, None);
}

#[test]
fn suppression_out_of_reach_is_refused() {
    let mut w = unit_with(&[("at = [12.0, 20.0]", "at = [20.0, 20.0]")]);
    let report = w.step(&[hit(0, 0)]);
    assert!(report.attempts.is_empty());
    assert_eq!(report.refused_suppressions, 1);
    assert_eq!(w.fires()[0].intensity, 0.35);
}

#[test]
fn suppression_succeeds_with_the_true_quality() {
    // 20 robots of quality 0.3 on a big fire that never goes out within the test.
    let mut w = unit_with(&[
        ("count = 1\nspawn", "count = 20\nspawn"),
        ("count = 1\nradius", "count = 20\nradius"),
        ("quality = { f = 1.0 }", "quality = { f = 0.3 }"),
        ("step = 0.1", "step = 0.00001"),
        ("intensity = 0.35", "intensity = 0.9"),
        ("battery = 100.0", "battery = 1000.0"),
    ]);
    let (mut n, mut ok) = (0u32, 0u32);
    for _ in 0..250 {
        let commands: Vec<RobotCommand> = (0..20).map(|i| hit(i, 0)).collect();
        for a in w.step(&commands).attempts {
            n += 1;
            ok += u32::from(a.success);
        }
    }
    assert_eq!(n, 5000);
    let p = f64::from(ok) / f64::from(n);
    // 4 standard deviations of a binomial(5000, 0.3) proportion: 0.026.
    assert!((p - 0.3).abs() < 0.026, "observed {p}");
    let expected = 0.9 - 0.00001 * f64::from(ok);
    assert!((w.fires()[0].intensity - expected).abs() < 1e-9);
}

#[test]
fn outcomes_do_not_depend_on_command_order() {
    let build = || {
        unit_with(&[
            ("count = 1\nspawn", "count = 12\nspawn"),
            ("count = 1\nradius", "count = 12\nradius"),
            ("quality = { f = 1.0 }", "quality = { f = 0.5 }"),
            ("step = 0.1", "step = 0.001"),
            ("growth = 0.0", "growth = 0.01"),
            ("growth_noise = 0.0", "growth_noise = 0.01"),
        ])
    };
    let (mut a, mut b) = (build(), build());
    for t in 0..100u32 {
        let mut commands: Vec<RobotCommand> = (0..12u32)
            .map(|i| RobotCommand {
                robot: i,
                velocity: Point::new(f64::from(i % 3) - 1.0, f64::from(t % 5) - 2.0),
                suppress: Some(0),
            })
            .collect();
        let ra = a.step(&commands);
        commands.reverse();
        let rb = b.step(&commands);
        assert_eq!(ra, rb);
    }
    assert_eq!(a.robots(), b.robots());
    assert_eq!(a.fires(), b.fires());
}

const GROWING: [(&str, &str); 4] = [
    ("battery = 100.0", "battery = 1000.0"),
    ("growth = 0.0", "growth = 0.02"),
    ("growth_noise = 0.0", "growth_noise = 0.02"),
    ("step = 0.1", "step = 0.004"),
];

#[test]
fn fire_growth_is_seeded_and_independent_of_suppression() {
    let mut idle = unit_with(&GROWING);
    let mut busy = unit_with(&GROWING);
    let mut again = unit_with(&GROWING);
    let mut other_seed = {
        let mut r = GROWING.to_vec();
        r.push(("seed = 7", "seed = 8"));
        unit_with(&r)
    };
    let mut diverged = false;
    for _ in 0..300 {
        idle.step(&[]);
        again.step(&[]);
        other_seed.step(&[]);
        busy.step(&[hit(0, 0)]);
        // Same seed, same stream.
        assert_eq!(idle.fires()[0].intensity, again.fires()[0].intensity);
        // The suppressed world's baseline is exactly the untouched world.
        assert_eq!(busy.baseline_intensity(0), Some(idle.fires()[0].intensity));
        assert!(busy.fires()[0].intensity <= idle.fires()[0].intensity);
        diverged |= other_seed.fires()[0].intensity != idle.fires()[0].intensity;
    }
    assert!(diverged, "another seed must give another stream");
    // It grew: logistic with rate 0.02 from 0.35 over 300 ticks.
    assert!(idle.fires()[0].intensity > 0.9);
    assert_eq!(idle.damage(), idle.baseline_damage());
}

#[test]
fn growth_follows_the_logistic_law() {
    let mut w = unit_with(&[("growth = 0.0", "growth = 0.05")]);
    let mut i = 0.35f64;
    for _ in 0..50 {
        w.step(&[]);
        i += 0.05 * i * (1.0 - i);
        assert!((w.fires()[0].intensity - i).abs() < 1e-12);
    }
}

#[test]
fn damage_accounting_on_a_hand_computed_case() {
    // No growth; danger 0.5; quality 1, step 0.1; intensity 0.35.
    // Suppressing ticks 0..4: intensities after each tick 0.25, 0.15, 0.05, out, out ...
    // damage per tick = 0.5 × intensity after the tick; baseline stays 0.5 × 0.35.
    let mut w = world_from(UNIT);
    let mut expected_damage = 0.0;
    for (t, after) in [0.25, 0.15, 0.05, 0.0, 0.0, 0.0].iter().enumerate() {
        let report = w.step(&[hit(0, 0)]);
        assert!((report.damage - 0.5 * after).abs() < 1e-12, "tick {t}");
        assert!((report.baseline_damage - 0.175).abs() < 1e-12);
        expected_damage += 0.5 * after;
    }
    let expected_baseline = 6.0 * 0.175;
    assert!((w.damage() - expected_damage).abs() < 1e-12);
    assert!((w.damage() - 0.225).abs() < 1e-12);
    assert!((w.baseline_damage() - expected_baseline).abs() < 1e-12);
    assert!((w.prevented_damage() - (1.05 - 0.225)).abs() < 1e-12);
    assert!((w.prevented_fraction() - 0.825 / 1.05).abs() < 1e-12);
}

#[test]
fn damage_never_exceeds_the_baseline() {
    // Noisy growth and weak, random suppression: tick by tick, damage ≤ baseline.
    let mut w = unit_with(&[
        ("growth = 0.0", "growth = 0.03"),
        ("growth_noise = 0.0", "growth_noise = 0.2"),
        ("quality = { f = 1.0 }", "quality = { f = 0.5 }"),
        ("step = 0.1", "step = 0.01"),
    ]);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..1000 {
        let c = if rng.random_bool(0.5) {
            vec![hit(0, 0)]
        } else {
            vec![]
        };
        let report = w.step(&c);
        assert!(report.damage <= report.baseline_damage + 1e-15);
        let f = &w.fires()[0];
        assert!(f.intensity <= w.baseline_intensity(0).unwrap());
        assert!((0.0..=1.0).contains(&f.intensity));
    }
    assert!(w.damage() < w.baseline_damage());
    assert!((0.0..=1.0).contains(&w.prevented_fraction()));
}

fn with_arrivals(seed: u64) -> World {
    unit_with(&[
        ("seed = 7", &format!("seed = {seed}")),
        ("arrival_rate = 0.0", "arrival_rate = 0.05"),
        ("growth = 0.0", "growth = 0.01"),
    ])
}

#[test]
fn arrivals_are_seeded_and_independent_of_robots() {
    let (mut a, mut b, mut c) = (with_arrivals(5), with_arrivals(5), with_arrivals(6));
    for t in 0..2000u32 {
        for id in a.step(&[]).appeared {
            let f = &a.fires()[id as usize];
            assert_eq!(f.appeared_tick, t + 1);
            assert!((0.3..=0.5).contains(&f.intensity), "{f:?}");
        }
        // Robot b works the first fire and wanders: arrivals must not care.
        let cmd = RobotCommand {
            robot: 0,
            velocity: Point::new((f64::from(t) * 0.1).cos(), (f64::from(t) * 0.1).sin()),
            suppress: Some(0),
        };
        b.step(&[cmd]);
        c.step(&[]);
    }
    let key = |w: &World| -> Vec<(u32, usize, u32, Point)> {
        w.fires()
            .iter()
            .map(|f| (f.id, f.fire_type, f.appeared_tick, f.position))
            .collect()
    };
    assert_eq!(key(&a), key(&b));
    assert_ne!(key(&a), key(&c));
    // Poisson(0.05) over ticks 0..=2000: mean 100.05, sd 10.
    let arrivals = a.fires().len() - 1;
    assert!((60..=140).contains(&arrivals), "{arrivals} arrivals");
    let arena = a.scenario().arena();
    let wall = a.scenario().obstacles()[0];
    for f in &a.fires()[1..] {
        assert!(arena.contains(f.position));
        assert!(wall.distance_to(f.position) >= 2.0 - 1e-9, "{f:?}");
    }
    // Ids are dense and in order of appearance.
    for (i, f) in a.fires().iter().enumerate() {
        assert_eq!(f.id as usize, i);
    }
    assert!(
        a.fires()
            .windows(2)
            .all(|p| p[0].appeared_tick <= p[1].appeared_tick)
    );
}

#[test]
fn sensing_respects_range_and_walls() {
    let text = UNIT.replace(
        "[suppression]",
        "[[fires]]\nat = [40.0, 20.0]\ntype = \"f\"\nintensity = 0.35\n\n\
         [[fires]]\nat = [27.0, 39.0]\ntype = \"f\"\nintensity = 0.35\n\n\
         [[fires]]\nat = [5.0, 20.0]\ntype = \"f\"\nintensity = 0.35\n\n[suppression]",
    );
    let mut w = world_from(&text.replace("sensor_range = 40.0", "sensor_range = 30.0"));
    // Robot at (10, 20). Fire 0 (12, 20): seen. Fire 1 (40, 20): behind the wall.
    // Fire 2 (27, 39): the sight line passes above the wall's top end (y 35), in range
    // (25.5 m): seen.
    // Fire 3 (5, 20): seen.
    let s = w.sense(0).unwrap();
    let seen: Vec<u32> = s.fires.iter().map(|f| f.fire).collect();
    assert_eq!(seen, vec![0, 2, 3]);
    assert_eq!(s.position, Point::new(10.0, 20.0));
    assert_eq!(s.tick, 0);
    assert!(
        (s.fires[1].distance - Point::new(10.0, 20.0).distance(Point::new(27.0, 39.0))).abs()
            < 1e-12
    );
    assert!(w.sense(1).is_none());
    // Move down to y = 10: fire 2 is now out of range (33.6 m less its radius).
    for _ in 0..20 {
        w.step(&[go(0, 0.0, -1.0)]);
    }
    let seen: Vec<u32> = w.sense(0).unwrap().fires.iter().map(|f| f.fire).collect();
    assert_eq!(seen, vec![0, 3]);

    // Range counts to the fire's edge: a fire 19 m away with radius 2·√0.35 ≈ 1.18 m is seen
    // with a range just above 17.82 m, not just below.
    let far = UNIT
        .replace("at = [12.0, 20.0]", "at = [10.0, 39.0]")
        .replace("[[obstacles]]\nfrom = [25.0, 5.0]\nto = [25.0, 35.0]\n", "");
    let edge = 19.0 - 2.0 * 0.35f64.sqrt();
    let w = world_from(&far.replace(
        "sensor_range = 40.0",
        &format!("sensor_range = {}", edge - 0.01),
    ));
    assert!(w.sense(0).unwrap().fires.is_empty());
    let w = world_from(&far.replace(
        "sensor_range = 40.0",
        &format!("sensor_range = {}", edge + 0.01),
    ));
    assert_eq!(w.sense(0).unwrap().fires.len(), 1);
}

#[test]
fn whole_runs_are_deterministic() {
    let scenario = Scenario::paper()
        .unwrap()
        .with_overrides(None, Some(300), None)
        .unwrap();
    let run = || {
        let mut w = World::new(&scenario);
        let mut log = Vec::new();
        while !w.finished() {
            let c = super::allocation_check::nearest_commands(&w, None, None);
            log.push(w.step(&c));
        }
        (log, w.robots().to_vec(), w.fires().to_vec(), w.damage())
    };
    assert_eq!(run(), run());
}

#[test]
fn crews_limit_who_works_a_fire() {
    // 6 robots spread around, room for 2 at the fire: the 2 nearest its centre work it.
    let mut w = unit_with(&[
        ("count = 1\nspawn", "count = 6\nspawn"),
        ("count = 1\nradius", "count = 6\nradius"),
        (
            "spawn = { min = [10.0, 20.0], max = [10.0, 20.0] }",
            "spawn = { min = [10.0, 18.0], max = [14.0, 22.0] }",
        ),
        ("suppression_range = 2.0", "suppression_range = 10.0"),
        (
            "initial_intensity = [0.3, 0.5]",
            "initial_intensity = [0.3, 0.5]\ncrews = 2",
        ),
        ("step = 0.1", "step = 0.01"),
    ]);
    let fire = w.fires()[0].position;
    let mut by_distance: Vec<(f64, u32)> = w
        .robots()
        .iter()
        .map(|r| (r.position.distance(fire), r.id))
        .collect();
    by_distance.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut nearest: Vec<u32> = by_distance[..2].iter().map(|p| p.1).collect();
    nearest.sort_unstable();
    let batteries: Vec<f64> = w.robots().iter().map(|r| r.battery).collect();

    let commands: Vec<RobotCommand> = (0..6).rev().map(|i| hit(i, 0)).collect();
    let report = w.step(&commands);
    let workers: Vec<u32> = report.attempts.iter().map(|a| a.robot).collect();
    assert_eq!(workers, nearest);
    assert_eq!(report.crowded_out, 4);
    assert_eq!(report.refused_suppressions, 0);
    for r in w.robots() {
        let result = r.last_suppression.unwrap().result;
        if nearest.contains(&r.id) {
            assert_eq!(result, AttemptResult::Success);
            assert!((r.battery - (batteries[r.id as usize] - 0.5)).abs() < 1e-12);
        } else {
            // Crowded out: told so, and it spent nothing.
            assert_eq!(result, AttemptResult::CrowdedOut);
            assert_eq!(r.battery, batteries[r.id as usize]);
        }
    }
    assert!((w.fires()[0].intensity - (0.35 - 0.02)).abs() < 1e-12);
}

#[test]
fn sensing_tells_a_robot_what_came_of_its_last_attempt() {
    let mut w = unit_with(&[("quality = { f = 1.0 }", "quality = { f = 0.0 }")]);
    assert_eq!(w.sense(0).unwrap().last_suppression, None);
    w.step(&[hit(0, 0)]);
    let last = w.sense(0).unwrap().last_suppression.unwrap();
    assert_eq!(
        last,
        LastSuppression {
            tick: 0,
            fire: 0,
            result: AttemptResult::Failure
        }
    );
    w.step(&[hit(0, 7)]);
    assert_eq!(
        w.sense(0).unwrap().last_suppression.unwrap().result,
        AttemptResult::Refused
    );
    // Kept until the next suppression command.
    w.step(&[]);
    assert_eq!(w.sense(0).unwrap().last_suppression.unwrap().tick, 1);
}

use bus::{AttemptOutcome, RobotReport, UNLIMITED};
use nav::{Point, distance};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::estimate::logistic_step;
use crate::testing::*;
use crate::{Analyzer, AnalyzerConfig, Objective, ReportError};

#[test]
fn bad_reports_are_rejected_counted_and_change_nothing() {
    let mut a = scene(&[((30.0, 40.0), 300.0)]);
    let before = a.snapshot().unwrap();
    let cases: Vec<(RobotReport, &str)> = vec![
        (
            RobotReport {
                robot_kind: 5,
                ..report(0, 1, 0, (1.0, 1.0))
            },
            "robot_kind",
        ),
        (report(0, 1, 0, (f32::NAN, 1.0)), "position.x"),
        (
            seeing(report(0, 1, 0, (1.0, 1.0)), 3, 9, (2.0, 2.0), 0.5),
            "detections[0].fire_type",
        ),
        (
            seeing(report(0, 1, 0, (1.0, 1.0)), 3, 0, (2.0, 2.0), 1.5),
            "detections[0].intensity",
        ),
        (
            seeing(report(0, 1, 0, (1.0, 1.0)), 7, 0, FIRE, 0.5),
            "detections[0].fire_type",
        ),
        (
            attempt(report(0, 1, 0, (1.0, 1.0)), 7, 0, AttemptOutcome(9)),
            "last_attempt",
        ),
    ];
    for (r, field) in &cases {
        match a.observe(r) {
            Err(ReportError::Field { field: f, .. }) => assert_eq!(&f, field),
            other => panic!("{field}: {other:?}"),
        }
    }
    assert!(matches!(
        a.observe(&report(ROBOTS, 1, 0, (1.0, 1.0))),
        Err(ReportError::UnknownRobot { .. })
    ));
    assert_eq!(a.counters().rejected_reports, cases.len() as u64 + 1);
    assert_eq!(a.status(0).rejected, cases.len() as u64 + 1);
    // Apart from the count, nothing changed.
    let mut restored = Analyzer::restore(config(), &paper_map(), &before).unwrap();
    assert_eq!(restored.build_problem(1), a.build_problem(1));
}

/// A suppression attempt: (tick, fire, outcome).
type Attempt = (u64, u32, AttemptOutcome);

/// A small world in the test: fires grow by the noisy logistic law and lose `step` per
/// success; robots drive straight to their goal (all fires lie on the robots' side of the
/// wall) and attempt with their TRUE quality once within reach.
struct MiniWorld {
    fires: Vec<(u32, (f64, f64), f64, bool)>, // (type, centre, intensity, burning)
    robots: Vec<((f64, f64), f64, Option<Attempt>)>, // position, battery, last attempt
}

const TRUTH: [[f64; 2]; 2] = [[0.85, 0.1], [0.15, 0.15]];

/// The mini world keeps its points as tuples.
fn pt((x, y): (f64, f64)) -> Point {
    Point::new(x, y)
}

fn radius_of(fire_type: u32, intensity: f64) -> f64 {
    [6.0, 4.5][fire_type as usize] * intensity.sqrt()
}

/// Greedy maximum marginal return on the problem's objective with capacities: a stand-in for
/// the planner, enough to close the loop.
fn greedy(header: &bus::ProblemHeader, candidates: &[bus::Candidate]) -> Vec<(u32, u32)> {
    let goals = header.goals();
    let additive = header.objective == bus::ProblemObjective::ADDITIVE;
    // Saturating: the goal's miss probability; additive: its summed effect.
    let mut state = vec![if additive { 0.0 } else { 1.0 }; goals.len()];
    let mut crew = vec![0u32; goals.len()];
    let mut taken = std::collections::BTreeSet::new();
    let mut orders = Vec::new();
    loop {
        let gain = |c: &bus::Candidate| {
            let (j, e) = (c.goal as usize, f64::from(c.effect));
            let marginal = if additive {
                e.min(1.0 - state[j]).max(0.0)
            } else {
                e * state[j]
            };
            goals[j].weight * marginal
        };
        let best = candidates
            .iter()
            .filter(|c| !taken.contains(&c.robot))
            .filter(|c| {
                let cap = goals[c.goal as usize].capacity;
                cap == UNLIMITED || crew[c.goal as usize] < cap
            })
            .map(|c| (gain(c), c))
            .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.robot.cmp(&a.1.robot)));
        let Some((g, c)) = best else { break };
        if g <= 0.0 {
            break;
        }
        let j = c.goal as usize;
        taken.insert(c.robot);
        crew[j] += 1;
        if additive {
            state[j] += f64::from(c.effect);
        } else {
            state[j] *= 1.0 - f64::from(c.effect);
        }
        orders.push((c.robot, c.goal));
    }
    orders
}

/// Runs the loop for `ticks` ticks; returns the Analyzer, the fires that went out (with the
/// tick) and the summed epoch rewards.
fn run_loop(config: AnalyzerConfig, ticks: u64) -> (Analyzer, Vec<(u32, u64)>, f64) {
    let map = paper_map();
    let sight = nav::Map {
        width: 100.0,
        height: 80.0,
        obstacles: vec![nav::Segment {
            a: Point::new(50.0, 20.0),
            b: Point::new(50.0, 60.0),
        }],
    };
    let mut a = Analyzer::new(config, &map).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2013);
    let mut w = MiniWorld {
        fires: vec![
            (0, (30.0, 62.0), 0.4, true),
            (1, (34.0, 20.0), 0.4, true),
            (0, (40.0, 40.0), 0.3, true),
        ],
        robots: (0..ROBOTS)
            .map(|i| ((6.0, 8.0 + 3.2 * f64::from(i)), 300.0, None))
            .collect(),
    };
    // 16 water robots (enough for two brush crews), 4 scouts.
    let kind = |robot: u32| u32::from(robot >= 16);
    let mut orders: Vec<Option<u32>> = vec![None; ROBOTS as usize];
    let (mut rewards, mut out_ticks) = (0.0, Vec::new());
    for tick in 0..ticks {
        // Sensing and reports.
        for (id, &(p, battery, last)) in w.robots.iter().enumerate() {
            let k = kinds()[kind(id as u32) as usize];
            let mut r = report(id as u32, tick, kind(id as u32), (p.0 as f32, p.1 as f32));
            r.battery = battery as f32;
            let mut seen: Vec<(f64, usize)> = w
                .fires
                .iter()
                .enumerate()
                .filter(|(_, f)| f.3)
                .map(|(j, f)| (distance(pt(p), pt(f.1)), j))
                .filter(|&(d, j)| {
                    let f = w.fires[j];
                    d - radius_of(f.0, f.2) <= f64::from(k.sensor_range)
                        && sight.line_of_sight(pt(p), pt(f.1))
                })
                .collect();
            seen.sort_by(|x, y| x.0.total_cmp(&y.0));
            for &(_, j) in &seen {
                let f = w.fires[j];
                r = seeing(r, j as u32, f.0, (f.1.0 as f32, f.1.1 as f32), f.2 as f32);
                r.detections[r.n_detections as usize - 1].radius = radius_of(f.0, f.2) as f32;
            }
            if let Some((t, fire, outcome)) = last {
                r = attempt(r, fire, t, outcome);
            }
            a.observe(&r).unwrap();
        }
        a.end_of_tick(tick);
        if a.should_plan(tick) {
            let (header, candidates) = a.build_problem(tick);
            rewards += header.reward;
            let plan = greedy(&header, &candidates);
            let (asg, slice) = assignment_for(&header, &plan);
            a.on_assignment(&asg, &slice).unwrap();
            orders = vec![None; ROBOTS as usize];
            for (robot, goal) in plan {
                orders[robot as usize] = Some(header.goals()[goal as usize].fire);
            }
        }
        // The world's step: suppression, motion, growth.
        let mut hits = vec![0u32; w.fires.len()];
        for (id, robot) in w.robots.iter_mut().enumerate() {
            let Some(fire) = orders[id] else { continue };
            let (ft, at, intensity, burning) = w.fires[fire as usize];
            if !burning || robot.1 <= 6.0 {
                continue;
            }
            let k = kinds()[kind(id as u32) as usize];
            let gap = distance(pt(robot.0), pt(at)) - radius_of(ft, intensity);
            if gap <= f64::from(k.suppress_range) {
                let ok = rng.random_bool(TRUTH[kind(id as u32) as usize][ft as usize]);
                hits[fire as usize] += u32::from(ok);
                robot.1 -= f64::from(k.drain_per_suppress);
                robot.2 = Some((
                    tick,
                    fire,
                    if ok {
                        AttemptOutcome::SUCCESS
                    } else {
                        AttemptOutcome::FAILURE
                    },
                ));
            } else {
                let step = (f64::from(k.speed_limit) * 0.5).min(gap - 1.0).max(0.0);
                let d = distance(pt(robot.0), pt(at));
                robot.0 = (
                    robot.0.0 + (at.0 - robot.0.0) * step / d,
                    robot.0.1 + (at.1 - robot.0.1) * step / d,
                );
                robot.1 -= f64::from(k.drain_per_metre) * step;
            }
        }
        for (j, f) in w.fires.iter_mut().enumerate() {
            if !f.3 {
                continue;
            }
            let after = f.2 - 0.001 * f64::from(hits[j]);
            let g = [0.024, 0.02][f.0 as usize] + 0.005 * (rng.random::<f64>() - 0.5);
            f.2 = logistic_step(after, g);
            if after <= 0.02 || f.2 <= 0.02 {
                f.3 = false;
                out_ticks.push((j as u32, tick));
            }
        }
    }
    (a, out_ticks, rewards)
}

/// The Analyzer's lists, learning and reward in a closed loop. With the rate-share effect the
/// additive objective `min(1, Σ e)` reads "the crew beats the fire within the horizon", and a
/// greedy planner concentrates the water robots on one brush fire at a time.
#[test]
fn in_the_loop_the_analyzer_learns_and_its_lists_follow_the_world() {
    let mut cfg = config();
    cfg.objective = Objective::Additive;
    let (a, out_ticks, rewards) = run_loop(cfg, 800);
    // Both brush fires were beaten by the water robots; the fuel fire (no good robot for it)
    // still burns.
    let out: Vec<u32> = out_ticks.iter().map(|o| o.0).collect();
    assert!(
        out.contains(&0) && out.contains(&2) && !out.contains(&1),
        "{out_ticks:?}"
    );
    // The GoalList followed: the fires that went out left it (robots were in sight of them),
    // the burning one stayed.
    assert!(a.threat(0).is_none() && a.threat(2).is_none());
    assert!(a.threat(1).is_some());
    assert_eq!(a.counters().goals_inserted, 3);
    assert_eq!(a.counters().goals_removed, 2);
    assert_eq!(a.counters().reappeared, 0);
    // Learning: every cell with enough attempts moved from its prior toward the truth.
    let mut cells = 0;
    for (t, truth_row) in TRUTH.iter().enumerate() {
        for (k, &truth) in truth_row.iter().enumerate() {
            let (s, f) = a.quality().counts(t, k);
            if s + f < 50 {
                continue;
            }
            cells += 1;
            let learned = a.quality().estimate(t, k);
            let prior = a.quality().prior(t, k);
            assert!(
                (learned - truth).abs() < (prior - truth).abs() && (learned - truth).abs() < 0.08,
                "type {t} on fire type {k}: learned {learned}, prior {prior}, truth {truth} after {}",
                s + f
            );
        }
    }
    assert!(cells >= 3, "{cells} cells with evidence");
    // Growth was learned near the truth for brush, and the reward of the epochs was positive.
    assert!(
        (a.growth_rate(0) - 0.024).abs() < 0.004,
        "{}",
        a.growth_rate(0)
    );
    assert!(rewards > 0.0, "{rewards}");
}

use bus::{
    ATTEMPT_CROWDED_OUT, ATTEMPT_FAILURE, ATTEMPT_REFUSED, ATTEMPT_SUCCESS, AssignmentHeader,
    FireSeen, Limits, MAX_SEEN_FIRES, Meta, NONE, REPORT_BYE, REPORT_HELLO, REPORT_TICK, RobotKind,
    RobotOrder, RobotReport, SCHEMA_VERSION, UNLIMITED, Validate, Wall, WorldMap,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::estimate::logistic_step;
use robot_proc::nav::distance;

const ROBOTS: u32 = 20;

fn kinds() -> [RobotKind; 2] {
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

/// The paper's arena (100 m × 80 m) with the given walls.
/// A wall from one end to the other.
type WallEnds = ((f32, f32), (f32, f32));

fn world_map(walls: &[WallEnds]) -> WorldMap {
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
fn paper_map() -> WorldMap {
    world_map(&[((50.0, 20.0), (50.0, 60.0))])
}

const CONFIG: &str = r#"{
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

fn config() -> AnalyzerConfig {
    AnalyzerConfig::from_json(CONFIG, "test.json").unwrap()
}

fn analyzer() -> Analyzer {
    Analyzer::new(config(), &paper_map()).unwrap()
}

fn report(robot: u32, tick: u64, kind: u32, at: (f32, f32)) -> RobotReport {
    RobotReport {
        meta: Meta {
            schema: SCHEMA_VERSION,
            sender: robot,
            seq: tick + 1,
            sent_ns: 1_000_000 * (tick + 1) + u64::from(robot),
        },
        tick,
        kind: REPORT_TICK,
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

fn seeing(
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

fn attempt(mut r: RobotReport, fire: u32, tick: u64, outcome: u32) -> RobotReport {
    r.last_attempt = outcome;
    r.last_attempt_fire = fire;
    r.last_attempt_tick = tick;
    r
}

fn stamped(mut header: bus::ProblemHeader) -> bus::ProblemHeader {
    header.meta.schema = SCHEMA_VERSION;
    header
}

fn assignment_for(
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

const FIRE: (f32, f32) = (40.0, 40.0);

// ---------------------------------------------------------------------------------------------
// GoalList

#[test]
fn goal_is_inserted_on_first_detection_with_its_report_time() {
    let mut a = analyzer();
    assert!(!a.end_of_tick(0), "nothing reported, nothing changed");
    let r = seeing(report(0, 1, 0, (30.0, 40.0)), 7, 1, FIRE, 0.4);
    a.observe(&r).unwrap();
    assert!(a.end_of_tick(1), "a new goal is a change");
    let threat = a.threat(7).unwrap();
    assert_eq!(threat.detected_ns, r.meta.sent_ns);
    assert_eq!(threat.first_seen_tick, 1);
    assert_eq!(threat.fire_type, 1);
    assert_eq!(a.goals().count(), 1);
    assert_eq!(a.counters().goals_inserted, 1);
    // Seen again: no new goal, no change; the latest intensity is kept.
    a.observe(&seeing(report(0, 2, 0, (30.0, 40.0)), 7, 1, FIRE, 0.45))
        .unwrap();
    assert!(!a.end_of_tick(2));
    assert_eq!(a.goals().count(), 1);
    assert!((a.threat(7).unwrap().intensity - 0.45).abs() < 1e-6);
    assert_eq!(a.threat(7).unwrap().detected_ns, r.meta.sent_ns);
}

#[test]
fn goal_is_removed_only_when_a_robot_in_range_and_in_sight_does_not_see_it() {
    let mut a = analyzer();
    a.observe(&seeing(report(0, 0, 0, (30.0, 40.0)), 7, 0, FIRE, 0.4))
        .unwrap();
    a.end_of_tick(0);

    // Behind the wall, 20 m away (within the 25 m range): no evidence.
    a.observe(&report(1, 1, 0, (60.0, 40.0))).unwrap();
    // In sight but out of range (30 m > 25 m − margin).
    a.observe(&report(2, 1, 0, (10.0, 40.0))).unwrap();
    // In range and sight, but its 8 detections are all nearer: the list may have been cut.
    // (A scout: 65 m range; the fire is 42 m away in clear sight.)
    let mut crowded = report(3, 1, 1, (10.0, 70.0));
    for k in 0..MAX_SEEN_FIRES as u32 {
        crowded = seeing(crowded, 100 + k, 0, (12.0 + k as f32, 75.0), 0.3);
    }
    a.observe(&crowded).unwrap();
    a.end_of_tick(1);
    assert!(a.threat(7).is_some(), "no robot had a clear view");
    assert_eq!(a.counters().goals_removed, 0);

    // A robot in range and in sight that does not see it, while another one does in the same
    // tick: the sighting wins.
    a.observe(&report(4, 2, 0, (30.0, 45.0))).unwrap();
    a.observe(&seeing(report(5, 2, 0, (35.0, 40.0)), 7, 0, FIRE, 0.4))
        .unwrap();
    a.end_of_tick(2);
    assert!(a.threat(7).is_some());

    // In range and in sight, not seen: out.
    a.observe(&report(4, 3, 0, (30.0, 45.0))).unwrap();
    assert!(a.end_of_tick(3));
    assert!(a.threat(7).is_none());
    assert_eq!(a.goals().filter(|g| g.fire == 7).count(), 0);
    assert_eq!(a.counters().goals_removed, 1);
    let status = a.status(3);
    assert_eq!((status.goals_inserted, status.goals_removed), (1 + 8, 1));
}

#[test]
fn a_fire_seen_after_its_removal_comes_back_and_is_counted() {
    let mut a = analyzer();
    a.observe(&seeing(report(0, 0, 0, (30.0, 40.0)), 7, 0, FIRE, 0.4))
        .unwrap();
    a.end_of_tick(0);
    a.observe(&report(0, 1, 0, (30.0, 40.0))).unwrap();
    a.end_of_tick(1);
    assert!(a.threat(7).is_none());
    a.observe(&seeing(report(0, 2, 0, (30.0, 40.0)), 7, 0, FIRE, 0.4))
        .unwrap();
    a.end_of_tick(2);
    assert!(a.threat(7).is_some());
    assert_eq!(a.counters().reappeared, 1);
    // The arrival is not counted twice.
    assert_eq!(a.occurrence().arrivals(0), 1);
}

#[test]
fn several_goals_per_threat_share_its_crews_and_value() {
    let mut one = analyzer();
    let mut cfg = config();
    cfg.goals_per_threat = 3;
    let mut three = Analyzer::new(cfg.clone(), &paper_map()).unwrap();
    cfg.goals_per_threat = 20;
    let mut many = Analyzer::new(cfg, &paper_map()).unwrap();
    for a in [&mut one, &mut three, &mut many] {
        a.observe(&seeing(report(0, 0, 0, (30.0, 40.0)), 7, 1, FIRE, 0.4))
            .unwrap();
        a.end_of_tick(0);
    }
    let caps = |a: &Analyzer| a.goals().map(|g| g.capacity).collect::<Vec<_>>();
    assert_eq!(caps(&one), vec![10]);
    assert_eq!(caps(&three), vec![4, 3, 3]);
    // More goals than crews: one robot per goal, no goal of capacity 0 (which means unlimited).
    assert_eq!(caps(&many), vec![1; 10]);
    let (h1, _) = one.build_problem(0);
    let (h3, c3) = three.build_problem(0);
    assert_eq!(h3.n_goals, 3);
    assert!(h3.goals().iter().all(|g| g.fire == 7 && g.fire_type == 1));
    let total: f64 = h3.goals().iter().map(|g| g.weight).sum();
    assert!((total - h1.goals()[0].weight).abs() < 1e-12);
    // The robot has a candidate on each goal.
    assert_eq!(c3.iter().filter(|c| c.robot == 0).count(), 3);
}

#[test]
fn capacity_comes_from_crews_and_no_crews_is_unlimited() {
    let mut cfg = config();
    cfg.fire_types[0].crews = None;
    let mut a = Analyzer::new(cfg, &paper_map()).unwrap();
    let r = seeing(report(0, 0, 0, (30.0, 40.0)), 7, 1, FIRE, 0.4);
    a.observe(&seeing(r, 8, 0, (35.0, 30.0), 0.4)).unwrap();
    a.end_of_tick(0);
    let (h, _) = a.build_problem(0);
    let cap = |fire| h.goals().iter().find(|g| g.fire == fire).unwrap().capacity;
    assert_eq!(cap(7), 10);
    assert_eq!(cap(8), UNLIMITED);
}

// ---------------------------------------------------------------------------------------------
// Estimators

#[test]
fn occurrence_frequency_is_laplace_smoothed() {
    let mut a = analyzer();
    // Three brush fires and one fuel fire appear over 100 ticks; a scout keeps them in view.
    let appear = [(10u64, 0u32), (40, 0), (70, 0), (90, 1)];
    for tick in 0..100u64 {
        let mut r = report(0, tick, 1, (30.0, 40.0));
        for (f, &(at, ft)) in appear.iter().enumerate() {
            if at <= tick {
                r = seeing(r, f as u32, ft, (35.0 + f as f32, 30.0), 0.4);
            }
        }
        a.observe(&r).unwrap();
        a.end_of_tick(tick);
    }
    let o = a.occurrence();
    assert_eq!(
        (o.arrivals(0), o.arrivals(1), o.elapsed_ticks()),
        (3, 1, 100)
    );
    assert!((o.rate(0) - 4.0 / 101.0).abs() < 1e-12);
    assert!((o.rate(1) - 2.0 / 101.0).abs() < 1e-12);
    assert!((o.probability(0) - 4.0 / 6.0).abs() < 1e-12);
    assert!((o.probability(1) - 2.0 / 6.0).abs() < 1e-12);
    // With nothing seen, every type is equally likely.
    let fresh = analyzer();
    assert_eq!(fresh.occurrence().probability(0), 0.5);
}

#[test]
fn quality_is_the_prior_without_data_and_converges_to_the_truth() {
    let mut a = analyzer();
    let cfg = config();
    for (t, rt) in cfg.robot_types.iter().enumerate() {
        for (k, &p) in rt.prior.iter().enumerate() {
            assert_eq!(a.quality().estimate(t, k), p);
        }
    }
    let status = a.status(0);
    assert_eq!(status.quality[0][1], 0.6);
    assert_eq!((status.n_kinds, status.n_fire_types), (2, 2));

    // Robot 0 (water, prior 0.6 on fuel) truly succeeds with probability 0.1.
    let truth = 0.1;
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let n = 4000u64;
    for tick in 0..n {
        let outcome = if rng.random_bool(truth) {
            ATTEMPT_SUCCESS
        } else {
            ATTEMPT_FAILURE
        };
        let r = seeing(report(0, tick + 1, 0, (38.0, 40.0)), 7, 1, FIRE, 0.4);
        a.observe(&attempt(r, 7, tick, outcome)).unwrap();
        a.end_of_tick(tick + 1);
    }
    let (s, f) = a.quality().counts(0, 1);
    assert_eq!(s + f, n);
    let expected = (10.0 * 0.6 + s as f64) / (10.0 + n as f64);
    assert!((a.quality().estimate(0, 1) - expected).abs() < 1e-12);
    // Within four standard errors of the truth.
    let se = (truth * (1.0 - truth) / n as f64).sqrt();
    assert!(
        (a.quality().estimate(0, 1) - truth).abs() < 4.0 * se,
        "{} vs {truth}",
        a.quality().estimate(0, 1)
    );
    // The other cells kept their priors.
    assert_eq!(a.quality().estimate(0, 0), 0.7);
    assert_eq!(a.quality().estimate(1, 1), 0.3);
    assert!((f64::from(a.status(n).quality[0][1]) - a.quality().estimate(0, 1)).abs() < 1e-6);
}

#[test]
fn an_attempt_repeated_in_several_reports_counts_once() {
    let mut a = analyzer();
    for tick in 1..=5 {
        let r = seeing(report(0, tick, 0, (38.0, 40.0)), 7, 0, FIRE, 0.4);
        a.observe(&attempt(r, 7, 0, ATTEMPT_SUCCESS)).unwrap();
        a.end_of_tick(tick);
    }
    assert_eq!(a.quality().counts(0, 0), (1, 0));
    assert_eq!(a.robot(0).unwrap().successes, vec![1, 0]);
    // The next attempt counts.
    let r = seeing(report(0, 6, 0, (38.0, 40.0)), 7, 0, FIRE, 0.4);
    a.observe(&attempt(r, 7, 5, ATTEMPT_FAILURE)).unwrap();
    assert_eq!(a.quality().counts(0, 0), (1, 1));
}

#[test]
fn crowded_out_and_refused_attempts_are_not_evidence() {
    let mut a = analyzer();
    a.observe(&seeing(report(0, 0, 0, (38.0, 40.0)), 7, 0, FIRE, 0.4))
        .unwrap();
    a.end_of_tick(0);
    for (tick, outcome) in [(1, ATTEMPT_CROWDED_OUT), (2, ATTEMPT_REFUSED)] {
        let r = seeing(report(0, tick + 1, 0, (38.0, 40.0)), 7, 0, FIRE, 0.4);
        a.observe(&attempt(r, 7, tick, outcome)).unwrap();
        a.end_of_tick(tick + 1);
    }
    assert_eq!(a.quality().counts(0, 0), (0, 0));
    assert_eq!(a.quality().estimate(0, 0), 0.7);
    // An attempt on a fire never seen has no fire type to learn about.
    a.observe(&attempt(
        report(1, 4, 0, (5.0, 5.0)),
        99,
        3,
        ATTEMPT_SUCCESS,
    ))
    .unwrap();
    assert_eq!(a.counters().unattributed_attempts, 1);
    assert_eq!(a.quality().counts(0, 0), (0, 0));
}

/// A fire grows by the world's noisy logistic law while seeded Bernoulli successes knock it
/// down; the reports carry what robots would see. The learned rate approaches the truth.
#[test]
fn growth_rate_is_learned_from_observed_intensities_and_successes() {
    let mut cfg = config();
    cfg.fire_types[0].growth = 0.0; // a wrong prior
    let mut a = Analyzer::new(cfg, &paper_map()).unwrap();
    let (truth, noise, step) = (0.024, 0.007, 0.001);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut intensity: f64 = 0.3;
    let mut hits_last = 0u32;
    for tick in 0..1500u64 {
        // Robots 0..6 stand at the fire; each reports its attempt of the previous tick.
        for robot in 0..6u32 {
            let mut r = seeing(
                report(robot, tick, 0, (38.0, 38.0 + robot as f32)),
                7,
                0,
                FIRE,
                intensity as f32,
            );
            if tick > 0 {
                let outcome = if robot < hits_last {
                    ATTEMPT_SUCCESS
                } else {
                    ATTEMPT_FAILURE
                };
                r = attempt(r, 7, tick - 1, outcome);
            }
            a.observe(&r).unwrap();
        }
        a.end_of_tick(tick);
        // The world's step: suppression, then growth with noise.
        let hits = (0..6).filter(|_| rng.random_bool(0.7)).count() as u32;
        let gaussian: f64 = (0..12).map(|_| rng.random::<f64>()).sum::<f64>() - 6.0;
        let g = truth + noise * gaussian;
        let after = intensity - step * f64::from(hits);
        intensity = (after + g * after * (1.0 - after)).clamp(0.0, 1.0);
        hits_last = hits;
    }
    let learned = a.growth_rate(0);
    assert!(a.growth(0).unwrap().transitions() > 1400, "{intensity}");
    assert!(
        (learned - truth).abs() < 0.002,
        "learned {learned}, truth {truth}"
    );
    // The other type kept its prior.
    assert_eq!(a.growth_rate(1), 0.02);
}

// ---------------------------------------------------------------------------------------------
// The problem

/// Robots of type 0 at the given places, one threat of fuel at FIRE.
fn scene(robots: &[((f32, f32), f32)]) -> Analyzer {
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

#[test]
fn a_near_robot_gets_a_larger_effect_and_a_far_one_is_still_useful() {
    let a = scene(&[
        ((30.0, 40.0), 300.0),
        ((5.0, 40.0), 300.0),
        ((90.0, 70.0), 300.0),
    ]);
    let near = a.assess(0, 7).unwrap();
    let far = a.assess(1, 7).unwrap();
    let behind = a.assess(2, 7).unwrap();
    assert!(near.effect > far.effect, "{near:?} vs {far:?}");
    assert!(far.effect > behind.effect);
    assert!(behind.effect > 0.0);
    // Behind the wall the path goes around it: longer than the straight line.
    let straight = ((90.0f64 - 40.0).powi(2) + 30.0f64.powi(2)).sqrt();
    assert!(
        behind.path_m > straight + 1.0,
        "{} vs {straight}",
        behind.path_m
    );
    // The model's numbers, by their formulas.
    let h = a.horizon_ticks();
    let speed = f64::from(1.2f32);
    assert_eq!(h, (2.0 * 180.0 / (speed * 0.5)).ceil());
    assert_eq!(h, 600.0);
    for x in [near, far, behind] {
        assert!((x.performance - x.work_ticks / h).abs() < 1e-12);
        assert!((x.travel_ticks - x.drive_m / (speed * 0.5)).abs() < 1e-9);
        let expected = x.quality * x.performance / x.required_rate.max(1.0);
        assert!((x.effect - expected).abs() < 1e-12);
        let cost = x.drive_m + f64::from(0.3f32) * x.work_ticks;
        assert!((x.cost - cost).abs() < 1e-9);
        assert_eq!(x.quality, 0.6);
    }
    // Fuel at 0.4 grows by 0.02·0.24 per tick: about 4.8 successes per tick hold it.
    let r = a.required_rate(7).unwrap();
    assert!(
        (r - (0.02 * 0.4 * 0.6 + 0.38 / h) / 0.001).abs() < 1e-5,
        "{r}"
    );
    let (_, candidates) = a.clone().build_problem(0);
    let effect = |robot| candidates.iter().find(|c| c.robot == robot).unwrap().effect;
    assert!(effect(0) > effect(1) && effect(1) > effect(2));
}

#[test]
fn the_probability_model_is_quality_times_performance() {
    let mut cfg = config();
    cfg.effect_model = EffectModel::Probability;
    let mut a = Analyzer::new(cfg, &paper_map()).unwrap();
    a.observe(&seeing(report(0, 0, 0, (30.0, 40.0)), 7, 1, FIRE, 0.4))
        .unwrap();
    a.end_of_tick(0);
    let x = a.assess(0, 7).unwrap();
    assert!((x.effect - 0.6 * x.performance).abs() < 1e-12);
}

#[test]
fn battery_ineligible_and_unreachable_pairs_are_left_out() {
    // Robot 1 is far and nearly empty; robot 2 is at its reserve.
    let mut a = scene(&[
        ((30.0, 40.0), 300.0),
        ((5.0, 40.0), 30.0),
        ((30.0, 30.0), 5.0),
    ]);
    assert_eq!(a.assess(1, 7), Err(Ineligible::Battery));
    assert_eq!(a.assess(2, 7), Err(Ineligible::Depleted));
    // Robot 1 has enough for the trip from closer by.
    let mut closer = seeing(report(1, 1, 0, (20.0, 40.0)), 7, 1, FIRE, 0.4);
    closer.battery = 30.0;
    a.observe(&closer).unwrap();
    assert!(a.assess(1, 7).is_ok());
    let mut back = report(1, 1, 0, (5.0, 40.0));
    back.battery = 30.0;
    a.observe(&back).unwrap();
    assert_eq!(a.assess(1, 7), Err(Ineligible::Battery));

    // A fire inside a closed box: no path from outside.
    let boxed = world_map(&[
        ((80.0, 60.0), (95.0, 60.0)),
        ((95.0, 60.0), (95.0, 75.0)),
        ((95.0, 75.0), (80.0, 75.0)),
        ((80.0, 75.0), (80.0, 60.0)),
    ]);
    let mut b = Analyzer::new(config(), &boxed).unwrap();
    // A robot inside the box reports it.
    b.observe(&seeing(
        report(0, 0, 0, (85.0, 65.0)),
        9,
        0,
        (88.0, 68.0),
        0.4,
    ))
    .unwrap();
    b.observe(&report(1, 0, 0, (30.0, 40.0))).unwrap();
    b.end_of_tick(0);
    assert!(b.assess(0, 9).is_ok(), "inside the box it is reachable");
    assert_eq!(b.assess(1, 9), Err(Ineligible::Unreachable));
    let (h, candidates) = b.build_problem(0);
    assert_eq!(h.n_robots, 2);
    assert!(candidates.iter().all(|c| c.robot == 0));
    let (_, candidates) = a.build_problem(1);
    assert!(candidates.iter().all(|c| c.robot == 0));
}

#[test]
fn every_candidate_and_header_pass_the_bus_validation() {
    let mut a = analyzer();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let fires: Vec<((f32, f32), u32)> = (0..12)
        .map(|k| {
            (
                (rng.random_range(5.0..95.0), rng.random_range(5.0..75.0)),
                k % 2,
            )
        })
        .collect();
    for robot in 0..ROBOTS {
        let at = (rng.random_range(2.0..98.0), rng.random_range(2.0..78.0));
        let mut r = report(robot, 0, robot % 2, at);
        r.battery = rng.random_range(0.0..250.0);
        if robot == 0 {
            for (k, &(p, ft)) in fires.iter().enumerate().take(MAX_SEEN_FIRES) {
                r = seeing(r, k as u32, ft, p, rng.random_range(0.05..1.0));
            }
        }
        if robot == 1 {
            for (k, &(p, ft)) in fires.iter().enumerate().skip(MAX_SEEN_FIRES) {
                r = seeing(r, k as u32, ft, p, rng.random_range(0.05..1.0));
            }
        }
        a.observe(&r).unwrap();
    }
    a.end_of_tick(0);
    let (header, candidates) = a.build_problem(0);
    let limits = Limits { robots: ROBOTS };
    assert_eq!(stamped(header).validate(&limits), Ok(()));
    assert_eq!(header.epoch, 1);
    assert_eq!(header.n_goals, 12);
    assert!(!candidates.is_empty());
    for c in &candidates {
        assert_eq!(c.validate(&limits), Ok(()), "{c:?}");
        assert!((0.0..=1.0).contains(&c.effect) && c.cost >= 0.0);
        assert!(c.goal < header.n_goals);
    }
    assert!(candidates.len() <= (header.n_robots * header.n_goals) as usize);
    for g in header.goals() {
        assert!(g.weight > 0.0 && g.weight <= 0.7);
    }
    // Epochs increase.
    let (next, _) = a.build_problem(1);
    assert_eq!(next.epoch, 2);
    assert_eq!(a.status(1).published_epoch, 2);
    assert_eq!(a.status(2).published_epoch, 0);
    assert_eq!(a.status(1).validate(&limits), Ok(()));
}

#[test]
fn goal_value_weighs_danger_by_the_intensity_at_stake() {
    let mut a = analyzer();
    let r = seeing(report(0, 0, 0, (30.0, 40.0)), 1, 1, (40.0, 40.0), 0.2);
    a.observe(&seeing(r, 2, 1, (40.0, 30.0), 0.6)).unwrap();
    a.end_of_tick(0);
    let (small, big) = (a.goal_weight(1).unwrap(), a.goal_weight(2).unwrap());
    assert!(big > small && small > 0.0);
    let h = a.horizon_ticks();
    let expected = 0.7 * estimate::mean_logistic(f64::from(0.6f32), 0.02, h);
    assert!((big - expected).abs() < 1e-12);
    // The paper's reading: P_k q_k, the same for both.
    let mut cfg = config();
    cfg.goal_value = GoalValue::Paper;
    let mut p = Analyzer::new(cfg, &paper_map()).unwrap();
    let r = seeing(report(0, 0, 0, (30.0, 40.0)), 1, 1, (40.0, 40.0), 0.2);
    p.observe(&seeing(r, 2, 1, (40.0, 30.0), 0.6)).unwrap();
    p.end_of_tick(0);
    let expected = p.occurrence().probability(1) * 0.7;
    assert_eq!(p.goal_weight(1), Some(expected));
    assert_eq!(p.goal_weight(2), Some(expected));
}

#[test]
fn mean_logistic_matches_a_numeric_integral() {
    for (i0, g) in [
        (0.4, 0.024),
        (0.05, 0.02),
        (0.9, -0.01),
        (0.3, 0.0),
        (0.5, -0.8),
    ] {
        let h = 800.0;
        let a = (1.0 - i0) / i0;
        let n = 200_000;
        let numeric: f64 = (0..n)
            .map(|k| {
                let t = (k as f64 + 0.5) * h / n as f64;
                1.0 / (1.0 + a * (-g * t).exp())
            })
            .sum::<f64>()
            / n as f64;
        let ours = estimate::mean_logistic(i0, g, h);
        assert!(
            (ours - numeric).abs() < 1e-6,
            "I0 {i0}, g {g}: {ours} vs {numeric}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// RobotList

#[test]
fn robots_leave_on_bye_on_loss_and_after_missed_ticks() {
    let mut a = analyzer();
    for id in 0..4 {
        let mut hello = report(id, 0, 0, (0.0, 0.0));
        hello.kind = REPORT_HELLO;
        a.observe(&hello).unwrap();
    }
    assert!(!a.end_of_tick(0), "HELLO alone does not place a robot");
    assert_eq!(a.active_robots(), 0);
    for tick in 1..=3 {
        for id in 0..4 {
            a.observe(&report(id, tick, 0, (10.0, 10.0 + id as f32)))
                .unwrap();
        }
        let changed = a.end_of_tick(tick);
        assert_eq!(changed, tick == 1);
    }
    assert_eq!(a.active_robots(), 4);

    let mut bye = report(0, 4, 0, (10.0, 10.0));
    bye.kind = REPORT_BYE;
    a.observe(&bye).unwrap();
    a.robot_lost(1);
    for tick in 4..=8 {
        a.observe(&report(2, tick, 0, (10.0, 12.0))).unwrap();
        a.end_of_tick(tick);
    }
    assert_eq!(a.robot(0).unwrap().state, RobotState::Left);
    assert_eq!(a.robot(1).unwrap().state, RobotState::Lost);
    assert_eq!(a.robot(2).unwrap().state, RobotState::Active);
    // Robot 3 was last heard at tick 3 and missed 4..=8: five ticks.
    assert_eq!(a.robot(3).unwrap().state, RobotState::Silent);
    assert_eq!(a.active_robots(), 1);
    // Gone robots are not taken back; a silent one is.
    assert_eq!(
        a.observe(&report(1, 9, 0, (10.0, 11.0))),
        Err(ReportError::Retired { robot: 1 })
    );
    a.observe(&report(3, 9, 0, (10.0, 13.0))).unwrap();
    assert!(a.end_of_tick(9));
    assert_eq!(a.active_robots(), 2);
    assert_eq!(a.counters().rejected_reports, 0);
}

#[test]
fn the_resource_list_follows_the_reports() {
    let mut a = analyzer();
    let mut r = report(3, 5, 1, (12.0, 34.0));
    r.battery = 123.5;
    r.cpu_time_us = 4567;
    r.rss_kib = 8910;
    r.status = 2;
    r.assignment_epoch = 4;
    a.observe(&r).unwrap();
    a.end_of_tick(5);
    let e = a.robot(3).unwrap();
    assert_eq!(
        (e.kind, e.battery, e.cpu_time_us, e.rss_kib),
        (1, 123.5, 4567, 8910)
    );
    assert_eq!(
        (e.status, e.assignment_epoch, e.last_heard),
        (2, 4, Some(5))
    );
    assert_eq!(e.position, (12.0, 34.0));
}

#[test]
fn a_robot_running_dry_is_a_change() {
    let mut a = scene(&[((30.0, 40.0), 300.0)]);
    a.build_problem(0);
    let mut r = report(0, 1, 0, (30.0, 40.0));
    r.battery = 3.0;
    a.observe(&seeing(r, 7, 1, FIRE, 0.4)).unwrap();
    assert!(a.end_of_tick(1));
    assert!(a.should_plan(1));
}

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
            attempt(report(0, 1, 0, (1.0, 1.0)), 7, 0, 9),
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

// ---------------------------------------------------------------------------------------------
// Planning cadence, assignments, reward

#[test]
fn planning_is_due_every_epoch_or_on_change() {
    let mut a = analyzer();
    a.observe(&report(0, 0, 0, (30.0, 40.0))).unwrap();
    a.end_of_tick(0);
    assert!(a.should_plan(0));
    a.build_problem(0);
    for tick in 1..10 {
        a.observe(&report(0, tick, 0, (30.0, 40.0))).unwrap();
        assert!(!a.end_of_tick(tick));
        assert!(!a.should_plan(tick), "tick {tick}");
    }
    assert!(a.should_plan(10));
    a.build_problem(10);
    a.observe(&seeing(report(0, 11, 0, (30.0, 40.0)), 7, 0, FIRE, 0.4))
        .unwrap();
    assert!(a.end_of_tick(11));
    assert!(a.should_plan(11));
}

#[test]
fn assignments_of_unknown_or_stale_epochs_are_refused() {
    let mut a = scene(&[((30.0, 40.0), 300.0), ((20.0, 40.0), 300.0)]);
    let (h1, _) = a.build_problem(0);
    let (h2, _) = a.build_problem(1);
    let (mut future, orders) = assignment_for(&h2, &[(0, 0)]);
    future.epoch = 3;
    assert!(matches!(
        a.on_assignment(&future, &orders),
        Err(AssignmentError::UnknownEpoch {
            epoch: 3,
            published: 2
        })
    ));
    let (good, orders) = assignment_for(&h2, &[(0, 0), (1, 0)]);
    a.on_assignment(&good, &orders).unwrap();
    let (epoch, map) = a.assignment().unwrap();
    assert_eq!(epoch, 2);
    assert_eq!(map.get(&0), Some(&h2.goals()[0].goal));
    let (old, orders) = assignment_for(&h1, &[]);
    assert!(matches!(
        a.on_assignment(&old, &orders),
        Err(AssignmentError::Stale {
            epoch: 1,
            current: 2
        })
    ));
    let (bad, orders) = assignment_for(&h2, &[(0, 5)]);
    assert!(matches!(
        a.on_assignment(&bad, &orders),
        Err(AssignmentError::GoalOutOfRange {
            robot: 0,
            goal: 5,
            ..
        })
    ));
    assert_eq!(a.assignment().unwrap().1.len(), 2);
}

/// A fuel fire whose growth the Analyzer knows exactly (no noise): left alone, the reward is
/// zero; knocked down, it is the danger times the intensity gap to the unsuppressed twin,
/// summed over the window's ticks; put out, the twin's whole damage counts.
#[test]
fn the_epoch_reward_is_the_damage_prevented_against_the_unsuppressed_twin() {
    let mut a = analyzer();
    let g = 0.02;
    let mut intensity = 0.4f64;
    let mut tick = 0u64;
    // Robots 0..5 stand at the fire; the first `hits` report a success of the previous tick.
    let see = |a: &mut Analyzer, tick: u64, i: f64, hits: u32| {
        for robot in 0..5 {
            let mut r = seeing(
                report(robot, tick, 0, (38.0, 38.0 + robot as f32)),
                7,
                1,
                FIRE,
                i as f32,
            );
            if robot < hits {
                r = attempt(r, 7, tick - 1, ATTEMPT_SUCCESS);
            }
            a.observe(&r).unwrap();
        }
        a.end_of_tick(tick);
    };
    see(&mut a, tick, intensity, 0);
    let (h, _) = a.build_problem(tick);
    assert_eq!(h.reward, 0.0, "no assignment yet");
    assert!(a.epoch_reward().is_none());
    let (asg, orders) = assignment_for(&h, &[(0, 0)]);
    a.on_assignment(&asg, &orders).unwrap();
    for _ in 0..10 {
        tick += 1;
        intensity = logistic_step(intensity, g);
        see(&mut a, tick, intensity, 0);
    }
    let (h, _) = a.build_problem(tick);
    // The twin and the fire are computed in f64; the fire is seen through f32.
    assert!(h.reward.abs() < 1e-5, "{}", h.reward);
    let r = a.epoch_reward().unwrap();
    assert_eq!((r.epoch, r.from_tick, r.to_tick), (1, 0, 10));

    // Epoch 2: every tick 5 successes knock the fire down before it grows.
    let (asg, orders) = assignment_for(&h, &[(0, 0)]);
    a.on_assignment(&asg, &orders).unwrap();
    let (mut twin, mut expected) = (intensity, 0.0);
    for _ in 0..10 {
        tick += 1;
        intensity = logistic_step(intensity - 0.005, g);
        twin = logistic_step(twin, g);
        see(&mut a, tick, intensity, 5);
        expected += 0.7 * (twin - f64::from(intensity as f32));
    }
    assert!((a.growth_rate(1) - g).abs() < 1e-6, "{}", a.growth_rate(1));
    let (h, _) = a.build_problem(tick);
    assert!(expected > 0.01);
    assert!(
        (h.reward - expected).abs() < 1e-6,
        "{} vs {expected}",
        h.reward
    );
    let r = a.epoch_reward().unwrap();
    assert_eq!(r.epoch, 2);
    assert_eq!(r.per_goal.len(), 1);
    assert!((r.per_goal[0].prevented_damage - expected).abs() < 1e-6);

    // Epoch 3: the fire goes out after one tick; from then on the twin's damage is prevented.
    let (asg, orders) = assignment_for(&h, &[(0, 0)]);
    a.on_assignment(&asg, &orders).unwrap();
    let twin0 = intensity;
    tick += 1;
    a.observe(&report(0, tick, 0, (38.0, 40.0))).unwrap();
    a.end_of_tick(tick);
    assert!(a.threat(7).is_none());
    let (h, _) = a.build_problem(tick);
    assert!((h.reward - 0.7 * logistic_step(twin0, g)).abs() < 1e-6);
}

// ---------------------------------------------------------------------------------------------
// Persistence and configuration

#[test]
fn snapshot_and_restore_resume_the_lists_and_the_learning() {
    let mut a = analyzer();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for tick in 0..30u64 {
        for robot in 0..6u32 {
            let mut r = report(robot, tick, robot % 2, (30.0 + robot as f32, 40.0));
            r = seeing(r, 7, 1, FIRE, 0.4 + 0.001 * tick as f32);
            if tick > 0 {
                let o = if rng.random_bool(0.4) {
                    ATTEMPT_SUCCESS
                } else {
                    ATTEMPT_FAILURE
                };
                r = attempt(r, 7, tick - 1, o);
            }
            a.observe(&r).unwrap();
        }
        a.end_of_tick(tick);
    }
    let (h, _) = a.build_problem(29);
    let (asg, orders) = assignment_for(&h, &[(0, 0)]);
    a.on_assignment(&asg, &orders).unwrap();
    let bytes = a.snapshot().unwrap();
    let mut b = Analyzer::restore(config(), &paper_map(), &bytes).unwrap();
    assert_eq!(a.status(29), b.status(29));
    assert_eq!(a.quality(), b.quality());
    assert_eq!(a.growth(1), b.growth(1));
    assert_eq!(a.occurrence(), b.occurrence());
    assert_eq!(
        a.robots().collect::<Vec<_>>(),
        b.robots().collect::<Vec<_>>()
    );
    assert_eq!(
        a.threats().collect::<Vec<_>>(),
        b.threats().collect::<Vec<_>>()
    );
    assert_eq!(a.assignment(), b.assignment());
    // Both go on identically: the repeated attempt of tick 28 still counts once.
    for x in [&mut a, &mut b] {
        let r = attempt(
            seeing(report(0, 30, 0, (30.0, 40.0)), 7, 1, FIRE, 0.43),
            7,
            28,
            ATTEMPT_SUCCESS,
        );
        x.observe(&r).unwrap();
        x.end_of_tick(30);
    }
    assert_eq!(a.quality(), b.quality());
    assert_eq!(a.build_problem(30), b.build_problem(30));
    assert_eq!(a.epoch_reward(), b.epoch_reward());

    // A snapshot that does not fit the configuration, or is garbage, is refused.
    let mut other = config();
    other.goals_per_threat = 2;
    assert!(matches!(
        Analyzer::restore(other, &paper_map(), &bytes),
        Err(AnalyzerError::Snapshot(_))
    ));
    assert!(matches!(
        Analyzer::restore(config(), &paper_map(), &bytes[..bytes.len() / 2]),
        Err(AnalyzerError::Snapshot(_))
    ));
}

#[test]
fn configuration_errors_name_the_field() {
    type Edit<'a> = &'a dyn Fn(&mut AnalyzerConfig);
    let cases: Vec<(Edit<'_>, &str)> = vec![
        (&|c| c.epoch_ticks = 0, "epoch_ticks"),
        (&|c| c.budget = Some(-1.0), "budget"),
        (&|c| c.fire_types[1].danger = 0.0, "fire_types[1].danger"),
        (&|c| c.fire_types[0].crews = Some(0), "fire_types[0].crews"),
        (
            &|c| c.fire_types[1].name = "brush".into(),
            "fire_types[1].name",
        ),
        (
            &|c| {
                c.robot_types[1].prior.pop();
            },
            "robot_types[1].prior",
        ),
        (
            &|c| c.robot_types[0].prior[1] = f64::NAN,
            "robot_types[0].prior[1]",
        ),
        (&|c| c.suppression.step = 0.0, "suppression.step"),
        (&|c| c.prior_strength = 0.0, "prior_strength"),
        (&|c| c.goals_per_threat = 0, "goals_per_threat"),
        (&|c| c.horizon_ticks = Some(0), "horizon_ticks"),
        (&|c| c.battery_reserve = 1.0, "battery_reserve"),
        (&|c| c.grid.margin = 0.1, "grid.margin"),
    ];
    for (edit, field) in cases {
        let mut c = config();
        edit(&mut c);
        let e = c.validate().unwrap_err();
        assert_eq!(e.field(), Some(field), "{e}");
    }
    // Through a file: the origin and the field are named.
    let text = CONFIG.replace("\"danger\": 0.7", "\"danger\": 1.7");
    let e = AnalyzerConfig::from_json(&text, "a.json").unwrap_err();
    assert_eq!(
        e.to_string(),
        "a.json: field `fire_types[1].danger`: 1.7 is not in (0, 1]"
    );
    // Unknown and missing fields are refused by name.
    let text = CONFIG.replace("\"epoch_ticks\"", "\"epoch_tick\"");
    let e = AnalyzerConfig::from_json(&text, "a.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("epoch_tick") && e.starts_with("a.json: "), "{e}");
    // The map must fit.
    let mut map = paper_map();
    map.n_kinds = 1;
    assert!(matches!(
        Analyzer::new(config(), &map),
        Err(AnalyzerError::Map { field, .. }) if field == "n_kinds"
    ));
    let mut map = paper_map();
    map.kinds[1].speed_limit = f32::NAN;
    assert!(matches!(
        Analyzer::new(config(), &map),
        Err(AnalyzerError::Map { field, .. }) if field == "kinds[1].speed_limit"
    ));
    // A round trip through JSON keeps everything, defaults included.
    let c = config();
    let json = serde_json::to_string(&c).unwrap();
    assert_eq!(AnalyzerConfig::from_json(&json, "x").unwrap(), c);
    assert_eq!(c.prior_strength, 10.0);
    assert_eq!(c.goals_per_threat, 1);
}

#[test]
fn per_robot_quality_is_shrunk_toward_the_type() {
    let mut cfg = config();
    cfg.per_robot_quality = true;
    let mut a = Analyzer::new(cfg, &paper_map()).unwrap();
    // Robot 0 fails 20 times on brush, robot 1 (same type) succeeds 20 times.
    for tick in 1..=20u64 {
        for (robot, outcome) in [(0, ATTEMPT_FAILURE), (1, ATTEMPT_SUCCESS)] {
            let r = seeing(
                report(robot, tick, 0, (38.0, 38.0 + robot as f32)),
                7,
                0,
                FIRE,
                0.4,
            );
            a.observe(&attempt(r, 7, tick - 1, outcome)).unwrap();
        }
        a.end_of_tick(tick);
    }
    let p_type = a.quality().estimate(0, 0);
    assert!((p_type - (10.0 * 0.7 + 20.0) / 50.0).abs() < 1e-12);
    let p0 = a.robot_quality(0, 0).unwrap();
    let p1 = a.robot_quality(1, 0).unwrap();
    assert!((p0 - 20.0 * p_type / 40.0).abs() < 1e-12);
    assert!((p1 - (20.0 * p_type + 20.0) / 40.0).abs() < 1e-12);
    assert!(p0 < p_type && p_type < p1);
    assert!(a.assess(0, 7).unwrap().effect < a.assess(1, 7).unwrap().effect);
}

#[test]
fn a_grid_per_radius_gives_the_same_paths_within_the_clearance_difference() {
    let mut cfg = config();
    cfg.grid.per_radius = true;
    let mut fine = Analyzer::new(cfg, &paper_map()).unwrap();
    let mut shared = analyzer();
    for a in [&mut fine, &mut shared] {
        a.observe(&seeing(
            report(0, 0, 1, (30.0, 40.0)),
            7,
            0,
            (80.0, 40.0),
            0.4,
        ))
        .unwrap();
        a.end_of_tick(0);
    }
    let (p_fine, p_shared) = (
        fine.assess(0, 7).unwrap().path_m,
        shared.assess(0, 7).unwrap().path_m,
    );
    // The scout (radius 0.3) on its own grid keeps 0.1 m less from the wall's end than on the
    // grid of the largest radius (0.4): its path around the wall is no longer, and only a
    // little shorter.
    assert!(
        p_fine <= p_shared + 1e-9 && p_shared - p_fine < 1.0,
        "{p_fine} vs {p_shared}"
    );
}

// ---------------------------------------------------------------------------------------------
// In the loop

/// A suppression attempt: (tick, fire, outcome).
type Attempt = (u64, u32, u32);

/// A small world in the test: fires grow by the noisy logistic law and lose `step` per
/// success; robots drive straight to their goal (all fires lie on the robots' side of the
/// wall) and attempt with their TRUE quality once within reach.
struct MiniWorld {
    fires: Vec<(u32, (f64, f64), f64, bool)>, // (type, centre, intensity, burning)
    robots: Vec<((f64, f64), f64, Option<Attempt>)>, // position, battery, last attempt
}

const TRUTH: [[f64; 2]; 2] = [[0.85, 0.1], [0.15, 0.15]];

fn radius_of(fire_type: u32, intensity: f64) -> f64 {
    [6.0, 4.5][fire_type as usize] * intensity.sqrt()
}

/// Greedy maximum marginal return on the problem's objective with capacities: a stand-in for
/// the planner, enough to close the loop.
fn greedy(header: &bus::ProblemHeader, candidates: &[bus::Candidate]) -> Vec<(u32, u32)> {
    let goals = header.goals();
    let additive = header.objective == bus::OBJECTIVE_ADDITIVE;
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
    let sight = robot_proc::nav::Map {
        width: 100.0,
        height: 80.0,
        obstacles: vec![robot_proc::nav::Segment {
            a: (50.0, 20.0),
            b: (50.0, 60.0),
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
                .map(|(j, f)| (distance(p, f.1), j))
                .filter(|&(d, j)| {
                    let f = w.fires[j];
                    d - radius_of(f.0, f.2) <= f64::from(k.sensor_range)
                        && sight.line_of_sight(p, f.1)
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
            let gap = distance(robot.0, at) - radius_of(ft, intensity);
            if gap <= f64::from(k.suppress_range) {
                let ok = rng.random_bool(TRUTH[kind(id as u32) as usize][ft as usize]);
                hits[fire as usize] += u32::from(ok);
                robot.1 -= f64::from(k.drain_per_suppress);
                robot.2 = Some((
                    tick,
                    fire,
                    if ok { ATTEMPT_SUCCESS } else { ATTEMPT_FAILURE },
                ));
            } else {
                let step = (f64::from(k.speed_limit) * 0.5).min(gap - 1.0).max(0.0);
                let d = distance(robot.0, at);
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

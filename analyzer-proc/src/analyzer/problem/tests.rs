use bus::{AttemptOutcome, Limits, MAX_SEEN_FIRES, Validate};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::Cadence;
use crate::estimate;
use crate::testing::*;
use crate::{Analyzer, EffectModel, GoalValue, Ineligible};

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
fn per_robot_quality_is_shrunk_toward_the_type() {
    let mut cfg = config();
    cfg.per_robot_quality = true;
    let mut a = Analyzer::new(cfg, &paper_map()).unwrap();
    // Robot 0 fails 20 times on brush, robot 1 (same type) succeeds 20 times.
    for tick in 1..=20u64 {
        for (robot, outcome) in [(0, AttemptOutcome::FAILURE), (1, AttemptOutcome::SUCCESS)] {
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
fn the_cadence_plans_on_change_or_when_the_epoch_is_up() {
    let mut c = Cadence::default();
    assert!(c.due(0, 10), "nothing built yet");
    assert_eq!(c.next_epoch(0), 1);
    assert!(!c.due(9, 10) && c.due(10, 10));
    c.changed();
    assert!(c.due(1, 10), "a change makes a problem due at once");
    assert!(c.close_tick(1));
    assert!(!c.close_tick(2), "the change belonged to tick 1");
    assert!(c.due(2, 10), "it stays due until a problem is built");
    assert_eq!(c.next_epoch(2), 2);
    assert!(!c.due(3, 10));
    assert_eq!((c.published_at(2), c.published_at(1)), (2, 0));
    assert_eq!((c.epoch(), c.last_tick()), (2, Some(2)));
}

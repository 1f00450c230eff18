use bus::AttemptOutcome;

use crate::estimate::logistic_step;
use crate::testing::*;
use crate::{Analyzer, AssignmentError};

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
                r = attempt(r, 7, tick - 1, AttemptOutcome::SUCCESS);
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

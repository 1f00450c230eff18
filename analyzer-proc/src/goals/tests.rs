use bus::{FireSeen, MAX_SEEN_FIRES, UNLIMITED};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{GoalList, Sighting};
use crate::Analyzer;
use crate::testing::*;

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
// The GoalList on its own

fn fire(id: u32, fire_type: u32, intensity: f32) -> FireSeen {
    FireSeen {
        id,
        fire_type,
        position: bus::Point {
            x: 10.0 + id as f32,
            y: 20.0,
        },
        intensity,
        radius: 2.0,
    }
}

#[test]
fn a_threat_is_inserted_once_and_refreshed_after() {
    let cfg = config();
    let mut list = GoalList::new();
    assert_eq!(list.sighted(&fire(4, 0, 0.3), 2, 77, &cfg), Sighting::New);
    assert_eq!(list.sighted(&fire(4, 0, 0.5), 3, 99, &cfg), Sighting::Known);
    // A late report of an earlier tick does not move the last sighting back.
    assert_eq!(list.sighted(&fire(4, 0, 0.4), 1, 11, &cfg), Sighting::Known);
    let t = list.threat(4).unwrap();
    assert_eq!(
        (t.first_seen_tick, t.last_seen_tick, t.detected_ns),
        (2, 3, 77)
    );
    assert_eq!(
        t.intensity,
        f64::from(0.4f32),
        "the newest report's figures are kept"
    );
    assert_eq!((list.len(), list.inserted(), list.removed()), (1, 1, 0));
    assert_eq!(list.check(cfg.fire_types.len()), Ok(()));
}

#[test]
fn goals_split_the_crews_without_a_goal_of_capacity_zero() {
    for goals_per_threat in 1..=15 {
        for crews in [None, Some(1), Some(2), Some(7), Some(12)] {
            let mut cfg = config();
            cfg.goals_per_threat = goals_per_threat;
            cfg.fire_types[0].crews = crews;
            let mut list = GoalList::new();
            list.sighted(&fire(1, 0, 0.4), 0, 0, &cfg);
            let goals: Vec<_> = list.goals().copied().collect();
            let expected = crews.map_or(goals_per_threat, |c| goals_per_threat.min(c));
            assert_eq!(goals.len() as u32, expected);
            assert!(goals.iter().all(|g| g.shares == expected && g.fire == 1));
            match crews {
                Some(c) => {
                    assert_eq!(goals.iter().map(|g| g.capacity).sum::<u32>(), c);
                    assert!(goals.iter().all(|g| g.capacity >= 1));
                    let (lo, hi) = (
                        goals.iter().map(|g| g.capacity).min().unwrap(),
                        goals.iter().map(|g| g.capacity).max().unwrap(),
                    );
                    assert!(hi - lo <= 1, "{goals:?}");
                }
                None => assert!(goals.iter().all(|g| g.capacity == UNLIMITED)),
            }
            assert_eq!(list.check(cfg.fire_types.len()), Ok(()));
        }
    }
}

#[test]
fn the_removal_rule_needs_absence_after_the_latest_sighting() {
    let cfg = config();
    let mut list = GoalList::new();
    list.sighted(&fire(1, 0, 0.4), 5, 0, &cfg);
    list.sighted(&fire(2, 1, 0.4), 5, 0, &cfg);
    // Absent at the tick of the sighting (another robot saw it then): not out.
    list.not_seen(5, &[], |_| true);
    assert!(list.remove_out().is_empty());
    // Absent later, but only for robots without a clear view of fire 2.
    list.not_seen(6, &[], |t| t.fire == 1);
    // A robot that sees fire 1 is no evidence against it.
    list.not_seen(7, &[fire(1, 0, 0.4)], |_| true);
    assert_eq!(list.threat(1).unwrap().absent_tick, Some(6));
    assert_eq!(list.threat(2).unwrap().absent_tick, Some(7));
    assert_eq!(list.remove_out(), vec![1, 2]);
    assert_eq!((list.len(), list.inserted(), list.removed()), (0, 2, 2));
    // The fire types are remembered after the removal.
    assert_eq!((list.fire_type(1), list.fire_type(2)), (Some(0), Some(1)));
    assert_eq!(list.check(cfg.fire_types.len()), Ok(()));
}

#[test]
fn a_fire_burning_again_gets_new_goal_ids() {
    let cfg = config();
    let mut list = GoalList::new();
    list.sighted(&fire(1, 0, 0.4), 0, 0, &cfg);
    let first: Vec<u32> = list.threat(1).unwrap().goals.clone();
    list.not_seen(1, &[], |_| true);
    list.remove_out();
    assert_eq!(list.sighted(&fire(1, 0, 0.4), 2, 0, &cfg), Sighting::Again);
    let again = &list.threat(1).unwrap().goals;
    assert!(
        again.iter().all(|g| !first.contains(g)),
        "{first:?} {again:?}"
    );
    assert_eq!(list.reappeared(), 1);
    // The new threat starts from its new sighting: old absence evidence does not carry over.
    assert!(list.remove_out().is_empty());
}

#[test]
fn growth_transitions_come_from_consecutive_sightings_net_of_successes() {
    let cfg = config();
    let suppression = cfg.suppression;
    let mut list = GoalList::new();
    let mut seen = Vec::new();
    let mut close = |list: &mut GoalList, tick| {
        list.growth_transitions(tick, suppression, |ft, after, next| {
            seen.push((tick, ft, after, next))
        })
    };
    list.sighted(&fire(1, 1, 0.5), 0, 0, &cfg);
    close(&mut list, 0);
    // Two successes at tick 0, then the fire is seen at 0.52.
    list.record_success(1, 0);
    list.record_success(1, 0);
    list.sighted(&fire(1, 1, 0.52), 1, 0, &cfg);
    close(&mut list, 1);
    // Not seen at tick 2; seen at 3: no transition from 1 to 3.
    close(&mut list, 2);
    list.sighted(&fire(1, 1, 0.53), 3, 0, &cfg);
    close(&mut list, 3);
    // Knocked down to the out threshold: no evidence of growth.
    for _ in 0..600 {
        list.record_success(1, 3);
    }
    list.sighted(&fire(1, 1, 0.01), 4, 0, &cfg);
    close(&mut list, 4);
    // Success counts are forgotten after a few ticks.
    close(&mut list, 20);
    assert!(list.threat(1).unwrap().successes.is_empty());
    let after = f64::from(0.5f32) - 2.0 * suppression.step;
    assert_eq!(seen, vec![(1, 1, after, f64::from(0.52f32))]);
}

#[test]
fn the_check_finds_broken_lists() {
    let cfg = config();
    let mut good = GoalList::new();
    good.sighted(&fire(1, 0, 0.4), 0, 0, &cfg);
    good.sighted(&fire(2, 1, 0.4), 0, 0, &cfg);
    assert_eq!(good.check(2), Ok(()));
    assert!(good.check(1).is_err(), "fire type 1 in a run of one type");

    let mut orphan_goal = good.clone();
    orphan_goal.threats.remove(&2);
    assert!(orphan_goal.check(2).is_err());
    let mut missing_goal = good.clone();
    missing_goal.goals.clear();
    assert!(missing_goal.check(2).is_err());
    let mut wrong_type = good.clone();
    wrong_type.fire_types.insert(1, 1);
    assert!(wrong_type.check(2).is_err());
    let mut miscounted = good.clone();
    miscounted.removed += 1;
    assert!(miscounted.check(2).is_err());
}

/// Seeded sequences of sightings, absences and removals: the invariants hold after every step,
/// goal ids are never reused, and a threat only goes when it was seen absent after its latest
/// sighting.
#[test]
fn random_sequences_keep_the_invariants() {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let mut cfg = config();
    cfg.goals_per_threat = 3;
    let mut list = GoalList::new();
    let mut ids_ever = std::collections::BTreeSet::new();
    for tick in 0..400u64 {
        for _ in 0..rng.random_range(0..4) {
            let id = rng.random_range(0..12u32);
            let ft = id % 2;
            list.sighted(&fire(id, ft, rng.random_range(0.05..1.0)), tick, tick, &cfg);
        }
        if rng.random_bool(0.3) {
            let blind = rng.random_range(0..12u32);
            list.not_seen(tick, &[], |t| t.fire != blind);
        }
        let due: Vec<u32> = list
            .threats()
            .filter(|t| t.absent_tick.is_some_and(|a| a > t.last_seen_tick))
            .map(|t| t.fire)
            .collect();
        assert_eq!(list.remove_out(), due);
        for g in list.goals() {
            ids_ever.insert(g.id);
        }
        assert_eq!(list.check(2), Ok(()), "tick {tick}");
    }
    assert_eq!(
        ids_ever.len() as u64,
        list.inserted(),
        "every goal id was new"
    );
    assert!(list.removed() > 0 && list.reappeared() > 0);
}

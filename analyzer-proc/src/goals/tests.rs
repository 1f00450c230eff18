use bus::{MAX_SEEN_FIRES, UNLIMITED};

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

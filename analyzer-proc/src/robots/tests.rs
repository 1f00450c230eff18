use bus::{AttemptOutcome, ReportKind};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{RobotList, TickClosed};
use crate::testing::*;
use crate::{ReportError, RobotState};

#[test]
fn robots_leave_on_bye_on_loss_and_after_missed_ticks() {
    let mut a = analyzer();
    for id in 0..4 {
        let mut hello = report(id, 0, 0, (0.0, 0.0));
        hello.kind = ReportKind::HELLO;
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
    bye.kind = ReportKind::BYE;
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
fn an_attempt_repeated_in_several_reports_counts_once() {
    let mut a = analyzer();
    for tick in 1..=5 {
        let r = seeing(report(0, tick, 0, (38.0, 40.0)), 7, 0, FIRE, 0.4);
        a.observe(&attempt(r, 7, 0, AttemptOutcome::SUCCESS))
            .unwrap();
        a.end_of_tick(tick);
    }
    assert_eq!(a.quality().counts(0, 0), (1, 0));
    assert_eq!(a.robot(0).unwrap().successes, vec![1, 0]);
    // The next attempt counts.
    let r = seeing(report(0, 6, 0, (38.0, 40.0)), 7, 0, FIRE, 0.4);
    a.observe(&attempt(r, 7, 5, AttemptOutcome::FAILURE))
        .unwrap();
    assert_eq!(a.quality().counts(0, 0), (1, 1));
}

// ---------------------------------------------------------------------------------------------
// The RobotList on its own

/// Closes a tick with every active robot available.
fn close(list: &mut RobotList, tick: u64, missed: u64) -> TickClosed {
    list.close_tick(tick, missed, |r| r.state == RobotState::Active)
}

#[test]
fn a_robot_enters_with_its_first_tick_report_once() {
    let mut list = RobotList::new();
    list.heard(4);
    assert!(list.get(4).is_none(), "a HELLO places no robot");
    assert!(list.update(&report(4, 0, 1, (1.0, 2.0)), 2));
    assert!(!list.update(&report(4, 1, 1, (1.5, 2.0)), 2), "already in");
    // A late report of an earlier tick does not move the last tick back.
    assert!(!list.update(&report(4, 0, 1, (1.0, 2.0)), 2));
    let r = list.get(4).unwrap();
    assert_eq!(
        (r.id, r.kind, r.last_tick, r.state),
        (4, 1, 1, RobotState::Active)
    );
    assert_eq!((r.successes.len(), r.failures.len()), (2, 2));
    assert_eq!(list.active().count(), 1);
    assert_eq!(list.check(2), Ok(()));
}

#[test]
fn lost_and_left_are_final() {
    let mut list = RobotList::new();
    for id in 0..3 {
        list.update(&report(id, 0, 0, (1.0, 1.0)), 2);
    }
    assert!(list.leave(0));
    assert!(list.lose(1));
    assert!(!list.leave(0), "no longer in the list");
    assert!(!list.lose(9), "never heard");
    assert!(list.is_retired(0) && list.is_retired(1) && !list.is_retired(2));
    // Reports and ticks do not take them back.
    assert!(!list.update(&report(0, 1, 0, (1.0, 1.0)), 2));
    list.heard(1);
    close(&mut list, 1, 5);
    assert_eq!(list.get(0).unwrap().state, RobotState::Left);
    assert_eq!(list.get(1).unwrap().state, RobotState::Lost);
    assert_eq!(
        list.get(0).unwrap().last_tick,
        0,
        "the refused report changed nothing"
    );
    assert_eq!(list.active().map(|r| r.id).collect::<Vec<_>>(), vec![2]);
}

#[test]
fn an_unheard_robot_falls_silent_after_missed_ticks_and_rejoins_when_heard() {
    let mut list = RobotList::new();
    list.update(&report(0, 0, 0, (1.0, 1.0)), 2);
    assert_eq!(
        close(&mut list, 0, 3),
        TickClosed {
            silenced: vec![],
            changed: true
        }
    );
    for tick in 1..3 {
        assert_eq!(
            close(&mut list, tick, 3),
            TickClosed::default(),
            "tick {tick}"
        );
    }
    // Heard at 0, unheard at 1, 2, 3: three ticks.
    assert_eq!(
        close(&mut list, 3, 3),
        TickClosed {
            silenced: vec![0],
            changed: true
        }
    );
    assert_eq!(list.get(0).unwrap().state, RobotState::Silent);
    assert!(list.active_robot(0).is_none());
    assert!(
        list.update(&report(0, 4, 0, (1.0, 1.0)), 2),
        "back in the list"
    );
    assert_eq!(
        close(&mut list, 4, 3),
        TickClosed {
            silenced: vec![],
            changed: true
        }
    );
    assert_eq!(list.get(0).unwrap().last_heard, Some(4));
}

#[test]
fn a_change_of_availability_is_reported_once() {
    let mut list = RobotList::new();
    list.update(&report(0, 0, 0, (1.0, 1.0)), 2);
    let by_battery = |r: &super::RobotEntry| r.battery > 100.0;
    assert!(list.close_tick(0, 5, by_battery).changed);
    assert!(!list.close_tick(1, 5, by_battery).changed);
    let mut low = report(0, 2, 0, (1.0, 1.0));
    low.battery = 50.0;
    list.update(&low, 2);
    assert!(list.close_tick(2, 5, by_battery).changed, "ran low");
    assert!(!list.close_tick(3, 5, by_battery).changed);
}

#[test]
fn each_attempt_counts_once_per_robot() {
    let mut list = RobotList::new();
    assert!(!list.new_attempt(0, 3), "unknown robot");
    list.update(&report(0, 0, 0, (1.0, 1.0)), 2);
    list.update(&report(1, 0, 0, (1.0, 1.0)), 2);
    assert!(list.new_attempt(0, 3));
    assert!(!list.new_attempt(0, 3), "the same attempt again");
    assert!(!list.new_attempt(0, 2), "an older one");
    assert!(list.new_attempt(1, 3), "another robot's");
    assert!(list.new_attempt(0, 4));
    list.record_outcome(0, 1, true);
    list.record_outcome(0, 1, false);
    list.record_outcome(0, 1, false);
    list.record_outcome(0, 7, true); // no such fire type: ignored
    let r = list.get(0).unwrap();
    assert_eq!(
        (r.successes.clone(), r.failures.clone()),
        (vec![0, 1], vec![0, 2])
    );
}

/// Seeded sequences of reports, HELLOs, BYEs, losses and ticks: retired robots stay retired
/// (one that left may still be declared lost),
/// the active robots are exactly those heard within `missed` ticks, and the entries check.
#[test]
fn random_sequences_keep_the_invariants() {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let missed = 3;
    let mut list = RobotList::new();
    let mut retired = std::collections::BTreeSet::new();
    for tick in 0..300u64 {
        for id in 0..10u32 {
            match rng.random_range(0..1000) {
                0 => {
                    list.leave(id);
                }
                1 => {
                    list.lose(id);
                }
                2..600 => {
                    list.update(&report(id, tick, id % 2, (1.0, 1.0)), 2);
                }
                600..650 => list.heard(id),
                _ => {}
            }
            if list.is_retired(id) {
                retired.insert(id);
            }
        }
        let closed = close(&mut list, tick, missed);
        for &id in &closed.silenced {
            assert_eq!(list.get(id).unwrap().state, RobotState::Silent);
        }
        for r in list.iter() {
            let recent = r.last_heard.is_some_and(|h| tick - h < missed);
            if r.state == RobotState::Active {
                assert!(recent, "robot {} active but unheard at {tick}", r.id);
            }
            if retired.contains(&r.id) {
                assert!(r.state.is_retired());
            }
        }
        assert_eq!(list.check(2), Ok(()));
    }
    assert!(!retired.is_empty() && list.active().count() > 0);
}

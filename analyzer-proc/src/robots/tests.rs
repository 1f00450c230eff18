use bus::{ATTEMPT_FAILURE, ATTEMPT_SUCCESS, REPORT_BYE, REPORT_HELLO};

use crate::testing::*;
use crate::{ReportError, RobotState};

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

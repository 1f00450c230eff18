use crate::testing::*;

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

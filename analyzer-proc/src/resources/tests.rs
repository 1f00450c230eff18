use bus::{ControllerStatus, ReportKind};

use super::Resources;
use crate::Ineligible;
use crate::arena::Arena;
use crate::model;
use crate::testing::*;

#[test]
fn the_resource_list_follows_the_reports() {
    let mut a = analyzer();
    let mut r = report(3, 5, 1, (12.0, 34.0));
    r.battery = 123.5;
    r.cpu_time_us = 4567;
    r.rss_kib = 8910;
    r.status = ControllerStatus::TRAVELLING;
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
        (ControllerStatus::TRAVELLING, 4, Some(5))
    );
    assert_eq!(e.position, nav::Point::new(12.0, 34.0));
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

// ---------------------------------------------------------------------------------------------
// The ResourceList and the battery rules

#[test]
fn the_resource_list_reads_every_robot_against_its_reserve() {
    let mut a = analyzer();
    // Water robots keep 2 % of 300, scouts 2 % of 250.
    for (id, kind, battery) in [(0, 0, 6.0), (1, 0, 6.5), (2, 1, 5.5), (3, 1, 250.0)] {
        let mut r = report(id, 0, kind, (10.0, 10.0));
        r.battery = battery;
        r.cpu_time_us = 100 + u64::from(id);
        a.observe(&r).unwrap();
    }
    a.end_of_tick(0);
    let list = a.resources();
    assert_eq!(
        list.get(1),
        Some(Resources {
            battery: 6.5,
            cpu_time_us: 101,
            rss_kib: 0
        })
    );
    assert_eq!(list.get(9), None);
    assert_eq!(
        list.iter().map(|(id, _)| id).collect::<Vec<_>>(),
        vec![0, 1, 2, 3]
    );
    assert_eq!(
        (list.reserve(0), list.reserve(3)),
        (Some(0.02 * 300.0), Some(0.02 * 250.0))
    );
    let available: Vec<bool> = (0..4).map(|id| list.available(id)).collect();
    assert_eq!(
        available,
        vec![false, true, true, true],
        "at its reserve is not above it"
    );
    // A robot out of the RobotList is not available, whatever its battery.
    let mut bye = report(3, 1, 1, (10.0, 10.0));
    bye.kind = ReportKind::BYE;
    a.observe(&bye).unwrap();
    assert!(!a.resources().available(3));
}

#[test]
fn the_battery_pays_for_the_trip_with_its_margin_and_then_the_work() {
    let cfg = config(); // reserve 2 %, trip margin 10 %
    let arena = Arena::new(&cfg, &paper_map()).unwrap();
    let kind = *arena.kind(0).unwrap(); // water: 300, 1 per metre, 0.3 per tick of work
    let mut a = analyzer();
    let mut r = report(0, 0, 0, (10.0, 10.0));
    r.battery = 50.0;
    a.observe(&r).unwrap();
    let robot = a.robot(0).unwrap();
    let trip = model::trip_energy(&kind, 20.0);
    assert_eq!(trip, 20.0);
    let spare = 50.0 - 6.0 - 1.1 * 20.0;
    let ticks = model::work_ticks(&cfg, &kind, robot.battery, trip).unwrap();
    assert!((ticks - spare / f64::from(0.3f32)).abs() < 1e-9, "{ticks}");
    // 41 m: 45.1 with the margin, more than the 44 above the reserve.
    assert_eq!(
        model::work_ticks(&cfg, &kind, robot.battery, model::trip_energy(&kind, 41.0)),
        Err(Ineligible::Battery)
    );
    // A kind that spends nothing on the work works as long as the horizon lets it.
    let free = model::Kind {
        drain_per_suppress: 0.0,
        ..kind
    };
    assert_eq!(
        model::work_ticks(&cfg, &free, robot.battery, trip),
        Ok(f64::INFINITY)
    );
}

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code
//! Ports of one run, exercised between two nodes in one process: delivery, wake-up,
//! validation of malformed samples, gap counting, and leaving nothing behind.

use std::time::Duration;

use bus::liveness::RunGuard;
use bus::topics::{AssignmentTopic, FrameTopic, ReportTopic};
use bus::{
    AttemptOutcome, Bus, ControllerStatus, ReportKind, RobotReport, RobotSense, WaitSet, Wake,
};

const PATIENCE: Duration = Duration::from_secs(10);

fn report(tick: u64) -> RobotReport {
    RobotReport {
        tick,
        kind: ReportKind::TICK,
        ..Default::default()
    }
}

#[test]
fn a_report_arrives_wakes_the_waiter_and_is_validated() {
    let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 4).unwrap();
    {
        let owner = Bus::join(&config, "orchestrator").unwrap();
        let _services = owner.create_services().unwrap();
        let robot = Bus::join(&config, "robot-1").unwrap();
        let inbox = owner.subscriber::<ReportTopic>().unwrap();
        let mut outbox = robot.publisher::<ReportTopic>(1).unwrap();

        let set = WaitSet::new().unwrap();
        let waiter = set.attach(&[&inbox]).unwrap();
        assert_eq!(waiter.wait(Duration::ZERO).unwrap(), Wake::Timeout);

        outbox.send(report(7)).unwrap();
        assert!(waiter.wait(PATIENCE).unwrap().is_ready(0));
        let mut got = Vec::new();
        inbox.drain(|r| got.push(r)).unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].tick, 7);
        assert_eq!(got[0].meta.sender, 1);
        assert_eq!(got[0].meta.seq, 1);

        // A sample with an unknown schema, one with NaN and one naming a robot that does not
        // exist are all rejected and counted; the port keeps working.
        let mut bad = report(8);
        bad.meta.schema = 77;
        outbox.send_unstamped(bad).unwrap();
        let mut nan = report(8);
        nan.meta = got[0].meta;
        nan.velocity.x = f32::NAN;
        outbox.send_unstamped(nan).unwrap();
        let mut stranger = report(8);
        stranger.meta = got[0].meta;
        stranger.meta.sender = 4;
        outbox.send_unstamped(stranger).unwrap();
        outbox.send(report(9)).unwrap();
        assert!(waiter.wait(PATIENCE).unwrap().is_ready(0));
        let mut ticks = Vec::new();
        inbox.drain(|r| ticks.push(r.tick)).unwrap();
        assert_eq!(ticks, vec![9]);
        assert_eq!(inbox.stats().rejected(), 3);
        assert_eq!(inbox.stats().accepted(), 2);
        assert_eq!(inbox.stats().dropped(), 0);
    }
    let left = bus::liveness::purge(&config).unwrap();
    // iceoryx2 keeps one management file per prefix by design; nothing else may remain.
    assert!(
        left.shm_files.iter().all(|f| f.ends_with(".global_mgmt")),
        "{left:?}"
    );
    assert!(bus::liveness::leftovers(&config).unwrap().is_empty());
}

/// `drain_news` walks the queue only after a ring, yet takes every sample `drain` would: a
/// late subscriber's history sample (iceoryx2 delivers it with the publisher's next send, and
/// so with a ring), each later one on the look after its send, also when a wait has taken
/// the ring in between.
#[test]
fn drain_news_takes_every_sample_that_drain_would() {
    let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
    let owner = Bus::join(&config, "orchestrator").unwrap();
    let _services = owner.create_services().unwrap();
    let mut plans = owner
        .slice_publisher::<AssignmentTopic>(bus::SENDER_PLANNER)
        .unwrap();
    let mut send = |epoch: u64| {
        plans
            .send_with(2, |h| h.epoch = epoch, |_| bus::RobotOrder::default())
            .unwrap();
    };
    // Before the subscriber exists: it gets this one from the topic's history.
    send(1);
    let robot = Bus::join(&config, "robot-1").unwrap();
    let inbox = robot.slice_subscriber::<AssignmentTopic>().unwrap();
    let mut epochs = Vec::new();
    let look = |epochs: &mut Vec<u64>| {
        inbox
            .drain_news(|view| epochs.push(view.header().epoch))
            .unwrap()
    };
    assert_eq!(look(&mut epochs), 0, "not delivered yet, as to `drain`");
    send(2);
    assert_eq!(look(&mut epochs), 2, "the history sample and the new one");
    assert_eq!(look(&mut epochs), 0);
    send(3);
    let set = WaitSet::new().unwrap();
    let waiter = set.attach_unalarmed(&[&inbox]).unwrap();
    assert!(waiter.wait(PATIENCE).unwrap().is_ready(0));
    assert_eq!(
        look(&mut epochs),
        1,
        "the wait took the ring, not the sample"
    );
    assert_eq!(look(&mut epochs), 0);
    assert_eq!(epochs, vec![1, 2, 3]);
}

#[test]
fn overflow_is_counted_as_dropped() {
    let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
    let owner = Bus::join(&config, "orchestrator").unwrap();
    let _services = owner.create_services().unwrap();
    let inbox = owner.subscriber::<ReportTopic>().unwrap();
    let mut outbox = owner.publisher::<ReportTopic>(0).unwrap();
    // Gaps count from the first sample seen of a sender (a late joiner missed nothing).
    outbox.send(report(0)).unwrap();
    assert_eq!(inbox.drain(|_| {}).unwrap(), 1);
    // The report queue holds 4 per publisher; 10 sent without reading loses 6.
    for t in 1..=10 {
        outbox.send(report(t)).unwrap();
    }
    let mut ticks = Vec::new();
    inbox.drain(|r| ticks.push(r.tick)).unwrap();
    assert_eq!(ticks, vec![7, 8, 9, 10]);
    assert_eq!(inbox.stats().dropped(), 6);
}

#[test]
fn a_frame_is_read_in_place_and_bad_entries_are_rejected() {
    let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 3).unwrap();
    let owner = Bus::join(&config, "orchestrator").unwrap();
    let _services = owner.create_services().unwrap();
    let mut frames = owner
        .slice_publisher::<FrameTopic>(bus::SENDER_ORCHESTRATOR)
        .unwrap();
    let robot = Bus::join(&config, "robot-2").unwrap();
    let frame_in = robot.slice_subscriber::<FrameTopic>().unwrap();

    frames
        .send_with(
            3,
            |h| {
                h.tick = 5;
                h.robots = 3;
            },
            |i| {
                let mut s = RobotSense {
                    robot: i as u32,
                    ..Default::default()
                };
                if i == 1 {
                    s.battery = f32::NAN;
                }
                s
            },
        )
        .unwrap();
    let mut seen = Vec::new();
    frame_in
        .drain(|view| {
            seen.push((
                view.header().tick,
                view.entry(2).map(|e| e.robot),
                view.entry(1).is_err(),
            ));
            assert!(
                view.entries().is_err(),
                "one bad entry rejects the whole slice"
            );
        })
        .unwrap();
    assert_eq!(seen, vec![(5, Ok(2), true)]);

    // A header that disagrees with its slice is rejected before any entry is read.
    frames
        .send_with(3, |h| h.robots = 2, |_| RobotSense::default())
        .unwrap();
    assert_eq!(
        frame_in.drain(|_| panic!("must not be delivered")).unwrap(),
        0
    );
    assert!(frame_in.stats().rejected() >= 3);

    // Longer than the bus was sized for: refused at the sender.
    assert!(
        frames
            .send_with(4, |h| h.robots = 4, |_| RobotSense::default())
            .is_err()
    );
}

#[test]
fn unknown_wire_codes_are_rejected_and_counted() {
    let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
    let owner = Bus::join(&config, "orchestrator").unwrap();
    let _services = owner.create_services().unwrap();
    let inbox = owner.subscriber::<ReportTopic>().unwrap();
    let mut outbox = owner.publisher::<ReportTopic>(0).unwrap();
    // Four samples: what the report queue holds per publisher.
    for bad in [
        RobotReport {
            kind: ReportKind(5),
            ..report(2)
        },
        RobotReport {
            status: ControllerStatus(6),
            ..report(3)
        },
        RobotReport {
            last_attempt: AttemptOutcome(5),
            ..report(4)
        },
    ] {
        outbox.send(bad).unwrap();
    }
    outbox.send(report(5)).unwrap();
    let mut ticks = Vec::new();
    inbox.drain(|r| ticks.push(r.tick)).unwrap();
    assert_eq!(ticks, vec![5]);
    assert_eq!(inbox.stats().rejected(), 3);
    assert_eq!(inbox.stats().dropped(), 0);
    assert_eq!(
        inbox.stats().last_rejection(),
        Some(bus::Rejection::OutOfRange {
            field: "report.last_attempt"
        })
    );
}

#[test]
fn one_port_speaks_for_the_robots_of_a_process_each_with_its_own_stream() {
    let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 10).unwrap();
    // Robots 0..10, 4 to a process: robots 4..8 share the second process's one report port.
    let config = config.hosting(4).unwrap();
    {
        let owner = Bus::join(&config, "orchestrator").unwrap();
        let _services = owner.create_services().unwrap();
        let process = Bus::join(&config, "robots-4+4").unwrap();
        let inbox = owner.subscriber::<ReportTopic>().unwrap();
        let mut outbox = process.publisher_for::<ReportTopic>(4, 4).unwrap();
        // Every robot of the process sends hello, a tick and bye before anyone reads: the
        // queue holds them all (4 per hosted robot), none is dropped.
        for round in 0..3 {
            for id in 4..8 {
                outbox.send_as(id, &report(round)).unwrap();
            }
        }
        // Robot 8 is not this port's: refused, nothing sent.
        assert!(outbox.send_as(8, &report(9)).is_err());
        assert!(outbox.send_as(3, &report(9)).is_err());
        let mut got = Vec::new();
        inbox
            .drain(|r| got.push((r.meta.sender, r.meta.seq)))
            .unwrap();
        got.sort_unstable();
        let expected: Vec<(u32, u64)> = (4..8)
            .flat_map(|id| (1..=3).map(move |seq| (id, seq)))
            .collect();
        assert_eq!(got, expected);
        assert_eq!(inbox.stats().dropped(), 0);
        assert_eq!(inbox.stats().rejected(), 0);
    }
    bus::liveness::purge(&config).unwrap();
    assert!(bus::liveness::leftovers(&config).unwrap().is_empty());
}

/// A robot reads an assignment as its own order and goal: each copied and checked as read, so
/// a malformed goal it is given, or a goal the header does not hold, is rejected and counted,
/// while a malformed goal given to another robot is not its concern; a header whose fixed
/// fields are wrong is rejected whole.
#[test]
fn a_robot_reads_its_order_and_goal_and_only_those_are_checked() {
    let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 3).unwrap();
    let owner = Bus::join(&config, "orchestrator").unwrap();
    let _services = owner.create_services().unwrap();
    let mut plans = owner
        .slice_publisher::<AssignmentTopic>(bus::SENDER_PLANNER)
        .unwrap();
    let robot = Bus::join(&config, "robot-0").unwrap();
    let inbox = robot.slice_subscriber::<AssignmentTopic>().unwrap();
    let read = || {
        let mut read = Vec::new();
        inbox
            .drain_orders_news(|view| {
                let per_robot: Vec<_> = (0..4)
                    .map(|r| {
                        view.order(r)
                            .and_then(|o| view.goal(&o))
                            .map(|g| g.map(|g| g.fire))
                            .map_err(|why| why.to_string())
                    })
                    .collect();
                read.push((view.summary().epoch, per_robot));
            })
            .unwrap();
        read
    };
    plans
        .send_with(3, |h| h.epoch = 1, |_| bus::RobotOrder::default())
        .unwrap();
    let first = read();
    assert_eq!(first.len(), 1);
    assert_eq!(first[0].0, 1);
    assert_eq!(
        first[0].1[..3],
        [Ok(None), Ok(None), Ok(None)],
        "no goal: explore"
    );
    assert!(first[0].1[3].as_ref().unwrap_err().contains("entry index"));

    let goal = |fire: u32| bus::GoalSpec {
        goal: fire,
        fire,
        weight: 1.0,
        ..Default::default()
    };
    plans
        .send_with(
            3,
            |h| {
                h.epoch = 2;
                h.n_goals = 2;
                h.goals[0] = goal(10);
                h.goals[1] = goal(11);
                h.goals[1].weight = f64::NAN;
            },
            |i| bus::RobotOrder { goal: [0, 1, 7][i] },
        )
        .unwrap();
    plans
        .send_with(3, |h| h.epoch = 0, |_| bus::RobotOrder::default())
        .unwrap();
    let second = read();
    assert_eq!(second.len(), 1, "the header with epoch 0 is rejected whole");
    let (epoch, orders) = &second[0];
    assert_eq!(*epoch, 2);
    assert_eq!(orders[0], Ok(Some(10)), "robot 0's goal is well formed");
    assert!(orders[1].as_ref().unwrap_err().contains("goal.weight"));
    assert!(orders[2].as_ref().unwrap_err().contains("order.goal"));
    assert!(orders[3].as_ref().unwrap_err().contains("entry index"));
    assert_eq!(read(), Vec::new(), "nothing new");
    // Rejected: robot 3's read of epoch 1 (there is no robot 3), robot 1's, 2's and 3's of
    // epoch 2, and the header of epoch 0.
    assert_eq!(inbox.stats().accepted(), 2);
    assert_eq!(inbox.stats().rejected(), 5);
}

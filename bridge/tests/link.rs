//! The link end to end in one process: a real Zenoh session over loopback TCP between a hub
//! and a host, each side on a real iceoryx2 bus of its own.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use bridge::{HostLink, HostName, HostPlan, HostRun, Hub, LinkEvent, Seat, Secret};
use bus::topics::{AssignmentTopic, FrameTopic, MapTopic, ReportTopic};
use bus::{
    Bus, BusConfig, RobotOrder, RobotReport, RobotSense, SENDER_ORCHESTRATOR, SENDER_PLANNER,
    WaitSet, WorldMap,
};

const ROBOTS: u32 = 6;
const PATIENCE: Duration = Duration::from_secs(20);

fn logging() {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = tracing_subscriber::registry()
            .with(bridge::refusals::layer())
            .try_init();
    });
}

/// A free loopback TCP port (bound and released: nothing else on this machine takes ports).
fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("tcp/127.0.0.1:{port}")
}

struct Files(Vec<BusConfig>);
impl Drop for Files {
    fn drop(&mut self) {
        for c in &self.0 {
            let _ = bus::liveness::purge(c);
        }
    }
}

fn secret(dir: &tempfile::TempDir, name: &str, text: &str) -> Secret {
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    Secret::read(&path).unwrap()
}

/// Drains `f` until it says done or PATIENCE passes.
fn until(mut f: impl FnMut() -> bool) {
    let deadline = Instant::now() + PATIENCE;
    while !f() {
        assert!(Instant::now() < deadline, "gave up waiting");
        std::thread::yield_now();
    }
}

#[test]
fn samples_cross_both_ways_checked_and_host_loss_is_seen() {
    logging();
    let dir = tempfile::tempdir().unwrap();
    let good = secret(&dir, "good", "run-secret\n");
    let bad = secret(&dir, "bad", "guess\n");
    let endpoint = free_endpoint();
    let name = HostName::new("b").unwrap();
    let mut hub = Hub::listen(&endpoint, &good, std::slice::from_ref(&name)).unwrap();

    // Without the secret, or under a name the run does not expect: no session.
    let refused = HostLink::connect(&endpoint, &name, &bad, Duration::from_secs(2));
    assert!(refused.is_err());
    let stranger = HostName::new("c").unwrap();
    assert!(HostLink::connect(&endpoint, &stranger, &good, Duration::from_secs(2)).is_err());
    until(|| hub.refused() >= 2);

    let link = HostLink::connect(&endpoint, &name, &good, PATIENCE).unwrap();
    let seats = vec![Seat { id: 4, kind: 1 }, Seat { id: 5, kind: 0 }];
    let plans = [HostPlan {
        name: name.clone(),
        seats: seats.clone(),
    }];
    let orchestrator_bus = BusConfig::unique(&std::env::temp_dir(), ROBOTS).unwrap();
    let host_bus = BusConfig::unique(&std::env::temp_dir(), ROBOTS).unwrap();
    let _files = Files(vec![orchestrator_bus.clone(), host_bus.clone()]);

    // The hub asks on its own thread; the host answers as the agent's main loop would.
    let run = std::thread::scope(|s| {
        let admitting = s.spawn(|| hub.admit(&plans, ROBOTS, "planner", PATIENCE));
        let join = loop {
            if let Some(j) = link.next_join(Duration::from_millis(100)) {
                break j;
            }
        };
        assert_eq!(join.request.seats, seats);
        let run = HostRun::start(&link, &join.request, &host_bus).unwrap();
        join.accept().unwrap();
        admitting.join().unwrap().unwrap();
        run
    });
    let mut run = run;

    let orch = Bus::join(&orchestrator_bus, "orchestrator").unwrap();
    let _services = orch.create_services().unwrap();
    hub.start(&orchestrator_bus).unwrap();

    // Host side: a robot's view of its bus.
    let host = Bus::join(&host_bus, "robot-4").unwrap();
    let host_map = host.subscriber::<MapTopic>().unwrap();
    let host_frames = host.slice_subscriber::<FrameTopic>().unwrap();
    let host_orders = host.slice_subscriber::<AssignmentTopic>().unwrap();
    let mut robot4 = host.publisher::<ReportTopic>(4).unwrap();
    let mut impostor = host.publisher::<ReportTopic>(1).unwrap();

    // Orchestrator side.
    let orch_reports = orch.subscriber::<ReportTopic>().unwrap();
    let mut map_out = orch.publisher::<MapTopic>(SENDER_ORCHESTRATOR).unwrap();
    let mut orders_out = orch
        .slice_publisher::<AssignmentTopic>(SENDER_PLANNER)
        .unwrap();
    let mut frames_out = orch
        .slice_publisher::<FrameTopic>(SENDER_ORCHESTRATOR)
        .unwrap();

    map_out
        .send(WorldMap {
            dt: 0.1,
            width: 10.0,
            height: 10.0,
            robots: ROBOTS,
            ..Default::default()
        })
        .unwrap();
    orders_out
        .send_with(
            ROBOTS as usize,
            |h| h.epoch = 3,
            |i| RobotOrder {
                goal: if i == 4 { 0 } else { bus::NONE },
            },
        )
        .unwrap();
    frames_out
        .send_with(
            ROBOTS as usize,
            |h| {
                h.tick = 9;
                h.robots = ROBOTS;
            },
            |i| RobotSense {
                robot: i as u32,
                battery: i as f32,
                ..Default::default()
            },
        )
        .unwrap();

    // Everything arrives, in order, with the host's entries in place and the rest empty.
    let set = WaitSet::new().unwrap();
    let waiter = set
        .attach(&[&host_map, &host_orders, &host_frames])
        .unwrap();
    let (mut map, mut epoch, mut frame) = (None, None, None);
    until(|| {
        let _ = waiter.wait(Duration::from_millis(50)).unwrap();
        if let Some(m) = host_map.latest().unwrap() {
            map = Some(m);
        }
        host_orders
            .drain(|v| epoch = Some((v.header().epoch, v.entry(4).unwrap().goal)))
            .unwrap();
        host_frames
            .drain(|v| {
                let batteries: Vec<f32> =
                    (0..v.len()).map(|i| v.entry(i).unwrap().battery).collect();
                frame = Some((v.header().tick, batteries));
            })
            .unwrap();
        map.is_some() && epoch.is_some() && frame.is_some()
    });
    assert_eq!(map.unwrap().robots, ROBOTS);
    assert_eq!(epoch, Some((3, 0)));
    assert_eq!(frame, Some((9, vec![0.0, 0.0, 0.0, 0.0, 4.0, 5.0])));

    // Up: robot 4's reports get through; a robot claiming id 1 does not.
    let tick = |t| RobotReport {
        kind: bus::ReportKind::TICK,
        tick: t,
        ..Default::default()
    };
    robot4.send(tick(9)).unwrap();
    impostor.send(tick(9)).unwrap();
    robot4.send(tick(10)).unwrap();
    let mut seen: BTreeMap<u32, Vec<u64>> = BTreeMap::new();
    let orch_set = WaitSet::new().unwrap();
    let orch_waiter = orch_set.attach(&[&orch_reports]).unwrap();
    // Pumps the host's reports until robot 4's `n`th is on the orchestrator's bus.
    let robot4_has = |n: usize, run: &mut HostRun, seen: &mut BTreeMap<u32, Vec<u64>>| {
        until(|| {
            run.pump(Duration::from_millis(10)).unwrap();
            let _ = orch_waiter.wait(Duration::from_millis(10)).unwrap();
            orch_reports
                .drain(|r| seen.entry(r.meta.sender).or_default().push(r.tick))
                .unwrap();
            seen.get(&4).is_some_and(|t| t.len() == n)
        })
    };
    robot4_has(2, &mut run, &mut seen);
    assert_eq!(seen.keys().copied().collect::<Vec<_>>(), vec![4]);
    assert_eq!(orch_reports.stats().dropped(), 0);

    // A second session that knows the secret speaks under b's keys for a robot b was not
    // given, and sends a malformed report for one it was: the hub refuses both.
    let rogue = bridge::session::open_host(&endpoint, &name, &good, PATIENCE).unwrap();
    let key = bridge::proto::up_key(hub.run_id(), &name, bridge::proto::Up::Report);
    let mut foreign = tick(11);
    foreign.meta.sender = 2;
    foreign.meta.schema = bus::SCHEMA_VERSION;
    let mut broken = tick(11);
    broken.meta.sender = 5;
    broken.meta.schema = bus::SCHEMA_VERSION;
    broken.velocity.x = f32::NAN;
    let mut batch = bridge::codec::bytes_of(&foreign).to_vec();
    batch.extend_from_slice(bridge::codec::bytes_of(&broken));
    use zenoh::Wait;
    rogue.put(key, batch).wait().unwrap();
    until(|| hub.snapshot()[0].rejected_here == 2);
    robot4.send(tick(12)).unwrap();
    robot4_has(3, &mut run, &mut seen);
    assert_eq!(seen.keys().copied().collect::<Vec<_>>(), vec![4]);
    rogue.close().wait().unwrap();

    // The host's session ends abruptly: the hub hears it as a lost host with its robots.
    drop(run);
    drop(link);
    let mut lost = Vec::new();
    until(|| {
        lost.extend(hub.poll());
        !lost.is_empty()
    });
    match &lost[0] {
        LinkEvent::HostLost {
            name: n, robots, ..
        } => {
            assert_eq!(n, &name);
            assert_eq!(robots, &vec![4, 5]);
        }
        other => panic!("{other:?}"),
    }
    let summary = hub.finish(Duration::from_millis(100));
    assert_eq!(summary.len(), 1);
    let b = &summary[0];
    assert!(b.lost);
    assert_eq!(b.samples_from_host, 3);
    assert_eq!(b.samples_to_host, 3);
    assert_eq!(b.rejected_here, 2);
}

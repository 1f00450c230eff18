//! Several robots in one robot process (`--robots-per-process`), with the real binaries: the
//! run is the one-per-process run byte for byte, each process hosts the robots it was given,
//! a fault on one robot takes its whole process and the swarm carries on, and what cannot be
//! hosted is refused before anything starts.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::collections::BTreeSet;
use std::time::Duration;

use common::{orchestrator, scenario};

const LIMIT: Duration = Duration::from_secs(240);

fn small_run(extra: &[&str]) -> common::Run {
    let small = scenario("small.toml");
    let mut args = vec![
        "run",
        "--scenario",
        small.to_str().unwrap(),
        "--robots",
        "20",
        "--ticks",
        "120",
        "--seed",
        "7",
        "--quiet",
    ];
    // Unless a test asks for a bound of its own.
    if !extra.contains(&common::UNREACHED_BOUND[0]) {
        args.extend(common::UNREACHED_BOUND);
    }
    args.extend_from_slice(extra);
    let run = orchestrator(&args, LIMIT);
    assert!(
        run.status().success(),
        "run failed: {}\n{}",
        run.stdout(),
        run.stderr()
    );
    run.assert_nothing_left();
    run
}

#[test]
fn hosted_robots_run_the_same_swarm_byte_for_byte() {
    let alone = small_run(&[]);
    // 20 robots, 6 to a process: 6, 6, 6 and 2.
    let hosted = small_run(&["--robots-per-process", "6"]);
    assert_eq!(alone.read("timeline.csv"), hosted.read("timeline.csv"));

    let report = hosted.report();
    assert_eq!(report.robots_per_process, 6);
    assert_eq!(report.ticks, 120);
    assert_eq!(
        (
            report.bus.rejected,
            report.bus.dropped,
            report.bus.missed_ticks
        ),
        (0, 0, 0)
    );
    // Each robot names its process; consecutive ids share one.
    assert_eq!(report.robot_pids.len(), 20);
    for group in report.robot_pids.chunks(6) {
        assert!(
            group.iter().all(|&p| p == group[0]),
            "{:?}",
            report.robot_pids
        );
    }
    let pids: BTreeSet<u32> = report.robot_pids.iter().copied().collect();
    assert_eq!(pids.len(), 4, "{:?}", report.robot_pids);
    let robots: Vec<(&str, &str)> = report
        .processes
        .iter()
        .filter(|p| p.role.starts_with("robot"))
        .map(|p| (p.role.as_str(), p.exit.as_str()))
        .collect();
    assert_eq!(
        robots,
        vec![
            ("robots:0-5", "exit 0"),
            ("robots:6-11", "exit 0"),
            ("robots:12-17", "exit 0"),
            ("robots:18-19", "exit 0")
        ]
    );
    // The CPU per robot is the processes' CPU over every robot they host.
    assert!(report.robot_cpu_us_per_tick > 0.0);
    assert!(report.cpu_us_per_tick.robots >= report.robot_cpu_us_per_tick);
}

#[test]
fn a_fault_on_one_hosted_robot_takes_its_process_and_the_swarm_carries_on() {
    let run = small_run(&[
        "--robots-per-process",
        "5",
        "--tick-timeout-ms",
        "400",
        "--kill",
        "robot:7@40",
    ]);
    let report = run.report();
    assert_eq!(report.ticks, 120, "the run did not complete");
    assert_eq!(report.goals_lost, 0, "{:#?}", report.faults);
    let f = &report.faults[0];
    assert_eq!((f.target.as_str(), f.tick), ("robot:7", 40));
    assert_eq!(f.detected_tick, Some(40), "{f:#?}");
    assert!(f.recovered_tick.is_some(), "{f:#?}");
    // Robots 5..=9 shared the killed process: all five are gone from tick 40 on.
    let alive: Vec<u32> = run
        .read("timeline.csv")
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(4).unwrap().parse().unwrap())
        .collect();
    assert!(alive[..40].iter().all(|&a| a == 20), "{alive:?}");
    assert!(alive[40..].iter().all(|&a| a == 15), "{alive:?}");
    let exits: Vec<(&str, &str)> = report
        .processes
        .iter()
        .filter(|p| p.role.starts_with("robot"))
        .map(|p| (p.role.as_str(), p.exit.as_str()))
        .collect();
    assert_eq!(
        exits,
        vec![
            ("robots:0-4", "exit 0"),
            ("robots:5-9", "signal 9"),
            ("robots:10-14", "exit 0"),
            ("robots:15-19", "exit 0")
        ]
    );
    // The sweeper removed the one dead node.
    assert_eq!(report.bus.dead_nodes_swept, 1);
}

/// `orchestrator run args…` must be refused as bad input (exit status 2) naming `needle`,
/// with nothing started or left.
fn refused(args: &[&str], needle: &str) {
    let small = scenario("small.toml");
    let mut all = vec!["run", "--scenario", small.to_str().unwrap(), "--quiet"];
    all.extend_from_slice(args);
    let run = orchestrator(&all, LIMIT);
    let stderr = run.stderr();
    assert_eq!(run.status().code(), Some(2), "{args:?}: {stderr}");
    assert!(stderr.contains(needle), "{args:?}: {stderr}");
    assert!(
        !run.out().is_dir(),
        "{args:?}: an output directory was made"
    );
    run.assert_nothing_left();
}

#[test]
fn what_cannot_be_hosted_is_refused_before_anything_starts() {
    refused(&["--robots-per-process", "0"], "--robots-per-process");
    refused(
        &["--robots-per-process", "4", "--planner", "cbba"],
        "--planner cbba runs one robot per process",
    );
    // More processes than the bus holds: the error says how many robots per process would do.
    refused(
        &["--robots", "5000", "--ticks", "1"],
        "use --robots-per-process 3 or more",
    );
}

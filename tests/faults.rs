//! Fault injection on a real swarm: robots, the Analyzer and the planner killed or stopped;
//! the run completes, no goal is lost, the survivors keep their processes, nothing is left.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::{orchestrator, scenario};
use orchestrator::faults::{FaultRecord, FaultSignal};
use orchestrator::report::Report;

const LIMIT: Duration = Duration::from_secs(240);

/// A fault run with a short tick bound, so that a stopped process is noticed within it.
fn run_with(faults: &[&str]) -> (common::Run, Report) {
    run_bounded(faults, "400")
}

/// A fault run that is compared with the clean run tick for tick: a bound a loaded machine
/// cannot reach, and no tick missed.
fn run_to_compare(faults: &[&str]) -> (common::Run, Report) {
    let (run, report) = run_bounded(faults, common::UNREACHED_BOUND[1]);
    assert_eq!(report.bus.missed_ticks, 0, "{:#?}", report.bus);
    (run, report)
}

fn run_bounded(faults: &[&str], tick_timeout_ms: &str) -> (common::Run, Report) {
    let small = scenario("small.toml");
    let mut args = vec![
        "run",
        "--scenario",
        small.to_str().unwrap(),
        "--robots",
        "20",
        "--ticks",
        "200",
        "--seed",
        "7",
        "--tick-timeout-ms",
        tick_timeout_ms,
        "--quiet",
    ];
    args.extend_from_slice(faults);
    let run = orchestrator(&args, LIMIT);
    assert!(
        run.status().success(),
        "run failed: {}\n{}",
        run.stdout(),
        run.stderr()
    );
    let report = run.report();
    assert_eq!(report.ticks, 200, "the run did not complete");
    assert_eq!(report.goals_lost, 0, "{:#?}", report.faults);
    assert_eq!(report.leftovers.processes, 0);
    assert_eq!(report.leftovers.shm_files, 0);
    run.assert_nothing_left();
    // A killed process cannot remove its own node: the sweeper removed each one in the run.
    let killed = exits(&report)
        .iter()
        .filter(|(_, e)| e == "signal 9")
        .count();
    assert_eq!(report.bus.dead_nodes_swept, killed as u64);
    (run, report)
}

/// How each child ended, by role; a role run twice (a restart) appears twice.
fn exits(report: &Report) -> Vec<(String, String)> {
    report
        .processes
        .iter()
        .map(|p| (p.role.clone(), p.exit.clone()))
        .collect()
}

/// Every process except `killed` ran the whole run in one process and left cleanly at the
/// stop (exit 0): the survivors kept their pids.
fn survivors_left_cleanly(report: &Report, killed: &[&str]) {
    for (role, exit) in exits(report) {
        if !killed.contains(&role.as_str()) {
            assert_eq!(exit, "exit 0", "{role}");
        }
    }
    let robots: Vec<String> = exits(report)
        .into_iter()
        .map(|(r, _)| r)
        .filter(|r| r.starts_with("robot:"))
        .collect();
    assert_eq!(robots.len(), 20, "a robot was started twice");
}

fn fault(report: &Report, target: &str) -> FaultRecord {
    report
        .faults
        .iter()
        .find(|f| f.target == target)
        .cloned()
        .unwrap_or_else(|| panic!("no fault on {target}: {:#?}", report.faults))
}

/// The lockstep holds the world while a restart comes up: the restarted process is back by
/// the tick after its death was known, whatever the backoff and the start-up cost in wall time.
fn restart_took_no_simulated_time(f: &FaultRecord) {
    let detected = f.detected_tick.unwrap();
    let back = f.recovered_tick.unwrap();
    assert!(back <= detected + 1, "{f:#?}");
}

#[test]
fn a_killed_robot_is_detected_and_its_work_reassigned() {
    let (_run, report) = run_with(&["--kill", "robot:4@40"]);
    let f = fault(&report, "robot:4");
    assert_eq!(f.signal, FaultSignal::Kill);
    assert!(f.detected_tick.unwrap() >= 40);
    assert!(
        f.recovered_tick.is_some(),
        "no assignment after the loss: {f:#?}"
    );
    assert!(exits(&report).contains(&("robot:4".into(), "signal 9".into())));
    survivors_left_cleanly(&report, &["robot:4"]);
    assert_eq!(report.robots_alive, 19);
}

#[test]
fn thirty_percent_of_the_robots_killed_and_the_swarm_carries_on() {
    let (_run, report) = run_with(&["--chaos", "0.3"]);
    let faults = &report.faults;
    assert_eq!(faults.len(), 6);
    let killed: Vec<&str> = faults.iter().map(|f| f.target.as_str()).collect();
    for f in faults {
        assert!(f.detected_tick.is_some(), "undetected: {f:#?}");
    }
    survivors_left_cleanly(&report, &killed);
    assert!(report.prevented_fraction > 0.0);
}

#[test]
fn a_killed_analyzer_is_restarted_and_planning_resumes() {
    let (_run, report) = run_with(&["--kill", "analyzer@50"]);
    let f = fault(&report, "analyzer");
    let back = f.recovered_tick.expect("the Analyzer did not come back");
    assert!(back >= 50);
    restart_took_no_simulated_time(&f);
    assert_eq!(report.restarts, 1);
    let analyzers: Vec<String> = exits(&report)
        .into_iter()
        .filter(|(r, _)| r == "analyzer")
        .map(|(_, e)| e)
        .collect();
    assert_eq!(
        analyzers,
        vec!["signal 9".to_string(), "exit 0".to_string()]
    );
    survivors_left_cleanly(&report, &["analyzer"]);
}

#[test]
fn a_killed_planner_is_restarted() {
    let (_run, report) = run_with(&["--kill", "planner@50"]);
    let f = fault(&report, "planner");
    assert!(f.detected_tick.is_some());
    assert!(f.recovered_tick.is_some(), "the planner did not come back");
    restart_took_no_simulated_time(&f);
    assert_eq!(report.restarts, 1);
    let planners: Vec<String> = exits(&report)
        .into_iter()
        .filter(|(r, _)| r == "planner")
        .map(|(_, e)| e)
        .collect();
    assert_eq!(planners, vec!["signal 9".to_string(), "exit 0".to_string()]);
    survivors_left_cleanly(&report, &["planner"]);
}

#[test]
fn a_stopped_robot_is_waited_out_and_rejoins_when_continued() {
    let (_run, report) = run_with(&["--kill", "robot:2@40:STOP", "--resume", "robot:2@80"]);
    let f = fault(&report, "robot:2");
    assert_eq!(f.signal, FaultSignal::Stop);
    let detected = f.detected_tick.expect("the hang was not noticed");
    assert!((40..80).contains(&detected), "{f:#?}");
    assert!(f.recovered_tick.expect("it did not rejoin") >= 80);
    // The same process, hung and continued, left cleanly at the end.
    survivors_left_cleanly(&report, &[]);
    assert_eq!(report.robots_alive, 20);
}

#[test]
fn a_terminated_robot_leaves_cleanly_and_is_counted() {
    let (_run, report) = run_with(&["--kill", "robot:6@30:TERM"]);
    let f = fault(&report, "robot:6");
    assert!(f.detected_tick.is_some());
    assert!(exits(&report).contains(&("robot:6".into(), "exit 143".into())));
    survivors_left_cleanly(&report, &["robot:6"]);
}

#[test]
fn bad_fault_arguments_are_refused_before_anything_starts() {
    let small = scenario("small.toml");
    for bad in [
        ["--kill", "robot:99@10"],
        ["--kill", "drone@10"],
        ["--chaos", "1.5"],
    ] {
        let mut args = vec![
            "run",
            "--scenario",
            small.to_str().unwrap(),
            "--robots",
            "20",
            "--quiet",
        ];
        args.extend_from_slice(&bad);
        let run = orchestrator(&args, Duration::from_secs(60));
        assert!(!run.status().success(), "{bad:?} was accepted");
        assert!(!run.out().exists());
        run.assert_nothing_left();
    }
}

#[test]
fn malformed_samples_are_rejected_counted_and_change_nothing() {
    let (clean_run, clean) = run_to_compare(&[]);
    let (run, report) = run_to_compare(&[
        "--corrupt",
        "problem@50",
        "--corrupt",
        "assignment@60",
        "--corrupt",
        "stale-assignment@70",
        "--corrupt",
        "report@80",
    ]);
    assert_eq!(clean.bus.rejected, 0);
    assert_eq!(report.corrupted.len(), 4);
    // The NaN problem: the planner (1). The assignment naming goals that do not exist and the
    // stale one: every robot, the Analyzer and the orchestrator (2 × 22). The NaN report: the
    // orchestrator and the Analyzer (2).
    assert_eq!(
        report.bus.rejected,
        1 + 2 * (20 + 2) + 2,
        "{:#?}",
        report.bus
    );
    // Every receiver kept its last good state: the run is the clean run, tick for tick.
    assert_eq!(run.read("timeline.csv"), clean_run.read("timeline.csv"));
    assert_eq!(report.damage, clean.damage);
}

/// Well-formed but implausible samples: an assignment of an epoch far beyond the clock (taken,
/// it would hide every real assignment after it), one whose orders name a goal it does not
/// carry, a problem of an epoch far beyond the clock (solved, it would make every real
/// problem look stale). Every robot, the Analyzer and the orchestrator reject and count both
/// assignments, the planner the problem, and the run is the clean run.
#[test]
fn implausible_assignments_are_rejected_by_every_receiver() {
    let (clean_run, clean) = run_to_compare(&[]);
    let (run, report) = run_to_compare(&[
        "--corrupt",
        "future-assignment@90",
        "--corrupt",
        "mismatched-assignment@100",
        "--corrupt",
        "future-problem@110",
    ]);
    assert_eq!(report.corrupted.len(), 3);
    assert_eq!(report.bus.rejected, 2 * (20 + 2) + 1, "{:#?}", report.bus);
    assert_eq!(run.read("timeline.csv"), clean_run.read("timeline.csv"));
    assert_eq!(report.damage, clean.damage);
}

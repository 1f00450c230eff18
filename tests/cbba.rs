//! `run --planner cbba`: the robots allocate among themselves over the bus's bids topic, with
//! no Analyzer and no planner process; the lockstep keeps such a run deterministic, and a dead
//! robot's goal is bid for again by its neighbours.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::{orchestrator, scenario};
use orchestrator::report::Report;

const LIMIT: Duration = Duration::from_secs(240);

fn cbba_run(seed: &str, extra: &[&str]) -> (common::Run, Report) {
    let small = scenario("small.toml");
    let mut args = vec![
        "run",
        "--scenario",
        small.to_str().unwrap(),
        "--planner",
        "cbba",
        "--robots",
        "20",
        "--ticks",
        "150",
        "--seed",
        seed,
        "--quiet",
    ];
    args.extend(common::UNREACHED_BOUND);
    args.extend_from_slice(extra);
    let run = orchestrator(&args, LIMIT);
    assert!(
        run.status().success(),
        "run failed: {}\n{}",
        run.stdout(),
        run.stderr()
    );
    let report = run.report();
    assert_eq!(report.ticks, 150, "the run did not complete");
    assert_eq!(report.bus.missed_ticks, 0);
    assert_eq!(report.bus.rejected, 0);
    assert_eq!(report.bus.dropped, 0);
    run.assert_nothing_left();
    (run, report)
}

#[test]
fn cbba_runs_without_central_processes_and_the_same_seed_gives_the_same_run() {
    let (a, ra) = cbba_run("7", &[]);
    let (b, rb) = cbba_run("7", &[]);
    for r in [&ra, &rb] {
        assert_eq!(r.policy, "cbba");
        // Only robots: no Analyzer, no planner.
        let roles: Vec<&str> = r.processes.iter().map(|p| p.role.as_str()).collect();
        assert_eq!(roles.len(), 20, "{roles:?}");
        assert!(
            roles.iter().all(|role| role.starts_with("robot:")),
            "{roles:?}"
        );
        assert_eq!(r.planner.epochs, 0);
        let c = r.cbba.as_ref().expect("cbba section");
        // One bids message per robot per round.
        assert_eq!(c.messages, 20 * 150);
        assert_eq!(c.conflicts.len(), 150);
        assert!(c.changes >= 1, "{c:#?}");
        assert!(c.rounds_p50.is_some(), "never agreed: {c:#?}");
        assert!(r.prevented_fraction > 0.0, "the robots prevented nothing");
    }
    assert_eq!(a.read("timeline.csv"), b.read("timeline.csv"));
    assert_eq!(ra.damage, rb.damage);
    assert_eq!(ra.threats, rb.threats);
    let (ca, cb) = (ra.cbba.unwrap(), rb.cbba.unwrap());
    assert_eq!(ca.conflicts, cb.conflicts);
    assert_eq!(
        (ca.changes, ca.rounds_p50, ca.rounds_p99),
        (cb.changes, cb.rounds_p50, cb.rounds_p99)
    );
}

#[test]
fn the_goals_of_dead_robots_are_bid_for_again() {
    // A third of the crew dies at tick 30, while every fire burns and is worked.
    let kills: Vec<String> = (0..7).map(|r| format!("robot:{}@30", r * 3)).collect();
    let mut extra = Vec::new();
    for k in &kills {
        extra.extend(["--kill", k.as_str()]);
    }
    let (_run, report) = cbba_run("7", &extra);
    assert_eq!(report.robots_alive, 13);
    assert!(
        report.goals_orphaned > 0,
        "no dead robot held a goal: the test shows nothing"
    );
    assert_eq!(report.goals_lost, 0, "{:#?}", report.faults);
    for f in &report.faults {
        assert!(f.detected_tick.is_some(), "undetected: {f:#?}");
    }
    assert!(report.prevented_fraction > 0.0);
}

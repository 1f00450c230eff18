//! A real swarm: the orchestrator and 20 robot processes on the bus, in lockstep.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::{orchestrator, scenario};

const LIMIT: Duration = Duration::from_secs(240);

fn small_run(seed: &str) -> common::Run {
    let small = scenario("small.toml");
    let run = orchestrator(
        &[
            "run",
            "--scenario",
            small.to_str().unwrap(),
            "--robots",
            "20",
            "--ticks",
            "120",
            "--seed",
            seed,
            common::UNREACHED_BOUND[0],
            common::UNREACHED_BOUND[1],
            "--quiet",
        ],
        LIMIT,
    );
    assert!(
        run.status().success(),
        "run failed: {}\n{}",
        run.stdout(),
        run.stderr()
    );
    run
}

#[test]
fn twenty_robots_in_lockstep_give_identical_runs_and_leave_nothing() {
    let a = small_run("7");
    let b = small_run("7");
    for run in [&a, &b] {
        let report = run.report();
        assert_eq!(report.robots, 20);
        assert_eq!(report.ticks, 120);
        assert_eq!(report.clock, "lockstep");
        assert_eq!(report.bus.missed_ticks, 0);
        assert_eq!(report.bus.rejected, 0);
        assert_eq!(report.bus.dropped, 0);
        assert_eq!(report.leftovers.processes, 0);
        assert_eq!(report.leftovers.shm_files, 0);
        // Each robot was its own process.
        let mut pids = report.robot_pids.clone();
        pids.sort_unstable();
        pids.dedup();
        assert_eq!(pids.len(), 20);
        assert!(!pids.contains(&run.pid));
        // Lockstep defaults: batch robots, the Analyzer and the planner as any process.
        assert_scheduling(&report, "batch", "normal");
        // Lockstep: every tick got the answer of every robot.
        let timeline = run.read("timeline.csv");
        let rows: Vec<&str> = timeline.lines().skip(1).collect();
        assert_eq!(rows.len(), 120);
        for row in &rows {
            let answered: usize = row.rsplit(',').next().unwrap().parse().unwrap();
            assert_eq!(answered, 20, "tick row {row}");
        }
        for f in ["initial.svg", "initial.png", "final.svg", "final.png"] {
            assert!(run.out().join(f).metadata().unwrap().len() > 0, "{f}");
        }
        run.assert_nothing_left();
    }
    // Same seed, same scenario: the same world history, tick for tick.
    assert_eq!(a.read("timeline.csv"), b.read("timeline.csv"));
    let (ra, rb) = (a.report(), b.report());
    assert_eq!(ra.damage, rb.damage, "damage");
    assert_eq!(ra.baseline_damage, rb.baseline_damage, "baseline_damage");
    assert_eq!(
        ra.prevented_fraction, rb.prevented_fraction,
        "prevented_fraction"
    );
    assert_eq!(ra.threats, rb.threats, "threats");
    assert_eq!(ra.fires_removed, rb.fires_removed, "fires_removed");
    assert!(ra.prevented_fraction > 0.0, "robots prevented nothing");
}

/// Every robot process runs under `robots`, the Analyzer and the planner under `planning`, as
/// the kernel reported their policies once they had started.
fn assert_scheduling(report: &orchestrator::report::Report, robots: &str, planning: &str) {
    let mut seen = 0u32;
    for p in &report.processes {
        let want = match p.role.as_str() {
            "analyzer" | "planner" => planning,
            role if role.starts_with("robot") => robots,
            _ => continue,
        };
        assert_eq!(p.scheduling, want, "{} (pid {})", p.role, p.pid);
        seen += 1;
    }
    assert_eq!(
        seen,
        report.robots + 2,
        "every robot, the Analyzer and the planner"
    );
}

#[test]
fn another_seed_gives_another_run() {
    let a = small_run("7");
    let c = small_run("8");
    assert_ne!(a.read("timeline.csv"), c.read("timeline.csv"));
    c.assert_nothing_left();
}

/// The realtime clock: ticks start every `dt` of wall time (0.5 s here), robots late for a
/// tick keep their last command. Only what does not depend on timing is asserted.
#[test]
fn the_realtime_clock_runs_its_ticks_and_leaves_nothing() {
    let small = scenario("small.toml");
    let run = orchestrator(
        &[
            "run",
            "--scenario",
            small.to_str().unwrap(),
            "--robots",
            "20",
            "--ticks",
            "8",
            "--clock",
            "realtime",
            "--quiet",
        ],
        LIMIT,
    );
    assert!(run.status().success(), "{}", run.stderr());
    let report = run.report();
    assert_eq!(report.clock, "realtime");
    assert_eq!(report.ticks, 8);
    assert_eq!(report.robots_alive, 20);
    assert_eq!(report.bus.rejected, 0);
    assert_eq!(run.read("timeline.csv").lines().count(), 1 + 8);
    // Realtime defaults: robots may preempt on waking, planning gets what they leave.
    assert_scheduling(&report, "normal", "idle");
    // Paced by the scenario's dt, not as fast as the processes answer.
    assert!(report.wall_s >= 8.0 * 0.5 * 0.9);
    run.assert_nothing_left();
}

/// `bench-ab` with this binary as its own baseline: each round runs both swarms, they write the
/// same timeline, the one started first alternates, the options after `--` reach both runs (CBBA:
/// no Analyzer, so no Analyzer ratio), and the ratios come out of the reports.
#[test]
fn bench_ab_compares_two_binaries_round_by_round() {
    let small = scenario("small.toml");
    let run = orchestrator(
        &[
            "bench-ab",
            "--baseline",
            common::ORCHESTRATOR,
            "--scenario",
            small.to_str().unwrap(),
            "--robots",
            "6",
            "--ticks",
            "40",
            "--rounds",
            "2",
            "--",
            "--planner",
            "cbba",
        ],
        LIMIT,
    );
    assert!(run.status().success(), "bench-ab failed:\n{}", run.stderr());
    let bench: serde_json::Value = serde_json::from_str(&run.read("bench-ab.json")).unwrap();
    let rounds = bench["rounds"].as_array().unwrap();
    assert_eq!(rounds.len(), 2);
    assert_eq!(rounds[0]["ours_first"], true);
    assert_eq!(rounds[1]["ours_first"], false);
    for (k, round) in rounds.iter().enumerate() {
        assert_eq!(round["same_timeline"], true, "round {k}");
        for side in ["ours", "baseline"] {
            assert!(round[side]["robot_cpu_us_per_tick"].as_f64().unwrap() > 0.0);
            let timeline = run.out().join(format!("round-{k}/{side}/timeline.csv"));
            assert!(timeline.is_file(), "{} missing", timeline.display());
        }
    }
    for ratio in [
        "robot_cpu_ratio",
        "orchestrator_cpu_ratio",
        "ticks_per_s_ratio",
    ] {
        let r = bench[ratio].as_f64().unwrap();
        assert!(r.is_finite() && r > 0.0, "{ratio} = {r}");
    }
    assert!(bench["analyzer_cpu_ratio"].is_null());
    let report: serde_json::Value =
        serde_json::from_str(&run.read("round-1/baseline/report.json")).unwrap();
    assert_eq!(report["policy"], "cbba", "{report}");
    assert!(run.stdout().contains("median of ours / baseline"));
}

/// A baseline that is not a file is refused before any swarm starts.
#[test]
fn bench_ab_refuses_a_missing_baseline() {
    let run = orchestrator(
        &["bench-ab", "--baseline", "/nonexistent/orchestrator"],
        LIMIT,
    );
    assert!(!run.status().success());
    let stderr = run.stderr();
    assert!(
        stderr.contains("--baseline /nonexistent/orchestrator: not a file"),
        "{stderr}"
    );
    assert!(!run.out().join("bench-ab.json").exists());
    // Each side's directory is bench-ab's to give.
    let run = orchestrator(
        &[
            "bench-ab",
            "--baseline",
            common::ORCHESTRATOR,
            "--",
            "--out",
            "x",
        ],
        LIMIT,
    );
    assert!(!run.status().success());
    assert!(
        run.stderr().contains("`--out` after `--`"),
        "{}",
        run.stderr()
    );
}

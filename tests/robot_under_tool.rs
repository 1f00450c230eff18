//! A robot started under another program (`SWARM_WRAP_ROBOT`), here valgrind: how a robot's
//! instructions and memory lines per tick are measured (`scripts/robot-footprint.sh`). Valgrind
//! does not know `futex_waitv`, so this is also a run with a robot whose sleeps fall back to
//! `FUTEX_WAIT` on their first word.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::{orchestrator_with, scenario};

const LIMIT: Duration = Duration::from_secs(300);
const VALGRIND: &str = "/usr/bin/valgrind";

fn small_run(env: &[(&str, &str)]) -> common::Run {
    let small = scenario("small.toml");
    orchestrator_with(
        tempfile::tempdir().expect("temp dir"),
        &[
            "run",
            "--scenario",
            small.to_str().unwrap(),
            "--robots",
            "6",
            "--ticks",
            "40",
            "--seed",
            "7",
            common::UNREACHED_BOUND[0],
            common::UNREACHED_BOUND[1],
            // Valgrind takes seconds to start a 20 MiB binary.
            "--startup-timeout-s",
            "240",
            "--quiet",
        ],
        env,
        LIMIT,
    )
}

#[test]
fn a_robot_under_valgrind_sleeps_without_futex_waitv_and_the_run_is_the_same() {
    if let Err(why) = common::ensure_debian_package(VALGRIND, "valgrind") {
        panic!("{VALGRIND} is missing and could not be installed: {why}");
    }
    let plain = small_run(&[]);
    let wrapped = small_run(&[(
        "SWARM_WRAP_ROBOT",
        &format!("2 {VALGRIND} --tool=none --quiet"),
    )]);
    for run in [&plain, &wrapped] {
        assert!(run.status().success(), "run failed:\n{}", run.stderr());
        let report = run.report();
        assert_eq!(report.ticks, 40);
        assert_eq!(report.bus.missed_ticks, 0);
        assert_eq!(report.bus.rejected, 0);
        assert_eq!(report.bus.dropped, 0);
        run.assert_nothing_left();
    }
    // The fallback is what the robot under valgrind ran on, and only it.
    assert!(
        wrapped.stderr().contains("no futex_waitv here"),
        "the wrapped robot did not fall back:\n{}",
        wrapped.stderr()
    );
    assert!(!plain.stderr().contains("no futex_waitv here"));
    assert_eq!(
        plain.read("timeline.csv"),
        wrapped.read("timeline.csv"),
        "a robot under valgrind changed the run"
    );
}

#[test]
fn a_wrapper_that_does_not_read_as_a_robot_and_a_command_is_refused() {
    for (value, reason) in [
        ("", "empty"),
        ("seven valgrind", "the robot id is not a number"),
        ("3", "no command after the robot id"),
    ] {
        let run = small_run(&[("SWARM_WRAP_ROBOT", value)]);
        assert!(!run.status().success(), "{value:?} was taken");
        let stderr = run.stderr();
        assert!(
            stderr.contains("SWARM_WRAP_ROBOT") && stderr.contains(reason),
            "{value:?}: the error does not name the variable and `{reason}`:\n{stderr}"
        );
        run.assert_nothing_left();
    }
}

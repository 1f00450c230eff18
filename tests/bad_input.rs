//! Bad input to `orchestrator run`: a clear error naming file, line and field, and nothing
//! spawned or created.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::{orchestrator, scenario};

const LIMIT: Duration = Duration::from_secs(60);

/// Writes a copy of small.toml with `edit` applied and runs it.
fn run_edited(edit: impl Fn(String) -> String, extra: &[&str]) -> (common::Run, String) {
    let original = std::fs::read_to_string(scenario("small.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, edit(original)).unwrap();
    let mut args = vec!["run", "--scenario", path.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let run = orchestrator(&args, LIMIT);
    assert!(!run.status().success(), "a bad scenario was accepted");
    let stderr = run.stderr();
    assert!(
        stderr.contains("bad.toml"),
        "error does not name the file: {stderr}"
    );
    assert!(
        !run.out().exists(),
        "outputs were created for a bad scenario"
    );
    run.assert_nothing_left();
    (run, stderr)
}

#[test]
fn an_unknown_field_is_named_with_its_line() {
    let (_run, err) = run_edited(
        |s| s.replacen("[arena]", "[arena]\ncolour = \"red\"", 1),
        &[],
    );
    assert!(err.contains("colour"), "{err}");
    assert!(err.contains("bad.toml:"), "no line: {err}");
}

#[test]
fn nan_is_refused() {
    let (_run, err) = run_edited(|s| s.replacen("dt = ", "dt = nan\n# was ", 1), &[]);
    assert!(err.contains("dt"), "{err}");
}

#[test]
fn more_robots_than_the_bus_holds_are_refused() {
    let too_many = (bus::MAX_ROBOTS + 1).to_string();
    let (_run, err) = run_edited(|s| s, &["--robots", &too_many]);
    assert!(err.contains("robots"), "{err}");
}

/// Runs `orchestrator args…` (a `--out` of the harness appended) that must be refused as bad
/// input: exit status 2, nothing created, nothing spawned or left. Returns stderr.
fn refused_in(dir: tempfile::TempDir, args: &[&str]) -> String {
    let run = common::orchestrator_in(dir, args, LIMIT);
    let stderr = run.stderr();
    assert_eq!(run.status().code(), Some(2), "{args:?}: {stderr}");
    assert!(
        run.stdout().is_empty(),
        "{args:?} printed: {}",
        run.stdout()
    );
    assert!(
        !run.out().is_dir(),
        "{args:?}: an output directory was created"
    );
    run.assert_nothing_left();
    stderr
}

fn refused(args: &[&str]) -> String {
    refused_in(tempfile::tempdir().unwrap(), args)
}

fn small() -> String {
    scenario("small.toml").to_str().unwrap().to_owned()
}

/// The scenario values: each is refused at its field, with the allowed range, before
/// any process is spawned (they used to panic in the lockstep, or stall every child).
#[test]
fn values_the_runtime_cannot_carry_are_refused_at_their_field() {
    for (from, to, field, range) in [
        ("dt = 0.5", "dt = 1e20", "field `dt`", "[0.001, 3600]"),
        ("dt = 0.5", "dt = 1e39", "field `dt`", "[0.001, 3600]"),
        ("dt = 0.5", "dt = 1e-50", "field `dt`", "[0.001, 3600]"),
        (
            "speed = 1.2",
            "speed = 1e39",
            "field `robots.types[0].speed`",
            "[0, 1000]",
        ),
    ] {
        let (run, err) = run_edited(|s| s.replacen(from, to, 1), &[]);
        assert_eq!(run.status().code(), Some(2), "{err}");
        assert!(err.contains(field) && err.contains(range), "{to}: {err}");
        // file:line:column
        assert!(
            err.contains("bad.toml:8:") || !from.starts_with("dt"),
            "{err}"
        );
    }
}

#[test]
fn an_arena_beyond_the_grid_budget_is_refused() {
    let (run, err) = run_edited(
        |s| {
            s.replacen("width = 50.0", "width = 20000.0", 1).replacen(
                "height = 40.0",
                "height = 20000.0",
                1,
            )
        },
        &["--robots", "1"],
    );
    assert_eq!(run.status().code(), Some(2), "{err}");
    assert!(
        err.contains("field `arena.width`") && err.contains("[1, 10000]"),
        "{err}"
    );
    let (_run, err) = run_edited(
        |s| {
            s.replacen("width = 50.0", "width = 2000.0", 1).replacen(
                "height = 40.0",
                "height = 2000.0",
                1,
            )
        },
        &["--robots", "1"],
    );
    assert!(err.contains("4000000 navigation cells"), "{err}");
}

#[test]
fn command_line_values_beyond_their_range_are_refused_by_option() {
    let s = small();
    for (args, option) in [
        (vec!["--ticks", "4294967295"], "--ticks"),
        (vec!["--ticks", "0"], "--ticks"),
        (
            vec!["--startup-timeout-s", "18446744073709551615"],
            "--startup-timeout-s",
        ),
        (vec!["--tick-timeout-ms", "0"], "--tick-timeout-ms"),
        (
            vec!["--restart-backoff-ms", "1000000000"],
            "--restart-backoff-ms",
        ),
        (vec!["--planner-iterations", "0"], "--planner-iterations"),
        (vec!["--chaos", "1.5"], "--chaos"),
        (vec!["--chaos", "NaN"], "--chaos"),
        (vec!["--comm-range", "0"], "--comm-range"),
        (vec!["--comm-range", "1e7"], "--comm-range"),
        (vec!["--comm-range", "inf"], "--comm-range"),
    ] {
        let mut all = vec!["run", "--scenario", &s, "--quiet"];
        all.extend_from_slice(&args);
        let err = refused(&all);
        assert!(err.contains(option), "{args:?}: {err}");
    }
}

/// `bench-wakeups` forks its members: a count or a size beyond its bounds is refused by
/// option before any member exists.
#[test]
fn bench_wakeups_values_beyond_their_range_are_refused_by_option() {
    for (args, option) in [
        (vec!["--members", "0"], "--members"),
        (vec!["--members", "100,5000"], "--members"),
        (vec!["--pages", "4097"], "--pages"),
        (vec!["--ticks", "0"], "--ticks"),
    ] {
        let mut all = vec!["bench-wakeups"];
        all.extend_from_slice(&args);
        let err = refused(&all);
        assert!(err.contains(option), "{args:?}: {err}");
    }
}

#[test]
fn files_that_are_no_scenario_are_refused_by_name() {
    let err = refused(&["run", "--scenario", "/dev/zero", "--quiet"]);
    assert!(
        err.contains("/dev/zero: cannot read the scenario: not a regular file"),
        "{err}"
    );
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap().to_owned();
    let err = refused_in(dir, &["run", "--scenario", &d, "--quiet"]);
    assert!(err.contains("a directory"), "{err}");
}

#[test]
fn faults_that_can_never_fire_are_refused() {
    let s = small();
    for (args, needle) in [
        (
            vec!["--ticks", "50", "--kill", "robot:1@5000"],
            "--kill robot:1@5000:KILL: tick 5000 is past the run",
        ),
        (
            vec!["--ticks", "50", "--corrupt", "report@50"],
            "--corrupt report@50",
        ),
        (
            vec!["--chaos-window", "5..10"],
            "--chaos-window 5..10: without --chaos",
        ),
        (vec!["--resume", "robot:2@9"], "--resume robot:2@9"),
        (
            vec!["--planner", "cbba", "--kill", "analyzer@5"],
            "analyzer targeted, but the run has none",
        ),
        (vec!["--kill", "orchestrator@5:TERM"], "only KILL"),
        (
            vec!["--kill", "robot:3@5", "--kill", "robot:3@9:STOP"],
            "robot:3 has ended at tick 5",
        ),
    ] {
        let mut all = vec!["run", "--scenario", &s, "--quiet"];
        all.extend_from_slice(&args);
        let err = refused(&all);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn an_output_path_that_is_a_file_is_refused_naming_out() {
    let s = small();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("out"), "not a directory").unwrap();
    let err = refused_in(dir, &["run", "--scenario", &s, "--quiet", "--ticks", "5"]);
    assert!(
        err.contains("--out ") && err.contains("exists and is not a directory"),
        "{err}"
    );
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("out"), "").unwrap();
    let err = refused_in(dir, &["compare", "--scenario", &s, "--seeds", "1"]);
    assert!(err.contains("--out "), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().to_str().unwrap().to_owned();
    let err = refused_in(
        dir,
        &["bench-faults", "--scenario", &s, "--quick", "--json", &json],
    );
    assert!(
        err.contains("--json ") && err.contains("is a directory"),
        "{err}"
    );
}

#[test]
fn recording_replay_and_live_options_are_refused_by_option() {
    let s = small();
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().to_str().unwrap().to_owned();
    let err = refused_in(
        dir,
        &["run", "--scenario", &s, "--quiet", "--record", &record],
    );
    assert!(
        err.contains("--record ") && err.contains("is a directory"),
        "{err}"
    );
    // A port someone else listens on: refused before any process starts.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let err = refused(&["run", "--scenario", &s, "--quiet", "--live", &addr]);
    assert!(
        err.contains(&format!("--live {addr}: cannot listen")),
        "{err}"
    );
    let err = refused(&["run", "--scenario", &s, "--quiet", "--live", "localhost"]);
    assert!(err.contains("--live"), "{err}");
    for pairs in ["0", "101"] {
        let err = refused(&["bench-record", "--scenario", &s, "--pairs", pairs]);
        assert!(err.contains("--pairs"), "{err}");
    }
    let err = refused(&["replay", "/dev/zero"]);
    assert!(
        err.contains("--check") && err.contains("--planner"),
        "{err}"
    );
    let err = refused(&["replay", "/dev/zero", "--check"]);
    assert!(
        err.starts_with("replay: /dev/zero: not a regular file"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}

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

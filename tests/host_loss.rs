//! A host dies mid-run (its agent SIGKILLed): the orchestrator finds the host lost, its robots
//! lost, their goals reassigned, and the run completes with no goal lost. The agent's robots
//! leave by themselves (parent-death signal), and the host's next agent removes what the dead
//! one left in its `/dev/shm`.
//!
//! This test binary makes itself a child subreaper, so the dead agent's robots become its
//! children and their exits are waited for. It holds one test only.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::hosts::{Host, Orchestrator, free_endpoint, secret_file};
use common::scenario;
use orchestrator::faults::FaultSignal;

const LIMIT: Duration = Duration::from_secs(240);

/// Waits for `n` children of this process that are neither `but` to end; returns their raw
/// statuses.
fn reap_orphans(n: usize) -> Vec<i32> {
    let mut ended = Vec::new();
    while ended.len() < n {
        let mut status = 0;
        // SAFETY: waitpid on any child with a valid status pointer.
        let pid = unsafe { libc::waitpid(-1, &mut status, 0) };
        if pid <= 0 {
            break;
        }
        ended.push(status);
    }
    ended
}

#[test]
fn a_killed_agent_is_a_lost_host_and_the_run_completes_without_losing_a_goal() {
    // SAFETY: prctl with constant arguments; orphaned descendants become this process's.
    assert_eq!(
        unsafe { libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) },
        0
    );
    let small = scenario("small.toml");
    let keys = tempfile::tempdir().unwrap();
    let secret = secret_file(keys.path(), "secret", "s3cret");
    let endpoint = free_endpoint();
    let mut orchestrator = Orchestrator::start(&[
        "run",
        "--scenario",
        small.to_str().unwrap(),
        "--robots",
        "20",
        "--ticks",
        "1500",
        "--quiet",
        "--listen",
        &endpoint,
        "--remote",
        "b:10",
        "--secret-file",
        secret.to_str().unwrap(),
    ]);
    orchestrator.expect("listening for hosts", LIMIT);
    let mut host = Host::start(&endpoint, "b", &secret, &[], true);
    let agent = host.agent_pid(LIMIT);
    orchestrator.expect("the clock starts", LIMIT);
    // SAFETY: killing the agent this test started.
    assert_eq!(unsafe { libc::kill(agent as i32, libc::SIGKILL) }, 0);

    let run = orchestrator.finish(LIMIT);
    let host = host.finish(LIMIT);
    assert!(run.status().success(), "{}", run.stderr());
    assert_eq!(host.agent_exit, Some(128 + libc::SIGKILL), "{host:?}");

    // The agent's ten robots were told by the parent-death signal and left cleanly.
    let orphans = reap_orphans(10);
    assert_eq!(orphans.len(), 10, "{orphans:?}");
    for status in orphans {
        assert!(libc::WIFEXITED(status), "{status:#x}");
        assert_eq!(libc::WEXITSTATUS(status), 143);
    }

    let report = run.report();
    assert_eq!(report.ticks, 1500);
    assert_eq!(report.goals_lost, 0, "{:?}", report.faults);
    let lost: Vec<_> = report
        .faults
        .iter()
        .filter(|f| f.target == "host:b")
        .collect();
    assert_eq!(lost.len(), 1, "{:?}", report.faults);
    assert_eq!(lost[0].signal, FaultSignal::Lost);
    assert_eq!(lost[0].pid, agent);
    assert!(lost[0].detected_tick.is_some());
    assert!(lost[0].detect_ms.is_some_and(|ms| ms >= 0.0));
    assert!(report.hosts[0].link.lost);
    assert!(report.robots_alive <= 10);
    assert_eq!(report.leftovers.shm_files, 0);

    // The dead agent could not clean up; the host's next agent did.
    assert_eq!(host.shm, "", "{host:?}");
    run.assert_nothing_left();
}

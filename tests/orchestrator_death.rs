//! The orchestrator dies (SIGKILL, mid-run): its children notice and leave, and the next run
//! removes what the dead one left in `/dev/shm` and in its temp directory.
//!
//! This test binary makes itself a child subreaper, so the orphaned robots become its children
//! and their exits are waited for, not polled. It holds one test only: a subreaper reaps every
//! descendant, which would disturb other tests in the same process.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use bus::liveness::{RunGuard, RunScope};
use common::{ORCHESTRATOR, scenario};

/// Waits for every remaining child of this process; returns (pid, raw status) for each.
/// Kills them all if they do not end within `limit`.
fn reap_all(limit: Duration) -> Vec<(i32, i32)> {
    let (tx, rx) = mpsc::channel();
    let collector = std::thread::spawn(move || {
        let mut ended = Vec::new();
        loop {
            let mut status = 0;
            // SAFETY: waitpid on any child with a valid status pointer.
            let pid = unsafe { libc::waitpid(-1, &mut status, 0) };
            if pid <= 0 {
                break;
            }
            ended.push((pid, status));
        }
        let _ = tx.send(ended);
    });
    match rx.recv_timeout(limit) {
        Ok(ended) => {
            collector.join().unwrap();
            ended
        }
        Err(_) => {
            // Orphans that did not leave: kill them so the test leaves nothing, then fail.
            let me = std::process::id().to_string();
            for e in std::fs::read_dir("/proc").unwrap().flatten() {
                let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
                    continue;
                };
                let ppid = stat
                    .rsplit_once(')')
                    .and_then(|(_, r)| r.split_whitespace().nth(1).map(str::to_string));
                if ppid.as_deref() == Some(me.as_str())
                    && let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>()
                {
                    // SAFETY: killing this test's own (adopted) children.
                    unsafe { libc::kill(pid, libc::SIGKILL) };
                }
            }
            let _ = rx.recv();
            panic!("children of the dead orchestrator did not leave within {limit:?}");
        }
    }
}

#[test]
fn robots_leave_when_the_orchestrator_dies_and_the_next_run_cleans_up() {
    // SAFETY: prctl with constant arguments; makes orphaned descendants this process's children.
    assert_eq!(
        unsafe { libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) },
        0
    );
    let dir = tempfile::tempdir().unwrap();
    let small = scenario("small.toml");
    let mut child = Command::new(ORCHESTRATOR)
        .args([
            "run",
            "--scenario",
            small.to_str().unwrap(),
            "--robots",
            "20",
            "--ticks",
            "300",
        ])
        .args(["--kill", "orchestrator@40", "--quiet", "--out"])
        .arg(dir.path().join("out"))
        .env("TMPDIR", dir.path())
        .env("RUST_LOG", "error")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let dead_pid = child.id();
    // Whatever the test finds, nothing of the dead run survives it.
    let _guard = RunGuard::new(RunScope::owner(dead_pid, dir.path()));
    let status = child.wait().unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(
        status.signal(),
        Some(libc::SIGKILL),
        "the orchestrator did not die as asked: {status:?}"
    );

    // Its 20 robots, the Analyzer and the planner were told (PR_SET_PDEATHSIG) and leave
    // cleanly: exit 143, terminated by request, not killed.
    let ended = reap_all(Duration::from_secs(60));
    assert_eq!(ended.len(), 22, "{ended:?}");
    for (pid, status) in &ended {
        assert!(
            libc::WIFEXITED(*status),
            "pid {pid} did not exit by itself: {status:#x}"
        );
        assert_eq!(libc::WEXITSTATUS(*status), 143, "pid {pid}");
    }

    // The dead orchestrator could not clean up: its shm files and bus root are still there.
    let left = || bus::liveness::leftovers(RunScope::owner(dead_pid, dir.path())).unwrap();
    assert!(
        !left().shm_files.is_empty(),
        "nothing left to clean: the test would prove nothing"
    );
    assert_eq!(left().roots.len(), 1);

    // The next run, in the same temp directory, removes them.
    let next = {
        let out = dir.path().join("next");
        let run = Command::new(ORCHESTRATOR)
            .args([
                "run",
                "--scenario",
                small.to_str().unwrap(),
                "--robots",
                "20",
                "--ticks",
                "20",
                "--quiet",
                "--out",
            ])
            .arg(&out)
            .env("TMPDIR", dir.path())
            .env("RUST_LOG", "error")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        let _ = reap_all(Duration::from_secs(60));
        run
    };
    assert!(next.success());
    assert_eq!(
        left().shm_files,
        Vec::<String>::new(),
        "the next run left the dead run's files"
    );
    assert_eq!(left().roots.len(), 0);
}

//! Robots on a second host: the host is a process tree in its own mount namespace (private
//! `/dev/shm` and `/tmp`), joined to the orchestrator over Zenoh on loopback TCP.
//!
//! Half the swarm on the other host gives the all-local run's timeline, byte for byte; a host
//! with the wrong secret is refused and counted, and the run does not notice; neither host
//! keeps anything of the run.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::hosts::{Host, Orchestrator, free_endpoint, secret_file};
use common::scenario;

const LIMIT: Duration = Duration::from_secs(240);

#[test]
fn half_the_swarm_on_another_host_gives_the_local_timeline_and_a_wrong_secret_is_refused() {
    let small = scenario("small.toml");
    let small = small.to_str().unwrap();
    let base = [
        "run",
        "--scenario",
        small,
        "--robots",
        "20",
        "--ticks",
        "200",
        "--quiet",
    ];
    let local = common::orchestrator(&base, LIMIT);
    assert!(local.status().success(), "{}", local.stderr());

    let keys = tempfile::tempdir().unwrap();
    let secret = secret_file(keys.path(), "secret", "the-run's-own-secret");
    let wrong = secret_file(keys.path(), "wrong", "a-guess");
    let endpoint = free_endpoint();
    let mut args = base.to_vec();
    args.extend([
        "--listen",
        &endpoint,
        "--remote",
        "b:10",
        "--secret-file",
        secret.to_str().unwrap(),
    ]);
    let mut orchestrator = Orchestrator::start(&args);
    orchestrator.expect("listening for hosts", LIMIT);

    // An intruder under the expected name but with the wrong secret gets no session.
    let intruder =
        Host::start(&endpoint, "b", &wrong, &["--startup-timeout-s", "2"], false).finish(LIMIT);
    assert_eq!(intruder.agent_exit, Some(1), "{intruder:?}");
    assert!(
        intruder.log.contains("cannot join the run"),
        "{}",
        intruder.log
    );

    let host = Host::start(&endpoint, "b", &secret, &[], false);
    let run = orchestrator.finish(LIMIT);
    let host = host.finish(LIMIT);
    assert!(run.status().success(), "{}", run.stderr());
    assert_eq!(host.agent_exit, Some(0), "{host:?}");

    assert_eq!(
        run.read("timeline.csv"),
        local.read("timeline.csv"),
        "the split run's timeline differs from the all-local run's"
    );
    let report = run.report();
    assert_eq!(report.hosts.len(), 1);
    let b = &report.hosts[0];
    assert_eq!(b.link.name, "b");
    assert_eq!(b.link.robots, (10..20).collect::<Vec<u32>>());
    assert!(!b.link.lost);
    assert_eq!(b.link.leftovers, Some(0));
    assert_eq!(b.link.rejected_here, 0);
    assert_eq!(b.link.rejected_on_host, 0);
    // Every remote robot answered every tick (plus hello, ready and bye).
    assert_eq!(b.link.samples_from_host, 10 * (200 + 3));
    assert!(b.frames_measured >= 200);
    let bridge = report.bridge.expect("a run with hosts reports its link");
    assert!(bridge.refused_peers >= 1, "{bridge:?}");
    assert_eq!(report.robot_hosts[0], "local");
    assert_eq!(report.robot_hosts[19], "b");
    assert_eq!(report.bus.missed_ticks, 0);
    assert_eq!(report.leftovers.shm_files, 0);

    // Nothing left on either host.
    assert_eq!(host.shm, "", "{host:?}");
    assert_eq!(host.tmp, "", "{host:?}");
    assert_eq!(intruder.shm, "", "{intruder:?}");
    run.assert_nothing_left();
    local.assert_nothing_left();
}

#[test]
fn bad_remote_input_stops_the_run_before_it_starts_and_leaves_nothing() {
    let small = scenario("small.toml");
    let keys = tempfile::tempdir().unwrap();
    let secret = secret_file(keys.path(), "secret", "s3cret");
    let secret = secret.to_str().unwrap();
    // A port this test holds: the orchestrator cannot listen there.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let taken = format!("tcp/{}", taken.local_addr().unwrap());
    let free = free_endpoint();
    let missing = keys.path().join("missing");
    let missing = missing.to_str().unwrap();
    // `--listen L --remote R --secret-file S`, then more options.
    let remote = |listen: &str, host: &str, secret: &str, more: &[&str]| -> Vec<String> {
        [
            "--listen",
            listen,
            "--remote",
            host,
            "--secret-file",
            secret,
        ]
        .iter()
        .chain(more)
        .map(|a| a.to_string())
        .collect()
    };
    // Bad input exits with 2; an endpoint taken or a host that never comes is the machine's
    // state, not the command line's, and exits with 1.
    let cases: Vec<(Vec<String>, i32, &str)> = vec![
        (remote(&taken, "b:5", secret, &[]), 1, "cannot listen on"),
        (remote(&free, "b/c:5", secret, &[]), 2, "host name `b/c`"),
        (remote(&free, "b:30", secret, &[]), 2, "the swarm has 20"),
        (remote(&free, "b:5", missing, &[]), 2, "secret file"),
        (
            remote(&free, "b:5", "/dev/zero", &[]),
            2,
            "not a regular file",
        ),
        (
            remote("127.0.0.1:7447", "b:5", secret, &[]),
            2,
            "expected tcp/HOST:PORT",
        ),
        (
            remote(&free, "b:5", secret, &["--startup-timeout-s", "1"]),
            1,
            "host(s) b did not come within 1s",
        ),
        (
            remote(&free, "b:5", secret, &["--kill", "robot:17@5"]),
            2,
            "runs on host `b`",
        ),
        (vec!["--remote".into(), "b:5".into()], 2, "--listen"),
    ];
    for (extra, code, expected) in cases {
        let mut args = vec![
            "run",
            "--scenario",
            small.to_str().unwrap(),
            "--robots",
            "20",
            "--ticks",
            "50",
            "--quiet",
        ];
        args.extend(extra.iter().map(String::as_str));
        let run = common::orchestrator(&args, LIMIT);
        assert_eq!(
            run.status().code(),
            Some(code),
            "{extra:?}: {}",
            run.stderr()
        );
        assert!(
            run.stderr().contains(expected),
            "{extra:?}: {}",
            run.stderr()
        );
        assert!(
            !run.out().join("timeline.csv").exists(),
            "{extra:?} ran ticks"
        );
        run.assert_nothing_left();
    }
}

#[test]
fn a_host_agent_refuses_bad_options_before_it_connects() {
    let keys = tempfile::tempdir().unwrap();
    let secret = secret_file(keys.path(), "secret", "s3cret");
    let secret = secret.to_str().unwrap();
    // Each case changes one option of a good command line.
    let cases = [
        ("--connect", "tcp127.0.0.1:7447", "expected tcp/HOST:PORT"),
        ("--connect", "udp/127.0.0.1:7447", "protocol `udp`"),
        ("--startup-timeout-s", "0", "0 is not in 1..=3600"),
        ("--secret-file", "/dev/zero", "not a regular file"),
    ];
    for (option, value, expected) in cases {
        let mut args = vec!["host", "--name", "b", "--once"];
        for (o, good) in [
            ("--connect", "tcp/127.0.0.1:9"),
            ("--secret-file", secret),
            ("--startup-timeout-s", "1"),
        ] {
            args.extend([o, if o == option { value } else { good }]);
        }
        let out = std::process::Command::new(common::ORCHESTRATOR)
            .args(&args)
            .env("TMPDIR", keys.path())
            .env("RUST_LOG", "warn")
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{option} {value}: {stderr}");
        assert!(stderr.contains(expected), "{option} {value}: {stderr}");
    }
}

//! The harness of the multi-process tests: runs the real `orchestrator` binary (which spawns
//! the real robot processes) in a private temp directory, with a bound on time, and makes sure
//! nothing of the run survives the test, also when the test fails (`bus::liveness`'s guard and
//! its one check of what a run left).

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use bus::liveness::{RunGuard, RunScope};
use orchestrator::report::Report;

/// A tick bound no loaded machine reaches, for runs compared tick for tick: a process the
/// lockstep stopped waiting for would change the run.
pub const UNREACHED_BOUND: [&str; 2] = ["--tick-timeout-ms", "60000"];

/// The orchestrator binary cargo built for these tests.
pub const ORCHESTRATOR: &str = env!("CARGO_BIN_EXE_orchestrator");

/// A scenario file of the repository.
pub fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("scenarios")
        .join(name)
}

/// One orchestrator invocation. Its temp directory (TMPDIR of the run, so the bus roots live
/// there too) and every process and `/dev/shm` file of the run are removed on drop.
pub struct Run {
    /// Kills what is left of the run and removes its files; declared first, so dropped before
    /// the temp directory.
    _guard: RunGuard,
    pub dir: tempfile::TempDir,
    pub pid: u32,
    pub output: Option<Output>,
}

impl Run {
    /// The run's output directory (`--out`).
    pub fn out(&self) -> PathBuf {
        self.dir.path().join("out")
    }

    /// The `report.json` the run wrote, read through the orchestrator's own type: a field
    /// renamed there fails to compile here.
    pub fn report(&self) -> Report {
        let text = std::fs::read_to_string(self.out().join("report.json")).expect("report.json");
        serde_json::from_str(&text).expect("report.json is a Report")
    }

    /// A text file the run wrote.
    pub fn read(&self, name: &str) -> String {
        std::fs::read_to_string(self.out().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    pub fn status(&self) -> std::process::ExitStatus {
        self.output.as_ref().unwrap().status
    }

    pub fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.output.as_ref().unwrap().stderr).into_owned()
    }

    pub fn stdout(&self) -> String {
        String::from_utf8_lossy(&self.output.as_ref().unwrap().stdout).into_owned()
    }

    /// Asserts that nothing of the run is left: no process, no shm file, no bus root.
    pub fn assert_nothing_left(&self) {
        let left = bus::liveness::leftovers(RunScope::owner(self.pid, self.dir.path()))
            .expect("look for what the run left");
        assert_eq!(
            left.processes,
            Vec::<u32>::new(),
            "processes of the run are left"
        );
        assert_eq!(
            left.shm_files,
            Vec::<String>::new(),
            "shm files of the run are left"
        );
        assert_eq!(
            left.roots,
            Vec::<PathBuf>::new(),
            "bus roots of the run are left"
        );
    }
}

/// Runs `orchestrator args… --out <tmp>/out` to completion, killing it after `limit`.
pub fn orchestrator(args: &[&str], limit: Duration) -> Run {
    orchestrator_in(tempfile::tempdir().expect("temp dir"), args, limit)
}

/// [`orchestrator`] in a temp directory the test has prepared (e.g. with a file where
/// `<tmp>/out` goes).
pub fn orchestrator_in(dir: tempfile::TempDir, args: &[&str], limit: Duration) -> Run {
    orchestrator_with(dir, args, &[], limit)
}

/// [`orchestrator_in`] with more environment variables for the orchestrator (and so for every
/// process it starts).
pub fn orchestrator_with(
    dir: tempfile::TempDir,
    args: &[&str],
    env: &[(&str, &str)],
    limit: Duration,
) -> Run {
    let out = dir.path().join("out");
    // `--out` goes before a `--`: what follows that is passed on (bench-ab's run options).
    let (own, passed) = args.split_at(args.iter().position(|a| *a == "--").unwrap_or(args.len()));
    let child = Command::new(ORCHESTRATOR)
        .args(own)
        .envs(env.iter().copied())
        .arg("--out")
        .arg(&out)
        .args(passed)
        .env("TMPDIR", dir.path())
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start orchestrator");
    let pid = child.id();
    let mut run = Run {
        _guard: RunGuard::new(RunScope::owner(pid, dir.path())),
        dir,
        pid,
        output: None,
    };
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(limit) {
        Ok(result) => run.output = Some(result.expect("wait for orchestrator")),
        Err(_) => {
            // SAFETY: killing the orchestrator this test started.
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
            let output = rx.recv().ok().and_then(Result::ok);
            let stderr = output
                .map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
                .unwrap_or_default();
            panic!("orchestrator {args:?} did not finish within {limit:?}; stderr:\n{stderr}");
        }
    }
    run
}
/// Makes sure `program` (a path) is there, installing Debian's `package` with apt-get (through
/// `sudo` unless root) when it is not: the README's one test command then passes on a fresh
/// machine too.
pub fn ensure_debian_package(program: &str, package: &str) -> Result<(), String> {
    if Path::new(program).exists() {
        return Ok(());
    }
    let uid = Command::new("id")
        .arg("-u")
        .output()
        .map_err(|e| format!("id -u: {e}"))?;
    let root = String::from_utf8_lossy(&uid.stdout).trim() == "0";
    for args in [
        &["update", "-qq"][..],
        &["install", "-y", "-qq", package][..],
    ] {
        let mut apt = if root {
            Command::new("apt-get")
        } else {
            let mut sudo = Command::new("sudo");
            sudo.arg("apt-get");
            sudo
        };
        let status = apt
            .args(args)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .status()
            .map_err(|e| format!("apt-get {}: {e}", args.join(" ")))?;
        if !status.success() {
            return Err(format!("apt-get {}: {status}", args.join(" ")));
        }
    }
    if Path::new(program).exists() {
        Ok(())
    } else {
        Err(format!(
            "apt-get installed {package}, yet {program} is not there"
        ))
    }
}

pub mod hosts;

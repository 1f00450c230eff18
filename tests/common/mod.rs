//! The harness of the multi-process tests: runs the real `orchestrator` binary (which spawns
//! the real robot processes) in a private temp directory, with a bound on time, and makes sure
//! nothing of the run survives the test, also when the test fails.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// The orchestrator binary cargo built for these tests.
pub const ORCHESTRATOR: &str = env!("CARGO_BIN_EXE_orchestrator");

/// A scenario file of the repository.
pub fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("scenarios")
        .join(name)
}

/// One orchestrator invocation. Its temp directory (TMPDIR of the run, so the bus root lives
/// there too) and every process and `/dev/shm` file of the run are removed on drop.
pub struct Run {
    pub dir: tempfile::TempDir,
    pub pid: u32,
    pub output: Option<Output>,
}

impl Run {
    /// The run's output directory (`--out`).
    pub fn out(&self) -> PathBuf {
        self.dir.path().join("out")
    }

    /// The `report.json` the run wrote.
    pub fn report(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.out().join("report.json")).expect("report.json");
        serde_json::from_str(&text).expect("report.json is JSON")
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

    /// The iceoryx2 file prefix of every bus this orchestrator created.
    pub fn bus_prefix(&self) -> String {
        format!("sw{}_", self.pid)
    }

    /// `/dev/shm` files of this run.
    pub fn shm_files(&self) -> Vec<String> {
        let prefix = self.bus_prefix();
        std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with(&prefix))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Processes of this run still present (robots carry the bus prefix on their command line).
    pub fn processes(&self) -> Vec<u32> {
        let needle = self.bus_prefix();
        let mut found = Vec::new();
        let Ok(entries) = std::fs::read_dir("/proc") else {
            return found;
        };
        for e in entries.flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
                continue;
            };
            if let Ok(cmdline) = std::fs::read(e.path().join("cmdline"))
                && (String::from_utf8_lossy(&cmdline).contains(&needle)
                    || pid == self.pid_if_alive())
            {
                found.push(pid);
            }
        }
        found
    }

    fn pid_if_alive(&self) -> u32 {
        // SAFETY: signal 0 only probes whether the pid exists.
        if self.output.is_none() && unsafe { libc::kill(self.pid as i32, 0) } == 0 {
            self.pid
        } else {
            0
        }
    }

    /// Bus root directories of this run left in its temp directory.
    pub fn bus_roots(&self) -> Vec<String> {
        std::fs::read_dir(self.dir.path())
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with("swarm-bus-"))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Asserts that nothing of the run is left: no process, no shm file, no bus root.
    pub fn assert_nothing_left(&self) {
        assert_eq!(
            self.processes(),
            Vec::<u32>::new(),
            "processes of the run are left"
        );
        assert_eq!(
            self.shm_files(),
            Vec::<String>::new(),
            "shm files of the run are left"
        );
        assert_eq!(
            self.bus_roots(),
            Vec::<String>::new(),
            "bus roots of the run are left"
        );
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        // Whatever happened in the test: kill what is left of the run and remove its files.
        for pid in self.processes() {
            // SAFETY: killing processes of this test's own run.
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
        }
        for f in self.shm_files() {
            let _ = std::fs::remove_file(Path::new("/dev/shm").join(f));
        }
    }
}

/// Runs `orchestrator args… --out <tmp>/out` to completion, killing it after `limit`.
pub fn orchestrator(args: &[&str], limit: Duration) -> Run {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let child = Command::new(ORCHESTRATOR)
        .args(args)
        .arg("--out")
        .arg(&out)
        .env("TMPDIR", dir.path())
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start orchestrator");
    let pid = child.id();
    let mut run = Run {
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

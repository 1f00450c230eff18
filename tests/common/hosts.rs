//! A second host on this machine, for the multi-host tests: the agent runs in its own mount
//! namespace with private tmpfs on `/dev/shm` and `/tmp` (`unshare -m`, as root), so nothing
//! of its bus can be shared with the orchestrator's; everything between the two goes over Zenoh
//! on loopback TCP. The orchestrator of such a run is started here too, with its log read
//! line by line, so a test can wait for what it announces.

use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use super::{ORCHESTRATOR, Run};

/// A free loopback TCP endpoint (a port bound and released).
pub fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("tcp/127.0.0.1:{port}")
}

/// Writes a secret file (mode 0600) into `dir`.
pub fn secret_file(dir: &Path, name: &str, secret: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let path = dir.join(name);
    std::fs::write(&path, format!("{secret}\n")).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    path
}

/// Lines a child writes, read on a thread of their own.
pub struct Lines {
    rx: mpsc::Receiver<String>,
    pub seen: Vec<String>,
}

impl Lines {
    fn read(stream: impl std::io::Read + Send + 'static) -> Self {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Self {
            rx,
            seen: Vec::new(),
        }
    }

    /// Waits for a line containing `needle`; returns it, or `None` if the stream ended or
    /// `limit` passed first.
    pub fn wait_for(&mut self, needle: &str, limit: Duration) -> Option<String> {
        let deadline = Instant::now() + limit;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = self.rx.recv_timeout(left).ok()?;
            self.seen.push(line.clone());
            if line.contains(needle) {
                return Some(line);
            }
        }
    }

    /// Everything until the stream ends (or `limit`).
    pub fn rest(&mut self, limit: Duration) -> &[String] {
        let deadline = Instant::now() + limit;
        while let Ok(line) = self
            .rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
        {
            self.seen.push(line);
        }
        &self.seen
    }
}

/// An orchestrator run in progress, whose stderr is read line by line.
pub struct Orchestrator {
    run: Option<Run>,
    child: Option<Child>,
    pub log: Lines,
}

impl Orchestrator {
    /// Starts `orchestrator args… --out <tmp>/out` with its own TMPDIR.
    pub fn start(args: &[&str]) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let mut child = Command::new(ORCHESTRATOR)
            .args(args)
            .arg("--out")
            .arg(dir.path().join("out"))
            .env("TMPDIR", dir.path())
            .env("RUST_LOG", "warn,orchestrator=info,bridge=info")
            .env("NO_COLOR", "1")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let log = Lines::read(child.stderr.take().unwrap());
        let run = Run {
            _guard: bus::liveness::RunGuard::new(bus::liveness::RunScope::owner(
                child.id(),
                dir.path(),
            )),
            dir,
            pid: child.id(),
            output: None,
        };
        Self {
            run: Some(run),
            child: Some(child),
            log,
        }
    }

    /// Waits for a log line containing `needle`; panics with the log so far if it does not come.
    pub fn expect(&mut self, needle: &str, limit: Duration) -> String {
        match self.log.wait_for(needle, limit) {
            Some(line) => line,
            None => panic!(
                "the orchestrator never said `{needle}`; its log:\n{}",
                self.log.seen.join("\n")
            ),
        }
    }

    /// Waits for the run to end (killing it after `limit`) and returns it.
    pub fn finish(mut self, limit: Duration) -> Run {
        let child = self.child.take().unwrap();
        let (tx, rx) = mpsc::channel();
        let pid = child.id();
        std::thread::spawn(move || {
            let _ = tx.send(child.wait_with_output());
        });
        let output = match rx.recv_timeout(limit) {
            Ok(r) => r.unwrap(),
            Err(_) => {
                // SAFETY: killing the orchestrator this test started.
                unsafe { libc::kill(pid as i32, libc::SIGKILL) };
                let _ = rx.recv();
                panic!(
                    "the orchestrator did not finish within {limit:?}; its log:\n{}",
                    self.log.rest(Duration::from_secs(1)).join("\n")
                );
            }
        };
        let stderr = self.log.rest(Duration::from_secs(5)).join("\n");
        let mut run = self.run.take().unwrap();
        run.output = Some(std::process::Output {
            stderr: stderr.into_bytes(),
            ..output
        });
        run
    }
}

impl Drop for Orchestrator {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// What the host's wrapper prints after its agent (and an optional second agent that only
/// cleans up) ended: its `/dev/shm` and `/tmp`, which are the host's own.
const HOST_SCRIPT: &str = r#"
set -u
secret=$(cat "$HOST_SECRET_FILE")
mount -t tmpfs tmpfs /dev/shm || exit 90
mount -t tmpfs tmpfs /tmp || exit 91
umask 077
printf '%s\n' "$secret" > /tmp/secret
export TMPDIR=/tmp
"$ORCHESTRATOR" host --connect "$HOST_ENDPOINT" --name "$HOST_NAME" --once --secret-file /tmp/secret "$@" &
agent=$!
echo "agent $agent"
rc=0
wait "$agent" || rc=$?
echo "agent-exit $rc"
if [ -n "${HOST_THEN_CLEAN:-}" ]; then
    # A later agent on this host removes what a dead one left (it then finds nobody to join).
    "$ORCHESTRATOR" host --connect tcp/127.0.0.1:1 --name "$HOST_NAME" --once --secret-file /tmp/secret --startup-timeout-s 1 2>/dev/null
fi
rm -f /tmp/secret
echo "shm: $(ls -A /dev/shm | tr '\n' ' ')"
echo "tmp: $(ls -A /tmp | tr '\n' ' ')"
exit "$rc"
"#;

/// A host agent in its own mount namespace. Its whole process group is killed and reaped on
/// drop, whatever happened.
pub struct Host {
    pgid: i32,
    status: mpsc::Receiver<ExitStatus>,
    ended: bool,
    pub out: Lines,
    pub log: Lines,
}

impl Host {
    /// Starts `orchestrator host --connect endpoint --name name --once --secret-file …` plus
    /// `extra`. With `clean_after`, a second agent runs once the first has ended, and cleans up.
    pub fn start(
        endpoint: &str,
        name: &str,
        secret: &Path,
        extra: &[&str],
        clean_after: bool,
    ) -> Self {
        let mut cmd = Command::new("unshare");
        cmd.args(["-m", "sh", "-c", HOST_SCRIPT, "host"])
            .args(extra)
            .env("ORCHESTRATOR", ORCHESTRATOR)
            .env("HOST_ENDPOINT", endpoint)
            .env("HOST_NAME", name)
            .env("HOST_SECRET_FILE", secret)
            .env("RUST_LOG", "warn,orchestrator=info")
            .env("NO_COLOR", "1")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0);
        if clean_after {
            cmd.env("HOST_THEN_CLEAN", "1");
        }
        let mut child = cmd.spawn().unwrap();
        let out = Lines::read(child.stdout.take().unwrap());
        let log = Lines::read(child.stderr.take().unwrap());
        let pgid = child.id() as i32;
        let (tx, status) = mpsc::channel();
        std::thread::spawn(move || {
            if let Ok(s) = child.wait() {
                let _ = tx.send(s);
            }
        });
        Self {
            pgid,
            status,
            ended: false,
            out,
            log,
        }
    }

    /// The agent's process id.
    pub fn agent_pid(&mut self, limit: Duration) -> u32 {
        let line = self
            .out
            .wait_for("agent ", limit)
            .expect("the host never started its agent");
        line.trim_start_matches("agent ").trim().parse().unwrap()
    }

    /// Waits for the wrapper to end; returns its status, the agent's exit code and the host's
    /// `/dev/shm` and `/tmp` listings after it.
    pub fn finish(mut self, limit: Duration) -> HostEnd {
        let status = match self.status.recv_timeout(limit) {
            Ok(s) => s,
            Err(_) => panic!(
                "the host did not finish within {limit:?}: {:?}\n{}",
                self.out.rest(Duration::from_secs(1)),
                self.log.rest(Duration::from_secs(1)).join("\n")
            ),
        };
        self.ended = true;
        let lines = self.out.rest(Duration::from_secs(5)).to_vec();
        let field = |key: &str| {
            lines
                .iter()
                .find_map(|l| l.strip_prefix(key).map(|v| v.trim().to_string()))
        };
        HostEnd {
            status,
            agent_exit: field("agent-exit ").and_then(|v| v.parse().ok()),
            shm: field("shm:").unwrap_or_else(|| "?".into()),
            tmp: field("tmp:").unwrap_or_else(|| "?".into()),
            log: self.log.rest(Duration::from_secs(1)).join("\n"),
        }
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        // SAFETY: killing the process group this test started (the wrapper, its agent and the
        // agent's robots); if it already ended, nobody has that group any more.
        unsafe { libc::kill(-self.pgid, libc::SIGKILL) };
        if !self.ended {
            let _ = self.status.recv_timeout(Duration::from_secs(10));
        }
    }
}

/// How a host ended.
#[derive(Debug)]
pub struct HostEnd {
    pub status: ExitStatus,
    pub agent_exit: Option<i32>,
    /// `/dev/shm` of the host after its agent: empty when nothing was left.
    pub shm: String,
    /// `/tmp` of the host after its agent.
    pub tmp: String,
    pub log: String,
}

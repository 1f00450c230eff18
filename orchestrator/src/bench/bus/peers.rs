//! The bench's peer processes: spawned from this executable, never left behind (killed and
//! reaped on drop), and their exits checked.

use std::path::PathBuf;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use super::{BenchError, RowRun};

/// How long peers may take to leave after the stop request.
const LEAVE: Duration = Duration::from_secs(10);

/// Where the peers' arguments go when the peer is a test binary.
pub(crate) const PEER_ARGS_ENV: &str = "BENCH_BUS_PEER_ARGS";

/// How peer processes are started.
#[derive(Debug, Clone)]
pub struct Launcher {
    exe: PathBuf,
    /// The executable is this crate's unit-test binary, whose ignored test
    /// `bench_peer_process` runs the peer (arguments in [`PEER_ARGS_ENV`]).
    harness: bool,
}

impl Launcher {
    /// Peers are `bench-peer` subcommands of the running executable.
    pub fn this_binary() -> Result<Self, BenchError> {
        Ok(Self {
            exe: std::env::current_exe().map_err(|source| BenchError::Io {
                what: "find the own executable".into(),
                source,
            })?,
            harness: false,
        })
    }

    /// Peers are the running unit-test binary (for the smoke test).
    #[cfg(test)]
    pub(crate) fn test_harness() -> Result<Self, BenchError> {
        Ok(Self {
            harness: true,
            ..Self::this_binary()?
        })
    }

    fn command(&self, args: &[String]) -> Command {
        let mut cmd = Command::new(&self.exe);
        if self.harness {
            cmd.args([
                "--exact",
                "bench::bus::tests::bench_peer_process",
                "--ignored",
                "--test-threads=1",
            ])
            .env(PEER_ARGS_ENV, args.join("\u{1f}"));
        } else {
            cmd.arg("bench-peer").args(args);
        }
        cmd
    }
}

pub(crate) struct Peers {
    launcher: Launcher,
    children: Vec<Child>,
}

impl Peers {
    pub(crate) fn new(launcher: &Launcher) -> Self {
        Self {
            launcher: launcher.clone(),
            children: Vec::new(),
        }
    }

    /// Starts a peer with `args`.
    pub(crate) fn spawn(&mut self, args: &[String]) -> Result<(), BenchError> {
        let mut cmd = self.launcher.command(args);
        crate::swarm::supervised(&mut cmd);
        let child = cmd.spawn().map_err(|source| BenchError::Io {
            what: format!("start {} bench-peer", self.launcher.exe.display()),
            source,
        })?;
        self.children.push(child);
        Ok(())
    }

    /// Fails if a peer has already ended (it would never come up).
    pub(crate) fn check_alive(&mut self) -> Result<(), BenchError> {
        for c in &mut self.children {
            if let Ok(Some(status)) = c.try_wait() {
                return Err(BenchError::Protocol(format!(
                    "peer {} ended early: {status}",
                    c.id()
                )));
            }
        }
        Ok(())
    }

    /// Waits for every peer to leave (killing the ones that do not), checks their exits and
    /// returns the samples they counted as lost or corrupt.
    pub(crate) fn finish(mut self, run: &RowRun) -> Result<u64, BenchError> {
        let deadline = Instant::now() + LEAVE;
        let mut failed = Vec::new();
        for c in &mut self.children {
            let status = loop {
                match c.try_wait() {
                    Ok(Some(s)) => break Some(s),
                    Ok(None) if Instant::now() < deadline => {
                        // Polling the exit of a peer that was told to stop.
                        std::thread::sleep(Duration::from_millis(1));
                    }
                    _ => break None,
                }
            };
            match status {
                Some(s) if s.success() => {}
                Some(s) => failed.push(format!("{}: {s}", c.id())),
                None => {
                    let _ = c.kill();
                    let _ = c.wait();
                    failed.push(format!("{}: did not leave, killed", c.id()));
                }
            }
        }
        let n = self.children.len();
        self.children.clear();
        if !failed.is_empty() {
            return Err(BenchError::Protocol(format!(
                "peers failed: {}",
                failed.join(", ")
            )));
        }
        Ok((0..n)
            .map(|i| {
                run.board
                    .slot(i)
                    .lost
                    .load(std::sync::atomic::Ordering::SeqCst)
            })
            .sum())
    }
}

impl Drop for Peers {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

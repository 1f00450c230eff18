//! Who is alive on a run's bus, and removing what the dead and the finished left behind.
//!
//! iceoryx2 sees a killed process as `Dead` within about a millisecond, but nobody is told
//! until someone sweeps: [`sweep_dead_nodes`] removes the stale resources and makes iceoryx2
//! wake the listeners of the affected services with [`crate::topics::EVENT_PEER_DIED`].

use std::path::Path;
use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::{Bus, BusConfig, BusError, io_err};

/// A node found on the bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// The node's name (processes name their node after their role and id, e.g. `robot-7`).
    pub name: String,
    /// Its process id.
    pub pid: i32,
}

/// Nodes of the run, split by state.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NodeCensus {
    /// Nodes whose process runs.
    pub alive: Vec<NodeInfo>,
    /// Nodes whose process is gone but whose resources remain.
    pub dead: Vec<NodeInfo>,
}

fn info(details: &Option<iceoryx2::node::NodeDetails>) -> NodeInfo {
    match details {
        Some(d) => NodeInfo {
            name: d.name().to_string(),
            pid: 0,
        },
        None => NodeInfo {
            name: String::from("?"),
            pid: 0,
        },
    }
}

/// Lists the nodes of the run `bus` belongs to.
pub fn census(bus: &Bus) -> Result<NodeCensus, BusError> {
    let mut census = NodeCensus::default();
    Node::<ipc::Service>::list(bus.iceoryx(), |state| {
        match &state {
            NodeState::Alive(view) => census.alive.push(info(view.details())),
            NodeState::Dead(view) => census.dead.push(info(view.details())),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| io_err("list nodes", e))?;
    Ok(census)
}

/// Removes the resources of every dead node of the run and returns who they were. Waiters of
/// the run then wake with `peer_died` set.
pub fn sweep_dead_nodes(bus: &Bus) -> Result<Vec<NodeInfo>, BusError> {
    sweep(bus.iceoryx(), bus.config())
}

fn sweep(
    iceoryx: &iceoryx2::config::Config,
    config: &BusConfig,
) -> Result<Vec<NodeInfo>, BusError> {
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(iceoryx, |state| {
        if let NodeState::Dead(view) = state {
            let who = info(view.details());
            match view.blocking_remove_stale_resources(Duration::from_millis(100)) {
                Ok(()) => dead.push(who),
                Err(e) => tracing::warn!(node = %who.name, error = ?e, "cannot clean up dead node"),
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| io_err("list nodes", e))?;
    if !dead.is_empty() {
        // Sleepers on the run's doorbells learn of it now, not at their next timeout.
        crate::bell::announce_peer_death(config)?;
    }
    Ok(dead)
}

/// Sweeps a run's dead nodes on a thread of its own. A sweep lists every node of the run and
/// takes tens of milliseconds with 100 robots; done in the lockstep tick it would stall the
/// whole swarm at every death. Requests made while a sweep runs are served by one more sweep.
#[derive(Debug)]
pub struct Sweeper {
    requests: Option<std::sync::mpsc::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
    cleaned: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl Sweeper {
    /// A sweeper for the run of `config`.
    pub fn start(config: &BusConfig) -> Result<Self, BusError> {
        let iceoryx = config.iceoryx()?;
        let config = config.clone();
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let cleaned = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let counter = std::sync::Arc::clone(&cleaned);
        let thread = std::thread::Builder::new()
            .name("dead-node-sweeper".into())
            .spawn(move || {
                while rx.recv().is_ok() {
                    // Coalesce: one sweep serves every request queued so far.
                    while rx.try_recv().is_ok() {}
                    match sweep(&iceoryx, &config) {
                        Ok(dead) if !dead.is_empty() => {
                            counter
                                .fetch_add(dead.len() as u64, std::sync::atomic::Ordering::Relaxed);
                            tracing::info!(nodes = dead.len(), "dead nodes cleaned up");
                        }
                        Ok(_) => {}
                        Err(e) => tracing::warn!(error = %e, "dead-node sweep failed"),
                    }
                }
            })
            .map_err(|e| crate::setup_err("start the dead-node sweeper", e))?;
        Ok(Self {
            requests: Some(tx),
            thread: Some(thread),
            cleaned,
        })
    }

    /// Asks for a sweep; returns at once.
    pub fn request(&self) {
        if let Some(tx) = &self.requests {
            let _ = tx.send(());
        }
    }

    /// Dead nodes cleaned up so far.
    pub fn cleaned(&self) -> u64 {
        self.cleaned.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Finishes the sweeps asked for, stops the thread and returns how many dead nodes were
    /// cleaned up in all.
    pub fn finish(mut self) -> u64 {
        self.stop();
        self.cleaned()
    }

    fn stop(&mut self) {
        self.requests.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Sweeper {
    /// Finishes the sweeps asked for, then stops the thread.
    fn drop(&mut self) {
        self.stop();
    }
}

/// What of a run is still on the system.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Leftovers {
    /// Files in `/dev/shm` with the run's prefix.
    pub shm_files: Vec<String>,
    /// The run's root directory still exists.
    pub root_exists: bool,
}

impl Leftovers {
    /// True if nothing is left.
    pub fn is_empty(&self) -> bool {
        self.shm_files.is_empty() && !self.root_exists
    }
}

const SHM_DIR: &str = "/dev/shm";

/// Looks for files of the run described by `config`.
pub fn leftovers(config: &BusConfig) -> Result<Leftovers, BusError> {
    let mut shm_files = Vec::new();
    let entries = std::fs::read_dir(SHM_DIR).map_err(|source| BusError::Cleanup {
        path: SHM_DIR.into(),
        source,
    })?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with(&config.prefix) {
            shm_files.push(name);
        }
    }
    shm_files.sort();
    Ok(Leftovers {
        shm_files,
        root_exists: config.root.exists(),
    })
}

/// Removes every file of the run: its `/dev/shm` files (iceoryx2 keeps one small global
/// management file per prefix by design) and its root directory. Call it once no process of
/// the run is left; returns what was removed.
pub fn purge(config: &BusConfig) -> Result<Leftovers, BusError> {
    config.check()?;
    let found = leftovers(config)?;
    for name in &found.shm_files {
        let path = Path::new(SHM_DIR).join(name);
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => {
                return Err(BusError::Cleanup {
                    path: path.display().to_string(),
                    source,
                });
            }
        }
    }
    if found.root_exists {
        match std::fs::remove_dir_all(&config.root) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => {
                return Err(BusError::Cleanup {
                    path: config.root.display().to_string(),
                    source,
                });
            }
        }
    }
    Ok(found)
}

/// What [`purge_stale_runs`] removed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StaleRuns {
    /// `/dev/shm` files removed.
    pub shm_files: usize,
    /// Run root directories removed.
    pub roots: usize,
}

/// The orchestrator pid a run's name starts with (`sw<pid>_…` in `/dev/shm`,
/// `swarm-bus-<pid>_…` for roots), as made by [`BusConfig::unique`].
fn run_owner(name: &str, prefix: &str) -> Option<i32> {
    let rest = name.strip_prefix(prefix)?;
    let digits: &str = &rest[..rest.find('_')?];
    digits.parse().ok()
}

fn pid_alive(pid: i32) -> bool {
    // SAFETY: signal 0 only asks whether the process exists.
    let rc = unsafe { libc::kill(pid, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

/// Removes what runs of dead orchestrators left behind: their `/dev/shm` files and their root
/// directories under `base`. An orchestrator killed with SIGKILL cannot clean up after itself;
/// the next one does. A run whose orchestrator pid is alive (or reused) is left alone.
pub fn purge_stale_runs(base: &Path) -> Result<StaleRuns, BusError> {
    let me = std::process::id() as i32;
    let stale = |pid: i32| pid != me && !pid_alive(pid);
    let mut removed = StaleRuns::default();
    let entries = std::fs::read_dir(SHM_DIR).map_err(|source| BusError::Cleanup {
        path: SHM_DIR.into(),
        source,
    })?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if run_owner(&name, "sw").is_some_and(stale) && std::fs::remove_file(entry.path()).is_ok() {
            removed.shm_files += 1;
        }
    }
    if let Ok(entries) = std::fs::read_dir(base) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if run_owner(&name, "swarm-bus-").is_some_and(stale)
                && std::fs::remove_dir_all(entry.path()).is_ok()
            {
                removed.roots += 1;
            }
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_names_give_their_owner() {
        assert_eq!(run_owner("sw1234_0_55_something", "sw"), Some(1234));
        assert_eq!(run_owner("swarm-bus-77_1_9", "swarm-bus-"), Some(77));
        assert_eq!(run_owner("sway_1", "sw"), None);
        assert_eq!(run_owner("iox2_abc", "sw"), None);
    }

    #[test]
    fn stale_runs_of_dead_owners_are_removed_and_live_ones_kept() {
        let base = std::env::temp_dir().join(format!("stale-test-{}", std::process::id()));
        std::fs::create_dir_all(&base).unwrap();
        // A pid far above pid_max cannot be alive.
        let dead = 2_000_000_000;
        let me = std::process::id();
        let dead_root = base.join(format!("swarm-bus-{dead}_0_1"));
        let live_root = base.join(format!("swarm-bus-{me}_0_1"));
        std::fs::create_dir_all(&dead_root).unwrap();
        std::fs::create_dir_all(&live_root).unwrap();
        let dead_shm = Path::new(SHM_DIR).join(format!("sw{dead}_0_1_test"));
        std::fs::write(&dead_shm, b"x").unwrap();
        let removed = purge_stale_runs(&base).unwrap();
        assert!(removed.roots >= 1 && removed.shm_files >= 1, "{removed:?}");
        assert!(!dead_root.exists() && !dead_shm.exists());
        assert!(live_root.exists());
        std::fs::remove_dir_all(&base).unwrap();
    }
}

//! Who is alive on a run's bus, and removing what the dead and the finished left behind.
//!
//! iceoryx2 sees a killed process as `Dead` within about a millisecond, but nobody is told
//! until someone sweeps: [`sweep_dead_nodes`] removes the stale resources and makes iceoryx2
//! wake the listeners of the affected services with [`crate::topics::EVENT_PEER_DIED`].
//! [`leftovers`] says what a run left (processes, `/dev/shm` files, root directories),
//! [`purge`] removes its files, and a [`RunGuard`] does both when it goes out of scope.

use std::path::{Path, PathBuf};
use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::bell;
use crate::config::{BusConfig, PREFIX_HEAD, ROOT_HEAD};
use crate::error::{BusError, io_err, setup_err};
use crate::node::Bus;
use crate::shm::SHM_DIR;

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
        bell::announce_peer_death(config)?;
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
            .map_err(|e| setup_err("start the dead-node sweeper", e))?;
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

/// The runs a look at the system covers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunScope {
    /// One run.
    Run(BusConfig),
    /// Every run that the orchestrator with process id `pid` made under `base` with
    /// [`BusConfig::unique`]: what a test knows of the orchestrator it started.
    Owner {
        /// The orchestrator's process id.
        pid: u32,
        /// The directory its runs' roots were made in (its temp directory).
        base: PathBuf,
    },
}

impl From<&BusConfig> for RunScope {
    fn from(config: &BusConfig) -> Self {
        RunScope::Run(config.clone())
    }
}

impl RunScope {
    /// Every run of the orchestrator `pid` under `base`.
    pub fn owner(pid: u32, base: &Path) -> Self {
        RunScope::Owner {
            pid,
            base: base.to_path_buf(),
        }
    }

    /// How the `/dev/shm` files of the scope begin; the processes carry it on their command
    /// line too (as `--bus-prefix`, see [`BusConfig::to_args`]).
    fn prefix(&self) -> Result<String, BusError> {
        match self {
            RunScope::Run(config) => {
                // An empty prefix would take every file of /dev/shm for the run's.
                config.check()?;
                Ok(config.prefix.clone())
            }
            RunScope::Owner { pid, .. } => Ok(format!("{PREFIX_HEAD}{pid}-")),
        }
    }

    /// The root directories of the scope that exist.
    fn roots(&self) -> Vec<PathBuf> {
        match self {
            RunScope::Run(config) => {
                let root = config.root.clone();
                if root.exists() {
                    vec![root]
                } else {
                    Vec::new()
                }
            }
            RunScope::Owner { pid, base } => {
                let head = format!("{ROOT_HEAD}{pid}-");
                let mut roots: Vec<PathBuf> = std::fs::read_dir(base)
                    .map(|d| {
                        d.flatten()
                            .filter(|e| e.file_name().to_string_lossy().starts_with(&head))
                            .map(|e| e.path())
                            .collect()
                    })
                    .unwrap_or_default();
                roots.sort();
                roots
            }
        }
    }
}

/// What of a run is still on the system.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Leftovers {
    /// Processes of the run still there: those whose command line carries its prefix (every
    /// child of a run gets it as `--bus-prefix`).
    pub processes: Vec<u32>,
    /// Files in `/dev/shm` with the run's prefix.
    pub shm_files: Vec<String>,
    /// The run's root directories that still exist.
    pub roots: Vec<PathBuf>,
}

impl Leftovers {
    /// True if nothing is left.
    pub fn is_empty(&self) -> bool {
        self.processes.is_empty() && self.shm_files.is_empty() && self.roots.is_empty()
    }
}

/// What of the runs in `scope` (one run's [`BusConfig`], or [`RunScope::owner`]) is still on
/// the system: processes, `/dev/shm` files and root directories. The one check of "did this
/// run leave anything", for the runtime's report and for every test alike.
pub fn leftovers(scope: impl Into<RunScope>) -> Result<Leftovers, BusError> {
    find(&scope.into())
}

fn find(scope: &RunScope) -> Result<Leftovers, BusError> {
    let prefix = scope.prefix()?;
    let mut shm_files = Vec::new();
    let entries = std::fs::read_dir(SHM_DIR).map_err(|source| BusError::Cleanup {
        path: SHM_DIR.into(),
        source,
    })?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with(&prefix) {
            shm_files.push(name);
        }
    }
    shm_files.sort();
    Ok(Leftovers {
        processes: processes_carrying(&prefix),
        shm_files,
        roots: scope.roots(),
    })
}

/// Processes with an argument that begins with `prefix`, this one excepted.
fn processes_carrying(prefix: &str) -> Vec<u32> {
    let me = std::process::id();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    let mut found: Vec<u32> = entries
        .flatten()
        .filter_map(|e| e.file_name().to_string_lossy().parse::<u32>().ok())
        .filter(|&pid| pid != me)
        .filter(|pid| {
            // Gone meanwhile, or a zombie (empty command line): not a leftover.
            std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|cmdline| {
                cmdline
                    .split(|&b| b == 0)
                    .any(|arg| arg.starts_with(prefix.as_bytes()))
            })
        })
        .collect();
    found.sort_unstable();
    found
}

/// Removes every file of the runs in `scope`: their `/dev/shm` files (iceoryx2 keeps one small
/// global management file per prefix by design) and their root directories. Call it once no
/// process of the run is left (or use a [`RunGuard`], which sees to that); returns what it
/// found, the processes it did not touch included.
pub fn purge(scope: impl Into<RunScope>) -> Result<Leftovers, BusError> {
    remove(&scope.into())
}

fn remove(scope: &RunScope) -> Result<Leftovers, BusError> {
    let found = find(scope)?;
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
    for root in &found.roots {
        match std::fs::remove_dir_all(root) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => {
                return Err(BusError::Cleanup {
                    path: root.display().to_string(),
                    source,
                });
            }
        }
    }
    Ok(found)
}

/// Leaves nothing of the runs in `scope` behind when dropped, also when its owner panics: kills
/// their processes that are still there, waits for them to be gone, then removes their files.
/// The guard of every test that makes a run, of an orchestrator run and of a bus benchmark row.
#[derive(Debug)]
pub struct RunGuard {
    scope: RunScope,
}

impl RunGuard {
    /// A guard over `scope`: one run's [`BusConfig`], or [`RunScope::owner`].
    pub fn new(scope: impl Into<RunScope>) -> Self {
        Self {
            scope: scope.into(),
        }
    }

    /// A new run ([`BusConfig::unique`]) and its guard.
    pub fn unique(base: &Path, robots: u32) -> Result<(BusConfig, Self), BusError> {
        let config = BusConfig::unique(base, robots)?;
        let guard = Self::new(&config);
        Ok((config, guard))
    }
}

/// How long a dropped guard waits for a killed process to be gone: SIGKILL cannot be caught,
/// so only a process stuck in the kernel takes longer.
const KILL_PATIENCE: Duration = Duration::from_secs(5);

impl Drop for RunGuard {
    fn drop(&mut self) {
        if let Ok(left) = find(&self.scope) {
            // Processes first: a live process keeps its files and may make new ones.
            for &pid in &left.processes {
                kill_and_wait(pid, KILL_PATIENCE);
            }
        }
        if let Err(e) = remove(&self.scope) {
            tracing::warn!(error = %e, "cannot remove a run's files");
        }
    }
}

/// SIGKILLs `pid` and waits (on a pidfd, so also for processes that are not our children) until
/// it has exited, at most `patience`.
fn kill_and_wait(pid: u32, patience: Duration) {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return;
    };
    // SAFETY: pidfd_open takes a pid and flags and returns a new descriptor or -1.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid, 0) };
    // SAFETY: killing a process of the guarded run (its command line names the run).
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let Ok(fd) = libc::c_int::try_from(fd) else {
        return;
    };
    if fd < 0 {
        return;
    }
    let mut poll = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ms = libc::c_int::try_from(patience.as_millis()).unwrap_or(libc::c_int::MAX);
    // SAFETY: one valid pollfd; the descriptor is ours and closed right after.
    unsafe {
        libc::poll(&mut poll, 1, ms);
        libc::close(fd);
    }
}

/// What [`purge_stale_runs`] removed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StaleRuns {
    /// `/dev/shm` files removed.
    pub shm_files: usize,
    /// Run root directories removed.
    pub roots: usize,
}

/// The orchestrator that made a run, as the run's names record it ([`BusConfig::unique`]):
/// `sw<pid>-<start>_…` in `/dev/shm`, `swarm-bus-<pid>-<start>_…` for roots.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Owner {
    pid: u32,
    /// Its start time, clock ticks since boot ([`crate::clock::process_start_time`]).
    start: u64,
}

fn run_owner(name: &str, head: &str) -> Option<Owner> {
    let rest = name.strip_prefix(head)?;
    let (pid, start) = rest[..rest.find('_')?].split_once('-')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !digits(pid) || !digits(start) {
        return None;
    }
    Some(Owner {
        pid: pid.parse().ok()?,
        start: start.parse().ok()?,
    })
}

/// True only if the orchestrator `owner` is provably gone: no process has its pid, or the
/// one that has it started at another time (the pid was reused). Never for pid 0 or 1 (not an
/// orchestrator of ours; `kill(0, …)` would even mean our own process group) nor for this
/// process; a process whose start time cannot be read counts as the owner.
fn owner_gone(owner: Owner, me: u32) -> bool {
    if owner.pid <= 1 || owner.pid == me {
        return false;
    }
    let Ok(pid) = libc::pid_t::try_from(owner.pid) else {
        // Beyond any pid the kernel hands out.
        return true;
    };
    match crate::clock::process_start_time(owner.pid) {
        Some(start) => start != owner.start,
        None => {
            // SAFETY: signal 0 only asks whether the process exists; `pid` > 1.
            let rc = unsafe { libc::kill(pid, 0) };
            rc != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH)
        }
    }
}

/// Removes what runs of dead orchestrators left behind: their `/dev/shm` files and their root
/// directories under `base`. An orchestrator killed with SIGKILL cannot clean up after itself;
/// the next one does. Only what is provably stale goes: a run whose orchestrator is gone (its
/// pid is free, or taken by a process that started at another time), never one of pid 0 or
/// 1, and only files and directories of this user (a link is never followed).
pub fn purge_stale_runs(base: &Path) -> Result<StaleRuns, BusError> {
    purge_stale_runs_in(Path::new(SHM_DIR), base, crate::run_files::effective_uid())
}

/// [`purge_stale_runs`] over the shared-memory files in `shm_dir` (a test's own directory:
/// in /dev/shm, any run starting meanwhile would race it for the same stale files), for the
/// files of user `uid`.
fn purge_stale_runs_in(shm_dir: &Path, base: &Path, uid: u32) -> Result<StaleRuns, BusError> {
    use std::os::unix::fs::MetadataExt;
    let me = std::process::id();
    let stale = |owner: Owner| owner_gone(owner, me);
    // `lstat`: a link is judged (and removed) as the link, whatever it points to.
    let mine = |entry: &std::fs::DirEntry, dir: bool| {
        entry
            .path()
            .symlink_metadata()
            .is_ok_and(|m| m.uid() == uid && m.is_dir() == dir && !m.file_type().is_symlink())
    };
    let mut removed = StaleRuns::default();
    let entries = std::fs::read_dir(shm_dir).map_err(|source| BusError::Cleanup {
        path: shm_dir.display().to_string(),
        source,
    })?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if run_owner(&name, PREFIX_HEAD).is_some_and(stale)
            && mine(&entry, false)
            && std::fs::remove_file(entry.path()).is_ok()
        {
            removed.shm_files += 1;
        }
    }
    if let Ok(entries) = std::fs::read_dir(base) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if run_owner(&name, ROOT_HEAD).is_some_and(stale)
                && mine(&entry, true)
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
        let owner = |pid, start| Some(Owner { pid, start });
        assert_eq!(run_owner("sw1234-99_0_55_something", "sw"), owner(1234, 99));
        assert_eq!(run_owner("swarm-bus-77-5_1_9", "swarm-bus-"), owner(77, 5));
        // Names without a start time (older builds) or with anything but digits name no
        // owner that could be proven gone: they are never purged.
        assert_eq!(run_owner("sw1234_0_55_something", "sw"), None);
        assert_eq!(run_owner("sw+12-3_0", "sw"), None);
        assert_eq!(run_owner("sw12-+3_0", "sw"), None);
        assert_eq!(run_owner("sw-12-3_0", "sw"), None);
        assert_eq!(run_owner("sway_1", "sw"), None);
        assert_eq!(run_owner("iox2_abc", "sw"), None);
    }

    /// A test's own shared-memory directory and base, with files and roots named as runs of
    /// the given owners make them.
    struct Planted {
        shm: tempfile::TempDir,
        base: tempfile::TempDir,
    }

    impl Planted {
        fn new() -> Self {
            Self {
                shm: tempfile::tempdir().unwrap(),
                base: tempfile::tempdir().unwrap(),
            }
        }

        /// A run of the orchestrator `pid` that started at `start`: its shm file and root.
        fn run(&self, pid: u32, start: u64) -> (PathBuf, PathBuf) {
            let shm = self.shm.path().join(format!("sw{pid}-{start}_0_1_test"));
            let root = self
                .base
                .path()
                .join(format!("swarm-bus-{pid}-{start}_0_1"));
            std::fs::write(&shm, b"x").unwrap();
            std::fs::create_dir_all(root.join("run")).unwrap();
            (shm, root)
        }

        fn purge(&self, uid: u32) -> StaleRuns {
            purge_stale_runs_in(self.shm.path(), self.base.path(), uid).unwrap()
        }
    }

    fn start_of(pid: u32) -> u64 {
        crate::clock::process_start_time(pid).unwrap()
    }

    #[test]
    fn stale_runs_of_dead_owners_are_removed_and_live_ones_kept() {
        let planted = Planted::new();
        // A pid far above pid_max cannot be alive.
        let dead = planted.run(2_000_000_000, 7);
        let me = std::process::id();
        let live = planted.run(me, start_of(me));
        let removed = planted.purge(crate::run_files::effective_uid());
        assert_eq!((removed.roots, removed.shm_files), (1, 1));
        assert!(!dead.0.exists() && !dead.1.exists());
        assert!(live.0.exists() && live.1.exists());
    }

    /// A live process whose pid a dead run names, but which started at another time, has
    /// reused the pid: the run is stale. With the right start time it is the owner.
    #[test]
    fn a_reused_pid_is_not_taken_for_the_owner() {
        let mut sleeper = std::process::Command::new("sleep")
            .arg("600")
            .spawn()
            .unwrap();
        let pid = sleeper.id();
        let planted = Planted::new();
        let owner = planted.run(pid, start_of(pid));
        let reused = planted.run(pid, start_of(pid) - 1);
        let removed = planted.purge(crate::run_files::effective_uid());
        let _ = sleeper.kill();
        let _ = sleeper.wait();
        assert_eq!((removed.roots, removed.shm_files), (1, 1));
        assert!(owner.0.exists() && owner.1.exists());
        assert!(!reused.0.exists() && !reused.1.exists());
    }

    /// pid 1 (init) and pid 0 never name a stale run, whatever start time the names give.
    #[test]
    fn runs_of_pid_0_and_1_are_never_purged() {
        let planted = Planted::new();
        let init = planted.run(1, start_of(1) + 1);
        let zero = planted.run(0, 1);
        let removed = planted.purge(crate::run_files::effective_uid());
        assert_eq!(removed, StaleRuns::default());
        assert!(init.0.exists() && init.1.exists());
        assert!(zero.0.exists() && zero.1.exists());
    }

    /// Files and roots of a dead run that belong to another user are left to that user; a
    /// link named like a stale root is removed as a link, never followed.
    #[test]
    fn only_this_users_files_are_purged_and_links_not_followed() {
        let planted = Planted::new();
        let dead = planted.run(2_000_000_000, 7);
        let me = crate::run_files::effective_uid();
        // Purging as another user: every file here is someone else's.
        assert_eq!(planted.purge(me.wrapping_add(1)), StaleRuns::default());
        assert!(dead.0.exists() && dead.1.exists());
        // A link named like a stale run's root, to a directory that must survive.
        let keep = tempfile::tempdir().unwrap();
        std::fs::write(keep.path().join("precious"), b"x").unwrap();
        let link = planted.base.path().join("swarm-bus-2000000001-7_0_1");
        std::os::unix::fs::symlink(keep.path(), &link).unwrap();
        let removed = planted.purge(me);
        assert_eq!((removed.roots, removed.shm_files), (1, 1));
        assert!(!dead.0.exists() && !dead.1.exists());
        assert!(keep.path().join("precious").exists());
    }

    /// What an orchestrator's runs left, found by its pid: the shm files and roots of all of
    /// them, and nothing of another orchestrator's.
    #[test]
    fn an_owner_scope_finds_and_purges_every_run_of_its_orchestrator() {
        // The two owners are live processes of this test: files of a dead pid would be purged
        // as stale by any run that starts meanwhile (other tests start runs in parallel).
        struct Alive(std::process::Child);
        impl Drop for Alive {
            fn drop(&mut self) {
                let _ = self.0.kill();
                let _ = self.0.wait();
            }
        }
        let spawn = || {
            Alive(
                std::process::Command::new("sleep")
                    .arg("600")
                    .spawn()
                    .unwrap(),
            )
        };
        let (owner_process, other_process) = (spawn(), spawn());
        let (owner, other) = (owner_process.0.id(), other_process.0.id());
        let base = tempfile::tempdir().unwrap();
        let _files = [owner, other].map(|pid| RunGuard::new(RunScope::owner(pid, base.path())));
        for pid in [owner, other] {
            let start = start_of(pid);
            for run in 0..2 {
                std::fs::create_dir_all(
                    base.path().join(format!("swarm-bus-{pid}-{start}_{run}_9")),
                )
                .unwrap();
                std::fs::write(
                    Path::new(SHM_DIR).join(format!("sw{pid}-{start}_{run}_9_x")),
                    b"",
                )
                .unwrap();
            }
        }
        let left = leftovers(RunScope::owner(owner, base.path())).unwrap();
        let start = start_of(owner);
        assert_eq!(
            left.shm_files,
            vec![
                format!("sw{owner}-{start}_0_9_x"),
                format!("sw{owner}-{start}_1_9_x")
            ]
        );
        assert_eq!(left.roots.len(), 2, "{left:?}");
        assert!(left.processes.is_empty());
        let removed = purge(RunScope::owner(owner, base.path())).unwrap();
        assert_eq!(removed, left);
        assert!(
            leftovers(RunScope::owner(owner, base.path()))
                .unwrap()
                .is_empty()
        );
        let kept = leftovers(RunScope::owner(other, base.path())).unwrap();
        assert_eq!((kept.shm_files.len(), kept.roots.len()), (2, 2));
    }

    /// A process that carries the run's prefix on its command line (as every child of a run
    /// does) is a leftover until the guard is dropped; then it is killed and the run's files
    /// are gone.
    #[test]
    fn a_dropped_guard_kills_the_runs_processes_and_removes_its_files() {
        use std::os::unix::process::ExitStatusExt;
        let (config, guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let mut child = crate::testing::child("liveness::tests::run_process", &config, &[]);
        config.create_root().unwrap();
        let bell = crate::bell::RunBell::open(&config).unwrap();
        std::mem::forget(bell);
        let left = leftovers(&config).unwrap();
        assert_eq!(left.processes, vec![child.id()]);
        assert_eq!(left.roots, vec![config.root.clone()]);
        assert_eq!(left.shm_files.len(), 1, "{left:?}");
        drop(guard);
        assert_eq!(child.wait().unwrap().signal(), Some(libc::SIGKILL));
        assert!(leftovers(&config).unwrap().is_empty());
    }

    #[test]
    #[ignore = "the process of a_dropped_guard_kills_the_runs_processes_and_removes_its_files"]
    fn run_process() {
        // Until the guard of the parent kills this process.
        crate::testing::ready_then_wait();
    }
}

//! The swarm's processes: spawning them, knowing which are alive, and never leaving one behind.
//!
//! Every process of a run is a child of the orchestrator. [`Swarm`] owns them; dropping it
//! kills and reaps whatever still runs, so an error or a panic in the orchestrator cannot
//! orphan a robot.

use std::ffi::OsString;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// What a child process is in the swarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    /// Robot with this id.
    Robot(u32),
    /// The Analyzer.
    Analyzer,
    /// The planner.
    Planner,
    /// The recorder (`run --record`, `--live`).
    Recorder,
    /// The orchestrator itself (only as a fault-injection target).
    Orchestrator,
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Role::Robot(id) => write!(f, "robot:{id}"),
            Role::Analyzer => f.write_str("analyzer"),
            Role::Planner => f.write_str("planner"),
            Role::Recorder => f.write_str("recorder"),
            Role::Orchestrator => f.write_str("orchestrator"),
        }
    }
}

/// Errors of process management.
#[derive(Debug, thiserror::Error)]
pub enum SwarmError {
    /// The program could not be started.
    #[error("cannot start {role} ({program}): {source}")]
    Spawn {
        /// Which process.
        role: Role,
        /// The program.
        program: String,
        /// Why.
        source: std::io::Error,
    },
    /// `SWARM_WRAP_ROBOT` does not read as `ID COMMAND…`.
    #[error("{WRAP_ROBOT}={value:?}: {reason} (expected `ID COMMAND [ARG…]`)")]
    Wrapper {
        /// The variable's value.
        value: String,
        /// What is wrong with it.
        reason: &'static str,
    },
}

/// Environment variable naming one robot to start under another program, for measurement:
/// `SWARM_WRAP_ROBOT="7 valgrind --tool=callgrind"` starts the process hosting robot 7 as
/// `valgrind --tool=callgrind <exe> robot …`. The run is otherwise the same (a slower robot
/// only makes the lockstep wait for it).
pub const WRAP_ROBOT: &str = "SWARM_WRAP_ROBOT";

/// The glibc tunable that keeps a process from registering restartable sequences.
const NO_RSEQ: &str = "glibc.pthread.rseq=0";

/// Starts a robot without restartable sequences, which it never uses (glibc registers them for
/// `sched_getcpu`): with them the kernel reads the robot's rseq area on every return to user
/// space after a switch, a cold line and page of its own at every tick (3 % of a robot's CPU
/// at 1000 robots in `perf record`). A tunable the caller set for rseq is left as it is.
fn without_rseq(cmd: &mut Command) {
    let given = std::env::var_os("GLIBC_TUNABLES").unwrap_or_default();
    if let Some(tunables) = tunables_without_rseq(&given.to_string_lossy()) {
        cmd.env("GLIBC_TUNABLES", tunables);
    }
}

/// `GLIBC_TUNABLES` with [`NO_RSEQ`] added to what was given (`:` between tunables); `None`
/// if what was given says something about rseq already.
fn tunables_without_rseq(given: &str) -> Option<String> {
    if given.contains("glibc.pthread.rseq") {
        None
    } else if given.is_empty() {
        Some(NO_RSEQ.to_owned())
    } else {
        Some(format!("{given}:{NO_RSEQ}"))
    }
}

/// The program (and its arguments) to start robots `first..first + robots` under, from
/// [`WRAP_ROBOT`]; `None` if it is unset or names another robot.
fn robot_wrapper(first: u32, robots: u32) -> Result<Option<Vec<OsString>>, SwarmError> {
    let Some(value) = std::env::var_os(WRAP_ROBOT) else {
        return Ok(None);
    };
    let text = value.to_string_lossy().into_owned();
    let bad = |reason| SwarmError::Wrapper {
        value: text.clone(),
        reason,
    };
    let mut words = text.split_ascii_whitespace();
    let id: u32 = words
        .next()
        .ok_or_else(|| bad("empty"))?
        .parse()
        .map_err(|_| bad("the robot id is not a number"))?;
    let command: Vec<OsString> = words.map(OsString::from).collect();
    if command.is_empty() {
        return Err(bad("no command after the robot id"));
    }
    Ok((first..first.saturating_add(robots.max(1)))
        .contains(&id)
        .then_some(command))
}

/// One child process.
#[derive(Debug)]
pub struct Member {
    /// What it is (a process hosting several robots: the first of them).
    pub role: Role,
    /// Its process id.
    pub pid: u32,
    /// Robots it hosts, ids `id..id + robots` of `Role::Robot(id)` (0 for the others).
    pub robots: u32,
    /// Its scheduling policy as the kernel had it once it started (`normal`, `batch`, `idle`).
    pub scheduling: &'static str,
    child: Child,
    exit: Option<ExitStatus>,
}

impl Member {
    /// How it ended, once it has.
    pub fn exit(&self) -> Option<ExitStatus> {
        self.exit
    }

    /// True if `role` runs in this process.
    pub fn covers(&self, role: Role) -> bool {
        match (self.role, role) {
            (Role::Robot(first), Role::Robot(id)) => {
                (first..first.saturating_add(self.robots)).contains(&id)
            }
            (mine, other) => mine == other,
        }
    }

    /// What the process is, as reports name it: `robot:ID`, or `robots:FIRST-LAST` for a
    /// process hosting several.
    pub fn name(&self) -> String {
        match self.role {
            Role::Robot(first) if self.robots > 1 => {
                format!("robots:{first}-{}", first + self.robots - 1)
            }
            role => role.to_string(),
        }
    }

    /// Every role that runs in this process: each robot it hosts, or its one role.
    pub fn roles(&self) -> Vec<Role> {
        match self.role {
            Role::Robot(first) => (first..first.saturating_add(self.robots))
                .map(Role::Robot)
                .collect(),
            role => vec![role],
        }
    }
}

/// The program every child runs: the orchestrator's own executable in a hidden subcommand
/// (`robot`, `analyzer`, `planner`), so one `cargo run -p orchestrator` builds all of it.
#[derive(Debug, Clone)]
pub struct Program {
    /// Executable.
    pub exe: PathBuf,
    /// Arguments every child gets after its subcommand's own (the bus configuration).
    pub common_args: Vec<String>,
    /// Robots run under `SCHED_BATCH` (see [`crate::config::RobotScheduling`]).
    pub batch_robots: bool,
    /// The Analyzer and the planner run under `SCHED_IDLE` (see
    /// [`crate::config::PlanningScheduling`]).
    pub idle_planning: bool,
}

/// The running children of one run.
#[derive(Debug, Default)]
pub struct Swarm {
    members: Vec<Member>,
}

/// Set by the SIGCHLD handler: some child changed state since the last [`Swarm::reap`].
static CHILD_EVENT: AtomicBool = AtomicBool::new(false);

extern "C" fn on_sigchld(_: libc::c_int) {
    // Async-signal-safe: one atomic store.
    CHILD_EVENT.store(true, Ordering::SeqCst);
}

impl Swarm {
    /// An empty swarm. Installs a SIGCHLD handler (once per process) so that a child's death
    /// is known without a `waitpid` per child per tick.
    pub fn new() -> Self {
        static INSTALL: std::sync::Once = std::sync::Once::new();
        INSTALL.call_once(|| {
            // SAFETY: a zeroed sigaction with a handler that only stores an atomic; no
            // SA_RESTART, so nothing the orchestrator does is restarted behind its back
            // (its waits recheck their deadlines anyway).
            unsafe {
                let mut action: libc::sigaction = std::mem::zeroed();
                action.sa_sigaction = on_sigchld as *const () as libc::sighandler_t;
                action.sa_flags = libc::SA_NOCLDSTOP;
                libc::sigemptyset(&mut action.sa_mask);
                libc::sigaction(libc::SIGCHLD, &action, std::ptr::null_mut());
            }
        });
        // Children of an earlier swarm in this process may have set it; reap looks anyway.
        CHILD_EVENT.store(true, Ordering::SeqCst);
        Self::default()
    }

    /// True if a child may have exited since the last [`Swarm::reap`] (cheap: no syscall).
    pub fn child_event(&self) -> bool {
        CHILD_EVENT.load(Ordering::SeqCst)
    }

    /// Starts `program subcommand args… common_args…` as the process for `role`.
    pub fn spawn(
        &mut self,
        role: Role,
        program: &Program,
        subcommand: &str,
        args: &[OsString],
    ) -> Result<u32, SwarmError> {
        let robots = u32::from(matches!(role, Role::Robot(_)));
        self.spawn_hosting(role, robots, program, subcommand, args)
    }

    /// Starts a robot process hosting robots `first..first + robots`: their roles share its
    /// pid, so a signal to one reaches all, and its end is each one's end.
    pub fn spawn_robots(
        &mut self,
        first: u32,
        robots: u32,
        program: &Program,
        args: &[OsString],
    ) -> Result<u32, SwarmError> {
        self.spawn_hosting(Role::Robot(first), robots, program, "robot", args)
    }

    fn spawn_hosting(
        &mut self,
        role: Role,
        robots: u32,
        program: &Program,
        subcommand: &str,
        args: &[OsString],
    ) -> Result<u32, SwarmError> {
        let wrapper = match role {
            Role::Robot(first) => robot_wrapper(first, robots)?,
            _ => None,
        };
        let mut cmd = match wrapper.as_deref() {
            Some([tool, tool_args @ ..]) => {
                let mut cmd = Command::new(tool);
                cmd.args(tool_args).arg(&program.exe);
                cmd
            }
            _ => Command::new(&program.exe),
        };
        cmd.arg(subcommand).args(args).args(&program.common_args);
        supervised(&mut cmd);
        if let Role::Robot(_) = role {
            without_rseq(&mut cmd);
        }
        match role {
            Role::Robot(_) if program.batch_robots => scheduled(&mut cmd, libc::SCHED_BATCH),
            Role::Analyzer | Role::Planner if program.idle_planning => {
                scheduled(&mut cmd, libc::SCHED_IDLE);
            }
            _ => {}
        }
        let child = cmd.spawn().map_err(|source| SwarmError::Spawn {
            role,
            program: program.exe.display().to_string(),
            source,
        })?;
        let pid = child.id();
        self.members.push(Member {
            role,
            pid,
            robots,
            scheduling: scheduling_of(pid),
            child,
            exit: None,
        });
        Ok(pid)
    }

    /// The children, in spawn order.
    pub fn members(&self) -> &[Member] {
        &self.members
    }

    /// The process id of `role`'s current process.
    pub fn pid(&self, role: Role) -> Option<u32> {
        self.members
            .iter()
            .rev()
            .find(|m| m.covers(role))
            .map(|m| m.pid)
    }

    /// Collects children that have exited since the last call (non-blocking `waitpid`): every
    /// role that ran in them, each robot of a hosting process.
    pub fn reap(&mut self) -> Vec<(Role, u32, ExitStatus)> {
        // Cleared before looking: an exit after this point sets it again.
        CHILD_EVENT.store(false, Ordering::SeqCst);
        // One look at all children first: a `waitpid` per child is a thousand system calls
        // with 1000 robots, at every look (several per tick).
        if !any_child_ended() {
            return Vec::new();
        }
        let mut ended = Vec::new();
        for m in self.members.iter_mut().filter(|m| m.exit.is_none()) {
            if let Ok(Some(status)) = m.child.try_wait() {
                m.exit = Some(status);
                ended.extend(m.roles().into_iter().map(|role| (role, m.pid, status)));
            }
        }
        ended
    }

    /// Children not yet reaped.
    pub fn running(&self) -> usize {
        self.members.iter().filter(|m| m.exit.is_none()).count()
    }

    /// Sends `signal` to `role`'s process if it still runs.
    pub fn signal(&self, role: Role, signal: i32) -> bool {
        match self
            .members
            .iter()
            .rev()
            .find(|m| m.covers(role) && m.exit.is_none())
        {
            // SAFETY: kill(2) on the pid of an unreaped child: the pid cannot have been reused.
            Some(m) => unsafe { libc::kill(m.pid as libc::pid_t, signal) == 0 },
            None => false,
        }
    }

    /// Waits until every child has exited or `grace` has passed, then kills and reaps the
    /// rest. Returns the roles that had to be killed.
    pub fn shut_down(&mut self, grace: Duration) -> Vec<Role> {
        let deadline = Instant::now() + grace;
        let exits = ExitWatch::new(
            self.members
                .iter()
                .filter(|m| m.exit.is_none())
                .map(|m| m.pid),
        );
        loop {
            self.reap();
            let left = deadline.saturating_duration_since(Instant::now());
            if self.running() == 0 || left.is_zero() {
                break;
            }
            let running: Vec<u32> = self
                .members
                .iter()
                .filter(|m| m.exit.is_none())
                .map(|m| m.pid)
                .collect();
            exits.wait(left, &running);
        }
        self.kill_all()
    }

    /// Kills and reaps every child still running; returns their roles.
    pub fn kill_all(&mut self) -> Vec<Role> {
        let mut killed = Vec::new();
        for m in self.members.iter_mut().filter(|m| m.exit.is_none()) {
            let _ = m.child.kill();
            if let Ok(status) = m.child.wait() {
                m.exit = Some(status);
            }
            killed.extend(m.roles());
        }
        killed
    }
}

impl Drop for Swarm {
    fn drop(&mut self) {
        let killed = self.kill_all();
        if !killed.is_empty() {
            tracing::warn!(
                count = killed.len(),
                "killed children still running at shutdown"
            );
        }
    }
}

/// Sleeps until one of a set of processes exits, through one pidfd per process (no polling).
struct ExitWatch {
    fds: Vec<(u32, libc::pollfd)>,
}

impl ExitWatch {
    fn new(pids: impl Iterator<Item = u32>) -> Self {
        let fds = pids
            .filter_map(|pid| {
                // SAFETY: pidfd_open takes a pid and flags and returns a new descriptor or -1.
                let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid as libc::pid_t, 0) };
                let poll = libc::pollfd {
                    fd: fd as libc::c_int,
                    events: libc::POLLIN,
                    revents: 0,
                };
                (fd >= 0).then_some((pid, poll))
            })
            .collect();
        Self { fds }
    }

    /// Returns when one of the `running` processes has exited (its pidfd is readable) or
    /// after `timeout`. Processes already reaped are left out: their pidfds stay readable.
    fn wait(&self, timeout: Duration, running: &[u32]) {
        let mut fds: Vec<libc::pollfd> = self
            .fds
            .iter()
            .filter(|(pid, _)| running.contains(pid))
            .map(|(_, p)| *p)
            .collect();
        if fds.is_empty() {
            return;
        }
        let ms = timeout.as_millis().clamp(1, i32::MAX as u128) as libc::c_int;
        // SAFETY: `fds` is a valid array of pollfd of the given length.
        unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, ms) };
    }
}

impl Drop for ExitWatch {
    fn drop(&mut self) {
        for (_, p) in &self.fds {
            // SAFETY: closing descriptors this struct opened and owns.
            unsafe { libc::close(p.fd) };
        }
    }
}

/// How an exit status reads in reports: `exit 0`, `signal 9`.
pub fn describe_exit(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit {code}"),
        (None, Some(sig)) => format!("signal {sig}"),
        _ => "unknown".into(),
    }
}

/// Processes whose parent is this process, found in `/proc` (independent of what [`Swarm`]
/// believes). Zombies count: they are unreaped children.
pub fn children_of_self() -> usize {
    let me = std::process::id().to_string();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .bytes()
                .all(|b| b.is_ascii_digit())
        })
        .filter_map(|e| std::fs::read_to_string(e.path().join("stat")).ok())
        .filter(|stat| {
            // Field 4 is the parent pid; the command name (field 2) may contain spaces, so
            // count fields after its closing parenthesis.
            stat.rsplit_once(')')
                .and_then(|(_, rest)| rest.split_whitespace().nth(1).map(|ppid| ppid == me))
                .unwrap_or(false)
        })
        .count()
}

/// True if some child of this process has ended and is not reaped yet (or if that cannot be
/// told): `waitid` with `WNOWAIT` leaves the child to be reaped by its own `Child`.
fn any_child_ended() -> bool {
    // SAFETY: a zeroed siginfo_t is valid; waitid writes it and reaps nothing (WNOWAIT).
    unsafe {
        let mut info: libc::siginfo_t = std::mem::zeroed();
        let rc = libc::waitid(
            libc::P_ALL,
            0,
            &mut info,
            libc::WEXITED | libc::WNOHANG | libc::WNOWAIT,
        );
        // ECHILD (no children at all) means nothing ended; other errors: look at each.
        if rc != 0 {
            return std::io::Error::last_os_error().raw_os_error() != Some(libc::ECHILD);
        }
        info.si_pid() != 0
    }
}

/// Starts `cmd`'s process under `policy` (`SCHED_BATCH` or `SCHED_IDLE`). Batch robots: one
/// frame wakes every robot at once; a woken robot of the default policy preempts the
/// orchestrator that is still waking the others, so the wake-up of 1000 robots took most of a
/// tick. Batch tasks never preempt on wake-up; they still share the CPUs fairly. Idle tasks
/// run only when nothing else wants the CPU.
fn scheduled(cmd: &mut Command, policy: libc::c_int) {
    // SAFETY: the closure runs in the forked child before exec and calls only
    // sched_setscheduler, a system call (async-signal-safe).
    unsafe {
        cmd.pre_exec(move || {
            let param = libc::sched_param { sched_priority: 0 };
            // Unchanged policy on failure: the run is correct either way, only slower.
            libc::sched_setscheduler(0, policy, &param);
            Ok(())
        });
    }
}

/// The scheduling policy of process `pid` as the kernel has it. `spawn` returns after the
/// child's `exec`, so what `scheduled` set is in force.
fn scheduling_of(pid: u32) -> &'static str {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return "unknown";
    };
    // SAFETY: sched_getscheduler only reads the policy of a process by id.
    match unsafe { libc::sched_getscheduler(pid) } {
        libc::SCHED_OTHER => "normal",
        libc::SCHED_BATCH => "batch",
        libc::SCHED_IDLE => "idle",
        _ => "unknown",
    }
}

/// Prepares `cmd` to start a child of this process: no stdin or stdout, stderr shared, no
/// inherited descriptors, and SIGTERM when this process dies.
pub(crate) fn supervised(cmd: &mut Command) {
    cmd.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    let parent = std::process::id();
    // SAFETY: the closure runs in the forked child before exec and calls only
    // async-signal-safe functions (close_range, prctl, getppid, _exit).
    unsafe {
        cmd.pre_exec(move || {
            // iceoryx2 opens its files without close-on-exec; a child must not inherit them
            // (it would keep the parent's ports alive). CLOEXEC rather than close, so std's
            // own exec-error pipe keeps working.
            libc::close_range(
                3,
                libc::c_uint::MAX,
                libc::CLOSE_RANGE_CLOEXEC as libc::c_int,
            );
            // If the parent dies, its children are told to leave (they exit cleanly on
            // SIGTERM); a parent that died before this line is caught by the check.
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            if libc::getppid() as u32 != parent {
                libc::_exit(70);
            }
            Ok(())
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn true_program() -> Program {
        Program {
            exe: PathBuf::from("/bin/sh"),
            common_args: vec![],
            batch_robots: true,
            idle_planning: false,
        }
    }

    #[test]
    fn children_are_reaped_and_none_is_left() {
        let mut swarm = Swarm::new();
        let program = true_program();
        let pid = swarm
            .spawn(Role::Robot(0), &program, "-c", &["exit 3".into()])
            .unwrap();
        assert!(pid > 0);
        swarm
            .spawn(Role::Robot(1), &program, "-c", &["sleep 30".into()])
            .unwrap();
        let killed = swarm.shut_down(Duration::from_millis(200));
        assert_eq!(killed, vec![Role::Robot(1)]);
        assert_eq!(swarm.running(), 0);
        assert_eq!(swarm.members()[0].exit().and_then(|s| s.code()), Some(3));
    }

    #[test]
    fn robots_start_without_rseq_unless_the_caller_said_otherwise() {
        assert_eq!(
            tunables_without_rseq("").as_deref(),
            Some("glibc.pthread.rseq=0")
        );
        assert_eq!(
            tunables_without_rseq("glibc.malloc.hugetlb=1").as_deref(),
            Some("glibc.malloc.hugetlb=1:glibc.pthread.rseq=0")
        );
        assert_eq!(tunables_without_rseq("glibc.pthread.rseq=1"), None);
        assert_eq!(
            tunables_without_rseq("glibc.malloc.hugetlb=1:glibc.pthread.rseq=1"),
            None
        );
    }

    #[test]
    fn a_hosting_process_is_each_of_its_robots() {
        let mut swarm = Swarm::new();
        let pid = swarm
            .spawn_hosting(
                Role::Robot(4),
                3,
                &true_program(),
                "-c",
                &["sleep 30".into()],
            )
            .unwrap();
        assert_eq!(swarm.pid(Role::Robot(6)), Some(pid));
        assert_eq!(swarm.pid(Role::Robot(7)), None);
        assert_eq!(swarm.pid(Role::Robot(3)), None);
        // A signal to one of its robots is a signal to the process.
        assert!(swarm.signal(Role::Robot(5), libc::SIGKILL));
        // Blocks until it has ended, leaving it to be reaped (WNOWAIT).
        // SAFETY: waitid on our own child with a zeroed siginfo_t to fill.
        unsafe {
            let mut info: libc::siginfo_t = std::mem::zeroed();
            libc::waitid(
                libc::P_PID,
                pid as libc::id_t,
                &mut info,
                libc::WEXITED | libc::WNOWAIT,
            );
        }
        let ended: Vec<(Role, u32)> = swarm.reap().iter().map(|(r, p, _)| (*r, *p)).collect();
        assert_eq!(
            ended,
            vec![
                (Role::Robot(4), pid),
                (Role::Robot(5), pid),
                (Role::Robot(6), pid)
            ]
        );
        assert_eq!(swarm.running(), 0);
    }

    #[test]
    fn dropping_the_swarm_kills_its_children() {
        let pid;
        {
            let mut swarm = Swarm::new();
            pid = swarm
                .spawn(Role::Planner, &true_program(), "-c", &["sleep 30".into()])
                .unwrap();
            assert!(swarm.signal(Role::Planner, 0));
            assert!(children_of_self() >= 1);
        }
        // SAFETY: probing a pid with signal 0 has no effect on any process.
        let alive = unsafe { libc::kill(pid as libc::pid_t, 0) } == 0;
        assert!(!alive, "the child survived the swarm");
    }
}

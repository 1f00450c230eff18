//! The one place a run's iceoryx2 configuration is made.
//!
//! Every run (and every test) gets its own file prefix and root directory, so runs never see
//! each other's services, and cleaning up after a run means removing exactly its files.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use iceoryx2::config::Config;
use iceoryx2::prelude::*;

use crate::error::{BusError, setup_err};
use crate::messages::{MAX_ROBOT_PROCESSES, MAX_ROBOTS};
use crate::validate::Limits;

/// How every run's iceoryx2 prefix begins (`sw<pid>-<start>_<n>_`): the orchestrator's pid
/// and start time come next, so what a dead orchestrator left can be told from a live one's,
/// also when its pid has been reused (see [`crate::liveness::purge_stale_runs`]).
pub(crate) const PREFIX_HEAD: &str = "sw";
/// How every run's root directory name begins (`swarm-bus-<pid>-<start>_<n>`).
pub(crate) const ROOT_HEAD: &str = "swarm-bus-";

// A topic's limit, defined with the topics (which must not depend on the run's config).
pub use crate::topics::SPARE_PORTS;

/// How a process finds its run's bus. The orchestrator creates it and passes it to every child
/// on the command line (see [`BusConfig::to_args`]).
#[derive(Debug, Clone, PartialEq, Eq, clap::Args)]
pub struct BusConfig {
    /// iceoryx2 file prefix of the run (unique per run).
    #[arg(long = "bus-prefix")]
    pub prefix: String,
    /// Root directory of the run's iceoryx2 node and service files.
    #[arg(long = "bus-root")]
    pub root: PathBuf,
    /// Robots the run's services are sized for.
    #[arg(long = "bus-robots")]
    pub robots: u32,
    /// Robots per robot process, when several robots share a process (absent: one process
    /// per robot): consecutive ids, `0..K` in the first process, `K..2K` in the next, …
    #[arg(long = "bus-robots-per-process")]
    pub per_process: Option<u32>,
}

impl BusConfig {
    /// A fresh, unique configuration for one run of `robots` robots, rooted under `base`
    /// (usually the system temp directory). Its names record this process's pid and start
    /// time. The root directory is not created here: [`BusConfig::create_root`] makes it.
    pub fn unique(base: &Path, robots: u32) -> Result<Self, BusError> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let start = crate::clock::process_start_time(pid).ok_or_else(|| {
            BusError::Config(format!(
                "cannot read this process's start time from /proc/{pid}/stat"
            ))
        })?;
        // A pid and its start time name one process for the whole uptime, and the counter
        // one run of it: nothing more is needed to be unique, and the names stay short (a
        // listener's socket path, root + prefix + a 39-digit id, must fit in 108 bytes).
        let id = format!("{pid}-{start}_{n}");
        let config = Self {
            prefix: format!("{PREFIX_HEAD}{id}_"),
            root: base.join(format!("{ROOT_HEAD}{id}")),
            robots,
            per_process: None,
        };
        // The process count is checked once it is known (`hosting`, and every use).
        config.check_names()?;
        Ok(config)
    }

    /// The same run with its robots hosted `per_process` to a robot process.
    pub fn hosting(mut self, per_process: u32) -> Result<Self, BusError> {
        self.per_process = (per_process != 1).then_some(per_process);
        self.check()?;
        Ok(self)
    }

    /// Robots per robot process.
    pub fn robots_per_process(&self) -> u32 {
        self.per_process.unwrap_or(1)
    }

    /// Robot processes of the run.
    pub fn robot_processes(&self) -> u32 {
        self.robots.div_ceil(self.robots_per_process().max(1))
    }

    /// The command-line arguments that reproduce this configuration in a child process.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = vec![
            "--bus-prefix".into(),
            self.prefix.clone(),
            "--bus-root".into(),
            self.root.display().to_string(),
            "--bus-robots".into(),
            self.robots.to_string(),
        ];
        if let Some(k) = self.per_process {
            args.extend(["--bus-robots-per-process".into(), k.to_string()]);
        }
        args
    }

    /// Bounds that received samples are validated against.
    pub fn limits(&self) -> Limits {
        Limits {
            robots: self.robots,
        }
    }

    /// Makes the run's root directory, fresh and private (mode 0700): nobody else can plant or
    /// redirect the files the run keeps in it. A directory already there is refused. The
    /// orchestrator calls it before anything of the run exists.
    pub fn create_root(&self) -> Result<(), BusError> {
        self.check()?;
        crate::run_files::create_dir(&self.root).map_err(|source| self.root_error(source))
    }

    /// Makes the root directory if it is not there (mode 0700), and checks that it is a
    /// directory of this user that nobody else may enter; every process does this when it
    /// joins the run ([`crate::Bus::join`]).
    pub fn check_root(&self) -> Result<(), BusError> {
        self.check()?;
        crate::run_files::ensure_dir(&self.root).map_err(|source| self.root_error(source))
    }

    fn root_error(&self, source: crate::run_files::RunFileError) -> BusError {
        BusError::RunFile {
            path: self.root.display().to_string(),
            source,
        }
    }

    /// Checks the configuration without touching the system.
    pub fn check(&self) -> Result<(), BusError> {
        self.check_names()?;
        let k = self.robots_per_process();
        if k == 0 || k > self.robots {
            return Err(BusError::Config(format!(
                "{k} robots per process: must be 1 to the run's {} robots",
                self.robots
            )));
        }
        let processes = self.robot_processes();
        if processes as usize > MAX_ROBOT_PROCESSES {
            return Err(BusError::Config(format!(
                "the bus holds at most {MAX_ROBOT_PROCESSES} robot processes, {processes} \
                 requested ({} robots, {k} per process)",
                self.robots
            )));
        }
        Ok(())
    }

    /// The robot count, the prefix and the root.
    fn check_names(&self) -> Result<(), BusError> {
        if self.robots == 0 || self.robots as usize > MAX_ROBOTS {
            return Err(BusError::Config(format!(
                "the bus is sized for 1 to {MAX_ROBOTS} robots, {} requested",
                self.robots
            )));
        }
        if self.prefix.is_empty()
            || !self
                .prefix
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
        {
            return Err(BusError::Config(format!(
                "prefix `{}` must be non-empty ASCII letters, digits, `_` or `-`",
                self.prefix
            )));
        }
        if !self.root.is_absolute() {
            return Err(BusError::Config(format!(
                "root `{}` must be an absolute path",
                self.root.display()
            )));
        }
        Ok(())
    }

    /// The iceoryx2 configuration of this run: its prefix, its root, and default limits large
    /// enough for the swarm (iceoryx2's own defaults fit two robots).
    pub fn iceoryx(&self) -> Result<Config, BusError> {
        self.check()?;
        let mut config = Config::default();
        config.global.prefix = FileName::new(self.prefix.as_bytes())
            .map_err(|e| setup_err(format!("use prefix `{}`", self.prefix), e))?;
        let root = self.root.display().to_string();
        let root_path = iceoryx2::prelude::Path::new(root.as_bytes())
            .map_err(|e| setup_err(format!("use root `{root}`"), e))?;
        config.global.set_root_path(&root_path);
        // The orchestrator sweeps dead nodes (it supervises every process). Left on, every
        // starting process would list every node of the run (quadratic start-up), and a node
        // still being created can look dead to a neighbour that starts at the same moment.
        config.global.node.cleanup_dead_nodes_on_creation = false;
        config.global.node.cleanup_dead_nodes_on_destruction = false;
        config.global.service.cleanup_dead_nodes_on_open = false;
        // A robot process has one port per topic, whatever the robots it hosts.
        let ports = self.robot_processes() as usize + SPARE_PORTS;
        let pubsub = &mut config.defaults.publish_subscribe;
        pubsub.max_nodes = ports;
        pubsub.max_publishers = ports;
        pubsub.max_subscribers = ports;
        // Every publisher of a service may leave with a sample still queued (at the stop, or
        // killed); the subscriber keeps such connections until drained, so it needs room for
        // as many as a service has publishers (iceoryx2's default 128 overflowed with 1000
        // robots on one report service). No more: every `receive` walks the whole buffer, and
        // each slot holds a connection of a few KiB in every subscriber of every process
        // (sized to the robot count, it was most of a robot's heap and time per tick).
        pubsub.subscriber_expired_connection_buffer =
            crate::topics::max_publishers_per_service(self.robot_processes() as usize);
        // A blocked publisher stalls the whole swarm; a full queue drops its oldest sample
        // instead, and the receiver counts the gap.
        pubsub.enable_safe_overflow = true;
        let event = &mut config.defaults.event;
        event.max_nodes = ports;
        event.max_listeners = ports;
        event.max_notifiers = ports;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unique_configs_differ_and_round_trip_through_args() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            bus: BusConfig,
        }
        let a = BusConfig::unique(&std::env::temp_dir(), 100).unwrap();
        let b = BusConfig::unique(&std::env::temp_dir(), 100).unwrap();
        assert_ne!(a.prefix, b.prefix);
        assert_ne!(a.root, b.root);
        let start = crate::clock::process_start_time(std::process::id()).unwrap();
        let owner = format!("{}-{start}_", std::process::id());
        assert!(
            a.prefix.starts_with(&format!("{PREFIX_HEAD}{owner}")),
            "{}",
            a.prefix
        );
        let root = a.root.file_name().unwrap().to_string_lossy().into_owned();
        assert!(root.starts_with(&format!("{ROOT_HEAD}{owner}")), "{root}");
        let mut args = vec!["x".to_string()];
        args.extend(a.to_args());
        let parsed = Cli::try_parse_from(args).unwrap();
        assert_eq!(parsed.bus, a);
    }

    #[test]
    fn the_root_is_made_fresh_and_private() {
        use std::os::unix::fs::PermissionsExt;
        let base = tempfile::tempdir().unwrap();
        let c = BusConfig::unique(base.path(), 2).unwrap();
        c.create_root().unwrap();
        let mode = std::fs::metadata(&c.root).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o700);
        c.check_root().unwrap();
        let again = c.create_root().unwrap_err().to_string();
        assert!(again.contains("exists already"), "{again}");
        // A root planted as a link to somewhere else is refused by every joiner.
        let other = BusConfig::unique(base.path(), 2).unwrap();
        std::os::unix::fs::symlink(&c.root, &other.root).unwrap();
        let e = other.check_root().unwrap_err().to_string();
        assert!(e.contains("symbolic link"), "{e}");
        assert!(other.create_root().is_err());
    }

    #[test]
    fn sizes_outside_the_bus_are_refused() {
        let mut c = BusConfig::unique(&std::env::temp_dir(), 10).unwrap();
        c.robots = MAX_ROBOTS as u32 + 1;
        assert!(c.iceoryx().is_err());
        c.robots = 0;
        assert!(c.check().is_err());
        c.robots = MAX_ROBOTS as u32;
        // More processes than the bus holds, or than robots, or none.
        assert!(c.check().is_err());
        let hosted = c.clone().hosting(8).unwrap();
        assert_eq!(hosted.robot_processes(), 2048);
        assert!(c.clone().hosting(7).is_err());
        c.robots = 10;
        c.per_process = Some(11);
        assert!(c.check().is_err());
        c.per_process = Some(0);
        assert!(c.check().is_err());
    }

    #[test]
    fn hosted_robots_round_trip_and_size_the_readers_by_process() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            bus: BusConfig,
        }
        let c = BusConfig::unique(&std::env::temp_dir(), 10_000)
            .unwrap()
            .hosting(100)
            .unwrap();
        assert_eq!(c.robot_processes(), 100);
        let mut args = vec!["x".to_string()];
        args.extend(c.to_args());
        assert_eq!(Cli::try_parse_from(args).unwrap().bus, c);
        let ice = c.iceoryx().unwrap();
        assert_eq!(
            ice.defaults.publish_subscribe.max_subscribers,
            100 + SPARE_PORTS
        );
        assert_eq!(
            ice.defaults.publish_subscribe.max_publishers,
            100 + SPARE_PORTS
        );
        assert_eq!(ice.defaults.event.max_notifiers, 100 + SPARE_PORTS);
        // One per process is the default, and says so on no command line.
        let one = BusConfig::unique(&std::env::temp_dir(), 10)
            .unwrap()
            .hosting(1)
            .unwrap();
        assert_eq!((one.per_process, one.robot_processes()), (None, 10));
    }

    #[test]
    fn limits_follow_the_swarm_size() {
        let c = BusConfig::unique(&std::env::temp_dir(), 1000).unwrap();
        let ice = c.iceoryx().unwrap();
        assert!(ice.defaults.publish_subscribe.max_publishers >= 1000);
        // Room for every publisher of the largest service (a report shard), not one per robot.
        let expired = ice
            .defaults
            .publish_subscribe
            .subscriber_expired_connection_buffer;
        assert!((crate::topics::REPORT_SHARD + SPARE_PORTS..100).contains(&expired));
        assert!(ice.defaults.event.max_listeners >= 1000);
        assert!(ice.defaults.publish_subscribe.enable_safe_overflow);
    }
}

//! The one place a run's iceoryx2 configuration is made.
//!
//! Every run (and every test) gets its own file prefix and root directory, so runs never see
//! each other's services, and cleaning up after a run means removing exactly its files.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use iceoryx2::config::Config;
use iceoryx2::prelude::*;

use crate::messages::{Limits, MAX_ROBOTS};
use crate::port::{Publisher, SlicePublisher, SliceSubscriber, Subscriber};
use crate::topics::{self, MessageTopic, ServiceHandles, SliceTopic};
use crate::{BusError, setup_err};

/// Ports beyond one per robot that any service may need: orchestrator, analyzer, planner,
/// restarted instances of them, and tools attached for inspection.
pub const SPARE_PORTS: usize = 8;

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
}

impl BusConfig {
    /// A fresh, unique configuration for one run of `robots` robots, rooted under `base`
    /// (usually the system temp directory). The root directory is not created here; iceoryx2
    /// creates it on first use.
    pub fn unique(base: &Path, robots: u32) -> Result<Self, BusError> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = crate::clock::monotonic_ns() % 1_000_000_000_000;
        let id = format!("{}_{n}_{nanos}", std::process::id());
        let config = Self {
            prefix: format!("sw{id}_"),
            root: base.join(format!("swarm-bus-{id}")),
            robots,
        };
        config.check()?;
        Ok(config)
    }

    /// The command-line arguments that reproduce this configuration in a child process.
    pub fn to_args(&self) -> Vec<String> {
        vec![
            "--bus-prefix".into(),
            self.prefix.clone(),
            "--bus-root".into(),
            self.root.display().to_string(),
            "--bus-robots".into(),
            self.robots.to_string(),
        ]
    }

    /// Bounds that received samples are validated against.
    pub fn limits(&self) -> Limits {
        Limits {
            robots: self.robots,
        }
    }

    /// Checks the configuration without touching the system.
    pub fn check(&self) -> Result<(), BusError> {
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
        let ports = self.robots as usize + SPARE_PORTS;
        let pubsub = &mut config.defaults.publish_subscribe;
        pubsub.max_nodes = ports;
        pubsub.max_publishers = ports;
        pubsub.max_subscribers = ports;
        // Every robot's report publisher may leave with a sample still queued (at the stop,
        // or killed); the subscriber keeps such connections until drained. The default 128
        // overflowed with 1000 robots.
        pubsub.subscriber_expired_connection_buffer = ports;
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

/// One process's membership in a run's bus: its iceoryx2 node and the run's configuration.
#[derive(Debug)]
pub struct Bus {
    node: Node<ipc::Service>,
    config: BusConfig,
    iceoryx: Config,
}

impl Bus {
    /// Joins the bus of the run described by `config` as a node called `name`.
    pub fn join(config: &BusConfig, name: &str) -> Result<Self, BusError> {
        let iceoryx = config.iceoryx()?;
        let node_name =
            NodeName::new(name).map_err(|e| setup_err(format!("name node `{name}`"), e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&iceoryx)
            // SIGTERM and SIGINT surface as a wake-up reason so the process can leave cleanly
            // and remove its files; without this it would die and leave them stale.
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(|e| setup_err(format!("create node `{name}`"), e))?;
        Ok(Self {
            node,
            config: config.clone(),
            iceoryx,
        })
    }

    /// The run's configuration.
    pub fn config(&self) -> &BusConfig {
        &self.config
    }

    /// The iceoryx2 configuration in use.
    pub fn iceoryx(&self) -> &Config {
        &self.iceoryx
    }

    /// The iceoryx2 node of this process.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// Bounds for validating received samples.
    pub fn limits(&self) -> Limits {
        self.config.limits()
    }

    /// Creates (or opens) every service of the run with limits sized to the swarm. The
    /// orchestrator calls this before any robot starts, because whoever creates a service fixes
    /// its limits; it keeps the returned handles alive for the whole run.
    pub fn create_services(&self) -> Result<ServiceHandles, BusError> {
        topics::create_all(self)
    }

    /// A publisher on a fixed-size topic; `sender` is stamped on every message.
    pub fn publisher<T: MessageTopic>(&self, sender: u32) -> Result<Publisher<T>, BusError> {
        Publisher::new(self, sender)
    }

    /// A subscriber on a fixed-size topic.
    pub fn subscriber<T: MessageTopic>(&self) -> Result<Subscriber<T>, BusError> {
        Subscriber::new(self)
    }

    /// A publisher on a slice topic; `sender` is stamped on every message.
    pub fn slice_publisher<T: SliceTopic>(
        &self,
        sender: u32,
    ) -> Result<SlicePublisher<T>, BusError> {
        SlicePublisher::new(self, sender)
    }

    /// A subscriber on a slice topic.
    pub fn slice_subscriber<T: SliceTopic>(&self) -> Result<SliceSubscriber<T>, BusError> {
        SliceSubscriber::new(self)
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
        let mut args = vec!["x".to_string()];
        args.extend(a.to_args());
        let parsed = Cli::try_parse_from(args).unwrap();
        assert_eq!(parsed.bus, a);
    }

    #[test]
    fn sizes_outside_the_bus_are_refused() {
        let mut c = BusConfig::unique(&std::env::temp_dir(), 10).unwrap();
        c.robots = MAX_ROBOTS as u32 + 1;
        assert!(c.iceoryx().is_err());
        c.robots = 0;
        assert!(c.check().is_err());
    }

    #[test]
    fn limits_follow_the_swarm_size() {
        let c = BusConfig::unique(&std::env::temp_dir(), 1000).unwrap();
        let ice = c.iceoryx().unwrap();
        assert!(ice.defaults.publish_subscribe.max_publishers >= 1000);
        assert!(
            ice.defaults
                .publish_subscribe
                .subscriber_expired_connection_buffer
                >= 1000
        );
        assert!(ice.defaults.event.max_listeners >= 1000);
        assert!(ice.defaults.publish_subscribe.enable_safe_overflow);
    }
}

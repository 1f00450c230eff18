//! A process's membership in a run's bus: its iceoryx2 node, and the ports and services it
//! opens through it.

use iceoryx2::config::Config;
use iceoryx2::prelude::*;

use crate::config::BusConfig;
use crate::error::{BusError, setup_err};
use crate::port::{Publisher, SlicePublisher, SliceSubscriber, Subscriber};
use crate::services::{self, ServiceHandles};
use crate::topics::{MessageTopic, SliceTopic};
use crate::validate::Limits;

/// One process's membership in a run's bus: its iceoryx2 node and the run's configuration.
#[derive(Debug)]
pub struct Bus {
    node: Node<ipc::Service>,
    config: BusConfig,
    iceoryx: Config,
}

impl Bus {
    /// Joins the bus of the run described by `config` as a node called `name`. The run's root
    /// directory is made if it is not there, and must be a private directory of this user
    /// ([`BusConfig::check_root`]).
    pub fn join(config: &BusConfig, name: &str) -> Result<Self, BusError> {
        let iceoryx = config.iceoryx()?;
        config.check_root()?;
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
        services::create_all(&self.node, &self.config)
    }

    /// A publisher on a fixed-size topic; `sender` is stamped on every message.
    pub fn publisher<T: MessageTopic>(&self, sender: u32) -> Result<Publisher<T>, BusError> {
        Publisher::new(&self.node, &self.config, sender, 1)
    }

    /// A publisher on a fixed-size topic that speaks for senders `first..first + senders`
    /// ([`Publisher::send_as`]), each with its own sequence: the one report port of a robot
    /// process hosting several robots.
    pub fn publisher_for<T: MessageTopic>(
        &self,
        first: u32,
        senders: u32,
    ) -> Result<Publisher<T>, BusError> {
        Publisher::new(&self.node, &self.config, first, senders)
    }

    /// A subscriber on a fixed-size topic.
    pub fn subscriber<T: MessageTopic>(&self) -> Result<Subscriber<T>, BusError> {
        Subscriber::new(&self.node, &self.config)
    }

    /// A publisher on a slice topic; `sender` is stamped on every message.
    pub fn slice_publisher<T: SliceTopic>(
        &self,
        sender: u32,
    ) -> Result<SlicePublisher<T>, BusError> {
        SlicePublisher::new(&self.node, &self.config, sender)
    }

    /// A subscriber on a slice topic.
    pub fn slice_subscriber<T: SliceTopic>(&self) -> Result<SliceSubscriber<T>, BusError> {
        SliceSubscriber::new(&self.node, &self.config)
    }
}

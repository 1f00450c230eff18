//! Opening a topic's iceoryx2 services: its publish/subscribe service and the event service of
//! the same name (kept so that iceoryx2 can tell listeners that a peer died). Whoever opens a
//! service first fixes its limits, so every opener asks for the limits of [`crate::topics`].

use std::any::Any;
use std::fmt::Debug;

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event as event_factory, publish_subscribe};

use crate::config::{BusConfig, SPARE_PORTS};
use crate::error::{BusError, setup_err};
use crate::topics::{
    AnalyzerStatusTopic, AssignmentTopic, BidsTopic, EVENT_PEER_DIED, FrameTopic, MapTopic,
    MessageTopic, PresenceTopic, ProblemTopic, RecorderTopic, ReportTopic, SliceTopic, SwarmSize,
    TopicLimits, TruthTopic,
};

/// Keeps a run's services alive while the creating process runs (iceoryx2 removes a service
/// when its last handle is gone).
pub struct ServiceHandles {
    handles: Vec<Box<dyn Any>>,
}

impl Debug for ServiceHandles {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServiceHandles")
            .field("services", &self.handles.len())
            .finish()
    }
}

/// Creates (or opens) every service of the run.
pub(crate) fn create_all(
    node: &Node<ipc::Service>,
    config: &BusConfig,
) -> Result<ServiceHandles, BusError> {
    let mut handles = ServiceHandles {
        handles: Vec::new(),
    };
    handles.message::<MapTopic>(node, config)?;
    handles.slice::<FrameTopic>(node, config)?;
    handles.message::<ReportTopic>(node, config)?;
    handles.slice::<ProblemTopic>(node, config)?;
    handles.slice::<AssignmentTopic>(node, config)?;
    handles.message::<AnalyzerStatusTopic>(node, config)?;
    handles.message::<PresenceTopic>(node, config)?;
    handles.slice::<TruthTopic>(node, config)?;
    handles.message::<RecorderTopic>(node, config)?;
    handles.slice::<BidsTopic>(node, config)?;
    Ok(handles)
}

impl ServiceHandles {
    /// Creates topic `T`: its publish/subscribe service and its event service.
    fn message<T: MessageTopic>(
        &mut self,
        node: &Node<ipc::Service>,
        config: &BusConfig,
    ) -> Result<(), BusError> {
        for shard in 0..T::shards(size(config)) {
            self.handles
                .push(Box::new(open_message::<T>(node, config, shard)?));
        }
        let limits = T::limits(size(config));
        self.handles
            .push(Box::new(open_event(node, config, T::NAME, limits)?));
        Ok(())
    }

    /// Creates slice topic `T`: its publish/subscribe service and its event service.
    fn slice<T: SliceTopic>(
        &mut self,
        node: &Node<ipc::Service>,
        config: &BusConfig,
    ) -> Result<(), BusError> {
        self.handles.push(Box::new(open_slice::<T>(node, config)?));
        let limits = T::limits(size(config));
        self.handles
            .push(Box::new(open_event(node, config, T::NAME, limits)?));
        Ok(())
    }
}

pub(crate) fn robots(config: &BusConfig) -> usize {
    config.robots as usize
}

/// The run's robots and robot processes, which size its topics.
pub(crate) fn size(config: &BusConfig) -> SwarmSize {
    SwarmSize {
        robots: config.robots as usize,
        processes: config.robot_processes() as usize,
        per_process: config.robots_per_process() as usize,
    }
}

/// `swarm/<prefix>/<topic>`: the prefix already isolates runs; repeating it in the name makes
/// a listing of services readable.
fn service_name(config: &BusConfig, topic: &str) -> Result<ServiceName, BusError> {
    let name = format!("swarm/{}/{topic}", config.prefix.trim_end_matches('_'));
    ServiceName::new(&name).map_err(|e| setup_err(format!("name service `{name}`"), e))
}

pub(crate) type MessageService<T> =
    publish_subscribe::PortFactory<ipc::Service, <T as MessageTopic>::Msg, ()>;
pub(crate) type SliceService<T> = publish_subscribe::PortFactory<
    ipc::Service,
    [<T as SliceTopic>::Entry],
    <T as SliceTopic>::Header,
>;

/// Shard `shard` of topic `T`: shard 0 has the topic's name, shard `k` the name and `-k`.
pub(crate) fn open_message<T: MessageTopic>(
    node: &Node<ipc::Service>,
    config: &BusConfig,
    shard: usize,
) -> Result<MessageService<T>, BusError> {
    let name = if shard == 0 {
        service_name(config, T::NAME)?
    } else {
        service_name(config, &format!("{}-{shard}", T::NAME))?
    };
    let limits = T::limits(size(config));
    node.service_builder(&name)
        .publish_subscribe::<T::Msg>()
        .max_publishers(T::shard_publishers(size(config)))
        .max_subscribers(limits.subscribers)
        .max_nodes(config.robot_processes() as usize + SPARE_PORTS)
        .subscriber_max_buffer_size(limits.buffer)
        .history_size(limits.history)
        .subscriber_max_borrowed_samples(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| setup_err(format!("open service `{name}`"), e))
}

pub(crate) fn open_slice<T: SliceTopic>(
    node: &Node<ipc::Service>,
    config: &BusConfig,
) -> Result<SliceService<T>, BusError> {
    let name = service_name(config, T::NAME)?;
    let limits = T::limits(size(config));
    node.service_builder(&name)
        .publish_subscribe::<[T::Entry]>()
        .user_header::<T::Header>()
        .max_publishers(limits.publishers)
        .max_subscribers(limits.subscribers)
        .max_nodes(config.robot_processes() as usize + SPARE_PORTS)
        .subscriber_max_buffer_size(limits.buffer)
        .history_size(limits.history)
        .subscriber_max_borrowed_samples(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| setup_err(format!("open service `{name}`"), e))
}

pub(crate) fn open_event(
    node: &Node<ipc::Service>,
    config: &BusConfig,
    topic: &str,
    limits: TopicLimits,
) -> Result<event_factory::PortFactory<ipc::Service>, BusError> {
    let name = service_name(config, topic)?;
    node.service_builder(&name)
        .event()
        .max_notifiers(limits.publishers)
        .max_listeners(limits.subscribers)
        .max_nodes(config.robot_processes() as usize + SPARE_PORTS)
        .notifier_dead_event(EventId::new(EVENT_PEER_DIED))
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .open_or_create()
        .map_err(|e| setup_err(format!("open event service `{name}`"), e))
}

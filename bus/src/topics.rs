//! The run's topics: their names, payload types and limits.
//!
//! A topic is a publish/subscribe service plus an event service of the same name that wakes
//! its subscribers. Fan-in topics (robot reports) have a publisher per robot and few
//! subscribers; fan-out topics (frames, the map) have one publisher and a subscriber per robot.

use std::any::Any;
use std::fmt::Debug;

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event as event_factory, publish_subscribe};

use crate::config::SPARE_PORTS;
use crate::messages::*;
use crate::validate::{Rejection, Validate};
use crate::{Bus, BusError, setup_err};

/// Event id a notifier sends when it has published a sample.
pub const EVENT_SAMPLE: usize = 0;
/// Event id iceoryx2 emits to listeners when it cleaned up a dead process on the service.
pub const EVENT_PEER_DIED: usize = 1;

/// A message with a [`Meta`] stamp.
pub trait Message: Copy + Debug + ZeroCopySend + Validate + 'static {
    /// The stamp.
    fn meta(&self) -> &Meta;
    /// The stamp, for the sending port to fill in.
    fn meta_mut(&mut self) -> &mut Meta;
}

macro_rules! message {
    ($($t:ty),*) => {$(
        impl Message for $t {
            fn meta(&self) -> &Meta { &self.meta }
            fn meta_mut(&mut self) -> &mut Meta { &mut self.meta }
        }
    )*};
}
message!(
    WorldMap,
    FrameHeader,
    RobotReport,
    ProblemHeader,
    AssignmentHeader,
    AnalyzerStatus,
    Presence
);

/// Queue and port limits of one topic, for a swarm of a given size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicLimits {
    /// Publishers (and notifiers).
    pub publishers: usize,
    /// Subscribers (and listeners).
    pub subscribers: usize,
    /// Samples queued per publisher–subscriber connection.
    pub buffer: usize,
    /// Samples a late subscriber receives on connecting.
    pub history: usize,
}

/// A topic whose every sample is one fixed-size message.
pub trait MessageTopic: 'static {
    /// Service name inside the run's namespace.
    const NAME: &'static str;
    /// The message.
    type Msg: Message;
    /// Limits for a run of `robots` robots.
    fn limits(robots: usize) -> TopicLimits;
}

/// A topic whose samples are a header plus a slice of entries (sized per run).
pub trait SliceTopic: 'static {
    /// Service name inside the run's namespace.
    const NAME: &'static str;
    /// The header, carried as iceoryx2 user header.
    type Header: Message + Default;
    /// One entry of the slice.
    type Entry: Copy + Debug + Default + ZeroCopySend + Validate + 'static;
    /// Limits for a run of `robots` robots.
    fn limits(robots: usize) -> TopicLimits;
    /// The longest slice for a run of `robots` robots.
    fn max_entries(robots: usize) -> usize;
    /// Checks that the header agrees with the slice length, before any entry is read.
    fn check_len(header: &Self::Header, len: usize, limits: &Limits) -> Result<(), Rejection>;
}

/// The static world description: arena, walls, robot kinds. One publisher (the orchestrator),
/// everyone subscribes; history 1 so that late and restarted processes get it.
#[derive(Debug)]
pub struct MapTopic;
impl MessageTopic for MapTopic {
    const NAME: &'static str = "map";
    type Msg = WorldMap;
    fn limits(robots: usize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: robots + SPARE_PORTS,
            buffer: 1,
            history: 1,
        }
    }
}

/// The lockstep frame: one sensing slice per robot, indexed by robot id. One publisher, a
/// subscriber per robot. Buffer 1: a robot acts on the newest frame only, and a frame it never
/// saw is counted as dropped.
#[derive(Debug)]
pub struct FrameTopic;
impl SliceTopic for FrameTopic {
    const NAME: &'static str = "frame";
    type Header = FrameHeader;
    type Entry = RobotSense;
    fn limits(robots: usize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: robots + SPARE_PORTS,
            buffer: 1,
            history: 0,
        }
    }
    fn max_entries(robots: usize) -> usize {
        robots
    }
    fn check_len(header: &FrameHeader, len: usize, _limits: &Limits) -> Result<(), Rejection> {
        if header.robots as usize == len {
            Ok(())
        } else {
            Err(Rejection::OutOfRange {
                field: "frame.robots",
            })
        }
    }
}

/// Robot reports: a publisher per robot, read by the orchestrator (and the analyzer). Buffer 4
/// covers hello, one tick and bye in flight per robot.
#[derive(Debug)]
pub struct ReportTopic;
impl MessageTopic for ReportTopic {
    const NAME: &'static str = "report";
    type Msg = RobotReport;
    fn limits(robots: usize) -> TopicLimits {
        TopicLimits {
            publishers: robots + SPARE_PORTS,
            subscribers: SPARE_PORTS,
            buffer: 4,
            history: 0,
        }
    }
}

/// Candidate pairs a problem may carry per robot: robots × this many goals at most. Ineligible
/// pairs are left out, so a problem is usually far smaller.
pub const MAX_CANDIDATES_PER_ROBOT: usize = 64;

/// Planning problems: Analyzer → planner, once per epoch. History 1, so a restarted planner
/// gets the latest problem at once.
#[derive(Debug)]
pub struct ProblemTopic;
impl SliceTopic for ProblemTopic {
    const NAME: &'static str = "problem";
    type Header = ProblemHeader;
    type Entry = Candidate;
    fn limits(_robots: usize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: 4,
            buffer: 2,
            history: 1,
        }
    }
    fn max_entries(robots: usize) -> usize {
        robots * MAX_CANDIDATES_PER_ROBOT.min(MAX_GOALS)
    }
    fn check_len(header: &ProblemHeader, len: usize, _limits: &Limits) -> Result<(), Rejection> {
        if len <= header.n_robots as usize * header.n_goals as usize {
            Ok(())
        } else {
            Err(Rejection::OutOfRange {
                field: "problem.candidates",
            })
        }
    }
}

/// Assignments: planner → robots (each reads its own entry), the Analyzer and the
/// orchestrator. History 1, so a restarted robot or Analyzer gets the current one.
#[derive(Debug)]
pub struct AssignmentTopic;
impl SliceTopic for AssignmentTopic {
    const NAME: &'static str = "assignment";
    type Header = AssignmentHeader;
    type Entry = RobotOrder;
    fn limits(robots: usize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: robots + SPARE_PORTS,
            buffer: 2,
            history: 1,
        }
    }
    fn max_entries(robots: usize) -> usize {
        robots
    }
    fn check_len(_header: &AssignmentHeader, len: usize, limits: &Limits) -> Result<(), Rejection> {
        if len == limits.robots as usize {
            Ok(())
        } else {
            Err(Rejection::OutOfRange {
                field: "assignment.robots",
            })
        }
    }
}

/// The Analyzer's answer to every frame: the orchestrator's lockstep waits for it.
#[derive(Debug)]
pub struct AnalyzerStatusTopic;
impl MessageTopic for AnalyzerStatusTopic {
    const NAME: &'static str = "analyzer-status";
    type Msg = AnalyzerStatus;
    fn limits(_robots: usize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: 4,
            buffer: 4,
            history: 0,
        }
    }
}

/// Hello and bye of the Analyzer and the planner (robots use their reports).
#[derive(Debug)]
pub struct PresenceTopic;
impl MessageTopic for PresenceTopic {
    const NAME: &'static str = "presence";
    type Msg = Presence;
    fn limits(_robots: usize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: 4,
            buffer: 4,
            history: 0,
        }
    }
}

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

pub(crate) fn create_all(bus: &Bus) -> Result<ServiceHandles, BusError> {
    let mut handles = ServiceHandles {
        handles: Vec::new(),
    };
    handles.message::<MapTopic>(bus)?;
    handles.slice::<FrameTopic>(bus)?;
    handles.message::<ReportTopic>(bus)?;
    handles.slice::<ProblemTopic>(bus)?;
    handles.slice::<AssignmentTopic>(bus)?;
    handles.message::<AnalyzerStatusTopic>(bus)?;
    handles.message::<PresenceTopic>(bus)?;
    Ok(handles)
}

impl ServiceHandles {
    /// Creates topic `T`: its publish/subscribe service and its event service.
    fn message<T: MessageTopic>(&mut self, bus: &Bus) -> Result<(), BusError> {
        self.handles.push(Box::new(open_message::<T>(bus)?));
        self.handles
            .push(Box::new(open_event(bus, T::NAME, T::limits(robots(bus)))?));
        Ok(())
    }

    /// Creates slice topic `T`: its publish/subscribe service and its event service.
    fn slice<T: SliceTopic>(&mut self, bus: &Bus) -> Result<(), BusError> {
        self.handles.push(Box::new(open_slice::<T>(bus)?));
        self.handles
            .push(Box::new(open_event(bus, T::NAME, T::limits(robots(bus)))?));
        Ok(())
    }
}

fn robots(bus: &Bus) -> usize {
    bus.config().robots as usize
}

/// `swarm/<prefix>/<topic>`: the prefix already isolates runs; repeating it in the name makes
/// a listing of services readable.
pub(crate) fn service_name(bus: &Bus, topic: &str) -> Result<ServiceName, BusError> {
    let name = format!(
        "swarm/{}/{topic}",
        bus.config().prefix.trim_end_matches('_')
    );
    ServiceName::new(&name).map_err(|e| setup_err(format!("name service `{name}`"), e))
}

pub(crate) type MessageService<T> =
    publish_subscribe::PortFactory<ipc::Service, <T as MessageTopic>::Msg, ()>;
pub(crate) type SliceService<T> = publish_subscribe::PortFactory<
    ipc::Service,
    [<T as SliceTopic>::Entry],
    <T as SliceTopic>::Header,
>;

pub(crate) fn open_message<T: MessageTopic>(bus: &Bus) -> Result<MessageService<T>, BusError> {
    let name = service_name(bus, T::NAME)?;
    let limits = T::limits(robots(bus));
    bus.node()
        .service_builder(&name)
        .publish_subscribe::<T::Msg>()
        .max_publishers(limits.publishers)
        .max_subscribers(limits.subscribers)
        .max_nodes(robots(bus) + SPARE_PORTS)
        .subscriber_max_buffer_size(limits.buffer)
        .history_size(limits.history)
        .subscriber_max_borrowed_samples(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| setup_err(format!("open service `{name}`"), e))
}

pub(crate) fn open_slice<T: SliceTopic>(bus: &Bus) -> Result<SliceService<T>, BusError> {
    let name = service_name(bus, T::NAME)?;
    let limits = T::limits(robots(bus));
    bus.node()
        .service_builder(&name)
        .publish_subscribe::<[T::Entry]>()
        .user_header::<T::Header>()
        .max_publishers(limits.publishers)
        .max_subscribers(limits.subscribers)
        .max_nodes(robots(bus) + SPARE_PORTS)
        .subscriber_max_buffer_size(limits.buffer)
        .history_size(limits.history)
        .subscriber_max_borrowed_samples(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| setup_err(format!("open service `{name}`"), e))
}

pub(crate) fn open_event(
    bus: &Bus,
    topic: &str,
    limits: TopicLimits,
) -> Result<event_factory::PortFactory<ipc::Service>, BusError> {
    let name = service_name(bus, topic)?;
    bus.node()
        .service_builder(&name)
        .event()
        .max_notifiers(limits.publishers)
        .max_listeners(limits.subscribers)
        .max_nodes(robots(bus) + SPARE_PORTS)
        .notifier_dead_event(EventId::new(EVENT_PEER_DIED))
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .open_or_create()
        .map_err(|e| setup_err(format!("open event service `{name}`"), e))
}

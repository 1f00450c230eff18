//! The run's topics: their names, payload types and limits.
//!
//! A topic is a publish/subscribe service, an event service of the same name (where iceoryx2
//! reports dead peers) and a doorbell that wakes its subscribers ([`crate::bell`]). Fan-in topics (robot reports) have a publisher per robot and few
//! subscribers; fan-out topics (frames, the map) have one publisher and a subscriber per robot.

use std::fmt::Debug;

use iceoryx2::prelude::ZeroCopySend;

use crate::config::SPARE_PORTS;
use crate::messages::*;
use crate::validate::{Limits, Rejection, Validate};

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

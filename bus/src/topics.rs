//! The run's topics: their names, payload types and limits.
//!
//! A topic is a publish/subscribe service, an event service of the same name (where iceoryx2
//! reports dead peers) and a doorbell that wakes its subscribers ([`crate::bell`]). Fan-in topics (robot reports) have a publisher per robot and few
//! subscribers; fan-out topics (frames, the map) have one publisher and a subscriber per robot.

use std::fmt::Debug;

use iceoryx2::prelude::ZeroCopySend;

use crate::messages::*;
use crate::observe::{FireTruth, MAX_TRUTH_FIRES, RecorderStatus, TruthHeader};
use crate::validate::{Limits, Rejection, Validate};

/// Ports beyond one per robot that any service may need: orchestrator, analyzer, planner,
/// restarted instances of them, and tools attached for inspection.
pub const SPARE_PORTS: usize = 8;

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
    Presence,
    TruthHeader,
    RecorderStatus,
    BidsHeader
);

/// How large a run's swarm is: its robots, and the robot processes hosting them
/// (`--robots-per-process`). A robot process has one port per topic whatever the robots it
/// hosts: one frame, map and assignment subscriber serves all of them, and one report
/// publisher carries each robot's own stream (its id as sender, its own sequence numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SwarmSize {
    /// Robots of the run.
    pub robots: usize,
    /// Robot processes (at most `robots`).
    pub processes: usize,
    /// Robots per process: robot `i` runs in process `i / per_process`.
    pub per_process: usize,
}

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
    /// Limits of the topic for a run of `size`: its publishers are the notifiers of its one
    /// event service; each data service (shard) holds [`MessageTopic::shard_publishers`].
    fn limits(size: SwarmSize) -> TopicLimits;
    /// Publishers of one of the topic's data services (shards).
    fn shard_publishers(size: SwarmSize) -> usize {
        Self::limits(size).publishers
    }
    /// Services the topic is spread over (its shards) in a run of `size`. A sender
    /// publishes on one ([`MessageTopic::shard_of`]); a subscriber reads them all and sleeps
    /// on the topic's one doorbell.
    fn shards(_size: SwarmSize) -> usize {
        1
    }
    /// The shard that `sender` publishes on.
    fn shard_of(_sender: u32, _size: SwarmSize) -> usize {
        0
    }
}

/// Robot processes whose reports share one service. iceoryx2 0.10 walks a subscriber's connections
/// from the first on every `receive`, so draining one sample from each of `n` publishers of a
/// service costs `n²/2` looks; with 1000 robots on one service that was most of the
/// orchestrator's and the Analyzer's CPU time per tick. In shards of this many it is
/// `n · 16`.
pub const REPORT_SHARD: usize = 32;

/// Publishers that any one service of a run of `processes` robot processes may have: what a
/// subscriber's buffer of connections to publishers that left with samples still queued must
/// hold.
pub fn max_publishers_per_service(processes: usize) -> usize {
    processes.min(REPORT_SHARD) + SPARE_PORTS
}

/// A topic whose samples are a header plus a slice of entries (sized per run).
pub trait SliceTopic: 'static {
    /// Service name inside the run's namespace.
    const NAME: &'static str;
    /// The header, carried as iceoryx2 user header.
    type Header: Message + Default;
    /// One entry of the slice.
    type Entry: Copy + Debug + Default + ZeroCopySend + Validate + 'static;
    /// Limits for a run of `size`.
    fn limits(size: SwarmSize) -> TopicLimits;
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
    fn limits(size: SwarmSize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: size.processes + SPARE_PORTS,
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
    fn limits(size: SwarmSize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: size.processes + SPARE_PORTS,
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

/// Robot reports: a publisher per robot process, read by the orchestrator (and the analyzer),
/// in shards of [`REPORT_SHARD`] processes (robot `i` of a run with `K` per process on shard
/// `i / K / REPORT_SHARD`; other senders on the last). Buffer 4 per hosted robot covers hello,
/// one tick and bye in flight for each.
#[derive(Debug)]
pub struct ReportTopic;
impl MessageTopic for ReportTopic {
    const NAME: &'static str = "report";
    type Msg = RobotReport;
    fn limits(size: SwarmSize) -> TopicLimits {
        TopicLimits {
            publishers: size.processes + SPARE_PORTS,
            subscribers: SPARE_PORTS,
            // Hello, a tick and bye in flight for every robot of the process.
            buffer: 4 * size.per_process.max(1),
            history: 0,
        }
    }
    fn shard_publishers(size: SwarmSize) -> usize {
        max_publishers_per_service(size.processes)
    }
    fn shards(size: SwarmSize) -> usize {
        size.processes.div_ceil(REPORT_SHARD).max(1)
    }
    fn shard_of(sender: u32, size: SwarmSize) -> usize {
        let process = sender as usize / size.per_process.max(1);
        (process / REPORT_SHARD).min(Self::shards(size) - 1)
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
    fn limits(_size: SwarmSize) -> TopicLimits {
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

/// How long a robot or the Analyzer waits for the assignment a frame puts in force
/// ([`crate::FrameHeader::epoch`]). The orchestrator already holds it, so it is on its way (a
/// publisher fills its subscribers' queues one after the other); only a lost sample waits
/// this long.
pub const IN_FORCE_WAIT: std::time::Duration = std::time::Duration::from_millis(100);
impl SliceTopic for AssignmentTopic {
    const NAME: &'static str = "assignment";
    type Header = AssignmentHeader;
    type Entry = RobotOrder;
    fn limits(size: SwarmSize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: size.processes + SPARE_PORTS,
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
    fn limits(_size: SwarmSize) -> TopicLimits {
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
    fn limits(_size: SwarmSize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: 4,
            buffer: 4,
            history: 0,
        }
    }
}

/// The world's truth at the start of every tick, for observers: orchestrator → recorder, only
/// when the run is recorded or watched. Buffer 4: the recorder takes it with the frame of the
/// same tick, or with the next one.
#[derive(Debug)]
pub struct TruthTopic;
impl SliceTopic for TruthTopic {
    const NAME: &'static str = "truth";
    type Header = TruthHeader;
    type Entry = FireTruth;
    fn limits(_size: SwarmSize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: 4,
            buffer: 4,
            history: 0,
        }
    }
    fn max_entries(_robots: usize) -> usize {
        MAX_TRUTH_FIRES
    }
    fn check_len(header: &TruthHeader, len: usize, _limits: &Limits) -> Result<(), Rejection> {
        if len <= MAX_TRUTH_FIRES && len <= header.burning as usize {
            Ok(())
        } else {
            Err(Rejection::OutOfRange {
                field: "truth.fires",
            })
        }
    }
}

/// CBBA bids: every robot publishes its state after each consensus round and reads its
/// neighbours' (all-to-all; a robot skips the senders out of its communication range without
/// reading them). Buffer 3: the round a robot consumes, a fast neighbour's next one, and one
/// spare.
#[derive(Debug)]
pub struct BidsTopic;
impl SliceTopic for BidsTopic {
    const NAME: &'static str = "bids";
    type Header = BidsHeader;
    type Entry = BidStamp;
    fn limits(size: SwarmSize) -> TopicLimits {
        TopicLimits {
            // Every robot of a CBBA run reads its neighbours' bids (one robot per process).
            publishers: size.robots + SPARE_PORTS,
            subscribers: size.robots + SPARE_PORTS,
            buffer: 3,
            history: 0,
        }
    }
    fn max_entries(robots: usize) -> usize {
        robots
    }
    fn check_len(_header: &BidsHeader, len: usize, limits: &Limits) -> Result<(), Rejection> {
        if len == limits.robots as usize {
            Ok(())
        } else {
            Err(Rejection::OutOfRange {
                field: "bids.stamps",
            })
        }
    }
}

/// The recorder's answer to every frame, and its final account: recorder → orchestrator.
#[derive(Debug)]
pub struct RecorderTopic;
impl MessageTopic for RecorderTopic {
    const NAME: &'static str = "recorder";
    type Msg = RecorderStatus;
    fn limits(_size: SwarmSize) -> TopicLimits {
        TopicLimits {
            publishers: SPARE_PORTS,
            subscribers: 4,
            buffer: 4,
            history: 0,
        }
    }
}

//! A sample taken off the bus: copied out of shared memory at once, encoded later.

use bus::{
    AnalyzerStatus, AssignmentHeader, Candidate, FireTruth, FrameFlags, FrameHeader, Meta,
    Presence, ProblemHeader, ReportKind, RobotOrder, RobotReport, RobotSense, TruthHeader,
    WorldMap,
};

use crate::channels::Channel;

/// One sample of one topic, as received (validated by the recorder's port).
#[derive(Debug, Clone)]
pub enum Sample {
    /// `map`.
    Map(Box<WorldMap>),
    /// `frame`: header and every robot's entry.
    Frame(FrameHeader, Vec<RobotSense>),
    /// `report`.
    Report(Box<RobotReport>),
    /// `problem`: header and the candidate pairs.
    Problem(Box<ProblemHeader>, Vec<Candidate>),
    /// `assignment`: header and one order per robot.
    Assignment(Box<AssignmentHeader>, Vec<RobotOrder>),
    /// `analyzer-status`.
    Status(Box<AnalyzerStatus>),
    /// `presence`.
    Presence(Presence),
    /// `truth`: header and the burning fires.
    Truth(TruthHeader, Vec<FireTruth>),
}

impl Sample {
    /// The channel the sample is recorded on.
    pub fn channel(&self) -> Channel {
        match self {
            Sample::Map(_) => Channel::Map,
            Sample::Frame(..) => Channel::Frame,
            Sample::Report(_) => Channel::Report,
            Sample::Problem(..) => Channel::Problem,
            Sample::Assignment(..) => Channel::Assignment,
            Sample::Status(_) => Channel::AnalyzerStatus,
            Sample::Presence(_) => Channel::Presence,
            Sample::Truth(..) => Channel::Truth,
        }
    }

    /// The sender's stamp.
    pub fn meta(&self) -> &Meta {
        match self {
            Sample::Map(m) => &m.meta,
            Sample::Frame(h, _) => &h.meta,
            Sample::Report(r) => &r.meta,
            Sample::Problem(h, _) => &h.meta,
            Sample::Assignment(h, _) => &h.meta,
            Sample::Status(s) => &s.meta,
            Sample::Presence(p) => &p.meta,
            Sample::Truth(h, _) => &h.meta,
        }
    }

    /// The tick the sample belongs to: a frame's, a tick report's, the tick a status answers,
    /// a problem was built from or its assignment solves. `None` for what belongs to no tick
    /// (the map, presence, hellos and byes, the stop frame): it is logged at the recorder's
    /// clock, the newest frame so far.
    pub fn tick(&self) -> Option<u64> {
        match self {
            Sample::Frame(h, _) if !h.flags.contains(FrameFlags::STOP) => Some(h.tick),
            Sample::Report(r) if r.kind == ReportKind::TICK => Some(r.tick),
            Sample::Problem(h, _) => Some(h.tick),
            Sample::Assignment(h, _) => Some(h.tick),
            Sample::Status(s) => Some(s.tick),
            Sample::Truth(h, _) => Some(h.tick),
            _ => None,
        }
    }

    /// True for the frame that ends the run.
    pub fn is_stop(&self) -> bool {
        matches!(self, Sample::Frame(h, _) if h.flags.contains(FrameFlags::STOP))
    }
}

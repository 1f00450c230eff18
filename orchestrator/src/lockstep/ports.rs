//! The orchestrator's ports on the bus: what it receives (and the wait sets over it), what it
//! publishes, and the publisher of malformed samples that `--corrupt` asks for.

use bus::topics::{
    AnalyzerStatusTopic, AssignmentTopic, BidsTopic, FrameTopic, MapTopic, PresenceTopic,
    ProblemTopic, RecorderTopic, ReportTopic, TruthTopic,
};
use bus::{
    Bus, BusError, ReportKind, RobotReport, SENDER_ORCHESTRATOR, Subscriber, WaitSet, Waiter,
};

use crate::faults::{Corruption, FaultPlan};

/// What the orchestrator receives, and the wait sets the [`Waiters`] sleep in.
#[derive(Debug)]
pub(crate) struct Inbox {
    pub reports: Subscriber<ReportTopic>,
    pub status: Subscriber<AnalyzerStatusTopic>,
    pub assignments: bus::SliceSubscriber<AssignmentTopic>,
    pub presence: Subscriber<PresenceTopic>,
    /// The recorder's answers (silent unless the run is recorded or watched).
    pub recorder: Subscriber<RecorderTopic>,
    /// CBBA runs: every robot's bids, read after each tick's reports (never waited on: each
    /// robot sends its bids before its report).
    pub bids: Option<bus::SliceSubscriber<BidsTopic>>,
    any_set: WaitSet,
    reports_set: WaitSet,
    presence_set: WaitSet,
}

/// Sleeping until something arrives.
#[derive(Debug)]
pub(crate) struct Waiters<'i> {
    /// On every topic of the [`Inbox`].
    pub any: Waiter<'i, 'i>,
    /// On robot reports only (woken once when `n` are in).
    pub reports: Waiter<'i, 'i>,
    /// On `presence` only (a restarted process's hello).
    pub presence: Waiter<'i, 'i>,
}

impl Inbox {
    /// The wait sets over the inbox's subscribers.
    pub(crate) fn waiters(&self) -> Result<Waiters<'_>, BusError> {
        Ok(Waiters {
            any: self.any_set.attach(&[
                &self.reports,
                &self.status,
                &self.assignments,
                &self.presence,
                &self.recorder,
            ])?,
            reports: self.reports_set.attach(&[&self.reports])?,
            presence: self.presence_set.attach(&[&self.presence])?,
        })
    }

    /// Rejected and dropped samples over the inbox's subscribers.
    pub(crate) fn rejected_dropped(&self) -> (u64, u64) {
        let mut ports = vec![
            self.reports.stats(),
            self.status.stats(),
            self.assignments.stats(),
            self.presence.stats(),
        ];
        ports.extend(self.bids.as_ref().map(|b| b.stats()));
        (
            ports.iter().map(|s| s.rejected()).sum(),
            ports.iter().map(|s| s.dropped()).sum(),
        )
    }
}

/// What the orchestrator publishes.
#[derive(Debug)]
pub(crate) struct Outbox {
    pub map: bus::Publisher<MapTopic>,
    pub frames: bus::SlicePublisher<FrameTopic>,
    /// Only when the fault plan corrupts samples.
    pub corrupter: Option<Corrupter>,
    /// Only when a recorder observes the run.
    pub observers: Option<ObserverPorts>,
}

/// What only a recorded or watched run publishes: the world's truth per tick, and the
/// orchestrator's bye on `presence` once everything of the run has been said.
#[derive(Debug)]
pub(crate) struct ObserverPorts {
    pub truth: bus::SlicePublisher<TruthTopic>,
    pub presence: bus::Publisher<PresenceTopic>,
}

/// Opens the orchestrator's ports (in the order the run has always opened them: the map and
/// frame publishers, the subscribers, then the corrupter's publishers; the observers' last); with
/// `cbba`, the bids subscriber too.
pub(crate) fn open(
    bus: &Bus,
    faults: &FaultPlan,
    observed: bool,
    cbba: bool,
) -> Result<(Outbox, Inbox), BusError> {
    let map = bus.publisher::<MapTopic>(SENDER_ORCHESTRATOR)?;
    let frames = bus.slice_publisher::<FrameTopic>(SENDER_ORCHESTRATOR)?;
    let inbox = Inbox {
        reports: bus.subscriber::<ReportTopic>()?,
        status: bus.subscriber::<AnalyzerStatusTopic>()?,
        assignments: bus.slice_subscriber::<AssignmentTopic>()?,
        presence: bus.subscriber::<PresenceTopic>()?,
        recorder: bus.subscriber::<RecorderTopic>()?,
        bids: if cbba {
            Some(bus.slice_subscriber::<BidsTopic>()?)
        } else {
            None
        },
        any_set: WaitSet::new()?,
        reports_set: WaitSet::new()?,
        presence_set: WaitSet::new()?,
    };
    let corrupter = if faults.corruptions.is_empty() {
        None
    } else {
        Some(Corrupter {
            problems: bus.slice_publisher::<ProblemTopic>(SENDER_ORCHESTRATOR)?,
            assignments: bus.slice_publisher::<AssignmentTopic>(SENDER_ORCHESTRATOR)?,
            reports: bus.publisher::<ReportTopic>(0)?,
        })
    };
    let observers = if observed {
        Some(ObserverPorts {
            truth: bus.slice_publisher::<TruthTopic>(SENDER_ORCHESTRATOR)?,
            presence: bus.publisher::<PresenceTopic>(SENDER_ORCHESTRATOR)?,
        })
    } else {
        None
    };
    Ok((
        Outbox {
            map,
            frames,
            corrupter,
            observers,
        },
        inbox,
    ))
}

/// Publishes malformed samples, as a buggy or hostile process would: every receiver must
/// reject them, count them and keep running on its last good state.
#[derive(Debug)]
pub(crate) struct Corrupter {
    problems: bus::SlicePublisher<ProblemTopic>,
    assignments: bus::SlicePublisher<AssignmentTopic>,
    reports: bus::Publisher<ReportTopic>,
}

impl Corrupter {
    /// Publishes one malformed sample of `kind` (an assignment has an entry per robot of the
    /// run's `robots`; a stale one repeats an epoch before `newest_epoch`).
    pub(crate) fn send(
        &mut self,
        kind: Corruption,
        robots: usize,
        newest_epoch: u64,
    ) -> Result<(), BusError> {
        let far_epoch = u64::MAX / 2;
        match kind {
            Corruption::Problem => self.problems.send_with(
                1,
                |h| {
                    h.epoch = far_epoch;
                    h.n_goals = 1;
                    h.n_robots = 1;
                    h.goals[0].weight = 1.0;
                },
                |_| bus::Candidate {
                    robot: 0,
                    goal: 0,
                    effect: f32::NAN,
                    cost: 0.0,
                },
            ),
            Corruption::Assignment => self.assignments.send_with(
                robots,
                |h| {
                    h.epoch = far_epoch;
                    h.n_goals = 0;
                },
                |_| bus::RobotOrder {
                    goal: bus::MAX_GOALS as u32 + 7,
                },
            ),
            Corruption::StaleAssignment => self.assignments.send_with(
                robots,
                |h| h.epoch = newest_epoch.saturating_sub(1).max(1),
                |_| bus::RobotOrder::default(),
            ),
            Corruption::FutureAssignment => self.assignments.send_with(
                robots,
                |h| h.epoch = far_epoch,
                |_| bus::RobotOrder::default(),
            ),
            Corruption::FutureProblem => self.problems.send_with(
                1,
                |h| {
                    h.epoch = far_epoch;
                    h.n_goals = 1;
                    h.n_robots = 1;
                    h.goals[0].weight = 1.0;
                },
                |_| bus::Candidate {
                    robot: 0,
                    goal: 0,
                    effect: 0.5,
                    cost: 0.0,
                },
            ),
            Corruption::MismatchedAssignment => self.assignments.send_with(
                robots,
                |h| {
                    h.epoch = newest_epoch + 1;
                    h.n_goals = 0;
                },
                |_| bus::RobotOrder { goal: 0 },
            ),
            Corruption::Report => {
                let mut r = RobotReport {
                    kind: ReportKind::TICK,
                    ..Default::default()
                };
                r.velocity.x = f32::NAN;
                self.reports.send(r)
            }
        }
    }
}

//! The tick gate: whom one tick waits for, when it may close, how long the orchestrator
//! sleeps meanwhile, and who missed it. Pure logic on instants and answer events (the
//! lockstep feeds it what it drains from the bus), so every rule is tested without processes.
//!
//! A tick waits for every robot up when its frame went out, the Analyzer if it was up, and,
//! if the Analyzer's answer says a problem went out while the planner is up, the planner's
//! assignment for it. It closes when all of them are in, or when its bound passed: under the
//! lockstep clock the tick bound after the frame, under the realtime clock the end of the
//! tick's period (`dt` after it was due), answers or not.
//!
//! A recorded lockstep run also waits for the recorder to have taken the tick's frame (and with
//! it every earlier sample) out of shared memory: no queue then holds more than the samples of
//! two ticks, so none overflows and the recording is lossless.

use std::time::{Duration, Instant};

use crate::config::ClockMode;

/// After this long into a tick without all answers, the orchestrator checks for dead
/// children between waits (a dead process never answers; waiting out the tick bound for it
/// would stall the swarm).
pub(crate) const REAP_SLICE: Duration = Duration::from_millis(5);

/// The shortest sleep between two looks for dead children.
const MIN_SLEEP: Duration = Duration::from_micros(100);

/// How the orchestrator sleeps until the next answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Sleep {
    /// On every topic it receives, at most this long.
    AnyTopic(Duration),
    /// Only robot reports are outstanding: until `rings` of them are in (one wake-up instead
    /// of one per report), at most `slice`.
    Reports {
        /// At most this long.
        slice: Duration,
        /// Reports still outstanding.
        rings: u32,
    },
}

/// Who missed the tick besides the robots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct Missed {
    /// The Analyzer was awaited and did not answer.
    pub analyzer: bool,
    /// The planner's assignment for a problem of this tick is not out.
    pub planner: bool,
}

/// What a robot that missed a tick does in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum MissedAnswer {
    /// Stands still.
    StandStill,
    /// Keeps the last command it sent in time.
    KeepLastCommand,
}

/// The answers of one tick.
#[derive(Debug)]
pub(crate) struct Gate {
    clock: ClockMode,
    tick_timeout: Duration,
    period: Duration,
    /// Robots that answered this tick.
    answered: Vec<bool>,
    /// Awaited robots (up) that have not answered yet.
    outstanding: usize,
    analyzer_awaited: bool,
    analyzer_done: bool,
    /// The epoch of the problem the Analyzer published this tick, while its assignment is
    /// awaited.
    awaited_epoch: Option<u64>,
    /// The tick whose frame the recorder must have taken, while it is awaited.
    recorder_awaited: Option<u64>,
    /// The newest frame the recorder has taken.
    recorder_took: Option<u64>,
    deadline: Instant,
    last_reap: Instant,
}

impl Gate {
    /// A gate for `robots` robots. Under the lockstep clock a tick waits at most
    /// `tick_timeout` after its frame; under the realtime clock it lasts `period`.
    pub(crate) fn new(
        robots: usize,
        clock: ClockMode,
        tick_timeout: Duration,
        period: Duration,
    ) -> Self {
        let now = Instant::now();
        Self {
            clock,
            tick_timeout,
            period,
            answered: vec![false; robots],
            outstanding: 0,
            analyzer_awaited: false,
            analyzer_done: true,
            awaited_epoch: None,
            recorder_awaited: None,
            recorder_took: None,
            deadline: now,
            last_reap: now,
        }
    }

    /// Opens a tick that began at `started` and whose frame went out at `sent`: `robots_up`
    /// robots are awaited, and the Analyzer if `analyzer_up`.
    pub(crate) fn open(
        &mut self,
        started: Instant,
        sent: Instant,
        robots_up: usize,
        analyzer_up: bool,
    ) {
        self.answered.fill(false);
        self.outstanding = robots_up;
        self.analyzer_awaited = analyzer_up;
        self.analyzer_done = !analyzer_up;
        self.awaited_epoch = None;
        self.recorder_awaited = None;
        self.deadline = match self.clock {
            ClockMode::Lockstep => sent + self.tick_timeout,
            ClockMode::Realtime => started + self.period,
        };
        self.last_reap = sent;
    }

    /// True if robot `id` has answered this tick (a second report is ignored).
    pub(crate) fn has_answered(&self, id: usize) -> bool {
        self.answered.get(id).copied().unwrap_or(false)
    }

    /// Robot `id` answered this tick; `awaited`: it was up (counted among the outstanding).
    pub(crate) fn robot_answered(&mut self, id: usize, awaited: bool) {
        if let Some(a) = self.answered.get_mut(id) {
            *a = true;
        }
        if awaited {
            self.outstanding = self.outstanding.saturating_sub(1);
        }
    }

    /// Robot `id` left (said bye); `awaited`: it was up.
    pub(crate) fn robot_left(&mut self, id: usize, awaited: bool) {
        if awaited && !self.has_answered(id) {
            self.outstanding = self.outstanding.saturating_sub(1);
        }
    }

    /// The Analyzer answered this tick and published the problem of `published_epoch` (0:
    /// none); its assignment is awaited if the planner is up.
    pub(crate) fn analyzer_answered(&mut self, published_epoch: u64, planner_up: bool) {
        self.analyzer_done = true;
        if published_epoch > 0 && planner_up {
            self.awaited_epoch = Some(published_epoch);
        }
    }

    /// Someone died: the dead are no longer waited for. `robot_up(id)`, `analyzer_up` and
    /// `planner_up` say who is still up.
    pub(crate) fn recount(
        &mut self,
        robot_up: impl Fn(usize) -> bool,
        analyzer_up: bool,
        planner_up: bool,
    ) {
        self.outstanding = (0..self.answered.len())
            .filter(|&i| robot_up(i) && !self.answered[i])
            .count();
        self.analyzer_done |= !analyzer_up;
        if !planner_up {
            self.awaited_epoch = None;
        }
    }

    fn planner_done(&self, newest_epoch: u64) -> bool {
        self.awaited_epoch.is_none_or(|e| newest_epoch >= e)
    }

    /// The open tick `tick` waits for the recorder to take its frame.
    pub(crate) fn await_recorder(&mut self, tick: u64) {
        self.recorder_awaited = Some(tick);
    }

    /// The recorder has taken every sample up to the frame of `tick`.
    pub(crate) fn recorder_took(&mut self, tick: u64) {
        self.recorder_took = Some(self.recorder_took.map_or(tick, |t| t.max(tick)));
    }

    /// The recorder is gone (or hung): it is no longer waited for.
    pub(crate) fn recorder_gone(&mut self) {
        self.recorder_awaited = None;
    }

    fn recorder_done(&self) -> bool {
        self.recorder_awaited
            .is_none_or(|t| self.recorder_took.is_some_and(|took| took >= t))
    }

    /// The recorder was awaited and has not taken the closed tick's frame.
    pub(crate) fn recorder_missed(&self) -> bool {
        !self.recorder_done()
    }

    /// Every awaited answer is in, given the newest assignment epoch seen.
    pub(crate) fn all_in(&self, newest_epoch: u64) -> bool {
        self.outstanding == 0
            && self.analyzer_done
            && self.planner_done(newest_epoch)
            && self.recorder_done()
    }

    /// The tick may close at `now`: all answers are in or the deadline passed. A realtime
    /// tick that closes early steps the world early and sleeps until the next is due.
    pub(crate) fn closes(&self, now: Instant, newest_epoch: u64) -> bool {
        self.all_in(newest_epoch) || now >= self.deadline
    }

    /// True if it is time to look for dead children at `now`: a [`REAP_SLICE`] since the last
    /// look, or a child changed state (`child_event`). Counts as a look.
    pub(crate) fn reap_due(&mut self, now: Instant, child_event: bool) -> bool {
        let due = now - self.last_reap >= REAP_SLICE || child_event;
        if due {
            self.last_reap = now;
        }
        due
    }

    /// How to sleep at `now`: never past the deadline, and at most until the next look for
    /// dead children.
    pub(crate) fn sleep(&self, now: Instant, newest_epoch: u64) -> Sleep {
        let left = self.deadline.saturating_duration_since(now);
        let slice = left.min(
            REAP_SLICE
                .saturating_sub(now - self.last_reap)
                .max(MIN_SLEEP),
        );
        if self.analyzer_done && self.planner_done(newest_epoch) && self.recorder_done() {
            Sleep::Reports {
                slice,
                rings: self.outstanding.max(1) as u32,
            }
        } else {
            Sleep::AnyTopic(slice)
        }
    }

    /// Who missed the closed tick besides the robots.
    pub(crate) fn missed(&self, newest_epoch: u64) -> Missed {
        Missed {
            analyzer: self.analyzer_awaited && !self.analyzer_done,
            planner: !self.planner_done(newest_epoch),
        }
    }

    /// The robots that did not answer the closed tick: each stands still this tick (and one
    /// that was up is hung from now on).
    pub(crate) fn unanswered(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.answered.len()).filter(|&i| !self.answered[i])
    }

    /// What a robot that did not answer does this tick: under the lockstep clock it stands
    /// still (the world waited for it as long as it could); under the realtime clock it keeps
    /// its last command, as a real robot keeps driving while its computer is late.
    pub(crate) fn missed_answer(&self) -> MissedAnswer {
        match self.clock {
            ClockMode::Lockstep => MissedAnswer::StandStill,
            ClockMode::Realtime => MissedAnswer::KeepLastCommand,
        }
    }

    /// Robots that answered this tick.
    pub(crate) fn answered_count(&self) -> usize {
        self.answered.iter().filter(|a| **a).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIMEOUT: Duration = Duration::from_millis(1000);
    const PERIOD: Duration = Duration::from_millis(100);

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    /// A gate for 3 robots opened at `t0` (frame sent 1 ms later), everyone up.
    fn opened(clock: ClockMode) -> (Gate, Instant) {
        let t0 = Instant::now();
        let mut gate = Gate::new(3, clock, TIMEOUT, PERIOD);
        gate.open(t0, t0 + ms(1), 3, true);
        (gate, t0)
    }

    fn all_robots_answer(gate: &mut Gate) {
        for id in 0..3 {
            gate.robot_answered(id, true);
        }
    }

    #[test]
    fn a_lockstep_tick_closes_when_every_awaited_answer_is_in() {
        let (mut gate, t0) = opened(ClockMode::Lockstep);
        all_robots_answer(&mut gate);
        assert!(!gate.closes(t0 + ms(2), 0), "the Analyzer is still out");
        gate.analyzer_answered(0, true);
        assert!(gate.all_in(0));
        assert!(gate.closes(t0 + ms(2), 0));
        assert_eq!(gate.missed(0), Missed::default());
        assert_eq!(gate.unanswered().count(), 0);
        assert_eq!(gate.answered_count(), 3);
    }

    #[test]
    fn a_published_problem_holds_the_tick_until_its_assignment() {
        let (mut gate, t0) = opened(ClockMode::Lockstep);
        all_robots_answer(&mut gate);
        gate.analyzer_answered(5, true);
        assert!(
            !gate.closes(t0 + ms(2), 4),
            "epoch 5 is awaited, 4 is the newest"
        );
        assert!(gate.closes(t0 + ms(2), 5));
        // At the deadline without it, the planner missed the tick.
        assert!(gate.closes(t0 + ms(1) + TIMEOUT, 4));
        assert_eq!(
            gate.missed(4),
            Missed {
                analyzer: false,
                planner: true
            }
        );
    }

    #[test]
    fn a_problem_is_not_awaited_from_a_planner_that_is_not_up() {
        let (mut gate, t0) = opened(ClockMode::Lockstep);
        all_robots_answer(&mut gate);
        gate.analyzer_answered(5, false);
        assert!(gate.closes(t0 + ms(2), 0));
        assert!(!gate.missed(0).planner);
    }

    #[test]
    fn a_silent_robot_holds_the_tick_until_the_deadline_and_missed_it() {
        let (mut gate, t0) = opened(ClockMode::Lockstep);
        gate.robot_answered(0, true);
        gate.robot_answered(2, true);
        gate.analyzer_answered(0, true);
        assert!(!gate.closes(t0 + ms(500), 0));
        assert!(
            !gate.closes(t0 + TIMEOUT, 0),
            "the bound counts from the frame"
        );
        assert!(gate.closes(t0 + ms(1) + TIMEOUT, 0));
        assert_eq!(gate.unanswered().collect::<Vec<_>>(), [1]);
        assert_eq!(gate.answered_count(), 2);
    }

    #[test]
    fn a_silent_analyzer_missed_the_tick_only_if_it_was_awaited() {
        let (gate, _) = opened(ClockMode::Lockstep);
        assert!(gate.missed(0).analyzer);
        let t0 = Instant::now();
        let mut gate = Gate::new(3, ClockMode::Lockstep, TIMEOUT, PERIOD);
        gate.open(t0, t0, 3, false);
        assert!(!gate.missed(0).analyzer);
        all_robots_answer(&mut gate);
        assert!(gate.closes(t0, 0), "a hung Analyzer is not waited for");
    }

    #[test]
    fn a_second_report_and_a_hung_robots_report_count_nothing() {
        let t0 = Instant::now();
        let mut gate = Gate::new(3, ClockMode::Lockstep, TIMEOUT, PERIOD);
        // Robot 2 is hung: two robots awaited.
        gate.open(t0, t0, 2, true);
        gate.analyzer_answered(0, true);
        gate.robot_answered(0, true);
        assert!(gate.has_answered(0));
        gate.robot_answered(2, false);
        assert!(!gate.all_in(0), "robot 1 is out");
        assert_eq!(gate.unanswered().collect::<Vec<_>>(), [1]);
        gate.robot_answered(1, true);
        assert!(gate.all_in(0));
    }

    #[test]
    fn an_awaited_robot_that_leaves_is_no_longer_waited_for() {
        let (mut gate, t0) = opened(ClockMode::Lockstep);
        gate.analyzer_answered(0, true);
        gate.robot_answered(0, true);
        gate.robot_answered(1, true);
        // Robot 0 leaves after its answer: it was counted already.
        gate.robot_left(0, true);
        assert!(!gate.all_in(0));
        gate.robot_left(2, true);
        assert!(gate.closes(t0 + ms(2), 0));
    }

    #[test]
    fn after_a_death_the_dead_are_not_waited_for() {
        let (mut gate, t0) = opened(ClockMode::Lockstep);
        gate.robot_answered(0, true);
        gate.analyzer_answered(7, true);
        // Robot 1, the Analyzer (already in) and the planner died.
        gate.recount(|id| id != 1, false, false);
        assert!(!gate.all_in(0), "robot 2 is out");
        gate.robot_answered(2, true);
        assert!(
            gate.closes(t0 + ms(2), 0),
            "the dead planner's epoch is not awaited"
        );
        // A dead Analyzer that had not answered is not waited for either.
        let (mut gate, _) = opened(ClockMode::Lockstep);
        all_robots_answer(&mut gate);
        gate.recount(|_| true, false, true);
        assert!(gate.all_in(0));
        assert!(!gate.missed(0).analyzer);
    }

    #[test]
    fn a_realtime_tick_closes_when_all_are_in_or_at_the_end_of_its_period() {
        let (mut gate, t0) = opened(ClockMode::Realtime);
        all_robots_answer(&mut gate);
        assert!(!gate.closes(t0 + ms(99), 0), "the Analyzer is still out");
        assert!(
            gate.closes(t0 + PERIOD, 0),
            "the period counts from the tick's start"
        );
        gate.analyzer_answered(0, true);
        assert!(gate.all_in(0));
        assert!(gate.closes(t0 + ms(2), 0), "everyone is in");
    }

    #[test]
    fn a_late_robot_stands_still_in_lockstep_and_keeps_driving_in_realtime() {
        let (gate, _) = opened(ClockMode::Lockstep);
        assert_eq!(gate.missed_answer(), MissedAnswer::StandStill);
        let (gate, _) = opened(ClockMode::Realtime);
        assert_eq!(gate.missed_answer(), MissedAnswer::KeepLastCommand);
    }

    #[test]
    fn the_orchestrator_looks_for_the_dead_every_slice_or_on_a_child_event() {
        let (mut gate, t0) = opened(ClockMode::Lockstep);
        let sent = t0 + ms(1);
        assert!(!gate.reap_due(sent + ms(4), false));
        assert!(gate.reap_due(sent + ms(4), true));
        assert!(
            !gate.reap_due(sent + ms(8), false),
            "4 ms after the last look"
        );
        assert!(gate.reap_due(sent + ms(9), false));
    }

    #[test]
    fn the_sleep_ends_at_the_next_look_or_the_deadline() {
        let (mut gate, t0) = opened(ClockMode::Lockstep);
        let sent = t0 + ms(1);
        assert_eq!(gate.sleep(sent + ms(2), 0), Sleep::AnyTopic(ms(3)));
        // Never shorter than the floor, even when a look is due.
        assert_eq!(gate.sleep(sent + ms(7), 0), Sleep::AnyTopic(MIN_SLEEP));
        assert_eq!(
            gate.sleep(sent + TIMEOUT - Duration::from_micros(50), 0),
            Sleep::AnyTopic(Duration::from_micros(50)),
            "never past the deadline"
        );
        // With only robots outstanding: one wake-up for all of them.
        gate.analyzer_answered(0, true);
        gate.robot_answered(0, true);
        assert_eq!(
            gate.sleep(sent + ms(2), 0),
            Sleep::Reports {
                slice: ms(3),
                rings: 2
            }
        );
        // An awaited assignment is not a robot report.
        gate.analyzer_answered(3, true);
        assert_eq!(gate.sleep(sent + ms(2), 0), Sleep::AnyTopic(ms(3)));
        gate.robot_answered(1, true);
        gate.robot_answered(2, true);
        assert_eq!(
            gate.sleep(sent + ms(2), 3),
            Sleep::Reports {
                slice: ms(3),
                rings: 1
            }
        );
    }

    #[test]
    fn a_recorded_tick_waits_until_the_recorder_took_its_frame() {
        let (mut gate, t0) = opened(ClockMode::Lockstep);
        gate.await_recorder(4);
        all_robots_answer(&mut gate);
        gate.analyzer_answered(0, true);
        assert!(!gate.all_in(0), "the recorder has not taken frame 4");
        // Only the recorder is out: it is not a robot report, so no report-only sleep.
        assert!(matches!(gate.sleep(t0 + ms(2), 0), Sleep::AnyTopic(_)));
        gate.recorder_took(3);
        assert!(!gate.all_in(0));
        gate.recorder_took(4);
        assert!(gate.all_in(0));
        assert!(!gate.recorder_missed());
        // At the deadline without it, the recorder missed the tick.
        gate.open(t0 + ms(10), t0 + ms(11), 3, true);
        gate.await_recorder(5);
        all_robots_answer(&mut gate);
        gate.analyzer_answered(0, true);
        assert!(gate.closes(t0 + ms(11) + TIMEOUT, 0));
        assert!(gate.recorder_missed());
        // A dead recorder is not waited for.
        gate.recorder_gone();
        assert!(gate.all_in(0));
        // A tick that does not await it (realtime, unrecorded) never waits for it.
        gate.open(t0 + ms(20), t0 + ms(21), 3, true);
        all_robots_answer(&mut gate);
        gate.analyzer_answered(0, true);
        assert!(gate.all_in(0));
    }

    #[test]
    fn every_tick_starts_afresh() {
        let (mut gate, t0) = opened(ClockMode::Lockstep);
        all_robots_answer(&mut gate);
        gate.analyzer_answered(2, true);
        gate.open(t0 + ms(10), t0 + ms(11), 3, true);
        assert_eq!(gate.answered_count(), 0);
        assert!(!gate.all_in(9));
        assert_eq!(
            gate.missed(9),
            Missed {
                analyzer: true,
                planner: false
            }
        );
    }
}

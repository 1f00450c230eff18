//! The processes of a run as the lockstep sees them: whether each takes part (up, hung, down),
//! the faults injected into them with their detection and recovery, the restarts in flight,
//! and the goals a dead robot left behind (orphaned until a live robot has the fire).
//!
//! Pure state: every transition takes the tick and, where a wall time is recorded, the
//! instant, so that the rules are tested without processes.

use std::collections::BTreeMap;
use std::time::Instant;

use crate::faults::{FaultRecord, FaultSignal, Restart};
use crate::swarm::Role;

/// Whether a process takes part in the lockstep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Liveness {
    /// Answers every tick.
    Up,
    /// Missed a tick: not waited for until it answers again (it may come back).
    Hung,
    /// Its process ended.
    Down,
}

/// A fault in flight: its record, and what is still to be seen of it.
#[derive(Debug)]
struct Injected {
    record: FaultRecord,
    role: Role,
    sent: Instant,
}

/// A robot whose process died while it had a goal: the goal is orphaned until an assignment
/// gives its fire to a live robot, or the fire is out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Orphan {
    fire: u32,
    since: u32,
}

/// The processes of the run as the lockstep sees them.
#[derive(Debug)]
pub(crate) struct Crew {
    robots: Vec<Liveness>,
    analyzer: Liveness,
    planner: Liveness,
    /// Down unless the run is recorded or watched and the recorder said hello.
    recorder: Liveness,
    injected: Vec<Injected>,
    restarts: BTreeMap<Role, u32>,
    /// Restarts waiting for their backoff.
    due: Vec<(Role, Instant)>,
    /// Restarted processes that have not said hello yet.
    starting: Vec<Role>,
    /// The fire each robot works on in the assignment in force.
    assigned: Vec<Option<u32>>,
    orphans: Vec<Orphan>,
    /// Hosts lost during the run: faults found, not injected.
    hosts_lost: Vec<FaultRecord>,
    /// Goals that robots held when they died, over the run.
    orphaned: u32,
}

impl Crew {
    /// `robots` robots, all up; the Analyzer and the planner up if the run has them.
    pub(crate) fn new(robots: usize, has_analyzer: bool, has_planner: bool) -> Self {
        Self {
            robots: vec![Liveness::Up; robots],
            analyzer: if has_analyzer {
                Liveness::Up
            } else {
                Liveness::Down
            },
            planner: if has_planner {
                Liveness::Up
            } else {
                Liveness::Down
            },
            recorder: Liveness::Down,
            injected: Vec::new(),
            restarts: BTreeMap::new(),
            due: Vec::new(),
            starting: Vec::new(),
            assigned: vec![None; robots],
            orphans: Vec::new(),
            hosts_lost: Vec::new(),
            orphaned: 0,
        }
    }

    /// Robot `id`'s state (down if there is no such robot).
    pub(crate) fn robot(&self, id: usize) -> Liveness {
        self.robots.get(id).copied().unwrap_or(Liveness::Down)
    }

    pub(crate) fn analyzer(&self) -> Liveness {
        self.analyzer
    }

    pub(crate) fn planner(&self) -> Liveness {
        self.planner
    }

    pub(crate) fn recorder(&self) -> Liveness {
        self.recorder
    }

    /// The recorder said hello: it takes part from frame 0 on.
    pub(crate) fn recorder_started(&mut self) {
        self.recorder = Liveness::Up;
    }

    /// The fire each robot works on in the assignment in force, by robot id.
    pub(crate) fn assigned(&self) -> &[Option<u32>] {
        &self.assigned
    }

    /// Robots that answer every tick.
    pub(crate) fn robots_up(&self) -> usize {
        self.robots.iter().filter(|l| **l == Liveness::Up).count()
    }

    /// Robots whose process has not ended (those a stop frame must hear from).
    pub(crate) fn robots_running(&self) -> usize {
        self.robots.iter().filter(|l| **l != Liveness::Down).count()
    }

    fn liveness_mut(&mut self, role: Role) -> Option<&mut Liveness> {
        match role {
            Role::Robot(id) => self.robots.get_mut(id as usize),
            Role::Analyzer => Some(&mut self.analyzer),
            Role::Planner => Some(&mut self.planner),
            Role::Recorder => Some(&mut self.recorder),
            Role::Orchestrator => None,
        }
    }

    /// `record`'s fault was sent to `role` at `sent`.
    pub(crate) fn injected(&mut self, role: Role, record: FaultRecord, sent: Instant) {
        self.injected.push(Injected { record, role, sent });
    }

    /// `role` answered at `tick`: back from a hang it is up again (and its fault recovered).
    /// Returns the state it had before.
    pub(crate) fn answered(&mut self, role: Role, tick: u32) -> Liveness {
        let Some(l) = self.liveness_mut(role) else {
            return Liveness::Down;
        };
        let was = *l;
        if was == Liveness::Hung {
            *l = Liveness::Up;
            self.recovered(role, tick);
        }
        was
    }

    /// `role` did not answer at `tick`: if it was up, it is hung (not waited for until it
    /// answers again) and its fault detected. True if it was up.
    pub(crate) fn missed(&mut self, role: Role, tick: u32, now: Instant) -> bool {
        match self.liveness_mut(role) {
            Some(l) if *l == Liveness::Up => {
                *l = Liveness::Hung;
                self.detected(role, tick, now);
                true
            }
            _ => false,
        }
    }

    /// Robot `id` said bye during the run: it left cleanly (SIGTERM), which detects its
    /// fault. Returns the state it had before.
    pub(crate) fn left(&mut self, id: usize, tick: u32, now: Instant) -> Liveness {
        let Some(l) = self.robots.get_mut(id) else {
            return Liveness::Down;
        };
        let was = std::mem::replace(l, Liveness::Down);
        self.detected(Role::Robot(id as u32), tick, now);
        was
    }

    /// Robot `id` said bye to the stop frame. True if it had not ended before.
    pub(crate) fn stopped(&mut self, id: usize) -> bool {
        self.robots
            .get_mut(id)
            .is_some_and(|l| std::mem::replace(l, Liveness::Down) != Liveness::Down)
    }

    /// `role`'s process ended at `tick` (`success`: with exit 0): down, its fault detected; a
    /// robot's goal is orphaned; a dead Analyzer or planner is due for a restart if the policy
    /// allows one.
    pub(crate) fn ended(
        &mut self,
        role: Role,
        success: bool,
        tick: u32,
        now: Instant,
        restart: &Restart,
    ) {
        self.detected(role, tick, now);
        if let Some(l) = self.liveness_mut(role) {
            *l = Liveness::Down;
        }
        match role {
            Role::Robot(id) => self.orphan(id, tick),
            Role::Analyzer | Role::Planner => {
                self.starting.retain(|r| *r != role);
                let done = self.restarts.get(&role).copied().unwrap_or(0);
                if let Some(wait) = restart.decide(success, done) {
                    self.due.push((role, now + wait));
                }
            }
            // What the recorder missed cannot be had again: the run goes on unrecorded.
            Role::Recorder | Role::Orchestrator => {}
        }
    }

    /// Robot `id` ran on another host and its process ended there at `tick`: down, its fault
    /// detected, its goal orphaned, as for a local robot's death.
    pub(crate) fn robot_lost(&mut self, id: u32, tick: u32, now: Instant) {
        let role = Role::Robot(id);
        self.detected(role, tick, now);
        if let Some(l) = self.liveness_mut(role) {
            *l = Liveness::Down;
        }
        self.orphan(id, tick);
    }

    /// Robot `id`'s goal, if it had one, is orphaned from `tick`.
    fn orphan(&mut self, id: u32, tick: u32) {
        if let Some(fire) = self.assigned.get_mut(id as usize).and_then(Option::take) {
            self.orphans.push(Orphan { fire, since: tick });
            self.orphaned += 1;
        }
    }

    /// A host was lost at `tick` with its `robots`: each is lost as if its process had ended,
    /// and the loss is a fault of its own (`record`), recovered by the first assignment after
    /// it (which gives the orphaned goals to live robots).
    pub(crate) fn host_lost(
        &mut self,
        record: FaultRecord,
        robots: &[u32],
        tick: u32,
        now: Instant,
    ) {
        for &id in robots {
            self.robot_lost(id, tick, now);
        }
        self.hosts_lost.push(record);
    }

    /// A restart is waiting for its backoff or for the new process's hello.
    pub(crate) fn restarting(&self) -> bool {
        !self.due.is_empty() || !self.starting.is_empty()
    }

    /// The roles whose restart backoff has passed at `now`, in the order they died; they are
    /// no longer due.
    pub(crate) fn take_due(&mut self, now: Instant) -> Vec<Role> {
        let (due, later): (Vec<_>, Vec<_>) = self.due.drain(..).partition(|(_, at)| *at <= now);
        self.due = later;
        due.into_iter().map(|(role, _)| role).collect()
    }

    /// `role` was started again: it is awaited until its hello.
    pub(crate) fn restarted(&mut self, role: Role) {
        self.starting.push(role);
        *self.restarts.entry(role).or_default() += 1;
    }

    /// The restarted processes did not say hello in time: the run goes on without them.
    pub(crate) fn give_up_starting(&mut self) {
        self.starting.clear();
    }

    /// `role` said hello at `tick`. If it was down (a restarted process), it is back, waited
    /// for from the next tick: true (it needs the map again).
    pub(crate) fn hello(&mut self, role: Role, tick: u32) -> bool {
        match self.liveness_mut(role) {
            Some(l) if *l == Liveness::Down => {
                *l = Liveness::Up;
                self.starting.retain(|r| *r != role);
                self.recovered(role, tick);
                true
            }
            _ => false,
        }
    }

    /// A new assignment is in force at `tick`: `fires` gives the fire of each robot's goal, in
    /// robot order. Orphaned goals whose fire a live robot now has are reassigned; a dead
    /// robot's recovery is the first assignment after its loss.
    pub(crate) fn take_assignment(&mut self, fires: impl Iterator<Item = Option<u32>>, tick: u32) {
        for (slot, fire) in self.assigned.iter_mut().zip(fires) {
            *slot = fire;
        }
        let covered: Vec<u32> = self
            .assigned
            .iter()
            .zip(&self.robots)
            .filter(|(_, l)| **l != Liveness::Down)
            .filter_map(|(f, _)| *f)
            .collect();
        self.orphans.retain(|o| !covered.contains(&o.fire));
        let dead: Vec<Role> = (0..self.robots.len())
            .filter(|&i| self.robots[i] == Liveness::Down)
            .map(|i| Role::Robot(i as u32))
            .collect();
        for role in dead {
            self.recovered(role, tick);
        }
        for host in self
            .hosts_lost
            .iter_mut()
            .filter(|h| h.recovered_tick.is_none())
        {
            host.recovered_tick = Some(tick);
        }
    }

    /// Orphaned goals whose fire went out are no longer at stake.
    pub(crate) fn forget_extinguished(&mut self, burning: impl Fn(u32) -> bool) {
        self.orphans.retain(|o| burning(o.fire));
    }

    /// Goals robots held when they died, over the run (reassigned or not).
    pub(crate) fn goals_orphaned(&self) -> u32 {
        self.orphaned
    }

    /// Goals orphaned by a robot's death, never reassigned, whose fire still burned an epoch
    /// after the death, when the run ended after `ticks_done`.
    pub(crate) fn goals_lost(&self, ticks_done: u32, epoch_ticks: u32) -> u32 {
        self.orphans
            .iter()
            .filter(|o| o.since + epoch_ticks <= ticks_done)
            .count() as u32
    }

    /// The processes a fault stopped (SIGSTOP): they must be continued to leave.
    pub(crate) fn stopped_by_faults(&self) -> impl Iterator<Item = Role> + '_ {
        self.injected
            .iter()
            .filter(|f| f.record.signal == FaultSignal::Stop)
            .map(|f| f.role)
    }

    /// Every injected fault with what was seen of it.
    pub(crate) fn into_faults(self) -> Vec<FaultRecord> {
        let hosts = self.hosts_lost;
        self.injected
            .into_iter()
            .map(|f| f.record)
            .chain(hosts)
            .collect()
    }

    /// Marks the open fault on `role` detected at `tick` (the first detection counts).
    fn detected(&mut self, role: Role, tick: u32, now: Instant) {
        for f in self
            .injected
            .iter_mut()
            .filter(|f| f.role == role && f.record.detected_tick.is_none())
        {
            f.record.detected_tick = Some(tick);
            f.record.detect_ms = Some(now.saturating_duration_since(f.sent).as_secs_f64() * 1e3);
        }
    }

    /// Marks the detected faults on `role` recovered at `tick`.
    fn recovered(&mut self, role: Role, tick: u32) {
        for f in self.injected.iter_mut().filter(|f| {
            f.role == role && f.record.detected_tick.is_some() && f.record.recovered_tick.is_none()
        }) {
            f.record.recovered_tick = Some(tick);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;
    use crate::faults::RestartPolicy;

    fn record(role: Role, signal: FaultSignal, tick: u32) -> FaultRecord {
        FaultRecord::sent(role, 1, signal, tick)
    }

    fn on_failure() -> Restart {
        Restart {
            policy: RestartPolicy::OnFailure,
            max_restarts: 1,
            backoff: Duration::from_millis(20),
        }
    }

    fn faults(crew: Crew) -> Vec<(Option<u32>, Option<u32>)> {
        crew.into_faults()
            .iter()
            .map(|f| (f.detected_tick, f.recovered_tick))
            .collect()
    }

    #[test]
    fn a_hung_robot_is_detected_when_it_misses_and_recovers_when_it_answers() {
        let t0 = Instant::now();
        let mut crew = Crew::new(3, true, true);
        crew.injected(
            Role::Robot(1),
            record(Role::Robot(1), FaultSignal::Stop, 4),
            t0,
        );
        assert!(crew.missed(Role::Robot(1), 4, t0 + Duration::from_millis(300)));
        assert_eq!(crew.robot(1), Liveness::Hung);
        assert_eq!(crew.robots_up(), 2);
        // Hung: missing again is no new detection.
        assert!(!crew.missed(Role::Robot(1), 5, t0 + Duration::from_millis(900)));
        assert_eq!(crew.answered(Role::Robot(1), 9), Liveness::Hung);
        assert_eq!(crew.robot(1), Liveness::Up);
        assert_eq!(crew.answered(Role::Robot(1), 10), Liveness::Up);
        assert_eq!(
            crew.stopped_by_faults().collect::<Vec<_>>(),
            [Role::Robot(1)]
        );
        let f = crew.into_faults();
        assert_eq!(
            (f[0].detected_tick, f[0].recovered_tick),
            (Some(4), Some(9))
        );
        assert!((f[0].detect_ms.unwrap_or(0.0) - 300.0).abs() < 1e-6);
    }

    #[test]
    fn a_dead_robots_goal_is_orphaned_until_a_live_robot_has_its_fire() {
        let t0 = Instant::now();
        let mut crew = Crew::new(3, true, true);
        crew.take_assignment([Some(7), Some(8), None].into_iter(), 2);
        crew.injected(
            Role::Robot(0),
            record(Role::Robot(0), FaultSignal::Kill, 5),
            t0,
        );
        crew.ended(Role::Robot(0), false, 5, t0, &on_failure());
        assert_eq!(crew.robot(0), Liveness::Down);
        assert_eq!(crew.robots_running(), 2);
        assert!(!crew.restarting(), "robots are not restarted");
        // Fire 7 still burns an epoch (10 ticks) after the death: lost.
        assert_eq!(crew.goals_lost(15, 10), 1);
        assert_eq!(crew.goals_lost(14, 10), 0);
        // Robot 2 takes fire 7 at tick 6: reassigned, and robot 0's loss is recovered.
        crew.take_assignment([None, Some(8), Some(7)].into_iter(), 6);
        assert_eq!(crew.goals_lost(100, 10), 0);
        assert_eq!(crew.goals_orphaned(), 1);
        assert_eq!(faults(crew), [(Some(5), Some(6))]);
    }

    #[test]
    fn a_lost_hosts_robots_are_lost_and_its_fault_recovers_with_the_next_assignment() {
        let t0 = Instant::now();
        let mut crew = Crew::new(4, true, true);
        crew.take_assignment([Some(7), None, Some(8), Some(9)].into_iter(), 2);
        let mut host = FaultRecord::sent(Role::Robot(2), 42, FaultSignal::Lost, 5);
        host.target = "host:b".into();
        host.detected_tick = Some(5);
        crew.host_lost(host, &[2, 3], 5, t0);
        assert_eq!(crew.robot(2), Liveness::Down);
        assert_eq!(crew.robot(3), Liveness::Down);
        assert_eq!(crew.robots_up(), 2);
        assert!(!crew.restarting());
        assert_eq!(crew.goals_lost(100, 10), 2, "fires 8 and 9 are orphaned");
        // The survivors take fires 8 and 9 at tick 6: nothing lost, the host recovered.
        crew.take_assignment([Some(8), Some(9), None, None].into_iter(), 6);
        assert_eq!(crew.goals_lost(100, 10), 0);
        let faults = crew.into_faults();
        assert_eq!(faults.len(), 1);
        assert_eq!(faults[0].target, "host:b");
        assert_eq!(faults[0].recovered_tick, Some(6));
    }

    #[test]
    fn an_orphaned_goal_whose_fire_went_out_is_not_lost() {
        let mut crew = Crew::new(2, true, true);
        crew.take_assignment([Some(3), Some(4)].into_iter(), 0);
        let now = Instant::now();
        crew.ended(Role::Robot(0), false, 1, now, &on_failure());
        crew.ended(Role::Robot(1), false, 1, now, &on_failure());
        // A dead robot holding the fire does not cover it.
        crew.take_assignment([Some(3), Some(4)].into_iter(), 2);
        assert_eq!(crew.goals_lost(50, 10), 2);
        crew.forget_extinguished(|fire| fire == 4);
        assert_eq!(crew.goals_lost(50, 10), 1);
    }

    #[test]
    fn a_dead_analyzer_is_restarted_after_its_backoff_and_back_on_its_hello() {
        let t0 = Instant::now();
        let mut crew = Crew::new(1, true, true);
        crew.injected(
            Role::Analyzer,
            record(Role::Analyzer, FaultSignal::Kill, 3),
            t0,
        );
        crew.ended(Role::Analyzer, false, 3, t0, &on_failure());
        assert_eq!(crew.analyzer(), Liveness::Down);
        assert!(crew.restarting());
        assert!(crew.take_due(t0 + Duration::from_millis(19)).is_empty());
        assert_eq!(
            crew.take_due(t0 + Duration::from_millis(20)),
            [Role::Analyzer]
        );
        crew.restarted(Role::Analyzer);
        assert!(crew.restarting(), "until its hello");
        assert!(!crew.hello(Role::Planner, 4), "the planner was never down");
        assert!(crew.hello(Role::Analyzer, 4));
        assert!(!crew.restarting());
        assert_eq!(crew.analyzer(), Liveness::Up);
        // Its second death: the one restart allowed is used up.
        crew.ended(Role::Analyzer, false, 8, t0, &on_failure());
        assert!(!crew.restarting());
        assert_eq!(faults(crew), [(Some(3), Some(4))]);
    }

    #[test]
    fn a_restart_that_never_says_hello_is_given_up() {
        let now = Instant::now();
        let mut crew = Crew::new(1, true, true);
        crew.ended(Role::Planner, false, 3, now, &on_failure());
        let due = crew.take_due(now + Duration::from_secs(1));
        assert_eq!(due, [Role::Planner]);
        crew.restarted(Role::Planner);
        crew.give_up_starting();
        assert!(!crew.restarting());
        assert_eq!(crew.planner(), Liveness::Down);
        // A clean exit is not restarted on-failure.
        crew.ended(Role::Analyzer, true, 4, now, &on_failure());
        assert!(!crew.restarting());
    }

    #[test]
    fn a_robot_that_says_bye_is_down_and_its_fault_detected() {
        let now = Instant::now();
        let mut crew = Crew::new(2, true, false);
        assert_eq!(crew.planner(), Liveness::Down, "no planner in this run");
        crew.injected(
            Role::Robot(1),
            record(Role::Robot(1), FaultSignal::Term, 2),
            now,
        );
        assert_eq!(crew.left(1, 2, now), Liveness::Up);
        assert_eq!(crew.robot(1), Liveness::Down);
        assert_eq!(
            crew.answered(Role::Robot(1), 3),
            Liveness::Down,
            "down stays down"
        );
        // At the stop, only robot 0 is still to leave.
        assert!(!crew.stopped(1));
        assert!(crew.stopped(0));
        assert_eq!(crew.robots_running(), 0);
        assert_eq!(faults(crew), [(Some(2), None)]);
    }
}

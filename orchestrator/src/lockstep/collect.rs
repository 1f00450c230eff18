//! Collecting one tick's answers from the bus into the gate (`gate.rs`) and the crew
//! (`crew.rs`), and judging who missed the tick.

use std::time::Instant;

use bus::{NONE, PresenceRole, PresenceState, ReportKind, Wake};

use super::Lockstep;
use super::crew::Liveness;
use super::gate::{MissedAnswer, Sleep};
use crate::error::RunError;
use crate::swarm::Role;
use crate::wire;
use crate::world::RobotCommand;

impl Lockstep<'_> {
    /// Takes answers until the gate closes the tick (all in, or the deadline), looking for
    /// dead children between sleeps. Sets `interrupted` on a termination signal.
    pub(super) fn collect_answers(
        &mut self,
        tick: u32,
        started: Instant,
        sent: Instant,
    ) -> Result<(), RunError> {
        // A robot whose process is gone is down (and its body lost) from the moment it is
        // reaped, so only the robots up now are awaited.
        self.gate.open(
            started,
            sent,
            self.crew.robots_up(),
            self.crew.analyzer() == Liveness::Up,
        );
        self.open_recorder_gate(tick);
        loop {
            self.take_reports(tick)?;
            self.take_status(tick)?;
            self.take_assignments(tick)?;
            self.take_hellos(tick)?;
            self.take_recorder(tick)?;
            let now = Instant::now();
            if self.gate.closes(now, self.newest_epoch) {
                return Ok(());
            }
            if self.gate.reap_due(now, self.swarm.child_event())
                && (self.reap(tick) | self.take_remote(tick))
            {
                let crew = &self.crew;
                self.gate.recount(
                    |id| crew.robot(id) == Liveness::Up,
                    crew.analyzer() == Liveness::Up,
                    crew.planner() == Liveness::Up,
                );
                continue;
            }
            let waiters = &self.ports.waiters;
            let wake = match self.gate.sleep(now, self.newest_epoch) {
                Sleep::AnyTopic(slice) => waiters.any.wait(slice)?,
                Sleep::Reports { slice, rings } => waiters.reports.wait_for(slice, rings)?,
            };
            if wake == Wake::Terminate {
                self.m.interrupted = true;
                return Ok(());
            }
        }
    }

    /// The robots' reports: this tick's answers and their commands, byes.
    fn take_reports(&mut self, tick: u32) -> Result<(), RunError> {
        let (gate, crew, m) = (&mut self.gate, &mut self.crew, &mut self.m);
        let commands = &mut self.commands;
        self.ports.inbox.reports.drain(|r| {
            let id = r.meta.sender as usize;
            match r.kind {
                ReportKind::TICK if r.tick == tick as u64 && !gate.has_answered(id) => {
                    // Back from a hang, it is waited for again from the next tick.
                    let was = crew.answered(Role::Robot(id as u32), tick);
                    gate.robot_answered(id, was == Liveness::Up);
                    commands[id] = wire::command(&r);
                    if r.control_latency_us > 0 && r.latency_fire != NONE {
                        m.control
                            .entry(r.latency_fire)
                            .or_insert(r.control_latency_us);
                    }
                    m.last_report[id] = Some(r);
                }
                ReportKind::BYE => {
                    // It leaves cleanly (SIGTERM): that is its fault's detection.
                    let was = crew.left(id, tick, Instant::now());
                    gate.robot_left(id, was == Liveness::Up);
                }
                // A late or repeated answer: the tick it answers is closed or counted.
                ReportKind::TICK => {}
                // The handshake's kinds: robots are not restarted, so none is awaited now.
                ReportKind::HELLO | ReportKind::READY => {}
                // The port's validation rejected and counted any other kind.
                ReportKind(_) => {}
            }
        })?;
        Ok(())
    }

    /// The Analyzer's status: its answer to this tick, and whether a problem went out.
    fn take_status(&mut self, tick: u32) -> Result<(), RunError> {
        let (gate, crew, m) = (&mut self.gate, &mut self.crew, &mut self.m);
        // These three are looked at on every wake-up, published at most once a tick: their
        // queues are walked only after a ring.
        self.ports.inbox.status.drain_news(|s| {
            if s.tick == tick as u64 {
                gate.analyzer_answered(s.published_epoch, crew.planner() == Liveness::Up);
            }
            crew.answered(Role::Analyzer, tick);
            m.analyzer = Some(s);
        })?;
        Ok(())
    }

    /// The planner's assignments: a newer, whole and valid one is the assignment in force.
    fn take_assignments(&mut self, tick: u32) -> Result<(), RunError> {
        let (crew, m, newest) = (&mut self.crew, &mut self.m, &mut self.newest_epoch);
        let assignments = &self.ports.inbox.assignments;
        assignments.drain_news(|view| {
            let h = *view.header();
            if h.epoch <= *newest {
                assignments.reject(bus::Rejection::Stale {
                    field: "assignment.epoch",
                });
                return;
            }
            // An answer to a tick not reached yet, or an epoch far past the clock: taken, it
            // would hide the real assignments that follow.
            let ahead = if h.tick > u64::from(tick) {
                Err(bus::Rejection::Ahead {
                    field: "assignment.tick",
                })
            } else {
                bus::check_not_ahead("assignment.epoch", h.epoch, u64::from(tick))
            };
            if let Err(why) = ahead {
                assignments.reject(why);
                return;
            }
            // Only a whole, valid assignment moves the epoch on (a malformed one with a far
            // epoch must not hide the real ones that follow).
            let Ok(orders) = view.entries() else { return };
            // Every order names one of the assignment's goals, as the robots check.
            let goals = h.goals();
            if orders
                .iter()
                .any(|o| o.goal != bus::NONE && goals.get(o.goal as usize).is_none())
            {
                assignments.reject(bus::Rejection::OutOfRange {
                    field: "order.goal",
                });
                return;
            }
            *newest = h.epoch;
            m.planner_rejected = m.planner_rejected.max(h.rejected);
            m.planner_dropped = m.planner_dropped.max(h.dropped);
            m.epochs += 1;
            m.memory_hits += u64::from(h.memory_hit != 0);
            m.solve.record_us(h.solve_us);
            let fires = orders
                .iter()
                .map(|o| goals.get(o.goal as usize).map(|g| g.fire));
            crew.take_assignment(fires, tick);
            crew.answered(Role::Planner, tick);
        })?;
        Ok(())
    }

    /// The hellos on `presence`: a restarted process is back, waited for from the next tick.
    pub(super) fn take_hellos(&mut self, tick: u32) -> Result<(), RunError> {
        let crew = &mut self.crew;
        let mut rejoined = false;
        self.ports.inbox.presence.drain_news(|p| {
            let role = match p.role {
                PresenceRole::ANALYZER => Role::Analyzer,
                PresenceRole::PLANNER => Role::Planner,
                // The orchestrator's own bye at the end of an observed run; the port's
                // validation rejected and counted any unknown role.
                PresenceRole(_) => return,
            };
            rejoined |= p.state == PresenceState::HELLO && crew.hello(role, tick);
        })?;
        if rejoined {
            // The map again, for the newcomer (history reaches a late subscriber only with
            // the next send); the others already have it and ignore it.
            self.ports
                .outbox
                .map
                .send(wire::world_map(&self.config.scenario))?;
        }
        Ok(())
    }

    /// Counts who missed the closed tick; a process that was up and missed it is hung (not
    /// waited for until it answers again). A robot that did not answer stands still under the
    /// lockstep clock and keeps its last command under the realtime clock (the gate's rule).
    pub(super) fn judge_missed(&mut self, tick: u32) {
        let now = Instant::now();
        let missed = self.gate.missed(self.newest_epoch);
        if missed.analyzer {
            self.m.analyzer_missed += 1;
            self.crew.missed(Role::Analyzer, tick, now);
        }
        if missed.planner {
            self.m.planner_missed += 1;
            self.crew.missed(Role::Planner, tick, now);
        }
        let running = self.crew.robots_running() as u64;
        let keep_driving = self.gate.missed_answer() == MissedAnswer::KeepLastCommand;
        let mut late = 0;
        for id in self.gate.unanswered() {
            if self.crew.robot(id) != Liveness::Down {
                late += 1;
            }
            if self.crew.missed(Role::Robot(id as u32), tick, now) {
                self.m.missed_ticks += 1;
            }
            if !keep_driving {
                self.commands[id] = RobotCommand::idle(id as u32);
            }
        }
        self.m.robot_ticks += running;
        self.m.robot_ticks_late += late;
    }
}

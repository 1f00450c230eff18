//! Supervision within the lockstep: injecting faults, noticing processes that ended,
//! restarting the Analyzer and the planner, and holding the world still meanwhile.

use std::time::Instant;

use bus::Wake;

use super::Lockstep;
use super::gate::REAP_SLICE;
use crate::error::RunError;
use crate::faults::{FaultRecord, FaultSignal};
use crate::remote::{Remote, RemoteEvent};
use crate::swarm::{Role, describe_exit};

impl Lockstep<'_> {
    /// Holds the world still while a supervised restart runs (backoff, start-up, hello). It
    /// takes tens of milliseconds of wall time, far less than one tick of the scenario, but
    /// hundreds of lockstep ticks would pass meanwhile: wall time must not leak into
    /// simulated time. Bounded by the start-up timeout; then the run goes on without it.
    pub(super) fn hold_for_restarts(&mut self, tick: u32) -> Result<(), RunError> {
        let since = Instant::now();
        while self.crew.restarting() {
            if since.elapsed() >= self.config.startup_timeout {
                tracing::warn!(
                    tick,
                    "a restart did not come up in time; going on without it"
                );
                self.crew.give_up_starting();
                break;
            }
            if self.ports.waiters.presence.wait(REAP_SLICE)? == Wake::Terminate {
                self.m.interrupted = true;
                break;
            }
            self.supervise(tick)?;
            self.take_hellos(tick)?;
        }
        self.m.restart_wait += since.elapsed();
        Ok(())
    }

    /// Sends this tick's faults, resumes and malformed samples.
    pub(super) fn inject(&mut self, tick: u32) -> Result<(), RunError> {
        let config = self.config;
        let faults = &config.faults;
        let (robots, newest_epoch) = (self.robots(), self.newest_epoch);
        for fault in faults.faults.iter().filter(|f| f.tick == tick) {
            if fault.target == Role::Orchestrator {
                // The test of the children's orphan handling: die as a crash would.
                // SAFETY: kill(2) on this process's own pid.
                unsafe { libc::kill(libc::getpid(), libc::SIGKILL) };
            }
            let Some(pid) = self.swarm.pid(fault.target) else {
                continue;
            };
            if self.swarm.signal(fault.target, fault.signal.number()) {
                tracing::info!(target = %fault.target, pid, signal = %fault.signal, tick, "fault injected");
                let record = FaultRecord::sent(fault.target, pid, fault.signal, tick);
                self.crew.injected(fault.target, record, Instant::now());
            }
        }
        for resume in faults.resumes.iter().filter(|r| r.tick == tick) {
            if self.swarm.signal(resume.target, libc::SIGCONT) {
                tracing::info!(target = %resume.target, tick, "resumed");
            }
        }
        if let Some(c) = self.ports.outbox.corrupter.as_mut() {
            for corrupt in faults.corruptions.iter().filter(|c| c.tick == tick) {
                c.send(corrupt.kind, robots, newest_epoch)?;
                self.m.corrupted.push(*corrupt);
                tracing::info!(kind = ?corrupt.kind, tick, "malformed sample published");
            }
        }
        Ok(())
    }

    /// Acts on children that ended (if any did) and starts again those whose restart is due.
    pub(super) fn supervise(&mut self, tick: u32) -> Result<(), RunError> {
        if self.swarm.child_event() {
            self.reap(tick);
        }
        self.take_remote(tick);
        self.restart_due()
    }

    /// Acts on what the link says: a lost host's robots are lost as killed local robots are,
    /// and the loss is a fault of its own; a robot that ended on its host is lost like a local
    /// one. True if anything changed.
    pub(super) fn take_remote(&mut self, tick: u32) -> bool {
        let events = self.remote.as_ref().map(Remote::poll).unwrap_or_default();
        let now = Instant::now();
        for event in &events {
            match event {
                RemoteEvent::HostLost(host) => {
                    tracing::warn!(host = %host.name, robots = host.robots.len(), tick, "host lost");
                    let record = FaultRecord {
                        target: format!("host:{}", host.name),
                        pid: host.agent_pid,
                        signal: FaultSignal::Lost,
                        tick,
                        detected_tick: Some(tick),
                        detect_ms: Some(host.detect_ms),
                        recovered_tick: None,
                    };
                    self.crew.host_lost(record, &host.robots, tick, now);
                    for &id in &host.robots {
                        self.world.mark_lost(id);
                    }
                }
                RemoteEvent::RobotEnded { id, exit } => {
                    tracing::warn!(robot = id, exit, tick, "robot on a host ended");
                    self.crew.robot_lost(*id, tick, now);
                    self.world.mark_lost(*id);
                }
            }
        }
        !events.is_empty()
    }

    /// Collects children that ended and acts on them: a robot's body is lost and its goal
    /// orphaned; a dead Analyzer or planner is restarted under the policy. Sweeps the dead
    /// nodes' shared memory. Returns true if anything ended.
    pub(super) fn reap(&mut self, tick: u32) -> bool {
        let ended = self.swarm.reap();
        if ended.is_empty() {
            return false;
        }
        let now = Instant::now();
        for (role, pid, status) in &ended {
            tracing::warn!(%role, pid, exit = describe_exit(*status), tick, "process ended");
            self.crew
                .ended(*role, status.success(), tick, now, &self.config.restart);
            if let Role::Robot(id) = *role {
                self.world.mark_lost(id);
            }
        }
        // Stale shared memory of the dead goes (and their peers hear of it) on the sweeper's
        // thread: a sweep takes tens of milliseconds and must not stall the tick.
        self.ports.sweeper.request();
        true
    }

    /// Starts again the processes whose restart backoff has passed.
    fn restart_due(&mut self) -> Result<(), RunError> {
        for role in self.crew.take_due(Instant::now()) {
            let Some((sub, args)) = self.launch.get(&role) else {
                continue;
            };
            let pid = self.swarm.spawn(role, &self.program, sub, args)?;
            self.crew.restarted(role);
            self.m.restarts += 1;
            tracing::info!(%role, pid, "restarted");
        }
        Ok(())
    }
}

//! A recorded or watched run in the lockstep (`run --record`, `--live`): the recorder process,
//! the world's truth it is sent before every frame, its answers in the tick gate, and its end.
//!
//! The recorder takes part like the Analyzer does, with one difference: a tick of a recorded
//! lockstep run waits for the recorder only to have *taken* its frame out of shared memory
//! (microseconds after its wake-up; it encodes on a thread of idle priority), never for
//! anything to be written. A watched-only run (`--live` without `--record`) and the realtime
//! clock never wait for it. If the recorder dies the run goes on unrecorded; it is not
//! restarted (what it missed cannot be had again), and `report.json` says so.

use std::ffi::OsString;
use std::time::{Duration, Instant};

use bus::{
    BusConfig, FireTruth, MAX_TRUTH_FIRES, Presence, PresenceRole, PresenceState, RECORDER_FINAL,
    RECORDER_HELLO, RecorderStatus, Wake,
};
use recorder_proc::{RecorderConfig, TypeStyle};

use super::Lockstep;
use super::crew::Liveness;
use crate::config::ClockMode;
use crate::error::RunError;
use crate::recording;
use crate::render;
use crate::report::write_atomic;
use crate::swarm::{Role, describe_exit};
use crate::wire;

/// How long the end of a run waits for the recorder to write out its backlog and close the
/// file. Its encoder runs at idle priority, so during a busy run it may fall behind by seconds.
const FINAL_WAIT: Duration = Duration::from_secs(300);

/// What the lockstep learned of the recorder.
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct RecorderSeen {
    /// The live view's port, from the recorder's hello.
    pub live_port: Option<u16>,
    /// Its newest answer.
    pub last: Option<RecorderStatus>,
    /// Its final account, if it gave one.
    pub last_final: Option<RecorderStatus>,
    /// Ticks of a recorded lockstep run it did not answer within the bound.
    pub missed_ticks: u64,
    /// How it ended, if it ended before the run did.
    pub lost: bool,
}

impl Lockstep<'_> {
    /// Starts the recorder if the run is recorded or watched and waits for its hello (it must
    /// be subscribed before the map goes out).
    pub(super) fn spawn_recorder(&mut self, bus_config: &BusConfig) -> Result<(), RunError> {
        let config = self.config;
        if !config.observed() {
            return Ok(());
        }
        let file = super::spawn::run_dir(bus_config)?.join("recorder.json");
        let scenario = self.scenario();
        let styles = |names: Vec<String>, colour: fn(usize) -> &'static str| {
            names
                .into_iter()
                .enumerate()
                .map(|(i, name)| TypeStyle {
                    name,
                    colour: colour(i).to_string(),
                })
                .collect()
        };
        let recorder_config = RecorderConfig {
            dt: scenario.dt(),
            robot_types: styles(
                scenario
                    .fleet()
                    .types
                    .iter()
                    .map(|t| t.name.clone())
                    .collect(),
                render::robot_colour,
            ),
            fire_types: styles(
                scenario
                    .fire_types()
                    .iter()
                    .map(|t| t.name.clone())
                    .collect(),
                render::fire_colour,
            ),
            metadata: recording::metadata(config),
        };
        write_atomic(
            &file,
            &serde_json::to_vec_pretty(&recorder_config).unwrap_or_default(),
        )?;
        let mut args: Vec<OsString> = vec!["--config".into(), file.into()];
        if let Some(out) = &config.record {
            args.extend(["--out".into(), out.clone().into_os_string()]);
        }
        if let Some(addr) = config.live {
            args.extend(["--live".into(), addr.to_string().into()]);
        }
        self.swarm
            .spawn(Role::Recorder, &self.program, "recorder", &args)?;
        self.await_recorder_hello()
    }

    fn await_recorder_hello(&mut self) -> Result<(), RunError> {
        let timeout = self.config.startup_timeout;
        let deadline = Instant::now() + timeout;
        loop {
            let mut hello = None;
            self.ports.inbox.recorder.drain(|s| {
                if s.flags & RECORDER_HELLO != 0 {
                    hello = Some(s);
                }
            })?;
            if let Some(s) = hello {
                self.crew.recorder_started();
                if s.live_port != 0 {
                    let port = s.live_port as u16;
                    self.m.recorder.live_port = Some(port);
                    let ip = self
                        .config
                        .live
                        .map_or("127.0.0.1".into(), |a| a.ip().to_string());
                    tracing::info!(
                        url = %format!("ws://{ip}:{port}"),
                        "live view (foxglove.websocket.v1) listening"
                    );
                }
                return Ok(());
            }
            if let Some((role, pid, status)) = self.swarm.reap().first() {
                return Err(RunError::Startup {
                    missing: 1,
                    timeout,
                    detail: format!(": {role} (pid {pid}) ended with {}", describe_exit(*status)),
                });
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero()
                || self
                    .ports
                    .waiters
                    .any
                    .wait(left.min(Duration::from_millis(200)))?
                    == Wake::Terminate
            {
                return Err(RunError::Startup {
                    missing: 1,
                    timeout,
                    detail: " (recorder)".into(),
                });
            }
        }
    }

    /// Publishes the world's truth at the start of `tick`, before its frame (observed runs
    /// only): the burning fires, the damage so far, the assignment in force.
    pub(super) fn publish_truth(&mut self, tick: u32) -> Result<(), RunError> {
        let Some(observers) = self.ports.outbox.observers.as_mut() else {
            return Ok(());
        };
        let world = &*self.world;
        let fires: Vec<FireTruth> = world
            .fires()
            .iter()
            .filter(|f| f.is_burning())
            .take(MAX_TRUTH_FIRES)
            .map(wire::fire_truth)
            .collect();
        let epoch = self.newest_epoch;
        observers.truth.send_with(
            fires.len(),
            |h| {
                h.tick = tick as u64;
                h.epoch = epoch;
                h.damage = world.damage();
                h.baseline_damage = world.baseline_damage();
                h.burning = world.burning_fires() as u32;
                h.active_robots = world.active_robots() as u32;
            },
            |i| fires[i],
        )?;
        Ok(())
    }

    /// After the gate opened `tick`: a recorded lockstep run waits for the recorder too.
    pub(super) fn open_recorder_gate(&mut self, tick: u32) {
        if self.config.record.is_some()
            && self.config.clock == ClockMode::Lockstep
            && self.crew.recorder() == Liveness::Up
        {
            self.gate.await_recorder(tick as u64);
        }
    }

    /// The recorder's answers: the newest frame it took; one that answers again after a hang
    /// is back. A recorder that is not up is not waited for.
    pub(super) fn take_recorder(&mut self, tick: u32) -> Result<(), RunError> {
        let (gate, crew, seen) = (&mut self.gate, &mut self.crew, &mut self.m.recorder);
        self.ports.inbox.recorder.drain(|s| {
            if s.flags & RECORDER_HELLO != 0 {
                return;
            }
            gate.recorder_took(s.tick);
            crew.answered(Role::Recorder, tick);
            seen.last = Some(s);
            if s.flags & RECORDER_FINAL != 0 {
                seen.last_final = Some(s);
            }
        })?;
        if self.crew.recorder() != Liveness::Up {
            self.gate.recorder_gone();
        }
        Ok(())
    }

    /// A recorder that did not take the closed tick's frame in time is counted, and hung
    /// until it answers again.
    pub(super) fn judge_recorder(&mut self, tick: u32) {
        if self.gate.recorder_missed() {
            self.m.recorder.missed_ticks += 1;
            self.crew.missed(Role::Recorder, tick, Instant::now());
        }
    }

    /// At the end of an observed run: the orchestrator's bye on `presence` (everything has
    /// been said), then the recorder's final account once its file is closed.
    pub(super) fn finish_recording(&mut self) -> Result<(), RunError> {
        let Some(observers) = self.ports.outbox.observers.as_mut() else {
            return Ok(());
        };
        observers.presence.send(Presence {
            role: PresenceRole::ORCHESTRATOR,
            state: PresenceState::BYE,
            pid: std::process::id(),
            ..Default::default()
        })?;
        let deadline = Instant::now() + FINAL_WAIT;
        let tick = self.m.ticks_done;
        while self.m.recorder.last_final.is_none() {
            if self.crew.recorder() == Liveness::Down
                || self
                    .swarm
                    .reap()
                    .iter()
                    .any(|(role, ..)| *role == Role::Recorder)
            {
                self.m.recorder.lost = true;
                break;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                tracing::warn!("the recorder did not finish in time");
                break;
            }
            if self
                .ports
                .waiters
                .any
                .wait(left.min(Duration::from_millis(100)))?
                == Wake::Terminate
            {
                break;
            }
            self.take_recorder(tick)?;
        }
        if self.crew.recorder() == Liveness::Down {
            self.m.recorder.lost = true;
        }
        Ok(())
    }
}

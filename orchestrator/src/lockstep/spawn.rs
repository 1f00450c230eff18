//! Starting the run's processes and the handshake before frame 0.
//!
//! Handshake: every process says hello once its ports are up; then the map goes out and every
//! robot builds its controller (occupancy grid) and says it is ready. Only then frame 0: no
//! process misses it, and the clock never waits for a grid being built.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use analyzer_proc::config as analyzer_config;
use bus::topics::ReportTopic;
use bus::{BusConfig, PresenceRole, PresenceState, ReportKind, Wake};

use super::Lockstep;
use crate::config::{ClockMode, PlannerChoice, RunConfig};
use crate::error::RunError;
use crate::remote::{Remote, RemoteEvent};
use crate::report::{OutputError, write_atomic};
use crate::scenario::{Objective, Scenario};
use crate::swarm::{Role, Swarm, describe_exit};
use crate::wire;

/// The run's own files (the Analyzer's and the recorder's configuration, the snapshots a
/// restarted Analyzer or planner resumes from) live in the bus root, private to this user
/// (0700), which the run removes as a whole.
pub(super) fn run_dir(bus_config: &BusConfig) -> Result<PathBuf, RunError> {
    let run_dir = bus_config.root.join("run");
    bus::run_files::ensure_dir(&run_dir).map_err(|source| OutputError {
        path: run_dir.clone(),
        source: source.into(),
    })?;
    Ok(run_dir)
}

impl Lockstep<'_> {
    /// Writes the Analyzer's configuration and starts the Analyzer, the planner (if the run
    /// has one) and every robot.
    pub(super) fn spawn(&mut self, bus_config: &BusConfig) -> Result<(), RunError> {
        let run_dir = run_dir(bus_config)?;
        let analyzer_file = run_dir.join("analyzer.json");
        let analyzer_json =
            serde_json::to_vec_pretty(&analyzer_config_for(self.scenario())?).unwrap_or_default();
        write_atomic(&analyzer_file, &analyzer_json)?;

        let has_planner = self.config.planner.has_planner();
        if self.config.planner.has_analyzer() {
            self.launch.insert(
                Role::Analyzer,
                (
                    "analyzer",
                    analyzer_args(has_planner, &analyzer_file, &run_dir),
                ),
            );
        }
        if has_planner {
            self.launch.insert(
                Role::Planner,
                ("planner", planner_args(self.config, &run_dir)),
            );
        }
        // Remote robots plan or take the nearest fire (`--planner cbba` refuses `--remote`).
        let remote_policy = if has_planner { "planner" } else { "nearest" };
        if let Some(remote) = self.remote.as_mut() {
            // The hosts first: one that does not come stops the run before anything is
            // spawned here.
            remote.join(bus_config, remote_policy, self.config.startup_timeout)?;
        }
        for (role, (sub, args)) in &self.launch {
            self.swarm.spawn(*role, &self.program, sub, args)?;
        }
        let policy = robot_policy(self.config, &analyzer_file);
        let remote = self.remote.as_ref();
        let local: Vec<_> = self
            .world
            .robots()
            .iter()
            .filter(|r| !remote.is_some_and(|x| x.is_remote(r.id)))
            .collect();
        // Consecutive ids share a process (`--robots-per-process`; remote robots are refused
        // with more than one per process, so the local ids are `0..n`).
        for group in local.chunks(self.config.robots_per_process.max(1) as usize) {
            let first = group[0].id;
            let kinds: Vec<String> = group.iter().map(|r| r.robot_type.to_string()).collect();
            let mut args: Vec<OsString> = vec![
                "--id".into(),
                first.to_string().into(),
                "--kind".into(),
                kinds.join(",").into(),
            ];
            args.extend(policy.iter().cloned());
            self.swarm
                .spawn_robots(first, group.len() as u32, &self.program, &args)?;
        }
        Ok(())
    }

    /// Waits for every hello (robots on `report`, the Analyzer and the planner on
    /// `presence`), sends the map, and waits for every robot to be ready.
    pub(super) fn handshake(&mut self) -> Result<(), RunError> {
        let n = self.robots();
        let timeout = self.config.startup_timeout;
        let inbox = self.ports.inbox;
        let waiter = &self.ports.waiters.any;
        let mut analyzer_up = !self.config.planner.has_analyzer();
        let mut planner_up = !self.config.planner.has_planner();
        let mut hello = vec![false; n];
        let remote = self.remote.as_ref();
        await_robots(
            waiter,
            &inbox.reports,
            self.swarm,
            &mut hello,
            ReportKind::HELLO,
            timeout,
            || {
                check_remote(remote)?;
                inbox.presence.drain(|p| match (p.role, p.state) {
                    (PresenceRole::ANALYZER, PresenceState::HELLO) => analyzer_up = true,
                    (PresenceRole::PLANNER, PresenceState::HELLO) => planner_up = true,
                    // A process that leaves before the clock starts is reaped below.
                    (PresenceRole::ANALYZER | PresenceRole::PLANNER, PresenceState::BYE) => {}
                    // The port's validation rejected and counted any other role or state.
                    (PresenceRole(_), PresenceState(_)) => {}
                })?;
                Ok(match (analyzer_up, planner_up) {
                    (false, _) => Some("analyzer"),
                    (_, false) => Some("planner"),
                    _ => None,
                })
            },
        )?;
        self.ports
            .outbox
            .map
            .send(wire::world_map(self.scenario()))?;
        let mut ready = vec![false; n];
        await_robots(
            &self.ports.waiters.any,
            &inbox.reports,
            self.swarm,
            &mut ready,
            ReportKind::READY,
            timeout,
            || check_remote(remote).map(|()| None),
        )
    }
}

/// During start-up a lost host (or a robot that ended on one) fails the run.
fn check_remote(remote: Option<&Remote>) -> Result<(), RunError> {
    match remote.map(Remote::poll).unwrap_or_default().first() {
        Some(RemoteEvent::HostLost(host)) => Err(RunError::LostAtStartup(format!(
            "host `{}` (agent pid {}) was lost",
            host.name, host.agent_pid
        ))),
        Some(RemoteEvent::RobotEnded { id, exit }) => Err(RunError::LostAtStartup(format!(
            "robot:{id} ended on its host with {exit}"
        ))),
        None => Ok(()),
    }
}

/// The robots' policy on their command line: the planner's orders, the nearest fire, or CBBA
/// with the allocation model (the Analyzer's configuration file, which a CBBA run writes for
/// the robots) and the communication settings.
fn robot_policy(config: &RunConfig, model: &Path) -> Vec<OsString> {
    let policy = match config.planner {
        PlannerChoice::Cbba => "cbba",
        p if p.has_planner() => "planner",
        _ => "nearest",
    };
    let mut args: Vec<OsString> = vec!["--policy".into(), policy.into()];
    if config.planner == PlannerChoice::Cbba {
        args.extend(["--model".into(), model.into()]);
        if let Some(r) = config.cbba.comm_range {
            args.extend(["--comm-range".into(), r.to_string().into()]);
        }
        args.extend(["--learning".into(), config.cbba.learning.name().into()]);
    }
    args
}

/// The Analyzer's command line: its configuration file and where it keeps its snapshot.
fn analyzer_args(has_planner: bool, config_file: &Path, run_dir: &Path) -> Vec<OsString> {
    let mut args: Vec<OsString> = vec![
        "--config".into(),
        config_file.into(),
        "--snapshot-file".into(),
        run_dir.join("analyzer.snapshot").into(),
    ];
    if !has_planner {
        args.push("--no-planning".into());
    }
    args
}

/// The planner's command line: its policy, seed, iterations (it stops on iterations, not on
/// time: in lockstep it gets no wall-time cap, so that the machine's load cannot change an
/// answer) and where it keeps its memory.
fn planner_args(config: &RunConfig, run_dir: &Path) -> Vec<OsString> {
    let iterations = config.planner_iterations.max(1);
    let mut args: Vec<OsString> = vec![
        "--policy".into(),
        config.planner.name().into(),
        "--seed".into(),
        config.scenario.seed().to_string().into(),
        "--iterations".into(),
        iterations.to_string().into(),
        "--stall-iterations".into(),
        iterations.div_ceil(2).to_string().into(),
        "--memory-file".into(),
        run_dir.join("planner-memory.json").into(),
    ];
    if config.clock == ClockMode::Lockstep {
        args.extend(["--time-cap-ms".into(), "0".into()]);
    }
    if let Some(dir) = &config.planner_problems {
        args.extend(["--problem-dir".into(), dir.into()]);
    }
    args
}

/// The Analyzer's configuration for a scenario: what it is told (dangers, crews, the priors
/// and not the true qualities, the suppression model, the planning settings).
pub fn analyzer_config_for(
    scenario: &Scenario,
) -> Result<analyzer_config::AnalyzerConfig, RunError> {
    let planning = scenario.planning();
    let text = serde_json::json!({
        "epoch_ticks": planning.epoch_ticks,
        "budget": planning.budget,
        "objective": match planning.objective {
            Objective::Saturating => "saturating",
            Objective::Additive => "additive",
        },
        "fire_types": scenario.fire_types().iter().map(|f| serde_json::json!({
            "name": f.name, "danger": f.danger, "crews": f.crews, "growth": f.growth,
        })).collect::<Vec<_>>(),
        "robot_types": scenario.fleet().types.iter().map(|t| serde_json::json!({
            "name": t.name, "prior": t.prior,
        })).collect::<Vec<_>>(),
        "suppression": {
            "step": scenario.suppression().step,
            "out_below": scenario.suppression().out_below,
        },
    });
    // Defaults fill the Analyzer's own tuning; the configuration is validated like a file.
    let config: analyzer_config::AnalyzerConfig =
        serde_json::from_value(text).map_err(|e| RunError::AnalyzerConfig(e.to_string()))?;
    config
        .validate()
        .map_err(|e| RunError::AnalyzerConfig(e.to_string()))?;
    Ok(config)
}

/// Waits until every robot has sent a report of `kind` and `others` (asked after every
/// wake-up) says the other processes are there too. Fails when the timeout passes, on a
/// termination signal, or when a child ends during start-up.
fn await_robots(
    waiter: &bus::Waiter<'_, '_>,
    reports: &bus::Subscriber<ReportTopic>,
    swarm: &mut Swarm,
    seen: &mut [bool],
    kind: ReportKind,
    timeout: Duration,
    mut others: impl FnMut() -> Result<Option<&'static str>, RunError>,
) -> Result<(), RunError> {
    let deadline = Instant::now() + timeout;
    let mut waiting = seen.iter().filter(|s| !**s).count();
    let mut others_missing = others()?;
    loop {
        reports.drain(|r| {
            if r.kind == kind && !std::mem::replace(&mut seen[r.meta.sender as usize], true) {
                waiting -= 1;
            }
        })?;
        if let Some((role, pid, status)) = swarm.reap().first() {
            return Err(RunError::Startup {
                missing: waiting + usize::from(others_missing.is_some()),
                timeout,
                detail: format!(": {role} (pid {pid}) ended with {}", describe_exit(*status)),
            });
        }
        if waiting == 0 && others_missing.is_none() {
            return Ok(());
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() || waiter.wait(left.min(Duration::from_millis(200)))? == Wake::Terminate {
            let mut names: Vec<String> = seen
                .iter()
                .enumerate()
                .filter(|(_, s)| !**s)
                .take(5)
                .map(|(i, _)| format!("robot:{i}"))
                .collect();
            names.extend(others_missing.map(String::from));
            return Err(RunError::Startup {
                missing: waiting + usize::from(others_missing.is_some()),
                timeout,
                detail: format!(" ({} …)", names.join(", ")),
            });
        }
        others_missing = others()?;
    }
}

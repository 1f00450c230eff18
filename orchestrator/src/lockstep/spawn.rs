//! Starting the run's processes and the handshake before frame 0.
//!
//! Handshake: every process says hello once its ports are up; then the map goes out and every
//! robot builds its controller (occupancy grid) and says it is ready. Only then frame 0: no
//! process misses it, and the clock never waits for a grid being built.

use std::ffi::OsString;
use std::path::Path;
use std::time::{Duration, Instant};

use analyzer_proc::config as analyzer_config;
use bus::topics::ReportTopic;
use bus::{BusConfig, PresenceRole, PresenceState, ReportKind, Wake};

use super::Lockstep;
use crate::config::RunConfig;
use crate::error::RunError;
use crate::report::{OutputError, write_atomic};
use crate::scenario::{Objective, Scenario};
use crate::swarm::{Role, Swarm, describe_exit};
use crate::wire;

impl Lockstep<'_> {
    /// Writes the Analyzer's configuration and starts the Analyzer, the planner (if the run
    /// has one) and every robot.
    pub(super) fn spawn(&mut self, bus_config: &BusConfig) -> Result<(), RunError> {
        // The run's own files (the Analyzer's configuration, the snapshots a restarted
        // Analyzer or planner resumes from) live in the bus root, which the run removes as a
        // whole.
        let run_dir = bus_config.root.join("run");
        std::fs::create_dir_all(&run_dir).map_err(|source| OutputError {
            path: run_dir.clone(),
            source,
        })?;
        let analyzer_file = run_dir.join("analyzer.json");
        let analyzer_json =
            serde_json::to_vec_pretty(&analyzer_config_for(self.scenario())?).unwrap_or_default();
        write_atomic(&analyzer_file, &analyzer_json)?;

        let has_planner = self.config.planner.has_planner();
        self.launch.insert(
            Role::Analyzer,
            (
                "analyzer",
                analyzer_args(has_planner, &analyzer_file, &run_dir),
            ),
        );
        if has_planner {
            self.launch.insert(
                Role::Planner,
                ("planner", planner_args(self.config, &run_dir)),
            );
        }
        for (role, (sub, args)) in &self.launch {
            self.swarm.spawn(*role, &self.program, sub, args)?;
        }
        let robot_policy = if has_planner { "planner" } else { "nearest" };
        for robot in self.world.robots() {
            let args: Vec<OsString> = vec![
                "--id".into(),
                robot.id.to_string().into(),
                "--kind".into(),
                robot.robot_type.to_string().into(),
                "--policy".into(),
                robot_policy.into(),
            ];
            self.swarm
                .spawn(Role::Robot(robot.id), &self.program, "robot", &args)?;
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
        let mut analyzer_up = false;
        let mut planner_up = !self.config.planner.has_planner();
        let mut hello = vec![false; n];
        await_robots(
            waiter,
            &inbox.reports,
            self.swarm,
            &mut hello,
            ReportKind::HELLO,
            timeout,
            || {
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
            || Ok(None),
        )
    }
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
/// time) and where it keeps its memory.
fn planner_args(config: &RunConfig, run_dir: &Path) -> Vec<OsString> {
    let iterations = config.planner_iterations.max(1);
    vec![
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
    ]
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

//! What a recording says about its run: the MCAP metadata record `run` (the scenario's text,
//! its seed, every run option, the program version), written from a run's configuration, and
//! the configuration rebuilt from it (`replay --check` runs it again).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use clap::ValueEnum;
use serde::{Deserialize, Serialize};

use crate::config::{
    CbbaLearning, CbbaOptions, ClockMode, PlannerChoice, PlanningScheduling, RobotScheduling,
    RunConfig, limits,
};
use crate::faults::{Corrupt, Fault, FaultPlan, Restart, RestartPolicy, Resume, RunShape};
use crate::scenario::Scenario;

/// The program's version, recorded with every run.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Every option of a run, as text a later program version can read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOptions {
    /// Where the scenario came from (its text is the record's `scenario`).
    pub scenario_origin: String,
    /// `--robots`, if given.
    pub robots: Option<u32>,
    /// `--ticks`, if given.
    pub ticks: Option<u32>,
    /// `--seed`, if given.
    pub seed: Option<u64>,
    /// `--clock`.
    pub clock: String,
    /// `--planner`.
    pub planner: String,
    /// `--planner-iterations`.
    pub planner_iterations: u64,
    /// `--tick-timeout-ms`.
    pub tick_timeout_ms: u64,
    /// `--startup-timeout-s`.
    pub startup_timeout_s: u64,
    /// `--restart`.
    pub restart: String,
    /// `--max-restarts`.
    pub max_restarts: u32,
    /// `--restart-backoff-ms`.
    pub restart_backoff_ms: u64,
    /// Every fault (`--kill`, and those `--chaos` drew), as `TARGET@TICK:SIGNAL`.
    pub kill: Vec<String>,
    /// `--resume`.
    pub resume: Vec<String>,
    /// `--corrupt`.
    pub corrupt: Vec<String>,
    /// `--robot-scheduling` (absent in recordings made before it existed: the default).
    #[serde(default = "default_scheduling")]
    pub robot_scheduling: String,
    /// `--planning-scheduling` (absent in recordings made before it existed: `normal`).
    #[serde(default = "default_planning_scheduling")]
    pub planning_scheduling: String,
    /// `--robots-per-process` (absent in recordings made before it existed: 1).
    #[serde(default = "one")]
    pub robots_per_process: u32,
    /// `--comm-range` (CBBA), metres.
    #[serde(default)]
    pub comm_range: Option<f64>,
    /// `--cbba-learning`.
    #[serde(default = "default_learning")]
    pub cbba_learning: String,
}

fn one() -> u32 {
    1
}

fn default_scheduling() -> String {
    name(RobotScheduling::Batch)
}

fn default_planning_scheduling() -> String {
    name(PlanningScheduling::Normal)
}

fn default_learning() -> String {
    CbbaLearning::default().name().to_string()
}

/// A recording's metadata that does not make a run.
#[derive(Debug, thiserror::Error)]
pub enum MetadataError {
    /// A key is missing.
    #[error("metadata record `run` has no `{0}`")]
    Missing(&'static str),
    /// A value does not parse.
    #[error("metadata record `run`, `{key}`: {reason}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// Why.
        reason: String,
    },
}

fn name<T: ValueEnum>(v: T) -> String {
    v.to_possible_value()
        .map(|p| p.get_name().to_string())
        .unwrap_or_default()
}

impl RunOptions {
    /// The options of `config`.
    pub fn of(config: &RunConfig) -> Self {
        let (robots, ticks, seed) = config.scenario.overrides();
        Self {
            scenario_origin: config.scenario.origin().to_string(),
            robots,
            ticks,
            seed,
            clock: config.clock.name().to_string(),
            planner: config.planner.name().to_string(),
            planner_iterations: config.planner_iterations,
            tick_timeout_ms: config.tick_timeout.as_millis() as u64,
            startup_timeout_s: config.startup_timeout.as_secs(),
            restart: name(config.restart.policy),
            max_restarts: config.restart.max_restarts,
            restart_backoff_ms: config.restart.backoff.as_millis() as u64,
            kill: config.faults.faults.iter().map(Fault::to_string).collect(),
            resume: config
                .faults
                .resumes
                .iter()
                .map(Resume::to_string)
                .collect(),
            corrupt: config
                .faults
                .corruptions
                .iter()
                .map(Corrupt::to_string)
                .collect(),
            robot_scheduling: name(config.robot_scheduling),
            planning_scheduling: name(config.planning_scheduling),
            robots_per_process: config.robots_per_process,
            comm_range: config.cbba.comm_range,
            cbba_learning: config.cbba.learning.name().to_string(),
        }
    }
}

/// The metadata record `run` of `config`'s recording.
pub fn metadata(config: &RunConfig) -> BTreeMap<String, String> {
    let options = serde_json::to_string(&RunOptions::of(config)).unwrap_or_default();
    BTreeMap::from([
        ("scenario".into(), config.scenario.source().to_string()),
        ("scenario_name".into(), config.scenario.name().to_string()),
        ("seed".into(), config.scenario.seed().to_string()),
        ("options".into(), options),
        ("program".into(), "swarm orchestrator".into()),
        ("version".into(), VERSION.into()),
    ])
}

/// The configuration of the recorded run, to run it again with outputs in `out_dir` and the
/// children started from `exe`.
pub fn config_from_metadata(
    meta: &BTreeMap<String, String>,
    exe: PathBuf,
    out_dir: PathBuf,
) -> Result<RunConfig, MetadataError> {
    let get = |key: &'static str| meta.get(key).ok_or(MetadataError::Missing(key));
    let invalid = |key: &'static str| {
        move |e: &dyn std::fmt::Display| MetadataError::Invalid {
            key,
            reason: e.to_string(),
        }
    };
    let o: RunOptions =
        serde_json::from_str(get("options")?).map_err(|e| invalid("options")(&e))?;
    let scenario = Scenario::from_toml(get("scenario")?, &o.scenario_origin)
        .and_then(|s| s.with_overrides(o.robots, o.ticks, o.seed))
        .map_err(|e| invalid("scenario")(&e))?;
    let faults = FaultPlan {
        faults: parse_all("options.kill", &o.kill)?,
        resumes: parse_all("options.resume", &o.resume)?,
        corruptions: parse_all("options.corrupt", &o.corrupt)?,
    };
    fn value(key: &'static str, text: &str) -> impl FnOnce(String) -> MetadataError {
        let text = text.to_string();
        move |e| MetadataError::Invalid {
            key,
            reason: format!("`{text}`: {e}"),
        }
    }
    // The same bounds as on the command line: a recording is input too, and an hour-long
    // timeout or a million restarts from a forged file must not reach the clock.
    within(
        "options.planner_iterations",
        o.planner_iterations,
        1,
        limits::PLANNER_ITERATIONS,
    )?;
    within(
        "options.tick_timeout_ms",
        o.tick_timeout_ms,
        1,
        limits::TICK_TIMEOUT_MS,
    )?;
    within(
        "options.startup_timeout_s",
        o.startup_timeout_s,
        1,
        limits::STARTUP_TIMEOUT_S,
    )?;
    within(
        "options.max_restarts",
        u64::from(o.max_restarts),
        0,
        u64::from(limits::MAX_RESTARTS),
    )?;
    within(
        "options.restart_backoff_ms",
        o.restart_backoff_ms,
        0,
        limits::RESTART_BACKOFF_MS,
    )?;
    let planner =
        PlannerChoice::from_str(&o.planner, false).map_err(value("options.planner", &o.planner))?;
    crate::config::check_hosting(scenario.fleet().count, o.robots_per_process, planner, false)
        .map_err(|reason| MetadataError::Invalid {
            key: "options.robots_per_process",
            reason,
        })?;
    faults
        .check_run(RunShape {
            ticks: scenario.ticks(),
            robots: scenario.fleet().count,
            has_planner: planner.has_planner(),
            has_analyzer: planner.has_analyzer(),
        })
        .map_err(|reason| MetadataError::Invalid {
            key: "options.kill",
            reason,
        })?;
    if let Some(range) = o.comm_range {
        CbbaOptions::check_comm_range(range).map_err(|reason| MetadataError::Invalid {
            key: "options.comm_range",
            reason,
        })?;
    }
    let cbba = CbbaOptions {
        comm_range: o.comm_range,
        learning: CbbaLearning::from_str(&o.cbba_learning, false)
            .map_err(value("options.cbba_learning", &o.cbba_learning))?,
    };
    Ok(RunConfig {
        scenario,
        out_dir,
        clock: ClockMode::from_str(&o.clock, false).map_err(value("options.clock", &o.clock))?,
        planner,
        planner_iterations: o.planner_iterations,
        tick_timeout: Duration::from_millis(o.tick_timeout_ms),
        startup_timeout: Duration::from_secs(o.startup_timeout_s),
        exe,
        progress: false,
        faults,
        restart: Restart {
            policy: RestartPolicy::from_str(&o.restart, false)
                .map_err(value("options.restart", &o.restart))?,
            max_restarts: o.max_restarts,
            backoff: Duration::from_millis(o.restart_backoff_ms),
        },
        // A run with robots on other hosts is run again all on this one: its timeline is the
        // all-local run's, byte for byte.
        remote: None,
        robot_scheduling: RobotScheduling::from_str(&o.robot_scheduling, false)
            .map_err(value("options.robot_scheduling", &o.robot_scheduling))?,
        planning_scheduling: PlanningScheduling::from_str(&o.planning_scheduling, false)
            .map_err(value("options.planning_scheduling", &o.planning_scheduling))?,
        robots_per_process: o.robots_per_process,
        record: None,
        live: None,
        cbba,
        planner_problems: None,
    })
}

/// `value` of `key` in `min..=max`.
fn within(key: &'static str, value: u64, min: u64, max: u64) -> Result<(), MetadataError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(MetadataError::Invalid {
            key,
            reason: format!("{value} is not in {min}..={max}"),
        })
    }
}

fn parse_all<T: std::str::FromStr>(
    key: &'static str,
    list: &[String],
) -> Result<Vec<T>, MetadataError>
where
    T::Err: std::fmt::Display,
{
    list.iter()
        .map(|s| {
            s.parse().map_err(|e: T::Err| MetadataError::Invalid {
                key,
                reason: e.to_string(),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_configuration_survives_its_metadata() {
        let scenario = Scenario::paper()
            .unwrap()
            .with_overrides(Some(30), None, Some(99))
            .unwrap();
        let config = RunConfig {
            scenario,
            out_dir: "a".into(),
            clock: ClockMode::Lockstep,
            planner: PlannerChoice::Greedy,
            planner_iterations: 7,
            tick_timeout: Duration::from_millis(300),
            startup_timeout: Duration::from_secs(9),
            exe: "x".into(),
            progress: true,
            faults: FaultPlan {
                faults: vec!["robot:3@10:STOP".parse().unwrap()],
                resumes: vec!["robot:3@20".parse().unwrap()],
                corruptions: vec!["stale-assignment@5".parse().unwrap()],
            },
            restart: Restart {
                policy: RestartPolicy::Always,
                max_restarts: 2,
                backoff: Duration::from_millis(40),
            },
            remote: None,
            robot_scheduling: RobotScheduling::Normal,
            planning_scheduling: PlanningScheduling::Idle,
            robots_per_process: 1,
            record: Some("r.mcap".into()),
            live: None,
            cbba: CbbaOptions {
                comm_range: Some(25.0),
                learning: CbbaLearning::Kind,
            },
            planner_problems: None,
        };
        let meta = metadata(&config);
        assert_eq!(meta["seed"], "99");
        assert_eq!(meta["version"], VERSION);
        let back = config_from_metadata(&meta, "x".into(), "b".into()).unwrap();
        assert_eq!(back.scenario, config.scenario);
        assert_eq!(RunOptions::of(&back), RunOptions::of(&config));
        let mut forged = meta.clone();
        let options = forged["options"].replace(
            "\"tick_timeout_ms\":300",
            "\"tick_timeout_ms\":18446744073709551615",
        );
        assert_ne!(options, forged["options"]);
        forged.insert("options".into(), options);
        assert!(matches!(
            config_from_metadata(&forged, "x".into(), "b".into()),
            Err(MetadataError::Invalid {
                key: "options.tick_timeout_ms",
                ..
            })
        ));
        let mut broken = meta.clone();
        broken.remove("scenario");
        assert!(matches!(
            config_from_metadata(&broken, "x".into(), "b".into()),
            Err(MetadataError::Missing("scenario"))
        ));
    }
}

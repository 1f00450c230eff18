//! Fault injection and the restart policy: what the user asks to break, and when.
//!
//! `--kill TARGET@TICK[:SIGNAL]` (TARGET `robot:<id>`, `analyzer` or `planner`; SIGNAL `KILL`,
//! `TERM` or `STOP`), `--resume TARGET@TICK` (SIGCONT), `--chaos FRACTION` (that fraction of
//! the robots SIGKILLed at seeded random ticks).

use std::fmt;
use std::str::FromStr;
use std::time::Duration;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::swarm::Role;

/// A signal the orchestrator sends to inject a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "UPPERCASE")]
pub enum FaultSignal {
    /// SIGKILL: the process dies at once, leaving its shared memory behind.
    Kill,
    /// SIGTERM: the process is asked to leave (it does, cleanly).
    Term,
    /// SIGSTOP: the process hangs until SIGCONT.
    Stop,
}

impl FaultSignal {
    /// The signal number.
    pub fn number(self) -> i32 {
        match self {
            FaultSignal::Kill => libc::SIGKILL,
            FaultSignal::Term => libc::SIGTERM,
            FaultSignal::Stop => libc::SIGSTOP,
        }
    }
}

impl fmt::Display for FaultSignal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FaultSignal::Kill => "KILL",
            FaultSignal::Term => "TERM",
            FaultSignal::Stop => "STOP",
        })
    }
}

/// A command-line fault or resume that does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "`{given}`: {reason} (expected TARGET@TICK[:SIGNAL], TARGET = robot:<id> | analyzer | planner | orchestrator, SIGNAL = KILL | TERM | STOP)"
)]
pub struct FaultParseError {
    /// What was given.
    pub given: String,
    /// What is wrong with it.
    pub reason: String,
}

fn parse_target(text: &str) -> Result<Role, String> {
    match text {
        "analyzer" => Ok(Role::Analyzer),
        "planner" => Ok(Role::Planner),
        "orchestrator" => Ok(Role::Orchestrator),
        _ => match text.strip_prefix("robot:") {
            Some(id) => id
                .parse()
                .map(Role::Robot)
                .map_err(|_| format!("robot id `{id}` is not a number")),
            None => Err(format!("unknown target `{text}`")),
        },
    }
}

/// One fault to inject: `signal` to `target` at the start of `tick`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fault {
    /// Which process.
    pub target: Role,
    /// At the start of this tick.
    pub tick: u32,
    /// Which signal.
    pub signal: FaultSignal,
}

impl FromStr for Fault {
    type Err = FaultParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |reason: String| FaultParseError {
            given: s.to_string(),
            reason,
        };
        let (target, rest) = s.split_once('@').ok_or_else(|| err("no `@TICK`".into()))?;
        let (tick, signal) = match rest.split_once(':') {
            Some((tick, signal)) => (tick, Some(signal)),
            None => (rest, None),
        };
        let signal = match signal.map(str::to_ascii_uppercase).as_deref() {
            None | Some("KILL") | Some("SIGKILL") => FaultSignal::Kill,
            Some("TERM") | Some("SIGTERM") => FaultSignal::Term,
            Some("STOP") | Some("SIGSTOP") => FaultSignal::Stop,
            Some(other) => return Err(err(format!("unknown signal `{other}`"))),
        };
        Ok(Fault {
            target: parse_target(target).map_err(err)?,
            tick: tick
                .parse()
                .map_err(|_| err(format!("tick `{tick}` is not a number")))?,
            signal,
        })
    }
}

/// SIGCONT to `target` at the start of `tick`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resume {
    /// Which process.
    pub target: Role,
    /// At the start of this tick.
    pub tick: u32,
}

impl FromStr for Resume {
    type Err = FaultParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |reason: String| FaultParseError {
            given: s.to_string(),
            reason,
        };
        let (target, tick) = s.split_once('@').ok_or_else(|| err("no `@TICK`".into()))?;
        Ok(Resume {
            target: parse_target(target).map_err(err)?,
            tick: tick
                .parse()
                .map_err(|_| err(format!("tick `{tick}` is not a number")))?,
        })
    }
}

/// When a dead Analyzer or planner is started again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Never: the run goes on without it (robots keep their last assignment).
    Never,
    /// When it ended by a signal or with a non-zero status.
    OnFailure,
    /// Whenever it ended before the run did.
    Always,
}

/// The restart settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Restart {
    /// Policy.
    pub policy: RestartPolicy,
    /// Restarts allowed per process over the run.
    pub max_restarts: u32,
    /// Wait before the first restart; doubled for each further one.
    pub backoff: Duration,
}

impl Restart {
    /// Whether a process that ended with `success` and has been restarted `done` times is
    /// started again, and after how long.
    pub fn decide(&self, success: bool, done: u32) -> Option<Duration> {
        let wanted = match self.policy {
            RestartPolicy::Never => false,
            RestartPolicy::OnFailure => !success,
            RestartPolicy::Always => true,
        };
        (wanted && done < self.max_restarts).then(|| self.backoff.saturating_mul(1 << done.min(16)))
    }
}

/// A malformed sample the orchestrator publishes, as a buggy or hostile process would.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Corruption {
    /// A problem whose candidates carry a NaN effect (the planner must reject it whole).
    Problem,
    /// An assignment whose orders name goals that do not exist.
    Assignment,
    /// A well-formed assignment of an epoch older than the one in force.
    StaleAssignment,
    /// A robot report with a NaN velocity.
    Report,
}

/// `--corrupt KIND@TICK`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Corrupt {
    /// What to send.
    pub kind: Corruption,
    /// At the start of this tick.
    pub tick: u32,
}

impl FromStr for Corrupt {
    type Err = FaultParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |reason: String| FaultParseError {
            given: s.to_string(),
            reason,
        };
        let (kind, tick) = s.split_once('@').ok_or_else(|| err("no `@TICK`".into()))?;
        let kind = match kind {
            "problem" => Corruption::Problem,
            "assignment" => Corruption::Assignment,
            "stale-assignment" => Corruption::StaleAssignment,
            "report" => Corruption::Report,
            other => {
                return Err(err(format!(
                    "unknown sample `{other}` (problem, assignment, stale-assignment, report)"
                )));
            }
        };
        Ok(Corrupt {
            kind,
            tick: tick
                .parse()
                .map_err(|_| err(format!("tick `{tick}` is not a number")))?,
        })
    }
}

/// Everything to inject in one run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultPlan {
    /// Signals to send, by tick.
    pub faults: Vec<Fault>,
    /// SIGCONTs to send, by tick.
    pub resumes: Vec<Resume>,
    /// Malformed samples to publish, by tick.
    pub corruptions: Vec<Corrupt>,
}

impl FaultPlan {
    /// The middle 80 % of a run of `ticks`: where `--chaos` kills by default.
    pub fn chaos_window(ticks: u32) -> std::ops::Range<u32> {
        ticks / 10..(ticks * 9 / 10).max(ticks / 10 + 1)
    }

    /// The plan with `--chaos FRACTION` added: `round(fraction × robots)` distinct robots, each
    /// SIGKILLed at a tick drawn uniformly from `window`, from a stream seeded by the scenario
    /// seed (the same seed kills the same robots at the same ticks).
    pub fn with_chaos(
        mut self,
        fraction: f64,
        robots: u32,
        window: std::ops::Range<u32>,
        seed: u64,
    ) -> Self {
        let k = ((fraction.clamp(0.0, 1.0) * robots as f64).round() as u32).min(robots);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xC4A0_5EED);
        let mut ids: Vec<u32> = (0..robots).collect();
        // Partial Fisher–Yates: the first k are a uniform sample.
        for i in 0..k as usize {
            let j = rng.random_range(i..ids.len());
            ids.swap(i, j);
        }
        let window = window.start..window.end.max(window.start + 1);
        for &id in &ids[..k as usize] {
            let tick = rng.random_range(window.clone());
            self.faults.push(Fault {
                target: Role::Robot(id),
                tick,
                signal: FaultSignal::Kill,
            });
        }
        self.faults.sort_by_key(|f| (f.tick, f.target));
        self
    }

    /// Checks targets against the run: robot ids exist, a planner exists if one is targeted.
    pub fn check(&self, robots: u32, has_planner: bool) -> Result<(), String> {
        let targets = self
            .faults
            .iter()
            .map(|f| f.target)
            .chain(self.resumes.iter().map(|r| r.target));
        for t in targets {
            match t {
                Role::Robot(id) if id >= robots => {
                    return Err(format!(
                        "robot:{id} does not exist (the run has {robots} robots)"
                    ));
                }
                Role::Planner if !has_planner => {
                    return Err("planner targeted, but the run has none (--planner nearest)".into());
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// One injected fault and what the runtime did about it, for `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    /// `robot:<id>`, `analyzer` or `planner`.
    pub target: String,
    /// Process id that got the signal.
    pub pid: u32,
    /// Signal sent.
    pub signal: FaultSignal,
    /// Tick at whose start it was sent.
    pub tick: u32,
    /// Tick at which the orchestrator noticed (the process's exit, or its missed answer).
    pub detected_tick: Option<u32>,
    /// Wall time from the signal to the detection, milliseconds.
    pub detect_ms: Option<f64>,
    /// Tick at which the work was back in hand: the first assignment after a dead robot's loss
    /// was known, a restarted process's hello, a resumed robot's first answer.
    pub recovered_tick: Option<u32>,
}

impl FaultRecord {
    /// `signal` sent to `target` (process `pid`) at the start of `tick`; nothing seen of it yet.
    pub fn sent(target: Role, pid: u32, signal: FaultSignal, tick: u32) -> Self {
        Self {
            target: target.to_string(),
            pid,
            signal,
            tick,
            detected_tick: None,
            detect_ms: None,
            recovered_tick: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse_with_and_without_signal() {
        assert_eq!(
            "robot:7@300".parse::<Fault>().unwrap(),
            Fault {
                target: Role::Robot(7),
                tick: 300,
                signal: FaultSignal::Kill
            }
        );
        assert_eq!(
            "analyzer@5:TERM".parse::<Fault>().unwrap().signal,
            FaultSignal::Term
        );
        assert_eq!(
            "planner@9:stop".parse::<Fault>().unwrap().target,
            Role::Planner
        );
        assert_eq!(
            "robot:2@40".parse::<Resume>().unwrap(),
            Resume {
                target: Role::Robot(2),
                tick: 40
            }
        );
        for bad in [
            "robot:x@3",
            "robot:3",
            "robot:3@y",
            "drone@3",
            "robot:1@3:HUP",
        ] {
            let e = bad.parse::<Fault>().unwrap_err();
            assert_eq!(e.given, bad);
        }
    }

    #[test]
    fn corruptions_parse() {
        assert_eq!(
            "stale-assignment@12".parse::<Corrupt>().unwrap(),
            Corrupt {
                kind: Corruption::StaleAssignment,
                tick: 12
            }
        );
        assert!("frame@1".parse::<Corrupt>().is_err());
        assert!("report@x".parse::<Corrupt>().is_err());
    }

    #[test]
    fn chaos_is_seeded_distinct_and_inside_the_run() {
        let a = FaultPlan::default().with_chaos(0.3, 100, FaultPlan::chaos_window(2000), 7);
        let b = FaultPlan::default().with_chaos(0.3, 100, FaultPlan::chaos_window(2000), 7);
        let c = FaultPlan::default().with_chaos(0.3, 100, FaultPlan::chaos_window(2000), 8);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.faults.len(), 30);
        let mut ids: Vec<Role> = a.faults.iter().map(|f| f.target).collect();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), 30);
        assert!(a.faults.iter().all(|f| (200..1800).contains(&f.tick)));
    }

    #[test]
    fn restarts_follow_the_policy_with_backoff() {
        let r = Restart {
            policy: RestartPolicy::OnFailure,
            max_restarts: 2,
            backoff: Duration::from_millis(10),
        };
        assert_eq!(r.decide(false, 0), Some(Duration::from_millis(10)));
        assert_eq!(r.decide(false, 1), Some(Duration::from_millis(20)));
        assert_eq!(r.decide(false, 2), None);
        assert_eq!(r.decide(true, 0), None);
        let always = Restart {
            policy: RestartPolicy::Always,
            ..r
        };
        assert!(always.decide(true, 0).is_some());
        let never = Restart {
            policy: RestartPolicy::Never,
            ..r
        };
        assert_eq!(never.decide(false, 0), None);
    }

    #[test]
    fn targets_are_checked_against_the_run() {
        let plan = FaultPlan {
            faults: vec!["robot:5@1".parse().unwrap()],
            ..Default::default()
        };
        assert!(plan.check(5, true).is_err());
        assert!(plan.check(6, true).is_ok());
        let plan = FaultPlan {
            faults: vec!["planner@1".parse().unwrap()],
            ..Default::default()
        };
        assert!(plan.check(6, false).is_err());
    }
}

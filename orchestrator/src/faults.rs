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
    /// Not injected: a host found lost (its link closed or its lease ran out).
    Lost,
}

impl FaultSignal {
    /// The signal number.
    pub fn number(self) -> i32 {
        match self {
            FaultSignal::Kill => libc::SIGKILL,
            FaultSignal::Term => libc::SIGTERM,
            FaultSignal::Stop => libc::SIGSTOP,
            // Nothing is sent for a loss; signal 0 only probes.
            FaultSignal::Lost => 0,
        }
    }
}

impl fmt::Display for FaultSignal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FaultSignal::Kill => "KILL",
            FaultSignal::Term => "TERM",
            FaultSignal::Stop => "STOP",
            FaultSignal::Lost => "LOST",
        })
    }
}

/// A command-line fault or resume that does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "`{given}`: {reason} (expected TARGET@TICK[:SIGNAL], TARGET = robot:<id> | analyzer | planner | recorder | orchestrator, SIGNAL = KILL | TERM | STOP)"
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
        "recorder" => Ok(Role::Recorder),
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

/// The command-line form (`robot:3@100:KILL`), which parses back to the same fault.
impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}:{}", self.target, self.tick, self.signal)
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

/// The command-line form (`robot:3@120`).
impl fmt::Display for Resume {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}", self.target, self.tick)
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
    /// A well-formed assignment of an epoch far beyond the run's clock.
    FutureAssignment,
    /// A well-formed problem of an epoch far beyond the run's clock.
    FutureProblem,
    /// A well-formed assignment of the next epoch whose orders name a goal it does not
    /// carry (its goal count does not match the orders).
    MismatchedAssignment,
    /// A robot report with a NaN velocity.
    Report,
}

impl Corruption {
    /// The command-line names, both ways.
    const NAMES: [(&'static str, Corruption); 7] = [
        ("problem", Corruption::Problem),
        ("assignment", Corruption::Assignment),
        ("stale-assignment", Corruption::StaleAssignment),
        ("future-assignment", Corruption::FutureAssignment),
        ("mismatched-assignment", Corruption::MismatchedAssignment),
        ("future-problem", Corruption::FutureProblem),
        ("report", Corruption::Report),
    ];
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
        let kind = Corruption::NAMES
            .iter()
            .find(|(name, _)| *name == kind)
            .map(|&(_, k)| k)
            .ok_or_else(|| {
                let names: Vec<&str> = Corruption::NAMES.iter().map(|(n, _)| *n).collect();
                err(format!("unknown sample `{kind}` ({})", names.join(", ")))
            })?;
        Ok(Corrupt {
            kind,
            tick: tick
                .parse()
                .map_err(|_| err(format!("tick `{tick}` is not a number")))?,
        })
    }
}

/// The command-line form (`stale-assignment@40`).
impl fmt::Display for Corrupt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = Corruption::NAMES
            .iter()
            .find(|(_, k)| *k == self.kind)
            .map_or("?", |(name, _)| name);
        write!(f, "{kind}@{}", self.tick)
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
        // In u64: `ticks * 9` overflows u32 past 477 million ticks.
        let nine_tenths = (u64::from(ticks) * 9 / 10) as u32;
        ticks / 10..nine_tenths.max(ticks / 10 + 1)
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

    /// Every process a fault or a resume names.
    fn targets(&self) -> impl Iterator<Item = Role> + '_ {
        self.faults
            .iter()
            .map(|f| f.target)
            .chain(self.resumes.iter().map(|r| r.target))
    }

    /// No fault names the Analyzer when the run has none (`--planner cbba`).
    pub fn check_analyzer(&self, has_analyzer: bool) -> Result<(), String> {
        for t in self.targets() {
            if t == Role::Analyzer && !has_analyzer {
                return Err("analyzer targeted, but the run has none (--planner cbba)".into());
            }
        }
        Ok(())
    }

    /// Checks targets against the run: robot ids exist, a planner exists if one is targeted.
    pub fn check(&self, robots: u32, has_planner: bool) -> Result<(), String> {
        for t in self.targets() {
            match t {
                Role::Robot(id) if id >= robots => {
                    return Err(format!(
                        "robot:{id} does not exist (the run has {robots} robots)"
                    ));
                }
                Role::Planner if !has_planner => {
                    return Err(
                        "planner targeted, but the run has none (--planner nearest or cbba)".into(),
                    );
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// What a run is, for the checks that a fault can fire in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunShape {
    /// Ticks of the run: a fault at this tick or later would never be sent.
    pub ticks: u32,
    /// Robots of the run.
    pub robots: u32,
    /// Whether a planner process runs (not with `--planner nearest` or `cbba`).
    pub has_planner: bool,
    /// Whether an Analyzer process runs (not with `--planner cbba`).
    pub has_analyzer: bool,
}

impl FaultPlan {
    /// [`FaultPlan::check`], and that every fault, resume and corruption can fire in `run`
    /// and do what it says: its tick lies inside the run, the orchestrator only dies by
    /// SIGKILL (it kills itself so, whatever the signal), a resume follows a STOP of its
    /// target, a robot is not signalled after it was killed (robots are not restarted), and
    /// a corrupt problem has a planner to receive it. The error names the option.
    pub fn check_run(&self, run: RunShape) -> Result<(), String> {
        self.check(run.robots, run.has_planner)
            .and_then(|()| self.check_analyzer(run.has_analyzer))
            .map_err(|e| format!("--kill/--resume: {e}"))?;
        let past = |what: &str, given: String, tick: u32| {
            format!(
                "{what} {given}: tick {tick} is past the run, which has ticks 0..{} \
                 (the fault would never fire)",
                run.ticks
            )
        };
        for (k, f) in self.faults.iter().enumerate() {
            let given = format!("{}@{}:{}", f.target, f.tick, f.signal);
            if f.tick >= run.ticks {
                return Err(past("--kill", given, f.tick));
            }
            if f.target == Role::Orchestrator && f.signal != FaultSignal::Kill {
                return Err(format!(
                    "--kill {given}: the orchestrator takes only KILL (it kills itself with \
                     SIGKILL whatever the signal)"
                ));
            }
            // Faults are sent by tick, those of one tick in the given order.
            let ended_before = self.faults.iter().enumerate().find(|&(l, g)| {
                matches!(g.target, Role::Robot(_))
                    && g.target == f.target
                    && g.signal != FaultSignal::Stop
                    && (g.tick, l) < (f.tick, k)
            });
            if let Some((_, g)) = ended_before {
                return Err(format!(
                    "--kill {given}: {} has ended at tick {} by {} (robots are not \
                     restarted, so the signal would never be sent)",
                    f.target, g.tick, g.signal
                ));
            }
        }
        for r in &self.resumes {
            let given = format!("{}@{}", r.target, r.tick);
            if r.tick >= run.ticks {
                return Err(past("--resume", given, r.tick));
            }
            let stopped = self
                .faults
                .iter()
                .any(|f| f.target == r.target && f.signal == FaultSignal::Stop && f.tick <= r.tick);
            if !stopped {
                return Err(format!(
                    "--resume {given}: {} is not stopped by then (no --kill {}@TICK:STOP with \
                     TICK <= {}); SIGCONT to a running process does nothing",
                    r.target, r.target, r.tick
                ));
            }
        }
        for c in &self.corruptions {
            let given = format!("{}@{}", c.kind.name(), c.tick);
            if c.tick >= run.ticks {
                return Err(past("--corrupt", given, c.tick));
            }
            if c.kind == Corruption::Problem && !run.has_planner {
                return Err(format!(
                    "--corrupt {given}: only the planner reads problems, and the run has none \
                     (--planner nearest)"
                ));
            }
        }
        Ok(())
    }
}

impl Corruption {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Corruption::Problem => "problem",
            Corruption::Assignment => "assignment",
            Corruption::StaleAssignment => "stale-assignment",
            Corruption::FutureAssignment => "future-assignment",
            Corruption::FutureProblem => "future-problem",
            Corruption::MismatchedAssignment => "mismatched-assignment",
            Corruption::Report => "report",
        }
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

    fn plan(kills: &[&str], resumes: &[&str], corruptions: &[&str]) -> FaultPlan {
        FaultPlan {
            faults: kills.iter().map(|k| k.parse().unwrap()).collect(),
            resumes: resumes.iter().map(|r| r.parse().unwrap()).collect(),
            corruptions: corruptions.iter().map(|c| c.parse().unwrap()).collect(),
        }
    }

    #[test]
    fn faults_that_could_never_fire_are_refused() {
        let run = RunShape {
            ticks: 50,
            robots: 4,
            has_planner: true,
            has_analyzer: true,
        };
        let refused = |p: FaultPlan, needle: &str| {
            let e = p.check_run(run).unwrap_err();
            assert!(e.contains(needle), "{e} lacks {needle:?}");
        };
        refused(
            plan(&["robot:1@5000"], &[], &[]),
            "--kill robot:1@5000:KILL: tick 5000 is past the run, which has ticks 0..50",
        );
        refused(plan(&["robot:1@50"], &[], &[]), "past the run");
        refused(
            plan(&["robot:1@3:STOP"], &["robot:1@60"], &[]),
            "--resume robot:1@60",
        );
        refused(plan(&[], &[], &["report@50"]), "--corrupt report@50");
        refused(plan(&["orchestrator@3:TERM"], &[], &[]), "only KILL");
        refused(plan(&[], &["analyzer@9"], &[]), "analyzer is not stopped");
        refused(
            plan(&["robot:2@9:STOP"], &["robot:2@8"], &[]),
            "not stopped by then",
        );
        refused(
            plan(&["robot:2@4", "robot:2@9:STOP"], &[], &[]),
            "robot:2 has ended at tick 4 by KILL",
        );
        refused(
            plan(&["robot:2@4:TERM", "robot:2@4"], &[], &[]),
            "ended at tick 4 by TERM",
        );
        refused(plan(&["robot:9@4"], &[], &[]), "robot:9 does not exist");
        let no_planner = RunShape {
            has_planner: false,
            ..run
        };
        let e = plan(&[], &[], &["problem@3"])
            .check_run(no_planner)
            .unwrap_err();
        assert!(e.contains("only the planner reads problems"), "{e}");
        let cbba = RunShape {
            has_planner: false,
            has_analyzer: false,
            ..run
        };
        let e = plan(&["analyzer@3"], &[], &[]).check_run(cbba).unwrap_err();
        assert!(e.contains("analyzer targeted, but the run has none"), "{e}");
        // What can fire passes: a stop and its resume, a restartable process killed twice.
        let ok = plan(
            &[
                "robot:1@3:STOP",
                "robot:1@10",
                "analyzer@5",
                "analyzer@20:TERM",
                "orchestrator@49",
            ],
            &["robot:1@3"],
            &["problem@0", "report@49"],
        );
        assert_eq!(ok.check_run(run), Ok(()));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 256,
            rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0xfa17),
            failure_persistence: None,
            ..proptest::prelude::ProptestConfig::default()
        })]

        /// Any option text parses or is refused naming what was given; any parsed plan is
        /// checked against any run without a panic, and a plan that passes fires only inside it.
        #[test]
        fn any_fault_option_is_parsed_and_checked(
            kills in proptest::collection::vec("(robot:[0-9]{1,3}|analyzer|planner|orchestrator|x)@[0-9]{1,11}(:(KILL|TERM|STOP|HUP))?", 0..4),
            resumes in proptest::collection::vec("(robot:[0-9]{1,3}|analyzer|planner)@[0-9]{1,11}", 0..2),
            corrupt in proptest::collection::vec("(problem|report|assignment|frame)@[0-9]{1,11}", 0..2),
            ticks in 1u32..5000,
            robots in 0u32..300,
            has_planner in proptest::prelude::any::<bool>(),
        ) {
            let faults: Vec<Fault> = kills.iter().filter_map(|k| k.parse().ok()).collect();
            let resumes: Vec<Resume> = resumes.iter().filter_map(|r| r.parse().ok()).collect();
            let corruptions: Vec<Corrupt> = corrupt.iter().filter_map(|c| c.parse().ok()).collect();
            for k in &kills {
                if let Err(e) = k.parse::<Fault>() {
                    proptest::prop_assert_eq!(&e.given, k);
                }
            }
            let plan = FaultPlan { faults, resumes, corruptions };
            if plan.check_run(RunShape { ticks, robots, has_planner, has_analyzer: true }).is_ok() {
                proptest::prop_assert!(plan.faults.iter().all(|f| f.tick < ticks));
                proptest::prop_assert!(plan.resumes.iter().all(|r| r.tick < ticks));
                proptest::prop_assert!(plan.corruptions.iter().all(|c| c.tick < ticks));
            }
        }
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

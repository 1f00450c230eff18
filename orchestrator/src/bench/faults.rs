//! `orchestrator bench-faults`: what faults cost the swarm, and how fast the runtime notices.
//!
//! Per seed, one after another (each run is a swarm of processes on a 2-core machine):
//! - **clean**: the scenario without faults;
//! - **chaos**: the same seed with `--chaos FRACTION` (that fraction of the robots SIGKILLed at
//!   seeded ticks). The loss `1 − chaos/clean` of the prevented fraction is set against the
//!   capacity lost, the share of robot-ticks the killed robots did not live; the claim
//!   is that the loss is in proportion to it, not a collapse;
//! - **faults**: every kind of fault (robot SIGKILL, SIGTERM, SIGSTOP + SIGCONT; Analyzer and
//!   planner SIGKILL and SIGSTOP + SIGCONT) injected several times, one at a time, spread over
//!   the run, to measure per kind the time from the signal to its detection and the ticks
//!   until the work is back in hand.
//!
//! Every figure comes from the runs' `report.json` (`faults`, `goals_lost`, `restarts`,
//! `leftovers`); nothing is timed against a target.

use std::path::PathBuf;
use std::time::Instant;

use benchkit::load_average;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::bench::compare::Spread;
use crate::config::{PlannerChoice, RunConfig};
use crate::error::RunError;
use crate::faults::{Fault, FaultPlan, FaultRecord, FaultSignal, RestartPolicy, Resume};
use crate::report::{OutputError, Percentiles, Report, ThreatLine, write_atomic};
use crate::run::run;
use crate::scenario::{Scenario, ScenarioError};
use crate::swarm::Role;

/// A chaos run is "in proportion" when its loss is at most this many times the capacity lost.
pub const PROPORTIONAL_RATIO: f64 = 1.5;

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
pub enum BenchFaultsError {
    /// A run failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// A seed does not make a valid scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The settings cannot give the benchmark.
    #[error("{field}: {reason}")]
    Config {
        /// The setting (command-line option).
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A run was interrupted (SIGINT/SIGTERM).
    #[error("the {run} run of seed {seed} was interrupted at tick {tick}")]
    Interrupted {
        /// `clean`, `chaos` or `faults`.
        run: &'static str,
        /// Its seed.
        seed: u64,
        /// The tick it stopped at.
        tick: u32,
    },
}

/// Which process a fault hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetKind {
    /// A robot process.
    Robot,
    /// The Analyzer.
    Analyzer,
    /// The planner.
    Planner,
}

impl TargetKind {
    /// Of a `FaultRecord::target` (`robot:<id>`, `analyzer`, `planner`).
    pub fn of(target: &str) -> Option<Self> {
        match target {
            "analyzer" => Some(Self::Analyzer),
            "planner" => Some(Self::Planner),
            t if t.starts_with("robot:") => Some(Self::Robot),
            _ => None,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::Robot => "robot",
            Self::Analyzer => "analyzer",
            Self::Planner => "planner",
        }
    }
}

/// A kind of fault: a signal to a kind of process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FaultKind {
    /// Which process.
    pub target: TargetKind,
    /// Which signal.
    pub signal: FaultSignal,
}

impl FaultKind {
    /// The kinds the fault runs inject, in the order they take turns. A robot's loss is
    /// recovered by the next assignment, which needs the Analyzer and the planner: so the fault
    /// after an Analyzer or planner kill is one whose recovery does not wait for their restart.
    pub const ALL: [FaultKind; 7] = [
        FaultKind::new(TargetKind::Robot, FaultSignal::Kill),
        FaultKind::new(TargetKind::Analyzer, FaultSignal::Kill),
        FaultKind::new(TargetKind::Robot, FaultSignal::Stop),
        FaultKind::new(TargetKind::Planner, FaultSignal::Kill),
        FaultKind::new(TargetKind::Analyzer, FaultSignal::Stop),
        FaultKind::new(TargetKind::Robot, FaultSignal::Term),
        FaultKind::new(TargetKind::Planner, FaultSignal::Stop),
    ];

    const fn new(target: TargetKind, signal: FaultSignal) -> Self {
        Self { target, signal }
    }

    /// `robot SIGKILL` and so on.
    pub fn name(self) -> String {
        format!("{} SIG{}", self.target.name(), self.signal)
    }

    /// How the runtime notices this kind, and the bound that follows from it.
    pub fn detection(self, tick_timeout_ms: f64, epoch_ticks: u32) -> String {
        match (self.target, self.signal) {
            (TargetKind::Robot, FaultSignal::Term) => {
                "its bye report, or SIGCHLD → waitpid (checked every 5 ms wait slice)".into()
            }
            (_, FaultSignal::Kill | FaultSignal::Term) => {
                "SIGCHLD → waitpid (checked every 5 ms wait slice)".into()
            }
            (TargetKind::Planner, FaultSignal::Stop) => format!(
                "no assignment for a published problem within the tick timeout ({tick_timeout_ms:.0} ms, by design) after the next problem (epoch every {epoch_ticks} ticks)"
            ),
            (_, FaultSignal::Stop) => format!(
                "no answer within the tick timeout ({tick_timeout_ms:.0} ms): the bound by design"
            ),
            (_, FaultSignal::Lost) => "its host's Zenoh session closed or its lease ran out".into(),
        }
    }

    /// What "recovered" means for this kind (the runtime's `recovered_tick`).
    pub fn recovery(self) -> &'static str {
        match (self.target, self.signal) {
            (TargetKind::Robot, FaultSignal::Stop) => "its first answer after SIGCONT",
            (TargetKind::Robot, _) => "the first assignment after its loss was known",
            (TargetKind::Analyzer, FaultSignal::Stop) => "its first status after SIGCONT",
            (TargetKind::Planner, FaultSignal::Stop) => "its first assignment after SIGCONT",
            (_, _) => "the restarted process's hello",
        }
    }

    /// The kind of one injected fault.
    pub fn of(record: &FaultRecord) -> Option<Self> {
        TargetKind::of(&record.target).map(|target| Self::new(target, record.signal))
    }
}

/// p50, p99 and max of a sample by nearest rank (the value at rank ⌈q·n⌉ of the sorted sample;
/// with fewer than 100 values, p99 is the maximum).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Summary {
    /// Values summarised.
    pub n: usize,
    /// Median (nearest rank).
    pub p50: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Largest value.
    pub max: f64,
}

impl Summary {
    /// Of `values` (all zeros with `n = 0` if empty; NaNs are left out).
    pub fn of(values: &[f64]) -> Self {
        let mut sorted: Vec<f64> = values.iter().copied().filter(|v| !v.is_nan()).collect();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        if n == 0 {
            return Self::default();
        }
        let rank = |q: f64| {
            let r = (q * n as f64).ceil() as usize;
            sorted[r.clamp(1, n) - 1]
        };
        Self {
            n,
            p50: rank(0.50),
            p99: rank(0.99),
            max: sorted[n - 1],
        }
    }
}

/// The share of robot-ticks that robots killed did not live: Σ over the robots whose process
/// was ended (SIGKILL or SIGTERM; a robot counted once, at its first such fault) of
/// `ticks − kill tick`, over `robots × ticks`. SIGSTOP and faults on other processes do not
/// count: the robot comes back, and the Analyzer and planner are not capacity.
pub fn capacity_lost(faults: &[FaultRecord], robots: u32, ticks: u32) -> f64 {
    if robots == 0 || ticks == 0 {
        return 0.0;
    }
    let lost: u64 = first_kills(faults)
        .iter()
        .map(|(_, tick)| u64::from(ticks.saturating_sub(*tick)))
        .sum();
    lost as f64 / (u64::from(robots) * u64::from(ticks)) as f64
}

/// Each robot whose process was ended, with the tick of its first such fault.
fn first_kills(faults: &[FaultRecord]) -> Vec<(u32, u32)> {
    let mut first: Vec<(u32, u32)> = Vec::new();
    for (id, tick) in robot_losses(faults) {
        match first.iter_mut().find(|(r, _)| *r == id) {
            Some((_, t)) => *t = (*t).min(tick),
            None => first.push((id, tick)),
        }
    }
    first
}

/// Per tick of a run of `ticks`, whether a fire burned: some threat appeared at or before it
/// and was not yet out at its start. The ticks in which there was work to do.
pub fn burning_ticks(threats: &[ThreatLine], ticks: u32) -> Vec<bool> {
    let mut busy = vec![false; ticks as usize];
    for t in threats {
        let end = t.removed_tick.unwrap_or(ticks).min(ticks);
        for slot in busy
            .iter_mut()
            .take(end as usize)
            .skip(t.appeared_tick as usize)
        {
            *slot = true;
        }
    }
    busy
}

/// The capacity lost counted over the ticks in which there was work (`busy`, of the clean
/// run: the work that was there to do): Σ over the killed robots of the busy ticks from their
/// kill on, over `robots ×` the busy ticks. A robot killed after the last fire went out costs
/// nothing here.
pub fn capacity_lost_while_burning(faults: &[FaultRecord], robots: u32, busy: &[bool]) -> f64 {
    let busy_ticks = busy.iter().filter(|b| **b).count() as u64;
    if robots == 0 || busy_ticks == 0 {
        return 0.0;
    }
    let lost: u64 = first_kills(faults)
        .iter()
        .map(|(_, tick)| busy.iter().skip(*tick as usize).filter(|b| **b).count() as u64)
        .sum();
    lost as f64 / (u64::from(robots) * busy_ticks) as f64
}

/// The robots whose process a fault ended (SIGKILL or SIGTERM), with the fault's tick.
fn robot_losses(faults: &[FaultRecord]) -> impl Iterator<Item = (u32, u32)> + '_ {
    faults
        .iter()
        .filter(|f| f.signal != FaultSignal::Stop)
        .filter_map(|f| {
            f.target
                .strip_prefix("robot:")
                .and_then(|id| id.parse::<u32>().ok())
                .map(|id| (id, f.tick))
        })
}

/// The verdict on a chaos run's loss against its capacity lost (rule: [`PROPORTIONAL_RATIO`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Nothing was lost (the chaos run prevented at least as much as the clean run).
    NoLoss,
    /// Loss ≤ 1.5 × capacity lost.
    InProportion,
    /// Loss > 1.5 × capacity lost: a collapse beyond the capacity that went.
    Collapse,
    /// The clean run prevented nothing or no capacity was lost: no ratio to judge.
    Undefined,
}

impl Verdict {
    /// Judges `loss` against `capacity`.
    pub fn judge(loss: Option<f64>, capacity: f64) -> Self {
        match loss {
            None => Self::Undefined,
            Some(l) if l <= 0.0 => Self::NoLoss,
            Some(_) if capacity <= 0.0 => Self::Undefined,
            Some(l) if l / capacity <= PROPORTIONAL_RATIO => Self::InProportion,
            Some(_) => Self::Collapse,
        }
    }

    fn text(self) -> &'static str {
        match self {
            Self::NoLoss => "no loss",
            Self::InProportion => "in proportion",
            Self::Collapse => "COLLAPSE",
            Self::Undefined => "undefined",
        }
    }
}

/// The loss of prevented fraction, `1 − chaos/clean` (`None` if the clean run prevented nothing).
pub fn loss(clean: f64, chaos: f64) -> Option<f64> {
    (clean > 0.0).then(|| 1.0 - chaos / clean)
}

/// One seed's clean and chaos runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChaosRow {
    /// Seed.
    pub seed: u64,
    /// Prevented fraction without faults.
    pub clean_prevented: f64,
    /// Prevented fraction with chaos.
    pub chaos_prevented: f64,
    /// `1 − chaos/clean`.
    pub loss: Option<f64>,
    /// Share of robot-ticks the killed robots did not live.
    pub capacity_lost: f64,
    /// `loss / capacity_lost`.
    pub ratio: Option<f64>,
    /// Judged by [`PROPORTIONAL_RATIO`].
    pub verdict: Verdict,
    /// The capacity lost counted over the ticks in which a fire burned in the clean run.
    pub capacity_lost_while_burning: f64,
    /// `loss / capacity_lost_while_burning`.
    pub ratio_while_burning: Option<f64>,
    /// That ratio judged by the same rule.
    pub verdict_while_burning: Verdict,
    /// The tick the last fire of the clean run went out (`None`: one still burned at the end).
    pub last_fire_out: Option<u32>,
    /// Kills at a tick in which a fire burned in the clean run.
    pub kills_while_burning: usize,
    /// Robots killed.
    pub killed: usize,
    /// Of them, detected.
    pub detected: usize,
    /// Of them, recovered (an assignment after the loss).
    pub recovered: usize,
    /// Goals lost in the chaos run.
    pub goals_lost: u32,
    /// Tick-loop wall time of the clean run, seconds.
    pub clean_ticks_wall_s: f64,
    /// Tick-loop wall time of the chaos run, seconds.
    pub chaos_ticks_wall_s: f64,
    /// `(chaos − clean tick-loop wall) / killed`, milliseconds: what a robot's death costs the
    /// whole swarm's clock (a lower bound: the chaos run has fewer robots to wait for).
    pub extra_ms_per_kill: Option<f64>,
    /// Tick time of the clean run.
    pub clean_tick_ms: Percentiles,
    /// Tick time of the chaos run.
    pub chaos_tick_ms: Percentiles,
}

/// Chaos over all seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChaosSummary {
    /// Fraction of the robots killed.
    pub fraction: f64,
    /// Loss over the seeds.
    pub loss: Spread,
    /// Capacity lost over the seeds.
    pub capacity_lost: Spread,
    /// Mean loss over mean capacity lost.
    pub ratio: Option<f64>,
    /// Judged on the means.
    pub verdict: Verdict,
    /// Capacity lost while fires burned, over the seeds.
    pub capacity_lost_while_burning: Spread,
    /// Mean loss over mean capacity lost while fires burned.
    pub ratio_while_burning: Option<f64>,
    /// Judged on those means.
    pub verdict_while_burning: Verdict,
}

/// Detection and recovery of one kind of fault, over every run that injected it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KindRow {
    /// `robot SIGKILL`, …; chaos kills have their own row.
    pub kind: String,
    /// Which process and signal.
    pub fault: FaultKind,
    /// Where the faults came from: `faults` runs or `chaos` runs.
    pub runs: &'static str,
    /// How the runtime notices it (and the bound).
    pub detection: String,
    /// What `recovered_tick` means for it.
    pub recovery: &'static str,
    /// Faults injected.
    pub injected: usize,
    /// Faults detected.
    pub detected: usize,
    /// Faults recovered.
    pub recovered: usize,
    /// Wall time from the signal to the detection, milliseconds.
    pub detect_ms: Summary,
    /// Ticks from the signal to the detection.
    pub detect_ticks: Summary,
    /// Ticks from the detection (for SIGSTOP: from the SIGCONT) to the recovery.
    pub recover_ticks: Summary,
}

/// One run of the benchmark.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunLine {
    /// `clean`, `chaos` or `faults`.
    pub run: &'static str,
    /// Seed.
    pub seed: u64,
    /// Faults injected.
    pub faults: usize,
    /// Faults detected.
    pub detected: usize,
    /// Faults recovered.
    pub recovered: usize,
    /// Goals lost.
    pub goals_lost: u32,
    /// Analyzer and planner restarts.
    pub restarts: u32,
    /// Restarts the policy calls for (Analyzer and planner kills, up to the maximum each).
    pub restarts_expected: u32,
    /// Prevented fraction.
    pub prevented: f64,
    /// Robots alive at the end.
    pub robots_alive: usize,
    /// Robot-ticks missed (the tick bound passed without the robot's answer).
    pub missed_robot_ticks: u64,
    /// Ticks the Analyzer missed.
    pub analyzer_missed: u64,
    /// Ticks the planner missed.
    pub planner_missed: u64,
    /// Samples rejected and dropped on the bus.
    pub rejected: u64,
    /// Samples lost to queue overflow.
    pub dropped: u64,
    /// Processes left behind.
    pub leftover_processes: usize,
    /// `/dev/shm` files (and root directory) left behind.
    pub leftover_shm: usize,
    /// Wall time of the whole run (start-up, ticks, shut-down, outputs), seconds.
    pub wall_s: f64,
    /// Wall time of the tick loop, seconds.
    pub ticks_wall_s: f64,
}

/// `bench-faults.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultBench {
    /// Scenario name.
    pub scenario: String,
    /// Robots per run.
    pub robots: u32,
    /// Ticks per run.
    pub ticks: u32,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Planner of every run.
    pub planner: &'static str,
    /// The lockstep's tick timeout, milliseconds.
    pub tick_timeout_ms: f64,
    /// Restart policy.
    pub restart_policy: RestartPolicy,
    /// Restarts per process.
    pub max_restarts: u32,
    /// First restart backoff, milliseconds (doubled each further one).
    pub restart_backoff_ms: f64,
    /// Faults of each kind per fault run.
    pub per_kind: u32,
    /// Ticks between two faults of a fault run.
    pub fault_spacing_ticks: u32,
    /// Ticks from a SIGSTOP to its SIGCONT.
    pub stop_ticks: u32,
    /// The rule of the verdict: in proportion when loss / capacity lost ≤ this.
    pub proportional_ratio: f64,
    /// Per seed: clean against chaos.
    pub chaos: Vec<ChaosRow>,
    /// Chaos over the seeds.
    pub chaos_summary: ChaosSummary,
    /// Per kind of fault: detection and recovery.
    pub kinds: Vec<KindRow>,
    /// Every run.
    pub runs: Vec<RunLine>,
    /// `/proc/loadavg` before the first run.
    pub load_before: String,
    /// `/proc/loadavg` after the last run.
    pub load_after: String,
    /// Wall time of the whole benchmark, seconds.
    pub wall_s: f64,
}

/// What the benchmark needs.
#[derive(Debug, Clone)]
pub struct BenchFaultsConfig {
    /// Scenario (overrides applied; its seed is the first seed).
    pub scenario: Scenario,
    /// Seeds: the scenario's seed and the ones after it.
    pub seeds: u32,
    /// Faults of each kind per fault run.
    pub per_kind: u32,
    /// Fraction of the robots a chaos run kills.
    pub chaos: f64,
    /// Where the runs and the table go.
    pub out_dir: PathBuf,
    /// Where the JSON goes.
    pub json: PathBuf,
    /// The settings every run shares (scenario, planner, faults and out_dir are set per run).
    pub base: RunConfig,
}

/// The fault run's plan and its spacing.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionPlan {
    /// What to inject.
    pub plan: FaultPlan,
    /// Ticks between two faults.
    pub spacing: u32,
    /// Ticks from a SIGSTOP to its SIGCONT.
    pub stop_ticks: u32,
}

/// The fault run: every kind of [`FaultKind::ALL`] `per_kind` times, the kinds taking turns,
/// the faults evenly spaced over the middle 80 % of the run, one at a time; each SIGSTOP
/// resumed half a spacing later; robot faults on distinct robots drawn from a stream seeded by
/// `seed`. Analyzer and planner kills are capped at `max_restarts` each, so that every one is
/// followed by a restart the policy allows.
pub fn detection_plan(
    robots: u32,
    ticks: u32,
    per_kind: u32,
    seed: u64,
    max_restarts: u32,
) -> Result<DetectionPlan, BenchFaultsError> {
    if per_kind == 0 {
        return Err(BenchFaultsError::Config {
            field: "--per-kind",
            reason: "must be at least 1".into(),
        });
    }
    let robot_kinds = FaultKind::ALL
        .iter()
        .filter(|k| k.target == TargetKind::Robot)
        .count() as u32;
    let robot_faults = robot_kinds * per_kind;
    if robots <= robot_faults {
        return Err(BenchFaultsError::Config {
            field: "--robots",
            reason: format!(
                "{robots} robots: the fault run hits {robot_faults} distinct robots and needs at least one more"
            ),
        });
    }
    let slots = FaultKind::ALL.len() as u32 * per_kind;
    let (lo, span) = (ticks / 10, ticks * 8 / 10);
    let spacing = span / slots;
    if spacing < 2 {
        return Err(BenchFaultsError::Config {
            field: "--ticks",
            reason: format!(
                "{ticks} ticks are too few for {slots} faults at least 2 ticks apart in the middle 80 % of the run"
            ),
        });
    }
    let stop_ticks = spacing / 2;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xFA17_BE4C);
    let mut ids: Vec<u32> = (0..robots).collect();
    // Partial Fisher–Yates: the first robot_faults ids are a uniform sample.
    for i in 0..robot_faults as usize {
        let j = rng.random_range(i..ids.len());
        ids.swap(i, j);
    }
    let mut next_robot = ids.into_iter();
    let mut plan = FaultPlan::default();
    let mut kills = [0u32; 2];
    let mut slot = 0u32;
    for _ in 0..per_kind {
        for kind in FaultKind::ALL {
            let tick = lo + slot * spacing;
            slot += 1;
            let target = match kind.target {
                TargetKind::Robot => match next_robot.next() {
                    Some(id) => Role::Robot(id),
                    None => continue,
                },
                TargetKind::Analyzer => Role::Analyzer,
                TargetKind::Planner => Role::Planner,
            };
            if kind.signal != FaultSignal::Stop && kind.target != TargetKind::Robot {
                let k = &mut kills[usize::from(kind.target == TargetKind::Planner)];
                if *k >= max_restarts {
                    continue;
                }
                *k += 1;
            }
            plan.faults.push(Fault {
                target,
                tick,
                signal: kind.signal,
            });
            if kind.signal == FaultSignal::Stop {
                plan.resumes.push(Resume {
                    target,
                    tick: tick + stop_ticks,
                });
            }
        }
    }
    plan.check(robots, true)
        .map_err(|reason| BenchFaultsError::Config {
            field: "fault plan",
            reason,
        })?;
    Ok(DetectionPlan {
        plan,
        spacing,
        stop_ticks,
    })
}

/// The kind rows of `records`, in [`FaultKind::ALL`] order (kinds never injected left out).
/// `stop_ticks` is how long after a SIGSTOP its SIGCONT came.
pub fn kind_rows(
    records: &[FaultRecord],
    runs: &'static str,
    stop_ticks: u32,
    tick_timeout_ms: f64,
    epoch_ticks: u32,
) -> Vec<KindRow> {
    FaultKind::ALL
        .iter()
        .filter_map(|&kind| {
            let of_kind: Vec<&FaultRecord> = records
                .iter()
                .filter(|r| FaultKind::of(r) == Some(kind))
                .collect();
            if of_kind.is_empty() {
                return None;
            }
            let detect_ms: Vec<f64> = of_kind.iter().filter_map(|r| r.detect_ms).collect();
            let detect_ticks: Vec<f64> = of_kind
                .iter()
                .filter_map(|r| r.detected_tick.map(|d| f64::from(d.saturating_sub(r.tick))))
                .collect();
            let recover_ticks: Vec<f64> = of_kind
                .iter()
                .filter_map(|r| {
                    let from = match kind.signal {
                        FaultSignal::Stop => r.tick + stop_ticks,
                        _ => r.detected_tick?,
                    };
                    r.recovered_tick
                        .map(|back| f64::from(back.saturating_sub(from)))
                })
                .collect();
            Some(KindRow {
                kind: kind.name(),
                fault: kind,
                runs,
                detection: kind.detection(tick_timeout_ms, epoch_ticks),
                recovery: kind.recovery(),
                injected: of_kind.len(),
                detected: of_kind.iter().filter(|r| r.detected_tick.is_some()).count(),
                recovered: of_kind
                    .iter()
                    .filter(|r| r.recovered_tick.is_some())
                    .count(),
                detect_ms: Summary::of(&detect_ms),
                detect_ticks: Summary::of(&detect_ticks),
                recover_ticks: Summary::of(&recover_ticks),
            })
        })
        .collect()
}

/// Restarts the policy calls for after the faults of `plan`.
fn restarts_expected(plan: &FaultPlan, base: &RunConfig) -> u32 {
    if base.restart.policy == RestartPolicy::Never {
        return 0;
    }
    [Role::Analyzer, Role::Planner]
        .iter()
        .map(|role| {
            let kills = plan
                .faults
                .iter()
                .filter(|f| f.target == *role && f.signal != FaultSignal::Stop)
                .count() as u32;
            kills.min(base.restart.max_restarts)
        })
        .sum()
}

fn run_line(run: &'static str, seed: u64, report: &Report, wall_s: f64, expected: u32) -> RunLine {
    RunLine {
        run,
        seed,
        faults: report.faults.len(),
        detected: report
            .faults
            .iter()
            .filter(|f| f.detected_tick.is_some())
            .count(),
        recovered: report
            .faults
            .iter()
            .filter(|f| f.recovered_tick.is_some())
            .count(),
        goals_lost: report.goals_lost,
        restarts: report.restarts,
        restarts_expected: expected,
        prevented: report.prevented_fraction,
        robots_alive: report.robots_alive,
        missed_robot_ticks: report.bus.missed_ticks,
        analyzer_missed: report.analyzer.missed_ticks,
        planner_missed: report.planner.missed_ticks,
        rejected: report.bus.rejected,
        dropped: report.bus.dropped,
        leftover_processes: report.leftovers.processes,
        leftover_shm: report.leftovers.shm_files,
        wall_s,
        ticks_wall_s: report.wall_s,
    }
}

/// Runs the benchmark (every run one after another), writes each run into
/// `<out>/<clean|chaos|faults>/seed-<s>/`, the result into `config.json` (a path) and the
/// table into `<out>/bench-faults.md`, and returns it. `progress` hears of every finished run.
pub fn bench(
    config: &BenchFaultsConfig,
    progress: impl FnMut(&RunLine),
) -> Result<FaultBench, BenchFaultsError> {
    check_settings(config)?;
    let robots = config.scenario.fleet().count;
    let ticks = config.scenario.ticks();
    let epoch_ticks = config.scenario.planning().epoch_ticks;
    let tick_timeout_ms = config.base.tick_timeout.as_secs_f64() * 1e3;
    let first = config.scenario.seed();
    let seeds: Vec<u64> = (0..u64::from(config.seeds))
        .map(|k| first.wrapping_add(k))
        .collect();
    // Every plan is checked before the first run starts: bad settings fail at once.
    let plans: Vec<DetectionPlan> = seeds
        .iter()
        .map(|&seed| {
            detection_plan(
                robots,
                ticks,
                config.per_kind,
                seed,
                config.base.restart.max_restarts,
            )
        })
        .collect::<Result<_, _>>()?;
    let load_before = load_average();
    let started = Instant::now();
    let mut runner = Runner {
        config,
        progress,
        runs: Vec::new(),
    };
    let mut chaos = Vec::new();
    let mut fault_records = Vec::new();
    let mut chaos_records = Vec::new();
    for (&seed, detection) in seeds.iter().zip(&plans) {
        let (row, chaos_faults, faults) = runner.seed(seed, detection)?;
        chaos.push(row);
        chaos_records.extend(chaos_faults);
        fault_records.extend(faults);
    }
    let stop_ticks = plans.first().map_or(0, |p| p.stop_ticks);
    let mut kinds = kind_rows(
        &fault_records,
        "faults",
        stop_ticks,
        tick_timeout_ms,
        epoch_ticks,
    );
    kinds.extend(kind_rows(
        &chaos_records,
        "chaos",
        0,
        tick_timeout_ms,
        epoch_ticks,
    ));
    let bench = FaultBench {
        scenario: config.scenario.name().to_string(),
        robots,
        ticks,
        seeds,
        planner: PlannerChoice::Fips.name(),
        tick_timeout_ms,
        restart_policy: config.base.restart.policy,
        max_restarts: config.base.restart.max_restarts,
        restart_backoff_ms: config.base.restart.backoff.as_secs_f64() * 1e3,
        per_kind: config.per_kind,
        fault_spacing_ticks: plans.first().map_or(0, |p| p.spacing),
        stop_ticks,
        proportional_ratio: PROPORTIONAL_RATIO,
        chaos_summary: chaos_summary(config.chaos, &chaos),
        chaos,
        kinds,
        runs: runner.runs,
        load_before,
        load_after: load_average(),
        wall_s: started.elapsed().as_secs_f64(),
    };
    write_outputs(config, &bench)?;
    Ok(bench)
}

/// Settings the benchmark cannot run with.
fn check_settings(config: &BenchFaultsConfig) -> Result<(), BenchFaultsError> {
    if config.seeds == 0 {
        return Err(BenchFaultsError::Config {
            field: "--seeds",
            reason: "must be at least 1".into(),
        });
    }
    if !(0.0..=1.0).contains(&config.chaos) {
        return Err(BenchFaultsError::Config {
            field: "--chaos",
            reason: format!("must be a fraction in [0, 1], got {}", config.chaos),
        });
    }
    Ok(())
}

/// Runs the benchmark's runs one after another and keeps a line of each.
struct Runner<'c, P> {
    config: &'c BenchFaultsConfig,
    progress: P,
    runs: Vec<RunLine>,
}

impl<P: FnMut(&RunLine)> Runner<'_, P> {
    /// The clean, chaos and fault runs of `seed`: the chaos row, and the faults of the chaos
    /// and of the fault run.
    fn seed(
        &mut self,
        seed: u64,
        detection: &DetectionPlan,
    ) -> Result<(ChaosRow, Vec<FaultRecord>, Vec<FaultRecord>), BenchFaultsError> {
        let config = self.config;
        let scenario = config.scenario.with_overrides(None, None, Some(seed))?;
        let clean = self.run("clean", &scenario, FaultPlan::default())?;
        // Kills land while fires burn (the middle 80 % of the clean run's burning period):
        // on the paper's scenario every fire is out by tick ~400 of 2000, and kills after
        // that cost nothing and test nothing.
        let busy = burning_ticks(&clean.threats, clean.ticks);
        let burning_until = busy
            .iter()
            .rposition(|b| *b)
            .map_or(config.scenario.ticks(), |t| t as u32 + 1);
        let window = FaultPlan::chaos_window(burning_until);
        let robots = config.scenario.fleet().count;
        let chaos_plan = FaultPlan::default().with_chaos(config.chaos, robots, window, seed);
        let chaotic = self.run("chaos", &scenario, chaos_plan)?;
        let faulty = self.run("faults", &scenario, detection.plan.clone())?;
        let row = chaos_row(seed, &clean, &chaotic, &busy);
        Ok((row, chaotic.faults, faulty.faults))
    }

    /// One run named `name` of `scenario` with `faults`.
    fn run(
        &mut self,
        name: &'static str,
        scenario: &Scenario,
        faults: FaultPlan,
    ) -> Result<Report, BenchFaultsError> {
        let base = &self.config.base;
        let seed = scenario.seed();
        let expected = restarts_expected(&faults, base);
        let run_config = RunConfig {
            scenario: scenario.clone(),
            out_dir: self.config.out_dir.join(name).join(format!("seed-{seed}")),
            planner: PlannerChoice::Fips,
            faults,
            progress: false,
            ..base.clone()
        };
        let t0 = Instant::now();
        let report = run(&run_config)?;
        let wall_s = t0.elapsed().as_secs_f64();
        if report.interrupted {
            return Err(BenchFaultsError::Interrupted {
                run: name,
                seed,
                tick: report.ticks,
            });
        }
        let line = run_line(name, seed, &report, wall_s, expected);
        (self.progress)(&line);
        self.runs.push(line);
        Ok(report)
    }
}

/// One seed's clean run against its chaos run; `busy`: the ticks a fire burned in the clean
/// run.
fn chaos_row(seed: u64, clean: &Report, chaotic: &Report, busy: &[bool]) -> ChaosRow {
    let capacity = capacity_lost(&chaotic.faults, chaotic.robots, chaotic.ticks);
    let burning = capacity_lost_while_burning(&chaotic.faults, chaotic.robots, busy);
    let l = loss(clean.prevented_fraction, chaotic.prevented_fraction);
    let ratio = |c: f64| l.filter(|_| c > 0.0).map(|l| l / c);
    let count = |f: fn(&FaultRecord) -> bool| chaotic.faults.iter().filter(|r| f(r)).count();
    ChaosRow {
        seed,
        clean_prevented: clean.prevented_fraction,
        chaos_prevented: chaotic.prevented_fraction,
        loss: l,
        capacity_lost: capacity,
        ratio: ratio(capacity),
        verdict: Verdict::judge(l, capacity),
        capacity_lost_while_burning: burning,
        ratio_while_burning: ratio(burning),
        verdict_while_burning: Verdict::judge(l, burning),
        last_fire_out: if busy.last().copied().unwrap_or(false) {
            None
        } else {
            busy.iter().rposition(|b| *b).map(|t| t as u32 + 1)
        },
        kills_while_burning: robot_losses(&chaotic.faults)
            .filter(|(_, tick)| busy.get(*tick as usize).copied().unwrap_or(false))
            .count(),
        killed: chaotic.faults.len(),
        detected: count(|f| f.detected_tick.is_some()),
        recovered: count(|f| f.recovered_tick.is_some()),
        goals_lost: chaotic.goals_lost,
        clean_ticks_wall_s: clean.wall_s,
        chaos_ticks_wall_s: chaotic.wall_s,
        extra_ms_per_kill: (!chaotic.faults.is_empty())
            .then(|| (chaotic.wall_s - clean.wall_s) * 1e3 / chaotic.faults.len() as f64),
        clean_tick_ms: clean.tick_ms,
        chaos_tick_ms: chaotic.tick_ms,
    }
}

/// The chaos rows of every seed, judged on their means.
fn chaos_summary(fraction: f64, chaos: &[ChaosRow]) -> ChaosSummary {
    let losses: Vec<f64> = chaos.iter().filter_map(|c| c.loss).collect();
    let capacities: Vec<f64> = chaos.iter().map(|c| c.capacity_lost).collect();
    let loss_spread = Spread::of(&losses);
    let capacity_spread = Spread::of(&capacities);
    let burning_spread = Spread::of(
        &chaos
            .iter()
            .map(|c| c.capacity_lost_while_burning)
            .collect::<Vec<_>>(),
    );
    let mean_loss = (losses.len() == chaos.len()).then_some(loss_spread.mean);
    let mean_ratio = |c: f64| mean_loss.filter(|_| c > 0.0).map(|l| l / c);
    ChaosSummary {
        fraction,
        loss: loss_spread,
        capacity_lost: capacity_spread,
        ratio: mean_ratio(capacity_spread.mean),
        verdict: Verdict::judge(mean_loss, capacity_spread.mean),
        capacity_lost_while_burning: burning_spread,
        ratio_while_burning: mean_ratio(burning_spread.mean),
        verdict_while_burning: Verdict::judge(mean_loss, burning_spread.mean),
    }
}

/// `bench-faults.json` where the configuration says, `bench-faults.md` into the output
/// directory.
fn write_outputs(config: &BenchFaultsConfig, bench: &FaultBench) -> Result<(), BenchFaultsError> {
    std::fs::create_dir_all(&config.out_dir).map_err(|source| OutputError {
        path: config.out_dir.clone(),
        source,
    })?;
    if let Some(dir) = config.json.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| OutputError {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    let json = serde_json::to_vec_pretty(bench).unwrap_or_default();
    write_atomic(&config.json, &json)?;
    write_atomic(
        &config.out_dir.join("bench-faults.md"),
        table(bench).as_bytes(),
    )?;
    Ok(())
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "–".into(), |v| format!("{v:.digits$}"))
}

fn summary_ms(s: &Summary) -> [String; 3] {
    if s.n == 0 {
        return ["–".into(), "–".into(), "–".into()];
    }
    [
        format!("{:.1}", s.p50),
        format!("{:.1}", s.p99),
        format!("{:.1}", s.max),
    ]
}

/// The benchmark as Markdown tables.
pub fn table(b: &FaultBench) -> String {
    let seeds: Vec<String> = b.seeds.iter().map(u64::to_string).collect();
    let mut out = format!(
        "# bench-faults — {}, {} robots, {} ticks, seeds {} ({} planner, lockstep, tick timeout {:.0} ms, restart {} ×{} from {:.0} ms backoff)\n\n",
        b.scenario,
        b.robots,
        b.ticks,
        seeds.join(", "),
        b.planner,
        b.tick_timeout_ms,
        serde_json::to_value(b.restart_policy)
            .ok()
            .and_then(|v| v.as_str().map(String::from))
            .unwrap_or_default(),
        b.max_restarts,
        b.restart_backoff_ms,
    );
    out.push_str(&format!(
        "## Prevented damage, clean against --chaos {}\n\n\
         Capacity lost: Σ over killed robots of (ticks − kill tick) / (robots × ticks). \
         *While burning*: the same over the ticks in which a fire burned in the clean run only (a robot killed after the last fire is out costs nothing). \
         Rule: the loss 1 − chaos/clean is *in proportion* when loss / capacity lost ≤ {}, a *collapse* beyond.\n\n\
         | seed | clean prevented | chaos prevented | loss | capacity lost | loss / capacity | verdict | capacity lost while burning | loss / it | verdict | last fire out (tick) | kills while burning | killed | detected | recovered | goals lost |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        b.chaos_summary.fraction, b.proportional_ratio
    ));
    for c in &b.chaos {
        out.push_str(&format!(
            "| {} | {:.3} | {:.3} | {} | {:.3} | {} | {} | {:.3} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            c.seed,
            c.clean_prevented,
            c.chaos_prevented,
            opt(c.loss, 3),
            c.capacity_lost,
            opt(c.ratio, 2),
            c.verdict.text(),
            c.capacity_lost_while_burning,
            opt(c.ratio_while_burning, 2),
            c.verdict_while_burning.text(),
            c.last_fire_out
                .map_or_else(|| "still burning".into(), |t| t.to_string()),
            c.kills_while_burning,
            c.killed,
            c.detected,
            c.recovered,
            c.goals_lost
        ));
    }
    let s = &b.chaos_summary;
    out.push_str(&format!(
        "| **mean** | | | {:.3} ± {:.3} | {:.3} ± {:.3} | {} | **{}** | {:.3} ± {:.3} | {} | **{}** | | | | | | |\n\n",
        s.loss.mean,
        s.loss.std,
        s.capacity_lost.mean,
        s.capacity_lost.std,
        opt(s.ratio, 2),
        s.verdict.text(),
        s.capacity_lost_while_burning.mean,
        s.capacity_lost_while_burning.std,
        opt(s.ratio_while_burning, 2),
        s.verdict_while_burning.text()
    ));
    out.push_str(
        "### What the kills cost the clock\n\n\
         Extra tick-loop time per kill: (chaos − clean tick-loop wall time) / robots killed, same seed side by side \
         (a lower bound: the chaos run has fewer robots to wait for).\n\n\
         | seed | tick loop s clean | chaos | extra ms per kill | tick ms p50 clean / chaos | p99 clean / chaos | max clean / chaos |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for c in &b.chaos {
        out.push_str(&format!(
            "| {} | {:.2} | {:.2} | {} | {:.2} / {:.2} | {:.1} / {:.1} | {:.1} / {:.1} |\n",
            c.seed,
            c.clean_ticks_wall_s,
            c.chaos_ticks_wall_s,
            opt(c.extra_ms_per_kill, 1),
            c.clean_tick_ms.p50,
            c.chaos_tick_ms.p50,
            c.clean_tick_ms.p99,
            c.chaos_tick_ms.p99,
            c.clean_tick_ms.max,
            c.chaos_tick_ms.max,
        ));
    }
    out.push('\n');
    out.push_str(&format!(
        "## Detection per kind of fault\n\n\
         Fault runs: {} of each kind per run, one every {} ticks over the middle 80 % of the run, each SIGSTOP continued {} ticks later. \
         Percentiles by nearest rank over every seed (with n < 100, p99 is the maximum). \
         Recovery ticks count from the detection, for SIGSTOP from the SIGCONT.\n\n\
         | fault | runs | n | detected | recovered | detect ms p50 | p99 | max | detect ticks max | recovery ticks p50 | max | detected by (bound) | recovered = |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        b.per_kind, b.fault_spacing_ticks, b.stop_ticks
    ));
    for k in &b.kinds {
        let [p50, p99, max] = summary_ms(&k.detect_ms);
        let (rec50, rec_max) = if k.recover_ticks.n == 0 {
            ("–".to_string(), "–".to_string())
        } else {
            (
                format!("{:.0}", k.recover_ticks.p50),
                format!("{:.0}", k.recover_ticks.max),
            )
        };
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            k.kind,
            k.runs,
            k.injected,
            k.detected,
            k.recovered,
            p50,
            p99,
            max,
            if k.detect_ticks.n == 0 {
                "–".into()
            } else {
                format!("{:.0}", k.detect_ticks.max)
            },
            rec50,
            rec_max,
            k.detection,
            k.recovery
        ));
    }
    out.push_str(
        "\n## Runs\n\n\
         | run | seed | faults | detected | recovered | goals lost | restarts (expected) | prevented | robots alive | missed robot-ticks | analyzer / planner missed | rejected | dropped | leftovers (proc, shm) | wall s (ticks s) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &b.runs {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} ({}) | {:.3} | {} | {} | {} / {} | {} | {} | {}, {} | {:.1} ({:.1}) |\n",
            r.run,
            r.seed,
            r.faults,
            r.detected,
            r.recovered,
            r.goals_lost,
            r.restarts,
            r.restarts_expected,
            r.prevented,
            r.robots_alive,
            r.missed_robot_ticks,
            r.analyzer_missed,
            r.planner_missed,
            r.rejected,
            r.dropped,
            r.leftover_processes,
            r.leftover_shm,
            r.wall_s,
            r.ticks_wall_s
        ));
    }
    out.push_str(&format!(
        "\nload average before {} — after {}; benchmark wall time {:.1} s\n",
        b.load_before, b.load_after, b.wall_s
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(target: Role, signal: FaultSignal, tick: u32) -> FaultRecord {
        FaultRecord::sent(target, 1, signal, tick)
    }

    #[test]
    fn capacity_lost_counts_the_ticks_killed_robots_did_not_live() {
        let faults = [
            record(Role::Robot(1), FaultSignal::Kill, 50),
            record(Role::Robot(2), FaultSignal::Term, 90),
            // A second fault on a dead robot does not count twice.
            record(Role::Robot(1), FaultSignal::Kill, 70),
            // A hang and the non-robot processes are no capacity lost.
            record(Role::Robot(3), FaultSignal::Stop, 10),
            record(Role::Analyzer, FaultSignal::Kill, 10),
            record(Role::Planner, FaultSignal::Kill, 10),
        ];
        // (100 − 50) + (100 − 90) robot-ticks of 10 × 100.
        assert!((capacity_lost(&faults, 10, 100) - 0.06).abs() < 1e-12);
        assert_eq!(capacity_lost(&[], 10, 100), 0.0);
        assert_eq!(capacity_lost(&faults, 0, 100), 0.0);
        // A kill at tick 0 takes the robot's whole run.
        let whole = [record(Role::Robot(0), FaultSignal::Kill, 0)];
        assert!((capacity_lost(&whole, 4, 100) - 0.25).abs() < 1e-12);
    }

    fn threat(appeared_tick: u32, removed_tick: Option<u32>) -> ThreatLine {
        ThreatLine {
            id: 0,
            fire_type: "brush".into(),
            appeared_tick,
            removed_tick,
            danger: 0.3,
        }
    }

    #[test]
    fn burning_ticks_span_each_fire_from_appearance_to_removal() {
        let busy = burning_ticks(
            &[threat(2, Some(4)), threat(3, Some(5)), threat(8, None)],
            10,
        );
        assert_eq!(
            busy,
            [
                false, false, true, true, true, false, false, false, true, true
            ]
        );
        assert!(burning_ticks(&[], 3).iter().all(|b| !b));
    }

    #[test]
    fn capacity_lost_while_burning_counts_only_ticks_with_work() {
        // Fires burn in ticks 0..40 of 100: 40 busy ticks, 4 robots.
        let busy = burning_ticks(&[threat(0, Some(40))], 100);
        let faults = [
            // 30 busy ticks lost.
            record(Role::Robot(0), FaultSignal::Kill, 10),
            // After the last fire: nothing lost.
            record(Role::Robot(1), FaultSignal::Kill, 60),
            record(Role::Robot(2), FaultSignal::Stop, 0),
        ];
        assert!((capacity_lost_while_burning(&faults, 4, &busy) - 30.0 / 160.0).abs() < 1e-12);
        // Counted over the whole run instead: (90 + 40) / 400.
        assert!((capacity_lost(&faults, 4, 100) - 130.0 / 400.0).abs() < 1e-12);
        assert_eq!(capacity_lost_while_burning(&faults, 4, &[false; 100]), 0.0);
    }

    #[test]
    fn summary_takes_nearest_ranks() {
        let values: Vec<f64> = (1..=200).rev().map(f64::from).collect();
        let s = Summary::of(&values);
        assert_eq!(
            s,
            Summary {
                n: 200,
                p50: 100.0,
                p99: 198.0,
                max: 200.0
            }
        );
        let few = Summary::of(&[3.0, 1.0, 2.0]);
        assert_eq!((few.n, few.p50, few.p99, few.max), (3, 2.0, 3.0, 3.0));
        assert_eq!(Summary::of(&[]), Summary::default());
        assert_eq!(Summary::of(&[f64::NAN, 5.0]).n, 1);
    }

    #[test]
    fn verdict_follows_the_stated_rule() {
        assert_eq!(Verdict::judge(Some(0.15), 0.1), Verdict::InProportion);
        assert_eq!(Verdict::judge(Some(0.16), 0.1), Verdict::Collapse);
        assert_eq!(Verdict::judge(Some(-0.01), 0.1), Verdict::NoLoss);
        assert_eq!(Verdict::judge(None, 0.1), Verdict::Undefined);
        assert_eq!(Verdict::judge(Some(0.1), 0.0), Verdict::Undefined);
        assert_eq!(loss(0.5, 0.4).map(|l| (l * 1e9).round()), Some(2e8));
        assert_eq!(loss(0.0, 0.4), None);
    }

    #[test]
    fn detection_plan_spreads_every_kind_over_distinct_robots() {
        let d = detection_plan(100, 2000, 3, 2013, 3).unwrap();
        assert_eq!(d.plan.faults.len(), 21);
        assert_eq!(d.spacing, 1600 / 21);
        assert_eq!(d.plan, detection_plan(100, 2000, 3, 2013, 3).unwrap().plan);
        let ticks: Vec<u32> = d.plan.faults.iter().map(|f| f.tick).collect();
        assert!(ticks.windows(2).all(|w| w[1] >= w[0] + d.spacing));
        assert!(ticks.iter().all(|t| (200..1800).contains(t)));
        let mut robots: Vec<Role> = d
            .plan
            .faults
            .iter()
            .map(|f| f.target)
            .filter(|t| matches!(t, Role::Robot(_)))
            .collect();
        assert_eq!(robots.len(), 9);
        robots.sort();
        robots.dedup();
        assert_eq!(robots.len(), 9, "a robot was hit twice");
        for kind in FaultKind::ALL {
            let n = d
                .plan
                .faults
                .iter()
                .filter(|f| {
                    f.signal == kind.signal
                        && TargetKind::of(&f.target.to_string()) == Some(kind.target)
                })
                .count();
            assert_eq!(n, 3, "{}", kind.name());
        }
        // Every SIGSTOP is continued half a spacing later.
        let stops: Vec<&Fault> = d
            .plan
            .faults
            .iter()
            .filter(|f| f.signal == FaultSignal::Stop)
            .collect();
        assert_eq!(stops.len(), d.plan.resumes.len());
        for (s, r) in stops.iter().zip(&d.plan.resumes) {
            assert_eq!((r.target, r.tick), (s.target, s.tick + d.stop_ticks));
        }
        // Kills of the Analyzer and the planner stop at what the restart policy allows.
        let capped = detection_plan(100, 2000, 3, 2013, 1).unwrap();
        let analyzer_kills = capped
            .plan
            .faults
            .iter()
            .filter(|f| f.target == Role::Analyzer && f.signal == FaultSignal::Kill)
            .count();
        assert_eq!(analyzer_kills, 1);
    }

    #[test]
    fn detection_plan_refuses_runs_too_small_for_it() {
        assert!(matches!(
            detection_plan(9, 2000, 3, 1, 3),
            Err(BenchFaultsError::Config {
                field: "--robots",
                ..
            })
        ));
        assert!(matches!(
            detection_plan(100, 30, 3, 1, 3),
            Err(BenchFaultsError::Config {
                field: "--ticks",
                ..
            })
        ));
        assert!(matches!(
            detection_plan(100, 2000, 0, 1, 3),
            Err(BenchFaultsError::Config {
                field: "--per-kind",
                ..
            })
        ));
    }

    #[test]
    fn kind_rows_summarise_each_kind_in_order() {
        let mut kill = record(Role::Robot(1), FaultSignal::Kill, 100);
        kill.detected_tick = Some(100);
        kill.detect_ms = Some(2.0);
        kill.recovered_tick = Some(104);
        let mut kill2 = record(Role::Robot(2), FaultSignal::Kill, 200);
        kill2.detected_tick = Some(201);
        kill2.detect_ms = Some(6.0);
        let mut stop = record(Role::Analyzer, FaultSignal::Stop, 300);
        stop.detected_tick = Some(300);
        stop.detect_ms = Some(301.0);
        stop.recovered_tick = Some(322);
        let rows = kind_rows(&[stop, kill, kill2], "faults", 20, 300.0, 10);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].kind, "robot SIGKILL");
        assert_eq!(
            (rows[0].injected, rows[0].detected, rows[0].recovered),
            (2, 2, 1)
        );
        assert_eq!(rows[0].detect_ms.max, 6.0);
        assert_eq!(rows[0].detect_ticks.max, 1.0);
        assert_eq!(rows[0].recover_ticks.p50, 4.0);
        assert_eq!(rows[1].kind, "analyzer SIGSTOP");
        // From the SIGCONT at 320, not from the detection.
        assert_eq!(rows[1].recover_ticks.max, 2.0);
        assert!(rows[1].detection.contains("300 ms"));
    }
}

//! What a run leaves in its output directory, and writing it without half-written files.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Percentiles of a duration, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

/// A histogram of durations in microseconds, reported in milliseconds.
#[derive(Debug)]
pub struct Latency {
    histogram: hdrhistogram::Histogram<u64>,
}

impl Default for Latency {
    fn default() -> Self {
        Self::new()
    }
}

impl Latency {
    /// An empty histogram from 1 µs to one hour at 3 significant digits.
    pub fn new() -> Self {
        // Constant bounds within hdrhistogram's documented limits: this cannot fail.
        #[allow(clippy::expect_used)]
        let histogram = hdrhistogram::Histogram::new_with_bounds(1, 3_600_000_000, 3)
            .expect("valid constant histogram bounds");
        Self { histogram }
    }

    /// Records one duration.
    pub fn record(&mut self, d: std::time::Duration) {
        self.record_us(d.as_micros().min(u64::MAX as u128) as u64);
    }

    /// Records one duration given in microseconds (values beyond the range are clamped).
    pub fn record_us(&mut self, us: u64) {
        self.histogram.saturating_record(us.max(1));
    }

    /// Samples recorded.
    pub fn len(&self) -> u64 {
        self.histogram.len()
    }

    /// True if nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.histogram.is_empty()
    }

    /// p50, p99 and max in milliseconds (zeros if empty).
    pub fn percentiles(&self) -> Percentiles {
        if self.histogram.is_empty() {
            return Percentiles::default();
        }
        let ms = |us: u64| us as f64 / 1000.0;
        Percentiles {
            p50: ms(self.histogram.value_at_quantile(0.50)),
            p99: ms(self.histogram.value_at_quantile(0.99)),
            max: ms(self.histogram.max()),
        }
    }
}

/// One threat's life, for `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThreatLine {
    /// Fire id.
    pub id: u32,
    /// Fire type name.
    pub fire_type: String,
    /// Tick it appeared.
    pub appeared_tick: u32,
    /// Tick it was put out, if it was.
    pub removed_tick: Option<u32>,
    /// Danger `q`.
    pub danger: f64,
}

/// Bus health over the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BusHealth {
    /// Samples rejected by validation, summed over every process.
    pub rejected: u64,
    /// Samples lost to queue overflow (sequence gaps), summed over every process.
    pub dropped: u64,
    /// Robot-ticks in which a live robot did not answer within the bound.
    pub missed_ticks: u64,
    /// Nodes of dead processes whose shared memory the orchestrator's sweeper removed
    /// (one per process killed; a process that leaves cleanly removes its own).
    pub dead_nodes_swept: u64,
}

/// What the run left on the system after cleaning up; both must be zero.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LeftoverCount {
    /// Child processes still present (alive or unreaped).
    pub processes: usize,
    /// `/dev/shm` files of the run, plus its root directory if it still exists.
    pub shm_files: usize,
}

/// Time per phase of a lockstep tick, milliseconds: where the time goes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TickPhases {
    /// Sensing: every robot's slice of the world (range, line of sight).
    pub sense: Percentiles,
    /// Publishing the frame: writing it into shared memory and waking every robot.
    pub frame: Percentiles,
    /// From the frame's notify until the last robot's report arrived.
    pub robots: Percentiles,
    /// Physics, fires and damage accounting.
    pub world: Percentiles,
}

/// Resources of the robot processes: CPU time as they reported it, memory as the
/// orchestrator read it right after the last tick (`/proc/<pid>/smaps_rollup`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotResources {
    /// CPU time of all robot processes together (start-up included), seconds.
    pub cpu_s_total: f64,
    /// Median resident set size of one robot process, MiB (shared pages counted in full).
    pub rss_mib_p50: f64,
    /// Largest resident set size of one robot process, MiB.
    pub rss_mib_max: f64,
    /// Median proportional set size of one robot process, MiB (shared pages divided among
    /// the processes that map them: what each robot really adds).
    pub pss_mib_p50: f64,
    /// Largest proportional set size of one robot process, MiB.
    pub pss_mib_max: f64,
}

/// CPU time per tick over the tick loop (first frame to last tick), microseconds, read from
/// `/proc/<pid>/task/*/schedstat`. `null` where a process did not run for the whole loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CpuPerTick {
    /// All robots together.
    pub robots: f64,
    /// The orchestrator's tick thread (world, frames, collecting answers).
    pub orchestrator: Option<f64>,
    /// The Analyzer.
    pub analyzer: Option<f64>,
    /// The planner.
    pub planner: Option<f64>,
}

/// Answers that missed their tick, and (realtime clock) ticks that missed their period.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Deadlines {
    /// Robot-ticks due: every tick, each robot whose process ran.
    pub robot_ticks: u64,
    /// Of those, answers not in when the tick closed (the tick bound under the lockstep
    /// clock, the period under the realtime clock).
    pub robot_ticks_missed: u64,
    /// `robot_ticks_missed / robot_ticks`.
    pub missed_fraction: f64,
    /// Realtime clock: ticks whose work ended after the next tick was due, so that it began
    /// late (0 under the lockstep clock, which has no period).
    pub late_ticks: u64,
    /// Realtime clock: how late ticks began against their due time `t0 + k·dt`.
    #[serde(default)]
    pub start_lag_ms: Percentiles,
    /// Realtime clock: times a tick began a whole period or more behind and the schedule
    /// slipped to it (instead of a burst of ticks to catch up).
    #[serde(default)]
    pub slips: u64,
}

/// The planner's side of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlannerSummary {
    /// `fips`, `fips-nomem`, `greedy` or `nearest` (no planner).
    pub algorithm: String,
    /// Assignments published.
    pub epochs: u64,
    /// Solve time per epoch (as the planner measured it).
    pub solve_ms: Percentiles,
    /// Epochs the Q-learning memory warm-started.
    pub memory_hits: u64,
    /// Ticks whose assignment was not out within the tick bound.
    pub missed_ticks: u64,
}

/// The Analyzer's side of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AnalyzerSummary {
    /// Goals inserted into the GoalList.
    pub goals_inserted: u64,
    /// Goals removed from it.
    pub goals_removed: u64,
    /// Mean absolute error of the learned QualityDegree against the true qualities, over
    /// every (robot type, fire type); `null` without an Analyzer.
    pub quality_error: Option<f64>,
    /// Ticks the Analyzer did not answer within the tick bound.
    pub missed_ticks: u64,
}

/// `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Where the scenario came from (file path or `embedded:paper`).
    pub scenario_origin: String,
    /// Seed used.
    pub seed: u64,
    /// Ticks simulated.
    pub ticks: u32,
    /// `lockstep` or `realtime`.
    pub clock: String,
    /// Robot policy.
    pub policy: String,
    /// Robots in the swarm.
    pub robots: u32,
    /// Robots hosted by one robot process (`--robots-per-process`).
    #[serde(default)]
    pub robots_per_process: u32,
    /// Process id of each robot on this host, by robot id (robots on other hosts are left
    /// out: their pids are their hosts' own).
    pub robot_pids: Vec<u32>,
    /// Each robot's host, by robot id: `local`, or the name of the host that ran it (empty
    /// when every robot ran here).
    pub robot_hosts: Vec<String>,
    /// The hosts that ran robots over the link, with their link's figures (empty when every
    /// robot ran here).
    pub hosts: Vec<crate::remote::HostLine>,
    /// The link as a whole: peers refused, lost hosts that came back, stray samples (`null`
    /// without remote robots).
    pub bridge: Option<crate::remote::LinkHealth>,
    /// Wall-clock time of the tick loop, seconds.
    pub wall_s: f64,
    /// Ticks per wall-clock second.
    pub ticks_per_s: f64,
    /// Start-up: from the first spawn until frame 0 (every process up, every robot's
    /// controller built), seconds.
    pub startup_s: f64,
    /// Wall time per tick.
    pub tick_ms: Percentiles,
    /// Where a tick's time goes.
    pub tick_phases_ms: TickPhases,
    /// Cumulative damage Σ danger × intensity.
    pub damage: f64,
    /// Cumulative damage of the baseline world (same seed, nobody suppresses).
    pub baseline_damage: f64,
    /// 1 − damage / baseline_damage.
    pub prevented_fraction: f64,
    /// Fires that were put out.
    pub fires_removed: usize,
    /// Mean ticks from a fire's appearance to its removal, over the fires removed.
    pub mean_ticks_to_removal: Option<f64>,
    /// Every threat of the run.
    pub threats: Vec<ThreatLine>,
    /// The planner.
    pub planner: PlannerSummary,
    /// The Analyzer.
    pub analyzer: AnalyzerSummary,
    /// CBBA among the robots (`--planner cbba` only).
    pub cbba: Option<crate::consensus::CbbaSummary>,
    /// Fire first detected → a robot has its assignment to it, per fire.
    pub control_latency_ms: Percentiles,
    /// Bus health.
    pub bus: BusHealth,
    /// Robot process resources.
    pub robot_resources: RobotResources,
    /// CPU time of one robot per tick over the tick loop, microseconds (all robots' CPU time
    /// divided by robots and ticks).
    pub robot_cpu_us_per_tick: f64,
    /// CPU time per tick of each role over the tick loop.
    pub cpu_us_per_tick: CpuPerTick,
    /// Late and missing answers, late ticks.
    pub deadlines: Deadlines,
    /// Faults injected and what became of them.
    pub faults: Vec<crate::faults::FaultRecord>,
    /// Malformed samples published on purpose (`--corrupt`); each must show in `bus.rejected`.
    pub corrupted: Vec<CorruptLine>,
    /// Goals whose robot died and that were never reassigned while their fire burned (an epoch
    /// after the death).
    pub goals_lost: u32,
    /// Goals robots held when they died (each to be taken over by a live robot, or lost).
    pub goals_orphaned: u32,
    /// Analyzer and planner restarts.
    pub restarts: u32,
    /// Wall time the lockstep held the world still while restarts came up, seconds (outside
    /// every tick, inside `wall_s`).
    pub restart_wait_s: f64,
    /// Every child process of the run and how it ended (`exit 0` = left cleanly at the stop).
    pub processes: Vec<ProcessLine>,
    /// Robots alive at the end.
    pub robots_alive: usize,
    /// True if the run was interrupted (SIGINT/SIGTERM) before its last tick.
    pub interrupted: bool,
    /// What was left behind.
    pub leftovers: LeftoverCount,
    /// The recording (`run --record`), if the run was recorded.
    #[serde(default)]
    pub recording: Option<RecordingSummary>,
    /// The live view (`run --live`), if the run was watched.
    #[serde(default)]
    pub live: Option<LiveSummary>,
}

/// What the recorder wrote.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingSummary {
    /// The MCAP file.
    pub file: String,
    /// The file was closed with its summary (false: the recorder died or could not write).
    pub complete: bool,
    /// Messages in the file.
    pub messages: u64,
    /// Size of the file, MiB.
    pub mib: f64,
    /// Samples the recorder took off the bus.
    pub taken: u64,
    /// Samples its ports rejected (malformed ones, as every receiver does).
    pub rejected: u64,
    /// Samples it never saw (queue overflow; 0 in lockstep, counted in realtime).
    pub dropped: u64,
    /// Lockstep ticks whose frame it had not taken within the tick bound.
    pub missed_ticks: u64,
    /// It ended before the run did.
    pub recorder_lost: bool,
}

/// What the live view served.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiveSummary {
    /// The port it listened on.
    pub port: u16,
    /// Clients that connected.
    pub clients: u32,
    /// Messages handed to the server.
    pub sent: u64,
    /// Messages dropped because the live view was behind (it never blocks the run).
    pub dropped: u64,
}

/// One malformed sample published on purpose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorruptLine {
    /// What was sent.
    pub kind: crate::faults::Corruption,
    /// At the start of which tick.
    pub tick: u32,
}

/// One child process of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessLine {
    /// `robot:<id>` (`robots:<first>-<last>` for a process hosting several), `analyzer`,
    /// `planner` or `recorder`.
    pub role: String,
    /// Its process id.
    pub pid: u32,
    /// Its scheduling policy when it started: `normal`, `batch` or `idle`
    /// (`--robot-scheduling`, `--planning-scheduling`); empty in reports written before it.
    #[serde(default)]
    pub scheduling: String,
    /// How it ended: `exit <code>` or `signal <n>`.
    pub exit: String,
}

/// One line of `timeline.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimelineRow {
    /// Tick.
    pub tick: u32,
    /// Damage in this tick.
    pub damage: f64,
    /// Baseline damage in this tick.
    pub baseline_damage: f64,
    /// Fires burning at the end of the tick.
    pub active_fires: usize,
    /// Robots active at the end of the tick.
    pub alive_robots: usize,
    /// Robots whose answer for this tick arrived in time.
    pub answered: usize,
}

/// Errors writing outputs.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {source}")]
pub struct OutputError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub source: std::io::Error,
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, synced, then
/// renamed over the target, so a reader never sees half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let err = |source| OutputError {
        path: path.to_path_buf(),
        source,
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(err)?;
    tmp.write_all(bytes).map_err(err)?;
    tmp.as_file().sync_all().map_err(err)?;
    tmp.persist(path).map_err(|e| err(e.error))?;
    Ok(())
}

/// `timeline.csv` text.
pub fn timeline_csv(rows: &[TimelineRow]) -> String {
    let mut out = String::from("tick,damage,baseline_damage,active_fires,alive_robots,answered\n");
    for r in rows {
        out.push_str(&format!(
            "{},{:.9},{:.9},{},{},{}\n",
            r.tick, r.damage, r.baseline_damage, r.active_fires, r.alive_robots, r.answered
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_known_samples() {
        let mut l = Latency::new();
        for us in 1..=1000 {
            l.record_us(us);
        }
        let p = l.percentiles();
        assert!((p.p50 - 0.5).abs() < 0.01, "{p:?}");
        assert!((p.p99 - 0.99).abs() < 0.01, "{p:?}");
        assert!((p.max - 1.0).abs() < 0.01, "{p:?}");
        assert_eq!(Latency::new().percentiles(), Percentiles::default());
    }

    #[test]
    fn atomic_write_replaces_whole_files() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("report.json");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "second");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temporary left"
        );
    }

    #[test]
    fn timeline_has_a_header_and_one_line_per_tick() {
        let rows = [TimelineRow {
            tick: 0,
            damage: 0.5,
            baseline_damage: 0.5,
            active_fires: 5,
            alive_robots: 100,
            answered: 100,
        }];
        let csv = timeline_csv(&rows);
        assert_eq!(csv.lines().count(), 2);
        assert!(csv.lines().nth(1).unwrap().starts_with("0,0.5"));
    }
}

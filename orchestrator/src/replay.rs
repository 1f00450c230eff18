//! `orchestrator replay FILE`: a recording read back with an MCAP reader (not the recorder's
//! own types) and used two ways.
//!
//! - `--check` runs the recorded run again from its metadata record `run` and compares the
//!   two recordings message by message: per channel and sender, in the order they were sent,
//!   every field but those that measure wall time or name a process (`sent_ns`, `pid`, CPU and
//!   memory, latencies, solve times, `detected_ns`). The first difference (smallest tick) is
//!   reported with its topic, tick, field and both values.
//! - `--planner P` is open loop, as a bag is replayed into a changed node: the recorded robot
//!   reports (and the frames' losses, and the assignments the robots acted on) go into a fresh
//!   Analyzer; each problem it builds is solved by planner P and compared with the recorded
//!   assignment of that epoch.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

use bus::{
    AssignmentHeader, BodyStatus, BusConfig, Candidate, FrameFlags, FrameHeader, NONE,
    ProblemHeader, ReportKind, RobotOrder, RobotReport, RobotSense, WorldMap,
};
use planner_proc::process::{Planner, PlannerArgs, Policy, to_problem};
use recorder_proc::SliceSample;
use serde::Serialize;
use serde_json::Value;

use crate::error::RunError;
use crate::lockstep::analyzer_config_for;
use crate::recording::{self, MetadataError};
use crate::report::{OutputError, write_atomic};

/// Fields that measure wall time or name a process: they differ between any two runs.
const VOLATILE: [&str; 7] = [
    "sent_ns",
    "pid",
    "cpu_time_us",
    "rss_kib",
    "control_latency_us",
    "solve_us",
    "detected_ns",
];

/// A file that is not a usable recording (exit 2).
#[derive(Debug, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct FileError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub reason: String,
}

/// Why a replay failed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording cannot be used.
    #[error(transparent)]
    File(#[from] FileError),
    /// The run again failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The Analyzer or the planner could not be built.
    #[error("{0}")]
    Replay(String),
}

/// One message of a recording.
#[derive(Debug, Clone)]
pub struct Message {
    /// Its channel's topic.
    pub topic: String,
    /// Log time, ns of simulated time.
    pub log_time: u64,
    /// Publish time, the sender's `CLOCK_MONOTONIC` ns.
    pub publish_time: u64,
    /// The payload (JSON or protobuf).
    pub data: Vec<u8>,
}

/// A recording read back.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// The metadata record `run`.
    pub run: BTreeMap<String, String>,
    /// Every message in file order.
    pub messages: Vec<Message>,
}

/// Reads a recording; a missing, truncated or foreign file is a [`FileError`].
pub fn read(path: &Path) -> Result<Recording, FileError> {
    let err = |reason: String| FileError {
        path: path.to_path_buf(),
        reason,
    };
    let data = bus::user_files::read_bytes(path, crate::config::limits::RECORDING_BYTES)
        .map_err(|e| err(e.to_string()))?;
    if !data.starts_with(mcap::MAGIC) {
        return Err(err("not an MCAP file (no MCAP magic at its start)".into()));
    }
    let summary = match mcap::Summary::read(&data) {
        Ok(Some(s)) => s,
        Ok(None) | Err(_) if !data.ends_with(mcap::MAGIC) => {
            return Err(err(format!(
                "truncated MCAP file ({} bytes, no footer): the recording did not end",
                data.len()
            )));
        }
        Ok(None) => return Err(err("MCAP file without a summary".into())),
        Err(e) => return Err(err(format!("unreadable MCAP summary: {e}"))),
    };
    let run = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "run")
        .ok_or_else(|| err("not a swarm recording: no metadata record `run`".into()))
        .and_then(|index| {
            mcap::read::metadata(&data, index)
                .map_err(|e| err(format!("unreadable metadata record `run`: {e}")))
        })?
        .metadata;
    let mut messages = Vec::new();
    let stream = mcap::MessageStream::new(&data).map_err(|e| err(e.to_string()))?;
    for m in stream {
        let m = m.map_err(|e| err(format!("unreadable message: {e}")))?;
        messages.push(Message {
            topic: m.channel.topic.clone(),
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: m.data.into_owned(),
        });
    }
    Ok(Recording {
        path: path.to_path_buf(),
        run,
        messages,
    })
}

/// What a replay found.
#[derive(Debug)]
pub enum Outcome {
    /// `--check`: the run again recorded the same messages.
    Identical {
        /// Messages compared.
        messages: usize,
    },
    /// `--check`: the first difference.
    Differs(Difference),
    /// `--planner`: the open-loop replay.
    Replayed(OpenLoop),
}

/// The first difference between two recordings.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// The channel.
    pub topic: String,
    /// The tick (log time / dt).
    pub tick: u64,
    /// The field (`entries[3].position.x`), or what differs about the messages.
    pub field: String,
    /// Its value in the recording.
    pub recorded: String,
    /// Its value in the run again.
    pub replayed: String,
}

impl fmt::Display for Difference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} at tick {}: {}: recorded {}, replayed {}",
            self.topic, self.tick, self.field, self.recorded, self.replayed
        )
    }
}

fn dt_of(recording: &Recording, meta: &BTreeMap<String, String>) -> Result<f64, FileError> {
    let config = recording::config_from_metadata(meta, PathBuf::new(), PathBuf::new())
        .map_err(|e| metadata_error(recording, e))?;
    Ok(config.scenario.dt())
}

fn metadata_error(recording: &Recording, e: MetadataError) -> FileError {
    FileError {
        path: recording.path.clone(),
        reason: e.to_string(),
    }
}

/// Reads a recording and checks that its metadata makes a run, before anything is written.
pub fn open(path: &Path) -> Result<Recording, FileError> {
    let recorded = read(path)?;
    recording::config_from_metadata(&recorded.run, PathBuf::new(), PathBuf::new())
        .map_err(|e| metadata_error(&recorded, e))?;
    Ok(recorded)
}

/// `--check`: runs the recorded run again (outputs and its recording in `out`) and compares.
pub fn check(recorded: &Recording, exe: PathBuf, out: &Path) -> Result<Outcome, ReplayError> {
    let mut config = recording::config_from_metadata(&recorded.run, exe, out.to_path_buf())
        .map_err(|e| metadata_error(recorded, e))?;
    let again = out.join("run.mcap");
    config.record = Some(again.clone());
    config.progress = true;
    let report = crate::run::run(&config)?;
    if !report.recording.as_ref().is_some_and(|r| r.complete) {
        return Err(ReplayError::Replay(format!(
            "the run again did not record completely ({})",
            again.display()
        )));
    }
    let replayed = read(&again)?;
    let dt = dt_of(recorded, &recorded.run)?;
    Ok(match compare(recorded, &replayed, dt) {
        None => Outcome::Identical {
            messages: recorded.messages.len(),
        },
        Some(d) => Outcome::Differs(d),
    })
}

/// A message's stream: its channel and, on the bus, its sender (each sender's messages come
/// in the order it sent them).
fn streams(recording: &Recording) -> BTreeMap<(String, u64), Vec<&Message>> {
    let mut by: BTreeMap<(String, u64), Vec<&Message>> = BTreeMap::new();
    for m in &recording.messages {
        let sender = serde_json::from_slice::<Value>(&m.data)
            .ok()
            .and_then(|v| {
                v.pointer("/meta/sender")
                    .or_else(|| v.pointer("/header/meta/sender"))
                    .and_then(Value::as_u64)
            })
            .unwrap_or(0);
        by.entry((m.topic.clone(), sender)).or_default().push(m);
    }
    by
}

/// The first difference between two recordings (smallest tick first), or `None`.
pub fn compare(recorded: &Recording, replayed: &Recording, dt: f64) -> Option<Difference> {
    let tick = |ns: u64| (ns as f64 / (dt * 1e9)).round() as u64;
    let (a, b) = (streams(recorded), streams(replayed));
    let mut first: Option<Difference> = None;
    let mut note = |d: Difference| {
        if first.as_ref().is_none_or(|f| d.tick < f.tick) {
            first = Some(d);
        }
    };
    let keys: std::collections::BTreeSet<_> = a.keys().chain(b.keys()).cloned().collect();
    for key in keys {
        let (xs, ys) = (
            a.get(&key).map_or(&[][..], Vec::as_slice),
            b.get(&key).map_or(&[][..], Vec::as_slice),
        );
        let topic = key.0.clone();
        for (x, y) in xs.iter().zip(ys) {
            if let Some((field, rv, pv)) = differ(x, y) {
                note(Difference {
                    topic: topic.clone(),
                    tick: tick(x.log_time.min(y.log_time)),
                    field,
                    recorded: rv,
                    replayed: pv,
                });
                break;
            }
        }
        if xs.len() != ys.len() {
            let at = xs
                .get(ys.len())
                .or(ys.get(xs.len()))
                .map_or(0, |m| m.log_time);
            note(Difference {
                topic: topic.clone(),
                tick: tick(at),
                field: format!("messages of sender {}", key.1),
                recorded: xs.len().to_string(),
                replayed: ys.len().to_string(),
            });
        }
    }
    first
}

/// Where two messages differ: the field and both values.
fn differ(x: &Message, y: &Message) -> Option<(String, String, String)> {
    if x.log_time != y.log_time {
        return Some((
            "log time (ns)".into(),
            x.log_time.to_string(),
            y.log_time.to_string(),
        ));
    }
    match (
        serde_json::from_slice::<Value>(&x.data),
        serde_json::from_slice::<Value>(&y.data),
    ) {
        (Ok(a), Ok(b)) => first_field(&a, &b, String::new()),
        // The scene (protobuf) has no wall time in it: byte for byte.
        _ => (x.data != y.data).then(|| {
            (
                "scene".into(),
                format!("{} bytes", x.data.len()),
                format!("{} bytes", y.data.len()),
            )
        }),
    }
}

/// The first field (depth first, in field order) where `a` and `b` differ.
fn first_field(a: &Value, b: &Value, path: String) -> Option<(String, String, String)> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in x {
                if VOLATILE.contains(&k.as_str()) {
                    continue;
                }
                let sub = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match y.get(k) {
                    Some(w) => {
                        if let Some(d) = first_field(v, w, sub) {
                            return Some(d);
                        }
                    }
                    None => return Some((sub, v.to_string(), "(absent)".into())),
                }
            }
            None
        }
        (Value::Array(x), Value::Array(y)) => {
            for (i, (v, w)) in x.iter().zip(y).enumerate() {
                if let Some(d) = first_field(v, w, format!("{path}[{i}]")) {
                    return Some(d);
                }
            }
            (x.len() != y.len()).then(|| {
                (
                    format!("{path} length"),
                    x.len().to_string(),
                    y.len().to_string(),
                )
            })
        }
        _ => (a != b).then(|| (path, a.to_string(), b.to_string())),
    }
}

/// One epoch of an open-loop replay.
#[derive(Debug, Clone, Serialize)]
pub struct EpochRow {
    /// The planning epoch.
    pub epoch: u64,
    /// The tick its problem was built from.
    pub tick: u64,
    /// Objective `W` of the recorded assignment, evaluated on the replayed problem.
    pub recorded_objective: Option<f64>,
    /// Objective `W` of the replayed planner's assignment.
    pub replayed_objective: f64,
    /// The recorded planner's solve time, ms.
    pub recorded_solve_ms: Option<f64>,
    /// The replayed planner's solve time, ms.
    pub replayed_solve_ms: f64,
    /// The replayed planner gave every robot the goal the recorded one gave it.
    pub same_assignment: bool,
    /// The replayed Analyzer built the recorded problem (goals and candidates).
    pub same_problem: bool,
}

/// `replay.json`.
#[derive(Debug, Clone, Serialize)]
pub struct OpenLoop {
    /// The recording.
    pub file: String,
    /// The planner replayed.
    pub planner: String,
    /// The planner of the recording.
    pub recorded_planner: String,
    /// Epochs replayed.
    pub epochs: usize,
    /// Epochs whose replayed assignment differs from the recorded one.
    pub differing_epochs: usize,
    /// Epochs whose replayed problem differs from the recorded one (0 unless the Analyzer
    /// changed: it is deterministic).
    pub differing_problems: usize,
    /// Sum of the recorded assignments' objectives.
    pub recorded_objective_sum: f64,
    /// Sum of the replayed assignments' objectives.
    pub replayed_objective_sum: f64,
    /// Every epoch.
    pub per_epoch: Vec<EpochRow>,
}

fn decode<T: serde::de::DeserializeOwned>(
    recording: &Recording,
    m: &Message,
) -> Result<T, FileError> {
    serde_json::from_slice(&m.data).map_err(|e| FileError {
        path: recording.path.clone(),
        reason: format!("{} message at log time {} ns: {e}", m.topic, m.log_time),
    })
}

/// `--planner P`: the open-loop replay into `out/replay.json`.
pub fn open_loop(rec: &Recording, policy: Policy, out: &Path) -> Result<Outcome, ReplayError> {
    let config = recording::config_from_metadata(&rec.run, PathBuf::new(), PathBuf::new())
        .map_err(|e| metadata_error(rec, e))?;
    let scenario = &config.scenario;
    let missing = |what: &str| FileError {
        path: rec.path.clone(),
        reason: format!("no {what} in the recording"),
    };
    let mut map: Option<WorldMap> = None;
    let mut frames: Vec<SliceSample<FrameHeader, RobotSense>> = Vec::new();
    let mut reports: Vec<RobotReport> = Vec::new();
    let mut assignments: BTreeMap<u64, SliceSample<AssignmentHeader, RobotOrder>> = BTreeMap::new();
    let mut problems: BTreeMap<u64, SliceSample<ProblemHeader, Candidate>> = BTreeMap::new();
    for m in &rec.messages {
        match m.topic.as_str() {
            "/bus/map" if map.is_none() => map = Some(decode(rec, m)?),
            "/bus/frame" => frames.push(decode(rec, m)?),
            "/bus/report" => reports.push(decode(rec, m)?),
            "/bus/assignment" => {
                let a: SliceSample<AssignmentHeader, RobotOrder> = decode(rec, m)?;
                assignments.insert(a.header.epoch, a);
            }
            "/bus/problem" => {
                let p: SliceSample<ProblemHeader, Candidate> = decode(rec, m)?;
                problems.insert(p.header.epoch, p);
            }
            _ => {}
        }
    }
    let map = map.ok_or_else(|| missing("map"))?;
    if frames.is_empty() {
        return Err(missing("frame").into());
    }
    let analyzer_config = analyzer_config_for(scenario)?;
    let mut analyzer = analyzer_proc::analyzer::Analyzer::new(analyzer_config, &map)
        .map_err(|e| ReplayError::Replay(format!("Analyzer: {e}")))?;
    let robots = scenario.fleet().count as usize;
    let iterations = config.planner_iterations.max(1);
    let mut planner = Planner::new(
        &PlannerArgs {
            policy,
            seed: scenario.seed(),
            iterations,
            stall_iterations: iterations.div_ceil(2),
            // No wall-time cap, as in a lockstep run: the answer must not depend on load.
            time_cap_ms: 0,
            memory_file: None,
            orphan_check_s: 2.0,
            problem_dir: None,
            bus: BusConfig {
                prefix: String::new(),
                root: PathBuf::new(),
                robots: robots as u32,
                per_process: None,
            },
        },
        None,
    )
    .map_err(|e| ReplayError::Replay(format!("planner: {e}")))?;

    // As the Analyzer process does (`analyzer_proc::process`): at frame t, the assignments
    // sent before it, the losses it shows, then the reports of the ticks before t in robot
    // order, then the tick closes and a problem may be built.
    reports.retain(|r| r.kind != ReportKind::READY);
    reports.sort_by_key(|r| (r.tick, r.meta.sender, r.meta.seq));
    let mut next_report = 0;
    let mut fed_epoch = 0;
    let mut lost_seen = 0;
    let mut rows = Vec::new();
    for frame in frames
        .iter()
        .filter(|f| !f.header.flags.contains(FrameFlags::STOP))
    {
        let tick = frame.header.tick;
        for (epoch, a) in assignments.range(fed_epoch + 1..) {
            if a.header.tick >= tick {
                break;
            }
            fed_epoch = *epoch;
            if let Err(e) = analyzer.on_assignment(&a.header, &a.entries) {
                tracing::debug!(error = %e, "recorded assignment not taken");
            }
        }
        if frame.header.lost != lost_seen {
            lost_seen = frame.header.lost;
            for e in frame
                .entries
                .iter()
                .filter(|e| e.status == BodyStatus::LOST)
            {
                analyzer.robot_lost(e.robot);
            }
        }
        while next_report < reports.len() && reports[next_report].tick < tick {
            if let Err(e) = analyzer.observe(&reports[next_report]) {
                tracing::debug!(error = %e, "report not used");
            }
            next_report += 1;
        }
        if tick > 0 {
            analyzer.end_of_tick(tick - 1);
        }
        if !analyzer.should_plan(tick) {
            continue;
        }
        let (header, candidates) = analyzer.build_problem(tick);
        let problem = to_problem(&header, &candidates)
            .map_err(|e| ReplayError::Replay(format!("problem of epoch {}: {e}", header.epoch)))?;
        let started = Instant::now();
        let answer = planner
            .answer(&header, &problem, robots)
            .map_err(|e| ReplayError::Replay(format!("solve of epoch {}: {e}", header.epoch)))?;
        let replayed_solve_ms = started.elapsed().as_secs_f64() * 1e3;
        let recorded = assignments.get(&header.epoch);
        let recorded_rows = recorded.map(|a| {
            problem
                .robot_ids()
                .iter()
                .map(|&id| {
                    a.entries
                        .get(id as usize)
                        .filter(|o| o.goal != NONE)
                        .map(|o| o.goal as usize)
                })
                .collect::<Vec<_>>()
        });
        let same_assignment = recorded.is_some_and(|a| {
            (0..robots).all(|id| {
                let recorded = a.entries.get(id).map_or(NONE, |o| o.goal);
                let replayed = answer.orders[id].map_or(NONE, |g| g as u32);
                recorded == replayed
            })
        });
        let same_problem = problems
            .get(&header.epoch)
            .is_some_and(|p| p.entries == candidates && p.header.goals() == header.goals());
        rows.push(EpochRow {
            epoch: header.epoch,
            tick,
            recorded_objective: recorded_rows.map(|r| problem.objective(&r)),
            replayed_objective: answer.objective,
            recorded_solve_ms: recorded.map(|a| a.header.solve_us as f64 / 1e3),
            replayed_solve_ms,
            same_assignment,
            same_problem,
        });
    }
    let result = OpenLoop {
        file: rec.path.display().to_string(),
        planner: policy.name().to_string(),
        recorded_planner: config.planner.name().to_string(),
        epochs: rows.len(),
        differing_epochs: rows.iter().filter(|r| !r.same_assignment).count(),
        differing_problems: rows.iter().filter(|r| !r.same_problem).count(),
        recorded_objective_sum: rows.iter().filter_map(|r| r.recorded_objective).sum(),
        replayed_objective_sum: rows.iter().map(|r| r.replayed_objective).sum(),
        per_epoch: rows,
    };
    std::fs::create_dir_all(out).map_err(|source| OutputError {
        path: out.to_path_buf(),
        source,
    })?;
    write_atomic(
        &out.join("replay.json"),
        &serde_json::to_vec_pretty(&result).unwrap_or_default(),
    )?;
    Ok(Outcome::Replayed(result))
}

/// The open-loop replay as a short table: totals, then the first epochs that differ.
pub fn table(r: &OpenLoop) -> String {
    let mut s = format!(
        "open-loop replay of {} (recorded with {}) into {}: {} epochs, {} with another assignment, {} with another problem\n",
        r.file, r.recorded_planner, r.planner, r.epochs, r.differing_epochs, r.differing_problems
    );
    s.push_str(&format!(
        "objective summed over the epochs: recorded {:.4}, replayed {:.4}\n",
        r.recorded_objective_sum, r.replayed_objective_sum
    ));
    s.push_str("| epoch | tick | recorded W | replayed W | recorded solve ms | replayed solve ms | same |\n|---|---|---|---|---|---|---|\n");
    let shown: Vec<&EpochRow> = r
        .per_epoch
        .iter()
        .filter(|e| !e.same_assignment)
        .chain(r.per_epoch.iter().filter(|e| e.same_assignment))
        .take(10)
        .collect();
    for e in shown {
        s.push_str(&format!(
            "| {} | {} | {} | {:.4} | {} | {:.3} | {} |\n",
            e.epoch,
            e.tick,
            e.recorded_objective
                .map_or("–".into(), |w| format!("{w:.4}")),
            e.replayed_objective,
            e.recorded_solve_ms
                .map_or("–".into(), |ms| format!("{ms:.3}")),
            e.replayed_solve_ms,
            if e.same_assignment { "yes" } else { "no" }
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(topic: &str, tick: u64, json: &str) -> Message {
        Message {
            topic: topic.into(),
            log_time: tick * 500_000_000,
            publish_time: 0,
            data: json.as_bytes().to_vec(),
        }
    }

    fn recording(messages: Vec<Message>) -> Recording {
        Recording {
            path: "x.mcap".into(),
            run: BTreeMap::new(),
            messages,
        }
    }

    #[test]
    fn wall_times_do_not_count_and_the_first_difference_is_named() {
        let a = recording(vec![
            message(
                "/bus/report",
                1,
                r#"{"meta":{"sender":3,"sent_ns":1},"tick":1,"position":{"x":1.0,"y":2.0}}"#,
            ),
            message(
                "/bus/report",
                2,
                r#"{"meta":{"sender":3,"sent_ns":2},"tick":2,"position":{"x":1.5,"y":2.0}}"#,
            ),
        ]);
        let same = recording(vec![
            message(
                "/bus/report",
                1,
                r#"{"meta":{"sender":3,"sent_ns":9},"tick":1,"position":{"x":1.0,"y":2.0}}"#,
            ),
            message(
                "/bus/report",
                2,
                r#"{"meta":{"sender":3,"sent_ns":8},"tick":2,"position":{"x":1.5,"y":2.0}}"#,
            ),
        ]);
        assert_eq!(compare(&a, &same, 0.5), None);
        let other = recording(vec![
            message(
                "/bus/report",
                1,
                r#"{"meta":{"sender":3,"sent_ns":9},"tick":1,"position":{"x":1.0,"y":2.0}}"#,
            ),
            message(
                "/bus/report",
                2,
                r#"{"meta":{"sender":3,"sent_ns":8},"tick":2,"position":{"x":1.25,"y":2.0}}"#,
            ),
        ]);
        let d = compare(&a, &other, 0.5).unwrap();
        assert_eq!(d.topic, "/bus/report");
        assert_eq!(d.tick, 2);
        assert_eq!(d.field, "position.x");
        assert_eq!((d.recorded.as_str(), d.replayed.as_str()), ("1.5", "1.25"));
        let shorter = recording(vec![a.messages[0].clone()]);
        let d = compare(&a, &shorter, 0.5).unwrap();
        assert_eq!(d.field, "messages of sender 3");
    }

    #[test]
    fn a_missing_truncated_or_foreign_file_is_named_with_what_is_wrong() {
        let dir = tempfile::tempdir().unwrap();
        let missing = read(&dir.path().join("none.mcap")).unwrap_err();
        assert!(
            missing.to_string().contains("none.mcap: cannot read"),
            "{missing}"
        );
        let foreign = dir.path().join("foreign.mcap");
        std::fs::write(&foreign, b"PK\x03\x04 not a recording").unwrap();
        let e = read(&foreign).unwrap_err();
        assert!(e.to_string().contains("not an MCAP file"), "{e}");
        let truncated = dir.path().join("cut.mcap");
        let mut bytes = mcap::MAGIC.to_vec();
        bytes.extend_from_slice(&[0u8; 40]);
        std::fs::write(&truncated, bytes).unwrap();
        let e = read(&truncated).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
    }
}

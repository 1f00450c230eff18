//! Recording and replay with the real binary: a recorded run read back with an MCAP reader
//! (the `mcap` crate and the Foxglove schemas' protobuf types, not the recorder's own), its
//! counts against ticks and robots, the scene's entities, simulated log times; a recorded
//! run's timeline is the unrecorded one's; `replay --check` says identical and fails on a
//! recording whose messages are not its metadata's run; the open-loop replay; unusable files;
//! the recorder's death.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use common::{orchestrator, scenario};
use foxglove::Decode;
use foxglove::messages::SceneUpdate;
use serde_json::Value;

const LIMIT: Duration = Duration::from_secs(300);
const ROBOTS: usize = 20;
const TICKS: u64 = 60;
/// small.toml's tick.
const DT_NS: u64 = 500_000_000;

fn small_run(seed: &str, extra: &[&str]) -> common::Run {
    small_run_of(TICKS, seed, extra)
}

fn small_run_of(ticks: u64, seed: &str, extra: &[&str]) -> common::Run {
    let small = scenario("small.toml");
    let robots = ROBOTS.to_string();
    let ticks = ticks.to_string();
    let mut args = vec![
        "run",
        "--scenario",
        small.to_str().unwrap(),
        "--robots",
        &robots,
        "--ticks",
        &ticks,
        "--seed",
        seed,
        "--quiet",
    ];
    args.extend(common::UNREACHED_BOUND);
    args.extend_from_slice(extra);
    let run = orchestrator(&args, LIMIT);
    assert!(
        run.status().success(),
        "run failed: {}\n{}",
        run.stdout(),
        run.stderr()
    );
    run
}

/// One message as a reader of the format sees it.
struct Read {
    topic: String,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

fn read_mcap(path: &Path) -> (mcap::Summary, BTreeMap<String, String>, Vec<Read>) {
    let data = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&data).unwrap().expect("a summary");
    let index = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "run")
        .expect("metadata record run");
    let run = mcap::read::metadata(&data, index).unwrap().metadata;
    let messages = mcap::MessageStream::new(&data)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            Read {
                topic: m.channel.topic.clone(),
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.into_owned(),
            }
        })
        .collect();
    (summary, run, messages)
}

fn json(m: &Read) -> Value {
    serde_json::from_slice(&m.data).unwrap()
}

fn replay(args: &[&str]) -> std::process::Output {
    Command::new(common::ORCHESTRATOR)
        .arg("replay")
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap()
}

#[test]
fn a_recorded_run_reads_back_whole_and_changes_nothing() {
    let plain = small_run("7", &[]);
    let recorded = small_run("7", &["--record"]);
    // Recording does not change the run.
    assert_eq!(plain.read("timeline.csv"), recorded.read("timeline.csv"));
    let report = recorded.report();
    let summary = report.recording.clone().expect("recording summary");
    assert!(summary.complete, "{summary:?}");
    assert_eq!(
        (summary.dropped, summary.rejected, summary.missed_ticks),
        (0, 0, 0)
    );
    assert!(!summary.recorder_lost);

    let file = recorded.out().join("run.mcap");
    let (mcap_summary, run, messages) = read_mcap(&file);
    // Seekable: zstd chunks with message indexes, and a summary that counts every message.
    assert!(!mcap_summary.chunk_indexes.is_empty());
    let mut indexed = std::collections::BTreeSet::new();
    for chunk in &mcap_summary.chunk_indexes {
        assert_eq!(chunk.compression, "zstd");
        indexed.extend(chunk.message_index_offsets.keys().copied());
    }
    // Every channel's messages are indexed (the first chunk, closed by the metadata record,
    // holds only the schemas and channels).
    assert_eq!(indexed.len(), mcap_summary.channels.len());
    let stats = mcap_summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, messages.len() as u64);
    assert_eq!(summary.messages, messages.len() as u64);
    let mut topics: Vec<String> = mcap_summary
        .channels
        .values()
        .map(|c| c.topic.clone())
        .collect();
    topics.sort();
    for t in [
        "/world",
        "/bus/map",
        "/bus/frame",
        "/bus/report",
        "/bus/problem",
        "/bus/assignment",
        "/bus/analyzer-status",
        "/bus/presence",
    ] {
        assert!(topics.iter().any(|x| x == t), "{t} in {topics:?}");
    }
    for c in mcap_summary.channels.values() {
        let schema = c.schema.as_ref().expect("every channel has a schema");
        if c.topic == "/world" {
            assert_eq!(
                (schema.name.as_str(), schema.encoding.as_str()),
                ("foxglove.SceneUpdate", "protobuf")
            );
        } else {
            assert_eq!(c.message_encoding, "json");
            assert_eq!(schema.encoding, "jsonschema");
            let s: Value = serde_json::from_slice(&schema.data).unwrap();
            assert!(s["properties"].is_object(), "{}", c.topic);
        }
    }
    // The metadata record `run`.
    assert_eq!(run["seed"], "7");
    assert!(run["scenario"].contains("[arena]"), "the scenario's text");
    let options: Value = serde_json::from_str(&run["options"]).unwrap();
    assert_eq!(options["robots"], ROBOTS as u64);
    assert_eq!(options["planner"], "fips");
    assert!(!run["version"].is_empty());

    let on = |topic: &'static str| messages.iter().filter(move |m| m.topic == topic);
    // Lossless: every frame (and the stop frame), every robot's answer to every tick.
    assert_eq!(on("/bus/frame").count() as u64, TICKS + 1);
    let tick_reports: Vec<Value> = on("/bus/report")
        .map(json)
        .filter(|r| r["kind"] == 2)
        .collect();
    assert_eq!(tick_reports.len(), ROBOTS * TICKS as usize);
    for t in 0..TICKS {
        let answered = tick_reports.iter().filter(|r| r["tick"] == t).count();
        assert_eq!(answered, ROBOTS, "tick {t}");
    }
    assert_eq!(on("/bus/analyzer-status").count() as u64, TICKS);
    assert_eq!(on("/bus/problem").count() as u64, report.planner.epochs);
    assert_eq!(on("/bus/assignment").count() as u64, report.planner.epochs);
    // Simulated log times; publish time = the sender's stamp.
    for m in on("/bus/report") {
        let r = json(m);
        assert_eq!(m.publish_time, r["meta"]["sent_ns"].as_u64().unwrap());
        if r["kind"] == 2 {
            assert_eq!(m.log_time, r["tick"].as_u64().unwrap() * DT_NS);
        }
    }
    for m in on("/bus/frame") {
        let f = json(m);
        assert_eq!(
            f["entries"].as_array().unwrap().len(),
            if f["header"]["flags"] == 1 { 0 } else { ROBOTS }
        );
        if f["header"]["flags"] == 0 {
            assert_eq!(m.log_time, f["header"]["tick"].as_u64().unwrap() * DT_NS);
        }
    }
    // The world: one scene per tick, logged at tick × dt, an entity per robot, fire and wall.
    let scenes: Vec<(u64, SceneUpdate)> = on("/world")
        .map(|m| (m.log_time, SceneUpdate::decode(&m.data[..]).unwrap()))
        .collect();
    assert_eq!(scenes.len() as u64, TICKS);
    let mut lines = 0;
    for (t, (log_time, scene)) in scenes.iter().enumerate() {
        assert_eq!(*log_time, t as u64 * DT_NS);
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        for id in 0..ROBOTS {
            assert!(ids.contains(&format!("robot/{id}").as_str()), "tick {t}");
        }
        assert!(ids.iter().any(|i| i.starts_with("wall/")));
        assert!(
            ids.iter().all(|i| i.starts_with("robot/")
                || i.starts_with("fire/")
                || i.starts_with("wall/"))
        );
        for e in scene.entities.iter().filter(|e| e.id.starts_with("robot/")) {
            let meta: BTreeMap<&str, &str> = e
                .metadata
                .iter()
                .map(|kv| (kv.key.as_str(), kv.value.as_str()))
                .collect();
            assert!(meta.contains_key("battery") && meta.contains_key("type"));
            let goal = meta["goal"];
            // A line to its goal exactly when an active robot has one.
            if goal != "none" && meta["status"] == "active" {
                assert_eq!(e.lines.len(), 1, "{} at tick {t}", e.id);
                lines += 1;
            } else {
                assert!(e.lines.is_empty());
            }
        }
    }
    assert!(lines > 0, "the planner assigned robots");
    // Fires appear as entities while they burn.
    let burning = scenes[0]
        .1
        .entities
        .iter()
        .filter(|e| e.id.starts_with("fire/"))
        .count();
    assert_eq!(
        burning,
        report
            .threats
            .iter()
            .filter(|t| t.appeared_tick == 0)
            .count()
    );
    recorded.assert_nothing_left();
    plain.assert_nothing_left();
}

#[test]
fn replay_check_is_identical_on_a_recording_and_fails_on_a_forged_one() {
    let run = small_run("7", &["--record"]);
    let file = run.out().join("run.mcap");
    let out = run.dir.path().join("check");
    let check = replay(&[
        file.to_str().unwrap(),
        "--check",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&check.stdout);
    assert!(
        check.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&check.stderr)
    );
    let (_, _, messages) = read_mcap(&file);
    assert!(
        stdout.contains(&format!("replay: identical ({} messages)", messages.len())),
        "{stdout}"
    );

    // Seed 8's messages under seed 7's metadata: the run again (seed 7) differs.
    let other = small_run("8", &["--record"]);
    let forged = run.dir.path().join("forged.mcap");
    forge(&other.out().join("run.mcap"), &file, &forged);
    let out = run.dir.path().join("check-forged");
    let check = replay(&[
        forged.to_str().unwrap(),
        "--check",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&check.stdout);
    assert_eq!(check.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("replay: differs: /"), "{stdout}");
    assert!(
        stdout.contains(" at tick ") && stdout.contains("recorded") && stdout.contains("replayed"),
        "{stdout}"
    );
    run.assert_nothing_left();
    other.assert_nothing_left();
}

/// Writes `out`: the messages of `messages_of` under the metadata of `metadata_of`.
fn forge(messages_of: &Path, metadata_of: &Path, out: &Path) {
    let (_, run, _) = read_mcap(metadata_of);
    let data = std::fs::read(messages_of).unwrap();
    let mut w =
        mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(out).unwrap())).unwrap();
    for m in mcap::MessageStream::new(&data).unwrap() {
        w.write(&m.unwrap()).unwrap();
    }
    w.write_metadata(&mcap::records::Metadata {
        name: "run".into(),
        metadata: run,
    })
    .unwrap();
    w.finish().unwrap();
}

#[test]
fn the_open_loop_replay_rebuilds_every_problem_and_the_same_planner_agrees() {
    let run = small_run("7", &["--record"]);
    let report = run.report();
    let file = run.out().join("run.mcap");
    for planner in ["fips", "greedy"] {
        let out = run.dir.path().join(format!("open-{planner}"));
        let r = replay(&[
            file.to_str().unwrap(),
            "--planner",
            planner,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        assert!(String::from_utf8_lossy(&r.stdout).contains("| epoch |"));
        let j: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("replay.json")).unwrap())
                .unwrap();
        assert_eq!(j["epochs"], report.planner.epochs, "{planner}");
        assert_eq!(j["differing_problems"], 0, "the Analyzer is deterministic");
        assert_eq!(
            j["per_epoch"].as_array().unwrap().len() as u64,
            report.planner.epochs
        );
        if planner == "fips" {
            assert_eq!(j["differing_epochs"], 0, "the recorded planner, replayed");
        }
    }
    run.assert_nothing_left();
}

#[test]
fn a_missing_truncated_or_foreign_file_is_one_line_and_exit_2() {
    let run = small_run("7", &["--record"]);
    let dir = run.dir.path();
    let file = run.out().join("run.mcap");
    let bytes = std::fs::read(&file).unwrap();
    let truncated = dir.join("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let foreign = run.out().join("final.png");
    for (path, says) in [
        (dir.join("missing.mcap"), "cannot read"),
        (truncated, "truncated"),
        (foreign, "not an MCAP file"),
    ] {
        let r = replay(&[path.to_str().unwrap(), "--check"]);
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(
            stderr.contains(path.to_str().unwrap()) && stderr.contains(says),
            "{stderr}"
        );
    }
    run.assert_nothing_left();
}

#[test]
fn the_run_goes_on_when_the_recorder_dies() {
    let plain = small_run("7", &[]);
    let run = small_run("7", &["--record", "--kill", "recorder@30"]);
    assert_eq!(plain.read("timeline.csv"), run.read("timeline.csv"));
    let report = run.report();
    let r = report.recording.expect("recording summary");
    assert!(r.recorder_lost && !r.complete, "{r:?}");
    let fault = &report.faults[0];
    assert_eq!(
        (fault.detected_tick, fault.target.as_str()),
        (Some(30), "recorder")
    );
    assert_eq!(report.ticks as u64, TICKS);
    // What it wrote is an unfinished file.
    let check = replay(&[run.out().join("run.mcap").to_str().unwrap(), "--check"]);
    assert_eq!(check.status.code(), Some(2));
    run.assert_nothing_left();
}

#[test]
fn a_realtime_recording_counts_what_it_could_not_take() {
    let run = small_run_of(6, "7", &["--record", "--clock", "realtime"]);
    let r = run.report().recording.expect("recording summary");
    assert!(r.complete, "{r:?}");
    // Not waited for: what overflowed is counted in `dropped` (at this pace, usually none);
    // what was taken is in the file.
    let (_, _, messages) = read_mcap(&run.out().join("run.mcap"));
    let frames = messages.iter().filter(|m| m.topic == "/bus/frame").count();
    assert!((1..=7).contains(&frames), "{frames} frames");
    assert_eq!(r.messages, messages.len() as u64);
    run.assert_nothing_left();
}

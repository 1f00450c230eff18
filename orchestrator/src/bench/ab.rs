//! `bench-ab`: this binary against a baseline binary, the two swarms running at the same time.
//!
//! On a machine whose speed moves by a third within minutes (a virtual machine whose host runs
//! other tenants), runs taken one after the other compare the machine's moments more than the
//! binaries. Two swarms started together share every moment: each round starts both runs of
//! the same scenario at once, one from each binary (which one is started first alternates), and
//! compares what each reports in `report.json`. The figure that matters is the ratio within a
//! round; its median over the rounds is the result. Both swarms load the machine together, so
//! the absolute figures are those of twice the robots; for a 1000-process comparison give 500
//! robots.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};

use benchkit::load_average;
use serde::Serialize;

use crate::bench::scale::median;
use crate::report::{OutputError, write_atomic};

/// What `bench-ab` can fail on; each names the binary or file and the reason.
#[derive(Debug, thiserror::Error)]
pub enum AbError {
    /// A binary could not be started.
    #[error("cannot start `{program}`: {source}")]
    Spawn {
        /// The binary.
        program: String,
        /// Why.
        source: std::io::Error,
    },
    /// A run ended without success.
    #[error("`{program} run` ({side}, round {round}) ended with {status}: {stderr}")]
    Failed {
        /// The binary.
        program: String,
        /// `ours` or `baseline`.
        side: &'static str,
        /// The round.
        round: u32,
        /// How it ended.
        status: ExitStatus,
        /// The last lines it wrote to stderr.
        stderr: String,
    },
    /// A run's `report.json` lacks a figure or is not JSON.
    #[error("{path}: {reason}")]
    Report {
        /// The file.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A directory, a run's log or the result could not be written.
    #[error(transparent)]
    Output(#[from] crate::report::OutputError),
    /// Waiting for a run failed.
    #[error("waiting for `{program}`: {source}")]
    Wait {
        /// The binary.
        program: String,
        /// Why.
        source: std::io::Error,
    },
}

/// The two binaries, the `run` arguments both get and how many rounds.
#[derive(Debug, Clone)]
pub struct AbConfig {
    /// This binary.
    pub ours: PathBuf,
    /// The binary compared with.
    pub baseline: PathBuf,
    /// Arguments after `run` (not `--out`), the same for both.
    pub run_args: Vec<OsString>,
    /// Rounds; each starts both runs together.
    pub rounds: u32,
    /// `<out>/round-<k>/{ours,baseline}/` hold the runs, `<out>/bench-ab.json` the result.
    pub out_dir: PathBuf,
}

/// What one run reported.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AbRun {
    /// Ticks per second of wall time in the tick loop.
    pub ticks_per_s: f64,
    /// Tick time p50, milliseconds.
    pub tick_p50_ms: f64,
    /// CPU per robot per tick, microseconds.
    pub robot_cpu_us_per_tick: f64,
    /// The orchestrator's CPU per tick, microseconds.
    pub orchestrator_cpu_us_per_tick: f64,
    /// The Analyzer's CPU per tick, microseconds (none without an Analyzer in the run).
    pub analyzer_cpu_us_per_tick: Option<f64>,
}

/// One round: both runs and whether they wrote the same timeline.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AbRound {
    /// True if ours was started first.
    pub ours_first: bool,
    /// This binary's run.
    pub ours: AbRun,
    /// The baseline's run.
    pub baseline: AbRun,
    /// True if both wrote the same `timeline.csv`, byte for byte.
    pub same_timeline: bool,
}

/// `bench-ab.json`: the rounds and the medians of ours over the baseline within a round.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AbBench {
    /// The baseline binary.
    pub baseline: String,
    /// The `run` arguments.
    pub run_args: Vec<String>,
    /// Every round.
    pub rounds: Vec<AbRound>,
    /// Median over the rounds of ours / baseline: robot CPU per tick (below 1: ours cheaper).
    pub robot_cpu_ratio: f64,
    /// The same for the orchestrator's CPU per tick.
    pub orchestrator_cpu_ratio: f64,
    /// The same for the Analyzer's CPU per tick (NaN, `null` in the JSON, without one).
    pub analyzer_cpu_ratio: f64,
    /// The same for ticks per second (above 1: ours faster).
    pub ticks_per_s_ratio: f64,
    /// `/proc/loadavg` before the first round and after the last.
    pub load_before: String,
    /// See `load_before`.
    pub load_after: String,
}

/// A started run, killed and reaped if dropped before it ended (the other run failed).
struct Started {
    child: Child,
    program: String,
    side: &'static str,
    out: PathBuf,
    /// Its stderr, in a file: a pipe not read while the other run is waited for could fill
    /// and stall this run mid-measurement.
    log: PathBuf,
}

impl Started {
    fn spawn(
        program: &Path,
        side: &'static str,
        config: &AbConfig,
        out: PathBuf,
    ) -> Result<Self, AbError> {
        let name = program.display().to_string();
        let log = out.with_extension("log");
        let log_err = |source| OutputError {
            path: log.clone(),
            source,
        };
        if let Some(dir) = log.parent() {
            std::fs::create_dir_all(dir).map_err(log_err)?;
        }
        let stderr = std::fs::File::create(&log).map_err(log_err)?;
        let mut cmd = Command::new(program);
        cmd.arg("run")
            .args(&config.run_args)
            .arg("--quiet")
            .arg("--out")
            .arg(&out);
        // Told to leave (and so to end its swarm) if this bench dies.
        crate::swarm::supervised(&mut cmd);
        let child = cmd
            .stderr(stderr)
            .spawn()
            .map_err(|source| AbError::Spawn {
                program: name.clone(),
                source,
            })?;
        Ok(Self {
            child,
            program: name,
            side,
            out,
            log,
        })
    }

    fn finish(mut self, round: u32) -> Result<(AbRun, Vec<u8>), AbError> {
        let status = self.child.wait().map_err(|source| AbError::Wait {
            program: self.program.clone(),
            source,
        })?;
        if !status.success() {
            let text = std::fs::read(&self.log).unwrap_or_default();
            let text = String::from_utf8_lossy(&text);
            let tail: Vec<&str> = text.lines().rev().take(5).collect();
            return Err(AbError::Failed {
                program: self.program.clone(),
                side: self.side,
                round,
                status,
                stderr: tail.into_iter().rev().collect::<Vec<_>>().join("\n"),
            });
        }
        let run = read_run(&self.out.join("report.json"))?;
        // A missing timeline compares as empty: unequal to a written one.
        let timeline = std::fs::read(self.out.join("timeline.csv")).unwrap_or_default();
        Ok((run, timeline))
    }
}

impl Drop for Started {
    fn drop(&mut self) {
        // Still running (a wait keeps the status it took): killed and reaped; its robots are
        // told to leave when it dies.
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// The figures of one `report.json`, by name, so that a baseline built before a field was
/// added fails with the field's name rather than a parse error.
pub fn read_run(path: &Path) -> Result<AbRun, AbError> {
    let err = |reason: String| AbError::Report {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
    let json: serde_json::Value =
        serde_json::from_slice(&text).map_err(|e| err(format!("not JSON: {e}")))?;
    let figure = |pointer: &str| {
        json.pointer(pointer)
            .and_then(serde_json::Value::as_f64)
            .filter(|v| v.is_finite())
            .ok_or_else(|| err(format!("no number at `{pointer}`")))
    };
    Ok(AbRun {
        ticks_per_s: figure("/ticks_per_s")?,
        tick_p50_ms: figure("/tick_ms/p50")?,
        robot_cpu_us_per_tick: figure("/robot_cpu_us_per_tick")?,
        orchestrator_cpu_us_per_tick: figure("/cpu_us_per_tick/orchestrator")?,
        analyzer_cpu_us_per_tick: figure("/cpu_us_per_tick/analyzer").ok(),
    })
}

/// Runs the rounds, writes `<out>/bench-ab.json` and returns it.
pub fn bench(
    config: &AbConfig,
    mut progress: impl FnMut(u32, &AbRound),
) -> Result<AbBench, AbError> {
    let load_before = load_average();
    let mut rounds = Vec::new();
    for round in 0..config.rounds.max(1) {
        let dir = config.out_dir.join(format!("round-{round}"));
        let ours_first = round % 2 == 0;
        let start = |ours: bool| {
            let (program, side) = if ours {
                (&config.ours, "ours")
            } else {
                (&config.baseline, "baseline")
            };
            Started::spawn(program, side, config, dir.join(side))
        };
        // Both start before either is waited for; a failure to start the second drops (kills)
        // the first.
        let first = start(ours_first)?;
        let second = start(!ours_first)?;
        let (ours, baseline) = if ours_first {
            (first, second)
        } else {
            (second, first)
        };
        let ours = ours.finish(round);
        let baseline = baseline.finish(round)?;
        let ours = ours?;
        let r = AbRound {
            ours_first,
            ours: ours.0,
            baseline: baseline.0,
            same_timeline: ours.1 == baseline.1,
        };
        progress(round, &r);
        rounds.push(r);
    }
    let ratio = |f: fn(&AbRun) -> Option<f64>| {
        let ratios: Vec<f64> = rounds
            .iter()
            .filter_map(|r| Some(f(&r.ours)? / f(&r.baseline)?))
            .filter(|v| v.is_finite())
            .collect();
        if ratios.is_empty() {
            f64::NAN
        } else {
            median(ratios)
        }
    };
    let bench = AbBench {
        baseline: config.baseline.display().to_string(),
        run_args: config
            .run_args
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect(),
        robot_cpu_ratio: ratio(|r| Some(r.robot_cpu_us_per_tick)),
        orchestrator_cpu_ratio: ratio(|r| Some(r.orchestrator_cpu_us_per_tick)),
        analyzer_cpu_ratio: ratio(|r| r.analyzer_cpu_us_per_tick),
        ticks_per_s_ratio: ratio(|r| Some(r.ticks_per_s)),
        rounds,
        load_before,
        load_after: load_average(),
    };
    let json = serde_json::to_vec_pretty(&bench).unwrap_or_default();
    write_atomic(&config.out_dir.join("bench-ab.json"), &json)?;
    Ok(bench)
}

/// The rounds as a Markdown table, then the medians.
pub fn table(bench: &AbBench) -> String {
    let mut out = String::from(
        "| round | started first | ours ticks/s | baseline ticks/s | ours robot CPU µs/tick | baseline robot CPU µs/tick | ratio | ours orchestrator µs/tick | baseline orchestrator µs/tick | same timeline |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (k, r) in bench.rounds.iter().enumerate() {
        out.push_str(&format!(
            "| {k} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.3} | {:.0} | {:.0} | {} |\n",
            if r.ours_first { "ours" } else { "baseline" },
            r.ours.ticks_per_s,
            r.baseline.ticks_per_s,
            r.ours.robot_cpu_us_per_tick,
            r.baseline.robot_cpu_us_per_tick,
            r.ours.robot_cpu_us_per_tick / r.baseline.robot_cpu_us_per_tick,
            r.ours.orchestrator_cpu_us_per_tick,
            r.baseline.orchestrator_cpu_us_per_tick,
            if r.same_timeline { "yes" } else { "no" },
        ));
    }
    out.push_str(&format!(
        "\nmedian of ours / baseline within a round: robot CPU per tick {:.3}, orchestrator CPU per tick {:.3}, Analyzer CPU per tick {:.3}, ticks/s {:.3}\n",
        bench.robot_cpu_ratio,
        bench.orchestrator_cpu_ratio,
        bench.analyzer_cpu_ratio,
        bench.ticks_per_s_ratio
    ));
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_report_gives_its_figures_and_a_missing_one_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("report.json");
        std::fs::write(
            &path,
            r#"{"ticks_per_s": 56.5, "tick_ms": {"p50": 16.9, "p99": 30.1},
                "robot_cpu_us_per_tick": 27.9, "cpu_us_per_tick": {"orchestrator": 2862.0}}"#,
        )
        .unwrap();
        let run = read_run(&path).unwrap();
        assert_eq!(run.ticks_per_s, 56.5);
        assert_eq!(run.tick_p50_ms, 16.9);
        assert_eq!(run.robot_cpu_us_per_tick, 27.9);
        assert_eq!(run.orchestrator_cpu_us_per_tick, 2862.0);
        assert_eq!(run.analyzer_cpu_us_per_tick, None);
        std::fs::write(&path, r#"{"ticks_per_s": 56.5, "tick_ms": {"p50": 16.9}}"#).unwrap();
        let e = read_run(&path).unwrap_err().to_string();
        assert!(
            e.contains("report.json") && e.contains("/robot_cpu_us_per_tick"),
            "{e}"
        );
        std::fs::write(&path, "not json").unwrap();
        let e = read_run(&path).unwrap_err().to_string();
        assert!(e.contains("not JSON"), "{e}");
    }
}

//! `orchestrator bench-scale`: the same scenario at several swarm sizes, side by side in one
//! sitting, so that the cost of a larger swarm reads as a ratio to the smaller one (the machine
//! is shared; absolute figures move with its load, ratios taken together much less).

use std::path::PathBuf;

use benchkit::load_average;
use serde::Serialize;

use crate::config::RunConfig;
use crate::error::RunError;
use crate::report::{Report, write_atomic};
use crate::run::run;
use crate::scenario::Scenario;

/// One swarm size of the benchmark: `N` robots, `K` to a process (`N/K` on the command line;
/// `N` alone is one per process).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SwarmShape {
    /// Robots.
    pub robots: u32,
    /// Robots per robot process.
    pub per_process: u32,
}

impl std::str::FromStr for SwarmShape {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let number = |t: &str, what: &str| {
            t.trim()
                .parse::<u32>()
                .ok()
                .filter(|&n| n > 0)
                .ok_or_else(|| format!("`{text}`: {what} must be a whole number above 0"))
        };
        let (robots, per_process) = match text.split_once('/') {
            Some((n, k)) => (number(n, "robots")?, number(k, "robots per process")?),
            None => (number(text, "robots")?, 1),
        };
        Ok(Self {
            robots,
            per_process,
        })
    }
}

impl std::fmt::Display for SwarmShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.per_process {
            1 => write!(f, "{}", self.robots),
            k => write!(f, "{}/{k}", self.robots),
        }
    }
}

/// What a scale benchmark needs.
#[derive(Debug, Clone)]
pub struct ScaleConfig {
    /// Scenario (overrides applied); its robot count is replaced by each of `sizes`.
    pub scenario: Scenario,
    /// Swarm sizes, in table order.
    pub sizes: Vec<SwarmShape>,
    /// Runs per size; the sizes take turns, so that a change of the machine's load falls on
    /// all of them.
    pub rounds: u32,
    /// Where the runs and the table go.
    pub out_dir: PathBuf,
    /// The run settings every run shares (scenario and out_dir are set per run).
    pub base: RunConfig,
}

/// One swarm size: medians over its runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScaleRow {
    /// Robots.
    pub robots: u32,
    /// Robots per robot process.
    pub robots_per_process: u32,
    /// Runs taken.
    pub runs: usize,
    /// Ticks per second of wall time in the tick loop.
    pub ticks_per_s: f64,
    /// Tick time p50, milliseconds.
    pub tick_p50_ms: f64,
    /// Tick time p99, milliseconds.
    pub tick_p99_ms: f64,
    /// Spawn to frame 0, seconds.
    pub startup_s: f64,
    /// Robot RSS p50, MiB.
    pub rss_mib_p50: f64,
    /// Robot PSS p50, MiB.
    pub pss_mib_p50: f64,
    /// CPU per robot per tick over the tick loop, microseconds.
    pub robot_cpu_us_per_tick: f64,
    /// CPU of the orchestrator's tick thread per tick, microseconds.
    pub orchestrator_cpu_us_per_tick: Option<f64>,
    /// CPU of the Analyzer per tick, microseconds.
    pub analyzer_cpu_us_per_tick: Option<f64>,
    /// CPU of the planner per tick, microseconds.
    pub planner_cpu_us_per_tick: Option<f64>,
    /// Robot-ticks that missed the tick bound, summed over the runs.
    pub missed_ticks: u64,
    /// True if every run of this size wrote the same timeline.
    pub timelines_identical: bool,
}

/// `bench-scale.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScaleBench {
    /// Scenario name.
    pub scenario: String,
    /// Ticks per run.
    pub ticks: u32,
    /// Runs per size.
    pub rounds: u32,
    /// One row per size.
    pub rows: Vec<ScaleRow>,
    /// Tick p50 of each size over the first size's.
    pub tick_p50_ratio: Vec<f64>,
    /// `/proc/loadavg` before the first run and after the last.
    pub load_before: String,
    /// See `load_before`.
    pub load_after: String,
}

/// Runs every size `rounds` times (sizes taking turns), writes each run into
/// `<out>/robots-<n>/round-<k>/`, the table into `<out>/bench-scale.json`, and returns it.
pub fn bench(
    config: &ScaleConfig,
    mut progress: impl FnMut(SwarmShape, u32, &Report),
) -> Result<ScaleBench, RunError> {
    let load_before = load_average();
    let mut reports: Vec<Vec<Report>> = vec![Vec::new(); config.sizes.len()];
    let mut timelines: Vec<Vec<Vec<u8>>> = vec![Vec::new(); config.sizes.len()];
    for round in 0..config.rounds.max(1) {
        for (k, &size) in config.sizes.iter().enumerate() {
            let out_dir = config
                .out_dir
                .join(format!("robots-{}-per-{}", size.robots, size.per_process))
                .join(format!("round-{round}"));
            let run_config = RunConfig {
                scenario: config
                    .scenario
                    .with_overrides(Some(size.robots), None, None)?,
                out_dir: out_dir.clone(),
                progress: false,
                robots_per_process: size.per_process,
                ..config.base.clone()
            };
            let report = run(&run_config)?;
            progress(size, round, &report);
            // A missing timeline compares as empty: unequal to a written one.
            timelines[k].push(std::fs::read(out_dir.join("timeline.csv")).unwrap_or_default());
            reports[k].push(report);
        }
    }
    let rows: Vec<ScaleRow> = config
        .sizes
        .iter()
        .zip(&reports)
        .zip(&timelines)
        .map(|((&size, runs), lines)| row(size, runs, lines))
        .collect();
    let first = rows.first().map_or(0.0, |r| r.tick_p50_ms);
    let bench = ScaleBench {
        scenario: config.scenario.name().to_string(),
        ticks: config.scenario.ticks(),
        rounds: config.rounds.max(1),
        tick_p50_ratio: rows
            .iter()
            .map(|r| {
                if first > 0.0 {
                    r.tick_p50_ms / first
                } else {
                    0.0
                }
            })
            .collect(),
        rows,
        load_before,
        load_after: load_average(),
    };
    let json = serde_json::to_vec_pretty(&bench).unwrap_or_default();
    write_atomic(&config.out_dir.join("bench-scale.json"), &json)?;
    Ok(bench)
}

fn row(size: SwarmShape, runs: &[Report], timelines: &[Vec<u8>]) -> ScaleRow {
    let med = |f: &dyn Fn(&Report) -> f64| median(runs.iter().map(f).collect());
    // The median of a figure some runs may lack (a process that did not run throughout).
    let some = |f: &dyn Fn(&Report) -> Option<f64>| {
        let v: Vec<f64> = runs.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| median(v))
    };
    ScaleRow {
        robots: size.robots,
        robots_per_process: size.per_process,
        runs: runs.len(),
        ticks_per_s: med(&|r| r.ticks_per_s),
        tick_p50_ms: med(&|r| r.tick_ms.p50),
        tick_p99_ms: med(&|r| r.tick_ms.p99),
        startup_s: med(&|r| r.startup_s),
        rss_mib_p50: med(&|r| r.robot_resources.rss_mib_p50),
        pss_mib_p50: med(&|r| r.robot_resources.pss_mib_p50),
        robot_cpu_us_per_tick: med(&|r| r.robot_cpu_us_per_tick),
        orchestrator_cpu_us_per_tick: some(&|r| r.cpu_us_per_tick.orchestrator),
        analyzer_cpu_us_per_tick: some(&|r| r.cpu_us_per_tick.analyzer),
        planner_cpu_us_per_tick: some(&|r| r.cpu_us_per_tick.planner),
        missed_ticks: runs.iter().map(|r| r.bus.missed_ticks).sum(),
        timelines_identical: timelines.windows(2).all(|w| w[0] == w[1]),
    }
}

/// The median (the mean of the middle two for an even count; 0 if empty).
pub(crate) fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => 0.0,
        _ if n % 2 == 1 => values[n / 2],
        _ => (values[n / 2 - 1] + values[n / 2]) / 2.0,
    }
}

/// The table as Markdown.
pub fn table(bench: &ScaleBench) -> String {
    let mut out = String::from(
        "| robots | per process | ticks/s | tick p50 ms | tick p99 ms | p50 / first | startup s | process RSS p50 MiB | PSS p50 MiB | robot CPU µs/tick | orchestrator CPU µs/tick | Analyzer CPU µs/tick | planner CPU µs/tick | missed | same timelines |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let us = |v: Option<f64>| v.map_or_else(|| "–".to_string(), |us| format!("{us:.0}"));
    for (r, ratio) in bench.rows.iter().zip(&bench.tick_p50_ratio) {
        out.push_str(&format!(
            "| {} | {} | {:.1} | {:.3} | {:.3} | {:.1}× | {:.2} | {:.1} | {:.1} | {:.1} | {} | {} | {} | {} | {} |\n",
            r.robots,
            r.robots_per_process,
            r.ticks_per_s,
            r.tick_p50_ms,
            r.tick_p99_ms,
            ratio,
            r.startup_s,
            r.rss_mib_p50,
            r.pss_mib_p50,
            r.robot_cpu_us_per_tick,
            us(r.orchestrator_cpu_us_per_tick),
            us(r.analyzer_cpu_us_per_tick),
            us(r.planner_cpu_us_per_tick),
            r.missed_ticks,
            if r.runs < 2 {
                "–"
            } else if r.timelines_identical {
                "yes"
            } else {
                "no"
            },
        ));
    }
    out.push_str(&format!(
        "\n{} ticks per run, {} round(s); load before {}, after {}\n",
        bench.ticks, bench.rounds, bench.load_before, bench.load_after
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_read_as_robots_or_robots_per_process() {
        let shape = |t: &str| t.parse::<SwarmShape>();
        assert_eq!(
            shape("1000"),
            Ok(SwarmShape {
                robots: 1000,
                per_process: 1
            })
        );
        assert_eq!(
            shape("10000/100"),
            Ok(SwarmShape {
                robots: 10000,
                per_process: 100
            })
        );
        assert_eq!(shape("10000/100").unwrap().to_string(), "10000/100");
        assert_eq!(shape("100").unwrap().to_string(), "100");
        for bad in ["", "0", "10/0", "x", "10/", "/4", "-3", "1/2/3"] {
            assert!(shape(bad).is_err(), "{bad:?} was taken");
        }
    }

    #[test]
    fn the_median_takes_the_middle() {
        assert_eq!(median(vec![]), 0.0);
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}

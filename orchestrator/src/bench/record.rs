//! `bench-record`: what recording costs. Runs the same scenario and seed with and without
//! `--record`, in turns (so that both see the same machine load), and compares tick p50, wall
//! time and the recording's size; prints a table and writes JSON.

use std::path::PathBuf;

use serde::Serialize;

use crate::config::{RunConfig, limits};
use crate::error::RunError;
use crate::report::{OutputError, Report, write_atomic};
use crate::run::run;

/// Command line of `bench-record`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchRecordArgs {
    /// Pairs of runs (without, with `--record`).
    #[arg(long, default_value_t = 3,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(limits::BENCH_PAIRS)))]
    pub pairs: u32,
    /// Output directory.
    #[arg(long, default_value = "runs/bench-record")]
    pub out: PathBuf,
    /// Where the JSON goes [default: <out>/bench-record.json].
    #[arg(long)]
    pub json: Option<PathBuf>,
}

impl BenchRecordArgs {
    /// Where the JSON goes.
    pub fn json_path(&self) -> PathBuf {
        self.json
            .clone()
            .unwrap_or_else(|| self.out.join("bench-record.json"))
    }
}

/// One run of the bench.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRun {
    /// Recorded or not.
    pub recorded: bool,
    /// Tick p50, ms.
    pub tick_p50_ms: f64,
    /// Tick p99, ms.
    pub tick_p99_ms: f64,
    /// Wall time of the tick loop, s.
    pub wall_s: f64,
    /// The recording's size, MiB.
    pub mib: Option<f64>,
    /// Messages recorded.
    pub messages: Option<u64>,
    /// Samples the recorder never saw.
    pub dropped: Option<u64>,
}

/// The bench's result.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRecord {
    /// Every run, in the order they ran.
    pub runs: Vec<BenchRun>,
    /// Median tick p50 recorded / median tick p50 not recorded.
    pub tick_p50_ratio: f64,
    /// Median over pairs of (recorded p50 / unrecorded p50) of the same pair.
    pub paired_ratio_median: f64,
    /// Largest recording, MiB.
    pub max_mib: f64,
    /// The timelines of every run were byte-identical.
    pub timelines_identical: bool,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// Runs the bench with `base` (scenario and process settings).
pub fn bench(base: &RunConfig, args: &BenchRecordArgs) -> Result<BenchRecord, RunError> {
    let mut runs = Vec::new();
    let mut timelines = Vec::new();
    for pair in 0..args.pairs {
        for recorded in [false, true] {
            let dir = args.out.join(format!(
                "pair-{pair}-{}",
                if recorded { "recorded" } else { "plain" }
            ));
            let config = RunConfig {
                out_dir: dir.clone(),
                record: recorded.then(|| dir.join("run.mcap")),
                ..base.clone()
            };
            let r: Report = run(&config)?;
            timelines.push(std::fs::read(dir.join("timeline.csv")).unwrap_or_default());
            eprintln!(
                "pair {pair} {}: tick p50 {:.3} ms, p99 {:.3} ms{}",
                if recorded { "recorded" } else { "plain   " },
                r.tick_ms.p50,
                r.tick_ms.p99,
                r.recording
                    .as_ref()
                    .map_or(String::new(), |x| format!(", {:.1} MiB", x.mib))
            );
            runs.push(BenchRun {
                recorded,
                tick_p50_ms: r.tick_ms.p50,
                tick_p99_ms: r.tick_ms.p99,
                wall_s: r.wall_s,
                mib: r.recording.as_ref().map(|x| x.mib),
                messages: r.recording.as_ref().map(|x| x.messages),
                dropped: r.recording.as_ref().map(|x| x.dropped),
            });
        }
    }
    let p50 = |recorded: bool| {
        median(
            runs.iter()
                .filter(|r| r.recorded == recorded)
                .map(|r| r.tick_p50_ms)
                .collect(),
        )
    };
    let paired = runs
        .chunks(2)
        .filter_map(|p| match p {
            [plain, rec] if plain.tick_p50_ms > 0.0 => Some(rec.tick_p50_ms / plain.tick_p50_ms),
            _ => None,
        })
        .collect();
    Ok(BenchRecord {
        tick_p50_ratio: p50(true) / p50(false).max(1e-9),
        paired_ratio_median: median(paired),
        max_mib: runs.iter().filter_map(|r| r.mib).fold(0.0, f64::max),
        timelines_identical: timelines.windows(2).all(|w| w[0] == w[1]),
        runs,
    })
}

/// The bench as a table.
pub fn table(b: &BenchRecord) -> String {
    let mut s = String::from(
        "| run | recorded | tick p50 ms | tick p99 ms | wall s | MiB | messages | dropped |\n|---|---|---|---|---|---|---|---|\n",
    );
    for (i, r) in b.runs.iter().enumerate() {
        s.push_str(&format!(
            "| {} | {} | {:.3} | {:.3} | {:.2} | {} | {} | {} |\n",
            i,
            if r.recorded { "yes" } else { "no" },
            r.tick_p50_ms,
            r.tick_p99_ms,
            r.wall_s,
            r.mib.map_or("–".into(), |m| format!("{m:.1}")),
            r.messages.map_or("–".into(), |m| m.to_string()),
            r.dropped.map_or("–".into(), |m| m.to_string()),
        ));
    }
    s.push_str(&format!(
        "tick p50 recorded / not recorded: {:.3} (medians), {:.3} (median of pairs); largest recording {:.1} MiB; timelines identical: {}\n",
        b.tick_p50_ratio, b.paired_ratio_median, b.max_mib, b.timelines_identical
    ));
    s
}

/// `bench-record` from the command line: prints the table, writes the JSON.
pub fn run_cli(base: RunConfig, args: &BenchRecordArgs) -> Result<BenchRecord, RunError> {
    let result = bench(&base, args)?;
    print!("{}", table(&result));
    let json = args.json_path();
    std::fs::create_dir_all(&args.out).map_err(|source| OutputError {
        path: args.out.clone(),
        source,
    })?;
    write_atomic(
        &json,
        &serde_json::to_vec_pretty(&result).unwrap_or_default(),
    )?;
    println!("results in {}", json.display());
    Ok(result)
}

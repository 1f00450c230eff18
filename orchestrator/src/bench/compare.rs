//! `orchestrator compare`: the same scenario and seeds under every policy, side by side.

use std::path::PathBuf;

use serde::Serialize;

use crate::config::{PlannerChoice, RunConfig};
use crate::error::RunError;
use crate::faults::FaultPlan;
use crate::report::{OutputError, Report, write_atomic};
use crate::run::run;
use crate::scenario::Scenario;

/// One policy of a comparison: a planner choice, or no robots at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contender {
    /// Robots with this planner choice.
    Policy(PlannerChoice),
    /// No robots: the world burns as in the baseline (prevented fraction 0 by construction).
    NoRobots,
}

impl Contender {
    /// The name in tables and directories.
    pub fn name(self) -> &'static str {
        match self {
            Contender::Policy(p) => p.name(),
            Contender::NoRobots => "no-robots",
        }
    }

    /// Every contender, in table order.
    pub fn all() -> Vec<Contender> {
        vec![
            Contender::Policy(PlannerChoice::Fips),
            Contender::Policy(PlannerChoice::FipsNomem),
            Contender::Policy(PlannerChoice::Greedy),
            Contender::Policy(PlannerChoice::Cbba),
            Contender::Policy(PlannerChoice::Nearest),
            Contender::NoRobots,
        ]
    }

    /// The contenders named in `names`, in table order; every contender if `names` is empty.
    pub fn select(names: &[String]) -> Result<Vec<Contender>, String> {
        let all = Self::all();
        if let Some(bad) = names
            .iter()
            .find(|n| all.iter().all(|c| c.name() != n.as_str()))
        {
            let known: Vec<&str> = all.iter().map(|c| c.name()).collect();
            return Err(format!(
                "unknown policy `{bad}`, expected one of {}",
                known.join(", ")
            ));
        }
        Ok(all
            .into_iter()
            .filter(|c| names.is_empty() || names.iter().any(|n| n == c.name()))
            .collect())
    }
}

/// Mean and sample standard deviation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one sample).
    pub std: f64,
}

impl Spread {
    /// Of `values` (zeros if empty).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return Self::default();
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        Self {
            mean,
            std: var.sqrt(),
        }
    }
}

/// One line of the comparison table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Contender name.
    pub policy: String,
    /// Seeds run.
    pub seeds: Vec<u64>,
    /// Prevented fraction per seed.
    pub prevented: Vec<f64>,
    /// Prevented fraction over the seeds.
    pub prevented_fraction: Spread,
    /// Fires removed per run.
    pub fires_removed: Spread,
    /// Fires per run (removed or not).
    pub fires: Spread,
    /// Mean ticks from appearance to removal, over the runs that removed a fire.
    pub ticks_to_removal: Spread,
    /// Wall time per run, seconds.
    pub wall_s: Spread,
    /// Planner solve time p99 per run, milliseconds.
    pub solve_p99_ms: Spread,
    /// Tick time p50 per run, milliseconds.
    pub tick_p50_ms: Spread,
    /// CBBA: bids messages per robot per tick, per run (absent for the other policies).
    pub messages_per_robot_tick: Option<Spread>,
    /// Goals lost over the runs (a dead robot's goal never taken over while its fire burned).
    pub goals_lost: u64,
}

/// `compare.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// Scenario name.
    pub scenario: String,
    /// Ticks per run.
    pub ticks: u32,
    /// Robots per run.
    pub robots: u32,
    /// `--chaos`: the fraction of the robots SIGKILLed in every run with robots.
    pub chaos: Option<f64>,
    /// `--comm-range` of the CBBA runs, metres (`None`: unlimited).
    pub comm_range_m: Option<f64>,
    /// One row per contender.
    pub rows: Vec<Row>,
    /// Paired difference of the prevented fraction, FIPS minus nearest, per seed.
    pub fips_minus_nearest: Option<Spread>,
    /// True if FIPS beats nearest by more than twice the standard error of the paired
    /// difference (seed noise).
    pub fips_beats_nearest: Option<bool>,
    /// Paired difference of the prevented fraction, CBBA minus nearest, per seed.
    pub cbba_minus_nearest: Option<Spread>,
    /// CBBA's prevented fraction as a fraction of FIPS's, per seed.
    pub cbba_over_fips: Option<Spread>,
}

/// What a comparison needs.
#[derive(Debug, Clone)]
pub struct CompareConfig {
    /// Scenario (overrides applied; its seed is the first seed).
    pub scenario: Scenario,
    /// Number of seeds: the scenario's seed and the ones after it.
    pub seeds: u32,
    /// Contenders.
    pub contenders: Vec<Contender>,
    /// Where the runs and the table go.
    pub out_dir: PathBuf,
    /// The run settings every run shares (scenario, planner and out_dir are set per run).
    pub base: RunConfig,
    /// SIGKILL this fraction of the robots of every run with robots, at ticks drawn from the
    /// window, seeded by the run's seed (`run --chaos`): every policy loses the same robots at
    /// the same ticks.
    pub chaos: Option<(f64, std::ops::Range<u32>)>,
}

/// Runs every contender on every seed (runs one after another: each is a swarm of processes
/// on a 2-core machine), writes each run into `<out>/<policy>/seed-<s>/` and the table into
/// `<out>/compare.json` and `<out>/compare.md`, and returns it.
pub fn compare(
    config: &CompareConfig,
    mut progress: impl FnMut(&str, u64, &Report),
) -> Result<Comparison, RunError> {
    let first = config.scenario.seed();
    let seeds: Vec<u64> = (0..config.seeds as u64)
        .map(|k| first.wrapping_add(k))
        .collect();
    let mut rows = Vec::new();
    let mut by_policy: Vec<(Contender, Vec<f64>)> = Vec::new();
    for &contender in &config.contenders {
        let mut reports = Vec::new();
        for &seed in &seeds {
            let robots = match contender {
                Contender::NoRobots => Some(0),
                Contender::Policy(_) => None,
            };
            let scenario = config.scenario.with_overrides(robots, None, Some(seed))?;
            let faults = match (contender, &config.chaos) {
                (Contender::Policy(_), Some((fraction, window))) => FaultPlan::default()
                    .with_chaos(*fraction, scenario.fleet().count, window.clone(), seed),
                _ => config.base.faults.clone(),
            };
            let run_config = RunConfig {
                faults,
                scenario,
                out_dir: config
                    .out_dir
                    .join(contender.name())
                    .join(format!("seed-{seed}")),
                planner: match contender {
                    Contender::Policy(p) => p,
                    Contender::NoRobots => PlannerChoice::Nearest,
                },
                progress: false,
                ..config.base.clone()
            };
            let report = run(&run_config)?;
            progress(contender.name(), seed, &report);
            reports.push(report);
        }
        let prevented: Vec<f64> = reports.iter().map(|r| r.prevented_fraction).collect();
        let col = |f: &dyn Fn(&Report) -> Option<f64>| -> Spread {
            Spread::of(&reports.iter().filter_map(f).collect::<Vec<_>>())
        };
        rows.push(Row {
            policy: contender.name().to_string(),
            seeds: seeds.clone(),
            prevented: prevented.clone(),
            prevented_fraction: Spread::of(&prevented),
            fires_removed: col(&|r| Some(r.fires_removed as f64)),
            fires: col(&|r| Some(r.threats.len() as f64)),
            ticks_to_removal: col(&|r| r.mean_ticks_to_removal),
            wall_s: col(&|r| Some(r.wall_s)),
            solve_p99_ms: col(&|r| (r.planner.epochs > 0).then_some(r.planner.solve_ms.p99)),
            tick_p50_ms: col(&|r| Some(r.tick_ms.p50)),
            messages_per_robot_tick: reports
                .iter()
                .all(|r| r.cbba.is_some())
                .then(|| col(&|r| r.cbba.as_ref().map(|c| c.messages_per_robot_tick))),
            goals_lost: reports.iter().map(|r| u64::from(r.goals_lost)).sum(),
        });
        by_policy.push((contender, prevented));
    }
    let find = |c: Contender| {
        by_policy
            .iter()
            .find(|(k, _)| *k == c)
            .map(|(_, v)| v.clone())
    };
    let pair = |a: PlannerChoice, b: PlannerChoice, f: fn(f64, f64) -> f64| {
        let (a, b) = (find(Contender::Policy(a))?, find(Contender::Policy(b))?);
        let d: Vec<f64> = a.iter().zip(&b).map(|(x, y)| f(*x, *y)).collect();
        Some(Spread::of(&d))
    };
    let paired = pair(PlannerChoice::Fips, PlannerChoice::Nearest, |a, b| a - b);
    let cbba_minus_nearest = pair(PlannerChoice::Cbba, PlannerChoice::Nearest, |a, b| a - b);
    let cbba_over_fips = pair(PlannerChoice::Cbba, PlannerChoice::Fips, |a, b| a / b);
    let beats = paired.map(|d| {
        let se = d.std / (seeds.len() as f64).sqrt();
        d.mean > 2.0 * se && d.mean > 0.0
    });
    let comparison = Comparison {
        scenario: config.scenario.name().to_string(),
        ticks: config.scenario.ticks(),
        robots: config.scenario.fleet().count,
        chaos: config.chaos.as_ref().map(|(f, _)| *f),
        comm_range_m: config.base.cbba.comm_range,
        rows,
        fips_minus_nearest: paired,
        fips_beats_nearest: beats,
        cbba_minus_nearest,
        cbba_over_fips,
    };
    std::fs::create_dir_all(&config.out_dir).map_err(|source| OutputError {
        path: config.out_dir.clone(),
        source,
    })?;
    let json = serde_json::to_vec_pretty(&comparison).unwrap_or_default();
    write_atomic(&config.out_dir.join("compare.json"), &json)?;
    write_atomic(
        &config.out_dir.join("compare.md"),
        table(&comparison).as_bytes(),
    )?;
    Ok(comparison)
}

/// The comparison as a Markdown table.
pub fn table(c: &Comparison) -> String {
    let mut out = format!(
        "{} — {} robots, {} ticks, {} seeds{}{}\n\n| policy | prevented fraction | fires removed | ticks to removal | wall s | solve p99 ms | tick p50 ms | messages / robot / tick | goals lost |\n|---|---|---|---|---|---|---|---|---|\n",
        c.scenario,
        c.robots,
        c.ticks,
        c.rows.first().map_or(0, |r| r.seeds.len()),
        c.chaos
            .map_or(String::new(), |f| format!(", chaos {f} (robots SIGKILLed)")),
        c.comm_range_m
            .map_or(String::new(), |m| format!(", cbba comm range {m} m")),
    );
    for r in &c.rows {
        out.push_str(&format!(
            "| {} | {:.3} ± {:.3} | {:.1} / {:.1} | {} | {:.1} | {} | {:.2} | {} | {} |\n",
            r.policy,
            r.prevented_fraction.mean,
            r.prevented_fraction.std,
            r.fires_removed.mean,
            r.fires.mean,
            if r.ticks_to_removal.mean > 0.0 {
                format!(
                    "{:.0} ± {:.0}",
                    r.ticks_to_removal.mean, r.ticks_to_removal.std
                )
            } else {
                "–".into()
            },
            r.wall_s.mean,
            if r.solve_p99_ms.mean > 0.0 {
                format!("{:.2}", r.solve_p99_ms.mean)
            } else {
                "–".into()
            },
            r.tick_p50_ms.mean,
            r.messages_per_robot_tick
                .map_or("–".into(), |m| format!("{:.2}", m.mean)),
            r.goals_lost,
        ));
    }
    if let (Some(d), Some(beats)) = (c.fips_minus_nearest, c.fips_beats_nearest) {
        out.push_str(&format!(
            "\nfips − nearest, paired by seed: {:+.3} ± {:.3} (std); {} seed noise (2 standard errors)\n",
            d.mean,
            d.std,
            if beats { "beyond" } else { "NOT beyond" }
        ));
    }
    if let Some(d) = c.cbba_minus_nearest {
        out.push_str(&format!(
            "cbba − nearest, paired by seed: {:+.3} ± {:.3} (std)\n",
            d.mean, d.std
        ));
    }
    if let Some(r) = c.cbba_over_fips {
        out.push_str(&format!(
            "cbba / fips, paired by seed: {:.3} ± {:.3} (std)\n",
            r.mean, r.std
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_of_known_values() {
        let s = Spread::of(&[1.0, 2.0, 3.0, 4.0]);
        assert!((s.mean - 2.5).abs() < 1e-12);
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(Spread::of(&[]), Spread::default());
        assert_eq!(Spread::of(&[7.0]).std, 0.0);
    }
}

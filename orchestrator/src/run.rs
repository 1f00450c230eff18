//! One swarm run: set up the bus, spawn the processes, drive the clock, write the results.
//!
//! The clock and the supervision of the processes, with the tick protocol, are in
//! [`lockstep`](crate::lockstep); this module sets a run up around it and writes what it
//! measured.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus::liveness::RunGuard;
use bus::{AnalyzerStatus, BusConfig, RobotReport};

use crate::config::{RunConfig, bus_capacity};
use crate::error::RunError;
use crate::lockstep::{self, Measured};
use crate::remote::Remote;
use crate::report::{
    AnalyzerSummary, BusHealth, CpuPerTick, Deadlines, Latency, LeftoverCount, LiveSummary,
    OutputError, PlannerSummary, ProcessLine, RecordingSummary, Report, RobotResources, ThreatLine,
    TickPhases, TimelineRow, timeline_csv, write_atomic,
};
use crate::scenario::Scenario;
use crate::swarm::{Role, Swarm, children_of_self, describe_exit};
use crate::trace::Trace;
use crate::usage;
use crate::world::World;
use crate::{page, plot, render};

/// Where a run's bus root (iceoryx2's node and service files) goes: `$TMPDIR` if set (tests
/// keep each run in a directory of their own), else the shared-memory file system if there
/// is one, else the temp directory. Every robot creates its node's files at start-up; on
/// tmpfs that costs no disk inode search (on this machine's ext4 `/tmp` start-up of 1000
/// robots took 1.6× as long).
pub(crate) fn bus_base() -> PathBuf {
    match std::env::var_os("TMPDIR") {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ if Path::new("/dev/shm").is_dir() => PathBuf::from("/dev/shm"),
        _ => std::env::temp_dir(),
    }
}

/// Runs one swarm and writes `report.json`, `timeline.csv` and the figures into
/// `config.out_dir`. Returns the report.
pub fn run(config: &RunConfig) -> Result<Report, RunError> {
    let scenario = &config.scenario;
    scenario.validate_capacity(&bus_capacity())?;
    std::fs::create_dir_all(&config.out_dir).map_err(|source| OutputError {
        path: config.out_dir.clone(),
        source,
    })?;
    let robots = scenario.fleet().count;
    match bus::liveness::purge_stale_runs(&bus_base()) {
        Ok(r) if r.shm_files + r.roots > 0 => {
            tracing::info!(
                shm_files = r.shm_files,
                roots = r.roots,
                "removed what dead runs left"
            )
        }
        Ok(_) => {}
        Err(e) => tracing::warn!(error = %e, "cannot look for what dead runs left"),
    }
    let mut world = World::new(scenario);
    write_figure(&config.out_dir, "initial", &world, "initial state")?;

    let (measured, robot_pids, processes, leftovers) = if robots == 0 {
        // No robots at all: the world alone, the reference "nobody acts" of a comparison.
        (
            world_alone(config, &mut world),
            Vec::new(),
            Vec::new(),
            LeftoverCount::default(),
        )
    } else {
        // The endpoint first: a bad plan, secret or endpoint stops the run here.
        let remote = config
            .remote
            .as_ref()
            .map(|r| Remote::listen(r, &world))
            .transpose()?;
        crate::config::check_hosting(
            robots,
            config.robots_per_process,
            config.planner,
            config.remote.is_some(),
        )
        .map_err(RunError::Hosting)?;
        let bus_config =
            BusConfig::unique(&bus_base(), robots)?.hosting(config.robots_per_process)?;
        // Declared first, dropped last: the files go after the children and the ports.
        let files = RunGuard::new(&bus_config);
        let mut swarm = Swarm::new();
        let measured = lockstep::drive(config, &bus_config, &mut swarm, &mut world, remote)?;
        // Every port of this process is gone (drive returned); let the children leave, then
        // remove what the run left and count what remains.
        let killed = swarm.shut_down(Duration::from_secs(5));
        if !killed.is_empty() {
            tracing::warn!(
                count = killed.len(),
                "children had to be killed at the end of the run"
            );
        }
        let pids: Vec<u32> = (0..robots)
            .filter_map(|id| swarm.pid(Role::Robot(id)))
            .collect();
        let processes: Vec<ProcessLine> = swarm
            .members()
            .iter()
            .map(|m| ProcessLine {
                role: m.name(),
                pid: m.pid,
                scheduling: m.scheduling.to_string(),
                exit: m
                    .exit()
                    .map_or_else(|| "running".to_string(), describe_exit),
            })
            .collect();
        for p in processes.iter().filter(|p| p.exit != "exit 0") {
            tracing::info!(role = %p.role, pid = p.pid, exit = %p.exit, "child did not end with the run");
        }
        drop(swarm);
        drop(files);
        let left = bus::liveness::leftovers(&bus_config)?;
        let leftovers = LeftoverCount {
            processes: children_of_self(),
            shm_files: left.shm_files.len() + left.roots.len(),
        };
        (measured, pids, processes, leftovers)
    };

    write_figure(&config.out_dir, "final", &world, "final state")?;
    let mut report = build_report(config, &world, &measured, robot_pids, leftovers);
    report.processes = processes;
    (report.recording, report.live) = observed(config, &measured);
    write_timeline_plot(&config.out_dir, &report, &measured.timeline)?;
    write_atomic(
        &config.out_dir.join("replay.html"),
        page::replay_html(&world, &page::title(&report), &measured.trace).as_bytes(),
    )?;
    let json = serde_json::to_vec_pretty(&report).unwrap_or_default();
    write_atomic(&config.out_dir.join("report.json"), &json)?;
    write_atomic(
        &config.out_dir.join("timeline.csv"),
        timeline_csv(&measured.timeline).as_bytes(),
    )?;
    Ok(report)
}

fn write_figure(dir: &Path, stem: &str, world: &World, title: &str) -> Result<(), RunError> {
    let svg = render::svg(world, title);
    write_atomic(&dir.join(format!("{stem}.svg")), svg.as_bytes())?;
    let png = render::png(&svg).map_err(|e| RunError::Render {
        what: "png",
        reason: e.to_string(),
    })?;
    write_atomic(&dir.join(format!("{stem}.png")), &png)?;
    Ok(())
}

/// The timeline's picture: damage against the baseline, fires burning, robots alive.
fn write_timeline_plot(dir: &Path, report: &Report, rows: &[TimelineRow]) -> Result<(), RunError> {
    let svg = plot::timeline_svg(report, rows).map_err(|reason| RunError::Render {
        what: "timeline",
        reason,
    })?;
    write_atomic(&dir.join("timeline.svg"), svg.as_bytes())?;
    let png = render::png(&svg).map_err(|e| RunError::Render {
        what: "timeline png",
        reason: e.to_string(),
    })?;
    write_atomic(&dir.join("timeline.png"), &png)?;
    Ok(())
}

/// What the recorder and the live view of an observed run did.
fn observed(config: &RunConfig, m: &Measured) -> (Option<RecordingSummary>, Option<LiveSummary>) {
    let seen = &m.recorder;
    let status = seen.last_final.or(seen.last).unwrap_or_default();
    let complete = seen
        .last_final
        .is_some_and(|s| s.flags & bus::RECORDER_FAILED == 0);
    let recording = config.record.as_ref().map(|file| RecordingSummary {
        file: file.display().to_string(),
        complete,
        messages: status.written,
        mib: status.bytes as f64 / (1024.0 * 1024.0),
        taken: status.taken,
        rejected: status.rejected,
        dropped: status.dropped,
        missed_ticks: seen.missed_ticks,
        recorder_lost: seen.lost,
    });
    let live = config.live.map(|addr| LiveSummary {
        port: seen.live_port.unwrap_or(addr.port()),
        clients: status.live_clients,
        sent: status.live_sent,
        dropped: status.live_dropped,
    });
    (recording, live)
}

fn world_alone(config: &RunConfig, world: &mut World) -> Measured {
    let mut m = Measured {
        trace: Trace::new(world),
        ..Default::default()
    };
    let started = Instant::now();
    for tick in 0..config.scenario.ticks() {
        let t0 = Instant::now();
        let step = world.step(&[]);
        m.world.record(t0.elapsed());
        m.tick.record(t0.elapsed());
        m.timeline.push(TimelineRow {
            tick,
            damage: step.damage,
            baseline_damage: step.baseline_damage,
            active_fires: world.burning_fires(),
            alive_robots: 0,
            answered: 0,
        });
        m.trace.record(world, &[]);
        m.ticks_done = tick + 1;
    }
    m.wall = started.elapsed();
    m
}

/// Mean absolute error of the Analyzer's QualityDegree against the true qualities, over every
/// (robot type, fire type).
fn quality_error(scenario: &Scenario, status: &AnalyzerStatus) -> Option<f64> {
    let mut sum = 0.0;
    let mut count = 0usize;
    for (t, ty) in scenario.fleet().types.iter().enumerate() {
        for (k, truth) in ty.quality.iter().enumerate() {
            let learned = *status.quality.get(t)?.get(k)? as f64;
            sum += (learned - truth).abs();
            count += 1;
        }
    }
    (count > 0).then(|| sum / count as f64)
}

fn build_report(
    config: &RunConfig,
    world: &World,
    m: &Measured,
    robot_pids: Vec<u32>,
    leftovers: LeftoverCount,
) -> Report {
    let scenario = &config.scenario;
    let threats = threat_lines(scenario, world);
    let reports: Vec<&RobotReport> = m.last_report.iter().flatten().collect();
    let mut control = Latency::new();
    for us in m.control.values() {
        control.record_us(*us);
    }
    let removed: Vec<f64> = threats
        .iter()
        .filter_map(|t| t.removed_tick.map(|r| (r - t.appeared_tick) as f64))
        .collect();
    let wall_s = m.wall.as_secs_f64();
    let analyzer = m.analyzer.as_ref();
    Report {
        scenario: scenario.name().to_string(),
        scenario_origin: scenario.origin().to_string(),
        seed: scenario.seed(),
        ticks: m.ticks_done,
        clock: config.clock.name().to_string(),
        policy: config.planner.name().to_string(),
        robots: scenario.fleet().count,
        robots_per_process: config.robots_per_process,
        robot_pids,
        robot_hosts: m.robot_hosts.clone(),
        hosts: m
            .hosts
            .as_ref()
            .map(|h| h.hosts.clone())
            .unwrap_or_default(),
        bridge: m.hosts.as_ref().map(|h| h.link),
        wall_s,
        ticks_per_s: if wall_s > 0.0 {
            m.ticks_done as f64 / wall_s
        } else {
            0.0
        },
        startup_s: m.startup.as_secs_f64(),
        tick_ms: m.tick.percentiles(),
        tick_phases_ms: TickPhases {
            sense: m.sense.percentiles(),
            frame: m.frame.percentiles(),
            robots: m.robots.percentiles(),
            world: m.world.percentiles(),
        },
        damage: world.damage(),
        baseline_damage: world.baseline_damage(),
        prevented_fraction: world.prevented_fraction(),
        fires_removed: removed.len(),
        mean_ticks_to_removal: (!removed.is_empty())
            .then(|| removed.iter().sum::<f64>() / removed.len() as f64),
        threats,
        planner: PlannerSummary {
            algorithm: config.planner.name().to_string(),
            epochs: m.epochs,
            solve_ms: m.solve.percentiles(),
            memory_hits: m.memory_hits,
            missed_ticks: m.planner_missed,
        },
        analyzer: AnalyzerSummary {
            goals_inserted: analyzer.map_or(0, |a| a.goals_inserted),
            goals_removed: analyzer.map_or(0, |a| a.goals_removed),
            quality_error: analyzer.and_then(|a| quality_error(scenario, a)),
            missed_ticks: m.analyzer_missed,
        },
        cbba: m.consensus.as_ref().map(|w| w.summary()),
        control_latency_ms: control.percentiles(),
        bus: bus_health(m, &reports),
        robot_resources: robot_resources(&reports, &m.robot_memory),
        robot_cpu_us_per_tick: per_tick(m.cpu.robots_ns, m.cpu.ticks)
            .map_or(0.0, |us| us / f64::from(m.cpu.robots.max(1))),
        cpu_us_per_tick: CpuPerTick {
            robots: per_tick(m.cpu.robots_ns, m.cpu.ticks).unwrap_or(0.0),
            orchestrator: m
                .cpu
                .orchestrator_ns
                .and_then(|ns| per_tick(ns, m.cpu.ticks)),
            analyzer: m.cpu.analyzer_ns.and_then(|ns| per_tick(ns, m.cpu.ticks)),
            planner: m.cpu.planner_ns.and_then(|ns| per_tick(ns, m.cpu.ticks)),
        },
        deadlines: Deadlines {
            robot_ticks: m.robot_ticks,
            robot_ticks_missed: m.robot_ticks_late,
            missed_fraction: m.robot_ticks_late as f64 / m.robot_ticks.max(1) as f64,
            late_ticks: m.pacer.as_ref().map_or(0, |p| p.late),
            start_lag_ms: m
                .pacer
                .as_ref()
                .map(|p| p.lag.percentiles())
                .unwrap_or_default(),
            slips: m.pacer.as_ref().map_or(0, |p| p.slips),
        },
        faults: m.faults.clone(),
        corrupted: m
            .corrupted
            .iter()
            .map(|c| crate::report::CorruptLine {
                kind: c.kind,
                tick: c.tick,
            })
            .collect(),
        goals_lost: m.goals_lost,
        goals_orphaned: m.goals_orphaned,
        restarts: m.restarts,
        restart_wait_s: m.restart_wait.as_secs_f64(),
        processes: Vec::new(),
        robots_alive: world.active_robots(),
        interrupted: m.interrupted,
        leftovers,
        recording: None,
        live: None,
    }
}

/// Every threat of the run with its fire type's name.
fn threat_lines(scenario: &Scenario, world: &World) -> Vec<ThreatLine> {
    world
        .threats()
        .into_iter()
        .map(|t| ThreatLine {
            id: t.id,
            fire_type: scenario
                .fire_types()
                .get(t.fire_type)
                .map(|f| f.name.clone())
                .unwrap_or_default(),
            appeared_tick: t.appeared_tick,
            removed_tick: t.removed_tick,
            danger: t.danger,
        })
        .collect()
}

/// Nanoseconds over `ticks` ticks as microseconds per tick.
fn per_tick(ns: u64, ticks: u32) -> Option<f64> {
    (ticks > 0).then(|| ns as f64 / 1000.0 / f64::from(ticks))
}

/// The robots' CPU from their last reports, their memory as read after the last tick.
fn robot_resources(reports: &[&RobotReport], memory: &[usage::Memory]) -> RobotResources {
    let mib = |kib: u64| kib as f64 / 1024.0;
    let p50 = |mut v: Vec<f64>| -> (f64, f64) {
        v.sort_by(f64::total_cmp);
        (
            v.get(v.len() / 2).copied().unwrap_or(0.0),
            v.last().copied().unwrap_or(0.0),
        )
    };
    let (rss_mib_p50, rss_mib_max) = p50(memory.iter().map(|m| mib(m.rss_kib)).collect());
    let (pss_mib_p50, pss_mib_max) = p50(memory.iter().map(|m| mib(m.pss_kib)).collect());
    RobotResources {
        cpu_s_total: reports.iter().map(|r| r.cpu_time_us as f64 / 1e6).sum(),
        rss_mib_p50,
        rss_mib_max,
        pss_mib_p50,
        pss_mib_max,
    }
}

/// Samples rejected and dropped by every process (the orchestrator's ports, the robots' last
/// reports, the Analyzer's last status, the planner's last assignment), and missed ticks.
fn bus_health(m: &Measured, reports: &[&RobotReport]) -> BusHealth {
    let analyzer = m.analyzer.as_ref();
    BusHealth {
        rejected: m.rejected_here
            + reports.iter().map(|r| r.rejected).sum::<u64>()
            + analyzer.map_or(0, |a| a.rejected)
            + m.planner_rejected,
        dropped: m.dropped_here
            + reports.iter().map(|r| r.dropped).sum::<u64>()
            + analyzer.map_or(0, |a| a.dropped)
            + m.planner_dropped,
        missed_ticks: m.missed_ticks,
        dead_nodes_swept: m.dead_nodes_swept,
    }
}

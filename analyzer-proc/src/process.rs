//! The Analyzer as a process of a swarm run.
//!
//! It answers every frame: on frame `t` all reports of tick `t − 1` are in its queue (the
//! orchestrator had them all before it sent frame `t`, and a report reaches every subscriber
//! at once), so it closes tick `t − 1`, publishes a problem when an epoch is due or its lists
//! changed, and answers with its status. The orchestrator waits for that status (and for the
//! planner's assignment if a problem went out) before the world steps: the lockstep stays
//! deterministic with the Analyzer and the planner in the loop.

use std::path::PathBuf;
use std::time::Duration;

use bus::topics::{
    AnalyzerStatusTopic, AssignmentTopic, FrameTopic, IN_FORCE_WAIT, MapTopic, PresenceTopic,
    ProblemTopic, ReportTopic,
};
use bus::{
    BodyStatus, Bus, BusConfig, BusError, Ending, FrameFlags, Presence, PresenceRole,
    PresenceState, Rejection, ReportKind, RobotReport, SENDER_ANALYZER, Until, WaitSet, Wake,
};

use crate::analyzer::{Analyzer, AnalyzerError};
use crate::config::{AnalyzerConfig, ConfigError};

/// Command line of the Analyzer process.
#[derive(Debug, Clone, clap::Args)]
pub struct AnalyzerArgs {
    /// The Analyzer's configuration (JSON, written by the orchestrator from the scenario).
    #[arg(long)]
    pub config: PathBuf,
    /// Keep the lists and learn, but publish no problems (the `nearest` policy: no planner).
    #[arg(long)]
    pub no_planning: bool,
    /// File the Analyzer's state is saved to every epoch and restored from at start.
    #[arg(long)]
    pub snapshot_file: Option<PathBuf>,
    /// Leave if no message arrives for this long while the orchestrator is gone, seconds.
    #[arg(long, default_value_t = 2.0)]
    pub orphan_check_s: f64,
    /// The run's bus.
    #[command(flatten)]
    pub bus: BusConfig,
}

/// Why the Analyzer process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The configuration file is unusable.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The configuration file could not be read (or was refused: not the run's own file).
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: bus::run_files::RunFileError,
    },
    /// The Analyzer could not be built from the map.
    #[error(transparent)]
    Analyzer(#[from] AnalyzerError),
    /// The snapshot could not be written.
    #[error("cannot save the Analyzer snapshot to {path}: {source}")]
    Save {
        /// The file.
        path: PathBuf,
        /// Why.
        source: bus::run_files::RunFileError,
    },
    /// The orchestrator died; the Analyzer left.
    #[error("the orchestrator is gone")]
    Orphaned,
}

fn read_config(path: &std::path::Path) -> Result<AnalyzerConfig, ProcessError> {
    let text =
        bus::run_files::read_text(path, bus::run_files::MAX_STATE_BYTES).map_err(|source| {
            ProcessError::Read {
                path: path.to_path_buf(),
                source,
            }
        })?;
    Ok(AnalyzerConfig::from_json(
        &text,
        &path.display().to_string(),
    )?)
}

/// Runs the Analyzer until the stop frame, a termination signal, or the orchestrator's death.
pub fn run(args: &AnalyzerArgs) -> Result<Ending, ProcessError> {
    let parent = std::os::unix::process::parent_id();
    let config = read_config(&args.config)?;
    let bus = Bus::join(&args.bus, "analyzer")?;
    let map_in = bus.subscriber::<MapTopic>()?;
    let frames = bus.slice_subscriber::<FrameTopic>()?;
    let reports = bus.subscriber::<ReportTopic>()?;
    let assignments = bus.slice_subscriber::<AssignmentTopic>()?;
    let mut problems = bus.slice_publisher::<ProblemTopic>(SENDER_ANALYZER)?;
    let mut status_out = bus.publisher::<AnalyzerStatusTopic>(SENDER_ANALYZER)?;
    let mut presence = bus.publisher::<PresenceTopic>(SENDER_ANALYZER)?;
    let set = WaitSet::new()?;
    let waiter = set.attach(&[&frames, &assignments, &map_in])?;
    // Waits for the assignment a frame names without taking the other sources' news.
    let assignment_waiter = set.attach(&[&assignments])?;
    let silence = Duration::from_secs_f64(args.orphan_check_s.max(0.05));
    presence.send(Presence {
        role: PresenceRole::ANALYZER,
        state: PresenceState::HELLO,
        pid: std::process::id(),
        ..Default::default()
    })?;

    let mut analyzer: Option<Analyzer> = None;
    // Reports of the tick being answered may already arrive from fast robots while the frame
    // is processed; they wait here for the next frame, and each tick's reports are taken in
    // robot order, so the Analyzer's state never depends on arrival order.
    let mut pending: Vec<RobotReport> = Vec::new();
    let mut lost_seen = 0u32;
    // The newest epoch a frame named that never arrived (waited for once only).
    let mut given_up = 0u64;
    loop {
        match waiter.wait(silence)? {
            Wake::Terminate => return Ok(Ending::Terminated),
            Wake::Timeout => {
                if std::os::unix::process::parent_id() != parent {
                    return Err(ProcessError::Orphaned);
                }
                continue;
            }
            Wake::Ready { .. } => {}
        }
        if analyzer.is_none()
            && let Some(map) = map_in.latest()?
        {
            analyzer = Some(start(&config, &map, args.snapshot_file.as_deref())?);
        }
        let Some(a) = analyzer.as_mut() else {
            // Before the map (a restarted Analyzer waits for it to be sent again) frames
            // cannot be used; only the stop flag matters.
            let mut stop = false;
            frames.drain(|view| stop |= view.header().flags.contains(FrameFlags::STOP))?;
            if stop {
                return Ok(Ending::Stopped);
            }
            continue;
        };
        take_assignments(&assignments, a)?;
        let mut tick = None;
        let mut in_force = 0;
        let mut stop = false;
        frames.drain(|view| {
            let h = view.header();
            if h.flags.contains(FrameFlags::STOP) {
                stop = true;
                return;
            }
            tick = Some(h.tick);
            in_force = u64::from(h.epoch);
            // A robot whose process died leaves the RobotList now, not after missed reports,
            // so its goal goes back to the planner at once.
            if h.lost != lost_seen {
                lost_seen = h.lost;
                for id in 0..view.len() {
                    if view.entry(id).is_ok_and(|e| e.status == BodyStatus::LOST) {
                        a.robot_lost(id as u32);
                    }
                }
            }
        })?;
        if stop {
            return Ok(Ending::Stopped);
        }
        let Some(tick) = tick else { continue };
        // The assignment the frame puts in force opens its reward window at the last closed
        // tick: it must be taken before this frame closes another.
        if in_force > held_epoch(a) && in_force > given_up {
            let taken = assignment_waiter.wait_until(IN_FORCE_WAIT, || {
                take_assignments(&assignments, a)?;
                Ok(held_epoch(a) >= in_force)
            })?;
            match taken {
                Until::Done => {}
                Until::TimedOut => {
                    tracing::warn!(
                        epoch = in_force,
                        "the assignment in force never arrived; the Analyzer goes on without it"
                    );
                    given_up = in_force;
                }
                Until::Terminate => return Ok(Ending::Terminated),
            }
        }
        // READY only tells the orchestrator a robot's controller is built.
        reports.drain(|r| {
            if r.kind == ReportKind::READY {
                return;
            }
            // A report far ahead of the clock would wait in `pending` for ever.
            match bus::check_not_ahead("report.tick", r.tick, tick) {
                Ok(()) => pending.push(r),
                Err(why) => reports.reject(why),
            }
        })?;
        // Sorts the keys and then moves each report once: a report is 344 bytes, and a
        // sort that moves the reports themselves was a sixth of the Analyzer's time at 1000
        // robots. Same order (the keys are unique).
        pending.sort_by_cached_key(|r| (r.tick, r.meta.sender, r.meta.seq));
        let ready = pending.iter().take_while(|r| r.tick < tick).count();
        for r in pending.drain(..ready) {
            if let Err(e) = a.observe(&r) {
                tracing::debug!(robot = r.meta.sender, error = %e, "report not used");
            }
        }
        let mut published = 0;
        if tick > 0 {
            a.end_of_tick(tick - 1);
        }
        if !args.no_planning && a.should_plan(tick) {
            let (header, candidates) = a.build_problem(tick);
            published = header.epoch;
            // Saved before the epoch goes out: a restart resumes at least from what the
            // planner, the robots and the orchestrator may have seen of it.
            if let Some(path) = &args.snapshot_file {
                save(path, a)?;
            }
            problems.send_with(candidates.len(), |h| *h = header, |i| candidates[i])?;
        }
        let mut status = a.status(tick);
        status.published_epoch = published;
        status.rejected +=
            reports.stats().rejected() + frames.stats().rejected() + assignments.stats().rejected();
        status.dropped =
            reports.stats().dropped() + frames.stats().dropped() + assignments.stats().dropped();
        status_out.send(status)?;
    }
}

/// A new Analyzer, or the one saved in `snapshot` if it is there and usable.
fn start(
    config: &AnalyzerConfig,
    map: &bus::WorldMap,
    snapshot: Option<&std::path::Path>,
) -> Result<Analyzer, ProcessError> {
    if let Some(path) = snapshot.filter(|p| p.exists()) {
        match bus::run_files::read(path, bus::run_files::MAX_STATE_BYTES)
            .map_err(|e| e.to_string())
            .and_then(|bytes| {
                Analyzer::restore(config.clone(), map, &bytes).map_err(|e| e.to_string())
            }) {
            Ok(a) => {
                tracing::info!(path = %path.display(), epoch = a.epoch(), "Analyzer state restored");
                return Ok(a);
            }
            Err(e) => {
                tracing::warn!(path = %path.display(), error = %e, "snapshot unusable; starting empty")
            }
        }
    }
    Ok(Analyzer::new(config.clone(), map)?)
}

/// Writes the snapshot atomically and private to this user (a new 0600 file renamed into
/// place).
fn save(path: &std::path::Path, analyzer: &Analyzer) -> Result<(), ProcessError> {
    let bytes = analyzer.snapshot()?;
    bus::run_files::write(path, &bytes).map_err(|source| ProcessError::Save {
        path: path.to_path_buf(),
        source,
    })
}

/// Takes the planner's queued assignments.
fn take_assignments(
    assignments: &bus::SliceSubscriber<AssignmentTopic>,
    a: &mut Analyzer,
) -> Result<(), BusError> {
    // Looked for every tick, published every few: the queue is walked only after a ring.
    assignments.drain_news(|view| {
        let Ok(orders) = view.entries() else { return };
        if let Err(e) = a.on_assignment(view.header(), orders) {
            tracing::debug!(error = %e, "assignment not taken");
            assignments.reject(Rejection::Stale {
                field: "assignment.epoch",
            });
        }
    })?;
    Ok(())
}

fn held_epoch(a: &Analyzer) -> u64 {
    a.assignment().map_or(0, |(epoch, _)| epoch)
}

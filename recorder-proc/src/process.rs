//! The recorder as a process of a swarm run.
//!
//! Its main thread sleeps on the frame's doorbell. At every frame it takes every queued sample
//! of every topic out of shared memory (copies, in a fixed order: assignments before frames,
//! so the scene of a tick finds the assignment in force) and answers with its status: the
//! lockstep closes no tick before the recorder has taken its frame, so no queue overflows and
//! the recording is lossless. Encoding (JSON, protobuf, zstd) happens on a second thread at
//! `SCHED_IDLE` priority: it runs only on CPU time nobody else wants, so it never competes with
//! the robots on the tick path; its backlog waits in memory and is written out after the run
//! at the latest. After the stop frame the recorder takes the byes until the orchestrator's
//! own bye on `presence`, closes the file and sends its final status.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use bus::topics::{
    AnalyzerStatusTopic, AssignmentTopic, FrameTopic, MapTopic, PresenceTopic, ProblemTopic,
    RecorderTopic, ReportTopic, TruthTopic,
};
use bus::{
    Bus, BusConfig, BusError, Ending, PresenceRole, PresenceState, RECORDER_FAILED, RECORDER_FINAL,
    RECORDER_HELLO, RecorderStatus, SENDER_RECORDER, SliceSubscriber, SliceTopic, Subscriber,
    WaitSet, Wake,
};
use foxglove::Encode;
use serde::{Deserialize, Serialize};

use crate::channels::{Channel, write_json};
use crate::file::{FileError, McapFile};
use crate::live::{LiveError, LiveView};
use crate::sample::Sample;
use crate::scene::{SceneBuilder, tick_ns};

/// Batches the live view's hand-off holds when nothing is recorded; beyond it the newest
/// batches are dropped and counted (the live view never blocks the run).
const LIVE_BATCHES: usize = 256;
/// How long the recorder waits after the stop frame for the orchestrator's bye.
const BYE_WAIT: Duration = Duration::from_secs(30);

/// Command line of the recorder process.
#[derive(Debug, Clone, clap::Args)]
pub struct RecorderArgs {
    /// The recorder's configuration (JSON, written by the orchestrator).
    #[arg(long)]
    pub config: PathBuf,
    /// Write the recording to this MCAP file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Serve the live view (Foxglove WebSocket protocol) on this address.
    #[arg(long)]
    pub live: Option<SocketAddr>,
    /// Leave if no frame arrives for this long while the orchestrator is gone, seconds.
    #[arg(long, default_value_t = 2.0)]
    pub orphan_check_s: f64,
    /// The run's bus.
    #[command(flatten)]
    pub bus: BusConfig,
}

/// A robot or fire type as the scene draws it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TypeStyle {
    /// The type's name in the scenario.
    pub name: String,
    /// Its colour, `#rrggbb` (the figures' colour).
    pub colour: String,
}

/// What the orchestrator tells the recorder about the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecorderConfig {
    /// Simulated seconds per tick: tick `t` is logged at `t × dt`.
    pub dt: f64,
    /// Robot types, by index.
    pub robot_types: Vec<TypeStyle>,
    /// Fire types, by index.
    pub fire_types: Vec<TypeStyle>,
    /// The metadata record `run`: scenario text, seed, options, program version.
    pub metadata: BTreeMap<String, String>,
}

/// Why the recorder stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The configuration could not be read.
    #[error("recorder configuration {path}: {reason}")]
    Config {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The file could not be created.
    #[error(transparent)]
    File(#[from] FileError),
    /// The live view could not start.
    #[error(transparent)]
    Live(#[from] LiveError),
    /// The encoding thread could not be started.
    #[error("cannot start the encoding thread: {0}")]
    Thread(std::io::Error),
    /// The orchestrator died; the recorder closed its file and left.
    #[error("the orchestrator is gone")]
    Orphaned,
}

/// The recorder's subscribers, one per topic.
struct Ports {
    map: Subscriber<MapTopic>,
    frames: SliceSubscriber<FrameTopic>,
    reports: Subscriber<ReportTopic>,
    problems: SliceSubscriber<ProblemTopic>,
    assignments: SliceSubscriber<AssignmentTopic>,
    status: Subscriber<AnalyzerStatusTopic>,
    presence: Subscriber<PresenceTopic>,
    truth: SliceSubscriber<TruthTopic>,
}

impl Ports {
    fn open(bus: &Bus) -> Result<Self, BusError> {
        Ok(Self {
            map: bus.subscriber()?,
            frames: bus.slice_subscriber()?,
            reports: bus.subscriber()?,
            problems: bus.slice_subscriber()?,
            assignments: bus.slice_subscriber()?,
            status: bus.subscriber()?,
            presence: bus.subscriber()?,
            truth: bus.slice_subscriber()?,
        })
    }

    /// Takes every queued sample into `out`, in the order they were sent (`CLOCK_MONOTONIC`
    /// send stamps, one clock for every process of the host): a sample of no tick is logged at
    /// the newest frame before it, which must not depend on which topic was drained first. (A
    /// bye sent after the stop frame and drained with it was logged a tick early when presence
    /// came first: `replay --check` then differed.) The protocol sends a tick's assignment
    /// before its truth and frame, and reports after the frame, so send order is also the order
    /// a tick's scene needs.
    fn take(&self, out: &mut Vec<Sample>) -> Result<(), BusError> {
        let start = out.len();
        self.drain_all(out)?;
        // Stable: samples of one sender keep their order should two stamps be equal.
        out[start..].sort_by_key(|s| s.meta().sent_ns);
        Ok(())
    }

    fn drain_all(&self, out: &mut Vec<Sample>) -> Result<(), BusError> {
        self.map.drain(|m| out.push(Sample::Map(Box::new(m))))?;
        self.presence.drain(|p| out.push(Sample::Presence(p)))?;
        slice(&self.assignments, out, |h, e| {
            Sample::Assignment(Box::new(h), e)
        })?;
        slice(&self.problems, out, |h, e| Sample::Problem(Box::new(h), e))?;
        self.status
            .drain(|s| out.push(Sample::Status(Box::new(s))))?;
        slice(&self.truth, out, Sample::Truth)?;
        slice(&self.frames, out, Sample::Frame)?;
        self.reports
            .drain(|r| out.push(Sample::Report(Box::new(r))))?;
        Ok(())
    }

    fn rejected_dropped(&self) -> (u64, u64) {
        let stats = [
            self.map.stats(),
            self.frames.stats(),
            self.reports.stats(),
            self.problems.stats(),
            self.assignments.stats(),
            self.status.stats(),
            self.presence.stats(),
            self.truth.stats(),
        ];
        (
            stats.iter().map(|s| s.rejected()).sum(),
            stats.iter().map(|s| s.dropped()).sum(),
        )
    }
}

/// Copies every valid sample of a slice topic (a sample with a bad entry is skipped whole,
/// and counted by the port).
fn slice<T: SliceTopic>(
    sub: &SliceSubscriber<T>,
    out: &mut Vec<Sample>,
    make: impl Fn(T::Header, Vec<T::Entry>) -> Sample,
) -> Result<(), BusError> {
    sub.drain(|view| {
        if let Ok(entries) = view.entries() {
            out.push(make(*view.header(), entries.to_vec()));
        }
    })?;
    Ok(())
}

/// What the main thread counts of the live view's hand-off.
#[derive(Debug, Default)]
struct Counters {
    /// Samples the bounded hand-off (live view alone) dropped.
    live_dropped: AtomicU64,
}

/// The main thread's end of the hand-off to the encoding thread: unbounded when recording
/// (lossless), bounded and lossy for the live view alone.
enum Handoff {
    Lossless(mpsc::Sender<Vec<Sample>>),
    Lossy(mpsc::SyncSender<Vec<Sample>>),
}

impl Handoff {
    fn send(&self, batch: Vec<Sample>, counters: &Counters) {
        let n = batch.len() as u64;
        let sent = match self {
            Handoff::Lossless(tx) => tx.send(batch).is_ok(),
            Handoff::Lossy(tx) => tx.try_send(batch).is_ok(),
        };
        if !sent {
            counters.live_dropped.fetch_add(n, Ordering::Relaxed);
        }
    }
}

/// What the encoding thread did.
#[derive(Debug, Default)]
struct Written {
    messages: u64,
    bytes: u64,
    failed: bool,
    live_clients: u32,
    live_sent: u64,
    live_dropped: u64,
}

/// Runs the recorder until the orchestrator's bye, a termination signal, or the orchestrator's
/// death. The file is closed properly in every case but a kill.
pub fn run(args: &RecorderArgs) -> Result<Ending, ProcessError> {
    let parent = std::os::unix::process::parent_id();
    let config = read_config(&args.config)?;
    // The file and the port first: a recording that cannot be made fails the run's start.
    let file = args
        .out
        .as_deref()
        .map(|p| McapFile::create(p, &config.metadata))
        .transpose()?;
    let live = args.live.map(LiveView::start).transpose()?;
    let live_port = live.as_ref().map_or(0, |l| l.port() as u32);
    if let Some(l) = &live {
        tracing::info!(port = l.port(), "live view listening");
    }
    let bus = Bus::join(&args.bus, "recorder")?;
    let ports = Ports::open(&bus)?;
    let mut status_out = bus.publisher::<RecorderTopic>(SENDER_RECORDER)?;
    let frame_set = WaitSet::new()?;
    let on_frame = frame_set.attach(&[&ports.frames])?;
    let any_set = WaitSet::new()?;
    let on_any = any_set.attach(&[
        &ports.map,
        &ports.frames,
        &ports.reports,
        &ports.problems,
        &ports.assignments,
        &ports.status,
        &ports.presence,
        &ports.truth,
    ])?;

    let counters = Arc::new(Counters::default());
    let recording = file.is_some();
    let (handoff, batches) = if recording {
        let (tx, rx) = mpsc::channel();
        (Handoff::Lossless(tx), rx)
    } else {
        let (tx, rx) = mpsc::sync_channel(LIVE_BATCHES);
        (Handoff::Lossy(tx), rx)
    };
    let encoder = {
        let mut encoder = Encoder {
            file,
            live,
            scene: SceneBuilder::new(&config),
            dt: config.dt,
            clock: 0,
            stopped: false,
            buf: Vec::with_capacity(64 * 1024),
            failed: false,
        };
        std::thread::Builder::new()
            .name("encoder".into())
            .spawn(move || {
                idle_priority();
                for batch in batches {
                    for sample in batch {
                        encoder.take(sample);
                    }
                }
                encoder.finish()
            })
            .map_err(ProcessError::Thread)?
    };

    let mut status = RecorderStatus {
        live_port,
        flags: RECORDER_HELLO,
        ..Default::default()
    };
    status_out.send(status)?;
    status.flags = 0;

    let silence = Duration::from_secs_f64(args.orphan_check_s.max(0.05));
    let mut stopped_at: Option<Instant> = None;
    let mut ending = Ok(Ending::Stopped);
    loop {
        let waiter = if stopped_at.is_some() {
            &on_any
        } else {
            &on_frame
        };
        match waiter.wait(silence)? {
            Wake::Terminate => {
                ending = Ok(Ending::Terminated);
                break;
            }
            Wake::Timeout => {
                if std::os::unix::process::parent_id() != parent {
                    ending = Err(ProcessError::Orphaned);
                    break;
                }
                if stopped_at.is_some_and(|at| at.elapsed() >= BYE_WAIT) {
                    tracing::warn!("no bye from the orchestrator after the stop frame");
                    break;
                }
                continue;
            }
            Wake::Ready { .. } => {}
        }
        let mut batch = Vec::new();
        ports.take(&mut batch)?;
        let newest = batch
            .iter()
            .filter_map(|s| match s {
                Sample::Frame(h, _) if !s.is_stop() => Some(h.tick),
                _ => None,
            })
            .max();
        if stopped_at.is_none() && batch.iter().any(Sample::is_stop) {
            stopped_at = Some(Instant::now());
        }
        let done = batch.iter().any(|s| {
            matches!(s, Sample::Presence(p) if p.role == PresenceRole::ORCHESTRATOR && p.state == PresenceState::BYE)
        });
        status.taken += batch.len() as u64;
        handoff.send(batch, &counters);
        if let Some(tick) = newest {
            status.tick = tick;
            (status.rejected, status.dropped) = ports.rejected_dropped();
            status.live_dropped = counters.live_dropped.load(Ordering::Relaxed);
            status_out.send(status)?;
        }
        if done {
            break;
        }
    }
    // Whatever is still queued belongs to the recording too.
    let mut rest = Vec::new();
    ports.take(&mut rest)?;
    status.taken += rest.len() as u64;
    handoff.send(rest, &counters);
    drop(handoff);
    let written = encoder.join().unwrap_or(Written {
        failed: true,
        ..Default::default()
    });
    (status.rejected, status.dropped) = ports.rejected_dropped();
    status.written = written.messages;
    status.bytes = written.bytes;
    status.live_sent = written.live_sent;
    status.live_clients = written.live_clients;
    status.live_dropped = counters.live_dropped.load(Ordering::Relaxed) + written.live_dropped;
    status.flags = RECORDER_FINAL | if written.failed { RECORDER_FAILED } else { 0 };
    status_out.send(status)?;
    ending
}

fn read_config(path: &std::path::Path) -> Result<RecorderConfig, ProcessError> {
    let err = |reason: String| ProcessError::Config {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    serde_json::from_str(&text).map_err(|e| err(e.to_string()))
}

/// Puts the calling thread at `SCHED_IDLE`: it runs only when a CPU has nothing else to do.
fn idle_priority() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler on the calling thread (pid 0) with a valid parameter.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) } != 0 {
        tracing::warn!(
            error = %std::io::Error::last_os_error(),
            "cannot lower the encoder's priority"
        );
    }
}

/// The encoding thread: samples in, file and live view out.
struct Encoder {
    file: Option<McapFile>,
    live: Option<LiveView>,
    scene: SceneBuilder,
    dt: f64,
    /// The newest frame's tick: what belongs to no tick is logged there.
    clock: u64,
    /// The stop frame was seen: later samples are logged one tick after the last.
    stopped: bool,
    buf: Vec<u8>,
    failed: bool,
}

impl Encoder {
    fn take(&mut self, sample: Sample) {
        if let Sample::Frame(h, _) = &sample
            && !sample.is_stop()
        {
            self.clock = self.clock.max(h.tick);
        }
        self.stopped |= sample.is_stop();
        let tick = sample
            .tick()
            .unwrap_or(self.clock + u64::from(self.stopped));
        let publish = sample.meta().sent_ns;
        self.buf.clear();
        if write_json(&sample, &mut self.buf).is_ok() {
            let buf = std::mem::take(&mut self.buf);
            self.emit(sample.channel(), tick_ns(tick, self.dt), publish, &buf);
            self.buf = buf;
        }
        if let Some((tick, scene)) = self.scene.take(&sample) {
            self.buf.clear();
            if scene.encode(&mut self.buf).is_ok() {
                let buf = std::mem::take(&mut self.buf);
                self.emit(Channel::World, tick_ns(tick, self.dt), publish, &buf);
                self.buf = buf;
            }
        }
    }

    fn emit(&mut self, channel: Channel, log_ns: u64, publish_ns: u64, data: &[u8]) {
        if let Some(file) = self.file.as_mut()
            && !self.failed
            && let Err(e) = file.write(channel, log_ns, publish_ns, data)
        {
            tracing::error!(error = %e, "recording stopped");
            self.failed = true;
        }
        if let Some(live) = &self.live {
            live.send(channel, log_ns, data);
        }
    }

    fn finish(self) -> Written {
        let mut written = Written {
            failed: self.failed,
            ..Default::default()
        };
        if let Some(live) = self.live {
            (
                written.live_clients,
                written.live_sent,
                written.live_dropped,
            ) = (live.clients(), live.sent(), live.dropped());
            live.stop();
        }
        if let Some(file) = self.file {
            match file.finish() {
                Ok((messages, bytes)) => (written.messages, written.bytes) = (messages, bytes),
                Err(e) => {
                    tracing::error!(error = %e, "cannot close the recording");
                    written.failed = true;
                }
            }
        }
        written
    }
}

//! The orchestrator's side of the link: admits the hosts of a run, carries the map, the
//! assignments and the frames to them, and puts their robots' reports on the orchestrator's
//! own bus, one report publisher per remote robot, as if each were a local process. The
//! lockstep, the Analyzer and the planner read them there and cannot tell them apart; the only
//! thing the lockstep learns from the link itself is which hosts and robots it lost
//! ([`Hub::poll`]).
//!
//! Two threads, each on its own node of the bus: `bridge-down` sleeps on the map, assignment
//! and frame topics and sends each sample to every host that is still there (a frame carries
//! only the entries of that host's robots); `bridge-up` takes what the hosts send, checks it
//! like a bus subscriber checks a sample, refuses reports for robots the host was not given,
//! and publishes the rest.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::Limits;
use bus::clock::monotonic_ns;
use bus::topics::{AssignmentTopic, FrameTopic, MapTopic, ReportTopic};
use bus::{Bus, BusConfig, FrameFlags, RobotReport, Validate, WaitSet};
use zenoh::Wait;
use zenoh::sample::SampleKind;

use crate::BridgeError;
use crate::clock::{Offset, Restamp};
use crate::codec::{bytes_of, encode_slice, read_many};
use crate::proto::{
    self, ClockReading, Down, HostEvent, HostStats, JoinReply, JoinRequest, Seat, Up,
};
use crate::session::{HostName, Secret};

/// Clock readings taken of each host before it joins; the one with the shortest round trip
/// gives the offset.
const CLOCK_READINGS: usize = 8;

/// One host of a run and the robots it is to run.
#[derive(Debug, Clone)]
pub struct HostPlan {
    /// The host's name.
    pub name: HostName,
    /// Its robots.
    pub seats: Vec<Seat>,
}

/// What the lockstep learns from the link.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    /// A host is gone (its session closed or its lease ran out): its robots are lost.
    HostLost {
        /// The host.
        name: HostName,
        /// Its robots.
        robots: Vec<u32>,
        /// Process id of its agent (on its host).
        agent_pid: u32,
        /// From the last sample heard from the host to the loss being known, ms: an upper
        /// bound on the time from the host's death to its detection.
        detect_ms: f64,
    },
    /// A robot process on a host ended before the run did.
    RobotEnded {
        /// The robot.
        id: u32,
        /// How it ended.
        exit: String,
    },
}

/// A host's part of a run, for the report.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HostSummary {
    /// The host's name.
    pub name: String,
    /// Its robots.
    pub robots: Vec<u32>,
    /// Process id of its agent (on its host).
    pub agent_pid: u32,
    /// Samples sent to the host.
    pub samples_to_host: u64,
    /// Reports from the host accepted and published on the orchestrator's bus.
    pub samples_from_host: u64,
    /// Samples from the host refused here: malformed, or reports for robots it was not given.
    pub rejected_here: u64,
    /// Samples the host refused (malformed or not for its robots) plus reports of its bus it
    /// refused to send (a robot claiming an id the host was not given).
    pub rejected_on_host: u64,
    /// One-way latency of every frame the host reported, orchestrator publish → host
    /// publish, microseconds (left out of a serialised summary: the report has percentiles).
    #[serde(skip)]
    pub frame_latency_us: Vec<u32>,
    /// Host clock minus orchestrator clock as estimated at the join, ms.
    pub clock_offset_ms: f64,
    /// The host was lost during the run.
    pub lost: bool,
    /// What the host said it left behind (`None` if it never said: lost, or not in time).
    pub leftovers: Option<u32>,
}

/// The orchestrator's end of a run's link.
pub struct Hub {
    session: zenoh::Session,
    run: u64,
    shared: Arc<Shared>,
    _hosts_watch: zenoh::pubsub::Subscriber<()>,
    run_token: Option<zenoh::liveliness::LivelinessToken>,
    up_subscriber: Option<zenoh::pubsub::Subscriber<()>>,
    /// What the hosts sent before the up thread runs (their robots' hellos come early).
    up_samples: Option<mpsc::Receiver<(String, Vec<u8>)>>,
    threads: Vec<JoinHandle<Result<(), BridgeError>>>,
    stop: Arc<AtomicBool>,
    refused_before: u64,
}

impl std::fmt::Debug for Hub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hub").field("run", &self.run).finish()
    }
}

struct Shared {
    state: Mutex<State>,
    changed: Condvar,
    /// Events for [`Hub::poll`] are waiting (read without the lock, every few ms).
    news: AtomicBool,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic while holding the lock leaves counters, not invariants, half-updated.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Waits until `done` holds of the state (re-checked whenever it changes) or `deadline`
    /// passes; returns the state and whether `done` held.
    fn wait_until(
        &self,
        deadline: Instant,
        mut done: impl FnMut(&State) -> bool,
    ) -> (MutexGuard<'_, State>, bool) {
        let mut state = self.lock();
        loop {
            if done(&state) {
                return (state, true);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return (state, false);
            }
            state = self
                .changed
                .wait_timeout(state, left)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }
}

#[derive(Default)]
struct State {
    /// Hosts whose token is up.
    present: BTreeSet<String>,
    /// Admitted hosts.
    hosts: BTreeMap<String, Line>,
    events: Vec<LinkEvent>,
    /// The stop frame went out: hosts leaving now are done, not lost.
    stopping: bool,
    /// Tokens of lost hosts that came back (they do not rejoin the run).
    rejoins_refused: u64,
    /// Samples under keys of no admitted host.
    strays: u64,
}

struct Line {
    name: HostName,
    seats: BTreeSet<u32>,
    pid: u32,
    offset: Offset,
    last_heard: Instant,
    lost: bool,
    left: bool,
    leftovers: Option<u32>,
    to_host: u64,
    from_host: u64,
    rejected_here: u64,
    host: HostStats,
    latency_us: Vec<u32>,
}

impl Line {
    fn summary(&self) -> HostSummary {
        HostSummary {
            name: self.name.to_string(),
            robots: self.seats.iter().copied().collect(),
            agent_pid: self.pid,
            samples_to_host: self.to_host,
            samples_from_host: self.from_host,
            rejected_here: self.rejected_here,
            rejected_on_host: self.host.down_rejected + self.host.up_rejected,
            frame_latency_us: self.latency_us.clone(),
            clock_offset_ms: self.offset.0 as f64 / 1e6,
            lost: self.lost,
            leftovers: self.leftovers,
        }
    }
}

impl Hub {
    /// Listens on `endpoint` for the hosts `names`, which must prove `secret`. Fails at once if
    /// the endpoint cannot be opened.
    pub fn listen(
        endpoint: &str,
        secret: &Secret,
        names: &[HostName],
    ) -> Result<Self, BridgeError> {
        let refused_before = crate::refusals::refused();
        let session = crate::session::open_hub(endpoint, secret, names)?;
        let shared = Arc::new(Shared {
            state: Mutex::new(State::default()),
            changed: Condvar::new(),
            news: AtomicBool::new(false),
        });
        let watch = Arc::clone(&shared);
        let hosts_watch = session
            .liveliness()
            .declare_subscriber(proto::HOST_TOKENS)
            .history(true)
            .callback(move |sample| {
                let Some(name) = proto::host_of_token(sample.key_expr().as_str()) else {
                    return;
                };
                on_token(&watch, name, sample.kind());
            })
            .wait()
            .map_err(|e| zerr("watch the hosts' tokens", e))?;
        // Unique per run: the orchestrator's pid and the time it started listening.
        let run = monotonic_ns() ^ ((std::process::id() as u64) << 40);
        // Declared before any host joins: a host's session learns of it as it opens, so the
        // first reports of its robots (sent as soon as they start) are not routed to nobody.
        let (samples_tx, samples_rx) = mpsc::channel::<(String, Vec<u8>)>();
        let up_subscriber = session
            .declare_subscriber(proto::up_keys(run))
            .callback(move |sample| {
                let _ = samples_tx.send((
                    sample.key_expr().as_str().to_string(),
                    sample.payload().to_bytes().into_owned(),
                ));
            })
            .wait()
            .map_err(|e| zerr("subscribe to the hosts", e))?;
        Ok(Self {
            session,
            run,
            shared,
            _hosts_watch: hosts_watch,
            run_token: None,
            up_subscriber: Some(up_subscriber),
            up_samples: Some(samples_rx),
            threads: Vec::new(),
            stop: Arc::new(AtomicBool::new(false)),
            refused_before,
        })
    }

    /// The run's id on the link.
    pub fn run_id(&self) -> u64 {
        self.run
    }

    /// Waits (within `timeout`) until every host of `plans` is up, reads its clock, and asks
    /// it to run its robots. A host that does not come, or refuses, fails the whole admission:
    /// nothing has been started on the orchestrator's side then.
    pub fn admit(
        &mut self,
        plans: &[HostPlan],
        robots_total: u32,
        policy: &str,
        timeout: Duration,
    ) -> Result<(), BridgeError> {
        let deadline = Instant::now() + timeout;
        self.run_token = Some(
            self.session
                .liveliness()
                .declare_token(proto::run_token(self.run))
                .wait()
                .map_err(|e| zerr("declare the run's token", e))?,
        );
        let (state, all_up) = self.shared.wait_until(deadline, |state| {
            plans
                .iter()
                .all(|p| state.present.contains(p.name.as_str()))
        });
        if !all_up {
            let missing = plans
                .iter()
                .map(|p| p.name.to_string())
                .filter(|n| !state.present.contains(n))
                .collect();
            return Err(BridgeError::HostsNeverCame { missing, timeout });
        }
        drop(state);
        for plan in plans {
            let offset = self.read_clock(&plan.name, deadline)?;
            let request = JoinRequest {
                run: self.run,
                host: plan.name.to_string(),
                robots_total,
                seats: plan.seats.clone(),
                policy: policy.to_string(),
                clock_offset_ns: offset.0,
            };
            let reply = self.ask(
                &proto::join_key(&plan.name),
                proto::encode(&request),
                deadline,
            )?;
            match proto::decode::<JoinReply>(&reply) {
                Some(JoinReply::Accepted { pid }) => {
                    tracing::info!(host = %plan.name, pid, robots = plan.seats.len(), "host joined");
                    self.shared.lock().hosts.insert(
                        plan.name.to_string(),
                        Line {
                            name: plan.name.clone(),
                            seats: plan.seats.iter().map(|s| s.id).collect(),
                            pid,
                            offset,
                            last_heard: Instant::now(),
                            lost: false,
                            left: false,
                            leftovers: None,
                            to_host: 0,
                            from_host: 0,
                            rejected_here: 0,
                            host: HostStats::default(),
                            latency_us: Vec::new(),
                        },
                    );
                }
                Some(JoinReply::Refused { reason }) => {
                    return Err(BridgeError::HostRefused {
                        name: plan.name.to_string(),
                        reason,
                    });
                }
                None => {
                    return Err(BridgeError::Protocol(format!(
                        "host `{}` answered the join with something else",
                        plan.name
                    )));
                }
            }
        }
        Ok(())
    }

    fn read_clock(&self, name: &HostName, deadline: Instant) -> Result<Offset, BridgeError> {
        let mut best: Option<(Offset, u64)> = None;
        for _ in 0..CLOCK_READINGS {
            let t0 = monotonic_ns();
            let reply = self.ask(&proto::clock_key(name), Vec::new(), deadline)?;
            let t2 = monotonic_ns();
            let reading = proto::decode::<ClockReading>(&reply).ok_or_else(|| {
                BridgeError::Protocol(format!("host `{name}` sent no clock reading"))
            })?;
            let (offset, rtt) = Offset::from_reading(t0, reading.host_ns, t2);
            if best.is_none_or(|(_, r)| rtt < r) {
                best = Some((offset, rtt));
            }
        }
        let (offset, rtt) = best.unwrap_or_default();
        tracing::debug!(host = %name, offset_ns = offset.0, rtt_ns = rtt, "host clock");
        Ok(offset)
    }

    /// One query and its one reply, before `deadline`.
    fn ask(&self, key: &str, payload: Vec<u8>, deadline: Instant) -> Result<Vec<u8>, BridgeError> {
        let left = deadline
            .saturating_duration_since(Instant::now())
            .max(Duration::from_millis(1));
        let replies = self
            .session
            .get(key)
            .payload(payload)
            .timeout(left)
            .wait()
            .map_err(|e| zerr("send a query", e))?;
        let reply = replies.recv().map_err(|_| BridgeError::NoAnswer {
            key: key.to_string(),
        })?;
        match reply.result() {
            Ok(sample) => Ok(sample.payload().to_bytes().into_owned()),
            Err(e) => Err(BridgeError::Protocol(format!(
                "`{key}` answered with an error: {}",
                String::from_utf8_lossy(&e.payload().to_bytes())
            ))),
        }
    }

    /// Starts carrying samples between the orchestrator's bus (described by `config`, its
    /// services already created) and the admitted hosts. Returns once both threads have their
    /// ports up, so nothing published afterwards is missed.
    pub fn start(&mut self, config: &BusConfig) -> Result<(), BridgeError> {
        let outbound: Vec<(HostName, Vec<u32>)> = self
            .shared
            .lock()
            .hosts
            .values()
            .map(|l| (l.name.clone(), l.seats.iter().copied().collect()))
            .collect();
        let remote: Vec<u32> = outbound.iter().flat_map(|(_, s)| s.clone()).collect();

        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), BridgeError>>();
        let down = Downlink {
            session: self.session.clone(),
            run: self.run,
            shared: Arc::clone(&self.shared),
            stop: Arc::clone(&self.stop),
            config: config.clone(),
            hosts: outbound,
        };
        let ready = ready_tx.clone();
        self.threads
            .push(spawn("bridge-down", move || down.run(ready))?);

        let samples_rx = self
            .up_samples
            .take()
            .ok_or_else(|| BridgeError::Protocol("the hub was started twice".into()))?;
        let up = Uplink {
            run: self.run,
            shared: Arc::clone(&self.shared),
            stop: Arc::clone(&self.stop),
            config: config.clone(),
            remote,
            samples: samples_rx,
        };
        self.threads
            .push(spawn("bridge-up", move || up.run(ready_tx))?);
        for _ in 0..2 {
            ready_rx
                .recv()
                .map_err(|_| BridgeError::Protocol("a bridge thread ended at start".into()))??;
        }
        Ok(())
    }

    /// The events since the last call: hosts lost, robots ended on their hosts. Costs one
    /// atomic load when there are none.
    pub fn poll(&self) -> Vec<LinkEvent> {
        if !self.shared.news.swap(false, Ordering::SeqCst) {
            return Vec::new();
        }
        std::mem::take(&mut self.shared.lock().events)
    }

    /// Each admitted host's figures so far.
    pub fn snapshot(&self) -> Vec<HostSummary> {
        self.shared
            .lock()
            .hosts
            .values()
            .map(Line::summary)
            .collect()
    }

    /// Peers Zenoh refused since this hub started listening (wrong secret, unknown name).
    pub fn refused(&self) -> u64 {
        crate::refusals::refused().saturating_sub(self.refused_before)
    }

    /// Tokens of lost hosts that came back; they do not rejoin the run.
    pub fn rejoins_refused(&self) -> u64 {
        self.shared.lock().rejoins_refused
    }

    /// Samples that came under the keys of no admitted host.
    pub fn strays(&self) -> u64 {
        self.shared.lock().strays
    }

    /// Ends the run's link after the stop frame went out: waits (at most `timeout`) for every
    /// host still there to say it is done, stops the threads and closes the session. Returns
    /// each host's figures.
    pub fn finish(mut self, timeout: Duration) -> Vec<HostSummary> {
        let deadline = Instant::now() + timeout;
        self.shared.lock().stopping = true;
        let (state, all_done) = self.shared.wait_until(deadline, |state| {
            state
                .hosts
                .values()
                .all(|l| l.lost || l.left || l.leftovers.is_some())
        });
        drop(state);
        if !all_done {
            tracing::warn!("a host did not finish in time");
        }
        self.shut_down();
        self.shared
            .lock()
            .hosts
            .values()
            .map(Line::summary)
            .collect()
    }

    fn shut_down(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        self.up_subscriber.take();
        for t in self.threads.drain(..) {
            match t.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => tracing::warn!(error = %e, "bridge thread failed"),
                Err(_) => tracing::warn!("bridge thread panicked"),
            }
        }
        self.run_token.take();
        if let Err(e) = self.session.close().wait() {
            tracing::debug!(error = %e, "closing the session");
        }
    }
}

impl Drop for Hub {
    fn drop(&mut self) {
        if !self.stop.load(Ordering::SeqCst) {
            self.shut_down();
        }
    }
}

fn on_token(shared: &Shared, name: &str, kind: SampleKind) {
    let mut state = shared.lock();
    match kind {
        SampleKind::Put => {
            state.present.insert(name.to_string());
            if state.hosts.get(name).is_some_and(|l| l.lost) {
                state.rejoins_refused += 1;
                tracing::warn!(
                    host = name,
                    "a lost host came back; it does not rejoin this run"
                );
            }
        }
        SampleKind::Delete => {
            state.present.remove(name);
            let stopping = state.stopping;
            let Some(line) = state.hosts.get_mut(name) else {
                return;
            };
            if line.lost || line.left {
                return;
            }
            if stopping {
                line.left = true;
            } else {
                line.lost = true;
                let event = LinkEvent::HostLost {
                    name: line.name.clone(),
                    robots: line.seats.iter().copied().collect(),
                    agent_pid: line.pid,
                    detect_ms: line.last_heard.elapsed().as_secs_f64() * 1e3,
                };
                tracing::warn!(host = name, "host lost");
                state.events.push(event);
                shared.news.store(true, Ordering::SeqCst);
            }
        }
    }
    shared.changed.notify_all();
}

fn spawn(
    name: &str,
    f: impl FnOnce() -> Result<(), BridgeError> + Send + 'static,
) -> Result<JoinHandle<Result<(), BridgeError>>, BridgeError> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn(f)
        .map_err(|e| BridgeError::Io(format!("start thread {name}: {e}")))
}

pub(crate) fn zerr(what: &str, e: impl std::fmt::Display) -> BridgeError {
    BridgeError::Zenoh(format!("{what}: {e}"))
}

/// How often a bridge thread looks at its stop flag while nothing arrives.
pub(crate) const IDLE: Duration = Duration::from_millis(50);

struct Downlink {
    session: zenoh::Session,
    run: u64,
    shared: Arc<Shared>,
    stop: Arc<AtomicBool>,
    config: BusConfig,
    hosts: Vec<(HostName, Vec<u32>)>,
}

struct Outbound {
    name: String,
    seats: Vec<u32>,
    map: zenoh::pubsub::Publisher<'static>,
    assignment: zenoh::pubsub::Publisher<'static>,
    frame: zenoh::pubsub::Publisher<'static>,
}

impl Downlink {
    fn run(self, ready: mpsc::Sender<Result<(), BridgeError>>) -> Result<(), BridgeError> {
        let setup = (|| {
            let bus = Bus::join(&self.config, "bridge-down")?;
            let map = bus.subscriber::<MapTopic>()?;
            let assignments = bus.slice_subscriber::<AssignmentTopic>()?;
            let frames = bus.slice_subscriber::<FrameTopic>()?;
            let mut out = Vec::new();
            for (name, seats) in &self.hosts {
                let publisher =
                    |what| declare_publisher(&self.session, proto::down_key(self.run, name, what));
                out.push(Outbound {
                    name: name.to_string(),
                    seats: seats.clone(),
                    map: publisher(Down::Map)?,
                    assignment: publisher(Down::Assignment)?,
                    frame: publisher(Down::Frame)?,
                });
            }
            Ok::<_, BridgeError>((bus, map, assignments, frames, out))
        })();
        let (_bus, map, assignments, frames, out) = match setup {
            Ok(s) => {
                let _ = ready.send(Ok(()));
                s
            }
            Err(e) => {
                let _ = ready.send(Err(e));
                return Ok(());
            }
        };
        let set = WaitSet::for_helper()?;
        let waiter = set.attach(&[&map, &assignments, &frames])?;
        let mut stopped = false;
        while !stopped && !self.stop.load(Ordering::SeqCst) {
            waiter.wait(IDLE)?;
            // Order matters: the lockstep published the assignment before the frame it
            // waited for, so taking assignments first keeps that order on the link.
            let mut sends: Vec<(usize, Down, Vec<u8>)> = Vec::new();
            map.drain(|m| {
                for k in 0..out.len() {
                    sends.push((k, Down::Map, bytes_of(&m).to_vec()));
                }
            })?;
            assignments.drain(|view| {
                if let Ok(orders) = view.entries() {
                    let bytes = encode_slice(view.header(), orders.iter().copied());
                    for k in 0..out.len() {
                        sends.push((k, Down::Assignment, bytes.clone()));
                    }
                }
            })?;
            frames.drain(|view| {
                let header = *view.header();
                stopped |= header.flags.contains(FrameFlags::STOP);
                for (k, host) in out.iter().enumerate() {
                    let entries = host
                        .seats
                        .iter()
                        .filter_map(|&id| view.entry(id as usize).ok());
                    sends.push((k, Down::Frame, encode_slice(&header, entries)));
                }
            })?;
            if sends.is_empty() {
                continue;
            }
            let live: Vec<bool> = {
                let state = self.shared.lock();
                out.iter()
                    .map(|o| state.hosts.get(&o.name).is_some_and(|l| !l.lost))
                    .collect()
            };
            let mut sent = vec![0u64; out.len()];
            for (k, what, bytes) in sends {
                if !live[k] {
                    continue;
                }
                let publisher = match what {
                    Down::Map => &out[k].map,
                    Down::Assignment => &out[k].assignment,
                    Down::Frame => &out[k].frame,
                };
                match publisher.put(bytes).wait() {
                    Ok(()) => sent[k] += 1,
                    Err(e) => tracing::warn!(host = %out[k].name, error = %e, "send to host"),
                }
            }
            let mut state = self.shared.lock();
            if stopped {
                state.stopping = true;
            }
            for (o, n) in out.iter().zip(sent) {
                if let Some(line) = state.hosts.get_mut(&o.name) {
                    line.to_host += n;
                }
            }
        }
        Ok(())
    }
}

pub(crate) fn declare_publisher(
    session: &zenoh::Session,
    key: String,
) -> Result<zenoh::pubsub::Publisher<'static>, BridgeError> {
    session
        .declare_publisher(key)
        // Each sample goes out at once instead of waiting to share a batch: the lockstep
        // waits for it.
        .express(true)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .map_err(|e| zerr("declare a publisher", e))
}

struct Uplink {
    run: u64,
    shared: Arc<Shared>,
    stop: Arc<AtomicBool>,
    config: BusConfig,
    remote: Vec<u32>,
    samples: mpsc::Receiver<(String, Vec<u8>)>,
}

impl Uplink {
    fn run(self, ready: mpsc::Sender<Result<(), BridgeError>>) -> Result<(), BridgeError> {
        let setup = (|| {
            let bus = Bus::join(&self.config, "bridge-up")?;
            let mut publishers = HashMap::new();
            for &id in &self.remote {
                // One port per remote robot, as the robot's own process would have: each gets
                // its own queue to every subscriber, and its sequence numbers stay its own.
                publishers.insert(id, bus.publisher::<ReportTopic>(id)?);
            }
            Ok::<_, BridgeError>((bus, publishers))
        })();
        let (bus, publishers) = match setup {
            Ok(s) => {
                let _ = ready.send(Ok(()));
                s
            }
            Err(e) => {
                let _ = ready.send(Err(e));
                return Ok(());
            }
        };
        let limits = bus.limits();
        loop {
            match self.samples.recv_timeout(IDLE) {
                Ok((key, bytes)) => self.take(&key, &bytes, &limits, &publishers)?,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if self.stop.load(Ordering::SeqCst) {
                        break;
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
        Ok(())
    }

    fn take(
        &self,
        key: &str,
        bytes: &[u8],
        limits: &Limits,
        publishers: &HashMap<u32, bus::Publisher<ReportTopic>>,
    ) -> Result<(), BridgeError> {
        let mut state = self.shared.lock();
        let state = &mut *state;
        let Some((name, kind)) = proto::parse_up_key(self.run, key) else {
            state.strays += 1;
            return Ok(());
        };
        let Some(line) = state.hosts.get_mut(name) else {
            state.strays += 1;
            return Ok(());
        };
        if line.lost {
            line.rejected_here += 1;
            return Ok(());
        }
        line.last_heard = Instant::now();
        tracing::trace!(host = name, ?kind, bytes = bytes.len(), "from host");
        match kind {
            Up::Report => {
                let Ok(reports) = read_many::<RobotReport>(bytes) else {
                    line.rejected_here += 1;
                    return Ok(());
                };
                for mut report in reports {
                    let valid = report.validate(limits).is_ok();
                    let publisher = publishers
                        .get(&report.meta.sender)
                        .filter(|_| line.seats.contains(&report.meta.sender));
                    let (true, Some(publisher)) = (valid, publisher) else {
                        // Malformed, or a host speaking for a robot it was not given.
                        line.rejected_here += 1;
                        tracing::debug!(
                            host = name,
                            sender = report.meta.sender,
                            valid,
                            "report refused"
                        );
                        continue;
                    };
                    let offset = line.offset;
                    report.restamp(|ns| offset.to_orchestrator(ns));
                    publisher.send_unstamped(report)?;
                    line.from_host += 1;
                }
            }
            Up::Event => match proto::decode::<HostEvent>(bytes) {
                Some(HostEvent::RobotEnded { id, exit }) if line.seats.contains(&id) => {
                    state.events.push(LinkEvent::RobotEnded { id, exit });
                    self.shared.news.store(true, Ordering::SeqCst);
                }
                Some(HostEvent::Stats(stats)) => {
                    line.latency_us.extend_from_slice(&stats.frame_latency_us);
                    line.host.down_accepted += stats.down_accepted;
                    line.host.down_rejected += stats.down_rejected;
                    line.host.up_sent += stats.up_sent;
                    line.host.up_rejected += stats.up_rejected;
                }
                Some(HostEvent::Done { leftovers }) => {
                    line.leftovers = Some(leftovers);
                    self.shared.changed.notify_all();
                }
                _ => line.rejected_here += 1,
            },
        }
        Ok(())
    }
}

//! A host agent's side of the link: its session with the orchestrator ([`HostLink`], kept
//! across runs), and one run's traffic between the link and the host's own bus ([`HostRun`]).
//!
//! On the host the agent stands where the orchestrator and the planner stand on theirs: it
//! creates the host bus's services and publishes the map, the assignments and the frames it
//! receives (a frame with the host's robots' entries in their places, the rest empty), in the
//! order they were sent, from a thread of its own. Its main thread takes the robots' reports
//! from the host bus, refuses any for an id the host was not given, and sends the rest in one
//! sample per wake-up ([`HostRun::pump`]).

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use bus::ServiceHandles;
use bus::clock::monotonic_ns;
use bus::topics::{AssignmentTopic, FrameTopic, MapTopic, ReportTopic};
use bus::{
    Bus, BusConfig, FrameFlags, FrameHeader, MAX_ROBOT_PROCESSES, MAX_ROBOT_TYPES, RobotSense,
    SENDER_ORCHESTRATOR, SENDER_PLANNER, Validate, WaitSet, Wake, WorldMap,
};
use zenoh::Wait;
use zenoh::sample::SampleKind;

use crate::BridgeError;
use crate::clock::{Offset, Restamp};
use crate::codec::{bytes_of, decode_checked, decode_slice, read};
use crate::hub::{IDLE, declare_publisher, zerr};
use crate::proto::{self, ClockReading, Down, HostEvent, HostStats, JoinReply, JoinRequest, Up};
use crate::session::{HostName, Secret};

/// Frames between two [`HostEvent::Stats`]: the orchestrator has the figures of a host that
/// dies up to this many frames before.
const STATS_EVERY: u64 = 50;

/// A host agent's session with the orchestrator.
pub struct HostLink {
    session: zenoh::Session,
    name: HostName,
    joins: Mutex<mpsc::Receiver<zenoh::query::Query>>,
    _token: zenoh::liveliness::LivelinessToken,
    _join: zenoh::query::Queryable<()>,
    _clock: zenoh::query::Queryable<()>,
}

impl std::fmt::Debug for HostLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HostLink")
            .field("name", &self.name)
            .finish()
    }
}

/// A join request waiting for the agent's answer.
#[derive(Debug)]
pub struct Join {
    /// What the orchestrator asks.
    pub request: JoinRequest,
    query: zenoh::query::Query,
}

impl Join {
    /// Tells the orchestrator the host takes the run.
    pub fn accept(self) -> Result<(), BridgeError> {
        self.answer(&JoinReply::Accepted {
            pid: std::process::id(),
        })
    }

    /// Tells the orchestrator the host cannot take the run, and why.
    pub fn refuse(self, reason: String) -> Result<(), BridgeError> {
        self.answer(&JoinReply::Refused { reason })
    }

    fn answer(self, reply: &JoinReply) -> Result<(), BridgeError> {
        self.query
            .reply(self.query.key_expr().clone(), proto::encode(reply))
            .wait()
            .map_err(|e| zerr("answer the join", e))
    }
}

impl HostLink {
    /// Connects to the run's orchestrator at `endpoint` as `name`, proving `secret`, and
    /// announces the host. Fails after `timeout` if nobody listens there or the secret (or
    /// the name) is refused.
    pub fn connect(
        endpoint: &str,
        name: &HostName,
        secret: &Secret,
        timeout: Duration,
    ) -> Result<Self, BridgeError> {
        let session = crate::session::open_host(endpoint, name, secret, timeout)?;
        let clock = session
            .declare_queryable(proto::clock_key(name))
            .callback(|query| {
                let reading = ClockReading {
                    host_ns: monotonic_ns(),
                };
                let _ = query
                    .reply(query.key_expr().clone(), proto::encode(&reading))
                    .wait();
            })
            .wait()
            .map_err(|e| zerr("declare the clock", e))?;
        let (tx, joins) = mpsc::channel();
        let join = session
            .declare_queryable(proto::join_key(name))
            .callback(move |query| {
                let _ = tx.send(query);
            })
            .wait()
            .map_err(|e| zerr("declare the join", e))?;
        // Last: the orchestrator waits for this token, then asks at once.
        let token = session
            .liveliness()
            .declare_token(proto::host_token(name))
            .wait()
            .map_err(|e| zerr("declare the host's token", e))?;
        Ok(Self {
            session,
            name: name.clone(),
            joins: Mutex::new(joins),
            _token: token,
            _join: join,
            _clock: clock,
        })
    }

    /// The next join request, if one comes within `timeout`. A request that is malformed or
    /// not for this host is refused here.
    pub fn next_join(&self, timeout: Duration) -> Option<Join> {
        let query = self
            .joins
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .recv_timeout(timeout)
            .ok()?;
        let request = query
            .payload()
            .and_then(|p| proto::decode::<JoinRequest>(&p.to_bytes()));
        let join = match request {
            Some(request) => Join { request, query },
            None => {
                let _ = query
                    .reply(
                        query.key_expr().clone(),
                        proto::encode(&JoinReply::Refused {
                            reason: "malformed join request".into(),
                        }),
                    )
                    .wait();
                return None;
            }
        };
        match check_request(&join.request, &self.name) {
            Ok(()) => Some(join),
            Err(reason) => {
                tracing::warn!(%reason, "join refused");
                let _ = join.refuse(reason);
                None
            }
        }
    }

    /// The host's name.
    pub fn name(&self) -> &HostName {
        &self.name
    }

    /// Closes the session (what was sent before goes out first).
    pub fn close(self) {
        if let Err(e) = self.session.close().wait() {
            tracing::debug!(error = %e, "closing the session");
        }
    }
}

/// Whether a join request, read off the link, is one this host `name` can serve: its name,
/// a swarm a bus of one process per robot holds (the agent starts one per seat), seats that
/// are distinct robots of that swarm with known types.
pub fn check_request(request: &JoinRequest, name: &HostName) -> Result<(), String> {
    if request.host != name.as_str() {
        return Err(format!("this is host `{name}`, not `{}`", request.host));
    }
    if request.robots_total == 0 || request.robots_total as usize > MAX_ROBOT_PROCESSES {
        return Err(format!(
            "a swarm of {} robots: a host runs a process per robot, and the bus holds 1 to \
             {MAX_ROBOT_PROCESSES}",
            request.robots_total
        ));
    }
    if request.seats.is_empty() {
        return Err("no robots to run".into());
    }
    let mut ids = BTreeSet::new();
    for seat in &request.seats {
        if seat.id >= request.robots_total || !ids.insert(seat.id) {
            return Err(format!("robot id {} is out of range or repeated", seat.id));
        }
        if seat.kind as usize >= MAX_ROBOT_TYPES {
            return Err(format!("robot {} has type {}", seat.id, seat.kind));
        }
    }
    Ok(())
}

/// What [`HostRun::pump`] saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pumped {
    /// Reports (if any) went out.
    Idle,
    /// SIGTERM or SIGINT: the agent should leave.
    Terminate,
}

#[derive(Default)]
struct Counters {
    down_accepted: AtomicU64,
    down_rejected: AtomicU64,
    up_sent: AtomicU64,
    up_rejected: AtomicU64,
    frames: AtomicU64,
    latency_us: Mutex<Vec<u32>>,
}

impl Counters {
    /// The figures since the last call.
    fn take(&self) -> HostStats {
        let take = |c: &AtomicU64| c.swap(0, Ordering::Relaxed);
        HostStats {
            down_accepted: take(&self.down_accepted),
            down_rejected: take(&self.down_rejected),
            up_sent: take(&self.up_sent),
            up_rejected: take(&self.up_rejected),
            frame_latency_us: std::mem::take(
                &mut *self.latency_us.lock().unwrap_or_else(|e| e.into_inner()),
            ),
        }
    }
}

#[derive(Default)]
struct Flags {
    stopped: AtomicBool,
    orchestrator_gone: AtomicBool,
}

/// One run on a host: the link's traffic to and from the host's bus.
pub struct HostRun {
    seats: BTreeSet<u32>,
    offset: Offset,
    reports: bus::Subscriber<ReportTopic>,
    set: WaitSet,
    up_reports: zenoh::pubsub::Publisher<'static>,
    up_events: zenoh::pubsub::Publisher<'static>,
    flags: Arc<Flags>,
    counters: Arc<Counters>,
    stats_sent_at: u64,
    down_subscriber: Option<zenoh::pubsub::Subscriber<()>>,
    _run_watch: zenoh::pubsub::Subscriber<()>,
    down: Option<JoinHandle<Result<(), BridgeError>>>,
    // Dropped last: the ports above belong to this node and these services.
    _services: ServiceHandles,
    _bus: Bus,
}

impl std::fmt::Debug for HostRun {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HostRun")
            .field("seats", &self.seats)
            .finish()
    }
}

impl HostRun {
    /// Creates the host bus of `config` (sized for the whole swarm: frames are indexed by
    /// robot id) and starts carrying the run's samples. The robots may start once it returns.
    pub fn start(
        link: &HostLink,
        request: &JoinRequest,
        config: &BusConfig,
    ) -> Result<Self, BridgeError> {
        let bus = Bus::join(config, "host-agent")?;
        let services = bus.create_services()?;
        let reports = bus.subscriber::<ReportTopic>()?;
        let run = request.run;
        let name = &link.name;
        let flags = Arc::new(Flags::default());
        let counters = Arc::new(Counters::default());
        let offset = Offset(request.clock_offset_ns);
        let seats: BTreeSet<u32> = request.seats.iter().map(|s| s.id).collect();

        let watch = Arc::clone(&flags);
        let run_watch = link
            .session
            .liveliness()
            .declare_subscriber(proto::run_token(run))
            .history(true)
            .callback(move |sample| {
                if sample.kind() == SampleKind::Delete {
                    watch.orchestrator_gone.store(true, Ordering::SeqCst);
                }
            })
            .wait()
            .map_err(|e| zerr("watch the run's token", e))?;

        let (tx, rx) = mpsc::channel::<(String, Vec<u8>)>();
        let (ready_tx, ready_rx) = mpsc::channel();
        let republish = Republisher {
            config: config.clone(),
            seats: seats.clone(),
            offset,
            flags: Arc::clone(&flags),
            counters: Arc::clone(&counters),
            samples: rx,
        };
        let down = std::thread::Builder::new()
            .name("bridge-down".into())
            .spawn(move || republish.run(ready_tx))
            .map_err(|e| BridgeError::Io(format!("start thread bridge-down: {e}")))?;
        ready_rx
            .recv()
            .map_err(|_| BridgeError::Protocol("the bridge thread ended at start".into()))??;
        let down_subscriber = link
            .session
            .declare_subscriber(proto::down_keys(run, name))
            .callback(move |sample| {
                let _ = tx.send((
                    sample.key_expr().as_str().to_string(),
                    sample.payload().to_bytes().into_owned(),
                ));
            })
            .wait()
            .map_err(|e| zerr("subscribe to the orchestrator", e))?;
        Ok(Self {
            seats,
            offset,
            reports,
            set: WaitSet::new()?,
            up_reports: declare_publisher(&link.session, proto::up_key(run, name, Up::Report))?,
            up_events: declare_publisher(&link.session, proto::up_key(run, name, Up::Event))?,
            flags,
            counters,
            stats_sent_at: 0,
            down_subscriber: Some(down_subscriber),
            _run_watch: run_watch,
            down: Some(down),
            _services: services,
            _bus: bus,
        })
    }

    /// Waits up to `timeout` for reports of the host's robots and sends them, in one sample;
    /// every [`STATS_EVERY`] frames the link figures too.
    pub fn pump(&mut self, timeout: Duration) -> Result<Pumped, BridgeError> {
        let waiter = self.set.attach(&[&self.reports])?;
        if waiter.wait(timeout)? == Wake::Terminate {
            return Ok(Pumped::Terminate);
        }
        let mut batch = Vec::new();
        let mut refused = 0u64;
        let offset = self.offset;
        self.reports.drain(|mut report| {
            if self.seats.contains(&report.meta.sender) {
                report.restamp(|ns| offset.to_orchestrator(ns));
                batch.extend_from_slice(bytes_of(&report));
            } else {
                refused += 1;
                tracing::warn!(
                    sender = report.meta.sender,
                    "a robot on this host claims an id it was not given"
                );
            }
        })?;
        let sent = (batch.len() / std::mem::size_of::<bus::RobotReport>()) as u64;
        if !batch.is_empty() {
            tracing::trace!(reports = sent, "reports to the orchestrator");
            self.up_reports
                .put(batch)
                .wait()
                .map_err(|e| zerr("send reports", e))?;
        }
        self.counters.up_sent.fetch_add(sent, Ordering::Relaxed);
        self.counters
            .up_rejected
            .fetch_add(refused, Ordering::Relaxed);
        let frames = self.counters.frames.load(Ordering::Relaxed);
        if frames >= self.stats_sent_at + STATS_EVERY {
            self.stats_sent_at = frames;
            self.send(&HostEvent::Stats(self.counters.take()))?;
        }
        Ok(Pumped::Idle)
    }

    /// The stop frame was published on the host's bus.
    pub fn stopped(&self) -> bool {
        self.flags.stopped.load(Ordering::SeqCst)
    }

    /// The orchestrator's token went away: it died, or the link broke.
    pub fn orchestrator_gone(&self) -> bool {
        self.flags.orchestrator_gone.load(Ordering::SeqCst)
    }

    /// Tells the orchestrator that robot `id`'s process ended (`exit` says how).
    pub fn robot_ended(&self, id: u32, exit: String) -> Result<(), BridgeError> {
        self.send(&HostEvent::RobotEnded { id, exit })
    }

    fn send(&self, event: &HostEvent) -> Result<(), BridgeError> {
        self.up_events
            .put(proto::encode(event))
            .wait()
            .map_err(|e| zerr("send an event", e))
    }

    /// Ends the run on the host: stops the republishing thread, sends the last figures and
    /// says it is done, with what it `leftovers` counted (call it once the robots are gone and
    /// the host bus's files are removed; the ports of this run go with it).
    pub fn finish(mut self, leftovers: impl FnOnce() -> u32) -> Result<(), BridgeError> {
        self.down_subscriber.take();
        if let Some(t) = self.down.take() {
            match t.join() {
                Ok(r) => r?,
                Err(_) => return Err(BridgeError::Protocol("the bridge thread panicked".into())),
            }
        }
        let stats = self.counters.take();
        let HostRun {
            up_events,
            reports,
            set,
            _services,
            _bus,
            ..
        } = self;
        // The host bus's ports go before its files are counted.
        drop((reports, set, _services, _bus));
        let leftovers = leftovers();
        for event in [HostEvent::Stats(stats), HostEvent::Done { leftovers }] {
            up_events
                .put(proto::encode(&event))
                .wait()
                .map_err(|e| zerr("send an event", e))?;
        }
        Ok(())
    }
}

/// The host-side thread: puts what the orchestrator sent on the host's bus.
struct Republisher {
    config: BusConfig,
    seats: BTreeSet<u32>,
    offset: Offset,
    flags: Arc<Flags>,
    counters: Arc<Counters>,
    samples: mpsc::Receiver<(String, Vec<u8>)>,
}

struct HostPorts {
    map: bus::Publisher<MapTopic>,
    assignment: bus::SlicePublisher<AssignmentTopic>,
    frame: bus::SlicePublisher<FrameTopic>,
    entries: Vec<RobotSense>,
    limits: bus::Limits,
}

impl Republisher {
    fn run(self, ready: mpsc::Sender<Result<(), BridgeError>>) -> Result<(), BridgeError> {
        let setup = (|| {
            let bus = Bus::join(&self.config, "bridge-down")?;
            let ports = HostPorts {
                map: bus.publisher::<MapTopic>(SENDER_ORCHESTRATOR)?,
                assignment: bus.slice_publisher::<AssignmentTopic>(SENDER_PLANNER)?,
                frame: bus.slice_publisher::<FrameTopic>(SENDER_ORCHESTRATOR)?,
                entries: Vec::new(),
                limits: bus.limits(),
            };
            Ok::<_, BridgeError>((bus, ports))
        })();
        let (_bus, mut ports) = match setup {
            Ok(s) => {
                let _ = ready.send(Ok(()));
                s
            }
            Err(e) => {
                let _ = ready.send(Err(e));
                return Ok(());
            }
        };
        loop {
            match self.samples.recv_timeout(IDLE) {
                Ok((key, bytes)) => {
                    let what = key.rsplit('/').next().and_then(Down::from_name);
                    let accepted = match what {
                        Some(what) => self.republish(what, &bytes, &mut ports)?,
                        None => false,
                    };
                    let counter = if accepted {
                        &self.counters.down_accepted
                    } else {
                        tracing::debug!(key, "sample from the orchestrator refused");
                        &self.counters.down_rejected
                    };
                    counter.fetch_add(1, Ordering::Relaxed);
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
        Ok(())
    }

    /// Checks one sample like a subscriber on the bus would and publishes it; false if it
    /// was refused.
    fn republish(
        &self,
        what: Down,
        bytes: &[u8],
        ports: &mut HostPorts,
    ) -> Result<bool, BridgeError> {
        let to_host = |ns| self.offset.to_host(ns);
        match what {
            Down::Map => {
                let Ok(mut map) = read::<WorldMap>(bytes) else {
                    return Ok(false);
                };
                if map.validate(&ports.limits).is_err() {
                    return Ok(false);
                }
                map.restamp(to_host);
                ports.map.send_unstamped(map)?;
            }
            Down::Assignment => {
                let Ok((mut header, orders)) =
                    decode_checked::<AssignmentTopic>(bytes, &ports.limits)
                else {
                    return Ok(false);
                };
                header.restamp(to_host);
                ports
                    .assignment
                    .send_unstamped(orders.len(), |h| *h = header, |i| orders[i])?;
            }
            Down::Frame => {
                let Some(header) = self.frame(bytes, ports) else {
                    return Ok(false);
                };
                let sent_ns = header.meta.sent_ns;
                let mut header = header;
                header.restamp(to_host);
                let entries = &ports.entries;
                ports
                    .frame
                    .send_unstamped(entries.len(), |h| *h = header, |i| entries[i])?;
                let latency_us = monotonic_ns().saturating_sub(self.offset.to_host(sent_ns)) / 1000;
                self.counters
                    .latency_us
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push(latency_us.min(u32::MAX as u64) as u32);
                self.counters.frames.fetch_add(1, Ordering::Relaxed);
                if header.flags.contains(FrameFlags::STOP) {
                    self.flags.stopped.store(true, Ordering::SeqCst);
                }
            }
        }
        Ok(true)
    }

    /// A frame with only this host's entries made whole again in `ports.entries`: every slot
    /// empty but those of the host's robots. `None` if anything in it is wrong.
    fn frame(&self, bytes: &[u8], ports: &mut HostPorts) -> Option<FrameHeader> {
        let (header, entries) = decode_slice::<FrameHeader, RobotSense>(bytes).ok()?;
        header.validate(&ports.limits).ok()?;
        let len = header.robots as usize;
        ports.entries.clear();
        ports
            .entries
            .extend((0..len as u32).map(|robot| RobotSense {
                robot,
                ..Default::default()
            }));
        for entry in entries {
            entry.validate(&ports.limits).ok()?;
            if !self.seats.contains(&entry.robot) {
                return None;
            }
            *ports.entries.get_mut(entry.robot as usize)? = entry;
        }
        Some(header)
    }
}

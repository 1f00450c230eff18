//! `orchestrator bench-bus`: bus latency between separate processes, side by side with raw
//! iceoryx2, Unix domain sockets and TCP over loopback, in one run.
//!
//! Tests (each a row per transport and wake mode):
//! - `pingpong`: round trip of 8 B, 4 KiB, 64 KiB and 1 MiB payloads, written whole by the sender
//!   and read whole (every word checked) by the receiver on both legs;
//! - `fanout`: one publisher, N subscriber processes; the time from just before the send until
//!   the last subscriber has read the sample (CLOCK_MONOTONIC, comparable across processes);
//! - `fanin`: N publisher processes, paced, to one subscriber; the one-way time of each sample.
//!
//! The peers run as the hidden `bench-peer` subcommand of this binary. Every row gets its own
//! bus configuration; its peers are killed and reaped if they do not leave, and its files are
//! purged and counted.

mod board;
mod links;
mod peers;
mod zenoh_link;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use bus::bench::baseline::{
    RawReceiver, RawSender, RawSliceReceiver, RawSliceSender, with_waitset,
};
use bus::bench::probe::{FaninTopic, FanoutTopic, PingTopic, PongTopic};
use bus::clock::monotonic_ns;
use bus::liveness::RunGuard;
use bus::{Bus, BusConfig, BusError, WaitSet, WakeMode};
use rand::{RngExt, SeedableRng};
use zenoh::Wait;

use board::Board;
use links::{
    BusRx, BusSliceRx, BusSliceTx, BusTx, DatagramRx, DatagramTx, Got, MultiStreamRx,
    MultiStreamTx, RawRx, RawSliceRx, RawSliceTx, RawTx, Rx, StreamLink, StreamReader, Tx,
};
pub use peers::Launcher;
use peers::Peers;

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// A socket, file or process operation failed.
    #[error("{what}: {source}")]
    Io {
        /// The operation.
        what: String,
        /// Why.
        source: std::io::Error,
    },
    /// A peer or the protocol misbehaved.
    #[error("{0}")]
    Protocol(String),
}

/// The tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TestKind {
    /// Round trip between two processes.
    Pingpong,
    /// One publisher to N subscriber processes.
    Fanout,
    /// N publisher processes to one subscriber.
    Fanin,
}

/// Transports compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Transport {
    /// The project's own ports (`bus::Publisher` …, doorbell wake-ups).
    Bus,
    /// Raw iceoryx2: publisher/subscriber plus notifier/listener/WaitSet.
    Iceoryx2,
    /// Unix domain sockets (stream for ping-pong, datagrams for fan-out and fan-in).
    Uds,
    /// TCP over loopback (TCP_NODELAY).
    Tcp,
    /// Ping-pong only, blocking only: a Zenoh session between the two processes over
    /// loopback TCP (what crossing to another host costs).
    Zenoh,
    /// Ping-pong only, spin only: two threads of one process hand the payload over through
    /// shared memory and an atomic flag, with no transport at all. The floor of any zero-copy
    /// round trip under the same rule (payload written and read whole on both legs).
    Memory,
}

/// How the receiving side waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WakeKind {
    /// Sleep until woken.
    Blocking,
    /// Busy-poll.
    Spin,
    /// Spin briefly (adaptive, bounded by the cores), then sleep: the bus only.
    Hybrid,
}

impl WakeKind {
    fn mode(self) -> WakeMode {
        match self {
            WakeKind::Blocking => WakeMode::Blocking,
            WakeKind::Spin => WakeMode::Spin,
            WakeKind::Hybrid => WakeMode::Hybrid,
        }
    }
}

/// Command line of `bench-bus`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Fewer samples per row: the whole run finishes in under a minute.
    #[arg(long)]
    pub quick: bool,
    /// Also write the rows as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Run only these tests (default: all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub only: Vec<TestKind>,
    /// Peer counts of the fan-out and fan-in tests.
    #[arg(long, value_delimiter = ',', default_values_t = [10u32, 50, 100])]
    pub peers: Vec<u32>,
    /// Only these transports (default: all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub transports: Vec<Transport>,
    /// Only these wake modes (default: all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub wakes: Vec<WakeKind>,
    /// Ping-pong payloads in bytes, multiples of 8 up to 1 MiB (default: 8, 4096, 65536,
    /// 1048576).
    #[arg(long, value_delimiter = ',')]
    pub payloads: Vec<usize>,
    /// Ping-pong round trips per payload (default: by payload and --quick).
    #[arg(long)]
    pub samples: Option<u64>,
    /// Tiny sample counts, for the smoke test.
    #[arg(long, hide = true)]
    pub smoke: bool,
}

/// What a peer process does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Role {
    /// Answers ping-pong requests.
    Pong,
    /// A fan-out subscriber.
    FanoutSub,
    /// A fan-in publisher.
    FaninPub,
}

/// Command line of a `bench-peer` process (started by `bench-bus`).
#[derive(Debug, Clone, clap::Args)]
pub struct PeerArgs {
    /// What to do.
    #[arg(long, value_enum)]
    pub role: Role,
    /// Transport.
    #[arg(long, value_enum)]
    pub transport: Transport,
    /// Wake mode.
    #[arg(long, value_enum)]
    pub wake: WakeKind,
    /// This peer's index.
    #[arg(long)]
    pub index: u32,
    /// Peers in the row.
    #[arg(long)]
    pub peers: u32,
    /// Fan-in: messages to send.
    #[arg(long, default_value_t = 0)]
    pub messages: u64,
    /// Fan-in: period between one peer's messages, µs.
    #[arg(long, default_value_t = 1000)]
    pub period_us: u64,
    /// TCP port of the bench parent (tcp transport).
    #[arg(long, default_value_t = 0)]
    pub port: u16,
    /// The row's bus (also names the socket directory and the board).
    #[command(flatten)]
    pub bus: BusConfig,
}

/// One row of results.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    /// Test.
    pub test: TestKind,
    /// Transport.
    pub transport: Transport,
    /// Wake mode.
    pub wake: WakeKind,
    /// Payload bytes (excluding headers).
    pub payload_bytes: usize,
    /// Peer processes besides the bench parent.
    pub n: u32,
    /// Samples measured.
    pub samples: u64,
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    pub p999_us: f64,
    /// Largest, µs.
    pub max_us: f64,
    /// Samples lost or corrupt.
    pub lost: u64,
}

/// A stop request in the round field.
const STOP: u64 = u64::MAX;
/// How long a peer waits in silence before it gives up (the parent is gone or stuck).
const PEER_PATIENCE: Duration = Duration::from_secs(30);
/// How long the parent waits for one answer before counting it lost.
const ANSWER_PATIENCE: Duration = Duration::from_secs(2);
/// How long peers may take to come up.
const STARTUP: Duration = Duration::from_secs(30);

struct Plan {
    pingpong: Vec<(usize, u64)>,
    /// Turns the ping-pong transports take (each runs `samples / chunks` per turn).
    chunks: u64,
    fanout_rounds: u64,
    fanin_messages: u64,
}

impl Plan {
    fn new(args: &BenchArgs) -> Self {
        if args.smoke {
            Plan {
                pingpong: vec![(1, 20), (512, 20), (8192, 5), (131_072, 3)],
                chunks: 1,
                fanout_rounds: 5,
                fanin_messages: 5,
            }
        } else if args.quick {
            Plan {
                pingpong: vec![(1, 3000), (512, 2000), (8192, 500), (131_072, 100)],
                chunks: 2,
                fanout_rounds: 150,
                fanin_messages: 20,
            }
        } else {
            Plan {
                pingpong: vec![(1, 20_000), (512, 20_000), (8192, 5000), (131_072, 1000)],
                chunks: 5,
                fanout_rounds: 2000,
                fanin_messages: 200,
            }
        }
    }
}

/// Nanosecond latencies of one row.
struct Latencies(hdrhistogram::Histogram<u64>);

impl Latencies {
    fn new() -> Self {
        // Constant bounds within hdrhistogram's documented limits: this cannot fail.
        #[allow(clippy::expect_used)]
        let h = hdrhistogram::Histogram::new_with_bounds(1, 600_000_000_000, 3)
            .expect("constant histogram bounds are valid");
        Self(h)
    }

    fn record(&mut self, ns: u64) {
        self.0.saturating_record(ns.max(1));
    }

    fn row(
        &self,
        test: TestKind,
        transport: Transport,
        wake: WakeKind,
        bytes: usize,
        n: u32,
        lost: u64,
    ) -> Row {
        let us = |q: f64| self.0.value_at_quantile(q) as f64 / 1000.0;
        Row {
            test,
            transport,
            wake,
            payload_bytes: bytes,
            n,
            samples: self.0.len(),
            p50_us: us(0.5),
            p99_us: us(0.99),
            p999_us: us(0.999),
            max_us: self.0.max() as f64 / 1000.0,
            lost,
        }
    }
}

/// One row's bus configuration, socket directory and board; purged when dropped.
struct RowRun {
    config: BusConfig,
    dir: PathBuf,
    board: Board,
    /// Last, so that the board is closed before the run's files go.
    _guard: RunGuard,
}

impl RowRun {
    fn new(peers: u32) -> Result<Self, BenchError> {
        let config = BusConfig::unique(&std::env::temp_dir(), peers.max(2))?;
        let _guard = RunGuard::new(&config);
        // The run's root fresh and private, as an orchestrator run makes it.
        config.create_root()?;
        let dir = config.root.join("bench");
        bus::run_files::ensure_dir(&dir).map_err(|source| BenchError::Io {
            what: format!("create {}", dir.display()),
            source: source.into(),
        })?;
        let board = Board::open(&config)?;
        Ok(Self {
            config,
            dir,
            board,
            _guard,
        })
    }

    fn wait_ready(&self, peers: u32, children: &mut Peers) -> Result<(), BenchError> {
        let deadline = Instant::now() + STARTUP;
        loop {
            let ready =
                Board::wait_at_least(&self.board.head().ready, peers, Duration::from_millis(100));
            if ready >= peers {
                return Ok(());
            }
            children.check_alive()?;
            if Instant::now() >= deadline {
                return Err(BenchError::Protocol(format!(
                    "{ready} of {peers} peers came up within {STARTUP:?}"
                )));
            }
        }
    }
}

/// Runs the benchmark, prints the table (and writes the JSON). Returns the rows.
pub fn run(args: &BenchArgs) -> Result<Vec<Row>, BenchError> {
    run_with(args, &Launcher::this_binary()?)
}

/// Like [`run`], with the peers started by `launcher`.
pub fn run_with(args: &BenchArgs, launcher: &Launcher) -> Result<Vec<Row>, BenchError> {
    let mut plan = Plan::new(args);
    if !args.payloads.is_empty() {
        let words: Vec<usize> = args
            .payloads
            .iter()
            .map(|b| (b / 8).clamp(1, bus::bench::probe::MAX_PROBE_WORDS))
            .collect();
        plan.pingpong.retain(|(w, _)| words.contains(w));
        for w in words {
            if !plan.pingpong.iter().any(|(pw, _)| *pw == w) {
                plan.pingpong.push((w, 1000));
            }
        }
    }
    if let Some(n) = args.samples {
        for p in &mut plan.pingpong {
            p.1 = n.max(1);
        }
    }
    let wants = |t: TestKind| args.only.is_empty() || args.only.contains(&t);
    let picked = |t: Transport, w: WakeKind| {
        (args.transports.is_empty() || args.transports.contains(&t))
            && (args.wakes.is_empty() || args.wakes.contains(&w))
    };
    let started = Instant::now();
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    let mut leftovers = 0usize;
    let mut record = |label: String, result: Result<(Row, usize), BenchError>| match result {
        Ok((row, left)) => {
            eprintln!(
                "  {:<9} {:<8} {:<8} {:>8} B n={:<3} p50 {:>9.1} µs",
                label,
                row.transport_name(),
                row.wake_name(),
                row.payload_bytes,
                row.n,
                row.p50_us
            );
            leftovers += left;
            rows.push(row);
        }
        Err(e) => {
            eprintln!("  {label}: FAILED: {e}");
            failures.push(format!("{label}: {e}"));
        }
    };
    if wants(TestKind::Pingpong) {
        let modes: Vec<(Transport, WakeKind)> = [
            (Transport::Bus, WakeKind::Blocking),
            (Transport::Iceoryx2, WakeKind::Blocking),
            (Transport::Uds, WakeKind::Blocking),
            (Transport::Tcp, WakeKind::Blocking),
            (Transport::Zenoh, WakeKind::Blocking),
            (Transport::Bus, WakeKind::Hybrid),
            (Transport::Bus, WakeKind::Spin),
            (Transport::Iceoryx2, WakeKind::Spin),
            (Transport::Uds, WakeKind::Spin),
            (Transport::Tcp, WakeKind::Spin),
            (Transport::Memory, WakeKind::Spin),
        ]
        .into_iter()
        .filter(|&(t, w)| picked(t, w))
        .collect();
        for &(words, samples) in &plan.pingpong {
            // The transports take turns in chunks, so that a change in the machine's load
            // during the run falls on all of them alike.
            let chunk = samples.div_ceil(plan.chunks).max(1);
            let mut acc: Vec<Result<(Latencies, u64, usize), BenchError>> =
                modes.iter().map(|_| Ok((Latencies::new(), 0, 0))).collect();
            for _ in 0..plan.chunks {
                for (k, &(transport, wake)) in modes.iter().enumerate() {
                    let Some(Ok((lat, lost, left))) = acc.get_mut(k) else {
                        continue;
                    };
                    match pingpong(launcher, transport, wake, words, chunk) {
                        Ok((l, lo, le)) => {
                            if let Err(e) = lat.0.add(&l.0) {
                                acc[k] = Err(BenchError::Protocol(e.to_string()));
                                continue;
                            }
                            *lost += lo;
                            *left += le;
                        }
                        Err(e) => acc[k] = Err(e),
                    }
                }
            }
            for (&(transport, wake), result) in modes.iter().zip(acc) {
                record(
                    "pingpong".into(),
                    result.map(|(lat, lost, left)| {
                        (
                            lat.row(TestKind::Pingpong, transport, wake, words * 8, 1, lost),
                            left,
                        )
                    }),
                );
            }
        }
    }
    for test in [TestKind::Fanout, TestKind::Fanin] {
        if !wants(test) {
            continue;
        }
        for &n in &args.peers {
            for (transport, wake) in [
                (Transport::Bus, WakeKind::Blocking),
                (Transport::Iceoryx2, WakeKind::Blocking),
                (Transport::Uds, WakeKind::Blocking),
                (Transport::Tcp, WakeKind::Blocking),
                (Transport::Bus, WakeKind::Hybrid),
            ] {
                if !picked(transport, wake) {
                    continue;
                }
                let result = match test {
                    TestKind::Fanout => fanout(launcher, transport, wake, n, plan.fanout_rounds),
                    _ => fanin(launcher, transport, wake, n, plan.fanin_messages),
                };
                record(format!("{test:?}").to_lowercase(), result);
            }
        }
    }
    print_table(&rows);
    println!(
        "{} rows in {:.1} s; {} samples lost; {} shm files left after purge",
        rows.len(),
        started.elapsed().as_secs_f64(),
        rows.iter().map(|r| r.lost).sum::<u64>(),
        leftovers
    );
    if let Some(path) = &args.json {
        let json =
            serde_json::to_vec_pretty(&rows).map_err(|e| BenchError::Protocol(e.to_string()))?;
        crate::report::write_atomic(path, &json).map_err(|e| BenchError::Io {
            what: format!("write {}", path.display()),
            source: std::io::Error::other(e.to_string()),
        })?;
    }
    if !failures.is_empty() {
        return Err(BenchError::Protocol(format!(
            "{} rows failed: {}",
            failures.len(),
            failures.join("; ")
        )));
    }
    if leftovers > 0 {
        return Err(BenchError::Protocol(format!(
            "{leftovers} shm files survived purge"
        )));
    }
    Ok(rows)
}

impl Row {
    fn transport_name(&self) -> &'static str {
        match self.transport {
            Transport::Bus => "bus",
            Transport::Iceoryx2 => "iceoryx2",
            Transport::Uds => "uds",
            Transport::Tcp => "tcp",
            Transport::Memory => "memory",
            Transport::Zenoh => "zenoh",
        }
    }
    fn wake_name(&self) -> &'static str {
        match self.wake {
            WakeKind::Blocking => "blocking",
            WakeKind::Spin => "spin",
            WakeKind::Hybrid => "hybrid",
        }
    }
    fn test_name(&self) -> &'static str {
        match self.test {
            TestKind::Pingpong => "pingpong",
            TestKind::Fanout => "fanout",
            TestKind::Fanin => "fanin",
        }
    }
}

fn print_table(rows: &[Row]) {
    println!(
        "{:<9} {:<9} {:<9} {:>13} {:>4} {:>8} {:>10} {:>10} {:>10} {:>10} {:>5}",
        "test",
        "transport",
        "wake",
        "payload_bytes",
        "n",
        "samples",
        "p50_us",
        "p99_us",
        "p999_us",
        "max_us",
        "lost"
    );
    for r in rows {
        println!(
            "{:<9} {:<9} {:<9} {:>13} {:>4} {:>8} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>5}",
            r.test_name(),
            r.transport_name(),
            r.wake_name(),
            r.payload_bytes,
            r.n,
            r.samples,
            r.p50_us,
            r.p99_us,
            r.p999_us,
            r.max_us,
            r.lost
        );
    }
}

fn io_err(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> BenchError {
    let what = what.into();
    move |source| BenchError::Io { what, source }
}

fn peer_args(
    role: Role,
    transport: Transport,
    wake: WakeKind,
    index: u32,
    peers: u32,
    extra: &[String],
    run: &RowRun,
) -> Vec<String> {
    let name = |v: &dyn std::fmt::Debug| format!("{v:?}").to_lowercase();
    let mut args = vec![
        "--role".to_string(),
        match role {
            Role::Pong => "pong".into(),
            Role::FanoutSub => "fanout-sub".into(),
            Role::FaninPub => "fanin-pub".into(),
        },
        "--transport".into(),
        name(&transport),
        "--wake".into(),
        name(&wake),
        "--index".into(),
        index.to_string(),
        "--peers".into(),
        peers.to_string(),
    ];
    args.extend(extra.iter().cloned());
    args.extend(run.config.to_args());
    args
}

/// Accepts `n` connections within the start-up bound.
fn accept_all<S>(
    n: u32,
    children: &mut Peers,
    mut accept: impl FnMut() -> std::io::Result<S>,
) -> Result<Vec<S>, BenchError> {
    let deadline = Instant::now() + STARTUP;
    let mut out = Vec::new();
    while out.len() < n as usize {
        match accept() {
            Ok(s) => out.push(s),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                children.check_alive()?;
                if Instant::now() >= deadline {
                    return Err(BenchError::Protocol(format!(
                        "{} of {n} peers connected within {STARTUP:?}",
                        out.len()
                    )));
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => return Err(io_err("accept")(e)),
        }
    }
    Ok(out)
}

// ---- ping-pong -----------------------------------------------------------------------------

fn pingpong(
    launcher: &Launcher,
    transport: Transport,
    wake: WakeKind,
    words: usize,
    samples: u64,
) -> Result<(Latencies, u64, usize), BenchError> {
    let run = RowRun::new(2)?;
    let mut children = Peers::new(launcher);
    let spin = wake == WakeKind::Spin;
    let warmup = if samples < 50 {
        1
    } else {
        (samples / 10).clamp(5, 200)
    };
    let mut lat = Latencies::new();
    let lost = match transport {
        Transport::Memory => memory_loop(words, warmup, samples, &mut lat)?,
        Transport::Zenoh => {
            let port = free_port()?;
            let endpoint = format!("tcp/127.0.0.1:{port}");
            let session = zenoh_link::listen(&endpoint)?;
            let mut rx = zenoh_link::ZenohRx::new(&session, zenoh_link::PONG)?;
            let mut tx = zenoh_link::ZenohTx::new(&session, zenoh_link::PING, 0)?;
            children.spawn(&peer_args(
                Role::Pong,
                transport,
                wake,
                0,
                1,
                &["--port".into(), port.to_string()],
                &run,
            ))?;
            run.wait_ready(1, &mut children)?;
            tx.await_subscriber(STARTUP)?;
            let lost = ping_loop(&mut tx, &mut rx, words, warmup, samples, &mut lat)?;
            drop((tx, rx));
            let _ = session.close().wait();
            lost
        }
        Transport::Bus => {
            let bus = Bus::join(&run.config, "bench-ping")?;
            let mut tx = BusSliceTx {
                port: bus.slice_publisher::<PingTopic>(0)?,
                sender: 0,
            };
            let sub = bus.slice_subscriber::<PongTopic>()?;
            let set = WaitSet::with_mode(wake.mode())?;
            let waiter = set.attach(&[&sub])?;
            let mut rx = BusSliceRx {
                port: &sub,
                waiter: &waiter,
            };
            children.spawn(&peer_args(Role::Pong, transport, wake, 0, 1, &[], &run))?;
            run.wait_ready(1, &mut children)?;
            ping_loop(&mut tx, &mut rx, words, warmup, samples, &mut lat)?
        }
        Transport::Iceoryx2 => {
            let bus = Bus::join(&run.config, "bench-ping")?;
            let mut tx = RawSliceTx {
                port: RawSliceSender::<PingTopic>::new(&bus)?,
                sender: 0,
            };
            let sub = RawSliceReceiver::<PongTopic>::new(&bus)?;
            children.spawn(&peer_args(Role::Pong, transport, wake, 0, 1, &[], &run))?;
            run.wait_ready(1, &mut children)?;
            if spin {
                let mut rx = RawSliceRx {
                    port: &sub,
                    waiter: None,
                };
                ping_loop(&mut tx, &mut rx, words, warmup, samples, &mut lat)?
            } else {
                with_waitset(&sub, |w| {
                    let mut rx = RawSliceRx {
                        port: &sub,
                        waiter: Some(w),
                    };
                    ping_loop(&mut tx, &mut rx, words, warmup, samples, &mut lat)
                })?
            }
        }
        Transport::Uds => {
            let path = run.dir.join("pingpong.sock");
            let listener =
                std::os::unix::net::UnixListener::bind(&path).map_err(io_err("bind uds"))?;
            listener.set_nonblocking(true).map_err(io_err("uds mode"))?;
            children.spawn(&peer_args(Role::Pong, transport, wake, 0, 1, &[], &run))?;
            let mut streams = accept_all(1, &mut children, || listener.accept().map(|(s, _)| s))?;
            let stream = streams.remove(0);
            stream.set_nonblocking(spin).map_err(io_err("uds mode"))?;
            stream
                .set_read_timeout(Some(ANSWER_PATIENCE))
                .map_err(io_err("uds timeout"))?;
            let mut tx = StreamLink {
                stream: stream.try_clone().map_err(io_err("uds clone"))?,
                sender: 0,
                buf: Vec::new(),
            };
            let mut rx = StreamReader::new(stream, spin);
            run.wait_ready(1, &mut children)?;
            ping_loop(&mut tx, &mut rx, words, warmup, samples, &mut lat)?
        }
        Transport::Tcp => {
            let listener =
                std::net::TcpListener::bind("127.0.0.1:0").map_err(io_err("bind tcp"))?;
            let port = listener.local_addr().map_err(io_err("tcp address"))?.port();
            listener.set_nonblocking(true).map_err(io_err("tcp mode"))?;
            children.spawn(&peer_args(
                Role::Pong,
                transport,
                wake,
                0,
                1,
                &["--port".into(), port.to_string()],
                &run,
            ))?;
            let mut streams = accept_all(1, &mut children, || listener.accept().map(|(s, _)| s))?;
            let stream = streams.remove(0);
            stream.set_nodelay(true).map_err(io_err("tcp nodelay"))?;
            stream.set_nonblocking(spin).map_err(io_err("tcp mode"))?;
            stream
                .set_read_timeout(Some(ANSWER_PATIENCE))
                .map_err(io_err("tcp timeout"))?;
            let mut tx = StreamLink {
                stream: stream.try_clone().map_err(io_err("tcp clone"))?,
                sender: 0,
                buf: Vec::new(),
            };
            let mut rx = StreamReader::new(stream, spin);
            run.wait_ready(1, &mut children)?;
            ping_loop(&mut tx, &mut rx, words, warmup, samples, &mut lat)?
        }
    };
    let peer_lost = children.finish(&run)?;
    let left = finish_row(run)?;
    Ok((lat, lost + peer_lost, left))
}

fn pingpong_only() -> BenchError {
    BenchError::Protocol("the memory floor and Zenoh are ping-pong rows only".into())
}

/// A free loopback TCP port (bound and released) for a row whose listener is not a socket of
/// ours (Zenoh's).
fn free_port() -> Result<u16, BenchError> {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").map_err(io_err("bind tcp"))?;
    Ok(listener.local_addr().map_err(io_err("tcp address"))?.port())
}

/// The ping-pong of [`Transport::Memory`]: the same payload work as every other row, between
/// two spinning threads, with nothing in between.
fn memory_loop(
    words: usize,
    warmup: u64,
    samples: u64,
    lat: &mut Latencies,
) -> Result<u64, BenchError> {
    use bus::bench::probe::{probe_intact, probe_word};
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
    // The flags hand each leg over, so its lock is never contended (a few ns); it keeps the
    // payload in plain memory that the compiler may vectorise, as it may the bus's slices.
    let leg = || Mutex::new(vec![0u64; words]);
    let (ping, pong) = (leg(), leg());
    let fill = |leg: &Mutex<Vec<u64>>, round: u64, salt: u64| {
        let mut buf = leg.lock().unwrap_or_else(|p| p.into_inner());
        for (i, w) in buf.iter_mut().enumerate() {
            *w = probe_word(round, i) ^ salt;
        }
    };
    let intact = |leg: &Mutex<Vec<u64>>, round: u64| {
        let buf = leg.lock().unwrap_or_else(|p| p.into_inner());
        probe_intact(round, buf.iter().copied())
    };
    // A flag holds the round it carries plus one; 0 = nothing yet.
    let (ping_flag, pong_flag) = (AtomicU64::new(0), AtomicU64::new(0));
    let broken = AtomicBool::new(false);
    let rounds = warmup + samples;
    let spin_until = |flag: &AtomicU64, value: u64| -> bool {
        let deadline = Instant::now() + ANSWER_PATIENCE;
        loop {
            for _ in 0..64 {
                if flag.load(Ordering::Acquire) == value {
                    return true;
                }
                std::hint::spin_loop();
            }
            if broken.load(Ordering::Relaxed) || Instant::now() >= deadline {
                return false;
            }
        }
    };
    let mut lost = 0;
    std::thread::scope(|scope| {
        scope.spawn(|| {
            for round in 0..rounds {
                if !spin_until(&ping_flag, round + 1) {
                    broken.store(true, Ordering::Relaxed);
                    return;
                }
                // A damaged ping is answered with a damaged pong, so that it counts as lost.
                let salt = u64::from(!intact(&ping, round));
                fill(&pong, round, salt);
                pong_flag.store(round + 1, Ordering::Release);
            }
        });
        for round in 0..rounds {
            let t0 = Instant::now();
            fill(&ping, round, 0);
            ping_flag.store(round + 1, Ordering::Release);
            let answered = spin_until(&pong_flag, round + 1) && intact(&pong, round);
            let rtt = t0.elapsed();
            if !answered {
                broken.store(true, Ordering::Relaxed);
                lost += rounds - round;
                break;
            }
            if round >= warmup {
                lat.record(rtt.as_nanos() as u64);
            }
        }
    });
    Ok(lost.min(samples))
}

fn ping_loop(
    tx: &mut dyn Tx,
    rx: &mut dyn Rx,
    words: usize,
    warmup: u64,
    samples: u64,
    lat: &mut Latencies,
) -> Result<u64, BenchError> {
    let mut got = Vec::new();
    let mut lost = 0;
    for round in 0..warmup + samples {
        let t0 = Instant::now();
        tx.send(round, words)?;
        let deadline = t0 + ANSWER_PATIENCE;
        let mut answer: Option<Got> = None;
        while answer.is_none() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            got.clear();
            rx.recv(left, &mut got)?;
            answer = got.iter().find(|g| g.round == round).copied();
        }
        let rtt = t0.elapsed();
        if round >= warmup {
            match answer {
                Some(g) if g.intact && g.words == words => lat.record(rtt.as_nanos() as u64),
                _ => lost += 1,
            }
        }
    }
    tx.send(STOP, 0)?;
    Ok(lost)
}

// ---- fan-out -------------------------------------------------------------------------------

fn fanout(
    launcher: &Launcher,
    transport: Transport,
    wake: WakeKind,
    n: u32,
    rounds: u64,
) -> Result<(Row, usize), BenchError> {
    if n as usize > board::MAX_PEERS {
        return Err(BenchError::Protocol(format!(
            "at most {} peers",
            board::MAX_PEERS
        )));
    }
    let run = RowRun::new(n)?;
    let mut children = Peers::new(launcher);
    let mut lat = Latencies::new();
    let spawn_all = |children: &mut Peers, extra: &[String]| -> Result<(), BenchError> {
        for i in 0..n {
            children.spawn(&peer_args(
                Role::FanoutSub,
                transport,
                wake,
                i,
                n,
                extra,
                &run,
            ))?;
        }
        Ok(())
    };
    let lost = match transport {
        Transport::Memory | Transport::Zenoh => return Err(pingpong_only()),
        Transport::Bus => {
            let bus = Bus::join(&run.config, "bench-fanout")?;
            let mut tx = BusSliceTx {
                port: bus.slice_publisher::<FanoutTopic>(0)?,
                sender: 0,
            };
            spawn_all(&mut children, &[])?;
            run.wait_ready(n, &mut children)?;
            fanout_loop(&mut tx, &run, n, rounds, &mut lat)?
        }
        Transport::Iceoryx2 => {
            let bus = Bus::join(&run.config, "bench-fanout")?;
            let mut tx = RawSliceTx {
                port: RawSliceSender::<FanoutTopic>::new(&bus)?,
                sender: 0,
            };
            spawn_all(&mut children, &[])?;
            run.wait_ready(n, &mut children)?;
            fanout_loop(&mut tx, &run, n, rounds, &mut lat)?
        }
        Transport::Uds => {
            spawn_all(&mut children, &[])?;
            run.wait_ready(n, &mut children)?;
            let mut sockets = Vec::new();
            for i in 0..n {
                let s =
                    std::os::unix::net::UnixDatagram::unbound().map_err(io_err("uds socket"))?;
                s.connect(run.dir.join(format!("fanout-{i}.sock")))
                    .map_err(io_err("uds connect"))?;
                sockets.push(s);
            }
            let mut tx = DatagramTx {
                sockets,
                sender: 0,
                buf: Vec::new(),
            };
            fanout_loop(&mut tx, &run, n, rounds, &mut lat)?
        }
        Transport::Tcp => {
            let listener =
                std::net::TcpListener::bind("127.0.0.1:0").map_err(io_err("bind tcp"))?;
            let port = listener.local_addr().map_err(io_err("tcp address"))?.port();
            listener.set_nonblocking(true).map_err(io_err("tcp mode"))?;
            spawn_all(&mut children, &["--port".into(), port.to_string()])?;
            let streams = accept_all(n, &mut children, || listener.accept().map(|(s, _)| s))?;
            for s in &streams {
                s.set_nodelay(true).map_err(io_err("tcp nodelay"))?;
                s.set_nonblocking(false).map_err(io_err("tcp mode"))?;
            }
            run.wait_ready(n, &mut children)?;
            let mut tx = MultiStreamTx {
                streams,
                sender: 0,
                buf: Vec::new(),
            };
            fanout_loop(&mut tx, &run, n, rounds, &mut lat)?
        }
    };
    let peer_lost = children.finish(&run)?;
    let left = finish_row(run)?;
    Ok((
        lat.row(TestKind::Fanout, transport, wake, 8, n, lost + peer_lost),
        left,
    ))
}

fn fanout_loop(
    tx: &mut dyn Tx,
    run: &RowRun,
    n: u32,
    rounds: u64,
    lat: &mut Latencies,
) -> Result<u64, BenchError> {
    // Seeded gaps between rounds, so that rounds do not phase-lock with anything periodic.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(u64::from(n));
    let warmup = (rounds / 10).clamp(3, 50);
    let head = run.board.head();
    let mut lost = 0;
    for round in 0..warmup + rounds {
        let base = head.acks.load(std::sync::atomic::Ordering::SeqCst);
        let t0 = monotonic_ns();
        tx.send(round, 1)?;
        Board::wait_at_least(&head.acks, base.wrapping_add(n), ANSWER_PATIENCE);
        if round >= warmup {
            let mut last = None;
            let mut had = 0;
            for i in 0..n as usize {
                let slot = run.board.slot(i);
                if slot.sent.load(std::sync::atomic::Ordering::SeqCst) == round {
                    had += 1;
                    let at = slot.recv_ns.load(std::sync::atomic::Ordering::SeqCst);
                    last = Some(last.map_or(at, |l: u64| l.max(at)));
                }
            }
            lost += u64::from(n - had);
            if let (Some(at), true) = (last, had == n) {
                lat.record(at.saturating_sub(t0));
            }
        }
        // Pacing between rounds (not synchronisation: the acks above are).
        std::thread::sleep(Duration::from_micros(rng.random_range(300..800)));
    }
    tx.send(STOP, 0)?;
    Ok(lost)
}

// ---- fan-in --------------------------------------------------------------------------------

fn fanin_period_us(n: u32) -> u64 {
    (u64::from(n) * 50).max(500)
}

fn fanin(
    launcher: &Launcher,
    transport: Transport,
    wake: WakeKind,
    n: u32,
    messages: u64,
) -> Result<(Row, usize), BenchError> {
    if n as usize > board::MAX_PEERS {
        return Err(BenchError::Protocol(format!(
            "at most {} peers",
            board::MAX_PEERS
        )));
    }
    if messages as usize > bus::bench::probe::FANIN_MAX_MESSAGES {
        return Err(BenchError::Protocol(format!(
            "at most {} fan-in messages per peer",
            bus::bench::probe::FANIN_MAX_MESSAGES
        )));
    }
    let run = RowRun::new(n)?;
    let mut children = Peers::new(launcher);
    let mut lat = Latencies::new();
    let period = fanin_period_us(n);
    let base_extra = vec![
        "--messages".to_string(),
        messages.to_string(),
        "--period-us".into(),
        period.to_string(),
    ];
    let spawn_all = |children: &mut Peers, extra: &[String]| -> Result<(), BenchError> {
        let mut all = base_extra.clone();
        all.extend(extra.iter().cloned());
        for i in 0..n {
            children.spawn(&peer_args(
                Role::FaninPub,
                transport,
                wake,
                i,
                n,
                &all,
                &run,
            ))?;
        }
        Ok(())
    };
    let expected = u64::from(n) * messages;
    let received = match transport {
        Transport::Memory | Transport::Zenoh => return Err(pingpong_only()),
        Transport::Bus => {
            let bus = Bus::join(&run.config, "bench-fanin")?;
            let sub = bus.subscriber::<FaninTopic>()?;
            let set = WaitSet::with_mode(wake.mode())?;
            let waiter = set.attach(&[&sub])?;
            let mut rx = BusRx {
                port: &sub,
                waiter: &waiter,
            };
            spawn_all(&mut children, &[])?;
            run.wait_ready(n, &mut children)?;
            fanin_loop(&mut rx, &run, expected, period, messages, &mut lat)?
        }
        Transport::Iceoryx2 => {
            let bus = Bus::join(&run.config, "bench-fanin")?;
            let sub = RawReceiver::<FaninTopic>::new(&bus)?;
            spawn_all(&mut children, &[])?;
            run.wait_ready(n, &mut children)?;
            with_waitset(&sub, |w| {
                let mut rx = RawRx {
                    port: &sub,
                    waiter: w,
                };
                fanin_loop(&mut rx, &run, expected, period, messages, &mut lat)
            })?
        }
        Transport::Uds => {
            let socket = std::os::unix::net::UnixDatagram::bind(run.dir.join("fanin.sock"))
                .map_err(io_err("bind uds"))?;
            let mut rx = DatagramRx::new(socket)?;
            spawn_all(&mut children, &[])?;
            run.wait_ready(n, &mut children)?;
            fanin_loop(&mut rx, &run, expected, period, messages, &mut lat)?
        }
        Transport::Tcp => {
            let listener =
                std::net::TcpListener::bind("127.0.0.1:0").map_err(io_err("bind tcp"))?;
            let port = listener.local_addr().map_err(io_err("tcp address"))?.port();
            listener.set_nonblocking(true).map_err(io_err("tcp mode"))?;
            spawn_all(&mut children, &["--port".into(), port.to_string()])?;
            let streams = accept_all(n, &mut children, || listener.accept().map(|(s, _)| s))?;
            for s in &streams {
                s.set_nonblocking(false).map_err(io_err("tcp mode"))?;
            }
            let mut rx = MultiStreamRx::new(streams)?;
            run.wait_ready(n, &mut children)?;
            fanin_loop(&mut rx, &run, expected, period, messages, &mut lat)?
        }
    };
    Board::set(&run.board.head().stop, 1);
    let peer_lost = children.finish(&run)?;
    let sent: u64 = (0..n as usize)
        .map(|i| {
            run.board
                .slot(i)
                .sent
                .load(std::sync::atomic::Ordering::SeqCst)
        })
        .sum();
    if sent != expected {
        return Err(BenchError::Protocol(format!(
            "peers sent {sent} of {expected} messages"
        )));
    }
    let left = finish_row(run)?;
    let lost = expected.saturating_sub(received) + peer_lost;
    Ok((lat.row(TestKind::Fanin, transport, wake, 0, n, lost), left))
}

fn fanin_loop(
    rx: &mut dyn Rx,
    run: &RowRun,
    expected: u64,
    period_us: u64,
    messages: u64,
    lat: &mut Latencies,
) -> Result<u64, BenchError> {
    let head = run.board.head();
    head.start_ns.store(
        monotonic_ns() + 5_000_000,
        std::sync::atomic::Ordering::SeqCst,
    );
    Board::set(&head.go, 1);
    let deadline = Instant::now()
        + Duration::from_millis(5)
        + Duration::from_micros(period_us * messages)
        + Duration::from_secs(3);
    let mut got = Vec::new();
    let mut received = 0;
    // Distinct (sender, message) pairs: a duplicate is not a delivery.
    let mut seen = std::collections::HashSet::new();
    while received < expected {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            break;
        }
        got.clear();
        rx.recv(left, &mut got)?;
        for g in &got {
            if g.intact && seen.insert((g.sender, g.round)) {
                received += 1;
                lat.record(g.at_ns.saturating_sub(g.sent_ns));
            }
        }
    }
    Ok(received)
}

fn finish_row(run: RowRun) -> Result<usize, BenchError> {
    let config = run.config.clone();
    drop(run);
    let left = bus::liveness::leftovers(&config)?;
    Ok(left.shm_files.len() + left.roots.len())
}

// ---- the peer processes --------------------------------------------------------------------

/// Runs one `bench-peer` process.
pub fn peer(args: &PeerArgs) -> Result<(), BenchError> {
    let board = Board::open(&args.bus)?;
    let dir = args.bus.root.join("bench");
    let index = args.index as usize;
    let spin = args.wake == WakeKind::Spin;
    let ready = || Board::bump(&board.head().ready);
    match (args.role, args.transport) {
        (Role::Pong, Transport::Zenoh) => {
            let session = zenoh_link::connect(&format!("tcp/127.0.0.1:{}", args.port))?;
            let mut rx = zenoh_link::ZenohRx::new(&session, zenoh_link::PING)?;
            let mut tx = zenoh_link::ZenohTx::new(&session, zenoh_link::PONG, 1)?;
            tx.await_subscriber(PEER_PATIENCE)?;
            ready();
            let result = pong_loop(&mut tx, &mut rx, &board);
            drop((tx, rx));
            let _ = session.close().wait();
            result
        }
        (_, Transport::Memory | Transport::Zenoh) => Err(pingpong_only()),
        (Role::Pong, Transport::Bus) => {
            let bus = Bus::join(&args.bus, "bench-pong")?;
            let sub = bus.slice_subscriber::<PingTopic>()?;
            let mut tx = BusSliceTx {
                port: bus.slice_publisher::<PongTopic>(1)?,
                sender: 1,
            };
            let set = WaitSet::with_mode(args.wake.mode())?;
            let waiter = set.attach(&[&sub])?;
            let mut rx = BusSliceRx {
                port: &sub,
                waiter: &waiter,
            };
            ready();
            pong_loop(&mut tx, &mut rx, &board)
        }
        (Role::Pong, Transport::Iceoryx2) => {
            let bus = Bus::join(&args.bus, "bench-pong")?;
            let sub = RawSliceReceiver::<PingTopic>::new(&bus)?;
            let mut tx = RawSliceTx {
                port: RawSliceSender::<PongTopic>::new(&bus)?,
                sender: 1,
            };
            ready();
            if spin {
                let mut rx = RawSliceRx {
                    port: &sub,
                    waiter: None,
                };
                pong_loop(&mut tx, &mut rx, &board)
            } else {
                with_waitset(&sub, |w| {
                    let mut rx = RawSliceRx {
                        port: &sub,
                        waiter: Some(w),
                    };
                    pong_loop(&mut tx, &mut rx, &board)
                })
            }
        }
        (Role::Pong, Transport::Uds) => {
            let stream = std::os::unix::net::UnixStream::connect(dir.join("pingpong.sock"))
                .map_err(io_err("uds connect"))?;
            stream.set_nonblocking(spin).map_err(io_err("uds mode"))?;
            stream
                .set_read_timeout(Some(PEER_PATIENCE))
                .map_err(io_err("uds timeout"))?;
            let mut tx = StreamLink {
                stream: stream.try_clone().map_err(io_err("uds clone"))?,
                sender: 1,
                buf: Vec::new(),
            };
            let mut rx = StreamReader::new(stream, spin);
            ready();
            pong_loop(&mut tx, &mut rx, &board)
        }
        (Role::Pong, Transport::Tcp) => {
            let stream = std::net::TcpStream::connect(("127.0.0.1", args.port))
                .map_err(io_err("tcp connect"))?;
            stream.set_nodelay(true).map_err(io_err("tcp nodelay"))?;
            stream.set_nonblocking(spin).map_err(io_err("tcp mode"))?;
            stream
                .set_read_timeout(Some(PEER_PATIENCE))
                .map_err(io_err("tcp timeout"))?;
            let mut tx = StreamLink {
                stream: stream.try_clone().map_err(io_err("tcp clone"))?,
                sender: 1,
                buf: Vec::new(),
            };
            let mut rx = StreamReader::new(stream, spin);
            ready();
            pong_loop(&mut tx, &mut rx, &board)
        }
        (Role::FanoutSub, Transport::Bus) => {
            let bus = Bus::join(&args.bus, &format!("bench-sub-{index}"))?;
            let sub = bus.slice_subscriber::<FanoutTopic>()?;
            let set = WaitSet::with_mode(args.wake.mode())?;
            let waiter = set.attach(&[&sub])?;
            let mut rx = BusSliceRx {
                port: &sub,
                waiter: &waiter,
            };
            ready();
            fanout_sub_loop(&mut rx, &board, index)
        }
        (Role::FanoutSub, Transport::Iceoryx2) => {
            let bus = Bus::join(&args.bus, &format!("bench-sub-{index}"))?;
            let sub = RawSliceReceiver::<FanoutTopic>::new(&bus)?;
            ready();
            with_waitset(&sub, |w| {
                let mut rx = RawSliceRx {
                    port: &sub,
                    waiter: Some(w),
                };
                fanout_sub_loop(&mut rx, &board, index)
            })
        }
        (Role::FanoutSub, Transport::Uds) => {
            let socket =
                std::os::unix::net::UnixDatagram::bind(dir.join(format!("fanout-{index}.sock")))
                    .map_err(io_err("uds bind"))?;
            let mut rx = DatagramRx::new(socket)?;
            ready();
            fanout_sub_loop(&mut rx, &board, index)
        }
        (Role::FanoutSub, Transport::Tcp) => {
            let stream = std::net::TcpStream::connect(("127.0.0.1", args.port))
                .map_err(io_err("tcp connect"))?;
            stream.set_nodelay(true).map_err(io_err("tcp nodelay"))?;
            stream
                .set_read_timeout(Some(PEER_PATIENCE))
                .map_err(io_err("tcp timeout"))?;
            let mut rx = StreamReader::new(stream, false);
            ready();
            fanout_sub_loop(&mut rx, &board, index)
        }
        (Role::FaninPub, Transport::Bus) => {
            let bus = Bus::join(&args.bus, &format!("bench-pub-{index}"))?;
            let mut tx = BusTx {
                port: bus.publisher::<FaninTopic>(args.index)?,
            };
            fanin_pub_loop(&mut tx, &board, args)
        }
        (Role::FaninPub, Transport::Iceoryx2) => {
            let bus = Bus::join(&args.bus, &format!("bench-pub-{index}"))?;
            let mut tx = RawTx {
                port: RawSender::<FaninTopic>::new(&bus)?,
                sender: args.index,
            };
            fanin_pub_loop(&mut tx, &board, args)
        }
        (Role::FaninPub, Transport::Uds) => {
            let s = std::os::unix::net::UnixDatagram::unbound().map_err(io_err("uds socket"))?;
            s.connect(dir.join("fanin.sock"))
                .map_err(io_err("uds connect"))?;
            let mut tx = DatagramTx {
                sockets: vec![s],
                sender: args.index,
                buf: Vec::new(),
            };
            fanin_pub_loop(&mut tx, &board, args)
        }
        (Role::FaninPub, Transport::Tcp) => {
            let stream = std::net::TcpStream::connect(("127.0.0.1", args.port))
                .map_err(io_err("tcp connect"))?;
            stream.set_nodelay(true).map_err(io_err("tcp nodelay"))?;
            let mut tx = StreamLink {
                stream,
                sender: args.index,
                buf: Vec::new(),
            };
            fanin_pub_loop(&mut tx, &board, args)
        }
    }
}

fn pong_loop(tx: &mut dyn Tx, rx: &mut dyn Rx, board: &Board) -> Result<(), BenchError> {
    let mut got = Vec::new();
    loop {
        got.clear();
        rx.recv(PEER_PATIENCE, &mut got)?;
        if got.is_empty() {
            return Err(BenchError::Protocol("no request for 30 s".into()));
        }
        for g in &got {
            if g.round == STOP {
                return Ok(());
            }
            if !g.intact {
                board
                    .slot(0)
                    .lost
                    .fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            }
            tx.send(g.round, g.words)?;
        }
    }
}

fn fanout_sub_loop(rx: &mut dyn Rx, board: &Board, index: usize) -> Result<(), BenchError> {
    let slot = board.slot(index);
    let mut got = Vec::new();
    loop {
        got.clear();
        rx.recv(PEER_PATIENCE, &mut got)?;
        if got.is_empty() {
            return Err(BenchError::Protocol("no round for 30 s".into()));
        }
        for g in &got {
            if g.round == STOP {
                return Ok(());
            }
            if !g.intact {
                slot.lost.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                continue;
            }
            slot.recv_ns
                .store(g.at_ns, std::sync::atomic::Ordering::SeqCst);
            slot.sent
                .store(g.round, std::sync::atomic::Ordering::SeqCst);
            Board::bump(&board.head().acks);
        }
    }
}

fn fanin_pub_loop(tx: &mut dyn Tx, board: &Board, args: &PeerArgs) -> Result<(), BenchError> {
    let head = board.head();
    Board::bump(&head.ready);
    if Board::wait_at_least(&head.go, 1, STARTUP) < 1 {
        return Err(BenchError::Protocol(
            "no go within the start-up bound".into(),
        ));
    }
    let start = head.start_ns.load(std::sync::atomic::Ordering::SeqCst);
    let period = args.period_us * 1000;
    let offset = period * u64::from(args.index) / u64::from(args.peers.max(1));
    let slot = board.slot(args.index as usize);
    for m in 0..args.messages {
        let at = start + offset + m * period;
        let now = monotonic_ns();
        if at > now {
            // Pacing of the publishers, by the clock.
            std::thread::sleep(Duration::from_nanos(at - now));
        }
        tx.send(m, 0)?;
        slot.sent.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    }
    // Stay until the parent has everything: a publisher that leaves may take its samples.
    Board::wait_at_least(&head.stop, 1, PEER_PATIENCE);
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct PeerCli {
        #[command(flatten)]
        peer: PeerArgs,
    }

    /// Every test, transport and wake mode once, with two peers and a handful of samples:
    /// nothing may be lost, no peer may fail, no file may stay. No timing is asserted.
    #[test]
    fn every_row_runs_between_processes_and_leaves_nothing() {
        let args = BenchArgs {
            quick: false,
            json: None,
            only: vec![],
            peers: vec![2],
            transports: vec![],
            wakes: vec![],
            payloads: vec![],
            samples: None,
            smoke: true,
        };
        let rows = run_with(&args, &Launcher::test_harness().unwrap()).unwrap();
        // Four payloads × 11 ping-pong transports and modes (Zenoh's row among them), two
        // peer tests × 5.
        assert_eq!(rows.len(), 4 * 11 + 2 * 5);
        for r in &rows {
            assert_eq!(r.lost, 0, "{r:?}");
            assert!(r.samples > 0, "{r:?}");
            assert!(r.p50_us > 0.0 && r.p50_us <= r.max_us, "{r:?}");
        }
    }

    /// The peer process of the test above (this test binary, started by it).
    #[test]
    #[ignore = "a bench peer; started by every_row_runs_between_processes_and_leaves_nothing"]
    fn bench_peer_process() {
        let raw = std::env::var(peers::PEER_ARGS_ENV).unwrap();
        let argv = std::iter::once("peer".to_string()).chain(raw.split('\u{1f}').map(String::from));
        let cli = PeerCli::try_parse_from(argv).unwrap();
        peer(&cli.peer).unwrap();
    }
}

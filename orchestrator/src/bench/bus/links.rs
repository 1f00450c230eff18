//! The transports under test, each behind the same two traits: [`Tx`] writes a payload whole
//! and sends it, [`Rx`] waits (as the wake mode says) and reads every payload whole.

use std::io::{ErrorKind, Read, Write};
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

use bus::bench::baseline::{RawReceiver, RawSender, RawSliceReceiver, RawSliceSender, RawWaiter};
use bus::bench::probe::{ProbeHeader, ProbeWord, probe_intact, probe_word};
use bus::clock::monotonic_ns;
use bus::{
    MessageTopic, Publisher, SlicePublisher, SliceSubscriber, SliceTopic, Subscriber, Waiter, Wake,
};

use super::BenchError;

/// One received sample, after its payload was read.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Got {
    pub sender: u32,
    pub round: u64,
    pub words: usize,
    pub sent_ns: u64,
    /// When the payload had been read whole.
    pub at_ns: u64,
    pub intact: bool,
}

/// Sends probes.
pub(crate) trait Tx {
    /// Writes the payload of `round` (`words` words) whole and sends it.
    fn send(&mut self, round: u64, words: usize) -> Result<(), BenchError>;
}

/// Receives probes.
pub(crate) trait Rx {
    /// Waits up to `timeout` for samples and appends every one that arrived.
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Got>) -> Result<(), BenchError>;
}

fn terminated() -> BenchError {
    BenchError::Protocol("terminated by a signal".into())
}

// ---- the bus's own ports -------------------------------------------------------------------

/// A slice publisher of the bus.
pub(crate) struct BusSliceTx<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> {
    pub port: SlicePublisher<T>,
    pub sender: u32,
}

impl<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> Tx for BusSliceTx<T> {
    fn send(&mut self, round: u64, words: usize) -> Result<(), BenchError> {
        let sender = self.sender;
        self.port.send_with(
            words,
            |h| {
                h.meta.sender = sender;
                h.round = round;
                h.words = words as u64;
                h.sent_ns = monotonic_ns();
            },
            |i| ProbeWord {
                value: probe_word(round, i),
            },
        )?;
        Ok(())
    }
}

/// A slice subscriber of the bus with its waiter.
pub(crate) struct BusSliceRx<'a, T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> {
    pub port: &'a SliceSubscriber<T>,
    pub waiter: &'a Waiter<'a, 'a>,
}

impl<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> Rx for BusSliceRx<'_, T> {
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Got>) -> Result<(), BenchError> {
        let deadline = Instant::now() + timeout;
        loop {
            let n = self.port.drain(|view| {
                let h = *view.header();
                let intact = view
                    .entries()
                    .is_ok_and(|e| probe_intact(h.round, e.iter().map(|w| w.value)));
                out.push(Got {
                    sender: h.meta.sender,
                    round: h.round,
                    words: view.len(),
                    sent_ns: h.sent_ns,
                    at_ns: monotonic_ns(),
                    intact,
                });
            })?;
            let left = deadline.saturating_duration_since(Instant::now());
            if n > 0 || left.is_zero() {
                return Ok(());
            }
            if self.waiter.wait(left)? == Wake::Terminate {
                return Err(terminated());
            }
        }
    }
}

/// A message publisher of the bus (fan-in).
pub(crate) struct BusTx<T: MessageTopic<Msg = ProbeHeader>> {
    pub port: Publisher<T>,
}

impl<T: MessageTopic<Msg = ProbeHeader>> Tx for BusTx<T> {
    fn send(&mut self, round: u64, _words: usize) -> Result<(), BenchError> {
        self.port.send(ProbeHeader {
            round,
            sent_ns: monotonic_ns(),
            ..Default::default()
        })?;
        Ok(())
    }
}

/// A message subscriber of the bus with its waiter (fan-in).
pub(crate) struct BusRx<'a, T: MessageTopic<Msg = ProbeHeader>> {
    pub port: &'a Subscriber<T>,
    pub waiter: &'a Waiter<'a, 'a>,
}

impl<T: MessageTopic<Msg = ProbeHeader>> Rx for BusRx<'_, T> {
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Got>) -> Result<(), BenchError> {
        let deadline = Instant::now() + timeout;
        loop {
            let n = self.port.drain(|m| {
                out.push(Got {
                    sender: m.meta.sender,
                    round: m.round,
                    words: 0,
                    sent_ns: m.sent_ns,
                    at_ns: monotonic_ns(),
                    intact: true,
                })
            })?;
            let left = deadline.saturating_duration_since(Instant::now());
            if n > 0 || left.is_zero() {
                return Ok(());
            }
            if self.waiter.wait(left)? == Wake::Terminate {
                return Err(terminated());
            }
        }
    }
}

// ---- raw iceoryx2 --------------------------------------------------------------------------

/// A raw iceoryx2 slice publisher.
pub(crate) struct RawSliceTx<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> {
    pub port: RawSliceSender<T>,
    pub sender: u32,
}

impl<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> Tx for RawSliceTx<T> {
    fn send(&mut self, round: u64, words: usize) -> Result<(), BenchError> {
        let sender = self.sender;
        self.port.send(
            words,
            |i| ProbeWord {
                value: probe_word(round, i),
            },
            |h| {
                *h = ProbeHeader {
                    round,
                    words: words as u64,
                    sent_ns: monotonic_ns(),
                    ..Default::default()
                };
                h.meta.sender = sender;
            },
        )?;
        Ok(())
    }
}

/// A raw iceoryx2 slice subscriber; `waiter` is `None` when spinning.
pub(crate) struct RawSliceRx<'a, 'w, 'l, T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> {
    pub port: &'a RawSliceReceiver<T>,
    pub waiter: Option<&'a RawWaiter<'w, 'l>>,
}

impl<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> Rx for RawSliceRx<'_, '_, '_, T> {
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Got>) -> Result<(), BenchError> {
        let deadline = Instant::now() + timeout;
        loop {
            let n = self.port.take(|h, words| {
                out.push(Got {
                    sender: h.meta.sender,
                    round: h.round,
                    words: words.len(),
                    sent_ns: h.sent_ns,
                    intact: probe_intact(h.round, words.iter().map(|w| w.value)),
                    at_ns: monotonic_ns(),
                });
            })?;
            let left = deadline.saturating_duration_since(Instant::now());
            if n > 0 || left.is_zero() {
                return Ok(());
            }
            match self.waiter {
                Some(w) => {
                    if w.wait(left)? == Wake::Terminate {
                        return Err(terminated());
                    }
                }
                None => std::hint::spin_loop(),
            }
        }
    }
}

/// A raw iceoryx2 message publisher (fan-in).
pub(crate) struct RawTx<T: MessageTopic<Msg = ProbeHeader>> {
    pub port: RawSender<T>,
    pub sender: u32,
}

impl<T: MessageTopic<Msg = ProbeHeader>> Tx for RawTx<T> {
    fn send(&mut self, round: u64, _words: usize) -> Result<(), BenchError> {
        let mut msg = ProbeHeader {
            round,
            sent_ns: monotonic_ns(),
            ..Default::default()
        };
        msg.meta.sender = self.sender;
        self.port.send(msg)?;
        Ok(())
    }
}

/// A raw iceoryx2 message subscriber (fan-in).
pub(crate) struct RawRx<'a, 'w, 'l, T: MessageTopic<Msg = ProbeHeader>> {
    pub port: &'a RawReceiver<T>,
    pub waiter: &'a RawWaiter<'w, 'l>,
}

impl<T: MessageTopic<Msg = ProbeHeader>> Rx for RawRx<'_, '_, '_, T> {
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Got>) -> Result<(), BenchError> {
        let deadline = Instant::now() + timeout;
        loop {
            let n = self.port.take(|m| {
                out.push(Got {
                    sender: m.meta.sender,
                    round: m.round,
                    words: 0,
                    sent_ns: m.sent_ns,
                    at_ns: monotonic_ns(),
                    intact: true,
                })
            })?;
            let left = deadline.saturating_duration_since(Instant::now());
            if n > 0 || left.is_zero() {
                return Ok(());
            }
            if self.waiter.wait(left)? == Wake::Terminate {
                return Err(terminated());
            }
        }
    }
}

// ---- sockets -------------------------------------------------------------------------------

/// Wire header of the socket transports: sender, round, sent_ns, words (little endian).
pub(crate) const WIRE_HEADER: usize = 32;

fn put_header(buf: &mut [u8], sender: u32, round: u64, words: usize) {
    buf[0..8].copy_from_slice(&(sender as u64).to_le_bytes());
    buf[8..16].copy_from_slice(&round.to_le_bytes());
    buf[16..24].copy_from_slice(&monotonic_ns().to_le_bytes());
    buf[24..32].copy_from_slice(&(words as u64).to_le_bytes());
}

fn get_u64(buf: &[u8], at: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&buf[at..at + 8]);
    u64::from_le_bytes(b)
}

/// Fills `buf` with the header and the payload of `round`.
pub(crate) fn encode(buf: &mut Vec<u8>, sender: u32, round: u64, words: usize) {
    buf.resize(WIRE_HEADER + words * 8, 0);
    for (i, chunk) in buf[WIRE_HEADER..].chunks_exact_mut(8).enumerate() {
        chunk.copy_from_slice(&probe_word(round, i).to_le_bytes());
    }
    // The header last: its time stamp is when the payload was complete.
    put_header(buf, sender, round, words);
}

fn decode_header(buf: &[u8]) -> (u32, u64, u64, usize) {
    (
        get_u64(buf, 0) as u32,
        get_u64(buf, 8),
        get_u64(buf, 16),
        get_u64(buf, 24) as usize,
    )
}

fn payload_intact(round: u64, payload: &[u8]) -> bool {
    probe_intact(
        round,
        payload.chunks_exact(8).map(|c| {
            let mut b = [0u8; 8];
            b.copy_from_slice(c);
            u64::from_le_bytes(b)
        }),
    )
}

/// Decodes one datagram.
pub(crate) fn decode(buf: &[u8]) -> Option<Got> {
    if buf.len() < WIRE_HEADER {
        return None;
    }
    let (sender, round, sent_ns, words) = decode_header(buf);
    let payload = &buf[WIRE_HEADER..];
    let intact = payload.len() == words * 8 && payload_intact(round, payload);
    Some(Got {
        sender,
        round,
        words,
        sent_ns,
        at_ns: monotonic_ns(),
        intact,
    })
}

fn io(what: &str) -> impl FnOnce(std::io::Error) -> BenchError + '_ {
    move |source| BenchError::Io {
        what: what.to_string(),
        source,
    }
}

/// The writing half of a byte stream (Unix or TCP); spins on a non-blocking socket that is
/// full.
pub(crate) struct StreamLink<S: Write + AsRawFd> {
    pub stream: S,
    pub sender: u32,
    pub buf: Vec<u8>,
}

impl<S: Write + AsRawFd> Tx for StreamLink<S> {
    fn send(&mut self, round: u64, words: usize) -> Result<(), BenchError> {
        encode(&mut self.buf, self.sender, round, words);
        let mut at = 0;
        while at < self.buf.len() {
            match self.stream.write(&self.buf[at..]) {
                Ok(0) => return Err(BenchError::Protocol("peer closed the stream".into())),
                Ok(n) => at += n,
                Err(e) if e.kind() == ErrorKind::WouldBlock => std::hint::spin_loop(),
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(io("stream write")(e)),
            }
        }
        Ok(())
    }
}

/// Bytes asked for per `recv` beyond what the current frame needs.
const READ_AHEAD: usize = 64 * 1024;

/// The reading half of a byte stream, blocking or spinning on a non-blocking socket. Reads
/// are buffered (one `recv` takes whatever is there, usually a whole small frame), as a real
/// socket user would do.
pub(crate) struct StreamReader<S: Read + AsRawFd> {
    pub stream: S,
    pub spin: bool,
    buf: Vec<u8>,
    start: usize,
    end: usize,
}

impl<S: Read + AsRawFd> StreamReader<S> {
    pub(crate) fn new(stream: S, spin: bool) -> Self {
        Self {
            stream,
            spin,
            buf: Vec::new(),
            start: 0,
            end: 0,
        }
    }

    /// Makes `len` bytes available at `buf[start..]`; false on timeout before any byte.
    fn fill(&mut self, len: usize, deadline: Instant) -> Result<bool, BenchError> {
        if self.start + len > self.buf.len() {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
            if len + READ_AHEAD > self.buf.len() {
                self.buf.resize(len + READ_AHEAD, 0);
            }
        }
        let began = self.end > self.start;
        while self.end - self.start < len {
            let want = (self.start + len + READ_AHEAD).min(self.buf.len());
            match self.stream.read(&mut self.buf[self.end..want]) {
                Ok(0) => return Err(BenchError::Protocol("peer closed the stream".into())),
                Ok(n) => self.end += n,
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    if !began && self.end == self.start && Instant::now() >= deadline {
                        return Ok(false);
                    }
                    if self.spin {
                        std::hint::spin_loop();
                    }
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(io("stream read")(e)),
            }
        }
        Ok(true)
    }

    /// True if bytes of a further frame are buffered.
    pub(crate) fn buffered(&self) -> bool {
        self.end > self.start
    }
}

impl<S: Read + AsRawFd> Rx for StreamReader<S> {
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Got>) -> Result<(), BenchError> {
        let deadline = Instant::now() + timeout;
        if !self.fill(WIRE_HEADER, deadline)? {
            return Ok(());
        }
        let (sender, round, sent_ns, words) = decode_header(&self.buf[self.start..]);
        if words > bus::bench::probe::MAX_PROBE_WORDS {
            return Err(BenchError::Protocol(format!("{words} words announced")));
        }
        // The rest of a frame that has begun is always read, whatever the deadline.
        self.fill(
            WIRE_HEADER + words * 8,
            Instant::now() + Duration::from_secs(3600),
        )?;
        let at = self.start + WIRE_HEADER;
        let intact = payload_intact(round, &self.buf[at..at + words * 8]);
        self.start = at + words * 8;
        out.push(Got {
            sender,
            round,
            words,
            sent_ns,
            at_ns: monotonic_ns(),
            intact,
        });
        Ok(())
    }
}

/// Datagrams to one or more connected Unix datagram sockets (one send per receiver).
pub(crate) struct DatagramTx {
    pub sockets: Vec<std::os::unix::net::UnixDatagram>,
    pub sender: u32,
    pub buf: Vec<u8>,
}

impl Tx for DatagramTx {
    fn send(&mut self, round: u64, words: usize) -> Result<(), BenchError> {
        encode(&mut self.buf, self.sender, round, words);
        for s in &self.sockets {
            s.send(&self.buf).map_err(io("datagram send"))?;
        }
        Ok(())
    }
}

/// Datagrams from one bound Unix datagram socket: one blocking `recv` per datagram, as a lean
/// socket user would do (the receive timeout is set once, in slices of [`DATAGRAM_SLICE`]).
pub(crate) struct DatagramRx {
    socket: std::os::unix::net::UnixDatagram,
    buf: Vec<u8>,
}

/// The receive timeout of a [`DatagramRx`]; longer waits are made of several.
const DATAGRAM_SLICE: Duration = Duration::from_millis(100);

impl DatagramRx {
    pub(crate) fn new(socket: std::os::unix::net::UnixDatagram) -> Result<Self, BenchError> {
        socket
            .set_read_timeout(Some(DATAGRAM_SLICE))
            .map_err(io("datagram timeout"))?;
        Ok(Self {
            socket,
            buf: vec![0; WIRE_HEADER + 64],
        })
    }
}

impl Rx for DatagramRx {
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Got>) -> Result<(), BenchError> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.socket.recv(&mut self.buf) {
                Ok(n) => {
                    if let Some(got) = decode(&self.buf[..n]) {
                        out.push(got);
                    }
                    return Ok(());
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                    ) =>
                {
                    if Instant::now() >= deadline {
                        return Ok(());
                    }
                }
                Err(e) => return Err(io("datagram recv")(e)),
            }
        }
    }
}

/// Writes one frame to each of many TCP streams (fan-out).
pub(crate) struct MultiStreamTx {
    pub streams: Vec<std::net::TcpStream>,
    pub sender: u32,
    pub buf: Vec<u8>,
}

impl Tx for MultiStreamTx {
    fn send(&mut self, round: u64, words: usize) -> Result<(), BenchError> {
        encode(&mut self.buf, self.sender, round, words);
        for s in &mut self.streams {
            s.write_all(&self.buf).map_err(io("tcp write"))?;
        }
        Ok(())
    }
}

/// Reads frames from many TCP streams through epoll (fan-in).
pub(crate) struct MultiStreamRx {
    pub streams: Vec<StreamReader<std::net::TcpStream>>,
    pub epoll: i32,
}

impl MultiStreamRx {
    pub(crate) fn new(streams: Vec<std::net::TcpStream>) -> Result<Self, BenchError> {
        // SAFETY: epoll_create1 takes flags and returns a descriptor or -1.
        let epoll = unsafe { libc::epoll_create1(libc::EPOLL_CLOEXEC) };
        if epoll < 0 {
            return Err(io("epoll_create1")(std::io::Error::last_os_error()));
        }
        let mut links = Vec::with_capacity(streams.len());
        for (k, s) in streams.into_iter().enumerate() {
            let mut ev = libc::epoll_event {
                events: libc::EPOLLIN as u32,
                u64: k as u64,
            };
            // SAFETY: adding a live descriptor to the epoll instance created above.
            if unsafe { libc::epoll_ctl(epoll, libc::EPOLL_CTL_ADD, s.as_raw_fd(), &mut ev) } != 0 {
                return Err(io("epoll_ctl")(std::io::Error::last_os_error()));
            }
            links.push(StreamReader::new(s, false));
        }
        Ok(Self {
            streams: links,
            epoll,
        })
    }
}

impl Drop for MultiStreamRx {
    fn drop(&mut self) {
        // SAFETY: closing the epoll descriptor this struct created.
        unsafe { libc::close(self.epoll) };
    }
}

impl Rx for MultiStreamRx {
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Got>) -> Result<(), BenchError> {
        let mut events = [libc::epoll_event { events: 0, u64: 0 }; 64];
        let ms = timeout.as_millis().clamp(0, i32::MAX as u128) as i32;
        // SAFETY: `events` is a writable array of the given length.
        let n = unsafe { libc::epoll_wait(self.epoll, events.as_mut_ptr(), 64, ms) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == ErrorKind::Interrupted {
                return Ok(());
            }
            return Err(io("epoll_wait")(e));
        }
        for ev in &events[..n as usize] {
            let k = ev.u64 as usize;
            if let Some(link) = self.streams.get_mut(k) {
                // Data is there: one frame is read whole (a frame split by the network
                // stack is completed by the blocking read).
                link.recv(Duration::from_secs(3600), out)?;
                while link.buffered() {
                    link.recv(Duration::from_secs(3600), out)?;
                }
            }
        }
        Ok(())
    }
}

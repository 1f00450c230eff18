//! The Zenoh rows: ping-pong between two processes over one Zenoh session on loopback TCP,
//! what a sample pays to cross to another host instead of staying in shared memory. The
//! payload is framed as on the sockets and copied into Zenoh's buffers; the receiving side
//! sleeps in Zenoh's own channel (Zenoh has no spinning mode).

use std::time::{Duration, Instant};

use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::sample::Sample;

use super::BenchError;
use super::links::{Got, Rx, Tx, decode, encode};

/// Keys of the two legs.
pub(crate) const PING: &str = "bench/ping";
pub(crate) const PONG: &str = "bench/pong";

fn zerr(what: &str) -> impl FnOnce(zenoh::Error) -> BenchError + '_ {
    move |e| BenchError::Protocol(format!("zenoh {what}: {e}"))
}

/// The bench parent's session, listening on `endpoint`.
pub(crate) fn listen(endpoint: &str) -> Result<zenoh::Session, BenchError> {
    bridge::session::open_plain(Some(endpoint), None)
        .map_err(|e| BenchError::Protocol(e.to_string()))
}

/// A peer's session, connected to the parent at `endpoint`.
pub(crate) fn connect(endpoint: &str) -> Result<zenoh::Session, BenchError> {
    bridge::session::open_plain(None, Some(endpoint))
        .map_err(|e| BenchError::Protocol(e.to_string()))
}

/// Publishes probes on one key.
pub(crate) struct ZenohTx {
    publisher: zenoh::pubsub::Publisher<'static>,
    sender: u32,
}

impl ZenohTx {
    pub(crate) fn new(
        session: &zenoh::Session,
        key: &'static str,
        sender: u32,
    ) -> Result<Self, BenchError> {
        let publisher = session
            .declare_publisher(key)
            .express(true)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .map_err(zerr("publisher"))?;
        Ok(Self { publisher, sender })
    }

    /// Waits (up to `limit`) until the other side's subscriber is known here, so the first
    /// probe is not routed to nobody.
    pub(crate) fn await_subscriber(&self, limit: Duration) -> Result<(), BenchError> {
        let deadline = Instant::now() + limit;
        while !self
            .publisher
            .matching_status()
            .wait()
            .map_err(zerr("matching status"))?
            .matching()
        {
            if Instant::now() >= deadline {
                return Err(BenchError::Protocol(format!(
                    "no subscriber for `{}` within {limit:?}",
                    self.publisher.key_expr()
                )));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(())
    }
}

impl Tx for ZenohTx {
    fn send(&mut self, round: u64, words: usize) -> Result<(), BenchError> {
        let mut buf = Vec::new();
        encode(&mut buf, self.sender, round, words);
        self.publisher.put(buf).wait().map_err(zerr("put"))
    }
}

/// Receives probes on one key.
pub(crate) struct ZenohRx {
    subscriber: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
}

impl ZenohRx {
    pub(crate) fn new(session: &zenoh::Session, key: &'static str) -> Result<Self, BenchError> {
        Ok(Self {
            subscriber: session
                .declare_subscriber(key)
                .wait()
                .map_err(zerr("subscriber"))?,
        })
    }
}

impl Rx for ZenohRx {
    fn recv(&mut self, timeout: Duration, out: &mut Vec<Got>) -> Result<(), BenchError> {
        let sample = self
            .subscriber
            .recv_timeout(timeout)
            .map_err(zerr("receive"))?;
        if let Some(sample) = sample {
            let bytes = sample.payload().to_bytes();
            if let Some(got) = decode(&bytes) {
                out.push(got);
            }
        }
        Ok(())
    }
}

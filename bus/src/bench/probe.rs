//! Latency probes: the messages and topics that `orchestrator bench-bus` sends through the
//! bus's own ports, and that [`super::baseline`] sends through raw iceoryx2, so both carry the
//! same bytes.

use iceoryx2::prelude::ZeroCopySend;

use crate::config::SPARE_PORTS;
use crate::messages::Meta;
use crate::topics::{Message, MessageTopic, SliceTopic, SwarmSize, TopicLimits};
use crate::validate::{Limits, Rejection, Validate};

/// The largest probe payload: 1 MiB.
pub const MAX_PROBE_BYTES: usize = 1 << 20;
/// The largest probe payload in words.
pub const MAX_PROBE_WORDS: usize = MAX_PROBE_BYTES / 8;

/// Header of every probe sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct ProbeHeader {
    /// Stamped by the bus's ports (the raw baseline fills in the same fields itself).
    pub meta: Meta,
    /// Exchange or round number; `u64::MAX` asks the receiver to stop.
    pub round: u64,
    /// `CLOCK_MONOTONIC` ns when the payload was complete.
    pub sent_ns: u64,
    /// Payload words that follow.
    pub words: u64,
}

/// One word of probe payload.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
pub struct ProbeWord {
    /// The value: see [`probe_word`].
    pub value: u64,
}

/// Word `i` of the payload of `round`: every word differs, so a receiver that checks them all
/// has read the whole payload, and a torn or stale payload is noticed.
pub fn probe_word(round: u64, i: usize) -> u64 {
    round.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (i as u64)
}

/// True if `words` is the whole payload of `round`.
pub fn probe_intact(round: u64, words: impl IntoIterator<Item = u64>) -> bool {
    let mut ok = true;
    for (i, w) in words.into_iter().enumerate() {
        ok &= w == probe_word(round, i);
    }
    ok
}

impl Validate for ProbeHeader {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        if self.words as usize > MAX_PROBE_WORDS {
            return Err(Rejection::OutOfRange {
                field: "probe.words",
            });
        }
        Ok(())
    }
}

impl Validate for ProbeWord {
    fn validate(&self, _limits: &Limits) -> Result<(), Rejection> {
        Ok(())
    }
}

impl Message for ProbeHeader {
    fn meta(&self) -> &Meta {
        &self.meta
    }
    fn meta_mut(&mut self) -> &mut Meta {
        &mut self.meta
    }
}

fn check_words(header: &ProbeHeader, len: usize) -> Result<(), Rejection> {
    if header.words as usize == len {
        Ok(())
    } else {
        Err(Rejection::OutOfRange {
            field: "probe.words",
        })
    }
}

/// One direction of a two-process exchange: one publisher, one subscriber, up to 1 MiB.
const PAIR: TopicLimits = TopicLimits {
    publishers: 2,
    subscribers: 2,
    buffer: 2,
    history: 0,
};

/// Ping-pong, requests (bench parent to child).
#[derive(Debug)]
pub struct PingTopic;
impl SliceTopic for PingTopic {
    const NAME: &'static str = "probe_ping";
    type Header = ProbeHeader;
    type Entry = ProbeWord;
    fn limits(_size: SwarmSize) -> TopicLimits {
        PAIR
    }
    fn max_entries(_robots: usize) -> usize {
        MAX_PROBE_WORDS
    }
    fn check_len(header: &ProbeHeader, len: usize, _limits: &Limits) -> Result<(), Rejection> {
        check_words(header, len)
    }
}

/// Ping-pong, answers (child to bench parent).
#[derive(Debug)]
pub struct PongTopic;
impl SliceTopic for PongTopic {
    const NAME: &'static str = "probe_pong";
    type Header = ProbeHeader;
    type Entry = ProbeWord;
    fn limits(_size: SwarmSize) -> TopicLimits {
        PAIR
    }
    fn max_entries(_robots: usize) -> usize {
        MAX_PROBE_WORDS
    }
    fn check_len(header: &ProbeHeader, len: usize, _limits: &Limits) -> Result<(), Rejection> {
        check_words(header, len)
    }
}

/// One publisher to a subscriber per peer, one word per sample (the lockstep frame's shape).
#[derive(Debug)]
pub struct FanoutTopic;
impl SliceTopic for FanoutTopic {
    const NAME: &'static str = "probe_fanout";
    type Header = ProbeHeader;
    type Entry = ProbeWord;
    fn limits(size: SwarmSize) -> TopicLimits {
        TopicLimits {
            publishers: 2,
            subscribers: size.robots + SPARE_PORTS,
            buffer: 1,
            history: 0,
        }
    }
    fn max_entries(_robots: usize) -> usize {
        1
    }
    fn check_len(header: &ProbeHeader, len: usize, _limits: &Limits) -> Result<(), Rejection> {
        check_words(header, len)
    }
}

/// A publisher per peer to one subscriber (the robot reports' shape). The queue holds every
/// message one peer sends in a bench row, like the kernel's socket buffers do for the socket
/// baselines (which block their senders instead): a subscriber that the scheduler starves for
/// a while then shows up as latency, not as loss.
#[derive(Debug)]
pub struct FaninTopic;

/// Messages one fan-in peer sends at most in one bench row.
pub const FANIN_MAX_MESSAGES: usize = 256;

impl MessageTopic for FaninTopic {
    const NAME: &'static str = "probe_fanin";
    type Msg = ProbeHeader;
    fn limits(size: SwarmSize) -> TopicLimits {
        TopicLimits {
            publishers: size.robots + SPARE_PORTS,
            subscribers: 2,
            buffer: FANIN_MAX_MESSAGES,
            history: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_payload_is_intact_only_when_every_word_is() {
        let good: Vec<u64> = (0..100).map(|i| probe_word(7, i)).collect();
        assert!(probe_intact(7, good.iter().copied()));
        assert!(!probe_intact(8, good.iter().copied()));
        let mut torn = good.clone();
        torn[99] ^= 1;
        assert!(!probe_intact(7, torn));
    }
}

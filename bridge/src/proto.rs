//! What the orchestrator and its hosts say to each other, and under which Zenoh keys.
//!
//! Bus samples cross as their own bytes (see [`crate::codec`]); the few control messages
//! (joining, clock readings, host events) are postcard-encoded.
//!
//! | key | from → to | what |
//! |---|---|---|
//! | `swarm/host/<name>` | host (liveliness token) | the agent is up and can serve a run |
//! | `swarm/host/<name>/clock` | orchestrator ⇄ host (query) | the host's clock, for the offset |
//! | `swarm/host/<name>/join` | orchestrator ⇄ host (query) | [`JoinRequest`] → [`JoinReply`] |
//! | `swarm/run/<run>/orchestrator` | orchestrator (liveliness token) | the run is on |
//! | `swarm/run/<run>/<name>/down/{map,assignment,frame}` | orchestrator → host | bus samples |
//! | `swarm/run/<run>/<name>/up/report` | host → orchestrator | a batch of robot reports |
//! | `swarm/run/<run>/<name>/up/event` | host → orchestrator | [`HostEvent`] |
//!
//! Everything one host receives for a run comes under one key prefix and is taken by one
//! subscriber, so it arrives in the order it was sent: an assignment the lockstep waited for
//! before frame `t + 1` reaches the host's robots before that frame, as on the local bus.

use serde::{Deserialize, Serialize};

use crate::session::HostName;

/// Liveliness token of a host agent that is up.
pub fn host_token(name: &HostName) -> String {
    format!("swarm/host/{name}")
}

/// Every host agent's liveliness token.
pub const HOST_TOKENS: &str = "swarm/host/*";

/// The host's name from its liveliness token's key.
pub fn host_of_token(key: &str) -> Option<&str> {
    key.strip_prefix("swarm/host/").filter(|n| !n.contains('/'))
}

/// Where a host answers clock readings.
pub fn clock_key(name: &HostName) -> String {
    format!("swarm/host/{name}/clock")
}

/// Where a host takes join requests.
pub fn join_key(name: &HostName) -> String {
    format!("swarm/host/{name}/join")
}

/// The orchestrator's liveliness token for run `run`.
pub fn run_token(run: u64) -> String {
    format!("swarm/run/{run:016x}/orchestrator")
}

/// Samples from the orchestrator to a host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Down {
    /// The world map.
    Map,
    /// A planner assignment.
    Assignment,
    /// A lockstep frame, with the host's robots' entries only.
    Frame,
}

impl Down {
    /// The key's last part.
    pub fn name(self) -> &'static str {
        match self {
            Down::Map => "map",
            Down::Assignment => "assignment",
            Down::Frame => "frame",
        }
    }

    /// The kind named by a key's last part.
    pub fn from_name(name: &str) -> Option<Self> {
        [Down::Map, Down::Assignment, Down::Frame]
            .into_iter()
            .find(|d| d.name() == name)
    }
}

/// Samples from a host to the orchestrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Up {
    /// Robot reports, back to back.
    Report,
    /// A [`HostEvent`].
    Event,
}

impl Up {
    /// The key's last part.
    pub fn name(self) -> &'static str {
        match self {
            Up::Report => "report",
            Up::Event => "event",
        }
    }

    /// The kind named by a key's last part.
    pub fn from_name(name: &str) -> Option<Self> {
        [Up::Report, Up::Event]
            .into_iter()
            .find(|d| d.name() == name)
    }
}

/// Key of `what` from the orchestrator to host `name` in run `run`.
pub fn down_key(run: u64, name: &HostName, what: Down) -> String {
    format!("swarm/run/{run:016x}/{name}/down/{}", what.name())
}

/// Every key from the orchestrator to host `name` in run `run`.
pub fn down_keys(run: u64, name: &HostName) -> String {
    format!("swarm/run/{run:016x}/{name}/down/*")
}

/// Key of `what` from host `name` to the orchestrator in run `run`.
pub fn up_key(run: u64, name: &HostName, what: Up) -> String {
    format!("swarm/run/{run:016x}/{name}/up/{}", what.name())
}

/// Every key from every host to the orchestrator in run `run`.
pub fn up_keys(run: u64) -> String {
    format!("swarm/run/{run:016x}/*/up/*")
}

/// The host name and kind of an up key of run `run`.
pub fn parse_up_key(run: u64, key: &str) -> Option<(&str, Up)> {
    let prefix = format!("swarm/run/{run:016x}/");
    let rest = key.strip_prefix(&prefix)?;
    let (name, tail) = rest.split_once('/')?;
    Some((name, Up::from_name(tail.strip_prefix("up/")?)?))
}

/// One robot a host is to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Seat {
    /// The robot's id in the swarm.
    pub id: u32,
    /// Its type (index into the map's robot kinds).
    pub kind: u32,
}

/// The orchestrator's request to a host: run these robots in this run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JoinRequest {
    /// The run's id (the keys of its samples).
    pub run: u64,
    /// The host asked.
    pub host: String,
    /// Robots in the whole swarm (the size of a frame, the bus's sizing).
    pub robots_total: u32,
    /// The robots this host runs.
    pub seats: Vec<Seat>,
    /// The robots' policy (`planner` or `nearest`).
    pub policy: String,
    /// Host clock minus orchestrator clock, nanoseconds (see [`crate::clock`]).
    pub clock_offset_ns: i64,
}

/// A host's answer to a [`JoinRequest`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum JoinReply {
    /// The host's bus is up and its robots are starting.
    Accepted {
        /// Process id of the host agent.
        pid: u32,
    },
    /// The host cannot take the run.
    Refused {
        /// Why.
        reason: String,
    },
}

/// A host's clock reading, `CLOCK_MONOTONIC` nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClockReading {
    /// The reading.
    pub host_ns: u64,
}

/// What a host tells the orchestrator besides its robots' reports.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum HostEvent {
    /// One of its robots' processes ended before the run did.
    RobotEnded {
        /// The robot.
        id: u32,
        /// How it ended (`exit 0`, `signal 9`).
        exit: String,
    },
    /// The host's link figures since its previous report.
    Stats(HostStats),
    /// The host has finished the run: its robots are gone, its bus removed.
    Done {
        /// Shared-memory files and processes of the run left on the host (0 when clean).
        leftovers: u32,
    },
}

/// What a host's side of the link counted, since its previous [`HostEvent::Stats`].
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct HostStats {
    /// Samples from the orchestrator accepted and published on the host's bus.
    pub down_accepted: u64,
    /// Samples from the orchestrator rejected (malformed, or for robots not on this host).
    pub down_rejected: u64,
    /// Reports of the host's robots sent to the orchestrator.
    pub up_sent: u64,
    /// Reports of the host's bus refused (a robot claiming an id not given to this host).
    pub up_rejected: u64,
    /// One-way latency of each frame, orchestrator publish → host publish, microseconds.
    pub frame_latency_us: Vec<u32>,
}

/// Encodes a control message.
pub fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    // Serialising these plain structs into a Vec cannot fail.
    postcard::to_allocvec(value).unwrap_or_default()
}

/// Decodes a control message.
pub fn decode<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Option<T> {
    postcard::from_bytes(bytes).ok()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn keys_parse_back() {
        let name = HostName::new("b-2").unwrap();
        let key = up_key(0xabc, &name, Up::Event);
        assert_eq!(parse_up_key(0xabc, &key), Some(("b-2", Up::Event)));
        assert_eq!(parse_up_key(0xabd, &key), None);
        assert_eq!(host_of_token(&host_token(&name)), Some("b-2"));
        assert_eq!(Down::from_name("frame"), Some(Down::Frame));
        assert_eq!(Down::from_name("nope"), None);
    }

    #[test]
    fn control_messages_round_trip() {
        let event = HostEvent::Stats(HostStats {
            up_sent: 3,
            frame_latency_us: vec![5, 7],
            ..Default::default()
        });
        assert_eq!(decode::<HostEvent>(&encode(&event)), Some(event));
        assert_eq!(decode::<HostEvent>(&[0xff, 0xff]), None);
    }
}

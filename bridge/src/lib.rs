//! Robots on other hosts, in the same lockstep: the bridge between a host's iceoryx2 bus and
//! the run's Zenoh session.
//!
//! Shared memory stays the data path inside each host; between hosts the bus's samples cross
//! as their own bytes over one Zenoh session (TCP, user/password authentication). The
//! orchestrator's end ([`hub::Hub`]) makes remote robots look like local processes to the
//! lockstep: their reports appear on its bus from one publisher per robot. A host's end
//! ([`host::HostRun`]) stands in for the orchestrator and the planner on the host's bus.
//!
//! This is its own crate, not part of `bus`, so that Zenoh (and the tokio runtime it runs on)
//! is linked only where a link is made: every robot, the Analyzer and the planner keep the bus
//! alone. Zenoh's blocking API is used throughout; its async runtime stays inside Zenoh.

pub mod clock;
pub mod codec;
pub mod host;
pub mod hub;
pub mod proto;
pub mod refusals;
pub mod session;

pub use host::{HostLink, HostRun, Join, Pumped};
pub use hub::{HostPlan, HostSummary, Hub, LinkEvent};
pub use proto::Seat;
pub use session::{HostName, Secret, check_endpoint};

use std::time::Duration;

/// Everything that can go wrong on the link.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// A host name is unusable.
    #[error("{0}")]
    Name(String),
    /// The secret file is unusable.
    #[error("secret file {path}: {reason}")]
    Secret {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        reason: String,
    },
    /// A Zenoh setting was refused.
    #[error("{0}")]
    Config(String),
    /// An endpoint is not one this build can use.
    #[error("endpoint `{endpoint}`: {reason}")]
    Endpoint {
        /// The endpoint.
        endpoint: String,
        /// Why.
        reason: String,
    },
    /// The orchestrator's endpoint cannot be opened.
    #[error("cannot listen on `{endpoint}`: {reason}")]
    Listen {
        /// The endpoint.
        endpoint: String,
        /// Zenoh's reason.
        reason: String,
    },
    /// A host cannot reach the orchestrator, or was refused by it.
    #[error(
        "cannot join the run at `{endpoint}` (nobody listens there, or it refused this host's name or secret): {reason}"
    )]
    Connect {
        /// The endpoint.
        endpoint: String,
        /// Zenoh's reason.
        reason: String,
    },
    /// Hosts of the run did not come.
    #[error("host(s) {} did not come within {timeout:?}", missing.join(", "))]
    HostsNeverCame {
        /// Their names.
        missing: Vec<String>,
        /// The bound.
        timeout: Duration,
    },
    /// A host refused the run.
    #[error("host `{name}` refused the run: {reason}")]
    HostRefused {
        /// The host.
        name: String,
        /// Its reason.
        reason: String,
    },
    /// A query got no answer in time.
    #[error("no answer on `{key}` in time")]
    NoAnswer {
        /// The key asked.
        key: String,
    },
    /// The other side said something unexpected.
    #[error("link protocol: {0}")]
    Protocol(String),
    /// A Zenoh call failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The local bus failed.
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    /// The system refused something (a thread, a file).
    #[error("{0}")]
    Io(String),
}

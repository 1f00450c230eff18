//! The swarm's message bus: every message type, the run's iceoryx2 configuration, typed
//! publish/subscribe ports with built-in validation and wake-up, and liveness helpers.
//!
//! Nothing outside this crate talks to iceoryx2 directly. A process joins a run's bus with
//! [`Bus::join`] from a [`BusConfig`] that the orchestrator hands to it, opens typed ports for
//! the [`topics`] it needs, and sleeps in a [`WaitSet`] until one of them has data.

pub mod baseline;
pub mod bell;
pub mod clock;
pub mod config;
pub mod liveness;
pub mod logging;
pub mod messages;
pub mod port;
pub mod probe;
pub mod shm;
pub mod topics;
pub mod validate;
pub mod waiter;

pub use config::{Bus, BusConfig};
pub use messages::*;
pub use port::{Publisher, SlicePublisher, SliceSubscriber, SliceView, Subscriber};
pub use topics::{MessageTopic, SliceTopic};
pub use validate::{ReceiveStats, Rejection, Validate};
pub use waiter::{WaitSet, Waiter, Wake, WakeMode, WakeSource, Wakeup};

/// How a process of a run ended, when it ended without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// The run told it to stop (the stop frame).
    Stopped,
    /// A termination signal (SIGTERM, SIGINT) made it leave, cleanly, before the run ended.
    Terminated,
}

impl Ending {
    /// The exit status a process reports: 0 when stopped, 128 + SIGTERM when terminated, so a
    /// supervisor tells a clean stop from an early exit.
    pub fn exit_code(self) -> u8 {
        match self {
            Ending::Stopped => 0,
            Ending::Terminated => 128 + 15,
        }
    }
}

/// Everything that can go wrong on the bus. iceoryx2's own errors are kept as text: their types
/// differ per call and none of them is actionable beyond "which call failed, and why".
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The bus configuration is unusable.
    #[error("bus configuration: {0}")]
    Config(String),
    /// Creating the node, a service or a port failed.
    #[error("cannot {what}: {detail}")]
    Setup {
        /// What was being set up, e.g. "open service `swarm/run/frame`".
        what: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// Sending, receiving or waiting failed.
    #[error("{what} failed: {detail}")]
    Io {
        /// The operation.
        what: &'static str,
        /// iceoryx2's reason.
        detail: String,
    },
    /// A slice message longer than its topic allows.
    #[error("topic `{topic}` carries at most {max} entries, {len} requested")]
    TooLong {
        /// Topic name.
        topic: &'static str,
        /// Requested entries.
        len: usize,
        /// Allowed entries.
        max: usize,
    },
    /// Removing a run's leftovers failed.
    #[error("cleaning up {path}: {source}")]
    Cleanup {
        /// What was being removed.
        path: String,
        /// Why not.
        source: std::io::Error,
    },
}

pub(crate) fn setup_err(what: impl Into<String>, detail: impl std::fmt::Debug) -> BusError {
    BusError::Setup {
        what: what.into(),
        detail: format!("{detail:?}"),
    }
}

pub(crate) fn io_err(what: &'static str, detail: impl std::fmt::Debug) -> BusError {
    BusError::Io {
        what,
        detail: format!("{detail:?}"),
    }
}

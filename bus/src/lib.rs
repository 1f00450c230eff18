//! The swarm's message bus: every message type, the run's iceoryx2 configuration, typed
//! publish/subscribe ports with built-in validation and wake-up, and liveness helpers.
//!
//! Nothing outside this crate talks to iceoryx2 directly. A process joins a run's bus with
//! [`Bus::join`] from a [`BusConfig`] that the orchestrator hands to it, opens typed ports for
//! the [`topics`] it needs, and sleeps in a [`WaitSet`] until one of them has data.
//!
//! The modules, from the bottom up; each uses only modules above it in this list (the bus's
//! test `module_graph` checks it):
//! - [`run_files`] (the run's own directories, state files and shared pages, made so that
//!   another user cannot plant or redirect them), [`error`], [`clock`], [`validate`] (the checks, and the [`Limits`] they check against),
//!   `wire_enum` (the shape of an enumerated wire field), [`messages`] (every wire type and its
//!   check), [`observe`] (the observers' messages: the world's truth, the recorder's status);
//! - `futex` (every futex system call), `termination` (the SIGTERM/SIGINT handler), `spin`
//!   (the hybrid wait's spinning budget), [`shm`] (shared files of atomics);
//! - [`config`] (a run's iceoryx2 configuration), [`topics`] (what each topic carries and its
//!   limits), [`bell`] (the doorbells), `services` (a topic's iceoryx2 services);
//! - [`waiter`] (the wait set), [`port`] (typed publishers and subscribers), [`node`] (a
//!   process's membership in a run: [`Bus`]), [`liveness`] (dead-node sweeps, what a run left,
//!   clean-up), [`logging`].
//!
//! [`user_files`] (uses only [`run_files`]) reads the files a user names (scenario, planner instance)
//! with a size cap and checks output paths before the work starts; the orchestrator and the
//! planner share it.
//!
//! [`bench`] is not part of the runtime: the bus benchmark's probe topics and its raw-iceoryx2
//! baseline, which the orchestrator's `bench-bus` uses.

pub mod bell;
pub mod bench;
pub mod clock;
pub mod config;
pub mod error;
mod futex;
pub mod liveness;
pub mod logging;
pub mod messages;
pub mod node;
pub mod observe;
pub mod port;
pub mod run_files;
mod services;
pub mod shm;
mod spin;
mod termination;
#[cfg(test)]
mod testing;
pub mod topics;
pub mod user_files;
pub mod validate;
pub mod waiter;
mod wire_enum;

pub use config::BusConfig;
pub use error::BusError;
pub use messages::*;
pub use node::Bus;
pub use observe::*;
pub use port::{OrdersView, Publisher, SlicePublisher, SliceSubscriber, SliceView, Subscriber};
pub use services::ServiceHandles;
pub use topics::{MessageTopic, SliceTopic};
pub use validate::{FAR_AHEAD, Limits, ReceiveStats, Rejection, Validate, check_not_ahead};
pub use waiter::{Until, WaitSet, Waiter, Wake, WakeMode, WakeSource, Wakeup};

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

/// True once per SIGTERM or SIGINT this process received since the last look: the same
/// requests a [`WaitSet`] reports as [`Wake::Terminate`], for a process that waits on something
/// other than the bus for a while (a host agent between runs). Installs the handler on first use.
pub fn take_termination() -> bool {
    termination::install();
    termination::take()
}

//! Sleeping until a topic has data.
//!
//! Processes never busy-poll: with more processes than cores, a spinning process steals the
//! slice of the one it waits for (about 4 ms per hop on this 2-core machine). They sleep in an
//! iceoryx2 WaitSet on the listeners of their subscribers. Every wake-up drains the listeners
//! that fired, because an undrained listener keeps the WaitSet awake at 100 % CPU.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use crate::topics::EVENT_PEER_DIED;
use crate::{BusError, io_err, setup_err};

/// Something with a listener to sleep on: the subscribers of this crate.
pub trait Wakeup {
    /// The listener that its publishers notify.
    fn listener(&self) -> &Listener<ipc::Service>;
}

/// Why [`Waiter::wait`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// Some sources fired: bit `k` is set if source `k` (in attach order) has data. `peer_died`
    /// is set if iceoryx2 reported that a process on one of these services died.
    Ready {
        /// Bit mask of ready sources.
        sources: u64,
        /// A dead peer was cleaned up on one of the services.
        peer_died: bool,
    },
    /// The timeout passed with nothing to do.
    Timeout,
    /// SIGTERM or SIGINT: the process should leave cleanly.
    Terminate,
}

impl Wake {
    /// True if source `k` fired.
    pub fn is_ready(&self, k: usize) -> bool {
        matches!(self, Wake::Ready { sources, .. } if sources & (1 << k) != 0)
    }
}

/// An iceoryx2 WaitSet. Attach sources with [`WaitSet::attach`]; the resulting [`Waiter`]
/// borrows both, so a source cannot be dropped while attached.
#[derive(Debug)]
pub struct WaitSet {
    inner: iceoryx2::waitset::WaitSet<ipc::Service>,
}

impl WaitSet {
    /// A new, empty wait set that reports SIGTERM/SIGINT as [`Wake::Terminate`].
    pub fn new() -> Result<Self, BusError> {
        let inner = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(|e| setup_err("create wait set", e))?;
        Ok(Self { inner })
    }

    /// Attaches `sources` (at most 64); their order gives the bits of [`Wake::Ready`].
    pub fn attach<'w, 'a>(
        &'w self,
        sources: &[&'a dyn Wakeup],
    ) -> Result<Waiter<'w, 'a>, BusError> {
        if sources.len() > 64 {
            return Err(BusError::Config(format!(
                "{} wake-up sources, at most 64",
                sources.len()
            )));
        }
        let mut attached = Vec::with_capacity(sources.len());
        for source in sources {
            let listener = source.listener();
            let guard = self
                .inner
                .attach_notification(listener)
                .map_err(|e| setup_err("attach listener to wait set", e))?;
            attached.push((guard, listener));
        }
        Ok(Waiter {
            set: self,
            attached,
        })
    }
}

type Guard<'w, 'a> = iceoryx2::waitset::WaitSetGuard<'w, 'a, ipc::Service>;

/// Sources attached to a [`WaitSet`].
pub struct Waiter<'w, 'a> {
    set: &'w WaitSet,
    attached: Vec<(Guard<'w, 'a>, &'a Listener<ipc::Service>)>,
}

impl std::fmt::Debug for Waiter<'_, '_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Waiter")
            .field("sources", &self.attached.len())
            .finish()
    }
}

impl Waiter<'_, '_> {
    /// Sleeps until a source fires, `timeout` passes or a termination signal arrives. The
    /// listeners that fired are drained before returning; their samples wait in the
    /// subscribers, to be taken with `drain`.
    pub fn wait(&self, timeout: Duration) -> Result<Wake, BusError> {
        let mut sources = 0u64;
        let mut peer_died = false;
        let mut failure = None;
        let result = self.set.inner.wait_and_process_once_with_timeout(
            |id| {
                for (k, (guard, listener)) in self.attached.iter().enumerate() {
                    if id.has_event_from(guard) {
                        sources |= 1 << k;
                        let drained = listener.try_wait(|activation| {
                            if activation.id == EventId::new(EVENT_PEER_DIED) {
                                peer_died = true;
                            }
                        });
                        if let Err(e) = drained {
                            failure = Some(e);
                        }
                    }
                }
                CallbackProgression::Continue
            },
            timeout,
        );
        if let Some(e) = failure {
            return Err(io_err("drain listener", e));
        }
        match result.map_err(|e| io_err("wait", e))? {
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt => {
                Ok(Wake::Terminate)
            }
            _ if sources != 0 => Ok(Wake::Ready { sources, peer_died }),
            _ => Ok(Wake::Timeout),
        }
    }
}

//! Raw iceoryx2, without this crate's ports: the baseline that `orchestrator bench-bus`
//! measures the wrappers against. The same services, payload types and limits as the probe
//! topics of [`super::probe`], but no stamping, validation, gap counting or doorbells: samples
//! go through iceoryx2's publisher and subscriber, wake-ups through its own event path
//! (notifier, listener, WaitSet: one Unix datagram per listener per notify), which is what the
//! wrappers did before the doorbells.

use std::marker::PhantomData;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use super::probe::{ProbeHeader, ProbeWord};
use crate::error::{BusError, io_err, setup_err};
use crate::node::Bus;
use crate::services::{self, robots, size};
use crate::topics::{EVENT_SAMPLE, MessageTopic, SliceTopic, TopicLimits};
use crate::waiter::Wake;

fn raw_notifier(
    bus: &Bus,
    name: &str,
    limits: TopicLimits,
) -> Result<Notifier<ipc::Service>, BusError> {
    services::open_event(bus.node(), bus.config(), name, limits)?
        .notifier_builder()
        .create()
        .map_err(|e| setup_err(format!("create raw notifier on `{name}`"), e))
}

fn raw_listener(
    bus: &Bus,
    name: &str,
    limits: TopicLimits,
) -> Result<Listener<ipc::Service>, BusError> {
    services::open_event(bus.node(), bus.config(), name, limits)?
        .listener_builder()
        .create()
        .map_err(|e| setup_err(format!("create raw listener on `{name}`"), e))
}

fn notify(notifier: &Notifier<ipc::Service>) -> Result<(), BusError> {
    notifier
        .notify_with_custom_event_id(EventId::new(EVENT_SAMPLE))
        .map(|_| ())
        .map_err(|e| io_err("notify", e))
}

/// Sends header-plus-words samples of slice topic `T` through raw iceoryx2.
#[derive(Debug)]
pub struct RawSliceSender<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> {
    port: IoxPublisher<ipc::Service, [ProbeWord], ProbeHeader>,
    notifier: Notifier<ipc::Service>,
    _topic: PhantomData<T>,
}

impl<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> RawSliceSender<T> {
    /// A raw publisher and notifier on `T`'s services.
    pub fn new(bus: &Bus) -> Result<Self, BusError> {
        let port = services::open_slice::<T>(bus.node(), bus.config())?
            .publisher_builder()
            .initial_max_slice_len(T::max_entries(robots(bus.config())).max(1))
            .create()
            .map_err(|e| setup_err(format!("create raw publisher on `{}`", T::NAME), e))?;
        Ok(Self {
            port,
            notifier: raw_notifier(bus, T::NAME, T::limits(size(bus.config())))?,
            _topic: PhantomData,
        })
    }

    /// Writes `words` words in place (`word(i)`), then the header (`header`, which sees the
    /// time the payload was complete), sends and notifies.
    pub fn send(
        &self,
        words: usize,
        word: impl FnMut(usize) -> ProbeWord,
        header: impl FnOnce(&mut ProbeHeader),
    ) -> Result<(), BusError> {
        let sample = self
            .port
            .loan_slice_uninit(words)
            .map_err(|e| io_err("loan", e))?;
        let mut sample = sample.write_from_fn(word);
        header(sample.user_header_mut());
        sample.send().map_err(|e| io_err("send", e))?;
        notify(&self.notifier)
    }
}

/// Receives header-plus-words samples of slice topic `T` through raw iceoryx2.
#[derive(Debug)]
pub struct RawSliceReceiver<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> {
    port: IoxSubscriber<ipc::Service, [ProbeWord], ProbeHeader>,
    listener: Listener<ipc::Service>,
    _topic: PhantomData<T>,
}

impl<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> RawSliceReceiver<T> {
    /// A raw subscriber and listener on `T`'s services.
    pub fn new(bus: &Bus) -> Result<Self, BusError> {
        let port = services::open_slice::<T>(bus.node(), bus.config())?
            .subscriber_builder()
            .create()
            .map_err(|e| setup_err(format!("create raw subscriber on `{}`", T::NAME), e))?;
        Ok(Self {
            port,
            listener: raw_listener(bus, T::NAME, T::limits(size(bus.config())))?,
            _topic: PhantomData,
        })
    }

    /// Takes every queued sample, in place; returns how many.
    pub fn take(&self, mut f: impl FnMut(&ProbeHeader, &[ProbeWord])) -> Result<usize, BusError> {
        let mut n = 0;
        while let Some(sample) = self.port.receive().map_err(|e| io_err("receive", e))? {
            f(sample.user_header(), sample.payload());
            n += 1;
        }
        Ok(n)
    }
}

/// Sends fixed-size probe messages of topic `T` through raw iceoryx2.
#[derive(Debug)]
pub struct RawSender<T: MessageTopic<Msg = ProbeHeader>> {
    port: IoxPublisher<ipc::Service, ProbeHeader, ()>,
    notifier: Notifier<ipc::Service>,
    _topic: PhantomData<T>,
}

impl<T: MessageTopic<Msg = ProbeHeader>> RawSender<T> {
    /// A raw publisher and notifier on `T`'s services.
    pub fn new(bus: &Bus) -> Result<Self, BusError> {
        let port = services::open_message::<T>(bus.node(), bus.config(), 0)?
            .publisher_builder()
            .create()
            .map_err(|e| setup_err(format!("create raw publisher on `{}`", T::NAME), e))?;
        Ok(Self {
            port,
            notifier: raw_notifier(bus, T::NAME, T::limits(size(bus.config())))?,
            _topic: PhantomData,
        })
    }

    /// Sends `msg` and notifies.
    pub fn send(&self, msg: ProbeHeader) -> Result<(), BusError> {
        let sample = self.port.loan_uninit().map_err(|e| io_err("loan", e))?;
        sample
            .write_payload(msg)
            .send()
            .map_err(|e| io_err("send", e))?;
        notify(&self.notifier)
    }
}

/// Receives fixed-size probe messages of topic `T` through raw iceoryx2.
#[derive(Debug)]
pub struct RawReceiver<T: MessageTopic<Msg = ProbeHeader>> {
    port: IoxSubscriber<ipc::Service, ProbeHeader, ()>,
    listener: Listener<ipc::Service>,
    _topic: PhantomData<T>,
}

impl<T: MessageTopic<Msg = ProbeHeader>> RawReceiver<T> {
    /// A raw subscriber and listener on `T`'s services.
    pub fn new(bus: &Bus) -> Result<Self, BusError> {
        let port = services::open_message::<T>(bus.node(), bus.config(), 0)?
            .subscriber_builder()
            .create()
            .map_err(|e| setup_err(format!("create raw subscriber on `{}`", T::NAME), e))?;
        Ok(Self {
            port,
            listener: raw_listener(bus, T::NAME, T::limits(size(bus.config())))?,
            _topic: PhantomData,
        })
    }

    /// Takes every queued message; returns how many.
    pub fn take(&self, mut f: impl FnMut(&ProbeHeader)) -> Result<usize, BusError> {
        let mut n = 0;
        while let Some(sample) = self.port.receive().map_err(|e| io_err("receive", e))? {
            f(sample.payload());
            n += 1;
        }
        Ok(n)
    }
}

/// A raw receiver's iceoryx2 listener.
pub trait RawListen {
    /// The listener its notifiers notify.
    fn raw_listener(&self) -> &Listener<ipc::Service>;
}

impl<T: SliceTopic<Header = ProbeHeader, Entry = ProbeWord>> RawListen for RawSliceReceiver<T> {
    fn raw_listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }
}

impl<T: MessageTopic<Msg = ProbeHeader>> RawListen for RawReceiver<T> {
    fn raw_listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }
}

/// One listener attached to an iceoryx2 WaitSet (lives inside [`with_waitset`]).
pub struct RawWaiter<'w, 'a> {
    set: &'w iceoryx2::waitset::WaitSet<ipc::Service>,
    guard: iceoryx2::waitset::WaitSetGuard<'w, 'a, ipc::Service>,
    listener: &'a Listener<ipc::Service>,
}

impl std::fmt::Debug for RawWaiter<'_, '_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawWaiter").finish_non_exhaustive()
    }
}

impl RawWaiter<'_, '_> {
    /// Sleeps in the WaitSet until the listener fires (then drains it), `timeout` passes or a
    /// termination signal arrives.
    pub fn wait(&self, timeout: Duration) -> Result<Wake, BusError> {
        let mut fired = false;
        let mut failure = None;
        let result = self.set.wait_and_process_once_with_timeout(
            |id| {
                if id.has_event_from(&self.guard) {
                    fired = true;
                    if let Err(e) = self.listener.try_wait(|_| {}) {
                        failure = Some(e);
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
            _ if fired => Ok(Wake::Ready {
                sources: 1,
                peer_died: false,
            }),
            _ => Ok(Wake::Timeout),
        }
    }
}

/// Runs `f` with `source`'s listener attached to a fresh iceoryx2 WaitSet.
pub fn with_waitset<R, E: From<BusError>>(
    source: &dyn RawListen,
    f: impl FnOnce(&RawWaiter<'_, '_>) -> Result<R, E>,
) -> Result<R, E> {
    let set = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(|e| setup_err("create wait set", e))?;
    let listener = source.raw_listener();
    let guard = set
        .attach_notification(listener)
        .map_err(|e| setup_err("attach listener to wait set", e))?;
    let waiter = RawWaiter {
        set: &set,
        guard,
        listener,
    };
    f(&waiter)
}

//! Typed ports. A publisher stamps, publishes and wakes; a subscriber validates, counts and
//! tracks gaps. Callers never see an unchecked sample.

use std::cell::RefCell;
use std::marker::PhantomData;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::bell::Doorbell;
use crate::clock::monotonic_ns;
use crate::config::BusConfig;
use crate::error::{BusError, io_err, setup_err};
use crate::messages::{
    AssignmentHeader, AssignmentSummary, GoalSpec, Meta, NONE, RobotOrder, SCHEMA_VERSION,
};
use crate::services::{self, robots, size};
use crate::topics::{AssignmentTopic, Message, MessageTopic, SliceTopic, TopicLimits};
use crate::validate::{Limits, ReceiveStats, Rejection, Validate};
use crate::waiter::{WakeSource, Wakeup};

/// Fills in the [`Meta`] of outgoing messages.
#[derive(Debug)]
struct Stamp {
    sender: u32,
    seq: u64,
}

impl Stamp {
    fn next(&mut self) -> Meta {
        self.seq += 1;
        Meta {
            schema: SCHEMA_VERSION,
            sender: self.sender,
            seq: self.seq,
            sent_ns: monotonic_ns(),
        }
    }
}

/// The stamps of a port that speaks for senders `first..first + n` (a robot process hosting
/// several robots): each sender keeps its own sequence.
#[derive(Debug)]
struct Stamps {
    first: u32,
    each: Vec<Stamp>,
}

impl Stamps {
    fn new(first: u32, senders: u32) -> Self {
        Self {
            first,
            each: (0..senders.max(1))
                .map(|i| Stamp {
                    sender: first.saturating_add(i),
                    seq: 0,
                })
                .collect(),
        }
    }

    fn next(&mut self, sender: u32) -> Result<Meta, BusError> {
        let (first, n) = (self.first, self.each.len());
        let slot = sender
            .checked_sub(first)
            .and_then(|i| self.each.get_mut(i as usize))
            .ok_or_else(|| {
                BusError::Config(format!(
                    "sender {sender} is not one of this port's {n} senders from {first}"
                ))
            })?;
        Ok(slot.next())
    }
}

/// Per-sender sequence tracking: a gap means the queue overflowed and samples were lost. The
/// last sequence of each sender, sorted by sender: a port hears one to a few dozen senders, and
/// a robot's one lookup per tick then reads one cache line, not a hash table's.
#[derive(Debug, Default)]
struct Gaps {
    last: RefCell<Vec<(u32, u64)>>,
}

impl Gaps {
    /// Returns how many samples from `meta.sender` were skipped since the previous one seen
    /// (the first sample seen of a sender counts nothing: a late joiner missed nothing). A sequence
    /// that restarts (a restarted sender) is a new stream, not a loss.
    fn observe(&self, meta: &Meta) -> u64 {
        let mut last = self.last.borrow_mut();
        let prev = match last.binary_search_by_key(&meta.sender, |&(sender, _)| sender) {
            Ok(i) => Some(std::mem::replace(&mut last[i].1, meta.seq)),
            Err(i) => {
                last.insert(i, (meta.sender, meta.seq));
                None
            }
        };
        let gap = match prev {
            Some(p) if meta.seq > p => meta.seq - p - 1,
            _ => 0,
        };
        if gap > 0 {
            tracing::debug!(sender = meta.sender, seq = meta.seq, gap, "samples missing");
        }
        gap
    }
}

/// The publishing end of a topic's wake-up path. Subscribers sleep on the topic's doorbell, not
/// on iceoryx2's listeners: one futex wake per publish reaches them all (see [`crate::bell`]).
/// The iceoryx2 notifier is kept so that iceoryx2 still reports this process's death to the
/// listeners when its node is cleaned up.
#[derive(Debug)]
struct Herald {
    bell: Doorbell,
    _notifier: Notifier<ipc::Service>,
}

impl Herald {
    fn new(
        node: &Node<ipc::Service>,
        config: &BusConfig,
        topic: &str,
        limits: TopicLimits,
    ) -> Result<Self, BusError> {
        Ok(Self {
            _notifier: notifier(node, config, topic, limits)?,
            bell: Doorbell::open(config, topic)?,
        })
    }

    fn announce(&self) -> Result<(), BusError> {
        self.bell.ring();
        Ok(())
    }
}

fn notifier(
    node: &Node<ipc::Service>,
    config: &BusConfig,
    topic: &str,
    limits: TopicLimits,
) -> Result<Notifier<ipc::Service>, BusError> {
    services::open_event(node, config, topic, limits)?
        .notifier_builder()
        .create()
        .map_err(|e| setup_err(format!("create notifier on `{topic}`"), e))
}

fn listener(
    node: &Node<ipc::Service>,
    config: &BusConfig,
    topic: &str,
    limits: TopicLimits,
) -> Result<Listener<ipc::Service>, BusError> {
    services::open_event(node, config, topic, limits)?
        .listener_builder()
        .create()
        .map_err(|e| setup_err(format!("create listener on `{topic}`"), e))
}

/// Publishes fixed-size messages of topic `T` and wakes its subscribers.
#[derive(Debug)]
pub struct Publisher<T: MessageTopic> {
    port: IoxPublisher<ipc::Service, T::Msg, ()>,
    herald: Herald,
    stamps: Stamps,
}

impl<T: MessageTopic> Publisher<T> {
    /// A port for senders `sender..sender + senders`, on the shard of the first.
    pub(crate) fn new(
        node: &Node<ipc::Service>,
        config: &BusConfig,
        sender: u32,
        senders: u32,
    ) -> Result<Self, BusError> {
        let shard = T::shard_of(sender, size(config));
        let port = services::open_message::<T>(node, config, shard)?
            .publisher_builder()
            .create()
            .map_err(|e| setup_err(format!("create publisher on `{}`", T::NAME), e))?;
        let herald = Herald::new(node, config, T::NAME, T::limits(size(config)))?;
        Ok(Self {
            port,
            herald,
            stamps: Stamps::new(sender, senders),
        })
    }

    /// Stamps `msg` (schema, sender, sequence, time), publishes it and wakes the subscribers.
    pub fn send(&mut self, msg: T::Msg) -> Result<(), BusError> {
        self.send_as(self.stamps.first, &msg)
    }

    /// [`Publisher::send`] for `sender`, one of the senders the port was made for, with that
    /// sender's own sequence. The message is copied once, from `msg` into the loaned sample,
    /// and stamped there, not first into a stamped copy on the stack.
    pub fn send_as(&mut self, sender: u32, msg: &T::Msg) -> Result<(), BusError> {
        let meta = self.stamps.next(sender)?;
        self.publish(msg, Some(meta))
    }

    /// Publishes `msg` exactly as given, stamp included. For fault injection and for tests
    /// of the receivers' validation; production code uses [`Publisher::send`].
    pub fn send_unstamped(&self, msg: T::Msg) -> Result<(), BusError> {
        self.publish(&msg, None)
    }

    /// Copies `msg` into a loaned sample, stamps it there with `meta` if given, publishes it
    /// and rings the topic's bell.
    fn publish(&self, msg: &T::Msg, meta: Option<Meta>) -> Result<(), BusError> {
        let loaned = self.port.loan_uninit().map_err(|e| io_err("loan", e))?;
        let mut sample = loaned.write_payload(*msg);
        if let Some(meta) = meta {
            *sample.payload_mut().meta_mut() = meta;
        }
        sample.send().map_err(|e| io_err("send", e))?;
        self.herald.announce()
    }

    /// Delivers history to subscribers that connected since the last send.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.port
            .update_connections()
            .map_err(|e| io_err("update connections", e))
    }
}

/// Publishes header-plus-slice samples of topic `T`, written in place in shared memory.
#[derive(Debug)]
pub struct SlicePublisher<T: SliceTopic> {
    port: IoxPublisher<ipc::Service, [T::Entry], T::Header>,
    herald: Herald,
    stamp: Stamp,
    max_len: usize,
}

impl<T: SliceTopic> SlicePublisher<T> {
    pub(crate) fn new(
        node: &Node<ipc::Service>,
        config: &BusConfig,
        sender: u32,
    ) -> Result<Self, BusError> {
        let robots = robots(config);
        let max_len = T::max_entries(robots).max(1);
        let port = services::open_slice::<T>(node, config)?
            .publisher_builder()
            .initial_max_slice_len(max_len)
            .create()
            .map_err(|e| setup_err(format!("create publisher on `{}`", T::NAME), e))?;
        let herald = Herald::new(node, config, T::NAME, T::limits(size(config)))?;
        Ok(Self {
            port,
            herald,
            stamp: Stamp { sender, seq: 0 },
            max_len,
        })
    }

    /// Publishes one sample of `len` entries: `header` fills the header (its stamp is then
    /// overwritten), `entry(i)` produces entry `i`, written straight into shared memory.
    pub fn send_with(
        &mut self,
        len: usize,
        header: impl FnOnce(&mut T::Header),
        entry: impl FnMut(usize) -> T::Entry,
    ) -> Result<(), BusError> {
        let meta = self.stamp.next();
        self.publish(
            len,
            |h| {
                header(h);
                *h.meta_mut() = meta;
            },
            entry,
        )
    }

    /// Like [`SlicePublisher::send_with`] but leaves the header exactly as `header` wrote it,
    /// stamp included. For fault injection and tests of the receivers' validation.
    pub fn send_unstamped(
        &mut self,
        len: usize,
        header: impl FnOnce(&mut T::Header),
        entry: impl FnMut(usize) -> T::Entry,
    ) -> Result<(), BusError> {
        self.publish(len, header, entry)
    }

    fn publish(
        &mut self,
        len: usize,
        header: impl FnOnce(&mut T::Header),
        entry: impl FnMut(usize) -> T::Entry,
    ) -> Result<(), BusError> {
        if len > self.max_len {
            return Err(BusError::TooLong {
                topic: T::NAME,
                len,
                max: self.max_len,
            });
        }
        let sample = self
            .port
            .loan_slice_uninit(len)
            .map_err(|e| io_err("loan", e))?;
        // Entries first, header last: its send time is when the payload was complete.
        let mut sample = sample.write_from_fn(entry);
        let mut h = T::Header::default();
        header(&mut h);
        *sample.user_header_mut() = h;
        sample.send().map_err(|e| io_err("send", e))?;
        self.herald.announce()
    }
}

/// Receives fixed-size messages of topic `T`, validated, from every shard of the topic. Its
/// topic's doorbell wakes a [`crate::WaitSet`].
#[derive(Debug)]
pub struct Subscriber<T: MessageTopic> {
    ports: Vec<IoxSubscriber<ipc::Service, T::Msg, ()>>,
    listener: Listener<ipc::Service>,
    wake: WakeSource,
    limits: Limits,
    stats: ReceiveStats,
    gaps: Gaps,
}

impl<T: MessageTopic> Subscriber<T> {
    pub(crate) fn new(node: &Node<ipc::Service>, config: &BusConfig) -> Result<Self, BusError> {
        let ports = (0..T::shards(size(config)))
            .map(|shard| {
                services::open_message::<T>(node, config, shard)?
                    .subscriber_builder()
                    .create()
                    .map_err(|e| setup_err(format!("create subscriber on `{}`", T::NAME), e))
            })
            .collect::<Result<_, _>>()?;
        let listener = listener(node, config, T::NAME, T::limits(size(config)))?;
        Ok(Self {
            ports,
            listener,
            wake: WakeSource::new(config, T::NAME)?,
            limits: config.limits(),
            stats: ReceiveStats::default(),
            gaps: Gaps::default(),
        })
    }

    /// Takes every queued sample; calls `accept` with a copy of each valid one, in arrival
    /// order. Invalid samples are counted and skipped. Returns how many were accepted.
    pub fn drain(&self, mut accept: impl FnMut(T::Msg)) -> Result<usize, BusError> {
        self.wake.mark_seen();
        let mut n = 0;
        for port in &self.ports {
            while let Some(sample) = port.receive().map_err(|e| io_err("receive", e))? {
                // A copy first: the check and the use then see the same bytes.
                let msg = *sample.payload();
                drop(sample);
                match msg.validate(&self.limits) {
                    Ok(()) => {
                        self.stats.add_dropped(self.gaps.observe(msg.meta()));
                        self.stats.accept();
                        accept(msg);
                        n += 1;
                    }
                    Err(why) => self.reject(why),
                }
            }
        }
        Ok(n)
    }

    /// Like [`Subscriber::drain`], but only if the topic's bell rang since the last drain
    /// began (see [`SliceSubscriber::drain_news`]).
    pub fn drain_news(&self, accept: impl FnMut(T::Msg)) -> Result<usize, BusError> {
        if self.wake.rang_since_drain() {
            self.drain(accept)
        } else {
            Ok(0)
        }
    }

    /// The newest valid sample in the queue, if any (older ones are taken and discarded).
    pub fn latest(&self) -> Result<Option<T::Msg>, BusError> {
        let mut last = None;
        self.drain(|m| last = Some(m))?;
        Ok(last)
    }

    /// Counts a sample the caller found unusable (e.g. stale) after it passed validation.
    pub fn reject(&self, why: Rejection) {
        tracing::debug!(topic = T::NAME, %why, "rejected sample");
        self.stats.reject(why);
    }

    /// What this port accepted, rejected and saw dropped.
    pub fn stats(&self) -> &ReceiveStats {
        &self.stats
    }
}

/// A validated slice sample, borrowed from shared memory for the duration of a callback.
#[derive(Debug)]
pub struct SliceView<'a, T: SliceTopic> {
    header: T::Header,
    entries: &'a [T::Entry],
    limits: Limits,
    stats: &'a ReceiveStats,
    _topic: PhantomData<T>,
}

impl<'a, T: SliceTopic> SliceView<'a, T> {
    /// The header (validated, copied).
    pub fn header(&self) -> &T::Header {
        &self.header
    }

    /// Entries in the slice.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True if the slice is empty.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Entry `i`, copied out and validated. A bad or missing entry is counted as a rejection.
    pub fn entry(&self, i: usize) -> Result<T::Entry, Rejection> {
        checked_entry(self.entries, i, &self.limits, self.stats, T::NAME)
    }

    /// Every entry, validated; one bad entry rejects the whole sample (nothing half-applied).
    /// Zero-copy: the slice is the shared memory itself.
    pub fn entries(&self) -> Result<&'a [T::Entry], Rejection> {
        for e in self.entries {
            e.validate(&self.limits)
                .inspect_err(|why| refuse(self.stats, T::NAME, *why))?;
        }
        Ok(self.entries)
    }
}

/// An assignment as a robot reads it: the header's fixed fields (copied and checked), and its
/// own order and goal on demand, each copied and checked as it is read. The 128 goals of the
/// header (5 KiB) stay in shared memory: copied whole at every assignment, they were a tenth of
/// the cache lines a robot touched per tick.
#[derive(Debug)]
pub struct OrdersView<'a> {
    summary: AssignmentSummary,
    header: &'a AssignmentHeader,
    orders: &'a [RobotOrder],
    limits: Limits,
    stats: &'a ReceiveStats,
}

impl OrdersView<'_> {
    /// The header's fixed fields (validated, copied).
    pub fn summary(&self) -> &AssignmentSummary {
        &self.summary
    }

    /// Robot `robot`'s order, copied out and validated; a bad or missing one is counted as a
    /// rejection.
    pub fn order(&self, robot: usize) -> Result<RobotOrder, Rejection> {
        checked_entry(
            self.orders,
            robot,
            &self.limits,
            self.stats,
            AssignmentTopic::NAME,
        )
    }

    /// The goal an order names, copied out and validated: `None` for [`NONE`]; a goal the
    /// header does not hold, or a malformed one, is counted as a rejection.
    pub fn goal(&self, order: &RobotOrder) -> Result<Option<GoalSpec>, Rejection> {
        if order.goal == NONE {
            return Ok(None);
        }
        let goal = (order.goal < self.summary.n_goals)
            .then(|| self.header.goals.get(order.goal as usize).copied())
            .flatten()
            .ok_or(Rejection::OutOfRange {
                field: "order.goal",
            })
            .and_then(|g| g.check().map(|()| g))
            .inspect_err(|why| refuse(self.stats, AssignmentTopic::NAME, *why))?;
        Ok(Some(goal))
    }
}

/// Entry `i` of a sample of `topic`, copied out and validated; a bad or missing one is counted
/// as a rejection.
fn checked_entry<E: Copy + Validate>(
    entries: &[E],
    i: usize,
    limits: &Limits,
    stats: &ReceiveStats,
    topic: &'static str,
) -> Result<E, Rejection> {
    entries
        .get(i)
        .copied()
        .ok_or(Rejection::OutOfRange {
            field: "entry index",
        })
        .and_then(|e| e.validate(limits).map(|()| e))
        .inspect_err(|why| refuse(stats, topic, *why))
}

/// Counts a part of a sample of `topic` its reader found malformed.
fn refuse(stats: &ReceiveStats, topic: &'static str, why: Rejection) {
    tracing::debug!(topic, %why, "rejected entry");
    stats.reject(why);
}

impl SliceSubscriber<AssignmentTopic> {
    /// Like [`SliceSubscriber::drain_news`] for a reader of its own order only (a robot): the
    /// samples come as [`OrdersView`]s, without a copy of the whole header.
    pub fn drain_orders_news(
        &self,
        mut accept: impl FnMut(&OrdersView<'_>),
    ) -> Result<usize, BusError> {
        if !self.wake.rang_since_drain() {
            return Ok(0);
        }
        self.drain_checked(
            |shared, len| {
                let summary = shared.summary();
                summary.validate(&self.limits)?;
                AssignmentTopic::check_len(shared, len, &self.limits)?;
                Ok((summary.meta, summary))
            },
            |summary, header, orders| {
                accept(&OrdersView {
                    summary,
                    header,
                    orders,
                    limits: self.limits,
                    stats: &self.stats,
                })
            },
        )
    }
}

/// Receives header-plus-slice samples of topic `T`. The header and length are validated on
/// receipt; entries when read, so a robot reading its own entry of a 1000-robot frame pays for
/// one entry, not a thousand.
#[derive(Debug)]
pub struct SliceSubscriber<T: SliceTopic> {
    port: IoxSubscriber<ipc::Service, [T::Entry], T::Header>,
    listener: Listener<ipc::Service>,
    wake: WakeSource,
    limits: Limits,
    stats: ReceiveStats,
    gaps: Gaps,
}

impl<T: SliceTopic> SliceSubscriber<T> {
    pub(crate) fn new(node: &Node<ipc::Service>, config: &BusConfig) -> Result<Self, BusError> {
        let port = services::open_slice::<T>(node, config)?
            .subscriber_builder()
            .create()
            .map_err(|e| setup_err(format!("create subscriber on `{}`", T::NAME), e))?;
        let listener = listener(node, config, T::NAME, T::limits(size(config)))?;
        Ok(Self {
            port,
            listener,
            wake: WakeSource::new(config, T::NAME)?,
            limits: config.limits(),
            stats: ReceiveStats::default(),
            gaps: Gaps::default(),
        })
    }

    /// Takes every queued sample; calls `accept` for each one whose header is valid, in
    /// arrival order, while the sample is borrowed. Returns how many were accepted.
    pub fn drain(&self, mut accept: impl FnMut(&SliceView<'_, T>)) -> Result<usize, BusError> {
        self.drain_checked(
            |shared, len| {
                let header = *shared;
                header.validate(&self.limits)?;
                T::check_len(&header, len, &self.limits)?;
                Ok((*header.meta(), header))
            },
            |header, _, entries| {
                accept(&SliceView {
                    header,
                    entries,
                    limits: self.limits,
                    stats: &self.stats,
                    _topic: PhantomData,
                })
            },
        )
    }

    /// The receive loop of every drain: `check` copies out of the header in shared memory what
    /// the reader needs and validates it (given the slice's length), `accept` then takes that
    /// copy, the header in shared memory (for parts read later, each copied and checked on its
    /// own) and the entries, while the sample is borrowed.
    fn drain_checked<H>(
        &self,
        check: impl Fn(&T::Header, usize) -> Result<(Meta, H), Rejection>,
        mut accept: impl FnMut(H, &T::Header, &[T::Entry]),
    ) -> Result<usize, BusError> {
        self.wake.mark_seen();
        let mut n = 0;
        while let Some(sample) = self.port.receive().map_err(|e| io_err("receive", e))? {
            let entries = sample.payload();
            match check(sample.user_header(), entries.len()) {
                Ok((meta, checked)) => {
                    self.stats.add_dropped(self.gaps.observe(&meta));
                    self.stats.accept();
                    accept(checked, sample.user_header(), entries);
                    n += 1;
                }
                Err(why) => self.reject(why),
            }
        }
        Ok(n)
    }

    /// Like [`SliceSubscriber::drain`], but only if the topic's bell rang since the last drain
    /// began: one look at a shared word instead of iceoryx2's walk of the connections, for a
    /// topic that is read every tick and published to only now and then.
    pub fn drain_news(&self, accept: impl FnMut(&SliceView<'_, T>)) -> Result<usize, BusError> {
        if self.wake.rang_since_drain() {
            self.drain(accept)
        } else {
            Ok(0)
        }
    }

    /// Counts a sample the caller found unusable (e.g. stale) after it passed validation.
    pub fn reject(&self, why: Rejection) {
        tracing::debug!(topic = T::NAME, %why, "rejected sample");
        self.stats.reject(why);
    }

    /// What this port accepted, rejected and saw dropped.
    pub fn stats(&self) -> &ReceiveStats {
        &self.stats
    }
}

impl<T: MessageTopic> Wakeup for Subscriber<T> {
    fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    fn has_samples(&self) -> bool {
        self.ports.iter().any(|p| p.has_samples().unwrap_or(true))
    }

    fn wake_source(&self) -> &WakeSource {
        &self.wake
    }
}

impl<T: SliceTopic> Wakeup for SliceSubscriber<T> {
    fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    fn has_samples(&self) -> bool {
        self.port.has_samples().unwrap_or(true)
    }

    fn wake_source(&self) -> &WakeSource {
        &self.wake
    }
}

#[cfg(test)]
mod tests {
    use super::Gaps;
    use crate::messages::Meta;

    fn seen(gaps: &Gaps, sender: u32, seq: u64) -> u64 {
        gaps.observe(&Meta {
            schema: crate::messages::SCHEMA_VERSION,
            sender,
            seq,
            sent_ns: 0,
        })
    }

    #[test]
    fn gaps_are_counted_per_sender_whatever_order_senders_come_in() {
        let gaps = Gaps::default();
        // First samples of senders heard in no order: nothing missed.
        for sender in [40, 3, 17, u32::MAX, 0] {
            assert_eq!(seen(&gaps, sender, 5), 0);
        }
        assert_eq!(seen(&gaps, 17, 6), 0);
        assert_eq!(seen(&gaps, 3, 9), 3);
        assert_eq!(seen(&gaps, u32::MAX, 7), 1);
        assert_eq!(seen(&gaps, 40, 6), 0);
        assert_eq!(seen(&gaps, 0, 5), 0, "a repeated sequence misses nothing");
        // A restarted sender starts again at 1: a new stream, not a loss; then counted anew.
        assert_eq!(seen(&gaps, 17, 1), 0);
        assert_eq!(seen(&gaps, 17, 4), 2);
        assert_eq!(seen(&gaps, 3, 10), 0);
        let senders: Vec<u32> = gaps.last.borrow().iter().map(|&(s, _)| s).collect();
        assert_eq!(senders, [0, 3, 17, 40, u32::MAX]);
    }
}

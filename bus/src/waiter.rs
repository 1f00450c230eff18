//! Sleeping until a topic has data.
//!
//! Processes never busy-poll by default: with more processes than cores, a spinning process
//! steals the slice of the one it waits for (about 4 ms per hop on this 2-core machine). They
//! sleep on the [doorbells](crate::bell) of their subscribers' topics: one `futex_waitv` per
//! sleep, woken by one `FUTEX_WAKE` per publish for all subscribers of a topic (iceoryx2's own
//! event path needs a datagram per listener and three system calls per wake-up).
//!
//! [`WakeMode::Hybrid`] first spins briefly, if the run has a spinning slot free (one per core
//! beyond the first) and if recent waits were answered within the spin; otherwise it sleeps
//! at once. [`WakeMode::Spin`] never sleeps and is for measurements only.

use std::cell::Cell;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use crate::bell::{self, Doorbell, RunBell};
use crate::clock::Deadline;
use crate::config::BusConfig;
use crate::error::{BusError, io_err};
use crate::futex::{self, MAX_WAIT_ENTRIES, Sharing, Slept, WaitEntry};
use crate::spin::{self, SpinBudget, Spun};
use crate::termination;
use crate::topics::EVENT_PEER_DIED;

/// The wake-up end of a subscriber: its topic's doorbell and the last value it has seen.
#[derive(Debug)]
pub struct WakeSource {
    bell: Doorbell,
    run: RunBell,
    seen: Cell<u32>,
    /// The bell's value when the last drain began; one behind at first, so that the first
    /// look drains whatever was queued before it, whichever ring brought it.
    drained: Cell<u32>,
    /// Attached to a spinning wait set, which polls the queue and never reads the bell.
    polled: Cell<bool>,
}

impl WakeSource {
    /// The wake-up end for a subscriber of `topic`; what was published before counts as seen.
    pub(crate) fn new(config: &BusConfig, topic: &str) -> Result<Self, BusError> {
        let bell = Doorbell::open(config, topic)?;
        let now = bell.value();
        Ok(Self {
            bell,
            run: RunBell::open(config)?,
            seen: Cell::new(now),
            drained: Cell::new(now.wrapping_sub(1)),
            polled: Cell::new(false),
        })
    }

    /// Called by the subscriber before it takes its samples: every publish rung before this
    /// point is in the queue it is about to read, so it need not wake a later wait.
    /// A polled source skips it: reading the bell would pull its cache line from the
    /// publisher at every sample, and the publisher's next ring would pull it back. (If it is
    /// attached to a sleeping set later, `seen` is old and costs one early return.)
    pub(crate) fn mark_seen(&self) {
        if !self.polled.get() {
            let now = self.bell.value();
            self.seen.set(now);
            self.drained.set(now);
        }
    }

    /// True if a publisher rang since the last drain began, or if that cannot be told (no
    /// drain yet, or a polled source): only then can the queue hold a sample the last drain
    /// did not take, since publishers ring after the send. Independent of what a wait took.
    pub(crate) fn rang_since_drain(&self) -> bool {
        self.polled.get() || self.bell.value() != self.drained.get()
    }

    /// True if the bell rang at least `rings` times since it was last looked at.
    fn changed(&self, rings: u32) -> bool {
        bell::reached(self.bell.value(), self.seen.get().wrapping_add(rings))
    }

    /// Takes the news: true (and everything counts as seen) if the bell rang at least `rings`
    /// times since it was last looked at.
    fn take(&self, rings: u32) -> bool {
        let now = self.bell.value();
        let ready = bell::reached(now, self.seen.get().wrapping_add(rings));
        if ready {
            self.seen.set(now);
        }
        ready
    }
}

/// Something to sleep on: the subscribers of this crate.
pub trait Wakeup {
    /// The iceoryx2 listener of the subscriber's topic, where iceoryx2 reports dead peers.
    fn listener(&self) -> &Listener<ipc::Service>;
    /// The doorbell its publishers ring.
    fn wake_source(&self) -> &WakeSource;
    /// True if samples are queued (what [`WakeMode::Spin`] polls: the queue itself, so a
    /// spinning receiver and its publisher share no other cache line).
    fn has_samples(&self) -> bool;
}

/// How [`Waiter::wait_until`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Until {
    /// The condition holds.
    Done,
    /// Not within the timeout.
    TimedOut,
    /// A termination request arrived meanwhile (taken: the caller must end).
    Terminate,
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

/// How a [`Waiter`] waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WakeMode {
    /// Sleep on the doorbells at once.
    #[default]
    Blocking,
    /// Spin for a short, adaptive time if a spinning slot of the run is free, then sleep.
    Hybrid,
    /// Never sleep (measurements only: it burns a core).
    Spin,
}

/// A set of wake-up sources. Attach sources with [`WaitSet::attach`]; the resulting [`Waiter`]
/// borrows both, so a source cannot be dropped while attached.
#[derive(Debug)]
pub struct WaitSet {
    mode: WakeMode,
    /// Whether this set reports termination requests (and so consumes them).
    terminations: bool,
}

impl WaitSet {
    /// A new, empty wait set that sleeps ([`WakeMode::Blocking`]) and reports SIGTERM/SIGINT as
    /// [`Wake::Terminate`].
    pub fn new() -> Result<Self, BusError> {
        Self::with_mode(WakeMode::default())
    }

    /// A new, empty wait set that waits as `mode` says.
    pub fn with_mode(mode: WakeMode) -> Result<Self, BusError> {
        termination::install();
        Ok(Self {
            mode,
            terminations: true,
        })
    }

    /// A sleeping set for a helper thread: it never reports [`Wake::Terminate`], so the
    /// process's main wait, which would otherwise race it for the request, still sees it.
    pub fn for_helper() -> Result<Self, BusError> {
        termination::install();
        Ok(Self {
            mode: WakeMode::Blocking,
            terminations: false,
        })
    }

    /// How this set waits.
    pub fn mode(&self) -> WakeMode {
        self.mode
    }

    /// Attaches `sources` (at most 64); their order gives the bits of [`Wake::Ready`]. The
    /// waiter is also woken when dead peers were cleaned up (the run's alarm).
    pub fn attach<'w, 'a>(
        &'w self,
        sources: &[&'a dyn Wakeup],
    ) -> Result<Waiter<'w, 'a>, BusError> {
        self.attach_with(sources, true)
    }

    /// Like [`WaitSet::attach`], but the run's alarm does not wake the sleep: dead peers are
    /// reported at the next wake-up of a source or timeout instead. For a process whose next
    /// wake-up is never far (a robot, woken by every frame): each sleep then waits on one
    /// shared word fewer, whose futex bucket all its peers share.
    pub fn attach_unalarmed<'w, 'a>(
        &'w self,
        sources: &[&'a dyn Wakeup],
    ) -> Result<Waiter<'w, 'a>, BusError> {
        self.attach_with(sources, false)
    }

    fn attach_with<'w, 'a>(
        &'w self,
        sources: &[&'a dyn Wakeup],
        woken_by_alarm: bool,
    ) -> Result<Waiter<'w, 'a>, BusError> {
        if sources.len() > 64 || 2 * sources.len() + 2 > MAX_WAIT_ENTRIES {
            return Err(BusError::Config(format!(
                "{} wake-up sources, at most 64",
                sources.len()
            )));
        }
        for s in sources {
            s.wake_source().polled.set(self.mode == WakeMode::Spin);
        }
        let alarm_seen = Cell::new(sources.first().map_or(0, |s| {
            s.wake_source()
                .run
                .word()
                .load(std::sync::atomic::Ordering::SeqCst)
        }));
        Ok(Waiter {
            set: self,
            sources: sources.to_vec(),
            alarm_seen,
            woken_by_alarm,
            budget: Cell::new(SpinBudget::default()),
            words: Cell::new(Vec::with_capacity(sources.len())),
            entries: Cell::new(Vec::with_capacity(sources.len() + 2)),
        })
    }
}

/// Sources attached to a [`WaitSet`].
pub struct Waiter<'w, 'a> {
    set: &'w WaitSet,
    sources: Vec<&'a dyn Wakeup>,
    alarm_seen: Cell<u32>,
    /// Whether the sleep also waits on the run's alarm word.
    woken_by_alarm: bool,
    budget: Cell<SpinBudget>,
    /// Reused buffers of a sleep (the words it waits on, the `futex_waitv` entries): a wait
    /// allocates nothing.
    words: Cell<Vec<u32>>,
    entries: Cell<Vec<WaitEntry>>,
}

impl std::fmt::Debug for Waiter<'_, '_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Waiter")
            .field("sources", &self.sources.len())
            .field("mode", &self.set.mode)
            .finish()
    }
}

/// Points of the sleeping protocol, for tests that force an interleaving.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Step {
    /// Sources and signals were checked and found quiet.
    Checked,
    /// The waiter counts itself among the sleepers of every bell.
    Registered,
    /// The words were read a last time; next is the sleep.
    Rechecked,
}

impl Waiter<'_, '_> {
    /// Sleeps until a source fires, `timeout` passes or a termination signal arrives. The
    /// samples wait in the subscribers, to be taken with `drain`.
    pub fn wait(&self, timeout: Duration) -> Result<Wake, BusError> {
        self.wait_observed(timeout, 1, |_| {})
    }

    /// Like [`Waiter::wait`], but a source counts as ready only once it has at least `rings`
    /// new samples (publishes since its subscriber last drained), so a process that needs `n`
    /// answers is woken once, not `n` times. Publishers check the count, so the sleeper is not
    /// even scheduled before. Fewer than `rings` end in [`Wake::Timeout`] at the deadline.
    pub fn wait_for(&self, timeout: Duration, rings: u32) -> Result<Wake, BusError> {
        self.wait_observed(timeout, rings.max(1), |_| {})
    }

    /// Waits at most `timeout` until `done` holds; `done` runs after every wake-up (it takes
    /// what arrived and says whether that was enough). For a caller that already knows the
    /// condition does not hold yet.
    pub fn wait_until(
        &self,
        timeout: Duration,
        mut done: impl FnMut() -> Result<bool, BusError>,
    ) -> Result<Until, BusError> {
        let deadline = Deadline::after(timeout);
        loop {
            match self.wait(Duration::from_nanos(deadline.left_ns()))? {
                Wake::Ready { .. } => {
                    if done()? {
                        return Ok(Until::Done);
                    }
                }
                Wake::Timeout => return Ok(Until::TimedOut),
                Wake::Terminate => return Ok(Until::Terminate),
            }
        }
    }

    pub(crate) fn wait_observed(
        &self,
        timeout: Duration,
        rings: u32,
        mut at: impl FnMut(Step),
    ) -> Result<Wake, BusError> {
        let deadline = Deadline::after(timeout);
        if self.set.mode == WakeMode::Spin {
            return self.poll(deadline);
        }
        // Made just now: only a zero timeout has passed it before the first sleep.
        let mut looked = timeout.is_zero();
        let mut spun = false;
        loop {
            // The signal word first: a request that lands after the check changes it, and
            // the sleep below then does not begin.
            let signal_seen = termination::word().load(std::sync::atomic::Ordering::SeqCst);
            if self.set.terminations && termination::take() {
                return Ok(Wake::Terminate);
            }
            if let Some(wake) = self.take_ready(rings)? {
                return Ok(wake);
            }
            if std::mem::replace(&mut looked, true) && deadline.passed() {
                return self.timed_out();
            }
            if self.set.mode == WakeMode::Hybrid && !spun {
                spun = true;
                if self.spin_once(deadline, rings) {
                    continue;
                }
            }
            at(Step::Checked);
            self.register(rings);
            at(Step::Registered);
            // The last look: the words as they are now are what the sleep waits to change
            // (with a quorum they may have moved since `seen` without reaching it).
            if !self.recheck(rings) {
                self.unregister();
                continue;
            }
            at(Step::Rechecked);
            let slept = self.sleep(signal_seen, deadline.timespec());
            self.unregister();
            match slept? {
                Slept::Woken | Slept::TimedOut | Slept::Interrupted => {}
            }
        }
    }

    /// [`WakeMode::Spin`]: polls the queues themselves, never the bells (see
    /// [`WakeSource::mark_seen`]); signals and the run's alarm between rounds of polling.
    fn poll(&self, deadline: Deadline) -> Result<Wake, BusError> {
        loop {
            if self.set.terminations && termination::take() {
                return Ok(Wake::Terminate);
            }
            let (sources, peer_died) = self.take_alarm()?;
            if peer_died {
                return Ok(Wake::Ready { sources, peer_died });
            }
            if let Spun::Hit(_) = spin::spin_until(spin::MAX_SPIN_NS, || self.any_queued()) {
                return Ok(Wake::Ready {
                    sources: self.queued(),
                    peer_died: false,
                });
            }
            if deadline.passed() {
                return self.timed_out();
            }
        }
    }

    /// One adaptive spin; true if a source fired during it.
    fn spin_once(&self, deadline: Deadline, rings: u32) -> bool {
        let Some(first) = self.sources.first() else {
            return false;
        };
        let Some(_slot) = first.wake_source().run.try_spin(spin::spin_slots()) else {
            return false;
        };
        let mut budget = self.budget.get();
        let mut allowance = budget.allowance();
        allowance = allowance.min(deadline.left_ns());
        if allowance == 0 {
            self.budget.set(budget);
            return false;
        }
        let spun = spin::spin_until(allowance, || self.any_changed(rings));
        match spun {
            Spun::Hit(spent) => budget.hit(spent),
            Spun::Expired => budget.miss(),
            Spun::Preempted => budget.preempted(),
        }
        self.budget.set(budget);
        matches!(spun, Spun::Hit(_))
    }

    fn any_queued(&self) -> bool {
        self.sources.iter().any(|s| s.has_samples())
    }

    fn queued(&self) -> u64 {
        let mut sources = 0;
        for (k, s) in self.sources.iter().enumerate() {
            if s.has_samples() {
                sources |= 1 << k;
            }
        }
        sources
    }

    fn any_changed(&self, rings: u32) -> bool {
        self.sources.iter().any(|s| s.wake_source().changed(rings))
    }

    fn alarm_changed(&self) -> bool {
        self.sources.first().is_some_and(|s| {
            s.wake_source()
                .run
                .word()
                .load(std::sync::atomic::Ordering::SeqCst)
                != self.alarm_seen.get()
        })
    }

    /// Sources whose bell rang, and dead peers if the run's alarm rang.
    fn take_ready(&self, rings: u32) -> Result<Option<Wake>, BusError> {
        let mut sources = 0u64;
        for (k, s) in self.sources.iter().enumerate() {
            if s.wake_source().take(rings) {
                sources |= 1 << k;
            }
        }
        let (dead, peer_died) = self.take_alarm()?;
        sources |= dead;
        Ok((sources != 0 || peer_died).then_some(Wake::Ready { sources, peer_died }))
    }

    /// If the run's alarm rang: the sources on which iceoryx2 reported a dead peer.
    fn take_alarm(&self) -> Result<(u64, bool), BusError> {
        if !self.alarm_changed() {
            return Ok((0, false));
        }
        if let Some(first) = self.sources.first() {
            self.alarm_seen.set(
                first
                    .wake_source()
                    .run
                    .word()
                    .load(std::sync::atomic::Ordering::SeqCst),
            );
        }
        self.dead_peers()
    }

    /// Drains the iceoryx2 listeners, where iceoryx2 reports the peers it cleaned up. Only
    /// on an alarm or a timeout: it costs two system calls per source.
    fn dead_peers(&self) -> Result<(u64, bool), BusError> {
        let mut sources = 0u64;
        let mut died = false;
        for (k, s) in self.sources.iter().enumerate() {
            s.listener()
                .try_wait(|activation| {
                    if activation.id == EventId::new(EVENT_PEER_DIED) {
                        died = true;
                        sources |= 1 << k;
                    }
                })
                .map_err(|e| io_err("drain listener", e))?;
        }
        Ok((sources, died))
    }

    fn timed_out(&self) -> Result<Wake, BusError> {
        let (sources, peer_died) = self.dead_peers()?;
        Ok(if peer_died {
            Wake::Ready { sources, peer_died }
        } else {
            Wake::Timeout
        })
    }

    fn register(&self, rings: u32) {
        for s in &self.sources {
            let w = s.wake_source();
            w.bell.register(w.seen.get().wrapping_add(rings));
        }
        // Not on the run page: its alarm always wakes (it is rare), which spares every wait
        // two atomic operations on a cache line that all processes of the run share.
    }

    fn unregister(&self) {
        for s in &self.sources {
            s.wake_source().bell.unregister();
        }
    }

    /// Keeps the current word of every source for the sleep; false if one is ready or the
    /// alarm rang.
    fn recheck(&self, rings: u32) -> bool {
        let mut words = self.words.take();
        words.clear();
        let mut quiet = true;
        for s in &self.sources {
            let w = s.wake_source();
            let now = w.bell.value();
            if bell::reached(now, w.seen.get().wrapping_add(rings)) {
                quiet = false;
                break;
            }
            words.push(now);
        }
        self.words.set(words);
        quiet && !self.alarm_changed()
    }

    /// Sleeps on the words [`Waiter::recheck`] kept.
    fn sleep(&self, signal_seen: u32, deadline: Option<libc::timespec>) -> Result<Slept, BusError> {
        let words = self.words.take();
        let mut entries = self.entries.take();
        entries.clear();
        for (s, &now) in self.sources.iter().zip(words.iter()) {
            entries.push(WaitEntry::new(
                s.wake_source().bell.word(),
                now,
                Sharing::Processes,
            ));
        }
        if let Some(first) = self.sources.first().filter(|_| self.woken_by_alarm) {
            entries.push(WaitEntry::new(
                first.wake_source().run.word(),
                self.alarm_seen.get(),
                Sharing::Processes,
            ));
        }
        entries.push(WaitEntry::new(
            termination::word(),
            signal_seen,
            Sharing::Private,
        ));
        let slept = futex::waitv(&entries, deadline);
        self.words.set(words);
        self.entries.set(entries);
        slept
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use crate::liveness::{self, RunGuard};
    use crate::messages::{ReportKind, RobotReport};
    use crate::node::Bus;
    use crate::topics::ReportTopic;

    fn report() -> RobotReport {
        RobotReport {
            kind: ReportKind::TICK,
            ..Default::default()
        }
    }

    /// Publishes at every point of the waiter's protocol in turn (before the wait, after the
    /// quiet check, after registering, after the last re-read), in both sleeping modes: every
    /// schedule must end in Ready with the sample there. The schedule is forced, not raced.
    #[test]
    fn no_wake_up_is_lost_whatever_the_interleaving() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let bus = Bus::join(&config, "orchestrator").unwrap();
        let _services = bus.create_services().unwrap();
        let inbox = bus.subscriber::<ReportTopic>().unwrap();
        let mut outbox = bus.publisher::<ReportTopic>(1).unwrap();
        for mode in [WakeMode::Blocking, WakeMode::Hybrid] {
            let set = WaitSet::with_mode(mode).unwrap();
            let waiter = set.attach(&[&inbox]).unwrap();
            for round in 0..64u32 {
                let point = round % 4;
                if point == 0 {
                    outbox.send(report()).unwrap();
                }
                let mut sent = point == 0;
                let wake = waiter
                    .wait_observed(Duration::from_secs(600), 1, |step| {
                        let due = matches!(
                            (point, step),
                            (1, Step::Checked) | (2, Step::Registered) | (3, Step::Rechecked)
                        );
                        if due && !sent {
                            outbox.send(report()).unwrap();
                            sent = true;
                        }
                    })
                    .unwrap();
                assert!(wake.is_ready(0), "round {round}, point {point}: {wake:?}");
                assert_eq!(inbox.drain(|_| {}).unwrap(), 1, "round {round}");
            }
        }
    }

    /// The lockstep pattern: a waiter that needs three answers is Ready only with all three,
    /// whichever protocol step the last one lands at.
    #[test]
    fn a_quorum_wait_needs_every_answer() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 4).unwrap();
        let bus = Bus::join(&config, "orchestrator").unwrap();
        let _services = bus.create_services().unwrap();
        let inbox = bus.subscriber::<ReportTopic>().unwrap();
        let mut robots: Vec<_> = (0..3)
            .map(|id| bus.publisher::<ReportTopic>(id).unwrap())
            .collect();
        let set = WaitSet::new().unwrap();
        let waiter = set.attach(&[&inbox]).unwrap();
        for point in 0..4u32 {
            robots[0].send(report()).unwrap();
            robots[1].send(report()).unwrap();
            assert_eq!(waiter.wait_for(Duration::ZERO, 3).unwrap(), Wake::Timeout);
            let mut last = Some(&mut robots[2]);
            if point == 0 {
                last.take().unwrap().send(report()).unwrap();
            }
            let wake = waiter
                .wait_observed(Duration::from_secs(600), 3, |step| {
                    let due = matches!(
                        (point, step),
                        (1, Step::Checked) | (2, Step::Registered) | (3, Step::Rechecked)
                    );
                    if due && let Some(p) = last.take() {
                        p.send(report()).unwrap();
                    }
                })
                .unwrap();
            assert!(wake.is_ready(0), "point {point}: {wake:?}");
            assert_eq!(inbox.drain(|_| {}).unwrap(), 3);
        }
        // Two of three answers in: the waiter sleeps until its deadline instead of looping
        // on the word that moved (it sleeps on the word's current value, not the seen one).
        robots[0].send(report()).unwrap();
        robots[1].send(report()).unwrap();
        let mut looks = 0;
        let wake = waiter
            .wait_observed(Duration::from_millis(20), 3, |step| {
                if step == Step::Rechecked {
                    looks += 1;
                }
            })
            .unwrap();
        assert_eq!(wake, Wake::Timeout);
        assert!(looks <= 3, "{looks} sleeps in one wait");
    }

    #[test]
    fn a_drained_sample_does_not_wake_again_and_the_timeout_holds() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let bus = Bus::join(&config, "orchestrator").unwrap();
        let _services = bus.create_services().unwrap();
        let inbox = bus.subscriber::<ReportTopic>().unwrap();
        let mut outbox = bus.publisher::<ReportTopic>(1).unwrap();
        let set = WaitSet::new().unwrap();
        let waiter = set.attach(&[&inbox]).unwrap();
        outbox.send(report()).unwrap();
        assert_eq!(inbox.drain(|_| {}).unwrap(), 1);
        assert_eq!(
            waiter.wait(Duration::from_millis(2)).unwrap(),
            Wake::Timeout
        );
        assert_eq!(waiter.wait(Duration::ZERO).unwrap(), Wake::Timeout);
    }

    /// A spinning set finds samples in the queue without looking at the doorbell and times
    /// out on an empty queue; a sleeping set attached afterwards still wakes for new samples
    /// (at most one early return for what the spinning set took) and then times out again.
    #[test]
    fn a_spinning_waiter_polls_the_queue_and_a_later_sleeper_still_wakes() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let bus = Bus::join(&config, "orchestrator").unwrap();
        let _services = bus.create_services().unwrap();
        let inbox = bus.subscriber::<ReportTopic>().unwrap();
        let mut outbox = bus.publisher::<ReportTopic>(1).unwrap();
        let ready = Wake::Ready {
            sources: 1,
            peer_died: false,
        };
        let spin = WaitSet::with_mode(WakeMode::Spin).unwrap();
        let spinner = spin.attach(&[&inbox]).unwrap();
        assert_eq!(
            spinner.wait(Duration::from_millis(1)).unwrap(),
            Wake::Timeout
        );
        for _ in 0..3 {
            outbox.send(report()).unwrap();
            assert_eq!(spinner.wait(Duration::from_secs(600)).unwrap(), ready);
            assert_eq!(inbox.drain(|_| {}).unwrap(), 1);
        }
        assert_eq!(
            spinner.wait(Duration::from_millis(1)).unwrap(),
            Wake::Timeout
        );
        drop(spinner);

        let sleep = WaitSet::new().unwrap();
        let sleeper = sleep.attach(&[&inbox]).unwrap();
        outbox.send(report()).unwrap();
        assert_eq!(sleeper.wait(Duration::from_secs(600)).unwrap(), ready);
        assert_eq!(inbox.drain(|_| {}).unwrap(), 1);
        assert_eq!(
            sleeper.wait(Duration::from_millis(1)).unwrap(),
            Wake::Timeout
        );
        outbox.send(report()).unwrap();
        assert_eq!(sleeper.wait(Duration::from_secs(600)).unwrap(), ready);
        assert_eq!(inbox.drain(|_| {}).unwrap(), 1);
    }

    #[test]
    fn a_peer_death_alarm_wakes_the_waiter() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let bus = Bus::join(&config, "orchestrator").unwrap();
        let _services = bus.create_services().unwrap();
        let inbox = bus.subscriber::<ReportTopic>().unwrap();
        let set = WaitSet::new().unwrap();
        let waiter = set.attach(&[&inbox]).unwrap();
        // Nobody died, so the listeners report nothing: the alarm is taken and the wait goes
        // on to its timeout.
        bell::announce_peer_death(&config).unwrap();
        assert!(waiter.alarm_changed());
        assert_eq!(
            waiter.wait(Duration::from_millis(1)).unwrap(),
            Wake::Timeout
        );
        assert!(!waiter.alarm_changed());
    }

    /// A peer that dies: its node is swept, iceoryx2 tells the listeners, the alarm wakes the
    /// sleeping waiter, and the wake-up says a peer died.
    #[test]
    fn a_dead_peer_is_reported() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 4).unwrap();
        let bus = Bus::join(&config, "orchestrator").unwrap();
        let _services = bus.create_services().unwrap();
        let inbox = bus.subscriber::<ReportTopic>().unwrap();
        let set = WaitSet::new().unwrap();
        let waiter = set.attach(&[&inbox]).unwrap();
        let mut child = crate::testing::child(
            "waiter::tests::dead_peer_child",
            &config,
            &[("BUS_DEAD_PEER", config.to_args().join("\u{1f}"))],
        );
        child.kill().unwrap();
        child.wait().unwrap();
        let dead = liveness::sweep_dead_nodes(&bus).unwrap();
        assert_eq!(dead.len(), 1, "{dead:?}");
        bell::announce_peer_death(&config).unwrap();
        let wake = waiter.wait(Duration::from_secs(600)).unwrap();
        assert_eq!(
            wake,
            Wake::Ready {
                sources: 1,
                peer_died: true
            }
        );
    }

    #[test]
    #[ignore = "the peer of a_dead_peer_is_reported; killed by it"]
    fn dead_peer_child() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            bus: BusConfig,
        }
        let raw = std::env::var("BUS_DEAD_PEER").unwrap();
        let argv = std::iter::once("peer".to_string()).chain(raw.split('\u{1f}').map(String::from));
        let cli = Cli::try_parse_from(argv).unwrap();
        let bus = Bus::join(&cli.bus, "robot-1").unwrap();
        let _outbox = bus.publisher::<ReportTopic>(1).unwrap();
        // Until the parent kills this process.
        crate::testing::ready_then_wait();
    }

    /// Run by itself in a child process (see `termination_ends_a_wait`): raises SIGTERM.
    #[test]
    #[ignore = "raises SIGTERM in its own process; run through termination_ends_a_wait"]
    fn termination_child() {
        let (config, _guard) = RunGuard::unique(&std::env::temp_dir(), 2).unwrap();
        let bus = Bus::join(&config, "robot-0").unwrap();
        let _services = bus.create_services().unwrap();
        let inbox = bus.subscriber::<ReportTopic>().unwrap();
        let set = WaitSet::new().unwrap();
        let waiter = set.attach(&[&inbox]).unwrap();
        // Delivered before the wait: the request is kept and ends the wait at once.
        // SAFETY: raising a signal whose handler this module installed.
        assert_eq!(unsafe { libc::raise(libc::SIGTERM) }, 0);
        assert_eq!(
            waiter.wait(Duration::from_secs(600)).unwrap(),
            Wake::Terminate
        );
        // Delivered while another thread sleeps: the handler's word ends the sleep.
        std::thread::scope(|s| {
            let sleeper = s.spawn(|| {
                let set = WaitSet::new().unwrap();
                let inbox = bus.subscriber::<ReportTopic>().unwrap();
                let waiter = set.attach(&[&inbox]).unwrap();
                waiter.wait(Duration::from_secs(600)).unwrap()
            });
            // SAFETY: as above; the signal goes to the process, whichever thread runs it.
            assert_eq!(unsafe { libc::kill(libc::getpid(), libc::SIGTERM) }, 0);
            assert_eq!(sleeper.join().unwrap(), Wake::Terminate);
        });
    }

    #[test]
    fn termination_ends_a_wait() {
        let exe = std::env::current_exe().unwrap();
        let out = std::process::Command::new(exe)
            .args([
                "--exact",
                "waiter::tests::termination_child",
                "--ignored",
                "--test-threads=1",
            ])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{text}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.contains("1 passed"), "{text}");
    }
}

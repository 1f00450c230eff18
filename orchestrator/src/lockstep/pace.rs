//! The realtime clock's schedule: tick `k` is due at `t0 + k·dt` of wall time.
//!
//! Due times are absolute, so the time a tick takes beyond its work (the sleep's overshoot, a
//! slow step) does not add up from tick to tick: the clock keeps `1/dt` ticks per second as
//! long as the machine keeps up. A tick that starts a whole period or more behind its due time
//! does not try to catch up with a burst of ticks (robots would see frames faster than `dt`):
//! the schedule slips to now and the slip is counted.
//!
//! Pure logic on instants: the lockstep feeds it the clock, so every rule is tested without
//! processes.

use std::time::{Duration, Instant};

use crate::report::Latency;

/// The schedule of a realtime run.
#[derive(Debug)]
pub(crate) struct Pacer {
    period: Duration,
    /// When the current (or next) tick is due.
    due: Instant,
    /// How late each tick started against its due time.
    pub lag: Latency,
    /// Ticks whose work ended after the next tick was due.
    pub late: u64,
    /// Times the schedule slipped (a tick started a period or more behind).
    pub slips: u64,
}

impl Pacer {
    /// A schedule whose first tick is due at `start`.
    pub(crate) fn new(start: Instant, period: Duration) -> Self {
        Self {
            period,
            due: start,
            lag: Latency::new(),
            late: 0,
            slips: 0,
        }
    }

    /// A tick begins at `now`. Returns when it was due (its period counts from there).
    pub(crate) fn begin(&mut self, now: Instant) -> Instant {
        let lag = now.saturating_duration_since(self.due);
        if lag >= self.period {
            self.slips += 1;
            self.due = now;
        }
        self.lag.record(lag);
        self.due
    }

    /// The tick that began last ended its work at `now`. Returns when the next one is due.
    pub(crate) fn end(&mut self, now: Instant) -> Instant {
        self.due += self.period;
        if now > self.due {
            self.late += 1;
        }
        self.due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn due_times_are_absolute_so_overshoot_does_not_add_up() {
        let t0 = Instant::now();
        let mut pacer = Pacer::new(t0, ms(2));
        // Every tick starts 0.3 ms after its due time (a sleep's overshoot).
        for k in 0..100u32 {
            let due = t0 + ms(2) * k;
            assert_eq!(pacer.begin(due + Duration::from_micros(300)), due);
            assert_eq!(pacer.end(due + ms(1)), due + ms(2));
        }
        assert_eq!((pacer.late, pacer.slips), (0, 0));
        assert_eq!(pacer.lag.len(), 100);
    }

    #[test]
    fn a_tick_that_overruns_its_period_is_late_and_the_next_catches_up() {
        let t0 = Instant::now();
        let mut pacer = Pacer::new(t0, ms(2));
        pacer.begin(t0);
        // Its work ends 1 ms after the next tick was due.
        assert_eq!(pacer.end(t0 + ms(3)), t0 + ms(2));
        assert_eq!(pacer.late, 1);
        // Less than a period behind: the schedule holds.
        assert_eq!(pacer.begin(t0 + ms(3)), t0 + ms(2));
        assert_eq!(
            pacer.end(t0 + ms(3) + Duration::from_micros(500)),
            t0 + ms(4)
        );
        assert_eq!((pacer.late, pacer.slips), (1, 0));
    }

    #[test]
    fn a_tick_a_whole_period_behind_slips_the_schedule() {
        let t0 = Instant::now();
        let mut pacer = Pacer::new(t0, ms(2));
        pacer.begin(t0);
        pacer.end(t0 + ms(7));
        // Due at 2 ms, starts at 7 ms: no burst of three ticks, the schedule restarts at 7 ms.
        assert_eq!(pacer.begin(t0 + ms(7)), t0 + ms(7));
        assert_eq!(pacer.slips, 1);
        assert_eq!(pacer.end(t0 + ms(8)), t0 + ms(9));
        assert_eq!(pacer.late, 1);
    }
}

//! Clocks of two hosts. `CLOCK_MONOTONIC` counts from each machine's boot, so a stamp made on
//! one host means nothing on another until it is shifted by the offset between the two.
//!
//! The orchestrator reads a host's clock a few times before it joins it (a query and its
//! reply) and keeps the reading with the shortest round trip: the host's reading was taken
//! somewhere inside it, so the estimate is off by at most half that round trip (tens of
//! microseconds on a LAN). On one machine the offset is that error around zero.

use bus::{AssignmentHeader, FrameHeader, RobotReport, WorldMap};

/// Host clock minus orchestrator clock, nanoseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Offset(pub i64);

impl Offset {
    /// The estimate from one reading: sent at `t0` and answered at `t2` (orchestrator clock),
    /// read as `host_ns` on the host. Returns the estimate and the round trip.
    pub fn from_reading(t0: u64, host_ns: u64, t2: u64) -> (Self, u64) {
        let mid = (t0 as i128 + t2 as i128) / 2;
        (Self((host_ns as i128 - mid) as i64), t2.saturating_sub(t0))
    }

    /// An orchestrator stamp as the host's clock reads it.
    pub fn to_host(self, orchestrator_ns: u64) -> u64 {
        shift(orchestrator_ns, self.0)
    }

    /// A host stamp as the orchestrator's clock reads it.
    pub fn to_orchestrator(self, host_ns: u64) -> u64 {
        shift(host_ns, self.0.saturating_neg())
    }
}

fn shift(ns: u64, by: i64) -> u64 {
    // 0 means "no stamp" in some fields; it stays 0.
    if ns == 0 {
        0
    } else {
        (ns as i128 + by as i128).clamp(1, u64::MAX as i128) as u64
    }
}

/// Stamps of a sample shifted to the receiving host's clock: the send time, and the detection
/// times an assignment carries (a robot's control latency is now minus detection).
pub trait Restamp {
    /// Shifts every clock reading in `self` with `to`.
    fn restamp(&mut self, to: impl Fn(u64) -> u64);
}

impl Restamp for WorldMap {
    fn restamp(&mut self, to: impl Fn(u64) -> u64) {
        self.meta.sent_ns = to(self.meta.sent_ns);
    }
}

impl Restamp for FrameHeader {
    fn restamp(&mut self, to: impl Fn(u64) -> u64) {
        self.meta.sent_ns = to(self.meta.sent_ns);
    }
}

impl Restamp for AssignmentHeader {
    fn restamp(&mut self, to: impl Fn(u64) -> u64) {
        self.meta.sent_ns = to(self.meta.sent_ns);
        for goal in self.goals.iter_mut() {
            goal.detected_ns = to(goal.detected_ns);
        }
    }
}

impl Restamp for RobotReport {
    fn restamp(&mut self, to: impl Fn(u64) -> u64) {
        self.meta.sent_ns = to(self.meta.sent_ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_shift_both_ways() {
        // Host clock 1 s ahead; the reading sits in the middle of a 40 µs round trip.
        let (o, rtt) = Offset::from_reading(10_000, 1_000_030_000, 50_000);
        assert_eq!((o, rtt), (Offset(1_000_000_000), 40_000));
        assert_eq!(o.to_host(5), 1_000_000_005);
        assert_eq!(o.to_orchestrator(o.to_host(77)), 77);
        assert_eq!(o.to_host(0), 0);
        assert_eq!(Offset(-50).to_host(10), 1);
    }
}

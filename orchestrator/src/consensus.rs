//! Watching a CBBA run from outside: the orchestrator reads every robot's bids (it decides
//! nothing with them) and measures conflicts at each tick's end, rounds to agreement and to a
//! conflict-free allocation after every change, and what the messages cost.

use std::collections::BTreeSet;
use std::time::Instant;

use cbba::robot::Heard;
use cbba::{Audit, audit};
use nav::{Point, distance};
use serde::{Deserialize, Serialize};

use crate::report::Percentiles;

/// The `cbba` section of `report.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CbbaSummary {
    /// `--comm-range`, metres; `None`: unlimited.
    pub comm_range_m: Option<f64>,
    /// Changes seen: a fire appeared in or left the robots' goal lists, or a robot stopped
    /// bidding (died) or could no longer act (drained).
    pub changes: usize,
    /// Changes not followed by agreement before the run ended.
    pub unresolved: usize,
    /// Rounds (one per tick) from a change until every robot agreed on every winner.
    pub rounds_p50: Option<f64>,
    /// 99th percentile of the same.
    pub rounds_p99: Option<f64>,
    /// Maximum of the same.
    pub rounds_max: Option<f64>,
    /// Rounds from a change until no slot task was held by two robots.
    pub conflict_free_rounds_p50: Option<f64>,
    /// 99th percentile of the same.
    pub conflict_free_rounds_p99: Option<f64>,
    /// Wall time from the start of a change's tick to the end of the first conflict-free
    /// tick after it, milliseconds.
    pub conflict_free_ms: Percentiles,
    /// Bids messages sent.
    pub messages: u64,
    /// Messages sent per robot that bid, per tick.
    pub messages_per_robot_tick: f64,
    /// Neighbours' messages a robot used per tick (its audible neighbours).
    pub heard_per_robot_tick: f64,
    /// Valid bytes of a message (header up to its last task, and the timestamps), mean.
    pub bytes_per_message: f64,
    /// Ticks that ended with a conflict.
    pub ticks_with_conflicts: u32,
    /// Most conflicts at a tick's end.
    pub conflicts_max: u32,
    /// Conflicts (slot tasks held by two or more robots) at each tick's end.
    pub conflicts: Vec<u32>,
}

/// A change waiting for agreement.
#[derive(Debug, Clone, Copy)]
struct Change {
    tick: u32,
    started: Instant,
    conflict_free: bool,
}

/// Collects the measures tick by tick.
#[derive(Debug, Default)]
pub(crate) struct ConsensusWatch {
    comm_range: Option<f64>,
    open: Vec<Change>,
    changes: usize,
    rounds: Vec<f64>,
    conflict_free_rounds: Vec<f64>,
    conflict_free_ms: crate::report::Latency,
    messages: u64,
    robot_ticks: u64,
    heard: u64,
    bytes: u64,
    conflicts: Vec<u32>,
    fires: BTreeSet<u32>,
    able: BTreeSet<u32>,
}

impl ConsensusWatch {
    pub(crate) fn new(comm_range: Option<f64>) -> Self {
        Self {
            comm_range,
            ..Self::default()
        }
    }

    /// The bids of tick `tick` (`heard`, one per robot that bid), `able` the robots alive and
    /// not drained, `parts` the groups of robots that can hear each other (directly or over
    /// hops); `started` is when the tick began.
    pub(crate) fn observe(
        &mut self,
        tick: u32,
        heard: &[Heard],
        able: BTreeSet<u32>,
        parts: &[Vec<u32>],
        started: Instant,
    ) {
        self.messages += heard.len() as u64;
        self.robot_ticks += heard.len() as u64;
        self.heard += heard.iter().map(|h| u64::from(h.neighbours)).sum::<u64>();
        self.bytes += heard.iter().map(|h| h.bytes as u64).sum::<u64>();
        let fires: BTreeSet<u32> = heard
            .iter()
            .flat_map(|h| h.fires.iter().filter(|f| !f.out).map(|f| f.id))
            .collect();
        if fires != self.fires || able != self.able {
            self.changes += 1;
            self.open.push(Change {
                tick,
                started,
                conflict_free: false,
            });
            self.fires = fires;
            self.able = able;
        }
        let all = claims_audit(heard.iter());
        let conflicts = all.conflicts as u32;
        self.conflicts.push(conflicts);
        let agreed = conflicts == 0
            && parts
                .iter()
                .all(|part| claims_audit(heard.iter().filter(|h| part.contains(&h.sender))).agreed);
        let now = Instant::now();
        for c in &mut self.open {
            if conflicts == 0 && !c.conflict_free {
                c.conflict_free = true;
                self.conflict_free_rounds.push(f64::from(tick - c.tick));
                self.conflict_free_ms.record(now - c.started);
            }
        }
        if agreed {
            for c in self.open.drain(..) {
                self.rounds.push(f64::from(tick - c.tick));
            }
        }
    }

    pub(crate) fn summary(&self) -> CbbaSummary {
        CbbaSummary {
            comm_range_m: self.comm_range,
            changes: self.changes,
            unresolved: self.open.len(),
            rounds_p50: quantile(&self.rounds, 0.5),
            rounds_p99: quantile(&self.rounds, 0.99),
            rounds_max: quantile(&self.rounds, 1.0),
            conflict_free_rounds_p50: quantile(&self.conflict_free_rounds, 0.5),
            conflict_free_rounds_p99: quantile(&self.conflict_free_rounds, 0.99),
            conflict_free_ms: self.conflict_free_ms.percentiles(),
            messages: self.messages,
            messages_per_robot_tick: ratio(self.messages, self.robot_ticks),
            heard_per_robot_tick: ratio(self.heard, self.robot_ticks),
            bytes_per_message: ratio(self.bytes, self.messages),
            ticks_with_conflicts: self.conflicts.iter().filter(|&&c| c > 0).count() as u32,
            conflicts_max: self.conflicts.iter().copied().max().unwrap_or(0),
            conflicts: self.conflicts.clone(),
        }
    }
}

fn claims_audit<'a>(heard: impl Iterator<Item = &'a Heard>) -> Audit {
    audit(heard.map(|h| (h.sender, h.tasks.iter().copied())))
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

/// The `q` quantile of `values` (nearest rank), `None` if empty.
fn quantile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    Some(sorted[rank - 1])
}

/// Groups of robots that hear each other, over hops: the connected parts of the graph of
/// `positions` (robot id, position) under `range` (`None`: one part).
pub(crate) fn parts(positions: &[(u32, Point)], range: Option<f64>) -> Vec<Vec<u32>> {
    let Some(range) = range else {
        return vec![positions.iter().map(|(id, _)| *id).collect()];
    };
    let n = positions.len();
    let mut part = vec![usize::MAX; n];
    let mut parts: Vec<Vec<u32>> = Vec::new();
    for start in 0..n {
        if part[start] != usize::MAX {
            continue;
        }
        let id = parts.len();
        part[start] = id;
        let mut members = vec![start];
        let mut next = 0;
        while next < members.len() {
            let (_, a) = positions[members[next]];
            next += 1;
            for (j, (_, b)) in positions.iter().enumerate() {
                if part[j] == usize::MAX && distance(a, *b) <= range {
                    part[j] = id;
                    members.push(j);
                }
            }
        }
        parts.push(members.iter().map(|&i| positions[i].0).collect());
    }
    parts
}

#[cfg(test)]
mod tests {
    use super::*;
    use cbba::{Claim, Task};

    fn heard(sender: u32, tasks: &[(u32, Option<u32>)]) -> Heard {
        Heard {
            sender,
            tick: 0,
            fires: Vec::new(),
            tasks: tasks
                .iter()
                .map(|&(goal, winner)| {
                    (
                        Task::new(goal, 0),
                        Claim {
                            bid: winner.map_or(0.0, |_| 0.5),
                            winner,
                        },
                    )
                })
                .collect(),
            stamps: Vec::new(),
            neighbours: 1,
            kind: 0,
            outcomes: Vec::new(),
            bytes: 100,
        }
    }

    #[test]
    fn a_change_counts_rounds_until_agreement() {
        let mut w = ConsensusWatch::new(None);
        let t0 = Instant::now();
        let able: BTreeSet<u32> = [0, 1].into();
        let part = vec![vec![0, 1]];
        // Tick 0: both claim task 7 (a conflict).
        w.observe(
            0,
            &[heard(0, &[(7, Some(0))]), heard(1, &[(7, Some(1))])],
            able.clone(),
            &part,
            t0,
        );
        // Tick 1: robot 1 gave in but still believes nobody holds it.
        w.observe(
            1,
            &[heard(0, &[(7, Some(0))]), heard(1, &[(7, None)])],
            able.clone(),
            &part,
            t0,
        );
        // Tick 2: agreement.
        w.observe(
            2,
            &[heard(0, &[(7, Some(0))]), heard(1, &[(7, Some(0))])],
            able,
            &part,
            t0,
        );
        let s = w.summary();
        assert_eq!(s.changes, 1);
        assert_eq!(s.unresolved, 0);
        assert_eq!(s.rounds_p50, Some(2.0));
        assert_eq!(s.conflict_free_rounds_p50, Some(1.0));
        assert_eq!(s.conflicts, vec![1, 0, 0]);
        assert_eq!(s.ticks_with_conflicts, 1);
        assert_eq!(s.messages, 6);
        assert_eq!(s.messages_per_robot_tick, 1.0);
        assert_eq!(s.bytes_per_message, 100.0);
    }

    #[test]
    fn a_death_is_a_change_and_an_unagreed_one_stays_open() {
        let mut w = ConsensusWatch::new(None);
        let t0 = Instant::now();
        let part = vec![vec![0, 1]];
        w.observe(
            0,
            &[heard(0, &[(7, Some(0))]), heard(1, &[(7, Some(0))])],
            [0, 1].into(),
            &part,
            t0,
        );
        w.observe(1, &[heard(1, &[(7, Some(0))])], [1].into(), &[vec![1]], t0);
        let s = w.summary();
        assert_eq!(s.changes, 2);
        // Robot 1 still believes the dead robot 0 holds task 7: no agreement yet.
        assert_eq!(s.unresolved, 1);
        assert_eq!(s.rounds_p50, Some(0.0));
    }

    #[test]
    fn parts_follow_the_range_over_hops() {
        let at = [
            (0, Point::new(0.0, 0.0)),
            (1, Point::new(10.0, 0.0)),
            (2, Point::new(20.0, 0.0)),
            (3, Point::new(50.0, 0.0)),
        ];
        assert_eq!(parts(&at, Some(12.0)), vec![vec![0, 1, 2], vec![3]]);
        assert_eq!(parts(&at, None), vec![vec![0, 1, 2, 3]]);
    }
}

//! Maximum marginal return, budget-aware. Lazy evaluation is exact here because a goal's
//! marginal gains only fall as robots join it (the objective is submodular per goal).

use crate::model::{Evaluator, Problem};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// How candidate (robot, goal) pairs are ranked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Rank {
    /// Marginal gain.
    Gain,
    /// Marginal gain per unit cost (zero-cost pairs first, by gain).
    Ratio,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    free: bool,
    key: f64,
    robot: u32,
    goal: u32,
    stamp: u32,
}

impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        self.free
            .cmp(&other.free)
            .then(self.key.total_cmp(&other.key))
            // Deterministic tie-break: lower robot, then lower goal first.
            .then(other.robot.cmp(&self.robot))
            .then(other.goal.cmp(&self.goal))
    }
}

/// Marginal gains below this are not worth a robot.
const MIN_GAIN: f64 = 1e-12;

fn best_entry(ev: &Evaluator<'_>, i: usize, rank: Rank, stamps: &[u32]) -> Option<Entry> {
    let pb = ev.problem();
    let costs = pb.cost_row(i);
    let mut best: Option<Entry> = None;
    for &j in pb.candidates(i) {
        let jj = j as usize;
        if ev.count(jj) >= pb.capacity(jj) || !ev.budget_allows(costs[jj]) {
            continue;
        }
        let gain = ev.gain_of_joining(i, jj);
        if gain <= MIN_GAIN {
            continue;
        }
        let (free, key) = match rank {
            Rank::Gain => (false, gain),
            Rank::Ratio if costs[jj] <= 1e-12 => (true, gain),
            Rank::Ratio => (false, gain / costs[jj]),
        };
        let e = Entry {
            free,
            key,
            robot: i as u32,
            goal: j,
            stamp: stamps[jj],
        };
        if best.is_none_or(|b| e > b) {
            best = Some(e);
        }
    }
    best
}

/// Assigns idle robots greedily until nothing with a positive gain fits. Returns the number of
/// robots assigned.
pub(crate) fn fill(ev: &mut Evaluator<'_>, rank: Rank) -> u64 {
    let pb = ev.problem();
    let mut stamps = vec![0u32; pb.goals()];
    let mut heap = BinaryHeap::with_capacity(pb.robots());
    for i in 0..pb.robots() {
        if ev.goal_of(i).is_none()
            && let Some(e) = best_entry(ev, i, rank, &stamps)
        {
            heap.push(e);
        }
    }
    let mut picks = 0;
    while let Some(e) = heap.pop() {
        let i = e.robot as usize;
        let j = e.goal as usize;
        if ev.goal_of(i).is_some() {
            continue;
        }
        let cost = pb.cost(i, j);
        if e.stamp != stamps[j] || ev.count(j) >= pb.capacity(j) || !ev.budget_allows(cost) {
            if let Some(e) = best_entry(ev, i, rank, &stamps) {
                heap.push(e);
            }
            continue;
        }
        ev.apply_move(i, Some(j));
        stamps[j] = stamps[j].wrapping_add(1);
        picks += 1;
    }
    picks
}

/// The better of gain-ranked and (with a budget) ratio-ranked greedy, from all idle.
pub(crate) fn best_greedy(pb: &Problem) -> (Evaluator<'_>, u64) {
    let mut by_gain = Evaluator::new(pb);
    let mut picks = fill(&mut by_gain, Rank::Gain);
    if pb.budget().is_none() {
        return (by_gain, picks);
    }
    let mut by_ratio = Evaluator::new(pb);
    picks += fill(&mut by_ratio, Rank::Ratio);
    if by_ratio.value() >= by_gain.value() {
        (by_ratio, picks)
    } else {
        (by_gain, picks)
    }
}

/// Greedy assignment of `problem` (goal index per robot, `None` = idle).
pub fn greedy(problem: &Problem) -> Vec<Option<usize>> {
    best_greedy(problem).0.assignment()
}

//! Maximum marginal return, budget-aware. Lazy evaluation is exact here because a goal's
//! marginal gains only fall as robots join it (the objective is submodular per goal).

use crate::model::{Evaluator, ObjectiveKind, Problem};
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

/// Ranking key of pair (i, j) now, if it is worth anything and fits.
fn entry(ev: &Evaluator<'_>, i: usize, j: usize, rank: Rank, stamp: u32) -> Option<Entry> {
    let pb = ev.problem();
    let cost = pb.cost(i, j);
    if ev.count(j) >= pb.capacity(j) || !ev.budget_allows(cost) {
        return None;
    }
    let gain = ev.gain_of_joining(i, j);
    if gain <= MIN_GAIN {
        return None;
    }
    let (free, key) = match rank {
        Rank::Gain => (false, gain),
        Rank::Ratio if cost <= 1e-12 => (true, gain),
        Rank::Ratio => (false, gain / cost),
    };
    Some(Entry {
        free,
        key,
        robot: i as u32,
        goal: j as u32,
        stamp,
    })
}

/// Assigns idle robots greedily until nothing with a positive gain fits. Returns the number of
/// robots assigned.
///
/// Small refills keep one heap entry per idle robot (its best goal); large ones one entry per
/// (robot, goal) pair, so that a goal's change only re-ranks the pairs that reach the top
/// instead of whole robot rows (identical robots would otherwise make it quadratic).
pub(crate) fn fill(ev: &mut Evaluator<'_>, rank: Rank) -> u64 {
    let pb = ev.problem();
    let idle = (0..pb.robots())
        .filter(|&i| ev.goal_of(i).is_none())
        .count();
    if idle <= 64 {
        return fill_by_robot(ev, rank);
    }
    if pb.objective_kind() == ObjectiveKind::Saturating || rank == Rank::Gain {
        return fill_by_goal(ev, rank);
    }
    let mut stamps = vec![0u32; pb.goals()];
    let mut entries = Vec::new();
    for i in 0..pb.robots() {
        if ev.goal_of(i).is_none() {
            for &j in pb.candidates(i) {
                if let Some(e) = entry(ev, i, j as usize, rank, 0) {
                    entries.push(e);
                }
            }
        }
    }
    let mut heap = BinaryHeap::from(entries);
    let mut picks = 0;
    while let Some(e) = heap.pop() {
        let i = e.robot as usize;
        let j = e.goal as usize;
        if ev.goal_of(i).is_some() {
            continue;
        }
        if e.stamp != stamps[j] {
            // Gains only fall, so the stale key was an upper bound: re-rank and push back.
            if let Some(e) = entry(ev, i, j, rank, stamps[j]) {
                heap.push(e);
            }
            continue;
        }
        if ev.count(j) >= pb.capacity(j) || !ev.budget_allows(pb.cost(i, j)) {
            continue;
        }
        ev.apply_move(i, Some(j));
        stamps[j] = stamps[j].wrapping_add(1);
        picks += 1;
    }
    picks
}

/// Static order of the robots for one goal. A goal's gain for robot i is `w_j S_j e_ij`
/// (saturating) or `w_j (min(1, A_j + e_ij) - min(1, A_j))` (additive): both rise with `e_ij` at
/// any state, and for the saturating objective the gain per cost is `w_j S_j e_ij / c_ij`, so
/// each goal can rank its robots once.
fn static_key(pb: &Problem, i: usize, j: usize, rank: Rank) -> (bool, f64) {
    let e = pb.e(i, j);
    let c = pb.cost(i, j);
    match rank {
        Rank::Gain => (false, e),
        Rank::Ratio if c <= 1e-12 => (true, e),
        Rank::Ratio => (false, e / c),
    }
}

/// Per goal, the robots that have it as a candidate, best first by [`static_key`] (ties by
/// robot index): a total order, so the idle robots keep in it the order a sort of them alone
/// would give. Built once per problem and ranking.
pub(crate) fn goal_orders(pb: &Problem, rank: Rank) -> &[Vec<u32>] {
    let slot = match rank {
        Rank::Gain => 0,
        Rank::Ratio => 1,
    };
    pb.orders.0[slot].get_or_init(|| {
        let mut lists: Vec<Vec<(bool, f64, u32)>> = vec![Vec::new(); pb.goals()];
        for i in 0..pb.robots() {
            for &j in pb.candidates(i) {
                let (free, key) = static_key(pb, i, j as usize, rank);
                lists[j as usize].push((free, key, i as u32));
            }
        }
        lists
            .into_iter()
            .map(|mut list| {
                list.sort_unstable_by(|a, b| {
                    b.0.cmp(&a.0).then(b.1.total_cmp(&a.1)).then(a.2.cmp(&b.2))
                });
                list.into_iter().map(|(_, _, i)| i).collect()
            })
            .collect()
    })
}

/// [`fill`] with one heap entry per goal: its best idle robot that still fits. Robots already
/// assigned stay in the goals' orders and are skipped like those assigned during the fill.
fn fill_by_goal(ev: &mut Evaluator<'_>, rank: Rank) -> u64 {
    let pb = ev.problem();
    let m = pb.goals();
    let lists = goal_orders(pb, rank);
    let mut pos = vec![0usize; m];
    let mut stamps = vec![0u32; m];
    // The goal's best remaining robot, skipping assigned ones and those the budget no longer
    // allows (it only shrinks, so they never fit this goal again).
    let top = |ev: &Evaluator<'_>, j: usize, pos: &mut [usize], stamps: &[u32]| -> Option<Entry> {
        if ev.count(j) >= pb.capacity(j) {
            return None;
        }
        while let Some(&i) = lists[j].get(pos[j]) {
            let i = i as usize;
            if ev.goal_of(i).is_some() || !ev.budget_allows(pb.cost(i, j)) {
                pos[j] += 1;
                continue;
            }
            // Later robots gain less: a worthless top ends the goal.
            return entry(ev, i, j, rank, stamps[j]);
        }
        None
    };
    let mut heap = BinaryHeap::with_capacity(m);
    for j in 0..m {
        if let Some(e) = top(ev, j, &mut pos, &stamps) {
            heap.push(e);
        }
    }
    let mut picks = 0;
    while let Some(e) = heap.pop() {
        let (i, j) = (e.robot as usize, e.goal as usize);
        let valid = e.stamp == stamps[j]
            && ev.goal_of(i).is_none()
            && ev.count(j) < pb.capacity(j)
            && ev.budget_allows(pb.cost(i, j));
        if valid {
            ev.apply_move(i, Some(j));
            stamps[j] = stamps[j].wrapping_add(1);
            picks += 1;
        }
        if let Some(e) = top(ev, j, &mut pos, &stamps) {
            heap.push(e);
        }
    }
    picks
}

fn fill_by_robot(ev: &mut Evaluator<'_>, rank: Rank) -> u64 {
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::solver::local::tests::{crowded_problem, random_assignment};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_goal_order_keeps_the_idle_robots_in_their_sorted_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        for _ in 0..200 {
            let pb = crowded_problem(&mut rng);
            let assign = random_assignment(&pb, rng.random_range(0.2..1.0), &mut rng);
            let ev = Evaluator::from_assignment(&pb, &assign);
            for rank in [Rank::Gain, Rank::Ratio] {
                let orders = goal_orders(&pb, rank);
                for (j, order) in orders.iter().enumerate() {
                    let mut sorted: Vec<u32> = (0..pb.robots() as u32)
                        .filter(|&i| {
                            ev.goal_of(i as usize).is_none()
                                && pb.candidates(i as usize).contains(&(j as u32))
                        })
                        .collect();
                    // The sort the refill made of its idle robots before the orders were kept.
                    sorted.sort_by(|&a, &b| {
                        let (fa, ka) = static_key(&pb, a as usize, j, rank);
                        let (fb, kb) = static_key(&pb, b as usize, j, rank);
                        fb.cmp(&fa).then(kb.total_cmp(&ka)).then(a.cmp(&b))
                    });
                    let kept: Vec<u32> = order
                        .iter()
                        .copied()
                        .filter(|&i| ev.goal_of(i as usize).is_none())
                        .collect();
                    assert_eq!(kept, sorted);
                }
            }
        }
    }
}

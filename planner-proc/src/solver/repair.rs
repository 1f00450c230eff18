//! Repair: make any assignment feasible (capacities, then the budget, by dropping the robot with
//! the worst marginal gain per cost), then refill greedily. The result is always feasible:
//! dropping robots can only lower the cost, and the refill adds only what fits.

use super::greedy::{self, Rank};
use crate::model::Evaluator;
use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Drop {
    ratio: f64,
    robot: u32,
    stamp: u32,
}
impl Eq for Drop {}
impl PartialOrd for Drop {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Drop {
    fn cmp(&self, other: &Self) -> Ordering {
        self.ratio
            .total_cmp(&other.ratio)
            .then(self.robot.cmp(&other.robot))
    }
}

/// The ranking the refill uses for this problem.
pub(crate) fn refill_rank(ev: &Evaluator<'_>) -> Rank {
    if ev.problem().budget().is_some() {
        Rank::Ratio
    } else {
        Rank::Gain
    }
}

/// Makes `ev` feasible and refills it with the problem's default ranking. Returns the number
/// of robots changed.
pub(crate) fn repair(ev: &mut Evaluator<'_>) -> u64 {
    let rank = refill_rank(ev);
    repair_with(ev, rank)
}

/// [`repair`] with an explicit refill ranking.
pub(crate) fn repair_with(ev: &mut Evaluator<'_>, rank: Rank) -> u64 {
    let pb = ev.problem();
    let mut changed = 0;
    if pb.has_capacity() {
        let mut on_goal: Vec<Vec<usize>> = vec![Vec::new(); pb.goals()];
        for i in 0..pb.robots() {
            if let Some(j) = ev.goal_of(i) {
                on_goal[j].push(i);
            }
        }
        for (j, robots) in on_goal.iter_mut().enumerate() {
            while ev.count(j) > pb.capacity(j) {
                let Some((pos, _)) = robots
                    .iter()
                    .enumerate()
                    .map(|(pos, &i)| (pos, ev.loss_of_leaving(i, j)))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                else {
                    break;
                };
                let i = robots.swap_remove(pos);
                ev.apply_move(i, None);
                changed += 1;
            }
        }
    }
    if !ev.budget_allows(0.0) {
        let mut stamps = vec![0u32; pb.goals()];
        let entry = |ev: &Evaluator<'_>, i: usize, j: usize, stamps: &[u32]| {
            let c = pb.cost(i, j);
            Reverse(Drop {
                ratio: ev.loss_of_leaving(i, j) / c,
                robot: i as u32,
                stamp: stamps[j],
            })
        };
        let mut heap = BinaryHeap::new();
        for i in 0..pb.robots() {
            if let Some(j) = ev.goal_of(i)
                && pb.cost(i, j) > 0.0
            {
                heap.push(entry(ev, i, j, &stamps));
            }
        }
        while !ev.budget_allows(0.0) {
            let Some(Reverse(d)) = heap.pop() else {
                break;
            };
            let i = d.robot as usize;
            let Some(j) = ev.goal_of(i) else {
                continue;
            };
            if d.stamp != stamps[j] {
                heap.push(entry(ev, i, j, &stamps));
                continue;
            }
            ev.apply_move(i, None);
            stamps[j] = stamps[j].wrapping_add(1);
            changed += 1;
        }
        // Float drift in the running cost must not leave a near-miss infeasible.
        ev.recompute();
    }
    changed + greedy::fill(ev, rank)
}

//! Repair: make any assignment feasible (capacities, then the budget, by dropping the robot with
//! the worst marginal gain per cost), then refill greedily. The result is always feasible:
//! dropping robots can only lower the cost, and the refill adds only what fits.

use super::greedy::{self, Rank};
use crate::model::{Evaluator, ObjectiveKind};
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

/// Goals with more robots than this are trimmed through their leave order ([`trim_ordered`]);
/// smaller ones by scanning all their robots for each removal.
const ORDERED_TRIM_FROM: usize = 32;

/// Live robots the ordered trim looks at for one removal before it scans them all instead
/// (many equal losses, where the order cannot tell which position comes first).
const ORDERED_SCAN_LIMIT: usize = 32;

/// Position in `robots` of the robot with the least loss of leaving goal `j` (the first such
/// position on ties).
fn least_loss_by_scan(ev: &Evaluator<'_>, j: usize, robots: &[usize]) -> Option<usize> {
    robots
        .iter()
        .enumerate()
        .map(|(pos, &i)| (pos, ev.loss_of_leaving(i, j)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(pos, _)| pos)
}

/// Drops robots from goal `j` down to its capacity, each time the one whose leaving loses the
/// least (first in `robots` on ties). Quadratic in the goal's robots.
fn trim_by_scan(ev: &mut Evaluator<'_>, j: usize, robots: &mut Vec<usize>) -> u64 {
    let mut changed = 0;
    while ev.count(j) > ev.problem().capacity(j) {
        let Some(pos) = least_loss_by_scan(ev, j, robots) else {
            break;
        };
        let i = robots.swap_remove(pos);
        ev.apply_move(i, None);
        changed += 1;
    }
    changed
}

/// Marks a robot that left in the position table of [`trim_ordered`].
const LEFT: u32 = u32::MAX;

/// [`trim_by_scan`]'s removals, in the same order, without scanning every robot each time.
///
/// A robot's loss of leaving rises with its effect `e_ij`: saturating,
/// `w (exp(acc - ln(1 - e)) - S)` with no certain robot on the goal; additive,
/// `w (min(1, acc) - clamp(acc - e, 0, 1))`, whose rounded steps are each monotone. So the
/// least loss is at the front of the robots sorted by effect, and the scan of that order can
/// stop at the first robot whose loss is provably above the best seen: every later robot's is
/// too. Saturating losses pass through `ln` and `exp`, monotone only up to rounding, so there
/// the proof asks for a survival above the best's by a relative 1e-12, far beyond their
/// error. Ties are broken by the position in `robots`, which is kept as `swap_remove` moves
/// it. When the proof does not come within [`ORDERED_SCAN_LIMIT`] robots (equal losses, a
/// certain robot on the goal) the removal falls back to the full scan.
fn trim_ordered(
    ev: &mut Evaluator<'_>,
    j: usize,
    robots: &mut Vec<usize>,
    slots: &mut Vec<u32>,
) -> u64 {
    let pb = ev.problem();
    let saturating = pb.objective_kind() == ObjectiveKind::Saturating;
    // By effect, lowest first: from the problem's kept order when the goal holds a good part
    // of its candidates (a filter instead of a sort), else sorted here.
    let by_effect = &greedy::goal_orders(pb, Rank::Gain)[j];
    let mut order: Vec<usize> = Vec::with_capacity(robots.len());
    if robots.len() * 16 > by_effect.len() {
        order.extend(
            by_effect
                .iter()
                .rev()
                .map(|&i| i as usize)
                .filter(|&i| ev.goal_of(i) == Some(j)),
        );
    }
    // Robots on the goal that are not among its candidates (no effect there) are not in the
    // kept order.
    if order.len() != robots.len() {
        order.clone_from(robots);
        order.sort_unstable_by(|&a, &b| pb.e(a, j).total_cmp(&pb.e(b, j)).then(a.cmp(&b)));
    }
    slots.resize(pb.robots(), LEFT);
    for (pos, &i) in robots.iter().enumerate() {
        slots[i] = pos as u32;
    }
    let mut head = 0;
    let mut changed = 0;
    while ev.count(j) > pb.capacity(j) {
        while order.get(head).is_some_and(|&i| slots[i] == LEFT) {
            head += 1;
        }
        let monotone = !saturating || ev.kills(j) == 0;
        // (loss, position, survival without it) of the best robot so far.
        let mut best: Option<(f64, usize, f64)> = None;
        let mut proved = false;
        let mut looked = 0;
        if monotone {
            for &i in &order[head..] {
                let pos = slots[i];
                if pos == LEFT {
                    continue;
                }
                looked += 1;
                if looked > ORDERED_SCAN_LIMIT {
                    break;
                }
                let pos = pos as usize;
                let loss = ev.loss_of_leaving(i, j);
                let without = if saturating {
                    ev.survival_without(i, j)
                } else {
                    0.0
                };
                if let Some((best_loss, best_pos, best_without)) = best {
                    let above = loss.total_cmp(&best_loss) == Ordering::Greater
                        && (!saturating || without > best_without * (1.0 + 1e-12));
                    if above {
                        proved = true;
                        break;
                    }
                    if loss.total_cmp(&best_loss).then(pos.cmp(&best_pos)) == Ordering::Less {
                        best = Some((loss, pos, without));
                    }
                } else {
                    best = Some((loss, pos, without));
                }
            }
            // Every live robot looked at: the best is the scan's.
            proved |= looked <= ORDERED_SCAN_LIMIT;
        }
        let pos = match best {
            Some((_, pos, _)) if proved => Some(pos),
            _ => least_loss_by_scan(ev, j, robots),
        };
        let Some(pos) = pos else {
            break;
        };
        let i = robots.swap_remove(pos);
        slots[i] = LEFT;
        if let Some(&moved) = robots.get(pos) {
            slots[moved] = pos as u32;
        }
        ev.apply_move(i, None);
        changed += 1;
    }
    for &i in robots.iter() {
        slots[i] = LEFT;
    }
    changed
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
        let mut slots = Vec::new();
        for (j, robots) in on_goal.iter_mut().enumerate() {
            if ev.count(j) <= pb.capacity(j) {
                continue;
            }
            changed += if robots.len() > ORDERED_TRIM_FROM {
                trim_ordered(ev, j, robots, &mut slots)
            } else {
                trim_by_scan(ev, j, robots)
            };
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::solver::local::tests::{crowded_problem, random_assignment};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn ordered_trim_removes_what_the_scan_removes() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut ordered_goals = 0;
        for _ in 0..400 {
            let pb = crowded_problem(&mut rng);
            let idle = rng.random_range(0.0..0.5);
            let assign = random_assignment(&pb, idle, &mut rng);
            let mut ordered = Evaluator::from_assignment(&pb, &assign);
            let mut scanned = ordered.clone();
            let mut slots = Vec::new();
            for j in 0..pb.goals() {
                let on_goal: Vec<usize> = (0..pb.robots())
                    .filter(|&i| ordered.goal_of(i) == Some(j))
                    .collect();
                if on_goal.len() as u32 <= pb.capacity(j) {
                    continue;
                }
                ordered_goals += 1;
                let (mut a, mut b) = (on_goal.clone(), on_goal);
                let ca = trim_ordered(&mut ordered, j, &mut a, &mut slots);
                let cb = trim_by_scan(&mut scanned, j, &mut b);
                assert_eq!(ca, cb);
                assert_eq!(a, b, "robots left on goal {j}, in position order");
                assert_eq!(ordered.raw_assignment(), scanned.raw_assignment());
                assert_eq!(ordered.value().to_bits(), scanned.value().to_bits());
                assert!(slots.iter().all(|&s| s == LEFT));
            }
        }
        assert!(ordered_goals > 200, "{ordered_goals} goals trimmed");
    }
}

//! Local search on one assignment: descent over 1-moves and swaps with O(1) deltas, an
//! assignment-based very large neighbourhood (reassign a set of robots that sit on distinct
//! goals optimally with the Hungarian method, exact for that set because no two of them share a
//! goal), and iterated local search around them.

use super::Clock;
use super::greedy::Rank;
use super::repair;
use crate::model::{Evaluator, IDLE};
use pathfinding::kuhn_munkres::{Weights, kuhn_munkres};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Improvements below this (relative to Σw) are noise.
pub(crate) fn epsilon(ev: &Evaluator<'_>) -> f64 {
    1e-12 * ev.problem().total_weight().max(1.0)
}

/// Best feasible 1-move of robot `i`: (delta, target).
fn best_move(ev: &Evaluator<'_>, i: usize) -> (f64, Option<usize>) {
    let pb = ev.problem();
    let from = ev.goal_of(i);
    let loss = from.map_or(0.0, |a| ev.loss_of_leaving(i, a));
    let cost_from = from.map_or(0.0, |a| pb.cost(i, a));
    let costs = pb.cost_row(i);
    let budgeted = pb.budget().is_some();
    // Idle is a candidate only when it frees budget for others; it never raises W.
    let mut best = (0.0, from);
    for &j in pb.candidates(i) {
        let j = j as usize;
        if Some(j) == from || ev.count(j) >= pb.capacity(j) {
            continue;
        }
        let gain = ev.gain_of_joining(i, j) - loss;
        if gain > best.0 && (!budgeted || ev.budget_allows(costs[j] - cost_from)) {
            best = (gain, Some(j));
        }
    }
    best
}

/// One budgeted reassignment from the current answer (used to polish the greedy seed).
pub(crate) fn budget_seed(ev: &mut Evaluator<'_>, rng: &mut ChaCha8Rng) -> bool {
    let limit = ev.problem().robots().min(3 * ev.problem().goals() / 2 + 16);
    let robots = budget_candidates(ev, rng, limit);
    reassign_optimally(ev, &robots)
}

/// Descent: repeated passes of best 1-move per robot and first-improvement swaps until no move
/// improves `W` or the clock expires. Returns whether anything improved.
pub(crate) fn descend(ev: &mut Evaluator<'_>, clock: &Clock) -> bool {
    let pb = ev.problem();
    let n = pb.robots();
    let eps = epsilon(ev);
    let start_value = ev.value();
    loop {
        let mut improved = false;
        for i in 0..n {
            let (delta, to) = best_move(ev, i);
            if delta > eps {
                ev.apply_move(i, to);
                improved = true;
            }
        }
        if clock.expired() {
            break;
        }
        if improved {
            continue;
        }
        match swap_pass(ev, eps, clock) {
            Some(swapped) => improved = swapped,
            None => {
                ev.recompute();
                return ev.value() > start_value + eps;
            }
        }
        if !improved && pb.budget().is_some() {
            improved = exchange_pass(ev, eps);
        }
        if !improved || clock.expired() {
            break;
        }
    }
    ev.recompute();
    ev.value() > start_value + eps
}

/// First-improvement swaps, robot by robot in index order: each robot swaps with the first
/// later robot whose swap improves `W` by more than `eps`. Returns whether any swap was made,
/// or `None` if the clock expired first. An idle robot can only swap with an assigned one, so
/// it looks at those alone (a sorted list kept through the swaps) instead of at every robot
/// after it: linear in the robots per assigned robot instead of quadratic in all robots.
fn swap_pass(ev: &mut Evaluator<'_>, eps: f64, clock: &Clock) -> Option<bool> {
    let n = ev.problem().robots();
    let mut improved = false;
    let mut assigned: Vec<usize> = (0..n).filter(|&k| ev.raw(k) != IDLE).collect();
    let improves = |ev: &Evaluator<'_>, i: usize, k: usize| {
        swap_may_improve(ev, i, k) && ev.delta_swap(i, k) > eps && ev.swap_feasible(i, k)
    };
    for i in 0..n {
        if i % 64 == 0 && clock.expired() {
            return None;
        }
        let ai = ev.raw(i);
        let partner = if ai == IDLE {
            let from = assigned.partition_point(|&k| k <= i);
            assigned[from..]
                .iter()
                .copied()
                .find(|&k| improves(ev, i, k))
        } else {
            (i + 1..n).find(|&k| ev.raw(k) != ai && improves(ev, i, k))
        };
        let Some(k) = partner else { continue };
        let ak = ev.raw(k);
        ev.apply_swap(i, k);
        improved = true;
        // One of the two was idle: the other one is now.
        let (now_idle, now_assigned) = match (ai == IDLE, ak == IDLE) {
            (true, _) => (k, i),
            (_, true) => (i, k),
            _ => continue,
        };
        if let Ok(at) = assigned.binary_search(&now_idle) {
            assigned.remove(at);
        }
        if let Err(at) = assigned.binary_search(&now_assigned) {
            assigned.insert(at, now_assigned);
        }
    }
    Some(improved)
}

/// Below this difference of effects a swap is evaluated (rounding could decide it); above it
/// the robot with the smaller effect joining cannot raise `W` by more than the descent's
/// epsilon.
const SWAP_EFFECT_MARGIN: f64 = 1e-9;

/// False when swapping `i` and `k`, one of them idle, provably does not improve `W` by more
/// than [`epsilon`]: the idle robot would replace the assigned one on its goal with a smaller
/// effect (both objectives rise with the effect). Swaps of two assigned robots always pass.
#[inline]
fn swap_may_improve(ev: &Evaluator<'_>, i: usize, k: usize) -> bool {
    let pb = ev.problem();
    let (ai, ak) = (ev.raw(i), ev.raw(k));
    let (joining, leaving, goal) = match (ai == IDLE, ak == IDLE) {
        (true, false) => (i, k, ak as usize),
        (false, true) => (k, i, ai as usize),
        _ => return true,
    };
    pb.e(joining, goal) + SWAP_EFFECT_MARGIN >= pb.e(leaving, goal)
}

/// Budget exchange: an assigned robot leaves and an idle robot takes the best goal that the
/// freed budget allows (a move pair that swaps cannot express when the goals differ). Applies
/// the best exchange for the first robot that has an improving one; returns whether one was
/// applied.
fn exchange_pass(ev: &mut Evaluator<'_>, eps: f64) -> bool {
    let pb = ev.problem();
    let (assigned, idle): (Vec<usize>, Vec<usize>) =
        (0..pb.robots()).partition(|&i| ev.goal_of(i).is_some());
    if assigned.is_empty() || idle.is_empty() {
        return false;
    }
    let losses: Vec<f64> = assigned
        .iter()
        .map(|&k| ev.goal_of(k).map_or(0.0, |a| ev.loss_of_leaving(k, a)))
        .collect();
    let min_loss = losses.iter().copied().fold(f64::INFINITY, f64::min);
    // Joins onto goals other than the leaver's do not depend on the leaver: list those that
    // could beat the smallest loss once, best first, and scan it per leaver until the gain no
    // longer covers that leaver's loss.
    let mut joins: Vec<(f64, usize, usize)> = Vec::new();
    for &i in &idle {
        for &b in pb.candidates(i) {
            let b = b as usize;
            if ev.count(b) >= pb.capacity(b) {
                continue;
            }
            let gain = ev.gain_of_joining(i, b);
            if gain > min_loss + eps {
                joins.push((gain, i, b));
            }
        }
    }
    joins.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    for (&k, &loss) in assigned.iter().zip(&losses) {
        let Some(a) = ev.goal_of(k) else { continue };
        let freed = pb.cost(k, a);
        let mut best: Option<(f64, usize, usize)> = None;
        for &(gain, i, b) in &joins {
            if gain - loss <= eps {
                break;
            }
            if b != a && ev.budget_allows(pb.cost(i, b) - freed) {
                best = Some((gain - loss, i, b));
                break;
            }
        }
        // Replacing k on its own goal: the joiner's gain is computed without k.
        for &i in &idle {
            if pb.cost(i, a).is_finite() && pb.e(i, a) > 0.0 {
                let delta = ev.gain_after_leaving(k, a, i) - loss;
                if delta > eps
                    && best.is_none_or(|(d, _, _)| delta > d)
                    && ev.budget_allows(pb.cost(i, a) - freed)
                {
                    best = Some((delta, i, a));
                }
            }
        }
        if let Some((_, i, b)) = best {
            ev.apply_move(k, None);
            ev.apply_move(i, Some(b));
            return true;
        }
    }
    false
}

/// Dense integer weights for the Hungarian method.
struct Dense {
    rows: usize,
    cols: usize,
    w: Vec<i64>,
}

impl Weights<i64> for Dense {
    fn rows(&self) -> usize {
        self.rows
    }
    fn columns(&self) -> usize {
        self.cols
    }
    fn at(&self, row: usize, col: usize) -> i64 {
        self.w[row * self.cols + col]
    }
    fn neg(&self) -> Self {
        Self {
            rows: self.rows,
            cols: self.cols,
            w: self.w.iter().map(|v| -v).collect(),
        }
    }
}

/// Largest scaled weight: 2^36 keeps sums of a thousand rows far from i64 overflow while
/// resolving values to ~1e-11 relative.
const SCALE_MAX: f64 = (1u64 << 36) as f64;
const FORBIDDEN: i64 = -(1i64 << 44);

/// Reassigns `robots` (each idle or alone on its goal among them) optimally over all goals with
/// free capacity, everyone else fixed: exact for that set because no two of them share a goal.
/// Under a budget the Hungarian method runs on `gain - λ cost` and `λ` is bisected so that the
/// set's cost fits what the others leave (a Lagrangian heuristic: the best fitting answer found
/// is kept). Returns whether `W` rose; otherwise the assignment is unchanged.
pub(crate) fn reassign_optimally(ev: &mut Evaluator<'_>, robots: &[usize]) -> bool {
    let pb = ev.problem();
    if robots.is_empty() || pb.goals() == 0 {
        return false;
    }
    let before: Vec<u32> = ev.raw_assignment().to_vec();
    let value_before = ev.value();
    for &i in robots {
        ev.apply_move(i, None);
    }
    let left = pb
        .budget()
        .map(|b| crate::model::budget_limit(b) - ev.cost());
    let goals: Vec<usize> = (0..pb.goals())
        .filter(|&j| ev.count(j) < pb.capacity(j))
        .collect();
    let (rows, gcols) = (robots.len(), goals.len());
    let mut gains = vec![f64::NEG_INFINITY; rows * gcols];
    let mut costs = vec![0.0f64; rows * gcols];
    let mut max_ratio = 0.0f64;
    for (r, &i) in robots.iter().enumerate() {
        for (c, &j) in goals.iter().enumerate() {
            let cost = pb.cost(i, j);
            if cost.is_finite() && pb.e(i, j) > 0.0 && left.is_none_or(|l| cost <= l) {
                let g = ev.gain_of_joining(i, j);
                gains[r * gcols + c] = g;
                costs[r * gcols + c] = cost;
                if cost > 0.0 {
                    max_ratio = max_ratio.max(g / cost);
                }
            }
        }
    }
    // Without a budget only λ = 0 is tried, and most robots of a large idle set cannot win.
    let (robots, gains, costs) = if left.is_none() && gcols > 0 && rows > gcols * gcols {
        let kept = contending_rows(&gains, gcols);
        let pick = |m: &[f64]| -> Vec<f64> {
            kept.iter()
                .flat_map(|&r| m[r * gcols..(r + 1) * gcols].iter().copied())
                .collect()
        };
        (
            kept.iter().map(|&r| robots[r]).collect::<Vec<_>>(),
            pick(&gains),
            pick(&costs),
        )
    } else {
        (robots.to_vec(), gains, costs)
    };
    let rows = robots.len();
    // Optimal matching for price λ: (chosen column per row, total gain, total cost).
    let solve = |lambda: f64| -> Option<(Vec<usize>, f64, f64)> {
        let cols = gcols + rows;
        let mut adjusted = vec![0.0f64; rows * gcols];
        let mut max_v = 0.0f64;
        for k in 0..rows * gcols {
            adjusted[k] = gains[k] - lambda * costs[k];
            max_v = max_v.max(adjusted[k]);
        }
        if max_v <= 0.0 {
            return None;
        }
        let scale = SCALE_MAX / max_v;
        let mut w = vec![0i64; rows * cols];
        for r in 0..rows {
            for c in 0..gcols {
                let v = adjusted[r * gcols + c];
                // Pairs worth nothing at this price are left out like ineligible ones.
                w[r * cols + c] = if v > 0.0 {
                    (v * scale).round() as i64
                } else {
                    FORBIDDEN
                };
            }
        }
        let (_, chosen) = kuhn_munkres(&Dense { rows, cols, w });
        let (mut gain, mut cost) = (0.0, 0.0);
        for (r, &c) in chosen.iter().enumerate() {
            if c < gcols && adjusted[r * gcols + c] > 0.0 {
                gain += gains[r * gcols + c];
                cost += costs[r * gcols + c];
            }
        }
        Some((chosen, gain, cost))
    };
    let fits = |cost: f64| left.is_none_or(|l| cost <= l);
    let mut best: Option<(Vec<usize>, f64, f64)> = None;
    let consider = |cand: Option<(Vec<usize>, f64, f64)>, best: &mut Option<_>| -> bool {
        match cand {
            Some(c) if fits(c.2) => {
                let better = best
                    .as_ref()
                    .is_none_or(|b: &(Vec<usize>, f64, f64)| c.1 > b.1);
                if better {
                    *best = Some(c);
                }
                true
            }
            _ => false,
        }
    };
    if !consider(solve(0.0), &mut best) && left.is_some() && max_ratio > 0.0 {
        // Smallest price whose matching fits, by bisection on λ in [0, max gain/cost].
        let (mut lo, mut hi) = (0.0, max_ratio);
        for _ in 0..10 {
            let mid = 0.5 * (lo + hi);
            if consider(solve(mid), &mut best) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
    }
    let Some((chosen, _, _)) = best else {
        ev.set_raw(&before);
        return false;
    };
    for (r, &c) in chosen.iter().enumerate() {
        if c < gcols && gains[r * gcols + c].is_finite() {
            ev.apply_move(robots[r], Some(goals[c]));
        }
    }
    ev.recompute();
    // The λ-matching leaves out pairs not worth their price; a greedy refill may use the rest.
    if pb.budget().is_some() {
        super::greedy::fill(ev, super::greedy::Rank::Ratio);
    }
    if ev.value() > value_before + epsilon(ev) && ev.feasible() {
        true
    } else {
        ev.set_raw(&before);
        false
    }
}

/// Rows that can be in a maximum-weight matching of rows to `gcols` columns (each column takes
/// at most one row, a row at most one column, only positive weights count): each column's
/// `gcols` best rows. Any other row matched to a column could be swapped for one of that
/// column's best rows, at least one of which is free because only `gcols - 1` other columns
/// are matched; so the optimum over these rows is the optimum over all. The Hungarian method is
/// cubic in the rows: on a thousand idle robots and five goals it took most of a second, on
/// these at most 25 rows it takes microseconds.
fn contending_rows(weights: &[f64], gcols: usize) -> Vec<usize> {
    let rows = weights.len() / gcols.max(1);
    let mut keep = vec![false; rows];
    let mut order: Vec<usize> = (0..rows).collect();
    let take = gcols.min(rows);
    for c in 0..gcols {
        let w = |r: usize| weights[r * gcols + c];
        if take < rows {
            order.select_nth_unstable_by(take - 1, |&a, &b| w(b).total_cmp(&w(a)));
        }
        for &r in &order[..take] {
            if w(r) > 0.0 {
                keep[r] = true;
            }
        }
    }
    (0..rows).filter(|&r| keep[r]).collect()
}

/// Robots for a budgeted reassignment: one robot per occupied goal, then the idle robots with
/// the best gain per cost, up to `limit` in all.
fn budget_candidates(ev: &Evaluator<'_>, rng: &mut ChaCha8Rng, limit: usize) -> Vec<usize> {
    let pb = ev.problem();
    let mut out = distinct_goal_robots(ev, rng, usize::MAX);
    out.retain(|&i| ev.goal_of(i).is_some());
    let mut idle: Vec<(f64, usize)> = (0..pb.robots())
        .filter(|&i| ev.goal_of(i).is_none())
        .filter_map(|i| {
            pb.candidates(i)
                .iter()
                .map(|&j| {
                    let j = j as usize;
                    let c = pb.cost(i, j).max(1e-12);
                    ev.gain_of_joining(i, j) / c
                })
                .fold(None, |acc: Option<f64>, r| {
                    Some(acc.map_or(r, |a| a.max(r)))
                })
                .map(|r| (r, i))
        })
        .collect();
    idle.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let room = limit.saturating_sub(out.len());
    out.extend(idle.iter().take(room).map(|&(_, i)| i));
    out
}

/// A random set of robots, at most one per goal (idle robots always qualify), of size up to
/// `limit`.
fn distinct_goal_robots(ev: &Evaluator<'_>, rng: &mut ChaCha8Rng, limit: usize) -> Vec<usize> {
    let pb = ev.problem();
    let mut order: Vec<usize> = (0..pb.robots()).collect();
    shuffle(&mut order, rng);
    let mut taken = vec![false; pb.goals()];
    let mut out = Vec::with_capacity(limit.min(pb.robots()));
    for i in order {
        if out.len() >= limit {
            break;
        }
        match ev.goal_of(i) {
            None => out.push(i),
            Some(j) if !taken[j] => {
                taken[j] = true;
                out.push(i);
            }
            Some(_) => {}
        }
    }
    out
}

pub(crate) fn shuffle<T>(v: &mut [T], rng: &mut ChaCha8Rng) {
    for k in (1..v.len()).rev() {
        let r = rng.random_range(0..=k);
        v.swap(k, r);
    }
}

/// Iterated local search around a current solution, remembering the best.
#[derive(Debug, Clone)]
pub(crate) struct Ils {
    current: Vec<u32>,
    current_value: f64,
    best: Vec<u32>,
    best_value: f64,
    since_best: u64,
    /// Kicks performed.
    pub kicks: u64,
}

impl Ils {
    /// Starts from `ev`'s assignment (assumed feasible and descended).
    pub fn new(ev: &Evaluator<'_>) -> Self {
        Self {
            current: ev.raw_assignment().to_vec(),
            current_value: ev.value(),
            best: ev.raw_assignment().to_vec(),
            best_value: ev.value(),
            since_best: 0,
            kicks: 0,
        }
    }

    /// Best assignment found (compact form) and its value.
    pub fn best(&self) -> (&[u32], f64) {
        (&self.best, self.best_value)
    }

    /// Offers an outside solution (e.g. the swarm's best); adopted if better.
    pub fn offer(&mut self, assign: &[u32], value: f64) {
        if value > self.best_value {
            self.best.copy_from_slice(assign);
            self.best_value = value;
            self.current.copy_from_slice(assign);
            self.current_value = value;
            self.since_best = 0;
        }
    }

    /// One perturbation + descent. `ev` is scratch space. Returns whether the best improved.
    pub fn kick(&mut self, ev: &mut Evaluator<'_>, rng: &mut ChaCha8Rng, clock: &Clock) -> bool {
        let pb = ev.problem();
        let n = pb.robots();
        if n == 0 {
            return false;
        }
        self.kicks += 1;
        ev.set_raw(&self.current);
        let eps = epsilon(ev);
        let use_assignment = rng.random_bool(0.3);
        let kind = rng.random_range(0..3u32);
        if use_assignment && pb.budget().is_some() {
            let limit = n.min(3 * pb.goals() / 2 + 16);
            let robots = budget_candidates(ev, rng, limit);
            reassign_optimally(ev, &robots);
        } else if use_assignment {
            let limit = rng.random_range(n.min(pb.goals()).clamp(1, 8)..=n.min(pb.goals() + 8));
            let robots = distinct_goal_robots(ev, rng, limit);
            reassign_optimally(ev, &robots);
        } else {
            // Random reassignment (or, under a budget, dropping) of a few robots; the strength
            // grows while the best stalls.
            let base = 2 + (self.since_best / 50) as usize;
            let k = rng.random_range(2..=base.min(n).max(2)).min(n);
            let drop = pb.budget().is_some() && kind == 0;
            for _ in 0..k {
                let i = rng.random_range(0..n);
                let cands = pb.candidates(i);
                let to = if drop || cands.is_empty() || rng.random_bool(0.05) {
                    None
                } else {
                    Some(cands[rng.random_range(0..cands.len())] as usize)
                };
                ev.apply_move(i, to);
            }
            // Alternate the refill ranking so that the refill does not always rebuild the same
            // greedy shape.
            let rank = if kind == 1 {
                Rank::Gain
            } else {
                repair::refill_rank(ev)
            };
            repair::repair_with(ev, rank);
        }
        descend(ev, clock);
        // Perturb, then re-optimise a large set of robots at once (without a budget; with one,
        // the bisected matching is too slow to follow every kick).
        if pb.budget().is_none() && rng.random_bool(0.5) {
            let robots = distinct_goal_robots(ev, rng, n.min(pb.goals() + 8));
            if reassign_optimally(ev, &robots) {
                descend(ev, clock);
            }
        }
        let value = ev.value();
        let mut improved = false;
        if value > self.best_value + eps && ev.feasible() {
            self.best.copy_from_slice(ev.raw_assignment());
            self.best_value = value;
            self.since_best = 0;
            improved = true;
        } else {
            self.since_best += 1;
        }
        // Non-worsening moves are accepted; slightly worse ones now and then, so that the
        // search can leave a basin (it returns to the best periodically).
        let slack = if rng.random_bool(0.1) {
            1e-3 * self.best_value.abs()
        } else {
            0.0
        };
        if value >= self.current_value - eps - slack && ev.feasible() {
            self.current.copy_from_slice(ev.raw_assignment());
            self.current_value = value;
        }
        // Wander at most a while on plateaus and worse basins before returning to the best.
        if self.since_best % 200 == 199 {
            self.current.copy_from_slice(&self.best);
            self.current_value = self.best_value;
        }
        improved
    }
}

#[cfg(test)]
pub(super) mod tests {
    #![allow(clippy::unwrap_used)]
    use super::contending_rows;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::{Clock, swap_pass};
    use crate::model::{Evaluator, ObjectiveKind, Problem, ProblemSpec};
    use std::time::Instant;

    /// The swap pass as it was: every later robot for every robot.
    fn swap_pass_everyone(ev: &mut Evaluator<'_>, eps: f64) -> bool {
        let n = ev.problem().robots();
        let mut improved = false;
        for i in 0..n {
            let ai = ev.raw(i);
            for k in i + 1..n {
                if ev.raw(k) == ai {
                    continue;
                }
                if ev.delta_swap(i, k) > eps && ev.swap_feasible(i, k) {
                    ev.apply_swap(i, k);
                    improved = true;
                    break;
                }
            }
        }
        improved
    }

    /// A problem with many robots per goal, effects from a few values (ties) or continuous,
    /// some certain (e = 1) and some ineligible pairs.
    pub(crate) fn crowded_problem(rng: &mut ChaCha8Rng) -> Problem {
        let n = rng.random_range(20..160usize);
        let m = rng.random_range(1..5usize);
        let few = rng.random_bool(0.5);
        let mut p = vec![vec![0.0; m]; n];
        let mut cost = vec![vec![None; m]; n];
        for i in 0..n {
            for j in 0..m {
                if rng.random_bool(0.1) {
                    continue;
                }
                p[i][j] = match rng.random_range(0..40u32) {
                    0 => 1.0,
                    _ if few => [0.05, 0.1, 0.2, 0.4][rng.random_range(0..4usize)],
                    _ => rng.random_range(0.01..0.7),
                };
                cost[i][j] = Some(rng.random_range(0.0..5.0));
            }
        }
        let capacity = (0..m)
            .map(|_| rng.random_bool(0.8).then(|| rng.random_range(1..12u32)))
            .collect();
        Problem::new(ProblemSpec {
            objective: if rng.random_bool(0.5) {
                ObjectiveKind::Saturating
            } else {
                ObjectiveKind::Additive
            },
            weights: (0..m).map(|_| rng.random_range(0.1..2.0)).collect(),
            p,
            cost: Some(cost),
            budget: rng.random_bool(0.5).then(|| rng.random_range(1.0..40.0)),
            capacity: Some(capacity),
            robot_ids: None,
            goal_ids: None,
        })
        .unwrap()
    }

    /// A random assignment: each robot idle with probability `idle`, else a random candidate.
    pub(crate) fn random_assignment(
        pb: &Problem,
        idle: f64,
        rng: &mut ChaCha8Rng,
    ) -> Vec<Option<usize>> {
        (0..pb.robots())
            .map(|i| {
                let c = pb.candidates(i);
                (!c.is_empty() && !rng.random_bool(idle))
                    .then(|| c[rng.random_range(0..c.len())] as usize)
            })
            .collect()
    }

    #[test]
    fn swap_pass_makes_the_swaps_of_the_full_scan() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let clock = Clock::new(Instant::now(), None);
        for _ in 0..300 {
            let pb = crowded_problem(&mut rng);
            let idle = rng.random_range(0.0..0.95);
            let assign = random_assignment(&pb, idle, &mut rng);
            let mut fast = Evaluator::from_assignment(&pb, &assign);
            let mut full = fast.clone();
            let eps = super::epsilon(&fast);
            // Several passes, so later passes start from swapped states.
            for _ in 0..3 {
                let a = swap_pass(&mut fast, eps, &clock);
                let b = swap_pass_everyone(&mut full, eps);
                assert_eq!(a, Some(b));
                assert_eq!(fast.raw_assignment(), full.raw_assignment());
                assert_eq!(fast.value().to_bits(), full.value().to_bits());
            }
        }
    }

    /// The best total weight of a matching of `rows` to two columns, by brute force.
    fn best_two(weights: &[f64], rows: &[usize]) -> f64 {
        let w = |r: usize, c: usize| weights[r * 2 + c].max(0.0);
        let mut best = 0.0f64;
        for &a in rows {
            best = best.max(w(a, 0)).max(w(a, 1));
            for &b in rows {
                if a != b {
                    best = best.max(w(a, 0) + w(b, 1));
                }
            }
        }
        best
    }

    #[test]
    fn pruned_rows_keep_the_optimum() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..500 {
            let rows = rng.random_range(1..12usize);
            let weights: Vec<f64> = (0..rows * 2)
                .map(|_| match rng.random_range(0..4u32) {
                    0 => f64::NEG_INFINITY,
                    1 => 0.5, // ties
                    _ => rng.random_range(-0.2..1.0),
                })
                .collect();
            let all: Vec<usize> = (0..rows).collect();
            let kept = contending_rows(&weights, 2);
            assert!(kept.len() <= 4);
            assert_eq!(best_two(&weights, &kept), best_two(&weights, &all));
        }
    }
}

//! Local search on one assignment: descent over 1-moves and swaps with O(1) deltas, an
//! assignment-based very large neighbourhood (reassign a set of robots that sit on distinct
//! goals optimally with the Hungarian method, exact for that set because no two of them share a
//! goal), and iterated local search around them.

use super::Clock;
use super::repair;
use crate::model::Evaluator;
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
        if improved {
            continue;
        }
        for i in 0..n {
            if i % 64 == 0 && clock.expired() {
                ev.recompute();
                return ev.value() > start_value + eps;
            }
            let ai = ev.raw(i);
            for k in i + 1..n {
                let ak = ev.raw(k);
                if ai == ak {
                    continue;
                }
                let delta = ev.delta_swap(i, k);
                if delta > eps && ev.swap_feasible(i, k) {
                    ev.apply_swap(i, k);
                    improved = true;
                    break;
                }
            }
        }
        if !improved || clock.expired() {
            break;
        }
    }
    ev.recompute();
    ev.value() > start_value + eps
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
/// free capacity, everyone else fixed. Only for problems without a budget. Returns whether `W`
/// rose; otherwise the assignment is unchanged.
pub(crate) fn reassign_optimally(ev: &mut Evaluator<'_>, robots: &[usize]) -> bool {
    let pb = ev.problem();
    if pb.budget().is_some() || robots.is_empty() || pb.goals() == 0 {
        return false;
    }
    let before: Vec<u32> = ev.raw_assignment().to_vec();
    let value_before = ev.value();
    for &i in robots {
        ev.apply_move(i, None);
    }
    let goals: Vec<usize> = (0..pb.goals())
        .filter(|&j| ev.count(j) < pb.capacity(j))
        .collect();
    let rows = robots.len();
    let cols = goals.len() + rows;
    let mut gains = vec![0.0f64; rows * goals.len()];
    let mut max_gain = 0.0f64;
    for (r, &i) in robots.iter().enumerate() {
        for (c, &j) in goals.iter().enumerate() {
            if pb.cost(i, j).is_finite() && pb.e(i, j) > 0.0 {
                let g = ev.gain_of_joining(i, j);
                gains[r * goals.len() + c] = g;
                max_gain = max_gain.max(g);
            } else {
                gains[r * goals.len() + c] = f64::NEG_INFINITY;
            }
        }
    }
    if max_gain <= 0.0 {
        ev.set_raw(&before);
        return false;
    }
    let scale = SCALE_MAX / max_gain;
    let mut w = vec![0i64; rows * cols];
    for r in 0..rows {
        for c in 0..goals.len() {
            let g = gains[r * goals.len() + c];
            w[r * cols + c] = if g.is_finite() {
                (g * scale).round() as i64
            } else {
                FORBIDDEN
            };
        }
        // Columns goals.len().. are idle slots worth 0.
    }
    let (_, chosen) = kuhn_munkres(&Dense { rows, cols, w });
    for (r, &c) in chosen.iter().enumerate() {
        if c < goals.len() && gains[r * goals.len() + c].is_finite() {
            ev.apply_move(robots[r], Some(goals[c]));
        }
    }
    ev.recompute();
    if ev.value() > value_before + epsilon(ev) && ev.feasible() {
        true
    } else {
        ev.set_raw(&before);
        false
    }
}

/// A random set of robots, at most one per goal (idle robots always qualify), of size up to
/// `limit`.
fn distinct_goal_robots(ev: &Evaluator<'_>, rng: &mut ChaCha8Rng, limit: usize) -> Vec<usize> {
    let pb = ev.problem();
    let mut order: Vec<usize> = (0..pb.robots()).collect();
    shuffle(&mut order, rng);
    let mut taken = vec![false; pb.goals()];
    let mut out = Vec::with_capacity(limit);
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
        let use_assignment = pb.budget().is_none() && rng.random_bool(0.3);
        if use_assignment {
            let limit = rng.random_range(n.min(pb.goals()).min(8).max(1)..=n.min(pb.goals() + 8));
            let robots = distinct_goal_robots(ev, rng, limit);
            reassign_optimally(ev, &robots);
        } else {
            // Random reassignment of a few robots; strength grows while the best stalls.
            let base = 2 + (self.since_best / 50) as usize;
            let k = rng.random_range(2..=base.min(n).max(2)).min(n);
            for _ in 0..k {
                let i = rng.random_range(0..n);
                let cands = pb.candidates(i);
                let to = if cands.is_empty() || rng.random_bool(0.05) {
                    None
                } else {
                    Some(cands[rng.random_range(0..cands.len())] as usize)
                };
                ev.apply_move(i, to);
            }
            repair::repair(ev);
        }
        descend(ev, clock);
        if pb.budget().is_none() && rng.random_bool(0.5) {
            let limit = n.min(pb.goals() + 8);
            let robots = distinct_goal_robots(ev, rng, limit);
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
        if value >= self.current_value - eps && ev.feasible() {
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

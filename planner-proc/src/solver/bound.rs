//! Upper bounds on `W` over feasible assignments.
//!
//! - Closed forms: `Σw`; per goal, every eligible robot at once (the `u_j` best when capacity
//!   binds); and the union bound `W(a) <= Σ_i w_{a_i} e_{i a_i}`, maximised exactly under the
//!   budget as the LP of a multiple-choice knapsack.
//! - The concave relaxation, solved by Frank-Wolfe:
//!   `F(x) = Σ_j min(cap_j, w_j (1 - exp(Σ_i x_ij ln(1 - e_ij))), w_j min(1, Σ_i e_ij x_ij))`
//!   (the log-survival piece only for the saturating objective) over `x >= 0`, `Σ_j x_ij <= 1`, `Σ c_ij x_ij <= C_des`. `F` is concave and equals
//!   `W` at every feasible 0/1 point, so for any `x` and supergradient `g`,
//!   `F(x) + max_{y in P} g·(y - x)` bounds `W*` (the Frank-Wolfe dual gap). Capacities enter only
//!   through `cap_j`, so the relaxation stays a valid, if looser, bound with them.

use crate::model::{ObjectiveKind, Problem};
use std::time::Instant;

/// An upper bound and how it was obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The bound on `W`.
    pub value: f64,
    /// Frank-Wolfe iterations run.
    pub iterations: u32,
}

/// Probabilities are clamped below 1 so that logs stay finite; the bound adds the slack this
/// can hide.
const E_MAX: f64 = 1.0 - 1e-9;

/// Per-goal cap: the goal's value with every useful robot on it (the best `u_j` under capacity).
fn goal_caps(pb: &Problem) -> Vec<f64> {
    let (n, m) = (pb.robots(), pb.goals());
    let mut col = Vec::with_capacity(n);
    (0..m)
        .map(|j| {
            col.clear();
            col.extend((0..n).filter(|&i| pb.eligible(i, j)).map(|i| pb.e(i, j)));
            let u = (pb.capacity(j) as usize).min(col.len());
            if u < col.len() {
                col.sort_unstable_by(|a, b| b.total_cmp(a));
                col.truncate(u);
            }
            let w = pb.weights()[j];
            match pb.objective_kind() {
                ObjectiveKind::Saturating => {
                    w * (1.0 - col.iter().map(|e| 1.0 - e).product::<f64>())
                }
                ObjectiveKind::Additive => w * col.iter().sum::<f64>().min(1.0),
            }
        })
        .collect()
}

/// A robot's place on its hull: the vertex reached and the fraction toward the next one.
type Position = (Option<u32>, Option<(u32, f64)>);

/// One extreme point of the relaxed polytope: `(robot, goal, weight)` entries.
type Sparse = Vec<(usize, usize, f64)>;

/// Linear maximisation over `P`: `max Σ g_ij y_ij`. Without a budget each robot takes its best
/// positive gradient; with one it is the LP of a multiple-choice knapsack, solved exactly by
/// the greedy over each robot's upper convex hull of (cost, gain) points.
struct Oracle {
    /// Per robot: candidates sorted by cost (ties by goal).
    by_cost: Vec<Vec<u32>>,
    hull: Vec<(f64, f64, u32)>,
    steps: Vec<Step>,
}

#[derive(Debug, Clone, Copy)]
struct Step {
    robot: usize,
    from: Option<u32>,
    to: u32,
    dc: f64,
    dg: f64,
    /// Position along the robot's hull (ties keep hull order).
    rank: u32,
}

impl Oracle {
    fn new(pb: &Problem) -> Self {
        let by_cost = (0..pb.robots())
            .map(|i| {
                let mut c: Vec<u32> = pb.candidates(i).to_vec();
                c.sort_by(|&a, &b| {
                    pb.cost(i, a as usize)
                        .total_cmp(&pb.cost(i, b as usize))
                        .then(a.cmp(&b))
                });
                c
            })
            .collect();
        Self {
            by_cost,
            hull: Vec::new(),
            steps: Vec::new(),
        }
    }

    /// Returns (value, extreme point).
    fn maximise(&mut self, pb: &Problem, g: &[f64], out: &mut Sparse) -> f64 {
        out.clear();
        let m = pb.goals();
        let Some(budget) = pb.budget() else {
            let mut total = 0.0;
            for i in 0..pb.robots() {
                let row = &g[i * m..(i + 1) * m];
                let mut best: Option<(usize, f64)> = None;
                for &j in pb.candidates(i) {
                    let v = row[j as usize];
                    if v > 0.0 && best.is_none_or(|(_, b)| v > b) {
                        best = Some((j as usize, v));
                    }
                }
                if let Some((j, v)) = best {
                    total += v;
                    out.push((i, j, 1.0));
                }
            }
            return total;
        };
        self.steps.clear();
        for i in 0..pb.robots() {
            let row = &g[i * m..(i + 1) * m];
            self.hull.clear();
            // Upper concave hull from the idle point (0, 0).
            for &j in &self.by_cost[i] {
                let gain = row[j as usize];
                let cost = pb.cost(i, j as usize);
                let last_g = self.hull.last().map_or(0.0, |h| h.1);
                if gain <= last_g {
                    continue;
                }
                while let Some(&(c1, g1, _)) = self.hull.last() {
                    let (c0, g0) = if self.hull.len() >= 2 {
                        let h = self.hull[self.hull.len() - 2];
                        (h.0, h.1)
                    } else {
                        (0.0, 0.0)
                    };
                    // Drop the last vertex if it lies on or below the chord to the new point
                    // (or shares its cost with a better one).
                    let below = (g1 - g0) * (cost - c0) <= (gain - g0) * (c1 - c0);
                    if below || c1 >= cost {
                        self.hull.pop();
                    } else {
                        break;
                    }
                }
                self.hull.push((cost, gain, j));
            }
            let mut prev: (f64, f64, Option<u32>) = (0.0, 0.0, None);
            for (rank, &(c, gv, j)) in self.hull.iter().enumerate() {
                self.steps.push(Step {
                    robot: i,
                    from: prev.2,
                    to: j,
                    dc: c - prev.0,
                    dg: gv - prev.1,
                    rank: rank as u32,
                });
                prev = (c, gv, Some(j));
            }
        }
        // Efficiency order; zero-cost steps first. Within a robot efficiencies fall along the
        // hull, so the greedy takes a prefix of each robot's steps.
        self.steps.sort_by(|a, b| {
            let ea = if a.dc <= 0.0 {
                f64::INFINITY
            } else {
                a.dg / a.dc
            };
            let eb = if b.dc <= 0.0 {
                f64::INFINITY
            } else {
                b.dg / b.dc
            };
            eb.total_cmp(&ea)
                .then(a.robot.cmp(&b.robot))
                .then(a.rank.cmp(&b.rank))
        });
        let mut left = budget;
        let mut value = 0.0;
        // Final (vertex, fraction toward the next vertex) per robot.
        let mut at: Vec<Position> = vec![(None, None); pb.robots()];
        for s in &self.steps {
            if at[s.robot].0 != s.from || at[s.robot].1.is_some() {
                continue;
            }
            if s.dc <= left {
                left -= s.dc;
                value += s.dg;
                at[s.robot].0 = Some(s.to);
            } else {
                let theta = if s.dc > 0.0 { left / s.dc } else { 1.0 };
                value += theta * s.dg;
                at[s.robot].1 = Some((s.to, theta));
                break;
            }
        }
        for (i, (vertex, frac)) in at.iter().enumerate() {
            let keep = 1.0 - frac.map_or(0.0, |f| f.1);
            if let Some(j) = vertex {
                out.push((i, *j as usize, keep));
            }
            if let Some((j, theta)) = frac {
                out.push((i, *j as usize, *theta));
            }
        }
        value
    }
}

/// Slots per goal in the slot relaxation; the last one takes any number of robots.
const SLOTS: usize = 3;

/// The slot bound. Order the robots on a goal by decreasing `e`; the k-th one adds
/// `w_j S_{k-1} e_ij <= w_j e_ij (1 - e_ij)^(k-1)` because each earlier robot has
/// `1 - e <= 1 - e_ij` (saturating; additive: `w_j e_ij`, at most `w_j` in total). So `W(a)` is at
/// most a matching of robots to slots `(j, k)` with these values, the last slot of a goal open to
/// any number of robots, under the budget. Its Lagrangian dual (slot prices `π`, budget price
/// `λ`) is minimised by subgradient steps; every dual value is a valid bound.
fn slot_bound(pb: &Problem, iterations: u32, target: f64, deadline: Option<Instant>) -> f64 {
    slot_bound_with(pb, iterations, target, deadline, true)
}

/// [`slot_bound`]; `prune = false` looks at every robot in every iteration (the tests' check).
fn slot_bound_with(
    pb: &Problem,
    iterations: u32,
    target: f64,
    deadline: Option<Instant>,
    prune: bool,
) -> f64 {
    let (n, m) = (pb.robots(), pb.goals());
    let sat = pb.objective_kind() == ObjectiveKind::Saturating;
    // Slot capacities per goal: SLOTS-1 single slots, then the rest (or fewer under capacity).
    let slot_cap: Vec<[f64; SLOTS]> = (0..m)
        .map(|j| {
            let u = (pb.capacity(j) as usize).min(n) as f64;
            let mut c = [0.0; SLOTS];
            for (k, ck) in c.iter_mut().enumerate() {
                *ck = if k + 1 < SLOTS {
                    if (k as f64) < u { 1.0 } else { 0.0 }
                } else {
                    (u - (SLOTS - 1) as f64).max(0.0)
                };
            }
            c
        })
        .collect();
    let unlimited = |j: usize| pb.capacity(j) as usize >= n;
    let value = |i: usize, j: usize, k: usize| -> f64 {
        let e = pb.e(i, j);
        let w = pb.weights()[j];
        if sat {
            w * e * (1.0 - e).powi(k as i32)
        } else {
            w * e
        }
    };
    // The slot values of each candidate pair, computed once rather than in every iteration
    // (`powi` was a fifth of a 10 000-robot solve): (goal, cost, value per slot) by robot.
    let mut starts = Vec::with_capacity(n + 1);
    let mut pairs: Vec<(u32, f64, [f64; SLOTS])> = Vec::new();
    for i in 0..n {
        starts.push(pairs.len());
        for &j in pb.candidates(i) {
            let ju = j as usize;
            pairs.push((j, pb.cost(i, ju), std::array::from_fn(|k| value(i, ju, k))));
        }
    }
    starts.push(pairs.len());
    let mut price = vec![[0.0f64; SLOTS]; m];
    let mut lambda = 0.0f64;
    let budget = pb.budget();
    let mut best = f64::INFINITY;
    let mut step_scale = 1.0;
    let mut since_best = 0;
    // Per goal and slot, (value, robot) of the robots that have the goal, best first.
    let mut by_value: Vec<[Vec<(f64, u32)>; SLOTS]> = vec![Default::default(); m];
    for i in 0..n {
        for &(j, _, values) in &pairs[starts[i]..starts[i + 1]] {
            for (k, &v) in values.iter().enumerate() {
                by_value[j as usize][k].push((v, i as u32));
            }
        }
    }
    for ranked in by_value.iter_mut().flatten() {
        ranked.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    }
    let mut contenders: Vec<u32> = Vec::new();
    let mut count = vec![[0.0f64; SLOTS]; m];
    for it in 0..iterations {
        if it > 0 && deadline.is_some_and(|d| Instant::now() >= d) {
            break;
        }
        for c in count.iter_mut() {
            *c = [0.0; SLOTS];
        }
        let mut dual = lambda * budget.unwrap_or(0.0);
        for j in 0..m {
            for k in 0..SLOTS {
                if k + 1 < SLOTS || !unlimited(j) {
                    dual += price[j][k] * slot_cap[j][k];
                }
            }
        }
        let mut spent = 0.0;
        // Only robots with some slot value above its price can pick (costs and the budget
        // price are never negative): per slot a prefix of its robots by value. Few robots pick
        // once the prices have risen, so the others are not looked at; those that can are
        // taken in index order, as the full loop would, so the sums come out the same.
        contenders.clear();
        for (j, slots_of_goal) in by_value.iter().enumerate() {
            for (k, ranked) in slots_of_goal.iter().enumerate() {
                if slot_cap[j][k] <= 0.0 {
                    continue;
                }
                let above = ranked.partition_point(|&(v, _)| v > price[j][k]);
                contenders.extend(ranked[..above].iter().map(|&(_, i)| i));
                if contenders.len() > n {
                    break;
                }
            }
        }
        let everyone = !prune || contenders.len() > n / 4;
        if !everyone {
            contenders.sort_unstable();
            contenders.dedup();
        }
        let robots: &mut dyn Iterator<Item = usize> = if everyone {
            &mut (0..n)
        } else {
            &mut contenders.iter().map(|&i| i as usize)
        };
        for i in robots {
            let mut pick: Option<(f64, usize, usize)> = None;
            for &(j, c, ref values) in &pairs[starts[i]..starts[i + 1]] {
                let j = j as usize;
                for k in 0..SLOTS {
                    if slot_cap[j][k] <= 0.0 {
                        continue;
                    }
                    let v = values[k] - price[j][k] - lambda * c;
                    if v > 0.0 && pick.is_none_or(|p| v > p.0) {
                        pick = Some((v, j, k));
                    }
                }
            }
            if let Some((v, j, k)) = pick {
                dual += v;
                count[j][k] += 1.0;
                spent += pb.cost(i, j);
            }
        }
        if !best.is_finite() || dual < best - 1e-12 * best.abs() {
            best = dual;
            since_best = 0;
        } else {
            since_best += 1;
            if since_best >= 10 {
                step_scale *= 0.5;
                since_best = 0;
            }
        }
        // Subgradient of the dual: capacity minus use per priced slot, budget minus spend.
        let mut norm = 0.0;
        for j in 0..m {
            for k in 0..SLOTS {
                if slot_cap[j][k] > 0.0 && (k + 1 < SLOTS || !unlimited(j)) {
                    let g = slot_cap[j][k] - count[j][k];
                    norm += g * g;
                }
            }
        }
        let gl = budget.map(|b| b - spent);
        if let Some(g) = gl {
            norm += g * g;
        }
        if norm <= 0.0 {
            break;
        }
        let step = step_scale * (dual - target).max(1e-9 * dual.abs()) / norm;
        for j in 0..m {
            for k in 0..SLOTS {
                if slot_cap[j][k] > 0.0 && (k + 1 < SLOTS || !unlimited(j)) {
                    let g = slot_cap[j][k] - count[j][k];
                    price[j][k] = (price[j][k] - step * g).max(0.0);
                }
            }
        }
        if let Some(g) = gl {
            lambda = (lambda - step * g).max(0.0);
        }
    }
    best
}

/// The best bound within `fw_iterations` Frank-Wolfe steps and the deadline (at least one step
/// runs when `fw_iterations > 0`).
pub fn upper_bound(pb: &Problem, fw_iterations: u32, deadline: Option<Instant>) -> Bound {
    let (n, m) = (pb.robots(), pb.goals());
    let total = pb.total_weight();
    if n == 0 || m == 0 {
        return Bound {
            value: 0.0,
            iterations: 0,
        };
    }
    let caps = goal_caps(pb);
    let mut best = total.min(caps.iter().sum());
    let mut oracle = Oracle::new(pb);
    let mut s: Sparse = Vec::new();
    // Union bound: each robot's value alone.
    let single: Vec<f64> = (0..n * m)
        .map(|k| pb.weights()[k % m] * pb.e(k / m, k % m))
        .collect();
    best = best.min(oracle.maximise(pb, &single, &mut s));

    let sat = pb.objective_kind() == ObjectiveKind::Saturating;
    let clamped = (0..n * m).any(|k| pb.e(k / m, k % m) > E_MAX);
    // Two linear goal states: L_j = Σ x (-ln(1-e)) and S_j = Σ x e. The goal's relaxed value is
    // the least of its cap, the log-survival piece (saturating) and the linear piece; a minimum
    // of concave functions is concave, and at 0/1 points it equals the goal's W (the linear
    // piece is never below the saturating value, and exact for a lone robot).
    let log_coef: Vec<f64> = (0..n * m)
        .map(|k| -(1.0 - pb.e(k / m, k % m).min(E_MAX)).ln())
        .collect();
    let lin_coef: Vec<f64> = (0..n * m).map(|k| pb.e(k / m, k % m)).collect();
    let w = pb.weights();
    // Active piece of goal j: 0 = cap, 1 = log-survival, 2 = linear.
    let piece = |j: usize, l: f64, sl: f64| -> (f64, u8) {
        let lin = w[j] * sl.min(1.0);
        let mut best = (caps[j], 0u8);
        if sat {
            let v = w[j] * (1.0 - (-l).exp());
            if v < best.0 {
                best = (v, 1);
            }
        }
        if lin < best.0 {
            best = (lin, 2);
        }
        best
    };
    // Derivative of goal j's value along (dl, ds) at state (l, sl), using the active piece.
    let slope = |j: usize, l: f64, sl: f64, dl: f64, ds: f64| -> f64 {
        match piece(j, l, sl).1 {
            1 => w[j] * (-l).exp() * dl,
            2 if sl < 1.0 => w[j] * ds,
            _ => 0.0,
        }
    };
    let mut x = vec![0.0f64; n * m];
    let (mut al, mut asl) = (vec![0.0f64; m], vec![0.0f64; m]);
    let (mut sl_s, mut ss_s) = (vec![0.0f64; m], vec![0.0f64; m]);
    let mut g = vec![0.0f64; n * m];
    let mut iterations = 0;
    let mut fw_best = f64::INFINITY;
    while iterations < fw_iterations {
        if iterations > 0 && deadline.is_some_and(|d| Instant::now() >= d) {
            break;
        }
        iterations += 1;
        let mut f = 0.0;
        let mut active = vec![(0u8, 0.0f64); m];
        for j in 0..m {
            let (v, p) = piece(j, al[j], asl[j]);
            f += v;
            active[j] = (
                p,
                match p {
                    1 => w[j] * (-al[j]).exp(),
                    2 if asl[j] < 1.0 => w[j],
                    _ => 0.0,
                },
            );
        }
        let mut gx = 0.0;
        for i in 0..n {
            for &j in pb.candidates(i) {
                let k = i * m + j as usize;
                let (p, d) = active[j as usize];
                g[k] = match p {
                    1 => d * log_coef[k],
                    2 => d * lin_coef[k],
                    _ => 0.0,
                };
                gx += g[k] * x[k];
            }
        }
        let gs = oracle.maximise(pb, &g, &mut s);
        fw_best = fw_best.min(f + (gs - gx).max(0.0));
        // Line search on the concave segment x + t (s - x): bisection on the derivative.
        sl_s.fill(0.0);
        ss_s.fill(0.0);
        for &(i, j, v) in &s {
            sl_s[j] += v * log_coef[i * m + j];
            ss_s[j] += v * lin_coef[i * m + j];
        }
        let deriv = |t: f64| -> f64 {
            (0..m)
                .map(|j| {
                    let (dl, ds) = (sl_s[j] - al[j], ss_s[j] - asl[j]);
                    slope(j, al[j] + t * dl, asl[j] + t * ds, dl, ds)
                })
                .sum()
        };
        let t = if deriv(1.0) >= 0.0 {
            1.0
        } else {
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if deriv(mid) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        if t <= 0.0 {
            break;
        }
        for v in x.iter_mut() {
            *v *= 1.0 - t;
        }
        for &(i, j, v) in &s {
            x[i * m + j] += t * v;
        }
        for j in 0..m {
            al[j] += t * (sl_s[j] - al[j]);
            asl[j] += t * (ss_s[j] - asl[j]);
        }
    }
    // The slot dual needs a target for its step length: any feasible W works; the greedy's is
    // cheap and close.
    let target = crate::solver::greedy::best_greedy(pb).0.value();
    best = best.min(slot_bound(
        pb,
        fw_iterations.saturating_mul(3),
        target,
        deadline,
    ));
    if fw_best.is_finite() {
        // Clamping e below 1 lowers f by at most n·1e-9 per unit of weight.
        let slack = if clamped && sat {
            total * n as f64 * 1e-9
        } else {
            0.0
        };
        best = best.min(fw_best + slack);
    }
    // Rounding of the sums: a relative 1e-12 keeps the bound safe.
    Bound {
        value: best * (1.0 + 1e-12) + 1e-12,
        iterations,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::solver::local::tests::crowded_problem;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_pruned_slot_bound_is_the_full_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        for _ in 0..200 {
            let pb = crowded_problem(&mut rng);
            let target = crate::solver::greedy::best_greedy(&pb).0.value();
            let iterations = rng.random_range(1..120);
            let pruned = slot_bound_with(&pb, iterations, target, None, true);
            let full = slot_bound_with(&pb, iterations, target, None, false);
            assert_eq!(pruned.to_bits(), full.to_bits());
        }
    }
}

//! The fully informed particle swarm (Mendes, Kennedy & Neves 2004) on random keys.
//!
//! Each particle holds one real key per (robot, option), options being idle and the robot's
//! candidate goals; a robot takes its argmax option. Every decoded particle is repaired
//! ([`super::repair`]) and its personal best stores keys rewritten so that they decode to the
//! repaired assignment. Velocity update, without self in the neighbourhood `N(i)` (von Neumann
//! torus, or a ring when the swarm size is prime):
//! `v <- chi (v + sum_{k in N(i)} U(0, phi/|N|) (p_k - x))`, `x <- x + v`.
//! The best is polished by descent and an iterated local search runs alongside (memetic PSO).

use super::greedy;
use super::local::{self, Ils};
use super::repair;
use super::{Clock, Run, SolveOptions, TracePoint, WarmStart};
use crate::model::{Evaluator, IDLE, Problem};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Constriction coefficient of Clerc & Kennedy for `phi = 4.1`.
pub const CHI: f64 = 0.729_843_788_128_357_3;
/// Total acceleration.
pub const PHI: f64 = 4.1;
/// Velocity clamp on keys that start in [0, 1].
const VMAX: f64 = 0.5;

/// Where each robot's keys live in a particle.
struct Layout {
    offsets: Vec<usize>,
    dim: usize,
}

impl Layout {
    fn new(pb: &Problem) -> Self {
        let mut offsets = Vec::with_capacity(pb.robots() + 1);
        let mut dim = 0;
        for i in 0..pb.robots() {
            offsets.push(dim);
            dim += 1 + pb.candidates(i).len();
        }
        offsets.push(dim);
        Self { offsets, dim }
    }

    fn keys<'k>(&self, x: &'k [f64], i: usize) -> &'k [f64] {
        &x[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Argmax option per robot (option 0 = idle).
    fn decode(&self, pb: &Problem, x: &[f64], out: &mut [u32]) {
        for (i, slot) in out.iter_mut().enumerate() {
            let keys = self.keys(x, i);
            let mut best = 0;
            for (o, &k) in keys.iter().enumerate().skip(1) {
                if k > keys[best] {
                    best = o;
                }
            }
            *slot = if best == 0 {
                IDLE
            } else {
                pb.candidates(i)[best - 1]
            };
        }
    }

    /// Rewrites `x` so that it decodes to `assign` (swaps the chosen key with the argmax).
    fn encode(&self, pb: &Problem, assign: &[u32], x: &mut [f64]) {
        for (i, &a) in assign.iter().enumerate() {
            let off = self.offsets[i];
            let len = self.offsets[i + 1] - off;
            let want = if a == IDLE {
                0
            } else {
                match pb.candidates(i).binary_search(&a) {
                    Ok(pos) => pos + 1,
                    Err(_) => 0,
                }
            };
            let keys = &mut x[off..off + len];
            let mut best = 0;
            for o in 1..len {
                if keys[o] > keys[best] {
                    best = o;
                }
            }
            if best != want {
                keys.swap(best, want);
                // Strict argmax even when keys tie.
                keys[want] = keys[want].max(keys[best]) + 1e-9;
            }
        }
    }
}

/// Von Neumann neighbours on a `rows x cols` torus (without self), or a ring if `size` is prime.
fn neighbourhoods(size: usize) -> Vec<Vec<usize>> {
    let mut rows = (size as f64).sqrt() as usize;
    while rows > 1 && !size.is_multiple_of(rows) {
        rows -= 1;
    }
    let cols = size / rows.max(1);
    (0..size)
        .map(|p| {
            let mut nb = if rows <= 1 {
                vec![(p + size - 1) % size, (p + 1) % size]
            } else {
                let (r, c) = (p / cols, p % cols);
                vec![
                    ((r + rows - 1) % rows) * cols + c,
                    ((r + 1) % rows) * cols + c,
                    r * cols + (c + cols - 1) % cols,
                    r * cols + (c + 1) % cols,
                ]
            };
            nb.retain(|&k| k != p);
            nb.sort_unstable();
            nb.dedup();
            nb
        })
        .collect()
}

struct Particle {
    x: Vec<f64>,
    v: Vec<f64>,
    best_x: Vec<f64>,
    best_assign: Vec<u32>,
    best_value: f64,
}

/// Shared state of one run.
struct Swarm<'a> {
    pb: &'a Problem,
    layout: Layout,
    particles: Vec<Particle>,
    best_assign: Vec<u32>,
    best_value: f64,
    trace: Vec<TracePoint>,
    decoded: Vec<u32>,
}

impl<'a> Swarm<'a> {
    fn record(&mut self, iteration: u64, clock: &Clock) {
        self.trace.push(TracePoint {
            iteration,
            elapsed: clock.elapsed(),
            objective: self.best_value,
        });
    }

    /// Makes particle `p`'s personal best decode to `assign` with value `value`.
    fn set_personal_best(&mut self, p: usize, assign: &[u32], value: f64) {
        let part = &mut self.particles[p];
        part.best_x.copy_from_slice(&part.x);
        self.layout.encode(self.pb, assign, &mut part.best_x);
        part.best_assign.copy_from_slice(assign);
        part.best_value = value;
    }
}

/// Runs the memetic FIPS. `ub` lets it stop as soon as the answer is proved optimal.
pub(crate) fn run(
    pb: &Problem,
    opts: &SolveOptions,
    warm: &WarmStart,
    clock: &Clock,
    ub: f64,
) -> Run {
    let n = pb.robots();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut ev = Evaluator::new(pb);
    if n == 0 || pb.goals() == 0 {
        return Run {
            assignment: vec![None; n],
            iterations: 0,
            proved: true,
            trace: Vec::new(),
            upper_bound: None,
        };
    }
    let layout = Layout::new(pb);
    let dim = layout.dim;
    let size = opts.swarm_size;
    let proved_at = ub * (1.0 - 1e-12) - 1e-12;

    // Seeds: the greedy answer (polished), then memorised assignments, then random keys mixed
    // with the memory's bias.
    let mut seeds: Vec<Vec<u32>> = Vec::new();
    let (mut g, _) = greedy::best_greedy(pb);
    if opts.local_search {
        local::descend(&mut g, clock);
        let improved = if pb.budget().is_none() {
            let all: Vec<usize> = (0..n).collect();
            let robots = distinct_on_goals(&g, &all);
            local::reassign_optimally(&mut g, &robots)
        } else {
            local::budget_seed(&mut g, &mut rng)
        };
        if improved {
            local::descend(&mut g, clock);
        }
    }
    seeds.push(g.raw_assignment().to_vec());
    for a in warm.assignments.iter().take(size.saturating_sub(2)) {
        ev = Evaluator::from_assignment(pb, a);
        repair::repair(&mut ev);
        if opts.local_search {
            local::descend(&mut ev, clock);
        }
        seeds.push(ev.raw_assignment().to_vec());
    }

    // Random particles start with as many idle robots as the greedy answer has, so that the
    // repair does not have to undo a full random assignment under a tight budget.
    let idle_share = seeds[0].iter().filter(|&&a| a == IDLE).count() as f64 / n as f64;
    let mut particles = Vec::with_capacity(size);
    for p in 0..size {
        let mut x: Vec<f64> = (0..dim).map(|_| rng.random::<f64>()).collect();
        for i in 0..n {
            if rng.random_bool(idle_share) {
                x[layout.offsets[i]] = 1.0 + 0.1 * rng.random::<f64>();
            }
        }
        if let Some(bias) = &warm.key_bias
            && p >= seeds.len()
        {
            let beta = warm.bias_weight.clamp(0.0, 1.0);
            for i in 0..n {
                let off = layout.offsets[i];
                x[off] *= 1.0 - beta;
                for (o, &j) in pb.candidates(i).iter().enumerate() {
                    let b = bias.get(i).and_then(|r| r.get(j as usize)).copied();
                    let b = b.unwrap_or(0.0).clamp(0.0, 1.0);
                    x[off + 1 + o] = (1.0 - beta) * x[off + 1 + o] + beta * b;
                }
            }
        }
        let v: Vec<f64> = (0..dim).map(|_| rng.random_range(-0.1..0.1)).collect();
        particles.push(Particle {
            best_x: x.clone(),
            x,
            v,
            best_assign: vec![IDLE; n],
            best_value: f64::NEG_INFINITY,
        });
    }
    let mut swarm = Swarm {
        pb,
        layout,
        particles,
        best_assign: seeds[0].clone(),
        best_value: f64::NEG_INFINITY,
        trace: Vec::new(),
        decoded: vec![IDLE; n],
    };
    for p in 0..size {
        let assign = if p < seeds.len() {
            seeds[p].clone()
        } else {
            swarm
                .layout
                .decode(pb, &swarm.particles[p].x, &mut swarm.decoded);
            ev.set_raw(&swarm.decoded);
            repair::repair(&mut ev);
            ev.raw_assignment().to_vec()
        };
        ev.set_raw(&assign);
        let value = ev.value();
        swarm.set_personal_best(p, &assign, value);
        if p < seeds.len() {
            // Seeds also move from where they were found.
            let part = &mut swarm.particles[p];
            part.x.copy_from_slice(&part.best_x);
        }
        if value > swarm.best_value {
            swarm.best_value = value;
            swarm.best_assign.copy_from_slice(&assign);
        }
    }
    swarm.record(0, clock);
    ev.set_raw(&swarm.best_assign);
    let mut ils = Ils::new(&ev);
    let hoods = neighbourhoods(size);
    let mut iteration = 0u64;
    let mut last_improvement = 0u64;
    let mut proved = swarm.best_value >= proved_at;
    // Split the work about evenly between the swarm and the iterated local search: a swarm
    // step costs about size·dim·|N| key updates, a kick about one descent pass (n·candidates
    // moves plus n²/2 swaps). Deterministic, so a fixed seed and iteration budget replay.
    let kicks_per_iteration = {
        let swarm_work = (size * dim * 4) as f64;
        let kick_work = (dim + n * n / 2) as f64;
        (swarm_work / kick_work).round().clamp(1.0, 50.0) as usize
    };

    while !proved && iteration < opts.max_iterations && !clock.expired() {
        iteration += 1;
        let mut improved = false;
        for (p, hood) in hoods.iter().enumerate() {
            let coef = PHI / hood.len() as f64;
            // Take p's position out; its neighbours (never p itself) stay readable.
            let mut x = std::mem::take(&mut swarm.particles[p].x);
            let mut v = std::mem::take(&mut swarm.particles[p].v);
            for d in 0..dim {
                let xd = x[d];
                let mut pull = 0.0;
                for &k in hood {
                    pull += rng.random::<f64>() * coef * (swarm.particles[k].best_x[d] - xd);
                }
                let vd = (CHI * (v[d] + pull)).clamp(-VMAX, VMAX);
                v[d] = vd;
                x[d] = xd + vd;
            }
            swarm.layout.decode(pb, &x, &mut swarm.decoded);
            {
                let part = &mut swarm.particles[p];
                part.x = x;
                part.v = v;
            }
            ev.set_raw(&swarm.decoded);
            repair::repair(&mut ev);
            let value = ev.value();
            if value > swarm.particles[p].best_value {
                let assign = ev.raw_assignment().to_vec();
                swarm.set_personal_best(p, &assign, value);
            }
            if value > swarm.best_value + local::epsilon(&ev) {
                if opts.local_search {
                    local::descend(&mut ev, clock);
                    let assign = ev.raw_assignment().to_vec();
                    let value = ev.value();
                    swarm.set_personal_best(p, &assign, value);
                }
                swarm.best_value = ev.value();
                swarm.best_assign.copy_from_slice(ev.raw_assignment());
                ils.offer(&swarm.best_assign, swarm.best_value);
                improved = true;
            }
            if clock.expired() {
                break;
            }
        }
        if opts.local_search {
            for _ in 0..kicks_per_iteration {
                if clock.expired() {
                    break;
                }
                if ils.kick(&mut ev, &mut rng, clock) {
                    let (assign, value) = ils.best();
                    if value > swarm.best_value + local::epsilon(&ev) {
                        swarm.best_value = value;
                        swarm.best_assign.copy_from_slice(assign);
                        // The ILS's find joins the swarm in place of the worst personal best.
                        let worst = (0..size)
                            .min_by(|&a, &b| {
                                swarm.particles[a]
                                    .best_value
                                    .total_cmp(&swarm.particles[b].best_value)
                            })
                            .unwrap_or(0);
                        let assign = assign.to_vec();
                        swarm.set_personal_best(worst, &assign, value);
                        improved = true;
                    }
                }
            }
        }
        if improved {
            last_improvement = iteration;
            swarm.record(iteration, clock);
            proved = swarm.best_value >= proved_at;
        }
        if opts
            .stall_iterations
            .is_some_and(|s| iteration - last_improvement >= s)
        {
            break;
        }
    }
    ev.set_raw(&swarm.best_assign);
    Run {
        assignment: ev.assignment(),
        iterations: iteration,
        proved,
        trace: swarm.trace,
        upper_bound: None,
    }
}

/// All idle robots plus one robot per occupied goal (the first in `robots` order).
fn distinct_on_goals(ev: &Evaluator<'_>, robots: &[usize]) -> Vec<usize> {
    let mut taken = vec![false; ev.problem().goals()];
    robots
        .iter()
        .copied()
        .filter(|&i| match ev.goal_of(i) {
            None => true,
            Some(j) => !std::mem::replace(&mut taken[j], true),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbourhoods_exclude_self_and_are_symmetric() {
        for size in [2, 3, 4, 6, 7, 20, 25] {
            let h = neighbourhoods(size);
            for (p, nb) in h.iter().enumerate() {
                assert!(!nb.contains(&p));
                assert!(!nb.is_empty());
                for &k in nb {
                    assert!(h[k].contains(&p), "size {size}: {p} -> {k}");
                }
            }
        }
        assert_eq!(neighbourhoods(20)[0].len(), 4);
    }
}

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

/// Seeds: the greedy answer (polished), then memorised assignments (repaired and polished).
fn seeds(
    pb: &Problem,
    opts: &SolveOptions,
    warm: &WarmStart,
    clock: &Clock,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<u32>> {
    let n = pb.robots();
    let mut seeds: Vec<Vec<u32>> = Vec::new();
    let (mut g, _) = greedy::best_greedy(pb);
    if opts.local_search {
        local::descend(&mut g, clock);
        let improved = if pb.budget().is_none() {
            let all: Vec<usize> = (0..n).collect();
            let robots = distinct_on_goals(&g, &all);
            local::reassign_optimally(&mut g, &robots)
        } else {
            local::budget_seed(&mut g, rng)
        };
        if improved {
            local::descend(&mut g, clock);
        }
    }
    seeds.push(g.raw_assignment().to_vec());
    for a in warm
        .assignments
        .iter()
        .take(opts.swarm_size.saturating_sub(2))
    {
        let mut ev = Evaluator::from_assignment(pb, a);
        repair::repair(&mut ev);
        if opts.local_search {
            local::descend(&mut ev, clock);
        }
        seeds.push(ev.raw_assignment().to_vec());
    }
    seeds
}

/// Random particles. They start with as many idle robots as the greedy answer has, so that the
/// repair does not have to undo a full random assignment under a tight budget; particles past
/// the seeds mix the memory's bias into their keys.
fn random_particles(
    pb: &Problem,
    layout: &Layout,
    size: usize,
    idle_share: f64,
    warm: &WarmStart,
    seeds: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Particle> {
    let (n, dim) = (pb.robots(), layout.dim);
    let mut particles = Vec::with_capacity(size);
    for p in 0..size {
        let mut x: Vec<f64> = (0..dim).map(|_| rng.random::<f64>()).collect();
        for i in 0..n {
            if rng.random_bool(idle_share) {
                x[layout.offsets[i]] = 1.0 + 0.1 * rng.random::<f64>();
            }
        }
        if let Some(bias) = &warm.key_bias
            && p >= seeds
        {
            mix_bias(pb, layout, bias, warm.bias_weight, &mut x);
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
    particles
}

/// Mixes the per (robot, goal) preference `bias` into keys `x` with weight `weight`.
fn mix_bias(pb: &Problem, layout: &Layout, bias: &[Vec<f64>], weight: f64, x: &mut [f64]) {
    let beta = weight.clamp(0.0, 1.0);
    for i in 0..pb.robots() {
        let off = layout.offsets[i];
        x[off] *= 1.0 - beta;
        for (o, &j) in pb.candidates(i).iter().enumerate() {
            let b = bias.get(i).and_then(|r| r.get(j as usize)).copied();
            let b = b.unwrap_or(0.0).clamp(0.0, 1.0);
            x[off + 1 + o] = (1.0 - beta) * x[off + 1 + o] + beta * b;
        }
    }
}

/// Split the work about evenly between the swarm and the iterated local search: a swarm step
/// costs about size·dim·|N| key updates, a kick about one descent pass (n·candidates moves plus
/// n²/2 swaps). Deterministic, so a fixed seed and iteration budget replay.
fn kicks_per_iteration(size: usize, dim: usize, n: usize) -> usize {
    let swarm_work = (size * dim * 4) as f64;
    let kick_work = (dim + n * n / 2) as f64;
    (swarm_work / kick_work).round().clamp(1.0, 50.0) as usize
}

impl<'a> Swarm<'a> {
    /// Personal bests of the initial swarm: seeds as given, the others decoded and repaired.
    fn init_bests(&mut self, seeds: &[Vec<u32>], ev: &mut Evaluator<'a>) {
        for p in 0..self.particles.len() {
            let assign = if p < seeds.len() {
                seeds[p].clone()
            } else {
                self.layout
                    .decode(self.pb, &self.particles[p].x, &mut self.decoded);
                ev.set_raw(&self.decoded);
                repair::repair(ev);
                ev.raw_assignment().to_vec()
            };
            ev.set_raw(&assign);
            let value = ev.value();
            self.set_personal_best(p, &assign, value);
            if p < seeds.len() {
                // Seeds also move from where they were found.
                let part = &mut self.particles[p];
                part.x.copy_from_slice(&part.best_x);
            }
            if value > self.best_value {
                self.best_value = value;
                self.best_assign.copy_from_slice(&assign);
            }
        }
    }

    /// Moves particle `p` by the FIPS rule and decodes it into `self.decoded`.
    fn fly(&mut self, p: usize, hood: &[usize], rng: &mut ChaCha8Rng) {
        let coef = PHI / hood.len() as f64;
        // Take p's position out; its neighbours (never p itself) stay readable.
        let mut x = std::mem::take(&mut self.particles[p].x);
        let mut v = std::mem::take(&mut self.particles[p].v);
        let dim = self.layout.dim;
        // The neighbours' bests as slices, looked up once per flight rather than per key.
        let bests: Vec<&[f64]> = hood
            .iter()
            .map(|&k| &self.particles[k].best_x[..dim])
            .collect();
        for (d, (xd, vd)) in x[..dim].iter_mut().zip(&mut v[..dim]).enumerate() {
            let mut pull = 0.0;
            for best in &bests {
                pull += rng.random::<f64>() * coef * (best[d] - *xd);
            }
            *vd = (CHI * (*vd + pull)).clamp(-VMAX, VMAX);
            *xd += *vd;
        }
        self.layout.decode(self.pb, &x, &mut self.decoded);
        let part = &mut self.particles[p];
        part.x = x;
        part.v = v;
    }

    /// One swarm iteration: every particle flies, is repaired and updates the bests (a new
    /// global best is polished and offered to the ILS). Returns whether the best improved.
    fn iterate(
        &mut self,
        hoods: &[Vec<usize>],
        ev: &mut Evaluator<'a>,
        ils: &mut Ils,
        ctx: (&SolveOptions, &Clock, &mut ChaCha8Rng),
    ) -> bool {
        let (opts, clock, rng) = ctx;
        let mut improved = false;
        for (p, hood) in hoods.iter().enumerate() {
            self.fly(p, hood, rng);
            ev.set_raw(&self.decoded);
            repair::repair(ev);
            let value = ev.value();
            if value > self.particles[p].best_value {
                let assign = ev.raw_assignment().to_vec();
                self.set_personal_best(p, &assign, value);
            }
            if value > self.best_value + local::epsilon(ev) {
                if opts.local_search {
                    local::descend(ev, clock);
                    let assign = ev.raw_assignment().to_vec();
                    let value = ev.value();
                    self.set_personal_best(p, &assign, value);
                }
                self.best_value = ev.value();
                self.best_assign.copy_from_slice(ev.raw_assignment());
                ils.offer(&self.best_assign, self.best_value);
                improved = true;
            }
            if clock.expired() {
                break;
            }
        }
        improved
    }

    /// `kicks` ILS kicks; a find better than the swarm's best joins the swarm in place of the
    /// worst personal best. Returns whether the best improved.
    fn ils_round(
        &mut self,
        kicks: usize,
        ev: &mut Evaluator<'a>,
        ils: &mut Ils,
        clock: &Clock,
        rng: &mut ChaCha8Rng,
    ) -> bool {
        let mut improved = false;
        for _ in 0..kicks {
            if clock.expired() {
                break;
            }
            if !ils.kick(ev, rng, clock) {
                continue;
            }
            let (assign, value) = ils.best();
            if value > self.best_value + local::epsilon(ev) {
                self.best_value = value;
                self.best_assign.copy_from_slice(assign);
                let worst = (0..self.particles.len())
                    .min_by(|&a, &b| {
                        self.particles[a]
                            .best_value
                            .total_cmp(&self.particles[b].best_value)
                    })
                    .unwrap_or(0);
                let assign = assign.to_vec();
                self.set_personal_best(worst, &assign, value);
                improved = true;
            }
        }
        improved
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
    let (dim, size) = (layout.dim, opts.swarm_size);
    let proved_at = ub * (1.0 - 1e-12) - 1e-12;
    let seeds = seeds(pb, opts, warm, clock, &mut rng);
    let idle_share = seeds[0].iter().filter(|&&a| a == IDLE).count() as f64 / n as f64;
    let particles = random_particles(pb, &layout, size, idle_share, warm, seeds.len(), &mut rng);
    let mut swarm = Swarm {
        pb,
        layout,
        particles,
        best_assign: seeds[0].clone(),
        best_value: f64::NEG_INFINITY,
        trace: Vec::new(),
        decoded: vec![IDLE; n],
    };
    let mut ev = Evaluator::new(pb);
    swarm.init_bests(&seeds, &mut ev);
    swarm.record(0, clock);
    ev.set_raw(&swarm.best_assign);
    let mut ils = Ils::new(&ev);
    let hoods = neighbourhoods(size);
    let (mut iteration, mut last_improvement) = (0u64, 0u64);
    let mut proved = swarm.best_value >= proved_at;
    let kicks = kicks_per_iteration(size, dim, n);
    while !proved && iteration < opts.max_iterations && !clock.expired() {
        iteration += 1;
        let mut improved = swarm.iterate(&hoods, &mut ev, &mut ils, (opts, clock, &mut rng));
        if opts.local_search {
            improved |= swarm.ils_round(kicks, &mut ev, &mut ils, clock, &mut rng);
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

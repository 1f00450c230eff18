//! The weapon–target form with copies (the WTA files with μ > 1 uses per weapon): robots with
//! identical rows are one weapon with a count, and the search runs on counts.
//!
//! Start: the greedy answer (and memorised ones), descended by shifts and swaps. Then an
//! iterated local search: a kick lifts the copies of a few weapons that compete for the same
//! targets and puts them back greedily with noise; descent; then the multi-weapon
//! neighbourhood ([`vlsn`]) on sets grown from the kicked weapons. The convex relaxation
//! ([`relax`]) gives a lower bound on the surviving value, reported as the upper bound on `W`.

mod assign;
mod moves;
mod relax;
pub mod shots;
#[cfg(test)]
mod tests;
mod vlsn;

pub use shots::{Weapons, weapons_if_applicable};

use super::{Clock, Run, SolveOptions, TracePoint, WarmStart, greedy};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shots::Shots;
use vlsn::Reoptimiser;

/// Largest number of `(state, choice)` pairs of one DP step of the multi-weapon neighbourhood
/// (10 000 = four weapons of three uses).
const MAX_PAIRS: usize = 10_000;
/// Targets beyond their current ones that each weapon of a reoptimised set may move to.
const EXTRA_TARGETS: usize = 3;
/// Kicks without a new best of the current walk after which a new walk starts from a strong
/// perturbation of the best ([`Search::new_walk`]). Returning to the best was not enough:
/// 100×200×2 with seed 2 stayed on S = 116.5615 for all of 700 kicks (3 s). Chosen, with
/// [`WALK_SHARE_MIN`]..[`WALK_SHARE_MAX`], from a few 3 s runs of the copy search on that file
/// (the settings tried are in the planner README); not tuned further.
const NEW_WALK_AFTER: u64 = 40;
/// Range of the share of the weapons a new walk lifts and puts back. Strong: lifting 10–30 %
/// of them led back to 116.5615.
const WALK_SHARE_MIN: f64 = 0.5;
const WALK_SHARE_MAX: f64 = 1.0;
/// Failed large assignment steps in a row that end a new walk's start.
const WALK_POLISH_FAILS: u32 = 3;
/// Kicks without a new best after which a search without walks returns to its best.
const RESTART_AFTER: u64 = 200;
/// Share of kicks followed by a weapon step (every copy of a random set of weapons matched).
const WEAPON_STEP_SHARE: f64 = 0.3;
/// Share of kicks that end with a multi-weapon reoptimisation.
const DP_SHARE: f64 = 0.1;
/// Share of kicks whose assignment step lifts [`MAX_LIFTED`] copies instead of a local few.
const LARGE_STEP_SHARE: f64 = 0.3;
/// Most copies a local assignment step lifts (besides the kicked targets).
const LOCAL_LIFTED: usize = 60;
/// Most copies one assignment step lifts (the Hungarian method is cubic in them: 250 copies
/// onto their best targets take about 20 ms).
const MAX_LIFTED: usize = 250;
/// Share of kicks that end with a forced shift repaired by a matching ([`assign::shift_and_reassign`]).
const SHIFT_STEP_SHARE: f64 = 0.3;
/// Cheapest shifts a forced one is drawn from.
const SHIFT_CANDIDATES: usize = 50;
/// Cheapest forced shifts the polish of a start tries in order.
const POLISH_SHIFTS: usize = 5;
/// Range of the share of occupied targets a large assignment step lifts a copy from.
const LARGE_SHARE_MIN: f64 = 0.6;
const LARGE_SHARE_MAX: f64 = 0.95;

/// `(state, choice)` pairs of one DP step over weapons with these uses.
fn pairs(mu: &[u32]) -> usize {
    mu.iter()
        .map(|&u| (u as usize + 1) * (u as usize + 2) / 2)
        .product()
}

/// Improvements below this (relative to Σw) are noise.
fn epsilon(s: &Shots<'_>) -> f64 {
    1e-12 * s.pb.total_weight().max(1.0)
}

/// The search state besides the two solutions.
struct Search<'a> {
    weapons: &'a Weapons,
    rng: ChaCha8Rng,
    reopt: Reoptimiser,
    dirty: Vec<bool>,
    eps: f64,
    /// Kicks since the current walk's last new best.
    since_best: u64,
    /// [`NEW_WALK_AFTER`], or `u64::MAX` without walks (a search that polishes another
    /// solver's answer returns to its best after [`RESTART_AFTER`] kicks instead).
    walk_after: u64,
}

impl<'a> Search<'a> {
    /// A search seeded with `seed` over the problem of `s`, with new walks or without.
    fn new(weapons: &'a Weapons, seed: u64, s: &Shots<'_>, walks: bool) -> Self {
        Self {
            weapons,
            rng: ChaCha8Rng::seed_from_u64(seed),
            reopt: Reoptimiser::default(),
            dirty: vec![true; s.m],
            eps: epsilon(s),
            since_best: 0,
            walk_after: if walks { NEW_WALK_AFTER } else { u64::MAX },
        }
    }

    /// Grows a set of weapons from `seed` through shared targets: a member's target, then a
    /// weapon shooting at it, while the DP stays within its limits.
    fn grow_set(&mut self, s: &Shots<'_>, seed: usize, out: &mut Vec<usize>) {
        out.clear();
        out.push(seed);
        let nw = s.weapons();
        for _ in 0..4 * nw.min(16) {
            let w = out[self.rng.random_range(0..out.len())];
            let on: Vec<usize> = (0..s.m).filter(|&j| s.count(w, j) > 0).collect();
            let Some(&t) = on.get(self.rng.random_range(0..on.len().max(1))) else {
                break;
            };
            let shooters: Vec<usize> = (0..nw)
                .filter(|&k| s.count(k, t) > 0 && !out.contains(&k))
                .collect();
            let next = if shooters.is_empty() {
                self.rng.random_range(0..nw)
            } else {
                shooters[self.rng.random_range(0..shooters.len())]
            };
            if out.contains(&next) {
                continue;
            }
            let mut mu: Vec<u32> = out.iter().map(|&k| s.mu[k]).collect();
            mu.push(s.mu[next]);
            if pairs(&mu) > MAX_PAIRS || vlsn::states(&mu) > vlsn::MAX_STATES {
                break;
            }
            out.push(next);
        }
    }

    /// Multi-weapon reoptimisation of sets grown from each of `seeds`. Returns whether `S` fell.
    fn reoptimise(&mut self, s: &mut Shots<'_>, seeds: &[usize]) -> bool {
        let mut set = Vec::new();
        let mut improved = false;
        for &w in seeds {
            self.grow_set(s, w, &mut set);
            improved |= self
                .reopt
                .run(s, &set, EXTRA_TARGETS, &mut self.dirty, self.eps);
        }
        if improved {
            moves::descend(s, &mut self.dirty, self.eps);
        }
        improved
    }

    /// Assignment step on `size` random targets that have copies on them, plus `with`.
    fn assign_step(&mut self, s: &mut Shots<'_>, size: usize, with: &[usize]) -> bool {
        let mut targets: Vec<usize> = with.to_vec();
        let mut others: Vec<usize> = (0..s.m)
            .filter(|&t| !with.contains(&t) && s.surv[t] < 1.0)
            .collect();
        super::local::shuffle(&mut others, &mut self.rng);
        targets.extend(others.into_iter().take(size.saturating_sub(targets.len())));
        let improved = assign::reassign(s, &targets, &mut self.rng, &mut self.dirty, self.eps);
        if improved {
            moves::descend(s, &mut self.dirty, self.eps);
        }
        improved
    }

    /// Copies a large assignment step lifts: a random share of the occupied targets (never all
    /// of them: a target that keeps its copy can take a second one, so the matching can make
    /// a new double target; with every target lifted each keeps at most one copy).
    fn large_size(&mut self, s: &Shots<'_>) -> usize {
        let occupied = s.surv.iter().filter(|&&v| v < 1.0).count();
        let share = self.rng.random_range(LARGE_SHARE_MIN..LARGE_SHARE_MAX);
        ((occupied as f64 * share) as usize).clamp(1, MAX_LIFTED)
    }

    /// Lifts every copy of a random tenth to quarter of the weapons and matches them back.
    fn weapon_step(&mut self, s: &mut Shots<'_>) -> bool {
        let nw = s.weapons();
        let mut all: Vec<usize> = (0..nw).collect();
        super::local::shuffle(&mut all, &mut self.rng);
        let most = (MAX_LIFTED / s.mu.iter().copied().max().unwrap_or(1).max(1) as usize).max(1);
        let k = self
            .rng
            .random_range(nw.div_ceil(10)..=nw.div_ceil(4))
            .min(most);
        all.truncate(k.max(1));
        let improved = assign::reassign_weapons(s, &all, &mut self.dirty, self.eps);
        if improved {
            moves::descend(s, &mut self.dirty, self.eps);
        }
        improved
    }

    /// Local optimum of shifts, swaps, assignment steps (until three in a row fail), the
    /// cheapest forced shifts and reoptimisation of a set around every weapon.
    fn polish(&mut self, s: &mut Shots<'_>) {
        self.dirty.fill(true);
        moves::descend(s, &mut self.dirty, self.eps);
        let mut fails = 0;
        while fails < 3 {
            let size = self.large_size(s);
            if self.assign_step(s, size, &[]) {
                fails = 0;
            } else {
                fails += 1;
            }
        }
        // The cheapest forced shifts, in order, from the first again after each success.
        let (mut rank, mut successes) = (0, 0);
        while rank < POLISH_SHIFTS && successes < POLISH_SHIFTS * 4 {
            if self.shift_step(s, Some(rank)) {
                (rank, successes) = (0, successes + 1);
            } else {
                rank += 1;
            }
        }
        let all: Vec<usize> = (0..s.weapons()).collect();
        self.reoptimise(s, &all);
        s.recompute();
    }

    /// Iterated local search from `cur` for at most `kicks` kicks; `best` holds the best found
    /// (it must start no worse than `cur`). `found` is called on each new best and returns
    /// whether the search may stop (proved optimal). Returns the kicks made.
    fn ils<'p>(
        &mut self,
        cur: &mut Shots<'p>,
        best: &mut Shots<'p>,
        kicks: u64,
        stall: Option<u64>,
        clock: &Clock,
        found: &mut dyn FnMut(u64, &Shots<'_>) -> bool,
    ) -> u64 {
        let mut prev = cur.clone();
        // The best of the current walk; a new walk starts from a strong perturbation of the
        // overall best when this one stalls.
        let mut walk = cur.clone();
        let (mut iteration, mut last_improvement) = (0u64, 0u64);
        self.since_best = 0;
        while iteration < kicks && !clock.expired() {
            iteration += 1;
            prev.copy_from(cur);
            self.kick(cur);
            if iteration.is_multiple_of(64) {
                cur.recompute();
            }
            if cur.value < walk.value - self.eps {
                cur.recompute();
                walk.copy_from(cur);
                self.since_best = 0;
                if cur.value < best.value - self.eps {
                    best.copy_from(cur);
                    last_improvement = iteration;
                    if found(iteration, best) {
                        break;
                    }
                }
            } else {
                self.since_best += 1;
                let slack = if self.rng.random_bool(0.1) {
                    1e-3 * best.value
                } else {
                    0.0
                };
                // Accept non-worsening kicks, now and then one a little worse; a new walk when
                // this one stalls.
                if self.since_best >= self.walk_after {
                    self.new_walk(cur, best, clock);
                    walk.copy_from(cur);
                    self.since_best = 0;
                    if cur.value < best.value - self.eps {
                        best.copy_from(cur);
                        last_improvement = iteration;
                        if found(iteration, best) {
                            break;
                        }
                    }
                } else if self.since_best.is_multiple_of(RESTART_AFTER) {
                    cur.copy_from(&walk);
                } else if cur.value > prev.value + slack + self.eps {
                    cur.copy_from(&prev);
                }
            }
            if stall.is_some_and(|s| iteration - last_improvement >= s) {
                break;
            }
        }
        iteration
    }

    /// The `k` shifts of one copy that raise `S` least, cheapest first: `(rise, weapon, from,
    /// to)`.
    fn cheapest_shifts(s: &Shots<'_>, k: usize) -> Vec<(f64, usize, usize, usize)> {
        let by_rise =
            |x: &(f64, usize, usize, usize), y: &(f64, usize, usize, usize)| x.0.total_cmp(&y.0);
        // At most 2k kept at a time (copies × targets shifts would be megabytes at 250×500×3):
        // when full, the k cheapest stay and the k-th becomes the cut-off.
        let mut kept = Vec::with_capacity(2 * k);
        let mut cutoff = f64::INFINITY;
        if k == 0 {
            return kept;
        }
        for w in 0..s.weapons() {
            for a in (0..s.m).filter(|&a| s.count(w, a) > 0) {
                let loss = s.loss(w, a);
                for b in (0..s.m).filter(|&b| b != a) {
                    let g = s.gain(w, b);
                    if g > 0.0 && loss - g < cutoff {
                        kept.push((loss - g, w, a, b));
                        if kept.len() == 2 * k {
                            kept.select_nth_unstable_by(k - 1, by_rise);
                            kept.truncate(k);
                            cutoff = kept[k - 1].0;
                        }
                    }
                }
            }
        }
        kept.sort_by(by_rise);
        kept.truncate(k);
        kept
    }

    /// One forced shift, the one of `rank` among the cheapest or one drawn from them, repaired
    /// by a large assignment step.
    fn shift_step(&mut self, s: &mut Shots<'_>, rank: Option<usize>) -> bool {
        let shifts = Self::cheapest_shifts(s, SHIFT_CANDIDATES);
        // The cheapest are the likeliest to be repaired into a gain: a pick biased to them.
        let u: f64 = self.rng.random();
        let k = rank.unwrap_or((u * u * u * shifts.len() as f64) as usize);
        let Some(&(_, w, a, b)) = shifts.get(k) else {
            return false;
        };
        let size = self.large_size(s);
        let mut targets: Vec<usize> = (0..s.m).filter(|&t| t != b && s.surv[t] < 1.0).collect();
        super::local::shuffle(&mut targets, &mut self.rng);
        targets.truncate(size.saturating_sub(1));
        targets.push(b);
        let improved = assign::shift_and_reassign(
            s,
            (w, a, b),
            &targets,
            &mut self.rng,
            &mut self.dirty,
            self.eps,
        );
        if improved {
            moves::descend(s, &mut self.dirty, self.eps);
        }
        improved
    }

    /// A new walk: `cur` becomes `best` with every copy of a random share of the weapons
    /// lifted and put back greedily with noise, then descended and matched.
    fn new_walk<'p>(&mut self, cur: &mut Shots<'p>, best: &Shots<'p>, clock: &Clock) {
        cur.copy_from(best);
        let nw = cur.weapons();
        let mut all: Vec<usize> = (0..nw).collect();
        super::local::shuffle(&mut all, &mut self.rng);
        let share = self.rng.random_range(WALK_SHARE_MIN..=WALK_SHARE_MAX);
        all.truncate(((nw as f64 * share).ceil() as usize).clamp(1, nw));
        cur.lift_weapons(&all, &mut self.dirty);
        let noise = self.rng.random_range(0.0..0.5);
        moves::place_free(cur, &all, noise, &mut self.rng, self.eps);
        self.dirty.fill(true);
        moves::descend(cur, &mut self.dirty, self.eps);
        let mut fails = 0;
        while fails < WALK_POLISH_FAILS && !clock.expired() {
            let size = self.large_size(cur);
            if self.assign_step(cur, size, &[]) {
                fails = 0;
            } else {
                fails += 1;
            }
        }
        cur.recompute();
    }

    /// One kick from `cur`: lift a few competing weapons, put them back greedily with noise,
    /// descend and reoptimise around them.
    fn kick(&mut self, s: &mut Shots<'_>) {
        let nw = s.weapons();
        let mut lifted = Vec::new();
        let seed = self.rng.random_range(0..nw);
        self.grow_set(s, seed, &mut lifted);
        let keep = self
            .rng
            .random_range(1..=lifted.len().min(2 + (self.since_best / 50) as usize));
        lifted.truncate(keep.max(1));
        s.lift_weapons(&lifted, &mut self.dirty);
        let noise = self.rng.random_range(0.0..0.5);
        moves::place_free(s, &lifted, noise, &mut self.rng, self.eps);
        for &w in &lifted {
            for j in 0..s.m {
                if s.count(w, j) > 0 {
                    self.dirty[j] = true;
                }
            }
        }
        moves::descend(s, &mut self.dirty, self.eps);
        let touched: Vec<usize> = (0..s.m)
            .filter(|&j| lifted.iter().any(|&w| s.count(w, j) > 0))
            .collect();
        // Mostly a local step around the kick; now and then a large one over the whole field.
        let size = if self.rng.random_bool(LARGE_STEP_SHARE) {
            self.large_size(s)
        } else {
            self.rng
                .random_range(touched.len()..=touched.len().max(LOCAL_LIFTED))
        };
        self.assign_step(s, size, &touched);
        if self.rng.random_bool(WEAPON_STEP_SHARE) {
            self.weapon_step(s);
        }
        if self.rng.random_bool(DP_SHARE) {
            self.reoptimise(s, &lifted[..1]);
        }
        if self.rng.random_bool(SHIFT_STEP_SHARE) {
            self.shift_step(s, None);
        }
    }
}

/// The start: the better of the greedy answer and the memorised assignments, counted.
fn start<'a>(pb: &'a crate::model::Problem, weapons: &Weapons, warm: &WarmStart) -> Shots<'a> {
    let (g, _) = greedy::best_greedy(pb);
    let mut best = Shots::from_raw(pb, weapons, g.raw_assignment());
    for a in &warm.assignments {
        let raw: Vec<u32> = (0..pb.robots())
            .map(|i| {
                a.get(i)
                    .copied()
                    .flatten()
                    .filter(|&j| j < pb.goals())
                    .map_or(crate::model::IDLE, |j| j as u32)
            })
            .collect();
        let s = Shots::from_raw(pb, weapons, &raw);
        if s.value < best.value {
            best = s;
        }
    }
    best
}

/// Runs the copy search. `ub` (on `W`) lets it stop once the answer is proved optimal; the
/// returned run carries the convex relaxation's bound. `walks`: start new walks when the
/// search stalls (its own search); without, it stays around the best it has (the polish of
/// another solver's answer at the end of the hybrid).
pub(crate) fn run(
    pb: &crate::model::Problem,
    weapons: &Weapons,
    opts: &SolveOptions,
    warm: &WarmStart,
    clock: &Clock,
    ub: f64,
    walks: bool,
) -> Run {
    let total = pb.total_weight();
    let mut cur = start(pb, weapons, warm);
    let mut search = Search::new(weapons, opts.seed, &cur, walks);
    let mut trace = Vec::new();
    let record = |trace: &mut Vec<TracePoint>, iteration: u64, s: &Shots<'_>| {
        trace.push(TracePoint {
            iteration,
            elapsed: clock.elapsed(),
            objective: total - s.value,
        });
    };
    let greedy_value = cur.value;
    if opts.local_search {
        search.polish(&mut cur);
    }
    tracing::debug!(
        greedy = greedy_value,
        polished = cur.value,
        elapsed_ms = clock.elapsed().as_secs_f64() * 1e3,
        "copies: start"
    );
    let proved_at = ub * (1.0 - 1e-12) - 1e-12;
    // The search gets 95 % of the limit; the lower bound, from the best answer, the rest.
    let search_clock = clock.shortened(0.95);
    let mut best = cur.clone();
    record(&mut trace, 0, &best);
    let mut iteration = 0u64;
    let mut proved = total - best.value >= proved_at;
    if opts.local_search && !proved {
        iteration = search.ils(
            &mut cur,
            &mut best,
            opts.max_iterations,
            opts.stall_iterations,
            &search_clock,
            &mut |it, b| {
                record(&mut trace, it, b);
                total - b.value >= proved_at
            },
        );
        proved = total - best.value >= proved_at;
    }
    let lower = relax::survival_lower_bound(&best, opts.bound_iterations, &|| clock.expired());
    let ub = ub.min(total - lower.max(0.0));
    tracing::debug!(
        lower,
        best = best.value,
        kicks = iteration,
        dp_calls = search.reopt.calls,
        dp_improved = search.reopt.improved,
        "copies: done"
    );
    let raw = best.to_raw(search.weapons);
    Run {
        assignment: raw
            .iter()
            .map(|&a| (a != crate::model::IDLE).then_some(a as usize))
            .collect(),
        iterations: iteration,
        proved,
        trace,
        upper_bound: Some(ub),
    }
}

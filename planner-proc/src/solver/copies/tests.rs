//! Tests of the copy search: counts against the robots' naive objective, every neighbourhood
//! never worse, the multi-weapon DP against brute force, the lower bound below brute-force
//! optima, the whole search exact on tiny instances and deterministic.

use super::shots::{Shots, Weapons, weapons_if_applicable};
use super::{moves, relax, vlsn};
use crate::generate::WtaInstance;
use crate::model::{IDLE, Problem, ProblemSpec};
use crate::solver::{self, SolveOptions};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn tiny(weapons: usize, targets: usize, uses: usize, seed: u64) -> Problem {
    WtaInstance::random(weapons, targets, uses, seed)
        .problem()
        .expect("generated instance parses")
}

/// Every placement of `uses` copies over `targets` targets (counts), including unused copies.
fn placements(uses: u32, targets: usize) -> Vec<Vec<u32>> {
    let mut out = vec![vec![]];
    for _ in 0..targets {
        let mut next = Vec::new();
        for p in &out {
            let used: u32 = p.iter().sum();
            for c in 0..=uses - used {
                let mut q = p.clone();
                q.push(c);
                next.push(q);
            }
        }
        out = next;
    }
    out
}

/// The least surviving value over all count matrices, with weapons `free` placed anywhere and
/// the others as in `s`.
fn brute_force(s: &Shots<'_>, free: &[usize]) -> f64 {
    let mut base = s.clone();
    for &w in free {
        for j in 0..s.m {
            while base.count(w, j) > 0 {
                base.remove(w, j);
            }
        }
    }
    fn go(s: &mut Shots<'_>, free: &[usize], best: &mut f64) {
        let Some((&w, rest)) = free.split_first() else {
            s.recompute();
            *best = best.min(s.value);
            return;
        };
        for p in placements(s.mu[w], s.m) {
            for (j, &c) in p.iter().enumerate() {
                for _ in 0..c {
                    s.add(w, j);
                }
            }
            go(s, rest, best);
            for (j, &c) in p.iter().enumerate() {
                for _ in 0..c {
                    s.remove(w, j);
                }
            }
        }
    }
    let mut best = f64::INFINITY;
    go(&mut base, free, &mut best);
    best
}

fn random_state<'a>(pb: &'a Problem, weapons: &Weapons, rng: &mut ChaCha8Rng) -> Shots<'a> {
    let raw: Vec<u32> = (0..pb.robots())
        .map(|_| {
            if rng.random_bool(0.2) {
                IDLE
            } else {
                rng.random_range(0..pb.goals() as u32)
            }
        })
        .collect();
    Shots::from_raw(pb, weapons, &raw)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn weapons_group_the_copies_and_counts_match_the_robots() {
    let pb = tiny(4, 5, 3, 1);
    let weapons = weapons_if_applicable(&pb).expect("copies apply");
    assert_eq!(weapons.len(), 4);
    for (w, rows) in weapons.members.iter().enumerate() {
        assert_eq!(rows, &vec![3 * w, 3 * w + 1, 3 * w + 2]);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..50 {
        let s = random_state(&pb, &weapons, &mut rng);
        let raw = s.to_raw(&weapons);
        let assignment: Vec<Option<usize>> = raw
            .iter()
            .map(|&a| (a != IDLE).then_some(a as usize))
            .collect();
        let survival = pb.total_weight() - pb.objective(&assignment);
        assert!(close(s.value, survival), "{} vs {survival}", s.value);
        // Back to counts: the same state.
        let again = Shots::from_raw(&pb, &weapons, &raw);
        assert_eq!(again.x, s.x);
    }
}

#[test]
fn copies_apply_only_to_the_plain_form_with_copies() {
    let pb = tiny(3, 4, 1, 3);
    assert!(weapons_if_applicable(&pb).is_none(), "no copies");
    let mut spec = ProblemSpec {
        weights: vec![1.0, 2.0],
        p: vec![vec![0.5, 0.4]; 3],
        ..ProblemSpec::default()
    };
    assert!(weapons_if_applicable(&Problem::new(spec.clone()).expect("valid")).is_some());
    spec.budget = Some(2.0);
    assert!(weapons_if_applicable(&Problem::new(spec.clone()).expect("valid")).is_none());
    spec.budget = None;
    spec.capacity = Some(vec![Some(1), None]);
    assert!(weapons_if_applicable(&Problem::new(spec.clone()).expect("valid")).is_none());
    spec.capacity = None;
    spec.p[0][0] = 1.0;
    spec.p[1][0] = 1.0;
    assert!(weapons_if_applicable(&Problem::new(spec).expect("valid")).is_none());
}

#[test]
fn neighbourhoods_never_worsen_and_keep_the_sums_exact() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut reopt = vlsn::Reoptimiser::default();
    for seed in 0..30 {
        let pb = tiny(5, 6, 1 + (seed as usize % 3), 10 + seed);
        let Some(weapons) = weapons_if_applicable(&pb) else {
            continue;
        };
        let mut s = random_state(&pb, &weapons, &mut rng);
        let eps = 1e-12 * pb.total_weight();
        let mut dirty = vec![true; pb.goals()];
        let check = |s: &mut Shots<'_>, before: f64, what: &str| {
            assert!(
                s.value <= before + 1e-9,
                "{what} worsened: {before} -> {}",
                s.value
            );
            let kept = s.value;
            s.recompute();
            assert!(
                close(kept, s.value),
                "{what}: running sum {kept} vs {}",
                s.value
            );
            assert!((0..s.weapons()).all(|w| s.used[w] <= s.mu[w]));
        };
        for _ in 0..5 {
            let before = s.value;
            moves::shift_pass(&mut s, &mut dirty, eps);
            check(&mut s, before, "shift");
            let before = s.value;
            dirty.fill(true);
            moves::swap_pass(&mut s, &mut dirty, eps);
            check(&mut s, before, "swap");
            let before = s.value;
            let targets: Vec<usize> = (0..pb.goals()).filter(|_| rng.random_bool(0.6)).collect();
            super::assign::reassign(&mut s, &targets, &mut rng, &mut dirty, eps);
            check(&mut s, before, "assignment");
            let before = s.value;
            let set = [
                rng.random_range(0..weapons.len()),
                rng.random_range(0..weapons.len()),
            ];
            if set[0] != set[1] {
                reopt.run(&mut s, &set, 2, &mut dirty, eps);
            }
            check(&mut s, before, "multi-weapon DP");
            let (w, b) = (
                rng.random_range(0..weapons.len()),
                rng.random_range(0..pb.goals()),
            );
            if let Some(a) = (0..pb.goals()).find(|&a| a != b && s.count(w, a) > 0) {
                let (before, counts) = (s.value, s.x.clone());
                let all: Vec<usize> = (0..pb.goals()).collect();
                if !super::assign::shift_and_reassign(
                    &mut s,
                    (w, a, b),
                    &all,
                    &mut rng,
                    &mut dirty,
                    eps,
                ) {
                    assert_eq!(
                        s.x, counts,
                        "a refused forced shift leaves the counts as they were"
                    );
                }
                check(&mut s, before, "forced shift");
            }
            // A random kick so that the next round starts elsewhere.
            let w = rng.random_range(0..weapons.len());
            if let Some(j) = (0..pb.goals()).find(|&j| s.count(w, j) > 0) {
                s.remove(w, j);
            }
        }
    }
}

#[test]
fn multi_weapon_dp_is_exact_over_all_targets() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut reopt = vlsn::Reoptimiser::default();
    for seed in 0..20 {
        let uses = 1 + (seed as usize % 3);
        let pb = tiny(4, 4, uses, 40 + seed);
        let weapons = weapons_if_applicable(&pb).or_else(|| Some(Weapons::detect(&pb)));
        let weapons = weapons.expect("weapons");
        let mut s = random_state(&pb, &weapons, &mut rng);
        let set = if seed % 2 == 0 {
            vec![0, 2]
        } else {
            vec![1, 2, 3]
        };
        let optimum = brute_force(&s, &set);
        let mut dirty = vec![false; pb.goals()];
        // `extra` = all targets: the DP ranges over every placement of the set's copies.
        reopt.run(&mut s, &set, pb.goals(), &mut dirty, 0.0);
        assert!(
            close(s.value, optimum),
            "DP {} vs brute force {optimum}",
            s.value
        );
    }
}

#[test]
fn lower_bound_is_below_the_brute_force_optimum() {
    for seed in 0..12 {
        let uses = 2 + (seed as usize % 2);
        let pb = tiny(3, 3, uses, 70 + seed);
        let weapons = weapons_if_applicable(&pb).expect("copies apply");
        let s = Shots::new(&pb, &weapons);
        let all: Vec<usize> = (0..weapons.len()).collect();
        let optimum = brute_force(&s, &all);
        let start = {
            let (g, _) = crate::solver::greedy::best_greedy(&pb);
            Shots::from_raw(&pb, &weapons, g.raw_assignment())
        };
        let lower = relax::survival_lower_bound(&start, 200, &|| false);
        assert!(
            lower <= optimum + 1e-9,
            "bound {lower} above optimum {optimum}"
        );
        // Not vacuous: within the optimum's order of magnitude.
        assert!(lower > 0.0 || optimum < 1e-6, "bound {lower} useless");
        // And the solve with the copy search is exact here, its bound never above it.
        let sol = solver::solve(&pb, &iteration_budget(seed)).expect("solves");
        let survival = pb.total_weight() - sol.objective;
        assert!(
            close(survival, optimum),
            "search {survival} vs optimum {optimum}"
        );
        assert!(pb.total_weight() - sol.upper_bound <= optimum + 1e-9);
    }
}

fn iteration_budget(seed: u64) -> SolveOptions {
    SolveOptions {
        seed,
        time_limit: None,
        max_iterations: 40,
        copies: solver::CopySearch::Alone,
        ..SolveOptions::default()
    }
}

#[test]
fn same_seed_same_answer_and_never_worse_than_greedy() {
    let pb = tiny(12, 20, 3, 99);
    let a = solver::solve(&pb, &iteration_budget(5)).expect("solves");
    let b = solver::solve(&pb, &iteration_budget(5)).expect("solves");
    assert_eq!(a.assignment, b.assignment);
    assert_eq!(a.iterations, b.iterations);
    let greedy = solver::greedy::greedy(&pb);
    assert!(a.objective >= pb.objective(&greedy) - 1e-9);
    assert!(a.feasible);
}

/// The forced shift repaired by a matching reaches states the plain matching does not: from
/// local optima of shifts, swaps and repeated plain matchings over every target, it still
/// finds improvements.
#[test]
fn forced_shifts_improve_where_plain_matchings_cannot() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut found = 0;
    for seed in 0..60 {
        let pb = tiny(5, 8, 2, 300 + seed);
        let Some(weapons) = weapons_if_applicable(&pb) else {
            continue;
        };
        let eps = 1e-12 * pb.total_weight();
        let mut s = random_state(&pb, &weapons, &mut rng);
        let mut dirty = vec![true; pb.goals()];
        let all: Vec<usize> = (0..pb.goals()).collect();
        let mut stuck = 0;
        while stuck < 20 {
            moves::descend(&mut s, &mut dirty, eps);
            if super::assign::reassign(&mut s, &all, &mut rng, &mut dirty, eps) {
                stuck = 0;
            } else {
                stuck += 1;
            }
        }
        let before = s.value;
        let placed: Vec<(usize, usize)> = (0..weapons.len())
            .flat_map(|w| (0..pb.goals()).map(move |a| (w, a)))
            .filter(|&(w, a)| s.count(w, a) > 0)
            .collect();
        'shifts: for &(w, a) in &placed {
            for b in (0..pb.goals()).filter(|&b| b != a) {
                if super::assign::shift_and_reassign(
                    &mut s,
                    (w, a, b),
                    &all,
                    &mut rng,
                    &mut dirty,
                    eps,
                ) {
                    assert!(s.value < before - eps);
                    found += 1;
                    break 'shifts;
                }
            }
        }
    }
    assert!(
        found > 0,
        "no forced shift improved any of the local optima"
    );
}

#[test]
fn hybrid_is_deterministic_never_worse_than_greedy_and_its_trace_only_rises() {
    for uses in [2, 3] {
        let pb = tiny(10, 16, uses, 70 + uses as u64);
        let opts = SolveOptions {
            copies: solver::CopySearch::Hybrid,
            trace: true,
            ..iteration_budget(3)
        };
        let a = solver::solve(&pb, &opts).expect("solves");
        let b = solver::solve(&pb, &opts).expect("solves");
        assert_eq!(a.assignment, b.assignment, "μ = {uses}");
        let greedy = solver::greedy::greedy(&pb);
        assert!(a.objective >= pb.objective(&greedy) - 1e-9);
        assert!(a.feasible);
        assert!(
            a.trace
                .windows(2)
                .all(|t| t[1].objective >= t[0].objective - 1e-9)
        );
        let last = a.trace.last().expect("a trace").objective;
        assert!((last - a.objective).abs() <= 1e-9 * pb.total_weight().max(1.0));
    }
}

/// Kicks from `start` with `seed`, with or without new walks; the best `S` found and whether
/// the running sums stayed exact.
fn ils_from(
    weapons: &Weapons,
    start: &Shots<'_>,
    seed: u64,
    kicks: u64,
    walks: bool,
) -> (f64, bool) {
    let mut search = super::Search::new(weapons, seed, start, walks);
    let mut cur = start.clone();
    let mut best = start.clone();
    let clock = solver::Clock::new(std::time::Instant::now(), None);
    search.ils(&mut cur, &mut best, kicks, None, &clock, &mut |_, _| false);
    let value = best.value;
    best.recompute();
    (value, close(value, best.value))
}

/// New walks leave basins where the iterated local search stalls: from the same polished
/// start, seed and kick budget, the search without them stays on a value that it has not
/// left for the second half of its kicks, and with them it ends lower on some instances.
#[test]
fn new_walks_leave_basins_where_kicks_stall() {
    let mut lower = 0;
    // Two of these four instances when written (720 and 723; 3 of 700..740), few to keep the
    // debug build's test time short.
    for seed in 20..24 {
        let pb = tiny(14, 28, 2, 700 + seed);
        let Some(weapons) = weapons_if_applicable(&pb) else {
            continue;
        };
        let mut start = super::start(&pb, &weapons, &solver::WarmStart::default());
        super::Search::new(&weapons, seed, &start, false).polish(&mut start);
        let (half, _) = ils_from(&weapons, &start, seed, 60, false);
        let (stalled, exact) = ils_from(&weapons, &start, seed, 120, false);
        assert!(exact);
        let (walked, exact) = ils_from(&weapons, &start, seed, 120, true);
        assert!(exact, "a new walk left the sums inexact");
        assert!(walked <= start.value + 1e-9);
        if close(half, stalled) && walked < stalled * (1.0 - 1e-9) {
            lower += 1;
        }
    }
    assert!(lower > 0, "walks never ended below a stalled search");
}

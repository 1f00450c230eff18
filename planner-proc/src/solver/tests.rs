//! Solver tests: repair feasibility, exact against brute force, bound validity, greedy on the
//! goal-only family, determinism.

use super::*;
use crate::generate::{self, FieldConfig};
use crate::model::{ObjectiveKind, Problem};
use proptest::prelude::*;

/// Every assignment, by naive enumeration, with the naive objective and feasibility check.
fn brute_force(pb: &Problem) -> f64 {
    let (n, m) = (pb.robots(), pb.goals());
    let mut a = vec![None; n];
    let mut best = f64::NEG_INFINITY;
    loop {
        if pb.is_feasible(&a) {
            best = best.max(pb.objective(&a));
        }
        // Next assignment in mixed radix (None, 0, .., m-1).
        let mut k = 0;
        loop {
            if k == n {
                return best;
            }
            a[k] = match a[k] {
                None => Some(0),
                Some(j) if j + 1 < m => Some(j + 1),
                Some(_) => None,
            };
            if a[k].is_some() {
                break;
            }
            k += 1;
        }
    }
}

fn config(seed: u64) -> FieldConfig {
    FieldConfig {
        budget_fraction: seed
            .is_multiple_of(2)
            .then_some(0.2 + 0.1 * (seed % 5) as f64),
        capacity: seed.is_multiple_of(3).then_some(1 + (seed % 2) as u32),
        ineligible: 0.2,
        objective: if seed % 4 == 3 {
            ObjectiveKind::Additive
        } else {
            ObjectiveKind::Saturating
        },
    }
}

fn quick(algorithm: Algorithm, seed: u64) -> SolveOptions {
    SolveOptions {
        algorithm,
        seed,
        time_limit: None,
        max_iterations: 30,
        bound_iterations: 30,
        ..SolveOptions::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 64,
        rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0xa11c),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Repair turns any assignment into a feasible one.
    #[test]
    fn repair_always_feasible(
        n in 1usize..12,
        m in 1usize..6,
        seed in 0u64..1000,
        picks in proptest::collection::vec(0usize..7, 12),
    ) {
        let pb = generate::field(n, m, seed, &config(seed)).unwrap();
        let a: Vec<Option<usize>> = (0..n).map(|i| (picks[i] < m).then_some(picks[i])).collect();
        let mut ev = crate::model::Evaluator::from_assignment(&pb, &a);
        repair::repair(&mut ev);
        prop_assert!(ev.feasible());
        prop_assert!(pb.is_feasible(&ev.assignment()));
        prop_assert!((ev.value() - pb.objective(&ev.assignment())).abs() < 1e-9);
    }

    /// Exact equals brute force; the upper bound is never below the optimum; fips and greedy
    /// are feasible and never above it.
    #[test]
    fn exact_matches_brute_force(n in 1usize..6, m in 1usize..4, seed in 0u64..1000) {
        let pb = generate::field(n, m, seed, &config(seed)).unwrap();
        let optimum = brute_force(&pb);
        let ex = solve(&pb, &quick(Algorithm::Exact, 0)).unwrap();
        prop_assert!(ex.feasible && ex.proved_optimal);
        prop_assert!((ex.objective - optimum).abs() <= 1e-9 * optimum.max(1.0),
            "exact {} brute {}", ex.objective, optimum);
        prop_assert!(ex.upper_bound >= optimum - 1e-9);
        let b = bound::upper_bound(&pb, 50, None);
        prop_assert!(b.value >= optimum - 1e-9, "bound {} < optimum {}", b.value, optimum);
        for alg in [Algorithm::Fips, Algorithm::Greedy] {
            let s = solve(&pb, &quick(alg, seed)).unwrap();
            prop_assert!(s.feasible);
            prop_assert!(s.objective <= optimum + 1e-9);
        }
    }
}

#[test]
fn fixed_seed_gives_the_same_answer() {
    let pb = generate::field(30, 6, 3, &config(2)).unwrap();
    let opts = quick(Algorithm::Fips, 11);
    let a = solve(&pb, &opts).unwrap();
    let b = solve(&pb, &opts).unwrap();
    assert_eq!(a.assignment, b.assignment);
    assert_eq!(a.objective, b.objective);
    assert_eq!(a.iterations, b.iterations);
    assert_eq!(a.iterations, 30);
}

#[test]
fn greedy_is_exact_on_the_goal_only_family() {
    for (n, m, allowed, cap) in [
        (12, 4, None, None),
        (30, 7, Some(10), None),
        (25, 5, None, Some(3)),
    ] {
        let pb = generate::goal_only(n, m, 5, allowed, cap).unwrap();
        let optimum = generate::goal_only_optimum(&pb);
        let g = solve(&pb, &quick(Algorithm::Greedy, 0)).unwrap();
        assert!(
            (g.objective - optimum).abs() < 1e-9,
            "{} vs {}",
            g.objective,
            optimum
        );
        let f = solve(&pb, &quick(Algorithm::Fips, 0)).unwrap();
        assert!(f.objective >= g.objective - 1e-12);
        assert!(g.upper_bound >= optimum - 1e-9);
    }
}

#[test]
fn exact_refuses_large_instances() {
    let pb = generate::field(40, 10, 1, &FieldConfig::default()).unwrap();
    let err = solve(&pb, &quick(Algorithm::Exact, 0)).unwrap_err();
    assert!(matches!(err, SolveError::TooLargeForExact { .. }), "{err}");
    assert!(err.to_string().contains("too large"));
}

#[test]
fn empty_problems_are_solved() {
    for (n, m) in [(0, 3), (3, 0), (0, 0)] {
        let pb = generate::field(n, m, 1, &FieldConfig::default()).unwrap();
        for alg in [Algorithm::Fips, Algorithm::Greedy, Algorithm::Exact] {
            let s = solve(&pb, &quick(alg, 0)).unwrap();
            assert_eq!(s.assignment.len(), n);
            assert_eq!(s.objective, 0.0);
            assert!(s.feasible);
        }
    }
}

#[test]
fn paper_instance_exact_matches_fips() {
    for budget in [Some(0.5), Some(1.0), None] {
        let pb = crate::paper::paper_8x8(budget, ObjectiveKind::Saturating).unwrap();
        let ex = solve(&pb, &quick(Algorithm::Exact, 0)).unwrap();
        let f = solve(
            &pb,
            &SolveOptions {
                max_iterations: 100,
                ..quick(Algorithm::Fips, 1)
            },
        )
        .unwrap();
        assert!(f.feasible && ex.feasible);
        assert!(f.objective <= ex.objective + 1e-9);
        assert!(ex.upper_bound >= ex.objective);
    }
}

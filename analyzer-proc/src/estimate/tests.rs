use bus::AttemptOutcome;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Analyzer;
use crate::estimate;
use crate::testing::*;

#[test]
fn occurrence_frequency_is_laplace_smoothed() {
    let mut a = analyzer();
    // Three brush fires and one fuel fire appear over 100 ticks; a scout keeps them in view.
    let appear = [(10u64, 0u32), (40, 0), (70, 0), (90, 1)];
    for tick in 0..100u64 {
        let mut r = report(0, tick, 1, (30.0, 40.0));
        for (f, &(at, ft)) in appear.iter().enumerate() {
            if at <= tick {
                r = seeing(r, f as u32, ft, (35.0 + f as f32, 30.0), 0.4);
            }
        }
        a.observe(&r).unwrap();
        a.end_of_tick(tick);
    }
    let o = a.occurrence();
    assert_eq!(
        (o.arrivals(0), o.arrivals(1), o.elapsed_ticks()),
        (3, 1, 100)
    );
    assert!((o.rate(0) - 4.0 / 101.0).abs() < 1e-12);
    assert!((o.rate(1) - 2.0 / 101.0).abs() < 1e-12);
    assert!((o.probability(0) - 4.0 / 6.0).abs() < 1e-12);
    assert!((o.probability(1) - 2.0 / 6.0).abs() < 1e-12);
    // With nothing seen, every type is equally likely.
    let fresh = analyzer();
    assert_eq!(fresh.occurrence().probability(0), 0.5);
}

#[test]
fn quality_is_the_prior_without_data_and_converges_to_the_truth() {
    let mut a = analyzer();
    let cfg = config();
    for (t, rt) in cfg.robot_types.iter().enumerate() {
        for (k, &p) in rt.prior.iter().enumerate() {
            assert_eq!(a.quality().estimate(t, k), p);
        }
    }
    let status = a.status(0);
    assert_eq!(status.quality[0][1], 0.6);
    assert_eq!((status.n_kinds, status.n_fire_types), (2, 2));

    // Robot 0 (water, prior 0.6 on fuel) truly succeeds with probability 0.1.
    let truth = 0.1;
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let n = 4000u64;
    for tick in 0..n {
        let outcome = if rng.random_bool(truth) {
            AttemptOutcome::SUCCESS
        } else {
            AttemptOutcome::FAILURE
        };
        let r = seeing(report(0, tick + 1, 0, (38.0, 40.0)), 7, 1, FIRE, 0.4);
        a.observe(&attempt(r, 7, tick, outcome)).unwrap();
        a.end_of_tick(tick + 1);
    }
    let (s, f) = a.quality().counts(0, 1);
    assert_eq!(s + f, n);
    let expected = (10.0 * 0.6 + s as f64) / (10.0 + n as f64);
    assert!((a.quality().estimate(0, 1) - expected).abs() < 1e-12);
    // Within four standard errors of the truth.
    let se = (truth * (1.0 - truth) / n as f64).sqrt();
    assert!(
        (a.quality().estimate(0, 1) - truth).abs() < 4.0 * se,
        "{} vs {truth}",
        a.quality().estimate(0, 1)
    );
    // The other cells kept their priors.
    assert_eq!(a.quality().estimate(0, 0), 0.7);
    assert_eq!(a.quality().estimate(1, 1), 0.3);
    assert!((f64::from(a.status(n).quality[0][1]) - a.quality().estimate(0, 1)).abs() < 1e-6);
}

#[test]
fn crowded_out_and_refused_attempts_are_not_evidence() {
    let mut a = analyzer();
    a.observe(&seeing(report(0, 0, 0, (38.0, 40.0)), 7, 0, FIRE, 0.4))
        .unwrap();
    a.end_of_tick(0);
    for (tick, outcome) in [
        (1, AttemptOutcome::CROWDED_OUT),
        (2, AttemptOutcome::REFUSED),
    ] {
        let r = seeing(report(0, tick + 1, 0, (38.0, 40.0)), 7, 0, FIRE, 0.4);
        a.observe(&attempt(r, 7, tick, outcome)).unwrap();
        a.end_of_tick(tick + 1);
    }
    assert_eq!(a.quality().counts(0, 0), (0, 0));
    assert_eq!(a.quality().estimate(0, 0), 0.7);
    // An attempt on a fire never seen has no fire type to learn about.
    a.observe(&attempt(
        report(1, 4, 0, (5.0, 5.0)),
        99,
        3,
        AttemptOutcome::SUCCESS,
    ))
    .unwrap();
    assert_eq!(a.counters().unattributed_attempts, 1);
    assert_eq!(a.quality().counts(0, 0), (0, 0));
}

/// A fire grows by the world's noisy logistic law while seeded Bernoulli successes knock it
/// down; the reports carry what robots would see. The learned rate approaches the truth.
#[test]
fn growth_rate_is_learned_from_observed_intensities_and_successes() {
    let mut cfg = config();
    cfg.fire_types[0].growth = 0.0; // a wrong prior
    let mut a = Analyzer::new(cfg, &paper_map()).unwrap();
    let (truth, noise, step) = (0.024, 0.007, 0.001);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut intensity: f64 = 0.3;
    let mut hits_last = 0u32;
    for tick in 0..1500u64 {
        // Robots 0..6 stand at the fire; each reports its attempt of the previous tick.
        for robot in 0..6u32 {
            let mut r = seeing(
                report(robot, tick, 0, (38.0, 38.0 + robot as f32)),
                7,
                0,
                FIRE,
                intensity as f32,
            );
            if tick > 0 {
                let outcome = if robot < hits_last {
                    AttemptOutcome::SUCCESS
                } else {
                    AttemptOutcome::FAILURE
                };
                r = attempt(r, 7, tick - 1, outcome);
            }
            a.observe(&r).unwrap();
        }
        a.end_of_tick(tick);
        // The world's step: suppression, then growth with noise.
        let hits = (0..6).filter(|_| rng.random_bool(0.7)).count() as u32;
        let gaussian: f64 = (0..12).map(|_| rng.random::<f64>()).sum::<f64>() - 6.0;
        let g = truth + noise * gaussian;
        let after = intensity - step * f64::from(hits);
        intensity = (after + g * after * (1.0 - after)).clamp(0.0, 1.0);
        hits_last = hits;
    }
    let learned = a.growth_rate(0);
    assert!(a.growth(0).unwrap().transitions() > 1400, "{intensity}");
    assert!(
        (learned - truth).abs() < 0.002,
        "learned {learned}, truth {truth}"
    );
    // The other type kept its prior.
    assert_eq!(a.growth_rate(1), 0.02);
}

#[test]
fn mean_logistic_matches_a_numeric_integral() {
    for (i0, g) in [
        (0.4, 0.024),
        (0.05, 0.02),
        (0.9, -0.01),
        (0.3, 0.0),
        (0.5, -0.8),
    ] {
        let h = 800.0;
        let a = (1.0 - i0) / i0;
        let n = 200_000;
        let numeric: f64 = (0..n)
            .map(|k| {
                let t = (k as f64 + 0.5) * h / n as f64;
                1.0 / (1.0 + a * (-g * t).exp())
            })
            .sum::<f64>()
            / n as f64;
        let ours = estimate::mean_logistic(i0, g, h);
        assert!(
            (ours - numeric).abs() < 1e-6,
            "I0 {i0}, g {g}: {ours} vs {numeric}"
        );
    }
}

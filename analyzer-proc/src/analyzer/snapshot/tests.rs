use bus::{ATTEMPT_FAILURE, ATTEMPT_SUCCESS};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::testing::*;
use crate::{Analyzer, AnalyzerError};

#[test]
fn snapshot_and_restore_resume_the_lists_and_the_learning() {
    let mut a = analyzer();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for tick in 0..30u64 {
        for robot in 0..6u32 {
            let mut r = report(robot, tick, robot % 2, (30.0 + robot as f32, 40.0));
            r = seeing(r, 7, 1, FIRE, 0.4 + 0.001 * tick as f32);
            if tick > 0 {
                let o = if rng.random_bool(0.4) {
                    ATTEMPT_SUCCESS
                } else {
                    ATTEMPT_FAILURE
                };
                r = attempt(r, 7, tick - 1, o);
            }
            a.observe(&r).unwrap();
        }
        a.end_of_tick(tick);
    }
    let (h, _) = a.build_problem(29);
    let (asg, orders) = assignment_for(&h, &[(0, 0)]);
    a.on_assignment(&asg, &orders).unwrap();
    let bytes = a.snapshot().unwrap();
    let mut b = Analyzer::restore(config(), &paper_map(), &bytes).unwrap();
    assert_eq!(a.status(29), b.status(29));
    assert_eq!(a.quality(), b.quality());
    assert_eq!(a.growth(1), b.growth(1));
    assert_eq!(a.occurrence(), b.occurrence());
    assert_eq!(
        a.robots().collect::<Vec<_>>(),
        b.robots().collect::<Vec<_>>()
    );
    assert_eq!(
        a.threats().collect::<Vec<_>>(),
        b.threats().collect::<Vec<_>>()
    );
    assert_eq!(a.assignment(), b.assignment());
    // Both go on identically: the repeated attempt of tick 28 still counts once.
    for x in [&mut a, &mut b] {
        let r = attempt(
            seeing(report(0, 30, 0, (30.0, 40.0)), 7, 1, FIRE, 0.43),
            7,
            28,
            ATTEMPT_SUCCESS,
        );
        x.observe(&r).unwrap();
        x.end_of_tick(30);
    }
    assert_eq!(a.quality(), b.quality());
    assert_eq!(a.build_problem(30), b.build_problem(30));
    assert_eq!(a.epoch_reward(), b.epoch_reward());

    // A snapshot that does not fit the configuration, or is garbage, is refused.
    let mut other = config();
    other.goals_per_threat = 2;
    assert!(matches!(
        Analyzer::restore(other, &paper_map(), &bytes),
        Err(AnalyzerError::Snapshot(_))
    ));
    assert!(matches!(
        Analyzer::restore(config(), &paper_map(), &bytes[..bytes.len() / 2]),
        Err(AnalyzerError::Snapshot(_))
    ));
}

use bus::AttemptOutcome;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::SNAPSHOT_VERSION;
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
                    AttemptOutcome::SUCCESS
                } else {
                    AttemptOutcome::FAILURE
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
            AttemptOutcome::SUCCESS,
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

/// A small, exactly known state: one robot seeing one fire, a problem built and its
/// assignment taken (every number comes from the report, the configuration or a count).
fn small_state() -> Analyzer {
    let mut a = analyzer();
    a.observe(&seeing(report(0, 0, 0, (30.0, 40.0)), 7, 1, FIRE, 0.5))
        .unwrap();
    a.end_of_tick(0);
    let (h, _) = a.build_problem(0);
    let (asg, orders) = assignment_for(&h, &[(0, 0)]);
    a.on_assignment(&asg, &orders).unwrap();
    a
}

/// FNV-1a, 64 bits.
fn fingerprint(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The bytes of a known state are pinned: a change to what a snapshot holds (a field added,
/// removed or reordered in any saved type) fails here. Then bump `SNAPSHOT_VERSION`, so that a
/// restarted Analyzer of another build refuses the old snapshot by its number instead of
/// misreading it, and pin the new bytes.
#[test]
fn snapshot_format_is_pinned() {
    let bytes = small_state().snapshot().unwrap();
    assert_eq!(bytes[0], 2, "the version leads");
    assert_eq!(
        (SNAPSHOT_VERSION, bytes.len(), fingerprint(&bytes)),
        (2, 298, 0xcf94_fc17_2f47_a61c),
        "the snapshot format changed: bump SNAPSHOT_VERSION and pin the new bytes"
    );
}

#[test]
fn a_snapshot_of_another_version_is_refused_by_its_number() {
    let mut bytes = small_state().snapshot().unwrap();
    bytes[0] = 1;
    assert_eq!(
        Analyzer::restore(config(), &paper_map(), &bytes).unwrap_err(),
        AnalyzerError::Snapshot("version 1, this build reads 2".into())
    );
    // A snapshot made before the lists were types (version 1) is refused the same way.
    let mut v1 = vec![1u8];
    v1.extend_from_slice(&bytes[1..]);
    assert!(matches!(
        Analyzer::restore(config(), &paper_map(), &v1),
        Err(AnalyzerError::Snapshot(e)) if e.starts_with("version 1,")
    ));
}

#[test]
fn a_snapshot_whose_lists_break_their_invariants_is_refused() {
    let mut a = small_state();
    // A goal list that lost its goals but kept its threat: decoded fine, yet inconsistent.
    let mut goals = serde_json::to_value(&a.goals).unwrap();
    goals["goals"] = serde_json::json!({});
    a.goals = serde_json::from_value(goals).unwrap();
    let bytes = a.snapshot().unwrap();
    let e = Analyzer::restore(config(), &paper_map(), &bytes).unwrap_err();
    assert_eq!(
        e,
        AnalyzerError::Snapshot("fire 7: goal 0 is not one of its goals".into())
    );
    // And the consistent one resumes.
    let good = small_state().snapshot().unwrap();
    let b = Analyzer::restore(config(), &paper_map(), &good).unwrap();
    assert_eq!(b.assignment(), small_state().assignment());
    assert_eq!(b.snapshot().unwrap(), good);
}

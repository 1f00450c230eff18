//! Arbitrary bytes as a sample of any bus message, checked against any run size: rejected
//! or accepted, never a panic; an accepted one can be read through its accessors.
#![no_main]

use bus::messages::*;
use bus::observe::{FireTruth, RecorderStatus, TruthHeader};
use bus::{Limits, Validate};
use libfuzzer_sys::fuzz_target;

/// Checks one sample; an accepted one is read as a receiver would, a rejected one explained.
fn check<T: Validate>(value: T, limits: &Limits, read: impl Fn(&T)) {
    match value.validate(limits) {
        Ok(()) => read(&value),
        Err(why) => assert!(!why.to_string().is_empty()),
    }
}

fuzz_target!(|data: &[u8]| {
    let [which, r0, r1, rest @ ..] = data else {
        return;
    };
    // Any run size the bus carries, 1 to MAX_ROBOTS robots.
    let robots = u16::from_le_bytes([*r0, *r1]) as u32 % MAX_ROBOTS as u32 + 1;
    let limits = Limits { robots };
    match which % 14 {
        0 => check(from_bytes::<WorldMap>(rest), &limits, |m| {
            assert!(m.walls().len() <= MAX_OBSTACLES && m.kinds().len() <= MAX_ROBOT_TYPES);
            assert!(m.robots <= robots);
        }),
        1 => check(from_bytes::<FrameHeader>(rest), &limits, |h| assert!(h.robots <= robots)),
        2 => check(from_bytes::<RobotSense>(rest), &limits, |s| {
            assert!(s.robot < robots && s.fires().len() <= MAX_SEEN_FIRES);
        }),
        3 => check(from_bytes::<RobotReport>(rest), &limits, |r| {
            assert!(r.meta.sender < robots && r.detections().len() <= MAX_SEEN_FIRES);
        }),
        4 => check(from_bytes::<ProblemHeader>(rest), &limits, |h| {
            assert!(h.epoch > 0 && h.goals().len() <= MAX_GOALS && h.n_robots <= robots);
        }),
        5 => check(from_bytes::<Candidate>(rest), &limits, |c| {
            assert!(c.robot < robots && (c.goal as usize) < MAX_GOALS);
        }),
        6 => check(from_bytes::<AssignmentHeader>(rest), &limits, |h| {
            assert!(h.epoch > 0 && h.goals().len() <= MAX_GOALS);
        }),
        7 => check(from_bytes::<RobotOrder>(rest), &limits, |o| {
            assert!(o.goal == NONE || (o.goal as usize) < MAX_GOALS);
        }),
        8 => check(from_bytes::<AnalyzerStatus>(rest), &limits, |_| {}),
        9 => check(from_bytes::<TruthHeader>(rest), &limits, |h| {
            assert!(h.active_robots <= robots && h.damage.is_finite());
        }),
        10 => check(from_bytes::<FireTruth>(rest), &limits, |f| {
            assert!((0.0..=1.0).contains(&f.intensity));
        }),
        11 => check(from_bytes::<RecorderStatus>(rest), &limits, |r| {
            assert!(r.live_port <= u32::from(u16::MAX));
        }),
        12 => check(from_bytes::<BidsHeader>(rest), &limits, |h| {
            assert!(h.meta.sender < robots);
            let slots: usize = h.fires().iter().map(|f| f.slots as usize).sum();
            assert_eq!(slots, h.tasks().len());
            assert!(h.tasks().iter().all(|t| t.winner == NONE || t.winner < robots));
        }),
        _ => check(from_bytes::<Presence>(rest), &limits, |p| {
            assert!(p.role.is_known() && p.state.is_known());
        }),
    }
});

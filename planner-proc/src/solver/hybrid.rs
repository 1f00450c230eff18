//! The copy search and FIPS on the robots one after the other on one thread, for weapon–target
//! problems with copies: each phase starts from the answer of the one before.
//!
//! The order depends on the uses per weapon, as measured on the WTA files (planner README,
//! "WTA with several uses per weapon"). The copy search always ends: its matchings and forced
//! shifts lift FIPS's answers out of basins FIPS stays in (100×200×2's S = 116.7009 is one
//! forced shift and a matching from the optimum). With two uses it also starts, since it
//! reaches the best known far sooner than FIPS, which then continues from its answer; with
//! three or more FIPS starts alone: seeded by the copy search's answer its swarm converged on
//! that basin and ended worse.

use super::copies::{self, Weapons};
use super::{Clock, Run, SolveOptions, WarmStart, fips};
use crate::model::Problem;

/// Shares of the limit (of what is left at each phase's start) with at most two uses per
/// weapon: copy search 60 %, FIPS 25 %, then the copy search for the rest. With its new walks
/// the copy search leaves basins that it stayed in before, given the time: with 30 / 55 / 15 %
/// 100×200×2 at 3 s stayed on S = 116.5615 with seed 2 (also with 50 / 35 / 15 %).
const TWO_USES: [f64; 2] = [0.6, 0.25 / 0.4];
/// With three or more uses: FIPS, then the copy search for the rest.
const MORE_USES: [f64; 1] = [0.85];

/// One phase of the sequence.
#[derive(Clone, Copy)]
enum Phase {
    Copies,
    Fips,
}

/// Runs the phases within `clock`, each seeded with the answer before it; the answer is the
/// last phase's (never worse than the ones it starts from).
pub(crate) fn run(
    pb: &Problem,
    weapons: &Weapons,
    opts: &SolveOptions,
    warm: &WarmStart,
    clock: &Clock,
    ub: f64,
) -> Run {
    let uses = (0..weapons.len())
        .map(|w| weapons.uses(w))
        .max()
        .unwrap_or(1);
    let (phases, shares): (&[Phase], &[f64]) = if uses <= 2 {
        (&[Phase::Copies, Phase::Fips, Phase::Copies], &TWO_USES)
    } else {
        (&[Phase::Fips, Phase::Copies], &MORE_USES)
    };
    let mut seeded = warm.clone();
    let mut trace = Vec::new();
    let (mut iterations, mut bound) = (0, None::<f64>);
    let mut last = None;
    for (k, &phase) in phases.iter().enumerate() {
        // The last phase gets whatever is left.
        let phase_clock = shares.get(k).map_or(*clock, |&f| clock.shortened(f));
        let mut run = match phase {
            // New walks only where the copy search starts the sequence: at the end it polishes
            // FIPS's answer (with walks there, μ = 3 ended worse: 100×200×3 seed 2 at 10 s
            // 0.45 % instead of 0.14 %, generated 150×300×3 seed 2 1.48 % instead of 0.75 %).
            Phase::Copies => copies::run(pb, weapons, opts, &seeded, &phase_clock, ub, k == 0),
            Phase::Fips => fips::run(pb, opts, &seeded, &phase_clock, ub),
        };
        trace.append(&mut run.trace);
        iterations += run.iterations;
        bound = match (bound, run.upper_bound) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let proved = run.proved;
        seeded.assignments.insert(0, run.assignment.clone());
        last = Some(run);
        if proved {
            break;
        }
    }
    let Some(mut run) = last else {
        return copies::run(pb, weapons, opts, warm, clock, ub, true);
    };
    run.trace = trace;
    run.iterations = iterations;
    run.upper_bound = bound;
    run
}

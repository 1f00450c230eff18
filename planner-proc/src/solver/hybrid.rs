//! The copy search and FIPS on the robots one after the other on one thread, for weapon–target
//! problems with copies: the second starts from the first's answer.
//!
//! The order depends on the uses per weapon, as measured on the WTA files (planner README,
//! "WTA with several uses per weapon"): with two uses the copy search reaches the best known
//! far sooner than FIPS, so it goes first and FIPS continues from its answer; with three or
//! more, FIPS's swarm finds better basins when left to itself (seeded by the copy search's
//! answer it converged on that basin), so FIPS goes first and the copy search, whose
//! matchings and forced shifts FIPS does not have, improves FIPS's answer.

use super::copies::{self, Weapons};
use super::{Clock, Run, SolveOptions, WarmStart, fips};
use crate::model::Problem;

/// Share of the limit the copy search gets first when no weapon has more than two uses.
const COPIES_FIRST_SHARE: f64 = 0.3;
/// Share of the limit FIPS gets first when some weapon has three or more uses.
const FIPS_FIRST_SHARE: f64 = 0.85;

/// Runs both searches within `clock`; the answer is the second's (never worse than the first's,
/// which it starts from).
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
    let copies_first = uses <= 2;
    let first_clock = clock.shortened(if copies_first {
        COPIES_FIRST_SHARE
    } else {
        FIPS_FIRST_SHARE
    });
    let first = if copies_first {
        copies::run(pb, weapons, opts, warm, &first_clock, ub)
    } else {
        fips::run(pb, opts, warm, &first_clock, ub)
    };
    if first.proved {
        return first;
    }
    let mut seeded = warm.clone();
    seeded.assignments.insert(0, first.assignment.clone());
    let mut second = if copies_first {
        fips::run(pb, opts, &seeded, clock, ub)
    } else {
        copies::run(pb, weapons, opts, &seeded, clock, ub)
    };
    let mut trace = first.trace;
    trace.append(&mut second.trace);
    second.trace = trace;
    second.iterations += first.iterations;
    second.upper_bound = match (first.upper_bound, second.upper_bound) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };
    second
}

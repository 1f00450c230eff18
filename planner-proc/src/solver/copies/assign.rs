//! The assignment neighbourhood on counts: lift one copy from each of a set of targets (and
//! every free copy) and put them back by a maximum-weight matching of copies to targets, each
//! target taking at most one of them. Exact for that restriction, because with at most one
//! lifted copy per target the gains of the lifted copies do not interact; the origins are one
//! matching, so the result is never worse.

use super::shots::Shots;
use crate::solver::lsap::max_weight_matching;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Candidate targets per lifted copy in the matching (besides its origin).
const COLUMNS_PER_COPY: usize = 8;

/// Reassigns one copy of each of `targets` (a random one of its shooters, by count) plus the
/// free copies. Applies the matching if it lowers `S` by more than `eps`, marking changed
/// targets in `dirty`; returns whether it did.
pub(crate) fn reassign(
    s: &mut Shots<'_>,
    targets: &[usize],
    rng: &mut ChaCha8Rng,
    dirty: &mut [bool],
    eps: f64,
) -> bool {
    let before = s.value;
    reassign_below(s, targets, None, before, rng, dirty, eps)
}

/// A forced shift of one copy of `w` from `a` to `b` (usually a worsening one), then the
/// assignment step on `targets` with `b` keeping the shifted copy and giving up another: the
/// matching repairs around the shift, so one move makes a target gain a copy, another lose
/// one and a chain of exchanges between them, which no shift, swap or plain matching does
/// alone. Kept only if `S` ends below its value before the shift; returns whether it did.
pub(crate) fn shift_and_reassign(
    s: &mut Shots<'_>,
    (w, a, b): (usize, usize, usize),
    targets: &[usize],
    rng: &mut ChaCha8Rng,
    dirty: &mut [bool],
    eps: f64,
) -> bool {
    let before = s.value;
    s.remove(w, a);
    s.add(w, b);
    if reassign_below(s, targets, Some((w, b)), before, rng, dirty, eps) {
        dirty[a] = true;
        dirty[b] = true;
        return true;
    }
    s.remove(w, b);
    s.add(w, a);
    false
}

/// [`reassign`] that leaves one copy `keep = (weapon, target)` where it is and keeps the
/// result only below `before`.
fn reassign_below(
    s: &mut Shots<'_>,
    targets: &[usize],
    keep: Option<(usize, usize)>,
    before: f64,
    rng: &mut ChaCha8Rng,
    dirty: &mut [bool],
    eps: f64,
) -> bool {
    let nw = s.weapons();
    let liftable =
        |s: &Shots<'_>, w: usize, t: usize| s.count(w, t) - u32::from(keep == Some((w, t)));
    let mut rows = free_rows(s);
    for &t in targets {
        let on: u32 = (0..nw).map(|w| liftable(s, w, t)).sum();
        if on == 0 {
            continue;
        }
        let mut pick = rng.random_range(0..on);
        for w in 0..nw {
            let c = liftable(s, w, t);
            if pick < c {
                s.remove(w, t);
                rows.push((w, Some(t)));
                break;
            }
            pick -= c;
        }
    }
    place_rows(s, &rows, before, dirty, eps)
}

/// Reassigns every copy of the weapons of `set` by a matching (each target takes at most one
/// of them), the copies left over greedily. Not a superset of the current placement (two of
/// the set's copies may share a target now), so it is applied only if `S` falls by more than
/// `eps`; returns whether it did.
pub(crate) fn reassign_weapons(
    s: &mut Shots<'_>,
    set: &[usize],
    dirty: &mut [bool],
    eps: f64,
) -> bool {
    let before = s.value;
    let mut rows = free_rows(s);
    for &w in set {
        for t in 0..s.m {
            while s.count(w, t) > 0 {
                s.remove(w, t);
                rows.push((w, Some(t)));
            }
        }
    }
    place_rows(s, &rows, before, dirty, eps)
}

/// The free copies, as rows without an origin.
fn free_rows(s: &Shots<'_>) -> Vec<(usize, Option<usize>)> {
    (0..s.weapons())
        .flat_map(|w| std::iter::repeat_n((w, None), s.free(w) as usize))
        .collect()
}

/// Matches the lifted `rows` (weapon, origin) onto targets, places what is left greedily, and
/// keeps the result if `S` fell below `before - eps`; otherwise restores the origins.
fn place_rows(
    s: &mut Shots<'_>,
    rows: &[(usize, Option<usize>)],
    before: f64,
    dirty: &mut [bool],
    eps: f64,
) -> bool {
    // Columns: the origins and each copy's best targets; every copy may take any of them
    // (far-down targets matter: many copies share the same best ones).
    let m = s.m;
    let mut col_of = vec![usize::MAX; m];
    let mut cols: Vec<usize> = Vec::new();
    let mut ranked: Vec<(f64, usize)> = Vec::with_capacity(m);
    for &(w, origin) in rows {
        ranked.clear();
        ranked.extend((0..m).map(|t| (s.gain(w, t), t)).filter(|g| g.0 > 0.0));
        let take = COLUMNS_PER_COPY.min(ranked.len());
        if take > 0 && take < ranked.len() {
            ranked.select_nth_unstable_by(take - 1, |a, b| b.0.total_cmp(&a.0));
        }
        for t in ranked[..take].iter().map(|g| g.1).chain(origin) {
            if col_of[t] == usize::MAX {
                col_of[t] = cols.len();
                cols.push(t);
            }
        }
    }
    let mut gains = vec![f64::NEG_INFINITY; rows.len() * cols.len()];
    for (r, &(w, _)) in rows.iter().enumerate() {
        for (c, &t) in cols.iter().enumerate() {
            let g = s.gain(w, t);
            if g > 0.0 {
                gains[r * cols.len() + c] = g;
            }
        }
    }
    let chosen = max_weight_matching(rows.len(), cols.len(), &gains);
    let mut placed = Vec::with_capacity(rows.len());
    for (r, c) in chosen.iter().enumerate() {
        if let Some(c) = *c {
            s.add(rows[r].0, cols[c]);
            placed.push((rows[r].0, cols[c]));
        }
    }
    // Copies the matching left out (more copies than useful columns) go where they gain most.
    let mut left: Vec<usize> = rows.iter().map(|r| r.0).collect();
    left.sort_unstable();
    left.dedup();
    for &w in &left {
        while s.free(w) > 0 {
            let best = (0..m)
                .map(|t| (s.gain(w, t), t))
                .fold((0.0, usize::MAX), |a, b| if b.0 > a.0 { b } else { a });
            if best.1 == usize::MAX {
                break;
            }
            s.add(w, best.1);
            placed.push((w, best.1));
        }
    }
    if s.value < before - eps {
        for &(_, t) in &placed {
            dirty[t] = true;
        }
        for &(_, origin) in rows {
            if let Some(t) = origin {
                dirty[t] = true;
            }
        }
        return true;
    }
    for &(w, t) in &placed {
        s.remove(w, t);
    }
    for &(w, origin) in rows {
        if let Some(t) = origin {
            s.add(w, t);
        }
    }
    false
}

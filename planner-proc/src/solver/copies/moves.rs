//! Small moves on counts: greedy placement of free copies, the best shift of one copy per
//! weapon, and swaps of two copies of different weapons between two targets.

use super::shots::Shots;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// The two targets where one more copy of `w` gains most: `(target, gain)` each.
fn best_two(s: &Shots<'_>, w: usize) -> [(usize, f64); 2] {
    let mut top = [(usize::MAX, 0.0f64); 2];
    for j in 0..s.m {
        let g = s.gain(w, j);
        if g > top[0].1 {
            top[1] = top[0];
            top[0] = (j, g);
        } else if g > top[1].1 {
            top[1] = (j, g);
        }
    }
    top
}

/// Places the free copies of `weapons` one at a time where they gain most (the largest gain
/// over all these weapons first); with `noise`, a pick takes the second best target of its
/// weapon with that probability. Exact for a single weapon without noise: a target's gains
/// for further copies of one weapon only fall.
pub(crate) fn place_free(
    s: &mut Shots<'_>,
    weapons: &[usize],
    noise: f64,
    rng: &mut ChaCha8Rng,
    eps: f64,
) {
    loop {
        let mut pick: Option<(f64, usize, usize)> = None;
        for &w in weapons {
            if s.free(w) == 0 {
                continue;
            }
            let [first, second] = best_two(s, w);
            let (j, g) = if noise > 0.0 && second.1 > eps && rng.random_bool(noise) {
                second
            } else {
                first
            };
            if g > eps && pick.is_none_or(|p| g > p.0) {
                pick = Some((g, w, j));
            }
        }
        let Some((_, w, j)) = pick else { return };
        s.add(w, j);
    }
}

/// One pass of best shifts: for each weapon, while moving one of its copies (or placing a free
/// one) lowers `S` by more than `eps`, apply the best such move; marks the targets it changes
/// in `dirty`. Returns whether any applied.
pub(crate) fn shift_pass(s: &mut Shots<'_>, dirty: &mut [bool], eps: f64) -> bool {
    let mut improved = false;
    for w in 0..s.weapons() {
        loop {
            let [first, second] = best_two(s, w);
            if s.free(w) > 0 && first.1 > eps {
                s.add(w, first.0);
                dirty[first.0] = true;
                improved = true;
                continue;
            }
            let mut best: Option<(f64, usize, usize)> = None;
            for a in 0..s.m {
                if s.count(w, a) == 0 {
                    continue;
                }
                let to = if first.0 == a { second } else { first };
                let delta = to.1 - s.loss(w, a);
                if to.0 != usize::MAX && delta > eps && best.is_none_or(|b| delta > b.0) {
                    best = Some((delta, a, to.0));
                }
            }
            let Some((_, a, b)) = best else { break };
            s.remove(w, a);
            s.add(w, b);
            dirty[a] = true;
            dirty[b] = true;
            improved = true;
        }
    }
    improved
}

/// Change of `S` if a copy of `w` on `a` and a copy of `k` on `b` trade targets.
#[inline]
fn swap_delta(s: &Shots<'_>, w: usize, a: usize, k: usize, b: usize) -> f64 {
    let v = s.pb.weights();
    let m = s.m;
    if !s.ok[w * m + b] || !s.ok[k * m + a] {
        return f64::INFINITY;
    }
    let la = s.logs[a] - s.lq[w * m + a] + s.lq[k * m + a];
    let lb = s.logs[b] - s.lq[k * m + b] + s.lq[w * m + b];
    v[a] * (la.exp() - s.surv[a]) + v[b] * (lb.exp() - s.surv[b])
}

/// First-improvement swaps among pairs of (weapon, target) placements where at least one of the
/// two targets is marked in `dirty` (a swap between untouched targets was already checked).
/// Afterwards `dirty` marks exactly the targets this pass changed. Returns whether any applied.
pub(crate) fn swap_pass(s: &mut Shots<'_>, dirty: &mut [bool], eps: f64) -> bool {
    let mut check = dirty.to_vec();
    dirty.fill(false);
    let mut placed: Vec<(usize, usize)> = Vec::new();
    for w in 0..s.weapons() {
        for j in 0..s.m {
            if s.count(w, j) > 0 {
                placed.push((w, j));
            }
        }
    }
    let mut improved = false;
    let mut p = 0;
    while p < placed.len() {
        let (w, a) = placed[p];
        let mut applied = false;
        for q in 0..placed.len() {
            let (k, b) = placed[q];
            if k == w || a == b || (!check[a] && !check[b]) || s.count(w, a) == 0 {
                continue;
            }
            if s.count(k, b) == 0 || swap_delta(s, w, a, k, b) >= -eps {
                continue;
            }
            s.remove(w, a);
            s.remove(k, b);
            s.add(w, b);
            s.add(k, a);
            for t in [a, b] {
                dirty[t] = true;
                check[t] = true;
            }
            placed.push((w, b));
            placed.push((k, a));
            improved = true;
            applied = true;
            break;
        }
        if !applied {
            p += 1;
        }
    }
    improved
}

/// Descent to a local optimum of shifts and swaps. `dirty` marks targets changed since the last
/// local optimum (all of them for a fresh start).
pub(crate) fn descend(s: &mut Shots<'_>, dirty: &mut [bool], eps: f64) {
    loop {
        while shift_pass(s, dirty, eps) {}
        if !dirty.iter().any(|&d| d) || !swap_pass(s, dirty, eps) {
            break;
        }
    }
    dirty.fill(false);
}

//! A very large neighbourhood over copies: take a set `R` of weapons, lift all their copies,
//! and put them back optimally over a set `T` of targets (those they shot at plus each one's
//! best ones), everyone else fixed. Exact for that set by dynamic programming over the targets:
//! with the others fixed, `S` is a sum over targets of `V_t exp(L_t) Π_{w∈R} q_wt^{c_w}`, so
//! the state is the vector of copies of each weapon used so far (`Π (μ_w + 1)` states). The
//! neighbourhood holds every shift, swap and multi-copy exchange among the weapons of `R`,
//! including cyclic exchanges through several targets.

use super::shots::Shots;
use std::collections::HashMap;

/// Largest number of DP states (`Π (μ_w + 1)` over the weapons of a set).
pub(crate) const MAX_STATES: usize = 4096;

/// Compatible `(state, choice, state + choice)` triples of a mixed-radix state space.
type Triples = Vec<(u16, u16, u16)>;

/// Scratch space and the triple tables, cached per vector of uses.
#[derive(Debug, Default)]
pub(crate) struct Reoptimiser {
    triples: HashMap<Vec<u32>, Triples>,
    targets: Vec<usize>,
    mark: Vec<bool>,
    cost: Vec<f64>,
    choice: Vec<u16>,
    f: Vec<f64>,
    nf: Vec<f64>,
    /// Reoptimisations run.
    pub calls: u64,
    /// Of which improved `S`.
    pub improved: u64,
}

/// Number of states of weapons with uses `mu`.
pub(crate) fn states(mu: &[u32]) -> usize {
    mu.iter().map(|&u| u as usize + 1).product()
}

fn build_triples(mu: &[u32]) -> Triples {
    let p = states(mu);
    let digits = |mut s: usize| -> Vec<u32> {
        mu.iter()
            .map(|&u| {
                let d = (s % (u as usize + 1)) as u32;
                s /= u as usize + 1;
                d
            })
            .collect()
    };
    let all: Vec<Vec<u32>> = (0..p).map(digits).collect();
    let mut out = Vec::new();
    for (s, ds) in all.iter().enumerate() {
        for (c, dc) in all.iter().enumerate() {
            if ds.iter().zip(dc).zip(mu).all(|((a, b), u)| a + b <= *u) {
                // Digits never carry, so the index of the sum is the sum of the indices.
                out.push((s as u16, c as u16, (s + c) as u16));
            }
        }
    }
    out
}

impl Reoptimiser {
    /// Reoptimises the copies of `set` (distinct weapons, `Π (μ_w+1) <= MAX_STATES`) over their
    /// current targets and each weapon's `extra` best targets. Applies the optimum if it lowers
    /// `S` by more than `eps`, marking changed targets in `dirty`; returns whether it did.
    pub fn run(
        &mut self,
        s: &mut Shots<'_>,
        set: &[usize],
        extra: usize,
        dirty: &mut [bool],
        eps: f64,
    ) -> bool {
        self.calls += 1;
        let mu: Vec<u32> = set.iter().map(|&w| s.mu[w]).collect();
        let p = states(&mu);
        if set.is_empty() || p > MAX_STATES {
            return false;
        }
        self.choose_targets(s, set, extra);
        let before: f64 = self
            .targets
            .iter()
            .map(|&t| s.pb.weights()[t] * s.surv[t])
            .sum();
        self.fill_costs(s, set, &mu);
        let triples = self
            .triples
            .entry(mu.clone())
            .or_insert_with(|| build_triples(&mu));
        let nt = self.targets.len();
        self.choice.clear();
        self.choice.resize(nt * p, 0);
        self.f.clear();
        self.f.resize(p, f64::INFINITY);
        self.f[0] = 0.0;
        for t in 0..nt {
            self.nf.clear();
            self.nf.resize(p, f64::INFINITY);
            let cost = &self.cost[t * p..(t + 1) * p];
            let choice = &mut self.choice[t * p..(t + 1) * p];
            for &(a, c, b) in triples.iter() {
                let v = self.f[a as usize] + cost[c as usize];
                if v < self.nf[b as usize] {
                    self.nf[b as usize] = v;
                    choice[b as usize] = c;
                }
            }
            std::mem::swap(&mut self.f, &mut self.nf);
        }
        let (mut state, best) =
            self.f
                .iter()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |acc, (k, &v)| {
                        if v < acc.1 { (k, v) } else { acc }
                    },
                );
        if best >= before - eps {
            return false;
        }
        self.improved += 1;
        s.lift_weapons(set, dirty);
        for t in (0..nt).rev() {
            let c = self.choice[t * p + state] as usize;
            state -= c;
            let target = self.targets[t];
            let mut rest = c;
            for (k, &w) in set.iter().enumerate() {
                let radix = mu[k] as usize + 1;
                for _ in 0..rest % radix {
                    s.add(w, target);
                    dirty[target] = true;
                }
                rest /= radix;
            }
        }
        true
    }

    /// `T`: the targets the set shoots at, plus each weapon's `extra` best targets by the gain
    /// of a first copy once the set is lifted.
    fn choose_targets(&mut self, s: &Shots<'_>, set: &[usize], extra: usize) {
        let m = s.m;
        self.mark.clear();
        self.mark.resize(m, false);
        self.targets.clear();
        for &w in set {
            for j in 0..m {
                if s.count(w, j) > 0 && !self.mark[j] {
                    self.mark[j] = true;
                    self.targets.push(j);
                }
            }
        }
        let mut ranked: Vec<(f64, usize)> = Vec::with_capacity(m);
        for &w in set {
            ranked.clear();
            for j in 0..m {
                let lifted = lifted_log(s, set, j);
                let g = s.ve[w * m + j] * lifted.exp();
                if g > 0.0 {
                    ranked.push((g, j));
                }
            }
            let take = extra.min(ranked.len());
            if take == 0 {
                continue;
            }
            if take < ranked.len() {
                ranked.select_nth_unstable_by(take - 1, |a, b| b.0.total_cmp(&a.0));
            }
            for &(_, j) in &ranked[..take] {
                if !self.mark[j] {
                    self.mark[j] = true;
                    self.targets.push(j);
                }
            }
        }
    }

    /// `cost[t][c]`: target `t`'s surviving value with choice `c` of copies of the set.
    fn fill_costs(&mut self, s: &Shots<'_>, set: &[usize], mu: &[u32]) {
        let p = states(mu);
        let m = s.m;
        self.cost.clear();
        self.cost.resize(self.targets.len() * p, 0.0);
        for (t, &j) in self.targets.iter().enumerate() {
            let base = lifted_log(s, set, j);
            let v = s.pb.weights()[j];
            for c in 0..p {
                let (mut rest, mut log, mut allowed) = (c, base, true);
                for (k, &w) in set.iter().enumerate() {
                    let radix = mu[k] as usize + 1;
                    let d = rest % radix;
                    rest /= radix;
                    if d > 0 {
                        allowed &= s.ok[w * m + j];
                        log += d as f64 * s.lq[w * m + j];
                    }
                }
                self.cost[t * p + c] = if allowed {
                    v * log.exp()
                } else {
                    f64::INFINITY
                };
            }
        }
    }
}

/// `L_j` without the copies of `set`.
fn lifted_log(s: &Shots<'_>, set: &[usize], j: usize) -> f64 {
    let mut log = s.logs[j];
    for &w in set {
        let c = s.count(w, j);
        if c > 0 {
            log -= f64::from(c) * s.lq[w * s.m + j];
        }
    }
    log
}

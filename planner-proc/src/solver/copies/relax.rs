//! A lower bound on the surviving value `S` from the convex relaxation
//! `min f(y) = Σ_j V_j exp(Σ_w y_wj ln(1 - e_wj))` over `y >= 0`, `Σ_j y_wj <= μ_w` (the copies
//! of a weapon may be split into fractions). `f` is convex and equals `S` at integer points, so
//! for any feasible `y` the Frank-Wolfe gap gives `S* >= f(y) + min_{z} ∇f(y)·(z - y)`, and the
//! minimum over the polytope puts each weapon's `μ_w` on its steepest target. The relaxation
//! is solved by exact block coordinate descent: one weapon's fractions at a time, by water
//! filling (with the others fixed the block is separable and convex; its KKT point has
//! `V_j exp(L_j) b_j = λ` on the targets it uses, `b_j = -ln(1 - e_wj)`).

use super::shots::Shots;

/// Best lower bound on `S` after `sweeps` passes over the weapons (fewer if `stop` says so),
/// starting from the counts of `s`.
pub(crate) fn survival_lower_bound(s: &Shots<'_>, sweeps: u32, stop: &dyn Fn() -> bool) -> f64 {
    let (nw, m) = (s.weapons(), s.m);
    let mut y: Vec<f64> = s.x.iter().map(|&c| f64::from(c)).collect();
    let mut logs = s.logs.clone();
    let mut order: Vec<(f64, usize)> = Vec::with_capacity(m);
    let mut best = gap_bound(s, &y, &logs);
    for _ in 0..sweeps {
        if stop() {
            break;
        }
        for w in 0..nw {
            water_fill(s, w, &mut y, &mut logs, &mut order);
        }
        // Rebuild the sums so that rounding does not creep into the bound.
        logs.fill(0.0);
        for w in 0..nw {
            for j in 0..m {
                logs[j] += y[w * m + j] * s.lq[w * m + j];
            }
        }
        best = best.max(gap_bound(s, &y, &logs));
    }
    best
}

/// Places weapon `w`'s `μ_w` units optimally with every other weapon fixed.
fn water_fill(
    s: &Shots<'_>,
    w: usize,
    y: &mut [f64],
    logs: &mut [f64],
    order: &mut Vec<(f64, usize)>,
) {
    let m = s.m;
    let v = s.pb.weights();
    order.clear();
    for j in 0..m {
        let k = w * m + j;
        logs[j] -= y[k] * s.lq[k];
        y[k] = 0.0;
        let b = -s.lq[k];
        if b > 0.0 && v[j] > 0.0 {
            order.push((v[j].ln() + logs[j] + b.ln(), j));
        }
    }
    if order.is_empty() {
        return;
    }
    order.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mu = f64::from(s.mu[w]);
    let (mut num, mut den) = (0.0, 0.0);
    let mut level = f64::NEG_INFINITY;
    let mut active = 0;
    for (k, &(lc, j)) in order.iter().enumerate() {
        let b = -s.lq[w * m + j];
        num += lc / b;
        den += 1.0 / b;
        level = (num - mu) / den;
        active = k + 1;
        if order.get(k + 1).is_none_or(|next| level >= next.0) {
            break;
        }
    }
    for &(lc, j) in &order[..active] {
        let k = w * m + j;
        let b = -s.lq[k];
        let amount = ((lc - level) / b).max(0.0);
        y[k] = amount;
        logs[j] -= b * amount;
    }
}

/// `f(y) + min_z ∇f(y)·(z - y)`: a lower bound on every integer (and fractional) `S`.
fn gap_bound(s: &Shots<'_>, y: &[f64], logs: &[f64]) -> f64 {
    let m = s.m;
    let v = s.pb.weights();
    let surv: Vec<f64> = logs.iter().map(|l| l.exp()).collect();
    let mut bound: f64 = (0..m).map(|j| v[j] * surv[j]).sum();
    for w in 0..s.weapons() {
        let mut steepest = 0.0f64;
        for j in 0..m {
            let k = w * m + j;
            // -∂f/∂y_wj.
            let slope = -v[j] * surv[j] * s.lq[k];
            steepest = steepest.max(slope);
            bound += slope * y[k];
        }
        bound -= f64::from(s.mu[w]) * steepest;
    }
    bound
}

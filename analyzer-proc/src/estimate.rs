//! The Analyzer's estimators: QualityDegree (Beta–Bernoulli per robot type and fire type), the
//! logistic growth rate per fire type (ridge regression toward a prior), and the occurrence
//! frequency of fire types (Gamma–Poisson), plus the logistic helpers they share.

use serde::{Deserialize, Serialize};

use crate::config::AnalyzerConfig;

/// One tick of the world's logistic growth: `I + g·I·(1 − I)`, kept in `[0, 1]`.
pub fn logistic_step(intensity: f64, growth: f64) -> f64 {
    (intensity + growth * intensity * (1.0 - intensity)).clamp(0.0, 1.0)
}

/// Mean over `[0, horizon]` ticks of the continuous logistic `I(t) = 1 / (1 + A e^{−g t})`,
/// `A = (1 − I₀)/I₀`, through `I₀`:
/// `Ī = 1 + ln(I₀ + (1 − I₀) e^{−g H}) / (g H)`, and `I₀` when `g H → 0`. Evaluated without
/// overflow for either sign of `g`.
pub fn mean_logistic(intensity: f64, growth: f64, horizon: f64) -> f64 {
    let i0 = intensity.clamp(0.0, 1.0);
    let x = growth * horizon;
    if i0 <= 0.0 || i0 >= 1.0 || x.abs() < 1e-9 || !x.is_finite() {
        return i0;
    }
    // ln(I₀ + (1 − I₀) e^{−x}), written so that e^{…} never overflows.
    let log_term = if x >= 0.0 {
        (i0 + (1.0 - i0) * (-x).exp()).ln()
    } else {
        -x + (i0 * x.exp() + (1.0 - i0)).ln()
    };
    (1.0 + log_term / x).clamp(0.0, 1.0)
}

/// QualityDegree: the probability that one suppression attempt of a robot type on a fire type
/// succeeds.
///
/// Estimator: the posterior mean under a Beta prior centred on the scenario's prior `π` with
/// pseudo-count `s`: prior `Beta(s·π, s·(1 − π))`, and after `S` successes and `F` failures
/// `p̂ = (s·π + S) / (s + S + F)`. With no data `p̂ = π`; as data grows `p̂ → S / (S + F)`,
/// which converges to the true probability (attempts are independent Bernoulli draws).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QualityDegree {
    strength: f64,
    /// `[robot type][fire type]`.
    prior: Vec<Vec<f64>>,
    successes: Vec<Vec<u64>>,
    failures: Vec<Vec<u64>>,
}

impl QualityDegree {
    /// The priors of `config`, with no evidence yet.
    pub fn new(config: &AnalyzerConfig) -> Self {
        let n_fire = config.fire_types.len();
        let prior: Vec<Vec<f64>> = config.robot_types.iter().map(|t| t.prior.clone()).collect();
        Self {
            strength: config.prior_strength,
            successes: vec![vec![0; n_fire]; prior.len()],
            failures: vec![vec![0; n_fire]; prior.len()],
            prior,
        }
    }

    /// Robot types × fire types.
    pub fn dimensions(&self) -> (usize, usize) {
        (self.prior.len(), self.prior.first().map_or(0, Vec::len))
    }

    /// Records one attempt's outcome; out-of-range indices are ignored (callers check them).
    pub fn record(&mut self, robot_type: usize, fire_type: usize, success: bool) {
        let table = if success {
            &mut self.successes
        } else {
            &mut self.failures
        };
        if let Some(n) = table.get_mut(robot_type).and_then(|r| r.get_mut(fire_type)) {
            *n += 1;
        }
    }

    /// Adds `successes` and `failures` at once (outcomes counted elsewhere); out-of-range
    /// indices are ignored.
    pub fn add_counts(
        &mut self,
        robot_type: usize,
        fire_type: usize,
        successes: u64,
        failures: u64,
    ) {
        for (table, n) in [
            (&mut self.successes, successes),
            (&mut self.failures, failures),
        ] {
            if let Some(c) = table.get_mut(robot_type).and_then(|r| r.get_mut(fire_type)) {
                *c += n;
            }
        }
    }

    /// `p̂ = (s·π + S) / (s + S + F)`; 0 for unknown indices.
    pub fn estimate(&self, robot_type: usize, fire_type: usize) -> f64 {
        let (s, f) = self.counts(robot_type, fire_type);
        beta_mean(self.prior(robot_type, fire_type), self.strength, s, f)
    }

    /// The prior `π`; 0 for unknown indices.
    pub fn prior(&self, robot_type: usize, fire_type: usize) -> f64 {
        self.prior
            .get(robot_type)
            .and_then(|r| r.get(fire_type))
            .copied()
            .unwrap_or(0.0)
    }

    /// `(successes, failures)` recorded.
    pub fn counts(&self, robot_type: usize, fire_type: usize) -> (u64, u64) {
        let get = |t: &Vec<Vec<u64>>| {
            t.get(robot_type)
                .and_then(|r| r.get(fire_type))
                .copied()
                .unwrap_or(0)
        };
        (get(&self.successes), get(&self.failures))
    }
}

/// Posterior mean of a Beta prior with mean `prior` and pseudo-count `strength` after
/// `successes` and `failures`.
pub fn beta_mean(prior: f64, strength: f64, successes: u64, failures: u64) -> f64 {
    let (s, f) = (successes as f64, failures as f64);
    ((strength * prior + s) / (strength + s + f)).clamp(0.0, 1.0)
}

/// The logistic growth rate of one fire type, learned from consecutive observations of its
/// fires.
///
/// Model (the world's): between ticks `t` and `t + 1` a fire first loses `step · n_t` to the
/// `n_t` successful attempts of tick `t`, then grows: `I_{t+1} = I' + g·I'(1 − I') + noise`
/// with `I' = I_t − step·n_t`. With `y = I_{t+1} − I'` and `z = I'(1 − I')`, the estimate is
/// ridge regression toward the prior `g₀`:
/// `ĝ = (Σ y z + λ₀ g₀) / (Σ z² + λ₀)`, `λ₀ = prior_ticks / 16` (the weight of `prior_ticks`
/// observations at `I' = ½`, where `z² = 1/16`). Unbiased as data grows because the noise has
/// zero mean and is independent of `z`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GrowthEstimate {
    prior: f64,
    weight: f64,
    sum_yz: f64,
    sum_zz: f64,
    transitions: u64,
}

impl GrowthEstimate {
    /// No data yet: the estimate is `prior`.
    pub fn new(prior: f64, prior_ticks: f64) -> Self {
        Self {
            prior,
            weight: prior_ticks / 16.0,
            sum_yz: 0.0,
            sum_zz: 0.0,
            transitions: 0,
        }
    }

    /// One observed transition from `after_suppression` (`I'`) to `next` (`I_{t+1}`).
    /// Transitions where the clamp at 1 may have acted are skipped (they would bias `ĝ` low).
    pub fn observe(&mut self, after_suppression: f64, next: f64) {
        if !(after_suppression.is_finite() && next.is_finite()) || next >= 1.0 - 1e-6 {
            return;
        }
        let z = after_suppression * (1.0 - after_suppression);
        if z <= 0.0 {
            return;
        }
        self.sum_yz += (next - after_suppression) * z;
        self.sum_zz += z * z;
        self.transitions += 1;
    }

    /// `ĝ`, in `[−1, 1]`.
    pub fn estimate(&self) -> f64 {
        ((self.sum_yz + self.weight * self.prior) / (self.sum_zz + self.weight)).clamp(-1.0, 1.0)
    }

    /// Transitions used.
    pub fn transitions(&self) -> u64 {
        self.transitions
    }
}

/// The growth rate of every fire type: one [`GrowthEstimate`] per type, from the
/// configuration's priors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct GrowthRates {
    by_type: Vec<GrowthEstimate>,
}

impl GrowthRates {
    /// The priors of `config`, with no evidence yet.
    pub fn new(config: &AnalyzerConfig) -> Self {
        Self {
            by_type: config
                .fire_types
                .iter()
                .map(|f| GrowthEstimate::new(f.growth, config.growth_prior_ticks))
                .collect(),
        }
    }

    /// Fire types.
    pub fn len(&self) -> usize {
        self.by_type.len()
    }

    /// No fire type.
    pub fn is_empty(&self) -> bool {
        self.by_type.is_empty()
    }

    /// The estimator of fire type `fire_type`.
    pub fn get(&self, fire_type: u32) -> Option<&GrowthEstimate> {
        self.by_type.get(fire_type as usize)
    }

    /// `ĝ` of fire type `fire_type`; 0 for unknown types.
    pub fn rate(&self, fire_type: u32) -> f64 {
        self.get(fire_type).map_or(0.0, GrowthEstimate::estimate)
    }

    /// One transition of a fire of type `fire_type` (see [`GrowthEstimate::observe`]);
    /// ignored for unknown types.
    pub fn observe(&mut self, fire_type: u32, after_suppression: f64, next: f64) {
        if let Some(g) = self.by_type.get_mut(fire_type as usize) {
            g.observe(after_suppression, next);
        }
    }
}

/// Occurrence frequency of fire types from observed arrivals (distinct fires first seen).
///
/// Estimator: each type's arrivals are a Poisson process of rate `λ_k` per tick; with a
/// `Gamma(1, 1)` prior (one pseudo-arrival in one pseudo-tick) the posterior mean after `N_k`
/// arrivals in `T` ticks is `λ̂_k = (N_k + 1) / (T + 1)`, and eq. 1 gives
/// `P_k = λ̂_k / Σ λ̂ = (N_k + 1) / (N + K)`: Laplace's rule of succession over `K` types.
/// Fires present at the start count as arrivals at their first sighting; a fire first seen late
/// counts when it is seen, not when it started.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Occurrence {
    arrivals: Vec<u64>,
    first_tick: Option<u64>,
    last_tick: Option<u64>,
}

impl Occurrence {
    /// No arrivals over no time, for `fire_types` types.
    pub fn new(fire_types: usize) -> Self {
        Self {
            arrivals: vec![0; fire_types],
            first_tick: None,
            last_tick: None,
        }
    }

    /// A new fire of type `fire_type` was first seen.
    pub fn arrival(&mut self, fire_type: usize) {
        if let Some(n) = self.arrivals.get_mut(fire_type) {
            *n += 1;
        }
    }

    /// Tick `tick` was observed (extends the exposure).
    pub fn observe_tick(&mut self, tick: u64) {
        self.first_tick = Some(self.first_tick.map_or(tick, |t| t.min(tick)));
        self.last_tick = Some(self.last_tick.map_or(tick, |t| t.max(tick)));
    }

    /// Ticks of exposure `T`.
    pub fn elapsed_ticks(&self) -> u64 {
        match (self.first_tick, self.last_tick) {
            (Some(a), Some(b)) => b - a + 1,
            _ => 0,
        }
    }

    /// Arrivals `N_k` seen.
    pub fn arrivals(&self, fire_type: usize) -> u64 {
        self.arrivals.get(fire_type).copied().unwrap_or(0)
    }

    /// `λ̂_k = (N_k + 1) / (T + 1)` per tick.
    pub fn rate(&self, fire_type: usize) -> f64 {
        (self.arrivals(fire_type) as f64 + 1.0) / (self.elapsed_ticks() as f64 + 1.0)
    }

    /// `P_k = (N_k + 1) / (N + K)` (eq. 1).
    pub fn probability(&self, fire_type: usize) -> f64 {
        let k = self.arrivals.len() as f64;
        let n: u64 = self.arrivals.iter().sum();
        if fire_type >= self.arrivals.len() {
            return 0.0;
        }
        (self.arrivals(fire_type) as f64 + 1.0) / (n as f64 + k)
    }
}

#[cfg(test)]
mod tests;

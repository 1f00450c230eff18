//! Seeded random instances for tests and the benchmark.
//!
//! The "field" family follows `docs/MODEL.md`: robots and threats on the unit square, the cost of a
//! pair is the travel distance plus a fixed working cost, the normalised performance degree
//! `x̄_ij = (d_worst - d_ij) / (d_worst - d_best)` (eq. 3 with the sign corrected) falls with
//! the distance, `e_ij = p_i · (0.3 + 0.7 x̄_ij)` with a robot quality `p_i`, and goal values
//! `w_j = P_k q_k` with `q_k` on the paper's Table I scale.

use crate::model::{ModelError, ObjectiveKind, Problem, ProblemSpec};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Options of [`field`].
#[derive(Debug, Clone, PartialEq)]
pub struct FieldConfig {
    /// Budget as a fraction of `Σ_i min_j c_ij` (the cost of sending every robot to its cheapest
    /// goal); `None` = no budget.
    pub budget_fraction: Option<f64>,
    /// Same capacity for every goal; `None` = unlimited.
    pub capacity: Option<u32>,
    /// Probability that a pair is ineligible (wrong capability).
    pub ineligible: f64,
    /// Objective kind.
    pub objective: ObjectiveKind,
}

impl Default for FieldConfig {
    fn default() -> Self {
        Self {
            budget_fraction: None,
            capacity: None,
            ineligible: 0.0,
            objective: ObjectiveKind::Saturating,
        }
    }
}

/// Table I's quantitative values of danger and damage.
const TABLE_I: [f64; 9] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9];

/// A random field instance with `n` robots and `m` goals.
pub fn field(n: usize, m: usize, seed: u64, cfg: &FieldConfig) -> Result<Problem, ModelError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let robots: Vec<(f64, f64)> = (0..n).map(|_| (rng.random(), rng.random())).collect();
    let goals: Vec<(f64, f64)> = (0..m).map(|_| (rng.random(), rng.random())).collect();
    let quality: Vec<f64> = (0..n).map(|_| rng.random_range(0.4..0.95)).collect();
    let freq: Vec<f64> = (0..m).map(|_| rng.random_range(0.2..1.0)).collect();
    let fsum: f64 = freq.iter().sum::<f64>().max(1e-12);
    let weights: Vec<f64> = freq
        .iter()
        .map(|f| {
            let q = TABLE_I[rng.random_range(0..TABLE_I.len())];
            // Scaled by m so that W is of order m, independent of the instance size.
            m as f64 * f / fsum * q
        })
        .collect();
    let dist = |r: (f64, f64), g: (f64, f64)| ((r.0 - g.0).powi(2) + (r.1 - g.1).powi(2)).sqrt();
    let mut p = vec![vec![0.0; m]; n];
    let mut cost = vec![vec![None; m]; n];
    for j in 0..m {
        let d: Vec<f64> = (0..n).map(|i| dist(robots[i], goals[j])).collect();
        let best = d.iter().copied().fold(f64::INFINITY, f64::min);
        let worst = d.iter().copied().fold(0.0, f64::max);
        for i in 0..n {
            let xbar = if worst > best {
                (worst - d[i]) / (worst - best)
            } else {
                1.0
            };
            p[i][j] = quality[i] * (0.3 + 0.7 * xbar);
            if !rng.random_bool(cfg.ineligible.clamp(0.0, 1.0)) {
                cost[i][j] = Some(0.1 + d[i]);
            }
        }
    }
    let budget = cfg.budget_fraction.map(|f| {
        f * cost
            .iter()
            .map(|row| row.iter().flatten().copied().fold(f64::INFINITY, f64::min))
            .filter(|c| c.is_finite())
            .sum::<f64>()
    });
    Problem::new(ProblemSpec {
        objective: cfg.objective,
        weights,
        p,
        cost: Some(cost),
        budget,
        capacity: cfg.capacity.map(|u| vec![Some(u); m]),
        robot_ids: None,
        goal_ids: None,
    })
}

/// Robots identical per goal (`e_ij = e_j`), every pair costs 1, at most `robots_allowed`
/// robots (a budget of that many unit costs), optional common capacity. Greedy is exact here:
/// the marginal gains of goal j, `w_j e_j (1 - e_j)^(k-1)`, fall with k.
pub fn goal_only(
    n: usize,
    m: usize,
    seed: u64,
    robots_allowed: Option<usize>,
    capacity: Option<u32>,
) -> Result<Problem, ModelError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let e: Vec<f64> = (0..m).map(|_| rng.random_range(0.05..0.9)).collect();
    let weights: Vec<f64> = (0..m).map(|_| rng.random_range(0.1..1.0)).collect();
    Problem::new(ProblemSpec {
        objective: ObjectiveKind::Saturating,
        weights,
        p: vec![e; n],
        cost: Some(vec![vec![Some(1.0); m]; n]),
        budget: robots_allowed.map(|k| k as f64),
        capacity: capacity.map(|u| vec![Some(u); m]),
        robot_ids: None,
        goal_ids: None,
    })
}

/// The optimum of a [`goal_only`] problem, computed independently of every solver: the sum of
/// the largest `K` marginal gains `w_j e_j (1-e_j)^(k-1)` (k up to the capacity), with `K` the
/// number of robots allowed.
pub fn goal_only_optimum(pb: &Problem) -> f64 {
    let n = pb.robots();
    let allowed = pb.budget().map_or(n, |b| (b.floor() as usize).min(n));
    let mut marginals = Vec::new();
    for j in 0..pb.goals() {
        let (w, e) = (pb.weights()[j], if n > 0 { pb.e(0, j) } else { 0.0 });
        let cap = (pb.capacity(j) as usize).min(n);
        let mut surv = 1.0;
        for _ in 0..cap {
            marginals.push(w * surv * e);
            surv *= 1.0 - e;
        }
    }
    marginals.sort_by(|a, b| b.total_cmp(a));
    marginals.iter().take(allowed).sum()
}

/// A weapon–target instance in the form of the public WTA files (Andersen, Pavlikov & Toffolo
/// 2022): integer target values uniform in 1..=100 and kill probabilities uniform in [0, 1),
/// which is how the files in `shared/bench/wta` are distributed (values 1..100, p from 6e-5 to
/// 0.99998, flat over its deciles).
#[derive(Debug, Clone, PartialEq)]
pub struct WtaInstance {
    /// Uses per weapon `μ`.
    pub uses: usize,
    /// Target values `V_j`.
    pub values: Vec<u32>,
    /// `p[i][j]`: weapon `i` destroys target `j`.
    pub p: Vec<Vec<f64>>,
}

impl WtaInstance {
    /// A seeded instance of `weapons` weapons, `targets` targets and `uses` uses per weapon.
    pub fn random(weapons: usize, targets: usize, uses: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let values = (0..targets).map(|_| rng.random_range(1..=100u32)).collect();
        let p = (0..weapons)
            .map(|_| (0..targets).map(|_| rng.random::<f64>()).collect())
            .collect();
        Self { uses, values, p }
    }

    /// The WTA text format (`m n mu`, the values, `i j p` lines; p with 12 decimals like the
    /// files).
    pub fn to_text(&self) -> String {
        use std::fmt::Write as _;
        let (m, n) = (self.p.len(), self.values.len());
        let mut out = String::with_capacity(24 * m * n + 8 * n + 32);
        let _ = writeln!(out, "{m} {n} {}", self.uses);
        for v in &self.values {
            let _ = writeln!(out, "{v}");
        }
        for (i, row) in self.p.iter().enumerate() {
            for (j, p) in row.iter().enumerate() {
                let _ = writeln!(out, "{i} {j} {p:.12}");
            }
        }
        out
    }

    /// The problem, read back from [`Self::to_text`] so that it equals what a file of this
    /// instance would give.
    pub fn problem(&self) -> Result<Problem, crate::instance::InstanceError> {
        crate::instance::parse(&self.to_text(), crate::instance::Format::Wta)
    }
}

/// A planning problem of the in-loop planner's shape in the default scenario
/// (`scenarios/paper.toml`) scaled to `robots`: its five fires (brush, brush, fuel, fuel,
/// chemical: the Analyzer's weights and the crews as capacities), every robot a candidate for
/// every fire, saturating, no budget, effects 0.03–0.11 and costs 240–285 by robot type and
/// distance, as in the problems `orchestrator run --planner-problems` wrote at 100 and 10 000
/// robots.
pub fn in_loop(robots: usize, seed: u64) -> Result<Problem, ModelError> {
    const WEIGHTS: [f64; 5] = [0.2857, 0.2857, 0.66, 0.66, 0.8394];
    const CREWS: [u32; 5] = [12, 12, 10, 10, 8];
    const FIRE_TYPE: [usize; 5] = [0, 0, 1, 1, 2];
    // Believed effect per robot type (water, foam, powder, scout) and fire type.
    const BASE: [[f64; 3]; 4] = [
        [0.11, 0.09, 0.05],
        [0.06, 0.10, 0.06],
        [0.06, 0.06, 0.09],
        [0.045, 0.045, 0.045],
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut p = vec![vec![0.0; 5]; robots];
    let mut cost = vec![vec![None; 5]; robots];
    for (row, costs) in p.iter_mut().zip(&mut cost) {
        let kind = rng.random_range(0..BASE.len());
        for j in 0..5 {
            let near = rng.random::<f64>();
            row[j] = BASE[kind][FIRE_TYPE[j]] * (0.75 + 0.25 * near);
            costs[j] = Some(240.0 + 45.0 * (1.0 - near));
        }
    }
    Problem::new(ProblemSpec {
        objective: ObjectiveKind::Saturating,
        weights: WEIGHTS.to_vec(),
        p,
        cost: Some(cost),
        budget: None,
        capacity: Some(CREWS.iter().map(|&c| Some(c)).collect()),
        robot_ids: None,
        goal_ids: None,
    })
}

//! The allocation model of `docs/MODEL.md`: robots, goals, effective removal
//! probabilities `e_ij`, costs `c_ij` (with ineligible pairs), an optional budget `C_des`, optional
//! per-goal capacities, and the saturating or additive prevented damage `W`.
//!
//! [`Evaluator`] keeps per-goal log-survival sums (saturating) or probability sums (additive) so
//! that moving or swapping robots is evaluated in O(1).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::OnceLock;

/// Robot index meaning "idle" inside compact assignment vectors.
pub(crate) const IDLE: u32 = u32::MAX;

/// Capacity value meaning "no limit on the number of robots on this goal".
pub const UNLIMITED: u32 = u32::MAX;

/// How the robots on one goal combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectiveKind {
    /// Independent attempts: `w_j (1 - prod_i (1 - e_ij))` (default).
    #[default]
    Saturating,
    /// The paper's eq. 6-7 read literally, capped: `w_j min(1, sum_i e_ij)`.
    Additive,
}

impl fmt::Display for ObjectiveKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Saturating => "saturating",
            Self::Additive => "additive",
        })
    }
}

/// Invalid problem data; `field` is a path such as `p[3][7]` or `weights[2]`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A value is out of its domain (NaN, negative, probability outside `[0, 1]`, ...).
    #[error("{field}: {reason}")]
    InvalidValue {
        /// Path of the offending field.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A vector or matrix row has the wrong length.
    #[error("{field}: expected {expected} entries, found {found}")]
    Shape {
        /// Path of the offending vector.
        field: String,
        /// Required length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> ModelError {
    ModelError::InvalidValue {
        field: field.into(),
        reason: reason.into(),
    }
}

/// Plain input data for [`Problem::new`], validated there. Row `i` of `p` and `cost` is robot `i`,
/// column `j` is goal `j`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ProblemSpec {
    /// Saturating (default) or additive combination.
    pub objective: ObjectiveKind,
    /// Goal values `w_j >= 0`, one per goal.
    pub weights: Vec<f64>,
    /// Effective removal probabilities `e_ij` in `[0, 1]`, `n` rows of `m`.
    pub p: Vec<Vec<f64>>,
    /// Costs `c_ij >= 0`, `None` = ineligible pair; absent = every pair costs 0.
    pub cost: Option<Vec<Vec<Option<f64>>>>,
    /// Budget `C_des` on the total cost; absent = unlimited.
    pub budget: Option<f64>,
    /// Per-goal capacity `u_j` (robots at most); `None` entry or absent = unlimited.
    pub capacity: Option<Vec<Option<u32>>>,
    /// Stable external robot ids (default `0..n`).
    pub robot_ids: Option<Vec<u32>>,
    /// Stable external goal ids (default `0..m`).
    pub goal_ids: Option<Vec<u32>>,
}

/// A validated allocation problem. Dense `n x m` row-major storage; ineligible pairs have
/// infinite cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    objective: ObjectiveKind,
    n: usize,
    m: usize,
    weights: Vec<f64>,
    e: Vec<f64>,
    cost: Vec<f64>,
    budget: Option<f64>,
    capacity: Vec<u32>,
    robot_ids: Vec<u32>,
    goal_ids: Vec<u32>,
    /// `ln(1 - e_ij)`; `-inf` when `e_ij == 1` (handled by kill counts).
    log_q: Vec<f64>,
    /// `w_j e_ij`, the value of robot i alone on goal j.
    we: Vec<f64>,
    /// Per robot: goals with finite cost and `e_ij > 0`, the only useful ones.
    candidates: Vec<Vec<u32>>,
    has_capacity: bool,
    /// Orders of the robots per goal that the solver derives from the problem alone.
    pub(crate) orders: DerivedOrders,
}

/// Robot orders per goal that depend on the problem only, built on first use and kept with it:
/// every repaired particle's refill used to sort them anew (a quarter of a 10 000-robot solve).
/// Slot `k` belongs to the refill ranking `k` (see `solver::greedy`).
#[derive(Debug, Clone, Default)]
pub(crate) struct DerivedOrders(pub(crate) [OnceLock<Vec<Vec<u32>>>; 2]);

/// A cache of what the problem determines: never part of the problem's identity.
impl PartialEq for DerivedOrders {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

fn check_ids(ids: Option<Vec<u32>>, len: usize, field: &str) -> Result<Vec<u32>, ModelError> {
    match ids {
        None => Ok((0..len as u32).collect()),
        Some(ids) => {
            if ids.len() != len {
                return Err(ModelError::Shape {
                    field: field.to_string(),
                    expected: len,
                    found: ids.len(),
                });
            }
            let mut seen = std::collections::HashSet::with_capacity(len);
            for (k, id) in ids.iter().enumerate() {
                if !seen.insert(*id) {
                    return Err(invalid(
                        format!("{field}[{k}]"),
                        format!("duplicate id {id}"),
                    ));
                }
            }
            Ok(ids)
        }
    }
}

impl Problem {
    /// Validates `spec` and builds the problem. Errors name the offending field path.
    pub fn new(spec: ProblemSpec) -> Result<Self, ModelError> {
        let m = spec.weights.len();
        let n = spec.p.len();
        for (j, w) in spec.weights.iter().enumerate() {
            if !w.is_finite() || *w < 0.0 {
                return Err(invalid(
                    format!("weights[{j}]"),
                    format!("weight {w} is not a finite number >= 0"),
                ));
            }
        }
        let mut e = Vec::with_capacity(n * m);
        for (i, row) in spec.p.iter().enumerate() {
            if row.len() != m {
                return Err(ModelError::Shape {
                    field: format!("p[{i}]"),
                    expected: m,
                    found: row.len(),
                });
            }
            for (j, v) in row.iter().enumerate() {
                if !(0.0..=1.0).contains(v) {
                    return Err(invalid(
                        format!("p[{i}][{j}]"),
                        format!("probability {v} outside [0, 1]"),
                    ));
                }
                e.push(*v);
            }
        }
        let cost = match spec.cost {
            None => vec![0.0; n * m],
            Some(rows) => {
                if rows.len() != n {
                    return Err(ModelError::Shape {
                        field: "cost".into(),
                        expected: n,
                        found: rows.len(),
                    });
                }
                let mut cost = Vec::with_capacity(n * m);
                for (i, row) in rows.iter().enumerate() {
                    if row.len() != m {
                        return Err(ModelError::Shape {
                            field: format!("cost[{i}]"),
                            expected: m,
                            found: row.len(),
                        });
                    }
                    for (j, c) in row.iter().enumerate() {
                        match c {
                            None => cost.push(f64::INFINITY),
                            Some(c) if c.is_finite() && *c >= 0.0 => cost.push(*c),
                            Some(c) => {
                                return Err(invalid(
                                    format!("cost[{i}][{j}]"),
                                    format!(
                                        "cost {c} is not a finite number >= 0 (null = ineligible)"
                                    ),
                                ));
                            }
                        }
                    }
                }
                cost
            }
        };
        if let Some(b) = spec.budget
            && (!b.is_finite() || b < 0.0)
        {
            return Err(invalid(
                "budget",
                format!("budget {b} is not a finite number >= 0"),
            ));
        }
        let (capacity, has_capacity) = match spec.capacity {
            None => (vec![UNLIMITED; m], false),
            Some(cap) => {
                if cap.len() != m {
                    return Err(ModelError::Shape {
                        field: "capacity".into(),
                        expected: m,
                        found: cap.len(),
                    });
                }
                let cap: Vec<u32> = cap.into_iter().map(|u| u.unwrap_or(UNLIMITED)).collect();
                let any = cap.iter().any(|&u| (u as usize) < n);
                (cap, any)
            }
        };
        let robot_ids = check_ids(spec.robot_ids, n, "robot_ids")?;
        let goal_ids = check_ids(spec.goal_ids, m, "goal_ids")?;
        let log_q: Vec<f64> = e.iter().map(|&v| (1.0 - v).ln()).collect();
        let we: Vec<f64> = (0..n * m)
            .map(|k| spec.weights[k % m.max(1)] * e[k])
            .collect();
        let candidates = (0..n)
            .map(|i| {
                (0..m as u32)
                    .filter(|&j| {
                        let k = i * m + j as usize;
                        cost[k].is_finite() && e[k] > 0.0 && capacity[j as usize] > 0
                    })
                    .collect()
            })
            .collect();
        Ok(Self {
            objective: spec.objective,
            n,
            m,
            weights: spec.weights,
            e,
            cost,
            budget: spec.budget,
            capacity,
            robot_ids,
            goal_ids,
            log_q,
            we,
            candidates,
            has_capacity,
            orders: DerivedOrders::default(),
        })
    }

    /// Number of robots `n`.
    pub fn robots(&self) -> usize {
        self.n
    }
    /// Number of goals `m`.
    pub fn goals(&self) -> usize {
        self.m
    }
    /// Objective kind.
    pub fn objective_kind(&self) -> ObjectiveKind {
        self.objective
    }
    /// Goal values `w_j`.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
    /// `Σ_j w_j`, the damage at stake.
    pub fn total_weight(&self) -> f64 {
        self.weights.iter().sum()
    }
    /// Effective removal probability `e_ij`.
    pub fn e(&self, i: usize, j: usize) -> f64 {
        self.e[i * self.m + j]
    }
    /// Cost `c_ij`; infinite when the pair is ineligible.
    pub fn cost(&self, i: usize, j: usize) -> f64 {
        self.cost[i * self.m + j]
    }
    /// Whether robot `i` may take goal `j`.
    pub fn eligible(&self, i: usize, j: usize) -> bool {
        self.cost[i * self.m + j].is_finite() && self.capacity[j] > 0
    }
    /// Budget `C_des`, if any.
    pub fn budget(&self) -> Option<f64> {
        self.budget
    }
    /// Capacity of goal `j` ([`UNLIMITED`] when none).
    pub fn capacity(&self, j: usize) -> u32 {
        self.capacity[j]
    }
    /// Whether any goal has a binding capacity.
    pub fn has_capacity(&self) -> bool {
        self.has_capacity
    }
    /// Stable external robot ids, one per row.
    pub fn robot_ids(&self) -> &[u32] {
        &self.robot_ids
    }
    /// Stable external goal ids, one per column.
    pub fn goal_ids(&self) -> &[u32] {
        &self.goal_ids
    }
    /// Goals robot `i` can usefully take (eligible, `e_ij > 0`, capacity > 0).
    pub fn candidates(&self, i: usize) -> &[u32] {
        &self.candidates[i]
    }
    /// `ln(1 - e_ij)` as the evaluator uses it.
    pub(crate) fn log_q(&self, i: usize, j: usize) -> f64 {
        self.log_q[i * self.m + j]
    }
    pub(crate) fn cost_row(&self, i: usize) -> &[f64] {
        &self.cost[i * self.m..(i + 1) * self.m]
    }

    /// The objective evaluated directly from its definition (no incremental state).
    /// `assignment[i]` is robot i's goal or `None`. Out-of-range goals count as idle.
    pub fn objective(&self, assignment: &[Option<usize>]) -> f64 {
        let mut acc = vec![
            match self.objective {
                ObjectiveKind::Saturating => 1.0,
                ObjectiveKind::Additive => 0.0,
            };
            self.m
        ];
        for (i, a) in assignment.iter().enumerate().take(self.n) {
            if let Some(j) = *a
                && j < self.m
            {
                match self.objective {
                    ObjectiveKind::Saturating => acc[j] *= 1.0 - self.e(i, j),
                    ObjectiveKind::Additive => acc[j] += self.e(i, j),
                }
            }
        }
        acc.iter()
            .zip(&self.weights)
            .map(|(a, w)| match self.objective {
                ObjectiveKind::Saturating => w * (1.0 - a),
                ObjectiveKind::Additive => w * a.min(1.0),
            })
            .sum()
    }

    /// Total cost of an assignment (infinite if it uses an ineligible pair).
    pub fn assignment_cost(&self, assignment: &[Option<usize>]) -> f64 {
        assignment
            .iter()
            .enumerate()
            .filter_map(|(i, a)| a.map(|j| (i, j)))
            .map(|(i, j)| {
                if j < self.m {
                    self.cost(i, j)
                } else {
                    f64::INFINITY
                }
            })
            .sum()
    }

    /// Whether an assignment respects eligibility, the budget (with a relative tolerance of
    /// 1e-9) and the capacities.
    pub fn is_feasible(&self, assignment: &[Option<usize>]) -> bool {
        if assignment.len() != self.n {
            return false;
        }
        let mut count = vec![0u32; self.m];
        for (i, a) in assignment.iter().enumerate() {
            if let Some(j) = *a {
                if j >= self.m || !self.eligible(i, j) {
                    return false;
                }
                count[j] += 1;
                if count[j] > self.capacity[j] {
                    return false;
                }
            }
        }
        match self.budget {
            None => true,
            Some(b) => self.assignment_cost(assignment) <= budget_limit(b),
        }
    }
}

/// The budget with the tolerance every feasibility check uses (float sums of costs).
pub(crate) fn budget_limit(b: f64) -> f64 {
    b + 1e-9 * b.abs().max(1.0)
}

/// Incremental state of one assignment: per-goal log-survival sums and kill counts (saturating)
/// or probability sums (additive), robot counts, cost and objective. Moving one robot or swapping
/// two is evaluated and applied in O(1).
#[derive(Debug, Clone)]
pub struct Evaluator<'a> {
    pb: &'a Problem,
    assign: Vec<u32>,
    /// Saturating: `Σ ln(1 - e_ij)` over robots with `e_ij < 1`. Additive: `Σ e_ij`.
    acc: Vec<f64>,
    /// Saturating: number of assigned robots with `e_ij == 1`.
    kills: Vec<u32>,
    /// Saturating: cached survival `exp(acc)` (0 if kills > 0). Additive: `min(1, acc)`.
    surv: Vec<f64>,
    count: Vec<u32>,
    cost: f64,
    value: f64,
}

impl<'a> Evaluator<'a> {
    /// All robots idle.
    pub fn new(pb: &'a Problem) -> Self {
        let sat = pb.objective == ObjectiveKind::Saturating;
        Self {
            pb,
            assign: vec![IDLE; pb.n],
            acc: vec![0.0; pb.m],
            kills: vec![0; pb.m],
            surv: vec![if sat { 1.0 } else { 0.0 }; pb.m],
            count: vec![0; pb.m],
            cost: 0.0,
            value: 0.0,
        }
    }

    /// Starts from `assignment` (entries out of range or ineligible are treated as idle).
    pub fn from_assignment(pb: &'a Problem, assignment: &[Option<usize>]) -> Self {
        let mut ev = Self::new(pb);
        for (i, a) in assignment.iter().enumerate().take(pb.n) {
            if let Some(j) = *a
                && j < pb.m
                && pb.cost(i, j).is_finite()
            {
                ev.assign[i] = j as u32;
            }
        }
        ev.recompute();
        ev
    }

    /// The problem this evaluator works on.
    pub fn problem(&self) -> &'a Problem {
        self.pb
    }

    /// Rebuilds every sum from scratch (removes accumulated rounding).
    pub fn recompute(&mut self) {
        let pb = self.pb;
        let sat = pb.objective == ObjectiveKind::Saturating;
        self.acc.fill(0.0);
        self.kills.fill(0);
        self.count.fill(0);
        self.cost = 0.0;
        for i in 0..pb.n {
            let a = self.assign[i];
            if a == IDLE {
                continue;
            }
            let j = a as usize;
            let k = i * pb.m + j;
            self.count[j] += 1;
            self.cost += pb.cost[k];
            if sat {
                if pb.e[k] >= 1.0 {
                    self.kills[j] += 1;
                } else {
                    self.acc[j] += pb.log_q[k];
                }
            } else {
                self.acc[j] += pb.e[k];
            }
        }
        let mut value = 0.0;
        for j in 0..pb.m {
            self.surv[j] = self.goal_state(j);
            value += self.goal_value(j, self.surv[j]);
        }
        self.value = value;
    }

    #[inline]
    fn goal_state(&self, j: usize) -> f64 {
        match self.pb.objective {
            ObjectiveKind::Saturating => {
                if self.kills[j] > 0 {
                    0.0
                } else {
                    self.acc[j].exp()
                }
            }
            ObjectiveKind::Additive => self.acc[j].min(1.0),
        }
    }

    #[inline]
    fn goal_value(&self, j: usize, state: f64) -> f64 {
        match self.pb.objective {
            ObjectiveKind::Saturating => self.pb.weights[j] * (1.0 - state),
            ObjectiveKind::Additive => self.pb.weights[j] * state,
        }
    }

    /// Current objective `W` (maintained incrementally).
    pub fn value(&self) -> f64 {
        self.value
    }
    /// Current total cost.
    pub fn cost(&self) -> f64 {
        self.cost
    }
    /// Robots currently on goal `j`.
    pub fn count(&self, j: usize) -> u32 {
        self.count[j]
    }
    /// Goal of robot `i`, if any.
    pub fn goal_of(&self, i: usize) -> Option<usize> {
        let a = self.assign[i];
        (a != IDLE).then_some(a as usize)
    }
    pub(crate) fn raw(&self, i: usize) -> u32 {
        self.assign[i]
    }
    pub(crate) fn raw_assignment(&self) -> &[u32] {
        &self.assign
    }
    /// Survival of goal `j` (saturating) or capped probability sum (additive).
    pub fn goal_survival(&self, j: usize) -> f64 {
        self.surv[j]
    }
    /// The assignment as `Option<goal>` per robot.
    pub fn assignment(&self) -> Vec<Option<usize>> {
        (0..self.pb.n).map(|i| self.goal_of(i)).collect()
    }
    /// Whether the budget holds for the current cost plus `extra`.
    #[inline]
    pub fn budget_allows(&self, extra: f64) -> bool {
        match self.pb.budget {
            None => true,
            Some(b) => self.cost + extra <= budget_limit(b),
        }
    }
    /// Whether the current assignment respects budget and capacities (eligibility holds by
    /// construction).
    pub fn feasible(&self) -> bool {
        self.budget_allows(0.0) && (0..self.pb.m).all(|j| self.count[j] <= self.pb.capacity[j])
    }

    /// Saturating: assigned robots on goal `j` with `e_ij == 1`.
    pub(crate) fn kills(&self, j: usize) -> u32 {
        self.kills[j]
    }

    /// Saturating, no kills on goal `j`: its survival if robot `i` (on it) left, computed as
    /// [`Self::loss_of_leaving`] computes it.
    #[inline]
    pub(crate) fn survival_without(&self, i: usize, j: usize) -> f64 {
        (self.acc[j] - self.pb.log_q(i, j)).exp()
    }

    /// Value that goal `j` loses if robot `i` (on it) leaves.
    #[inline]
    pub(crate) fn loss_of_leaving(&self, i: usize, j: usize) -> f64 {
        let pb = self.pb;
        let k = i * pb.m + j;
        match pb.objective {
            ObjectiveKind::Saturating => {
                let s_without = if pb.e[k] >= 1.0 {
                    if self.kills[j] > 1 {
                        0.0
                    } else {
                        self.acc[j].exp()
                    }
                } else if self.kills[j] > 0 {
                    0.0
                } else {
                    (self.acc[j] - pb.log_q[k]).exp()
                };
                pb.weights[j] * (s_without - self.surv[j])
            }
            ObjectiveKind::Additive => {
                let without = (self.acc[j] - pb.e[k]).clamp(0.0, 1.0);
                pb.weights[j] * (self.surv[j] - without)
            }
        }
    }

    /// Value that goal `j` gains if robot `i` (not on it) joins.
    #[inline]
    pub(crate) fn gain_of_joining(&self, i: usize, j: usize) -> f64 {
        let pb = self.pb;
        let k = i * pb.m + j;
        match pb.objective {
            ObjectiveKind::Saturating => self.surv[j] * pb.we[k],
            ObjectiveKind::Additive => {
                pb.weights[j] * ((self.acc[j] + pb.e[k]).min(1.0) - self.surv[j])
            }
        }
    }

    /// Value goal `j` gains if robot `k` (on it) leaves and robot `i` (not on it) joins.
    #[inline]
    pub(crate) fn gain_after_leaving(&self, k: usize, j: usize, i: usize) -> f64 {
        let pb = self.pb;
        let (kk, ki) = (k * pb.m + j, i * pb.m + j);
        match pb.objective {
            ObjectiveKind::Saturating => {
                let mut kills = self.kills[j] as i64;
                let mut acc = self.acc[j];
                if pb.e[kk] >= 1.0 {
                    kills -= 1;
                } else {
                    acc -= pb.log_q[kk];
                }
                if kills > 0 {
                    return 0.0;
                }
                acc.exp() * pb.we[ki]
            }
            ObjectiveKind::Additive => {
                let without = (self.acc[j] - pb.e[kk]).clamp(0.0, 1.0);
                pb.weights[j] * ((without + pb.e[ki]).min(1.0) - without)
            }
        }
    }

    /// Change of `W` if robot `i` moves to `to` (`None` = idle). Feasibility is not checked.
    #[inline]
    pub fn delta_move(&self, i: usize, to: Option<usize>) -> f64 {
        let from = self.goal_of(i);
        if from == to {
            return 0.0;
        }
        let loss = from.map_or(0.0, |a| self.loss_of_leaving(i, a));
        let gain = to.map_or(0.0, |b| self.gain_of_joining(i, b));
        gain - loss
    }

    /// Cost change if robot `i` moves to `to`.
    #[inline]
    pub fn cost_delta_move(&self, i: usize, to: Option<usize>) -> f64 {
        let m = self.pb.m;
        let from = self.goal_of(i).map_or(0.0, |a| self.pb.cost[i * m + a]);
        let to = to.map_or(0.0, |b| self.pb.cost[i * m + b]);
        to - from
    }

    /// Whether moving robot `i` to `to` keeps eligibility, capacity and budget.
    #[inline]
    pub fn move_feasible(&self, i: usize, to: Option<usize>) -> bool {
        if let Some(b) = to {
            if Some(b) == self.goal_of(i) {
                return true;
            }
            if !self.pb.eligible(i, b) || self.count[b] >= self.pb.capacity[b] {
                return false;
            }
        }
        self.budget_allows(self.cost_delta_move(i, to))
    }

    fn remove(&mut self, i: usize) {
        let a = self.assign[i];
        if a == IDLE {
            return;
        }
        let pb = self.pb;
        let j = a as usize;
        let k = i * pb.m + j;
        let before = self.goal_value(j, self.surv[j]);
        match pb.objective {
            ObjectiveKind::Saturating => {
                if pb.e[k] >= 1.0 {
                    self.kills[j] -= 1;
                } else {
                    self.acc[j] -= pb.log_q[k];
                }
            }
            ObjectiveKind::Additive => self.acc[j] -= pb.e[k],
        }
        self.count[j] -= 1;
        if self.count[j] == 0 {
            // An empty goal is exactly zero; this keeps drift from accumulating.
            self.acc[j] = 0.0;
        }
        self.cost -= pb.cost[k];
        self.surv[j] = self.goal_state(j);
        self.value += self.goal_value(j, self.surv[j]) - before;
        self.assign[i] = IDLE;
    }

    fn insert(&mut self, i: usize, j: usize) {
        let pb = self.pb;
        let k = i * pb.m + j;
        let before = self.goal_value(j, self.surv[j]);
        match pb.objective {
            ObjectiveKind::Saturating => {
                if pb.e[k] >= 1.0 {
                    self.kills[j] += 1;
                } else {
                    self.acc[j] += pb.log_q[k];
                }
            }
            ObjectiveKind::Additive => self.acc[j] += pb.e[k],
        }
        self.count[j] += 1;
        self.cost += pb.cost[k];
        self.surv[j] = self.goal_state(j);
        self.value += self.goal_value(j, self.surv[j]) - before;
        self.assign[i] = j as u32;
    }

    /// Moves robot `i` to `to` (`None` = idle). The caller keeps feasibility.
    pub fn apply_move(&mut self, i: usize, to: Option<usize>) {
        if self.goal_of(i) == to {
            return;
        }
        self.remove(i);
        if let Some(b) = to {
            self.insert(i, b);
        }
    }

    /// Change of `W` if robots `i` and `k` exchange their goals (either may be idle).
    #[inline]
    pub fn delta_swap(&self, i: usize, k: usize) -> f64 {
        let a = self.assign[i];
        let b = self.assign[k];
        if a == b {
            return 0.0;
        }
        let pb = self.pb;
        let m = pb.m;
        let mut delta = 0.0;
        // Goal a loses i and gains k; goal b loses k and gains i.
        for (g, out, inn) in [(a, i, k), (b, k, i)] {
            if g == IDLE {
                continue;
            }
            let j = g as usize;
            let ko = out * m + j;
            let ki = inn * m + j;
            match pb.objective {
                ObjectiveKind::Saturating => {
                    let mut kills = self.kills[j] as i64;
                    let mut acc = self.acc[j];
                    if pb.e[ko] >= 1.0 {
                        kills -= 1;
                    } else {
                        acc -= pb.log_q[ko];
                    }
                    if pb.e[ki] >= 1.0 {
                        kills += 1;
                    } else {
                        acc += pb.log_q[ki];
                    }
                    let s = if kills > 0 { 0.0 } else { acc.exp() };
                    delta += pb.weights[j] * (self.surv[j] - s);
                }
                ObjectiveKind::Additive => {
                    let s = (self.acc[j] - pb.e[ko] + pb.e[ki]).clamp(0.0, 1.0);
                    delta += pb.weights[j] * (s - self.surv[j]);
                }
            }
        }
        delta
    }

    /// Cost change of swapping robots `i` and `k`.
    #[inline]
    pub fn cost_delta_swap(&self, i: usize, k: usize) -> f64 {
        let m = self.pb.m;
        let c = |r: usize, g: u32| {
            if g == IDLE {
                0.0
            } else {
                self.pb.cost[r * m + g as usize]
            }
        };
        let a = self.assign[i];
        let b = self.assign[k];
        c(i, b) + c(k, a) - c(i, a) - c(k, b)
    }

    /// Whether swapping `i` and `k` keeps eligibility and budget (capacities are unchanged).
    #[inline]
    pub fn swap_feasible(&self, i: usize, k: usize) -> bool {
        let a = self.assign[i];
        let b = self.assign[k];
        (b == IDLE || self.pb.cost[i * self.pb.m + b as usize].is_finite())
            && (a == IDLE || self.pb.cost[k * self.pb.m + a as usize].is_finite())
            && self.budget_allows(self.cost_delta_swap(i, k))
    }

    /// Swaps the goals of robots `i` and `k`.
    pub fn apply_swap(&mut self, i: usize, k: usize) {
        let a = self.goal_of(i);
        let b = self.goal_of(k);
        if a == b {
            return;
        }
        self.remove(i);
        self.remove(k);
        if let Some(b) = b {
            self.insert(i, b);
        }
        if let Some(a) = a {
            self.insert(k, a);
        }
    }

    /// Replaces the whole assignment (compact form) and recomputes.
    pub(crate) fn set_raw(&mut self, assign: &[u32]) {
        self.assign.copy_from_slice(assign);
        self.recompute();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A small problem from raw proptest data; some probabilities are exactly 0 or 1.
    fn problem_from(
        n: usize,
        m: usize,
        raw: &[f64],
        objective: ObjectiveKind,
        budget: Option<f64>,
    ) -> Problem {
        let p = (0..n)
            .map(|i| {
                (0..m)
                    .map(|j| {
                        let v = raw[(i * m + j) % raw.len()];
                        if v < 0.1 {
                            0.0
                        } else if v > 0.9 {
                            1.0
                        } else {
                            v
                        }
                    })
                    .collect()
            })
            .collect();
        let cost = (0..n)
            .map(|i| {
                (0..m)
                    .map(|j| {
                        let v = raw[(i * m + j + 7) % raw.len()];
                        (v > 0.15).then_some(v)
                    })
                    .collect()
            })
            .collect();
        Problem::new(ProblemSpec {
            objective,
            weights: (0..m).map(|j| 0.5 + raw[j % raw.len()]).collect(),
            p,
            cost: Some(cost),
            budget,
            capacity: Some((0..m).map(|j| Some(1 + (j as u32 % 3))).collect()),
            robot_ids: None,
            goal_ids: None,
        })
        .unwrap()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 200,
            rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// Incremental evaluation agrees with the naive formula after every move and swap, and
        /// predicted deltas equal the realised change.
        #[test]
        fn incremental_matches_naive(
            n in 1usize..7,
            m in 1usize..5,
            raw in proptest::collection::vec(0.0f64..1.0, 40),
            additive in any::<bool>(),
            ops in proptest::collection::vec((0usize..7, 0usize..6, any::<bool>(), 0usize..7), 1..40),
        ) {
            let objective = if additive { ObjectiveKind::Additive } else { ObjectiveKind::Saturating };
            let pb = problem_from(n, m, &raw, objective, None);
            let mut ev = Evaluator::new(&pb);
            for (i, j, swap, k) in ops {
                let i = i % n;
                if swap {
                    let k = k % n;
                    let predicted = ev.delta_swap(i, k);
                    let predicted_cost = ev.cost_delta_swap(i, k);
                    if !ev.swap_feasible(i, k) { continue; }
                    let (before, cost_before) = (ev.value(), ev.cost());
                    ev.apply_swap(i, k);
                    prop_assert!(close(ev.value() - before, predicted), "swap delta");
                    prop_assert!(close(ev.cost() - cost_before, predicted_cost));
                } else {
                    let to = (j < m && pb.cost(i, j).is_finite()).then_some(j);
                    let predicted = ev.delta_move(i, to);
                    let before = ev.value();
                    ev.apply_move(i, to);
                    prop_assert!(close(ev.value() - before, predicted), "move delta");
                }
                let a = ev.assignment();
                prop_assert!(close(ev.value(), pb.objective(&a)), "{} vs {}", ev.value(), pb.objective(&a));
                prop_assert!(close(ev.cost(), pb.assignment_cost(&a)));
                let mut fresh = ev.clone();
                fresh.recompute();
                prop_assert!(close(fresh.value(), ev.value()));
            }
        }

        /// The naive formula itself: W_sat <= W_add, both within [0, Σw].
        #[test]
        fn saturating_below_additive(
            n in 1usize..7,
            m in 1usize..5,
            raw in proptest::collection::vec(0.0f64..1.0, 40),
            picks in proptest::collection::vec(0usize..6, 7),
        ) {
            let sat = problem_from(n, m, &raw, ObjectiveKind::Saturating, None);
            let add = problem_from(n, m, &raw, ObjectiveKind::Additive, None);
            let a: Vec<Option<usize>> = (0..n).map(|i| (picks[i] < m).then_some(picks[i])).collect();
            let (ws, wa) = (sat.objective(&a), add.objective(&a));
            prop_assert!(ws <= wa + 1e-12);
            prop_assert!(ws >= 0.0 && wa <= sat.total_weight() + 1e-12);
        }
    }

    #[test]
    fn validation_names_the_field() {
        let base = ProblemSpec {
            weights: vec![1.0, 2.0],
            p: vec![vec![0.5, 0.5], vec![0.2, 0.3]],
            ..ProblemSpec::default()
        };
        let mut s = base.clone();
        s.p[1] = vec![0.1];
        let e = Problem::new(s).unwrap_err().to_string();
        assert!(e.contains("p[1]") && e.contains("expected 2"), "{e}");
        let mut s = base.clone();
        s.p[1][0] = 1.5;
        assert!(
            Problem::new(s)
                .unwrap_err()
                .to_string()
                .starts_with("p[1][0]:")
        );
        let mut s = base.clone();
        s.p[0][1] = f64::NAN;
        assert!(
            Problem::new(s)
                .unwrap_err()
                .to_string()
                .starts_with("p[0][1]:")
        );
        let mut s = base.clone();
        s.weights[1] = -1.0;
        assert!(
            Problem::new(s)
                .unwrap_err()
                .to_string()
                .starts_with("weights[1]:")
        );
        let mut s = base.clone();
        s.cost = Some(vec![vec![Some(1.0), None], vec![Some(-0.5), Some(1.0)]]);
        assert!(
            Problem::new(s)
                .unwrap_err()
                .to_string()
                .starts_with("cost[1][0]:")
        );
        let mut s = base.clone();
        s.budget = Some(f64::INFINITY);
        assert!(
            Problem::new(s)
                .unwrap_err()
                .to_string()
                .starts_with("budget:")
        );
        let mut s = base;
        s.robot_ids = Some(vec![4, 4]);
        assert!(
            Problem::new(s)
                .unwrap_err()
                .to_string()
                .starts_with("robot_ids[1]:")
        );
    }

    #[test]
    fn certain_removal_is_handled() {
        // e = 1 has log(0) = -inf; the kill count keeps the evaluator exact.
        let pb = Problem::new(ProblemSpec {
            weights: vec![2.0],
            p: vec![vec![1.0], vec![0.5], vec![1.0]],
            ..ProblemSpec::default()
        })
        .unwrap();
        let mut ev = Evaluator::new(&pb);
        ev.apply_move(0, Some(0));
        ev.apply_move(1, Some(0));
        ev.apply_move(2, Some(0));
        assert_eq!(ev.value(), 2.0);
        ev.apply_move(0, None);
        assert_eq!(ev.value(), 2.0);
        ev.apply_move(2, None);
        assert!((ev.value() - 1.0).abs() < 1e-15);
    }
}

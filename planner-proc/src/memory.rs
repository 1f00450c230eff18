//! The paper's "memorize best solution" as Q-learning across planning epochs.
//!
//! - **State** `s`: the set of goal ids of the epoch's problem. A problem whose goal set has a
//!   Jaccard similarity of at least [`MemoryConfig::similarity`] with a stored state reuses it
//!   (threats persist while robots and single goals come and go); otherwise a new state is made
//!   (least recently used states are evicted beyond [`MemoryConfig::max_states`]).
//! - **Action**: factored per robot, `a = (robot id, goal id)`.
//! - **Update** (`docs/MODEL.md`): `Q(s,a) <- (1-α) Q(s,a) + α (r + γ max_a' Q(s',a'))`, where
//!   `r` is the robot's share of the prevented damage reported by [`Memory::reward`] (a goal's
//!   reward split among its robots in proportion to `-ln(1-e_ij)`, their share of the
//!   log-survival), and `max_a'` runs over the same robot's actions in the next epoch's state
//!   `s'`. The update is applied once both the reward and the next state are known.
//! - **Use**: the state's most recent solutions, mapped onto the new problem by robot and goal
//!   ids (never by row index), are injected as particles; the other particles' initial keys mix
//!   the random keys with the robot's normalised Q-values ([`MemoryConfig::bias_weight`]).
//!
//! The whole memory is a serde value ([`MemorySnapshot`]) so a restarted planner resumes.

use crate::model::{ObjectiveKind, Problem};
use crate::solver::{self, Solution, SolveError, SolveOptions, WarmStart};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};

/// Tuning of the memory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MemoryConfig {
    /// Learning rate α in (0, 1].
    pub alpha: f64,
    /// Discount γ in [0, 1).
    pub gamma: f64,
    /// States kept (least recently used evicted).
    pub max_states: usize,
    /// Jaccard similarity of goal-id sets from which a stored state is reused, in (0, 1].
    pub similarity: f64,
    /// Weight of the Q-values in the initial keys of the non-recalled particles, in [0, 1].
    pub bias_weight: f64,
    /// Recent solutions recalled per state.
    pub recall: usize,
}

impl Default for MemoryConfig {
    fn default() -> Self {
        Self {
            alpha: 0.3,
            gamma: 0.5,
            max_states: 64,
            similarity: 0.5,
            bias_weight: 0.3,
            recall: 3,
        }
    }
}

/// Which epoch a solve belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EpochContext {
    /// Planning epoch, increasing.
    pub epoch: u64,
}

/// Observed prevented damage of one goal in an epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoalReward {
    /// Stable goal id.
    pub goal_id: u32,
    /// Damage prevented on that goal.
    pub prevented_damage: f64,
}

/// What happened after an epoch's assignment was executed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochOutcome {
    /// The epoch whose assignment this rewards.
    pub epoch: u64,
    /// Total prevented damage (used for goals missing from `per_goal`).
    pub prevented_damage: f64,
    /// Per-goal prevented damage, when the analyzer can attribute it.
    pub per_goal: Vec<GoalReward>,
}

/// Errors of the memory.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MemoryError {
    /// A reward for an epoch the memory did not plan (or has already forgotten).
    #[error("reward for epoch {0}, which has no pending assignment")]
    UnknownEpoch(u64),
    /// A reward value is not finite.
    #[error("{field}: reward {value} is not a finite number")]
    InvalidReward {
        /// Field path, e.g. `per_goal[2].prevented_damage`.
        field: String,
        /// The value.
        value: f64,
    },
    /// A snapshot or configuration is invalid.
    #[error("invalid memory snapshot: {0}")]
    Invalid(String),
    /// Solving failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Recalled {
    epoch: u64,
    objective: f64,
    /// (robot id, goal id) of every assigned robot.
    pairs: Vec<(u32, u32)>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct StateMemory {
    id: u64,
    /// Sorted goal ids of the latest problem seen in this state.
    goal_ids: Vec<u32>,
    last_epoch: u64,
    visits: u64,
    recalled: Vec<Recalled>,
    /// Q-values: robot id -> goal id -> Q.
    q: BTreeMap<u32, BTreeMap<u32, f64>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct PendingPair {
    robot: u32,
    goal: u32,
    /// Share of the goal's reward.
    share: f64,
    /// Predicted prevented damage attributed to this robot (for total-only rewards).
    predicted: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Pending {
    epoch: u64,
    state: u64,
    pairs: Vec<PendingPair>,
    rewards: Option<Vec<f64>>,
    next_state: Option<u64>,
}

/// Serialisable form of a [`Memory`] (serde; e.g. `serde_json` or `postcard`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MemorySnapshot {
    /// Format version.
    pub version: u32,
    /// Configuration.
    pub config: MemoryConfig,
    states: Vec<StateMemory>,
    pending: Vec<Pending>,
    next_id: u64,
}

/// Counters for logs and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MemoryStats {
    /// States stored.
    pub states: usize,
    /// Q entries over all states.
    pub q_entries: usize,
    /// Transitions waiting for their reward or next state.
    pub pending: usize,
    /// Q updates applied so far.
    pub updates: u64,
}

/// Q-learning memory across planning epochs. See the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct Memory {
    config: MemoryConfig,
    states: Vec<StateMemory>,
    pending: Vec<Pending>,
    next_id: u64,
    updates: u64,
    /// Solves whose problem matched a stored state (a memory hit).
    hits: u64,
}

const SNAPSHOT_VERSION: u32 = 1;
/// Transitions kept waiting for a reward.
const MAX_PENDING: usize = 32;

fn check_config(c: &MemoryConfig) -> Result<(), MemoryError> {
    let ok = c.alpha > 0.0
        && c.alpha <= 1.0
        && (0.0..1.0).contains(&c.gamma)
        && c.max_states >= 1
        && c.similarity > 0.0
        && c.similarity <= 1.0
        && (0.0..=1.0).contains(&c.bias_weight);
    if ok {
        Ok(())
    } else {
        Err(MemoryError::Invalid(format!(
            "config out of range (alpha in (0,1], gamma in [0,1), max_states >= 1, similarity in (0,1], bias_weight in [0,1]): {c:?}"
        )))
    }
}

fn jaccard(a: &[u32], b: &[u32]) -> f64 {
    // Both sorted.
    let (mut x, mut y, mut common) = (0, 0, 0usize);
    while x < a.len() && y < b.len() {
        match a[x].cmp(&b[y]) {
            std::cmp::Ordering::Less => x += 1,
            std::cmp::Ordering::Greater => y += 1,
            std::cmp::Ordering::Equal => {
                common += 1;
                x += 1;
                y += 1;
            }
        }
    }
    let union = a.len() + b.len() - common;
    if union == 0 {
        1.0
    } else {
        common as f64 / union as f64
    }
}

impl Memory {
    /// An empty memory.
    pub fn new(config: MemoryConfig) -> Result<Self, MemoryError> {
        check_config(&config)?;
        Ok(Self {
            config,
            states: Vec::new(),
            pending: Vec::new(),
            next_id: 0,
            updates: 0,
            hits: 0,
        })
    }

    /// Solves so far whose problem matched a state the memory already held (a memory hit:
    /// its recalled solutions and Q-values steered the swarm).
    pub fn hits(&self) -> u64 {
        self.hits
    }

    /// Configuration in use.
    pub fn config(&self) -> &MemoryConfig {
        &self.config
    }

    /// Counters.
    pub fn stats(&self) -> MemoryStats {
        MemoryStats {
            states: self.states.len(),
            q_entries: self
                .states
                .iter()
                .map(|s| s.q.values().map(BTreeMap::len).sum::<usize>())
                .sum(),
            pending: self.pending.len(),
            updates: self.updates,
        }
    }

    /// Finds or creates the state for `goal_ids` (sorted) and returns its index.
    fn state_for(&mut self, goal_ids: &[u32], epoch: u64) -> usize {
        let best = self
            .states
            .iter()
            .enumerate()
            .map(|(k, s)| (k, jaccard(&s.goal_ids, goal_ids)))
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)));
        let k = match best {
            Some((k, sim)) if sim >= self.config.similarity => {
                self.hits += 1;
                k
            }
            _ => {
                if self.states.len() >= self.config.max_states
                    && let Some((old, _)) = self
                        .states
                        .iter()
                        .enumerate()
                        .min_by_key(|(_, s)| s.last_epoch)
                {
                    self.states.swap_remove(old);
                }
                self.states.push(StateMemory {
                    id: self.next_id,
                    goal_ids: Vec::new(),
                    last_epoch: epoch,
                    visits: 0,
                    recalled: Vec::new(),
                    q: BTreeMap::new(),
                });
                self.next_id += 1;
                self.states.len() - 1
            }
        };
        let s = &mut self.states[k];
        s.goal_ids = goal_ids.to_vec();
        s.last_epoch = epoch;
        s.visits += 1;
        k
    }

    fn apply_ready(&mut self) {
        let mut k = 0;
        while k < self.pending.len() {
            let ready = self.pending[k].rewards.is_some() && self.pending[k].next_state.is_some();
            if !ready {
                k += 1;
                continue;
            }
            let p = self.pending.remove(k);
            let (Some(rewards), Some(next)) = (p.rewards, p.next_state) else {
                continue;
            };
            let next_max: HashMap<u32, f64> = self
                .states
                .iter()
                .find(|s| s.id == next)
                .map(|s| {
                    p.pairs
                        .iter()
                        .filter_map(|pp| {
                            s.q.get(&pp.robot).map(|row| {
                                (
                                    pp.robot,
                                    row.values().copied().fold(f64::NEG_INFINITY, f64::max),
                                )
                            })
                        })
                        .collect()
                })
                .unwrap_or_default();
            let (alpha, gamma) = (self.config.alpha, self.config.gamma);
            if let Some(s) = self.states.iter_mut().find(|s| s.id == p.state) {
                for (pp, r) in p.pairs.iter().zip(rewards) {
                    let future = next_max.get(&pp.robot).copied().filter(|v| v.is_finite());
                    let q =
                        s.q.entry(pp.robot)
                            .or_default()
                            .entry(pp.goal)
                            .or_insert(0.0);
                    *q = (1.0 - alpha) * *q + alpha * (r + gamma * future.unwrap_or(0.0));
                    self.updates += 1;
                }
            }
        }
    }

    /// Solves one epoch's problem, warm-started and steered by what the memory holds for the
    /// problem's state, and records the answer (for recall and for the next [`Memory::reward`]).
    /// Only FIPS uses the warm start; other algorithms are run as given and still recorded.
    pub fn solve(
        &mut self,
        problem: &Problem,
        opts: &SolveOptions,
        ctx: &EpochContext,
    ) -> Result<Solution, MemoryError> {
        let mut goal_ids = problem.goal_ids().to_vec();
        goal_ids.sort_unstable();
        let k = self.state_for(&goal_ids, ctx.epoch);
        let state_id = self.states[k].id;
        for p in &mut self.pending {
            if p.next_state.is_none() && p.epoch < ctx.epoch {
                p.next_state = Some(state_id);
            }
        }
        self.apply_ready();
        let k = self
            .states
            .iter()
            .position(|s| s.id == state_id)
            .unwrap_or(0);
        let warm = self.warm_start(k, problem);
        let solution = solver::solve_warm(problem, opts, &warm)?;
        self.record(k, problem, &solution, ctx.epoch);
        Ok(solution)
    }

    fn warm_start(&self, k: usize, problem: &Problem) -> WarmStart {
        let Some(state) = self.states.get(k) else {
            return WarmStart::default();
        };
        let robot_index: HashMap<u32, usize> = problem
            .robot_ids()
            .iter()
            .enumerate()
            .map(|(i, &id)| (id, i))
            .collect();
        let goal_index: HashMap<u32, usize> = problem
            .goal_ids()
            .iter()
            .enumerate()
            .map(|(j, &id)| (id, j))
            .collect();
        let assignments = state
            .recalled
            .iter()
            .map(|r| {
                let mut a = vec![None; problem.robots()];
                for (robot, goal) in &r.pairs {
                    if let (Some(&i), Some(&j)) = (robot_index.get(robot), goal_index.get(goal))
                        && problem.eligible(i, j)
                    {
                        a[i] = Some(j);
                    }
                }
                a
            })
            .collect();
        let key_bias = (!state.q.is_empty()).then(|| {
            problem
                .robot_ids()
                .iter()
                .map(|rid| {
                    let row = state.q.get(rid);
                    let vals: Vec<Option<f64>> = problem
                        .goal_ids()
                        .iter()
                        .map(|gid| row.and_then(|r| r.get(gid)).copied())
                        .collect();
                    let lo = vals.iter().flatten().copied().fold(f64::INFINITY, f64::min);
                    let hi = vals
                        .iter()
                        .flatten()
                        .copied()
                        .fold(f64::NEG_INFINITY, f64::max);
                    vals.iter()
                        .map(|v| match v {
                            Some(v) if hi > lo => (v - lo) / (hi - lo),
                            _ => 0.5,
                        })
                        .collect()
                })
                .collect()
        });
        WarmStart {
            assignments,
            key_bias,
            bias_weight: self.config.bias_weight,
        }
    }

    fn record(&mut self, k: usize, problem: &Problem, solution: &Solution, epoch: u64) {
        let rid = problem.robot_ids();
        let gid = problem.goal_ids();
        let pairs: Vec<(u32, u32)> = solution
            .assignment
            .iter()
            .enumerate()
            .filter_map(|(i, a)| a.map(|j| (rid[i], gid[j])))
            .collect();
        let recall = self.config.recall;
        if let Some(state) = self.states.get_mut(k) {
            state.recalled.retain(|r| r.pairs != pairs);
            state.recalled.insert(
                0,
                Recalled {
                    epoch,
                    objective: solution.objective,
                    pairs,
                },
            );
            state.recalled.truncate(recall);
        }
        // Each robot's share of its goal: its part of the log-survival (saturating) or of the
        // probability sum (additive).
        let m = problem.goals();
        let mut weight_sum = vec![0.0; m];
        let strength = |i: usize, j: usize| match problem.objective_kind() {
            ObjectiveKind::Saturating => -(1.0 - problem.e(i, j).min(1.0 - 1e-12)).ln(),
            ObjectiveKind::Additive => problem.e(i, j),
        };
        for (i, a) in solution.assignment.iter().enumerate() {
            if let Some(j) = *a {
                weight_sum[j] += strength(i, j);
            }
        }
        let mut members = vec![Vec::new(); m];
        for (i, a) in solution.assignment.iter().enumerate() {
            if let Some(j) = *a {
                members[j].push(i);
            }
        }
        let mut pairs = Vec::new();
        for (j, robots) in members.iter().enumerate() {
            let solo: Vec<Option<usize>> = {
                let mut a = vec![None; problem.robots()];
                for &i in robots {
                    a[i] = Some(j);
                }
                a
            };
            let goal_value = problem.objective(&solo);
            for &i in robots {
                let share = if weight_sum[j] > 0.0 {
                    strength(i, j) / weight_sum[j]
                } else {
                    1.0 / robots.len() as f64
                };
                pairs.push(PendingPair {
                    robot: rid[i],
                    goal: gid[j],
                    share,
                    predicted: share * goal_value,
                });
            }
        }
        let state = self.states.get(k).map_or(0, |s| s.id);
        self.pending.retain(|p| p.epoch != epoch);
        self.pending.push(Pending {
            epoch,
            state,
            pairs,
            rewards: None,
            next_state: None,
        });
        if self.pending.len() > MAX_PENDING {
            self.pending.remove(0);
        }
    }

    /// Feeds back what an epoch's assignment achieved. Per-goal rewards are split among the
    /// goal's robots; goals without one share the total in proportion to their predicted
    /// damage prevention.
    pub fn reward(&mut self, outcome: &EpochOutcome) -> Result<(), MemoryError> {
        if !outcome.prevented_damage.is_finite() {
            return Err(MemoryError::InvalidReward {
                field: "prevented_damage".into(),
                value: outcome.prevented_damage,
            });
        }
        let mut per_goal = HashMap::new();
        for (k, g) in outcome.per_goal.iter().enumerate() {
            if !g.prevented_damage.is_finite() {
                return Err(MemoryError::InvalidReward {
                    field: format!("per_goal[{k}].prevented_damage"),
                    value: g.prevented_damage,
                });
            }
            *per_goal.entry(g.goal_id).or_insert(0.0) += g.prevented_damage;
        }
        let p = self
            .pending
            .iter_mut()
            .find(|p| p.epoch == outcome.epoch)
            .ok_or(MemoryError::UnknownEpoch(outcome.epoch))?;
        let attributed: f64 = per_goal.values().sum();
        let rest_predicted: f64 = p
            .pairs
            .iter()
            .filter(|pp| !per_goal.contains_key(&pp.goal))
            .map(|pp| pp.predicted)
            .sum();
        let rest = (outcome.prevented_damage - attributed).max(0.0);
        let rewards = p
            .pairs
            .iter()
            .map(|pp| match per_goal.get(&pp.goal) {
                Some(r) => r * pp.share,
                None if rest_predicted > 0.0 => rest * pp.predicted / rest_predicted,
                None => 0.0,
            })
            .collect();
        p.rewards = Some(rewards);
        self.apply_ready();
        Ok(())
    }

    /// The memory as a serialisable value.
    pub fn snapshot(&self) -> MemorySnapshot {
        MemorySnapshot {
            version: SNAPSHOT_VERSION,
            config: self.config.clone(),
            states: self.states.clone(),
            pending: self.pending.clone(),
            next_id: self.next_id,
        }
    }

    /// Rebuilds a memory from a snapshot, checking it.
    pub fn restore(snapshot: MemorySnapshot) -> Result<Self, MemoryError> {
        if snapshot.version != SNAPSHOT_VERSION {
            return Err(MemoryError::Invalid(format!(
                "version {} (expected {SNAPSHOT_VERSION})",
                snapshot.version
            )));
        }
        check_config(&snapshot.config)?;
        for (k, s) in snapshot.states.iter().enumerate() {
            if s.id >= snapshot.next_id {
                return Err(MemoryError::Invalid(format!(
                    "states[{k}].id {} >= next_id",
                    s.id
                )));
            }
            for (r, row) in &s.q {
                for (g, v) in row {
                    if !v.is_finite() {
                        return Err(MemoryError::Invalid(format!(
                            "states[{k}].q[{r}][{g}] = {v}"
                        )));
                    }
                }
            }
        }
        Ok(Self {
            config: snapshot.config,
            states: snapshot.states,
            pending: snapshot.pending,
            next_id: snapshot.next_id,
            updates: 0,
            hits: 0,
        })
    }

    /// Snapshot as JSON text.
    pub fn to_json(&self) -> Result<String, MemoryError> {
        serde_json::to_string(&self.snapshot()).map_err(|e| MemoryError::Invalid(e.to_string()))
    }

    /// Restores from JSON text written by [`Memory::to_json`].
    pub fn from_json(text: &str) -> Result<Self, MemoryError> {
        let snapshot: MemorySnapshot =
            serde_json::from_str(text).map_err(|e| MemoryError::Invalid(e.to_string()))?;
        Self::restore(snapshot)
    }

    /// Q-value of (robot id, goal id) in the state that holds `goal_ids` exactly, if any.
    pub fn q_value(&self, goal_ids: &[u32], robot: u32, goal: u32) -> Option<f64> {
        let mut ids = goal_ids.to_vec();
        ids.sort_unstable();
        self.states
            .iter()
            .find(|s| s.goal_ids == ids)
            .and_then(|s| s.q.get(&robot))
            .and_then(|row| row.get(&goal))
            .copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ProblemSpec;
    use crate::solver::Algorithm;

    fn problem(robot_ids: Vec<u32>, goal_ids: Vec<u32>, p: Vec<Vec<f64>>) -> Problem {
        let m = goal_ids.len();
        Problem::new(ProblemSpec {
            weights: vec![1.0; m],
            p,
            robot_ids: Some(robot_ids),
            goal_ids: Some(goal_ids),
            ..ProblemSpec::default()
        })
        .unwrap()
    }

    fn opts() -> SolveOptions {
        SolveOptions {
            time_limit: None,
            max_iterations: 5,
            bound_iterations: 5,
            ..SolveOptions::default()
        }
    }

    #[test]
    fn recalled_solution_is_mapped_by_ids_not_rows() {
        let mut mem = Memory::new(MemoryConfig::default()).unwrap();
        // Robot 10 is good at goal 100, robot 20 at goal 200.
        let first = problem(
            vec![10, 20],
            vec![100, 200],
            vec![vec![0.9, 0.1], vec![0.1, 0.9]],
        );
        let s = mem
            .solve(&first, &opts(), &EpochContext { epoch: 0 })
            .unwrap();
        assert_eq!(s.assignment, vec![Some(0), Some(1)]);
        // Same robots and goals in other rows and columns, plus a newcomer.
        let second = problem(
            vec![20, 30, 10],
            vec![200, 100],
            vec![vec![0.9, 0.1], vec![0.5, 0.5], vec![0.1, 0.9]],
        );
        let warm = mem.warm_start(0, &second);
        assert_eq!(warm.assignments[0], vec![Some(0), None, Some(1)]);
    }

    #[test]
    fn q_update_follows_the_rule() {
        let cfg = MemoryConfig {
            alpha: 0.5,
            gamma: 0.5,
            ..MemoryConfig::default()
        };
        let mut mem = Memory::new(cfg).unwrap();
        let pb = problem(vec![1], vec![7], vec![vec![0.8]]);
        let greedy = SolveOptions {
            algorithm: Algorithm::Greedy,
            ..opts()
        };
        mem.solve(&pb, &greedy, &EpochContext { epoch: 0 }).unwrap();
        mem.reward(&EpochOutcome {
            epoch: 0,
            prevented_damage: 1.0,
            per_goal: vec![GoalReward {
                goal_id: 7,
                prevented_damage: 1.0,
            }],
        })
        .unwrap();
        // Not applied yet: the next state is unknown until the next epoch's problem arrives.
        assert_eq!(mem.q_value(&[7], 1, 7), None);
        mem.solve(&pb, &greedy, &EpochContext { epoch: 1 }).unwrap();
        // Q = 0.5 * 0 + 0.5 * (1 + 0.5 * max Q(s', .)) with Q(s', .) not yet known (0).
        assert_eq!(mem.q_value(&[7], 1, 7), Some(0.5));
        mem.reward(&EpochOutcome {
            epoch: 1,
            prevented_damage: 0.0,
            per_goal: vec![],
        })
        .unwrap();
        mem.solve(&pb, &greedy, &EpochContext { epoch: 2 }).unwrap();
        // Q = 0.5 * 0.5 + 0.5 * (0 + 0.5 * 0.5).
        assert_eq!(mem.q_value(&[7], 1, 7), Some(0.375));
        assert_eq!(mem.stats().updates, 2);
    }

    #[test]
    fn snapshot_round_trips_and_resumes() {
        let mut mem = Memory::new(MemoryConfig::default()).unwrap();
        let pb = problem(vec![1, 2], vec![5, 6], vec![vec![0.7, 0.2], vec![0.3, 0.6]]);
        for epoch in 0..3 {
            mem.solve(&pb, &opts(), &EpochContext { epoch }).unwrap();
            mem.reward(&EpochOutcome {
                epoch,
                prevented_damage: 1.5,
                per_goal: vec![],
            })
            .unwrap();
        }
        let text = mem.to_json().unwrap();
        let mut restored = Memory::from_json(&text).unwrap();
        assert_eq!(restored.snapshot(), mem.snapshot());
        // Both continue identically.
        let a = mem.solve(&pb, &opts(), &EpochContext { epoch: 3 }).unwrap();
        let b = restored
            .solve(&pb, &opts(), &EpochContext { epoch: 3 })
            .unwrap();
        assert_eq!(a.assignment, b.assignment);
        assert_eq!(restored.snapshot(), mem.snapshot());
        assert!(mem.stats().q_entries > 0);
    }

    #[test]
    fn bad_rewards_and_snapshots_are_rejected() {
        let mut mem = Memory::new(MemoryConfig::default()).unwrap();
        let err = mem
            .reward(&EpochOutcome {
                epoch: 9,
                prevented_damage: 1.0,
                per_goal: vec![],
            })
            .unwrap_err();
        assert_eq!(err, MemoryError::UnknownEpoch(9));
        let pb = problem(vec![1], vec![2], vec![vec![0.5]]);
        mem.solve(&pb, &opts(), &EpochContext { epoch: 0 }).unwrap();
        let err = mem
            .reward(&EpochOutcome {
                epoch: 0,
                prevented_damage: 1.0,
                per_goal: vec![GoalReward {
                    goal_id: 2,
                    prevented_damage: f64::NAN,
                }],
            })
            .unwrap_err();
        assert!(
            err.to_string().contains("per_goal[0].prevented_damage"),
            "{err}"
        );
        assert!(Memory::from_json("{").is_err());
        let mut snap = mem.snapshot();
        snap.version = 99;
        assert!(Memory::restore(snap).is_err());
        assert!(
            Memory::new(MemoryConfig {
                alpha: 0.0,
                ..MemoryConfig::default()
            })
            .is_err()
        );
    }
}

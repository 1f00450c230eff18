//! The consensus table row by row; conflict-free agreement on small fixed instances against
//! brute force; convergence within `N_t · D` rounds on fixed graphs; re-bidding after an
//! agent's death and after a new task.

use std::collections::BTreeSet;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

// ---------------------------------------------------------------------------------------------
// The table, row by row. Receiver i = 0, sender k = 1, others m = 2, n = 3.

const I: AgentId = 0;
const K: AgentId = 1;
const M: AgentId = 2;
const N: AgentId = 3;

fn claim(bid: f32, winner: Option<AgentId>) -> Claim {
    Claim { bid, winner }
}

/// The action for `(theirs, mine)` with the sender's and receiver's timestamps of m and n.
fn act(theirs: Claim, mine: Claim, their_mn: (u64, u64), my_mn: (u64, u64)) -> Action {
    let their = vec![5, 5, their_mn.0, their_mn.1];
    let my = vec![5, 5, my_mn.0, my_mn.1];
    decide(I, K, mine, theirs, &my, &their)
}

const SAME: (u64, u64) = (5, 5);
const NEWER_M: (u64, u64) = (9, 5);
const NEWER_N: (u64, u64) = (5, 9);
const NEWER_BOTH: (u64, u64) = (9, 9);
const OLDER_M: (u64, u64) = (1, 5);
const OLDER_M_NEWER_N: (u64, u64) = (1, 9);

#[test]
fn row_k_k_i_updates_on_a_higher_bid() {
    assert_eq!(
        act(claim(0.6, Some(K)), claim(0.5, Some(I)), SAME, SAME),
        Action::Update
    );
    assert_eq!(
        act(claim(0.4, Some(K)), claim(0.5, Some(I)), SAME, SAME),
        Action::Leave
    );
    // Equal bids: the lower index (i = 0) wins, so i leaves.
    assert_eq!(
        act(claim(0.5, Some(K)), claim(0.5, Some(I)), SAME, SAME),
        Action::Leave
    );
}

#[test]
fn row_k_k_updates() {
    assert_eq!(
        act(claim(0.1, Some(K)), claim(0.9, Some(K)), SAME, SAME),
        Action::Update
    );
}

#[test]
fn row_k_m_updates_on_newer_m_or_higher_bid() {
    let theirs = claim(0.4, Some(K));
    let mine = claim(0.5, Some(M));
    assert_eq!(act(theirs, mine, NEWER_M, SAME), Action::Update);
    assert_eq!(act(theirs, mine, SAME, SAME), Action::Leave);
    assert_eq!(act(claim(0.6, Some(K)), mine, SAME, SAME), Action::Update);
    // Equal bids: k = 1 beats m = 2.
    assert_eq!(act(claim(0.5, Some(K)), mine, SAME, SAME), Action::Update);
}

#[test]
fn row_k_none_updates() {
    assert_eq!(
        act(claim(0.2, Some(K)), Claim::NONE, SAME, SAME),
        Action::Update
    );
}

#[test]
fn row_i_i_leaves() {
    assert_eq!(
        act(claim(0.9, Some(I)), claim(0.5, Some(I)), NEWER_BOTH, SAME),
        Action::Leave
    );
}

#[test]
fn row_i_k_resets() {
    assert_eq!(
        act(claim(0.5, Some(I)), claim(0.5, Some(K)), SAME, SAME),
        Action::Reset
    );
}

#[test]
fn row_i_m_resets_on_newer_m() {
    let theirs = claim(0.5, Some(I));
    let mine = claim(0.7, Some(M));
    assert_eq!(act(theirs, mine, NEWER_M, SAME), Action::Reset);
    assert_eq!(act(theirs, mine, SAME, SAME), Action::Leave);
}

#[test]
fn row_i_none_leaves() {
    assert_eq!(
        act(claim(0.5, Some(I)), Claim::NONE, NEWER_BOTH, SAME),
        Action::Leave
    );
}

#[test]
fn row_m_i_updates_on_newer_m_and_higher_bid() {
    let mine = claim(0.5, Some(I));
    assert_eq!(
        act(claim(0.6, Some(M)), mine, NEWER_M, SAME),
        Action::Update
    );
    assert_eq!(act(claim(0.6, Some(M)), mine, SAME, SAME), Action::Leave);
    assert_eq!(act(claim(0.4, Some(M)), mine, NEWER_M, SAME), Action::Leave);
}

#[test]
fn row_m_k_updates_on_newer_m_else_resets() {
    let theirs = claim(0.5, Some(M));
    let mine = claim(0.5, Some(K));
    assert_eq!(act(theirs, mine, NEWER_M, SAME), Action::Update);
    assert_eq!(act(theirs, mine, SAME, SAME), Action::Reset);
}

#[test]
fn row_m_m_updates_on_newer_m() {
    let theirs = claim(0.3, Some(M));
    let mine = claim(0.5, Some(M));
    assert_eq!(act(theirs, mine, NEWER_M, SAME), Action::Update);
    assert_eq!(act(theirs, mine, SAME, SAME), Action::Leave);
}

#[test]
fn row_m_n_three_rules() {
    let mine = claim(0.5, Some(N));
    // Newer on both m and n: update whatever the bids.
    assert_eq!(
        act(claim(0.1, Some(M)), mine, NEWER_BOTH, SAME),
        Action::Update
    );
    // Newer on m and a higher bid: update.
    assert_eq!(
        act(claim(0.6, Some(M)), mine, NEWER_M, SAME),
        Action::Update
    );
    // Newer on m, lower bid, not newer on n: leave.
    assert_eq!(act(claim(0.4, Some(M)), mine, NEWER_M, SAME), Action::Leave);
    // Newer on n and i's m newer than k's: reset.
    assert_eq!(
        act(claim(0.4, Some(M)), mine, OLDER_M_NEWER_N, SAME),
        Action::Reset
    );
    // Newer on n only, m equal: leave.
    assert_eq!(act(claim(0.4, Some(M)), mine, NEWER_N, SAME), Action::Leave);
    // Nothing newer: leave, even with a higher bid.
    assert_eq!(act(claim(0.9, Some(M)), mine, SAME, SAME), Action::Leave);
    assert_eq!(act(claim(0.9, Some(M)), mine, OLDER_M, SAME), Action::Leave);
}

#[test]
fn row_m_none_updates_on_newer_m() {
    assert_eq!(
        act(claim(0.3, Some(M)), Claim::NONE, NEWER_M, SAME),
        Action::Update
    );
    assert_eq!(
        act(claim(0.3, Some(M)), Claim::NONE, SAME, SAME),
        Action::Leave
    );
}

#[test]
fn row_none_i_leaves() {
    assert_eq!(
        act(Claim::NONE, claim(0.5, Some(I)), NEWER_BOTH, SAME),
        Action::Leave
    );
}

#[test]
fn row_none_k_updates() {
    assert_eq!(
        act(Claim::NONE, claim(0.5, Some(K)), SAME, SAME),
        Action::Update
    );
}

#[test]
fn row_none_m_updates_on_newer_m() {
    assert_eq!(
        act(Claim::NONE, claim(0.5, Some(M)), NEWER_M, SAME),
        Action::Update
    );
    assert_eq!(
        act(Claim::NONE, claim(0.5, Some(M)), SAME, SAME),
        Action::Leave
    );
}

#[test]
fn row_none_none_leaves() {
    assert_eq!(
        act(Claim::NONE, Claim::NONE, NEWER_BOTH, SAME),
        Action::Leave
    );
}

// ---------------------------------------------------------------------------------------------
// Synchronous rounds on fixed graphs.

/// Additive single-task scores: `S_i([j]) = score[i][j]`; longer paths sum (used with L_t = 1).
#[derive(Debug, Clone)]
struct Table {
    score: Vec<Vec<f64>>,
    tasks: Vec<Task>,
}

struct RowScore<'a> {
    table: &'a Table,
    agent: usize,
}

impl PathScore for RowScore<'_> {
    fn score(&self, path: &[Task]) -> Option<f64> {
        path.iter()
            .map(|t| {
                let j = self.table.tasks.iter().position(|x| x == t)?;
                Some(self.table.score[self.agent][j])
            })
            .sum()
    }
}

/// Time-discounted rewards along a path on a line: `Σ_n λ^{τ_n} R_j`, `τ_n` the distance
/// travelled to the `n`-th task. Diminishing marginal gain holds (CBBA's paper, sec. IV).
#[derive(Debug, Clone)]
struct Discounted {
    start: Vec<f64>,
    at: Vec<f64>,
    reward: Vec<Vec<f64>>,
    tasks: Vec<Task>,
}

struct PathOf<'a> {
    d: &'a Discounted,
    agent: usize,
}

impl PathScore for PathOf<'_> {
    fn score(&self, path: &[Task]) -> Option<f64> {
        let mut here = self.d.start[self.agent];
        let mut time = 0.0;
        let mut total = 0.0;
        for t in path {
            let j = self.d.tasks.iter().position(|x| x == t)?;
            time += (self.d.at[j] - here).abs();
            here = self.d.at[j];
            total += 0.9f64.powf(time) * self.d.reward[self.agent][j];
        }
        Some(total)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Graph {
    Complete,
    Line,
    Ring,
    Star,
}

impl Graph {
    fn neighbours(self, i: usize, n: usize) -> Vec<usize> {
        (0..n)
            .filter(|&j| j != i)
            .filter(|&j| match self {
                Graph::Complete => true,
                Graph::Line => i.abs_diff(j) == 1,
                Graph::Ring => i.abs_diff(j) == 1 || i.abs_diff(j) == n - 1,
                Graph::Star => i == 0 || j == 0,
            })
            .collect()
    }

    fn diameter(self, n: usize) -> usize {
        match self {
            Graph::Complete => 1,
            Graph::Line => n - 1,
            Graph::Ring => n / 2,
            Graph::Star => 2.min(n - 1),
        }
    }
}

/// A synchronous network: every round each live agent hears its live neighbours' state of the
/// previous round (in id order), releases, optionally replans, builds, and stamps itself.
struct Net {
    agents: Vec<Agent>,
    alive: Vec<bool>,
    graph: Graph,
    round: u64,
    replan: Option<f64>,
}

impl Net {
    fn new(n: usize, max_bundle: usize, tasks: &[Task], graph: Graph) -> Self {
        let agents = (0..n)
            .map(|i| {
                let mut a = Agent::new(i as AgentId, n, max_bundle);
                for &t in tasks {
                    a.add_task(t);
                }
                a
            })
            .collect();
        Self {
            agents,
            alive: vec![true; n],
            graph,
            round: 0,
            replan: None,
        }
    }

    fn round<'s, S: PathScore + 's>(&mut self, scorer: &impl Fn(usize) -> S) {
        self.round += 1;
        let now = self.round;
        let before = self.agents.clone();
        let n = self.agents.len();
        for i in (0..n).filter(|&i| self.alive[i]) {
            let agent = &mut self.agents[i];
            for k in self.graph.neighbours(i, n) {
                if self.alive[k] {
                    let sender = &before[k];
                    let claims: Vec<(Task, Claim)> =
                        sender.claims().iter().map(|(t, c)| (*t, *c)).collect();
                    agent.receive(k as AgentId, &claims, sender.stamps(), now);
                }
            }
            agent.release_lost();
            let s = scorer(i);
            if let Some(margin) = self.replan {
                // Every goal counts as changed: the tests' changes are deaths and new tasks.
                let all: BTreeSet<u32> = agent.claims().keys().map(|t| t.goal).collect();
                agent.replan(&s, margin, &all);
            }
            agent.build_bundle(&s);
            agent.stamp_self(now);
        }
    }

    /// The audit of the live agents; agreed only if every connected part of them agrees
    /// (parts cut apart by a death cannot hear each other).
    fn audit(&self) -> Audit {
        let all = self.audit_of(&(0..self.agents.len()).collect::<Vec<_>>());
        let parts = self.parts();
        if parts.len() <= 1 {
            return all;
        }
        Audit {
            agreed: parts.iter().all(|p| self.audit_of(p).agreed),
            ..all
        }
    }

    fn audit_of(&self, members: &[usize]) -> Audit {
        audit(
            members
                .iter()
                .filter(|&&i| self.alive[i])
                .map(|&i| &self.agents[i])
                .map(|a| (a.id(), a.claims().iter().map(|(t, c)| (*t, *c)))),
        )
    }

    /// Connected parts of the live agents.
    fn parts(&self) -> Vec<Vec<usize>> {
        let n = self.agents.len();
        let mut part = vec![usize::MAX; n];
        let mut parts = Vec::new();
        for start in (0..n).filter(|&i| self.alive[i]) {
            if part[start] != usize::MAX {
                continue;
            }
            let id = parts.len();
            let mut members = vec![start];
            part[start] = id;
            let mut next = 0;
            while next < members.len() {
                let i = members[next];
                next += 1;
                for k in self.graph.neighbours(i, n) {
                    if self.alive[k] && part[k] == usize::MAX {
                        part[k] = id;
                        members.push(k);
                    }
                }
            }
            parts.push(members);
        }
        parts
    }

    /// Rounds until agreement, at most `limit`.
    fn converge<'s, S: PathScore + 's>(
        &mut self,
        scorer: &impl Fn(usize) -> S,
        limit: usize,
    ) -> Option<usize> {
        for r in 1..=limit {
            self.round(scorer);
            if self.audit().agreed {
                return Some(r);
            }
        }
        None
    }

    /// The neighbours of a dead agent notice it at once; nobody else does.
    fn kill(&mut self, dead: usize) {
        self.alive[dead] = false;
        let now = self.round;
        let n = self.agents.len();
        for k in self.graph.neighbours(dead, n) {
            self.agents[k].forget_agent(dead as AgentId, now + 1);
        }
    }

    fn bundles_fit(&self) -> bool {
        self.agents
            .iter()
            .all(|a| a.bundle().len() <= a.max_bundle())
    }
}

/// Rounds for `iterations` of CBBA's build-and-consensus: a round here is consensus on the
/// previous round's messages, then a build, and the first round has no messages to hear.
fn first_round_plus(iterations: usize) -> usize {
    iterations + 1
}

fn tasks(n: usize) -> Vec<Task> {
    (0..n as u32).map(|g| Task::new(g, 0)).collect()
}

fn random_table(rng: &mut ChaCha8Rng, agents: usize, n_tasks: usize) -> Table {
    Table {
        score: (0..agents)
            .map(|_| (0..n_tasks).map(|_| rng.random_range(0.05..1.0)).collect())
            .collect(),
        tasks: tasks(n_tasks),
    }
}

/// Best total of `Σ_i S_i(p_i)` over every assignment of tasks to agents (each task at most
/// one agent, each agent at most `max_bundle` tasks, each agent's tasks in its best order).
fn brute_force(
    agents: usize,
    tasks: &[Task],
    max_bundle: usize,
    score: &dyn Fn(usize, &[Task]) -> Option<f64>,
) -> f64 {
    let mut best = 0.0f64;
    let mut choice = vec![agents; tasks.len()];
    loop {
        let mut total = 0.0;
        let mut ok = true;
        for a in 0..agents {
            let mine: Vec<Task> = tasks
                .iter()
                .zip(&choice)
                .filter(|(_, c)| **c == a)
                .map(|(t, _)| *t)
                .collect();
            if mine.len() > max_bundle {
                ok = false;
                break;
            }
            let best_order = permutations(&mine)
                .iter()
                .filter_map(|p| score(a, p))
                .fold(f64::NEG_INFINITY, f64::max);
            if mine.is_empty() {
                continue;
            }
            if !best_order.is_finite() {
                ok = false;
                break;
            }
            total += best_order;
        }
        if ok {
            best = best.max(total);
        }
        // Next assignment: count in base agents + 1.
        let mut d = 0;
        loop {
            if d == choice.len() {
                return best;
            }
            choice[d] += 1;
            if choice[d] <= agents {
                break;
            }
            choice[d] = 0;
            d += 1;
        }
    }
}

fn permutations(items: &[Task]) -> Vec<Vec<Task>> {
    if items.len() <= 1 {
        return vec![items.to_vec()];
    }
    let mut out = Vec::new();
    for i in 0..items.len() {
        let mut rest = items.to_vec();
        let first = rest.remove(i);
        for mut p in permutations(&rest) {
            p.insert(0, first);
            out.push(p);
        }
    }
    out
}

/// The assignment's score as the agents see it: `Σ_i S_i(p_i)`.
fn total(net: &Net, score: &dyn Fn(usize, &[Task]) -> Option<f64>) -> f64 {
    net.agents
        .iter()
        .enumerate()
        .filter(|(i, _)| net.alive[*i])
        .map(|(i, a)| score(i, a.path()).unwrap_or(0.0))
        .sum()
}

#[test]
fn single_assignment_agrees_within_nt_d_rounds_and_half_the_optimum() {
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    for graph in [Graph::Complete, Graph::Line, Graph::Ring, Graph::Star] {
        for instance in 0..12 {
            let agents = 3 + instance % 3;
            let n_tasks = 2 + instance % 4;
            let table = random_table(&mut rng, agents, n_tasks);
            let mut net = Net::new(agents, 1, &table.tasks, graph);
            let scorer = |i: usize| RowScore {
                table: &table,
                agent: i,
            };
            let bound = first_round_plus(n_tasks * graph.diameter(agents));
            let rounds = net.converge(&scorer, bound).unwrap_or_else(|| {
                panic!("{graph:?} instance {instance}: no agreement in {bound} rounds")
            });
            assert!(rounds <= bound);
            assert!(net.bundles_fit());
            let audit = net.audit();
            assert_eq!(audit.conflicts, 0);
            let f = |a: usize, p: &[Task]| {
                RowScore {
                    table: &table,
                    agent: a,
                }
                .score(p)
            };
            let optimum = brute_force(agents, &table.tasks, 1, &f);
            let got = total(&net, &f);
            assert!(
                got >= 0.5 * optimum - 1e-6,
                "{graph:?} instance {instance}: {got} < half of {optimum}"
            );
            // Every agent or every task is busy: no profitable pair is left idle.
            let busy = net.agents.iter().filter(|a| !a.bundle().is_empty()).count();
            assert_eq!(busy, agents.min(n_tasks));
        }
    }
}

#[test]
fn bundles_of_two_agree_on_multi_hop_lines_within_the_bound() {
    let mut rng = ChaCha8Rng::seed_from_u64(2009);
    for graph in [Graph::Line, Graph::Complete, Graph::Star] {
        for instance in 0..8 {
            let agents = 3 + instance % 2;
            let n_tasks = 4 + instance % 3;
            let d = Discounted {
                start: (0..agents).map(|_| rng.random_range(0.0..10.0)).collect(),
                at: (0..n_tasks).map(|_| rng.random_range(0.0..10.0)).collect(),
                reward: (0..agents)
                    .map(|_| (0..n_tasks).map(|_| rng.random_range(0.2..1.0)).collect())
                    .collect(),
                tasks: tasks(n_tasks),
            };
            let mut net = Net::new(agents, 2, &d.tasks, graph);
            let scorer = |i: usize| PathOf { d: &d, agent: i };
            let bound = first_round_plus(n_tasks * graph.diameter(agents));
            let rounds = net.converge(&scorer, bound).unwrap_or_else(|| {
                panic!("{graph:?} instance {instance}: no agreement in {bound} rounds")
            });
            assert!(rounds <= bound);
            assert!(net.bundles_fit());
            assert_eq!(net.audit().conflicts, 0);
            let f = |a: usize, p: &[Task]| PathOf { d: &d, agent: a }.score(p);
            let optimum = brute_force(agents, &d.tasks, 2, &f);
            let got = total(&net, &f);
            assert!(
                got >= 0.5 * optimum - 1e-6,
                "{graph:?} instance {instance}: {got} < half of {optimum}"
            );
        }
    }
}

/// Goals with crews as slot tasks: agent i's score for slot q of goal g is
/// `w_g e_ig (1 − e_ig)^q`, its marginal as the (q+1)-th member of a crew like itself.
#[test]
fn crews_as_slot_tasks_stay_within_capacity() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for graph in [Graph::Complete, Graph::Line] {
        for instance in 0..6 {
            let agents = 5;
            let capacity = [2u32, 3, 1];
            let value: Vec<f64> = (0..3).map(|_| rng.random_range(0.5..1.0)).collect();
            let effect: Vec<Vec<f64>> = (0..agents)
                .map(|_| (0..3).map(|_| rng.random_range(0.05..0.9)).collect())
                .collect();
            let slots: Vec<Task> = capacity
                .iter()
                .enumerate()
                .flat_map(|(g, &c)| (0..c).map(move |q| Task::new(g as u32, q)))
                .collect();
            let table = Table {
                score: (0..agents)
                    .map(|i| {
                        slots
                            .iter()
                            .map(|t| {
                                let (g, q) = (t.goal as usize, t.slot as i32);
                                value[g] * effect[i][g] * (1.0 - effect[i][g]).powi(q)
                            })
                            .collect()
                    })
                    .collect(),
                tasks: slots.clone(),
            };
            let mut net = Net::new(agents, 1, &slots, graph);
            let scorer = |i: usize| RowScore {
                table: &table,
                agent: i,
            };
            let bound = first_round_plus(slots.len() * graph.diameter(agents));
            let rounds = net.converge(&scorer, bound);
            assert!(
                rounds.is_some(),
                "{graph:?} instance {instance}: no agreement"
            );
            for (g, &c) in capacity.iter().enumerate() {
                let crew = net
                    .agents
                    .iter()
                    .filter(|a| a.bundle().iter().any(|t| t.goal == g as u32))
                    .count();
                assert!(crew <= c as usize, "goal {g}: crew {crew} > capacity {c}");
            }
            let f = |a: usize, p: &[Task]| {
                RowScore {
                    table: &table,
                    agent: a,
                }
                .score(p)
            };
            let optimum = brute_force(agents, &slots, 1, &f);
            assert!(total(&net, &f) >= 0.5 * optimum - 1e-6);
        }
    }
}

#[test]
fn a_dead_agents_tasks_are_released_through_consensus_and_rebid() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for graph in [Graph::Line, Graph::Complete, Graph::Ring] {
        let agents = 5;
        let n_tasks = 4;
        let table = random_table(&mut rng, agents, n_tasks);
        let scorer = |i: usize| RowScore {
            table: &table,
            agent: i,
        };
        let mut net = Net::new(agents, 1, &table.tasks, graph);
        net.replan = Some(0.0);
        net.converge(&scorer, n_tasks * graph.diameter(agents))
            .expect("first agreement");
        // Kill an agent that holds a task; on the line, one at an end, so that the survivors
        // stay connected and those beyond its neighbour learn of the death only through
        // consensus, hop by hop.
        let dead = [agents - 1, 0, 1, 2, 3]
            .into_iter()
            .find(|&i| !net.agents[i].bundle().is_empty())
            .expect("someone holds a task");
        if graph == Graph::Line {
            assert!(
                dead == 0 || dead == agents - 1,
                "the instance must have a busy end"
            );
        }
        let freed = net.agents[dead].bundle()[0];
        net.kill(dead);
        // The survivors may be cut apart (a line); each part must agree.
        let rounds = net.converge(&scorer, 4 * n_tasks * agents);
        let alive: Vec<usize> = (0..agents).filter(|&i| net.alive[i]).collect();
        for &i in &alive {
            assert!(
                net.agents[i]
                    .claims()
                    .values()
                    .all(|c| c.winner != Some(dead as AgentId)),
                "{graph:?}: agent {i} still believes the dead agent {dead} holds a task"
            );
        }
        assert_eq!(net.audit().conflicts, 0, "{graph:?}");
        assert!(rounds.is_some(), "{graph:?}: no agreement after the death");
        {
            // The freed task is someone's again: every live agent had a positive score.
            let holders = alive
                .iter()
                .filter(|&&i| net.agents[i].bundle().contains(&freed))
                .count();
            assert_eq!(holders, 1, "{graph:?}: freed task {freed:?} not re-bid");
        }
    }
}

#[test]
fn a_new_task_is_taken_by_partial_replanning_without_a_restart() {
    let mut rng = ChaCha8Rng::seed_from_u64(1806);
    let agents = 4;
    let mut table = random_table(&mut rng, agents, 3);
    let first = table.tasks.clone();
    let mut net = Net::new(agents, 1, &first, Graph::Line);
    net.replan = Some(0.1);
    {
        let scorer = |i: usize| RowScore {
            table: &table,
            agent: i,
        };
        net.converge(&scorer, 3 * 3).expect("first agreement");
    }
    let held_before: BTreeSet<Task> = net
        .agents
        .iter()
        .flat_map(|a| a.bundle().to_vec())
        .collect();
    // A valuable task appears; everyone learns of it.
    let new = Task::new(9, 0);
    table.tasks.push(new);
    for (i, row) in table.score.iter_mut().enumerate() {
        row.push(2.0 + i as f64 * 0.1);
    }
    for a in &mut net.agents {
        a.add_task(new);
    }
    let scorer = |i: usize| RowScore {
        table: &table,
        agent: i,
    };
    let rounds = net.converge(&scorer, 4 * 4 * 3);
    assert!(rounds.is_some(), "no agreement after the new task");
    let holders: Vec<usize> = (0..agents)
        .filter(|&i| net.agents[i].bundle().contains(&new))
        .collect();
    // Agent 3 values it most.
    assert_eq!(holders, vec![3]);
    let held_after: BTreeSet<Task> = net
        .agents
        .iter()
        .flat_map(|a| a.bundle().to_vec())
        .collect();
    // Not a restart: the tasks held before that nobody had to give up are still held.
    assert!(
        held_before
            .iter()
            .filter(|t| held_after.contains(t))
            .count()
            >= 2
    );
}

#[test]
fn refresh_lowers_a_stale_bid_and_releases_an_impossible_task() {
    let t = Task::new(0, 0);
    let mut a = Agent::new(0, 2, 1);
    a.add_task(t);
    let high = Table {
        score: vec![vec![0.8], vec![0.5]],
        tasks: vec![t],
    };
    a.build_bundle(&RowScore {
        table: &high,
        agent: 0,
    });
    assert_eq!(a.claim(t), Some(claim(0.8, Some(0))));
    let low = Table {
        score: vec![vec![0.3], vec![0.5]],
        tasks: vec![t],
    };
    assert!(a.refresh(&RowScore {
        table: &low,
        agent: 0
    }));
    assert_eq!(a.claim(t), Some(claim(0.3, Some(0))));
    struct Never;
    impl PathScore for Never {
        fn score(&self, path: &[Task]) -> Option<f64> {
            path.is_empty().then_some(0.0)
        }
    }
    assert!(a.refresh(&Never));
    assert!(a.bundle().is_empty());
    assert_eq!(a.claim(t), Some(Claim::NONE));
}

#[test]
fn losing_a_bundle_task_drops_it_and_everything_after_it() {
    let tasks = tasks(3);
    let mut a = Agent::new(0, 2, 3);
    for &t in &tasks {
        a.add_task(t);
    }
    let table = Table {
        score: vec![vec![0.9, 0.8, 0.7], vec![0.0; 3]],
        tasks: tasks.clone(),
    };
    a.build_bundle(&RowScore {
        table: &table,
        agent: 0,
    });
    assert_eq!(a.bundle(), &tasks[..]);
    // Agent 1 outbids it on the second task.
    let theirs = vec![(tasks[1], claim(0.95, Some(1)))];
    a.receive(1, &theirs, &vec![0, 3], 3);
    assert!(a.release_lost());
    assert_eq!(a.bundle(), &tasks[..1]);
    assert_eq!(a.claim(tasks[1]), Some(claim(0.95, Some(1))));
    assert_eq!(a.claim(tasks[2]), Some(Claim::NONE));
    assert_eq!(a.stamps(), &[0, 3]);
}

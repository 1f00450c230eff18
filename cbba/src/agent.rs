//! One agent's CBBA state and its two phases: bundle construction and consensus.

use std::collections::{BTreeMap, BTreeSet};

use crate::table::{Action, Stamps, decide, outbids};
use crate::{AgentId, Claim, Task};

/// `S_i(p)`: the score of one agent doing the tasks of `path` in that order; `None` if it
/// cannot (ineligible, beyond its battery). Must satisfy diminishing marginal gain for CBBA's
/// guarantees: a task's marginal score never grows when other tasks are added to the path
/// first.
pub trait PathScore {
    /// Score of `path` (the empty path scores 0).
    fn score(&self, path: &[Task]) -> Option<f64>;
}

/// The best task an agent could add to its bundle now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Offer {
    /// The task.
    pub task: Task,
    /// Its marginal score `c_ij`, as a bid.
    pub bid: f32,
    /// Where it goes in the path.
    pub position: usize,
}

/// What one round of consensus changed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Changes {
    /// Task entries updated to the sender's.
    pub updated: usize,
    /// Task entries reset.
    pub reset: usize,
}

/// One agent of CBBA: its bundle `b_i`, path `p_i`, winning bids `y_i`, winners `z_i` and
/// timestamps `s_i`. Ordered maps keep every decision deterministic.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    id: AgentId,
    max_bundle: usize,
    increment: f64,
    bundle: Vec<Task>,
    path: Vec<Task>,
    claims: BTreeMap<Task, Claim>,
    stamps: Vec<u64>,
}

impl Agent {
    /// Agent `id` of `agents`, with bundles of at most `max_bundle` (`L_t`, at least 1) tasks.
    pub fn new(id: AgentId, agents: usize, max_bundle: usize) -> Self {
        Self {
            id,
            max_bundle: max_bundle.max(1),
            increment: 0.0,
            bundle: Vec::new(),
            path: Vec::new(),
            claims: BTreeMap::new(),
            stamps: vec![0; agents.max(id as usize + 1)],
        }
    }

    /// The same agent outbidding a task's holder only with a bid `1 + increment` times the
    /// holder's (Bertsekas' ε-auction, relative). 0 (the default) is CBBA's `h_ij = [c_ij >
    /// y_i[j]]` exactly. With scores that change every round (robots move), a challenger's
    /// fresh score beats the holder's bid of the round before by the one round it moved, and
    /// two nearly equal agents would take a task from each other round after round.
    pub fn with_increment(mut self, increment: f64) -> Self {
        self.increment = increment.max(0.0);
        self
    }

    /// This agent's id.
    pub fn id(&self) -> AgentId {
        self.id
    }

    /// `L_t`.
    pub fn max_bundle(&self) -> usize {
        self.max_bundle
    }

    /// Tasks in the order they were added.
    pub fn bundle(&self) -> &[Task] {
        &self.bundle
    }

    /// Tasks in the order they will be done.
    pub fn path(&self) -> &[Task] {
        &self.path
    }

    /// `y_i`, `z_i` of every task the agent knows, by task.
    pub fn claims(&self) -> &BTreeMap<Task, Claim> {
        &self.claims
    }

    /// `y_i[j]`, `z_i[j]` of one task.
    pub fn claim(&self, task: Task) -> Option<Claim> {
        self.claims.get(&task).copied()
    }

    /// `s_i`, indexed by agent.
    pub fn stamps(&self) -> &[u64] {
        &self.stamps
    }

    /// Learns of a task (no winner yet). A known task is left as it is.
    pub fn add_task(&mut self, task: Task) {
        self.claims.entry(task).or_insert(Claim::NONE);
    }

    /// Forgets a task (done, or gone). If it was in the bundle, the tasks added after it go too
    /// (their scores were computed on top of it).
    pub fn remove_task(&mut self, task: Task) {
        if let Some(n) = self.bundle.iter().position(|&t| t == task) {
            self.release_from(n);
        }
        self.claims.remove(&task);
    }

    /// Drops `b_i[n..]` from the bundle and path and resets their entries to no winner.
    pub fn release_from(&mut self, n: usize) {
        if n >= self.bundle.len() {
            return;
        }
        for task in self.bundle.drain(n..) {
            self.path.retain(|&t| t != task);
            if let Some(c) = self.claims.get_mut(&task) {
                *c = Claim::NONE;
            }
        }
    }

    /// This agent's own information is as of `now`.
    pub fn stamp_self(&mut self, now: u64) {
        self.set_stamp(self.id, now);
    }

    fn set_stamp(&mut self, agent: AgentId, at: u64) {
        let i = agent as usize;
        if i >= self.stamps.len() {
            self.stamps.resize(i + 1, 0);
        }
        self.stamps[i] = self.stamps[i].max(at);
    }

    /// Phase 2, one message: the table for every task `sender` reports (`tasks`, with its
    /// timestamps `stamps`), then the timestamps: `s_i[sender] = now`, `s_i[m] = max(s_i[m],
    /// s_k[m])`. Tasks this agent does not know are skipped (learn them first with
    /// [`add_task`](Self::add_task)). A message about the agent itself older than its own
    /// state changes nothing about its own timestamp.
    pub fn receive(
        &mut self,
        sender: AgentId,
        tasks: &[(Task, Claim)],
        stamps: &(impl Stamps + ?Sized),
        now: u64,
    ) -> Changes {
        let mut changes = Changes::default();
        if sender == self.id {
            return changes;
        }
        // One merge pass over two sorted lists instead of a search per task: messages list
        // their tasks in order, as the claims are kept.
        let sorted;
        let theirs_sorted = if tasks.is_sorted_by_key(|(t, _)| *t) {
            tasks
        } else {
            sorted = {
                let mut v = tasks.to_vec();
                v.sort_by_key(|(t, _)| *t);
                v
            };
            &sorted
        };
        let (id, own_stamps) = (self.id, &self.stamps);
        let mut theirs_iter = theirs_sorted.iter().peekable();
        for (task, mine) in self.claims.iter_mut() {
            while theirs_iter.next_if(|(t, _)| t < task).is_some() {}
            let Some(&(_, theirs)) = theirs_iter.next_if(|(t, _)| t == task) else {
                continue;
            };
            match decide(id, sender, *mine, theirs, own_stamps, stamps) {
                Action::Update => {
                    if *mine != theirs {
                        changes.updated += 1;
                    }
                    *mine = theirs;
                }
                Action::Reset => {
                    if *mine != Claim::NONE {
                        changes.reset += 1;
                    }
                    *mine = Claim::NONE;
                }
                Action::Leave => {}
            }
        }
        let n = self.stamps.len();
        for m in 0..n {
            let theirs = stamps.stamp(m as AgentId);
            if m as AgentId != self.id && theirs > self.stamps[m] {
                self.stamps[m] = theirs;
            }
        }
        self.set_stamp(sender, now);
        changes
    }

    /// After consensus: if the agent lost a task of its bundle, it drops the first lost one
    /// (which keeps its new winner) and every task added after it (reset to no winner).
    /// Returns true if the bundle changed.
    pub fn release_lost(&mut self) -> bool {
        let id = self.id;
        let lost = self
            .bundle
            .iter()
            .position(|t| self.claims.get(t).is_none_or(|c| c.winner != Some(id)));
        let Some(n) = lost else { return false };
        let first = self.bundle[n];
        let kept = self.claims.get(&first).copied();
        self.release_from(n);
        if let Some(c) = kept {
            self.claims.insert(first, c);
        }
        true
    }

    /// A neighbour is gone (dead, drained, silent): the tasks it held are released, and
    /// `s_i[agent] = at` makes that the newest information about it, so that the release
    /// spreads through the neighbours' consensus (table rows "none | m" and "k | m").
    pub fn forget_agent(&mut self, agent: AgentId, at: u64) {
        if agent == self.id {
            return;
        }
        for c in self.claims.values_mut() {
            if c.winner == Some(agent) {
                *c = Claim::NONE;
            }
        }
        self.set_stamp(agent, at);
    }

    /// Claims of agents whose newest information is older than `before` are dropped (reset to
    /// no winner): an agent cut off from everyone for that long may be gone without anyone
    /// having seen it go. The agent's own claims stay. Returns the claims dropped.
    pub fn expire_claims(&mut self, before: u64) -> usize {
        let mut dropped = 0;
        for c in self.claims.values_mut() {
            if let Some(z) = c.winner
                && z != self.id
                && self.stamps.stamp(z) < before
            {
                *c = Claim::NONE;
                dropped += 1;
            }
        }
        dropped
    }

    /// The best task to add now: `argmax_j c_ij · h_ij`, `c_ij = max_n S_i(p ⊕_n j) − S_i(p)`,
    /// `h_ij = [c_ij > y_i[j]]` (equal bids: the lower agent index wins; see
    /// [`with_increment`](Self::with_increment)). Ties between tasks:
    /// the lower task. `None` when no task is worth a positive bid the agent can win.
    pub fn best_offer(&self, scorer: &impl PathScore) -> Option<Offer> {
        self.offer_on(scorer, &self.path, |_| true)
    }

    /// The best offer on top of `path` (a part of the agent's path), for the tasks outside
    /// the bundle that `consider` accepts.
    fn offer_on(
        &self,
        scorer: &impl PathScore,
        path: &[Task],
        consider: impl Fn(Task) -> bool,
    ) -> Option<Offer> {
        let base = scorer.score(path)?;
        let mut best: Option<Offer> = None;
        let mut trial = Vec::with_capacity(path.len() + 1);
        for (&task, claim) in &self.claims {
            if self.bundle.contains(&task) || !consider(task) {
                continue;
            }
            let mut top: Option<(f64, usize)> = None;
            for n in 0..=path.len() {
                trial.clear();
                trial.extend_from_slice(&path[..n]);
                trial.push(task);
                trial.extend_from_slice(&path[n..]);
                if let Some(s) = scorer.score(&trial) {
                    let gain = s - base;
                    if top.is_none_or(|(g, _)| gain > g) {
                        top = Some((gain, n));
                    }
                }
            }
            let Some((gain, position)) = top else {
                continue;
            };
            let bid = gain as f32;
            if !(bid > 0.0 && bid.is_finite()) {
                continue;
            }
            let wins = match claim.winner {
                None => true,
                Some(z) => {
                    let to_beat = (f64::from(claim.bid) * (1.0 + self.increment)) as f32;
                    outbids(bid, self.id, to_beat, z)
                }
            };
            if wins && best.is_none_or(|b| bid > b.bid) {
                best = Some(Offer {
                    task,
                    bid,
                    position,
                });
            }
        }
        best
    }

    /// Phase 1: while the bundle has room, add the best offer. Returns the tasks added.
    pub fn build_bundle(&mut self, scorer: &impl PathScore) -> usize {
        let mut added = 0;
        while self.bundle.len() < self.max_bundle {
            let Some(offer) = self.best_offer(scorer) else {
                break;
            };
            self.take(offer);
            added += 1;
        }
        added
    }

    fn take(&mut self, offer: Offer) {
        self.bundle.push(offer.task);
        self.path
            .insert(offer.position.min(self.path.len()), offer.task);
        self.claims.insert(
            offer.task,
            Claim {
                bid: offer.bid,
                winner: Some(self.id),
            },
        );
    }

    /// Re-scores the bundle as the world changed (the agent moved, learned its quality, the
    /// fire grew): each task's bid becomes its marginal score on top of the tasks added
    /// before it. A task that became impossible (or worthless) is released with every task
    /// after it. Returns true if any bid changed.
    pub fn refresh(&mut self, scorer: &impl PathScore) -> bool {
        let mut changed = false;
        let mut prefix: Vec<Task> = Vec::with_capacity(self.bundle.len());
        for n in 0..self.bundle.len() {
            let task = self.bundle[n];
            let before = prefix_path(&self.path, &prefix);
            prefix.push(task);
            let after = prefix_path(&self.path, &prefix);
            let gain = match (scorer.score(&before), scorer.score(&after)) {
                (Some(b), Some(a)) => (a - b) as f32,
                _ => f32::NAN,
            };
            if !(gain > 0.0 && gain.is_finite()) {
                self.release_from(n);
                return true;
            }
            if let Some(c) = self.claims.get_mut(&task)
                && c.bid != gain
            {
                c.bid = gain;
                changed = true;
            }
        }
        changed
    }

    /// Partial replanning (CBBA-PR): when goals appear or tasks are freed (`changed`: the
    /// goals of new tasks and of tasks whose winner was released), the bundle is released from
    /// the first position `n` at which a task of a changed goal, offered on top of `b_i[..n]`,
    /// bids more than `1 + margin` times `y_i[b_i,n]`, with every task after it; the next
    /// [`build_bundle`](Self::build_bundle) re-bids with every task included. Only changes
    /// trigger it, not the agent's scores drifting, and another slot of the goal it works on
    /// does not count (it is in that crew either way). Returns the tasks released.
    pub fn replan(
        &mut self,
        scorer: &impl PathScore,
        margin: f64,
        changed: &BTreeSet<u32>,
    ) -> usize {
        if changed.is_empty() {
            return 0;
        }
        let factor = 1.0 + margin.max(0.0);
        for n in 0..self.bundle.len() {
            let task = self.bundle[n];
            let held = self.claims.get(&task).map_or(0.0, |c| c.bid);
            let path = prefix_path(&self.path, &self.bundle[..n]);
            let offer = self.offer_on(scorer, &path, |t| {
                t.goal != task.goal && changed.contains(&t.goal)
            });
            let Some(offer) = offer else { continue };
            if f64::from(offer.bid) > factor * f64::from(held) {
                let released = self.bundle.len() - n;
                self.release_from(n);
                return released;
            }
        }
        0
    }
}

/// The tasks of `path` that are in `subset`, in path order.
fn prefix_path(path: &[Task], subset: &[Task]) -> Vec<Task> {
    path.iter()
        .copied()
        .filter(|t| subset.contains(t))
        .collect()
}

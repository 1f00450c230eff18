//! Conflicts and agreement over a set of agents, as an observer with every agent's state sees
//! them (the tests, and the orchestrator's report from the agents' messages).

use std::collections::BTreeMap;

use crate::{AgentId, Claim, Task};

/// The state of a set of agents at one moment.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Audit {
    /// Tasks that two or more agents hold (`z_i[j] = i` for several `i`).
    pub conflicts: usize,
    /// Tasks held by exactly one agent.
    pub held: usize,
    /// No conflict, every agent knows every task someone holds, and every agent's entry of
    /// every task it knows names the task's actual holder (or none when nobody holds it):
    /// CBBA has converged. Bids are not compared: a holder that re-scores its task as the
    /// world changes is still the agreed winner.
    pub agreed: bool,
    /// Sum of the holders' bids (the assignment's score for `L_t = 1`).
    pub score: f64,
}

/// Audits agents given as `(id, claims)`: each agent's `y`, `z` per task it knows.
pub fn audit<C>(agents: impl IntoIterator<Item = (AgentId, C)>) -> Audit
where
    C: IntoIterator<Item = (Task, Claim)>,
{
    let agents: Vec<(AgentId, Vec<(Task, Claim)>)> = agents
        .into_iter()
        .map(|(id, claims)| (id, claims.into_iter().collect()))
        .collect();
    let mut holders: BTreeMap<Task, Vec<(AgentId, f32)>> = BTreeMap::new();
    for (id, claims) in &agents {
        for (task, claim) in claims {
            if claim.winner == Some(*id) {
                holders.entry(*task).or_default().push((*id, claim.bid));
            }
        }
    }
    let conflicts = holders.values().filter(|h| h.len() > 1).count();
    let held = holders.values().filter(|h| h.len() == 1).count();
    let score = holders
        .values()
        .filter(|h| h.len() == 1)
        .map(|h| f64::from(h[0].1))
        .sum();
    let agreed = conflicts == 0
        && agents.iter().all(|(_, claims)| {
            let knows_all = holders
                .keys()
                .all(|held| claims.iter().any(|(task, _)| task == held));
            knows_all
                && claims.iter().all(|(task, claim)| {
                    let holder = holders.get(task).and_then(|h| h.first()).map(|h| h.0);
                    claim.winner == holder
                })
        });
    Audit {
        conflicts,
        held,
        agreed,
        score,
    }
}

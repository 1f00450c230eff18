//! The consensus table of CBBA (Choi, Brunet and How 2009, table I): what receiver `i` does
//! with one task's entry when it hears from sender `k`.

use crate::{AgentId, Claim};

/// What the receiver does with its entry of one task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Take the sender's bid and winner: `y_i[j] = y_k[j]`, `z_i[j] = z_k[j]`.
    Update,
    /// Forget the task's winner: `y_i[j] = 0`, `z_i[j] = none`.
    Reset,
    /// Keep what it has.
    Leave,
}

/// Timestamps `s[k]`: the time of the newest information an agent has from agent `k` (0: none).
pub trait Stamps {
    /// `s[agent]`.
    fn stamp(&self, agent: AgentId) -> u64;
}

impl Stamps for [u64] {
    fn stamp(&self, agent: AgentId) -> u64 {
        self.get(agent as usize).copied().unwrap_or(0)
    }
}

impl Stamps for Vec<u64> {
    fn stamp(&self, agent: AgentId) -> u64 {
        self.as_slice().stamp(agent)
    }
}

/// `a` outbids `b`: a higher bid, or an equal bid by the lower agent index.
pub(crate) fn outbids(a_bid: f32, a: AgentId, b_bid: f32, b: AgentId) -> bool {
    a_bid > b_bid || (a_bid == b_bid && a < b)
}

/// The action of receiver `receiver` (holding `mine` and timestamps `my_stamps`) on one task,
/// hearing `theirs` and `their_stamps` from `sender`. Every row of the table, in its order;
/// `m` and `n` are agents other than `receiver` and `sender`. Equal bids: the lower agent
/// index wins.
pub fn decide(
    receiver: AgentId,
    sender: AgentId,
    mine: Claim,
    theirs: Claim,
    my_stamps: &(impl Stamps + ?Sized),
    their_stamps: &(impl Stamps + ?Sized),
) -> Action {
    use Action::{Leave, Reset, Update};
    // The sender knows something newer about agent `a` than the receiver.
    let newer = |a: AgentId| their_stamps.stamp(a) > my_stamps.stamp(a);
    let older = |a: AgentId| my_stamps.stamp(a) > their_stamps.stamp(a);
    let when = |cond: bool, action: Action| if cond { action } else { Leave };
    let (i, k) = (receiver, sender);
    match (theirs.winner, mine.winner) {
        // k believes k.
        (Some(zk), Some(zi)) if zk == k && zi == i => {
            when(outbids(theirs.bid, k, mine.bid, i), Update)
        }
        (Some(zk), Some(zi)) if zk == k && zi == k => Update,
        (Some(zk), Some(m)) if zk == k => {
            when(newer(m) || outbids(theirs.bid, k, mine.bid, m), Update)
        }
        (Some(zk), None) if zk == k => Update,
        // k believes i.
        (Some(zk), Some(zi)) if zk == i && zi == i => Leave,
        (Some(zk), Some(zi)) if zk == i && zi == k => Reset,
        (Some(zk), Some(m)) if zk == i => when(newer(m), Reset),
        (Some(zk), None) if zk == i => Leave,
        // k believes m.
        (Some(m), Some(zi)) if zi == i => {
            when(newer(m) && outbids(theirs.bid, m, mine.bid, i), Update)
        }
        (Some(m), Some(zi)) if zi == k => {
            if newer(m) {
                Update
            } else {
                Reset
            }
        }
        (Some(m), Some(zi)) if zi == m => when(newer(m), Update),
        (Some(m), Some(n)) => {
            // The table's two update rules of this row, and its reset rule.
            if newer(m) && (newer(n) || outbids(theirs.bid, m, mine.bid, n)) {
                Update
            } else if newer(n) && older(m) {
                Reset
            } else {
                Leave
            }
        }
        (Some(m), None) => when(newer(m), Update),
        // k believes none.
        (None, Some(zi)) if zi == i => Leave,
        (None, Some(zi)) if zi == k => Update,
        (None, Some(m)) => when(newer(m), Update),
        (None, None) => Leave,
    }
}

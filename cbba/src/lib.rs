//! The consensus-based bundle algorithm (CBBA; Choi, Brunet and How, "Consensus-Based
//! Decentralized Auctions for Robust Task Allocation", IEEE T-RO 25(4), 2009) with partial
//! replanning (CBBA-PR; Buckman, Choi and How 2018), as a library: no bus, no process.
//!
//! Each [`Agent`] keeps its bundle `b_i` (at most `L_t` tasks, in the order added), its path
//! `p_i` (the same tasks in the order they will be done), the winning bid `y_i[j]` and winner
//! `z_i[j]` it knows of every task (a [`Claim`]), and timestamps `s_i[k]`. A round is:
//!
//! 1. consensus: for every neighbour's message, [`Agent::receive`] applies the table
//!    ([`table::decide`]) to each task and merges the timestamps;
//! 2. [`Agent::release_lost`]: a lost bundle task goes, with every task added after it;
//! 3. partial replanning ([`Agent::replan`]) where the caller wants it;
//! 4. bundle construction ([`Agent::build_bundle`]) with the agent's own [`PathScore`];
//! 5. the agent sends `(y_i, z_i, s_i)`.
//!
//! With scores of diminishing marginal gain, synchronous rounds on a connected graph of
//! diameter `D` reach a conflict-free assignment within `N_t · D` rounds that scores at least
//! half the optimum; the tests check both against brute force on small fixed instances.
//! [`audit`] measures conflicts and agreement over a set of agents.

pub mod agent;
pub mod audit;
pub mod robot;
pub mod table;

pub use agent::{Agent, Changes, Offer, PathScore};
pub use audit::{Audit, audit};
pub use table::{Action, Stamps, decide};

/// An agent (robot) index.
pub type AgentId = u32;

/// A task: slot `slot` of goal `goal`. A goal that takes a crew of `c` agents is `c` slot
/// tasks, each with one winner; a plain task is slot 0 of its goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Task {
    /// The goal (a fire).
    pub goal: u32,
    /// The slot in the goal's crew, from 0.
    pub slot: u32,
}

impl Task {
    /// Slot `slot` of goal `goal`.
    pub const fn new(goal: u32, slot: u32) -> Self {
        Self { goal, slot }
    }
}

/// What an agent believes about one task: the highest bid `y` it knows of and the agent `z`
/// that made it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Claim {
    /// `y_i[j]`; 0 without a winner.
    pub bid: f32,
    /// `z_i[j]`.
    pub winner: Option<AgentId>,
}

impl Claim {
    /// No winner, bid 0.
    pub const NONE: Self = Self {
        bid: 0.0,
        winner: None,
    };
}

#[cfg(test)]
mod tests;

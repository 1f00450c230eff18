//! Bids on the bus: a robot's message decoded into what consensus needs, and its own message
//! encoded into `bus::BidsHeader` and its timestamp slice.

use bus::{BidStamp, BidTask, BidsHeader, NONE};

use crate::{Agent, Claim, Task};

use super::goals::{GoalList, KnownFire};

/// A neighbour's message, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct Heard {
    /// The sender.
    pub sender: u32,
    /// The round (tick) it is the result of.
    pub tick: u64,
    /// Its goal list.
    pub fires: Vec<KnownFire>,
    /// Its `y`, `z` per slot task.
    pub tasks: Vec<(Task, Claim)>,
    /// Its timestamps, per robot.
    pub stamps: Vec<u64>,
    /// Neighbours' messages the sender used in that round.
    pub neighbours: u32,
    /// The sender's robot type.
    pub kind: u32,
    /// The sender's own (successes, failures) per fire type.
    pub outcomes: Vec<(u64, u64)>,
    /// The message's meaningful bytes: the header without its unused entries, and the
    /// timestamps.
    pub bytes: usize,
}

impl Heard {
    /// Decodes a validated sample (`bus` checked every field and the grouping of tasks).
    pub fn from_wire(header: &BidsHeader, stamps: &[BidStamp]) -> Self {
        Self {
            sender: header.meta.sender,
            tick: header.tick,
            fires: header.fires().iter().map(KnownFire::from_wire).collect(),
            tasks: header.tasks().iter().map(task_from_wire).collect(),
            stamps: stamps.iter().map(|s| s.round).collect(),
            neighbours: header.heard,
            kind: header.kind,
            outcomes: header
                .outcomes
                .iter()
                .map(|o| (u64::from(o.successes), u64::from(o.failures)))
                .collect(),
            bytes: header.valid_bytes() + std::mem::size_of_val(stamps),
        }
    }
}

fn task_from_wire(t: &BidTask) -> (Task, Claim) {
    (
        Task::new(t.fire, t.slot),
        Claim {
            bid: t.bid,
            winner: (t.winner != NONE).then_some(t.winner),
        },
    )
}

/// A robot's message, ready to be written into a sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    /// The header (stamp left to the port).
    pub header: BidsHeader,
    /// The timestamps, one per robot of the run.
    pub stamps: Vec<BidStamp>,
}

impl Outgoing {
    /// The message of round `tick`: the goal list (`slots` per fire type) with, for every
    /// burning fire, the agent's `y`, `z` of each slot.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        tick: u64,
        heard: u32,
        kind: u32,
        outcomes: &[(u64, u64)],
        goals: &GoalList,
        slots: impl Fn(u32) -> u32,
        agent: &Agent,
        robots: usize,
    ) -> Self {
        let mut header = BidsHeader {
            tick,
            heard,
            kind,
            ..BidsHeader::default()
        };
        for (slot, &(s, f)) in header.outcomes.iter_mut().zip(outcomes) {
            *slot = bus::BidOutcomes {
                successes: u32::try_from(s).unwrap_or(u32::MAX),
                failures: u32::try_from(f).unwrap_or(u32::MAX),
            };
        }
        let mut n_tasks = 0usize;
        let mut n_fires = 0usize;
        for fire in goals.for_message() {
            let slots = if fire.out { 0 } else { slots(fire.fire_type) };
            header.fires[n_fires] = fire.to_wire(slots);
            n_fires += 1;
            for slot in 0..slots {
                let claim = agent.claim(Task::new(fire.id, slot)).unwrap_or(Claim::NONE);
                header.tasks[n_tasks] = BidTask {
                    fire: fire.id,
                    slot,
                    winner: claim.winner.unwrap_or(NONE),
                    bid: if claim.winner.is_some() {
                        claim.bid
                    } else {
                        0.0
                    },
                };
                n_tasks += 1;
            }
        }
        header.n_fires = n_fires as u32;
        header.n_tasks = n_tasks as u32;
        let own = agent.stamps();
        let stamps = (0..robots)
            .map(|k| BidStamp {
                round: own.get(k).copied().unwrap_or(0),
            })
            .collect();
        Self { header, stamps }
    }
}

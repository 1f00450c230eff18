//! CBBA runs: the robots' bids, read by the orchestrator after each tick's reports. It decides
//! nothing with them; it learns which fire each robot holds (for orphaned goals and
//! `goals_lost`) and measures conflicts and agreement ([`crate::consensus`]).

use std::collections::BTreeSet;
use std::time::Instant;

use cbba::robot::Heard;
use nav::Point;

use super::Lockstep;
use crate::consensus;
use crate::error::RunError;
use crate::world::RobotStatus;

impl Lockstep<'_> {
    /// Takes the bids of round `tick` (every robot sends its bids before its report, so once
    /// the gate closed all of them are in). `started` is when the tick began.
    pub(super) fn take_bids(&mut self, tick: u32, started: Instant) -> Result<(), RunError> {
        let Some(bids) = &self.ports.inbox.bids else {
            return Ok(());
        };
        let mut heard: Vec<Heard> = Vec::new();
        bids.drain(|view| {
            if view.header().tick == u64::from(tick)
                && let Ok(stamps) = view.entries()
            {
                heard.push(Heard::from_wire(view.header(), stamps));
            }
        })?;
        heard.sort_by_key(|h| h.sender);
        heard.dedup_by_key(|h| h.sender);

        let mut held = vec![None; self.robots()];
        for h in &heard {
            if let Some(slot) = held.get_mut(h.sender as usize) {
                *slot = h
                    .tasks
                    .iter()
                    .find(|(_, c)| c.winner == Some(h.sender))
                    .map(|(t, _)| t.goal);
            }
        }
        self.crew.take_assignment(held.into_iter(), tick);

        let robots = self.world.robots();
        let bidding: BTreeSet<u32> = heard.iter().map(|h| h.sender).collect();
        let able: BTreeSet<u32> = robots
            .iter()
            .filter(|r| r.status == RobotStatus::Active && bidding.contains(&r.id))
            .map(|r| r.id)
            .collect();
        let positions: Vec<(u32, Point)> = robots
            .iter()
            .filter(|r| bidding.contains(&r.id))
            .map(|r| (r.id, r.position))
            .collect();
        let parts = consensus::parts(&positions, self.config.cbba.comm_range);
        if let Some(watch) = self.m.consensus.as_mut() {
            watch.observe(tick, &heard, able, &parts, started);
        }
        Ok(())
    }
}

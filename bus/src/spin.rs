//! Spinning in a hybrid wait: how long to spin (a budget that adapts to how fast answers
//! come), how to spin without hiding a lost core, and how many processes of a run may spin at
//! once (one per core beyond the first, counted on the run's shared page).

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Instant;

/// Spinning budget of a hybrid wait, adapted to how long data took to come: it grows while
/// data keeps arriving within the spin and shrinks to nothing when waits end in sleep, so a
/// process whose peers take long (or share its core) stops spinning.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SpinBudget {
    ns: u64,
    /// Waits left before a budget of zero is tried again.
    retry_in: u32,
}

/// Longest spin of one wait: about two wake-ups' worth, far below a scheduler slice.
pub(crate) const MAX_SPIN_NS: u64 = 30_000;
const MIN_SPIN_NS: u64 = 1_000;
const RETRY_AFTER: u32 = 32;

impl Default for SpinBudget {
    fn default() -> Self {
        Self {
            ns: MAX_SPIN_NS / 4,
            retry_in: 0,
        }
    }
}

impl SpinBudget {
    /// How long this wait may spin.
    pub(crate) fn allowance(&mut self) -> u64 {
        if self.ns == 0 {
            if self.retry_in == 0 {
                self.retry_in = RETRY_AFTER;
                return MIN_SPIN_NS;
            }
            self.retry_in -= 1;
        }
        self.ns
    }

    /// Data arrived after spinning `spent` ns.
    pub(crate) fn hit(&mut self, spent: u64) {
        self.ns = (spent.max(MIN_SPIN_NS) * 2)
            .clamp(MIN_SPIN_NS, MAX_SPIN_NS)
            .max(self.ns);
    }

    /// The spinner was preempted: the cores are busy, so no spinning for a long while.
    pub(crate) fn preempted(&mut self) {
        self.ns = 0;
        self.retry_in = RETRY_AFTER * 32;
    }

    /// The spin ran out and the wait had to sleep.
    pub(crate) fn miss(&mut self) {
        self.ns /= 2;
        if self.ns < MIN_SPIN_NS {
            self.ns = 0;
        }
    }
}

/// How a spin ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Spun {
    /// The condition held after this many ns.
    Hit(u64),
    /// The budget ran out.
    Expired,
    /// The spinner lost its core in the middle (a gap far longer than one round of checks):
    /// something else wants this core, so spinning steals from it.
    Preempted,
}

/// A gap between two time checks of a spin that only a lost core explains (a round of checks
/// takes well under a microsecond).
const PREEMPTION_GAP_NS: u64 = 50_000;

/// Spins (with a CPU relax hint) until `changed` returns true or `budget_ns` has passed.
pub(crate) fn spin_until(budget_ns: u64, mut changed: impl FnMut() -> bool) -> Spun {
    let start = Instant::now();
    let mut last = 0u64;
    loop {
        for _ in 0..32 {
            if changed() {
                return Spun::Hit(start.elapsed().as_nanos() as u64);
            }
            std::hint::spin_loop();
        }
        let now = start.elapsed().as_nanos() as u64;
        if now - last > PREEMPTION_GAP_NS {
            return Spun::Preempted;
        }
        last = now;
        if now >= budget_ns {
            return Spun::Expired;
        }
    }
}

/// Spinning slots for this machine: one core is left to the processes being waited for.
pub(crate) fn spin_slots() -> u32 {
    static SLOTS: AtomicU32 = AtomicU32::new(u32::MAX);
    let cached = SLOTS.load(Ordering::Relaxed);
    if cached != u32::MAX {
        return cached;
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let slots = u32::try_from(cores.saturating_sub(1)).unwrap_or(u32::MAX - 1);
    SLOTS.store(slots, Ordering::Relaxed);
    slots
}

/// A claimed spinning slot of the run; released on drop. A process killed while spinning
/// leaks its slot for the rest of the run, which only makes the others spin less.
pub(crate) struct SpinSlot<'a> {
    spinners: &'a AtomicU32,
}

impl<'a> SpinSlot<'a> {
    /// Claims one of `slots` slots counted in `spinners` (a word of the run's shared page);
    /// `None` if all are taken.
    pub(crate) fn claim(spinners: &'a AtomicU32, slots: u32) -> Option<Self> {
        let mut now = spinners.load(Ordering::Relaxed);
        loop {
            if now >= slots {
                return None;
            }
            match spinners.compare_exchange_weak(now, now + 1, Ordering::AcqRel, Ordering::Relaxed)
            {
                Ok(_) => return Some(Self { spinners }),
                Err(seen) => now = seen,
            }
        }
    }
}

impl Drop for SpinSlot<'_> {
    fn drop(&mut self) {
        self.spinners.fetch_sub(1, Ordering::AcqRel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spin_budget_shrinks_to_nothing_and_retries() {
        let mut budget = SpinBudget::default();
        for _ in 0..20 {
            let _ = budget.allowance();
            budget.miss();
        }
        let zero_run = (0..RETRY_AFTER as usize + 1)
            .map(|_| budget.allowance())
            .collect::<Vec<_>>();
        assert!(zero_run.contains(&MIN_SPIN_NS));
        assert!(zero_run.iter().filter(|&&n| n == 0).count() >= RETRY_AFTER as usize - 1);
        budget.hit(5_000);
        assert_eq!(budget.allowance(), 10_000);
        budget.hit(1_000_000);
        assert_eq!(budget.allowance(), MAX_SPIN_NS);
    }
}

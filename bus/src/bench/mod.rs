//! Benchmark code, apart from the runtime: nothing outside this module tree uses it. The
//! orchestrator's `bench-bus` sends the [`probe`] topics through the bus's own ports and through
//! the raw-iceoryx2 [`baseline`], side by side; its `bench-wakeups` measures the lockstep's
//! wake-up protocol alone ([`wakeups`]), the floor a swarm tick stands on.

pub mod baseline;
pub mod probe;
pub mod wakeups;

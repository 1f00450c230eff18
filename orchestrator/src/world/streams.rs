//! Random streams of the world. Every draw comes from a ChaCha generator keyed by
//! (scenario seed, purpose, ids), so no stream depends on iteration order, on what robots do,
//! or on any other stream: the baseline world replays the same growth and arrivals, and a
//! suppression outcome depends only on (seed, tick, fire, robot).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What a stream is for; part of the key so purposes never share draws.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Purpose {
    /// Robot spawn positions: ids (robot, 0).
    Spawn = 1,
    /// Fire growth noise: ids (fire, tick).
    Growth = 2,
    /// Random arrivals: ids (fire type, tick).
    Arrival = 3,
    /// Suppression outcomes: ids (tick, fire << 32 | robot).
    Suppression = 4,
}

/// The generator for one (seed, purpose, a, b); the 256-bit key is the tuple itself, and
/// ChaCha keyed by distinct keys gives independent streams.
pub(crate) fn stream(seed: u64, purpose: Purpose, a: u64, b: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[0..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&(purpose as u64).to_le_bytes());
    key[16..24].copy_from_slice(&a.to_le_bytes());
    key[24..32].copy_from_slice(&b.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

/// The suppression stream of one attempt.
pub(crate) fn suppression(seed: u64, tick: u32, fire: u32, robot: u32) -> ChaCha8Rng {
    stream(
        seed,
        Purpose::Suppression,
        u64::from(tick),
        (u64::from(fire) << 32) | u64::from(robot),
    )
}

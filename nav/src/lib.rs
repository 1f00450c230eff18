//! Geometry and navigation of the arena, one implementation for everyone: the world moves its
//! disc robots and decides what they see with it (orchestrator), the robots plan and follow
//! paths with it (robot-proc), and the Analyzer measures path lengths and clear sight with it
//! (analyzer-proc).
//!
//! - [`Point`] and [`Segment`]: points and vectors with operators, closest points, distances,
//!   intersection of closed segments, [`line_of_sight`];
//! - disc motion ([`move_disc`], [`Segment::sweep_disc`]): how the world moves a disc robot
//!   against walls, sliding along them;
//! - [`Map`], [`OccupancyGrid`] with A* and path smoothing, [`DistanceField`] (path lengths
//!   from every cell to one goal), [`Navigator`] (follows a path, replans when needed).
//!
//! # Why an own point type, not nalgebra's
//!
//! The world and the robots must compute the same bits (same seed ⇒ same timeline), and both
//! did so before this crate with hand-written `f64` formulas: lengths by `hypot`, dot and cross
//! products written out, no fused multiply-add. `Point` keeps exactly those formulas, in one
//! place. nalgebra's `norm` is `sqrt(x² + y²)`, not `hypot`, which would change results; its
//! `Point2`/`Vector2` split and its serde form (arrays instead of `{x, y}` in `report.json`)
//! would change every caller for nothing the arena needs; and it is a large dependency for a
//! lean default build. Everything here is `f64`: the robots and the Analyzer receive `f32`
//! from the bus and widen it exactly (`f64::from`) before any geometry.

mod field;
mod grid;
mod map;
mod motion;
mod navigator;
mod point;
mod segment;

pub use field::DistanceField;
pub use grid::{GridSpec, NavError, OccupancyGrid, Path, PlanError};
pub use map::{Map, MapError};
pub use motion::{CONTACT_SKIN, Contact, Motion, move_disc};
pub use navigator::{Guidance, NavConfig, Navigator};
pub use point::{Point, distance};
pub use segment::{Segment, line_of_sight, segment_distance};

/// The property tests' configuration: a fixed seed and ChaCha, so every run draws the same
/// cases, and no persistence files.
#[cfg(test)]
fn proptest_config(seed: u64, cases: u32) -> proptest::test_runner::Config {
    proptest::test_runner::Config {
        cases,
        rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        failure_persistence: None,
        max_global_rejects: 4 * cases,
        ..proptest::test_runner::Config::default()
    }
}

#[cfg(test)]
mod tests;

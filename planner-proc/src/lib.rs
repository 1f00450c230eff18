//! The planner of the swarm: which robot takes which goal so that the prevented damage `W` is
//! as large as it can be under the cost budget (`docs/MODEL.md`).
//!
//! - [`model`]: [`Problem`] (validated, typed errors naming the field path) and the O(1)
//!   incremental [`Evaluator`].
//! - [`instance`]: the JSON instance format and the WTA text format.
//! - [`solver`]: [`solve`] with FIPS PSO (default), greedy and exact branch and bound; an upper
//!   bound comes with every [`Solution`].
//! - [`memory`]: the Q-learning [`Memory`] across planning epochs (warm start and key bias,
//!   robots and goals matched by stable ids, snapshot and restore).
//! - [`bench`]: the benchmark behind `planner-proc bench`.
//! - [`cli`]: the `planner-proc` command line.

pub mod bench;
pub mod cli;
pub mod generate;
pub mod instance;
pub mod memory;
pub mod model;
pub mod paper;
pub mod process;
pub mod solver;

pub use memory::{EpochContext, EpochOutcome, Memory, MemoryConfig, MemoryError, MemorySnapshot};
pub use model::{Evaluator, ModelError, ObjectiveKind, Problem, ProblemSpec};
pub use solver::{Algorithm, Solution, SolveError, SolveOptions, TracePoint, solve};

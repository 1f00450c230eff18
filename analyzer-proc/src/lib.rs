//! The Analyzer of the paper's framework (its figure 1, section II): it reads the robots'
//! reports and keeps
//!
//! - the **RobotList** ([`RobotList`], module [`robots`]): robots alive, with position,
//!   battery, controller status, the tick last heard and the assignment epoch they act on; a
//!   robot enters with its first TICK report and leaves on a BYE report, when the orchestrator
//!   declares it lost ([`Analyzer::robot_lost`]), both for good, or after `missed_ticks` ticks
//!   without a report (it rejoins when heard again);
//! - the **ResourceList** ([`ResourceList`], module [`resources`]): battery, CPU time and RSS
//!   per robot, from the same reports (so they travel in the RobotList's entries), read
//!   against the robot kind's reserve and drains: who is available, who can pay for a trip;
//! - the **GoalList** ([`GoalList`], module [`goals`]): `G` goals per detected burning fire (a
//!   threat), inserted on its first detection (keeping the report's `sent_ns` for control
//!   latency) and removed when a robot in sensor range and clear sight of its centre no longer
//!   reports it;
//! - the **QualityDegree**: `p̂` per (robot type, fire type), from the robots' reported
//!   suppression outcomes ([`QualityDegree`]), optionally per robot;
//! - the growth rate `ĝ_k` of each fire type ([`GrowthRates`], [`GrowthEstimate`]) and the
//!   occurrence frequency `λ_k`, `P_k` of each fire type ([`Occurrence`]);
//!
//! and builds the planning problem of each epoch ([`Analyzer::build_problem`]) and the reward of
//! the last one ([`Analyzer::epoch_reward`], module [`reward`]: the assignment in force and its
//! reward window).
//!
//! # Structure
//!
//! [`Analyzer`] composes the lists above, the planning cadence and the reward window with what
//! the map gives (module `arena`: the kinds' figures, the walls for clear sight, the occupancy
//! grids and one distance field per threat). Its per-tick methods read as the paper's steps:
//! [`Analyzer::observe`] inserts new goals into the GoalList, moves the robot in the
//! RobotList and ResourceList, learns QualityDegree from the robot's attempt and records
//! evidence of fires out; [`Analyzer::end_of_tick`] closes the tick in the same order (robots
//! unheard leave, fires seen out leave, growth is learned, the reward window accumulates).
//! Problem building (`analyzer::problem`: the cadence, [`Analyzer::assess`], the goal values,
//! the header and its candidates) and the snapshot (`analyzer::snapshot`: a versioned postcard
//! file) have their own modules. Each module's unit tests sit beside it (`<module>/tests.rs`);
//! the fixtures they share are in `testing.rs`.
//!
//! # The model
//!
//! For robot `i` of type `τ` at `p_i` with battery `b_i`, and goal `j`, one of the `G` goals of
//! threat `k` of type `κ` (danger `q_κ`, centre `y_k`, radius `ρ_k`, intensity `I_k`), with
//! horizon `H` ticks, tick length `dt`, and the robot kind's speed `v`, suppression range `s`,
//! drains `δ_m` per metre and `δ_s` per suppression tick, capacity `B`:
//!
//! - path `L_ij` = length of the grid path from `p_i` to `y_k` (one [`DistanceField`] per threat
//!   on the grid of the largest robot radius, built once: fires do not move); drive
//!   `d_ij = max(0, L_ij − ρ_k − s)`;
//! - travel `t_ij = d_ij / (v·dt)` ticks; spare energy
//!   `β_ij = b_i − reserve·B − (1 + trip_margin)·δ_m·d_ij`;
//! - work `W_ij = min(H − t_ij, β_ij / δ_s)` ticks: what it can work the fire within the horizon;
//! - performance `x̄_ij = W_ij / H`: eq. 3 with its sign corrected,
//!   `x̄ = (x_worst − x)/(x_worst − x_best)`, where `x = H − W_ij` is the part of the horizon the
//!   robot does not work the goal, `x_best = 0` (already there, battery for all of it) and
//!   `x_worst = H` (never works it). A near robot gets more working time than a far one; a far
//!   robot is still useful as long as it arrives within the horizon. `H` is by default the time
//!   the slowest kind needs to drive twice the arena's half perimeter, longer than any path in
//!   an arena with a few walls, so every reachable robot counts;
//! - required rate `r_j = (ĝ_κ·m(I_k) + (I_k − I_out)⁺/H) / (step·G)`, `m(I) = I(1 − I)` for
//!   `I < ½` and `¼` above: the successes per tick that overcome the fire's fastest logistic
//!   growth on its way out plus finish it within the horizon, shared by its `G` goals (a crew
//!   that only matched the growth at the current intensity, above ½, stalls at ½ where growth
//!   and knock-down balance; the closed-loop test showed it);
//! - effect (`rate_share`, default) `e_ij = p̂_iκ · x̄_ij / max(1, r_j)`: the expected successes
//!   the robot delivers within the horizon (`p̂·W`) as a share of those the goal needs
//!   (`r_j·H`); when one robot suffices (`r_j ≤ 1`) it is `docs/MODEL.md`'s `p̂·x̄`. With
//!   `probability`, `e_ij = p̂·x̄_ij` always. Why: in the world a fire is beaten only by a crew
//!   whose success rate exceeds its growth (brush needs about 6 successes per tick at intensity
//!   ½); read as a probability, two good robots would look like a near-certain removal and a
//!   planner under a budget would spread robots thinly and beat nothing. With the rate share,
//!   `min(1, Σ e_ij)` (the additive objective) is exactly "the crew beats the fire within the
//!   horizon", and the saturating objective is its smooth concave version;
//! - cost `c_ij = δ_m·d_ij + δ_s·W_ij`: the energy the robot spends on the goal over the horizon
//!   (the trip and the work the effect counts on). `C_des` is in the same units;
//! - eligibility: the robot is in the RobotList above its battery reserve, a path exists,
//!   `t_ij < H`, `β_ij > 0` and `W_ij ≥ 1` (the battery pays for the trip with margin, the
//!   reserve and at least one tick of work), and `p̂ > 0`; other pairs are left out;
//! - value (`damage`, default) `w_j = q_κ · Ī_k / G`, `Ī_k` the mean intensity over the horizon
//!   of the unsuppressed logistic from `I_k` at rate `ĝ_κ` ([`estimate::mean_logistic`]). The
//!   world's damage per tick is `danger × intensity`, so this is the damage per tick at stake.
//!   `docs/MODEL.md`'s `w_j = P_k q_k` (`paper`) also weighs by the type's occurrence frequency;
//!   for a fire that already burns its occurrence is certain, and weighing a burning rare-type
//!   fire below an equally dangerous and intense common one has no basis in the damage, so `P_k` is
//!   estimated and reported but not used by default. The intensity matters: a fire at 0.9 does
//!   twice the damage of one at 0.45, and a small fire is valued by what it grows into;
//! - capacity `u_j`: the type's `crews` split over `G' = min(G, crews)` goals (the first ones
//!   get the remainder), unlimited without crews.
//!
//! Reward ([`Analyzer::epoch_reward`]): `Σ_t Σ_k q_k (Ĩ_k(t) − I_k(t))` over the ticks of the
//! assignment's window, with `Ĩ_k` the unsuppressed logistic twin from the window's start.
//!
//! Cost: building a problem is O(robots × threats) field queries (a cell lookup and one or two
//! exact clearance checks against the walls each); a distance field costs one Dijkstra per
//! new threat (per radius with `grid.per_radius`); `cargo bench -p analyzer-proc` measures
//! both.
//!
//! # In the process loop
//!
//! Per lockstep tick `t`: [`Analyzer::observe`] every report of `t` (order does not matter; a
//! rejected one is counted in [`AnalyzerStatus::rejected`](bus::AnalyzerStatus)), then
//! [`Analyzer::end_of_tick`]`(t)`, then if [`Analyzer::should_plan`]`(t)`,
//! [`Analyzer::build_problem`]`(t)` and publish it (the first problem may have no goals), then
//! publish [`Analyzer::status`]`(t)`. An assignment sample goes to
//! [`Analyzer::on_assignment`] (a refused one leaves the current one in force); a robot the
//! orchestrator reports dead goes to [`Analyzer::robot_lost`]. [`Analyzer::snapshot`] and
//! [`Analyzer::restore`] carry the lists and the learning across a restart; distance fields
//! are rebuilt on restore (about a millisecond per threat).

pub mod analyzer;
mod arena;
pub mod config;
pub mod estimate;
pub mod goals;
pub mod model;
pub mod process;
pub mod resources;
pub mod reward;
pub mod robots;

pub use analyzer::{Analyzer, AnalyzerError, Assessment, Counters, Ineligible, ReportError};
pub use arena::wall_segments;
pub use config::{
    AnalyzerConfig, ConfigError, EffectModel, FireTypeConfig, GoalValue, GridConfig, Objective,
    RobotTypeConfig, SuppressionConfig,
};
pub use estimate::{GrowthEstimate, GrowthRates, Occurrence, QualityDegree};
pub use goals::{Goal, GoalList, Sighting, Threat};
pub use nav::DistanceField;
pub use resources::{ResourceList, Resources};
pub use reward::{AssignmentError, EpochReward, GoalReward};
pub use robots::{RobotEntry, RobotList, RobotState};

#[cfg(test)]
mod testing;

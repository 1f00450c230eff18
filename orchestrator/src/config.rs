//! What a run is given: the scenario, the clock, the planner choice, the faults, the process
//! settings. Its own module so that the run (`run`) and its clock (`lockstep`) both read it
//! without depending on each other.

use std::path::PathBuf;
use std::time::Duration;

use crate::faults::{FaultPlan, Restart};
use crate::scenario::{Capacity, Scenario};

/// How the clock advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ClockMode {
    /// Tick `t + 1` starts when every live process has answered tick `t` (deterministic).
    Lockstep,
    /// Ticks start every `dt` of wall time; robots late for a tick keep their last command.
    Realtime,
}

impl ClockMode {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            ClockMode::Lockstep => "lockstep",
            ClockMode::Realtime => "realtime",
        }
    }
}

/// Who decides which robot works on which fire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlannerChoice {
    /// The planner process with FIPS PSO and the Q-learning memory (the paper's planner).
    Fips,
    /// The planner process with FIPS PSO, no memory.
    FipsNomem,
    /// The planner process with budget-aware greedy.
    Greedy,
    /// No planner: every robot takes the nearest fire it has detected itself.
    Nearest,
}

impl PlannerChoice {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            PlannerChoice::Fips => "fips",
            PlannerChoice::FipsNomem => "fips-nomem",
            PlannerChoice::Greedy => "greedy",
            PlannerChoice::Nearest => "nearest",
        }
    }

    pub(crate) fn has_planner(self) -> bool {
        self != PlannerChoice::Nearest
    }
}

/// What the bus can carry: scenarios beyond it are refused before anything starts.
pub fn bus_capacity() -> Capacity {
    Capacity {
        robots: bus::MAX_ROBOTS,
        obstacles: bus::MAX_OBSTACLES,
        robot_types: bus::MAX_ROBOT_TYPES,
        fire_types: bus::MAX_FIRE_TYPES,
    }
}

/// Everything a run needs.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// The validated scenario (overrides applied).
    pub scenario: Scenario,
    /// Output directory.
    pub out_dir: PathBuf,
    /// Clock mode.
    pub clock: ClockMode,
    /// Who allocates robots to fires.
    pub planner: PlannerChoice,
    /// PSO iterations per planning epoch (the planner stops on iterations, not on time, so that
    /// lockstep runs are deterministic).
    pub planner_iterations: u64,
    /// Lockstep: how long to wait for a process's answer before counting it missed.
    pub tick_timeout: Duration,
    /// How long the processes may take to start and connect.
    pub startup_timeout: Duration,
    /// The executable the children run (the orchestrator's own, normally).
    pub exe: PathBuf,
    /// Draw a progress bar on a terminal.
    pub progress: bool,
    /// Faults to inject.
    pub faults: FaultPlan,
    /// When a dead Analyzer or planner is started again.
    pub restart: Restart,
}

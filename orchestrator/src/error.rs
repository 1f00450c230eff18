//! How a run fails.

use std::time::Duration;

use bus::BusError;

use crate::report::OutputError;
use crate::scenario::ScenarioError;
use crate::swarm::SwarmError;

/// Errors of a run. Nothing is left running or on disk (besides outputs) when one is returned.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario does not fit the bus.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// A process could not be started.
    #[error(transparent)]
    Swarm(#[from] SwarmError),
    /// Processes did not come up.
    #[error("{missing} processes did not connect within {timeout:?}{detail}")]
    Startup {
        /// Processes missing.
        missing: usize,
        /// The bound.
        timeout: Duration,
        /// What is known about the missing ones.
        detail: String,
    },
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The scenario does not make a usable Analyzer configuration.
    #[error("analyzer configuration from the scenario: {0}")]
    AnalyzerConfig(String),
    /// The remote part of the run could not be set up.
    #[error(transparent)]
    Remote(#[from] crate::remote::RemoteError),
    /// The robots do not fit their processes (`--robots-per-process`).
    #[error("{0}")]
    Hosting(String),
    /// A host (or a robot on one) was lost before the clock started.
    #[error("before the clock started: {0}")]
    LostAtStartup(String),
    /// A figure could not be rendered.
    #[error("cannot render {what}: {reason}")]
    Render {
        /// Which figure.
        what: &'static str,
        /// Why.
        reason: String,
    },
}

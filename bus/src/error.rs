//! The bus's one error type.

/// Everything that can go wrong on the bus. iceoryx2's own errors are kept as text: their types
/// differ per call and none of them is actionable beyond "which call failed, and why".
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The bus configuration is unusable.
    #[error("bus configuration: {0}")]
    Config(String),
    /// Creating the node, a service or a port failed.
    #[error("cannot {what}: {detail}")]
    Setup {
        /// What was being set up, e.g. "open service `swarm/run/frame`".
        what: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// Sending, receiving or waiting failed.
    #[error("{what} failed: {detail}")]
    Io {
        /// The operation.
        what: &'static str,
        /// iceoryx2's reason.
        detail: String,
    },
    /// A slice message longer than its topic allows.
    #[error("topic `{topic}` carries at most {max} entries, {len} requested")]
    TooLong {
        /// Topic name.
        topic: &'static str,
        /// Requested entries.
        len: usize,
        /// Allowed entries.
        max: usize,
    },
    /// A file or directory of the run was refused (planted, a link, another user's) or could
    /// not be made.
    #[error("cannot use `{path}`: {source}")]
    RunFile {
        /// The file or directory.
        path: String,
        /// Why.
        source: crate::run_files::RunFileError,
    },
    /// Removing a run's leftovers failed.
    #[error("cleaning up {path}: {source}")]
    Cleanup {
        /// What was being removed.
        path: String,
        /// Why not.
        source: std::io::Error,
    },
}

pub(crate) fn setup_err(what: impl Into<String>, detail: impl std::fmt::Debug) -> BusError {
    BusError::Setup {
        what: what.into(),
        detail: format!("{detail:?}"),
    }
}

pub(crate) fn io_err(what: &'static str, detail: impl std::fmt::Debug) -> BusError {
    BusError::Io {
        what,
        detail: format!("{detail:?}"),
    }
}

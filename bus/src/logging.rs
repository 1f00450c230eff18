//! One logging setup for every process of a run: `tracing` to stderr, filtered by `RUST_LOG`,
//! with iceoryx2's own log routed through it (its `tracing` feature) at a matching level.

use tracing_subscriber::EnvFilter;

/// The default filter of the many child processes: warnings, but iceoryx2's own only from
/// errors up. iceoryx2 warns (with a dump of its port state) about races a restart makes on
/// purpose, e.g. a connection to the dead predecessor's port that the sweep removes meanwhile;
/// `RUST_LOG` brings them back.
pub const CHILD_DEFAULT: &str = "warn,iceoryx2_bb_loggers=error";

/// Installs the process's log subscriber. `default` is the filter when `RUST_LOG` is unset,
/// e.g. `"info"` for the orchestrator and `"warn"` for the many children. Calling it twice is
/// harmless (the second call does nothing).
pub fn init(default: &str) {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default));
    // iceoryx2 filters before tracing sees anything; let everything through that tracing may
    // want, and leave the decision to the filter above.
    let level = match filter.max_level_hint() {
        Some(l) if l >= tracing::level_filters::LevelFilter::TRACE => {
            iceoryx2::prelude::LogLevel::Trace
        }
        Some(l) if l >= tracing::level_filters::LevelFilter::DEBUG => {
            iceoryx2::prelude::LogLevel::Debug
        }
        Some(l) if l >= tracing::level_filters::LevelFilter::INFO => {
            iceoryx2::prelude::LogLevel::Info
        }
        Some(l) if l >= tracing::level_filters::LevelFilter::WARN => {
            iceoryx2::prelude::LogLevel::Warn
        }
        _ => iceoryx2::prelude::LogLevel::Error,
    };
    iceoryx2::prelude::set_log_level(level);
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

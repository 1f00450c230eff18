//! One logging setup for every process of a run: `tracing` to stderr, filtered by `RUST_LOG`,
//! with iceoryx2's own log routed through it (its `tracing` feature) at a matching level.

use tracing_subscriber::layer::{Layer, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Registry};

/// The default filter of the many child processes: warnings, but iceoryx2's own only from
/// errors up. iceoryx2 warns (with a dump of its port state) about races a restart makes on
/// purpose, e.g. a connection to the dead predecessor's port that the sweep removes meanwhile;
/// `RUST_LOG` brings them back.
pub const CHILD_DEFAULT: &str = "warn,iceoryx2_bb_loggers=error";

/// Installs the process's log subscriber. `default` is the filter when `RUST_LOG` is unset,
/// e.g. `"info"` for the orchestrator and `"warn"` for the many children. Calling it twice is
/// harmless (the second call does nothing).
pub fn init(default: &str) {
    init_with(default, tracing_subscriber::layer::Identity::new());
}

/// Like [`init`], with one more layer beside the log output that sees events by its own filter
/// (the bridge counts the peers Zenoh refused this way).
pub fn init_with<L>(default: &str, extra: L)
where
    L: Layer<Registry> + Send + Sync + 'static,
{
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
    let output = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_filter(filter);
    let _ = tracing_subscriber::registry()
        .with(extra)
        .with(output)
        .try_init();
}

//! Counting the peers the run's session refused.
//!
//! Zenoh refuses a peer without the run's secret inside its transport handshake and says so
//! only in its own log (a `debug` event of its transport's accept path naming the user/password
//! extension); no API reports it. [`layer`] is a `tracing` layer, installed next to the
//! process's log output, that counts those events, whatever the log filter prints.

use std::sync::atomic::{AtomicU64, Ordering};

use tracing::field::{Field, Visit};
use tracing_subscriber::filter::{Targets, filter_fn};
use tracing_subscriber::layer::{Context, Layer};

static REFUSED: AtomicU64 = AtomicU64::new(0);

/// Peers refused by this process's Zenoh sessions so far.
pub fn refused() -> u64 {
    REFUSED.load(Ordering::Relaxed)
}

/// Where Zenoh logs a handshake that failed on the accepting side.
const ACCEPT_TARGET: &str = "zenoh_transport::unicast::establishment::accept";

struct Count;

struct Message(bool);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let text = format!("{value:?}");
            // The user/password extension failed: a wrong password, an unknown user, or no
            // credentials at all.
            self.0 |= text.contains("UsrPwd");
        }
    }
}

impl<S: tracing::Subscriber> Layer<S> for Count {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: Context<'_, S>) {
        let mut message = Message(false);
        event.record(&mut message);
        if message.0 {
            REFUSED.fetch_add(1, Ordering::Relaxed);
            tracing::warn!("a peer without the run's secret (or with an unknown name) was refused");
        }
    }
}

/// The counting layer, with its own filter: it sees Zenoh's accept-path debug events and
/// nothing else.
pub fn layer<S>() -> impl Layer<S> + Send + Sync + 'static
where
    S: tracing::Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
{
    Count
        .with_filter(Targets::new().with_target(ACCEPT_TARGET, tracing::Level::DEBUG))
        .with_filter(filter_fn(|m| m.is_event()))
}

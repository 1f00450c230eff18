//! Checking received samples: nothing from shared memory is trusted until it passes.
//!
//! Another process wrote every byte a receiver reads, and that process may be buggy, stale (an
//! older build) or dying mid-write. A sample that fails its check is dropped and counted by
//! reason; the receiver keeps running on the last good state.

use std::cell::Cell;
use std::fmt;

/// Bounds a receiver checks samples against; they come from the run's bus sizing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Robots in this run.
    pub robots: u32,
}

/// Why a sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// Unknown wire layout version.
    Schema {
        /// The version the sample carried.
        got: u32,
    },
    /// A NaN or infinite number.
    NonFinite {
        /// Which field.
        field: &'static str,
    },
    /// An index, count or value outside its range.
    OutOfRange {
        /// Which field.
        field: &'static str,
    },
    /// A sample from an older epoch or tick than one already accepted.
    Stale {
        /// Which field.
        field: &'static str,
    },
    /// A sample stamped with an epoch or tick far beyond the newest tick the receiver has
    /// seen: the run cannot have got there, and adopting it would hide every real sample
    /// that follows.
    Ahead {
        /// Which field.
        field: &'static str,
    },
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rejection::Schema { got } => write!(f, "unknown schema version {got}"),
            Rejection::NonFinite { field } => write!(f, "field `{field}` is not a finite number"),
            Rejection::OutOfRange { field } => write!(f, "field `{field}` is out of range"),
            Rejection::Stale { field } => write!(f, "field `{field}` is older than accepted data"),
            Rejection::Ahead { field } => {
                write!(f, "field `{field}` is far beyond the run's current tick")
            }
        }
    }
}

/// A type whose received values can be checked.
pub trait Validate {
    /// `Ok` if the value is safe to act on.
    fn validate(&self, limits: &Limits) -> Result<(), Rejection>;
}

/// `value` is finite.
pub fn check_finite(field: &'static str, value: f64) -> Result<(), Rejection> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Rejection::NonFinite { field })
    }
}

/// `value` is a probability or a normalised quantity in `[0, 1]`.
pub fn check_unit(field: &'static str, value: f64) -> Result<(), Rejection> {
    check_finite(field, value)?;
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(Rejection::OutOfRange { field })
    }
}

/// `value < len`.
pub fn check_index(field: &'static str, value: u32, len: usize) -> Result<(), Rejection> {
    if (value as usize) < len {
        Ok(())
    } else {
        Err(Rejection::OutOfRange { field })
    }
}

/// How far beyond the newest tick a receiver has seen a sample's tick or epoch may lie. The
/// Analyzer plans at most once per tick (one more epoch per restart), and a receiver lags the
/// clock by a tick or two (by more only while stopped, when it is counted lost): a real
/// sample stays far inside this.
pub const FAR_AHEAD: u64 = 1_000;

/// `value` (a tick or an epoch) is not far beyond `newest`, the newest tick the receiver has
/// seen ([`FAR_AHEAD`]).
pub fn check_not_ahead(field: &'static str, value: u64, newest: u64) -> Result<(), Rejection> {
    if value <= newest.saturating_add(FAR_AHEAD) {
        Ok(())
    } else {
        Err(Rejection::Ahead { field })
    }
}

/// What one receiving port saw go wrong. Cells, because ports are used through `&self` while a
/// wait set borrows them.
#[derive(Debug, Default)]
pub struct ReceiveStats {
    accepted: Cell<u64>,
    rejected: Cell<u64>,
    dropped: Cell<u64>,
    last_rejection: Cell<Option<Rejection>>,
}

impl ReceiveStats {
    /// Samples that passed validation.
    pub fn accepted(&self) -> u64 {
        self.accepted.get()
    }
    /// Samples that failed validation.
    pub fn rejected(&self) -> u64 {
        self.rejected.get()
    }
    /// Samples known lost: gaps in a sender's sequence numbers (overflow of a full queue).
    pub fn dropped(&self) -> u64 {
        self.dropped.get()
    }
    /// The most recent reason a sample was rejected.
    pub fn last_rejection(&self) -> Option<Rejection> {
        self.last_rejection.get()
    }
    pub(crate) fn accept(&self) {
        self.accepted.set(self.accepted.get() + 1);
    }
    pub(crate) fn reject(&self, why: Rejection) {
        self.rejected.set(self.rejected.get() + 1);
        self.last_rejection.set(Some(why));
    }
    pub(crate) fn add_dropped(&self, n: u64) {
        self.dropped.set(self.dropped.get() + n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tick_or_epoch_far_ahead_is_rejected_and_a_near_one_taken() {
        assert_eq!(check_not_ahead("t", 0, 0), Ok(()));
        assert_eq!(check_not_ahead("t", FAR_AHEAD + 5, 5), Ok(()));
        assert_eq!(
            check_not_ahead("t", FAR_AHEAD + 6, 5),
            Err(Rejection::Ahead { field: "t" })
        );
        assert_eq!(
            check_not_ahead("t", u64::MAX, 7),
            Err(Rejection::Ahead { field: "t" })
        );
        // No overflow near the top of the range.
        assert_eq!(check_not_ahead("t", u64::MAX, u64::MAX - 1), Ok(()));
        let why = Rejection::Ahead {
            field: "assignment.epoch",
        }
        .to_string();
        assert!(
            why.contains("assignment.epoch") && why.contains("far beyond"),
            "{why}"
        );
    }
}

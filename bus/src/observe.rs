//! Messages for the observers of a run (the recorder, the live view): the world's truth per
//! tick, which no process of the swarm needs, and the recorder's answer to every frame.
//!
//! Like every message they are `#[repr(C)]` and [`ZeroCopySend`]; the orchestrator publishes
//! the truth only when someone records or watches, so a plain run pays nothing for them.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::messages::{Meta, Point};
use crate::validate::{Limits, Rejection, Validate, check_finite, check_index, check_unit};

/// Fires one truth sample carries; beyond it the burning fires with the lowest ids are kept.
pub const MAX_TRUTH_FIRES: usize = 256;

/// Header of the world's truth at the start of a tick (the state its frame was sensed from);
/// the slice holds every burning fire. Robots' bodies are in the frame of the same tick.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct TruthHeader {
    /// Stamp.
    pub meta: Meta,
    /// The tick whose frame this state was sensed for.
    pub tick: u64,
    /// Epoch of the assignment in force when the frame went out (0 = none).
    pub epoch: u64,
    /// Damage so far.
    pub damage: f64,
    /// Damage so far of the baseline world (same seed, nobody suppresses).
    pub baseline_damage: f64,
    /// Fires burning (may exceed the slice's length, see [`MAX_TRUTH_FIRES`]).
    pub burning: u32,
    /// Robots active (alive, battery left).
    pub active_robots: u32,
}

/// One burning fire as it is, not as a robot sees it.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct FireTruth {
    /// Fire id (stable, never reused).
    pub id: u32,
    /// Index into the scenario's fire types.
    pub fire_type: u32,
    /// Centre, metres.
    pub position: Point,
    /// Intensity in [0, 1].
    pub intensity: f32,
    /// Radius of the burning area, metres.
    pub radius: f32,
}

/// [`crate::Meta::sender`] of the recorder.
pub const SENDER_RECORDER: u32 = 0xFFFF_0004;

/// [`RecorderStatus::flags`]: the recorder's ports are up (its hello; `tick` means nothing
/// yet, `live_port` is set).
pub const RECORDER_HELLO: u32 = 1;
/// [`RecorderStatus::flags`]: the recorder has closed its file and stopped its live view;
/// the counts are final.
pub const RECORDER_FINAL: u32 = 2;
/// [`RecorderStatus::flags`]: the file could not be written to the end.
pub const RECORDER_FAILED: u32 = 4;

/// The recorder's answer to every frame (it has taken every sample up to that frame out of
/// shared memory), and, with [`RECORDER_FINAL`], its account of the run.
#[repr(C)]
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    ZeroCopySend,
    Pod,
    Zeroable,
    Serialize,
    Deserialize,
    JsonSchema,
)]
pub struct RecorderStatus {
    /// Stamp.
    pub meta: Meta,
    /// The newest frame's tick taken.
    pub tick: u64,
    /// Samples taken off the bus so far.
    pub taken: u64,
    /// Samples the recorder's ports rejected so far.
    pub rejected: u64,
    /// Samples the recorder saw missing (sequence gaps: queue overflow) so far.
    pub dropped: u64,
    /// Messages written to the file (final).
    pub written: u64,
    /// Size of the file, bytes (final).
    pub bytes: u64,
    /// Messages handed to the live view.
    pub live_sent: u64,
    /// Messages the live view dropped because it was behind (it never blocks the run).
    pub live_dropped: u64,
    /// Live view clients that connected.
    pub live_clients: u32,
    /// Port the live view listens on (0 = none).
    pub live_port: u32,
    /// `RECORDER_*`.
    pub flags: u32,
    /// Unused, keeps the layout 8-byte aligned.
    pub reserved: u32,
}

impl Validate for TruthHeader {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        check_finite("truth.damage", self.damage)?;
        check_finite("truth.baseline_damage", self.baseline_damage)?;
        check_index(
            "truth.active_robots",
            self.active_robots,
            limits.robots as usize + 1,
        )
    }
}

impl Validate for FireTruth {
    fn validate(&self, _limits: &Limits) -> Result<(), Rejection> {
        check_finite("fire_truth.position", self.position.x as f64)?;
        check_finite("fire_truth.position", self.position.y as f64)?;
        check_unit("fire_truth.intensity", self.intensity as f64)?;
        check_finite("fire_truth.radius", self.radius as f64)
    }
}

impl Validate for RecorderStatus {
    fn validate(&self, limits: &Limits) -> Result<(), Rejection> {
        self.meta.validate(limits)?;
        if self.flags & !(RECORDER_HELLO | RECORDER_FINAL | RECORDER_FAILED) != 0 {
            return Err(Rejection::OutOfRange {
                field: "recorder.flags",
            });
        }
        if self.live_port > u16::MAX as u32 {
            return Err(Rejection::OutOfRange {
                field: "recorder.live_port",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::SCHEMA_VERSION;

    fn stamped() -> Meta {
        Meta {
            schema: SCHEMA_VERSION,
            ..Default::default()
        }
    }

    #[test]
    fn truth_and_status_are_checked() {
        let limits = Limits { robots: 4 };
        let mut truth = TruthHeader {
            meta: stamped(),
            active_robots: 4,
            ..Default::default()
        };
        assert_eq!(truth.validate(&limits), Ok(()));
        truth.damage = f64::NAN;
        assert!(truth.validate(&limits).is_err());
        let fire = FireTruth {
            intensity: 1.5,
            ..Default::default()
        };
        assert!(fire.validate(&limits).is_err());
        let mut status = RecorderStatus {
            meta: stamped(),
            flags: RECORDER_FINAL,
            live_port: 8765,
            ..Default::default()
        };
        assert_eq!(status.validate(&limits), Ok(()));
        status.flags = 8;
        assert!(status.validate(&limits).is_err());
    }
}

//! Fires: intensity in `[0, 1]` growing by a noisy logistic law, knocked down by suppression.

use nav::Point;
use rand::RngExt;
use rand_distr::StandardNormal;

use super::streams::{Purpose, stream};
use crate::scenario::FireType;

/// One fire (a threat). Ids are given out in order of appearance and never reused, so
/// `World::fires()[id]` is fire `id`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Fire {
    /// Stable id.
    pub id: u32,
    /// Index into the scenario's fire types.
    pub fire_type: usize,
    /// Centre, metres.
    pub position: Point,
    /// Current radius, metres: the type's radius × √intensity (0 once out).
    pub radius: f64,
    /// Danger `q` of its type.
    pub danger: f64,
    /// Intensity in `[0, 1]` (0 once out).
    pub intensity: f64,
    /// The tick at whose start it was first present.
    pub appeared_tick: u32,
    /// The first tick at whose start it was out; `None` while burning.
    pub removed_tick: Option<u32>,
}

impl Fire {
    /// Whether it still burns.
    pub fn is_burning(&self) -> bool {
        self.removed_tick.is_none()
    }

    /// Sets the intensity and the radius that goes with it.
    pub(crate) fn set_intensity(&mut self, intensity: f64, ty: &FireType) {
        self.intensity = intensity;
        self.radius = radius_at(ty, intensity);
    }

    /// Puts the fire out as of tick `tick`.
    pub(crate) fn put_out(&mut self, tick: u32) {
        self.intensity = 0.0;
        self.radius = 0.0;
        self.removed_tick = Some(tick);
    }
}

/// Radius of a fire of type `ty` at `intensity`: burning area proportional to intensity.
pub fn radius_at(ty: &FireType, intensity: f64) -> f64 {
    ty.radius * intensity.max(0.0).sqrt()
}

/// This tick's logistic growth rate of fire `fire`: the type's rate plus Gaussian noise drawn
/// from the fire's own stream, independent of anything robots do. Clamped to `[-1, 1]` so that
/// `grow` is monotone in intensity: a fire that was knocked down never overtakes its
/// untouched twin in the baseline, hence damage ≤ baseline tick by tick.
pub fn growth_rate(seed: u64, fire: u32, tick: u32, ty: &FireType) -> f64 {
    let z: f64 = if ty.growth_noise > 0.0 {
        stream(seed, Purpose::Growth, u64::from(fire), u64::from(tick)).sample(StandardNormal)
    } else {
        0.0
    };
    (ty.growth + ty.growth_noise * z).clamp(-1.0, 1.0)
}

/// One tick of logistic growth at rate `g`: `I + g·I·(1 − I)`, kept in `[0, 1]`.
pub fn grow(intensity: f64, g: f64) -> f64 {
    (intensity + g * intensity * (1.0 - intensity)).clamp(0.0, 1.0)
}

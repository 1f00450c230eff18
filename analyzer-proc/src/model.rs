//! The allocation model's formulas (the crate docs state them) as pure functions of what is
//! known: the Analyzer builds its planning problem with them, and a CBBA robot scores its
//! bids with the very same code from what it knows itself.

use bus::MAX_SEEN_FIRES;
use nav::{Point, Segment, distance, segment_distance};

use crate::analyzer::{Assessment, Ineligible};
use crate::config::{AnalyzerConfig, EffectModel, GoalValue};
use crate::estimate::mean_logistic;

/// What the model uses of a robot kind, in f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kind {
    /// Top speed, metres per second.
    pub speed: f64,
    /// Sensing range, metres.
    pub sensor_range: f64,
    /// Suppression range from a fire's edge, metres.
    pub suppress_range: f64,
    /// Battery capacity `B`.
    pub capacity: f64,
    /// Energy per metre driven, `δ_m`.
    pub drain_per_metre: f64,
    /// Energy per tick of suppression, `δ_s`.
    pub drain_per_suppress: f64,
}

impl Kind {
    /// The kind as the map describes it.
    pub fn from_map(kind: &bus::RobotKind) -> Self {
        Self {
            speed: f64::from(kind.speed_limit),
            sensor_range: f64::from(kind.sensor_range),
            suppress_range: f64::from(kind.suppress_range),
            capacity: f64::from(kind.battery_capacity),
            drain_per_metre: f64::from(kind.drain_per_metre),
            drain_per_suppress: f64::from(kind.drain_per_suppress),
        }
    }
}

/// The planning horizon `H` in ticks: the configured one, or the time the slowest kind needs
/// to drive twice the arena's half perimeter, `⌈2 (width + height) / (v_min · dt)⌉`.
pub fn horizon_ticks(
    config: &AnalyzerConfig,
    kinds: &[Kind],
    width: f64,
    height: f64,
    dt: f64,
) -> f64 {
    match config.horizon_ticks {
        Some(h) => h as f64,
        None => {
            let slowest = kinds
                .iter()
                .map(|k| k.speed)
                .filter(|&s| s > 0.0)
                .fold(f64::INFINITY, f64::min);
            if slowest.is_finite() {
                (2.0 * (width + height) / (slowest * dt)).ceil().max(1.0)
            } else {
                1000.0
            }
        }
    }
}

/// Successes per tick a threat at `intensity` growing at `growth` needs to be put out within
/// the horizon: `r = (ĝ·m(I) + (I − I_out)⁺ / H) / step`, `m(I) = max_{I' ≤ I} I'(1 − I')`
/// (`I(1 − I)` below ½, ¼ above): on its way down from above ½ the fire passes ½, where it
/// grows fastest, and a crew that only held it at its current intensity would stall there.
pub fn required_rate(config: &AnalyzerConfig, horizon: f64, intensity: f64, growth: f64) -> f64 {
    let s = config.suppression;
    let i = intensity;
    let steepest = if i >= 0.5 { 0.25 } else { i * (1.0 - i) };
    let hold = (growth * steepest).max(0.0);
    let finish = (i - s.out_below).max(0.0) / horizon;
    (hold + finish) / s.step
}

/// The value `w_j` of one of the `shares` goals of a threat of danger `danger` at
/// `intensity`, growing at `growth`; `occurrence` is its type's `P_k` (used by
/// [`GoalValue::Paper`] only).
pub fn goal_value(
    config: &AnalyzerConfig,
    horizon: f64,
    danger: f64,
    intensity: f64,
    growth: f64,
    occurrence: f64,
    shares: usize,
) -> f64 {
    let value = match config.goal_value {
        GoalValue::Damage => danger * mean_logistic(intensity, growth, horizon),
        GoalValue::Paper => occurrence * danger,
    };
    value / shares.max(1) as f64
}

/// What is known of one (robot, threat) pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    /// Remaining energy of the robot.
    pub battery: f64,
    /// Grid path length from the robot to the fire's centre, metres; `None`: no path.
    pub path_m: Option<f64>,
    /// The fire's radius, metres.
    pub radius: f64,
    /// Estimated quality `p̂` of the robot against the fire's type.
    pub quality: f64,
    /// Required successes per tick of one goal of the threat, `r_j` (the threat's rate
    /// divided by its goals).
    pub required_rate: f64,
}

/// The model's numbers for one (robot, threat) pair, or why it is ineligible. `horizon` is
/// `H` in ticks, `dt` the tick length.
pub fn assess(
    config: &AnalyzerConfig,
    kind: &Kind,
    horizon: f64,
    dt: f64,
    pair: &Pair,
) -> Result<Assessment, Ineligible> {
    let reserve = config.battery_reserve * kind.capacity;
    if pair.battery <= reserve {
        return Err(Ineligible::Depleted);
    }
    let path_m = pair.path_m.ok_or(Ineligible::Unreachable)?;
    let drive_m = (path_m - pair.radius - kind.suppress_range).max(0.0);
    let travel_ticks = if drive_m <= 0.0 {
        0.0
    } else if kind.speed > 0.0 {
        drive_m / (kind.speed * dt)
    } else {
        return Err(Ineligible::BeyondHorizon);
    };
    if travel_ticks >= horizon {
        return Err(Ineligible::BeyondHorizon);
    }
    let trip = trip_energy(kind, drive_m);
    let battery_ticks = work_ticks(config, kind, pair.battery, trip)?;
    let work = (horizon - travel_ticks).min(battery_ticks);
    if work < 1.0 {
        return Err(Ineligible::Battery);
    }
    let performance = (work / horizon).clamp(0.0, 1.0);
    let quality = pair.quality;
    if quality <= 0.0 {
        return Err(Ineligible::NoChance);
    }
    let required_rate = pair.required_rate;
    let effect = match config.effect_model {
        EffectModel::RateShare => quality * performance / required_rate.max(1.0),
        EffectModel::Probability => quality * performance,
    }
    .clamp(0.0, 1.0);
    let cost = trip + kind.drain_per_suppress * work;
    Ok(Assessment {
        path_m,
        drive_m,
        travel_ticks,
        work_ticks: work,
        performance,
        quality,
        required_rate,
        effect,
        cost,
    })
}

/// Energy of driving `drive_m` metres for a robot of `kind`.
pub fn trip_energy(kind: &Kind, drive_m: f64) -> f64 {
    kind.drain_per_metre * drive_m
}

/// Ticks of work a robot of `kind` with `battery` can pay for after a trip of energy `trip`
/// (with the trip margin) and its reserve; [`Ineligible::Battery`] if it does not pay for the
/// trip.
pub fn work_ticks(
    config: &AnalyzerConfig,
    kind: &Kind,
    battery: f64,
    trip: f64,
) -> Result<f64, Ineligible> {
    let reserve = config.battery_reserve * kind.capacity;
    let spare = battery - reserve - (1.0 + config.trip_margin) * trip;
    if spare <= 0.0 {
        return Err(Ineligible::Battery);
    }
    Ok(if kind.drain_per_suppress > 0.0 {
        spare / kind.drain_per_suppress
    } else {
        f64::INFINITY
    })
}

/// With a full list of detections (`MAX_SEEN_FIRES`, the nearest kept), the distance of the
/// farthest one: fires beyond it may have been cut off the list, so their absence is no
/// evidence. `None` when the list was not full.
pub fn truncated_beyond(
    position: Point,
    detections: impl ExactSizeIterator<Item = Point>,
) -> Option<f64> {
    (detections.len() >= MAX_SEEN_FIRES).then(|| {
        detections
            .map(|d| distance(position, d))
            .fold(0.0, f64::max)
    })
}

/// A robot at `position` looked for a fire at `fire` and would have seen it: within `range`
/// (sensor range less the margin), not beyond a truncated detection list, and the sight line
/// clears every wall by `sight_margin`. If it did not report the fire, that is evidence the
/// fire is out.
pub fn looked_for(
    position: Point,
    fire: Point,
    range: f64,
    truncated_beyond: Option<f64>,
    walls: &[Segment],
    sight_margin: f64,
) -> bool {
    let d = distance(position, fire);
    let in_range = d <= range;
    let not_truncated = truncated_beyond.is_none_or(|far| d < far - 1e-3);
    let in_sight = walls
        .iter()
        .all(|w| segment_distance(position, fire, w.a, w.b) > sight_margin);
    in_range && not_truncated && in_sight
}

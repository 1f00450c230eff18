//! The Analyzer's settings: what it is told about the scenario (fire types, robot types and
//! their priors, the suppression model, the planning settings) and its tuning.
//!
//! The orchestrator writes it as a JSON file for the process ([`AnalyzerConfig::from_json`]);
//! unknown fields are refused so that a misspelt setting never silently falls back to its
//! default. Every error names the field as a path like `robot_types[2].prior[1]`.

use serde::{Deserialize, Serialize};

/// Objective of the allocation (`docs/MODEL.md`), as the problem carries it to the planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// `W = Σ_j w_j (1 − Π_i (1 − e_ij))`: robots attack a goal independently.
    #[default]
    Saturating,
    /// `W = Σ_j w_j min(1, Σ_i e_ij)`: the paper's eq. 6–7, capped.
    Additive,
}

/// How the effect `e_ij` of a robot on a goal is read (see the crate docs for the formulas).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EffectModel {
    /// `e_ij = p̂ · x̄_ij / max(1, r_j)`: the share of the goal's required knock-down rate the
    /// robot supplies over the horizon. Needed when one robot cannot beat a fire alone.
    #[default]
    RateShare,
    /// `e_ij = p̂ · x̄_ij`: `docs/MODEL.md` read literally (one robot's removal probability).
    Probability,
}

/// How the value `w_j` of a goal is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalValue {
    /// `w_j = q_k · Ī_j / G`: danger times the mean intensity the threat would have over the
    /// horizon if nobody suppressed it (the damage per tick at stake).
    #[default]
    Damage,
    /// `w_j = P_k · q_k / G`: `docs/MODEL.md`'s reading of the paper's eq. 5–6.
    Paper,
}

/// One fire (threat) type, indexed as in the scenario and in `FireSeen::fire_type`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FireTypeConfig {
    /// Name (unique).
    pub name: String,
    /// Danger `q_k` in (0, 1]: damage per tick at full intensity.
    pub danger: f64,
    /// Robots that can work one fire of this type at once (the goal capacity `u_j`); `None`:
    /// no limit.
    #[serde(default)]
    pub crews: Option<u32>,
    /// Prior belief about the logistic growth rate per tick, in [−1, 1]; the Analyzer learns
    /// the rate from observed intensities. Default 0 (no belief).
    #[serde(default)]
    pub growth: f64,
}

/// One robot type, indexed as in the scenario and in `WorldMap::kinds`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotTypeConfig {
    /// Name (unique).
    pub name: String,
    /// Prior success probability of one suppression attempt, per fire type, in [0, 1].
    pub prior: Vec<f64>,
}

/// The suppression model the Analyzer assumes (the world's `[suppression]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuppressionConfig {
    /// Intensity one successful attempt removes, in (0, 1].
    pub step: f64,
    /// A fire at or below this intensity is out, in [0, 1).
    pub out_below: f64,
}

/// Occupancy grid settings for the distance fields; the defaults are robot-proc's controller
/// defaults, so the Analyzer measures the paths the robots drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridConfig {
    /// Cell edge, metres.
    pub cell_size: f64,
    /// Distance kept from walls beyond the robot radius, metres (≥ cell_size/√2).
    pub margin: f64,
    /// How far a point inside an inflated wall may be moved to a free cell, metres.
    pub max_snap: f64,
    /// One grid (and one distance field per fire) per distinct robot radius. Default false:
    /// one grid for the largest radius serves every kind (a path clear for the largest robot
    /// is clear for all; lengths differ by the clearance difference, centimetres), which costs
    /// one field per fire instead of one per radius. Turn it on for passages only small robots
    /// fit through.
    pub per_radius: bool,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            cell_size: 1.0,
            margin: 0.75,
            max_snap: 3.0,
            per_radius: false,
        }
    }
}

/// Everything the Analyzer is configured with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalyzerConfig {
    /// Ticks between planning epochs when nothing changes (≥ 1).
    pub epoch_ticks: u64,
    /// Budget `C_des` on the total cost of an assignment (energy units over the horizon).
    #[serde(default)]
    pub budget: Option<f64>,
    /// Objective the planner maximises.
    #[serde(default)]
    pub objective: Objective,
    /// Fire types (at most `bus::MAX_FIRE_TYPES`).
    pub fire_types: Vec<FireTypeConfig>,
    /// Robot types (at most `bus::MAX_ROBOT_TYPES`).
    pub robot_types: Vec<RobotTypeConfig>,
    /// The world's suppression model.
    pub suppression: SuppressionConfig,
    /// Pseudo-count `s` of the quality prior: `Beta(s·prior, s·(1 − prior))`. Default 10.
    #[serde(default = "defaults::prior_strength")]
    pub prior_strength: f64,
    /// Goals per threat `G` (the paper allows several); its crews and value are shared among
    /// them. Default 1; capped per threat at its crews so that no goal has capacity 0.
    #[serde(default = "defaults::goals_per_threat")]
    pub goals_per_threat: u32,
    /// Planning horizon `H` in ticks; `None`: the time the slowest robot needs to drive twice
    /// the arena's half perimeter, `⌈2 (width + height) / (v_min · dt)⌉`.
    #[serde(default)]
    pub horizon_ticks: Option<u64>,
    /// How `e_ij` is read. Default `rate_share`.
    #[serde(default)]
    pub effect_model: EffectModel,
    /// How `w_j` is read. Default `damage`.
    #[serde(default)]
    pub goal_value: GoalValue,
    /// Use a per-robot quality estimate (shrunk to its type's) instead of the type's. Default
    /// false: robots of one type share hardware.
    #[serde(default)]
    pub per_robot_quality: bool,
    /// Pseudo-count with which a robot's own estimate is shrunk to its type's. Default 20.
    #[serde(default = "defaults::robot_prior_strength")]
    pub robot_prior_strength: f64,
    /// A robot not heard for this many consecutive ticks is dropped from the RobotList (it
    /// rejoins when heard again). Default 5.
    #[serde(default = "defaults::missed_ticks")]
    pub missed_ticks: u64,
    /// A fire is declared out when a robot closer than `sensor_range − sensor_margin` to its
    /// centre, with clear sight, does not report it. Metres; default 0.5.
    #[serde(default = "defaults::sensor_margin")]
    pub sensor_margin: f64,
    /// Clear sight means the sight line passes every wall by at least this much, metres;
    /// default 0.05 (the bus carries positions as f32).
    #[serde(default = "defaults::sight_margin")]
    pub sight_margin: f64,
    /// Energy a robot must keep, as a fraction of its capacity (robot-proc's controller stops
    /// at 0.02). Default 0.02.
    #[serde(default = "defaults::battery_reserve")]
    pub battery_reserve: f64,
    /// Safety factor on the trip energy for the eligibility check (path estimates and detours
    /// around other robots). Default 0.1, i.e. 10 % extra.
    #[serde(default = "defaults::trip_margin")]
    pub trip_margin: f64,
    /// Weight of the growth prior, in ticks of observation at intensity ½. Default 50.
    #[serde(default = "defaults::growth_prior_ticks")]
    pub growth_prior_ticks: f64,
    /// Grid for the distance fields.
    #[serde(default)]
    pub grid: GridConfig,
}

mod defaults {
    pub(super) fn prior_strength() -> f64 {
        10.0
    }
    pub(super) fn goals_per_threat() -> u32 {
        1
    }
    pub(super) fn robot_prior_strength() -> f64 {
        20.0
    }
    pub(super) fn missed_ticks() -> u64 {
        5
    }
    pub(super) fn sensor_margin() -> f64 {
        0.5
    }
    pub(super) fn sight_margin() -> f64 {
        0.05
    }
    pub(super) fn battery_reserve() -> f64 {
        0.02
    }
    pub(super) fn trip_margin() -> f64 {
        0.1
    }
    pub(super) fn growth_prior_ticks() -> f64 {
        50.0
    }
}

/// A setting that cannot be used. Displays as ``ORIGIN: field `PATH`: REASON``.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    /// The text is not a valid configuration (syntax, a missing or unknown field, a wrong
    /// type); serde_json's message names the field and the line.
    #[error("{origin}: {reason}")]
    Parse {
        /// The file (or a name for text).
        origin: String,
        /// serde_json's message.
        reason: String,
    },
    /// A value is out of range.
    #[error("{origin}: field `{field}`: {reason}")]
    Field {
        /// The file (or a name for text); empty when validated in memory.
        origin: String,
        /// Path of the field, like `fire_types[1].danger`.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

impl ConfigError {
    /// The field path, for range errors.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Field { field, .. } => Some(field),
            Self::Parse { .. } => None,
        }
    }

    fn with_origin(self, origin: &str) -> Self {
        match self {
            Self::Field { field, reason, .. } => Self::Field {
                origin: origin.to_owned(),
                field,
                reason,
            },
            parse @ Self::Parse { .. } => parse,
        }
    }
}

fn field_err(field: impl Into<String>, reason: impl Into<String>) -> ConfigError {
    ConfigError::Field {
        origin: "config".to_owned(),
        field: field.into(),
        reason: reason.into(),
    }
}

fn check_range(field: &str, value: f64, ok: bool, range: &str) -> Result<(), ConfigError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(field_err(field, format!("{value} is not in {range}")))
    }
}

impl AnalyzerConfig {
    /// Parses and validates JSON text; `origin` names it in errors (a file path).
    pub fn from_json(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let config: Self = serde_json::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_owned(),
            reason: e.to_string(),
        })?;
        config.validate().map_err(|e| e.with_origin(origin))?;
        Ok(config)
    }

    /// Checks every value; the error names the first bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.epoch_ticks == 0 {
            return Err(field_err("epoch_ticks", "must be at least 1"));
        }
        if let Some(b) = self.budget {
            check_range("budget", b, b >= 0.0, "[0, ∞)")?;
        }
        let n_fire = self.fire_types.len();
        if n_fire == 0 || n_fire > bus::MAX_FIRE_TYPES {
            return Err(field_err(
                "fire_types",
                format!(
                    "{n_fire} fire types; 1 to {} are allowed",
                    bus::MAX_FIRE_TYPES
                ),
            ));
        }
        for (k, ft) in self.fire_types.iter().enumerate() {
            let at = |f: &str| format!("fire_types[{k}].{f}");
            if ft.name.is_empty() || self.fire_types[..k].iter().any(|o| o.name == ft.name) {
                return Err(field_err(
                    at("name"),
                    format!("`{}` is empty or used twice", ft.name),
                ));
            }
            check_range(
                &at("danger"),
                ft.danger,
                ft.danger > 0.0 && ft.danger <= 1.0,
                "(0, 1]",
            )?;
            if ft.crews == Some(0) {
                return Err(field_err(
                    at("crews"),
                    "must be at least 1 (omit it for no limit)",
                ));
            }
            check_range(
                &at("growth"),
                ft.growth,
                (-1.0..=1.0).contains(&ft.growth),
                "[-1, 1]",
            )?;
        }
        let n_robot = self.robot_types.len();
        if n_robot == 0 || n_robot > bus::MAX_ROBOT_TYPES {
            return Err(field_err(
                "robot_types",
                format!(
                    "{n_robot} robot types; 1 to {} are allowed",
                    bus::MAX_ROBOT_TYPES
                ),
            ));
        }
        for (t, rt) in self.robot_types.iter().enumerate() {
            if rt.name.is_empty() || self.robot_types[..t].iter().any(|o| o.name == rt.name) {
                return Err(field_err(
                    format!("robot_types[{t}].name"),
                    format!("`{}` is empty or used twice", rt.name),
                ));
            }
            if rt.prior.len() != n_fire {
                return Err(field_err(
                    format!("robot_types[{t}].prior"),
                    format!("{} entries for {n_fire} fire types", rt.prior.len()),
                ));
            }
            for (k, &p) in rt.prior.iter().enumerate() {
                check_range(
                    &format!("robot_types[{t}].prior[{k}]"),
                    p,
                    (0.0..=1.0).contains(&p),
                    "[0, 1]",
                )?;
            }
        }
        let s = self.suppression;
        check_range(
            "suppression.step",
            s.step,
            s.step > 0.0 && s.step <= 1.0,
            "(0, 1]",
        )?;
        check_range(
            "suppression.out_below",
            s.out_below,
            (0.0..1.0).contains(&s.out_below),
            "[0, 1)",
        )?;
        let positive = [
            ("prior_strength", self.prior_strength),
            ("robot_prior_strength", self.robot_prior_strength),
            ("growth_prior_ticks", self.growth_prior_ticks),
        ];
        for (field, v) in positive {
            check_range(field, v, v > 0.0, "(0, ∞)")?;
        }
        let non_negative = [
            ("sensor_margin", self.sensor_margin),
            ("sight_margin", self.sight_margin),
            ("trip_margin", self.trip_margin),
        ];
        for (field, v) in non_negative {
            check_range(field, v, v >= 0.0, "[0, ∞)")?;
        }
        check_range(
            "battery_reserve",
            self.battery_reserve,
            (0.0..1.0).contains(&self.battery_reserve),
            "[0, 1)",
        )?;
        if self.goals_per_threat == 0 || self.goals_per_threat as usize > bus::MAX_GOALS {
            return Err(field_err(
                "goals_per_threat",
                format!("must be 1 to {}", bus::MAX_GOALS),
            ));
        }
        if self.horizon_ticks == Some(0) {
            return Err(field_err("horizon_ticks", "must be at least 1"));
        }
        if self.missed_ticks == 0 {
            return Err(field_err("missed_ticks", "must be at least 1"));
        }
        let g = self.grid;
        check_range("grid.cell_size", g.cell_size, g.cell_size > 0.0, "(0, ∞)")?;
        check_range(
            "grid.margin",
            g.margin,
            g.margin >= g.cell_size / std::f64::consts::SQRT_2,
            "[cell_size/√2, ∞)",
        )?;
        check_range("grid.max_snap", g.max_snap, g.max_snap >= 0.0, "[0, ∞)")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests;

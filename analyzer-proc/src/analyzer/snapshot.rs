//! The Analyzer's snapshot: the lists and the learning, so that a restarted Analyzer resumes
//! where the dead one saved (every epoch).
//!
//! Format (postcard, exact for every float): the version as a varint, read on its own first so
//! that a snapshot of another version is refused by its number, then [`Saved`]. Version 2 (this
//! one) saves each list as its type (RobotList, GoalList, QualityDegree, growth rates,
//! occurrence, cadence, reward window); version 1 saved one flat struct of their fields and is
//! refused. What the map gives (grids, distance fields) is not saved: [`Analyzer::restore`]
//! rebuilds it.

use serde::{Deserialize, Serialize};

use super::{Analyzer, AnalyzerError};
use crate::config::AnalyzerConfig;
use crate::estimate::{GrowthRates, Occurrence, QualityDegree};
use crate::goals::GoalList;
use crate::reward::RewardWindow;
use crate::robots::RobotList;
use bus::WorldMap;

/// The snapshot version this build writes and reads. Bump it with every change to what
/// [`Saved`] holds (the `snapshot_format_is_pinned` test fails until then).
pub(crate) const SNAPSHOT_VERSION: u32 = 2;

/// Everything a snapshot keeps, after the version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Saved {
    /// Dimensions of the configuration it was made under.
    robot_types: usize,
    fire_types: usize,
    goals_per_threat: u32,
    robots: RobotList,
    goals: GoalList,
    quality: QualityDegree,
    growth: GrowthRates,
    occurrence: Occurrence,
    cadence: super::Cadence,
    reward: RewardWindow,
    rejected: u64,
    unattributed_attempts: u64,
}

fn snapshot_err(reason: impl ToString) -> AnalyzerError {
    AnalyzerError::Snapshot(reason.to_string())
}

impl Analyzer {
    /// The lists and the learning, as postcard bytes (exact for every float). Distance fields
    /// are not stored: [`restore`](Self::restore) rebuilds them.
    pub fn snapshot(&self) -> Result<Vec<u8>, AnalyzerError> {
        let saved = Saved {
            robot_types: self.config.robot_types.len(),
            fire_types: self.config.fire_types.len(),
            goals_per_threat: self.config.goals_per_threat,
            robots: self.robots.clone(),
            goals: self.goals.clone(),
            quality: self.quality.clone(),
            growth: self.growth.clone(),
            occurrence: self.occurrence.clone(),
            cadence: self.cadence.clone(),
            reward: self.reward.clone(),
            rejected: self.rejected,
            unattributed_attempts: self.unattributed_attempts,
        };
        postcard::to_allocvec(&(SNAPSHOT_VERSION, saved)).map_err(snapshot_err)
    }

    /// An Analyzer that resumes from `bytes` (made by [`snapshot`](Self::snapshot) of this
    /// version under a configuration with the same robot types, fire types and goals per
    /// threat). A snapshot whose lists break their invariants is refused.
    pub fn restore(
        config: AnalyzerConfig,
        map: &WorldMap,
        bytes: &[u8],
    ) -> Result<Self, AnalyzerError> {
        let (version, rest) = postcard::take_from_bytes::<u32>(bytes).map_err(snapshot_err)?;
        if version != SNAPSHOT_VERSION {
            return Err(snapshot_err(format!(
                "version {version}, this build reads {SNAPSHOT_VERSION}"
            )));
        }
        let saved: Saved = postcard::from_bytes(rest).map_err(snapshot_err)?;
        let (robot_types, fire_types) = (config.robot_types.len(), config.fire_types.len());
        let fits = saved.robot_types == robot_types
            && saved.fire_types == fire_types
            && saved.goals_per_threat == config.goals_per_threat
            && saved.quality.dimensions() == (robot_types, fire_types)
            && saved.growth.len() == fire_types;
        if !fits {
            return Err(snapshot_err(format!(
                "made for {} robot types, {} fire types and {} goals per threat; the \
                 configuration has {robot_types}, {fire_types} and {}",
                saved.robot_types,
                saved.fire_types,
                saved.goals_per_threat,
                config.goals_per_threat
            )));
        }
        saved.robots.check(fire_types).map_err(snapshot_err)?;
        saved.goals.check(fire_types).map_err(snapshot_err)?;
        let mut analyzer = Self::new(config, map)?;
        for threat in saved.goals.threats() {
            analyzer.arena.add_fire(threat.fire, threat.position);
        }
        analyzer.robots = saved.robots;
        analyzer.goals = saved.goals;
        analyzer.quality = saved.quality;
        analyzer.growth = saved.growth;
        analyzer.occurrence = saved.occurrence;
        analyzer.cadence = saved.cadence;
        analyzer.reward = saved.reward;
        analyzer.rejected = saved.rejected;
        analyzer.unattributed_attempts = saved.unattributed_attempts;
        Ok(analyzer)
    }
}

#[cfg(test)]
mod tests;

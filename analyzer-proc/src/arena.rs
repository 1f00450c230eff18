//! The arena as the Analyzer measures it, from the world map: the robot kinds' figures, the
//! walls (for clear sight), the occupancy grids and one distance field per threat.
//!
//! None of it is saved in a snapshot: the map is sent again to a restarted Analyzer, and the
//! fields are rebuilt for the threats it restores.

use std::collections::BTreeMap;
use std::sync::Arc;

use bus::WorldMap;
use nav::{DistanceField, GridSpec, Map, OccupancyGrid, Point, Segment};

use crate::analyzer::AnalyzerError;
use crate::config::AnalyzerConfig;
use crate::model;
pub(crate) use crate::model::Kind;

/// The map's figures, the grids and the distance fields of the threats.
#[derive(Debug, Clone)]
pub(crate) struct Arena {
    /// Robots in the run (ids are `0..robots`).
    pub(crate) robots: u32,
    /// Tick length, seconds.
    pub(crate) dt: f64,
    /// The planning horizon `H`, ticks.
    pub(crate) horizon: f64,
    walls: Vec<Segment>,
    kinds: Vec<Kind>,
    /// One grid for the largest radius, or one per distinct radius; `kind_grid[kind]` indexes
    /// it.
    grids: Vec<Arc<OccupancyGrid>>,
    kind_grid: Vec<usize>,
    /// Per fire, one distance field per grid (`None`: the fire lies in a wall).
    fields: BTreeMap<u32, Vec<Option<DistanceField>>>,
}

/// The map's walls as segments, metres.
pub fn wall_segments(map: &WorldMap) -> Vec<Segment> {
    map.walls()
        .iter()
        .map(|w| Segment {
            a: Point::new(f64::from(w.a.x), f64::from(w.a.y)),
            b: Point::new(f64::from(w.b.x), f64::from(w.b.y)),
        })
        .collect()
}

fn map_err(field: impl Into<String>, reason: impl Into<String>) -> AnalyzerError {
    AnalyzerError::Map {
        field: field.into(),
        reason: reason.into(),
    }
}

impl Arena {
    /// Reads and checks `map` against `config` (kinds and fire types must match), and builds
    /// the occupancy grid for the largest robot radius (or one per radius with
    /// `grid.per_radius`).
    pub(crate) fn new(config: &AnalyzerConfig, map: &WorldMap) -> Result<Self, AnalyzerError> {
        if map.n_kinds as usize != config.robot_types.len() {
            return Err(map_err(
                "n_kinds",
                format!(
                    "{} robot kinds, the configuration has {} robot types",
                    map.n_kinds,
                    config.robot_types.len()
                ),
            ));
        }
        if map.n_fire_types as usize != config.fire_types.len() {
            return Err(map_err(
                "n_fire_types",
                format!(
                    "{} fire types, the configuration has {}",
                    map.n_fire_types,
                    config.fire_types.len()
                ),
            ));
        }
        let dt = f64::from(map.dt);
        if !(dt.is_finite() && dt > 0.0) {
            return Err(map_err("dt", format!("{dt} is not a positive tick length")));
        }
        let kinds = kinds(map)?;
        let walls = wall_segments(map);
        let arena = Map {
            width: f64::from(map.width),
            height: f64::from(map.height),
            obstacles: walls.clone(),
        };
        let (grids, kind_grid) = grids(config, map, &arena)?;
        let horizon = model::horizon_ticks(config, &kinds, arena.width, arena.height, dt);
        Ok(Self {
            robots: map.robots,
            dt,
            horizon,
            walls,
            kinds,
            grids,
            kind_grid,
            fields: BTreeMap::new(),
        })
    }

    /// Robot kind `kind`.
    pub(crate) fn kind(&self, kind: u32) -> Option<&Kind> {
        self.kinds.get(kind as usize)
    }

    /// Robot kinds in the map.
    pub(crate) fn kinds(&self) -> usize {
        self.kinds.len()
    }

    /// Energy a robot of kind `kind` must keep: `fraction` of its capacity (0 for an unknown
    /// kind).
    pub(crate) fn reserve(&self, kind: u32, fraction: f64) -> f64 {
        fraction * self.kind(kind).map_or(0.0, |k| k.capacity)
    }

    /// The walls, for clear sight (`model::looked_for`).
    pub(crate) fn walls(&self) -> &[Segment] {
        &self.walls
    }

    /// Builds the distance fields of fire `fire` at `at` unless it has them (fires do not
    /// move).
    pub(crate) fn add_fire(&mut self, fire: u32, at: Point) {
        if self.fields.contains_key(&fire) {
            return;
        }
        let fields = self
            .grids
            .iter()
            .map(|g| DistanceField::new(g.clone(), at).ok())
            .collect();
        self.fields.insert(fire, fields);
    }

    /// Drops the distance fields of fire `fire`.
    pub(crate) fn remove_fire(&mut self, fire: u32) {
        self.fields.remove(&fire);
    }

    /// Length of the grid path from `from` to fire `fire` for a robot of kind `kind`; `None`
    /// if there is none (no field for the fire, or no path).
    pub(crate) fn path_length(&self, kind: u32, fire: u32, from: Point) -> Option<f64> {
        let field = self
            .kind_grid
            .get(kind as usize)
            .and_then(|&g| self.fields.get(&fire)?.get(g)?.as_ref())?;
        field.distance_from(from).ok()
    }
}

/// The map's robot kinds, checked: every figure finite and ≥ 0.
fn kinds(map: &WorldMap) -> Result<Vec<Kind>, AnalyzerError> {
    let mut kinds = Vec::new();
    for (k, kind) in map.kinds().iter().enumerate() {
        let values = [
            ("radius", kind.radius),
            ("speed_limit", kind.speed_limit),
            ("sensor_range", kind.sensor_range),
            ("suppress_range", kind.suppress_range),
            ("battery_capacity", kind.battery_capacity),
            ("drain_per_metre", kind.drain_per_metre),
            ("drain_per_suppress", kind.drain_per_suppress),
        ];
        for (name, v) in values {
            if !(v.is_finite() && v >= 0.0) {
                return Err(map_err(
                    format!("kinds[{k}].{name}"),
                    format!("{v} is not ≥ 0"),
                ));
            }
        }
        kinds.push(Kind::from_map(kind));
    }
    Ok(kinds)
}

/// The occupancy grids and, per kind, the index of its grid.
type Grids = (Vec<Arc<OccupancyGrid>>, Vec<usize>);

fn grids(config: &AnalyzerConfig, map: &WorldMap, arena: &Map) -> Result<Grids, AnalyzerError> {
    let g = config.grid;
    let mut radii: Vec<f32> = Vec::new();
    let mut kind_grid = Vec::new();
    if g.per_radius {
        for kind in map.kinds() {
            let i = match radii.iter().position(|&r| r == kind.radius) {
                Some(i) => i,
                None => {
                    radii.push(kind.radius);
                    radii.len() - 1
                }
            };
            kind_grid.push(i);
        }
    } else {
        radii.push(map.kinds().iter().map(|k| k.radius).fold(0.0, f32::max));
        kind_grid = vec![0; map.kinds().len()];
    }
    let grids = radii
        .iter()
        .map(|&r| {
            OccupancyGrid::new(
                arena.clone(),
                GridSpec {
                    robot_radius: f64::from(r),
                    cell_size: g.cell_size,
                    margin: g.margin,
                    max_snap: g.max_snap,
                },
            )
            .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((grids, kind_grid))
}

#[cfg(test)]
mod tests;

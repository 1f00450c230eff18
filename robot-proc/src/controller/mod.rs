//! One robot's controller, independent of the bus: it turns what the robot senses and the order
//! it holds into a velocity and a suppression request every tick, remembering fires, its order
//! and its path between ticks.

mod memory;
mod patrol;

use std::collections::BTreeSet;
use std::sync::Arc;

use nav::{
    GridSpec, Guidance, Map, NavConfig, NavError, Navigator, OccupancyGrid, Point, distance,
};
use thiserror::Error;

use memory::FireMemory;
pub use memory::RememberedFire;
use patrol::Patrol;

/// The robot's physical abilities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// Radius of the robot's disc, metres.
    pub radius: f64,
    /// Speed limit, metres per second.
    pub max_speed: f64,
    /// Fires within this distance and in line of sight are sensed, metres.
    pub sensor_range: f64,
    /// Fires within this distance (and in line of sight) can be suppressed, metres.
    pub suppression_range: f64,
    /// Length of one tick, seconds (the world integrates position += velocity · dt).
    pub dt: f64,
}

/// Tuning of the controller. [`Default`] gives values that suit a 100 m arena.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Occupancy grid cell edge, metres.
    pub cell_size: f64,
    /// Distance kept from walls beyond the robot radius, metres (≥ cell_size/√2).
    pub margin: f64,
    /// How far a start or goal inside an inflated wall may be moved, metres.
    pub max_snap: f64,
    /// Path following and replanning.
    pub nav: NavConfig,
    /// The robot stops at this fraction of the suppression range from the fire's centre.
    pub standoff_fraction: f64,
    /// A remembered fire is forgotten when its place is in view closer than
    /// `sensor_range − forget_margin` and it is not seen; the margin avoids flapping at the edge.
    pub forget_margin: f64,
    /// At or below this battery level (fraction of a full charge) the robot stops: `Depleted`.
    pub battery_reserve: f64,
    /// Edge of a patrol sector, metres; `None` uses the sensor range.
    pub patrol_sector: Option<f64>,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            cell_size: 1.0,
            margin: 0.75,
            max_snap: 3.0,
            nav: NavConfig::default(),
            standoff_fraction: 0.7,
            forget_margin: 0.5,
            battery_reserve: 0.02,
            patrol_sector: None,
        }
    }
}

/// A fire the robot senses this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FireSeen {
    /// The world's id of the fire.
    pub id: u32,
    /// Centre of the fire, metres.
    pub position: Point,
    /// Current intensity.
    pub intensity: f64,
    /// Radius of the burning area, metres (suppression range counts from the fire's edge).
    pub radius: f64,
    /// The world's fire type code.
    pub fire_type: u16,
}

/// What the robot senses this tick: fires within sensor range and line of sight.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensing {
    /// The tick this sensing belongs to.
    pub tick: u64,
    /// Robot position, metres.
    pub position: Point,
    /// Robot heading, radians (holonomic drive: informational).
    pub heading: f64,
    /// Battery level, fraction of a full charge.
    pub battery: f64,
    /// Fires in view.
    pub fires: Vec<FireSeen>,
}

/// The robot's current assignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Order {
    /// No planner: the robot goes for the nearest fire it remembers (the baseline policy).
    Nearest,
    /// The planner assigned nothing in this epoch: explore.
    None {
        /// Planning epoch of the assignment.
        epoch: u64,
    },
    /// The planner assigned this fire in this epoch.
    Goal {
        /// Planning epoch of the assignment.
        epoch: u64,
        /// The world's id of the fire.
        fire: u32,
        /// Where the planner believes the fire is, metres.
        position: Point,
    },
}

/// What the robot is doing, for its report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// Nothing to do and nowhere left to explore.
    Idle,
    /// Patrolling to discover fires.
    Exploring,
    /// Driving toward its target fire.
    Travelling,
    /// Suppressing a fire in range.
    Suppressing,
    /// Its target cannot be reached (or not closer than it is); it holds position.
    Unreachable,
    /// Battery at or below the reserve; it has stopped.
    Depleted,
}

/// The controller's output for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Velocity, metres per second; its norm never exceeds the speed limit.
    pub velocity: Point,
    /// Fire to suppress this tick.
    pub suppress: Option<u32>,
    /// Fire the robot is working on.
    pub target: Option<u32>,
    /// What the robot is doing.
    pub status: Status,
}

/// The controller cannot be built with these settings.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ControllerError {
    /// A robot parameter or controller setting is out of range.
    #[error("controller setting `{field}`: {reason}")]
    Setting {
        /// The setting's name.
        field: &'static str,
        /// Why it is rejected.
        reason: String,
    },
    /// The map or grid settings are invalid.
    #[error(transparent)]
    Nav(#[from] NavError),
}

/// An input of one tick is malformed; the controller's state is left unchanged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TickError {
    /// A sensing field is not a finite number.
    #[error("sensing field `{field}`: {reason}")]
    Sensing {
        /// Path of the field, e.g. `fires[2].position.x`.
        field: String,
        /// Why it is rejected.
        reason: String,
    },
    /// An order field is not a finite number.
    #[error("order field `{field}`: {reason}")]
    Order {
        /// Path of the field.
        field: String,
        /// Why it is rejected.
        reason: String,
    },
}

/// A robot this close to its standoff circle counts as on it, so that positions rounded to f32
/// on the bus (~1e-5 m at 100 m) do not cause micro-moves and stall replans.
const STANDOFF_SLACK: f64 = 1e-3;

/// One robot's controller. Per tick it does O(fires × walls) work; A* runs only when the target
/// changes, the robot is stuck, or (under `Nearest`) the set of remembered fires changes.
#[derive(Debug, Clone)]
pub struct Controller {
    robot_id: u32,
    params: RobotParams,
    config: ControllerConfig,
    navigator: Navigator,
    memory: FireMemory,
    patrol: Patrol,
    order: Order,
    epoch: Option<u64>,
    /// The target chosen under `Nearest`, kept until it is gone or a better one appears.
    nearest_target: Option<u32>,
    /// Fires no path leads to (close enough to suppress); skipped under `Nearest`.
    unreachable: BTreeSet<u32>,
    status: Status,
}

impl Controller {
    /// Builds the grid for `map` and a controller on it.
    pub fn new(
        map: Map,
        params: RobotParams,
        config: ControllerConfig,
        robot_id: u32,
        seed: u64,
    ) -> Result<Self, ControllerError> {
        let spec = GridSpec {
            robot_radius: params.radius,
            cell_size: config.cell_size,
            margin: config.margin,
            max_snap: config.max_snap,
        };
        let grid = Arc::new(OccupancyGrid::new(map, spec)?);
        Self::with_grid(grid, params, config, robot_id, seed)
    }

    /// A controller on a grid built beforehand (build it once per map and share it).
    /// The grid must have been built for at least this robot's radius.
    pub fn with_grid(
        grid: Arc<OccupancyGrid>,
        params: RobotParams,
        config: ControllerConfig,
        robot_id: u32,
        seed: u64,
    ) -> Result<Self, ControllerError> {
        validate(&params, &config)?;
        if grid.spec().robot_radius < params.radius {
            return Err(ControllerError::Setting {
                field: "radius",
                reason: format!(
                    "the grid was built for radius {} m, smaller than the robot's {} m",
                    grid.spec().robot_radius,
                    params.radius
                ),
            });
        }
        let sector = config
            .patrol_sector
            .unwrap_or(params.sensor_range)
            .max(2.0 * grid.spec().cell_size);
        let step = params.max_speed * params.dt;
        let patrol = Patrol::new(&grid, sector, seed, robot_id, step);
        let navigator = Navigator::new(grid, config.nav, params.dt)?;
        Ok(Self {
            robot_id,
            params,
            config,
            navigator,
            memory: FireMemory::default(),
            patrol,
            order: Order::Nearest,
            epoch: None,
            nearest_target: None,
            unreachable: BTreeSet::new(),
            status: Status::Idle,
        })
    }

    /// The robot this controller drives.
    pub fn robot_id(&self) -> u32 {
        self.robot_id
    }

    /// Status of the last tick.
    pub fn status(&self) -> Status {
        self.status
    }

    /// The order in force (the latest one not older than the newest epoch seen).
    pub fn order(&self) -> Order {
        self.order
    }

    /// Fires the robot remembers, by id.
    pub fn remembered_fires(&self) -> impl Iterator<Item = (u32, &RememberedFire)> {
        self.memory.iter()
    }

    /// The navigator (route, plan count, grid).
    pub fn navigator(&self) -> &Navigator {
        &self.navigator
    }

    /// Decides this tick's command. `order` is the newest assignment the robot holds; an order
    /// from an older epoch than one already seen is ignored.
    pub fn tick(&mut self, sensing: &Sensing, order: &Order) -> Result<Command, TickError> {
        check_sensing(sensing)?;
        check_order(order)?;
        let forget_range = self.forget_range();
        let changed = self
            .memory
            .update(sensing, self.navigator.grid().map(), forget_range);
        let memory = &self.memory;
        self.unreachable.retain(|&id| memory.get(id).is_some());
        self.patrol.mark(sensing.position, sensing.tick);
        self.accept(order);

        let command = if sensing.battery <= self.config.battery_reserve {
            Command {
                velocity: Point::default(),
                suppress: None,
                target: None,
                status: Status::Depleted,
            }
        } else {
            match self.order {
                Order::Nearest => self.tick_nearest(sensing, changed),
                Order::None { .. } => self.explore(sensing, false),
                Order::Goal { fire, position, .. } => self.tick_goal(sensing, fire, position),
            }
        };
        self.status = command.status;
        Ok(command)
    }

    fn forget_range(&self) -> f64 {
        self.params.sensor_range - self.config.forget_margin
    }

    /// Where the robot stops, from the fire's centre: short of its edge by a fraction of the
    /// suppression range (the world measures that range from the edge).
    fn standoff(&self, radius: f64) -> f64 {
        radius + self.config.standoff_fraction * self.params.suppression_range
    }

    /// Reach of the extinguisher from the fire's centre.
    fn reach(&self, radius: f64) -> f64 {
        radius + self.params.suppression_range
    }

    /// The fire's radius as last seen (0 if never seen: only the centre is known).
    fn radius_of(&self, fire: u32) -> f64 {
        self.memory.get(fire).map_or(0.0, |f| f.radius)
    }

    fn accept(&mut self, order: &Order) {
        match *order {
            Order::Nearest => self.order = Order::Nearest,
            Order::None { epoch } | Order::Goal { epoch, .. } => {
                if self.epoch.is_none_or(|seen| epoch >= seen) {
                    self.epoch = Some(epoch);
                    self.order = *order;
                }
            }
        }
        if !matches!(self.order, Order::Nearest) {
            self.nearest_target = None;
        }
    }

    fn tick_goal(&mut self, sensing: &Sensing, fire: u32, ordered_at: Point) -> Command {
        if self.memory.is_gone(fire) {
            return self.explore(sensing, false);
        }
        let position = match self.memory.get(fire) {
            Some(remembered) => remembered.position,
            None => {
                let forget_range = self.forget_range();
                let map = self.navigator.grid().map();
                if self
                    .memory
                    .confirm_gone(fire, ordered_at, sensing, map, forget_range)
                {
                    return self.explore(sensing, false);
                }
                ordered_at
            }
        };
        self.pursue(sensing, fire, position)
    }

    /// Under `Nearest`, the target is re-chosen only when it is gone or the set of remembered
    /// fires changed, and never while it is within suppression range (finish the job).
    fn tick_nearest(&mut self, sensing: &Sensing, memory_changed: bool) -> Command {
        let here = sensing.position;
        let current = self
            .nearest_target
            .and_then(|id| self.memory.get(id).map(|f| (id, f.position)))
            .filter(|(id, _)| !self.unreachable.contains(id));
        let committed =
            current.is_some_and(|(id, at)| distance(here, at) <= self.reach(self.radius_of(id)));
        if current.is_none() || (memory_changed && !committed) {
            self.nearest_target = self.choose_nearest(here);
        }
        let Some((id, at)) = self
            .nearest_target
            .and_then(|id| self.memory.get(id).map(|f| (id, f.position)))
        else {
            return self.explore(sensing, true);
        };
        let command = self.pursue(sensing, id, at);
        if command.status == Status::Unreachable {
            // Skip it from now on; explore (and suppress what is in range) meanwhile.
            self.unreachable.insert(id);
            self.nearest_target = None;
            return self.explore(sensing, true);
        }
        command
    }

    /// The remembered fire with the shortest path, because a wall makes straight-line nearness
    /// misleading. Candidates are tried in order of straight distance, a lower bound on path
    /// length, so the search stops as soon as no remaining fire can be nearer.
    fn choose_nearest(&mut self, here: Point) -> Option<u32> {
        let mut candidates: Vec<(f64, u32, Point)> = self
            .memory
            .iter()
            .filter(|(id, _)| !self.unreachable.contains(id))
            .map(|(id, f)| (distance(here, f.position), id, f.position))
            .collect();
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut best: Option<(f64, u32, Point, nav::Path)> = None;
        for (straight, id, at) in candidates {
            if best.as_ref().is_some_and(|b| b.0 <= straight) {
                break;
            }
            match self.navigator.grid().plan(here, at) {
                Ok(path) => {
                    if best.as_ref().is_none_or(|b| path.length < b.0) {
                        best = Some((path.length, id, at, path));
                    }
                }
                Err(_) => {
                    self.unreachable.insert(id);
                }
            }
        }
        let (_, id, at, path) = best?;
        self.navigator.adopt(at, path);
        Some(id)
    }

    /// Drive to a standoff point short of the fire and suppress it once in range.
    fn pursue(&mut self, sensing: &Sensing, fire: u32, at: Point) -> Command {
        let here = sensing.position;
        let map = self.navigator.grid().map();
        let gap = distance(here, at);
        let radius = self.radius_of(fire);
        let in_sight = map.line_of_sight(here, at);
        let in_range = in_sight && gap <= self.reach(radius);
        let seen = sensing.fires.iter().any(|f| f.id == fire);
        let suppress = (seen && in_range).then_some(fire);

        let standoff = self.standoff(radius);
        let (velocity, moving_status) = if in_sight && gap <= standoff + STANDOFF_SLACK {
            (Point::default(), Status::Travelling)
        } else {
            match self.navigator.guide(here, at) {
                Guidance::Toward(waypoint) => {
                    let mut velocity = self.drive(here, waypoint);
                    if in_sight {
                        velocity = self.stop_at_ring(here, velocity, at, standoff);
                    }
                    (velocity, Status::Travelling)
                }
                // The path ends as close as the walls allow; if that is not in range, say so.
                Guidance::Arrived if in_range => (Point::default(), Status::Travelling),
                Guidance::Arrived | Guidance::Unreachable(_) => {
                    (Point::default(), Status::Unreachable)
                }
            }
        };
        let status = if suppress.is_some() {
            Status::Suppressing
        } else {
            moving_status
        };
        Command {
            velocity,
            suppress,
            target: Some(fire),
            status,
        }
    }

    /// Patrol; with `suppress_any`, also suppress the nearest fire in range.
    fn explore(&mut self, sensing: &Sensing, suppress_any: bool) -> Command {
        let here = sensing.position;
        let suppress = if suppress_any {
            self.fire_in_range(sensing)
        } else {
            None
        };
        let mut velocity = Point::default();
        let mut status = Status::Idle;
        // A few attempts: a reached or rejected waypoint is replaced within the same tick.
        for _ in 0..3 {
            let waypoint = match self.patrol.waypoint() {
                Some(w) => Some(w),
                None => {
                    let component = self.navigator.grid().component_from(here);
                    self.patrol.choose(here, sensing.tick, component)
                }
            };
            let Some(waypoint) = waypoint else { break };
            match self.navigator.guide(here, waypoint) {
                Guidance::Toward(next) => {
                    velocity = self.drive(here, next);
                    status = Status::Exploring;
                    break;
                }
                Guidance::Arrived => self.patrol.arrived(sensing.tick),
                Guidance::Unreachable(_) => self.patrol.reject(),
            }
        }
        if suppress.is_some() {
            status = Status::Suppressing;
        }
        Command {
            velocity,
            suppress,
            target: None,
            status,
        }
    }

    fn fire_in_range(&self, sensing: &Sensing) -> Option<u32> {
        let map = self.navigator.grid().map();
        sensing
            .fires
            .iter()
            .map(|f| (distance(sensing.position, f.position), f))
            .filter(|(d, f)| {
                *d <= self.reach(f.radius) && map.line_of_sight(sensing.position, f.position)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.id.cmp(&b.1.id)))
            .map(|(_, f)| f.id)
    }

    /// Shortens this tick's move so that it ends on the standoff circle around `fire` instead
    /// of inside it.
    fn stop_at_ring(&self, here: Point, velocity: Point, fire: Point, standoff: f64) -> Point {
        let speed = velocity.norm();
        if speed <= 0.0 {
            return velocity;
        }
        let u = Point::new(velocity.x / speed, velocity.y / speed);
        let d = here - fire;
        // |d + u·s| = standoff  ⇔  s² + 2(d·u)s + |d|² − standoff² = 0; take the first crossing.
        let b = d.dot(u);
        let c = d.dot(d) - standoff * standoff;
        let disc = b * b - c;
        if c <= 0.0 || disc < 0.0 {
            return velocity;
        }
        let first = -b - disc.sqrt();
        let step = speed * self.params.dt;
        if first >= 0.0 && first < step {
            let k = first / step;
            velocity * k
        } else {
            velocity
        }
    }

    /// Velocity toward `waypoint` at the speed limit, slowing to land on it exactly so that
    /// corners are never cut.
    fn drive(&self, here: Point, waypoint: Point) -> Point {
        let Point { x: dx, y: dy } = waypoint - here;
        let d = dx.hypot(dy);
        if d <= f64::EPSILON {
            return Point::default();
        }
        let speed = self.params.max_speed.min(d / self.params.dt);
        Point::new(dx / d * speed, dy / d * speed)
    }
}

fn validate(params: &RobotParams, config: &ControllerConfig) -> Result<(), ControllerError> {
    let setting = |field: &'static str, reason: String| ControllerError::Setting { field, reason };
    for (field, value) in [
        ("max_speed", params.max_speed),
        ("sensor_range", params.sensor_range),
        ("suppression_range", params.suppression_range),
        ("dt", params.dt),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(setting(
                field,
                format!("must be positive and finite, got {value}"),
            ));
        }
    }
    if !(params.radius.is_finite() && params.radius >= 0.0) {
        return Err(setting(
            "radius",
            format!("must be non-negative and finite, got {}", params.radius),
        ));
    }
    if !(config.standoff_fraction > 0.0 && config.standoff_fraction <= 1.0) {
        return Err(setting(
            "standoff_fraction",
            format!("must lie in (0, 1], got {}", config.standoff_fraction),
        ));
    }
    if !(config.forget_margin.is_finite() && config.forget_margin >= 0.0) {
        return Err(setting(
            "forget_margin",
            format!("must be non-negative, got {}", config.forget_margin),
        ));
    }
    if !config.battery_reserve.is_finite() {
        return Err(setting(
            "battery_reserve",
            format!("must be finite, got {}", config.battery_reserve),
        ));
    }
    if let Some(sector) = config.patrol_sector
        && !(sector.is_finite() && sector > 0.0)
    {
        return Err(setting(
            "patrol_sector",
            format!("must be positive and finite, got {sector}"),
        ));
    }
    let standoff = config.standoff_fraction * params.suppression_range;
    let forget = params.sensor_range - config.forget_margin;
    if standoff > forget {
        // Otherwise a robot could wait at its standoff point for a fire it can no longer see.
        return Err(setting(
            "standoff_fraction",
            format!(
                "standoff distance {standoff} m exceeds sensor_range − forget_margin = {forget} m"
            ),
        ));
    }
    Ok(())
}

fn require_finite(value: f64, field: impl FnOnce() -> String) -> Result<(), TickError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(TickError::Sensing {
            field: field(),
            reason: format!("must be finite, got {value}"),
        })
    }
}

fn check_sensing(s: &Sensing) -> Result<(), TickError> {
    require_finite(s.position.x, || "position.x".into())?;
    require_finite(s.position.y, || "position.y".into())?;
    require_finite(s.heading, || "heading".into())?;
    require_finite(s.battery, || "battery".into())?;
    for (i, f) in s.fires.iter().enumerate() {
        require_finite(f.position.x, || format!("fires[{i}].position.x"))?;
        require_finite(f.position.y, || format!("fires[{i}].position.y"))?;
        require_finite(f.intensity, || format!("fires[{i}].intensity"))?;
    }
    Ok(())
}

fn check_order(order: &Order) -> Result<(), TickError> {
    if let Order::Goal { position, .. } = order {
        for (axis, value) in [("x", position.x), ("y", position.y)] {
            if !value.is_finite() {
                return Err(TickError::Order {
                    field: format!("position.{axis}"),
                    reason: format!("must be finite, got {value}"),
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;

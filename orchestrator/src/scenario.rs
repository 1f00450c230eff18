//! Scenario files: the arena, walls, the robot fleet, fire types and scheduled fires, and the
//! planning settings, read from TOML and validated before anything runs.
//!
//! Every error names the file, the line and column, and the field as a path like
//! `robots.types[1].quality.grass`, both for what serde rejects (unknown fields, wrong types,
//! negative counts, NaN) and for what validation finds afterwards (a wall outside the arena, an
//! unknown fire type, more robots than the bus holds): the field path is looked up in the
//! spanned TOML document (`toml::de::DeTable`).
//!
//! Units: metres, seconds for `dt` and robot speeds (m/s); fire growth and arrival rates are per
//! tick; battery in abstract energy units.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use std::sync::Arc;

use nav::{Point, Segment};
use serde::{Deserialize, Serialize};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// The embedded default scenario: the paper's experiment (100 robots, 5 fires, a wall, 2000
/// ticks).
pub const PAPER_TOML: &str = include_str!("../../scenarios/paper.toml");

/// The largest scenario file read, bytes: the shipped ones are a few KiB; a bigger file is
/// refused by name before it is read (also `/dev/zero`, FIFOs and directories, which are no
/// regular files).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// The most ticks a run can have. A run keeps a timeline row and a tick time per tick; a
/// million ticks (over 40 minutes at the default run's speed) keep that under 100 MiB.
pub const MAX_TICKS: u32 = 1_000_000;

/// Seconds per tick, `[min, max]`: from a millisecond (the realtime clock cannot pace finer)
/// to an hour (so that `ticks × dt` stays a [`std::time::Duration`] an `Instant` can carry).
pub const DT_RANGE: (f64, f64) = (0.001, 3600.0);

/// The longest arena side, metres. Positions travel as `f32`: at 10 km its resolution is still
/// 1 mm.
pub const MAX_ARENA_SIDE: f64 = 10_000.0;

/// Edge of the navigation grid's cells, metres: the robots' and the Analyzer's default (a unit
/// test keeps the three equal).
pub const GRID_CELL_M: f64 = 1.0;

/// The most cells one navigation grid may have (e.g. a 1024 m × 1024 m arena). Every robot
/// and the Analyzer rasterise the arena; a robot's navigation costs about 17 bytes per cell
/// (occupancy, components, one distance field), so one grid stays under 20 MiB.
pub const MAX_GRID_CELLS: u64 = 1 << 20;

/// The most grid cells of the whole swarm, robots × cells per grid: about 4.5 GiB of grids at
/// 17 bytes per cell, within the machine beside the robots' own 10 MiB each.
pub const MAX_SWARM_CELLS: u64 = 1 << 28;

/// Upper bound of lengths other than the arena's sides (sensor and suppression ranges), metres.
pub const MAX_RANGE: f64 = 100_000.0;

/// Upper bound of a robot's speed, m/s.
pub const MAX_SPEED: f64 = 1000.0;

/// Upper bound of battery capacities and drains, energy units (`f32` on the bus carries them
/// to 7 digits).
pub const MAX_ENERGY: f64 = 1e6;

/// Upper bound of a robot type's `share` (a weight; the sum over the types stays exact).
pub const MAX_SHARE: f64 = 1e6;

/// Upper bound of a fire type's `crews` (far beyond any swarm; the sum over the goals of a
/// problem stays within `u32`).
pub const MAX_CREWS: u32 = 1_000_000;

/// Upper bound of the planning budget `C_des` (an `f32` on the bus).
pub const MAX_BUDGET: f64 = 1e9;

/// The most fires the Poisson arrivals may bring over a run on average (Σ arrival_rate ×
/// ticks): every fire stays in the world's and the report's threat lists.
pub const MAX_EXPECTED_ARRIVALS: f64 = 100_000.0;

/// Where in a file something is (1-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Location {
    /// Line, from 1.
    pub line: usize,
    /// Column in characters, from 1.
    pub column: usize,
}

/// Why a scenario was rejected. Displays as `file:line:col: field `path`: reason`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{origin}: cannot read the scenario: {reason}")]
    Read {
        /// The file.
        origin: String,
        /// The OS error.
        reason: String,
    },
    /// The text is not TOML.
    #[error("{origin}:{}:{}: {reason}", .location.line, .location.column)]
    Syntax {
        /// The file.
        origin: String,
        /// Where the parser stopped.
        location: Location,
        /// The parser's message.
        reason: String,
    },
    /// A field is missing, unknown, of the wrong type or out of range.
    #[error("{origin}{}: field `{field}`: {reason}", at(.location))]
    Field {
        /// The file.
        origin: String,
        /// Where the field is; `None` when it is not in the file (a value set by an override,
        /// a missing top-level table).
        location: Option<Location>,
        /// Path of the field, like `obstacles[2].to`.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

/// A number as an error shows it: plain in the usual range, in scientific notation beyond it
/// (so `1e300` is not written out in 301 digits).
#[derive(Debug, Clone, Copy)]
struct Num(f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        if v == 0.0 || !v.is_finite() || (1e-4..1e9).contains(&v.abs()) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

fn at(location: &Option<Location>) -> String {
    location.map_or_else(String::new, |l| format!(":{}:{}", l.line, l.column))
}

impl ScenarioError {
    /// The field path, for field errors.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Field { field, .. } => Some(field),
            _ => None,
        }
    }

    /// The location in the file, when known.
    pub fn location(&self) -> Option<Location> {
        match self {
            Self::Read { .. } => None,
            Self::Syntax { location, .. } => Some(*location),
            Self::Field { location, .. } => *location,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Validated scenario

/// The rectangular arena `[0, width] × [0, height]`, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Arena {
    /// Extent along x, metres.
    pub width: f64,
    /// Extent along y, metres.
    pub height: f64,
}

impl Arena {
    /// Whether `p` lies in the closed rectangle.
    pub fn contains(&self, p: Point) -> bool {
        (0.0..=self.width).contains(&p.x) && (0.0..=self.height).contains(&p.y)
    }

    /// The four border walls.
    pub fn boundary(&self) -> [Segment; 4] {
        Segment::rectangle(Point::new(0.0, 0.0), Point::new(self.width, self.height))
    }
}

/// Axis-aligned rectangle where robots start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Region {
    /// Lower-left corner.
    pub min: Point,
    /// Upper-right corner.
    pub max: Point,
}

/// One kind of robot. Robot ids are given out by type in declaration order: the first
/// `types[0].count` ids are of type 0, and so on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotType {
    /// Name, unique in the scenario.
    pub name: String,
    /// How many robots of this type (resolved from `count` or `share`).
    pub count: u32,
    /// Disc radius, metres.
    pub radius: f64,
    /// Speed limit, m/s.
    pub speed: f64,
    /// Sensing range, metres from the robot centre to a fire's edge.
    pub sensor_range: f64,
    /// Reach of its extinguisher, metres from the robot centre to a fire's edge.
    pub suppression_range: f64,
    /// Battery capacity, energy units (a robot starts full).
    pub battery: f64,
    /// Energy per metre driven.
    pub drain_per_metre: f64,
    /// Energy per tick spent suppressing.
    pub drain_per_suppression: f64,
    /// TRUE probability that one suppression attempt on a fire of each type succeeds, indexed
    /// by fire type. Only the world knows this.
    pub quality: Vec<f64>,
    /// The Analyzer's PRIOR belief about `quality`, indexed by fire type.
    pub prior: Vec<f64>,
}

/// The robots.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fleet {
    /// Number of robots (sum of the type counts).
    pub count: u32,
    /// Where they start (uniformly, clear of walls).
    pub spawn: Region,
    /// Their types.
    pub types: Vec<RobotType>,
}

impl Fleet {
    /// The type index of robot `id`, or `None` past the fleet.
    pub fn type_of(&self, id: u32) -> Option<usize> {
        let mut first = 0u32;
        for (t, ty) in self.types.iter().enumerate() {
            let end = first.saturating_add(ty.count);
            if id < end {
                return Some(t);
            }
            first = end;
        }
        None
    }
}

/// One kind of fire.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FireType {
    /// Name, unique in the scenario.
    pub name: String,
    /// Danger `q` on the paper's Table I scale, `(0, 1]`: damage per tick at full intensity.
    pub danger: f64,
    /// Radius at intensity 1, metres (the radius scales with the square root of intensity).
    pub radius: f64,
    /// Logistic growth rate per tick.
    pub growth: f64,
    /// Standard deviation of the per-tick growth-rate noise.
    pub growth_noise: f64,
    /// Poisson arrival rate of new fires of this type, per tick.
    pub arrival_rate: f64,
    /// Range of the starting intensity of random arrivals, `(low, high)`.
    pub initial_intensity: (f64, f64),
    /// How many robots can work one fire of this type in one tick (the room at its front,
    /// `docs/MODEL.md`'s per-goal capacity `u_j`); the ones nearest its centre get to. `None`:
    /// no limit.
    pub crews: Option<u32>,
}

/// A fire the scenario places at a given tick.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScheduledFire {
    /// The tick it appears at (fires after the last tick never appear).
    pub tick: u32,
    /// Its centre.
    pub position: Point,
    /// Index into the fire types.
    pub fire_type: usize,
    /// Starting intensity.
    pub intensity: f64,
}

/// How suppression works.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SuppressionModel {
    /// Intensity removed by one successful attempt.
    pub step: f64,
    /// A fire whose intensity falls to this or below is out.
    pub out_below: f64,
}

/// Objective of the allocation (see `docs/MODEL.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// `Σ_j w_j (1 − Π (1 − e_ij))`: robots attack independently.
    Saturating,
    /// `Σ_j w_j min(1, Σ e_ij)`: the paper's eq. 6–7, capped.
    Additive,
}

/// Planning settings, consumed by the integrator (analyzer and planner).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Planning {
    /// Ticks per planning epoch.
    pub epoch_ticks: u32,
    /// Budget `C_des` on the total cost of an assignment, if any.
    pub budget: Option<f64>,
    /// Objective.
    pub objective: Objective,
}

/// Fixed sizes of the runtime's messages that a scenario must fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capacity {
    /// Robots.
    pub robots: usize,
    /// Walls (obstacle segments).
    pub obstacles: usize,
    /// Robot types.
    pub robot_types: usize,
    /// Fire types.
    pub fire_types: usize,
}

impl Capacity {
    /// No limit on anything.
    pub const UNLIMITED: Self = Self {
        robots: usize::MAX,
        obstacles: usize::MAX,
        robot_types: usize::MAX,
        fire_types: usize::MAX,
    };
}

/// A validated scenario. Built only by parsing (`from_toml`, `from_path`, `paper`) or by
/// `with_overrides`, so every value in it has been checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    origin: String,
    source: Arc<str>,
    raw: RawScenario,
    overrides: Overrides,
    name: String,
    seed: u64,
    ticks: u32,
    dt: f64,
    arena: Arena,
    obstacles: Vec<Segment>,
    fleet: Fleet,
    fire_types: Vec<FireType>,
    fires: Vec<ScheduledFire>,
    suppression: SuppressionModel,
    planning: Planning,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Overrides {
    robots: bool,
    ticks: bool,
    seed: bool,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn from_path(path: &Path) -> Result<Self, ScenarioError> {
        let origin = path.display().to_string();
        let text = bus::user_files::read_text(path, MAX_SCENARIO_BYTES).map_err(|e| {
            ScenarioError::Read {
                origin: origin.clone(),
                reason: match e {
                    bus::user_files::InputError::Io(io) => io.to_string(),
                    other => other.to_string(),
                },
            }
        })?;
        Self::from_toml(&text, &origin)
    }

    /// Parses and validates scenario text; `origin` names it in errors (a file path).
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let raw = parse_raw(text, origin)?;
        build(
            raw,
            Arc::from(text),
            origin.to_owned(),
            Overrides::default(),
        )
    }

    /// The embedded default: the paper's experiment.
    pub fn paper() -> Result<Self, ScenarioError> {
        Self::from_toml(PAPER_TOML, "scenarios/paper.toml (embedded)")
    }

    /// The same scenario with the robot count, tick count or seed replaced, validated again.
    /// With per-type `count`s, a new robot count rescales them in proportion.
    pub fn with_overrides(
        &self,
        robots: Option<u32>,
        ticks: Option<u32>,
        seed: Option<u64>,
    ) -> Result<Self, ScenarioError> {
        let mut raw = self.raw.clone();
        let mut overrides = self.overrides;
        if let Some(n) = robots {
            raw.robots.count = n;
            overrides.robots = true;
        }
        if let Some(t) = ticks {
            raw.ticks = u64::from(t);
            overrides.ticks = true;
        }
        if let Some(s) = seed {
            raw.seed = s;
            overrides.seed = true;
        }
        build(raw, self.source.clone(), self.origin.clone(), overrides)
    }

    /// The scenario's text as parsed, before any override.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The overrides applied (robots, ticks, seed): `None` where the text's own value holds.
    pub fn overrides(&self) -> (Option<u32>, Option<u32>, Option<u64>) {
        (
            self.overrides.robots.then_some(self.fleet.count),
            self.overrides.ticks.then_some(self.ticks),
            self.overrides.seed.then_some(self.seed),
        )
    }

    /// Checks the limits of the runtime: the bus holds at most `max_robots` robots.
    pub fn validate(&self, max_robots: usize) -> Result<(), ScenarioError> {
        self.validate_capacity(&Capacity {
            robots: max_robots,
            ..Capacity::UNLIMITED
        })
    }

    /// Checks every fixed size of the runtime's messages (robots, walls, robot types, fire
    /// types); the error names the first entry that does not fit.
    pub fn validate_capacity(&self, capacity: &Capacity) -> Result<(), ScenarioError> {
        let root = FieldPath::root();
        let n = usize::try_from(self.fleet.count).unwrap_or(usize::MAX);
        if n > capacity.robots {
            return Err(self.error(Invalid::new(
                root.key("robots").key("count"),
                format!("{n} robots exceed the bus maximum of {}", capacity.robots),
            )));
        }
        let lists = [
            (
                root.key("obstacles"),
                self.obstacles.len(),
                capacity.obstacles,
                "walls",
            ),
            (
                root.key("robots").key("types"),
                self.fleet.types.len(),
                capacity.robot_types,
                "robot types",
            ),
            (
                root.key("fire_types"),
                self.fire_types.len(),
                capacity.fire_types,
                "fire types",
            ),
        ];
        for (path, len, max, what) in lists {
            if len > max {
                return Err(self.error(Invalid::new(
                    path.at(max),
                    format!("{len} {what} exceed the bus maximum of {max}"),
                )));
            }
        }
        Ok(())
    }

    /// Where the scenario came from (a path, or a name for embedded ones).
    pub fn origin(&self) -> &str {
        &self.origin
    }
    /// Scenario name (safe as a directory name).
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Seed of every random stream of the world.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Number of ticks to run.
    pub fn ticks(&self) -> u32 {
        self.ticks
    }
    /// Seconds per tick.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// The arena.
    pub fn arena(&self) -> Arena {
        self.arena
    }
    /// The walls inside the arena.
    pub fn obstacles(&self) -> &[Segment] {
        &self.obstacles
    }
    /// The robots.
    pub fn fleet(&self) -> &Fleet {
        &self.fleet
    }
    /// The fire types.
    pub fn fire_types(&self) -> &[FireType] {
        &self.fire_types
    }
    /// Index of the fire type called `name`.
    pub fn fire_type_index(&self, name: &str) -> Option<usize> {
        self.fire_types.iter().position(|f| f.name == name)
    }
    /// The scheduled fires, ordered by tick.
    pub fn scheduled_fires(&self) -> &[ScheduledFire] {
        &self.fires
    }
    /// The suppression model.
    pub fn suppression(&self) -> SuppressionModel {
        self.suppression
    }
    /// The planning settings.
    pub fn planning(&self) -> Planning {
        self.planning
    }

    fn error(&self, invalid: Invalid) -> ScenarioError {
        to_error(invalid, &self.source, &self.origin, self.overrides)
    }
}

// ---------------------------------------------------------------------------------------------
// Raw (as written) scenario

/// A finite number; NaN and infinities are rejected where they are written.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "f64")]
struct Real(f64);

impl TryFrom<f64> for Real {
    type Error = String;
    fn try_from(v: f64) -> Result<Self, String> {
        if v.is_finite() {
            Ok(Self(v))
        } else {
            Err(format!("must be a finite number, got {v}"))
        }
    }
}

/// `[x, y]`, exactly two finite numbers.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "Vec<Real>")]
struct Coord(Point);

impl TryFrom<Vec<Real>> for Coord {
    type Error = String;
    fn try_from(v: Vec<Real>) -> Result<Self, String> {
        match v.as_slice() {
            [x, y] => Ok(Self(Point::new(x.0, y.0))),
            _ => Err(format!("expected [x, y], got {} numbers", v.len())),
        }
    }
}

/// `[low, high]` with `low ≤ high`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "Vec<Real>")]
struct Span2(f64, f64);

impl TryFrom<Vec<Real>> for Span2 {
    type Error = String;
    fn try_from(v: Vec<Real>) -> Result<Self, String> {
        match v.as_slice() {
            [lo, hi] if lo.0 <= hi.0 => Ok(Self(lo.0, hi.0)),
            [lo, hi] => Err(format!(
                "expected [low, high], got low {} > high {}",
                lo.0, hi.0
            )),
            _ => Err(format!("expected [low, high], got {} numbers", v.len())),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    seed: u64,
    // Wider than the run's u32, so that a too large value is refused with its range.
    ticks: u64,
    dt: Real,
    arena: RawArena,
    #[serde(default)]
    obstacles: Vec<RawSegment>,
    robots: RawFleet,
    fire_types: Vec<RawFireType>,
    #[serde(default)]
    fires: Vec<RawFire>,
    suppression: RawSuppression,
    planning: RawPlanning,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArena {
    width: Real,
    height: Real,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSegment {
    from: Coord,
    to: Coord,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFleet {
    count: u32,
    spawn: RawRegion,
    types: Vec<RawRobotType>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRegion {
    min: Coord,
    max: Coord,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobotType {
    name: String,
    share: Option<Real>,
    count: Option<u32>,
    radius: Real,
    speed: Real,
    sensor_range: Real,
    suppression_range: Real,
    battery: Real,
    drain_per_metre: Real,
    drain_per_suppression: Real,
    quality: BTreeMap<String, Real>,
    prior: BTreeMap<String, Real>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFireType {
    name: String,
    danger: Real,
    radius: Real,
    growth: Real,
    growth_noise: Real,
    #[serde(default = "zero")]
    arrival_rate: Real,
    initial_intensity: Span2,
    crews: Option<u32>,
}

fn zero() -> Real {
    Real(0.0)
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFire {
    #[serde(default)]
    tick: u32,
    at: Coord,
    #[serde(rename = "type")]
    fire_type: String,
    intensity: Real,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSuppression {
    step: Real,
    out_below: Real,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlanning {
    epoch_ticks: u32,
    budget: Option<Real>,
    objective: Objective,
}

// ---------------------------------------------------------------------------------------------
// Field paths and locations

#[derive(Debug, Clone, PartialEq, Eq)]
enum Step {
    Key(String),
    Index(usize),
}

/// A path to a field, displayed like `robots.types[1].quality.grass`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
struct FieldPath(Vec<Step>);

impl FieldPath {
    fn root() -> Self {
        Self(Vec::new())
    }
    fn key(&self, k: &str) -> Self {
        let mut p = self.clone();
        p.0.push(Step::Key(k.to_owned()));
        p
    }
    fn at(&self, i: usize) -> Self {
        let mut p = self.clone();
        p.0.push(Step::Index(i));
        p
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            return f.write_str("(document)");
        }
        for (i, step) in self.0.iter().enumerate() {
            match step {
                Step::Key(k) => {
                    if i > 0 {
                        f.write_str(".")?;
                    }
                    if !k.is_empty()
                        && k.chars()
                            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
                    {
                        f.write_str(k)?;
                    } else {
                        write!(f, "{k:?}")?;
                    }
                }
                Step::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

/// A validation failure before it is located in the file.
#[derive(Debug)]
struct Invalid {
    path: FieldPath,
    reason: String,
}

impl Invalid {
    fn new(path: FieldPath, reason: impl Into<String>) -> Self {
        Self {
            path,
            reason: reason.into(),
        }
    }
}

fn ensure(ok: bool, path: &FieldPath, reason: impl FnOnce() -> String) -> Result<(), Invalid> {
    if ok {
        Ok(())
    } else {
        Err(Invalid::new(path.clone(), reason()))
    }
}

fn location_of(text: &str, offset: usize) -> Location {
    let before = text.get(..offset).unwrap_or(text);
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    Location {
        line: before.matches('\n').count() + 1,
        column: before.get(line_start..).map_or(0, |s| s.chars().count()) + 1,
    }
}

/// The deepest field whose key or value covers byte `offset`.
fn path_at(value: &DeValue<'_>, offset: usize, here: &FieldPath) -> Option<FieldPath> {
    let covers = |s: std::ops::Range<usize>| s.contains(&offset);
    match value {
        DeValue::Table(t) => t.iter().find_map(|(k, v)| {
            let p = here.key(k.get_ref());
            path_at(v.get_ref(), offset, &p)
                .or_else(|| (covers(k.span()) || covers(v.span())).then_some(p))
        }),
        DeValue::Array(a) => a.iter().enumerate().find_map(|(i, v)| {
            let p = here.at(i);
            path_at(v.get_ref(), offset, &p).or_else(|| covers(v.span()).then_some(p))
        }),
        _ => None,
    }
}

/// Byte offset of the deepest existing prefix of `path` (value span; a table's header).
fn offset_of(root: &Spanned<DeTable<'_>>, path: &FieldPath) -> Option<usize> {
    let mut found = None;
    let mut table: Option<&DeTable<'_>> = Some(root.get_ref());
    let mut array: Option<&[Spanned<DeValue<'_>>]> = None;
    for step in &path.0 {
        let next = match (step, table, array) {
            (Step::Key(k), Some(t), _) => t.get(k.as_str()),
            (Step::Index(i), _, Some(a)) => a.get(*i),
            _ => None,
        };
        let Some(v) = next else { break };
        let span = v.span();
        if span.start < span.end {
            found = Some(span.start);
        }
        table = v.get_ref().as_table();
        array = v.get_ref().as_array().map(|a| &a[..]);
    }
    found
}

fn to_error(invalid: Invalid, text: &str, origin: &str, overrides: Overrides) -> ScenarioError {
    let field = invalid.path.to_string();
    let overridden = match field.as_str() {
        "robots.count" => overrides.robots,
        "ticks" => overrides.ticks,
        "seed" => overrides.seed,
        _ => false,
    };
    if overridden {
        return ScenarioError::Field {
            origin: origin.to_owned(),
            location: None,
            field,
            reason: format!("{} (value set by override)", invalid.reason),
        };
    }
    let location = DeTable::parse(text)
        .ok()
        .and_then(|root| offset_of(&root, &invalid.path))
        .map(|o| location_of(text, o));
    ScenarioError::Field {
        origin: origin.to_owned(),
        location,
        field,
        reason: invalid.reason,
    }
}

fn parse_raw(text: &str, origin: &str) -> Result<RawScenario, ScenarioError> {
    let doc = DeTable::parse(text).map_err(|e| ScenarioError::Syntax {
        origin: origin.to_owned(),
        location: location_of(text, e.span().map_or(0, |s| s.start)),
        reason: e.message().trim().to_owned(),
    })?;
    let tree = DeValue::Table(doc.get_ref().clone());
    RawScenario::deserialize(toml::de::Deserializer::from(doc)).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        // An empty span is the document itself (e.g. a missing top-level field).
        let mut field = if span.is_empty() {
            FieldPath::root()
        } else {
            path_at(&tree, span.start, &FieldPath::root()).unwrap_or_default()
        };
        let mut reason = e.message().trim().to_owned();
        // serde reports a missing field at the table lacking it: name the field itself.
        if let Some(name) = reason
            .strip_prefix("missing field `")
            .and_then(|r| r.strip_suffix('`'))
        {
            field = field.key(name);
            reason = "required field is missing".to_owned();
        }
        ScenarioError::Field {
            origin: origin.to_owned(),
            location: (span.start < span.end).then(|| location_of(text, span.start)),
            field: field.to_string(),
            reason,
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Validation

fn build(
    raw: RawScenario,
    source: Arc<str>,
    origin: String,
    overrides: Overrides,
) -> Result<Scenario, ScenarioError> {
    match check(&raw, overrides) {
        Ok(v) => Ok(Scenario {
            origin,
            source,
            raw,
            overrides,
            name: v.name,
            seed: v.seed,
            ticks: v.ticks,
            dt: v.dt,
            arena: v.arena,
            obstacles: v.obstacles,
            fleet: v.fleet,
            fire_types: v.fire_types,
            fires: v.fires,
            suppression: v.suppression,
            planning: v.planning,
        }),
        Err(invalid) => Err(to_error(invalid, &source, &origin, overrides)),
    }
}

struct Checked {
    name: String,
    seed: u64,
    ticks: u32,
    dt: f64,
    arena: Arena,
    obstacles: Vec<Segment>,
    fleet: Fleet,
    fire_types: Vec<FireType>,
    fires: Vec<ScheduledFire>,
    suppression: SuppressionModel,
    planning: Planning,
}

fn valid_name(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 64
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        && s != "."
        && s != ".."
}

/// Cells of the navigation grid over `arena` (at least one per axis).
fn grid_cells(arena: Arena) -> u64 {
    let along = |side: f64| (side / GRID_CELL_M).ceil().clamp(1.0, u32::MAX as f64) as u64;
    along(arena.width).saturating_mul(along(arena.height))
}

/// A value that must stay nonzero on the bus: a positive `f64` below `f32::MIN_POSITIVE` would
/// arrive as 0 (or a subnormal) at every process.
fn carried(v: f64, path: &FieldPath) -> Result<(), Invalid> {
    ensure(
        v == 0.0 || v.abs() >= f64::from(f32::MIN_POSITIVE),
        path,
        || {
            format!(
                "{} is too small to carry as f32 on the bus (nonzero values need a magnitude \
                 of at least {:e})",
                Num(v),
                f32::MIN_POSITIVE
            )
        },
    )
}

fn check(raw: &RawScenario, overrides: Overrides) -> Result<Checked, Invalid> {
    let root = FieldPath::root();
    ensure(valid_name(&raw.name), &root.key("name"), || {
        format!(
            "{:?} is not a usable name: 1 to 64 letters, digits, '-', '_' or '.'",
            raw.name
        )
    })?;
    ensure(
        (1..=u64::from(MAX_TICKS)).contains(&raw.ticks),
        &root.key("ticks"),
        || {
            format!(
                "must be at least 1 and at most {MAX_TICKS}, got {}",
                raw.ticks
            )
        },
    )?;
    let (dt_min, dt_max) = DT_RANGE;
    ensure(
        (dt_min..=dt_max).contains(&raw.dt.0),
        &root.key("dt"),
        || {
            format!(
                "seconds per tick must be positive, in [{dt_min}, {dt_max}], got {}",
                Num(raw.dt.0)
            )
        },
    )?;

    let arena_path = root.key("arena");
    for (field, v) in [("width", raw.arena.width.0), ("height", raw.arena.height.0)] {
        ensure(
            (1.0..=MAX_ARENA_SIDE).contains(&v),
            &arena_path.key(field),
            || {
                format!(
                    "must be positive, in [1, {MAX_ARENA_SIDE}] metres, got {}",
                    Num(v)
                )
            },
        )?;
    }
    let arena = Arena {
        width: raw.arena.width.0,
        height: raw.arena.height.0,
    };
    let cells = grid_cells(arena);
    ensure(cells <= MAX_GRID_CELLS, &arena_path, || {
        format!(
            "{} m × {} m is {cells} navigation cells of {GRID_CELL_M} m; at most {MAX_GRID_CELLS} \
             (the grid budget of every robot and of the Analyzer)",
            arena.width, arena.height
        )
    })?;
    let obstacles = check_obstacles(raw, arena)?;
    // Suppression first: fire intensities are checked against its threshold.
    let suppression = check_suppression(raw)?;
    let fire_types = check_fire_types(raw, arena, suppression)?;
    let names: Vec<&str> = fire_types.iter().map(|f| f.name.as_str()).collect();
    let fleet = check_fleet(raw, arena, &names, overrides)?;
    let fires = check_fires(raw, arena, &names, suppression)?;
    check_planning(raw)?;
    check_totals(raw, cells, &fire_types, &fleet)?;

    Ok(Checked {
        name: raw.name.clone(),
        seed: raw.seed,
        // In range: checked above.
        ticks: u32::try_from(raw.ticks).unwrap_or(MAX_TICKS),
        dt: raw.dt.0,
        arena,
        obstacles,
        fleet,
        fire_types,
        fires,
        suppression,
        planning: Planning {
            epoch_ticks: raw.planning.epoch_ticks,
            budget: raw.planning.budget.map(|b| b.0),
            objective: raw.planning.objective,
        },
    })
}

/// Why `p` is not in `arena`.
fn outside(arena: Arena, p: Point) -> String {
    format!(
        "({}, {}) lies outside the arena [0, {}] × [0, {}]",
        p.x, p.y, arena.width, arena.height
    )
}

/// The walls: both ends inside the arena, two distinct ends.
fn check_obstacles(raw: &RawScenario, arena: Arena) -> Result<Vec<Segment>, Invalid> {
    let mut obstacles = Vec::with_capacity(raw.obstacles.len());
    for (i, o) in raw.obstacles.iter().enumerate() {
        let p = FieldPath::root().key("obstacles").at(i);
        for (field, c) in [("from", o.from.0), ("to", o.to.0)] {
            ensure(arena.contains(c), &p.key(field), || outside(arena, c))?;
        }
        let seg = Segment::new(o.from.0, o.to.0);
        ensure(seg.length() > 0.0, &p, || {
            "a wall needs two distinct ends".to_owned()
        })?;
        obstacles.push(seg);
    }
    Ok(obstacles)
}

/// The suppression model: a step in (0, 1], a threshold in [0, 1).
fn check_suppression(raw: &RawScenario) -> Result<SuppressionModel, Invalid> {
    let sp = FieldPath::root().key("suppression");
    let suppression = SuppressionModel {
        step: raw.suppression.step.0,
        out_below: raw.suppression.out_below.0,
    };
    ensure(
        suppression.step > 0.0 && suppression.step <= 1.0,
        &sp.key("step"),
        || format!("must be in (0, 1], got {}", suppression.step),
    )?;
    ensure(
        (0.0..1.0).contains(&suppression.out_below),
        &sp.key("out_below"),
        || format!("must be in [0, 1), got {}", suppression.out_below),
    )?;
    Ok(suppression)
}

/// The scheduled fires: inside the arena, of a known type (`names`), burning above the
/// suppression threshold; sorted by tick.
fn check_fires(
    raw: &RawScenario,
    arena: Arena,
    names: &[&str],
    suppression: SuppressionModel,
) -> Result<Vec<ScheduledFire>, Invalid> {
    let mut fires = Vec::with_capacity(raw.fires.len());
    for (i, f) in raw.fires.iter().enumerate() {
        let p = FieldPath::root().key("fires").at(i);
        ensure(arena.contains(f.at.0), &p.key("at"), || {
            outside(arena, f.at.0)
        })?;
        let fire_type = names
            .iter()
            .position(|n| *n == f.fire_type)
            .ok_or_else(|| {
                Invalid::new(
                    p.key("type"),
                    format!(
                        "unknown fire type `{}` (known: {})",
                        f.fire_type,
                        names.join(", ")
                    ),
                )
            })?;
        ensure(
            f.intensity.0 > suppression.out_below && f.intensity.0 <= 1.0,
            &p.key("intensity"),
            || {
                format!(
                    "must be in ({}, 1] (above suppression.out_below), got {}",
                    suppression.out_below, f.intensity.0
                )
            },
        )?;
        fires.push(ScheduledFire {
            tick: f.tick,
            position: f.at.0,
            fire_type,
            intensity: f.intensity.0,
        });
    }
    // Stable: fires of one tick keep their file order, so their ids follow it.
    fires.sort_by_key(|f| f.tick);
    Ok(fires)
}

/// The planning settings: epochs of at least one tick, a positive budget if one is given.
fn check_planning(raw: &RawScenario) -> Result<(), Invalid> {
    let pp = FieldPath::root().key("planning");
    ensure(
        (1..=MAX_TICKS).contains(&raw.planning.epoch_ticks),
        &pp.key("epoch_ticks"),
        || {
            format!(
                "must be at least 1 and at most {MAX_TICKS}, got {}",
                raw.planning.epoch_ticks
            )
        },
    )?;
    if let Some(b) = raw.planning.budget {
        ensure(b.0 > 0.0 && b.0 <= MAX_BUDGET, &pp.key("budget"), || {
            format!("must be positive, in (0, {MAX_BUDGET}], got {}", Num(b.0))
        })?;
        carried(b.0, &pp.key("budget"))?;
    }
    Ok(())
}

/// What the parts add up to: the fires the arrivals bring over the run, and the navigation
/// grids of the whole swarm.
fn check_totals(
    raw: &RawScenario,
    cells: u64,
    fire_types: &[FireType],
    fleet: &Fleet,
) -> Result<(), Invalid> {
    let root = FieldPath::root();
    let expected: f64 = fire_types.iter().map(|f| f.arrival_rate).sum::<f64>() * raw.ticks as f64;
    ensure(
        expected <= MAX_EXPECTED_ARRIVALS,
        &root.key("fire_types"),
        || {
            format!(
                "the arrival rates bring {expected:.0} fires over {} ticks on average; at most \
             {MAX_EXPECTED_ARRIVALS}",
                raw.ticks
            )
        },
    )?;
    let swarm_cells = cells.saturating_mul(u64::from(fleet.count));
    ensure(
        swarm_cells <= MAX_SWARM_CELLS,
        &root.key("robots").key("count"),
        || {
            format!(
                "{} robots × {cells} navigation cells each = {swarm_cells} cells; at most \
                 {MAX_SWARM_CELLS} for the whole swarm (fewer robots or a smaller arena)",
                fleet.count
            )
        },
    )
}

fn check_fire_types(
    raw: &RawScenario,
    arena: Arena,
    suppression: SuppressionModel,
) -> Result<Vec<FireType>, Invalid> {
    let base = FieldPath::root().key("fire_types");
    ensure(!raw.fire_types.is_empty(), &base, || {
        "at least one fire type is needed".to_owned()
    })?;
    let mut out: Vec<FireType> = Vec::with_capacity(raw.fire_types.len());
    let half = arena.width.min(arena.height) / 2.0;
    for (i, f) in raw.fire_types.iter().enumerate() {
        let p = base.at(i);
        ensure(valid_name(&f.name), &p.key("name"), || {
            format!(
                "{:?} is not a usable name: letters, digits, '-', '_' or '.'",
                f.name
            )
        })?;
        ensure(
            !out.iter().any(|o| o.name == f.name),
            &p.key("name"),
            || format!("fire type `{}` is declared twice", f.name),
        )?;
        ensure(
            f.danger.0 > 0.0 && f.danger.0 <= 1.0,
            &p.key("danger"),
            || format!("danger is on the paper's scale (0, 1], got {}", f.danger.0),
        )?;
        ensure(
            f.radius.0 > 0.0 && f.radius.0 <= half,
            &p.key("radius"),
            || {
                format!(
                    "must be in (0, {half}] (half the arena's smaller side), got {}",
                    f.radius.0
                )
            },
        )?;
        carried(f.radius.0, &p.key("radius"))?;
        carried(f.danger.0, &p.key("danger"))?;
        for (field, v) in [
            ("growth", f.growth.0),
            ("growth_noise", f.growth_noise.0),
            ("arrival_rate", f.arrival_rate.0),
        ] {
            ensure((0.0..=1.0).contains(&v), &p.key(field), || {
                format!("must be in [0, 1] per tick, got {v}")
            })?;
        }
        if let Some(c) = f.crews {
            ensure((1..=MAX_CREWS).contains(&c), &p.key("crews"), || {
                format!(
                    "at least one robot must be able to work a fire: in [1, {MAX_CREWS}], got {c}"
                )
            })?;
        }
        let Span2(lo, hi) = f.initial_intensity;
        ensure(
            lo > suppression.out_below && hi <= 1.0,
            &p.key("initial_intensity"),
            || {
                format!(
                    "must lie in ({}, 1] (above suppression.out_below), got [{lo}, {hi}]",
                    suppression.out_below
                )
            },
        )?;
        out.push(FireType {
            name: f.name.clone(),
            danger: f.danger.0,
            radius: f.radius.0,
            growth: f.growth.0,
            growth_noise: f.growth_noise.0,
            arrival_rate: f.arrival_rate.0,
            initial_intensity: (lo, hi),
            crews: f.crews,
        });
    }
    Ok(out)
}

fn per_fire_type(
    table: &BTreeMap<String, Real>,
    names: &[&str],
    path: &FieldPath,
) -> Result<Vec<f64>, Invalid> {
    for (k, v) in table {
        ensure(names.contains(&k.as_str()), &path.key(k), || {
            format!("unknown fire type `{k}` (known: {})", names.join(", "))
        })?;
        ensure((0.0..=1.0).contains(&v.0), &path.key(k), || {
            format!("a probability must be in [0, 1], got {}", v.0)
        })?;
    }
    names
        .iter()
        .map(|n| {
            table
                .get(*n)
                .map(|v| v.0)
                .ok_or_else(|| Invalid::new(path.clone(), format!("no value for fire type `{n}`")))
        })
        .collect()
}

fn check_fleet(
    raw: &RawScenario,
    arena: Arena,
    fire_names: &[&str],
    overrides: Overrides,
) -> Result<Fleet, Invalid> {
    let base = FieldPath::root().key("robots");
    let fleet = &raw.robots;
    let spawn = check_spawn(fleet, arena, &base.key("spawn"))?;
    let tp = base.key("types");
    ensure(!fleet.types.is_empty(), &tp, || {
        "at least one robot type is needed".to_owned()
    })?;
    let by_count = fleet.types.iter().all(|t| t.count.is_some());
    let half = arena.width.min(arena.height) / 2.0;
    let mut weights = Vec::with_capacity(fleet.types.len());
    let mut types: Vec<RobotType> = Vec::with_capacity(fleet.types.len());
    for (i, t) in fleet.types.iter().enumerate() {
        let (ty, weight) = check_robot_type(t, &tp.at(i), &types, by_count, half, fire_names)?;
        weights.push(weight);
        types.push(ty);
    }
    if by_count && !overrides.robots {
        let sum: u64 = fleet
            .types
            .iter()
            .filter_map(|t| t.count)
            .map(u64::from)
            .sum();
        ensure(sum == u64::from(fleet.count), &base.key("count"), || {
            format!(
                "is {} but the robot types' counts add up to {sum}",
                fleet.count
            )
        })?;
    }
    ensure(
        fleet.count == 0 || weights.iter().sum::<f64>() > 0.0,
        &tp,
        || "the robot types' counts are all zero".to_owned(),
    )?;
    for (t, n) in types.iter_mut().zip(apportion(&weights, fleet.count)) {
        t.count = n;
    }
    Ok(Fleet {
        count: fleet.count,
        spawn,
        types,
    })
}

/// The spawn region at `sp`: both corners in the arena, `min` not beyond `max`.
fn check_spawn(fleet: &RawFleet, arena: Arena, sp: &FieldPath) -> Result<Region, Invalid> {
    let (min, max) = (fleet.spawn.min.0, fleet.spawn.max.0);
    ensure(arena.contains(min), &sp.key("min"), || {
        format!("spawn corner ({}, {}) lies outside the arena", min.x, min.y)
    })?;
    ensure(arena.contains(max), &sp.key("max"), || {
        format!("spawn corner ({}, {}) lies outside the arena", max.x, max.y)
    })?;
    ensure(min.x <= max.x && min.y <= max.y, sp, || {
        "spawn.min must not exceed spawn.max".to_owned()
    })?;
    Ok(Region { min, max })
}

/// One robot type at `p` (its count is set later; `before` are the types declared before it)
/// and its weight in the fleet: its `share`, or its `count` when every type gives one
/// (`by_count`). `half` is half the arena's smaller side; `fire_names` the fire types its
/// qualities and priors must name.
fn check_robot_type(
    t: &RawRobotType,
    p: &FieldPath,
    before: &[RobotType],
    by_count: bool,
    half: f64,
    fire_names: &[&str],
) -> Result<(RobotType, f64), Invalid> {
    ensure(valid_name(&t.name), &p.key("name"), || {
        format!(
            "{:?} is not a usable name: letters, digits, '-', '_' or '.'",
            t.name
        )
    })?;
    ensure(
        !before.iter().any(|o| o.name == t.name),
        &p.key("name"),
        || format!("robot type `{}` is declared twice", t.name),
    )?;
    let weight = match (t.share, t.count) {
        (Some(_), Some(_)) => {
            return Err(Invalid::new(
                p.key("share"),
                "give `share` or `count`, not both",
            ));
        }
        (None, None) => {
            return Err(Invalid::new(
                p.clone(),
                "give `share` (a weight) or `count`",
            ));
        }
        (Some(s), None) => {
            ensure(
                !by_count && s.0 > 0.0 && s.0 <= MAX_SHARE,
                &p.key("share"),
                || format!("must be positive, in (0, {MAX_SHARE}], got {}", Num(s.0)),
            )?;
            s.0
        }
        (None, Some(c)) => {
            ensure(by_count, &p.key("count"), || {
                "all robot types must use `count`, or all `share`".to_owned()
            })?;
            f64::from(c)
        }
    };
    ensure(
        t.radius.0 > 0.0 && t.radius.0 < half,
        &p.key("radius"),
        || {
            format!(
                "must be in (0, {half}) (half the arena's smaller side), got {}",
                t.radius.0
            )
        },
    )?;
    carried(t.radius.0, &p.key("radius"))?;
    for (field, v, max) in [
        ("speed", t.speed.0, MAX_SPEED),
        ("sensor_range", t.sensor_range.0, MAX_RANGE),
        ("suppression_range", t.suppression_range.0, MAX_RANGE),
        ("drain_per_metre", t.drain_per_metre.0, MAX_ENERGY),
        (
            "drain_per_suppression",
            t.drain_per_suppression.0,
            MAX_ENERGY,
        ),
    ] {
        ensure(v >= 0.0 && v <= max, &p.key(field), || {
            format!(
                "must not be negative nor exceed {max}: in [0, {max}], got {}",
                Num(v)
            )
        })?;
        carried(v, &p.key(field))?;
    }
    ensure(
        t.battery.0 > 0.0 && t.battery.0 <= MAX_ENERGY,
        &p.key("battery"),
        || {
            format!(
                "capacity must be positive, in (0, {MAX_ENERGY}], got {}",
                Num(t.battery.0)
            )
        },
    )?;
    carried(t.battery.0, &p.key("battery"))?;
    let quality = per_fire_type(&t.quality, fire_names, &p.key("quality"))?;
    let prior = per_fire_type(&t.prior, fire_names, &p.key("prior"))?;
    let ty = RobotType {
        name: t.name.clone(),
        count: 0,
        radius: t.radius.0,
        speed: t.speed.0,
        sensor_range: t.sensor_range.0,
        suppression_range: t.suppression_range.0,
        battery: t.battery.0,
        drain_per_metre: t.drain_per_metre.0,
        drain_per_suppression: t.drain_per_suppression.0,
        quality,
        prior,
    };
    Ok((ty, weight))
}

/// Splits `total` in proportion to `weights` by largest remainder (ties to the earlier type);
/// exact when the weights are counts that already add up to `total`.
fn apportion(weights: &[f64], total: u32) -> Vec<u32> {
    let sum: f64 = weights.iter().sum();
    if sum <= 0.0 || sum.is_nan() {
        return vec![0; weights.len()];
    }
    let quotas: Vec<f64> = weights.iter().map(|w| w * f64::from(total) / sum).collect();
    let mut counts: Vec<u32> = quotas.iter().map(|q| q.floor() as u32).collect();
    // In u64: rounding may make the floors add up past `total` (an override up to u32::MAX).
    let assigned: u64 = counts.iter().map(|&c| u64::from(c)).sum();
    let mut order: Vec<usize> = (0..weights.len()).collect();
    order.sort_by(|&i, &j| {
        let (fi, fj) = (quotas[i] - quotas[i].floor(), quotas[j] - quotas[j].floor());
        fj.total_cmp(&fi).then(i.cmp(&j))
    });
    for &i in order
        .iter()
        .cycle()
        .take(usize::try_from(u64::from(total).saturating_sub(assigned)).unwrap_or(0))
    {
        counts[i] = counts[i].saturating_add(1);
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"name = "t"
seed = 1
ticks = 100
dt = 0.5

[arena]
width = 50.0
height = 40.0

[[obstacles]]
from = [25.0, 5.0]
to = [25.0, 35.0]

[robots]
count = 4
spawn = { min = [2.0, 2.0], max = [10.0, 38.0] }

[[robots.types]]
name = "a"
count = 3
radius = 0.4
speed = 1.0
sensor_range = 20.0
suppression_range = 2.0
battery = 100.0
drain_per_metre = 1.0
drain_per_suppression = 0.1
quality = { grass = 0.8, oil = 0.2 }
prior = { grass = 0.5, oil = 0.5 }

[[robots.types]]
name = "b"
count = 1
radius = 0.4
speed = 1.0
sensor_range = 20.0
suppression_range = 2.0
battery = 100.0
drain_per_metre = 1.0
drain_per_suppression = 0.1
quality = { grass = 0.3, oil = 0.9 }
prior = { grass = 0.5, oil = 0.5 }

[[fire_types]]
name = "grass"
danger = 0.3
radius = 4.0
growth = 0.02
growth_noise = 0.01
initial_intensity = [0.3, 0.5]

[[fire_types]]
name = "oil"
danger = 0.9
radius = 3.0
growth = 0.01
growth_noise = 0.0
arrival_rate = 0.001
initial_intensity = [0.3, 0.5]
crews = 3

[[fires]]
at = [40.0, 20.0]
type = "oil"
intensity = 0.5

[[fires]]
tick = 5
at = [10.0, 20.0]
type = "grass"
intensity = 0.5

[suppression]
step = 0.01
out_below = 0.02

[planning]
epoch_ticks = 10
budget = 50.0
objective = "saturating"
"#;

    fn edit(from: &str, to: &str) -> String {
        assert!(BASE.contains(from), "{from}");
        BASE.replacen(from, to, 1)
    }

    /// 1-based line of the first occurrence of `needle` in `text`.
    fn line_of(text: &str, needle: &str) -> usize {
        let at = text.find(needle).unwrap();
        text[..at].matches('\n').count() + 1
    }

    fn err(text: &str) -> ScenarioError {
        Scenario::from_toml(text, "x.toml").unwrap_err()
    }

    /// The error names `field`, on the line where `needle` is written.
    fn assert_at(e: &ScenarioError, field: &str, text: &str, needle: &str, reason: &str) {
        assert_eq!(e.field(), Some(field), "{e}");
        let loc = e.location().unwrap_or_else(|| panic!("no location: {e}"));
        assert_eq!(loc.line, line_of(text, needle), "{e}");
        let shown = e.to_string();
        assert!(
            shown.starts_with(&format!(
                "x.toml:{}:{}: field `{field}`: ",
                loc.line, loc.column
            )),
            "{shown}"
        );
        assert!(shown.contains(reason), "{shown} lacks {reason:?}");
    }

    #[test]
    fn the_base_scenario_is_valid_and_read_right() {
        let s = Scenario::from_toml(BASE, "x.toml").unwrap();
        assert_eq!(s.name(), "t");
        assert_eq!((s.seed(), s.ticks(), s.dt()), (1, 100, 0.5));
        assert_eq!(
            s.arena(),
            Arena {
                width: 50.0,
                height: 40.0
            }
        );
        assert_eq!(s.obstacles().len(), 1);
        assert_eq!(s.fleet().count, 4);
        assert_eq!(s.fleet().types[0].count, 3);
        assert_eq!(s.fleet().types[1].quality, vec![0.3, 0.9]);
        assert_eq!(s.fleet().types[0].prior, vec![0.5, 0.5]);
        assert_eq!(s.fleet().type_of(2), Some(0));
        assert_eq!(s.fleet().type_of(3), Some(1));
        assert_eq!(s.fleet().type_of(4), None);
        assert_eq!(s.fire_types()[1].crews, Some(3));
        assert_eq!(s.fire_types()[0].crews, None);
        assert_eq!(s.fire_types()[0].arrival_rate, 0.0);
        assert_eq!(s.fire_type_index("oil"), Some(1));
        assert_eq!(s.scheduled_fires()[1].tick, 5);
        assert_eq!(s.scheduled_fires()[0].fire_type, 1);
        assert_eq!(s.planning().budget, Some(50.0));
        assert_eq!(s.planning().objective, Objective::Saturating);
        assert!(s.validate(4).is_ok());
    }

    #[test]
    fn unknown_field() {
        let text = edit("count = 4\n", "count = 4\ncolour = \"red\"\n");
        assert_at(
            &err(&text),
            "robots.colour",
            &text,
            "colour",
            "unknown field `colour`",
        );
        let text = edit("type = \"oil\"", "type = \"oil\"\nsize = 3");
        assert_at(
            &err(&text),
            "fires[0].size",
            &text,
            "size = 3",
            "unknown field",
        );
    }

    #[test]
    fn negative_count() {
        let text = edit("count = 4", "count = -4");
        assert_at(&err(&text), "robots.count", &text, "count = -4", "-4");
        let text = edit("epoch_ticks = 10", "epoch_ticks = -1");
        assert_at(
            &err(&text),
            "planning.epoch_ticks",
            &text,
            "epoch_ticks",
            "-1",
        );
    }

    #[test]
    fn nan_and_infinity() {
        let text = edit("width = 50.0", "width = nan");
        assert_at(&err(&text), "arena.width", &text, "width = nan", "finite");
        let text = edit("speed = 1.0", "speed = inf");
        assert_at(
            &err(&text),
            "robots.types[0].speed",
            &text,
            "speed = inf",
            "finite",
        );
        let text = edit("to = [25.0, 35.0]", "to = [25.0, -inf]");
        // A bad coordinate is reported at its [x, y] pair.
        assert_at(&err(&text), "obstacles[0].to", &text, "-inf", "finite");
    }

    #[test]
    fn wrong_type_and_shape() {
        let text = edit("ticks = 100", "ticks = \"many\"");
        assert_at(&err(&text), "ticks", &text, "ticks =", "invalid type");
        let text = edit("from = [25.0, 5.0]", "from = [25.0, 5.0, 1.0]");
        assert_at(
            &err(&text),
            "obstacles[0].from",
            &text,
            "from =",
            "expected [x, y]",
        );
        let text = edit("objective = \"saturating\"", "objective = \"maximal\"");
        assert_at(
            &err(&text),
            "planning.objective",
            &text,
            "objective",
            "unknown variant",
        );
        let text = edit(
            "initial_intensity = [0.3, 0.5]",
            "initial_intensity = [0.5, 0.3]",
        );
        assert_at(
            &err(&text),
            "fire_types[0].initial_intensity",
            &text,
            "initial_intensity",
            "low",
        );
    }

    #[test]
    fn missing_field() {
        let text = edit("dt = 0.5\n", "");
        let e = err(&text);
        assert_eq!(e.field(), Some("dt"));
        assert!(e.to_string().contains("required field is missing"), "{e}");
        let text = edit("battery = 100.0\n", "");
        assert_at(
            &err(&text),
            "robots.types[0].battery",
            &text,
            "[[robots.types]]",
            "missing",
        );
    }

    #[test]
    fn obstacle_outside_the_arena() {
        let text = edit("to = [25.0, 35.0]", "to = [25.0, 45.0]");
        assert_at(
            &err(&text),
            "obstacles[0].to",
            &text,
            "to = [25.0, 45.0]",
            "outside the arena",
        );
        let text = edit("to = [25.0, 35.0]", "to = [25.0, 5.0]");
        assert_at(
            &err(&text),
            "obstacles[0]",
            &text,
            "[[obstacles]]",
            "two distinct ends",
        );
    }

    #[test]
    fn spawn_region_outside_the_arena() {
        let text = edit("max = [10.0, 38.0]", "max = [10.0, 48.0]");
        assert_at(
            &err(&text),
            "robots.spawn.max",
            &text,
            "max = [10.0, 48.0]",
            "outside",
        );
        let text = edit("min = [2.0, 2.0]", "min = [12.0, 2.0]");
        assert_at(
            &err(&text),
            "robots.spawn",
            &text,
            "spawn =",
            "must not exceed",
        );
    }

    #[test]
    fn unknown_fire_type_references() {
        let text = edit("type = \"oil\"", "type = \"gas\"");
        assert_at(
            &err(&text),
            "fires[0].type",
            &text,
            "type = \"gas\"",
            "unknown fire type `gas`",
        );
        let text = edit(
            "quality = { grass = 0.8, oil = 0.2 }",
            "quality = { grass = 0.8, oil = 0.2, gas = 0.1 }",
        );
        assert_at(
            &err(&text),
            "robots.types[0].quality.gas",
            &text,
            "gas = 0.1",
            "known: grass, oil",
        );
        let text = edit(
            "prior = { grass = 0.5, oil = 0.5 }",
            "prior = { grass = 0.5 }",
        );
        assert_at(
            &err(&text),
            "robots.types[0].prior",
            &text,
            "prior = { grass = 0.5 }",
            "`oil`",
        );
    }

    #[test]
    fn values_out_of_range() {
        let cases = [
            (
                "quality = { grass = 0.8",
                "quality = { grass = 1.8",
                "robots.types[0].quality.grass",
                "[0, 1]",
            ),
            (
                "danger = 0.3",
                "danger = 0.0",
                "fire_types[0].danger",
                "(0, 1]",
            ),
            ("dt = 0.5", "dt = 0.0", "dt", "positive"),
            ("ticks = 100", "ticks = 0", "ticks", "at least 1"),
            (
                "radius = 0.4",
                "radius = 0.0",
                "robots.types[0].radius",
                "(0, 20)",
            ),
            (
                "battery = 100.0",
                "battery = -1.0",
                "robots.types[0].battery",
                "positive",
            ),
            (
                "growth = 0.02",
                "growth = 2.0",
                "fire_types[0].growth",
                "[0, 1]",
            ),
            (
                "arrival_rate = 0.001",
                "arrival_rate = 3.0",
                "fire_types[1].arrival_rate",
                "[0, 1]",
            ),
            (
                "crews = 3",
                "crews = 0",
                "fire_types[1].crews",
                "at least one",
            ),
            (
                "intensity = 0.5",
                "intensity = 0.01",
                "fires[0].intensity",
                "out_below",
            ),
            ("step = 0.01", "step = 0.0", "suppression.step", "(0, 1]"),
            (
                "budget = 50.0",
                "budget = -5.0",
                "planning.budget",
                "positive",
            ),
            ("name = \"t\"", "name = \"../etc\"", "name", "usable name"),
        ];
        for (from, to, field, reason) in cases {
            let text = edit(from, to);
            assert_at(&err(&text), field, &text, to, reason);
        }
    }

    #[test]
    fn values_beyond_what_the_runtime_carries() {
        // Each: the edit, the field, a part of the reason that states the allowed range.
        let cases = [
            ("dt = 0.5", "dt = 1e20", "dt", "[0.001, 3600]"),
            ("dt = 0.5", "dt = 1e39", "dt", "[0.001, 3600]"),
            ("dt = 0.5", "dt = 1e-50", "dt", "[0.001, 3600]"),
            (
                "ticks = 100",
                "ticks = 4294967295",
                "ticks",
                "at most 1000000",
            ),
            (
                "speed = 1.0",
                "speed = 1e39",
                "robots.types[0].speed",
                "[0, 1000]",
            ),
            (
                "sensor_range = 20.0",
                "sensor_range = 1e300",
                "robots.types[0].sensor_range",
                "[0, 100000]",
            ),
            (
                "battery = 100.0",
                "battery = 1e10",
                "robots.types[0].battery",
                "(0, 1000000]",
            ),
            (
                "drain_per_metre = 1.0",
                "drain_per_metre = 1e-300",
                "robots.types[0].drain_per_metre",
                "f32",
            ),
            (
                "radius = 0.4",
                "radius = 1e-45",
                "robots.types[0].radius",
                "too small to carry as f32",
            ),
            (
                "width = 50.0",
                "width = 20000.0",
                "arena.width",
                "[1, 10000]",
            ),
            ("width = 50.0", "width = 0.5", "arena.width", "[1, 10000]"),
            (
                "crews = 3",
                "crews = 4000000000",
                "fire_types[1].crews",
                "[1, 1000000]",
            ),
            (
                "budget = 50.0",
                "budget = 1e30",
                "planning.budget",
                "(0, 1000000000]",
            ),
            (
                "epoch_ticks = 10",
                "epoch_ticks = 4000000",
                "planning.epoch_ticks",
                "at most 1000000",
            ),
        ];
        for (from, to, field, reason) in cases {
            let text = edit(from, to);
            assert_at(&err(&text), field, &text, to, reason);
        }
    }

    #[test]
    fn the_grid_budget_bounds_arena_and_swarm() {
        // 2000 m × 2000 m: 4 million cells, over the per-grid budget.
        let text = edit(
            "width = 50.0\nheight = 40.0",
            "width = 2000.0\nheight = 2000.0",
        );
        let text = text.replace("to = [25.0, 35.0]", "to = [25.0, 1500.0]");
        assert_at(
            &err(&text),
            "arena",
            &text,
            "[arena]",
            "4000000 navigation cells",
        );
        // 1000 m × 1000 m fits one grid, but not 2048 robots' grids.
        let text = edit(
            "width = 50.0\nheight = 40.0",
            "width = 1000.0\nheight = 1000.0",
        );
        let s = Scenario::from_toml(&text, "x.toml").unwrap();
        assert!(s.with_overrides(Some(268), None, None).is_ok());
        let e = s.with_overrides(Some(2048), None, None).unwrap_err();
        assert_eq!(e.field(), Some("robots.count"));
        assert!(e.to_string().contains("at most 268435456"), "{e}");
        // The budget's cell is the one the robots and the Analyzer use.
        assert_eq!(
            robot_proc::controller::ControllerConfig::default().cell_size,
            GRID_CELL_M
        );
        assert_eq!(
            analyzer_proc::config::GridConfig::default().cell_size,
            GRID_CELL_M
        );
    }

    #[test]
    fn arrivals_are_bounded_over_the_run() {
        let text = edit("arrival_rate = 0.001", "arrival_rate = 0.5");
        let text = text.replace("ticks = 100", "ticks = 1000000");
        let e = err(&text);
        assert_eq!(e.field(), Some("fire_types"), "{e}");
        assert!(e.to_string().contains("500000 fires"), "{e}");
    }

    #[test]
    fn special_and_huge_files_are_refused_by_name() {
        let e = Scenario::from_path(Path::new("/dev/zero")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "/dev/zero: cannot read the scenario: not a regular file but a character device"
        );
        let dir = tempfile::tempdir().unwrap();
        let e = Scenario::from_path(dir.path()).unwrap_err();
        assert!(e.to_string().ends_with("a directory"), "{e}");
        let big = dir.path().join("big.toml");
        let mut text = BASE.to_owned();
        while text.len() as u64 <= MAX_SCENARIO_BYTES {
            text.push_str("# padding padding padding padding padding padding padding\n");
        }
        std::fs::write(&big, &text).unwrap();
        let e = Scenario::from_path(&big).unwrap_err();
        assert!(
            e.to_string()
                .contains("larger than the limit of 1048576 bytes"),
            "{e}"
        );
    }

    /// Fields of BASE whose value the property tests replace.
    const NUMBERS: [&str; 20] = [
        "dt = 0.5",
        "ticks = 100",
        "width = 50.0",
        "height = 40.0",
        "count = 4",
        "count = 3",
        "radius = 0.4",
        "speed = 1.0",
        "sensor_range = 20.0",
        "suppression_range = 2.0",
        "battery = 100.0",
        "drain_per_metre = 1.0",
        "danger = 0.3",
        "radius = 4.0",
        "growth = 0.02",
        "arrival_rate = 0.001",
        "crews = 3",
        "step = 0.01",
        "epoch_ticks = 10",
        "budget = 50.0",
    ];

    fn number_text() -> impl proptest::strategy::Strategy<Value = String> {
        use proptest::prelude::*;
        prop_oneof![
            any::<f64>().prop_map(|v| format!("{v:e}")),
            any::<i64>().prop_map(|v| v.to_string()),
            any::<u64>().prop_map(|v| v.to_string()),
            prop::sample::select(vec![
                "1e39",
                "-1e39",
                "1e-50",
                "1e-45",
                "1e20",
                "4294967295",
                "4294967296",
                "0",
                "-0.0",
                "inf",
                "nan",
                "1e308",
                "5e-324",
                "3.4028235e38",
                "1.1754943e-38",
            ])
            .prop_map(str::to_owned),
        ]
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 256,
            rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x5ce7a),
            failure_persistence: None,
            ..proptest::prelude::ProptestConfig::default()
        })]

        /// Any value in any numeric field: an error naming that field, or a scenario whose map
        /// message the bus accepts (nothing that overflows or vanishes as f32 gets through),
        /// and overrides that are checked again without a panic.
        #[test]
        fn any_number_is_refused_by_field_or_carried(
            which in 0..NUMBERS.len(),
            value in number_text(),
            robots in proptest::prelude::any::<u32>(),
            ticks in proptest::prelude::any::<u32>(),
        ) {
            let field = NUMBERS[which];
            let key = field.split(" = ").next().unwrap();
            let text = edit(field, &format!("{key} = {value}"));
            match Scenario::from_toml(&text, "x.toml") {
                Err(e) => {
                    let shown = e.to_string();
                    proptest::prop_assert!(shown.starts_with("x.toml:"), "{shown}");
                }
                Ok(s) => {
                    if s.validate_capacity(&crate::config::bus_capacity()).is_ok() {
                        let mut map = crate::wire::world_map(&s);
                        map.meta.schema = bus::SCHEMA_VERSION;
                        let limits = bus::Limits { robots: s.fleet().count };
                        proptest::prop_assert_eq!(bus::Validate::validate(&map, &limits), Ok(()));
                    }
                    let _ = s.with_overrides(Some(robots), Some(ticks), Some(u64::MAX));
                }
            }
        }

        /// Arbitrary text never panics the parser or the error locator.
        #[test]
        fn any_text_is_parsed_or_refused(text in "\\PC{0,300}", cut in 0..BASE.len()) {
            let _ = Scenario::from_toml(&text, "x.toml");
            let spliced = format!("{}{text}", BASE.get(..cut).unwrap_or(BASE));
            let _ = Scenario::from_toml(&spliced, "x.toml");
        }
    }

    #[test]
    fn duplicate_names_and_share_count_mixups() {
        let text = edit("name = \"b\"", "name = \"a\"");
        assert_at(
            &err(&text),
            "robots.types[1].name",
            &text,
            "name = \"a\"\ncount = 1",
            "twice",
        );
        let text = edit("count = 1\n", "share = 1.0\n");
        // Mixing `share` and `count` is reported at the first `count`.
        assert_at(
            &err(&text),
            "robots.types[0].count",
            &text,
            "count = 3",
            "all robot types must use",
        );
        let text = edit("count = 3\n", "count = 3\nshare = 1.0\n");
        assert_at(
            &err(&text),
            "robots.types[0].share",
            &text,
            "share = 1.0",
            "not both",
        );
        let text = edit("count = 4", "count = 5");
        assert_at(
            &err(&text),
            "robots.count",
            &text,
            "count = 5",
            "add up to 4",
        );
    }

    #[test]
    fn syntax_errors_have_a_line() {
        let text = edit("height = 40.0", "height = ");
        let e = err(&text);
        assert!(matches!(e, ScenarioError::Syntax { .. }), "{e}");
        assert_eq!(e.location().unwrap().line, line_of(&text, "height ="));
        assert!(e.to_string().starts_with("x.toml:"), "{e}");
    }

    #[test]
    fn unreadable_file() {
        let e = Scenario::from_path(Path::new("/nonexistent/x.toml")).unwrap_err();
        assert!(matches!(e, ScenarioError::Read { .. }));
        assert!(
            e.to_string()
                .starts_with("/nonexistent/x.toml: cannot read"),
            "{e}"
        );
    }

    #[test]
    fn more_robots_than_the_bus_holds() {
        let s = Scenario::from_toml(BASE, "x.toml").unwrap();
        let e = s.validate(3).unwrap_err();
        assert_at(
            &e,
            "robots.count",
            BASE,
            "count = 4",
            "exceed the bus maximum of 3",
        );
        // An override has no line in the file; it says so.
        let big = s.with_overrides(Some(10), None, None).unwrap();
        let e = big.validate(8).unwrap_err();
        assert_eq!(e.field(), Some("robots.count"));
        assert_eq!(e.location(), None);
        assert_eq!(
            e.to_string(),
            "x.toml: field `robots.count`: 10 robots exceed the bus maximum of 8 (value set by override)"
        );
        // The other fixed sizes of the bus.
        let tight = Capacity {
            robots: 100,
            obstacles: 8,
            robot_types: 1,
            fire_types: 8,
        };
        let e = s.validate_capacity(&tight).unwrap_err();
        assert_at(
            &e,
            "robots.types[1]",
            BASE,
            // An array-of-tables entry is located at its header.
            "[[robots.types]]\nname = \"b\"",
            "2 robot types exceed",
        );
        assert!(
            s.validate_capacity(&Capacity {
                robot_types: 2,
                ..tight
            })
            .is_ok()
        );
    }

    #[test]
    fn overrides_are_validated_again() {
        let s = Scenario::from_toml(BASE, "x.toml").unwrap();
        let o = s.with_overrides(Some(9), Some(7), Some(99)).unwrap();
        assert_eq!((o.fleet().count, o.ticks(), o.seed()), (9, 7, 99));
        // Per-type counts 3 : 1 rescaled to 9 robots by largest remainder.
        let counts: Vec<u32> = o.fleet().types.iter().map(|t| t.count).collect();
        assert_eq!(counts, vec![7, 2]);
        let e = s.with_overrides(None, Some(0), None).unwrap_err();
        assert_eq!(e.field(), Some("ticks"));
        assert!(e.to_string().contains("(value set by override)"), "{e}");
        // Zero robots is a valid run (the "no robots at all" comparison).
        assert_eq!(
            s.with_overrides(Some(0), None, None).unwrap().fleet().count,
            0
        );
    }

    #[test]
    fn apportion_is_exact_and_complete() {
        assert_eq!(
            apportion(&[0.35, 0.2, 0.15, 0.3], 100),
            vec![35, 20, 15, 30]
        );
        assert_eq!(
            apportion(&[30.0, 25.0, 20.0, 25.0], 100),
            vec![30, 25, 20, 25]
        );
        for n in 0..50 {
            assert_eq!(apportion(&[0.3, 0.3, 0.4], n).iter().sum::<u32>(), n);
        }
        assert_eq!(apportion(&[1.0, 1.0], 3), vec![2, 1]);
    }

    #[test]
    fn paper_scenario_is_the_papers_experiment() {
        let s = Scenario::paper().unwrap();
        s.validate(100).unwrap();
        assert_eq!(s.name(), "paper");
        assert_eq!(s.fleet().count, 100);
        assert_eq!(s.fleet().types.iter().map(|t| t.count).sum::<u32>(), 100);
        assert_eq!(s.scheduled_fires().len(), 5);
        assert!(s.scheduled_fires().iter().all(|f| f.tick == 0));
        assert_eq!(s.ticks(), 2000);
        assert_eq!(s.obstacles().len(), 1);
        // An honest allocation problem: dangers differ, qualities differ by fire type, and the
        // priors are wrong somewhere.
        let dangers: Vec<f64> = s.fire_types().iter().map(|f| f.danger).collect();
        assert!(dangers.windows(2).any(|d| d[0] != d[1]));
        // Each fire type has its own best robot type.
        let best: Vec<usize> = (0..s.fire_types().len())
            .map(|k| {
                (0..s.fleet().types.len())
                    .max_by(|&a, &b| {
                        s.fleet().types[a].quality[k].total_cmp(&s.fleet().types[b].quality[k])
                    })
                    .unwrap()
            })
            .collect();
        let mut distinct = best.clone();
        distinct.sort_unstable();
        distinct.dedup();
        assert_eq!(distinct.len(), s.fire_types().len(), "best types {best:?}");
        assert!(s.fleet().types.iter().any(|t| t.quality != t.prior));
        // Some fires lie behind the wall from where the robots start.
        let wall = s.obstacles()[0];
        let spawn = s.fleet().spawn;
        let centre = Point::new(
            (spawn.min.x + spawn.max.x) / 2.0,
            (spawn.min.y + spawn.max.y) / 2.0,
        );
        let hidden = s
            .scheduled_fires()
            .iter()
            .filter(|f| wall.intersects(&Segment::new(centre, f.position)))
            .count();
        assert!(hidden >= 2, "{hidden} fires behind the wall");
    }

    #[test]
    fn shipped_scenarios_load() {
        for (text, name, robots, ticks) in [
            (include_str!("../../scenarios/small.toml"), "small", 20, 300),
            (
                include_str!("../../scenarios/arrivals.toml"),
                "arrivals",
                40,
                1500,
            ),
        ] {
            let s = Scenario::from_toml(text, name).unwrap();
            s.validate(100).unwrap();
            assert_eq!(
                (s.name(), s.fleet().count, s.ticks()),
                (name, robots, ticks)
            );
        }
        let s = Scenario::from_toml(include_str!("../../scenarios/arrivals.toml"), "a").unwrap();
        assert!(s.fire_types().iter().all(|f| f.arrival_rate > 0.0));
    }
}

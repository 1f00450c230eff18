//! Occupancy grid over the arena, grid A* (8-connected, no corner cutting) and line-of-sight
//! smoothing against the true wall segments.
//!
//! Safety argument, kept true by [`GridSpec::validate`]: a cell is free only if its centre keeps
//! `clearance = robot_radius + margin` from every wall and from the arena border, and
//! `margin ≥ cell_size / √2`. Every point of a grid leg (orthogonal, or diagonal with both side
//! cells free) lies within `cell_size / √2` of a free centre, so grid legs keep at least the robot
//! radius from every wall; smoothed shortcuts are accepted only if they keep the full clearance,
//! checked exactly against the segments.

use std::collections::VecDeque;

use pathfinding::directed::astar::astar;
use thiserror::Error;

use crate::map::{Map, MapError};
use crate::point::{Point, distance};
use crate::segment::Segment;

/// How the grid is laid over the arena.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    /// Radius of the robot's disc, metres.
    pub robot_radius: f64,
    /// Edge of one square cell, metres (0.5–1 m suits a 100 m arena).
    pub cell_size: f64,
    /// Extra distance kept from walls beyond the radius, metres; at least `cell_size / √2`.
    pub margin: f64,
    /// How far a start or goal inside an inflated wall may be moved to the nearest free cell.
    pub max_snap: f64,
}

impl GridSpec {
    /// Defaults for a robot of the given radius: 1 m cells, 0.75 m margin, 3 m snapping.
    /// 1 m cells made A* around a wall 3–13× cheaper than 0.5 m cells on a 100 m arena
    /// (p50 ratios, three side-by-side runs of robot-proc's `examples/nav_timing.rs`); use
    /// 0.5 m cells (margin ≥ 0.36 m) for passages narrower than about 2 × (radius + 0.75 m).
    pub fn for_radius(robot_radius: f64) -> Self {
        Self {
            robot_radius,
            cell_size: 1.0,
            margin: 0.75,
            max_snap: 3.0,
        }
    }

    /// Rejects settings under which the grid could not keep the robot off the walls.
    pub fn validate(&self) -> Result<(), NavError> {
        let checks = [
            ("robot_radius", self.robot_radius, self.robot_radius >= 0.0),
            ("cell_size", self.cell_size, self.cell_size > 0.0),
            ("margin", self.margin, self.margin >= 0.0),
            ("max_snap", self.max_snap, self.max_snap >= 0.0),
        ];
        for (field, value, ok) in checks {
            if !(value.is_finite() && ok) {
                return Err(NavError::Config {
                    field,
                    reason: format!(
                        "must be a finite, non-negative (cell_size: positive) length, got {value}"
                    ),
                });
            }
        }
        let needed = self.cell_size / std::f64::consts::SQRT_2;
        if self.margin < needed {
            return Err(NavError::Config {
                field: "margin",
                reason: format!(
                    "{} m < cell_size/√2 = {needed:.3} m: grid legs could graze walls",
                    self.margin
                ),
            });
        }
        Ok(())
    }
}

/// Why a grid or navigator could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum NavError {
    /// The map itself is malformed.
    #[error(transparent)]
    Map(#[from] MapError),
    /// A grid or navigation setting is out of range.
    #[error("navigation setting `{field}`: {reason}")]
    Config {
        /// The setting's name.
        field: &'static str,
        /// Why it is rejected.
        reason: String,
    },
    /// The grid would be too large to index.
    #[error("a {cols}×{rows} grid is too large; use larger cells")]
    TooLarge {
        /// Columns the grid would need.
        cols: usize,
        /// Rows the grid would need.
        rows: usize,
    },
}

/// Why no path was produced. These are outcomes, not faults: the robot reports `Unreachable`.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum PlanError {
    /// A coordinate was NaN or infinite.
    #[error("`{which}` is not a finite point")]
    NotFinite {
        /// `"from"` or `"to"`.
        which: &'static str,
    },
    /// The start is walled in: no free cell in reach of a clear straight line.
    #[error("no free cell within {max_snap} m of the start {start} is in clear sight")]
    StartEnclosed {
        /// The start point.
        start: Point,
        /// The snapping bound used.
        max_snap: f64,
    },
    /// No free cell near the goal is connected to the start.
    #[error("goal {goal} cannot be reached from {start}")]
    Unreachable {
        /// The start point.
        start: Point,
        /// The goal point.
        goal: Point,
    },
}

/// A smoothed path, from the robot's position to the goal (or to the free point nearest to it).
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    /// Corner points to drive through; the first is the start, the last the end point.
    pub waypoints: Vec<Point>,
    /// Total length of the polyline, metres.
    pub length: f64,
    /// The start lay in an inflated wall and was moved to the nearest free cell centre.
    pub start_snapped: bool,
    /// The goal lay in an inflated wall (or a pocket cut off from the start); the path ends at
    /// the nearest connected free cell centre in clear sight of it instead.
    pub goal_snapped: bool,
}

impl Path {
    /// The point the path ends at.
    pub fn end(&self) -> Point {
        self.waypoints.last().copied().unwrap_or_default()
    }
}

/// Cells that are not free belong to no component.
const NO_COMPONENT: u32 = u32::MAX;

const DIRECTIONS: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

/// Occupancy grid of one map for one robot size. Build it once per map; planning reads it only.
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    map: Map,
    spec: GridSpec,
    clearance: f64,
    cols: usize,
    rows: usize,
    free: Vec<bool>,
    /// Connected component of each free cell, so that unreachable goals are known in O(1)
    /// instead of after an exhaustive search.
    component: Vec<u32>,
    /// Move costs in integer millimetres (A* needs an `Ord` cost).
    orthogonal_cost: u64,
    diagonal_cost: u64,
}

impl OccupancyGrid {
    /// Rasterises the map: a cell is free when its centre keeps `robot_radius + margin` from
    /// every wall and from the arena border. Cost: O(cells + Σ cells under each wall's inflated
    /// bounding box), then one flood fill to label connected free space.
    pub fn new(map: Map, spec: GridSpec) -> Result<Self, NavError> {
        map.validate()?;
        spec.validate()?;
        let cell = spec.cell_size;
        let cols = (map.width / cell).ceil().max(1.0) as usize;
        let rows = (map.height / cell).ceil().max(1.0) as usize;
        let too_large = || NavError::TooLarge { cols, rows };
        let cells = cols.checked_mul(rows).ok_or_else(too_large)?;
        if cells >= NO_COMPONENT as usize {
            return Err(too_large());
        }
        let clearance = spec.robot_radius + spec.margin;
        let mut grid = Self {
            map,
            spec,
            clearance,
            cols,
            rows,
            free: vec![false; cells],
            component: vec![NO_COMPONENT; cells],
            orthogonal_cost: (cell * 1000.0).round().max(1.0) as u64,
            diagonal_cost: (cell * 1000.0 * std::f64::consts::SQRT_2).round().max(1.0) as u64,
        };
        for row in 0..rows {
            for col in 0..cols {
                let Point { x, y } = grid.centre_of(col, row);
                grid.free[row * cols + col] = x >= clearance
                    && y >= clearance
                    && x <= grid.map.width - clearance
                    && y <= grid.map.height - clearance;
            }
        }
        for segment in &grid.map.obstacles {
            let (lo_x, hi_x) = (segment.a.x.min(segment.b.x), segment.a.x.max(segment.b.x));
            let (lo_y, hi_y) = (segment.a.y.min(segment.b.y), segment.a.y.max(segment.b.y));
            let (c0, r0) = grid.cell_coords(Point::new(lo_x - clearance, lo_y - clearance));
            let (c1, r1) = grid.cell_coords(Point::new(hi_x + clearance, hi_y + clearance));
            for row in r0..=r1 {
                for col in c0..=c1 {
                    let centre = grid.centre_of(col, row);
                    if segment.distance_to(centre) < clearance {
                        grid.free[row * cols + col] = false;
                    }
                }
            }
        }
        grid.component = grid.label_components();
        Ok(grid)
    }

    /// Labels connected free space with the same moves A* may take.
    fn label_components(&self) -> Vec<u32> {
        let mut component = vec![NO_COMPONENT; self.free.len()];
        let mut next = 0u32;
        let mut queue = VecDeque::new();
        for start in 0..self.free.len() {
            if !self.free[start] || component[start] != NO_COMPONENT {
                continue;
            }
            component[start] = next;
            queue.push_back(start as u32);
            while let Some(cell) = queue.pop_front() {
                for (n, _) in self.successors(cell) {
                    if component[n as usize] == NO_COMPONENT {
                        component[n as usize] = next;
                        queue.push_back(n);
                    }
                }
            }
            next += 1;
        }
        component
    }

    /// The map this grid was built from.
    pub fn map(&self) -> &Map {
        &self.map
    }

    /// The settings this grid was built with.
    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }

    /// Distance every free cell centre keeps from walls and border: radius plus margin.
    pub fn clearance(&self) -> f64 {
        self.clearance
    }

    /// Grid size as `(columns, rows)`.
    pub fn dimensions(&self) -> (usize, usize) {
        (self.cols, self.rows)
    }

    /// Number of free cells.
    pub fn free_cells(&self) -> usize {
        self.free.iter().filter(|&&f| f).count()
    }

    /// True when the cell containing `p` (clamped into the arena) is free.
    pub fn is_free_at(&self, p: Point) -> bool {
        let (col, row) = self.cell_coords(p);
        self.free[row * self.cols + col]
    }

    /// True when the straight leg `p`–`q` keeps the full clearance from every wall (exact test
    /// against the segments). Cost: one segment distance per wall.
    pub fn leg_is_clear(&self, p: Point, q: Point) -> bool {
        let c = self.clearance;
        let (lo_x, hi_x) = (p.x.min(q.x) - c, p.x.max(q.x) + c);
        let (lo_y, hi_y) = (p.y.min(q.y) - c, p.y.max(q.y) + c);
        let leg = Segment::new(p, q);
        self.map.obstacles.iter().all(|s| {
            let outside_box = s.a.x.max(s.b.x) < lo_x
                || s.a.x.min(s.b.x) > hi_x
                || s.a.y.max(s.b.y) < lo_y
                || s.a.y.min(s.b.y) > hi_y;
            outside_box || leg.distance_to_segment(s) >= c
        })
    }

    /// Plans a smoothed path from `from` to `to`.
    ///
    /// A start or goal inside an inflated wall is moved to the nearest free cell centre in
    /// clear sight (within `max_snap`); a goal cut off from the start is reported as
    /// [`PlanError::Unreachable`] at once (connected components are precomputed). Cost: one
    /// A* over the grid (at worst every free cell, O(n log n)), plus O(path cells × walls) for
    /// smoothing. Measured on a 100 m arena with one wall, release build, p50: ~10 µs in the
    /// open, 0.17–0.65 ms around the wall with 1 m cells, 0.75–3.2 ms with 0.5 m cells.
    pub fn plan(&self, from: Point, to: Point) -> Result<Path, PlanError> {
        let from = self.check_point(from, "from")?;
        let to = self.check_point(to, "to")?;
        let (start, start_snapped) = self.snap(from, None).ok_or(PlanError::StartEnclosed {
            start: from,
            max_snap: self.spec.max_snap,
        })?;
        let component = self.component[start as usize];
        let (goal, goal_snapped) =
            self.snap(to, Some(component))
                .ok_or(PlanError::Unreachable {
                    start: from,
                    goal: to,
                })?;
        let (cells, _cost) = astar(
            &start,
            |&cell| self.successors(cell),
            |&cell| self.heuristic(cell, goal),
            |&cell| cell == goal,
        )
        .ok_or(PlanError::Unreachable {
            start: from,
            goal: to,
        })?;

        let mut raw = Vec::with_capacity(cells.len() + 2);
        raw.push(from);
        raw.extend(cells.iter().map(|&c| self.centre(c)));
        if !goal_snapped {
            raw.push(to);
        }
        let waypoints = self.smooth(&raw);
        let length = waypoints.windows(2).map(|w| distance(w[0], w[1])).sum();
        Ok(Path {
            waypoints,
            length,
            start_snapped,
            goal_snapped,
        })
    }

    /// Length in metres of the smoothed path [`plan`](Self::plan) would return.
    ///
    /// Cost: exactly one `plan` (an A* plus smoothing, up to ~0.65 ms p50 on a 100 m arena
    /// with 1 m cells; O(1) for goals in another component). For many robot–goal pairs, call
    /// it per pair once per change, not per tick.
    pub fn path_length(&self, from: Point, to: Point) -> Result<f64, PlanError> {
        self.plan(from, to).map(|p| p.length)
    }

    /// String pulling: from each anchor, skip ahead while the straight leg stays clear.
    /// The next raw point is always accepted, since grid legs are safe by construction.
    fn smooth(&self, raw: &[Point]) -> Vec<Point> {
        let mut out = Vec::with_capacity(8);
        let Some(&first) = raw.first() else {
            return out;
        };
        out.push(first);
        let mut anchor = 0;
        while anchor + 1 < raw.len() {
            let mut reach = anchor + 1;
            while reach + 1 < raw.len() && self.leg_is_clear(raw[anchor], raw[reach + 1]) {
                reach += 1;
            }
            if distance(raw[reach], raw[anchor]) > 0.0 {
                out.push(raw[reach]);
            }
            anchor = reach;
        }
        if out.len() == 1 {
            // Start and end coincide: keep a one-leg path so followers see an end point.
            out.push(first);
        }
        out
    }

    pub(crate) fn check_point(&self, p: Point, which: &'static str) -> Result<Point, PlanError> {
        if !p.is_finite() {
            return Err(PlanError::NotFinite { which });
        }
        Ok(Point::new(
            p.x.clamp(0.0, self.map.width),
            p.y.clamp(0.0, self.map.height),
        ))
    }

    /// The cell for `p`, moved to the nearest free centre in clear sight if needed (optionally
    /// restricted to one component). Returns the cell and whether it was moved.
    pub(crate) fn snap(&self, p: Point, component: Option<u32>) -> Option<(u32, bool)> {
        let wanted =
            |cell: usize| self.free[cell] && component.is_none_or(|c| self.component[cell] == c);
        let (col0, row0) = self.cell_coords(p);
        let here = row0 * self.cols + col0;
        // `p` lies inside this cell, and no wall comes that close to a free centre.
        if wanted(here) {
            return Some((here as u32, false));
        }
        let cell = self.spec.cell_size;
        let max_ring = (self.spec.max_snap / cell).ceil() as i64 + 1;
        let mut best: Option<(usize, f64)> = None;
        for k in 1..=max_ring {
            // Every centre on ring k is at least (k - ½) cells from `p`.
            if best.is_some_and(|(_, d)| d <= (k as f64 - 0.5) * cell) {
                break;
            }
            let (c0, r0) = (col0 as i64, row0 as i64);
            let mut consider = |col: i64, row: i64| {
                if col < 0 || row < 0 || col >= self.cols as i64 || row >= self.rows as i64 {
                    return;
                }
                let idx = row as usize * self.cols + col as usize;
                if !wanted(idx) {
                    return;
                }
                let centre = self.centre(idx as u32);
                let d = distance(p, centre);
                if d <= self.spec.max_snap
                    && best.is_none_or(|(_, bd)| d < bd)
                    && self.map.line_of_sight(p, centre)
                {
                    best = Some((idx, d));
                }
            };
            for dc in -k..=k {
                consider(c0 + dc, r0 - k);
                consider(c0 + dc, r0 + k);
            }
            for dr in (-k + 1)..k {
                consider(c0 - k, r0 + dr);
                consider(c0 + k, r0 + dr);
            }
        }
        best.map(|(idx, _)| (idx as u32, true))
    }

    /// Free neighbours of a free cell with their move cost; diagonals need both side cells
    /// free so the robot never cuts a wall's corner.
    pub(crate) fn successors(&self, cell: u32) -> impl Iterator<Item = (u32, u64)> + '_ {
        let cols = self.cols as i64;
        let rows = self.rows as i64;
        let (col, row) = (cell as i64 % cols, cell as i64 / cols);
        let free = move |c: i64, r: i64| {
            c >= 0 && r >= 0 && c < cols && r < rows && self.free[(r * cols + c) as usize]
        };
        DIRECTIONS.iter().filter_map(move |&(dc, dr)| {
            let (c, r) = (col + dc, row + dr);
            if !free(c, r) {
                return None;
            }
            let diagonal = dc != 0 && dr != 0;
            if diagonal && !(free(col + dc, row) && free(col, row + dr)) {
                return None;
            }
            let cost = if diagonal {
                self.diagonal_cost
            } else {
                self.orthogonal_cost
            };
            Some(((r * cols + c) as u32, cost))
        })
    }

    /// Octile distance in the same integer units as the move costs: admissible and consistent.
    fn heuristic(&self, cell: u32, goal: u32) -> u64 {
        let cols = self.cols as u64;
        let (a, b) = (u64::from(cell), u64::from(goal));
        let dx = (a % cols).abs_diff(b % cols);
        let dy = (a / cols).abs_diff(b / cols);
        let (lo, hi) = (dx.min(dy), dx.max(dy));
        (hi - lo) * self.orthogonal_cost + lo * self.diagonal_cost
    }

    fn centre_of(&self, col: usize, row: usize) -> Point {
        let cell = self.spec.cell_size;
        Point::new((col as f64 + 0.5) * cell, (row as f64 + 0.5) * cell)
    }

    /// Centre of a cell; cells are numbered row by row, `row * columns + column`, in
    /// `0..columns * rows` ([`dimensions`](Self::dimensions)).
    pub fn centre(&self, cell: u32) -> Point {
        let cell = cell as usize;
        self.centre_of(cell % self.cols, cell / self.cols)
    }

    /// Column and row of the cell containing `p`, clamped into the grid.
    fn cell_coords(&self, p: Point) -> (usize, usize) {
        let cell = self.spec.cell_size;
        let col = (p.x / cell).floor().clamp(0.0, (self.cols - 1) as f64) as usize;
        let row = (p.y / cell).floor().clamp(0.0, (self.rows - 1) as f64) as usize;
        (col, row)
    }

    /// Component of the free cell a robot at `p` would start from (after snapping).
    pub fn component_from(&self, p: Point) -> Option<u32> {
        let p = self.check_point(p, "from").ok()?;
        self.snap(p, None)
            .map(|(cell, _)| self.component[cell as usize])
    }

    /// Connected component of a cell (cells of one component reach each other), `None` for a
    /// blocked cell or one outside the grid.
    pub fn component_of(&self, cell: u32) -> Option<u32> {
        match self.component.get(cell as usize) {
            Some(&c) if c != NO_COMPONENT => Some(c),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    /// The safety argument itself: every move A* may take, centre to centre, keeps at least the
    /// robot radius from every wall, and diagonal moves never squeeze past a blocked cell.
    #[test]
    fn every_grid_move_keeps_the_radius_from_every_wall() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for cell_size in [0.5, 1.0] {
            let spec = GridSpec {
                cell_size,
                margin: cell_size / std::f64::consts::SQRT_2,
                ..GridSpec::for_radius(0.3)
            };
            for _ in 0..20 {
                let obstacles = (0..rng.random_range(1..6))
                    .map(|_| Segment {
                        a: Point::new(rng.random_range(0.0..20.0), rng.random_range(0.0..20.0)),
                        b: Point::new(rng.random_range(0.0..20.0), rng.random_range(0.0..20.0)),
                    })
                    .collect();
                let grid = OccupancyGrid::new(
                    Map {
                        width: 20.0,
                        height: 20.0,
                        obstacles,
                    },
                    spec,
                )
                .unwrap();
                let (cols, rows) = grid.dimensions();
                for cell in 0..(cols * rows) as u32 {
                    if !grid.free[cell as usize] {
                        continue;
                    }
                    let from = grid.centre(cell);
                    for (next, cost) in grid.successors(cell) {
                        let to = grid.centre(next);
                        let (dc, dr) = (
                            next as i64 % cols as i64 - cell as i64 % cols as i64,
                            next as i64 / cols as i64 - cell as i64 / cols as i64,
                        );
                        if dc != 0 && dr != 0 {
                            assert_eq!(cost, grid.diagonal_cost);
                            assert!(grid.free[(cell as i64 + dc) as usize]);
                            assert!(grid.free[(cell as i64 + dr * cols as i64) as usize]);
                        }
                        for s in &grid.map.obstacles {
                            let d = Segment::new(from, to).distance_to_segment(s);
                            assert!(
                                d >= 0.3 - 1e-9,
                                "move {from:?}->{to:?} passes {d} m from {s:?}"
                            );
                        }
                    }
                }
            }
        }
    }
}

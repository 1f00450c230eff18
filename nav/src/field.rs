//! Distance fields: the path length from every free cell of a grid to one goal, so that the
//! lengths from many robots to a goal that does not move cost one search instead of one A* per
//! robot.
//!
//! The search is Dijkstra from the goal over the grid's moves, with any-angle relaxation in the
//! manner of Lazy Theta* (Nash, Koenig & Tovey 2010): a cell inherits its neighbour's anchor (the
//! last corner of its path) and the straight leg from that anchor is checked once, when the cell
//! is settled, exactly against the walls with [`OccupancyGrid::leg_is_clear`]; if the leg is
//! blocked the cell falls back to its best settled neighbour. That gives lengths of
//! string-pulled paths, like the smoothed A* paths robots drive, instead of octile lengths (up to
//! 8 % longer on a diagonal), at one clearance check per cell. The relaxation is not guaranteed
//! optimal; its lengths stay within the grid's resolution of the smoothed A* length and above
//! an exact lower bound (checked in the tests).

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::fmt;
use std::sync::Arc;

use crate::grid::{OccupancyGrid, PlanError};
use crate::point::{Point, distance};

/// The anchor of a cell whose straight leg to the goal itself is clear.
const GOAL_ANCHOR: u32 = u32::MAX;

/// Path lengths from every free cell of one grid to one goal point.
///
/// Build once per goal ([`DistanceField::new`]); a query ([`DistanceField::distance_from`])
/// costs a cell lookup and at most two clearance checks (O(walls)).
#[derive(Clone)]
pub struct DistanceField {
    grid: Arc<OccupancyGrid>,
    goal: Point,
    component: u32,
    /// Path length from the cell's centre to the goal, metres; infinite when unreached.
    dist: Vec<f64>,
    /// Last corner of the cell's path: a cell index or [`GOAL_ANCHOR`].
    anchor: Vec<u32>,
}

impl fmt::Debug for DistanceField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("DistanceField")
            .field("goal", &self.goal)
            .field("component", &self.component)
            .field("reached_cells", &self.reached_cells())
            .finish()
    }
}

/// A heap entry: tentative distance of a cell (min-heap by distance, then by cell index so
/// that the search is deterministic).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Frontier {
    dist: f64,
    cell: u32,
}

impl Eq for Frontier {}

impl Ord for Frontier {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .dist
            .total_cmp(&self.dist)
            .then_with(|| other.cell.cmp(&self.cell))
    }
}

impl PartialOrd for Frontier {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl DistanceField {
    /// Searches the whole connected free space around `goal`.
    ///
    /// A goal inside an inflated wall is moved to the nearest free cell centre in clear sight
    /// (within the grid's `max_snap`), as [`OccupancyGrid::plan`] does; if there is none, the
    /// error is [`PlanError::StartEnclosed`] with the goal as the start. Cost: one Dijkstra over
    /// the goal's component (O(n log n) in its free cells) with one clearance check per
    /// relaxation; about a millisecond on a 100 m × 80 m arena with 1 m cells and one wall
    /// (`cargo bench -p analyzer-proc` measures it).
    pub fn new(grid: Arc<OccupancyGrid>, goal: Point) -> Result<Self, PlanError> {
        let goal = grid.check_point(goal, "to")?;
        let (start, _) = grid.snap(goal, None).ok_or(PlanError::StartEnclosed {
            start: goal,
            max_snap: grid.spec().max_snap,
        })?;
        let component = grid.component_of(start).ok_or(PlanError::StartEnclosed {
            start: goal,
            max_snap: grid.spec().max_snap,
        })?;
        let (cols, rows) = grid.dimensions();
        let cells = cols * rows;
        let mut dist = vec![f64::INFINITY; cells];
        let mut anchor = vec![GOAL_ANCHOR; cells];
        let mut settled = vec![false; cells];
        let mut heap = BinaryHeap::new();
        dist[start as usize] = distance(goal, grid.centre(start));
        heap.push(Frontier {
            dist: dist[start as usize],
            cell: start,
        });
        let anchor_of = |a: u32, dist: &[f64]| {
            if a == GOAL_ANCHOR {
                (goal, 0.0)
            } else {
                (grid.centre(a), dist[a as usize])
            }
        };
        while let Some(Frontier { dist: d, cell }) = heap.pop() {
            let c = cell as usize;
            if settled[c] || d > dist[c] {
                continue; // settled already, or a stale entry
            }
            settled[c] = true;
            let here = grid.centre(cell);
            // Lazy Theta*: the anchor was assumed in sight when the cell was reached; check it
            // once now, and if the leg is blocked fall back to the best settled neighbour.
            if cell != start {
                let (a_point, _) = anchor_of(anchor[c], &dist);
                if !grid.leg_is_clear(a_point, here) {
                    // Through a settled neighbour, or straight from that neighbour's anchor
                    // when that leg is clear (a few extra checks, on the shadow's edge only).
                    let mut best = (f64::INFINITY, cell);
                    for (m, _) in grid.successors(cell) {
                        let mi = m as usize;
                        if !settled[mi] || mi == c {
                            continue;
                        }
                        let via = dist[mi] + distance(grid.centre(m), here);
                        if via < best.0 {
                            best = (via, m);
                        }
                        let (m_anchor, m_dist) = anchor_of(anchor[mi], &dist);
                        let direct = m_dist + distance(m_anchor, here);
                        if direct < best.0 && grid.leg_is_clear(m_anchor, here) {
                            best = (direct, anchor[mi]);
                        }
                    }
                    dist[c] = best.0;
                    anchor[c] = best.1;
                }
            }
            let (a_point, a_dist) = anchor_of(anchor[c], &dist);
            for (next, _) in grid.successors(cell) {
                let n = next as usize;
                if settled[n] {
                    continue;
                }
                let length = a_dist + distance(a_point, grid.centre(next));
                if length < dist[n] {
                    dist[n] = length;
                    anchor[n] = anchor[c];
                    heap.push(Frontier {
                        dist: length,
                        cell: next,
                    });
                }
            }
        }
        Ok(Self {
            grid,
            goal,
            component,
            dist,
            anchor,
        })
    }

    /// The goal (clamped into the arena).
    pub fn goal(&self) -> Point {
        self.goal
    }

    /// The grid the field was built on.
    pub fn grid(&self) -> &Arc<OccupancyGrid> {
        &self.grid
    }

    /// Number of cells the search reached.
    pub fn reached_cells(&self) -> usize {
        self.dist.iter().filter(|d| d.is_finite()).count()
    }

    /// Length of a path from `from` to the goal, metres: straight when the leg keeps the full
    /// clearance, otherwise from `from` to its cell's anchor (or its cell centre) and on along
    /// the field.
    ///
    /// `from` is snapped like the start of [`OccupancyGrid::plan`]: the errors are the same
    /// (`StartEnclosed` when it is walled in, `Unreachable` when its free space is cut off from
    /// the goal's).
    pub fn distance_from(&self, from: Point) -> Result<f64, PlanError> {
        let grid = &self.grid;
        let from = grid.check_point(from, "from")?;
        if grid.leg_is_clear(from, self.goal) {
            return Ok(distance(from, self.goal));
        }
        let (cell, _) = grid.snap(from, None).ok_or(PlanError::StartEnclosed {
            start: from,
            max_snap: grid.spec().max_snap,
        })?;
        let unreachable = PlanError::Unreachable {
            start: from,
            goal: self.goal,
        };
        if grid.component_of(cell) != Some(self.component) {
            return Err(unreachable);
        }
        let d = self.dist[cell as usize];
        if !d.is_finite() {
            return Err(unreachable);
        }
        let a = self.anchor[cell as usize];
        let (anchor_point, anchor_dist) = if a == GOAL_ANCHOR {
            (self.goal, 0.0)
        } else {
            (grid.centre(a), self.dist[a as usize])
        };
        if grid.leg_is_clear(from, anchor_point) {
            Ok(anchor_dist + distance(from, anchor_point))
        } else {
            Ok(d + distance(from, grid.centre(cell)))
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::{GridSpec, Map, Segment};

    fn grid(map: Map) -> Arc<OccupancyGrid> {
        Arc::new(OccupancyGrid::new(map, GridSpec::for_radius(0.4)).unwrap())
    }

    /// The paper's arena: a wall across the middle with gaps at both ends.
    fn paper_map() -> Map {
        Map {
            width: 100.0,
            height: 80.0,
            obstacles: vec![Segment {
                a: Point::new(50.0, 20.0),
                b: Point::new(50.0, 60.0),
            }],
        }
    }

    /// Shortest length of any path from `from` to `to` that does not cross the paper map's
    /// wall: straight if the segment misses the wall, else via the nearer wall end (a path
    /// must pass beyond one of the ends; the triangle inequality does the rest).
    fn lower_bound(from: Point, to: Point) -> f64 {
        let (top, bottom) = (Point::new(50.0, 60.0), Point::new(50.0, 20.0));
        if Segment::new(from, to).intersects(&Segment::new(bottom, top)) {
            (distance(from, top) + distance(top, to))
                .min(distance(from, bottom) + distance(bottom, to))
        } else {
            distance(from, to)
        }
    }

    /// Against the smoothed A* length and an exact lower bound, at random points on both sides
    /// of the wall: never below the bound, never more than half a cell longer than A* (the
    /// smoothed A* path is not a shortest path either: string pulling keeps the octile path's
    /// homotopy and its corners, so it is often longer), and within the clearance-induced
    /// detour of the bound.
    #[test]
    fn field_length_matches_a_star_around_a_wall() {
        let grid = grid(paper_map());
        let cell = grid.spec().cell_size;
        let clearance = grid.clearance();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut detours, mut n) = (0, 0);
        let (mut sum_gap, mut max_over_bound): (f64, f64) = (0.0, 0.0);
        for _ in 0..6 {
            let goal = Point::new(rng.random_range(60.0..95.0), rng.random_range(5.0..75.0));
            let field = DistanceField::new(grid.clone(), goal).unwrap();
            for _ in 0..60 {
                let from = Point::new(rng.random_range(3.0..45.0), rng.random_range(3.0..77.0));
                let a_star = grid.path_length(from, goal).unwrap();
                let ours = field.distance_from(from).unwrap();
                let bound = lower_bound(from, goal);
                assert!(
                    ours >= bound - 1e-9,
                    "from {from:?} to {goal:?}: {ours} < bound {bound}"
                );
                assert!(
                    ours <= a_star + 0.5 * cell,
                    "from {from:?} to {goal:?}: field {ours}, A* {a_star}"
                );
                assert!(
                    ours <= bound + 2.0 * (clearance + cell),
                    "from {from:?} to {goal:?}: field {ours}, bound {bound}"
                );
                sum_gap += ours - a_star;
                max_over_bound = max_over_bound.max(ours - bound);
                n += 1;
                if bound > distance(from, goal) + 1.0 {
                    detours += 1;
                }
            }
        }
        // The sample really goes around the wall, not only straight across the gaps.
        assert!(detours > 50, "{detours} detours");
        eprintln!(
            "field − A*: mean {:.3} m over {n} pairs; field − bound: max {max_over_bound:.3} m",
            sum_gap / n as f64
        );
    }

    #[test]
    fn straight_line_in_the_open_is_exact() {
        let grid = grid(paper_map());
        let field = DistanceField::new(grid, Point::new(80.0, 40.0)).unwrap();
        let d = field.distance_from(Point::new(70.0, 45.0)).unwrap();
        assert!((d - distance(Point::new(70.0, 45.0), Point::new(80.0, 40.0))).abs() < 1e-12);
        assert_eq!(field.distance_from(Point::new(80.0, 40.0)).unwrap(), 0.0);
    }

    #[test]
    fn a_walled_in_goal_is_unreachable_from_outside_and_reachable_inside() {
        let grid = grid(Map {
            width: 40.0,
            height: 40.0,
            obstacles: Segment::rectangle(Point::new(20.0, 20.0), Point::new(35.0, 35.0)).to_vec(),
        });
        let field = DistanceField::new(grid.clone(), Point::new(27.5, 27.5)).unwrap();
        assert!(matches!(
            field.distance_from(Point::new(5.0, 5.0)),
            Err(PlanError::Unreachable { .. })
        ));
        assert!(matches!(
            grid.plan(Point::new(5.0, 5.0), Point::new(27.5, 27.5)),
            Err(PlanError::Unreachable { .. })
        ));
        let inside = field.distance_from(Point::new(23.0, 31.0)).unwrap();
        assert!((inside - distance(Point::new(23.0, 31.0), Point::new(27.5, 27.5))).abs() < 1e-9);
        // The field covers only the goal's component.
        assert!(field.reached_cells() < grid.free_cells() / 2);
    }

    #[test]
    fn bad_points_are_errors_not_panics() {
        let grid = grid(paper_map());
        assert!(matches!(
            DistanceField::new(grid.clone(), Point::new(f64::NAN, 1.0)),
            Err(PlanError::NotFinite { which: "to" })
        ));
        let field = DistanceField::new(grid, Point::new(80.0, 40.0)).unwrap();
        assert!(matches!(
            field.distance_from(Point::new(1.0, f64::INFINITY)),
            Err(PlanError::NotFinite { which: "from" })
        ));
        // Points outside the arena are clamped into it, as in `plan`.
        assert!(
            field
                .distance_from(Point::new(150.0, 40.0))
                .unwrap()
                .is_finite()
        );
    }
}

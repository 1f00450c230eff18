//! Exploration when the robot has nothing to do: a seeded, per-robot patrol over a coarse grid
//! of sectors so that fires get discovered.
//!
//! The first sector is drawn uniformly (robots that start together scatter), after that the
//! robot goes to the sector that maximises `staleness − travel time + jitter`: unvisited
//! sectors first, nearest first, then the longest unvisited ones. Jitter comes from a
//! ChaCha8 stream keyed by (seed, robot id), so the patrol is a pure function of
//! (seed, robot id, inputs).

use nav::{OccupancyGrid, Point, distance};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Staleness of a sector never visited, in ticks: dominates any real travel time.
const NEVER_VISITED: f64 = 1e12;

#[derive(Debug, Clone, Copy)]
struct Sector {
    /// Free fine cell nearest the sector's centre: the patrol waypoint.
    spot: Point,
    component: u32,
}

#[derive(Debug, Clone)]
pub(crate) struct Patrol {
    rng: ChaCha8Rng,
    size: f64,
    cols: usize,
    rows: usize,
    sectors: Vec<Option<Sector>>,
    last_visit: Vec<Option<u64>>,
    rejected: Vec<bool>,
    current: Option<usize>,
    scattered: bool,
    /// Metres per tick at full speed, to turn distance into ticks.
    step: f64,
}

impl Patrol {
    pub(crate) fn new(
        grid: &OccupancyGrid,
        size: f64,
        seed: u64,
        robot_id: u32,
        step: f64,
    ) -> Self {
        let map = grid.map();
        let cols = (map.width / size).ceil().max(1.0) as usize;
        let rows = (map.height / size).ceil().max(1.0) as usize;
        let mut sectors: Vec<Option<(Sector, f64)>> = vec![None; cols * rows];
        let (fine_cols, fine_rows) = grid.dimensions();
        for cell in 0..(fine_cols * fine_rows) as u32 {
            let Some(component) = grid.component_of(cell) else {
                continue;
            };
            let spot = grid.centre(cell);
            let col = ((spot.x / size) as usize).min(cols - 1);
            let row = ((spot.y / size) as usize).min(rows - 1);
            let centre = Point::new((col as f64 + 0.5) * size, (row as f64 + 0.5) * size);
            let d = distance(spot, centre);
            let slot = &mut sectors[row * cols + col];
            if slot.is_none_or(|(_, best)| d < best) {
                *slot = Some((Sector { spot, component }, d));
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(u64::from(robot_id));
        Self {
            rng,
            size,
            cols,
            rows,
            sectors: sectors
                .into_iter()
                .map(|s| s.map(|(sector, _)| sector))
                .collect(),
            last_visit: vec![None; cols * rows],
            rejected: vec![false; cols * rows],
            current: None,
            scattered: false,
            step: step.max(f64::MIN_POSITIVE),
        }
    }

    fn sector_of(&self, p: Point) -> usize {
        let col = (p.x / self.size).floor().clamp(0.0, (self.cols - 1) as f64) as usize;
        let row = (p.y / self.size).floor().clamp(0.0, (self.rows - 1) as f64) as usize;
        row * self.cols + col
    }

    /// The robot is in this sector now.
    pub(crate) fn mark(&mut self, position: Point, tick: u64) {
        let sector = self.sector_of(position);
        self.last_visit[sector] = Some(tick);
    }

    /// The waypoint being patrolled to, if any.
    pub(crate) fn waypoint(&self) -> Option<Point> {
        self.current.and_then(|s| self.sectors[s]).map(|s| s.spot)
    }

    /// The current waypoint is reached.
    pub(crate) fn arrived(&mut self, tick: u64) {
        if let Some(sector) = self.current.take() {
            self.last_visit[sector] = Some(tick);
        }
    }

    /// The current waypoint cannot be reached: never pick it again.
    pub(crate) fn reject(&mut self) {
        if let Some(sector) = self.current.take() {
            self.rejected[sector] = true;
        }
    }

    /// Picks the next waypoint among sectors in the robot's connected free space.
    pub(crate) fn choose(
        &mut self,
        position: Point,
        tick: u64,
        component: Option<u32>,
    ) -> Option<Point> {
        let component = component?;
        let here = self.sector_of(position);
        let candidates: Vec<usize> = (0..self.sectors.len())
            .filter(|&s| {
                s != here
                    && !self.rejected[s]
                    && self.sectors[s].is_some_and(|sector| sector.component == component)
            })
            .collect();
        if candidates.is_empty() {
            return None;
        }
        let chosen = if self.scattered {
            let jitter_span = self.size / self.step;
            let mut best: Option<(usize, f64)> = None;
            for &s in &candidates {
                let spot = self.sectors[s].map_or(position, |sector| sector.spot);
                let staleness =
                    self.last_visit[s].map_or(NEVER_VISITED, |t| tick.saturating_sub(t) as f64);
                let travel = distance(position, spot) / self.step;
                let score = staleness - travel + self.rng.random::<f64>() * jitter_span;
                if best.is_none_or(|(_, b)| score > b) {
                    best = Some((s, score));
                }
            }
            best.map(|(s, _)| s)
        } else {
            self.scattered = true;
            Some(candidates[self.rng.random_range(0..candidates.len())])
        };
        self.current = chosen;
        self.waypoint()
    }
}

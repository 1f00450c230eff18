//! A [`Navigator`] that follows a path on an occupancy grid and replans only when the goal
//! moves or the robot is stuck, so that a tick costs microseconds and a plan is made once per
//! goal change.

use std::sync::Arc;

use crate::grid::{NavError, OccupancyGrid, Path, PlanError};
use crate::point::{Point, distance};

/// How a path is followed and when it is replanned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavConfig {
    /// A waypoint counts as reached within this distance, metres.
    pub arrival_tolerance: f64,
    /// Replan when the goal has moved farther than this from the goal the path was made for.
    pub replan_distance: f64,
    /// Replan (or retry a failed plan) after this long without progress, seconds of
    /// simulated time (so many ticks of the navigator's `dt`: a robot makes the same progress
    /// per second whatever the tick rate, not per tick).
    pub stuck_s: f64,
    /// Progress smaller than this (metres of remaining path) does not count as progress.
    pub stuck_progress: f64,
}

impl Default for NavConfig {
    fn default() -> Self {
        Self {
            arrival_tolerance: 0.05,
            replan_distance: 1.0,
            // 20 ticks of the paper's dt = 0.5 s.
            stuck_s: 10.0,
            stuck_progress: 0.05,
        }
    }
}

impl NavConfig {
    /// Rejects settings that would never let a path finish or a stuck robot recover.
    pub fn validate(&self) -> Result<(), NavError> {
        for (field, value) in [
            ("arrival_tolerance", self.arrival_tolerance),
            ("replan_distance", self.replan_distance),
            ("stuck_progress", self.stuck_progress),
            ("stuck_s", self.stuck_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(NavError::Config {
                    field,
                    reason: format!("must be positive and finite, got {value}"),
                });
            }
        }
        Ok(())
    }

    /// Ticks of length `dt` (seconds) without progress after which a robot counts as stuck:
    /// `stuck_s / dt` rounded up, at least one.
    pub fn stuck_ticks(&self, dt: f64) -> Result<u32, NavError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(NavError::Config {
                field: "dt",
                reason: format!("must be positive and finite, got {dt}"),
            });
        }
        // Saturating cast: an absurdly long wait is a wait that never ends.
        Ok(((self.stuck_s / dt).ceil() as u32).max(1))
    }
}

/// What the navigator advises this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Guidance {
    /// Head straight for this waypoint.
    Toward(Point),
    /// The path's end is reached (the goal, or the free point nearest to it).
    Arrived,
    /// No path exists; retried after `stuck_s` or when the goal moves.
    Unreachable(PlanError),
}

#[derive(Debug, Clone)]
enum Route {
    Following {
        waypoints: Vec<Point>,
        /// Path length left after each waypoint, for progress measurement.
        length_after: Vec<f64>,
        next: usize,
        best_remaining: f64,
        stalled_ticks: u32,
    },
    Failed {
        error: PlanError,
        waited_ticks: u32,
    },
}

/// Follows paths on one occupancy grid. Holds the current route between ticks.
#[derive(Debug, Clone)]
pub struct Navigator {
    grid: Arc<OccupancyGrid>,
    config: NavConfig,
    /// `config.stuck_s` in ticks.
    stuck_ticks: u32,
    goal: Option<Point>,
    route: Route,
    plans: u64,
}

impl Navigator {
    /// A navigator with no route yet, guided once per tick of `dt` seconds.
    pub fn new(grid: Arc<OccupancyGrid>, config: NavConfig, dt: f64) -> Result<Self, NavError> {
        config.validate()?;
        let stuck_ticks = config.stuck_ticks(dt)?;
        Ok(Self {
            grid,
            config,
            stuck_ticks,
            goal: None,
            route: Route::Failed {
                error: PlanError::NotFinite { which: "to" },
                waited_ticks: 0,
            },
            plans: 0,
        })
    }

    /// The grid paths are planned on.
    pub fn grid(&self) -> &Arc<OccupancyGrid> {
        &self.grid
    }

    /// How many A* plans this navigator has run (adopted paths not included).
    pub fn plans(&self) -> u64 {
        self.plans
    }

    /// Waypoints still ahead, the current one first; empty without a route.
    pub fn waypoints_ahead(&self) -> &[Point] {
        match &self.route {
            Route::Following {
                waypoints, next, ..
            } if self.goal.is_some() => waypoints.get(*next..).unwrap_or(&[]),
            _ => &[],
        }
    }

    /// Drops the route; the next [`guide`](Self::guide) plans afresh.
    pub fn forget(&mut self) {
        self.goal = None;
    }

    /// Takes a path planned elsewhere (e.g. while comparing targets) as the route to `goal`.
    pub fn adopt(&mut self, goal: Point, path: Path) {
        self.goal = Some(goal);
        self.route = Self::follow(path);
    }

    /// Advice for a robot at `position` heading for `goal`. Plans only when there is no route,
    /// the goal moved by more than `replan_distance`, or no progress was made for `stuck_s`.
    pub fn guide(&mut self, position: Point, goal: Point) -> Guidance {
        let retry_due = match &self.route {
            Route::Failed { waited_ticks, .. } => *waited_ticks >= self.stuck_ticks,
            Route::Following { .. } => false,
        };
        let goal_moved = self
            .goal
            .is_none_or(|g| distance(g, goal) > self.config.replan_distance);
        if goal_moved || retry_due {
            self.replan(position, goal);
        }
        match self.step(position) {
            Some(guidance) => guidance,
            None => {
                // Stalled: plan again from where the robot actually is.
                self.replan(position, goal);
                self.step(position).unwrap_or(Guidance::Arrived)
            }
        }
    }

    fn replan(&mut self, position: Point, goal: Point) {
        self.plans += 1;
        self.goal = Some(goal);
        self.route = match self.grid.plan(position, goal) {
            Ok(path) => Self::follow(path),
            Err(error) => Route::Failed {
                error,
                waited_ticks: 0,
            },
        };
    }

    fn follow(path: Path) -> Route {
        let mut length_after = vec![0.0; path.waypoints.len()];
        for i in (0..path.waypoints.len().saturating_sub(1)).rev() {
            length_after[i] =
                length_after[i + 1] + distance(path.waypoints[i], path.waypoints[i + 1]);
        }
        Route::Following {
            waypoints: path.waypoints,
            length_after,
            next: 0,
            best_remaining: f64::INFINITY,
            stalled_ticks: 0,
        }
    }

    /// One tick along the current route; `None` when the robot is stalled and must replan.
    fn step(&mut self, position: Point) -> Option<Guidance> {
        let (config, stuck_ticks) = (self.config, self.stuck_ticks);
        match &mut self.route {
            Route::Failed {
                error,
                waited_ticks,
            } => {
                *waited_ticks += 1;
                Some(Guidance::Unreachable(*error))
            }
            Route::Following {
                waypoints,
                length_after,
                next,
                best_remaining,
                stalled_ticks,
            } => {
                while *next < waypoints.len()
                    && distance(position, waypoints[*next]) <= config.arrival_tolerance
                {
                    *next += 1;
                }
                let Some(&waypoint) = waypoints.get(*next) else {
                    return Some(Guidance::Arrived);
                };
                let remaining = distance(position, waypoint) + length_after[*next];
                if remaining < *best_remaining - config.stuck_progress {
                    *best_remaining = remaining;
                    *stalled_ticks = 0;
                } else {
                    *stalled_ticks += 1;
                    if *stalled_ticks >= stuck_ticks {
                        *stalled_ticks = 0;
                        *best_remaining = f64::INFINITY;
                        return None;
                    }
                }
                Some(Guidance::Toward(waypoint))
            }
        }
    }
}

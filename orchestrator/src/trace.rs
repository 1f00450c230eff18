//! A run's history for `replay.html`: per recorded tick every robot's position and state and
//! every burning fire's size, and the assignment in force whenever it changed. Positions are
//! kept in decimetres, the page's resolution; long or large runs keep every `stride`-th tick so
//! that the page stays a few megabytes.

use serde::Serialize;

use crate::world::{RobotStatus, World};

/// Robot positions a trace holds at most (ticks × robots): about 2 MB of page.
const MAX_ROBOT_STATES: u64 = 400_000;

/// A run's history.
#[derive(Debug, Default, Clone, Serialize)]
pub struct Trace {
    /// Ticks between two recorded frames.
    pub stride: u32,
    /// The frames, oldest first; frame `k` is the state at the start of tick `k × stride`
    /// (the last one: the end of the run).
    pub frames: Vec<TraceFrame>,
    /// `(frame, fire per robot or -1)` whenever the assignment in force changed.
    pub assignments: Vec<(usize, Vec<i64>)>,
}

/// The world at the start of one tick.
#[derive(Debug, Default, Clone, Serialize)]
pub struct TraceFrame {
    /// The tick.
    pub tick: u32,
    /// Per robot: x and y (decimetres) and state (0 active, 1 depleted, 2 lost).
    pub robots: Vec<i32>,
    /// Per burning fire: id, type, x, y, radius (decimetres), intensity (per mille).
    pub fires: Vec<i32>,
    /// Prevented fraction so far, per mille.
    pub prevented: i32,
}

fn dm(v: f64) -> i32 {
    (v * 10.0).round() as i32
}

impl Trace {
    /// A trace whose first frame is `world` before its first tick.
    pub fn new(world: &World) -> Self {
        let scenario = world.scenario();
        let size = scenario.ticks() as u64 * (scenario.fleet().count as u64 + 1);
        let mut trace = Self {
            stride: size.div_ceil(MAX_ROBOT_STATES).max(1) as u32,
            ..Default::default()
        };
        trace.frames.push(frame(world));
        trace
    }

    /// Takes the world after a step, with the fire each robot is assigned to (by id).
    pub fn record(&mut self, world: &World, assigned: &[Option<u32>]) {
        if self.stride == 0 {
            return;
        }
        let tick = world.tick();
        if !tick.is_multiple_of(self.stride) && !world.finished() {
            return;
        }
        let orders: Vec<i64> = assigned.iter().map(|f| f.map_or(-1, i64::from)).collect();
        if self
            .assignments
            .last()
            .is_none_or(|(_, last)| *last != orders)
        {
            self.assignments.push((self.frames.len(), orders));
        }
        self.frames.push(frame(world));
    }
}

fn frame(world: &World) -> TraceFrame {
    let mut robots = Vec::with_capacity(3 * world.robots().len());
    for r in world.robots() {
        robots.extend([
            dm(r.position.x),
            dm(r.position.y),
            match r.status {
                RobotStatus::Active => 0,
                RobotStatus::Depleted => 1,
                RobotStatus::Lost => 2,
            },
        ]);
    }
    let mut fires = Vec::new();
    for f in world.fires().iter().filter(|f| f.is_burning()) {
        fires.extend([
            f.id as i32,
            f.fire_type as i32,
            dm(f.position.x),
            dm(f.position.y),
            dm(f.radius),
            (f.intensity * 1000.0).round() as i32,
        ]);
    }
    TraceFrame {
        tick: world.tick(),
        robots,
        fires,
        prevented: (world.prevented_fraction() * 1000.0).round() as i32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn a_trace_keeps_every_tick_of_a_small_run_and_the_assignment_changes() {
        let scenario = Scenario::paper()
            .unwrap()
            .with_overrides(Some(4), Some(3), None)
            .unwrap();
        let mut world = World::new(&scenario);
        let mut trace = Trace::new(&world);
        assert_eq!(trace.stride, 1);
        for tick in 0..3 {
            world.step(&[]);
            let assigned = if tick == 0 { [None; 4] } else { [Some(1); 4] };
            trace.record(&world, &assigned);
        }
        assert_eq!(trace.frames.len(), 4);
        assert_eq!(trace.frames[3].tick, 3);
        assert_eq!(trace.frames[0].robots.len(), 3 * 4);
        assert_eq!(trace.frames[0].fires.len() % 6, 0);
        // Changed at frames 1 and 2 only.
        let changed: Vec<usize> = trace.assignments.iter().map(|(f, _)| *f).collect();
        assert_eq!(changed, [1, 2]);
        assert_eq!(trace.assignments[1].1, [1; 4]);
    }

    #[test]
    fn a_long_large_run_keeps_every_stride_th_tick() {
        let scenario = Scenario::paper()
            .unwrap()
            .with_overrides(Some(1000), Some(2000), None)
            .unwrap();
        let world = World::new(&scenario);
        assert_eq!(Trace::new(&world).stride, 6);
    }
}

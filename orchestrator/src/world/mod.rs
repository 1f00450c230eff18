//! The simulated world: the arena with its walls, the robots' physics, the fires, and the
//! damage accounting against a baseline world where nobody suppresses.
//!
//! The world never talks to processes. Each tick the caller reads `sense(robot)` for every
//! robot, gathers one `RobotCommand` per robot, and calls `step`. One step from the state at
//! the start of tick `t` to the start of tick `t + 1` does, in order:
//!
//! 1. suppression: every active robot that commands it, with the fire's edge within its
//!    suppression range (measured from where it stood at the start of the tick), makes one
//!    attempt that succeeds with its type's TRUE quality for the fire's type (a Bernoulli draw
//!    keyed by seed, tick, fire and robot); each success removes `suppression.step` of
//!    intensity; a fire at or below `suppression.out_below` is out. A fire type with `crews`
//!    lets only that many robots work one fire per tick: those nearest its centre (ties to
//!    the lower id); the others are crowded out and spend nothing;
//! 2. motion: velocities clamped to the speed limit and to what the battery can pay for,
//!    walls and the arena border stop the disc and it slides along them;
//! 3. growth of every burning fire by a noisy logistic law, with noise from the fire's own
//!    stream; the baseline twin of each fire grows with the same draw;
//! 4. damage of tick `t`: Σ danger × intensity over burning fires, in both worlds;
//! 5. appearances for tick `t + 1`: scheduled fires, then Poisson arrivals per fire type
//!    (their own streams), placed uniformly in free space, added to both worlds.
//!
//! Robot–robot collisions are ignored.

pub mod fire;
pub mod robot;
pub mod sensing;
mod streams;

use rand::RngExt;
use rand_distr::{Distribution, Poisson};

use crate::scenario::Scenario;
pub use fire::Fire;
pub use nav::{Point, Segment};
pub use robot::{AttemptResult, LastSuppression, Robot, RobotStatus};
pub use sensing::{FireObservation, Sensing};
use streams::{Purpose, stream};

/// Upper bound on arrivals of one fire type in one tick (rates are ≤ 1 per tick, so this
/// bound is never reached in practice; it only keeps a tick's work finite).
const MAX_ARRIVALS_PER_TICK: u32 = 64;
/// Attempts to find a clear spot before accepting the last candidate.
const PLACEMENT_ATTEMPTS: u32 = 64;

/// What one robot is told to do this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotCommand {
    /// Robot id.
    pub robot: u32,
    /// Desired velocity, m/s (clamped to the speed limit; non-finite means stop).
    pub velocity: Point,
    /// Fire to suppress this tick, if any.
    pub suppress: Option<u32>,
}

impl RobotCommand {
    /// Stand still, do nothing.
    pub fn idle(robot: u32) -> Self {
        Self {
            robot,
            velocity: Point::default(),
            suppress: None,
        }
    }
}

/// One suppression attempt and its outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct SuppressionOutcome {
    /// Who tried.
    pub robot: u32,
    /// The robot's type.
    pub robot_type: usize,
    /// On which fire.
    pub fire: u32,
    /// The fire's type.
    pub fire_type: usize,
    /// Whether it knocked the fire down a step.
    pub success: bool,
}

/// What happened in one step.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StepReport {
    /// The tick simulated (the world is now at `tick + 1`).
    pub tick: u32,
    /// Damage of this tick.
    pub damage: f64,
    /// Damage of this tick in the baseline world.
    pub baseline_damage: f64,
    /// Suppression attempts made, in robot order.
    pub attempts: Vec<SuppressionOutcome>,
    /// Fires that appeared for the next tick.
    pub appeared: Vec<u32>,
    /// Fires that went out in this step.
    pub removed: Vec<u32>,
    /// Robots whose battery ran out in this step.
    pub depleted: Vec<u32>,
    /// Commands dropped: unknown robot, a second command for one robot, or a robot that is
    /// not active.
    pub ignored_commands: u32,
    /// Non-finite velocities, treated as "stop".
    pub invalid_velocities: u32,
    /// Suppression commands that could not be attempted: unknown or extinguished fire, fire
    /// out of reach, or an empty battery.
    pub refused_suppressions: u32,
    /// Suppression commands in reach that found no room at the fire (its type's `crews`).
    pub crowded_out: u32,
}

/// A fire's record for reports.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ThreatRecord {
    /// Fire id.
    pub id: u32,
    /// Fire type index.
    pub fire_type: usize,
    /// Danger `q`.
    pub danger: f64,
    /// Tick it appeared.
    pub appeared_tick: u32,
    /// Tick it was out, if it is.
    pub removed_tick: Option<u32>,
    /// Tick its baseline twin died out by itself, if it did.
    pub baseline_removed_tick: Option<u32>,
}

/// The untouched twin of a fire in the baseline world.
#[derive(Debug, Clone, PartialEq)]
struct BaselineFire {
    intensity: f64,
    removed_tick: Option<u32>,
}

/// The simulated world.
#[derive(Debug, Clone)]
pub struct World {
    scenario: Scenario,
    tick: u32,
    robots: Vec<Robot>,
    fires: Vec<Fire>,
    baseline: Vec<BaselineFire>,
    /// Obstacles plus the arena border, for collision.
    walls: Vec<Segment>,
    next_scheduled: usize,
    damage: f64,
    baseline_damage: f64,
}

impl World {
    /// The world at the start of tick 0: robots spawned (uniformly in the spawn region, clear
    /// of walls, from the scenario seed), scheduled fires of tick 0 and arrivals of tick 0.
    pub fn new(scenario: &Scenario) -> Self {
        let mut walls = scenario.obstacles().to_vec();
        walls.extend(scenario.arena().boundary());
        let mut world = Self {
            scenario: scenario.clone(),
            tick: 0,
            robots: Vec::new(),
            fires: Vec::new(),
            baseline: Vec::new(),
            walls,
            next_scheduled: 0,
            damage: 0.0,
            baseline_damage: 0.0,
        };
        world.spawn_robots();
        world.ignite(0);
        world
    }

    /// The scenario it runs.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The current tick: the number of steps done.
    pub fn tick(&self) -> u32 {
        self.tick
    }

    /// Whether the scenario's tick count has been reached.
    pub fn finished(&self) -> bool {
        self.tick >= self.scenario.ticks()
    }

    /// All robots, indexed by id.
    pub fn robots(&self) -> &[Robot] {
        &self.robots
    }

    /// Robot `id`.
    pub fn robot(&self, id: u32) -> Option<&Robot> {
        self.robots.get(id as usize)
    }

    /// Robots still active.
    pub fn active_robots(&self) -> usize {
        self.robots.iter().filter(|r| r.is_active()).count()
    }

    /// All fires ever, burning or out, indexed by id.
    pub fn fires(&self) -> &[Fire] {
        &self.fires
    }

    /// Fire `id`.
    pub fn fire(&self, id: u32) -> Option<&Fire> {
        self.fires.get(id as usize)
    }

    /// Fires still burning.
    pub fn burning_fires(&self) -> usize {
        self.fires.iter().filter(|f| f.is_burning()).count()
    }

    /// Intensity of fire `id`'s twin in the baseline world (0 once it died out by itself).
    pub fn baseline_intensity(&self, id: u32) -> Option<f64> {
        self.baseline.get(id as usize).map(|b| b.intensity)
    }

    /// Walls used for collision: the obstacles and the arena border.
    pub fn walls(&self) -> &[Segment] {
        &self.walls
    }

    /// What robot `id` perceives now; `None` for an unknown id.
    pub fn sense(&self, robot: u32) -> Option<Sensing> {
        self.robot(robot).map(|r| sensing::sense(self, r))
    }

    /// Marks robot `id` lost (its process died): it stops and ignores commands from now on.
    /// Returns `false` for an unknown id.
    pub fn mark_lost(&mut self, robot: u32) -> bool {
        match self.robots.get_mut(robot as usize) {
            Some(r) => {
                r.status = RobotStatus::Lost;
                true
            }
            None => false,
        }
    }

    /// Cumulative damage so far.
    pub fn damage(&self) -> f64 {
        self.damage
    }

    /// Cumulative damage of the baseline world so far.
    pub fn baseline_damage(&self) -> f64 {
        self.baseline_damage
    }

    /// Prevented damage: baseline − damage (exact: same draws in both worlds).
    pub fn prevented_damage(&self) -> f64 {
        self.baseline_damage - self.damage
    }

    /// Prevented damage as a fraction of the baseline damage (0 when the baseline is 0).
    pub fn prevented_fraction(&self) -> f64 {
        if self.baseline_damage > 0.0 {
            self.prevented_damage() / self.baseline_damage
        } else {
            0.0
        }
    }

    /// Every fire so far, for reports.
    pub fn threats(&self) -> Vec<ThreatRecord> {
        self.fires
            .iter()
            .zip(&self.baseline)
            .map(|(f, b)| ThreatRecord {
                id: f.id,
                fire_type: f.fire_type,
                danger: f.danger,
                appeared_tick: f.appeared_tick,
                removed_tick: f.removed_tick,
                baseline_removed_tick: b.removed_tick,
            })
            .collect()
    }

    /// Advances one tick with these commands (robots without a command stand still).
    pub fn step(&mut self, commands: &[RobotCommand]) -> StepReport {
        let t = self.tick;
        let seed = self.scenario.seed();
        let mut report = StepReport {
            tick: t,
            ..StepReport::default()
        };

        let mut orders: Vec<Option<RobotCommand>> = vec![None; self.robots.len()];
        for c in commands {
            match (
                self.robots.get(c.robot as usize),
                orders.get_mut(c.robot as usize),
            ) {
                (Some(r), Some(slot)) if r.is_active() && slot.is_none() => *slot = Some(*c),
                _ => report.ignored_commands += 1,
            }
        }

        self.suppress(t, seed, &orders, &mut report);
        self.drive(&orders, &mut report);
        self.grow(t, seed, &mut report);

        self.tick = t + 1;
        report.appeared = self.ignite(self.tick);
        self.damage += report.damage;
        self.baseline_damage += report.baseline_damage;
        report
    }

    fn suppress(
        &mut self,
        t: u32,
        seed: u64,
        orders: &[Option<RobotCommand>],
        report: &mut StepReport,
    ) {
        let types = &self.scenario.fleet().types;
        let fire_types = self.scenario.fire_types();
        // Valid attempts per fire: (distance to the fire's centre, robot id).
        let mut crews: Vec<Vec<(f64, u32)>> = vec![Vec::new(); self.fires.len()];
        let refuse = |robot: &mut Robot, fire: u32, report: &mut StepReport| {
            robot.last_suppression = Some(LastSuppression {
                tick: t,
                fire,
                result: AttemptResult::Refused,
            });
            report.refused_suppressions += 1;
        };
        for (robot, order) in self.robots.iter_mut().zip(orders) {
            let Some(fire_id) = order.and_then(|o| o.suppress) else {
                continue;
            };
            let (Some(ty), Some(fire)) = (
                types.get(robot.robot_type),
                self.fires.get(fire_id as usize),
            ) else {
                refuse(robot, fire_id, report);
                continue;
            };
            let distance = robot.position.distance(fire.position);
            if !fire.is_burning()
                || distance - fire.radius > ty.suppression_range
                || robot.battery <= 0.0
            {
                refuse(robot, fire_id, report);
                continue;
            }
            if let Some(crew) = crews.get_mut(fire_id as usize) {
                crew.push((distance, robot.id));
            }
        }
        let mut knocked = vec![0u32; self.fires.len()];
        let mut workers: Vec<(u32, u32)> = Vec::new(); // (robot, fire)
        for (fire, crew) in self.fires.iter().zip(crews.iter_mut()) {
            let room = fire_types
                .get(fire.fire_type)
                .and_then(|ty| ty.crews)
                .map_or(usize::MAX, |c| c as usize);
            if crew.len() > room {
                crew.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                for &(_, r) in &crew[room..] {
                    if let Some(robot) = self.robots.get_mut(r as usize) {
                        robot.last_suppression = Some(LastSuppression {
                            tick: t,
                            fire: fire.id,
                            result: AttemptResult::CrowdedOut,
                        });
                    }
                }
                report.crowded_out += u32::try_from(crew.len() - room).unwrap_or(u32::MAX);
                crew.truncate(room);
            }
            workers.extend(crew.iter().map(|&(_, r)| (r, fire.id)));
        }
        // Robot order, so the report does not depend on how fires were visited.
        workers.sort_unstable();
        for (robot_id, fire_id) in workers {
            let (Some(robot), Some(fire)) = (
                self.robots.get_mut(robot_id as usize),
                self.fires.get(fire_id as usize),
            ) else {
                continue;
            };
            let Some(ty) = types.get(robot.robot_type) else {
                continue;
            };
            let quality = ty.quality.get(fire.fire_type).copied().unwrap_or(0.0);
            let success = streams::suppression(seed, t, fire_id, robot_id)
                .random_bool(quality.clamp(0.0, 1.0));
            if success {
                knocked[fire_id as usize] += 1;
            }
            robot.last_suppression = Some(LastSuppression {
                tick: t,
                fire: fire_id,
                result: if success {
                    AttemptResult::Success
                } else {
                    AttemptResult::Failure
                },
            });
            report.attempts.push(SuppressionOutcome {
                robot: robot_id,
                robot_type: robot.robot_type,
                fire: fire_id,
                fire_type: fire.fire_type,
                success,
            });
            if robot.spend(ty.drain_per_suppression) {
                report.depleted.push(robot_id);
            }
        }
        let model = self.scenario.suppression();
        for (fire, hits) in self.fires.iter_mut().zip(knocked) {
            if hits == 0 {
                continue;
            }
            let left = fire.intensity - model.step * f64::from(hits);
            if left <= model.out_below {
                fire.put_out(t + 1);
                report.removed.push(fire.id);
            } else if let Some(ty) = fire_types.get(fire.fire_type) {
                fire.set_intensity(left, ty);
            }
        }
    }

    fn drive(&mut self, orders: &[Option<RobotCommand>], report: &mut StepReport) {
        let dt = self.scenario.dt();
        let types = &self.scenario.fleet().types;
        for (robot, order) in self.robots.iter_mut().zip(orders) {
            let Some(order) = order else { continue };
            let Some(ty) = types.get(robot.robot_type) else {
                continue;
            };
            if !order.velocity.is_finite() {
                report.invalid_velocities += 1;
                continue;
            }
            let travelled = robot.drive(order.velocity, dt, ty, &self.walls);
            if travelled > 0.0
                && robot.spend(ty.drain_per_metre * travelled)
                && !report.depleted.contains(&robot.id)
            {
                report.depleted.push(robot.id);
            }
        }
    }

    fn grow(&mut self, t: u32, seed: u64, report: &mut StepReport) {
        let out_below = self.scenario.suppression().out_below;
        let fire_types = self.scenario.fire_types();
        for (fire, twin) in self.fires.iter_mut().zip(&mut self.baseline) {
            let Some(ty) = fire_types.get(fire.fire_type) else {
                continue;
            };
            if fire.is_burning() || twin.removed_tick.is_none() {
                let g = fire::growth_rate(seed, fire.id, t, ty);
                if fire.is_burning() {
                    let next = fire::grow(fire.intensity, g);
                    if next <= out_below {
                        fire.put_out(t + 1);
                        report.removed.push(fire.id);
                    } else {
                        fire.set_intensity(next, ty);
                        report.damage += fire.danger * fire.intensity;
                    }
                }
                if twin.removed_tick.is_none() {
                    let next = fire::grow(twin.intensity, g);
                    if next <= out_below {
                        twin.intensity = 0.0;
                        twin.removed_tick = Some(t + 1);
                    } else {
                        twin.intensity = next;
                        report.baseline_damage += fire.danger * next;
                    }
                }
            }
        }
    }

    fn spawn_robots(&mut self) {
        let fleet = self.scenario.fleet();
        let arena = self.scenario.arena();
        let seed = self.scenario.seed();
        let mut robots = Vec::with_capacity(fleet.count as usize);
        for id in 0..fleet.count {
            let Some((t, ty)) = fleet
                .type_of(id)
                .and_then(|t| fleet.types.get(t).map(|ty| (t, ty)))
            else {
                break;
            };
            let r = ty.radius;
            let lo = Point::new(fleet.spawn.min.x.max(r), fleet.spawn.min.y.max(r));
            let hi = Point::new(
                fleet.spawn.max.x.min(arena.width - r),
                fleet.spawn.max.y.min(arena.height - r),
            );
            let mut rng = stream(seed, Purpose::Spawn, u64::from(id), 0);
            let mut position = uniform_in(&mut rng, lo, hi);
            for _ in 0..PLACEMENT_ATTEMPTS {
                if self
                    .scenario
                    .obstacles()
                    .iter()
                    .all(|w| w.distance_to(position) > r)
                {
                    break;
                }
                position = uniform_in(&mut rng, lo, hi);
            }
            robots.push(Robot {
                id,
                robot_type: t,
                position,
                heading: 0.0,
                radius: r,
                speed_limit: ty.speed,
                battery: ty.battery,
                battery_capacity: ty.battery,
                status: RobotStatus::Active,
                travelled: 0.0,
                last_suppression: None,
            });
        }
        self.robots = robots;
    }

    /// Adds the fires that appear at `tick`; returns their ids.
    fn ignite(&mut self, tick: u32) -> Vec<u32> {
        let mut new = Vec::new();
        while let Some(s) = self
            .scenario
            .scheduled_fires()
            .get(self.next_scheduled)
            .cloned()
        {
            if s.tick > tick {
                break;
            }
            self.next_scheduled += 1;
            if s.tick == tick {
                new.push(self.add_fire(s.position, s.fire_type, s.intensity, tick));
            }
        }
        let seed = self.scenario.seed();
        let arena = self.scenario.arena();
        for (k, ty) in self.scenario.fire_types().to_vec().iter().enumerate() {
            if ty.arrival_rate <= 0.0 {
                continue;
            }
            let Ok(poisson) = Poisson::new(ty.arrival_rate) else {
                continue;
            };
            let mut rng = stream(seed, Purpose::Arrival, k as u64, u64::from(tick));
            let n: f64 = poisson.sample(&mut rng);
            let n = (n as u32).min(MAX_ARRIVALS_PER_TICK);
            let clear = ty.radius.min(arena.width / 4.0).min(arena.height / 4.0);
            let lo = Point::new(clear, clear);
            let hi = Point::new(arena.width - clear, arena.height - clear);
            for _ in 0..n {
                let mut position = uniform_in(&mut rng, lo, hi);
                for _ in 0..PLACEMENT_ATTEMPTS {
                    if self
                        .scenario
                        .obstacles()
                        .iter()
                        .all(|w| w.distance_to(position) >= clear)
                    {
                        break;
                    }
                    position = uniform_in(&mut rng, lo, hi);
                }
                let (a, b) = ty.initial_intensity;
                let intensity = a + (b - a) * rng.random::<f64>();
                new.push(self.add_fire(position, k, intensity, tick));
            }
        }
        new
    }

    fn add_fire(&mut self, position: Point, fire_type: usize, intensity: f64, tick: u32) -> u32 {
        let id = u32::try_from(self.fires.len()).unwrap_or(u32::MAX);
        let (danger, radius) = self
            .scenario
            .fire_types()
            .get(fire_type)
            .map_or((0.0, 0.0), |ty| (ty.danger, fire::radius_at(ty, intensity)));
        self.fires.push(Fire {
            id,
            fire_type,
            position,
            radius,
            danger,
            intensity,
            appeared_tick: tick,
            removed_tick: None,
        });
        self.baseline.push(BaselineFire {
            intensity,
            removed_tick: None,
        });
        id
    }
}

/// A point uniform in the rectangle `[lo, hi]` (degenerate sides allowed).
fn uniform_in(rng: &mut impl rand::Rng, lo: Point, hi: Point) -> Point {
    let x = lo.x + (hi.x - lo.x).max(0.0) * rng.random::<f64>();
    let y = lo.y + (hi.y - lo.y).max(0.0) * rng.random::<f64>();
    Point::new(x, y)
}

#[cfg(test)]
mod allocation_check;
#[cfg(test)]
pub(crate) mod tests;

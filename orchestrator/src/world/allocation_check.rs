//! Checks that the default scenario is an honest allocation problem: in-process reference
//! controllers (no processes, no planner crate) drive the world, and a type-aware allocation
//! must prevent clearly more damage than "each robot takes the nearest fire". These
//! controllers exist only to measure the scenario; the real ones live in robot-proc and
//! planner-proc.

use nav::line_of_sight;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

/// How close to its reach a robot parks before suppressing.
const PARK: f64 = 0.8;

/// Velocity that takes `robot` toward `target`, rounding the end of a wall in the way.
pub(super) fn steer(w: &World, robot: &Robot, target: Point) -> Point {
    let walls = w.scenario().obstacles();
    let mut aim = target;
    if !line_of_sight(robot.position, target, walls) {
        // Detour by the wall end that makes the shorter path.
        let clearance = robot.radius + 1.5;
        let mut best = f64::INFINITY;
        for wall in walls {
            if !wall.intersects(&Segment::new(robot.position, target)) {
                continue;
            }
            let u = (wall.b - wall.a) * (1.0 / wall.length());
            for end in [wall.a - u * clearance, wall.b + u * clearance] {
                let d = robot.position.distance(end) + end.distance(target);
                if d < best {
                    best = d;
                    aim = end;
                }
            }
        }
    }
    let d = aim - robot.position;
    let n = d.norm();
    if n < 1e-9 {
        return Point::default();
    }
    d * (robot.speed_limit / n)
}

/// Robots with nothing to do explore: each drives to its own random waypoints (a stream per
/// robot), as robot-proc's controller does.
#[derive(Debug, Default)]
pub(super) struct Explorer {
    waypoints: Vec<Option<(ChaCha8Rng, Point)>>,
}

impl Explorer {
    fn command(&mut self, w: &World, robot: &Robot) -> RobotCommand {
        let i = robot.id as usize;
        if self.waypoints.len() <= i {
            self.waypoints.resize_with(i + 1, || None);
        }
        let arena = w.scenario().arena();
        let draw = |rng: &mut ChaCha8Rng| {
            Point::new(
                rng.random_range(2.0..arena.width - 2.0),
                rng.random_range(2.0..arena.height - 2.0),
            )
        };
        let slot = &mut self.waypoints[i];
        let (rng, target) = slot.get_or_insert_with(|| {
            let mut rng = ChaCha8Rng::seed_from_u64(1000 + u64::from(robot.id));
            let p = draw(&mut rng);
            (rng, p)
        });
        if robot.position.distance(*target) < 3.0 {
            *target = draw(rng);
        }
        let target = *target;
        RobotCommand {
            robot: robot.id,
            velocity: steer(w, robot, target),
            suppress: None,
        }
    }
}

/// Drive toward `fire`; suppress it when within reach.
fn work(w: &World, robot: &Robot, fire: &Fire) -> RobotCommand {
    let reach = w
        .scenario()
        .fleet()
        .types
        .get(robot.robot_type)
        .map_or(0.0, |t| t.suppression_range);
    let gap = robot.position.distance(fire.position) - fire.radius;
    let velocity = if gap <= PARK * reach {
        Point::default()
    } else {
        steer(w, robot, fire.position)
    };
    RobotCommand {
        robot: robot.id,
        velocity,
        suppress: (gap <= reach).then_some(fire.id),
    }
}

/// Fires seen by any robot now, added to `known`; fires that are out are dropped from it
/// (as the Analyzer's GoalList does).
fn remember(w: &World, known: &mut Vec<u32>) {
    known.extend(seen_by_anyone(w));
    known.sort_unstable();
    known.dedup();
    known.retain(|&id| w.fire(id).is_some_and(Fire::is_burning));
}

fn seen_by_anyone(w: &World) -> Vec<u32> {
    let mut seen: Vec<u32> = w
        .robots()
        .iter()
        .filter(|r| r.is_active())
        .filter_map(|r| w.sense(r.id))
        .flat_map(|s| s.fires.into_iter().map(|f| f.fire))
        .collect();
    seen.sort_unstable();
    seen.dedup();
    seen
}

/// The `nearest` policy: each robot goes for the nearest fire it sees itself (`shared`:
/// the nearest burning fire any robot has seen so far, given in `known`). Robots that know of
/// no fire stand still, or explore with `explorer`.
pub(super) fn nearest_commands(
    w: &World,
    shared: Option<&[u32]>,
    mut explorer: Option<&mut Explorer>,
) -> Vec<RobotCommand> {
    w.robots()
        .iter()
        .filter(|r| r.is_active())
        .map(|r| {
            let candidates: Vec<u32> = if let Some(known) = shared {
                known.to_vec()
            } else {
                w.sense(r.id)
                    .map(|s| s.fires.iter().map(|f| f.fire).collect())
                    .unwrap_or_default()
            };
            candidates
                .iter()
                .filter_map(|&id| w.fire(id))
                .min_by(|a, b| {
                    r.position
                        .distance(a.position)
                        .total_cmp(&r.position.distance(b.position))
                })
                .map_or_else(
                    || match explorer.as_deref_mut() {
                        Some(e) => e.command(w, r),
                        None => RobotCommand::idle(r.id),
                    },
                    |f| work(w, r, f),
                )
        })
        .collect()
}

/// Greedy maximum-marginal-return allocation on the saturating objective
/// `Σ_j q_j (1 − Π (1 − e_ij))`, `e_ij = quality × exp(−travel time / 200 s)`, at most
/// `crews` robots per fire, over the burning fires anyone has seen, re-planned every `epoch`
/// ticks. `truth` picks the true qualities instead of the priors.
#[derive(Debug)]
pub(super) struct Greedy {
    truth: bool,
    epoch: u32,
    assignment: Vec<Option<u32>>,
    known: Vec<u32>,
    explorer: Explorer,
}

impl Greedy {
    pub(super) fn new(truth: bool, epoch: u32) -> Self {
        Self {
            truth,
            epoch,
            assignment: Vec::new(),
            known: Vec::new(),
            explorer: Explorer::default(),
        }
    }

    fn plan(&mut self, w: &World) {
        let goals: Vec<&Fire> = self.known.iter().filter_map(|&id| w.fire(id)).collect();
        let types = &w.scenario().fleet().types;
        let robots: Vec<&Robot> = w.robots().iter().filter(|r| r.is_active()).collect();
        let e: Vec<Vec<f64>> = robots
            .iter()
            .map(|r| {
                goals
                    .iter()
                    .map(|f| {
                        let ty = &types[r.robot_type];
                        let q = if self.truth { &ty.quality } else { &ty.prior };
                        let eta = r.position.distance(f.position) / r.speed_limit.max(1e-6);
                        q[f.fire_type] * (-eta / 200.0).exp()
                    })
                    .collect()
            })
            .collect();
        let room: Vec<usize> = goals
            .iter()
            .map(|f| {
                w.scenario().fire_types()[f.fire_type]
                    .crews
                    .map_or(usize::MAX, |c| c as usize)
            })
            .collect();
        let mut crew = vec![0usize; goals.len()];
        let mut miss = vec![1.0f64; goals.len()];
        let mut assigned: Vec<Option<usize>> = vec![None; robots.len()];
        loop {
            let mut best = (0.0, None);
            for (i, row) in e.iter().enumerate() {
                if assigned[i].is_some() {
                    continue;
                }
                for (j, eij) in row.iter().enumerate() {
                    if crew[j] >= room[j] {
                        continue;
                    }
                    let gain = goals[j].danger * eij * miss[j];
                    if gain > best.0 {
                        best = (gain, Some((i, j)));
                    }
                }
            }
            let Some((i, j)) = best.1 else { break };
            assigned[i] = Some(j);
            crew[j] += 1;
            miss[j] *= 1.0 - e[i][j];
        }
        self.assignment = vec![None; w.robots().len()];
        for (r, a) in robots.iter().zip(assigned) {
            self.assignment[r.id as usize] = a.map(|j| goals[j].id);
        }
    }

    pub(super) fn commands(&mut self, w: &World) -> Vec<RobotCommand> {
        remember(w, &mut self.known);
        let stale = self
            .assignment
            .iter()
            .flatten()
            .any(|&id| w.fire(id).is_none_or(|f| !f.is_burning()));
        if w.tick().is_multiple_of(self.epoch) || stale || self.assignment.is_empty() {
            self.plan(w);
        }
        w.robots()
            .iter()
            .filter(|r| r.is_active())
            .map(|r| {
                match self
                    .assignment
                    .get(r.id as usize)
                    .copied()
                    .flatten()
                    .and_then(|id| w.fire(id))
                {
                    Some(f) => work(w, r, f),
                    None => self.explorer.command(w, r),
                }
            })
            .collect()
    }
}

/// Which reference controller drives a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Policy {
    NearestOwn,
    NearestShared,
    GreedyPrior,
    GreedyTruth,
}

/// Runs `scenario` to its end under `policy`; returns the world.
pub(super) fn run(scenario: &Scenario, policy: Policy) -> World {
    let mut w = World::new(scenario);
    let epoch = scenario.planning().epoch_ticks;
    let mut greedy = match policy {
        Policy::GreedyPrior => Some(Greedy::new(false, epoch)),
        Policy::GreedyTruth => Some(Greedy::new(true, epoch)),
        _ => None,
    };
    let mut known = Vec::new();
    let mut explorer = Explorer::default();
    while !w.finished() {
        let commands = match (policy, greedy.as_mut()) {
            (Policy::NearestOwn, _) => nearest_commands(&w, None, Some(&mut explorer)),
            (Policy::NearestShared, _) => {
                remember(&w, &mut known);
                nearest_commands(&w, Some(&known), Some(&mut explorer))
            }
            (_, Some(g)) => g.commands(&w),
            (_, None) => Vec::new(),
        };
        let report = w.step(&commands);
        assert!(report.damage <= report.baseline_damage + 1e-12);
    }
    w
}

fn summary(w: &World) -> String {
    let out = w.fires().iter().filter(|f| !f.is_burning()).count();
    let times: Vec<String> = w
        .fires()
        .iter()
        .map(|f| f.removed_tick.map_or("-".to_owned(), |t| t.to_string()))
        .collect();
    format!(
        "prevented {:6.3}  out {out}/{}  removed at [{}]  active robots {}",
        w.prevented_fraction(),
        w.fires().len(),
        times.join(" "),
        w.active_robots()
    )
}

/// Mean prevented fraction over `seeds` for each policy.
pub(super) fn compare(scenario: &Scenario, seeds: &[u64], policies: &[Policy]) -> Vec<f64> {
    policies
        .iter()
        .map(|&p| {
            let mut total = 0.0;
            for &seed in seeds {
                let s = scenario.with_overrides(None, None, Some(seed)).unwrap();
                let w = run(&s, p);
                println!("{:<14} seed {seed:>4}: {}", format!("{p:?}"), summary(&w));
                total += w.prevented_fraction();
            }
            total / seeds.len() as f64
        })
        .collect()
}

const POLICIES: [Policy; 4] = [
    Policy::NearestOwn,
    Policy::NearestShared,
    Policy::GreedyPrior,
    Policy::GreedyTruth,
];

/// Mean prevented fraction of (nearest own, nearest shared, greedy on priors, greedy on truth).
fn measure(scenario: &Scenario, seeds: &[u64]) -> (f64, f64, f64, f64) {
    let m = compare(scenario, seeds, &POLICIES);
    for (p, v) in POLICIES.iter().zip(&m) {
        println!("{}: {p:?} mean prevented fraction {v:.3}", scenario.name());
    }
    (m[0], m[1], m[2], m[3])
}

#[test]
fn paper_scenario_rewards_type_aware_allocation_and_learning() {
    // Measured (seeds 1, 2, 3): nearest 0.166 / 0.155, greedy on priors 0.486, greedy on the
    // true qualities 0.931.
    let (own, shared, prior, truth) = measure(&Scenario::paper().unwrap(), &[1, 2, 3]);
    let nearest = own.max(shared);
    assert!(nearest > 0.05, "nearest does something: {nearest}");
    assert!(
        prior > nearest + 0.15,
        "priors {prior} vs nearest {nearest}"
    );
    assert!(
        truth > prior + 0.2,
        "learning pays: truth {truth} vs priors {prior}"
    );
    assert!(
        truth > 0.85,
        "a good allocation puts the fires out: {truth}"
    );
}

#[test]
fn small_scenario_rewards_type_aware_allocation() {
    // Measured (seeds 1, 2, 3): nearest 0.155, priors 0.352, truth 0.674.
    let s =
        Scenario::from_toml(include_str!("../../../scenarios/small.toml"), "small.toml").unwrap();
    let (own, shared, prior, truth) = measure(&s, &[1, 2, 3]);
    assert!(prior > own.max(shared) + 0.1);
    assert!(truth > prior + 0.2);
}

#[test]
fn arrivals_scenario_rewards_type_aware_allocation() {
    // Measured (seeds 1, 2, 3): nearest 0.049 / 0.014, priors 0.322, truth 0.754.
    let s = Scenario::from_toml(
        include_str!("../../../scenarios/arrivals.toml"),
        "arrivals.toml",
    )
    .unwrap();
    let (own, shared, prior, truth) = measure(&s, &[1, 2, 3]);
    assert!(prior > own.max(shared) + 0.1);
    assert!(truth > prior + 0.2);
}

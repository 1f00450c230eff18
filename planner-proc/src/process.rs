//! The planner as a process of a swarm run: each planning problem the Analyzer publishes is
//! solved with the library and answered with an assignment for every robot.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use bus::topics::{AssignmentTopic, FrameTopic, PresenceTopic, ProblemTopic};
use bus::{
    AssignmentHeader, Bus, BusConfig, BusError, Candidate, Ending, FrameFlags, NONE, Presence,
    PresenceRole, PresenceState, ProblemHeader, ProblemObjective, Rejection, RobotOrder,
    SENDER_PLANNER, UNLIMITED, WaitSet, Wake,
};

use crate::memory::{EpochContext, EpochOutcome, Memory, MemoryConfig, MemoryError};
use crate::model::{ModelError, ObjectiveKind, Problem, ProblemSpec};
use crate::solver::{self, Algorithm, SolveError, SolveOptions};

/// How the planner process solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Policy {
    /// FIPS PSO steered by the Q-learning memory (the paper's planner).
    Fips,
    /// The same FIPS PSO without memory.
    FipsNomem,
    /// Budget-aware greedy, maximum marginal return.
    Greedy,
}

impl Policy {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Policy::Fips => "fips",
            Policy::FipsNomem => "fips-nomem",
            Policy::Greedy => "greedy",
        }
    }
}

/// Command line of the planner process.
#[derive(Debug, Clone, clap::Args)]
pub struct PlannerArgs {
    /// Solver policy.
    #[arg(long, value_enum, default_value = "fips")]
    pub policy: Policy,
    /// Seed of the solver (each epoch solves with seed + epoch).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// PSO iterations per epoch. The in-loop planner stops on iterations, not time, so that a
    /// lockstep run is deterministic.
    #[arg(long, default_value_t = 200)]
    pub iterations: u64,
    /// Stop a solve after this many iterations without improvement.
    #[arg(long, default_value_t = 40)]
    pub stall_iterations: u64,
    /// Safety cap on one solve's wall time, milliseconds; 0 = none. A lockstep run passes 0: a
    /// wall-time cap makes the answer depend on the machine's load, and the solve is already
    /// bounded by its iterations. A realtime run keeps the cap, since there the world does not
    /// wait for the planner.
    #[arg(long, default_value_t = 250)]
    pub time_cap_ms: u64,
    /// File the Q-learning memory is saved to after every epoch and restored from at start.
    #[arg(long)]
    pub memory_file: Option<PathBuf>,
    /// Leave if no message arrives for this long while the orchestrator is gone, seconds.
    #[arg(long, default_value_t = 2.0)]
    pub orphan_check_s: f64,
    /// Write each problem solved into this directory as a JSON instance
    /// (`epoch-NNNNNN.json`, solved with seed `--seed` + epoch), so that the run's solves can
    /// be replayed and profiled offline with `planner-proc solve --instance`. Written after
    /// the answer is sent, so the lockstep does not wait for it.
    #[arg(long, value_name = "DIR")]
    pub problem_dir: Option<PathBuf>,
    /// The run's bus.
    #[command(flatten)]
    pub bus: BusConfig,
}

/// Why the planner process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The memory could not be created or restored.
    #[error("planner memory: {0}")]
    Memory(#[from] MemoryError),
    /// The memory file could not be written.
    #[error("cannot save the planner memory to {path}: {source}")]
    Save {
        /// The file.
        path: PathBuf,
        /// Why.
        source: bus::run_files::RunFileError,
    },
    /// The orchestrator died; the planner left.
    #[error("the orchestrator is gone")]
    Orphaned,
    /// The problem directory cannot be written.
    #[error("--problem-dir {path}: {source}")]
    ProblemDir {
        /// The directory.
        path: PathBuf,
        /// Why.
        source: bus::user_files::OutputError,
    },
    /// A problem could not be written.
    #[error("cannot write the problem to {path}: {source}")]
    WriteProblem {
        /// The file.
        path: PathBuf,
        /// Why.
        source: bus::run_files::RunFileError,
    },
}

/// A problem received from the bus, converted for the library.
#[derive(Debug)]
pub struct Received {
    /// The header as sent.
    pub header: ProblemHeader,
    /// The library's problem (rows: robots that have a candidate; columns: the goals).
    pub problem: Problem,
}

/// Builds the library's problem from a problem message. Robots are the ones that appear in a
/// candidate pair (the others have nothing to do), in id order; goals are the header's.
pub fn to_problem(header: &ProblemHeader, candidates: &[Candidate]) -> Result<Problem, ModelError> {
    let goals = header.goals();
    let mut rows: BTreeMap<u32, usize> = BTreeMap::new();
    for c in candidates {
        let next = rows.len();
        rows.entry(c.robot).or_insert(next);
    }
    // Re-number in id order so the problem does not depend on the candidates' order.
    for (k, row) in rows.values_mut().enumerate() {
        *row = k;
    }
    let (n, m) = (rows.len(), goals.len());
    let mut p = vec![vec![0.0; m]; n];
    let mut cost = vec![vec![None; m]; n];
    for c in candidates {
        let (Some(&i), j) = (rows.get(&c.robot), c.goal as usize) else {
            continue;
        };
        if j < m {
            p[i][j] = c.effect as f64;
            cost[i][j] = Some(c.cost as f64);
        }
    }
    let objective = match header.objective {
        ProblemObjective::SATURATING => ObjectiveKind::Saturating,
        ProblemObjective::ADDITIVE => ObjectiveKind::Additive,
        // The port's validation rejects it first; a header from elsewhere gets the same answer.
        ProblemObjective(other) => {
            return Err(ModelError::InvalidValue {
                field: "objective".into(),
                reason: format!("unknown objective {other}"),
            });
        }
    };
    Problem::new(ProblemSpec {
        objective,
        weights: goals.iter().map(|g| g.weight).collect(),
        p,
        cost: Some(cost),
        budget: (header.has_budget != 0).then_some(header.budget),
        capacity: Some(
            goals
                .iter()
                .map(|g| (g.capacity != UNLIMITED).then_some(g.capacity))
                .collect(),
        ),
        robot_ids: Some(rows.keys().copied().collect()),
        goal_ids: Some(goals.iter().map(|g| g.goal).collect()),
    })
}

/// The planner's state across epochs.
pub struct Planner {
    policy: Policy,
    options: SolveOptions,
    memory: Option<Memory>,
    last_epoch: u64,
}

impl std::fmt::Debug for Planner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Planner")
            .field("policy", &self.policy)
            .field("last_epoch", &self.last_epoch)
            .finish()
    }
}

/// One epoch's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// Goal index per robot id (`None` = no goal), for robots `0..robots`.
    pub orders: Vec<Option<usize>>,
    /// Objective `W`.
    pub objective: f64,
    /// Upper bound on `W`.
    pub upper_bound: f64,
    /// Cost of the assignment.
    pub cost: f64,
    /// Solve wall time.
    pub elapsed: Duration,
    /// The memory recalled earlier solutions of a similar problem for this solve.
    pub memory_hit: bool,
}

impl Planner {
    /// A planner with `policy`; `memory` is the restored memory for FIPS, if any.
    pub fn new(args: &PlannerArgs, memory: Option<Memory>) -> Result<Self, PlannerError> {
        let options = SolveOptions {
            algorithm: match args.policy {
                Policy::Greedy => Algorithm::Greedy,
                Policy::Fips | Policy::FipsNomem => Algorithm::Fips,
            },
            seed: args.seed,
            time_limit: (args.time_cap_ms > 0).then(|| Duration::from_millis(args.time_cap_ms)),
            max_iterations: args.iterations.max(1),
            stall_iterations: Some(args.stall_iterations.max(1)),
            ..SolveOptions::default()
        };
        let memory = match args.policy {
            Policy::Fips => Some(match memory {
                Some(m) => m,
                None => Memory::new(MemoryConfig::default())?,
            }),
            Policy::FipsNomem | Policy::Greedy => None,
        };
        Ok(Self {
            policy: args.policy,
            options,
            memory,
            last_epoch: 0,
        })
    }

    /// The newest epoch answered.
    pub fn last_epoch(&self) -> u64 {
        self.last_epoch
    }

    /// The memory, if the policy has one.
    pub fn memory(&self) -> Option<&Memory> {
        self.memory.as_ref()
    }

    /// Solves the problem of `header`; `robots` is the run's robot count. Feeds the problem's
    /// reward (for the previous epoch) to the memory first.
    pub fn answer(
        &mut self,
        header: &ProblemHeader,
        problem: &Problem,
        robots: usize,
    ) -> Result<Answer, SolveError> {
        if let Some(memory) = self.memory.as_mut()
            && self.last_epoch > 0
        {
            let outcome = EpochOutcome {
                epoch: self.last_epoch,
                prevented_damage: header.reward,
                per_goal: Vec::new(),
            };
            if let Err(e) = memory.reward(&outcome) {
                tracing::debug!(error = %e, "reward not applied");
            }
        }
        let options = SolveOptions {
            seed: self.options.seed.wrapping_add(header.epoch),
            ..self.options.clone()
        };
        let (solution, memory_hit) = match self.memory.as_mut() {
            Some(memory) => {
                let before = memory.hits();
                let s = memory
                    .solve(
                        problem,
                        &options,
                        &EpochContext {
                            epoch: header.epoch,
                        },
                    )
                    .map_err(|e| match e {
                        MemoryError::Solve(s) => s,
                        other => SolveError::Options(other.to_string()),
                    })?;
                (s, memory.hits() > before)
            }
            None => (solver::solve(problem, &options)?, false),
        };
        self.last_epoch = header.epoch;
        let mut orders = vec![None; robots];
        for (row, goal) in solution.assignment.iter().enumerate() {
            if let (Some(&robot), Some(goal)) = (problem.robot_ids().get(row), goal)
                && let Some(slot) = orders.get_mut(robot as usize)
            {
                *slot = Some(*goal);
            }
        }
        Ok(Answer {
            orders,
            objective: solution.objective,
            upper_bound: solution.upper_bound,
            cost: solution.cost,
            elapsed: solution.elapsed,
            memory_hit,
        })
    }
}

/// Runs the planner until the stop frame, a termination signal, or the orchestrator's death.
pub fn run(args: &PlannerArgs) -> Result<Ending, PlannerError> {
    let parent = std::os::unix::process::parent_id();
    let memory = match &args.memory_file {
        Some(path) if path.exists() && args.policy == Policy::Fips => {
            match bus::run_files::read_text(path, bus::run_files::MAX_STATE_BYTES) {
                Ok(text) => match Memory::from_json(&text) {
                    Ok(m) => {
                        tracing::info!(path = %path.display(), "planner memory restored");
                        Some(m)
                    }
                    Err(e) => {
                        tracing::warn!(path = %path.display(), error = %e, "planner memory unusable; starting empty");
                        None
                    }
                },
                Err(e) => {
                    tracing::warn!(path = %path.display(), error = %e, "cannot read planner memory; starting empty");
                    None
                }
            }
        }
        _ => None,
    };
    let mut planner = Planner::new(args, memory)?;
    if let Some(dir) = &args.problem_dir {
        bus::user_files::prepare_dir(dir).map_err(|source| PlannerError::ProblemDir {
            path: dir.clone(),
            source,
        })?;
    }
    let bus = Bus::join(&args.bus, "planner")?;
    let problems = bus.slice_subscriber::<ProblemTopic>()?;
    let frames = bus.slice_subscriber::<FrameTopic>()?;
    let mut out = bus.slice_publisher::<AssignmentTopic>(SENDER_PLANNER)?;
    let mut presence = bus.publisher::<PresenceTopic>(SENDER_PLANNER)?;
    let set = WaitSet::new()?;
    let waiter = set.attach(&[&problems, &frames])?;
    let robots = args.bus.robots as usize;
    presence.send(Presence {
        role: PresenceRole::PLANNER,
        state: PresenceState::HELLO,
        pid: std::process::id(),
        ..Default::default()
    })?;
    let silence = Duration::from_secs_f64(args.orphan_check_s.max(0.05));
    // The newest tick of a frame seen: what a problem's epoch and tick are judged against.
    let mut clock: Option<u64> = None;
    loop {
        match waiter.wait(silence)? {
            Wake::Terminate => return Ok(Ending::Terminated),
            Wake::Timeout => {
                if std::os::unix::process::parent_id() != parent {
                    return Err(PlannerError::Orphaned);
                }
                continue;
            }
            Wake::Ready { .. } => {}
        }
        let mut stop = false;
        frames.drain(|view| {
            let h = view.header();
            stop |= h.flags.contains(FrameFlags::STOP);
            clock = Some(clock.map_or(h.tick, |t: u64| t.max(h.tick)));
        })?;
        if stop {
            return Ok(Ending::Stopped);
        }
        // Only the newest problem matters; older ones queued behind it are superseded.
        let mut newest: Option<Received> = None;
        problems.drain(|view| {
            let header = *view.header();
            if header.epoch <= planner.last_epoch()
                || newest
                    .as_ref()
                    .is_some_and(|n| n.header.epoch >= header.epoch)
            {
                problems.reject(Rejection::Stale {
                    field: "problem.epoch",
                });
                return;
            }
            // Far ahead of the clock: solved, it would make every real problem look stale.
            // Before its first frame (just restarted) the planner has no clock to judge by.
            if let Some(t) = clock
                && let Err(why) = bus::check_not_ahead("problem.epoch", header.epoch, t)
                    .and_then(|()| bus::check_not_ahead("problem.tick", header.tick, t))
            {
                problems.reject(why);
                return;
            }
            let Ok(candidates) = view.entries() else {
                return;
            };
            match to_problem(&header, candidates) {
                Ok(problem) => newest = Some(Received { header, problem }),
                Err(e) => {
                    tracing::warn!(epoch = header.epoch, error = %e, "problem rejected");
                    problems.reject(Rejection::OutOfRange { field: "problem" });
                }
            }
        })?;
        let Some(received) = newest else { continue };
        let started = Instant::now();
        let answer = match planner.answer(&received.header, &received.problem, robots) {
            Ok(a) => a,
            Err(e) => {
                tracing::warn!(epoch = received.header.epoch, error = %e, "solve failed; no assignment this epoch");
                continue;
            }
        };
        tracing::debug!(
            epoch = received.header.epoch,
            robots = received.problem.robots(),
            goals = received.problem.goals(),
            solve_ms = answer.elapsed.as_secs_f64() * 1e3,
            objective = answer.objective,
            upper_bound = answer.upper_bound,
            memory_hit = answer.memory_hit,
            "solved"
        );
        let header = received.header;
        out.send_with(
            robots,
            |h: &mut AssignmentHeader| {
                h.epoch = header.epoch;
                h.tick = header.tick;
                h.objective = answer.objective;
                h.upper_bound = answer.upper_bound;
                h.cost = answer.cost;
                h.solve_us = started.elapsed().as_micros().min(u64::MAX as u128) as u64;
                h.memory_hit = u32::from(answer.memory_hit);
                h.rejected = problems.stats().rejected() + frames.stats().rejected();
                // Frames are read for the stop flag only: skipping them while solving is no loss.
                h.dropped = problems.stats().dropped();
                h.n_goals = header.n_goals;
                h.goals = header.goals;
            },
            |i| RobotOrder {
                goal: answer.orders[i].map_or(NONE, |g| g as u32),
            },
        )?;
        if let (Some(path), Some(memory)) = (&args.memory_file, planner.memory()) {
            save_memory(path, memory)?;
        }
        if let Some(dir) = &args.problem_dir {
            save_problem(dir, header.epoch, &received.problem)?;
        }
    }
}

/// Writes `problem` as the JSON instance `DIR/epoch-NNNNNN.json`.
fn save_problem(dir: &std::path::Path, epoch: u64, problem: &Problem) -> Result<(), PlannerError> {
    let path = dir.join(format!("epoch-{epoch:06}.json"));
    let text = crate::instance::to_json(problem).to_string();
    bus::run_files::write(&path, text.as_bytes())
        .map_err(|source| PlannerError::WriteProblem { path, source })
}

/// Writes the memory atomically (a new 0600 file renamed into place), so a restart never
/// reads half of it and no other user can read or plant it.
fn save_memory(path: &std::path::Path, memory: &Memory) -> Result<(), PlannerError> {
    let text = memory.to_json().map_err(PlannerError::Memory)?;
    bus::run_files::write(path, text.as_bytes()).map_err(|source| PlannerError::Save {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::GoalSpec;

    fn header(goals: &[(u32, f64, u32)]) -> ProblemHeader {
        let mut h = ProblemHeader {
            epoch: 1,
            n_goals: goals.len() as u32,
            n_robots: 4,
            ..Default::default()
        };
        for (slot, &(id, w, cap)) in h.goals.iter_mut().zip(goals) {
            *slot = GoalSpec {
                goal: id,
                weight: w,
                capacity: cap,
                ..Default::default()
            };
        }
        h
    }

    #[test]
    fn a_problem_message_becomes_a_library_problem_by_robot_id() {
        let h = header(&[(10, 1.0, UNLIMITED), (11, 2.0, 1)]);
        // Robots 7 and 2 have candidates (in that order); robot 2 must be row 0.
        let c = [
            Candidate {
                robot: 7,
                goal: 1,
                effect: 0.5,
                cost: 1.0,
            },
            Candidate {
                robot: 2,
                goal: 0,
                effect: 0.25,
                cost: 2.0,
            },
        ];
        let p = to_problem(&h, &c).unwrap();
        assert_eq!(p.robot_ids(), &[2, 7]);
        assert_eq!(p.goal_ids(), &[10, 11]);
        assert_eq!(p.e(0, 0), 0.25);
        assert_eq!(p.e(1, 1), 0.5);
        assert!(!p.eligible(0, 1) && !p.eligible(1, 0));
        assert_eq!(p.capacity(1), 1);
    }

    #[test]
    fn the_answer_orders_robots_by_id_and_leaves_the_rest_idle() {
        let h = header(&[(10, 1.0, UNLIMITED)]);
        let c = [Candidate {
            robot: 3,
            goal: 0,
            effect: 0.9,
            cost: 0.0,
        }];
        let p = to_problem(&h, &c).unwrap();
        let bus = BusConfig {
            prefix: "x_".into(),
            root: "/tmp/x".into(),
            robots: 5,
            per_process: None,
        };
        let args = PlannerArgs {
            policy: Policy::Greedy,
            seed: 0,
            iterations: 10,
            stall_iterations: 5,
            time_cap_ms: 1000,
            memory_file: None,
            orphan_check_s: 1.0,
            problem_dir: None,
            bus,
        };
        let mut planner = Planner::new(&args, None).unwrap();
        let a = planner.answer(&h, &p, 5).unwrap();
        assert_eq!(a.orders, vec![None, None, None, Some(0), None]);
        // The bus carries effects as f32.
        assert!((a.objective - 0.9f32 as f64).abs() < 1e-12);
        assert_eq!(planner.last_epoch(), 1);
    }
}

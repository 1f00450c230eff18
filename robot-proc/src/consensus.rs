//! A robot's CBBA on the bus (`--policy cbba`): its bids out, its neighbours' bids in, and
//! one consensus round per frame with `cbba::robot::RobotPlanner`. No Analyzer, no planner.
//!
//! Per frame `t` the robot takes every bids sample queued (the round `t − 1` of every robot is
//! among them: each robot publishes its bids before its report, and the orchestrator sends
//! frame `t` only once every report of `t − 1` is in), keeps those of later rounds for later,
//! runs the round, and publishes its bids of `t` before its report of `t`.

use std::path::PathBuf;
use std::sync::Arc;

use analyzer_proc::AnalyzerConfig;
use bus::topics::{BidsTopic, FrameTopic};
use bus::{Bus, BusError, RobotSense, SlicePublisher, SliceSubscriber, SliceView, WorldMap};
use cbba::robot::{Body, Heard, Learning, Peer, RobotPlanner, Settings};
use nav::{OccupancyGrid, Point};

/// How the robot's CBBA is set up on the command line.
#[derive(Debug, Clone, clap::Args)]
pub struct ConsensusArgs {
    /// The allocation model (the Analyzer's configuration: dangers, crews, growth, the
    /// priors, the suppression model), JSON; required with `--policy cbba`.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Robots farther apart than this hear nothing from each other, metres (default:
    /// unlimited).
    #[arg(long, value_name = "METRES")]
    pub comm_range: Option<f64>,
    /// Whose suppression outcomes the robot's quality estimate learns from.
    #[arg(long, value_enum, default_value = "own")]
    pub learning: LearningArg,
}

/// `--learning`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LearningArg {
    /// Its own outcomes only.
    Own,
    /// Its own and those of the robots of its type it hears.
    Kind,
}

/// Why the robot's CBBA cannot start.
#[derive(Debug, thiserror::Error)]
pub enum ConsensusError {
    /// `--model` is missing.
    #[error("--policy cbba needs --model FILE")]
    NoModel,
    /// `--comm-range` is not a positive finite number.
    #[error("option `--comm-range`: {0} is not a positive number of metres")]
    Range(f64),
    /// The model file cannot be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The model is invalid or does not fit the map.
    #[error("{0}")]
    Model(String),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// The robot's CBBA: its ports, its model, and (once the map is in) its planner.
#[derive(Debug)]
pub(crate) struct Consensus {
    id: u32,
    kind: u32,
    config: AnalyzerConfig,
    settings: Settings,
    planner: Option<RobotPlanner>,
    bids_in: SliceSubscriber<BidsTopic>,
    bids_out: SlicePublisher<BidsTopic>,
    /// Bids received of rounds not used yet.
    inbox: Vec<Heard>,
    heard: u32,
}

impl Consensus {
    /// Reads the model and opens the bids ports (before the robot says hello, so that no
    /// neighbour's first bids can miss it).
    pub(crate) fn open(
        bus: &Bus,
        id: u32,
        kind: u32,
        args: &ConsensusArgs,
    ) -> Result<Self, ConsensusError> {
        let path = args.model.clone().ok_or(ConsensusError::NoModel)?;
        let text = std::fs::read_to_string(&path).map_err(|source| ConsensusError::Read {
            path: path.clone(),
            source,
        })?;
        let config = AnalyzerConfig::from_json(&text, &path.display().to_string())
            .map_err(|e| ConsensusError::Model(e.to_string()))?;
        if let Some(r) = args.comm_range
            && !(r.is_finite() && r > 0.0)
        {
            return Err(ConsensusError::Range(r));
        }
        let settings = Settings {
            comm_range: args.comm_range,
            learning: match args.learning {
                LearningArg::Own => Learning::Own,
                LearningArg::Kind => Learning::Kind,
            },
            ..Settings::default()
        };
        Ok(Self {
            id,
            kind,
            config,
            settings,
            planner: None,
            bids_in: bus.slice_subscriber::<BidsTopic>()?,
            bids_out: bus.slice_publisher::<BidsTopic>(id)?,
            inbox: Vec::new(),
            heard: 0,
        })
    }

    /// The map is in and the robot's grid built: the planner can start.
    pub(crate) fn start(
        &mut self,
        map: &WorldMap,
        grid: Arc<OccupancyGrid>,
    ) -> Result<(), ConsensusError> {
        let planner = RobotPlanner::new(
            self.id,
            self.kind,
            map,
            self.config.clone(),
            grid,
            self.settings,
        )
        .map_err(|e| ConsensusError::Model(e.to_string()))?;
        self.planner = Some(planner);
        Ok(())
    }

    /// Round `tick` on the robot's frame entry `body` and every robot's entry (`peers`).
    /// Returns the fire to work and where it is (`None`: explore); `None` also before the
    /// planner started.
    pub(crate) fn round(
        &mut self,
        tick: u64,
        body: &RobotSense,
        peers: &[Peer],
    ) -> Result<Option<(u32, Point)>, ConsensusError> {
        let inbox = &mut self.inbox;
        self.bids_in.drain(|view| {
            if let Ok(stamps) = view.entries() {
                inbox.push(Heard::from_wire(view.header(), stamps));
            }
        })?;
        let Some(planner) = self.planner.as_mut() else {
            return Ok(None);
        };
        let own = Body {
            position: point(body.position),
            battery: f64::from(body.battery),
            status: body.status,
            fires: body.fires(),
            last_attempt: body.last_attempt,
            last_attempt_fire: body.last_attempt_fire,
            last_attempt_tick: body.last_attempt_tick,
        };
        let decision = planner.round(tick, &own, peers, &self.inbox);
        self.heard = decision.heard;
        // Later rounds (a fast neighbour's) wait for the next frame.
        self.inbox.retain(|h| h.tick >= tick);
        Ok(decision.target)
    }

    /// Publishes the bids of round `tick` (before the report of `tick`).
    pub(crate) fn send(&mut self, tick: u64) -> Result<(), ConsensusError> {
        let Some(planner) = self.planner.as_ref() else {
            return Ok(());
        };
        let out = planner.message(tick, self.heard);
        self.bids_out
            .send_with(out.stamps.len(), |h| *h = out.header, |k| out.stamps[k])?;
        Ok(())
    }

    /// Samples the bids port rejected and saw dropped.
    pub(crate) fn rejected_dropped(&self) -> (u64, u64) {
        (
            self.bids_in.stats().rejected(),
            self.bids_in.stats().dropped(),
        )
    }
}

/// Every robot's body as the frame shows it (an entry that fails validation is left out and
/// counted by the port).
pub(crate) fn peers(view: &SliceView<'_, FrameTopic>) -> Vec<Peer> {
    (0..view.len())
        .filter_map(|k| view.entry(k).ok())
        .map(|e| Peer {
            id: e.robot,
            position: point(e.position),
            status: e.status,
        })
        .collect()
}

fn point(p: bus::Point) -> Point {
    Point::new(f64::from(p.x), f64::from(p.y))
}

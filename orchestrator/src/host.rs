//! `orchestrator host`: the agent on another machine. It joins a run's Zenoh session, runs the
//! robots the orchestrator gives it as its own child processes on its own iceoryx2 bus (own
//! prefix, root and `/dev/shm` files), and bridges their topics to the run (see
//! [`bridge::host`]).
//!
//! The agent supervises its robots as the orchestrator does its own: they get the parent-death
//! signal, so an agent that dies takes them with it, and the next agent removes what a dead
//! one left. A robot that dies is reported to the orchestrator, which treats it as a local
//! robot's death. When the run's orchestrator goes away (its token is gone: it died, or the
//! link broke) the agent ends the run on its side: robots stopped, files removed.

use std::ffi::OsString;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use bridge::{HostLink, HostName, HostRun, Join, Pumped, Secret};
use bus::BusConfig;

use crate::swarm::{Program, Role, Swarm, children_of_self, describe_exit};

/// How often the agent looks at its robots and the link while it forwards reports.
const SLICE: Duration = Duration::from_millis(5);
/// How long robots may take to leave after the stop frame before they are killed.
const STOP_GRACE: Duration = Duration::from_secs(5);

/// Command line of `orchestrator host`.
#[derive(Debug, Clone, clap::Args)]
pub struct HostArgs {
    /// The orchestrator's Zenoh endpoint, e.g. `tcp/192.0.2.7:7447`.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: String,
    /// This host's name, as the orchestrator's `--remote NAME:COUNT` gives it.
    #[arg(long)]
    pub name: String,
    /// Serve one run, then exit (0 if the run ended normally); without it, serve runs until
    /// SIGTERM.
    #[arg(long)]
    pub once: bool,
    /// File whose first line is the run's secret (the same file the orchestrator reads).
    #[arg(long, value_name = "FILE")]
    pub secret_file: PathBuf,
    /// How long to try to reach the orchestrator before giving up.
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..=3600))]
    pub startup_timeout_s: u64,
}

/// Errors of the host agent.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    /// The link failed.
    #[error(transparent)]
    Bridge(#[from] bridge::BridgeError),
    /// The host's bus failed.
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    /// A robot could not be started.
    #[error(transparent)]
    Swarm(#[from] crate::swarm::SwarmError),
    /// A run did not end cleanly on this host.
    #[error("the run ended on this host before its stop: {0}")]
    Aborted(&'static str),
}

/// How one run ended on this host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Served {
    /// The orchestrator's stop frame ended it.
    Completed,
    /// The orchestrator went away mid-run.
    OrchestratorGone,
    /// This agent was told to stop (SIGTERM, SIGINT).
    Terminated,
}

impl HostArgs {
    /// The agent's name and secret, and its endpoint checked: what is wrong with the command
    /// line, found before anything connects.
    pub fn check(&self) -> Result<(HostName, Secret), bridge::BridgeError> {
        bridge::check_endpoint(&self.connect)?;
        Ok((HostName::new(&self.name)?, Secret::read(&self.secret_file)?))
    }
}

/// Runs the agent: joins the orchestrator at `args.connect` and serves one run (`--once`) or
/// runs until SIGTERM. `exe` is the program the robots run (this binary).
pub fn serve(args: &HostArgs, exe: PathBuf) -> Result<(), HostError> {
    let (name, secret) = args.check()?;
    match bus::liveness::purge_stale_runs(&crate::run::bus_base()) {
        Ok(r) if r.shm_files + r.roots > 0 => {
            tracing::info!(
                shm_files = r.shm_files,
                roots = r.roots,
                "removed what dead agents left"
            );
        }
        Ok(_) => {}
        Err(e) => tracing::warn!(error = %e, "cannot look for what dead agents left"),
    }
    let link = HostLink::connect(
        &args.connect,
        &name,
        &secret,
        Duration::from_secs(args.startup_timeout_s),
    )?;
    tracing::info!(host = %name, endpoint = %args.connect, pid = std::process::id(), "host agent up");
    let mut outcome = Ok(());
    loop {
        if bus::take_termination() {
            break;
        }
        let Some(join) = link.next_join(Duration::from_millis(100)) else {
            continue;
        };
        let served = serve_run(&link, join, &exe);
        match &served {
            Ok(how) => tracing::info!(host = %name, ending = ?how, "run served"),
            Err(e) => tracing::warn!(host = %name, error = %e, "run failed on this host"),
        }
        let stop = args.once || matches!(served, Ok(Served::Terminated));
        outcome = match served {
            Ok(Served::Completed) | Ok(Served::Terminated) => Ok(()),
            Ok(Served::OrchestratorGone) => Err(HostError::Aborted("the orchestrator went away")),
            Err(e) => Err(e),
        };
        if stop {
            break;
        }
    }
    link.close();
    outcome
}

fn serve_run(link: &HostLink, join: Join, exe: &std::path::Path) -> Result<Served, HostError> {
    let request = join.request.clone();
    let policy = match request.policy.as_str() {
        "planner" | "nearest" => request.policy.clone(),
        other => {
            join.refuse(format!("unknown robot policy `{other}`"))?;
            return Err(HostError::Aborted("refused: unknown robot policy"));
        }
    };
    let bus_config = match BusConfig::unique(&crate::run::bus_base(), request.robots_total) {
        Ok(c) => c,
        Err(e) => {
            join.refuse(e.to_string())?;
            return Err(e.into());
        }
    };
    // Declared first, dropped last: whatever of the run is still there goes after the ports.
    let guard = bus::liveness::RunGuard::new(&bus_config);
    let mut run = match HostRun::start(link, &request, &bus_config) {
        Ok(run) => run,
        Err(e) => {
            join.refuse(e.to_string())?;
            return Err(e.into());
        }
    };
    join.accept()?;
    let program = Program {
        exe: exe.to_path_buf(),
        common_args: bus_config.to_args(),
        // As the orchestrator's own robots under the default `--robot-scheduling`.
        batch_robots: true,
        // A host runs robots only.
        idle_planning: false,
    };
    let mut swarm = Swarm::new();
    for seat in &request.seats {
        let args: Vec<OsString> = vec![
            "--id".into(),
            seat.id.to_string().into(),
            "--kind".into(),
            seat.kind.to_string().into(),
            "--policy".into(),
            policy.clone().into(),
        ];
        swarm.spawn(Role::Robot(seat.id), &program, "robot", &args)?;
    }
    tracing::info!(
        robots = request.seats.len(),
        run = format!("{:016x}", request.run),
        "robots started"
    );

    let mut stopped_at: Option<Instant> = None;
    let served = loop {
        if run.pump(SLICE)? == Pumped::Terminate {
            break Served::Terminated;
        }
        if run.stopped() {
            stopped_at.get_or_insert_with(Instant::now);
        }
        if swarm.child_event() {
            for (role, pid, status) in swarm.reap() {
                // After the stop frame robots leave: that is no news for the orchestrator.
                if let (Role::Robot(id), None) = (role, stopped_at) {
                    tracing::warn!(%role, pid, exit = describe_exit(status), "robot ended");
                    run.robot_ended(id, describe_exit(status))?;
                }
            }
        }
        if run.orchestrator_gone() {
            tracing::warn!("the orchestrator is gone; ending the run here");
            break Served::OrchestratorGone;
        }
        if let Some(since) = stopped_at
            && (swarm.running() == 0 || since.elapsed() >= STOP_GRACE)
        {
            break Served::Completed;
        }
    };
    if served != Served::Completed {
        // Nobody will send them a stop frame: they are told to leave (cleanly, files removed).
        for seat in &request.seats {
            swarm.signal(Role::Robot(seat.id), libc::SIGTERM);
        }
    }
    // The robots' byes, if any are still queued.
    run.pump(Duration::ZERO)?;
    let killed = swarm.shut_down(if served == Served::Completed {
        Duration::ZERO
    } else {
        Duration::from_secs(2)
    });
    if !killed.is_empty() {
        tracing::warn!(count = killed.len(), "robots had to be killed");
    }
    drop(swarm);
    run.finish(|| {
        drop(guard);
        let left = bus::liveness::leftovers(&bus_config)
            .map_or(0, |l| l.processes.len() + l.shm_files.len() + l.roots.len());
        (left + children_of_self()) as u32
    })?;
    Ok(served)
}

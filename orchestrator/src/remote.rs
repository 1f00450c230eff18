//! Robots on other hosts, as a run sees them: `run --listen ENDPOINT --remote NAME:COUNT`.
//!
//! The last robot ids of the swarm go to the hosts, in the order given: with `--remote a:10
//! --remote b:5` in a swarm of 100, host `a` runs robots 85–94 and `b` 95–99. Their reports
//! come onto the orchestrator's bus through the bridge, so the lockstep treats them as it
//! treats local robots; what it must learn from the link is only which of them were lost (a
//! host gone, or a robot process that ended on its host), see [`Remote::poll`].
//!
//! A host that is lost does not rejoin the run: its robots are lost like killed local robots
//! (which are not restarted either), their goals go to the survivors, and a later connection
//! under its name is counted (`bridge.rejoins_refused`) and ignored.

use std::path::PathBuf;
use std::str::FromStr;
use std::time::{Duration, Instant};

use bridge::{HostName, HostPlan, HostSummary, Hub, LinkEvent, Seat, Secret};
use bus::BusConfig;
use serde::{Deserialize, Serialize};

use crate::report::{Latency, Percentiles};
use crate::world::World;

/// How long the hosts may take to say they are done after the stop frame.
const FINISH: Duration = Duration::from_secs(5);

/// `--remote NAME:COUNT`: a host and how many robots it runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RemoteHost {
    /// The host's name (its agent's `--name`).
    pub name: HostName,
    /// Robots it runs.
    pub count: u32,
}

impl FromStr for RemoteHost {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (name, count) = s
            .split_once(':')
            .ok_or_else(|| format!("`{s}`: expected NAME:COUNT"))?;
        let name = HostName::new(name).map_err(|e| format!("`{s}`: {e}"))?;
        let count: u32 = count
            .parse()
            .map_err(|_| format!("`{s}`: COUNT `{count}` is not a number"))?;
        if count == 0 {
            return Err(format!("`{s}`: COUNT must be at least 1"));
        }
        Ok(Self { name, count })
    }
}

/// Where the run listens for its hosts and which ones it waits for.
#[derive(Debug, Clone)]
pub struct RemoteConfig {
    /// The Zenoh endpoint to listen on (`--listen`).
    pub listen: String,
    /// The run's secret (`--secret-file`).
    pub secret_file: PathBuf,
    /// The hosts (`--remote`, repeatable).
    pub hosts: Vec<RemoteHost>,
}

/// Errors of setting up the remote part of a run; every one before a tick starts.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// The hosts ask for more robots than the swarm has, or a host is named twice.
    #[error("--remote: {0}")]
    Plan(String),
    /// The link failed.
    #[error(transparent)]
    Bridge(#[from] bridge::BridgeError),
}

impl RemoteConfig {
    /// Which robot ids each host runs, in a swarm of `robots`.
    pub fn plan(&self, robots: u32) -> Result<Vec<(HostName, std::ops::Range<u32>)>, RemoteError> {
        let total: u64 = self.hosts.iter().map(|h| h.count as u64).sum();
        if total > robots as u64 {
            return Err(RemoteError::Plan(format!(
                "the hosts would run {total} robots, the swarm has {robots}"
            )));
        }
        let mut names: Vec<&HostName> = self.hosts.iter().map(|h| &h.name).collect();
        names.sort();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(RemoteError::Plan(format!("host `{}` is named twice", w[0])));
        }
        let mut next = robots - total as u32;
        Ok(self
            .hosts
            .iter()
            .map(|h| {
                let ids = next..next + h.count;
                next += h.count;
                (h.name.clone(), ids)
            })
            .collect())
    }
}

/// The remote part of a run.
pub(crate) struct Remote {
    hub: Hub,
    plans: Vec<HostPlan>,
    /// Robot id → index into `plans`, for remote robots.
    host_of: Vec<Option<usize>>,
}

impl std::fmt::Debug for Remote {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Remote")
            .field("hosts", &self.plans.len())
            .finish()
    }
}

/// A host lost, as the lockstep acts on it.
#[derive(Debug, Clone)]
pub(crate) struct LostHost {
    pub name: String,
    pub robots: Vec<u32>,
    pub detect_ms: f64,
    pub agent_pid: u32,
}

/// What the link tells the lockstep.
#[derive(Debug, Clone)]
pub(crate) enum RemoteEvent {
    HostLost(LostHost),
    RobotEnded { id: u32, exit: String },
}

impl Remote {
    /// Opens the endpoint. Fails before anything starts on a bad plan, secret or endpoint.
    pub(crate) fn listen(config: &RemoteConfig, world: &World) -> Result<Self, RemoteError> {
        let robots = world.robots().len() as u32;
        let plan = config.plan(robots)?;
        let secret = Secret::read(&config.secret_file)?;
        let names: Vec<HostName> = plan.iter().map(|(n, _)| n.clone()).collect();
        let hub = Hub::listen(&config.listen, &secret, &names)?;
        let mut host_of = vec![None; robots as usize];
        let plans = plan
            .into_iter()
            .enumerate()
            .map(|(k, (name, ids))| {
                let seats = ids
                    .map(|id| {
                        host_of[id as usize] = Some(k);
                        Seat {
                            id,
                            kind: world.robots()[id as usize].robot_type as u32,
                        }
                    })
                    .collect();
                HostPlan { name, seats }
            })
            .collect();
        tracing::info!(endpoint = %config.listen, "listening for hosts");
        Ok(Self {
            hub,
            plans,
            host_of,
        })
    }

    /// True if robot `id` runs on another host.
    pub(crate) fn is_remote(&self, id: u32) -> bool {
        self.host_of.get(id as usize).is_some_and(Option::is_some)
    }

    /// Waits for every host and gives it its robots; then carries the run's samples between
    /// the orchestrator's bus (its services created) and the hosts.
    pub(crate) fn join(
        &mut self,
        bus: &BusConfig,
        policy: &str,
        timeout: Duration,
    ) -> Result<(), RemoteError> {
        self.hub
            .admit(&self.plans, self.host_of.len() as u32, policy, timeout)?;
        self.hub.start(bus)?;
        Ok(())
    }

    /// What happened on the link since the last call (one atomic load when nothing did).
    pub(crate) fn poll(&self) -> Vec<RemoteEvent> {
        self.hub
            .poll()
            .into_iter()
            .map(|e| match e {
                LinkEvent::HostLost {
                    name,
                    robots,
                    agent_pid,
                    detect_ms,
                } => RemoteEvent::HostLost(LostHost {
                    agent_pid,
                    name: name.to_string(),
                    robots,
                    detect_ms,
                }),
                LinkEvent::RobotEnded { id, exit } => RemoteEvent::RobotEnded { id, exit },
            })
            .collect()
    }

    /// Each robot's host name (`local` for the orchestrator's own host).
    pub(crate) fn robot_hosts(&self) -> Vec<String> {
        self.host_of
            .iter()
            .map(|h| h.map_or_else(|| "local".to_string(), |k| self.plans[k].name.to_string()))
            .collect()
    }

    /// Ends the link after the stop frame and returns what the report says of it.
    pub(crate) fn finish(self) -> Hosts {
        let refused = self.hub.refused();
        let rejoins = self.hub.rejoins_refused();
        let strays = self.hub.strays();
        let started = Instant::now();
        let hosts = self.hub.finish(FINISH);
        tracing::debug!(ms = started.elapsed().as_millis() as u64, "hosts finished");
        Hosts {
            hosts: hosts.iter().map(HostLine::from).collect(),
            link: LinkHealth {
                refused_peers: refused,
                rejoins_refused: rejoins,
                strays,
            },
        }
    }
}

/// The remote part of `report.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Hosts {
    /// Every host of the run.
    pub hosts: Vec<HostLine>,
    /// The link as a whole.
    pub link: LinkHealth,
}

/// The link's health, for `report.json` (`bridge`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkHealth {
    /// Peers the run's session refused: no secret, a wrong one, or a name not in `--remote`.
    pub refused_peers: u64,
    /// Lost hosts that connected again (they do not rejoin).
    pub rejoins_refused: u64,
    /// Samples under no admitted host's keys.
    pub strays: u64,
}

/// One host in `report.json`: the link's figures of the host (name, robots, agent pid,
/// samples each way, refusals, clock offset, lost, leftovers) and its frame latency.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HostLine {
    /// The link's figures.
    #[serde(flatten)]
    pub link: HostSummary,
    /// One-way frame latency, orchestrator publish → the host's bus, ms.
    pub frame_latency_ms: Percentiles,
    /// Frames whose latency it reported.
    pub frames_measured: usize,
}

impl From<&HostSummary> for HostLine {
    fn from(s: &HostSummary) -> Self {
        let mut latency = Latency::new();
        for us in &s.frame_latency_us {
            latency.record_us(*us as u64);
        }
        Self {
            link: HostSummary {
                frame_latency_us: Vec::new(),
                ..s.clone()
            },
            frame_latency_ms: latency.percentiles(),
            frames_measured: s.frame_latency_us.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(hosts: &[&str]) -> RemoteConfig {
        RemoteConfig {
            listen: "tcp/127.0.0.1:0".into(),
            secret_file: PathBuf::from("/nonexistent"),
            hosts: hosts.iter().map(|h| h.parse().unwrap()).collect(),
        }
    }

    #[test]
    fn hosts_get_the_last_ids_in_the_order_given() {
        let plan = config(&["a:10", "b:5"]).plan(100).unwrap();
        assert_eq!(plan[0].1, 85..95);
        assert_eq!(plan[1].1, 95..100);
    }

    #[test]
    fn bad_plans_are_refused() {
        assert!(config(&["a:60", "b:50"]).plan(100).is_err());
        assert!(config(&["a:1", "a:2"]).plan(100).is_err());
        for bad in ["a", "a:0", "a:x", "a/b:3", ":3"] {
            assert!(bad.parse::<RemoteHost>().is_err(), "{bad}");
        }
    }
}

//! What `swarm up` is asked to run: the options of one deployment and, across
//! hosts, this host's share of the manifest.

use std::net::SocketAddrV4;
use std::path::PathBuf;

use swarm_runtime::deployment::{Deployment, HostConfig};
use swarm_station::TriggerKind;

use super::restart::RestartPolicy;

/// How to run a deployment.
#[derive(Debug, Clone)]
pub struct UpOptions {
    /// Scenario file (passed on to every child).
    pub scenario_path: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Replace an existing output folder.
    pub force: bool,
    /// Real-time speed-up.
    pub speed: f64,
    /// Deployment domain.
    pub domain: String,
    /// Run seed.
    pub seed: u64,
    /// Trigger.
    pub trigger: TriggerKind,
    /// A person answers at this terminal.
    pub interactive: bool,
    /// Serve the web console here in place of the scripted operator.
    pub console: Option<SocketAddrV4>,
    /// The name of the operator this host starts (default: the host's first
    /// declared name, or `operator`).
    pub operator: Option<swarm_runtime::msg::OperatorName>,
    /// Write plots.
    pub plots: bool,
    /// Extra arguments for one agent (test hooks), by robot id.
    pub agent_extra: Vec<(u32, Vec<String>)>,
    /// Across hosts: the manifest, and which of its hosts this is.
    pub multi_host: Option<MultiHost>,
    /// Common start instant; default: now plus the setup time.
    pub start_ns: Option<u64>,
    /// Agents tick at staggered phases of the period.
    pub stagger: bool,
    /// The station's wait for samples (`swarm station --wake`).
    pub station_wake: crate::roles::station::WakeMode,
    /// Robots per agent process: 1 (the default) runs each robot as its own
    /// process; K > 1 runs fleets of up to K consecutive robots (scale runs).
    pub robots_per_process: usize,
    /// Record every topic into `run.mcap` (a recorder process on the station's host).
    pub record: bool,
    /// Serve the recorder's channels live over the Foxglove WebSocket protocol here.
    pub live: Option<SocketAddrV4>,
    /// When a dead agent is started again.
    pub restart: RestartPolicy,
}

impl UpOptions {
    /// A plain on-host deployment in real time, scripted operator, no plots
    /// (what the benchmarks run).
    pub fn on_host(scenario_path: PathBuf, out: PathBuf, domain: String) -> Self {
        Self {
            scenario_path,
            out,
            force: false,
            speed: 1.0,
            domain,
            seed: 0,
            trigger: TriggerKind::Hddm,
            interactive: false,
            console: None,
            operator: None,
            plots: false,
            agent_extra: Vec::new(),
            multi_host: None,
            start_ns: None,
            stagger: false,
            station_wake: crate::roles::station::WakeMode::Event,
            robots_per_process: 1,
            record: true,
            live: None,
            restart: RestartPolicy::default(),
        }
    }
}

/// This host's share of a multi-host deployment.
#[derive(Debug, Clone)]
pub struct MultiHost {
    /// Manifest file (passed on to the children).
    pub path: PathBuf,
    /// The manifest.
    pub deployment: Deployment,
    /// This host's name.
    pub host: String,
}

impl MultiHost {
    /// This host's entry of the manifest.
    pub(super) fn me(&self) -> &HostConfig {
        self.deployment.host(&self.host).expect("checked when parsing arguments")
    }

    /// The robots whose services a process of this host opens at most:
    /// with a shard here, the ones it supervises or stands by for and the
    /// host's own (the bridge carries both); without one, the host's own.
    /// A recorder here opens every robot (`up` counts that apart).
    pub(super) fn robots_opened(&self) -> usize {
        let d = &self.deployment;
        let mut opened: std::collections::BTreeSet<u32> =
            self.me().robots.iter().copied().collect();
        if let Some(shard) = d.shard_on(&self.host) {
            let watched = std::iter::once(shard).chain(d.stands_by_for(shard));
            opened.extend(watched.flat_map(|s| s.robots.iter().copied()));
        }
        opened.len()
    }
}

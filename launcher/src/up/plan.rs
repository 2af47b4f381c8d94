//! This host's share of a deployment, fixed before anything starts: which
//! roles and robots run here, the common start instant, and where the run
//! folder, the logs and the statistics files are.

use std::path::{Path, PathBuf};
use std::time::Duration;

use swarm_runtime::Scenario;
use swarm_runtime::clock::{SimClock, now_ns};
use swarm_runtime::fleet::RobotRange;

use super::lock::DomainLock;
use super::options::UpOptions;

/// What every step of `swarm up` needs to know about the run.
pub(super) struct Plan<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// The options.
    pub opts: &'a UpOptions,
    /// The claimed `DIR.partial/` folder.
    pub partial: PathBuf,
    /// `DIR.partial/logs/`: one log per process, and the agents' and
    /// bridges' statistics files.
    pub logs: PathBuf,
    /// The start instant every process is given (`--start-at`).
    pub start_ns: u64,
    /// Simulated time of the run from the start instant.
    pub clock: SimClock,
    /// Whether the station runs on this host.
    pub station: bool,
    /// Whether the scripted (or `--interactive`) operator runs on this host.
    pub operator: bool,
    /// Its name: the first the manifest declares for this host, else the
    /// default name.
    pub operator_name: String,
    /// The robots whose agents run on this host.
    pub robots: Vec<u32>,
    /// Their agent processes: one per robot, or fleets of up to
    /// `--robots-per-process` consecutive robots.
    pub agents: Vec<RobotRange>,
    /// The domain's lock, which records every child.
    pub lock: &'a DomainLock,
}

impl<'a> Plan<'a> {
    /// The plan of `opts` writing into the claimed folder `partial`.
    pub fn new(
        scenario: &'a Scenario,
        opts: &'a UpOptions,
        partial: &Path,
        lock: &'a DomainLock,
    ) -> Self {
        let setup = setup_time(scenario.robot_count()).as_nanos() as u64;
        let start_ns = opts.start_ns.unwrap_or_else(|| now_ns() + setup);
        let ahead = start_ns.saturating_sub(now_ns());
        if opts.start_ns.is_some() && ahead < setup {
            tracing::warn!(
                "--start-at is {:.2} s ahead, less than the {:.2} s {} robots usually need to \
                 open their services: the first steps may find peers missing",
                ahead as f64 / 1e9,
                setup as f64 / 1e9,
                scenario.robot_count()
            );
        }
        let all: Vec<u32> = (1..=scenario.robot_count() as u32).collect();
        let (station, operator, robots) = match &opts.multi_host {
            None => (true, true, all),
            Some(m) => (m.me().station, m.me().operator, m.me().robots.clone()),
        };
        let declared = opts
            .multi_host
            .as_ref()
            .and_then(|m| m.deployment.operators_of(m.me()).first().map(|n| n.to_string()));
        let operator_name = opts
            .operator
            .map(|n| n.to_string())
            .or(declared)
            .unwrap_or_else(|| swarm_runtime::deployment::DEFAULT_OPERATOR.to_owned());
        Self {
            scenario,
            opts,
            partial: partial.to_path_buf(),
            logs: partial.join("logs"),
            start_ns,
            clock: SimClock::new(start_ns, scenario.dt, opts.speed),
            station,
            operator,
            operator_name,
            agents: RobotRange::split(&robots, opts.robots_per_process),
            robots,
            lock,
        }
    }

    /// The operator names the station listens to from the start: this
    /// host's operator, and across hosts every name the manifest declares
    /// (others that join are found by the station's discovery).
    pub fn known_operators(&self) -> Vec<String> {
        let mut names = vec![self.operator_name.clone()];
        if let Some(m) = &self.opts.multi_host {
            let declared = m.deployment.hosts.iter().flat_map(|h| m.deployment.operators_of(h));
            names.extend(declared.map(|n| n.to_string()));
        }
        names.sort();
        names.dedup();
        names
    }

    /// Wall-clock instant of the horizon.
    pub fn horizon_ns(&self) -> u64 {
        self.clock.wall_ns(self.scenario.horizon)
    }

    /// Wall-clock instant of the agents' last step (one period before the
    /// horizon): an agent that exits 0 after it has finished its run.
    pub fn last_step_ns(&self) -> u64 {
        let last = self.scenario.steps().saturating_sub(1) as f64 * self.scenario.dt;
        self.clock.wall_ns(last)
    }

    /// Whether this host's station is one shard of several (`[[shards]]`).
    pub fn is_shard(&self) -> bool {
        self.station && self.opts.multi_host.as_ref().is_some_and(|m| m.deployment.is_sharded())
    }

    /// Whether this host runs the recorder: it records what the station's
    /// host sees (every topic there, the remote ones through the bridge).
    pub fn records(&self) -> bool {
        self.station && self.opts.record
    }

    /// The recording's path in the run folder.
    pub fn recording(&self) -> PathBuf {
        self.partial.join("run.mcap")
    }

    /// The station's log file.
    pub fn station_log(&self) -> String {
        self.logs.join("station.log").display().to_string()
    }
}

/// Wall time all processes of a scenario of `robots` robots get to open
/// their services before the start (`--start-at` should be this far ahead).
pub fn setup_time(robots: usize) -> Duration {
    Duration::from_millis(1500 + 100 * robots as u64)
}

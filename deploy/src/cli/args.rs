//! Arguments and checks several subcommands share: the options of every
//! process of a deployment ([`DeployArgs`]), the trigger rule, positive
//! durations and the deployment manifest. Every check fails as bad input.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use clap::Args;
use swarm_launcher::roles::station::WakeMode;
use swarm_runtime::Scenario;
use swarm_runtime::deployment::Deployment;
use swarm_station::TriggerKind;

use crate::failure::Failure;

/// Options every process of a deployment shares.
#[derive(Args, Clone)]
pub struct DeployArgs {
    /// Scenario file (TOML).
    #[arg(required_unless_present = "scenario_file", value_name = "SCENARIO")]
    scenario: Option<PathBuf>,
    /// The scenario file, as an option (the same as SCENARIO).
    #[arg(long = "scenario", value_name = "FILE", conflicts_with = "scenario")]
    scenario_file: Option<PathBuf>,
    /// Deployment domain: deployments with different domains never see each other.
    #[arg(long, default_value = "default")]
    pub domain: String,
    /// Common start instant, ns since the Unix epoch (default: 1 s from now).
    #[arg(long, value_name = "NS")]
    pub start_at: Option<u64>,
    /// Run this many times faster than real time.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
}

impl DeployArgs {
    /// The scenario file, given as SCENARIO or `--scenario FILE`.
    pub fn scenario_path(&self) -> &Path {
        self.scenario.as_deref().or(self.scenario_file.as_deref()).unwrap_or(Path::new(""))
    }

    /// The checked scenario and the start instant (ns since the epoch).
    pub fn load(&self) -> Result<(Arc<Scenario>, u64), Failure> {
        // Each peer connection costs descriptors (about 400 per robot at 64 robots).
        if let Err(e) = swarm_runtime::bus::raise_fd_limit() {
            tracing::warn!("cannot raise the open-file limit: {e}");
        }
        let scenario = load_scenario(self.scenario_path())?;
        check_domain(&self.domain)?;
        check_speed(self.speed)?;
        let start = match self.start_at {
            Some(start) => check_start_at(start, &scenario, self.speed)?,
            None => swarm_runtime::clock::now_ns() + 1_000_000_000,
        };
        Ok((Arc::new(scenario), start))
    }
}

/// The scenario at `path`, validated, with a threshold its `[hddm]` design
/// yields: a design without a Bayes-risk optimum is a scenario error (field
/// `hddm`), found before any process starts rather than by the station.
pub fn load_scenario(path: &Path) -> Result<Scenario, Failure> {
    let scenario = Scenario::load(path)?;
    if let Err(e) = swarm_station::threshold::ThresholdDesign::of(&scenario.hddm).solve() {
        return Err(Failure::bad_input(swarm_runtime::ScenarioError {
            file: path.to_path_buf(),
            field: "hddm".into(),
            message: e.to_string(),
        }));
    }
    Ok(scenario)
}

/// The latest `--start-at` accepted: a day from now. A later instant is a
/// typo (or u64::MAX), and the run's wall-clock deadlines must not wrap.
const MAX_START_AHEAD_NS: u64 = 86_400_000_000_000;

/// Checks `--start-at NS` of a process of a deployment: at most a day ahead,
/// and not so far in the past that the run of that instant has ended (a
/// role that rejoins a running deployment starts late on purpose; `swarm
/// up` checks that a fresh deployment's start lies ahead).
pub fn check_start_at(start: u64, scenario: &Scenario, speed: f64) -> Result<u64, Failure> {
    let now = swarm_runtime::clock::now_ns();
    if start > now.saturating_add(MAX_START_AHEAD_NS) {
        return Err(Failure::usage(format_args!(
            "--start-at {start}: more than a day from now ({now} ns since the epoch)"
        )));
    }
    let run_ns = (scenario.horizon / speed * 1e9) as u64;
    if start.saturating_add(run_ns) < now {
        return Err(Failure::usage(format_args!(
            "--start-at {start}: a run starting then ended {:.1} s ago (now is {now} ns since \
             the epoch)",
            (now - start - run_ns) as f64 / 1e9
        )));
    }
    Ok(start)
}

/// Checks `--domain`: 1 to 32 letters, digits, `_` or `-` (it becomes part
/// of file and service names).
pub fn check_domain(domain: &str) -> Result<(), Failure> {
    let valid = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
    if domain.is_empty() || domain.len() > 32 || !domain.chars().all(valid) {
        return Err(Failure::usage(format_args!(
            "--domain `{domain}`: use 1 to 32 letters, digits, `_` or `-`"
        )));
    }
    Ok(())
}

/// Checks `--speed`: finite, in (0, 1000].
pub fn check_speed(speed: f64) -> Result<(), Failure> {
    if !(speed.is_finite() && speed > 0.0 && speed <= 1000.0) {
        return Err(Failure::usage(format_args!("--speed {speed} must be in (0, 1000]")));
    }
    Ok(())
}

/// First thing in every process `swarm up` starts (agent, station,
/// operator, bridge, recorder): die when the launcher dies, so a killed
/// `swarm up` leaves no process behind (nothing when started by hand or by
/// systemd); and take SIGINT/SIGTERM as a stop request from the first
/// instant, so a signal while the role starts never kills it half-way
/// through creating its bus node.
pub fn die_with_launcher() -> Result<(), Failure> {
    swarm_launcher::supervisor::die_with_parent()?;
    // A Ctrl-C while the role starts (its node half made) is a stop request.
    swarm_runtime::bus::latch_termination_signals()?;
    Ok(())
}

/// Parses `--trigger`: hddm, baseline, cusum-lag or none.
pub fn parse_trigger(s: &str) -> Result<TriggerKind, String> {
    s.parse()
}

/// `--wake`: `event` or `predictive`.
pub fn parse_wake(s: &str) -> Result<WakeMode, String> {
    WakeMode::ALL
        .into_iter()
        .find(|m| m.name() == s)
        .ok_or_else(|| format!("unknown wake mode {s:?}: use event or predictive"))
}

/// `seconds` of the option `flag` as a duration; it must be finite and > 0.
pub fn positive_seconds(flag: &str, seconds: f64) -> Result<Duration, Failure> {
    if seconds.is_finite() && seconds > 0.0 {
        Ok(Duration::from_secs_f64(seconds))
    } else {
        Err(Failure::usage(format_args!("{flag} must be > 0")))
    }
}

/// The deployment manifest at `path`, checked against `scenario`, which must
/// name `host`.
pub fn load_deployment(
    path: &Path,
    host: &str,
    scenario: &Scenario,
) -> Result<Deployment, Failure> {
    let d = Deployment::load(path, scenario.robot_count())?;
    if d.host(host).is_none() {
        let names: Vec<&str> = d.hosts.iter().map(|h| h.name.as_str()).collect();
        return Err(Failure::usage(format_args!(
            "--host {host}: {} has hosts {}",
            path.display(),
            names.join(", ")
        )));
    }
    Ok(d)
}

/// Parses `--live IP:PORT` by the project's one address rule: an explicit
/// unicast IPv4 address and a port, never a wildcard, broadcast or
/// multicast address, never port 0.
pub fn parse_live(s: &str) -> Result<std::net::SocketAddrV4, String> {
    swarm_runtime::deployment::check_socket_addr(s)
}

/// An operator name argument (`--name`, `--operator`): the key rule.
pub fn parse_operator_name(s: &str) -> Result<swarm_runtime::msg::OperatorName, String> {
    swarm_runtime::msg::OperatorName::new(s).map_err(|e| e.to_string())
}

/// Which station shards an operator or a console reads.
#[derive(Args)]
pub struct ShardsArg {
    /// The deployment's station runs as K shards (`[[shards]]` of its
    /// manifest): read the alerts and replies of shards 1 to K as one list
    /// (each alert id names its shard, `s1/r2-e1`). `swarm up --deployment`
    /// passes it. Default: the one station of an unsharded deployment.
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u16).range(1..=swarm_runtime::shard::Shard::MAX as i64))]
    shards: Option<u16>,
}

impl ShardsArg {
    /// The shards to read.
    pub fn list(&self) -> Vec<swarm_runtime::shard::Shard> {
        use swarm_runtime::shard::Shard;
        match self.shards {
            Some(k) => (1..=k).filter_map(Shard::new).collect(),
            None => vec![Shard::WHOLE],
        }
    }
}

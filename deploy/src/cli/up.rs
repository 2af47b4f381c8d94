//! `swarm up`: a scenario as a multi-process deployment on this host (or this
//! host's share of a multi-host manifest), then a summary on stderr.

use std::net::SocketAddrV4;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use swarm_launcher::up::restart::{RestartMode, RestartPolicy, RoleRestarts};
use swarm_launcher::up::{MultiHost, UpError, UpOptions, up};
use swarm_station::TriggerKind;

use crate::cli::args::{
    DeployArgs, load_deployment, parse_live, parse_operator_name, parse_trigger, parse_wake,
    positive_seconds,
};
use crate::failure::Failure;
use swarm_launcher::roles::station::WakeMode;
use swarm_runtime::msg::OperatorName;

/// Arguments of `swarm up`.
#[derive(Args)]
pub struct UpArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    /// Output folder; must not exist unless --force.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Replace DIR if it exists (only once the new run is complete).
    #[arg(long)]
    force: bool,
    /// Run seed for wind and decision noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rule that raises intervention requests: hddm, baseline, cusum-lag, or none.
    #[arg(long, default_value = "hddm", value_parser = parse_trigger)]
    trigger: TriggerKind,
    /// A person answers requests at this terminal instead of the scripted policy.
    #[arg(long, conflicts_with = "console")]
    interactive: bool,
    /// Serve the web console here (explicit unicast IPv4, e.g. 127.0.0.1:8080) in place of the
    /// scripted operator: people answer at the page. Off loopback a token is made and printed.
    #[arg(long, value_name = "IP:PORT", value_parser = parse_live)]
    console: Option<SocketAddrV4>,
    /// Name of the operator (scripted, terminal or web) this host starts; across hosts one the
    /// manifest declares for this host. Default: the host's first declared name, or `operator`.
    #[arg(long, value_name = "NAME", value_parser = parse_operator_name)]
    operator: Option<OperatorName>,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Agents tick at staggered phases of the period: lower station latency, more wake-ups.
    #[arg(long)]
    stagger: bool,
    /// The station's wait for samples: `event` or `predictive` (spin shortly before each robot's
    /// predicted next sample; see `swarm station --help`).
    #[arg(long, value_name = "MODE", default_value = "event", value_parser = parse_wake)]
    wake: WakeMode,
    /// Run up to K consecutive robots in each agent process (a fleet, for scale runs); 1, the
    /// default, runs every robot as its own process. A fleet that dies loses all its robots.
    #[arg(long, value_name = "K", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    robots_per_process: u32,
    /// Do not record: no recorder process, no run.mcap.
    #[arg(long)]
    no_record: bool,
    /// Serve the run live over the Foxglove WebSocket protocol at this address (e.g. 127.0.0.1:8765; explicit unicast IPv4 only); open ws://ADDR in the Foxglove app.
    #[arg(long, value_name = "IP:PORT", value_parser = parse_live, conflicts_with = "no_record")]
    live: Option<SocketAddrV4>,
    /// Start a dead agent again from its checkpoint (position, sequence number), the station from
    /// the run's recording (same alerts, same ids; needs the recording, so not with --no-record),
    /// the recorder in the recording's next split file, the scripted operator under its name, or
    /// a host's bridge with a new zenoh session, on the same start instant: never, on-failure
    /// (died or failed before the horizon) or always. Back-off
    /// 0.5 s doubling to 8 s, reset after 10 s without dying; a Ctrl-C or the end never restarts.
    ///
    /// Precedence: --restart sets every role; without it the manifest's `[restart]` table (with
    /// --deployment) sets each role's (`agent`, `station`, `operator`, `recorder`, `bridge`); without
    /// either,
    /// never.
    #[arg(long, value_name = "POLICY")]
    restart: Option<RestartMode>,
    /// With --restart: the most restarts of one process within --restart-window; beyond it the
    /// process is a failure of the run.
    #[arg(long, default_value_t = 5, value_name = "N")]
    max_restarts: u32,
    /// With --restart: the window --max-restarts counts in (s).
    #[arg(long, default_value_t = 60.0, value_name = "SECONDS")]
    restart_window: f64,
    /// Test hook: pass `ROBOT:ARG` to that agent (e.g. 2:--drop-first-commands=1).
    #[arg(long, hide = true, value_name = "ROBOT:ARG")]
    agent_arg: Vec<String>,
    /// Across hosts: the deployment manifest (deploy/hosts/*.toml); start only --host's share and its bridge.
    #[arg(long, value_name = "FILE", requires = "host")]
    deployment: Option<PathBuf>,
    /// This host's name in the manifest.
    #[arg(long, value_name = "NAME", requires = "deployment")]
    host: Option<String>,
}

/// Runs the deployment to its horizon and prints what its summary says.
pub fn run(args: UpArgs) -> Result<(), Failure> {
    let (scenario, _) = args.deploy.load()?;
    if let Some(start) = args.deploy.start_at {
        check_fresh_start(start)?;
    }
    let agent_extra = agent_extra(&args.agent_arg)?;
    let scenario_path = std::fs::canonicalize(args.deploy.scenario_path())?;
    let multi_host = match (&args.deployment, &args.host) {
        (Some(path), Some(host)) => Some(MultiHost {
            path: std::fs::canonicalize(path)?,
            deployment: load_deployment(path, host, &scenario)?,
            host: host.clone(),
        }),
        _ => None,
    };
    if let (Some(m), Some(name)) = (&multi_host, args.operator) {
        let host = m.deployment.host(&m.host).filter(|h| h.operator);
        let declared = host.map(|h| m.deployment.operators_of(h)).unwrap_or_default();
        if !declared.contains(&name) {
            return Err(Failure::usage(format_args!(
                "--operator {name}: host {} of {} runs no operator of that name (declare it in \
                 the host's `operators`, on the host with `operator = true`)",
                m.host,
                m.path.display()
            )));
        }
    }
    // --restart sets every role; without it the manifest says, per role.
    let modes = match (args.restart, &multi_host) {
        (Some(mode), _) => RoleRestarts::all(mode),
        (None, Some(m)) => m.deployment.restart,
        (None, None) => RoleRestarts::default(),
    };
    let opts = UpOptions {
        scenario_path,
        out: args.out.clone(),
        force: args.force,
        speed: args.deploy.speed,
        domain: args.deploy.domain.clone(),
        seed: args.seed,
        trigger: args.trigger,
        interactive: args.interactive,
        console: args.console,
        operator: args.operator,
        plots: !args.no_plots,
        agent_extra,
        multi_host,
        start_ns: args.deploy.start_at,
        stagger: args.stagger,
        station_wake: args.wake,
        robots_per_process: args.robots_per_process as usize,
        record: !args.no_record,
        live: args.live,
        restart: RestartPolicy {
            modes,
            max_restarts: args.max_restarts,
            window: positive_seconds("--restart-window", args.restart_window)?,
        },
    };
    let started = Instant::now();
    let result = up(&scenario, &opts);
    // A run some of whose processes died is still a run: show it, then fail.
    let dir = match &result {
        Ok(dir) | Err(UpError::RolesDied { dir, .. }) => dir.clone(),
        Err(_) => return Err(result.unwrap_err().into()),
    };
    print_summary(&dir, started.elapsed().as_secs_f64())?;
    result?;
    Ok(())
}

/// What the run's summary says, on stderr: its counts and, with the
/// station here, every robot and the latency.
fn print_summary(dir: &std::path::Path, wall: f64) -> Result<(), Failure> {
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json"))?)?;
    let processes = summary["processes"].as_array().map_or(0, Vec::len);
    if summary["mode"] == "up-host" {
        // A host without the station: what its agents published.
        eprintln!(
            "{}: {processes} processes, {wall:.1} s wall, states published {}",
            dir.display(),
            summary["published"]
        );
        return Ok(());
    }
    let m = &summary["messages"];
    eprintln!(
        "{}: {processes} processes, {wall:.1} s wall, states sent {} received {} gaps {} lost {}",
        dir.display(),
        m["sent"],
        m["received"],
        m["gaps"],
        m["lost"]
    );
    print_robots(&summary);
    let lat = &summary["latency"]["agent_to_station"];
    eprintln!(
        "  agent -> station latency: p50 {} us, p99 {} us ({} samples)",
        lat["p50_us"], lat["p99_us"], lat["samples"]
    );
    Ok(())
}

/// A fresh deployment's `--start-at` must lie ahead: its processes need time
/// to open their services before the first step (the launcher warns when
/// less than its usual set-up time remains).
fn check_fresh_start(start: u64) -> Result<(), Failure> {
    const LEAST_AHEAD_NS: u64 = 100_000_000;
    let now = swarm_runtime::clock::now_ns();
    if start < now + LEAST_AHEAD_NS {
        let ago = now.saturating_sub(start) as f64 / 1e9;
        return Err(Failure::usage(format_args!(
            "--start-at {start}: a new deployment cannot start {}: give an instant at least \
             0.1 s ahead (now is {now} ns since the epoch), or leave it out for 'soon'",
            if start <= now { format!("{ago:.3} s in the past") } else { "that soon".into() }
        )));
    }
    Ok(())
}

/// The `--agent-arg ROBOT:ARG` hooks, grouped per robot.
fn agent_extra(hooks: &[String]) -> Result<Vec<(u32, Vec<String>)>, Failure> {
    hooks
        .iter()
        .map(|a| {
            a.split_once(':')
                .and_then(|(r, arg)| Some((r.parse::<u32>().ok()?, vec![arg.to_string()])))
                .ok_or_else(|| Failure::usage(format_args!("--agent-arg {a}: expected ROBOT:ARG")))
        })
        .collect()
}

/// One line per robot: when it reached its goal and its episodes.
fn print_robots(summary: &serde_json::Value) {
    for r in summary["robots"].as_array().into_iter().flatten() {
        let episodes: Vec<String> = r["episodes"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|e| {
                format!(
                    "on {}, applied {}, off {}",
                    seconds(&e["on"], "?"),
                    seconds(&e["applied_at"], "never"),
                    seconds(&e["off"], "open")
                )
            })
            .collect();
        eprintln!(
            "  robot {}: goal {}, episodes [{}]",
            r["id"],
            seconds(&r["goal_reached_at"], "never"),
            episodes.join("; ")
        );
    }
}

/// A summary's time in seconds as `28.57 s`, or `missing` where it has none
/// (JSON null: the goal never reached, a task never applied).
fn seconds(v: &serde_json::Value, missing: &str) -> String {
    v.as_f64().map_or_else(|| missing.to_owned(), |t| format!("{t} s"))
}

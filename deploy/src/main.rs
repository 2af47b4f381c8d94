//! `swarm`: the one binary of swarm-hddm. It parses arguments and calls the
//! libraries; everything testable lives there.
//!
//! Exit codes: 0 success; 1 the command ran and failed (e.g. no interior
//! optimum, a write error); 2 bad input (arguments, scenario file).

mod tools;

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use swarm_launcher::roles::RoleError;
use swarm_launcher::roles::agent::AgentOptions;
use swarm_launcher::roles::operator::OperatorOptions;
use swarm_launcher::roles::station::StationOptions;
use swarm_launcher::up::{MultiHost, UpError, UpOptions, up};
use swarm_runtime::Scenario;
use swarm_runtime::deployment::Deployment;
use swarm_sim::lockstep::{SimConfig, simulate};
use swarm_sim::run_folder::{Claim, RunFolder, RunFolderError};
use swarm_sim::summary::Summary;
use swarm_station::TriggerKind;
use swarm_station::threshold::{ThresholdDesign, ThresholdError};

#[derive(Parser)]
#[command(
    name = "swarm",
    version,
    about = "Multi-robot runtime with human-in-the-loop intervention (HDDM + NSBC)",
    long_about = "swarm-hddm: robots run null-space-based behavioural control, a station watches \
                  each robot's position error with a human drift-diffusion model and asks a \
                  person for help when the evidence crosses a Bayes-risk-optimal threshold.\n\n\
                  Start with:  swarm sim deploy/scenarios/paper.toml --out runs/paper\n\
                  Logging: set RUST_LOG (e.g. RUST_LOG=debug)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in one deterministic process (all robots, station and operator in lockstep).
    #[command(long_about = "Run a scenario in one process, every robot, the station and the \
        scripted operator stepping in lockstep. Deterministic for a seed: the oracle for \
        multi-process runs.\n\nWrites DIR.partial/ while running and renames it to DIR when \
        done: summary.json, trajectory.csv, events.csv and the plots trajectories.png, \
        obstacle_distances.png, decision_info.png, intervention.png.\n\n\
        Example: swarm sim deploy/scenarios/paper.toml --out runs/paper --trigger baseline")]
    Sim(SimArgs),
    /// Compute the Bayes-risk-optimal HDDM threshold (eq. 14-17).
    #[command(long_about = "Compute the HDDM threshold that minimises the Bayes risk \
        B = c1 DT + c2 ER of a drift-diffusion model with drift V (the initial velocity error \
        v~0), noise S and start point P (the initial position error p~0). With P > 0 the \
        wanted threshold is B's interior local minimum; if B has none the command says so \
        and exits with 1.\n\nExample (the paper scenario's 3.00 m): \
        swarm threshold --drift 1 --sigma 1.2 --c1 1 --c2 60 --p0 0.1")]
    Threshold(ThresholdArgs),
    /// Run a scenario as a multi-process deployment on this host (station, operator, one process per robot).
    #[command(long_about = "Run a scenario as separate processes on this host: one station, one \
        operator and one agent per robot, all started from this binary and sharing state \
        zero-copy through iceoryx2 shared memory. Runs to the scenario's horizon in real time \
        (--speed 10: ten times faster), stops and reaps every process, and writes the same run \
        folder as `swarm sim` (mode \"up\") plus process ids, latencies and each process's log \
        in DIR/logs/. Ctrl-C stops everything and leaves no process and no shared memory behind.\n\n\
        Example: swarm up deploy/scenarios/paper.toml --out runs/paper-up --speed 10\n\
        Watch it from another terminal: swarm topic list --domain default")]
    Up(UpArgs),
    /// One robot as its own process (normally started by `swarm up`).
    #[command(long_about = "Run robot N of a scenario as its own process: NSBC control in real \
        time, state published every step on swarm/<scenario>/robot/N/state, commands read from \
        .../robot/N/command and acknowledged on .../robot/N/ack. Keeps controlling itself when \
        the station or the operator is gone. `swarm up` starts one per robot; by hand, give every \
        process the same --domain and --start-at, and start `swarm station` and \
        `swarm operator` too.")]
    Agent(AgentArgs),
    /// The data-processing station as its own process (normally started by `swarm up`).
    Station(StationArgs),
    /// The operator as its own process: scripted policy or a console for a person (normally started by `swarm up`).
    #[command(long_about = "Answer the station's intervention requests. By default the \
        scenario's scripted policy answers; with --interactive a person does, at this terminal: \
        `[ROBOT] intervene X Y`, `[ROBOT] accept` (the scenario's suggested task), \
        `[ROBOT] supervise`, `[ROBOT] cancel`, `list`, `help`. Commands are re-sent until the \
        robot acknowledges them.")]
    Operator(OperatorArgs),
    /// The host bridge: carries a multi-host deployment's topics between this host's iceoryx2 and zenoh.
    #[command(long_about = "Forward the topics of a multi-host deployment between this host's \
        iceoryx2 bus and zenoh: robot states and acks leave the robot's host, commands leave the \
        operator's host, requests leave the station's host, each tagged with its origin host and \
        never sent back to it. zenoh uses only the manifest's explicit tcp endpoints, with \
        multicast scouting off. Normally started by `swarm up --deployment FILE --host NAME`; run \
        one per host.\n\nExample: swarm bridge deploy/scenarios/paper.toml --deployment \
        deploy/hosts/local.toml --host station --domain st")]
    Bridge(BridgeArgs),
    /// Inspect a running deployment's topics: list, echo, hz.
    #[command(subcommand)]
    Topic(TopicCommand),
    /// Remove what a crashed deployment left in shared memory.
    #[command(long_about = "Remove the iceoryx2 resources (dead nodes, their services and \
        files in /dev/shm and /tmp/iceoryx2) that a crashed deployment of DOMAIN left behind. \
        Safe while nothing of that domain runs.\n\nExample: swarm clean --domain default")]
    Clean(CleanArgs),
    /// Benchmarks against raw iceoryx2 / zenoh baselines: latency on host, over zenoh and across simulated hosts; scale; a deployment's cost.
    #[command(subcommand)]
    Bench(swarm_bench::BenchCommand),
    /// Monte-Carlo study of the triggers on randomized variants of the paper scenario.
    #[command(long_about = "Run a study: randomized one-robot variants of the paper scenario \
        (obstacle pair spacing and placement, lateral offset, preset speed, gains, the sigma that \
        designs the threshold, wind) plus never-stuck controls (one obstacle or none). Ground \
        truth comes from each trial's no-intervention counterfactual: stuck from the first time \
        the robot is within 1 cm of where it finally rests short of its goal. Every trigger \
        (hddm, hddm-0.1, hddm-0.5 with decision noise, baseline) runs with the scripted operator \
        and is scored on detection rate, false-alarm rate, detection delay and completion; the \
        HDDM threshold and the baseline dwell are swept for the trade-off plot. Uses --jobs \
        threads; results depend only on --seed and --trials.\n\nWrites DIR.partial/ and renames \
        it to DIR: eval.json (= summary.json), sweep.json, trials.csv, delay_histograms.png, \
        tradeoff.png; prints the table as markdown on stdout.\n\n\
        Example: swarm eval --family local-minima --trials 1000 --seed 1 --out runs/eval")]
    Eval(EvalArgs),
}

/// Options every process of a deployment shares.
#[derive(Args, Clone)]
struct DeployArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Deployment domain: deployments with different domains never see each other.
    #[arg(long, default_value = "default")]
    domain: String,
    /// Common start instant, ns since the Unix epoch (default: 1 s from now).
    #[arg(long, value_name = "NS")]
    start_at: Option<u64>,
    /// Run this many times faster than real time.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
}

impl DeployArgs {
    fn load(&self) -> Result<(Arc<Scenario>, u64), Failure> {
        // Each peer connection costs descriptors (about 400 per robot at 64 robots).
        if let Err(e) = swarm_runtime::bus::raise_fd_limit() {
            tracing::warn!("cannot raise the open-file limit: {e}");
        }
        let scenario = Scenario::load(&self.scenario).map_err(bad_input)?;
        let valid = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
        if self.domain.is_empty() || self.domain.len() > 32 || !self.domain.chars().all(valid) {
            return Err(bad_input(anyhow::anyhow!(
                "--domain `{}`: use 1 to 32 letters, digits, `_` or `-`",
                self.domain
            )));
        }
        if !(self.speed.is_finite() && self.speed > 0.0 && self.speed <= 1000.0) {
            return Err(bad_input(anyhow::anyhow!("--speed {} must be in (0, 1000]", self.speed)));
        }
        let start = self.start_at.unwrap_or_else(|| swarm_runtime::clock::now_ns() + 1_000_000_000);
        Ok((Arc::new(scenario), start))
    }
}

#[derive(Args)]
struct UpArgs {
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
    /// Rule that raises intervention requests: hddm, baseline, or none.
    #[arg(long, default_value = "hddm", value_parser = parse_trigger)]
    trigger: TriggerKind,
    /// A person answers requests at this terminal instead of the scripted policy.
    #[arg(long)]
    interactive: bool,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Agents tick at staggered phases of the period: lower station latency, more wake-ups.
    #[arg(long)]
    stagger: bool,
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

#[derive(Args)]
struct BridgeArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    /// The deployment manifest.
    #[arg(long, value_name = "FILE")]
    deployment: PathBuf,
    /// This host's name in the manifest.
    #[arg(long, value_name = "NAME")]
    host: String,
    /// zenoh transport lease in ms: a link silent this long is declared dead.
    #[arg(long, default_value_t = 1000)]
    lease_ms: u64,
    /// Write the bridge's counters (JSON) here at exit.
    #[arg(long, value_name = "FILE")]
    stats: Option<PathBuf>,
}

#[derive(Args)]
struct AgentArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    /// Robot id, 1-based.
    #[arg(long)]
    robot: u32,
    /// Run seed (wind).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write statistics (JSON) here at exit.
    #[arg(long, value_name = "FILE")]
    stats: Option<PathBuf>,
    /// Test hook: ignore the first N commands.
    #[arg(long, hide = true, default_value_t = 0)]
    drop_first_commands: u32,
    /// Tick at phase (robot - 1) / robots of the period (lower station latency, more wake-ups).
    #[arg(long)]
    stagger: bool,
}

#[derive(Args)]
struct StationArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    /// The claimed run folder (DIR.partial) to write into.
    #[arg(long, value_name = "DIR")]
    partial: PathBuf,
    /// Run seed (decision noise).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rule that raises intervention requests.
    #[arg(long, default_value = "hddm", value_parser = parse_trigger)]
    trigger: TriggerKind,
    /// Report a robot lost after this many wall seconds of silence.
    #[arg(long, default_value_t = 0.5)]
    lost_after: f64,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

#[derive(Args)]
struct OperatorArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    /// Answer at this terminal instead of the scenario's scripted policy.
    #[arg(long)]
    interactive: bool,
    /// Show an unanswered request again after this many seconds.
    #[arg(long, default_value_t = 10.0)]
    remind: f64,
}

#[derive(Subcommand)]
enum TopicCommand {
    /// List the topics of a running deployment.
    List {
        /// Deployment domain.
        #[arg(long, default_value = "default")]
        domain: String,
    },
    /// Print every message of a topic as JSON, one per line.
    #[command(long_about = "Print every message of TOPIC as one JSON line, e.g.\n  \
        swarm topic echo swarm/paper/robot/2/state --domain default --count 10")]
    Echo {
        /// Topic path, as `swarm topic list` prints it.
        topic: String,
        /// Deployment domain.
        #[arg(long, default_value = "default")]
        domain: String,
        /// Stop after this many messages.
        #[arg(long)]
        count: Option<u64>,
        /// Stop after this many seconds.
        #[arg(long, default_value_t = 3600.0)]
        duration: f64,
    },
    /// Print the message rate of a topic every second.
    Hz {
        /// Topic path, as `swarm topic list` prints it.
        topic: String,
        /// Deployment domain.
        #[arg(long, default_value = "default")]
        domain: String,
        /// Stop after this many seconds.
        #[arg(long, default_value_t = 3600.0)]
        duration: f64,
    },
}

#[derive(Args)]
struct CleanArgs {
    /// Deployment domain to clean.
    #[arg(long)]
    domain: String,
}

#[derive(Args)]
struct SimArgs {
    /// Scenario file (TOML), e.g. deploy/scenarios/paper.toml.
    scenario: PathBuf,
    /// Output folder; must not exist unless --force.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Run seed for wind and decision noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rule that raises intervention requests: hddm, baseline, or none (never ask).
    #[arg(long, default_value = "hddm", value_parser = parse_trigger)]
    trigger: TriggerKind,
    /// Replace DIR (and a leftover DIR.partial) if it exists; the old DIR goes only once the new run is complete.
    #[arg(long)]
    force: bool,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

#[derive(Args)]
struct ThresholdArgs {
    /// Drift: the initial velocity error v~0 (m/s), > 0.
    #[arg(long, value_name = "V")]
    drift: f64,
    /// Noise sigma of the DDM (m/sqrt(s)), > 0.
    #[arg(long, value_name = "S")]
    sigma: f64,
    /// Cost weight of decision time, > 0.
    #[arg(long, value_name = "X")]
    c1: f64,
    /// Cost weight of errors, > 0.
    #[arg(long, value_name = "Y")]
    c2: f64,
    /// Start point: the initial position error p~0 (m), >= 0.
    #[arg(long, value_name = "P", default_value_t = 0.0)]
    p0: f64,
    /// Print {"threshold", "error_rate", "decision_time", "bayes_risk"} as JSON.
    #[arg(long)]
    json: bool,
}

fn parse_trigger(s: &str) -> Result<TriggerKind, String> {
    s.parse()
}

/// An error with the exit code it deserves.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Self { code: 1, error: e.into() }
    }
}

fn bad_input(error: impl Into<anyhow::Error>) -> Failure {
    Failure { code: 2, error: error.into() }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let result = match cli.command {
        Command::Sim(args) => run_sim(args),
        Command::Threshold(args) => run_threshold(args),
        Command::Up(args) => run_up(args),
        Command::Agent(args) => run_agent(args),
        Command::Station(args) => run_station(args),
        Command::Operator(args) => run_operator(args),
        Command::Topic(cmd) => run_topic(cmd),
        Command::Bridge(args) => run_bridge(args),
        Command::Clean(args) => run_clean(args),
        Command::Bench(cmd) => swarm_bench::run(cmd)
            .map_err(|e| if e.is_bad_input() { bad_input(e) } else { e.into() }),
        Command::Eval(args) => run_eval(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}

fn run_sim(args: SimArgs) -> Result<(), Failure> {
    let scenario = Arc::new(Scenario::load(&args.scenario).map_err(bad_input)?);
    let config = SimConfig { seed: args.seed, trigger: args.trigger };
    let claim = Claim::new(&args.out, args.force).map_err(bad_input)?;
    let mut folder = RunFolder::open(claim.partial())?;
    let started = Instant::now();
    let mut progress = Progress::new("sim");
    let outcome = simulate(scenario.clone(), config, &mut folder, &mut |f| progress.report(f))
        .with_context(|| format!("run left in {}", folder.partial_dir().display()))?;
    progress.note("writing plots and summary");
    let summary = Summary::new(&scenario, "sim", config, &outcome);
    folder.write_outputs(&scenario, &summary, &outcome.episode_spans(), !args.no_plots)?;
    let dir = claim.commit()?;
    progress.done();
    eprintln!(
        "{}: {} robots, {} steps, trigger {}, threshold {:.4} m, {:.2} s wall",
        dir.display(),
        scenario.robot_count(),
        scenario.steps(),
        config.trigger,
        outcome.threshold.threshold,
        started.elapsed().as_secs_f64()
    );
    for r in &summary.robots {
        let episodes: Vec<String> = r
            .episodes
            .iter()
            .map(|e| format!("on {:.2} s, off {}", e.on, fmt_time(e.off)))
            .collect();
        eprintln!(
            "  robot {}: goal {}, max Z {:.3} m, min obstacle distance {}, episodes [{}]",
            r.id,
            fmt_time(r.goal_reached_at),
            r.max_decision_info,
            r.min_obstacle_distance.map_or_else(|| "-".to_string(), |d| format!("{d:.3} m")),
            episodes.join("; ")
        );
    }
    Ok(())
}

fn role_result(r: Result<(), RoleError>) -> Result<(), Failure> {
    match r {
        Ok(()) => Ok(()),
        Err(RoleError::Terminated) => {
            Err(Failure { code: 130, error: anyhow::anyhow!("terminated by signal") })
        }
        Err(e @ RoleError::BadInput(_)) => Err(bad_input(e)),
        Err(e) => Err(e.into()),
    }
}

fn run_up(args: UpArgs) -> Result<(), Failure> {
    let (scenario, _) = args.deploy.load()?;
    let mut agent_extra: Vec<(u32, Vec<String>)> = Vec::new();
    for a in &args.agent_arg {
        let (robot, arg) = a
            .split_once(':')
            .and_then(|(r, arg)| Some((r.parse::<u32>().ok()?, arg.to_string())))
            .ok_or_else(|| bad_input(anyhow::anyhow!("--agent-arg {a}: expected ROBOT:ARG")))?;
        agent_extra.push((robot, vec![arg]));
    }
    let opts = UpOptions {
        scenario_path: std::fs::canonicalize(&args.deploy.scenario)?,
        out: args.out.clone(),
        force: args.force,
        speed: args.deploy.speed,
        domain: args.deploy.domain.clone(),
        seed: args.seed,
        trigger: args.trigger,
        interactive: args.interactive,
        plots: !args.no_plots,
        agent_extra,
        multi_host: match (&args.deployment, &args.host) {
            (Some(path), Some(host)) => Some(MultiHost {
                path: std::fs::canonicalize(path)?,
                deployment: load_deployment(path, host, &scenario)?,
                host: host.clone(),
            }),
            _ => None,
        },
        start_ns: args.deploy.start_at,
        stagger: args.stagger,
    };
    let started = Instant::now();
    let dir = up(&scenario, &opts).map_err(|e| match e {
        UpError::DomainInUse { .. }
        | UpError::Output(RunFolderError::Exists(_) | RunFolderError::PartialExists(_)) => {
            bad_input(e)
        }
        UpError::Interrupted(_) => Failure { code: 130, error: e.into() },
        e => e.into(),
    })?;
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json"))?)?;
    eprintln!(
        "{}: {} processes, {:.1} s wall, states sent {} received {} gaps {}",
        dir.display(),
        summary["processes"].as_array().map_or(0, Vec::len),
        started.elapsed().as_secs_f64(),
        summary["messages"]["sent"],
        summary["messages"]["received"],
        summary["messages"]["gaps"]
    );
    for r in summary["robots"].as_array().into_iter().flatten() {
        let episodes: Vec<String> = r["episodes"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|e| format!("on {} s, applied {} s, off {} s", e["on"], e["applied_at"], e["off"]))
            .collect();
        eprintln!(
            "  robot {}: goal {} s, episodes [{}]",
            r["id"],
            r["goal_reached_at"],
            episodes.join("; ")
        );
    }
    let lat = &summary["latency"]["agent_to_station"];
    eprintln!(
        "  agent -> station latency: p50 {} us, p99 {} us ({} samples)",
        lat["p50_us"], lat["p99_us"], lat["samples"]
    );
    Ok(())
}

fn run_agent(args: AgentArgs) -> Result<(), Failure> {
    let (scenario, start_ns) = args.deploy.load()?;
    if scenario.robot(args.robot).is_none() {
        return Err(bad_input(anyhow::anyhow!(
            "--robot {}: {} has robots 1..={}",
            args.robot,
            args.deploy.scenario.display(),
            scenario.robot_count()
        )));
    }
    let opts = AgentOptions {
        robot: args.robot,
        domain: args.deploy.domain.clone(),
        start_ns,
        speed: args.deploy.speed,
        seed: args.seed,
        stats: args.stats,
        drop_first_commands: args.drop_first_commands,
        stagger: args.stagger,
    };
    role_result(swarm_launcher::roles::agent::run_agent(scenario, &opts).map(|_| ()))
}

fn run_station(args: StationArgs) -> Result<(), Failure> {
    let (scenario, start_ns) = args.deploy.load()?;
    if !(args.lost_after.is_finite() && args.lost_after > 0.0) {
        return Err(bad_input(anyhow::anyhow!("--lost-after must be > 0")));
    }
    let opts = StationOptions {
        domain: args.deploy.domain.clone(),
        start_ns,
        speed: args.deploy.speed,
        seed: args.seed,
        trigger: args.trigger,
        partial: args.partial,
        plots: !args.no_plots,
        lost_after: Duration::from_secs_f64(args.lost_after),
    };
    role_result(swarm_launcher::roles::station::run_station(scenario, &opts))
}

fn run_operator(args: OperatorArgs) -> Result<(), Failure> {
    let (scenario, start_ns) = args.deploy.load()?;
    if !(args.remind.is_finite() && args.remind > 0.0) {
        return Err(bad_input(anyhow::anyhow!("--remind must be > 0")));
    }
    let opts = OperatorOptions {
        domain: args.deploy.domain.clone(),
        start_ns,
        speed: args.deploy.speed,
        interactive: args.interactive,
        remind: Duration::from_secs_f64(args.remind),
        resend: Duration::from_millis(100),
    };
    role_result(swarm_launcher::roles::operator::run_operator(scenario, &opts))
}

fn run_topic(cmd: TopicCommand) -> Result<(), Failure> {
    use crate::tools::{ToolError, topic_echo, topic_hz, topic_list};
    let secs = |d: f64| {
        if d.is_finite() && d > 0.0 {
            Ok(Duration::from_secs_f64(d))
        } else {
            Err(bad_input(anyhow::anyhow!("--duration must be > 0")))
        }
    };
    let r = match cmd {
        TopicCommand::List { domain } => topic_list(&domain),
        TopicCommand::Echo { topic, domain, count, duration } => {
            topic_echo(&domain, &topic, count, secs(duration)?)
        }
        TopicCommand::Hz { topic, domain, duration } => topic_hz(&domain, &topic, secs(duration)?),
    };
    r.map_err(|e| match e {
        ToolError::UnknownTopic(_) | ToolError::EventTopic(_) | ToolError::NotRunning { .. } => {
            bad_input(e)
        }
        e => e.into(),
    })
}

fn load_deployment(
    path: &std::path::Path,
    host: &str,
    scenario: &Scenario,
) -> Result<Deployment, Failure> {
    let d = Deployment::load(path, scenario.robot_count()).map_err(bad_input)?;
    if d.host(host).is_none() {
        let names: Vec<&str> = d.hosts.iter().map(|h| h.name.as_str()).collect();
        return Err(bad_input(anyhow::anyhow!(
            "--host {host}: {} has hosts {}",
            path.display(),
            names.join(", ")
        )));
    }
    Ok(d)
}

fn run_bridge(args: BridgeArgs) -> Result<(), Failure> {
    let (scenario, _) = args.deploy.load()?;
    let deployment = load_deployment(&args.deployment, &args.host, &scenario)?;
    let opts = swarm_bridge::BridgeOptions {
        host: args.host,
        domain: args.deploy.domain.clone(),
        lease: Duration::from_millis(args.lease_ms.max(100)),
        stats: args.stats,
        until_ns: None,
    };
    swarm_bridge::run_bridge(&scenario, &deployment, &opts).map_err(|e| match e {
        swarm_bridge::BridgeError::Remote(_) | swarm_bridge::BridgeError::UnknownHost(_) => {
            bad_input(e)
        }
        e => e.into(),
    })?;
    Ok(())
}

fn run_clean(args: CleanArgs) -> Result<(), Failure> {
    let report = swarm_runtime::bus::Bus::clean(&args.domain).map_err(bad_input)?;
    eprintln!("domain {}: {report:?}", args.domain);
    Ok(())
}

fn fmt_time(t: Option<f64>) -> String {
    t.map_or_else(|| "never".to_string(), |t| format!("{t:.2} s"))
}

fn run_threshold(args: ThresholdArgs) -> Result<(), Failure> {
    let design = ThresholdDesign {
        drift: args.drift,
        sigma: args.sigma,
        c1: args.c1,
        c2: args.c2,
        p0: args.p0,
    };
    let solution = design.solve().map_err(|e| match e {
        ThresholdError::InvalidParameter { .. } => bad_input(e),
        ThresholdError::NoInteriorOptimum { .. } => Failure::from(e),
    })?;
    let mut out = std::io::stdout().lock();
    use std::io::Write;
    if args.json {
        serde_json::to_writer(&mut out, &solution)?;
        writeln!(out)?;
    } else {
        writeln!(out, "threshold      {:.6} m", solution.threshold)?;
        writeln!(out, "error rate     {:.6e}", solution.error_rate)?;
        writeln!(out, "decision time  {:.6} s", solution.decision_time)?;
        writeln!(out, "Bayes risk     {:.6}", solution.bayes_risk)?;
    }
    Ok(())
}

/// A progress line on stderr for runs longer than a second.
struct Progress {
    label: &'static str,
    started: Instant,
    last: Option<Instant>,
    tty: bool,
}

impl Progress {
    fn new(label: &'static str) -> Self {
        Self { label, started: Instant::now(), last: None, tty: std::io::stderr().is_terminal() }
    }

    fn report(&mut self, fraction: f64) {
        let now = Instant::now();
        if now - self.started < Duration::from_secs(1)
            || self
                .last
                .is_some_and(|l| now - l < Duration::from_millis(if self.tty { 200 } else { 2000 }))
        {
            return;
        }
        self.last = Some(now);
        let line = format!(
            "{}: {:5.1}% ({:.1} s)",
            self.label,
            fraction * 100.0,
            (now - self.started).as_secs_f64()
        );
        if self.tty {
            eprint!("\r{line}");
        } else {
            eprintln!("{line}");
        }
    }

    fn note(&mut self, what: &str) {
        if self.started.elapsed() >= Duration::from_secs(1) {
            self.last = Some(Instant::now());
            if self.tty {
                eprint!("\r{}: {what}...          ", self.label);
            } else {
                eprintln!("{}: {what}...", self.label);
            }
        }
    }

    fn done(&self) {
        if self.tty && self.last.is_some() {
            eprintln!();
        }
    }
}

#[derive(Args)]
struct EvalArgs {
    /// Variant family: local-minima.
    #[arg(long, value_parser = |s: &str| s.parse::<swarm_eval::Family>())]
    family: swarm_eval::Family,
    /// Number of trials, >= 1.
    #[arg(long, default_value_t = 1000)]
    trials: u32,
    /// Study seed: every trial's variant and run seed derive from it.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder; must not exist unless --force.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Worker threads, >= 1 (default: every core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Replace DIR if it exists (only once the new study is complete).
    #[arg(long)]
    force: bool,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

fn run_eval(args: EvalArgs) -> Result<(), Failure> {
    use swarm_eval::{StudyConfig, markdown_table, run_study, write_outputs};
    let jobs =
        args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    if args.trials == 0 {
        return Err(bad_input(anyhow::anyhow!("--trials must be at least 1")));
    }
    if jobs == 0 {
        return Err(bad_input(anyhow::anyhow!("--jobs must be at least 1")));
    }
    let config = StudyConfig { family: args.family, trials: args.trials, seed: args.seed, jobs };
    let claim = Claim::new(&args.out, args.force).map_err(bad_input)?;
    let started = Instant::now();
    let mut progress = Progress::new("eval");
    let study = run_study(&config, &mut |f| progress.report(f))?;
    progress.note("writing plots and tables");
    write_outputs(claim.partial(), &study, !args.no_plots)?;
    let dir = claim.commit()?;
    progress.done();
    eprintln!(
        "{}: {} trials on {} threads, {:.1} s wall",
        dir.display(),
        config.trials,
        jobs,
        started.elapsed().as_secs_f64()
    );
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    write!(out, "{}", markdown_table(&study.report))?;
    Ok(())
}

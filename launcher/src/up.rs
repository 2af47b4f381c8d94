//! `swarm up`: a whole deployment on this host, every robot, the station and
//! the operator as separate processes started from this one binary.
//!
//! The launcher guarantees, whatever happens:
//! - one deployment per domain: a lock file refuses a second `swarm up` on a
//!   domain in use, instead of corrupting its services;
//! - one common start instant for every process (`--start-at`), far enough
//!   ahead for all of them to open their services;
//! - every child is reaped: at the end, on Ctrl-C, or on failure it gets
//!   SIGINT, then SIGKILL by pid after a grace period; what the domain left in
//!   shared memory is removed;
//! - a child that dies unexpectedly is reported by role, robot and status;
//! - each process logs to `DIR.partial/logs/`; the folder becomes `DIR` only
//!   when the station wrote a complete run.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use serde::Serialize;
use serde_json::Value;
use swarm_runtime::Scenario;
use swarm_runtime::bus::Bus;
use swarm_runtime::clock::{SimClock, now_ns};
use swarm_station::TriggerKind;

use swarm_runtime::deployment::{Deployment, HostConfig};

use crate::roles::{RoleError, bus_config, read_histogram};
use swarm_sim::run_folder::{Claim, RunFolderError, write_json};
use swarm_sim::summary::LatencySummary;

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
            plots: false,
            agent_extra: Vec::new(),
            multi_host: None,
            start_ns: None,
            stagger: false,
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
    fn me(&self) -> &HostConfig {
        self.deployment.host(&self.host).expect("checked when parsing arguments")
    }
}

/// Why a deployment failed.
#[derive(Debug, thiserror::Error)]
pub enum UpError {
    /// Another deployment holds the domain.
    #[error(
        "domain `{domain}` is in use by another swarm up (pid {pid}, lock {lock}): pass another --domain or stop it"
    )]
    DomainInUse {
        /// The domain.
        domain: String,
        /// Holder's pid.
        pid: u32,
        /// Lock file.
        lock: String,
    },
    /// Interrupted by the user.
    #[error("interrupted: every process stopped, the partial run is in {0}")]
    Interrupted(PathBuf),
    /// The station did not produce a run.
    #[error("the station failed ({status}); see {log}")]
    StationFailed {
        /// Its exit status.
        status: String,
        /// Its log.
        log: String,
    },
    /// A role error in the launcher itself.
    #[error(transparent)]
    Role(#[from] RoleError),
    /// Output folder error.
    #[error(transparent)]
    Output(#[from] RunFolderError),
    /// I/O.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// One process of the deployment.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessEntry {
    /// `station`, `operator` or `agent`.
    pub role: &'static str,
    /// Robot id for agents.
    pub robot: Option<u32>,
    /// OS process id.
    pub pid: u32,
    /// How it ended, e.g. `exit 0` or `signal 9`.
    pub exit: Option<String>,
    /// Whether it ended before its job was done.
    pub unexpected: bool,
}

struct Proc {
    entry: ProcessEntry,
    child: Child,
    log: PathBuf,
}

/// An exclusive claim on a domain for this process's lifetime.
pub struct DomainLock {
    path: PathBuf,
}

impl DomainLock {
    /// Takes the lock of `domain`, or says who holds it. A lock left by a dead
    /// process is taken over.
    pub fn acquire(domain: &str) -> Result<Self, UpError> {
        let dir = std::env::temp_dir().join("swarm-hddm");
        fs::create_dir_all(&dir)?;
        let path = dir.join(format!("{domain}.lock"));
        for _ in 0..2 {
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    writeln!(f, "{}", std::process::id())?;
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let pid: Option<u32> =
                        fs::read_to_string(&path).ok().and_then(|s| s.trim().parse().ok());
                    match pid {
                        Some(pid) if Path::new(&format!("/proc/{pid}")).exists() => {
                            return Err(UpError::DomainInUse {
                                domain: domain.to_string(),
                                pid,
                                lock: path.display().to_string(),
                            });
                        }
                        _ => {
                            tracing::warn!(lock = %path.display(), "taking over a stale domain lock");
                            fs::remove_file(&path)?;
                        }
                    }
                }
                Err(e) => return Err(e.into()),
            }
        }
        Err(UpError::Io(std::io::Error::other(format!("cannot take {}", path.display()))))
    }
}

impl Drop for DomainLock {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}

/// Wall time all processes get to open their services before the start.
fn setup_time(robots: usize) -> Duration {
    Duration::from_millis(1500 + 100 * robots as u64)
}

/// Runs the deployment; returns the final run folder.
pub fn up(scenario: &Scenario, opts: &UpOptions) -> Result<PathBuf, UpError> {
    let _lock = DomainLock::acquire(&opts.domain)?;
    let cleaned = Bus::clean(&opts.domain).map_err(RoleError::from)?;
    tracing::info!(?cleaned, "cleaned leftovers of domain {}", opts.domain);
    let claim = Claim::new(&opts.out, opts.force)?;
    let logs = claim.partial().join("logs");
    let stats_dir = logs.clone();
    let start_ns = opts
        .start_ns
        .unwrap_or_else(|| now_ns() + setup_time(scenario.robot_count()).as_nanos() as u64);
    let all: Vec<u32> = (1..=scenario.robot_count() as u32).collect();
    let (run_station, run_operator, robots) = match &opts.multi_host {
        None => (true, true, all),
        Some(m) => (m.me().station, m.me().operator, m.me().robots.clone()),
    };
    let clock = SimClock::new(start_ns, scenario.dt, opts.speed);

    let exe = std::env::current_exe()?;
    let common = |role: &str| -> Vec<String> {
        vec![
            role.to_string(),
            opts.scenario_path.display().to_string(),
            "--domain".into(),
            opts.domain.clone(),
            "--start-at".into(),
            start_ns.to_string(),
            "--speed".into(),
            opts.speed.to_string(),
        ]
    };
    let mut procs: Vec<Proc> = Vec::new();
    let spawn = |role: &'static str,
                 robot: Option<u32>,
                 args: Vec<String>,
                 console: bool|
     -> Result<Proc, UpError> {
        let name = robot.map_or_else(|| role.to_string(), |r| format!("{role}-{r}"));
        let log = logs.join(format!("{name}.log"));
        let out = File::create(&log)?;
        let mut cmd = Command::new(&exe);
        cmd.args(&args)
            .env("RUST_LOG", std::env::var("RUST_LOG").unwrap_or_else(|_| "info".into()))
            .stderr(out.try_clone()?);
        if console {
            cmd.stdin(Stdio::inherit()).stdout(Stdio::inherit());
        } else {
            cmd.stdin(Stdio::null()).stdout(out);
        }
        let child = cmd.spawn()?;
        let entry = ProcessEntry { role, robot, pid: child.id(), exit: None, unexpected: false };
        eprintln!("swarm up: started {} (log: {})", label(&entry), log.display());
        Ok(Proc { entry, child, log })
    };

    let mut station_args = common("station");
    station_args.extend([
        "--partial".into(),
        claim.partial().display().to_string(),
        "--seed".into(),
        opts.seed.to_string(),
        "--trigger".into(),
        opts.trigger.name().into(),
    ]);
    if !opts.plots {
        station_args.push("--no-plots".into());
    }
    let result = (|| -> Result<(), UpError> {
        if let Some(m) = &opts.multi_host {
            let mut b = common("bridge");
            b.extend([
                "--deployment".into(),
                m.path.display().to_string(),
                "--host".into(),
                m.host.clone(),
                "--stats".into(),
                stats_dir.join(format!("bridge-{}.json", m.host)).display().to_string(),
            ]);
            procs.push(spawn("bridge", None, b, false)?);
        }
        if run_station {
            procs.push(spawn("station", None, station_args, false)?);
        }
        if run_operator {
            let mut op = common("operator");
            if opts.interactive {
                op.push("--interactive".into());
            }
            procs.push(spawn("operator", None, op, opts.interactive)?);
        }
        for &id in &robots {
            let mut a = common("agent");
            a.extend([
                "--robot".into(),
                id.to_string(),
                "--seed".into(),
                opts.seed.to_string(),
                "--stats".into(),
                stats_dir.join(format!("agent-{id}.json")).display().to_string(),
            ]);
            if opts.stagger {
                a.push("--stagger".into());
            }
            for (_, extra) in opts.agent_extra.iter().filter(|(r, _)| *r == id) {
                a.extend(extra.iter().cloned());
            }
            procs.push(spawn("agent", Some(id), a, false)?);
        }
        Ok(())
    })();
    if let Err(e) = result {
        stop_all(&mut procs);
        let _ = Bus::clean(&opts.domain);
        return Err(e);
    }

    let bus =
        Bus::open(&bus_config(scenario, &opts.domain), "launcher").map_err(RoleError::from)?;
    let deadline = clock.wall_ns(scenario.horizon) + 60_000_000_000;
    let mut last_progress = Instant::now();
    let station_status = loop {
        let _ = bus.wait(Duration::from_millis(50));
        if bus.terminated() {
            eprintln!("swarm up: interrupted, stopping {} processes", procs.len());
            stop_all(&mut procs);
            drop(bus);
            let _ = Bus::clean(&opts.domain);
            return Err(UpError::Interrupted(claim.partial().to_path_buf()));
        }
        let mut station_done = None;
        let agents_done =
            procs.iter().filter(|p| p.entry.role == "agent").all(|p| p.entry.exit.is_some());
        if !run_station && agents_done {
            break None;
        }
        for p in procs.iter_mut().filter(|p| p.entry.exit.is_none()) {
            if let Ok(Some(status)) = p.child.try_wait() {
                p.entry.exit = Some(describe(status));
                let expected = status.success()
                    && (p.entry.role != "agent" || now_ns() >= clock.wall_ns(scenario.horizon));
                if p.entry.role == "station" {
                    station_done = Some(status);
                } else if !expected {
                    p.entry.unexpected = true;
                    eprintln!(
                        "swarm up: {} died unexpectedly: {} (log: {})",
                        label(&p.entry),
                        describe(status),
                        p.log.display()
                    );
                }
            }
        }
        if let Some(status) = station_done {
            break Some(status);
        }
        if now_ns() > deadline {
            eprintln!("swarm up: the station did not finish in time; stopping everything");
            stop_all(&mut procs);
            let _ = Bus::clean(&opts.domain);
            return Err(UpError::StationFailed {
                status: "timeout".into(),
                log: logs.join("station.log").display().to_string(),
            });
        }
        if !opts.interactive && last_progress.elapsed() >= Duration::from_secs(2) {
            last_progress = Instant::now();
            let t = clock.sim_time(now_ns());
            if t > 0.0 {
                eprintln!(
                    "swarm up: t = {:.1} s of {} s",
                    t.min(scenario.horizon),
                    scenario.horizon
                );
            }
        }
    };
    // Agents and the operator end at the horizon by themselves; give them a moment.
    wait_all(&mut procs, Duration::from_secs(3));
    stop_all(&mut procs);
    drop(bus);
    let _ = Bus::clean(&opts.domain);

    match station_status {
        Some(status) if !status.success() => {
            return Err(UpError::StationFailed {
                status: describe(status),
                log: logs.join("station.log").display().to_string(),
            });
        }
        Some(_) => complete_summary(claim.partial(), scenario, &procs, &stats_dir, &robots)?,
        None => host_summary(claim.partial(), opts, &procs, &stats_dir, &robots)?,
    }
    Ok(claim.commit()?)
}

/// Adds what only the launcher knows to the station's summary: the
/// processes, what the agents published, and the agent-to-agent latency.
fn complete_summary(
    partial: &Path,
    scenario: &Scenario,
    procs: &[Proc],
    stats: &Path,
    robots: &[u32],
) -> Result<(), UpError> {
    let path = partial.join("summary.json");
    let mut summary: Value = serde_json::from_str(&fs::read_to_string(&path)?)
        .map_err(|e| std::io::Error::other(format!("{}: {e}", path.display())))?;
    let (agents, published, overruns, a2a) = agent_stats(stats, robots);
    if robots.len() == scenario.robot_count() {
        let messages = &mut summary["messages"];
        let received = messages["received"].as_u64().unwrap_or(0);
        messages["sent"] = published.into();
        // Whatever an agent published and the station never accepted is lost.
        messages["gaps"] = published.saturating_sub(received).into();
        summary["latency"]["agent_to_agent"] =
            serde_json::to_value(LatencySummary::of(&a2a)).expect("serializable");
    }
    summary["processes"] = serde_json::to_value(procs.iter().map(|p| &p.entry).collect::<Vec<_>>())
        .expect("serializable");
    summary["agents"] = Value::Array(agents);
    summary["overruns"] = overruns.into();
    summary["bridges"] = Value::Array(bridge_stats(stats));
    write_json(&path, &summary)?;
    Ok(())
}

/// The summary of a host without the station: its processes, agents and bridge.
fn host_summary(
    partial: &Path,
    opts: &UpOptions,
    procs: &[Proc],
    stats: &Path,
    robots: &[u32],
) -> Result<(), UpError> {
    let (agents, published, overruns, _) = agent_stats(stats, robots);
    let summary = serde_json::json!({
        "schema_version": swarm_sim::summary::SCHEMA_VERSION,
        "mode": "up-host",
        "host": opts.multi_host.as_ref().map(|m| m.host.clone()),
        "processes": procs.iter().map(|p| &p.entry).collect::<Vec<_>>(),
        "agents": agents,
        "published": published,
        "overruns": overruns,
        "bridges": bridge_stats(stats),
    });
    write_json(&partial.join("summary.json"), &summary)?;
    Ok(())
}

fn bridge_stats(stats: &Path) -> Vec<Value> {
    fs::read_dir(stats)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            name.starts_with("bridge-") && name.ends_with(".json")
        })
        .filter_map(|e| {
            fs::read_to_string(e.path()).ok().and_then(|s| serde_json::from_str(&s).ok())
        })
        .collect()
}

/// The agents' statistics files: entries, total published, overruns, and
/// their merged agent-to-agent latency.
fn agent_stats(stats: &Path, robots: &[u32]) -> (Vec<Value>, u64, u64, Histogram<u64>) {
    let mut published = 0u64;
    let mut overruns = 0u64;
    let mut a2a = Histogram::<u64>::new_with_bounds(1, 60_000_000, 3).expect("valid bounds");
    let mut agents = Vec::new();
    for &id in robots {
        let file = stats.join(format!("agent-{id}.json"));
        match fs::read_to_string(&file).ok().and_then(|s| serde_json::from_str::<Value>(&s).ok()) {
            Some(v) => {
                published += v["published"].as_u64().unwrap_or(0);
                overruns += v["overruns"].as_u64().unwrap_or(0);
                agents.push(v);
            }
            None => tracing::warn!(robot = id, "agent wrote no statistics (did it die?)"),
        }
        if let Ok(h) = read_histogram(&file.with_extension("hgrm")) {
            let _ = a2a.add(&h);
        }
    }
    (agents, published, overruns, a2a)
}

fn label(e: &ProcessEntry) -> String {
    match e.robot {
        Some(r) => format!("{} (robot {r}, pid {})", e.role, e.pid),
        None => format!("{} (pid {})", e.role, e.pid),
    }
}

fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => status.to_string(),
    }
}

fn wait_all(procs: &mut [Proc], grace: Duration) {
    let until = Instant::now() + grace;
    while Instant::now() < until {
        let mut running = false;
        for p in procs.iter_mut().filter(|p| p.entry.exit.is_none()) {
            match p.child.try_wait() {
                Ok(Some(status)) => p.entry.exit = Some(describe(status)),
                _ => running = true,
            }
        }
        if !running {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// SIGINT to every live child, then SIGKILL after a grace period; reaps all.
fn stop_all(procs: &mut [Proc]) {
    for p in procs.iter().filter(|p| p.entry.exit.is_none()) {
        let _ = kill(Pid::from_raw(p.entry.pid as i32), Signal::SIGINT);
    }
    wait_all(procs, Duration::from_secs(3));
    for p in procs.iter_mut().filter(|p| p.entry.exit.is_none()) {
        tracing::warn!("{} ignored SIGINT: killing it", label(&p.entry));
        let _ = p.child.kill();
        if let Ok(status) = p.child.wait() {
            p.entry.exit = Some(describe(status));
        }
    }
}

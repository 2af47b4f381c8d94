//! The child processes of one host's share: how each role is started (its
//! arguments, its log file), the record of each process for the summary,
//! and stopping them all. Every child is a [`Supervised`], so none outlives
//! the launcher.

use std::path::PathBuf;
use std::process::{Command, ExitStatus, Stdio};
use std::time::Duration;

use serde::Serialize;
use swarm_runtime::fleet::RobotRange;

use super::error::UpError;
use super::options::MultiHost;
use super::plan::Plan;
use crate::roles::agent::ROBOT_PLACEHOLDER;
use crate::supervisor::{self, Supervised, describe};

/// How long children get to end after SIGINT, and to end by themselves at
/// the horizon, before the next step.
pub(super) const GRACE: Duration = Duration::from_secs(3);

/// One process of the deployment.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessEntry {
    /// `station`, `operator`, `agent`, `bridge` or `recorder`.
    pub role: &'static str,
    /// Robot id of an agent of one robot.
    pub robot: Option<u32>,
    /// The robots of a fleet agent (`swarm up --robots-per-process`), e.g. `1-64`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fleet: Option<RobotRange>,
    /// OS process id.
    pub pid: u32,
    /// How it ended, e.g. `exit 0` or `signal 9`.
    pub exit: Option<String>,
    /// Whether it ended before its job was done (and was not restarted).
    pub unexpected: bool,
    /// Each time it died and was started again (`swarm up --restart`).
    pub restarts: Vec<Restart>,
}

/// One restart of a process.
#[derive(Debug, Clone, Serialize)]
pub struct Restart {
    /// The pid that died.
    pub pid: u32,
    /// How it ended.
    pub exit: String,
    /// When, in the run's sim time (s).
    pub at: f64,
    /// The back-off before the new process (s).
    pub after: f64,
}

/// A started child with its record and log.
pub(super) struct Proc {
    /// What the summary says about it.
    pub entry: ProcessEntry,
    /// The process.
    pub child: Supervised,
    /// Its log file (stderr, and stdout unless it is the console).
    pub log: PathBuf,
    /// How it ended, as the kernel said (`entry.exit` is its text).
    pub status: Option<ExitStatus>,
}

impl Proc {
    /// How it ended, the first time this sees it ended (then recorded).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_some() {
            return None;
        }
        let status = self.child.try_wait().ok().flatten()?;
        self.entry.exit = Some(describe(status));
        self.status = Some(status);
        Some(status)
    }

    /// E.g. `agent (robot 2, pid 42)` or `agent (robots 1-64, pid 42)`, as
    /// the launcher's messages name it.
    pub fn label(&self) -> String {
        match self.entry.robots() {
            Some(r) => format!("{} ({}, pid {})", self.entry.role, robots_named(r), self.entry.pid),
            None => format!("{} (pid {})", self.entry.role, self.entry.pid),
        }
    }
}

impl ProcessEntry {
    /// The robots of an agent: its one robot or its fleet.
    pub fn robots(&self) -> Option<RobotRange> {
        self.fleet.or_else(|| self.robot.and_then(|id| RobotRange::one(id).ok()))
    }
}

/// `robot 2` or `robots 1-64`.
pub(super) fn robots_named(robots: RobotRange) -> String {
    if robots.is_single() { format!("robot {robots}") } else { format!("robots {robots}") }
}

/// Starts this host's children: the bridge, the recorder, the station, the
/// operator, the agents, in that order (the recorder before the first
/// sample is published). If one cannot start, those already started are
/// stopped.
pub(super) fn spawn_all(plan: &Plan) -> Result<Vec<Proc>, UpError> {
    let launcher = Launcher { plan, exe: std::env::current_exe()? };
    let mut procs = Vec::new();
    if let Err(e) = launcher.spawn_into(&mut procs) {
        stop_all(&mut procs);
        return Err(e);
    }
    Ok(procs)
}

/// Starts `proc` (an agent, the station, the recorder, the scripted
/// operator or the bridge) again: an agent resumes from its checkpoint, the
/// station from the run's recording, the recorder in its next split file,
/// the operator rejoins under its name and sees the open alerts again, the
/// bridge opens a new zenoh session. It keeps its record (and its restarts).
pub(super) fn respawn(plan: &Plan, proc: &mut Proc) -> Result<(), UpError> {
    let launcher = Launcher { plan, exe: std::env::current_exe()? };
    let mut new = match (proc.entry.role, proc.entry.robots()) {
        ("agent", Some(robots)) => {
            let mut args = launcher.agent_args(robots);
            args.push("--resume".into());
            launcher.spawn("agent", Some(robots), args, false, &[])?
        }
        ("recorder", _) => {
            let mut args = launcher.recorder_args();
            args.push("--continue".into());
            launcher.spawn("recorder", None, args, false, &[])?
        }
        ("station", _) => {
            let mut args = launcher.station_args();
            args.extend(["--resume-from".into(), plan.recording().display().to_string()]);
            launcher.spawn("station", None, args, false, &[])?
        }
        ("bridge", _) => {
            let m =
                plan.opts.multi_host.as_ref().expect("a bridge runs only on a multi-host share");
            let env = swarm_runtime::deployment::bridge_runtime_env();
            launcher.spawn("bridge", None, launcher.bridge_args(m), false, &env)?
        }
        _ => launcher.spawn("operator", None, launcher.operator_args(), false, &[])?,
    };
    new.entry.restarts = std::mem::take(&mut proc.entry.restarts);
    *proc = new;
    Ok(())
}

/// Whether the watch may start `entry` again: an agent, the bridge, the
/// station and the recorder when the run is recorded (the station resumes
/// from the recording), or the scripted operator (a person's console or
/// the web console is not restarted: it holds a terminal or a page).
pub(super) fn restartable(entry: &ProcessEntry, opts: &super::options::UpOptions) -> bool {
    match entry.role {
        "agent" | "bridge" => true,
        "station" | "recorder" => opts.record,
        "operator" => !opts.interactive && opts.console.is_none(),
        _ => false,
    }
}

/// The last line of `log` that reports an error (without the log's
/// time and level prefix), or a pointer to the log.
pub(super) fn last_error_line(log: &std::path::Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let line = text.lines().rev().find(|l| l.contains("error") || l.contains("ERROR"));
    line.map_or_else(
        || "it gave no error".into(),
        |l| {
            let message = l.split_once("error: ").map_or(l, |(_, rest)| rest);
            // zenoh appends the source file of its error: not for people.
            message.split(" at /").next().unwrap_or(message).trim().to_owned()
        },
    )
}

/// Waits up to [`GRACE`] for every child to end by itself.
pub(super) fn wait_all(procs: &mut [Proc]) {
    supervisor::wait_all(procs.iter_mut().map(|p| &mut p.child), GRACE);
    record_exits(procs);
}

/// SIGINT to every live child, SIGKILL after [`GRACE`]; reaps all.
pub(super) fn stop_all(procs: &mut [Proc]) {
    supervisor::stop_all(procs.iter_mut().map(|p| &mut p.child), GRACE);
    record_exits(procs);
}

fn record_exits(procs: &mut [Proc]) {
    for p in procs {
        p.poll();
    }
}

/// The web console's token (one made here, so this terminal can show it)
/// when it serves an address off loopback; says where the page is.
fn console_token(listen: Option<std::net::SocketAddrV4>) -> Result<Option<String>, UpError> {
    let Some(listen) = listen else { return Ok(None) };
    if listen.ip().is_loopback() {
        eprintln!("swarm up: web console at http://{listen}/");
        return Ok(None);
    }
    let token = swarm_console::server::generate_token()?;
    eprintln!("swarm up: web console at http://{listen}/?token={token}");
    Ok(Some(token))
}

/// Builds and starts the children of a plan from this same binary.
struct Launcher<'a> {
    plan: &'a Plan<'a>,
    exe: PathBuf,
}

impl Launcher<'_> {
    fn spawn_into(&self, procs: &mut Vec<Proc>) -> Result<(), UpError> {
        let (plan, opts) = (self.plan, self.plan.opts);
        if let Some(m) = &opts.multi_host {
            let env = swarm_runtime::deployment::bridge_runtime_env();
            procs.push(self.spawn("bridge", None, self.bridge_args(m), false, &env)?);
        }
        if plan.records() {
            procs.push(self.spawn("recorder", None, self.recorder_args(), false, &[])?);
        }
        if plan.station {
            procs.push(self.spawn("station", None, self.station_args(), false, &[])?);
        }
        if plan.operator {
            let args = self.operator_args();
            let token = console_token(opts.console)?;
            let env: Vec<(&str, &str)> =
                token.iter().map(|t| ("SWARM_CONSOLE_TOKEN", t.as_str())).collect();
            procs.push(self.spawn("operator", None, args, opts.interactive, &env)?);
        }
        for &robots in &plan.agents {
            procs.push(self.spawn("agent", Some(robots), self.agent_args(robots), false, &[])?);
        }
        Ok(())
    }

    /// The operator's: scripted, at this terminal, or the web console.
    fn operator_args(&self) -> Vec<String> {
        let (plan, opts) = (self.plan, self.plan.opts);
        let mut args = self.common(if opts.console.is_some() { "console" } else { "operator" });
        args.extend(["--name".into(), plan.operator_name.clone()]);
        args.extend(self.shard_count());
        if let Some(listen) = opts.console {
            args.extend(["--listen".into(), listen.to_string()]);
        }
        if opts.interactive {
            args.push("--interactive".into());
        }
        args
    }

    /// What every role is told: scenario, domain, start instant, speed.
    fn common(&self, role: &str) -> Vec<String> {
        let opts = self.plan.opts;
        vec![
            role.to_string(),
            opts.scenario_path.display().to_string(),
            "--domain".into(),
            opts.domain.clone(),
            "--start-at".into(),
            self.plan.start_ns.to_string(),
            "--speed".into(),
            opts.speed.to_string(),
        ]
    }

    fn stats_file(&self, name: &str) -> String {
        self.plan.logs.join(name).display().to_string()
    }

    fn bridge_args(&self, m: &MultiHost) -> Vec<String> {
        let mut args = self.common("bridge");
        args.extend([
            "--deployment".into(),
            m.path.display().to_string(),
            "--host".into(),
            m.host.clone(),
            "--stats".into(),
            self.stats_file(&format!("bridge-{}.json", m.host)),
        ]);
        args
    }

    /// `--shards K` for a role that reads every shard's topics, under a
    /// sharded manifest.
    fn shard_count(&self) -> Vec<String> {
        match &self.plan.opts.multi_host {
            Some(m) if m.deployment.is_sharded() => {
                vec!["--shards".into(), m.deployment.shards().len().to_string()]
            }
            _ => Vec::new(),
        }
    }

    fn station_args(&self) -> Vec<String> {
        let opts = self.plan.opts;
        let mut args = self.common("station");
        if let Some(m) = opts.multi_host.as_ref().filter(|m| m.deployment.is_sharded()) {
            args.extend([
                "--deployment".into(),
                m.path.display().to_string(),
                "--host".into(),
                m.host.clone(),
            ]);
        }
        args.extend([
            "--partial".into(),
            self.plan.partial.display().to_string(),
            "--seed".into(),
            opts.seed.to_string(),
            "--trigger".into(),
            opts.trigger.name().into(),
        ]);
        if !opts.plots {
            args.push("--no-plots".into());
        }
        args.extend(["--wake".into(), opts.station_wake.name().into()]);
        for name in self.plan.known_operators() {
            args.extend(["--operator".into(), name]);
        }
        args
    }

    /// The recorder writes `run.mcap` into the run folder and its counts
    /// into `logs/recorder.json`; it ends by itself after the horizon, as
    /// the station does.
    fn recorder_args(&self) -> Vec<String> {
        let opts = self.plan.opts;
        let mut args = self.common("record");
        args.extend(self.shard_count());
        args.extend([
            "--out".into(),
            self.plan.recording().display().to_string(),
            "--stats".into(),
            self.stats_file("recorder.json"),
            "--seed".into(),
            opts.seed.to_string(),
            "--trigger".into(),
            opts.trigger.name().into(),
            "--mode".into(),
            "up".into(),
        ]);
        if let Some(live) = opts.live {
            args.extend(["--live".into(), live.to_string()]);
        }
        args
    }

    /// An agent's: its robot or its fleet, each robot's statistics in
    /// `logs/agent-ID.json` (the checkpoint beside it); the test hooks given
    /// for any of its robots.
    fn agent_args(&self, robots: RobotRange) -> Vec<String> {
        let opts = self.plan.opts;
        let mut args = self.common("agent");
        let which = if robots.is_single() { "--robot" } else { "--robots" };
        args.extend([
            which.into(),
            robots.to_string(),
            "--seed".into(),
            opts.seed.to_string(),
            "--stats".into(),
            self.stats_file(&format!("agent-{ROBOT_PLACEHOLDER}.json")),
        ]);
        if opts.stagger {
            args.push("--stagger".into());
        }
        for (_, extra) in opts.agent_extra.iter().filter(|(r, _)| robots.contains(*r)) {
            args.extend(extra.iter().cloned());
        }
        args
    }

    /// Starts `swarm ARGS` logging to `logs/NAME.log` (`agent-2.log`,
    /// `agent-1-64.log`); the console (the interactive operator) keeps this
    /// terminal's stdin and stdout.
    fn spawn(
        &self,
        role: &'static str,
        robots: Option<RobotRange>,
        args: Vec<String>,
        console: bool,
        env: &[(&str, &str)],
    ) -> Result<Proc, UpError> {
        // Ctrl-C during the start-up: no further child; the caller stops
        // those already started.
        if swarm_runtime::bus::termination_requested() {
            return Err(UpError::Interrupted(self.plan.partial.clone()));
        }
        let name = robots.map_or_else(|| role.to_string(), |r| format!("{role}-{r}"));
        let log = self.plan.logs.join(format!("{name}.log"));
        // Appended: a restarted agent's log follows its predecessor's.
        let out = std::fs::OpenOptions::new().create(true).append(true).open(&log)?;
        let mut cmd = Command::new(&self.exe);
        cmd.args(&args)
            .env("RUST_LOG", std::env::var("RUST_LOG").unwrap_or_else(|_| "info".into()))
            .envs(env.iter().copied())
            .stderr(out.try_clone()?);
        if console {
            cmd.stdin(Stdio::inherit()).stdout(Stdio::inherit());
        } else {
            cmd.stdin(Stdio::null()).stdout(out);
        }
        let label =
            robots.map_or_else(|| role.to_string(), |r| format!("{role} ({})", robots_named(r)));
        let child = Supervised::spawn(label, cmd)?;
        // `agent:1-64` for a fleet: readers take each of its robots' states
        // from this pid (`swarm_runtime::records`).
        let name = robots.map_or_else(|| role.to_string(), |r| format!("{role}:{r}"));
        self.plan.lock.record_child(&name, child.pid());
        let entry = ProcessEntry {
            role,
            robot: robots.filter(RobotRange::is_single).map(|r| r.first()),
            fleet: robots.filter(|r| !r.is_single()),
            pid: child.pid(),
            exit: None,
            unexpected: false,
            restarts: Vec::new(),
        };
        let proc = Proc { entry, child, log, status: None };
        eprintln!("swarm up: started {} (log: {})", proc.label(), proc.log.display());
        Ok(proc)
    }
}

//! `swarm status --domain D [--watch]`: every process of a deployment on
//! this host and every robot's last sample, the way `systemctl status` or
//! `dora list` shows a system. The processes come from the domain's lock
//! (the launcher records each child's role and pid there); the samples from
//! the robots' state topics, which the tool only subscribes to.

use std::collections::BTreeMap;
use std::io::Write;
use std::time::{Duration, Instant};

use clap::Args;
use swarm_launcher::up::recorded_processes;
use swarm_runtime::bus::{Bus, BusConfig};
use swarm_runtime::clock::now_ns;
use swarm_runtime::msg::RobotState;
use swarm_runtime::topic::Topic;

use crate::cli::args::{check_domain, positive_seconds};
use crate::failure::Failure;

/// Arguments of `swarm status`.
#[derive(Args)]
#[command(long_about = "Show every process of the deployment running in DOMAIN on this host \
    (role, robot, pid, incarnation, restarts, state, CPU time, memory; a restarted process \
    has one line per incarnation, the dead ones `gone`) and every robot's last state sample \
    (its sim time and how long ago it was published).\n\nExample, beside `swarm up deploy/scenarios/\
    paper.toml --out runs/paper`:\n  swarm status --domain default --watch")]
pub struct StatusArgs {
    /// Deployment domain.
    #[arg(long, default_value = "default")]
    domain: String,
    /// Show it again every second until Ctrl-C (or --duration).
    #[arg(long)]
    watch: bool,
    /// With --watch: stop after this many seconds.
    #[arg(long, default_value_t = 3600.0)]
    duration: f64,
}

/// How long the tool listens for each robot's latest sample: robots publish
/// every step (10 ms at 100 Hz in real time), so a live one is heard.
const LISTEN: Duration = Duration::from_millis(300);

/// Prints the status once, or every second with `--watch`.
pub fn run(args: StatusArgs) -> Result<(), Failure> {
    check_domain(&args.domain)?;
    // Ctrl-C ends a --watch after the report it is printing.
    swarm_runtime::bus::latch_termination_signals()?;
    let until = Instant::now() + positive_seconds("--duration", args.duration)?;
    loop {
        let started = Instant::now();
        let text = status(&args.domain)?;
        let mut out = std::io::stdout().lock();
        write!(out, "{text}")?;
        out.flush()?;
        if !args.watch || Instant::now() >= until || swarm_runtime::bus::termination_requested() {
            return Ok(());
        }
        writeln!(out)?;
        drop(out);
        std::thread::sleep(Duration::from_secs(1).saturating_sub(started.elapsed()));
    }
}

/// One status report of `domain`.
fn status(domain: &str) -> Result<String, Failure> {
    let mut text = String::new();
    let procs = recorded_processes(domain);
    if procs.is_empty() {
        text.push_str(&format!("domain `{domain}`: no swarm up holds it on this host\n"));
    } else {
        text.push_str(&format!(
            "{:<12} {:>5} {:>8} {:>4} {:>8} {:<8} {:>8} {:>8}\n",
            "ROLE", "ROBOT", "PID", "INC", "RESTARTS", "STATE", "CPU s", "RSS MiB"
        ));
        // A restarted process is a new line under the same name: its
        // incarnation is its place among them, the restarts their count - 1.
        let mut starts: BTreeMap<&str, u32> = BTreeMap::new();
        for (name, _) in &procs {
            *starts.entry(name).or_default() += 1;
        }
        let mut seen: BTreeMap<&str, u32> = BTreeMap::new();
        for (name, pid) in &procs {
            let (role, robot) = name.split_once(':').unwrap_or((name, "-"));
            let incarnation = seen.entry(name).and_modify(|n| *n += 1).or_insert(1);
            let restarts = starts[name.as_str()] - 1;
            let p = ProcInfo::read(*pid);
            text.push_str(&format!(
                "{role:<12} {robot:>5} {pid:>8} {incarnation:>4} {restarts:>8} {:<8} {:>8} {:>8}\n",
                p.state,
                p.cpu_seconds.map_or("-".into(), |c| format!("{c:.2}")),
                p.rss_mib.map_or("-".into(), |m| format!("{m:.1}"))
            ));
        }
    }
    let samples = last_samples(domain)?;
    if samples.is_empty() {
        text.push_str("no robot state topic in the domain\n");
    }
    for (robot, last) in samples {
        let line = match last {
            Some((t, age_ns)) => {
                format!(
                    "robot {robot:>3}: sim time {t:.2} s, published {:.0} ms ago\n",
                    age_ns as f64 / 1e6
                )
            }
            None => format!("robot {robot:>3}: no sample in the last {} ms\n", LISTEN.as_millis()),
        };
        text.push_str(&line);
    }
    Ok(text)
}

/// Each robot with a state topic in `domain`: its latest sample's sim time
/// and age (ns), if one arrived while listening.
fn last_samples(domain: &str) -> Result<BTreeMap<u32, Option<(f64, u64)>>, Failure> {
    let topics = Bus::list_topics(&BusConfig::new(domain, "", 1))?;
    let mut robots = BTreeMap::new();
    let mut swarm = None;
    for path in &topics {
        let name = path.split('/').nth(1).unwrap_or_default();
        if let Some(Topic::RobotState(id)) = Topic::parse(name, path) {
            robots.insert(id, None);
            swarm.get_or_insert_with(|| name.to_owned());
        }
    }
    let Some(swarm) = swarm else { return Ok(robots) };
    // Sized for one robot: the tool opens only services that exist, which
    // keep the size their deployment gave them.
    let bus = Bus::open(&BusConfig::new(domain, &swarm, 1), "status")?;
    let subs = robots
        .keys()
        .map(|&id| Ok((id, bus.subscriber::<RobotState>(&Topic::RobotState(id))?)))
        .collect::<Result<Vec<_>, Failure>>()?;
    let until = Instant::now() + LISTEN;
    while Instant::now() < until {
        if bus.wait(Duration::from_millis(10)).is_err() {
            break;
        }
        for (id, sub) in &subs {
            sub.drain(|s: &RobotState| {
                let age = now_ns().saturating_sub(s.header.sent_ns);
                robots.insert(*id, Some((s.header.t, age)));
            })?;
        }
    }
    Ok(robots)
}

/// What /proc says of one process.
struct ProcInfo {
    state: String,
    cpu_seconds: Option<f64>,
    rss_mib: Option<f64>,
}

impl ProcInfo {
    fn read(pid: u32) -> Self {
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            return Self { state: "gone".into(), cpu_seconds: None, rss_mib: None };
        };
        // Fields after the command name, which may hold spaces: state is
        // the 3rd field, utime and stime the 14th and 15th, in ticks of
        // USER_HZ (100 on Linux, an ABI constant).
        let rest: Vec<&str> =
            stat.rsplit_once(") ").map_or(Vec::new(), |(_, r)| r.split(' ').collect());
        let ticks = |i: usize| rest.get(i).and_then(|v| v.parse::<f64>().ok());
        let state = match rest.first().copied() {
            Some("R") => "running",
            Some("S") | Some("D") | Some("I") => "sleeping",
            Some("T") | Some("t") => "stopped",
            Some("Z") => "zombie",
            _ => "?",
        };
        let cpu_seconds = ticks(11).zip(ticks(12)).map(|(u, s)| (u + s) / 100.0);
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
        let rss_mib = status
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.split_whitespace().next()?.parse::<f64>().ok())
            .map(|kb| kb / 1024.0);
        Self { state: state.into(), cpu_seconds, rss_mib }
    }
}

//! `swarm bench scale --deployment FILE`: the scale sweep across the
//! simulated hosts of `deploy/multihost-demo.sh` (`--bench-scale`), with the
//! station whole or in shards.
//!
//! For each manifest and each swarm size N it grows the manifest to N
//! robots ([`Deployment::scaled`]: each robot of the manifest stands for a
//! block, so every host and shard keeps its share), writes the generated
//! lanes scenario of [`super::lanes_scenario`], and starts `swarm up
//! --deployment --host H` in every host of the manifest at once (inside its
//! namespaces, [`crate::netns`]) with one common `--start-at`. Once every
//! host's launcher ended it reports, from the hosts' run folders only:
//!
//! * per shard: the robots it supervised, its ingest rate, the
//!   sample-to-decision latency p50/p99 it measured from the send stamps
//!   (every namespace shares `CLOCK_REALTIME`, so a bridged sample's
//!   latency is exact), its CPU and peak RSS, and its recorder's CPU;
//! * per host: its robots, agent processes, the agents' CPU and largest
//!   RSS, their missed deadlines, and its bridge's CPU, RSS, messages and
//!   drops;
//! * per run: sent (the agents' own counts) = received + gaps (the
//!   supervising shard's) for every robot, checked robot by robot; loss
//!   (sent − received) and missed deadlines as shares of the samples due.
//!
//! CPU is % of one core over a window inside the horizon (from 20 % to 90 %
//! of it), measured from outside ([`super::window`]): at a thousand robots
//! the services take far longer to open than the run lasts, so the roles'
//! own life-long figures would mostly count the set-up.
//!
//! Guarantees: every host's launcher runs bounded (its own horizon plus a
//! fixed margin; killed past it); one host failing fails the size with its
//! log named, after every other launcher was stopped; nothing here needs a
//! network address beyond the manifest's own endpoints. The run folders
//! stay under `--keep DIR` (or a temporary folder that is removed).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::Serialize;
use serde_json::Value;
use swarm_runtime::Scenario;
use swarm_runtime::clock::now_ns;
use swarm_runtime::deployment::Deployment;

use super::setup::{ScaleOptions, agent_processes, lanes_scenario};
use super::window::Snapshot;
use crate::error::BenchError;
use crate::machine::Machine;
use crate::netns::{Hosts, Proc};
use crate::stats::round2;

/// How to make the hosts (the refusal's advice).
const NEEDS_HOSTS: &str = "swarm bench scale --deployment runs inside the simulated hosts that \
deploy/multihost-demo.sh makes (network namespaces with private /dev/shm, as root): run \
`sudo deploy/multihost-demo.sh --bench-scale --out DIR -- --deployment FILE ...`, which starts \
it with --enter HOST=PID for every host";

/// Time a host's launcher gets beyond its start and horizon to stop its
/// processes and write its run folder.
const WIND_DOWN: Duration = Duration::from_secs(120);

/// The counters of a bridge's statistics that count dropped messages
/// (`own_origin`, a message routed back to its own host, is routing, not
/// loss).
const BRIDGE_DROPS: [&str; 6] = [
    "inject_failed",
    "malformed",
    "version_mismatch",
    "wrong_topic",
    "acl_denied",
    "foreign_writer",
];

/// One shard of one run.
#[derive(Debug, Clone, Serialize)]
pub struct ShardRow {
    /// Its name (`station` for a manifest without shards).
    pub name: String,
    /// Its host.
    pub host: String,
    /// Robots it supervised to the end.
    pub robots: usize,
    /// Samples it accepted per second of sim time.
    pub ingest_per_s: f64,
    /// Sample-to-decision latency (µs) it measured.
    pub decision_latency: Value,
    /// Samples it accepted.
    pub received: u64,
    /// Samples it never saw (sequence gaps).
    pub gaps: u64,
    /// CPU (% of one core over the window).
    pub cpu_percent: f64,
    /// Peak RSS (KiB).
    pub peak_rss_kb: u64,
    /// Its host's recorder's CPU (% of one core over the window), if it
    /// recorded.
    pub recorder_cpu_percent: Option<f64>,
}

/// One host of one run.
#[derive(Debug, Clone, Serialize)]
pub struct HostRow {
    /// Its name.
    pub host: String,
    /// Robots it ran.
    pub robots: usize,
    /// Agent processes they ran in.
    pub agent_processes: usize,
    /// All its agent processes' CPU (% of one core over the window).
    pub agent_cpu_percent: f64,
    /// Its largest agent process's peak RSS (KiB).
    pub agent_peak_rss_kb_max: u64,
    /// Its agents' missed deadlines.
    pub missed_deadlines: u64,
    /// Its bridge's CPU (% of one core over the window).
    pub bridge_cpu_percent: f64,
    /// Every process of the host over the window, launcher included (% of
    /// one core).
    pub all_cpu_percent: f64,
    /// Its bridge's peak RSS (KiB).
    pub bridge_peak_rss_kb: u64,
    /// Messages its bridge put on zenoh.
    pub bridge_sent: u64,
    /// Messages its bridge took from zenoh into iceoryx2.
    pub bridge_received: u64,
    /// Messages its bridge dropped: not injectable, malformed, of another
    /// version, on a wrong key, denied by access control, or of a foreign
    /// writer.
    pub bridge_drops: u64,
}

/// One manifest at one size.
#[derive(Debug, Clone, Serialize)]
pub struct AcrossRow {
    /// The manifest (as given).
    pub deployment: String,
    /// Robots.
    pub robots: usize,
    /// Samples due: robots × steps.
    pub due: u64,
    /// States published (the agents' counts).
    pub sent: u64,
    /// States the supervising shards accepted (each robot once).
    pub received: u64,
    /// States never seen (their sequence gaps).
    pub gaps: u64,
    /// Robots whose sent ≠ received + gaps (0 when every sample is
    /// accounted for).
    pub robots_unaccounted: usize,
    /// Robots two shards reported: a standby took them over because their
    /// shard fell silent for 1 s (lost, or its status delayed that long).
    pub robots_taken_over: usize,
    /// `robots_unaccounted == 0` and `sent == due`.
    pub accounted: bool,
    /// (sent − received) / sent, in %.
    pub loss_percent: f64,
    /// All agents' missed deadlines.
    pub missed_deadlines: u64,
    /// missed deadlines / due, in %.
    pub missed_percent: f64,
    /// Per shard.
    pub shards: Vec<ShardRow>,
    /// Per host.
    pub hosts: Vec<HostRow>,
    /// The CPU window (s of wall time, inside the horizon).
    pub window_s: f64,
    /// Wall time of the run, set-up included (s).
    pub wall_s: f64,
}

/// The JSON document of `--json` across hosts.
#[derive(Debug, Clone, Serialize)]
pub struct AcrossReport {
    /// Where it ran.
    pub machine: Machine,
    /// Whether robots ticked at staggered phases.
    pub stagger: bool,
    /// Every robot's rate (Hz).
    pub rate_hz: f64,
    /// Robots per agent process.
    pub robots_per_process: usize,
    /// Whether the runs recorded.
    pub recorded: bool,
    /// One row per manifest and size.
    pub results: Vec<AcrossRow>,
}

/// `swarm bench scale --deployment ...`.
pub fn run(args: &ScaleOptions) -> Result<(), BenchError> {
    let hosts = Hosts::entered(&args.enter, NEEDS_HOSTS)?;
    let (folder, temporary) = match &args.keep {
        Some(dir) => (dir.clone(), false),
        None => {
            (std::env::temp_dir().join(format!("swarm-bench-scale-{}", std::process::id())), true)
        }
    };
    let result = sweep(&hosts, args, &folder);
    if temporary {
        let _ = std::fs::remove_dir_all(&folder);
    }
    let report = AcrossReport {
        machine: Machine::probe(None),
        stagger: args.stagger,
        rate_hz: args.rate,
        robots_per_process: args.robots_per_process,
        recorded: !args.no_record,
        results: result?,
    };
    crate::report::publish(&report, args.json.as_deref(), &table(&report))
}

fn sweep(hosts: &Hosts, args: &ScaleOptions, folder: &Path) -> Result<Vec<AcrossRow>, BenchError> {
    let mut rows = Vec::new();
    for template in &args.deployment {
        for &n in &args.sizes {
            let name = template.file_stem().map_or("deployment".into(), |s| s.to_string_lossy());
            let dir = folder.join(format!("{name}-{n}"));
            eprintln!(
                "swarm bench scale: {n} robots at {} Hz across {}, up to {} per process, for {} s ...",
                args.rate,
                template.display(),
                args.robots_per_process,
                args.seconds
            );
            rows.push(one(hosts, template, n, args, &dir)?);
        }
    }
    Ok(rows)
}

/// The grown manifest and scenario of `n` robots in `dir`.
fn prepare(
    template: &Path,
    n: usize,
    args: &ScaleOptions,
    dir: &Path,
) -> Result<(PathBuf, Deployment, PathBuf, Scenario), BenchError> {
    let bad = |e: &dyn std::fmt::Display| BenchError::BadInput(format!("--deployment: {e}"));
    if dir.exists() {
        return Err(BenchError::BadInput(format!("{} exists: give another --keep", dir.display())));
    }
    std::fs::create_dir_all(dir.join("logs"))?;
    let dir = std::fs::canonicalize(dir)?;
    let manifest = dir.join("manifest.toml");
    std::fs::write(&manifest, Deployment::scaled(template, n).map_err(|e| bad(&e))?)?;
    let deployment = Deployment::load(&manifest, n).map_err(|e| bad(&e))?;
    let scenario_path = dir.join("scenario.toml");
    std::fs::write(&scenario_path, lanes_scenario(n, args.seconds, args.rate))?;
    let scenario =
        Scenario::load(&scenario_path).map_err(|e| BenchError::BadInput(e.to_string()))?;
    Ok((manifest, deployment, scenario_path, scenario))
}

fn one(
    hosts: &Hosts,
    template: &Path,
    n: usize,
    args: &ScaleOptions,
    dir: &Path,
) -> Result<AcrossRow, BenchError> {
    let (manifest, deployment, scenario_path, scenario) = prepare(template, n, args, dir)?;
    let dir = manifest.parent().unwrap_or(dir).to_path_buf();
    for h in &deployment.hosts {
        hosts.require(&h.name)?;
    }
    let setup = swarm_launcher::up::setup_time(n);
    let start_ns = now_ns() + setup.as_nanos() as u64;
    let domain = format!("benchscale{}n{n}", std::process::id());
    let started = Instant::now();
    let mut launchers = Vec::new();
    for h in &deployment.hosts {
        let mut up = vec![
            "up".to_string(),
            scenario_path.display().to_string(),
            "--deployment".into(),
            manifest.display().to_string(),
            "--host".into(),
            h.name.clone(),
            "--start-at".into(),
            start_ns.to_string(),
            "--domain".into(),
            domain.clone(),
            "--out".into(),
            dir.join(&h.name).display().to_string(),
            "--robots-per-process".into(),
            args.robots_per_process.to_string(),
            "--no-plots".into(),
        ];
        up.extend(args.stagger.then(|| "--stagger".to_string()));
        up.extend(args.no_record.then(|| "--no-record".to_string()));
        let log = dir.join("logs").join(format!("up-{}.log", h.name));
        launchers.push(hosts.spawn(&h.name, &format!("swarm up of {}", h.name), &up, log)?);
    }
    let roots: Vec<u32> = launchers.iter().map(|l| l.child.pid()).collect();
    let horizon_ns = (scenario.horizon * 1e9) as u64;
    let (from, to) = (start_ns + horizon_ns / 5, start_ns + horizon_ns / 10 * 9);
    sleep_until(from);
    let first = Snapshot::take(&roots);
    sleep_until(to);
    let window_s = (to - from) as f64 * 1e-9;
    let per_root = first.cpu_since(&Snapshot::take(&roots), window_s);
    let cpu: BTreeMap<String, BTreeMap<String, f64>> = deployment
        .hosts
        .iter()
        .zip(&roots)
        .map(|(h, root)| (h.name.clone(), per_root.get(root).cloned().unwrap_or_default()))
        .collect();
    let deadline = started + setup + Duration::from_secs_f64(scenario.horizon) + WIND_DOWN;
    for launcher in &mut launchers {
        finish_by(launcher, deadline)?;
    }
    let wall_s = round2(started.elapsed().as_secs_f64());
    let summaries = deployment
        .hosts
        .iter()
        .map(|h| read_summary(&dir.join(&h.name)).map(|s| (h.name.clone(), s)))
        .collect::<Result<BTreeMap<_, _>, _>>()?;
    let mut row = tally(&deployment, &scenario, &summaries, &cpu);
    row.deployment = template.display().to_string();
    row.window_s = round2(window_s);
    row.wall_s = wall_s;
    Ok(row)
}

/// Sleeps until the wall clock reads `ns` (at once if it is past).
fn sleep_until(ns: u64) {
    std::thread::sleep(Duration::from_nanos(ns.saturating_sub(now_ns())));
}

/// Waits for `launcher`'s successful exit until `deadline`.
fn finish_by(launcher: &mut Proc, deadline: Instant) -> Result<(), BenchError> {
    launcher.finish(deadline.saturating_duration_since(Instant::now()).max(Duration::from_secs(1)))
}

fn read_summary(run: &Path) -> Result<Value, BenchError> {
    let path = run.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| BenchError::Protocol(format!("{}: {e}", path.display())))?;
    serde_json::from_str(&text)
        .map_err(|e| BenchError::Protocol(format!("{}: {e}", path.display())))
}

fn count(v: &Value) -> u64 {
    v.as_u64().unwrap_or(0)
}

/// CPU (% of one core) per role, by host.
pub type HostCpu = BTreeMap<String, BTreeMap<String, f64>>;

/// The row of one run from its hosts' summaries and their CPU over the
/// window (both by host name).
pub fn tally(
    d: &Deployment,
    scenario: &Scenario,
    summaries: &BTreeMap<String, Value>,
    cpu: &HostCpu,
) -> AcrossRow {
    let none = BTreeMap::new();
    let mut sent: BTreeMap<u64, u64> = BTreeMap::new();
    // Per robot: received, gaps, and how many shards reported it.
    let mut seen: BTreeMap<u64, (u64, u64, usize)> = BTreeMap::new();
    let (mut hosts, mut shards) = (Vec::new(), Vec::new());
    for h in &d.hosts {
        let Some(s) = summaries.get(&h.name) else { continue };
        let agents = s["agents"].as_array().cloned().unwrap_or_default();
        for a in &agents {
            *sent.entry(count(&a["robot"])).or_default() += count(&a["published"]);
        }
        let roles = cpu.get(&h.name).unwrap_or(&none);
        let of = |role: &str| round2(roles.get(role).copied().unwrap_or(0.0));
        hosts.push(host_row(&h.name, h.robots.len(), s, &agents, roles));
        let Some(shard) = d.shard_on(&h.name) else { continue };
        let robots = s["robots"].as_array().cloned().unwrap_or_default();
        let (mut received, mut gaps) = (0, 0);
        for r in &robots {
            let (rx, gap) = (count(&r["messages"]["received"]), count(&r["messages"]["gaps"]));
            // A robot two shards report (a standby that took it over) counts
            // once, with the longer stream: the standby's, which it watched
            // from the start.
            let entry = seen.entry(count(&r["id"])).or_insert((0, 0, 0));
            if rx + gap > entry.0 + entry.1 {
                *entry = (rx, gap, entry.2);
            }
            entry.2 += 1;
            (received, gaps) = (received + rx, gaps + gap);
        }
        shards.push(ShardRow {
            name: shard.name.clone(),
            host: h.name.clone(),
            robots: robots.len(),
            ingest_per_s: round2(received as f64 / scenario.horizon),
            decision_latency: s["latency"]["agent_to_station"].clone(),
            received,
            gaps,
            cpu_percent: of("station"),
            peak_rss_kb: count(&s["station_peak_rss_kb"]),
            recorder_cpu_percent: roles.contains_key("record").then(|| of("record")),
        });
    }
    let due = scenario.robot_count() as u64 * scenario.steps();
    let robots_unaccounted = (1..=scenario.robot_count() as u64)
        .filter(|id| {
            let (rx, gaps, _) = seen.get(id).copied().unwrap_or((0, 0, 0));
            sent.get(id).copied().unwrap_or(0) != rx + gaps
        })
        .count();
    let total_sent: u64 = sent.values().sum();
    let received: u64 = seen.values().map(|e| e.0).sum();
    let missed: u64 = hosts.iter().map(|h| h.missed_deadlines).sum();
    let share =
        |part: u64, of: u64| if of == 0 { f64::NAN } else { part as f64 * 100.0 / of as f64 };
    AcrossRow {
        deployment: String::new(),
        robots: scenario.robot_count(),
        due,
        sent: total_sent,
        received,
        gaps: seen.values().map(|e| e.1).sum(),
        robots_taken_over: seen.values().filter(|e| e.2 > 1).count(),
        robots_unaccounted,
        accounted: robots_unaccounted == 0 && total_sent == due,
        loss_percent: share(total_sent.saturating_sub(received), total_sent),
        missed_deadlines: missed,
        missed_percent: share(missed, due),
        shards,
        hosts,
        window_s: 0.0,
        wall_s: 0.0,
    }
}

fn host_row(
    host: &str,
    robots: usize,
    summary: &Value,
    agents: &[Value],
    cpu: &BTreeMap<String, f64>,
) -> HostRow {
    let of = |role: &str| round2(cpu.get(role).copied().unwrap_or(0.0));
    let processes = agent_processes(agents);
    let bridge = summary["bridges"]
        .as_array()
        .and_then(|b| b.iter().find(|b| b["host"] == host))
        .cloned()
        .unwrap_or(Value::Null);
    let sum = |v: &Value| v.as_object().map_or(0, |m| m.values().map(count).sum::<u64>());
    let drops = BRIDGE_DROPS.iter().map(|k| count(&bridge[*k])).sum();
    HostRow {
        host: host.to_string(),
        robots,
        agent_processes: processes.len(),
        agent_cpu_percent: of("agent"),
        agent_peak_rss_kb_max: processes
            .iter()
            .map(|a| count(&a["peak_rss_kb"]))
            .max()
            .unwrap_or(0),
        missed_deadlines: count(&summary["overruns"]),
        bridge_cpu_percent: of("bridge"),
        all_cpu_percent: round2(cpu.values().sum()),
        bridge_peak_rss_kb: count(&bridge["peak_rss_kb"]),
        bridge_sent: sum(&bridge["sent"]),
        bridge_received: sum(&bridge["received"]),
        bridge_drops: drops,
    }
}

/// The markdown tables of `report`: one row per run, then its shards and
/// its hosts.
pub fn table(report: &AcrossReport) -> String {
    let mib = |kb: u64| kb as f64 / 1024.0;
    let mut s = format!(
        "Scale across hosts: agents at {} Hz, up to {} robots per process, {}, {}; {} CPUs ({}); CPU % of one core over the window\n\n\
         | deployment | robots | sent | received | gaps | accounted | loss % | missed deadlines | missed % | robots taken over | CPU window s | wall s |\n\
         |---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|\n",
        report.rate_hz,
        report.robots_per_process,
        if report.stagger { "staggered tick phases" } else { "ticks aligned" },
        if report.recorded { "recorded" } else { "no recorder" },
        report.machine.cpus,
        report.machine.cpu_model
    );
    for r in &report.results {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.3} | {} | {:.3} | {} | {:.1} | {:.0} |\n",
            r.deployment,
            r.robots,
            r.sent,
            r.received,
            r.gaps,
            if r.accounted { "yes" } else { "NO" },
            r.loss_percent,
            r.missed_deadlines,
            r.missed_percent,
            r.robots_taken_over,
            r.window_s,
            r.wall_s
        ));
    }
    s.push_str(
        "\n| deployment | robots | shard | host | supervised | ingest /s | decision p50 µs | p99 µs | shard CPU % | shard RSS MiB | recorder CPU % |\n\
         |---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in &report.results {
        for sh in &r.shards {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {:.0} | {} | {} | {:.2} | {:.1} | {} |\n",
                r.deployment,
                r.robots,
                sh.name,
                sh.host,
                sh.robots,
                sh.ingest_per_s,
                sh.decision_latency["p50_us"],
                sh.decision_latency["p99_us"],
                sh.cpu_percent,
                mib(sh.peak_rss_kb),
                sh.recorder_cpu_percent.map_or("-".into(), |c| format!("{c:.2}")),
            ));
        }
    }
    s.push_str(
        "\n| deployment | robots | host | its robots | agent processes | agents' CPU % | agent RSS MiB max | missed deadlines | bridge CPU % | bridge RSS MiB | bridge sent | bridge received | bridge drops | host CPU % |\n\
         |---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in &report.results {
        for h in &r.hosts {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {:.2} | {:.1} | {} | {:.2} | {:.1} | {} | {} | {} | {:.1} |\n",
                r.deployment,
                r.robots,
                h.host,
                h.robots,
                h.agent_processes,
                h.agent_cpu_percent,
                mib(h.agent_peak_rss_kb_max),
                h.missed_deadlines,
                h.bridge_cpu_percent,
                mib(h.bridge_peak_rss_kb),
                h.bridge_sent,
                h.bridge_received,
                h.bridge_drops,
                h.all_cpu_percent,
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// The sharded demo grown to 6 robots: hostA 1-4 (shard west), hostB 5-6,
    /// shard east on hostC supervising 5-6.
    fn grown() -> (tempfile::TempDir, Deployment, Scenario) {
        let dir = tempfile::tempdir().unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let manifest = dir.path().join("m.toml");
        let text = Deployment::scaled(&root.join("deploy/hosts/demo-shards.toml"), 6).unwrap();
        std::fs::write(&manifest, text).unwrap();
        let scenario = dir.path().join("s.toml");
        std::fs::write(&scenario, lanes_scenario(6, 2.0, 10.0)).unwrap();
        let d = Deployment::load(&manifest, 6).unwrap();
        (dir, d, Scenario::load(&scenario).unwrap())
    }

    fn agent(robot: u64, pid: u64, published: u64) -> Value {
        json!({ "robot": robot, "pid": pid, "published": published, "cpu_seconds": 0.5, "peak_rss_kb": 2048 })
    }

    fn robot(id: u64, received: u64, gaps: u64) -> Value {
        json!({ "id": id, "messages": { "received": received, "gaps": gaps } })
    }

    fn summaries(robot_6_gaps: u64) -> BTreeMap<String, Value> {
        let bridge = |host: &str| {
            json!([{ "host": host, "sent": { "state": 40 }, "received": { "command": 2 },
            "malformed": 1, "own_origin": 9, "cpu_seconds": 0.2, "peak_rss_kb": 4096 }])
        };
        BTreeMap::from([
            (
                "hostA".to_string(),
                json!({
                    "agents": [agent(1, 10, 20), agent(2, 10, 20), agent(3, 11, 20), agent(4, 11, 20)],
                    "overruns": 3, "bridges": bridge("hostA"),
                    "robots": [robot(1, 20, 0), robot(2, 20, 0), robot(3, 19, 1), robot(4, 20, 0)],
                    "latency": { "agent_to_station": { "p50_us": 80.0, "p99_us": 400.0 } },
                    "station_cpu_seconds": 0.4, "station_peak_rss_kb": 10240,
                    "recording": { "cpu_seconds": 0.1 },
                }),
            ),
            (
                "hostB".to_string(),
                json!({
                    "agents": [agent(5, 12, 20), agent(6, 12, 20)], "overruns": 1, "bridges": bridge("hostB"),
                }),
            ),
            (
                "hostC".to_string(),
                json!({
                    "agents": [], "overruns": 0, "bridges": bridge("hostC"),
                    "robots": [robot(5, 20, 0), robot(6, 18, robot_6_gaps)],
                    "latency": { "agent_to_station": { "p50_us": 300.0, "p99_us": 900.0 } },
                    "station_cpu_seconds": 0.2, "station_peak_rss_kb": 8192,
                }),
            ),
        ])
    }

    fn cpu() -> HostCpu {
        let roles = |list: &[(&str, f64)]| list.iter().map(|&(r, c)| (r.to_string(), c)).collect();
        BTreeMap::from([
            (
                "hostA".to_string(),
                roles(&[
                    ("station", 20.0),
                    ("agent", 50.0),
                    ("bridge", 10.0),
                    ("record", 5.0),
                    ("up", 1.0),
                ]),
            ),
            ("hostB".to_string(), roles(&[("agent", 25.0), ("bridge", 8.0)])),
            ("hostC".to_string(), roles(&[("station", 12.5), ("bridge", 30.0)])),
        ])
    }

    #[test]
    fn every_robot_is_accounted_for_by_its_own_shard() {
        let (_dir, d, scenario) = grown();
        let row = tally(&d, &scenario, &summaries(2), &cpu());
        assert_eq!((row.due, row.sent, row.received, row.gaps), (120, 120, 117, 3));
        assert_eq!(row.robots_unaccounted, 0);
        assert!(row.accounted);
        assert!((row.loss_percent - 2.5).abs() < 1e-9, "{}", row.loss_percent);
        assert_eq!(row.missed_deadlines, 4);
        let names: Vec<_> =
            row.shards.iter().map(|s| (s.name.as_str(), s.host.as_str(), s.robots)).collect();
        assert_eq!(names, [("west", "hostA", 4), ("east", "hostC", 2)]);
        assert_eq!(row.shards[0].ingest_per_s, 39.5);
        assert_eq!(row.shards[0].cpu_percent, 20.0);
        assert_eq!(row.shards[0].recorder_cpu_percent, Some(5.0));
        assert_eq!((row.shards[1].cpu_percent, row.shards[1].recorder_cpu_percent), (12.5, None));
        let a = &row.hosts[0];
        assert_eq!((a.robots, a.agent_processes, a.missed_deadlines), (4, 2, 3));
        assert_eq!(
            (a.agent_cpu_percent, a.bridge_cpu_percent, a.all_cpu_percent),
            (50.0, 10.0, 86.0)
        );
        assert_eq!((a.bridge_sent, a.bridge_received, a.bridge_drops), (40, 2, 1));
    }

    #[test]
    fn a_robot_whose_samples_do_not_add_up_is_counted() {
        let (_dir, d, scenario) = grown();
        let row = tally(&d, &scenario, &summaries(0), &cpu());
        assert_eq!(row.robots_unaccounted, 1);
        assert!(!row.accounted);
        // East took robot 1 over: it counts once, with east's longer stream.
        let mut taken = summaries(2);
        let east = taken.get_mut("hostC").unwrap();
        east["robots"].as_array_mut().unwrap().push(robot(1, 20, 0));
        taken.get_mut("hostA").unwrap()["robots"][0] = robot(1, 8, 0);
        let row = tally(&d, &scenario, &taken, &cpu());
        assert_eq!((row.received, row.robots_taken_over, row.robots_unaccounted), (117, 1, 0));
        let mut missing = summaries(2);
        missing.remove("hostC");
        let row = tally(&d, &scenario, &missing, &cpu());
        assert_eq!(row.robots_unaccounted, 2, "robots 5 and 6 have no shard's count");
        assert_eq!(row.shards.len(), 1);
    }
}

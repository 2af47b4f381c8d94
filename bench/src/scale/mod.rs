//! `swarm bench scale`: how the on-host deployment scales with the number of
//! robots.
//!
//! For each swarm size N it runs `swarm up` of a generated scenario (N robots
//! in lanes 0.4 m apart, no obstacles, `--rate` Hz (100 by default), real
//! time) in a private domain
//! and reports, from the finished run folder only: the station's ingest rate,
//! the sample-to-decision latency the station measured from the send stamps
//! (its drain-and-ingest time minus the agent's publish time), missed control
//! deadlines (the agents' overruns), whether every sample is accounted for
//! (received + gaps = sent), and CPU (% of one core over the horizon, the
//! time robots run) and peak RSS per role (the agents' per process and in
//! total), and what recording costs: the
//! recorder's CPU, the recording's size in bytes per robot-hour and the
//! samples it could not take. With `--stagger` robots tick at staggered
//! phases of the period. With `--robots-per-process K` the agents run as
//! fleets of up to K robots per process (`swarm up --robots-per-process`);
//! the agents' CPU and RSS are then counted once per process (each robot's
//! statistics carry its process's pid).
//! The temporary scenario and run folders are removed unless `--keep DIR`.
//! With `--no-record` the runs have no recorder.
//!
//! With `--deployment FILE` the same sweep runs across simulated hosts
//! instead ([`across`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;
use serde_json::Value;
use swarm_runtime::Scenario;
use swarm_runtime::scenario::MAX_ROBOTS;

use swarm_launcher::up::{UpOptions, up};

use crate::error::BenchError;
use crate::machine::Machine;
use crate::stats::round2;

pub mod across;
mod window;

/// Options of `swarm bench scale`.
#[derive(Debug, Clone)]
pub struct ScaleOptions {
    /// Swarm sizes to run.
    pub sizes: Vec<usize>,
    /// Sim (= wall) seconds per size.
    pub seconds: f64,
    /// Also write the results as JSON to this file.
    pub json: Option<PathBuf>,
    /// Keep the run folders under this folder instead of temporary ones.
    pub keep: Option<PathBuf>,
    /// Robots tick at staggered phases of the period (lower latency, more station wake-ups).
    pub stagger: bool,
    /// Control (and publish) rate of every robot (Hz).
    pub rate: f64,
    /// Robots per agent process (1: every robot its own process).
    pub robots_per_process: usize,
    /// No recorder.
    pub no_record: bool,
    /// Run across the simulated hosts of these manifests ([`across`]).
    pub deployment: Vec<PathBuf>,
    /// The simulated hosts' anchors, `HOST=PID` (with `deployment`).
    pub enter: Vec<String>,
}

/// The rates a generated scenario may run at (Hz): from 2 Hz, as its gains
/// (up to 2 /s) must stay within 1/dt (the scenario validator's rule), to
/// 1,000 Hz, which no agent here keeps.
const RATES_HZ: std::ops::RangeInclusive<f64> = 2.0..=1000.0;

/// A generated scenario: `n` robots in lanes 0.4 m apart, no obstacles, at
/// `rate` Hz.
pub fn lanes_scenario(n: usize, horizon: f64, rate: f64) -> String {
    let mut s = format!(
        "name = \"scale{n}\"\ndt = {}\nhorizon = {horizon}\narena = {{ min = [0.0, 0.0], max = [40.0, {}] }}\n\
         [control]\nsafety_distance = 1.5\nlambda_move = 1.0\nv_max = 1.0\nlambda_avoid = 2.0\nlambda_human = 1.0\n\
         kappa = 2.0\ngoal_tolerance = 0.05\nsensor_range = 4.0\n",
        1.0 / rate,
        1.0 + 0.4 * n as f64
    );
    for i in 0..n {
        let y = 0.5 + 0.4 * i as f64;
        s.push_str(&format!("[[robots]]\nstart = [1.0, {y}]\ngoal = [39.0, {y}]\n"));
    }
    s.push_str("[hddm]\ndrift = 1.0\nsigma = 1.2\nc1 = 1.0\nc2 = 60.0\np0 = 0.1\n[baseline]\nspeed_below = 0.05\ndwell = 0.5\n");
    s
}

/// One swarm size.
#[derive(Debug, Clone, Serialize)]
pub struct ScaleRow {
    /// Robots.
    pub robots: usize,
    /// Agent processes they ran in.
    pub agent_processes: usize,
    /// Samples the station accepted per second of sim time.
    pub ingest_per_s: f64,
    /// Sample-to-decision latency (µs), as the station measured it.
    pub decision_latency: Value,
    /// Sum of the agents' missed deadlines.
    pub missed_deadlines: u64,
    /// States published.
    pub sent: u64,
    /// States the station accepted.
    pub received: u64,
    /// States never seen.
    pub gaps: u64,
    /// `received + gaps == sent`.
    pub accounted: bool,
    /// Station CPU (% of one core).
    pub station_cpu_percent: f64,
    /// All agent processes' CPU (% of one core).
    pub agent_cpu_percent_total: f64,
    /// Mean agent process CPU (% of one core).
    pub agent_cpu_percent_mean: f64,
    /// Largest agent process CPU (% of one core).
    pub agent_cpu_percent_max: f64,
    /// Station peak RSS (KiB).
    pub station_peak_rss_kb: u64,
    /// Largest agent process peak RSS (KiB).
    pub agent_peak_rss_kb_max: u64,
    /// Recorder CPU (% of one core).
    pub recorder_cpu_percent: f64,
    /// Size of the recording (bytes, every file).
    pub recording_bytes: u64,
    /// `recording_bytes` per robot per hour of sim time.
    pub recording_bytes_per_robot_hour: f64,
    /// Messages the recorder could not take (counted gaps, every topic).
    pub recording_gaps: u64,
    /// Wall time of the run (s).
    pub wall_s: f64,
}

/// The JSON document of `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Where it ran.
    pub machine: Machine,
    /// Whether robots ticked at staggered phases.
    pub stagger: bool,
    /// Every robot's rate (Hz).
    pub rate_hz: f64,
    /// Robots per agent process.
    pub robots_per_process: usize,
    /// One row per size.
    pub results: Vec<ScaleRow>,
}

/// `swarm bench scale`.
pub fn run(args: &ScaleOptions) -> Result<(), BenchError> {
    if args.sizes.is_empty() || args.sizes.iter().any(|&n| n == 0 || n > MAX_ROBOTS) {
        return Err(BenchError::BadInput(format!(
            "--sizes: give robot counts between 1 and {MAX_ROBOTS}"
        )));
    }
    if !(args.seconds.is_finite() && args.seconds >= 1.0) {
        return Err(BenchError::BadInput("--seconds must be at least 1".into()));
    }
    if !RATES_HZ.contains(&args.rate) {
        return Err(BenchError::BadInput(format!(
            "--rate {}: give a rate from {} to {} Hz",
            args.rate,
            RATES_HZ.start(),
            RATES_HZ.end()
        )));
    }
    if args.robots_per_process == 0 {
        return Err(BenchError::BadInput("--robots-per-process must be at least 1".into()));
    }
    if !args.deployment.is_empty() {
        return across::run(args);
    }
    if !args.enter.is_empty() {
        return Err(BenchError::BadInput(
            "--enter names the simulated hosts of --deployment; give --deployment FILE".into(),
        ));
    }
    let pid = std::process::id();
    let tmp = std::env::temp_dir().join(format!("swarm-bench-scale-{pid}"));
    std::fs::create_dir_all(&tmp)?;
    let mut results = Vec::new();
    for &n in &args.sizes {
        eprintln!(
            "swarm bench scale: {n} robots at {} Hz, up to {} per process, for {} s ...",
            args.rate, args.robots_per_process, args.seconds
        );
        let row = one(n, args, &tmp, pid);
        if row.is_err() {
            let _ = std::fs::remove_dir_all(&tmp);
        }
        results.push(row?);
    }
    let _ = std::fs::remove_dir_all(&tmp);
    let report = Report {
        machine: Machine::probe(None),
        stagger: args.stagger,
        rate_hz: args.rate,
        robots_per_process: args.robots_per_process,
        results,
    };
    crate::report::publish(&report, args.json.as_deref(), &table(&report))
}

fn one(n: usize, args: &ScaleOptions, tmp: &Path, pid: u32) -> Result<ScaleRow, BenchError> {
    let scenario_path = tmp.join(format!("scale{n}.toml"));
    std::fs::write(&scenario_path, lanes_scenario(n, args.seconds, args.rate))?;
    let scenario =
        Scenario::load(&scenario_path).map_err(|e| BenchError::BadInput(e.to_string()))?;
    let out: PathBuf = match &args.keep {
        Some(dir) => dir.join(format!("scale{n}")),
        None => tmp.join(format!("run{n}")),
    };
    let opts = UpOptions {
        force: true,
        stagger: args.stagger,
        robots_per_process: args.robots_per_process,
        record: !args.no_record,
        ..UpOptions::on_host(scenario_path, out, format!("benchscale{pid}n{n}"))
    };
    let started = Instant::now();
    let dir = up(&scenario, &opts)?;
    let wall_s = started.elapsed().as_secs_f64();
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json"))?)?;
    let agents = summary["agents"].as_array().cloned().unwrap_or_default();
    // Over the horizon: the processes' steady-state share while robots run
    // (setup and shut-down add little CPU but much wall time).
    let pct = |cpu: f64| round2(cpu / scenario.horizon * 100.0);
    let processes = agent_processes(&agents);
    let agent_cpu: Vec<f64> = processes.iter().filter_map(|a| a["cpu_seconds"].as_f64()).collect();
    let m = &summary["messages"];
    let (sent, received, gaps) = (
        m["sent"].as_u64().unwrap_or(0),
        m["received"].as_u64().unwrap_or(0),
        m["gaps"].as_u64().unwrap_or(0),
    );
    Ok(ScaleRow {
        robots: n,
        agent_processes: processes.len(),
        ingest_per_s: round2(received as f64 / scenario.horizon),
        decision_latency: summary["latency"]["agent_to_station"].clone(),
        missed_deadlines: summary["overruns"].as_u64().unwrap_or(0),
        sent,
        received,
        gaps,
        accounted: received + gaps == sent && sent == (n as u64) * scenario.steps(),
        station_cpu_percent: pct(summary["station_cpu_seconds"].as_f64().unwrap_or(f64::NAN)),
        agent_cpu_percent_total: pct(agent_cpu.iter().sum::<f64>()),
        agent_cpu_percent_mean: pct(agent_cpu.iter().sum::<f64>() / agent_cpu.len().max(1) as f64),
        agent_cpu_percent_max: pct(agent_cpu.iter().copied().fold(0.0, f64::max)),
        station_peak_rss_kb: summary["station_peak_rss_kb"].as_u64().unwrap_or(0),
        agent_peak_rss_kb_max: processes
            .iter()
            .filter_map(|a| a["peak_rss_kb"].as_u64())
            .max()
            .unwrap_or(0),
        recorder_cpu_percent: pct(summary["recording"]["cpu_seconds"].as_f64().unwrap_or(f64::NAN)),
        recording_bytes: summary["recording"]["bytes"].as_u64().unwrap_or(0),
        recording_bytes_per_robot_hour: round2(
            summary["recording"]["bytes"].as_f64().unwrap_or(f64::NAN) * 3600.0
                / (n as f64 * scenario.horizon),
        ),
        recording_gaps: summary["recording"]["gaps"].as_u64().unwrap_or(0),
        wall_s: round2(wall_s),
    })
}

/// One statistics entry per agent process: the robots of a fleet share its
/// pid, CPU and RSS, so its first robot's entry stands for it.
fn agent_processes(agents: &[Value]) -> Vec<&Value> {
    let mut seen = std::collections::BTreeSet::new();
    agents.iter().filter(|a| seen.insert(a["pid"].as_u64().unwrap_or(0))).collect()
}

/// The markdown table of `report`.
pub fn table(report: &Report) -> String {
    let mut s = format!(
        "Scale: agents at {} Hz, up to {} robots per process, real time, {} ({} CPUs, {}); CPU % of one core over the horizon\n\n\
         | robots | agent processes | ingest /s | decision p50 µs | p99 µs | missed deadlines | sent | received | gaps | accounted | station CPU % | agents' CPU % total | agent process CPU % mean / max | station RSS MiB | agent process RSS MiB max | recorder CPU % | recording MB per robot-hour | recorder gaps |\n\
         |---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        report.rate_hz,
        report.robots_per_process,
        if report.stagger { "staggered tick phases" } else { "ticks aligned" },
        report.machine.cpus,
        report.machine.cpu_model
    );
    for r in &report.results {
        s.push_str(&format!(
            "| {} | {} | {:.0} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} / {:.2} | {:.1} | {:.1} | {:.2} | {:.1} | {} |\n",
            r.robots,
            r.agent_processes,
            r.ingest_per_s,
            r.decision_latency["p50_us"],
            r.decision_latency["p99_us"],
            r.missed_deadlines,
            r.sent,
            r.received,
            r.gaps,
            if r.accounted { "yes" } else { "NO" },
            r.station_cpu_percent,
            r.agent_cpu_percent_total,
            r.agent_cpu_percent_mean,
            r.agent_cpu_percent_max,
            r.station_peak_rss_kb as f64 / 1024.0,
            r.agent_peak_rss_kb_max as f64 / 1024.0,
            r.recorder_cpu_percent,
            r.recording_bytes_per_robot_hour / 1e6,
            r.recording_gaps,
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_scenarios_are_valid_for_every_size() {
        for n in [1, 8, 64, 256, 1024] {
            let s =
                Scenario::parse(&lanes_scenario(n, 10.0, 100.0), Path::new("scale.toml")).unwrap();
            assert_eq!(s.robot_count(), n);
            assert_eq!(s.steps(), 1000);
        }
        for rate in [*RATES_HZ.start(), 10.0, 30.0, *RATES_HZ.end()] {
            let s = Scenario::parse(&lanes_scenario(8, 10.0, rate), Path::new("scale.toml"));
            assert_eq!(s.unwrap().steps(), (10.0 * rate) as u64, "{rate} Hz");
        }
    }

    #[test]
    fn a_fleets_robots_count_their_process_once() {
        let entry = |robot: u32, pid: u32| serde_json::json!({ "robot": robot, "pid": pid });
        let agents = [entry(1, 10), entry(2, 10), entry(3, 11), entry(4, 12), entry(5, 12)];
        let robots: Vec<u64> =
            agent_processes(&agents).iter().map(|a| a["robot"].as_u64().unwrap()).collect();
        assert_eq!(robots, [1, 3, 4]);
    }
}

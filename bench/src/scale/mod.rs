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
mod setup;
mod window;

use setup::{RATES_HZ, agent_processes};
pub use setup::{ScaleOptions, lanes_scenario};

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

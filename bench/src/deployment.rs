//! `swarm bench deployment`: what a real deployment costs.
//!
//! Runs `swarm up` of the paper scenario (3 robots at 100 Hz, station,
//! operator; speed 1, 30 s, or 10 s with `--quick`) in a private domain and
//! reports, from the finished run folder only (nothing is re-measured here):
//! the agent-to-station one-way latency the station measured from the send
//! stamps (`summary.latency.agent_to_station`, the runtime's event path) and
//! each process's CPU time (`logs/agent-N.json` `cpu_seconds`, summary
//! `station_cpu_seconds`) as % of one core over the run's wall time, plus
//! the total. The operator does not report its CPU time yet and is left
//! out (it sleeps on an event and wakes only for requests). The recorder
//! (on by default in `swarm up`) is one of the processes.
//!
//! `--recorder-rounds N` then asks whether recording costs the deployment
//! anything: N rounds, each one run with the recorder and one without (in
//! alternating order, so neither always runs on a warmer machine), and the
//! median agent-to-station p50 of each side with their ratio (target at
//! most 1.05). Every round is reported: on these machines the event path
//! is bimodal (same-core vs cross-core wake-ups), so single runs differ by
//! more than the effect asked about.
//!
//! `--supervision-rounds N` asks the same of supervision: every role under
//! `--restart on-failure` with the agents keeping their checkpoints (one
//! `pwrite` per publish) against no restart policy and no checkpoints;
//! nothing dies in either run, so what differs is what supervision costs
//! when nothing fails. The total CPU medians are reported beside.
//!
//! The alert path: every run's station measures, for each accepted
//! response, the time from the operator's send stamp to the station's
//! publish of the command it produced (`summary.latency.action_to_command`,
//! one sample per answered alert: one per paper run). That is the
//! arbitration's own cost, reported apart from the robot's wait for its
//! next tick (up to one control period) and from the command's own
//! transport (`summary.latency.command`). `--alert-rounds N` adds N runs
//! at `--speed 10` (no recorder) for more samples; the report gives every
//! sample and their median (target < 200 µs).
//!
//! Guarantees: the run is bounded by `swarm up`'s own guarantees (every
//! child reaped, the domain cleaned); the temporary scenario and run folder
//! are removed unless `--keep DIR` is given.

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;
use serde_json::Value;
use swarm_runtime::Scenario;

use swarm_launcher::up::{UpOptions, up};
use swarm_runtime::deployment::{RestartMode, RoleRestarts};

use crate::error::BenchError;
use crate::machine::Machine;
use crate::stats::round2;

/// Options of `swarm bench deployment`.
#[derive(Debug, Clone)]
pub struct DeploymentOptions {
    /// A 10 s variant of the scenario instead of its 30 s.
    pub quick: bool,
    /// Also write the results as JSON to this file.
    pub json: Option<PathBuf>,
    /// Scenario to deploy (default: the built-in paper scenario).
    pub scenario: Option<PathBuf>,
    /// Keep the run folder here instead of a temporary one.
    pub keep: Option<PathBuf>,
    /// Rounds of recorder on / off runs after the main run (0: none).
    pub recorder_rounds: u32,
    /// Rounds of supervision on / off runs (0: none).
    pub supervision_rounds: u32,
    /// Extra runs at speed 10 for action-to-command samples (0: none).
    pub alert_rounds: u32,
}

/// The built-in scenario (the paper's Section IV).
const PAPER: &str = include_str!("../../deploy/scenarios/paper.toml");
/// The CPU budget of a 3-robot deployment at 100 Hz (% of one core).
pub const TARGET_PERCENT: f64 = 5.0;
/// Largest ratio of the agent-to-station p50 medians, recorder (or
/// supervision) on / off.
pub const RECORDER_TARGET_RATIO: f64 = 1.05;
/// Largest median from an accepted response's send to its command's publish (µs).
pub const ALERT_TARGET_US: f64 = 200.0;

/// CPU use of one process.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessCpu {
    /// `station`, `agent` or `recorder`.
    pub role: &'static str,
    /// Robot id of an agent.
    pub robot: Option<u32>,
    /// CPU time (s).
    pub cpu_seconds: f64,
    /// `cpu_seconds` over the run's wall time (% of one core).
    pub cpu_percent: f64,
}

/// What `swarm bench deployment` reports.
#[derive(Debug, Clone, Serialize)]
pub struct DeploymentResult {
    /// Scenario name.
    pub scenario: String,
    /// Robots.
    pub robots: usize,
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Scenario horizon (s; the run lasts this long plus start-up and shut-down).
    pub horizon_s: f64,
    /// Wall time of the whole `swarm up` (s): the denominator of the percentages.
    pub wall_s: f64,
    /// `summary.latency.agent_to_station` as the station wrote it (µs).
    pub agent_to_station: Value,
    /// `summary.latency.action_to_command` (µs).
    pub action_to_command: Value,
    /// `summary.latency.command`: station publish to robot receipt (µs).
    pub command: Value,
    /// Per process.
    pub processes: Vec<ProcessCpu>,
    /// Sum over `processes` (% of one core).
    pub total_cpu_percent: f64,
    /// The budget (% of one core).
    pub target_percent: f64,
    /// `total_cpu_percent < target_percent`.
    pub meets_target: bool,
}

/// One round of an on/off comparison (`--recorder-rounds`,
/// `--supervision-rounds`): one run with the feature and one without.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PairedRound {
    /// Agent-to-station p50 with the feature on (µs).
    pub on_p50_us: f64,
    /// Agent-to-station p50 with it off (µs).
    pub off_p50_us: f64,
    /// Total CPU of the measured processes with it on (% of one core).
    pub on_cpu_percent: f64,
    /// Total CPU with it off (% of one core).
    pub off_cpu_percent: f64,
    /// Whether the feature-on run went first.
    pub on_first: bool,
}

/// What an on/off comparison found: the medians over its rounds.
#[derive(Debug, Clone, Serialize)]
pub struct PairedCost {
    /// Every round.
    pub rounds: Vec<PairedRound>,
    /// Median of the rounds' p50 with the feature (µs).
    pub median_on_us: f64,
    /// Median of the rounds' p50 without it (µs).
    pub median_off_us: f64,
    /// `median_on_us / median_off_us`.
    pub ratio: f64,
    /// Median total CPU with the feature (% of one core).
    pub median_on_cpu_percent: f64,
    /// Median total CPU without it (% of one core).
    pub median_off_cpu_percent: f64,
    /// The largest latency ratio that counts as no cost.
    pub target_ratio: f64,
    /// `ratio <= target_ratio`.
    pub meets_target: bool,
}

/// What the runs said about the alert path: one sample per answered alert.
#[derive(Debug, Clone, Serialize)]
pub struct AlertPath {
    /// Every run's action-to-command p50 (µs; one sample per paper run).
    pub action_to_command_us: Vec<f64>,
    /// Every run's station-to-robot command p50 (µs).
    pub command_us: Vec<f64>,
    /// Median of `action_to_command_us`.
    pub median_action_to_command_us: f64,
    /// Median of `command_us`.
    pub median_command_us: f64,
    /// [`ALERT_TARGET_US`].
    pub target_us: f64,
    /// `median_action_to_command_us < target_us`.
    pub meets_target: bool,
}

/// The JSON document of `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Where it ran.
    pub machine: Machine,
    /// The result.
    pub deployment: DeploymentResult,
    /// Recorder on vs off, with `--recorder-rounds`.
    pub recorder: Option<PairedCost>,
    /// Supervision on vs off, with `--supervision-rounds`.
    pub supervision: Option<PairedCost>,
    /// The alert path, from every run.
    pub alerts: AlertPath,
}

/// `swarm bench deployment`.
pub fn run(args: &DeploymentOptions) -> Result<(), BenchError> {
    let mut text = match &args.scenario {
        Some(p) => std::fs::read_to_string(p)
            .map_err(|e| BenchError::BadInput(format!("--scenario {}: {e}", p.display())))?,
        None => PAPER.to_string(),
    };
    if args.quick {
        text = text
            .lines()
            .map(|l| if l.trim_start().starts_with("horizon") { "horizon = 10.0" } else { l })
            .collect::<Vec<_>>()
            .join("\n");
    }
    let pid = std::process::id();
    let tmp = std::env::temp_dir().join(format!("swarm-bench-deployment-{pid}"));
    std::fs::create_dir_all(&tmp)?;
    let mut runs = Vec::new();
    let bench = Bench { text: &text, tmp: &tmp, pid };
    let result = bench.deploy(args.keep.clone(), Variant::DEFAULT, 1.0).and_then(|d| {
        runs.push(d.clone());
        let recorder = bench.paired("recorder", args.recorder_rounds, &mut runs, |on| Variant {
            record: on,
            ..Variant::DEFAULT
        })?;
        let supervision =
            bench.paired("supervision", args.supervision_rounds, &mut runs, |on| Variant {
                restarts: on,
                checkpoint: on,
                ..Variant::DEFAULT
            })?;
        for round in 0..args.alert_rounds {
            eprintln!("alert round {}/{}", round + 1, args.alert_rounds);
            let _ = std::fs::remove_dir_all(tmp.join("run"));
            let quiet = Variant { record: false, ..Variant::DEFAULT };
            runs.push(bench.deploy(None, quiet, 10.0)?);
        }
        Ok((d, recorder, supervision))
    });
    let _ = std::fs::remove_dir_all(&tmp);
    let (deployment, recorder, supervision) = result?;
    let alerts = alert_path(&runs);
    let machine = Machine::probe(None);
    let report = Report { machine, deployment, recorder, supervision, alerts };
    crate::report::publish(&report, args.json.as_deref(), &table(&report))
}

/// What one run of the deployment has on or off.
#[derive(Debug, Clone, Copy)]
struct Variant {
    /// The recorder runs (`run.mcap`).
    record: bool,
    /// Every role under `--restart on-failure` (the watch that reaps the
    /// children runs either way).
    restarts: bool,
    /// The agents keep their checkpoint (one `pwrite` per publish).
    checkpoint: bool,
}

impl Variant {
    /// What `swarm up` does by default: recording, checkpoints, no restarts.
    const DEFAULT: Variant = Variant { record: true, restarts: false, checkpoint: true };
}

/// The runs of one benchmark: its scenario text and temporary folder.
struct Bench<'a> {
    text: &'a str,
    tmp: &'a std::path::Path,
    pid: u32,
}

impl Bench<'_> {
    /// `rounds` rounds of one run with `feature` on and one with it off
    /// (`variant(on)`), in alternating order; `None` for no rounds.
    fn paired(
        &self,
        feature: &str,
        rounds: u32,
        runs: &mut Vec<DeploymentResult>,
        variant: impl Fn(bool) -> Variant,
    ) -> Result<Option<PairedCost>, BenchError> {
        if rounds == 0 {
            return Ok(None);
        }
        let mut all = Vec::new();
        for round in 0..rounds {
            let on_first = round % 2 == 0;
            let (mut p50, mut cpu) = ([0.0; 2], [0.0; 2]);
            for on in if on_first { [true, false] } else { [false, true] } {
                eprintln!("{feature} round {}/{rounds}: {feature} {}", round + 1, on_off(on));
                // Each run writes the temporary run folder anew.
                let _ = std::fs::remove_dir_all(self.tmp.join("run"));
                let run = self.deploy(None, variant(on), 1.0)?;
                p50[usize::from(!on)] = run.agent_to_station["p50_us"].as_f64().unwrap_or(f64::NAN);
                cpu[usize::from(!on)] = run.total_cpu_percent;
                runs.push(run);
            }
            all.push(PairedRound {
                on_p50_us: p50[0],
                off_p50_us: p50[1],
                on_cpu_percent: cpu[0],
                off_cpu_percent: cpu[1],
                on_first,
            });
        }
        let median = |f: fn(&PairedRound) -> f64| crate::stats::median(all.iter().map(f).collect());
        let (median_on_us, median_off_us) = (median(|r| r.on_p50_us), median(|r| r.off_p50_us));
        let ratio = crate::stats::ratio(median_on_us, median_off_us).unwrap_or(f64::NAN);
        Ok(Some(PairedCost {
            median_on_cpu_percent: median(|r| r.on_cpu_percent),
            median_off_cpu_percent: median(|r| r.off_cpu_percent),
            rounds: all,
            median_on_us,
            median_off_us,
            ratio,
            target_ratio: RECORDER_TARGET_RATIO,
            meets_target: ratio <= RECORDER_TARGET_RATIO,
        }))
    }

    /// One `swarm up` of the scenario at `speed` as `variant` says.
    fn deploy(
        &self,
        keep: Option<PathBuf>,
        variant: Variant,
        speed: f64,
    ) -> Result<DeploymentResult, BenchError> {
        let scenario_path = self.tmp.join("scenario.toml");
        std::fs::write(&scenario_path, self.text)?;
        let scenario =
            Scenario::load(&scenario_path).map_err(|e| BenchError::BadInput(e.to_string()))?;
        let out: PathBuf = keep.unwrap_or_else(|| self.tmp.join("run"));
        let mut opts = UpOptions::on_host(scenario_path, out, format!("benchdep{}", self.pid));
        opts.record = variant.record;
        opts.speed = speed;
        if variant.restarts {
            opts.restart.modes = RoleRestarts::all(RestartMode::OnFailure);
        }
        if !variant.checkpoint {
            let robots = 1..=scenario.robot_count() as u32;
            opts.agent_extra = robots.map(|id| (id, vec!["--no-checkpoint".to_owned()])).collect();
        }
        let started = Instant::now();
        let dir = up(&scenario, &opts)?;
        let wall_s = started.elapsed().as_secs_f64();
        let summary: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json"))?)?;
        let pct = |cpu: f64| round2(cpu / wall_s * 100.0);
        let mut processes = Vec::new();
        let station = summary["station_cpu_seconds"].as_f64().ok_or_else(|| {
            BenchError::Protocol("summary.json has no station_cpu_seconds".into())
        })?;
        processes.push(ProcessCpu {
            role: "station",
            robot: None,
            cpu_seconds: station,
            cpu_percent: pct(station),
        });
        for id in 1..=scenario.robot_count() as u32 {
            let file = dir.join("logs").join(format!("agent-{id}.json"));
            let stats: Value = serde_json::from_str(&std::fs::read_to_string(&file)?)?;
            let cpu = stats["cpu_seconds"].as_f64().ok_or_else(|| {
                BenchError::Protocol(format!("{} has no cpu_seconds", file.display()))
            })?;
            processes.push(ProcessCpu {
                role: "agent",
                robot: Some(id),
                cpu_seconds: cpu,
                cpu_percent: pct(cpu),
            });
        }
        if variant.record {
            let cpu = summary["recording"]["cpu_seconds"].as_f64().ok_or_else(|| {
                BenchError::Protocol("summary.json has no recording.cpu_seconds".into())
            })?;
            processes.push(ProcessCpu {
                role: "recorder",
                robot: None,
                cpu_seconds: cpu,
                cpu_percent: pct(cpu),
            });
        }
        let total = round2(processes.iter().map(|p| p.cpu_seconds).sum::<f64>() / wall_s * 100.0);
        Ok(DeploymentResult {
            scenario: scenario.name.clone(),
            robots: scenario.robot_count(),
            rate_hz: round2(1.0 / scenario.dt),
            horizon_s: scenario.horizon,
            wall_s: round2(wall_s),
            agent_to_station: summary["latency"]["agent_to_station"].clone(),
            action_to_command: summary["latency"]["action_to_command"].clone(),
            command: summary["latency"]["command"].clone(),
            processes,
            total_cpu_percent: total,
            target_percent: TARGET_PERCENT,
            meets_target: total < TARGET_PERCENT,
        })
    }
}

/// The alert path over `runs` (runs without an answered alert add nothing).
fn alert_path(runs: &[DeploymentResult]) -> AlertPath {
    let p50s = |pick: fn(&DeploymentResult) -> &Value| -> Vec<f64> {
        runs.iter()
            .filter(|r| r.action_to_command["samples"].as_u64().unwrap_or(0) > 0)
            .filter_map(|r| pick(r)["p50_us"].as_f64())
            .collect()
    };
    let action_to_command_us = p50s(|r| &r.action_to_command);
    let command_us = p50s(|r| &r.command);
    let median_action_to_command_us = crate::stats::median(action_to_command_us.clone());
    let median_command_us = crate::stats::median(command_us.clone());
    AlertPath {
        action_to_command_us,
        command_us,
        median_action_to_command_us,
        median_command_us,
        target_us: ALERT_TARGET_US,
        meets_target: median_action_to_command_us < ALERT_TARGET_US,
    }
}

fn on_off(on: bool) -> &'static str {
    if on { "on" } else { "off" }
}

/// The markdown tables of `report`.
pub fn table(report: &Report) -> String {
    let d = &report.deployment;
    let lat = &d.agent_to_station;
    let mut s = format!(
        "Deployment `{}`: {} robots at {} Hz, horizon {} s, wall {:.2} s ({} CPUs, {})\n\n",
        d.scenario,
        d.robots,
        d.rate_hz,
        d.horizon_s,
        d.wall_s,
        report.machine.cpus,
        report.machine.cpu_model
    );
    s.push_str("| latency | samples | p50 µs | p99 µs | max µs |\n|---|---:|---:|---:|---:|\n");
    s.push_str(&format!(
        "| agent -> station (event path) | {} | {} | {} | {} |\n\n",
        lat["samples"], lat["p50_us"], lat["p99_us"], lat["max_us"]
    ));
    s.push_str("| process | CPU s | % of one core |\n|---|---:|---:|\n");
    for p in &d.processes {
        let name = p.robot.map_or_else(|| p.role.to_string(), |r| format!("{} {r}", p.role));
        s.push_str(&format!("| {name} | {:.3} | {:.2} |\n", p.cpu_seconds, p.cpu_percent));
    }
    s.push_str(&format!(
        "| **total** (operator not measured) | {:.3} | **{:.2}** (target < {:.1}: {}) |\n",
        d.processes.iter().map(|p| p.cpu_seconds).sum::<f64>(),
        d.total_cpu_percent,
        d.target_percent,
        if d.meets_target { "met" } else { "missed" }
    ));
    if let Some(r) = &report.recorder {
        s.push_str(&paired_table("recorder", r));
    }
    if let Some(r) = &report.supervision {
        s.push_str(&paired_table("supervision (restarts + checkpoints)", r));
    }
    s.push_str(&alert_table(&report.alerts));
    s
}

/// The alert path's samples and medians.
fn alert_table(a: &AlertPath) -> String {
    let list = |v: &[f64]| v.iter().map(|x| format!("{x:.0}")).collect::<Vec<_>>().join(", ");
    format!(
        "\n| alert path ({} answered alerts) | median µs | samples µs |\n|---|---:|---|\n\
         | operator action send -> station command publish | **{:.0}** | {} |\n\
         | station command publish -> robot receipt | {:.0} | {} |\n\n\
         Action to command: median {:.0} µs (target < {:.0} µs: {}); the robot then applies it at \
         its next control step (up to one period later).\n",
        a.action_to_command_us.len(),
        a.median_action_to_command_us,
        list(&a.action_to_command_us),
        a.median_command_us,
        list(&a.command_us),
        a.median_action_to_command_us,
        a.target_us,
        if a.meets_target { "met" } else { "missed" }
    )
}

/// The rounds of an on/off comparison and their medians.
fn paired_table(feature: &str, r: &PairedCost) -> String {
    let mut s = format!(
        "\n| round | first | agent -> station p50 µs, {feature} on | off | CPU % on | off \
         |\n|---:|---|---:|---:|---:|---:|\n"
    );
    for (i, round) in r.rounds.iter().enumerate() {
        s.push_str(&format!(
            "| {} | {} | {:.1} | {:.1} | {:.2} | {:.2} |\n",
            i + 1,
            on_off(round.on_first),
            round.on_p50_us,
            round.off_p50_us,
            round.on_cpu_percent,
            round.off_cpu_percent
        ));
    }
    s.push_str(&format!(
        "| **median** | | **{:.1}** | **{:.1}** | **{:.2}** | **{:.2}** |\n\n{feature} on / off: \
         {:.2}x latency (target <= {:.2}x: {})\n",
        r.median_on_us,
        r.median_off_us,
        r.median_on_cpu_percent,
        r.median_off_cpu_percent,
        r.ratio,
        r.target_ratio,
        if r.meets_target { "met" } else { "missed" }
    ));
    s
}

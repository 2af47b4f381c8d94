//! `summary.json`: the machine-readable result of a run (schema version 1).
//!
//! Times are sim seconds, distances metres, robot ids 1-based. A field that
//! has no value (a goal never reached, an episode still open) is `null`,
//! never a sentinel number.

use serde::Serialize;
use swarm_runtime::Scenario;
use swarm_runtime::latency::LatencySummary;
use swarm_station::DropCounts;
use swarm_station::episode::EpisodeOutcome;
use swarm_station::threshold::ThresholdSolution;

use crate::lockstep::SimConfig;
use crate::record::{CommandCounts, RunOutcome, TriggerTimes};

/// Schema version of `summary.json`.
pub const SCHEMA_VERSION: u32 = 1;

/// What the station's predictive wake counted over a run.
#[derive(Debug, Clone, Serialize)]
pub struct WakeSummary {
    /// Samples the station took.
    pub samples: u64,
    /// Of them, found by a spin in their window.
    pub hits: u64,
    /// `hits / samples`; `null` without samples.
    pub hit_rate: Option<f64>,
    /// Robot windows that closed without their sample (the event took it).
    pub misses: u64,
    /// Robot windows spun in.
    pub windows: u64,
    /// Their mean width from the wake-up (the window's opening less the
    /// lead) to the close (µs); `null` without windows.
    pub window_us: Option<f64>,
    /// How early the station woke for a window (µs): its sleeps' lateness.
    pub lead_us: f64,
}

/// The whole summary.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Schema version.
    pub schema_version: u32,
    /// Scenario name.
    pub scenario: String,
    /// `sim` (lockstep) or `up` (multi-process).
    pub mode: &'static str,
    /// Run seed.
    pub seed: u64,
    /// Control period (s).
    pub dt: f64,
    /// Horizon (s).
    pub horizon: f64,
    /// Trigger that drove the episodes.
    pub trigger: &'static str,
    /// The HDDM threshold design.
    pub hddm: ThresholdSolution,
    /// Per robot.
    pub robots: Vec<RobotSummary>,
    /// Robot state messages.
    pub messages: Messages,
    /// Commands the station sent and what the robots did with them.
    pub commands: CommandCounts,
    /// Every alert: who answered, after how long (time to claim, time to
    /// respond, in the run's seconds), and how it ended.
    pub alerts: Vec<swarm_station::alerts::AlertRecord>,
    /// Latency from the messages' send stamps (multi-process runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latency: Option<Latency>,
    /// CPU time of the station process (s; multi-process runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub station_cpu_seconds: Option<f64>,
    /// Peak resident set size of the station process (KiB; multi-process runs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub station_peak_rss_kb: Option<u64>,
    /// The run's recording (`run.mcap`), if it was recorded.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<swarm_recording::RecordingSummary>,
    /// The live station's predictive wake (`swarm station --wake
    /// predictive`); absent in the event mode and in `swarm sim`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wake: Option<WakeSummary>,
}

/// One-way latencies of a multi-process run, from send stamps on one clock.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Latency {
    /// Robot state publish to station receipt.
    pub agent_to_station: LatencySummary,
    /// Robot state publish to another robot's receipt.
    pub agent_to_agent: LatencySummary,
    /// Station command publish to robot receipt.
    pub command: LatencySummary,
    /// An accepted response's send (the operator's stamp) to the publish of
    /// its command (the station's stamp): the arbitration's own cost,
    /// apart from the robot's tick wait.
    pub action_to_command: LatencySummary,
}

/// One robot's results.
#[derive(Debug, Clone, Serialize)]
pub struct RobotSummary {
    /// Robot id, 1-based.
    pub id: u32,
    /// The HDDM threshold (m), whatever the trigger.
    pub threshold: f64,
    /// Intervention episodes.
    pub episodes: Vec<EpisodeSummary>,
    /// When the goal was first within tolerance.
    pub goal_reached_at: Option<f64>,
    /// Closest approach to an obstacle centre (m); null without obstacles.
    pub min_obstacle_distance: Option<f64>,
    /// Same, outside human tasks (m).
    pub min_obstacle_distance_autonomous: Option<f64>,
    /// Closest approach to another robot outside human tasks (m); null with one robot.
    pub min_robot_distance_autonomous: Option<f64>,
    /// Largest decision information (m).
    pub max_decision_info: f64,
    /// Largest distance beside its preset path outside human tasks, as the
    /// station saw it (m; the decisions' `sideways_offset`); null if it
    /// never ran on its own.
    pub max_sideways_offset: Option<f64>,
    /// When each rule started firing, whichever drove the episodes.
    pub trigger_times: TriggerTimes,
    /// Its state samples: the station's counts (and, from `swarm up`, the
    /// agent's own `sent` and the `lost` = sent - received).
    pub messages: RobotMessages,
}

/// One robot's state samples as the station counted them.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RobotMessages {
    /// Accepted by the station.
    pub received: u64,
    /// Never seen by the station (its sequence gaps).
    pub gaps: u64,
}

/// One episode.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeSummary {
    /// Request raised (s).
    pub on: f64,
    /// Human task started (s).
    pub applied_at: Option<f64>,
    /// Request to human task, `applied_at - on` (s): the command's latency in sim time.
    pub command_latency: Option<f64>,
    /// Episode closed (s).
    pub off: Option<f64>,
    /// How it ended.
    pub outcome: EpisodeOutcome,
    /// Decision information at the crossing (m).
    pub decision_info: f64,
}

/// Message counters of robot states.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Messages {
    /// Published by robots.
    pub sent: u64,
    /// Accepted by the station.
    pub received: u64,
    /// Never seen by the station (sequence gaps).
    pub gaps: u64,
    /// Dropped by the station's checks, all reasons.
    pub dropped: u64,
    /// The same, per reason.
    pub dropped_by: DropCounts,
}

/// `None` for the infinite distance of "never near anything".
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

impl Summary {
    /// The summary of a run in `mode` (`sim` or `up`).
    pub fn new(
        scenario: &Scenario,
        mode: &'static str,
        config: SimConfig,
        outcome: &RunOutcome,
    ) -> Self {
        let r = outcome.received;
        Self {
            schema_version: SCHEMA_VERSION,
            scenario: scenario.name.clone(),
            mode,
            seed: config.seed,
            dt: scenario.dt,
            horizon: scenario.horizon,
            trigger: config.trigger.name(),
            hddm: outcome.threshold,
            alerts: outcome.alerts.clone(),
            robots: outcome
                .robots
                .iter()
                .map(|rr| RobotSummary {
                    id: rr.id,
                    threshold: outcome.threshold.threshold,
                    episodes: rr
                        .episodes
                        .iter()
                        .map(|e| EpisodeSummary {
                            on: e.on,
                            applied_at: e.applied_at,
                            command_latency: e.applied_at.map(|a| a - e.on),
                            off: e.off,
                            outcome: e.outcome,
                            decision_info: e.decision_info,
                        })
                        .collect(),
                    goal_reached_at: rr.goal_reached_at,
                    min_obstacle_distance: finite(rr.closest.obstacle),
                    min_obstacle_distance_autonomous: finite(rr.closest.obstacle_autonomous),
                    min_robot_distance_autonomous: finite(rr.closest.robot_autonomous),
                    max_decision_info: rr.max_decision_info,
                    max_sideways_offset: finite(rr.max_sideways_offset),
                    trigger_times: rr.trigger_times.clone(),
                    messages: RobotMessages { received: rr.received, gaps: rr.gaps },
                })
                .collect(),
            messages: Messages {
                sent: outcome.sent,
                received: r.received,
                gaps: r.gaps,
                dropped: r.dropped.total(),
                dropped_by: r.dropped,
            },
            commands: outcome.commands,
            latency: None,
            station_cpu_seconds: None,
            station_peak_rss_kb: None,
            recording: None,
            wake: None,
        }
    }
}

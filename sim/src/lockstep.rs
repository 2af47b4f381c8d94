//! `swarm sim`: every robot, the station and the operator in lockstep in one
//! process.
//!
//! Deterministic for a seed: the same scenario, seed and trigger give the same
//! trajectory bit for bit. This is the oracle that multi-process runs are
//! checked against and the engine of Monte-Carlo studies. One tick at sim
//! time `t = k dt`:
//! 1. commands decided at the previous tick reach their robots;
//! 2. every robot measures the others' positions at `t` and steps, publishing
//!    its state sample of `t`;
//! 3. the station ingests the samples and raises or withdraws requests;
//! 4. the operator answers the requests that are due (reaction delay).
//!
//! So a request raised at `t` with no reaction delay is applied at `t + dt`,
//! as it would be over a bus. After setup a tick allocates only when an event
//! (a request, a command) happens.

use std::sync::Arc;

use nalgebra::Vector2;
use swarm_agents::{CommandOutcome, Robot};
use swarm_operator::ScriptedPolicy;
use swarm_runtime::msg::{CommandAction, InterventionCommand, InterventionRequest, RobotState};
use swarm_runtime::scenario::Scenario;
use swarm_station::episode::InterventionEpisode;
use swarm_station::threshold::ThresholdError;
use swarm_station::{MessageCounts, Station, TriggerKind};

use crate::observe::RunObserver;
use crate::trace::{EpisodeSpan, TraceRow};

/// How to run a simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimConfig {
    /// Run seed: wind and decision noise.
    pub seed: u64,
    /// Rule that raises requests.
    pub trigger: TriggerKind,
}

/// A line of `events.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct EventRow {
    /// Sim time (s).
    pub t: f64,
    /// Robot id, 1-based.
    pub robot: u32,
    /// Event kind, e.g. `request`, `applied`, `episode_closed`.
    pub kind: &'static str,
    /// Details for people.
    pub detail: String,
}

/// Receives a run tick by tick.
pub trait Recorder {
    /// The rows and events of one tick.
    fn tick(&mut self, rows: &[TraceRow], events: &[EventRow]) -> std::io::Result<()>;
}

/// A recorder that keeps nothing (benchmarks, studies).
#[derive(Debug, Default)]
pub struct Discard;

impl Recorder for Discard {
    fn tick(&mut self, _: &[TraceRow], _: &[EventRow]) -> std::io::Result<()> {
        Ok(())
    }
}

/// Per-robot results of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotResult {
    /// Robot id, 1-based.
    pub id: u32,
    /// Episodes, oldest first.
    pub episodes: Vec<InterventionEpisode>,
    /// When the goal was first within tolerance.
    pub goal_reached_at: Option<f64>,
    /// Closest approach to any obstacle centre (m).
    pub min_obstacle_distance: f64,
    /// Closest approach to any obstacle centre outside human tasks (m).
    pub min_obstacle_distance_autonomous: f64,
    /// Closest approach to another robot outside human tasks (m).
    pub min_robot_distance_autonomous: f64,
    /// Largest decision information (m).
    pub max_decision_info: f64,
    /// When the HDDM rule started firing.
    pub hddm_firings: Vec<f64>,
    /// When the baseline rule started firing.
    pub baseline_firings: Vec<f64>,
}

/// Command counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct CommandCounts {
    /// Commands the operator sent.
    pub sent: u64,
    /// Commands a robot applied.
    pub applied: u64,
    /// Re-sends a robot recognised and ignored.
    pub duplicate: u64,
    /// Commands a robot refused.
    pub rejected: u64,
}

/// Everything a run produced besides the per-tick record.
#[derive(Debug, Clone)]
pub struct SimOutcome {
    /// The HDDM threshold used (m), whatever the trigger.
    pub threshold: swarm_station::threshold::ThresholdSolution,
    /// Per-robot results, robot 1 first.
    pub robots: Vec<RobotResult>,
    /// States published by robots.
    pub sent: u64,
    /// What the station received.
    pub received: MessageCounts,
    /// Commands.
    pub commands: CommandCounts,
}

impl SimOutcome {
    /// All episodes as spans, for plots.
    pub fn episode_spans(&self) -> Vec<EpisodeSpan> {
        self.robots
            .iter()
            .flat_map(|r| {
                r.episodes.iter().map(|e| EpisodeSpan {
                    robot: r.id,
                    on: e.on,
                    applied_at: e.applied_at,
                    off: e.off,
                })
            })
            .collect()
    }
}

/// Why a simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The HDDM threshold cannot be designed from the scenario's parameters.
    #[error("the scenario's [hddm] parameters give no threshold: {0}")]
    Threshold(#[from] ThresholdError),
    /// The recorder failed.
    #[error("writing the run failed: {0}")]
    Record(#[from] std::io::Error),
}

/// Runs `scenario` to its horizon; `progress` gets the fraction done.
pub fn simulate(
    scenario: Arc<Scenario>,
    config: SimConfig,
    recorder: &mut dyn Recorder,
    progress: &mut dyn FnMut(f64),
) -> Result<SimOutcome, SimError> {
    let n = scenario.robot_count();
    let mut observer =
        RunObserver::new(&scenario, Station::new(&scenario, config.trigger, config.seed)?);
    let mut robots: Vec<Robot> = (1..=n as u32)
        .map(|id| {
            Robot::new(scenario.clone(), id, config.seed).expect("ids come from the scenario")
        })
        .collect();
    let mut policy = ScriptedPolicy::new(&scenario);

    let mut positions: Vec<Vector2<f64>> = Vec::with_capacity(n);
    let mut peers: Vec<Vector2<f64>> = Vec::with_capacity(n);
    let mut states: Vec<RobotState> = Vec::with_capacity(n);
    let mut rows: Vec<TraceRow> = Vec::with_capacity(n);
    let mut events: Vec<EventRow> = Vec::new();
    let mut requests: Vec<InterventionRequest> = Vec::new();
    let mut commands: Vec<InterventionCommand> = Vec::new();
    let mut counts = CommandCounts::default();
    let mut sent = 0u64;

    let steps = scenario.steps();
    for k in 0..steps {
        let t = k as f64 * scenario.dt;
        rows.clear();
        events.clear();

        for cmd in commands.drain(..) {
            let outcome = robots[cmd.header.robot as usize - 1].handle_command(&cmd);
            events.push(command_event(t, &cmd, &outcome, &mut counts));
        }

        positions.clear();
        positions.extend(robots.iter().map(Robot::position));
        states.clear();
        for (i, robot) in robots.iter_mut().enumerate() {
            peers.clear();
            peers.extend(positions.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, p)| *p));
            states.push(robot.step(t, &peers));
            sent += 1;
        }

        for state in &states {
            requests.clear();
            observer
                .observe(state, &mut rows, &mut events, &mut requests)
                .expect("lockstep samples are valid and in order");
            for req in &requests {
                policy.on_request(req);
            }
        }

        let before = commands.len();
        policy.poll(t, &mut commands);
        for cmd in &commands[before..] {
            counts.sent += 1;
            events.push(EventRow {
                t,
                robot: cmd.header.robot,
                kind: "command_sent",
                detail: describe_command(cmd),
            });
        }

        recorder.tick(&rows, &events)?;
        if k % 100 == 0 {
            progress(k as f64 / steps as f64);
        }
    }
    progress(1.0);
    Ok(observer.outcome(sent, counts))
}

/// The event of a robot's handling of a command; counts it.
pub fn command_event(
    t: f64,
    cmd: &InterventionCommand,
    outcome: &CommandOutcome,
    counts: &mut CommandCounts,
) -> EventRow {
    let (kind, detail) = match outcome {
        CommandOutcome::Applied => {
            counts.applied += 1;
            ("command_received", describe_command(cmd))
        }
        CommandOutcome::Duplicate => {
            counts.duplicate += 1;
            ("command_duplicate", format!("command {}", cmd.command_id))
        }
        CommandOutcome::Rejected(why) => {
            counts.rejected += 1;
            ("command_rejected", format!("command {}: {why}", cmd.command_id))
        }
    };
    EventRow { t, robot: cmd.header.robot, kind, detail }
}

/// One line describing a command, for events and logs.
pub fn describe_command(cmd: &InterventionCommand) -> String {
    match cmd.action {
        CommandAction::Intervene => format!(
            "command {} episode {}: intervene to ({}, {}) gain {} eps {}",
            cmd.command_id, cmd.episode, cmd.waypoint[0], cmd.waypoint[1], cmd.gain, cmd.eps
        ),
        CommandAction::Supervise => {
            format!("command {} episode {}: supervise", cmd.command_id, cmd.episode)
        }
        CommandAction::Cancel => {
            format!("command {} episode {}: cancel", cmd.command_id, cmd.episode)
        }
    }
}

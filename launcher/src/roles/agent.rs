//! `swarm agent`: one robot as its own process.
//!
//! The agent steps its [`Robot`] in real time at `dt / speed` on the common
//! start instant. It never waits for the station or the operator (the
//! paper's Assumption 1): each tick drains its command subscriber and its
//! peers' state subscribers once, steps, publishes its state in place in
//! shared memory and wakes the station. A late agent runs the missed steps
//! back to back and counts them as overruns, so its trajectory stays that of
//! the lockstep simulation. Every command is acknowledged (applied,
//! duplicate or rejected with the reason).

use std::path::PathBuf;
use std::sync::Arc;

use hdrhistogram::Histogram;
use nalgebra::Vector2;
use serde::Serialize;
use swarm_agents::{CommandOutcome, Robot};
use swarm_runtime::Scenario;
use swarm_runtime::bus::Bus;
use swarm_runtime::clock::{SimClock, now_ns};
use swarm_runtime::msg::{AckOutcome, CommandAck, Header, InterventionCommand, RobotState};
use swarm_runtime::topic::Topic;

use super::{RoleError, bus_config, write_histogram};
use swarm_sim::lockstep::describe_command;

/// How to run one agent.
#[derive(Debug, Clone)]
pub struct AgentOptions {
    /// Robot id, 1-based.
    pub robot: u32,
    /// Deployment domain.
    pub domain: String,
    /// Common start instant (ns since the epoch).
    pub start_ns: u64,
    /// Real-time speed-up.
    pub speed: f64,
    /// Run seed (wind).
    pub seed: u64,
    /// Where to write the agent's statistics at exit (JSON; a `.hgrm` latency histogram beside it).
    pub stats: Option<PathBuf>,
    /// Test hook: ignore the first N commands received (to prove re-sending).
    pub drop_first_commands: u32,
    /// Tick at phase (robot - 1) / robots of the period instead of all together.
    pub stagger: bool,
}

/// What an agent reports at exit.
#[derive(Debug, Clone, Default, Serialize)]
pub struct AgentStats {
    /// Robot id.
    pub robot: u32,
    /// State samples published.
    pub published: u64,
    /// Steps that started later than one period after their deadline.
    pub overruns: u64,
    /// Largest lateness of a step (ms).
    pub max_late_ms: f64,
    /// Commands applied / duplicates / rejected / ignored by the test hook.
    pub commands_applied: u64,
    /// Re-sent commands recognised.
    pub commands_duplicate: u64,
    /// Commands refused.
    pub commands_rejected: u64,
    /// Commands dropped on purpose (test hook).
    pub commands_dropped: u64,
    /// Peer samples received.
    pub peer_samples: u64,
    /// CPU time of the process (s).
    pub cpu_seconds: f64,
    /// Peak resident set size (KiB).
    pub peak_rss_kb: u64,
    /// When the goal was reached (sim s).
    pub goal_reached_at: Option<f64>,
}

/// Runs one agent to the scenario's horizon. Returns its statistics.
pub fn run_agent(scenario: Arc<Scenario>, opts: &AgentOptions) -> Result<AgentStats, RoleError> {
    let id = opts.robot;
    let mut robot = Robot::new(scenario.clone(), id, opts.seed)
        .map_err(|e| RoleError::BadInput(e.to_string()))?;
    let n = scenario.robot_count() as u32;
    let bus = Bus::open(&bus_config(&scenario, &opts.domain), &format!("agent-{id}"))?;
    let state_pub = bus.publisher::<RobotState>(&Topic::RobotState(id))?;
    let command_sub = bus.subscriber::<InterventionCommand>(&Topic::Command(id))?;
    let ack_pub = bus.publisher::<CommandAck>(&Topic::CommandAck(id))?;
    let wake_station = bus.notifier(&Topic::StationWake)?;
    // Peers' states matter only for inter-robot avoidance; without it a robot
    // need not hold n-1 connections.
    let peer_ids: Vec<u32> = if scenario.inter_robot.is_some() {
        (1..=n).filter(|&j| j != id).collect()
    } else {
        Vec::new()
    };
    let peer_subs = peer_ids
        .iter()
        .map(|&j| bus.subscriber::<RobotState>(&Topic::RobotState(j)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut peer_positions: Vec<Option<Vector2<f64>>> = vec![None; peer_ids.len()];
    let mut peers: Vec<Vector2<f64>> = Vec::with_capacity(peer_ids.len());
    let mut latency = Histogram::<u64>::new_with_bounds(1, 60_000_000, 3).expect("valid bounds");
    let mut commands: Vec<InterventionCommand> = Vec::with_capacity(4);

    // Staggered robots hand the station their samples one after another:
    // lower latency per sample, but a wake-up per sample instead of per tick.
    let period_ns = SimClock::new(0, scenario.dt, opts.speed).period().as_nanos() as u64;
    let phase_ns = if opts.stagger { period_ns * u64::from(id - 1) / u64::from(n) } else { 0 };
    let clock = SimClock::new(opts.start_ns + phase_ns, scenario.dt, opts.speed);
    let mut stats = AgentStats { robot: id, ..AgentStats::default() };
    tracing::info!(robot = id, start_ns = opts.start_ns, speed = opts.speed, "agent ready");

    for k in 0..scenario.steps() {
        let deadline = clock.deadline_ns(k);
        let now = now_ns();
        if now < deadline {
            if bus.wait(std::time::Duration::from_nanos(deadline - now)).is_err() {
                tracing::info!(robot = id, step = k, "termination requested");
                return Err(RoleError::Terminated);
            }
        } else if now - deadline > period_ns {
            stats.overruns += 1;
            stats.max_late_ms = stats.max_late_ms.max((now - deadline) as f64 * 1e-6);
        }
        let t = k as f64 * scenario.dt;

        commands.clear();
        command_sub.drain(|c| commands.push(*c))?;
        for cmd in &commands {
            if stats.commands_dropped < u64::from(opts.drop_first_commands) {
                stats.commands_dropped += 1;
                tracing::warn!(robot = id, command = cmd.command_id, "test hook: command dropped");
                continue;
            }
            let received_ns = now_ns();
            let outcome = robot.handle_command(cmd);
            let (kind, reason) = match &outcome {
                CommandOutcome::Applied => {
                    stats.commands_applied += 1;
                    tracing::info!(robot = id, t, "applied {}", describe_command(cmd));
                    (AckOutcome::Applied, String::new())
                }
                CommandOutcome::Duplicate => {
                    stats.commands_duplicate += 1;
                    (AckOutcome::Duplicate, String::new())
                }
                CommandOutcome::Rejected(why) => {
                    stats.commands_rejected += 1;
                    tracing::warn!(robot = id, t, command = cmd.command_id, "rejected: {why}");
                    (AckOutcome::Rejected, why.clone())
                }
            };
            let ack = CommandAck::new(
                Header { robot: id, seq: 0, t, sent_ns: now_ns() },
                cmd,
                kind,
                received_ns,
                &reason,
            );
            ack_pub.publish(&ack)?;
        }

        for (i, sub) in peer_subs.iter().enumerate() {
            sub.drain(|s| {
                peer_positions[i] = Some(Vector2::from(s.position));
                if s.header.sent_ns > 0 {
                    let _ =
                        latency.record((now_ns().saturating_sub(s.header.sent_ns) / 1000).max(1));
                }
                stats.peer_samples += 1;
            })?;
        }
        peers.clear();
        peers.extend(peer_positions.iter().flatten().copied());

        let mut state = robot.step(t, &peers);
        state.header.sent_ns = now_ns();
        state_pub.publish(&state)?;
        wake_station.notify()?;
        stats.published += 1;
    }
    stats.goal_reached_at = robot.goal_reached_at();
    stats.cpu_seconds = super::cpu_seconds();
    stats.peak_rss_kb = super::peak_rss_kb();
    if let Some(path) = &opts.stats {
        super::write_stats(path, &stats)?;
        write_histogram(&path.with_extension("hgrm"), &latency)?;
    }
    tracing::info!(
        robot = id,
        published = stats.published,
        overruns = stats.overruns,
        "agent done"
    );
    Ok(stats)
}

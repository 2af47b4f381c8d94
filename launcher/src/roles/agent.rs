//! `swarm agent`: one robot as its own process.
//!
//! The agent steps its [`Robot`] in real time at `dt / speed` on the common
//! start instant. It never waits for the station or the operator (the
//! paper's Assumption 1). Each tick runs the same steps in the same order:
//! wait for the step's deadline, apply the commands received (draining the
//! command subscriber once), read the peers' states (draining each peer's
//! subscriber once), then step, publish the state in place in shared memory
//! and wake the station. A late agent runs the missed steps back to back and
//! counts them as overruns, so its trajectory stays that of the lockstep
//! simulation. Every command is acknowledged (applied, duplicate or rejected
//! with the reason). A peer's sample is used only if its header names the
//! robot of its topic and its position is finite and within the arena's
//! margin; any other is dropped and counted (`peer_samples_dropped`). Under
//! a launcher, commands and peers' states are taken only from the writers
//! it recorded (see `swarm_runtime::records`); any other writer's are
//! dropped and counted (`commands_foreign`, `peer_samples_foreign`).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use nalgebra::Vector2;
use serde::Serialize;
use swarm_agents::{CommandOutcome, Robot};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig, Notifier, Publisher, Subscriber};
use swarm_runtime::clock::{SimClock, now_ns};
use swarm_runtime::json::write_json;
use swarm_runtime::latency::LatencyHistogram;
use swarm_runtime::msg::{AckOutcome, CommandAck, Header, InterventionCommand, RobotState};
use swarm_runtime::records::{DeploymentWriters, Written};
use swarm_runtime::topic::Topic;

use super::checkpoint::{self, Checkpoint, CheckpointFile};
use super::{RoleError, RunContext};

/// How to run one agent.
#[derive(Debug, Clone)]
pub struct AgentOptions {
    /// Robot id, 1-based.
    pub robot: u32,
    /// Bus domain and common clock.
    pub run: RunContext,
    /// Run seed (wind).
    pub seed: u64,
    /// Where to write the agent's statistics at exit (JSON; a `.hgrm` latency histogram beside it).
    pub stats: Option<PathBuf>,
    /// Test hook: ignore the first N commands received (to prove re-sending).
    pub drop_first_commands: u32,
    /// Tick at phase (robot - 1) / robots of the period instead of all together.
    pub stagger: bool,
    /// Go on from the checkpoint beside `stats` (a restart), from the current step.
    pub resume: bool,
    /// Keep the checkpoint beside `stats` (off only to measure what it costs).
    pub checkpoint: bool,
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
    /// Commands dropped because their writer is not the deployment's own
    /// (under a launcher: a process it did not record as its station or
    /// bridge). Never acknowledged.
    pub commands_foreign: u64,
    /// Commands refused before they were a command: a one-byte field (the
    /// action) held a byte that is no value of its type. Never acknowledged.
    pub commands_invalid: u64,
    /// Peer samples received.
    pub peer_samples: u64,
    /// Peer samples dropped: a one-byte field held no value, the header
    /// names another robot than the topic, or the position is not finite or
    /// lies outside the arena's margin
    /// ([`Bounds::position_ok`](swarm_runtime::bounds::Bounds::position_ok)).
    pub peer_samples_dropped: u64,
    /// Valid peers' samples dropped because their writer is not the
    /// deployment's own (under a launcher: a process it did not record as
    /// that peer's agent or as the bridge).
    pub peer_samples_foreign: u64,
    /// CPU time of the process (s).
    pub cpu_seconds: f64,
    /// Peak resident set size (KiB).
    pub peak_rss_kb: u64,
    /// When the goal was reached (sim s).
    pub goal_reached_at: Option<f64>,
}

/// Runs one agent to the scenario's horizon. Returns its statistics.
pub fn run_agent(scenario: Arc<Scenario>, opts: &AgentOptions) -> Result<AgentStats, RoleError> {
    let mut agent = AgentLoop::open(scenario, opts)?;
    for k in agent.first_step..agent.scenario.steps() {
        agent.step(k)?;
    }
    agent.finish()
}

/// The agent's bus ports.
struct Ports {
    bus: Bus,
    state: Publisher<RobotState>,
    commands: Subscriber<InterventionCommand>,
    acks: Publisher<CommandAck>,
    wake_station: Notifier,
    /// The peers' state subscribers, lowest id first.
    peers: Vec<Subscriber<RobotState>>,
}

impl Ports {
    fn open(scenario: &Scenario, domain: &str, id: u32) -> Result<Self, RoleError> {
        let n = scenario.robot_count() as u32;
        let bus = Bus::open(&BusConfig::for_scenario(scenario, domain), &format!("agent-{id}"))?;
        // Peers' states matter only for inter-robot avoidance; without it a
        // robot need not hold n-1 connections.
        let peer_ids: Vec<u32> = if scenario.inter_robot.is_some() {
            (1..=n).filter(|&j| j != id).collect()
        } else {
            Vec::new()
        };
        Ok(Self {
            state: bus.publisher(&Topic::RobotState(id))?,
            commands: bus.subscriber(&Topic::Command(id))?,
            acks: bus.publisher(&Topic::CommandAck(id))?,
            wake_station: bus.notifier(&Topic::StationWake)?,
            peers: peer_ids
                .iter()
                .map(|&j| bus.subscriber(&Topic::RobotState(j)))
                .collect::<Result<_, _>>()?,
            bus,
        })
    }
}

/// One agent between ticks.
struct AgentLoop<'a> {
    scenario: Arc<Scenario>,
    opts: &'a AgentOptions,
    robot: Robot,
    ports: Ports,
    clock: SimClock,
    period_ns: u64,
    /// The peers' latest positions, in the order of `ports.peers`.
    peer_positions: Vec<Option<Vector2<f64>>>,
    /// The peers' known positions handed to the robot; reused.
    peers: Vec<Vector2<f64>>,
    /// Agent-to-agent latency.
    latency: LatencyHistogram,
    /// This tick's commands; reused.
    commands: Vec<InterventionCommand>,
    /// Whose commands are taken (the launcher's station or bridge).
    writers: DeploymentWriters,
    stats: AgentStats,
    /// The checkpoint, kept where a SIGKILL cannot lose it (with `opts.stats`).
    checkpoint: Option<CheckpointFile>,
    /// The first step this process runs: 0, or after a resume the current one.
    first_step: u64,
}

impl<'a> AgentLoop<'a> {
    fn open(scenario: Arc<Scenario>, opts: &'a AgentOptions) -> Result<Self, RoleError> {
        let id = opts.robot;
        let checkpoint_path = opts.stats.as_deref().map(checkpoint::path_beside);
        // Only a checkpoint of this run (its start instant) is resumed from.
        let resumed = match (&checkpoint_path, opts.resume) {
            (Some(path), true) => {
                let found = CheckpointFile::read(path).filter(|c| c.start_ns == opts.run.start_ns);
                if found.is_none() {
                    tracing::info!(
                        robot = id,
                        "--resume: no checkpoint of this run: from the start"
                    );
                }
                found
            }
            _ => None,
        };
        let robot = match resumed {
            Some(c) => {
                let goal = (!c.goal_reached_at.is_nan()).then_some(c.goal_reached_at);
                Robot::resume(scenario.clone(), id, opts.seed, c.position, c.sent, goal)
            }
            None => Robot::new(scenario.clone(), id, opts.seed),
        }
        .map_err(|e| RoleError::BadInput(e.to_string()))?;
        let ports = Ports::open(&scenario, &opts.run.domain, id)?;
        let writers = DeploymentWriters::new(&opts.run.domain);
        if writers.checked() {
            tracing::info!(
                robot = id,
                "commands only from the launcher's station or bridge, peers' states only from \
                 their agents or the bridge"
            );
        }
        // Staggered robots hand the station their samples one after another:
        // lower latency per sample, but a wake-up per sample instead of per tick.
        let n = scenario.robot_count() as u64;
        let period_ns = opts.run.clock(scenario.dt, 0).period().as_nanos() as u64;
        let phase_ns = if opts.stagger { period_ns * u64::from(id - 1) / n } else { 0 };
        let clock = opts.run.clock(scenario.dt, phase_ns);
        let peers = ports.peers.len();
        let start = resumed.unwrap_or(Checkpoint {
            start_ns: opts.run.start_ns,
            sent: 0,
            t: f64::NAN,
            position: robot.position().into(),
            goal_reached_at: f64::NAN,
        });
        let checkpoint = match &checkpoint_path {
            Some(path) if opts.checkpoint => Some(CheckpointFile::create(path, start)?),
            _ => None,
        };
        // A resumed agent goes on at the current step (the run went on
        // without it), never before its predecessor's last one.
        let first_step = match resumed {
            Some(c) => {
                let now = (clock.sim_time(now_ns()) / scenario.dt).ceil().max(0.0) as u64;
                let after_last =
                    if c.t.is_nan() { 0 } else { (c.t / scenario.dt).round() as u64 + 1 };
                now.max(after_last)
            }
            None => 0,
        };
        tracing::info!(
            robot = id,
            start_ns = opts.run.start_ns,
            speed = opts.run.speed,
            "agent ready"
        );
        Ok(Self {
            robot,
            ports,
            clock,
            period_ns,
            peer_positions: vec![None; peers],
            peers: Vec::with_capacity(peers),
            latency: LatencyHistogram::new(),
            commands: Vec::with_capacity(4),
            writers,
            stats: AgentStats { robot: id, published: start.sent, ..AgentStats::default() },
            checkpoint,
            first_step,
            scenario,
            opts,
        })
    }

    /// Runs step `k`: wait for its deadline, apply commands, read peers,
    /// step and publish.
    fn step(&mut self, k: u64) -> Result<(), RoleError> {
        self.wait_for_deadline(k)?;
        let t = k as f64 * self.scenario.dt;
        self.apply_commands(t)?;
        self.read_peers()?;
        self.publish_step(t)
    }

    /// Sleeps until step `k`'s deadline; counts a step started more than a
    /// period late as an overrun (it runs at once).
    fn wait_for_deadline(&mut self, k: u64) -> Result<(), RoleError> {
        let deadline = self.clock.deadline_ns(k);
        let now = now_ns();
        if now < deadline {
            if self.ports.bus.wait(Duration::from_nanos(deadline - now)).is_err() {
                tracing::info!(robot = self.opts.robot, step = k, "termination requested");
                return Err(RoleError::Terminated);
            }
        } else if now - deadline > self.period_ns {
            self.stats.overruns += 1;
            self.stats.max_late_ms = self.stats.max_late_ms.max((now - deadline) as f64 * 1e-6);
        }
        Ok(())
    }

    /// Hands the robot every command received and acknowledges each.
    fn apply_commands(&mut self, t: f64) -> Result<(), RoleError> {
        let (commands, writers) = (&mut self.commands, &mut self.writers);
        let foreign = &mut self.stats.commands_foreign;
        commands.clear();
        self.ports.commands.drain_with_writer(|writer, c| {
            if writers.admits(Written::Commands, writer) {
                commands.push(*c);
                return;
            }
            *foreign += 1;
            if *foreign == 1 {
                tracing::warn!(
                    ?writer,
                    "dropped a command from a process the launcher did not start as its station or \
                     bridge (counted in commands_foreign)"
                );
            }
        })?;
        self.stats.commands_invalid += self.ports.commands.take_invalid().count;
        for i in 0..self.commands.len() {
            let cmd = self.commands[i];
            if self.stats.commands_dropped < u64::from(self.opts.drop_first_commands) {
                self.stats.commands_dropped += 1;
                let (robot, command) = (self.opts.robot, cmd.command_id);
                tracing::warn!(robot, command, "test hook: command dropped");
                continue;
            }
            self.apply_command(&cmd, t)?;
        }
        Ok(())
    }

    /// Hands the robot `cmd` at sim time `t` and acknowledges it.
    fn apply_command(&mut self, cmd: &InterventionCommand, t: f64) -> Result<(), RoleError> {
        let id = self.opts.robot;
        let received_ns = now_ns();
        // Acks are numbered like every stream, so a recorder can count gaps.
        let seq = self.stats.commands_applied
            + self.stats.commands_duplicate
            + self.stats.commands_rejected;
        let (kind, reason) = match self.robot.handle_command(cmd) {
            CommandOutcome::Applied => {
                self.stats.commands_applied += 1;
                tracing::info!(robot = id, t, "applied {cmd}");
                (AckOutcome::Applied, String::new())
            }
            CommandOutcome::Duplicate => {
                self.stats.commands_duplicate += 1;
                (AckOutcome::Duplicate, String::new())
            }
            CommandOutcome::Rejected(why) => {
                self.stats.commands_rejected += 1;
                tracing::warn!(robot = id, t, command = cmd.command_id, "rejected: {why}");
                (AckOutcome::Rejected, why)
            }
        };
        let header = Header { robot: id, seq, t, sent_ns: now_ns() };
        let ack = CommandAck::new(header, cmd, kind, received_ns, &reason);
        self.ports.acks.publish(&ack)?;
        Ok(())
    }

    /// Takes the peers' latest positions.
    fn read_peers(&mut self) -> Result<(), RoleError> {
        let (positions, latency, stats, writers) =
            (&mut self.peer_positions, &mut self.latency, &mut self.stats, &mut self.writers);
        let (me, bounds) = (self.robot.id(), self.scenario.bounds());
        for ((position, sub), index) in positions.iter_mut().zip(&self.ports.peers).zip(1u32..) {
            // Peers are every other robot, lowest id first.
            let peer = if index < me { index } else { index + 1 };
            sub.drain_with_writer(|writer, s| {
                if s.header.robot != peer || !bounds.position_ok(s.position) {
                    stats.peer_samples_dropped += 1;
                    return;
                }
                if !writers.admits(Written::State(peer), writer) {
                    stats.peer_samples_foreign += 1;
                    return;
                }
                *position = Some(Vector2::from(s.position));
                if s.header.sent_ns > 0 {
                    latency.record_stamps(s.header.sent_ns, now_ns());
                }
                stats.peer_samples += 1;
            })?;
            stats.peer_samples_dropped += sub.take_invalid().count;
        }
        self.peers.clear();
        self.peers.extend(self.peer_positions.iter().flatten().copied());
        Ok(())
    }

    /// Steps the robot at sim time `t`, publishes its state and wakes the
    /// station.
    fn publish_step(&mut self, t: f64) -> Result<(), RoleError> {
        let mut state = self.robot.step(t, &self.peers);
        // The checkpoint counts this sample before it is sent: a SIGKILL in
        // between claims one sample more than arrived (a gap, as a sample
        // lost on the way), never fewer; and after the notify the agent
        // goes straight back to sleep, leaving the cores to the station.
        if let Some(checkpoint) = &mut self.checkpoint {
            checkpoint.write(Checkpoint {
                start_ns: self.opts.run.start_ns,
                sent: self.stats.published + 1,
                t,
                position: state.position,
                goal_reached_at: self.robot.goal_reached_at().unwrap_or(f64::NAN),
            });
        }
        state.header.sent_ns = now_ns();
        self.ports.state.publish(&state)?;
        // The robot's id: the station drains this robot's topics only.
        self.ports.wake_station.notify_id(self.robot.id() as usize)?;
        self.stats.published += 1;
        Ok(())
    }

    /// The agent's statistics at the horizon, written to `opts.stats` if set.
    fn finish(mut self) -> Result<AgentStats, RoleError> {
        let stats = &mut self.stats;
        stats.goal_reached_at = self.robot.goal_reached_at();
        stats.cpu_seconds = super::cpu_seconds();
        stats.peak_rss_kb = super::peak_rss_kb();
        if let Some(path) = &self.opts.stats {
            write_json(path, stats)?;
            self.latency.write(&path.with_extension("hgrm"))?;
        }
        tracing::info!(
            robot = stats.robot,
            published = stats.published,
            overruns = stats.overruns,
            "agent done"
        );
        Ok(self.stats)
    }
}

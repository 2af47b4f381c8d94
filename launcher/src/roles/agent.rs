//! `swarm agent`: robots as processes. One robot per process (`--robot N`)
//! is the default everywhere; `--robots A-B` runs a fleet, several robots
//! in one process, so a scale run can put hundreds of robots on a 2-core
//! machine without hundreds of processes.
//!
//! Each robot steps its [`Robot`] in real time at `dt / speed` on the common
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
//!
//! A fleet keeps every robot as if it ran alone: its own state, command and
//! ack ports and station notifier, its own sequence numbers, its own
//! statistics file and checkpoint (`--stats` with `{robot}` in the path), and
//! it reads its peers, fleet members too, through shared memory like any
//! other robot. One node and one tick loop serve them all: the robots due at
//! the same deadline (every robot of the fleet with aligned ticks, one with
//! `--stagger`, where each keeps its own phase) first all take their
//! commands and read their peers, then all step and publish. So no robot of
//! a fleet sees a fleet member's sample of the same tick, which is what the
//! lockstep simulation gives every robot (the previous tick's positions);
//! separate processes race for it. Only then do they wake the station, so
//! it finds the tick's samples together. The process's CPU time and peak RSS,
//! which its robots share, are in every robot's statistics with the pid and
//! the fleet's range, so a reader counts them once per process.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use nalgebra::Vector2;
use serde::Serialize;
use swarm_agents::{CommandOutcome, Robot};
use swarm_runtime::Scenario;
use swarm_runtime::bounds::Bounds;
use swarm_runtime::bus::{Bus, BusConfig, Notifier, Publisher, Subscriber};
use swarm_runtime::clock::{SimClock, now_ns};
use swarm_runtime::fleet::RobotRange;
use swarm_runtime::json::write_json;
use swarm_runtime::latency::LatencyHistogram;
use swarm_runtime::msg::{AckOutcome, CommandAck, Header, InterventionCommand, RobotState};
use swarm_runtime::records::{DeploymentWriters, Written};
use swarm_runtime::topic::Topic;
use swarm_runtime::usage;

use super::checkpoint::{self, Checkpoint, CheckpointFile};
use super::{RoleError, RunContext};

/// What `{robot}` in `--stats` stands for: the id of each robot of the process.
pub const ROBOT_PLACEHOLDER: &str = "{robot}";

/// How to run one agent process.
#[derive(Debug, Clone)]
pub struct AgentOptions {
    /// The robots of this process: one, or a fleet.
    pub robots: RobotRange,
    /// Bus domain and common clock.
    pub run: RunContext,
    /// Run seed (wind).
    pub seed: u64,
    /// Where each robot writes its statistics at exit (JSON; a `.hgrm`
    /// latency histogram and its checkpoint beside it); [`ROBOT_PLACEHOLDER`]
    /// in the path stands for the robot's id (see [`stats_path`]).
    pub stats: Option<PathBuf>,
    /// Test hook: each robot ignores its first N commands (to prove re-sending).
    pub drop_first_commands: u32,
    /// Tick at phase (robot - 1) / robots of the period instead of all together.
    pub stagger: bool,
    /// Go on from the checkpoints beside the statistics (a restart), from the current step.
    pub resume: bool,
    /// Keep a checkpoint beside each robot's statistics (off only to measure what it costs).
    pub checkpoint: bool,
}

/// Robot `id`'s statistics file of the `--stats` path `template`.
pub fn stats_path(template: &Path, id: u32) -> PathBuf {
    match template.to_str() {
        Some(t) => PathBuf::from(t.replace(ROBOT_PLACEHOLDER, &id.to_string())),
        None => template.to_path_buf(),
    }
}

/// What an agent reports at exit, per robot.
#[derive(Debug, Clone, Serialize)]
pub struct AgentStats {
    /// Robot id.
    pub robot: u32,
    /// The robots of this robot's process (`"3"` alone, `"1-64"` in a
    /// fleet): they share its `pid`, `cpu_seconds` and `peak_rss_kb`.
    pub fleet: RobotRange,
    /// The process's id.
    pub pid: u32,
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
    /// CPU time of the process (s), of the whole fleet in a fleet.
    pub cpu_seconds: f64,
    /// Peak resident set size of the process (KiB).
    pub peak_rss_kb: u64,
    /// When the goal was reached (sim s).
    pub goal_reached_at: Option<f64>,
}

impl AgentStats {
    /// Nothing counted yet for robot `robot` of the process running
    /// `fleet`, which had published `published` samples before (a resume).
    fn start(robot: u32, fleet: RobotRange, published: u64) -> Self {
        Self {
            robot,
            fleet,
            pid: std::process::id(),
            published,
            overruns: 0,
            max_late_ms: 0.0,
            commands_applied: 0,
            commands_duplicate: 0,
            commands_rejected: 0,
            commands_dropped: 0,
            commands_foreign: 0,
            commands_invalid: 0,
            peer_samples: 0,
            peer_samples_dropped: 0,
            peer_samples_foreign: 0,
            cpu_seconds: 0.0,
            peak_rss_kb: 0,
            goal_reached_at: None,
        }
    }
}

/// Runs the robots of `opts` to the scenario's horizon. Returns their
/// statistics, lowest id first.
pub fn run_agent(
    scenario: Arc<Scenario>,
    opts: &AgentOptions,
) -> Result<Vec<AgentStats>, RoleError> {
    let mut fleet = Fleet::open(scenario, opts)?;
    fleet.run()?;
    fleet.finish()
}

/// The process: one node, the writers it accepts, its robots.
struct Fleet<'a> {
    scenario: Arc<Scenario>,
    opts: &'a AgentOptions,
    bus: Bus,
    /// Whose commands and states are taken (the launcher's processes).
    writers: DeploymentWriters,
    robots: Vec<RobotAgent>,
    /// The robots due at the current deadline, by index; reused.
    due: Vec<usize>,
}

impl<'a> Fleet<'a> {
    fn open(scenario: Arc<Scenario>, opts: &'a AgentOptions) -> Result<Self, RoleError> {
        let config = BusConfig::for_scenario(&scenario, &opts.run.domain);
        let bus = Bus::open(&config, &format!("agent-{}", opts.robots))?;
        let writers = DeploymentWriters::new(&opts.run.domain);
        if writers.checked() {
            tracing::info!(
                robots = %opts.robots,
                "commands only from the launcher's station or bridge, peers' states only from \
                 their agents or the bridge"
            );
        }
        let robots = opts
            .robots
            .ids()
            .map(|id| RobotAgent::open(&scenario, opts, &bus, id))
            .collect::<Result<Vec<_>, _>>()?;
        tracing::info!(
            robots = %opts.robots,
            start_ns = opts.run.start_ns,
            speed = opts.run.speed,
            "agent ready"
        );
        let due = Vec::with_capacity(robots.len());
        Ok(Self { scenario, opts, bus, writers, robots, due })
    }

    /// Runs every robot's steps to the horizon, the earliest deadline first.
    fn run(&mut self) -> Result<(), RoleError> {
        let steps = self.scenario.steps();
        while let Some(deadline) = self.next_deadline(steps) {
            self.wait_for(deadline)?;
            self.due.clear();
            let due = self.robots.iter().enumerate().filter(|(_, r)| r.due_at(deadline, steps));
            self.due.extend(due.map(|(i, _)| i));
            self.tick()?;
        }
        Ok(())
    }

    /// The earliest deadline of a robot with steps left, if any.
    fn next_deadline(&self, steps: u64) -> Option<u64> {
        self.robots.iter().filter(|r| r.next_step < steps).map(RobotAgent::deadline_ns).min()
    }

    /// Sleeps until `deadline` (at once if it has passed).
    fn wait_for(&self, deadline: u64) -> Result<(), RoleError> {
        let now = now_ns();
        if now < deadline && self.bus.wait(Duration::from_nanos(deadline - now)).is_err() {
            tracing::info!(robots = %self.opts.robots, "termination requested");
            return Err(RoleError::Terminated);
        }
        Ok(())
    }

    /// The due robots' step: every one takes its commands and reads its
    /// peers before any steps, so none sees a fleet member's sample of this
    /// tick (see the module docs).
    fn tick(&mut self) -> Result<(), RoleError> {
        let (dt, bounds) = (self.scenario.dt, self.scenario.bounds());
        let now = now_ns();
        for &i in &self.due {
            let robot = &mut self.robots[i];
            let t = robot.next_step as f64 * dt;
            robot.count_lateness(now);
            robot.apply_commands(t, &mut self.writers, self.opts.drop_first_commands)?;
            robot.read_peers(&mut self.writers, &bounds)?;
        }
        for &i in &self.due {
            let robot = &mut self.robots[i];
            let t = robot.next_step as f64 * dt;
            robot.publish_step(t, self.opts.run.start_ns)?;
            robot.next_step += 1;
        }
        // Woken once every sample of the tick is there, the station drains
        // them in a few wake-ups instead of racing the fleet one sample at a
        // time (its decisions depend on the samples only, not on when).
        for &i in &self.due {
            self.robots[i].wake_station()?;
        }
        Ok(())
    }

    /// Every robot's statistics at the horizon, each written to its file
    /// if `opts.stats` is set.
    fn finish(self) -> Result<Vec<AgentStats>, RoleError> {
        let (cpu, rss) = (usage::cpu_seconds(), usage::peak_rss_kb());
        let stats = self.opts.stats.as_deref();
        let all = self.robots.into_iter().map(|r| r.finish(cpu, rss, stats));
        all.collect()
    }
}

/// One robot's bus ports.
struct Ports {
    state: Publisher<RobotState>,
    commands: Subscriber<InterventionCommand>,
    acks: Publisher<CommandAck>,
    wake_station: Notifier,
    /// The peers' state subscribers, lowest id first.
    peers: Vec<Subscriber<RobotState>>,
}

impl Ports {
    fn open(scenario: &Scenario, bus: &Bus, id: u32) -> Result<Self, RoleError> {
        let n = scenario.robot_count() as u32;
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
        })
    }
}

/// One robot of the process between ticks.
struct RobotAgent {
    robot: Robot,
    ports: Ports,
    clock: SimClock,
    period_ns: u64,
    /// The step this robot runs next.
    next_step: u64,
    /// The peers' latest positions, in the order of `ports.peers`.
    peer_positions: Vec<Option<Vector2<f64>>>,
    /// The peers' known positions handed to the robot; reused.
    peers: Vec<Vector2<f64>>,
    /// Agent-to-agent latency.
    latency: LatencyHistogram,
    /// This tick's commands; reused.
    commands: Vec<InterventionCommand>,
    stats: AgentStats,
    /// The checkpoint, kept where a SIGKILL cannot lose it (beside its statistics).
    checkpoint: Option<CheckpointFile>,
}

impl RobotAgent {
    /// Robot `id`: from the start, or with `opts.resume` from its checkpoint
    /// of this run (its start instant) at the current step.
    fn open(
        scenario: &Arc<Scenario>,
        opts: &AgentOptions,
        bus: &Bus,
        id: u32,
    ) -> Result<Self, RoleError> {
        let checkpoint_path =
            opts.stats.as_deref().map(|s| checkpoint::path_beside(&stats_path(s, id)));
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
        let ports = Ports::open(scenario, bus, id)?;
        // Staggered robots hand the station their samples one after another:
        // lower latency per sample, but a wake-up per sample instead of per tick.
        let n = scenario.robot_count() as u64;
        let period_ns = opts.run.clock(scenario.dt, 0).period().as_nanos() as u64;
        let phase_ns = if opts.stagger { period_ns * u64::from(id - 1) / n } else { 0 };
        let clock = opts.run.clock(scenario.dt, phase_ns);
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
        // A resumed robot goes on at the current step (the run went on
        // without it), never before its predecessor's last one.
        let next_step = match resumed {
            Some(c) => {
                let now = (clock.sim_time(now_ns()) / scenario.dt).ceil().max(0.0) as u64;
                let after_last =
                    if c.t.is_nan() { 0 } else { (c.t / scenario.dt).round() as u64 + 1 };
                now.max(after_last)
            }
            None => 0,
        };
        let peers = ports.peers.len();
        Ok(Self {
            robot,
            ports,
            clock,
            period_ns,
            next_step,
            peer_positions: vec![None; peers],
            peers: Vec::with_capacity(peers),
            latency: LatencyHistogram::new(),
            commands: Vec::with_capacity(4),
            stats: AgentStats::start(id, opts.robots, start.sent),
            checkpoint,
        })
    }

    /// The deadline of its next step.
    fn deadline_ns(&self) -> u64 {
        self.clock.deadline_ns(self.next_step)
    }

    /// Whether its next step is due at `deadline`.
    fn due_at(&self, deadline: u64, steps: u64) -> bool {
        self.next_step < steps && self.deadline_ns() <= deadline
    }

    /// Counts its step starting at `now` as an overrun if that is more
    /// than a period after its deadline.
    fn count_lateness(&mut self, now: u64) {
        let late = now.saturating_sub(self.deadline_ns());
        if late > self.period_ns {
            self.stats.overruns += 1;
            self.stats.max_late_ms = self.stats.max_late_ms.max(late as f64 * 1e-6);
        }
    }

    /// Hands the robot every command received and acknowledges each.
    fn apply_commands(
        &mut self,
        t: f64,
        writers: &mut DeploymentWriters,
        drop_first: u32,
    ) -> Result<(), RoleError> {
        let commands = &mut self.commands;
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
            if self.stats.commands_dropped < u64::from(drop_first) {
                self.stats.commands_dropped += 1;
                let (robot, command) = (self.robot.id(), cmd.command_id);
                tracing::warn!(robot, command, "test hook: command dropped");
                continue;
            }
            self.apply_command(&cmd, t)?;
        }
        Ok(())
    }

    /// Hands the robot `cmd` at sim time `t` and acknowledges it.
    fn apply_command(&mut self, cmd: &InterventionCommand, t: f64) -> Result<(), RoleError> {
        let id = self.robot.id();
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
    fn read_peers(
        &mut self,
        writers: &mut DeploymentWriters,
        bounds: &Bounds,
    ) -> Result<(), RoleError> {
        let (positions, latency, stats) =
            (&mut self.peer_positions, &mut self.latency, &mut self.stats);
        let me = self.robot.id();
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

    /// Steps the robot at sim time `t` and publishes its state.
    fn publish_step(&mut self, t: f64, start_ns: u64) -> Result<(), RoleError> {
        let mut state = self.robot.step(t, &self.peers);
        // The checkpoint counts this sample before it is sent: a SIGKILL in
        // between claims one sample more than arrived (a gap, as a sample
        // lost on the way), never fewer.
        if let Some(checkpoint) = &mut self.checkpoint {
            checkpoint.write(Checkpoint {
                start_ns,
                sent: self.stats.published + 1,
                t,
                position: state.position,
                goal_reached_at: self.robot.goal_reached_at().unwrap_or(f64::NAN),
            });
        }
        state.header.sent_ns = now_ns();
        self.ports.state.publish(&state)?;
        self.stats.published += 1;
        Ok(())
    }

    /// Wakes the station for its latest sample; then the process goes
    /// straight back to sleep, leaving the cores to the station.
    fn wake_station(&self) -> Result<(), RoleError> {
        // The robot's id: the station drains this robot's topics only.
        self.ports.wake_station.notify_id(self.robot.id() as usize)?;
        Ok(())
    }

    /// Its statistics at the horizon with the process's `cpu` seconds and
    /// peak `rss` (KiB), written to its file of the `--stats` path `stats`.
    fn finish(mut self, cpu: f64, rss: u64, stats: Option<&Path>) -> Result<AgentStats, RoleError> {
        let s = &mut self.stats;
        s.goal_reached_at = self.robot.goal_reached_at();
        s.cpu_seconds = cpu;
        s.peak_rss_kb = rss;
        if let Some(template) = stats {
            let path = stats_path(template, s.robot);
            write_json(&path, s)?;
            self.latency.write(&path.with_extension("hgrm"))?;
        }
        tracing::info!(
            robot = s.robot,
            published = s.published,
            overruns = s.overruns,
            "agent done"
        );
        Ok(self.stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_robot_of_a_fleet_has_its_own_statistics_file() {
        let template = Path::new("logs/agent-{robot}.json");
        assert_eq!(stats_path(template, 7), Path::new("logs/agent-7.json"));
        // One robot's plain path stays as given.
        assert_eq!(stats_path(Path::new("a.json"), 7), Path::new("a.json"));
    }
}

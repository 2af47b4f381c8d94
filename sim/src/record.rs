//! The records every run writes, whoever runs it: the per-step trace rows of
//! `trajectory.csv`, the event rows of `events.csv` with their closed set of
//! kinds, the command counters, and the per-robot results a run ends with.
//!
//! The lockstep simulator and the `swarm station` process write the same
//! records through these types, so a distributed run can be compared with its
//! lockstep oracle line by line. This module depends on no other part of the
//! simulator crate.

use swarm_agents::CommandOutcome;
use swarm_runtime::envelope::Payload;
use swarm_runtime::msg::{AckOutcome, CommandAck, Header, InterventionCommand};
use swarm_station::MessageCounts;
use swarm_station::episode::InterventionEpisode;
use swarm_station::threshold::ThresholdSolution;

/// One robot at one step, a line of `trajectory.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Sim time (s).
    pub t: f64,
    /// Robot id, 1-based.
    pub robot: u32,
    /// Position x (m).
    pub x: f64,
    /// Position y (m).
    pub y: f64,
    /// Actual velocity x (m/s).
    pub vx: f64,
    /// Actual velocity y (m/s).
    pub vy: f64,
    /// HDDM decision information Z (m).
    pub decision_info: f64,
    /// HDDM threshold (m).
    pub threshold: f64,
    /// Whether a human task produced this step's velocity.
    pub human: bool,
}

/// One intervention episode of one robot, times in sim seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeSpan {
    /// Robot id, 1-based.
    pub robot: u32,
    /// When the request was raised.
    pub on: f64,
    /// When the robot started the human task, if it did.
    pub applied_at: Option<f64>,
    /// When the episode closed, if it did.
    pub off: Option<f64>,
}

/// What an event row reports; written to `events.csv` as [`EventKind::as_str`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EventKind {
    /// The station raised an intervention request (an episode opened).
    Request,
    /// The station withdrew a request the operator had not answered.
    RequestWithdrawn,
    /// The robot started the human task of an episode.
    HumanTaskStarted,
    /// An episode ended.
    EpisodeClosed,
    /// The robot first came within its goal tolerance.
    GoalReached,
    /// The operator sent a command.
    CommandSent,
    /// A robot applied a command.
    CommandApplied,
    /// A robot recognised a re-sent command and ignored it.
    CommandDuplicate,
    /// A robot refused a command.
    CommandRejected,
    /// The station heard nothing from a robot for too long.
    RobotLost,
    /// A lost robot was heard from again.
    RobotBack,
    /// The station raised an alert (detail: id, tier, cause).
    AlertRaised,
    /// An operator claimed an alert.
    AlertClaimed,
    /// The holder renewed its claim.
    AlertRenewed,
    /// The holder released an alert.
    AlertReleased,
    /// A claim's lease ran out.
    AlertLeaseExpired,
    /// An alert waited unclaimed past the escalation delay.
    AlertEscalated,
    /// An operator answered an alert.
    AlertResponded,
    /// An alert was taken back (recovered, superseded, task ended).
    AlertRetracted,
    /// An alert was still unanswered at the end of the run.
    AlertExpired,
    /// The station accepted an operator's action (detail: who, what).
    ActionAccepted,
    /// The station refused an operator's action (detail: who, what, why).
    ActionRefused,
    /// The launcher restarts a process that died (detail: which, how, when).
    ProcessRestarted,
    /// A process died beyond its restart policy (detail: which, how).
    ProcessGivenUp,
    /// A restarted station rebuilt its state from the run's recording and
    /// went live (detail: what it replayed).
    StationResumed,
    /// Another station shard fell silent (one row per robot of it; detail:
    /// which shard, and whether this shard took the robot over or it is
    /// unsupervised).
    ShardLost,
    /// A station shard reported lost is heard again (one row per robot of
    /// it; detail: which shard, after how long, and whether this shard
    /// handed the robot back or the robot is supervised again).
    ShardReturned,
}

impl EventKind {
    /// The kind's name in `events.csv`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Request => "request",
            Self::RequestWithdrawn => "request_withdrawn",
            Self::HumanTaskStarted => "human_task_started",
            Self::EpisodeClosed => "episode_closed",
            Self::GoalReached => "goal_reached",
            Self::CommandSent => "command_sent",
            Self::CommandApplied => "command_applied",
            Self::CommandDuplicate => "command_duplicate",
            Self::CommandRejected => "command_rejected",
            Self::RobotLost => "robot_lost",
            Self::RobotBack => "robot_back",
            Self::AlertRaised => "alert_raised",
            Self::AlertClaimed => "alert_claimed",
            Self::AlertRenewed => "alert_renewed",
            Self::AlertReleased => "alert_released",
            Self::AlertLeaseExpired => "alert_lease_expired",
            Self::AlertEscalated => "alert_escalated",
            Self::AlertResponded => "alert_responded",
            Self::AlertRetracted => "alert_retracted",
            Self::AlertExpired => "alert_expired",
            Self::ActionAccepted => "action_accepted",
            Self::ActionRefused => "action_refused",
            Self::ProcessRestarted => "process_restarted",
            Self::ProcessGivenUp => "process_given_up",
            Self::StationResumed => "station_resumed",
            Self::ShardLost => "shard_lost",
            Self::ShardReturned => "shard_returned",
        }
    }
}

/// A line of `events.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct EventRow {
    /// Sim time (s).
    pub t: f64,
    /// Robot id, 1-based.
    pub robot: u32,
    /// What happened.
    pub kind: EventKind,
    /// Details for people.
    pub detail: String,
}

/// Receives a run tick by tick.
pub trait Recorder {
    /// The rows and events of one tick.
    fn tick(&mut self, rows: &[TraceRow], events: &[EventRow]) -> std::io::Result<()>;

    /// One message the run would have put on the bus, at sim time `t`
    /// (the lockstep run has no wall clock). Recorders that keep only rows
    /// and events ignore it.
    fn message(&mut self, _payload: &Payload, _t: f64) -> std::io::Result<()> {
        Ok(())
    }
}

/// The acknowledgement a robot publishes for `cmd` handled with `outcome`
/// (`header` stamped by the caller; no wall clock in lockstep).
pub fn ack_of(header: Header, cmd: &InterventionCommand, outcome: &CommandOutcome) -> CommandAck {
    let (kind, reason) = match outcome {
        CommandOutcome::Applied => (AckOutcome::Applied, ""),
        CommandOutcome::Duplicate => (AckOutcome::Duplicate, ""),
        CommandOutcome::Rejected(why) => (AckOutcome::Rejected, why.as_str()),
    };
    CommandAck::new(header, cmd, kind, 0, reason)
}

/// A recorder that keeps nothing (benchmarks, studies).
#[derive(Debug, Default)]
pub struct Discard;

impl Recorder for Discard {
    fn tick(&mut self, _: &[TraceRow], _: &[EventRow]) -> std::io::Result<()> {
        Ok(())
    }
}

/// Command counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct CommandCounts {
    /// Commands the station sent (first sends; re-sends not counted).
    pub sent: u64,
    /// Commands a robot applied.
    pub applied: u64,
    /// Re-sends a robot recognised and ignored.
    pub duplicate: u64,
    /// Commands a robot refused.
    pub rejected: u64,
}

/// The event of a robot's handling of a command, as the robot saw it; counts it.
pub fn command_event(
    t: f64,
    cmd: &InterventionCommand,
    outcome: &CommandOutcome,
    counts: &mut CommandCounts,
) -> EventRow {
    let (kind, detail) = match outcome {
        CommandOutcome::Applied => {
            counts.applied += 1;
            (EventKind::CommandApplied, cmd.to_string())
        }
        CommandOutcome::Duplicate => {
            counts.duplicate += 1;
            (EventKind::CommandDuplicate, format!("command {}", cmd.command_id))
        }
        CommandOutcome::Rejected(why) => {
            counts.rejected += 1;
            (EventKind::CommandRejected, format!("command {}: {why}", cmd.command_id))
        }
    };
    EventRow { t, robot: cmd.header.robot, kind, detail }
}

/// The event of a robot's handling of a command, as its acknowledgement
/// tells the station; counts it.
pub fn ack_event(ack: &CommandAck, counts: &mut CommandCounts) -> EventRow {
    let (kind, counter) = match ack.outcome {
        AckOutcome::Applied => (EventKind::CommandApplied, &mut counts.applied),
        AckOutcome::Duplicate => (EventKind::CommandDuplicate, &mut counts.duplicate),
        AckOutcome::Rejected => (EventKind::CommandRejected, &mut counts.rejected),
    };
    *counter += 1;
    let detail = format!("command {} {}", ack.command_id, ack.reason_str());
    EventRow { t: ack.header.t, robot: ack.header.robot, kind, detail: detail.trim_end().into() }
}

/// One robot's results at the end of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotResult {
    /// Robot id, 1-based.
    pub id: u32,
    /// Episodes, oldest first.
    pub episodes: Vec<InterventionEpisode>,
    /// When the goal was first within tolerance.
    pub goal_reached_at: Option<f64>,
    /// How close it came to obstacles and other robots.
    pub closest: ClosestApproaches,
    /// Largest decision information (m).
    pub max_decision_info: f64,
    /// Largest distance beside its preset path outside human tasks, as the
    /// station saw it (m); NaN if it never ran on its own.
    pub max_sideways_offset: f64,
    /// When each rule started firing, whichever drove the episodes.
    pub trigger_times: TriggerTimes,
    /// Its samples the station accepted.
    pub received: u64,
    /// Its samples the station never saw (sequence gaps).
    pub gaps: u64,
}

/// A robot's closest approaches over a run (m); infinite while it has never
/// been near anything (no obstacles, no other robot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestApproaches {
    /// To any obstacle centre.
    pub obstacle: f64,
    /// To any obstacle centre, outside human tasks.
    pub obstacle_autonomous: f64,
    /// To another robot, outside human tasks.
    pub robot_autonomous: f64,
}

impl ClosestApproaches {
    /// Nothing approached yet.
    pub const NONE: Self = Self {
        obstacle: f64::INFINITY,
        obstacle_autonomous: f64::INFINITY,
        robot_autonomous: f64::INFINITY,
    };

    /// Takes in one step at `obstacle` m from the nearest obstacle centre and
    /// `robot` m from the nearest other robot; `autonomous` when no human
    /// task drove it.
    pub fn update(&mut self, obstacle: f64, robot: f64, autonomous: bool) {
        self.obstacle = self.obstacle.min(obstacle);
        if autonomous {
            self.obstacle_autonomous = self.obstacle_autonomous.min(obstacle);
            self.robot_autonomous = self.robot_autonomous.min(robot);
        }
    }
}

/// When each rule started firing (s), oldest first.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TriggerTimes {
    /// HDDM threshold crossings.
    pub hddm: Vec<f64>,
    /// Baseline firings.
    pub baseline: Vec<f64>,
}

/// Everything a run produced besides the per-tick record.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The HDDM threshold used (m), whatever the trigger.
    pub threshold: ThresholdSolution,
    /// Per-robot results, robot 1 first.
    pub robots: Vec<RobotResult>,
    /// States published by robots.
    pub sent: u64,
    /// What the station received.
    pub received: MessageCounts,
    /// Commands.
    pub commands: CommandCounts,
    /// Every alert the station raised, with its waiting times and outcome.
    pub alerts: Vec<swarm_station::alerts::AlertRecord>,
}

impl RunOutcome {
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

#[cfg(test)]
mod tests {
    use swarm_runtime::msg::Header;

    use super::*;

    #[test]
    fn kinds_keep_their_csv_names() {
        assert_eq!(EventKind::CommandApplied.as_str(), "command_applied");
        assert_eq!(EventKind::RequestWithdrawn.as_str(), "request_withdrawn");
    }

    #[test]
    fn an_applied_command_is_the_same_event_from_the_robot_and_from_its_ack() {
        let cmd = InterventionCommand {
            header: Header { robot: 2, t: 6.0, ..Header::default() },
            command_id: 7,
            ..InterventionCommand::default()
        };
        let mut counts = CommandCounts::default();
        let robot = command_event(6.25, &cmd, &CommandOutcome::Applied, &mut counts);
        let ack = CommandAck::new(
            Header { robot: 2, t: 6.25, ..Header::default() },
            &cmd,
            AckOutcome::Applied,
            0,
            "",
        );
        let station = ack_event(&ack, &mut counts);
        assert_eq!((robot.kind, robot.robot, robot.t), (station.kind, station.robot, station.t));
        assert_eq!(counts.applied, 2);
        assert_eq!(station.detail, "command 7");
    }
}

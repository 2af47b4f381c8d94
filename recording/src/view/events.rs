//! The run's events as `foxglove.Log` lines (the Log panel): requests
//! raised and withdrawn, commands, acks, human tasks ending, robots lost
//! and back.
//!
//! Each event is written once: a command the operator re-sends until its
//! ack arrives is logged the first time its id is seen, and the station's
//! periodic status only when its set of lost robots changes. One `Log` is
//! kept and rewritten in place, so an event allocates nothing once its
//! text has fit once.

use std::fmt::Write as _;

use foxglove::messages::{Log, Timestamp, log::Level};
use swarm_runtime::msg::{
    AckOutcome, CommandAck, HumanTaskStatus, InterventionCommand, InterventionRequest,
    RequestAction, STATUS_MAX_ROBOTS, StationStatus,
};

use super::scene::TaskEnd;

/// The event log's state: what was logged already.
#[derive(Debug)]
pub(super) struct EventLog {
    log: Log,
    /// The latest command id logged per robot (0: none yet).
    last_command: Vec<u64>,
    /// The station's lost robots as last logged.
    lost: [u64; 4],
}

impl EventLog {
    /// The log of a swarm of `robots` robots.
    pub fn new(robots: usize) -> Self {
        Self { log: Log::default(), last_command: vec![0; robots], lost: [0; 4] }
    }

    /// A request raised or withdrawn.
    pub fn request(&mut self, request: &InterventionRequest, at: Timestamp) {
        let (robot, episode) = (request.header.robot, request.episode);
        match request.action {
            RequestAction::Raise => self.entry(at, Level::Warning, "station", |m| {
                write!(
                    m,
                    "robot {robot} episode {episode}: request raised: Z {:.2} m reached the \
                     threshold {:.2} m at ({:.2}, {:.2})",
                    request.decision_info,
                    request.threshold,
                    request.position[0],
                    request.position[1]
                )
            }),
            RequestAction::Withdraw => self.entry(at, Level::Info, "station", |m| {
                write!(m, "robot {robot} episode {episode}: request withdrawn, the robot recovered")
            }),
        }
    }

    /// A command to robot `index` (0-based); false (no entry) for a re-send.
    pub fn command(&mut self, index: usize, command: &InterventionCommand, at: Timestamp) -> bool {
        if self.last_command[index] == command.command_id {
            return false;
        }
        self.last_command[index] = command.command_id;
        let robot = command.header.robot;
        self.entry(at, Level::Info, "operator", |m| write!(m, "robot {robot}: {command}"));
        true
    }

    /// A robot's ack; a duplicate (the ack of a re-send) is a debug line.
    pub fn ack(&mut self, ack: &CommandAck, at: Timestamp) {
        let id = ack.command_id;
        let name = Robot(ack.header.robot);
        match ack.outcome {
            AckOutcome::Applied => {
                self.entry(at, Level::Info, name, |m| write!(m, "command {id} applied"))
            }
            AckOutcome::Duplicate => self.entry(at, Level::Debug, name, |m| {
                write!(m, "command {id} seen before (a re-send), nothing changed")
            }),
            AckOutcome::Rejected => self.entry(at, Level::Error, name, |m| {
                write!(m, "command {id} rejected: {}", ack.reason_str())
            }),
        }
    }

    /// The end of robot `robot`'s human task.
    pub fn task_end(&mut self, robot: u32, end: TaskEnd, at: Timestamp) {
        let (id, how) = match end.status {
            HumanTaskStatus::Done => (end.command_id, "done: the waypoint is reached"),
            HumanTaskStatus::Aborted => (end.command_id, "aborted: it ran out of time"),
            _ => (end.command_id, "cancelled by the operator"),
        };
        self.entry(at, Level::Info, Robot(robot), |m| write!(m, "human task of command {id} {how}"))
    }

    /// The robots the station lost or got back since the last status;
    /// false (no entry) if nothing changed.
    pub fn status(&mut self, status: &StationStatus, at: Timestamp) -> bool {
        if status.lost_mask == self.lost {
            return false;
        }
        let before = StationStatus { lost_mask: self.lost, ..*status };
        self.lost = status.lost_mask;
        let changed = |robot: &u32| before.is_lost(*robot) != status.is_lost(*robot);
        let any_lost = (1..=STATUS_MAX_ROBOTS).filter(changed).any(|r| status.is_lost(r));
        let level = if any_lost { Level::Warning } else { Level::Info };
        self.entry(at, level, "station", |m| {
            for (n, robot) in (1..=STATUS_MAX_ROBOTS).filter(changed).enumerate() {
                let what = if status.is_lost(robot) { "lost (silent too long)" } else { "back" };
                let sep = if n == 0 { "" } else { "; " };
                write!(m, "{sep}robot {robot} {what}")?;
            }
            Ok(())
        });
        true
    }

    /// The latest entry.
    pub fn log(&self) -> &Log {
        &self.log
    }

    /// Rewrites the one `Log` in place.
    fn entry(
        &mut self,
        at: Timestamp,
        level: Level,
        name: impl std::fmt::Display,
        text: impl FnOnce(&mut String) -> std::fmt::Result,
    ) {
        let log = &mut self.log;
        log.timestamp = Some(at);
        log.level = level as i32;
        log.name.clear();
        log.message.clear();
        // Writing into a String cannot fail.
        let _ = write!(log.name, "{name}");
        let _ = text(&mut log.message);
    }
}

/// A robot as a log line's source name: `robot 2`.
struct Robot(u32);

impl std::fmt::Display for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "robot {}", self.0)
    }
}

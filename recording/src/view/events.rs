//! The run's events as `foxglove.Log` lines (the Log panel): requests
//! raised and withdrawn, commands, acks, human tasks ending, robots lost
//! and back, alert changes and the station's replies to operator actions.
//!
//! Each event is written once: a command re-sent until its ack arrives is
//! logged the first time its id is seen, the station's periodic status only
//! when its set of lost robots changes, a reply only if it differs from the
//! one last logged for its operator (a re-sent action is answered again
//! alike), and a snapshot entry of an alert (nothing changed) not at all.
//! One `Log` is kept and rewritten in place, so an event allocates nothing
//! once its text has fit once (and its operator has been seen once).
//!
//! Levels: an alert change that leaves the alert waiting for someone
//! (raised, escalated, given back, its claim run out) or unanswered for
//! good (expired) takes the alert's tier (warning, error); a claim, an
//! answer or a retraction is info, a renewed claim debug. An accepted
//! action is info (a snapshot request debug), a refused one a warning.

use std::collections::HashMap;
use std::fmt::{self, Write as _};

use foxglove::messages::{Log, Timestamp, log::Level};
use swarm_runtime::msg::{
    AckOutcome, ActionCode, ActionReply, AlertCause, AlertUpdate, ChangeCode, CommandAck,
    HumanTaskStatus, InterventionCommand, InterventionRequest, OperatorName, ProcessChange,
    ProcessEvent, RefusalCode, RequestAction, ResponseCode, RetractCode, RobotSet, StationStatus,
    Tier,
};

use super::scene::TaskEnd;

/// The event log's state: what was logged already.
#[derive(Debug)]
pub(super) struct EventLog {
    log: Log,
    /// The latest command id logged per robot (0: none yet).
    last_command: Vec<u64>,
    /// The station's lost robots as last logged.
    lost: RobotSet,
    /// Per operator, the reply last logged.
    last_reply: HashMap<OperatorName, ReplyKey>,
}

/// What tells a reply from the one before it (its header, the station's
/// count, differs for every reply, also a repeated one).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ReplyKey {
    request: u64,
    action: ActionCode,
    accepted: bool,
    refusal: RefusalCode,
}

impl EventLog {
    /// The log of a swarm of `robots` robots.
    pub fn new(robots: usize) -> Self {
        Self {
            log: Log::default(),
            last_command: vec![0; robots],
            lost: RobotSet::new(),
            last_reply: HashMap::new(),
        }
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
            RequestAction::Forecast => self.entry(at, Level::Info, "station", |m| {
                write!(
                    m,
                    "robot {robot} episode {episode}: pre-alert: P(crossing within 5 s) {:.0} %, \
                     Z {:.2} m of {:.2} m",
                    100.0 * request.p_within_5s,
                    request.decision_info,
                    request.threshold
                )
            }),
            RequestAction::ForecastCleared => self.entry(at, Level::Info, "station", |m| {
                write!(
                    m,
                    "robot {robot} episode {episode}: pre-alert cleared, the forecast fell back"
                )
            }),
        }
    }

    /// The launcher's word on a process that died: a warning when it
    /// restarts, an error when it is given up.
    pub fn process(&mut self, event: &ProcessEvent, at: Timestamp) {
        let level = match event.change {
            ProcessChange::Restarting => Level::Warning,
            ProcessChange::GivenUp => Level::Error,
        };
        self.entry(at, level, "launcher", |m| write!(m, "{event}"));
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
        let changed = status.lost.symmetric_difference(&self.lost);
        if changed.is_empty() {
            return false;
        }
        self.lost = status.lost;
        let any_lost = changed.iter().any(|r| status.lost.contains(r));
        let level = if any_lost { Level::Warning } else { Level::Info };
        self.entry(at, level, "station", |m| {
            for (n, robot) in changed.iter().enumerate() {
                let what =
                    if status.lost.contains(robot) { "lost (silent too long)" } else { "back" };
                let sep = if n == 0 { "" } else { "; " };
                write!(m, "{sep}robot {robot} {what}")?;
            }
            Ok(())
        });
        true
    }

    /// A change of an alert; false (no entry) for a snapshot entry.
    pub fn alert(&mut self, alert: &AlertUpdate, at: Timestamp) -> bool {
        let (id, by) = (alert.id, By(alert.by));
        let waiting = tier_level(alert.tier);
        match alert.change {
            ChangeCode::Snapshot => return false,
            ChangeCode::Raised => self.entry(at, waiting, "station", |m| {
                write!(
                    m,
                    "alert {id} raised, {} tier, {}: {}",
                    tier_name(alert.tier),
                    cause_text(alert.cause),
                    alert.title_str()
                )?;
                match alert.message_str() {
                    "" => Ok(()),
                    message => write!(m, " - {message}"),
                }
            }),
            ChangeCode::Claimed => self.entry(at, Level::Info, "station", |m| {
                write!(m, "alert {id} claimed{by} until {:.1} s", alert.until)
            }),
            ChangeCode::Renewed => self.entry(at, Level::Debug, "station", |m| {
                write!(m, "alert {id}: claim{by} renewed until {:.1} s", alert.until)
            }),
            ChangeCode::Released => self.entry(at, waiting, "station", |m| {
                write!(m, "alert {id} given back{by}, open again")
            }),
            ChangeCode::LeaseExpired => self.entry(at, waiting, "station", |m| {
                write!(m, "alert {id}: the claim ran out, open again")
            }),
            ChangeCode::Escalated => self.entry(at, waiting, "station", |m| {
                write!(
                    m,
                    "alert {id} escalated to {} tier: unclaimed too long",
                    tier_name(alert.tier)
                )
            }),
            ChangeCode::Responded => self.entry(at, Level::Info, "station", |m| {
                let answer = Answer(alert.response, alert.waypoint);
                write!(m, "alert {id} answered{by}: {answer} (command {})", alert.command_id)
            }),
            ChangeCode::Retracted => self.entry(at, Level::Info, "station", |m| {
                write!(m, "alert {id} retracted: ")?;
                match alert.retract {
                    RetractCode::Recovered => write!(m, "the robot recovered"),
                    RetractCode::Superseded => write!(m, "superseded by {}", alert.superseded_by),
                    RetractCode::TaskEnded => write!(m, "the human task ended"),
                    RetractCode::HandedBack => write!(m, "handed back to the robot's own shard"),
                    RetractCode::None => write!(m, "no reason given"),
                }
            }),
            ChangeCode::Expired => self.entry(at, waiting, "station", |m| {
                write!(m, "alert {id} expired: the run ended before anyone answered")
            }),
        }
        true
    }

    /// The station's reply to an operator's action; false (no entry) for a
    /// repeat of the reply last logged for the same operator.
    pub fn reply(&mut self, reply: &ActionReply, at: Timestamp) -> bool {
        let key = ReplyKey {
            request: reply.request,
            action: reply.action,
            accepted: reply.accepted,
            refusal: reply.refusal,
        };
        if self.last_reply.insert(reply.operator, key) == Some(key) {
            return false;
        }
        let level = match (reply.accepted, reply.action) {
            (false, _) => Level::Warning,
            (true, ActionCode::Snapshot) => Level::Debug,
            (true, _) => Level::Info,
        };
        let request = reply.request;
        self.entry(at, level, Operator(reply.operator), |m| {
            write!(m, "request {request}: {} ", Asked(reply))?;
            if reply.accepted {
                write!(m, "accepted")?;
            } else {
                write!(m, "refused ({:?})", reply.refusal)?;
            }
            match reply.text_str() {
                "" => Ok(()),
                text => write!(m, ": {text}"),
            }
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
        name: impl fmt::Display,
        text: impl FnOnce(&mut String) -> fmt::Result,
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

impl fmt::Display for Robot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "robot {}", self.0)
    }
}

/// An operator as a log line's source name: `operator ana`.
struct Operator(OperatorName);

impl fmt::Display for Operator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            f.write_str("operator (no name)")
        } else {
            write!(f, "operator {}", self.0)
        }
    }
}

/// ` by ana`, or nothing for no operator.
struct By(OperatorName);

impl fmt::Display for By {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() { Ok(()) } else { write!(f, " by {}", self.0) }
    }
}

/// An answer to an alert, with its waypoint where it has one.
struct Answer(ResponseCode, [f64; 2]);

impl fmt::Display for Answer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [x, y] = self.1;
        match self.0 {
            ResponseCode::InterveneSuggested => f.write_str("intervene at the suggested waypoint"),
            ResponseCode::InterveneAt => write!(f, "intervene at ({x:.2}, {y:.2})"),
            ResponseCode::Supervise => f.write_str("supervise"),
            ResponseCode::Cancel => f.write_str("cancel the human task"),
            ResponseCode::None => f.write_str("no answer"),
        }
    }
}

/// What a reply says the operator asked for.
struct Asked<'a>(&'a ActionReply);

impl fmt::Display for Asked<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (reply, alert) = (self.0, self.0.alert);
        match reply.action {
            ActionCode::Claim => write!(f, "claim {alert}"),
            ActionCode::Release => write!(f, "give back {alert}"),
            ActionCode::Respond => {
                write!(f, "answer {alert}: {}", Answer(reply.response, reply.waypoint))
            }
            ActionCode::HoldAll => f.write_str("hold all robots"),
            ActionCode::ReleaseAll => f.write_str("release the hold"),
            ActionCode::Snapshot => f.write_str("snapshot of the open alerts"),
        }
    }
}

/// The log level of an alert of `tier` that waits for someone.
fn tier_level(tier: Tier) -> Level {
    match tier {
        Tier::Info => Level::Info,
        Tier::Warning => Level::Warning,
        Tier::Error => Level::Error,
    }
}

fn tier_name(tier: Tier) -> &'static str {
    match tier {
        Tier::Info => "info",
        Tier::Warning => "warning",
        Tier::Error => "error",
    }
}

fn cause_text(cause: AlertCause) -> &'static str {
    match cause {
        AlertCause::Crossing => "decision information crossed the threshold",
        AlertCause::Lost => "robot lost",
        AlertCause::TaskTimedOut => "human task ran out of time",
        AlertCause::TaskRejected => "the robot refused the command",
        AlertCause::Forecast => "the forecast expects a crossing soon",
    }
}

//! One alert: a decision the station asks a person to take about one robot.
//!
//! An [`Alert`] carries what a console shows (tier, title, message, the
//! readings that raised it) and what a person may answer
//! ([`AllowedResponses`]); its [`AlertState`] is changed only by the
//! arbiter. An alert in a final state (responded, retracted, expired) never
//! changes again, so its [`AlertRecord`] is settled.

use serde::{Serialize, Serializer};
use swarm_runtime::scenario::Point;

use super::time::Seconds;

/// Identity of an alert: the wire type, so the id a console shows and
/// sends back is the one the arbiter keeps (see its docs for why a struct
/// of integers).
pub use swarm_runtime::msg::AlertId;
/// How urgent an alert is; ordered, `Error` highest (the wire type).
pub use swarm_runtime::msg::Tier;

/// How a human task failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskFailure {
    /// The task ran out of time before reaching its waypoint.
    TimedOut,
    /// The robot refused the command.
    Rejected,
}

/// What raised an alert.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// The robot's decision information crossed the threshold.
    Crossing,
    /// The robot went silent while a decision about it was pending.
    Lost,
    /// The human task answering the episode failed.
    TaskFailed(TaskFailure),
    /// The station's forecast: the decision information is likely to reach
    /// the threshold soon (the info-tier pre-alert).
    Forecast,
}

/// The readings an alert shows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AlertParameters {
    /// Decision information Z when the alert was raised (m).
    pub decision_info: f64,
    /// Threshold Z is compared with (m).
    pub threshold: f64,
    /// The robot's position when the alert was raised (m).
    pub position: Point,
    /// The scenario's waypoint for this robot, if it suggests one.
    pub suggested_waypoint: Option<Point>,
}

/// What a person may answer, without its data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ResponseKind {
    /// Run the human task to the scenario's suggested waypoint.
    InterveneSuggested,
    /// Run the human task to a waypoint the person picks.
    InterveneAt,
    /// Leave the robot to its own tasks.
    Supervise,
    /// End the robot's running human task.
    Cancel,
}

impl ResponseKind {
    const ALL: [ResponseKind; 4] = [
        ResponseKind::InterveneSuggested,
        ResponseKind::InterveneAt,
        ResponseKind::Supervise,
        ResponseKind::Cancel,
    ];

    fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// A person's answer to an alert.
#[derive(Debug, Clone, Copy, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Response {
    /// Run the human task to the scenario's suggested waypoint.
    InterveneSuggested,
    /// Run the human task to this waypoint (m).
    InterveneAt(Point),
    /// Leave the robot to its own tasks.
    Supervise,
    /// End the robot's running human task.
    Cancel,
}

impl Response {
    /// The kind of answer.
    pub fn kind(&self) -> ResponseKind {
        match self {
            Response::InterveneSuggested => ResponseKind::InterveneSuggested,
            Response::InterveneAt(_) => ResponseKind::InterveneAt,
            Response::Supervise => ResponseKind::Supervise,
            Response::Cancel => ResponseKind::Cancel,
        }
    }
}

/// Two responses are the same when their waypoints have the same bits: a
/// re-sent request must compare equal to itself even if its waypoint is
/// NaN, which plain float equality would deny.
impl PartialEq for Response {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Response::InterveneAt(a), Response::InterveneAt(b)) => {
                a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits()
            }
            _ => self.kind() == other.kind(),
        }
    }
}

/// The set of answers an alert allows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AllowedResponses(u8);

impl AllowedResponses {
    /// The set of `kinds`.
    pub fn of(kinds: &[ResponseKind]) -> Self {
        Self(kinds.iter().fold(0, |bits, k| bits | k.bit()))
    }

    /// The set plus `kind`.
    #[must_use]
    pub fn with(self, kind: ResponseKind) -> Self {
        Self(self.0 | kind.bit())
    }

    /// Whether `kind` is allowed.
    pub fn contains(self, kind: ResponseKind) -> bool {
        self.0 & kind.bit() != 0
    }

    /// The allowed kinds, in the order of [`ResponseKind`].
    pub fn iter(self) -> impl Iterator<Item = ResponseKind> {
        ResponseKind::ALL.into_iter().filter(move |k| self.contains(*k))
    }
}

impl Serialize for AllowedResponses {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.iter())
    }
}

/// Why an alert was taken back without an answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RetractReason {
    /// The robot recovered before anyone answered.
    Recovered,
    /// A newer alert about the same robot replaced it.
    Superseded {
        /// The alert that replaced it.
        by: AlertId,
    },
    /// The human task it was about ended.
    TaskEnded,
    /// This shard had taken the robot over from its lost shard, which is
    /// back: the robot's own shard decides about it again.
    HandedBack,
}

/// Where an alert stands.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AlertState {
    /// Waiting for someone to claim or answer it.
    Open,
    /// An operator has it until its lease runs out.
    Claimed {
        /// The operator's name.
        by: String,
        /// When the lease runs out unless renewed.
        until: Seconds,
    },
    /// Answered (final).
    Responded {
        /// The operator who answered.
        by: String,
        /// The answer.
        response: Response,
        /// When.
        at: Seconds,
        /// The command the answer produced.
        command_id: u64,
    },
    /// Taken back without an answer (final).
    Retracted {
        /// Why.
        reason: RetractReason,
        /// When.
        at: Seconds,
    },
    /// Still unanswered when the run ended (final).
    Expired {
        /// When.
        at: Seconds,
    },
}

impl AlertState {
    /// Whether the state never changes again.
    pub fn is_final(&self) -> bool {
        matches!(
            self,
            AlertState::Responded { .. }
                | AlertState::Retracted { .. }
                | AlertState::Expired { .. }
        )
    }

    /// The operator holding the alert, while it is claimed.
    pub fn holder(&self) -> Option<&str> {
        match self {
            AlertState::Claimed { by, .. } => Some(by),
            _ => None,
        }
    }
}

/// An alert, as a console shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alert {
    /// Identity.
    pub id: AlertId,
    /// Urgency.
    pub tier: Tier,
    /// What raised it.
    pub cause: Cause,
    /// Whether it was raised to `Error` for waiting unclaimed (at most once).
    pub escalated: bool,
    /// One line.
    pub title: String,
    /// What happened and what the person may do.
    pub message: String,
    /// The readings behind it.
    pub parameters: AlertParameters,
    /// What a person may answer.
    pub allowed: AllowedResponses,
    /// When it was raised.
    pub raised_at: Seconds,
    /// When an operator first took it (claim or answer); kept for the record.
    pub first_claimed_at: Option<Seconds>,
    /// Where it stands.
    pub state: AlertState,
}

/// How an alert ended, for the record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Not final yet.
    Pending,
    /// Answered.
    Responded,
    /// Retracted: the robot recovered.
    Recovered,
    /// Retracted: a newer alert replaced it.
    Superseded,
    /// Retracted: the human task it was about ended.
    TaskEnded,
    /// Retracted: the robot went back to its own shard.
    HandedBack,
    /// Unanswered when the run ended.
    Expired,
}

/// The time an alert waited for a person, for `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlertRecord {
    /// Identity.
    pub id: AlertId,
    /// Final (or current) urgency.
    pub tier: Tier,
    /// What raised it.
    pub cause: Cause,
    /// When it was raised.
    pub raised_at: Seconds,
    /// From raise to the first claim (or the answer that claimed it).
    pub time_to_claim: Option<Seconds>,
    /// From raise to the answer.
    pub time_to_respond: Option<Seconds>,
    /// Who answered.
    pub responded_by: Option<String>,
    /// How it ended.
    pub outcome: Outcome,
}

impl Alert {
    /// The alert's record as it stands.
    pub fn record(&self) -> AlertRecord {
        let (outcome, time_to_respond, responded_by) = match &self.state {
            AlertState::Open | AlertState::Claimed { .. } => (Outcome::Pending, None, None),
            AlertState::Responded { by, at, .. } => {
                (Outcome::Responded, Some(*at - self.raised_at), Some(by.clone()))
            }
            AlertState::Retracted { reason, .. } => {
                let outcome = match reason {
                    RetractReason::Recovered => Outcome::Recovered,
                    RetractReason::Superseded { .. } => Outcome::Superseded,
                    RetractReason::TaskEnded => Outcome::TaskEnded,
                    RetractReason::HandedBack => Outcome::HandedBack,
                };
                (outcome, None, None)
            }
            AlertState::Expired { .. } => (Outcome::Expired, None, None),
        };
        AlertRecord {
            id: self.id,
            tier: self.tier,
            cause: self.cause,
            raised_at: self.raised_at,
            time_to_claim: self.first_claimed_at.map(|at| at - self.raised_at),
            time_to_respond,
            responded_by,
            outcome,
        }
    }
}

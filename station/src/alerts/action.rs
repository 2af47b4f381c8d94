//! Operator actions and the station's answers to them.
//!
//! Every [`OperatorAction`] names its operator and carries a request id; the
//! arbiter answers each with one [`ActionReply`]: accepted, or refused with
//! a typed [`Refusal`] a console can act on (who holds the alert, who
//! answered it, which waypoint rule failed). The same (operator, request id)
//! is applied once; asking again gets the first answer again, and reusing
//! the id for a different action is refused, so an operator that restarts
//! its request counter learns it at once instead of getting stale answers.

use serde::Serialize;

use super::alert::{AlertId, Response, ResponseKind, RetractReason};
use super::time::Seconds;
use super::waypoint::WaypointProblem;

/// Longest operator name, in bytes (the wire's rule).
pub const MAX_OPERATOR_NAME: usize = swarm_runtime::msg::OPERATOR_NAME_LEN;

/// What an operator asks for.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionKind {
    /// "I have this one": take the alert, or renew the lease on it.
    Claim(AlertId),
    /// Give a claimed alert back to everyone.
    Release(AlertId),
    /// Answer the alert.
    Respond {
        /// The alert.
        alert: AlertId,
        /// The answer.
        response: Response,
    },
    /// Every robot stops and holds its position until released.
    HoldAll,
    /// End the hold.
    ReleaseAll,
}

/// One action of one operator.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OperatorAction {
    /// The operator's name: 1 to [`MAX_OPERATOR_NAME`] ASCII letters,
    /// digits, `-` or `_` (it is one level of the action's key).
    pub operator: String,
    /// Unique per operator name, across the operator's restarts (e.g. the
    /// operator's start instant in ns plus a counter): the arbiter cannot
    /// tell a re-send from a reuse, so it refuses a reused id whose action
    /// differs ([`Refusal::RequestIdReused`]).
    pub request: u64,
    /// What it asks for.
    pub kind: ActionKind,
}

/// Why an action was refused.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum Refusal {
    /// The operator name is empty, too long or has characters a key level
    /// may not hold.
    #[error("operator name {name:?} is not 1..={MAX_OPERATOR_NAME} of [A-Za-z0-9_-]")]
    BadOperatorName {
        /// The name as given.
        name: String,
    },
    /// The request id was used before for a different action.
    #[error("request {request} was already used for another action")]
    RequestIdReused {
        /// The request id.
        request: u64,
    },
    /// No such alert.
    #[error("unknown alert {0}")]
    UnknownAlert(AlertId),
    /// Another operator holds the alert.
    #[error("alert {alert} is claimed by {by} until {until}")]
    ClaimedByOther {
        /// The alert.
        alert: AlertId,
        /// The holder.
        by: String,
        /// When the holder's lease runs out.
        until: Seconds,
    },
    /// The alert was answered.
    #[error("alert {alert} was already answered by {by}")]
    AlreadyResponded {
        /// The alert.
        alert: AlertId,
        /// Who answered.
        by: String,
        /// What they answered.
        response: Response,
    },
    /// The alert was taken back.
    #[error("alert {alert} was retracted ({reason:?})")]
    Retracted {
        /// The alert.
        alert: AlertId,
        /// Why.
        reason: RetractReason,
    },
    /// The run ended before the alert was answered.
    #[error("alert {alert} expired")]
    Expired {
        /// The alert.
        alert: AlertId,
    },
    /// Release of an alert the operator does not hold.
    #[error("alert {alert} is not claimed by you (holder: {holder:?})")]
    NotClaimedByYou {
        /// The alert.
        alert: AlertId,
        /// Who holds it, if anyone.
        holder: Option<String>,
    },
    /// The alert does not allow this answer.
    #[error("alert {alert} does not allow {response:?}")]
    NotAllowed {
        /// The alert.
        alert: AlertId,
        /// The refused kind of answer.
        response: ResponseKind,
    },
    /// The picked waypoint breaks a rule.
    #[error("alert {alert}: {problem}")]
    Waypoint {
        /// The alert.
        alert: AlertId,
        /// The rule it breaks.
        problem: WaypointProblem,
    },
    /// Hold-all while every robot already holds.
    #[error("every robot already holds (hold-all by {by})")]
    AlreadyHolding {
        /// Who started the hold.
        by: String,
    },
    /// Release-all while no hold is on.
    #[error("no hold to release")]
    NotHolding,
}

/// The station's answer to one action.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActionReply {
    /// The operator that asked.
    pub operator: String,
    /// Its request id.
    pub request: u64,
    /// What it asked for.
    pub kind: ActionKind,
    /// When the action was first applied (a repeat keeps this time).
    pub at: Seconds,
    /// Accepted, or why not.
    pub result: Result<(), Refusal>,
}

/// Whether `name` may name an operator.
pub fn valid_operator_name(name: &str) -> bool {
    swarm_runtime::msg::OperatorName::is_valid(name)
}

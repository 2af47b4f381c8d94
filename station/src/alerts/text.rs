//! What an alert says: its title and message, written once when it is
//! raised and extended when it escalates or supersedes another, so every
//! console shows the same words for the same alert.

use super::alert::{AlertId, AlertParameters, TaskFailure, Tier};
use super::time::Seconds;

/// Title and message of a threshold crossing.
pub(super) fn crossing(robot: u32, p: &AlertParameters, at: Seconds) -> (String, String) {
    let suggestion = match p.suggested_waypoint {
        Some(w) => format!("Suggested waypoint ({}, {}).", w[0], w[1]),
        None => "The scenario suggests no waypoint.".to_string(),
    };
    (
        format!("Robot {robot} needs a decision"),
        format!(
            "Decision information {:.3} m reached the threshold {:.3} m at ({:.2}, {:.2}), t = {at}. {suggestion}",
            p.decision_info, p.threshold, p.position[0], p.position[1]
        ),
    )
}

/// Title and message of the forecast's pre-alert about episode `episode`:
/// P(Z reaches the threshold within 5 s) is `p5`.
pub(super) fn forecast(
    robot: u32,
    episode: u32,
    p5: f64,
    p: &AlertParameters,
    at: Seconds,
) -> (String, String) {
    (
        format!("Robot {robot} may soon need a decision"),
        format!(
            "The forecast gives {:.0} % for decision information {:.3} m to reach the threshold {:.3} m within 5 s, at ({:.2}, {:.2}), t = {at}. Nothing has crossed yet: watch the robot; episode {episode}'s alert replaces this one if it crosses.",
            100.0 * p5,
            p.decision_info,
            p.threshold,
            p.position[0],
            p.position[1]
        ),
    )
}

/// Title and message of a robot lost while `waiting` was unanswered, or
/// (`waiting` none) while its human task of `episode` ran.
pub(super) fn lost(robot: u32, episode: u32, waiting: Option<AlertId>) -> (String, String) {
    let message = match waiting {
        Some(id) => format!(
            "Robot {robot} stopped reporting while alert {id} waited for an answer; a command is delivered once it is heard again."
        ),
        None => format!(
            "Robot {robot} stopped reporting during its human task of episode {episode}: cancel the task or let it run."
        ),
    };
    (format!("Robot {robot} lost"), message)
}

/// Title and message of a robot whose agent died beyond its restart
/// policy (`how`: what the launcher said).
pub(super) fn given_up(robot: u32, how: &str) -> (String, String) {
    (
        format!("Robot {robot} is gone"),
        format!(
            "Its agent died and will not be restarted ({how}): the robot stays where it stopped until someone sees to it."
        ),
    )
}

/// Title and message of a robot whose station shard is lost with no
/// standby to take it over.
pub(super) fn unsupervised(robot: u32, shard: &str) -> (String, String) {
    (
        format!("Robot {robot} is unsupervised"),
        format!(
            "Its station shard {shard} is lost and no standby takes it over: nobody watches the robot or can command it until someone sees to it."
        ),
    )
}

/// Title and message of a failed human task.
pub(super) fn task_failed(
    robot: u32,
    episode: u32,
    failure: TaskFailure,
    p: &AlertParameters,
) -> (String, String) {
    let (title, what) = match failure {
        TaskFailure::TimedOut => {
            (format!("Robot {robot}: human task timed out"), "ran out of time")
        }
        TaskFailure::Rejected => {
            (format!("Robot {robot} rejected its command"), "was refused by the robot")
        }
    };
    (
        title,
        format!(
            "The human task of episode {episode} {what}; the robot is at ({:.2}, {:.2}) with decision information {:.3} m.",
            p.position[0], p.position[1], p.decision_info
        ),
    )
}

/// What a superseding alert adds to its message.
pub(super) fn supersedes(old: AlertId, tier: Tier) -> String {
    format!(" Supersedes alert {old} ({tier:?} tier).")
}

/// What an escalated alert adds to its message.
pub(super) fn escalated(delay: Seconds) -> String {
    format!(" Unclaimed for {delay}: escalated to error tier.")
}

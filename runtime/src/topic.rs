//! Topic names: one [`Topic`] value names a stream once.
//!
//! Every transport derives its name from [`Topic::path`]: the iceoryx2
//! service name on one host, the zenoh key expression across hosts. The
//! path is `swarm/<swarm>/...` where `<swarm>` is the scenario name, so two
//! scenarios never share a stream. [`Topic::parse`] is the exact inverse of
//! [`Topic::path`] (for `swarm topic echo TOPIC`): for every topic `t` with
//! a robot id >= 1, `Topic::parse(s, &t.path(s)) == Some(t)`.

use std::fmt;

/// A stream of the swarm. Robot ids are 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// `RobotState` of one robot, every control step.
    RobotState(u32),
    /// `InterventionCommand`s for one robot.
    Command(u32),
    /// `CommandAck`s of one robot.
    CommandAck(u32),
    /// `InterventionRequest`s from the station (all robots).
    Request,
    /// `StationStatus` from the station.
    Status,
    /// Event: wakes the station (something arrived for it).
    StationWake,
    /// Event: wakes the operator (a request arrived).
    OperatorWake,
}

/// Which stream a [`Topic`] is, without its robot id (to pick the message
/// type, e.g. in `swarm topic echo`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TopicKind {
    /// [`Topic::RobotState`].
    RobotState,
    /// [`Topic::Command`].
    Command,
    /// [`Topic::CommandAck`].
    CommandAck,
    /// [`Topic::Request`].
    Request,
    /// [`Topic::Status`].
    Status,
    /// [`Topic::StationWake`] (an event).
    StationWake,
    /// [`Topic::OperatorWake`] (an event).
    OperatorWake,
}

impl Topic {
    /// The stream's path in the namespace of `swarm`:
    /// `swarm/<swarm>/robot/<id>/state`, `.../robot/<id>/command`,
    /// `.../robot/<id>/ack`, `swarm/<swarm>/station/request`,
    /// `swarm/<swarm>/station/status`, `swarm/<swarm>/station/wake`,
    /// `swarm/<swarm>/operator/wake`.
    pub fn path(&self, swarm: &str) -> String {
        match self {
            Topic::RobotState(id) => format!("swarm/{swarm}/robot/{id}/state"),
            Topic::Command(id) => format!("swarm/{swarm}/robot/{id}/command"),
            Topic::CommandAck(id) => format!("swarm/{swarm}/robot/{id}/ack"),
            Topic::Request => format!("swarm/{swarm}/station/request"),
            Topic::Status => format!("swarm/{swarm}/station/status"),
            Topic::StationWake => format!("swarm/{swarm}/station/wake"),
            Topic::OperatorWake => format!("swarm/{swarm}/operator/wake"),
        }
    }

    /// The topic whose [`Topic::path`] in `swarm` is `path`; `None` for any
    /// other string (another swarm, robot id 0 or not a number, unknown
    /// stream).
    pub fn parse(swarm: &str, path: &str) -> Option<Topic> {
        let rest = path
            .strip_prefix("swarm/")?
            .strip_prefix(swarm)?
            .strip_prefix('/')?;
        let parts: Vec<&str> = rest.split('/').collect();
        match parts.as_slice() {
            ["robot", id, stream] => {
                // Only the canonical decimal form, so parse stays the inverse of path.
                if id.is_empty() || id.starts_with('0') || !id.bytes().all(|b| b.is_ascii_digit()) {
                    return None;
                }
                let id: u32 = id.parse().ok()?;
                match *stream {
                    "state" => Some(Topic::RobotState(id)),
                    "command" => Some(Topic::Command(id)),
                    "ack" => Some(Topic::CommandAck(id)),
                    _ => None,
                }
            }
            ["station", "request"] => Some(Topic::Request),
            ["station", "status"] => Some(Topic::Status),
            ["station", "wake"] => Some(Topic::StationWake),
            ["operator", "wake"] => Some(Topic::OperatorWake),
            _ => None,
        }
    }

    /// Which stream the topic is.
    pub fn kind(&self) -> TopicKind {
        match self {
            Topic::RobotState(_) => TopicKind::RobotState,
            Topic::Command(_) => TopicKind::Command,
            Topic::CommandAck(_) => TopicKind::CommandAck,
            Topic::Request => TopicKind::Request,
            Topic::Status => TopicKind::Status,
            Topic::StationWake => TopicKind::StationWake,
            Topic::OperatorWake => TopicKind::OperatorWake,
        }
    }

    /// Whether the topic is an event (notifier/listener) rather than a
    /// message stream (publisher/subscriber).
    pub fn is_event(&self) -> bool {
        matches!(self, Topic::StationWake | Topic::OperatorWake)
    }

    /// The robot the topic belongs to, if it is a per-robot topic.
    pub fn robot(&self) -> Option<u32> {
        match self {
            Topic::RobotState(id) | Topic::Command(id) | Topic::CommandAck(id) => Some(*id),
            _ => None,
        }
    }
}

impl fmt::Display for Topic {
    /// The path relative to the swarm, e.g. `robot/3/state`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let full = self.path("");
        f.write_str(full.strip_prefix("swarm//").unwrap_or(&full))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_are_as_documented() {
        assert_eq!(
            Topic::RobotState(3).path("paper"),
            "swarm/paper/robot/3/state"
        );
        assert_eq!(
            Topic::Command(1).path("paper"),
            "swarm/paper/robot/1/command"
        );
        assert_eq!(Topic::CommandAck(2).path("p"), "swarm/p/robot/2/ack");
        assert_eq!(Topic::Request.path("p"), "swarm/p/station/request");
        assert_eq!(Topic::Status.path("p"), "swarm/p/station/status");
        assert_eq!(Topic::StationWake.path("p"), "swarm/p/station/wake");
        assert_eq!(Topic::OperatorWake.path("p"), "swarm/p/operator/wake");
        assert_eq!(Topic::RobotState(3).to_string(), "robot/3/state");
    }

    #[test]
    fn parse_rejects_foreign_and_malformed() {
        for bad in [
            "swarm/other/robot/1/state",
            "swarm/paper/robot/0/state",
            "swarm/paper/robot/01/state",
            "swarm/paper/robot/+1/state",
            "swarm/paper/robot/x/state",
            "swarm/paper/robot/1/state/extra",
            "swarm/paper/robot/1/pose",
            "swarm/paper/station/other",
            "swarm/paperx/station/status",
            "swarm/paper",
            "",
        ] {
            assert_eq!(Topic::parse("paper", bad), None, "{bad}");
        }
    }
}

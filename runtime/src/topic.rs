//! Topic names: one [`Topic`] value names a stream once.
//!
//! Every transport derives its name from [`Topic::path`]: the iceoryx2
//! service name on one host, the zenoh key expression across hosts. The
//! path is `swarm/<swarm>/...` where `<swarm>` is the scenario name, so two
//! scenarios never share a stream. [`Topic::parse`] is the exact inverse of
//! [`Topic::path`] (for `swarm topic echo TOPIC`): for every topic `t` with
//! a robot id >= 1, `Topic::parse(s, &t.path(s)) == Some(t)`.
//!
//! [`BenchTopic`] names the streams of `swarm bench latency` apart from
//! [`Topic`] (a deployment never uses them, and code that matches on every
//! deployment topic need not know them): `swarm/<swarm>/bench/<bytes>/...`,
//! with the same inverse law for payload sizes >= 1.

use std::fmt;

use crate::msg::OperatorName;
use crate::shard::Shard;

/// A stream of the swarm. Robot ids are 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// `RobotState` of one robot, every control step.
    RobotState(u32),
    /// `InterventionCommand`s for one robot.
    Command(u32),
    /// `CommandAck`s of one robot.
    CommandAck(u32),
    /// `DecisionState`s of one robot, from the station, one per sample it ingests.
    Decision(u32),
    /// `InterventionRequest`s from a station shard (all its robots).
    Request(Shard),
    /// `StationStatus` from a station shard (also its heartbeat).
    Status(Shard),
    /// `AlertUpdate`s from a station shard: every change of every alert it owns.
    Alerts(Shard),
    /// `ActionReply`s from a station shard: one per operator action it takes.
    Reply(Shard),
    /// `OperatorAction`s of one operator, on a key of its own (so the
    /// bridge and access rules know which host may send them).
    OperatorAction(OperatorName),
    /// `ProcessEvent`s from the launcher: a process restarted or given up.
    Supervision,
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
    /// [`Topic::Decision`].
    Decision,
    /// [`Topic::Request`].
    Request,
    /// [`Topic::Status`].
    Status,
    /// [`Topic::Alerts`].
    Alerts,
    /// [`Topic::Reply`].
    Reply,
    /// [`Topic::OperatorAction`].
    OperatorAction,
    /// [`Topic::Supervision`].
    Supervision,
    /// [`Topic::StationWake`] (an event).
    StationWake,
    /// [`Topic::OperatorWake`] (an event).
    OperatorWake,
}

/// Runs `$body` with the type name `$T` bound to the message type of the
/// [`TopicKind`] `$kind`, or `$events` for an event topic (which carries no
/// messages): the one place that maps a stream to its wire type.
///
/// ```
/// use swarm_runtime::bus::Message;
/// use swarm_runtime::topic::Topic;
///
/// fn kind_of<T: Message>() -> &'static str {
///     T::KIND
/// }
/// let kind = swarm_runtime::by_message_type!(Topic::Command(2).kind(), T => Some(kind_of::<T>()), events => None);
/// assert_eq!(kind, Some("InterventionCommand"));
/// ```
#[macro_export]
macro_rules! by_message_type {
    ($kind:expr, $T:ident => $body:expr, events => $events:expr $(,)?) => {
        $crate::by_message_type!(@match $kind, $T, $body, $events;
            RobotState => RobotState,
            Command => InterventionCommand,
            CommandAck => CommandAck,
            Decision => DecisionState,
            Request => InterventionRequest,
            Status => StationStatus,
            Alerts => AlertUpdate,
            Reply => ActionReply,
            OperatorAction => OperatorAction,
            Supervision => ProcessEvent)
    };
    (@match $kind:expr, $T:ident, $body:expr, $events:expr; $($stream:ident => $msg:ident),*) => {
        match $kind {
            $($crate::topic::TopicKind::$stream => {
                type $T = $crate::msg::$msg;
                $body
            })*
            $crate::topic::TopicKind::StationWake | $crate::topic::TopicKind::OperatorWake => {
                $events
            }
        }
    };
}

impl Topic {
    /// The stream's path in the namespace of `swarm`:
    /// `swarm/<swarm>/robot/<id>/state`, `.../robot/<id>/command`,
    /// `.../robot/<id>/ack`, `.../robot/<id>/decision`, `swarm/<swarm>/station/request`,
    /// `swarm/<swarm>/station/status`, `swarm/<swarm>/station/alerts`,
    /// `swarm/<swarm>/station/reply`, `swarm/<swarm>/operator/<name>/action`,
    /// `swarm/<swarm>/launcher/events`, `swarm/<swarm>/station/wake`,
    /// `swarm/<swarm>/operator/wake`.
    pub fn path(&self, swarm: &str) -> String {
        match self {
            Topic::RobotState(id) => format!("swarm/{swarm}/robot/{id}/state"),
            Topic::Command(id) => format!("swarm/{swarm}/robot/{id}/command"),
            Topic::CommandAck(id) => format!("swarm/{swarm}/robot/{id}/ack"),
            Topic::Decision(id) => format!("swarm/{swarm}/robot/{id}/decision"),
            Topic::Request(s) => format!("swarm/{swarm}/{}request", station(*s)),
            Topic::Status(s) => format!("swarm/{swarm}/{}status", station(*s)),
            Topic::Alerts(s) => format!("swarm/{swarm}/{}alerts", station(*s)),
            Topic::Reply(s) => format!("swarm/{swarm}/{}reply", station(*s)),
            Topic::OperatorAction(name) => format!("swarm/{swarm}/operator/{name}/action"),
            Topic::Supervision => format!("swarm/{swarm}/launcher/events"),
            Topic::StationWake => format!("swarm/{swarm}/station/wake"),
            Topic::OperatorWake => format!("swarm/{swarm}/operator/wake"),
        }
    }

    /// The topic whose [`Topic::path`] in `swarm` is `path`; `None` for any
    /// other string (another swarm, robot id 0 or not a number, unknown
    /// stream).
    pub fn parse(swarm: &str, path: &str) -> Option<Topic> {
        let rest = path.strip_prefix("swarm/")?.strip_prefix(swarm)?.strip_prefix('/')?;
        let parts: Vec<&str> = rest.split('/').collect();
        match parts.as_slice() {
            ["robot", id, stream] => {
                let id: u32 = canonical(id)?;
                match *stream {
                    "state" => Some(Topic::RobotState(id)),
                    "command" => Some(Topic::Command(id)),
                    "ack" => Some(Topic::CommandAck(id)),
                    "decision" => Some(Topic::Decision(id)),
                    _ => None,
                }
            }
            ["station", "wake"] => Some(Topic::StationWake),
            ["station", stream] => station_topic(Shard::WHOLE, stream),
            ["station", k, stream] => station_topic(Shard::new(canonical(k)?)?, stream),
            ["operator", name, "action"] => OperatorName::new(name).ok().map(Topic::OperatorAction),
            ["launcher", "events"] => Some(Topic::Supervision),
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
            Topic::Decision(_) => TopicKind::Decision,
            Topic::Request(_) => TopicKind::Request,
            Topic::Status(_) => TopicKind::Status,
            Topic::Alerts(_) => TopicKind::Alerts,
            Topic::Reply(_) => TopicKind::Reply,
            Topic::OperatorAction(_) => TopicKind::OperatorAction,
            Topic::Supervision => TopicKind::Supervision,
            Topic::StationWake => TopicKind::StationWake,
            Topic::OperatorWake => TopicKind::OperatorWake,
        }
    }

    /// Whether the topic is an event (notifier/listener) rather than a
    /// message stream (publisher/subscriber).
    pub fn is_event(&self) -> bool {
        matches!(self, Topic::StationWake | Topic::OperatorWake)
    }

    /// The station shard the topic belongs to, if it is one of a station's
    /// own streams (request, status, alerts, reply).
    pub fn shard(&self) -> Option<Shard> {
        match self {
            Topic::Request(s) | Topic::Status(s) | Topic::Alerts(s) | Topic::Reply(s) => Some(*s),
            _ => None,
        }
    }

    /// The robot the topic belongs to, if it is a per-robot topic.
    pub fn robot(&self) -> Option<u32> {
        match self {
            Topic::RobotState(id)
            | Topic::Command(id)
            | Topic::CommandAck(id)
            | Topic::Decision(id) => Some(*id),
            _ => None,
        }
    }
}

/// The prefix of a shard's station streams: `station/` for the whole
/// station, `station/<k>/` for shard k.
fn station(shard: Shard) -> String {
    if shard.is_whole() { "station/".to_owned() } else { format!("station/{}/", shard.number()) }
}

/// The station stream `stream` of `shard`, if it is one.
fn station_topic(shard: Shard, stream: &str) -> Option<Topic> {
    match stream {
        "request" => Some(Topic::Request(shard)),
        "status" => Some(Topic::Status(shard)),
        "alerts" => Some(Topic::Alerts(shard)),
        "reply" => Some(Topic::Reply(shard)),
        _ => None,
    }
}

/// A number of a path in its canonical decimal form only (no sign, no
/// leading zero, not 0), so that parse stays the inverse of path.
fn canonical<N: std::str::FromStr>(digits: &str) -> Option<N> {
    if digits.is_empty() || digits.starts_with('0') || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// A stream of `swarm bench latency`, per message size in bytes (>= 1):
/// pings from the initiator, pongs from the echoer, and an event per
/// direction for the event path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BenchTopic {
    /// Pings (initiator to echoer).
    Ping(u32),
    /// Pongs (echoer to initiator).
    Pong(u32),
    /// Event: a ping was sent.
    PingWake(u32),
    /// Event: a pong was sent.
    PongWake(u32),
}

impl BenchTopic {
    /// `swarm/<swarm>/bench/<bytes>/ping`, `.../pong`, `.../ping-wake`,
    /// `.../pong-wake`.
    pub fn path(&self, swarm: &str) -> String {
        format!("swarm/{swarm}/bench/{}/{}", self.payload(), self.stream())
    }

    /// The last part of the path, which says the direction and kind.
    fn stream(&self) -> &'static str {
        match self {
            BenchTopic::Ping(_) => "ping",
            BenchTopic::Pong(_) => "pong",
            BenchTopic::PingWake(_) => "ping-wake",
            BenchTopic::PongWake(_) => "pong-wake",
        }
    }

    /// The inverse of [`BenchTopic::path`]; `None` for any other string.
    pub fn parse(swarm: &str, path: &str) -> Option<BenchTopic> {
        let rest = path.strip_prefix("swarm/")?.strip_prefix(swarm)?.strip_prefix("/bench/")?;
        let (n, stream) = rest.split_once('/')?;
        // Canonical decimal only, so parse stays the inverse of path.
        if n.is_empty() || n.starts_with('0') || !n.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let n: u32 = n.parse().ok()?;
        match stream {
            "ping" => Some(BenchTopic::Ping(n)),
            "pong" => Some(BenchTopic::Pong(n)),
            "ping-wake" => Some(BenchTopic::PingWake(n)),
            "pong-wake" => Some(BenchTopic::PongWake(n)),
            _ => None,
        }
    }

    /// Whether it is an event (notifier/listener).
    pub fn is_event(&self) -> bool {
        matches!(self, BenchTopic::PingWake(_) | BenchTopic::PongWake(_))
    }

    /// The message size in bytes.
    pub fn payload(&self) -> u32 {
        match self {
            BenchTopic::Ping(n)
            | BenchTopic::Pong(n)
            | BenchTopic::PingWake(n)
            | BenchTopic::PongWake(n) => *n,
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
        assert_eq!(Topic::RobotState(3).path("paper"), "swarm/paper/robot/3/state");
        assert_eq!(Topic::Command(1).path("paper"), "swarm/paper/robot/1/command");
        assert_eq!(Topic::CommandAck(2).path("p"), "swarm/p/robot/2/ack");
        assert_eq!(Topic::Decision(2).path("p"), "swarm/p/robot/2/decision");
        assert_eq!(Topic::parse("p", "swarm/p/robot/2/decision"), Some(Topic::Decision(2)));
        let whole = Shard::WHOLE;
        assert_eq!(Topic::Request(whole).path("p"), "swarm/p/station/request");
        assert_eq!(Topic::Status(whole).path("p"), "swarm/p/station/status");
        assert_eq!(Topic::StationWake.path("p"), "swarm/p/station/wake");
        assert_eq!(Topic::OperatorWake.path("p"), "swarm/p/operator/wake");
        assert_eq!(Topic::Alerts(whole).path("p"), "swarm/p/station/alerts");
        assert_eq!(Topic::Reply(whole).path("p"), "swarm/p/station/reply");
        let s3 = Shard::new(3).unwrap();
        assert_eq!(Topic::Status(s3).path("p"), "swarm/p/station/3/status");
        assert_eq!(Topic::Reply(s3).to_string(), "station/3/reply");
        let ana = Topic::OperatorAction(OperatorName::new("ana-1").unwrap());
        assert_eq!(ana.path("p"), "swarm/p/operator/ana-1/action");
        let mut every = vec![ana, Topic::StationWake];
        for shard in [whole, s3, Shard::new(Shard::MAX).unwrap()] {
            every.extend([
                Topic::Request(shard),
                Topic::Status(shard),
                Topic::Alerts(shard),
                Topic::Reply(shard),
            ]);
        }
        for t in every {
            assert_eq!(Topic::parse("p", &t.path("p")), Some(t));
            assert_eq!(t.shard().is_some(), t.kind() != TopicKind::OperatorAction && !t.is_event());
        }
        assert_eq!(Topic::RobotState(3).to_string(), "robot/3/state");
    }

    #[test]
    fn bench_topics_round_trip() {
        for n in [1, 64, 1024, 65536, 1048576, u32::MAX] {
            for topic in [
                BenchTopic::Ping(n),
                BenchTopic::Pong(n),
                BenchTopic::PingWake(n),
                BenchTopic::PongWake(n),
            ] {
                assert_eq!(BenchTopic::parse("bench", &topic.path("bench")), Some(topic));
                assert_eq!(BenchTopic::parse("other", &topic.path("bench")), None);
                assert_eq!(Topic::parse("bench", &topic.path("bench")), None);
                assert_eq!(topic.payload(), n);
            }
            assert!(!BenchTopic::Ping(n).is_event() && !BenchTopic::Pong(n).is_event());
            assert!(BenchTopic::PingWake(n).is_event() && BenchTopic::PongWake(n).is_event());
        }
        assert_eq!(BenchTopic::Ping(64).path("b"), "swarm/b/bench/64/ping");
        assert_eq!(BenchTopic::PongWake(1).path("b"), "swarm/b/bench/1/pong-wake");
        for bad in [
            "swarm/b/bench/0/ping",
            "swarm/b/bench/064/ping",
            "swarm/b/bench/+64/ping",
            "swarm/b/bench/x/ping",
            "swarm/b/bench/64/wake",
            "swarm/b/bench/64/ping/x",
            "swarm/b/bench/64",
            "swarm/b/bench/4294967296/ping",
            "swarm/b/robot/1/state",
        ] {
            assert_eq!(BenchTopic::parse("b", bad), None, "{bad}");
        }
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
            "swarm/paper/station/0/alerts",
            "swarm/paper/station/01/alerts",
            "swarm/paper/station/65/alerts",
            "swarm/paper/station/2/wake",
            "swarm/paper/station/2/other",
            "swarm/paper/station/2/alerts/x",
            "swarm/paper/operator/a.b/action",
            "swarm/paper/operator//action",
            "swarm/paper/operator/ana/other",
            "swarm/paperx/station/status",
            "swarm/paper",
            "",
        ] {
            assert_eq!(Topic::parse("paper", bad), None, "{bad}");
        }
    }
}

//! The wire format across hosts: a postcard-encoded [`Envelope`].
//!
//! Layout: one version byte, then postcard of `(origin, payload)`. The
//! version comes first and on its own, so a peer of another build is told
//! apart before anything else is read: mismatched builds fail loudly
//! (counted, logged) instead of misreading bytes. Decoding never panics and
//! checks that the payload is the kind the key promised and names the robot
//! the key names, so a sample published on the wrong key is dropped.

use serde::{Deserialize, Serialize};

use crate::bus::Message;
use crate::msg::{
    ActionReply, AlertUpdate, CommandAck, DecisionState, InterventionCommand, InterventionRequest,
    OperatorAction, ProcessEvent, RobotState, StationStatus,
};
use crate::shard::Shard;
use crate::topic::{Topic, TopicKind};

/// Version of the envelope format; bump on any change of the encoding.
pub const WIRE_VERSION: u8 = 4;

/// Longest origin host name carried.
pub const MAX_ORIGIN: usize = 24;

/// One message of a topic.
///
/// The variants differ in size (an alert update carries its texts): a
/// `Payload` is a `Copy` value passed by reference or decoded into a
/// buffer, never stored in bulk, so boxing the large ones would only add
/// an allocation to every decode.
#[allow(clippy::large_enum_variant, reason = "see above: Copy, never stored in bulk")]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Payload {
    /// A robot's state.
    RobotState(RobotState),
    /// A human command.
    Command(InterventionCommand),
    /// A robot's acknowledgement.
    CommandAck(CommandAck),
    /// A station request.
    Request(InterventionRequest),
    /// The station's status.
    Status(StationStatus),
    /// The station's decision state over one robot.
    Decision(DecisionState),
    /// A change of an alert, from the station.
    Alert(AlertUpdate),
    /// An operator's action.
    Action(OperatorAction),
    /// The station's reply to an action.
    Reply(ActionReply),
    /// The launcher's word on a process that died.
    Process(ProcessEvent),
}

impl Payload {
    /// The topic kind this payload belongs to.
    pub fn kind(&self) -> TopicKind {
        match self {
            Self::RobotState(_) => TopicKind::RobotState,
            Self::Command(_) => TopicKind::Command,
            Self::CommandAck(_) => TopicKind::CommandAck,
            Self::Request(_) => TopicKind::Request,
            Self::Status(_) => TopicKind::Status,
            Self::Decision(_) => TopicKind::Decision,
            Self::Alert(_) => TopicKind::Alerts,
            Self::Action(_) => TopicKind::OperatorAction,
            Self::Reply(_) => TopicKind::Reply,
            Self::Process(_) => TopicKind::Supervision,
        }
    }

    /// The topic a message of this payload is published on.
    pub fn topic(&self) -> Topic {
        let robot = self.robot();
        match self {
            Self::RobotState(_) => Topic::RobotState(robot),
            Self::Command(_) => Topic::Command(robot),
            Self::CommandAck(_) => Topic::CommandAck(robot),
            Self::Request(_) => Topic::Request(Shard::WHOLE),
            Self::Status(_) => Topic::Status(Shard::WHOLE),
            Self::Decision(_) => Topic::Decision(robot),
            Self::Alert(_) => Topic::Alerts(Shard::WHOLE),
            Self::Action(a) => Topic::OperatorAction(a.operator),
            Self::Reply(_) => Topic::Reply(Shard::WHOLE),
            Self::Process(_) => Topic::Supervision,
        }
    }

    /// The message's header.
    pub fn header(&self) -> &crate::msg::Header {
        match self {
            Self::RobotState(m) => &m.header,
            Self::Command(m) => &m.header,
            Self::CommandAck(m) => &m.header,
            Self::Request(m) => &m.header,
            Self::Status(m) => &m.header,
            Self::Decision(m) => &m.header,
            Self::Alert(m) => &m.header,
            Self::Action(m) => &m.header,
            Self::Reply(m) => &m.header,
            Self::Process(m) => &m.header,
        }
    }

    fn robot(&self) -> u32 {
        self.header().robot
    }
}

/// A wire type of the deployment (it crosses hosts and is recorded): which
/// [`Payload`] variant carries it. Every one is serde (postcard across
/// hosts, JSON in recordings and `swarm topic echo`) and derives its JSON
/// Schema.
pub trait Wire: Message + Serialize + serde::de::DeserializeOwned + schemars::JsonSchema {
    /// Short name for counters and logs (`state`, `command`, ...).
    const NAME: &'static str;
    /// Wraps the message for the wire.
    fn wrap(self) -> Payload;
    /// The message, if `p` carries this type.
    fn unwrap(p: Payload) -> Option<Self>;
}

macro_rules! wire {
    ($t:ty, $variant:ident, $name:literal) => {
        impl Wire for $t {
            const NAME: &'static str = $name;
            fn wrap(self) -> Payload {
                Payload::$variant(self)
            }
            fn unwrap(p: Payload) -> Option<Self> {
                match p {
                    Payload::$variant(m) => Some(m),
                    _ => None,
                }
            }
        }
    };
}
wire!(RobotState, RobotState, "state");
wire!(InterventionCommand, Command, "command");
wire!(CommandAck, CommandAck, "ack");
wire!(InterventionRequest, Request, "request");
wire!(StationStatus, Status, "status");
wire!(DecisionState, Decision, "decision");
wire!(AlertUpdate, Alert, "alert");
wire!(OperatorAction, Action, "action");
wire!(ActionReply, Reply, "reply");
wire!(ProcessEvent, Process, "process");

/// A message with the host it entered the network from; the origin
/// borrows from the received bytes, so decoding allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope<'a> {
    /// Name of the host whose bridge put it on the network.
    pub origin: &'a str,
    /// The message.
    pub payload: Payload,
}

/// Why bytes off the network were dropped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// No bytes.
    #[error("empty payload")]
    Empty,
    /// Another wire version: a different build.
    #[error("wire version {0}, this build speaks {WIRE_VERSION}: mixed builds in one deployment")]
    Version(u8),
    /// Not a valid envelope.
    #[error("malformed envelope: {0}")]
    Malformed(String),
    /// A valid message on a key it does not belong to.
    #[error("a {found:?} for robot {robot} arrived on {topic}")]
    WrongTopic {
        /// What the key promised.
        topic: String,
        /// What the payload is.
        found: TopicKind,
        /// The robot it names.
        robot: u32,
    },
}

/// Encodes `payload` from host `origin` into `buf` (cleared first).
pub fn encode(origin: &str, payload: &Payload, buf: &mut Vec<u8>) {
    buf.clear();
    buf.push(WIRE_VERSION);
    let origin = &origin[..origin.floor_char_boundary(MAX_ORIGIN)];
    // Serialising plain fixed-size values into a Vec cannot fail.
    let body =
        postcard::to_extend(&(origin, payload), std::mem::take(buf)).expect("postcard into a Vec");
    *buf = body;
}

/// Decodes bytes received on `topic`.
pub fn decode<'a>(bytes: &'a [u8], topic: &Topic) -> Result<Envelope<'a>, DecodeError> {
    let (&version, body) = bytes.split_first().ok_or(DecodeError::Empty)?;
    if version != WIRE_VERSION {
        return Err(DecodeError::Version(version));
    }
    let (origin, payload): (&str, Payload) =
        postcard::from_bytes(body).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if origin.len() > MAX_ORIGIN {
        return Err(DecodeError::Malformed(format!("origin name of {} bytes", origin.len())));
    }
    let robot_ok = topic.robot().is_none_or(|r| r == payload.robot());
    // An action names its operator; it must be the operator of its key.
    let operator_ok = match (topic, &payload) {
        (Topic::OperatorAction(name), Payload::Action(a)) => a.operator == *name,
        _ => true,
    };
    if payload.kind() != topic.kind() || !robot_ok || !operator_ok {
        return Err(DecodeError::WrongTopic {
            topic: topic.to_string(),
            found: payload.kind(),
            robot: payload.robot(),
        });
    }
    Ok(Envelope { origin, payload })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::Header;

    fn state(robot: u32) -> Payload {
        Payload::RobotState(RobotState {
            header: Header { robot, seq: 7, t: 1.25, sent_ns: 42 },
            position: [1.0, 2.0],
            velocity: [0.5, -0.5],
            human: crate::msg::HumanTaskStatus::Running,
            goal_reached: false,
            holding: false,
            command_id: 3,
            human_since: 1.0,
        })
    }

    #[test]
    fn round_trip() {
        let mut buf = Vec::new();
        encode("hostA", &state(2), &mut buf);
        assert_eq!(buf[0], WIRE_VERSION);
        let e = decode(&buf, &Topic::RobotState(2)).unwrap();
        assert_eq!(e.origin, "hostA");
        assert_eq!(e.payload, state(2));
    }

    #[test]
    fn garbage_is_an_error_never_a_panic() {
        let t = Topic::RobotState(1);
        assert_eq!(decode(&[], &t), Err(DecodeError::Empty));
        assert_eq!(decode(&[9, 1, 2], &t), Err(DecodeError::Version(9)));
        assert!(matches!(
            decode(&[WIRE_VERSION, 0xff, 0xff, 0xff], &t),
            Err(DecodeError::Malformed(_))
        ));
        // Every prefix and some bit flips of a valid message.
        let mut buf = Vec::new();
        encode("hostA", &state(1), &mut buf);
        for n in 0..buf.len() {
            let _ = decode(&buf[..n], &t);
        }
        for i in 1..buf.len() {
            let mut b = buf.clone();
            b[i] ^= 0x5a;
            let _ = decode(&b, &t);
        }
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..2000 {
            let len = (rng % 200) as usize;
            let bytes: Vec<u8> = (0..len)
                .map(|_| {
                    rng ^= rng << 13;
                    rng ^= rng >> 7;
                    rng ^= rng << 17;
                    rng as u8
                })
                .collect();
            let _ = decode(&bytes, &t);
        }
    }

    #[test]
    fn a_message_on_the_wrong_key_is_refused() {
        let mut buf = Vec::new();
        encode("hostA", &state(2), &mut buf);
        assert!(matches!(decode(&buf, &Topic::RobotState(3)), Err(DecodeError::WrongTopic { .. })));
        assert!(matches!(decode(&buf, &Topic::Command(2)), Err(DecodeError::WrongTopic { .. })));
    }

    #[test]
    fn an_action_on_another_operators_key_is_refused() {
        let ana = crate::msg::OperatorName::new("ana").unwrap();
        let bo = crate::msg::OperatorName::new("bo").unwrap();
        let action = Payload::Action(OperatorAction {
            operator: ana,
            waypoint: [1.0, 2.0],
            ..Default::default()
        });
        let mut buf = Vec::new();
        encode("hostB", &action, &mut buf);
        assert_eq!(decode(&buf, &Topic::OperatorAction(ana)).unwrap().payload, action);
        assert!(matches!(
            decode(&buf, &Topic::OperatorAction(bo)),
            Err(DecodeError::WrongTopic { .. })
        ));
    }
}

//! Decoding recorded bus messages by their channel's schema name.
//!
//! A recording names each bus channel's schema after its wire type's
//! versioned name (`swarm.RobotState.v1`). [`decoder`] maps every name this
//! build reads to the function that turns a message's JSON into a
//! [`Payload`]: today the current version of each type. When a wire type's
//! version is bumped, its old struct stays here (as a private copy) with a
//! conversion to the new type, and its name keeps its entry, so recordings
//! of older builds stay readable.

use swarm_runtime::bus::Message;
use swarm_runtime::envelope::{Payload, Wire};

use crate::metadata::MESSAGE_KINDS;

/// Turns one message's JSON into the payload it carries.
pub type Decode = fn(&[u8]) -> Result<Payload, serde_json::Error>;

/// Decodes a message of this build's version of `T`.
fn current<T: Message + Wire>(data: &[u8]) -> Result<Payload, serde_json::Error> {
    serde_json::from_slice::<T>(data).map(Wire::wrap)
}

/// Every schema name this build decodes, with its decoder.
fn decoders() -> impl Iterator<Item = (&'static str, Decode)> {
    MESSAGE_KINDS.into_iter().filter_map(|kind| {
        swarm_runtime::by_message_type!(kind,
            T => Some((T::TYPE_NAME, current::<T> as Decode)),
            events => None)
    })
}

/// The decoder of schema `name`, if this build reads it.
pub fn decoder(name: &str) -> Option<Decode> {
    decoders().find(|(known, _)| *known == name).map(|(_, decode)| decode)
}

/// The schema names this build reads, comma separated (for error messages).
pub fn known_schemas() -> String {
    decoders().map(|(name, _)| name).collect::<Vec<_>>().join(", ")
}

/// Whether `name` has the form of a bus wire type's name,
/// `swarm.<Type>.v<N>`, whether or not this build reads it.
pub fn is_wire_schema(name: &str) -> bool {
    let Some(rest) = name.strip_prefix("swarm.") else { return false };
    let Some((kind, version)) = rest.rsplit_once(".v") else { return false };
    !kind.is_empty()
        && !kind.contains('.')
        && !version.is_empty()
        && version.bytes().all(|b| b.is_ascii_digit())
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_runtime::msg::RobotState;
    use swarm_runtime::topic::TopicKind;

    #[test]
    fn every_current_type_decodes_by_its_name() {
        assert_eq!(decoders().count(), 6);
        let json = br#"{"header":{"robot":2,"seq":5,"t":null,"sent_ns":9},"position":[1.0,null],
            "velocity":[0.0,0.0],"human":"Idle","goal_reached":false,"command_id":0,
            "human_since":null}"#;
        let decode = decoder(RobotState::TYPE_NAME).unwrap();
        let Payload::RobotState(state) = decode(json).unwrap() else { panic!("not a state") };
        assert_eq!(state.header.seq, 5);
        assert!(state.header.t.is_nan() && state.position[1].is_nan());
        assert_eq!(decode(json).unwrap().kind(), TopicKind::RobotState);
        assert!(decode(b"{}").is_err());
    }

    #[test]
    fn wire_schema_names_are_recognised() {
        assert!(is_wire_schema("swarm.RobotState.v1") && is_wire_schema("swarm.RobotState.v12"));
        for other in ["foxglove.SceneUpdate", "swarm.RobotState", "swarm..v1", "swarm.A.B.v1"] {
            assert!(!is_wire_schema(other), "{other}");
        }
        assert!(decoder("swarm.RobotState.v2").is_none());
    }
}

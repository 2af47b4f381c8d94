//! Channels: what a recording or a live view carries, and the one interface
//! every destination of messages implements ([`Sink`]).
//!
//! A channel is self-describing: its [`ChannelSpec`] names the topic, the
//! message encoding and the schema with its encoding, so any MCAP reader or
//! Foxglove client understands it without this crate. Bus channels
//! ([`ChannelSpec::bus`]) are JSON with the JSON Schema derived from the
//! wire type (`schemars`), named after the type's versioned name
//! (`swarm.RobotState.v3`): a version bump of a wire type changes the
//! schema's name and content together.

use swarm_runtime::envelope::Wire;

/// A schema as MCAP and the Foxglove WebSocket protocol carry it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaSpec {
    /// Schema name, e.g. `swarm.RobotState.v3` or `foxglove.SceneUpdate`.
    pub name: String,
    /// Schema encoding: `jsonschema` or `protobuf`.
    pub encoding: &'static str,
    /// The schema itself (JSON Schema text, or a protobuf `FileDescriptorSet`).
    pub data: Vec<u8>,
}

/// One channel of a recording or live view.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Topic name, e.g. `swarm/paper/robot/2/state` or `/view/scene`.
    pub topic: String,
    /// Message encoding: `json` or `protobuf`.
    pub message_encoding: &'static str,
    /// The messages' schema.
    pub schema: SchemaSpec,
}

impl ChannelSpec {
    /// The channel of bus messages of type `T` on `topic`: JSON messages
    /// with `T`'s derived JSON Schema, named `T::TYPE_NAME`.
    pub fn bus<T: Wire>(topic: String) -> Self {
        let schema = schemars::schema_for!(T);
        Self {
            topic,
            message_encoding: "json",
            schema: SchemaSpec {
                name: T::TYPE_NAME.to_owned(),
                encoding: "jsonschema",
                data: serde_json::to_vec(&schema).expect("a JSON Schema serializes"),
            },
        }
    }
}

/// A channel's handle within one [`Sink`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ChannelId(pub u16);

/// When a message was sent and received, in ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stamp {
    /// When the recorder received the message (wall clock, ns since the
    /// Unix epoch; sim time in ns for a recording of `swarm sim`).
    pub log_time_ns: u64,
    /// The sender's stamp (the header's `sent_ns`; sim time in ns where the
    /// sender stamped none).
    pub publish_time_ns: u64,
    /// The sender's sequence number (the header's `seq`, wrapped to 32 bits).
    pub sequence: u32,
}

/// A destination of channel messages: the MCAP file, the live WebSocket
/// view, or both.
pub trait Sink {
    /// The error writing can fail with.
    type Error: std::error::Error + Send + Sync + 'static;

    /// Declares a channel; messages are then written with its id.
    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<ChannelId, Self::Error>;

    /// Writes one message of `channel`.
    fn write(&mut self, channel: ChannelId, stamp: Stamp, data: &[u8]) -> Result<(), Self::Error>;
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_runtime::msg::RobotState;

    #[test]
    fn a_bus_channel_is_json_with_the_versioned_schema() {
        let spec = ChannelSpec::bus::<RobotState>("swarm/paper/robot/1/state".into());
        assert_eq!(spec.message_encoding, "json");
        assert_eq!(spec.schema.name, "swarm.RobotState.v3");
        assert_eq!(spec.schema.encoding, "jsonschema");
        let schema: serde_json::Value = serde_json::from_slice(&spec.schema.data).unwrap();
        assert!(schema["properties"]["position"].is_object(), "{schema}");
        assert!(schema["properties"]["holding"].is_object(), "{schema}");
    }
}

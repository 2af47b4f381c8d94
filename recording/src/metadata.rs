//! What a recording says about its run ([`RunMetadata`]) and how that is
//! stored: MCAP metadata records any MCAP tool shows as key/value pairs.
//!
//! Three records, each written at the start of every file of a recording:
//!
//! * `swarm.run`: `format` (this layout's version, [`METADATA_FORMAT`]),
//!   `scenario_name`, `seed`, `trigger`, `mode`, `start_ns`,
//!   `swarm_version` and `threshold` (the threshold design, as JSON text);
//! * `swarm.wire_versions`: message kind -> versioned type name
//!   (`RobotState` -> `swarm.RobotState.v3`) of every kind in
//!   [`MESSAGE_KINDS`], what a replay compares with its own build's
//!   [`wire_versions`] (and the older versions it decodes) before it
//!   publishes a recording;
//! * `swarm.scenario`: `toml`, the scenario file as the run read it.
//!
//! [`RunMetadata::from_records`] is the exact inverse of
//! [`RunMetadata::to_records`].

use std::collections::BTreeMap;

use serde::Serialize;
use swarm_runtime::bus::Message;
use swarm_runtime::topic::TopicKind;

/// Name of the metadata record with the run's scalars.
pub const RUN_RECORD: &str = "swarm.run";
/// Name of the metadata record with the wire versions.
pub const WIRE_RECORD: &str = "swarm.wire_versions";
/// Name of the metadata record with the scenario file.
pub const SCENARIO_RECORD: &str = "swarm.scenario";
/// Version of the metadata layout described in the module docs.
pub const METADATA_FORMAT: &str = "1";

/// The message kinds a recording holds: every [`TopicKind`] that carries
/// messages, except the operators' actions.
///
/// Actions are not recorded: their topics are dynamic (one per operator
/// name, `operator/<name>/action`, not known when a recording declares its
/// channels), and the station answers every action with an
/// [`ActionReply`](swarm_runtime::msg::ActionReply) on `station/reply` that
/// repeats it (operator, request id, action, alert, response, waypoint)
/// with its outcome (accepted, or the refusal), so the replies are the
/// record of who asked what and what came of it. Alerts and replies, the
/// station's, are recorded, and the launcher's process events.
pub const MESSAGE_KINDS: [TopicKind; 9] = [
    TopicKind::RobotState,
    TopicKind::Command,
    TopicKind::CommandAck,
    TopicKind::Decision,
    TopicKind::Request,
    TopicKind::Status,
    TopicKind::Alerts,
    TopicKind::Reply,
    TopicKind::Supervision,
];

/// What a recording says about the run it holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetadata {
    /// The scenario's name (the swarm its topics live under).
    pub scenario_name: String,
    /// The scenario file's text.
    pub scenario_toml: String,
    /// The run's seed.
    pub seed: u64,
    /// The trigger the station ran (`hddm`, `baseline`, ...).
    pub trigger: String,
    /// How the run was made: `up`, `sim` or `record`.
    pub mode: String,
    /// The run's common start instant (ns since the Unix epoch; 0 for `swarm sim`).
    pub start_ns: u64,
    /// Message kind -> versioned type name of the build that recorded.
    pub wire_versions: BTreeMap<String, String>,
    /// The threshold design (as the station reports it).
    pub threshold: serde_json::Value,
    /// Version of the swarm build that recorded.
    pub swarm_version: String,
}

/// This build's wire versions: message kind -> versioned type name, e.g.
/// `RobotState` -> `swarm.RobotState.v3`.
pub fn wire_versions() -> BTreeMap<String, String> {
    MESSAGE_KINDS
        .iter()
        .filter_map(|kind| {
            swarm_runtime::by_message_type!(*kind,
                T => Some((T::KIND.to_owned(), T::TYPE_NAME.to_owned())),
                events => None)
        })
        .collect()
}

impl RunMetadata {
    /// The MCAP metadata records of this run (see the module docs).
    pub fn to_records(&self) -> Vec<mcap::records::Metadata> {
        let run = BTreeMap::from([
            ("format".to_owned(), METADATA_FORMAT.to_owned()),
            ("scenario_name".to_owned(), self.scenario_name.clone()),
            ("seed".to_owned(), self.seed.to_string()),
            ("trigger".to_owned(), self.trigger.clone()),
            ("mode".to_owned(), self.mode.clone()),
            ("start_ns".to_owned(), self.start_ns.to_string()),
            ("swarm_version".to_owned(), self.swarm_version.clone()),
            ("threshold".to_owned(), self.threshold.to_string()),
        ]);
        let scenario = BTreeMap::from([("toml".to_owned(), self.scenario_toml.clone())]);
        vec![
            mcap::records::Metadata { name: RUN_RECORD.to_owned(), metadata: run },
            mcap::records::Metadata {
                name: WIRE_RECORD.to_owned(),
                metadata: self.wire_versions.clone(),
            },
            mcap::records::Metadata { name: SCENARIO_RECORD.to_owned(), metadata: scenario },
        ]
    }

    /// The run described by `records` (the first record of each name
    /// counts); `Err(None)` if there is no `swarm.run` record (not a swarm
    /// recording), `Err(Some(reason))` if the records are unreadable.
    pub fn from_records(records: &[mcap::records::Metadata]) -> Result<Self, Option<String>> {
        let find = |name: &str| records.iter().find(|r| r.name == name).map(|r| &r.metadata);
        let run = find(RUN_RECORD).ok_or(None)?;
        let field = |key: &str| {
            run.get(key).cloned().ok_or_else(|| Some(format!("`{RUN_RECORD}` has no `{key}`")))
        };
        let number = |key: &str| -> Result<u64, Option<String>> {
            let text = field(key)?;
            text.parse()
                .map_err(|_| Some(format!("`{RUN_RECORD}.{key}` is not a number: {text:?}")))
        };
        let format = field("format")?;
        if format != METADATA_FORMAT {
            return Err(Some(format!(
                "metadata format {format:?}, this build reads {METADATA_FORMAT:?}"
            )));
        }
        let threshold_text = field("threshold")?;
        let threshold = serde_json::from_str(&threshold_text)
            .map_err(|e| Some(format!("`{RUN_RECORD}.threshold` is not JSON: {e}")))?;
        let wire_versions =
            find(WIRE_RECORD).cloned().ok_or_else(|| Some(format!("no `{WIRE_RECORD}` record")))?;
        let scenario_toml = find(SCENARIO_RECORD)
            .and_then(|s| s.get("toml").cloned())
            .ok_or_else(|| Some(format!("no `{SCENARIO_RECORD}` record with `toml`")))?;
        Ok(Self {
            scenario_name: field("scenario_name")?,
            scenario_toml,
            seed: number("seed")?,
            trigger: field("trigger")?,
            mode: field("mode")?,
            start_ns: number("start_ns")?,
            wire_versions,
            threshold,
            swarm_version: field("swarm_version")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn sample() -> RunMetadata {
        RunMetadata {
            scenario_name: "paper".into(),
            scenario_toml: "name = \"paper\"\n".into(),
            seed: 7,
            trigger: "hddm".into(),
            mode: "sim".into(),
            start_ns: 0,
            wire_versions: wire_versions(),
            threshold: serde_json::json!({"z": 0.5}),
            swarm_version: "0.0.0".into(),
        }
    }

    #[test]
    fn records_round_trip() {
        let meta = sample();
        assert_eq!(RunMetadata::from_records(&meta.to_records()), Ok(meta));
    }

    #[test]
    fn this_build_names_every_message_kind() {
        let versions = wire_versions();
        assert_eq!(versions.len(), 9);
        assert_eq!(versions["ProcessEvent"], "swarm.ProcessEvent.v2");
        assert_eq!(versions["RobotState"], "swarm.RobotState.v3");
        assert_eq!(versions["DecisionState"], "swarm.DecisionState.v4");
        assert_eq!(versions["AlertUpdate"], "swarm.AlertUpdate.v5");
        assert_eq!(versions["ActionReply"], "swarm.ActionReply.v3");
        assert!(!versions.contains_key("OperatorAction"), "actions are not recorded");
    }

    #[test]
    fn missing_or_bad_records_are_told_apart() {
        assert_eq!(RunMetadata::from_records(&[]), Err(None));
        let mut records = sample().to_records();
        records[0].metadata.insert("seed".into(), "x".into());
        let reason = RunMetadata::from_records(&records).unwrap_err().unwrap();
        assert!(reason.contains("seed"), "{reason}");
        records.remove(1);
        records[0].metadata.insert("seed".into(), "1".into());
        let reason = RunMetadata::from_records(&records).unwrap_err().unwrap();
        assert!(reason.contains(WIRE_RECORD), "{reason}");
    }
}

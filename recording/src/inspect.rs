//! What a recording holds, at a glance (`swarm inspect`): the run's
//! metadata, its time span, and per channel (bus and view) the schema, the
//! message count, rate and bytes, like `mcap info`.
//!
//! [`inspect`] reads every message once without decoding it; bad input
//! fails as [`RecordingReader::open`] does.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::ReadError;
use crate::metadata::RunMetadata;
use crate::reader::RecordingReader;

/// One channel of a recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicStats {
    /// The channel's topic.
    pub topic: String,
    /// Its schema's name (`swarm.RobotState.v1`, `foxglove.SceneUpdate`).
    pub schema: String,
    /// Its message encoding (`json`, `protobuf`).
    pub message_encoding: String,
    /// Messages.
    pub messages: u64,
    /// Bytes of message data (uncompressed).
    pub bytes: u64,
    /// Messages per second of log time, over the span from the topic's
    /// first message to its last; 0 with fewer than two messages.
    pub rate_hz: f64,
    /// Log time of the topic's first message (ns).
    pub first_ns: u64,
    /// Log time of the topic's last message (ns).
    pub last_ns: u64,
}

/// What a recording holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inspection {
    /// The file.
    pub path: PathBuf,
    /// Its size in bytes.
    pub file_bytes: u64,
    /// Whether it ended without its footer (read up to its last complete chunk).
    pub truncated: bool,
    /// The run.
    pub metadata: RunMetadata,
    /// Log time of the first message (ns); 0 if there is none.
    pub start_ns: u64,
    /// Log time of the last message (ns); 0 if there is none.
    pub end_ns: u64,
    /// `end_ns - start_ns` in seconds.
    pub duration_s: f64,
    /// Messages, all channels.
    pub messages: u64,
    /// Per channel, by topic.
    pub topics: Vec<TopicStats>,
}

/// Reads the recording at `path` once and says what it holds.
pub fn inspect(path: &Path) -> Result<Inspection, ReadError> {
    let reader = RecordingReader::open(path)?;
    let mut topics: BTreeMap<String, TopicStats> = BTreeMap::new();
    let (mut start_ns, mut end_ns, mut messages) = (u64::MAX, 0, 0);
    for message in reader.raw_messages() {
        let message = message?;
        start_ns = start_ns.min(message.log_time);
        end_ns = end_ns.max(message.log_time);
        messages += 1;
        let channel = &message.channel;
        let stats = topics.entry(channel.topic.clone()).or_insert_with(|| TopicStats {
            topic: channel.topic.clone(),
            schema: channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
            message_encoding: channel.message_encoding.clone(),
            messages: 0,
            bytes: 0,
            rate_hz: 0.0,
            first_ns: message.log_time,
            last_ns: message.log_time,
        });
        stats.first_ns = stats.first_ns.min(message.log_time);
        stats.last_ns = stats.last_ns.max(message.log_time);
        stats.messages += 1;
        stats.bytes += message.data.len() as u64;
    }
    if messages == 0 {
        start_ns = 0;
    }
    let duration_s = end_ns.saturating_sub(start_ns) as f64 * 1e-9;
    let mut topics: Vec<TopicStats> = topics.into_values().collect();
    for stats in &mut topics {
        let span_s = (stats.last_ns - stats.first_ns) as f64 * 1e-9;
        stats.rate_hz = if span_s > 0.0 { (stats.messages - 1) as f64 / span_s } else { 0.0 };
    }
    Ok(Inspection {
        path: path.to_owned(),
        file_bytes: reader.file_bytes(),
        truncated: reader.truncated(),
        metadata: reader.metadata().clone(),
        start_ns,
        end_ns,
        duration_s,
        messages,
        topics,
    })
}

/// `bytes` in B, KiB, MiB or GiB.
fn human_bytes(bytes: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < units.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 { format!("{bytes} B") } else { format!("{value:.1} {}", units[unit]) }
}

impl fmt::Display for Inspection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.metadata;
        let state = if self.truncated {
            "truncated: no footer, read up to its last complete chunk"
        } else {
            "complete"
        };
        writeln!(
            f,
            "file:      {} ({}, {state})",
            self.path.display(),
            human_bytes(self.file_bytes)
        )?;
        writeln!(
            f,
            "run:       scenario {}, seed {}, trigger {}, mode {}, swarm {}",
            m.scenario_name, m.seed, m.trigger, m.mode, m.swarm_version
        )?;
        writeln!(f, "start:     {} ns (run start {} ns)", self.start_ns, m.start_ns)?;
        writeln!(f, "duration:  {:.3} s", self.duration_s)?;
        writeln!(f, "messages:  {}", self.messages)?;
        let wire: Vec<&str> = m.wire_versions.values().map(String::as_str).collect();
        writeln!(f, "wire:      {}", wire.join(", "))?;
        writeln!(f, "threshold: {}", m.threshold)?;
        writeln!(f, "channels:  {}", self.topics.len())?;
        let width = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(0);
        for t in &self.topics {
            writeln!(
                f,
                "  {:width$}  {:>8} msgs  {:>8.2} Hz  {:>10}  {} ({})",
                t.topic,
                t.messages,
                t.rate_hz,
                human_bytes(t.bytes),
                t.schema,
                t.message_encoding
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::human_bytes;

    #[test]
    fn sizes_read_like_mcap_info() {
        assert_eq!(human_bytes(512), "512 B");
        assert_eq!(human_bytes(1536), "1.5 KiB");
        assert_eq!(human_bytes(3 << 30), "3.0 GiB");
    }
}

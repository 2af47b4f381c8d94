//! What a recording holds, at a glance (`swarm inspect`): the run's
//! metadata, its time span, and per channel (bus and view) the schema, the
//! message count, rate and bytes, like `mcap info`.
//!
//! [`inspect`] reads every record once without decoding a message (only
//! chunks are decompressed); bad input fails as [`RecordingReader::open`]
//! does, and a broken record after the start is an error too.

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::LinearReadEvent;

use serde::Serialize;

use crate::error::ReadError;
use crate::metadata::RunMetadata;
use crate::reader::RecordingReader;

/// One channel of a recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicStats {
    /// The channel's topic.
    pub topic: String,
    /// Its schema's name (`swarm.RobotState.v3`, `foxglove.SceneUpdate`).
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
    /// Log time of the topic's first message (ns); 0 if none.
    pub first_ns: u64,
    /// Log time of the topic's last message (ns); 0 if none.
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

/// Reads the recording at `path` once and says what it holds: every
/// channel declared (also those without messages), in topic order.
pub fn inspect(path: &Path) -> Result<Inspection, ReadError> {
    let reader = RecordingReader::open(path)?;
    let mut tally = Tally::default();
    let mut source = reader.data_source();
    let mut records = mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default().with_skip_end_magic(true),
    );
    let mcap_error = |source| ReadError::Mcap { path: path.to_owned(), source };
    while let Some(event) = records.next_event() {
        match event.map_err(mcap_error)? {
            LinearReadEvent::ReadRequest(need) => {
                let read = source
                    .read(records.insert(need))
                    .map_err(|source| ReadError::Io { path: path.to_owned(), source })?;
                records.notify_read(read);
            }
            LinearReadEvent::Record { data, opcode } => {
                tally.add(mcap::parse_record(opcode, data).map_err(mcap_error)?);
            }
        }
    }
    Ok(tally.into_inspection(&reader))
}

/// What the records read so far hold.
#[derive(Default)]
struct Tally {
    schemas: HashMap<u16, String>,
    /// Channel id -> topic.
    channels: HashMap<u16, String>,
    topics: BTreeMap<String, TopicStats>,
    start_ns: Option<u64>,
    end_ns: u64,
    messages: u64,
}

impl Tally {
    fn add(&mut self, record: Record<'_>) {
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(channel) => {
                let schema = self.schemas.get(&channel.schema_id).cloned().unwrap_or_default();
                self.topics.entry(channel.topic.clone()).or_insert_with(|| TopicStats {
                    topic: channel.topic.clone(),
                    schema,
                    message_encoding: channel.message_encoding.clone(),
                    messages: 0,
                    bytes: 0,
                    rate_hz: 0.0,
                    first_ns: 0,
                    last_ns: 0,
                });
                self.channels.insert(channel.id, channel.topic);
            }
            Record::Message { header, data } => {
                let t = header.log_time;
                self.start_ns = Some(self.start_ns.map_or(t, |s| s.min(t)));
                self.end_ns = self.end_ns.max(t);
                self.messages += 1;
                let topic = self.channels.get(&header.channel_id);
                if let Some(stats) = topic.and_then(|topic| self.topics.get_mut(topic)) {
                    if stats.messages == 0 {
                        (stats.first_ns, stats.last_ns) = (t, t);
                    }
                    stats.first_ns = stats.first_ns.min(t);
                    stats.last_ns = stats.last_ns.max(t);
                    stats.messages += 1;
                    stats.bytes += data.len() as u64;
                }
            }
            _ => {}
        }
    }

    fn into_inspection(self, reader: &RecordingReader) -> Inspection {
        let start_ns = self.start_ns.unwrap_or(0);
        let mut topics: Vec<TopicStats> = self.topics.into_values().collect();
        for stats in &mut topics {
            let span_s = (stats.last_ns - stats.first_ns) as f64 * 1e-9;
            stats.rate_hz = if span_s > 0.0 { (stats.messages - 1) as f64 / span_s } else { 0.0 };
        }
        Inspection {
            path: reader.path().to_owned(),
            file_bytes: reader.file_bytes(),
            truncated: reader.truncated(),
            metadata: reader.metadata().clone(),
            start_ns,
            end_ns: self.end_ns,
            duration_s: self.end_ns.saturating_sub(start_ns) as f64 * 1e-9,
            messages: self.messages,
            topics,
        }
    }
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

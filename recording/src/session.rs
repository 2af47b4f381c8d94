//! A recording in progress ([`Recording`]): the run's bus messages into an
//! MCAP file, one channel per topic, with the run's metadata, counting what
//! was recorded and what was missed per topic.
//!
//! What it guarantees:
//!
//! * **The views** ([`crate::view`]) are written beside the bus channels,
//!   fed with every recorded message; with a live address every channel
//!   also goes to the live view ([`crate::outputs`]).
//! * **One channel per selected topic**, declared when the recording is
//!   created (so every file lists the same topics, even those that carry
//!   nothing): topic `Topic::path(swarm)`, JSON messages, the wire type's
//!   JSON Schema named after its versioned type name ([`ChannelSpec::bus`]).
//! * **Stamps**: `log_time` is when the caller received the message (it
//!   passes it), `publish_time` the header's `sent_ns`, or the sample's sim
//!   time in ns where the sender stamped none (`swarm sim`), and `sequence`
//!   the header's `seq` (wrapped to 32 bits).
//! * **Gaps from sequence numbers**: per topic, every jump of `header.seq`
//!   past the next expected number counts the numbers skipped, from 0 on,
//!   so `recorded + gaps` is what the sender sent up to its latest message
//!   (a sender that restarts its numbering is not counted as a loss).
//!   Commands are numbered by the operator across all robots, so a jump on
//!   one robot's command topic is no loss and their gaps stay 0.
//! * **No allocation per message** beyond the reused JSON buffer.

use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddrV4;
use std::path::{Path, PathBuf};

use serde::Serialize;
use swarm_runtime::Scenario;
use swarm_runtime::bus::Message;
use swarm_runtime::envelope::Wire;
use swarm_runtime::topic::Topic;

use crate::channel::{ChannelId, ChannelSpec, Sink, Stamp};
use crate::error::RecordError;
use crate::filter::{TopicFilter, message_topics};
use crate::live::LiveServer;
use crate::metadata::RunMetadata;
use crate::outputs::Outputs;
use crate::view::View;
use crate::writer::McapWriter;
use swarm_runtime::shard::Shard;

/// How to record.
#[derive(Debug, Clone, Default)]
pub struct RecordingOptions {
    /// Start a new file once one has grown past this many bytes.
    pub split_size: Option<u64>,
    /// Serve the live view over the Foxglove WebSocket protocol here.
    pub live: Option<SocketAddrV4>,
    /// The topics to record (default: all).
    pub topics: TopicFilter,
    /// Go on with a recording whose recorder died: its files stay as they
    /// are and are counted in (messages, gaps, each topic's next sequence
    /// number, so what was lost meanwhile is a gap), and this recorder
    /// writes the next split file.
    pub continues: bool,
    /// The station shards whose topics are recorded (empty: the one
    /// unsharded station's).
    pub shards: Vec<Shard>,
}

/// Messages of one topic: recorded and missed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TopicCount {
    /// Messages written.
    pub recorded: u64,
    /// Messages the sender sent that never arrived (sequence jumps).
    pub gaps: u64,
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordingSummary {
    /// The first file.
    pub path: PathBuf,
    /// Every file, in order (more than one with a split size).
    pub files: Vec<PathBuf>,
    /// Messages recorded, all topics.
    pub messages: u64,
    /// Bytes written, all files.
    pub bytes: u64,
    /// Per topic (path relative to the swarm, e.g. `robot/1/state`).
    pub per_topic: BTreeMap<String, TopicCount>,
    /// Gaps, all topics.
    pub gaps: u64,
}

/// One recorded topic.
#[derive(Debug)]
struct Slot {
    channel: ChannelId,
    count: TopicCount,
    /// The sequence number expected next.
    next_seq: u64,
    /// Whether sequence jumps on this topic are losses (see module docs).
    counts_gaps: bool,
    /// Sim time of the latest message; NaN before the first.
    last_t: f64,
}

impl Slot {
    /// Counts one message with `header`: recorded, and the sequence jump
    /// before it as gaps.
    fn count(&mut self, header: &swarm_runtime::msg::Header) {
        self.count.recorded += 1;
        self.last_t = header.t;
        if self.counts_gaps && header.seq > self.next_seq {
            self.count.gaps += header.seq - self.next_seq;
        }
        if header.seq >= self.next_seq || header.seq == 0 {
            self.next_seq = header.seq.saturating_add(1);
        }
    }
}

/// A recording being written.
#[derive(Debug)]
pub struct Recording {
    file: Outputs,
    view: View,
    topics: Vec<Topic>,
    slots: HashMap<Topic, Slot>,
    json: Vec<u8>,
    messages: u64,
}

impl Recording {
    /// Starts recording `scenario`'s run into `path`: the metadata records,
    /// then one channel per topic that `options.topics` selects.
    pub fn create(
        path: &Path,
        scenario: &Scenario,
        metadata: RunMetadata,
        options: RecordingOptions,
    ) -> Result<Self, RecordError> {
        let swarm = scenario.name.as_str();
        let topics = options
            .topics
            .select(swarm, &message_topics(scenario.robot_count(), &options.shards))?;
        let file = if options.continues {
            McapWriter::continue_after(path, metadata.to_records(), options.split_size)?
        } else {
            McapWriter::create(path, metadata.to_records(), options.split_size)?
        };
        let earlier = file.written_files().to_vec();
        let live = options.live.map(LiveServer::start).transpose()?;
        let mut file = Outputs::new(file, live);
        let mut slots = HashMap::with_capacity(topics.len());
        for topic in &topics {
            let Some(spec) = swarm_runtime::by_message_type!(topic.kind(),
                T => Some(ChannelSpec::bus::<T>(topic.path(swarm))),
                events => None)
            else {
                continue;
            };
            let channel = file.add_channel(&spec)?;
            let counts_gaps = !matches!(topic, Topic::Command(_));
            slots.insert(
                *topic,
                Slot {
                    channel,
                    count: TopicCount::default(),
                    next_seq: 0,
                    counts_gaps,
                    last_t: f64::NAN,
                },
            );
        }
        let mut view = View::new(scenario);
        view.declare(&mut file)?;
        let mut recording =
            Self { file, view, topics, slots, json: Vec::with_capacity(1024), messages: 0 };
        // The file being written is the last; the ones before are counted in.
        for done in earlier.iter().take(earlier.len().saturating_sub(1)) {
            recording.count_in(done)?;
        }
        Ok(recording)
    }

    /// Counts the bus messages of the earlier file `path` (of a recording
    /// this one continues) as recorded; a file cut short is read up to its
    /// last complete record.
    fn count_in(&mut self, path: &Path) -> Result<(), RecordError> {
        let reader = crate::RecordingReader::open(path)
            .map_err(|e| RecordError::Invalid(format!("cannot continue the recording: {e}")))?;
        for m in reader.messages().flatten() {
            if let Some(slot) = self.slots.get_mut(&m.topic) {
                slot.count(m.payload.header());
                self.messages += 1;
            }
        }
        Ok(())
    }

    /// The topics recorded, in channel order (per robot, then the station's).
    pub fn topics(&self) -> &[Topic] {
        &self.topics
    }

    /// Records `msg`, received on `topic` at `log_time_ns`, and hands it to
    /// the views. A topic the recording does not select is ignored.
    pub fn record<T: Message + Wire>(
        &mut self,
        topic: Topic,
        msg: &T,
        log_time_ns: u64,
    ) -> Result<(), RecordError> {
        let Some(slot) = self.slots.get_mut(&topic) else { return Ok(()) };
        let payload = msg.wrap();
        let header = *payload.header();
        self.json.clear();
        serde_json::to_writer(&mut self.json, msg)
            .map_err(|source| RecordError::Encode { topic: topic.to_string(), source })?;
        let publish_time_ns = if header.sent_ns != 0 { header.sent_ns } else { sim_ns(header.t) };
        // The MCAP sequence field is 32 bits; the wrap is documented on `Stamp`.
        let stamp = Stamp { log_time_ns, publish_time_ns, sequence: header.seq as u32 };
        self.file.write(slot.channel, stamp, &self.json)?;
        slot.count(&header);
        self.messages += 1;
        self.view.on_message(&payload, log_time_ns, &mut self.file)
    }

    /// Writes what is buffered to the file (the recorder calls it on its
    /// timer, so a crash loses at most the last second).
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.file.flush()
    }

    /// Sim time (`header.t`) of the latest message recorded on `topic`;
    /// `None` before the first or for a topic not recorded.
    pub fn last_t(&self, topic: Topic) -> Option<f64> {
        self.slots.get(&topic).map(|slot| slot.last_t).filter(|t| !t.is_nan())
    }

    /// Messages recorded so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Finishes the file(s) and says what they hold.
    pub fn finish(self) -> Result<RecordingSummary, RecordError> {
        let written = self.file.finish()?;
        let per_topic: BTreeMap<String, TopicCount> = self
            .topics
            .iter()
            .filter_map(|t| self.slots.get(t).map(|slot| (t.to_string(), slot.count)))
            .collect();
        let gaps = per_topic.values().map(|c| c.gaps).sum();
        Ok(RecordingSummary {
            path: written.files.first().cloned().unwrap_or_default(),
            files: written.files,
            messages: self.messages,
            bytes: written.bytes,
            per_topic,
            gaps,
        })
    }
}

/// Sim time `t` (s) in ns; 0 for a negative or non-finite time.
fn sim_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 { (t * 1e9).round() as u64 } else { 0 }
}

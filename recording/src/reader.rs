//! Reading a recording back: its [`RunMetadata`] and its bus messages, in
//! file order, decoded by their channels' schema names (see
//! [`crate::decode`]).
//!
//! What [`RecordingReader`] guarantees:
//!
//! * **Bad input is an error with its reason**, never a panic: a file that
//!   is too short, is not MCAP, or is an MCAP file without the swarm
//!   metadata ([`crate::metadata`]) fails [`RecordingReader::open`]; a
//!   broken record or a message that does not decode is an `Err` item of
//!   [`RecordingReader::messages`].
//! * **A recording cut short is read up to its last complete record.** A
//!   recorder killed with SIGKILL leaves no footer (and maybe half a chunk):
//!   [`RecordingReader::truncated`] says so, and the messages of every
//!   complete chunk before the cut are read.
//! * **Only bus channels** (JSON, a `swarm.<Type>.v<N>` JSON Schema) are
//!   returned; view channels (Foxglove protobuf) are skipped.
//! * **Memory does not grow with the file**: open scans record headers
//!   only, and messages are decompressed one chunk at a time.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use mcap::records::op;
use mcap::sans_io::LinearReaderOptions;
use swarm_runtime::envelope::Payload;
use swarm_runtime::topic::{Topic, TopicKind};

use crate::decode::{self, Decode};
use crate::error::ReadError;
use crate::metadata::RunMetadata;

/// Bytes of an MCAP record's opcode and length.
const RECORD_PREFIX: u64 = 9;

/// One bus message of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    /// The topic it was published on.
    pub topic: Topic,
    /// When the recorder received it (ns; wall clock, or sim time for `swarm sim`).
    pub log_time_ns: u64,
    /// When the sender sent it (ns; the header's `sent_ns`, or sim time).
    pub publish_time_ns: u64,
    /// The message.
    pub payload: Payload,
}

/// An open recording file.
#[derive(Debug)]
pub struct RecordingReader {
    path: PathBuf,
    file: File,
    metadata: RunMetadata,
    /// Where the data records end: the data-end record, or the end of the
    /// last complete record of a truncated file.
    data_end: u64,
    truncated: bool,
}

/// What one pass over the record headers found.
struct Layout {
    metadata: Vec<mcap::records::Metadata>,
    data_end: u64,
    truncated: bool,
}

impl RecordingReader {
    /// Opens the recording at `path`: checks the MCAP magic, scans the
    /// record headers (reading only the metadata records) and reads the
    /// swarm metadata.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let io_error = |source| ReadError::Io { path: path.to_owned(), source };
        let file = File::open(path).map_err(io_error)?;
        let len = file.metadata().map_err(io_error)?.len();
        let magic_len = mcap::MAGIC.len() as u64;
        if len < magic_len {
            return Err(ReadError::TooShort { path: path.to_owned(), len });
        }
        let mut magic = [0u8; 8];
        file.read_exact_at(&mut magic, 0).map_err(io_error)?;
        if magic[..] != *mcap::MAGIC {
            return Err(ReadError::NotMcap { path: path.to_owned() });
        }
        let layout = scan(&file, len, path)?;
        let metadata =
            RunMetadata::from_records(&layout.metadata).map_err(|reason| match reason {
                Some(reason) => ReadError::BadMetadata { path: path.to_owned(), reason },
                None => ReadError::NotSwarm {
                    path: path.to_owned(),
                    record: crate::metadata::RUN_RECORD,
                    found: found_names(&layout.metadata),
                },
            })?;
        Ok(Self {
            path: path.to_owned(),
            file,
            metadata,
            data_end: layout.data_end,
            truncated: layout.truncated,
        })
    }

    /// The run the recording holds.
    pub fn metadata(&self) -> &RunMetadata {
        &self.metadata
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the file ended without its footer (the recorder was killed):
    /// the messages up to the last complete chunk are still read.
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    /// Every message of every channel (bus and view), undecoded, in file
    /// order; ends after the first error.
    fn raw_messages(&self) -> impl Iterator<Item = Result<mcap::Message<'static>, ReadError>> + '_ {
        mcap::io::MessageReader::new_with_options(
            self.data_source(),
            LinearReaderOptions::default().with_skip_end_magic(true),
        )
        .map(|m| m.map_err(|source| ReadError::Mcap { path: self.path.clone(), source }))
    }

    /// The data records' bytes (from the magic to the data end or the cut).
    pub(crate) fn data_source(&self) -> impl Read + '_ {
        BufReader::with_capacity(
            1 << 16,
            FileSlice { file: &self.file, pos: 0, end: self.data_end },
        )
    }

    /// The size of the file in bytes.
    pub fn file_bytes(&self) -> u64 {
        self.file.metadata().map_or(0, |m| m.len())
    }

    /// The bus messages, in file order (view channels are skipped). After an
    /// `Err` about the file's structure the iterator ends; an `Err` about
    /// one message (it does not decode) is followed by the next message.
    pub fn messages(&self) -> impl Iterator<Item = Result<RecordedMessage, ReadError>> + '_ {
        Messages { reader: self, inner: self.raw_messages(), channels: HashMap::new(), kinds: None }
    }

    /// The bus messages of the topic kinds `kinds` only, in file order; the
    /// other channels are skipped without decoding (what [`Self::messages`]
    /// says holds otherwise). Re-deciding reads the states alone this way,
    /// not the decisions beside them.
    pub fn messages_of<'a>(
        &'a self,
        kinds: &'a [TopicKind],
    ) -> impl Iterator<Item = Result<RecordedMessage, ReadError>> + 'a {
        Messages {
            reader: self,
            inner: self.raw_messages(),
            channels: HashMap::new(),
            kinds: Some(kinds),
        }
    }
}

/// `, it has: a, b` for the names of `records`, or empty if there are none.
fn found_names(records: &[mcap::records::Metadata]) -> String {
    if records.is_empty() {
        return String::new();
    }
    let names: Vec<&str> = records.iter().map(|r| r.name.as_str()).collect();
    format!("; it has: {}", names.join(", "))
}

/// Walks the record headers after the magic: collects the metadata
/// records, finds where the data section ends and whether the file ends
/// without its footer.
fn scan(file: &File, len: u64, path: &Path) -> Result<Layout, ReadError> {
    let io_error = |source| ReadError::Io { path: path.to_owned(), source };
    let mut layout = Layout { metadata: Vec::new(), data_end: len, truncated: true };
    let mut offset = mcap::MAGIC.len() as u64;
    let mut data_end = None;
    loop {
        let mut prefix = [0u8; RECORD_PREFIX as usize];
        if offset + RECORD_PREFIX > len {
            break;
        }
        file.read_exact_at(&mut prefix, offset).map_err(io_error)?;
        let opcode = prefix[0];
        let body_len = u64::from_le_bytes(prefix[1..].try_into().unwrap_or([0xff; 8]));
        let Some(end) = (offset + RECORD_PREFIX).checked_add(body_len).filter(|&e| e <= len) else {
            break;
        };
        match opcode {
            op::METADATA => {
                let mut body = vec![0u8; body_len as usize];
                file.read_exact_at(&mut body, offset + RECORD_PREFIX).map_err(io_error)?;
                match mcap::parse_record(opcode, &body) {
                    Ok(mcap::records::Record::Metadata(m)) => layout.metadata.push(m),
                    Ok(_) => {}
                    Err(source) => return Err(ReadError::Mcap { path: path.to_owned(), source }),
                }
            }
            op::DATA_END => data_end = data_end.or(Some(offset)),
            op::FOOTER => {
                layout.truncated = false;
                layout.data_end = data_end.unwrap_or(offset);
                return Ok(layout);
            }
            _ => {}
        }
        offset = end;
    }
    layout.data_end = data_end.unwrap_or(offset);
    Ok(layout)
}

/// `file`'s bytes `pos..end`, read by position, so several readers of one
/// file never share a cursor.
struct FileSlice<'a> {
    file: &'a File,
    pos: u64,
    end: u64,
}

impl Read for FileSlice<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let left = usize::try_from(self.end - self.pos).unwrap_or(usize::MAX);
        let want = buf.len().min(left);
        if want == 0 {
            return Ok(0);
        }
        let n = self.file.read_at(&mut buf[..want], self.pos)?;
        self.pos += n as u64;
        Ok(n)
    }
}

/// What a channel's messages are to the reader.
enum ChannelRole {
    /// Not a bus channel (a view): skipped.
    Skip,
    /// A bus topic, decoded by its schema's decoder.
    Bus { topic: Topic, schema: String, decode: Decode },
    /// A bus channel whose schema this build does not read.
    UnknownSchema { topic: String, schema: String },
    /// A bus channel whose topic is not one of the recorded swarm's.
    ForeignTopic { topic: String, schema: String },
}

/// The iterator of [`RecordingReader::messages`].
struct Messages<'a, I> {
    reader: &'a RecordingReader,
    inner: I,
    channels: HashMap<u16, ChannelRole>,
    /// Only these kinds, if given.
    kinds: Option<&'a [TopicKind]>,
}

impl<I: Iterator<Item = Result<mcap::Message<'static>, ReadError>>> Iterator for Messages<'_, I> {
    type Item = Result<RecordedMessage, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let message = match self.inner.next()? {
                Ok(message) => message,
                Err(e) => return Some(Err(e)),
            };
            let (metadata, kinds) = (&self.reader.metadata, self.kinds);
            let role =
                self.channels.entry(message.channel.id).or_insert_with(|| {
                    match channel_role(&message.channel, metadata) {
                        ChannelRole::Bus { topic, .. }
                            if kinds.is_some_and(|k| !k.contains(&topic.kind())) =>
                        {
                            ChannelRole::Skip
                        }
                        role => role,
                    }
                });
            let path = || self.reader.path.clone();
            let (topic, schema, decode) = match role {
                ChannelRole::Skip => continue,
                ChannelRole::Bus { topic, schema, decode } => (*topic, schema, *decode),
                ChannelRole::UnknownSchema { topic, schema } => {
                    return Some(Err(ReadError::UnknownSchema {
                        path: path(),
                        topic: topic.clone(),
                        schema: schema.clone(),
                        known: decode::known_schemas(),
                    }));
                }
                ChannelRole::ForeignTopic { topic, schema } => {
                    return Some(Err(ReadError::ForeignTopic {
                        path: path(),
                        topic: topic.clone(),
                        schema: schema.clone(),
                        swarm: self.reader.metadata.scenario_name.clone(),
                    }));
                }
            };
            return Some(decoded(&message, topic, schema, decode).map_err(|reason| {
                ReadError::Decode {
                    path: path(),
                    topic: message.channel.topic.clone(),
                    schema: schema.clone(),
                    sequence: message.sequence,
                    reason,
                }
            }));
        }
    }
}

/// `message` of bus topic `topic` decoded, or why it does not decode.
fn decoded(
    message: &mcap::Message<'_>,
    topic: Topic,
    schema: &str,
    decode: Decode,
) -> Result<RecordedMessage, String> {
    let payload = decode(&message.data).map_err(|e| e.to_string())?;
    if payload.kind() != topic.kind() {
        return Err(format!(
            "schema {schema} gave a {:?} on a {:?} topic",
            payload.kind(),
            topic.kind()
        ));
    }
    Ok(RecordedMessage {
        topic,
        log_time_ns: message.log_time,
        publish_time_ns: message.publish_time,
        payload,
    })
}

/// Whether `channel` is a bus channel, and how its messages decode.
fn channel_role(channel: &mcap::Channel<'_>, metadata: &RunMetadata) -> ChannelRole {
    let Some(schema) = channel.schema.as_ref() else { return ChannelRole::Skip };
    let is_bus = channel.message_encoding == "json"
        && schema.encoding == "jsonschema"
        && decode::is_wire_schema(&schema.name);
    if !is_bus {
        return ChannelRole::Skip;
    }
    let (topic, schema_name) = (channel.topic.clone(), schema.name.clone());
    let Some(decode) = decode::decoder(&schema.name) else {
        return ChannelRole::UnknownSchema { topic, schema: schema_name };
    };
    match Topic::parse(&metadata.scenario_name, &channel.topic) {
        Some(parsed) if !parsed.is_event() => {
            ChannelRole::Bus { topic: parsed, schema: schema_name, decode }
        }
        _ => ChannelRole::ForeignTopic { topic, schema: schema_name },
    }
}

//! Errors of recording ([`RecordError`]) and of reading recordings back
//! ([`ReadError`]). Every reason names the file, and bad input (not an
//! MCAP file, a truncated header, an MCAP file of another program, a message
//! that does not decode) is an error with its reason, never a panic.

use std::path::PathBuf;

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// Creating, writing or finishing the file failed.
    #[error("recording {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The MCAP writer refused.
    #[error("recording {path}: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The writer's error.
        source: mcap::McapError,
    },
    /// A message did not encode as JSON.
    #[error("recording {topic}: {source}")]
    Encode {
        /// The topic's path.
        topic: String,
        /// The encoder's error.
        source: serde_json::Error,
    },
    /// The bus failed (or a signal arrived inside a bus call).
    #[error(transparent)]
    Bus(#[from] swarm_runtime::bus::BusError),
    /// The live view failed (e.g. its port is taken).
    #[error(transparent)]
    Live(#[from] crate::live::LiveError),
    /// An option is unusable (e.g. a topic glob that matches no topic).
    #[error("{0}")]
    Invalid(String),
}

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Shorter than an MCAP header.
    #[error("{path}: not an MCAP file: only {len} bytes (an MCAP file starts with 8 magic bytes)")]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Its length in bytes.
        len: u64,
    },
    /// Does not start with the MCAP magic.
    #[error("{path}: not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// An MCAP file without the swarm metadata: made by another program.
    #[error(
        "{path}: an MCAP file, but not a swarm recording (no `{record}` metadata record{found})"
    )]
    NotSwarm {
        /// The file.
        path: PathBuf,
        /// The metadata record that is missing.
        record: &'static str,
        /// What metadata it has instead, as `; it has: a, b`, or empty.
        found: String,
    },
    /// The swarm metadata is there but unreadable.
    #[error("{path}: bad swarm metadata: {reason}")]
    BadMetadata {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The MCAP structure is broken (beyond a missing footer).
    #[error("{path}: malformed MCAP: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        source: mcap::McapError,
    },
    /// A bus channel whose schema this build does not decode (a newer wire
    /// version, or a type it does not know).
    #[error(
        "{path}: channel {topic} has schema {schema}, which this build does not read (it reads {known})"
    )]
    UnknownSchema {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// The channel's schema name.
        schema: String,
        /// The schema names this build reads.
        known: String,
    },
    /// A bus channel whose topic is not one of the recorded swarm's.
    #[error("{path}: channel {topic} (schema {schema}) is not a topic of swarm `{swarm}`")]
    ForeignTopic {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// The channel's schema name.
        schema: String,
        /// The recorded swarm (scenario name).
        swarm: String,
    },
    /// One message does not decode with its channel's schema.
    #[error("{path}: message {sequence} on {topic} ({schema}) does not decode: {reason}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// The channel's schema name.
        schema: String,
        /// The message's sequence number.
        sequence: u32,
        /// What is wrong.
        reason: String,
    },
}

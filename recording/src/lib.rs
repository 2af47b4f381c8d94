//! swarm-hddm recordings: every bus topic of a run in one MCAP file that
//! any MCAP reader and Foxglove open, Foxglove views of the swarm, the live
//! view over the Foxglove WebSocket protocol, and reading recordings back.
//!
//! Writing: [`session::Recording`] (what the recorder process and
//! `swarm sim` call) takes each bus message, writes it on its topic's
//! channel ([`channel`]) and feeds the [`view`]s, all through
//! [`outputs::Outputs`] into the MCAP file ([`writer`]) and the optional
//! [`live`] view; [`bus::BusTap`] drains a deployment's subscribers into it;
//! [`filter`] picks the topics and [`metadata`] describes the run.
//! Reading: [`reader::RecordingReader`] gives the metadata and the decoded
//! bus messages ([`decode`]: by schema name, old versions included);
//! [`inspect`] summarises a file. Errors of both sides are in [`error`].

pub mod bus;
pub mod channel;
pub mod decode;
pub mod error;
pub mod filter;
pub mod inspect;
pub mod live;
pub mod metadata;
pub mod outputs;
pub mod reader;
pub mod session;
pub mod view;
pub mod writer;

pub use error::{ReadError, RecordError};
pub use filter::TopicFilter;
pub use metadata::{RunMetadata, wire_versions};
pub use reader::{RecordedMessage, RecordingReader};
pub use session::{Recording, RecordingOptions, RecordingSummary, TopicCount};

//! swarm-hddm recordings: every bus topic of a run in one MCAP file that
//! any MCAP reader and Foxglove open, Foxglove views of the swarm, the live
//! view over the Foxglove WebSocket protocol, and reading recordings back.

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

//! The middleware every swarm-hddm process links: the scenario configuration,
//! the wire types exchanged between robots, station and operator, and the
//! seeding rules that make runs reproducible, the topic names, and the
//! on-host bus (iceoryx2) that carries the wire types between processes,
//! the envelope they cross hosts in, and (feature `zenoh`) the network
//! transport with the bus's typed API; plus the pieces every process shares:
//! the latency histogram, the JSON writer, the re-send-until-acknowledged
//! outbox and the predictor of a periodic sender's next sample (`wake`).

pub mod bounds;
pub mod bus;
pub mod clock;
pub mod deployment;
pub mod envelope;
pub mod fleet;
pub mod json;
pub mod latency;
pub mod lock_file;
pub mod msg;
pub mod outbox;
pub mod records;
#[cfg(feature = "zenoh")]
pub mod remote;
pub mod scenario;
pub mod seed;
pub mod shard;
pub mod shown;
mod toml_file;
pub mod topic;
pub mod usage;
pub mod wake;

pub use scenario::{Scenario, ScenarioError};

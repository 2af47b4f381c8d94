//! The middleware every swarm-hddm process links: the scenario configuration,
//! the wire types exchanged between robots, station and operator, and the
//! seeding rules that make runs reproducible, the topic names, and the
//! on-host bus (iceoryx2) that carries the wire types between processes.

pub mod bus;
pub mod clock;
pub mod deployment;
pub mod msg;
pub mod scenario;
pub mod seed;
pub mod topic;

pub use scenario::{Scenario, ScenarioError};

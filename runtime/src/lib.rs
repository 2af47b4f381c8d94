//! The middleware every swarm-hddm process links: the scenario configuration,
//! the wire types exchanged between robots, station and operator, and the
//! seeding rules that make runs reproducible.

pub mod msg;
pub mod scenario;
pub mod seed;

pub use scenario::{Scenario, ScenarioError};

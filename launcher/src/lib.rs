//! The process roles of a deployment (agent, station, operator), the
//! supervisor that starts, watches and stops child processes, and
//! `swarm up`, the launcher built on it.

pub mod roles;
pub mod supervisor;
pub mod units;
pub mod up;

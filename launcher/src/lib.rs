//! The process roles of a deployment (agent, station, operator) and
//! `swarm up`, the launcher that starts, watches and stops them.

pub mod roles;
pub mod up;

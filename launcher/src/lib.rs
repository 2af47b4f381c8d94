//! The process roles of a deployment (agent, station, operator), the
//! supervisor that starts, watches and stops child processes, `swarm up`,
//! the launcher built on it, and the merge of a sharded station's run
//! folders into one (`merge`).

pub mod merge;
pub mod roles;
pub mod supervisor;
pub mod units;
pub mod up;

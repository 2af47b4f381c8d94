//! The `swarm` binary's library: the lockstep simulator, run folders,
//! summaries and plots. The binary only parses arguments and calls these.

pub mod bench;
pub mod eval;
pub mod observe;
pub mod plots;
pub mod roles;
pub mod run_folder;
pub mod sim;
pub mod summary;
pub mod tools;
pub mod trace;
pub mod up;

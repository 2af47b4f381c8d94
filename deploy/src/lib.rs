//! The `swarm` binary's library: the lockstep simulator, run folders, and plots.

pub mod plots;
pub mod trace;

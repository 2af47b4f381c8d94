//! How the benchmarks start their own child processes (the peer, the bench
//! bridges, the legs): the running `swarm` binary again, under the one
//! supervisor of [`swarm_launcher::supervisor`], which kills and reaps a
//! child on any failure.

use std::process::{Command, Stdio};

use crate::error::BenchError;

/// `swarm ARGS` of this very binary, stdin closed, stdout discarded, stderr
/// inherited, zenoh kept quiet ([`quiet_zenoh`]).
pub fn swarm(args: &[String]) -> Result<Command, BenchError> {
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args(args).stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::inherit());
    quiet_zenoh(&mut cmd);
    Ok(cmd)
}

/// Keeps zenoh's start-up warnings (gossip off, first connect refused) out
/// of a child's stderr unless the user chose a log filter.
pub fn quiet_zenoh(cmd: &mut Command) {
    if std::env::var_os("RUST_LOG").is_none() {
        cmd.env("RUST_LOG", "warn,zenoh=error");
    }
}

/// `--flag value` pairs as arguments.
pub fn flags<'a>(pairs: impl IntoIterator<Item = (&'a str, String)>) -> Vec<String> {
    pairs.into_iter().flat_map(|(flag, value)| [flag.to_string(), value]).collect()
}

/// Makes the calling child die with the benchmark that started it (the
/// parent-death signal of the supervisor).
pub fn die_with_parent() -> Result<(), BenchError> {
    swarm_launcher::supervisor::die_with_parent()
        .map_err(|e| BenchError::Protocol(format!("parent-death signal: {e}")))
}

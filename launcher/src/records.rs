//! What a launcher records about its deployment where its children can read
//! it: the domain's lock file (see `up::lock`), one line per process, the
//! launcher first (`launcher PID`), then each child it started (`station
//! PID`, `agent:2 PID`, ...). `swarm status` lists it; an agent reads it to
//! tell the deployment's own command writer from any other process.

use std::fs;
use std::path::PathBuf;

/// Where `domain`'s lock lives.
pub fn lock_path(domain: &str) -> PathBuf {
    std::env::temp_dir().join("swarm-hddm").join(format!("{domain}.lock"))
}

/// The processes `domain`'s lock records, launcher first: `(name, pid)`,
/// the name a role with its robot (`agent:2`); empty without a lock.
/// Whether each is still alive is the caller's to check.
pub fn recorded_processes(domain: &str) -> Vec<(String, u32)> {
    let text = fs::read_to_string(lock_path(domain)).unwrap_or_default();
    let entry = |l: &str| {
        let (name, pid) = l.rsplit_once(' ')?;
        Some((name.trim().to_owned(), pid.trim().parse().ok()?))
    };
    text.lines().filter_map(entry).collect()
}

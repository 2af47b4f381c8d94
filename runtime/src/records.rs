//! What a launcher records about its deployment where its children can read
//! it, and which writers a receiver therefore accepts.
//!
//! The record is the domain's lock file (the launcher's `up::lock`): one
//! line per process, the launcher first (`launcher PID`), then each child
//! it started (`station PID`, `agent:2 PID`, `bridge PID`, ...; a fleet
//! process, several robots in one, as `agent:1-64 PID`). `swarm status`
//! lists it.
//!
//! The writer slots of iceoryx2 services say how many processes may write
//! a topic, not which ones: when a writer dies its slot frees for the next
//! process to open the service. [`DeploymentWriters`] closes that gap for a
//! process started by the launcher the record names: it accepts a sample
//! only from a process the launcher recorded in a role that writes that
//! topic ([`Written`]): a robot's commands from the station or the bridge,
//! a robot's states from that robot's agent or the bridge. So a process of
//! the same user outside the deployment can neither command a robot nor
//! pass off states as a robot's, even in the slot a dead writer left, and a
//! restarted writer (recorded after the receiver started) is recognised.
//! A process started otherwise (by hand, by systemd) has no record to go by
//! and accepts every writer: the slots are then its only guard.
//!
//! ```
//! use swarm_runtime::records::{DeploymentWriters, Written};
//! // No launcher records this domain: every writer is accepted.
//! let mut writers = DeploymentWriters::new("records-doc-nobody");
//! assert!(!writers.checked());
//! assert!(writers.admits(Written::State(2), Some(4242)));
//! ```

use std::fs;
use std::path::PathBuf;
use std::time::SystemTime;

use crate::fleet::RobotRange;
use crate::topic::Topic;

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

/// A topic whose writers the deployment fixes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    /// A robot's commands: the station (on its host) or the bridge (on the
    /// robot's).
    Commands,
    /// Robot N's states: its agent (on its host) or the bridge (on a host
    /// it is remote to).
    State(u32),
}

impl Written {
    /// The writers `topic` has, if the deployment fixes them.
    pub fn of(topic: &Topic) -> Option<Self> {
        match topic {
            Topic::Command(_) => Some(Written::Commands),
            Topic::RobotState(robot) => Some(Written::State(*robot)),
            _ => None,
        }
    }

    /// Whether the recorded role `name` writes this topic.
    fn by(self, name: &str) -> bool {
        match self {
            Written::Commands => name == "station" || name == "bridge",
            Written::State(robot) => {
                name == "bridge"
                    || name
                        .strip_prefix("agent:")
                        .and_then(|n| n.parse::<RobotRange>().ok())
                        .is_some_and(|robots| robots.contains(robot))
            }
        }
    }
}

/// The writers a process under a launcher accepts (see the module docs).
#[derive(Debug)]
pub struct DeploymentWriters {
    /// The domain whose lock records the deployment; `None` when this
    /// process's parent is not that lock's launcher.
    domain: Option<String>,
    /// The processes last read from the record.
    known: Vec<(String, u32)>,
    /// The record's length and modification time when last read: an
    /// unknown writer makes the record be read again only if it has changed
    /// since, so a stream of forged samples costs one `stat` each, not one
    /// read. (The length too: file times have the kernel's coarse clock,
    /// and the launcher only appends.)
    read_at: Option<(u64, SystemTime)>,
}

impl DeploymentWriters {
    /// The writers of `domain`'s deployment, if this process's parent is
    /// the launcher its lock records.
    pub fn new(domain: &str) -> Self {
        let parent = std::os::unix::process::parent_id();
        let records = recorded_processes(domain);
        let launched =
            records.first().is_some_and(|(name, pid)| name == "launcher" && *pid == parent);
        let mut writers =
            Self { domain: launched.then(|| domain.to_owned()), known: Vec::new(), read_at: None };
        writers.read();
        writers
    }

    /// Whether a sample of `topic` from the process `writer` (`None`:
    /// unknown, its publisher already gone) is the deployment's own.
    pub fn admits(&mut self, topic: Written, writer: Option<u32>) -> bool {
        if self.domain.is_none() {
            return true;
        }
        let Some(pid) = writer else { return false };
        if !self.knows(topic, pid) && self.changed() {
            self.read();
        }
        self.knows(topic, pid)
    }

    /// Whether the check applies (this process runs under a launcher).
    pub fn checked(&self) -> bool {
        self.domain.is_some()
    }

    fn knows(&self, topic: Written, pid: u32) -> bool {
        self.known.iter().any(|(name, p)| *p == pid && topic.by(name))
    }

    fn modified(&self) -> Option<(u64, SystemTime)> {
        let meta = fs::metadata(lock_path(self.domain.as_ref()?)).ok()?;
        Some((meta.len(), meta.modified().ok()?))
    }

    fn changed(&self) -> bool {
        self.modified() != self.read_at
    }

    fn read(&mut self) {
        let Some(domain) = &self.domain else { return };
        // The time first: a line added during the read is read next time.
        self.read_at = self.modified();
        self.known = recorded_processes(domain);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_topic_is_written_by_its_roles_only() {
        assert!(Written::Commands.by("station") && Written::Commands.by("bridge"));
        assert!(!Written::Commands.by("agent:2") && !Written::Commands.by("operator"));
        assert!(Written::State(2).by("agent:2") && Written::State(2).by("bridge"));
        assert!(!Written::State(2).by("agent:3") && !Written::State(2).by("agent:23"));
        assert!(!Written::State(2).by("station") && !Written::State(2).by("agent:"));
        // A fleet process writes the states of each of its robots.
        assert!(Written::State(2).by("agent:1-3") && Written::State(3).by("agent:1-3"));
        assert!(!Written::State(4).by("agent:1-3") && !Written::State(2).by("agent:3-1"));
    }
}

//! Whose commands an agent takes.
//!
//! A robot's command service admits one writer per host (the station on
//! its host, the bridge on the robot's), so while the writer lives no
//! other process can write. When it dies its slot frees, and the next
//! process to open the service is the writer. Under `swarm up` that must be
//! the deployment's own: the restarted station or bridge. An agent whose
//! parent is the launcher that the domain's lock records therefore takes a
//! command only from a process the launcher recorded as its station or its
//! bridge (the writer's pid is what iceoryx2 records for the publisher's
//! node); any other writer's commands are dropped, counted and never
//! acknowledged. A restarted writer is recorded after the agent started,
//! so an unknown pid makes it read the record again. An agent started
//! otherwise (by hand, by systemd) has no launcher record to go by and
//! relies on the single writer slot alone.

use crate::records::recorded_processes;

/// The roles that write a robot's commands on its host.
const WRITER_ROLES: [&str; 2] = ["station", "bridge"];

/// The command writers an agent accepts.
#[derive(Debug)]
pub(super) struct CommandWriters {
    /// The domain whose lock records the deployment; `None` when this
    /// agent's parent is not that lock's launcher.
    domain: Option<String>,
    /// The station and bridge pids last read from the record.
    known: Vec<u32>,
}

impl CommandWriters {
    /// The writers of `domain`'s deployment, if this process's parent is
    /// the launcher its lock records.
    pub(super) fn new(domain: &str) -> Self {
        let parent = std::os::unix::process::parent_id();
        let records = recorded_processes(domain);
        let launched =
            records.first().is_some_and(|(name, pid)| name == "launcher" && *pid == parent);
        let mut writers = Self { domain: launched.then(|| domain.to_owned()), known: Vec::new() };
        writers.known = writers.read();
        writers
    }

    /// Whether a command from the process `writer` (`None`: unknown, its
    /// publisher already gone) is the deployment's own.
    pub(super) fn admits(&mut self, writer: Option<u32>) -> bool {
        if self.domain.is_none() {
            return true;
        }
        let Some(pid) = writer else { return false };
        if !self.known.contains(&pid) {
            self.known = self.read();
        }
        self.known.contains(&pid)
    }

    /// Whether the check applies (the agent runs under a launcher).
    pub(super) fn checked(&self) -> bool {
        self.domain.is_some()
    }

    fn read(&self) -> Vec<u32> {
        let Some(domain) = &self.domain else { return Vec::new() };
        let records = recorded_processes(domain);
        records
            .into_iter()
            .filter(|(name, _)| WRITER_ROLES.contains(&name.as_str()))
            .map(|(_, pid)| pid)
            .collect()
    }
}

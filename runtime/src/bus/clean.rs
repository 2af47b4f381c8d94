//! Crash recovery: removing what dead processes of a domain left behind,
//! without disturbing live ones.
//!
//! A process that is creating its node is not alive yet to iceoryx2's node
//! list: it writes the node's details before the monitor token that makes
//! it listed. The sweep of the domain's files therefore also looks for such
//! half-made nodes and leaves the domain alone while one is younger than
//! [`STARTING_GRACE`]; otherwise a `swarm up` started beside a starting
//! recorder would delete the recorder's node under it. A node whose
//! creation begins during the sweep itself (milliseconds) can still lose
//! its files; its creation then fails and [`Bus::open`](super::Bus::open)
//! tries again (for up to 2 s).

use std::path::Path;
use std::time::{Duration, SystemTime};

use iceoryx2::node::{DeadNodeView, NodeState};
use iceoryx2::prelude::*;

use super::config::Ipc;
use super::domain::{domain_config, file_prefix, quiet_iceoryx2_logs};
use super::error::BusError;

/// What [`Bus::clean`](super::Bus::clean) removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanReport {
    /// Dead nodes (crashed processes) whose resources were removed.
    pub dead_nodes: usize,
    /// Dead nodes whose resources could not be removed (permissions, or
    /// another process is removing them right now).
    pub failed_nodes: usize,
    /// Nodes that are still alive; their files are left alone.
    pub alive_nodes: usize,
    /// Nodes a process is creating right now (details written, no monitor
    /// token yet); while there is one, no file is swept.
    pub starting_nodes: usize,
    /// Left-over files of the domain removed from `/dev/shm` and
    /// `/tmp/iceoryx2` (only when no node of the domain is alive or starting).
    pub files_removed: usize,
}

/// How long a half-made node counts as starting: creating a node takes
/// milliseconds, so an older one is what a process that crashed while
/// creating it left, and is swept.
pub const STARTING_GRACE: Duration = Duration::from_secs(10);

/// Removes what crashed processes of `domain` left behind: the
/// resources of dead nodes (and with them services nobody uses any
/// more), and, when no node of the domain is alive or starting, every
/// remaining file with the domain's prefix in `/dev/shm` and
/// `/tmp/iceoryx2`. Live and starting processes are never disturbed.
pub(super) fn clean(domain: &str) -> Result<CleanReport, BusError> {
    quiet_iceoryx2_logs();
    let iox_config = domain_config(domain)?;
    let prefix = file_prefix(domain)?;
    let mut report = CleanReport::default();
    let (_, dead) = list_nodes(&iox_config, domain)?;
    for view in dead {
        match view.blocking_remove_stale_resources(Duration::from_secs(1)) {
            Ok(()) => report.dead_nodes += 1,
            Err(e) => {
                tracing::warn!(domain, error = ?e, "could not remove a dead bus node");
                report.failed_nodes += 1;
            }
        }
    }
    // Counted again after the removals (up to a second each): a process
    // may have started meanwhile.
    (report.alive_nodes, _) = list_nodes(&iox_config, domain)?;
    let node_dir = Path::new(iox_config.global.node_dir().to_string().as_str()).to_path_buf();
    let monitor_suffix = iox_config.global.node.monitor_suffix.to_string();
    report.starting_nodes = starting_nodes(&node_dir, &prefix, &monitor_suffix, SystemTime::now());
    if report.alive_nodes == 0 && report.starting_nodes == 0 {
        let root = std::path::PathBuf::from(iox_config.global.root_path().to_string());
        report.files_removed =
            remove_prefixed(Path::new("/dev/shm"), &prefix) + remove_prefixed(&root, &prefix);
    }
    Ok(report)
}

/// How many nodes of `domain` are alive.
pub(super) fn alive_nodes(domain: &str) -> Result<usize, BusError> {
    quiet_iceoryx2_logs();
    Ok(list_nodes(&domain_config(domain)?, domain)?.0)
}

/// The domain's listed nodes: how many are alive, and the dead ones.
/// Unreadable or inconsistent ones are neither; their files go in the sweep.
fn list_nodes(
    iox_config: &Config,
    domain: &str,
) -> Result<(usize, Vec<DeadNodeView<Ipc>>), BusError> {
    let (mut alive, mut dead) = (0, Vec::new());
    Node::<Ipc>::list(iox_config, |state| {
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(view) => dead.push(view),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| BusError::Transport {
        op: "list nodes",
        topic: "*".to_owned(),
        domain: domain.to_owned(),
        detail: format!("{e:?}"),
    })?;
    Ok((alive, dead))
}

/// Node directories in `node_dir` (named by node id) holding a file of the
/// domain (`prefix`) but no monitor token (`<prefix><id><monitor_suffix>*`
/// beside them), changed less than [`STARTING_GRACE`] before `now`: nodes a
/// process is creating.
fn starting_nodes(node_dir: &Path, prefix: &str, monitor_suffix: &str, now: SystemTime) -> usize {
    let Ok(entries) = std::fs::read_dir(node_dir) else {
        return 0;
    };
    let entries: Vec<_> = entries.flatten().collect();
    let names: Vec<String> =
        entries.iter().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    entries
        .iter()
        .zip(&names)
        .filter(|(entry, id)| {
            let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
            let token = format!("{prefix}{id}{monitor_suffix}");
            let young = entry.metadata().and_then(|m| m.modified()).is_ok_and(|changed| {
                now.duration_since(changed).unwrap_or_default() < STARTING_GRACE
            });
            is_dir
                && young
                && holds_prefixed(&entry.path(), prefix)
                && !names.iter().any(|n| n.starts_with(&token))
        })
        .count()
}

/// Whether the directory `dir` holds a file whose name starts with `prefix`.
fn holds_prefixed(dir: &Path, prefix: &str) -> bool {
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries.flatten().any(|e| e.file_name().to_string_lossy().starts_with(prefix))
    })
}

/// Removes every file below `dir` whose name starts with `prefix`, and
/// directories emptied by that; returns how many files went.
fn remove_prefixed(dir: &Path, prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let path = entry.path();
        let Ok(kind) = entry.file_type() else {
            continue;
        };
        let name = entry.file_name();
        let ours = name.to_string_lossy().starts_with(prefix);
        if kind.is_dir() {
            let inside = remove_prefixed(&path, prefix);
            removed += inside;
            if ours || inside > 0 {
                // Only if now empty (node directories are named by node
                // id, not prefixed): never touch what is not ours.
                let _ = std::fs::remove_dir(&path);
            }
        } else if ours && std::fs::remove_file(&path).is_ok() {
            removed += 1;
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    const PREFIX: &str = "iox2.swarm.d.";
    const MONITOR: &str = ".node_monitor";

    /// A node directory `id` in `nodes` holding `file`.
    fn node(nodes: &Path, id: &str, file: &str) {
        std::fs::create_dir(nodes.join(id)).unwrap();
        std::fs::write(nodes.join(id).join(file), b"").unwrap();
    }

    #[test]
    fn a_node_with_details_and_no_token_is_starting_until_the_grace_passes() {
        let nodes = tempfile::tempdir().unwrap();
        let dir = nodes.path();
        node(dir, "11", "iox2.swarm.d.node.details");
        // Listed: its token is beside the directory.
        node(dir, "22", "iox2.swarm.d.node.details");
        std::fs::write(dir.join("iox2.swarm.d.22.node_monitor_owner_lock"), b"").unwrap();
        // Another domain's half-made node.
        node(dir, "33", "iox2.swarm.other.node.details");
        let now = SystemTime::now();
        assert_eq!(starting_nodes(dir, PREFIX, MONITOR, now), 1);
        assert_eq!(starting_nodes(dir, PREFIX, MONITOR, now + STARTING_GRACE), 0);
        assert_eq!(starting_nodes(&dir.join("missing"), PREFIX, MONITOR, now), 0);
    }
}

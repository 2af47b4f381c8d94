//! Crash recovery: removing what dead processes of a domain left behind,
//! without disturbing live ones.

use std::time::Duration;

use iceoryx2::node::NodeState;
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
    /// Left-over files of the domain removed from `/dev/shm` and
    /// `/tmp/iceoryx2` (only when no node of the domain is alive).
    pub files_removed: usize,
}

/// Removes what crashed processes of `domain` left behind: the
/// resources of dead nodes (and with them services nobody uses any
/// more), and, when no node of the domain is alive, every remaining
/// file with the domain's prefix in `/dev/shm` and `/tmp/iceoryx2`.
/// Live processes are never disturbed.
pub(super) fn clean(domain: &str) -> Result<CleanReport, BusError> {
    quiet_iceoryx2_logs();
    let iox_config = domain_config(domain)?;
    let prefix = file_prefix(domain)?;
    let mut report = CleanReport::default();
    let mut dead = Vec::new();
    Node::<Ipc>::list(&iox_config, |state| {
        match state {
            NodeState::Alive(_) => report.alive_nodes += 1,
            NodeState::Dead(view) => dead.push(view),
            // Half-made or unreadable nodes: their files go in the sweep below.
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
    for view in dead {
        match view.blocking_remove_stale_resources(Duration::from_secs(1)) {
            Ok(()) => report.dead_nodes += 1,
            Err(e) => {
                tracing::warn!(domain, error = ?e, "could not remove a dead bus node");
                report.failed_nodes += 1;
            }
        }
    }
    if report.alive_nodes == 0 {
        let root = std::path::PathBuf::from(iox_config.global.root_path().to_string());
        report.files_removed = remove_prefixed(std::path::Path::new("/dev/shm"), &prefix)
            + remove_prefixed(&root, &prefix);
    }
    Ok(report)
}

/// Removes every file below `dir` whose name starts with `prefix`, and
/// directories emptied by that; returns how many files went.
fn remove_prefixed(dir: &std::path::Path, prefix: &str) -> usize {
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

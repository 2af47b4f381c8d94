//! One shard's run folder as the merge reads it: never written to.

use std::fs;
use std::path::{Path, PathBuf};

use serde_json::Value;
use swarm_runtime::deployment::{Deployment, ShardConfig};
use swarm_sim::record::EventKind;
use swarm_sim::run_folder::{EVENTS_HEADER, TRAJECTORY_HEADER, partial_path};

use super::error::MergeError;
use super::rows::{self, Row};

/// What one shard's run folder holds.
#[derive(Debug)]
pub(super) struct ShardRun {
    /// The shard, as the manifest gives it.
    pub shard: ShardConfig,
    /// The folder read: the one named, or its `.partial` if the shard's
    /// run was never committed.
    pub folder: PathBuf,
    /// Its `summary.json`, if it has one.
    pub summary: Option<Value>,
    /// Why its run is incomplete; `None` for a committed, complete run.
    pub incomplete: Option<String>,
    /// Its `events.csv`.
    pub events: Vec<Row>,
    /// Its `trajectory.csv`.
    pub trajectory: Vec<Row>,
}

impl ShardRun {
    /// Reads the run folder `given` of `shard` and checks it is that
    /// shard's: written on its host, in `deployment`'s station mode, with
    /// entries only for robots the shard supervises or recorded taking over.
    pub fn read(
        deployment: &Deployment,
        shard: &ShardConfig,
        given: &Path,
    ) -> Result<Self, MergeError> {
        let (folder, committed) = if given.is_dir() {
            (given.to_path_buf(), true)
        } else if partial_path(given).is_dir() {
            (partial_path(given), false)
        } else {
            let partial = partial_path(given);
            let why =
                format!("no run folder of shard {} here (nor {})", shard.name, partial.display());
            return Err(MergeError::bad(given, why));
        };
        let summary = read_summary(&folder.join("summary.json"))?;
        let csv = |name: &str, header| rows::read(&folder.join(name), header);
        let mut run = Self {
            shard: shard.clone(),
            incomplete: None,
            events: csv("events.csv", EVENTS_HEADER)?.unwrap_or_default(),
            trajectory: csv("trajectory.csv", TRAJECTORY_HEADER)?.unwrap_or_default(),
            folder,
            summary,
        };
        run.incomplete = run.why_incomplete(committed);
        run.check_host()?;
        run.check_robots(deployment)?;
        Ok(run)
    }

    /// The path of its `summary.json`.
    pub fn summary_path(&self) -> PathBuf {
        self.folder.join("summary.json")
    }

    /// Its robots' entries in `summary.json`, by id.
    pub fn entries(&self) -> impl Iterator<Item = (u32, &Value)> {
        let robots = self.summary.as_ref().and_then(|s| s["robots"].as_array());
        robots.into_iter().flatten().map(|r| (robot_id(r), r))
    }

    /// Whether its events end with `robot` taken over: a `shard_lost` row
    /// for it (written by a standby, the takeover) after its last
    /// `shard_returned` row (the handback), if any.
    pub fn took_over(&self, robot: u32) -> bool {
        let lost = format!(",{},", EventKind::ShardLost.as_str());
        let back = format!(",{},", EventKind::ShardReturned.as_str());
        let mut changes = self.events.iter().filter(|e| e.robot == robot);
        changes
            .rfind(|e| e.text.contains(&lost) || e.text.contains(&back))
            .is_some_and(|e| e.text.contains(&lost))
    }

    /// Why the run is incomplete, if it is.
    fn why_incomplete(&self, committed: bool) -> Option<String> {
        let Some(summary) = &self.summary else {
            return Some("its station wrote no summary.json".into());
        };
        if summary["complete"] == false {
            let end = summary["station_end"].as_str().unwrap_or("?");
            return Some(format!("its station ended before the run did ({end})"));
        }
        (!committed).then(|| "its run folder was never committed (.partial)".into())
    }

    /// A summary with the host's bridge counters must be of the shard's host.
    fn check_host(&self) -> Result<(), MergeError> {
        let bridges = self.summary.as_ref().and_then(|s| s["bridges"].as_array());
        let mut hosts = bridges.into_iter().flatten().filter_map(|b| b["host"].as_str());
        if let Some(other) = hosts.find(|h| *h != self.shard.host) {
            return Err(MergeError::bad(
                self.summary_path(),
                format!(
                    "written on host {other}, but shard {} runs on {}: the folder of another \
                     shard or deployment",
                    self.shard.name, self.shard.host
                ),
            ));
        }
        Ok(())
    }

    /// Each robot entry must be one of the shard's own robots, or one of a
    /// shard it stands by for that its events record taking over; no robot
    /// twice.
    fn check_robots(&self, deployment: &Deployment) -> Result<(), MergeError> {
        let mut seen = Vec::new();
        for (id, _) in self.entries() {
            let owner = deployment.shard_of_robot(id);
            let standby = owner.and_then(|o| deployment.standby_of(o));
            let why = if id == 0 {
                "a robot entry without a robot id (1, 2, ...)".to_owned()
            } else if seen.contains(&id) {
                format!("robot {id} has two entries")
            } else if owner.is_none() {
                format!("robot {id} is in no shard of the manifest: a folder of another deployment")
            } else if owner.is_some_and(|o| o.name == self.shard.name) {
                String::new()
            } else if standby.is_none_or(|s| s.name != self.shard.name) {
                let owner = owner.map_or("", |o| o.name.as_str());
                format!(
                    "robot {id} is shard {owner}'s and {} does not stand by for it: a folder of \
                     another shard or deployment",
                    self.shard.name
                )
            } else if !self.took_over(id) {
                format!(
                    "robot {id}'s final state is claimed here, but {} (its standby) recorded no \
                     takeover of it (no shard_lost event, or a shard_returned after it)",
                    self.shard.name
                )
            } else {
                String::new()
            };
            if !why.is_empty() {
                return Err(MergeError::bad(self.summary_path(), why));
            }
            seen.push(id);
        }
        Ok(())
    }
}

/// A robot entry's id; 0, which no robot has, if it has none.
pub(super) fn robot_id(entry: &Value) -> u32 {
    entry["id"].as_u64().and_then(|id| u32::try_from(id).ok()).unwrap_or(0)
}

/// The station summary at `path`; `None` if there is none; an error if it
/// is unreadable, not JSON, or not a station's (`mode` `up`).
fn read_summary(path: &Path) -> Result<Option<Value>, MergeError> {
    let text = match fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(MergeError::io(path)(e)),
    };
    let summary: Value = serde_json::from_str(&text)
        .map_err(|e| MergeError::bad(path, format!("not a summary (malformed JSON: {e})")))?;
    match summary["mode"].as_str() {
        Some("up") => Ok(Some(summary)),
        Some("up-host") => Err(MergeError::bad(
            path,
            "the summary of a host without a station shard (mode up-host), not a shard's",
        )),
        mode => Err(MergeError::bad(
            path,
            format!("mode {mode:?}: not the summary of a station shard's run (mode \"up\")"),
        )),
    }
}

//! The merged `summary.json`: each robot's entry from the shard that
//! supervised it last, totals over the merged robots, every shard's alerts,
//! and what each shard's folder held.

use serde_json::{Value, json};
use swarm_runtime::deployment::Deployment;

use super::error::MergeError;
use super::source::ShardRun;

/// The fields every shard's summary of one run agrees on.
const RUN_FIELDS: [&str; 6] = ["schema_version", "scenario", "seed", "dt", "horizon", "trigger"];

/// The merged summary and the robots it has no entry for.
pub(super) struct MergedSummary {
    /// The `summary.json` to write.
    pub summary: Value,
    /// Robots of the manifest no shard's summary has an entry for.
    pub missing: Vec<u32>,
}

/// Merges the summaries of `runs` (one per shard of `deployment`, in its
/// order) whose merged events file holds `events` rows; `folders[i]` is
/// where run `i`'s folder lies inside the merged one. Refuses summaries of
/// different runs.
pub(super) fn merge(
    deployment: &Deployment,
    runs: &[ShardRun],
    folders: &[String],
    events: usize,
) -> Result<MergedSummary, MergeError> {
    let first = check_one_run(runs)?;
    let chosen = choose(deployment, runs);
    let mut robots = Vec::new();
    let mut missing = Vec::new();
    for (id, from) in &chosen {
        match from {
            Some((i, entry)) => {
                let mut entry = (*entry).clone();
                entry["shard"] = runs[*i].shard.name.clone().into();
                robots.push(entry);
            }
            None => missing.push(*id),
        }
    }
    let mut summary = json!({ "mode": "merged" });
    for field in RUN_FIELDS.into_iter().chain(["hddm"]) {
        summary[field] = first.map_or(Value::Null, |s| s[field].clone());
    }
    summary["complete"] = missing.is_empty().into();
    summary["missing_robots"] = missing.clone().into();
    summary["messages"] = messages(runs, &chosen, &robots);
    summary["robots"] = robots.into();
    summary["alerts"] = runs
        .iter()
        .filter_map(|r| r.summary.as_ref()?["alerts"].as_array())
        .flatten()
        .cloned()
        .collect::<Vec<_>>()
        .into();
    summary["events"] = events.into();
    summary["shards"] = shards(runs, &chosen, folders);
    Ok(MergedSummary { summary, missing })
}

/// Each robot of the manifest, in id order, with the run its entry comes
/// from and that entry.
type Chosen<'a> = Vec<(u32, Option<(usize, &'a Value)>)>;

/// Each robot's entry (see [`Chosen`]): its standby's if that took it over
/// (and has its entry), else its own shard's, else none.
fn choose<'a>(deployment: &Deployment, runs: &'a [ShardRun]) -> Chosen<'a> {
    let mut ids: Vec<u32> = deployment.shards().iter().flat_map(|s| s.robots.clone()).collect();
    ids.sort_unstable();
    let run_of = |name: &str| runs.iter().position(|r| r.shard.name == name);
    let entry = |i: usize, id: u32| runs[i].entries().find(|(r, _)| *r == id).map(|(_, e)| (i, e));
    ids.into_iter()
        .map(|id| {
            let owner = deployment.shard_of_robot(id);
            let standby =
                owner.and_then(|o| deployment.standby_of(o)).and_then(|s| run_of(&s.name));
            let own = owner.and_then(|o| run_of(&o.name));
            (id, [standby, own].into_iter().flatten().find_map(|i| entry(i, id)))
        })
        .collect()
}

/// The robots whose entries came from run `i`.
fn merged_from(chosen: &Chosen, i: usize) -> Vec<u32> {
    chosen.iter().filter(|(_, from)| from.is_some_and(|(j, _)| j == i)).map(|(id, _)| *id).collect()
}

/// The first summary with the run's fields, after checking every other
/// summary has the same ones: the folders are of one run.
fn check_one_run(runs: &[ShardRun]) -> Result<Option<&Value>, MergeError> {
    let full: Vec<&ShardRun> = runs
        .iter()
        .filter(|r| r.summary.as_ref().is_some_and(|s| s["scenario"].is_string()))
        .collect();
    let Some(first) = full.first() else { return Ok(None) };
    let of =
        |r: &ShardRun| RUN_FIELDS.map(|f| r.summary.as_ref().map_or(Value::Null, |s| s[f].clone()));
    let expected = of(first);
    for other in &full[1..] {
        let got = of(other);
        if let Some(k) = (0..RUN_FIELDS.len()).find(|&k| got[k] != expected[k]) {
            return Err(MergeError::bad(
                other.summary_path(),
                format!(
                    "{} {} here but {} in {}: not the same run (another scenario or deployment)",
                    RUN_FIELDS[k],
                    got[k],
                    expected[k],
                    first.summary_path().display()
                ),
            ));
        }
    }
    Ok(first.summary.as_ref())
}

/// The robot state messages over the merged `robots`: the entries'
/// received and gaps, plus the samples a shard counted missing at the ends
/// of its robots' streams (its total's gaps less its entries'), for each
/// shard every entry of which was merged; sent is the station's view,
/// received plus gaps, as in each shard's own summary.
fn messages(runs: &[ShardRun], chosen: &Chosen, robots: &[Value]) -> Value {
    let sum = |field: &str| robots.iter().map(|r| r["messages"][field].as_u64().unwrap_or(0)).sum();
    let received: u64 = sum("received");
    let mut gaps: u64 = sum("gaps");
    for (i, run) in runs.iter().enumerate() {
        let merged = merged_from(chosen, i);
        let all_merged = run.entries().all(|(id, _)| merged.contains(&id));
        let Some(total) = run.summary.as_ref().and_then(|s| s["messages"]["gaps"].as_u64()) else {
            continue;
        };
        if all_merged {
            let own: u64 =
                run.entries().map(|(_, r)| r["messages"]["gaps"].as_u64().unwrap_or(0)).sum();
            gaps += total.saturating_sub(own);
        }
    }
    json!({ "sent": received + gaps, "received": received, "gaps": gaps, "sent_source": "station" })
}

/// What each shard contributed and whether its run completed.
fn shards(runs: &[ShardRun], chosen: &Chosen, folders: &[String]) -> Value {
    let entries = runs.iter().enumerate().zip(folders).map(|((i, run), folder)| {
        let merged = merged_from(chosen, i);
        json!({
            "name": run.shard.name,
            "host": run.shard.host,
            "robots": run.shard.robots,
            "standby": run.shard.standby,
            "merged_robots": merged,
            "source": run.folder.display().to_string(),
            "folder": folder,
            "complete": run.incomplete.is_none(),
            "incomplete": run.incomplete,
        })
    });
    entries.collect::<Vec<_>>().into()
}

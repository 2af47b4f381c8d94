//! One run folder from the run folders of a deployment's station shards
//! (`swarm merge`).
//!
//! A sharded station (`[[shards]]` of the manifest) leaves one run folder
//! per shard host, each with its own robots. [`merge_shards`] writes, from
//! the manifest and every shard's folder, one merged run folder:
//!
//! - `summary.json` (`mode` `merged`): the run's fields (scenario, seed,
//!   dt, horizon, trigger, threshold design), each robot's entry, tagged
//!   with its `shard`, the robot state totals over the merged robots, every
//!   shard's alerts (their ids name their shard), the number of merged
//!   events, and per shard its name, host, robots, the robots whose entries
//!   came from it, the folder it was read from, and whether its run
//!   completed (and if not, why). `complete` says every robot of the
//!   manifest has an entry; `missing_robots` names those that do not;
//! - `events.csv` and `trajectory.csv`: every shard's rows, as written, in
//!   time order, with a last column `shard`;
//! - `shards/<name>/`: a copy of each shard's folder, whole, so the merged
//!   folder keeps every result the shards wrote (their logs, recordings,
//!   plots and latencies, which do not add up across shards).
//!
//! **Which entry a robot gets.** The entry of the shard that supervised it
//! last: its standby's if the standby's events record taking it over (a
//! `shard_lost` row for the robot; from then to the end the standby
//! supervised it, and as it ran the robot's HDDM from the start on the same
//! samples its entry covers the whole run), else its own shard's. An entry
//! of a robot the shard neither owns nor recorded taking over is refused
//! as bad input, so two shards never both claim a robot's final state.
//!
//! **Totals.** Received and gaps are the merged entries' sums, plus, for a
//! shard all of whose entries were merged, the samples it counted missing
//! at the ends of its robots' streams (its own total's gaps less its
//! entries'); sent is received plus gaps, the stations' view. Drop counts
//! and latencies stay in each shard's own summary: a standby's count every
//! sample it watched, and percentiles do not add.
//!
//! **What it guarantees.** The shards' folders are only read, never
//! written, and the merged folder may not lie inside one. A shard's folder
//! is the one named or, if its run was never committed, that name's
//! `.partial` (recorded as incomplete, as is a folder without a summary or
//! with a summary saying its station ended early); its rows and its copy
//! are merged all the same. A shard missing from the list, named twice or
//! unknown, a folder that is not there, an unreadable or malformed file, a
//! folder written on another host than its shard's or holding robots of
//! another deployment, and shards of different runs (scenario, seed, ...)
//! are errors naming the file, before anything is written. The merged
//! folder is written like a run's: into `OUT.partial/` under its lock,
//! renamed to `OUT` once complete (a merge that fails while writing leaves
//! `OUT.partial/`); an existing `OUT` is replaced only if forced, and only
//! once the new one is complete.

mod error;
mod rows;
mod source;
mod summary;

use std::fs;
use std::path::{Path, PathBuf};

use swarm_runtime::deployment::{Deployment, ShardConfig};
use swarm_runtime::json::write_json;
use swarm_sim::run_folder::{Claim, EVENTS_HEADER, TRAJECTORY_HEADER, partial_path};

pub use error::MergeError;
use source::ShardRun;

/// One shard's run folder, as the caller names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardFolder {
    /// The shard's name in the manifest.
    pub shard: String,
    /// Its run folder (the `--out` of its host's `swarm up`).
    pub dir: PathBuf,
}

/// What a merge wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Merged {
    /// The merged run folder.
    pub dir: PathBuf,
    /// Robots of the manifest no shard's summary had an entry for.
    pub missing_robots: Vec<u32>,
    /// Each shard whose run is incomplete, and why.
    pub incomplete_shards: Vec<(String, String)>,
}

/// Merges the run folders `folders` of every shard of `deployment` into
/// the new run folder `out`, replacing an old `out` only if `force` (see
/// the module docs).
pub fn merge_shards(
    deployment: &Deployment,
    folders: &[ShardFolder],
    out: &Path,
    force: bool,
) -> Result<Merged, MergeError> {
    let runs = read_all(deployment, folders)?;
    for run in &runs {
        refuse_overlap(out, run)?;
    }
    let copies: Vec<String> = runs.iter().map(|r| format!("shards/{}", r.shard.name)).collect();
    let events = runs.iter().map(|r| r.events.len()).sum();
    // Every check is made before the folder is claimed.
    let merged = summary::merge(deployment, &runs, &copies, events)?;
    let claim = Claim::new(out, force)?;
    let partial = claim.partial().to_path_buf();
    // The claim's `logs/` is for a run's processes; a merge has none.
    let _ = fs::remove_dir(partial.join("logs"));
    for (run, copy) in runs.iter().zip(&copies) {
        copy_folder(&run.folder, &partial.join(copy))?;
    }
    let named = |rows: fn(&ShardRun) -> &[rows::Row]| -> Vec<(&str, &[rows::Row])> {
        runs.iter().map(|r| (r.shard.name.as_str(), rows(r))).collect()
    };
    rows::write_merged(&partial.join("events.csv"), EVENTS_HEADER, &named(|r| &r.events))?;
    let trajectory = named(|r| &r.trajectory);
    rows::write_merged(&partial.join("trajectory.csv"), TRAJECTORY_HEADER, &trajectory)?;
    let path = partial.join("summary.json");
    write_json(&path, &merged.summary).map_err(MergeError::io(&path))?;
    let dir = claim.commit()?;
    let incomplete_shards =
        runs.iter().filter_map(|r| Some((r.shard.name.clone(), r.incomplete.clone()?))).collect();
    Ok(Merged { dir, missing_robots: merged.missing, incomplete_shards })
}

/// Every shard's run, in the manifest's order, once each shard of
/// `deployment` is named exactly once in `folders`.
fn read_all(deployment: &Deployment, folders: &[ShardFolder]) -> Result<Vec<ShardRun>, MergeError> {
    let known: Vec<String> =
        deployment.shards().iter().map(|s| format!("{} (on {})", s.name, s.host)).collect();
    for (i, f) in folders.iter().enumerate() {
        if deployment.shards().iter().all(|s| s.name != f.shard) {
            return Err(MergeError::Shards(format!(
                "`{}` is no shard of the manifest; its shards are {}",
                f.shard,
                known.join(", ")
            )));
        }
        if folders[..i].iter().any(|g| g.shard == f.shard) {
            return Err(MergeError::Shards(format!("shard `{}` is named twice", f.shard)));
        }
    }
    let folder_of = |name: &str| folders.iter().find(|f| f.shard == name);
    if let Some(s) = deployment.shards().iter().find(|s| folder_of(&s.name).is_none()) {
        return Err(MergeError::Shards(format!(
            "no run folder given for shard `{}` (on {}): name every shard's, {}",
            s.name,
            s.host,
            known.join(", ")
        )));
    }
    let read = |s: &ShardConfig| folder_of(&s.name).map(|f| ShardRun::read(deployment, s, &f.dir));
    deployment.shards().iter().filter_map(read).collect()
}

/// Refuses an `out` that is, holds or lies inside `run`'s folder, and one
/// whose `.partial` (which a forced claim removes) is that folder.
fn refuse_overlap(out: &Path, run: &ShardRun) -> Result<(), MergeError> {
    let absolute = |p: &Path| -> Option<PathBuf> {
        let name = p.file_name()?;
        let parent = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        Some(fs::canonicalize(parent).ok()?.join(name))
    };
    // A path whose parent does not exist yet lies in no existing folder.
    let (Some(out_abs), Some(partial_abs), Ok(shard_abs)) =
        (absolute(out), absolute(&partial_path(out)), fs::canonicalize(&run.folder))
    else {
        return Ok(());
    };
    if out_abs.starts_with(&shard_abs)
        || shard_abs.starts_with(&out_abs)
        || partial_abs == shard_abs
    {
        return Err(MergeError::bad(
            out,
            format!(
                "overlaps shard {}'s run folder {}: the merge never writes into a shard's folder",
                run.shard.name,
                run.folder.display()
            ),
        ));
    }
    Ok(())
}

/// Copies folder `from` to the new folder `to`, whole (symbolic links as
/// links).
fn copy_folder(from: &Path, to: &Path) -> Result<(), MergeError> {
    fs::create_dir_all(to).map_err(MergeError::io(to))?;
    for entry in fs::read_dir(from).map_err(MergeError::io(from))? {
        let entry = entry.map_err(MergeError::io(from))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        let kind = entry.file_type().map_err(MergeError::io(&src))?;
        if kind.is_dir() {
            copy_folder(&src, &dst)?;
        } else if kind.is_symlink() {
            let target = fs::read_link(&src).map_err(MergeError::io(&src))?;
            std::os::unix::fs::symlink(target, &dst).map_err(MergeError::io(&dst))?;
        } else {
            fs::copy(&src, &dst).map_err(MergeError::io(&src))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use serde_json::{Value, json};

    use super::*;

    /// The demo's two shards: west (robots 1-2, standby east) and east (robot 3).
    const MANIFEST: &str = include_str!("../../../deploy/hosts/demo-shards.toml");

    struct Fixture {
        tmp: tempfile::TempDir,
        deployment: Deployment,
    }

    impl Fixture {
        fn new() -> Self {
            let tmp = tempfile::tempdir().unwrap();
            let manifest = tmp.path().join("hosts.toml");
            fs::write(&manifest, MANIFEST).unwrap();
            let deployment = Deployment::load(&manifest, 3).unwrap();
            Self { tmp, deployment }
        }

        fn path(&self, name: &str) -> PathBuf {
            self.tmp.path().join(name)
        }

        /// A shard's run folder `name` written on `host`: `robots` as
        /// (id, received, gaps), `tail` more gaps in its total, its
        /// `events` rows (after the header).
        fn shard(
            &self,
            name: &str,
            host: &str,
            robots: &[(u32, u64, u64)],
            tail: u64,
            events: &str,
        ) {
            let entries: Vec<Value> = robots
                .iter()
                .map(|&(id, received, gaps)| {
                    json!({ "id": id, "messages": { "received": received, "gaps": gaps } })
                })
                .collect();
            let received: u64 = robots.iter().map(|r| r.1).sum();
            let gaps = robots.iter().map(|r| r.2).sum::<u64>() + tail;
            let alerts: Vec<Value> =
                robots.iter().map(|r| json!({ "id": { "robot": r.0 }, "host": host })).collect();
            self.write(
                name,
                &json!({
                    "schema_version": 1, "mode": "up", "scenario": "paper", "seed": 0,
                    "dt": 0.01, "horizon": 30.0, "trigger": "hddm", "hddm": { "threshold": 3.0 },
                    "robots": entries, "alerts": alerts, "bridges": [{ "host": host }],
                    "messages": { "sent": received + gaps, "received": received, "gaps": gaps },
                }),
                events,
            );
        }

        fn write(&self, name: &str, summary: &Value, events: &str) {
            let dir = self.path(name);
            fs::create_dir_all(dir.join("logs")).unwrap();
            fs::write(dir.join("logs/station.log"), format!("{name}'s log\n")).unwrap();
            fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
            fs::write(dir.join("events.csv"), format!("{EVENTS_HEADER}\n{events}")).unwrap();
            let rows: String = summary["robots"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|r| Some(format!("0.5,{},1,2,0,0,0.1,3,0\n", r["id"].as_u64()?)))
                .collect();
            fs::write(dir.join("trajectory.csv"), format!("{TRAJECTORY_HEADER}\n{rows}")).unwrap();
        }

        fn merge(&self, shards: &[(&str, &str)], out: &str) -> Result<Merged, MergeError> {
            let folders: Vec<ShardFolder> = shards
                .iter()
                .map(|(shard, dir)| ShardFolder { shard: (*shard).into(), dir: self.path(dir) })
                .collect();
            merge_shards(&self.deployment, &folders, &self.path(out), false)
        }
    }

    fn read_json(path: &Path) -> Value {
        serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
    }

    /// Every file under `dir` with its bytes, to see nothing changed.
    fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
        let mut all = Vec::new();
        for e in fs::read_dir(dir).unwrap().flatten() {
            if e.file_type().unwrap().is_dir() {
                all.extend(snapshot(&e.path()));
            } else {
                all.push((e.path(), fs::read(e.path()).unwrap()));
            }
        }
        all.sort();
        all
    }

    fn ids(s: &Value) -> Vec<(u64, String)> {
        let robots = s["robots"].as_array().unwrap();
        robots.iter().map(|r| (r["id"].as_u64().unwrap(), r["shard"].to_string())).collect()
    }

    #[test]
    fn two_shards_merge_into_one_folder_that_keeps_both() {
        let f = Fixture::new();
        f.shard(
            "a",
            "hostA",
            &[(1, 3000, 0), (2, 2990, 10)],
            0,
            "6.23,2,alert_raised,\"s1/r2-e1, open\"\n",
        );
        f.shard(
            "c",
            "hostC",
            &[(3, 2995, 1)],
            4,
            "-5.6,0,action_accepted,snapshot\n17.9,3,goal_reached,\n",
        );
        let before = (snapshot(&f.path("a")), snapshot(&f.path("c")));
        let merged = f.merge(&[("east", "c"), ("west", "a")], "run").unwrap();
        assert_eq!(merged.dir, f.path("run"));
        assert!(merged.missing_robots.is_empty() && merged.incomplete_shards.is_empty());
        let s = read_json(&f.path("run/summary.json"));
        assert_eq!(
            (&s["mode"], &s["complete"], &s["scenario"]),
            (&json!("merged"), &json!(true), &json!("paper"))
        );
        let want = [(1, "\"west\""), (2, "\"west\""), (3, "\"east\"")];
        assert_eq!(ids(&s), want.map(|(i, n)| (i, n.to_owned())));
        // East's 4 samples missing at its streams' ends count too.
        assert_eq!(
            s["messages"],
            json!({ "sent": 9000, "received": 8985, "gaps": 15, "sent_source": "station" })
        );
        assert_eq!(s["alerts"].as_array().unwrap().len(), 3);
        assert_eq!(s["events"], 3);
        let shards = s["shards"].as_array().unwrap();
        assert_eq!(shards[0]["name"], "west");
        assert_eq!(
            (&shards[0]["host"], &shards[0]["merged_robots"]),
            (&json!("hostA"), &json!([1, 2]))
        );
        assert_eq!(
            (&shards[1]["folder"], &shards[1]["complete"]),
            (&json!("shards/east"), &json!(true))
        );
        assert_eq!(shards[1]["source"], f.path("c").display().to_string());
        let events = fs::read_to_string(f.path("run/events.csv")).unwrap();
        assert_eq!(
            events,
            "t,robot,kind,detail,shard\n-5.6,0,action_accepted,snapshot,east\n\
             6.23,2,alert_raised,\"s1/r2-e1, open\",west\n17.9,3,goal_reached,,east\n"
        );
        let trajectory = fs::read_to_string(f.path("run/trajectory.csv")).unwrap();
        assert_eq!(trajectory.lines().count(), 4, "{trajectory}");
        assert!(trajectory.ends_with("0.5,3,1,2,0,0,0.1,3,0,east\n"), "{trajectory}");
        // Each shard's folder is copied whole and left as it was.
        assert_eq!(
            fs::read_to_string(f.path("run/shards/west/logs/station.log")).unwrap(),
            "a's log\n"
        );
        assert_eq!(
            fs::read(f.path("run/shards/east/summary.json")).unwrap(),
            fs::read(f.path("c/summary.json")).unwrap()
        );
        assert_eq!((snapshot(&f.path("a")), snapshot(&f.path("c"))), before);
        assert!(!f.path("run/logs").exists() && !f.path("run.partial").exists());
        // A second merge onto the same folder is refused, the first kept.
        assert!(matches!(
            f.merge(&[("east", "c"), ("west", "a")], "run"),
            Err(MergeError::Folder(_))
        ));
        assert_eq!(read_json(&f.path("run/summary.json")), s);
    }

    #[test]
    fn a_killed_shard_leaves_a_partial_folder_and_its_robots_come_from_the_standby() {
        let f = Fixture::new();
        let failed = json!({
            "schema_version": 1, "mode": "up", "complete": false, "station_end": "signal 9",
            "bridges": [{ "host": "hostA" }],
        });
        f.write("a.partial", &failed, "6.23,2,alert_raised,s1/r2-e1\n");
        let lost = "9.05,1,shard_lost,\"shard west (s1, on hostA): taken over by east\"\n\
                    9.05,2,shard_lost,\"shard west (s1, on hostA): taken over by east\"\n";
        f.shard("c", "hostC", &[(1, 3000, 0), (2, 3000, 0), (3, 3000, 0)], 0, lost);
        let merged = f.merge(&[("west", "a"), ("east", "c")], "run").unwrap();
        assert!(merged.missing_robots.is_empty());
        assert_eq!(merged.incomplete_shards.len(), 1);
        assert!(merged.incomplete_shards[0].1.contains("signal 9"), "{merged:?}");
        let s = read_json(&f.path("run/summary.json"));
        assert_eq!(s["complete"], true, "every robot has its entry");
        let want = [(1, "\"east\""), (2, "\"east\""), (3, "\"east\"")];
        assert_eq!(ids(&s), want.map(|(i, n)| (i, n.to_owned())));
        assert_eq!(s["messages"]["received"], 9000);
        let west = &s["shards"][0];
        assert_eq!((&west["complete"], &west["merged_robots"]), (&json!(false), &json!([])));
        assert_eq!(west["source"], f.path("a.partial").display().to_string());
        assert!(f.path("run/shards/west/summary.json").is_file());
        // Forced onto the killed shard's own name, whose `.partial` it is:
        // refused, the shard's folder kept.
        let folders = [("west", "a"), ("east", "c")]
            .map(|(shard, dir)| ShardFolder { shard: shard.into(), dir: f.path(dir) });
        let e = merge_shards(&f.deployment, &folders, &f.path("a"), true).unwrap_err();
        assert!(e.to_string().contains("never writes into a shard's folder"), "{e}");
        assert!(f.path("a.partial/summary.json").is_file());
        let events = fs::read_to_string(f.path("run/events.csv")).unwrap();
        assert!(events.contains("6.23,2,alert_raised,s1/r2-e1,west\n"), "{events}");
        assert_eq!(events.matches(",shard_lost,").count(), 2);

        // A shard that stalled but finished: the standby took its robots
        // over, so their entries are the standby's, and the stalled
        // shard's own gap total (of the robots it lost) is left out.
        f.shard("a2", "hostA", &[(1, 1000, 5), (2, 1000, 5)], 7, "");
        let _ = f.merge(&[("west", "a2"), ("east", "c")], "run2").unwrap();
        let s = read_json(&f.path("run2/summary.json"));
        assert_eq!(ids(&s), want.map(|(i, n)| (i, n.to_owned())));
        assert_eq!(
            s["messages"],
            json!({ "sent": 9000, "received": 9000, "gaps": 0, "sent_source": "station" })
        );
        assert_eq!(s["shards"][0]["merged_robots"], json!([]));
    }

    #[test]
    fn a_shard_that_returned_gets_its_robots_back_and_the_standby_may_not_claim_them() {
        let f = Fixture::new();
        f.shard("a", "hostA", &[(1, 3000, 0), (2, 2980, 20)], 0, "");
        let lost = "9.05,1,shard_lost,\"shard west: taken over by east\"\n\
                    9.05,2,shard_lost,\"shard west: taken over by east\"\n";
        let back = "11.1,1,shard_returned,\"shard west: handed back by east\"\n\
                    11.1,2,shard_returned,\"shard west: handed back by east\"\n";
        let both = format!("{lost}{back}");
        f.shard("c", "hostC", &[(3, 3000, 0)], 0, &both);
        let merged = f.merge(&[("west", "a"), ("east", "c")], "run").unwrap();
        assert!(merged.missing_robots.is_empty() && merged.incomplete_shards.is_empty());
        let s = read_json(&f.path("run/summary.json"));
        let want = [(1, "\"west\""), (2, "\"west\""), (3, "\"east\"")];
        assert_eq!(ids(&s), want.map(|(i, n)| (i, n.to_owned())));
        let events = fs::read_to_string(f.path("run/events.csv")).unwrap();
        assert_eq!(events.matches(",shard_returned,").count(), 2, "{events}");
        // Handed back, yet claimed by the standby: refused.
        f.shard("claims", "hostC", &[(2, 3000, 0), (3, 3000, 0)], 0, &both);
        let e = f.merge(&[("west", "a"), ("east", "claims")], "run2").unwrap_err();
        assert!(e.to_string().contains("or a shard_returned after it"), "{e}");
        // Lost a second time after the return: the standby's again.
        let twice = format!("{both}13.0,2,shard_lost,\"shard west: taken over by east\"\n");
        f.shard("again", "hostC", &[(2, 3000, 0), (3, 3000, 0)], 0, &twice);
        f.shard("a1", "hostA", &[(1, 3000, 0)], 0, "");
        let _ = f.merge(&[("west", "a1"), ("east", "again")], "run3").unwrap();
        let s = read_json(&f.path("run3/summary.json"));
        let want = [(1, "\"west\""), (2, "\"east\""), (3, "\"east\"")];
        assert_eq!(ids(&s), want.map(|(i, n)| (i, n.to_owned())));
    }

    #[test]
    fn bad_input_is_refused_naming_the_file_and_nothing_is_written() {
        let f = Fixture::new();
        f.shard("a", "hostA", &[(1, 3000, 0), (2, 3000, 0)], 0, "");
        f.shard("c", "hostC", &[(3, 3000, 0)], 0, "");
        f.shard("b", "hostB", &[(3, 3000, 0)], 0, "");
        f.shard("claims", "hostC", &[(2, 3000, 0), (3, 3000, 0)], 0, "");
        fs::create_dir_all(f.path("bad")).unwrap();
        fs::write(f.path("bad/summary.json"), "{ \"mode\": ").unwrap();
        let mut host = read_json(&f.path("b/summary.json"));
        host["mode"] = "up-host".into();
        f.write("host", &host, "");
        let mut other = read_json(&f.path("c/summary.json"));
        other["seed"] = 7.into();
        f.write("other", &other, "");
        let mut no_id = read_json(&f.path("c/summary.json"));
        no_id["robots"][0].as_object_mut().unwrap().remove("id");
        f.write("no-id", &no_id, "");
        let before = snapshot(f.tmp.path());
        // (shard, folder) pairs, the file the error names, what it says.
        type Case<'a> = (&'a [(&'a str, &'a str)], &'a str, &'a str);
        let cases: [Case; 11] = [
            (&[("west", "a"), ("east", "nowhere")], "nowhere", "no run folder of shard east"),
            (&[("west", "a"), ("east", "bad")], "bad/summary.json", "malformed JSON"),
            (&[("west", "a"), ("east", "host")], "host/summary.json", "mode up-host"),
            (&[("west", "a"), ("east", "b")], "b/summary.json", "written on host hostB"),
            (&[("west", "a"), ("east", "other")], "other/summary.json", "seed 7 here but 0"),
            (&[("west", "a"), ("east", "claims")], "claims/summary.json", "recorded no takeover"),
            (&[("west", "a"), ("east", "no-id")], "no-id/summary.json", "without a robot id"),
            (&[("west", "c"), ("east", "c")], "c/summary.json", "written on host hostC"),
            (&[("west", "a")], "", "no run folder given for shard `east`"),
            (&[("west", "a"), ("east", "c"), ("west", "a")], "", "`west` is named twice"),
            (&[("west", "a"), ("north", "c")], "", "`north` is no shard of the manifest"),
        ];
        for (shards, file, why) in cases {
            let e = f.merge(shards, "run").unwrap_err().to_string();
            assert!(e.contains(why), "{shards:?}: {e}");
            let named = file.is_empty() || e.contains(&f.path(file).display().to_string());
            assert!(named, "{shards:?}: {e}");
        }
        // Into a shard's own folder: refused before anything is written.
        let e = f.merge(&[("west", "a"), ("east", "c")], "a/merged").unwrap_err();
        assert!(e.to_string().contains("never writes into a shard's folder"), "{e}");
        let after = snapshot(f.tmp.path());
        let changed: Vec<&Path> = after
            .iter()
            .filter(|file| !before.contains(file))
            .chain(before.iter().filter(|file| !after.contains(file)))
            .map(|(path, _)| path.as_path())
            .collect();
        assert!(changed.is_empty(), "written or changed: {changed:?}");
    }
}

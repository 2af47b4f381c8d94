//! The paper scenario across three simulated hosts (network namespaces with
//! private /dev/shm and /tmp/iceoryx2, joined by a Linux bridge), through
//! `deploy/multihost-demo.sh`. Needs root and iproute2, as CI has. The
//! script removes every namespace, link and process it made; the tests check
//! that too. Traffic stays inside the namespaces the script made. The demo
//! runs under mutual TLS with the manifest's access control by default.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use crate::common::{episodes, f, repo_root, robot, scenario, serial, sim, summary, swarm_bin};
use serde_json::{Value, json};
use swarm_launcher::supervisor::{NextLine, Stream, Supervised, piped};

/// Longest one run of the demo script may take.
const DEMO_LIMIT: Duration = Duration::from_secs(180);

/// Runs the demo script with `extra` into `out` (under mTLS + ACL unless
/// `--tcp`) and checks it left nothing behind; returns its stderr.
pub fn demo(out: &Path, extra: &[&str]) -> String {
    assert!(
        Command::new("id").arg("-u").output().map(|o| o.stdout.starts_with(b"0")).unwrap_or(false),
        "the multi-host tests need root (network namespaces); CI runs as root"
    );
    let mut script = Command::new(repo_root().join("deploy/multihost-demo.sh"));
    script.arg("--out").arg(out).args(extra).env("SWARM", swarm_bin());
    let mut demo =
        Supervised::spawn("multihost demo", piped(script)).expect("the demo script runs");
    // On SIGINT the script removes what it made before it exits.
    let status = match demo.wait_timeout(DEMO_LIMIT).expect("wait") {
        Some(status) => status,
        None => demo.stop(Duration::from_secs(30)).expect("stop the demo"),
    };
    let mut stderr = String::new();
    while let NextLine::Line(l) = demo.next_line(Stream::Stderr, Duration::from_secs(1)) {
        stderr.push_str(&l);
        stderr.push('\n');
    }
    assert!(status.success(), "demo failed: {status}\n{stderr}");
    // Nothing of the demo is left: no namespace, no link.
    let netns = Command::new("ip").args(["netns", "list"]).output().unwrap();
    let links = Command::new("ip").args(["-o", "link"]).output().unwrap();
    let tag = "sw";
    for text in [String::from_utf8_lossy(&netns.stdout), String::from_utf8_lossy(&links.stdout)] {
        assert!(
            !text
                .lines()
                .any(|l| l.contains(&format!("{tag}hostA")) || l.contains(&format!("br{tag}"))),
            "the demo left namespaces or links behind:\n{text}"
        );
    }
    stderr
}

fn bridge<'a>(s: &'a Value, host: &str) -> &'a Value {
    s["bridges"]
        .as_array()
        .and_then(|b| b.iter().find(|b| b["host"] == host))
        .unwrap_or_else(|| panic!("no bridge stats of {host} in {s}"))
}

#[test]
fn three_hosts_reproduce_the_lockstep_timeline_through_zenoh_only() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let reference = sim(&scenario("paper"), &tmp.path().join("sim"), &["--no-plots"]);
    let out = tmp.path().join("run");
    demo(&out, &["--speed", "5"]);
    let s = summary(&out);
    assert_eq!(s["mode"], "up");
    // Under mutual TLS with the manifest's access control, fresh keys owner-only.
    let security = out.join("hosts/security");
    let manifest = fs::read_to_string(security.join("manifest.toml")).unwrap();
    assert!(manifest.contains("mode = \"mtls\""), "{manifest}");
    for h in ["hostA", "hostB", "hostC"] {
        let key = fs::metadata(security.join(format!("certs/{h}.key"))).unwrap();
        assert_eq!(std::os::unix::fs::PermissionsExt::mode(&key.permissions()) & 0o777, 0o600);
    }

    let ep_sim = &episodes(robot(&reference, 2))[0];
    let eps = episodes(robot(&s, 2));
    assert_eq!(eps.len(), 1, "robot 2 episodes: {eps:?}");
    assert!(
        (f(&eps[0]["on"]) - f(&ep_sim["on"])).abs() <= 0.05 + 1e-9,
        "on {} vs {}",
        eps[0]["on"],
        ep_sim["on"]
    );
    let dur = f(&eps[0]["off"]) - f(&eps[0]["applied_at"]);
    let dur_sim = f(&ep_sim["off"]) - f(&ep_sim["applied_at"]);
    assert!((dur - dur_sim).abs() <= 0.05 + 1e-9, "human task {dur} vs {dur_sim}");
    for id in [1, 3] {
        assert!(episodes(robot(&s, id)).is_empty());
    }

    // Only through zenoh: hostC runs no agent, its own iceoryx2 is private,
    // and every robot sample the station accepted was injected by hostC's bridge.
    let roles: Vec<&str> =
        s["processes"].as_array().unwrap().iter().map(|p| p["role"].as_str().unwrap()).collect();
    assert!(!roles.contains(&"agent"), "hostC ran an agent: {roles:?}");
    let received = f(&s["messages"]["received"]);
    assert!(received >= 0.99 * 9000.0, "station received {received}");
    let c_in = f(&bridge(&s, "hostC")["received"]["state"]);
    assert!(c_in >= received, "station got {received} states, hostC's bridge injected only {c_in}");
    let host_a = summary(&out.join("hosts/hostA"));
    let a_out = f(&bridge(&host_a, "hostA")["sent"]["state"]);
    assert!(
        (5990.0..=6000.0).contains(&a_out),
        "hostA's bridge sent {a_out} states of robots 1, 2"
    );
    let host_b = summary(&out.join("hosts/hostB"));
    assert!(f(&bridge(&host_b, "hostB")["sent"]["state"]) >= 2990.0);
    for h in [&host_a, &host_b] {
        assert_eq!(h["mode"], "up-host");
        assert!(h["processes"].as_array().unwrap().iter().all(|p| p["role"] != "station"));
    }
    // The command crossed from hostC (the station's: the one sender of
    // commands) to hostA and was acknowledged back.
    assert!(f(&bridge(&s, "hostC")["sent"]["command"]) >= 1.0);
    assert!(f(&bridge(&host_a, "hostA")["received"]["command"]) >= 1.0);
    // Through the alert protocol: one alert, answered by the scripted operator.
    let alerts = s["alerts"].as_array().unwrap();
    assert_eq!(alerts.len(), 1, "{alerts:?}");
    assert_eq!(
        (alerts[0]["outcome"].as_str(), alerts[0]["responded_by"].as_str()),
        (Some("responded"), Some("operator"))
    );
    assert_eq!(alerts[0]["id"]["robot"], 2);
}

#[test]
fn cutting_host_b_loses_robot_3_and_restoring_it_brings_it_back() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    // Speed 2: the cut at 3 s wall (sim 6 s) lasts 3 s wall (6 s of samples).
    let stderr = demo(&out, &["--speed", "2", "--cut-b", "3:3"]);
    assert!(stderr.contains("hostB link down") && stderr.contains("hostB link up"), "{stderr}");
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    let kinds: Vec<(f64, &str)> = events
        .lines()
        .filter(|l| l.split(',').nth(1) == Some("3"))
        .filter_map(|l| {
            let mut p = l.split(',');
            let t = p.next()?.parse().ok()?;
            let kind = p.nth(1)?;
            kind.starts_with("robot_").then_some((t, kind))
        })
        .collect();
    assert!(kinds.len() >= 2, "robot 3 lost/back events: {kinds:?}\n{events}");
    assert_eq!(kinds[0].1, "robot_lost");
    assert_eq!(kinds.last().unwrap().1, "robot_back");
    // Lost within 2 s of wall time of the cut (sim time at speed 2: 4 s after 6 s).
    assert!((6.0..=10.0).contains(&kinds[0].0), "lost at sim {}", kinds[0].0);
    let s = summary(&out);
    let gaps = f(&s["messages"]["gaps"]);
    assert!(gaps > 0.0, "the cut lost samples and the station counted them");
    let r3 = robot(&s, 3);
    assert!(!r3["goal_reached_at"].is_null(), "robot 3 kept control of itself during the cut");
}

#[test]
fn a_killed_bridge_restarts_with_a_new_session_and_the_lost_samples_are_counted() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    // Speed 2: the kill at 3 s wall is at sim 6 s; the restart takes 0.5 s
    // of back-off plus a new session.
    let stderr = demo(&out, &["--speed", "2", "--kill-bridge-b", "3"]);
    assert!(stderr.contains("hostB bridge (pid"), "{stderr}");
    let host_b = summary(&out.join("hosts/hostB"));
    let restarts: Vec<&str> =
        host_b["restarts"].as_array().unwrap().iter().filter_map(|r| r.as_str()).collect();
    assert!(
        restarts.len() == 1 && restarts[0].starts_with("bridge: signal 9"),
        "hostB's restarts: {restarts:?}"
    );
    assert_eq!(host_b["failures"].as_array().map(Vec::len), Some(0), "{host_b}");
    // The new bridge carried robot 3 again: the station saw it lost, then
    // back, and counted what it missed meanwhile.
    let s = summary(&out);
    let r3 = robot(&s, 3);
    let (received, gaps) = (f(&r3["messages"]["received"]), f(&r3["messages"]["gaps"]));
    assert!(gaps > 0.0, "robot 3's samples lost while its bridge was dead are counted: {r3}");
    assert!(received > 2000.0, "robot 3's samples after the restart arrived: {r3}");
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    let robot_3: Vec<&str> = events
        .lines()
        .filter(|l| l.split(',').nth(1) == Some("3"))
        .filter_map(|l| l.split(',').nth(2))
        .filter(|k| k.starts_with("robot_"))
        .collect();
    assert_eq!(robot_3.last(), Some(&"robot_back"), "robot 3's events: {robot_3:?}");
    assert!(!r3["goal_reached_at"].is_null(), "robot 3 reached its goal");
}

#[test]
fn the_cross_host_bench_reports_every_leg_and_the_ratio_to_the_sum_of_the_raw_legs() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bench");
    demo(&out, &["--bench", "--quick"]);
    let text = fs::read_to_string(out.join("bench.json")).expect("bench.json");
    let b: Value = serde_json::from_str(&text).expect("bench.json parses");
    let recorded = f(&b["rounds"]) * (f(&b["samples_per_round"]) - f(&b["warmup"]));
    assert!(recorded > 0.0, "{b}");
    for leg in ["bridged", "bridged-tls", "iox-a", "zenoh", "iox-c"] {
        let l = &b["legs"][leg];
        // Every message is accounted for; a few may be lost to zenoh's
        // drop-on-congestion when a loaded VM stalls a send task, never many.
        let (samples, lost) = (f(&l["samples"]), f(&l["lost"]));
        assert_eq!(
            samples + lost,
            recorded,
            "{leg}: {samples} samples + {lost} lost, expected {recorded}"
        );
        assert!(lost <= recorded / 100.0, "{leg}: {lost} of {recorded} lost");
        let (p50, p99, max) = (f(&l["p50_us"]), f(&l["p99_us"]), f(&l["max_us"]));
        assert!(0.0 < p50 && p50 <= p99 && p99 <= max, "{leg}: p50 {p50}, p99 {p99}, max {max}");
    }
    let sum = &b["sum"];
    assert!(f(&sum["samples"]) >= recorded * 0.99);
    // The sum is of the raw legs' percentiles, and the ratios come from the reported figures.
    for q in ["p50", "p99"] {
        let key = format!("{q}_us");
        let parts: f64 = ["iox-a", "zenoh", "iox-c"].iter().map(|l| f(&b["legs"][l][&key])).sum();
        assert!((f(&sum[&key]) - parts).abs() < 0.01, "sum {q} {} vs {parts}", sum[&key]);
        let ratio = f(&b["legs"]["bridged"][&key]) / f(&sum[&key]);
        let reported = f(&b[format!("ratio_{q}")]);
        assert!((reported - ratio).abs() <= 0.0005 + 1e-9, "ratio_{q} {reported} vs {ratio}");
        // What mutual TLS adds: bridged-tls over bridged, of the same run.
        let tls = f(&b["legs"]["bridged-tls"][&key]) / f(&b["legs"]["bridged"][&key]);
        let reported = f(&b[format!("tls_ratio_{q}")]);
        assert!((reported - tls).abs() <= 0.0005 + 1e-9, "tls_ratio_{q} {reported} vs {tls}");
    }
    eprintln!("bridged-tls / bridged: p50 {}, p99 {}", b["tls_ratio_p50"], b["tls_ratio_p99"]);
    // The bridged messages went through both bridges.
    let named = |name: String| {
        let all = b["bridges"].as_array().unwrap();
        all.iter().find(|x| x["bridge"] == name.as_str()).unwrap_or_else(|| panic!("no {name}"))
    };
    for (leg, tag) in [("bridged", ""), ("bridged-tls", "tls-")] {
        let host_a = named(format!("bridge-{tag}hostA"));
        let host_c = named(format!("bridge-{tag}hostC"));
        assert!(f(&host_a["sent"]["state"]) >= recorded, "{leg}: hostA's bridge: {host_a}");
        assert!(
            f(&host_c["received"]["state"]) >= f(&b["legs"][leg]["samples"]),
            "{leg}: hostC's bridge: {host_c}"
        );
        // The deployment's own traffic passes the access control whole.
        assert_eq!(f(&host_c["acl_denied"]), 0.0, "{leg}: hostC's bridge: {host_c}");
    }
    assert!(
        b["machine"]["cpus"].as_u64().unwrap_or(0) >= 1
            && b["command"].as_str().unwrap_or("").contains("bench hosts")
    );
}

/// `swarm bench scale --deployment` across the three hosts, the station
/// whole and in two shards: every robot's samples add up, each shard reports
/// its own robots, and every host its agents and its bridge.
#[test]
fn the_scale_bench_across_hosts_accounts_for_every_robot_per_shard_and_host() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("scale");
    let manifest = |name: &str| repo_root().join("deploy/hosts").join(name).display().to_string();
    let (whole, sharded) = (manifest("demo.toml"), manifest("demo-shards.toml"));
    let args = ["--bench-scale", "--", "--deployment", &whole, "--deployment", &sharded];
    let sizes = ["--sizes", "6", "--rate", "20", "--seconds", "2", "--robots-per-process", "2"];
    demo(&out, &[&args[..], &sizes[..]].concat());
    let text = fs::read_to_string(out.join("scale.json")).expect("scale.json");
    let report: Value = serde_json::from_str(&text).expect("scale.json parses");
    let results = report["results"].as_array().expect("results");
    assert_eq!(results.len(), 2, "{report}");
    for (r, shards) in results
        .iter()
        .zip([&[("station", "hostC", 6)][..], &[("west", "hostA", 4), ("east", "hostC", 2)]])
    {
        assert_eq!((f(&r["robots"]), f(&r["due"]), f(&r["sent"])), (6.0, 240.0, 240.0), "{r}");
        assert_eq!(f(&r["robots_unaccounted"]), 0.0, "{r}");
        assert_eq!(f(&r["robots_taken_over"]), 0.0, "{r}");
        assert!(r["accounted"].as_bool().unwrap_or(false), "{r}");
        assert_eq!(f(&r["received"]) + f(&r["gaps"]), 240.0, "{r}");
        let got: Vec<(String, String, f64)> = r["shards"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                (
                    s["name"].as_str().unwrap().into(),
                    s["host"].as_str().unwrap().into(),
                    f(&s["robots"]),
                )
            })
            .collect();
        let want: Vec<(String, String, f64)> =
            shards.iter().map(|&(n, h, k)| (n.into(), h.into(), f64::from(k))).collect();
        assert_eq!(got, want, "{r}");
        for s in r["shards"].as_array().unwrap() {
            assert!(f(&s["decision_latency"]["p50_us"]) > 0.0 && f(&s["cpu_percent"]) > 0.0, "{s}");
        }
        let hosts = r["hosts"].as_array().unwrap();
        let robots: Vec<f64> = hosts.iter().map(|h| f(&h["robots"])).collect();
        assert_eq!(robots, [4.0, 2.0, 0.0], "{r}");
        for h in hosts {
            // Every host's bridge carried something and says what it cost.
            let carried = f(&h["bridge_sent"]) + f(&h["bridge_received"]);
            assert!(carried > 0.0 && f(&h["bridge_cpu_percent"]) > 0.0, "{h}");
            assert!(f(&h["bridge_peak_rss_kb"]) > 0.0 && f(&h["bridge_drops"]) == 0.0, "{h}");
        }
        assert_eq!(f(&hosts[0]["agent_processes"]), 2.0, "{r}");
        assert!(
            out.join(format!(
                "{}-6/hostA/summary.json",
                if shards.len() == 1 { "demo" } else { "demo-shards" }
            ))
            .exists()
        );
    }
}

/// The merged run folder `out` of a `--shards` demo, checked: robots 1-3
/// once each, robot j's entry that of shard `from[j - 1]`'s own folder
/// (kept whole in `out/shards/<name>`), the totals and events those of
/// both shards together.
fn merged_shards(out: &Path, from: [&str; 3]) -> Value {
    let s = summary(out);
    assert_eq!((s["mode"].as_str(), s["complete"].as_bool()), (Some("merged"), Some(true)), "{s}");
    let shard = |name: &str| summary(&out.join("shards").join(name));
    let robots = s["robots"].as_array().unwrap();
    let ids: Vec<(u64, &str)> =
        robots.iter().map(|r| (r["id"].as_u64().unwrap(), r["shard"].as_str().unwrap())).collect();
    assert_eq!(ids, [(1, from[0]), (2, from[1]), (3, from[2])], "{s}");
    for entry in robots {
        let mut own = entry.clone();
        own.as_object_mut().unwrap().remove("shard");
        let id = entry["id"].as_u64().unwrap();
        assert_eq!(&own, robot(&shard(entry["shard"].as_str().unwrap()), id), "robot {id}");
    }
    let (west, east) = (shard("west"), shard("east"));
    for field in ["sent", "received", "gaps"] {
        let of = |s: &Value| s["messages"][field].as_f64().unwrap_or(0.0);
        assert_eq!(f(&s["messages"][field]), of(&west) + of(&east), "{field}: {s}");
    }
    let alerts = |s: &Value| s["alerts"].as_array().map_or(0, Vec::len);
    assert_eq!(alerts(&s), alerts(&west) + alerts(&east));
    let rows = |p: PathBuf| fs::read_to_string(p).unwrap().lines().count() - 1;
    let events = rows(out.join("events.csv"));
    assert_eq!(
        events,
        rows(out.join("shards/west/events.csv")) + rows(out.join("shards/east/events.csv"))
    );
    assert_eq!(f(&s["events"]), events as f64);
    s
}

/// The station as two shards, neither lost: each supervises and writes its
/// own robots, and west's alert reaches the one operator on east's host.
#[test]
fn two_shards_each_supervise_and_alert_their_own_robots() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    demo(&out, &["--shards"]);
    let (east, west) = (summary(&out.join("shards/east")), summary(&out.join("shards/west")));
    let ids = |s: &Value| -> Vec<u64> {
        s["robots"].as_array().unwrap().iter().map(|r| r["id"].as_u64().unwrap()).collect()
    };
    assert_eq!((ids(&west), ids(&east)), (vec![1, 2], vec![3]));
    let alerts = west["alerts"].as_array().unwrap();
    assert_eq!(alerts.len(), 1, "{alerts:?}");
    let id = &alerts[0]["id"];
    assert_eq!((&id["shard"], &id["robot"], &id["episode"]), (&1.into(), &2.into(), &1.into()));
    assert_eq!(alerts[0]["responded_by"], "operator", "answered from hostC: {alerts:?}");
    assert!(east["alerts"].as_array().unwrap().is_empty(), "{east}");
    assert!(episodes(robot(&west, 2))[0]["applied_at"].is_number());
    assert_eq!(f(&west["messages"]["received"]) + f(&west["messages"]["gaps"]), 6000.0);
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    assert!(!events.contains("shard_lost"), "{events}");
    // One run folder of all three robots, each from the shard that supervised it.
    let merged = merged_shards(&out, ["west", "west", "east"]);
    let shards = merged["shards"].as_array().unwrap();
    let of = |k: usize| (shards[k]["name"].as_str(), shards[k]["merged_robots"].clone());
    assert_eq!((of(0), of(1)), ((Some("west"), json!([1, 2])), (Some("east"), json!([3]))));
    assert!(shards.iter().all(|s| s["complete"] == true), "{merged}");
    assert!(events.lines().any(|l| l.contains(",alert_raised,s1/r2-e1") && l.ends_with(",west")));
}

/// The station as two shards (`deploy/hosts/demo-shards.toml`): `west` on
/// hostA supervises robots 1-2, `east` on hostC robot 3 and stands by for
/// west; the one operator on hostC answers both. West is killed 8 s in,
/// while robot 2's human task runs.
#[test]
fn two_shards_raise_their_own_alerts_for_one_operator_and_the_standby_takes_over_a_killed_one() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let reference = sim(&scenario("paper"), &tmp.path().join("sim"), &["--no-plots"]);
    let out = tmp.path().join("run");
    let stderr = demo(&out, &["--shards", "--kill-shard-a", "8"]);
    assert!(stderr.contains("hostA station shard (pid"), "{stderr}");
    let launcher_a = fs::read_to_string(out.join("hosts/hostA.launcher.log")).unwrap();
    assert!(launcher_a.contains("station shard died"), "{launcher_a}");

    // West raised robot 2's alert, under its own shard number, and the one
    // operator on hostC saw and answered it (robot 2 ran the human task).
    let operator = fs::read_to_string(out.join("shards/east/logs/operator.log")).unwrap();
    assert!(operator.contains("s1/r2-e1"), "the operator never saw west's alert:\n{operator}");
    let east = summary(&out.join("shards/east"));
    let ep_sim = &episodes(robot(&reference, 2))[0];
    let eps = episodes(robot(&east, 2));
    assert_eq!(eps.len(), 1, "robot 2 episodes at east: {eps:?}");
    // East ran robot 2's HDDM warm from the start: the episode is west's.
    assert!((f(&eps[0]["on"]) - f(&ep_sim["on"])).abs() <= 0.05 + 1e-9, "{eps:?} vs {ep_sim}");
    assert!(eps[0]["applied_at"].is_number(), "west's answered alert reached robot 2: {eps:?}");

    // East supervises its own robot 3 and, after the takeover, 1 and 2.
    let ids: Vec<u64> =
        east["robots"].as_array().unwrap().iter().map(|r| r["id"].as_u64().unwrap()).collect();
    assert_eq!(ids, [1, 2, 3], "{east}");
    for id in [1, 2, 3] {
        assert!(robot(&east, id)["goal_reached_at"].is_number(), "robot {id}: {east}");
    }
    // Each shard raises the alerts of its own robots only: east raised none
    // (robot 3 has no episode; robot 2's alert was west's).
    let alerts = east["alerts"].as_array().unwrap();
    assert!(alerts.iter().all(|a| a["id"]["shard"] == 2), "{alerts:?}");
    assert!(alerts.is_empty(), "east raised {alerts:?}");

    // The loss is reported within 2 s of the kill, once per robot of west.
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    let lost = events_of(&events, "shard_lost");
    assert_eq!(lost.iter().map(|(_, r)| *r).collect::<Vec<_>>(), [1, 2], "{events}");
    for (t, _) in &lost {
        assert!((8.0..=10.0).contains(t), "shard_lost at {t} s, killed at 8 s:\n{events}");
    }
    assert!(events.contains("taken over by east"), "{events}");

    // The merged folder: robots 1-2 as east took them over; west's folder,
    // never committed, is merged as incomplete, and its events (its alert
    // before the kill) are in the merged ones.
    let merged = merged_shards(&out, ["east", "east", "east"]);
    let west = &merged["shards"][0];
    assert_eq!((&west["name"], &west["complete"]), (&json!("west"), &json!(false)), "{merged}");
    assert!(west["incomplete"].as_str().unwrap().contains("signal 9"), "{west}");
    assert!(west["source"].as_str().unwrap().ends_with("hostA.partial"), "{west}");
    assert_eq!(merged["shards"][1]["merged_robots"], json!([1, 2, 3]));
    assert!(events.lines().any(|l| l.contains(",alert_raised,s1/r2-e1") && l.ends_with(",west")));
    assert!(
        !out.join("hosts/hostA.partial").exists(),
        "west's folder is kept once, in shards/west"
    );
}

/// The events of `kind` in a run folder's `events.csv`, as (sim time, robot).
fn events_of(events: &str, kind: &str) -> Vec<(f64, u64)> {
    let kind = format!(",{kind},");
    events
        .lines()
        .filter(|l| l.contains(&kind))
        .map(|l| {
            let mut cols = l.split(',');
            let t: f64 = cols.next().unwrap().parse().unwrap();
            (t, cols.next().unwrap().parse().unwrap())
        })
        .collect()
}

/// West stopped (SIGSTOP) 8 s in for 3 s, then continued: east takes
/// robots 1-2 over within 2 s, hands them back as soon as west is heard
/// again, and west supervises them to their goals; the merged folder has
/// their entries from west and only robot 3's from east.
#[test]
fn two_shards_hand_a_stalled_shard_its_robots_back_when_it_is_heard_again() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let stderr = demo(&out, &["--shards", "--stall-shard-a", "8:3"]);
    assert!(stderr.contains("station shard (pid") && stderr.contains("continued after 3 s"));

    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    let (lost, back) = (events_of(&events, "shard_lost"), events_of(&events, "shard_returned"));
    let robots = |e: &[(f64, u64)]| e.iter().map(|(_, r)| *r).collect::<Vec<_>>();
    assert_eq!((robots(&lost), robots(&back)), (vec![1, 2], vec![1, 2]), "{events}");
    for ((t_lost, _), (t_back, _)) in lost.iter().zip(&back) {
        assert!((8.0..=10.0).contains(t_lost), "shard_lost at {t_lost} s, stopped at 8 s");
        // Continued at 11 s: heard again within a status period or two.
        assert!((11.0..=12.5).contains(t_back), "shard_returned at {t_back} s, back at 11 s");
    }
    assert!(events.contains("handed back by east"), "{events}");

    // West supervised its robots again, to their goals; east ends with its own.
    let (west, east) = (summary(&out.join("shards/west")), summary(&out.join("shards/east")));
    let ids = |s: &Value| -> Vec<u64> {
        s["robots"].as_array().unwrap().iter().map(|r| r["id"].as_u64().unwrap()).collect()
    };
    assert_eq!((ids(&west), ids(&east)), (vec![1, 2], vec![3]));
    for id in [1, 2] {
        assert!(robot(&west, id)["goal_reached_at"].is_number(), "robot {id}: {west}");
    }
    // East's alerts about robots 1-2, if it raised any while it had them,
    // were retracted at the handback: none is left pending.
    for a in east["alerts"].as_array().unwrap() {
        assert!(a["id"]["robot"] == 3 || a["outcome"] == "handed_back", "{a}");
    }
    let merged = merged_shards(&out, ["west", "west", "east"]);
    assert!(merged["shards"].as_array().unwrap().iter().all(|s| s["complete"] == true));
}

/// West killed 8 s in on a host that restarts it: it resumes from hostA's
/// recording and supervises robots 1-2 to the end with every sample; if
/// it took over 1 s to come back, east took them over and handed them
/// back, in that order, once each.
#[test]
fn two_shards_a_killed_shard_restarted_by_its_launcher_resumes_its_robots() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let stderr = demo(&out, &["--shards", "--kill-shard-a", "8", "--restart-a"]);
    assert!(stderr.contains("hostA station shard (pid"), "{stderr}");
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    let resumed = events_of(&events, "station_resumed");
    assert_eq!(resumed.len(), 1, "{events}");
    assert!(resumed[0].0 >= 8.0, "resumed at {} s, killed at 8 s", resumed[0].0);
    let (lost, back) = (events_of(&events, "shard_lost"), events_of(&events, "shard_returned"));
    assert_eq!(lost.len(), back.len(), "every takeover handed back:\n{events}");
    assert!(lost.iter().zip(&back).all(|(l, b)| l.1 == b.1 && l.0 <= b.0), "{events}");

    let west = summary(&out.join("shards/west"));
    for id in [1, 2] {
        let r = robot(&west, id);
        assert!(r["goal_reached_at"].is_number(), "robot {id}: {west}");
        assert_eq!(f(&r["messages"]["received"]) + f(&r["messages"]["gaps"]), 3000.0, "{r}");
    }
    let merged = merged_shards(&out, ["west", "west", "east"]);
    assert!(merged["shards"].as_array().unwrap().iter().all(|s| s["complete"] == true));
}

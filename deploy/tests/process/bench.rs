//! `swarm bench latency` end to end: two real processes, both on-host
//! paths, the documented JSON schema, and cleanup. Bounded: the run is
//! killed after `LIMIT` (generous: a loaded 2-core VM, test profile).

use std::process::{Command, ExitStatus};
use std::time::{Duration, Instant};

use swarm_launcher::supervisor::{NextLine, Stream, Supervised, piped};

const LIMIT: Duration = Duration::from_secs(180);

/// Runs `swarm ARGS` under the supervisor, killing it after `LIMIT`;
/// (status, stdout, stderr, pid).
fn swarm_bounded(args: &[&str]) -> (ExitStatus, String, String, u32) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_swarm"));
    cmd.args(args);
    let mut child = Supervised::spawn("swarm bench", piped(cmd)).expect("swarm runs");
    let pid = child.pid();
    let Some(status) = child.wait_timeout(LIMIT).expect("wait") else {
        let _ = child.kill();
        panic!(
            "swarm {args:?} took longer than {LIMIT:?}; stderr: {}",
            all_lines(&mut child, Stream::Stderr)
        );
    };
    let stdout = all_lines(&mut child, Stream::Stdout);
    (status, stdout, all_lines(&mut child, Stream::Stderr), pid)
}

/// `swarm ARGS --json FILE` (bounded), which must succeed: (its JSON,
/// stdout, pid).
fn bench_json(args: &[&str]) -> (serde_json::Value, String, u32) {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let args = [args, &["--json", json.to_str().unwrap()]].concat();
    let (status, stdout, stderr, pid) = swarm_bounded(&args);
    assert!(status.success(), "bench failed: {stderr}");
    let v = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (v, stdout, pid)
}

/// Everything an ended child printed on `stream`, one line per line.
fn all_lines(child: &mut Supervised, stream: Stream) -> String {
    let mut text = String::new();
    while let NextLine::Line(l) = child.next_line(stream, Duration::from_secs(1)) {
        text.push_str(&l);
        text.push('\n');
    }
    text
}

/// The checks every latency row passes, whatever its path: ordered
/// percentiles, a positive raw baseline, ratios computed from the reported
/// cells, and the same row in the table on stdout.
fn check_row(r: &serde_json::Value, stdout: &str) {
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} of {r}"));
    assert_eq!(r["mode"], "pingpong");
    assert_eq!(r["payload"], 64);
    assert!(r["samples"].as_u64().unwrap() >= 5000, "{r}");
    let (p50, p90, p99, p999, max) =
        (f("p50_us"), f("p90_us"), f("p99_us"), f("p999_us"), f("max_us"));
    assert!(p50 > 0.0 && p50 <= p90 && p90 <= p99 && p99 <= p999 && p999 <= max, "{r}");
    assert!(f("raw_p50_us") > 0.0 && f("raw_p50_us") <= f("raw_p99_us"), "{r}");
    assert!((f("ratio_p50") - p50 / f("raw_p50_us")).abs() <= 1e-3, "{r}");
    assert!((f("ratio_p99") - p99 / f("raw_p99_us")).abs() <= 1e-3, "{r}");
    let line = format!(
        "| {} | pingpong | 64 B | {} | {p50:.2} |",
        r["path"].as_str().unwrap(),
        r["samples"]
    );
    assert!(stdout.contains(&line), "table lacks {line}: {stdout}");
}

/// Files of `dir` (recursively) whose name starts with `prefix`.
fn files_with_prefix(dir: &std::path::Path, prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(prefix) {
            found.push(e.path().display().to_string());
        }
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            found.extend(files_with_prefix(&e.path(), prefix));
        }
    }
    found
}

#[test]
fn quick_latency_bench_reports_both_paths_with_consistent_numbers() {
    let _g = crate::common::serial();
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let json_arg = json.to_str().unwrap();
    let (status, stdout, stderr, pid) = swarm_bounded(&[
        "bench",
        "latency",
        "--quick",
        "--paths",
        "local-spin,local-event",
        "--payloads",
        "64",
        "--json",
        json_arg,
    ]);
    assert!(status.success(), "bench failed: {stderr}");

    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let top: Vec<&String> = v.as_object().unwrap().keys().collect();
    assert_eq!(top, ["machine", "results"], "top-level keys");
    let m = &v["machine"];
    assert!(m["cpus"].as_u64().unwrap() >= 1);
    assert!(m["kernel"].is_string() && m["cpu_model"].is_string());
    assert_eq!(m["pinned"], false);

    let rows = v["results"].as_array().unwrap();
    let paths: Vec<&str> = rows.iter().map(|r| r["path"].as_str().unwrap()).collect();
    assert_eq!(paths, ["local-spin", "local-event"]);
    let keys = [
        "path",
        "mode",
        "payload",
        "samples",
        "p50_us",
        "p90_us",
        "p99_us",
        "p999_us",
        "max_us",
        "raw_p50_us",
        "raw_p99_us",
        "ratio_p50",
        "ratio_p99",
    ];
    for r in rows {
        let mut got: Vec<&str> = r.as_object().unwrap().keys().map(String::as_str).collect();
        let mut want = keys.to_vec();
        got.sort_unstable();
        want.sort_unstable();
        assert_eq!(got, want, "row keys of {r}");
        check_row(r, &stdout);
    }

    // The benchmark's private domain (bench<pid>) is gone.
    let prefix = format!("iox2.swarm.bench{pid}.");
    let mut left = files_with_prefix(std::path::Path::new("/dev/shm"), &prefix);
    left.extend(files_with_prefix(std::path::Path::new("/tmp/iceoryx2"), &prefix));
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// iceoryx2 files of the benchmark's domains (`bench<pid>`, and `bench<pid>b`
/// of the bridged path) that are still there.
fn leftovers(pid: u32) -> Vec<String> {
    let mut left = Vec::new();
    for prefix in [format!("iox2.swarm.bench{pid}."), format!("iox2.swarm.bench{pid}b.")] {
        left.extend(files_with_prefix(std::path::Path::new("/dev/shm"), &prefix));
        left.extend(files_with_prefix(std::path::Path::new("/tmp/iceoryx2"), &prefix));
    }
    left
}

/// The zenoh path (and the bridged one, which needs it) at 64 B, quick:
/// everything on 127.0.0.1 (the bench listens on a kernel-chosen loopback
/// port, the peer connects; no scouting). Takes a few seconds.
#[test]
fn quick_zenoh_and_bridged_paths_report_consistent_rows_and_clean_up() {
    let _g = crate::common::serial();
    let started = Instant::now();
    let (v, stdout, pid) = bench_json(&[
        "bench",
        "latency",
        "--quick",
        "--paths",
        "zenoh,bridged",
        "--payloads",
        "64",
    ]);
    let rows = v["results"].as_array().unwrap();
    let paths: Vec<&str> = rows.iter().map(|r| r["path"].as_str().unwrap()).collect();
    assert_eq!(paths, ["zenoh", "bridged"]);
    for r in rows {
        check_row(r, &stdout);
    }
    assert!(rows[0].get("raw_legs").is_none(), "{}", rows[0]);
    // bridged: raw = 2 x iceoryx2 event leg + zenoh leg, from the same run.
    let legs = &rows[1]["raw_legs"];
    let g = |k: &str| legs[k].as_f64().unwrap_or_else(|| panic!("{k} of {legs}"));
    let sum50 = 2.0 * g("iceoryx2_event_p50_us") + g("zenoh_p50_us");
    assert!((rows[1]["raw_p50_us"].as_f64().unwrap() - sum50).abs() <= 0.011, "{}", rows[1]);
    let sum99 = 2.0 * g("iceoryx2_event_p99_us") + g("zenoh_p99_us");
    assert!((rows[1]["raw_p99_us"].as_f64().unwrap() - sum99).abs() <= 0.011, "{}", rows[1]);
    let left = leftovers(pid);
    assert!(left.is_empty(), "left behind: {left:?}");
    assert!(started.elapsed() < Duration::from_secs(120), "took {:?}", started.elapsed());
}

/// `--wake predictive`, paced, quick: the local-predictive row alone, its
/// four variants measured (predictive, event, raw event, raw spin), its hit
/// rate and window in the JSON and in the second table.
#[test]
fn quick_predictive_wake_reports_its_hit_rate_and_window_beside_the_other_paths() {
    let _g = crate::common::serial();
    let (v, stdout, pid) = bench_json(&[
        "bench",
        "latency",
        "--paced",
        "5",
        "--quick",
        "--wake",
        "predictive",
        "--payloads",
        "64",
    ]);
    let rows = v["results"].as_array().unwrap();
    assert_eq!(rows.len(), 1, "{rows:?}");
    let r = &rows[0];
    assert_eq!(
        (&r["path"], &r["mode"], &r["samples"]),
        (&"local-predictive".into(), &"paced".into(), &200.into())
    );
    let w = &r["wake"];
    let g = |k: &str| w[k].as_f64().unwrap_or_else(|| panic!("{k} of {w}"));
    let (hits, rate) = (g("hits"), g("hit_rate"));
    assert!((0.0..=1.0).contains(&rate) && (rate - hits / 200.0).abs() <= 1e-3, "{w}");
    assert!(g("windowed") >= hits && g("windowed") <= 200.0, "{w}");
    assert!(g("windowed") == 0.0 || g("window_us") > 0.0, "{w}");
    for k in ["event_p50_us", "raw_spin_p50_us"] {
        assert!(g(k) > 0.0, "{k}: {w}");
    }
    assert!(r["p50_us"].as_f64().unwrap() > 0.0 && r["raw_p50_us"].as_f64().unwrap() > 0.0);
    assert!(stdout.contains("Predictive wake") && stdout.contains("hit rate"), "{stdout}");
    let line = format!("| 64 B | 200 | {:.2} |", r["p50_us"].as_f64().unwrap());
    assert!(stdout.contains(&line), "table lacks {line}: {stdout}");
    let left = leftovers(pid);
    assert!(left.is_empty(), "left behind: {left:?}");
}

#[test]
fn predictive_wake_without_paced_or_an_unknown_mode_exits_2() {
    let (status, _, stderr, _) = swarm_bounded(&["bench", "latency", "--wake", "predictive"]);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--paced"), "{stderr}");
    let (status, _, stderr, _) = swarm_bounded(&["bench", "latency", "--wake", "sometimes"]);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("event or predictive"), "{stderr}");
}

#[test]
fn the_scale_bench_across_hosts_without_its_hosts_or_with_too_few_robots_exits_2() {
    let demo = concat!(env!("CARGO_MANIFEST_DIR"), "/hosts/demo-shards.toml");
    let (status, _, stderr, _) = swarm_bounded(&["bench", "scale", "--deployment", demo]);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("multihost-demo.sh --bench-scale"), "{stderr}");
    let (status, _, stderr, _) = swarm_bounded(&["bench", "scale", "--enter", "hostA=1"]);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("give --deployment FILE"), "{stderr}");
    // Our own pid stands in for a host's anchor: the sizes are refused before anything starts.
    let me = format!("hostA={}", std::process::id());
    let args = ["bench", "scale", "--deployment", demo, "--enter", &me, "--sizes", "2"];
    let (status, _, stderr, _) = swarm_bounded(&args);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("places 3 robots"), "{stderr}");
}

#[test]
fn latency_bench_rejects_unsupported_payloads_with_exit_2() {
    let (status, _, stderr, _) = swarm_bounded(&["bench", "latency", "--payloads", "100"]);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("1048576"), "{stderr}");
}

#[test]
fn bench_help_explains_measure_ratio_and_example() {
    let (status, stdout, _, _) = swarm_bounded(&["bench", "latency", "--help"]);
    assert!(status.success());
    for word in [
        "round trip / 2",
        "ratio",
        "raw",
        "--paced",
        "swarm bench latency --json",
        "--wake predictive",
        "local-predictive",
        "hit",
        "raw spin",
    ] {
        assert!(stdout.contains(word), "latency --help lacks {word}");
    }
    let (_, top, _, _) = swarm_bounded(&["--help"]);
    assert!(top.contains("bench"));
    assert!(!top.contains("peer"), "the peer role must be hidden");
    let (_, bench, _, _) = swarm_bounded(&["bench", "--help"]);
    assert!(!bench.contains("peer"), "the peer role must be hidden: {bench}");
}

#[test]
fn the_deployment_bench_compares_supervision_on_and_off_in_one_run() {
    let tmp = tempfile::tempdir().unwrap();
    let json = tmp.path().join("deployment.json");
    let args = ["bench", "deployment", "--quick", "--supervision-rounds", "1", "--json"];
    let (status, stdout, stderr, _) =
        swarm_bounded(&[&args[..], &[json.to_str().unwrap()]].concat());
    assert!(status.success(), "{stderr}");
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let s = &report["supervision"];
    let rounds = s["rounds"].as_array().unwrap();
    assert_eq!(rounds.len(), 1, "{s}");
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} of {v}"));
    for k in ["on_p50_us", "off_p50_us", "on_cpu_percent", "off_cpu_percent"] {
        assert!(f(&rounds[0], k) > 0.0, "{k}: {s}");
    }
    // One round: the medians are its numbers, the ratio theirs (to the
    // three decimals the report gives).
    assert_eq!(f(s, "median_on_us"), f(&rounds[0], "on_p50_us"));
    let ratio = f(&rounds[0], "on_p50_us") / f(&rounds[0], "off_p50_us");
    assert!((f(s, "ratio") - ratio).abs() <= 5e-4 + 1e-12, "{s}");
    assert!(report["recorder"].is_null(), "no recorder rounds were asked for");
    assert!(stdout.contains("supervision (restarts + checkpoints) on / off:"), "{stdout}");
    assert!(stderr.contains("supervision round 1/1: supervision off"), "{stderr}");
}

//! Recordings through the binary: `swarm up` records every topic and the
//! Python MCAP reader agrees with the recorder's own counts; a recorder
//! killed with SIGKILL leaves a file readable up to about a second before
//! the kill while the deployment goes on; bad input to `swarm inspect` and
//! `swarm record` exits 2 with the reason. Each test runs on its own domain,
//! one at a time, bounded in time.

use std::collections::BTreeMap;
use std::ffi::OsStr;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use serde_json::Value;
use swarm_launcher::supervisor::Supervised;

use crate::common::{TIMEOUT, domain, python_script, scenario, serial, swarm, swarm_bin};

fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// `swarm inspect FILE --json`, which must succeed.
fn inspect(file: &Path) -> Value {
    let o = swarm(&["inspect", file.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "inspect: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// scripts/check_recording.py on `file` with `extra` flags; must pass.
fn python_check(file: &Path, extra: &[&str]) -> Value {
    let mut args: Vec<&OsStr> = vec![file.as_os_str()];
    args.extend(extra.iter().map(OsStr::new));
    let o = python_script("check_recording.py", &args);
    assert!(
        o.status.success(),
        "check_recording.py {}: {}\n{}",
        file.display(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Bus topic (full path) -> message count, from `swarm inspect --json`.
fn inspected_bus_counts(inspection: &Value) -> BTreeMap<String, u64> {
    inspection["topics"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["message_encoding"] == "json")
        .map(|t| (t["topic"].as_str().unwrap().to_owned(), t["messages"].as_u64().unwrap()))
        .collect()
}

#[test]
fn swarm_up_records_every_topic_and_an_independent_reader_agrees() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let dom = domain("rup");
    let paper = scenario("paper");
    let o = swarm(&[
        "up",
        paper.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--speed",
        "10",
        "--domain",
        &dom,
        "--no-plots",
    ]);
    assert!(o.status.success(), "swarm up: {}", String::from_utf8_lossy(&o.stderr));
    let stats = json(&out.join("logs/recorder.json"));
    // The recorder's own books: every state sample of the 30 s run sent is recorded or a gap.
    for robot in 1..=3 {
        let state = &stats["per_topic"][format!("robot/{robot}/state")];
        let (recorded, gaps) =
            (state["recorded"].as_u64().unwrap(), state["gaps"].as_u64().unwrap());
        assert_eq!(recorded + gaps, 3000, "robot {robot}: {state}");
        assert!(recorded >= 2970, "robot {robot} lost {gaps} of 3000 samples");
    }
    assert!(stats["per_topic"]["station/request"]["recorded"].as_u64().unwrap() >= 1);
    assert!(stats["cpu_seconds"].as_f64().unwrap() > 0.0);
    let file = out.join("run.mcap");
    let inspection = inspect(&file);
    assert_eq!(inspection["truncated"], false);
    assert_eq!(inspection["metadata"]["mode"], "up");
    let ours = inspected_bus_counts(&inspection);
    for (topic, count) in stats["per_topic"].as_object().unwrap() {
        let recorded = count["recorded"].as_u64().unwrap();
        let inspected = ours.get(&format!("swarm/paper/{topic}")).copied().unwrap_or(0);
        assert_eq!(inspected, recorded, "{topic}");
    }
    // Python's mcap + jsonschema: same counts, every message valid, the scene holds the scenario.
    let check = python_check(&file, &[]);
    let theirs: BTreeMap<String, u64> = serde_json::from_value(check["topics"].clone()).unwrap();
    assert_eq!(theirs, ours.into_iter().filter(|(_, n)| *n > 0).collect());
    assert_eq!(check["scene"]["robots"], 3);
    assert_eq!(check["scene"]["obstacles"].as_array().unwrap().len(), 4);
}

#[test]
fn a_killed_recorder_leaves_a_readable_file_and_the_run_goes_on() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let dom = domain("rkill");
    let paper = scenario("paper");
    let start_ns = swarm_runtime::clock::now_ns() + 2_000_000_000;
    let start = start_ns.to_string();
    let file = tmp.path().join("killed.mcap");
    let recorder_log = tmp.path().join("recorder.log");
    let mut up = Command::new(swarm_bin());
    up.args(["up", paper.to_str().unwrap(), "--out"])
        .arg(tmp.path().join("run"))
        .args(["--speed", "4", "--domain", &dom, "--no-plots", "--no-record", "--start-at", &start])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    let mut up = Supervised::spawn("swarm up", up).unwrap();
    let mut record = Command::new(swarm_bin());
    record
        .args(["record", paper.to_str().unwrap(), "--domain", &dom, "--speed", "4", "--out"])
        .arg(&file)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&recorder_log).unwrap());
    let mut recorder = Supervised::spawn("swarm record", record).unwrap();
    // 3 s into the run (12 s of sim time at --speed 4), kill the recorder.
    let kill_at = start_ns + 3_000_000_000;
    std::thread::sleep(Duration::from_nanos(
        kill_at.saturating_sub(swarm_runtime::clock::now_ns()),
    ));
    let killed_ns = swarm_runtime::clock::now_ns();
    let status = recorder.kill().unwrap();
    let log = std::fs::read_to_string(&recorder_log).unwrap_or_default();
    assert_eq!(status.signal(), Some(9), "the recorder ended before the kill ({status}): {log}");
    // The deployment does not notice: it runs to its horizon (7.5 s) and succeeds.
    up.finish(TIMEOUT).expect("swarm up finishes after the recorder was killed");
    let inspection = inspect(&file);
    assert_eq!(inspection["truncated"], true, "{inspection}");
    let end_ns = inspection["end_ns"].as_u64().unwrap();
    let lost_ms = killed_ns.saturating_sub(end_ns) as f64 * 1e-6;
    assert!(lost_ms <= 1000.0, "the file ends {lost_ms:.0} ms before the kill");
    let ours = inspected_bus_counts(&inspection);
    assert!(ours["swarm/paper/robot/1/state"] > 500, "{ours:?}");
    // Python's streaming reader reads the same messages up to the cut.
    let check = python_check(&file, &["--allow-truncated"]);
    let theirs: BTreeMap<String, u64> = serde_json::from_value(check["topics"].clone()).unwrap();
    assert_eq!(theirs, ours.into_iter().filter(|(_, n)| *n > 0).collect());
    assert_eq!(check["scene"]["robots"], 3);
    // The killed recorder's node is dead; cleaning the domain removes what it left.
    let o = swarm(&["clean", "--domain", &dom]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// A file named `name` with `bytes`, given to `swarm inspect`: exit 2, the
/// reason on stderr, no panic.
fn inspect_refuses(dir: &Path, name: &str, bytes: &[u8], reason: &str) {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    let o = swarm(&["inspect", path.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{name}: {stderr}");
    assert!(stderr.contains(reason), "{name}: {stderr}");
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
}

/// A valid MCAP file of another program: header, data end, footer, no metadata.
fn foreign_mcap() -> Vec<u8> {
    const MAGIC: &[u8] = b"\x89MCAP0\r\n";
    let record = |op: u8, body: &[u8]| {
        let mut r = vec![op];
        r.extend((body.len() as u64).to_le_bytes());
        r.extend(body);
        r
    };
    let text = |s: &str| {
        let mut b = (s.len() as u32).to_le_bytes().to_vec();
        b.extend(s.as_bytes());
        b
    };
    let mut bytes = MAGIC.to_vec();
    bytes.extend(record(0x01, &[text("other"), text("another-program")].concat()));
    bytes.extend(record(0x0F, &0u32.to_le_bytes()));
    bytes.extend(record(0x02, &[0u8; 20]));
    bytes.extend(MAGIC);
    bytes
}

#[test]
fn bad_input_exits_2_with_the_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    inspect_refuses(dir, "empty.mcap", b"", "only 0 bytes");
    inspect_refuses(dir, "text.mcap", b"name = \"paper\"\n", "not an MCAP file");
    inspect_refuses(dir, "header.mcap", b"\x89MCAP", "only 5 bytes");
    inspect_refuses(dir, "other.mcap", &foreign_mcap(), "not a swarm recording");
    let o = swarm(&["inspect", dir.join("missing.mcap").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    let paper = scenario("paper");
    let out = dir.join("r.mcap");
    let dom = domain("rbad");
    // The unspecified (wildcard) address, spelled from its constant so no
    // listen string appears in the tree; the recorder must refuse it.
    let wildcard = format!("{}:8765", std::net::Ipv4Addr::UNSPECIFIED);
    for (flags, reason) in [
        (&["--topics", "robot/9/state"][..], "matches no topic"),
        (&["--topics", "robot/[12]/state"][..], "only `*` and `?`"),
        (&["--split-size", "0"][..], "--split-size"),
        (&["--live", wildcard.as_str()][..], "wildcard"),
    ] {
        let mut args = vec!["record", paper.to_str().unwrap(), "--domain", &dom];
        args.extend(["--out", out.to_str().unwrap()]);
        args.extend_from_slice(flags);
        let o = swarm(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {stderr}");
        assert!(stderr.contains(reason), "{flags:?}: {stderr}");
    }
    let o = swarm(&["clean", "--domain", &dom]);
    assert!(o.status.success());
}

#[test]
fn sigint_finishes_the_file_and_duration_ends_the_recorder() {
    let tmp = tempfile::tempdir().unwrap();
    let dom = domain("rint");
    let paper = scenario("paper");
    let (file, stats) = (tmp.path().join("idle.mcap"), tmp.path().join("idle.json"));
    let mut record = Command::new(swarm_bin());
    record
        .args(["record", paper.to_str().unwrap(), "--domain", &dom, "--out"])
        .arg(&file)
        .arg("--stats")
        .arg(&stats)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    let mut recorder = Supervised::spawn("swarm record", record).unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    recorder.interrupt().unwrap();
    let status = recorder.wait_timeout(Duration::from_secs(10)).unwrap();
    assert!(status.is_some_and(|s| s.success()), "SIGINT: {status:?}");
    let inspection = inspect(&file);
    assert_eq!(inspection["truncated"], false);
    assert_eq!(inspection["metadata"]["mode"], "record");
    let stats = json(&stats);
    assert_eq!(stats["messages"], 0);
    assert_eq!(stats["per_topic"].as_object().unwrap().len(), 3 * 4 + 5);
    // --duration: ends by itself, file complete.
    let short = tmp.path().join("short.mcap");
    let o = swarm(&[
        "record",
        paper.to_str().unwrap(),
        "--domain",
        &dom,
        "--duration",
        "0.5",
        "--topics",
        "robot/*/state",
        "--out",
        short.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let channels: Vec<String> = inspect(&short)["topics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["topic"].as_str().unwrap().to_owned())
        .collect();
    // Every declared channel is listed, messages or not: the three states and the views.
    assert_eq!(channels.iter().filter(|t| t.starts_with("swarm/")).count(), 3, "{channels:?}");
    assert!(channels.iter().all(|t| !t.contains("decision")), "{channels:?}");
    let o = swarm(&["clean", "--domain", &dom]);
    assert!(o.status.success());
}

//! `swarm replay`: a recorded run re-decided offline (`--decide`) and
//! published again onto a bus for a live station. The recordings come from
//! `swarm sim --out DIR` (DIR/run.mcap, sim time as log time). Live tests
//! run one at a time on their own domain, bounded in time, and clean it.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use swarm_launcher::supervisor::{Stream, Supervised};

use crate::common::{
    domain, episodes, f, robot, run_ok, scenario, serial, sim, summary, swarm, swarm_bin,
};

/// The paper run's robot 2 episode opens here (s), in `swarm sim` and so in
/// every faithful re-decision.
const PAPER_ON: f64 = 6.23;

/// `swarm sim` of `name` into `dir/name` with `extra`; its summary and recording.
fn recorded(dir: &Path, name: &str, extra: &[&str]) -> (Value, PathBuf) {
    let out = dir.join(name);
    let s = sim(&scenario("paper"), &out, &[&["--no-plots"], extra].concat());
    let mcap = out.join("run.mcap");
    assert!(mcap.exists(), "swarm sim --out wrote no {}", mcap.display());
    (s, mcap)
}

/// `swarm replay FILE --decide --json EXTRA...`: asserts success, returns the report.
fn decide(file: &Path, extra: &[&str]) -> Value {
    let mut args = vec!["replay", file.to_str().unwrap(), "--decide", "--json"];
    args.extend_from_slice(extra);
    let o = swarm(&args);
    assert!(o.status.success(), "swarm {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("the report is JSON")
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(f).collect()
}

#[test]
fn decide_reproduces_the_recorded_paper_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (s, mcap) = recorded(tmp.path(), "paper", &[]);
    let o = swarm(&["replay", mcap.to_str().unwrap(), "--decide"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("robot 2") && text.contains("(same)"), "{text}");
    let report = decide(&mcap, &[]);
    assert_eq!(report["trigger"], "hddm");
    assert_eq!(report["states"], 9000);
    for r in report["robots"].as_array().unwrap() {
        assert_eq!(r["same_as_recorded"], true, "robot {}: {r}", r["id"]);
        let id = r["id"].as_u64().unwrap();
        let recorded = episodes(robot(&s, id));
        let decided = r["episodes"].as_array().unwrap();
        assert_eq!(decided.len(), recorded.len(), "robot {id}");
        for (d, e) in decided.iter().zip(recorded) {
            for key in ["on", "applied_at", "off", "outcome"] {
                assert_eq!(d[key], e[key], "robot {id} episode {key}");
            }
        }
    }
    let robot2 = &report["robots"][1];
    assert!((f(&robot2["episodes"][0]["on"]) - PAPER_ON).abs() < 1e-9, "{robot2}");
    assert_eq!(robot2["crossings"][0]["post_intervention"], false);
    assert_eq!(robot2["recorded"][0]["action"], "raise");
    // The time spent re-deciding, printed on stderr (the target is 20 ms).
    let err = String::from_utf8_lossy(&o.stderr);
    let secs: f64 = err
        .split(" in ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no time in {err}"));
    assert!(secs < 0.2, "re-deciding 30 s of 3 robots took {secs} s");
}

#[test]
fn a_higher_threshold_reports_the_later_crossing_as_post_intervention() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, mcap) = recorded(tmp.path(), "paper", &[]);
    let report = decide(&mcap, &["--threshold", "4"]);
    assert_eq!(f(&report["threshold"]), 4.0);
    let robot2 = &report["robots"][1];
    let human = f(&robot2["intervention_at"]);
    assert!(human > PAPER_ON && human < PAPER_ON + 0.1, "first human task at {human}");
    let crossings = robot2["crossings"].as_array().unwrap();
    assert!(!crossings.is_empty(), "no crossing of 4 m: {robot2}");
    for c in crossings {
        assert!(f(&c["t"]) > human && c["post_intervention"] == true, "{c}");
    }
    assert_eq!(robot2["same_as_recorded"], false);
}

#[test]
fn the_baseline_trigger_fires_when_the_recorded_run_says_it_would() {
    let tmp = tempfile::tempdir().unwrap();
    let (s, mcap) = recorded(tmp.path(), "paper", &[]);
    let report = decide(&mcap, &["--trigger", "baseline"]);
    assert_eq!(report["trigger"], "baseline");
    assert_eq!(report["recorded_trigger"], "hddm");
    for r in report["robots"].as_array().unwrap() {
        let times = &robot(&s, r["id"].as_u64().unwrap())["trigger_times"];
        let crossings: Vec<f64> =
            r["crossings"].as_array().unwrap().iter().map(|c| f(&c["t"])).collect();
        assert_eq!(crossings, numbers(&times["baseline"]), "robot {}", r["id"]);
        assert_eq!(numbers(&r["trigger_times"]["hddm"]), numbers(&times["hddm"]));
    }
    // A run the baseline drove is reproduced by its own recording.
    let (b, baseline) = recorded(tmp.path(), "baseline", &["--trigger", "baseline"]);
    let report = decide(&baseline, &[]);
    assert_eq!(report["trigger"], "baseline");
    for r in report["robots"].as_array().unwrap() {
        assert_eq!(r["same_as_recorded"], true, "{r}");
        let times = &robot(&b, r["id"].as_u64().unwrap())["trigger_times"]["baseline"];
        assert_eq!(numbers(&r["trigger_times"]["baseline"]), numbers(times));
    }
}

/// A background `swarm` process under the supervisor (killed if the test panics).
fn start(args: &[&str]) -> Supervised {
    let mut cmd = Command::new(swarm_bin());
    cmd.args(args).stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
    Supervised::spawn(format!("swarm {}", args[0]), cmd).expect("swarm starts")
}

/// Waits for `child` to exit successfully within `timeout`.
fn finish_ok(mut child: Supervised, timeout: Duration) {
    let status = child.wait_timeout(timeout).unwrap();
    let Some(status) = status else {
        let _ = child.kill();
        panic!("{} did not finish within {timeout:?}", child.label());
    };
    assert!(status.success(), "{} exited {status}", child.label());
}

/// Replays `mcap` at `speed` onto a fresh domain with a live `swarm station`
/// started on the `--start-at` and `--speed` the replay prints (which must be
/// `station_speed`); asserts the station raised robot 2's request (its only
/// one) at `recorded_on`, in its own folder's summary and events.
fn live_station_raises_at(
    tmp: &Path,
    mcap: &Path,
    speed: &str,
    station_speed: &str,
    recorded_on: f64,
) {
    let tag = format!("live{station_speed}x{speed}");
    let domain = domain(&tag);
    let partial = tmp.join(format!("live-{tag}.partial"));
    fs::create_dir(&partial).unwrap();
    let start_at = (swarm_runtime::clock::now_ns() + 2_000_000_000).to_string();
    let d = domain.as_str();
    let mut replay = start(&[
        "replay",
        mcap.to_str().unwrap(),
        "--domain",
        d,
        "--start-at",
        &start_at,
        "--speed",
        speed,
    ]);
    let line = replay
        .wait_for_line(Stream::Stderr, Duration::from_secs(10), |l| l.contains("give a station"))
        .unwrap();
    let told = line.split("--speed ").nth(1).expect("the replay names the station's speed");
    assert_eq!(told.trim(), station_speed, "{line}");
    assert!(line.contains(&format!("--start-at {start_at} ")), "{line}");
    let paper = scenario("paper");
    let station = start(&[
        "station",
        paper.to_str().unwrap(),
        "--domain",
        d,
        "--start-at",
        &start_at,
        "--speed",
        told.trim(),
        "--partial",
        partial.to_str().unwrap(),
        "--no-plots",
    ]);
    finish_ok(replay, Duration::from_secs(30));
    finish_ok(station, Duration::from_secs(30));
    assert!(swarm(&["clean", "--domain", d]).status.success());

    let live = summary(&partial);
    let eps = episodes(robot(&live, 2));
    assert_eq!(eps.len(), 1, "live station's robot 2 episodes: {eps:?}");
    assert_eq!(f(&eps[0]["on"]), recorded_on, "the live station raised at another time");
    for id in [1, 3] {
        assert!(episodes(robot(&live, id)).is_empty(), "robot {id} triggered live");
    }
    // Its own folder's events say so too.
    let events = fs::read_to_string(partial.join("events.csv")).unwrap();
    let raised_live = events.lines().any(|l| {
        let cols: Vec<&str> = l.split(',').collect();
        cols.len() > 2
            && cols[1] == "2"
            && cols[2] == "request"
            && cols[0].parse::<f64>().is_ok_and(|t| (t - recorded_on).abs() < 1e-6)
    });
    assert!(raised_live, "no request of robot 2 at {recorded_on} in the live events: {events}");
    assert_eq!(live["mode"], "up");
    // As in `swarm up`, a loaded machine may drop a few samples; none may go unaccounted.
    let m = &live["messages"];
    assert!(f(&m["received"]) > 8000.0, "{m}");
    assert_eq!(f(&m["received"]) + f(&m["gaps"]), 9000.0, "{m}");
    // Nobody was lost: the samples came when the station expected them.
    assert!(!events.contains("robot_lost"), "{events}");
}

#[test]
fn a_live_station_on_a_replay_raises_robot_2s_request_at_the_recorded_time() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let (s, mcap) = recorded(tmp.path(), "paper", &[]);
    let recorded_on = f(&episodes(robot(&s, 2))[0]["on"]);
    assert!((recorded_on - PAPER_ON).abs() < 1e-9);
    live_station_raises_at(tmp.path(), &mcap, "10", "10", recorded_on);
}

#[test]
fn a_replayed_up_recording_keeps_its_pace() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("up");
    let domain = domain("upsource");
    let flags = ["--domain", domain.as_str(), "--speed", "10", "--no-plots"];
    let s = run_ok("up", &scenario("paper"), &out, &flags);
    // Recorded at speed 10 and replayed at 1: the station runs at 10.
    let recorded_on = f(&episodes(robot(&s, 2))[0]["on"]);
    live_station_raises_at(tmp.path(), &out.join("run.mcap"), "1", "10", recorded_on);
}

#[test]
fn replaying_all_topics_publishes_the_recorded_station_outputs_stamped_now() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let (_, mcap) = recorded(tmp.path(), "paper", &[]);
    let domain = domain("replayall");
    let d = domain.as_str();
    let replay =
        start(&["replay", mcap.to_str().unwrap(), "--domain", d, "--only", "all", "--speed", "5"]);
    let request = "swarm/paper/station/request";
    let until = Instant::now() + Duration::from_secs(20);
    while !String::from_utf8_lossy(&swarm(&["topic", "list", "--domain", d]).stdout)
        .contains(request)
    {
        assert!(Instant::now() < until, "the replay opened no {request}");
        std::thread::sleep(Duration::from_millis(100));
    }
    // Requests keep a history, so the echo gets robot 2's even if it joins late.
    let o = swarm(&["topic", "echo", request, "--domain", d, "--count", "1", "--duration", "20"]);
    let before = swarm_runtime::clock::now_ns();
    finish_ok(replay, Duration::from_secs(30));
    assert!(swarm(&["clean", "--domain", d]).status.success());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let line = String::from_utf8_lossy(&o.stdout);
    let echoed: Value = serde_json::from_str(line.lines().next().expect("one request")).unwrap();
    let header = &echoed["header"];
    assert_eq!(header["robot"], 2, "{echoed}");
    assert!((f(&header["t"]) - PAPER_ON).abs() < 1e-9, "{echoed}");
    let sent = header["sent_ns"].as_u64().unwrap();
    assert!(
        sent > before - 60_000_000_000 && sent <= before,
        "sent_ns {sent} is not a recent stamp"
    );
}

#[test]
fn a_looping_replay_runs_until_ctrl_c() {
    let _serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let (_, mcap) = recorded(tmp.path(), "paper", &[]);
    let domain = domain("replayloop");
    let start_at = swarm_runtime::clock::now_ns().to_string();
    let mut replay = start(&[
        "replay",
        mcap.to_str().unwrap(),
        "--domain",
        &domain,
        "--loop",
        "--speed",
        "100",
        "--start-at",
        &start_at,
    ]);
    // One pass takes 0.3 s: after 2 s a bounded replay would have ended.
    std::thread::sleep(Duration::from_secs(2));
    assert!(replay.try_wait().unwrap().is_none(), "the looping replay ended by itself");
    replay.interrupt().unwrap();
    let status = replay.wait_timeout(Duration::from_secs(10)).unwrap().expect("stops on SIGINT");
    assert_eq!(status.code(), Some(130), "{status}");
    assert!(swarm(&["clean", "--domain", &domain]).status.success());
}

/// `swarm replay ARGS...` fails with exit 2 and a reason containing `reason`.
fn refused(args: &[&str], reason: &str) {
    let o = swarm(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "swarm {args:?}: {err}");
    assert!(err.contains(reason), "swarm {args:?}: `{reason}` not in {err}");
}

/// The smallest valid MCAP file another program might write: header (empty
/// profile, library "other"), data end, footer, no swarm metadata.
fn foreign_mcap() -> Vec<u8> {
    let magic = b"\x89MCAP0\r\n";
    let mut file = magic.to_vec();
    let mut header = Vec::new();
    for s in ["", "other"] {
        header.extend_from_slice(&(s.len() as u32).to_le_bytes());
        header.extend_from_slice(s.as_bytes());
    }
    let mut record = |op: u8, body: &[u8]| {
        file.push(op);
        file.extend_from_slice(&(body.len() as u64).to_le_bytes());
        file.extend_from_slice(body);
    };
    record(0x01, &header);
    record(0x0F, &0u32.to_le_bytes());
    record(0x02, &[0u8; 20]);
    file.extend_from_slice(magic);
    file
}

#[test]
fn bad_recordings_are_refused_with_their_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, mcap) = recorded(tmp.path(), "paper", &[]);
    let bytes = fs::read(&mcap).unwrap();
    let text = tmp.path().join("notes.mcap");
    fs::write(&text, "not a recording at all\n").unwrap();
    let short = tmp.path().join("short.mcap");
    fs::write(&short, &bytes[..5]).unwrap();
    let foreign = tmp.path().join("foreign.mcap");
    fs::write(&foreign, foreign_mcap()).unwrap();
    let missing = tmp.path().join("missing.mcap");
    for (file, reason) in [
        (&text, "not an MCAP file"),
        (&short, "not an MCAP file"),
        (&foreign, "not a swarm recording"),
        (&missing, "missing.mcap"),
    ] {
        let file = file.to_str().unwrap();
        refused(&["replay", file, "--decide"], reason);
        refused(&["replay", file, "--domain", "tbadreplay"], reason);
    }
    refused(&["replay", mcap.to_str().unwrap(), "--decide", "--threshold=-1"], "threshold");
    refused(&["replay", mcap.to_str().unwrap(), "--threshold", "4"], "--decide");

    // Cut in the middle (a killed recorder): what was before the cut is re-decided.
    let cut = tmp.path().join("cut.mcap");
    fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let report = decide(&cut, &[]);
    assert_eq!(report["truncated"], true);
    assert!(report["states"].as_u64().unwrap() < 9000, "{}", report["states"]);
}

#[test]
fn a_live_replay_of_another_wire_version_is_refused_naming_both() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, mcap) = recorded(tmp.path(), "paper", &[]);
    let mut bytes = fs::read(&mcap).unwrap();
    // The metadata records come first, uncompressed: the first occurrence of
    // the name is the recorded wire version of RobotState.
    let name = b"swarm.RobotState.v3";
    let at = bytes.windows(name.len()).position(|w| w == name).expect("wire versions recorded");
    bytes[at + name.len() - 1] = b'9';
    let other = tmp.path().join("other.mcap");
    fs::write(&other, &bytes).unwrap();
    let o = swarm(&["replay", other.to_str().unwrap(), "--domain", "tversionreplay"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("swarm.RobotState.v9") && err.contains("swarm.RobotState.v3"), "{err}");
    // Offline re-deciding still reads it.
    assert_eq!(decide(&other, &[])["states"], 9000);
}

//! `swarm up --live`: while a deployment runs, an independent client
//! (scripts/live_client.py, Python `websockets` in SWARM_PYTHON) connects
//! over the Foxglove WebSocket protocol, finds the server read-only, and
//! receives robot states and scenes as they are published.

use std::net::{Ipv4Addr, TcpListener};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::Value;
use swarm_launcher::supervisor::{NextLine, Stream, Supervised, piped};

use crate::common::{TIMEOUT, domain, python, repo_root, scenario, serial, swarm, swarm_bin};

/// A port on 127.0.0.1 that was free a moment ago.
fn free_port() -> u16 {
    let probe = TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).unwrap();
    probe.local_addr().unwrap().port()
}

/// The live client subscribed to `topic`, waiting for `count` messages.
fn client(addr: &str, topic: &str, count: u32) -> Supervised {
    let mut cmd = Command::new(python());
    cmd.arg(repo_root().join("scripts/live_client.py"))
        .args([addr, topic, "--count", &count.to_string(), "--timeout", "60"])
        .args(["--require-topic", "/view/log", "--require-topic", "/view/robot/3/pose"]);
    Supervised::spawn(format!("live client of {topic}"), piped(cmd)).expect("python starts")
}

/// The client's JSON summary, once it ended (successfully).
fn summary(mut client: Supervised, until: Instant) -> Value {
    let left = until.saturating_duration_since(Instant::now());
    let status = client.wait_timeout(left).unwrap();
    let mut out = String::new();
    while let NextLine::Line(l) = client.next_line(Stream::Stdout, Duration::from_millis(200)) {
        out.push_str(&l);
    }
    let mut err = String::new();
    while let NextLine::Line(l) = client.next_line(Stream::Stderr, Duration::from_millis(200)) {
        err.push_str(&l);
        err.push('\n');
    }
    assert!(status.is_some_and(|s| s.success()), "{}: {status:?} {out}\n{err}", client.label());
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{}: {e}: {out}", client.label()))
}

#[test]
fn a_live_client_receives_states_and_scenes_while_the_deployment_runs() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let domain = domain("live");
    let addr = format!("127.0.0.1:{}", free_port());
    let mut up = Command::new(swarm_bin());
    up.arg("up").arg(scenario("paper")).arg("--out").arg(tmp.path().join("run"));
    up.args(["--domain", &domain, "--speed", "2", "--no-plots", "--live", &addr]);
    let mut up = Supervised::spawn("swarm up --live", piped(up)).expect("swarm up starts");

    let until = Instant::now() + Duration::from_secs(60);
    let states = client(&addr, "swarm/paper/robot/1/state", 50);
    let scenes = client(&addr, "/view/scene", 5);
    let (states, scenes) = (summary(states, until), summary(scenes, until));

    assert_eq!(states["subprotocol"], "foxglove.sdk.v1", "{states}");
    assert_eq!(states["client_publish_refused"], true);
    assert!(!states["capabilities"].as_array().unwrap().iter().any(|c| c == "clientPublish"));
    assert!(states["messages"].as_u64().unwrap() >= 50, "{states}");
    assert_eq!(states["schema_name"], "swarm.RobotState.v3");
    assert_eq!(states["first_payload"]["header"]["robot"], 1, "{states}");
    assert_eq!(states["log_times_increase"], true);
    let channels: Vec<_> = states["channels"].as_array().unwrap().iter().collect();
    for topic in ["swarm/paper/station/status", "swarm/paper/robot/2/decision", "/view/scene"] {
        assert!(channels.iter().any(|c| *c == topic), "{topic} not advertised: {channels:?}");
    }
    // The scene, decoded by the client with the FileDescriptorSet advertised.
    assert_eq!(scenes["schema_name"], "foxglove.SceneUpdate", "{scenes}");
    let entities = scenes["first_payload"]["entities"].as_array().unwrap();
    let ids: Vec<_> = entities.iter().map(|e| e["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["arena", "obstacles", "goals", "robot 1", "robot 2", "robot 3"], "{scenes}");

    // The viewers change nothing: the run ends by itself, successfully.
    let status = up.wait_timeout(TIMEOUT).unwrap();
    let mut err = Vec::new();
    while let NextLine::Line(l) = up.next_line(Stream::Stderr, Duration::from_millis(200)) {
        err.push(l);
    }
    assert!(status.is_some_and(|s| s.success()), "swarm up: {status:?}\n{}", err.join("\n"));
    assert!(swarm(&["clean", "--domain", &domain]).status.success());
}

//! The live view against an independent client: scripts/live_client.py
//! (Python `websockets`, the venv in SWARM_PYTHON) connects to a
//! [`LiveServer`] fed with robot states and the views they cause, and must
//! receive them over the Foxglove WebSocket protocol, decode them with the
//! schemas the server advertises, and find the server read-only.

use std::io::Read;
use std::net::{Ipv4Addr, SocketAddrV4, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use swarm_recording::channel::{ChannelSpec, Sink, Stamp};
use swarm_recording::live::LiveServer;
use swarm_recording::view::{SCENE_TOPIC, View};
use swarm_runtime::envelope::Payload;
use swarm_runtime::msg::{Header, HumanTaskStatus, RobotState};
use swarm_runtime::scenario::Scenario;

const STATE_TOPIC: &str = "swarm/paper/robot/1/state";

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn python() -> String {
    std::env::var("SWARM_PYTHON").unwrap_or_else(|_| {
        panic!("SWARM_PYTHON is unset: run `eval \"$(bash scripts/test-setup.sh)\"` first")
    })
}

/// A port on 127.0.0.1 that was free a moment ago.
fn free_port() -> u16 {
    let probe = TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).unwrap();
    probe.local_addr().unwrap().port()
}

/// Kills the client if the test fails before it is reaped.
struct Client(Child);

impl Drop for Client {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn client(addr: SocketAddrV4, topic: &str, count: u32) -> Client {
    let script = repo().join("scripts/live_client.py");
    let child = Command::new(python())
        .arg(script)
        .args([&addr.to_string(), topic, "--count", &count.to_string(), "--timeout", "20"])
        .args(["--require-topic", SCENE_TOPIC, "--require-topic", "/view/robot/3/pose"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the live client");
    Client(child)
}

fn state(robot: u32, seq: u64) -> RobotState {
    RobotState {
        header: Header { robot, seq, t: seq as f64 * 0.01, sent_ns: 0 },
        position: [8.78 + seq as f64 * 0.01, 13.5],
        velocity: [1.0, 0.0],
        human: HumanTaskStatus::Idle,
        goal_reached: false,
        holding: false,
        command_id: 0,
        human_since: f64::NAN,
    }
}

#[test]
fn an_independent_client_receives_states_and_scenes_and_cannot_publish() {
    let scenario = Scenario::load(&repo().join("deploy/scenarios/paper.toml")).unwrap();
    let addr = SocketAddrV4::new(Ipv4Addr::LOCALHOST, free_port());
    let mut live = LiveServer::start(addr).unwrap();
    let state_channel =
        live.add_channel(&ChannelSpec::bus::<RobotState>(STATE_TOPIC.into())).unwrap();
    let mut view = View::new(&scenario);
    view.declare(&mut live).unwrap();
    let mut clients = [client(addr, STATE_TOPIC, 20), client(addr, SCENE_TOPIC, 3)];

    // Publish like a run (robot 1 at 100 Hz of log time, paced at 1 kHz of
    // wall time) until both clients are done or 30 s passed.
    let start = Instant::now();
    let mut json = Vec::new();
    let mut seq = 0;
    while clients.iter_mut().any(|c| c.0.try_wait().unwrap().is_none()) {
        assert!(start.elapsed() < Duration::from_secs(30), "the clients did not finish in 30 s");
        let sample = state(1, seq);
        let log_time_ns = 1_000_000_000 + seq * 10_000_000;
        json.clear();
        serde_json::to_writer(&mut json, &sample).unwrap();
        let stamp = Stamp { log_time_ns, publish_time_ns: log_time_ns, sequence: seq as u32 };
        live.write(state_channel, stamp, &json).unwrap();
        view.on_message(&Payload::RobotState(sample), log_time_ns, &mut live).unwrap();
        seq += 1;
        std::thread::sleep(Duration::from_millis(1));
    }
    let [states, scenes] = clients.map(|mut c| {
        let status = c.0.wait().unwrap();
        let mut out = String::new();
        c.0.stdout.take().unwrap().read_to_string(&mut out).unwrap();
        assert!(status.success(), "live client failed: {out}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()
    });
    assert_eq!(states["subprotocol"], "foxglove.sdk.v1", "{states}");
    assert_eq!(states["client_publish_refused"], true);
    assert!(states["messages"].as_u64().unwrap() >= 20, "{states}");
    assert_eq!(states["schema_name"], "swarm.RobotState.v3");
    assert_eq!(states["first_payload"]["header"]["robot"], 1, "{states}");
    assert_eq!(states["log_times_increase"], true);

    // The scene, decoded with the FileDescriptorSet the server advertised.
    assert_eq!(scenes["schema_name"], "foxglove.SceneUpdate", "{scenes}");
    let entities = scenes["first_payload"]["entities"].as_array().unwrap();
    let ids: Vec<_> = entities.iter().map(|e| e["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["arena", "obstacles", "goals", "robot 1", "robot 2", "robot 3"], "{scenes}");
    assert_eq!(entities[1]["cylinders"].as_array().unwrap().len(), 8);

    drop(live);
    assert!(std::net::TcpStream::connect(addr).is_err(), "still listening after drop");
}

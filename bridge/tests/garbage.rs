//! A peer that publishes garbage on a robot's or an operator's key: the
//! bridge counts and drops it, keeps forwarding valid messages, and nothing
//! crashes. All traffic stays on 127.0.0.1; the iceoryx2 side uses its own
//! domain per test.
#![allow(clippy::too_many_lines, reason = "a test reads best as one scripted scene")]

use std::path::Path;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use swarm_bridge::{BridgeOptions, BridgeStats, run_bridge};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig};
use swarm_runtime::clock::now_ns;
use swarm_runtime::deployment::{Deployment, ZenohEndpoints, ZenohMode};
use swarm_runtime::envelope::{Payload, WIRE_VERSION, encode};
use swarm_runtime::msg::{Header, OperatorAction, OperatorName, RobotState};
use swarm_runtime::topic::Topic;
use zenoh::Wait;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// The station host's bridge of a two-host deployment (robots and the
/// operators `robots_operators` on `robots`; station and scripted operator
/// on `station`), running for 6 s on domain `domain`, and a misbehaving
/// zenoh client of its router.
struct Scene {
    bridge: JoinHandle<Result<BridgeStats, String>>,
    peer: zenoh::Session,
    _tmp: tempfile::TempDir,
}

fn start(domain: &str, robots_operators: &str) -> Scene {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenario = Scenario::load(&root.join("deploy/scenarios/paper.toml")).unwrap();
    let port = free_port();
    let tmp = tempfile::tempdir().unwrap();
    let manifest = tmp.path().join("hosts.toml");
    std::fs::write(
        &manifest,
        format!(
            "[[hosts]]\nname = \"robots\"\naddress = \"127.0.0.1\"\nrobots = [1, 2, 3]\n\
             operators = {robots_operators}\n\
             zenoh = {{ mode = \"client\", connect = [\"tcp/127.0.0.1:{port}\"] }}\n\
             [[hosts]]\nname = \"station\"\naddress = \"127.0.0.1\"\nstation = true\noperator = true\n\
             zenoh = {{ mode = \"router\", listen = [\"tcp/127.0.0.1:{port}\"] }}\n"
        ),
    )
    .unwrap();
    let deployment = Deployment::load(&manifest, 3).unwrap();
    let opts = BridgeOptions {
        host: "station".into(),
        domain: domain.to_owned(),
        lease: Duration::from_secs(1),
        stats: None,
        until_ns: Some(now_ns() + 6_000_000_000),
    };
    let bridge = std::thread::spawn(move || {
        run_bridge(&scenario, &deployment, &opts).map_err(|e| e.to_string())
    });
    let peer = swarm_runtime::remote::open(
        &ZenohEndpoints {
            mode: ZenohMode::Client,
            listen: vec![],
            connect: vec![format!("tcp/127.0.0.1:{port}")],
        },
        Duration::from_secs(1),
        Duration::from_secs(10),
        &|| false,
    )
    .unwrap();
    Scene { bridge, peer, _tmp: tmp }
}

impl Scene {
    /// Closes the peer and waits for the bridge's end.
    fn finish(self) -> BridgeStats {
        let _ = self.peer.close().wait();
        self.bridge.join().unwrap().expect("bridge ran to its end")
    }
}

#[test]
fn garbage_on_a_robot_key_is_counted_and_dropped() {
    let domain = format!("g{}", std::process::id());
    let scene = start(&domain, "[]");

    // The station host's iceoryx2 side: what the bridge injects.
    let bus = Bus::open(&BusConfig::new(&domain, "paper", 3), "test-station").unwrap();
    let states = bus.subscriber::<RobotState>(&Topic::RobotState(1)).unwrap();

    // A misbehaving peer on robot 1's key.
    let key = Topic::RobotState(1).path("paper");
    let mut good = Vec::new();
    let state = RobotState {
        header: Header { robot: 1, seq: 0, t: 0.5, sent_ns: 1 },
        position: [1.0, 2.0],
        velocity: [0.0, 0.0],
        human: Default::default(),
        goal_reached: false,
        holding: false,
        command_id: 0,
        human_since: f64::NAN,
    };
    encode("robots", &Payload::RobotState(state), &mut good);
    let mut wrong_robot = Vec::new();
    let mut other = state;
    other.header.robot = 2;
    encode("robots", &Payload::RobotState(other), &mut wrong_robot);

    let mut received = 0;
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline && received == 0 {
        for garbage in [
            vec![],
            vec![WIRE_VERSION + 1, 0, 0],
            vec![WIRE_VERSION, 0xff, 0xff, 0xff, 0xff],
            wrong_robot.clone(),
        ] {
            scene.peer.put(key.clone(), garbage).wait().unwrap();
        }
        scene.peer.put(key.clone(), good.clone()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(100));
        received += states.drain(|s| assert_eq!(s.position, [1.0, 2.0])).unwrap();
    }
    assert!(received >= 1, "the valid message never came through");
    let stats = scene.finish();
    assert!(stats.malformed >= 2, "{stats:?}");
    assert!(stats.version_mismatch >= 1, "{stats:?}");
    assert!(stats.wrong_topic >= 1, "{stats:?}");
    assert!(stats.received.get("state").copied().unwrap_or(0) >= 1, "{stats:?}");
    drop(states);
    drop(bus);
    Bus::clean(&domain).unwrap();
}

#[test]
fn an_action_on_another_operators_key_is_counted_and_dropped() {
    let domain = format!("a{}", std::process::id());
    let scene = start(&domain, r#"["ana", "bo"]"#);
    let (ana, bo) = (OperatorName::new("ana").unwrap(), OperatorName::new("bo").unwrap());

    // The station's side: ana's actions, and the wake event they ring.
    let bus = Bus::open(&BusConfig::new(&domain, "paper", 3), "test-station").unwrap();
    let actions = bus.subscriber::<OperatorAction>(&Topic::OperatorAction(ana)).unwrap();
    let wake = bus.listener(&Topic::StationWake).unwrap();

    // bo speaking on ana's key is refused; ana on her own key comes through.
    let key = Topic::OperatorAction(ana).path("paper");
    let action = |operator, request| OperatorAction {
        header: Header { robot: 1, seq: request, t: 0.5, sent_ns: 1 },
        operator,
        request,
        ..Default::default()
    };
    let (mut good, mut forged) = (Vec::new(), Vec::new());
    encode("robots", &Payload::Action(action(ana, 1)), &mut good);
    encode("robots", &Payload::Action(action(bo, 2)), &mut forged);

    let (mut received, mut woken) = (0, false);
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline && (received == 0 || !woken) {
        scene.peer.put(key.clone(), forged.clone()).wait().unwrap();
        scene.peer.put(key.clone(), good.clone()).wait().unwrap();
        woken |= wake.wait(Duration::from_millis(100)).unwrap();
        received += actions
            .drain(|a| {
                assert_eq!(a.operator, ana, "a forged action came through");
                assert_eq!(a.request, 1);
            })
            .unwrap();
    }
    assert!(received >= 1, "ana's action never came through");
    assert!(woken, "an inbound action did not wake the station");
    let stats = scene.finish();
    assert!(stats.wrong_topic >= 1, "{stats:?}");
    assert_eq!(stats.malformed, 0, "{stats:?}");
    assert!(stats.received.get("action").copied().unwrap_or(0) >= 1, "{stats:?}");
    drop((actions, wake));
    drop(bus);
    Bus::clean(&domain).unwrap();
}

//! A hostile process of the same user, in the deployment's own iceoryx2
//! domain, publishes forged samples:
//! - on robot 2's state topic while the paper deployment runs: nothing
//!   crashes, every forged sample is dropped and counted under its reason
//!   in `summary.json` (a byte no enum or bool value has among them), so
//!   is a sample valid in every way but its writer (ahead of the real one,
//!   far off robot 2's path), robot 2's episode (raised at
//!   6.23 s) and goal are unchanged, and no second command publisher can
//!   be opened beside the station's;
//! - on robot 2's command topic, holding the command writer's slot itself
//!   (standing in for the station) while only the agent runs: the agent's
//!   own checks refuse action byte 7, a gain of 1e300 and a forged
//!   `Supervise` that would make the real command a duplicate.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::ZeroCopySend;
use swarm_launcher::supervisor::{NextLine, Stream, Supervised};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig, BusError, Message};
use swarm_runtime::clock::now_ns;
use swarm_runtime::msg::{ByteChecked, ByteField, Header, InterventionCommand, RobotState};
use swarm_runtime::topic::Topic;

use crate::common::{assert_clean, episodes, f, robot, scenario, setup, summary, swarm_bin};

/// A `RobotState` as a forger lays it out: the same fields and iceoryx2
/// type name, its enum and bools plain bytes that can hold anything.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("swarm.RobotState.v3")]
struct ForgedState {
    header: Header,
    position: [f64; 2],
    velocity: [f64; 2],
    human: u8,
    goal_reached: u8,
    holding: u8,
    command_id: u64,
    human_since: f64,
}

/// An `InterventionCommand` as a forger lays it out (the action a plain byte).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("swarm.InterventionCommand.v4")]
struct ForgedCommand {
    header: Header,
    command_id: u64,
    incarnation: u64,
    episode: u32,
    action: u8,
    waypoint: [f64; 2],
    gain: f64,
    eps: f64,
    timeout: f64,
}

// SAFETY: integers, floats and plain bytes: every byte pattern is a value.
#[allow(unsafe_code)]
unsafe impl ByteChecked for ForgedState {
    const BYTE_FIELDS: &'static [ByteField] = &[];
}

// SAFETY: as above.
#[allow(unsafe_code)]
unsafe impl ByteChecked for ForgedCommand {
    const BYTE_FIELDS: &'static [ByteField] = &[];
}

impl Message for ForgedState {
    const KIND: &'static str = "RobotState";
    const TYPE_NAME: &'static str = "swarm.RobotState.v3";
}

impl Message for ForgedCommand {
    const KIND: &'static str = "InterventionCommand";
    const TYPE_NAME: &'static str = "swarm.InterventionCommand.v4";
}

fn forged(robot: u32, seq: u64, t: f64, position: [f64; 2]) -> ForgedState {
    ForgedState {
        header: Header { robot, seq, t, sent_ns: 0 },
        position,
        velocity: [0.0; 2],
        human: 0,
        goal_reached: 0,
        holding: 0,
        command_id: 0,
        human_since: f64::NAN,
    }
}

/// Waits until `child`'s stderr shows a line containing `needle`.
fn wait_for(child: &mut Supervised, needle: &str, timeout: Duration) {
    let until = Instant::now() + timeout;
    while Instant::now() < until {
        match child.next_line(Stream::Stderr, Duration::from_millis(100)) {
            NextLine::Line(l) if l.contains(needle) => return,
            NextLine::Closed => panic!("swarm up ended before `{needle}`"),
            _ => {}
        }
    }
    panic!("no `{needle}` from swarm up within {timeout:?}");
}

/// Sends every attack on robot 2's state topic of the paper run in domain
/// `d`: 20 rounds of the invalid ones, then, once robot 2 publishes (the
/// run may not have started), 10 valid forgeries; all well before 6.23 s
/// of sim time (3.1 s of wall time at speed 2). Connections are made
/// lazily, hence the rounds. Also checks that robot 2's command service
/// admits no third writer.
fn attack_robot_2(paper: &Scenario, d: &str) {
    let bus = Bus::open(&BusConfig::for_scenario(paper, d), "forger").unwrap();
    let states = bus.publisher::<ForgedState>(&Topic::RobotState(2)).unwrap();
    let real = bus.subscriber::<RobotState>(&Topic::RobotState(2)).unwrap();
    let mut latest = None;
    let attacks = [
        forged(2, 1, 0.5, [1e300, -1e300]), // outside the arena (panicked the station)
        forged(2, 1 << 63, 1e6, [10.0, 10.0]), // beyond the horizon
        forged(2, 1 << 63, 29.0, [10.0, 10.0]), // a sequence jump (locked out real samples)
        forged(2, 2900, 29.0, [10.0, 10.0]), // dated ahead, its sequence to match (the same)
        forged(2, 5, f64::NAN, [10.0, 10.0]), // not finite
        forged(3, 5, 0.5, [10.0, 10.0]),    // robot 3's header on robot 2's topic
        ForgedState { human: 9, ..forged(2, 1, 0.5, [10.0, 10.0]) }, // no task status
        ForgedState { holding: 2, ..forged(2, 1, 0.5, [10.0, 10.0]) }, // no bool
    ];
    // Robot 2's command service admits two writers (the station and the
    // host bridge, for a standby shard elsewhere): the forger may take the
    // free one (its commands are refused by their writer), never a third.
    let _second = bus.publisher::<InterventionCommand>(&Topic::Command(2)).unwrap();
    let third = bus.publisher::<InterventionCommand>(&Topic::Command(2)).unwrap_err();
    assert!(matches!(third, BusError::LimitReached { what: "publisher", .. }), "{third}");
    let (me, mut valid) = (std::process::id(), 0);
    let until = Instant::now() + Duration::from_secs(10);
    for round in 0.. {
        if round >= 20 && valid >= 10 {
            break;
        }
        assert!(Instant::now() < until, "robot 2 published nothing within 10 s");
        for a in attacks.iter().filter(|_| round < 20) {
            states.publish(a).unwrap();
        }
        // The latest real one: the forger reads its own samples too.
        real.drain_with_writer(|w, s| {
            if w != Some(me) {
                latest = Some(s.header);
            }
        })
        .unwrap();
        if let Some(h) = latest {
            // Valid in every way but its writer, 0.2 s ahead of the
            // real one (a drain behind): accepted, it would make the
            // next 20 real samples stale.
            states.publish(&forged(2, h.seq + 20, h.t + 0.2, [10.0, 10.0])).unwrap();
            valid += 1;
        }
        states.update_connections().unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn forged_states_are_dropped_and_counted_and_robot_2_is_still_helped() {
    let (_g, _tmp, d, out) = setup("forged");
    let path = scenario("paper");
    let mut cmd = Command::new(swarm_bin());
    cmd.arg("up").arg(&path).arg("--out").arg(&out).args(["--domain", &d]);
    cmd.args(["--speed", "2", "--no-plots"]);
    cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
    let mut up = Supervised::spawn("swarm up", cmd).expect("swarm up starts");
    wait_for(&mut up, "started agent (robot 3", Duration::from_secs(30));
    // The station has opened its command publishers once it is ready.
    let station_log = out.with_extension("partial").join("logs/station.log");
    let until = Instant::now() + Duration::from_secs(30);
    while !std::fs::read_to_string(&station_log).is_ok_and(|l| l.contains("station ready")) {
        assert!(Instant::now() < until, "the station was not ready within 30 s");
        std::thread::sleep(Duration::from_millis(20));
    }

    attack_robot_2(&Scenario::load(&path).unwrap(), &d);
    let status = up.wait_timeout(Duration::from_secs(60)).unwrap().expect("swarm up finishes");
    assert!(status.success(), "swarm up failed: {status}");

    let s = summary(&out);
    let by = &s["messages"]["dropped_by"];
    let reasons = [
        "outside_arena",
        "beyond_horizon",
        "seq_jump",
        "malformed",
        "wrong_topic",
        "invalid_field",
        "future",
        "foreign_writer",
    ];
    for reason in reasons {
        assert!(f(&by[reason]) >= 1.0, "{reason} not counted: {by}");
    }
    assert_eq!(f(&by["foreign_writer"]), 10.0, "{by}");
    assert_eq!(
        f(&s["messages"]["dropped"]),
        [
            "outside_arena",
            "beyond_horizon",
            "seq_jump",
            "malformed",
            "wrong_topic",
            "invalid_field",
            "future",
            "foreign_writer",
            "stale",
            "unknown_robot"
        ]
        .iter()
        .map(|r| f(&by[*r]))
        .sum::<f64>()
    );
    // Every real sample of the 3 robots over 30 s is received or a gap, none dropped.
    let m = &s["messages"];
    assert_eq!(f(&m["received"]) + f(&m["gaps"]), 9000.0, "{m}");
    let eps = episodes(robot(&s, 2));
    assert_eq!(eps.len(), 1, "robot 2 episodes: {eps:?}");
    assert!((f(&eps[0]["on"]) - 6.23).abs() <= 0.03 + 1e-9, "{eps:?}");
    assert_eq!(eps[0]["outcome"], "completed");
    assert!(!robot(&s, 2)["goal_reached_at"].is_null());
    assert_clean(&d);
}

/// Robot 2's command as the test sends it.
fn command(command_id: u64, incarnation: u64, action: u8, waypoint: [f64; 2]) -> ForgedCommand {
    ForgedCommand {
        header: Header { robot: 2, seq: command_id, t: 0.0, sent_ns: now_ns() },
        command_id,
        incarnation,
        episode: 1,
        action,
        waypoint,
        gain: 1.0,
        eps: 0.075,
        timeout: 0.0,
    }
}

/// Robot 2 of the paper scenario alone in domain `d` at speed 4 (7.5 s),
/// starting 1.5 s from now, writing its statistics to `stats`.
fn lone_agent_2(path: &std::path::Path, d: &str, stats: &std::path::Path) -> Supervised {
    let start = (now_ns() + 1_500_000_000).to_string();
    let mut cmd = Command::new(swarm_bin());
    cmd.arg("agent").arg(path).args(["--domain", d, "--start-at", &start, "--speed", "4"]);
    cmd.args(["--robot", "2", "--seed", "1", "--stats"]).arg(stats);
    cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null());
    Supervised::spawn("swarm agent", cmd).expect("swarm agent starts")
}

#[test]
fn the_agent_refuses_forged_commands_when_the_test_holds_the_writer_slot() {
    let (_g, tmp, d, _out) = setup("forged-cmd");
    let path = scenario("paper");
    let paper = Scenario::load(&path).unwrap();
    let stats = tmp.path().join("agent-2.json");
    let mut agent = lone_agent_2(&path, &d, &stats);
    {
        let bus = Bus::open(&BusConfig::for_scenario(&paper, &d), "forger").unwrap();
        let writer = bus.publisher::<ForgedCommand>(&Topic::Command(2)).unwrap();
        let goal = paper.robots[1].goal;
        let (station, forger) = (1_766_000_000, 99);
        let attacks = [
            command(1, station, 7, goal), // action byte 7: no action
            ForgedCommand { gain: 1e300, ..command(2, station, 0, goal) }, // NaN for good
            command(3, forger, 1, goal),  // a forged supervise with the station's next id
            command(3, station, 0, goal), // the station's real command 3
            command(3, station, 0, goal), // and its re-send
        ];
        for a in &attacks {
            writer.publish(a).unwrap();
        }
        // The agent connects once it runs; history hands it what came before.
        let until = Instant::now() + Duration::from_secs(5);
        while Instant::now() < until {
            writer.update_connections().unwrap();
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    let status = agent.wait_timeout(Duration::from_secs(30)).unwrap().expect("the agent ends");
    assert!(status.success(), "swarm agent failed: {status}");
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert_eq!(f(&s["commands_invalid"]), 1.0, "action byte 7: {s}");
    assert_eq!(f(&s["commands_rejected"]), 1.0, "gain 1e300: {s}");
    assert_eq!(f(&s["commands_applied"]), 2.0, "the forged supervise and the real command: {s}");
    assert_eq!(f(&s["commands_duplicate"]), 1.0, "only the real re-send: {s}");
    assert!(!s["goal_reached_at"].is_null(), "robot 2 still reaches its goal: {s}");
    // What `swarm up` does at the end of a run (iceoryx2 keeps one
    // management file per domain until then); nothing else may be left.
    Bus::clean(&d).unwrap();
    assert_clean(&d);
}

/// Publishes `cmd` on robot 2's command topic as the only writer, and keeps
/// the connection fresh for `hold` so the agent takes it.
fn publish_for(
    writer: &swarm_runtime::bus::Publisher<ForgedCommand>,
    cmd: &ForgedCommand,
    hold: Duration,
) {
    writer.publish(cmd).unwrap();
    let until = Instant::now() + hold;
    while Instant::now() < until {
        writer.update_connections().unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn under_a_launcher_the_agent_takes_commands_only_from_the_recorded_station() {
    let (_g, tmp, d, _out) = setup("foreign-cmd");
    let path = scenario("paper");
    let paper = Scenario::load(&path).unwrap();
    let stats = tmp.path().join("agent-2.json");
    // This test plays the launcher: the domain's lock records it, and a
    // station that is not this process.
    let lock = swarm_runtime::records::lock_path(&d);
    std::fs::create_dir_all(lock.parent().unwrap()).unwrap();
    let me = std::process::id();
    std::fs::write(&lock, format!("launcher {me}\nstation 4194305\n")).unwrap();
    let mut agent = lone_agent_2(&path, &d, &stats);
    {
        let bus = Bus::open(&BusConfig::for_scenario(&paper, &d), "writer").unwrap();
        let writer = bus.publisher::<ForgedCommand>(&Topic::Command(2)).unwrap();
        let goal = paper.robots[1].goal;
        let station = 1_766_000_000;
        // The slot was free (the station died, say) and this process took
        // it: not the station the launcher recorded.
        publish_for(&writer, &command(1, station, 0, goal), Duration::from_secs(3));
        // The launcher records its restarted station: this process.
        std::fs::write(&lock, format!("launcher {me}\nstation 4194305\nstation {me}\n")).unwrap();
        publish_for(&writer, &command(2, station, 0, goal), Duration::from_secs(2));
    }
    let status = agent.wait_timeout(Duration::from_secs(30)).unwrap().expect("the agent ends");
    std::fs::remove_file(&lock).unwrap();
    assert!(status.success(), "swarm agent failed: {status}");
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&stats).unwrap()).unwrap();
    assert_eq!(f(&s["commands_foreign"]), 1.0, "the unrecorded writer's command: {s}");
    assert_eq!(f(&s["commands_applied"]), 1.0, "the recorded station's: {s}");
    Bus::clean(&d).unwrap();
    assert_clean(&d);
}

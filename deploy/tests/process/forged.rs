//! A hostile process of the same user, in the deployment's own iceoryx2
//! domain, publishes forged state samples on robot 2's topic while the
//! paper deployment runs: nothing crashes, every forged sample is dropped
//! and counted under its reason in `summary.json`, and robot 2's episode
//! (raised at 6.23 s) and goal are unchanged.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use swarm_launcher::supervisor::{NextLine, Stream, Supervised};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig};
use swarm_runtime::msg::{Header, RobotState};
use swarm_runtime::topic::Topic;

use crate::common::{assert_clean, episodes, f, robot, scenario, setup, summary, swarm_bin};

fn forged(robot: u32, seq: u64, t: f64, position: [f64; 2]) -> RobotState {
    RobotState {
        header: Header { robot, seq, t, sent_ns: 0 },
        position,
        velocity: [0.0; 2],
        human: Default::default(),
        goal_reached: false,
        holding: false,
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

    let paper = Scenario::load(&path).unwrap();
    {
        let bus = Bus::open(&BusConfig::for_scenario(&paper, &d), "forger").unwrap();
        let states = bus.publisher::<RobotState>(&Topic::RobotState(2)).unwrap();
        let attacks = [
            forged(2, 1, 0.5, [1e300, -1e300]), // outside the arena (panicked the station)
            forged(2, 1 << 63, 1e6, [10.0, 10.0]), // beyond the horizon
            forged(2, 1 << 63, 29.0, [10.0, 10.0]), // a sequence jump (locked out real samples)
            forged(2, 5, f64::NAN, [10.0, 10.0]), // not finite
            forged(3, 5, 0.5, [10.0, 10.0]),    // robot 3's header on robot 2's topic
        ];
        // Connections are made lazily: send for a while, well before 6.23 s of sim time.
        for _ in 0..20 {
            for a in &attacks {
                states.publish(a).unwrap();
            }
            states.update_connections().unwrap();
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    let status = up.wait_timeout(Duration::from_secs(60)).unwrap().expect("swarm up finishes");
    assert!(status.success(), "swarm up failed: {status}");

    let s = summary(&out);
    let by = &s["messages"]["dropped_by"];
    for reason in ["outside_arena", "beyond_horizon", "seq_jump", "malformed", "wrong_topic"] {
        assert!(f(&by[reason]) >= 1.0, "{reason} not counted: {by}");
    }
    assert_eq!(
        f(&s["messages"]["dropped"]),
        [
            "outside_arena",
            "beyond_horizon",
            "seq_jump",
            "malformed",
            "wrong_topic",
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

//! Forged state samples (a buggy or hostile process of the same user) are
//! dropped and counted per reason; the station neither panics nor changes
//! its decisions over the real samples.

use std::path::Path;
use std::sync::Arc;

use nalgebra::Vector2;
use swarm_agents::robot::Robot;
use swarm_runtime::msg::{Header, RobotState};
use swarm_runtime::scenario::Scenario;
use swarm_station::{DropCounts, Dropped, MessageCounts, Station, TriggerKind};

fn paper() -> Arc<Scenario> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    Arc::new(Scenario::load(&path).unwrap())
}

/// How the forged samples reach the station.
#[derive(Clone, Copy)]
enum Forger {
    /// As robot 2's own writer would ([`Station::ingest_from`]).
    InTheSlot,
    /// From a writer the deployment does not know ([`Station::refuse_foreign`]).
    Foreign,
}

/// Runs the paper scenario for `steps` steps, feeding `forge(step)`'s
/// samples (on robot 2's topic, as `forger`) before each step's real ones,
/// with the station admitting samples up to 0.5 s ahead of the step as a
/// live one does; returns the station and what each forged sample got.
fn run(
    steps: u64,
    forger: Forger,
    forge: impl Fn(u64) -> Vec<RobotState>,
) -> (Station, Vec<Dropped>) {
    let scenario = paper();
    let mut station = Station::new(&scenario, TriggerKind::Hddm, 7).unwrap();
    let mut robots: Vec<Robot> = (1..=scenario.robot_count() as u32)
        .map(|id| Robot::new(scenario.clone(), id, 7).unwrap())
        .collect();
    let mut drops = Vec::new();
    for k in 0..steps {
        let t = k as f64 * scenario.dt;
        station.admit_until(t + 0.5);
        for forged in forge(k) {
            match forger {
                Forger::InTheSlot => match station.ingest_from(2, &forged) {
                    Ok(_) => panic!("forged sample accepted: {forged:?}"),
                    Err(d) => drops.push(d),
                },
                Forger::Foreign => drops.push(station.refuse_foreign(2, &forged)),
            }
        }
        let positions: Vec<Vector2<f64>> = robots.iter().map(Robot::position).collect();
        for (i, r) in robots.iter_mut().enumerate() {
            let peers: Vec<_> =
                positions.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, p)| *p).collect();
            let state = r.step(t, &peers);
            station.ingest_from(r.id(), &state).expect("real samples are accepted");
        }
    }
    (station, drops)
}

fn forged(seq: u64, t: f64, position: [f64; 2]) -> RobotState {
    RobotState {
        header: Header { robot: 2, seq, t, sent_ns: 0 },
        position,
        velocity: [0.0; 2],
        human: Default::default(),
        goal_reached: false,
        holding: false,
        command_id: 0,
        human_since: f64::NAN,
    }
}

#[test]
fn forged_samples_are_dropped_per_reason_and_change_nothing() {
    let steps = 700; // past robot 2's crossing at 6.23 s
    let (clean, _) = run(steps, Forger::InTheSlot, |_| Vec::new());
    let (attacked, drops) = run(steps, Forger::InTheSlot, |k| {
        let t = k as f64 * 0.01;
        match k {
            100 => vec![forged(k, t + 0.001, [1e300, -1e300])],
            // Dated ahead within the horizon, its sequence number to match:
            // accepted, it would make every real sample after it stale.
            150 => vec![forged(2900, 29.0, [10.0, 10.0])],
            200 => vec![forged(1 << 63, 1e6, [10.0, 10.0])],
            300 => vec![forged(1 << 63, t + 0.001, [10.0, 10.0])],
            400 => vec![forged(k, f64::NAN, [10.0, 10.0])],
            500 => vec![RobotState {
                header: Header { robot: 3, ..Header::default() },
                ..forged(k, t, [1.0; 2])
            }],
            600 => vec![forged(0, t + 0.001, [10.0, 10.0])],
            _ => Vec::new(),
        }
    });
    assert_eq!(
        drops,
        [
            Dropped::OutsideArena(2),
            Dropped::Future(2),
            Dropped::BeyondHorizon(2),
            Dropped::SeqJump(2),
            Dropped::Malformed(2),
            Dropped::WrongTopic { topic: 2, header: 3 },
            Dropped::Stale(2),
        ]
    );
    let c = attacked.counts();
    let dropped = DropCounts {
        outside_arena: 1,
        beyond_horizon: 1,
        seq_jump: 1,
        malformed: 1,
        wrong_topic: 1,
        stale: 1,
        unknown_robot: 0,
        invalid_field: 0,
        future: 1,
        foreign_writer: 0,
    };
    assert_eq!(c, MessageCounts { dropped, ..clean.counts() });
    assert_eq!(c.dropped.total(), 7);
    let two = |s: &Station| s.monitors()[1].episodes().episodes().to_vec();
    assert!(!two(&clean).is_empty(), "robot 2 has its episode by 7 s");
    assert_eq!(two(&attacked), two(&clean));
    assert_eq!(attacked.monitors()[1].hddm_firings(), clean.monitors()[1].hddm_firings());
}

#[test]
fn valid_samples_from_a_foreign_writer_are_refused_and_change_nothing() {
    let steps = 700;
    let (clean, _) = run(steps, Forger::InTheSlot, |_| Vec::new());
    // Every 10th step a sample that passes every check, one step ahead of
    // the real one and far from robot 2's path: taken as the robot's own,
    // it would raise a false alarm and make the real sample stale.
    let (attacked, drops) = run(steps, Forger::Foreign, |k| match k {
        5 => vec![forged(k, k as f64 * 0.01, [1e300, 0.0])],
        _ if k % 10 == 0 => vec![forged(k, k as f64 * 0.01, [10.0, 10.0])],
        _ => Vec::new(),
    });
    assert_eq!(drops[1], Dropped::OutsideArena(2), "its own reason first");
    let foreign = drops.iter().filter(|d| **d == Dropped::ForeignWriter(2)).count();
    assert_eq!((drops.len(), foreign), (71, 70), "{drops:?}");
    let c = attacked.counts();
    let dropped = DropCounts { outside_arena: 1, foreign_writer: 70, ..DropCounts::default() };
    assert_eq!(c, MessageCounts { dropped, ..clean.counts() });
    let two = |s: &Station| s.monitors()[1].episodes().episodes().to_vec();
    assert_eq!(two(&attacked), two(&clean));
    assert_eq!(attacked.monitors()[1].hddm_firings(), clean.monitors()[1].hddm_firings());
}

#[test]
fn a_link_cut_losing_600_samples_is_a_gap_not_a_drop() {
    let scenario = paper();
    let mut station = Station::new(&scenario, TriggerKind::Hddm, 7).unwrap();
    let mut robot = Robot::new(scenario.clone(), 1, 7).unwrap();
    for k in 0..900u64 {
        let state = robot.step(k as f64 * scenario.dt, &[]);
        if !(100..700).contains(&k) {
            station.ingest_from(1, &state).expect("accepted after the cut");
        }
    }
    let c = station.counts();
    assert_eq!((c.received, c.gaps, c.dropped.total()), (300, 600, 0));
}

//! `[hddm] position_noise`: the station judges noisy positions, the same
//! noise for the same run seed, and nothing else it reports changes.

use std::path::Path;
use std::sync::Arc;

use swarm_agents::robot::Robot;
use swarm_runtime::scenario::Scenario;
use swarm_station::{Station, TriggerKind};

/// Robot 1 of the paper alone for 3 s: its Z after each sample.
fn z_of(noise: f64, seed: u64) -> Vec<f64> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    let mut scenario = Scenario::load(&path).unwrap();
    scenario.hddm.position_noise = noise;
    let scenario = Arc::new(scenario);
    let mut station = Station::new(&scenario, TriggerKind::Hddm, seed).unwrap();
    let mut robot = Robot::new(scenario.clone(), 1, 7).unwrap();
    (0..300)
        .map(|k| {
            let state = robot.step(k as f64 * scenario.dt, &[]);
            station.ingest_from(1, &state).unwrap().decision_info
        })
        .collect()
}

#[test]
fn noisy_positions_move_z_by_their_size_and_are_seeded_by_the_run() {
    let exact = z_of(0.0, 1);
    let noisy = z_of(0.05, 1);
    assert_eq!(noisy, z_of(0.05, 1), "the same run seed, the same noise");
    assert_ne!(noisy, z_of(0.05, 2), "another run seed, other noise");
    // Z integrates the error's changes, so it is off by about the latest
    // sample's error: within a few deviations, and off somewhere.
    let off: Vec<f64> = exact.iter().zip(&noisy).map(|(a, b)| (a - b).abs()).collect();
    assert!(off.iter().all(|d| *d < 0.05 * 8.0), "{off:?}");
    assert!(off.iter().any(|d| *d > 0.01), "the noise never showed");
}

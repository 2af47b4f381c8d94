//! The intervention forecast in the paper scenario: robot 2, stuck at the
//! trap, is forecast to need help before its alert, and the forecast says
//! when; the forecast is renewed at 10 Hz of sim time.

use std::path::Path;
use std::sync::Arc;

use nalgebra::Vector2;
use swarm_agents::robot::Robot;
use swarm_runtime::scenario::Scenario;
use swarm_station::forecast::Forecast;
use swarm_station::{Station, TriggerKind};

/// Every forecast robot 2 had after each sample up to `horizon` s (no
/// intervention), and the time its HDDM rule first fired.
fn robot_2_forecasts(horizon: f64) -> (Vec<Forecast>, f64) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    let scenario = Arc::new(Scenario::load(&path).unwrap());
    let mut station = Station::new(&scenario, TriggerKind::Hddm, 7).unwrap();
    let mut robots: Vec<Robot> = (1..=scenario.robot_count() as u32)
        .map(|id| Robot::new(scenario.clone(), id, 7).unwrap())
        .collect();
    let mut forecasts = Vec::new();
    for k in 0..(horizon / scenario.dt) as u64 {
        let t = k as f64 * scenario.dt;
        let positions: Vec<Vector2<f64>> = robots.iter().map(Robot::position).collect();
        for (i, robot) in robots.iter_mut().enumerate() {
            let peers: Vec<Vector2<f64>> =
                positions.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, p)| *p).collect();
            let ingested = station.ingest_from(robot.id(), &robot.step(t, &peers)).unwrap();
            if robot.id() == 2 {
                forecasts.push(ingested.forecast);
            }
        }
    }
    let fired = station.monitors()[1].hddm_firings()[0];
    (forecasts, fired)
}

#[test]
fn robot_2_is_forecast_to_need_help_before_its_alert_and_when() {
    let (forecasts, fired) = robot_2_forecasts(7.0);
    assert!((6.0..6.5).contains(&fired), "robot 2's HDDM fired at {fired} s");
    // Nothing for the first second of samples, then one every 0.1 s.
    let made: Vec<&Forecast> = forecasts.iter().filter(|f| !f.at.is_nan()).collect::<Vec<_>>();
    assert!(made[0].at >= 1.0, "a forecast from {} s", made[0].at);
    let mut times: Vec<f64> = made.iter().map(|f| f.at).collect();
    times.dedup();
    assert!(times.windows(2).all(|w| (w[1] - w[0] - 0.1).abs() < 1e-6), "{times:?}");
    // A second ahead, more likely than not within 5 s...
    let early: Vec<&&Forecast> = made.iter().filter(|f| f.at <= fired - 1.0).collect();
    assert!(early.iter().any(|f| f.p_within[0] >= 0.5), "no early warning before {fired} s");
    // ...and its median ETA a second ahead lands within 0.5 s of the alert.
    let ahead = early.last().unwrap();
    let eta = ahead.at + ahead.eta[1];
    assert!((eta - fired).abs() < 0.5, "forecast at {} s: ETA {eta} s, fired {fired} s", ahead.at);
    assert!(ahead.eta[0] <= ahead.eta[1] && ahead.eta[1] <= ahead.eta[2], "{ahead:?}");
}

//! The station's per-sample cost: the decision accumulator alone and a whole
//! `Station::ingest` (preset, accumulator, both rules, episodes, the
//! forecast's trend and, every tenth sample, its forecast), and one
//! intervention forecast on its own (rising Z with ETAs, falling Z with none).
//! Targets: an HDDM update under 50 ns per sample; a forecast under 20 µs.

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use swarm_agents::Robot;
use swarm_runtime::Scenario;
use swarm_station::forecast::Trend;
use swarm_station::hddm::DecisionAccumulator;
use swarm_station::{Station, TriggerKind};

fn station(c: &mut Criterion) {
    for (name, noise) in [("accumulator_update", 0.0), ("accumulator_update_with_noise", 0.5)] {
        let mut acc = DecisionAccumulator::new(noise, 1);
        let mut t = 0.0;
        c.bench_function(name, |b| {
            b.iter(|| {
                t += 0.01;
                black_box(acc.update(black_box(t), black_box(1.5)))
            })
        });
    }

    for (name, drift) in [("forecast_rising", 0.4), ("forecast_falling", -0.4)] {
        // Two seconds of Z with this drift and a wobble, 1 m below the threshold.
        let mut trend = Trend::default();
        for k in 0..200 {
            let t = k as f64 * 0.01;
            trend.update(t, drift * t + 0.05 * (37.0 * t).sin());
        }
        let threshold = 0.8 + 1.0;
        c.bench_function(name, |b| b.iter(|| black_box(trend.forecast(black_box(threshold)))));
    }

    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    let scenario = Arc::new(Scenario::load(&path).unwrap());
    // Robot 1's first sample, then moving along x at 1 m/s with no human
    // task, for the scenario's 30 s; then a fresh station, so that every
    // timed sample is ingested (none lies beyond the horizon).
    let first = Robot::new(scenario.clone(), 1, 0).unwrap().step(0.0, &[]);
    let steps = (scenario.horizon / scenario.dt) as u64 - 1;
    c.bench_function("station_ingest", |b| {
        b.iter_custom(|iters| {
            let mut timed = std::time::Duration::ZERO;
            let mut done = 0;
            while done < iters {
                let mut st = Station::new(&scenario, TriggerKind::Hddm, 0).unwrap();
                let mut state = first;
                state.position = [8.78, 13.5];
                state.velocity = [1.0, 0.0];
                let batch = steps.min(iters - done);
                let start = Instant::now();
                for k in 1..=batch {
                    state.header.seq = k;
                    state.header.t = k as f64 * scenario.dt;
                    state.position[0] = 8.78 + state.header.t.min(15.0);
                    let ingested = st.ingest(black_box(&state));
                    assert!(ingested.is_ok(), "sample {k} dropped: the bench measures drops");
                    black_box(ingested.map(|i| i.decision_info).ok());
                }
                timed += start.elapsed();
                done += batch;
            }
            timed
        })
    });
}

criterion_group!(benches, station);
criterion_main!(benches);

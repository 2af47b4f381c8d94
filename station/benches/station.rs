//! The station's per-sample cost: the decision accumulator alone and a whole
//! `Station::ingest` (preset, accumulator, both rules, episodes).
//! Target (issue 2): HDDM update < 50 ns per sample.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use swarm_runtime::Scenario;
use swarm_runtime::msg::{Header, HumanTaskStatus, RobotState};
use swarm_station::hddm::DecisionAccumulator;
use swarm_station::{Station, TriggerKind};

fn station(c: &mut Criterion) {
    let mut acc = DecisionAccumulator::new(0.0, 1);
    let mut t = 0.0;
    c.bench_function("accumulator_update", |b| {
        b.iter(|| {
            t += 0.01;
            black_box(acc.update(black_box(t), black_box(1.5)))
        })
    });

    let mut noisy = DecisionAccumulator::new(0.5, 1);
    let mut t = 0.0;
    c.bench_function("accumulator_update_with_noise", |b| {
        b.iter(|| {
            t += 0.01;
            black_box(noisy.update(black_box(t), black_box(1.5)))
        })
    });

    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    let scenario = Scenario::load(&path).unwrap();
    let mut st = Station::new(&scenario, TriggerKind::Hddm, 0).unwrap();
    let mut state = RobotState {
        header: Header { robot: 1, seq: 0, t: 0.0, sent_ns: 0 },
        position: [8.78, 13.5],
        velocity: [1.0, 0.0],
        human: HumanTaskStatus::Idle,
        goal_reached: false,
        command_id: 0,
        human_since: f64::NAN,
    };
    c.bench_function("station_ingest", |b| {
        b.iter(|| {
            state.header.seq += 1;
            state.header.t += 0.01;
            state.position[0] = 8.78 + state.header.t.min(15.0);
            black_box(st.ingest(black_box(&state)).map(|i| i.decision_info))
        })
    });
}

criterion_group!(benches, station);
criterion_main!(benches);

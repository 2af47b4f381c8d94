//! The whole 30 s paper scenario in lockstep (3 robots, 3,000 steps, station
//! and operator), without plots or files. Target: < 50 ms, so
//! a Monte-Carlo study of thousands of runs takes minutes.

use std::path::Path;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use swarm_runtime::Scenario;
use swarm_sim::lockstep::{SimConfig, simulate};
use swarm_sim::record::Discard;
use swarm_station::TriggerKind;

fn paper_scenario(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    let scenario = Arc::new(Scenario::load(&path).unwrap());
    let config = SimConfig { seed: 0, trigger: TriggerKind::Hddm };
    c.bench_function("paper_scenario_30s", |b| {
        b.iter(|| simulate(scenario.clone(), config, &mut Discard, &mut |_| {}).unwrap())
    });
}

criterion_group!(benches, paper_scenario);
criterion_main!(benches);

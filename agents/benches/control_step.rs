//! One NSBC control step of a robot among the paper's four obstacles:
//! sensing, the stacked avoidance task, move-to-target, fusion, controller
//! and plant. Target: under 200 ns per step.

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector2;
use swarm_agents::Robot;
use swarm_runtime::Scenario;

fn paper() -> Arc<Scenario> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    Arc::new(Scenario::load(&path).expect("paper scenario"))
}

fn control_step(c: &mut Criterion) {
    let scenario = paper();
    let peers = [Vector2::new(8.78, 13.5), Vector2::new(8.78, 4.0)];
    // Robot 2 after 5 s sits between two active obstacles: the costly case.
    let mut robot = Robot::new(scenario, 2, 0).unwrap();
    for k in 0..500 {
        robot.step(k as f64 * 0.01, &peers);
    }
    let mut t = 5.0;
    c.bench_function("robot_step_4_obstacles", |b| {
        b.iter(|| {
            t += 1e-9;
            black_box(robot.step(black_box(t), black_box(&peers)))
        })
    });
}

criterion_group!(benches, control_step);
criterion_main!(benches);

//! Criterion bench of the Bayes-risk threshold solver on the paper's design
//! (drift 1 m/s, sigma 1.2, c1 1, c2 60, p~0 0.1 m); the budget is 20 us per
//! solve.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use swarm_station::threshold::ThresholdDesign;

fn threshold_solve(c: &mut Criterion) {
    let design = ThresholdDesign { drift: 1.0, sigma: 1.2, c1: 1.0, c2: 60.0, p0: 0.1 };
    c.bench_function("threshold_solve", |b| b.iter(|| black_box(black_box(&design).solve())));
}

criterion_group!(benches, threshold_solve);
criterion_main!(benches);

//! The whole 30 s paper scenario in lockstep (3 robots, 3,000 steps, station
//! and operator), without plots or files. Target: < 50 ms, so
//! a Monte-Carlo study of thousands of runs takes minutes.
//!
//! And what the station side does per state sample
//! (`RunObserver::observe`: the station's decision, the trace row, the
//! closest approaches) at 8 and at 1,024 robots spread over the arena: the
//! same cost at both is what lets one station watch a large swarm.

use std::path::Path;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use swarm_runtime::Scenario;
use swarm_runtime::msg::{Header, RobotState};
use swarm_sim::lockstep::{SimConfig, simulate};
use swarm_sim::observe::RunObserver;
use swarm_sim::record::Discard;
use swarm_station::{Station, TriggerKind};

fn paper_scenario(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    let scenario = Arc::new(Scenario::load(&path).unwrap());
    let config = SimConfig { seed: 0, trigger: TriggerKind::Hddm };
    c.bench_function("paper_scenario_30s", |b| {
        b.iter(|| simulate(scenario.clone(), config, &mut Discard, &mut |_| {}).unwrap())
    });
}

/// The paper's scenario with `n` copies of its robots on a grid of lanes
/// across a widened arena.
fn swarm_of(paper: &Scenario, n: usize) -> Scenario {
    let mut s = paper.clone();
    // Criterion runs millions of rounds: none may fall beyond the horizon.
    s.horizon = 1e9;
    let lanes = (n as f64).sqrt().ceil() as usize;
    s.arena.max = [s.arena.max[0] * lanes as f64, s.arena.max[1] * lanes as f64];
    s.robots = (0..n)
        .map(|k| {
            let mut r = paper.robots[k % paper.robots.len()];
            let shift =
                [(k % lanes) as f64 * paper.arena.max[0], (k / lanes) as f64 * paper.arena.max[1]];
            r.start = [r.start[0] + shift[0], r.start[1] + shift[1]];
            r.goal = [r.goal[0] + shift[0], r.goal[1] + shift[1]];
            r
        })
        .collect();
    s
}

fn observe_one_sample(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    let paper = Scenario::load(&path).unwrap();
    for n in [8, 1024] {
        let scenario = swarm_of(&paper, n);
        let station = Station::new(&scenario, TriggerKind::Hddm, 0).unwrap();
        let mut observer = RunObserver::new(&scenario, station);
        let (mut rows, mut events, mut requests) = (Vec::new(), Vec::new(), Vec::new());
        let mut step = 0u64;
        c.bench_function(&format!("observe_one_sample_{n}_robots"), |b| {
            b.iter(|| {
                // Every robot in turn, one step of sim time per round.
                let robot = (step % n as u64) as usize;
                let round = step / n as u64;
                let r = &scenario.robots[robot];
                let state = RobotState {
                    header: Header {
                        robot: robot as u32 + 1,
                        seq: round,
                        t: round as f64 * scenario.dt,
                        sent_ns: 0,
                    },
                    position: r.start,
                    velocity: [0.0; 2],
                    human: Default::default(),
                    goal_reached: false,
                    holding: false,
                    command_id: 0,
                    human_since: f64::NAN,
                };
                step += 1;
                let decision = observer.observe(
                    robot as u32 + 1,
                    &state,
                    &mut rows,
                    &mut events,
                    &mut requests,
                );
                rows.clear();
                events.clear();
                requests.clear();
                decision.expect("every sample is accepted")
            })
        });
    }
}

criterion_group!(benches, paper_scenario, observe_one_sample);
criterion_main!(benches);

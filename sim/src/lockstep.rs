//! `swarm sim`: every robot, the station and the operator in lockstep in one
//! process.
//!
//! Deterministic for a seed: the same scenario, seed and trigger give the same
//! trajectory bit for bit. This is the oracle that multi-process runs are
//! checked against and the engine of Monte-Carlo studies. One tick at sim
//! time `t = k dt`:
//! 1. commands decided at the previous tick reach their robots;
//! 2. every robot measures the others' positions at `t` and steps, publishing
//!    its state sample of `t`;
//! 3. the station ingests the samples and raises or withdraws requests;
//! 4. the operator answers the requests that are due (reaction delay).
//!
//! So a request raised at `t` with no reaction delay is applied at `t + dt`,
//! as it would be over a bus. Every message a deployment would publish
//! (states, the station's decisions and requests, commands, acks; not the
//! status heartbeat, which has no meaning without a wall clock) goes to
//! [`Recorder::message`] at its sim time, so `swarm sim` records the same
//! topics as `swarm up`. After setup a tick allocates only when an event
//! (a request, a command) happens.

use std::sync::Arc;

use nalgebra::Vector2;
use swarm_agents::Robot;
use swarm_operator::ScriptedPolicy;
use swarm_runtime::envelope::Payload;
use swarm_runtime::msg::{Header, InterventionCommand, InterventionRequest, RobotState};
use swarm_runtime::scenario::Scenario;
use swarm_station::threshold::ThresholdError;
use swarm_station::{Station, TriggerKind};

use crate::observe::RunObserver;
use crate::record::{
    CommandCounts, EventKind, EventRow, Recorder, RunOutcome, TraceRow, ack_of, command_event,
};

/// How to run a simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimConfig {
    /// Run seed: wind and decision noise.
    pub seed: u64,
    /// Rule that raises requests.
    pub trigger: TriggerKind,
}

/// Why a simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The HDDM threshold cannot be designed from the scenario's parameters.
    #[error("the scenario's [hddm] parameters give no threshold: {0}")]
    Threshold(#[from] ThresholdError),
    /// The recorder failed.
    #[error("writing the run failed: {0}")]
    Record(#[from] std::io::Error),
}

/// Runs `scenario` to its horizon; `progress` gets the fraction done.
pub fn simulate(
    scenario: Arc<Scenario>,
    config: SimConfig,
    recorder: &mut dyn Recorder,
    progress: &mut dyn FnMut(f64),
) -> Result<RunOutcome, SimError> {
    let n = scenario.robot_count();
    let mut observer =
        RunObserver::new(&scenario, Station::new(&scenario, config.trigger, config.seed)?);
    let mut robots: Vec<Robot> = (1..=n as u32)
        .map(|id| {
            Robot::new(scenario.clone(), id, config.seed).expect("ids come from the scenario")
        })
        .collect();
    let mut policy = ScriptedPolicy::new(&scenario);

    let mut positions: Vec<Vector2<f64>> = Vec::with_capacity(n);
    let mut peers: Vec<Vector2<f64>> = Vec::with_capacity(n);
    let mut states: Vec<RobotState> = Vec::with_capacity(n);
    let mut rows: Vec<TraceRow> = Vec::with_capacity(n);
    let mut events: Vec<EventRow> = Vec::new();
    let mut requests: Vec<InterventionRequest> = Vec::new();
    let mut commands: Vec<InterventionCommand> = Vec::new();
    let mut counts = CommandCounts::default();
    let mut sent = 0u64;
    let mut acks_sent = vec![0u64; n];

    let steps = scenario.steps();
    for k in 0..steps {
        let t = k as f64 * scenario.dt;
        rows.clear();
        events.clear();

        for cmd in commands.drain(..) {
            let i = cmd.header.robot as usize - 1;
            let outcome = robots[i].handle_command(&cmd);
            let header = Header { robot: cmd.header.robot, seq: acks_sent[i], t, sent_ns: 0 };
            acks_sent[i] += 1;
            recorder.message(&Payload::CommandAck(ack_of(header, &cmd, &outcome)), t)?;
            events.push(command_event(t, &cmd, &outcome, &mut counts));
        }

        positions.clear();
        positions.extend(robots.iter().map(Robot::position));
        states.clear();
        for (i, robot) in robots.iter_mut().enumerate() {
            peers.clear();
            peers.extend(positions.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, p)| *p));
            states.push(robot.step(t, &peers));
            sent += 1;
        }

        for state in &states {
            recorder.message(&Payload::RobotState(*state), t)?;
            requests.clear();
            let mut decision = observer
                .observe(state, &mut rows, &mut events, &mut requests)
                .expect("lockstep samples are valid and in order");
            decision.header.seq = state.header.seq;
            recorder.message(&Payload::Decision(decision), t)?;
            for req in &requests {
                recorder.message(&Payload::Request(*req), t)?;
                policy.on_request(req);
            }
        }

        let before = commands.len();
        policy.poll(t, &mut commands);
        for cmd in &commands[before..] {
            recorder.message(&Payload::Command(*cmd), t)?;
            counts.sent += 1;
            events.push(EventRow {
                t,
                robot: cmd.header.robot,
                kind: EventKind::CommandSent,
                detail: cmd.to_string(),
            });
        }

        recorder.tick(&rows, &events)?;
        if k % 100 == 0 {
            progress(k as f64 / steps as f64);
        }
    }
    progress(1.0);
    Ok(observer.outcome(sent, counts))
}

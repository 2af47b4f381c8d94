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
//! 3. the station ingests the samples, raises or withdraws requests, and its
//!    alert desk ([`AlertDesk`]) turns them into alerts;
//! 4. the scripted operator answers the alerts that are due (reaction
//!    delay) with respond actions, and the desk takes them in a second
//!    station pass of the same tick: the commands of accepted answers are
//!    delivered at the next tick.
//!
//! So an alert raised at `t` with no reaction delay is applied at `t + dt`,
//! as it would be over a bus. Alert leases and escalations run on sim time.
//! Every message a deployment would publish (states, the station's
//! decisions, requests, alerts, replies and commands, the operator's
//! actions, acks; not the status heartbeat, which has no meaning without a
//! wall clock) goes to
//! [`Recorder::message`] at its sim time, so `swarm sim` records the same
//! topics as `swarm up`. After setup a tick allocates only when an event
//! (a request, a command) happens.

use std::sync::Arc;

use nalgebra::Vector2;
use swarm_agents::Robot;
use swarm_operator::{RequestIds, ScriptedPolicy};
use swarm_runtime::envelope::Payload;
use swarm_runtime::msg::{
    Header, InterventionCommand, InterventionRequest, OperatorAction, OperatorName, RobotState,
};
use swarm_runtime::scenario::Scenario;
use swarm_station::threshold::ThresholdError;
use swarm_station::{Station, TriggerKind};

use crate::desk::AlertDesk;
use crate::observe::RunObserver;
use crate::record::{
    CommandCounts, EventRow, Recorder, RunOutcome, TraceRow, ack_of, command_event,
};

/// The name of `swarm sim`'s scripted operator (the name `swarm up` gives
/// its own).
pub const SCRIPTED_OPERATOR: &str = swarm_runtime::deployment::DEFAULT_OPERATOR;

/// The deployment start instant of a lockstep run: none (0), so alert ids
/// are the same in every run of a scenario.
const LOCKSTEP_START_NS: u64 = 0;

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
    /// The alert arbiter's settings are unusable.
    #[error("the alert arbiter cannot run: {0}")]
    Arbiter(#[from] swarm_station::alerts::ConfigError),
}

/// Runs `scenario` to its horizon; `progress` gets the fraction done.
pub fn simulate(
    scenario: Arc<Scenario>,
    config: SimConfig,
    recorder: &mut dyn Recorder,
    progress: &mut dyn FnMut(f64),
) -> Result<RunOutcome, SimError> {
    let mut run = Lockstep::new(scenario.clone(), config)?;
    let steps = scenario.steps();
    for k in 0..steps {
        run.tick(k as f64 * scenario.dt, recorder)?;
        if k % 100 == 0 {
            progress(k as f64 / steps as f64);
        }
    }
    run.finish(steps as f64 * scenario.dt, recorder)?;
    progress(1.0);
    let mut outcome = run.observer.outcome(run.sent, run.counts);
    outcome.alerts = run.desk.records();
    Ok(outcome)
}

/// A lockstep run between ticks; the buffers are reused.
struct Lockstep {
    observer: RunObserver,
    desk: AlertDesk,
    robots: Vec<Robot>,
    policy: ScriptedPolicy,
    positions: Vec<Vector2<f64>>,
    peers: Vec<Vector2<f64>>,
    states: Vec<RobotState>,
    rows: Vec<TraceRow>,
    events: Vec<EventRow>,
    requests: Vec<InterventionRequest>,
    actions: Vec<OperatorAction>,
    /// Commands decided this tick, delivered at the next.
    commands: Vec<InterventionCommand>,
    counts: CommandCounts,
    sent: u64,
    acks_sent: Vec<u64>,
}

impl Lockstep {
    fn new(scenario: Arc<Scenario>, config: SimConfig) -> Result<Self, SimError> {
        let n = scenario.robot_count();
        let observer =
            RunObserver::new(&scenario, Station::new(&scenario, config.trigger, config.seed)?);
        let robots = (1..=n as u32)
            .map(|id| {
                Robot::new(scenario.clone(), id, config.seed).expect("ids come from the scenario")
            })
            .collect();
        let name = OperatorName::new(SCRIPTED_OPERATOR).expect("a valid name");
        Ok(Self {
            desk: AlertDesk::new(&scenario, LOCKSTEP_START_NS)?,
            policy: ScriptedPolicy::new(&scenario, name, RequestIds::new(0)),
            observer,
            robots,
            positions: Vec::with_capacity(n),
            peers: Vec::with_capacity(n),
            states: Vec::with_capacity(n),
            rows: Vec::with_capacity(n),
            events: Vec::new(),
            requests: Vec::new(),
            actions: Vec::new(),
            commands: Vec::new(),
            counts: CommandCounts::default(),
            sent: 0,
            acks_sent: vec![0; n],
        })
    }

    /// One tick at sim time `t` (see the module docs for its steps).
    fn tick(&mut self, t: f64, recorder: &mut dyn Recorder) -> Result<(), SimError> {
        self.rows.clear();
        self.events.clear();
        self.deliver(t, recorder)?;

        self.positions.clear();
        self.positions.extend(self.robots.iter().map(Robot::position));
        self.states.clear();
        for (i, robot) in self.robots.iter_mut().enumerate() {
            self.peers.clear();
            let others = self.positions.iter().enumerate().filter(|&(j, _)| j != i);
            self.peers.extend(others.map(|(_, p)| *p));
            self.states.push(robot.step(t, &self.peers));
            self.sent += 1;
        }

        for state in &self.states {
            recorder.message(&Payload::RobotState(*state), t)?;
            self.requests.clear();
            let mut decision = self
                .observer
                .observe(
                    state.header.robot,
                    state,
                    &mut self.rows,
                    &mut self.events,
                    &mut self.requests,
                )
                .expect("lockstep samples are valid and in order");
            decision.header.seq = state.header.seq;
            recorder.message(&Payload::Decision(decision), t)?;
            for req in &self.requests {
                recorder.message(&Payload::Request(*req), t)?;
            }
            self.desk.sample(t, state, &mut self.events);
            self.desk.requests(t, &self.requests, &mut self.events);
        }
        self.desk.tick(t, &mut self.events);
        self.publish(t, recorder)?;

        // The operator answers what is due; the station takes the answers
        // in a second pass of the same tick.
        self.policy.poll(t, &mut self.actions);
        for action in self.actions.drain(..) {
            recorder.message(&Payload::Action(action), t)?;
            self.desk.action(t, &action, action.operator, &mut self.events);
        }
        self.publish(t, recorder)?;

        recorder.tick(&self.rows, &self.events)?;
        Ok(())
    }

    /// Delivers the previous tick's commands and records the robots' acks.
    fn deliver(&mut self, t: f64, recorder: &mut dyn Recorder) -> Result<(), SimError> {
        for cmd in self.commands.drain(..) {
            let i = cmd.header.robot as usize - 1;
            let outcome = self.robots[i].handle_command(&cmd);
            let header = Header { robot: cmd.header.robot, seq: self.acks_sent[i], t, sent_ns: 0 };
            self.acks_sent[i] += 1;
            let ack = ack_of(header, &cmd, &outcome);
            recorder.message(&Payload::CommandAck(ack), t)?;
            self.desk.ack(t, &ack, &mut self.events);
            self.events.push(command_event(t, &cmd, &outcome, &mut self.counts));
        }
        Ok(())
    }

    /// Records the desk's outputs, hands the alert updates to the operator
    /// and queues the commands for the next tick.
    fn publish(&mut self, t: f64, recorder: &mut dyn Recorder) -> Result<(), SimError> {
        for u in &self.desk.updates {
            recorder.message(&Payload::Alert(*u), t)?;
            self.policy.on_update(u);
        }
        for r in &self.desk.replies {
            recorder.message(&Payload::Reply(*r), t)?;
        }
        for cmd in &self.desk.commands {
            recorder.message(&Payload::Command(*cmd), t)?;
            self.counts.sent += 1;
        }
        self.commands.extend_from_slice(&self.desk.commands);
        self.desk.clear();
        Ok(())
    }

    /// The run ended at `t`: unanswered alerts expire.
    fn finish(&mut self, t: f64, recorder: &mut dyn Recorder) -> Result<(), SimError> {
        self.events.clear();
        self.desk.finish(t, &mut self.events);
        for u in &self.desk.updates {
            recorder.message(&Payload::Alert(*u), t)?;
        }
        self.desk.clear();
        recorder.tick(&[], &self.events)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Discard;
    use std::path::Path;
    use swarm_runtime::msg::ActionCode;

    fn paper() -> Arc<Scenario> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
        Arc::new(Scenario::load(&path).unwrap())
    }

    fn hold_action(action: ActionCode, request: u64) -> OperatorAction {
        OperatorAction {
            operator: OperatorName::new("ana").unwrap(),
            request,
            action,
            ..OperatorAction::default()
        }
    }

    #[test]
    fn hold_all_holds_every_robot_within_one_tick_until_release() {
        let scenario = paper();
        let config = SimConfig { seed: 1, trigger: TriggerKind::Hddm };
        let mut run = Lockstep::new(scenario.clone(), config).unwrap();
        let dt = scenario.dt;
        let mut k = 0;
        let mut tick = |run: &mut Lockstep| {
            run.tick(k as f64 * dt, &mut Discard).unwrap();
            k += 1;
        };
        for _ in 0..200 {
            tick(&mut run);
        }
        assert!(run.states.iter().all(|s| !s.holding));
        let hold = hold_action(ActionCode::HoldAll, 1);
        run.desk.action(2.0, &hold, hold.operator, &mut run.events);
        run.publish(2.0, &mut Discard).unwrap();
        assert_eq!(run.commands.len(), 3, "one hold command per robot");
        tick(&mut run);
        assert!(run.states.iter().all(|s| s.holding), "every robot holds at the next tick");
        let held: Vec<[f64; 2]> = run.states.iter().map(|s| s.position).collect();
        for _ in 0..300 {
            tick(&mut run);
        }
        for (s, p) in run.states.iter().zip(&held) {
            let moved = (s.position[0] - p[0]).hypot(s.position[1] - p[1]);
            assert!(s.holding && moved < 0.1, "robot {} moved {moved} m", s.header.robot);
        }
        let release = hold_action(ActionCode::ReleaseAll, 2);
        run.desk.action(5.0, &release, release.operator, &mut run.events);
        run.publish(5.0, &mut Discard).unwrap();
        for _ in 0..100 {
            tick(&mut run);
        }
        let moved = run
            .states
            .iter()
            .zip(&held)
            .map(|(s, p)| (s.position[0] - p[0]).hypot(s.position[1] - p[1]))
            .fold(0.0, f64::max);
        assert!(run.states.iter().all(|s| !s.holding) && moved > 0.3, "moved on: {moved} m");
    }
    /// The CUSUM drives the paper's episodes when asked: robot 2 only, once
    /// its lag has grown by the height; without re-timing its evidence stays
    /// above the height after the rescue (as Z does), with it the re-timed
    /// preset drains the sum and the rule re-arms for the robot's next trap.
    #[test]
    fn the_cusum_trigger_raises_robot_2_s_episode_and_re_arms_with_re_timing() {
        let run = |retime: bool| {
            let mut s = (*paper()).clone();
            s.hddm.retime_after_intervention = retime;
            let config = SimConfig { seed: 0, trigger: TriggerKind::CusumLag };
            simulate(Arc::new(s), config, &mut Discard, &mut |_| {}).unwrap()
        };
        let ons = |out: &RunOutcome, i: usize| -> Vec<f64> {
            out.robots[i].episodes.iter().map(|e| e.on).collect()
        };
        let plain = run(false);
        assert!(ons(&plain, 0).is_empty() && ons(&plain, 2).is_empty());
        let on = ons(&plain, 1);
        assert_eq!(on.len(), 1, "{on:?}");
        assert!((on[0] - 7.91).abs() < 0.015, "{on:?}");
        let retimed = run(true);
        assert!(ons(&retimed, 1).len() > 1, "{:?}", ons(&retimed, 1));
    }
}

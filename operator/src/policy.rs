//! The scripted operator of a scenario.
//!
//! [`ScriptedPolicy`] is the scripted person of a scenario: it answers a
//! request for robot `j` with the scenario's human task for `j` (waypoint,
//! gain, eps, timeout) after the scenario's reaction delay, or with
//! `Supervise` (no task) when the scenario gives none. A request withdrawn
//! before the delay has passed is dropped unanswered. Time is the requests'
//! sim time, so answers are reproducible.

use swarm_runtime::msg::{
    CommandAction, Header, InterventionCommand, InterventionRequest, RequestAction,
};
use swarm_runtime::scenario::Scenario;

use crate::ids::CommandIds;

/// The scripted operator.
#[derive(Debug, Clone)]
pub struct ScriptedPolicy {
    scenario_tasks: Vec<Option<InterventionCommand>>,
    delay: f64,
    pending: Vec<(f64, InterventionRequest)>,
    ids: CommandIds,
    seq: u64,
}

impl ScriptedPolicy {
    /// The policy of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        let scenario_tasks = (1..=scenario.robot_count() as u32)
            .map(|id| {
                scenario.human_task(id).map(|t| InterventionCommand {
                    header: Header { robot: id, ..Header::default() },
                    command_id: 0,
                    episode: 0,
                    action: CommandAction::Intervene,
                    waypoint: t.waypoint,
                    gain: t.gain.unwrap_or(scenario.control.lambda_human),
                    eps: t.eps,
                    timeout: t.timeout.unwrap_or(0.0),
                })
            })
            .collect();
        Self {
            scenario_tasks,
            delay: scenario.operator.reaction_delay,
            pending: Vec::new(),
            ids: CommandIds::default(),
            seq: 0,
        }
    }

    /// Takes a request (raise or withdraw).
    pub fn on_request(&mut self, request: &InterventionRequest) {
        let robot = request.header.robot;
        match request.action {
            RequestAction::Raise => {
                self.pending.push((request.header.t + self.delay, *request));
            }
            RequestAction::Withdraw => self
                .pending
                .retain(|(_, r)| !(r.header.robot == robot && r.episode == request.episode)),
        }
    }

    /// Moves the answers due by sim time `t` into `out`.
    pub fn poll(&mut self, t: f64, out: &mut Vec<InterventionCommand>) {
        let mut i = 0;
        while i < self.pending.len() {
            if self.pending[i].0 > t + 1e-9 {
                i += 1;
                continue;
            }
            let (_, request) = self.pending.swap_remove(i);
            out.push(self.answer(&request, t));
        }
    }

    fn answer(&mut self, request: &InterventionRequest, t: f64) -> InterventionCommand {
        let robot = request.header.robot;
        let template = self.scenario_tasks.get(robot as usize - 1).copied().flatten();
        let mut cmd = template.unwrap_or(InterventionCommand {
            action: CommandAction::Supervise,
            ..InterventionCommand::default()
        });
        cmd.header = Header { robot, seq: self.seq, t, sent_ns: 0 };
        self.ids.assign(&mut cmd);
        cmd.episode = request.episode;
        self.seq += 1;
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn scenario(delay: f64) -> Scenario {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml"),
        )
        .unwrap()
        .replace("reaction_delay = 0.0", &format!("reaction_delay = {delay}"));
        Scenario::parse(&text, Path::new("paper.toml")).unwrap()
    }

    fn raise(robot: u32, t: f64) -> InterventionRequest {
        InterventionRequest {
            header: Header { robot, seq: 0, t, sent_ns: 0 },
            episode: 1,
            ..InterventionRequest::default()
        }
    }

    #[test]
    fn answers_with_the_scenario_task_after_the_delay() {
        let mut p = ScriptedPolicy::new(&scenario(0.5));
        p.on_request(&raise(2, 6.0));
        let mut out = Vec::new();
        p.poll(6.4, &mut out);
        assert!(out.is_empty());
        p.poll(6.5, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].action, CommandAction::Intervene);
        assert_eq!(out[0].waypoint, [14.0, 9.0]);
        assert_eq!(out[0].gain, 1.0);
        assert_eq!(out[0].eps, 0.075);
        assert_ne!(out[0].command_id, 0);
    }

    #[test]
    fn robot_without_task_is_supervised_and_withdrawn_requests_dropped() {
        let mut p = ScriptedPolicy::new(&scenario(1.0));
        p.on_request(&raise(1, 2.0));
        p.on_request(&raise(3, 2.0));
        let mut withdraw = raise(3, 2.5);
        withdraw.action = RequestAction::Withdraw;
        p.on_request(&withdraw);
        let mut out = Vec::new();
        p.poll(10.0, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].header.robot, 1);
        assert_eq!(out[0].action, CommandAction::Supervise);
    }
}
